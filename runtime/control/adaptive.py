"""Adaptive joint-space laws: Craig (1.15)-(1.30), Slotine-Li (1.32)-(1.36), the modified
Slotine-Li (2.108)-(2.115) and its quasi-computed-torque variant (2.116)-(2.119).

Notation (STYLE.md): ``q_tilde = q - q_des`` (Slotine-Li), ``e = q_des - q`` (Craig, as in the
thesis), ``qd_r = qd_des - Lambda q_tilde``, ``s = qd - qd_r``. Adaptation acts on the unknown
parameters only (2.115): ``theta_hat = offset + P p_hat`` (:class:`~.unknowns.Unknowns`).
``geometry="natural"`` on every law: the update in the pseudo-inertia geometry (:mod:`.natural`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .base import Adaptation, DynamicsModel
from .gains import apply, gain_matrix, mat_or_diag
from .natural import _GeometryAdaptive
from .records import JointReference, JointState, errors

if TYPE_CHECKING:  # pragma: no cover
    from typing_extensions import Unpack  # Python >= 3.11: typing.Unpack

__all__ = ["Craig", "SlotineLi", "ModifiedSlotineLi", "QuasiComputedTorque"]


class Craig(_GeometryAdaptive):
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
        fused: run on the robot's generated step ``craig`` (:mod:`.fused`).
        geometry: ``"euclidean"`` (default, the thesis's update) or ``"natural"``: adapt each
            body's pseudo-inertia on its cone (:mod:`.natural`; no bounds; step ``craig_natural``).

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
        qdd_source: str = "measured",
        qdd_filter_tc: float = 0.02,
        **adaptation: Unpack[Adaptation],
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
        super().__init__(model, Gamma, dt, **adaptation)
        if adaptation.get("fused", False):
            live = ("q", "qd", "qdd", "q_des", "qd_des", "qdd_des", "theta_hat")
            gains = {"kp": self._kp, "kv": self._kv, "psi": self._psi}
            self._fuse_adaptive("craig", live, gains)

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

    def _qdd(self, state: JointState) -> np.ndarray:
        """The acceleration (1.30) reads: measured, or filtered from qd (both paths)."""
        if self.qdd_source == "filtered":
            return self._estimate_qdd(np.asarray(state.qd, dtype=float))
        if state.qdd is None:
            raise ValueError(
                "qdd: Craig's update (1.30) needs the measured acceleration "
                "(or qdd_source='filtered')"
            )
        return state.qdd

    def _step_fused(
        self, state: JointState, desired: Any, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        if self.qdd_source == "filtered" or state.qdd is None:
            state = JointState(state.q, state.qd, self._qdd(state))
        return super()._step_fused(state, desired, wrench)

    def equations(
        self, state: JointState, desired: JointReference, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """(1.15) torque (n,) N m, then one Euler step of (1.30)."""
        q, qd, _ = state
        qdd = self._qdd(state)
        e, de = errors(state, desired)
        qdd_star = desired.qdd + self._kv * de + self._kp * e
        theta_hat = self.theta_hat
        tau = self.model.Y(q, qd, qdd_star) @ theta_hat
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


class _SlotineLiBase(_GeometryAdaptive):
    """Common reference signals (1.32), (1.36) / (2.108): Lambda (1/s) symmetric positive
    definite (:func:`.gains.gain_matrix`: symmetric to 1e-12, positive Cholesky pivots)."""

    def __init__(
        self,
        model: DynamicsModel,
        Lambda: Any,
        Gamma: Any,
        dt: float,
        **adaptation: Unpack[Adaptation],
    ) -> None:
        super().__init__(model, Gamma, dt, **adaptation)
        self.Lambda = gain_matrix("Lambda", Lambda, self.n)
        self._lam = mat_or_diag(self.Lambda)

    def reference(
        self, state: JointState, desired: JointReference
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(1.32), (1.36): (qd_r, qdd_r, s), each (n,); q_tilde = q - q_des."""
        q, qd, _ = state
        q_des, qd_des, qdd_des = desired
        q_tilde = np.subtract(q, q_des)
        dq_tilde = np.subtract(qd, qd_des)
        qd_r = qd_des - apply(self._lam, q_tilde)
        qdd_r = qdd_des - apply(self._lam, dq_tilde)
        s = dq_tilde + apply(self._lam, q_tilde)  # = qd - qd_r
        return qd_r, qdd_r, s

    def _adapt(self, Y: np.ndarray, s: np.ndarray, Ks: np.ndarray | None = None) -> np.ndarray:
        """The Slotine-Li laws' common end: torque ``Y theta_hat - K s`` (n,) (no feedback
        term when Ks is None), then one Euler step of ``p_hat_dot = -Gamma (Y P)^T s`` ((1.35),
        (2.112), (2.117))."""
        Yu = self._Yu(Y)
        tau = self._torque(Y, Yu)
        if Ks is not None:
            tau = tau - Ks
        self._advance(s @ Yu, -1)
        return tau

    def lyapunov(self, H: np.ndarray, s: np.ndarray, p_true: np.ndarray) -> float:
        """(1.37)/(2.113) ``V = 1/2 (s^T H s + p_tilde^T Gamma^-1 p_tilde)`` with the *true* H;
        with ``geometry="natural"`` the Bregman divergence replaces the quadratic term,
        ``V = 1/2 s^T H s + sum_b D(P_b || P_hat_b) / gamma_b`` (:mod:`.natural`)."""
        return 0.5 * float(s @ H @ s) + self.bregman(p_true)


class _SlotineLiK(_SlotineLiBase):
    """Slotine-Li laws with a feedback gain K (N m s/rad) on s."""

    def __init__(
        self,
        model: DynamicsModel,
        Lambda: Any,
        K: Any,
        Gamma: Any,
        dt: float = 0.005,
        **adaptation: Unpack[Adaptation],
    ) -> None:
        super().__init__(model, Lambda, Gamma, dt, **adaptation)
        self.K = gain_matrix("K", K, self.n)
        self._k = mat_or_diag(self.K)
        if adaptation.get("fused", False):
            live = ("q", "qd", "q_des", "qd_des", "qdd_des", "theta_hat")
            self._fuse_adaptive(self._step_name, live, {"Lambda": self.Lambda, "K": self.K})

    _step_name = ""


class SlotineLi(_SlotineLiK):
    """Slotine-Li adaptive control, (1.32)-(1.36), with the Slotine-Li regressor::

        qd_r = qd_des - Lambda q_tilde,   s = qd - qd_r,
        tau = Y_sl(q, qd, qd_r, qdd_r) theta_hat - K s                      (1.34)
        p_hat_dot = -Gamma (Y_sl P)^T s                                     (1.35)

    Along the continuous-time closed loop ``V = 1/2 (s^T H s + p_tilde^T Gamma^-1 p_tilde)``
    has ``V_dot = -s^T K s <= 0`` (1.39).

    Args:
        model: dynamics model (needs ``Y_sl``). Lambda (1/s), K (N m s/rad): symmetric
            positive definite (scalar, (n,) or (n, n); the rule of :func:`.gains.gain_matrix`,
            which the fused C step checks too). Gamma: (p, p) positive definite. dt: sample
            time (s), a positive number.
        theta0, unknown, bounds, fused, geometry: as :class:`Craig` (step ``slotine_li``).
    """

    _step_name = "slotine_li"

    def equations(
        self, state: JointState, desired: JointReference, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """(1.34) torque (n,) N m, then one Euler step of (1.35)."""
        qd_r, qdd_r, s = self.reference(state, desired)
        Y = self.model.Y_sl(state.q, state.qd, qd_r, qdd_r)
        return self._adapt(Y, s, apply(self._k, s))


class ModifiedSlotineLi(_SlotineLiK):
    """Modified Slotine-Li, (2.108)-(2.115): the plain regressor ``Y(q, qd, qdd_r)``::

        tau = Y(q, qd, qdd_r) [theta_k; theta_hat_u] - K s                   (2.111), (2.115)
        p_hat_dot = -Gamma (Y(q, qd, qdd_r) P)^T s                           (2.112)

    ``Y(q, qd, qdd_r) theta = H qdd_r + C(q, qd) qd + g``, so (2.114)
    ``V_dot = -s^T (K - C_bar(q, qd)) s`` with ``C_bar = (C + C^T) / 2``: K must dominate
    C_bar along the motion (K is checked positive definite only; C_bar grows with |qd|).

    Args: as :class:`SlotineLi` (fused step ``modified_slotine_li``).
    """

    _step_name = "modified_slotine_li"

    def equations(
        self, state: JointState, desired: JointReference, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """(2.115) torque (n,) N m, then one Euler step of (2.112)."""
        _, qdd_r, s = self.reference(state, desired)  # (1.36)
        Y = self.model.Y(state.q, state.qd, qdd_r)
        return self._adapt(Y, s, apply(self._k, s))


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
        dt, theta0, unknown, bounds, fused, geometry: as :class:`Craig` (step
            ``quasi_computed_torque``).
    """

    def __init__(
        self,
        model: DynamicsModel,
        lam: Any,
        Gamma: Any,
        dt: float = 0.005,
        **adaptation: Unpack[Adaptation],
    ) -> None:
        if np.ndim(lam) != 0:
            raise ValueError(
                f"lam: the quasi-computed-torque variant needs Lambda = lam I (2.116), a scalar; "
                f"got shape {np.shape(lam)}"
            )
        super().__init__(model, lam, Gamma, dt, **adaptation)
        self.lam = float(lam)
        if adaptation.get("fused", False):
            live = ("q", "qd", "q_des", "qd_des", "qdd_des", "theta_hat")
            self._fuse_adaptive("quasi_computed_torque", live, {"lam": self.lam})

    def equations(
        self, state: JointState, desired: JointReference, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """(2.118) torque (n,) N m, then one Euler step of (2.117)."""
        q, qd, _ = state
        q_des, qd_des, qdd_des = desired
        lam = self.lam
        q_tilde = np.subtract(q, q_des)
        dq_tilde = np.subtract(qd, qd_des)
        s = dq_tilde + lam * q_tilde
        qdd_star = qdd_des - 2.0 * lam * dq_tilde - (lam * lam) * q_tilde
        return self._adapt(self.model.Y(q, qd, qdd_star), s)
