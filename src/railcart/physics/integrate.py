"""Integration of the cart over one communication step, friction events included.

Between events the friction modes are fixed and the state is smooth; a
segment runs with a scipy ``OdeSolver`` (Radau by default: implicit, L-stable,
error-controlled) or with the paper's fixed-step RK4. Sign changes of the
event functions are located with ``brentq`` on the solver's dense output.
scipy is imported when a Stepper is made, not with this module (the compiled
stepper needs only CartState, StepResult and nominal_scales from here); RK4 needs
no scipy (without it, its events are located by bisection, ``bisect_root``), the
scipy solvers without scipy raise NeedsScipy saying so.

The work of one communication step is bounded: at most MAX_EVALUATIONS
evaluations of the model (right-hand side or event functions) and
MAX_TRANSITIONS friction events; RK4 refuses at once a step that needs more
than MAX_EVALUATIONS / 5 internal steps. A step over budget fails with a
message and leaves the state unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .cart import (
    FRICTION_COORDS,
    FRICTION_NAMES,
    I_V,
    N_STATE,
    STUCK,
    V_REST,
    Cart,
    Inputs,
    ModelError,
    time_resolution,
)

#: integrators of the reference stepper (names of scipy.integrate OdeSolver classes), and "rk4"
SOLVER_NAMES = ("radau", "bdf", "lsoda", "rk4")
MAX_TRANSITIONS = 1000  # per communication step
MAX_EVALUATIONS = 20_000  # model evaluations (rhs or events) per communication step
RK4_EVALUATIONS = 5  # model evaluations per internal RK4 step (4 stages, the events)


class BudgetExceeded(ModelError):
    """One communication step would need more work than the budget allows."""


def input_problem(u) -> str | None:
    """Why the inputs u (cart.Inputs) cannot be held over a step, or None."""
    for name, value in zip(Inputs._fields, u):
        if not math.isfinite(value):
            return f"input {name} = {value!r} N.m is not finite"
        if name in Inputs._fields[2:] and value < 0.0:  # the brakes M1st, M2st
            return f"input {name} = {value!r} N.m must be >= 0 (a brake moment)"
    return None


class NeedsScipy(RuntimeError):
    """A solver of scipy's where scipy is not installed; the message says what to do."""


def _scipy_solver(name: str):
    try:
        from scipy.integrate import BDF, LSODA, Radau
    except ImportError:
        import sys

        raise NeedsScipy(f"solver {name} is scipy's, and scipy is not installed for {sys.executable}: "
                         "pip install scipy there, or choose solver = 0 (compiled RODAS4) or 4 (RK4), "
                         "which need no scipy") from None
    return {"radau": Radau, "bdf": BDF, "lsoda": LSODA}[name]


def bisect_root(f, a: float, b: float, xtol: float = 2e-12, rtol: float = 8.881784197001252e-16,
                maxiter: int = 200) -> float:
    """A root of f in [a, b] (f(a), f(b) of opposite signs or zero) to within xtol + rtol |x|:
    the event location of solver 4 where scipy (brentq) is not installed."""
    fa, fb = f(a), f(b)
    if fa == 0:
        return a
    if fb == 0:
        return b
    if (fa > 0) == (fb > 0):
        raise ValueError("f(a) and f(b) must have opposite signs")
    for _ in range(maxiter):
        m = 0.5 * (a + b)
        if b - a <= xtol + rtol * abs(m):
            return m
        fm = f(m)
        if fm == 0:
            return m
        if (fm > 0) == (fa > 0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)


@dataclass
class CartState:
    """Everything that determines the future: saved and restored as a whole."""

    t: float
    y: np.ndarray
    modes: list[int]
    h_next: float  # step-size guess for the next segment (s)

    def copy(self) -> CartState:
        return CartState(self.t, self.y.copy(), list(self.modes), self.h_next)

    def to_dict(self) -> dict:
        return {"t": self.t, "y": [float(x) for x in self.y], "modes": list(self.modes),
                "h_next": self.h_next}

    @classmethod
    def start(cls, cart: Cart, q0=None, dq0=None, inputs: Inputs | None = None, t: float = 0.0,
              h_next: float = 1e-4) -> CartState:
        """The state at t with coordinates q0 and velocities dq0 (zeros if None; rad, m, rad/s,
        m/s), zero energy accounts, and the friction modes resolved for inputs (held elements
        stick, the others slide); h_next (s) is the first step-size guess."""
        y = cart.state_of(np.zeros(6) if q0 is None else q0, np.zeros(6) if dq0 is None else dq0)
        modes, y = cart.resolve_modes(y, inputs or Inputs(0.0, 0.0, 0.0, 0.0), [1, 1, 1])
        return cls(float(t), y, modes, h_next)

    @classmethod
    def from_dict(cls, d: dict) -> CartState:
        return cls(float(d["t"]), np.array(d["y"], float), [int(m) for m in d["modes"]],
                   float(d["h_next"]))

    def problems(self, values: dict[str, float], inputs: Inputs | None = None) -> list[str]:
        """Why this cannot be a state of the cart with the parameters values (a saved state to
        restore): its coordinates and velocities by the rules of the start values
        (``parameters.start_problems``: ranges, |q6| < 90 deg, the rope length inside (l_min,
        l_max), finite energies), and friction modes that agree with the velocities (a stuck
        element at rest, a sliding one with friction, its limit (inputs M1st, M2st; W) above 0,
        not moving against its direction: without friction the mode keeps the direction it had
        when the element last had friction). Messages name the variable and its value; bad
        parameters are reported instead (``parameters.problems``)."""
        from . import parameters as par

        v = {**par.DEFAULTS, **values}
        bad = par.problems(v)
        if bad:
            return bad
        th1, th2, th3, q4, q5, q6 = (float(x) for x in self.y[:6])
        q3 = th3 + q4 / float(v["r"])
        q = [th1 + th2 + q3, th2 + q3, q3, q4, q5, q6]
        dq = [float(x) for x in self.y[I_V:I_V + 6]]
        out = [msg.replace("start value", "saved value") for msg in par.start_problems(v, q, dq)]
        u = inputs or Inputs(0.0, 0.0, 0.0, 0.0)
        limits = (float(u.M1st), float(v["W"]), float(u.M2st))
        for k, (mode, i) in enumerate(zip(self.modes, FRICTION_COORDS)):
            vel = dq[i]
            if mode == STUCK and abs(vel) > V_REST:
                out.append(f"saved friction mode of the {FRICTION_NAMES[k]} is stuck, but dq[{i + 1}] = "
                           f"{vel!r} is not at rest (|dq[{i + 1}]| <= {V_REST:g})")
            elif mode != STUCK and limits[k] > 0.0 and mode * vel < -V_REST:
                out.append(f"saved friction mode of the {FRICTION_NAMES[k]} is sliding "
                           f"{'forward' if mode > 0 else 'backward'}, but dq[{i + 1}] = {vel!r} moves the "
                           "other way")
        return out


@dataclass
class StepResult:
    status: str  # "ok", "discard" (model limit reached) or "error"
    message: str = ""
    transitions: list[str] = field(default_factory=list)


def nominal_scales(values: dict[str, float]) -> np.ndarray:
    """Typical magnitude of each state entry, for absolute tolerances."""
    torque = max(values["W"] * values["r"], values["m2"] * values["g"] * values["R"], 1.0)
    s = np.empty(N_STATE)
    for i, c in enumerate(("c1", "c2", "c3")):  # twist under that torque, at most 1 rad
        s[i] = min(torque / values[c], 1.0) if values[c] > 0 else 1.0
    s[3], s[4], s[5] = 1.0, 1.0, 0.01
    s[I_V:I_V + 6] = (1.0, 1.0, 1.0, 0.1, 0.1, 0.01)
    s[12:15] = values["m2"] * values["g"] * values["L"]
    return s


class Stepper:
    """Advances a CartState over a step with inputs held constant."""

    def __init__(self, cart: Cart, solver: str = "radau", rtol: float = 1e-6,
                 rk4_dt: float = 1e-4, max_step: float = math.inf,
                 max_evaluations: int = MAX_EVALUATIONS):
        if solver not in SOLVER_NAMES:
            raise ValueError(f"solver = {solver!r}: choose one of {list(SOLVER_NAMES)}")
        self.cart = cart
        self.solver = solver
        self.rtol = float(rtol)
        self.atol = self.rtol * nominal_scales(cart.values)
        self.rk4_dt = float(rk4_dt)
        self.max_step = float(max_step)
        self.max_evaluations = int(max_evaluations)
        self.evaluations = 0  # model evaluations in the current communication step
        self._solver_class = None if solver == "rk4" else _scipy_solver(solver)
        try:
            from scipy.optimize import brentq
        except ImportError:  # solver 4 needs no scipy: its events by bisection
            brentq = bisect_root
        self._brentq = brentq

    def _count(self, n: int = 1) -> None:
        """Count n model evaluations against the budget of the step."""
        self.evaluations += n
        if self.evaluations > self.max_evaluations:
            raise BudgetExceeded(
                f"solver {self.solver} needed more than {self.max_evaluations} model evaluations "
                f"in this communication step of {self._h:.6g} s (reached t = {self._t_now:.9g} s): "
                f"use a shorter communication step" + (
                    " or a larger rk4_dt" if self.solver == "rk4" else ""))

    # -- one smooth segment -----------------------------------------------
    def _segment(self, st: CartState, t_end: float, u):
        """Integrate until t_end or the first event; returns (event index or None).

        u is an Inputs, or a function (t, y) -> Inputs for inputs that depend on
        the state inside the integration (e.g. a motor characteristic of the shaft speed).
        """
        cart, modes, count = self.cart, st.modes, self._count
        brentq = self._brentq
        u_at = u if callable(u) else (lambda t, y: u)  # noqa: E731

        def fun(t, y):
            count()
            return cart.rhs(y, u_at(t, y), modes)

        def gfun(t, y):
            count()
            return cart.events(y, u_at(t, y), modes)

        g_old = gfun(st.t, st.y)
        if self.solver == "rk4":
            return self._segment_rk4(st, t_end, fun, gfun, g_old)
        h0 = min(st.h_next, t_end - st.t)
        solver = self._solver_class(fun, st.t, st.y, t_end, rtol=self.rtol, atol=self.atol,
                                    first_step=h0, max_step=self.max_step)
        while True:
            t_old = solver.t
            self._t_now = t_old
            msg = solver.step()
            if solver.status == "failed":
                raise ModelError(f"integrator {self.solver} failed at t = {solver.t:.9g} s: {msg}")
            y_new = solver.y
            if not np.all(np.isfinite(y_new)):
                raise ModelError(f"state became non-finite at t = {solver.t:.9g} s")
            g_new = gfun(solver.t, y_new)
            crossed = np.flatnonzero((g_old > 0) & (g_new <= 0))
            if crossed.size:
                dense = solver.dense_output()
                t_ev, k_ev = solver.t, None
                for k in crossed:
                    tk = brentq(lambda s, k=k, d=dense: gfun(s, d(s))[k], t_old, solver.t,
                                xtol=1e-14, rtol=1e-15)
                    if tk <= t_ev:
                        t_ev, k_ev = tk, k
                st.t, st.y = t_ev, dense(t_ev)
                st.h_next = max(solver.step_size or h0, 1e-12)
                return int(k_ev)
            g_old = g_new
            if solver.status == "finished":
                st.t, st.y = t_end, y_new.copy()
                if solver.step_size:
                    st.h_next = solver.step_size
                return None

    def _rk4(self, fun, t, y, h):
        k1 = fun(t, y)
        k2 = fun(t + h / 2, y + h / 2 * k1)
        k3 = fun(t + h / 2, y + h / 2 * k2)
        k4 = fun(t + h, y + h * k3)
        return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def _rk4_steps(self, span: float) -> int:
        """Internal RK4 steps over span (s)."""
        return max(1, math.ceil(span / self.rk4_dt - 1e-9))

    def _segment_rk4(self, st, t_end, fun, gfun, g_old):
        brentq = self._brentq
        n = self._rk4_steps(t_end - st.t)
        h = (t_end - st.t) / n
        t, y = st.t, st.y
        for i in range(n):
            self._t_now = t
            t_new = t_end if i == n - 1 else st.t + (i + 1) * h
            y_new = self._rk4(fun, t, y, t_new - t)
            if not np.all(np.isfinite(y_new)):
                raise ModelError(f"RK4 state became non-finite at t = {t_new:.9g} s: "
                                 f"rk4_dt = {self.rk4_dt:g} s is above the stability limit")
            g_new = gfun(t_new, y_new)
            crossed = np.flatnonzero((g_old > 0) & (g_new <= 0))
            if crossed.size:
                tau_ev, k_ev = t_new - t, None
                for k in crossed:
                    tau = brentq(lambda s, k=k, t=t, y=y: gfun(t + s, self._rk4(fun, t, y, s))[k],
                                 0.0, t_new - t, xtol=1e-14, rtol=1e-15)
                    if tau <= tau_ev:
                        tau_ev, k_ev = tau, k
                st.t, st.y = t + tau_ev, self._rk4(fun, t, y, tau_ev)
                return int(k_ev)
            t, y, g_old = t_new, y_new, g_new
        st.t, st.y = t_end, y
        return None

    # -- a communication step ---------------------------------------------
    def step(self, st: CartState, h: float, u) -> StepResult:
        """Advance st by h in place; on failure st is left unchanged.

        u: Inputs held over the step, or a function (t, y) -> Inputs.
        """
        start = st.copy()
        t_end = st.t + h
        res = StepResult("ok")
        at = (lambda: u(st.t, st.y)) if callable(u) else (lambda: u)  # noqa: E731
        cart = self.cart
        self.evaluations, self._h, self._t_now = 0, h, st.t
        if not (h > 0 and math.isfinite(h)):
            return StepResult("error", f"communication step size = {h!r} s must be positive")
        if h < time_resolution(st.t):
            return StepResult("error", f"communication step size = {h!r} s is below the time "
                              f"resolution {time_resolution(st.t):.3g} s of the stepper at "
                              f"t = {st.t!r} s")
        if not callable(u) and (bad := input_problem(u)):
            return StepResult("error", bad)
        if self.solver == "rk4" and (
                n := self._rk4_steps(h)) * RK4_EVALUATIONS > self.max_evaluations:
            return StepResult(
                "error", f"solver rk4 would need {n} internal steps of rk4_dt = {self.rk4_dt:g} s "
                f"for this communication step of {h:.6g} s, more than the "
                f"{self.max_evaluations // RK4_EVALUATIONS} allowed: use a shorter communication "
                "step or a larger rk4_dt")
        try:
            st.modes, st.y = cart.resolve_modes(st.y, at(), st.modes)
            for _ in range(MAX_TRANSITIONS):
                k = cart.fast_stop_element(st.y, at(), st.modes, st.t)
                if k is not None:  # stops at once (cart.fast_stop_element): a plastic impulse
                    st.y, dE = cart.impulse_stop(st.y, at(), st.modes, k)
                    st.modes, st.y = cart.resolve_modes(st.y, at(), st.modes)
                    res.transitions.append(f"t = {st.t:.9g} s: {FRICTION_NAMES[k]} stopped at once "
                                           f"({dE:.6g} J dissipated) -> mode {st.modes[k]}")
                    continue
                k = self._segment(st, t_end, u)
                for j, c in enumerate(FRICTION_COORDS):  # held exactly, not to rounding
                    if st.modes[j] == STUCK:
                        st.y[I_V + c] = 0.0
                if k is None:
                    return res
                if k >= 3:
                    msg = cart.event_message(k, st.t, st.y)
                    _restore(st, start)
                    return StepResult("discard", msg, res.transitions)
                must_slip = {}
                if st.modes[k] == 0:
                    must_slip[k] = cart.breakaway_direction(st.y, at(), st.modes, k)
                elif abs(st.y[I_V + FRICTION_COORDS[k]]) > V_REST:
                    # velocity zero located to the event tolerance, but the deceleration leaves
                    # more than V_REST there: stop it with the impulse (energy to E_diss)
                    st.y, _ = cart.impulse_stop(st.y, at(), st.modes, k)
                st.modes, st.y = cart.resolve_modes(st.y, at(), st.modes, must_slip)
                res.transitions.append(f"t = {st.t:.9g} s: {FRICTION_NAMES[k]} -> mode {st.modes[k]}")
                if t_end - st.t <= 1e-15 * max(1.0, abs(t_end)):
                    st.t = t_end
                    return res
            raise ModelError(f"more than {MAX_TRANSITIONS} stick-slip transitions in one step "
                             f"at t = {st.t:.9g} s")
        except (ModelError, np.linalg.LinAlgError, ValueError) as exc:
            _restore(st, start)
            return StepResult("error", str(exc))


def _restore(st: CartState, saved: CartState) -> None:
    st.t, st.y, st.modes, st.h_next = saved.t, saved.y.copy(), list(saved.modes), saved.h_next
