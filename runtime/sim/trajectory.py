"""Desired trajectories: callables ``t (s) -> JointReference(q_des, qd_des, qdd_des)``.

A trajectory may also offer ``samples(t)``: ``t`` (N + 1,) s -> ``(q_des, qd_des, qdd_des)``,
each (N + 1, n), the values of calling it at each ``t[k]``; ``simulate(engine="c")`` then
samples the whole run in one call instead of N + 1 Python calls (for a fast C run, the Python
calls can cost more than the run itself). :class:`Sinusoids` has it.
"""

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

    def samples(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The samples at the times t (N + 1,) s, each (N + 1, n): the same operations as
        ``__call__`` element by element, so the same values bit for bit."""
        arg = self.w * np.asarray(t, dtype=float)[:, None] + self.phi
        sn, cs = np.sin(arg), np.cos(arg)
        a, w = self.a, self.w
        return self.c + a * sn, a * w * cs, -a * w * w * sn


@dataclass(frozen=True)
class Constant:
    """A constant set point ``q_des`` (n,), zero velocity and acceleration."""

    q: np.ndarray

    def __call__(self, t: float) -> JointReference:
        z = np.zeros_like(self.q)
        return JointReference(self.q.copy(), z, z.copy())
