"""A Pinocchio-backed model with the interface of the generated robot object (`regdyn.load(name)`).

It implements the :class:`regdyn.runtime.controllers.DynamicsModel` protocol (and a little more:
``C``, ``tau``, ``qdd``). The controller tests run on it as well as on the generated code, so a
closed-loop failure can be told apart from a code-generation one. It shares no code with the
derivation or the controllers' maths:

* ``Y(q, qd, qdd)``: the numeric Algorithm 2.1
  (:class:`regdyn.runtime.recursive.RecursiveRegressor`), 16 columns per body in the order
  (2.97), payload = body n+1, then ``[Ia, Fv, Fc]`` per joint.
* ``Y_sl(q, qd, qd_r, qdd_r)``: by the polarization identity of the quadratic velocity term,
  ``C(q, qd) qd_r = (c(qd + qd_r) - c(qd - qd_r)) / 4`` with ``c(v) = C(q, v) v`` (Christoffel C,
  symmetric bilinear in its two velocity arguments)::

      Y_sl = Y(q, 0, qdd_r)                                  # H qdd_r + g (+ Ia qdd_r)
           + (Y_nog(q, qd + qd_r, 0) - Y_nog(q, qd - qd_r, 0)) / 4   # C(q, qd) qd_r
      friction columns: Fv qd, Fc sign(qd) at the measured qd

  so ``Y_sl theta = H qdd_r + C(q, qd) qd_r + g + Fv qd + Fc sign(qd)``.
* ``H, C, g, tau, qdd`` with an arbitrary ``theta``: a Pinocchio model whose body inertias and
  armatures are rewritten from theta (theta16 -> standard 10 per body -> ``pin.Inertia``), so
  ``crba`` / ``computeCoriolisMatrix`` (Christoffel form) / ``computeGeneralizedGravity`` /
  ``rnea`` / ``aba`` run on the estimate. Friction ``Fv qd + Fc sign(qd)`` from theta's joint
  entries.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from regdyn.model.chain import chain_from_spec
from regdyn.model.parameters import M_BODY, layout, theta16
from regdyn.model.spec import RobotSpec, load_spec
from regdyn.runtime.pin_model import build_model
from regdyn.runtime.recursive import RecursiveRegressor

ROBOTS = Path(__file__).resolve().parent.parent / "robots"

__all__ = ["ReferenceModel", "reference_model"]


def _inertia(th10: np.ndarray) -> pin.Inertia:
    """pin.Inertia of standard parameters [m, m c, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] (about the origin).

    A massless body (m = 0, e.g. a payload guessed at 0 kg) keeps its rotational inertia; its
    first moment must then be 0 (`FromDynamicParameters` would divide by m).
    """
    if th10[0] != 0.0:
        return pin.Inertia.FromDynamicParameters(th10)
    if np.any(th10[1:4] != 0.0):
        raise ValueError(f"massless body with a first moment m c = {th10[1:4]}")
    ixx, ixy, iyy, ixz, iyz, izz = th10[4:]
    Io = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return pin.Inertia(0.0, np.zeros(3), Io)


class ReferenceModel:
    """Robot dynamics of one spec in the thesis parameter layout, evaluated with Pinocchio.

    Attributes:
        spec: the RobotSpec. n: joints. theta: (r,) spec parameters (16 layout).
        theta_names: r names. unknown: (r,) bool mask of entries involving unknown parameters.
    """

    def __init__(self, spec: RobotSpec) -> None:
        self.spec = spec
        self.n = spec.n
        lay = layout(spec)
        self.theta = theta16(spec)
        self.theta_names = lay.names
        self.unknown = lay.unknown.copy()
        self.bodies = lay.bodies
        self._rr = RecursiveRegressor(spec)
        nb16 = 16 * self.bodies
        self._ia = nb16 + 3 * np.arange(self.n)
        self._fv = self._ia + 1
        self._fc = self._ia + 2
        self._fric_cols = np.concatenate((self._fv, self._fc))
        # a model whose inertias are rewritten from theta; body b lives on joint link_of(b)
        self._model = build_model(spec)
        self._data = self._model.createData()
        self._B = [pin.SE3(jp.B.matrix) for jp in chain_from_spec(spec).joints]
        self._link_of = [min(b, self.n - 1) for b in range(self.bodies)]
        self._model_theta: bytes | None = None
        self._set_theta(self.theta)
        self._zeros = np.zeros(self.n)

    # -- parameters -> Pinocchio model ---------------------------------------------------------
    def _set_theta(self, theta: np.ndarray) -> None:
        key = theta.tobytes()
        if key == self._model_theta:
            return
        acc = [pin.Inertia.Zero() for _ in range(self.n)]
        for b in range(self.bodies):
            th10 = M_BODY @ theta[16 * b : 16 * b + 16]
            j = self._link_of[b]
            acc[j] = acc[j] + self._B[j].act(_inertia(th10))
        for j in range(self.n):
            self._model.inertias[j + 1] = acc[j]
        self._model.armature = np.array(theta[self._ia], dtype=float)
        self._model_theta = key

    def _use(self, theta) -> np.ndarray:
        th = self.theta if theta is None else np.asarray(theta, dtype=float)
        if th.shape != self.theta.shape:
            raise ValueError(f"theta: expected shape {self.theta.shape}, got {th.shape}")
        self._set_theta(th)
        return th

    def _friction(self, th: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return th[self._fv] * qd + th[self._fc] * np.sign(qd)

    # -- regressors ----------------------------------------------------------------------------
    def Y(self, q, qd, qdd) -> np.ndarray:
        """(2.106) Y(q, qd, qdd), shape (n, r): ``Y theta = H qdd + C qd + g + friction(qd)``."""
        return self._rr(q, qd, qdd)

    def Y_sl(self, q, qd, qd_r, qdd_r) -> np.ndarray:
        """(1.33) Y(q, qd, qd_r, qdd_r), shape (n, r): ``H qdd_r + C(q, qd) qd_r + g + F(qd)``."""
        qd = np.asarray(qd, dtype=float)
        qd_r = np.asarray(qd_r, dtype=float)
        Y = self._rr(q, self._zeros, qdd_r)
        Y += 0.25 * (
            self._rr(q, qd + qd_r, self._zeros, gravity=False)
            - self._rr(q, qd - qd_r, self._zeros, gravity=False)
        )
        n = self.n
        Y.reshape(-1)[np.arange(n) * Y.shape[1] + self._fv] = qd
        Y.reshape(-1)[np.arange(n) * Y.shape[1] + self._fc] = np.sign(qd)
        return Y

    # -- dynamics with a given theta -----------------------------------------------------------
    def H(self, q, theta=None) -> np.ndarray:
        """Mass matrix (n, n) (armature included) at parameters theta (default: the spec's)."""
        self._use(theta)
        M = pin.crba(self._model, self._data, np.asarray(q, dtype=float))
        return np.triu(M) + np.triu(M, 1).T

    def C(self, q, qd, theta=None) -> np.ndarray:
        """Coriolis matrix (n, n), Christoffel form (Hdot - 2 C skew)."""
        self._use(theta)
        return pin.computeCoriolisMatrix(
            self._model, self._data, np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        ).copy()

    def g(self, q, theta=None) -> np.ndarray:
        """Gravity torque (n,) (N m)."""
        self._use(theta)
        return pin.computeGeneralizedGravity(
            self._model, self._data, np.asarray(q, dtype=float)
        ).copy()

    def tau(self, q, qd, qdd, theta=None) -> np.ndarray:
        """Inverse dynamics (n,) including armature and friction."""
        th = self._use(theta)
        qd = np.asarray(qd, dtype=float)
        t = pin.rnea(self._model, self._data, np.asarray(q, float), qd, np.asarray(qdd, float))
        return t + self._friction(th, qd)

    def qdd(self, q, qd, tau, theta=None) -> np.ndarray:
        """Forward dynamics (n,) including armature and friction."""
        th = self._use(theta)
        qd = np.asarray(qd, dtype=float)
        tau_net = np.asarray(tau, dtype=float) - self._friction(th, qd)
        return pin.aba(self._model, self._data, np.asarray(q, float), qd, tau_net).copy()


def reference_model(name_or_spec: str | RobotSpec) -> ReferenceModel:
    """The reference model of a shipped robot (`robots/<name>.yaml`) or of a RobotSpec."""
    if isinstance(name_or_spec, RobotSpec):
        return ReferenceModel(name_or_spec)
    return ReferenceModel(load_spec(ROBOTS / f"{name_or_spec}.yaml"))
