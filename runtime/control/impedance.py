"""Impedance control of chapter 3: Hogan's law in both forms (3.5) and (3.6)-(3.7), and the adaptive
Algorithms 3.1 (3.9)-(3.26) and 3.2 (3.29)-(3.36), on the target impedance (3.3) and the TIRT (3.8)
of :mod:`.target`.

Every law is ``tau = ctrl.step(state, desired, wrench)`` with ``desired`` a
:class:`~.records.TaskReference` (the virtual trajectory ``x_v``) and ``wrench`` the sensor's
reading of the environment's wrench on the tool ``[f; m]`` (base axes); the thesis's ``F_ext``
(the force the end-effector exerts on the environment) is its negative on the task rows.

Where the print is wrong (dimensions checked term by term):

* (3.7) / (3.10) write ``- Jdot qd`` inside a bracket of forces; it must be ``- M Jdot qd``:
  ``qdd* = J^-1 (xdd* - Jdot qd)`` with ``xdd* = xdd_v + M^-1 (K (x_v - x) + B (xd_v - xd) -
  F_ext)``, the form that equals (3.5) (a test holds the two to 1e-9 for M != I).
* (3.36) ``Y(q, qd, qdd_r)`` gives ``C(q, qd) qd`` where (3.32) needs ``C(q, qd) qd_r``: the
  exact joint-space form of (3.32) is the Slotine-Li regressor ``Y_sl(q, qd, qd_r, qdd_r)`` with
  ``qd_r = J^-1 xd_r``, ``qdd_r = J^-1 (xdd_r - Jdot qd_r)``; with it ``V_s`` of Section 3.5 has
  ``V_s_dot = -s^T K_d s + s^T dF`` (no ``C_bar_x`` term, unlike (3.35), which is the bound of
  the printed (3.36)). Both are offered (``regressor="slotine_li"`` / ``"modified"``).
* ``V_s`` is printed with ``theta_hat``; it is ``theta_tilde``.

The error analysis needs diagonal ``M, B, K`` for Algorithm 3.1 (one SPR filter per row).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg

from .base import Adaptation, Controller, TaskDynamicsModel, model_theta
from .fused import FusedStep
from .fused_impedance import (
    fuse_algorithm31,
    fuse_algorithm32,
    fuse_impedance,
    step_algorithm31,
    step_algorithm32,
    step_impedance,
)
from .gains import check_dt, gain_matrix
from .natural import _GeometryAdaptive
from .records import JointState, TaskReference
from .target import TIRT, TargetImpedance, spr_pair
from .task import TaskSpace

if TYPE_CHECKING:  # pragma: no cover
    from typing_extensions import Unpack  # Python >= 3.11: typing.Unpack

__all__ = [
    "TargetImpedance",
    "TIRT",
    "ConventionalImpedance",
    "Algorithm31",
    "Algorithm32",
    "spr_pair",
]


def _F_ext(task: TaskSpace, wrench: np.ndarray | None) -> np.ndarray:
    """The thesis's F_ext on the task rows: minus the environment's wrench on the tool."""
    if wrench is None:
        return np.zeros(task.m)
    w = np.asarray(wrench, dtype=float)
    if w.shape != (6,) or not np.isfinite(w).all():
        raise ValueError(f"wrench: expected a finite reading of shape (6,) [f; m], got {w}")
    return -w[task.index]


class _TaskLaw:
    """The chapter 3 laws' fused sample: F_ext from the wrench, then the family's step of
    :mod:`.fused_impedance` (:meth:`Controller.step` dispatches to it)."""

    task: TaskSpace
    #: step_impedance, step_algorithm31 or step_algorithm32
    _fused_sample: Callable[..., np.ndarray]

    _fused: FusedStep | None

    def _step_fused(
        self, state: JointState, desired: TaskReference, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        F = _F_ext(self.task, wrench)
        return type(self)._fused_sample(self, self._fused, state, desired, F)


class ConventionalImpedance(_TaskLaw, Controller):
    """Hogan's impedance control with a known model (3.4)-(3.7).

    ``form="regressor"`` (3.6): ``tau = Y(q, qd, qdd*) theta + J^T F_ext`` with the corrected
    (3.7); ``form="mobility"`` (3.5): ``tau = J^T {W^-1 [M^-1 (K (x_v - L) + B (xd_v - J qd)) +
    xdd_v + J H^-1 (C qd + g + f) - Jdot qd] + (I - W^-1 M^-1) F_ext}``, ``W = J H^-1 J^T``.

    Args:
        model: the generated robot. task: the task rows. imp: the target impedance.
        dt: sample time (s). theta: (r,) model parameters (default: the model's; wrong ones
            to study model error).
        fused: run on the robot's generated step ``impedance`` / ``impedance_mobility``
            (square tasks, n <= 6: :mod:`.fused_impedance`).
    """

    def __init__(
        self,
        model: TaskDynamicsModel,
        task: TaskSpace,
        imp: TargetImpedance,
        dt: float,
        theta: Any = None,
        form: str = "regressor",
        fused: bool = False,
    ) -> None:
        if form not in ("regressor", "mobility"):
            raise ValueError(f"form: expected 'regressor' or 'mobility', got {form!r}")
        if imp.m != task.m:
            raise ValueError(f"imp: {imp.m} rows, task: {task.m}")
        self.model, self.task, self.imp, self.form = model, task, imp, form
        self.n, self.dt = int(model.n), check_dt(dt)
        self.theta = model_theta(model, theta)
        self.tirt = TIRT(imp, self.dt)  # reported, not used by the law
        self.log: dict[str, list[np.ndarray]] = {"x": [], "x_t": [], "F_ext": []}
        if fused:
            fuse_impedance(self)

    def reset(self) -> None:
        self.tirt.reset()
        self.log = {k: [] for k in self.log}

    _fused_sample = step_impedance

    def equations(
        self, state: JointState, desired: TaskReference, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """(3.6) or (3.5) torque (n,) N m; the TIRT advances (reported)."""
        F = _F_ext(self.task, wrench)
        q, qd, _ = state
        x, xd, J, Ji, jdqd = self.task.state(q, qd)
        imp, th = self.imp, self.theta
        self.log["x"].append(x)
        self.log["x_t"].append(self.tirt.at(desired, F).x)
        self.log["F_ext"].append(F)
        self.tirt.advance(F)
        if self.form == "regressor":  # (3.6), (3.7) with M Jdot qd
            qdd_star = Ji @ (imp.xdd_star(x, xd, desired, F) - jdqd)
            return self.model.Y(q, qd, qdd_star) @ th + J.T @ F
        H = self.model.H(q, th)  # (3.5)
        h = self.model.tau(q, qd, np.zeros(self.n), th)  # C qd + g + f
        HiJt = np.linalg.solve(H, J.T)
        W_inv = np.linalg.inv(J @ HiJt)
        acc = imp.M_inv @ (imp.K @ (desired.x - x) + imp.B @ (desired.xd - xd)) + desired.xdd
        acc = acc + J @ np.linalg.solve(H, h) - jdqd
        return J.T @ (W_inv @ acc + (np.eye(self.task.m) - W_inv @ imp.M_inv) @ F)


class _AdaptiveImpedance(_TaskLaw, _GeometryAdaptive):
    """Shared by Algorithms 3.1 and 3.2: task, target impedance, TIRT, the task-space errors,
    the law's own log entries (`_logged`) and, with ``fused=True``, binding its generated step
    (`_fuse_law`, after the law has set its gains)."""

    model: TaskDynamicsModel
    #: fuse_algorithm31 or fuse_algorithm32
    _fuse_law: Callable[..., None]
    _logged: tuple[str, ...] = ()

    def __init__(
        self,
        model: TaskDynamicsModel,
        task: TaskSpace,
        imp: TargetImpedance,
        Gamma: Any,
        dt: float,
        **adaptation: Unpack[Adaptation],
    ) -> None:
        if imp.m != task.m:
            raise ValueError(f"imp: {imp.m} rows, task: {task.m}")
        self.task, self.imp = task, imp
        self.tirt = TIRT(imp, dt)
        self.log: dict[str, list[Any]] = {"x": [], "x_t": [], "F_ext": [], "e": [], "ed": []}
        self.log.update({k: [] for k in self._logged})
        super().__init__(model, Gamma, dt, **adaptation)
        if adaptation.get("fused", False):
            type(self)._fuse_law(self)

    def reset(self) -> None:
        super().reset()
        self.tirt.reset()
        self.log = {k: [] for k in self.log}

    def _errors(self, state: JointState, desired: TaskReference, wrench):
        F = _F_ext(self.task, wrench)
        x, xd, J, Ji, jdqd = self.task.state(state.q, state.qd)
        ref_t = self.tirt.at(desired, F)
        self.log["x"].append(x)
        self.log["x_t"].append(ref_t.x)
        self.log["F_ext"].append(F)
        e, ed = x - ref_t.x, xd - ref_t.xd
        self.log["e"].append(e)
        self.log["ed"].append(ed)
        return F, x, xd, J, Ji, jdqd, ref_t, e, ed


class Algorithm31(_AdaptiveImpedance):
    """Adaptive impedance control, Algorithm 3.1 (3.9)-(3.26) (Craig-type adaptation)::

        e = x - x_t,  e* = ed + Psi_c e                                  (3.14)
        tau = Y(q, qd, qdd*) theta_hat + J^T F_hat + J^T F_c              (3.9), (3.10)
        F_c = -(gamma / 2) H_x_hat e*,  gamma from (3.25) for the bound delta  (3.22)
        p_hat_dot = -Gamma_c (Y_c P)^T H_x_hat^-1 e*                      (3.19)

    with ``Y_c = J^-T Y(q, qd, qdd)`` (so ``Y_c theta = H_x xdd + C_x xd + g_x + f_x``, (3.13))
    at the measured acceleration, and ``Y_c^T H_x_hat^-1 = Y^T H_hat^-1 J^T``. ``gamma =
    margin * max(0, (2 mu delta - alpha) / beta^2)`` with ``alpha = X^T Q X``, ``beta = |e*|``,
    ``mu = |H_x_hat^-1 e*|`` and (P, Q) of :func:`spr_pair`.

    Args:
        model, task, imp: as :class:`ConventionalImpedance` (M, B, K diagonal).
        Psi_c: (m,) or scalar, each in (0, b_n) with ``B_n = M^-1 B`` (SPR, Appendix B).
        Gamma: adaptation gain (p, p). delta: noise bound (N) of (3.21); 0 disables F_c.
        dt, theta0, unknown, bounds: as the joint-space laws.
        fixed_theta: Remark 2: evaluate ``H_x_hat^-1`` of the update at these fixed parameters
            (default: the current estimate). margin: gamma's factor over its bound (> 1).
        fused: run on the robot's generated step ``algorithm31`` / ``algorithm31_fixed``
            (square tasks, n <= 6: :mod:`.fused_impedance`).
        geometry: ``"euclidean"`` or ``"natural"`` (:mod:`.natural`), as the joint-space laws.
    """

    _fused_sample = step_algorithm31
    _fuse_law = fuse_algorithm31
    _logged = ("gamma",)

    def __init__(
        self,
        model: TaskDynamicsModel,
        task: TaskSpace,
        imp: TargetImpedance,
        Psi_c: Any,
        Gamma: Any,
        dt: float,
        delta: float = 0.0,
        fixed_theta: Any = None,
        margin: float = 1.1,
        **adaptation: Unpack[Adaptation],
    ) -> None:
        if not imp.diagonal:
            raise ValueError("imp: Algorithm 3.1 needs diagonal M, B, K (one SPR filter per row)")
        b_n = np.diag(imp.M_inv @ imp.B)
        k_n = np.diag(imp.M_inv @ imp.K)
        psi = np.broadcast_to(np.asarray(Psi_c, dtype=float), (imp.m,)).copy()
        bad = np.flatnonzero(~((psi > 0) & (psi < b_n)))
        if bad.size:
            j = int(bad[0])
            raise ValueError(
                f"Psi_c: psi_{j + 1} = {psi[j]:g} must lie in (0, b_n) = (0, {b_n[j]:g}), "
                "b_n = B/M, for the SPR filter of (3.14)-(3.16)"
            )
        if not (np.isfinite(delta) and delta >= 0):
            raise ValueError(f"delta: noise bound must be >= 0 (N), got {delta!r}")
        if not margin > 1:
            raise ValueError(
                f"margin: gamma must exceed its bound (3.25): margin > 1, got {margin}"
            )
        self.psi, self.delta, self.margin = psi, float(delta), float(margin)
        pairs = [spr_pair(k, b, p) for k, b, p in zip(k_n, b_n, psi)]
        self.P_spr = scipy.linalg.block_diag(*[p for p, _ in pairs])
        self.Q_spr = scipy.linalg.block_diag(*[q for _, q in pairs])
        self.fixed_theta = (
            None if fixed_theta is None else model_theta(model, fixed_theta, "fixed_theta")
        )
        super().__init__(model, task, imp, Gamma, dt, **adaptation)

    def equations(
        self, state: JointState, desired: TaskReference, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """(3.9) torque (n,), then one Euler step of (3.19) and the TIRT."""
        q, qd, qdd = state
        if qdd is None:
            raise ValueError("qdd: Algorithm 3.1's update (3.19) needs the measured acceleration")
        F, x, xd, J, Ji, jdqd, _, e, ed = self._errors(state, desired, wrench)
        e_star = ed + self.psi * e  # (3.14)
        theta_hat = self.theta_hat
        H_hat = self.model.H(q, theta_hat)
        Hi_Jt_e = np.linalg.solve(H_hat, J.T @ e_star)  # H_hat^-1 J^T e* (symmetric PD)
        gamma = 0.0
        beta = float(np.linalg.norm(e_star))
        if self.delta > 0 and beta > 0:
            X = np.column_stack((e, ed)).ravel()  # [e_1, ed_1, ..., e_m, ed_m]
            alpha = float(X @ self.Q_spr @ X)
            mu = float(np.linalg.norm(J @ Hi_Jt_e))  # |H_x_hat^-1 e*|
            gamma = self.margin * max(0.0, (2.0 * mu * self.delta - alpha) / beta**2)  # (3.25)
        self.log["gamma"].append(gamma)
        # J^T F_c = -(gamma / 2) J^T H_x_hat e* = -(gamma / 2) H_hat J^-1 e*        (3.22)
        Jt_Fc = -0.5 * gamma * (H_hat @ (Ji @ e_star))
        qdd_star = Ji @ (self.imp.xdd_star(x, xd, desired, F) - jdqd)  # (3.10)
        Y = self.model.Y(q, qd, qdd_star)
        tau = self._torque(Y, self._Yu(Y)) + J.T @ F + Jt_Fc  # (3.9)
        if self.fixed_theta is not None:  # Remark 2
            Hi_Jt_e = np.linalg.solve(self.model.H(q, self.fixed_theta), J.T @ e_star)
        self._advance(Hi_Jt_e @ self._Yu(self.model.Y(q, qd, qdd)), -1)  # (3.19)
        self.tirt.advance(F)
        return tau


class Algorithm32(_AdaptiveImpedance):
    """Adaptive impedance control, Algorithm 3.2 (3.29)-(3.36) (Slotine-Li-type adaptation)::

        e = x - x_t,  s = ed + Psi_s e,  xd_r = xd - s = xd_t - Psi_s e,  xdd_r = xdd_t - Psi_s ed
        qd_r = J^-1 xd_r,  qdd_r = J^-1 (xdd_r - Jdot qd_r)
        tau = Y_sl(q, qd, qd_r, qdd_r) theta_hat - J^T K_d s + J^T F_hat    ((3.32) in joints)
        p_hat_dot = -Gamma_s (Y_s P)^T s,  Y_s = J^-T Y_sl, Y_s^T s = Y_sl^T J^-1 s  (3.33)

    ``regressor="modified"`` uses the printed (3.36), ``Y(q, qd, J^-1 (xdd_r - Jdot qd))``.
    No acceleration is measured and no ``H_x_hat`` is inverted (Section 3.6).

    Args:
        model, task, imp: as :class:`ConventionalImpedance`. Psi_s: > 0 (scalar, (m,), (m, m)).
        K_d: > 0 (N s/m), scalar, (m,) or (m, m). Gamma: (p, p). dt, theta0, unknown, bounds,
        geometry: as :class:`Algorithm31`; fused: likewise, on the step ``algorithm32`` /
        ``algorithm32_modified``.
    """

    _fused_sample = step_algorithm32
    _fuse_law = fuse_algorithm32
    _logged = ("s",)

    def __init__(
        self,
        model: TaskDynamicsModel,
        task: TaskSpace,
        imp: TargetImpedance,
        Psi_s: Any,
        K_d: Any,
        Gamma: Any,
        dt: float,
        regressor: str = "slotine_li",
        **adaptation: Unpack[Adaptation],
    ) -> None:
        if regressor not in ("slotine_li", "modified"):
            raise ValueError(f"regressor: expected 'slotine_li' or 'modified', got {regressor!r}")
        self.Psi = gain_matrix("Psi_s", Psi_s, task.m)
        self.K_d = gain_matrix("K_d", K_d, task.m)
        self.regressor = regressor
        super().__init__(model, task, imp, Gamma, dt, **adaptation)

    def equations(
        self, state: JointState, desired: TaskReference, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """(3.36) torque (n,), then one Euler step of (3.33) and the TIRT."""
        q, qd, _ = state
        F, x, xd, J, Ji, jdqd, ref_t, e, ed = self._errors(state, desired, wrench)
        s = ed + self.Psi @ e  # (3.30)
        self.log["s"].append(s)
        xd_r = ref_t.xd - self.Psi @ e  # (3.31)
        xdd_r = ref_t.xdd - self.Psi @ ed
        qd_r = Ji @ xd_r
        if self.regressor == "slotine_li":
            qdd_r = Ji @ (xdd_r - self.task.Jdot(q, qd) @ qd_r)
            Y = self.model.Y_sl(q, qd, qd_r, qdd_r)
        else:
            Y = self.model.Y(q, qd, Ji @ (xdd_r - jdqd))
        Yu = self._Yu(Y)
        tau = self._torque(Y, Yu) - J.T @ (self.K_d @ s) + J.T @ F  # (3.36)
        self._advance((Ji @ s) @ Yu, -1)  # (3.33): Y_s^T s = Y^T J^-1 s
        self.tirt.advance(F)
        return tau

    def lyapunov(self, H: np.ndarray, J: np.ndarray, s: np.ndarray, p_true: np.ndarray) -> float:
        """Section 3.5: ``V_s = 1/2 (s^T H_x s + p_tilde^T Gamma^-1 p_tilde)``, true H, J."""
        Hx = np.linalg.solve(J.T, np.linalg.solve(J.T, H.T).T)  # J^-T H J^-1
        pt = np.asarray(p_true, dtype=float) - self.p_hat
        return 0.5 * float(s @ Hx @ s + pt @ np.linalg.solve(self.Gamma, pt))
