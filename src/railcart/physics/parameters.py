"""Parameters of the cart model: names (paper's notation), SI units, defaults.

The paper's numeric table is not in the text we have. The defaults describe a
heavy-element transfer cart of a precast-concrete plant and are derived in
``docs/parameters.md``; the ``why`` of each entry is the short form.
All rotational quantities are reduced to the slow-speed shaft (rad, N·m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Parameter:
    name: str
    default: float
    unit: str
    description: str
    why: str
    min: float | None = None  # lower bound
    min_inclusive: bool = False  # False: value must be > min
    max: float | None = None

    def problem(self, value: float) -> str | None:
        """A message naming the parameter and value when it is out of range."""
        if not math.isfinite(value):
            return f"parameter {self.name} = {value!r} is not finite"
        if self.min is not None:
            if self.min_inclusive and value < self.min:
                return f"parameter {self.name} = {value!r} {self.unit} must be >= {self.min!r}"
            if not self.min_inclusive and value <= self.min:
                return f"parameter {self.name} = {value!r} {self.unit} must be > {self.min!r}"
        if self.max is not None and value > self.max:
            return f"parameter {self.name} = {value!r} {self.unit} must be <= {self.max!r}"
        return None


_i = 7.5 * 10.0  # total travel gear ratio i1 * i2, motor to slow-speed shaft

#: physical parameters of the paper, in the order of ``generated.PARAM_NAMES``
PHYSICAL = (
    Parameter("J1", 56.0, "kg.m2",
              "motor rotor + coupling driving disk, reduced to the slow-speed shaft",
              "4-pole 3 kW rotor 0.0067 + brake disk/coupling half 0.0033 kg.m2, times i^2 = 5625",
              min=0.0),
    Parameter("J2", 20.0, "kg.m2",
              "coupling driven disk + first gear stage, reduced",
              "coupling half + pinion 0.0034 kg.m2 at motor speed (x5625) + stage-I gear 0.02 at "
              "intermediate speed (x i2^2 = 100)", min=0.0),
    Parameter("J3", 2.0, "kg.m2",
              "second gear stage, reduced",
              "stage-II pinion 0.01 kg.m2 (x100) + gear 1.0 kg.m2 on the slow-speed shaft", min=0.0),
    Parameter("J4", 3400.0, "kg.m2",
              "hoisting mechanism reduced to the drum",
              "15 kW 4-pole hoist motor rotor + brake disk 0.15 kg.m2 times hoist ratio 150^2",
              min=0.0),
    Parameter("m1", 6000.0, "kg",
              "cart mass + driving wheels' inertia reduced to mass",
              "frame, hoist and travel mechanism 5840 kg + 4 wheels 2.5 kg.m2 / r^2", min=0.0),
    Parameter("m2", 10000.0, "kg",
              "payload + load-handling device",
              "precast element 9.5 t + spreader 0.5 t", min=0.0),
    Parameter("L", 6.0, "m",
              "initial rope length, to the common centre of mass",
              "payload hanging 6 m below the rope's suspension point", min=0.0),
    Parameter("R", 0.1, "m",
              "effective drum radius (drum radius / reeving ratio of the polyspast)",
              "drum 0.4 m in diameter, 2-fall reeving: 0.1 m of rope per rad", min=0.0),
    Parameter("r", 0.25, "m", "driving wheel radius",
              "wheels 500 mm in diameter", min=0.0),
    Parameter("c1", 1.0e7, "N.m/rad",
              "elastic coupling + rotor stiffness, reduced",
              "flexible jaw coupling about 1800 N.m/rad at motor speed, times 5625",
              min=0.0, min_inclusive=True),
    Parameter("c2", 4.0e6, "N.m/rad",
              "shaft of length L1 (intermediate shaft), reduced",
              "d = 30 mm, L1 = 0.15 m steel: G Ip / L1 = 42 kN.m/rad, times i2^2 = 100",
              min=0.0, min_inclusive=True),
    Parameter("c3", 3.0e5, "N.m/rad",
              "slow-speed shaft (two sections of length L2 in parallel)",
              "d = 70 mm, L2 = 1.2 m steel: 157 kN.m/rad per section, two sections",
              min=0.0, min_inclusive=True),
    Parameter("b1", 2000.0, "N.m.s/rad",
              "coupling damping, reduced",
              "rubber elements, damping ratio about 0.08 on the J1-J2 mode",
              min=0.0, min_inclusive=True),
    Parameter("b2", 100.0, "N.m.s/rad",
              "damping of shaft L1, reduced",
              "steel shaft, damping ratio about 0.02", min=0.0, min_inclusive=True),
    Parameter("b3", 200.0, "N.m.s/rad",
              "damping of the slow-speed shaft",
              "steel shaft, damping ratio about 0.02 on the cart mode", min=0.0, min_inclusive=True),
    Parameter("b6", 25000.0, "N.m.s/rad",
              "angular damping of the payload swing",
              "rope and air, damping ratio about 0.03 at L = 6 m", min=0.0, min_inclusive=True),
    Parameter("g", 9.81, "m/s2", "gravitational acceleration", "standard", min=0.0),
)

#: further parameters of the FMU (not in the generated code)
EXTRA = (
    Parameter("W", 3100.0, "N",
              "travel resistance of the cart (rolling, flange and bearing friction)",
              "resistance factor 0.02 times (m1 + m2) g = 157 kN", min=0.0, min_inclusive=True),
    Parameter("i1", 7.5, "1", "gear ratio of stage I (reporting motor speed only)",
              "two-stage helical gearbox", min=0.0),
    Parameter("i2", 10.0, "1", "gear ratio of stage II (reporting motor speed only)",
              "i1 i2 = 75: 1430 rpm at the motor gives 0.5 m/s", min=0.0),
    Parameter("l_min", 1.0, "m", "shortest rope length: drum fully wound",
              "load-handling device 1 m below the suspension point", min=0.0),
    Parameter("l_max", 12.0, "m", "longest rope length: rope run out",
              "floor level", min=0.0),
)

ALL = PHYSICAL + EXTRA
BY_NAME = {p.name: p for p in ALL}
DEFAULTS = {p.name: p.default for p in ALL}
PHYSICAL_NAMES = tuple(p.name for p in PHYSICAL)

assert _i == DEFAULTS["i1"] * DEFAULTS["i2"]


def problems(values: dict[str, float]) -> list[str]:
    """Every out-of-range parameter, and inconsistent combinations."""
    out = [msg for name, v in values.items() if name in BY_NAME
           and (msg := BY_NAME[name].problem(v)) is not None]
    if out:
        return out
    lmin, lmax, L = values["l_min"], values["l_max"], values["L"]
    if lmax <= lmin:
        out.append(f"parameter l_max = {lmax!r} m must be > l_min = {lmin!r} m")
    elif not lmin <= L <= lmax:
        out.append(f"parameter L = {L!r} m must lie within [l_min, l_max] = [{lmin!r}, {lmax!r}] m")
    return out


def parameter_tuple(values: dict[str, float]) -> tuple[float, ...]:
    """The physical parameters in the order the generated code takes them."""
    return tuple(float(values[n]) for n in PHYSICAL_NAMES)
