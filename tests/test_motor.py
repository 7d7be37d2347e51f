"""Motor characteristic: physics against independent truths, and MotorCharacteristic.fmu via fmpy."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import HERE, Run
from scipy.optimize import brentq, minimize_scalar

from railcart.physics import motor
from railcart.physics import parameters as par

SRC = Path(__file__).resolve().parents[1] / "crosscheck" / "MotorCharacteristic"  # cross-check case
RPM = math.pi / 30


# ---- independent formulas (written out here, not taken from motor.py) -------------
def kloss(n, M_k, s_k, n_s):
    s = (n_s - n) / n_s
    return 2 * M_k / (s / s_k + s_k / s)


def travel_nameplate():
    P_n, n_n, n_s, lam = 3000.0, 1430.0, 1500.0, 2.5
    M_n = P_n / (n_n * 2 * math.pi / 60)
    s_n = (n_s - n_n) / n_s
    # s_k: the root > s_n of Kloss through the rated point, M_n/M_k = 2/(s_n/s_k + s_k/s_n)
    s_k = brentq(lambda sk: 2 / (s_n / sk + sk / s_n) - 1 / lam, s_n * (1 + 1e-9), 1.0, xtol=1e-15)
    return dict(P_n=P_n, n_n=n_n, n_s=n_s, lam=lam, M_n=M_n, s_n=s_n, M_k=lam * M_n, s_k=s_k)


# ---- Kloss ---------------------------------------------------------------------------
def test_kloss_breakdown_torque_at_breakdown_slip_and_maximum_there():
    ch = motor.Kloss(M_k=50.0, s_k=0.2, n_s=1500.0)
    assert float(ch.torque(1500 * (1 - 0.2))) == pytest.approx(50.0, rel=1e-13)
    res = minimize_scalar(lambda s: -float(ch.torque(1500 * (1 - s))), bounds=(1e-6, 1.0),
                          method="bounded", options={"xatol": 1e-10})
    assert res.x == pytest.approx(0.2, rel=1e-5)
    assert -res.fun == pytest.approx(50.0, rel=1e-12)
    n = np.linspace(-1500, 3000, 9001)
    assert np.max(ch.torque(n)) <= 50.0 * (1 + 1e-12)
    assert np.min(ch.torque(n)) >= -50.0 * (1 + 1e-12)


def test_kloss_zero_at_synchronous_speed_generator_above():
    ch = motor.Kloss(M_k=50.0, s_k=0.2, n_s=1500.0)
    assert float(ch.torque(1500.0)) == 0.0
    above = np.linspace(1500.5, 3000, 200)
    assert np.all(ch.torque(above) < 0)
    assert float(ch.torque(1500 * 1.2)) == pytest.approx(-50.0, rel=1e-13)  # generator breakdown s = -s_k
    n = np.array([0.0, 300, 1100, 1400, 1499, 1501, 2000])
    assert np.allclose(ch.torque(n), kloss(n, 50.0, 0.2, 1500.0), rtol=1e-14)


def test_kloss_nameplate_rated_torque_at_rated_speed():
    t = travel_nameplate()
    npl = motor.nameplate(t["P_n"], t["n_n"], t["n_s"], t["lam"])
    assert npl.M_n == pytest.approx(t["M_n"], rel=1e-14)
    assert npl.M_k == pytest.approx(t["M_k"], rel=1e-14)
    assert npl.s_k == pytest.approx(t["s_k"], rel=1e-12)
    ch = motor.Kloss.from_nameplate(t["P_n"], t["n_n"], t["n_s"], t["lam"])
    assert float(ch.torque(t["n_n"])) == pytest.approx(t["M_n"], rel=1e-13)
    assert float(ch.torque(t["n_n"])) * t["n_n"] * RPM == pytest.approx(3000.0, rel=1e-13)  # P_n
    assert float(ch.torque(ch.n_k)) == pytest.approx(t["M_k"], rel=1e-13)


# ---- linear and table -----------------------------------------------------------------
def test_linear_endpoints():
    ch = motor.Linear(M_start=400.0, n_0=1500.0)
    assert float(ch.torque(0.0)) == 400.0
    assert float(ch.torque(1500.0)) == 0.0
    assert float(ch.torque(750.0)) == pytest.approx(200.0)
    assert float(ch.torque(1800.0)) == pytest.approx(-80.0)


def test_table_at_and_between_nodes():
    ch = motor.Table.parse("0:60, 1000:55; 1400:30\n1500:0")
    for n, M in [(0, 60), (1000, 55), (1400, 30), (1500, 0)]:
        assert float(ch.torque(n)) == M
    assert float(ch.torque(500)) == pytest.approx(57.5)
    assert float(ch.torque(1200)) == pytest.approx(42.5)
    assert float(ch.torque(1475)) == pytest.approx(7.5)


def test_table_outside_continues_end_segments_limited_to_largest_torque():
    ch = motor.Table.parse("0:60, 1000:55, 1400:30, 1500:0")
    assert float(ch.torque(1600)) == pytest.approx(-30.0)  # last slope -0.3 N.m/rpm
    assert float(ch.torque(5000)) == pytest.approx(-60.0)  # limited to max |M_j| = 60
    assert float(ch.torque(-1000)) == pytest.approx(60.0)  # first slope -0.005: 65, limited to 60


@pytest.mark.parametrize("text, words", [
    ("0:60, 1000", ["entry 2", "1000"]),
    ("0:60, x:55", ["entry 2", "x:55"]),
    ("0:60, 1000:55, 900:30", ["increase", "900"]),
    ("0:60, 0:50", ["increase"]),
    ("0:60", ["at least 2"]),
    ("", ["at least 2"]),
    ("0:60, 1000:nan", ["not finite"]),
])
def test_table_parse_errors(text, words):
    with pytest.raises(ValueError) as err:
        motor.Table.parse(text)
    for w in words:
        assert w in str(err.value)


# ---- direction and reduction -----------------------------------------------------------
def drive_kloss(i=75.0, eta=0.9):
    return motor.Drive(motor.Kloss(50.0, 0.2, 1500.0), i, eta)


def test_reduction_with_efficiency_in_both_power_flow_directions():
    d = drive_kloss()
    w = 1000 * RPM / 75  # motor at 1000 rpm: motoring
    out = d.evaluate(w, 1)
    assert out.n_motor == pytest.approx(1000.0)
    assert out.M == pytest.approx(75 * 0.9 * kloss(1000.0, 50, 0.2, 1500))
    assert out.P == pytest.approx(0.9 * out.M_motor * 1000 * RPM)  # shaft gets eta of motor power
    w = 1700 * RPM / 75  # above synchronous: the load drives the motor
    out = d.evaluate(w, 1)
    assert out.M_motor < 0
    assert out.M == pytest.approx(75 * kloss(1700.0, 50, 0.2, 1500) / 0.9)
    assert out.M_motor * 1700 * RPM == pytest.approx(0.9 * out.P)  # motor gets eta of shaft power
    out = d.evaluate(0.0, 1)  # standstill: the starting torque is transmitted with eta
    assert out.M == pytest.approx(75 * 0.9 * kloss(0.0, 50, 0.2, 1500))
    assert out.slip == 1.0


def test_direction_reverse_mirrors_and_off_gives_zero():
    d = drive_kloss()
    w = np.linspace(-3, 3, 61)
    fwd, rev, off = d.evaluate(w, 1), d.evaluate(-w, -1), d.evaluate(w, 0)
    assert np.allclose(rev.M, -fwd.M, rtol=1e-14, atol=0)
    assert np.allclose(rev.M_motor, -fwd.M_motor, rtol=1e-14, atol=0)
    assert np.allclose(rev.slip, fwd.slip, rtol=1e-14)
    assert np.all(off.M == 0) and np.all(off.P == 0)
    # plugging: reverse field while turning forward, the load drives the motor (1/eta)
    n = 1000.0
    out = d.evaluate(n * RPM / 75, -1)
    assert out.M == pytest.approx(-75 * kloss(-n, 50, 0.2, 1500) / 0.9)
    with pytest.raises(ValueError, match="direction"):
        d.evaluate(1.0, 2)


# ---- parameters and presets ------------------------------------------------------------
@pytest.mark.parametrize("change, words", [
    ({"lambda_k": 1.0}, ["lambda_k", "1.0"]),
    ({"lambda_k": 0.5}, ["lambda_k", "0.5"]),
    ({"n_n": 1500.0}, ["n_n", "1500.0", "n_s"]),
    ({"n_n": 1600.0}, ["n_n", "1600.0"]),
    ({"eta": 0.0}, ["eta", "0.0"]),
    ({"eta": 1.05}, ["eta", "1.05"]),
    ({"eta": math.nan}, ["eta", "nan"]),
    ({"i": -75.0}, ["i", "-75.0"]),
    ({"P_n": math.inf}, ["P_n", "inf"]),
    ({"n_s": 0.0}, ["n_s", "0.0"]),
    ({"characteristic": 5}, ["characteristic", "5"]),
    ({"characteristic": 1, "M_start": -1.0}, ["M_start", "-1.0"]),
    ({"characteristic": 1, "n_0": 0.0}, ["n_0", "0.0"]),
    ({"characteristic": 2, "s_k": 0.0}, ["s_k", "0.0"]),
    ({"characteristic": 2, "M_k": math.nan}, ["M_k", "nan"]),
    ({"characteristic": 4, "table": "0:1, 0:2"}, ["table", "0:1, 0:2"]),
    ({"characteristic": 4, "table": "oops"}, ["table", "oops"]),
])
def test_bad_parameters_are_named(change, words):
    problems = motor.problems(change)
    assert problems
    for w in words:
        assert w in problems[0]
    with pytest.raises(ValueError):
        motor.drive(change)


def test_unused_parameters_are_not_checked():
    assert motor.problems({"characteristic": 1, "table": "oops", "lambda_k": 0.0}) == []


def test_presets_complete_and_valid():
    for name, p in motor.PRESETS.items():
        assert set(p.values) == set(motor.DEFAULTS), name
        assert set(p.why) >= set(motor.DEFAULTS), name
        assert motor.problems(p.values) == [], name
    assert motor.PRESETS["travel_kloss"].values == motor.DEFAULTS
    v = motor.PRESETS["hoist_kloss"].values_with(eta=0.9)
    assert v["eta"] == 0.9 and v["i"] == 150.0
    with pytest.raises(KeyError):
        motor.PRESETS["hoist_kloss"].values_with(etta=0.9)


def test_travel_default_against_the_cart_travel_resistance():
    """Reduced starting, rated and breakdown torque against W r; the cart runs at about 0.5 m/s."""
    D = par.DEFAULTS
    Wr = D["W"] * D["r"]  # 775 N.m
    t = travel_nameplate()
    d = motor.drive()
    k = 75 * 0.94
    assert d.evaluate(0.0, 1).M == pytest.approx(k * kloss(0.0, t["M_k"], t["s_k"], 1500), rel=1e-12)
    assert 1.5 < d.evaluate(0.0, 1).M / Wr < 2.5  # starts the loaded cart with reserve
    assert 1.5 < k * t["M_n"] / Wr < 2.5
    assert 4.0 < k * t["M_k"] / Wr < 5.0
    w = brentq(lambda w: d.evaluate(w, 1).M - Wr, 1.0, 1500 * RPM / 75)
    assert 0.49 < w * D["r"] < 0.52  # steady cart speed (m/s)


def test_hoist_preset_against_the_static_drum_torque():
    D = par.DEFAULTS
    static = D["m2"] * D["g"] * D["R"]  # 9810 N.m
    h = motor.drive(motor.PRESETS["hoist_kloss"].values)
    assert 2.0 < h.evaluate(0.0, 1).M / static < 2.3
    assert h.evaluate(0.0, -1).M < 0  # lowering direction
    lift = brentq(lambda w: h.evaluate(w, 1).M - static, 0.1, 1500 * RPM / 150)
    lower = brentq(lambda w: h.evaluate(w, -1).M - static, -1500 * RPM / 150 * 1.5, -1500 * RPM / 150)
    assert 0.09 < lift * D["R"] < 0.11  # m/s
    assert -0.12 < lower * D["R"] < -0.10  # lowering above synchronous speed: generator braking


# ---- the FMU ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def motor_fmu(fmu_dir) -> Path:
    return fmu_dir / "MotorCharacteristic.fmu"


def expected_travel(w, d):
    """The default FMU's outputs by the formulas written above."""
    t = travel_nameplate()
    w, d = np.asarray(w, float), np.asarray(d, int)
    n = 75 * w / RPM
    Mm = np.where(d == 0, 0.0, d * kloss(np.where(d == 0, 1.0, d) * n, t["M_k"], t["s_k"], 1500.0))
    M = np.where(Mm * n >= 0, 75 * 0.94 * Mm, 75 * Mm / 0.94)
    slip = 1 - np.where(d == 0, 1, d) * n / 1500.0
    return {"M": M, "M_motor": Mm, "n_motor": n, "slip": slip, "P": M * w}


def test_fmu_validates(motor_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(motor_fmu)) == []


def test_fmu_ramp_reproduces_formulas_and_reference(motor_fmu):
    import fmpy
    from fmpy.util import read_csv

    names = ["w", "direction", "M", "M_motor", "n_motor", "slip", "P"]
    step = 0.0625  # the case's StepSize (MotorCharacteristic_ref.opt; crosscheck/README.md)
    res = fmpy.simulate_fmu(str(motor_fmu), input=read_csv(SRC / "MotorCharacteristic_in.csv"),
                            output_interval=step, output=names)
    assert res["time"][-1] == pytest.approx(17.0)
    assert res["w"].min() == pytest.approx(-2.4 + 4.8 * step / 8) and res["w"].max() == pytest.approx(2.4)
    assert set(res["direction"]) == {-1, 0, 1}
    exp = expected_travel(res["w"], res["direction"])
    for name, values in exp.items():
        assert np.allclose(res[name], values, rtol=1e-12, atol=1e-9), name
    # the ramp crosses synchronous speed: sign change of M in the forward part
    fwd = res["direction"] == 1
    assert res["M"][fwd].max() > 3000 and res["M"][fwd].min() < -3000
    ref = read_csv(SRC / "MotorCharacteristic_ref.csv")
    assert len(ref) == len(res)
    for name in ["time", *names]:
        assert np.allclose(ref[name], res[name], rtol=1e-12, atol=1e-9), name


@pytest.fixture
def slave(motor_fmu):
    s = Run(motor_fmu, logging_on=True)
    yield s
    s.close()


def test_fmu_outputs_follow_set_real_without_do_step(slave):
    names = ("M", "M_motor", "n_motor", "slip", "P")
    for w in (0.0, 0.7, 1.6, 2.0944, 2.3, -0.5):
        slave.set("w", w)
        got = slave.get(*names)
        exp = expected_travel(w, 1)
        assert got == pytest.approx([float(exp[n]) for n in names], rel=1e-12, abs=1e-9)
    slave.set("direction", 0)
    assert slave.get("M", "P") == [0.0, 0.0]
    slave.set("direction", -1)
    assert slave.get("M")[0] == pytest.approx(float(expected_travel(-0.5, -1)["M"]), rel=1e-12)
    slave.slave.doStep(0.0, 0.1)  # and a step keeps them
    assert slave.get("M")[0] == pytest.approx(float(expected_travel(-0.5, -1)["M"]), rel=1e-12)


def test_fmu_outputs_in_initialization_mode(motor_fmu):
    """A master initializing the coupled system reads M from w before exitInitializationMode."""
    s = Run(motor_fmu, initialize=False, logging_on=True, start=dict(w=1.2))
    try:
        assert s.get("M")[0] == pytest.approx(float(expected_travel(1.2, 1)["M"]), rel=1e-12)
        s.set("w", 0.3)
        assert s.get("M")[0] == pytest.approx(float(expected_travel(0.3, 1)["M"]), rel=1e-12)
        s.slave.exitInitializationMode()
        assert s.get("M")[0] == pytest.approx(float(expected_travel(0.3, 1)["M"]), rel=1e-12)
    finally:
        s.close()


def test_fmu_state_save_restore(slave):
    slave.set("w", 1.0)
    slave.slave.doStep(0.0, 0.1)
    before = slave.get("w", "M", "slip")
    state = slave.slave.getFMUstate()
    blob = slave.slave.serializeFMUstate(state)
    slave.set("w", 2.3)
    slave.set("direction", 0)
    slave.slave.doStep(0.1, 0.1)
    assert slave.get("M")[0] == 0.0
    slave.slave.setFMUstate(state)
    assert slave.get("w", "M", "slip") == before
    assert slave.slave.getInteger([slave.vr["direction"]]) == [1]
    slave.set("w", 2.3)  # still live after restore
    assert slave.get("M")[0] == pytest.approx(float(expected_travel(2.3, 1)["M"]), rel=1e-12)
    slave.slave.setFMUstate(slave.slave.deSerializeFMUstate(blob))
    assert slave.get("w", "M", "slip") == before
    slave.slave.doStep(0.1, 0.1)
    slave.slave.freeFMUstate(state)


def test_fmu_other_characteristic_and_hoist_preset(motor_fmu):
    values = motor.PRESETS["hoist_kloss"].values
    s = Run(motor_fmu, initialize=False, logging_on=True, start=dict(values))
    try:
        s.slave.exitInitializationMode()
        s.set("w", 0.0)
        M_st = 2 * 282.4439835151946 * 0.28881809952663484 / (1 + 0.28881809952663484**2)
        assert s.get("M")[0] == pytest.approx(150 * 0.92 * M_st, rel=1e-9)
        assert any("breakdown" in m for m in s.messages)  # the summary is logged
    finally:
        s.close()
    table = "0:60, 1000:55, 1400:30, 1500:0"
    s = Run(motor_fmu, initialize=False, logging_on=True,
            start=dict(characteristic=4, table=table, i=1.0, eta=1.0))
    try:
        s.slave.exitInitializationMode()
        for n, M in [(0, 60), (500, 57.5), (1000, 55), (1450, 15), (1500, 0)]:
            s.set("w", n * RPM)
            assert s.get("M")[0] == pytest.approx(M, rel=1e-12, abs=1e-12)
    finally:
        s.close()


@pytest.mark.parametrize("start, words", [
    ({"lambda_k": 0.9}, ["lambda_k", "0.9"]),
    ({"n_n": 1500.0}, ["n_n", "1500.0"]),
    ({"eta": 1.2}, ["eta", "1.2"]),
    ({"i": math.nan}, ["parameter i", "nan"]),
    ({"characteristic": 4, "table": "0:60, 1000:55, 900:30"}, ["table", "900"]),
    ({"characteristic": 9}, ["characteristic", "9"]),
])
def test_fmu_bad_parameter_fails_initialization(motor_fmu, start, words):
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import fmi2OK

    s = Run(motor_fmu, initialize=False, logging_on=True, start=dict(start))
    try:
        try:
            s.slave.exitInitializationMode()
            status = fmi2OK  # pythonfmu alone cannot return fmi2Error here
        except FMICallException as exc:
            status = exc.status
        assert status in (fmi2OK, 3)  # 3: fmi2Error, once the native wrapper lands
        errors = [m for st, _, m in s.log.records if st >= 3]
        assert any(all(w in m for w in words) for m in errors), s.log.records
        with pytest.raises(FMICallException):
            s.slave.doStep(0.0, 0.1)
    finally:
        s.close()


def test_fmu_non_finite_input_fails_the_step(slave):
    from fmpy.fmi1 import FMICallException

    slave.set("w", 1.0)
    good = slave.get("M")
    slave.set("w", math.nan)
    assert slave.get("M") == good  # outputs not updated from a bad input
    assert any("w = nan" in m for m in slave.messages)
    with pytest.raises(FMICallException):
        slave.slave.doStep(0.0, 0.1)
    # the base class words it "w = nan" or, numpy 2, "w = np.float64(nan)"
    assert any("fmi2DoStep" in m and "w = " in m and "nan" in m for m in slave.messages)


def test_fmu_bad_direction_fails_the_step(slave):
    from fmpy.fmi1 import FMICallException

    slave.set("w", 1.0)
    good = slave.get("M")
    slave.set("direction", 2)
    assert slave.get("M") == good
    with pytest.raises(FMICallException):
        slave.slave.doStep(0.0, 0.1)
    assert any("fmi2DoStep" in m and "direction = 2" in m for m in slave.messages)


@pytest.mark.parametrize("preset", sorted(motor.PRESETS))
def test_scalar_path_equals_the_array_formulas(preset):
    """evaluate() on a float (plain-float code, the FMU's hot path) equals the numpy formulas."""
    d = motor.drive(motor.PRESETS[preset].values)
    n_ref = d.characteristic.n_ref
    nodes = np.array(getattr(d.characteristic, "n", ()), float)
    n = np.concatenate([np.linspace(-2.5, 2.5, 401) * n_ref, nodes, [0.0, n_ref, -n_ref]])
    w = n * RPM / d.i
    for direction in (-1, 0, 1):
        arrays = d.evaluate(w, direction)
        for k, wk in enumerate(w):
            scalar = d.evaluate(float(wk), direction)
            assert all(type(x) is float for x in scalar)
            for name, a, s in zip(motor.DriveOutput._fields, arrays, scalar):
                assert s == pytest.approx(float(a[k]), rel=1e-12, abs=1e-12), (name, direction, n[k])
    with pytest.raises(ValueError, match="direction = 2"):
        d.evaluate(1.0, 2)


@pytest.mark.parametrize("preset", ["travel_kloss", "hoist_linear"])
def test_efficiency_switch_is_continuous_and_exact_outside_its_band(preset):
    """eta while driving, 1/eta when back-driven by more than N_SMOOTH rpm, linear in between."""
    d = motor.drive(motor.PRESETS[preset].values)
    n = np.linspace(-3 * motor.N_SMOOTH, 3 * motor.N_SMOOTH, 6001)  # rpm at the motor
    w = n * RPM / d.i
    out = d.evaluate(w, 1)
    M_motor = out.M_motor
    assert np.all(M_motor > 0)  # forward torque at low speed: n < 0 is back-driving
    driving, driven = n >= 0, n <= -motor.N_SMOOTH
    assert np.allclose(out.M[driving], d.i * d.eta * M_motor[driving], rtol=1e-14)
    assert np.allclose(out.M[driven], d.i * M_motor[driven] / d.eta, rtol=1e-14)
    band = ~driving & ~driven
    share = 1 + n[band] / motor.N_SMOOTH
    assert np.allclose(out.M[band], d.i * M_motor[band] * (share * d.eta + (1 - share) / d.eta), rtol=1e-12)
    eps = 1e-9 * motor.N_SMOOTH  # rpm: either side of the band's ends, no step
    for n_end in (0.0, -motor.N_SMOOTH):
        lo, hi = (d.evaluate((n_end + s) * RPM / d.i, 1).M for s in (-eps, eps))
        assert hi == pytest.approx(lo, rel=1e-8), n_end


def _motor_class():
    path = Path(__file__).resolve().parents[1] / "fmu_src" / "MotorCharacteristic" / "MotorCharacteristic.py"
    spec = importlib.util.spec_from_file_location("_MotorCharacteristic_inprocess", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.MotorCharacteristic


def test_python_path_tells_minus_zero_from_zero():
    """-0.0 == 0.0, but n_motor and P carry the zero's sign (as the C hot path gives them): a set of
    -0.0 after 0.0 is evaluated, not taken for the same input."""
    s = _motor_class()(instance_name="motor")
    s.setup_experiment(0.0, None, None)
    s.exit_initialization_mode()
    names = [s.vr[n] for n in s.OUTPUTS]
    for w in (0.0, -0.0, 0.0, -0.0):
        s.set_real([s.vr["w"]], [w])
        got, want = s.get_real(names), list(s.drive.evaluate_scalar(w, 1))
        assert got == want and [math.copysign(1.0, x) for x in got] == [math.copysign(1.0, x) for x in want]
    assert math.copysign(1.0, s.get_real([s.vr["n_motor"]])[0]) == -1.0


# ---- the declared range of w (issue 20, item 6: NaN with fmi2OK at w = +-1e308) ------------------
W = motor.W_MAX
INF = math.inf
#: inside the range: its edges and next to them, zeros, the smallest magnitudes, every decade
W_INSIDE = [0.0, -0.0, 5e-324, -5e-324, 1e-300, -1e-300, W, -W, math.nextafter(W, 0.0),
            math.nextafter(-W, 0.0)] + [s * m * 10.0**k for k in range(-12, 7) for m in (1.0, 3.7)
                                        for s in (1.0, -1.0)]
#: outside: next to the edges, beyond them, the largest doubles, non-finite
W_OUTSIDE = [math.nextafter(W, INF), math.nextafter(-W, -INF), 1.5e7, -1e8, 1e100, 1e308, -1e308,
             1.7976931348623157e308, -1.7976931348623157e308, INF, -INF, math.nan]
#: the largest outputs the parameter ranges allow (readme): the linear characteristic at its corner
CORNERS = {
    "linear-corner": {"characteristic": 1, "M_start": 1e9, "n_0": 1.0, "i": 1e4, "eta": 0.01},
    "kloss-corner": {"characteristic": 2, "M_k": 1e9, "s_k": 1e-6, "n_s": 1.0, "i": 1e4, "eta": 0.01},
    "nameplate-corner": {"characteristic": 3, "P_n": 1e8, "n_n": 1.0, "n_s": 1e5, "lambda_k": 100.0,
                         "i": 0.01, "eta": 1.0},
    "table-corner": {"characteristic": 4, "table": "-1e6:-1e9, 0:1e9, 1e6:-1e9", "n_s": 1.0, "i": 1e4,
                     "eta": 0.01},
}


def _cases() -> dict[str, dict]:
    out = {f"{name}-char{c}": preset.values_with(characteristic=c)  # the converter's: tests/test_vfd.py
           for name, preset in motor.PRESETS.items() for c in sorted(motor.CHARACTERISTICS)
           if preset.values["control"] == motor.CONTACTOR}
    return {**out, **CORNERS}


def _w_message(w: float) -> str:
    if not math.isfinite(w):
        return f"input w = {w!r} rad/s is not finite"
    if w > W:
        return f"input w = {w!r} rad/s is above its maximum {W!r} rad/s"
    return f"input w = {w!r} rad/s is below its minimum {-W!r} rad/s"


def test_every_output_is_finite_over_the_whole_range_of_w():
    """Python's formulas (scalar and arrays) at every characteristic of every preset and at the
    corners of the parameter ranges, both directions and off."""
    for name, values in _cases().items():
        d = motor.drive(values)
        for direction in (1, -1, 0):
            arrays = d.evaluate(np.array(W_INSIDE), direction)
            assert all(np.all(np.isfinite(x)) for x in arrays), (name, direction)
            for w in W_INSIDE:
                assert all(math.isfinite(x) for x in d.evaluate_scalar(w, direction)), (name, w, direction)
    d = motor.drive(CORNERS["linear-corner"])
    assert abs(d.evaluate_scalar(W, 1).P) == pytest.approx(9.549e33, rel=1e-3)  # the readme's bound


def test_the_fmu_declares_the_range_of_w(motor_fmu):
    from fmpy import read_model_description

    w = next(v for v in read_model_description(str(motor_fmu)).modelVariables if v.name == "w")
    assert (float(w.min), float(w.max)) == (-W, W)


def _sweep(motor_fmu, tmp_path, hot: bool) -> dict:
    cases = [{"name": name, "start": values, "inside": W_INSIDE, "outside": W_OUTSIDE}
             for name, values in _cases().items()]
    (tmp_path / "cases.json").write_text(json.dumps(cases))
    out = tmp_path / f"sweep_{int(hot)}.json"
    env = {**os.environ, "RAILCART_HOT_PATH": "1" if hot else "0"}
    res = subprocess.run([sys.executable, str(HERE / "native" / "sweep_motor.py"), str(motor_fmu), str(out),
                          str(tmp_path / "cases.json")], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr
    return {r["name"]: r for r in json.loads(out.read_text())}


def _value(x):
    return float(x) if isinstance(x, str) else x  # the sweep writes non-finite numbers as their repr


def test_w_over_its_range_and_beyond_on_both_paths(motor_fmu, tmp_path):
    """Every characteristic of every preset and the corners of the parameter ranges, directions +1,
    -1 and 0: inside the range every call is fmi2OK with finite outputs, the formulas' numbers, the
    same bits on the native hot path (no Python entered) and on the Python path; outside it the
    outputs keep the last valid input's and fmi2DoStep fails with fmi2Error, naming w and its value."""
    hot, python = _sweep(motor_fmu, tmp_path, True), _sweep(motor_fmu, tmp_path, False)
    for name, values in _cases().items():
        d = motor.drive(values)
        assert hot[name]["python_calls"] == 0 and python[name]["python_calls"] > 0, name
        assert json.dumps(hot[name]["rows"]) == json.dumps(python[name]["rows"]), name  # bit for bit
        for direction, w, set_d, set_w, after_set, step, after_step in hot[name]["rows"]:
            want = list(d.evaluate_scalar(w, direction))
            assert (set_d, set_w, step, after_set[0], after_step[0]) == (0, 0, 0, 0, 0), (name, w, direction)
            assert after_set[1:] == want and after_step[1:] == want, (name, w, direction)
            assert all(math.isfinite(x) for x in want)
        for path in (hot, python):
            for rec in path[name]["outside"]:
                w = _value(rec["w"])
                assert rec["step"] == 3, (name, w)  # fmi2Error
                assert rec["after_set"] == rec["before"] == rec["after_step"], (name, w)
                assert all(math.isfinite(x) for x in rec["before"][1:])
                step_msg = (f"fmi2DoStep: {_w_message(w)}" if math.isfinite(w)  # the base slave's words:
                            else f"fmi2DoStep: non-finite input: w = {w!r}")
                assert step_msg in rec["messages"], (name, w, rec["messages"])
                assert f"{_w_message(w)}: outputs not updated, the next fmi2DoStep fails" in rec["messages"]


def test_a_start_value_of_w_outside_its_range_fails_initialization(motor_fmu):
    from fmpy.fmi1 import FMICallException

    s = Run(motor_fmu, initialize=False, logging_on=True, start={"w": 1e308})
    try:
        with pytest.raises(FMICallException):
            s.slave.exitInitializationMode()
        assert any(_w_message(1e308) in m for m in s.messages), s.messages
    finally:
        s.close()
