"""Task space of the tool frame: ``x = L(q)``, ``xd = J qd``, ``xdd = J qdd + Jdot qd`` on selected
rows, from the generated ``fk``, ``J`` and ``Jdot`` (3.2), (4.3).

Rows are named ``x, y, z`` (the tool origin, base axes, m) and ``rx, ry, rz`` (orientation,
rad). Orientation coordinates are the rotation vector of ``R_ref^T R`` (``R_ref`` the identity
unless given), whose rate is the angular velocity ``w`` exactly when the tool turns about a
fixed axis, as every planar arm's tool does about z (the thesis's cases: ``[x, y]`` for the arm
of 3.7, ``[x, y, rz]`` for the PUMA of 3.8); in 3D it holds to first order about ``R_ref``.

A task Jacobian whose smallest singular value falls below ``tol`` times its largest is refused
with :class:`SingularJacobianError`, never inverted into NaN.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

__all__ = ["TaskSpace", "SingularJacobianError", "KinematicModel", "ROWS", "rotation_vector"]

ROWS = ("x", "y", "z", "rx", "ry", "rz")


class SingularJacobianError(np.linalg.LinAlgError, ValueError):
    """The task Jacobian is singular (or too close to it) at this configuration."""


class KinematicModel(Protocol):
    """What the task space needs: the generated tool-frame functions (table entries)."""

    n: int

    def fk(self, q: np.ndarray) -> np.ndarray: ...

    def J(self, q: np.ndarray) -> np.ndarray: ...

    def Jdot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray: ...

    def Jdot_qd(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray: ...


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """The rotation vector (3,) of R (3, 3), rad, from the arccos of the trace: accurate away
    from pi (a pose error, a step's rotation), where a/(2 sin a) -> 1/2 is insensitive to the
    arccos's rounding near a = 0. Mirrored in the generated task steps (derive/control.py) and
    the C multi-arm plant (runtime/sim/multi_c.c); :func:`.coordination.rotation_error` is
    SciPy's, accurate up to pi."""
    c = max(-1.0, min(1.0, (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0))
    a = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return 0.5 * v if a < 1e-12 else a / (2.0 * math.sin(a)) * v


class TaskSpace:
    """The selected rows of the tool frame's position and orientation.

    Args:
        model: the generated robot (``fk``, ``J``, ``Jdot``).
        rows: task rows, a subset of ``x, y, z, rx, ry, rz`` in any order.
        R_ref: (3, 3) reference orientation of the orientation rows (default identity).
        tol: relative singular-value threshold for :meth:`check`.
    """

    def __init__(
        self,
        model: KinematicModel,
        rows: Sequence[str] = ("x", "y"),
        R_ref: Any = None,
        tol: float = 1e-6,
    ) -> None:
        rows = tuple(rows)
        bad = [r for r in rows if r not in ROWS]
        if bad or len(set(rows)) != len(rows) or not rows:
            raise ValueError(f"rows: expected distinct names from {ROWS}, got {rows}")
        self.model = model
        self.rows = rows
        self.m = len(rows)
        self.index = np.array([ROWS.index(r) for r in rows])
        self.R_ref = np.eye(3) if R_ref is None else np.asarray(R_ref, dtype=float)
        self.tol = float(tol)
        self._pos = [k for k, r in enumerate(rows) if r in ("x", "y", "z")]
        self._rot = [k for k, r in enumerate(rows) if r.startswith("r")]

    def x(self, q: np.ndarray) -> np.ndarray:
        """(m,) task coordinates ``L(q)`` (m, rad)."""
        T = self.model.fk(q)
        full = np.empty(6)
        full[:3] = T[:3, 3]
        full[3:] = rotation_vector(self.R_ref.T @ T[:3, :3]) if self._rot else 0.0
        return full[self.index]

    def J(self, q: np.ndarray) -> np.ndarray:
        """(m, n) task Jacobian: ``xd = J qd``."""
        return self.model.J(q)[self.index]

    def Jdot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """(m, n) its time derivative: ``xdd = J qdd + Jdot qd``."""
        return self.model.Jdot(q, qd)[self.index]

    def inverse(self, J: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``J^-1`` when J is square and well conditioned, else :class:`SingularJacobianError`.

        The test is the Frobenius condition number ``|J| |J^-1|`` (between cond_2 and m cond_2,
        cheaper than an SVD on every sample) against ``1 / tol``.
        """
        if J.shape[0] != J.shape[1]:
            raise ValueError(
                f"task rows {self.rows}: J is {J.shape[0]} x {J.shape[1]}; the impedance laws "
                "need as many task rows as joints (a square J, (3.2))"
            )
        try:
            Ji = np.linalg.inv(J)
        except np.linalg.LinAlgError:
            Ji = np.full_like(J, np.inf)
        cond = float(np.linalg.norm(J) * np.linalg.norm(Ji))
        if not np.isfinite(cond) or cond * self.tol >= 1.0:
            sv = np.linalg.svd(J, compute_uv=False)
            raise SingularJacobianError(
                f"task Jacobian singular at q = {np.array2string(np.asarray(q), precision=4)}: "
                f"singular values {np.array2string(sv, precision=3)} (rows {self.rows})"
            )
        return Ji

    def state(
        self, q: np.ndarray, qd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(x, xd, J, J^-1, Jdot qd)`` at (q, qd), J checked: what every law needs per sample."""
        J = self.J(q)
        Ji = self.inverse(J, q)
        return self.x(q), J @ qd, J, Ji, self.model.Jdot_qd(q, qd)[self.index]
