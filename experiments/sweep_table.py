"""Parquet tables of sweep rows (:func:`write_parquet`, :func:`read_parquet`) and the helpers
that read a sweep's rows (:func:`same_rows`, :func:`failures`, :func:`table`).

Inputs and metrics are scalars (None, bool, int, float, str); a column whose values mix kinds (a
float in one row, a string in another; a bool and a number) is written to Parquet as text,
``str(v)`` in every row, and listed under ``as_text`` in the file's metadata (the returned rows
keep the values).
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from regdyn.outputs import OutputError, write_file

from .sweep_journal import _META_KEY, SweepError, _check_destination


def _plain(v: Any) -> Any:
    """numpy scalars -> Python scalars (Parquet columns of one type)."""
    if isinstance(v, np.generic):
        return v.item()
    return v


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
