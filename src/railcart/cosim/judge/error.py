"""Co-simulation error: a master run against the monolithic reference, and its change with the step.

Error of a signal x: max over the common time points of |x_cosim - x_ref|, divided
by the range (max - min) of x_ref over the run, so 0.01 is 1 % of the signal's swing.

``TOLERANCE`` is the documented agreement at the default step (1 ms) for drives with
the paper's linear characteristics, both coupling orders. Measured over the whole
shipped runs (reference every 5 ms; the start transient of the paper's case also
every 1 ms, where Jacobi's M_coupling error is 0.0196):

    scenario              order          M_coupling  v_cart   swing_deg  rope_length
    paper_start_lifting   gauss-seidel   0.0033      0.0005   0.0002     0.00003
                          jacobi         0.0145      0.0019   0.0007     0.0001
    start_lowering        gauss-seidel   0.0032      0.0005   0.0002     0.00003
                          jacobi         0.0143      0.0019   0.0006     0.0001
    full_cycle (Kloss)    gauss-seidel   0.025       0.007    0.0002     0.00003
                          jacobi         0.078       0.022    0.0007     0.0001

Remeasured on 2026-12-16 after the efficiency switch became continuous (motor.N_SMOOTH),
every 1 ms over the whole run (``railcart error NAME --steps 1 --stop-time T``):
paper_start_lifting gauss-seidel 0.0066 / 0.00066 / 0.00023 / 0.000026, jacobi 0.0196 /
0.0020 / 0.00071 / 0.000096; full_cycle gauss-seidel 0.027 / 0.0072 / 0.00019 / 0.000028,
jacobi 0.079 / 0.022 / 0.00062 / 0.000084 (M_coupling / v_cart / swing_deg / rope_length).

The catalogue motors of full_cycle (Kloss's formula, started direct on line) have a
slope dM/dw about 20 times the soft linear drive's: the torque held over a step then
errs by more. At 1 ms the cart speed exceeds TOLERANCE in the start (at 0.44 s:
Gauss-Seidel 1.4 times, 3.7 mm/s; Jacobi 4.4 times) and with Jacobi the coupling
torque too (2.6 times). The error falls in proportion to the step: at 0.5 ms it is
half (measured over the first 2 s, both orders; ``railcart error full_cycle``), so
Gauss-Seidel at 0.5 ms keeps this case within TOLERANCE. The swing and the rope
length stay within TOLERANCE in every case.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from railcart.cosim.engine.master import run
from railcart.cosim.judge.reference import reference
from railcart.cosim.results.result import Result
from railcart.cosim.scenarios.scenario import Scenario

#: the signals compared with the monolithic reference (relative to their range)
COMPARED = ("M_coupling", "v_cart", "swing_deg", "rope_length")
#: documented tolerance at the default step (Gauss-Seidel and Jacobi, linear characteristics), relative
#: to the signal's range over the run (see the module docstring for the measured values)
TOLERANCE = {"M_coupling": 0.03, "v_cart": 0.005, "swing_deg": 0.005, "rope_length": 0.005}
DEFAULT_STEPS = (5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2)  # s


def common_rows(a: Result, b: Result) -> tuple[np.ndarray, np.ndarray]:
    """Row indices of a and b at the same times (within 1e-9 s)."""
    ta, tb = a.time, b.time
    j = np.searchsorted(tb, ta - 1e-9)
    j = np.minimum(j, len(tb) - 1)
    hit = np.abs(tb[j] - ta) <= 1e-9
    return np.flatnonzero(hit), j[hit]


def compare(result: Result, ref: Result, signals=COMPARED) -> dict[str, float]:
    """Relative error of each signal (see module docstring); inf where the run failed first."""
    ia, ib = common_rows(result, ref)
    out = {}
    for name in signals:
        if name not in result or name not in ref:
            continue
        x, y = result[name][ia], ref[name][ib]
        span = float(np.ptp(ref[name])) or 1.0
        err = float(np.max(np.abs(x - y))) / span if len(ia) else math.inf
        out[name] = err if np.all(np.isfinite(x)) else math.inf
    if not result.ok or len(ia) == 0 or result.t_end < ref.t_end - 1e-9:
        out = {k: math.inf for k in signals if k in ref}
    return out


def within_tolerance(errors: dict[str, float], tolerance=None) -> list[str]:
    """Signals whose error exceeds the tolerance (empty: all within)."""
    tol = tolerance or TOLERANCE
    return [f"{k}: {v:.3g} > {tol[k]:.3g}" for k, v in errors.items() if k in tol and not v <= tol[k]]


@dataclass
class Point:
    """One run of the sweep."""

    step: float
    algorithm: str
    errors: dict[str, float]
    status: str
    message: str = ""
    elapsed: float = 0.0


@dataclass
class Sweep:
    """Errors over step sizes for both orders, with the stability limits of the drives."""

    scenario: str
    stop_time: float
    points: list[Point] = field(default_factory=list)
    limits: dict[str, float] = field(default_factory=dict)  # algorithm -> stable step limit (s)

    def series(self, algorithm: str, signal: str) -> tuple[np.ndarray, np.ndarray]:
        pts = [p for p in self.points if p.algorithm == algorithm]
        return np.array([p.step for p in pts]), np.array([p.errors.get(signal, math.nan) for p in pts])

    def table(self, tolerance=None) -> str:
        """The errors in percent of each signal's range, one row per run; the last column is "ok"
        only for a run that finished within the tolerance (default TOLERANCE), else what exceeds it
        (``M_coupling 17.9 % > 3 %``) or how the run ended."""
        tol = tolerance or TOLERANCE
        names = list(COMPARED)
        lines = ["error in % of the signal's range; tolerance: "
                 + ", ".join(f"{n} {percent(tol[n])}" for n in names if n in tol),
                 f"{'step ms':>8} {'algorithm':<13}" + "".join(f"{n:>13}" for n in names) + "  verdict"]
        for p in sorted(self.points, key=lambda p: (p.algorithm, p.step)):
            errs = "".join(f"{percent(p.errors.get(n, math.nan)):>13}" for n in names)
            lines.append(f"{p.step * 1e3:8.3g} {p.algorithm:<13}{errs}  {verdict(p, tol)}")
        return "\n".join(lines)


def percent(x: float) -> str:
    """A fraction as a percentage of three digits: 0.179 -> '17.9 %'; 'inf', 'nan' as they are."""
    return f"{x * 100:.3g} %" if math.isfinite(x) else str(x)


def verdict(p: Point, tolerance=None) -> str:
    """'ok' for a run that finished within the tolerance, else what exceeds it or how it ended."""
    tol = tolerance or TOLERANCE
    if p.status != "ok":
        return p.status + (f" ({p.message[:70]})" if p.message else "")
    over = [f"{k} {percent(v)} > {percent(tol[k])}" for k, v in p.errors.items()
            if k in tol and not v <= tol[k]]
    return "exceeds the tolerance: " + ", ".join(over) if over else "ok"


def sweep(scenario: Scenario, steps=DEFAULT_STEPS, algorithms=("gauss-seidel", "jacobi"),
          stop_time: float | None = None, fmu_dir=None, progress=None, log=None) -> Sweep:
    """Coupling error against the reference for each step and order.

    The reference is recorded at the smallest step (every step is a multiple of it)
    and recomputed only when a run's condition entries fire at other times.
    """
    from railcart.cosim.engine import stability

    t_end = float(stop_time or scenario.stop_time)
    h_ref = min(steps)
    for h in steps:
        if abs(h / h_ref - round(h / h_ref)) > 1e-6:
            raise ValueError(f"step {h:g} s is not a multiple of the smallest step {h_ref:g} s")
    drives = scenario.drives()
    tr = drives["travel"].coupling() if "travel" in drives else None
    ho = drives["hoist"].coupling() if "hoist" in drives else None
    lim = stability.limit(scenario.cart_values(), tr, ho)
    out = Sweep(scenario.name, t_end, limits={"gauss-seidel": lim.gauss_seidel, "jacobi": lim.jacobi})
    refs: dict[tuple, Result] = {}
    for alg in algorithms:
        for h in steps:
            res = run(scenario, step=h, algorithm=alg, stop_time=t_end, fmu_dir=fmu_dir, progress=progress)
            conds = {e.name for e in scenario.schedule if e.when is not None}
            key = tuple(sorted((e.name, round(e.time, 9)) for e in res.events if e.name in conds))
            if key not in refs:
                refs[key] = reference(scenario, h_ref, stop_time=t_end, events=dict(key))
            errs = compare(res, refs[key])
            out.points.append(Point(h, alg, errs, res.status, res.message, res.elapsed))
            if log:  # progress only: the errors are in the table
                log(f"{alg:>12} h = {h * 1e3:5.3g} ms: {res.status} in {res.elapsed:.1f} s")
    return out
