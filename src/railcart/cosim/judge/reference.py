"""The monolithic reference: the scenario in one integration, motors inside it. The judge.

This module is the one monolithic run of the project: the co-simulation error
(``railcart.cosim.judge.error``, ``railcart error``), the master's tests and the benchmarks'
accuracy figures and baseline (``railcart bench``) are all measured against ``reference()``.

The motor characteristics (``railcart.physics.motor``, the code MotorCharacteristic.fmu runs,
the efficiency switch at zero speed included, smoothed over ``motor.N_SMOOTH``) are evaluated
from the state's shaft speed at every stage of the integrator, so there is no communication
step and no coupling error. The integration is ``railcart.physics.run.Continuous``: one
error-controlled scipy integrator (LSODA, Radau or BDF) across the output points, friction
stick-slip, stops at once and rope limits as located events, as in RailCart.fmu's solvers 1-3.

The schedule runs through its public API (``railcart.cosim.scenarios.schedule.Schedule``): the
integration ends at every time entry and switches there; an entry fired at t_e acts for
t > t_e (the row at t_e shows the inputs after it). Condition entries either

- fire where their condition first holds, located inside the integration (``events=None``), or
- are replayed at the times a co-simulation run fired them (``events``: that Result's
  ``events`` or a dict name -> t), so that the difference between the two runs is the
  coupling error alone; a condition entry missing there does not fire (noted in the Result).
"""

from __future__ import annotations

import dataclasses
import math
import time as _time

import numpy as np

from railcart.cosim.results.result import Result, table_from_columns
from railcart.cosim.scenarios.scenario import Scenario
from railcart.cosim.scenarios.schedule import TIME_EPS, Event, Schedule, Settings
from railcart.physics.cart import I_V, Cart, Inputs, ModelError
from railcart.physics.integrate import CartState
from railcart.physics.run import Continuous
from railcart.system import CART_INPUTS, DRIVES, MOTOR_OUTPUTS, SHAFT

#: RailCart.fmu's solver parameter -> the reference's integrator; any other (0 = compiled): Radau
METHODS = {1: "Radau", 2: "BDF", 3: "LSODA"}


def reference(scenario: Scenario, step: float, stop_time: float | None = None,
              events: list[Event] | dict[str, float] | None = None, rtol: float | None = None,
              method: str | None = None) -> Result:
    """The scenario without co-simulation, recorded every ``step`` s from 0 to the stop time.

    events: replay the condition entries at these times (a co-simulation Result's ``events``,
    or name -> t); None: locate them. rtol: default the scenario's tolerance, else the cart's
    default_tolerance. method: LSODA, Radau or BDF; default from the cart's ``solver``
    (``METHODS``). Raises ModelError naming the scenario if the model fails (a rope limit).
    """
    t_end = float(stop_time or scenario.stop_time)
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"step = {step!r} s must be positive")
    for role, d in scenario.drives().items():
        if d.is_motor and int(d.values.get("control", 0)) != 0:
            raise ValueError(f"{scenario.name}: motors.{role}.control = {d.values['control']!r}: the "
                             "monolithic reference models only contactor drives (control = 0), not "
                             "the frequency converter; compare the two FMU builds instead "
                             "(railcart simulate --fmus)")
    names = {e.name for e in scenario.schedule}
    conditions = {e.name for e in scenario.schedule if e.when is not None}
    replay = None
    if events is not None:
        given = events if isinstance(events, dict) else {e.name: e.time for e in events}
        replay = {k: float(v) for k, v in given.items() if k in names}
    values = scenario.cart_values()
    cart = Cart(values, small_angle=bool(scenario.cart.get("small_angle", False)))
    tol = float(rtol or scenario.tolerance or scenario.cart.get("default_tolerance", 1e-6))
    integ = Continuous(cart, rtol=tol, method=method or METHODS.get(int(scenario.cart.get("solver", 1)),
                                                                    "Radau"))
    drives = scenario.drives()
    phys = {role: d.physics() for role, d in drives.items()}

    def torque(role: str, w: float, direction: int) -> float:
        if direction == 0 or role not in drives:
            return 0.0
        p = phys[role]
        return p.evaluate_scalar(w, direction).M if p is not None else direction * float(drives[role].torque)

    def inputs(s: Settings):
        brakes = float(s.travel_brake), float(s.hoist_brake)

        def u(t, y) -> Inputs:
            return Inputs(torque("travel", float(y[I_V]), s.travel),
                          torque("hoist", float(y[I_V + 4]), s.hoist), *brakes)
        return u

    def signal(name: str, t: float, y, s: Settings, modes) -> float:
        """A condition's signal (any name of scenario.SIGNALS) at state y."""
        if name == "time":
            return t
        if name.startswith("dq[") and name.endswith("]"):
            return float(y[I_V + int(name[3:-1]) - 1])
        if name == "rope_length":
            return float(cart.rope_length(y))
        u = inputs(s)(t, y)
        if name in CART_INPUTS:
            return float(u[CART_INPUTS.index(name)])
        role, _, key = name.partition(".")
        if role in DRIVES and key:
            w, d = float(y[I_V + (0 if role == "travel" else 4)]), int(getattr(s, role))
            if key == "w":
                return w
            if key == "direction":
                return float(d)
            p = phys.get(role)
            if p is None:  # a torque source has M only
                return torque(role, w, d) if key == "M" else math.nan
            return float(p.evaluate_scalar(w, d)[MOTOR_OUTPUTS.index(key)])
        return float(cart.outputs(y, u, modes)[name])

    def crossing(entry, s: Settings):
        """Positive while the entry's condition does not hold, <= 0 once it does."""
        c = entry.when
        sign = -1.0 if c.op in ("<", "<=") else 1.0
        return lambda t, y: sign * (c.value - signal(c.signal, t, y, s, st.modes))

    # the start: entries at t = 0 set the initial inputs (as the master's first exchange)
    q0 = [scenario.initial.get(f"q[{i}]", 0.0) for i in range(1, 7)]
    dq0 = [scenario.initial.get(f"dq[{i}]", 0.0) for i in range(1, 7)]
    st = CartState.start(cart, q0, dq0, h_next=min(step, 1e-3))  # modes resolved in switch(0)
    sched = Schedule(scenario.schedule)
    started = _time.perf_counter()

    def switch(t: float, located: int | None, conds) -> None:
        """Fire what is due at t: the located condition, replayed entries, time entries."""
        if located is not None:
            sched.fire(conds[located], t)
        progress = True
        while progress:
            progress = bool(sched.update(t, None))
            for e in sched.armed():
                if replay is not None and e.name in replay and replay[e.name] <= t + TIME_EPS:
                    sched.fire(e, t)
                    progress = True
            if replay is None:
                st.modes, st.y = cart.resolve_modes(st.y, inputs(sched.settings)(t, st.y), st.modes)
                held = [e for e in sched.armed() if e.when is not None]
                if held and sched.update(t, {**_values(t, held), "time": t}):
                    progress = True
        st.modes, st.y = cart.resolve_modes(st.y, inputs(sched.settings)(t, st.y), st.modes)

    def _values(t: float, entries) -> dict:
        s = sched.settings
        return {e.when.signal: signal(e.when.signal, t, st.y, s, st.modes) for e in entries}

    try:
        switch(0.0, None, [])
        E0 = sum(cart.energy(st.y))
        n = int(round(t_end / step))
        grid = [k * step for k in range(1, n + 1)]
        if not grid or grid[-1] < t_end - 1e-12:
            grid.append(t_end)
        rows = [_row(cart, 0.0, st.y, st.modes, inputs(sched.settings), E0)]
        while st.t < t_end - 1e-12:
            s = dataclasses.replace(sched.settings)
            u = inputs(s)
            t_stop = t_end
            nt = sched.next_time(st.t)
            if nt is not None:
                t_stop = min(t_stop, nt)
            if replay is not None:
                ahead = [tt for k, tt in replay.items() if k not in sched.fired and tt > st.t + TIME_EPS]
                if ahead:
                    t_stop = min(t_stop, min(ahead))
            conds = [] if replay is not None else [e for e in sched.armed() if e.when is not None]
            points, k = integ.advance(st, t_stop, u, [t for t in grid if t < t_stop - TIME_EPS],
                                      tuple(crossing(e, s) for e in conds))
            rows += [_row(cart, t, y, m, u, E0) for t, y, m in points]
            switch(st.t, k, conds)
            on_grid = [t for t in grid if abs(t - st.t) <= TIME_EPS]
            if on_grid:
                st.t = on_grid[0]
                rows.append(_row(cart, st.t, st.y, st.modes, inputs(sched.settings), E0))
    except ModelError as exc:
        raise ModelError(f"monolithic reference of {scenario.name}: {exc}") from None
    res = Result(table_from_columns(_columns(rows)), scenario.name, "monolithic", step, "ok", "",
                 list(sched.events), stop_time=t_end, elapsed=_time.perf_counter() - started,
                 steps=len(rows) - 1)
    st_ = integ.stats
    res.notes.append(f"{integ.method} rtol {tol:g}: {st_['nfev']} right-hand sides, {st_['njev']} Jacobians, "
                     f"{st_['segments']} smooth segments, {st_['transitions']} friction transitions")
    if replay is not None:
        never = sorted(conditions - set(replay))
        if never:
            res.notes.append("condition entries never fired in the run compared with: " + ", ".join(never))
    return res


def _row(cart: Cart, t: float, y, modes, u, E0: float) -> dict[str, float]:
    ins = u(t, y)
    out = {"time": t, **cart.outputs(y, ins, modes, E0)}
    out.update(zip(CART_INPUTS, ins))
    for role, (_, name) in SHAFT.items():
        out[f"{role}.M"] = out[name]
    return out


def _columns(rows: list[dict]) -> dict[str, np.ndarray]:
    names = list(rows[0])
    return {k: np.array([r[k] for r in rows], float) for k in names}
