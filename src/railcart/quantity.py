"""Values a user types with a unit (``5t``, ``600cm``, ``1500rpm``, ``3kN.m``), as numbers in a
variable's declared unit (the FMUs' units: kg, m, rad, rad/s, rpm, N.m, ...).

``in_unit(value, unit, name)``: a number (int, float) comes back as it is, a text without a unit
as the float it spells (unchanged to the bit); a text with a unit is read by pint (imported only then) and
converted to ``unit``; a dimension that does not match raises ``QuantityError`` with one line
naming the value, its dimension, the variable and its unit: ``5 m is a length; m2 is a mass in kg``.

Exactness: the number is read as the exact decimal it is written as and converted with pint's
exact rational factors (``UnitRegistry(non_int_type=Fraction)``), then rounded once to a float:
``5t`` gives exactly 5000.0, ``600cm`` exactly 6.0, ``35cm`` exactly ``0.35`` (the float the text
``0.35`` gives). Factors with pi (``deg`` -> rad, ``rpm`` -> rad/s, ``rev``) are pint's pi to 50
digits: the result is the float nearest to the exact product (the decimal value in rad is not a
float, so a run with ``10deg`` equals one with ``0.17453292519943295`` but no shorter text).

Angles are a dimension of their own here (as in FMI 2.0's BaseUnit ``rad``): pint's root units
keep ``radian``, so ``10deg`` is refused for a dimensionless parameter, ``rpm`` and ``rad/s``
match, ``Hz`` (1/s) does not match rad/s. Spellings: pint's (``t`` or ``tonne``, ``kN*m``,
``kN m``, ``kN.m``, ``rpm``, ``deg``, ``mm``, ``%``, ``kg*m**2``) and the FMUs' own (``kg.m2``,
``m/s2``, ``N.m.s/rad``: a digit after a unit is its power). ``kNm`` is refused (pint reads ``Nm``
as a number-metre): write ``kN.m``. Offset units (degC) are not used by any variable.
"""

from __future__ import annotations

import functools
import re
from typing import Any

#: a number at the start of a text, then (optionally) its unit
_NUMBER = re.compile(r"^\s*([-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")
#: the dimension of the FMUs' units, in words (also for a typed value of that dimension)
WORDS = {
    "1": "dimensionless", "kg": "a mass", "m": "a length", "s": "a time", "rad": "an angle",
    "rad/s": "an angular speed", "m/s": "a speed", "m/s2": "an acceleration", "N": "a force",
    "N.m": "a torque (or energy)", "W": "a power", "kg.m2": "a moment of inertia",
    "N.m/rad": "a torsional stiffness", "N.m.s/rad": "a torsional damping", "1/s": "a frequency",
    "rad/s2": "an angular acceleration", "m2": "an area", "m3": "a volume", "kg/m3": "a density",
}
_SAME = {"rpm": "rad/s", "J": "N.m", "kW": "W", "deg": "rad"}
#: what a unit may be written with: names, powers of one or two digits, * . / ^ ( ) and spaces
_UNIT_TEXT = re.compile(r"^[\w\s.*/^()%°-]*$")
_POWER_TOWER = re.compile(r"(\*\*|\^)[^A-Za-z]*(\*\*|\^)")  # kg^2^3: pint would raise 2 to the 3rd first
MAX_TEXT = 100  # characters of a value with its unit
MAX_EXPONENT = 400  # |e| of a number's exponent (1e400 kg): beyond any float


class QuantityError(ValueError):
    """A typed value that cannot be a value of the variable; the message names value, variable, unit."""


def pint_form(unit: str) -> str:
    """A unit as FMI and the FMUs write it (``kg.m2``, ``N.m.s/rad``, ``m/s2``, ``1``) in pint's syntax."""
    if unit.strip() in ("", "1"):
        return "dimensionless"
    text = re.sub(r"(?<=[A-Za-z0-9)])\.(?=[A-Za-z(])", "*", unit.strip())
    return re.sub(r"(?<=[A-Za-z])(\d+)", r"**\1", text)


@functools.lru_cache(maxsize=1)
def registry():
    """pint's registry with exact rational factors (about 1 s to build: only when a value has a unit)."""
    from fractions import Fraction

    import pint

    return pint.UnitRegistry(non_int_type=Fraction)


def _plain(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def in_unit(value: Any, unit: str, name: str) -> Any:
    """value as a float in ``unit`` (see the module's text); a value that is neither a number nor
    a text is returned as it is (the caller's checks refuse it). QuantityError names value,
    variable and unit."""
    if not isinstance(value, str):
        return value
    plain = _plain(value)
    if plain is not None:
        return plain
    m = _NUMBER.match(value)
    if m is None:
        raise QuantityError(f"must be a number or a number with a unit (e.g. 5000, '5 t', '600 cm'); "
                            f"{name} is {_declared(unit)}")
    number, written = m[1], m[2]
    _check_text(value, number, written, unit, name)
    ureg = registry()
    try:  # anything pint raises on a unit it cannot read (a syntax error, 1/0, an unknown name)
        given = ureg.Quantity(1, pint_form(written))
        f_given, root_given = ureg.get_root_units(given.units)
    except Exception as exc:  # noqa: BLE001 - one clear line for every way a typed unit fails
        hint = "; write kN.m or kN*m for kilonewton metres" if re.search(r"Nm\b", written) else ""
        raise QuantityError(f"{value.strip()!r}: pint cannot read the unit {written!r} "
                            f"({type(exc).__name__}){hint}; {name} is {_declared(unit)}") from None
    target = ureg.Quantity(1, pint_form(unit))
    f_target, root_target = ureg.get_root_units(target.units)
    if root_given != root_target:
        hint = "; write kN.m or kN*m for kilonewton metres" if re.search(r"Nm\b", written) else ""
        raise QuantityError(f"{number} {written} is {_word(ureg, root_given, given)}; {name} is "
                            f"{_declared(unit)}{hint}")
    from fractions import Fraction

    exact = Fraction(number) * Fraction(f_given) / Fraction(f_target)
    try:
        return float(exact)
    except OverflowError:
        raise QuantityError(f"{value.strip()!r} is too large for a number in {unit}; {name} is "
                            f"{_declared(unit)}") from None


def _check_text(value: str, number: str, written: str, unit: str, name: str) -> None:
    """Refuse what no unit needs and pint would take long over (QuantityError)."""
    problem = None
    exponent = re.search(r"[eE]([-+]?\d+)$", number)
    if len(value) > MAX_TEXT:
        problem = f"is longer than {MAX_TEXT} characters"
    elif exponent and abs(int(exponent[1])) > MAX_EXPONENT:
        problem = f"has an exponent beyond +-{MAX_EXPONENT}"
    elif not _UNIT_TEXT.match(written) or re.search(r"\d{3}|\d\.\d|\d[eE]", written) \
            or _POWER_TOWER.search(pint_form(written)):
        problem = ("has a unit written with more than names, * . / ( ) and powers of one or two "
                   "digits (kg*m**2, m/s2)")
    if problem:
        raise QuantityError(f"{value.strip()[:40]!r} {problem}; {name} is {_declared(unit)}")


def _declared(unit: str) -> str:
    u = unit.strip() or "1"
    if u == "1":
        return "dimensionless (a plain number)"
    return f"{WORDS.get(_SAME.get(u, u), 'a quantity')} in {u}"


def _word(ureg, root, given) -> str:
    for u, word in WORDS.items():
        if ureg.get_root_units(ureg.Quantity(1, pint_form(u)).units)[1] == root:
            return word
    return f"of dimension {given.dimensionality}"
