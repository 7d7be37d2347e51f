"""The jobs the CLI runs, as functions: demo, verify, simulate, error sweep.

Each writes its CSV and PNG files into an output folder, returns what it
computed and reports through ``log`` (print by default). The figures (matplotlib),
the error sweep and the verification are imported when a job needs them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from .fmus import ensure
from .master import DEFAULT_STEP, run
from .report import Summary, summarize
from .result import Result
from .scenario import Scenario, check_grid, load, output_file

if TYPE_CHECKING:
    from .error import Sweep
    from .verify import Verification

DEMO_SCENARIOS = ("paper_start_lifting", "full_cycle")


@dataclass
class Job:
    """Files written and results of a job."""

    output: Path
    files: list[Path] = field(default_factory=list)
    results: dict[str, Result] = field(default_factory=dict)
    summaries: dict[str, Summary] = field(default_factory=dict)
    ok: bool = True


def _headline(sc: Scenario) -> str:
    """The first sentence of the scenario's description."""
    text = " ".join(sc.description.split())
    head, dot, _ = text.partition(". ")
    return head + ("." if dot else "")


def _finish(res: Result, job: Job, csv: Path, log) -> None:
    job.files.append(res.to_csv(csv))
    job.results[res.scenario_name] = res
    log(f"  {res.describe()}")
    log(f"  wrote {csv}")
    for note in res.notes:
        log(f"  note: {note}")
    if not res.ok:
        job.ok = False
        log(f"  the run stopped early: the {len(res)} rows up to t = {res.t_end:.6g} s are in {csv}")


def simulate(scenario: str | Path | Scenario, step: float | None = None, algorithm: str | None = None,
             stop_time: float | None = None, output: str | Path | None = None, plot: str | Path | None = None,
             fmu_dir=None, progress=None, log=print) -> Job:
    """One scenario: CSV (default out/<name>.csv), optional overview PNG, summary printed."""
    sc = scenario if isinstance(scenario, Scenario) else load(scenario)
    _check_run(sc, step, stop_time)
    csv = Path(output) if output else output_file("out", sc.name, ".csv")
    job = Job(csv.parent)
    ensure(fmu_dir, log=log, stale_ok=True)
    log(f"{sc.name}: {_headline(sc)}")
    res = run(sc, step=step, algorithm=algorithm, stop_time=stop_time, fmu_dir=fmu_dir, progress=progress)
    _finish(res, job, csv, log)
    if len(res) > 1 and "M_coupling" in res and "swing_deg" in res:
        s = summarize(res, sc.cart_values())
        job.summaries[sc.name] = s
        for line in s.lines():
            log(f"  {line}")
    if plot:
        from . import plots

        job.files.append(plots.overview(res, Path(plot)))
        log(f"  wrote {plot}")
    return job


def _check_run(sc: Scenario, step: float | None, stop_time: float | None) -> None:
    """The run's time grid (arguments over the scenario's, else the master's default step)
    within scenario.MIN_STEP, MAX_STEPS and MAX_ROWS; ScenarioError naming the limit."""
    check_grid(step if step is not None else sc.step or DEFAULT_STEP,
               stop_time if stop_time is not None else sc.stop_time, sc.output_interval)


def demo(output: str | Path = "out", fmu_dir=None, step: float | None = None, stop_time: float | None = None,
         progress=None, log=print, scenarios=DEMO_SCENARIOS) -> Job:
    """The paper's start with lifting and a full cycle: CSV, Figs. 4-6, the cycle plot, a summary."""
    out = Path(output)
    job = Job(out)
    scs = [load(name) for name in scenarios]
    for sc in scs:
        _check_run(sc, step, stop_time)
    ensure(fmu_dir, log=log)
    log(f"railcart demo: writing into {out.resolve()}")
    runs = {}
    for sc in scs:
        h = step or sc.step or DEFAULT_STEP
        log(f"\n{sc.name} ({sc.stop_time if stop_time is None else stop_time:g} s, step {h * 1e3:g} ms, "
            f"{sc.algorithm}): {_headline(sc)}")
        res = run(sc, step=step, stop_time=stop_time, fmu_dir=fmu_dir, progress=progress)
        _finish(res, job, output_file(out, sc.name, ".csv"), log)
        s = summarize(res, sc.cart_values()) if len(res) > 1 else None
        if s is not None:
            job.summaries[sc.name] = s
        runs[sc.name] = (sc, res, s)
    from . import plots

    if "paper_start_lifting" in runs and runs["paper_start_lifting"][2] is not None:
        _, res, s = runs["paper_start_lifting"]
        job.files += [plots.fig4_coupling_torque(res, s, out / "fig4_coupling_torque.png"),
                      plots.fig5_cart_velocity(res, s, out / "fig5_cart_velocity.png"),
                      plots.fig6_swing_angle(res, s, out / "fig6_swing_angle.png")]
        job.files.append(res.write_inputs_csv(out / "paper_start_lifting_inputs.csv"))
    if "full_cycle" in runs and runs["full_cycle"][2] is not None:
        _, res, s = runs["full_cycle"]
        job.files.append(plots.full_cycle(res, s, out / "full_cycle.png"))
    log("\nSummary")
    for name, (_, res, s) in runs.items():
        log(f"  {name}:")
        for line in (s.lines() if s else [res.describe()]):
            log(f"    {line}")
    log("\nfiles:")
    for f in job.files:
        log(f"  {f}")
    return job


def verification(output: str | Path = "out", F: float | None = None, stop_time: float = 20.0,
                 step: float = 0.01, fmu_dir=None, progress=None, log=print) -> tuple[Job, Verification]:
    """The paper's verification (Figs. 8 and 9) with the agreement printed; F in N (default
    verify.F_DEFAULT)."""
    from . import plots
    from .verify import F_DEFAULT, verify

    F = F_DEFAULT if F is None else F
    check_grid(step, stop_time)
    out = Path(output)
    job = Job(out)
    ensure(fmu_dir, log=log)
    log(f"railcart verify: 6-DOF RailCart.fmu against the classical 2-DOF model (Eq. 13), "
        f"{stop_time:g} s; writing into {out.resolve()}")
    ver = verify(F, stop_time, step, fmu_dir=fmu_dir, progress=progress)
    for key, res in ver.runs.items():
        _finish(res, job, output_file(out, res.scenario_name, ".csv"), lambda *a: None)
        job.results[key] = res
    job.files += [plots.fig8_verification_velocity(ver, out / "fig8_verification_velocity.png"),
                  plots.fig9_verification_swing(ver, out / "fig9_verification_swing.png")]
    for line in ver.lines():
        log(f"  {line}")
    log("files:")
    for f in job.files:
        log(f"  {f}")
    job.ok = all(r.ok for r in ver.runs.values())
    return job, ver


def error_sweep(scenario: str | Path | Scenario = "paper_start_lifting", steps=None,
                stop_time: float | None = 5.0, output: str | Path = "out", fmu_dir=None, progress=False,
                log=print) -> tuple[Job, Sweep]:
    """Co-simulation error against the step for both orders (steps in s, default
    error.DEFAULT_STEPS); table printed, plot written."""
    from . import plots
    from .error import DEFAULT_STEPS, sweep

    steps = DEFAULT_STEPS if steps is None else steps
    sc = scenario if isinstance(scenario, Scenario) else load(scenario)
    for h in steps:
        _check_run(sc, h, stop_time)
    path = output_file(output, sc.name, ".png", prefix="cosim_error_")
    out = Path(output)
    job = Job(out)
    ensure(fmu_dir, log=log, stale_ok=True)
    log(f"co-simulation error of {sc.name} over the first {stop_time or sc.stop_time:g} s, steps "
        + ", ".join(f"{h * 1e3:g}" for h in steps) + " ms")
    sw = sweep(sc, steps, stop_time=stop_time, fmu_dir=fmu_dir, progress=progress,
               log=lambda m: log("  " + m))
    log(sw.table())
    log("stability limits: " + ", ".join(f"{k} {v * 1e3:.3g} ms" for k, v in sw.limits.items()))
    job.files.append(plots.error_vs_step(sw, path, DEFAULT_STEP))
    log(f"wrote {path}")
    return job, sw
