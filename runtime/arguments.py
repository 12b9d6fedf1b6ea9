"""Argument checks of a generated function's converting path: inputs (shape, dtype, finiteness)
and caller-owned output buffers (``out=`` and :meth:`regdyn.runtime.robot.Robot.scatter`).

Every error names the function and the argument. An output buffer is checked so the C loop can
never write outside the buffer's memory: every index it writes is bounded here first.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .manifest import Signature

__all__ = [
    "all_finite",
    "as_float",
    "inputs",
    "out_layout",
    "check_scatter",
    "refuse_masked",
    "distinct_targets",
]

F8 = np.dtype(np.float64)  # native byte order
_I8 = np.iinfo(np.int64)


def refuse_masked(x: Any, where: str) -> None:
    """Raise TypeError for a ``numpy.ma.MaskedArray``: the C reads the data under the mask."""
    if isinstance(x, np.ma.MaskedArray):
        raise TypeError(
            f"{where}: a masked array (numpy.ma) is not accepted: its mask would be ignored; "
            "pass x.filled(value) or a plain array"
        )


def as_float(x: Any, where: str) -> np.ndarray:
    """`x` as a float64 array; ValueError (naming `where`) unless it holds real numbers.

    Booleans are refused: ``True`` is not a joint position (nor a sample time).
    """
    refuse_masked(x, where)
    try:
        a = np.asarray(x)
    except Exception as exc:
        raise ValueError(f"{where}: expected an array of real numbers ({exc})") from exc
    if a.dtype.kind not in "iuf":
        raise ValueError(f"{where}: expected real numbers, got dtype {a.dtype}")
    return a.astype(np.float64, copy=False)


def all_finite(r: np.ndarray) -> bool:
    """Whether every entry of `r` is finite, with no numpy warning (a sum of NaN or inf warns).

    Small arrays: ``isfinite`` (1.2 us for a 6 x 130 Y); large batches: one sum (memory-bound,
    2.5 ms for 10,000 Y against 6 ms) inside ``errstate`` (2 us), and ``isfinite`` if the sum
    of finite values overflowed.
    """
    if r.size < 8192:
        return bool(np.isfinite(r).all())
    with np.errstate(all="ignore"):
        return math.isfinite(float(r.sum())) or bool(np.isfinite(r).all())


def inputs(
    where: str, s: Signature, args: tuple
) -> tuple[list[np.ndarray], list[bool], int | None]:
    """(arrays as native C-contiguous float64, which are batched, N or None for one sample)."""
    arrays: list[np.ndarray] = []
    batched: list[bool] = []
    N = None
    first = ""
    for (nm, size), x in zip(s.inputs, args):
        refuse_masked(x, f"{where}: {nm}")
        a = (
            x
            if type(x) is np.ndarray and x.dtype == F8  # '>f8' != '<f8' here
            else as_float(x, f"{where}: {nm}")
        )
        if a.shape == (size,):
            batched.append(False)
        elif a.ndim == 2 and a.shape[1] == size:
            if N is None:
                N, first = a.shape[0], nm
            elif a.shape[0] != N:
                raise ValueError(
                    f"{where}: {nm}: batch of {a.shape[0]} samples, but {first} has {N}"
                )
            batched.append(True)
        else:
            raise ValueError(
                f"{where}: {nm}: expected shape ({size},) or (N, {size}), got {a.shape}"
            )
        fin = np.isfinite(a)
        if not fin.all():
            idx = tuple(int(i) for i in np.argwhere(~fin)[0])
            raise ValueError(
                f"{where}: {nm}: non-finite value {a[idx]} at index "
                f"{idx[0] if len(idx) == 1 else idx}"
            )
        # native order, C-contiguous, aligned: what the C reads as double[]
        arrays.append(np.require(a, np.float64, ("C", "A")))
    return arrays, batched, N


def _writable(where: str, out: Any) -> np.ndarray:
    """`out` if the C loop may write doubles into it: a float64 ndarray (or subclass, e.g.
    ``np.memmap``; not a masked array) in native byte order, writable and aligned."""
    refuse_masked(out, f"{where}: out")
    if not isinstance(out, np.ndarray):
        raise TypeError(
            f"{where}: out: expected a native float64 numpy array, got {type(out).__name__}"
        )
    if out.dtype.kind != "f" or out.dtype.itemsize != 8:
        raise TypeError(f"{where}: out: expected a native float64 numpy array, got {out.dtype}")
    if not out.dtype.isnative:
        raise ValueError(
            f"{where}: out: byte-swapped ({out.dtype.str}): expected native byte order ({F8.str})"
        )
    if not out.flags.writeable:
        raise ValueError(f"{where}: out: the array is read-only")
    if not out.flags.aligned:
        raise ValueError(
            f"{where}: out: the array is not aligned (its address is not a multiple of 8)"
        )
    return out


def distinct_targets(
    where: str, N: int, stride: int, offsets: np.ndarray, what: str = "out"
) -> None:
    """Raise ValueError unless the writes ``k * stride + offsets[e]`` (k < N, offsets >= 0 kept)
    are pairwise distinct: two entries into one double would leave one of them (garbage by
    the caller's reading) in place.

    Two entries collide exactly when their offsets have the same residue modulo `stride` and
    quotients less than N apart (for N = 1 or stride 0: equal offsets). `what` names the
    argument at fault in the message (``out`` for its strides, ``offsets`` for a scatter).
    """
    keep = np.flatnonzero(offsets >= 0)  # entry numbers, for the message
    off = offsets[keep]
    if off.size == 0 or N == 0:
        return
    if N > 1 and stride == 0:
        raise ValueError(
            f"{where}: {what}: every one of the {N} samples would be written to the same place "
            "(sample stride 0)"
        )
    if N == 1 or stride == 0:
        res, quo, n = np.zeros_like(off), off, 1
    else:
        quo, res = np.divmod(off, stride)
        n = N
    order = np.lexsort((quo, res))
    r, q = res[order], quo[order]
    clash = np.flatnonzero((r[1:] == r[:-1]) & (q[1:] - q[:-1] < n))
    if clash.size:
        j = int(clash[0])
        k = int(q[j + 1] - q[j])
        raise ValueError(
            f"{where}: {what}: overlapping entries: sample {k} of output entry "
            f"{int(keep[order[j]])} and sample 0 of entry {int(keep[order[j + 1]])} would both "
            "be written to index "
            f"{int(off[order[j + 1]])}"
            + (" (a zero or overlapping stride, e.g. an as_strided view)" if what == "out" else "")
        )


def _non_overlapping(shape: tuple[int, ...], strides: tuple[int, ...]) -> bool:
    """A sufficient test that no two indices of the array share memory: with the axes sorted
    by stride, each stride spans the whole extent of the smaller ones (any C, F or transposed
    layout, and their slices, pass)."""
    axes = sorted((st, sh) for sh, st in zip(shape, strides) if sh > 1)
    extent = 1
    for st, sh in axes:
        if st < extent:
            return False
        extent = st * sh
    return True


def out_layout(where: str, s: Signature, out: Any, N: int | None) -> tuple[int, np.ndarray]:
    """(sample stride, offsets) in doubles that write a batch (or one sample, N None) into the
    ``out`` array of the function's output shape, ``(N, rows[, cols])``, with any non-negative
    strides (a transposed or sliced view: e.g. ``np.empty((n, r, N)).transpose(2, 0, 1)`` is
    per joint a contiguous (r, N) block, the layout of a least-squares Gram product)."""
    out = _writable(where, out)
    shape = (s.rows,) if s.vector else (s.rows, s.cols)
    want = shape if N is None else (N, *shape)
    if out.shape != want:
        raise ValueError(f"{where}: out: expected shape {want}, got {out.shape}")
    st = [v // 8 for v in out.strides]
    if any(v < 0 or v % 8 for v in out.strides):
        raise ValueError(f"{where}: out: strides {out.strides}: expected multiples of 8 >= 0")
    st_k, st_e = (0, st) if N is None else (st[0], st[1:])
    i = np.arange(s.rows)[:, None] * st_e[0]
    j = np.arange(s.cols)[None, :] * (st_e[1] if len(st_e) > 1 else 0)
    off = np.ascontiguousarray((i + j).T.reshape(-1), dtype=np.int64)  # column-major e
    if not _non_overlapping(out.shape, tuple(st)):
        distinct_targets(where, 1 if N is None else N, st_k, off)
    return st_k, off


def check_scatter(
    where: str, s: Signature, out: Any, N: int, out_stride: int, offsets: Any
) -> tuple[np.ndarray, np.ndarray, int]:
    """(out, offsets as int64, out_stride as int) after checking every write
    ``k * out_stride + offsets[e]`` lies inside `out` (a C-contiguous float64 buffer; a negative
    offset skips the entry) and no two of them hit the same double."""
    out = _writable(where, out)
    if not out.flags.c_contiguous:
        raise ValueError(f"{where}: out: expected a C-contiguous buffer")
    refuse_masked(offsets, f"{where}: offsets")
    off = np.asarray(offsets)
    if off.shape != (s.out_size,) or off.dtype.kind not in "iu":
        raise ValueError(
            f"{where}: offsets: expected {s.out_size} integers (one per output entry, "
            f"column-major), got shape {off.shape} dtype {off.dtype}"
        )
    if off.size and off.dtype.kind == "u" and int(off.max()) > _I8.max:
        e = int(np.argmax(off))
        raise ValueError(
            f"{where}: offsets: entry {e} = {int(off[e])} ({off.dtype}) does not fit a signed "
            "64-bit offset (it would wrap to a negative one, which skips the entry)"
        )
    off = np.ascontiguousarray(off, dtype=np.int64)
    if isinstance(out_stride, (bool, np.bool_)) or not isinstance(out_stride, (int, np.integer)):
        raise TypeError(
            f"{where}: out_stride: expected an integer, got {type(out_stride).__name__}"
        )
    if not 0 <= int(out_stride) <= _I8.max:
        raise ValueError(f"{where}: out_stride: expected 0 <= out_stride < 2**63, got {out_stride}")
    out_stride = int(out_stride)
    kept = off[off >= 0]
    if N and kept.size:
        last = (N - 1) * out_stride + int(kept.max())
        if last >= out.size:
            raise ValueError(
                f"{where}: out: {N} samples at stride {out_stride} with offsets up to "
                f"{int(kept.max())} write index {last}, past the buffer's {out.size} doubles"
            )
        distinct_targets(where, N, out_stride, off, "offsets")
    return out, off, out_stride
