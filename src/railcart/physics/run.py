"""The cart in-process, without FMI.

``simulate``: RailCart.fmu's computation without the FMU (the same steppers, a fixed output
step, inputs held over it or sampled by the stepper): what the physics tests check the FMUs
and the steppers against.

``Continuous``: one error-controlled integration across output points (no restart at each),
the inputs a function of the state at every stage, stick-slip friction, stops at once and rope
limits as located events, extra conditions ending an advance where they cross zero: the
integrator of the monolithic reference of a scenario (``railcart.cosim.judge.reference``, the judge
of the co-simulation's error and the benchmarks' baseline).
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from .cart import FRICTION_COORDS, I_V, STUCK, V_REST, Cart, Inputs, ModelError
from .integrate import MAX_TRANSITIONS, CartState, Stepper, nominal_scales
from .parameters import DEFAULTS, problems, start_problems

log = logging.getLogger("railcart")


def simulate(
    t_end: float,
    h: float = 0.01,
    inputs: Inputs | Callable[[float, np.ndarray], Inputs] = Inputs(),  # noqa: B008 - immutable
    values: dict[str, float] | None = None,
    q0=None,
    dq0=None,
    small_angle: bool = False,
    solver: str = "radau",
    rtol: float = 1e-6,
    rk4_dt: float = 1e-4,
) -> dict[str, np.ndarray]:
    """Outputs of the cart at t = 0, h, 2h, ... t_end, by name (see cart.OUTPUTS).

    inputs: constant Inputs, or a function (t, y) -> Inputs evaluated inside
    the integration (e.g. a motor characteristic of the state: monolithic).
    solver: "radau", "bdf", "lsoda", "rk4" (integrate.Stepper) or "compiled"
    (RODAS4 in C, railcart.physics.compiled; falls back to "radau" with a
    logged warning when it cannot be built). The compiled stepper holds the
    inputs over each step h: a function is sampled at the start of the step,
    as a co-simulation master would.
    Raises ValueError naming parameter or start value if one is out of range (rtol is
    checked as default_tolerance), ModelError if a step fails.
    """
    vals = dict(DEFAULTS)
    vals.update(values or {})
    q0 = np.zeros(6) if q0 is None else q0
    dq0 = np.zeros(6) if dq0 is None else dq0
    bad = problems({**vals, "rk4_dt": rk4_dt, "default_tolerance": rtol}) or start_problems(vals, q0, dq0)
    if bad:
        raise ValueError("; ".join(bad))
    cart = Cart(vals, small_angle=small_angle)
    fast = None
    if solver == "compiled":
        from . import compiled

        try:
            fast = compiled.CompiledStepper(cart, rtol=rtol)
        except RuntimeError as exc:
            log.warning("solver 'compiled' unavailable (%s): using 'radau'", exc)
            solver = "radau"
    y0 = cart.state_of(q0, dq0)
    u_at = inputs if callable(inputs) else (lambda t, y: inputs)
    st = CartState(0.0, y0, [1, 1, 1], min(h, 1e-3))
    st.modes, st.y = cart.resolve_modes(st.y, u_at(0.0, st.y), st.modes)
    E0 = sum(cart.energy(st.y))
    n = int(round(t_end / h))
    if fast is not None:
        return _simulate_compiled(fast, st, E0, n, h, u_at)
    stepper = Stepper(cart, solver, rtol=rtol, rk4_dt=rk4_dt)
    rec: dict[str, list[float]] = {"time": []}

    def record():
        rec["time"].append(st.t)
        for k, val in cart.outputs(st.y, u_at(st.t, st.y), st.modes, E0).items():
            rec.setdefault(k, []).append(val)

    record()
    for i in range(n):
        res = stepper.step(st, (i + 1) * h - st.t, inputs)
        if res.status != "ok":
            raise ModelError(f"{res.status} at t = {st.t:g} s: {res.message}")
        record()
    return {k: np.array(v) for k, v in rec.items()}


def _simulate_compiled(fast, st: CartState, E0: float, n: int, h: float, u_at) -> dict[str, np.ndarray]:
    """The loop of simulate() on the compiled stepper's arrays (outputs as Cart.outputs)."""
    from . import compiled, layout

    fast.load_state(st, E0)
    state, y = fast.state, fast.state[compiled.S_Y:compiled.S_Y + 15]
    times = np.empty(n + 1)
    table = np.empty((n + 1, compiled.N_OUT))

    def record(i):
        fast.set_inputs(u_at(state[compiled.S_T], y))
        times[i] = state[compiled.S_T]
        table[i] = fast.compute_outputs()

    record(0)
    for i in range(n):
        t = float(state[compiled.S_T])
        fast.set_inputs(u_at(t, y))
        rc = fast.c_step(fast.handle, t, (i + 1) * h - t)
        if rc not in (compiled.RC_OK, compiled.RC_OK_EVENTS):
            status = "discard" if rc == compiled.RC_DISCARD else "error"
            raise ModelError(f"{status} at t = {t:g} s: {fast.message()}")
        record(i + 1)
    out = {"time": times}
    out.update({name: table[:, j].copy() for j, name in enumerate(layout.OUTPUT_NAMES)})
    return out


#: integrators of Continuous: scipy.integrate OdeSolver classes by name (any case)
CONTINUOUS_METHODS = ("LSODA", "Radau", "BDF")
Condition = Callable[[float, np.ndarray], float]  # positive while not reached


class Continuous:
    """The cart in one integration across output points, for the monolithic reference.

    Between events the friction modes are fixed and a scipy OdeSolver (``method``: LSODA,
    Radau or BDF) integrates with error control (rtol, and atol from the nominal scales as in
    RailCart.fmu), the inputs ``u(t, y)`` evaluated at every stage. Events are handled as in
    ``integrate.Stepper.step``: a sign change g > 0 -> g <= 0 of ``Cart.events`` after a solver
    step, located with brentq on the dense output; a stuck element breaks away, a sliding one
    sticks (an impulse stop above V_REST), an element that stops at once is stopped with the
    impulse; a rope limit or slack rope raises ModelError. Output points come from the dense
    output: the solver is not restarted at each (unlike ``simulate``).

    ``stats``: right-hand sides, Jacobians, smooth segments and friction transitions so far.
    """

    def __init__(self, cart: Cart, rtol: float = 1e-6, method: str = "LSODA"):
        from scipy.integrate import BDF, LSODA, Radau
        from scipy.optimize import brentq

        classes = {"lsoda": LSODA, "radau": Radau, "bdf": BDF}
        if method.lower() not in classes:
            raise ValueError(f"method = {method!r}: choose one of {list(CONTINUOUS_METHODS)}")
        self.cart = cart
        self.method = next(m for m in CONTINUOUS_METHODS if m.lower() == method.lower())
        self.rtol = float(rtol)
        self.atol = self.rtol * nominal_scales(cart.values)
        self._cls, self._brentq = classes[method.lower()], brentq
        self.stats = {"nfev": 0, "njev": 0, "segments": 0, "transitions": 0}

    def advance(self, st: CartState, t_stop: float, u: Callable[[float, np.ndarray], Inputs],
                t_out=(), conditions: tuple[Condition, ...] = ()
                ) -> tuple[list[tuple[float, np.ndarray, list[int]]], int | None]:
        """Integrate st in place to t_stop, or to the first zero crossing of a condition.

        t_out: output times (sorted); those in (st.t, end] are returned as (t, y, modes).
        Returns (those points, index of the condition that ended the advance or None).
        """
        cart = self.cart
        out: list[tuple[float, np.ndarray, list[int]]] = []
        pending = [float(t) for t in t_out if st.t < t <= t_stop]
        st.modes, st.y = cart.resolve_modes(st.y, u(st.t, st.y), st.modes)
        for _ in range(MAX_TRANSITIONS):
            self._stop_at_once(st, u)
            k, pending = self._segment(st, t_stop, u, pending, conditions, out)
            for j, c in enumerate(FRICTION_COORDS):  # held exactly, not to rounding
                if st.modes[j] == STUCK:
                    st.y[I_V + c] = 0.0
            if k is None:
                return out, None
            if k >= 6:
                return out, k - 6
            if k >= 3:
                raise ModelError(cart.event_message(k, st.t, st.y))
            self.stats["transitions"] += 1
            must_slip = {}
            u_now = u(st.t, st.y)
            if st.modes[k] == STUCK:
                must_slip[k] = cart.breakaway_direction(st.y, u_now, st.modes, k)
            elif abs(st.y[I_V + FRICTION_COORDS[k]]) > V_REST:
                st.y, _ = cart.impulse_stop(st.y, u_now, st.modes, k)
            st.modes, st.y = cart.resolve_modes(st.y, u_now, st.modes, must_slip)
            if t_stop - st.t <= 1e-15 * max(1.0, abs(t_stop)):
                st.t = t_stop
                return out, None
        raise ModelError(f"more than {MAX_TRANSITIONS} stick-slip transitions in one advance at "
                         f"t = {st.t:.9g} s")

    def _stop_at_once(self, st: CartState, u) -> None:
        """Elements that stop at once stopped with the impulse (as integrate.Stepper.step)."""
        cart = self.cart
        for _ in range(MAX_TRANSITIONS):
            u_now = u(st.t, st.y)
            k = cart.fast_stop_element(st.y, u_now, st.modes, st.t)
            if k is None:
                return
            st.y, _ = cart.impulse_stop(st.y, u_now, st.modes, k)
            st.modes, st.y = cart.resolve_modes(st.y, u(st.t, st.y), st.modes)
            self.stats["transitions"] += 1
        raise ModelError(f"more than {MAX_TRANSITIONS} stops at once at t = {st.t:.9g} s")

    def _segment(self, st: CartState, t_stop: float, u, pending: list[float], conditions, out):
        """One smooth segment: to t_stop or the first event (model k < 6, condition 6 + j);
        appends the output points passed to out; returns (k or None, the points still ahead)."""
        cart, modes, brentq = self.cart, list(st.modes), self._brentq
        self.stats["segments"] += 1
        nfev = [0]

        def fun(t, y):
            nfev[0] += 1
            return cart.rhs(y, u(t, y), modes)

        def gfun(t, y):
            g = cart.events(y, u(t, y), modes)
            return np.concatenate((g, [c(t, y) for c in conditions])) if conditions else g

        def emit(upto, dense):
            while pending and pending[0] <= upto:
                t = pending.pop(0)
                out.append((t, np.asarray(dense(t), float).copy(), list(modes)))

        g_old = gfun(st.t, st.y)
        solver = self._cls(fun, st.t, st.y, t_stop, rtol=self.rtol, atol=self.atol)
        try:
            while True:
                t_old = solver.t
                msg = solver.step()
                if solver.status == "failed":
                    raise ModelError(f"{self.method} failed at t = {solver.t:.9g} s: {msg}")
                if not np.all(np.isfinite(solver.y)):
                    raise ModelError(f"state became non-finite at t = {solver.t:.9g} s")
                g_new = gfun(solver.t, solver.y)
                crossed = np.flatnonzero((g_old > 0) & (g_new <= 0))
                if crossed.size:
                    dense = solver.dense_output()
                    t_ev, k_ev = solver.t, None
                    for k in crossed:
                        tk = brentq(lambda s, k=k, d=dense: gfun(s, d(s))[k], t_old, solver.t, xtol=1e-14,
                                    rtol=1e-15)
                        if tk <= t_ev:
                            t_ev, k_ev = tk, int(k)
                    emit(t_ev, dense)
                    st.t, st.y = t_ev, np.asarray(dense(t_ev), float).copy()
                    return k_ev, pending
                if pending and pending[0] <= solver.t:
                    emit(solver.t, solver.dense_output())
                g_old = g_new
                if solver.status == "finished":
                    st.t, st.y = t_stop, solver.y.copy()
                    return None, pending
        finally:
            self.stats["nfev"] += nfev[0]
            self.stats["njev"] += int(getattr(solver, "njev", 0) or 0)
