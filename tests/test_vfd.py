"""The frequency-converter travel drive (MotorCharacteristic control = 1, speed loop; control = 2,
open-loop V/f) and its input shaper.

Truths: the ramp generator against its closed form; a PI loop on a rigid inertia (analytic
steady ramp error, the torque limit, standstill held); the eigen-analysis of the cart with the
speed loop as stiffness and damping on q1 (the swing mode at sqrt(g/l)); input-shaping theory in
the full model through the master (ZV removes the residual swing at its design frequency, ZVD
keeps most of that with a 20 % wrong rope length). The C program (vfd.c) against the Python
interpretation, the C shaper against shaping.design, both FMU builds against each other.
V/f: the torque against Kloss's formula at the shifted speed, the contactor at rated frequency,
the steady slip from inverting Kloss on a rigid inertia.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from conftest import Run

from railcart.cosim import load, run
from railcart.cosim.scenarios.settings import apply
from railcart.physics import motor, paper, shaping, vfd
from railcart.physics.parameters import DEFAULTS as D
from railcart.physics.symbols import PARAM_NAMES, P, q

TRAVEL = motor.PRESETS["travel_vfd"].values
VF = motor.PRESETS["travel_vf"].values
W_N = TRAVEL["n_n"] * motor.RPM  # rad/s at the motor
needs_c = pytest.mark.skipif(vfd.library() is None, reason="no C compiler: the motor library is unavailable")


# ---- the shaper in C: shaping.design's closed forms --------------------------------------------
@needs_c
@pytest.mark.parametrize("kind", [0, 1, 2, 3])
def test_the_c_shaper_gives_the_impulses_of_shaping_design(kind):
    rng = np.random.default_rng(kind)
    omegas = np.concatenate([10.0 ** rng.uniform(-3, 3, 400), [1e-3, 1e3, math.sqrt(9.81 / 6.0)]])
    for omega in omegas:
        for zeta in ((0.0,) if kind == 3 else (0.0, 0.05, 0.3)):
            want, got = shaping.design(kind, float(omega), zeta), vfd.shaper_c(kind, float(omega), zeta)
            assert got is not None
            assert got.A == want.A and got.t == want.t, (kind, omega, zeta)
    assert vfd.shaper_c(4, 1.0) is None and vfd.shaper_c(1, 0.0) is None and vfd.shaper_c(3, 1.0, 0.1) is None


# ---- the C program and the Python interpretation ------------------------------------------------
def _sequence(conv, rng, n=3000):
    """Drive a converter with random shaft speeds, direction changes and steps; the rows."""
    t, rows, d = 0.0, [], 0
    for _ in range(n):
        if rng.random() < 0.004:
            d = int(rng.choice([-1, 0, 1]))
        w = float(rng.normal(0.0, 2.0))
        h = float(rng.choice([1e-3, 2e-3, 0.01]))
        out = conv.output(t, w, d)
        why = conv.step(t, h, w, d)
        rows.append((*out, *conv.get_state(), why or ""))
        t += h
    return rows


@needs_c
@pytest.mark.parametrize("base, changes", [
    *(("travel", c) for c in ({}, {"shaper": 1}, {"shaper": 2, "jerk_time": 0.4},
                              {"shaper": 3, "jerk_time": 1.0, "ramp_time": 2.0},
                              {"M_max": 2.0, "ramp_time": 0.3})),
    *(("vf", c) for c in ({}, {"shaper": 1}, {"shaper": 2, "jerk_time": 0.4},
                          {"characteristic": motor.KLOSS, "shaper": 3},
                          {"characteristic": motor.KLOSS, "M_k": 80.0, "s_k": 0.05, "ramp_time": 0.3}))])
def test_c_and_python_converters_give_the_same_doubles(base, changes):
    """The speed loop (travel) and open-loop V/f (vf): the C program and its Python interpretation."""
    values = {**{"travel": TRAVEL, "vf": VF}[base], **changes}
    a = _sequence(vfd.Converter(values), np.random.default_rng(7))
    b = _sequence(vfd.NativeConverter(values), np.random.default_rng(7))
    assert a == b


@needs_c
def test_a_full_queue_of_changes_is_refused_alike():
    for conv in (vfd.Converter(TRAVEL), vfd.NativeConverter(TRAVEL)):
        t = 0.0
        for k in range(vfd.QUEUE):
            assert conv.step(t, 0.01, 0.0, (-1) ** k) is None
            t += 0.01
        before = conv.get_state()
        assert conv.step(t, 0.01, 0.0, 0) == vfd.queue_full(t)
        assert conv.get_state() == before


# ---- the ramp generator ------------------------------------------------------------------------
def test_the_reference_ramps_linearly_to_rated_speed_and_back():
    c = vfd.Converter(TRAVEL)
    c.step(0.0, 1e-3, 0.0, 1)
    for t in np.linspace(0.0, 5.0, 101):
        assert c.reference(t) == pytest.approx(W_N * min(t / 2.0, 1.0), abs=1e-12)
    c.step(6.0, 1e-3, 0.0, 0)  # off: down to zero in ramp_time, then zero
    for t in np.linspace(6.0, 10.0, 41):
        assert c.reference(t) == pytest.approx(W_N * (1.0 - min((t - 6.0) / 2.0, 1.0)), abs=1e-12)


@pytest.mark.parametrize("jerk", [0.2, 0.5, 1.0])
def test_the_s_curve_keeps_the_jerk_and_acceleration_limits(jerk):
    c = vfd.Converter({**TRAVEL, "jerk_time": jerk})
    c.step(0.0, 1e-3, 0.0, 1)
    dt = 1e-3
    t = np.arange(-0.5, 3.0, dt)
    r = np.array([c.reference(x) for x in t])
    a = np.diff(r) / dt
    j = np.diff(a) / dt
    T_a = 2.0 - jerk
    assert r[0] == 0.0 and r[-1] == pytest.approx(W_N, rel=1e-12)
    assert np.max(a) <= W_N / T_a * (1 + 1e-6) and np.max(a) == pytest.approx(W_N / T_a, rel=1e-3)
    assert np.max(np.abs(j)) <= W_N / (T_a * jerk) * (1 + 1e-3)
    assert r[np.searchsorted(t, 2.0 + 1e-9)] == pytest.approx(W_N, rel=1e-9)  # done in ramp_time


# ---- the speed loop on a rigid inertia -----------------------------------------------------------
def _rigid(values, J, load, t_end, h=1e-3, off_at=None):
    """The converter on a rigid inertia J (kg.m2 at the motor) with a load torque load (N.m at the
    motor, opposing motion); exact integration of the motor speed over each step (torque held)."""
    c = vfd.converter(values)
    i = values["i"]
    w_m, t, rows = 0.0, 0.0, []
    while t < t_end - 1e-12:
        d = 0 if off_at is not None and t >= off_at else 1
        M = c.output(t, w_m / i, d)[1]
        resist = math.copysign(load, w_m) if abs(w_m) > 1e-9 else max(-load, min(load, M))
        rows.append((t, w_m, M, c.reference(t)))
        c.step(t, h, w_m / i, d)
        w_m += (M - resist) / J * h
        t += h
    return np.array(rows)


def test_the_speed_follows_the_ramp_within_the_controller_lag_and_holds_standstill_after_off():
    J = 0.19  # kg.m2: the cart with payload at the motor, what K_p is tuned for
    load = 3100 * 0.25 / (75 * 0.94)  # W r / (i eta), N.m at the motor
    rows = _rigid(TRAVEL, J, load, 12.0, off_at=5.0)
    t, w, M, ref = rows.T
    # the PI loop (K_p, K_i) on J: type 2, so the ramp's steady error is J a / K_p, less the integrator's
    # share; the error stays within the closed loop's lag: J a / K_p + load / K_p
    a = W_N / 2.0
    on = (t > 0.5) & (t < 2.0)
    assert np.max(np.abs(ref[on] - w[on])) < (J * a + load) / TRAVEL["K_p"]
    assert np.all(np.abs(M) <= TRAVEL["M_max"])
    steady = (t > 3.5) & (t < 5.0)
    assert np.max(np.abs(w[steady] - W_N)) < 1e-3 * W_N  # the integrator removes the load's error
    held = t > 9.0
    assert np.max(np.abs(w[held])) < 1e-3 * W_N  # off: ramped to zero, zero held
    assert ref[-1] == 0.0


def test_at_the_torque_limit_the_torque_is_m_max():
    rows = _rigid(TRAVEL, 20.0, 0.0, 3.0)  # 100 x the inertia: the ramp asks 20 x 2.25 = 1500 N.m
    t, w, M, ref = rows.T
    assert np.all(M[(t > 0.2) & (t < 3.0)] == TRAVEL["M_max"])
    limited = (t > 0.2) & (t < 3.0)
    assert np.diff(w[limited]) / 1e-3 == pytest.approx(TRAVEL["M_max"] / 20.0, rel=1e-9)  # J dw/dt = M_max
    assert np.all(ref[limited] - w[limited] > 0)  # the reference runs away: anti-windup holds I at M_max


# ---- open-loop V/f (control = 2): Kloss's curve shifted with the frequency -----------------------
W_S = VF["n_s"] * motor.RPM  # rad/s at the motor: V/f's reference reaches the synchronous speed
KLOSS_VF = motor.drive(VF).characteristic  # the Kloss data of the travel nameplate


def _vf_converters(values=VF):
    return [vfd.Converter(values)] + ([vfd.NativeConverter(values)] if vfd.library() else [])


@pytest.mark.parametrize("direction", [1, -1])
def test_vf_torque_is_kloss_of_the_slip_speed_and_zero_at_synchronous_speed(direction):
    for c in _vf_converters():
        c.step(0.0, 1e-3, 0.0, direction)
        for t in (0.3, 0.9, 1.4):  # on the ramp: the reference held at t
            n_syn = c.reference(t) / motor.RPM
            assert n_syn == pytest.approx(direction * VF["n_s"] * t / VF["ramp_time"], rel=1e-12)
            out = c.output(t, n_syn / VF["i"] * motor.RPM, direction)
            assert abs(out[1]) < 1e-9 and abs(out[3]) < 1e-15  # no slip, no torque
            for n in np.linspace(-1500.0, 3000.0, 61):
                M = c.output(t, n / VF["i"] * motor.RPM, direction)[1]
                # the contactor's Kloss curve at the speed shifted by n_s - n_syn
                want = float(KLOSS_VF.torque(n + (VF["n_s"] - n_syn)))
                assert M == pytest.approx(want, rel=1e-9, abs=1e-9), (t, n)
                assert abs(M) <= KLOSS_VF.M_k * (1 + 1e-12)  # the breakdown torque is the limit


def test_vf_at_rated_frequency_equals_the_contactor_with_the_same_kloss_data():
    contactor = motor.drive({**VF, "control": motor.CONTACTOR})
    for values in (VF, {**VF, "characteristic": motor.KLOSS}):
        for c in _vf_converters(values):
            c.step(0.0, 1e-3, 0.0, 1)
            c.step(3.0, 1e-3, 0.0, 1)  # the ramp has ended: folded into base
            assert c.state[vfd.COUNT] == 0 and c.reference(3.0) == pytest.approx(W_S, rel=1e-15)
            d = motor.drive({**values, "control": motor.CONTACTOR})
            for w in np.linspace(-10.0, 40.0, 201):
                got, want = c.output(3.0, float(w), 1), d.evaluate(float(w), 1)
                assert got == pytest.approx(tuple(float(x) for x in want), rel=1e-12, abs=1e-12)
    assert contactor.characteristic == KLOSS_VF


def _kloss_slip(M: float) -> float:
    """The stable slip at which Kloss's curve gives M (N.m): s_k (M_k/M - sqrt((M_k/M)^2 - 1))."""
    x = KLOSS_VF.M_k / M
    return KLOSS_VF.s_k * (x - math.sqrt(x * x - 1.0))


def test_vf_on_a_rigid_inertia_follows_the_frequency_less_the_slip_that_carries_the_load():
    J = 0.19  # kg.m2 at the motor, the cart with payload
    load = 3100 * 0.25 / (75 * 0.94)  # W r / (i eta) = 11 N.m at the motor
    values = {**VF, "ramp_time": 10.0}
    rows = _rigid(values, J, load, 16.0, h=1e-3)
    t, w, M, ref = rows.T
    a = W_S / 10.0  # rad/s2 of the reference
    ramp = (t > 3.0) & (t < 9.9)  # the slip carries the load and the acceleration J a
    s_ramp = _kloss_slip(load + J * a)
    assert np.allclose(ref[ramp] - w[ramp], s_ramp * W_S, rtol=5e-3)
    assert np.allclose(M[ramp], load + J * a, rtol=5e-3)
    held = t > 12.0  # at rated frequency: the steady slip of the load alone
    s_load = _kloss_slip(load)
    assert np.allclose(w[held], W_S * (1.0 - s_load), rtol=1e-6)
    # near the working section's line through n_s and the rated point: 70 rpm x 0.55 M_n / M_n
    M_n = VF["P_n"] / (VF["n_n"] * motor.RPM)
    assert s_load * VF["n_s"] == pytest.approx((VF["n_s"] - VF["n_n"]) * load / M_n, rel=0.05)
    assert np.all(np.abs(M) <= KLOSS_VF.M_k)


@pytest.mark.parametrize("changes", [{}, {"shaper": 2, "jerk_time": 0.4}, {"shaper": 3, "ramp_time": 1.0}])
def test_vf_has_the_reference_chain_of_the_speed_controlled_converter(changes):
    """The ramp, S-curve and shaper of control 1 (r = w_ref / its rated speed): the same normalized
    reference and the same queue of changes."""
    a, b = vfd.Converter({**TRAVEL, **changes}), vfd.Converter({**VF, **changes})
    rng = np.random.default_rng(3)
    t, d = 0.0, 0
    for _ in range(2000):
        if rng.random() < 0.01:
            d = int(rng.choice([-1, 0, 1]))
        for c in (a, b):
            c.step(t, 0.01, 0.0, d)
        t += 0.01
        assert b.reference(t) / W_S == pytest.approx(a.reference(t) / W_N, rel=1e-12, abs=1e-15)
        assert b.state[vfd.COUNT] == a.state[vfd.COUNT]
        assert b.state[vfd.TIMES:vfd.SIZES] == a.state[vfd.TIMES:vfd.SIZES]
        assert b.state[vfd.INTEGRATOR] == 0.0  # no speed controller


# ---- the eigen-analysis: the swing mode with the speed loop -------------------------------------
def _modes(with_loop: bool):
    subs = {P[n]: D[n] for n in PARAM_NAMES}
    subs.update({qi: 0 for qi in q})
    keep = [0, 1, 2, 3, 5]  # q5 held by the hoist brake
    A = np.array(paper.A_printed.subs(subs).evalf(), float)[np.ix_(keep, keep)]
    C = np.array(paper.C_printed.subs(subs).evalf(), float)[np.ix_(keep, keep)]
    C[4, 4] += D["m2"] * D["g"] * D["L"]
    B = np.zeros_like(C)
    if with_loop:  # M1 = -i^2 eta K_p (dq1 + q1/T_i): the PI on the motor speed, reduced to q1
        k = TRAVEL["i"] ** 2 * TRAVEL["eta"] * TRAVEL["K_p"]
        B[0, 0] += k
        C[0, 0] += k / TRAVEL["T_i"]
    n = len(keep)
    Ai = np.linalg.inv(A)
    S = np.block([[np.zeros((n, n)), np.eye(n)], [-Ai @ C, -Ai @ B]])
    lam = scipy.linalg.eigvals(S)
    return np.sort(np.abs(lam.imag[lam.imag > 1e-9]))


def test_the_speed_loop_puts_the_swing_mode_at_sqrt_g_over_l():
    omega = math.sqrt(D["g"] / D["L"])
    # without the loop the cart moves with the swing: sqrt(g/l (1 + m2/m)), m the cart with the
    # driveline's inertias at the wheel, m1 + (J1 + J2 + J3)/r^2
    m = D["m1"] + (D["J1"] + D["J2"] + D["J3"]) / D["r"] ** 2
    free = _modes(False)[0]
    assert free == pytest.approx(omega * math.sqrt(1 + D["m2"] / m), rel=0.01)
    looped = _modes(True)[0]
    assert looped == pytest.approx(omega, rel=0.03)


# ---- the full model through the master -------------------------------------------------------------
def _residual(res, span: float) -> float:
    """Largest |q6| (rad) after the stop's shaped ramp has ended (and half a second more)."""
    t, q6, d = res["time"], res["q[6]"], res["travel.direction"]
    t_stop = t[np.argmax((d == 0) & (t > 1.0))]
    after = t > t_stop + span + 0.5
    assert np.count_nonzero(after) > 5000  # more than a swing period
    return float(np.max(np.abs(q6[after])))


@pytest.fixture(scope="module")
def residuals(fmu_dir):
    sc = load("vfd_start_stop")
    omega = math.sqrt(9.81 / 6.0)
    out = {}
    for name, items in {"none": [], "zv": ["travel.shaper=zv"], "zvd": ["travel.shaper=zvd"],
                        "ei": ["travel.shaper=ei"],
                        "zvd_long": ["travel.shaper=zvd", f"travel.shaper_omega={math.sqrt(9.81 / 7.2)!r}"],
                        "zvd_short": ["travel.shaper=zvd", f"travel.shaper_omega={math.sqrt(9.81 / 4.8)!r}"],
                        "zv_long": ["travel.shaper=zv", f"travel.shaper_omega={math.sqrt(9.81 / 7.2)!r}"]
                        }.items():
        s = apply(sc, items)
        res = run(s, fmu_dir=fmu_dir, progress=False, check=True)
        d = s.travel.values
        sh = shaping.design(int(d["shaper"]), d["shaper_omega"])
        out[name] = _residual(res, sh.duration + d["ramp_time"])
        assert name != "none" or d["shaper_omega"] == omega
    print({k: f"{math.degrees(v):.4f} deg" for k, v in out.items()})
    return out


def test_zv_cuts_the_residual_swing_after_the_stop_by_90_percent(residuals):
    assert math.degrees(residuals["none"]) > 2.0  # the unshaped ramp leaves a swing of degrees
    assert residuals["zv"] <= 0.1 * residuals["none"]
    assert residuals["ei"] <= 0.1 * residuals["none"]


def test_zvd_keeps_80_percent_with_the_rope_length_20_percent_off(residuals):
    assert residuals["zvd"] <= 0.1 * residuals["none"]
    assert residuals["zvd_long"] <= 0.2 * residuals["none"]
    assert residuals["zvd_short"] <= 0.2 * residuals["none"]
    # ZV is less robust: theory |cos(pi r/2)| at r = sqrt(7.2/6) gives 0.14, ZVD cos^2 0.02
    assert residuals["zv_long"] > residuals["zvd_long"]


def test_vf_zv_cuts_the_residual_swing_of_the_softer_drive_too(fmu_dir):
    """Open-loop V/f: the cart slips under the frequency, its motion less prescribed than under
    the speed loop; ZV designed for sqrt(g/l) still removes most of the swing (measured 3.65 deg
    unshaped, 0.26 deg with ZV, 0.10 deg with ZVD; the speed loop 4.23, 0.13, 0.013 deg)."""
    out = {}
    for name in ("none", "zv"):
        s = apply(load("vfd_start_stop"), ["travel.control=vf", f"travel.shaper={name}"])
        assert s.travel.values["control"] == motor.VF
        assert "open-loop V/f" in s.travel.describe() and "M_k = 50.08 N.m" in s.travel.describe()
        res = run(s, fmu_dir=fmu_dir, progress=False, check=True)
        d = s.travel.values
        span = shaping.design(int(d["shaper"]), d["shaper_omega"]).duration + d["ramp_time"]
        out[name] = _residual(res, span)
        # the cart runs near n_s less the slip: 0.5 m/s x n_s/n_n at no load
        assert 0.49 < float(np.max(res["v_cart"])) < 0.54
    assert math.degrees(out["none"]) > 2.0
    assert out["zv"] <= 0.15 * out["none"]


# ---- the FMU in both builds ---------------------------------------------------------------------------
def _builds(fmu_dir):
    return {"pythonfmu": fmu_dir / "MotorCharacteristic.fmu",
            "standalone": fmu_dir / "standalone" / "MotorCharacteristic.fmu"}


@pytest.mark.parametrize("control", ["converter", "vf"])
def test_both_builds_give_the_same_rows_for_a_vfd_scenario(fmu_dir, control):
    items = ["travel.shaper=zvd", "travel.jerk_time=0.3", f"travel.control={control}"]
    sc = apply(load("vfd_start_stop"), items, {"stop_time": 24.0})
    a = run(sc, fmu_dir=fmu_dir, progress=False, check=True)
    b = run(sc, fmu_dir=fmu_dir, progress=False, check=True, fmus="standalone")
    assert a.names == b.names
    for n in a.names:
        assert np.array_equal(a[n], b[n]), n
    assert np.ptp(a["v_cart"]) > 0.4


def _start(extra=None):
    return {"control": 1, "shaper": 2, "jerk_time": 0.3, **(extra or {})}


@pytest.mark.parametrize("control", [1, 2])
def test_a_state_saved_in_the_middle_of_a_ramp_continues_identically(fmu_dir, control):
    out = {}
    for build, path in _builds(fmu_dir).items():
        r = Run(path, start=_start({"control": control}))
        vr = [r.vr[n] for n in ("M", "M_motor", "slip", "P")]
        for k in range(150):  # 1.5 s: the first impulse's ramp is running
            r.set("w", 0.01 * k / 150)
            r.step(0.01)
        state = r.slave.getFMUstate()
        data = r.slave.serializeFMUstate(state)
        def go_on(r=r, vr=vr):  # 3 s from 1.5 s, with a stop at 2.5 s
            rows = []
            for k in range(300):
                r.set("direction", 0 if k == 100 else (1 if k < 100 else 0))
                r.set("w", 0.02 * math.sin(k / 30))
                r.slave.doStep(1.5 + k * 0.01, 0.01)
                rows.append(r.slave.getReal(vr))
            return rows

        first = go_on()
        r.slave.freeFMUstate(state)
        restored = r.slave.deSerializeFMUstate(data)
        r.set("direction", 1)
        r.slave.setFMUstate(restored)
        r.slave.freeFMUstate(restored)
        again = go_on()
        assert again == first, build
        assert len({tuple(x) for x in first}) > 100  # it did something
        out[build] = first
        r.close()
    assert out["pythonfmu"] == out["standalone"]


@pytest.mark.parametrize("bad, words", [
    ({"ramp_time": 0.0}, "parameter ramp_time = 0.0 s is outside its range (0, 10000] s: must be > 0"),
    ({"shaper": 7}, "parameter shaper = 7 must be one of [0, 1, 2, 3] (none, zv, zvd, ei)"),
    ({"K_p": float("nan")}, "parameter K_p = nan N.m.s/rad is outside its range"),
    ({"jerk_time": 1.5}, "parameter jerk_time = 1.5 s must be <= ramp_time/2 = 1.0 s"),
    ({"control": 3}, "parameter control = 3 must be one of [0, 1, 2]"),
    ({"control": 2, "characteristic": 4}, "parameter control = 2 (open-loop V/f) needs Kloss data: "
                                          "characteristic = 4 must be one of [2, 3]"),
    ({"control": 2, "characteristic": 1, "ramp_time": -1.0},
     "parameter control = 2 (open-loop V/f) needs Kloss data: characteristic = 1 must be one of [2, 3]"),
    ({"control": 2, "shaper_omega": 0.0}, "parameter shaper_omega = 0.0 rad/s is outside its range"),
])
def test_bad_converter_parameters_are_refused_alike_in_both_builds(fmu_dir, bad, words):
    from fmpy.fmi1 import FMICallException

    seen = {}
    for build, path in _builds(fmu_dir).items():
        r = Run(path, start=_start(bad), initialize=False)
        with pytest.raises(FMICallException):
            r.slave.exitInitializationMode()
        seen[build] = [m for m in r.messages if "parameter" in m]
        assert any(words in m for m in seen[build]), (build, r.messages)
        r.slave.freeInstance()
    assert seen["pythonfmu"] == seen["standalone"]
    assert motor.problems({**TRAVEL, **bad}) and words in motor.problems({**TRAVEL, **bad})[0]


def test_the_scenario_takes_the_converter_words_and_designs_for_the_rope(fmu_dir):
    sc = load("vfd_start_stop")
    assert sc.travel.values["control"] == motor.CONVERTER
    assert sc.travel.values["shaper_omega"] == math.sqrt(9.81 / 6.0)
    s = apply(sc, ["travel.shaper=zvd", "travel.ramp_time=3", "L=8"])
    assert s.travel.values["shaper"] == 2 and s.travel.values["ramp_time"] == 3.0
    assert s.travel.values["shaper_omega"] == math.sqrt(9.81 / 8.0)  # follows the rope
    from railcart.cosim import ScenarioError

    with pytest.raises(ScenarioError, match="shaper.*must be one of none, zv, zvd, ei"):
        apply(sc, ["travel.shaper=zx"])


@pytest.mark.parametrize("control", ["converter", "vf"])
def test_the_hot_path_and_the_python_path_of_the_pythonfmu_build_give_the_same_rows(fmu_dir, tmp_path,
                                                                                    control):
    """RAILCART_HOT_PATH=0: every FMI call through the Python slave (its converter calls vfd.c by
    ctypes); 1: the wrapper's native plan (rc_vfd_plan_*) without Python. The same CSV."""
    import os
    import subprocess
    import sys

    out = {}
    for hot in ("1", "0"):
        path = tmp_path / f"hot{hot}.csv"
        res = subprocess.run([sys.executable, "-m", "railcart", "simulate", "vfd_start_stop", "--fmu-dir",
                              str(fmu_dir), "--set", "travel.shaper=ei", "--set", f"travel.control={control}",
                              "--stop-time", "8", "-o", str(path)],
                             capture_output=True, text=True, env={**os.environ, "RAILCART_HOT_PATH": hot},
                             timeout=600)
        assert res.returncode == 0, res.stderr
        out[hot] = path.read_bytes()
    assert out["1"] == out["0"] and len(out["1"]) > 1e6
