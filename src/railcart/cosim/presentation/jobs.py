"""The jobs the CLI runs, as functions: demo, verify, simulate, error sweep.

Each writes its CSV and PNG files into an output folder, returns what it
computed and reports through ``log`` (print by default). The figures (matplotlib),
the error sweep and the verification are imported when a job needs them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from railcart.cosim.engine.fmus import ensure
from railcart.cosim.engine.master import check_step, run
from railcart.cosim.results.formats import FORMATS, format_of, json_safe
from railcart.cosim.results.report import SIGNALS, Summary, summarize
from railcart.cosim.results.result import Result
from railcart.cosim.scenarios.scenario import Scenario, ScenarioError, check_grid, load, output_file
from railcart.files import IMAGES, RESULTS, check_folder, check_outputs, write_text
from railcart.system import DEFAULT_STEP, step_of

if TYPE_CHECKING:
    from railcart.cosim.judge.error import Sweep
    from railcart.cosim.judge.verify import Verification

DEMO_SCENARIOS = ("paper_start_lifting", "full_cycle")


@dataclass
class Job:
    """Files written and results of a job."""

    output: Path
    files: list[Path] = field(default_factory=list)
    results: dict[str, Result] = field(default_factory=dict)
    summaries: dict[str, Summary] = field(default_factory=dict)
    ok: bool = True
    errors: list[str] = field(default_factory=list)  # why the job failed, one line each (the runs' messages)
    timed_out: bool = False  # a run was stopped by its timeout


def _headline(sc: Scenario) -> str:
    """The first sentence of the scenario's description."""
    text = " ".join(sc.description.split())
    head, dot, _ = text.partition(". ")
    return head + ("." if dot else "")


def _finish(res: Result, job: Job, path: Path | Sequence[Path], log, format: str | None = None, shown=(),
            csv_units: bool = False, columns=None) -> None:
    """Write the result file or files (format from the extension unless given), log what
    happened; notes already in ``shown`` (the stability warning printed before the run) are not
    repeated. A failed run's message goes to ``job.errors`` (the command line prints it on
    stderr), not to log."""
    paths = [Path(path)] if isinstance(path, (str, Path)) else [Path(p) for p in path]
    log(f"  {res.describe(message=res.ok)}")
    for p in paths:
        log(f"  writing {p} ({len(res)} rows x {len(columns or res.names)} columns)")
        job.files.append(res.write(p, format, columns, csv_units=csv_units))
        log(f"  wrote {p} ({_size(p)})")
    job.results[res.scenario_name] = res
    path = ", ".join(str(p) for p in paths)
    for note in res.notes:
        if note not in shown:
            log(f"  note: {note}")
    if res.status == "timeout":  # the message says where the run stopped
        job.ok = False
        job.timed_out = True
        job.errors.append(f"{res.message}; the {len(res)} rows up to then are in {path}")
        log(f"  the run stopped early: the {len(res)} rows up to t = {res.t_end:.6g} s are in {path}")
    elif not res.ok:
        job.ok = False
        job.errors.append(f"{res.scenario_name}: the run {res.status} at t = {res.t_end:.6g} s: "
                          f"{res.message} (the {len(res)} rows up to then are in {path})")
        log(f"  the run stopped early: the {len(res)} rows up to t = {res.t_end:.6g} s are in {path}")


def _size(path: Path) -> str:
    n = path.stat().st_size
    return f"{n / 1e6:.1f} MB" if n >= 1e5 else f"{n / 1e3:.1f} kB"


def _announce(sc: Scenario, fmus: dict[str, Path], log, step: float | None = None,
              stop_time: float | None = None) -> list[str]:
    """Log the run about to start (length, step, steps, order, FMUs) and the stability warning
    (master.check_step), before the run; returns the warnings logged. step, stop_time (s):
    the run's, if not the scenario's."""
    h = step_of(step, sc)
    T = stop_time or sc.stop_time
    n = math.ceil(T / h - 1e-9)
    every = f"every {sc.output_interval:g} s" if sc.output_interval else "every step"
    folder = next(iter(fmus.values())).parent
    log(f"  running {T:g} s at a step of {h * 1e3:g} ms ({n:,} steps, {sc.algorithm}), "
        f"recording {every}; FMUs from {folder}")
    warnings = check_step(sc, h, sc.algorithm)
    for w in warnings:
        log(f"  warning: {w}")
    return warnings


def _open_system(path: str | Path, folder: str | Path, fmu_dir: str | Path | None = None,
                 fmus: str | None = None):
    """``ssp_input.read`` for the command line: an .ssp/.ssd/folder brings its own FMUs (fmu_dir
    and fmus are refused with it); an .ssv is applied to RailCartSystem.ssp of the build fmus in
    fmu_dir (built there when missing)."""
    from railcart.cosim.scenarios import ssp_input
    from railcart.fmi import ssp as ssp_out
    from railcart.system import MODELS

    path = Path(path)
    if path.suffix.lower() != ".ssv":
        if fmu_dir is not None or fmus is not None:
            raise ssp_input.SSPError(f"{path}: an SSP runs its own FMUs; --fmu-dir and --fmus are for "
                                     "scenario files and .ssv parameter sets")
        return ssp_input.read(path, folder)
    paths = ensure(Path(fmu_dir) if fmu_dir else None, log=lambda *a: None, stale_ok=True,
                   build=fmus or "pythonfmu")
    return ssp_input.read(path, folder, base=paths[MODELS[0]].parent / ssp_out.ARCHIVE)


def simulate(scenario: str | Path | Scenario, step: float | None = None, algorithm: str | None = None,
             stop_time: float | None = None, output: str | Path | Sequence[str | Path] | None = None,
             plot: str | Path | None = None,
             fmu_dir=None, progress=None, log=print, settings: Sequence[str] = (), outputs=None,
             output_interval: float | None = None, format: str | None = None,
             summary: str | Path | None = None, check: bool = False, overwrite: bool = False,
             fmus: str | None = None, csv_units: bool = False, timeout: float | None = None,
             fmi_logging=None, fmi_log=None) -> Job:
    """One scenario: result files (default out/<name>.csv), optional overview PNG and JSON summary.

    output: a result file or several (each in the format of its extension); settings: ``--set``
    items NAME=VALUE (``railcart.cosim.scenarios.settings``); outputs: names or globs of the recorded
    columns; output_interval (s); format: csv, mat, matlab or parquet (default: from the
    output's extension, with which it must agree); csv_units: CSV titles ``name [unit]`` (default:
    the plain names, an input file of ``fmpy simulate``). Everything is validated before the FMUs
    are loaded, the output paths too (``railcart.check_outputs``: never the scenario, never one
    file for two outputs, an existing file only if it is a result, summary or image railcart
    wrote, unless overwrite).
    check: raise RunError (after writing the files) when the run failed. fmus: which build of the
    FMUs, "pythonfmu" (default) or "standalone" (the FMUs in C, build/standalone/).
    scenario may be an SSP (``.ssp``, an unpacked SSP folder, ``.ssd``): the system it describes
    on its own FMUs (fmu_dir and fmus refused), or an ``.ssv`` parameter set on RailCartSystem.ssp
    of the build (``railcart.cosim.scenarios.ssp_input``).
    progress: None (a bar on a terminal), "bar", "json", "none" (``master.run``); timeout: the run's
    wall-clock limit in s (past it: stopped, rows so far written, ``job.timed_out``);
    fmi_logging: log categories to switch on in the FMUs (empty: all; names checked against the
    FMUs' own), their messages written to fmi_log (default stderr); None: off.
    """
    from railcart.cosim.engine.watch import check_progress, check_timeout
    from railcart.cosim.scenarios import settings as _settings
    from railcart.cosim.scenarios import ssp_input

    check_progress(progress)
    timeout = check_timeout(timeout)
    if not isinstance(scenario, Scenario) and ssp_input.is_system(scenario):
        import tempfile

        with tempfile.TemporaryDirectory(prefix="railcart-ssp-") as folder:
            system = _open_system(scenario, folder, fmu_dir=fmu_dir, fmus=fmus)
            log(f"{system.path}: {ssp_input.describe(system)}")
            return simulate(system.scenario, step=step, algorithm=algorithm, stop_time=stop_time,
                            output=output, plot=plot, fmu_dir=folder, progress=progress, log=log,
                            settings=settings, outputs=outputs, output_interval=output_interval,
                            format=format, summary=summary, check=check, overwrite=overwrite,
                            csv_units=csv_units, timeout=timeout, fmi_logging=fmi_logging,
                            fmi_log=fmi_log)
    fmus = fmus or "pythonfmu"
    sc = scenario if isinstance(scenario, Scenario) else load(scenario)
    sc = _settings.apply(sc, settings, {"step": step, "stop_time": stop_time, "algorithm": algorithm,
                                        "output_interval": output_interval})
    if outputs:
        sc = _settings.apply(sc, options={"outputs": _settings.expand(outputs, _settings.columns(sc))})
    columns = None  # the result file's columns: all recorded, unless the summary or plot need more
    needed = [*(_SUMMARY_NEEDS if summary else ()), *(_PLOT_COLUMNS if plot else ())]
    extra = [c for c in dict.fromkeys(needed) if sc.outputs and c not in sc.outputs]
    if extra:  # recorded for the summary and the plot, not written into the result file
        columns = ["time", *sc.outputs]
        sc = _settings.apply(sc, options={"outputs": [*sc.outputs, *extra]})
    _check_run(sc, None, None)
    if output is None or (not isinstance(output, (str, Path)) and not list(output)):
        paths = [output_file("out", sc.name, FORMATS[format or "csv"][0])]
    else:
        paths = [Path(output)] if isinstance(output, (str, Path)) else [Path(p) for p in output]
    if plot:
        _check_image(Path(plot))
    kinds = {**{p: RESULTS for p in paths}, **({Path(summary): ("json",)} if summary else {}),
             **({Path(plot): IMAGES} if plot else {})}
    check_outputs([*[("result file", p) for p in paths], ("summary", summary), ("plot", plot)],
                        [("the scenario being run", sc.path)], overwrite, kinds)
    if isinstance(fmi_log, (str, Path)):  # a log file: never an input or another output (any text file)
        check_outputs([("--fmi-log", Path(fmi_log)), *[("result file", p) for p in paths],
                       ("summary", summary), ("plot", plot)], [("the scenario being run", sc.path)], True)
        if fmi_logging is None:
            fmi_logging = []
    fmts = [format_of(p, format) for p in paths]  # the extension and --format agree, else refused
    job = Job(paths[0].parent)
    fmu_paths = ensure(fmu_dir, log=log, stale_ok=True, build=fmus)
    if fmi_logging is not None:
        from railcart.cosim.engine.fmus import check_categories

        fmi_logging = check_categories(fmi_logging, fmu_paths.values())
    log(f"{sc.name}: {_headline(sc)}")
    shown = _announce(sc, fmu_paths, log)
    log_file = open(fmi_log, "w") if isinstance(fmi_log, (str, Path)) else None  # noqa: SIM115
    try:
        res = run(sc, fmu_dir=fmu_dir, progress=progress, fmus=fmus, timeout=timeout, fmi_logging=fmi_logging,
                  fmi_log=log_file or fmi_log)
    finally:
        if log_file is not None:
            log_file.close()
    if log_file is not None:
        job.files.append(Path(fmi_log))
        log(f"  wrote the FMUs' messages into {fmi_log}")
    res.parameters = run_parameters(sc)
    job.output = paths[0].parent
    if extra:
        log(f"  recorded also {', '.join(extra)} for the "
            + " and the ".join(w for w, on in (("summary", summary), ("plot", plot)) if on)
            + "; the result file has only the --outputs")
    for p, fmt in zip(paths, fmts):
        _finish(res, job, p, log, fmt, shown, csv_units, columns)
    s = None
    if len(res) > 1 and all(c in res for c in _SUMMARY_COLUMNS):
        s = summarize(res, sc.cart_values())
        job.summaries[sc.name] = s
        for line in s.lines():
            log(f"  {line}")
    if plot:
        from railcart.cosim.presentation import plots

        job.files.append(plots.overview(res, Path(plot)))
        log(f"  wrote {plot}")
    if summary:
        job.files.append(write_summary(Path(summary), sc, res, s, job.files, settings))
        log(f"  wrote {summary}")
    if check:
        res.raise_for_status()
    return job


def run_parameters(sc: Scenario) -> dict[str, tuple[float, str, str]]:
    """The run's parameters for a result file's data_1: the cart's (``cart.m2``, all of them, with
    unit and description) and the motors' numeric values (``travel.n_0``)."""
    from railcart.physics import parameters as par

    out = {}
    for name, value in sc.cart_values().items():
        p = par.BY_NAME.get(name)
        unit = p.unit if p and p.unit != "1" else ""
        out[f"cart.{name}"] = (float(value), unit, p.description if p else "")
    for role, d in sc.drives().items():
        if d.is_motor:
            for name, value in d.values.items():
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    out[f"{role}.{name}"] = (float(value), "", f"{role} motor parameter {name}")
        else:
            out[f"{role}.torque"] = (float(d.torque), "N.m", f"constant {role} torque")
    return out


#: columns ``report.summarize`` needs (without them: no summary)
_SUMMARY_COLUMNS = SIGNALS[:4]
#: and those it reads where they are (the stop, the brake, the energy, the swing's amplitude)
_SUMMARY_NEEDS = SIGNALS
#: columns ``plots.overview`` draws
_PLOT_COLUMNS = ("M_coupling", "v_cart", "swing_deg", "rope_length")


def write_summary(path: Path, sc: Scenario, res: Result, s: Summary | None, files=(), settings=()) -> Path:
    """The run as JSON: scenario, settings, status, rows, times, events, notes, files and the
    summary figures (``report.Summary``, SI units, angles in deg; NaN as null)."""
    import dataclasses
    import json

    data = {"scenario": sc.name, "file": sc.path, "settings": list(settings), "status": res.status,
            "ok": res.ok, "message": res.message, "algorithm": res.algorithm, "step": res.step,
            "stop_time": res.stop_time, "t_end": res.t_end, "rows": len(res), "columns": list(res.names),
            "steps": res.steps, "elapsed": res.elapsed,
            "events": [{"name": e.name, "time": e.time} for e in res.events], "notes": list(res.notes),
            "files": [str(f) for f in files],
            "summary": {**dataclasses.asdict(s), "ratio": s.ratio} if s is not None else None}
    if s is None:  # say why, never a silent null
        missing = [c for c in _SUMMARY_COLUMNS if c not in res]
        data["summary_missing"] = (f"the run recorded no {', '.join(missing)}" if missing
                                   else f"the run recorded {len(res)} row(s); the summary needs two or more")
    return write_text(path, json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n")


def _check_image(path: Path) -> None:
    """An image file matplotlib can write (by its extension), else ValueError before the run."""
    from matplotlib.backend_bases import FigureCanvasBase

    kinds = FigureCanvasBase.get_supported_filetypes()
    if path.suffix.lower().lstrip(".") not in kinds:
        raise ValueError(f"{path}: unknown image extension {path.suffix or '(none)'!r}; use one of "
                         + ", ".join("." + k for k in sorted(kinds)))


def _check_run(sc: Scenario, step: float | None, stop_time: float | None) -> None:
    """The run's time grid (arguments over the scenario's, else the master's default step)
    within scenario.MIN_STEP, MAX_STEPS and MAX_ROWS; ScenarioError naming the limit."""
    h = step_of(step, sc)
    check_grid(h, stop_time if stop_time is not None else sc.stop_time, sc.output_interval)
    if sc.output_interval is not None and sc.step is None:  # (the file's check needs its step)
        n = sc.output_interval / h
        if n < 1 - 1e-9 or abs(n - round(n)) > 1e-6:
            raise ScenarioError(f"{sc.path or sc.name}: output interval {sc.output_interval!r} s must be a "
                                f"multiple of the step {h:g} s")


DEMO_FIGURES = {"paper_start_lifting": ("fig4_coupling_torque.png", "fig5_cart_velocity.png",
                                         "fig6_swing_angle.png", "paper_start_lifting_inputs.csv"),
                "full_cycle": ("full_cycle.png",)}


def demo(output: str | Path = "out", fmu_dir=None, step: float | None = None, stop_time: float | None = None,
         progress=None, log=print, scenarios=DEMO_SCENARIOS, overwrite: bool = False) -> Job:
    """The paper's start with lifting and a full cycle: CSV, Figs. 4-6, the cycle plot, a summary.
    The output files are checked before the runs (``railcart.check_outputs``)."""
    out = Path(output)
    job = Job(out)
    scs = [load(name) for name in scenarios]
    for sc in scs:
        _check_run(sc, step, stop_time)
    inputs = [("the scenario", sc.path) for sc in scs]
    check_folder(out, "output folder", inputs)
    check_outputs([output_file(out, sc.name, ".csv") for sc in scs]
                        + [out / f for sc in scs for f in DEMO_FIGURES.get(sc.name, ())], inputs, overwrite)
    fmus = ensure(fmu_dir, log=log)
    log(f"railcart demo: writing into {out.resolve()}")
    runs = {}
    for sc in scs:
        log(f"\n{sc.name}: {_headline(sc)}")
        shown = _announce(sc, fmus, log, step, stop_time)
        res = run(sc, step=step, stop_time=stop_time, fmu_dir=fmu_dir, progress=progress)
        _finish(res, job, output_file(out, sc.name, ".csv"), log, shown=shown)
        s = summarize(res, sc.cart_values()) if len(res) > 1 else None
        if s is not None:
            job.summaries[sc.name] = s
        runs[sc.name] = (sc, res, s)
    log(f"\nwriting the figures into {out}")
    from railcart.cosim.presentation import plots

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
                 step: float = 0.01, fmu_dir=None, progress=None, log=print,
                 overwrite: bool = False) -> tuple[Job, Verification]:
    """The paper's verification (Figs. 8 and 9) with the agreement printed; F in N (default
    verify.F_DEFAULT). The output files are checked before the runs."""
    from railcart.cosim.judge import verify as _verify
    from railcart.cosim.judge.verify import F_DEFAULT, verify
    from railcart.cosim.presentation import plots

    F = F_DEFAULT if F is None else F
    check_grid(step, stop_time)
    out = Path(output)
    check_folder(out, "output folder")
    check_outputs([out / f"{_verify.scenario(F, k).name}.csv" for k in (True, False)]
                        + [out / "fig8_verification_velocity.png", out / "fig9_verification_swing.png"],
                        overwrite=overwrite)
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
                log=print, overwrite: bool = False) -> tuple[Job, Sweep]:
    """Co-simulation error against the step for both orders (steps in s, default
    error.DEFAULT_STEPS); table printed, plot written (its path checked before the runs)."""
    from railcart.cosim.judge.error import DEFAULT_STEPS, sweep
    from railcart.cosim.presentation import plots

    steps = DEFAULT_STEPS if steps is None else steps
    sc = scenario if isinstance(scenario, Scenario) else load(scenario)
    for h in steps:
        _check_run(sc, h, stop_time)
    path = output_file(output, sc.name, ".png", prefix="cosim_error_")
    out = Path(output)
    inputs = [("the scenario being run", sc.path)]
    check_folder(out, "output folder", inputs)
    check_outputs([("plot", path)], inputs, overwrite, {path: IMAGES})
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
