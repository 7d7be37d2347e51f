"""Result files: CSV, MAT (Modelica/Dymola layout), MATLAB and Parquet, written from a ``Result``
and read back into one.

CSV: one header row of the plain variable names, as fmpy, OMSimulator and the Reference-FMUs
write them (``time,M1,q[4]``), so the file is an input file of ``fmpy simulate --input-file``;
with ``units=True`` (``--csv-units``) titles of ``name [unit]`` instead (``q[4] [m]``; a name
alone where there is no unit). Comma separated, LF line endings, numbers in the shortest form
that reads back to the same double; written by pyarrow's CSV writer (C++, no Python loop).

MAT (``mat``, the default for ``.mat``): the result layout of Dymola, OpenModelica and
OMSimulator ("Atrajectory" 1.1, binTrans), MATLAB v4 (``scipy.io.savemat(format="4")``):

- ``Aclass``: char matrix 4 x 11, rows ``Atrajectory``, ``1.1``, empty, ``binTrans``;
- ``name``, ``description``: char matrices, one column per variable (blank padded); the first
  variable is ``time``; a description ends in its unit in brackets, as Dymola writes it
  (``cart velocity dq4 [m/s]``; ``[m]`` alone);
- ``dataInfo``: int32 4 x n, per variable (data block, column with sign, 0, -1): time
  ``(0, 1, 0, -1)``, a parameter ``(1, k, 0, 0)``, a signal ``(2, k, 0, -1)``;
- ``data_1``: (1 + parameters) x 2, the first and last time, then each parameter twice
  (the scenario's cart and motor parameters, ``cart.m2``, ``travel.n_0``);
- ``data_2``: (1 + signals) x rows, the time series (time first).

DyMat, OMPython (``DymolaReader``/``ModelicaSystem``), OMEdit and Dymola open it.

MATLAB (``--format matlab``, MATLAB 5, ``scipy.io.savemat``): one column vector per signal
under a MATLAB name (``q[4]`` -> ``q_4``, ``travel.M`` -> ``travel_M``), with cell arrays
``names`` (the signal names), ``variables`` (their MATLAB names) and ``units``, and the string
``info``.

Parquet (pyarrow): one float64 column per signal under its name, its unit in the field's
metadata (``unit``), the run in the schema's metadata (``railcart``, JSON).

``read`` takes any of these (a ``.mat`` by its content), the CSV that ``fmpy simulate`` writes
(quoted names, True/False), railcart's older CSV with ``name [unit]`` titles and the MAT files
of Dymola, OpenModelica and OMSimulator; units from the file, else from the cart's interface
(``railcart.physics``) by name.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from railcart import files
from railcart.cosim.scenarios.signals import known_descriptions, known_units

if TYPE_CHECKING:
    from railcart.cosim.results.result import Result

#: format -> file name extensions (the first is the default)
FORMATS = {"csv": (".csv",), "mat": (".mat",), "matlab": (".mat",), "parquet": (".parquet", ".pq")}
_HEADER = re.compile(r"^(.*\S) \[([^\[\]]*)\]$")
#: a Modelica result's description: text, then [unit] or [unit|displayUnit] at its end
_DESCRIPTION_UNIT = re.compile(r"^(.*?)\s*\[([^\[\]|]*)(?:\|[^\[\]]*)?\]\s*$")


class FormatError(ValueError):
    """A result file whose format is unknown or that cannot be read; the message says why."""


def format_of(path: str | Path, format: str | None = None) -> str:
    """The format of a result file: from the extension, ``format`` if given and it agrees with the
    extension (``--format matlab`` for a ``.mat``); FormatError for an unknown extension or one
    that is not the format's (no MAT under ``.csv``)."""
    if format is not None and format not in FORMATS:
        raise FormatError(f"unknown format {format!r}; choose one of {', '.join(FORMATS)}")
    suffix = Path(path).suffix.lower()
    by_ext = next((name for name, suffixes in FORMATS.items() if suffix in suffixes), None)
    if by_ext is None:
        known = ", ".join(dict.fromkeys(s for ss in FORMATS.values() for s in ss))
        raise FormatError(f"{path}: unknown result file extension {suffix or '(none)'!r}; use one of {known}")
    if format is None:
        return by_ext
    if suffix not in FORMATS[format]:
        raise FormatError(f"{path}: the extension {suffix!r} is not that of --format {format} "
                          f"({', '.join(FORMATS[format])}); the extension and the format must agree")
    return format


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


def write(res: Result, path: str | Path, format: str | None = None, columns=None,
          csv_units: bool = False) -> Path:
    """Write the result (or these columns) as ``format`` (default: from the extension; it must
    agree with the extension); the path. csv_units: a CSV's titles are ``name [unit]``."""
    path = Path(path)
    fmt = format_of(path, format)
    cols = list(columns or res.names)
    missing = [c for c in cols if c not in res]
    if missing:
        raise FormatError(f"{path}: the result has no column {', '.join(missing)}")
    if fmt == "matlab":
        _matlab_names(path, cols)  # refused before a file is touched
    with files.replacing(path) as tmp:  # whole or not at all (railcart.files)
        if fmt == "csv":
            _write_csv(res, tmp, cols, csv_units)
        else:
            {"mat": _write_modelica, "matlab": _write_mat, "parquet": _write_parquet}[fmt](res, tmp, cols)
    return path


def write_csv(res: Result, path: str | Path, columns=None, units: bool = False) -> Path:
    """CSV of the result: plain names (an input file for ``fmpy simulate``); units=True:
    titles of ``name [unit]``."""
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


def _write_csv(res: Result, path: Path, cols: list[str], units: bool = False) -> None:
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


def _text_matrix(texts: list[str]) -> np.ndarray:
    """Strings as a MATLAB v4 char matrix with one column per string, blank padded (binTrans);
    characters outside ASCII as '?' (a v4 text matrix holds bytes)."""
    texts = [t.encode("ascii", "replace").decode() for t in texts]
    width = max(1, *(len(t) for t in texts))
    return np.ascontiguousarray(np.array([list(t.ljust(width)) for t in texts], dtype="U1").T)


def described(description: str, unit: str) -> str:
    """A Modelica result's description: the text, then the unit in brackets (Dymola's way)."""
    return " ".join(x for x in (description, f"[{unit}]" if unit else "") if x)


def _write_modelica(res: Result, path: Path, cols: list[str]) -> None:
    from scipy.io import savemat

    signals = [c for c in cols if c != "time"]
    params = dict(getattr(res, "parameters", None) or {})
    known = known_descriptions()
    t = np.asarray(res["time"] if "time" in res else np.arange(len(res)), dtype=float)
    names = ["time", *params, *signals]
    desc = [described("Simulation time", "s")]
    desc += [described(d, u) for _, u, d in params.values()]
    desc += [described(known.get(c, ""), res.units.get(c, "")) for c in signals]
    info = [(0, 1, 0, -1)] + [(1, k + 2, 0, 0) for k in range(len(params))] \
        + [(2, k + 2, 0, -1) for k in range(len(signals))]
    t0, t1 = (float(t[0]), float(t[-1])) if len(t) else (0.0, 0.0)
    data_1 = np.array([[t0, t1], *[[v, v] for v, _, _ in params.values()]], dtype=float)
    data_2 = np.empty((1 + len(signals), len(t)))
    data_2[0] = t
    for k, c in enumerate(signals):
        data_2[k + 1] = res[c]
    savemat(path, {"Aclass": np.ascontiguousarray(_text_matrix(["Atrajectory", "1.1", "", "binTrans"]).T),
                   "name": _text_matrix(names), "description": _text_matrix(desc),
                   "dataInfo": np.array(info, dtype=np.int32).T, "data_1": data_1, "data_2": data_2},
            appendmat=False, format="4")


def _write_parquet(res: Result, path: Path, cols: list[str]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    fields = [pa.field(c, pa.float64(), metadata={"unit": res.units.get(c, "")}) for c in cols]
    schema = pa.schema(fields, metadata={"railcart": json.dumps(info(res))})
    table = pa.Table.from_arrays([_arrow_column(res[c]) for c in cols], schema=schema)
    pq.write_table(table, path)


# ---- reading ------------------------------------------------------------------------------------
def read_parts(path: str | Path, format: str | None = None) -> tuple[dict, dict, dict]:
    """A result file (CSV, MAT, Parquet as written here, or fmpy's CSV) as (columns as float64
    (booleans 0/1), units from the file, railcart's metadata); a file with no units gets the cart's
    by name. ``railcart.cosim.results.result.read`` makes a Result of them."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such result file")
    fmt = format_of(path, format)
    if fmt == "csv":
        _check_text(path)
    try:
        reader = {"csv": _read_csv, "mat": _read_mat, "matlab": _read_mat, "parquet": _read_parquet}[fmt]
        columns, units, meta = reader(path)
    except FormatError:
        raise
    except Exception as exc:  # a damaged or foreign file: say which and why (never its bytes raw)
        raise FormatError(f"{path}: cannot be read as {fmt}: {type(exc).__name__}: {printable(str(exc))}") \
            from None
    if "time" not in columns:
        raise FormatError(f"{path}: has no column 'time' (columns: {', '.join(list(columns)[:10])})")
    if not any(units.values()):  # a file without units (fmpy's CSV, railcart's plain CSV): by name
        known = known_units(motors=any(c.startswith(("travel.", "hoist.")) for c in columns))
        units = {c: known.get(c, "") for c in columns}
    return columns, units, meta


def printable(text: str, limit: int = 300) -> str:
    """text safe for a terminal: control and undecodable characters as escapes, at most limit
    characters (a message quoting a binary file's bytes)."""
    out = "".join(ch if ch.isprintable() or ch == " " else repr(ch)[1:-1] for ch in text)
    return out if len(out) <= limit else out[:limit] + "..."


#: the first bytes of binary files found under a .csv: what they are
_BINARY = ((b"MATLAB 5.0", "a MATLAB 5 MAT file"), (b"PAR1", "a Parquet file"),
           (b"PK\x03\x04", "a zip archive"), (b"\x89PNG", "a PNG image"), (b"%PDF", "a PDF"))


def _check_text(path: Path) -> None:
    """FormatError, without the file's bytes, for a .csv that is not text (NUL bytes, not UTF-8)."""
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    what = next((name for sig, name in _BINARY if head.startswith(sig)), None)
    if what is None and b"Aclass\x00" in head[:64]:
        what = "a MAT file (Modelica result layout)"
    if what is None and b"\x00" not in head:
        try:
            head.decode("utf-8")
            return
        except UnicodeDecodeError as exc:
            if exc.start >= len(head) - 4:  # a character cut at the end of the sniffed part
                return
    raise FormatError(f"{path}: is not a CSV text file: it holds binary data"
                      + (f" ({what}; give it its own extension)" if what else ""))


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
    """Either MAT layout, by its content: a Modelica result (``Aclass``) or railcart's MATLAB 5."""
    from scipy.io import loadmat

    m = loadmat(path, chars_as_strings=False)
    if "Aclass" in m:
        return _read_modelica(m)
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


def _strings(a: np.ndarray, transposed: bool) -> list[str]:
    rows = a.T if transposed else a
    return ["".join(r).rstrip() for r in np.atleast_2d(rows)]


def _read_modelica(m: dict):
    """A result of Dymola, OpenModelica, OMSimulator or railcart ("Atrajectory" 1.1, binTrans or
    binNormal): every variable of data_2 as a column (a parameter of data_1: its value in every
    row), units from the descriptions' brackets; names as written (``der(x)``, ``a.b[1]``)."""
    aclass = _strings(m["Aclass"], False)
    if len(aclass) < 2 or aclass[1] != "1.1":
        raise FormatError(f"a Modelica result of version {aclass[1] if len(aclass) > 1 else '?'!r}; "
                          "only 1.1 is read")
    trans = len(aclass) < 4 or aclass[3] != "binNormal"
    names = _strings(m["name"], trans)
    descr = _strings(m["description"], trans) if "description" in m else [""] * len(names)
    info = np.asarray(m["dataInfo"])
    info = info if trans else info.T
    blocks = {}

    def block(k: int) -> np.ndarray:
        if k not in blocks:
            b = np.asarray(m[f"data_{k}"], dtype=float)
            blocks[k] = b if trans else b.T
        return blocks[k]

    series = 2 if "data_2" in m else 1
    time = block(series)[0]
    columns, units, parameters = {"time": time}, {"time": "s"}, {}
    for i, name in enumerate(names):
        d, x = int(info[0, i]), int(info[1, i])
        mt = _DESCRIPTION_UNIT.match(descr[i])
        text, unit = (mt[1], mt[2].strip()) if mt else (descr[i], "")
        if i == 0 or abs(x) <= 1:  # the time (the first row of every block)
            units["time"] = unit or "s"
            continue
        if name in columns or name in parameters:
            continue
        values = block(d or series)[abs(x) - 1] * (1.0 if x > 0 else -1.0)
        if (d or series) != series:  # a parameter or constant of data_1: not a time series
            parameters[name] = (float(values[0]), unit, text)
            continue
        columns[name] = values
        units[name] = unit
    return columns, units, {"parameters": parameters}


def _read_parquet(path: Path):
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    columns, units = {}, {}
    for f in table.schema:
        columns[f.name] = table.column(f.name).to_numpy(zero_copy_only=False).astype(float)
        units[f.name] = (f.metadata or {}).get(b"unit", b"").decode()
    meta = json.loads((table.schema.metadata or {}).get(b"railcart", b"{}"))
    return columns, units, meta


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
