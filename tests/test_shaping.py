"""Input shapers (physics/shaping.py) against independent truth: a pendulum whose suspension
point follows a ramped velocity command, integrated by scipy (solve_ivp, tight tolerances),
with the command unshaped and shaped by ``apply``.

The truth is the simulated swing, not the formula: the residual swing amplitude after the
command has settled, shaped over unshaped, must equal ``residual()``; it vanishes for ZV and ZVD
at the design frequency and follows the classical sensitivity curves (Singer & Seering 1990:
ZV |cos(pi r/2)|, ZVD cos^2(pi r/2); Singhose 1994: EI <= 5 % over a wider band than ZVD) over
the frequency ratio r = omega/omega_design = sqrt(l_design/l) in 0.5-1.5, i.e. a rope length
off by up to -56 %/+300 %; the +-20 % of a load-dependent rope is inside.

The amplitude of a damped free swing theta = C exp(-zeta w t) cos(w_d t - phi) at time t is
C exp(-zeta w t) = sqrt(theta^2 + ((dtheta + zeta w theta)/w_d)^2), whatever the phase
(undamped: the energy amplitude sqrt(theta^2 + (dtheta/w)^2)). V compares the shaped command
with the unshaped one started at the shaper's last impulse t_n (Singer & Seering's
exp(-zeta w t_n) factor), so the reference run is the unshaped command delayed by t_n.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from railcart.physics import shaping
from railcart.physics.shaping import Shaper, apply, design, pendulum_omega, residual

G = 9.81
L_DESIGN = 6.0  # m: the paper's rope
V_MAX = 0.5  # m/s
T_RAMP = 1.3  # s: not a multiple of the swing period (4.9 s): the unshaped ramp leaves a swing
RTOL, ATOL = 1e-11, 1e-13


def ramp_acceleration(t: float, accel: float = V_MAX / T_RAMP) -> float:
    """Acceleration (m/s2) of the velocity command 0 -> V_MAX in T_RAMP, a constant-rate ramp."""
    return accel if 0.0 <= t < T_RAMP else 0.0


def swing(l: float, shaper: Shaper, zeta: float = 0.0, delay: float = 0.0, linear: bool = True,
          accel: float = V_MAX / T_RAMP, settle: float = 2.0) -> tuple[float, float, float]:
    """Swing (theta rad, dtheta rad/s) of a pendulum of length l (m), damping ratio zeta, whose
    support follows the ramp shaped by ``shaper`` (by ``apply``) and started at ``delay`` (s),
    at a time (s) after the command has settled; returns (theta, dtheta, t).

    l theta'' + 2 zeta w l theta' + g sin theta = -a cos theta (linear: sin theta = theta,
    cos theta = 1), integrated piece by piece between the command's corners."""
    w = math.sqrt(G / l)

    def a(t: float) -> float:
        return apply(shaper, lambda s: ramp_acceleration(s - delay, accel), t)

    corners = sorted({delay + ti + s for ti in shaper.t for s in (0.0, T_RAMP)})
    t_end = corners[-1] + settle
    y = np.zeros(2)
    edges = [0.0, *[c for c in corners if c > 0.0], t_end]
    for t0, t1 in zip(edges[:-1], edges[1:]):
        if t1 <= t0:
            continue
        mid = 0.5 * (t0 + t1)
        a_mid = a(mid)  # the acceleration is constant on each piece

        def piece(t, y, a_mid=a_mid):
            th, om = y
            if linear:
                return [om, -2 * zeta * w * om - w * w * th - a_mid / l]
            return [om, -2 * zeta * w * om - (G * math.sin(th) + a_mid * math.cos(th)) / l]

        sol = solve_ivp(piece, (t0, t1), y, method="DOP853", rtol=RTOL, atol=ATOL)
        assert sol.success, sol.message
        y = sol.y[:, -1]
    assert a(t_end) == 0.0  # the command has settled: a free swing from here
    return float(y[0]), float(y[1]), t_end


def amplitude(th: float, om: float, l: float, zeta: float = 0.0) -> float:
    """The swing's amplitude (rad) at that moment, independent of its phase."""
    w = math.sqrt(G / l)
    wd = w * math.sqrt(1 - zeta * zeta)
    return math.hypot(th, (om + zeta * w * th) / wd)


def measured_ratio(l: float, shaper: Shaper, zeta: float = 0.0, **kw) -> float:
    """Residual swing amplitude with the shaped command over that of the unshaped command
    started at the shaper's last impulse, both at the same moment (the truth V stands for)."""
    none = design("none", 1.0)
    settle = 3.0
    th, om, t1 = swing(l, shaper, zeta, settle=settle, **kw)
    th0, om0, t0 = swing(l, none, zeta, delay=shaper.duration, settle=settle, **kw)
    assert t0 == pytest.approx(t1, abs=1e-12)
    return amplitude(th, om, l, zeta) / amplitude(th0, om0, l, zeta)


W_D = pendulum_omega(L_DESIGN)
KINDS = ("zv", "zvd", "ei")


def test_the_unshaped_ramp_leaves_the_swing_of_theory():
    """The reference itself: the ramp's residual amplitude (a/g) |2 sin(w T/2)| / ... of the
    linear pendulum, a / (l w^2) * 2 |sin(w T_RAMP / 2)| (a step up and a step down of the
    acceleration), so the ratios below divide by a known, non-zero swing."""
    th, om, _ = swing(L_DESIGN, design("none", 1.0))
    a = V_MAX / T_RAMP
    expected = a / G * 2 * abs(math.sin(W_D * T_RAMP / 2))
    assert amplitude(th, om, L_DESIGN) == pytest.approx(expected, rel=1e-8)
    assert expected > 0.01  # rad: a swing worth shaping


@pytest.mark.parametrize("kind", KINDS)
def test_shapers_are_unit_gain_trains_of_positive_impulses(kind):
    s = design(kind, W_D)
    assert sum(s.A) == pytest.approx(1.0, abs=1e-15) and all(a > 0 for a in s.A)
    assert s.t[0] == 0.0 and list(s.t) == sorted(s.t)
    T = 2 * math.pi / W_D
    assert s.duration == pytest.approx({"zv": T / 2, "zvd": T, "ei": T}[kind], rel=1e-14)
    # the shaped velocity command ends at the same speed, later by the shaper's duration, never overshooting
    v = lambda t: V_MAX * min(max(t / T_RAMP, 0.0), 1.0)  # noqa: E731
    ts = np.linspace(-1.0, T_RAMP + s.duration + 1.0, 400)
    shaped = np.array([apply(s, v, t) for t in ts])
    assert shaped[0] == 0.0 and shaped[-1] == pytest.approx(V_MAX, abs=1e-15)
    assert np.all(np.diff(shaped) >= -1e-15) and shaped.max() <= V_MAX + 1e-15
    assert apply(s, v, T_RAMP + s.duration - 1e-3) < V_MAX


@pytest.mark.parametrize("kind", ("zv", "zvd"))
def test_zv_and_zvd_remove_the_residual_swing_at_the_design_frequency(kind):
    s = design(kind, W_D)
    th, om, _ = swing(L_DESIGN, s)
    th0, om0, _ = swing(L_DESIGN, design("none", 1.0))
    assert amplitude(th, om, L_DESIGN) < 1e-8 * amplitude(th0, om0, L_DESIGN)
    assert residual(s, W_D) < 1e-12


def test_ei_leaves_its_tolerance_at_the_design_frequency_and_none_either_side():
    s = design("ei", W_D)
    assert measured_ratio(L_DESIGN, s) == pytest.approx(shaping.EI_TOLERANCE, abs=1e-6)
    # zero residual at two frequencies either side (the EI's "hump" design)
    r = np.linspace(0.5, 1.5, 20001)
    V = residual(s, r * W_D)
    left, right = r[r < 1][np.argmin(V[r < 1])], r[r > 1][np.argmin(V[r > 1])]
    assert V[r < 1].min() < 1e-3 and V[r > 1].min() < 1e-3
    for rr in (left, right):
        assert measured_ratio(L_DESIGN / rr**2, s) < 1e-3


# frequency ratios 0.5-1.5 and the rope lengths they stand for: r = sqrt(l_design / l)
RATIOS = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5)


@pytest.mark.parametrize("kind", KINDS)
def test_the_measured_residual_swing_equals_residual_over_the_frequency_ratio(kind):
    s = design(kind, W_D)
    for r in RATIOS:
        l = L_DESIGN / r**2
        V = residual(s, pendulum_omega(l))
        assert measured_ratio(l, s) == pytest.approx(V, abs=1e-6), (kind, r)


@pytest.mark.parametrize("kind, curve", [
    ("zv", lambda r: np.abs(np.cos(np.pi * r / 2))),
    ("zvd", lambda r: np.cos(np.pi * r / 2) ** 2),
])
def test_zv_and_zvd_follow_the_classical_sensitivity_curves(kind, curve):
    s = design(kind, W_D)
    r = np.linspace(0.5, 1.5, 1001)
    assert np.max(np.abs(residual(s, r * W_D) - curve(r))) < 1e-12
    for rr in (0.5, 0.8, 1.2, 1.5):  # and the pendulum says so
        assert measured_ratio(L_DESIGN / rr**2, s) == pytest.approx(float(curve(rr)), abs=1e-6)


def band(kind: str, limit: float = 0.05) -> tuple[float, float]:
    """The frequency ratios around 1 where V <= limit (residual() on a fine grid)."""
    r = np.linspace(0.5, 1.5, 100001)
    ok = residual(design(kind, W_D), r * W_D) <= limit + 1e-12  # EI: exactly the limit at r = 1
    k = int(np.argmin(np.abs(r - 1.0)))
    assert ok[k]
    lo, hi = k, k
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < len(r) - 1 and ok[hi + 1]:
        hi += 1
    return float(r[lo]), float(r[hi])


def test_zvd_and_ei_trade_time_for_robustness_and_ei_has_the_wider_band():
    zv, zvd, ei = (band(k) for k in KINDS)
    # ZVD: cos^2(pi r/2) <= 0.05 for |r - 1| <= 1 - 2 acos(sqrt(0.05))/pi
    half = 1 - 2 * math.acos(math.sqrt(0.05)) / math.pi
    assert zvd == pytest.approx((1 - half, 1 + half), abs=1e-4)
    w_zv, w_zvd, w_ei = (b - a for a, b in (zv, zvd, ei))
    assert w_zv < w_zvd < w_ei
    assert w_ei > 1.3 * w_zvd  # Singhose: the 5 % EI is about 40 % wider than ZVD for the same time
    assert design("ei", W_D).duration == design("zvd", W_D).duration > design("zv", W_D).duration
    # the pendulum: at the edges of the EI band, outside ZVD's, EI <= 5 % and ZVD above it
    for r in (ei[0] + 0.005, ei[1] - 0.005):
        l = L_DESIGN / r**2
        assert measured_ratio(l, design("ei", W_D)) <= 0.05
        assert measured_ratio(l, design("zvd", W_D)) > 0.05


@pytest.mark.parametrize("error", (-0.2, -0.1, 0.1, 0.2))
def test_a_wrong_rope_length_leaves_the_swing_residual_predicts(error):
    """The shaper is designed for l_design, the rope is l = l_design (1 + error): r = sqrt(l_d/l)."""
    l = L_DESIGN * (1 + error)
    r = math.sqrt(L_DESIGN / l)
    assert pendulum_omega(l) / W_D == pytest.approx(r, rel=1e-14)
    got = {k: measured_ratio(l, design(k, W_D)) for k in KINDS}
    for k in KINDS:
        assert got[k] == pytest.approx(residual(design(k, W_D), pendulum_omega(l)), abs=1e-6)
    assert got["zv"] == pytest.approx(abs(math.cos(math.pi * r / 2)), abs=1e-6)
    assert got["zvd"] == pytest.approx(math.cos(math.pi * r / 2) ** 2, abs=1e-6)
    # robust ones leave less than ZV off-design; within +-20 % of rope both stay under 7 %
    assert got["zvd"] < got["zv"] and got["ei"] < got["zv"]
    assert max(got["zvd"], got["ei"]) < 0.07


def test_the_nonlinear_pendulum_agrees_within_1e_3():
    """sin theta and cos theta kept: at a few degrees of swing the linear theory holds within 1e-3."""
    for kind in KINDS:
        s = design(kind, W_D)
        for r in (0.8, 1.0, 1.2):
            l = L_DESIGN / r**2
            got = measured_ratio(l, s, linear=False)
            assert got == pytest.approx(residual(s, pendulum_omega(l)), abs=1e-3), (kind, r)


@pytest.mark.parametrize("kind", ("zv", "zvd"))
def test_a_lightly_damped_pendulum(kind):
    """Designed with the damping (zeta = 0.05): zero at the design frequency; off it the damped
    residual(); designed without the damping, a residual of the damped pendulum remains."""
    zeta = 0.05
    s = design(kind, W_D, zeta)
    assert measured_ratio(L_DESIGN, s, zeta) < 1e-8
    for r in (0.8, 1.2):
        l = L_DESIGN / r**2
        assert measured_ratio(l, s, zeta) == pytest.approx(residual(s, pendulum_omega(l), zeta), abs=1e-6)
    undamped = design(kind, W_D)
    got = measured_ratio(L_DESIGN, undamped, zeta)
    assert got == pytest.approx(residual(undamped, W_D, zeta), abs=1e-6)
    assert got > 1e-3 if kind == "zv" else got > 1e-5


@pytest.mark.parametrize("args, fragment", [
    (("zz", 1.0), "shaper = 'zz': allowed are none, zv, zvd, ei"),
    ((7, 1.0), "shaper = 7: allowed are"),
    ((True, 1.0), "shaper = True: allowed are"),
    ((None, 1.0), "shaper = None: allowed are"),
    (("zv", 0.0), "omega = 0.0 rad/s: must be finite and > 0"),
    (("zvd", -1.0), "omega = -1.0 rad/s"),
    (("zv", math.nan), "omega = nan rad/s"),
    (("ei", math.inf), "omega = inf rad/s"),
    (("zv", 1.0, -0.1), "zeta = -0.1: must be in [0, 1)"),
    (("zv", 1.0, 1.0), "zeta = 1.0"),
    (("zvd", 1.0, math.nan), "zeta = nan"),
    (("ei", 1.0, 0.05), "'ei' is designed for an undamped pendulum: zeta = 0.05 must be 0"),
    (("ei", 1.0, 0.0, 0.0), "EI tolerance = 0.0: must be in (0, 1)"),
    (("ei", 1.0, 0.0, math.nan), "EI tolerance = nan"),
])
def test_design_refuses_what_it_cannot_design(args, fragment):
    with pytest.raises(ValueError) as exc:
        design(*args)
    assert fragment in str(exc.value)


def test_codes_are_the_names():
    for name, code in shaping.SHAPERS.items():
        assert design(code, W_D) == design(name, W_D)
    assert design("none", math.nan) == Shaper((1.0,), (0.0,))  # nothing to design: no frequency needed
    assert residual(design("none", 1.0), np.array([0.5, 2.0])).tolist() == [1.0, 1.0]


def test_the_sensitivity_plot_is_written(tmp_path):
    from railcart.cosim.presentation.plots import shaper_sensitivity

    path = shaper_sensitivity(tmp_path / "s.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20_000


# ---- in the full model: the cart on the frequency converter (travel_vfd) ------------------------
def _cruise_swing(fmu_dir, items: list[str], t_from: float, stop: float):
    """The swing amplitude (rad, phase-free, referred to t_from) of vfd_start_stop while the cart
    cruises: the scenario cut to ``stop`` s, before its travel stop at 5.5 m."""
    from railcart.cosim import load, run
    from railcart.cosim.results.report import residual_amplitude
    from railcart.cosim.scenarios.settings import apply as apply_settings

    sc = apply_settings(load("vfd_start_stop"), [f"simulation.stop_time={stop!r}", *items])
    res = run(sc, fmu_dir=fmu_dir, check=True)
    assert res["q[4]"][-1] < 5.5  # still cruising: no stop yet
    v = sc.cart_values()
    k = int(np.searchsorted(res.time, t_from))
    return residual_amplitude(res.time[k:], res["q[6]"][k:], res["dq[6]"][k:], res["rope_length"][k:], v["g"],
                              v["b6"], v["m2"], float(res.time[k])), v


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_in_the_full_model_a_shaped_start_leaves_the_swing_theory_predicts(fmu_dir, kind):
    """RailCart.fmu with the converter (vfd_start_stop: 10 t on 6 m, ramp 2 s to 0.5 m/s, PI speed
    loop): the start shaped for a rope 20 % short, right, 20 % long (travel.shaper_omega) against
    the unshaped start, the swing amplitude while cruising, both at the same moment: their ratio is
    residual() at sqrt(g/L) with the pendulum's damping ratio zeta = b6/(2 m2 L^2 w), times
    exp(zeta w t_n) (residual() compares with the unshaped start delayed by the shaper's duration
    t_n), within 0.02 (the speed loop prescribes the cart's motion only nearly: the payload's pull
    moves it a little)."""
    w = pendulum_omega(L_DESIGN)
    for error in (-0.2, 0.0, 0.2):
        w_design = pendulum_omega(L_DESIGN * (1 + error))
        s = design(kind, w_design)
        t_from = s.duration + 3.0  # both starts have ended (the 2 s ramp + the shaper)
        stop = t_from + 2.5
        shaped, v = _cruise_swing(fmu_dir, [f"travel.shaper={kind}", f"travel.shaper_omega={w_design!r}"],
                                  t_from, stop)
        plain, _ = _cruise_swing(fmu_dir, [], t_from, stop)
        zeta = v["b6"] / (2 * v["m2"] * L_DESIGN**2 * w)
        assert plain > math.radians(1.0)  # the unshaped start swings the payload by degrees
        expected = residual(s, w, zeta) * math.exp(zeta * w * s.duration)
        assert shaped / plain == pytest.approx(expected, abs=0.02), (kind, error, shaped / plain)
