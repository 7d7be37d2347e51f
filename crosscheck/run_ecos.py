"""Run an FMU or an SSP in ecos (the native C++ host of PyPI's ecospy) and write the result as a CSV.

``ecos simulate`` takes an FMU or an SSP, a parameter set of the SSP, a scenario file
(time events) and a CSV configuration; it has no input file. This script prepares
what a cross-check case needs, runs the ``ecos`` binary (printing the command line) and
converts its CSV (``iterations, time, <instance>::<variable>[REAL], ...``, values with
6 decimals) into the cross-check format. From the repository root after ``railcart build``:

    # the cart system: SSP archive, its parameter set, the schedule, every 10th step
    python crosscheck/run_ecos.py system build/RailCartSystem.ssp --parameter-set defaults \
        --scenario crosscheck/RailCartSystem/ecos_scenario.xml \
        --csv-config crosscheck/RailCartSystem/ecos_csv.xml \
        --stop-time 2.5 --step 0.001 --output RailCartSystem_ecos.csv

    # one FMU with the cross-check input file and options
    python crosscheck/run_ecos.py fmu build/RailCart.fmu --input crosscheck/RailCart/RailCart_in.csv \
        --options crosscheck/RailCart/RailCart_ref.opt --set default_tolerance=1e-9 \
        --output RailCart_ecos.csv

For one FMU the script writes, in the work folder (``--work``, default a temporary one),
an unpacked SSP with that FMU and a parameter set "defaults" (the ``--set`` values and
the inputs at the start time, set in initialization mode) and an ecos scenario with the
input file's values at each communication point (``host_files.input_actions``):
ecos applies neither parameters nor inputs of a bare FMU otherwise.

ecos runs while ``time + step <= stopTime`` with the time summed step by step, so a stop
time that is a multiple of the step can lose the last step to rounding: the script
passes ``stopTime + step/2``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path


def ecos_binary() -> Path:
    """The ecos executable bundled with ecospy; exits with what to do when it cannot run."""
    try:
        import ecospy
    except ImportError:
        sys.exit("ecospy is not installed: pip install ecospy (and on Debian: apt-get install -y libtbb12)")
    exe = Path(ecospy.__file__).parent / "binaries" / "ecos"
    if not exe.is_file():
        sys.exit(f"ecospy has no bundled ecos binary at {exe}")
    if not os.access(exe, os.X_OK):
        sys.exit(f"{exe} is not executable (pip installs it without the run bit): "
                 f"chmod +x {exe} {exe.with_name('proxyfmu')}")
    return exe


def read_ecos_csv(path: Path, prefix: bool) -> tuple[list[str], list[list[str]]]:
    """(columns, rows) of an ecos CSV: ``time`` then ``instance.variable`` (or ``variable``)."""
    lines = [line.rstrip("\n") for line in path.read_text().splitlines() if line.strip()]
    header = [h.strip() for h in lines[0].split(", ")]
    cols, keep = [], []
    for k, h in enumerate(header):
        if h == "iterations":
            continue
        if h == "time":
            cols.append("time")
        else:
            inst, _, rest = h.partition("::")
            var = rest.rsplit("[", 1)[0]
            cols.append(f"{inst}.{var}" if prefix else var)
        keep.append(k)
    rows = []
    for line in lines[1:]:
        cells = [c.strip() for c in line.split(", ")]
        if len(cells) != len(header):
            sys.exit(f"{path}: a row has {len(cells)} cells for {len(header)} columns (a String "
                     "variable with commas? log only numbers: --csv-config)")
        rows.append([cells[k] for k in keep])
    return cols, rows


def write_csv(path: Path, cols: list[str], rows: list[list[str]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as f:
        f.write(",".join(f'"{c}"' for c in cols) + "\n")
        for r in rows:
            f.write(",".join(r) + "\n")


def simulate(ssp: Path, work: Path, step: float, stop: float, parameter_set: str | None,
             scenario: Path | None, csv_config: Path | None) -> Path:
    exe = ecos_binary()
    cmd = [str(exe), "simulate", "--path", str(ssp), "--stopTime", repr(stop + step / 2),
           "--stepSize", repr(step), "--noParallel"]
    if parameter_set:
        cmd += ["--parameterSet", parameter_set]
    if scenario:
        cmd += ["--scenarioConfig", str(scenario)]
    if csv_config:
        cmd += ["--csvConfig", str(csv_config)]
    print("$ (cd " + str(work) + " && " + " ".join(cmd) + ")", flush=True)
    started = time.perf_counter()
    res = subprocess.run(cmd, cwd=work, capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"ecos exited with {res.returncode}:\n{res.stdout[-4000:]}\n{res.stderr[-4000:]}")
    out = work / f"{ssp.stem}.csv"  # ecos names its CSV after the SSP's stem, in its working folder
    if not out.is_file():
        sys.exit(f"ecos wrote no {out}:\n{res.stdout[-4000:]}\n{res.stderr[-4000:]}")
    log = (res.stdout + res.stderr).splitlines()
    for line in [x for x in log if "[error]" in x or "[warning]" in x]:
        print(line)
    print(f"ecos: done in {time.perf_counter() - started:.1f} s", flush=True)
    return out


def system(args) -> None:
    import host_files


    ssp = Path(args.path).resolve()
    work = Path(args.work or tempfile.mkdtemp(prefix="railcart_ecos_")).resolve()
    work.mkdir(parents=True, exist_ok=True)
    csv_config = Path(args.csv_config).resolve() if args.csv_config else None
    if csv_config is None:  # every number of every component (no Strings: see host_files.ecos_csv_config)
        csv_config = work / "csv_config.xml"
        csv_config.write_bytes(host_files.ecos_csv_config(_numeric_variables(ssp), args.every))
    out = simulate(ssp, work, args.step, args.stop_time, args.parameter_set,
                   Path(args.scenario).resolve() if args.scenario else None, csv_config)
    cols, rows = read_ecos_csv(out, prefix=True)
    write_csv(Path(args.output), cols, rows)
    print(f"wrote {args.output} ({len(rows)} rows)")


def _numeric_variables(ssp: Path) -> dict[str, list[str]]:
    """Component -> Real/Integer/Boolean variables of its FMU (from the SSD and the FMUs inside)."""
    from xml.etree import ElementTree as ET

    from fmpy import read_model_description

    tmp = Path(tempfile.mkdtemp(prefix="railcart_ssp_"))
    try:
        if ssp.is_dir():
            root = ssp
        else:
            with zipfile.ZipFile(ssp) as z:
                z.extractall(tmp)
            root = tmp
        ssd = ET.parse(root / "SystemStructure.ssd").getroot()
        out = {}
        for comp in ssd.iter("{http://ssp-standard.org/SSP1/SystemStructureDescription}Component"):
            md = read_model_description(str(root / comp.get("source")))
            out[comp.get("name")] = [v.name for v in md.modelVariables
                                     if v.type in ("Real", "Integer", "Boolean")
                                     and v.causality in ("input", "output", "parameter")]
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def fmu(args) -> None:
    import host_files
    from fmpy import read_model_description
    from fmpy.util import read_ref_opt_file

    from railcart.cosim.scenarios.address import parse_value
    from railcart.fmi import ssp as ssp_mod

    opt = read_ref_opt_file(args.options) if args.options else {}
    start = float(opt.get("StartTime", 0.0))
    stop = float(args.stop_time or opt["StopTime"])
    step = float(args.step or opt["StepSize"])
    if start != 0.0:
        sys.exit("ecos: only start time 0 is supported by this script")
    path = Path(args.path).resolve()
    md = read_model_description(str(path))
    instance = args.instance
    initial, actions = ({}, [])
    if args.input:
        initial, actions = host_files.input_actions(path, args.input, start, stop, step, instance)
    for item in args.set or []:
        name, _, text = item.partition("=")
        initial[name] = parse_value(text)
    work = Path(args.work or tempfile.mkdtemp(prefix="railcart_ecos_")).resolve()
    folder = work / md.modelName
    shutil.rmtree(folder, ignore_errors=True)
    ssp_mod.single(path, instance, initial).write(folder)
    scenario = None
    if actions:
        scenario = work / "scenario.xml"
        scenario.write_bytes(host_files.ecos_scenario(actions, name=f"{md.modelName} inputs"))
    numbers = [v.name for v in md.modelVariables if v.type in ("Real", "Integer", "Boolean")
               and v.causality in ("input", "output")]
    csv_config = work / "csv_config.xml"
    csv_config.write_bytes(host_files.ecos_csv_config({instance: numbers}))
    out = simulate(folder, work, step, stop, ssp_mod.PARAMETER_SET if initial else None, scenario, csv_config)
    cols, rows = read_ecos_csv(out, prefix=False)
    write_csv(Path(args.output), cols, rows)
    print(f"wrote {args.output} ({len(rows)} rows)")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="mode", required=True)
    s = sub.add_parser("system", help="an SSP archive or folder")
    s.add_argument("path")
    s.add_argument("--stop-time", type=float, required=True)
    s.add_argument("--step", type=float, required=True)
    s.add_argument("--parameter-set", help="SSP parameter set to apply (e.g. defaults)")
    s.add_argument("--scenario", help="ecos scenario file (XML)")
    s.add_argument("--csv-config", help="ecos CSV configuration (XML); default: every number, every step")
    s.add_argument("--every", type=int, default=1, help="log every N-th step (without --csv-config)")
    s.add_argument("--work", help="folder to run ecos in (default: a new temporary folder)")
    s.add_argument("--output", required=True)
    s.set_defaults(func=system)
    f = sub.add_parser("fmu", help="one FMU with an input file (FMI cross-check rules)")
    f.add_argument("path")
    f.add_argument("--input")
    f.add_argument("--options")
    f.add_argument("--stop-time", type=float)
    f.add_argument("--step", type=float)
    f.add_argument("--instance", default="instance")
    f.add_argument("--set", action="append", metavar="VAR=VALUE", help="start value (e.g. a parameter)")
    f.add_argument("--work")
    f.add_argument("--output", required=True)
    f.set_defaults(func=fmu)
    args = ap.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
