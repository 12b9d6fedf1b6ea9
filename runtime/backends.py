"""Evaluation backends of a loaded robot: ``single(sig, arrays)``, ``batch(sig, N, arrays,
batched)`` and ``scatter(sig, N, arrays, batched, out, out_stride, offsets)`` (any output layout,
written in place) on validated, native float64, C-contiguous arrays.

* :class:`CBackend`: ctypes into the generated ``<c_name>_strided`` loops (every batch; single
  calls when the CPython extension is not available, ~2.6 us);
* :class:`CasadiBackend`: the CasADi-serialized functions, ~40 us per call, for machines without
  a C compiler.

(The fast single-sample path, the generated CPython extension, is called by :mod:`.robot`
directly.)
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .manifest import Signature, fail

__all__ = ["CBackend", "CasadiBackend", "scatter_copy"]


class _Backend:
    """What the backends share: ``scatter`` through the backend's compiled ``_scatter`` loop of
    a function where it has one (``scatters``, by key: the C backend's), else the batch copied
    by :func:`scatter_copy`."""

    scatters: dict[str, Any] = {}
    #: the ``_scatter`` loops return -1 for a non-finite value written (folders generated
    #: since issue 24; an older one's output is checked by the caller instead)
    scatter_checks = False

    def scatter(
        self,
        s: Signature,
        N: int,
        arrays: list[np.ndarray],
        batched: list[bool],
        out: np.ndarray,
        out_stride: int,
        offsets: np.ndarray,
    ) -> bool | None:
        """Write the batch into `out`; True / False when the C loop checked that the values
        written are finite (they are / are not), None when the caller must check `out`."""
        g = self.scatters.get(s.key)
        if g is None:
            scatter_copy(self.batch(s, N, arrays, batched), out, out_stride, offsets)
            return None
        if not N:
            return True
        args = _strided_args(s, N, arrays, batched)
        ret = g(*args, out.ctypes.data, out_stride, offsets.ctypes.data)
        if ret == -1 and self.scatter_checks:
            return False
        _check(s, ret)
        return True if self.scatter_checks else None

    def batch(
        self, s: Signature, N: int, arrays: list[np.ndarray], batched: list[bool]
    ) -> np.ndarray:
        """(N, rows) or (N, rows, cols) outputs of N samples: each backend's own."""
        raise NotImplementedError


class CBackend(_Backend):
    """ctypes into the generated strided loops (a stride of 0 broadcasts an input)."""

    def __init__(self, lib: Path, sigs: dict[str, Signature], robot: str = "") -> None:
        self.lib = ctypes.CDLL(str(lib))
        self.scatter_checks = hasattr(self.lib, f"{robot.upper()}_SCATTER_CHECKS_FINITE")
        self.fns: dict[str, Any] = {}
        self.scatters: dict[str, Any] = {}
        for key, s in sigs.items():
            f = getattr(self.lib, f"{s.c_name}_strided")
            f.argtypes = (
                [ctypes.c_longlong]
                + [ctypes.c_void_p, ctypes.c_longlong] * len(s.inputs)
                + [ctypes.c_void_p]
            )
            f.restype = ctypes.c_int
            self.fns[key] = f
            g = getattr(self.lib, f"{s.c_name}_scatter", None)  # None: generated before 0.x
            if g is not None:
                g.argtypes = (
                    [ctypes.c_longlong]
                    + [ctypes.c_void_p, ctypes.c_longlong] * len(s.inputs)
                    + [ctypes.c_void_p, ctypes.c_longlong, ctypes.c_void_p]
                )
                g.restype = ctypes.c_int
                self.scatters[key] = g

    def batch(
        self, s: Signature, N: int, arrays: list[np.ndarray], batched: list[bool]
    ) -> np.ndarray:
        out = np.empty((N, s.rows) if s.vector else (N, s.cols, s.rows))
        if N:
            _check(s, self.fns[s.key](*_strided_args(s, N, arrays, batched), out.ctypes.data))
        return out if s.vector else out.transpose(0, 2, 1)

    def single(self, s: Signature, arrays: list[np.ndarray]) -> np.ndarray:
        return self.batch(s, 1, arrays, [False] * len(arrays))[0]


def _strided_args(s: Signature, N: int, arrays: list[np.ndarray], batched: list[bool]) -> list:
    """N, then (pointer, stride) per input: a stride of 0 repeats an unbatched input."""
    args: list[Any] = [N]
    for a, b, (_, size) in zip(arrays, batched, s.inputs):
        args += [a.ctypes.data, size if b else 0]
    return args


def _check(s: Signature, ret: int) -> None:
    if ret:
        raise RuntimeError(f"{s.c_name}: evaluation failed (code {ret})")


def scatter_copy(r: np.ndarray, out: np.ndarray, out_stride: int, offsets: np.ndarray) -> None:
    """The C ``_scatter`` contract in NumPy: entry e (column-major) of sample k of the batch
    `r` (N, rows[, cols]) to ``out.flat[k * out_stride + offsets[e]]`` where ``offsets[e] >= 0``
    (`out` the array whose first element is the origin of the offsets, the indices checked by
    the caller to lie in its memory; the backends without a ``_scatter`` loop)."""
    N = r.shape[0]
    if N == 0:
        return
    vals = (r if r.ndim == 2 else r.transpose(0, 2, 1)).reshape(N, -1)
    keep = np.flatnonzero(offsets >= 0)
    idx = np.arange(N)[:, None] * out_stride + offsets[keep][None, :]
    flat = np.lib.stride_tricks.as_strided(out, shape=(int(idx.max()) + 1,), strides=(8,))
    flat[idx] = vals[:, keep]


class CasadiBackend(_Backend):
    """The CasADi-serialized functions (no compiler needed; ~40 us per call)."""

    def __init__(
        self,
        folder: Path,
        manifest: dict,
        sigs: dict[str, Signature],
        read: Callable[[str], bytes] | None = None,
    ) -> None:
        import casadi as ca

        name = str(manifest.get("files", {}).get("casadi", f"{manifest['robot']}_functions.casadi"))
        path = folder / name
        try:  # `read`: the folder's version whose manifest was read (a Snapshot), else by path
            raw = read(name) if read is not None else path.read_bytes()
            funcs = ca.StringDeserializer(raw.decode("utf-8")).unpack()
        except OSError as exc:
            raise fail(path, f"cannot read the CasADi functions ({exc.strerror})") from exc
        except Exception as exc:  # CasADi raises RuntimeError for corrupt text
            raise fail(path, f"corrupt CasADi functions ({exc})") from exc
        if not isinstance(funcs, list):
            funcs = [funcs]
        by_name = {f.name(): f for f in funcs}
        self.fns = {}
        for key, s in sigs.items():
            if s.c_name not in by_name:
                raise fail(path, f"function {s.c_name!r} missing")
            self.fns[key] = by_name[s.c_name]
        self._maps: dict[tuple[str, int], Any] = {}

    def single(self, s: Signature, arrays: list[np.ndarray]) -> np.ndarray:
        res = self.fns[s.key](*arrays).full()
        return res.reshape(s.rows) if s.vector else np.array(res, order="F")

    def batch(
        self, s: Signature, N: int, arrays: list[np.ndarray], batched: list[bool]
    ) -> np.ndarray:
        if N == 0:
            return np.empty((0, s.rows) if s.vector else (0, s.rows, s.cols))
        f = self._maps.get((s.key, N))
        if f is None:
            f = self.fns[s.key].map(N)
            if len(self._maps) > 32:
                self._maps.clear()
            self._maps[(s.key, N)] = f
        ins = [a.T if b else np.repeat(a[:, None], N, axis=1) for a, b in zip(arrays, batched)]
        res = f(*ins).full()  # (rows, N * cols), sample k in columns k*cols .. (k+1)*cols
        res = res.reshape(s.rows, N, s.cols).transpose(1, 0, 2)
        return np.ascontiguousarray(res[:, :, 0]) if s.vector else res.copy()
