"""The control-law interface, the dynamics-model protocol and the adaptive base class.

Every controller is an object with its own state (the parameter estimate, filters), a sample time
``dt`` (s) and one method::

    tau = ctrl.step(state, desired, wrench=None)      # JointState, JointReference; tau (n,) N m

called once per sample; between samples the torque is held (zero-order hold, see
:mod:`regdyn.runtime.sim`). :meth:`Controller.step` is the one dispatch: with ``fused=True`` it
calls the law's generated step (:mod:`.fused`), else the law's :meth:`~Controller.equations`
in NumPy. A law is its constructor (gains, and which generated step it fuses) and its
equations; the per-sample arguments of a joint-space step (the leading entries of the state and
of the desired sample, then the constants) are assembled here.

Adaptive controllers compute the torque with the current estimate, then advance the estimate
by one explicit Euler step ``p_hat += dt * p_hat_dot``, as the real robot's controller does at
its own rate. Optional box bounds on ``p_hat`` keep the estimate
physical; with a diagonal Gamma the clipping is the projection in the Gamma^-1 metric, which
keeps the Lyapunov arguments valid.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol, TypedDict

import numpy as np

from .fused import FusedStep, FusedUpdate, fused_step
from .gains import apply, check_dt, gain_matrix, is_diag
from .records import JointState
from .unknowns import Unknowns

__all__ = [
    "DynamicsModel",
    "TaskDynamicsModel",
    "Controller",
    "Adaptive",
    "Adaptation",
    "model_theta",
]


class DynamicsModel(Protocol):
    """What the laws need of a robot model: the generated robot of ``regdyn.load(name)``, the
    numeric Algorithm 2.1 (:class:`regdyn.runtime.recursive.RecursiveModel`), or any object with
    these attributes. Every method is a function of the generated-function table
    (:mod:`regdyn.model.functions`); a test keeps the two in step."""

    @property
    def n(self) -> int:
        """Number of joints."""
        ...

    @property
    def theta(self) -> np.ndarray:
        """(r,) nominal parameters in the thesis layout (2.97)."""
        ...

    @property
    def theta_names(self) -> Sequence[str]:
        """(r,) names of theta's entries."""
        ...

    @property
    def unknown(self) -> np.ndarray:
        """(r,) bool mask of the entries that involve the spec's unknown parameters."""
        ...

    def Y(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """(n, r) regressor: ``Y theta = H qdd + C(q, qd) qd + g + Fv qd + Fc sign(qd)``."""
        ...

    def Y_sl(
        self, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray, qdd_r: np.ndarray
    ) -> np.ndarray:
        """(n, r) Slotine-Li regressor: ``H qdd_r + C(q, qd) qd_r + g + Fv qd + Fc sign(qd)``."""
        ...

    def H(self, q: np.ndarray, theta: np.ndarray | None = None) -> np.ndarray:
        """(n, n) mass matrix at parameters theta (default: the spec's)."""
        ...

    def g(self, q: np.ndarray, theta: np.ndarray | None = None) -> np.ndarray:
        """(n,) gravity torque at parameters theta (default: the spec's)."""
        ...


class TaskDynamicsModel(DynamicsModel, Protocol):
    """What the impedance laws need besides: inverse dynamics and the tool frame's kinematics."""

    def tau(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, theta: np.ndarray | None = None
    ) -> np.ndarray: ...

    def fk(self, q: np.ndarray) -> np.ndarray: ...

    def J(self, q: np.ndarray) -> np.ndarray: ...

    def Jdot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray: ...

    def Jdot_qd(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray: ...


#: the functions of the protocols (kept equal to table names by a test)
MODEL_FUNCTIONS = ("Y", "Y_sl", "H", "g")
TASK_MODEL_FUNCTIONS = MODEL_FUNCTIONS + ("tau", "fk", "J", "Jdot", "Jdot_qd")


def model_theta(model: DynamicsModel, theta: Any, name: str = "theta") -> np.ndarray:
    """(r,) float copy of `theta` (default: the model's), or ValueError naming `name`."""
    th = np.array(model.theta if theta is None else theta, dtype=float)
    if th.shape != np.shape(model.theta):
        raise ValueError(f"{name}: expected shape {np.shape(model.theta)}, got {th.shape}")
    return th


_STATE = ("q", "qd", "qdd")
_DESIRED = ("q_des", "qd_des", "qdd_des")


def _prefix(live: tuple[str, ...], names: tuple[str, ...]) -> int:
    """How many of `names` lead `live`, in order."""
    k = 0
    while k < len(names) and k < len(live) and live[k] == names[k]:
        k += 1
    return k


class Controller:
    """Base class: sample time ``dt`` (s), ``n`` joints, ``step`` (see module docstring).

    A subclass writes :meth:`equations` (and, to run on a generated step, calls :meth:`_fuse`
    in its constructor); :meth:`step` chooses between the two.
    """

    n: int
    dt: float
    #: True for controllers that adapt a parameter estimate
    adaptive = False

    def step(
        self,
        state: JointState,
        desired: Any,
        wrench: np.ndarray | None = None,
    ) -> np.ndarray:
        """One control sample: measured state, desired sample (a JointReference, or a
        TaskReference for the impedance laws) and the measured tool wrench -> torque (n,) N m.

        The generated step when the law was built with ``fused=True``, else :meth:`equations`.
        """
        if self._fused is not None:
            return self._step_fused(state, desired, wrench)
        return self.equations(state, desired, wrench)

    def equations(
        self,
        state: JointState,
        desired: Any,
        wrench: np.ndarray | None = None,
    ) -> np.ndarray:
        """The law in NumPy: arguments and result as :meth:`step`."""
        raise NotImplementedError

    def reset(self) -> None:
        """Back to the initial state (estimate, filters)."""

    #: the generated fused step behind :meth:`step` (``fused=True``), else None
    _fused: FusedStep | None = None
    #: how many leading entries of the state and of the desired sample the fused step reads
    _n_state = _n_desired = 0

    def _fuse(self, model: DynamicsModel, name: str, live: tuple[str, ...], consts: dict) -> None:
        """Run :meth:`step` on the generated step `name` (:mod:`.fused`), constants bound."""
        self._fused = fused_step(model, name, live, consts)
        self._n_state = ns = _prefix(live, _STATE)
        self._n_desired = _prefix(live[ns:], _DESIRED)
        # the fused sample is this instance's step itself: no dispatch frame per call (~0.1 us,
        # a quarter of PDGravity's fused step); step() through the class dispatches the same
        self.step = self._step_fused  # type: ignore[method-assign]

    def _step_fused(
        self, state: JointState, desired: Any, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """:meth:`step` on a joint-space fused step: state and desired sample, the constants."""
        f: FusedStep = self._fused  # type: ignore[assignment]  # set by _fuse
        # tuple concatenation: as fast as naming the fields (star-unpacking is ~30 % slower)
        args = state[: self._n_state] + desired[: self._n_desired] + f.gains
        r = f.fn(*args)
        return r if r is not None else f.explain(args)


class Adaptation(TypedDict, total=False):
    """The keyword settings every adaptive law takes after its gains, Gamma and dt (one place:
    each law's constructor passes them on as ``**adaptation``).

    theta0: (r,) initial estimate (default: the model's theta). unknown: :class:`Unknowns`, a
    bool mask (r,), or None (the model's ``unknown``). bounds: optional (lo, hi) box on the
    adapted coordinates, e.g. :func:`.gains.physical_bounds`. fused: run on the robot's
    generated step (:mod:`.fused`). geometry: ``"euclidean"`` (default, the thesis's update) or
    ``"natural"`` (:mod:`.natural`).
    """

    theta0: Any
    unknown: Unknowns | np.ndarray | None
    bounds: tuple[Any, Any] | None
    fused: bool
    geometry: str


class Adaptive(Controller):
    """Holds ``p_hat`` (adapted coordinates), ``theta_hat``, Gamma and optional bounds.

    With a fused step the estimate lives as theta_hat (r,) (what the generated step reads and
    writes) and ``p_hat`` is read back from it.
    """

    adaptive = True
    _th: np.ndarray | None = None
    _fupd: FusedUpdate | None = None

    def __init__(
        self,
        model: DynamicsModel,
        Gamma: Any,
        dt: float,
        theta0: Any = None,
        unknown: Unknowns | np.ndarray | None = None,
        bounds: tuple[Any, Any] | None = None,
        fused: bool = False,
        geometry: str = "euclidean",
    ) -> None:
        self.model = model
        self.n = int(model.n)
        self.dt = check_dt(dt)
        th0 = model_theta(model, theta0, "theta0")
        if unknown is None:
            unknown = Unknowns.from_mask(th0, np.asarray(model.unknown), model.theta_names)
        elif not isinstance(unknown, Unknowns):
            unknown = Unknowns.from_mask(th0, np.asarray(unknown), model.theta_names)
        self.unknowns = unknown
        p = unknown.p0.size
        self.Gamma = gain_matrix("Gamma", Gamma, p)
        # dt Gamma (diagonal: as a vector), with both signs, for the Euler step of _advance
        step = self.dt * (np.diag(self.Gamma).copy() if is_diag(self.Gamma) else self.Gamma)
        self._step_gain = {1: step, -1: -step}
        if bounds is None:
            self.bounds = None
        else:
            lo = np.broadcast_to(np.asarray(bounds[0], dtype=float), (p,)).copy()
            hi = np.broadcast_to(np.asarray(bounds[1], dtype=float), (p,)).copy()
            if np.any(lo > hi):
                raise ValueError(f"bounds: lower bound above upper bound {lo} > {hi}")
            if np.any(unknown.p0 < lo) or np.any(unknown.p0 > hi):
                raise ValueError(f"bounds: initial estimate {unknown.p0} outside [{lo}, {hi}]")
            self.bounds = (lo, hi)
        self.reset()
        self._init_geometry(geometry, fused)  # `fused` only checked here: the law fuses its step

    def _init_geometry(self, geometry: str, fused: bool) -> None:
        """The update's geometry: Euclidean here (:class:`.natural._GeometryAdaptive` adds
        ``"natural"``)."""
        if geometry != "euclidean":
            raise ValueError(f"geometry: expected 'euclidean', got {geometry!r}")

    def reset(self) -> None:
        self.p_hat = self.unknowns.p0.copy()

    @property
    def p_hat(self) -> np.ndarray:
        """(p,) adapted coordinates of the current estimate."""
        if self._fupd is not None and self._th is not None:
            return self._fupd.p_of(self._th)
        return self._p

    @p_hat.setter
    def p_hat(self, p: Any) -> None:
        self._p = np.asarray(p, dtype=float)
        if self._fupd is not None:
            self._th = self.unknowns.theta(self._p)

    @property
    def theta_hat(self) -> np.ndarray:
        """(r,) current full estimate ``offset + P p_hat`` (a new array)."""
        if self._fupd is not None and self._th is not None:
            return self._th.copy()
        return self.unknowns.theta(self.p_hat)

    def _fuse_adaptive(self, name: str, live: tuple[str, ...], gains: dict) -> None:
        """:meth:`Controller._fuse` with the update's constants (:class:`FusedUpdate`)."""
        where = type(self).__name__
        u_columns = np.asarray(getattr(self.model, "u_columns", np.flatnonzero(self.model.unknown)))
        upd = FusedUpdate(self.unknowns, self.Gamma, self.bounds, u_columns, where)
        consts = {
            **gains,
            "Gamma_u": upd.Gamma_u,
            "theta_u_min": upd.lo,
            "theta_u_max": upd.hi,
            "dt": self.dt,
        }
        self._fuse(self.model, name, live, consts)
        self._fupd = upd
        self.reset()

    def _step_fused(
        self, state: JointState, desired: Any, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """:meth:`step` on an adaptive fused step: state and desired sample (C order), the
        gains, the estimate and the update's constants; the estimate advances."""
        f: FusedStep = self._fused  # type: ignore[assignment]  # set by _fuse
        pre = state[: self._n_state] + desired[: self._n_desired]
        args = pre + f.gains + (self._th,) + f.adapt
        r = f.fn(*args)
        if r is None:
            r = f.explain(args)
        tau, self._th = r
        return tau

    def _Yu(self, Y: np.ndarray) -> np.ndarray:
        """(n, p) regressor of the adapted coordinates, Y P."""
        idx = self.unknowns.index
        return Y[:, idx] if idx is not None else Y @ self.unknowns.P

    def _torque(self, Y: np.ndarray, Yu: np.ndarray) -> np.ndarray:
        """``Y theta_hat = Y offset + (Y P) p_hat``: known part plus adapted part (2.115)."""
        return Y @ self.unknowns.offset + Yu @ self.p_hat

    def _advance(self, grad: np.ndarray, sign: int) -> None:
        """Explicit Euler ``p_hat += dt * sign * Gamma grad``, projected onto the bounds.

        ``sign * Gamma grad`` is the continuous-time update law p_hat_dot.
        """
        p = self.p_hat + apply(self._step_gain[sign], grad)
        if self.bounds is not None:
            np.clip(p, self.bounds[0], self.bounds[1], out=p)
        self.p_hat = p
