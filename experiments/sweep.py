"""Sweeps: grids and Monte-Carlo ensembles of simulations on ``dask.distributed``.

:func:`run_sweep` maps a task (a module-level function ``params -> metrics``) over a grid of
parameter dicts and returns one tidy row per run: the inputs, the run's seed, the metrics, the
error and traceback if the run raised (a failed run never stops the sweep), the wall time and the
versions of the software that ran it. :func:`write_parquet` stores the rows as Parquet.

Where it runs (``scheduler``):

* ``None``: the address in ``$REGDYN_SCHEDULER`` if set (``"serial"`` allowed), else a local
  cluster, one single-threaded worker process per core (created on first use, shared by later
  sweeps of the process, closed at exit);
* ``"tcp://host:8786"``: the same call on a running cluster (its workers need regdyn installed
  and, for the experiments' tasks, the repository's ``experiments`` on their path);
* ``"serial"``: in this process, same wrapper, same seeds: a seeded sweep gives the same rows.

Each run's seed is ``SeedSequence([seed, index])``'s first word, so it depends on the run's place
in the grid only, not on which worker runs it or when.

Rows are never lost (``path=``):

* the destination is checked before the first run: not a folder, its folder exists and takes a
  file, and an existing file there must be a Parquet file a sweep wrote (its metadata or its
  columns say so): a sweep never writes over a file it did not create (an input, notes, ...);
* every finished run is appended to a journal beside it, ``<path>.journal.jsonl`` (one JSON line
  per row, flushed and fsynced), so a crash, an interrupt or a failed write keeps what was done.
  The journal is removed once the Parquet file is in place (written to a temporary file, then
  renamed: a reader never sees half a table);
* a write that fails raises :class:`SweepError` naming the journal and the two ways back: the
  same call with ``resume=True`` runs only the missing runs and writes the file;
  :func:`read_journal` returns the rows. A later sweep never truncates a journal it finds.

Column names ``run``, ``seed``, ``error``, ``traceback``, ``wall_s``, ``cpu_s`` and ``v_*`` are
the sweep's own: a grid axis with one of them is refused before any run, and a task that returns
one (or a metric named like an axis, or a metric that is not a scalar) stops the sweep with
:class:`SweepError` naming the metric and the run. Inputs and metrics are scalars (None, bool,
int, float, str); a column whose values mix kinds (a float in one row, a string in another; a
bool and a number) is written to Parquet as text, ``str(v)`` in every row, and listed under
``as_text`` in the file's metadata (the returned rows keep the values).
"""

from __future__ import annotations

import atexit
import json
import os
import platform
import sys
import tempfile
import time
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from regdyn.outputs import OutputError, check_destination, write_file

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
]

Task = Callable[[dict[str, Any]], Mapping[str, Any]]
_CLIENT: Any = None

#: columns the sweep writes itself (and every ``v_*`` versions column)
RESERVED = ("run", "seed", "error", "traceback", "wall_s", "cpu_s")
_META_KEY = b"regdyn.sweep"  # Parquet schema metadata: marks a file a sweep wrote
_JOURNAL_TAG = "regdyn_sweep_journal"


class SweepError(ValueError):
    """A sweep that cannot start, or whose rows could not be written (one-line message).

    Attributes:
        journal: the journal that keeps the finished rows (None when nothing ran).
        rows: the finished rows, in grid order (empty when nothing ran).
    """

    def __init__(self, msg: str, journal: Path | None = None, rows: Sequence[Any] = ()) -> None:
        super().__init__(msg)
        self.journal = journal
        self.rows = list(rows)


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


def _plain(v: Any) -> Any:
    """numpy scalars -> Python scalars (Parquet columns of one type)."""
    if isinstance(v, np.generic):
        return v.item()
    return v


def _client(scheduler: str | None) -> Any:
    """The shared local cluster (scheduler None) or a client of the cluster at `scheduler`."""
    global _CLIENT
    from distributed import Client, LocalCluster

    if scheduler is not None:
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


def journal_path(path: str | Path) -> Path:
    """The journal of a sweep written to `path`: ``<path>.journal.jsonl`` beside it."""
    path = Path(path)
    return path.with_name(path.name + ".journal.jsonl")


_SWEEP_COLUMNS = {"run", "seed", "error", "traceback", "wall_s"}


def _is_sweep_file(path: Path) -> bool:
    """Whether `path` is a Parquet file a sweep wrote: its schema metadata says so, or (files
    written before the metadata mark) its columns are a sweep's own."""
    import pyarrow.parquet as pq

    try:
        schema = pq.read_schema(path)
    except Exception:  # not Parquet, unreadable: not ours
        return False
    return _META_KEY in (schema.metadata or {}) or _SWEEP_COLUMNS <= set(schema.names)


def _check_destination(path: str | Path) -> Path:
    """`path` as a Path once a sweep may write there; SweepError (one line) if not."""
    try:
        dest = check_destination(path)
    except OutputError as exc:
        raise SweepError(str(exc)) from None
    if dest.exists() and not _is_sweep_file(dest):
        raise SweepError(
            f"{dest}: exists and is not a sweep's Parquet file; a sweep never writes over a file "
            "it did not create: remove it or choose another path"
        )
    return dest


def _line(row: Mapping[str, Any]) -> str:
    # exact for the scalars a row holds: floats by repr (NaN, inf included), ints of any size
    return json.dumps({k: v for k, v in row.items() if not k.startswith("_")}, default=str) + "\n"


class _Journal:
    """One JSON line per finished row, appended, flushed and fsynced (see :func:`read_journal`).

    The first line is a header (the sweep's label, seed, number of runs, destination)."""

    def __init__(
        self, path: Path, header: Mapping[str, Any], kept: Sequence[Any] | None = None
    ) -> None:
        """Create the journal at `path`; with `kept` (a resumed sweep), replace the earlier
        journal by one holding its header and `kept` rows (a line cut short by a crash is then
        gone, so appending cannot glue a row onto it)."""
        self.path = path
        self.count = len(kept or ())  # rows in the journal
        head = _line({_JOURNAL_TAG: 1, **header})
        try:
            if kept is not None:
                fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
                try:
                    with os.fdopen(fd, "w", encoding="utf-8") as f:
                        f.write(head + "".join(_line(r) for r in kept))
                        f.flush()
                        os.fsync(f.fileno())
                    os.replace(tmp, path)
                except BaseException:
                    Path(tmp).unlink(missing_ok=True)
                    raise
                fd = os.open(path, os.O_WRONLY | os.O_APPEND)
            else:  # O_EXCL: an earlier sweep's journal is never truncated
                fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            raise SweepError(
                f"{path}: an earlier sweep's journal is there; run the sweep again with "
                f"resume=True to run only the missing runs, or recover its rows with "
                f"read_journal({str(path)!r}) and remove it"
            ) from None
        except OSError as exc:
            raise SweepError(f"{path}: cannot create the journal ({exc.strerror or exc})") from None
        self._f = os.fdopen(fd, "w", encoding="utf-8")
        if kept is None:
            self._append(head)

    def _append(self, line: str) -> None:
        self._f.write(line)
        self._f.flush()
        os.fsync(self._f.fileno())

    def write(self, row: Mapping[str, Any]) -> None:
        self._append(_line(row))
        self.count += 1

    def close(self) -> None:
        try:
            self._f.close()
        except OSError:  # the failed write is reported by the caller
            pass


def _read_journal(path: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(header, rows in grid order) of the journal at `path`; SweepError naming the line."""
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SweepError(f"{path}: not a sweep journal (byte {exc.start} is not UTF-8)") from None
    except OSError as exc:
        raise SweepError(f"{path}: cannot read the journal ({exc.strerror or exc})") from None
    lines = text.split("\n")
    complete = text.endswith("\n")
    if complete:
        lines.pop()  # after the last newline
    try:
        header = json.loads(lines[0]) if lines else None
    except (json.JSONDecodeError, RecursionError):
        header = None
    if not isinstance(header, dict) or header.get(_JOURNAL_TAG) != 1:
        raise SweepError(f"{path}: not a sweep journal (line 1 is not its header)")
    rows: dict[int, dict[str, Any]] = {}
    for i, line in enumerate(lines[1:], start=2):
        last = i == len(lines)
        try:
            row = json.loads(line)
        except (json.JSONDecodeError, RecursionError):
            if last and not complete:  # the row being written when the sweep died
                warnings.warn(f"{path}: line {i} cut short (a crash while writing it); skipped",
                              stacklevel=3)  # fmt: skip
                continue
            raise SweepError(f"{path}: line {i} is not a JSON row") from None
        run = row.get("run") if isinstance(row, dict) else None
        if type(run) is not int or run < 0:
            raise SweepError(f"{path}: line {i}: not a sweep row (no run number)")
        if run in rows:
            raise SweepError(f"{path}: line {i}: run {run} is there twice")
        rows[run] = row
    return header, [rows[k] for k in sorted(rows)]


def read_journal(path: str | Path) -> list[dict[str, Any]]:
    """The rows kept in a sweep's journal, in grid order (``run``).

    A sweep given ``path=`` journals every finished run beside it (:func:`journal_path`); the
    journal outlives a crash, an interrupt or a failed Parquet write. Two ways back:
    ``run_sweep(..., path=path, resume=True)`` (the same task and grid) runs only the missing
    runs and writes the file; ``write_parquet(read_journal(path), other_path)`` writes what is
    there.

    Args:
        path: the journal (``*.journal.jsonl``) or the sweep's Parquet destination beside it.

    Returns:
        One dict per finished run (keys starting with ``_`` are not journaled). A last line cut
        short by a crash is skipped with a warning.

    Raises:
        SweepError: not a sweep journal, unreadable, or a line that is not a row (named).
    """
    path = Path(path)
    if not path.name.endswith(".journal.jsonl"):
        path = journal_path(path)
    return _read_journal(path)[1]


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True  # NaN inputs
    return type(a) is type(b) and a == b


def _resumable(
    path: Path, header: Mapping[str, Any], points: Sequence[Mapping[str, Any]], seeds: list[int]
) -> list[dict[str, Any]]:
    """The rows of an earlier run of this very sweep (same seed, grid and inputs, checked row
    by row); SweepError naming what differs."""
    old, rows = _read_journal(path)
    hint = "another sweep's journal: recover it with read_journal, then remove it"
    for key in ("seed", "runs"):
        if old.get(key) != header[key]:
            raise SweepError(f"{path}: {key} {old.get(key)!r} there, {header[key]!r} here: {hint}")
    for r in rows:
        i = r["run"]
        if i >= len(points) or r.get("seed") != seeds[i]:
            raise SweepError(f"{path}: run {i}: not a run of this grid and seed: {hint}")
        for k, v in points[i].items():
            if not _same(r.get(k), v):
                raise SweepError(f"{path}: run {i}: input {k!r} is {v!r} here, {r.get(k)!r} "
                                 f"there: {hint}")  # fmt: skip
    return rows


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
        scheduler: None (local cluster on all cores), an address, or ``"serial"``.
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

    def collect(i: int, row: dict[str, Any]) -> None:
        nonlocal failed, done
        if "_refused" in row:  # the task's bug: every later run would have it too
            kept_in = journal.path if journal is not None and done else None
            where = f"; the {done} finished rows are in {kept_in}: {back}" if kept_in else ""
            raise SweepError(f"{label}: run {i}: {row['_refused']}{where}", kept_in,
                             [r for r in rows if r is not None])  # fmt: skip
        rows[i] = row
        if journal is not None:
            try:
                journal.write(row)
            except OSError as exc:
                raise SweepError(
                    f"{label}: appending run {i} to {journal.path} failed "
                    f"({exc.strerror or exc}); the {done} rows before it are there: {back}",
                    journal.path,
                    [r for r in rows if r is not None],
                ) from None
        failed += bool(row["error"])
        done += 1
        if progress:
            _bar(done, len(points), failed, label)

    try:
        if scheduler == "serial":
            for i in todo:
                collect(i, _one(task, i, points[i], seeds[i]))
        elif todo:
            from distributed import as_completed

            client = _client(scheduler)
            futures = [client.submit(_one, task, i, points[i], seeds[i], pure=False) for i in todo]
            index = {f.key: i for i, f in zip(todo, futures)}
            for fut in as_completed(futures):
                collect(index[fut.key], fut.result())
            if scheduler is not None:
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


def _column(values: list[Any]) -> tuple[Any, bool]:
    """A Parquet column of `values` (scalars or None): one type, or text if they mix kinds
    (bool with numbers, strings with anything else). Returns (array, as_text)."""
    import pyarrow as pa

    kinds = {type(v) for v in values if v is not None}
    if kinds <= {int, float} or len(kinds) <= 1:
        try:
            return pa.array(values), False
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError, OverflowError):
            pass  # e.g. an int beyond 64 bits: text below
    return pa.array([None if v is None else str(v) for v in values], type=pa.string()), True


def write_parquet(
    rows: Sequence[Mapping[str, Any]],
    path: str | Path,
    *,
    _checked: bool = False,
    _meta: Mapping[str, Any] | None = None,
) -> Path:
    """Write sweep rows as a Parquet table, atomically (:func:`regdyn.outputs.write_file`: a
    temporary file renamed over `path`, nothing left behind on failure).

    Columns: the union of the rows' keys (keys starting with ``_`` are in-memory outputs such
    as a whole SimResult, not written); a column whose values mix kinds is written as text
    (``str(v)``, None kept) and listed under ``as_text`` in the ``regdyn.sweep`` metadata.

    Raises:
        SweepError: `path` is a folder, its folder is missing or read-only, or it is an existing
            file that no sweep wrote (checked before anything is written); a column name that
            is not a string; the write failed (the path and the cause named).
    """
    import pyarrow as pa

    dest = Path(path) if _checked else _check_destination(path)
    keys: list[str] = []
    for r in rows:
        for k in r:
            if not isinstance(k, str):
                raise SweepError(f"{dest}: column {k!r}: names must be strings")
            if k not in keys and not k.startswith("_"):
                keys.append(k)
    cols, as_text = {}, []
    for k in keys:
        cols[k], text = _column([_plain(r.get(k)) for r in rows])
        if text:
            as_text.append(k)
    if as_text:
        warnings.warn(f"{dest}: columns {as_text} mix value kinds; written as text", stacklevel=2)
    meta = {"rows": len(rows), "as_text": as_text, **(_meta or {})}
    try:
        table = pa.table(cols).replace_schema_metadata({_META_KEY: json.dumps(meta).encode()})
        data = _table_bytes(table)
    except (pa.ArrowException, ValueError, TypeError) as exc:
        cause = (str(exc).splitlines() or [""])[0]
        raise SweepError(
            f"{dest}: cannot make a Parquet table of the rows ({type(exc).__name__}: {cause})"
        ) from None
    try:
        _write_file(dest, data)
    except OutputError as exc:
        raise SweepError(str(exc)) from None
    return dest


def _table_bytes(table: Any) -> bytes:
    """The Parquet file of `table`, in memory (sweep tables are small: rows of scalars)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    buf = pa.BufferOutputStream()
    pq.write_table(table, buf)
    return buf.getvalue().to_pybytes()


_write_file = write_file  # a seam for the tests' failing disk


def read_parquet(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a Parquet file written by :func:`write_parquet` (a column written as text
    comes back as text).

    Raises:
        SweepError: not a readable Parquet file (the path and the cause named).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = Path(path)
    if p.is_dir():
        raise SweepError(f"{p}: is a folder, not a sweep's Parquet file")
    try:
        table = pq.read_table(p)
        rows = table.to_pylist()
    except (OSError, pa.ArrowException, ValueError, TypeError) as exc:
        cause = (str(exc).splitlines() or [""])[0]
        raise SweepError(f"{p}: cannot read as Parquet ({cause})") from None
    if table.num_columns == 0:  # rows without a column: only the metadata knows how many
        try:
            n = int(json.loads((table.schema.metadata or {})[_META_KEY])["rows"])
        except (KeyError, ValueError, TypeError, OverflowError):
            n = 0
        rows = [{} for _ in range(min(max(n, 0), 10**6))]  # a forged count: bounded
    return rows


def same_rows(a: Sequence[Mapping[str, Any]], b: Sequence[Mapping[str, Any]]) -> bool:
    """Whether two sweeps gave the same rows, wall and CPU times aside (NaN equals NaN)."""

    def eq(x: Any, y: Any) -> bool:
        if isinstance(x, float) and isinstance(y, float) and x != x and y != y:
            return True
        return bool(x == y)

    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        keys = (set(x) | set(y)) - {"wall_s", "cpu_s"}
        if not all(eq(x.get(k), y.get(k)) for k in keys if not k.startswith("_")):
            return False
    return True


def failures(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The rows whose run raised."""
    return [r for r in rows if r.get("error")]


def table(
    rows: Sequence[Mapping[str, Any]], x: str, y: str, value: str, **where: Any
) -> tuple[list[Any], list[Any], np.ndarray]:
    """A heat map's data: sorted x and y values and the (len(y), len(x)) array of `value`
    (NaN where no run or a failed run), over the rows matching `where`."""
    sel = [r for r in rows if all(r.get(k) == v for k, v in where.items())]
    xs = sorted({r[x] for r in sel})
    ys = sorted({r[y] for r in sel})
    z = np.full((len(ys), len(xs)), np.nan)
    for r in sel:
        v = r.get(value)
        if v is not None and not r.get("error"):
            z[ys.index(r[y]), xs.index(r[x])] = float(v)
    return xs, ys, z
