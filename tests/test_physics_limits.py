"""The physics under bad and extreme input: parameter and start-value ranges, brakes of
any size, bounded work per step, and no scipy for the compiled stepper.

Independent truths: the braked rigid body (stop time J v / M, stop angle J v^2 / (2 M)),
the impulse as the limit of ever larger integrated brakes (differences falling as
1 / M), conservation of the generalized momenta of the coordinates the impulse does not
act on, and the energy balance E_residual.
"""

from __future__ import annotations

import math
import random
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from railcart.physics import compiled, motor
from railcart.physics import generated as gen
from railcart.physics import parameters as par
from railcart.physics.cart import I_EDISS, I_V, Cart, Inputs
from railcart.physics.integrate import MAX_EVALUATIONS, CartState, Stepper
from railcart.physics.parameters import DEFAULTS as D
from railcart.physics.run import simulate

ROOT = Path(__file__).resolve().parents[1]
#: the compiled stepper (the FMU's default) in the fast loop; the scipy/Python reference marked slow
SOLVERS = ("compiled", *(pytest.param(s, marks=pytest.mark.slow) for s in ("radau", "bdf", "lsoda", "rk4")))
M_HOLD = D["m2"] * D["g"] * D["R"]  # drum torque holding the payload (N·m)
needs_compiled = pytest.mark.skipif(not compiled.LIBRARY.available(),
                                    reason=f"no compiled stepper: {compiled.LIBRARY.unavailable_reason()}")


def _stepper(cart: Cart, solver: str, rtol: float = 1e-6):
    if solver == "compiled":
        if not compiled.LIBRARY.available():
            pytest.skip(f"no compiled stepper: {compiled.LIBRARY.unavailable_reason()}")
        return compiled.CompiledStepper(cart, rtol=rtol)
    return Stepper(cart, solver, rtol=rtol)


def _start(cart: Cart, q0, dq0, u: Inputs) -> CartState:
    return CartState.start(cart, q0, dq0, u)


# ---- parameter ranges ------------------------------------------------------------------
def _shipped_cart_values():
    """[cart] tables of the shipped scenarios and the cross-check case, and values the tests use."""
    out = {}
    for path in [*sorted((ROOT / "examples" / "scenarios").glob("*.toml")),
                 ROOT / "crosscheck" / "RailCartSystem" / "RailCartSystem.toml"]:
        cart = tomllib.loads(path.read_text()).get("cart", {})
        out[path.name] = {k: v for k, v in cart.items() if k in par.BY_NAME}
    out["tests: negligible inertias"] = {"J1": 1e-3, "J2": 1e-3, "J3": 1e-3, "J4": 1e-3, "b6": 0.0}
    out["tests: soft shafts, no losses"] = {"b1": 0.0, "b2": 0.0, "b3": 0.0, "b6": 0.0, "W": 0.0,
                                            "c1": 1e5, "c2": 4e4, "c3": 3e4}
    out["tests: short rope range"] = {"l_min": 5.9}
    out["tests: light payloads"] = {"m2": 2000.0, "L": 4.0}
    return out


def test_every_parameter_has_a_finite_range_holding_defaults_and_shipped_values():
    for p in par.ALL + par.NUMERICS:
        assert p.min is not None and p.max is not None, p.name
        assert math.isfinite(p.min) and math.isfinite(p.max) and p.min < p.max, p.name
        assert p.problem(p.default) is None, p.name
    assert set(par.BY_NAME) == {p.name for p in par.ALL + par.NUMERICS}
    assert par.problems(D) == []
    for where, values in _shipped_cart_values().items():
        assert par.problems({**D, **values}) == [], where


def _outside(p: par.Parameter):
    below = p.min - max(1.0, abs(p.min))
    above = p.max * 10.0 if p.max > 0 else p.max + 1.0
    return [below, above, 1e300, -1e300, math.inf, -math.inf, math.nan]


@pytest.mark.parametrize("name", [p.name for p in par.ALL + par.NUMERICS])
def test_out_of_range_parameters_are_refused_naming_value_unit_and_range(name):
    p = par.BY_NAME[name]
    for bad in _outside(p):
        msgs = par.problems({name: bad})
        assert len(msgs) == 1, (name, bad, msgs)
        msg = msgs[0]
        assert f"parameter {name} = {float(bad)!r}" in msg, msg
        assert p.range_text() in msg, msg
        if p.unit != "1":
            assert p.unit in msg, msg
    # the bounds themselves are allowed (all ranges are closed)
    assert p.problem(p.min) is None and p.problem(p.max) is None


def test_range_message_form():
    assert par.problems({"R": 1e300}) == [
        "parameter R = 1e+300 m is outside its range [0.001, 10] m: must be <= 10"]
    assert par.problems({"rk4_dt": 1e-12})[0].startswith("parameter rk4_dt = 1e-12 s is outside")
    assert "default_tolerance = 1e+300" in par.problems({"default_tolerance": 1e300})[0]
    assert "not a number" in par.problems({"m1": "heavy"})[0]
    # the combination checks stay
    assert "l_max" in par.problems({"L": 20.0})[0]
    assert "l_min" in par.problems({"l_min": 7.0, "l_max": 6.5})[0]


def _corner(rng: random.Random) -> dict[str, float]:
    v = {p.name: rng.choice((p.min, p.max)) for p in par.ALL}
    v["l_min"], v["l_max"] = par.BY_NAME["l_min"].min, par.BY_NAME["l_max"].max
    v["L"] = rng.choice((0.02, 999.0))
    return v


@pytest.mark.slow  # many model points
@needs_compiled
def test_corners_of_the_ranges_keep_model_energies_and_stepper_finite():
    """Every parameter at one end of its range: the model, its energies, the outputs and a
    compiled step stay finite (or the step fails with a message), never overflow."""
    rng = random.Random(8)
    for _ in range(40):
        v = _corner(rng)
        assert par.problems(v) == [], v
        cart = Cart(v)
        q0, dq0 = [0.0, 0.0, 0.0, 0.0, 0.0, 0.3], [1.0, 1.0, 1.0, 0.5, 0.2, 0.1]
        assert par.start_problems(v, q0, dq0) == []
        u = Inputs(M1=1e3, M2=1e3, M1st=1e4, M2st=0.0)
        st = _start(cart, q0, dq0, u)
        assert all(math.isfinite(e) for e in cart.energy(st.y)), v
        out = cart.outputs(st.y, u, st.modes, sum(cart.energy(st.y)))
        assert all(math.isfinite(x) for x in out.values()), (v, out)
        res = compiled.CompiledStepper(cart).step(st, 1e-3, u)
        assert res.status in ("ok", "discard", "error"), res
        assert res.status == "ok" or res.message, res
        assert np.all(np.isfinite(st.y)), (v, res)


# ---- numerics and solver ------------------------------------------------------------------
def test_numerics_and_solver_choices():
    assert [p.name for p in par.NUMERICS] == ["rk4_dt", "default_tolerance"]
    assert par.BY_NAME["rk4_dt"].default == 1e-4 and par.BY_NAME["default_tolerance"].default == 1e-6
    assert par.BY_NAME["rk4_dt"].min >= 1e-7
    tol = par.BY_NAME["default_tolerance"]
    assert tol.min >= 1e-12 and tol.max <= 0.1
    assert par.SOLVERS == {0: "compiled", 1: "radau", 2: "bdf", 3: "lsoda", 4: "rk4"}
    for ok in (0, 1, 2, 3, 4, 2.0, np.int32(3)):
        assert par.solver_problem(ok) is None, ok
    for bad in (9, -1, 5, 1.5, True, "radau", None, math.nan):
        msg = par.solver_problem(bad)
        assert msg and "solver" in msg and repr(bad) in msg and "4 (rk4)" in msg, (bad, msg)


# ---- start values ------------------------------------------------------------------------
def test_start_values_out_of_range_are_refused_naming_them():
    zero = [0.0] * 6
    assert par.start_problems(D, zero, zero) == []

    def msgs(q=None, dq=None, values=D):
        return par.start_problems(values, q or zero, dq or zero)

    m = msgs(q=[1e300, 0, 0, 0, 0, 0])
    assert len(m) == 1 and "q[1] = 1e+300 rad" in m[0] and "range" in m[0]
    m = msgs(dq=[1e300, 0, 0, 0, 0, 0])
    assert len(m) == 1 and "dq[1] = 1e+300 rad/s" in m[0]
    m = msgs(q=[0, 0, 0, math.nan, 0, 0], dq=[0, 0, 0, -math.inf, 0, 0])
    assert "q[4] = nan m" in m[0] and "dq[4] = -inf m/s" in m[1]
    for phi in (2.0, math.pi / 2, -math.pi / 2):
        m = msgs(q=[0, 0, 0, 0, 0, phi])
        assert len(m) == 1 and f"q[6] = {phi!r} rad" in m[0] and "90 deg" in m[0], m
    m = msgs(q=[0, 0, 0, 0, 100.0, 0])  # rope 6 - 0.1 x 100 = -4 m
    assert len(m) == 1 and "q[5] = 100.0 rad" in m[0] and "rope length" in m[0]
    m = msgs(q=[0, 0, 0, 0, 50.0, 0])  # exactly l_min: strictly inside is needed
    assert len(m) == 1 and "rope length 1 m" in m[0]
    # every start value at its bound, parameters at their largest: finite energies, no refusal
    big = {**D, **{p.name: p.max for p in par.PHYSICAL if p.name not in ("L", "R")},
           "l_max": 1000.0}
    for sign in (1, -1):
        q = [sign * par.START_BOUNDS[f"q[{i}]"][1] for i in (1, 2, 3, 4)] + [0.0, sign * 1.5]
        q[1] = -q[1]  # the largest twists
        dq = [sign * par.START_BOUNDS[f"dq[{i}]"][1] for i in range(1, 7)]
        assert par.start_problems(big, q, dq) == [], (q, dq)
        assert all(math.isfinite(e) for e in gen.energies(q, dq, par.parameter_tuple(big)))


def test_simulate_refuses_bad_start_values_and_numerics():
    with pytest.raises(ValueError, match=r"q\[1\] = 1e\+300"):
        simulate(0.1, 0.01, q0=[1e300, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="rk4_dt = 1e-12"):
        simulate(0.1, 0.01, solver="rk4", rk4_dt=1e-12)


# ---- motor parameters ----------------------------------------------------------------------
_USES = {"P_n": 3, "n_n": 3, "n_s": 3, "lambda_k": 3, "M_k": 2, "s_k": 2, "M_start": 1, "n_0": 1,
         "i": 3, "eta": 3}
#: the frequency converter's parameters, checked with control = 1
_CONVERTER = {name: 3 for name in motor.CONVERTER_PARAMETERS if name != "n_n"}


def test_motor_parameters_have_finite_ranges_and_overflow_is_named():
    for p in motor.REAL_PARAMETERS:
        assert p.min is not None and p.max is not None and math.isfinite(p.max), p.name
        assert p.problem(p.default) is None, p.name
    for name, preset in motor.PRESETS.items():
        assert motor.problems(preset.values) == [], name
    assert set(_USES) | set(_CONVERTER) == set(motor.REAL_BY_NAME)
    for name, c in {**_USES, **_CONVERTER}.items():
        extra = {"control": motor.CONVERTER} if name in _CONVERTER else {}
        for bad in (1e300, -1e300, math.nan):
            msgs = motor.problems({"characteristic": c, **extra, name: bad})
            assert msgs and f"parameter {name} = {bad!r}" in msgs[0], (name, bad, msgs)
            with pytest.raises(ValueError, match=name):
                motor.drive({"characteristic": c, **extra, name: bad})
    m = motor.problems({"characteristic": 4, "table": "0:1e300, 1500:0"})
    assert m and "1e+300" in m[0] and "table" in m[0]


def test_motor_characteristics_finite_at_the_corners_of_the_ranges():
    rng = random.Random(4)
    w = np.linspace(-500.0, 500.0, 41)  # rad/s at the driven shaft
    for _ in range(60):
        c = rng.choice((1, 2, 3))
        v = {"characteristic": c,
             **{p.name: rng.choice((p.min if p.min_inclusive else p.min * (1 + 1e-9) or 1e-300, p.max))
                for p in motor.REAL_PARAMETERS}}
        if motor.problems(v):  # n_n >= n_s for the nameplate form
            v["n_n"], v["n_s"] = 1.0, 1e5
        d = motor.drive(v)
        for direction in (-1, 0, 1):
            out = d.evaluate(w, direction)
            assert all(np.all(np.isfinite(x)) for x in out), (v, direction)


# ---- brakes of any size --------------------------------------------------------------------
V0 = 0.5  # m/s of travel at the start
CASES = {
    # brake input -> (start q, start dq, inputs without the brake, coordinate it acts on)
    "M1st": ([0, 0, 0, 0, 0, 0], [V0 / D["r"]] * 3 + [V0, 0.0, 0.0], Inputs(M2st=1e6), 0),
    "M2st": ([0, 0, 0, 0, 0, 0.05], [V0 / D["r"]] * 3 + [V0, 1.5, 0.0], Inputs(M2=M_HOLD), 4),
}
#: |E_residual| after the stop, in units of the absolute tolerance of E_diss (rtol m2 g L =
#: 0.59 J): BDF and LSODA lose 5 and 1.4 of them at an ordinary 1e6 N.m brake already
RESIDUAL = {"compiled": 0.05, "radau": 0.05, "rk4": 0.05, "bdf": 20.0, "lsoda": 20.0}
ATOL_E = 1e-6 * D["m2"] * D["g"] * D["L"]


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("brake", [1e8, 1e12, 1e300])
@pytest.mark.parametrize("which", ["M1st", "M2st"])
def test_huge_brake_stops_and_holds_the_moving_driveline(solver, brake, which):
    cart = Cart(D)
    q0, dq0, u0, c = CASES[which]
    u = u0._replace(**{which: brake})
    st = _start(cart, q0, dq0, u)
    E0 = sum(cart.energy(st.y))
    stepper = _stepper(cart, solver)
    holding = "brake_holding" if which == "M1st" else "hoist_brake_holding"
    E_prev = 0.0
    for i in range(10):
        res = stepper.step(st, (i + 1) * 0.01 - st.t, u)
        assert res.status == "ok", res
        out = cart.outputs(st.y, u, st.modes, E0)
        assert out[holding] == 1.0 and st.y[I_V + c] == 0.0, (i, out[holding], st.y[I_V + c])
        assert out["E_diss"] >= E_prev  # never creates energy
        E_prev = out["E_diss"]
    J = D["J1"] if which == "M1st" else D["J4"] + D["R"] ** 2 * D["m2"]
    assert out["E_diss"] > 0.9 * 0.5 * J * dq0[c] ** 2  # at least the kinetic energy stopped
    assert out["E_residual"] <= 0.05 * ATOL_E  # no energy created
    assert abs(out["E_residual"]) <= RESIDUAL[solver] * ATOL_E, out["E_residual"]


def _stop_time(transitions) -> float:
    for tr in transitions:
        m = re.match(r"t = (\S+) s: brake M1st on q1 -> mode 0", tr)
        if m:
            return float(m.group(1))
    raise AssertionError(f"no stick of the brake in {transitions}")


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("brake", [1e6, 1e8, 1e9])
def test_braked_rotor_stops_in_the_time_and_angle_of_a_rigid_body(solver, brake):
    """Below the impulse threshold the stop is integrated: t = J1 v / M1st, angle
    J1 v^2 / (2 M1st), brake work = kinetic energy; the coupling torque c1 th1 + b1 (dq1 -
    dq2) it meets is below 4e-5 M1st during the stop (1e6: 4e-3)."""
    cart = Cart(D)
    q0, dq0, u0, _ = CASES["M1st"]
    u = u0._replace(M1st=brake)
    st = _start(cart, q0, dq0, u)
    w1 = dq0[0]
    t_ref = D["J1"] * w1 / brake
    # tight tolerance: at 1e-6 the cart's position, hence q1 = th1 + th2 + th3 + q4 / r, is
    # good to 4e-6 rad only, more than the stop angle
    res = _stepper(cart, solver, rtol=1e-10).step(st, min(0.01, 4 * t_ref), u)
    assert res.status == "ok", res
    rel = 1e-2 if brake < 1e7 else 1e-4
    assert _stop_time(res.transitions) == pytest.approx(t_ref, rel=rel)
    q = cart.q_of(st.y)
    assert q[0] == pytest.approx(D["J1"] * w1 ** 2 / (2 * brake), rel=rel)
    assert st.y[I_V] == 0.0 and st.modes[0] == 0
    # the brake took the rotor's kinetic energy; the dampers and the travel resistance add
    # less than b1 w^2 + W v = 9.6 kW over the step
    E_rotor = 0.5 * D["J1"] * w1 ** 2
    assert E_rotor * (1 - rel) <= st.y[I_EDISS] <= E_rotor + 1e4 * st.t


@pytest.mark.parametrize("solver", SOLVERS)
def test_impulse_keeps_the_other_momenta_and_books_the_kinetic_energy(solver):
    """M2st = 1e300 on the turning drum with the payload swung out 0.05 rad: the drum stops
    at once; the generalized momenta A(q) dq of the other coordinates are those of before
    (an impulse on q5 alone), the kinetic energy lost is in E_diss."""
    cart = Cart(D)
    q0, dq0, u0, _ = CASES["M2st"]
    u = u0._replace(M2st=1e300)
    st = _start(cart, q0, dq0, u)
    A0 = np.zeros((6, 6))
    gen.mass_nonlinear(cart.q_of(st.y), cart.p, A0)
    p0 = A0 @ st.y[I_V:I_V + 6]
    T0 = cart.energy(st.y)[0]
    res = _stepper(cart, solver).step(st, 1e-9, u)
    assert res.status == "ok", res
    assert any("hoist brake M2st on q5 stopped at once" in t for t in res.transitions), res.transitions
    assert st.y[I_V + 4] == 0.0 and st.modes[2] == 0
    A1 = np.zeros((6, 6))
    gen.mass_nonlinear(cart.q_of(st.y), cart.p, A1)
    p1 = A1 @ st.y[I_V:I_V + 6]
    others = [0, 1, 2, 3, 5]
    np.testing.assert_allclose(p1[others], p0[others], rtol=1e-7, atol=1e-4)  # forces x 1e-9 s
    assert abs(st.y[I_V + 3] - V0) > 1e-3  # the cart did get a push through the coupling
    T1 = cart.energy(st.y)[0]
    assert st.y[I_EDISS] == pytest.approx(T0 - T1, rel=1e-6)
    assert T0 - T1 > 0.9 * 0.5 * D["J4"] * 1.5 ** 2


@pytest.mark.parametrize("solver", ["compiled", pytest.param("radau", marks=pytest.mark.slow)])
def test_impulse_is_the_limit_of_ever_larger_integrated_brakes(solver):
    """dq4, dq6, E_diss after 1 ms with M2st = 1e7, 1e8, 1e9 (integrated stops of 0.5 ms to
    5 us) approach those of the impulse (M2st = 1e300) as 1 / M2st."""
    cart = Cart(D)
    q0, dq0, u0, _ = CASES["M2st"]

    def after(brake):
        u = u0._replace(M2st=brake)
        st = _start(cart, q0, dq0, u)
        res = _stepper(cart, solver, rtol=1e-10).step(st, 1e-3, u)
        assert res.status == "ok", res
        return st.y[[I_V + 3, I_V + 5, I_EDISS]]

    limit = after(1e300)
    d = [after(b) - limit for b in (1e7, 1e8, 1e9)]
    for k in range(3):
        assert 8 < d[0][k] / d[1][k] < 12 and 8 < d[1][k] / d[2][k] < 12, [x[k] for x in d]
    assert np.all(np.abs(d[2]) <= 1e-5 * np.abs(limit))


@pytest.mark.parametrize("solver", SOLVERS)
def test_negative_brake_moments_are_refused(solver):
    cart = Cart(D)
    for name in ("M1st", "M2st"):
        st = _start(cart, [0] * 6, [0] * 6, Inputs())
        before = st.copy()
        res = _stepper(cart, solver).step(st, 0.01, Inputs(**{name: -5000.0}))
        assert res.status == "error" and f"input {name} = -5000" in res.message, res
        assert st.t == before.t and np.array_equal(st.y, before.y)


@pytest.mark.parametrize("solver", SOLVERS)
def test_step_below_the_time_resolution_says_so(solver):
    cart = Cart(D)
    st = _start(cart, [0] * 6, [0] * 6, Inputs())
    res = _stepper(cart, solver).step(st, 1e-300, Inputs(M1=1000.0))
    assert res.status == "error" and "below the time resolution" in res.message, res
    assert "mass matrix" not in res.message


# ---- bounded work per step -----------------------------------------------------------------
def _moving(cart):
    u = Inputs(M1=1.8 * D["W"] * D["r"], M2=M_HOLD)
    return _start(cart, [0] * 6, [0] * 6, u), u


@pytest.mark.slow
def test_rk4_step_that_needs_too_many_internal_steps_is_refused_at_once():
    cart = Cart(D)
    st, u = _moving(cart)
    before = st.copy()
    res = Stepper(cart, "rk4", rk4_dt=1e-12).step(st, 1e-3, u)
    assert res.status == "error", res
    assert "1000000000 internal steps" in res.message and "rk4_dt" in res.message
    assert "shorter communication step" in res.message
    assert st.t == before.t and np.array_equal(st.y, before.y)
    res = Stepper(cart, "rk4").step(st, 1000.0, u)
    assert res.status == "error" and "10000000 internal steps" in res.message


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["radau", "bdf", "lsoda"])
def test_scipy_step_over_the_evaluation_budget_is_refused(solver):
    """A single 1000 s step: refused after MAX_EVALUATIONS model evaluations, state kept."""
    cart = Cart(D)
    st, u = _moving(cart)
    before = st.copy()
    stepper = Stepper(cart, solver)
    assert stepper.max_evaluations == MAX_EVALUATIONS < math.inf
    res = stepper.step(st, 1000.0, u)
    assert res.status == "error", res
    assert f"more than {MAX_EVALUATIONS} model evaluations" in res.message
    assert "shorter communication step" in res.message
    assert stepper.evaluations == MAX_EVALUATIONS + 1
    assert st.t == before.t and np.array_equal(st.y, before.y) and st.modes == before.modes


@needs_compiled
def test_compiled_step_over_the_step_budget_is_refused():
    cart = Cart(D)
    st, u = _moving(cart)
    before = st.copy()
    fast = compiled.CompiledStepper(cart)
    res = fast.step(st, 1000.0, u)
    assert res.status == "error", res
    assert "internal steps in this communication step" in res.message
    assert "shorter communication step" in res.message
    assert st.t == before.t and np.array_equal(st.y, before.y)
    assert fast.stats()["steps"] <= 200000


# ---- no scipy for solver 0 -----------------------------------------------------------------
@needs_compiled
def test_compiled_stepper_and_cart_fmu_class_do_not_import_scipy():
    code = f"""
import importlib.util, sys
import railcart.physics.integrate, railcart.physics.cart, railcart.physics.compiled
import railcart.physics.parameters, railcart.physics.motor, railcart.physics.generated
import railcart.physics.run
from railcart.physics.run import simulate
simulate(0.05, 0.01, solver="compiled")
path = {str(ROOT / "fmu_src" / "RailCart" / "RailCart.py")!r}
spec = importlib.util.spec_from_file_location("RailCart", path)
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)
s = mod.RailCart(instance_name="cart")
s.setup_experiment(0.0, None, None)
s.exit_initialization_mode()
assert s.initialized and s.fast is not None
assert s.do_step(0.0, 0.01)
print(sorted(m for m in sys.modules if m == "scipy" or m.startswith("scipy.")))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout
