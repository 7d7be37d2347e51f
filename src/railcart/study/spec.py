"""Study files as data: a TOML file read into a ``Study`` and its runs (format: examples/studies/README.md).

A study is a base scenario (a scenario file, with changes), the parameters to vary by the names
of the scenario files (``cart.m2``, ``motors.travel.M_start``, ``simulation.step``,
``initial.dq[4]``, ``schedule.travel stop.travel_brake``: ``railcart.cosim.scenarios.address``, as ``--set``
names them) and a design: a full grid, a list of cases (and both), a Monte Carlo sample, or a
Sobol/Saltelli sample for sensitivity (SALib).
Every run is a scenario made the way a scenario file is read (``scenario.parse``), so a value
the FMUs would refuse is refused before any run, with the message naming the study file, the key
and the value (``StudyError``, a ``ScenarioError``). A sampled value outside the allowed range
(Monte Carlo, Sobol) is not the file's mistake: that run is recorded as ``invalid``.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from railcart.cosim.results.report import FIGURES, SIGNALS
from railcart.cosim.scenarios import scenario as scn
from railcart.cosim.scenarios.address import Address, put, resolve
from railcart.cosim.scenarios.scenario import Scenario, ScenarioError
from railcart.cosim.scenarios.tomlfile import Reader, find_toml, read_toml, show, toml_table
from railcart.physics import parameters as par
from railcart.system import step_of

KINDS = ("grid", "cases", "monte_carlo", "sobol")
DISTRIBUTIONS = ("uniform", "normal")
TOP_KEYS = ("name", "description", "scenario", "figures", "base", "design", "parameters", "cases")
DESIGN_KEYS = ("kind", "samples", "seed")
MAX_RUNS = 1_000_000
#: the columns the figures are computed from (every run records only these)
SUMMARY_COLUMNS = SIGNALS


class StudyError(ScenarioError):
    """A study file or value that cannot be used; the message names file, key and value."""


# ---- parameters -----------------------------------------------------------------------
def flatten(table: dict, leaf, prefix: tuple = ()) -> list[tuple[str, Any]]:
    """(name, value) of a nested table of parameters (TOML dotted keys: cart.m2 = ..., or quoted
    whole names: "cart.m2" = ...); leaf(value) says where the nesting stops."""
    out = []
    for key, value in table.items():
        path = (*prefix, key)
        if isinstance(value, dict) and not leaf(value):
            out += flatten(value, leaf, path)
        else:
            out.append((".".join(path), value))
    return out


def base_value(p: Address, sc: Scenario) -> Any:
    """The base scenario's value of a parameter (for +-% and normal distributions around it)."""
    if p.section == "cart":
        if p.key in par.DEFAULTS:
            return sc.cart_values()[p.key]
        if p.key == "W_specific":
            return float(sc.cart.get("W_specific", par.W_SPECIFIC.default))
        return sc.cart.get(p.key, par.BY_NAME[p.key].default if p.key in par.BY_NAME else None)
    if p.section == "initial":
        return float(sc.initial.get(p.key, 0.0))
    if p.section == "simulation":
        if p.key == "step":
            return step_of(None, sc)
        return getattr(sc, p.key)
    if p.section == "motors":
        d = sc.drives().get(p.owner)
        if d is None:
            return None
        if p.key == "torque":
            return d.torque
        if p.key == "preset":
            return d.preset
        return d.values.get(p.key) if d.values else None
    e = next(e for e in sc.schedule if e.name == p.owner)
    if p.key == "when":
        return str(e.when) if e.when else None
    if p.key == "at":
        return e.at
    return getattr(e.action, p.key)


# ---- distributions ----------------------------------------------------------------------
@dataclass(frozen=True)
class Distribution:
    """uniform on [lo, hi], or normal (mean, std); the SI unit of the parameter."""

    kind: str  # uniform or normal
    a: float  # lo or mean
    b: float  # hi or std

    def draw(self, rng, n: int):
        return rng.uniform(self.a, self.b, n) if self.kind == "uniform" else rng.normal(self.a, self.b, n)

    def salib(self) -> tuple[str, list[float]]:
        """SALib's dists entry and bounds."""
        return ("unif", [self.a, self.b]) if self.kind == "uniform" else ("norm", [self.a, self.b])

    def describe(self) -> str:
        if self.kind == "uniform":
            return f"uniform on [{self.a:.6g}, {self.b:.6g}]"
        return f"normal, mean {self.a:.6g}, std {self.b:.6g}"


DIST_KEYS = ("distribution", "min", "max", "mean", "std", "percent")


def distribution(rd: Reader, key: str, spec: Any, base: Any, unit: str | None = None) -> Distribution:
    """A distribution table: {distribution = "uniform", min, max} or {..., percent} (+-percent of
    the base value), {distribution = "normal", mean (default: the base value), std} or {...,
    percent} (std in percent of the mean). min, max, mean and std may carry a unit ("8 t"): in unit."""
    if not isinstance(spec, dict) or "distribution" not in spec:
        raise rd.fail(key, spec, 'must be a distribution, e.g. {distribution = "uniform", percent = 10} '
                                 'or {distribution = "normal", mean = 2000.0, std = 200.0}')
    rd.unknown(spec, DIST_KEYS, key + ".")
    kind = spec["distribution"]
    if kind not in DISTRIBUTIONS:
        raise rd.fail(key + ".distribution", kind, f"must be one of {', '.join(DISTRIBUTIONS)}")
    nums = {k: rd.number(f"{key}.{k}", v, unit=None if k == "percent" else unit)
            for k, v in spec.items() if k != "distribution"}
    if "percent" in nums:
        if not 0 < nums["percent"] <= 100:
            raise rd.fail(key + ".percent", spec["percent"], "must lie in (0, 100]")
        if not isinstance(base, (int, float)) or isinstance(base, bool) or base == 0:
            raise rd.fail(key + ".percent", spec["percent"], f"needs a non-zero number as the base value "
                                                             f"(the base scenario has {base!r})")
    if kind == "uniform":
        extra = {"mean", "std"} & set(nums)
        if extra:
            raise rd.fail(f"{key}.{sorted(extra)[0]}", spec[sorted(extra)[0]], "a uniform distribution "
                                                                              "takes min and max, or percent")
        if "percent" in nums:
            if {"min", "max"} & set(nums):
                raise rd.fail(key, spec, "give min and max, or percent, not both")
            d = abs(base) * nums["percent"] / 100
            return Distribution("uniform", base - d, base + d)
        if not {"min", "max"} <= set(nums):
            raise rd.fail(key, spec, "a uniform distribution needs min and max (or percent)")
        if not nums["min"] < nums["max"]:
            raise rd.fail(key + ".max", spec["max"], f"must be > min = {spec['min']!r}")
        return Distribution("uniform", nums["min"], nums["max"])
    extra = {"min", "max"} & set(nums)
    if extra:
        raise rd.fail(f"{key}.{sorted(extra)[0]}", spec[sorted(extra)[0]], "a normal distribution takes "
                                                                          "mean and std, or percent")
    mean = nums.get("mean", base)
    if not isinstance(mean, (int, float)) or isinstance(mean, bool):
        raise rd.fail(key, spec, f"needs a mean (the base scenario has {base!r})")
    if "percent" in nums and "std" in nums:
        raise rd.fail(key, spec, "give std or percent, not both")
    if "percent" in nums:
        if mean == 0:
            raise rd.fail(key + ".percent", spec["percent"], "needs a non-zero mean")
        std = abs(mean) * nums["percent"] / 100
    elif "std" in nums:
        std = nums["std"]
        if not std > 0:
            raise rd.fail(key + ".std", spec["std"], "must be > 0")
    else:
        raise rd.fail(key, spec, "a normal distribution needs std (or percent)")
    return Distribution("normal", float(mean), float(std))


# ---- the study ---------------------------------------------------------------------------
@dataclass
class Run:
    """One run of a study: its number, case, parameter values and scenario (None if the values
    cannot make one: ``problem`` says why; the run is then recorded as invalid)."""

    id: int
    values: dict[str, Any]
    case: str | None = None
    scenario: Scenario | None = None
    problem: str | None = None


@dataclass
class Study:
    """A parameter study: base scenario, parameters, design, the figures to show."""

    name: str
    kind: str
    base: Scenario
    base_data: dict = field(repr=False)
    params: list[Address]
    runs: list[Run] = field(repr=False)
    figures: tuple[str, ...] = tuple(FIGURES)
    description: str = ""
    path: Path | None = None
    grid: dict[str, list] = field(default_factory=dict)  # grid: parameter -> values
    cases: list[str] = field(default_factory=list)  # case names, in order
    distributions: dict[str, Distribution] = field(default_factory=dict)
    samples: int | None = None
    seed: int | None = None
    notes: list[str] = field(default_factory=list)  # what the user should know of the design (printed)

    @property
    def param_names(self) -> list[str]:
        return [p.name for p in self.params]

    def fingerprint(self) -> str:
        """Hash of what decides the runs: the base scenario's data and every run's values."""
        doc = {"kind": self.kind, "base": self.base_data,
               "runs": [(r.id, r.case, r.values) for r in self.runs]}
        text = json.dumps(doc, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()

    def headline(self) -> str:
        text = " ".join(self.description.split())
        head, dot, _ = text.partition(". ")
        return head + ("." if dot else "")


def study_folder() -> Path:
    """examples/studies/ of the checkout, else of the installed package (``railcart.paths``)."""
    from railcart import paths

    return paths.study_folder()


def find(name_or_path: str | Path) -> Path:
    """A study file by path, or by name in examples/studies/ of the checkout."""
    return find_toml(name_or_path, study_folder(), "study", "studies", StudyError)


def load(path: str | Path) -> Study:
    """Read and check a study file (a path or a shipped study's name)."""
    path = find(path)
    return parse(read_toml(path, StudyError), path)


def with_base(study: str | Path, base: str | Path) -> Study:
    """The study file with another base scenario (``railcart sweep STUDY --base PATH``): a
    scenario file, an SSP or an .ssv parameter set, in place of its ``scenario`` key."""
    path = find(study)
    data = read_toml(path, StudyError)
    data["scenario"] = str(Path(base).resolve())
    return parse(data, path)


def loads(text: str, name: str = "<string>") -> Study:
    return parse(toml_table(text, name, StudyError), Path(name))


def _is_dist(value: Any) -> bool:
    return isinstance(value, dict) and "distribution" in value


def _merge(into: dict, changes: dict) -> None:
    """Tables merged key by key; any other value (also the [[schedule]] list) replaces."""
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = copy.deepcopy(value)


def head(rd: Reader, data: dict, path: Path, top_keys) -> tuple[str, str]:
    """The name (default: the file's stem) and the description of a study or optimization file,
    its keys checked against top_keys."""
    rd.unknown(data, top_keys, "")
    name = data.get("name", path.stem)
    problem = scn.name_problem(name)
    if problem:
        raise rd.fail("name", name, problem)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise rd.fail("description", description, "must be a string")
    return name, description


def parse(data: dict, path: Path) -> Study:
    """A Study from the parsed TOML (a dict); path names the file in messages and is where a
    relative base scenario is looked for."""
    rd = Reader(path, StudyError)
    if not isinstance(data, dict):
        raise StudyError(f"{path}: a study is a table of keys, got {type(data).__name__}")
    name, description = head(rd, data, path, TOP_KEYS)
    base, base_data = _base(rd, data, path, name)
    figures = _figures(rd, data)

    design = data.get("design", {})
    if not isinstance(design, dict):
        raise rd.fail("design", design, "must be a table ([design])")
    rd.unknown(design, DESIGN_KEYS, "design.")
    kind = design.get("kind", "cases" if "cases" in data and "parameters" not in data else "grid")
    if kind not in KINDS:
        raise rd.fail("design.kind", kind, f"must be one of {', '.join(KINDS)}")

    table = data.get("parameters", {})
    if not isinstance(table, dict):
        raise rd.fail("parameters", table, "must be a table ([parameters])")
    flat = flatten(table, _is_dist)
    params = {}
    for pname, _value in flat:
        params[pname] = resolve(pname, base_data, lambda problem, n=pname, v=_value: rd.fail(
            f"parameters.{n}", v, problem))
    study = Study(name=name, kind=kind, base=base, base_data=base_data, params=list(params.values()),
                  runs=[], figures=figures, description=description.strip(), path=path)
    maker = _RunMaker(study, rd)
    cases = data.get("cases")
    if kind in ("monte_carlo", "sobol"):
        if cases is not None:
            raise rd.fail("cases", cases, f"a {kind} design takes no cases (use kind = \"grid\" with cases)")
        _sample_design(rd, study, design, flat, params, maker)
    else:
        _grid_design(rd, study, design, flat, params, maker, cases)
    return study


def _base(rd: Reader, data: dict, path: Path, name: str) -> tuple[Scenario, dict]:
    """The base scenario with the study's [base] changes, and its file's data."""
    if "scenario" not in data:
        raise StudyError(f"{path}: scenario is missing: the base scenario, a shipped scenario's name or a "
                         "file (relative to the study file)")
    ref = data["scenario"]
    if not isinstance(ref, str) or not ref.strip():
        raise rd.fail("scenario", ref, "must be a scenario name or file")
    local = path.parent / ref
    from railcart.cosim.scenarios import ssp_input

    try:
        base_path = local if local.is_file() or ssp_input.is_system(local) else scn.find(ref)
        # an SSP (or .ssv on the build's SSP): the scenario it describes (railcart.cosim.scenarios.ssp_input)
        base_data = ssp_input.scenario_data(base_path) if ssp_input.is_system(base_path) else \
            read_toml(base_path, ScenarioError)
    except ScenarioError as exc:
        raise rd.fail("scenario", ref, str(exc)) from None
    changes = data.get("base", {})
    if not isinstance(changes, dict):
        raise rd.fail("base", changes, "must be a table ([base]) in the scenario file's format")
    _merge(base_data, changes)
    base_data.pop("name", None)
    base_data["name"] = name
    sim = base_data.setdefault("simulation", {})
    if isinstance(sim, dict):
        sim["outputs"] = list(SUMMARY_COLUMNS)  # the figures' columns (values as with all)
    label = f"{path} (base scenario {base_path.name}" + (" with [base])" if changes else ")")
    try:
        base = scn.parse(copy.deepcopy(base_data), Path(label))
    except ScenarioError as exc:
        raise StudyError(str(exc)) from None
    return dataclasses.replace(base, path=base_path), base_data


def _figures(rd: Reader, data: dict) -> tuple[str, ...]:
    figures = data.get("figures", list(FIGURES))
    if not isinstance(figures, list) or not figures or not all(isinstance(f, str) for f in figures):
        raise rd.fail("figures", figures, "must be a list of figure names")
    for k, f in enumerate(figures):
        if f not in FIGURES:
            close = difflib.get_close_matches(f, list(FIGURES), n=2)
            hint = f"; did you mean {' or '.join(close)}?" if close else f"; known: {', '.join(FIGURES)}"
            raise rd.fail(f"figures[{k}]", f, "unknown figure" + hint)
    return tuple(figures)


def _sample_design(rd: Reader, study: Study, design: dict, flat: list, params: dict,
                   maker: _RunMaker) -> None:
    """The distributions and the sampled runs of a monte_carlo or sobol design."""
    if not flat:
        raise StudyError(f"{study.path}: [parameters] is missing: the distributions of the parameters "
                         "to vary")
    samples = rd.integer("design.samples", design.get("samples", 64), 1, MAX_RUNS)
    seed = rd.integer("design.seed", design.get("seed", 1), 0, 2**32 - 1)
    study.samples, study.seed = samples, seed
    for pname, spec in flat:
        p = params[pname]
        key = f"parameters.{pname}"
        if not p.numeric_kind:
            raise rd.fail(key, spec, "only numeric parameters can be sampled; vary it in a grid")
        study.distributions[pname] = d = distribution(rd, key, spec, base_value(p, study.base), p.unit)
        if d.kind == "uniform":  # the ends of the range are values the user gave: must be valid
            for end, x in (("min", d.a), ("max", d.b)):
                maker.check_single(p, x, f"{key} (the range's {end}, {x:.6g})", spec)
    if study.kind == "sobol" and samples & (samples - 1):
        lo = 1 << (samples.bit_length() - 1)
        study.notes.append(
            f"design.samples = {samples} is not a power of two: a Sobol sequence is balanced only at "
            f"2^k points, so the sensitivity indices converge slower (SALib warns of it); "
            f"{lo} or {2 * lo} samples would keep its balance properties")
    study.runs = _sampled(study, maker)


def _grid_design(rd: Reader, study: Study, design: dict, flat: list, params: dict, maker: _RunMaker,
                 cases: Any) -> None:
    """The grid, the cases and their runs of a grid or cases design."""
    kind = study.kind
    if "samples" in design or "seed" in design:
        k = "samples" if "samples" in design else "seed"
        raise rd.fail(f"design.{k}", design[k], f"only a monte_carlo or sobol design takes {k}")
    grid = {}
    for pname, values in flat:
        key = f"parameters.{pname}"
        if kind == "cases":
            raise rd.fail(key, values, "a cases design takes its values from [[cases]]; use kind = \"grid\" "
                                       "to combine cases with a grid")
        if not isinstance(values, list) or not values:
            raise rd.fail(key, values, "a grid parameter takes a non-empty list of values, e.g. "
                                       "[5000.0, 10000.0]")
        typed = []
        for j, v in enumerate(values):
            if isinstance(v, (dict, list)):
                raise rd.fail(f"{key}[{j}]", v, "must be a number, string or boolean")
            x = params[pname].typed(v, lambda problem, k=f"{key}[{j}]", v=v: rd.fail(k, v, problem))
            maker.check_single(params[pname], x, f"{key}[{j}]", v)
            typed.append(x)
        values = typed
        if len(set(map(repr, values))) != len(values):
            raise rd.fail(key, values, "lists a value twice")
        grid[pname] = values
    study.grid = grid
    case_list = _cases(rd, cases, study.base_data, study, maker) if cases is not None else []
    if kind == "cases" and not case_list:
        raise StudyError(f"{study.path}: a cases design needs [[cases]]")
    if kind == "grid" and not grid and not case_list:
        raise StudyError(f"{study.path}: [parameters] is missing: the lists of values of the grid")
    n = math.prod(len(v) for v in grid.values()) * max(1, len(case_list))
    if n > MAX_RUNS:
        raise rd.fail("parameters", {k: len(v) for k, v in grid.items()}, f"gives {n} runs, more than "
                                                                             f"MAX_RUNS = {MAX_RUNS}")
    runs = []
    for case in case_list or [(None, {})]:
        for combo in itertools.product(*grid.values()):
            values = {**case[1], **dict(zip(grid, combo))}
            runs.append(maker.make(len(runs), values, case[0], explicit=True))
    study.runs = runs


def _cases(rd: Reader, cases: Any, base_data: dict, study: Study, maker: _RunMaker) -> list:
    if not isinstance(cases, list) or not cases or not all(isinstance(c, dict) for c in cases):
        raise rd.fail("cases", cases, "must be one or more [[cases]] tables")
    out, names = [], []
    for k, c in enumerate(cases):
        name = c.get("name", f"case {k}")
        if not isinstance(name, str) or not name.strip() or scn._control(name):
            raise rd.fail(f"cases[{k}].name", name, "must be a non-empty string without control characters")
        if name in names:
            raise rd.fail(f"cases[{k}].name", name, "is used by more than one case")
        names.append(name)
        values = {}
        for pname, v in flatten({k2: v2 for k2, v2 in c.items() if k2 != "name"}, lambda _: False):
            key = f"cases[{k}] ('{name}').{pname}"
            p = resolve(pname, base_data, lambda problem, key=key, v=v: rd.fail(key, v, problem))
            if pname in study.grid:
                raise rd.fail(key, v, "is also a grid parameter")
            if isinstance(v, list):
                raise rd.fail(key, v, "a case gives one value per parameter")
            if p not in study.params:
                study.params.append(p)
            values[pname] = p.typed(v, lambda problem, key=key, v=v: rd.fail(key, v, problem))
        if not values:
            raise StudyError(f"{rd.file}: cases[{k}] ('{name}'): changes nothing; give parameters, e.g. "
                             "motors.travel.preset = \"travel_kloss\"")
        maker.make(-1, values, name, explicit=True, key=f"cases[{k}] ('{name}')")
        out.append((name, values))
    study.cases = names
    # every case names the same columns: a parameter a case does not set keeps the base's value
    return out


def _sampled(study: Study, maker: _RunMaker) -> list[Run]:
    import numpy as np

    names = list(study.distributions)
    dists = [study.distributions[n] for n in names]
    if study.kind == "monte_carlo":
        rng = np.random.default_rng(study.seed)
        cols = [d.draw(rng, study.samples) for d in dists]
        rows = np.column_stack(cols)
    else:
        rows = saltelli(dists, study.samples, study.seed)
    if len(rows) > MAX_RUNS:
        raise StudyError(f"{study.path}: design.samples = {study.samples} gives {len(rows)} runs, more than "
                         f"MAX_RUNS = {MAX_RUNS}")
    return [maker.make(k, {n: float(x) for n, x in zip(names, row)}, None, explicit=False)
            for k, row in enumerate(rows)]


def salib_problem(dists: list[Distribution], names: list[str] | None = None) -> dict:
    names = names or [f"x{k}" for k in range(len(dists))]
    entries = [d.salib() for d in dists]
    return {"num_vars": len(dists), "names": list(names), "dists": [e[0] for e in entries],
            "bounds": [e[1] for e in entries]}


def saltelli(dists: list[Distribution], n: int, seed: int):
    """SALib's Saltelli extension of a Sobol sequence: N (D + 2) rows (first order and total)."""
    import warnings

    from SALib.sample import sobol as sobol_sample

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # N not a power of 2: SALib warns; Study.notes says so, once
        return sobol_sample.sample(salib_problem(dists), n, calc_second_order=False, seed=seed)


class _RunMaker:
    """Scenarios of runs from parameter values, as a scenario file with those values is read."""

    def __init__(self, study: Study, rd: Reader):
        self.study, self.rd = study, rd
        self.by_name = {p.name: p for p in study.params}

    def _scenario(self, values: dict, run_id: int) -> Scenario:
        data = copy.deepcopy(self.study.base_data)
        put(data, [(self._param(n), v) for n, v in values.items()])
        data["name"] = f"{self.study.name}-{run_id}" if run_id >= 0 else self.study.name
        sc = scn.parse(data, Path(str(self.study.base.path)))
        scn.check_grid(step_of(None, sc), sc.stop_time, sc.output_interval)
        return dataclasses.replace(sc, path=self.study.base.path)

    def _param(self, name: str) -> Address:
        p = self.by_name.get(name)
        if p is None:
            p = self.by_name[name] = next(q for q in self.study.params if q.name == name)
        return p

    def check_single(self, p: Address, value: Any, key: str, shown: Any) -> None:
        """The base scenario with only this value changed must be valid (a value the user wrote)."""
        try:
            self._scenario({p.name: value}, -1)
        except ScenarioError as exc:
            raise self.rd.fail(key, shown, self.problem_of(exc)) from None

    def make(self, run_id: int, values: dict, case: str | None, explicit: bool,
             key: str | None = None) -> Run:
        try:
            sc = self._scenario(values, run_id)
        except ScenarioError as exc:
            if explicit:
                if key is None:
                    key = "the combination " + ", ".join(f"{n} = {show(v)}" for n, v in values.items())
                    raise StudyError(f"{self.rd.file}: {key}: {self.problem_of(exc)}") from None
                raise self.rd.fail(key, values, self.problem_of(exc)) from None
            return Run(run_id, values, case, None, self.problem_of(exc))
        return Run(run_id, values, case, sc)

    def problem_of(self, exc: ScenarioError) -> str:
        """A scenario error without the base scenario's file in front: '<key> = <value>: <problem>'
        (the key as in a scenario file)."""
        text, label = str(exc), f"{self.study.base.path}: "
        return text[len(label):] if text.startswith(label) else text


def study_fmus(st: Study, fmu_dir=None, log=print) -> dict[str, Path]:
    """The FMUs of the study's runs: an SSP base's own (read into a temporary folder: the
    caller reads them before it is gone), else those of fmu_dir (built there if needed)."""
    from railcart.cosim.scenarios import ssp_input

    if ssp_input.own_fmus(st.base.path):
        if fmu_dir is not None:
            raise StudyError(f"the base {st.base.path} brings its own FMUs; --fmu-dir is for the others")
        import tempfile

        folder = Path(tempfile.mkdtemp(prefix="railcart-ssp-"))
        import atexit
        import shutil

        atexit.register(shutil.rmtree, folder, True)
        return ssp_input.read(st.base.path, folder).fmus
    from railcart.cosim.engine.fmus import ensure

    return ensure(Path(fmu_dir) if fmu_dir else None, log=log, stale_ok=True)
