"""The generated fused control steps (``<robot>_control.h``) behind the controller classes.

With ``fused=True`` a law's :meth:`step` is one call into the robot's generated CPython
extension of the steps (``step_<name>``, compiled into the cache the first time a controller
asks for it: :meth:`regdyn.runtime.robot.Robot.control_extension`): the regressor, the torque
and the Euler step of the update in one C function, the same arithmetic as the NumPy law (tests
hold them to 1e-12 over closed-loop runs).
The constant arguments (gains flattened column-major, ``Gamma_u``, bounds, ``dt``) are checked
and prepared once here; the per-sample ones (state, desired sample, estimate) go straight to C,
which declines (returns None) anything but a finite float64 vector of the right size, and then
:meth:`FusedStep.explain` names the argument or says why the output is not finite.

The unknowns map of the generated steps is the spec's unknown entries theta_u (2.40): an
estimate ``theta_hat = offset + P p_hat`` can be fused when P has nonzero rows only there; then
``Gamma_u = P_u Gamma P_u^T`` and ``p_hat`` is read back from theta_hat (:class:`FusedUpdate`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .gains import refuse_bool
from .unknowns import Unknowns

__all__ = ["FusedStep", "FusedUpdate", "fused_step"]

#: the per-sample arguments (everything else is a constant of the controller)
LIVE: tuple[str, ...] = ("q", "qd", "qdd", "q_des", "qd_des", "qdd_des", "theta_hat")
LIVE += ("x_v", "xd_v", "xdd_v", "z_t", "F_hat")  # chapter 3: :mod:`.fused_impedance`
LIVE += ("z_c",)  # a law's own state vector, read and written per sample (:mod:`.composite`)
#: the steps that solve with H(q, .), and at which parameter arguments: a non-finite output of
#: finite inputs is a singular H there (or a singular task J), else an overflow
_SOLVES_H = {
    "craig": ("theta_hat",),
    "impedance_mobility": ("theta",),
    "algorithm31": ("theta_hat",),
    "algorithm31_fixed": ("theta_hat", "theta_fixed"),
}
_SOLVES_H.update({f"{k}_natural": v for k, v in _SOLVES_H.items() if k != "impedance_mobility"})
_LAW = {"craig": "Craig", "impedance_mobility": "ConventionalImpedance (mobility form)"}
_LAW["craig_natural"] = "Craig"


def _as_float(where: str, x: Any) -> np.ndarray:
    """`x` as a float array, or ValueError naming the argument: booleans, strings (also inside
    a list, which ``np.asarray(x, dtype=float)`` would parse), masked arrays and other
    non-numbers are refused."""
    refuse_bool(where, x)
    try:
        a = np.asarray(x)
    except (TypeError, ValueError) as exc:  # ragged
        raise ValueError(f"{where}: expected real numbers, got {type(x).__name__}") from exc
    if a.dtype.kind not in "iuf":
        raise ValueError(
            f"{where}: expected real numbers, got {type(x).__name__} of dtype {a.dtype}"
        )
    return a.astype(float, copy=False)


class FusedStep:
    """One generated step with its constant arguments bound.

    Attributes:
        fn: the extension function ``step_<name>``; names: its argument names (C order);
        gains: the constants between the desired sample and the estimate (or the end);
        adapt: the constants after ``theta_hat`` (``Gamma_u``, bounds, ``dt``), else ().
    """

    def __init__(self, model: Any, name: str, live: tuple[str, ...], consts: dict) -> None:
        where = f"fused=True: {getattr(model, 'name', type(model).__name__)}"
        get_ext = getattr(model, "control_extension", None)
        ext = get_ext() if get_ext is not None else None  # compiled on first use
        steps = getattr(model, "manifest", {}).get("steps", {}) if ext is not None else {}
        fn = getattr(ext, f"step_{name}", None)
        if fn is None or name not in steps:
            raise ValueError(
                f"{where} has no fused step {name!r}: it needs a robot of regdyn.load with the "
                "C extension (binding 'cpython'), generated with the fused steps (regenerate)"
            )
        entry = steps[name]
        self.name = name
        self.where = f"{model.name}.step_{name}"
        self.fn = fn
        self.names = [str(a) for a, _ in entry["inputs"]]
        self.sizes = {str(a): int(r) * int(c) for a, (r, c) in entry["inputs"]}
        got = tuple(a for a in self.names if a in LIVE)
        if got != live:
            raise ValueError(f"{where}: step {name!r} takes {got}, the law passes {live}")
        prepared = {}
        for nm in self.names:
            if nm in LIVE:
                continue
            a = _as_float(f"{where}: {nm}", consts[nm])
            flat = np.ascontiguousarray(a.ravel(order="F"))  # column-major, as the C reads it
            if flat.size != self.sizes[nm]:
                raise ValueError(f"{where}: {nm}: expected {self.sizes[nm]} numbers, got {a.shape}")
            prepared[nm] = flat
        split = self.names.index("theta_hat") if "theta_hat" in self.names else len(self.names)
        self.gains = tuple(prepared[a] for a in self.names[:split] if a not in LIVE)
        self.adapt = tuple(prepared[a] for a in self.names[split + 1 :] if a not in LIVE)
        self.model = model
        self._consts = prepared

    def explain(self, args: tuple) -> Any:
        """The call declined (None): convert the per-sample arguments and retry, or raise.

        Raises:
            ValueError: an argument has the wrong shape or is not finite (named), or the
                output is not finite (overflow).
            numpy.linalg.LinAlgError: the step solves with a singular H(q, theta) (Craig's
                H_hat(q) = H(q, theta_hat); Algorithm 3.1; Hogan's mobility form).
        """
        fixed = []
        for nm, x in zip(self.names, args):
            a = _as_float(f"{self.where}: {nm}", x) if nm in LIVE else x
            if nm in LIVE:
                if a.shape != (self.sizes[nm],):
                    raise ValueError(
                        f"{self.where}: {nm}: expected shape ({self.sizes[nm]},), got {a.shape}"
                    )
                if not np.isfinite(a).all():
                    j = int(np.flatnonzero(~np.isfinite(a))[0])
                    raise ValueError(f"{self.where}: {nm}: non-finite value {a[j]} at index {j}")
                a = np.ascontiguousarray(a)
            fixed.append(a)
        r = self.fn(*fixed)
        if r is not None:
            return r
        for nm in _SOLVES_H.get(self.name, ()):
            th = fixed[self.names.index(nm)] if nm in LIVE else self._consts[nm]
            sv = np.linalg.svd(self.model.H(fixed[0], th), compute_uv=False)
            if not sv[-1] > 1e-13 * sv[0]:
                raise np.linalg.LinAlgError(
                    f"{_LAW.get(self.name, 'Algorithm 3.1')}: the mass matrix H(q, {nm}) is "
                    "singular, so the step is undefined; keep the estimates physical "
                    "(bounds=...) or lower Gamma"
                )
        raise ValueError(f"{self.where}: non-finite output from finite inputs (overflow)")


class FusedUpdate:
    """The estimate of a fused adaptive law: theta_hat (r,), and the map back to p_hat.

    Raises:
        ValueError: the unknowns move entries outside the spec's unknown ones, or bounds on a
            basis where a theta entry moves with several coordinates (a box on p is then not
            a box on theta_u).
    """

    def __init__(
        self,
        unknowns: Unknowns,
        Gamma: np.ndarray,
        bounds: tuple[np.ndarray, np.ndarray] | None,
        u_columns: np.ndarray,
        where: str,
    ) -> None:
        P = unknowns.P
        outside = np.ones(P.shape[0], dtype=bool)
        outside[u_columns] = False
        if np.any(P[outside] != 0):
            j = int(np.flatnonzero(np.any(P[outside] != 0, axis=1))[0])
            raise ValueError(
                f"fused=True: {where}: the adapted directions move theta entry "
                f"{int(np.flatnonzero(outside)[j])}, not one of the spec's unknown entries "
                f"(2.40) that the generated step updates; use fused=False"
            )
        Pu = P[u_columns]
        self.Gamma_u = Pu @ Gamma @ Pu.T
        ru = len(u_columns)
        lo, hi = np.full(ru, -np.inf), np.full(ru, np.inf)
        if bounds is not None and unknowns.index is not None:
            pos = np.searchsorted(u_columns, unknowns.index)
            lo[pos], hi[pos] = bounds
        elif bounds is not None:  # theta_u = offset + P_u p, each entry moved by one p_k
            rows, cols = np.nonzero(Pu)
            if np.any(np.bincount(rows, minlength=ru) > 1):
                raise ValueError(
                    f"fused=True: {where}: bounds need unknowns whose theta entries each move "
                    "with one coordinate (a column selection, Unknowns.body_masses with one "
                    "body per entry): a box on p is not a box on theta_u; use fused=False"
                )
            # p_k in [lo_k, hi_k] <=> theta_i between offset_i + P_ik lo_k and offset_i + P_ik hi_k
            c, off = Pu[rows, cols], unknowns.offset[u_columns][rows]
            a, b = off + c * bounds[0][cols], off + c * bounds[1][cols]
            lo[rows], hi[rows] = np.minimum(a, b), np.maximum(a, b)
        self.lo, self.hi = lo, hi
        self.index = unknowns.index
        self._pinv = None if self.index is not None else np.linalg.pinv(P)
        self.offset = unknowns.offset

    def p_of(self, theta_hat: np.ndarray) -> np.ndarray:
        """(p,) coordinates of the estimate theta_hat (exact for a column selection)."""
        if self.index is not None:
            return theta_hat[self.index]
        assert self._pinv is not None
        return self._pinv @ (theta_hat - self.offset)


def fused_step(model: Any, name: str, live: tuple[str, ...], consts: dict) -> FusedStep:
    """The generated step `name` of `model` with `consts` bound (see :class:`FusedStep`)."""
    return FusedStep(model, name, live, consts)
