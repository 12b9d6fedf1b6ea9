"""Joint-space position controllers of thesis Section 1.1 and 2.3.9, as digital controllers.

Every controller is an object with its own state (the parameter estimate, filters), a sample time
``dt`` (s) and one method::

    tau = ctrl.step(q, qd, q_des, qd_des, qdd_des, qdd=None)      # all (n,), tau in N m (N)

called once per sample; between samples the torque is held (zero-order hold, see
:mod:`regdyn.runtime.simulate`). Adaptive controllers compute the torque with the current
estimate, then advance the estimate by one explicit Euler step ``theta_hat += dt * theta_hat_dot``,
as the real robot's controller does at its own rate.

Controllers (thesis equations):

* :class:`PD` (1.2) and :class:`PDGravity` (1.8);
* :class:`ComputedTorque` (1.9)-(1.13), evaluated as ``Y(q, qd, qdd_star) theta`` (3.6 form);
* :class:`Craig` adaptive (1.15)-(1.30);
* :class:`SlotineLi` adaptive (1.32)-(1.36) with the Slotine-Li regressor ``Y_sl``;
* :class:`ModifiedSlotineLi` (2.108)-(2.115) with ``Y(q, qd, qdd_r)``;
* :class:`QuasiComputedTorque` (2.116)-(2.119), the modified Slotine-Li with ``Lambda = lam I``
  and ``K = lam H_hat``.

Notation (STYLE.md): ``q_tilde = q - q_des`` (Slotine-Li), ``e = q_des - q`` (PD, computed
torque, Craig, as in the thesis), ``qd_r = qd_des - Lambda q_tilde``, ``s = qd - qd_r``.

Adaptation acts on the unknown parameters only (2.115): the estimate is
``theta_hat = offset + P p_hat`` where ``p_hat`` (p,) is adapted and ``offset`` (the known part) is
fixed. By default ``P`` selects the entries of the model's ``unknown`` mask
(:meth:`Unknowns.from_mask`); :meth:`Unknowns.linear` takes any basis, e.g. one column for a
payload mass with a known centre of mass (theta's payload block is linear in the mass).
Optional box bounds on ``p_hat`` keep the estimate physical (off by default); with a diagonal
Gamma the clipping is the projection in the Gamma^-1 metric, which keeps the Lyapunov
arguments valid.

The controllers need only a :class:`DynamicsModel` (the generated robot object of
``regdyn.load(name)``, or any object with the same attributes). This module imports numpy only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

__all__ = [
    "DynamicsModel",
    "Unknowns",
    "gain_matrix",
    "critically_damped",
    "physical_bounds",
    "Controller",
    "PD",
    "PDGravity",
    "ComputedTorque",
    "Craig",
    "SlotineLi",
    "ModifiedSlotineLi",
    "QuasiComputedTorque",
]


class DynamicsModel(Protocol):
    """The part of the generated robot object the controllers use.

    Parameters theta are in the thesis 16 layout (2.97), shape (r,). Positions in rad (m for
    prismatic joints), velocities per s, accelerations per s^2, torques N m (N).
    """

    @property
    def n(self) -> int:
        """Number of joints."""
        ...

    @property
    def theta(self) -> np.ndarray:
        """(r,) parameters of the spec."""
        ...

    @property
    def theta_names(self) -> Sequence[str]:
        """r names, e.g. ``m_5`` (payload mass), ``Fv_2``."""
        ...

    @property
    def unknown(self) -> np.ndarray:
        """(r,) bool mask of the entries that involve the spec's unknown parameters."""
        ...

    def Y(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """(n, r) regressor: ``Y theta = H qdd + C(q, qd) qd + g + friction(qd)``."""
        ...

    def Y_sl(
        self, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray, qdd_r: np.ndarray
    ) -> np.ndarray:
        """(n, r) Slotine-Li regressor: ``H qdd_r + C(q, qd) qd_r + g + Fv qd + Fc sign(qd)``."""
        ...

    def H(self, q: np.ndarray, theta: np.ndarray | None = None) -> np.ndarray:
        """(n, n) mass matrix at parameters theta (default: the spec's)."""
        ...

    def g(self, q: np.ndarray, theta: np.ndarray | None = None) -> np.ndarray:
        """(n,) gravity torque at parameters theta (default: the spec's)."""
        ...


# --------------------------------------------------------------------------------------------
# gains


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
        ValueError: naming the gain and what is wrong with it.
    """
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
        scale = max(1.0, float(np.abs(a).max()))
        if not np.allclose(a, a.T, rtol=0, atol=1e-12 * scale):
            raise ValueError(
                f"{name}: must be symmetric positive definite, got a non-symmetric matrix"
            )
        eig = np.linalg.eigvalsh(0.5 * (a + a.T))
        if eig[0] <= 0:
            raise ValueError(f"{name}: must be positive definite, smallest eigenvalue {eig[0]:.6g}")
        a = 0.5 * (a + a.T)
    return a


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


@dataclass(frozen=True)
class Unknowns:
    """Which parameters adapt: ``theta_hat = offset + P @ p_hat``.

    Attributes:
        P: (r, p) basis of the adapted directions. offset: (r,) fixed (known) part.
        p0: (p,) initial adapted coordinates. names: p names.
        index: (p,) theta indices when P is a column selection (mask case), else None.
    """

    P: np.ndarray
    offset: np.ndarray
    p0: np.ndarray
    names: tuple[str, ...]
    index: np.ndarray | None = None

    @classmethod
    def from_mask(
        cls, theta0: np.ndarray, mask: np.ndarray, names: Sequence[str] | None = None
    ) -> Unknowns:
        """Adapt the entries of theta where `mask` is True, starting at theta0's values."""
        theta0 = np.asarray(theta0, dtype=float)
        m = np.asarray(mask)
        if m.dtype != bool or m.shape != theta0.shape:
            raise ValueError(f"unknown: expected a bool mask of shape {theta0.shape}")
        idx = np.flatnonzero(m)
        if idx.size == 0:
            raise ValueError("unknown: no parameter is marked unknown, nothing to adapt")
        P = np.zeros((theta0.size, idx.size))
        P[idx, np.arange(idx.size)] = 1.0
        offset = theta0.copy()
        offset[idx] = 0.0
        ids = idx.tolist()
        nm = (
            tuple(names[i] for i in ids) if names is not None else tuple(f"theta[{i}]" for i in ids)
        )
        return cls(P=P, offset=offset, p0=theta0[idx].copy(), names=nm, index=idx)

    @classmethod
    def linear(
        cls, P: np.ndarray, offset: np.ndarray, p0: Any, names: Sequence[str] | None = None
    ) -> Unknowns:
        """Adapt coordinates p of an arbitrary basis: ``theta_hat = offset + P p``."""
        P = np.asarray(P, dtype=float)
        if P.ndim == 1:  # one direction
            P = P[:, None]
        offset = np.asarray(offset, dtype=float)
        p0a = np.atleast_1d(np.asarray(p0, dtype=float))
        if P.shape != (offset.size, p0a.size):
            raise ValueError(
                f"unknown: basis P must have shape ({offset.size}, {p0a.size}), got {P.shape}"
            )
        nm = tuple(names) if names is not None else tuple(f"p[{k}]" for k in range(p0a.size))
        return cls(P=P, offset=offset.copy(), p0=p0a.copy(), names=nm)

    @classmethod
    def body_masses(
        cls,
        theta_ref: np.ndarray,
        bodies: Sequence[int],
        masses0: Any,
        names: Sequence[str] | None = None,
    ) -> Unknowns:
        """Adapt only the masses of some bodies, their centres of mass being known.

        A body's block of (2.97) is ``[m, m p, m p p^T entries, I_c]``: linear in m for a fixed
        com p, with direction ``[1, p, p p^T entries, 0]``, read off `theta_ref` (which must
        give the body a positive mass). I_c stays at its value in `theta_ref`.

        Args:
            theta_ref: (r,) reference parameters (16 layout), e.g. the spec's.
            bodies: 0-based body indices (links 0..n-1, the payload is body n).
            masses0: initial mass estimates (kg), one per body.
            names: coordinate names (default ``m_<body+1>``).
        """
        th = np.asarray(theta_ref, dtype=float)
        m0 = np.atleast_1d(np.asarray(masses0, dtype=float))
        if m0.shape != (len(bodies),):
            raise ValueError(f"masses0: expected {len(bodies)} values, got {m0.shape}")
        P = np.zeros((th.size, len(bodies)))
        offset = th.copy()
        for k, b in enumerate(bodies):
            blk = slice(16 * b, 16 * b + 10)
            m_ref = th[16 * b]
            if not m_ref > 0:
                raise ValueError(f"theta_ref: body {b + 1} has mass {m_ref}, need > 0 for its com")
            P[blk, k] = th[blk] / m_ref
            offset[blk] = 0.0
        nm = tuple(names) if names is not None else tuple(f"m_{b + 1}" for b in bodies)
        return cls(P=P, offset=offset, p0=m0.copy(), names=nm)

    def theta(self, p: np.ndarray) -> np.ndarray:
        """(r,) full parameter vector of coordinates p."""
        return self.offset + self.P @ p


# --------------------------------------------------------------------------------------------
# base classes


def _as_vec(x: Any, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    return a


def _check_dt(dt: Any) -> float:
    d = float(dt)
    if not (np.isfinite(d) and d > 0):
        raise ValueError(f"dt: sample time must be positive (s), got {dt!r}")
    return d


class Controller:
    """Base class: sample time ``dt`` (s), ``n`` joints, ``step`` (see module docstring)."""

    n: int
    dt: float
    #: True for controllers that adapt a parameter estimate
    adaptive = False

    def step(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        q_des: np.ndarray,
        qd_des: np.ndarray,
        qdd_des: np.ndarray,
        qdd: np.ndarray | None = None,
    ) -> np.ndarray:
        """One control sample: measured state and desired sample -> torque (n,)."""
        raise NotImplementedError

    def reset(self) -> None:
        """Back to the initial state (estimate, filters)."""


class _Adaptive(Controller):
    """Holds ``p_hat`` (adapted coordinates), ``theta_hat``, Gamma and optional bounds."""

    adaptive = True

    def __init__(
        self,
        model: DynamicsModel,
        Gamma: Any,
        dt: float,
        theta0: Any = None,
        unknown: Unknowns | np.ndarray | None = None,
        bounds: tuple[Any, Any] | None = None,
    ) -> None:
        self.model = model
        self.n = int(model.n)
        self.dt = _check_dt(dt)
        th0 = np.array(model.theta if theta0 is None else theta0, dtype=float)
        if th0.shape != np.shape(model.theta):
            raise ValueError(f"theta0: expected shape {np.shape(model.theta)}, got {th0.shape}")
        if unknown is None:
            unknown = Unknowns.from_mask(th0, np.asarray(model.unknown), model.theta_names)
        elif not isinstance(unknown, Unknowns):
            unknown = Unknowns.from_mask(th0, np.asarray(unknown), model.theta_names)
        self.unknowns = unknown
        p = unknown.p0.size
        self.Gamma = gain_matrix("Gamma", Gamma, p)
        # dt Gamma (diagonal: as a vector), with both signs, for the Euler step of _advance
        step = self.dt * (np.diag(self.Gamma).copy() if _is_diag(self.Gamma) else self.Gamma)
        self._step_gain = {1: step, -1: -step}
        if bounds is None:
            self.bounds = None
        else:
            lo = np.broadcast_to(np.asarray(bounds[0], dtype=float), (p,)).copy()
            hi = np.broadcast_to(np.asarray(bounds[1], dtype=float), (p,)).copy()
            if np.any(lo > hi):
                raise ValueError(f"bounds: lower bound above upper bound {lo} > {hi}")
            if np.any(unknown.p0 < lo) or np.any(unknown.p0 > hi):
                raise ValueError(f"bounds: initial estimate {unknown.p0} outside [{lo}, {hi}]")
            self.bounds = (lo, hi)
        self.reset()

    def reset(self) -> None:
        self.p_hat = self.unknowns.p0.copy()

    @property
    def theta_hat(self) -> np.ndarray:
        """(r,) current full estimate ``offset + P p_hat`` (a new array)."""
        return self.unknowns.theta(self.p_hat)

    def _Yu(self, Y: np.ndarray) -> np.ndarray:
        """(n, p) regressor of the adapted coordinates, Y P."""
        idx = self.unknowns.index
        return Y[:, idx] if idx is not None else Y @ self.unknowns.P

    def _torque(self, Y: np.ndarray, Yu: np.ndarray) -> np.ndarray:
        """``Y theta_hat = Y offset + (Y P) p_hat``: known part plus adapted part (2.115)."""
        return Y @ self.unknowns.offset + Yu @ self.p_hat

    def _advance(self, grad: np.ndarray, sign: int) -> None:
        """Explicit Euler ``p_hat += dt * sign * Gamma grad``, projected onto the bounds.

        ``sign * Gamma grad`` is the continuous-time update law p_hat_dot.
        """
        p = self.p_hat + _apply(self._step_gain[sign], grad)
        if self.bounds is not None:
            np.clip(p, self.bounds[0], self.bounds[1], out=p)
        self.p_hat = p


def _is_diag(M: np.ndarray) -> bool:
    return bool(np.all(M == np.diag(np.diag(M))))


def _mat_or_diag(M: np.ndarray) -> np.ndarray:
    """Diagonal gains are applied elementwise (cheaper); full ones as matrices."""
    return np.diag(M).copy() if _is_diag(M) else M


def _apply(G: np.ndarray, v: np.ndarray) -> np.ndarray:
    return G * v if G.ndim == 1 else G @ v


# --------------------------------------------------------------------------------------------
# non-adaptive


class PD(Controller):
    """(1.2) Independent joint PD: ``tau = Kp e + Kv de``, ``e = q_des - q``.

    Without gravity compensation the arm settles with the offset ``e = Kp^-1 g(q)`` (Section
    1.1.1) when the desired motion stops.

    Args:
        Kp: position gain (N m/rad), Kv: velocity gain (N m s/rad): scalar, (n,) or (n, n),
            symmetric positive definite.
        n: joints (needed when both gains are scalars).
        dt: sample time (s).
    """

    def __init__(self, Kp: Any, Kv: Any, n: int | None = None, dt: float = 0.005) -> None:
        if n is None:
            sizes = [np.size(g) for g in (Kp, Kv) if np.ndim(g) > 0]
            if not sizes:
                raise ValueError("n: give the number of joints when Kp and Kv are scalars")
            n = int(np.shape(Kp if np.ndim(Kp) > 0 else Kv)[0])
        self.n = int(n)
        self.dt = _check_dt(dt)
        self.Kp = gain_matrix("Kp", Kp, self.n)
        self.Kv = gain_matrix("Kv", Kv, self.n)
        self._kp, self._kv = _mat_or_diag(self.Kp), _mat_or_diag(self.Kv)

    def step(self, q, qd, q_des, qd_des, qdd_des, qdd=None) -> np.ndarray:
        """(1.2) torque (n,) N m from the errors e = q_des - q (rad), de (rad/s)."""
        e = np.subtract(q_des, q)
        de = np.subtract(qd_des, qd)
        return _apply(self._kp, e) + _apply(self._kv, de)


class PDGravity(PD):
    """(1.8) PD plus gravity compensation: ``tau = Kp e + Kv de + g(q)``.

    Args:
        model: dynamics model; theta: (r,) parameters for g (default: the model's).
        Kp, Kv, dt: as :class:`PD`.
    """

    def __init__(
        self, model: DynamicsModel, Kp: Any, Kv: Any, dt: float = 0.005, theta: Any = None
    ) -> None:
        super().__init__(Kp, Kv, n=model.n, dt=dt)
        self.model = model
        self.theta = np.array(model.theta if theta is None else theta, dtype=float)

    def step(self, q, qd, q_des, qd_des, qdd_des, qdd=None) -> np.ndarray:
        """(1.8) torque (n,) N m."""
        return super().step(q, qd, q_des, qd_des, qdd_des) + self.model.g(q, self.theta)


class ComputedTorque(Controller):
    """(1.9)-(1.13) Computed torque: ``tau = Y(q, qd, qdd_star) theta`` (the (3.6) form of
    ``H qdd_star + C qd + g``, friction included), with (1.11)
    ``qdd_star = qdd_des + Kv de + Kp e``. With exact parameters the error obeys (1.12)
    ``de' + Kv de + Kp e = 0``.

    Args:
        model: dynamics model. theta: (r,) parameters used (default: the model's; pass wrong
            ones to study model error).
        Kp (1/s^2), Kv (1/s): scalar, (n,) or (n, n) symmetric positive definite; see
            :func:`critically_damped` for (1.13).
        dt: sample time (s).
    """

    def __init__(
        self, model: DynamicsModel, Kp: Any, Kv: Any, dt: float = 0.005, theta: Any = None
    ) -> None:
        self.model = model
        self.n = int(model.n)
        self.dt = _check_dt(dt)
        self.Kp = gain_matrix("Kp", Kp, self.n)
        self.Kv = gain_matrix("Kv", Kv, self.n)
        self._kp, self._kv = _mat_or_diag(self.Kp), _mat_or_diag(self.Kv)
        self.theta = np.array(model.theta if theta is None else theta, dtype=float)
        if self.theta.shape != np.shape(model.theta):
            raise ValueError(
                f"theta: expected shape {np.shape(model.theta)}, got {self.theta.shape}"
            )

    def step(self, q, qd, q_des, qd_des, qdd_des, qdd=None) -> np.ndarray:
        """(1.9) torque (n,) N m."""
        e = np.subtract(q_des, q)
        de = np.subtract(qd_des, qd)
        qdd_star = qdd_des + _apply(self._kv, de) + _apply(self._kp, e)
        return self.model.Y(q, qd, qdd_star) @ self.theta


# --------------------------------------------------------------------------------------------
# adaptive


class Craig(_Adaptive):
    """Craig's adaptive computed torque, (1.15)-(1.30).

    Control (1.15)/(1.16): ``tau = Y(q, qd, qdd_star) theta_hat``, ``qdd_star = qdd_des + Kv de
    + Kp e``, ``e = q_des - q``. Update (1.30) with the filtered error (1.20)
    ``e1 = de + Psi e``::

        p_hat_dot = Gamma (Y(q, qd, qdd) P)^T H_hat(q)^-1 e1

    with the *measured* acceleration qdd (the error equation (1.18) is
    ``Y(q, qd, qdd) theta_tilde``) and ``H_hat^-1 e1`` by a linear solve (no inverse).

    Strict positive realness (1.21): ``(s + psi_j) / (s^2 + kv_j s + kp_j)`` has real part
    ``(psi_j kp_j + (kv_j - psi_j) w^2) / |.|^2`` on the imaginary axis, so with kp_j, kv_j > 0
    it is SPR iff ``0 < psi_j < kv_j``. Kp, Kv, Psi must be diagonal (one filter per joint).

    Acceleration: pass the measured ``qdd`` to :meth:`step` (simulation), or set
    ``qdd_source="filtered"`` to estimate it by a filtered difference of the velocity samples,
    ``a_k = a_{k-1} + dt / (tf + dt) ((qd_k - qd_{k-1}) / dt - a_{k-1})`` (first-order low-pass,
    time constant ``tf`` s; it lags by about tf + dt / 2).

    Args:
        model: dynamics model. Kp (1/s^2), Kv (1/s), Psi (1/s): positive scalars or (n,) or
            diagonal (n, n). Gamma: adaptation gain (p, p) positive definite (scalar, (p,)).
        dt: sample time (s). theta0: (r,) initial estimate (default: the model's theta).
        unknown: :class:`Unknowns`, a bool mask (r,), or None (the model's ``unknown``).
        bounds: optional (lo, hi) box on the adapted coordinates, e.g. :func:`physical_bounds`.
        qdd_source: ``"measured"`` (qdd must be passed) or ``"filtered"``. qdd_filter_tc: tf (s).

    Raises:
        ValueError: a gain is not positive/diagonal, or Psi violates 0 < psi_j < kv_j.
    """

    def __init__(
        self,
        model: DynamicsModel,
        Kp: Any,
        Kv: Any,
        Psi: Any,
        Gamma: Any,
        dt: float = 0.005,
        theta0: Any = None,
        unknown: Unknowns | np.ndarray | None = None,
        bounds: tuple[Any, Any] | None = None,
        qdd_source: str = "measured",
        qdd_filter_tc: float = 0.02,
    ) -> None:
        n = int(model.n)
        self.Kp = gain_matrix("Kp", Kp, n, diagonal=True)
        self.Kv = gain_matrix("Kv", Kv, n, diagonal=True)
        self.Psi = gain_matrix("Psi", Psi, n, diagonal=True)
        kv, psi = np.diag(self.Kv), np.diag(self.Psi)
        bad = np.flatnonzero(~(psi < kv))
        if bad.size:
            j = int(bad[0])
            raise ValueError(
                f"Psi: psi_{j + 1} = {psi[j]:g} must satisfy 0 < psi_j < kv_j = {kv[j]:g} for "
                f"(s + psi_j)/(s^2 + kv_j s + kp_j) to be strictly positive real (1.21)"
            )
        self._kp, self._kv, self._psi = np.diag(self.Kp), kv.copy(), psi.copy()
        if qdd_source not in ("measured", "filtered"):
            raise ValueError(f"qdd_source: expected 'measured' or 'filtered', got {qdd_source!r}")
        self.qdd_source = qdd_source
        if not (np.isfinite(qdd_filter_tc) and qdd_filter_tc >= 0):
            raise ValueError(f"qdd_filter_tc: must be >= 0 (s), got {qdd_filter_tc!r}")
        self.qdd_filter_tc = float(qdd_filter_tc)
        super().__init__(model, Gamma, dt, theta0, unknown, bounds)

    def reset(self) -> None:
        super().reset()
        self._qd_prev: np.ndarray | None = None
        self._qdd_est = np.zeros(self.n)

    def _estimate_qdd(self, qd: np.ndarray) -> np.ndarray:
        if self._qd_prev is not None:
            raw = (qd - self._qd_prev) / self.dt
            a = self.dt / (self.qdd_filter_tc + self.dt)
            self._qdd_est = self._qdd_est + a * (raw - self._qdd_est)
        self._qd_prev = np.array(qd, dtype=float)
        return self._qdd_est

    def step(self, q, qd, q_des, qd_des, qdd_des, qdd=None) -> np.ndarray:
        """(1.15) torque (n,) N m, then one Euler step of (1.30)."""
        e = np.subtract(q_des, q)
        de = np.subtract(qd_des, qd)
        qdd_star = qdd_des + self._kv * de + self._kp * e
        theta_hat = self.theta_hat
        tau = self.model.Y(q, qd, qdd_star) @ theta_hat
        if self.qdd_source == "filtered":
            qdd = self._estimate_qdd(np.asarray(qd, dtype=float))
        elif qdd is None:
            raise ValueError(
                "qdd: Craig's update (1.30) needs the measured acceleration "
                "(or qdd_source='filtered')"
            )
        e1 = de + self._psi * e  # (1.20)
        try:
            w = np.linalg.solve(self.model.H(q, theta_hat), e1)
        except np.linalg.LinAlgError:
            raise np.linalg.LinAlgError(
                "Craig: the estimated mass matrix H(q, theta_hat) is singular, so (1.30) is "
                "undefined; keep the estimates physical (bounds=...) or lower Gamma"
            ) from None
        Yu = self._Yu(self.model.Y(q, qd, qdd))
        self._advance(w @ Yu, +1)  # (1.30)
        return tau


class _SlotineLiBase(_Adaptive):
    """Common reference signals (1.32), (1.36) / (2.108): Lambda (1/s) positive definite."""

    def __init__(self, model, Lambda, Gamma, dt, theta0, unknown, bounds) -> None:
        super().__init__(model, Gamma, dt, theta0, unknown, bounds)
        self.Lambda = gain_matrix("Lambda", Lambda, self.n)
        self._lam = _mat_or_diag(self.Lambda)

    def reference(self, q, qd, q_des, qd_des, qdd_des):
        """(1.32), (1.36): (qd_r, qdd_r, s), each (n,); q_tilde = q - q_des."""
        q_tilde = np.subtract(q, q_des)
        dq_tilde = np.subtract(qd, qd_des)
        qd_r = qd_des - _apply(self._lam, q_tilde)
        qdd_r = qdd_des - _apply(self._lam, dq_tilde)
        s = dq_tilde + _apply(self._lam, q_tilde)  # = qd - qd_r
        return qd_r, qdd_r, s

    def lyapunov(self, H: np.ndarray, s: np.ndarray, p_true: np.ndarray) -> float:
        """(1.37)/(2.113) ``V = 1/2 (s^T H s + p_tilde^T Gamma^-1 p_tilde)`` with the *true* H."""
        pt = np.asarray(p_true, dtype=float) - self.p_hat
        return 0.5 * float(s @ H @ s + pt @ np.linalg.solve(self.Gamma, pt))


class _SlotineLiK(_SlotineLiBase):
    """Slotine-Li laws with a feedback gain K (N m s/rad) on s."""

    def __init__(
        self,
        model: DynamicsModel,
        Lambda: Any,
        K: Any,
        Gamma: Any,
        dt: float = 0.005,
        theta0: Any = None,
        unknown: Unknowns | np.ndarray | None = None,
        bounds: tuple[Any, Any] | None = None,
    ) -> None:
        super().__init__(model, Lambda, Gamma, dt, theta0, unknown, bounds)
        self.K = gain_matrix("K", K, self.n)
        self._k = _mat_or_diag(self.K)


class SlotineLi(_SlotineLiK):
    """Slotine-Li adaptive control, (1.32)-(1.36), with the Slotine-Li regressor::

        qd_r = qd_des - Lambda q_tilde,   s = qd - qd_r,
        tau = Y_sl(q, qd, qd_r, qdd_r) theta_hat - K s                      (1.34)
        p_hat_dot = -Gamma (Y_sl P)^T s                                     (1.35)

    Along the continuous-time closed loop ``V = 1/2 (s^T H s + p_tilde^T Gamma^-1 p_tilde)``
    has ``V_dot = -s^T K s <= 0`` (1.39).

    Args:
        model: dynamics model (needs ``Y_sl``). Lambda (1/s), K (N m s/rad): positive definite
            (scalar, (n,) or (n, n)). Gamma: (p, p) positive definite. dt: sample time (s).
        theta0, unknown, bounds: as :class:`Craig`.
    """

    def step(self, q, qd, q_des, qd_des, qdd_des, qdd=None) -> np.ndarray:
        """(1.34) torque (n,) N m, then one Euler step of (1.35)."""
        qd_r, qdd_r, s = self.reference(q, qd, q_des, qd_des, qdd_des)
        Y = self.model.Y_sl(q, qd, qd_r, qdd_r)
        Yu = self._Yu(Y)
        tau = self._torque(Y, Yu) - _apply(self._k, s)
        self._advance(s @ Yu, -1)
        return tau


class ModifiedSlotineLi(_SlotineLiK):
    """Modified Slotine-Li, (2.108)-(2.115): the plain regressor ``Y(q, qd, qdd_r)``::

        tau = Y(q, qd, qdd_r) [theta_k; theta_hat_u] - K s                   (2.111), (2.115)
        p_hat_dot = -Gamma (Y(q, qd, qdd_r) P)^T s                           (2.112)

    ``Y(q, qd, qdd_r) theta = H qdd_r + C(q, qd) qd + g``, so (2.114)
    ``V_dot = -s^T (K - C_bar(q, qd)) s`` with ``C_bar = (C + C^T) / 2``: K must dominate
    C_bar along the motion (K is checked positive definite only; C_bar grows with |qd|).

    Args: as :class:`SlotineLi`.
    """

    def step(self, q, qd, q_des, qd_des, qdd_des, qdd=None) -> np.ndarray:
        """(2.115) torque (n,) N m, then one Euler step of (2.112)."""
        dq_tilde = np.subtract(qd, qd_des)
        s = dq_tilde + _apply(self._lam, np.subtract(q, q_des))  # (1.36)
        qdd_r = qdd_des - _apply(self._lam, dq_tilde)
        Y = self.model.Y(q, qd, qdd_r)
        Yu = self._Yu(Y)
        tau = self._torque(Y, Yu) - _apply(self._k, s)
        self._advance(s @ Yu, -1)
        return tau


class QuasiComputedTorque(_SlotineLiBase):
    """Quasi-computed-torque modified Slotine-Li, (2.116)-(2.119): ``Lambda = lam I``,
    ``K = lam H_hat(q)``.

    Then ``Y(q, qd, qdd_r) theta_hat - lam H_hat s = Y(q, qd, qdd_r - lam s) theta_hat`` and
    ``qdd_r - lam s = qdd_des - 2 lam dq_tilde - lam^2 q_tilde``: the printed (2.119) has typos
    (``qd`` for ``dq_tilde``, ``q_hat`` for ``q_tilde``). Used here::

        qdd_star = qdd_des - 2 lam dq_tilde - lam^2 q_tilde                    (2.119)
        tau = Y(q, qd, qdd_star) [theta_k; theta_hat_u]                        (2.118)
        p_hat_dot = -Gamma (Y(q, qd, qdd_star) P)^T s,  s = dq_tilde + lam q_tilde  (2.117)

    which gives (2.116) ``V_dot = -s^T (lam H - C_bar) s``. With exact parameters this is the
    computed-torque controller with ``Kp = lam^2``, ``Kv = 2 lam`` (critically damped, (1.13)).

    Args:
        model: dynamics model. lam: positive scalar (1/s). Gamma: (p, p) positive definite.
        dt, theta0, unknown, bounds: as :class:`Craig`.
    """

    def __init__(
        self,
        model: DynamicsModel,
        lam: Any,
        Gamma: Any,
        dt: float = 0.005,
        theta0: Any = None,
        unknown: Unknowns | np.ndarray | None = None,
        bounds: tuple[Any, Any] | None = None,
    ) -> None:
        if np.ndim(lam) != 0:
            raise ValueError(
                f"lam: the quasi-computed-torque variant needs Lambda = lam I (2.116), a scalar; "
                f"got shape {np.shape(lam)}"
            )
        super().__init__(model, lam, Gamma, dt, theta0, unknown, bounds)
        self.lam = float(lam)

    def step(self, q, qd, q_des, qd_des, qdd_des, qdd=None) -> np.ndarray:
        """(2.118) torque (n,) N m, then one Euler step of (2.117)."""
        lam = self.lam
        q_tilde = np.subtract(q, q_des)
        dq_tilde = np.subtract(qd, qd_des)
        s = dq_tilde + lam * q_tilde
        qdd_star = qdd_des - 2.0 * lam * dq_tilde - (lam * lam) * q_tilde
        Y = self.model.Y(q, qd, qdd_star)
        Yu = self._Yu(Y)
        tau = self._torque(Y, Yu)
        self._advance(s @ Yu, -1)
        return tau
