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
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from . import stability
from .fmus import FMUCallError, Instance, LogRecord, ensure
from .result import Result, table_from_columns
from .scenario import CART_INPUTS, DRIVES, MOTOR_INPUTS, MOTOR_OUTPUTS, Scenario, normalize_algorithm
from .schedule import TIME_EPS, Schedule

DEFAULT_STEP = 1e-3  # s, see the module docstring
PROGRESS_STEPS = 2000  # show a progress bar from this many communication steps on
SHAFT = {"travel": ("dq[1]", "M1"), "hoist": ("dq[5]", "M2")}

#: called at every communication point with (t, signals); may return input values to override,
#: e.g. {"M1": nan} or {"travel.w": 0.0}, set after the master's own (for tests and disturbances)
Override = Callable[[float, dict], "dict | None"]


class Master:
    """One run of a scenario; use ``run()`` unless you need the steps yourself."""

    def __init__(self, scenario: Scenario, fmus: dict[str, Path], step: float, algorithm: str,
                 override: Override | None = None):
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
        self._get_cart = self.cart.getter(self.cart_outputs)
        self._get_motor = {role: m.getter(list(MOTOR_OUTPUTS)) for role, m in self.motors.items()}
        self.t = 0.0
        #: the values of columns() at the last exchange (what run() records)
        self.row: list[float] = []
        self.motor_out = {role: dict.fromkeys(MOTOR_OUTPUTS, 0.0) for role in self.motors}
        self.motor_in: dict[str, dict] = {}
        self.inputs: dict[str, float] = {}
        self._override: dict[str, dict] = {}  # by instance: name -> value, for this exchange
        # hot path: one fmi2SetReal per instance and exchange; direction set only when it changes
        self._set_cart = self.cart.real_setter(list(CART_INPUTS))
        self._set_w = {role: m.real_setter(["w"]) for role, m in self.motors.items()}
        self._direction_set: dict[str, int] = {}
        self._steppers = [inst.stepper() for inst in (*self.motors.values(), self.cart)]
        drives = scenario.drives()
        self._roles = [role for role in DRIVES if role in drives]  # in the order of columns()
        self._out_names = {role: MOTOR_OUTPUTS if drives[role].is_motor else ("M",) for role in self._roles}

    def _open(self, path: Path, name: str) -> Instance:
        inst = Instance(path, name, self.log)
        self.instances.append(inst)
        return inst

    def close(self) -> None:
        for inst in self.instances:
            inst.close()
        self.instances = []

    # -- initialization --------------------------------------------------------------------
    def initialize(self, stop_time: float) -> None:
        sc = self.sc
        self.cart.set({**sc.cart, **sc.initial})
        for role, m in self.motors.items():
            m.set(dict(sc.drives()[role].values))
        for inst in self.instances:
            inst.call("fmi2SetupExperiment", lambda i=inst: i.fmu.setupExperiment(
                tolerance=sc.tolerance, startTime=0.0, stopTime=stop_time), 0.0)
            inst.call("fmi2EnterInitializationMode", inst.fmu.enterInitializationMode, 0.0)
        self.schedule.update(0.0, None)  # time entries at 0 set the initial inputs
        start = {f"dq[{i}]": sc.initial.get(f"dq[{i}]", 0.0) for i in (1, 5)}
        self._connect(start, initial=True)
        for inst in self.instances:
            inst.call("fmi2ExitInitializationMode", inst.fmu.exitInitializationMode, 0.0)

    # -- one communication point -----------------------------------------------------------
    def _connect(self, cart_out: dict, initial: bool = False) -> dict[str, float]:
        """Set motor and cart inputs from the cart outputs and the schedule; returns the inputs set."""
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
                if not gs:  # Jacobi: the torque the motor computed from the previous exchange
                    self.motor_out[role] = dict(zip(MOTOR_OUTPUTS, self._get_motor[role]()))
                extra = self._override.get(role)
                if extra:
                    m.set({**motor_in[role], **extra})
                    motor_in[role].update(extra)
                    self._direction_set.pop(role, None)  # set again at the next exchange
                else:
                    if self._direction_set.get(role) != direction:
                        m.set({"direction": direction})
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
            self.cart.set(inputs)
        else:
            self._set_cart([inputs[n] for n in CART_INPUTS])
        self.inputs = inputs
        self.motor_in = motor_in
        return inputs

    def exchange(self) -> list:
        """Read the cart at self.t, fire the schedule, connect; returns the events fired."""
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

    @property
    def signals(self) -> dict[str, float]:
        """The last exchange's values by column name."""
        return dict(zip(self.columns(), self.row))

    def do_step(self, h: float) -> None:
        t = self.t
        for step in self._steppers:  # motors, then the cart; the motors are stateless: the order
            step(t, h)               # only matters through what _connect read before
        self.t = t + h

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
        progress: bool | None = None, override: Override | None = None, build: bool = True) -> Result:
    """Run a scenario through the FMUs; returns the Result (also written as CSV to ``output``).

    step, algorithm, stop_time: override the scenario's. A failing FMU call ends the run
    with ``status == "failed"``, the FMU's message in ``message`` and the rows up to the
    last completed communication point (``raise_for_status()`` raises instead).
    progress: None shows a bar on long runs when stderr is a terminal.
    """
    h = float(step if step is not None else scenario.step or DEFAULT_STEP)
    alg = normalize_algorithm(algorithm or scenario.algorithm)
    t_end = float(stop_time if stop_time is not None else scenario.stop_time)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"step = {h!r} s must be positive")
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"stop_time = {t_end!r} s must be positive")
    fmus = fmu_paths(fmu_dir, build)
    interval = scenario.output_interval
    every = max(1, int(round(interval / h))) if interval else 1
    notes = check_step(scenario, h, alg)

    started = _time.perf_counter()
    rows: list[np.ndarray] = []  # one float array per recorded point, in the order of cols
    cols: list[str] = ["time"]
    status, message = "ok", ""
    master = None
    bar = None
    n_steps = 0
    try:
        master = Master(scenario, fmus, h, alg, override)
        cols = master.columns()

        def record(row: list[float]) -> None:
            rows.append(np.array(row, float) if len(row) == len(cols) else np.full(len(cols), np.nan))

        master.initialize(t_end)
        n_total = int(math.ceil(t_end / h - 1e-9))
        bar = _progress_bar(progress, n_total, t_end, scenario.name)
        k = 0  # index of the last grid point passed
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
                master.t = k * h  # no drift of the grid
            if bar is not None:
                bar.update(min(master.t, t_end) - bar.n)
    except FMUCallError as exc:
        status, message = "failed", str(exc)
    except KeyboardInterrupt:
        status, message = "interrupted", f"interrupted by the user at t = {master.t if master else 0:.6g} s"
    finally:
        if bar is not None:
            bar.close()
        units = master.units() if master else {}
        log = list(master.log) if master else []
        events = list(master.schedule.events) if master else []
        if master is not None:
            master.close()
    wanted = ["time", *scenario.outputs] if scenario.outputs else cols
    data = np.vstack(rows) if rows else np.empty((0, len(cols)))
    table = table_from_columns({c: data[:, cols.index(c)] for c in wanted if c in cols})
    res = Result(table, scenario.name, alg, h, status, message, events, log,
                 {c: units.get(c, "") for c in wanted}, t_end, _time.perf_counter() - started, n_steps, notes)
    if output is not None:
        res.to_csv(output)
        if not res.ok:
            res.notes.append(f"partial result ({len(res)} rows to t = {res.t_end:.6g} s) written to {output}")
    return res


def fmu_paths(fmu_dir: str | Path | None = None, build: bool = True) -> dict[str, Path]:
    """The FMUs in fmu_dir (default build/ of the checkout); built there when missing and build."""
    from .fmus import MODELS, default_dir

    if build:
        return ensure(Path(fmu_dir) if fmu_dir else None, log=lambda *a: None, stale_ok=True)
    folder = Path(fmu_dir) if fmu_dir else default_dir()
    return {m: folder / f"{m}.fmu" for m in MODELS}


def check_step(scenario: Scenario, h: float, algorithm: str) -> list[str]:
    """Notes when h is at or above the stability limit of the scenario's motors."""
    drives = scenario.drives()
    travel = drives["travel"].physics() if "travel" in drives else None
    hoist = drives["hoist"].physics() if "hoist" in drives else None
    if travel is None and hoist is None:
        return []
    directions = {e.action.hoist for e in scenario.schedule if e.action.hoist}
    lim = min(stability.limit(scenario.cart_values(), travel, hoist, d).for_algorithm(algorithm)
              for d in (directions or {1}))
    if h >= lim:
        return [f"step {h * 1e3:g} ms is above the stability limit {lim * 1e3:.3g} ms of the explicit "
                f"motor coupling ({algorithm}) for this scenario's motors: expect growing oscillations"]
    return []


def _progress_bar(progress: bool | None, n_total: int, t_end: float, name: str):
    if progress is False or (progress is None and n_total < PROGRESS_STEPS):
        return None
    from tqdm import tqdm

    return tqdm(total=t_end, desc=name, unit="s", unit_scale=False,
                disable=None if progress is None else False,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s simulated "
                           "[{elapsed}<{remaining}]")
