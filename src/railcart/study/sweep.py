"""Running a study on Dask: ``sweep(study)`` (``railcart.sweep``, ``railcart sweep STUDY``).

The driver (this process) reads the study, builds the FMUs if needed (only here), sends them to
the workers as a plugin, submits the runs not yet recorded in batches (``batches``: a task runs
several in a row on one worker) and writes each result into the study's Parquet dataset as its
batch arrives (``store``). A run that fails is a row with its status
and message; a run lost with its worker is run again by Dask elsewhere (one that kills workers
three times is recorded as failed); Ctrl-C, a killed scheduler or a killed driver leave every
recorded row in place and the same call resumes with the runs not recorded.
"""

from __future__ import annotations

import logging
import math
import os
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from railcart.cosim.results.report import FIGURES
from railcart.cosim.scenarios.scenario import output_file
from railcart.files import IMAGES, OutputError, check_folder, check_outputs

from . import spec
from .spec import Study, StudyError


def load_study(study: str | Path | dict | Study) -> Study:
    """A Study from a Study, a study file (path or shipped name) or a dict in the file's format."""
    if isinstance(study, Study):
        return study
    if isinstance(study, dict):
        return spec.parse(study, Path(f"<study {study.get('name', 'dict')}>"))
    return spec.load(study)


def study_folder(st: Study, output: str | Path | None = None) -> Path:
    """The study's folder: output, else out/studies/<name>."""
    if output is not None:
        return Path(output)
    from railcart import paths

    return output_file(paths.output_dir() / "studies", st.name, "")


#: s to wait for a TCP connection to a scheduler given by its address, and for its Dask handshake
CONNECT_TIMEOUT = 5.0
CLIENT_TIMEOUT = 10.0


def sweep(study: str | Path | dict | Study, *, output: str | Path | None = None, scheduler: Any = None,
          workers: int | None = None, fresh: bool = False, fmu_dir: str | Path | None = None,
          progress: bool | str | None = None, plots: bool = True, log=print, overwrite: bool = False,
          timeout: float | None = None):
    """Run a study; returns its table (pandas DataFrame, one row per run, sorted by run).

    study: a study file or a shipped study's name (examples/studies/), a dict in the file's
    format, or a ``spec.Study``. output: the study's folder (default out/studies/<name>): the
    Parquet dataset ``runs.parquet``, ``summary.txt``, ``summary.json`` and the PNG plots.
    scheduler: None starts a LocalCluster of ``workers`` processes (default one per core) for
    this call; else the address of a running scheduler (``tcp://host:8786``), a
    ``distributed.Client`` or a cluster object. Runs already recorded in output are not run
    again; fresh=True discards them first. progress: None shows a bar when stderr is a terminal.
    Before anything runs, the folder and its files are checked as ``railcart.files`` says (never
    the study file or its base scenario, an existing file only if railcart wrote it, unless
    overwrite) and a scheduler's address is tried (StudyError within seconds if unreachable).
    A plot that cannot be written is a warning: the results are safe by then.

    The DataFrame's ``attrs``: folder, ran (runs done by this call), recorded_before, files,
    summary (the JSON summary), instances (per worker: instances opened and resets).
    """
    import pandas as pd  # noqa: F401 - the return type; fail early when it is missing

    st = load_study(study)
    folder = study_folder(st, output)
    _check_outputs(st, folder, plots, overwrite)
    if isinstance(scheduler, str):
        reach(scheduler)
    from .store import Store

    store = Store(folder, st, fresh=fresh, log=log)
    from . import rerun

    rerun.write_base(st, folder)  # what the simulate lines of the runs start from, when --set cannot
    before = len(store.done)
    todo = [r for r in st.runs if r.id not in store.done]
    log(f"study {st.name}: {len(st.runs)} runs ({describe_design(st)}), base scenario "
        f"{st.base.path.name if st.base.path else st.base.name}; "
        + (f"{before} recorded in {store.data}, {len(todo)} to run" if before else f"writing into {folder}"))
    for note in st.notes:
        log(f"  note: {note}")
    _log_lines(st, todo, folder, log)
    started = time.perf_counter()
    try:
        ran, instances = 0, {}
        for r in [r for r in todo if r.scenario is None]:  # sampled values no scenario accepts
            store.add(row_of(r, {"status": "invalid", "message": r.problem, "wall_time": 0.0, "worker": ""}))
            ran += 1
        todo = [r for r in todo if r.scenario is not None]
        if todo:
            from . import worker

            sha, data = worker.payload(spec.study_fmus(st, fmu_dir, log))
            with _client(scheduler, workers, log) as client:
                n, lost, instances = _run(client, st, todo, store, sha, data, progress, log, timeout)
                ran += n
            if lost:
                store.flush()
                raise StudyError(
                    f"{lost} run(s) did not finish (their worker or the scheduler was lost); "
                    f"{len(store.done)} of {len(st.runs)} runs are recorded in {store.data}: run the same "
                    "command again to run the others")
        store.flush()
        complete = len(store.done) == len(st.runs)
        if complete:
            store.compact()
        df = store.read()
        from . import analysis

        summary = analysis.summary(st, df, instances)
        try:
            files = analysis.write(summary, folder)
        except OutputError as exc:
            raise OutputError(f"{exc} (the runs are recorded in {store.data})") from exc
        if plots and len(df):
            from . import plots as study_plots

            try:
                files += study_plots.make(st, df, folder, summary)
            except Exception as exc:  # noqa: BLE001 - the data are safe: a figure is no reason to fail
                log(f"  warning: the plots were not all written: {exc}; the results are in {store.data} "
                    f"and {folder / 'summary.json'}")
    except KeyboardInterrupt:
        store.flush()
        log(f"\n  interrupted: {len(store.done)} of {len(st.runs)} runs recorded in {store.data}; "
            "the same command resumes")
        raise
    wall = time.perf_counter() - started
    for line in analysis.lines(summary):
        log(f"  {line}")
    log(f"  {ran} run(s) in {wall:.1f} s by this call" + ("" if complete else
        f"; {len(st.runs) - len(store.done)} not recorded yet: the same command resumes"))
    log("  files: " + ", ".join(str(f) for f in [store.data, *files]))
    df.attrs.update(folder=str(folder), ran=ran, recorded_before=before, files=[str(f) for f in files],
                    summary=summary, instances=instances)
    return df


def _check_outputs(st: Study, folder: Path, plots: bool, overwrite: bool) -> None:
    """The study's folder and the files it gets, by the rules of railcart.files (OutputError)."""
    inputs = [("the study being run", st.path), ("its base scenario", st.base.path)]
    check_folder(folder, "output folder", inputs)
    check_folder(folder / "runs.parquet", "", inputs)
    kinds = {folder / "study.json": ("json",), folder / "summary.txt": ("txt",),
             folder / "summary.json": ("json",), folder / "base.toml": ("toml",)}
    if plots:
        from .plots import names

        kinds.update({folder / n: IMAGES for n in names(st)})
    check_outputs(list(kinds), inputs, overwrite, kinds)


#: the runs to run whose simulate line the sweep prints (all of them are in runs.parquet)
LINES_SHOWN = 10


def _log_lines(st: Study, todo: list, folder: Path, log) -> None:
    """The railcart simulate lines of the first LINES_SHOWN runs to run; where the others are."""
    from .rerun import BASE_FILE, simulate_line

    for r in todo[:LINES_SHOWN]:
        line = simulate_line(st, r, folder / BASE_FILE)
        if line:
            log(f"  run {r.id}: {line}")
    if len(todo) > LINES_SHOWN:
        log(f"  ... the line of every run is in the column simulate of {folder / 'runs.parquet'}; "
            "railcart sweep STUDY --run N reruns run N alone")


def reach(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """StudyError, within about timeout s, unless a Dask scheduler answers at address (tcp:// or
    tls://host:port, port 8786 by default): the TCP connection opens and, for tcp://, the first
    bytes the scheduler sends unasked (the length of its handshake) arrive and are plausible.
    (dask's Client waits longer than its timeout when something accepts but stays silent, and
    reads another server's bytes as a length: MemoryError.)"""
    import socket

    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
        host, port = parse_host_port(location, default_port=8786)
    except (ValueError, TypeError) as exc:
        raise StudyError(f"scheduler {address!r}: not the address of a Dask scheduler ({exc}); give one "
                         "such as tcp://10.0.0.5:8786") from None
    if scheme not in ("tcp", "tls"):
        return
    hint = "is it the address `dask scheduler` printed, and is its port open to this machine?"
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            head = b""
            if scheme == "tcp":
                sock.settimeout(timeout)
                while len(head) < 8:
                    chunk = sock.recv(8 - len(head))
                    if not chunk:
                        break
                    head += chunk
    except TimeoutError:
        raise StudyError(f"scheduler {address}: no Dask scheduler answers there within {timeout:g} s; "
                         + hint) from None
    except OSError as exc:
        raise StudyError(f"scheduler {address}: cannot be reached: {exc.strerror or exc}; {hint}") from None
    if scheme == "tcp" and not (len(head) == 8 and 0 < int.from_bytes(head, "little") < 1 << 20):
        raise StudyError(f"scheduler {address}: something answers there, but not a Dask scheduler "
                         f"(it sent {head!r}); {hint}")


def describe_design(st: Study) -> str:
    if st.kind in ("grid", "cases"):
        axes = [f"{len(st.cases)} cases"] if st.cases else []
        axes += [f"{n} ({len(v)})" for n, v in st.grid.items()]
        return ("grid over " if st.grid else "") + " x ".join(axes)
    what = "Monte Carlo" if st.kind == "monte_carlo" else "Sobol/Saltelli"
    return f"{what}, {st.samples} samples, seed {st.seed}, over {', '.join(st.distributions)}"


def row_of(r: spec.Run, result: dict) -> dict:
    base = {"run": r.id, "case": r.case, **r.values, "t_end": math.nan, **dict.fromkeys(FIGURES, math.nan)}
    return {**base, **result, "run": r.id}


@contextmanager
def _sigint_ignored():
    """SIGINT ignored meanwhile (in the main thread): processes started then ignore it too."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


#: what every worker of a LocalCluster imports as it starts (dask's ``preload``, whose
#: ``dask_setup`` imports the run's modules: the master, fmpy, numpy), while the driver reads the
#: study and sends the FMUs, instead of at each worker's first run; a cluster of one's own:
#: ``dask worker --preload railcart.study.worker``
PRELOAD = ["railcart.study.worker"]


#: dask settings of the LocalCluster a study starts: on 2 cores every periodic wake-up of a
#: worker, of its nanny or of the scheduler (both in the driver) takes CPU from a run. Off: the
#: workers' statistical profiler (a stack sample every 10 ms: 15 % of a run's CPU); rarer: the
#: event-loop tick (20 ms), the system monitor (0.5 s, also reads /proc/diskstats), the memory
#: monitor of each worker and nanny (0.1 s; 1 s still stops a worker past its memory limit).
#: (The heartbeat's interval, 0.5 s for a few workers, is the scheduler's to set.)
CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.system-monitor.disk": False,
    "distributed.worker.memory.monitor-interval": "1s",
}


def local_cluster(n: int):
    """A LocalCluster of n worker processes of one thread each (``PRELOAD``, ``CLUSTER_CONFIG``),
    ignoring SIGINT: Ctrl-C stops the driver, which closes them."""
    import dask
    from distributed import LocalCluster

    with _sigint_ignored(), dask.config.set(CLUSTER_CONFIG):
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                            silence_logs=logging.ERROR, preload=PRELOAD)


@contextmanager
def _client(scheduler, workers: int | None, log):
    from distributed import Client

    if scheduler is None:
        n = int(workers or os.cpu_count() or 1)
        t0 = time.perf_counter()
        cluster = local_cluster(n)
        client = Client(cluster)
        log(f"  LocalCluster of {n} worker process(es) started in {time.perf_counter() - t0:.1f} s")
        try:
            yield client
        finally:
            client.close()
            cluster.close()
        return
    if isinstance(scheduler, Client):
        yield scheduler
        return
    address = getattr(scheduler, "scheduler_address", scheduler)
    try:
        client = Client(address, timeout=f"{CLIENT_TIMEOUT:g}s")
    except Exception as exc:  # noqa: BLE001 - a timeout, or another server's bytes read as Dask's
        why = f"{type(exc).__name__}: {exc}"
        raise StudyError(f"scheduler {address}: no Dask scheduler answers there within {CLIENT_TIMEOUT:g} s "
                         f"({why[:200]}); is it the address `dask scheduler` printed?") from None
    n = len(client.scheduler_info().get("workers", {}))
    log(f"  scheduler {address}: {n} worker(s)")
    try:
        yield client
    finally:
        client.close()


def _run(client, st: Study, todo: list[spec.Run], store, sha: str, data: dict, progress, log,
         timeout: float | None = None):
    """Submit the runs (in batches: ``batches``), record each result as it arrives; (runs
    recorded, runs lost, pool stats). timeout: each run's wall-clock limit in s (a run past it is
    recorded as failed, with the reason)."""
    from . import batches, worker

    client.register_plugin(worker.FMUPlugin(sha, data), name=worker.plugin_name(sha))
    runs = {r.id: r for r in todo}
    failed = store.failed  # rows recorded with a status other than ok (also before this call)
    bar = _bar(progress, st, len(store.done), failed)
    recorded = lost = 0
    try:
        for run_id, row in batches.gather(client, sha, [(r.id, r.scenario) for r in todo],
                                          f"railcart-{st.name}-{st.fingerprint()[:12]}",
                                          note=lambda m: log(f"  note: {m}"), timeout=timeout):
            if row is None:
                lost += 1
                continue
            store.add(row_of(runs[run_id], row))
            recorded += 1
            failed = store.failed
            if bar is not None:
                bar.set_postfix_str(f"{failed} failed", refresh=False)
                bar.run = run_id, row.get("status", "ok"), failed  # (for JSON lines: which run finished)
                bar.update(1)
    finally:
        store.flush()
        if bar is not None:
            bar.close()
    stats = {}
    if not lost:
        try:
            stats = {addr: s.get(sha[:12], {}) for addr, s in client.run(worker.pool_stats).items()}
        except Exception:  # noqa: BLE001 - only a report
            stats = {}
    return recorded, lost, stats


def _bar(progress, st: Study, done: int, failed: int):
    """A tqdm bar of the runs (progress None: on a terminal; True or "bar": always), JSON lines
    ("json": ``railcart.cosim.engine.watch.StudyLines`` on stderr) or None (False, "none")."""
    if progress is False or progress == "none":
        return None
    if progress == "json":
        from railcart.cosim.engine.watch import StudyLines

        return StudyLines("study", st.name, len(st.runs), done, failed)
    from tqdm import tqdm

    bar = tqdm(total=len(st.runs), initial=done, desc=st.name, unit="run", disable=None if progress is None
               else False, bar_format="{desc}: {percentage:3.0f}%|{bar}| {n}/{total} runs, {postfix} "
                                      "[{elapsed}<{remaining}]")
    bar.set_postfix_str(f"{failed} failed", refresh=False)
    return bar
