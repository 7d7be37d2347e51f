"""The compiled stepper (RODAS4 in C) against the Python reference.

Independent truths: the sympy derivation (generated C equals generated.py and
the derivation's derivatives), the reference Stepper (scipy Radau at tight
tolerance) fed the same inputs per step, the closed-form 2-DOF solution and
the energy balance (the assertions of test_physics.py, run with the compiled
stepper), and runs restored from a saved state, which must agree to the bit.
"""

import ctypes
import importlib.util
import logging
import random
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from conftest import random_point

from railcart.physics import compiled, layout
from railcart.physics import derivation as d
from railcart.physics import generated as gen
from railcart.physics.cart import FRICTION_COORDS, I_V, Cart, Inputs
from railcart.physics.integrate import CartState, Stepper
from railcart.physics.parameters import DEFAULTS as D
from railcart.physics.run import simulate

pytestmark = pytest.mark.skipif(not compiled.LIBRARY.available(),
                                reason=f"no compiled stepper: {compiled.LIBRARY.unavailable_reason()}")

M_HOLD = D["m2"] * D["g"] * D["R"]  # drum torque holding the payload (N·m)
WR = D["W"] * D["r"]  # travel resistance at the slow-speed shaft (N·m)
MS, W0 = 1.8 * WR, 2.094  # linear motor characteristic M1 = Ms (1 - dq1 / w0)
CHECKED = ("v_cart", "M_coupling", "M_shaft3", "swing_deg", "rope_length", "rope_tension", "E_diss",
           "q[4]")


def _dp(a):
    return np.ascontiguousarray(a, float).ctypes.data_as(ctypes.POINTER(ctypes.c_double))


# -- generated C ----------------------------------------------------------------------

@pytest.mark.slow  # the scipy reference path
def test_generated_c_file_is_up_to_date():
    assert d.c_source_path().read_text() == d.generate_c()


@pytest.mark.slow  # sympy
def test_mass_matrix_couples_only_q4_to_q6():
    """stepper.c solves the driveline rows by division: A must be diagonal on q1..q3."""
    for form in (d.matrix_form(), d.small_angle_form()):
        for i in range(6):
            for j in range(6):
                if i != j and (i < 3 or j < 3):
                    assert form.A[i, j] == 0


def _random_point(rng):
    p, qv, vv, av, M1, M2 = random_point(rng)
    return p, np.array(qv), np.array(vv), np.array(av), M1, M2


@pytest.mark.parametrize("tag", ["nonlinear", "small_angle"])
def test_compiled_functions_equal_generated_py_at_random_states(tag):
    lib = compiled.LIBRARY.get()
    mass_py, forces_py = getattr(gen, f"mass_{tag}"), getattr(gen, f"forces_{tag}")
    rng = random.Random(7)
    for _ in range(50):
        p, qv, vv, av, M1, M2 = _random_point(rng)
        pt = np.array([p[n] for n in gen.PARAM_NAMES])
        A_py, f_py = np.zeros((6, 6)), np.zeros(6)
        mass_py(qv, tuple(pt), A_py)
        forces_py(qv, vv, M1, M2, tuple(pt), f_py)
        A, f, A2, f2 = np.zeros(36), np.zeros(6), np.zeros(36), np.zeros(6)
        getattr(lib, f"rc_mass_{tag}")(_dp(qv), _dp(pt), _dp(A))
        getattr(lib, f"rc_forces_{tag}")(_dp(qv), _dp(vv), M1, M2, _dp(pt), _dp(f))
        getattr(lib, f"rc_model_{tag}")(_dp(qv), _dp(vv), M1, M2, _dp(pt), _dp(A2), _dp(f2))
        np.testing.assert_allclose(A.reshape(6, 6), A_py, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(f, f_py, rtol=1e-12, atol=1e-10)
        np.testing.assert_array_equal(A2, A)
        np.testing.assert_allclose(f2, f, rtol=1e-14, atol=1e-12)
        E = np.zeros(3)
        lib.rc_energies(_dp(qv), _dp(vv), _dp(pt), _dp(E))
        np.testing.assert_allclose(E, gen.energies(qv, vv, tuple(pt)), rtol=1e-13)
        assert lib.rc_loss_power(_dp(vv), _dp(pt)) == pytest.approx(gen.loss_power(vv, tuple(pt)),
                                                                    rel=1e-13)
        S = np.zeros(3)
        lib.rc_payload(_dp(qv), _dp(vv), _dp(av), _dp(pt), _dp(S))
        np.testing.assert_allclose(S, gen.payload(qv, vv, av, tuple(pt)), rtol=1e-13, atol=1e-12)


@pytest.mark.slow  # sympy
@pytest.mark.parametrize("tag", ["nonlinear", "small_angle"])
def test_generated_jacobian_equals_the_derivation(tag):
    """d(f - A a)/dq and d(f - A a)/dv printed in C against sympy's derivatives, evaluated."""
    lib = compiled.LIBRARY.get()
    form = d.matrix_form() if tag == "nonlinear" else d.small_angle_form()
    res = (d.accelerations_free(form) - form.A * d.ddq).applyfunc(d._plain)
    qs = [sp.Symbol(f"q{i + 1}") for i in range(6)]
    vs = [sp.Symbol(f"v{i + 1}") for i in range(6)]
    Jq, Jv = res.jacobian(qs), res.jacobian(vs)
    fun = sp.lambdify([qs, vs, [sp.Symbol(f"a{i + 1}") for i in range(6)], [sp.Symbol(n, positive=True)
                       for n in gen.PARAM_NAMES], sp.Symbol("M1", real=True), sp.Symbol("M2", real=True)],
                      [Jq.tolist(), Jv.tolist()], "math")
    jac = getattr(lib, f"rc_jacobian_{tag}")
    rng = random.Random(3)
    for _ in range(20):
        p, qv, vv, av, M1, M2 = _random_point(rng)
        pt = np.array([p[n] for n in gen.PARAM_NAMES])
        Dq, Dv = np.zeros(36), np.zeros(36)
        jac(_dp(qv), _dp(vv), _dp(av), _dp(pt), _dp(Dq), _dp(Dv))
        ref_q, ref_v = (np.array(x, float) for x in fun(qv, vv, av, pt, M1, M2))
        np.testing.assert_allclose(Dq.reshape(6, 6), ref_q, rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(Dv.reshape(6, 6), ref_v, rtol=1e-12, atol=1e-10)


# -- the model functions in C against cart.Cart ------------------------------------------

def _random_state(rng, modes):
    y = rng.normal(size=15) * np.r_[1e-4, 1e-4, 1e-3, 1, 0.5, 0.3, np.full(6, 0.3), np.full(3, 1e3)]
    for k, c in enumerate(FRICTION_COORDS):
        if modes[k] == 0:
            y[I_V + c] = 0.0
    return y


@pytest.mark.parametrize("small_angle", [False, True])
def test_rhs_events_and_modes_equal_the_python_cart(small_angle):
    cart = Cart(D, small_angle=small_angle)
    cs = compiled.CompiledStepper(cart)
    lib, h = cs.lib, cs.handle
    rng = np.random.default_rng(5)
    for trial in range(300):
        modes = [int(m) for m in rng.choice([-1, 0, 1], size=3)]
        y = _random_state(rng, modes)
        u = Inputs(M1=rng.uniform(-3000, 3000), M2=rng.uniform(0.9, 1.1) * M_HOLD,
                   M1st=rng.choice([0.0, 800.0]), M2st=rng.choice([0.0, 2000.0]))
        cs.set_inputs(u)
        md = np.array(modes, float)
        dy, g, a, F = np.zeros(15), np.zeros(6), np.zeros(6), np.zeros(3)
        assert lib.rc_eval_rhs(h, y.ctypes.data, md.ctypes.data, dy.ctypes.data) == 0
        assert lib.rc_eval_events(h, y.ctypes.data, md.ctypes.data, g.ctypes.data) == 0
        assert lib.rc_eval_dynamics(h, y.ctypes.data, md.ctypes.data, a.ctypes.data, F.ctypes.data) == 0
        ref = cart.rhs(y, u, modes)
        np.testing.assert_allclose(dy, ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))
        np.testing.assert_allclose(g, cart.events(y, u, modes), rtol=1e-12, atol=1e-9)
        for k in range(3):
            if modes[k] == 0:
                assert a[FRICTION_COORDS[k]] == 0.0  # held exactly
        # resolve_modes: elements at rest, with and without a breakaway
        yr = y.copy()
        rest = [k for k in range(3) if rng.random() < 0.6]
        for k in rest:
            yr[I_V + FRICTION_COORDS[k]] = rng.choice([0.0, 1e-10, -1e-10])
        must = {}
        if trial % 3 == 0 and rest:
            must[rest[0]] = int(rng.choice([-1, 1]))
        ms = np.array([must.get(k, 0) for k in range(3)], float)
        yc, mc = yr.copy(), md.copy()
        assert lib.rc_eval_resolve(h, yc.ctypes.data, mc.ctypes.data, ms.ctypes.data) == 0
        modes_ref, y_ref = cart.resolve_modes(yr, u, modes, must)
        assert [int(m) for m in mc] == modes_ref
        np.testing.assert_array_equal(yc, y_ref)


# -- stepping against the reference -----------------------------------------------------

def _run(stepper, cart, t_end, h, u_of, q0=None):
    """Outputs per step, inputs u_of(t, y) sampled at the start of each step."""
    at_rest = cart.state_of(np.zeros(6), np.zeros(6))
    st = CartState.start(cart, q0, None, u_of(0.0, at_rest), h_next=min(h, 1e-3))
    E0 = sum(cart.energy(st.y))
    rows, transitions = [cart.outputs(st.y, u_of(0.0, st.y), st.modes, E0)], []
    for i in range(int(round(t_end / h))):
        res = stepper.step(st, (i + 1) * h - st.t, u_of(st.t, st.y))
        assert res.status == "ok", res.message
        transitions += res.transitions
        rows.append(cart.outputs(st.y, u_of(st.t, st.y), st.modes, E0))
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}, transitions


def _lifting(t, y):
    return Inputs(M1=MS * (1 - y[I_V] / W0), M2=1.02 * M_HOLD)


def _assert_close(got, ref, rel, names=CHECKED):
    for name in names:
        scale = max(np.max(np.abs(ref[name])), 1e-12)
        err = np.max(np.abs(got[name] - ref[name]))
        assert err <= rel * scale, f"{name}: {err:.3g} > {rel:g} * {scale:.3g}"


@pytest.mark.slow  # the scipy reference path
@pytest.mark.parametrize("h, t_end", [(0.001, 0.8), (0.01, 3.0)])
def test_start_with_lifting_reproduces_the_reference(h, t_end):
    """The paper's start with lifting, motor characteristic sampled per step."""
    cart = Cart(D)
    ref, _ = _run(Stepper(cart, "radau", rtol=1e-9), cart, t_end, h, _lifting)
    tight, _ = _run(compiled.CompiledStepper(cart, rtol=1e-9), cart, t_end, h, _lifting)
    _assert_close(tight, ref, 2e-7)
    default, _ = _run(compiled.CompiledStepper(cart, rtol=1e-6), cart, t_end, h, _lifting)
    _assert_close(default, ref, 2e-4)
    assert np.max(ref["M_coupling"]) > 1.5 * ref["M_coupling"][-1]  # the start transient is compared


@pytest.mark.slow  # the scipy reference path
def test_brake_to_standstill_reproduces_the_reference():
    """Travel, then motor off and brake on: same stick-slip transitions, same standstill."""
    cart = Cart(D)

    def u(t, y):
        return Inputs(M1=1.8 * WR, M2=0.0, M2st=1e6) if t < 2.0 else Inputs(M1st=3000.0, M2st=1e6)

    ref, tr_ref = _run(Stepper(cart, "radau", rtol=1e-9), cart, 4.5, 0.02, u)
    got, tr_got = _run(compiled.CompiledStepper(cart, rtol=1e-10), cart, 4.5, 0.02, u)
    assert [t.split(": ", 1)[1] for t in tr_got] == [t.split(": ", 1)[1] for t in tr_ref]
    t_ref = [float(t.split()[2]) for t in tr_ref]
    t_got = [float(t.split()[2]) for t in tr_got]
    np.testing.assert_allclose(t_got, t_ref, atol=1e-7)  # event times: the integration error
    np.testing.assert_array_equal(got["brake_holding"], ref["brake_holding"])
    np.testing.assert_array_equal(got["cart_standstill"], ref["cart_standstill"])
    holding = got["brake_holding"] == 1
    assert holding.any()
    assert np.all(got["dq[1]"][holding] == 0.0)  # held exactly
    _assert_close(got, ref, 1e-6, names=("v_cart", "M_coupling", "swing_deg", "q[4]", "E_diss"))


@pytest.mark.slow  # the scipy reference path
def test_breakaway_from_the_travel_resistance_reproduces_the_reference():
    """0.8 W r overshoots W r: the stuck force reaches the limit inside a step."""
    cart = Cart(D)
    u = (lambda t, y: Inputs(M1=0.8 * WR))  # noqa: E731
    ref, tr_ref = _run(Stepper(cart, "radau", rtol=1e-9), cart, 1.5, 0.01, u)
    got, tr_got = _run(compiled.CompiledStepper(cart, rtol=1e-10), cart, 1.5, 0.01, u)
    assert len(tr_ref) >= 2 and [t.split(": ", 1)[1] for t in tr_got] == [t.split(": ", 1)[1] for t in tr_ref]
    np.testing.assert_allclose([float(t.split()[2]) for t in tr_got], [float(t.split()[2]) for t in tr_ref],
                               atol=1e-7)
    np.testing.assert_array_equal(got["cart_standstill"], ref["cart_standstill"])
    _assert_close(got, ref, 1e-6, names=("v_cart", "M_shaft3", "F_resistance", "q[4]"))


def test_events_located_to_1e_12_s():
    """At the located time the event function on the dense output is 0 to within 1e-12 s of its
    slope: the brake (sliding velocity of q1, decelerating at about M1st / J1) and a rope limit."""
    cart = Cart(dict(D, W=0.0))  # only the brake has events
    cs = compiled.CompiledStepper(cart)
    u = Inputs(M1st=3000.0)
    st = CartState.start(cart, None, [2.0, 2.0, 2.0, 0.5, 0, 0], u, h_next=1e-3)
    for _ in range(100):
        res = cs.step(st, 0.05, u)
        assert res.status == "ok"
        if res.transitions:
            break
    t_ev, k, g = cs.last_event()
    assert k == 0 and "brake M1st on q1 -> mode 0" in res.transitions[0]
    assert f"t = {t_ev:.9g} s" in res.transitions[0]
    slope = cart.dynamics(st.y, u, [1] + st.modes[1:])[0][0]  # deceleration of q1 (rad/s2)
    assert abs(slope) > 1.0 and abs(g) < 2e-12 * abs(slope)
    cart = Cart(dict(D, l_min=5.9))
    cs = compiled.CompiledStepper(cart)
    st = CartState(0.0, cart.state_of(np.zeros(6), np.zeros(6)), [1, 1, 1], 1e-3)
    for _ in range(400):
        res = cs.step(st, 0.01, Inputs(M2=1.5 * M_HOLD))
        if res.status != "ok":
            break
    t_ev, k, g = cs.last_event()
    assert res.status == "discard" and k == 3
    assert abs(g) < 1e-12 * D["R"] * 2.0  # l' = -R q5', q5' of order 1 rad/s


# -- the assertions of test_physics.py, with the compiled stepper ----------------------------

def _physics_module():
    path = Path(__file__).with_name("test_physics.py")
    spec = importlib.util.spec_from_file_location("_physics_tests", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("h", [0.001, 0.02, 0.5, 2.0])
def test_tiny_inertias_work_at_any_communication_step(h):
    """J1..J4 = 1e-3 kg.m2: stiff, and still the classical 2-DOF solution at any step size."""
    mod = _physics_module()
    F = 5000.0
    tiny = {"J1": 1e-3, "J2": 1e-3, "J3": 1e-3, "J4": 1e-3, "b6": 0.0}
    out = simulate(4.0, h, Inputs(M1=F * D["r"], M2=0.0, M2st=1e6), values=tiny, solver="compiled")
    v_ref, phi_ref, _ = mod.classical_2dof(out["time"], F, D["W"], D["m1"], D["m2"], D["L"], D["g"])
    assert np.max(np.abs(out["v_cart"] - v_ref)) < 0.005 * np.max(v_ref)
    assert np.max(np.abs(np.radians(out["swing_deg"]) - phi_ref)) < 0.01 * np.max(np.abs(phi_ref))


# -- discards, state ------------------------------------------------------------------------

def test_rope_limit_is_a_discard_and_leaves_the_state_unchanged():
    vals = dict(D, l_min=5.9)
    cart = Cart(vals)
    cs = compiled.CompiledStepper(cart)
    ref_stepper = Stepper(cart, "radau")
    u = Inputs(M2=1.5 * M_HOLD)
    sts = [CartState.start(cart, inputs=u, h_next=1e-3) for _ in range(2)]
    results = []
    for stepper, st in zip((cs, ref_stepper), sts):
        n = 0
        while n < 400:
            before = st.copy()
            res = stepper.step(st, 0.01, u)
            if res.status != "ok":
                break
            n += 1
        results.append((n, res))
        assert res.status == "discard"
        assert "l_min" in res.message and "drum fully wound" in res.message
        assert st.t == before.t and np.array_equal(st.y, before.y) and st.modes == before.modes
        assert st.h_next == before.h_next
    assert results[0][0] == results[1][0]  # the same communication step
    assert 0.5 < 0.01 * results[0][0] < 4.0


def test_slack_rope_is_a_discard():
    """A payload swung out 80 deg and the cart accelerated hard: the rope tension reaches zero."""
    cart = Cart(D)
    u = Inputs(M1=3e4, M2=M_HOLD, M2st=1e6)
    outcome = []
    for stepper in (compiled.CompiledStepper(cart), Stepper(cart, "radau")):
        st = CartState.start(cart, [0, 0, 0, 0, 0, 1.4], None, u, h_next=1e-3)
        n = 0
        while n < 200:
            res = stepper.step(st, 0.01, u)
            if res.status != "ok":
                break
            n += 1
        assert res.status == "discard" and "rope tension fell to zero" in res.message, res
        outcome.append((n, res.message))
    assert outcome[0][0] == outcome[1][0]


def test_state_restored_continues_bit_identically():
    cart = Cart(D)
    cs = compiled.CompiledStepper(cart)
    st = CartState.start(cart, inputs=_lifting(0, cart.state_of(np.zeros(6), np.zeros(6))), h_next=1e-3)
    cs.load_state(st, E0=sum(cart.energy(st.y)))

    def advance(n):
        rows = []
        for _ in range(n):
            cs.set_inputs(_lifting(cs.state[0], cs.state[compiled.S_Y:]))
            assert cs.c_step(cs.handle, cs.state[0], 0.003) in (compiled.RC_OK, compiled.RC_OK_EVENTS)
            rows.append(cs.out.copy())
        return np.array(rows)

    advance(200)
    saved = cs.state.copy()
    saved_dict = cs.cart_state().to_dict()
    a = advance(300)
    cs.state[:] = saved
    b = advance(300)
    assert np.array_equal(a, b)
    other = compiled.CompiledStepper(cart)  # a second instance, from the JSON form
    other.load_state(CartState.from_dict(saved_dict), E0=float(saved[compiled.S_E0]))
    cs = other
    c = advance(300)
    assert np.array_equal(a, c)


def test_outputs_equal_cart_outputs():
    cart = Cart(D)
    cs = compiled.CompiledStepper(cart)
    rng = np.random.default_rng(11)
    for _ in range(50):
        modes = [int(m) for m in rng.choice([-1, 0, 1], size=3)]
        y = _random_state(rng, modes)
        u = Inputs(M1=rng.uniform(-3000, 3000), M2=M_HOLD, M1st=rng.choice([0.0, 500.0]), M2st=1e6)
        st = CartState(0.0, y, modes, 1e-3)
        cs.load_state(st, E0=123.0)
        cs.set_inputs(u)
        out = cs.compute_outputs()
        ref = cart.outputs(y, u, modes, 123.0)
        assert list(ref) == list(layout.OUTPUT_NAMES)
        np.testing.assert_allclose(out, [ref[k] for k in layout.OUTPUT_NAMES], rtol=1e-12, atol=1e-9)


# -- fallback ---------------------------------------------------------------------------------

def test_without_a_compiler_simulate_falls_back_to_radau_with_a_warning(monkeypatch, tmp_path, caplog):
    import tempfile

    monkeypatch.setattr(compiled.LIBRARY, "_lib", None)
    monkeypatch.setattr(compiled.LIBRARY, "_reason", None)
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setenv("RAILCART_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    assert compiled.LIBRARY.get(quiet=True) is None
    monkeypatch.setattr(compiled.LIBRARY, "_reason", None)
    with caplog.at_level(logging.WARNING, logger="railcart"):
        out = simulate(0.1, 0.01, Inputs(M1=1.8 * WR), solver="compiled")
    assert "unavailable" in caplog.text
    ref = simulate(0.1, 0.01, Inputs(M1=1.8 * WR), solver="radau")
    np.testing.assert_array_equal(out["v_cart"], ref["v_cart"])


# -- the FMU class in-process (no pythonfmu C layer) ------------------------------------------

def _railcart_class():
    path = Path(__file__).resolve().parents[1] / "fmu_src" / "RailCart" / "RailCart.py"
    spec = importlib.util.spec_from_file_location("_RailCart_inprocess", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.RailCart


def _slave(cls, **start):
    s = cls(instance_name="cart")
    s.setup_experiment(0.0, None, None)
    for k, v in start.items():
        s.set_integer([s.vr[k]], [v]) if k == "solver" else s.set_real([s.vr[k]], [v])
    s.exit_initialization_mode()
    assert s.initialized, s.status
    return s


@pytest.mark.slow  # the scipy reference path
def test_fmu_class_compiled_default_agrees_with_radau_and_restores_bit_identically():
    cls = _railcart_class()
    fast, ref = _slave(cls), _slave(cls, solver=1)
    assert fast.fast is not None and ref.fast is None
    names = ["v_cart", "M_coupling", "swing_deg", "rope_length", "brake_holding"]
    vrs = [fast.vr[n] for n in names]
    inputs = [fast.vr["M1"], fast.vr["M2"]]
    rows = {id(fast): [], id(ref): []}
    saved = None
    for i in range(150):
        for s in (fast, ref):
            s.set_real(inputs, [MS * (1 - s["dq[1]"] / W0), 1.02 * M_HOLD])
            assert s.do_step(0.01 * i, 0.01), s.status
            rows[id(s)].append(s.get_real(vrs))
        if i == 99:
            saved = fast._get_fmu_state()
    a, b = np.array(rows[id(fast)]), np.array(rows[id(ref)])
    assert np.all(np.abs(a - b) <= 1e-4 * np.max(np.abs(b), axis=0))
    fast._set_fmu_state(saved)
    again = []
    for i in range(100, 150):
        fast.set_real(inputs, [MS * (1 - fast["dq[1]"] / W0), 1.02 * M_HOLD])
        assert fast.do_step(0.01 * i, 0.01)
        again.append(fast.get_real(vrs))
    assert np.array_equal(np.array(again), a[100:])


def test_fmu_class_bad_inputs_and_steps_fail_with_messages():
    cls = _railcart_class()
    s = _slave(cls)
    logged = []
    s.log = lambda msg, status=None, category=None, debug=False: logged.append(msg)
    s.set_real([s.vr["M1"]], [float("nan")])
    assert s.do_step(0.0, 0.01) is False and "non-finite input: M1 = nan" in logged[-1]
    s.set_real([s.vr["M1"]], [100.0])
    for h in (0.0, -1.0, float("nan"), float("inf")):
        assert s.do_step(0.0, h) is False and "must be positive" in logged[-1]
    assert s.do_step(0.5, 0.01) is False and "currentCommunicationPoint" in logged[-1]
    assert s.do_step(0.0, 0.01) is True


def test_fmu_class_falls_back_with_a_warning_without_the_compiled_stepper(monkeypatch, tmp_path):
    monkeypatch.setattr(compiled.LIBRARY, "_lib", None)
    monkeypatch.setattr(compiled.LIBRARY, "_reason", "compiled stepper unavailable: test")
    cls = _railcart_class()
    s = cls(instance_name="cart")
    logged = []
    s.log = lambda msg, status=None, category=None, debug=False: logged.append(msg)
    s.setup_experiment(0.0, None, None)
    s.exit_initialization_mode()
    assert s.initialized and s.fast is None and s.stepper.solver == "radau"
    assert any("solver = 0" in m and "Radau" in m for m in logged)
    assert s.do_step(0.0, 0.01)


def test_layout_header_is_generated_from_railcart_physics_layout():
    """cart_c/layout.h is what `python -m railcart.physics.layout` writes."""
    assert layout.HEADER.read_text() == layout.header()


@pytest.mark.slow  # compiles a library
def test_a_library_with_another_field_order_is_refused(tmp_path):
    """Same lengths, two fields swapped: the load refuses it, naming the first difference."""
    import shutil

    src = tmp_path / "cart_c"
    shutil.copytree(compiled.SOURCE_DIR, src, ignore=shutil.ignore_patterns("*.so"))
    shutil.copy(compiled.SOURCE_DIR.parent / "pyrepr.h", tmp_path)
    text = (src / "layout.h").read_text()
    swapped = text.replace("W,l_min,", "l_min,W,")
    assert swapped != text
    (src / "layout.h").write_text(swapped)
    lib = compiled.native.Library("railcart_cart", src, compiled.SOURCES, compile=("cart.c",))
    so = lib.compile_into(tmp_path / "out")
    with pytest.raises(RuntimeError, match="layout differs from railcart.physics.layout: .*W,l_min"):
        compiled.LIBRARY.configure(ctypes.CDLL(str(so)))
    assert layout.CFG.offset("W") == 17  # the Python side is unchanged
