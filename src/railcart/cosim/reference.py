"""The monolithic reference: the scenario in one integration, motors inside it.

``railcart.physics.run.simulate`` with inputs = a function of (t, y): the motor
characteristics (``railcart.physics.motor``, the code MotorCharacteristic.fmu
runs) are evaluated from the state at every stage of the integrator, so there is
no communication step and no coupling error. The schedule is replayed: a time
entry switches at its time, a condition entry at the time the co-simulation run
it is compared with fired it (``events``), so that the difference between the
two runs is the coupling error alone. An entry fired at t_e acts for t > t_e.

The motor torque is ``Drive.evaluate`` of the state's shaft speed: the same code
and formula as MotorCharacteristic.fmu, the efficiency switch at zero speed included
(smoothed over ``railcart.physics.motor.N_SMOOTH``, see the motor readme).
"""

from __future__ import annotations

import time as _time

import numpy as np

from railcart.physics.cart import I_V, Inputs, ModelError
from railcart.physics.run import simulate

from .result import Result, table_from_columns
from .scenario import Scenario
from .schedule import Event, settings_at

SOLVERS = {1: "radau", 2: "bdf", 3: "lsoda"}  # RailCart.fmu's solver parameter; others: radau
def reference(scenario: Scenario, step: float, stop_time: float | None = None,
              events: list[Event] | dict[str, float] | None = None) -> Result:
    """The scenario without co-simulation, recorded every ``step`` s.

    events: when each condition entry fired (a co-simulation Result's ``events``);
    needed when the scenario has condition entries, which then switch at those times.
    """
    t_end = float(stop_time or scenario.stop_time)
    times = {e.name: e.at for e in scenario.schedule if e.at is not None}
    given = events if isinstance(events, dict) else {e.name: e.time for e in (events or [])}
    missing = [e.name for e in scenario.schedule if e.when is not None and e.name not in given]
    times.update({k: v for k, v in given.items() if k in {e.name for e in scenario.schedule}})
    entries = scenario.schedule
    start_times = {k: v for k, v in times.items() if v <= 0.0}
    drives = scenario.drives()
    travel = drives.get("travel")
    hoist = drives.get("hoist")
    tr = travel.physics() if travel is not None and travel.is_motor else None
    ho = hoist.physics() if hoist is not None and hoist.is_motor else None

    def torques(t, y, s):
        M1 = M2 = 0.0
        if travel is not None and s.travel:
            M1 = tr.evaluate(float(y[I_V]), s.travel).M if tr else s.travel * float(travel.torque)
        if hoist is not None and s.hoist:
            M2 = ho.evaluate(float(y[I_V + 4]), s.hoist).M if ho else s.hoist * float(hoist.torque)
        return M1, M2

    def u(t, y):
        # entries at t <= 0 hold from the start (they set the initial inputs, as in the master)
        s = settings_at(entries, times, t) if t > 0 else settings_at(entries, start_times, t, strict=False)
        M1, M2 = torques(t, y, s)
        return Inputs(M1, M2, float(s.travel_brake), float(s.hoist_brake))

    values = scenario.cart_values()
    q0 = [scenario.initial.get(f"q[{i}]", 0.0) for i in range(1, 7)]
    dq0 = [scenario.initial.get(f"dq[{i}]", 0.0) for i in range(1, 7)]
    solver = SOLVERS.get(int(scenario.cart.get("solver", 1)), "radau")
    rtol = scenario.tolerance or float(scenario.cart.get("default_tolerance", 1e-6))
    started = _time.perf_counter()
    status, message = "ok", ""
    try:
        out = simulate(t_end, step, u, values=values, q0=q0, dq0=dq0,
                       small_angle=bool(scenario.cart.get("small_angle", False)), solver=solver, rtol=rtol)
    except ModelError as exc:
        raise ModelError(f"monolithic reference of {scenario.name}: {exc}") from None
    cols = dict(out)
    # inputs as the integration saw them just after each output time
    ins = [u(t + 1e-12 if t > 0 else 0.0, _state(out, k)) for k, t in enumerate(out["time"])]
    cols.update({"M1": [i.M1 for i in ins], "M2": [i.M2 for i in ins], "M1st": [i.M1st for i in ins],
                 "M2st": [i.M2st for i in ins]})
    cols["travel.M"], cols["hoist.M"] = cols["M1"], cols["M2"]
    for name in ("brake_holding", "cart_standstill", "hoist_brake_holding"):
        cols[name] = np.asarray(cols[name], float)
    res = Result(table_from_columns(cols), scenario.name, "monolithic", step, status, message,
                 [Event(t, k, "replayed", "") for k, t in sorted(times.items(), key=lambda kv: kv[1])],
                 stop_time=t_end, elapsed=_time.perf_counter() - started, steps=len(out["time"]) - 1)
    if missing:
        res.notes.append("condition entries never fired in the run compared with: "
                         + ", ".join(missing))
    return res


def _state(out: dict, k: int) -> np.ndarray:
    """Enough of the state vector for the motor torques: the velocities dq1..dq6."""
    y = np.zeros(15)
    y[I_V:I_V + 6] = [out[f"dq[{i}]"][k] for i in range(1, 7)]
    return y
