"""Section 4.4's coordination schemes on the PR2 (:mod:`experiments.pr2_dual`): the proposed
two-level scheme, master-slave and parallel control of the two arms holding the box on
:class:`regdyn.runtime.sim.multi.ArmsAndObject`, their metrics, and Figs. 4.12-4.13's rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from regdyn.runtime.control.coordination import (
    MasterSlave,
    ParallelControl,
    SpatialArm,
    TwoLevel,
)
from regdyn.runtime.control.coordination import internal_force as ctl_internal_force
from regdyn.runtime.control.records import TaskReference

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
    "scheme",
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


def box_path(t: float) -> TaskReference:
    """The box centre's desired (x, xd, xdd) at time t (torso frame)."""
    s, sd, sdd = _quintic(t / T_MOVE)
    return TaskReference(BOX_START + s * BOX_MOVE, sd / T_MOVE * BOX_MOVE,
                         sdd / T_MOVE**2 * BOX_MOVE)  # fmt: skip


# --8<-- [start:schemes]
def scheme(arms: list[SpatialArm], name: str, eps: float = EPS):
    """The coordinator `name` of :data:`SCHEMES` (regdyn.runtime.control.coordination) for the
    two PR2 arms and the box, with this study's gains."""
    if name not in SCHEMES:
        raise Pr2Error(f"scheme: expected one of {SCHEMES}, got {name!r}")
    if name == "proposed":
        return TwoLevel(arms, BOX_MASS, box_path, DT, Kop=KOP, Kov=KOV, p=P, eps=eps, gravity=G)
    make = MasterSlave if name == "master-slave" else ParallelControl
    return make(arms, BOX_MASS, box_path, DT, gravity=G)


# --8<-- [end:schemes]


def coordination_run(name: str, t_final: float = T_MOVE, eps: float = EPS):
    """One run of scheme `name` on :class:`regdyn.runtime.sim.multi.ArmsAndObject` (two PR2 arm
    plants from the arms' specs, the box, compliant grasps); (MultiResult, scheme)."""
    from regdyn.runtime.sim import PinocchioPlant
    from regdyn.runtime.sim.multi import ArmsAndObject, Grasp, RigidObject, simulate_arms

    mo = dual_motion(samples=1)
    arms, plants, grasps = [], [], []
    for k, (side, y) in enumerate((("r", -0.5), ("l", 0.5))):
        model = load_arm(side)
        offset = np.array([0.0, y * BOX_WIDTH, 0.0])
        arms.append(SpatialArm(model, offset, np.eye(3), effort_bounds(model), KP, KV, KN))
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
    coord = scheme(arms, name, eps)
    return simulate_arms(system, coord, t_final, substeps=SUBSTEPS), coord


def internal_force(res) -> np.ndarray:
    """(N,) |(f_1 - f_2) / 2| of the two grasp forces (N)."""
    return np.linalg.norm(ctl_internal_force(res.wrench[:2], 3), axis=1)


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
