"""The cross-check input files read alike in every importer (crosscheck/README.md).

An input file is sampled at the communication points. Importers differ where a value jumps at
a communication point (a repeated time row): fmpy and fmusim take the value after the jump,
FMUComplianceChecker, PyFMI and OMSimulator's table the first row, i.e. the value before it
(one step late); FMUComplianceChecker and OMSimulator also add up their time, so they land a
few ulps beside t_k. The shipped files switch by short ramps between communication points
(crosscheck/regenerate.py: switch_rows), and every reading below must agree at every t_k.
The readers follow the importers' sources: fmpy 0.3 (fmpy.simulation.Input),
FMUComplianceChecker 2.0.4 (src/FMI2/fmi2_input_reader.c), OMSimulator 3.0 (ComponentTable.cpp),
PyFMI 2 (TrajectoryLinearInterpolation at numpy.linspace times).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.simulation import Input
from fmpy.util import read_csv

ROOT = Path(__file__).resolve().parents[1]
CC = ROOT / "crosscheck"
CASES = ("RailCart", "MotorCharacteristic")
#: the switches as the files had them before (a repeated time row at the communication point)
OLD_STYLE = {
    "RailCart": "time,M1,M2,M1st,M2st\n0,1400,10006.2,0,0\n8,1400,10006.2,0,0\n8,1400,0,0,20000\n"
                "12,1400,0,0,20000\n12,0,0,3000,20000\n20,0,0,3000,20000\n",
    "MotorCharacteristic": "time,w,direction\n0,0,1\n8,2.4,1\n8,2.4,0\n9,2.4,0\n9,2.4,-1\n17,-2.4,-1\n",
}


def _regenerate():
    spec = importlib.util.spec_from_file_location("crosscheck_regenerate", CC / "regenerate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def options(case: str) -> dict[str, float]:
    return _regenerate().read_options(CC / case / f"{case}_ref.opt")


# ---- the importers' readings ---------------------------------------------------------------------
def fmpy_value(t_rows, col, t, discrete, after_event):
    v, _ = Input.interpolate(time=t, t=t_rows, table=col.reshape(1, -1), discrete=discrete,
                             after_event=after_event)
    return float(np.asarray(v).ravel()[0])


def first_row_value(t_rows, col, t, discrete):
    """FMUComplianceChecker and OMSimulator's table: the first row at or after t; a discrete
    input takes that row if its time equals t, else the row before; a continuous one is
    interpolated between the row before and that row."""
    if t <= t_rows[0]:
        return float(col[0])
    if t >= t_rows[-1]:
        return float(col[-1])
    i2 = int(np.searchsorted(t_rows, t, side="left"))
    if discrete:
        return float(col[i2] if t_rows[i2] == t else col[i2 - 1])
    lam = (t - t_rows[i2 - 1]) / (t_rows[i2] - t_rows[i2 - 1])
    return float(col[i2 - 1] * (1.0 - lam) + col[i2] * lam)


def readings(path: Path, fmu: Path, start: float, stop: float, step: float) -> dict[str, dict]:
    """Per input: reader -> the values it sets at the communication points t_k, k = 0 .. n-1."""
    signals = read_csv(str(path))
    by_name = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    t_rows = np.asarray(signals["time"], float)
    n = int(round((stop - start) / step))
    exact = [start + k * step for k in range(n)]  # fmpy
    added, t = [], start  # FMUComplianceChecker, OMSimulator: t += h
    for _ in range(n):
        added.append(t)
        t += step
    spaced = list(np.linspace(start, stop, n + 1)[:-1])  # PyFMI
    out = {}
    for name in signals.dtype.names[1:]:
        col = np.asarray(signals[name], float)
        discrete = by_name[name].variability == "discrete"
        loop = [fmpy_value(t_rows, col, t, discrete, True) for t in exact]
        out[name] = {
            # fmpy sets the inputs before each doStep "after event", in initialization "before"
            "fmpy": loop,
            "fmpy initialization": [fmpy_value(t_rows, col, start, discrete, False), *loop[1:]],
            "FMUComplianceChecker/OMSimulator": [first_row_value(t_rows, col, t, discrete) for t in added],
            "PyFMI": [float(np.interp(t, t_rows, col)) for t in spaced],
        }
    return out


def disagreements(read: dict[str, dict], exact_discrete: set[str]) -> list[str]:
    """Inputs and readers whose values differ from fmpy's anywhere."""
    out = []
    for name, by_reader in read.items():
        ref = np.asarray(by_reader["fmpy"])
        scale = float(np.max(np.abs(ref))) or 1.0
        tol = 0.0 if name in exact_discrete else 1e-12 * scale
        for reader, values in by_reader.items():
            d = np.abs(np.asarray(values) - ref)
            if np.max(d) > tol:
                k = int(np.argmax(d))
                out.append(f"{name}: {reader} differs by {d[k]:.3g} at step {k}")
    return out


def discrete_inputs(fmu: Path) -> set[str]:
    return {v.name for v in read_model_description(str(fmu)).modelVariables
            if v.causality == "input" and v.variability == "discrete"}


# ---- tests ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("case", CASES)
def test_every_importer_reads_the_same_inputs(case, fmu_dir):
    fmu, opt = fmu_dir / f"{case}.fmu", options(case)
    read = readings(CC / case / f"{case}_in.csv", fmu, opt["StartTime"], opt["StopTime"], opt["StepSize"])
    assert not disagreements(read, discrete_inputs(fmu))
    t_rows = read_csv(str(CC / case / f"{case}_in.csv"))["time"]
    assert np.all(np.diff(t_rows) > 0), "a time row repeats"


@pytest.mark.parametrize("case", CASES)
def test_the_old_files_read_differently(case, fmu_dir, tmp_path):
    """The check above tells the old files apart: FMUComplianceChecker and OMSimulator read
    their switches one step late. (numpy.interp, PyFMI's reader, is undefined for repeated
    abscissae; the numpy here happens to take the last row.)"""
    fmu, opt = fmu_dir / f"{case}.fmu", options(case)
    path = tmp_path / f"{case}_in.csv"
    path.write_text(OLD_STYLE[case])
    read = readings(path, fmu, opt["StartTime"], opt["StopTime"], opt["StepSize"])
    bad = disagreements(read, discrete_inputs(fmu))
    assert any("FMUComplianceChecker" in b for b in bad), bad


@pytest.mark.parametrize("case", CASES)
def test_fmpy_takes_no_extra_communication_point(case, fmu_dir):
    """fmpy steps to every input event of an FMU that can vary its step (ours can): the files'
    events (changes of discrete inputs) lie on the grid, so fmpy keeps the grid."""
    fmu, opt = fmu_dir / f"{case}.fmu", options(case)
    md = read_model_description(str(fmu))
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    events = Input.findEvents(read_csv(str(CC / case / f"{case}_in.csv")), md)
    events = events[np.isfinite(events)]
    k = (events - opt["StartTime"]) / opt["StepSize"]
    assert np.allclose(k, np.round(k), rtol=0, atol=1e-9), f"events off the grid: {events}"


@pytest.mark.parametrize("case", CASES)
def test_the_switches_take_effect_at_their_times(case, fmu_dir):
    """The value after each switch is set from the switch's communication point on."""
    regen = _regenerate()
    fmu, opt = fmu_dir / f"{case}.fmu", options(case)
    read = readings(CC / case / f"{case}_in.csv", fmu, opt["StartTime"], opt["StopTime"], opt["StepSize"])
    for name, spec in regen.INPUTS[case].items():
        values = read[name]["fmpy"]
        for t, new in spec.get("switches", []):
            k = round((t - opt["StartTime"]) / opt["StepSize"])
            assert values[k] == new and values[k - 1] != new, (name, t)


def test_a_discrete_switch_needs_a_binary_step():
    regen = _regenerate()
    assert regen.switch_rows(8.0, 0.0625, discrete=True) == (7.96875, 8.0)
    assert regen.switch_rows(8.0, 0.05, discrete=False) == pytest.approx((7.97, 7.98))
    with pytest.raises(ValueError, match="power of two"):
        regen.switch_rows(8.0, 0.05, discrete=True)
    with pytest.raises(ValueError, match="not a communication point"):
        regen.switch_rows(8.01, 0.05, discrete=False)
