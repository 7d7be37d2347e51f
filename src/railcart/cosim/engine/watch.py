"""What a run reports and checks between its steps: the tqdm bar, JSON progress lines and the
wall-clock limit (``railcart simulate --progress``, ``--timeout``).

``master.run`` makes one ``Watch`` per run (or none: no bar, no JSON, no timeout) and the master
calls it where it returns to Python: after every step of the general path, at the Python stream's
checks and between the C stream's calls, whose length (``chunk``) the watch bounds so that a
call lasts about ``CALL_SECONDS`` of wall time (at least one step). A limit is checked there:
a single communication step is never cut.

JSON progress (``progress="json"``): one object per line, written to ``stream`` (stderr by default,
as progress bars and ``timeout(1)`` do: stdout keeps the command's own report), flushed at once::

    {"progress": "run", "name": "full_cycle", "t": 1.25, "stop_time": 25.0, "fraction": 0.05,
     "wall": 0.61, "rows": 1251}

at most one per 1 % of the run or per 0.5 s of wall time (whichever comes first: never more than
about 100 + 2 per second of wall time), and a last one with ``"done": true`` and the run's
``"status"`` (ok, failed, interrupted, timeout). Times in s; ``wall`` since the run began (the FMUs'
loading included); ``rows``: result rows recorded so far.
"""

from __future__ import annotations

import json
import math
import sys
import time

#: the C stream's calls last about this long when a watch needs to see the run (s of wall time)
CALL_SECONDS = 0.1
#: JSON lines: at most one per this fraction of the run, or per this much wall time (s)
JSON_FRACTION, JSON_SECONDS = 0.01, 0.5
PROGRESS_KINDS = ("bar", "json", "none")


class RunTimeout(Exception):
    """The run passed its wall-clock limit (raised between communication steps)."""

    def __init__(self, timeout: float, t: float, t_end: float, wall: float):
        self.timeout, self.t, self.t_end, self.wall = timeout, t, t_end, wall
        super().__init__(f"run stopped by --timeout {timeout:g} s at t = {t:.6g} s of {t_end:g} s "
                         f"(wall {wall:.1f} s)")


def check_timeout(timeout: float | None) -> float | None:
    """timeout (s of wall time) as a float, or None; ValueError naming a bad value."""
    if timeout is None:
        return None
    try:
        x = float(timeout)
    except (TypeError, ValueError):
        raise ValueError(f"timeout = {timeout!r}: a number of seconds > 0") from None
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"timeout = {timeout!r} s: must be a finite number of seconds > 0")
    return x


def check_progress(progress) -> None:
    """progress as ``master.run`` takes it: None, True, False or one of PROGRESS_KINDS."""
    if progress is None or isinstance(progress, bool) or progress in PROGRESS_KINDS:
        return
    raise ValueError(f"progress = {progress!r}: one of {', '.join(PROGRESS_KINDS)} (or None, True, False)")


class Watch:
    """A run's progress and wall-clock limit, as the master sees it: ``n`` (s simulated so far),
    ``update(dt)``, ``check()`` (RunTimeout when past the limit), ``chunk()`` (steps for the next
    C stream call), ``close(status)``.

    bar: a tqdm bar (or None); json_stream: where the JSON lines go (None: none); timeout (s of
    wall time from ``started``, a ``time.perf_counter()``); h: the communication step (s); rows:
    an object whose ``len`` is the rows recorded (result.Rows), set by the run when it has them.
    """

    def __init__(self, t_end: float, h: float, name: str = "", bar=None, json_stream=None,
                 timeout: float | None = None, started: float | None = None, every: int = 500):
        self.t_end, self.h, self.name = float(t_end), float(h), name
        self.bar, self.json, self.timeout = bar, json_stream, timeout
        self.started = time.perf_counter() if started is None else started
        self.every = every  # steps per C call with a bar alone (master.PROGRESS_EVERY)
        self.n = 0.0
        self.rows = None
        self._loop: tuple[float, float] | None = None  # (wall, n) when the stepping began
        self._json_at = (-math.inf, -math.inf)  # (wall, fraction) of the last JSON line
        self.lines = 0  # JSON lines written

    def wall(self) -> float:
        return time.perf_counter() - self.started

    def update(self, dt: float) -> None:
        """dt more seconds simulated; the bar moved and a JSON line written when one is due."""
        if self._loop is None:
            self._loop = time.perf_counter(), self.n
        self.n += dt
        if self.bar is not None:
            self.bar.update(dt)
        if self.json is not None:
            wall, fraction = self.wall(), self.fraction()
            last_wall, last_fraction = self._json_at
            if fraction >= last_fraction + JSON_FRACTION or wall >= last_wall + JSON_SECONDS:
                self._emit({"t": self._t(), "stop_time": self.t_end, "fraction": fraction, "wall": wall,
                            "rows": self._rows()})
                self._json_at = wall, fraction

    def start(self) -> None:
        """The stepping begins (the first JSON line, at t = 0; the rate of steps is measured from here)."""
        self._loop = time.perf_counter(), self.n
        if self.json is not None:
            wall = self.wall()
            self._emit({"t": 0.0, "stop_time": self.t_end, "fraction": 0.0, "wall": wall,
                        "rows": self._rows()})
            self._json_at = wall, 0.0

    def check(self) -> None:
        """RunTimeout when the run has used up its wall-clock limit."""
        if self.timeout is not None:
            wall = self.wall()
            if wall >= self.timeout:
                raise RunTimeout(self.timeout, self._t(), self.t_end, wall)

    def chunk(self, most: int = 1 << 14) -> int:
        """Communication steps for the next call into C (1 to most): about CALL_SECONDS of wall time
        at the rate measured so far, and no more than the time left before the limit allows."""
        if self.json is None and self.timeout is None:
            return self.every
        if self._loop is None or self.n <= self._loop[1]:
            return 1  # no rate measured yet: one step, then measure
        spent = time.perf_counter() - self._loop[0]
        rate = (self.n - self._loop[1]) / self.h / max(spent, 1e-9)  # steps per second of wall time
        n = rate * CALL_SECONDS
        if self.timeout is not None:
            n = min(n, rate * max(self.timeout - self.wall(), 0.0))
        return int(min(max(n, 1), most))

    def close(self, status: str = "ok", t: float | None = None) -> None:
        """The bar closed; the last JSON line (``"done": true``, the status, the time reached)."""
        if self.bar is not None:
            self.bar.close()
        if self.json is not None:
            t = self._t() if t is None else min(float(t), self.t_end)
            self._emit({"done": True, "status": status, "t": t, "stop_time": self.t_end,
                        "fraction": t / self.t_end if self.t_end > 0 else 1.0, "wall": self.wall(),
                        "rows": self._rows()})

    def _t(self) -> float:
        return min(self.n, self.t_end)

    def fraction(self) -> float:
        return self._t() / self.t_end if self.t_end > 0 else 1.0

    def _rows(self) -> int:
        return len(self.rows) if self.rows is not None else 0

    def _emit(self, data: dict) -> None:
        for key, digits in (("t", 9), ("fraction", 6), ("wall", 3)):  # (rounding keeps the order)
            data[key] = round(float(data[key]), digits)
        line = {"progress": "run", **({"name": self.name} if self.name else {}), **data}
        self.json.write(json.dumps(line, allow_nan=False) + "\n")
        self.json.flush()
        self.lines += 1


def watch(progress, timeout: float | None, n_total: int, t_end: float, h: float, name: str,
          started: float, bar_from: int, every: int, json_stream=None) -> Watch | None:
    """The run's Watch, or None when it shows nothing and has no limit. progress: None (a tqdm bar
    on a terminal from bar_from steps on), True or "bar" (a bar), False or "none" (nothing), "json"
    (JSON lines on json_stream, default stderr)."""
    check_progress(progress)
    bar = None
    if progress in (None, True, "bar") and not (progress is None and n_total < bar_from):
        from tqdm import tqdm

        bar = tqdm(total=t_end, desc=name, unit="s", unit_scale=False,
                   disable=None if progress is None else False,
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s simulated "
                              "[{elapsed}<{remaining}]")
    stream = (json_stream or sys.stderr) if progress == "json" else None
    if bar is None and stream is None and timeout is None:
        return None
    return Watch(t_end, h, name, bar, stream, timeout, started, every)


class StudyLines:
    """JSON progress of a study (``railcart sweep`` / ``railcart optimize --progress json``), in place
    of its tqdm bar: a line per finished run, ``{"progress": "study", "name": ..., "run": 17,
    "status": "ok", "done": 18, "total": 40, "failed": 1, "wall": 12.3}`` (done: runs recorded,
    those of an earlier call included; wall: s since this call began), and a last line with
    ``"end": true``. The bar's interface as the studies use it: ``update(n)``, ``set_postfix_str``,
    ``close()``; ``run`` = (run, status, failed) of the run that ``update`` reports (else the line
    has no run)."""

    def __init__(self, kind: str, name: str, total: int, done: int = 0, failed: int = 0, stream=None):
        self.kind, self.name, self.total, self.n, self.failed = kind, name, int(total), int(done), int(failed)
        self.stream = stream or sys.stderr
        self.started = time.perf_counter()
        self.run: tuple | None = None

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        """(the bar's failure count: the JSON lines carry "failed")"""

    def update(self, n: int = 1) -> None:
        self.n += n
        line = {}
        if self.run is not None:
            run, status, failed = self.run  # failed None: counted here
            self.failed = failed if failed is not None else self.failed + (status != "ok")
            line = {"run": int(run), "status": status}
            self.run = None
        self._emit({**line, "done": self.n, "total": self.total, "failed": self.failed})

    def close(self) -> None:
        self._emit({"end": True, "done": self.n, "total": self.total, "failed": self.failed})

    def _emit(self, data: dict) -> None:
        line = {"progress": self.kind, "name": self.name, **data,
                "wall": round(time.perf_counter() - self.started, 3)}
        self.stream.write(json.dumps(line, allow_nan=False) + "\n")
        self.stream.flush()
