"""Where a sweep's runs go: the shared local cluster, a remote one, or this process.

:func:`experiments.sweep.run_sweep` with no scheduler (and no ``$REGDYN_SCHEDULER``) runs the
grid here first and hands what is left to the local cluster only when the runs it has timed
say the rest would take long enough here to pay for the cluster (:func:`worth_a_cluster`).
Measured (issue 24, 2-core machine): starting the cluster and importing the experiment into
its workers cost 3-5 s (9 s under load), while the case study's 166 runs take 2.5-3 s of CPU
in all and the PUMA payload sweeps' 61 runs 4.5 s, whose 127 MB of SimResults the cluster
also has to ship back. Which process runs a point changes nothing in its row: its seed is
fixed by its place in the grid (:func:`experiments.sweep.run_seed`).
"""

from __future__ import annotations

import atexit
import os
import sys
from collections.abc import Sequence
from typing import Any

__all__ = ["close_cluster", "worth_a_cluster", "cluster_running"]

_CLIENT: Any = None

#: projected in-process seconds (CPU) of the runs left above which the local cluster takes
#: them: the cluster not started yet / already running (then only its workers' imports remain)
START_COST_S = 10.0
WARM_COST_S = 3.0
#: CPU seconds of a sweep's first run in a process that are not the run's own (imports, the
#: generated code's load; measured 0.05-0.1 s for the case study and the PUMA sweeps)
WARM_UP_S = 0.25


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
    from distributed import Client, LocalCluster

    if scheduler not in (None, "local"):
        return Client(scheduler)
    if _CLIENT is None:
        cluster = LocalCluster(
            n_workers=os.cpu_count() or 1,
            threads_per_worker=1,  # the plant and generated code are not shared across threads
            processes=True,
            dashboard_address=":0",  # a free port: other clusters may hold 8787
            # one BLAS thread per worker: multi-threaded OpenBLAS on a busy 2-core machine is
            # many times slower (MEASURED.md)
            env={"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"},
        )
        _CLIENT = Client(cluster)
        atexit.register(close_cluster)
    return _CLIENT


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
