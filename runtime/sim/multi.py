"""Several arms holding one object (chapter 4's plant): arms, a rigid object, compliant grasps.

The object obeys (4.12) in the world frame (Newton-Euler about its COM)::

    m pdd = m g + sum_k f_k,    I_w wd + w x (I_w w) = sum_k (m_k + (p_k - p) x f_k)

with ``I_w = R diag(I) R^T`` and the wrench ``[f_k; m_k]`` that arm k applies at its grasp point
``p_k``. The grasp is rigid in the thesis; here it is a stiff spring-damper between the arm's tool
frame and the object's grasp frame (translation and rotation), the usual way to simulate a
closed chain without constraint drift: the arm feels the opposite wrench at its tool, in its own
base axes (arms have their own base placements in the world). The grasp stiffness sets how far a
grasp yields (``|f| / K`` at equilibrium) and the stable integration step (``h < 2 / sqrt(K/m)``).

Arms, object and grasps are integrated together by one RK4 over the stacked state (the object's
orientation as a unit quaternion, renormalized after each step). A coordinator maps all
measurements to all torques each control sample (:func:`simulate_arms`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np

from ..control.records import JointState
from ..control.task import rotation_vector
from .plant import PinocchioPlant

__all__ = [
    "RigidObject",
    "Grasp",
    "ObjectState",
    "ArmsAndObject",
    "Coordinator",
    "MultiResult",
    "simulate_arms",
]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of 3-vectors (np.cross costs ~40 us per call here, this ~1 us)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _quat_to_R(qt: np.ndarray) -> np.ndarray:
    w, x, y, z = qt
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _R_to_quat(R: np.ndarray) -> np.ndarray:
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    x = math.copysign(
        math.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2.0, R[2, 1] - R[1, 2]
    )
    y = math.copysign(
        math.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2.0, R[0, 2] - R[2, 0]
    )
    z = math.copysign(
        math.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2.0, R[1, 0] - R[0, 1]
    )
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


@dataclass(frozen=True)
class RigidObject:
    """The manipulated object of (4.12): mass (kg), principal moments (3,) kg m^2 about its COM
    in its own frame, gravity (3,) m/s^2 in the world frame."""

    mass: float
    inertia: tuple[float, float, float]
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)

    def __post_init__(self) -> None:
        if not self.mass > 0:
            raise ValueError(f"object mass: must be positive (kg), got {self.mass}")
        if len(self.inertia) != 3 or min(self.inertia) < 0:
            raise ValueError(
                f"object inertia: expected 3 principal moments >= 0, got {self.inertia}"
            )


@dataclass(frozen=True)
class Grasp:
    """Arm k's grip: the grasp frame in the object frame (`placement`, 4x4), where the arm's
    tool frame is held, and the grip's stiffness / damping (translation N/m, N s/m; rotation
    N m/rad, N m s/rad)."""

    placement: np.ndarray = field(default_factory=lambda: np.eye(4))
    k_lin: float = 2.0e4
    d_lin: float = 4.0e2
    k_rot: float = 2.0e2
    d_rot: float = 4.0


class ObjectState(NamedTuple):
    """Object pose and twist in the world: p (3,) m, R (3, 3), v (3,) m/s, w (3,) rad/s."""

    p: np.ndarray
    R: np.ndarray
    v: np.ndarray
    w: np.ndarray


class ArmsAndObject:
    """K arms (each a :class:`PinocchioPlant` with a base placement in the world) holding one
    :class:`RigidObject` through :class:`Grasp` s.

    Args:
        arms: the arm plants. bases: (4, 4) world pose of each arm's base frame.
        obj: the object. grasps: one per arm.
        models: optional, the generated model of each arm (``regdyn.load``): with them
            :func:`simulate_arms` integrates in C (:mod:`.multi_c`), where they are the plants.
    """

    def __init__(
        self,
        arms: Sequence[PinocchioPlant],
        bases: Sequence[np.ndarray],
        obj: RigidObject,
        grasps: Sequence[Grasp],
        models: Sequence[Any] | None = None,
    ) -> None:
        if not (len(arms) == len(bases) == len(grasps)) or not arms:
            raise ValueError(
                f"arms, bases, grasps: expected one each per arm, got "
                f"{len(arms)}, {len(bases)}, {len(grasps)}"
            )
        self.arms = list(arms)
        self.bases = [np.asarray(b, dtype=float) for b in bases]
        self.obj = obj
        self.grasps = list(grasps)
        if models is not None and len(models) != len(self.arms):
            raise ValueError(f"models: expected one per arm ({len(self.arms)}), got {len(models)}")
        self.models = None if models is None else list(models)
        self._I = np.asarray(obj.inertia, dtype=float)
        self._g = np.asarray(obj.gravity, dtype=float)
        self.obj_state = ObjectState(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3))

    # -- state -----------------------------------------------------------------------------------
    def grasp_at_rest(self) -> None:
        """Place the object where arm 0's tool holds it (its grasp springs relaxed), at rest."""
        T_tool = self.bases[0] @ self.arms[0].tool_pose(self.arms[0].q)
        T_obj = T_tool @ np.linalg.inv(self.grasps[0].placement)
        self.obj_state = ObjectState(
            T_obj[:3, 3].copy(), T_obj[:3, :3].copy(), np.zeros(3), np.zeros(3)
        )

    def _kinematics(self, qs: Sequence[np.ndarray], qds: Sequence[np.ndarray]) -> list[tuple]:
        """Per arm: tool position, rotation, linear and angular velocity (world) and the tool
        Jacobian (base axes), one kinematics pass each."""
        out = []
        for arm, base, q, qd in zip(self.arms, self.bases, qs, qds):
            Rb = base[:3, :3]
            T = base @ arm.tool_pose(q)
            J = arm.tool_jacobian(q)
            tw = J @ qd
            out.append((T[:3, 3], T[:3, :3], Rb @ tw[:3], Rb @ tw[3:], J))
        return out

    def grasp_wrenches(
        self, qs: Sequence[np.ndarray], qds: Sequence[np.ndarray], o: ObjectState
    ) -> list[np.ndarray]:
        """The wrench [f; m] (6,) each grasp applies to the object at its grasp point, world
        axes."""
        return self._wrenches(self._kinematics(qs, qds), o)

    def _wrenches(self, kin: list[tuple], o: ObjectState) -> list[np.ndarray]:
        out = []
        for (p_t, R_t, v_t, w_t, _), gr in zip(kin, self.grasps):
            Tg = gr.placement
            r = o.R @ Tg[:3, 3]  # grasp point from the COM, world axes
            p_g, R_g = o.p + r, o.R @ Tg[:3, :3]
            v_g = o.v + _cross(o.w, r)
            # the rotation taking the tool frame onto the grasp frame
            e_rot = R_t @ rotation_vector(R_t.T @ R_g)
            f_tool = gr.k_lin * (p_g - p_t) + gr.d_lin * (v_g - v_t)  # on the tool, from object
            m_tool = gr.k_rot * e_rot + gr.d_rot * (o.w - w_t)
            out.append(-np.concatenate((f_tool, m_tool)))
        return out

    def _accelerations(self, qs, qds, o: ObjectState, taus):
        kin = self._kinematics(qs, qds)
        wr = self._wrenches(kin, o)
        qdds = []
        for k, arm in enumerate(self.arms):
            Rb = self.bases[k][:3, :3]
            on_tool = -wr[k]  # the object pushes back on the arm's tool: base axes of arm k
            w_base = np.concatenate((Rb.T @ on_tool[:3], Rb.T @ on_tool[3:]))
            qdds.append(arm.qdd(qs[k], qds[k], taus[k] + kin[k][4].T @ w_base))
        m = self.obj.mass
        f = m * self._g + sum(w[:3] for w in wr)
        mom = np.zeros(3)
        for gr, w in zip(self.grasps, wr):
            mom += w[3:] + _cross(o.R @ gr.placement[:3, 3], w[:3])
        Iw = o.R @ np.diag(self._I) @ o.R.T
        wd = np.linalg.solve(Iw, mom - _cross(o.w, Iw @ o.w))
        return qdds, f / m, wd, wr

    def step(self, taus: Sequence[np.ndarray], h: float) -> None:
        """One RK4 step of length h (s) of every arm and the object, torques held."""
        qs0 = [a.q for a in self.arms]
        qds0 = [a.qd for a in self.arms]
        o = self.obj_state
        quat0 = _R_to_quat(o.R)

        def deriv(qs, qds, p, quat, v, w):
            R = _quat_to_R(quat / np.linalg.norm(quat))
            qdds, a, wd, _ = self._accelerations(qs, qds, ObjectState(p, R, v, w), taus)
            wx, wy, wz = w
            # quaternion rate for a world-frame angular velocity: (0, w) * quat / 2
            Om = 0.5 * np.array(
                [[0, -wx, -wy, -wz], [wx, 0, -wz, wy], [wy, wz, 0, -wx], [wz, -wy, wx, 0]]
            )
            return qds, qdds, v, Om @ quat, a, wd

        def add(x, dx, s):
            return [xi + s * di for xi, di in zip(x, dx)]

        s0 = (qs0, qds0, o.p, quat0, o.v, o.w)
        k1 = deriv(*s0)
        s1 = [add(s0[0], k1[0], h / 2), add(s0[1], k1[1], h / 2)] + [
            s0[i] + h / 2 * k1[i] for i in range(2, 6)
        ]
        k2 = deriv(*s1)
        s2 = [add(s0[0], k2[0], h / 2), add(s0[1], k2[1], h / 2)] + [
            s0[i] + h / 2 * k2[i] for i in range(2, 6)
        ]
        k3 = deriv(*s2)
        s3 = [add(s0[0], k3[0], h), add(s0[1], k3[1], h)] + [s0[i] + h * k3[i] for i in range(2, 6)]
        k4 = deriv(*s3)

        def comb(i):
            if i < 2:
                return [
                    x + h / 6 * (a + 2 * b + 2 * c + d)
                    for x, a, b, c, d in zip(s0[i], k1[i], k2[i], k3[i], k4[i])
                ]
            return s0[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])

        qs, qds, p, quat, v, w = (comb(i) for i in range(6))
        for arm, q, qd in zip(self.arms, qs, qds):
            arm.q, arm.qd = q, qd
        self.obj_state = ObjectState(p, _quat_to_R(quat / np.linalg.norm(quat)), v, w)

    def sensors(self, taus: Sequence[np.ndarray]) -> tuple[list[JointState], list[np.ndarray]]:
        """Each arm's exact state (with its acceleration under taus) and the wrench the object
        exerts on its tool, in its base axes (a wrist force sensor's reading, sign flipped)."""
        qs = [a.q for a in self.arms]
        qds = [a.qd for a in self.arms]
        qdds, _, _, wr = self._accelerations(qs, qds, self.obj_state, taus)
        states, wrenches = [], []
        for k in range(len(self.arms)):
            Rb = self.bases[k][:3, :3]
            on_tool = -wr[k]
            states.append(JointState(qs[k].copy(), qds[k].copy(), qdds[k]))
            wrenches.append(np.concatenate((Rb.T @ on_tool[:3], Rb.T @ on_tool[3:])))
        return states, wrenches


class Coordinator(Protocol):
    """Maps all measurements of one sample to all arms' torques (chapter 4's two-level scheme:
    object-level law -> load distribution -> arm-level laws). Sample time ``dt`` (s)."""

    dt: float

    def step(
        self,
        t: float,
        states: Sequence[JointState],
        wrenches: Sequence[np.ndarray],
        obj: ObjectState,
    ) -> list[np.ndarray]: ...


@dataclass
class MultiResult:
    """A multi-arm run at the control samples: t (N,); per arm k q[k], qd[k], tau[k] (N, n_k)
    and wrench[k] (N, 6) (the object's wrench on arm k's tool, its base axes); the object's
    p (N, 3), R (N, 3, 3), v (N, 3), w (N, 3); wall_time (s)."""

    t: np.ndarray
    q: list[np.ndarray]
    qd: list[np.ndarray]
    tau: list[np.ndarray]
    wrench: list[np.ndarray]
    p: np.ndarray
    R: np.ndarray
    v: np.ndarray
    w: np.ndarray
    wall_time: float = 0.0
    engine: str = "python"
    engine_note: str = ""


def simulate_arms(
    system: ArmsAndObject,
    coordinator: Coordinator,
    t_final: float,
    substeps: int = 4,
    engine: str = "auto",
) -> MultiResult:
    """Run the coordinator on the arms and object for ``0 <= t <= t_final``: sample, compute all
    torques, hold them for one period (``substeps`` RK4 steps of ``dt / substeps``).

    `engine`: ``"python"`` (:meth:`ArmsAndObject.step`), ``"c"`` (the same steps in C,
    :mod:`.multi_c`; a ValueError saying why when it cannot) or ``"auto"`` (C when the system
    has generated models that are its plants; the result's ``engine_note`` says why not)."""
    dt = float(coordinator.dt)
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"coordinator.dt: must be positive, got {dt}")
    if substeps < 1:
        raise ValueError(f"substeps: must be >= 1, got {substeps}")
    if engine not in ("auto", "c", "python"):
        raise ValueError(f"engine: expected 'auto', 'c' or 'python', got {engine!r}")
    stepper, note = None, "engine='python'"
    if engine != "python":
        from .multi_c import plan

        stepper, note = plan(system)
        if stepper is None and engine == "c":
            raise ValueError(f"engine='c': {note}")
    N = round(t_final / dt)
    K = len(system.arms)
    hist: dict[str, list[list[np.ndarray]]] = {
        k: [[] for _ in range(K)] for k in ("q", "qd", "tau", "wrench")
    }
    obj_hist: dict[str, list[np.ndarray]] = {k: [] for k in ("p", "R", "v", "w")}
    taus = [np.zeros(a.n) for a in system.arms]
    t0 = time.perf_counter()
    for i in range(N + 1):
        t = i * dt
        states, wrenches = (system if stepper is None else stepper).sensors(taus)
        o = system.obj_state
        taus = [np.asarray(x, dtype=float) for x in coordinator.step(t, states, wrenches, o)]
        for k in range(K):
            hist["q"][k].append(states[k].q)
            hist["qd"][k].append(states[k].qd)
            hist["tau"][k].append(taus[k])
            hist["wrench"][k].append(wrenches[k])
        for key, val in zip(("p", "R", "v", "w"), o):
            obj_hist[key].append(val)
        if i == N:
            break
        if stepper is not None:
            stepper.steps(taus, dt / substeps, substeps)
        else:
            for _ in range(substeps):
                system.step(taus, dt / substeps)
        if not np.isfinite(system.obj_state.p).all():
            raise FloatingPointError(f"multi-arm simulation diverged at t = {t + dt:.4f} s")
    arm_hist = {k: [np.array(x) for x in v] for k, v in hist.items()}
    obj = {k: np.array(v) for k, v in obj_hist.items()}
    return MultiResult(
        t=np.arange(N + 1) * dt,
        q=arm_hist["q"],
        qd=arm_hist["qd"],
        tau=arm_hist["tau"],
        wrench=arm_hist["wrench"],
        p=obj["p"],
        R=obj["R"],
        v=obj["v"],
        w=obj["w"],
        wall_time=time.perf_counter() - t0,
        engine="python" if stepper is None else "c",
        engine_note=note,
    )
