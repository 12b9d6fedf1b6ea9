"""Section 3.7's virtual trajectory (:mod:`.impedance`): the wall's place and the reference.

Its own module so that the sample-by-sample form (what the Python loop and the figures call) and
the one-call form that a C run takes (``virtual.samples``) are written once, side by side.
"""

from __future__ import annotations

import math

import numpy as np

from regdyn.runtime.control import TaskReference

from .common import remembered_samples

__all__ = ["X_WALL", "DELTA", "virtual"]

#: the wall x = X_WALL (m, normal +x); the segment lies DELTA (m) beyond it
X_WALL, DELTA = -1.2, 0.01


def _virtual_row(t: float) -> tuple[float, float, float, float, float, float]:
    """The virtual trajectory at t as (x1, x2, xd1, xd2, xdd1, xdd2): the ellipse
    (1.5 cos(pi t), sin(pi t)) with its arc beyond the wall replaced by the straight segment
    x_1v = X_WALL - DELTA."""
    c, s, w = math.cos(math.pi * t), math.sin(math.pi * t), math.pi
    x1, xd1, xdd1 = 1.5 * c, -1.5 * w * s, -1.5 * w * w * c
    if x1 < X_WALL - DELTA:
        x1, xd1, xdd1 = X_WALL - DELTA, 0.0, 0.0
    return x1, s, xd1, w * c, xdd1, -w * w * s


def virtual(t: float) -> TaskReference:
    """The virtual trajectory at t (:func:`_virtual_row`)."""
    x1, x2, xd1, xd2, xdd1, xdd2 = _virtual_row(t)
    return TaskReference(np.array([x1, x2]), np.array([xd1, xd2]), np.array([xdd1, xdd2]))


def _virtual_samples(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`virtual` at every time of t (N + 1,) s as (x, xd, xdd), each (N + 1, 2), bit for
    bit: the C engine's one-call form (runtime/sim/trajectory.py) for 40,001-sample runs."""
    rows = [_virtual_row(tk) for tk in np.asarray(t, dtype=float).tolist()]
    out = np.array(rows, dtype=float).reshape(-1, 3, 2)
    return out[:, 0], out[:, 1], out[:, 2]


# remembered per time grid: Section 3.7's sweep runs 90 times on a few grids (ch3_fidelity)
virtual.samples = remembered_samples(_virtual_samples)  # type: ignore[attr-defined]
