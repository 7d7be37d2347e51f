"""Changes to a scenario from the command line: ``--set NAME=VALUE`` and the run options.

Names as the scenario files and docs/parameters.md give them:

    m2=5000                  cart parameter (bare names are the cart's: [cart])
    cart.L=9                 cart parameter
    travel.lambda_k=2.2      motor parameter of a drive ([motors.travel]); also hoist.NAME,
                             motors.travel.NAME; travel.preset=NAME starts the drive afresh from
                             that preset, travel.torque=N.m makes it a constant torque
    q[6]=0.05                start value ([initial]; also initial.q[6])
    simulation.tolerance=1e-8   run setting ([simulation])
    schedule.travel stop.travel_brake=1500
                             a key of the schedule's entry of that name (at, when, travel,
                             hoist, travel_brake, hoist_brake; as a study file names it; ``at``
                             replaces the entry's ``when`` and the other way round)

Values are read by ``railcart.fmi.ssp.parse_value`` (true/false, an integer, a float), else
kept as text (a preset, a table, an algorithm, a value with a unit: ``m2=5t``, ``cart.L=600cm``,
``travel.n_0=1500rpm``, which the scenario reader converts to the key's unit,
``railcart.quantity``). The changed scenario is validated exactly as a file is
(``scenario.checked``): a bad name or value raises ScenarioError naming the ``--set`` item, the
key, the value and the allowed range, before anything runs.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from railcart.physics import parameters as par
from railcart.system import CART_INPUTS, DRIVES, MOTOR_INPUTS, MOTOR_OUTPUTS

from .scenario import (
    CART_OUTPUTS,
    CART_SETTINGS,
    CART_START,
    DRIVE_KEYS,
    ENTRY_KEYS,
    SIMULATION_KEYS,
    Scenario,
    ScenarioError,
    parse,
    to_data,
)

#: the keys of a schedule entry --set may change (as a study's schedule.<entry>.<key>)
SCHEDULE_KEYS = tuple(k for k in ENTRY_KEYS if k not in ("name", "after"))
#: bare names of --set: the cart's parameters and settings, the start values
CART_NAMES = (*par.BY_NAME, *CART_SETTINGS)
_START = re.compile(r"^(d?q)\[\s*([1-6])\s*\]$")


def parse_value(text: str) -> Any:
    """A --set value: ``railcart.fmi.ssp.parse_value`` (bool, int, float), else the text itself."""
    from railcart.fmi.ssp import parse_value as ssp_value

    try:
        return ssp_value(text)
    except ValueError:
        return text.strip()


def resolve(name: str) -> tuple[str, ...]:
    """The TOML key path of a --set name: ("cart", "m2"), ("motors", "travel", "lambda_k"),
    ("initial", "q[6]"), ("simulation", "tolerance"); ScenarioError for an unknown name."""
    name = name.strip()
    start = _START.match(name.removeprefix("initial."))
    if start:
        return ("initial", f"{start[1]}[{start[2]}]")
    head, dot, rest = name.partition(".")
    if not dot:
        if name in CART_NAMES:
            return ("cart", name)
        if name in SIMULATION_KEYS:
            return ("simulation", name)
        if name in DRIVE_KEYS:
            raise ScenarioError(f"{name!r} is a motor parameter: give the drive, "
                                + " or ".join(f"{role}.{name}" for role in DRIVES))
    elif head == "cart" and rest in CART_NAMES:
        return ("cart", rest)
    elif head == "simulation" and rest in SIMULATION_KEYS:
        return ("simulation", rest)
    elif head == "schedule":  # schedule.<entry name>.<key>: the entry is found in the scenario
        entry, _, key = rest.rpartition(".")
        if entry and key in SCHEDULE_KEYS:
            return ("schedule", entry, key)
        raise ScenarioError(f"{name!r}: write schedule.<entry name>.<key> with key one of "
                            + ", ".join(SCHEDULE_KEYS) + ", e.g. 'schedule.travel stop.travel_brake=1500'")
    else:
        if head == "motors":
            head, _, rest = rest.partition(".")
        if head in DRIVES and rest in DRIVE_KEYS:
            return ("motors", head, rest)
    spellings = [*known_names(), *[f"cart.{n}" for n in CART_NAMES], *[f"initial.{n}" for n in CART_START]]
    close = difflib.get_close_matches(name, spellings, n=3, cutoff=0.6)
    hint = f"did you mean {' or '.join(close)}?" if close else \
        "names: cart parameters (m2, cart.L), travel.NAME / hoist.NAME (motor parameters), " \
        "q[i] / dq[i] (start values), simulation.NAME"
    raise ScenarioError(f"unknown name {name!r}; {hint}")


def known_names() -> list[str]:
    """Every name --set takes (one spelling each)."""
    return [*CART_NAMES, *CART_START, *[f"{role}.{k}" for role in DRIVES for k in DRIVE_KEYS],
            *[f"simulation.{k}" for k in SIMULATION_KEYS]]


def split(item: str) -> tuple[str, str]:
    """NAME=VALUE -> (NAME, VALUE text); ScenarioError without '='."""
    name, eq, value = item.partition("=")
    if not eq or not name.strip():
        raise ScenarioError(f"--set {item!r}: give NAME=VALUE, e.g. --set m2=5000 or --set 'q[6]=0.05'")
    return name.strip(), value


def apply(sc: Scenario, items: Sequence[str] = (), options: dict[str, Any] | None = None) -> Scenario:
    """sc with ``--set`` items (NAME=VALUE) and options (simulation key -> value, e.g. from
    ``--step``; None values are left out), validated as a file; ScenarioError names the item."""
    changes: list[tuple[str, tuple[str, ...], Any]] = []
    for item in items:
        name, text = split(item)
        try:
            key = resolve(name)
        except ScenarioError as exc:
            raise ScenarioError(f"--set {item}: {exc}") from None
        changes.append((f"--set {item}", key, parse_value(text)))
    for key, value in (options or {}).items():
        if value is not None:
            flag = "--" + key.replace("_", "-")
            shown = ",".join(value) if isinstance(value, (list, tuple)) else value
            changes.append((f"{flag} {shown}", ("simulation", key), value))
    if not changes:
        return sc
    data = to_data(sc)
    # a new preset or a constant torque replaces the drive's table first; the other items go on top
    for label, key, value in sorted(changes, key=lambda c: not (c[1][0] == "motors" and c[1][2] in
                                                                ("preset", "torque"))):
        try:
            _put(data, key, value)
        except ScenarioError as exc:
            raise ScenarioError(f"{label}: {exc}") from None
    where = str(sc.path or sc.name)
    try:
        new = parse(data, Path(where))
    except ScenarioError as exc:
        raise _blame(exc, where, changes) from None
    import dataclasses

    return dataclasses.replace(new, path=sc.path)


def _put(data: dict, key: tuple[str, ...], value: Any) -> None:
    if key[0] == "schedule":
        entries = [e for e in data.get("schedule", []) if isinstance(e, dict)]
        names = [e.get("name", f"entry {k}") for k, e in enumerate(entries)]
        if key[1] not in names:
            raise ScenarioError(f"the scenario has no schedule entry {key[1]!r} (entries: "
                                f"{', '.join(names) or 'none'})")
        entry = entries[names.index(key[1])]
        if key[2] in ("at", "when"):
            entry.pop("when" if key[2] == "at" else "at", None)
        entry[key[2]] = value
        return
    if key[0] == "motors":
        role, name = key[1], key[2]
        drives = data.setdefault("motors", {})
        if name in ("preset", "torque"):
            drives[role] = {name: value}
        else:
            drives.setdefault(role, {})[name] = value
        return
    data.setdefault(key[0], {})[key[1]] = value


def _toml_key(key: tuple[str, ...]) -> str:
    """The key as a scenario message names it: cart.m2, initial."q[6]", motors.travel.lambda_k."""
    if key[0] == "initial":
        return f'initial."{key[1]}"'
    return ".".join(key)


def _blame(exc: ScenarioError, where: str, changes) -> ScenarioError:
    """The file's message with the --set item (or option) that the failing key came from."""
    text = str(exc)
    rest = text[len(where) + 2:] if text.startswith(where + ": ") else text
    hits = [label for label, key, _ in changes
            if rest.startswith(_toml_key(key) + " ") or rest.startswith(_toml_key(key) + ":")
            or rest.startswith(".".join(key[:2]) + " (")]  # motors.travel (preset ...): ...
    if len(hits) == 1:
        return ScenarioError(f"{hits[0]}: {rest}")
    labels = ", ".join(label for label, _, _ in changes)
    return ScenarioError(f"{where} with {labels}: {rest}")


# ---- the recorded columns ---------------------------------------------------------------------
def columns(sc: Scenario) -> list[str]:
    """The columns a run of sc records (without outputs chosen): time, the cart's outputs and
    inputs, per drive its inputs and outputs (a constant torque: M only), as the master orders them."""
    cols = ["time", *CART_OUTPUTS, *CART_INPUTS]
    for role, d in sc.drives().items():
        cols += [f"{role}.{n}" for n in (*MOTOR_INPUTS, *(MOTOR_OUTPUTS if d.is_motor else ("M",)))]
    return cols


def pattern(text: str) -> re.Pattern:
    """A glob over signal names: * and ? are wildcards, [ ] stand for themselves (q[?], dq[*])."""
    parts = []
    for ch in text:
        parts.append(".*" if ch == "*" else "." if ch == "?" else re.escape(ch))
    return re.compile("".join(parts) + r"\Z")


def expand(patterns: Iterable[str], available: Sequence[str], what: str = "--outputs",
           where: str = "this scenario") -> list[str]:
    """Names (exact, or globs as ``pattern``; comma separated too) in the order given, each once,
    without ``time``. A name or glob that matches nothing raises ScenarioError naming it (what,
    where: how the message names the option and the source of the names)."""
    out: list[str] = []
    for raw in patterns:
        for text in (t.strip() for t in raw.split(",")):
            if not text:
                continue
            if text in available:
                hits = [text]
            else:
                rx = pattern(text)
                hits = [n for n in available if rx.match(n)]
            hits = [h for h in hits if h != "time"]
            if not hits and text != "time":
                close = difflib.get_close_matches(text, list(available), n=3)
                hint = f"; did you mean {' or '.join(close)}?" if close else ""
                listed = ", ".join(n for n in available if n != "time")
                raise ScenarioError(f"{what} {text}: no such signal in {where}{hint} (it has: {listed})")
            out += [h for h in hits if h not in out]
    return out
