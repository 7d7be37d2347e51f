"""Write the generated files of the cross-check folder (run from the repository root).

    python crosscheck/regenerate.py                        # host files of RailCartSystem/ (needs build/)
    python crosscheck/regenerate.py --references system    # and the system's references (master)
    python crosscheck/regenerate.py --references all       # and the FMUs' references (fmpy) too
    python crosscheck/regenerate.py --references MotorCharacteristic   # or one FMU case's reference

Input files of the FMU cases, from INPUTS below and the case's StepSize (<case>_ref.opt):
  RailCart/RailCart_in.csv                the cart's torques and brakes
  MotorCharacteristic/MotorCharacteristic_in.csv   the motor's speed and contactor
  Every switch is a short ramp inside one communication step, so that every importer reads
  the same value at every communication point (switch_rows; crosscheck/README.md).

Host files, from code (railcart.fmi.ssp, host_files.py) and RailCartSystem/RailCartSystem.toml:
  RailCartSystem/OspSystemStructure.xml   the cart system for libcosim, FMUs from ../../build/
  RailCartSystem/libcosim_scenario.json   the scenario's schedule as libcosim events
  RailCartSystem/ecos_scenario.xml        the same for ecos (--scenarioConfig)
  RailCartSystem/ecos_csv.xml             what ecos logs (--csvConfig): numbers, every 10th step
  RailCartSystem/RailCartSystem_ref.opt   options of the system case

References (--references system: the first two; all: the four; a case name: its one):
  RailCartSystem/RailCartSystem_ref.csv        railcart's master, Jacobi (the hosts' order)
  RailCartSystem/RailCartSystem_gs.csv         railcart's master, Gauss-Seidel (docs/hosts.md)
  RailCart/RailCart_ref.csv                    fmpy simulate, as fmu_src/RailCart/readme.md says
  MotorCharacteristic/MotorCharacteristic_ref.csv   fmpy simulate (fmu_src/MotorCharacteristic/readme.md)

tests/test_hosts.py checks that the input and host files are what this script writes.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SYSTEM = HERE / "RailCartSystem"
SCENARIO = SYSTEM / "RailCartSystem.toml"
EVERY = 10  # the reference's output interval over the communication step
CASES = ("RailCart", "MotorCharacteristic")

#: The FMU cases' inputs: per input either its start value and switches (t s, new value), each
#: taking effect at the communication point t, or the breakpoints (t s, value) of a
#: piecewise-linear course. Units: N.m (M1, M2, M1st, M2st), rad/s (w), 1 (direction).
INPUTS = {
    "RailCart": {  # lifting; hoist stopped and braked at 8 s; travel off and braked at 12 s
        "M1": {"start": 1400.0, "switches": [(12.0, 0.0)]},
        "M2": {"start": 10006.2, "switches": [(8.0, 0.0)]},
        "M1st": {"start": 0.0, "switches": [(12.0, 3000.0)]},
        "M2st": {"start": 0.0, "switches": [(8.0, 20000.0)]},
    },
    "MotorCharacteristic": {  # speed ramp 0 -> 2.4 rad/s, off at 8 s, plugging from 9 s to -2.4 rad/s
        "w": {"points": [(0.0, 0.0), (8.0, 2.4), (9.0, 2.4), (17.0, -2.4)]},
        "direction": {"start": 1, "switches": [(8.0, 0), (9.0, -1)]},
    },
}
#: a switch of a continuous input ramps from t - RAMP[0] h to t - RAMP[1] h: no communication
#: point within 0.4 h of a change, whatever rounding an importer's time has
RAMP = (0.6, 0.4)


def switch_rows(t: float, step: float, discrete: bool) -> tuple[float, float]:
    """(start, end) of the ramp (s) by which an input switches so that the new value applies
    from the communication point t on, in every importer.

    The value at every communication point is then one number: no time row repeats, and the
    left and right limits agree (FMUComplianceChecker, PyFMI and OMSimulator take the first of
    repeated rows, fmpy the last). A continuous input ramps strictly inside the step before t.
    A discrete one (fmpy: variability discrete) must change exactly at t: fmpy makes every
    change of a discrete input a communication point of its own when the FMU can handle
    variable steps (ours can). Hosts that add up their time (FMUComplianceChecker, OMSimulator)
    reach t exactly only if the step is a power of two: required here for discrete inputs."""
    k = round(t / step)
    if abs(t - k * step) > 1e-9 * max(1.0, abs(t)):
        raise ValueError(f"switch at {t} s is not a communication point of step {step} s")
    if not discrete:
        return t - RAMP[0] * step, t - RAMP[1] * step
    if math.frexp(step)[0] != 0.5:
        raise ValueError(f"a discrete input switches at a communication point: the step {step} s must be "
                         "a power of two (e.g. 0.0625 s) so that every importer reaches that time exactly")
    return t - step / 2, t


def input_rows(case: str, fmu: Path) -> str:
    """The input file of a case (CSV: time first, unquoted names) from INPUTS and its options."""
    import numpy as np
    from fmpy import read_model_description

    opt = read_options(HERE / case / f"{case}_ref.opt")
    step, start, stop = opt["StepSize"], opt["StartTime"], opt["StopTime"]
    by_name = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    courses = {}
    for name, spec in INPUTS[case].items():
        var = by_name[name]
        if var.causality != "input":
            raise ValueError(f"{case}: {name} is not an input of {fmu.name}")
        if "points" in spec:
            courses[name] = [(float(t), float(v)) for t, v in spec["points"]]
            continue
        value, pts = spec["start"], [(start, spec["start"])]
        for t, new in spec["switches"]:
            a, b = switch_rows(t, step, var.variability == "discrete")
            pts += [(a, value), (b, new)]
            value = new
        courses[name] = [*pts, (stop, value)]
    times = sorted({t for pts in courses.values() for t, _ in pts})
    names = list(courses)
    lines = [",".join(["time", *names])]
    for t in times:
        row = [_num(t)]
        for name in names:
            tp, vp = zip(*courses[name])
            v = float(np.interp(t, tp, vp))
            row.append(str(int(round(v))) if by_name[name].type == "Integer" else _num(v))
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def _num(x: float) -> str:
    return f"{x:.12g}"


def read_options(path: Path) -> dict[str, float]:
    from fmpy.util import read_ref_opt_file

    return {k: float(v) for k, v in read_ref_opt_file(str(path)).items()}


def host_files(fmu_dir: Path) -> dict[Path, bytes]:
    """Generated file -> content; fmu_dir: the FMUs to read (variables, defaults) from.

    The OSP file refers to the FMUs of build/ relative to its own folder (../../build/),
    wherever fmu_dir is."""
    import host_files

    import railcart.cosim as cosim
    from railcart.fmi import ssp
    from railcart.system import MODELS, OPERATING_STATE, PARTS

    sc = cosim.load(SCENARIO)
    initial, actions = host_files.schedule_actions(sc)
    if initial != OPERATING_STATE:
        raise ValueError(f"{SCENARIO}: the entries at t = 0 give {initial}; the shipped system structures "
                         f"start in system.OPERATING_STATE = {OPERATING_STATE}")
    fmus = {m: Path(fmu_dir) / f"{m}.fmu" for m in MODELS}
    inputs = {HERE / case / f"{case}_in.csv": input_rows(case, fmus[case]).encode() for case in CASES}
    system = ssp.cart_system(fmus)
    system.step = sc.step
    osp_path = SYSTEM / "OspSystemStructure.xml"
    rel = {p.name: f"../../build/{p.model}.fmu" for p in PARTS}
    columns = {}
    for c in system.components:
        from fmpy import read_model_description

        md = read_model_description(str(c.fmu))
        columns[c.name] = [v.name for v in md.modelVariables if v.type in ("Real", "Integer", "Boolean")
                           and v.causality in ("input", "output")]
    opt = (f"StartTime, 0.0\nStopTime, {sc.stop_time!r}\nStepSize, {sc.step!r}\n"
           f"RelTol, {_tolerance(system)!r}\n")
    return {
        **inputs,
        osp_path: system.osp(rel),
        SYSTEM / "libcosim_scenario.json": host_files.libcosim_scenario(
            actions, end=1e6, description=f"schedule of {SCENARIO.name} (crosscheck/regenerate.py)").encode(),
        SYSTEM / "ecos_scenario.xml": host_files.ecos_scenario(actions, name=sc.name),
        SYSTEM / "ecos_csv.xml": host_files.ecos_csv_config(columns, EVERY),
        SYSTEM / "RailCartSystem_ref.opt": opt.encode(),
    }


def _tolerance(system) -> float:
    """The cart's relative tolerance in the system runs: its default_tolerance (no host sets one)."""
    return float(next(v.value for v in system.component("cart").values if v.name == "default_tolerance"))


def references(fmu_dir: Path, dest: Path = HERE, which: str = "all") -> None:
    """Rerun reference results into dest (default: this folder). which: "system" (the master's
    two), "all" (those and the FMU cases'), or one FMU case (RailCart, MotorCharacteristic)."""
    import railcart.cosim as cosim

    if which in ("system", "all"):
        sc = cosim.load(SCENARIO)
        (dest / SYSTEM.name).mkdir(parents=True, exist_ok=True)
        for alg, name in (("jacobi", "RailCartSystem_ref.csv"), ("gauss-seidel", "RailCartSystem_gs.csv")):
            res = cosim.run(sc, algorithm=alg, fmu_dir=fmu_dir, build=False).raise_for_status()
            write_reference(res, dest / SYSTEM.name / name)
            print(f"wrote {dest / SYSTEM.name / name}: {res.describe()}")
    for model in CASES:
        if which in ("all", model):
            out = dest / model / f"{model}_ref.csv"
            out.parent.mkdir(parents=True, exist_ok=True)
            subprocess.run(reference_command(model, fmu_dir, out), check=True)
            print(f"wrote {out}")


def reference_command(model: str, fmu_dir: Path, out: Path) -> list[str]:
    """The ``fmpy simulate`` command that makes an FMU case's reference, from its options file."""
    from fmpy import read_model_description

    opt = read_options(HERE / model / f"{model}_ref.opt")
    fmu = Path(fmu_dir) / f"{model}.fmu"
    md = read_model_description(str(fmu))
    outs = [v.name for v in md.modelVariables if v.type == "Real" and v.causality == "output"]
    extra = []
    if model == "RailCart":
        # the Python reference integrator (scipy Radau), not the default compiled RODAS4:
        # the faster path is checked against it
        extra = ["--start-values", "solver", "1"]
    else:
        outs = ["w", "direction", *outs]
    return [sys.executable, "-m", "fmpy.cli", "simulate", str(fmu),
            "--input-file", str(HERE / model / f"{model}_in.csv"),
            "--start-time", repr(opt["StartTime"]), "--stop-time", repr(opt["StopTime"]),
            "--output-interval", repr(opt["StepSize"]), "--relative-tolerance", repr(opt["RelTol"]),
            *extra, "--output-file", str(out), "--output-variables", *outs]


def write_reference(res, path: Path) -> None:
    """The master's result in the cross-check CSV format: quoted names, time first."""
    names = list(res.names)
    with path.open("w") as f:
        f.write(",".join(f'"{n}"' for n in names) + "\n")
        for row in res.table:
            f.write(",".join(repr(float(row[n])) for n in names) + "\n")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu-dir", default=str(ROOT / "build"), help="where RailCart.fmu and "
                    "MotorCharacteristic.fmu are (default: build/)")
    ap.add_argument("--references", choices=("system", "all", *CASES), help="also rerun reference results: "
                    "the system's (railcart's master), all (also the FMU cases', fmpy) or one FMU case's")
    args = ap.parse_args(argv)
    fmu_dir = Path(args.fmu_dir)
    for path, data in host_files(fmu_dir).items():
        path.write_bytes(data)
        print(f"wrote {path}")
    if args.references:
        references(fmu_dir, which=args.references)


if __name__ == "__main__":
    main()
