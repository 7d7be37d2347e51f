"""Result files: CSV, MAT and Parquet, written from a ``Result`` and read back into one.

CSV: one header row of ``name [unit]`` (a name alone when it has no unit: ``q[4] [m]``,
``brake_holding [1]``, ``direction``), comma separated, LF line endings, numbers in the shortest
form that reads back to the same double; written by pyarrow's CSV writer (C++, no Python loop).
MAT (MATLAB 5, ``scipy.io.savemat``): one column vector per signal under a MATLAB name
(``q[4]`` -> ``q_4``, ``travel.M`` -> ``travel_M``), with cell arrays ``names`` (the signal
names), ``variables`` (their MATLAB names) and ``units``, and the string ``info``.
Parquet (pyarrow): one float64 column per signal under its name, its unit in the field's
metadata (``unit``), the run in the schema's metadata (``railcart``, JSON).

``read`` takes any of these and the CSV that ``fmpy simulate`` writes (quoted names, True/False;
units then from the cart's interface, ``railcart.physics``).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from railcart import files

from .result import Result, table_from_columns

#: format -> file name extensions (the first is the default)
FORMATS = {"csv": (".csv",), "mat": (".mat",), "parquet": (".parquet", ".pq")}
_HEADER = re.compile(r"^(.*\S) \[([^\[\]]*)\]$")


class FormatError(ValueError):
    """A result file whose format is unknown or that cannot be read; the message says why."""


def format_of(path: str | Path, format: str | None = None) -> str:
    """The format of a result file: ``format`` if given, else from the extension (FormatError for
    an unknown one: no CSV under another name)."""
    if format is not None:
        if format not in FORMATS:
            raise FormatError(f"unknown format {format!r}; choose one of {', '.join(FORMATS)}")
        return format
    suffix = Path(path).suffix.lower()
    for name, suffixes in FORMATS.items():
        if suffix in suffixes:
            return name
    known = ", ".join(s for ss in FORMATS.values() for s in ss)
    raise FormatError(f"{path}: unknown result file extension {suffix or '(none)'!r}; use one of {known} "
                      "or give --format csv|mat|parquet")


def header(name: str, unit: str) -> str:
    """A CSV column title: ``name [unit]``, or the name alone without a unit."""
    return f"{name} [{unit}]" if unit else name


def split_header(title: str) -> tuple[str, str]:
    """(name, unit) of a CSV column title (``header``'s inverse; a plain name has unit '')."""
    title = title.strip().strip('"')
    m = _HEADER.match(title)
    return (m[1], m[2]) if m else (title, "")


def matlab_name(name: str) -> str:
    """A MATLAB variable name for a signal: q[4] -> q_4, travel.M -> travel_M, dq[1] -> dq_1."""
    out = re.sub(r"[^0-9A-Za-z_]+", "_", name).strip("_") or "x"
    return out if out[0].isalpha() else "x_" + out


def write(res: Result, path: str | Path, format: str | None = None, columns=None) -> Path:
    """Write the result (or these columns) as ``format`` (default: from the extension); the path."""
    path = Path(path)
    fmt = format_of(path, format)
    cols = list(columns or res.names)
    missing = [c for c in cols if c not in res]
    if missing:
        raise FormatError(f"{path}: the result has no column {', '.join(missing)}")
    if fmt == "mat":
        _matlab_names(path, cols)  # refused before a file is touched
    with files.replacing(path) as tmp:  # whole or not at all (railcart.files)
        {"csv": _write_csv, "mat": _write_mat, "parquet": _write_parquet}[fmt](res, tmp, cols)
    return path


def write_csv(res: Result, path: str | Path, columns=None, units: bool = True) -> Path:
    """CSV of the result; units=False: plain names (an input file for ``fmpy simulate``)."""
    path = Path(path)
    with files.replacing(path) as tmp:
        _write_csv(res, tmp, list(columns or res.names), units)
    return path


def _arrow_column(x):
    """A float64 Arrow array over x's memory. (pa.array and pa.table on numpy import pandas,
    0.3 to 0.6 s of a short run's start; Array.from_buffers does not.)"""
    import pyarrow as pa

    x = np.ascontiguousarray(x, dtype=float)
    return pa.Array.from_buffers(pa.float64(), len(x), [None, pa.py_buffer(x)])


def _write_csv(res: Result, path: Path, cols: list[str], units: bool = True) -> None:
    import pyarrow as pa
    from pyarrow import csv

    titles = [header(c, res.units.get(c, "")) if units else c for c in cols]
    table = pa.Table.from_arrays([_arrow_column(res[c]) for c in cols], names=titles)
    csv.write_csv(table, path, csv.WriteOptions(quoting_style="needed"))


def info(res: Result) -> dict:
    """What a file records of the run besides its table (JSON-safe)."""
    return {"scenario": res.scenario_name, "algorithm": res.algorithm, "step": res.step, "status": res.status,
            "message": res.message, "stop_time": res.stop_time,
            "events": [{"name": e.name, "time": e.time} for e in res.events]}


def _matlab_names(path: Path, cols: list[str]) -> list[str]:
    """The MATLAB names of the columns; FormatError naming path if two are the same."""
    names = [matlab_name(c) for c in cols]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise FormatError(f"{path}: signals share the MATLAB names {', '.join(dup)}")
    return names


def _write_mat(res: Result, path: Path, cols: list[str]) -> None:
    from scipy.io import savemat

    names = _matlab_names(path, cols)
    data = {n: np.asarray(res[c], dtype=float).reshape(-1, 1) for n, c in zip(names, cols)}
    cell = lambda xs: np.array(list(xs), dtype=object).reshape(-1, 1)  # noqa: E731
    data.update(names=cell(cols), variables=cell(names), units=cell(res.units.get(c, "") for c in cols),
                info=json.dumps(info(res)))
    savemat(path, data, appendmat=False, do_compression=True, oned_as="column")  # r.MAT: not r.MAT.mat


def _write_parquet(res: Result, path: Path, cols: list[str]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    fields = [pa.field(c, pa.float64(), metadata={"unit": res.units.get(c, "")}) for c in cols]
    schema = pa.schema(fields, metadata={"railcart": json.dumps(info(res))})
    table = pa.Table.from_arrays([_arrow_column(res[c]) for c in cols], schema=schema)
    pq.write_table(table, path)


# ---- reading ------------------------------------------------------------------------------------
def read(path: str | Path, format: str | None = None) -> Result:
    """A result file (CSV, MAT, Parquet as written here, or fmpy's CSV) as a Result: columns
    as float64 (booleans 0/1), units from the file; a file with none gets the cart's by name."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such result file")
    fmt = format_of(path, format)
    try:
        columns, units, meta = {"csv": _read_csv, "mat": _read_mat, "parquet": _read_parquet}[fmt](path)
    except FormatError:
        raise
    except Exception as exc:  # a damaged or foreign file: say which and why
        raise FormatError(f"{path}: cannot be read as {fmt}: {type(exc).__name__}: {exc}") from None
    if "time" not in columns:
        raise FormatError(f"{path}: has no column 'time' (columns: {', '.join(list(columns)[:10])})")
    if not any(units.values()):  # a file without units (fmpy's CSV): the cart's, by name
        known = known_units()
        units = {c: known.get(c, "") for c in columns}
    t = columns["time"]
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    res = Result(table_from_columns(columns), meta.get("scenario") or path.stem, meta.get("algorithm", ""),
                 meta.get("step", step), meta.get("status", "ok"), meta.get("message", ""),
                 units=units, stop_time=meta.get("stop_time", float(t[-1]) if len(t) else 0.0))
    return res


def _read_csv(path: Path):
    import pyarrow as pa
    from pyarrow import csv

    table = csv.read_csv(path)
    columns, units = {}, {}
    for title in table.column_names:
        col = table.column(title)
        if pa.types.is_boolean(col.type) or pa.types.is_integer(col.type) or pa.types.is_floating(col.type):
            name, unit = split_header(title)
            columns[name] = col.to_numpy(zero_copy_only=False).astype(float)
            units[name] = unit
    return columns, units, {}


def _read_mat(path: Path):
    from scipy.io import loadmat

    m = loadmat(path)
    if "names" in m and "variables" in m:
        names = [str(np.ravel(x)[0]) for x in np.ravel(m["names"])]
        var = [str(np.ravel(x)[0]) for x in np.ravel(m["variables"])]
        units = [str(np.ravel(x)[0]) if np.size(x) else "" for x in np.ravel(m["units"])] \
            if "units" in m else [""] * len(names)
        meta = json.loads(str(np.ravel(m["info"])[0])) if "info" in m else {}
        return ({n: np.ravel(m[v]).astype(float) for n, v in zip(names, var)}, dict(zip(names, units)), meta)
    cols = {k: np.ravel(v).astype(float) for k, v in m.items()
            if not k.startswith("__") and isinstance(v, np.ndarray) and v.dtype.kind in "fiub"}
    return cols, {}, {}


def _read_parquet(path: Path):
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    columns, units = {}, {}
    for f in table.schema:
        columns[f.name] = table.column(f.name).to_numpy(zero_copy_only=False).astype(float)
        units[f.name] = (f.metadata or {}).get(b"unit", b"").decode()
    meta = json.loads((table.schema.metadata or {}).get(b"railcart", b"{}"))
    return columns, units, meta


def known_units() -> dict[str, str]:
    """Units of the cart's signals by name (RailCart.fmu's outputs and inputs, from railcart.physics)."""
    from railcart.physics import cart as cart_model
    from railcart.physics.parameters import START_BOUNDS
    from railcart.system import CART_INPUTS

    units = {"time": "s", **{k: v[2] for k, v in START_BOUNDS.items()},
             **{name: unit for name, unit, _ in cart_model.OUTPUTS}}
    units.update({name: "N.m" for name in CART_INPUTS})
    return units


def json_safe(value):
    """NaN and infinities as None, numpy scalars as numbers, tuples as lists: for json.dump."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value
