"""Coordination of K arms carrying one object, Section 4.4 (and the schemes it is compared with).

Every coordinator is ``taus = c.step(t, states, wrenches, obj)`` (the
:class:`regdyn.runtime.sim.multi.Coordinator` protocol): all arms' measured states, the wrenches
at their tools and the object's state in, all torques out. The object's desired motion
``x_od(t)`` (its position: a load carried by its grasp points, orientation held by the grips)
gives each gripper's desired pose through the grasp geometry: gripper k at ``x_od + offset_k``
with a fixed orientation. The load's force space has the object's dimension m:

* :class:`Arm`, a planar arm (m = 2): task rows [x, y, rz] in its own base frame (the third
  link's orientation fixed, as in the thesis, so each task is square), computed torque through
  the regressor.
* :class:`SpatialArm`, an arm in space (m = 3, any number of joints, e.g. a 7-DOF arm): the
  gripper's full pose tracked by resolved acceleration, the redundant self-motion damped, and
  the load's force through the position rows of the Jacobian; base frames anywhere.

The schemes take either kind (all arms of one kind):

* :class:`TwoLevel` (4.41)-(4.42), the proposed scheme: object-level computed torque on the
  *measured* object state, ``f_o = M_o (xdd_od + K_ov e_od + K_op e_o + g_o)``; the load f_o
  distributed by Algorithm 4.1 (``lambda_k``); per arm, task-level computed torque on its
  gripper trajectory plus its share, ``tau_k = tau_k* + J_k^T (lambda_k f_o)``.
* :class:`MasterSlave` (Section 1.3.1): arm 1 (the master) tracks its desired gripper
  trajectory; every other arm (slave) tracks the master's *actual* gripper motion shifted by
  the grasp offsets; each carries ``1/K`` of the object's nominal load ``M_o (xdd_od + g_o)``.
* :class:`ParallelControl` (Section 1.3.2, Zheng and Luh's approach as the thesis summarizes it:
  the constraint relations give each arm its own consistent trajectory, each arm is then
  controlled like a single robot): every arm tracks the gripper trajectory derived from
  ``x_od``, with ``1/K`` of the nominal load, no object feedback.

Gravity acts along the last world axis (y in the plane, z in space).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .base import TaskDynamicsModel
from .load_distribution import LoadProblem, pnorm_distribution
from .records import JointState, TaskReference
from .task import TaskSpace

__all__ = [
    "Arm",
    "SpatialArm",
    "TwoLevel",
    "MasterSlave",
    "ParallelControl",
    "internal_force",
    "rotation_error",
]

#: the object's desired motion: t -> (x_od, xd_od, xdd_od), each (m,) in the world
ObjectTrajectory = Callable[[float], TaskReference]


class CoordinatedArm(Protocol):
    """What a scheme asks of an arm: its load dimension ``dim`` (m), torque bounds ``b`` (n,),
    its gripper reference for an object motion, the arm-level law and the object position its
    actual gripper implies."""

    dim: int
    b: np.ndarray

    def desired(self, ref: TaskReference) -> Any: ...

    def computed_torque(self, state: JointState, ref: Any) -> tuple[np.ndarray, np.ndarray]: ...

    def actual(self, state: JointState) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass
class Arm:
    """One participating arm: its model, task [x, y, rz], base position (the world origin of its
    base frame, base axes = world axes), grasp offset (gripper position minus object position,
    world) and gripper orientation rz (rad); task-level gains Kp (1/s^2), Kv (1/s); torque
    bounds b (n,) for the distribution."""

    model: TaskDynamicsModel
    task: TaskSpace
    base: np.ndarray
    offset: np.ndarray
    rz: float
    Kp: float
    Kv: float
    b: np.ndarray
    dim = 2

    def desired(self, ref: TaskReference) -> TaskReference:
        """The gripper's desired [x, y, rz] (base frame) for the object's desired motion."""
        z = np.zeros(1)
        return TaskReference(
            np.concatenate((ref.x + self.offset - self.base, (self.rz,))),
            np.concatenate((ref.xd, z)),
            np.concatenate((ref.xdd, z)),
        )

    def computed_torque(
        self, state: JointState, ref: TaskReference
    ) -> tuple[np.ndarray, np.ndarray]:
        """(4.42) without the load: ``(Y(q, qd, qdd*) theta, J_xy)`` for the gripper reference."""
        q, qd, _ = state
        x, xd, J, Ji, jdqd = self.task.state(q, qd)
        xdd_star = ref.xdd + self.Kv * (ref.xd - xd) + self.Kp * (ref.x - x)
        tau = self.model.Y(q, qd, Ji @ (xdd_star - jdqd)) @ self.model.theta
        return tau, J[:2]

    def actual(self, state: JointState) -> tuple[np.ndarray, np.ndarray]:
        """The object position and velocity (world, (2,)) the gripper's actual motion implies."""
        x, xd = self.task.x(state.q), self.task.J(state.q) @ state.qd
        return x[:2] + self.base - self.offset, xd[:2]


_EYE3 = np.eye(3)
_ORTHO_TOL = 1e-12 + 1e-5 * _EYE3  # SciPy's orthogonality test: isclose(R R^T, I, atol=1e-12)


def rotation_error(R: np.ndarray) -> np.ndarray:
    """The rotation vector (3,) of R (3, 3), rad: SciPy's ``Rotation.from_matrix(R).as_rotvec()``
    (accurate up to pi, unlike an arccos of the trace). Where R passes SciPy's own validity test
    (det > 0, ``R R^T`` within its isclose tolerance of I) the test is done here and SciPy told
    ``assume_valid``: the same quaternion, bit for bit, at half the cost."""
    from scipy.spatial.transform import Rotation

    valid = np.linalg.det(R) > 0 and bool(np.all(np.abs(R @ R.T - _EYE3) <= _ORTHO_TOL))
    return Rotation.from_matrix(R, assume_valid=valid).as_rotvec()


@dataclass
class SpatialArm:
    """One participating arm in space.

    Args:
        model: its generated model (``fk`` (4, 4), ``J`` (6, n) [linear; angular] in the base
            frame, ``Jdot``, ``tau``: ``regdyn.load(...)`` or anything with those functions).
        offset: (3,) grasp offset, the gripper position minus the object position (world, m).
        R: (3, 3) the gripper's held orientation (world).
        b: (n,) torque bounds for the distribution (N m).
        Kp, Kv: task-level gains (1/s^2, 1/s) of the pose error (position and rotation vector).
        KN: damping of the self-motion in the Jacobian's null space (1/s; no effect for n <= 6).
        base: (4, 4) the arm's base frame in the world (identity: base axes = world axes).
    """

    model: Any
    offset: np.ndarray
    R: np.ndarray
    b: np.ndarray
    Kp: float = 900.0
    Kv: float = 60.0
    KN: float = 10.0
    base: np.ndarray | None = None
    dim = 3

    def __post_init__(self) -> None:
        self.offset = np.asarray(self.offset, float)
        self.R = np.asarray(self.R, float)
        if self.offset.shape != (3,) or self.R.shape != (3, 3):
            raise ValueError(
                f"SpatialArm: offset must be (3,) and R (3, 3), got {self.offset.shape} and "
                f"{self.R.shape}"
            )
        base = np.eye(4) if self.base is None else np.asarray(self.base, float)
        if (
            base.shape != (4, 4)
            or not np.isfinite(base).all()
            or not np.array_equal(base[3], [0.0, 0.0, 0.0, 1.0])
            or not np.allclose(base[:3, :3] @ base[:3, :3].T, _EYE3)
            or np.linalg.det(base[:3, :3]) <= 0
        ):
            raise ValueError("SpatialArm.base: must be a (4, 4) homogeneous transform (a rotation)")
        self.base = base
        self._Rb = base[:3, :3]
        self._rotated = not np.array_equal(self._Rb, _EYE3)  # else J's rows are world rows

    def desired(self, ref: TaskReference) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The gripper's desired pose (4, 4), twist and acceleration (6,) in the base frame for
        the object's desired (x, xd, xdd) (world)."""
        Rb, pb = self._Rb, self.base[:3, 3]
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = Rb.T @ self.R, Rb.T @ (ref.x + self.offset - pb)
        z = np.zeros(3)
        return T, np.concatenate((Rb.T @ ref.xd, z)), np.concatenate((Rb.T @ ref.xdd, z))

    def computed_torque(
        self, state: JointState, ref: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(4.42) without the load, 6-D: ``(tau, J_p)``, the resolved-acceleration torque and the
        position rows of the Jacobian in world axes (3, n), which map the load share to
        torques."""
        T_des, v_des, a_des = ref
        q, qd = state.q, state.qd
        T, J = self.model.fk(q), self.model.J(q)
        e = np.concatenate((T_des[:3, 3] - T[:3, 3], rotation_error(T_des[:3, :3] @ T[:3, :3].T)))
        a = a_des + self.Kv * (v_des - J @ qd) + self.Kp * e
        Jp = np.linalg.pinv(J)
        qdd = Jp @ (a - self.model.Jdot(q, qd) @ qd) - self.KN * (np.eye(len(q)) - Jp @ J) @ qd
        return self.model.tau(q, qd, qdd), self._Rb @ J[:3] if self._rotated else J[:3]

    def actual(self, state: JointState) -> tuple[np.ndarray, np.ndarray]:
        """The object position and velocity (world, (3,)) the gripper's actual motion implies."""
        Rb = self._Rb
        p = Rb @ self.model.fk(state.q)[:3, 3] + self.base[:3, 3]
        return p - self.offset, Rb @ (self.model.J(state.q) @ state.qd)[:3]


def internal_force(wrenches: Sequence[Any], dim: int) -> np.ndarray:
    """For two arms: the part of the grasp forces that cancels on the object, ``(f_1 - f_2) / 2``.

    Args:
        wrenches: the two arms' wrenches on the object, each (6,) ``[force; moment]`` or a time
            series (N, 6) (``simulate_arms``'s ``result.wrench``), world axes.
        dim: 2 for planar arms (the force's x, y), 3 for spatial ones (the scheme's ``m``).

    Returns:
        (dim,) or (N, dim), N.

    Raises:
        ValueError: not two wrenches of one shape (6,) or (N, 6), or `dim` not 2 or 3.
    """
    if dim not in (2, 3) or isinstance(dim, bool):
        raise ValueError(f"internal_force: dim must be 2 (planar) or 3 (spatial), got {dim!r}")
    if len(wrenches) != 2:
        raise ValueError(f"internal_force: expected the wrenches of two arms, got {len(wrenches)}")
    f1, f2 = (np.asarray(w, dtype=float) for w in wrenches)
    if f1.shape != f2.shape or f1.shape[-1:] != (6,) or f1.ndim > 2:
        raise ValueError(
            f"internal_force: expected two wrenches of shape (6,) or (N, 6), got {f1.shape} and "
            f"{f2.shape}"
        )
    return 0.5 * (f1[..., :dim] - f2[..., :dim])


class _Scheme:
    """Shared by the schemes. gravity (m/s^2) acts along the last world axis; dt (s)."""

    def __init__(
        self,
        arms: Sequence[CoordinatedArm],
        mass: float,
        trajectory: ObjectTrajectory,
        dt: float,
        gravity: float = 9.81,
    ) -> None:
        self.arms, self.mass, self.trajectory, self.dt = list(arms), float(mass), trajectory, dt
        if not self.arms:
            raise ValueError("arms: at least one arm is needed")
        dims = {int(a.dim) for a in self.arms}
        if len(dims) != 1:
            raise ValueError(f"arms: all planar (Arm) or all spatial (SpatialArm), got dims {dims}")
        self.m = dims.pop()
        self.g = np.zeros(self.m)
        self.g[-1] = float(gravity)
        self.log: dict[str, list[np.ndarray]] = {"lam": [], "f_o": []}

    def _nominal_load(self, ref: TaskReference) -> np.ndarray:
        return self.mass * (ref.xdd + self.g)

    def _torques(self, states, refs, loads) -> list[np.ndarray]:
        out = []
        for arm, x, ref, load in zip(self.arms, states, refs, loads):
            tau, Jl = arm.computed_torque(x, ref)
            out.append(tau + Jl.T @ load)  # (4.22) / (4.42)
        return out


class TwoLevel(_Scheme):
    """The proposed two-level scheme (4.41)-(4.42) with Algorithm 4.1 (see the module docstring).

    Args:
        arms: the participating arms (:class:`Arm` or :class:`SpatialArm`). mass: the object's
            mass (kg). trajectory: x_od(t). dt: sample time (s). Kop, Kov: object-level gains.
            p, eps, mu: Algorithm 4.1's. gravity: m/s^2 along the last world axis.
        fused: Algorithm 4.1's Newton iterates in compiled C (``pnorm_distribution(...,
            fused=True)``: the NumPy iterates to rounding, 8-10x faster; NumPy where it cannot
            be built).
    """

    def __init__(self, arms, mass, trajectory, dt, Kop=400.0, Kov=40.0, p=6, eps=5.0, mu=0.0,
                 fused=True, gravity=9.81):  # fmt: skip
        super().__init__(arms, mass, trajectory, dt, gravity)
        self.Kop, self.Kov, self.p, self.eps, self.mu = Kop, Kov, p, eps, mu
        self.fused = bool(fused)
        self._prev: np.ndarray | None = None

    def step(self, t, states, wrenches, obj) -> list[np.ndarray]:
        ref = self.trajectory(t)
        m = self.m
        e_o, ed_o = ref.x - obj.p[:m], ref.xd - obj.v[:m]
        f_o = self.mass * (ref.xdd + self.Kov * ed_o + self.Kop * e_o + self.g)  # (4.41)
        refs = [arm.desired(ref) for arm in self.arms]
        p_hat, Js = [], []
        for arm, x, r in zip(self.arms, states, refs):
            tau, Jl = arm.computed_torque(x, r)
            p_hat.append(tau)
            Js.append(Jl)
        problem = LoadProblem(f_o, Js, p_hat, [a.b for a in self.arms])
        d = pnorm_distribution(problem, p=self.p, eps=self.eps, mu=self.mu, fused=self.fused,
                               x0=None if self._prev is None else self._prev[:-1])  # fmt: skip
        self._prev = d.lam
        self.log["lam"].append(d.lam[0].copy())
        self.log["f_o"].append(f_o)
        return [tau + J.T @ (lam * f_o) for tau, J, lam in zip(p_hat, Js, d.lam)]


class MasterSlave(_Scheme):
    """Master-slave (Section 1.3.1): arm 1 leads, the others follow its actual gripper."""

    def step(self, t, states, wrenches, obj) -> list[np.ndarray]:
        ref = self.trajectory(t)
        x1, xd1 = self.arms[0].actual(states[0])
        actual = TaskReference(x1, xd1, ref.xdd)
        refs = [self.arms[0].desired(ref)] + [a.desired(actual) for a in self.arms[1:]]
        share = self._nominal_load(ref) / len(self.arms)
        self.log["f_o"].append(share * len(self.arms))
        return self._torques(states, refs, [share] * len(self.arms))


class ParallelControl(_Scheme):
    """Parallel control (Section 1.3.2): each arm on its own consistent trajectory."""

    def step(self, t, states, wrenches, obj) -> list[np.ndarray]:
        ref = self.trajectory(t)
        share = self._nominal_load(ref) / len(self.arms)
        self.log["f_o"].append(share * len(self.arms))
        return self._torques(states, [a.desired(ref) for a in self.arms], [share] * len(self.arms))
