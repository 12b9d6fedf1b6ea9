"""The load distribution problem of Section 4.3 and its answer, with the argument checks.

:class:`LoadProblem` holds one sample's data (4.25) and refuses bad data at construction with
:class:`LoadProblemError` naming the field; :class:`Distribution` is what every solver of
:mod:`.load_distribution` returns. The checks (``_real``, ``_number``, ...) are shared by the
solvers. Everything here is re-exported by :mod:`.load_distribution`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np


class SingularLoadProblemError(np.linalg.LinAlgError, ValueError):
    """The Newton Hessian is singular (``rank [J_1 ... J_K] < m``, (4.36)) and no ``mu`` given."""


class LoadProblemError(ValueError):
    """A bad argument or bad problem data; the one-line message names the argument or field."""


def _show(v: object) -> str:
    """`v` in a message, on one line and short (numpy wraps and elides long arrays)."""
    if isinstance(v, np.ndarray) or isinstance(v, (list, tuple)) and len(v) > 6:
        a = np.asarray(v, dtype=object).ravel()
        items = ", ".join(repr(x) for x in a[:6]) + (", ..." if a.size > 6 else "")
        return f"[{items}] (shape {np.shape(v)})"
    return " ".join(repr(v).split())[:120]


def _real(name: str, v: object) -> np.ndarray:
    """`v` as a float array; a one-line LoadProblemError naming `name` if it is not all finite
    numbers (a NaN in the data would otherwise come back as a NaN share marked converged)."""
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise LoadProblemError(f"{name}: expected numbers, got {_show(v)}") from None
    if np.isfinite(a).all():  # the common case, without flatnonzero's index array
        return a
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise LoadProblemError(f"{name}: not finite ({a.ravel()[bad[0]]} at flat index {bad[0]})")
    return a


def _read_only(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=float)  # a copy: the caller's array stays the caller's
    out.flags.writeable = False
    return out


def _int_at_least(name: str, v: object, low: int) -> int:
    """`v` as an int >= `low` (bools and non-integral numbers refused)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < low:
        raise LoadProblemError(f"{name}: expected an integer >= {low}, got {_show(v)}")
    return int(v)


def _number(name: str, v: object, low: float, strict: bool = False) -> float:
    """`v` as a finite float >= `low` (> `low` if `strict`); bools refused."""
    try:
        if isinstance(v, (bool, np.bool_, str, bytes)):
            raise TypeError
        x = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise LoadProblemError(f"{name}: expected a number, got {_show(v)}") from None
    if not np.isfinite(x) or x < low or (strict and x == low):
        raise LoadProblemError(f"{name}: expected a finite number {'>' if strict else '>='} "
                               f"{low:g}, got {_show(v)}")  # fmt: skip
    return x


def _check_problem(problem: object) -> None:
    if not isinstance(problem, LoadProblem):
        raise LoadProblemError(f"problem: expected a LoadProblem, got {type(problem).__name__}")


@dataclass(frozen=True)
class LoadProblem:
    """One sample's distribution problem (4.25).

    Args:
        f: (m,) the load (the object's required force, (4.20)).
        J: per arm, (m, n_k) the gripper's Jacobian rows matching f (``J_k^T`` maps a gripper
            force to joint torques).
        p_hat: per arm, (n_k,) the torque for the arm's own motion (4.22).
        b: per arm, (n_k,) positive torque bounds (4.18).
    """

    f: np.ndarray
    J: Sequence[np.ndarray]
    p_hat: Sequence[np.ndarray]
    b: Sequence[np.ndarray]
    #: normalized()'s (p_k, Q_k) on all components, computed on first use: a sample's
    #: solvers and checks ask for it several times (the data are not to be changed after)
    _norm: tuple[list, list] | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        f = _real("f", self.f)
        try:
            sizes = [len(self.J), len(self.p_hat), len(self.b)]  # type: ignore[arg-type]
        except TypeError:
            raise LoadProblemError("J, p_hat, b: expected one entry per arm each") from None
        K = sizes[0]
        if K < 2 or not (sizes[1] == sizes[2] == K):
            raise LoadProblemError(f"J, p_hat, b: one per arm, K >= 2; got {sizes[0]}, "
                                   f"{sizes[1]}, {sizes[2]}")  # fmt: skip
        if f.ndim != 1:
            raise LoadProblemError(f"f: expected a load vector (m,), got shape {f.shape}")
        frozen = []
        for k, (J, p, b) in enumerate(zip(self.J, self.p_hat, self.b)):
            J, p, b = (_real(f"{name}[{k}]", v) for name, v in (("J", J), ("p_hat", p), ("b", b)))
            if J.shape != (f.size, p.size) or b.shape != p.shape or p.ndim != 1:
                raise LoadProblemError(
                    f"arm {k + 1}: J must be (m, n) = ({f.size}, {p.size}) and b (n,), got "
                    f"J {J.shape}, p_hat {p.shape}, b {b.shape}"
                )
            if not (b > 0).all():
                raise LoadProblemError(f"b[{k}]: torque bounds must be > 0, got {_show(b)}")
            frozen.append(tuple(_read_only(v) for v in (J, p, b)))
        # the problem keeps read-only copies: normalized() is computed once and kept, so data
        # changed in place afterwards would otherwise leave it (and every answer) stale
        object.__setattr__(self, "f", _read_only(f))
        for name, vals in zip(("J", "p_hat", "b"), zip(*frozen)):
            object.__setattr__(self, name, vals)

    @property
    def K(self) -> int:
        return len(self.J)

    @property
    def m(self) -> int:
        return int(np.size(self.f))

    def normalized(self, cols: np.ndarray | None = None) -> tuple[list, list]:
        """(p_k, Q_k) of (4.25) on the load components `cols` (default all; that one kept,
        the same lists and arrays on every call: read them, do not change them)."""
        if cols is None and self._norm is not None:
            return self._norm
        f = np.asarray(self.f, dtype=float)
        every = cols is None
        cols = np.arange(f.size) if cols is None else cols
        ps = [np.asarray(p) / np.asarray(b) for p, b in zip(self.p_hat, self.b)]
        Qs = [(np.asarray(J)[cols].T * f[cols]) / np.asarray(b)[:, None]
              for J, b in zip(self.J, self.b)]  # fmt: skip
        if every:
            object.__setattr__(self, "_norm", (ps, Qs))  # frozen: set once, on first use
        return ps, Qs

    def torques(self, lam: np.ndarray) -> list[np.ndarray]:
        """Normalized joint torques tau_k (n_k,) of the shares lam (K, m)."""
        ps, Qs = self.normalized()
        return [p + Q @ l for p, Q, l in zip(ps, Qs, lam)]


@dataclass
class Distribution:
    """A solution: lam (K, m) the factors (rows sum to... columns sum to 1), tau_inf per arm,
    admissible (all <= 1), iterations, converged, line_search (a step was shortened), seconds."""

    lam: np.ndarray
    tau_inf: np.ndarray
    iterations: int = 0
    converged: bool = True
    line_search: bool = False
    seconds: float = 0.0
    method: str = ""
    info: dict = field(default_factory=dict)

    @property
    def admissible(self) -> bool:
        return bool(self.tau_inf.max() <= 1.0)

    @property
    def tau_max(self) -> float:
        return float(self.tau_inf.max())
