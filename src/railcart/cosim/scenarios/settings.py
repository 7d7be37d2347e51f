"""Changes to a scenario from the command line: ``--set NAME=VALUE`` and the run options.

A NAME is a scenario value's address (``railcart.cosim.scenarios.address``, the same names a study file
gives: ``cart.m2``, ``motors.travel.M_start``, ``initial.q[6]``, ``simulation.tolerance``,
``schedule.travel stop.travel_brake``) or a short spelling of it: ``m2`` (bare names are the
cart's keys and the simulation settings), ``travel.lambda_k``, ``q[6]``. ``travel.preset=NAME``
starts the drive afresh from that preset, ``travel.torque=N.m`` makes it a constant torque.

Values are read by ``address.parse_value`` (true/false, an integer, a float), else kept as text
(a preset, a table, an algorithm, a value with a unit: ``m2=5t``, ``cart.L=600cm``,
``travel.n_0=1500rpm``, which the scenario reader converts to the key's unit,
``railcart.quantity``). The changed scenario is validated exactly as a file is
(``scenario.parse``): a bad name or value raises ScenarioError naming the ``--set`` item, the
key, the value and the allowed range, before anything runs. The recorded columns and the
``--outputs`` globs: ``columns``, ``expand``.
"""

from __future__ import annotations

import dataclasses
import difflib
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from railcart.cosim.scenarios.address import Address, parse_value, put, resolve_set
from railcart.cosim.scenarios.scenario import CART_OUTPUTS, Scenario, ScenarioError, parse, to_data
from railcart.system import CART_INPUTS, MOTOR_INPUTS, MOTOR_OUTPUTS


def split(item: str) -> tuple[str, str]:
    """NAME=VALUE -> (NAME, VALUE text); ScenarioError without '='."""
    name, eq, value = item.partition("=")
    if not eq or not name.strip():
        raise ScenarioError(f"--set {item!r}: give NAME=VALUE, e.g. --set m2=5000 or --set 'q[6]=0.05'")
    return name.strip(), value


def apply(sc: Scenario, items: Sequence[str] = (), options: dict[str, Any] | None = None) -> Scenario:
    """sc with ``--set`` items (NAME=VALUE) and options (simulation key -> value, e.g. from
    ``--step``; None values are left out), validated as a file; ScenarioError names the item."""
    data = to_data(sc)
    changes: list[tuple[str, Address, Any]] = []
    for item in items:
        name, text = split(item)
        try:
            a = resolve_set(name, data)
        except ScenarioError as exc:
            raise ScenarioError(f"--set {item}: {exc}") from None
        changes.append((f"--set {item}", a, parse_value(text)))
    for key, value in (options or {}).items():
        if value is not None:
            flag = "--" + key.replace("_", "-")
            shown = ",".join(value) if isinstance(value, (list, tuple)) else value
            changes.append((f"{flag} {shown}", Address(f"simulation.{key}", "simulation", key), value))
    if not changes:
        return sc
    put(data, [(a, value) for _, a, value in changes])
    where = str(sc.path or sc.name)
    try:
        new = parse(data, Path(where))
    except ScenarioError as exc:
        raise _blame(exc, where, changes) from None
    return dataclasses.replace(new, path=sc.path)


def _toml_key(path: tuple[str, ...]) -> str:
    """The key as a scenario message names it: cart.m2, initial."q[6]", motors.travel.lambda_k."""
    if path[0] == "initial":
        return f'initial."{path[1]}"'
    return ".".join(path)


def _blame(exc: ScenarioError, where: str, changes) -> ScenarioError:
    """The file's message with the --set item (or option) that the failing key came from."""
    text = str(exc)
    rest = text[len(where) + 2:] if text.startswith(where + ": ") else text
    hits = [label for label, a, _ in changes
            if rest.startswith(_toml_key(a.path) + " ") or rest.startswith(_toml_key(a.path) + ":")
            or rest.startswith(".".join(a.path[:2]) + " (")]  # motors.travel (preset ...): ...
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
