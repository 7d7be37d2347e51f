"""Units used by the project's FMUs, as FMI 2.0 BaseUnit exponents and factor, and their DisplayUnits."""

import math

#: unit name -> (exponents of kg, m, s, rad; factor to the SI base)
UNITS: dict[str, tuple[dict[str, int], float]] = {
    "1": ({}, 1.0),
    "s": ({"s": 1}, 1.0),
    "m": ({"m": 1}, 1.0),
    "kg": ({"kg": 1}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "deg": ({"rad": 1}, math.pi / 180),
    "m/s": ({"m": 1, "s": -1}, 1.0),
    "m/s2": ({"m": 1, "s": -2}, 1.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0),
    "rpm": ({"rad": 1, "s": -1}, math.pi / 30),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "J": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0),
    "kW": ({"kg": 1, "m": 2, "s": -3}, 1000.0),
    "kg.m2": ({"kg": 1, "m": 2}, 1.0),
    "N.m/rad": ({"kg": 1, "m": 2, "s": -2, "rad": -1}, 1.0),
    "N.m.s/rad": ({"kg": 1, "m": 2, "s": -1, "rad": -1}, 1.0),
}

#: unit -> {display unit: factor}: DisplayUnit_value = factor * Unit_value (FMI 2.0, fmi2Unit.xsd;
#: offset 0 for all). Every DisplayUnit of a unit an FMU uses is declared; a variable's ``displayUnit``
#: picks one (``Var.display_unit``). The factors are the floats nearest to the exact ones (180/pi,
#: 30/pi: ``30 / math.pi`` is one ulp above); tests/test_units.py checks them against pint's.
DISPLAY_UNITS: dict[str, dict[str, float]] = {
    "rad": {"deg": 57.29577951308232},
    "rad/s": {"rpm": 9.54929658551372, "deg/s": 57.29577951308232},
    "kg": {"t": 1e-3},
    "m": {"mm": 1e3},
    "m/s": {"km/h": 3.6},
    "N": {"kN": 1e-3},
    "N.m": {"kN.m": 1e-3},
    "W": {"kW": 1e-3},
    "J": {"kJ": 1e-3},
}
