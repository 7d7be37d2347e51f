"""The speed-up of a study over Dask workers, for the benchmarks (``railcart bench``).

``speedup()`` runs the same study of ``runs`` runs (a grid over the payload mass on a shipped
scenario) on a fresh LocalCluster of each number of workers and measures the study's wall time:
the whole ``sweep`` call (FMUs sent to the workers, their first instantiation, the batches, the
Parquet rows, the summary), the cluster's start measured apart and the driver's imports done
before. With ``rounds`` > 1 the worker counts are measured in turn that many times and each
one's shortest wall time kept (the least disturbed by other processes), with the CPU the driver
and the workers spent beside the runs (what takes a core from a run on a busy machine). Measured,
not asserted: on a machine shared with other processes the ratio says more than the seconds.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class SpeedUp:
    """Wall times (s) of one study by number of workers, and what follows."""

    runs: int
    scenario: str
    stop_time: float  # s simulated per run
    wall: dict[int, float] = field(default_factory=dict)  # the study, cluster start excluded
    start: dict[int, float] = field(default_factory=dict)  # starting the LocalCluster
    per_run: dict[int, float] = field(default_factory=dict)  # mean wall time of a run on its worker
    cpu_per_run: dict[int, float] = field(default_factory=dict)  # mean CPU time of a run (its worker)
    batches: dict[int, int] = field(default_factory=dict)  # tasks the runs were sent in
    walls: dict[int, list[float]] = field(default_factory=dict)  # every round's wall time (s)
    #: the machine's ceiling: the same runs in plain processes (no Dask, warm instances), wall (s) of
    #: all of them in one process and of half of them in each of two at once (``plain``)
    plain: dict[int, float] = field(default_factory=dict)
    #: CPU (s) spent beside the runs during the kept round: the driver process (the study's own
    #: work, the scheduler and the nannies of a LocalCluster) and the workers outside their runs
    driver_cpu: dict[int, float] = field(default_factory=dict)
    worker_cpu: dict[int, float] = field(default_factory=dict)

    @property
    def speedup(self) -> dict[int, float]:
        """wall(fewest workers) / wall(n) for each n (the fewest: 1 when measured)."""
        base = self.wall[min(self.wall)]
        return {n: base / w for n, w in self.wall.items()}

    def lines(self) -> list[str]:
        out = [f"study of {self.runs} runs ({self.scenario}, {self.stop_time:g} s each) on a LocalCluster:"]
        for n in sorted(self.wall):
            rt = self.runs * self.stop_time / self.wall[n]
            rounds = self.walls.get(n, [])
            every = f" (rounds: {', '.join(f'{w:.2f}' for w in rounds)} s)" if len(rounds) > 1 else ""
            beside = (f"; CPU beside the runs: driver {self.driver_cpu[n]:.2f} s, workers "
                      f"{self.worker_cpu[n]:.2f} s" if n in self.driver_cpu else "")
            out.append(f"  {n} worker(s): {self.wall[n]:.2f} s{every} ({rt:.0f} x real time), speed-up "
                       f"{self.speedup[n]:.2f}; {self.batches.get(n, '?')} batches; a run "
                       f"{self.per_run[n]:.3f} s wall, {self.cpu_per_run[n]:.3f} s CPU; cluster start "
                       f"{self.start[n]:.1f} s{beside}")
        if 1 in self.plain and 2 in self.plain:
            ceiling = self.plain[1] / self.plain[2]
            dask = f"; Dask's 2 workers reach {self.speedup[2] / ceiling:.0%} of it" if 2 in self.wall else ""
            out.append(f"  the machine's ceiling, the same runs in plain processes (no Dask, their instances "
                       f"warm): 1 process {self.plain[1]:.2f} s, 2 at once {self.plain[2]:.2f} s: "
                       f"{ceiling:.2f} x{dask}")
        return out


def _plain_runs(ids: list[int], runs: int, scenario: str, stop_time: float, fmu_dir: str) -> float:
    """Wall time (s) of the runs ``ids`` of the speed-up study in this process, one after the other
    on kept instances (warmed by one run first, as a worker's plugin does)."""
    from railcart.cosim.engine import master
    from railcart.cosim.engine.fmus import Instances
    from railcart.cosim.scenarios import scenario as scenarios
    from railcart.cosim.scenarios import settings

    pool = Instances()
    base = settings.apply(scenarios.load(scenario), [f"simulation.stop_time={stop_time!r}"])
    master.run(base, fmu_dir=fmu_dir, build=False, instances=pool, progress=False)
    t0 = time.perf_counter()
    for k in ids:
        sc = settings.apply(base, [f"cart.m2={_mass(k, runs)!r}"])
        if not master.run(sc, fmu_dir=fmu_dir, build=False, instances=pool, progress=False).ok:
            raise RuntimeError(f"the ceiling's run {k} failed")
    return time.perf_counter() - t0


def _mass(k: int, runs: int) -> float:
    """The payload mass (kg) of run k of the speed-up study: 2 to 20 t."""
    return 2000.0 + k * 18000.0 / max(1, runs - 1)


def ceiling(runs: int = 64, scenario: str = "paper_start_lifting", stop_time: float = 10.0,
            fmu_dir: str | Path | None = None) -> dict[int, float]:
    """The machine's own limit for the study's speed-up: wall (s) of all ``runs`` runs in one
    plain process, and of half of them in each of two processes at once ({1: ..., 2: ...})."""
    from multiprocessing import get_context

    from railcart.cosim.engine.fmus import ensure

    paths = ensure(Path(fmu_dir) if fmu_dir else None, log=lambda *a: None, stale_ok=True)
    folder = str(paths["RailCart"].parent)
    ctx = get_context("spawn")
    with ctx.Pool(1) as pool:
        one = pool.apply(_plain_runs, (list(range(runs)), runs, scenario, stop_time, folder))
    with ctx.Pool(2) as pool:
        halves = [pool.apply_async(_plain_runs, (list(range(j, runs, 2)), runs, scenario, stop_time, folder))
                  for j in (0, 1)]
        two = max(h.get() for h in halves)
    return {1: one, 2: two}


def speedup(runs: int = 64, workers: tuple[int, ...] = (1, 2), scenario: str = "paper_start_lifting",
            stop_time: float = 10.0, fmu_dir: str | Path | None = None, rounds: int = 1,
            log=print) -> SpeedUp:
    """Wall time of one study of ``runs`` runs (grid over m2 from 2 to 20 t on ``scenario``, cut
    to ``stop_time`` s) on a LocalCluster of each number of ``workers``, the shortest of
    ``rounds``; returns a SpeedUp (``.speedup[n]`` = wall(1) / wall(n)). fmu_dir: the FMUs
    (default build/, built if missing)."""
    import pandas  # noqa: F401 - imported by the first sweep otherwise: its wall time only
    from distributed import Client

    from railcart.cosim.engine.fmus import ensure
    from railcart.cosim.scenarios import ssp_input  # noqa: F401 - the same
    from railcart.study import analysis, batches, rerun, store, worker  # noqa: F401 - the same
    from railcart.study.sweep import local_cluster, sweep

    paths = ensure(Path(fmu_dir) if fmu_dir else None, log=log, stale_ok=True)
    folder = paths["RailCart"].parent
    masses = [_mass(k, runs) for k in range(runs)]
    study = {"name": "speedup", "scenario": scenario, "base": {"simulation": {"stop_time": float(stop_time)}},
             "parameters": {"cart": {"m2": masses}}}
    result = SpeedUp(runs, scenario, float(stop_time))
    for n in [n for _ in range(max(1, int(rounds))) for n in workers]:
        t0 = time.perf_counter()
        cluster = local_cluster(n)
        try:
            with Client(cluster) as client:
                client.wait_for_workers(n)
                start = time.perf_counter() - t0
                threads = batches.slots(client)
                with tempfile.TemporaryDirectory(prefix="railcart-speedup-") as out:
                    cpu0 = client.run(time.process_time)
                    t1, driver = time.perf_counter(), time.process_time()
                    df = sweep(study, output=out, scheduler=client, fmu_dir=folder, progress=False,
                               plots=False, log=lambda *a: None)
                    wall, driver = time.perf_counter() - t1, time.process_time() - driver
                    cpu1 = client.run(time.process_time)
        finally:
            cluster.close()
        ok = df[df["status"] == "ok"]
        if len(ok) != runs:
            raise RuntimeError(f"speed-up study on {n} worker(s): {runs - len(ok)} run(s) failed: "
                               + "; ".join(df.loc[df["status"] != "ok", "message"].head(3)))
        result.walls.setdefault(n, []).append(wall)
        if wall <= min(result.walls[n]):  # the least disturbed round of n workers
            result.wall[n], result.start[n] = wall, start
            result.per_run[n] = float(ok["wall_time"].mean())
            result.cpu_per_run[n] = float(ok["cpu_time"].mean())
            result.batches[n] = len(batches.plan(runs, threads))
            result.driver_cpu[n] = driver
            result.worker_cpu[n] = sum(cpu1[w] - cpu0[w] for w in cpu1) - float(ok["cpu_time"].sum())
        log(f"  {n} worker(s): {wall:.2f} s")
    if set(workers) >= {1, 2}:
        result.plain = ceiling(runs, scenario, stop_time, folder)
        log(f"  plain processes: 1 {result.plain[1]:.2f} s, 2 at once {result.plain[2]:.2f} s")
    return result


if __name__ == "__main__":  # python -m railcart.bench.study
    for line in speedup(rounds=2).lines():
        print(line)
