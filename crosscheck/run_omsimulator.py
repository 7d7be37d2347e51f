"""Run an FMU or the cart system in OMSimulator (its native CLI with a Lua script) and write the
result as a CSV.

OMSimulator is not installable from PyPI here (its package downloads binaries); docs/hosts.md
says how to build it from source. Give its CLI with ``--omsimulator`` or ``OMSIMULATOR``.
Usage, from the repository root after ``railcart build``:

    # one FMU with the cross-check input file (an OMSimulator table) and options
    OMSIMULATOR=/path/to/bin/OMSimulator python crosscheck/run_omsimulator.py fmu build/RailCart.fmu \\
        --input crosscheck/RailCart/RailCart_in.csv --options crosscheck/RailCart/RailCart_ref.opt \\
        --output RailCart_omsimulator.csv

    # the SSP with the cross-check schedule (libcosim's scenario file: time, component, variable, value)
    python crosscheck/run_omsimulator.py system build/RailCartSystem.ssp \\
        --scenario crosscheck/RailCartSystem/libcosim_scenario.json --stop-time 2.5 \\
        --output RailCartSystem_omsimulator.csv

Columns: ``time`` and every input and output OMSimulator records (``instance.variable`` for
the system, ``variable`` for one FMU). Rows: per communication point, for one FMU the values
before OMSimulator passes the new inputs (what fmpy records), for the system those after the
exchange and the schedule's values (what railcart's master records); OMSimulator writes both.
The system's result holds every ``--every``-th point.

How OMSimulator is driven, and why:
- the FMU's inputs come from the input file as an OMSimulator table component (CSV),
  connected to the FMU's inputs; the table samples at each communication point (a discrete
  value: the row at that time, else the row before; crosscheck/README.md);
- OMSimulator adds its step up (t += h) and steps until t >= the target: ``stepUntil`` is
  given the target minus half a step, so that rounding never adds a step (with h = 1 ms its
  1000th step ends at 0.99999999999990 s, and a target of 1.0 s would take one more);
- the schedule's values are set between two ``stepUntil`` calls: they apply to the step
  that starts at the entry's time, as in libcosim and ecos;
- the tolerance of a single FMU is given to fmi2SetupExperiment (``oms_setTolerance``); the
  system keeps its SSP's (the org.openmodelica annotation: the cart's default_tolerance).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

INSTALL_HINT = ("OMSimulator not found: give --omsimulator or set OMSIMULATOR=/path/to/bin/OMSimulator "
                "(built from source as docs/hosts.md, section 'OMSimulator', says; its PyPI package "
                "cannot install here)")


def omsimulator(arg: str | None) -> Path:
    """The OMSimulator CLI from the argument or $OMSIMULATOR; exits with the install hint."""
    text = arg or os.environ.get("OMSIMULATOR")
    if not text:
        sys.exit(INSTALL_HINT)
    exe = Path(text)
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        sys.exit(f"{exe} is not an executable file. {INSTALL_HINT}")
    return exe


def lua_string(s: str | Path) -> str:
    return json.dumps(str(s))  # a JSON string is a valid Lua string literal for these paths


def read_options(path: Path) -> dict[str, float]:
    out = {}
    for line in Path(path).read_text().splitlines():
        if "," in line:
            k, v = line.split(",", 1)
            out[k.strip()] = float(v)
    return out


def input_names(path: Path) -> list[str]:
    with Path(path).open(newline="") as f:
        header = next(csv.reader(f))
    return [h.strip().strip('"') for h in header[1:]]


def fmu_script(fmu: Path, table: Path, opt: dict, result: Path, tmp: Path) -> str:
    start, stop, step, tol = opt["StartTime"], opt["StopTime"], opt["StepSize"], opt["RelTol"]
    lines = [f"oms_setTempDirectory({lua_string(tmp)})",
             'oms_newModel("case")',
             'oms_addSystem("case.root", oms_system_wc)',
             f'oms_addSubModel("case.root.fmu", {lua_string(fmu)})',
             f'oms_addSubModel("case.root.input", {lua_string(table)})']
    lines += [f'oms_addConnection("case.root.input.{n}", "case.root.fmu.{n}")' for n in input_names(table)]
    lines += [f'oms_setResultFile("case", {lua_string(result)})',
              f'oms_setStartTime("case", {start!r})',
              f'oms_setStopTime("case", {stop!r})',
              f'oms_setFixedStepSize("case.root", {step!r})',
              f'oms_setTolerance("case.root", {tol!r})',
              'oms_instantiate("case")',
              'oms_initialize("case")',
              f'oms_stepUntil("case", {stop - step / 2!r})',
              'oms_terminate("case")',
              'oms_delete("case")']
    return "\n".join(lines) + "\n"


def system_script(ssp: Path, events: list[dict], stop: float, step: float, result: Path, tmp: Path) -> str:
    """Import the SSP, step to each schedule entry, set its values, step on to the stop time."""
    lines = [f"oms_setTempDirectory({lua_string(tmp)})",
             f"local model, status = oms_importFile({lua_string(ssp)})",
             'if status ~= oms_status_ok then error("oms_importFile failed") end',
             'local system = model .. "." .. model',  # the SSP's model and system share the name
             f"oms_setResultFile(model, {lua_string(result)})",
             f"oms_setStopTime(model, {stop!r})",
             "oms_instantiate(model)",
             "oms_initialize(model)"]
    by_time: dict[float, list[dict]] = {}
    for e in events:
        by_time.setdefault(float(e["time"]), []).append(e)
    for t in sorted(by_time):
        if t >= stop:
            continue
        lines.append(f"oms_stepUntil(model, {t - step / 2!r})")
        for e in by_time[t]:
            setter = "oms_setInteger" if isinstance(e["value"], int) else "oms_setReal"
            name = f'{e["model"]}.{e["variable"]}'
            lines.append(f"{setter}(system .. {lua_string('.' + name)}, {e['value']!r})")
    lines += [f"oms_stepUntil(model, {stop - step / 2!r})", "oms_terminate(model)", "oms_delete(model)"]
    return "\n".join(lines) + "\n"


def run_script(exe: Path, script: str, work: Path) -> str:
    """Run a Lua script in the OMSimulator CLI; exits with its log if it reports an error."""
    work.mkdir(parents=True, exist_ok=True)
    path = work / "run.lua"
    path.write_text(script)
    proc = subprocess.run([str(exe), str(path)], cwd=work, capture_output=True, text=True)
    log = proc.stdout + proc.stderr
    (work / "omsimulator.log").write_text(log)
    errors = [line for line in log.splitlines() if line.startswith("error:")]
    if proc.returncode != 0 or errors:
        sys.exit(f"OMSimulator ({exe}) failed (exit {proc.returncode}):\n{log[-4000:]}")
    return log


def read_result(path: Path, prefix: str, every: int = 1,
                last: bool = False) -> tuple[list[str], list[list[float]]]:
    """OMSimulator's CSV, names without ``prefix``: per communication point the first row
    (before the new inputs: what fmpy records) or, ``last``, the last one (after the new inputs
    and the schedule's values: what railcart's master records); every ``every``-th point.

    OMSimulator writes two rows per communication point (before and after passing the new
    inputs), one more when ``stepUntil`` starts again, and at the end of ``stepUntil`` a row
    labelled with its target (earlier than the time reached, written before the schedule's
    values are set): rows earlier than the last one are dropped."""
    with Path(path).open(newline="") as f:
        rows = [r for r in csv.reader(f) if r]
    names = [h.strip().strip('"') for h in rows[0]]
    keep = [i for i, n in enumerate(names) if i == 0 or n.startswith(prefix)]
    points: list[list[float]] = []
    for row in rows[1:]:
        t = float(row[0])
        values = [float(row[i]) for i in keep]
        if points and t < points[-1][0]:
            continue  # stepUntil's label of its target
        if points and t == points[-1][0]:
            if last:
                points[-1] = values
            continue
        points.append(values)
    cols = ["time"] + [names[i][len(prefix):] for i in keep[1:]]
    if every > 1:
        points = [r for k, r in enumerate(points) if k % every == 0 or k == len(points) - 1]
    return cols, points


def write_csv(path: Path, columns: list[str], rows: list[list[float]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as f:
        f.write(",".join(f'"{c}"' for c in columns) + "\n")
        for r in rows:
            f.write(",".join(repr(x) for x in r) + "\n")


def fmu(args) -> None:
    exe = omsimulator(args.omsimulator)
    work = Path(args.work or tempfile.mkdtemp(prefix="railcart-oms-"))
    raw = work / "result.csv"
    opt = read_options(Path(args.options))
    run_script(exe, fmu_script(Path(args.path).resolve(), Path(args.input).resolve(), opt, raw.resolve(),
                               (work / "temp").resolve()), work)
    cols, rows = read_result(raw, "case.root.fmu.")
    write_csv(Path(args.output), cols, rows)
    print(f"wrote {args.output}: {len(rows)} rows")
    if not args.work:
        shutil.rmtree(work, ignore_errors=True)


def system(args) -> None:
    exe = omsimulator(args.omsimulator)
    work = Path(args.work or tempfile.mkdtemp(prefix="railcart-oms-"))
    raw = work / "result.csv"
    events = json.loads(Path(args.scenario).read_text())["events"] if args.scenario else []
    ssp = Path(args.path).resolve()
    model = ssp.stem
    run_script(exe, system_script(ssp, events, args.stop_time, args.step, raw.resolve(),
                                  (work / "temp").resolve()), work)
    cols, rows = read_result(raw, f"{model}.{model}.", args.every, last=True)
    write_csv(Path(args.output), cols, rows)
    print(f"wrote {args.output}: {len(rows)} rows")
    if not args.work:
        shutil.rmtree(work, ignore_errors=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--omsimulator", help="the OMSimulator CLI (default: $OMSIMULATOR)")
    sub = ap.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fmu", help="one FMU with an input file and an options file")
    f.add_argument("path")
    f.add_argument("--input", required=True, help="cross-check input file (CSV, time first)")
    f.add_argument("--options", required=True, help="cross-check options file (StartTime, StopTime, "
                   "StepSize, RelTol)")
    f.add_argument("--output", required=True)
    f.add_argument("--work", help="keep OMSimulator's script, log and raw result here")
    f.set_defaults(func=fmu)
    s = sub.add_parser("system", help="an SSP archive, optionally with a schedule")
    s.add_argument("path")
    s.add_argument("--scenario", help="the schedule as libcosim's scenario JSON "
                   "(crosscheck/RailCartSystem/libcosim_scenario.json)")
    s.add_argument("--stop-time", type=float, required=True, help="s")
    s.add_argument("--step", type=float, default=1e-3, help="the SSP's communication step, s (default 1e-3)")
    s.add_argument("--every", type=int, default=1, help="keep every n-th communication point")
    s.add_argument("--output", required=True)
    s.add_argument("--work", help="keep OMSimulator's script, log and raw result here")
    s.set_defaults(func=system)
    args = ap.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
