"""The measurements of ``railcart bench`` and one run of them all (``measure``); the step of one
FMU is measured by ``railcart.bench.step``, a step's FMI calls alone by ``railcart.bench.calls``.

Everything of one table is measured in one run, back to back (interleaved rounds where the
figures are short), so that the ratios hold on a shared machine; the load average is noted
before each measurement. What is measured (keys: ``railcart.bench.keys``):

1. the step: a trivial pythonfmu FMU (the floor) and RailCart.fmu alone on the recorded inputs of
   the paper's case at 1 and 10 ms, through fmpy, through raw ctypes calls and from a C host,
   beside the compiled stepper alone through ctypes and from C;
2. the co-simulation of the paper's case (cart and both motor FMUs) through railcart.cosim.run
   at 1 and 10 ms (as run() does by default: the plain stretches in C), a step's FMI calls alone
   in a bare loop on the same FMUs, and the same system in libcosim (with a profile of its
   settings); the master's stream in Python against the stream in C and against the bare C host
   (the FMI calls alone in a C loop), recording every step and every 10 ms (``streams``);
3. the native hot path against the Python path (RAILCART_HOT_PATH=0), each in a fresh process;
4. the monolithic baseline: ``railcart.cosim.judge.reference`` timed at rtol 1e-6 (and coarser), and
   the accuracy of every run against it at rtol 1e-9;
5. memory and cost per simulated second in fresh processes (10 s against 300 s);
6. the speed-up of a 64-run parameter study (10 s runs) on 1 and 2 Dask workers (``study_speedup``).
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import hosts
from . import keys as K
from .calls import bench_fmi_calls, bench_fmi_calls_c
from .harness import (
    RTOL,
    SCENARIO,
    LoopClock,
    Measurement,
    Progress,
    best,
    held_inputs,
    load_average,
    measurement,
    peak_kb,
    prepare_fmus,
    recorded_inputs,
    repo_root,
    rss_kb,
    timed,
)
from .report import Report
from .step import bench_c_stepper, bench_floor, bench_railcart, bench_railcart_ctypes, c_host_rows

REF_RTOL = 1e-9  # the tight reference
REF_METHOD = "LSODA"  # Radau at 1e-9 takes twice as long here, agreeing to 2e-7
BASE_METHOD = "LSODA"
LOOSE_RTOLS = (1e-4, 1e-3)  # the baseline also at these, for the comparison at equal accuracy
GRID = 0.01  # s: the grid on which results are compared
STUDY_RUNS, STUDY_WORKERS, STUDY_ROUNDS = 64, (1, 2), 2  # issue 17: >= 1.8 x on 2


@dataclass
class Config:
    quick: bool = False
    repeats: int = 3  # rounds of the short measurements (floor, RailCart alone, C stepper): best kept
    t_sim: float = 30.0  # s simulated: RailCart alone, co-simulation, baseline, libcosim
    floor_steps: int = 30000  # as many as RailCart at 1 ms over t_sim
    t_slow: float = 5.0  # s simulated for the slow settings (libcosim's last-value observer, Python path)
    mem_short: float = 10.0
    mem_long: float = 300.0
    mem_step: float = 1e-2

    @classmethod
    def make(cls, quick: bool) -> Config:
        if quick:
            return cls(quick=True, repeats=1, t_sim=0.5, floor_steps=1000, t_slow=0.2, mem_short=0.5,
                       mem_long=2.0)
        return cls()


# ---- 2. the co-simulation -----------------------------------------------------------------------
def bench_cosim(fmu_dir: Path, h: float, t_end: float, path: str = K.HOT, interval: float | None = None,
                stream: str | None = None):
    """railcart.cosim.run as a user calls it (setup included: check_step, instantiation,
    initialization, freeing); the stepping loop apart (Result.loop). interval: the output interval
    (None: the scenario's, every step); stream: the master's stream (None: run()'s default)."""
    from railcart.cosim import load, run

    load_ = load_average()
    sc = load(SCENARIO)
    if interval:
        sc = sc.replace(output_interval=interval)
    res, wall, cpu = timed(lambda: run(sc, step=h, stop_time=t_end, fmu_dir=fmu_dir, progress=False,
                                       build=False, stream=stream).raise_for_status())
    lw, lc = res.loop
    label = f"co-simulation (cart + 2 motors, railcart.cosim.run), h = {h * 1e3:g} ms" + \
        (", Python path" if path == K.PYTHON else "")
    if stream is not None:
        label = (f"co-simulation, {'Python' if stream == 'python' else 'C'} stream, recorded "
                 f"{'every step' if not interval else f'every {interval * 1e3:g} ms'}, h = {h * 1e3:g} ms")
    return measurement(label, res.steps, wall, cpu, t_end, fmus=3, setup_wall=wall - lw, setup_cpu=cpu - lc,
                       load=load_,
                       note=f"{len(res)} rows recorded; setup (check_step, instantiate .. free) "
                            f"{wall - lw:.2f} s of the wall time, excluded from the µs per step"), res


def warm_up(fmu_dir: Path) -> None:
    """One short co-simulation in this process: extraction, imports inside the FMUs."""
    from railcart.cosim import load, run

    run(load(SCENARIO), step=1e-2, stop_time=0.02, fmu_dir=fmu_dir, progress=False, build=False)


def bench_libcosim(fmu_dir: Path, folder: Path, h: float, t_end: float, setting: str,
                   stop_at: float | None, env: dict | None = None) -> tuple[Measurement, dict]:
    """The paper's case in libcosim (hosts.libcosim_child) in a fresh process, under a setting."""
    env = dict(env or {})
    if setting == "no worker":
        shim = hosts.nprocs_shim(folder)
        if isinstance(shim, str):
            raise RuntimeError(shim)
        env["LD_PRELOAD"] = str(shim)
    load_ = load_average()
    spec = {"kind": "libcosim", "fmu_dir": str(fmu_dir), "dir": str(folder / f"osp_{h:g}"), "h": h,
            "t_end": t_end, "setting": setting, "stop_at": stop_at}
    res = hosts.run_child(spec, env=env)
    python = env.get("RAILCART_HOT_PATH") == "0"
    label = f"libcosim, same system, h = {h * 1e3:g} ms, {setting}" + (", Python path" if python else "")
    return measurement(label, res["steps"], res["wall"], res["cpu"], res["steps"] * h, fmus=3, load=load_,
                       note=f"{res['switches_per_step']:.2f} context switches per step, "
                            f"{res['threads']} threads (setup excluded)"), res


# ---- 3. the hot path against the Python path ---------------------------------------------------
def paths_child(spec: dict) -> dict:
    """In a fresh process (the FMUs read RAILCART_HOT_PATH when they load): RailCart.fmu alone
    (fmpy, ctypes) and the co-simulation at each step of spec["steps"]; rows as JSON."""
    from railcart.cosim import load

    fmus = {k: Path(v) for k, v in spec["fmus"].items()}
    cols = {k: np.asarray(v) for k, v in spec["inputs"].items()}
    t_sim = float(spec["t_sim"])
    sc = load(SCENARIO)
    warm_up(Path(spec["cosim_dir"]))
    rows, finals = {}, {}
    for h in spec["steps"]:
        ins = held_inputs(cols, h, int(round(t_sim / h)))
        path = spec["path"]
        row, _ = bench_railcart(fmus["RailCart"], sc.cart, ins, h)
        rows[K.key(K.FMU_FMPY, h, path, "paths")] = row.to_json()
        row, last = bench_railcart_ctypes(fmus["RailCart"], sc.cart, ins, h)
        rows[K.key(K.FMU_CTYPES, h, path, "paths")] = row.to_json()
        finals[K.key(K.FMU_CTYPES, h, path, "paths")] = last
        row, res = bench_cosim(Path(spec["cosim_dir"]), h, t_sim, path)
        rows[K.key(K.COSIM, h, path, "paths")] = row.to_json()
        finals[K.key(K.COSIM, h, path, "paths")] = [float(res["v_cart"][-1]), float(res["q[6]"][-1])]
    return {"rows": rows, "finals": finals}


# ---- 4. the baseline and the accuracy ------------------------------------------------------------
def errors(run: dict, ref: dict, grid: float = GRID) -> dict[str, float]:
    """Max |run - ref| on the grid points of ref, relative to the signal's peak |ref|."""
    t = np.asarray(run["time"])
    k = np.round(t / grid)
    on = np.abs(t - k * grid) < 1e-9
    idx = k[on].astype(int)
    keep = idx < len(ref["time"])
    rows = np.flatnonzero(on)[keep]
    idx = idx[keep]
    out = {}
    for name in K.ACCURACY_SIGNALS:
        a = np.asarray(run[name])[rows]
        b = np.asarray(ref[name])[idx]
        scale = float(np.nanmax(np.abs(ref[name]))) or 1.0
        out[name] = float(np.nanmax(np.abs(a - b)) / scale)
    out["max"] = max(out.values())
    return out


def bench_reference(t_end: float, rtol: float, method: str, label: str) -> tuple[Measurement, object]:
    """railcart.cosim.judge.reference timed: the monolithic run on the GRID, conditions located."""
    from railcart.cosim import load
    from railcart.cosim.judge.reference import reference

    load_ = load_average()
    res, wall, cpu = timed(lambda: reference(load(SCENARIO), GRID, stop_time=t_end, rtol=rtol, method=method))
    return measurement(label, 0, wall, cpu, t_end, load=load_, note="; ".join(res.notes)), res


# ---- 5. memory -------------------------------------------------------------------------------------
def memory_child(t_end: float, h: float, fmu_dir: str, interval: float | None) -> dict:
    """In a fresh process: one co-simulation run; peak RSS, RSS before it (after the imports),
    wall and CPU time of the run and of its stepping loop."""
    import resource

    from railcart.cosim import load, run

    sc = load(SCENARIO)
    if interval:
        sc = sc.replace(output_interval=interval)
    before = rss_kb()
    clock = LoopClock(rss_every=250)
    (res, wall, cpu) = timed(lambda: run(sc, step=h, stop_time=t_end, fmu_dir=fmu_dir, progress=False,
                                         build=False, override=clock).raise_for_status())
    peak = peak_kb()
    maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    lw, lc = clock.loop()
    return {"t_end": t_end, "h": h, "interval": interval, "rows": len(res), "columns": len(res.names),
            "table_bytes": int(res.table.nbytes), "steps": res.steps, "wall": wall, "cpu": cpu,
            "loop_wall": lw, "loop_cpu": lc, "rss_before_kb": before, "peak_kb": peak,
            "rss_loop_start_kb": clock.rss_start, "rss_loop_end_kb": clock.rss_last,
            "rss_loop_max_kb": clock.rss_max, "rss_after_kb": rss_kb(), "ru_maxrss_kb": maxrss,
            "load": load_average()}


def bench_memory(fmu_dir: Path, t_end: float, h: float, interval: float | None = None) -> dict:
    return hosts.run_child({"kind": "memory", "t_end": t_end, "h": h, "interval": interval,
                            "fmu_dir": str(fmu_dir)})


# ---- 6. a parameter study on Dask ----------------------------------------------------------------
def study_speedup(fmu_dir: Path, runs: int = STUDY_RUNS, workers=STUDY_WORKERS,
                  stop_time: float = 10.0, rounds: int = STUDY_ROUNDS) -> dict:
    """The speed-up of a parameter study of ``runs`` runs of ``stop_time`` s on 1 and 2 Dask
    workers, the shortest of ``rounds`` each.

    ``railcart.bench.study.speedup`` runs the same study on a LocalCluster of each size; here its
    wall times (s per worker count, the kept and every round's), the cluster start-up times, the
    batches and the load before and after.
    """
    from . import study

    load_ = load_average()
    res = study.speedup(runs=runs, workers=tuple(workers), stop_time=stop_time, fmu_dir=fmu_dir,
                        rounds=rounds, log=lambda *a: None)
    return {"runs": runs, "stop_time": float(stop_time),
            "walls": {int(n): float(w) for n, w in res.wall.items()},
            "rounds": {int(n): [float(w) for w in ws] for n, ws in res.walls.items()},
            "start": {int(n): float(w) for n, w in res.start.items()},
            "batches": {int(n): int(b) for n, b in res.batches.items()}, "load": load_,
            "plain": {int(n): float(w) for n, w in res.plain.items()},
            "load_after": load_average(), "lines": res.lines()}


# ---- the run -------------------------------------------------------------------------------------
def machine_info() -> dict[str, str]:
    import os
    import time

    info = {"date": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()), "cores": str(os.cpu_count()),
            "load": load_average(), "python": sys.version.split()[0]}
    root = repo_root()
    if root is not None:
        try:
            rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                                 capture_output=True, text=True).stdout.strip()
            dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                   capture_output=True, text=True).stdout.strip()
            info["commit"] = rev + (" (with uncommitted changes)" if dirty else "")
        except OSError:
            pass
    try:
        import fmpy
        import pythonfmu
        import scipy

        info["versions"] = f"fmpy {fmpy.__version__}, pythonfmu {pythonfmu.__version__}, " \
                           f"scipy {scipy.__version__}, numpy {np.__version__}"
        import libcosimpy.__about__ as lc

        info["versions"] += f", libcosimpy {lc.__version__}"
    except (ImportError, AttributeError):
        pass
    return info


def measure(cfg: Config, fmu_dir: str | Path | None = None, out=None) -> Report:
    from railcart.cosim import load

    out = out or sys.stdout
    rep = Report(info=machine_info())
    pr = Progress(12, out)
    T = cfg.t_sim
    sc = load(SCENARIO)
    cart_values = sc.cart_values()
    with tempfile.TemporaryDirectory(prefix="railcart_bench_") as tmpname:
        tmp = Path(tmpname)
        pr.start("FMUs: Floor.fmu built; RailCart.fmu and MotorCharacteristic.fmu")
        fmus = prepare_fmus(tmp, fmu_dir, log=lambda m: print(m, file=out, flush=True))
        cosim_dir = tmp / "cosim"
        cosim_dir.mkdir()
        for m in ("RailCart", "MotorCharacteristic"):
            shutil.copy(fmus[m], cosim_dir / f"{m}.fmu")
        pr.done()

        pr.start("recorded inputs of the paper's scenario")
        cols, source = recorded_inputs(fmu_dir=cosim_dir, t_end=T)
        rep.info["inputs"] = source
        ins = {h: held_inputs(cols, h, int(round(T / h))) for h in K.STEPS}
        pr.done(source)

        _the_step(rep, cfg, fmus, cart_values, ins, pr, tmp)
        _the_standalone(rep, cfg, fmus, cart_values, ins, pr, tmp)
        _the_cosimulation(rep, cfg, cosim_dir, pr, tmp)
        _the_streams(rep, cfg, cosim_dir, pr)
        _the_paths(rep, cfg, fmus, cosim_dir, cols, ins, cart_values, pr, tmp)
        _the_baseline(rep, cfg, pr)
        _the_memory(rep, cfg, cosim_dir, pr)

        workers = " and ".join(map(str, STUDY_WORKERS))
        runs, t_run, rounds = (4, 1.0, 1) if cfg.quick else (STUDY_RUNS, 10.0, STUDY_ROUNDS)
        pr.start(f"a {runs}-run parameter study ({t_run:g} s runs) on {workers} Dask workers, "
                 f"best of {rounds}")
        rep.study = study_speedup(cosim_dir, runs, STUDY_WORKERS, t_run, rounds)
        pr.done(rep.study.get("skipped", ""))
    rep.info["load_after"] = load_average()
    return rep


def _the_step(rep: Report, cfg: Config, fmus: dict, cart_values: dict, ins: dict, pr: Progress,
              tmp: Path) -> None:
    T = cfg.t_sim
    pr.start(f"the step: floor ({cfg.floor_steps} steps), RailCart.fmu alone (fmpy, ctypes) and the C "
             f"stepper (ctypes) ({T:g} s at 1 ms and 10 ms), {cfg.repeats} interleaved round(s), the "
             "least disturbed kept")
    first = load_average()
    rounds: dict[str, list[Measurement]] = {}
    stats = {}
    for k in range(cfg.repeats):
        full, alone = bench_floor(fmus["Floor"], cfg.floor_steps)
        rounds.setdefault(K.FLOOR, []).append(full)
        rounds.setdefault(K.FLOOR_DOSTEP, []).append(alone)
        for h in K.STEPS:
            row, _ = bench_railcart(fmus["RailCart"], cart_values, ins[h], h)
            rounds.setdefault(K.key(K.FMU_FMPY, h, K.HOT), []).append(row)
            row, _ = bench_railcart_ctypes(fmus["RailCart"], cart_values, ins[h], h)
            rounds.setdefault(K.key(K.FMU_CTYPES, h, K.HOT), []).append(row)
            crow, stats[h] = bench_c_stepper(cart_values, ins[h], h)
            rounds.setdefault(K.key(K.STEPPER_CTYPES, h), []).append(crow)
        fm = rounds[K.key(K.FMU_FMPY, 1e-3, K.HOT)][-1]
        rep.round_ratios.append(fm.us_step / full.us_step)
        pr.log(f"round {k + 1}: floor {full.us_step:.1f} µs, RailCart 1 ms {fm.us_step:.1f} µs (fmpy), "
               f"{rounds[K.key(K.FMU_CTYPES, 1e-3, K.HOT)][-1].us_step:.1f} µs (ctypes) per step")
    for key, rows in rounds.items():
        rep.add(key, best(rows))
    for h, st in stats.items():
        rep.rows[K.key(K.STEPPER_CTYPES, h)].note = (
            f"{st['internal_steps']:.2f} internal steps, {st['rejected']:.3f} rejected, "
            f"{st['jacobians']:.2f} Jacobians per step")
    pr.done()

    pr.start(f"the step from C: RailCart.fmu from a C host and the C stepper from C, same inputs, {T:g} s at "
             f"1 ms and 10 ms, {cfg.repeats} alternating round(s), the least disturbed kept")
    c = hosts.CHosts(fmus["RailCart"], tmp / "c_hosts")
    if c.problem:
        rep.notes.append(f"C hosts not measured: {c.problem}")
        pr.done(c.problem)
    else:
        for h in K.STEPS:
            res = c.measure(cart_values, h, ins[h], len(ins[h]), repeats=cfg.repeats)
            rep.rows.update(c_host_rows(res, h, len(ins[h])))
            rep.identical[K.key(K.FMU_C, h, K.HOT)] = res["identical"]
        pr.done(", ".join(f"{h * 1e3:g} ms: same final state {rep.identical[K.key(K.FMU_C, h, K.HOT)]}"
                          for h in K.STEPS))
    rep.loads["step"] = (first, load_average())


#: initialized instances a C host adds for the memory per instance
INSTANCES = 200


def fresh_run_seconds(fmu_dir: Path, build: str, repeats: int = 3) -> float:
    """Wall time of a fresh `railcart simulate paper_start_lifting --stop-time 0.01` process on the
    FMUs of a build in fmu_dir (best of repeats)."""
    out = Path(tempfile.mkdtemp(prefix="railcart_fresh_")) / "run.csv"
    script = Path(sys.executable).with_name("railcart")  # the command a user types, where installed
    head = [str(script)] if script.is_file() else [sys.executable, "-m", "railcart"]
    cmd = [*head, "simulate", SCENARIO, "--stop-time", "0.01", "--fmus", build, "--fmu-dir", str(fmu_dir),
           "-o", str(out)]
    best_wall = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        wall = time.perf_counter() - t0
        if res.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed: {res.stderr[-1000:]}")
        best_wall = min(best_wall, wall)
    return best_wall


def _the_standalone(rep: Report, cfg: Config, fmus: dict, cart_values: dict, ins: dict, pr: Progress,
                    tmp: Path) -> None:
    """The standalone FMUs (issue 16): set-up time, a step from a C host beside the C stepper,
    memory per instance, a fresh short run; the pythonfmu FMU's figures beside them."""
    pr.start(f"the standalone RailCart.fmu from a C host beside the C stepper ({cfg.t_sim:g} s at 1 and "
             f"10 ms), set-up time, memory of {INSTANCES} instances; a fresh short run on each build")
    first = load_average()
    env = {"RC_BENCH_INSTANCES": str(INSTANCES)}
    for build, fmu in (("standalone", fmus.get("standalone RailCart")), ("pythonfmu", fmus["RailCart"])):
        if fmu is None:
            rep.notes.append("standalone FMUs not measured: not built (no C compiler?)")
            continue
        c = hosts.CHosts(fmu, tmp / f"c_hosts_{build}")
        if c.problem:
            rep.notes.append(f"{build} from C not measured: {c.problem}")
            continue
        setting = "standalone" if build == "standalone" else None
        for h in K.STEPS:
            if build == "pythonfmu" and h != K.STEPS[0]:
                continue  # its step is measured above; here only its set-up and memory
            res = c.measure(cart_values, h, ins[h], len(ins[h]), repeats=cfg.repeats,
                            env=env if h == K.STEPS[0] else None, stepper=build == "standalone")
            if build == "standalone":
                rows = c_host_rows(res, h, len(ins[h]), path=None, setting=setting)
                rep.rows.update(rows)
                rep.identical[K.key(K.FMU_C, h, None, setting)] = res["identical"]
            if h == K.STEPS[0]:
                keys = ("init_us", "init_us_next", "kb_per_instance")
                rep.standalone[build] = {k: res["fmu"][k] for k in keys if k in res["fmu"]}
    cosim = tmp / "fresh"
    (cosim / "standalone").mkdir(parents=True, exist_ok=True)
    for m in ("RailCart", "MotorCharacteristic"):
        shutil.copy(fmus[m], cosim / f"{m}.fmu")
        if f"standalone {m}" in fmus:
            shutil.copy(fmus[f"standalone {m}"], cosim / "standalone" / f"{m}.fmu")
    for build in ("standalone", "pythonfmu"):
        if build in rep.standalone or build == "pythonfmu":
            rep.standalone.setdefault(build, {})["fresh_s"] = fresh_run_seconds(cosim, build)
    rep.loads["standalone"] = (first, load_average())
    sa = rep.standalone.get("standalone", {})
    pr.done(f"set-up {sa.get('init_us', math.nan):.0f} µs, {sa.get('kb_per_instance', math.nan):.0f} kB per "
            f"instance, fresh run {sa.get('fresh_s', math.nan):.2f} s")


def _the_cosimulation(rep: Report, cfg: Config, cosim_dir: Path, pr: Progress, tmp: Path) -> None:
    T = cfg.t_sim
    first = load_average()
    warm_up(cosim_dir)
    pr.start(f"co-simulation of the paper's case, {T:g} s at 1 and 10 ms: railcart.cosim.run; the FMI calls "
             "alone in a bare loop")
    for h in K.STEPS:
        row, res = bench_cosim(cosim_dir, h, T)
        rep.add(K.key(K.COSIM, h, K.HOT), row)
        rep.results[h] = res
        fl = bench_fmi_calls(cosim_dir, h, T)
        rep.add(K.key(K.FMI_CALLS, h, K.HOT), fl)
        pr.log(f"h = {h * 1e3:g} ms: {row.us_step:.1f} µs per communication step ({row.rtf:.1f} x real "
               f"time), FMI calls alone {fl.us_step:.1f} µs")
    pr.done()

    why = hosts.libcosim_available()
    pr.start("the same system in libcosim (paper's case as OspSystemStructure.xml), settings: "
             + ", ".join(hosts.LIBCOSIM_SETTINGS))
    if why:
        rep.notes.append(f"libcosim not measured: {why}")
        pr.done(why)
    else:
        for h in K.STEPS:
            stop_at = rep.results[h].event_times().get("hoist stop")
            settings = ["default", "no worker"]
            if h == 1e-3 and not cfg.quick:
                settings = list(hosts.LIBCOSIM_SETTINGS)
            for setting in settings:
                t = cfg.t_slow if setting == "last value" else T
                try:
                    row, _ = bench_libcosim(cosim_dir, tmp / "libcosim", h, t, setting, stop_at)
                except RuntimeError as exc:
                    rep.notes.append(f"libcosim {setting} at {h * 1e3:g} ms not measured: {exc}")
                    pr.log(f"{setting}: {exc}")
                    continue
                rep.add(K.key(K.LIBCOSIM, h, K.HOT, setting), row)
                pr.log(f"h = {h * 1e3:g} ms, {setting}: {row.us_step:.1f} µs per step, "
                       f"{row.rtf:.1f} x real time")
        pr.done()
    rep.loads["cosim"] = (first, load_average())


def _the_streams(rep: Report, cfg: Config, cosim_dir: Path, pr: Progress) -> None:
    """The master's stream in Python and in C, recording every step and every 10 ms, and the bare C
    host, in interleaved rounds (the least disturbed kept); whether both streams record the same
    table (rep.same_rows)."""
    from railcart.cosim.engine import cstream

    T = cfg.t_sim
    first = load_average()
    why = cstream.unavailable_reason()
    pr.start(f"the master's stream in Python against the stream in C and the bare C host, {T:g} s: "
             + ", ".join(f"{h * 1e3:g} ms recorded {'every step' if not i else f'every {i * 1e3:g} ms'}"
                         for h, i in K.STREAM_CASES) + f"; {cfg.repeats} interleaved round(s)")
    if why:
        rep.notes.append(f"C stream not measured: {why}")
    streams = K.STREAMS if not why else ("python",)
    rounds: dict[str, list[Measurement]] = {}
    tables: dict[str, object] = {}
    for _ in range(cfg.repeats):
        for h, interval in K.STREAM_CASES:
            for stream in streams:
                row, res = bench_cosim(cosim_dir, h, T, interval=interval, stream=stream)
                rounds.setdefault(K.stream_key(stream, h, interval), []).append(row)
                tables[K.stream_key(stream, h, interval)] = res.table
        for h in K.STEPS:
            if not why:
                bare = bench_fmi_calls_c(cosim_dir, h, T)
                if isinstance(bare, Measurement):
                    rounds.setdefault(K.bare_c_key(h), []).append(bare)
    for key, rows in rounds.items():
        rep.add(key, best(rows))
    if not why:
        for h, interval in K.STREAM_CASES:
            a, b = tables[K.stream_key("python", h, interval)], tables[K.stream_key("c", h, interval)]
            rep.same_rows[K.stream_key("c", h, interval)] = bool(
                a.dtype == b.dtype and len(a) == len(b)
                and all(np.array_equal(a[n].view(np.int64), b[n].view(np.int64)) for n in a.dtype.names))
    pr.done(", ".join(f"{h * 1e3:g} ms {'every step' if not i else f'every {i * 1e3:g} ms'}: "
                      + " / ".join(f"{s} {rep.rows[K.stream_key(s, h, i)].us_step_cpu:.1f}"
                                   for s in streams) + " CPU µs" for h, i in K.STREAM_CASES))
    rep.loads["streams"] = (first, load_average())


def _the_paths(rep: Report, cfg: Config, fmus: dict, cosim_dir: Path, cols: dict, ins: dict,
               cart_values: dict, pr: Progress, tmp: Path) -> None:
    first = load_average()
    t = cfg.t_slow
    pr.start(f"the native hot path against the Python path (RAILCART_HOT_PATH=0), each in fresh processes: "
             f"RailCart.fmu alone (fmpy, ctypes, C host) and the co-simulation, {t:g} s at 1 and 10 ms")
    spec = {"kind": "paths", "fmus": {k: str(v) for k, v in fmus.items()}, "cosim_dir": str(cosim_dir),
            "inputs": {k: np.asarray(v).tolist() for k, v in cols.items()}, "t_sim": t,
            "steps": list(K.STEPS)}
    rounds: dict[str, list[Measurement]] = {}
    for _ in range(max(1, min(cfg.repeats, 2))):  # alternating, the least disturbed kept
        for path in K.PATHS:
            env = {"RAILCART_HOT_PATH": "1" if path == K.HOT else "0"}
            res = hosts.run_child({**spec, "path": path}, env=env)
            for key, row in res["rows"].items():
                rounds.setdefault(key, []).append(Measurement.from_json(row))
            rep.finals.update(res["finals"])
    for key, rows in rounds.items():
        rep.add(key, best(rows))
    c = hosts.CHosts(fmus["RailCart"], tmp / "c_hosts_paths")
    if not c.problem:
        for h in K.STEPS:
            n = int(round(t / h))
            for path in K.PATHS:
                res = c.measure(cart_values, h, ins[h][:n], n, repeats=max(1, min(cfg.repeats, 2)),
                                stepper=False,
                                env={"RAILCART_HOT_PATH": "1" if path == K.HOT else "0"})
                rep.rows.update(c_host_rows(res, h, n, path, "paths"))
                rep.finals[K.key(K.FMU_C, h, path, "paths")] = list(res["fmu"]["final"])
    why = hosts.libcosim_available()
    if not why:
        stop_at = rep.results[1e-3].event_times().get("hoist stop")
        for path in K.PATHS:
            try:
                row, _ = bench_libcosim(cosim_dir, tmp / "libcosim", 1e-3, t, "default", stop_at,
                                        env={"RAILCART_HOT_PATH": "1" if path == K.HOT else "0"})
                rep.add(K.key(K.LIBCOSIM, 1e-3, path, "paths"), row)
            except RuntimeError as exc:
                rep.notes.append(f"libcosim, {path} path: {exc}")
    pr.done()
    rep.loads["paths"] = (first, load_average())


def _the_baseline(rep: Report, cfg: Config, pr: Progress) -> None:
    T = cfg.t_sim
    first = load_average()
    pr.start(f"baseline: the monolithic reference (railcart.cosim.judge.reference, {BASE_METHOD}) timed, "
             f"{T:g} s, "
             f"rtol {RTOL:g} (and {', '.join(f'{r:g}' for r in LOOSE_RTOLS)}); the tight reference "
             f"({REF_METHOD} rtol {REF_RTOL:g})")
    bench_reference(min(T, 0.05), RTOL, BASE_METHOD, "warm-up")  # scipy's imports, not timed
    base = {}
    for rtol in (RTOL, *LOOSE_RTOLS):
        row, res = bench_reference(T, rtol, BASE_METHOD,
                                   f"baseline: railcart.cosim.judge.reference, {BASE_METHOD} rtol {rtol:g}")
        rep.add(K.baseline(rtol), row)
        base[rtol] = res
    row, ref = bench_reference(T, REF_RTOL, REF_METHOD,
                               f"tight reference: railcart.cosim.judge.reference, {REF_METHOD} "
                               f"rtol {REF_RTOL:g}")
    rep.add(K.REFERENCE, row)
    r = ref.to_dict()
    for rtol, res in base.items():
        rep.errors[K.baseline(rtol)] = errors(res.to_dict(), r)
    for h, res in rep.results.items():
        rep.errors[K.key(K.COSIM, h, K.HOT)] = errors(res.to_dict(), r)
    rep.info["events"] = "; ".join(
        [f"reference {_fired(ref.event_times())}", f"baseline {_fired(base[RTOL].event_times())}"]
        + [f"co-simulation {h * 1e3:g} ms {_fired(res.event_times())}" for h, res in rep.results.items()])
    pr.done(f"rtol {RTOL:g}: {rep.rows[K.baseline(RTOL)].wall:.1f} s, tight {row.wall:.1f} s")
    rep.loads["baseline"] = (first, load_average())


def _the_memory(rep: Report, cfg: Config, cosim_dir: Path, pr: Progress) -> None:
    first = load_average()
    mem_runs = [("short", cfg.mem_short, None), ("long", cfg.mem_long, None),
                ("long, recorded every 1 s", cfg.mem_long, 1.0)]
    pr.start(f"memory and cost per simulated second: co-simulation at {cfg.mem_step * 1e3:g} ms in fresh "
             f"processes, {cfg.mem_short:g} s, {cfg.mem_long:g} s, {cfg.mem_long:g} s recorded every 1 s")
    for key, t_end, interval in mem_runs:
        rep.memory[key] = bench_memory(cosim_dir, t_end, cfg.mem_step, interval)
        pr.log(f"{key}: peak RSS {rep.memory[key]['peak_kb'] / 1024:.0f} MB, {rep.memory[key]['wall']:.1f} s")
    pr.done()
    rep.loads["memory"] = (first, load_average())


def _fired(times: dict) -> str:
    return ", ".join(f"{k} at {v:.6g} s" for k, v in times.items())


def child(spec: dict) -> dict:
    """What a child process measures (``python -m railcart.bench --child JSON``)."""
    kind = spec["kind"]
    if kind == "memory":
        return memory_child(spec["t_end"], spec["h"], spec["fmu_dir"], spec.get("interval"))
    if kind == "paths":
        return paths_child(spec)
    if kind == "libcosim":
        return hosts.libcosim_child(spec)
    raise ValueError(f"unknown child kind {kind!r}")

