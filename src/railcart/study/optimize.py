"""Multi-objective design optimization on Dask: ``optimize(file)`` (``railcart.optimize``,
``railcart optimize NAME``; format: examples/optimizations/README.md).

An optimization file is a base scenario (a scenario file, with changes), the variables (any
numeric parameter a study can vary, by the same names: ``cart.c1``, ``motors.travel.M_start``,
``simulation.step``, ``initial.dq[4]``, ``schedule.travel stop.travel_brake``) with their
ranges, the objectives (figures a study extracts, each minimized or maximized) and constraints
on figures (``max``/``min``). The optimizer is pymoo's NSGA-II, driven by ask and tell: each
generation's candidates are made into scenarios as a study's runs are (``spec._RunMaker``), run
on the Dask workers of ``railcart sweep`` (``worker.run_one``, the FMUs sent as its plugin) and
recorded in a Parquet dataset as they arrive (``store.Store``). NSGA-II draws from its own
seeded generator, so a rerun replays the same generations: a candidate already recorded (the
same values) is taken from the table, not run again, and the optimization goes on where it
stopped.

A variable may also be a choice (``{choices = ["none", "zv", "zvd", "ei"]}``): the optimizer
varies its index (an integer, by a rounding repair of NSGA-II's real-valued operators).

``[robust]`` evaluates every candidate in several load cases (a grid of parameters a study can
vary, e.g. ``cart.m2`` and ``cart.L``) and gives the optimizer one value per figure: the worst
over the cases (``aggregate = "worst"``) or their mean (``"mean"``); a constraint must hold in
every case (its worst case). One setting for all the cases: the robust choice.

A failed or invalid run, or one without a value of an objective or constrained figure (no stop:
no residual swing), is infeasible for the optimizer (dominated by every feasible candidate).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from railcart.cosim import scenario as scn
from railcart.cosim.address import Address, resolve
from railcart.cosim.report import FIGURES
from railcart.cosim.scenario import Scenario
from railcart.cosim.tomlfile import Reader, find_toml, read_toml, toml_table
from railcart.files import IMAGES, OutputError, check_folder, check_outputs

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


def _to_min(sense: str, x):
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
                    items.append(f"motors.{role}.{k}={_text(keys[k])}")
        else:
            for k, v in table.items():
                if section == "simulation" and k == "outputs":
                    continue
                items.append(f"{section}.{k}={_text(v)}")
    return items


def _text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def parse(data: dict, path: Path) -> Optimization:
    """An Optimization from the parsed TOML; OptimizationError naming file, key and value."""
    rd = Reader(path, OptimizationError)
    if not isinstance(data, dict):
        raise OptimizationError(f"{path}: an optimization is a table of keys")
    rd.unknown(data, TOP_KEYS, "")
    name = data.get("name", path.stem)
    problem = scn.name_problem(name)
    if problem:
        raise rd.fail("name", name, problem)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise rd.fail("description", description, "must be a string")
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


# ---- evaluating candidates --------------------------------------------------------------------
Evaluate = Callable[[list[tuple[int, dict, Scenario]]], Iterable[tuple[int, dict]]]


class DaskEvaluator:
    """Runs candidates on the Dask workers of ``railcart sweep`` (its plugin and run_one); yields
    (id, row) as each arrives."""

    def __init__(self, client, sha: str, data: dict, name: str, timeout: float | None = None):
        from . import worker

        self.client, self.sha, self.name, self.timeout = client, sha, name, timeout
        client.register_plugin(worker.FMUPlugin(sha, data), name=worker.plugin_name(sha))
        self.lost = 0

    def __call__(self, batch):
        from . import batches

        for i, row in batches.gather(self.client, self.sha, [(i, sc) for i, _values, sc in batch],
                                     f"railcart-opt-{self.name}", timeout=self.timeout):
            if row is None:
                self.lost += 1
                continue
            yield i, row
        if self.lost:
            raise StudyError(f"{self.lost} evaluation(s) did not finish (their worker or the scheduler was "
                             "lost); the recorded ones stay: run the same command again")


def function_evaluator(fn: Callable[[dict], dict]) -> Evaluate:
    """An evaluator of a Python function of the variables' values ({name: value} -> {figure:
    value}), in this process: for test problems with a known front (the rest of the path is the
    same: scenarios made, rows recorded, the optimizer told)."""

    def evaluate(batch):
        for i, values, _sc in batch:
            t0 = time.perf_counter()
            figs = fn(values)
            yield i, {"status": "ok", "message": "", **figs, "wall_time": time.perf_counter() - t0,
                      "worker": "local"}

    return evaluate


# ---- the optimization -------------------------------------------------------------------------
def _schema(op: Optimization):
    import pyarrow as pa

    fields = [pa.field("run", pa.int64(), metadata={"meaning": "evaluation number"}),
              pa.field("generation", pa.int64())]
    for v in op.variables:
        fields.append(pa.field(v.name, pa.float64(), metadata={"unit": v.unit}))
    fields += [pa.field(f, pa.float64(), metadata={"unit": FIGURES[f][0]}) for f in FIGURES]
    fields += [pa.field("status", pa.string()), pa.field("message", pa.string()),
               pa.field("t_end", pa.float64()), pa.field("wall_time", pa.float64()),
               pa.field("cpu_time", pa.float64()), pa.field("worker", pa.string())]
    return pa.schema(fields, metadata={"railcart.optimization": op.name,
                                       "railcart.fingerprint": op.fingerprint()})


def _key(values: dict, names: list[str]) -> tuple:
    return tuple(float(values[n]) for n in names)


def _fg(op: Optimization, row: dict) -> tuple[list[float], list[float]]:
    """pymoo's F (minimized) and G (<= 0) of a recorded row; a failed one is infeasible."""
    vals = {f: row.get(f) for f in op.figures}
    ok = row.get("status") == "ok" and all(isinstance(x, (int, float)) and math.isfinite(x)
                                           for x in vals.values())
    n_g = max(1, sum(len(c.violations(0.0)) for c in op.constraints))
    if not ok:
        return [FAILED] * len(op.objectives), [FAILED] * n_g
    F = [_to_min(s, vals[f]) for f, s in op.objectives]
    G = [g for c in op.constraints for g in c.violations(vals[c.figure])] or [-1.0]
    return F, G


def feasible(op: Optimization, df):
    """The rows that ran, have every figure needed and meet the constraints (a boolean Series)."""
    import numpy as np

    mask = (df["status"] == "ok").to_numpy().copy()
    for f in op.figures:
        mask &= np.isfinite(df[f].to_numpy(float))
    for c in op.constraints:
        x = df[c.figure].to_numpy(float)
        if c.hi is not None:
            mask &= x <= c.hi
        if c.lo is not None:
            mask &= x >= c.lo
    return mask


def pareto(op: Optimization, df):
    """The feasible, non-dominated rows of a table (one per objective vector), sorted by the
    first objective."""
    import numpy as np

    ok = df[feasible(op, df)]
    if not len(ok):
        return ok
    F = np.column_stack([_to_min(s, ok[f].to_numpy(float)) for f, s in op.objectives])
    keep = []
    for k in range(len(F)):
        dominated = np.any(np.all(F <= F[k], axis=1) & np.any(F < F[k], axis=1))
        if not dominated:
            keep.append(k)
    front = ok.iloc[keep]
    front = front.loc[~front.duplicated(subset=[f for f, _ in op.objectives])]
    return front.sort_values(op.objectives[0][0]).reset_index(drop=True)


def _maker(op: Optimization) -> spec._RunMaker:
    """Candidates' scenarios, made as a study makes its runs'."""
    return spec._RunMaker(spec.Study(name=op.name, kind="grid", base=op.base, base_data=op.base_data,
                                     params=op.params + op.case_params, runs=[], path=op.path),
                          Reader(op.path, StudyError))


def scenario_values(op: Optimization, values: dict) -> dict:
    """The parameters' values of a candidate (the optimizer's: a choice as its index)."""
    return {v.name: v.value(values[v.name]) for v in op.variables}


def scenario_of(op: Optimization, values: dict, number: int = 0, case: dict | None = None) -> Scenario | None:
    """The scenario a candidate runs (in a [robust] load case; None if its values make none)."""
    return _maker(op).make(number, {**scenario_values(op, values), **(case or {})}, None,
                           explicit=False).scenario


def simulate_line(op: Optimization, row, case: dict | None = None) -> str:
    """The `railcart simulate` command that reruns a candidate (the base scenario, its [base]
    changes and the variables' values as --set items; in a [robust] load case: its values too)."""
    import shlex

    ref = op.scenario_ref
    if op.path is not None and (op.path.parent / ref).is_file():
        ref = str(op.path.parent / ref)
    items = list(op.settings) + [f"{v.name}={_text(v.value(float(row[v.name])))}" for v in op.variables]
    items += [f"{n}={_text(x)}" for n, x in (case or {}).items()]
    return "railcart simulate " + shlex.quote(ref) + "".join(f" --set {shlex.quote(i)}" for i in items)


def case_label(case: dict) -> str:
    return ", ".join(f"{n} = {x!r}" for n, x in case.items())


def _direction(op: Optimization, f: str) -> str:
    """Which end of a figure over the cases is its worst: "max", "min" or "abs" (largest magnitude)."""
    for g, sense in op.objectives:
        if g == f:
            return {"min": "max", "max": "min", "min_abs": "abs"}[sense]
    for c in op.constraints:
        if c.figure == f:
            return "max" if c.hi is not None else "min"
    return "max"


def aggregate(op: Optimization, rows: list[dict]) -> dict:
    """One evaluation's row from its runs in the load cases (op.load_cases, in order): each
    objective the worst over the cases (or the mean: ``aggregate = "mean"``; a min_abs one the mean
    magnitude), each constrained figure its worst (a constraint holds in every case), the other
    figures nan; failed if a case failed (the message names it); times summed."""
    out = {f: math.nan for f in FIGURES}
    bad = [(case, r) for case, r in zip(op.load_cases, rows) if r.get("status") != "ok"]
    times = {k: sum(float(r.get(k) or 0.0) for r in rows) for k in ("wall_time", "cpu_time")}
    out.update(times, t_end=max(float(r.get("t_end") or 0.0) for r in rows), worker=rows[0].get("worker"))
    if bad:
        case, r = bad[0]
        return {**out, "status": r.get("status", "failed"),
                "message": f"in the case {case_label(case)}: {r.get('message', '')}"}
    objectives = dict(op.objectives)
    for f in op.figures:
        x = [float(r[f]) if isinstance(r.get(f), (int, float)) else math.nan for r in rows]
        if not all(math.isfinite(v) for v in x):
            continue  # a case without the figure: none for the optimizer (infeasible)
        if op.aggregate == "mean" and f in objectives and not any(c.figure == f for c in op.constraints):
            out[f] = sum(abs(v) if objectives[f] == "min_abs" else v for v in x) / len(x)
            continue
        d = _direction(op, f)
        out[f] = max(x, key=abs) if d == "abs" else max(x) if d == "max" else min(x)
    return {**out, "status": "ok", "message": f"{op.aggregate} of {len(rows)} load cases"}


def optimize(optimization: str | Path | dict | Optimization, *, output: str | Path | None = None,
             budget: int | None = None, scheduler: Any = None, workers: int | None = None,
             fresh: bool = False, fmu_dir: str | Path | None = None, progress: bool | None = None,
             plots: bool = True, log=print, overwrite: bool = False, evaluate: Evaluate | None = None,
             timeout: float | None = None):
    """Run an optimization; returns its Pareto set (pandas DataFrame, one row per point).

    optimization: a file, a shipped optimization's name (examples/optimizations/), a dict in the
    file's format, or an ``Optimization``. output: its folder (default out/optimizations/<name>):
    ``evaluations.parquet`` (every evaluation, as it arrives), ``pareto.csv``, ``pareto.parquet``,
    ``pareto.png``. budget: evaluations in all (default: the file's), those recorded included:
    a rerun with the same budget runs nothing, a larger one goes on. scheduler and workers as
    ``railcart.sweep``; evaluate: an evaluator in place of Dask (``function_evaluator``); timeout:
    each candidate run's wall-clock limit in s (past it: failed, with the reason); progress as
    ``railcart.sweep`` ("json": a line per evaluation, ``railcart.cosim.watch.StudyLines``).

    The DataFrame's attrs: folder, evaluations (the whole table), ran (by this call),
    recorded_before, files, commands (the simulate line of each Pareto point), case_commands
    (with [robust]: each point's line in each load case, whose figures the table aggregates).
    """
    import numpy as np
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator
    from pymoo.core.problem import Problem
    from pymoo.problems.static import StaticProblem

    op = _load(optimization)
    budget = op.budget if budget is None else int(budget)
    if not 1 <= budget <= MAX_BUDGET:
        raise OptimizationError(f"budget {budget}: must be an integer in [1, {MAX_BUDGET}]")
    if output is None:
        from railcart import paths

        folder = scn.output_file(paths.output_dir() / "optimizations", op.name, "")
    else:
        folder = Path(output)
    _check_outputs(op, folder, plots, overwrite)
    from . import sweep as sw
    from .store import Store

    if isinstance(scheduler, str):
        sw.reach(scheduler)
    store = Store(folder, op, fresh=fresh, log=log, schema=_schema(op), data_name="evaluations.parquet",
                  meta_name="optimization.json",
                  doc={"name": op.name, "fingerprint": op.fingerprint(), "kind": op.kind,
                       "optimization_file": str(op.path) if op.path else None,
                       "base_scenario": str(op.base.path), "runs": budget, "variables": op.param_names,
                       "objectives": op.objectives, "population": op.population, "seed": op.seed})
    names = op.param_names
    cache = {}
    recorded = store.read()
    for row in recorded.to_dict("records"):
        cache.setdefault(_key(row, names), row)
    before = len(recorded)
    next_id = int(recorded["run"].max()) + 1 if before else 0
    log(f"optimization {op.name}: NSGA-II over {', '.join(names)}, "
        f"{' and '.join(f'{s} {f}' for f, s in op.objectives)}"
        + (f", subject to {'; '.join(c.describe() for c in op.constraints)}" if op.constraints else "")
        + f"; {budget} evaluations, {op.population} per generation, seed {op.seed}; "
        + (f"{before} recorded in {store.data}" if before else f"writing into {folder}"))

    n_g = max(1, sum(len(c.violations(0.0)) for c in op.constraints))
    problem = Problem(n_var=len(names), n_obj=len(op.objectives), n_ieq_constr=n_g,
                      xl=np.array([v.lo for v in op.variables]), xu=np.array([v.hi for v in op.variables]))
    algorithm = NSGA2(pop_size=op.population, eliminate_duplicates=True, **_repair(op))
    algorithm.setup(problem, seed=op.seed, termination=("n_eval", 10 * MAX_BUDGET))
    maker = _maker(op)
    cases = op.load_cases or [{}]
    bar = _bar(progress, op, budget)
    used = ran = 0
    started = time.perf_counter()
    try:
        with _evaluator(evaluate, scheduler, workers, fmu_dir, op, log, timeout) as ev:
            generation = 0
            while used < budget:
                pop = algorithm.ask()
                X = pop.get("X")[: budget - used]
                pop = pop[: len(X)]
                rows: list[dict | None] = []
                todo = []
                for x in X:
                    values = {n: float(v) for n, v in zip(names, x)}
                    hit = cache.get(_key(values, names))
                    rows.append(hit)
                    if hit is None:
                        base_row = {"run": next_id, "generation": generation, **values,
                                    **dict.fromkeys(FIGURES, math.nan)}
                        scenarios, why = _scenarios(op, maker, cases, next_id, values)
                        if why is not None:
                            row = {**base_row, "status": "invalid", "message": why, "wall_time": 0.0}
                            store.add(row)
                            cache[_key(values, names)] = rows[-1] = row
                            ran += 1
                        else:
                            todo.append((next_id, values, scenarios, base_row, len(rows) - 1))
                        next_id += 1
                if bar is not None:
                    bar.update(len(X) - len(todo))
                by_id = {t[0]: t for t in todo}
                n_c = len(cases)
                # every candidate's run in every load case (one run each without [robust])
                batch = [(t[0] * n_c + k, {**scenario_values(op, t[1]), **case}, sc) for t in todo
                         for k, (case, sc) in enumerate(zip(cases, t[2]))]
                parts: dict[int, dict[int, dict]] = {}
                for j, result in ev(batch) if batch else ():
                    i, k = divmod(j, n_c)
                    parts.setdefault(i, {})[k] = result
                    if len(parts[i]) < n_c:
                        continue
                    t = by_id[i]
                    group = parts.pop(i)
                    result = aggregate(op, [group[k] for k in range(n_c)]) if op.load_cases else group[0]
                    row = {**t[3], **result, "run": i, "generation": generation}
                    store.add(row)
                    cache[_key(t[1], names)] = rows[t[4]] = row
                    ran += 1
                    if bar is not None:
                        bar.run = i, row.get("status", "ok"), None  # (for JSON lines: which run finished)
                        bar.update(1)
                if any(r is None for r in rows):
                    raise StudyError("an evaluation did not come back; the recorded ones stay: run the same "
                                     "command again")
                FG = [_fg(op, r) for r in rows]
                static = StaticProblem(problem, F=np.array([f for f, _ in FG]),
                                       G=np.array([g for _, g in FG]))
                Evaluator().eval(static, pop)
                algorithm.tell(infills=pop)
                used += len(X)
                generation += 1
    except KeyboardInterrupt:
        store.flush()
        if bar is not None:
            bar.close()
        log(f"\n  interrupted: {len(store.done)} evaluations recorded in {store.data}; the same command "
            "resumes")
        raise
    finally:
        store.flush()
    if bar is not None:
        bar.close()
    store.compact()
    df = store.read()
    front = pareto(op, df)
    files = write_pareto(op, front, folder)
    if plots:
        try:
            files.append(plot_front(op, df, front, folder / "pareto.png"))
        except OutputError:
            raise
        except Exception as exc:  # noqa: BLE001 - the results are safe
            log(f"  warning: the plot of the front was not written: {exc}")
    wall = time.perf_counter() - started
    n_feas = int(feasible(op, df).sum())
    log(f"  {len(df)} evaluations recorded ({ran} by this call, in {wall:.1f} s), {n_feas} feasible; "
        f"Pareto set: {len(front)} point(s)")
    commands = [simulate_line(op, row) for _, row in front.iterrows()]
    case_commands = [[simulate_line(op, row, case) for case in op.load_cases] for _, row in front.iterrows()]
    if op.load_cases:
        log(f"  figures: the {op.aggregate} over {len(op.load_cases)} load cases (" + "; ".join(
            case_label(c) for c in op.load_cases) + "): each case's run is the line below with its --set "
            + " ".join(f"{p.name}=..." for p in op.case_params))
    for k, ((_, row), cmd) in enumerate(zip(front.iterrows(), commands)):
        figs = ", ".join(f"{f} {row[f]:.4g}" for f in op.figures)
        log(f"  [{k}] {figs}\n      {cmd}")
    log("  files: " + ", ".join(str(f) for f in [store.data, *files]))
    front.attrs.update(folder=str(folder), evaluations=df, ran=ran, recorded_before=before,
                       files=[str(f) for f in files], commands=commands, case_commands=case_commands)
    return front


def _scenarios(op: Optimization, maker, cases: list[dict], number: int, values: dict):
    """A candidate's scenario in each load case, or the problem of the first that makes none."""
    out = []
    for case in cases:
        r = maker.make(number, {**scenario_values(op, values), **case}, None, explicit=False)
        if r.scenario is None:
            return None, (f"in the case {case_label(case)}: " if case else "") + r.problem
        out.append(r.scenario)
    return out, None


def _repair(op: Optimization) -> dict:
    """NSGA-II's repair for choice variables: their x rounded to the nearest index (pymoo's
    usual handling of integers under real-valued sampling, crossover and mutation)."""
    cols = [k for k, v in enumerate(op.variables) if v.choices is not None]
    if not cols:
        return {}
    import numpy as np
    from pymoo.core.repair import Repair

    class RoundChoices(Repair):
        def _do(self, problem, X, **kwargs):
            X = np.array(X, dtype=float)
            X[:, cols] = np.clip(np.round(X[:, cols]), problem.xl[cols], problem.xu[cols])
            return X

    return {"repair": RoundChoices()}


def _load(x) -> Optimization:
    if isinstance(x, Optimization):
        return x
    if isinstance(x, dict):
        return parse(x, Path(f"<optimization {x.get('name', 'dict')}>"))
    return load(x)


def _check_outputs(op: Optimization, folder: Path, plots: bool, overwrite: bool) -> None:
    inputs = [("the optimization being run", op.path), ("its base scenario", op.base.path)]
    check_folder(folder, "output folder", inputs)
    check_folder(folder / "evaluations.parquet", "", inputs)
    kinds = {folder / "optimization.json": ("json",), folder / "pareto.csv": ("csv",),
             folder / "pareto.parquet": ("parquet",)}
    if plots:
        kinds[folder / "pareto.png"] = IMAGES
    check_outputs(list(kinds), inputs, overwrite, kinds)


class _evaluator:
    """The evaluator of a call: the one given, else Dask's, whose cluster starts (and the FMUs are
    built if missing) only when a candidate is not recorded yet (a finished optimization's rerun
    starts none)."""

    def __init__(self, evaluate, scheduler, workers, fmu_dir, op, log, timeout=None):
        self.given, self.scheduler, self.workers, self.fmu_dir, self.op, self.log = \
            evaluate, scheduler, workers, fmu_dir, op, log
        self.timeout = timeout
        self._cm = self._dask = None

    def __enter__(self):
        return self.given if self.given is not None else self

    def __call__(self, batch):
        if self._dask is None:
            from railcart.cosim.fmus import ensure

            from . import sweep as sw
            from . import worker

            paths = ensure(Path(self.fmu_dir) if self.fmu_dir else None, log=self.log, stale_ok=True)
            sha, data = worker.payload(paths)
            self._cm = sw._client(self.scheduler, self.workers, self.log)
            self._dask = DaskEvaluator(self._cm.__enter__(), sha, data, self.op.name, self.timeout)
        return self._dask(batch)

    def __exit__(self, *exc):
        if self._cm is not None:
            return self._cm.__exit__(*exc)
        return False


def _bar(progress, op: Optimization, budget: int):
    """A tqdm bar of the evaluations (progress None: on a terminal; True or "bar": always), JSON lines
    ("json": ``railcart.cosim.watch.StudyLines`` on stderr) or None (False, "none")."""
    if progress is False or progress == "none":
        return None
    if progress == "json":
        from railcart.cosim.watch import StudyLines

        return StudyLines("optimize", op.name, budget)
    from tqdm import tqdm

    return tqdm(total=budget, desc=op.name, unit="eval", disable=None if progress is None else False,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n}/{total} evaluations "
                           "[{elapsed}<{remaining}]")


# ---- the Pareto set on disk -------------------------------------------------------------------
def _columns(op: Optimization) -> list[str]:
    return ["run", "generation", *op.param_names, *op.figures]


def units(op: Optimization) -> dict[str, str]:
    out = {"run": "", "generation": ""}
    out.update({v.name: v.unit for v in op.variables})
    out.update({f: FIGURES[f][0] for f in op.figures})
    return out


def write_pareto(op: Optimization, front, folder: Path) -> list[Path]:
    """pareto.csv (a header of 'name [unit]', first column evaluation) and pareto.parquet (the
    unit in each field's metadata), each whole or not at all (railcart.files)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from railcart import files

    cols = _columns(op)
    u = units(op)
    table = front[cols] if len(front) else front.reindex(columns=cols)
    head = ["evaluation" if c == "run" else (f"{c} [{u[c]}]" if u[c] not in ("", "1") else c) for c in cols]
    choice = {v.name: v for v in op.variables if v.choices is not None}

    def cell(c, x):
        if c in ("run", "generation"):
            return str(int(x))
        return _text(choice[c].value(float(x))) if c in choice else repr(float(x))

    lines = [",".join(head)]
    for _, row in table.iterrows():
        lines.append(",".join(cell(c, row[c]) for c in cols))
    csv = files.write_text(folder / "pareto.csv", "\n".join(lines) + "\n")

    def arrow_type(c):
        if c in ("run", "generation"):
            return pa.int64()
        return pa.string() if c in choice else pa.float64()

    fields = [pa.field("evaluation" if c == "run" else c, arrow_type(c), metadata={"unit": u[c]})
              for c in cols]
    schema = pa.schema(fields, metadata={"railcart.optimization": op.name,
                                         "units": json.dumps({("evaluation" if c == "run" else c): u[c]
                                                              for c in cols})})
    def value(f, c, x):
        if pa.types.is_integer(f.type):
            return int(x)
        return _text(choice[c].value(float(x))) if c in choice else float(x)

    data = {f.name: [value(f, c, x) for x in table[c]] for f, c in zip(fields, cols)}
    path = folder / "pareto.parquet"
    with files.replacing(path) as tmp:
        pq.write_table(pa.table(data, schema=schema), tmp)
    return [csv, path]


def plot_front(op: Optimization, df, front, path: Path) -> Path:
    """The objectives of every evaluation (feasible, infeasible) and the Pareto front; with three
    or more objectives, the first two, the third as the colour of the Pareto points; an axis over
    more than two decades is logarithmic."""
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from railcart import files

    (fx, sx), (fy, sy) = op.objectives[0], op.objectives[min(1, len(op.objectives) - 1)]
    mask = feasible(op, df)
    ran = (df["status"] == "ok").to_numpy()

    def axis(frame, f, sense):  # a magnitude minimized is shown as the magnitude
        x = frame[f].to_numpy(float)
        return np.abs(x) if sense == "min_abs" else x

    def label(f, sense):
        unit = FIGURES[f][0]
        return (f"|{f}|" if sense == "min_abs" else f) + f" ({sense})" + \
            (f" [{unit}]" if unit not in ("", "1") else "")

    fig, ax = plt.subplots(figsize=(7, 5), dpi=110)
    bad, good = df[ran & ~mask], df[mask]
    ax.scatter(axis(bad, fx, sx), axis(bad, fy, sy), s=14, c="0.7", marker="x",
               label="infeasible (" + "; ".join(c.describe() for c in op.constraints) + " not met)"
               if op.constraints else "infeasible")
    ax.scatter(axis(good, fx, sx), axis(good, fy, sy), s=14, c="tab:blue", alpha=0.6, label="feasible")
    if len(front) and len(op.objectives) >= 3:  # the third objective as the colour of the points
        fz, sz = op.objectives[2]
        pts = ax.scatter(axis(front, fx, sx), axis(front, fy, sy), c=axis(front, fz, sz), cmap="viridis",
                         s=34, edgecolors="tab:red", linewidths=0.8, zorder=3,
                         label=f"Pareto set ({len(front)})")
        fig.colorbar(pts, ax=ax).set_label(label(fz, sz))
    elif len(front):
        f = front.iloc[np.argsort(axis(front, fx, sx))]
        ax.plot(axis(f, fx, sx), axis(f, fy, sy), "o-", c="tab:red", ms=6, label=f"Pareto set ({len(front)})")
    for f, sense, scale in ((fx, sx, ax.set_xscale), (fy, sy, ax.set_yscale)):
        x = axis(df[ran], f, sense)
        x = x[np.isfinite(x)]
        if x.size and x.min() > 0 and x.max() > 100 * x.min():  # over more than two decades
            scale("log")
    ax.set_xlabel(label(fx, sx))
    ax.set_ylabel(label(fy, sy))
    import textwrap

    ax.set_title("\n".join(textwrap.wrap(f"{op.name}: {len(df)} evaluations"
                                         + (f" ({len(op.load_cases)} load cases each, {op.aggregate})"
                                            if op.load_cases else "")
                                         + f", NSGA-II over {', '.join(op.param_names)}", 90)), fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with files.replacing(path) as tmp:
        fig.savefig(tmp)
    plt.close(fig)
    return path
