"""Scenarios as data: a TOML file read into a ``Scenario`` (format: examples/scenarios/README.md;
the file and its keys read by ``railcart.cosim.scenarios.tomlfile``).

Every problem raises ``ScenarioError`` naming the file, the key and the value; a value the
FMUs would refuse is refused here, before any FMU is loaded (the ranges are those of
``railcart.physics.parameters`` and ``railcart.physics.motor``). The name of a scenario
names its output files, so it must be a plain file name (``name_problem``).
Times in s, torques in N·m reduced to the driven shaft, as in the FMUs; a value may be a string
with a unit (``m2 = "10 t"``), converted to the key's unit (``unit_of``, ``railcart.quantity``).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from railcart import quantity
from railcart.cosim.scenarios.tomlfile import Reader, find_toml, read_toml, show, toml_table
from railcart.physics import cart as cart_model
from railcart.physics import motor, shaping
from railcart.physics import parameters as par
from railcart.system import CART_INPUTS, DRIVES, MOTOR_INPUTS, MOTOR_OUTPUTS

ALGORITHMS = ("gauss-seidel", "jacobi")
_ALGORITHM_ALIASES = {"gauss-seidel": "gauss-seidel", "gauss_seidel": "gauss-seidel", "gs": "gauss-seidel",
                      "seidel": "gauss-seidel", "jacobi": "jacobi"}

#: RailCart.fmu parameters that are not physics parameters: name -> (type, description)
CART_SETTINGS = {
    "small_angle": (bool, "the paper's small-angle model"),
    "solver": (int, "integrator inside doStep (see `fmpy info build/RailCart.fmu`)"),
    "rk4_dt": (float, "internal step of the RK4 solver (s)"),
    "default_tolerance": (float, "relative tolerance when the scenario gives none"),
}
#: [cart] keys the scenario layer turns into RailCart.fmu parameters (not FMU variables)
SCENARIO_CART = {par.W_SPECIFIC.name: par.W_SPECIFIC}
CART_OUTPUTS = tuple([f"q[{i}]" for i in range(1, 7)] + [f"dq[{i}]" for i in range(1, 7)]
                     + [name for name, _, _ in cart_model.OUTPUTS])
CART_START = tuple([f"q[{i}]" for i in range(1, 7)] + [f"dq[{i}]" for i in range(1, 7)])
#: every name a condition or the ``outputs`` list may use
SIGNALS = ("time", *CART_OUTPUTS, *CART_INPUTS,
           *[f"{d}.{n}" for d in DRIVES for n in (*MOTOR_INPUTS, *MOTOR_OUTPUTS)])

#: words for the motor contactor states (+1 forward / lifting, -1 reverse / lowering, 0 off)
DIRECTION_WORDS = {
    "travel": {"forward": 1, "on": 1, "reverse": -1, "off": 0},
    "hoist": {"lift": 1, "up": 1, "on": 1, "lower": -1, "down": -1, "off": 0},
}
CONTROL_WORDS = {"contactor": motor.CONTACTOR, "converter": motor.CONVERTER, "vf": motor.VF}
CHARACTERISTIC_WORDS = {"linear": motor.LINEAR, "kloss": motor.KLOSS,
                        "kloss_nameplate": motor.KLOSS_NAMEPLATE, "table": motor.TABLE}
_OPS = {"<=": lambda a, b: a <= b, ">=": lambda a, b: a >= b, "<": lambda a, b: a < b,
        ">": lambda a, b: a > b}
_CONDITION = re.compile(r"^\s*([A-Za-z_][\w.\[\]]*)\s*(<=|>=|<|>)\s*(\S.*?)\s*$")


class ScenarioError(ValueError):
    """A scenario file or value that cannot be used; the message names file, key and value."""


# ---- limits of a run --------------------------------------------------------------------
MIN_STEP = 1e-6  # s: smallest communication step (1000 x the master's time tolerance TIME_EPS)
MAX_ROWS = 1_000_000  # recorded rows of one run (about 1 GB in memory at the end of a run, as much CSV)
MAX_STEPS = 1_000_000_000  # communication steps of one run (hours to days of computing)
MAX_NAME = 100  # characters of a scenario name (it names files: cosim_error_<name>.png)


def grid_problem(step: float, stop_time: float, output_interval: float | None = None) -> str | None:
    """What makes the time grid unusable (step below MIN_STEP, more than MAX_STEPS steps or
    MAX_ROWS recorded rows), None if it is fine. Times in s; output_interval None: every step."""
    for what, x in (("communication step", step), ("stop_time", stop_time)):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not (math.isfinite(x) and x > 0):
            return f"{what} {x!r} s must be a positive number"
    if step < MIN_STEP:
        return f"communication step {step!r} s is below the smallest, MIN_STEP = {MIN_STEP:g} s"
    steps = stop_time / step
    if steps > MAX_STEPS:
        return (f"stop_time {stop_time:g} s with the step {step:g} s is {steps:.3g} communication steps, "
                f"more than MAX_STEPS = {MAX_STEPS:.0e}")
    if output_interval is not None and output_interval >= step:
        return _rows_problem(stop_time, output_interval, "output interval")
    return _rows_problem(stop_time, step, "step (a row at every step)")


def _rows_problem(stop_time: float, every: float, what: str) -> str | None:
    if not (math.isfinite(every) and every > 0):
        return f"{what} {every!r} s must be a positive number"
    rows = stop_time / every + 1
    if rows > MAX_ROWS:
        return (f"stop_time {stop_time:g} s with the {what} {every:g} s gives {rows:.3g} rows, more than "
                f"MAX_ROWS = {MAX_ROWS:,}; record less often (simulation.output_interval) or stop earlier")
    return None


def check_grid(step: float, stop_time: float, output_interval: float | None = None) -> None:
    """Raise ScenarioError naming the limit when ``grid_problem`` finds one (times in s)."""
    problem = grid_problem(step, stop_time, output_interval)
    if problem:
        raise ScenarioError(problem)


def name_problem(name: Any) -> str | None:
    """Why ``name`` cannot name a scenario's output files (None if it can).

    Refused, not changed: path separators (/ \\ :), a leading '.' (also '.' and '..'),
    control and format characters, more than MAX_NAME characters, an empty name.
    """
    if not isinstance(name, str) or not name.strip():
        return "must be a non-empty string"
    for sep in ("/", "\\", ":"):
        if sep in name:
            return (f"contains the path separator {sep!r}; the name names the output files "
                    "(out/<name>.csv), so it must be a plain file name")
    if name.startswith("."):
        return "starts with '.'; the name names the output files (out/<name>.csv)"
    bad = _control(name)
    if bad:
        return f"contains the control character {bad}"
    if len(name) > MAX_NAME:
        return f"is {len(name)} characters long, more than MAX_NAME = {MAX_NAME}"
    return None


def _control(text: str, allowed: str = "") -> str | None:
    """The first control or format character of text (as U+XXXX) not in allowed, else None."""
    for ch in text:
        if ch not in allowed and unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Zl", "Zp"):
            return f"U+{ord(ch):04X}"
    return None


def output_file(folder: str | Path, name: str, suffix: str, prefix: str = "") -> Path:
    """folder / (prefix + name + suffix): a file directly inside folder, else ScenarioError."""
    problem = name_problem(name)
    if problem:
        raise ScenarioError(f"scenario name {show(name)} {problem}")
    folder = Path(folder)
    path = folder / f"{prefix}{name}{suffix}"
    if path.parent != folder or path.name in (".", ".."):  # cannot happen after name_problem
        raise ScenarioError(f"scenario name {show(name)}: {path} is not inside {folder}")
    return path


# ---- the data -------------------------------------------------------------------------
@dataclass(frozen=True)
class DriveSetting:
    """A drive of the cart: a MotorCharacteristic.fmu (``values``) or a constant torque (N·m)."""

    role: str  # travel or hoist
    preset: str | None = None
    values: dict | None = None  # complete motor parameter values for the FMU
    torque: float | None = None  # constant torque source instead of a motor

    @property
    def is_motor(self) -> bool:
        return self.values is not None

    def physics(self) -> motor.Drive | None:
        """The same characteristic in-process (for the monolithic reference); None for a torque."""
        return motor.drive(self.values) if self.is_motor else None

    @property
    def is_converter(self) -> bool:
        return self.is_motor and int(self.values.get("control", motor.CONTACTOR)) == motor.CONVERTER

    def coupling(self) -> motor.Drive | None:
        """What the stability limits of the explicit coupling see: the characteristic, or for a
        converter its feedthrough dM_motor/dw_m = -K_p as the line M_start (1 - n/n_n) with
        M_start = K_p n_n pi/30 (the integrator and the torque limit left out)."""
        if not self.is_converter:
            return self.physics()
        v = self.values
        line = motor.Linear(float(v["K_p"]) * float(v["n_n"]) * motor.RPM, float(v["n_n"]))
        return motor.Drive(line, float(v["i"]), float(v["eta"]))

    def torque_at(self, w: float, direction: int) -> float:
        """Torque at the driven shaft (N·m) at shaft speed w (rad/s)."""
        if direction == 0:
            return 0.0
        if self.is_motor:
            return float(motor.drive(self.values).evaluate(w, direction).M)
        return direction * float(self.torque)

    def describe(self) -> str:
        if not self.is_motor:
            return f"constant torque {self.torque:g} N.m"
        name = self.preset or "motor"
        if self.is_converter:
            v = self.values
            return (f"{name}: {motor.CONTROLS[motor.CONVERTER]}: ramp_time {v['ramp_time']:g} s, M_max "
                    f"{v['M_max']:g} N.m, shaper {motor.SHAPER_NAMES[int(v['shaper'])]} (omega "
                    f"{v['shaper_omega']:.4g} rad/s)")
        if int(self.values["control"]) == motor.VF:
            v = self.values
            d = self.physics()
            return (f"{name}: open-loop V/f converter: frequency ramp {v['ramp_time']:g} s to n_s = "
                    f"{d.characteristic.n_s:g} rpm, Kloss curve shifted with it (breakdown M_k = "
                    f"{d.characteristic.M_k:.4g} N.m, shaft {d.i * d.eta * d.characteristic.M_k:.4g} N.m), "
                    f"shaper {motor.SHAPER_NAMES[int(v['shaper'])]} (omega {v['shaper_omega']:.4g} rad/s)")
        d = self.physics()
        return f"{name}: {motor.CHARACTERISTICS[int(self.values['characteristic'])]}; {motor.summary(d)}"


@dataclass(frozen=True)
class Condition:
    """``signal op value``, e.g. ``q[4] >= 10``, on the outputs at a communication point."""

    signal: str
    op: str
    value: float

    def holds(self, values: dict[str, float]) -> bool:
        return bool(_OPS[self.op](values[self.signal], self.value))

    def __str__(self) -> str:
        return f"{self.signal} {self.op} {self.value:g}"


@dataclass(frozen=True)
class Action:
    """What an entry of the schedule switches; None leaves a setting as it is."""

    travel: int | None = None  # direction of the travel motor
    hoist: int | None = None  # direction of the hoist motor
    travel_brake: float | None = None  # M1st (N·m at the slow-speed shaft)
    hoist_brake: float | None = None  # M2st (N·m at the drum)

    def __str__(self) -> str:
        parts = []
        for name in ("travel", "hoist"):
            d = getattr(self, name)
            if d is not None:
                words = {v: k for k, v in reversed(list(DIRECTION_WORDS[name].items()))}
                parts.append(f"{name} {words[d]}")
        for name, sym in (("travel_brake", "M1st"), ("hoist_brake", "M2st")):
            v = getattr(self, name)
            if v is not None:
                parts.append(f"{sym} = {v:g} N.m")
        return ", ".join(parts)


@dataclass(frozen=True)
class Entry:
    """One entry of the schedule; it fires once, at a time or when a condition holds."""

    name: str
    action: Action
    at: float | None = None  # s
    when: Condition | None = None
    after: str | None = None  # armed only once the entry of that name has fired

    def trigger(self) -> str:
        text = f"t = {self.at:g} s" if self.at is not None else str(self.when)
        return text + (f" (after '{self.after}')" if self.after else "")


@dataclass(frozen=True)
class Scenario:
    """Everything one co-simulation run needs besides the FMUs."""

    name: str
    stop_time: float
    schedule: tuple[Entry, ...]
    travel: DriveSetting | None = None
    hoist: DriveSetting | None = None
    cart: dict = field(default_factory=dict)  # RailCart.fmu parameter overrides
    initial: dict = field(default_factory=dict)  # start values q[i], dq[i]
    step: float | None = None  # communication step (s); None: railcart.system.DEFAULT_STEP
    algorithm: str = "gauss-seidel"
    tolerance: float | None = None  # relative tolerance passed to fmi2SetupExperiment
    output_interval: float | None = None  # s; None: every communication point
    outputs: tuple[str, ...] | None = None  # recorded columns; None: all
    description: str = ""
    path: Path | None = None

    def replace(self, **changes) -> Scenario:
        """A copy with fields changed, validated exactly as a file is (``checked``): a bad key or
        value raises ScenarioError naming it, e.g. ``replace(cart={"m2": -1})``."""
        return checked(dataclasses.replace(self, **changes))

    def drives(self) -> dict[str, DriveSetting]:
        return {d.role: d for d in (self.travel, self.hoist) if d is not None}

    def cart_values(self) -> dict[str, float]:
        """Physics parameters of the cart: defaults with the scenario's overrides, W derived from
        W_specific and the masses unless given (``parameters.travel_resistance``)."""
        values = {**par.DEFAULTS, **{k: float(v) for k, v in self.cart.items() if k in par.DEFAULTS}}
        values["W"] = par.travel_resistance(self.cart)
        return values

    def fmu_parameters(self) -> dict:
        """What the master sets on RailCart.fmu: the [cart] values without the scenario-level
        ones (W_specific), and W (given, else derived from W_specific and the masses)."""
        out = {k: v for k, v in self.cart.items() if k not in SCENARIO_CART}
        out["W"] = par.travel_resistance(self.cart)
        return out


# ---- reading ----------------------------------------------------------------------------
def find(name_or_path: str | Path) -> Path:
    """A scenario file by path, or by name in the shipped scenarios (``scenario_folder()``)."""
    return find_toml(name_or_path, scenario_folder(), "scenario", "scenarios", ScenarioError)


def scenario_folder() -> Path:
    """examples/scenarios/ of the checkout, else of the installed package (``railcart.paths``)."""
    from railcart import paths

    return paths.scenario_folder()


def load(path: str | Path) -> Scenario:
    """Read and check a scenario file (a path or a shipped scenario's name)."""
    path = find(path)
    return parse(read_toml(path, ScenarioError), path)


def loads(text: str, name: str = "<string>") -> Scenario:
    return parse(toml_table(text, name, ScenarioError), Path(name))


TOP_KEYS = ("name", "description", "simulation", "cart", "initial", "motors", "schedule")
SIMULATION_KEYS = ("stop_time", "step", "algorithm", "tolerance", "output_interval", "outputs")
#: the unit of each numeric simulation setting
SIMULATION_UNITS = {"stop_time": "s", "step": "s", "output_interval": "s", "tolerance": "1"}


def unit_of(section: str, key: str) -> str | None:
    """The declared unit of a numeric key of a scenario file (``cart``, ``m2`` -> ``kg``; ``motors``,
    ``n_0`` -> ``rpm``; ``schedule``, ``travel_brake`` -> ``N.m``), None for a key that is not a number
    in a unit (a preset, a direction, a condition, a switch): a text with a unit is converted to it."""
    if section == "cart":
        p = par.BY_NAME.get(key) or SCENARIO_CART.get(key)
        return p.unit if p is not None else None
    if section == "initial":
        return par.START_BOUNDS[key][2] if key in par.START_BOUNDS else None
    if section == "simulation":
        return SIMULATION_UNITS.get(key)
    if section == "motors":
        p = motor.REAL_BY_NAME.get(key)
        return p.unit if p is not None else ("N.m" if key == "torque" else None)
    if section == "schedule":
        return {"at": "s", "travel_brake": "N.m", "hoist_brake": "N.m"}.get(key)
    return None


def parse(data: dict, path: Path) -> Scenario:
    """A Scenario from the parsed TOML (a dict); path names the file in messages."""
    rd = Reader(path, ScenarioError)
    rd.unknown(data, TOP_KEYS, "")
    name = data.get("name", path.stem)
    problem = name_problem(name)
    if problem:
        key = "name" if "name" in data else "name (the file name, as the file gives none)"
        raise rd.fail(key, name, problem)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise rd.fail("description", description, "must be a string")
    bad = _control(description, "\t\n\r")
    if bad:
        raise rd.fail("description", description, f"contains the control character {bad}")

    sim = rd.table(data, "simulation")
    rd.unknown(sim, SIMULATION_KEYS, "simulation.")
    if "stop_time" not in sim:
        raise ScenarioError(f"{rd.file}: simulation.stop_time is missing (the run's end time in s)")
    stop_time = rd.number("simulation.stop_time", sim["stop_time"], positive=True, unit="s")
    step = rd.number("simulation.step", sim["step"], positive=True, unit="s") if "step" in sim else None
    algorithm = _algorithm(rd, sim.get("algorithm", "gauss-seidel"), "simulation.algorithm")
    tolerance = None
    if "tolerance" in sim:
        tolerance = rd.number("simulation.tolerance", sim["tolerance"], positive=True, unit="1")
        if not tolerance < 1:
            raise rd.fail("simulation.tolerance", sim["tolerance"], "must lie in (0, 1)")
    interval = None
    if "output_interval" in sim:
        interval = rd.number("simulation.output_interval", sim["output_interval"], positive=True, unit="s")
    outputs = None
    if "outputs" in sim:
        outs = sim["outputs"]
        if not isinstance(outs, list) or not all(isinstance(o, str) for o in outs):
            raise rd.fail("simulation.outputs", outs, "must be a list of output names")
        if outs != ["*"]:
            for k, o in enumerate(outs):
                if o not in SIGNALS or o == "time":
                    raise rd.fail(f"simulation.outputs[{k}]", o, "unknown output" + _suggest(o))
            outputs = tuple(outs)

    cart = _cart(rd, rd.table(data, "cart"))
    initial = {}
    for key, value in rd.table(data, "initial").items():
        if key not in CART_START:
            raise rd.fail(f"initial.{key}", value, "unknown start value; known: q[1]..q[6], dq[1]..dq[6] "
                                                   "(quote them in TOML: \"q[6]\" = 0.05)")
        initial[key] = rd.number(f'initial."{key}"', value, unit=unit_of("initial", key))
    _check_start(rd, cart, initial)

    motors = rd.table(data, "motors")
    rd.unknown(motors, DRIVES, "motors.")
    drives = {}
    for role in DRIVES:
        if role in motors:
            drives[role] = _drive(rd, role, motors[role])
            if isinstance(motors[role], dict) and "shaper_omega" not in motors[role]:
                drives[role] = _designed(drives[role], cart, initial)

    raw = data.get("schedule", [])
    if not isinstance(raw, list) or not raw or not all(isinstance(e, dict) for e in raw):
        raise rd.fail("schedule", raw, "must be one or more [[schedule]] tables")
    entries = tuple(_entry(rd, k, e) for k, e in enumerate(raw))
    sc = Scenario(name=name, stop_time=stop_time, schedule=entries, travel=drives.get("travel"),
                  hoist=drives.get("hoist"), cart=cart, initial=initial, step=step, algorithm=algorithm,
                  tolerance=tolerance, output_interval=interval, outputs=outputs,
                  description=description.strip(), path=path)
    _check_scenario(sc, rd.file)
    return sc


def checked(sc: Scenario, where: str | None = None) -> Scenario:
    """sc validated exactly as a file is: ``parse(to_data(sc))``; where names it in messages
    (default: its path, else its name). Values come back as a file gives them (numbers as float)."""
    out = parse(to_data(sc), Path(where or str(sc.path or sc.name)))
    keep = {role: dataclasses.replace(getattr(out, role), preset=None) for role, d in sc.drives().items()
            if d.is_motor and d.preset is None}
    return dataclasses.replace(out, path=sc.path, **keep)


def to_data(sc: Scenario) -> dict:
    """The scenario as the data of a TOML file (``parse(to_data(sc), sc.path) == sc``).

    A motor drive is its preset and the values that differ from it; one without a preset
    (made in Python) is written as the first preset of the same parameter names."""
    sim = {"stop_time": sc.stop_time, "algorithm": sc.algorithm}
    for key in ("step", "tolerance", "output_interval"):
        if getattr(sc, key) is not None:
            sim[key] = getattr(sc, key)
    if sc.outputs is not None:
        sim["outputs"] = list(sc.outputs)
    data = {"name": sc.name, "description": sc.description, "simulation": sim,
            "cart": dict(sc.cart), "initial": dict(sc.initial), "motors": {}}
    for role, d in sc.drives().items():
        if not d.is_motor:
            data["motors"][role] = {"torque": d.torque}
            continue
        preset = d.preset or next((n for n, p in motor.PRESETS.items() if set(p.values) == set(d.values)),
                                  next(iter(motor.PRESETS)))
        base = dict(motor.PRESETS[preset].values) if preset in motor.PRESETS else {}
        if int(d.values["control"]) in motor.CONVERTERS:  # the design for the cart's rope: parse redoes it
            base["shaper_omega"] = shaper_design_omega(sc.cart, sc.initial)
        data["motors"][role] = {"preset": preset,
                                **{k: v for k, v in d.values.items() if k not in base or base[k] != v}}
    data["schedule"] = [_entry_data(e) for e in sc.schedule]
    return _plain(data)


def _entry_data(e: Entry) -> dict:
    out: dict[str, Any] = {"name": e.name}
    if e.at is not None:
        out["at"] = e.at
    if e.when is not None:
        out["when"] = f"{e.when.signal} {e.when.op} {float(e.when.value)!r}"
    if e.after is not None:
        out["after"] = e.after
    for key in ("travel", "hoist", "travel_brake", "hoist_brake"):
        if getattr(e.action, key) is not None:
            out[key] = getattr(e.action, key)
    return out


def _plain(value: Any) -> Any:
    """numpy scalars as Python numbers, tuples as lists (as tomllib gives them)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "item") and callable(value.item) and getattr(value, "shape", None) == ():
        return value.item()
    return value


def _suggest(name: str) -> str:
    close = difflib.get_close_matches(name, SIGNALS, n=3)
    return f"; did you mean {' or '.join(close)}?" if close else "; see `fmpy info build/RailCart.fmu`"


def _algorithm(rd: Reader, value: Any, key: str) -> str:
    if not isinstance(value, str) or value.lower() not in _ALGORITHM_ALIASES:
        raise rd.fail(key, value, f"must be one of {', '.join(ALGORITHMS)}")
    return _ALGORITHM_ALIASES[value.lower()]


def normalize_algorithm(value: str) -> str:
    """'gauss-seidel' or 'jacobi' from a name or alias (gs, seidel, gauss_seidel)."""
    return _algorithm(Reader("<argument>", ScenarioError), value, "algorithm")


def _cart(rd: Reader, table: dict) -> dict:
    out = {}
    allowed = {*par.BY_NAME, *CART_SETTINGS, *SCENARIO_CART}
    rd.unknown(table, allowed, "cart.")
    for key, value in table.items():
        if key in CART_SETTINGS:
            typ = CART_SETTINGS[key][0]
            if typ is bool:
                if not isinstance(value, bool):
                    raise rd.fail(f"cart.{key}", value, "must be true or false")
            elif typ is int:
                if isinstance(value, bool) or not isinstance(value, int):
                    raise rd.fail(f"cart.{key}", value, "must be an integer")
                problem = par.solver_problem(value)
                if problem:
                    raise rd.fail(f"cart.{key}", value, problem)
            else:
                value = rd.number(f"cart.{key}", value, positive=True, unit=unit_of("cart", key))
            out[key] = value
        else:
            out[key] = rd.number(f"cart.{key}", value, unit=unit_of("cart", key))
            if key in SCENARIO_CART:
                problem = SCENARIO_CART[key].problem(out[key])
                if problem:
                    raise rd.fail(f"cart.{key}", value, problem)
    vals = {**par.DEFAULTS, **{k: v for k, v in out.items() if k in par.BY_NAME}}
    for msg in par.problems(vals):
        culprit = next((k for k in out if re.search(rf"\b{re.escape(k)}\b", msg)), None)
        key = f"cart.{culprit}" if culprit else "cart"
        raise ScenarioError(f"{rd.file}: {key} = {show(out.get(culprit, vals))}: {msg}"
                            if culprit else f"{rd.file}: [cart]: {msg}")
    problem = _resistance_problem(out)
    if problem:
        raise ScenarioError(f"{rd.file}: {problem}")
    return out


def _resistance_problem(cart: dict) -> str | None:
    """When W is derived (not given): the derived W outside W's range, naming the [cart] keys it
    comes from; None if fine."""
    if "W" in cart:
        return None
    W = par.travel_resistance(cart)
    msg = par.BY_NAME["W"].problem(W)
    if msg is None:
        return None
    given = [k for k in ("W_specific", "m1", "m2", "g") if k in cart]
    keys = ", ".join(f"cart.{k} = {show(cart[k])}" for k in given) or "the defaults"
    return (f"{keys}: the travel resistance W_specific (m1 + m2) g = {W:g} N derived from them: {msg}; "
            "give cart.W or a smaller W_specific")


def _check_start(rd: Reader, cart: dict, initial: dict) -> None:
    """The start values as the cart FMU checks them (finite, within their bounds, rope length
    inside (l_min, l_max), |q[6]| < 90 deg, finite energies): railcart.physics.parameters."""
    vals = {**par.DEFAULTS, **{k: float(v) for k, v in cart.items() if k in par.DEFAULTS}}
    q0 = [initial.get(f"q[{i}]", 0.0) for i in range(1, 7)]
    dq0 = [initial.get(f"dq[{i}]", 0.0) for i in range(1, 7)]
    for msg in par.start_problems(vals, q0, dq0):
        culprit = next((k for k in initial if re.search(rf"(?<![\w\[]){re.escape(k)}", msg)), None)
        if culprit:
            raise rd.fail(f'initial."{culprit}"', initial[culprit], msg)
        raise ScenarioError(f"{rd.file}: [initial] with [cart]: {msg}")


DRIVE_KEYS = ("preset", "torque", *motor.PARAMETER_NAMES)


def shaper_design_omega(cart: dict, initial: dict) -> float:
    """The input shaper's design frequency for a cart (rad/s): sqrt(g/l) of the rope length at the
    start, l = L - R q5(0). A stiff speed loop prescribes the cart's motion, and a pendulum on a
    prescribed support swings at sqrt(g/l) (fmu_src/MotorCharacteristic/readme.md)."""
    v = {**par.DEFAULTS, **{k: float(x) for k, x in cart.items() if k in par.DEFAULTS}}
    return shaping.pendulum_omega(v["L"] - v["R"] * float(initial.get("q[5]", 0.0)), v["g"])


def _designed(d: DriveSetting, cart: dict, initial: dict) -> DriveSetting:
    """A converter drive whose scenario gives no shaper_omega: designed for the cart's rope."""
    if not d.is_motor or int(d.values["control"]) not in motor.CONVERTERS:
        return d
    return dataclasses.replace(d, values={**d.values, "shaper_omega": shaper_design_omega(cart, initial)})


def _drive(rd: Reader, role: str, table: Any) -> DriveSetting:
    where = f"motors.{role}"
    if not isinstance(table, dict):
        raise rd.fail(where, table, "must be a table ([motors." + role + "])")
    rd.unknown(table, DRIVE_KEYS, where + ".")
    if "torque" in table:
        if len(table) > 1:
            raise rd.fail(where, table, "a constant torque source takes no other keys")
        return DriveSetting(role, torque=rd.number(f"{where}.torque", table["torque"], unit="N.m"))
    if "preset" not in table:
        raise ScenarioError(f"{rd.file}: {where}.preset is missing; choose one of "
                            f"{', '.join(motor.PRESETS)} (or give torque = ... N.m)")
    preset = table["preset"]
    if preset not in motor.PRESETS:
        raise rd.fail(f"{where}.preset", preset, f"unknown preset; choose one of {', '.join(motor.PRESETS)}")
    overrides = {}
    for key, value in table.items():
        if key == "preset":
            continue
        k = f"{where}.{key}"
        if key == "characteristic":
            if isinstance(value, str):
                if value not in CHARACTERISTIC_WORDS:
                    raise rd.fail(k, value, f"must be one of {', '.join(CHARACTERISTIC_WORDS)} or 1..4")
                value = CHARACTERISTIC_WORDS[value]
            elif isinstance(value, bool) or not isinstance(value, int):
                raise rd.fail(k, value, f"must be one of {', '.join(CHARACTERISTIC_WORDS)} or 1..4")
        elif key in ("control", "shaper"):
            words = CONTROL_WORDS if key == "control" else shaping.SHAPERS
            allowed = f"must be one of {', '.join(words)} or {min(words.values())}..{max(words.values())}"
            if isinstance(value, str):
                if value not in words:
                    raise rd.fail(k, value, allowed)
                value = words[value]
            elif isinstance(value, bool) or not isinstance(value, int):
                raise rd.fail(k, value, allowed)
        elif key == "table":
            if isinstance(value, list):
                try:
                    value = ", ".join(f"{float(n):g}:{float(m):g}" for n, m in value)
                except (TypeError, ValueError):
                    raise rd.fail(k, value, "must be 'n:M, n:M, ...' or [[n, M], ...] "
                                            "(motor rpm, motor N.m)") from None
            elif not isinstance(value, str):
                raise rd.fail(k, value, "must be 'n:M, n:M, ...' or [[n, M], ...] (motor rpm, motor N.m)")
        else:
            value = rd.number(k, value, unit=unit_of("motors", key))
        overrides[key] = value
    values = motor.PRESETS[preset].values_with(**overrides)
    for msg in motor.problems(values):
        culprit = next((key for key in overrides if re.search(rf"\b{re.escape(key)}\b", msg)), None)
        if culprit:
            raise rd.fail(f"{where}.{culprit}", table[culprit], msg)
        raise ScenarioError(f"{rd.file}: {where} (preset {preset!r}): {msg}")
    try:  # the characteristic as the FMU builds it (a range the checks above missed)
        motor.drive(values)
    except (ValueError, ArithmeticError) as exc:
        given = ", ".join(f"{k} = {show(table[k])}" for k in overrides) or "no overrides"
        raise ScenarioError(f"{rd.file}: {where} (preset {preset!r}, {given}): the characteristic "
                            f"cannot be built: {type(exc).__name__}: {exc}") from None
    return DriveSetting(role, preset=preset, values=values)


ENTRY_KEYS = ("name", "at", "when", "after", "travel", "hoist", "travel_brake", "hoist_brake")


def _entry(rd: Reader, k: int, e: dict) -> Entry:
    where = f"schedule[{k}]"
    rd.unknown(e, ENTRY_KEYS, where + ".")
    name = e.get("name", f"entry {k}")
    if not isinstance(name, str) or not name.strip():
        raise rd.fail(f"{where}.name", name, "must be a non-empty string")
    bad = _control(name)
    if bad:
        raise rd.fail(f"{where}.name", name, f"contains the control character {bad}")
    where = f"schedule[{k}] ('{name}')"
    if ("at" in e) == ("when" in e):
        raise ScenarioError(f"{rd.file}: {where}: give exactly one trigger, at = <time s> or "
                            "when = \"<output> <op> <value>\" (e.g. when = \"q[4] >= 10\")")
    at = when = None
    if "at" in e:
        at = rd.number(f"{where}.at", e["at"], nonneg=True, unit="s")
    else:
        when = parse_condition(e["when"], lambda problem: rd.fail(f"{where}.when", e["when"], problem))
    after = e.get("after")
    if after is not None and not isinstance(after, str):
        raise rd.fail(f"{where}.after", after, "must be the name of another schedule entry")
    kw = {}
    for role in DRIVES:
        if role in e:
            v = e[role]
            words = DIRECTION_WORDS[role]
            if isinstance(v, str) and v.lower() in words:
                kw[role] = words[v.lower()]
            elif isinstance(v, int) and not isinstance(v, bool) and v in (-1, 0, 1):
                kw[role] = v
            else:
                raise rd.fail(f"{where}.{role}", v, f"must be one of {', '.join(words)} (or -1, 0, 1)")
    for key in ("travel_brake", "hoist_brake"):
        if key in e:
            kw[key] = rd.number(f"{where}.{key}", e[key], nonneg=True, unit="N.m")
    if not kw:
        raise ScenarioError(f"{rd.file}: {where}: switches nothing; give travel, hoist, travel_brake "
                            "or hoist_brake")
    return Entry(name=name, action=Action(**kw), at=at, when=when, after=after)


def parse_condition(text: Any, fail=None) -> Condition:
    """``signal op value`` (op one of <=, >=, <, >; the value a number in the signal's unit, or with a
    unit: ``q[4] >= 600 cm``, ``swing_deg < 0.01 rad``); fail(problem) makes the error."""
    fail = fail or (lambda problem: ScenarioError(f"condition {text!r}: {problem}"))
    if not isinstance(text, str):
        raise fail("must be a string \"<output> <op> <value>\", e.g. \"q[4] >= 10\"")
    m = _CONDITION.match(text)
    if not m:
        raise fail("must read \"<output> <op> <value>\" with op one of <=, >=, <, >, e.g. \"q[4] >= 10\"")
    signal, op, value = m.groups()
    if signal not in SIGNALS:
        raise fail(f"unknown output {signal!r}" + _suggest(signal))
    try:
        x = float(value)
    except ValueError:  # a value with a unit: in the signal's unit ("q[4] >= 600 cm")
        from railcart.cosim.scenarios.signals import known_units

        unit = known_units(motors=True).get(signal)
        if unit is None:
            raise fail(f"{value!r} is not a number") from None
        try:
            x = quantity.in_unit(value, unit, signal)
        except quantity.QuantityError as exc:
            raise fail(str(exc)) from None
    if not math.isfinite(x):
        raise fail(f"{value!r} is not finite")
    return Condition(signal, op, x)


def _check_scenario(sc: Scenario, file: str) -> None:
    """Consistency across tables (after each table was checked on its own)."""
    problem = name_problem(sc.name)
    if problem:
        raise ScenarioError(f"{file}: name = {show(sc.name)}: {problem}")
    if sc.algorithm not in ALGORITHMS:
        raise ScenarioError(f"{file}: simulation.algorithm = {sc.algorithm!r}: must be one of "
                            f"{', '.join(ALGORITHMS)}")
    if not (math.isfinite(sc.stop_time) and sc.stop_time > 0):
        raise ScenarioError(f"{file}: simulation.stop_time = {sc.stop_time!r}: must be > 0")
    problem = _resistance_problem(sc.cart)
    if problem:
        raise ScenarioError(f"{file}: {problem}")
    if sc.step is not None:
        if not (math.isfinite(sc.step) and 0 < sc.step <= sc.stop_time):
            raise ScenarioError(f"{file}: simulation.step = {sc.step!r}: must lie in (0, stop_time = "
                                f"{sc.stop_time:g}] s")
    if sc.output_interval is not None and sc.step is not None:
        n = sc.output_interval / sc.step
        if n < 1 - 1e-9 or abs(n - round(n)) > 1e-6:
            raise ScenarioError(f"{file}: simulation.output_interval = {sc.output_interval!r}: must be a "
                                f"multiple of the step {sc.step:g} s")
    # the grid as far as the file gives it (the master's default step: check_grid at the run)
    if sc.step is not None:
        problem = grid_problem(sc.step, sc.stop_time, sc.output_interval)
        key = "simulation.output_interval" if problem and "output interval" in problem else "simulation.step"
    elif sc.output_interval is not None:
        problem = _rows_problem(sc.stop_time, sc.output_interval, "output interval")
        key = "simulation.output_interval"
    else:
        problem = None
    if problem:
        raise ScenarioError(f"{file}: {key} = {getattr(sc, key.split('.')[1])!r}: {problem}")
    names = [e.name for e in sc.schedule]
    for k, e in enumerate(sc.schedule):
        if names.count(e.name) > 1:
            raise ScenarioError(f"{file}: schedule[{k}].name = {e.name!r}: used by more than one entry")
        if e.after is not None and e.after not in names:
            raise ScenarioError(f"{file}: schedule[{k}].after = {e.after!r}: no entry of that name "
                                f"(entries: {', '.join(names)})")
        if e.after == e.name:
            raise ScenarioError(f"{file}: schedule[{k}].after = {e.after!r}: an entry cannot wait for itself")
        for role in DRIVES:
            if getattr(e.action, role) not in (None, 0) and role not in sc.drives():
                raise ScenarioError(f"{file}: schedule[{k}].{role} = {getattr(e.action, role)!r}: "
                                    f"there is no [motors.{role}]")
        if e.when is not None and e.when.signal.split(".")[0] in DRIVES \
                and e.when.signal.split(".")[0] not in sc.drives():
            raise ScenarioError(f"{file}: schedule[{k}].when = {str(e.when)!r}: there is no "
                                f"[motors.{e.when.signal.split('.')[0]}]")
