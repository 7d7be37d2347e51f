"""The table a run returns: one row per recorded communication point, columns by name."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from railcart.cosim.results import formats
from railcart.cosim.scenarios.schedule import Event
from railcart.runtime.status import Status
from railcart.system import CART_INPUTS

INPUT_COLUMNS = ("time", *CART_INPUTS)


@dataclass(frozen=True)
class LogRecord:
    """A message an FMU sent to the logger callback."""

    instance: str
    status: int  # fmi2Status: 0 ok, 1 warning, 2 discard, 3 error, 4 fatal
    category: str
    message: str

    def __str__(self) -> str:
        return f"[{self.instance}] {Status(self.status).label if 0 <= self.status < 6 else self.status}: " \
               f"{self.message}"


@dataclass
class Result:
    """Recorded signals (``table``: numpy structured array; ``result["v_cart"]`` a column).

    status: "ok", "failed" (an FMU call failed; ``message`` is the FMU's message and
    the table ends at the last completed communication point), "interrupted" or "timeout"
    (past ``run``'s wall-clock limit; ``message`` says where it stopped, the rows up to then kept).
    """

    table: np.ndarray
    scenario_name: str
    algorithm: str  # gauss-seidel, jacobi or monolithic
    step: float  # communication (or output) step (s)
    status: str = "ok"
    message: str = ""
    events: list[Event] = field(default_factory=list)
    log: list[LogRecord] = field(default_factory=list)
    units: dict[str, str] = field(default_factory=dict)
    stop_time: float = 0.0  # requested (s)
    elapsed: float = 0.0  # wall-clock time (s)
    steps: int = 0  # communication steps done
    notes: list[str] = field(default_factory=list)
    loop: tuple[float, float] = (0.0, 0.0)  # wall-clock and CPU time (s) from the first exchange to the last
    #: the run's parameters, name -> (value, unit, description) (``cart.m2``): data_1 of a MAT file
    parameters: dict[str, tuple[float, str, str]] = field(default_factory=dict)

    # -- access ------------------------------------------------------------------------------
    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def names(self) -> tuple[str, ...]:
        return self.table.dtype.names

    def __getitem__(self, name: str) -> np.ndarray:
        return self.table[name]

    def __contains__(self, name: str) -> bool:
        return name in self.table.dtype.names

    def __len__(self) -> int:
        return len(self.table)

    @property
    def time(self) -> np.ndarray:
        return self.table["time"]

    @property
    def t_end(self) -> float:
        return float(self.table["time"][-1]) if len(self.table) else 0.0

    def to_dict(self) -> dict[str, np.ndarray]:
        return {n: self.table[n] for n in self.names}

    def event_times(self) -> dict[str, float]:
        return {e.name: e.time for e in self.events}

    def until(self, t: float) -> Result:
        """A copy with the rows up to time t (s) only."""
        import dataclasses

        return dataclasses.replace(self, table=self.table[self.time <= t + 1e-9])

    def raise_for_status(self) -> Result:
        if not self.ok:
            raise RunError(self)
        return self

    def describe(self, message: bool = True, wall_clock: bool = True) -> str:
        """One line: what ran and how it ended (message=False: a failed run without its message;
        wall_clock=False: without the run's wall-clock time, for what must not change between
        runs of the same scenario, e.g. a plot's title)."""
        head = (f"{self.scenario_name}: {self.algorithm}, step {self.step * 1e3:g} ms, "
                f"{len(self)} rows to t = {self.t_end:.6g} s")
        if self.ok:
            return head + (f" ({self.elapsed:.1f} s wall clock)" if wall_clock else "")
        return head + f"; {self.status.upper()}" + (f": {self.message}" if message else "")

    def to_pandas(self, time_index: bool = True):
        """The table as a pandas DataFrame (float64 columns by name; the time in s as its index
        unless time_index is False); ``df.attrs["units"]`` maps each column to its unit."""
        import pandas as pd

        df = pd.DataFrame({n: self.table[n] for n in self.names})
        if time_index and "time" in df:
            df = df.set_index("time")
        df.attrs["units"] = {n: self.units.get(n, "") for n in self.names}
        df.attrs["scenario"] = self.scenario_name
        return df

    # -- files -------------------------------------------------------------------------------
    def to_csv(self, path: str | Path, columns=None, units: bool = False) -> Path:
        """Write the table (or some columns) as CSV (``railcart.cosim.results.formats``: a header of the
        plain names, LF line endings); units=True: titles of ``name [unit]``. Returns the path."""
        return formats.write_csv(self, path, columns, units)

    def write(self, path: str | Path, format: str | None = None, columns=None,
              csv_units: bool = False) -> Path:
        """Write the table as CSV, MAT (Modelica layout), MATLAB or Parquet (format from the
        extension unless given; they must agree); csv_units: CSV titles ``name [unit]``."""
        return formats.write(self, path, format, columns, csv_units)

    def write_inputs_csv(self, path: str | Path, interval: float | None = 0.01, average: bool = True) -> Path:
        """time, M1, M2, M1st, M2st every ``interval`` s (None: every row): an input file for
        ``fmpy simulate build/RailCart.fmu --input-file``.

        average: each row holds the mean of the inputs over the interval that starts there
        (the master holds each input over its communication step, so the mean is exact); an
        importer that holds the row's values over its step of ``interval`` s (fmpy simulate
        with ``--output-interval`` equal to it) then gives the cart the same impulse in every
        interval as the master did. The torques at the drum and at the slow-speed shaft enter
        open loop there: point samples would let the drum and cart speeds drift.
        False: the inputs at the row times (as the master set them there).
        """
        t = self.time
        cols = INPUT_COLUMNS[1:]
        if not interval:
            return self.to_csv(path, INPUT_COLUMNS, units=False)
        grid = np.arange(0.0, t[-1] + interval / 2, interval)
        grid = grid[grid <= t[-1] + 1e-9]
        if average:
            # each recorded row's inputs hold from its time to the next row's (the master records
            # every communication point and every event unless output_interval is set)
            dt = np.diff(t)
            out = {"time": grid}
            for c in cols:
                u = self.table[c]
                cum = np.concatenate([[0.0], np.cumsum(u[:-1] * dt)])
                ends = np.minimum(grid + interval, t[-1])
                width = ends - grid
                mean = (np.interp(ends, t, cum) - np.interp(grid, t, cum)) / np.where(width > 0, width, 1.0)
                last = u[np.searchsorted(t, grid - 1e-9).clip(max=len(t) - 1)]
                out[c] = np.where(width > 1e-12, mean, last)
            sub = Result(table_from_columns(out), self.scenario_name, self.algorithm, interval)
        else:
            idx = np.searchsorted(t, grid - 1e-9)
            idx = idx[(idx < len(t)) & (np.abs(t[np.minimum(idx, len(t) - 1)] - grid) < 1e-9)]
            sub = Result(self.table[idx], self.scenario_name, self.algorithm, self.step)
        return sub.to_csv(path, INPUT_COLUMNS, units=False)


class RunError(RuntimeError):
    """A run that did not finish; ``.result`` keeps what was computed."""

    def __init__(self, result: Result):
        self.result = result
        super().__init__(result.describe())


def read(path: str | Path, format: str | None = None) -> Result:
    """A result file (CSV, MAT, Parquet as written here, or fmpy's CSV) as a Result: columns
    as float64 (booleans 0/1), units from the file; a file with none gets the cart's by name."""
    columns, units, meta = formats.read_parts(path, format)
    t = columns["time"]
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return Result(table_from_columns(columns), meta.get("scenario") or Path(path).stem,
                  meta.get("algorithm", ""), meta.get("step", step), meta.get("status", "ok"),
                  meta.get("message", ""),
                  units=units, stop_time=meta.get("stop_time", float(t[-1]) if len(t) else 0.0),
                  parameters=meta.get("parameters", {}))


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """A CSV written by ``Result.to_csv`` (or fmpy) back as columns by name (units dropped)."""
    return read(path, "csv").to_dict()


def table_from_columns(columns: dict[str, list | np.ndarray]) -> np.ndarray:
    """A structured array (float64 columns) from columns by name."""
    names = list(columns)
    n = len(columns[names[0]]) if names else 0
    arr = np.zeros(n, dtype=[(name, "f8") for name in names])
    for name in names:
        arr[name] = columns[name]
    return arr
