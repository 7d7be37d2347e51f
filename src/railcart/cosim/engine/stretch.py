"""The master's communication step as ops: the plain stretches, run by C or by Python, and the
general exchange, the same ops run once.

Between the points where the schedule, the override's values or the stop time need the general
exchange (``Master.exchange``), ``Stretch.run`` makes the same FMI calls from prebuilt arrays:
every value goes from one FMU straight to the next through addresses (cart dq[1] -> motor w,
motor M -> cart M1), the brakes M1st/M2st are not set again (the cart holds them; only the
schedule changes them, at a general exchange), a recorded row is assembled in place and copied
into the run's buffer. The ops of a step are built once per state of the schedule as two
``program.Program`` (a step that records, one that does not) and run by ``cstream.Runner`` (in
C) or ``program.Interpreter`` (in Python): one description, two interpreters. The general
exchange runs the same pieces once each (``program.execute``): the cart's read (``read``), the
connect (``connect``: the stretch's ops plus Jacobi's pre-read at the start, a direction that
changed, the brakes and the override's values set by name) and the doSteps (``do_step``); what
the schedule decides (brakes, directions, torque sources) is written into the arrays first.
The master's attributes (its w, outputs, inputs, row) are brought up to date whenever a
stretch stops.
"""
from __future__ import annotations

import math
from ctypes import c_double, c_int, c_int64, sizeof

import numpy as np

from railcart.cosim.engine import cstream
from railcart.cosim.engine.fmus import _SETTER, FMUCallError
from railcart.cosim.engine.program import (
    CHUNK,
    FAIL,
    FULL,
    HIT,
    Interpreter,
    Program,
    State,
    address,
    execute,
)
from railcart.cosim.results.recorder import Rows
from railcart.cosim.scenarios.schedule import TIME_EPS
from railcart.system import CART_INPUTS, MOTOR_OUTPUTS, SHAFT

C_CHUNK = 1 << 14  # without a bar, a stretch returns to Python every this many steps (Ctrl-C)
CALL = object()  # Master._exchanged: call the override (no result given)
GET = {"Real": "fmi2GetReal", "Integer": "fmi2GetInteger", "Enumeration": "fmi2GetInteger",
       "Boolean": "fmi2GetBoolean"}


def log_counter():
    """A counter the FMUs' logger increments per message (``fmus.Instance.count_messages``): the
    interpreters read it before a call to know which messages that call logged."""
    return (c_int64 * 1)()


class _Plan:
    """What a stretch needs for one state of the schedule (built by ``Stretch._make_plan``)."""


class _Hook:
    """The override's call in a program: its signals from (name, array or None: the time, index);
    true (and ``result`` kept) when it returns values."""

    def __init__(self, override, signals: list):
        self.override, self.signals, self.result = override, signals, CALL

    def __call__(self, t: float) -> bool:
        result = self.override(t, {name: t if arr is None else arr[j] for name, arr, j in self.signals})
        if result:
            self.result = result
        return bool(result)


class Stretch:
    """The plain stretches of one Master (m): the row being assembled (``state``, columns() of the
    master), the cart inputs as set (``cin``, its columns), the calls; ``lib`` the C stream's
    library (None: every stretch in Python)."""

    def __init__(self, m, lib):
        self.m, self.lib = m, lib
        self.c_steps = 0  # communication steps done in C
        self.log_count = log_counter()
        for inst in m.instances:
            inst.count_messages(self.log_count)
        self.plan = None  # built again when needed (Master._plan)
        cols = m.columns()
        at = {c: i for i, c in enumerate(cols)}
        size = sizeof(c_double)
        self.state = state = (c_double * len(cols))()
        self.view = np.frombuffer(state, float)
        k_in = at[CART_INPUTS[0]]
        if [at[n] for n in CART_INPUTS] != list(range(k_in, k_in + len(CART_INPUTS))):
            raise ValueError(f"columns(): {', '.join(CART_INPUTS)} must follow one another")
        self.cin = (c_double * len(CART_INPUTS)).from_buffer(state, size * k_in)
        cart = m.cart
        keep = []  # every ctypes array an address below points into
        by_type: dict[str, list[str]] = {}
        for name in m.cart_outputs:
            by_type.setdefault(cart.types[name], []).append(name)
        #: every cart output: one read per type, in the order the types first appear (as
        #: Instance.getter): (function, args, array read into, its copies (column, index), name)
        self.full = []
        for typ, names in by_type.items():
            vrs = cart.vr_array(names)
            idx = [at[n] for n in names]
            if typ == "Real" and idx == list(range(idx[0], idx[0] + len(idx))):
                tmp, dst, scatter = state, address(state, idx[0]), ()  # straight into the row
            else:
                tmp = ((c_double if typ == "Real" else c_int) * len(names))()
                dst, scatter = address(tmp), tuple(zip(idx, range(len(names))))
            keep += [vrs, tmp]
            self.full.append((cart.raw(GET[typ]), (cart.component, address(vrs), len(names), dst), tmp,
                              scatter, GET[typ]))
        vr_torques = cart.vr_array(list(CART_INPUTS[:2]))
        keep.append(vr_torques)
        self.set_cart = (cart.raw("fmi2SetReal"), (cart.component, address(vr_torques), 2,
                                                    address(self.cin)))
        vr_inputs = cart.vr_array(list(CART_INPUTS))  # the general exchange sets the brakes too
        keep.append(vr_inputs)
        self.set_inputs = (cart.raw("fmi2SetReal"), (cart.component, address(vr_inputs), len(CART_INPUTS),
                                                      address(self.cin)))
        #: per motor: its direction's setter (function, args, name) and the value it sets
        self.directions = {}
        #: per drive: role, index of its torque in CART_INPUTS, columns of w, direction, M and the
        #: shaft speed, the motor (None: a torque source) and its raw calls
        self.drives = []
        for role, k_M, m_, *_ in m._links:
            cols_of = (at[f"{role}.w"], at[f"{role}.direction"], at[f"{role}.M"], at[SHAFT[role][0]])
            if m_ is None:
                self.drives.append((role, k_M, *cols_of, None, None))
                continue
            if any(m_.types[n] != "Real" for n in ("w", *MOTOR_OUTPUTS)):
                raise ValueError(f"{m_.name}: w and {', '.join(MOTOR_OUTPUTS)} must be Real")
            vr_w, vr_out, vr_M = m_.vr_array(["w"]), m_.vr_array(list(MOTOR_OUTPUTS)), m_.vr_array(["M"])
            keep += [vr_w, vr_out, vr_M]
            raw = (m_.raw("fmi2SetReal"), m_.raw("fmi2GetReal"), m_.component, address(vr_w),
                   address(vr_out), address(vr_M))
            self.drives.append((role, k_M, *cols_of, m_, raw))
            function, ctype = _SETTER[m_.types["direction"]]
            vr_d, val_d = m_.vr_array(["direction"]), (ctype * 1)()
            keep += [vr_d, val_d]
            self.directions[role] = (m_.raw(function), (m_.component, address(vr_d), 1, address(val_d)),
                                     function, val_d)
        #: the doSteps of a communication step: motors, then the cart (the motors are stateless: the
        #: order only matters through what the exchange read before); the general exchange's too
        self.steps = Program()
        for inst in (*m.motors.values(), cart):
            self.steps.step(inst.raw("fmi2DoStep"), inst.component, inst)
        self._once = State()  # what the last program run once (execute) left
        self._sets: dict[str, dict] = {}  # the general exchange: by motor, what it sets by name
        self.cart_values: dict = {}  # the cart's inputs as set with the override's values
        self.keep = keep

    # -- the plan and its programs -----------------------------------------------------------
    def _make_plan(self) -> _Plan:
        """What a stretch needs for the schedule's state now (built again after every event);
        fast = False when the general exchange must run every step (see can_run)."""
        m, P = self.m, _Plan()
        need, state, cin, cart = m.need, self.state, self.cin, m.cart
        at = {c: i for i, c in enumerate(m.columns())}
        armed = m.schedule.armed()
        P.due = min((e.at for e in armed if e.at is not None), default=math.inf)
        # the lean read, as the general path's (the same values in the same calls)
        lean = need.lean_names
        reals = [n for n in lean if cart.types[n] == "Real"]
        ints = [n for n in lean if cart.types[n] != "Real"]
        P.lean_r, P.lean_i = (c_double * len(reals))(), (c_int * len(ints))()
        P.lean_f = (c_double * len(ints))()  # the integers as floats (as the getter gives them)
        P.lean_reads, P.keep = [], [P.lean_r, P.lean_i, P.lean_f]
        groups: dict[str, list[str]] = {}
        for n in lean:
            groups.setdefault(cart.types[n], []).append(n)
        for typ, names in groups.items():
            vrs = cart.vr_array(names)
            P.keep.append(vrs)
            offset = (reals if typ == "Real" else ints).index(names[0])
            arr = P.lean_r if typ == "Real" else P.lean_i
            args = (cart.component, address(vrs), len(names), address(arr, offset))
            P.lean_reads.append((cart.raw(GET[typ]), args, GET[typ]))
        P.n_ints = len(ints)
        P.lean_where = [(P.lean_r, reals.index(n)) if n in reals else (P.lean_f, ints.index(n)) for n in lean]
        dirs = P.dirs = [int(getattr(m.schedule.settings, role)) for role in m._roles]

        def source(name: str, rec: bool):
            """Where a signal is in this mode: (array, index); None for the time."""
            if name == "time":
                return None
            if name in m.cart_outputs:
                if rec:
                    return state, at[name]
                return (P.lean_r, reals.index(name)) if name in reals else (P.lean_f, ints.index(name))
            if name in CART_INPUTS:
                return cin, CART_INPUTS.index(name)
            role, _, key = name.partition(".")
            for r, k_M, _, _, col_M, _, motor, _ in self.drives:
                if r != role:
                    continue
                if key == "direction":
                    return dirs, m._roles.index(role)
                if key == "M":
                    return cin, k_M
                if motor is not None and key in MOTOR_OUTPUTS and (not m._gs or role in need.motor_all):
                    return state, col_M + MOTOR_OUTPUTS.index(key)
            raise KeyError(name)

        def compared(name: str, rec: bool):
            """source() for a condition: a direction from its column of the row (a double in C)."""
            src = source(name, rec)
            if src is not None and src[0] is dirs:
                return state, self.drives[src[1]][3]
            return src or (None, 0)

        # a motor's w among the signals (of any waiting condition: one armed by an entry firing
        # at a handoff is evaluated at once) is the previous exchange's, which the stream does not
        # keep: then the general exchange runs every step
        P.fast = not need.all_signals and not any(key == "w" for _, _, key in need.sig_in)
        P.runner, P.hooks = None, {False: None, True: None}
        P.once = {}  # the general exchange's programs (read, connect), by key
        sched = m.schedule  # the times Schedule.next_time looks at (none fires in a stretch)
        P.times = sorted(e.at for e in sched.entries if e.name not in sched.fired and e.at is not None)
        try:
            conds = [e.when for e in armed if e.when is not None]
            P.conds = {rec: [(*compared(c.signal, rec), c.op, c.value) for c in conds]
                       for rec in (False, True)}
            if m.override is not None and P.fast:
                names = ([n for n in ("time",) if n in need.names] + [n for n, _, _ in need.sig_cart]
                         + [n for n, _, _ in need.sig_out] + [n for n, _, _ in need.sig_in]
                         + [n for n, _ in need.sig_inputs])
                P.hooks = {rec: _Hook(m.override, [(n, *(source(n, rec) or (None, 0))) for n in names])
                           for rec in (False, True)}
        except KeyError:
            P.fast = False
        P.w_lean = {role: reals.index(SHAFT[role][0]) for role in m._roles}
        return P

    def _program(self, P: _Plan, rec: bool) -> Program:
        """The ops of one step of plan P (rec: one that records), in the order of the general
        exchange: read, conditions, the override, the motors, the cart's torques, the row, the
        steps."""
        state = self.state
        p = self._read(P, rec)
        for arr, j, op, value in P.conds[rec]:
            p.cond(arr, j, op, value)
        if P.hooks[rec] is not None:
            p.hook(P.hooks[rec])
        p.extend(self._connect_program(P, (rec, self.m._gs, (), (), False, False)))
        if rec:
            for _, _, col_w, _, _, col_dq, _, _ in self.drives:  # the motor's w = the shaft speed
                p.copy(state, col_w, state, col_dq)
            p.row()
        p.extend(self.steps)
        return p

    def _read(self, P: _Plan, full: bool) -> Program:
        """The cart's read: every output into the row (full; Booleans, and Reals off their columns,
        through a scatter), else plan P's lean read (its integers as floats)."""
        p, cart = Program(), self.m.cart
        if full:
            for fn, args, tmp, scatter, function in self.full:
                p.call(fn, args, cart, function)
                for col, j in scatter:
                    p.copy(self.state, col, tmp, j)
        else:
            for fn, args, function in P.lean_reads:
                p.call(fn, args, cart, function)
            for j in range(P.n_ints):
                p.copy(P.lean_f, j, P.lean_i, j)
        return p

    def _runner(self, P: _Plan, every: int, t_end: float):
        """The interpreter of plan P's programs: C when the library is loaded and can run them all
        (and no schedule time is NaN), else Python."""
        plain, recording = self._program(P, False), self._program(P, True)
        args = (plain, recording, self.m.h, t_end, P.due, TIME_EPS, P.times, every, self.state,
                self.log_count)
        if self.lib is not None and plain.in_c and recording.in_c and not any(map(math.isnan, P.times)):
            runner = cstream.Runner(self.lib, *args)
        else:
            runner = Interpreter(*args)
        runner.key = every, t_end
        return runner

    def can_run(self) -> bool:
        """Whether a stretch may run from here: no override values in effect, every direction set,
        and the waiting conditions and the override's signals among those a stretch keeps (not a
        motor's w; an override without declared signals needs the general exchange every step)."""
        m = self.m
        if self.plan is None:
            self.plan = self._make_plan()
        if not self.plan.fast or m._in_extra or m._cart_extra:
            return False
        s = m.schedule.settings
        return all(m._direction_set.get(role) == int(getattr(s, role)) for role in m.motors)

    # -- the general exchange: the same ops, run once (program.execute) ----------------------------
    def _now(self) -> _Plan:
        if self.plan is None:
            self.plan = self._make_plan()
        return self.plan

    def _once_run(self, p: Program, t: float, h: float = 0.0) -> None:
        """p's ops once at t (h: the doSteps' step, s); a failed call raises FMUCallError with its
        messages (naming t for a doStep)."""
        s = self._once
        if execute(p.ops, t, h, self.log_count, s) is not None:
            inst, function, stepping = p.who[s.failed_op]
            inst.fail(function, s.status, t if stepping else None,
                      len(self.m.log) - (self.log_count[0] - s.log_mark))

    def read(self, full: bool) -> list[float]:
        """The general exchange's read of the cart: every output in the order of cart_outputs (full),
        else the lean read in the order of ``need.lean_names``."""
        P = self._now()
        p = P.once.get(full)
        if p is None:
            p = P.once[full] = self._read(P, full)
        self._once_run(p, self.m.t)
        if full:
            return self.view[1:1 + len(self.m.cart_outputs)].tolist()
        return [arr[j] for arr, j in P.lean_where]

    def _connect_program(self, P: _Plan, key: tuple) -> Program:
        """The connect ops of one step for key (full, gs, motors whose direction is set, motors set
        by name, whether the cart is, whether the brakes are): per motor in Jacobi its outputs read
        first, then its inputs set (the direction when it changed, w from the cart's read: full or
        plan P's lean one), in Gauss-Seidel its outputs read after (every one when full or a signal
        needs them, else M); the torques into cin; the cart's inputs (the brakes only when they may
        have changed: at the general exchange)."""
        full, gs, dirs, named, cart_named, brakes = key
        m, state, cin = self.m, self.state, self.cin
        p, copies = Program(), []
        for role, k_M, _, _, col_M, col_dq, motor, raw in self.drives:
            if motor is None:
                continue
            set_w, get, comp, a_w, a_out, a_M = raw
            w_at = address(state, col_dq) if full else address(P.lean_r, P.w_lean[role])
            read_all = (get, (comp, a_out, len(MOTOR_OUTPUTS), address(state, col_M)), motor, "fmi2GetReal")
            if not gs:
                p.call(*read_all)
            if role in named:
                p.hook(lambda t, motor=motor, role=role: motor.set(self._sets[role]))
            else:
                if role in dirs:
                    fn, args, function, _ = self.directions[role]
                    p.call(fn, args, motor, function)
                p.call(set_w, (comp, a_w, 1, w_at), motor, "fmi2SetReal")
            if gs and not (full or role in m.need.motor_all):
                p.call(get, (comp, a_M, 1, address(cin, k_M)), motor, "fmi2GetReal")
                continue
            if gs:
                p.call(*read_all)
            copies.append((k_M, col_M))
        for j, col in copies:
            p.copy(cin, j, state, col)
        if cart_named:
            p.hook(self._set_cart_named)
        else:
            p.call(*(self.set_inputs if brakes else self.set_cart), m.cart, "fmi2SetReal")
        return p

    def _set_cart_named(self, t: float) -> None:
        self.cart_values = {**dict(zip(CART_INPUTS, self.cin[:])), **self.m._override["cart"]}
        self.m.cart.set(self.cart_values)

    def connect(self, w: list, full: bool, gs: bool, dirs: dict, sets: dict, cart_named: bool) -> None:
        """The general exchange's connect ops run once (``_connect_program``): the shaft speeds w (in
        the order of the drives) from the cart's read (full: all outputs, else the lean one), the
        directions that changed (dirs) and what the override sets by name (sets: by motor; the
        cart's from ``Master._override``) with the brakes and torque sources in cin; the motor
        outputs as read into the master's ``_out``."""
        P, state, cin = self._now(), self.state, self.cin
        for (role, _, _, _, _, col_dq, motor, _), wr in zip(self.drives, w):
            if motor is not None:
                if full:
                    state[col_dq] = wr
                if role in dirs:
                    self.directions[role][3][0] = dirs[role]
        self._sets = sets
        key = (full, gs, tuple(dirs), tuple(sets), cart_named, True)
        p = P.once.get(key)
        if p is None:
            p = P.once[key] = self._connect_program(P, key)
        self._once_run(p, self.m.t)
        need = self.m.need
        for role, k_M, _, _, col_M, _, motor, _ in self.drives:
            if motor is not None:
                if not gs or full or role in need.motor_all:
                    self.m._out[role][:] = state[col_M:col_M + len(MOTOR_OUTPUTS)]
                else:
                    self.m._out[role][0] = cin[k_M]

    def read_motors(self) -> None:
        """Every motor output into the master's ``_out`` (after a failed step: ``Master.last_row``)."""
        P = self._now()
        p = P.once.get("motors")
        if p is None:
            p = P.once["motors"] = Program()
            for _, _, _, _, col_M, _, motor, raw in self.drives:
                if motor is not None:
                    _, get, comp, _, a_out, _ = raw
                    p.call(get, (comp, a_out, len(MOTOR_OUTPUTS), address(self.state, col_M)), motor,
                           "fmi2GetReal")
        self._once_run(p, self.m.t)
        for role, _, _, _, col_M, _, motor, _ in self.drives:
            if motor is not None:
                self.m._out[role] = self.state[col_M:col_M + len(MOTOR_OUTPUTS)]

    # -- running ---------------------------------------------------------------------------------
    def do_step(self, t: float, h: float) -> None:
        """The general exchange's step: the step ops once (``program.execute``) from t by h (s); a
        failure raises FMUCallError naming t, with the messages of the failed call."""
        self._once_run(self.steps, t, h)

    def run(self, k: int, every: int, t_end: float, rows: Rows, bar=None) -> tuple[int, list | None, int]:
        """``Master.stream``: chunks of steps until the interpreter stops, a condition or the
        override holds or a call fails; then what the general exchange does at that point (the
        attributes, the failure raised with the messages of the failed call, the row of a failed
        step's start, the exchange that hit)."""
        m, P = self.m, self.plan
        state = self.state
        self.cin[:] = m._inputs  # the attributes into the arrays
        for (role, _, _, col_d, col_M, _, _, _), d in zip(self.drives, P.dirs):
            out = m._out[role]
            state[col_M:col_M + len(out)] = out
            state[col_d] = d
        R = P.runner
        if R is None or R.key != (every, t_end):
            R = P.runner = self._runner(P, every, t_end)
        in_c = isinstance(R, cstream.Runner)
        for hook in P.hooks.values():
            if hook is not None:
                hook.result = CALL
        s, h = R.s, m.h
        s.rec, s.nt = 0, -math.inf
        n, recorded, rec, stepping, hit = 0, False, False, False, False
        try:
            while True:
                chunk = bar.chunk(C_CHUNK) if bar is not None else C_CHUNK
                try:
                    reason = R.run(k, rows, chunk)
                finally:
                    n += s.steps
                    if in_c:
                        self.c_steps += s.steps
                    k, rec, stepping = s.k, bool(s.rec), bool(s.stepping)
                    recorded = recorded or s.recorded > 0
                if reason == FULL:
                    rows.grow()
                elif reason == CHUNK:
                    if bar is not None:
                        bar.update(min(k * h, t_end) - bar.n)
                        bar.check()  # the wall-clock limit (RunTimeout), between two calls
                elif reason == FAIL:
                    inst, function, stepping = (R.recording if rec else R.plain).who[s.failed_op]
                    mark = len(m.log) - (self.log_count[0] - s.log_mark)  # the log before the call
                    inst.fail(function, int(s.status), k * h if stepping else None, mark)
                else:
                    hit = reason == HIT
                    break
        except BaseException as exc:
            self._stopped(exc, k * h, n, stepping, P, rec, recorded, rows)
            raise
        results = [hk.result for hk in P.hooks.values() if hk is not None and hk.result is not CALL]
        result = results[0] if results else CALL
        return self._ended(k, n, hit, bar, t_end, P, rec, recorded, rows, result)

    def _ended(self, k: int, n: int, hit: bool, bar, t_end: float, P, rec, recorded, rows,
               result) -> tuple[int, list | None, int]:
        """A stretch ended at step k after n steps: time, step count and progress bar brought up;
        the last exchange's values as the attributes; when a condition holds (hit), the exchange at
        t made with what the stretch read (result: the override's, if it was called). Returns (k,
        that exchange's events or None, n)."""
        m = self.m
        m.t = t = k * m.h
        m.steps += n
        if bar is not None:
            bar.update(min(t, t_end) - bar.n)
        if n:  # the values of the last exchange (at t - h) as the attributes
            self._sync(P, None if hit else rec, recorded, rows)
        if not hit:
            return k, None, n
        if rec:
            cart_vals, lean = self.view[1:1 + len(m.cart_outputs)].tolist(), None
        else:
            cart_vals, lean = None, [arr[j] for arr, j in P.lean_where]
        return k, m._exchanged(cart_vals, lean, rec, result), n

    def _stopped(self, exc: BaseException, t: float, n: int, stepping: bool, P, rec, recorded, rows) -> None:
        """A stretch left by exc at time t after n steps: the master's time and step count as far
        as done; when stepping, the exchange at t is done: its values as the attributes, and its
        row if it was not recorded (a failed FMI call)."""
        m = self.m
        m.t = t
        m.steps += n
        if stepping:
            self._sync(P, rec, recorded, rows)
            if isinstance(exc, FMUCallError) and not rec:
                rows.append(m.last_row())
        elif n:
            self._sync(P, None, recorded, rows)

    def _sync(self, P, rec: bool | None, recorded: bool, rows: Rows) -> None:
        """The arrays into the master's attributes: the cart inputs and the motor outputs as last
        set and read; the w set at the last exchange when rec says how it was read (True: all
        outputs, False: lean; None: no longer known, the attributes keep theirs); the last row."""
        m, cin, state = self.m, self.cin, self.state
        m._inputs = cin[:]
        for role, k_M, _, _, col_M, col_dq, motor, _ in self.drives:
            if motor is None:
                m._out[role] = [cin[k_M]]
            elif m._gs:
                m._out[role] = [cin[k_M], *state[col_M + 1:col_M + len(MOTOR_OUTPUTS)]]
            else:
                m._out[role] = state[col_M:col_M + len(MOTOR_OUTPUTS)]
            if rec is not None:
                m._w[role] = state[col_dq] if rec else P.lean_r[P.w_lean[role]]
        if rec is not None:
            m._recorded = rec
        if recorded:
            m.row = rows.array()[-1].tolist()
        m._override = {}

