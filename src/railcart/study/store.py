"""The results of a study on disk, written as they arrive: a Parquet dataset of one row per run.

Layout of a study's folder (default ``out/studies/<name>/``):

- ``runs.parquet/``: a Parquet dataset (a folder of part files; ``pandas.read_parquet`` and
  ``pyarrow.parquet.read_table`` read the folder as one table). Each flush writes one new part,
  atomically (``railcart.files``: a hidden temporary file renamed into place), so a study killed
  at any moment, or a full disk, leaves only whole parts; a complete study is compacted into one
  part.
- ``study.json``: the study's fingerprint (base scenario and every run's values) and design;
  a folder holding another design's results is refused, not mixed (``fresh`` starts over).

A run is finished once its row is in a part; resuming reads the parts and runs the others.
"""

from __future__ import annotations

import json
import shutil
import time
import uuid
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from railcart import files
from railcart.cosim.results.report import FIGURES

from .spec import Study, StudyError

FLUSH_ROWS = 200  # rows buffered at most before a part is written
FLUSH_SECONDS = 2.0  # and at most this long after the first row of a part arrived
MAX_PARTS = 64  # parts merged into one beyond this many


def _arrow_type(values: list) -> pa.DataType:
    vals = [v for v in values if v is not None]
    if vals and all(isinstance(v, bool) for v in vals):
        return pa.bool_()
    if vals and all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
        return pa.int64()
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return pa.float64()
    return pa.string()


def _schema(study: Study) -> pa.Schema:
    return schema(study)


def schema(study: Study) -> pa.Schema:
    """run, [case], the parameters (types from the design's values), the figures, status,
    message, t_end (s, simulated), wall_time and cpu_time (s, of the run on its worker), worker
    (host:pid)."""
    fields = [pa.field("run", pa.int64())]
    if study.cases:
        fields.append(pa.field("case", pa.string()))
    for name in study.param_names:
        fields.append(pa.field(name, _arrow_type([r.values.get(name) for r in study.runs])))
    fields += [pa.field(f, pa.float64()) for f in FIGURES]
    fields += [pa.field("status", pa.string()), pa.field("message", pa.string()),
               pa.field("t_end", pa.float64()), pa.field("wall_time", pa.float64()),
               pa.field("cpu_time", pa.float64()), pa.field("worker", pa.string()),
               pa.field(SIMULATE, pa.string())]
    meta = {"railcart.study": study.name, "railcart.fingerprint": study.fingerprint()}
    return pa.schema([with_unit(f) for f in fields], metadata=meta)


#: the column of the ``railcart simulate`` line of each run (railcart.study.rerun)
SIMULATE = "simulate"


def with_unit(f: pa.Field) -> pa.Field:
    """The field with the Arrow field metadata ``unit`` of its column (rerun.unit_of), if it has one."""
    from .rerun import unit_of

    unit = unit_of(f.name)
    return f.with_metadata({**(f.metadata or {}), b"unit": unit.encode()}) if unit else f


class Store:
    """The Parquet results of one study in ``folder``; ``done`` the runs recorded so far."""

    def __init__(self, folder: str | Path, study: Study, fresh: bool = False, log=print, *,
                 schema: pa.Schema | None = None, data_name: str = "runs.parquet",
                 meta_name: str = "study.json", doc: dict | None = None):
        """schema, data_name, meta_name, doc: another table in the same way (an optimization's
        evaluations: ``optimize``), with its own schema, names and the doc of its meta file
        (which must hold name and fingerprint)."""
        self.folder = Path(folder)
        self.data = self.folder / data_name
        self.meta = self.folder / meta_name
        self.study = study
        self._doc = doc
        self.schema = _schema(study) if schema is None else schema
        self.fingerprint = study.fingerprint()
        self.log = log
        self._buffer: list[dict] = []
        self._runs = {r.id: r for r in study.runs} if SIMULATE in self.schema.names else {}
        self._first = None
        self._session = uuid.uuid4().hex[:8]
        self._seq = 0
        if fresh and self.folder.exists():
            shutil.rmtree(self.data, ignore_errors=True)
            self.meta.unlink(missing_ok=True)
        self._claim()
        self.done: set[int] = set()
        self.failed = 0  # recorded runs whose status is not ok
        for part in self.parts():
            t = self._read_part(part).select(["run", "status"]).to_pydict()
            for run, status in zip(t["run"], t["status"]):
                if run not in self.done:
                    self.done.add(run)
                    self.failed += status != "ok"

    def _claim(self) -> None:
        """study.json: this study's, or refuse a folder of another design."""
        if self.meta.is_file():
            try:
                old = json.loads(self.meta.read_text())
            except (OSError, ValueError):
                old = {}
            if old.get("fingerprint") != self.fingerprint:
                raise StudyError(
                    f"{self.folder}: holds the results of another design of study "
                    f"{old.get('name', '?')!r} (the base scenario or the runs differ from "
                    f"{self.study.path or self.study.name}); start over with --fresh (railcart.sweep(..., "
                    "fresh=True)) or write elsewhere with --output")
        elif self.data.exists() and any(self.data.iterdir()):
            raise StudyError(f"{self.data}: results without {self.meta.name}; remove the folder or use "
                             "--fresh")
        files.make_folder(self.data)
        for tmp in files.temporary_files(self.data):  # a part a killed study was writing
            tmp.unlink(missing_ok=True)
        doc = self._doc or {"name": self.study.name, "fingerprint": self.fingerprint, "kind": self.study.kind,
               "study_file": str(self.study.path) if self.study.path else None,
               "base_scenario": str(self.study.base.path), "runs": len(self.study.runs),
               "parameters": self.study.param_names, "cases": self.study.cases}
        files.write_text(self.meta, json.dumps(doc, indent=1))

    def parts(self) -> list[Path]:
        return sorted(p for p in self.data.glob("*.parquet") if not p.name.startswith((".", "_")))

    def _read_part(self, part: Path) -> pa.Table:
        try:
            return pq.read_table(part, schema=self.schema)
        except (OSError, pa.ArrowException) as exc:
            bad = part.with_name(f"_unreadable-{part.name}")
            part.rename(bad)
            self.log(f"note: {part} cannot be read ({exc}); moved to {bad.name}, its runs run again")
            return self.schema.empty_table()

    # -- writing -----------------------------------------------------------------------------
    def add(self, row: dict[str, Any]) -> None:
        """Record a finished run (its row; written with the next flush)."""
        if row["run"] in self.done:
            return
        self.done.add(row["run"])
        self.failed += row.get("status") != "ok"
        if self._runs and row.get(SIMULATE) is None and row["run"] in self._runs:
            from .rerun import BASE_FILE, simulate_line

            line = simulate_line(self.study, self._runs[row["run"]], self.folder / BASE_FILE)
            row = {**row, SIMULATE: line}
        self._buffer.append(row)
        if self._first is None:
            self._first = time.monotonic()
        if len(self._buffer) >= FLUSH_ROWS or time.monotonic() - self._first >= FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows as one part (atomically)."""
        if not self._buffer:
            return
        # the buffer emptied first: a Ctrl-C once the part is in place must not write it again
        rows, self._buffer, self._first = self._buffer, [], None
        cols = {f.name: [_cell(row.get(f.name), f.type) for row in rows] for f in self.schema}
        table = pa.table(cols, schema=self.schema)
        self._write(table, self._part_name())
        if len(self.parts()) > MAX_PARTS:
            self.compact()

    def _part_name(self, tail: str = "") -> Path:
        """A new part's path: time, this session, a sequence number (sorted as written)."""
        self._seq += 1
        stamp = time.strftime("%Y%m%d%H%M%S")
        return self.data / f"part-{stamp}-{self._session}-{self._seq:05d}{tail}.parquet"

    def _write(self, table: pa.Table, path: Path) -> None:
        try:
            with files.replacing(path) as tmp:
                pq.write_table(table, tmp)
        except files.OutputError as exc:
            raise files.OutputError(f"{exc}: {len(self.done)} runs recorded before stay; those not recorded "
                                    "run again when the same command is repeated") from exc

    def compact(self) -> None:
        """The parts merged into one (sorted by run); the merged part is written before the
        others are removed (a crash between leaves duplicates, which reading drops)."""
        parts = self.parts()
        if len(parts) <= 1:
            return
        table = self._table(parts)
        self._write(table, self._part_name("-all"))
        for p in parts:
            p.unlink(missing_ok=True)

    def _table(self, parts: list[Path]) -> pa.Table:
        tables = [self._read_part(p) for p in parts]
        table = pa.concat_tables(tables) if tables else self.schema.empty_table()
        if table.num_rows:
            import pyarrow.compute as pc

            table = table.take(pc.sort_indices(table, [("run", "ascending")]))
            runs = table.column("run").to_pylist()
            keep = [k for k, r in enumerate(runs) if k == 0 or runs[k - 1] != r]
            if len(keep) != len(runs):
                table = table.take(keep)
        return table.replace_schema_metadata(self.schema.metadata)

    def read(self):
        """The recorded rows as a pandas DataFrame, one per run, sorted by run."""
        self.flush()
        return self._table(self.parts()).to_pandas()


def _cell(value: Any, typ: pa.DataType) -> Any:
    if value is None:
        return None
    if pa.types.is_string(typ):
        return str(value)
    if pa.types.is_floating(typ):
        return float(value)
    if pa.types.is_integer(typ):
        return int(value)
    return value
