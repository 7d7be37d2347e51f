"""Studies at scale: the batches a study's runs are sent in (sizes, resumability), and a study and
an optimization on a cluster started as a user with several machines starts one: `dask scheduler`
and two `dask worker` processes, `--scheduler ADDRESS`, against a LocalCluster's results."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from railcart.cosim.results.report import FIGURES
from railcart.study import batches, spec

ROOT = Path(__file__).resolve().parents[1]
VOLATILE = ("wall_time", "cpu_time", "worker")  # columns that differ between two runs of a study
#: 4 runs of 1 s (the paper's case cut short), a grid over the payload mass
STUDY = """
name = "cluster"
scenario = "paper_start_lifting"
[base.simulation]
stop_time = 1.0
[parameters]
cart.m2 = [2000.0, 5000.0, 10000.0, 20000.0]
"""
START_TIMEOUT = 120.0  # s for the scheduler file and both workers (a loaded machine)
STOP_TIMEOUT = 30.0  # s for a process group to end after SIGTERM (then SIGKILL)


def same(a, b) -> bool:
    cols = [c for c in a.columns if c not in VOLATILE]
    a = a[cols].sort_values("run").reset_index(drop=True)
    b = b[cols].sort_values("run").reset_index(drop=True)
    return a.equals(b)


# ---- batch sizes ---------------------------------------------------------------------------------
@pytest.mark.parametrize("n,threads", [(0, 1), (1, 1), (4, 2), (16, 2), (64, 1), (64, 2), (1000, 8), (7, 64)])
def test_batches_cover_every_run_once_largest_first_and_end_in_single_runs(n, threads):
    sizes = batches.plan(n, threads)
    assert sum(sizes) == n and all(1 <= s <= batches.MAX_BATCH for s in sizes)
    assert sizes == sorted(sizes, reverse=True)
    if n:
        assert sizes[-1] == 1  # the tail is short: the last batches are single runs
        # each batch is at most the runs left when it starts over PER_SLOT x threads (every thread
        # keeps PER_SLOT batches to take), or a single run
        left = n
        for s in sizes:
            assert s == 1 or s <= left / (batches.PER_SLOT * threads)
            left -= s


def test_64_runs_on_two_workers_are_fewer_tasks_than_runs_and_balanced():
    sizes = batches.plan(64, 2)
    assert len(sizes) < 64 / 2
    assert max(sizes) <= 64 / 2 / 4  # the largest batch: a quarter of a worker's share at most
    with pytest.raises(ValueError, match="threads"):
        batches.plan(4, 0)


def test_a_batch_runs_in_a_row_on_the_kept_instances_and_a_run_not_recorded_ends_it(fmu_dir):
    from railcart.study import worker

    st = spec.loads(STUDY, "cluster.toml")
    items = [(r.id, r.scenario) for r in st.runs]
    sha, data = worker.payload({m: fmu_dir / f"{m}.fmu" for m in ("RailCart", "MotorCharacteristic")})
    # the FMUs not installed in this process: no run is recorded, each says why
    lost = worker.run_batch(sha, items)
    assert [r["run"] for r in lost] == [0, 1, 2, 3] and all(set(r) == {"run", "lost"} for r in lost)
    assert "not installed" in lost[0]["lost"] and "stopped at run 0" in lost[1]["lost"]
    worker.install(sha, data)
    try:
        rows = worker.run_batch(sha, items)
        stats = worker.pool_stats()[sha[:12]]
        alone = worker.run_one(sha, 2, st.runs[2].scenario)
    finally:
        worker.uninstall(sha)
    assert [r["run"] for r in rows] == [0, 1, 2, 3] and {r["status"] for r in rows} == {"ok"}
    assert stats["opened"] == 3 and stats["resets"] == 3 * 4 and stats["runs"] == 4  # instances kept
    assert alone["status"] == "ok" and alone["t_end"] == rows[2]["t_end"]  # a batch's run, to the bit
    assert {f: rows[2][f] for f in FIGURES} == pytest.approx({f: alone[f] for f in FIGURES}, rel=0, abs=0,
                                                             nan_ok=True)


def test_a_studys_local_cluster_spares_the_cores_for_the_runs():
    """The LocalCluster a study starts: no statistical profiler on its workers, the periodic
    wake-ups of its servers rarer than dask's defaults (sweep.CLUSTER_CONFIG)."""
    import dask
    from distributed import Client

    from railcart.study import sweep

    def settings(dask_worker):
        w = dask_worker
        return ("profile" in w.periodic_callbacks, w.periodic_callbacks["tick"].callback_time,
                dask.config.get("distributed.worker.memory.monitor-interval"))

    with sweep.local_cluster(1) as cluster, Client(cluster) as client:
        (profiled, tick_ms, memory), = client.run(settings).values()
        scheduler_tick_ms = cluster.scheduler.periodic_callbacks["tick"].callback_time
    assert not profiled and tick_ms == scheduler_tick_ms == 1000 and memory == "1s"


# ---- the cluster of separate processes -----------------------------------------------------------
def dask_cli() -> str:
    exe = Path(sys.executable).parent / "dask"
    if not exe.is_file():
        pytest.fail(f"{exe} is missing: distributed provides the `dask` command (pip install -e '.[test]')")
    return str(exe)


def gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return True
    return state in ("Z", "X")  # a zombie has ended (its parent has not reaped it yet)


@contextmanager
def cluster(tmp_path: Path, workers: int = 2):
    """`dask scheduler` on a free port and `workers` x `dask worker --nthreads 1`, each its own
    process group started from an empty folder (no FMU, no build there); yields (address, the
    worker processes' pids). On exit every group gets SIGTERM, then SIGKILL after STOP_TIMEOUT."""
    from distributed import Client

    exe = dask_cli()
    file = tmp_path / "scheduler.json"
    run_dir = tmp_path / "cwd"
    run_dir.mkdir()
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    logs, procs = [], []

    def start(*args):
        log = (tmp_path / f"dask-{len(procs)}.log").open("w")
        logs.append(log)
        procs.append(subprocess.Popen([exe, *args], cwd=run_dir, env=env, stdout=log,
                                      stderr=subprocess.STDOUT, start_new_session=True))

    try:
        start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
              "--scheduler-file", str(file))
        t0 = time.monotonic()
        while not file.is_file() and time.monotonic() - t0 < START_TIMEOUT:
            assert procs[0].poll() is None, (tmp_path / "dask-0.log").read_text()
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        for _ in range(workers):
            start("worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                  "--death-timeout", "60")
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(workers, timeout=START_TIMEOUT)
            info = client.scheduler_info()["workers"]
            assert [w["nthreads"] for w in info.values()] == [1] * workers
            pids = sorted(client.run(os.getpid).values())
        yield address, pids
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(timeout=STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=STOP_TIMEOUT)
        for log in logs:
            log.close()


@pytest.mark.slow
def test_a_study_and_an_optimization_on_dask_scheduler_and_two_dask_workers(fmu_dir, tmp_path):
    import pandas as pd
    from distributed import Client

    import railcart
    from railcart.cli import main
    from railcart.study import optimize as opt
    from railcart.study import worker

    study = tmp_path / "cluster.toml"
    study.write_text(STUDY)
    optimization = tmp_path / "opt.toml"
    optimization.write_text((ROOT / "examples" / "optimizations" / "soft_start_coupling.toml").read_text()
                            .replace('name = "soft_start_coupling"', 'name = "cluster"')
                            .replace("population = 12", "population = 4")
                            .replace("budget = 96", "budget = 8"))
    with cluster(tmp_path) as (address, pids):
        assert main(["sweep", str(study), "--scheduler", address, "-o", str(tmp_path / "sweep"),
                     "--fmu-dir", str(fmu_dir), "--no-plots"]) == 0
        assert main(["optimize", str(optimization), "--budget", "8", "--scheduler", address,
                     "-o", str(tmp_path / "opt"), "--fmu-dir", str(fmu_dir), "--no-plots"]) == 0
        with Client(address, timeout="30s") as client:  # the study's FMU plugin kept: instances too
            stats = [s for v in client.run(worker.pool_stats).values() for s in v.values()]
    assert all(gone(pid) for pid in pids), "a worker process outlived its cluster"
    # one FMU set installed per worker for both commands: 4 + 8 runs, 3 instances opened at most
    assert len(stats) == 2 and sum(s["runs"] for s in stats) == 4 + 8
    assert all(s["opened"] <= 3 and s["resets"] == 3 * s["runs"] for s in stats), stats
    ran = pd.read_parquet(tmp_path / "sweep" / "runs.parquet")
    assert sorted(ran["run"]) == [0, 1, 2, 3] and set(ran["status"]) == {"ok"}
    # run by the separate worker processes (host:pid), both of them
    assert {int(w.rsplit(":", 1)[1]) for w in ran["worker"]} == set(pids)
    local = railcart.sweep(spec.load(study), output=tmp_path / "local", workers=2, fmu_dir=fmu_dir,
                           progress=False, plots=False, log=lambda *a: None)
    assert same(ran, local)

    evaluations = pd.read_parquet(tmp_path / "opt" / "evaluations.parquet")
    assert sorted(evaluations["run"]) == list(range(8)) and set(evaluations["status"]) == {"ok"}
    assert {int(w.rsplit(":", 1)[1]) for w in evaluations["worker"]} <= set(pids)
    front = opt.optimize(optimization, output=tmp_path / "opt-local", workers=2, fmu_dir=fmu_dir,
                         progress=False, plots=False, log=lambda *a: None)
    assert same(evaluations, front.attrs["evaluations"])


def test_the_bench_judges_the_speed_up_on_the_64_run_study_only():
    from railcart.bench.report import TARGET_STUDY_SPEEDUP, Report, study_lines, verdicts_issue17

    def verdict(runs, stop_time, one, two):
        rep = Report(study={"runs": runs, "stop_time": stop_time, "walls": {"1": one, "2": two},
                            "rounds": {"1": [one, one + 1], "2": [two, two + 1]},
                            "batches": {"1": 17, "2": 27},
                            "load": "load average 1.00, 1.00, 1.00"})
        (what, measured, judged), = verdicts_issue17(rep)
        return measured, judged, study_lines(rep)[0]

    measured, judged, line = verdict(64, 10.0, 5.7, 3.0)
    assert judged == "met" and measured.startswith("1.90 x (5.70 s / 3.00 s, 64 runs of 10 s)")
    assert "2 workers 3.00 s (speed-up 1.90, 27 batches, rounds 3.00 / 4.00 s)" in line
    assert verdict(64, 10.0, 5.7, 5.7 / (TARGET_STUDY_SPEEDUP - 0.01))[1].startswith("MISSED")
    assert verdict(4, 1.0, 5.7, 3.0)[1] == "not measured"  # --quick: another study
    assert verdicts_issue17(Report())[0][2] == "not measured"


def test_the_machines_ceiling_runs_the_same_runs_in_plain_processes(fmu_dir):
    """The ceiling beside the study's speed-up: the study's runs in one process and in two at once
    (no Dask); the report quotes it with the verdict."""
    from railcart.bench import study as bench
    from railcart.bench.report import Report, verdicts_issue17

    walls = bench.ceiling(runs=4, stop_time=0.2, fmu_dir=fmu_dir)
    assert set(walls) == {1, 2} and all(w > 0 for w in walls.values())
    su = bench.SpeedUp(4, "paper_start_lifting", 0.2, wall={1: 2.0, 2: 1.25}, start={1: 0.5, 2: 0.6},
                       per_run={1: 0.4, 2: 0.5}, cpu_per_run={1: 0.4, 2: 0.4}, plain=walls)
    assert f"{walls[1] / walls[2]:.2f} x; Dask's 2 workers reach" in su.lines()[-1]
    rep = Report(study={"runs": 64, "stop_time": 10.0, "walls": {"1": 5.0, "2": 3.0},
                        "plain": {"1": 4.0, "2": 2.2}})
    assert "this machine's ceiling 1.82 x (plain processes, no Dask)" in verdicts_issue17(rep)[0][1]
