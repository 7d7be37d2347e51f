"""PNG plots of a study: each figure against each varied parameter (lines for grids, scatter for
samples), a heat map for a grid over two numbers, bars for cases, histograms of a sample, the Sobol
ranking with its confidence intervals. One file per kind, one panel per figure."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from railcart.files import replacing

from .spec import Study

MAX_LINES = 10  # lines per panel; more combinations of the other parameters: mean and range


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_")


def _label(name: str) -> str:
    """An axis label with the unit of a figure or parameter: ``cart.m2 (kg)`` (rerun.label)."""
    from .rerun import label

    return label(name)


def _panels(plt, n: int, title: str):
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 3.3 * rows + 0.6), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    fig.suptitle(title, fontsize=11)
    return fig, list(axes.flat[:n])


def _save(fig, path: Path) -> None:
    with replacing(path) as tmp:  # whole or not at all (railcart.files)
        fig.savefig(tmp, dpi=110)


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def names(st: Study) -> list[str]:
    """The names of the files ``make`` may write for st (more than it writes: some need data)."""
    if st.kind in ("grid", "cases"):
        axes = (["case"] if st.cases else []) + list(st.grid)
        return [f"vs_{slug(p)}.png" for p in st.grid] + ["heatmap.png"] + [f"by_{slug(a)}.png" for a in axes]
    return [f"scatter_{slug(p)}.png" for p in st.distributions] + ["histograms.png", "sobol.png"]


def make(st: Study, df, folder: Path, summary: dict | None = None) -> list[Path]:
    """Write the study's plots into folder; returns their paths."""
    plt = _plt()
    folder = Path(folder)
    ok = df[df["status"] == "ok"]
    figs = [f for f in st.figures if f in ok and ok[f].notna().any()]
    files: list[Path] = []
    if not len(ok) or not figs:
        return files
    try:
        if st.kind in ("grid", "cases"):
            files += _grid_plots(plt, st, ok, figs, folder)
        else:
            files += _sample_plots(plt, st, ok, figs, folder)
            if st.kind == "sobol" and summary and isinstance(summary.get("sobol"), dict):
                path = _sobol_plot(plt, st, summary["sobol"], folder)
                if path:
                    files.append(path)
    finally:
        plt.close("all")
    return files


def _grid_plots(plt, st: Study, ok, figs, folder: Path) -> list[Path]:
    files = []
    numeric = [p for p, v in st.grid.items() if _numeric(v) and len(v) > 1]
    categorical = (["case"] if st.cases else []) + [p for p, v in st.grid.items()
                                                      if not _numeric(v) and len(v) > 1]
    for p in numeric:
        others = [a for a in (*categorical, *numeric) if a != p]
        fig, axes = _panels(plt, len(figs), f"{st.name}: figures against {p}")
        groups = list(ok.groupby(others, sort=False)) if others else [((), ok)]
        handles = None
        for ax, f in zip(axes, figs):
            if len(groups) <= MAX_LINES:
                for key, g in groups:
                    g = g.sort_values(p)
                    key = key if isinstance(key, tuple) else (key,)
                    label = ", ".join(f"{a} = {_short(v)}" for a, v in zip(others, key)) or None
                    ax.plot(g[p], g[f], "o-", ms=3.5, lw=1.3, label=label)
            else:
                agg = ok.groupby(p)[f].agg(["mean", "min", "max"]).sort_index()
                ax.fill_between(agg.index, agg["min"], agg["max"], alpha=0.25, label="range over the others")
                ax.plot(agg.index, agg["mean"], "o-", ms=3.5, label="mean over the others")
            ax.set_xlabel(_label(p))
            ax.set_ylabel(_label(f))
            ax.grid(alpha=0.3)
            if _log_axis(st.grid[p]):
                ax.set_xscale("log")
            handles = ax.get_legend_handles_labels()
        if handles and handles[1]:
            fig.legend(*handles, loc="lower center", ncol=min(4, len(handles[1])), fontsize=8, frameon=False)
            fig.tight_layout(rect=(0, 0.04 + 0.025 * math.ceil(len(handles[1]) / 4), 1, 0.97))
        else:
            fig.tight_layout(rect=(0, 0, 1, 0.97))
        path = folder / f"vs_{slug(p)}.png"
        _save(fig, path)
        files.append(path)
    if len(numeric) == 2 and not categorical:
        files.append(_heatmap(plt, st, ok, figs, numeric, folder))
    if not numeric and categorical:
        files.append(_bars(plt, st, ok, figs, categorical, folder))
    return files


def _short(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _log_axis(values) -> bool:
    v = [x for x in values if isinstance(x, (int, float))]
    return len(v) > 2 and min(v) > 0 and max(v) / min(v) >= 20


def _heatmap(plt, st: Study, ok, figs, numeric, folder: Path) -> Path:
    px, py = numeric
    xs, ys = sorted(st.grid[px]), sorted(st.grid[py])
    fig, axes = _panels(plt, len(figs), f"{st.name}: figures over {px} x {py}")
    for ax, f in zip(axes, figs):
        z = np.full((len(ys), len(xs)), np.nan)
        for _, row in ok.iterrows():
            z[ys.index(row[py]), xs.index(row[px])] = row[f]
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(xs)), [_short(x) for x in xs], fontsize=8)
        ax.set_yticks(range(len(ys)), [_short(y) for y in ys], fontsize=8)
        ax.set_xlabel(_label(px))
        ax.set_ylabel(_label(py))
        ax.set_title(_label(f), fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.9)
        if len(xs) * len(ys) <= 64:
            lo, hi = np.nanmin(z), np.nanmax(z)
            for (i, j), v in np.ndenumerate(z):
                if np.isfinite(v):
                    dark = hi > lo and (v - lo) / (hi - lo) > 0.6
                    ax.text(j, i, f"{v:.4g}", ha="center", va="center", fontsize=7,
                            color="black" if dark else "white")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    path = folder / "heatmap.png"
    _save(fig, path)
    return path


def _bars(plt, st: Study, ok, figs, categorical, folder: Path) -> Path:
    a = categorical[0]
    order = st.cases if a == "case" else list(st.grid[a])
    fig, axes = _panels(plt, len(figs), f"{st.name}: figures by {a}")
    for ax, f in zip(axes, figs):
        means = ok.groupby(a)[f].mean()
        vals = [means.get(k, np.nan) for k in order]
        ax.bar(range(len(order)), vals, color="tab:blue", alpha=0.8)
        ax.set_xticks(range(len(order)), [str(k) for k in order], rotation=20, ha="right", fontsize=8)
        ax.set_ylabel(_label(f))
        ax.grid(alpha=0.3, axis="y")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    path = folder / f"by_{slug(a)}.png"
    _save(fig, path)
    return path


def _sample_plots(plt, st: Study, ok, figs, folder: Path) -> list[Path]:
    files = []
    for p in st.distributions:
        fig, axes = _panels(plt, len(figs), f"{st.name}: figures against {p} ({len(ok)} runs)")
        for ax, f in zip(axes, figs):
            ax.scatter(ok[p], ok[f], s=9, alpha=0.6)
            ax.set_xlabel(_label(p))
            ax.set_ylabel(_label(f))
            ax.grid(alpha=0.3)
        fig.tight_layout(rect=(0, 0, 1, 0.97))
        path = folder / f"scatter_{slug(p)}.png"
        _save(fig, path)
        files.append(path)
    fig, axes = _panels(plt, len(figs), f"{st.name}: distribution of the figures ({len(ok)} runs)")
    for ax, f in zip(axes, figs):
        y = ok[f].dropna()
        ax.hist(y, bins=max(5, min(40, int(math.sqrt(len(y))) + 1)), color="tab:blue", alpha=0.8)
        for q, ls in ((0.05, ":"), (0.5, "--"), (0.95, ":")):
            ax.axvline(y.quantile(q), color="k", ls=ls, lw=1)
        ax.set_xlabel(_label(f))
        ax.set_ylabel("runs")
        ax.grid(alpha=0.3)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    path = folder / "histograms.png"
    _save(fig, path)
    files.append(path)
    return files


def _sobol_plot(plt, st: Study, sob: dict, folder: Path) -> Path | None:
    figs = [f for f, v in sob.items() if isinstance(v, dict) and "skipped" not in v]
    if not figs:
        return None
    title = f"{st.name}: Sobol indices (first order S1, total ST, 95 % confidence)"
    fig, axes = _panels(plt, len(figs), title)
    for ax, f in zip(axes, figs):
        idx = sob[f]
        names = list(idx)[::-1]  # largest total index on top
        y = np.arange(len(names))
        st_, st_c = [idx[n]["ST"] for n in names], [idx[n]["ST_conf"] for n in names]
        s1, s1_c = [idx[n]["S1"] for n in names], [idx[n]["S1_conf"] for n in names]
        ax.barh(y + 0.2, st_, 0.38, xerr=st_c, color="tab:orange", label="total ST", capsize=2)
        ax.barh(y - 0.2, s1, 0.38, xerr=s1_c, color="tab:blue", label="first order S1", capsize=2)
        ax.set_yticks(y, names, fontsize=8)
        ax.set_title(_label(f), fontsize=9)
        ax.axvline(0, color="k", lw=0.8)
        ax.grid(alpha=0.3, axis="x")
    axes[0].legend(fontsize=8, loc="lower right")
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    path = folder / "sobol.png"
    _save(fig, path)
    return path
