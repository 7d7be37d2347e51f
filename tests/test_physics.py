"""The cart model against independent truths, through the in-process Python API.

Energy balance, the closed-form solution of the classical 2-DOF model (the
paper's verification, Eq. 13), stick-slip friction that holds and never
reverses, and agreement of the integrators. Each check runs on the compiled
stepper (the FMU's default) and, marked slow, on the scipy reference (Radau).
"""

import math

import numpy as np
import pytest

from railcart.physics.cart import Cart, Inputs
from railcart.physics.parameters import DEFAULTS as D
from railcart.physics.parameters import problems
from railcart.physics.run import simulate

#: the integrators each physics check runs on: the FMU's default, and the reference (slow)
SOLVERS = ["compiled", pytest.param("radau", marks=pytest.mark.slow)]

M_HOLD = D["m2"] * D["g"] * D["R"]  # drum torque holding the payload (N·m)
WR = D["W"] * D["r"]  # travel resistance at the slow-speed shaft (N·m)


@pytest.mark.parametrize("solver", SOLVERS)
def test_energy_conserved_without_damping_and_resistance(solver):
    """No b, no W: T + U - W_in stays constant over a minute of lifting and travel.

    Shafts softened 100x so the undamped driveline modes do not make the run slow;
    the balance does not depend on the parameter values.
    """
    v = {k: 0.0 for k in ("b1", "b2", "b3", "b6", "W")}
    v.update(c1=1e5, c2=4e4, c3=3e4)
    out = simulate(60.0, 0.5, Inputs(M1=300.0, M2=1.005 * M_HOLD), values=v,
                   q0=[0, 0, 0, 0, 0, 0.05], rtol=1e-6, solver=solver)
    assert out["W_in"][-1] > 1e5  # the inputs did real work
    assert np.all(out["E_diss"] == 0.0)
    assert np.max(np.abs(out["E_residual"])) < 1e-7 * out["W_in"][-1]


@pytest.mark.parametrize("solver", SOLVERS)
def test_dissipated_energy_matches_loss_with_damping_and_friction(solver):
    """E_diss (integrated in the state) equals W_in - (T + U) + (T + U)_0, and an
    independent trapezoidal quadrature of the loss power from the outputs."""
    M1 = 1.8 * WR
    out = simulate(8.0, 0.002, Inputs(M1=M1, M2=1.02 * M_HOLD), solver=solver)
    E = out["E_kin"] + out["E_pot"]
    loss = out["W_in"] - (E - E[0])
    assert out["E_diss"][-1] > 1e3
    np.testing.assert_allclose(out["E_diss"], loss, atol=1e-6 * out["W_in"][-1])
    assert np.all(np.diff(out["E_diss"]) >= 0)  # friction and dampers never create energy
    # independent quadrature: dampers from the velocities, friction from its forces
    dq = [out[f"dq[{i}]"] for i in range(1, 7)]
    P = (D["b1"] * (dq[0] - dq[1]) ** 2 + D["b2"] * (dq[1] - dq[2]) ** 2
         + D["b3"] * (dq[2] - dq[3] / D["r"]) ** 2 + D["b6"] * dq[5] ** 2
         - out["M_brake"] * dq[0] - out["F_resistance"] * dq[3] - out["M_hoist_brake"] * dq[4])
    quad = np.concatenate([[0], np.cumsum((P[1:] + P[:-1]) / 2 * np.diff(out["time"]))])
    assert quad[-1] == pytest.approx(out["E_diss"][-1], rel=0.01)


def classical_2dof(t, F, W, m1, m2, L, g):
    """Closed-form solution of Eq. (13) from rest: cart velocity and swing angle."""
    w = math.sqrt((m1 + m2) * g / (m1 * L))
    v = (F - W) / (m1 + m2) * (t + m2 / (m1 * w) * np.sin(w * t))
    phi = -(F - W) / ((m1 + m2) * g) * (1 - np.cos(w * t))
    return v, phi, w


@pytest.mark.parametrize("solver", SOLVERS)
def test_negligible_inertias_reproduce_the_classical_2dof_model(solver):
    """The paper's verification: tiny driveline and hoist inertias, drum held,
    no swing damping (Eq. 13 has none)."""
    F = 5000.0
    tiny = {"J1": 1e-3, "J2": 1e-3, "J3": 1e-3, "J4": 1e-3, "b6": 0.0}
    out = simulate(20.0, 0.02, Inputs(M1=F * D["r"], M2=0.0, M2st=1e6), values=tiny, solver=solver)
    v_ref, phi_ref, w = classical_2dof(out["time"], F, D["W"], D["m1"], D["m2"], D["L"], D["g"])
    assert np.all(out["hoist_brake_holding"][1:] == 1)
    assert np.max(np.abs(out["v_cart"] - v_ref)) < 0.005 * np.max(v_ref)
    phi = np.radians(out["swing_deg"])
    assert np.max(np.abs(phi - phi_ref)) < 0.01 * np.max(np.abs(phi_ref))
    if solver != "compiled":
        return  # the integrator is checked above; the model's claim below needs one of them
    # the real inertias change the motion noticeably (Fig. 8 and 9 of the paper)
    real = simulate(20.0, 0.02, Inputs(M1=F * D["r"], M2=0.0, M2st=1e6), values={"b6": 0.0},
                    solver=solver)
    assert np.max(np.abs(real["v_cart"] - v_ref)) > 0.02 * np.max(v_ref)


@pytest.mark.parametrize("solver", SOLVERS)
def test_travel_resistance_holds_the_cart_below_breakaway(solver):
    """A torque step of 0.45 W r overshoots to less than W r at the wheel: no motion."""
    out = simulate(3.0, 0.01, Inputs(M1=0.45 * WR), solver=solver)
    assert np.max(out["M_shaft3"]) < WR
    assert np.max(np.abs(out["q[4]"])) < 1e-12 and np.max(np.abs(out["v_cart"])) < 1e-12
    assert np.all(out["cart_standstill"] == 1)
    assert np.all(np.abs(out["F_resistance"]) <= D["W"])
    # the driveline wound up statically against the held cart
    late = out["time"] > 1.0
    assert np.mean(out["M_shaft3"][late]) == pytest.approx(0.45 * WR, rel=0.01)
    moving = simulate(3.0, 0.01, Inputs(M1=1.2 * WR), solver=solver)
    assert moving["q[4]"][-1] > 0.01 and moving["cart_standstill"][-1] == 0


@pytest.mark.parametrize("solver", SOLVERS)
def test_brake_stops_and_holds_without_reversing(solver):
    """Travel, then motor off and brake on: the driveline comes to rest and stays."""
    M1st = 3000.0

    def u(t, y):
        return Inputs(M1=1.8 * WR, M2=0.0, M2st=1e6) if t < 6.0 else Inputs(M1st=M1st, M2st=1e6)

    out = simulate(20.0, 0.01, u, solver=solver)
    t = out["time"]
    assert out["v_cart"][t <= 6.0].max() > 0.15
    stopped = np.flatnonzero(out["brake_holding"] == 1)
    assert stopped.size and t[stopped[0]] < 8.0
    after = stopped[0]
    assert np.all(out["brake_holding"][after:] == 1)  # held to the end
    assert np.max(np.abs(out["dq[1]"][after:])) < 1e-12
    assert np.ptp(out["q[1]"][after:]) < 1e-9
    # the brake moment never exceeds M1st and always opposes the motion of q1
    assert np.all(np.abs(out["M_brake"]) <= M1st * (1 + 1e-12))
    assert np.all(out["M_brake"] * out["dq[1]"] <= 1e-9)
    # the cart only moves by the elastic deflection of the held driveline
    k = 1 / (1 / D["c1"] + 1 / D["c2"] + 1 / D["c3"]) / D["r"] ** 2  # N/m at the cart
    F_max = D["m2"] * D["g"] * np.sin(np.radians(np.abs(out["swing_deg"]).max())) + D["W"]
    assert np.ptp(out["q[4]"][after:]) < 2 * F_max / k
    assert out["q[4]"][-1] > out["q[4]"][after] - 2 * F_max / k


@pytest.mark.slow
def test_rk4_reproduces_radau():
    u = Inputs(M1=1.8 * WR, M2=1.02 * M_HOLD)
    a = simulate(4.0, 0.01, u, solver="radau", rtol=1e-8)
    b = simulate(4.0, 0.01, u, solver="rk4", rk4_dt=2e-4)
    for name in ("v_cart", "M_coupling", "swing_deg", "rope_length"):
        scale = np.max(np.abs(a[name]))
        assert np.max(np.abs(a[name] - b[name])) < 1e-4 * scale, name


@pytest.mark.parametrize("solver", SOLVERS)
def test_small_angle_model_agrees_for_small_and_differs_for_large_swing(solver):
    small = dict(q0=[0, 0, 0, 0, 0, 0.01])
    a = simulate(6.0, 0.02, Inputs(M2=M_HOLD, M2st=1e6), **small, solver=solver)
    b = simulate(6.0, 0.02, Inputs(M2=M_HOLD, M2st=1e6), small_angle=True, **small, solver=solver)
    assert np.max(np.abs(a["swing_deg"] - b["swing_deg"])) < 1e-3 * np.max(np.abs(a["swing_deg"]))
    big = dict(q0=[0, 0, 0, 0, 0, 0.6])
    a = simulate(6.0, 0.02, Inputs(M2=M_HOLD, M2st=1e6), **big, solver=solver)
    b = simulate(6.0, 0.02, Inputs(M2=M_HOLD, M2st=1e6), small_angle=True, **big, solver=solver)
    assert np.max(np.abs(a["swing_deg"] - b["swing_deg"])) > 0.05 * np.max(np.abs(a["swing_deg"]))


def test_parameter_problems_name_variable_and_value():
    bad = dict(D, m2=-1.0, c1=float("nan"))
    msgs = problems(bad)
    assert any("m2" in m and "-1.0" in m for m in msgs)
    assert any("c1" in m and "nan" in m for m in msgs)
    assert problems(dict(D, L=0.5))  # below l_min
    assert not problems(D)


def test_rope_tension_at_rest_is_the_payload_weight():
    cart = Cart(D)
    y = cart.state_of(np.zeros(6), np.zeros(6))
    out = cart.outputs(y, Inputs(M2=M_HOLD, M2st=1e6), [1, 0, 0])
    assert out["rope_tension"] == pytest.approx(D["m2"] * D["g"])
    assert out["M_hoist_brake"] == pytest.approx(0.0, abs=1e-6)
