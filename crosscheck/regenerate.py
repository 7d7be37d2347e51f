"""Write the generated files of the cross-check folder (run from the repository root).

    python crosscheck/regenerate.py                        # host files of RailCartSystem/ (needs build/)
    python crosscheck/regenerate.py --references system    # and the system's references (master)
    python crosscheck/regenerate.py --references all       # and the FMUs' references (fmpy) too

Host files, from code (railcart.fmi.ssp) and RailCartSystem/RailCartSystem.toml:
  RailCartSystem/OspSystemStructure.xml   the cart system for libcosim, FMUs from ../../build/
  RailCartSystem/libcosim_scenario.json   the scenario's schedule as libcosim events
  RailCartSystem/ecos_scenario.xml        the same for ecos (--scenarioConfig)
  RailCartSystem/ecos_csv.xml             what ecos logs (--csvConfig): numbers, every 10th step
  RailCartSystem/RailCartSystem_ref.opt   options of the system case

References (--references system: the first two; all: the four):
  RailCartSystem/RailCartSystem_ref.csv        railcart's master, Jacobi (the hosts' order)
  RailCartSystem/RailCartSystem_gs.csv         railcart's master, Gauss-Seidel (docs/hosts.md)
  RailCart/RailCart_ref.csv                    fmpy simulate, as fmu_src/RailCart/readme.md says
  MotorCharacteristic/MotorCharacteristic_ref.csv   fmpy simulate (fmu_src/MotorCharacteristic/readme.md)

tests/test_hosts.py checks that the host files are what this script writes.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SYSTEM = HERE / "RailCartSystem"
SCENARIO = SYSTEM / "RailCartSystem.toml"
EVERY = 10  # the reference's output interval over the communication step


def host_files(fmu_dir: Path) -> dict[Path, bytes]:
    """Generated file -> content; fmu_dir: the FMUs to read (variables, defaults) from.

    The OSP file refers to the FMUs of build/ relative to its own folder (../../build/),
    wherever fmu_dir is."""
    import railcart.cosim as cosim
    from railcart.fmi import ssp

    sc = cosim.load(SCENARIO)
    initial, actions = ssp.schedule_actions(sc)
    if initial != ssp.OPERATING_STATE:
        raise ValueError(f"{SCENARIO}: the entries at t = 0 give {initial}; the shipped system structures "
                         f"start in ssp.OPERATING_STATE = {ssp.OPERATING_STATE}")
    fmus = {m: Path(fmu_dir) / f"{m}.fmu" for m in ssp.MODELS}
    system = ssp.cart_system(fmus)
    system.step = sc.step
    osp_path = SYSTEM / "OspSystemStructure.xml"
    rel = {p.name: f"../../build/{p.model}.fmu" for p in ssp.PARTS}
    columns = {}
    for c in system.components:
        from fmpy import read_model_description

        md = read_model_description(str(c.fmu))
        columns[c.name] = [v.name for v in md.modelVariables if v.type in ("Real", "Integer", "Boolean")
                           and v.causality in ("input", "output")]
    opt = (f"StartTime, 0.0\nStopTime, {sc.stop_time!r}\nStepSize, {sc.step!r}\n"
           f"RelTol, {_tolerance(system)!r}\n")
    return {
        osp_path: system.osp(rel),
        SYSTEM / "libcosim_scenario.json": ssp.libcosim_scenario(
            actions, end=1e6, description=f"schedule of {SCENARIO.name} (crosscheck/regenerate.py)").encode(),
        SYSTEM / "ecos_scenario.xml": ssp.ecos_scenario(actions, name=sc.name),
        SYSTEM / "ecos_csv.xml": ssp.ecos_csv_config(columns, EVERY),
        SYSTEM / "RailCartSystem_ref.opt": opt.encode(),
    }


def _tolerance(system) -> float:
    """The cart's relative tolerance in the system runs: its default_tolerance (no host sets one)."""
    return float(next(v.value for v in system.component("cart").values if v.name == "default_tolerance"))


def references(fmu_dir: Path, dest: Path = HERE, fmus: bool = True) -> None:
    """Rerun the reference results into dest (default: this folder); fmus: those of the FMUs too."""
    import railcart.cosim as cosim

    sc = cosim.load(SCENARIO)
    (dest / SYSTEM.name).mkdir(parents=True, exist_ok=True)
    for alg, name in (("jacobi", "RailCartSystem_ref.csv"), ("gauss-seidel", "RailCartSystem_gs.csv")):
        res = cosim.run(sc, algorithm=alg, fmu_dir=fmu_dir, build=False).raise_for_status()
        write_reference(res, dest / SYSTEM.name / name)
        print(f"wrote {dest / SYSTEM.name / name}: {res.describe()}")
    if not fmus:
        return
    from fmpy import read_model_description

    for model, extra in (("RailCart", ["--stop-time", "20", "--output-interval", "0.05",
                                       "--relative-tolerance", "1e-9",
                                       # the Python reference integrator (scipy Radau), not the
                                       # default compiled RODAS4: the faster path is checked against it
                                       "--start-values", "solver", "1"]),
                         ("MotorCharacteristic", [])):
        fmu = fmu_dir / f"{model}.fmu"
        md = read_model_description(str(fmu))
        outs = [v.name for v in md.modelVariables if v.type == "Real" and v.causality == "output"]
        if model == "MotorCharacteristic":
            outs = ["w", "direction", *outs]
        (dest / model).mkdir(parents=True, exist_ok=True)
        out = dest / model / f"{model}_ref.csv"
        cmd = [sys.executable, "-m", "fmpy.cli", "simulate", str(fmu),
               "--input-file", str(HERE / model / f"{model}_in.csv"), *extra,
               "--output-file", str(out), "--output-variables", *outs]
        subprocess.run(cmd, check=True)
        print(f"wrote {out}")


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
    ap.add_argument("--references", choices=("system", "all"), help="also rerun the reference results: "
                    "the system's (railcart's master) or all (also the FMUs', fmpy)")
    args = ap.parse_args(argv)
    fmu_dir = Path(args.fmu_dir)
    for path, data in host_files(fmu_dir).items():
        path.write_bytes(data)
        print(f"wrote {path}")
    if args.references:
        references(fmu_dir, fmus=args.references == "all")


if __name__ == "__main__":
    main()
