"""Simulate the cart in-process, without FMI: the reference the FMUs are checked against."""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from .cart import Cart, Inputs, ModelError
from .integrate import CartState, Stepper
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
    from . import compiled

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
    out.update({name: table[:, j].copy() for j, name in enumerate(compiled.OUTPUT_NAMES)})
    return out
