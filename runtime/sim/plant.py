"""The plant: a protocol, and the Pinocchio implementation of one arm with a tool-frame wrench.

The plant is independent of the generated code and of the controller's model: Pinocchio's
forward dynamics (``pin.aba``, armature included) of a model built from the spec with the *true*
parameters (payload included, :func:`regdyn.runtime.pin_model.build_model`), plus viscous and
Coulomb friction and an external wrench ``w = [f; m]`` (N, N m) that the environment applies at
the tool frame's origin, in base axes::

    H qdd + C qd + g + Fv qd + Fc sign(qd) + Fo [qd != 0] = tau + J(q)^T w      (1.1), (3.1)

with J the tool frame's Jacobian in base axes (the generated ``J``). The wrench is a constant
over a step or a function ``w(q, qd)`` evaluated at every integration stage (a contact model).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import pinocchio as pin

from ..control.records import JointState
from ..pin_model import TOOL_FRAME, build_model, coulomb_offsets, friction_coefficients

if TYPE_CHECKING:  # pragma: no cover
    from regdyn.model.spec import RobotSpec

__all__ = ["Plant", "Wrench", "PinocchioPlant"]

#: an external wrench on the tool: (6,) [f; m] in base axes, or a function (q, qd) -> (6,)
Wrench = np.ndarray | Callable[[np.ndarray, np.ndarray], np.ndarray] | None


class Plant(Protocol):
    """A simulated arm: joint state, a step under a held torque and an external tool wrench,
    and what its sensors read."""

    n: int
    q: np.ndarray
    qd: np.ndarray

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Set the state (n,), (n,)."""
        ...

    def step(self, tau: np.ndarray, h: float, wrench: Wrench = None) -> None:
        """Advance the state by h (s) with tau (n,) held and the environment's wrench."""
        ...

    def sensors(self, tau: np.ndarray, wrench: Wrench = None) -> JointState:
        """Exact q, qd and the acceleration under tau (n,) and the wrench, now."""
        ...


class PinocchioPlant:
    """The true robot: Pinocchio forward dynamics of the spec (true parameters), friction and a
    tool-frame wrench, integrated by classical RK4.

    Args:
        spec: the robot spec (true parameters).
        payload: payload carried (a Payload, mapping ``{mass, com, inertia}`` or tuple); None:
            the spec's own payload.
    """

    def __init__(self, spec: RobotSpec, payload: Any = None) -> None:
        self.spec = spec
        self.n = spec.n
        self.Fv, self.Fc = friction_coefficients(spec)
        self.Fo = coulomb_offsets(spec)  # asymmetric Coulomb friction: c_plus / c_minus
        self.q = np.zeros(self.n)
        self.qd = np.zeros(self.n)
        self.set_payload(payload)

    def set_payload(self, payload: Any = None) -> None:
        """Rebuild the model with another payload (None: the spec's)."""
        self.model = build_model(self.spec, with_payload=True, payload=payload)
        self.data = self.model.createData()
        self.tool = self.model.getFrameId(TOOL_FRAME)
        self.payload = payload if payload is not None else self.spec.payload
        mass = getattr(self.payload, "mass", None)
        if mass is None and isinstance(self.payload, dict):
            mass = self.payload.get("mass")
        if mass is None and isinstance(self.payload, (tuple, list)):
            mass = self.payload[0]
        self.payload_mass = float(mass) if mass is not None else 0.0

    # ----------------------------------------------------------------------------------------
    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        q, qd = np.array(q, dtype=float), np.array(qd, dtype=float)
        if q.shape != (self.n,) or qd.shape != (self.n,):
            raise ValueError(f"q, qd: expected shape ({self.n},), got {q.shape}, {qd.shape}")
        self.q, self.qd = q, qd

    def step(self, tau: np.ndarray, h: float, wrench: Wrench = None) -> None:
        self.q, self.qd = self.rk4(self.q, self.qd, tau, h, wrench)

    def sensors(self, tau: np.ndarray, wrench: Wrench = None) -> JointState:
        return JointState(self.q.copy(), self.qd.copy(), self.qdd(self.q, self.qd, tau, wrench))

    # ----------------------------------------------------------------------------------------
    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, n) Jacobian of the tool frame's origin, base axes (LOCAL_WORLD_ALIGNED)."""
        return pin.computeFrameJacobian(
            self.model, self.data, q, self.tool, pin.LOCAL_WORLD_ALIGNED
        ).copy()

    def tool_pose(self, q: np.ndarray) -> np.ndarray:
        """(4, 4) pose of the tool frame in the base frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tool].homogeneous.copy()

    def wrench_torque(self, q: np.ndarray, qd: np.ndarray, wrench: Wrench) -> np.ndarray | None:
        """``J(q)^T w`` (n,) of the wrench at this state, or None without one."""
        if wrench is None:
            return None
        w = wrench(q, qd) if callable(wrench) else wrench
        w = np.asarray(w, dtype=float)
        if w.shape != (6,):
            raise ValueError(f"wrench: expected shape (6,) [f; m], got {w.shape}")
        return self.tool_jacobian(q).T @ w

    def qdd(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, wrench: Wrench = None
    ) -> np.ndarray:
        """Forward dynamics (n,) (rad/s^2) under torque tau (n,) N m, friction and the wrench."""
        tau_net = tau - self.Fv * qd - self.Fc * np.sign(qd) - self.Fo * (qd != 0)
        ext = self.wrench_torque(q, qd, wrench)
        if ext is not None:
            tau_net = tau_net + ext
        return pin.aba(self.model, self.data, q, qd, tau_net).copy()

    def H(self, q: np.ndarray) -> np.ndarray:
        """True mass matrix (n, n), armature included."""
        M = pin.crba(self.model, self.data, np.asarray(q, dtype=float))
        return np.triu(M) + np.triu(M, 1).T

    def g(self, q: np.ndarray) -> np.ndarray:
        """True gravity torque (n,) N m."""
        return pin.computeGeneralizedGravity(
            self.model, self.data, np.asarray(q, dtype=float)
        ).copy()

    def rk4(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, h: float, wrench: Wrench = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """One classical RK4 step of length h (s) with tau (and a constant wrench) held."""

        def f(q_: np.ndarray, qd_: np.ndarray) -> np.ndarray:
            return self.qdd(q_, qd_, tau, wrench)

        a1 = f(q, qd)
        v2 = qd + 0.5 * h * a1
        a2 = f(q + 0.5 * h * qd, v2)
        v3 = qd + 0.5 * h * a2
        a3 = f(q + 0.5 * h * v2, v3)
        v4 = qd + h * a3
        a4 = f(q + h * v3, v4)
        q_new = q + (h / 6.0) * (qd + 2.0 * v2 + 2.0 * v3 + v4)
        qd_new = qd + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return q_new, qd_new
