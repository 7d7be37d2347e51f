"""How a study's runs go to the Dask workers and come back: in batches (``gather``).

A task runs a batch of runs in a row on one worker (``worker.run_batch``, on the instances the
worker keeps), so the scheduler's round trip, the task's bookkeeping and the result's transfer
are paid once per batch, not once per run. The sizes follow guided self-scheduling (``plan``):
a batch takes the remaining runs over ``PER_SLOT`` times the workers' threads, at most
``MAX_BATCH`` and at least one, so the first batches are large and the last ones single runs:
every thread stays busy and no worker is left with a long batch when the others are done.
Batches are submitted largest first (Dask runs them in that order). Rows come back as each
batch finishes (the caller records them at once); a batch lost with its worker is run again by
Dask, and one whose worker dies each time is split into single runs, so only the run that kills
its worker is recorded as failed. Used by ``railcart sweep`` and ``railcart optimize``.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterator

from railcart.cosim.scenarios.scenario import Scenario

PER_SLOT = 2  # batches per worker thread at each moment (the remaining runs over this many)
MAX_BATCH = 8  # runs per batch at most: an interrupted batch's runs are run again (lost work only)


def slots(client) -> int:
    """Threads of the client's workers (at least 1: a scheduler without workers yet)."""
    try:
        workers = client.scheduler_info().get("workers", {})
    except Exception:  # noqa: BLE001 - the batches only get smaller
        return 1
    return max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))


def plan(n: int, threads: int, per_slot: int = PER_SLOT, most: int = MAX_BATCH) -> list[int]:
    """Batch sizes (largest first) for n runs on ``threads`` worker threads; they sum to n."""
    for name, value, least in (("runs", n, 0), ("threads", threads, 1), ("per_slot", per_slot, 1),
                               ("most", most, 1)):
        if not isinstance(value, int) or value < least:
            raise ValueError(f"batch plan: {name} = {value!r}, must be an integer >= {least}")
    sizes, left = [], n
    while left:
        size = min(most, max(1, left // (threads * per_slot)))
        sizes.append(size)
        left -= size
    return sizes


def gather(client, sha: str, items: list[tuple[int, Scenario]], prefix: str,
           note: Callable[[str], None] = lambda m: None,
           timeout: float | None = None) -> Iterator[tuple[int, dict | None]]:
    """Run ``items`` ((id, scenario)) on the client's workers (the FMU plugin of ``sha``
    registered); yield (id, row) as each batch finishes, row None for a run not recorded (its
    worker or the scheduler lost, interrupted there: ``note`` gets the reason). On the way out
    (also Ctrl-C, or the caller stopping early), the batches not finished are cancelled.
    timeout: each run's wall-clock limit in s (``worker.run_one``)."""
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    from . import worker

    token = uuid.uuid4().hex[:8]
    sizes = plan(len(items), slots(client))
    futures: dict = {}
    start = 0
    for k, size in enumerate(sizes):
        batch = items[start:start + size]
        start += size
        key = f"{prefix}-{token}-runs-{batch[0][0]}-{batch[-1][0]}"
        futures[client.submit(worker.run_batch, sha, batch, timeout, key=key, pure=False,
                              priority=len(sizes) - k)] = batch
    done = as_completed(list(futures))
    try:
        for fut in done:
            batch = futures.pop(fut)
            if fut.status == "finished":
                rows = fut.result()
                fut.release()
                for row in rows:
                    if "lost" in row:
                        note(f"run {row['run']}: {row['lost']}")
                        yield row["run"], None
                    else:
                        yield row["run"], row
                continue
            exc = fut.exception() if fut.status == "error" else None
            fut.release()
            if isinstance(exc, KilledWorker) and len(batch) > 1:  # find the run that kills its worker
                note(f"runs {batch[0][0]}-{batch[-1][0]}: their worker died each time it ran them: "
                     "run again one by one")
                for run_id, sc in batch:
                    f = client.submit(worker.run_batch, sha, [(run_id, sc)], timeout, pure=False,
                                      priority=len(sizes) + 1, key=f"{prefix}-{token}-run-{run_id}-alone")
                    futures[f] = [(run_id, sc)]
                    done.add(f)
                continue
            for run_id, _sc in batch:
                if exc is None:  # cancelled: the scheduler is gone
                    yield run_id, None
                elif isinstance(exc, worker.NotRecorded):
                    note(f"run {run_id}: {exc}")
                    yield run_id, None
                elif isinstance(exc, KilledWorker):
                    yield run_id, {"status": "failed",
                                   "message": f"the run's worker died each time it ran it: {exc}"}
                else:
                    yield run_id, {"status": "failed", "message": f"{type(exc).__name__}: {exc}"}
    finally:
        if futures:
            client.cancel(list(futures))
