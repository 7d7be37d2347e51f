"""The co-simulation master: RailCart.fmu and two MotorCharacteristic.fmu instances in one process.

Connections (every communication point):
  cart dq[1] -> travel.w,  travel.M -> cart M1
  cart dq[5] -> hoist.w,   hoist.M  -> cart M2
  schedule   -> travel.direction, hoist.direction, cart M1st, cart M2st

Orders. Gauss-Seidel (default): at t_n the motors get w(t_n), their torque
(direct feedthrough) goes to the cart at once, then every FMU steps; the cart
holds M(w(t_n)) over the step. Jacobi: all outputs are read first, then all
inputs set, then every FMU steps: the cart holds M(w(t_{n-1})), one step older.

Fixed communication step h (``railcart.system.DEFAULT_STEP`` = 1 ms), shortened only to land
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
monolithic run: ``railcart.cosim.judge.error`` (TOLERANCE, and the stiffer Kloss motors).

Speed. ``run()`` does the communication points where the schedule fires, the
step is shortened, the stop time is reached or the override returns values with
``Master.exchange``; the stretches in between with ``Master.stream``
(``stretch``): the program of one step (``program``), raw FMI calls on prebuilt
arguments, rows recorded into the Recorder's buffer (``recorder``). C runs that
program (``cstream``, ``stream_c/stream.c``: many steps per ctypes call, about 1.2 x
the cart's C stepper alone per step at 1 ms) unless RAILCART_STREAM=python, the library cannot be built
or an override is called; else Python interprets it (each FMI call about 1.5 us of
ctypes, about 6 x the stepper). The general exchange runs the same ops once (its
read, its connect, the doSteps), with what the schedule and the override decide in
Python around them. The system itself (parts, wiring, names, default step,
``step_of``): ``railcart.system``.
"""

from __future__ import annotations

import math
import os
import time as _time
from collections.abc import Callable
from pathlib import Path

from railcart.cosim.engine import cstream, stability
from railcart.cosim.engine.fmus import (
    EchoLog,
    FMUCallError,
    Instance,
    Instances,
    LogRecord,
    fmu_paths,
    fmu_warnings,
)
from railcart.cosim.engine.needs import Needs
from railcart.cosim.engine.stretch import CALL, Stretch
from railcart.cosim.engine.watch import RunTimeout, check_timeout, watch
from railcart.cosim.results import recorder
from railcart.cosim.results.recorder import Recorder, Rows
from railcart.cosim.results.result import Result
from railcart.cosim.scenarios.scenario import SIGNALS, Scenario, check_grid, normalize_algorithm
from railcart.cosim.scenarios.schedule import TIME_EPS, Schedule
from railcart.system import CART_INPUTS, DRIVES, MOTOR_INPUTS, MOTOR_OUTPUTS, SHAFT, step_of

PROGRESS_STEPS = 2000  # show a progress bar from this many communication steps on
PROGRESS_EVERY = 500  # the stream updates the bar every this many steps
#: how Master.stream runs its stretches: "c" (stream_c/stream.c, when the library loads) or
#: "python"; default: the environment variable RAILCART_STREAM, else "c"
STREAMS = ("c", "python")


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
        self.override = override
        drives = scenario.drives()
        wanted = getattr(override, "signals", None) if override is not None else None
        unknown = [n for n in wanted or () if n not in SIGNALS
                   or (n.split(".")[0] in DRIVES and n.split(".")[0] not in drives)]
        if unknown:
            raise ValueError(f"override.signals: no signal {', '.join(map(repr, unknown))} in this scenario")
        self.log: list[LogRecord] = [] if fmi_logging is None else EchoLog(fmi_log)
        self.instances: list[Instance] = []
        self.schedule = Schedule(scenario.schedule)
        categories = None if fmi_logging is None else list(fmi_logging)
        try:
            self.cart = self._open(fmus["RailCart"], "cart", categories)
            self.motors = {role: self._open(fmus["MotorCharacteristic"], role, categories)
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
        # what the last exchange set and read (the signals of the next one)
        self._inputs = [0.0] * len(CART_INPUTS)  # the cart inputs, in the order of CART_INPUTS
        self._cart_extra: dict = {}  # override values set on the cart beside them
        self._w = dict.fromkeys(self._roles, 0.0)
        self._direction = dict.fromkeys(self._roles, 0)
        self._in_extra: dict[str, dict] = {}  # override values set on a motor
        #: motor outputs as last read: M at every exchange, the others when recorded or needed
        self._out = {role: [0.0] * len(self._out_names(role)) for role in self._roles}
        self._override: dict[str, dict] = {}  # by instance: name -> value, for this exchange
        self._recorded = False  # whether self.row is the last exchange's
        #: per drive: role, index of its torque in CART_INPUTS, motor instance (None: a torque
        #: source), the DriveSetting, the index of its shaft speed among the cart outputs
        self._links = [(role, CART_INPUTS.index(SHAFT[role][1]), self.motors.get(role), drives[role],
                        self.cart_outputs.index(SHAFT[role][0])) for role in self._roles]
        self._direction_set: dict[str, int] = {}
        #: the plain stretches (``stretch``), in C when the library loads (see stream)
        self._stretch = Stretch(self, cstream.load() if choice == "c" else None)
        self._plan()

    def _open(self, path: Path, name: str, categories) -> Instance:
        inst = Instance(path, name, self.log) if self._pool is None else self._pool.take(path, name, self.log)
        self.instances.append(inst)
        if categories is not None:
            inst.debug_logging(categories)
        return inst

    @property
    def c_steps(self) -> int:
        """Communication steps done by the C stream."""
        return self._stretch.c_steps

    def close(self) -> None:
        """Free the instances, or hand them back to the pool they came from (reset there)."""
        for inst in self.instances:
            if self._pool is None:
                inst.close()
            else:
                self._pool.give(inst)
        self.instances = []

    def _plan(self) -> None:
        """What an exchange reads besides the connections (``need``), for the schedule's state."""
        self.need = Needs(self)
        self._stretch.plan = None  # built again by stream() when needed

    def _out_names(self, role: str) -> tuple[str, ...]:
        return MOTOR_OUTPUTS if role in self.motors else ("M",)

    # -- initialization --------------------------------------------------------------------
    def initialize(self, stop_time: float) -> None:
        sc = self.sc
        self.cart.set({**sc.fmu_parameters(), **sc.initial})  # W derived from the masses unless given
        for role, m in self.motors.items():
            m.set(dict(self.sc.drives()[role].values))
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
        schedule; full: w from the cart's full read, every motor output read (else M, and what a
        signal needs). The calls are the connect ops of the programs (``Stretch.connect``)."""
        s, cin = self.schedule.settings, self._stretch.cin
        cin[2], cin[3] = float(s.travel_brake), float(s.hoist_brake)
        dirs, sets = {}, {}
        for (role, k_M, m, drive, _), wr in zip(self._links, w):
            direction = int(getattr(s, role))
            self._w[role], self._direction[role] = wr, direction
            if m is None:  # a constant torque source
                M = drive.torque_at(wr, direction)
                self._out[role] = [M]
                cin[k_M] = M
                continue
            extra = self._override.get(role)
            if extra:
                sets[role] = {"w": wr, "direction": direction, **extra}
                self._direction_set.pop(role, None)  # set again at the next exchange
                self._in_extra[role] = extra
            else:
                if self._in_extra:
                    self._in_extra.pop(role, None)
                if self._direction_set.get(role) != direction:
                    dirs[role] = self._direction_set[role] = direction
        extra = self._override.get("cart")
        self._stretch.connect(w, full, self._gs or initial, dirs, sets, bool(extra))
        if extra:
            self._cart_extra = extra
            self._inputs = [self._stretch.cart_values[n] for n in CART_INPUTS]
        else:
            if self._cart_extra:
                self._cart_extra = {}
            self._inputs = cin[:]

    def exchange(self, record: bool = True) -> list:
        """Read the cart at self.t, fire the schedule, connect; returns the events fired.

        record: read every output and keep the values of columns() in ``row`` (also done when an
        entry of the schedule fires); otherwise only what the connections and signals need.
        """
        full = record or self.need.all_signals
        values = self._stretch.read(full)
        return self._exchanged(values if full else None, None if full else values, record)

    def _exchanged(self, cart_vals: list | None, lean: list | None, record: bool, result=CALL) -> list:
        """exchange() once the cart is read: all outputs (cart_vals) or the lean read (lean);
        result: what the override returned for these signals, if it was called already."""
        t = self.t
        signals = None
        if self.need.any:
            signals = self.need.read(self, lean if cart_vals is None else cart_vals, cart_vals is not None)
        due = signals is not None or t >= self.need.due - TIME_EPS
        events = self.schedule.update(t, signals) if due else []
        self._override = {}
        if self.override is not None:
            if result is CALL:
                result = self.override(t, signals)
            for key, value in (result or {}).items():
                role, _, name = key.rpartition(".")
                self._override.setdefault(role or "cart", {})[name] = value
        if events:
            self._plan()
            if cart_vals is None:
                cart_vals = self._stretch.read(True)
        if cart_vals is not None:
            self._connect([cart_vals[link[-1]] for link in self._links], full=True)
        else:
            self._connect([lean[k] for k in self.need.w_lean], full=False)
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
            cart_vals = self._stretch.read(True)
            if self._gs:  # (Jacobi read all five at the exchange, before the new input)
                self._stretch.read_motors()
            row = self._row(cart_vals)
        except FMUCallError:
            row = [math.nan] * len(self.columns())
        del self.log[mark:]
        return row

    @property
    def recorded(self) -> bool:
        """Whether the last exchange recorded (``row`` is its values)."""
        return self._recorded

    # -- the plain stretches (stretch.Stretch: the program of a step, run by C or Python) --------
    def can_stream(self) -> bool:
        """Whether stream() may run from here (``Stretch.can_run``)."""
        return self._stretch.can_run()

    def stream(self, k: int, every: int, t_end: float, rows: Rows, bar=None) -> tuple[int, list | None, int]:
        """Exchanges and steps of run() from grid point k (self.t == k * h; can_stream()), recording
        the exchanges at k % every == 0 into rows, while nothing but the connections happens.

        Stops before an exchange the caller must do (the stop time, a time entry due, a step
        shortened by the schedule or the stop time): returns (k, None, steps done); or after the
        read of one where a waiting condition holds or the override returns values: that exchange
        is done here as exchange() does it, and its events are returned in place of None. A failed
        step ends the table with the row of the step's start, as run() does, and raises. The same
        calls in the same order with the same values as exchange() and do_step().
        """
        return self._stretch.run(k, every, t_end, rows, bar)

    def do_step(self, h: float) -> None:
        """Every FMU from self.t by h (s): the step ops of the programs (``Stretch.do_step``)."""
        t = self.t
        self._stretch.do_step(t, h)
        self.t = t + h
        self.steps += 1

    def columns(self) -> list[str]:
        return recorder.columns(self.cart_outputs, self.sc.drives())

    def units(self) -> dict[str, str]:
        return recorder.units(self.cart, self.motors)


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
    "none" nothing, "json" one JSON object per line on stderr (``railcart.cosim.engine.watch``).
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
    h = step_of(step, scenario)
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

    rec = Recorder(["time"])
    status, message = "ok", ""
    master = None
    bar = None
    loop_start, loop = None, (0.0, 0.0)
    try:
        n_total = int(math.ceil(t_end / h - 1e-9))
        bar = watch(progress, timeout, n_total, t_end, h, scenario.name, started, PROGRESS_STEPS,
                    PROGRESS_EVERY)
        master = Master(scenario, fmus, h, alg, override, instances, stream, fmi_logging, fmi_log)
        rec = Recorder(master.columns(), every, n_total // every + 2 + len(scenario.schedule))
        if bar is not None:
            bar.rows = rec.rows
        master.initialize(t_end)
        loop_start = _time.perf_counter(), _time.process_time()
        if bar is not None:
            bar.start()
            bar.check()
        k = 0  # index of the last grid point passed
        while True:
            events = None
            if master.t == k * h and master.can_stream():  # the plain stretch from here in one loop
                k, events, _ = master.stream(k, every, t_end, rec.rows, bar)
            done = master.t >= t_end - TIME_EPS
            wanted = rec.wanted(k, abs(master.t - k * h) <= TIME_EPS, done)
            if events is None:  # (else the stream did this exchange)
                events = master.exchange(record=wanted)  # records at events too
            if wanted or events:
                rec.add(master.row)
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
                    rec.add(master.last_row())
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
    table, wanted = rec.table(scenario.outputs)
    res = Result(table, scenario.name, alg, h, status, message, events, log,
                 {c: units.get(c, "") for c in wanted}, t_end, _time.perf_counter() - started, n_steps, notes,
                 loop)
    if output is not None:
        res.to_csv(output)
        if not res.ok:
            res.notes.append(f"partial result ({len(res)} rows to t = {res.t_end:.6g} s) written to {output}")
    return res.raise_for_status() if check else res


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
