"""Design optimization (railcart optimize): the optimization files, a test problem with a known
Pareto front through the same evaluation path (a function in place of the FMUs), resuming an
interrupted optimization, the shipped optimization's Pareto points rerun by `railcart simulate`."""

from __future__ import annotations

import json
import math
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from railcart.cosim.results.report import FIGURES
from railcart.cosim.scenarios.scenario import ScenarioError
from railcart.study import optimization
from railcart.study import optimize as opt
from railcart.study.optimization import OptimizationError
from railcart.study.optimize import function_evaluator

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "examples" / "optimizations").glob("*.toml"))
QUIET = {"progress": False, "log": lambda *a: None}

#: ZDT1 (Zitzler, Deb, Thiele 2000) in three variables on [0, 1]: f1 = x1, g = 1 + 9 mean(x2, x3),
#: f2 = g (1 - sqrt(f1 / g)); the Pareto front is f2 = 1 - sqrt(f1), f1 in [0, 1] (x2 = x3 = 0).
#: The variables are cart parameters whose range holds [0, 1], so every candidate is made into a
#: scenario and recorded as a run would be; the figures come from the function.
ZDT1 = """
name = "zdt1"
scenario = "full_cycle"
[variables]
cart.c1 = {min = 0.0, max = 1.0}
cart.c2 = {min = 0.0, max = 1.0}
cart.b1 = {min = 0.0, max = 1.0}
[objectives]
peak_coupling = "min"
residual_swing = "min"
[optimizer]
population = 40
seed = 3
budget = 1600
"""


def zdt1(values: dict) -> dict:
    x = [values["cart.c1"], values["cart.c2"], values["cart.b1"]]
    g = 1 + 9 * sum(x[1:]) / (len(x) - 1)
    return {"peak_coupling": x[0], "residual_swing": g * (1 - math.sqrt(x[0] / g))}


def test_the_shipped_optimizations_parse():
    assert {p.stem for p in SHIPPED} >= {"soft_start_coupling"}
    for path in SHIPPED:
        op = optimization.load(path)
        assert op.name == path.stem and op.description and op.variables and op.objectives


def test_nsga2_recovers_the_front_of_zdt1(tmp_path):
    op = optimization.loads(ZDT1, "zdt1.toml")
    front = opt.optimize(op, output=tmp_path / "zdt1", evaluate=function_evaluator(zdt1), **QUIET)
    df = front.attrs["evaluations"]
    assert len(df) == 1600 and sorted(df["run"]) == list(range(1600))
    f1, f2 = front["peak_coupling"].to_numpy(), front["residual_swing"].to_numpy()
    gap = f2 - (1 - np.sqrt(f1))
    assert gap.min() > -1e-9  # nothing beyond the true front
    assert gap.max() < 0.02  # every Pareto point within 0.02 of it
    assert len(front) >= 40 and f1.min() < 0.01 and f1.max() > 0.99  # and spread over all of it
    # the files: the table with units (CSV and Parquet), the plot
    import pandas as pd
    import pyarrow.parquet as pq

    csv = pd.read_csv(tmp_path / "zdt1" / "pareto.csv")
    assert list(csv.columns[:5]) == ["evaluation", "generation", "cart.c1 [N.m/rad]", "cart.c2 [N.m/rad]",
                                     "cart.b1 [N.m.s/rad]"]
    assert list(csv.columns[5:]) == ["peak_coupling [N.m]", "residual_swing [deg]"]
    assert len(csv) == len(front) and np.allclose(csv["peak_coupling [N.m]"], f1, rtol=0, atol=0)
    t = pq.read_table(tmp_path / "zdt1" / "pareto.parquet")
    assert t.schema.field("residual_swing").metadata[b"unit"] == b"deg"
    assert json.loads(t.schema.metadata[b"units"])["cart.c1"] == "N.m/rad"
    assert (tmp_path / "zdt1" / "pareto.png").read_bytes()[:4] == b"\x89PNG"
    assert all(c.startswith("railcart simulate full_cycle --set cart.c1=") for c in front.attrs["commands"])
    # the same call again evaluates nothing and gives the same front
    again = opt.optimize(op, output=tmp_path / "zdt1", evaluate=function_evaluator(zdt1), **QUIET)
    assert again.attrs["ran"] == 0 and again.equals(front)


def test_an_interrupted_optimization_resumes_and_loses_no_evaluation(tmp_path):
    """Ctrl-C in the middle of a generation: the evaluations recorded stay, the rerun repeats none
    of them and ends where an uninterrupted optimization ends (NSGA-II replays its generations)."""
    op = optimization.loads(ZDT1.replace("budget = 1600", "budget = 200"), "zdt1.toml")
    whole = opt.optimize(op, output=tmp_path / "whole", evaluate=function_evaluator(zdt1), **QUIET)
    calls = []

    def interrupted(values):
        if len(calls) == 130:  # in the fourth generation of 40
            raise KeyboardInterrupt
        calls.append(values)
        return zdt1(values)

    with pytest.raises(KeyboardInterrupt):
        opt.optimize(op, output=tmp_path / "cut", evaluate=function_evaluator(interrupted), **QUIET)
    import pandas as pd

    before = pd.read_parquet(tmp_path / "cut" / "evaluations.parquet")
    assert len(before) == 130 and before["run"].is_unique
    counted = []

    def counting(values):
        counted.append(values)
        return zdt1(values)

    front = opt.optimize(op, output=tmp_path / "cut", evaluate=function_evaluator(counting), **QUIET)
    df = front.attrs["evaluations"]
    assert front.attrs["recorded_before"] == 130 and front.attrs["ran"] == len(counted) == 70
    assert sorted(df["run"]) == list(range(200))
    kept = df.set_index("run").loc[before["run"]]
    assert list(kept["wall_time"]) == list(before["wall_time"])  # not run again
    cols = ["run", "generation", *op.param_names, "peak_coupling", "residual_swing"]
    assert df[cols].equals(whole.attrs["evaluations"][cols])  # as if never interrupted
    assert front[cols].equals(whole[cols])


def test_the_simulate_line_makes_the_candidates_scenario():
    """The printed `railcart simulate` line (the base scenario, the [base] changes and the values
    as --set items, also a schedule entry's) gives the scenario the candidate ran, key for key."""
    from railcart.cosim.scenarios import settings
    from railcart.cosim.scenarios.scenario import load, to_data

    op = optimization.loads("""
scenario = "full_cycle"
[base.simulation]
stop_time = 30.0
[base.cart]
m2 = 12000.0
[base.motors.travel]
preset = "travel_linear_soft"
n_0 = 1450.0
[variables]
motors.travel.M_start = {min = 16.0, max = 40.0}
cart.c1 = {min = 2e6, max = 3e7}
"schedule.travel stop.travel_brake" = {min = 1500.0, max = 5000.0}
"initial.dq[4]" = {min = 0.0, max = 0.2}
[objectives]
peak_coupling = "min_abs"
stop_distance = "min"
""", "o.toml")
    values = {"motors.travel.M_start": 23.456789012345678, "cart.c1": 12345678.9,
              "schedule.travel stop.travel_brake": 2718.2818284590453, "initial.dq[4]": 0.1}
    line = opt.simulate_line(op, values)
    argv = shlex.split(line)
    assert argv[:3] == ["railcart", "simulate", "full_cycle"] and "--set" in argv
    items = [argv[k + 1] for k, a in enumerate(argv) if a == "--set"]
    assert "schedule.travel stop.travel_brake=2718.2818284590453" in items
    rerun = settings.apply(load(argv[2]), items)
    ran = opt.scenario_of(op, values)

    def data(sc):
        d = to_data(sc)
        d.pop("name")
        d["simulation"].pop("outputs", None)  # the study records only the figures' columns
        return d

    assert data(rerun) == data(ran)
    assert ran.stop_time == 30.0 and ran.cart["m2"] == 12000.0


BAD = [
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 1e6, max = 2e7}\n',
     ["[objectives] is missing"]),
    ('scenario = "full_cycle"\n[variables]\ncart.cc1 = {min = 1e6, max = 2e7}\n[objectives]\n'
     'peak_coupling = "min"\n',
     ["variables.cart.cc1 = {'min': 1000000.0, 'max': 20000000.0}", "unknown cart"]),
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 1e6, max = 2e7}\n[objectives]\n'
     'peak_torque = "min"\n', ["objectives.peak_torque = 'min'", "unknown figure", "peak_coupling"]),
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 1e6, max = 2e7}\n[objectives]\n'
     'peak_coupling = "minimize"\n', ["objectives.peak_coupling = 'minimize'", "min_abs"]),
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = -1.0, max = 2e7}\n[objectives]\n'
     'peak_coupling = "min"\n', ["variables.cart.c1.min = -1.0", "c1"]),
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 3e7, max = 2e7}\n[objectives]\n'
     'peak_coupling = "min"\n', ["variables.cart.c1.max = 20000000.0", "> min"]),
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 1e6}\n[objectives]\npeak_coupling = "min"\n',
     ["variables.cart.c1 = {'min': 1000000.0}", "min and max"]),
    ('scenario = "full_cycle"\n[variables]\nmotors.travel.preset = {min = 1.0, max = 2.0}\n[objectives]\n'
     'peak_coupling = "min"\n', ["variables.motors.travel.preset", "only numeric"]),
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 1e6, max = 2e7}\n[objectives]\n'
     'peak_coupling = "min"\n[constraints]\nt_stop = {below = 20.0}\n',
     ["constraints.t_stop.below = 20.0", "unknown key"]),
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 1e6, max = 2e7}\n[objectives]\n'
     'peak_coupling = "min"\n[optimizer]\npopulation = 2\n', ["optimizer.population = 2", "[4, 10000]"]),
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 1e6, max = 2e7}\n[objectives]\n'
     'peak_coupling = "min"\n[optimizer]\nalgorithm = "cmaes"\n', ["optimizer.algorithm = 'cmaes'", "nsga2"]),
    ('scenario = "full_cycle"\n[[base.schedule]]\nat = 0.0\ntravel = "forward"\n[variables]\n'
     'cart.c1 = {min = 1e6, max = 2e7}\n[objectives]\npeak_coupling = "min"\n',
     ["base.schedule", "railcart simulate --set"]),
    ('scenario = "full_cycl"\n[variables]\ncart.c1 = {min = 1e6, max = 2e7}\n[objectives]\n'
     'peak_coupling = "min"\n', ["scenario = 'full_cycl'", "no such scenario"]),
    ('scenario = "full_cycle"\nbudget = 10\n', ["budget = 10", "unknown key", "optimizer"]),
    ('scenario = "full_cycle"\n[variables]\nmotors.travel.preset = {choices = ["travel_kloss"]}\n'
     '[objectives]\npeak_coupling = "min"\n', ["variables.motors.travel.preset.choices = ['travel_kloss']",
                                              "two or more distinct"]),
    ('scenario = "full_cycle"\n[variables]\nmotors.travel.preset = {choices = ["travel_kloss", "fast"]}\n'
     '[objectives]\npeak_coupling = "min"\n', ["variables.motors.travel.preset.choices[1] = 'fast'"]),
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 1e6, max = 2e7}\n[objectives]\n'
     'peak_coupling = "min"\n[robust]\ncases = {cart.c1 = [1e6, 2e6]}\n',
     ["robust.cases.cart.c1 = [1000000.0, 2000000.0]", "is a variable"]),
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 1e6, max = 2e7}\n[objectives]\n'
     'peak_coupling = "min"\n[robust]\ncases = {cart.m2 = [2000.0, -1.0]}\n',
     ["robust.cases.cart.m2[1] = -1.0", "m2"]),
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 1e6, max = 2e7}\n[objectives]\n'
     'peak_coupling = "min"\n[robust]\ncases = {cart.m2 = [2000.0]}\naggregate = "median"\n',
     ["robust.aggregate = 'median'", '"worst"']),
    ('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 1e6, max = 2e7}\n[objectives]\n'
     'peak_coupling = "min"\n[robust]\nm2 = [2000.0]\n', ["robust.m2", "unknown key"]),
]


#: a robust problem with a known answer: minimize over x = cart.c1 the figure (x - c)^2 in the
#: load cases c = cart.c2 in {0.2, 0.6, 0.8}: the worst case max((x - 0.2)^2, (x - 0.8)^2) is
#: least at x = 0.5 (0.09); the mean is least at x = mean(c) = 0.5333 (the variance of c, 0.0622).
ROBUST = """
name = "robust"
scenario = "full_cycle"
[variables]
cart.c1 = {min = 0.0, max = 1.0}
[objectives]
peak_coupling = "min"
[robust]
cases = {cart.c2 = [0.2, 0.6, 0.8]}
aggregate = "AGGREGATE"
[optimizer]
population = 16
seed = 4
budget = 320
"""


def parabola(values: dict) -> dict:
    x, c = values["cart.c1"], values["cart.c2"]
    return {"peak_coupling": (x - c) ** 2, "v_max": x + c - 0.6}


@pytest.mark.parametrize("aggregate, x_best, f_best", [("worst", 0.5, 0.09),
                                                       ("mean", 1.6 / 3, np.var([0.2, 0.6, 0.8]))])
def test_a_robust_optimization_minimizes_the_worst_case_or_the_mean(tmp_path, aggregate, x_best, f_best):
    op = optimization.loads(ROBUST.replace("AGGREGATE", aggregate), "robust.toml")
    assert op.load_cases == [{"cart.c2": 0.2}, {"cart.c2": 0.6}, {"cart.c2": 0.8}]
    calls = []

    def counted(values):
        calls.append(values)
        return parabola(values)

    front = opt.optimize(op, output=tmp_path / aggregate, evaluate=function_evaluator(counted), **QUIET)
    df = front.attrs["evaluations"]
    assert len(df) == 320 and len(calls) == 3 * 320  # one row per candidate, a run per case
    assert {c["cart.c2"] for c in calls} == {0.2, 0.6, 0.8}
    assert len(front) == 1
    assert front["cart.c1"].iloc[0] == pytest.approx(x_best, abs=0.01)
    assert front["peak_coupling"].iloc[0] == pytest.approx(f_best, rel=0.01)
    # every recorded figure is the aggregate of the function over the cases
    for _, row in df.sample(20, random_state=1).iterrows():
        f = [parabola({"cart.c1": row["cart.c1"], "cart.c2": c})["peak_coupling"] for c in (0.2, 0.6, 0.8)]
        expected = max(f) if aggregate == "worst" else np.mean(f)
        assert row["peak_coupling"] == pytest.approx(expected, rel=1e-12)
        assert math.isnan(row["v_max"])  # a figure the optimization does not use is not aggregated
    # each Pareto point's run in each case
    lines = front.attrs["case_commands"][0]
    assert [shlex.split(x)[-1] for x in lines] == ["cart.c2=0.2", "cart.c2=0.6", "cart.c2=0.8"]
    assert lines[0].startswith(front.attrs["commands"][0] + " --set cart.c2=0.2")


def test_a_robust_constraint_holds_in_every_case(tmp_path):
    """v_max = x + c - 0.6 <= 0.5 in the worst case c = 0.8: x <= 0.3, where the worst (x - c)^2
    is (0.3 - 0.8)^2 = 0.25 (unconstrained: 0.09 at x = 0.5)."""
    text = ROBUST.replace("AGGREGATE", "worst").replace("[robust]",
                                                        "[constraints]\nv_max = {max = 0.5}\n[robust]")
    front = opt.optimize(optimization.loads(text, "robust.toml"), output=tmp_path / "c",
                         evaluate=function_evaluator(parabola), **QUIET)
    assert front["cart.c1"].iloc[0] == pytest.approx(0.3, abs=0.01) and front["cart.c1"].iloc[0] <= 0.3
    assert front["v_max"].iloc[0] == pytest.approx(0.5, abs=0.01)
    assert front["peak_coupling"].iloc[0] == pytest.approx(0.25, rel=0.03)


def test_a_choice_variable_is_searched_by_its_index_and_written_as_its_value(tmp_path):
    import pandas as pd
    import pyarrow.parquet as pq

    op = optimization.loads("""
scenario = "full_cycle"
[variables]
cart.c1 = {min = 0.0, max = 1.0}
motors.travel.preset = {choices = ["travel_kloss", "travel_linear", "travel_linear_soft"]}
[objectives]
peak_coupling = "min"
[optimizer]
population = 12
seed = 5
budget = 120
""", "choice.toml")
    penalty = {"travel_kloss": 1.0, "travel_linear": 0.0, "travel_linear_soft": 0.5}
    seen = []

    def fn(values):
        seen.append(values["motors.travel.preset"])
        return {"peak_coupling": (values["cart.c1"] - 0.3) ** 2 + penalty[values["motors.travel.preset"]]}

    front = opt.optimize(op, output=tmp_path / "ch", evaluate=function_evaluator(fn), **QUIET)
    assert set(seen) == set(penalty)  # every choice tried, by its value
    assert set(front.attrs["evaluations"]["motors.travel.preset"]) <= {0.0, 1.0, 2.0}  # the index
    assert front["motors.travel.preset"].iloc[0] == 1.0
    assert front["cart.c1"].iloc[0] == pytest.approx(0.3, abs=0.02)
    assert "--set motors.travel.preset=travel_linear --set" not in front.attrs["commands"][0]
    assert "--set motors.travel.preset=travel_linear" in front.attrs["commands"][0]
    assert pd.read_csv(tmp_path / "ch" / "pareto.csv")["motors.travel.preset"].iloc[0] == "travel_linear"
    assert pq.read_table(tmp_path / "ch" / "pareto.parquet").column("motors.travel.preset")[0].as_py() == \
        "travel_linear"
    sc = opt.scenario_of(op, {"cart.c1": 0.3, "motors.travel.preset": 1.0})
    assert sc.travel.preset == "travel_linear"


@pytest.mark.parametrize("text,fragments", BAD, ids=[b[1][0][:40] for b in BAD])
def test_bad_optimization_files_name_file_key_and_value(tmp_path, text, fragments):
    path = tmp_path / "bad_optimization.toml"
    path.write_text(text)
    with pytest.raises(OptimizationError) as info:
        optimization.load(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}"), msg
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"
    assert isinstance(info.value, ScenarioError)  # the CLI reports both alike


def test_cli_refuses_a_bad_optimization_file_before_any_run(tmp_path, capsys):
    from railcart.cli import main

    path = tmp_path / "typo.toml"
    path.write_text('scenario = "full_cycle"\n[variables]\ncart.c1 = {min = 1e6, max = 2e7}\n[objectives]\n'
                    'peak_coupling = "min"\n[constraints]\nt_stopp = {max = 20.0}\n')
    assert main(["optimize", str(path), "-o", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("railcart optimize: error: ") and str(path) in err
    assert "constraints.t_stopp = {'max': 20.0}" in err and "did you mean t_stop" in err
    assert not (tmp_path / "out").exists()


# ---- on Dask, through the FMUs ------------------------------------------------------------------
@pytest.mark.slow
def test_the_shipped_optimizations_pareto_points_rerun_by_simulate_give_the_table(fmu_dir, tmp_path):
    """The first generation of soft_start_coupling on the two workers of a scheduler given by its
    address (as --scheduler); each Pareto point's printed
    `railcart simulate` line, run, gives the figures of pareto.csv to the last bit."""
    import dataclasses

    import pandas as pd
    from distributed import LocalCluster

    from railcart.cli import main
    from railcart.cosim.results.report import Summary

    op = optimization.load("soft_start_coupling")
    lines = []
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:  # --scheduler
        front = opt.optimize("soft_start_coupling", output=tmp_path / "opt", budget=op.population,
                             scheduler=cluster.scheduler_address, fmu_dir=fmu_dir, progress=False,
                             log=lines.append)
    assert front.attrs["evaluations"]["worker"].nunique() == 2  # both workers ran candidates
    assert len(front) >= 1 and set(front.attrs["evaluations"]["status"]) == {"ok"}
    table = pd.read_csv(tmp_path / "opt" / "pareto.csv")  # repr of each float: read back exactly
    runs = front.attrs["evaluations"].set_index("run")
    fields = {f.name for f in dataclasses.fields(Summary)}
    printed = "\n".join(lines)
    for k, cmd in enumerate(front.attrs["commands"][:3]):
        assert cmd in printed
        argv = shlex.split(cmd)
        assert argv[:3] == ["railcart", "simulate", "full_cycle"]
        summary = tmp_path / f"point{k}.json"
        assert main([*argv[1:], "--fmu-dir", str(fmu_dir), "-o", str(tmp_path / f"point{k}.parquet"),
                     "--summary", str(summary)]) == 0
        given = json.loads(summary.read_text())["summary"]
        figures = Summary(**{k: v for k, v in given.items() if k in fields}).figures()
        row = table.iloc[k]
        for f in op.figures:  # the table's, to the last bit
            unit = FIGURES[f][0]
            assert figures[f] == row[f"{f} [{unit}]"], (cmd, f)
        recorded = runs.loc[int(row["evaluation"])]  # and every figure the evaluation recorded
        assert figures == pytest.approx({f: recorded[f] for f in FIGURES}, rel=0, abs=0, nan_ok=True)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "killed"])
def test_an_interrupted_or_killed_optimization_resumes_and_loses_no_evaluation(fmu_dir, tmp_path, sig):
    """`railcart optimize` stopped by Ctrl-C (SIGINT to its process group, as a terminal sends it)
    or killed with its cluster (SIGKILL) once evaluations are recorded: the rerun keeps them,
    repeats none, and records the budget in all."""
    import pandas as pd

    path = tmp_path / "killed.toml"
    path.write_text((ROOT / "examples" / "optimizations" / "soft_start_coupling.toml").read_text()
                    .replace('name = "soft_start_coupling"', 'name = "killed"')
                    .replace("population = 12", "population = 4").replace("budget = 96", "budget = 40"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-c", "import sys; from railcart.cli import main; sys.exit(main())", "optimize",
           str(path), "-o", str(out), "--workers", "1", "--fmu-dir", str(fmu_dir), "--no-plots"]
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.monotonic()
    while time.monotonic() - t0 < 180 and not list((out / "evaluations.parquet").glob("part-*.parquet")):
        time.sleep(0.05)
    os.killpg(proc.pid, sig)  # Ctrl-C, or the driver and its cluster killed at once
    text, _ = proc.communicate(timeout=120)
    if sig == signal.SIGINT:
        assert proc.returncode == 130, text
        assert "interrupted:" in text and "the same command resumes" in text and "Traceback" not in text
    before = pd.read_parquet(out / "evaluations.parquet")
    assert 0 < len(before) < 40, "killed too late"
    front = opt.optimize(path, output=out, workers=1, fmu_dir=fmu_dir, plots=False, **QUIET)
    df = front.attrs["evaluations"]
    assert front.attrs["recorded_before"] == len(before) and front.attrs["ran"] == 40 - len(before)
    assert sorted(df["run"]) == list(range(40))
    kept = df.set_index("run").loc[before["run"]]
    assert list(kept["wall_time"]) == list(before["wall_time"])


# ---- the shipped findings: each README line reruns to its checked-in Pareto row ------------------
RESULTS = ROOT / "examples" / "optimizations" / "results"


def _front_rows(op) -> list[tuple[dict, dict]]:
    """The checked-in Pareto set of a shipped optimization (results/<name>/pareto.csv, as
    `railcart optimize` wrote it): (the optimizer's values, the figures) of each point."""
    import pandas as pd

    table = pd.read_csv(RESULTS / op.name / "pareto.csv", dtype={v.name: str for v in op.variables
                                                                 if v.choices is not None})
    table.columns = [c.split(" [")[0] for c in table.columns]
    out = []
    for _, row in table.iterrows():
        values = {v.name: float(v.choices.index(row[v.name])) if v.choices is not None else float(row[v.name])
                  for v in op.variables}
        out.append((values, {f: float(row[f]) for f in op.figures}))
    return out


def _readme_lines() -> list[str]:
    text = (ROOT / "examples" / "optimizations" / "README.md").read_text()
    findings = text[text.index("## Findings"):]
    return [line.strip() for line in findings.splitlines() if line.strip().startswith("railcart simulate ")]


def test_every_shipped_optimization_has_its_front_and_a_readme_line_of_it():
    """The findings show at least one point of each shipped optimization as its simulate line,
    and each line is a point of the checked-in Pareto set (its values to the last bit)."""
    lines = _readme_lines()
    for path in SHIPPED:
        op = optimization.load(path)
        ours = {opt.simulate_line(op, values): figs for values, figs in _front_rows(op)}
        shown = [line for line in lines if line in ours]
        assert shown, f"examples/optimizations/README.md shows no Pareto point of {op.name}"
        assert (RESULTS / op.name / "pareto.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_a_shipped_optimizations_readme_point_rerun_by_simulate_gives_its_row(path, fmu_dir, tmp_path):
    """The first point of each shipped optimization that the README shows, run by its `railcart
    simulate` line (with [robust]: in every load case, then aggregated), gives the figures of
    the checked-in pareto.csv."""
    import dataclasses

    from railcart.cli import main
    from railcart.cosim.results.report import Summary

    op = optimization.load(path)
    ours = {opt.simulate_line(op, values): (values, figs) for values, figs in _front_rows(op)}
    line = next(line for line in _readme_lines() if line in ours)
    values, expected = ours[line]
    fields = {f.name for f in dataclasses.fields(Summary)}
    rows = []
    for k, case in enumerate(op.load_cases or [{}]):
        cmd = opt.simulate_line(op, values, case)
        assert cmd.startswith(line)
        summary = tmp_path / f"case{k}.json"
        result = tmp_path / f"case{k}.parquet"
        assert main([*shlex.split(cmd)[1:], "--fmu-dir", str(fmu_dir), "-o", str(result),
                     "--summary", str(summary)]) == 0
        given = json.loads(summary.read_text())["summary"]
        rows.append({"status": "ok", **Summary(**{k: v for k, v in given.items() if k in fields}).figures()})
    got = opt.aggregate(op, rows) if op.load_cases else rows[0]
    for f in op.figures:
        assert got[f] == pytest.approx(expected[f], rel=1e-9, abs=1e-12), (line, f)


def test_three_objectives_are_plotted_with_the_third_as_colour(tmp_path):
    """A front of three objectives: pareto.png is written (a plot that fails is only a warning,
    so its file is the check), and the Pareto set is the non-dominated rows of the table."""
    op = optimization.loads(ZDT1.replace('residual_swing = "min"', 'residual_swing = "min"\nt_lost = "min"')
                   .replace("budget = 1600", "budget = 80"), "three.toml")
    warnings = []

    def fn(values):
        return {**zdt1(values), "t_lost": 1e-3 + values["cart.b1"] ** 2}  # the colour

    front = opt.optimize(op, output=tmp_path / "three", evaluate=function_evaluator(fn), progress=False,
                         log=warnings.append)
    assert not [w for w in warnings if "warning" in w]
    assert (tmp_path / "three" / "pareto.png").read_bytes()[:4] == b"\x89PNG"
    F = front[["peak_coupling", "residual_swing", "t_lost"]].to_numpy()
    for f in F:  # none dominates another
        assert not np.any(np.all(F <= f, axis=1) & np.any(F < f, axis=1))
