"""A sweep's destination and journal: rows are never lost (``run_sweep(..., path=)``).

* the destination is checked before the first run: not a folder, its folder exists and takes a
  file, and an existing file there must be a Parquet file a sweep wrote (its metadata or its
  columns say so): a sweep never writes over a file it did not create (an input, notes, ...);
* every finished run is appended to a journal beside it, ``<path>.journal.jsonl`` (one JSON line
  per row, flushed as it arrives: a chunk of rows from a worker in one write), so a crash, an
  interrupt or a failed write keeps what was done. The journal is fsynced at most every
  :data:`SYNC_S` and when closed: an fsync costs ~3.5 ms here, a sixth of a 20 ms run, and
  the rows flushed meanwhile are lost only if the machine itself goes down.
  The journal is removed once the Parquet file is in place (written to a temporary file, then
  renamed: a reader never sees half a table);
* a write that fails raises :class:`SweepError` naming the journal and the two ways back: the
  same call with ``resume=True`` runs only the missing runs and writes the file;
  :func:`read_journal` returns the rows. A later sweep never truncates a journal it finds.

The runner is :mod:`experiments.sweep`, the Parquet tables :mod:`experiments.sweep_table`.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from regdyn.outputs import OutputError, check_destination

_META_KEY = b"regdyn.sweep"  # Parquet schema metadata: marks a file a sweep wrote
_JOURNAL_TAG = "regdyn_sweep_journal"
#: seconds between two fsyncs of a journal (the rows are flushed to the system at once)
SYNC_S = 0.1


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
    """One JSON line per finished row, appended and flushed, fsynced at most every
    :data:`SYNC_S` and on closing (see :func:`read_journal`).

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
        self._synced = -SYNC_S  # time.monotonic() of the last fsync
        self._dirty = False  # written since then
        if kept is None:
            self._append(head)

    def _append(self, text: str) -> None:
        self._f.write(text)
        self._f.flush()
        self._dirty = True
        if time.monotonic() - self._synced >= SYNC_S:
            self._sync()

    def _sync(self) -> None:
        os.fsync(self._f.fileno())
        self._synced, self._dirty = time.monotonic(), False

    def write(self, *rows: Mapping[str, Any]) -> None:
        """Append `rows` (one run, or a worker's chunk) in one write."""
        self._append("".join(_line(r) for r in rows))
        self.count += len(rows)

    def close(self) -> None:
        try:
            if self._dirty:
                self._sync()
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
