"""Reading railcart's TOML files (scenarios, studies, optimizations): the file, its table, and the
checks of its keys with messages that name the file, the key and the value (``Reader``).

Every error is raised as the class the caller gives (ScenarioError, StudyError, ...). A number
may be a text with a unit ("5 t"), converted to the key's unit (``railcart.quantity``).
"""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path
from typing import Any

from railcart import quantity


def show(value: Any) -> str:
    """repr(value), cut to 80 characters (how a message shows a value)."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def find_toml(name_or_path: str | Path, folder: Path, kind: str, kinds: str, error: type[Exception]) -> Path:
    """A TOML file by path, or by name (with or without .toml) in folder; else error naming the
    shipped files of that kind (kind and its plural kinds: scenario/scenarios, study/studies)."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    for cand in (folder / p.name, folder / f"{p.name}.toml"):
        if cand.is_file():
            return cand
    known = ", ".join(sorted(f.stem for f in folder.glob("*.toml"))) if folder.is_dir() else "none"
    raise error(f"{name_or_path}: no such {kind} file (shipped {kinds}: {known})")


def read_toml(path: Path, error: type[Exception]) -> dict:
    """The table of a TOML file; what cannot be read, is not UTF-8 or not TOML raises error naming
    the file (and the byte and line of a bad byte)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot be read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise error(f"{path}: not UTF-8 text (TOML files are UTF-8): byte {exc.start} "
                    f"(line {line}) is {raw[exc.start:exc.start + 1]!r}") from None
    return toml_table(text, str(path), error)


def toml_table(text: str, name: str, error: type[Exception]) -> dict:
    """The table of TOML text; invalid TOML raises error naming name (also TOML nested more
    deeply than Python's parser can follow: tomllib recurses per level)."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{name}: not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{name}: cannot be read: its arrays or tables are nested too deeply (more than "
                    "Python's recursion limit); no scenario or study needs more than a few levels") from None


class Reader:
    """The checks of a file's keys; every problem is error("<file>: <key> = <value>: <problem>")."""

    def __init__(self, label: str | Path, error: type[Exception]):
        self.file = str(label)
        self.error = error

    def fail(self, key: str, value: Any, problem: str) -> Exception:
        return self.error(f"{self.file}: {key} = {show(value)}: {problem}")

    def unknown(self, table: dict, allowed, where: str) -> None:
        """A key of table that is not in allowed fails, with the closest allowed ones."""
        for key in table:
            if key not in allowed:
                close = difflib.get_close_matches(key, list(allowed), n=3)
                hint = f"; did you mean {' or '.join(close)}?" if close else \
                    f"; known keys: {', '.join(sorted(allowed))}"
                raise self.fail(f"{where}{key}", table[key], "unknown key" + hint)

    def table(self, data: dict, key: str, where: str = "") -> dict:
        value = data.get(key, {})
        if not isinstance(value, dict):
            raise self.fail(where + key, value, "must be a table ([" + key + "])")
        return value

    def number(self, key: str, value: Any, positive: bool = False, nonneg: bool = False,
               unit: str | None = None) -> float:
        """value as a float; with unit, a text with a unit ("5 t") converted to it (railcart.quantity)."""
        shown = value
        if unit is not None and isinstance(value, str):
            try:
                value = quantity.in_unit(value, unit, key)
            except quantity.QuantityError as exc:
                raise self.fail(key, value, str(exc)) from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(key, value, "must be a number" + (f" (in {unit}, or with a unit, e.g. '5 t')"
                                                               if unit not in (None, "1") else ""))
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(key, shown, "must be finite")
        if positive and not x > 0:
            raise self.fail(key, shown, "must be > 0")
        if nonneg and x < 0:
            raise self.fail(key, shown, "must be >= 0")
        return x

    def integer(self, key: str, value: Any, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise self.fail(key, value, f"must be an integer in [{lo}, {hi}]")
        return value
