"""OMSimulator on the cross-check cases (outside the CI suite: run it by name).

    OMSIMULATOR=/path/to/bin/OMSimulator python -m pytest tests/hosts_omsimulator.py -s

OMSimulator cannot be installed from PyPI here and takes about ten minutes to build from
source (docs/hosts.md, section "OMSimulator"), so CI does not run it: ``python -m pytest``
collects test_*.py only and this file is not one. Run by name without OMSIMULATOR, every test
fails with the install hint (nothing is skipped).

Checks, as in tests/test_hosts.py (tight against the same computation by the reference host;
fmpy's band against the stored reference):
- both FMUs with the input files (an OMSimulator table) against fmpy's API;
- the SSP with the schedule against railcart's master in **Gauss-Seidel** order: OMSimulator's
  fixed-step master passes the outputs along the dependency graph the modelDescriptions
  declare (cart.dq -> motor.w -> motor.M -> cart.M, the motors' torques depend directly on
  w), so the cart gets the torque of the speed at the same communication point; against the
  Jacobi order the deviation is far outside the tolerance;
- the SSP from OMSimulator's command line as shipped (no schedule) up to the first switch;
- the old input files (a repeated time row at each switch) are read one step late.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv
from test_crosscheck_inputs import OLD_STYLE
from test_hosts import (
    CASES,
    CC,
    SYSTEM_DIR,
    assert_band,
    assert_tight,
    case_columns,
    compare,
    options,
    table,
)

import railcart.cosim as cosim
from railcart.fmi import ssp
from railcart.system import DEFAULT_STEP

RUNNER = CC / "run_omsimulator.py"
STOP = 2.5  # s, the system case
FIRST_SWITCH = 1.0  # s: the shipped SSP runs without schedule up to here


def _runner():
    spec = importlib.util.spec_from_file_location("run_omsimulator", RUNNER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def oms() -> Path:
    exe = os.environ.get("OMSIMULATOR")
    if not exe:
        pytest.fail(_runner().INSTALL_HINT)
    if not (Path(exe).is_file() and os.access(exe, os.X_OK)):
        pytest.fail(f"OMSIMULATOR={exe} is not an executable file. {_runner().INSTALL_HINT}")
    return Path(exe)


def run(oms: Path, *args, cwd: Path | None = None) -> None:
    proc = subprocess.run([sys.executable, str(RUNNER), "--omsimulator", str(oms), *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def fmpy_result(fmu: Path, case: str, input_file: Path) -> dict:
    opt = options(case)
    return table(simulate_fmu(str(fmu), start_time=opt["StartTime"], stop_time=opt["StopTime"],
                              output_interval=opt["StepSize"], relative_tolerance=opt["RelTol"],
                              input=read_csv(str(input_file)), output=case_columns(case)))


@pytest.fixture(scope="module")
def master(fmu_dir) -> dict:
    sc = cosim.load(SYSTEM_DIR / "RailCartSystem.toml")
    return {alg: table(cosim.run(sc, algorithm=alg, fmu_dir=fmu_dir, build=False).raise_for_status())
            for alg in ("gauss-seidel", "jacobi")}


def system_columns(fmu_dir: Path) -> tuple[list[str], dict]:
    from fmpy import read_model_description

    cart = [v.name for v in read_model_description(str(fmu_dir / "RailCart.fmu")).modelVariables
            if v.causality == "output"]
    motor = [f"{r}.{v.name}" for r in ("travel", "hoist")
             for v in read_model_description(str(fmu_dir / "MotorCharacteristic.fmu")).modelVariables
             if v.causality in ("input", "output")]
    cols = cart + motor + ["M1", "M2", "M1st", "M2st"]
    return cols, {c: (c if "." in c else f"cart.{c}") for c in cols}


@pytest.mark.parametrize("case", CASES)
def test_fmu_in_omsimulator(case, oms, fmu_dir, tmp_path):
    out = tmp_path / f"{case}_omsimulator.csv"
    run(oms, "fmu", fmu_dir / f"{case}.fmu", "--input", CC / case / f"{case}_in.csv",
        "--options", CC / case / f"{case}_ref.opt", "--output", out)
    res, opt = table(read_csv(str(out))), options(case)
    assert res["time"][-1] == pytest.approx(opt["StopTime"])
    ref = fmpy_result(fmu_dir / f"{case}.fmu", case, CC / case / f"{case}_in.csv")
    assert_tight(compare(f"OMSimulator {case}", res, ref, case_columns(case), opt["StepSize"]))
    assert_band("OMSimulator", res, CC / case / f"{case}_ref.csv", case_columns(case))


def test_system_in_omsimulator_is_gauss_seidel(oms, fmu_dir, master, tmp_path):
    out = tmp_path / "RailCartSystem_omsimulator.csv"
    run(oms, "system", fmu_dir / ssp.ARCHIVE, "--scenario", SYSTEM_DIR / "libcosim_scenario.json",
        "--stop-time", STOP, "--every", 10, "--output", out)
    res = table(read_csv(str(out)))
    cols, rename = system_columns(fmu_dir)
    assert res["time"][-1] == pytest.approx(STOP)
    assert_tight(compare("OMSimulator RailCartSystem.ssp", res, master["gauss-seidel"], cols, DEFAULT_STEP,
                         rename=rename.get))
    cart = [c for c in cols if "." not in c and c not in ("M1", "M2", "M1st", "M2st")]
    assert_band("OMSimulator", res, SYSTEM_DIR / "RailCartSystem_gs.csv", cart, rename=rename.get)
    jacobi = compare("OMSimulator vs master jacobi", res, master["jacobi"], ["q[1]", "dq[1]", "q[5]"],
                     DEFAULT_STEP, rename=rename.get)
    assert all(w[0] > 100 for w in jacobi.worst), str(jacobi)


def test_shipped_ssp_from_the_command_line(oms, fmu_dir, master, tmp_path):
    """``OMSimulator RailCartSystem.ssp`` as a user starts it: the SSP's own step and
    parameter set; --tolerance replaces the SSP's (the CLI's default is 1e-4)."""
    raw = tmp_path / "cli.csv"
    proc = subprocess.run([str(oms), str(fmu_dir / ssp.ARCHIVE), f"--stopTime={FIRST_SWITCH!r}",
                           "--tolerance=1e-06", f"--resultFile={raw}", f"--tempDir={tmp_path}"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=900)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "error:" not in log, log
    cols, rows = _runner().read_result(raw, f"{ssp.SYSTEM_NAME}.{ssp.SYSTEM_NAME}.", last=True)
    res = {n: np.array([r[i] for r in rows]) for i, n in enumerate(cols)}
    keep = res["time"] < FIRST_SWITCH - DEFAULT_STEP / 2  # the CLI ends with a step of 1e-13 s to 1.0 s
    res = {n: x[keep] for n, x in res.items()}
    ref = {n: x[master["gauss-seidel"]["time"] < FIRST_SWITCH - DEFAULT_STEP / 2]
           for n, x in master["gauss-seidel"].items()}
    names, rename = system_columns(fmu_dir)
    cmp = compare("OMSimulator CLI RailCartSystem.ssp", res, ref, names, DEFAULT_STEP, rename=rename.get)
    assert cmp.rows == 100, cmp  # the master's rows (every 10th step) before 1 s
    assert_tight(cmp)


@pytest.mark.parametrize("case", CASES)
def test_old_input_files_are_read_one_step_late(case, oms, fmu_dir, tmp_path):
    """The files as they were (a repeated time row at each switch): OMSimulator's table applies
    the switch one step later than fmpy."""
    old = tmp_path / f"{case}_in.csv"
    old.write_text(OLD_STYLE[case])
    out = tmp_path / "old.csv"
    run(oms, "fmu", fmu_dir / f"{case}.fmu", "--input", old, "--options", CC / case / f"{case}_ref.opt",
        "--output", out)
    res = table(read_csv(str(out)))
    ref = fmpy_result(fmu_dir / f"{case}.fmu", case, old)
    cmp = compare(f"OMSimulator {case}, old input", res, ref, case_columns(case), options(case)["StepSize"])
    print(cmp)
    assert not cmp.ok, str(cmp)
