"""A study's summary: runs by status, each figure's range and where it lies, the effect of each
parameter (grids), quantiles (samples), the Sobol indices (SALib); as text and JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from railcart import files
from railcart.cosim.results.report import FIGURES

from .spec import Study, salib_problem


def _num(x) -> float | None:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _plain(x):
    """A JSON value of a table cell (numpy scalars, nan as None)."""
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return _num(x)
    return None if x is None else str(x)


def summary(st: Study, df, instances: dict | None = None) -> dict:
    """The study's summary as a JSON-ready dict (df: its table, one row per recorded run)."""
    ok = df[df["status"] == "ok"] if len(df) else df
    statuses = df["status"].value_counts().to_dict() if len(df) else {}
    params = list(st.param_names)
    sampled = st.kind not in ("grid", "cases")
    axes = (["case"] if st.cases else []) + [p for p in params if p in st.grid or sampled]
    out = {
        "study": st.name, "description": st.headline(), "kind": st.kind,
        "base_scenario": str(st.base.path) if st.base.path else st.base.name,
        "parameters": {n: ({"values": [_plain(v) for v in st.grid[n]]} if n in st.grid else
                           {"distribution": st.distributions[n].describe()} if n in st.distributions else
                           {"set by": "cases"}) for n in params},
        "cases": st.cases,
        "runs": {"total": len(st.runs), "recorded": int(len(df)), "ok": int(statuses.get("ok", 0)),
                 "failed": int(statuses.get("failed", 0)), "invalid": int(statuses.get("invalid", 0))},
        "complete": len(df) == len(st.runs),
        "wall_time": {"sum": _num(df["wall_time"].sum()) if len(df) else 0.0,
                      "mean": _num(ok["wall_time"].mean()) if len(ok) else None},
        "figures": {},
        "failures": [{"run": int(r.run), "status": r.status, "message": r.message}
                     for r in df[df["status"] != "ok"].head(5).itertuples()] if len(df) else [],
    }
    if instances:
        out["instances"] = {addr: s for addr, s in instances.items()}
    for f in st.figures:
        col = ok[f] if len(ok) else None
        unit, meaning = FIGURES[f]
        entry = {"unit": unit, "meaning": meaning}
        if col is not None and col.notna().any():
            k_min, k_max = col.idxmin(), col.idxmax()
            entry.update(min=_num(col.min()), max=_num(col.max()), mean=_num(col.mean()),
                         std=_num(col.std()) if col.notna().sum() > 1 else None,
                         at_min={a: _plain(ok.at[k_min, a]) for a in axes},
                         at_max={a: _plain(ok.at[k_max, a]) for a in axes})
            if st.kind in ("monte_carlo", "sobol"):
                q = col.quantile([0.05, 0.5, 0.95])
                entry["quantiles"] = {"5%": _num(q[0.05]), "50%": _num(q[0.5]), "95%": _num(q[0.95])}
            elif axes:
                entry["effects"] = {a: _effect(st, ok, a, f) for a in axes}
        out["figures"][f] = entry
    if st.kind == "sobol":
        out["sobol"] = sobol(st, df)
    return out


def _effect(st: Study, ok, axis: str, f: str) -> dict:
    """The mean of figure f over the other parameters, for each value of axis (in the design's order)."""
    means = ok.groupby(axis, sort=False)[f].mean()
    order = st.cases if axis == "case" else st.grid.get(axis, list(means.index))
    return {str(_plain(k)): _num(means[k]) for k in order if k in means.index}


def sobol(st: Study, df) -> dict:
    """First-order and total Sobol indices (95 % confidence) of each figure, by parameter;
    a figure with a missing value in any run (a failed run, or no stop) is left out, with why."""
    from SALib.analyze import sobol as sobol_analyze

    names = list(st.distributions)
    problem = salib_problem([st.distributions[n] for n in names], names)
    out = {}
    if len(df) != len(st.runs):
        return {"skipped": f"{len(st.runs) - len(df)} runs are not recorded yet"}
    df = df.sort_values("run")
    for f in st.figures:
        y = df[f].to_numpy(float)
        bad = int(np.sum(~np.isfinite(y)) + np.sum(df["status"].to_numpy() != "ok"))
        if bad:
            out[f] = {"skipped": f"{bad} run(s) without a value (failed, invalid or none, e.g. no stop)"}
            continue
        if np.ptp(y) == 0:
            out[f] = {"skipped": "the same value in every run"}
            continue
        si = sobol_analyze.analyze(problem, y, calc_second_order=False, conf_level=0.95,
                                   print_to_console=False, seed=st.seed)
        entry = {n: {"S1": _num(si["S1"][k]), "S1_conf": _num(si["S1_conf"][k]),
                     "ST": _num(si["ST"][k]), "ST_conf": _num(si["ST_conf"][k])} for k, n in enumerate(names)}
        out[f] = dict(sorted(entry.items(), key=lambda kv: -(kv[1]["ST"] or 0.0)))
    return out


def _at(d: dict) -> str:
    return ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}" for k, v in d.items())


def _fmt(x, unit: str = "") -> str:
    if x is None:
        return "n/a"
    return f"{x:.4g}" + (f" {unit}" if unit and unit != "1" else "")


def lines(s: dict) -> list[str]:
    """The summary as text lines."""
    r = s["runs"]
    out = [f"{s['study']}: {s['description']}" if s["description"] else s["study"],
           f"runs: {r['recorded']} of {r['total']} recorded: {r['ok']} ok, {r['failed']} failed, "
           f"{r['invalid']} invalid" + ("" if s["complete"] else " (incomplete)")]
    if s["wall_time"]["mean"] is not None:
        out.append(f"wall time: {s['wall_time']['sum']:.1f} s of runs, {s['wall_time']['mean']:.3f} s per "
                   "run")
    if s.get("instances"):
        opened = [v.get("opened", 0) for v in s["instances"].values()]
        resets = sum(v.get("resets", 0) for v in s["instances"].values())
        out.append(f"FMU instances: {sum(opened)} opened on {len(opened)} worker(s) "
                   f"({', '.join(map(str, opened))}), reset {resets} times between runs")
    for f, e in s["figures"].items():
        if "min" not in e:
            out.append(f"{f}: no value")
            continue
        u = e["unit"]
        text = f"{f} ({e['meaning']}): {_fmt(e['min'], u)} .. {_fmt(e['max'], u)}"
        if e.get("at_max"):
            text += f"; max at {_at(e['at_max'])}, min at {_at(e['at_min'])}"
        out.append(text)
        if "quantiles" in e:
            q = e["quantiles"]
            out.append(f"    mean {_fmt(e['mean'], u)}, std {_fmt(e['std'], u)}; 5 / 50 / 95 %: "
                       f"{_fmt(q['5%'])} / {_fmt(q['50%'])} / {_fmt(q['95%'])}")
        for a, eff in e.get("effects", {}).items():
            if len(eff) > 1:
                out.append(f"    mean over the other parameters by {a}: "
                           + ", ".join(f"{k}: {_fmt(v)}" for k, v in eff.items()))
    for f, idx in s.get("sobol", {}).items():
        if isinstance(idx, str):
            out.append(f"Sobol indices: {idx}")
            break
        if "skipped" in idx:
            out.append(f"Sobol {f}: skipped: {idx['skipped']}")
            continue
        out.append(f"Sobol {f} (total ST, first order S1, +- 95 % conf.): "
                   + "; ".join(f"{n} ST {_fmt(v['ST'])} +- {_fmt(v['ST_conf'])}, S1 {_fmt(v['S1'])} +- "
                               f"{_fmt(v['S1_conf'])}" for n, v in idx.items()))
    for fail in s["failures"]:
        out.append(f"run {fail['run']} {fail['status']}: {fail['message'][:300]}")
    return out


def write(s: dict, folder: Path) -> list[Path]:
    """summary.txt and summary.json in folder (each whole or not at all: railcart.files)."""
    folder = Path(folder)
    return [files.write_text(folder / "summary.txt", "\n".join(lines(s)) + "\n"),
            files.write_text(folder / "summary.json", json.dumps(s, indent=1) + "\n")]
