"""The figures the optimizations need (cosim/results/report.py: residual_amplitude, t_travel, t_lost,
brake_held, brake_use)
against hand-made runs whose answers are known by construction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from railcart.cosim.results.report import FIGURES, SETTLED, SIGNALS, summarize, swing_amplitude, travel_time
from railcart.cosim.results.result import Result, table_from_columns
from railcart.physics.parameters import DEFAULTS

G = 9.81
ROPE = 5.0  # m
W = math.sqrt(G / ROPE)
A = 0.05  # rad: the swing's amplitude at the stop
DT = 0.01  # s
#: the held pendulum's decay rate b6/(2 m2 l^2) (1/s) with the default b6 and m2, and its frequency
SIGMA = DEFAULTS["b6"] / (2 * DEFAULTS["m2"] * ROPE**2)
W_D = math.sqrt(W**2 - SIGMA**2)
#: the swing's turning points at the stop: the envelope A times sqrt(1 - zeta^2) = W_D/W
PEAK = A * W_D / W


def values() -> dict[str, float]:
    return {**DEFAULTS, "g": G}


def run(t_end: float = 20.0, holds: bool = True, brake: bool = True, phase: float = 0.3) -> Result:
    """A made-up full cycle: the cart travels 0 -> 6 m in 8 s at constant speed, the brake is
    applied at 7.5 s (at 5.625 m) and holds from 8.5 s (slipping again at the very end unless
    ``holds``); from 8.5 s the payload swings freely, q6 = A exp(-sigma t') cos(w_d t' + phase),
    t' = t - 8.5, on l = 5 m with the default rope damping b6."""
    t = np.round(np.arange(0.0, t_end + DT / 2, DT), 10)
    q4 = 6.0 * np.minimum(t / 8.0, 1.0)
    v = np.where(t < 8.0, 6.0 / 8.0, 0.0)
    free = t >= 8.5
    tf = t - 8.5
    decay = np.exp(-SIGMA * tf)
    q6 = np.where(free, A * decay * np.cos(W_D * tf + phase), 0.02 * np.sin(t))
    dq6 = np.where(free, -A * decay * (SIGMA * np.cos(W_D * tf + phase) + W_D * np.sin(W_D * tf + phase)),
                   0.02 * np.cos(t))
    M1st = np.where(brake & (t >= 7.5), 3000.0, 0.0)
    bh = np.where(brake & free, 1.0, 0.0)
    if not holds:
        bh[-5:] = 0.0
    cols = {"time": t, "M_coupling": 800.0 * np.sin(3 * t), "swing_deg": np.degrees(q6), "v_cart": v,
            "q[4]": q4, "M1st": M1st, "brake_holding": bh, "M_brake": np.where(free, 900.0, 0.0),
            "E_diss": t * 10.0, "q[6]": q6, "dq[6]": dq6, "rope_length": np.full(t.shape, ROPE)}
    return Result(table_from_columns(cols), "made_up", "gauss-seidel", DT)


def test_the_new_figures_are_figures_and_their_signals_are_recorded():
    for f in ("residual_amplitude", "t_travel", "t_lost", "brake_held", "brake_use"):
        assert f in FIGURES
    assert {"q[6]", "dq[6]", "rope_length"} <= set(SIGNALS)
    from railcart.study import spec

    assert spec.SUMMARY_COLUMNS == SIGNALS  # a study's runs record what the figures read


def test_the_swing_amplitude_is_the_free_swings_amplitude_at_every_phase():
    t = np.linspace(0.0, 10.0, 1001)
    for l in (2.0, 6.0, 10.0):
        w = math.sqrt(G / l)
        amp = swing_amplitude(A * np.cos(w * t + 1.0), -A * w * np.sin(w * t + 1.0), np.full(t.shape, l), G)
        assert np.max(np.abs(amp - A)) < 1e-15
        # damped: the envelope A exp(-sigma t)
        sigma = 0.05
        wd = math.sqrt(w * w - sigma * sigma)
        e = np.exp(-sigma * t)
        q = A * e * np.cos(wd * t + 1.0)
        dq = -A * e * (sigma * np.cos(wd * t + 1.0) + wd * np.sin(wd * t + 1.0))
        assert np.max(np.abs(swing_amplitude(q, dq, np.full(t.shape, l), G, sigma) - A * e)) < 1e-15


def test_residual_amplitude_does_not_depend_on_where_the_run_ends():
    """The amplitude at the stop (8.5 s), whenever the run ends: 1 s after the stop (less than half
    the 4.5 s period) max |q6| misses the turning point; the phase-free envelope referred back to
    the stop is A."""
    v = values()
    long, short = summarize(run(20.0), v), summarize(run(9.5, phase=0.6), v)
    for s in (long, short):
        assert s.t_stop == pytest.approx(8.5)
        assert s.residual_amplitude == pytest.approx(math.degrees(PEAK), rel=1e-12)
    assert short.residual_swing < 0.9 * math.degrees(A)  # max |q6| after the stop: too small
    assert short.figures()["residual_amplitude"] == short.residual_amplitude
    # the median over the first swing period: a second of something else right after the stop
    # (a brake's wind-up, a shaped stop's last ramp) does not count, nor does what comes later
    r = run(20.0)
    r.table["q[6]"][r.time < 9.5] *= 1.5
    r.table["q[6]"][r.time > 13.0] *= 0.5
    assert summarize(r, v).residual_amplitude == pytest.approx(math.degrees(PEAK), rel=1e-12)


def test_travel_time_is_when_the_cart_stays_within_a_centimetre_of_its_end():
    s = summarize(run(), values())
    # q4 = 6 t/8 comes within 0.01 m of 6 m at t = 8 (1 - 0.01/6) = 7.98667 s: the sample 7.99 s
    assert s.t_travel == pytest.approx(7.99, abs=1e-9)
    assert s.figures()["t_travel"] == s.t_travel
    assert 8.0 * (1 - SETTLED / 6.0) < s.t_travel
    # a cart still moving at the end (or there less than a second) has no travel time
    t = np.arange(0.0, 10.0, DT)
    assert travel_time(t, 0.5 * t) is None
    assert travel_time(t, np.minimum(t, 9.5)) is None  # there for 0.49 s only
    assert travel_time(t, np.minimum(t, 8.0)) == pytest.approx(7.99, abs=1e-9)
    assert travel_time(t, np.zeros_like(t)) == 0.0  # never moved: arrived at once


def test_a_heavily_damped_swing_gives_its_turning_points():
    """zeta = 0.7 (b6 against a light payload on a short rope): the turning points of the swing are
    sqrt(1 - zeta^2) of its envelope; residual_amplitude decayed to the first turning point after
    the stop is |q6| there."""
    zeta = 0.7
    sigma = zeta * W
    wd = W * math.sqrt(1 - zeta**2)
    t = np.round(np.arange(0.0, 20.0 + DT / 2, DT), 10)
    free = t >= 8.5
    tf, e = t - 8.5, np.exp(-sigma * (t - 8.5))
    q6 = np.where(free, A * e * np.cos(wd * tf + 0.3), 0.0)
    dq6 = np.where(free, -A * e * (sigma * np.cos(wd * tf + 0.3) + wd * np.sin(wd * tf + 0.3)), 0.0)
    r = run(20.0)
    r.table["q[6]"], r.table["dq[6]"], r.table["swing_deg"] = q6, dq6, np.degrees(q6)
    s = summarize(r, {**values(), "b6": 2 * sigma * DEFAULTS["m2"] * ROPE**2})
    k0 = int(np.argmax(free))
    turn = np.flatnonzero(np.sign(dq6[k0 + 1:]) != np.sign(dq6[k0:-1]))  # dq6 changes sign
    k = k0 + int(turn[0]) + (1 if abs(dq6[k0 + turn[0] + 1]) < abs(dq6[k0 + turn[0]]) else 0)
    assert abs(q6[k]) >= abs(q6[k - 1]) and abs(q6[k]) >= abs(q6[k + 1])  # the first turning point
    assert math.radians(s.residual_amplitude) * math.exp(-sigma * (t[k] - 8.5)) == \
        pytest.approx(abs(q6[k]), rel=1e-2)  # the sample's time is the turning point's within DT/2
    # the envelope alone would be 1/sqrt(1 - zeta^2) = 1.4 times that


def test_an_overdamped_swing_has_the_largest_plain_envelope():
    """b6 large against m2 l^2: sigma >= 0.9 w, no swing to speak of; the largest
    sqrt(q6^2 + (dq6/w)^2) after the stop (no NaN from a damped frequency that does not exist)."""
    v = {**values(), "b6": 2 * 0.95 * W * DEFAULTS["m2"] * ROPE**2}
    s = summarize(run(20.0), v)
    amp = np.hypot(run(20.0)["q[6]"], run(20.0)["dq[6]"] / W)[run(20.0).time >= 8.5]
    assert s.residual_amplitude == pytest.approx(math.degrees(amp[: int(2 * math.pi / W / DT) + 1].max()),
                                                 rel=1e-12)


def test_the_time_lost_to_a_trapezoidal_start_and_stop_is_its_ramp_time():
    """0 -> 0.5 m/s in 2 s, 5 m at 0.5 m/s, 2 s down to rest at 6 m: 14 s for 6 m, i.e. 6/0.5 s
    plus the ramp time 2 s; the cart is within 1 cm of its end sqrt(2 * 0.01/0.25) s before."""
    t = np.round(np.arange(0.0, 16.0 + DT / 2, DT), 10)
    a, T = 0.25, 2.0
    v = np.clip(np.minimum(a * t, a * (14.0 - t)), 0.0, 0.5)
    x = np.where(t < T, a * t**2 / 2, np.where(t < 12.0, 0.5 + 0.5 * (t - T),
                                                6.0 - a * np.clip(14.0 - t, 0.0, None) ** 2 / 2))
    cols = {"time": t, "M_coupling": np.zeros_like(t), "swing_deg": np.zeros_like(t), "v_cart": v, "q[4]": x}
    s = summarize(Result(table_from_columns(cols), "trapezoid", "gauss-seidel", DT), values())
    assert s.t_travel == pytest.approx(14.0 - math.sqrt(2 * SETTLED / a), abs=DT)
    assert s.t_lost == pytest.approx(T - math.sqrt(2 * SETTLED / a), abs=DT)
    assert s.figures()["t_lost"] == s.t_lost and math.isnan(s.figures()["residual_amplitude"])


def test_brake_held_is_one_zero_or_nan():
    v = values()
    assert summarize(run(), v).figures()["brake_held"] == 1.0
    assert summarize(run(), v).figures()["brake_use"] == pytest.approx(900.0 / 3000.0, rel=1e-15)
    assert summarize(run(holds=False), v).figures()["brake_held"] == 0.0
    free = summarize(run(brake=False), v).figures()
    assert math.isnan(free["brake_held"]) and math.isnan(free["brake_use"])
    assert free["t_travel"] == pytest.approx(7.99, abs=1e-9)  # arriving needs no brake
    # without a brake (a converter holds the cart) the residual swing counts from the arrival
    # at rest at 8.0 s (arrived at 7.99 s at full speed), 0.5 s before the made-up free swing begins
    assert free["residual_amplitude"] == pytest.approx(math.degrees(PEAK) * math.exp(SIGMA * 0.5), rel=1e-12)


def test_the_stop_distance_of_a_made_up_run():
    f = summarize(run(), values()).figures()
    assert f["stop_distance"] == pytest.approx(6.0 - 5.625, abs=1e-12)  # applied at 5.625 m, stopped at 6 m
    assert f["stop_position"] == pytest.approx(6.0)
