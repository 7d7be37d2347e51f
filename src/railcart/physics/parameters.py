"""Parameters of the cart model: names (paper's notation), SI units, defaults.

The paper's numeric table is not in the text we have. The defaults describe a
heavy-element transfer cart of a precast-concrete plant and are derived in
``docs/parameters.md``; the ``why`` of each entry is the short form.
All rotational quantities are reduced to the slow-speed shaft (rad, N·m).

Every parameter has a finite range, wide around plausible carts (a toy of a few
kg to a 1000 t gantry) and narrow enough that the model, its energies and the
steppers stay finite anywhere inside; ``problems``, ``solver_problem`` and
``start_problems`` name what is outside. NUMERICS are the FMU's numerical
settings, whose ranges bound the work of one step.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass


def _num(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class Parameter:
    """A real parameter: name (paper's notation), default, SI unit, allowed range.

    The range is finite and physically plausible; inside it the model, its
    energies and the steppers stay finite. Bounds are inclusive unless
    ``min_inclusive`` / ``max_inclusive`` say otherwise.
    """

    name: str
    default: float
    unit: str
    description: str
    why: str
    min: float | None = None  # lower bound
    min_inclusive: bool = True  # False: value must be > min
    max: float | None = None  # upper bound
    max_inclusive: bool = True  # False: value must be < max

    def range_text(self) -> str:
        """The allowed range with its unit, e.g. ``[0.001, 10] m``."""
        lo = "(-inf" if self.min is None else ("[" if self.min_inclusive else "(") + _num(self.min)
        hi = "inf)" if self.max is None else _num(self.max) + ("]" if self.max_inclusive else ")")
        return f"{lo}, {hi}{_unit(self.unit)}"

    def problem(self, value) -> str | None:
        """None if value is allowed, else a message naming parameter, value, unit and range."""
        try:
            x = float(value)
        except (TypeError, ValueError):
            return f"parameter {self.name} = {value!r} is not a number"
        why = None
        if not math.isfinite(x):
            why = "not finite"
        elif self.min is not None and (x < self.min or (x == self.min and not self.min_inclusive)):
            why = f"must be {'>=' if self.min_inclusive else '>'} {_num(self.min)}"
        elif self.max is not None and (x > self.max or (x == self.max and not self.max_inclusive)):
            why = f"must be {'<=' if self.max_inclusive else '<'} {_num(self.max)}"
        if why is None:
            return None
        return (f"parameter {self.name} = {x!r}{_unit(self.unit)} is outside its range "
                f"{self.range_text()}: {why}")


def _unit(unit: str) -> str:
    return "" if unit in ("", "1") else f" {unit}"


_i = 7.5 * 10.0  # total travel gear ratio i1 * i2, motor to slow-speed shaft

#: physical parameters of the paper, in the order of ``generated.PARAM_NAMES``
PHYSICAL = (
    Parameter("J1", 56.0, "kg.m2",
              "motor rotor + coupling driving disk, reduced to the slow-speed shaft",
              "4-pole 3 kW rotor 0.0067 + brake disk/coupling half 0.0033 kg.m2, times i^2 = 5625",
              min=1e-6, max=1e7),
    Parameter("J2", 20.0, "kg.m2",
              "coupling driven disk + first gear stage, reduced",
              "coupling half + pinion 0.0034 kg.m2 at motor speed (x5625) + stage-I gear 0.02 at "
              "intermediate speed (x i2^2 = 100)", min=1e-6, max=1e7),
    Parameter("J3", 2.0, "kg.m2",
              "second gear stage, reduced",
              "stage-II pinion 0.01 kg.m2 (x100) + gear 1.0 kg.m2 on the slow-speed shaft",
              min=1e-6, max=1e7),
    Parameter("J4", 3400.0, "kg.m2",
              "hoisting mechanism reduced to the drum",
              "15 kW 4-pole hoist motor rotor + brake disk 0.15 kg.m2 times hoist ratio 150^2",
              min=1e-6, max=1e7),
    Parameter("m1", 6000.0, "kg",
              "cart mass + driving wheels' inertia reduced to mass",
              "frame, hoist and travel mechanism 5840 kg + 4 wheels 2.5 kg.m2 / r^2", min=1.0, max=1e6),
    Parameter("m2", 10000.0, "kg",
              "payload + load-handling device",
              "precast element 9.5 t + spreader 0.5 t", min=1.0, max=1e6),
    Parameter("L", 6.0, "m",
              "initial rope length, to the common centre of mass",
              "payload hanging 6 m below the rope's suspension point", min=0.01, max=1000.0),
    Parameter("R", 0.1, "m",
              "effective drum radius (drum radius / reeving ratio of the polyspast)",
              "drum 0.4 m in diameter, 2-fall reeving: 0.1 m of rope per rad", min=1e-3, max=10.0),
    Parameter("r", 0.25, "m", "driving wheel radius",
              "wheels 500 mm in diameter", min=0.01, max=2.0),
    Parameter("c1", 1.0e7, "N.m/rad",
              "elastic coupling + rotor stiffness, reduced",
              "flexible jaw coupling about 1800 N.m/rad at motor speed, times 5625",
              min=0.0, max=1e11),
    Parameter("c2", 4.0e6, "N.m/rad",
              "shaft of length L1 (intermediate shaft), reduced",
              "d = 30 mm, L1 = 0.15 m steel: G Ip / L1 = 42 kN.m/rad, times i2^2 = 100",
              min=0.0, max=1e11),
    Parameter("c3", 3.0e5, "N.m/rad",
              "slow-speed shaft (two sections of length L2 in parallel)",
              "d = 70 mm, L2 = 1.2 m steel: 157 kN.m/rad per section, two sections",
              min=0.0, max=1e11),
    Parameter("b1", 2000.0, "N.m.s/rad",
              "coupling damping, reduced",
              "rubber elements, damping ratio about 0.08 on the J1-J2 mode",
              min=0.0, max=1e9),
    Parameter("b2", 100.0, "N.m.s/rad",
              "damping of shaft L1, reduced",
              "steel shaft, damping ratio about 0.02", min=0.0, max=1e9),
    Parameter("b3", 200.0, "N.m.s/rad",
              "damping of the slow-speed shaft",
              "steel shaft, damping ratio about 0.02 on the cart mode", min=0.0, max=1e9),
    Parameter("b6", 25000.0, "N.m.s/rad",
              "angular damping of the payload swing",
              "rope and air, damping ratio about 0.03 at L = 6 m", min=0.0, max=1e9),
    Parameter("g", 9.81, "m/s2", "gravitational acceleration", "standard", min=0.1, max=30.0),
)

#: further parameters of the FMU (not in the generated code)
EXTRA = (
    Parameter("W", 3100.0, "N",
              "travel resistance of the cart (rolling, flange and bearing friction)",
              "specific resistance W_specific = 19.75 N/kN times (m1 + m2) g = 157 kN; a scenario "
              "that gives no W derives it so", min=0.0, max=1e7),
    Parameter("i1", 7.5, "1", "gear ratio of stage I (reporting motor speed only)",
              "two-stage helical gearbox", min=0.01, max=1000.0),
    Parameter("i2", 10.0, "1", "gear ratio of stage II (reporting motor speed only)",
              "i1 i2 = 75: 1430 rpm at the motor gives 0.5 m/s", min=0.01, max=1000.0),
    Parameter("l_min", 1.0, "m", "shortest rope length: drum fully wound",
              "load-handling device 1 m below the suspension point", min=0.01, max=1000.0),
    Parameter("l_max", 12.0, "m", "longest rope length: rope run out",
              "floor level", min=0.01, max=1000.0),
)

ALL = PHYSICAL + EXTRA
DEFAULTS = {p.name: p.default for p in ALL}
PHYSICAL_NAMES = tuple(p.name for p in PHYSICAL)

#: numerical settings of the cart FMU; their ranges bound the work of one doStep
NUMERICS = (
    Parameter("rk4_dt", 1e-4, "s", "internal step of the RK4 solver (solver = 4)",
              "below the 2.4 ms period of the fastest driveline mode (J1-c1) by a factor of 24",
              min=1e-7, max=1.0),
    Parameter("default_tolerance", 1e-6, "1",
              "relative tolerance when fmi2SetupExperiment defines none",
              "the steppers' error control; energy balance to about 1e-6 of the work done",
              min=1e-12, max=0.1),
)
BY_NAME = {p.name: p for p in ALL + NUMERICS}

#: the specific travel resistance (N per N of weight): W = W_specific (m1 + m2) g when W is not
#: given. Not an FMU parameter (the FMU has W): scenarios turn it into W (``travel_resistance``).
#: The default reproduces the default W = 3100 N at m1 + m2 = 16 t exactly.
W_SPECIFIC = Parameter(
    "W_specific", DEFAULTS["W"] / ((DEFAULTS["m1"] + DEFAULTS["m2"]) * DEFAULTS["g"]), "1",
    "specific travel resistance: W = W_specific (m1 + m2) g unless W is given",
    "19.75 N/kN: the default W = 3100 N at m1 + m2 = 16 t; rail carts on steel wheels 15-25 N/kN "
    "(rolling, flange and bearing friction), so W follows the payload mass", min=0.0, max=1.0)


def travel_resistance(values: dict[str, float]) -> float:
    """W (N) of a cart: ``values["W"]`` if given, else W_specific (m1 + m2) g, each missing name
    taking its default (W_SPECIFIC, DEFAULTS)."""
    if "W" in values:
        return float(values["W"])
    w = float(values.get("W_specific", W_SPECIFIC.default))
    m1, m2, g = (float(values.get(n, DEFAULTS[n])) for n in ("m1", "m2", "g"))
    return w * (m1 + m2) * g

assert _i == DEFAULTS["i1"] * DEFAULTS["i2"]
assert travel_resistance({}) == DEFAULTS["W"]  # bit for bit: default runs keep W = 3100 N

#: the cart FMU's integer parameter ``solver``: 0 the compiled RODAS4 stepper (C),
#: 1..4 the Python reference stepper (integrate.Stepper) with that integrator
SOLVERS = {0: "compiled", 1: "radau", 2: "bdf", 3: "lsoda", 4: "rk4"}


def problems(values: dict[str, float]) -> list[str]:
    """Every out-of-range parameter of values (names of BY_NAME), and inconsistent combinations.

    Parameters missing from values take their defaults for the combination checks.
    """
    out = [msg for name, v in values.items() if name in BY_NAME
           and (msg := BY_NAME[name].problem(v)) is not None]
    if out:
        return out
    v = {**DEFAULTS, **values}
    lmin, lmax, L = float(v["l_min"]), float(v["l_max"]), float(v["L"])
    if lmax <= lmin:
        out.append(f"parameter l_max = {lmax!r} m must be > l_min = {lmin!r} m")
    elif not lmin <= L <= lmax:
        out.append(f"parameter L = {L!r} m must lie within [l_min, l_max] = [{lmin!r}, {lmax!r}] m")
    return out


def solver_problem(solver) -> str | None:
    """None if solver is a key of SOLVERS, else a message naming the value and the choices."""
    ok = not isinstance(solver, bool) and (
        isinstance(solver, numbers.Integral)
        or (isinstance(solver, float) and solver.is_integer())) and int(solver) in SOLVERS
    if ok:
        return None
    choices = ", ".join(f"{k} ({name})" for k, name in SOLVERS.items())
    return f"parameter solver = {solver!r} must be one of {choices}"


#: start values: name -> (min, max, unit); q[6] must lie strictly inside its bounds (90 deg)
START_BOUNDS = {
    **{f"q[{i}]": (-1e7, 1e7, "rad") for i in (1, 2, 3)},
    "q[4]": (-1e5, 1e5, "m"),
    "q[5]": (-1e6, 1e6, "rad"),
    "q[6]": (-math.pi / 2, math.pi / 2, "rad"),
    **{f"dq[{i}]": (-1e4, 1e4, "rad/s") for i in (1, 2, 3)},
    "dq[4]": (-100.0, 100.0, "m/s"),
    "dq[5]": (-1e4, 1e4, "rad/s"),
    "dq[6]": (-100.0, 100.0, "rad/s"),
}


def start_problems(values: dict[str, float], q0, dq0) -> list[str]:
    """Problems with the start values q0 = q[1..6], dq0 = dq[1..6] (SI units) for parameters values.

    Each start value finite and within START_BOUNDS, |q6| < 90 deg, the rope length
    L - R q5 strictly inside (l_min, l_max), the start energies finite. Messages name
    q[i] / dq[i] and the value. Rope and energy checks need valid parameters: if
    ``problems(values)`` finds any, only the bounds are checked.
    """
    q0, dq0 = list(q0), list(dq0)
    if len(q0) != 6 or len(dq0) != 6:
        return [f"start values: {len(q0)} q and {len(dq0)} dq given, 6 of each needed"]
    out = []
    names = [f"q[{i}]" for i in range(1, 7)] + [f"dq[{i}]" for i in range(1, 7)]
    x = []
    for name, value in zip(names, q0 + dq0):
        lo, hi, unit = START_BOUNDS[name]
        try:
            val = float(value)
        except (TypeError, ValueError):
            out.append(f"start value {name} = {value!r} is not a number")
            x.append(math.nan)
            continue
        x.append(val)
        if name == "q[6]":
            inside = lo < val < hi
            rng = f"({lo:.17g}, {hi:.17g}) {unit}: the swing angle must be below 90 deg"
        else:
            inside = lo <= val <= hi
            rng = f"[{_num(lo)}, {_num(hi)}] {unit}"
        if not math.isfinite(val):
            out.append(f"start value {name} = {val!r} {unit} is not finite")
        elif not inside:
            out.append(f"start value {name} = {val!r} {unit} is outside its range {rng}")
    v = {**DEFAULTS, **values}
    if out or problems(v):
        return out
    l0 = float(v["L"]) - float(v["R"]) * x[4]
    if not float(v["l_min"]) < l0 < float(v["l_max"]):
        out.append(f"start value q[5] = {x[4]!r} rad gives rope length {l0:g} m outside "
                   f"(l_min, l_max) = ({_num(float(v['l_min']))}, {_num(float(v['l_max']))}) m")
        return out
    from . import generated as gen

    try:
        energies = gen.energies(x[:6], x[6:], parameter_tuple(v))
    except (OverflowError, ValueError, ZeroDivisionError):
        energies = (math.inf,)
    if not all(math.isfinite(e) for e in energies):
        out.append("start values " + ", ".join(f"{n} = {val!r}" for n, val in zip(names, x))
                   + f" give non-finite start energies {energies!r} J")
    return out


def parameter_tuple(values: dict[str, float]) -> tuple[float, ...]:
    """The physical parameters in the order the generated code takes them."""
    return tuple(float(values[n]) for n in PHYSICAL_NAMES)
