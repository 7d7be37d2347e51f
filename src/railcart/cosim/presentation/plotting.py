"""Any signals of a result against time: one axis per unit (``railcart plot``).

Reads what ``railcart.cosim.results.result.read`` reads (the tool's CSV, MAT, Parquet, fmpy's CSV).
Images of exactly ``size`` pixels (width, height); the format from the extension (PNG, SVG,
PDF, ...). matplotlib without pyplot (no GUI backend).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from railcart import files
from railcart.cosim.results.result import Result

DPI = 100
DEFAULT_SIZE = (1200, 800)  # px
#: how a unit is written on an axis
UNIT_TEXT = {"N.m": "N·m", "m/s2": "m/s²", "": "no unit", "1": "1"}
MIN_SIZE, MAX_SIZE = 100, 8000  # px, each side


def unit_text(unit: str) -> str:
    return UNIT_TEXT.get(unit, unit)


def size_problem(size: tuple[int, int]) -> str | None:
    w, h = size
    if not all(isinstance(x, int) and MIN_SIZE <= x <= MAX_SIZE for x in (w, h)):
        return f"size {w}x{h} px: each side must be a whole number of pixels in [{MIN_SIZE}, {MAX_SIZE}]"
    return None


def figure(size: tuple[int, int], rows: int = 1, sharex: bool = True, **kw):
    """A matplotlib Figure of exactly size px (at DPI) with rows axes stacked."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    problem = size_problem(size)
    if problem:
        raise ValueError(problem)
    fig = Figure(figsize=(size[0] / DPI, size[1] / DPI), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, squeeze=False, sharex=sharex, **kw)[:, 0] if rows else []
    return fig, list(axes)


def by_unit(res: Result, names: Sequence[str]) -> dict[str, list[str]]:
    """The signals grouped by unit, units in the order of their first signal."""
    groups: dict[str, list[str]] = {}
    for n in names:
        groups.setdefault(res.units.get(n, ""), []).append(n)
    return groups


def signals(res: Result, names: Sequence[str], path: str | Path, size: tuple[int, int] = DEFAULT_SIZE,
            title: str | None = None, where: str = "the result") -> Path:
    """The named signals (names or globs, ``settings.expand``) against time, one axis per unit;
    written to path (format from the extension), size in px; where names the source in messages."""
    fig = signals_figure(res, names, size, title, where)
    path = Path(path)
    with files.replacing(path) as tmp:  # whole or not at all (railcart.files)
        fig.savefig(tmp, dpi=DPI)
    return path


def signals_figure(res: Result, names: Sequence[str], size: tuple[int, int] = DEFAULT_SIZE,
                   title: str | None = None, where: str = "the result"):
    """The Figure of ``signals``: an axis per unit (its label the unit), a legend of the names."""
    from railcart.cosim.scenarios.settings import expand

    chosen = expand(names, list(res.names), "signal", where)
    if not chosen:
        raise ValueError("give at least one signal to plot besides time")
    groups = by_unit(res, chosen)
    fig, axes = figure(size, len(groups))
    t = res.time
    for ax, (unit, group) in zip(axes, groups.items()):
        for k, n in enumerate(group):
            ax.plot(t, res[n], linewidth=1.0, color=f"C{k % 10}", label=n)
        ax.set_ylabel(unit_text(unit))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        ax.margins(x=0)
    axes[-1].set_xlabel("time (s)")
    if len(t):
        axes[-1].set_xlim(float(np.min(t)), float(np.max(t)))
    axes[0].set_title(title or res.scenario_name, fontsize=10)
    return fig
