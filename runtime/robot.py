"""The :class:`Robot` object: a generated robot's parameter vectors and its functions.

Every method is a generated function of the table :mod:`regdyn.model.functions`, with the
docstring the generator wrote into the manifest. With the CPython binding a method is a C-level
callable of the generated extension (``bind``): when every argument is a ready float64 vector
(theta left out or given by keyword) it evaluates without running any Python bytecode; any
other call goes, with the same arguments, to the converting path here, which converts and
checks its arguments (shape, dtype, finiteness; errors name the function and the argument) and
evaluates one sample or a batch in one C loop (or through CasADi).

Outputs are checked too: finite inputs whose output is not finite (overflow, e.g. ``qd = 1e200``;
a singular ``H`` in ``qdd``) raise :class:`ValueError` naming the function and, for a batch, the
first bad sample. The extension checks its own output in C, in the copy into the fresh array
(on failure it declines and the converting path explains), the converting path in numpy
(:func:`regdyn.runtime.arguments.all_finite`).

Batched calls take ``out=``: a caller-owned array of the output's shape, any non-negative
strides, written in place by the C loop (no output allocation, no copy); :meth:`Robot.scatter`
writes any per-entry layout (e.g. the compact per-joint blocks of least squares).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .arguments import all_finite, check_scatter, inputs, out_layout
from .manifest import Signature, fail, get, spec_path, stale
from .robot_errors import non_finite, overlap

if TYPE_CHECKING:  # pragma: no cover
    from regdyn.model.spec import RobotSpec

__all__ = ["Robot"]


def _ro(x: Any, dtype: Any = float) -> np.ndarray:
    a = np.array(x, dtype=dtype)
    a.flags.writeable = False
    return a


class Robot:
    """A generated robot: parameter vectors and the compiled dynamics functions.

    Attributes:
        name: robot name; n: number of joints.
        theta, theta_names: the spec's parameters in the thesis layout (2.97), (r,), so that
            ``Y(q, qd, qdd) @ theta == tau(q, qd, qdd)``.
        theta10, theta10_names: standard layout (10 per body about the link frame origin,
            then [Ia, Fv, Fc] per joint).
        theta_base, theta_base_names, base_columns, K: base parameters ``theta_base = K @ theta``,
            ``Y_base = Y[:, base_columns]``, ``Y == Y_base @ K``.
        unknown (bool (r,)), k_columns, u_columns, theta_k, theta_u: the known/unknown split,
            ``Y_k @ theta_k + Y_u @ theta_u == Y @ theta``.
        reduced_columns, theta_reduced: the entries the spec's bodies have ((2.70)-(2.72):
            point masses, principal axes, mass centre on an axis), ``Y[:, reduced_columns] @
            theta_reduced == tau``.
        functions: the names of the generated functions (the table's order).
        manifest: the manifest (dict); folder: the generated folder.
        backend: ``"c"`` (compiled) or ``"casadi"`` (pure Python fallback).
        binding: ``"cpython"`` (extension module), ``"ctypes"`` or None (casadi backend).
        library: the compiled library in the cache, or None.

    Every method is a generated function (its docstring gives shapes and units); ``theta=None``
    means the spec's ``theta``. All arrays are read-only views of the manifest's values.
    """

    n: int
    name: str

    def __init__(
        self,
        folder: Path,
        manifest: dict,
        sigs: dict[str, Signature],
        backend: str,
        binding: str | None,
        library: Path | None,
        impl: Any,
        ext: Any,
        control_builder: Callable[[], Any] | None = None,
    ) -> None:
        mpath = folder / "manifest.json"
        self.folder = folder
        self.manifest = manifest
        self.name = str(get(manifest, "robot", "", mpath))
        self.n = int(get(manifest, "n", "", mpath))
        self.backend = backend
        self.binding = binding
        self.library = library
        th = get(manifest, "theta", "", mpath)
        th10 = get(manifest, "theta10", "", mpath)
        base = get(manifest, "base", "", mpath)
        unk = get(manifest, "unknown", "", mpath)
        try:
            self.theta = _ro(get(th, "values", "theta.", mpath))
            self.theta_names = tuple(get(th, "names", "theta.", mpath))
            self.theta10 = _ro(get(th10, "values", "theta10.", mpath))
            self.theta10_names = tuple(get(th10, "names", "theta10.", mpath))
            self.theta_base = _ro(get(base, "values", "base.", mpath))
            self.theta_base_names = tuple(get(base, "names", "base.", mpath))
            self.base_columns = _ro(get(base, "columns", "base.", mpath), np.intp)
            self.K = _ro(get(base, "K", "base.", mpath))
            self.unknown = _ro(get(unk, "mask", "unknown.", mpath), bool)
            self.k_columns = _ro(get(unk, "k_columns", "unknown.", mpath), np.intp)
            self.u_columns = _ro(get(unk, "u_columns", "unknown.", mpath), np.intp)
            red = get(manifest, "reduced", "", mpath)
            self.reduced_columns = _ro(get(red, "columns", "reduced.", mpath), np.intp)
        except (TypeError, ValueError) as exc:
            raise fail(mpath, f"corrupt manifest: {exc}") from exc
        r = len(self.theta_names)
        nb = len(self.theta_base_names)
        checks = [
            (self.theta.shape == (r,), "theta.values and theta.names differ in length"),
            (self.K.shape == (nb, r), f"base.K: expected shape ({nb}, {r}), got {self.K.shape}"),
            (self.unknown.shape == (r,), "unknown.mask: wrong length"),
            (sigs["Y"].cols == r and sigs["Y"].rows == self.n, "functions.Y: wrong output shape"),
        ]
        for ok, msg in checks:
            if not ok:
                raise fail(mpath, f"corrupt manifest: {msg}")
        self.theta_k = _ro(self.theta[self.k_columns])
        self.theta_u = _ro(self.theta[self.u_columns])
        self.theta_reduced = _ro(self.theta[self.reduced_columns])
        self._impl = impl
        self._ext = ext
        self._control_builder = control_builder
        self._control_ext: Any = None
        if "Y_u" not in sigs:  # no unknown parameters: an (n, 0) matrix, not a C function
            y = sigs["Y_k"]
            doc = "Columns of Y for the unknown parameters (2.40): none in this spec."
            sigs = {**sigs, "Y_u": Signature("Y_u", "", doc, doc, y.inputs, "Y_u", y.rows, 0)}
        self._sigs = sigs
        self.functions = tuple(sigs)
        for key, s in sigs.items():
            fast = getattr(ext, key, None) if ext is not None and s.c_name else None
            setattr(self, key, self._method(s, fast))

    # ----------------------------------------------------------------------------------------
    def _method(self, s: Signature, fast: Any) -> Callable[..., np.ndarray]:
        """The public function: the fast path, else the converting one; theta defaults."""
        slow = self._slow_caller(s, fast)
        k = len(s.inputs)
        names = [nm for nm, _ in s.inputs]
        has_theta = names[-1] == "theta"
        theta0 = self.theta
        where = f"{self.name}.{s.key}"
        # an extension generated before outputs were checked in C returns non-finite ones
        checked = fast is not None and getattr(self._ext, "checks_outputs", 0) == 1

        def finish(r: np.ndarray | None, args: tuple) -> np.ndarray:
            """The converting path when the fast one declined; outputs checked."""
            if r is not None and checked:
                return r  # finite: checked in C
            if r is None:
                r = slow(*args)
            if not all_finite(r):  # the inputs are finite here
                raise self._non_finite(s, r, args)
            return r

        def general(args: tuple, theta: Any) -> tuple:
            """The argument tuple of any accepted call form (theta by position, None, keyword)."""
            if has_theta:
                if len(args) == k - 1:
                    args = (*args, theta0 if theta is None else theta)
                elif theta is not None:
                    raise TypeError(f"{where}: theta given twice")
                elif len(args) == k and args[-1] is None:
                    args = (*args[:-1], theta0)
            elif theta is not None:
                raise TypeError(f"{where}: unexpected keyword argument 'theta'")
            if len(args) != k:
                raise TypeError(
                    f"{where}() takes {k} arguments ({', '.join(names)}), got {len(args)}"
                )
            return args

        def into(args: tuple, out: Any) -> np.ndarray:
            """``out=``: the batch (or sample) written into the caller's array, in place."""
            arrays, batched, N = inputs(where, s, args)
            stride, off = out_layout(where, s, out, N)
            if not self._write(s, where, arrays, batched, N, out, stride, off):
                raise self._non_finite(s, np.array(out), args)
            return out

        # without `bind` (an extension generated before it) the common call forms go straight
        # to the extension from here: every Python operation on this path costs ~0.05 us
        if fast is not None and checked and has_theta:

            def call(*args: Any, theta: Any = None, out: Any = None) -> np.ndarray:
                if len(args) == k - 1 and out is None:
                    r = fast(*args, theta0 if theta is None else theta)
                    if r is not None:
                        return r
                args = general(args, theta)
                if out is not None:
                    return into(args, out)
                return finish(fast(*args), args)

        elif fast is not None and checked:

            def call(*args: Any, theta: Any = None, out: Any = None) -> np.ndarray:
                if out is None:
                    r = fast(*args)
                    if r is not None and theta is None:
                        return r
                args = general(args, theta)
                if out is not None:
                    return into(args, out)
                return finish(fast(*args), args)

        else:

            def call(*args: Any, theta: Any = None, out: Any = None) -> np.ndarray:
                args = general(args, theta)
                if out is not None:
                    return into(args, out)
                return finish(fast(*args) if fast is not None else None, args)

        params = [inspect.Parameter(nm, inspect.Parameter.POSITIONAL_OR_KEYWORD) for nm in names]
        if has_theta:
            params[-1] = params[-1].replace(default=None)
        params.append(inspect.Parameter("out", inspect.Parameter.KEYWORD_ONLY, default=None))
        method: Any = call
        if fast is not None and checked and hasattr(self._ext, "bind"):
            # a C-level callable: the common call forms (every argument a ready float64
            # vector, theta left out or by keyword) never run Python bytecode; any other
            # call goes to `call` with the same arguments
            method = self._ext.bind(s.key, theta0 if has_theta else None, call)
        for f in {id(call): call, id(method): method}.values():
            f.__signature__ = inspect.Signature(params)
            f.__doc__ = s.docstring
            f.__name__ = s.key
            f.__qualname__ = f"{type(self).__name__}.{s.key}"
            f.__module__ = __name__
        return method

    def _non_finite(self, s: Signature, r: np.ndarray, args: tuple) -> ValueError:
        """The error for a non-finite output `r` of finite inputs `args` (the error path only)."""
        # H: the generated method, set in __init__ (looked up only on this error path)
        H = lambda q, th: self.__dict__["H"](q, th)  # noqa: E731
        return non_finite(f"{self.name}.{s.key}", s, r, args, H)

    def _slow_caller(self, s: Signature, fast: Any = None) -> Callable[..., np.ndarray]:
        """The converting, checking, batching path (and the only one without the extension)."""
        where = f"{self.name}.{s.key}"
        impl = self._impl
        empty = s.cols == 0

        def slow(*args: Any) -> np.ndarray:
            arrays, batched, N = inputs(where, s, args)
            if empty:
                return np.zeros((s.rows, 0) if N is None else (N, s.rows, 0))
            if N is None:
                if fast is not None:
                    r = fast(*arrays)
                    if r is not None:
                        return r
                return impl.single(s, arrays)
            return impl.batch(s, N, arrays, batched)

        return slow

    def scatter(
        self, fn: str, args: tuple, out: np.ndarray, out_stride: int, offsets: Any
    ) -> np.ndarray:
        """Evaluate function `fn` on `args` (its inputs; theta may be left out) and write entry
        e (column-major index) of sample k to ``out.flat[k * out_stride + offsets[e]]``,
        skipping ``offsets[e] < 0``; `out` is a C-contiguous float64 buffer, every write is
        bounds-checked first. The primitive behind ``out=``, for layouts no strides describe
        (the compact per-joint blocks of :func:`regdyn.identify.normal_equations`). Returns
        `out`; raises ValueError on a non-finite value written (the rest of `out` may hold
        anything, NaN included)."""
        if fn not in self._sigs:
            raise ValueError(f"{self.name}.scatter: unknown function {fn!r}")
        s = self._sigs[fn]
        where = f"{self.name}.{fn}"
        if len(args) == len(s.inputs) - 1 and s.inputs[-1][0] == "theta":
            args = (*args, self.theta)
        if len(args) != len(s.inputs):
            raise TypeError(f"{where}: expected {len(s.inputs)} inputs, got {len(args)}")
        arrays, batched, N = inputs(where, s, args)
        out, off, out_stride = check_scatter(
            where, s, out, 1 if N is None else N, out_stride, offsets
        )
        if not self._write(s, where, arrays, batched, N, out, out_stride, off):
            # the buffer holds a NaN or inf somewhere: look at the written entries only (the
            # index array costs N x entries, so not on the common path)
            kept = off[off >= 0]
            written = (np.arange(1 if N is None else N)[:, None] * out_stride + kept).ravel()
            if not all_finite(out.reshape(-1)[written]):  # C-contiguous: a view
                raise ValueError(f"{where}: non-finite output in out (overflowed arithmetic)")
        return out

    def _write(
        self,
        s: Signature,
        where: str,
        arrays: list[np.ndarray],
        batched: list[bool],
        N: int | None,
        out: np.ndarray,
        stride: int,
        offsets: np.ndarray,
    ) -> bool:
        """Evaluate into the caller's `out` (layout checked); False if `out` is not finite."""
        for (nm, _), a in zip(s.inputs, arrays):
            # the C reads each input sample after writing earlier outputs: no overlap at all
            if np.may_share_memory(a, out) and overlap(a, out):
                raise ValueError(f"{where}: out: shares memory with an input ({nm})")
        if not s.out_size:
            return True
        b = batched if N is not None else [False] * len(arrays)
        ok = self._impl.scatter(s, 1 if N is None else N, arrays, b, out, stride, offsets)
        return all_finite(out) if ok is None else ok  # None: the loop did not check

    def control_extension(self) -> Any:
        """The compiled extension of the fused control steps (``step_<law>``, see
        ``<robot>_control.h``), built into the cache on first use, or None when this robot has
        none (no steps generated, or not the C backend with the CPython binding)."""
        if self._control_ext is None and self._control_builder is not None:
            self._control_ext = self._control_builder()
            self._control_builder = None
        return self._control_ext

    # ----------------------------------------------------------------------------------------
    def is_stale(self) -> bool | None:
        """True if the spec file the manifest names changed since generation (sha256 differs),
        False if it matches. When that file is gone (a moved folder, an installed package), the
        folder's own spec copy is compared instead; None when neither is found."""
        return stale(self.folder, self.manifest)[0]

    @property
    def limits(self) -> tuple[dict[str, float], ...]:
        """Per joint the spec's limits (``lower``, ``upper``: rad or m; ``velocity``: rad/s or
        m/s; ``effort``: N m or N), each key only where the spec (or URDF) gives it."""
        lim = self.manifest.get("limits") or [{} for _ in range(self.n)]
        return tuple(dict(d) for d in lim)

    @property
    def joint_names(self) -> tuple[str | None, ...] | None:
        """Per joint its name in URDFs and logs (the spec's ``joint_name``; a URDF spec has
        them all), None for a joint without one; None when the spec names no joint."""
        names = self.manifest.get("joint_names")
        return None if names is None else tuple(names)

    @property
    def spec_file(self) -> Path | None:
        """The spec file the manifest names (may not exist)."""
        return spec_path(self.folder, self.manifest)

    @cached_property
    def spec(self) -> RobotSpec:
        """The spec this code was generated from: the copy kept in the generated folder, read
        once (a frozen object; reading and validating the YAML costs milliseconds).

        (Use it to build a simulation plant, e.g. `regdyn.runtime.pin_model.build_model`.)
        """
        from regdyn.model.spec import load_spec

        return load_spec(self.folder / self.manifest["files"]["spec"])

    def __repr__(self) -> str:
        return (
            f"<regdyn.Robot {self.name!r}: n={self.n}, {len(self.theta)} parameters, "
            f"{len(self.theta_base)} base, backend={self.backend!r}"
            + (f" ({self.binding})" if self.binding else "")
            + f", folder={str(self.folder)!r}>"
        )
