"""Simulate the cart in-process, without FMI: the reference the FMUs are checked against."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .cart import Cart, Inputs, ModelError
from .integrate import CartState, Stepper
from .parameters import DEFAULTS, problems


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
    Raises ModelError if a step fails.
    """
    vals = dict(DEFAULTS)
    vals.update(values or {})
    bad = problems(vals)
    if bad:
        raise ValueError("; ".join(bad))
    cart = Cart(vals, small_angle=small_angle)
    stepper = Stepper(cart, solver, rtol=rtol, rk4_dt=rk4_dt)
    y0 = cart.state_of(np.zeros(6) if q0 is None else q0, np.zeros(6) if dq0 is None else dq0)
    u_at = inputs if callable(inputs) else (lambda t, y: inputs)
    st = CartState(0.0, y0, [1, 1, 1], min(h, 1e-3))
    st.modes, st.y = cart.resolve_modes(st.y, u_at(0.0, st.y), st.modes)
    E0 = sum(cart.energy(st.y))
    n = int(round(t_end / h))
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
