"""Where a sweep's runs go: the shared local cluster, a remote one, or this process.

:func:`experiments.sweep.run_sweep` with no scheduler (and no ``$REGDYN_SCHEDULER``) runs the
grid here first and hands what is left to the local cluster only when the runs it has timed
say the rest would take long enough here to pay for the cluster (:func:`worth_a_cluster`).
Measured (issue 24, 2-core machine): starting the cluster and importing the experiment into
its workers cost 3-5 s (9 s under load), while the case study's 166 runs take 2.5-3 s of CPU
in all and the PUMA payload sweeps' 61 runs 4.5 s, whose 127 MB of SimResults the cluster
also has to ship back. Which process runs a point changes nothing in its row: its seed is
fixed by its place in the grid (:func:`experiments.sweep.run_seed`).

On a cluster the runs go in chunks (:func:`run_chunks`): a task per run cost ~7 ms of CPU
over the scheduler, client and worker (measured, 2-core machine), a third of a 20 ms
case-study run. Chunks are sized from the timed runs, largest first (guided scheduling), so
that each task takes at least :data:`MIN_TASK_S` and the workers finish together.
"""

from __future__ import annotations

import atexit
import ctypes
import math
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

__all__ = [
    "close_cluster",
    "keep_freed_memory",
    "worth_a_cluster",
    "cluster_running",
    "warm_workers",
    "chunk_size",
    "run_chunks",
]

_CLIENT: Any = None

#: projected in-process seconds (CPU) of the runs left above which the local cluster takes
#: them: the cluster not started yet / already running (then only its workers' imports remain)
START_COST_S = 10.0
WARM_COST_S = 3.0
#: CPU seconds of a sweep's first run in a process that are not the run's own (imports, the
#: generated code's load; measured 0.05-0.1 s for the case study and the PUMA sweeps)
WARM_UP_S = 0.25
#: a task (a chunk of runs) takes at least this many seconds, so that the per-task cost
#: (~7 ms of CPU) stays a few per cent, and at most MAX_TASK_S, so that the last one does not
#: keep one core busy alone for long. Fewer, larger tasks leave the client and scheduler less
#: to do beside the workers on a 2-core machine: 14 alternating rounds of the 200-run bench,
#: median 1.71-1.83x over serial with 0.1 / 0.5 s and GUIDE = 4, 1.92-1.94x with these
MIN_TASK_S = 0.2
MAX_TASK_S = 1.0
#: a chunk takes at most 1 / (GUIDE x workers) of the runs not handed out yet
GUIDE = 2
#: glibc's malloc keeps up to 64 MiB of freed memory at the top of its heap, and serves blocks
#: up to 32 MiB from the heap (its defaults: 128 KiB, raised as mmap-ed blocks are freed). A
#: simulated run's logs and temporaries (about 4 MB for 2 s of puma4) were handed back to the
#: system at its end and page-faulted in again by the next run: 1,000 faults per run, 5-10 us
#: each on this VM; a process fell into that state or not by chance (a worker's 100 runs took
#: 1.3 or 2.4 s in the same round). With these: 30-40 faults per 100 runs in every process.
KEEP_FREED = {"MALLOC_TRIM_THRESHOLD_": 64 << 20, "MALLOC_MMAP_THRESHOLD_": 32 << 20}
_MALLOPT = {"MALLOC_TRIM_THRESHOLD_": -1, "MALLOC_MMAP_THRESHOLD_": -3}  # M_TRIM_, M_MMAP_


def keep_freed_memory() -> bool:
    """Set :data:`KEEP_FREED` in this process (glibc's ``mallopt``; a process forked from it
    inherits the setting): for a process that runs many simulations one after another (the
    sweep's workers get it at their start). Process-wide, so regdyn's entry points call it
    (``make figures``, the benches), never a library function. False where the C library has
    no ``mallopt`` (macOS) or refuses the values."""
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError, TypeError):  # no C library by that name (Windows: None)
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return all([mallopt(_MALLOPT[k], v) == 1 for k, v in KEEP_FREED.items()])


#: the local cluster's daemons, slowed where only the dashboard (not installed here) or a
#: warning would notice: idle, the scheduler, nannies and workers took 0.10-0.13 of a core
#: with dask's defaults (50 ticks/s per process, a 100 Hz profiler per worker), 0.015-0.017
#: with these (measured in the same run, 2-core machine)
#: The workers start with :data:`KEEP_FREED` in place of dask's MALLOC_TRIM_THRESHOLD_=65536,
#: which hands freed memory back to the system at 64 KiB (stop 28, 20 alternating rounds of
#: the 200-run bench: median speed-up over serial 1.85x with dask's, 2.02x with glibc's own).
QUIET = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.nanny.pre-spawn-environ": {
        "OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1,
        **{k: str(v) for k, v in KEEP_FREED.items()},  # read by glibc at the worker's start
    },
}  # fmt: skip


def cluster_running() -> bool:
    """Whether this process holds the shared local cluster."""
    return _CLIENT is not None


def worth_a_cluster(cpu_s: Sequence[float], left: int, cores: int | None = None) -> bool:
    """Whether the `left` runs still to do should go to the local cluster, given the CPU
    seconds of the runs done in this process so far.

    A run's cost is the mean of the runs after the first, or with one run timed the first's
    less :data:`WARM_UP_S` (so that one 3 s run is enough to decide, a 0.1 s one is not).
    Never with no run timed, one core, or fewer than two runs left; else when ``left x cost``
    exceeds :data:`START_COST_S` (:data:`WARM_COST_S` once the cluster is running)."""
    cores = (os.cpu_count() or 1) if cores is None else cores
    if not cpu_s or cores < 2 or left < 2:
        return False
    if len(cpu_s) == 1:
        per_run = max(cpu_s[0] - WARM_UP_S, 0.0)
    else:
        per_run = sum(cpu_s[1:]) / (len(cpu_s) - 1)
    return left * per_run > (WARM_COST_S if cluster_running() else START_COST_S)


def _client(scheduler: str | None) -> Any:
    """The shared local cluster (scheduler None or "local") or a client of the cluster at
    `scheduler`."""
    global _CLIENT
    import dask
    from distributed import Client, LocalCluster

    if scheduler not in (None, "local"):
        return Client(scheduler)
    if _CLIENT is None:
        with dask.config.set(QUIET):  # read when the daemons start (the nannies pass it on)
            cluster = LocalCluster(
                n_workers=os.cpu_count() or 1,
                threads_per_worker=1,  # the plant and generated code are not shared by threads
                processes=True,
                dashboard_address=":0",  # a free port: other clusters may hold 8787
                # one BLAS thread per worker: multi-threaded OpenBLAS on a busy 2-core machine
                # is many times slower (MEASURED.md)
                env={"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"},
            )
            _CLIENT = Client(cluster)
        atexit.register(close_cluster)
    return _CLIENT


def _slots(client: Any) -> int:
    return max(1, sum(client.nthreads().values()))


def warm_workers(task: Callable[[dict[str, Any]], Any], point: dict[str, Any],
                 scheduler: str | None = "local") -> int:  # fmt: skip
    """Run ``task(point)`` once in every worker of the cluster (`scheduler` as in
    :func:`experiments.sweep.run_sweep`; the local one started if needed), the result dropped,
    so that the runs timed next do not pay the imports and the generated code's first load.

    Returns:
        The number of workers warmed.
    """
    client = _client(scheduler)
    workers = list(client.nthreads())
    futures = [client.submit(task, dict(point), workers=[w], allow_other_workers=False,
                             pure=False) for w in workers]  # fmt: skip
    client.gather(futures)
    if scheduler not in (None, "local"):
        client.close()
    return len(workers)


def chunk_size(left: int, slots: int, per_run_s: float | None) -> int:
    """Runs in the next chunk, with `left` runs not handed out yet, `slots` worker threads and
    runs of `per_run_s` seconds (None: not timed yet, one run per task until they are).

    ``left / (GUIDE x slots)``, kept within :data:`MIN_TASK_S` and :data:`MAX_TASK_S` of work."""
    if per_run_s is None or left < 1:
        return min(1, left)
    per_run_s = max(per_run_s, 1e-4)
    lo = math.ceil(MIN_TASK_S / per_run_s)
    hi = max(lo, int(MAX_TASK_S / per_run_s))
    return max(1, min(left, hi, max(lo, math.ceil(left / (GUIDE * slots)))))


def run_chunks(
    client: Any,
    chunk: Callable[..., tuple[list[dict[str, Any]], bool]],
    task: Callable[[dict[str, Any]], Any],
    items: Sequence[tuple[int, dict[str, Any], int]],
    per_run_s: float | None,
    collect: Callable[[list[dict[str, Any]]], None],
) -> None:
    """Run `items` (index, point, seed), in order, on the cluster of `client` in chunks of
    :func:`chunk_size`; ``collect(rows)`` gets each chunk's rows as it finishes.

    ``chunk(task, items) -> (rows, cold)`` runs one chunk in a worker (`cold`: its first row
    paid the worker's first run of `task`). Two tasks per worker thread are in flight, so a
    worker never waits for the scheduler; each new chunk is sized from the wall times of the
    warm runs so far (`per_run_s`, the runs timed in this process, until there are some; wall,
    not CPU: a run may wait for a subprocess or a file)."""
    from distributed import as_completed

    slots = _slots(client)
    left = list(items)
    warm: list[float] = []

    def submit() -> Any:
        est = sum(warm) / len(warm) if warm else per_run_s
        k = chunk_size(len(left), slots, est)
        part = left[:k]
        del left[:k]
        return client.submit(chunk, task, part, pure=False)

    flight = as_completed(with_results=True)
    for _ in range(2 * slots):
        if left:
            flight.add(submit())
    for _, (rows, cold) in flight:
        warm += [r["wall_s"] for r in rows[int(cold) :]]
        if left:
            flight.add(submit())
        collect(rows)


def close_cluster() -> None:
    """Close the shared local cluster (a later sweep starts a new one)."""
    global _CLIENT
    if _CLIENT is not None:
        cluster = _CLIENT.cluster
        _CLIENT.close()
        if cluster is not None:
            cluster.close()
        _CLIENT = None


def _bar(done: int, total: int, failed: int, label: str) -> None:
    """A text progress bar on stderr (redrawn on a terminal, every 10 % into a log)."""
    width = 30
    k = width * done // max(total, 1)
    tty = sys.stderr.isatty()
    if not tty and done != total and (10 * done // total) == (10 * (done - 1) // total):
        return
    sys.stderr.write(
        ("\r" if tty else "")
        + f"{label} [{'#' * k}{'.' * (width - k)}] {done}/{total}"
        + (f", {failed} failed" if failed else "")
        + ("\n" if done == total or not tty else "")
    )
    sys.stderr.flush()
