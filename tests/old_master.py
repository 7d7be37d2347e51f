"""The master before the lean one (commit 9659a20), kept as it was: the oracle of
tests/test_master_lean.py (every output read at every exchange through fmpy's per-call wrappers,
every exchange made into a row). Not a test; imported by the tests.
"""

from __future__ import annotations

import time as _time

import numpy as np

from railcart.cosim.engine.fmus import FMUCallError, Instance, fmu_paths
from railcart.cosim.results.result import LogRecord
from railcart.cosim.scenarios.scenario import normalize_algorithm
from railcart.cosim.scenarios.schedule import TIME_EPS, Schedule
from railcart.system import CART_INPUTS, DEFAULT_STEP, DRIVES, MOTOR_INPUTS, MOTOR_OUTPUTS, SHAFT


# FMI calls through fmpy's FMU2Slave methods
def _old_call(inst: Instance, function: str, fn, time=None):
    from fmpy.fmi1 import FMICallException

    mark = len(inst.log)
    try:
        return fn()
    except FMICallException as exc:
        raise FMUCallError(inst.name, exc.function, exc.status, inst.log[mark:], time) from None
    except Exception as exc:
        raise FMUCallError(inst.name, function, 4, inst.log[mark:] or
                           [LogRecord(inst.name, 4, "", str(exc))], time) from None


def _old_set(inst: Instance, values: dict) -> None:
    by_type: dict[str, tuple[list, list]] = {}
    for name, value in values.items():
        vrs, vals = by_type.setdefault(inst.types[name], ([], []))
        vrs.append(inst.vr[name])
        vals.append(value)
    f = inst.fmu
    for typ, (vrs, vals) in by_type.items():
        if typ == "Real":
            _old_call(inst, "fmi2SetReal", lambda v=vrs, x=vals: f.setReal(v, [float(a) for a in x]))
        elif typ in ("Integer", "Enumeration"):
            _old_call(inst, "fmi2SetInteger", lambda v=vrs, x=vals: f.setInteger(v, [int(a) for a in x]))
        elif typ == "Boolean":
            _old_call(inst, "fmi2SetBoolean", lambda v=vrs, x=vals: f.setBoolean(v, [bool(a) for a in x]))
        else:
            _old_call(inst, "fmi2SetString", lambda v=vrs, x=vals: f.setString(v, [str(a) for a in x]))


def _old_real_setter(inst: Instance, names):
    from fmpy.fmi1 import FMICallException

    vrs = [inst.vr[n] for n in names]
    set_real = inst.fmu.setReal

    def put(values) -> None:
        mark = len(inst.log)
        try:
            set_real(vrs, values)
        except FMICallException as exc:
            raise FMUCallError(inst.name, exc.function, exc.status, inst.log[mark:]) from None
    return put


def _old_getter(inst: Instance, names):
    from fmpy.fmi1 import FMICallException

    groups = {}
    for k, n in enumerate(names):
        groups.setdefault(inst.types[n], ([], []))
        groups[inst.types[n]][0].append(k)
        groups[inst.types[n]][1].append(inst.vr[n])
    funcs = {"Real": inst.fmu.getReal, "Integer": inst.fmu.getInteger,
             "Enumeration": inst.fmu.getInteger, "Boolean": inst.fmu.getBoolean}
    plan = [(idx, vrs, funcs[typ]) for typ, (idx, vrs) in groups.items()]
    out = [0.0] * len(names)

    def get():
        for idx, vrs, fn in plan:
            mark = len(inst.log)
            try:
                vals = fn(vrs)
            except FMICallException as exc:
                raise FMUCallError(inst.name, exc.function, exc.status, inst.log[mark:]) from None
            for k, x in zip(idx, vals):
                out[k] = float(x)
        return list(out)
    return get


def _old_stepper(inst: Instance):
    from fmpy.fmi1 import FMICallException

    do_step = inst.fmu.doStep

    def step(t: float, h: float) -> None:
        mark = len(inst.log)
        try:
            do_step(t, h)
        except FMICallException as exc:
            raise FMUCallError(inst.name, exc.function, exc.status, inst.log[mark:], t) from None
    return step


class OldMaster:
    """The master before the lean one (logic unchanged; helpers above instead of Instance methods)."""

    def __init__(self, scenario, fmus, step, algorithm, override=None):
        self.sc = scenario
        self.h = float(step)
        self.algorithm = algorithm
        self.override = override
        self.log: list[LogRecord] = []
        self.instances: list[Instance] = []
        self.schedule = Schedule(scenario.schedule)
        self.cart = self._open(fmus["RailCart"], "cart")
        self.motors = {role: self._open(fmus["MotorCharacteristic"], role)
                       for role, d in scenario.drives().items() if d.is_motor}
        self.cart_outputs = self.cart.names("output")
        self._get_cart = _old_getter(self.cart, self.cart_outputs)
        self._get_motor = {role: _old_getter(m, list(MOTOR_OUTPUTS)) for role, m in self.motors.items()}
        self.t = 0.0
        self.row: list[float] = []
        self.motor_out = {role: dict.fromkeys(MOTOR_OUTPUTS, 0.0) for role in self.motors}
        self.motor_in: dict[str, dict] = {}
        self.inputs: dict[str, float] = {}
        self._override: dict[str, dict] = {}
        self._set_cart = _old_real_setter(self.cart, list(CART_INPUTS))
        self._set_w = {role: _old_real_setter(m, ["w"]) for role, m in self.motors.items()}
        self._direction_set: dict[str, int] = {}
        self._steppers = [_old_stepper(inst) for inst in (*self.motors.values(), self.cart)]
        drives = scenario.drives()
        self._roles = [role for role in DRIVES if role in drives]
        self._out_names = {role: MOTOR_OUTPUTS if drives[role].is_motor else ("M",) for role in self._roles}

    def _open(self, path, name):
        inst = Instance(path, name, self.log)
        self.instances.append(inst)
        return inst

    def close(self):
        for inst in self.instances:
            inst.close()
        self.instances = []

    def initialize(self, stop_time):
        sc = self.sc
        _old_set(self.cart, {**sc.cart, **sc.initial})
        for role, m in self.motors.items():
            _old_set(m, dict(sc.drives()[role].values))
        for inst in self.instances:
            _old_call(inst, "fmi2SetupExperiment", lambda i=inst: i.fmu.setupExperiment(
                tolerance=sc.tolerance, startTime=0.0, stopTime=stop_time), 0.0)
            _old_call(inst, "fmi2EnterInitializationMode", inst.fmu.enterInitializationMode, 0.0)
        self.schedule.update(0.0, None)
        start = {f"dq[{i}]": sc.initial.get(f"dq[{i}]", 0.0) for i in (1, 5)}
        self._connect(start, initial=True)
        for inst in self.instances:
            _old_call(inst, "fmi2ExitInitializationMode", inst.fmu.exitInitializationMode, 0.0)

    def _connect(self, cart_out, initial=False):
        s = self.schedule.settings
        gs = self.algorithm == "gauss-seidel" or initial
        inputs = {"M1": 0.0, "M2": 0.0, "M1st": float(s.travel_brake), "M2st": float(s.hoist_brake)}
        motor_in = {}
        for role in DRIVES:
            d = self.sc.drives().get(role)
            if d is None:
                continue
            w_name, M_name = SHAFT[role]
            direction = int(getattr(s, role))
            motor_in[role] = {"w": float(cart_out[w_name]), "direction": direction}
            if d.is_motor:
                m = self.motors[role]
                if not gs:
                    self.motor_out[role] = dict(zip(MOTOR_OUTPUTS, self._get_motor[role]()))
                extra = self._override.get(role)
                if extra:
                    _old_set(m, {**motor_in[role], **extra})
                    motor_in[role].update(extra)
                    self._direction_set.pop(role, None)
                else:
                    if self._direction_set.get(role) != direction:
                        _old_set(m, {"direction": direction})
                        self._direction_set[role] = direction
                    self._set_w[role]([motor_in[role]["w"]])
                if gs:
                    self.motor_out[role] = dict(zip(MOTOR_OUTPUTS, self._get_motor[role]()))
                inputs[M_name] = self.motor_out[role]["M"]
            else:
                inputs[M_name] = d.torque_at(motor_in[role]["w"], direction)
                self.motor_out[role] = {"M": inputs[M_name]}
        extra = self._override.get("cart")
        if extra:
            inputs.update(extra)
            _old_set(self.cart, inputs)
        else:
            self._set_cart([inputs[n] for n in CART_INPUTS])
        self.inputs = inputs
        self.motor_in = motor_in
        return inputs

    def exchange(self):
        cart_vals = self._get_cart()
        cart_out = dict(zip(self.cart_outputs, cart_vals))
        signals = None
        if self.override is not None or self.schedule.waits_on_condition():
            signals = {"time": self.t, **cart_out}
            for role, out in self.motor_out.items():
                signals.update({f"{role}.{k}": v for k, v in out.items()})
            for role, ins in self.motor_in.items():
                signals.update({f"{role}.{k}": v for k, v in ins.items()})
            signals.update(self.inputs)
        events = self.schedule.update(self.t, signals)
        self._override = {}
        if self.override is not None:
            for key, value in (self.override(self.t, signals) or {}).items():
                role, _, name = key.rpartition(".")
                self._override.setdefault(role or "cart", {})[name] = value
        self._connect(cart_out)
        row = [self.t, *cart_vals, *[self.inputs[n] for n in CART_INPUTS]]
        for role in self._roles:
            ins, out = self.motor_in[role], self.motor_out[role]
            row += [ins[n] for n in MOTOR_INPUTS]
            row += [out[n] for n in self._out_names[role]]
        self.row = row
        return events

    def do_step(self, h):
        t = self.t
        for step in self._steppers:
            step(t, h)
        self.t = t + h

    def columns(self):
        cols = ["time", *self.cart_outputs, *CART_INPUTS]
        for role in DRIVES:
            d = self.sc.drives().get(role)
            if d is None:
                continue
            cols += [f"{role}.{n}" for n in MOTOR_INPUTS]
            cols += [f"{role}.{n}" for n in (MOTOR_OUTPUTS if d.is_motor else ("M",))]
        return cols


def old_run(scenario, step=None, algorithm=None, stop_time=None, fmu_dir=None, override=None) -> dict:
    """The old run()'s loop (no check_step, no progress bar, no CSV): what it records."""
    h = float(step if step is not None else scenario.step or DEFAULT_STEP)
    alg = normalize_algorithm(algorithm or scenario.algorithm)
    t_end = float(stop_time if stop_time is not None else scenario.stop_time)
    fmus = fmu_paths(fmu_dir, build=False)
    interval = scenario.output_interval
    every = max(1, int(round(interval / h))) if interval else 1
    rows, cols = [], ["time"]
    status, message, n_steps = "ok", "", 0
    master = None
    started = _time.perf_counter()
    try:
        master = OldMaster(scenario, fmus, h, alg, override)
        cols = master.columns()

        def record(row):
            rows.append(np.array(row, float) if len(row) == len(cols) else np.full(len(cols), np.nan))

        master.initialize(t_end)
        k = 0
        last_recorded = -1.0
        while True:
            events = master.exchange()
            on_grid = abs(master.t - k * h) <= TIME_EPS
            done = master.t >= t_end - TIME_EPS
            if (on_grid and k % every == 0) or events or done:
                record(master.row)
                last_recorded = master.t
            if done:
                break
            t_next = min((k + 1) * h, t_end)
            nt = master.schedule.next_time(master.t)
            if nt is not None and nt < t_next - TIME_EPS:
                t_next = nt
            try:
                master.do_step(t_next - master.t)
            except FMUCallError:
                if last_recorded != master.t:
                    record(master.row)
                raise
            n_steps += 1
            if abs(t_next - (k + 1) * h) <= TIME_EPS:
                k += 1
                master.t = k * h
    except FMUCallError as exc:
        status, message = "failed", str(exc)
    finally:
        log = list(master.log) if master else []
        events = list(master.schedule.events) if master else []
        if master is not None:
            master.close()
    wanted = ["time", *scenario.outputs] if scenario.outputs else cols
    data = np.vstack(rows) if rows else np.empty((0, len(cols)))
    return {"names": tuple(c for c in wanted if c in cols),
            "data": {c: data[:, cols.index(c)] for c in wanted if c in cols},
            "events": events, "status": status, "message": message, "steps": n_steps, "log": log,
            "elapsed": _time.perf_counter() - started}
