"""What runs on a Dask worker: the FMUs it is sent, its kept FMU instances, one run of a study.

The driver sends the FMU files' bytes once per worker as a worker plugin (``FMUPlugin``: the
scheduler keeps it and installs it on every worker that joins, also one restarted after a crash),
so a worker needs railcart installed but builds nothing and needs no shared file system. The
worker writes them into a private folder (0o700, removed at teardown), checks their SHA-256 and
keeps one ``fmus.Instances`` pool: every run takes its instances from it and hands them back reset
(fmi2Reset), so the FMUs are instantiated once per worker, not once per run. The driver sends runs in
batches (``run_batch``: k runs in a row on one worker, ``batches``), each run as ``run_one``.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import socket
import tempfile
import threading
import time
from pathlib import Path

from distributed.diagnostics.plugin import WorkerPlugin

from railcart.cosim.engine.fmus import Instances
from railcart.cosim.results.report import FIGURES, summarize
from railcart.cosim.scenarios.scenario import Scenario, ScenarioError
from railcart.system import MODELS

#: statuses a run's row can have: ok, failed (the run or an FMU call failed), invalid (the
#: parameters make no valid scenario). A run interrupted on its worker is not recorded.
STATUSES = ("ok", "failed", "invalid")


class NotRecorded(RuntimeError):
    """A run that did not end on its worker (interrupted there, or the FMUs missing): the driver
    does not record it, so the study runs it again."""


def payload(paths: dict[str, Path]) -> tuple[str, dict[str, bytes]]:
    """(SHA-256 over the FMUs, {model: bytes}) of the FMU files."""
    data = {m: Path(paths[m]).read_bytes() for m in MODELS}
    return digest(data), data


def digest(data: dict[str, bytes]) -> str:
    h = hashlib.sha256()
    for m in sorted(data):
        h.update(m.encode() + b"\0" + hashlib.sha256(data[m]).digest())
    return h.hexdigest()


class _Installed:
    def __init__(self, folder: Path, paths: dict[str, Path]):
        self.folder, self.paths = folder, paths
        self.pool = Instances()
        self.runs = 0


_installed: dict[str, _Installed] = {}
_lock = threading.Lock()


def install(sha: str, data: dict[str, bytes]) -> dict[str, Path]:
    """The FMUs written into a private folder of this process (once per sha); their paths."""
    with _lock:
        if sha in _installed:
            return _installed[sha].paths
        if digest(data) != sha:
            raise ValueError(f"the FMUs sent to this worker do not match their SHA-256 {sha[:12]}")
        folder = Path(tempfile.mkdtemp(prefix="railcart-study-"))  # 0o700
        paths = {}
        for m, blob in data.items():
            p = folder / f"{m}.fmu"
            p.write_bytes(blob)
            paths[m] = p
        _installed[sha] = _Installed(folder, paths)
        return paths


def uninstall(sha: str) -> None:
    with _lock:
        inst = _installed.pop(sha, None)
    if inst is not None:
        inst.pool.close()
        shutil.rmtree(inst.folder, ignore_errors=True)


def pool_stats() -> dict[str, dict[str, int]]:
    """Per installed FMU set (sha prefix): runs done, instances opened, resets, instances kept."""
    with _lock:
        items = list(_installed.items())
    return {sha[:12]: {"runs": i.runs, "opened": i.pool.opened, "resets": i.pool.resets,
                       "kept": i.pool.kept()} for sha, i in items}


class FMUPlugin(WorkerPlugin):
    """Carries the FMUs to every worker of the cluster (installed at setup, removed at teardown).
    Idempotent: registered again (the next study on a cluster kept running), the scheduler keeps
    the one it has and the workers keep their opened instances."""

    idempotent = True

    def __init__(self, sha: str, data: dict[str, bytes]):
        self.sha, self.data = sha, data
        self.name = plugin_name(sha)

    def setup(self, worker=None):
        install(self.sha, self.data)

    def teardown(self, worker=None):
        uninstall(self.sha)


def plugin_name(sha: str) -> str:
    return f"railcart-fmus-{sha[:16]}"


def where() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def dask_setup(worker=None) -> None:
    """At a worker's start (``--preload railcart.study.worker``): import what a run needs, also
    what its first instantiation and summary import on the way (0.1 s of CPU), so that the first
    run of a study does not pay for it."""
    import fmpy.fmi2  # noqa: F401 - an instance
    import fmpy.validation  # noqa: F401 - reading a model description (lxml)
    import numpy.ma  # noqa: F401 - the summary's median

    import railcart.cosim.engine.cstream  # noqa: F401 - the C stream
    import railcart.cosim.engine.master  # noqa: F401 - the master, the schedule
    import railcart.fmi.builder  # noqa: F401 - the FMUs' check
    import railcart.physics.native  # noqa: F401 - the native library's loading


def run_one(sha: str, run_id: int, sc: Scenario, timeout: float | None = None) -> dict:
    """One run of a study on this worker: its figures, status, message and wall time (s).
    timeout: the run's wall-clock limit in s (past it: failed, the message says where it stopped).

    Never raises for a failing run (an FMU error, an invalid value: recorded as failed / invalid);
    raises NotRecorded when the FMUs were not installed here, and for a run interrupted on the
    worker (it is then not recorded and runs again).
    """
    from railcart.cosim.engine.master import run

    with _lock:
        inst = _installed.get(sha)
    if inst is None:
        raise NotRecorded(f"the FMUs {sha[:12]} are not installed on worker {where()} (the plugin "
                           f"{plugin_name(sha)} was not registered)")
    started, cpu = time.perf_counter(), time.process_time()
    row = {"run": run_id, "status": "ok", "message": "", "t_end": math.nan,
           **dict.fromkeys(FIGURES, math.nan)}
    try:
        res = run(sc, fmu_dir=inst.folder, build=False, progress=False, instances=inst.pool, timeout=timeout)
        row["t_end"] = res.t_end
        if res.status == "interrupted":
            raise NotRecorded(f"run {run_id} was interrupted on worker {where()}: {res.message}")
        if not res.ok:
            row.update(status="failed", message=res.message)
        elif len(res) > 1:
            row.update(summarize(res, sc.cart_values()).figures())
        else:
            row.update(status="failed", message=f"the run recorded {len(res)} row: no figures")
    except ScenarioError as exc:
        row.update(status="invalid", message=str(exc))
    except NotRecorded:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of one run is that run's result
        row.update(status="failed", message=f"{type(exc).__name__}: {exc}")
    with _lock:
        inst.runs += 1
    row["wall_time"] = time.perf_counter() - started
    row["cpu_time"] = time.process_time() - cpu  # of the worker process (all its threads)
    row["worker"] = where()
    return row


def run_batch(sha: str, items: list[tuple[int, Scenario]], timeout: float | None = None) -> list[dict]:
    """The runs of a batch, in a row on this worker's kept instances (``run_one`` each): a row
    per run, in order. A run that is not recorded (interrupted here, the FMUs missing) ends the
    batch: it and the runs after it are rows ``{"run": id, "lost": reason}``, run again later.
    timeout: each run's wall-clock limit in s."""
    rows: list[dict] = []
    for k, (run_id, sc) in enumerate(items):
        if k and _cancelled():
            reason = f"its batch was cancelled on worker {where()}"
            return rows + [{"run": i, "lost": reason} for i, _ in items[k:]]
        try:
            rows.append(run_one(sha, run_id, sc, timeout))
        except NotRecorded as exc:
            rows.append({"run": run_id, "lost": str(exc)})
            rows += [{"run": i, "lost": f"not run: its batch stopped at run {run_id} ({exc})"}
                     for i, _ in items[k + 1:]]
            return rows
    return rows


def _cancelled() -> bool:
    """Whether the task this thread runs was cancelled (the driver gave up on it): a batch stops
    early instead of running its remaining runs for nobody. False outside a Dask task."""
    try:
        from distributed import get_worker

        w = get_worker()
        ts = w.state.tasks.get(w.get_current_task())
    except (ValueError, AttributeError, KeyError):
        return False
    return ts is None or ts.state in ("cancelled", "released", "forgotten")
