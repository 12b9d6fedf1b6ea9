"""The dynamics-model protocol on the numeric Algorithm 2.1 alone: no generated code needed.

The thesis's real-time path (its PUMA controller ran the recursion each sample) as a second
backend behind :class:`regdyn.runtime.control.DynamicsModel`: every function is assembled from
regressor passes of :class:`~.recursive.RecursiveRegressor`, written independently of derive/:

* ``Y(q, qd, qdd)``: one pass (2.106); ``g = Y(q, 0, 0) theta``; ``tau = Y theta``;
* ``H(q) e_k = (Y(q, 0, e_k) - Y(q, 0, 0)) theta``: n + 1 passes;
* the velocity terms by polarization: with ``c(v) = C(q, v) v`` (Christoffel C, symmetric
  bilinear in its two velocity arguments), ``C(q, u) w = (c(u + w) - c(u - w)) / 4``; so
  ``Y_sl = Y(q, 0, qdd_r) + (Y_v(qd + qd_r) - Y_v(qd - qd_r)) / 4`` (``Y_v(v) = Y(q, v, 0)``
  without gravity), friction columns ``Fv qd + Fc sign(qd)`` at the measured qd (1.33); and
  ``C(q, qd) e_j`` likewise, 2 n passes;
* ``qdd`` solves ``H qdd = tau - C qd - g - F(qd)``.

About 20x slower than the generated code per call, and an O(n) recursion per pass.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from regdyn.model.parameters import layout, theta16

from .recursive import RecursiveRegressor

if TYPE_CHECKING:  # pragma: no cover
    from regdyn.model.spec import RobotSpec

__all__ = ["RecursiveModel"]


class RecursiveModel:
    """Algorithm 2.1 behind the model protocol (``n``, ``theta``, ``theta_names``, ``unknown``,
    ``Y``, ``Y_sl``, ``H``, ``C``, ``g``, ``tau``, ``qdd``), numpy only.

    Args:
        spec: the robot spec; theta defaults to its values in the thesis layout (2.97).
    """

    def __init__(self, spec: RobotSpec) -> None:
        lay = layout(spec)
        self.spec = spec
        self.name = spec.name
        self.n = spec.n
        self.theta = theta16(spec)
        self.theta.flags.writeable = False
        self.theta_names = lay.names
        self.unknown = lay.unknown.copy()
        self._rr = RecursiveRegressor(spec)
        self._fv = np.array([lay.joint_index(k, "Fv") for k in range(self.n)])
        self._fc = np.array([lay.joint_index(k, "Fc") for k in range(self.n)])
        self._oj = np.array(lay.offsets, dtype=int)
        self._fo = np.array([lay.joint_index(k, "Fo") for k in lay.offsets], dtype=int)
        self._zeros = np.zeros(self.n)
        self._eye = np.eye(self.n)

    def _theta(self, theta: Any) -> np.ndarray:
        th = self.theta if theta is None else np.asarray(theta, dtype=float)
        if th.shape != self.theta.shape:
            raise ValueError(
                f"{self.name}: theta: expected shape {self.theta.shape}, got {th.shape}"
            )
        return th

    def _velocity(self, q: Any, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        """(n, r) rigid-body regressor of C(q, u) w by polarization (friction columns zero)."""
        z = self._zeros
        Yc = 0.25 * (self._rr(q, u + w, z, gravity=False) - self._rr(q, u - w, z, gravity=False))
        Yc[:, self._fv] = 0.0
        Yc[:, self._fc] = 0.0
        Yc[:, self._fo] = 0.0
        return Yc

    # -- regressors -----------------------------------------------------------------------------
    def Y(self, q: Any, qd: Any, qdd: Any) -> np.ndarray:
        """(2.106) (n, r): ``Y theta = H qdd + C qd + g + Fv qd + Fc sign(qd)``."""
        return self._rr(q, qd, qdd)

    def Y_sl(self, q: Any, qd: Any, qd_r: Any, qdd_r: Any) -> np.ndarray:
        """(1.33) (n, r): ``H qdd_r + C(q, qd) qd_r + g + Fv qd + Fc sign(qd)``."""
        qd = np.asarray(qd, dtype=float)
        Y = self._rr(q, self._zeros, qdd_r) + self._velocity(q, qd, np.asarray(qd_r, dtype=float))
        rows = np.arange(self.n)
        Y[rows, self._fv] = qd
        Y[rows, self._fc] = np.sign(qd)
        Y[self._oj, self._fo] = (qd[self._oj] != 0).astype(float)  # Fo [qd != 0], at qd
        return Y

    # -- parameter-contracted functions ------------------------------------------------------------
    def g(self, q: Any, theta: Any = None) -> np.ndarray:
        """(n,) gravity torque (N m) at theta."""
        z = self._zeros
        return self._rr(q, z, z) @ self._theta(theta)

    def H(self, q: Any, theta: Any = None) -> np.ndarray:
        """(n, n) mass matrix (armature included) at theta."""
        th = self._theta(theta)
        z = self._zeros
        g = self._rr(q, z, z) @ th
        return np.column_stack([self._rr(q, z, e) @ th - g for e in self._eye])

    def C(self, q: Any, qd: Any, theta: Any = None) -> np.ndarray:
        """(n, n) Coriolis matrix, Christoffel form (Hdot - 2 C skew), at theta."""
        th = self._theta(theta)
        qd = np.asarray(qd, dtype=float)
        return np.column_stack([self._velocity(q, qd, e) @ th for e in self._eye])

    def tau(self, q: Any, qd: Any, qdd: Any, theta: Any = None) -> np.ndarray:
        """(n,) inverse dynamics, joint terms included."""
        return self._rr(q, qd, qdd) @ self._theta(theta)

    def qdd(self, q: Any, qd: Any, tau: Any, theta: Any = None) -> np.ndarray:
        """(n,) forward dynamics: solves ``H qdd = tau - C qd - g - F(qd)``.

        Raises:
            numpy.linalg.LinAlgError: H(q, theta) is singular (theta not physical).
        """
        th = self._theta(theta)
        h = self._rr(q, qd, self._zeros) @ th
        return np.linalg.solve(self.H(q, th), np.asarray(tau, dtype=float) - h)
