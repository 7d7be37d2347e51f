"""One run of a study alone: its ``railcart simulate`` line, ``railcart sweep STUDY --run N``, units.

``simulate_line(st, run)``: the command that runs the same scenario with ``railcart simulate``:
the base scenario (a shipped scenario by name, else its file, or the SSP) and ``--set`` items, the
study's changes to the base (``[base]``, the figures' outputs left out) and the run's values, each
value as repr gives it (floats exactly). The study's part of the line is checked once per study:
the base with those items is the study's base scenario (else the line is "", and ``rerun`` says
why). The sweep stores the line in runs.parquet (column ``simulate``).

``rerun(st, n)``: run N alone in this process, recording every signal, written like ``railcart
simulate`` (default out/<study>-<N>.csv), its figures compared with runs.parquet's row when the
study's folder has one.

``unit_of(name)``: the unit of a study column (a parameter ``cart.m2`` kg, a figure, ``t_end`` s),
"" for none; the Arrow field metadata ``unit`` of runs.parquet and the plots' axis labels.
"""

from __future__ import annotations

import dataclasses
import math
import shlex
from pathlib import Path
from typing import Any

from railcart import files
from railcart.cosim.results.report import FIGURES
from railcart.cosim.scenarios import scenario as scn
from railcart.cosim.scenarios import settings
from railcart.cosim.scenarios.address import SIMULATION_KEYS, set_text
from railcart.cosim.scenarios.tomlfile import toml_table
from railcart.physics import parameters as par

from .spec import Run, Study, StudyError

_checked: dict[int, tuple[Study, list[str] | None, str]] = {}

#: units of the columns that are not parameters or figures (s: simulated or wall clock)
OTHER_UNITS = {"t_end": "s", "wall_time": "s", "cpu_time": "s"}
_SIMULATION_UNITS = {"stop_time": "s", "step": "s", "tolerance": "1", "output_interval": "s"}
_ENTRY_UNITS = {"at": "s", "travel_brake": "N.m", "hoist_brake": "N.m", "travel": "1", "hoist": "1"}


def unit_of(name: str) -> str:
    """The unit of a study column or parameter (``cart.m2`` -> kg, ``peak_coupling`` -> N.m), ""
    when it has none (a count, a name, a status)."""
    if name in FIGURES:
        return FIGURES[name][0]
    if name in OTHER_UNITS:
        return OTHER_UNITS[name]
    section, _, rest = name.partition(".")
    if section == "cart":
        p = par.BY_NAME.get(rest) or scn.SCENARIO_CART.get(rest)
        return p.unit if p is not None else ""
    if section == "initial":
        return par.START_BOUNDS.get(rest, (0, 0, ""))[2]
    if section == "simulation":
        return _SIMULATION_UNITS.get(rest, "")
    if section == "motors":
        from railcart.physics import motor

        key = rest.partition(".")[2]
        q = motor.REAL_BY_NAME.get(key)
        return getattr(q, "unit", "") if q is not None else ("N.m" if key == "torque" else "")
    if section == "schedule":
        return _ENTRY_UNITS.get(rest.rpartition(".")[2], "")
    return ""


def label(name: str) -> str:
    """An axis label: ``cart.m2 (kg)``; the name alone without a unit (or of unit 1)."""
    unit = unit_of(name)
    return f"{name} ({unit})" if unit and unit != "1" else name


# ---- the base scenario as a file ---------------------------------------------------------------
BASE_FILE = "base.toml"


def _toml_value(v: Any) -> str:
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"{v!r} has no TOML form here")
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string (JSON's escapes are TOML's)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ValueError(f"{v!r} has no TOML form here")


def scenario_toml(sc, header: str) -> str:
    """The scenario as a scenario file (its outputs left out: simulate records every signal),
    header a comment line; read back it is the same scenario (checked by the caller)."""
    import json

    data = scn.to_data(sc)
    data["simulation"].pop("outputs", None)
    lines = [f"{files.TOML_MARK.decode()} {header}", ""]
    lines += [f"{json.dumps(k)} = {_toml_value(data[k])}" for k in ("name", "description")]
    for section in ("simulation", "cart", "initial"):
        lines += ["", f"[{section}]"]
        lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in data[section].items()]
    for role, table in data["motors"].items():
        lines += ["", f"[motors.{role}]"] + [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in table.items()]
    for entry in data["schedule"]:
        lines += ["", "[[schedule]]"] + [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in entry.items()]
    return "\n".join(lines) + "\n"


def write_base(st: Study, folder: Path) -> Path:
    """folder/base.toml: the study's base scenario as a file (for the simulate lines), checked
    to read back as that scenario."""
    path = Path(folder) / BASE_FILE
    text = scenario_toml(st.base, f"the base scenario of study {st.name} ({st.path or st.name})")
    back = scn.parse(toml_table(text, str(path), scn.ScenarioError), path)
    if _comparable(back) != _comparable(st.base):
        raise StudyError(f"{path}: the base scenario of study {st.name} does not read back as itself")
    files.write_text(path, text)
    return path


# ---- the railcart simulate line ------------------------------------------------------------------
def _set_name(name: str) -> str:
    """A study parameter's name as --set takes it: motors.travel.M_start -> travel.M_start."""
    return name.removeprefix("motors.")


def _base_ref(st: Study) -> str:
    path = st.base.path
    if path is None:
        return st.base.name
    if path.parent.resolve() == scn.scenario_folder().resolve():
        return path.stem
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _file_scenario(st: Study):
    """The base scenario as the line's first argument runs it (the file, or the SSP)."""
    from railcart.cosim.scenarios import ssp_input

    path = st.base.path
    if ssp_input.is_system(path):
        return scn.parse(ssp_input.scenario_data(path), path)
    return scn.load(path)


def _comparable(sc) -> dict:
    data = scn.to_data(sc)
    data.pop("name", None)
    data.pop("description", None)
    data["simulation"].pop("outputs", None)
    for role, d in sc.drives().items():  # the values, not how the preset is named
        if d.is_motor:
            data["motors"][role] = {"values": dict(d.values)}
    return data


def _diff_items(base, target) -> list[str] | None:
    """--set items that make base into target (scenarios); None when --set cannot (a schedule of
    other entries, a drive removed)."""
    a, b = _comparable(base), _comparable(target)
    items = []
    for section in ("cart", "initial"):
        for k, v in b[section].items():
            if a[section].get(k) != v:
                items.append(f"{section}.{k}={set_text(v)}")
        if set(a[section]) - set(b[section]):
            return None
    for k in SIMULATION_KEYS:
        if a["simulation"].get(k) != b["simulation"].get(k):
            if b["simulation"].get(k) is None:
                return None
            items.append(f"simulation.{k}={set_text(b['simulation'][k])}")
    for role, d in target.drives().items():
        old = base.drives().get(role)
        if not d.is_motor:
            if old is None or old.is_motor or old.torque != d.torque:
                items.append(f"{role}.torque={set_text(d.torque)}")
            continue
        if old is None or not old.is_motor:
            if d.preset is None:
                return None
            items.append(f"{role}.preset={d.preset}")
            start = dict(scn.motor.PRESETS[d.preset].values)
        else:
            start = old.values
        items += [f"{role}.{k}={set_text(v)}" for k, v in d.values.items() if start.get(k) != v]
    if set(base.drives()) - set(target.drives()):
        return None
    ea, eb = base.schedule, target.schedule
    if [e.name for e in ea] != [e.name for e in eb]:
        return None
    for x, y in zip(ea, eb):
        dx, dy = scn._entry_data(x), scn._entry_data(y)
        for k, v in dy.items():
            if k != "name" and dx.get(k) != v:
                items.append(f"schedule.{y.name}.{k}={set_text(v)}")
        if set(dx) - set(dy) - {"at", "when"}:
            return None
    return items


def _study_items(st: Study) -> tuple[list[str] | None, str]:
    """The --set items of the study's changes to its base file, checked; (None, why) if none."""
    hit = _checked.get(id(st))
    if hit is not None and hit[0] is st:
        return hit[1], hit[2]
    why = ""
    try:
        file_sc = _file_scenario(st)
        items = _diff_items(file_sc, st.base)
        if items is None:
            why = "the study's [base] changes the schedule's entries, which --set cannot"
        elif _comparable(settings.apply(file_sc, items)) != _comparable(st.base):
            items, why = None, "the base scenario with the study's --set items is not the study's base"
    except (scn.ScenarioError, OSError) as exc:
        items, why = None, f"the base scenario cannot be read: {exc}"
    _checked[id(st)] = (st, items, why)
    return items, why


def _run_items(r: Run) -> list[str]:
    return [f"{_set_name(n)}={set_text(v)}" for n, v in r.values.items()]


def simulate_args(st: Study, r: Run, base_file: Path | None = None) -> list[str] | None:
    """The arguments of ``railcart simulate`` for run r: the base (a shipped scenario's name, its
    file, the SSP) with the study's changes and the run's values as --set items; when the
    study's changes have no --set form, base_file (the study's base.toml) with the run's values;
    None without either."""
    items, _ = _study_items(st)
    if items is not None:
        mine = _run_items(r)
        done = {i.partition("=")[0] for i in mine}
        return [_base_ref(st), *[f"--set={i}" for i in items if i.partition("=")[0] not in done],
                *[f"--set={i}" for i in mine]]
    if base_file is not None and Path(base_file).is_file():
        return [_path_ref(Path(base_file)), *[f"--set={i}" for i in _run_items(r)]]
    return None


def _path_ref(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def simulate_line(st: Study, r: Run, base_file: Path | None = None) -> str:
    """``railcart simulate BASE --set ...`` for run r (``simulate_args``), "" when there is none."""
    args = simulate_args(st, r, base_file)
    return shlex.join(["railcart", "simulate", *args]) if args else ""


# ---- railcart sweep STUDY --run N --------------------------------------------------------------
def rerun(st: Study, n: int, folder: Path | None = None, output=None, fmu_dir=None, log=print,
          overwrite: bool = False):
    """Run n of the study alone, recording every signal; the job of ``jobs.simulate`` (its result
    file default out/<study>-<n>.csv). The figures are compared with the row of
    ``folder/runs.parquet`` when it has one (StudyError when they differ)."""
    from railcart.cosim.presentation import jobs

    run = next((r for r in st.runs if r.id == n), None)
    if run is None:
        raise StudyError(f"study {st.name} has no run {n} (runs 0 to {len(st.runs) - 1})")
    if run.scenario is None:
        raise StudyError(f"study {st.name}, run {n}: {run.problem}")
    line = simulate_line(st, run, Path(folder) / BASE_FILE if folder is not None else None)
    log(f"study {st.name}, run {n}: " + ", ".join(f"{k} = {set_text(v)}" for k, v in run.values.items()))
    log(f"  the same with railcart simulate: {line}" if line else
        f"  no railcart simulate line: {_study_items(st)[1]} (and no {BASE_FILE} in {folder})")
    sc = dataclasses.replace(run.scenario, outputs=None)
    from .spec import study_fmus

    fmus = study_fmus(st, fmu_dir, log)
    job = jobs.simulate(sc, output=output, fmu_dir=fmus["RailCart"].parent, log=log, overwrite=overwrite)
    recorded = _recorded_row(folder, n) if folder is not None else None
    s = job.summaries.get(sc.name)
    if recorded is not None and s is not None:
        figures = s.figures()
        differ = [f for f in FIGURES if not _same(figures[f], recorded.get(f))]
        if differ:
            raise StudyError(f"run {n}: the figures {', '.join(differ)} differ from "
                             f"{folder / 'runs.parquet'} "
                             f"({', '.join(f'{f} {figures[f]!r} != {recorded.get(f)!r}' for f in differ)})")
        log(f"  the figures equal those of run {n} in {folder / 'runs.parquet'}")
    return job


def _same(a, b) -> bool:
    if b is None:
        return False
    a, b = float(a), float(b)
    return a == b or (math.isnan(a) and math.isnan(b))


def _recorded_row(folder: Path, n: int) -> dict | None:
    data = Path(folder) / "runs.parquet"
    if not data.exists():
        return None
    import pyarrow.parquet as pq

    table = pq.read_table(data, columns=["run", "status", *FIGURES])
    rows = [r for r in table.to_pylist() if r["run"] == n and r["status"] == "ok"]
    return rows[0] if rows else None
