"""Parameter studies (railcart sweep): the master on instances it is given, the travel resistance
following the payload mass, study files, the designs, the figures against `railcart simulate`,
Dask (two workers against the local default, a killed worker, an interrupted study resumed)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from railcart.cosim.engine.fmus import Instances
from railcart.cosim.engine.master import run
from railcart.cosim.presentation import jobs
from railcart.cosim.results.report import FIGURES
from railcart.cosim.scenarios.scenario import Action, DriveSetting, Entry, ScenarioError, load, loads
from railcart.physics import parameters as par
from railcart.study import spec
from railcart.study.spec import StudyError

ROOT = Path(__file__).resolve().parents[1]
STUDIES = sorted((ROOT / "examples" / "studies").glob("*.toml"))
#: columns that differ between two runs of a study (simulate: the line names the folder's base.toml when
#: the [base] replaces the schedule)
VOLATILE = ("wall_time", "cpu_time", "worker", "simulate")

#: a small study: a grid over the payload mass (2) x a stop condition (2), full_cycle without
#: lifting, cut after the stop (every run stops: the stop figures exist)
SMALL = """
name = "small"
scenario = "full_cycle"
[base.simulation]
stop_time = 6.0
[[base.schedule]]
name = "start"
at = 0.0
travel = "forward"
hoist_brake = 100000.0
[[base.schedule]]
name = "travel stop"
when = "q[4] >= 1.0"
travel = "off"
travel_brake = 3000.0
[parameters]
cart.m2 = [5000.0, 20000.0]
schedule."travel stop".when = ["q[4] >= 1.0", "q[4] >= 1.5"]
"""


def tables_equal(a, b) -> bool:
    cols = [c for c in a.columns if c not in VOLATILE]
    a = a[cols].sort_values("run").reset_index(drop=True)
    b = b[cols].sort_values("run").reset_index(drop=True)
    return a.equals(b)


# ---- the master on instances it is given ------------------------------------------------------
def test_master_runs_on_given_instances_resets_them_and_keeps_todays_results(fmu_dir):
    sc = load("full_cycle").replace(stop_time=1.0)
    fresh = run(sc, fmu_dir=fmu_dir, progress=False)
    assert fresh.ok, fresh.message

    class NaNTorque:  # makes the cart's doStep fail at t > 0.5 s
        signals = ()

        def __call__(self, t, signals):
            return {"M1": math.nan} if t > 0.5 else None

    with Instances() as pool:
        results = [run(sc, fmu_dir=fmu_dir, progress=False, instances=pool)]
        failed = run(sc, fmu_dir=fmu_dir, progress=False, instances=pool, override=NaNTorque())
        results.append(run(sc, fmu_dir=fmu_dir, progress=False, instances=pool))
        assert failed.status == "failed" and "M1 = nan" in failed.message
        assert pool.opened == 3  # cart and two motors, loaded once for all four runs
        assert pool.resets == 9 and pool.kept() == 3
        for res in results:  # after a reset, the same run bit for bit (also after a failed one)
            assert res.ok and res.names == fresh.names
            for name in fresh.names:
                np.testing.assert_array_equal(res[name], fresh[name], err_msg=name)
        # a run with a constant torque source uses one motor: the pool hands out what it has
        torque = sc.replace(travel=DriveSetting("travel", torque=1000.0))
        assert run(torque, fmu_dir=fmu_dir, progress=False, instances=pool).ok
        assert pool.opened == 3
    assert pool.kept() == 0


def test_an_instance_that_cannot_be_reset_is_freed(fmu_dir):
    from railcart.cosim.engine.fmus import Instance

    with Instances() as pool:
        inst = pool.take(fmu_dir / "MotorCharacteristic.fmu", "travel", [])
        inst.close()  # freed already (as after a fatal error): nothing to keep
        assert pool.give(inst) is False and pool.kept() == 0
        inst = pool.take(fmu_dir / "MotorCharacteristic.fmu", "travel", [])
        assert isinstance(inst, Instance) and pool.opened == 2
        assert pool.give(inst) is True and pool.kept() == 1


# ---- the travel resistance follows the payload mass ---------------------------------------------
def test_travel_resistance_follows_the_masses_unless_given():
    assert par.travel_resistance({}) == 3100.0 == par.DEFAULTS["W"]  # bit for bit: default runs unchanged
    sc = load("paper_start_lifting")
    assert sc.cart_values()["W"] == 3100.0 and sc.fmu_parameters()["W"] == 3100.0
    heavy = sc.replace(cart={**sc.cart, "m2": 20000.0})
    W = par.W_SPECIFIC.default * 26000.0 * 9.81
    assert heavy.cart_values()["W"] == pytest.approx(W) and heavy.fmu_parameters()["W"] == pytest.approx(W)
    given = sc.replace(cart={**sc.cart, "m2": 20000.0, "W": 4000.0})
    assert given.cart_values()["W"] == 4000.0
    spec_ = loads(BASE_SCENARIO.replace("[cart]", "[cart]\nW_specific = 0.03\nm2 = 4000.0"), "w.toml")
    assert spec_.cart_values()["W"] == pytest.approx(0.03 * 10000.0 * 9.81)
    assert "W_specific" not in spec_.fmu_parameters()  # not an FMU variable
    with pytest.raises(ScenarioError, match=r"w\.toml: cart\.W_specific = 2\.0: .*range \[0, 1\]"):
        loads(BASE_SCENARIO.replace("[cart]", "[cart]\nW_specific = 2.0"), "w.toml")
    with pytest.raises(ScenarioError, match=r"w\.toml: cart\.W_specific = 1\.0, cart\.m1 = 1000000\.0, "
                                            r"cart\.m2 = 1000000\.0: .* = 1\.962e\+07 N .*\[0, 1e\+07\]"):
        loads(BASE_SCENARIO.replace("[cart]", "[cart]\nW_specific = 1.0\nm1 = 1e6\nm2 = 1e6"), "w.toml")
    with pytest.raises(ScenarioError, match="W_specific"):
        sc.replace(cart={"W_specific": 1.0, "m1": 1e6, "m2": 1e6})


BASE_SCENARIO = """
[simulation]
stop_time = 1.0
[cart]
L = 6.0
[motors.travel]
torque = 1000.0
[[schedule]]
at = 0.0
travel = "forward"
"""


def test_the_fmu_gets_the_derived_travel_resistance(fmu_dir):
    """A 20 t payload and a traction force between 3100 N and its derived W (5037.5 N): the cart,
    after the slip of the start's overshoot, stays at rest; with the old W it keeps accelerating."""
    sc = load("paper_start_lifting")
    heavy = {**sc.cart, "m2": 20000.0}
    F = 4000.0  # N at the wheels
    assert 3100.0 < F < par.travel_resistance(heavy)
    push = sc.replace(cart=heavy, travel=DriveSetting("travel", torque=F * par.DEFAULTS["r"]), hoist=None,
                      stop_time=3.0, schedule=(Entry("start", Action(travel=1, hoist_brake=1e5), at=0.0),))
    res = run(push, fmu_dir=fmu_dir, progress=False)
    assert res.ok, res.message
    assert abs(res["v_cart"][-1]) < 1e-3 and res["cart_standstill"][-1] == 1
    old = run(push.replace(cart={**heavy, "W": 3100.0}), fmu_dir=fmu_dir, progress=False)
    assert old["v_cart"][-1] > 0.1  # (F - 3100 N)/26 t over 3 s: 0.1 m/s


# ---- study files -------------------------------------------------------------------------------
def test_the_shipped_studies_parse():
    assert {p.stem for p in STUDIES} >= {"inertias", "coupling_load", "start_strategies",
                                         "driveline_sensitivity"}
    for path in STUDIES:
        st = spec.load(path)
        assert st.name == path.stem and st.description and st.runs
        assert all(r.scenario is not None for r in st.runs), path
        assert len(st.runs) <= 200  # small enough to run here in minutes
    assert spec.find("inertias") == ROOT / "examples" / "studies" / "inertias.toml"
    with pytest.raises(StudyError, match="no such study file.*inertias"):
        spec.find("no_such_study")


def test_grid_cases_and_their_scenarios():
    st = spec.loads(SMALL + """
[[cases]]
name = "soft"
motors.travel.preset = "travel_linear_soft"
motors.travel.M_start = 30.0
[[cases]]
name = "kloss"
motors.travel.preset = "travel_kloss"
""", "s.toml")
    assert st.kind == "grid" and len(st.runs) == 2 * 2 * 2 and st.cases == ["soft", "kloss"]
    r = st.runs[0]
    assert r.case == "soft" and r.values == {"motors.travel.preset": "travel_linear_soft",
                                             "motors.travel.M_start": 30.0, "cart.m2": 5000.0,
                                             "schedule.travel stop.when": "q[4] >= 1.0"}
    sc = r.scenario
    assert sc.travel.preset == "travel_linear_soft" and sc.travel.values["M_start"] == 30.0
    assert sc.cart["m2"] == 5000.0
    assert sc.cart_values()["W"] == pytest.approx(par.travel_resistance({"m2": 5e3}))
    assert str(next(e for e in sc.schedule if e.name == "travel stop").when) == "q[4] >= 1"
    assert st.runs[-1].scenario.travel.preset == "travel_kloss"
    assert st.runs[-1].scenario.travel.values["M_start"] != 30.0  # a new preset drops the other case's
    assert spec.loads(SMALL, "other_name.toml").fingerprint() == spec.loads(SMALL, "small.toml").fingerprint()
    assert spec.loads(SMALL.replace("20000.0", "15000.0"), "s.toml").fingerprint() != \
        spec.loads(SMALL, "s.toml").fingerprint()


def test_samples_are_reproducible_and_within_their_ranges():
    text = """
scenario = "full_cycle"
[design]
kind = "{kind}"
samples = {n}
seed = 7
[parameters]
cart.c1 = {{ distribution = "uniform", percent = 10 }}
cart.b1 = {{ distribution = "uniform", min = 1500.0, max = 2500.0 }}
cart.b6 = {{ distribution = "normal", percent = 5 }}
"""
    mc = spec.loads(text.format(kind="monte_carlo", n=50), "mc.toml")
    assert len(mc.runs) == 50 and mc.runs[0].values == spec.loads(text.format(kind="monte_carlo", n=50),
                                                                    "mc.toml").runs[0].values
    c1 = np.array([r.values["cart.c1"] for r in mc.runs])
    b1 = np.array([r.values["cart.b1"] for r in mc.runs])
    b6 = np.array([r.values["cart.b6"] for r in mc.runs])
    assert c1.min() >= 0.9e7 and c1.max() <= 1.1e7 and np.ptp(c1) > 0.1e7
    assert b1.min() >= 1500 and b1.max() <= 2500
    assert abs(b6.mean() - 25000) < 3 * 1250 / math.sqrt(50) and 600 < b6.std() < 2000
    sob = spec.loads(text.format(kind="sobol", n=8), "s.toml")
    assert len(sob.runs) == 8 * (3 + 2)  # Saltelli, first order and total: N (D + 2)
    assert {"cart.c1", "cart.b1", "cart.b6"} == set(sob.distributions)


def test_a_sampled_value_outside_the_range_is_an_invalid_run_not_a_bad_file():
    st = spec.loads("""
scenario = "full_cycle"
[design]
kind = "monte_carlo"
samples = 40
[parameters]
cart.b2 = { distribution = "normal", mean = 100.0, std = 100.0 }
""", "n.toml")
    bad = [r for r in st.runs if r.values["cart.b2"] < 0]
    assert bad and all(r.scenario is None and "b2" in r.problem for r in bad)
    assert all(r.scenario is not None for r in st.runs if r.values["cart.b2"] >= 0)


BAD_STUDIES = [
    ('scenario = "full_cycle"\n[parameters]\ncart.m2 = [5000.0, -1.0]\n',
     ["parameters.cart.m2[1] = -1.0", "m2", "[1, 1e+06]"]),
    ('scenario = "full_cycle"\n[parameters]\ncart.mm2 = [5000.0]\n',
     ["parameters.cart.mm2 = [5000.0]", "unknown cart parameter 'mm2'", "did you mean m2"]),
    ('scenario = "full_cycl"\n[parameters]\ncart.m2 = [5000.0]\n',
     ["scenario = 'full_cycl'", "no such scenario file"]),
    ('scenario = "full_cycle"\n[parameters]\ncart.m2 = 5000.0\n',
     ["parameters.cart.m2 = 5000.0", "non-empty list"]),
    ('scenario = "full_cycle"\n[parameters]\nmotor.travel.M_k = [1.0]\n',
     ["parameters.motor.travel.M_k", "section one of", "did you mean motors"]),
    ('scenario = "full_cycle"\n[parameters]\nmotors.travel.preset = ["travel_klos"]\n',
     ["parameters.motors.travel.preset[0] = 'travel_klos'", "unknown preset"]),
    ('scenario = "full_cycle"\n[parameters]\nschedule."travel halt".travel_brake = [1.0]\n',
     ["no schedule entry 'travel halt'", "travel stop"]),
    ('scenario = "full_cycle"\n[parameters]\nschedule."travel stop".when = ["q[9] >= 1"]\n',
     ["parameters.schedule.travel stop.when[0] = 'q[9] >= 1'", "unknown output"]),
    ('scenario = "full_cycle"\n[parameters]\ncart.L = [3.0, 11.0]\ncart.l_max = [12.0, 10.0]\n',
     ["the combination cart.L = 11.0, cart.l_max = 10.0", "l_max"]),
    ('scenario = "full_cycle"\n[design]\nkind = "monte_carlo"\n[parameters]\ncart.c1 = [1.0]\n',
     ["parameters.cart.c1 = [1.0]", "must be a distribution"]),
    ('scenario = "full_cycle"\n[design]\nkind = "sobol"\n[parameters]\n'
     'cart.c1 = { distribution = "uniform", min = 2.0, max = 1.0 }\n',
     ["parameters.cart.c1.max = 1.0", "> min"]),
    ('scenario = "full_cycle"\n[design]\nkind = "monte_carlo"\n[parameters]\n'
     'cart.c1 = { distribution = "uniform", min = -1.0, max = 1.0 }\n',
     ["parameters.cart.c1 (the range's min, -1)", "c1"]),
    ('scenario = "full_cycle"\n[design]\nkind = "montecarlo"\n',
     ["design.kind = 'montecarlo'", "monte_carlo"]),
    ('scenario = "full_cycle"\nfigures = ["peak_torque"]\n[parameters]\ncart.m2 = [1e4]\n',
     ["figures[0] = 'peak_torque'", "unknown figure"]),
    ('scenario = "full_cycle"\n[base.simulation]\nstop_time = -1.0\n[parameters]\ncart.m2 = [1e4]\n',
     ["base scenario full_cycle.toml with [base]", "simulation.stop_time = -1.0"]),
    ('scenario = "full_cycle"\n[parameters]\ncart.m2 = [1e4]\n[[cases]]\nname = "a"\ncart.m2 = 2e4\n',
     ["cases[0] ('a').cart.m2", "also a grid parameter"]),
    ('scenario = "full_cycle"\nsamples = 3\n', ["samples = 3", "unknown key"]),
]


@pytest.mark.parametrize("text,fragments", BAD_STUDIES, ids=[f[1][0][:40] for f in BAD_STUDIES])
def test_bad_study_files_name_file_key_and_value(tmp_path, text, fragments):
    path = tmp_path / "bad_study.toml"
    path.write_text(text)
    with pytest.raises(StudyError) as info:
        spec.load(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}"), msg
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"
    assert isinstance(info.value, ScenarioError)  # the CLI reports both alike


def test_cli_reports_a_bad_study_file(tmp_path, capsys):
    from railcart.cli import main

    path = tmp_path / "typo.toml"
    path.write_text('scenario = "full_cycle"\n[parameters]\ncart.mm2 = [5000.0]\n')
    assert main(["sweep", str(path), "-o", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("railcart sweep: error: ") and str(path) in err and "mm2" in err
    assert not (tmp_path / "out").exists()


def test_import_railcart_stays_light():
    code = ("import sys, railcart, railcart.study; heavy = [m for m in ('pandas', 'dask', 'distributed', "
            "'SALib', 'numpy', 'pyarrow') if m in sys.modules]; print(heavy); "
            "assert callable(railcart.sweep)")
    out = subprocess.run([sys.executable, "-c", code.replace("; assert", "\nassert")], capture_output=True,
                         text=True, env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


# ---- the figures of a run in a study are those of `railcart simulate` --------------------------
def test_a_run_in_a_study_gives_the_figures_of_simulate(fmu_dir):
    from railcart.study import worker

    st = spec.loads(SMALL, "small.toml")
    sha, data = worker.payload({m: fmu_dir / f"{m}.fmu" for m in ("RailCart", "MotorCharacteristic")})
    worker.install(sha, data)
    try:
        rows = [worker.run_one(sha, r.id, r.scenario) for r in st.runs]  # one worker, its pool reused
        stats = worker.pool_stats()[sha[:12]]
        assert stats["opened"] == 3 and stats["resets"] == 3 * len(st.runs) and stats["runs"] == len(st.runs)
    finally:
        worker.uninstall(sha)
    for r, row in zip(st.runs, rows):
        assert row["status"] == "ok", row["message"]
        job = jobs.simulate(r.scenario, output=fmu_dir.parent / f"sim_{r.id}.csv", fmu_dir=fmu_dir,
                            log=lambda *a: None)
        expected = job.summaries[r.scenario.name].figures()
        assert {f: row[f] for f in FIGURES} == pytest.approx(expected, rel=0, abs=0, nan_ok=True)
        assert math.isfinite(row["stop_distance"]) and row["stop_distance"] > 0
    assert rows[0]["dynamic_factor"] != rows[2]["dynamic_factor"]  # the mass changes the runs


def test_a_failing_run_is_recorded_not_raised(fmu_dir):
    from railcart.study import worker

    base = spec.loads(SMALL, "f.toml").runs[0].scenario
    lowering = base.replace(cart={**base.cart, "L": 11.99},  # lowered onto l_max = 12 m at once
                            schedule=(Entry("start", Action(travel=1, hoist=-1), at=0.0),))
    sha, data = worker.payload({m: fmu_dir / f"{m}.fmu" for m in ("RailCart", "MotorCharacteristic")})
    worker.install(sha, data)
    try:
        bad = worker.run_one(sha, 1, lowering)
        ok = worker.run_one(sha, 0, base)  # the instances of the failed run, reset, serve the next
    finally:
        worker.uninstall(sha)
    assert bad["status"] == "failed" and "l_max" in bad["message"], bad["message"]
    assert math.isnan(bad["peak_coupling"]) and bad["wall_time"] > 0 and bad["t_end"] < lowering.stop_time
    assert ok["status"] == "ok" and math.isfinite(ok["peak_coupling"])


@pytest.mark.slow  # a Saltelli sample
# ---- analysis and plots (no runs) --------------------------------------------------------------
def test_sobol_indices_rank_the_parameters_of_a_known_function(tmp_path):
    import pandas as pd

    from railcart.study import analysis, plots

    st = spec.loads("""
scenario = "full_cycle"
figures = ["peak_coupling", "v_max"]
[design]
kind = "sobol"
samples = 128
[parameters]
cart.c1 = { distribution = "uniform", min = 0.0, max = 1.0 }
cart.c2 = { distribution = "uniform", min = 0.0, max = 1.0 }
cart.b1 = { distribution = "uniform", min = 0.0, max = 1.0 }
""", "k.toml")
    x = np.array([[r.values[n] for n in ("cart.c1", "cart.c2", "cart.b1")] for r in st.runs])
    df = pd.DataFrame({"run": [r.id for r in st.runs], "cart.c1": x[:, 0], "cart.c2": x[:, 1],
                       "cart.b1": x[:, 2], "status": "ok", "message": "", "wall_time": 0.1})
    for f in FIGURES:
        df[f] = np.nan
    df["peak_coupling"] = 4 * x[:, 0] + 2 * x[:, 1]  # variances 16:4:0 -> S1 = 0.8, 0.2, 0
    df["v_max"] = x[:, 0] * x[:, 1]  # an interaction: ST > S1
    s = analysis.summary(st, df)
    pc = s["sobol"]["peak_coupling"]
    assert list(pc) == ["cart.c1", "cart.c2", "cart.b1"]  # ranked by the total index
    assert pc["cart.c1"]["S1"] == pytest.approx(0.8, abs=0.1)
    assert pc["cart.c2"]["S1"] == pytest.approx(0.2, abs=0.1)
    assert abs(pc["cart.b1"]["ST"]) < 0.05 and pc["cart.c1"]["ST_conf"] > 0
    vm = s["sobol"]["v_max"]
    assert vm["cart.c1"]["ST"] > vm["cart.c1"]["S1"] + 0.05
    files = analysis.write(s, tmp_path) + plots.make(st, df, tmp_path, s)
    names = {f.name for f in files}
    assert {"summary.txt", "summary.json", "sobol.png", "histograms.png", "scatter_cart_c1.png"} <= names
    assert all(f.stat().st_size > 1000 for f in files)
    assert "Sobol peak_coupling" in (tmp_path / "summary.txt").read_text()


# ---- Dask ----------------------------------------------------------------------------------------
@pytest.mark.slow
def test_a_study_on_two_workers_matches_the_local_default_and_simulate(fmu_dir, tmp_path):
    from distributed import Client, LocalCluster

    import railcart

    study = spec.loads(SMALL, "small.toml")
    local = railcart.sweep(study, output=tmp_path / "local", fmu_dir=fmu_dir, progress=False,
                           plots=False, log=lambda *a: None)
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        two = railcart.sweep(study, output=tmp_path / "two", scheduler=cluster.scheduler_address,
                             fmu_dir=fmu_dir, progress=False, log=lambda *a: None)
        with Client(cluster) as client:  # each worker kept its instances: 3 opened, reset per run
            from railcart.study import worker

            stats = client.run(worker.pool_stats)
    assert len(local) == len(two) == 4 and set(two["status"]) == {"ok"}
    assert tables_equal(local, two)
    assert two["worker"].nunique() == 2  # both workers ran runs
    per_worker = [s for v in stats.values() for s in v.values()]
    assert sum(s["runs"] for s in per_worker) == 4
    assert all(s["opened"] <= 3 and s["resets"] == 3 * s["runs"] for s in per_worker)
    assert {"vs_cart_m2.png", "summary.txt", "summary.json"} <= {Path(f).name for f in two.attrs["files"]}
    # a row against `railcart simulate` with the same parameters
    r = study.runs[3]
    job = jobs.simulate(r.scenario, output=tmp_path / "sim.csv", fmu_dir=fmu_dir, log=lambda *a: None)
    row = two[two["run"] == 3].iloc[0]
    assert row["cart.m2"] == 20000.0 and row["schedule.travel stop.when"] == "q[4] >= 1.5"
    assert {f: row[f] for f in FIGURES} == pytest.approx(job.summaries[r.scenario.name].figures(), rel=0,
                                                         abs=0, nan_ok=True)
    # the same call again runs nothing; another design in the folder is refused
    again = railcart.sweep(study, output=tmp_path / "two", fmu_dir=fmu_dir, progress=False,
                           log=lambda *a: None)
    assert again.attrs["ran"] == 0 and tables_equal(again, two)
    other = spec.loads(SMALL.replace("20000.0", "15000.0"), "small.toml")
    with pytest.raises(StudyError, match="another design"):
        railcart.sweep(other, output=tmp_path / "two", fmu_dir=fmu_dir, progress=False, log=lambda *a: None)


@pytest.mark.slow
def test_a_killed_worker_loses_no_run(fmu_dir, tmp_path):
    import threading

    from distributed import Client, LocalCluster

    import railcart

    study = spec.loads(SMALL.replace('cart.m2 = [5000.0, 20000.0]',
                                     'cart.m2 = [5000.0, 10000.0, 15000.0, 20000.0]'), "kill.toml")
    parts = tmp_path / "out" / "runs.parquet"
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        killed = []

        def kill_one():  # a worker process dies (SIGKILL) once the first runs are recorded
            t0 = time.monotonic()
            while time.monotonic() - t0 < 120 and not list(parts.glob("part-*.parquet")):
                time.sleep(0.05)
            pids = client.run(os.getpid)
            addr, pid = sorted(pids.items())[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(addr)

        t = threading.Thread(target=kill_one)
        t.start()
        df = railcart.sweep(study, output=tmp_path / "out", scheduler=client, fmu_dir=fmu_dir, progress=False,
                            plots=False, log=lambda *a: None)
        t.join()
    assert killed
    assert sorted(df["run"]) == list(range(8)) and set(df["status"]) == {"ok"}
    reference = railcart.sweep(study, output=tmp_path / "ref", workers=1, fmu_dir=fmu_dir, progress=False,
                               plots=False, log=lambda *a: None)
    assert tables_equal(df, reference)


@pytest.mark.slow
def test_an_interrupted_study_resumes_without_repeating_or_losing_a_run(fmu_dir, tmp_path):
    import pandas as pd

    import railcart

    path = tmp_path / "resume.toml"
    path.write_text(SMALL.replace('name = "small"', 'name = "resume"')
                    .replace("stop_time = 6.0", "stop_time = 150.0")  # long enough to interrupt (C stream)
                    .replace('cart.m2 = [5000.0, 20000.0]',
                             'cart.m2 = [2000.0, 5000.0, 10000.0, 15000.0, 20000.0]')
                    .replace('["q[4] >= 1.0", "q[4] >= 1.5"]',
                             '["q[4] >= 1.0", "q[4] >= 1.25", "q[4] >= 1.5"]'))
    n = len(spec.load(path).runs)
    out = tmp_path / "out"
    cmd = [sys.executable, "-c", "import sys; from railcart.cli import main; sys.exit(main())", "sweep",
           str(path), "-o", str(out), "--workers", "1", "--fmu-dir", str(fmu_dir), "--no-plots"]
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                            start_new_session=True,  # Ctrl-C as a terminal delivers it, also under a
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # shell's &
    t0 = time.monotonic()
    while time.monotonic() - t0 < 180 and not list((out / "runs.parquet").glob("part-*.parquet")):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: to the whole process group, as a terminal sends it
    text, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, text
    assert "interrupted:" in text and "the same command resumes" in text and "Traceback" not in text
    before = pd.read_parquet(out / "runs.parquet")
    assert 0 < len(before) < n, "interrupted too late: make the study longer"
    assert before["run"].is_unique
    # one worker takes its batches (several runs each here) in order: the runs recorded are the first
    from railcart.study import batches

    assert sorted(before["run"]) == list(range(len(before))) and batches.plan(n, 1)[0] > 1
    df = railcart.sweep(path, output=out, workers=1, fmu_dir=fmu_dir, progress=False, plots=False,
                        log=lambda *a: None)
    assert df.attrs["recorded_before"] == len(before) and df.attrs["ran"] == n - len(before)
    assert sorted(df["run"]) == list(range(n))  # none lost, none twice
    kept = df.set_index("run").loc[before["run"]]
    # the rows recorded before were not run again: their wall times (never equal twice) are kept
    assert list(kept["wall_time"]) == list(before["wall_time"])
    assert set(df["status"]) == {"ok"}


SCHEDULE_CHANGES = {"schedule.travel stop.travel_brake": ("1500", 1500.0),
                    "schedule.travel stop.when": ("q[4] >= 8", "q[4] >= 8"),
                    "schedule.start.at": ("0.5", 0.5)}


def test_set_of_a_schedule_entry_is_the_study_files_change():
    """--set schedule.<entry>.<key>=... and a study's schedule.<entry>.<key> are one change
    (railcart.cosim.scenarios.address): the same scenario, the same refusals."""
    from railcart.cosim.scenarios import settings

    sc = load("full_cycle")
    lines = "\n".join(f'"{n}" = [{v!r}]'.replace("'", '"') for n, (_, v) in SCHEDULE_CHANGES.items())
    st = spec.loads(f'scenario = "full_cycle"\n[parameters]\n{lines}\n', "s.toml")
    by_set = settings.apply(sc, [f"{n}={t}" for n, (t, _) in SCHEDULE_CHANGES.items()])
    assert len(st.runs) == 1 and st.runs[0].scenario.schedule == by_set.schedule != sc.schedule
    for name, value, problem in (("schedule.nope.at", 1.0, "the scenario has no schedule entry 'nope' "
                                  "(entries: start, hoist stop, travel stop)"),
                                 ("schedule.start.colour", 1.0, "unknown key 'colour' of schedule entry "
                                  "'start': write schedule.<entry name>.<key> with key one of at, when, "
                                  "travel, hoist, travel_brake, hoist_brake")):
        with pytest.raises(ScenarioError) as by_set_error:
            settings.apply(sc, [f"{name}={value}"])
        with pytest.raises(StudyError) as by_study_error:
            spec.loads(f'scenario = "full_cycle"\n[parameters]\n"{name}" = [{value}]\n', "s.toml")
        assert problem in str(by_set_error.value) and problem in str(by_study_error.value)
    with pytest.raises(ScenarioError, match="travel_brake = -5.0: must be >= 0"):
        settings.apply(sc, ["schedule.travel stop.travel_brake=-5.0"])
    with pytest.raises(StudyError, match="travel_brake = -5.0: must be >= 0"):
        spec.loads('scenario = "full_cycle"\n[parameters]\n"schedule.travel stop.travel_brake" = [-5.0]\n',
                   "s.toml")


def test_the_scenario_and_study_readmes_name_values_with_one_table():
    """The table of names is the same in both READMEs and lists what
    railcart.cosim.scenarios.address takes."""
    from railcart.cosim.scenarios import address

    tables = []
    for readme in ("scenarios", "studies"):
        text = (ROOT / "examples" / readme / "README.md").read_text()
        start = text.index("| name (study and optimization files, `--set`) |")
        tables.append(text[start:text.index("\n\n", start)])
    assert tables[0] == tables[1]
    assert [line.split("`")[1].split(".")[0] for line in tables[0].splitlines()[2:]] == list(address.SECTIONS)
    for keys in (address.SIMULATION_KEYS, address.SCHEDULE_KEYS):
        assert all(f"`{k}`" in tables[0] for k in keys)
