"""Non-adaptive joint-space laws of thesis Section 1.1: PD (1.2), PD with gravity compensation
(1.8), computed torque (1.9)-(1.13) in the regressor form ``Y(q, qd, qdd_star) theta`` (3.6).

Notation: ``e = q_des - q`` as in the thesis.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import Controller, DynamicsModel, model_theta
from .gains import apply, check_dt, gain_matrix, mat_or_diag
from .records import JointReference, JointState, errors

__all__ = ["PD", "PDGravity", "ComputedTorque"]


class PD(Controller):
    """(1.2) Independent joint PD: ``tau = Kp e + Kv de``, ``e = q_des - q``.

    Without gravity compensation the arm settles with the offset ``e = Kp^-1 g(q)`` (Section
    1.1.1) when the desired motion stops.

    Args:
        Kp: position gain (N m/rad), Kv: velocity gain (N m s/rad): scalar, (n,) or (n, n),
            symmetric positive definite.
        n: joints (needed when both gains are scalars).
        dt: sample time (s).
        model: a generated robot, only for `fused` (its n is the law's).
        fused: run on `model`'s generated step ``pd_gravity`` with theta = 0: g(q, 0) = 0, as
            g is linear in theta ((3.6) at qd = qdd = 0), so (1.8) is (1.2) exactly; this lets
            the C loop of :mod:`regdyn.runtime.sim` run a PD law.
    """

    def __init__(
        self,
        Kp: Any,
        Kv: Any,
        n: int | None = None,
        dt: float = 0.005,
        model: DynamicsModel | None = None,
        fused: bool = False,
    ) -> None:
        if fused and model is None:
            raise ValueError("model: PD(fused=True) needs the generated robot of its step")
        if n is None and model is not None:
            n = int(model.n)
        if n is None:
            sizes = [np.size(g) for g in (Kp, Kv) if np.ndim(g) > 0]
            if not sizes:
                raise ValueError("n: give the number of joints when Kp and Kv are scalars")
            n = int(np.shape(Kp if np.ndim(Kp) > 0 else Kv)[0])
        self.n = int(n)
        self.dt = check_dt(dt)
        self.Kp = gain_matrix("Kp", Kp, self.n)
        self.Kv = gain_matrix("Kv", Kv, self.n)
        self._kp, self._kv = mat_or_diag(self.Kp), mat_or_diag(self.Kv)
        if fused and type(self) is PD:  # PDGravity binds its own theta
            zero = np.zeros(np.size(model.theta))  # type: ignore[union-attr]
            consts = {"Kp": self.Kp, "Kv": self.Kv, "theta": zero}
            self._fuse(model, "pd_gravity", ("q", "qd", "q_des", "qd_des"), consts)  # type: ignore[arg-type]

    def equations(
        self, state: JointState, desired: JointReference, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """(1.2) torque (n,) N m from the errors e = q_des - q (rad), de (rad/s)."""
        e, de = errors(state, desired)
        return apply(self._kp, e) + apply(self._kv, de)


class _ModelPD(PD):
    """The PD gains of :class:`PD` with a dynamics model and fixed parameters theta: the
    laws (1.8) and (1.9)-(1.13), fused on their generated step ``_step_name`` (inputs
    ``_live``, constants Kp, Kv and theta)."""

    _step_name = ""
    _live: tuple[str, ...] = ()

    def __init__(
        self,
        model: DynamicsModel,
        Kp: Any,
        Kv: Any,
        dt: float = 0.005,
        theta: Any = None,
        fused: bool = False,
    ) -> None:
        super().__init__(Kp, Kv, n=model.n, dt=dt)
        self.model = model
        self.theta = model_theta(model, theta)
        if fused:
            consts = {"Kp": self.Kp, "Kv": self.Kv, "theta": self.theta}
            self._fuse(model, self._step_name, self._live, consts)


class PDGravity(_ModelPD):
    """(1.8) PD plus gravity compensation: ``tau = Kp e + Kv de + g(q)``.

    Args:
        model: dynamics model; theta: (r,) parameters for g (default: the model's).
        Kp, Kv, dt: as :class:`PD`.
        fused: run on the robot's generated step ``pd_gravity`` (:mod:`.fused`).
    """

    _step_name = "pd_gravity"
    _live = ("q", "qd", "q_des", "qd_des")

    def equations(
        self, state: JointState, desired: JointReference, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """(1.8) torque (n,) N m."""
        return super().equations(state, desired) + self.model.g(state.q, self.theta)


class ComputedTorque(_ModelPD):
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
        fused: run on the robot's generated step ``computed_torque`` (:mod:`.fused`).
    """

    _step_name = "computed_torque"
    _live = ("q", "qd", "q_des", "qd_des", "qdd_des")

    def equations(
        self, state: JointState, desired: JointReference, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """(1.9) torque (n,) N m."""
        e, de = errors(state, desired)
        qdd_star = desired.qdd + apply(self._kv, de) + apply(self._kp, e)  # (1.11)
        return self.model.Y(state.q, state.qd, qdd_star) @ self.theta
