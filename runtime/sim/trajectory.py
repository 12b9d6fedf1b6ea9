"""Desired trajectories: callables ``t (s) -> JointReference(q_des, qd_des, qdd_des)``."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..control.records import JointReference

__all__ = ["Trajectory", "Sinusoids", "Constant"]

#: a desired trajectory: t (s) -> JointReference, each entry (n,)
Trajectory = Callable[[float], JointReference]


@dataclass(frozen=True)
class Sinusoids:
    """``q_j(t) = c_j + a_j sin(w_j t + phi_j)`` per joint (rad, rad/s, rad); arrays (n,)."""

    c: np.ndarray
    a: np.ndarray
    w: np.ndarray
    phi: np.ndarray

    def __call__(self, t: float) -> JointReference:
        arg = self.w * t + self.phi
        sn, cs = np.sin(arg), np.cos(arg)
        return JointReference(
            self.c + self.a * sn, self.a * self.w * cs, -self.a * self.w * self.w * sn
        )


@dataclass(frozen=True)
class Constant:
    """A constant set point ``q_des`` (n,), zero velocity and acceleration."""

    q: np.ndarray

    def __call__(self, t: float) -> JointReference:
        z = np.zeros_like(self.q)
        return JointReference(self.q.copy(), z, z.copy())
