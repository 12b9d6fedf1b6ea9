"""Sweeps: grids and Monte-Carlo ensembles of simulations on ``dask.distributed``.

:func:`run_sweep` maps a task (a module-level function ``params -> metrics``) over a grid of
parameter dicts and returns one tidy row per run: the inputs, the run's seed, the metrics, the
error and traceback if the run raised (a failed run never stops the sweep), the wall time and the
versions of the software that ran it. :func:`write_parquet` stores the rows as Parquet.

Where it runs (``scheduler``):

* ``None``: the address in ``$REGDYN_SCHEDULER`` if set (``"serial"``, ``"local"`` allowed),
  else this process first, the runs left going to the local cluster once the timed runs say
  they are worth it (:func:`.sweep_cluster.worth_a_cluster`: a small sweep never pays the
  cluster's start and its workers' imports);
* ``"local"``: a local cluster, one single-threaded worker process per core (created on first
  use, shared by later sweeps of the process, closed at exit);
* ``"tcp://host:8786"``: the same call on a running cluster (its workers need regdyn installed
  and, for the experiments' tasks, the repository's ``experiments`` on their path);
* ``"serial"``: in this process, same wrapper, same seeds: a seeded sweep gives the same rows.

On a cluster the runs go in chunks sized from the timed runs (:func:`.sweep_cluster.run_chunks`:
a task per 20 ms run cost a third of the run); the rows come back in grid order all the same.

Each run's seed is ``SeedSequence([seed, index])``'s first word, so it depends on the run's place
in the grid only, not on which worker runs it or when.

Rows are never lost (``path=``): the destination is checked before the first run and every
finished run is journaled beside it until the Parquet file is in place (:mod:`.sweep_journal`
says how, and the two ways back after a failure: ``resume=True`` or :func:`read_journal`).

Column names ``run``, ``seed``, ``error``, ``traceback``, ``wall_s``, ``cpu_s`` and ``v_*`` are
the sweep's own: a grid axis with one of them is refused before any run, and a task that returns
one (or a metric named like an axis, or a metric that is not a scalar) stops the sweep with
:class:`SweepError` naming the metric and the run. A column whose values mix kinds is written
as text (:mod:`.sweep_table`).

The journal and destination live in :mod:`.sweep_journal`, the Parquet tables and row helpers
in :mod:`.sweep_table`; every public name is importable from here.
"""

from __future__ import annotations

import os
import platform
import sys
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from .sweep_cluster import _bar, _client, close_cluster, run_chunks, worth_a_cluster

# re-exported: the sweep's public names stay importable from experiments.sweep
from .sweep_journal import (
    SweepError,
    _check_destination,
    _Journal,
    _resumable,
    journal_path,
    read_journal,
)
from .sweep_table import _plain, failures, read_parquet, same_rows, table, write_parquet

__all__ = [
    "run_sweep",
    "write_parquet",
    "read_parquet",
    "read_journal",
    "journal_path",
    "grid",
    "versions",
    "close_cluster",
    "SweepError",
    "RESERVED",
    "same_rows",
    "failures",
    "table",
]

Task = Callable[[dict[str, Any]], Mapping[str, Any]]

#: columns the sweep writes itself (and every ``v_*`` versions column)
RESERVED = ("run", "seed", "error", "traceback", "wall_s", "cpu_s")


def _reserved(name: str) -> bool:
    return name in RESERVED or name.startswith("v_")


_RESERVED_TEXT = ", ".join(RESERVED) + ", v_*"


def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, (bool, int, float, str))


def grid(**axes: Sequence[Any]) -> list[dict[str, Any]]:
    """The full factorial grid, last axis fastest: ``grid(lam=[10, 20], gamma=[1, 3])``."""
    rows: list[dict[str, Any]] = [{}]
    for name, values in axes.items():
        rows = [{**r, name: v} for r in rows for v in values]
    return rows


@cache
def versions() -> dict[str, str]:
    """Versions of what ran the sweep (a column each in the results)."""
    import casadi
    import pinocchio

    import regdyn

    out = {
        "v_regdyn": getattr(regdyn, "__version__", "?"),
        "v_python": platform.python_version(),
        "v_numpy": np.__version__,
        "v_pinocchio": pinocchio.__version__,
        "v_casadi": casadi.__version__,
    }
    try:
        import dask

        out["v_dask"] = dask.__version__
    except ImportError:  # pragma: no cover - the sweep extra is not installed
        out["v_dask"] = ""
    return out


def run_seed(seed: int, index: int) -> int:
    """The seed of run `index` of a sweep seeded with `seed` (independent of the schedule)."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def _check_metrics(metrics: Any, params: Mapping[str, Any]) -> dict[str, Any]:
    """The task's metrics as plain scalars; SweepError naming the first metric that would
    overwrite a column of the row (the sweep's own or an input) or is not a scalar."""
    if not isinstance(metrics, Mapping):
        raise SweepError(f"the task returned {type(metrics).__name__}, expected a dict of metrics")
    out: dict[str, Any] = {}
    for k, v in metrics.items():
        if not isinstance(k, str):
            raise SweepError(f"metric {k!r}: names must be strings")
        if k.startswith("_"):  # in-memory output (a SimResult...), not written
            out[k] = v
            continue
        if _reserved(k):
            raise SweepError(
                f"metric {k!r} is a column of the sweep itself ({_RESERVED_TEXT}); rename it"
            )
        if k in params:
            raise SweepError(f"metric {k!r} has the name of an input axis; rename it")
        v = _plain(v)
        if not _scalar(v):
            raise SweepError(
                f"metric {k!r}: expected a number, string, bool or None, got {type(v).__name__} "
                "(prefix the name with '_' to keep it in memory only)"
            )
        out[k] = v
    return out


def _one(task: Task, index: int, params: dict[str, Any], seed: int) -> dict[str, Any]:
    """Run one grid point; never raises (the error and traceback go into the row). A task
    whose output does not fit a row (see :func:`_check_metrics`) gets ``_refused`` set: the
    sweep stops on it (:func:`run_sweep`), it is a bug of the task, not an outcome of the run."""
    row: dict[str, Any] = {"run": index, **params, "seed": seed}
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        out = task({**params, "seed": seed})
        try:
            metrics = _check_metrics(out, params)
        except SweepError as exc:
            row["_refused"] = str(exc)
            raise
        row.update(metrics)
        row["error"], row["traceback"] = "", ""
    except Exception as exc:  # recorded, not fatal: the sweep goes on
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["traceback"] = traceback.format_exc()
    row["wall_s"] = time.perf_counter() - t0
    row["cpu_s"] = time.process_time() - c0  # < wall_s: the worker waited for a core
    row.update(versions())
    return row


_RAN: set[str] = set()  # the tasks this process has run (their first run paid a warm-up)


def _chunk(task: Task, items: Sequence[tuple[int, dict[str, Any], int]]
           ) -> tuple[list[dict[str, Any]], bool]:  # fmt: skip
    """Run a chunk of grid points (index, point, seed) in a worker, stopping after a run whose
    output the sweep refuses; (rows, whether the first run was this process's first of
    `task`: its time includes the imports and loads that later runs are spared)."""
    name = f"{getattr(task, '__module__', '')}.{getattr(task, '__qualname__', repr(task))}"
    cold = name not in _RAN
    _RAN.add(name)
    rows = []
    for i, p, s in items:
        rows.append(_one(task, i, p, s))
        if "_refused" in rows[-1]:
            break
    return rows, cold


def _check_points(points: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The grid as plain dicts of scalars; SweepError naming the first bad point and axis."""
    out = []
    for i, p in enumerate(points):
        if not isinstance(p, Mapping):
            raise SweepError(f"grid point {i}: expected a dict of inputs, got {type(p).__name__}")
        row = {}
        for k, v in p.items():
            if not isinstance(k, str) or k.startswith("_"):
                raise SweepError(f"grid point {i}: axis {k!r}: names are strings not starting "
                                 "with '_'")  # fmt: skip
            if _reserved(k):
                raise SweepError(
                    f"grid point {i}: axis {k!r} is a column of the sweep itself "
                    f"({_RESERVED_TEXT}); rename it"
                )
            v = _plain(v)
            if not _scalar(v):
                raise SweepError(f"grid point {i}: axis {k!r}: expected a number, string, bool "
                                 f"or None, got {type(v).__name__}")  # fmt: skip
            row[k] = v
        out.append(row)
    return out


def run_sweep(
    task: Task,
    params: Sequence[Mapping[str, Any]],
    *,
    seed: int = 0,
    scheduler: str | None = None,
    progress: bool = True,
    label: str = "sweep",
    path: str | Path | None = None,
    resume: bool = False,
) -> list[dict[str, Any]]:
    """Run ``task(p | {"seed": s})`` for every grid point p; one row per run, in grid order.

    Args:
        task: a module-level function (workers import it by name) ``dict -> {metric: value}``
            with scalar (None, bool, int, float or string) metrics, none named like an input or
            a sweep column (:data:`RESERVED`, ``v_*``): a task that returns such a metric stops
            the sweep (SweepError naming it and the run); keys starting with ``_`` may hold any
            picklable object (kept in the returned rows, not in the journal or Parquet).
        params: the grid (dicts of scalar inputs), e.g. from :func:`grid`; an axis named like
            a sweep column is refused before any run.
        seed: the sweep's seed (an integer >= 0); run i gets :func:`run_seed` (seed, i).
        scheduler: None (this process, then the local cluster if worth it), ``"local"``
            (local cluster on all cores), an address, or ``"serial"``.
        progress: a progress bar on stderr.
        label: the bar's label.
        path: also write the rows to this Parquet file; checked before the first run, every
            finished row journaled beside it (:func:`journal_path`) until the file is written.
        resume: with `path`, take the rows of an earlier, unfinished run of the same sweep from
            its journal (checked: same seed, grid and inputs) and run only the missing runs.
            Resumed rows lack the ``_`` keys (never journaled). Without it, an existing journal
            is refused (never truncated).

    Returns:
        Rows ``{"run", *inputs, "seed", *metrics, "error", "traceback", "wall_s", "cpu_s",
        "v_*"}``;
        a run that raised has ``error`` set and its metrics absent (None in Parquet).

    Raises:
        SweepError: a bad grid or destination, or an earlier journal (before any run); a task
            whose output does not fit a row; or the Parquet write failed (the message names the
            journal holding the rows and how to get them back; ``.rows`` has them too).
    """
    if scheduler is None:
        scheduler = os.environ.get("REGDYN_SCHEDULER") or None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise SweepError(f"seed: expected an integer >= 0, got {seed!r}")
    seed = int(seed)
    points = _check_points(params)
    seeds = [run_seed(seed, i) for i in range(len(points))]
    rows: list[dict[str, Any] | None] = [None] * len(points)
    dest: Path | None = None
    journal: _Journal | None = None
    back = ""  # how to get the journaled rows back (named in every error after the first run)
    if path is None:
        if resume:
            raise SweepError("resume=True needs path= (the journal lies beside the destination)")
    else:
        dest = _check_destination(path)
        jpath = journal_path(dest)
        header = {"label": label, "seed": seed, "runs": len(points), "destination": str(dest)}
        kept = None
        if resume and os.path.lexists(jpath):
            kept = _resumable(jpath, header, points, seeds)
            for r in kept:
                rows[r["run"]] = r
        journal = _Journal(jpath, header, kept)
        back = (f"run the sweep again with resume=True to run only the missing runs, or "
                f"read_journal({str(jpath)!r}) returns them")  # fmt: skip
    todo = [i for i, r in enumerate(rows) if r is None]
    failed = sum(bool(r["error"]) for r in rows if r is not None)
    done = len(points) - len(todo)

    def collect(batch: list[dict[str, Any]]) -> None:
        """Keep finished rows (one run here, a chunk from a worker) and journal them at once."""
        nonlocal failed, done
        refused = next((r for r in batch if "_refused" in r), None)
        batch = batch[: batch.index(refused)] if refused is not None else batch
        for row in batch:
            rows[row["run"]] = row
        if journal is not None and batch:
            try:
                journal.write(*batch)
            except OSError as exc:
                raise SweepError(
                    f"{label}: appending run {batch[0]['run']} to {journal.path} failed "
                    f"({exc.strerror or exc}); the {done} rows before it are there: {back}",
                    journal.path,
                    [r for r in rows if r is not None],
                ) from None
        for row in batch:
            failed += bool(row["error"])
            done += 1
            if progress:
                _bar(done, len(points), failed, label)
        if refused is not None:  # the task's bug: every later run would have it too
            kept_in = journal.path if journal is not None and done else None
            where = f"; the {done} finished rows are in {kept_in}: {back}" if kept_in else ""
            raise SweepError(f"{label}: run {refused['run']}: {refused['_refused']}{where}",
                             kept_in, [r for r in rows if r is not None])  # fmt: skip

    cpu: list[float] = []  # CPU and wall seconds of the runs done here
    wall: list[float] = []
    try:
        if scheduler in (None, "serial"):  # here: all of it, or until the cluster is worth it
            # one BLAS thread, as in the cluster's workers (MEASURED.md: many threads on a busy
            # 2-core machine are many times slower)
            with threadpool_limits(1, user_api="blas"):
                while todo and not (scheduler is None and worth_a_cluster(cpu, len(todo))):
                    i = todo.pop(0)
                    collect([_one(task, i, points[i], seeds[i])])
                    cpu.append(rows[i]["cpu_s"])
                    wall.append(rows[i]["wall_s"])
        if todo:  # on a cluster, in chunks sized from the runs timed here (if any) and there
            client = _client(scheduler)
            per_run = sum(wall[1:]) / (len(wall) - 1) if len(wall) > 1 else None
            items = [(i, points[i], seeds[i]) for i in todo]
            run_chunks(client, _chunk, task, items, per_run, collect)
            if scheduler not in (None, "local"):
                client.close()
    except BaseException as exc:  # interrupted or a worker lost: the finished rows stay journaled
        if journal is not None:
            journal.close()
            if journal.count == 0:  # nothing kept: no journal to trip the next sweep
                journal.path.unlink(missing_ok=True)
            elif not isinstance(exc, SweepError):
                sys.stderr.write(f"{label}: stopped after {done} of {len(points)} runs; their rows "
                                 f"are in {journal.path}: {back}\n")  # fmt: skip
        raise
    out = [r for r in rows if r is not None]
    if dest is not None and journal is not None:
        journal.close()
        try:
            write_parquet(out, dest, _checked=True, _meta={"label": label, "seed": seed})
        except Exception as exc:
            cause = (str(exc).splitlines() or [""])[0]
            raise SweepError(
                f"{label}: writing {dest} failed ({type(exc).__name__}: {cause}); the "
                f"{len(out)} rows are kept in {journal.path}: {back}",
                journal.path,
                out,
            ) from None
        journal.path.unlink()
    return out
