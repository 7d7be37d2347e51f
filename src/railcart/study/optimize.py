"""Multi-objective design optimization on Dask: ``optimize(file)`` (``railcart.optimize``,
``railcart optimize NAME``; format: examples/optimizations/README.md, read by
``railcart.study.optimization``).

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

import json
import math
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from railcart.cosim.results.report import FIGURES
from railcart.cosim.scenarios import scenario as scn
from railcart.cosim.scenarios.address import set_text
from railcart.cosim.scenarios.scenario import Scenario
from railcart.cosim.scenarios.tomlfile import Reader
from railcart.files import IMAGES, OutputError, check_folder, check_outputs

from . import spec
from .optimization import FAILED, MAX_BUDGET, Optimization, OptimizationError, load, parse, to_min
from .spec import StudyError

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
    F = [to_min(s, vals[f]) for f, s in op.objectives]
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
    F = np.column_stack([to_min(s, ok[f].to_numpy(float)) for f, s in op.objectives])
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
    items = list(op.settings) + [f"{v.name}={set_text(v.value(float(row[v.name])))}" for v in op.variables]
    items += [f"{n}={set_text(x)}" for n, x in (case or {}).items()]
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
    ``railcart.sweep`` ("json": a line per evaluation, ``railcart.cosim.engine.watch.StudyLines``).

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
            from railcart.cosim.engine.fmus import ensure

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
    ("json": ``railcart.cosim.engine.watch.StudyLines`` on stderr) or None (False, "none")."""
    if progress is False or progress == "none":
        return None
    if progress == "json":
        from railcart.cosim.engine.watch import StudyLines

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
        return set_text(choice[c].value(float(x))) if c in choice else repr(float(x))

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
        return set_text(choice[c].value(float(x))) if c in choice else float(x)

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
