"""Section 4.4's coordination schemes on the PR2 (:mod:`experiments.pr2_dual`): the proposed
two-level scheme, master-slave and parallel control of the two arms holding the box on
:class:`regdyn.runtime.sim.multi.ArmsAndObject`, their metrics, and Figs. 4.12-4.13's rows."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .pr2_dual import (
    BOX_MASS,
    BOX_MOVE,
    BOX_START,
    BOX_WIDTH,
    EPS,
    T_MOVE,
    G,
    P,
    Pr2Error,
    _quintic,
    _rotvec,
    arm_spec,
    dual_motion,
    effort_bounds,
    load_arm,
)
from .results import Experiment

__all__ = [
    "coordination_run",
    "coordination_rows",
    "coordination_figure",
    "SpatialScheme",
    "internal_force",
    "squeeze",
    "object_error",
]

# ---------------------------------------------------------------------------------------------
# the coordination schemes on the multi-arm plant (Section 4.4 on the PR2), fixed before any run:
# 1 kHz, RK4 0.25 ms; each gripper tracks its full pose by resolved acceleration (Kp = 900,
# Kv = 60 as Section 4.4.2's planar arms; the 7th DOF's self-motion damped with KN = 10 1/s);
# object level Kop = 400, Kov = 40; Algorithm 4.1 p = 6, eps = 5 N; grasps 1e5 N/m (a firm grip
# between 4.4.2's compliant 1e3 and its rigid 1e7), damping 200 N s/m (4.4.2's ratio), rotation
# 200 N m/rad, 4 N m s/rad; a 0.3 x 0.2 x 0.2 m box of BOX_MASS kg.

DT, SUBSTEPS = 1e-3, 4
KP, KV, KN = 900.0, 60.0, 10.0
KOP, KOV = 400.0, 40.0
K_GRASP, D_GRASP, K_ROT, D_ROT = 1e5, 200.0, 200.0, 4.0
BOX_DIMS = (0.3, 0.2, 0.2)  # m: the width along y, between the grippers
SCHEMES = ("proposed", "master-slave", "parallel")


@dataclass
class SpatialArm:
    """A PR2 arm in the scheme: its model, grasp offset (3,) (tool minus box centre, torso
    frame), held tool orientation R (3, 3) and bounds b (7,)."""

    model: object
    offset: np.ndarray
    R: np.ndarray
    b: np.ndarray

    def desired(self, x, xd, xdd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The gripper's desired pose, twist and acceleration for the box's (x, xd, xdd)."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R, x + self.offset
        z = np.zeros(3)
        return T, np.concatenate((xd, z)), np.concatenate((xdd, z))  # np.r_'s, 10x cheaper

    def computed_torque(self, state, T_des, v_des, a_des) -> tuple[np.ndarray, np.ndarray]:
        """(4.42) without the load, 6-D: (tau, J rows x, y, z)."""
        q, qd = state.q, state.qd
        T, J = self.model.fk(q), self.model.J(q)
        e = np.concatenate((T_des[:3, 3] - T[:3, 3], _rotvec(T_des[:3, :3] @ T[:3, :3].T)))
        a = a_des + KV * (v_des - J @ qd) + KP * e
        Jp = np.linalg.pinv(J)
        qdd = Jp @ (a - self.model.Jdot(q, qd) @ qd) - KN * (np.eye(len(q)) - Jp @ J) @ qd
        return self.model.tau(q, qd, qdd), J[:3]


def box_path(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The box centre's desired (x, xd, xdd) at time t (torso frame)."""
    s, sd, sdd = _quintic(t / T_MOVE)
    return (BOX_START + s * BOX_MOVE, sd / T_MOVE * BOX_MOVE, sdd / T_MOVE**2 * BOX_MOVE)


class SpatialScheme:
    """Proposed (two-level with Algorithm 4.1), master-slave or parallel control of two arms."""

    def __init__(self, arms: list[SpatialArm], scheme: str, eps: float = EPS) -> None:
        if scheme not in SCHEMES:
            raise Pr2Error(f"scheme: expected one of {SCHEMES}, got {scheme!r}")
        self.arms, self.scheme, self.eps, self.dt = arms, scheme, eps, DT
        self.g = np.array([0.0, 0.0, G])
        self._prev = None
        self.log: dict[str, list] = {"lam": []}

    def step(self, t, states, wrenches, obj) -> list[np.ndarray]:
        from regdyn.runtime.control.load_distribution import LoadProblem, pnorm_distribution

        x, xd, xdd = box_path(t)
        if self.scheme == "master-slave":  # arm 1 leads, arm 2 follows its actual gripper
            m = self.arms[0]
            q, qd = states[0].q, states[0].qd
            xa = m.model.fk(q)[:3, 3] - m.offset
            va = (m.model.J(q) @ qd)[:3]
            refs = [m.desired(x, xd, xdd), self.arms[1].desired(xa, va, xdd)]
        else:
            refs = [a.desired(x, xd, xdd) for a in self.arms]
        tj = [a.computed_torque(s, *r) for a, s, r in zip(self.arms, states, refs)]
        if self.scheme != "proposed":  # equal shares of the nominal load
            f = BOX_MASS * (xdd + self.g) / 2
            self.log["lam"].append(np.full(3, 0.5))
            return [tau + J.T @ f for tau, J in tj]
        f_o = BOX_MASS * (xdd + KOV * (xd - obj.v) + KOP * (x - obj.p) + self.g)  # (4.41)
        pr = LoadProblem(f_o, [J for _, J in tj], [tau for tau, _ in tj], [a.b for a in self.arms])
        d = pnorm_distribution(pr, p=P, eps=self.eps, fused=True,
                               x0=None if self._prev is None else self._prev[:-1])  # fmt: skip
        self._prev = d.lam
        self.log["lam"].append(d.lam[0].copy())
        return [tau + J.T @ (lam * f_o) for (tau, J), lam in zip(tj, d.lam)]


def coordination_run(scheme: str, t_final: float = T_MOVE, eps: float = EPS):
    """One run of `scheme` on :class:`regdyn.runtime.sim.multi.ArmsAndObject` (two PR2 arm
    plants from the arms' specs, the box, compliant grasps); (MultiResult, scheme)."""
    from regdyn.runtime.sim import PinocchioPlant
    from regdyn.runtime.sim.multi import ArmsAndObject, Grasp, RigidObject, simulate_arms

    mo = dual_motion(samples=1)
    arms, plants, grasps = [], [], []
    for k, (side, y) in enumerate((("r", -0.5), ("l", 0.5))):
        model = load_arm(side)
        offset = np.array([0.0, y * BOX_WIDTH, 0.0])
        arms.append(SpatialArm(model, offset, np.eye(3), effort_bounds(model)))
        plant = PinocchioPlant(arm_spec(side)[1])
        plant.reset(mo.q[k][0], np.zeros(7))
        plants.append(plant)
        Tg = np.eye(4)
        Tg[:3, 3] = offset  # the tool frame in the box frame (axes aligned with the torso's)
        grasps.append(Grasp(Tg, k_lin=K_GRASP, d_lin=D_GRASP, k_rot=K_ROT, d_rot=D_ROT))
    a, b, c = BOX_DIMS
    inertia = (BOX_MASS * (b * b + c * c) / 12, BOX_MASS * (a * a + c * c) / 12,
               BOX_MASS * (a * a + b * b) / 12)  # fmt: skip
    system = ArmsAndObject(
        plants,
        [np.eye(4), np.eye(4)],
        RigidObject(BOX_MASS, inertia),
        grasps,
        models=[load_arm("r"), load_arm("l")],
    )  # fmt: skip (C RK4)
    system.grasp_at_rest()
    coord = SpatialScheme(arms, scheme, eps)
    return simulate_arms(system, coord, t_final, substeps=SUBSTEPS), coord


def internal_force(res) -> np.ndarray:
    """(N,) |(f_1 - f_2) / 2| of the two grasp forces (N)."""
    return np.linalg.norm(0.5 * (res.wrench[0][:, :3] - res.wrench[1][:, :3]), axis=1)


def squeeze(res) -> np.ndarray:
    """(N,) the part of ``(f_1 - f_2) / 2`` along the grasp line (the box's y axis), N: unequal
    shares of the load are not internal force, only this squeezes the box."""
    f = 0.5 * (res.wrench[0][:, :3] - res.wrench[1][:, :3])
    return np.abs(np.sum(f * res.R[:, :, 1], axis=1))


def object_error(res) -> np.ndarray:
    """(N,) |x_box - x_box,des| (m)."""
    return np.linalg.norm(res.p - np.array([box_path(t)[0] for t in res.t]), axis=1)


def coordination_rows(ex: Experiment) -> None:
    """Figs. 4.12-4.13's rows on the PR2: the three schemes and the equal-share control."""
    from .claims import Check, judge
    from .coordination import lowest_claim

    runs = {k: coordination_run(k) for k in SCHEMES}
    equal, _ = coordination_run("proposed", eps=1e9)  # the two-level scheme, equal shares
    ex.extra["coordination"] = runs
    fint = {k: internal_force(r) for k, (r, _) in runs.items()}
    f_eq = internal_force(equal)
    ex.claims.append(lowest_claim(
        f"Fig. 4.13 on the PR2: the proposed scheme gives the lowest internal forces (grasps "
        f"{K_GRASP:g} N/m)", "internal force", fint, f_eq,
        more="; peak squeeze along the grasp line: "
        + ", ".join(f"{k} {squeeze(r).max():.2f}" for k, (r, _) in runs.items())
        + f", equal shares {squeeze(equal).max():.2f}",
    ))  # fmt: skip
    e = {k: object_error(r) for k, (r, _) in runs.items()}
    ex.claims.append(judge(
        "Fig. 4.12 on the PR2: the proposed scheme tracks the object satisfactorily",
        Check("max object tracking error (m)", "<", 0.01),
        float(e["proposed"].max()),
        {k: float(v.max()) for k, v in e.items() if k != "proposed"},
        interpretation="'satisfactorily' = within 10 mm (as Section 4.4.2's row)",
        measured=f"RMS {1e3 * np.sqrt(np.mean(e['proposed'] ** 2)):.2f} mm; sag under the "
        f"box's weight {1e3 * BOX_MASS * G / (2 * K_GRASP):.2f} mm",
    ))  # fmt: skip


def coordination_figure(ex: Experiment, out: Path, written: list[Path]) -> None:
    """Figs. 4.12-4.13 on the PR2: internal force and box tracking error per scheme (the second
    figure of :func:`experiments.pr2_dual.figures`)."""
    import matplotlib.pyplot as plt

    from .common import save_figure

    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k, (name, (res, _)) in enumerate(ex.extra["coordination"].items()):
        axs[0].plot(res.t, internal_force(res), ("-", "--", ":")[k], label=name)
        axs[1].plot(res.t, 1e3 * object_error(res), ("-", "--", ":")[k], label=name)
    axs[0].set_ylabel("internal force |(f_1 - f_2)/2| (N)")
    axs[1].set_ylabel("box tracking error (mm)")
    axs[1].set_xlabel("t (s)")
    for ax in axs:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Figs. 4.12-4.13 on the PR2: coordination schemes, grasps {K_GRASP:g} N/m")
    save_figure(fig, out, "fig4_13_pr2_coordination.png", written)
