"""An optimization file as data (format: examples/optimizations/README.md): ``load``, ``loads``,
``parse`` into an ``Optimization`` (its base study, variables, objectives, constraints, load
cases); every problem an ``OptimizationError`` naming the file, the key and the value. The
variables are named as a study's parameters (``railcart.cosim.scenarios.address``) and checked as a study
checks them; the run itself: ``railcart.study.optimize``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from railcart.cosim.results.report import FIGURES
from railcart.cosim.scenarios.address import Address, resolve, set_text
from railcart.cosim.scenarios.scenario import Scenario
from railcart.cosim.scenarios.tomlfile import Reader, find_toml, read_toml, toml_table

from . import spec
from .spec import StudyError

TOP_KEYS = ("name", "description", "scenario", "base", "variables", "objectives", "constraints",
            "optimizer", "robust")
ROBUST_KEYS = ("cases", "aggregate")
AGGREGATES = ("worst", "mean")
MAX_CASES = 1000
OPTIMIZER_KEYS = ("algorithm", "population", "seed", "budget")
ALGORITHMS = ("nsga2",)
#: min, max, or min_abs: the magnitude minimized (a signed figure: peak_coupling keeps its sign)
SENSES = ("min", "max", "min_abs")


def to_min(sense: str, x):
    """The value the optimizer minimizes for an objective's sense."""
    return x if sense == "min" else -x if sense == "max" else abs(x)
BOUND_KEYS = ("min", "max")
#: sections of [base] a `railcart simulate --set` line can say (a changed schedule cannot)
BASE_SECTIONS = ("cart", "initial", "simulation", "motors")
MAX_BUDGET = 100_000
#: the optimizer's values of a candidate that failed (infeasible, dominated by any feasible one)
FAILED = 1e12


class OptimizationError(StudyError):
    """An optimization file or value that cannot be used; the message names file, key and value."""


@dataclass(frozen=True)
class Variable:
    """A varied parameter: a range [lo, hi], or a choice (``choices``; the optimizer's value is
    the index, lo = 0, hi = len(choices) - 1)."""

    param: Address
    lo: float
    hi: float
    unit: str = ""
    choices: tuple | None = None

    @property
    def name(self) -> str:
        return self.param.name

    def value(self, x: float):
        """The parameter's value for the optimizer's x (a choice: the one at index x)."""
        return self.choices[int(round(x))] if self.choices is not None else x


@dataclass(frozen=True)
class Constraint:
    figure: str
    lo: float | None = None
    hi: float | None = None

    def violations(self, value: float) -> list[float]:
        """pymoo's G (<= 0 satisfied), scaled by the bound."""
        out = []
        if self.hi is not None:
            out.append((value - self.hi) / max(abs(self.hi), 1e-12))
        if self.lo is not None:
            out.append((self.lo - value) / max(abs(self.lo), 1e-12))
        return out

    def describe(self) -> str:
        unit = FIGURES[self.figure][0]
        parts = ([f"{self.figure} >= {self.lo:g}"] if self.lo is not None else []) + \
                ([f"{self.figure} <= {self.hi:g}"] if self.hi is not None else [])
        return " and ".join(parts) + ("" if unit in ("", "1") else f" {unit}")


@dataclass
class Optimization:
    """An optimization file read and checked (``load``)."""

    name: str
    base: Scenario
    base_data: dict = field(repr=False)
    variables: list[Variable]
    objectives: list[tuple[str, str]]  # (figure, "min" | "max")
    constraints: list[Constraint]
    load_cases: list[dict] = field(default_factory=list)  # [robust] load cases ({name: value}), [] if none
    aggregate: str = "worst"
    case_params: list[Address] = field(default_factory=list)
    population: int = 16
    seed: int = 1
    budget: int = 96
    description: str = ""
    path: Path | None = None
    settings: list[str] = field(default_factory=list)  # the [base] changes as --set items
    scenario_ref: str = ""
    # what store.Store asks of a study
    kind: str = "optimization"
    runs: list = field(default_factory=list, repr=False)
    cases: list = field(default_factory=list)

    @property
    def params(self) -> list[Address]:
        return [v.param for v in self.variables]

    @property
    def param_names(self) -> list[str]:
        return [v.name for v in self.variables]

    @property
    def figures(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys([f for f, _ in self.objectives] + [c.figure for c in self.constraints]))

    def fingerprint(self) -> str:
        """What decides the evaluations: base scenario, variables and ranges, objectives,
        constraints, population and seed (not the budget: a larger one continues)."""
        doc = {"kind": self.kind, "base": self.base_data,
               "variables": [(v.name, v.lo, v.hi) for v in self.variables], "objectives": self.objectives,
               "constraints": [(c.figure, c.lo, c.hi) for c in self.constraints],
               "population": self.population, "seed": self.seed, "algorithm": "nsga2"}
        if any(v.choices is not None for v in self.variables):
            doc["choices"] = {v.name: list(v.choices) for v in self.variables if v.choices is not None}
        if self.load_cases:
            doc["robust"] = {"cases": self.load_cases, "aggregate": self.aggregate}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=repr).encode()).hexdigest()

    def headline(self) -> str:
        text = " ".join(self.description.split())
        head, dot, _ = text.partition(". ")
        return head + ("." if dot else "")


# ---- the file ---------------------------------------------------------------------------------
def optimization_folder() -> Path:
    from railcart import paths

    return paths.examples() / "optimizations"


def find(name_or_path: str | Path) -> Path:
    return find_toml(name_or_path, optimization_folder(), "optimization", "optimizations", OptimizationError)


def load(path: str | Path) -> Optimization:
    path = find(path)
    return parse(read_toml(path, OptimizationError), path)


def loads(text: str, name: str = "<string>") -> Optimization:
    return parse(toml_table(text, name, OptimizationError), Path(name))


def unit_of(p: Address) -> str:
    """The unit of a variable (railcart.study.rerun.unit_of: the same for a study's columns)."""
    from .rerun import unit_of as column_unit

    return column_unit(p.name)


def _settings(changes: dict, rd: Reader) -> list[str]:
    """The [base] changes as `--set` items (NAME=VALUE), the sections simulate's --set takes."""
    items = []
    for section, table in changes.items():
        if section not in BASE_SECTIONS:
            raise rd.fail(f"base.{section}", table, "an optimization's [base] changes "
                          + ", ".join(BASE_SECTIONS) + " (what `railcart simulate --set` can repeat); "
                          "write a scenario file with that change and name it in scenario")
        if not isinstance(table, dict):
            raise rd.fail(f"base.{section}", table, "must be a table")
        if section == "motors":
            for role, keys in table.items():
                if not isinstance(keys, dict):
                    raise rd.fail(f"base.motors.{role}", keys, "must be a table")
                for k in sorted(keys, key=lambda k: k not in ("preset", "torque")):
                    items.append(f"motors.{role}.{k}={set_text(keys[k])}")
        else:
            for k, v in table.items():
                if section == "simulation" and k == "outputs":
                    continue
                items.append(f"{section}.{k}={set_text(v)}")
    return items


def parse(data: dict, path: Path) -> Optimization:
    """An Optimization from the parsed TOML; OptimizationError naming file, key and value."""
    rd = Reader(path, OptimizationError)
    if not isinstance(data, dict):
        raise OptimizationError(f"{path}: an optimization is a table of keys")
    name, description = spec.head(rd, data, path, TOP_KEYS)
    changes = data.get("base", {})
    if not isinstance(changes, dict):
        raise rd.fail("base", changes, "must be a table ([base])")
    settings = _settings(changes, rd)
    # the base scenario and the variables as a study reads them (the same names, the same checks)
    if "scenario" not in data:
        raise OptimizationError(f"{path}: scenario is missing: the base scenario, a shipped scenario's name "
                                "or a file (relative to the optimization file)")
    try:
        st = _base_study({"name": name, "scenario": data["scenario"], "base": changes}, path)
    except StudyError as exc:
        raise OptimizationError(str(exc)) from None

    table = data.get("variables")
    if not isinstance(table, dict) or not table:
        raise OptimizationError(f"{path}: [variables] is missing: the parameters to vary and their ranges, "
                                "e.g. cart.c1 = {min = 2e6, max = 2e7}")
    variables = []
    for vname, rng in spec.flatten(table, lambda v: isinstance(v, dict) and (set(v) <= set(BOUND_KEYS)
                                                                           or set(v) == {"choices"})):
        key = f"variables.{vname}"
        p = resolve(vname, st.base_data, lambda problem, k=key, v=rng: rd.fail(k, v, problem))
        if isinstance(rng, dict) and "choices" in rng:
            variables.append(_choice(rd, st, p, key, rng))
            continue
        if not p.numeric_kind:
            raise rd.fail(key, rng, "only numeric parameters take a range (a preset or condition: "
                                    "{choices = [...]}, one optimization per choice, or a study)")
        if not isinstance(rng, dict):
            raise rd.fail(key, rng, "must be a range, e.g. {min = 2e6, max = 2e7}")
        rd.unknown(rng, BOUND_KEYS, key + ".")
        if set(rng) != set(BOUND_KEYS):
            raise rd.fail(key, rng, "a range needs min and max")
        lo, hi = (rd.number(f"{key}.{k}", rng[k], unit=p.unit) for k in BOUND_KEYS)
        if not lo < hi:
            raise rd.fail(key + ".max", rng["max"], f"must be > min = {rng['min']!r}")
        maker = spec._RunMaker(dataclasses.replace(st, params=[p]), rd)
        for end, x in (("min", lo), ("max", hi)):
            try:
                maker.check_single(p, x, f"{key}.{end}", rng[end])
            except StudyError as exc:
                raise OptimizationError(str(exc)) from None
        variables.append(Variable(p, lo, hi, unit_of(p)))
    if len({v.name for v in variables}) != len(variables):
        raise OptimizationError(f"{path}: [variables] names a parameter twice")

    objectives = []
    obj = data.get("objectives")
    if not isinstance(obj, dict) or not obj:
        raise OptimizationError(f"{path}: [objectives] is missing: figures to minimize or maximize, e.g. "
                                'peak_coupling = "min"')
    for f, sense in obj.items():
        _figure(rd, f"objectives.{f}", f, sense)
        if sense not in SENSES:
            raise rd.fail(f"objectives.{f}", sense, 'must be "min", "max" or "min_abs" (the magnitude)')
        objectives.append((f, sense))
    constraints = []
    cons = data.get("constraints", {})
    if not isinstance(cons, dict):
        raise rd.fail("constraints", cons, "must be a table ([constraints])")
    for f, bounds in cons.items():
        key = f"constraints.{f}"
        _figure(rd, key, f, bounds)
        if not isinstance(bounds, dict) or not bounds:
            raise rd.fail(key, bounds, "must be a bound, e.g. {max = 0.5} or {min = 0.1, max = 0.5}")
        rd.unknown(bounds, BOUND_KEYS, key + ".")
        b = {k: rd.number(f"{key}.{k}", v, unit=FIGURES[f][0]) for k, v in bounds.items()}
        if "min" in b and "max" in b and not b["min"] < b["max"]:
            raise rd.fail(key + ".max", bounds["max"], f"must be > min = {bounds['min']!r}")
        constraints.append(Constraint(f, b.get("min"), b.get("max")))

    cases, aggregate, case_params = _robust(rd, st, data.get("robust"), variables)

    opt = data.get("optimizer", {})
    if not isinstance(opt, dict):
        raise rd.fail("optimizer", opt, "must be a table ([optimizer])")
    rd.unknown(opt, OPTIMIZER_KEYS, "optimizer.")
    algorithm = opt.get("algorithm", "nsga2")
    if algorithm not in ALGORITHMS:
        raise rd.fail("optimizer.algorithm", algorithm, f"must be one of {', '.join(ALGORITHMS)}")
    population = rd.integer("optimizer.population", opt.get("population", 16), 4, 10_000)
    seed = rd.integer("optimizer.seed", opt.get("seed", 1), 0, 2**32 - 1)
    budget = rd.integer("optimizer.budget", opt.get("budget", 6 * population), 1, MAX_BUDGET)
    return Optimization(name=name, base=st.base, base_data=st.base_data, variables=variables,
                        objectives=objectives, constraints=constraints, load_cases=cases, aggregate=aggregate,
                        case_params=case_params, population=population, seed=seed,
                        budget=budget, description=description.strip(), path=path, settings=settings,
                        scenario_ref=str(data["scenario"]))


def _choice(rd: Reader, st: spec.Study, p: Address, key: str, rng: dict) -> Variable:
    """A choice variable ({choices = [...]}: two or more distinct values, each valid alone)."""
    choices = rng["choices"]
    if not isinstance(choices, list) or len(choices) < 2 or len({repr(c) for c in choices}) != len(choices):
        raise rd.fail(key + ".choices", choices, "must be a list of two or more distinct values")
    maker = spec._RunMaker(dataclasses.replace(st, params=[p]), rd)
    for k, c in enumerate(choices):
        if isinstance(c, (dict, list)):
            raise rd.fail(f"{key}.choices[{k}]", c, "must be a value (text, number or true/false)")
        try:
            maker.check_single(p, c, f"{key}.choices[{k}]", c)
        except StudyError as exc:
            raise OptimizationError(str(exc)) from None
    return Variable(p, 0.0, float(len(choices) - 1), "", tuple(choices))


def _robust(rd: Reader, st: spec.Study, table: Any, variables: list[Variable]):
    """[robust]: the load cases (the grid of cases = {name = [values]}) and the aggregate."""
    if table is None:
        return [], "worst", []
    if not isinstance(table, dict):
        raise rd.fail("robust", table, "must be a table ([robust])")
    rd.unknown(table, ROBUST_KEYS, "robust.")
    aggregate = table.get("aggregate", "worst")
    if aggregate not in AGGREGATES:
        raise rd.fail("robust.aggregate", aggregate, 'must be "worst" (over the cases) or "mean"')
    grid = table.get("cases")
    if not isinstance(grid, dict) or not grid:
        raise rd.fail("robust.cases", grid, 'must be a table of parameters and their values, e.g. '
                      '{"cart.m2" = [2000.0, 20000.0], "cart.L" = [2.0, 10.0]}')
    names = {v.name for v in variables}
    params, values = [], []
    for name, vals in spec.flatten(grid, lambda v: not isinstance(v, dict)):
        key = f"robust.cases.{name}"
        p = resolve(name, st.base_data, lambda problem, k=key, v=vals: rd.fail(k, v, problem))
        if name in names:
            raise rd.fail(key, vals, "is a variable: a parameter is either optimized or a load case")
        if not isinstance(vals, list) or not vals or len({repr(v) for v in vals}) != len(vals):
            raise rd.fail(key, vals, "must be a list of distinct values")
        maker = spec._RunMaker(dataclasses.replace(st, params=[p]), rd)
        for k, v in enumerate(vals):
            try:
                maker.check_single(p, v, f"{key}[{k}]", v)
            except StudyError as exc:
                raise OptimizationError(str(exc)) from None
        params.append(p)
        values.append(vals)
    cases = [dict(zip([p.name for p in params], combo)) for combo in itertools.product(*values)]
    if len(cases) > MAX_CASES:
        raise rd.fail("robust.cases", grid, f"makes {len(cases)} cases: at most {MAX_CASES}")
    return cases, aggregate, params


def _figure(rd: Reader, key: str, f: str, value: Any) -> None:
    if f not in FIGURES:
        import difflib

        close = difflib.get_close_matches(f, list(FIGURES), n=2)
        hint = f"; did you mean {' or '.join(close)}?" if close else f"; known: {', '.join(FIGURES)}"
        raise rd.fail(key, value, "unknown figure" + hint)


def _base_study(data: dict, path: Path) -> spec.Study:
    """The base scenario read as a study reads it (spec.parse of a one-run grid: the base's own
    stop time), its runs and parameters left out."""
    probe = spec.parse({**data, "parameters": {"simulation": {"stop_time": [1.0]}}}, path)
    st = spec.parse({**data, "parameters": {"simulation": {"stop_time": [probe.base.stop_time]}}}, path)
    st.params, st.grid, st.runs = [], {}, []
    return st


