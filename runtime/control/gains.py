"""Gains: checked conversion of scalars, diagonals and matrices, and their cheap application.

A gain is given as a scalar (times I), an (n,) diagonal or an (n, n) matrix; positive definite
unless said otherwise. A positive definite matrix must be symmetric to ``SPD_SYMMETRY_TOL``
(1e-12) times max(1, max |G_ij|) and its Cholesky factorization meet only positive pivots: the
rule the generated C steps check on the same arguments (``[checked: symmetric positive
definite]`` in ``<robot>_control.h``). Errors name the gain (``Kp: diagonal entries must be
positive ...``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "gain_matrix",
    "critically_damped",
    "physical_bounds",
    "check_dt",
    "as_vec",
    "is_diag",
    "mat_or_diag",
    "apply",
    "refuse_bool",
    "SPD_SYMMETRY_TOL",
]


def refuse_bool(name: str, value: Any) -> None:
    """Raise ValueError if `value` is a boolean (``True``, ``np.bool_``, a bool array): numpy
    reads ``True`` as 1.0, so ``dt=True`` would silently be a 1 s sample and ``Kp=True`` a
    unit gain."""
    if isinstance(value, (bool, np.bool_)) or getattr(value, "dtype", None) == np.bool_:
        raise ValueError(f"{name}: expected numbers, got booleans ({value!r:.80})")
    if isinstance(value, (list, tuple)):
        try:
            kind = np.asarray(value).dtype.kind
        except (TypeError, ValueError):  # ragged: the caller's conversion names it
            return
        if kind == "b":
            raise ValueError(f"{name}: expected numbers, got booleans ({value!r:.80})")
    if isinstance(value, np.ma.MaskedArray):
        raise ValueError(
            f"{name}: a masked array (numpy.ma) is not accepted: its mask would be ignored"
        )


def gain_matrix(
    name: str, value: Any, n: int, *, diagonal: bool = False, definite: bool = True
) -> np.ndarray:
    """A gain as an (n, n) matrix: a scalar (times I), an (n,) diagonal or an (n, n) matrix.

    Args:
        name: the gain's name, used in error messages (e.g. ``"Kp"``).
        value: the gain.
        n: size.
        diagonal: the theory needs a diagonal gain (off-diagonal entries must be 0).
        definite: require symmetric positive definite (else only finite).

    Raises:
        ValueError: naming the gain and what is wrong with it (booleans are refused).
    """
    refuse_bool(name, value)
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a number, {n} numbers or an {n}x{n} matrix") from exc
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: non-finite entries {a.tolist()}")
    if a.ndim == 0:
        if definite and not a > 0:
            raise ValueError(f"{name}: must be positive (positive definite gain), got {float(a)}")
        return float(a) * np.eye(n)
    if a.shape == (n,):
        if definite and not (a > 0).all():
            j = int(np.flatnonzero(~(a > 0))[0])
            raise ValueError(
                f"{name}: diagonal entries must be positive (positive definite gain), "
                f"got {name}[{j}] = {a[j]}"
            )
        return np.diag(a)
    if a.shape != (n, n):
        raise ValueError(f"{name}: expected a scalar, shape ({n},) or ({n}, {n}), got {a.shape}")
    off = a - np.diag(np.diag(a))
    if diagonal and np.any(off != 0):
        raise ValueError(f"{name}: must be diagonal (one gain per joint), got off-diagonal entries")
    if definite:
        tol = SPD_SYMMETRY_TOL * max(1.0, float(np.abs(a).max()))
        asym = float(np.abs(a - a.T).max())
        if not asym <= tol:
            raise ValueError(
                f"{name}: must be symmetric positive definite, got a non-symmetric matrix "
                f"(max |{name} - {name}^T| = {asym:.3g} > {tol:.3g})"
            )
        a = 0.5 * (a + a.T)
        j = _cholesky_fails(a)
        if j >= 0:
            eig = np.linalg.eigvalsh(a)[0]
            raise ValueError(
                f"{name}: must be positive definite, smallest eigenvalue {eig:.6g} "
                f"(Cholesky pivot {j} not > 0)"
            )
    return a


#: symmetry tolerance of a positive definite gain matrix, relative to max(1, max |G_ij|): the
#: generated C steps (``rd_spd`` in ``<robot>_control.c``) check the same number
SPD_SYMMETRY_TOL = 1e-12


def _cholesky_fails(a: np.ndarray) -> int:
    """-1 if the Cholesky factorization of the symmetric `a` meets only positive pivots, else
    the first failing pivot: the loop of the generated C's ``rd_spd``, in the same order, so
    the Python classes and a C caller accept the same matrices."""
    n = a.shape[0]
    L = [[0.0] * n for _ in range(n)]
    for j in range(n):
        for i in range(j, n):
            s = float(a[i, j])
            for k in range(j):
                s -= L[i][k] * L[j][k]
            if i == j:
                if not s > 0.0:
                    return j
                L[j][j] = math.sqrt(s)
            else:
                L[i][j] = s / L[j][j]
    return -1


def critically_damped(omega: Any, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(1.13) ``Kp = diag(omega^2)``, ``Kv = diag(2 omega)``: critically damped error dynamics.

    Args:
        omega: natural frequency (rad/s), scalar or (n,).
    Returns:
        (Kp, Kv), each (n, n), in 1/s^2 and 1/s.
    """
    w = np.diag(gain_matrix("omega", omega, n, diagonal=True))
    return np.diag(w * w), np.diag(2.0 * w)


def physical_bounds(names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Box bounds keeping estimates physical, for adapted parameters called `names`.

    Lower bound 0 for masses (``m_b``), ``m p_x^2``-type entries (``mpxx``, ``mpyy``, ``mpzz``),
    principal moments (``Ixx``, ``Iyy``, ``Izz``), armature and friction (``Ia``, ``Fv``, ``Fc``);
    everything else is unbounded. Returns ``(lo, hi)``, each (p,).
    """
    nonneg = ("m", "mpxx", "mpyy", "mpzz", "Ixx", "Iyy", "Izz", "Ia", "Fv", "Fc")
    lo = np.array([0.0 if nm.rsplit("_", 1)[0] in nonneg else -np.inf for nm in names])
    return lo, np.full(len(names), np.inf)


def check_dt(dt: Any) -> float:
    """A sample time (s): a finite positive number (not a boolean)."""
    refuse_bool("dt", dt)
    try:
        d = float(dt)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"dt: sample time must be a positive number (s), got {dt!r}") from exc
    if not (np.isfinite(d) and d > 0):
        raise ValueError(f"dt: sample time must be positive (s), got {dt!r}")
    return d


def as_vec(x: Any, n: int, name: str) -> np.ndarray:
    """`x` as an (n,) float array; ValueError naming `name` (booleans and strings refused)."""
    refuse_bool(name, x)
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected {n} real numbers, got {x!r}") from exc
    if a.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    return a


def is_diag(M: np.ndarray) -> bool:
    return bool(np.all(M == np.diag(np.diag(M))))


def mat_or_diag(M: np.ndarray) -> np.ndarray:
    """Diagonal gains are applied elementwise (cheaper); full ones as matrices."""
    return np.diag(M).copy() if is_diag(M) else M


def apply(G: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``G v`` for a gain from :func:`mat_or_diag` (a diagonal as a vector, else a matrix)."""
    return G * v if G.ndim == 1 else G @ v
