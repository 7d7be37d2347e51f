"""FMUComplianceChecker on the cross-check cases (outside the CI suite: run it by name).

    FMUCHECK=/path/to/fmuCheck.linux64 python -m pytest tests/hosts_fmuchecker.py -s

FMUComplianceChecker is built from source (docs/hosts.md, section "FMUComplianceChecker"), so
CI does not run it (``python -m pytest`` collects test_*.py only). Run by name without
FMUCHECK, every test fails with the install hint (nothing is skipped).

It checks the modelDescription and runs the FMU as co-simulation with the input file. It
passes no tolerance to fmi2SetupExperiment and sets no parameter, so the cart integrates at
its default_tolerance (1e-6): the tight check is against fmpy's API at that tolerance, the
band against the stored reference (made at 1e-9).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv
from test_crosscheck_inputs import OLD_STYLE
from test_hosts import CASES, CC, assert_band, assert_tight, case_columns, compare, options, table

INSTALL_HINT = ("FMUComplianceChecker not found: set FMUCHECK=/path/to/fmuCheck.linux64 (built from "
                "source as docs/hosts.md, section 'FMUComplianceChecker', says)")
FMU_TOLERANCE = 1e-6  # the cart's default_tolerance: the checker defines no tolerance


@pytest.fixture(scope="module")
def checker() -> Path:
    exe = os.environ.get("FMUCHECK")
    if not exe:
        pytest.fail(INSTALL_HINT)
    if not (Path(exe).is_file() and os.access(exe, os.X_OK)):
        pytest.fail(f"FMUCHECK={exe} is not an executable file. {INSTALL_HINT}")
    return Path(exe)


def check(checker: Path, fmu: Path, case: str, input_file: Path, out: Path) -> str:
    opt = options(case)
    log = out.with_suffix(".log")
    proc = subprocess.run([str(checker), "-k", "cs", "-h", repr(opt["StepSize"]), "-s", repr(opt["StopTime"]),
                           "-n", "0", "-l", "3", "-i", str(input_file), "-o", str(out), "-e", str(log),
                           "-t", str(out.parent), str(fmu)], capture_output=True, text=True, timeout=900)
    text = log.read_text() if log.exists() else ""
    assert proc.returncode == 0, proc.stdout + proc.stderr + text
    return text


def fmpy_result(fmu: Path, case: str, input_file: Path) -> dict:
    opt = options(case)
    return table(simulate_fmu(str(fmu), start_time=opt["StartTime"], stop_time=opt["StopTime"],
                              output_interval=opt["StepSize"], relative_tolerance=FMU_TOLERANCE,
                              input=read_csv(str(input_file)), output=case_columns(case)))


@pytest.mark.parametrize("case", CASES)
def test_fmu_in_fmuchecker(case, checker, fmu_dir, tmp_path):
    fmu, inp = fmu_dir / f"{case}.fmu", CC / case / f"{case}_in.csv"
    log = check(checker, fmu, case, inp, tmp_path / "out.csv")
    assert "0 Warning(s)\n\t0 Error(s)" in log, log
    res = table(read_csv(str(tmp_path / "out.csv")))
    cols = [c for c in case_columns(case) if c in res]  # the checker writes outputs only
    assert res["time"][-1] == pytest.approx(options(case)["StopTime"])
    assert_tight(compare(f"FMUComplianceChecker {case}", res, fmpy_result(fmu, case, inp), cols,
                         options(case)["StepSize"]))
    assert_band("FMUComplianceChecker", res, CC / case / f"{case}_ref.csv", cols)


@pytest.mark.parametrize("case", CASES)
def test_old_input_files_are_read_one_step_late(case, checker, fmu_dir, tmp_path):
    fmu, old = fmu_dir / f"{case}.fmu", tmp_path / f"{case}_in.csv"
    old.write_text(OLD_STYLE[case])
    check(checker, fmu, case, old, tmp_path / "out.csv")
    res = table(read_csv(str(tmp_path / "out.csv")))
    cols = [c for c in case_columns(case) if c in res]
    cmp = compare(f"FMUComplianceChecker {case}, old input", res, fmpy_result(fmu, case, old), cols,
                  options(case)["StepSize"])
    print(cmp)
    assert not cmp.ok, str(cmp)
