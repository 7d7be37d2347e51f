"""How a scenario value is named: one ``Address`` for ``--set``, study files, optimization files
and the SSP's parameter sets alike (the table of names: examples/scenarios/README.md).

    cart.m2                      [cart] key (a parameter of railcart.physics.parameters or a setting)
    initial.q[6], initial.dq[4]  [initial] start value
    simulation.step              [simulation] setting (stop_time, step, algorithm, tolerance,
                                 output_interval)
    motors.travel.M_start        key of a drive's table; preset starts the drive afresh from that
                                 preset, torque makes it a constant torque
    schedule.<entry>.<key>       key of the schedule entry of that name (at, when, travel, hoist,
                                 travel_brake, hoist_brake; at replaces when and the other way round)

``resolve`` checks a name against the scenario file's data it changes; ``resolve_set`` also takes
``--set``'s short spellings (``m2``, ``q[6]``, ``tolerance``, ``travel.M_start``). ``put`` writes
values into the data (a new preset or torque first); the scenario is then read as a file is
(``scenario.parse``), which checks the values. ``parse_value`` reads a value given as text.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from railcart import quantity
from railcart.cosim.scenarios.scenario import (
    CART_SETTINGS,
    CART_START,
    DRIVE_KEYS,
    ENTRY_KEYS,
    SCENARIO_CART,
    ScenarioError,
    unit_of,
)
from railcart.physics import parameters as par
from railcart.system import DRIVES

SECTIONS = ("cart", "initial", "simulation", "motors", "schedule")
#: [cart] keys: the cart's parameters, its settings, the scenario-level ones (W_specific)
CART_KEYS = (*par.BY_NAME, *CART_SETTINGS, *SCENARIO_CART)
#: simulation settings a change may name (the outputs are a run's choice, not a value)
SIMULATION_KEYS = ("stop_time", "step", "algorithm", "tolerance", "output_interval")
#: the keys of a schedule entry a change may name
SCHEDULE_KEYS = tuple(k for k in ENTRY_KEYS if k not in ("name", "after"))
_START = re.compile(r"^(d?q)\[\s*([1-6])\s*\]$")
_FRESH = ("preset", "torque")  # keys of a drive that replace its table


def parse_value(text: str) -> Any:
    """A value given as text (``--set``, an .ssv's start): true/false, an integer, a float, else
    the text itself (a preset, a table, an algorithm, a value with a unit: ``5t``)."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text.strip()


def set_text(value: Any) -> str:
    """A value as ``--set`` writes it (read back by ``parse_value``): true/false, a float's repr,
    numpy scalars as Python's."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) or (hasattr(value, "dtype") and value.dtype.kind == "f"):
        return repr(float(value))
    if hasattr(value, "item"):
        value = value.item()
    return str(value)


@dataclass(frozen=True)
class Address:
    """A scenario value: its name (``cart.m2``) and where it goes in a scenario file."""

    name: str
    section: str  # cart, initial, simulation, motors, schedule
    key: str  # the key inside the section (for motors and schedule: inside the role / entry)
    owner: str | None = None  # the drive role (motors) or the schedule entry's name

    @property
    def path(self) -> tuple[str, ...]:
        """The TOML key path: ("cart", "m2"), ("motors", "travel", "M_start")."""
        return (self.section, self.key) if self.owner is None else (self.section, self.owner, self.key)

    def set(self, data: dict, value: Any) -> None:
        """Put value into the scenario file's data (a dict as read from TOML)."""
        if self.section == "motors":
            motors = data.setdefault("motors", {})
            if self.key in _FRESH:  # a new preset starts from its own values (the drive's overrides go)
                motors[self.owner] = {self.key: value}
            else:
                motors.setdefault(self.owner, {})[self.key] = value
        elif self.section == "schedule":
            entry = _entries(data)[self.owner]
            if self.key in ("at", "when"):
                entry.pop("when" if self.key == "at" else "at", None)
            entry[self.key] = value
        else:
            data.setdefault(self.section, {})[self.key] = value

    @property
    def unit(self) -> str | None:
        """The declared unit of its values (``scenario.unit_of``); None: not a number in a unit."""
        return unit_of(self.section, self.key) if self.numeric_kind else None

    def typed(self, value: Any, fail: Callable[[str], Exception]) -> Any:
        """A value as a study records it: a text with a unit ("10t") as the float in ``unit``,
        anything else as it is; fail(problem) makes the error."""
        if self.unit is None or not isinstance(value, str):
            return value
        try:
            return quantity.in_unit(value, self.unit, self.name)
        except quantity.QuantityError as exc:
            raise fail(str(exc)) from None

    @property
    def numeric_kind(self) -> bool:
        """Whether its values are numbers (not a preset, algorithm, condition or direction)."""
        if self.section == "motors":
            return self.key not in ("preset", "characteristic", "table", "control", "shaper")
        if self.section == "simulation":
            return self.key != "algorithm"
        if self.section == "schedule":
            return self.key in ("at", "travel_brake", "hoist_brake")
        if self.section == "cart":
            return self.key not in ("small_angle", "solver")
        return True


def put(data: dict, changes: Iterable[tuple[Address, Any]]) -> None:
    """Values into a scenario file's data: a new preset or a constant torque first (it replaces
    the drive's table), the others on top, each in the order given."""
    changes = list(changes)
    for a, value in sorted(changes, key=lambda c: not (c[0].section == "motors" and c[0].key in _FRESH)):
        a.set(data, value)


def _entries(data: dict) -> dict[str, dict]:
    """The schedule entries of a scenario file's data by name (unnamed: ``entry <k>``; the first of
    a name twice)."""
    out: dict[str, dict] = {}
    for k, e in enumerate(data.get("schedule", [])):
        if isinstance(e, dict):
            out.setdefault(e.get("name", f"entry {k}"), e)
    return out


def resolve(name: str, data: dict, fail: Callable[[str], Exception] = ScenarioError) -> Address:
    """The Address of a name (``cart.m2``, ``initial.dq[4]``, ``motors.travel.M_start``,
    ``simulation.stop_time``, ``schedule.<entry name>.travel_brake``) in the scenario file's data
    (its schedule entries); fail(problem) makes the error."""
    section, _, rest = name.partition(".")
    if section not in SECTIONS or not rest:
        close = difflib.get_close_matches(section, SECTIONS, n=1)
        raise fail("a parameter is named <section>.<key> with section one of " + ", ".join(SECTIONS)
                   + (f" (did you mean {close[0]}?)" if close else "") + ", e.g. cart.m2")
    if section == "cart":
        _known(rest, CART_KEYS, fail, "cart parameter")
        return Address(name, section, rest)
    if section == "initial":
        _known(rest, CART_START, fail, "start value (q[1]..q[6], dq[1]..dq[6])")
        return Address(name, section, rest)
    if section == "simulation":
        _known(rest, SIMULATION_KEYS, fail, "simulation setting")
        return Address(name, section, rest)
    if section == "motors":
        role, _, key = rest.partition(".")
        _known(role, DRIVES, fail, "drive")
        _known(key, DRIVE_KEYS, fail, f"key of motors.{role}")
        return Address(name, section, key, role)
    entry, _, key = rest.rpartition(".")
    names = list(_entries(data))
    if entry not in names:
        raise fail(f"the scenario has no schedule entry {entry!r} (entries: {', '.join(names) or 'none'}); "
                   "write schedule.<entry name>.<key>, e.g. schedule.travel stop.travel_brake")
    if key not in SCHEDULE_KEYS:
        raise fail(f"unknown key {key!r} of schedule entry {entry!r}: write schedule.<entry name>.<key> "
                   f"with key one of {', '.join(SCHEDULE_KEYS)}")
    return Address(name, section, key, entry)


def _known(key: str, allowed, fail, what: str) -> None:
    if key not in allowed:
        close = difflib.get_close_matches(key, list(allowed), n=3)
        raise fail(f"unknown {what} {key!r}" + (f"; did you mean {' or '.join(close)}?" if close else
                                                 f"; known: {', '.join(sorted(allowed))}"))


def resolve_set(name: str, data: dict) -> Address:
    """The Address of a ``--set`` name: as ``resolve``, and the short spellings (bare names are the
    cart's keys and the simulation settings; ``q[6]``; ``travel.NAME`` for ``motors.travel.NAME``);
    ScenarioError for an unknown name, with the closest names."""
    name = name.strip()
    start = _START.match(name.removeprefix("initial."))
    head, dot, _ = name.partition(".")
    if start:
        full = f"initial.{start[1]}[{start[2]}]"
    elif not dot and name in CART_KEYS:
        full = f"cart.{name}"
    elif not dot and name in SIMULATION_KEYS:
        full = f"simulation.{name}"
    elif not dot and name in DRIVE_KEYS:
        raise ScenarioError(f"{name!r} is a motor parameter: give the drive, "
                            + " or ".join(f"{role}.{name}" for role in DRIVES))
    else:
        full = f"motors.{name}" if head in DRIVES else name
    if head == "schedule":
        return resolve(full, data)
    try:
        return resolve(full, data)
    except ScenarioError:
        pass
    spellings = [*known_names(), *[f"cart.{n}" for n in CART_KEYS], *[f"initial.{n}" for n in CART_START]]
    close = difflib.get_close_matches(name, spellings, n=3, cutoff=0.6)
    hint = f"did you mean {' or '.join(close)}?" if close else \
        "names: cart parameters (m2, cart.L), travel.NAME / hoist.NAME (motor parameters), " \
        "q[i] / dq[i] (start values), simulation.NAME, schedule.<entry name>.<key>"
    raise ScenarioError(f"unknown name {name!r}; {hint}")


def known_names() -> list[str]:
    """Every name ``--set`` takes but a schedule entry's (one spelling each)."""
    return [*CART_KEYS, *CART_START, *[f"{role}.{k}" for role in DRIVES for k in DRIVE_KEYS],
            *[f"simulation.{k}" for k in SIMULATION_KEYS]]
