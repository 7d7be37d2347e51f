"""RailCart.fmu as a user's tool sees it: fmpy validate, simulate, FMU state, reset.

Independent truths: an eigen-analysis of the paper's printed A and C matrices
(the free response of the FMU must oscillate at those frequencies), and runs
of the same FMU repeated or restored, which must agree to the bit.
"""

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from conftest import Run
from fmpy import read_model_description, simulate_fmu
from fmpy.util import read_csv, validate_result
from fmpy.validation import validate_fmu

from railcart.physics import paper
from railcart.physics.parameters import DEFAULTS as D
from railcart.physics.symbols import PARAM_NAMES, P, q

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "crosscheck" / "RailCart"  # the cross-check case (crosscheck/README.md)


def test_fmpy_validate_reports_no_problem(railcart_fmu):
    assert validate_fmu(str(railcart_fmu)) == []


def test_model_description_has_units_ranges_and_flags(railcart_fmu):
    md = read_model_description(str(railcart_fmu))
    cs = md.coSimulation
    assert not cs.needsExecutionTool
    assert cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    reals = [v for v in md.modelVariables if v.type == "Real"]
    assert all(v.unit for v in reals), [v.name for v in reals if not v.unit]
    assert all(v.description for v in md.modelVariables)
    by = {v.name: v for v in md.modelVariables}
    from railcart.physics.parameters import BY_NAME

    for name in ("m2", "R", "c3", "rk4_dt", "default_tolerance"):  # ranges as the physics declares them
        assert float(by[name].min) == BY_NAME[name].min and float(by[name].max) == BY_NAME[name].max, name
    assert by["m2"].unit == "kg"
    assert by["q[1]"].initial == "exact" and by["q[1]"].causality == "output"
    assert float(md.defaultExperiment.tolerance) == 1e-6
    assert {"M1", "M2", "M1st", "M2st"} <= {v.name for v in md.modelVariables if v.causality == "input"}


def test_fmpy_simulate_reproduces_reference_result(railcart_fmu):
    """The cross-check: input CSV in, result within fmpy's tolerance band of the reference."""
    inputs = read_csv(str(SRC / "RailCart_in.csv"))
    ref = read_csv(str(SRC / "RailCart_ref.csv"))
    res = simulate_fmu(str(railcart_fmu), stop_time=20.0, output_interval=0.05, input=inputs,
                       relative_tolerance=1e-6, output=["v_cart", "M_coupling", "swing_deg", "rope_length"])
    assert validate_result(res, ref) == 0


def natural_frequencies():
    """Eigen-analysis of the paper's A and C at rest, drum held, gravity stiffness m2 g L on q6."""
    subs = {P[n]: D[n] for n in PARAM_NAMES}
    subs.update({qi: 0 for qi in q})
    keep = [0, 1, 2, 3, 5]  # q5 held by the hoist brake
    A = np.array(paper.A_printed.subs(subs).evalf(), float)[np.ix_(keep, keep)]
    C = np.array(paper.C_printed.subs(subs).evalf(), float)[np.ix_(keep, keep)]
    C[4, 4] += D["m2"] * D["g"] * D["L"]  # from Q6 = -m2 g l sin q6, linearised
    w2, V = scipy.linalg.eigh(C, A)
    modes = np.zeros((6, 5))
    modes[keep, :] = V
    return np.sqrt(np.clip(w2, 0, None)), modes


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_free_response_oscillates_at_the_natural_frequencies(railcart_fmu, k):
    w, modes = natural_frequencies()
    assert w[0] < 1e-6 * w[1]  # rigid travel mode
    shape = modes[:, k] / np.max(np.abs(modes[:, k]))
    amp = 1e-3 if k == 1 else 1e-5  # rad or m: small, so the nonlinear model is linear
    start = {f"q[{i + 1}]": amp * shape[i] for i in range(6)}
    start.update({n: 0.0 for n in ("b1", "b2", "b3", "b6", "W")})
    start.update({"M2": D["m2"] * D["g"] * D["R"], "M2st": 1e7})
    period = 2 * np.pi / w[k]
    dom = int(np.argmax(np.abs(shape)))
    name = f"q[{dom + 1}]"
    res = simulate_fmu(str(railcart_fmu), stop_time=8 * period, output_interval=period / 40,
                       start_values=start, relative_tolerance=1e-9, output=[name])
    t, x = res["time"], res[name] - np.mean(res[name])
    s = np.flatnonzero(np.sign(x[1:]) != np.sign(x[:-1]))
    tz = t[s] - x[s] * (t[s + 1] - t[s]) / (x[s + 1] - x[s])
    measured = np.pi / np.mean(np.diff(tz))
    assert measured == pytest.approx(w[k], rel=2e-3)


def test_state_save_restore_continues_bit_identically(railcart_fmu):
    a = Run(railcart_fmu)
    a.set("M1", 1400.0)
    a.set("M2", 10006.0)
    for _ in range(50):
        a.step(0.01)
    saved = a.slave.getFMUstate()
    blob = a.slave.serializeFMUstate(saved)
    first = []
    for i in range(50):
        if i == 20:
            a.set("M1st", 2000.0)
            a.set("M1", 0.0)
        a.step(0.01)
        first.append(a.get("q[4]", "M_coupling", "E_diss", "rope_length"))
    a.slave.setFMUstate(saved)
    a.t = 0.5
    a.set("M1st", 0.0)
    a.set("M1", 1400.0)
    again = []
    for i in range(50):
        if i == 20:
            a.set("M1st", 2000.0)
            a.set("M1", 0.0)
        a.step(0.01)
        again.append(a.get("q[4]", "M_coupling", "E_diss", "rope_length"))
    assert first == again
    # a serialized state restores into another instance
    b = Run(railcart_fmu, name="other")
    b.slave.setFMUstate(b.slave.deSerializeFMUstate(blob))
    b.t = 0.5
    b.set("M1", 1400.0)
    b.set("M2", 10006.0)
    other = []
    for i in range(50):
        if i == 20:
            b.set("M1st", 2000.0)
            b.set("M1", 0.0)
        b.step(0.01)
        other.append(b.get("q[4]", "M_coupling", "E_diss", "rope_length"))
    assert other == first
    a.slave.freeFMUstate(saved)
    a.close()
    b.close()


def test_reset_returns_to_the_defaults(railcart_fmu):
    a = Run(railcart_fmu, start={"m2": 5000.0, "q[6]": 0.1})
    a.set("M1", 1400.0)
    a.step(0.1)
    a.slave.reset()
    assert a.slave.getReal([a.vr["m2"]]) == [D["m2"]]
    assert a.slave.getReal([a.vr["q[6]"]]) == [0.0]
    a.slave.setupExperiment(startTime=0.0)
    a.slave.enterInitializationMode()
    a.slave.exitInitializationMode()
    a.t = 0.0
    a.set("M2st", 1e6)  # hoist brake holds the default payload at rest
    a.step(0.1)
    assert a.get("rope_tension")[0] == pytest.approx(D["m2"] * D["g"], rel=1e-9)
    assert a.get("q[4]", "q[6]") == [0.0, 0.0]
    a.close()


def test_two_instances_are_independent(railcart_fmu):
    a = Run(railcart_fmu, name="a")
    b = Run(railcart_fmu, name="b", start={"m2": 2000.0})
    a.set("M1", 1400.0)
    b.set("M1", 700.0)
    for _ in range(30):
        a.step(0.01)
        b.step(0.01)
    va, vb = a.get("v_cart")[0], b.get("v_cart")[0]
    c = Run(railcart_fmu, name="c")
    c.set("M1", 1400.0)
    for _ in range(30):
        c.step(0.01)
    assert c.get("v_cart")[0] == va and va != vb
    for x in (a, b, c):
        x.close()


def test_variable_communication_steps_agree_with_uniform_ones(railcart_fmu):
    a = Run(railcart_fmu, tolerance=1e-9)
    b = Run(railcart_fmu, name="b", tolerance=1e-9)
    for x in (a, b):
        x.set("M1", 1400.0)
        x.set("M2", 10006.0)
    for _ in range(100):
        a.step(0.01)
    rng = np.random.default_rng(3)
    while b.t < 1.0 - 1e-12:
        b.step(min(float(rng.uniform(1e-4, 0.03)), 1.0 - b.t))
    for name in ("q[4]", "v_cart", "M_coupling", "swing_deg"):
        va, vb = a.get(name)[0], b.get(name)[0]
        assert vb == pytest.approx(va, rel=1e-5, abs=1e-8), name
    a.close()
    b.close()


def test_rope_limit_is_a_discard_with_message_and_no_nan(railcart_fmu):
    from fmpy.fmi1 import FMICallException

    a = Run(railcart_fmu, start={"l_min": 5.9})
    a.set("M2", 1.5 * D["m2"] * D["g"] * D["R"])
    status = None
    for _ in range(400):
        try:
            a.step(0.01)
        except FMICallException as exc:
            status = exc.status
            break
    assert status == 2  # fmi2Discard
    assert 0.5 < a.t < 4.0
    assert any("l_min" in m and "drum fully wound" in m for m in a.messages), a.messages
    values = a.get("rope_length", "q[5]", "M_coupling", "v_cart")
    assert np.all(np.isfinite(values)) and values[0] >= 5.9
    a.slave.freeInstance()


def test_a_later_run_does_not_need_the_first_runs_extraction(fmu_dir):
    """solver 1, then solver 0, in one process: the second extraction's instance used the first
    (deleted) extraction's modules and could not load the compiled stepper (fmi2Error)."""
    import subprocess
    import sys

    script = Path(__file__).parent / "native" / "solver_order.py"
    res = subprocess.run([sys.executable, str(script), str(fmu_dir)], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "SOLVER_1_ROWS 6" in res.stdout and "SOLVER_0_ROWS 6" in res.stdout
    assert res.stdout.count("MOTOR_ROWS 3") == 2
