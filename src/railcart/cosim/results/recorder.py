"""What a run records: the master's columns, their units, the rows of the exchanges it keeps.

The loop (``master.run``), the exchange (``master.Master``) and the recording are apart, as
FMPy separates Input, Recorder and the loop: the master hands each exchange's values (its
``row``) to the Recorder, which keeps them in a growing buffer (``result.Rows``, also written
into by the plain stretches) and makes the run's table of the wanted columns.
"""

from __future__ import annotations

import numpy as np

from railcart.cosim.results.result import table_from_columns
from railcart.system import CART_INPUTS, DRIVES, MOTOR_INPUTS, MOTOR_OUTPUTS


class Rows:
    """Recorded rows in a preallocated float64 buffer (grown by doubling when full)."""

    def __init__(self, n_cols: int, capacity: int = 1024):
        self.n_cols = n_cols
        self.data = np.empty((max(1, capacity), n_cols))
        self.n = 0

    def append(self, row) -> None:
        """One row: a sequence or array of n_cols values; anything else as a row of NaN."""
        if self.n == len(self.data):
            self.grow()
        self.data[self.n] = row if len(row) == self.n_cols else np.nan
        self.n += 1

    def grow(self) -> None:
        """Twice the room (``data`` is a new array)."""
        self.data = np.concatenate([self.data, np.empty_like(self.data)])

    def array(self) -> np.ndarray:
        """The rows recorded so far (a view)."""
        return self.data[:self.n]

    def __len__(self) -> int:
        return self.n


def columns(cart_outputs: list[str], drives: dict) -> list[str]:
    """The master's columns: time, the cart outputs and inputs, per drive (in the order of DRIVES)
    its inputs and outputs (a torque source: M only)."""
    cols = ["time", *cart_outputs, *CART_INPUTS]
    for role in DRIVES:
        d = drives.get(role)
        if d is None:
            continue
        cols += [f"{role}.{n}" for n in MOTOR_INPUTS]
        cols += [f"{role}.{n}" for n in (MOTOR_OUTPUTS if d.is_motor else ("M",))]
    return cols


def units(cart, motors: dict) -> dict[str, str]:
    """The unit of every column (cart, motors: fmus.Instance; a torque source's w in rad/s, M in N.m)."""
    u = {"time": "s"}
    u.update({n: cart.units.get(n, "") for n in (*cart.names("output"), *CART_INPUTS)})
    for role in DRIVES:
        src = motors.get(role)
        for n in (*MOTOR_INPUTS, *MOTOR_OUTPUTS):
            u[f"{role}.{n}"] = src.units.get(n, "") if src else {"w": "rad/s", "M": "N.m"}.get(n, "")
    return u


class Recorder:
    """The rows of a run (``rows``: result.Rows of the columns) at the grid points k % every == 0,
    the events and the stop time."""

    def __init__(self, cols: list[str], every: int = 1, capacity: int = 1):
        self.columns, self.every = list(cols), every
        self.rows = Rows(len(self.columns), capacity)

    def wanted(self, k: int, on_grid: bool, done: bool) -> bool:
        """Whether the exchange at grid point k (on_grid: at k h) records; always at the stop time."""
        return (on_grid and k % self.every == 0) or done

    def add(self, row: list[float]) -> None:
        self.rows.append(row)

    def table(self, outputs):
        """The recorded columns (outputs: those wanted besides time; empty: all) as a table, and
        their names."""
        cols = self.columns
        wanted = ["time", *outputs] if outputs else cols
        data = self.rows.array() if len(self.rows) else np.empty((0, len(cols)))
        return table_from_columns({c: data[:, cols.index(c)] for c in wanted if c in cols}), wanted
