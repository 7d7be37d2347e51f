"""The schedule at run time: which motor is on, which brake applied, and when entries fire.

Each entry fires once: a time entry when the master reaches its time (the master
shortens a step to land on it), a condition entry at the first communication
point where its condition holds on the outputs there. An entry with ``after``
is armed only once that entry has fired. Before any entry, motors are off and
brakes released.

Public API for a host that runs the schedule itself (the master, the monolithic reference):
``update(t, values)`` fires what is due at a communication point; ``armed()`` lists the entries
that may fire now; ``fire(entry, t)`` fires one of them at a time the host found itself (a
condition located inside an integration, a replayed time); ``next_time``/``next_due`` give the
time entries ahead; ``settings`` what the fired entries set; ``fired`` (name -> t, read only)
and ``events`` what fired.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from railcart.cosim.scenarios.scenario import Entry

TIME_EPS = 1e-9  # s: a time entry fires when t >= at - TIME_EPS


@dataclass(frozen=True)
class Event:
    """An entry that fired: at time t (s), name, trigger and what it switched."""

    time: float
    name: str
    trigger: str
    action: str

    def __str__(self) -> str:
        return f"t = {self.time:.6g} s: {self.name} ({self.trigger}): {self.action}"


@dataclass
class Settings:
    """Schedule outputs: motor directions and brake moments (N·m)."""

    travel: int = 0
    hoist: int = 0
    travel_brake: float = 0.0  # M1st
    hoist_brake: float = 0.0  # M2st

    def apply(self, entry: Entry) -> None:
        for key in ("travel", "hoist", "travel_brake", "hoist_brake"):
            value = getattr(entry.action, key)
            if value is not None:
                setattr(self, key, value)


class Schedule:
    """Fires the entries of a scenario and holds the settings they produce."""

    def __init__(self, entries: tuple[Entry, ...]):
        self.entries = entries
        self.fired: dict[str, float] = {}
        self.settings = Settings()
        self.events: list[Event] = []
        self._cache_key, self._cache = -1, []

    def _armed(self, e: Entry) -> bool:
        return e.name not in self.fired and (e.after is None or e.after in self.fired)

    def update(self, t: float, values: dict[str, float] | None) -> list[Event]:
        """Fire every armed entry due at t; values (outputs at t) for conditions, None: times only."""
        new = []
        changed = True
        while changed:  # an entry may arm another that is due at the same instant
            changed = False
            for e in self.entries:
                if not self._armed(e):
                    continue
                if e.at is not None:
                    due = t >= e.at - TIME_EPS
                else:
                    due = values is not None and e.when.holds(values)
                if due:
                    new.append(self._fire(e, t))
                    changed = True
        return new

    def armed(self) -> list[Entry]:
        """The entries that may fire now: not fired, and their ``after`` entry (if any) fired."""
        return [e for e in self.entries if self._armed(e)]

    def fire(self, entry: Entry | str, t: float) -> Event:
        """Fire one armed entry (or the entry of that name) at t (s), whatever its trigger says:
        for a host that found the time itself (a condition located inside an integration, a
        replayed event). Entries it arms fire at the next ``update``. Raises ValueError if the
        entry is not armed (fired already, or its ``after`` entry has not fired)."""
        e = self.entry(entry) if isinstance(entry, str) else entry
        if e not in self.entries:
            raise ValueError(f"{e.name!r} is not an entry of this schedule")
        if not self._armed(e):
            why = "fired already" if e.name in self.fired else f"'{e.after}' has not fired"
            raise ValueError(f"schedule entry {e.name!r} is not armed: {why}")
        return self._fire(e, t)

    def entry(self, name: str) -> Entry:
        """The entry of that name (KeyError if none)."""
        for e in self.entries:
            if e.name == name:
                return e
        raise KeyError(f"no schedule entry {name!r}")

    def _fire(self, e: Entry, t: float) -> Event:
        self.fired[e.name] = t
        self.settings.apply(e)
        ev = Event(t, e.name, e.trigger(), str(e.action))
        self.events.append(ev)
        return ev

    def waits_on_condition(self) -> bool:
        """True while an entry that fires on a condition has not fired (it needs the outputs)."""
        return any(e.when is not None and e.name not in self.fired for e in self.entries)

    def _times(self) -> list[float]:
        """The times of the time entries not fired yet, sorted (kept until an entry fires)."""
        if self._cache_key != len(self.fired):
            self._cache = sorted(e.at for e in self.entries if e.name not in self.fired and e.at is not None)
            self._cache_key = len(self.fired)
        return self._cache

    def next_due(self) -> float:
        """The earliest time of a time entry not fired yet (inf if none): ``update(t, None)`` can
        fire nothing while t < next_due() - TIME_EPS."""
        times = self._times()
        return times[0] if times else math.inf

    def next_time(self, t: float) -> float | None:
        """The earliest time entry after t that is (or may become) due; None if there is none."""
        times = self._times()
        k = bisect.bisect_right(times, t + TIME_EPS)
        return times[k] if k < len(times) else None
