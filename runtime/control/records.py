"""The small typed records a control law reads each sample.

Every law has one interface, ``tau = ctrl.step(state, desired, wrench=None)``: the measured
joint state, the desired sample (joint space here; a task-space reference for the impedance laws)
and, where the law needs it, the measured wrench at the tool frame. NamedTuples: immutable,
typed, and cheap to build on every sample (~0.2 us).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["JointState", "JointReference", "TaskReference", "errors"]


class JointState(NamedTuple):
    """Measured joint state: q (n,) rad (m), qd (n,) rad/s; qdd (n,) rad/s^2 where measured
    (Craig's update (1.30) needs it), else None."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray | None = None


class JointReference(NamedTuple):
    """Desired joint-space sample: q_des, qd_des, qdd_des, each (n,) rad, rad/s, rad/s^2."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class TaskReference(NamedTuple):
    """Desired task-space sample of the tool frame: x_v, xd_v, xdd_v, each (m,) in the task
    coordinates the law selects (chapter 3: the virtual trajectory of (3.8))."""

    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray


def errors(state: JointState, desired: JointReference) -> tuple[np.ndarray, np.ndarray]:
    """``(e, de) = (q_des - q, qd_des - qd)``, each (n,): the thesis's errors of (1.2), (1.11)."""
    return np.subtract(desired.q, state.q), np.subtract(desired.qd, state.qd)
