"""A Pinocchio-backed model with the interface of the generated robot object (`regdyn.load(name)`).

It implements the :class:`regdyn.runtime.control.DynamicsModel` protocol (and a little more:
``C``, ``tau``, ``qdd``). The controller tests run on it as well as on the generated code, so a
closed-loop failure can be told apart from a code-generation one. It shares no code with the
derivation or the controllers' maths:

* ``Y`` and ``Y_sl``: the numeric Algorithm 2.1 through
  :class:`regdyn.runtime.recursive_model.RecursiveModel` (Y_sl by polarization of the velocity
  terms, friction at the measured qd);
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
from regdyn.model.parameters import M_BODY, layout
from regdyn.model.spec import RobotSpec, load_spec
from regdyn.runtime.pin_model import build_model
from regdyn.runtime.recursive_model import RecursiveModel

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


class ReferenceModel(RecursiveModel):
    """Robot dynamics of one spec in the thesis parameter layout: regressors by Algorithm 2.1,
    the parameter-contracted functions by Pinocchio.

    Attributes:
        spec: the RobotSpec. n: joints. theta: (r,) spec parameters (16 layout).
        theta_names: r names. unknown: (r,) bool mask of entries involving unknown parameters.
    """

    def __init__(self, spec: RobotSpec) -> None:
        super().__init__(spec)
        lay = layout(spec)
        self.bodies = lay.bodies
        self._ia = np.array([lay.joint_index(j, "Ia") for j in range(self.n)])
        self._body = [lay.body_slice(b) for b in range(self.bodies)]
        # a model whose inertias are rewritten from theta; body b lives on joint link_of(b)
        self._model = build_model(spec)
        self._data = self._model.createData()
        self._B = [pin.SE3(jp.B.matrix) for jp in chain_from_spec(spec).joints]
        self._link_of = [min(b, self.n - 1) for b in range(self.bodies)]
        self._model_theta: bytes | None = None
        self._set_theta(self.theta)

    # -- parameters -> Pinocchio model ---------------------------------------------------------
    def _set_theta(self, theta: np.ndarray) -> None:
        key = theta.tobytes()
        if key == self._model_theta:
            return
        acc = [pin.Inertia.Zero() for _ in range(self.n)]
        for b in range(self.bodies):
            th10 = M_BODY @ theta[self._body[b]]
            j = self._link_of[b]
            acc[j] = acc[j] + self._B[j].act(_inertia(th10))
        for j in range(self.n):
            self._model.inertias[j + 1] = acc[j]
        self._model.armature = np.array(theta[self._ia], dtype=float)
        self._model_theta = key

    def _use(self, theta) -> np.ndarray:
        th = self._theta(theta)
        self._set_theta(th)
        return th

    def _friction(self, th: np.ndarray, qd: np.ndarray) -> np.ndarray:
        f = th[self._fv] * qd + th[self._fc] * np.sign(qd)
        f[self._oj] += th[self._fo] * (qd[self._oj] != 0)  # asymmetric Coulomb: Fo [qd != 0]
        return f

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
