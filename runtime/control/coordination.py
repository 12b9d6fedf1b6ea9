"""Coordination of K arms carrying one object, Section 4.4 (and the schemes it is compared with).

Every coordinator is ``taus = c.step(t, states, wrenches, obj)`` (the
:class:`regdyn.runtime.sim.multi.Coordinator` protocol): all arms' measured states, the wrenches
at their tools and the object's state in, all torques out. The object's desired motion
``x_od(t)`` (position only here: a point-mass-like object carried by its grasp points) gives each
gripper's desired pose through the grasp geometry: gripper k at ``x_od + offset_k`` with a fixed
orientation ``rz_k``. Each arm's task rows are [x, y, rz] in its own base frame (planar arms; the
third link's orientation fixed, as in the thesis, so each task is square).

* :class:`TwoLevel` (4.41)-(4.42), the proposed scheme: object-level computed torque on the
  *measured* object state, ``f_o = M_o (xdd_od + K_ov e_od + K_op e_o + g_o)``; the load f_o
  distributed by Algorithm 4.1 (``lambda_k``); per arm, task-level computed torque on its
  gripper trajectory plus its share, ``tau_k = Y(q, qd, qdd*) theta + J_k^T (lambda_k f_o)``.
* :class:`MasterSlave` (Section 1.3.1): arm 1 (the master) tracks its desired gripper
  trajectory; every other arm (slave) tracks the master's *actual* gripper motion shifted by
  the grasp offsets; each carries ``1/K`` of the object's nominal load ``M_o (xdd_od + g_o)``.
* :class:`ParallelControl` (Section 1.3.2, Zheng and Luh's approach as the thesis summarizes it:
  the constraint relations give each arm its own consistent trajectory, each arm is then
  controlled like a single robot): every arm tracks the gripper trajectory derived from
  ``x_od``, with ``1/K`` of the nominal load, no object feedback.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .base import TaskDynamicsModel
from .load_distribution import LoadProblem, pnorm_distribution
from .records import JointState, TaskReference
from .task import TaskSpace

__all__ = ["Arm", "TwoLevel", "MasterSlave", "ParallelControl", "internal_force"]

#: the object's desired motion: t -> (x_od, xd_od, xdd_od), each (m,) in the world
ObjectTrajectory = Callable[[float], TaskReference]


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


def internal_force(wrenches: Sequence[np.ndarray]) -> np.ndarray:
    """For two arms: the part of the tool forces that cancels on the object, ``(f_1 - f_2) / 2``
    (world axes of identical, unrotated bases), (2,)."""
    f1, f2 = (np.asarray(w)[:2] for w in wrenches[:2])
    return 0.5 * (f1 - f2)


class _Scheme:
    def __init__(self, arms: Sequence[Arm], mass: float, trajectory: ObjectTrajectory,
                 dt: float, gravity: float = 9.81) -> None:  # fmt: skip
        self.arms, self.mass, self.trajectory, self.dt = list(arms), float(mass), trajectory, dt
        self.g = np.array([0.0, gravity])
        self.log: dict[str, list[np.ndarray]] = {"lam": [], "f_o": []}

    def _nominal_load(self, ref: TaskReference) -> np.ndarray:
        return self.mass * (ref.xdd + self.g)

    def _torques(self, states, refs, loads) -> list[np.ndarray]:
        out = []
        for arm, x, ref, load in zip(self.arms, states, refs, loads):
            tau, Jxy = arm.computed_torque(x, ref)
            out.append(tau + Jxy.T @ load)  # (4.22) / (4.42)
        return out


class TwoLevel(_Scheme):
    """The proposed two-level scheme (4.41)-(4.42) with Algorithm 4.1 (see the module docstring).

    Args:
        arms: the participating arms. mass: the object's mass (kg). trajectory: x_od(t).
        dt: sample time (s). Kop, Kov: object-level gains. p, eps, mu: Algorithm 4.1's.
        fused: Algorithm 4.1's Newton iterates in compiled C (``pnorm_distribution(...,
            fused=True)``: the NumPy iterates to rounding, 8-10x faster; NumPy where it cannot
            be built).
    """

    def __init__(self, arms, mass, trajectory, dt, Kop=400.0, Kov=40.0, p=6, eps=5.0, mu=0.0,
                 fused=True):  # fmt: skip
        super().__init__(arms, mass, trajectory, dt)
        self.Kop, self.Kov, self.p, self.eps, self.mu = Kop, Kov, p, eps, mu
        self.fused = bool(fused)
        self._prev: np.ndarray | None = None

    def step(self, t, states, wrenches, obj) -> list[np.ndarray]:
        ref = self.trajectory(t)
        e_o, ed_o = ref.x - obj.p[:2], ref.xd - obj.v[:2]
        f_o = self.mass * (ref.xdd + self.Kov * ed_o + self.Kop * e_o + self.g)  # (4.41)
        refs = [arm.desired(ref) for arm in self.arms]
        p_hat, Js = [], []
        for arm, x, r in zip(self.arms, states, refs):
            tau, Jxy = arm.computed_torque(x, r)
            p_hat.append(tau)
            Js.append(Jxy)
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
        master = self.arms[0]
        x1, xd1 = master.task.x(states[0].q), master.task.J(states[0].q) @ states[0].qd
        actual = TaskReference(x1[:2] + master.base - master.offset, xd1[:2], ref.xdd)
        refs = [master.desired(ref)] + [a.desired(actual) for a in self.arms[1:]]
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
