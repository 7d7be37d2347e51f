"""The co-simulation master: RailCart.fmu and two MotorCharacteristic.fmu instances in one process.

Connections (every communication point):
  cart dq[1] -> travel.w,  travel.M -> cart M1
  cart dq[5] -> hoist.w,   hoist.M  -> cart M2
  schedule   -> travel.direction, hoist.direction, cart M1st, cart M2st

Orders. Gauss-Seidel (default): at t_n the motors get w(t_n), their torque
(direct feedthrough) goes to the cart at once, then every FMU steps; the cart
holds M(w(t_n)) over the step. Jacobi: all outputs are read first, then all
inputs set, then every FMU steps: the cart holds M(w(t_{n-1})), one step older.

Fixed communication step h (``DEFAULT_STEP`` = 1 ms), shortened only to land
on a time entry of the schedule or the stop time. Why 1 ms: the motor torque is
held over a step, so the slope dM/dw of the characteristic acts on the rotor
inertia J1 as an explicit (delayed) damper, stable only for h < 2 J1/|dM/dw|
(Gauss-Seidel) or J1/|dM/dw| (Jacobi) (``stability``). The stiffest shipped
characteristic, the travel motor by Kloss (dM/dw = -14,500 N.m.s/rad at the
shaft, J1 = 56 kg.m2), gives 7.7 / 3.9 ms for the rotor alone and 9.7 / 4.8 ms
for the linearized 6-DOF cart; 1 ms keeps a factor of about 10 (Gauss-Seidel)
and 5 (Jacobi), resolves the 10 Hz torsional mode of the driveline (slow-speed
shaft c3) that carries the peak coupling torque with 100 points per period and the
130 Hz mode of the coupling c1 (J1, J2) with 8. Accuracy at 1 ms against the
monolithic run: ``railcart.cosim.error`` (TOLERANCE, and the stiffer Kloss motors).

Speed. ``run()`` does the communication points where the schedule fires, the
step is shortened, the stop time is reached or the override returns values with
``Master.exchange``; the stretches in between with ``Master.stream``, one loop of
raw FMI calls on prebuilt arguments, the same calls in the same order with the
same values, rows recorded into a preallocated buffer. That loop runs in C
(``cstream``, ``stream_c/stream.c``: many steps per ctypes call, about 1.2 x the
cart's C stepper alone per step at 1 ms) unless RAILCART_STREAM=python, the library
cannot be built or an override is called; in Python each FMI call costs about
1.5 us of ctypes (about 6 x the stepper). The system itself (parts, wiring, names,
default step): ``railcart.system``.
"""

from __future__ import annotations

import math
import os
import time as _time
from collections.abc import Callable
from ctypes import addressof, c_double, c_int, sizeof
from pathlib import Path

import numpy as np

from railcart.system import CART_INPUTS, DEFAULT_STEP, DRIVES, MOTOR_INPUTS, MOTOR_OUTPUTS, SHAFT

from . import stability
from .fmus import WARNING, EchoLog, FMUCallError, Instance, Instances, LogRecord, ensure
from .result import Result, Rows, table_from_columns
from .scenario import _OPS, SIGNALS, Scenario, check_grid, normalize_algorithm
from .schedule import TIME_EPS, Schedule
from .watch import RunTimeout, check_timeout, watch

__all__ = ["Master", "Override", "check_step", "fmu_paths", "run",
           # from railcart.system, importable from here as before
           "CART_INPUTS", "DEFAULT_STEP", "DRIVES", "MOTOR_INPUTS", "MOTOR_OUTPUTS", "SHAFT"]

PROGRESS_STEPS = 2000  # show a progress bar from this many communication steps on
PROGRESS_EVERY = 500  # the stream updates the bar every this many steps
C_CHUNK = 1 << 14  # without a bar, the C stream returns to Python every this many steps (Ctrl-C)
#: how Master.stream runs its stretches: "c" (stream_c/stream.c, when the library loads) or
#: "python"; default: the environment variable RAILCART_STREAM, else "c"
STREAMS = ("c", "python")
_CALL = object()  # Master._exchanged: call the override (no result given)
_GET = {"Real": "fmi2GetReal", "Integer": "fmi2GetInteger", "Enumeration": "fmi2GetInteger",
        "Boolean": "fmi2GetBoolean"}


class _StreamPlan:
    """Master.stream()'s arrays, calls and conditions for one state of the schedule (built by
    Master._make_stream_plan)."""


#: called at every communication point with (t, signals); may return input values to override,
#: e.g. {"M1": nan} or {"travel.w": 0.0}, set after the master's own (for tests and disturbances).
#: signals: "time", the cart outputs at t, the inputs set and the motor outputs of the previous
#: exchange, by column name. All of them are read at every exchange unless the override has an
#: attribute ``signals``, the names it uses (may be empty): then only those (and "time") are read
#: and passed (with the signals of the schedule's waiting conditions).
Override = Callable[[float, dict], "dict | None"]

class Master:
    """One run of a scenario; use ``run()`` unless you need the steps yourself.

    Per exchange the master reads the cart's dq[1], dq[5] and each motor's M, plus what a waiting
    condition of the schedule or the override needs; everything (``row``) only when asked to
    record. The FMI calls go through prebuilt ctypes arrays (``fmus.Instance``); ``stream()``
    runs a stretch of exchanges and steps in one loop.

    instances: take the FMU instances from this pool (``fmus.Instances``) instead of loading
    them, and hand them back (reset) at ``close()``; None: instantiate and free them.
    stream: "c" runs the plain stretches in C (``cstream``; in Python when the library is not
    available, logged once), "python" in Python; None: $RAILCART_STREAM, else "c". The same rows
    either way; an override that names its signals keeps them in Python.
    fmi_logging: None keeps the FMUs' messages in ``log`` only (the FMUs log what fmi2Instantiate's
    loggingOn gives: everything, shown with a failed call); a list of log categories (empty: all)
    is passed to each FMU's fmi2SetDebugLogging (those it declares; ``fmus.check_categories``) and
    every message is also written to fmi_log (default stderr) as ``[instance] category: message``.
    """

    def __init__(self, scenario: Scenario, fmus: dict[str, Path], step: float, algorithm: str,
                 override: Override | None = None, instances: Instances | None = None,
                 stream: str | None = None, fmi_logging=None, fmi_log=None):
        choice = stream if stream is not None else os.environ.get("RAILCART_STREAM") or "c"
        if choice not in STREAMS:
            raise ValueError(f"stream = {choice!r}: one of {', '.join(STREAMS)} (or $RAILCART_STREAM)")
        self.sc = scenario
        self._pool = instances
        self.h = float(step)
        self.algorithm = algorithm
        self.override = override
        drives = scenario.drives()
        self._drives = drives
        wanted = getattr(override, "signals", None) if override is not None else None
        unknown = [n for n in wanted or () if n not in SIGNALS
                   or (n.split(".")[0] in DRIVES and n.split(".")[0] not in drives)]
        if unknown:
            raise ValueError(f"override.signals: no signal {', '.join(map(repr, unknown))} in this scenario")
        self.log: list[LogRecord] = [] if fmi_logging is None else EchoLog(fmi_log)
        self._categories = None if fmi_logging is None else list(fmi_logging)
        self.instances: list[Instance] = []
        self.schedule = Schedule(scenario.schedule)
        try:
            self.cart = self._open(fmus["RailCart"], "cart")
            self.motors = {role: self._open(fmus["MotorCharacteristic"], role)
                           for role, d in drives.items() if d.is_motor}
        except BaseException:
            self.close()  # the instances opened before the one that failed
            raise
        self.cart_outputs = self.cart.names("output")
        self.t = 0.0
        self.steps = 0  # communication steps done (every FMU stepped)
        #: the values of columns() at the last exchange that recorded (what run() records)
        self.row: list[float] = []
        self._gs = algorithm == "gauss-seidel"
        self._roles = [role for role in DRIVES if role in drives]  # in the order of columns()
        self._out_names = {role: MOTOR_OUTPUTS if drives[role].is_motor else ("M",) for role in self._roles}
        # what the last exchange set and read (the signals of the next one)
        self._inputs = [0.0] * len(CART_INPUTS)  # the cart inputs, in the order of CART_INPUTS
        self._cart_extra: dict = {}  # override values set on the cart beside them
        self._w = dict.fromkeys(self._roles, 0.0)
        self._direction = dict.fromkeys(self._roles, 0)
        self._in_extra: dict[str, dict] = {}  # override values set on a motor
        #: motor outputs as last read: M at every exchange, the others when recorded or needed
        self._out = {role: [0.0] * len(self._out_names[role]) for role in self._roles}
        # the order of today's signals: motors first (in the order of drives()), torque sources after
        self._out_order = [*self.motors, *[r for r in self._roles if r not in self.motors]]
        self._override: dict[str, dict] = {}  # by instance: name -> value, for this exchange
        self._recorded = False  # whether self.row is the last exchange's
        # prebuilt FMI calls: one per instance and exchange; a direction only when it changes
        self._get_cart = self.cart.getter(self.cart_outputs)
        self._w_full = [self.cart_outputs.index(SHAFT[role][0]) for role in self._roles]
        self._set_cart = self.cart.real_setter(list(CART_INPUTS))
        self._get_motor = {role: m.getter(list(MOTOR_OUTPUTS)) for role, m in self.motors.items()}
        #: per drive: role, index of its torque in CART_INPUTS, motor instance (None: a torque
        #: source) and its calls (set w, set direction, get M, get all outputs), the DriveSetting
        self._links = []
        for role in self._roles:
            m = self.motors.get(role)
            calls = (m.scalar_setter("w"), m.scalar_setter("direction"), m.getter(["M"]),
                     self._get_motor[role]) if m is not None else (None,) * 4
            self._links.append((role, CART_INPUTS.index(SHAFT[role][1]), m, *calls, drives[role]))
        self._direction_set: dict[str, int] = {}
        self._steppers = [inst.stepper() for inst in (*self.motors.values(), self.cart)]
        self._c_lib = None  # the C stream's library (cstream), None: the stretches run in Python
        if choice == "c":
            from . import cstream

            self._c_lib = cstream.load()
        if self._c_lib is not None:
            self._log_count = cstream.log_counter()  # the FMUs' messages, counted for the C stream
            for inst in self.instances:
                inst.count_messages(self._log_count)
        #: "c" or "python": how stream() runs the stretches it can (see __init__'s stream)
        self.stream_kind = "python" if self._c_lib is None else "c"
        self.c_steps = 0  # communication steps done by the C stream
        self._build_stream()
        self._plan()

    def _open(self, path: Path, name: str) -> Instance:
        inst = Instance(path, name, self.log) if self._pool is None else self._pool.take(path, name, self.log)
        self.instances.append(inst)
        if self._categories is not None:
            inst.debug_logging(self._categories)
        return inst

    def close(self) -> None:
        """Free the instances, or hand them back to the pool they came from (reset there)."""
        for inst in self.instances:
            if self._pool is None:
                inst.close()
            else:
                self._pool.give(inst)
        self.instances = []

    def _plan(self) -> None:
        """What an exchange reads besides the connections: the signals of the schedule's waiting
        conditions and of the override (all of them unless it names its ``signals``)."""
        sched = self.schedule
        pending = [e.when.signal for e in sched.entries if e.when is not None and e.name not in sched.fired]
        self._waits = bool(pending)
        wanted = getattr(self.override, "signals", None) if self.override is not None else None
        self._all_signals = self.override is not None and wanted is None
        self._needs_signals = self.override is not None or self._waits
        needs = {*pending, *(wanted or ())}
        if self.override is not None:
            needs.add("time")
        self._needs = needs
        shafts = [w for w, _ in SHAFT.values()]
        lean = shafts + [n for n in self.cart_outputs if n in needs and n not in shafts]
        self._get_cart_lean = self.cart.getter(lean)
        self._lean_names = lean
        self._stream_plan = None  # built again by stream() when needed
        self._w_lean = [lean.index(SHAFT[role][0]) for role in self._roles]
        # where each needed signal comes from, in the order of the full signals
        self._sig_cart = [(n, self.cart_outputs.index(n), lean.index(n))
                          for n in self.cart_outputs if n in needs]
        self._sig_out = [(f"{r}.{k}", r, j) for r in self._out_order for j, k in enumerate(self._out_names[r])
                         if f"{r}.{k}" in needs]
        self._sig_in = [(f"{r}.{k}", r, k) for r in self._roles for k in MOTOR_INPUTS if f"{r}.{k}" in needs]
        self._sig_inputs = [(n, j) for j, n in enumerate(CART_INPUTS) if n in needs]
        #: motors whose other outputs a signal needs: read all five (one call either way)
        self._motor_all = {role for role in self.motors
                           if self._all_signals or any(f"{role}.{n}" in needs for n in MOTOR_OUTPUTS[1:])}
        self._due = sched.next_due()

    # -- initialization --------------------------------------------------------------------
    def initialize(self, stop_time: float) -> None:
        sc = self.sc
        self.cart.set({**sc.fmu_parameters(), **sc.initial})  # W derived from the masses unless given
        for role, m in self.motors.items():
            m.set(dict(self._drives[role].values))
        for inst in self.instances:
            inst.call("fmi2SetupExperiment", lambda i=inst: i.fmu.setupExperiment(
                tolerance=sc.tolerance, startTime=0.0, stopTime=stop_time), 0.0)
            inst.call("fmi2EnterInitializationMode", inst.fmu.enterInitializationMode, 0.0)
        self.schedule.update(0.0, None)  # time entries at 0 set the initial inputs
        self._plan()
        w = [float(sc.initial.get(SHAFT[role][0], 0.0)) for role in self._roles]
        self._connect(w, full=True, initial=True)
        for inst in self.instances:
            inst.call("fmi2ExitInitializationMode", inst.fmu.exitInitializationMode, 0.0)
            inst.stepping = True  # fmi2Terminate allowed from here (fmus.Instance.close)

    # -- one communication point -----------------------------------------------------------
    def _connect(self, w: list[float], full: bool, initial: bool = False) -> None:
        """Set motor and cart inputs from the shaft speeds w (in the order of the drives) and the
        schedule; full: read every motor output (else M, and what a signal needs)."""
        s = self.schedule.settings
        gs = self._gs or initial
        inputs = [0.0, 0.0, float(s.travel_brake), float(s.hoist_brake)]
        for (role, k_M, m, set_w, set_direction, get_M, get_all, drive), wr in zip(self._links, w):
            direction = int(getattr(s, role))
            self._w[role], self._direction[role] = wr, direction
            if m is None:  # a constant torque source
                M = drive.torque_at(wr, direction)
                self._out[role] = [M]
            else:
                out = self._out[role]
                if not gs:  # Jacobi: the torque the motor computed from the previous exchange; all
                    out[:] = get_all()  # five, as the row holds them (one call either way)
                extra = self._override.get(role)
                if extra:
                    m.set({"w": wr, "direction": direction, **extra})
                    self._direction_set.pop(role, None)  # set again at the next exchange
                    self._in_extra[role] = extra
                else:
                    if self._in_extra:
                        self._in_extra.pop(role, None)
                    if self._direction_set.get(role) != direction:
                        set_direction(direction)
                        self._direction_set[role] = direction
                    set_w(wr)
                if gs:
                    if full or role in self._motor_all:
                        out[:] = get_all()
                    else:
                        out[0] = get_M()[0]
                M = out[0]
            inputs[k_M] = M
        self._inputs = inputs
        extra = self._override.get("cart")
        if extra:
            values = {**dict(zip(CART_INPUTS, inputs)), **extra}
            self.cart.set(values)
            self._cart_extra = extra
            self._inputs = [values[n] for n in CART_INPUTS]
        else:
            if self._cart_extra:
                self._cart_extra = {}
            self._set_cart(inputs)

    def _signals(self, cart_vals: list[float], full: bool) -> dict:
        """What the schedule and the override see at self.t: the cart outputs now (cart_vals: all
        of them if full, else those of the lean read), the inputs set and the motor outputs read
        at the previous exchange; by column name, in the order of today's signals."""
        if self._all_signals:
            out = {"time": self.t}
            out.update(zip(self.cart_outputs, cart_vals))
            for role, values in self.motor_out.items():
                out.update({f"{role}.{k}": v for k, v in values.items()})
            for role, ins in self.motor_in.items():
                out.update({f"{role}.{k}": v for k, v in ins.items()})
            out.update(self.inputs)
            return out
        out = {"time": self.t} if "time" in self._needs else {}
        for name, k_full, k_lean in self._sig_cart:
            out[name] = cart_vals[k_full if full else k_lean]
        for name, role, j in self._sig_out:
            out[name] = self._out[role][j]
        for name, role, key in self._sig_in:
            extra = self._in_extra.get(role)
            if extra and key in extra:
                out[name] = extra[key]
            else:
                out[name] = (self._w if key == "w" else self._direction)[role]
        for name, j in self._sig_inputs:
            out[name] = self._inputs[j]
        return out

    def exchange(self, record: bool = True) -> list:
        """Read the cart at self.t, fire the schedule, connect; returns the events fired.

        record: read every output and keep the values of columns() in ``row`` (also done when an
        entry of the schedule fires); otherwise only what the connections and signals need.
        """
        cart_vals = lean = None
        if record or self._all_signals:
            cart_vals = self._get_cart()
        else:
            lean = self._get_cart_lean()
        return self._exchanged(cart_vals, lean, record)

    def _exchanged(self, cart_vals: list | None, lean: list | None, record: bool, result=_CALL) -> list:
        """exchange() once the cart is read: all outputs (cart_vals) or the lean read (lean);
        result: what the override returned for these signals, if it was called already."""
        t = self.t
        signals = None
        if self._needs_signals:
            signals = self._signals(lean if cart_vals is None else cart_vals, cart_vals is not None)
        events = self.schedule.update(t, signals) if signals is not None or t >= self._due - TIME_EPS else []
        self._override = {}
        if self.override is not None:
            if result is _CALL:
                result = self.override(t, signals)
            for key, value in (result or {}).items():
                role, _, name = key.rpartition(".")
                self._override.setdefault(role or "cart", {})[name] = value
        if events:
            self._plan()
            if cart_vals is None:
                cart_vals = self._get_cart()
        if cart_vals is not None:
            self._connect([cart_vals[k] for k in self._w_full], full=True)
        else:
            self._connect([lean[k] for k in self._w_lean], full=False)
        self._recorded = record or bool(events)
        if self._recorded:
            self.row = self._row(cart_vals)
        return events

    def _row(self, cart_vals: list[float]) -> list[float]:
        row = [self.t, *cart_vals, *self._inputs]
        for role in self._roles:
            extra = self._in_extra.get(role)
            if extra:
                ins = {"w": self._w[role], "direction": self._direction[role], **extra}
                row += [ins[n] for n in MOTOR_INPUTS]
            else:
                row += [self._w[role], self._direction[role]]
            row += self._out[role]
        return row

    def last_row(self) -> list[float]:
        """The values of columns() at the last exchange, also when it did not record: then read
        now, after a failed step (the FMUs keep their outputs when a step fails; a value that
        cannot be read is NaN, and the messages of such reads are not kept)."""
        if self._recorded:
            return self.row
        mark = len(self.log)
        try:
            cart_vals = self._get_cart()
            for role in self.motors:
                if self._gs:  # (Jacobi read all five at the exchange, before the new input)
                    self._out[role][:] = self._get_motor[role]()
            row = self._row(cart_vals)
        except FMUCallError:
            row = [math.nan] * len(self.columns())
        del self.log[mark:]
        return row

    @property
    def recorded(self) -> bool:
        """Whether the last exchange recorded (``row`` is its values)."""
        return self._recorded

    @property
    def signals(self) -> dict[str, float]:
        """The last recorded exchange's values by column name."""
        return dict(zip(self.columns(), self.row))

    @property
    def inputs(self) -> dict[str, float]:
        """The cart inputs set at the last exchange (with the override's values set beside them)."""
        return {**dict(zip(CART_INPUTS, self._inputs)), **self._cart_extra}

    @property
    def motor_in(self) -> dict[str, dict]:
        """The inputs the drives got at the last exchange, by role."""
        return {role: {"w": self._w[role], "direction": self._direction[role], **self._in_extra.get(role, {})}
                for role in self._roles}

    @property
    def motor_out(self) -> dict[str, dict]:
        """The motor outputs as last read (M at every exchange, the others when recorded or needed)."""
        return {role: dict(zip(self._out_names[role], self._out[role])) for role in self._out_order}

    # -- the stream: plain exchanges and steps in a tight loop -----------------------------
    # Between the points where the schedule, the override or the stop time need the general
    # exchange above, stream() runs the same FMI calls from prebuilt arrays: every value goes
    # from one FMU straight to the next through addresses (cart dq[1] -> motor w, motor M -> cart
    # M1), the brakes M1st/M2st are not set again (the cart holds them; only the schedule changes
    # them, at an exchange of the general path), a recorded row is assembled in place and copied
    # into the run's buffer. The Python attributes (_w, _out, _inputs, row) are brought up to date
    # whenever it stops.

    def _build_stream(self) -> None:
        """What stream() needs that does not depend on the schedule's state."""
        cols = self.columns()
        at = {c: i for i, c in enumerate(cols)}
        size = sizeof(c_double)
        self._state = state = (c_double * len(cols))()  # the row of columns() being assembled
        self._state_np = np.frombuffer(state, float)
        a_state = addressof(state)
        # the cart inputs as set (CART_INPUTS order): the row's own columns of them
        k_in = at[CART_INPUTS[0]]
        if [at[n] for n in CART_INPUTS] != list(range(k_in, k_in + len(CART_INPUTS))):
            raise ValueError(f"columns(): {', '.join(CART_INPUTS)} must follow one another")
        self._cin = cin = (c_double * len(CART_INPUTS)).from_buffer(state, size * k_in)
        a_cin = addressof(cin)
        keep = [state, cin]  # every ctypes array an address below points into
        cart = self.cart
        by_type: dict[str, list[str]] = {}
        for name in self.cart_outputs:
            by_type.setdefault(cart.types[name], []).append(name)
        full = []  # one read per type, in the order the types first appear (as Instance.getter)
        for typ, names in by_type.items():
            vrs = cart.vr_array(names)
            idx = [at[n] for n in names]
            if typ == "Real" and idx == list(range(idx[0], idx[0] + len(idx))):
                tmp, dst, scatter = None, a_state + size * idx[0], ()  # straight into the row
            else:
                tmp = ((c_double if typ == "Real" else c_int) * len(names))()
                dst, scatter = addressof(tmp), tuple(zip(idx, range(len(names))))
            keep += [vrs, tmp]
            function = _GET[typ]
            full.append((cart.raw(function), (cart.component, addressof(vrs), len(names), dst), tmp, scatter,
                         cart, function))
        self._s_full = full
        torques = list(CART_INPUTS[:2])
        vr_torques = cart.vr_array(torques)
        keep.append(vr_torques)
        self._s_set_cart = (cart.raw("fmi2SetReal"),
                            (cart.component, addressof(vr_torques), len(torques), a_cin))
        #: per drive: role, index of its torque in CART_INPUTS, columns of w, direction, M and the
        #: shaft speed, the motor (None: a torque source) and its raw calls
        self._s_drives = []
        for role, k_M, m, *_ in self._links:
            cols_of = (at[f"{role}.w"], at[f"{role}.direction"], at[f"{role}.M"], at[SHAFT[role][0]])
            if m is None:
                self._s_drives.append((role, k_M, *cols_of, None, None))
                continue
            if any(m.types[n] != "Real" for n in ("w", *MOTOR_OUTPUTS)):
                raise ValueError(f"{m.name}: w and {', '.join(MOTOR_OUTPUTS)} must be Real")
            vr_w, vr_out, vr_M = m.vr_array(["w"]), m.vr_array(list(MOTOR_OUTPUTS)), m.vr_array(["M"])
            keep += [vr_w, vr_out, vr_M]
            raw = (m.raw("fmi2SetReal"), m.raw("fmi2GetReal"), m.component, addressof(vr_w),
                   addressof(vr_out), addressof(vr_M))
            self._s_drives.append((role, k_M, *cols_of, m, raw))
        self._s_steppers = [(inst.raw("fmi2DoStep"), inst.component, inst)
                            for inst in (*self.motors.values(), self.cart)]
        self._s_row_fill = [(w, dq) for _, _, w, _, _, dq, _, _ in self._s_drives]  # w = the shaft speed
        self._s_addr = a_state, a_cin, size
        self._s_keep = keep

    def _make_stream_plan(self):
        """What stream() needs for the schedule's state now (built again after every event);
        fast = False when the general exchange must run every step (see can_stream)."""
        P = _StreamPlan()
        a_state, a_cin, size = self._s_addr
        state, cin, cart = self._state, self._cin, self.cart
        at = {c: i for i, c in enumerate(self.columns())}
        armed = self.schedule.armed()
        P.due = min((e.at for e in armed if e.at is not None), default=math.inf)
        # the lean read, as the general path's (the same values in the same calls)
        lean = self._lean_names
        reals = [n for n in lean if cart.types[n] == "Real"]
        ints = [n for n in lean if cart.types[n] != "Real"]
        P.lean_r, P.lean_i = (c_double * len(reals))(), (c_int * len(ints))()
        P.lean_f = (c_double * len(ints))()  # the integers as floats (as the getter gives them)
        reads, keep = [], [P.lean_r, P.lean_i, P.lean_f]
        groups: dict[str, list[str]] = {}
        for n in lean:
            groups.setdefault(cart.types[n], []).append(n)
        for typ, names in groups.items():
            vrs = cart.vr_array(names)
            keep.append(vrs)
            offset = (reals if typ == "Real" else ints).index(names[0])
            arr = P.lean_r if typ == "Real" else P.lean_i
            dst, function = addressof(arr) + sizeof(arr._type_) * offset, _GET[typ]
            args = (cart.component, addressof(vrs), len(names), dst)
            reads.append((cart.raw(function), args, cart, function))
        P.lean_reads, P.n_ints, P.keep = reads, len(ints), keep
        P.lean_where = [(P.lean_r, reals.index(n)) if n in reals else (P.lean_f, ints.index(n)) for n in lean]
        # signal sources, by mode: (array, index), None for the time; a name without one is not fast
        dirs = self._s_dirs = [int(getattr(self.schedule.settings, role)) for role in self._roles]

        def source(name: str, rec: bool):
            if name == "time":
                return None
            if name in self.cart_outputs:
                if rec:
                    return state, at[name]
                return (P.lean_r, reals.index(name)) if name in reals else (P.lean_f, ints.index(name))
            if name in CART_INPUTS:
                return cin, CART_INPUTS.index(name)
            role, _, key = name.partition(".")
            for r, k_M, _, _, col_M, _, m, _ in self._s_drives:
                if r != role:
                    continue
                if key == "direction":
                    return dirs, self._roles.index(role)
                if key == "M":
                    return cin, k_M
                if m is not None and key in MOTOR_OUTPUTS and (not self._gs or role in self._motor_all):
                    return state, col_M + MOTOR_OUTPUTS.index(key)
            raise KeyError(name)

        # a motor's w among the signals (of any waiting condition: one armed by an entry firing
        # at a handoff is evaluated at once) is the previous exchange's, which the stream does not
        # keep: then the general exchange runs every step
        P.fast = not self._all_signals and not any(key == "w" for _, _, key in self._sig_in)
        P.runner, P.c_conds = None, None
        try:
            conds = [e.when for e in armed if e.when is not None]
            P.conds = {rec: [(*(source(c.signal, rec) or (None, 0)), _OPS[c.op], c.value) for c in conds]
                       for rec in (False, True)}
            if self._c_lib is not None:
                from .cstream import CMP, address, exact

                def where(name: str, rec: bool) -> int | None:
                    """The address of the double the C stream compares (None: the time)."""
                    src = source(name, rec)
                    if src is None:
                        return None
                    arr, j = src
                    if arr is dirs:  # a motor's direction: its column of the row holds it
                        return address(state, self._s_drives[j][3])
                    return address(arr, j)

                sched = self.schedule  # the times Schedule.next_time looks at (none fires in a stretch)
                P.times = sorted(e.at for e in sched.entries
                                 if e.name not in sched.fired and e.at is not None)
                if all(c.op in CMP and exact(c.value) for c in conds) and not any(map(math.isnan, P.times)):
                    P.c_conds = {rec: [(where(c.signal, rec), c.op, c.value) for c in conds]
                                 for rec in (False, True)}  # else: the Python stream
            P.signals = None
            if self.override is not None and P.fast:
                names = ([n for n in ("time",) if n in self._needs] + [n for n, _, _ in self._sig_cart]
                         + [n for n, _, _ in self._sig_out] + [n for n, _, _ in self._sig_in]
                         + [n for n, _ in self._sig_inputs])
                P.signals = {rec: [(n, *(source(n, rec) or (None, 0))) for n in names]
                             for rec in (False, True)}
        except KeyError:
            P.fast = False
        # the calls of an exchange after the read, by mode: (function, (component, vr[], n, value[]),
        # instance, name); then the copies cin[j] = state[col]
        P.calls, P.copies = {}, {}
        P.w_lean = {role: reals.index(SHAFT[role][0]) for role in self._roles}
        lean_at = {role: addressof(P.lean_r) + size * j for role, j in P.w_lean.items()}
        for rec in (False, True):
            calls, copies = [], []
            for role, k_M, _, _, col_M, col_dq, m, raw in self._s_drives:
                if m is None:
                    continue
                set_w, get, comp, a_w, a_out, a_M = raw
                w_at = a_state + size * col_dq if rec else lean_at[role]
                put = (set_w, (comp, a_w, 1, w_at), m, "fmi2SetReal")
                if not self._gs or rec or role in self._motor_all:
                    read = (get, (comp, a_out, len(MOTOR_OUTPUTS), a_state + size * col_M), m, "fmi2GetReal")
                    copies.append((k_M, col_M))
                else:
                    read = (get, (comp, a_M, 1, a_cin + size * k_M), m, "fmi2GetReal")
                calls += [put, read] if self._gs else [read, put]
            P.calls[rec], P.copies[rec] = calls, copies
        return P

    def can_stream(self) -> bool:
        """Whether stream() may run from here: no override values in effect, every direction set,
        and the waiting conditions and the override's signals among those the stream keeps (not a
        motor's w; an override without declared signals needs the general exchange every step)."""
        if self._stream_plan is None:
            self._stream_plan = self._make_stream_plan()
        if not self._stream_plan.fast or self._in_extra or self._cart_extra:
            return False
        s = self.schedule.settings
        return all(self._direction_set.get(role) == int(getattr(s, role)) for role in self.motors)

    def stream(self, k: int, every: int, t_end: float, rows: Rows, bar=None) -> tuple[int, list | None, int]:
        """Exchanges and steps of run() from grid point k (self.t == k * h; can_stream()), recording
        the exchanges at k % every == 0 into rows, while nothing but the connections happens.

        Stops before an exchange the caller must do (the stop time, a time entry due, a step
        shortened by the schedule or the stop time): returns (k, None, steps done); or after the
        read of one where a waiting condition holds or the override returns values: that exchange
        is done here as exchange() does it, and its events are returned in place of None. A failed
        step ends the table with the row of the step's start, as run() does, and raises.

        The loop runs in C (``_stream_c``) when the library is loaded, no override is called and the
        conditions compare as in Python; else in Python below. Both make the same calls in the same
        order with the same values.
        """
        P = self._stream_plan
        h, log, eps = self.h, self.log, TIME_EPS
        state, cin, sv = self._state, self._cin, self._state_np
        # the attributes into the arrays
        cin[:] = self._inputs
        for (role, _, _, col_d, col_M, _, _, _), d in zip(self._s_drives, self._s_dirs):
            out = self._out[role]
            state[col_M:col_M + len(out)] = out
            state[col_d] = d
        if P.c_conds is not None and P.signals is None:
            return self._stream_c(P, k, every, t_end, rows, bar)
        full, lean_reads, lean_i, lean_f, n_ints = self._s_full, P.lean_reads, P.lean_i, P.lean_f, P.n_ints
        set_cart, set_cart_args = self._s_set_cart
        steppers, row_fill = self._s_steppers, self._s_row_fill
        calls_rec, calls_plain, copies_rec, copies_plain = P.calls[True], P.calls[False], P.copies[True], \
            P.copies[False]
        conds_rec, conds_plain = P.conds[True], P.conds[False]
        sig_rec, sig_plain = (P.signals[True], P.signals[False]) if P.signals is not None else (None, None)
        override = self.override if P.signals is not None else None
        next_time = self.schedule.next_time
        t_stop, t_fire = t_end - eps, P.due - eps
        nt = next_time(k * h)
        nt = math.inf if nt is None else nt
        bar_every = bar.chunk() if bar is not None else 1 << 62
        n = 0
        data, rn = rows.data, rows.n
        k_check = k  # the next k where the checks of run()'s loop are made (below it they all pass)
        rec = recorded = hit = False
        result = _CALL
        stepping = False
        try:
            while True:
                t = k * h
                if k >= k_check:  # run()'s checks: the stop time, the schedule's times; the bar
                    if t >= t_stop or t >= t_fire:
                        break
                    t_next = (k + 1) * h
                    if t_next > t_end:
                        t_next = t_end
                    if nt <= t + eps:
                        nt = next_time(t)
                        nt = math.inf if nt is None else nt
                    if nt < t_next - eps or abs(t_next - (k + 1) * h) > eps:
                        break
                    if bar is not None and n:
                        bar.update(min(t, t_end) - bar.n)
                        bar.check()  # the wall-clock limit (RunTimeout), between two steps
                        bar_every = bar.chunk()
                    # up to k_check the steps end on the grid 2 steps or more before the stop time,
                    # the next time entry and the first armed one (a margin against rounding)
                    k_check = max(k + 1, min(int((min(t_end, P.due, nt) - 4 * eps) / h) - 2, k + bar_every))
                    step = t_next - t
                else:
                    step = (k + 1) * h - t
                rec = k % every == 0
                if rec:
                    for fn, args, tmp, scatter, inst, name in full:
                        mark = len(log)
                        status = fn(*args)
                        if status > 1:
                            inst.fail(name, status, None, mark)
                        for col, j in scatter:
                            state[col] = tmp[j]
                    conds, sig, calls, copies = conds_rec, sig_rec, calls_rec, copies_rec
                else:
                    for fn, args, inst, name in lean_reads:
                        mark = len(log)
                        status = fn(*args)
                        if status > 1:
                            inst.fail(name, status, None, mark)
                    if n_ints:
                        lean_f[:] = lean_i
                    conds, sig, calls, copies = conds_plain, sig_plain, calls_plain, copies_plain
                for arr, j, op, value in conds:
                    if op(t if arr is None else arr[j], value):
                        hit = True
                        break
                if override is not None and not hit:
                    result = override(t, {name: t if arr is None else arr[j] for name, arr, j in sig})
                    if result:
                        hit = True
                    else:
                        result = _CALL
                if hit:
                    break
                for fn, args, inst, name in calls:
                    mark = len(log)
                    status = fn(*args)
                    if status > 1:
                        inst.fail(name, status, None, mark)
                for j, col in copies:
                    cin[j] = state[col]
                mark = len(log)
                status = set_cart(*set_cart_args)
                if status > 1:
                    self.cart.fail("fmi2SetReal", status, None, mark)
                if rec:
                    state[0] = t
                    for col, j in row_fill:
                        state[col] = state[j]
                    if rn == len(data):
                        rows.grow()
                        data = rows.data
                    data[rn] = sv
                    rn += 1
                    rows.n = rn
                    recorded = True
                stepping = True
                for fn, comp, inst in steppers:
                    mark = len(log)
                    status = fn(comp, t, step, 1)
                    if status > 1:
                        inst.fail("fmi2DoStep", status, t, mark)
                stepping = False
                n += 1
                k += 1
        except BaseException as exc:
            self._stream_stopped(exc, t, n, stepping, P, rec, recorded, rows)
            raise
        return self._stream_ended(k, t, n, hit, bar, t_end, P, rec, recorded, rows, result)

    def _c_runner(self, P, every: int, t_end: float):
        """The C stream's programs for plan P (cstream.Runner): the ops of Python's loop in stream(),
        in its order, per recording mode."""
        from . import cstream

        A = cstream.address
        state, cin = self._state, self._cin
        set_cart, set_cart_args = self._s_set_cart
        progs = {}
        for rec in (False, True):
            p = progs[rec] = cstream.Program()
            if rec:  # every output, Booleans (and Reals off their columns) through a scatter
                for fn, args, tmp, scatter, inst, name in self._s_full:
                    p.call(fn, args, inst, name)
                    for col, j in scatter:
                        p.copy(A(state, col), A(tmp, j), integer=tmp._type_ is not c_double)
            else:
                for fn, args, inst, name in P.lean_reads:
                    p.call(fn, args, inst, name)
                for j in range(P.n_ints):  # lean_f[:] = lean_i
                    p.copy(A(P.lean_f, j), A(P.lean_i, j), integer=True)
            for where, op, value in P.c_conds[rec]:
                p.cond(where, op, value)
            for fn, args, inst, name in P.calls[rec]:
                p.call(fn, args, inst, name)
            for j, col in P.copies[rec]:
                p.copy(A(cin, j), A(state, col))
            p.call(set_cart, set_cart_args, self.cart, "fmi2SetReal")
            if rec:
                for col, j in self._s_row_fill:
                    p.copy(A(state, col), A(state, j))
                p.row()
            for fn, comp, inst in self._s_steppers:
                p.step(fn, comp, inst)
        runner = cstream.Runner(self._c_lib, progs[False], progs[True], self.h, t_end, P.due, TIME_EPS,
                                P.times, every, state, self._log_count)
        runner.key = every, t_end
        return runner

    def _stream_c(self, P, k: int, every: int, t_end: float, rows: Rows, bar) -> tuple[int, list | None, int]:
        """stream() with its loop in C: chunks of steps until C stops, a condition holds or a call
        fails; then what the Python loop does at that point (the attributes, the failure raised with
        the messages of the failed call, the row of a failed step's start, the exchange that hit)."""
        from . import cstream

        R = P.runner
        if R is None or R.key != (every, t_end):
            R = P.runner = self._c_runner(P, every, t_end)
        s, h = R.s, self.h
        s.rec, s.nt = 0, -math.inf
        n, recorded, rec, stepping, hit = 0, False, False, False, False
        try:
            while True:
                chunk = bar.chunk(C_CHUNK) if bar is not None else C_CHUNK
                reason = R.run(k, rows, chunk)
                n += s.steps
                self.c_steps += s.steps
                k, rec = s.k, bool(s.rec)
                recorded = recorded or s.recorded > 0
                if reason == cstream.FULL:
                    rows.grow()
                elif reason == cstream.CHUNK:
                    if bar is not None:
                        bar.update(min(k * h, t_end) - bar.n)
                        bar.check()  # the wall-clock limit (RunTimeout), between two calls
                elif reason == cstream.FAIL:
                    inst, function, stepping = (R.recording if rec else R.plain).who[s.failed_op]
                    mark = len(self.log) - (self._log_count[0] - s.log_mark)  # the log before the call
                    inst.fail(function, int(s.status), k * h if stepping else None, mark)
                else:
                    hit = reason == cstream.HIT
                    break
        except BaseException as exc:
            self._stream_stopped(exc, k * h, n, stepping, P, rec, recorded, rows)
            raise
        return self._stream_ended(k, k * h, n, hit, bar, t_end, P, rec, recorded, rows)

    def _stream_ended(self, k: int, t: float, n: int, hit: bool, bar, t_end: float, P, rec, recorded,
                      rows, result=_CALL) -> tuple[int, list | None, int]:
        """A stream (Python or C) ended at step k, time t, after n steps: time, step count and
        progress bar brought up; the last exchange's values as the attributes; when a condition
        holds (hit), the exchange at t made with what the stream read (result: the override's, if
        it was called). Returns (k, that exchange or None, n)."""
        self.t = t
        self.steps += n
        if bar is not None:
            bar.update(min(t, t_end) - bar.n)
        if n:  # the values of the last exchange (at t - h) as the attributes
            self._stream_sync(P, None if hit else rec, recorded, rows)
        if not hit:
            return k, None, n
        if rec:
            cart_vals, lean = self._state_np[1:1 + len(self.cart_outputs)].tolist(), None
        else:
            cart_vals, lean = None, [arr[j] for arr, j in P.lean_where]
        return k, self._exchanged(cart_vals, lean, rec, result), n

    def _stream_stopped(self, exc: BaseException, t: float, n: int, stepping: bool, P, rec, recorded,
                        rows) -> None:
        """A stream (Python or C) left by exc at time t after n steps: the master's time and step
        count as far as done; when stepping, the exchange at t is done: its values as the
        attributes, and its row if it was not recorded (a failed FMI call)."""
        self.t = t
        self.steps += n
        if stepping:
            self._stream_sync(P, rec, recorded, rows)
            if isinstance(exc, FMUCallError) and not rec:
                rows.append(self.last_row())
        elif n:
            self._stream_sync(P, None, recorded, rows)

    def _stream_sync(self, P, rec: bool | None, recorded: bool, rows: Rows) -> None:
        """The arrays into the attributes after stream(): the cart inputs and the motor outputs as
        last set and read; the w set at the last exchange when rec says how it was read (True: all
        outputs, False: lean; None: no longer known, the attributes keep theirs); the last row."""
        self._inputs = self._cin[:]
        state = self._state
        for role, k_M, _, _, col_M, col_dq, m, _ in self._s_drives:
            if m is None:
                self._out[role] = [self._cin[k_M]]
            elif self._gs:
                self._out[role] = [self._cin[k_M], *state[col_M + 1:col_M + len(MOTOR_OUTPUTS)]]
            else:
                self._out[role] = state[col_M:col_M + len(MOTOR_OUTPUTS)]
            if rec is not None:
                if rec:
                    self._w[role] = state[col_dq]
                else:
                    self._w[role] = P.lean_r[P.w_lean[role]]
        if rec is not None:
            self._recorded = rec
        if recorded:
            self.row = rows.array()[-1].tolist()
        self._override = {}

    def do_step(self, h: float) -> None:
        t = self.t
        for step in self._steppers:  # motors, then the cart; the motors are stateless: the order
            step(t, h)               # only matters through what _connect read before
        self.t = t + h
        self.steps += 1

    def columns(self) -> list[str]:
        cols = ["time", *self.cart_outputs, *CART_INPUTS]
        for role in DRIVES:
            d = self.sc.drives().get(role)
            if d is None:
                continue
            cols += [f"{role}.{n}" for n in MOTOR_INPUTS]
            cols += [f"{role}.{n}" for n in (MOTOR_OUTPUTS if d.is_motor else ("M",))]
        return cols

    def units(self) -> dict[str, str]:
        u = {"time": "s"}
        u.update({n: self.cart.units.get(n, "") for n in (*self.cart_outputs, *CART_INPUTS)})
        for role in DRIVES:
            src = self.motors.get(role)
            for n in (*MOTOR_INPUTS, *MOTOR_OUTPUTS):
                u[f"{role}.{n}"] = src.units.get(n, "") if src else {"w": "rad/s", "M": "N.m"}.get(n, "")
        return u


def run(scenario: Scenario, step: float | None = None, algorithm: str | None = None,
        stop_time: float | None = None, output: str | Path | None = None, fmu_dir: str | Path | None = None,
        progress: bool | None = None, override: Override | None = None, build: bool = True,
        check: bool = False, instances: Instances | None = None, stream: str | None = None,
        fmus: str = "pythonfmu", timeout: float | None = None, fmi_logging=None, fmi_log=None) -> Result:
    """Run a scenario through the FMUs; returns the Result (also written as CSV to ``output``).

    step, algorithm, stop_time: override the scenario's. A failing FMU call ends the run
    with ``status == "failed"``, the FMU's message in ``message`` and the rows up to the
    last completed communication point; check: raise RunError instead (after writing
    ``output``), as ``raise_for_status()`` does. The step and the number of rows are checked
    against the limits (scenario.check_grid) before any FMU is loaded.
    progress: None shows a bar on long runs when stderr is a terminal; True or "bar" a bar, False or
    "none" nothing, "json" one JSON object per line on stderr (``railcart.cosim.watch``).
    timeout: a wall-clock limit in s (from the call), checked between communication steps (the C
    stream's calls are shortened to about 0.1 s each to see it): past it the run stops cleanly,
    ``status == "timeout"``, the rows so far kept, the FMUs terminated and freed.
    fmi_logging: None (default) keeps the FMUs' messages in the result only; a list of log
    categories (empty: all) switches them on with fmi2SetDebugLogging and writes every message as
    ``[instance] category: message`` to fmi_log (a text stream, default stderr) as it arrives
    (``Master``'s fmi_logging).
    instances: a pool (``fmus.Instances``) to take the FMU instances from and give them back
    to, reset, after the run (for many runs in one process); None: loaded and freed here.
    stream: how the plain stretches run, "c" or "python" (None: $RAILCART_STREAM, else "c"; see
    Master); the same rows either way. fmus: the build, "pythonfmu" (fmu_dir) or "standalone"
    (fmu_dir/standalone: the FMUs in C, solver 0 only).
    """
    started = _time.perf_counter()
    h = float(step if step is not None else scenario.step or DEFAULT_STEP)
    alg = normalize_algorithm(algorithm or scenario.algorithm)
    timeout = check_timeout(timeout)
    t_end = float(stop_time if stop_time is not None else scenario.stop_time)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"step = {h!r} s must be positive")
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"stop_time = {t_end!r} s must be positive")
    check_grid(h, t_end, scenario.output_interval)
    fmus = fmu_paths(fmu_dir, build, fmus)
    interval = scenario.output_interval
    every = max(1, int(round(interval / h))) if interval else 1
    notes = check_step(scenario, h, alg)

    rows = Rows(1)
    cols: list[str] = ["time"]
    status, message = "ok", ""
    master = None
    bar = None
    loop_start, loop = None, (0.0, 0.0)
    try:
        n_total = int(math.ceil(t_end / h - 1e-9))
        bar = watch(progress, timeout, n_total, t_end, h, scenario.name, started, PROGRESS_STEPS,
                    PROGRESS_EVERY)
        master = Master(scenario, fmus, h, alg, override, instances, stream, fmi_logging, fmi_log)
        cols = master.columns()
        rows = Rows(len(cols), n_total // every + 2 + len(scenario.schedule))
        if bar is not None:
            bar.rows = rows
        master.initialize(t_end)
        loop_start = _time.perf_counter(), _time.process_time()
        if bar is not None:
            bar.start()
            bar.check()
        k = 0  # index of the last grid point passed
        while True:
            events = None
            if master.t == k * h and master.can_stream():  # the plain stretch from here in one loop
                k, events, _ = master.stream(k, every, t_end, rows, bar)
            on_grid = abs(master.t - k * h) <= TIME_EPS
            done = master.t >= t_end - TIME_EPS
            wanted = (on_grid and k % every == 0) or done
            if events is None:  # (else the stream did this exchange)
                events = master.exchange(record=wanted)  # records at events too
            if wanted or events:
                rows.append(master.row)
            if done:
                break
            t_next = min((k + 1) * h, t_end)
            nt = master.schedule.next_time(master.t)
            if nt is not None and nt < t_next - TIME_EPS:
                t_next = nt
            try:
                master.do_step(t_next - master.t)
            except FMUCallError:
                if not master.recorded:  # the row of the failed step's start
                    rows.append(master.last_row())
                raise
            if abs(t_next - (k + 1) * h) <= TIME_EPS:
                k += 1
                master.t = k * h  # no drift of the grid
            if bar is not None:
                bar.update(min(master.t, t_end) - bar.n)
                bar.check()  # the wall-clock limit (RunTimeout), between two steps
    except FMUCallError as exc:
        status, message = "failed", str(exc)
    except RunTimeout as exc:
        status, message = "timeout", str(exc)
    except KeyboardInterrupt:
        status, message = "interrupted", f"interrupted by the user at t = {master.t if master else 0:.6g} s"
    finally:
        if loop_start is not None:
            loop = _time.perf_counter() - loop_start[0], _time.process_time() - loop_start[1]
        if bar is not None:
            bar.close(status, master.t if master else 0.0)
        units = master.units() if master else {}
        log = list(master.log) if master else []
        events = list(master.schedule.events) if master else []
        n_steps = master.steps if master else 0
        if master is not None:
            master.close()
    if fmi_logging is None:  # not echoed as they came: each warning of the FMUs once, as a note
        notes = [*notes, *fmu_warnings(log)]
    wanted = ["time", *scenario.outputs] if scenario.outputs else cols
    data = rows.array() if len(rows) else np.empty((0, len(cols)))
    table = table_from_columns({c: data[:, cols.index(c)] for c in wanted if c in cols})
    res = Result(table, scenario.name, alg, h, status, message, events, log,
                 {c: units.get(c, "") for c in wanted}, t_end, _time.perf_counter() - started, n_steps, notes,
                 loop)
    if output is not None:
        res.to_csv(output)
        if not res.ok:
            res.notes.append(f"partial result ({len(res)} rows to t = {res.t_end:.6g} s) written to {output}")
    return res.raise_for_status() if check else res


#: the most FMU warnings a run's notes repeat (the rest counted)
MAX_WARNINGS = 5


def fmu_warnings(log) -> list[str]:
    """Notes of the fmi2Warning messages in a run's log (LogRecords), each text once, at most
    MAX_WARNINGS and a count of the rest: e.g. a RailCart.fmu built without a C compiler
    integrating with scipy's Radau, an input outside its range."""
    texts = list(dict.fromkeys(f"FMU warning: [{r.instance}] {r.message}"
                               for r in log if r.status == WARNING))
    if len(texts) > MAX_WARNINGS:
        texts = [*texts[:MAX_WARNINGS], f"and {len(texts) - MAX_WARNINGS} more FMU warnings "
                                        "(--fmi-logging shows every message)"]
    return texts


def fmu_paths(fmu_dir: str | Path | None = None, build: bool = True,
              fmus: str = "pythonfmu") -> dict[str, Path]:
    """The FMUs of a build (fmus) in fmu_dir (default build/ of the checkout); built there when
    missing and build."""
    from .fmus import MODELS, default_dir, folder_of

    if build:
        return ensure(Path(fmu_dir) if fmu_dir else None, log=lambda *a: None, stale_ok=True, build=fmus)
    folder = folder_of(Path(fmu_dir) if fmu_dir else default_dir(), fmus)
    return {m: folder / f"{m}.fmu" for m in MODELS}


def check_step(scenario: Scenario, h: float, algorithm: str) -> list[str]:
    """Notes when h is at or above the stability limit of the scenario's motors."""
    drives = scenario.drives()
    travel = drives["travel"].coupling() if "travel" in drives else None
    hoist = drives["hoist"].coupling() if "hoist" in drives else None
    if travel is None and hoist is None:
        return []
    directions = {e.action.hoist for e in scenario.schedule if e.action.hoist}
    lim = min(stability.limit(scenario.cart_values(), travel, hoist, d).for_algorithm(algorithm)
              for d in (directions or {1}))
    if h >= lim:
        return [f"step {h * 1e3:g} ms is above the stability limit {lim * 1e3:.3g} ms of the explicit "
                f"motor coupling ({algorithm}) for this scenario's motors: expect growing oscillations"]
    return []
