"""Section 4.4.2: two planar arms carrying a 10 kg plate along the upper half circle in 1 s,
the proposed two-level scheme against master-slave and parallel control (Figs. 4.12, 4.13).

Plant: two ``planar3`` arms (Pinocchio) and the plate (:class:`regdyn.runtime.sim.multi`
RigidObject) held at its ends by grasp springs of the thesis's object stiffness 1000 N/m, all
integrated together; controllers on the generated code (:mod:`regdyn.runtime.control.coordination`).

Chosen here, before any run (the same for the three schemes):

* geometry as Section 4.3.4's (``experiments.load_sharing``): bases (0, 0), (2, 0); plate 0.5 m
  wide, centre on the upper half circle r = 0.3 m about (1.0, 0.6), quintic in 1 s, third links
  vertical down; the plate's rotational inertia 0.21 kg m^2 (a 10 kg, 0.5 m bar);
* grasps: 1000 N/m and 20 N s/m per grasp point (translation), none in rotation (the two
  points hold the plate's angle);
* control at 1 kHz, RK4 0.25 ms; task-level gains Kp = 900, Kv = 60 (critical, 30 rad/s);
  object level Kop = 400, Kov = 40; Algorithm 4.1 with p = 6, eps = 5 N, bounds by Section
  4.3.4's rule for this plate (the peak torques of each arm carrying half of 1.05 x 10 kg);
* internal force: ``(f_1 - f_2) / 2`` of the two grasp forces on the plate, norm (N); the claim's
  metrics are its peak and RMS over the run.
"""

from __future__ import annotations

import math

import numpy as np

from regdyn.runtime import control as ctl
from regdyn.runtime.control import TaskReference
from regdyn.runtime.control.coordination import (
    Arm,
    MasterSlave,
    ParallelControl,
    TwoLevel,
    internal_force,
)
from regdyn.runtime.sim import PinocchioPlant
from regdyn.runtime.sim.multi import ArmsAndObject, Grasp, RigidObject, simulate_arms

from . import load_sharing as ls
from .claims import Check, Claim, judge
from .common import model_for, remembered_experiment, rms
from .results import Experiment

__all__ = ["experiment", "object_path"]

MASS, I_Z = 10.0, 0.21
K_GRASP, D_GRASP = 1000.0, 20.0
DT, SUBSTEPS, T_FINAL = 1e-3, 4, 1.0
CHOSEN = {
    "coordination set-up": "Section 4.3.4's arms and path; 10 kg plate, I = 0.21 kg m^2; grasps "
    "1000 N/m, 20 N s/m",
    "coordination gains": "1 kHz; arms Kp = 900, Kv = 60; object Kop = 400, Kov = 40; "
    "Algorithm 4.1 p = 6, eps = 5 N",
}


def object_path(t: float) -> TaskReference:
    s, sd, sdd = ls._quintic(t)
    a, ad, add = math.pi * s, math.pi * sd, math.pi * sdd
    c, sn = math.cos(a), math.sin(a)
    r = ls.RADIUS
    return TaskReference(
        ls.CENTER + r * np.array([c, sn]),
        r * ad * np.array([-sn, c]),
        r * (add * np.array([-sn, c]) - ad * ad * np.array([c, sn])),
    )


def _arms() -> list[Arm]:
    model = model_for("planar3")
    b = ls.bounds(ls.planar_motion(MASS))  # the 4.3.4 rule with M_REF = 5.25 kg ...
    b = [bk * (1.05 * MASS / ls.M_REF) for bk in b]  # ... rescaled to this plate
    arms = []
    task = ctl.TaskSpace(model, ("x", "y", "rz"))
    for k, side in enumerate((-1, 1)):
        offset = np.array([side * ls.PLATE_HALF, 0.0])
        arms.append(Arm(model, task, ls.BASES_PLANAR[k], offset, -math.pi / 2, 900.0, 60.0, b[k]))
    return arms


def grasp_damping(k_grasp: float) -> float:
    """The grasp damping at stiffness `k_grasp`: the chosen 20 N s/m at 1000 N/m, scaled by
    sqrt(k / 1000) so that every stiffness of the sensitivity sweep has the same damping ratio."""
    return D_GRASP * math.sqrt(k_grasp / K_GRASP)


def _system(arms: list[Arm], k_grasp: float = K_GRASP) -> ArmsAndObject:
    plants, bases, grasps = [], [], []
    ref = object_path(0.0)
    for arm, q0 in zip(arms, ([0.2, 1.6, -3.4], [2.9, -1.6, -2.87])):
        plant = PinocchioPlant(model_for("planar3").spec)
        q = ls._ik(arm.task, arm.desired(ref).x, np.array(q0))
        plant.reset(q, np.zeros(3))
        plants.append(plant)
        base = np.eye(4)
        base[:2, 3] = arm.base
        bases.append(base)
        Tg = np.eye(4)
        Tg[:2, 3] = arm.offset
        Tg[:3, :3] = plant.tool_pose(q)[:3, :3]
        d = grasp_damping(k_grasp)
        grasps.append(Grasp(Tg, k_lin=k_grasp, d_lin=d, k_rot=0.0, d_rot=0.0))
    obj = RigidObject(MASS, (1e-3, 1e-3, I_Z), gravity=(0.0, -9.81, 0.0))
    # the generated planar3 with the plants' theta: simulate_arms integrates in C (multi_c)
    system = ArmsAndObject(plants, bases, obj, grasps, models=[model_for("planar3")] * 2)
    system.grasp_at_rest()
    return system


def run(scheme: str, eps: float = 5.0, k_grasp: float = K_GRASP):
    """One 1 s run of `scheme` with grasp stiffness `k_grasp` (N/m, per grasp point)."""
    arms = _arms()
    system = _system(arms, k_grasp)
    make = {
        "proposed": lambda: TwoLevel(arms, MASS, object_path, DT, eps=eps),
        "master-slave": lambda: MasterSlave(arms, MASS, object_path, DT),
        "parallel": lambda: ParallelControl(arms, MASS, object_path, DT),
    }
    coordinator = make[scheme]()
    res = simulate_arms(system, coordinator, T_FINAL, substeps=SUBSTEPS)
    return res, coordinator


def _internal(res) -> np.ndarray:
    return np.array([np.linalg.norm(internal_force((w1, w2), 2))
                     for w1, w2 in zip(res.wrench[0], res.wrench[1])])  # fmt: skip


def _squeeze(res) -> np.ndarray:
    """(N,) the squeeze: ``(f_1 - f_2) / 2`` along the grasp line (the plate's x axis), N.

    Unequal shares of the load put ``(lambda_1 - lambda_2) f / 2`` into ``(f_1 - f_2) / 2``
    without squeezing the plate; only the part along the line through the two grasp points
    is internal to the object (the null space of the two point grasps' grasp matrix)."""
    e = res.R[:, :2, 0]  # the grasp points lie on the plate's x axis (the grasp offsets)
    f = 0.5 * (np.array(res.wrench[0])[:, :2] - np.array(res.wrench[1])[:, :2])
    return np.abs(np.sum(f * e, axis=1))


OTHERS = ("master-slave", "parallel")  # the schemes Fig. 4.13 compares the proposed one with


def lowest_claim(
    thesis: str,
    what: str,
    per_scheme: dict[str, np.ndarray],
    equal: np.ndarray,
    *,
    interpretation: str = "",
    more: str = "",
) -> Claim:
    """Fig. 4.13's row (Section 4.4.2): the proposed scheme's peak and RMS of `what` (N, a time
    series per scheme in `per_scheme`) are both below every other scheme's; the control is the
    two-level scheme with equal shares (`equal`). `more`: text appended to the measured column."""
    peak = {k: float(v.max()) for k, v in per_scheme.items()}
    rmsv = {k: float(rms(v)) for k, v in per_scheme.items()}

    def lowest(pk: float, rm: float) -> float:  # min over the other schemes of their / this
        return float(min(min(peak[k] / pk, rmsv[k] / rm) for k in OTHERS))

    return judge(
        thesis,
        Check(f"min over the other schemes of their peak or RMS {what} / this one's", ">", 1.0),
        lowest(peak["proposed"], rmsv["proposed"]),
        {"two-level scheme with equal shares": lowest(float(equal.max()), float(rms(equal)))},
        interpretation=interpretation,
        measured=f"{what} peak / RMS (N): "
        + "; ".join(f"{k} {peak[k]:.2f} / {rmsv[k]:.2f}" for k in peak)
        + f"; equal shares {equal.max():.2f} / {rms(equal):.2f}"
        + more,
    )


@remembered_experiment  # 1000 N/m also in ch4_fidelity's stiffness sweep: run once
def experiment(k_grasp: float = K_GRASP) -> Experiment:
    """Section 4.4.2's rows with grasp stiffness `k_grasp` (the chosen 1000 N/m by default; the
    sweep over it is :func:`experiments.ch4_fidelity.stiffness_sweep`).

    Raises:
        FloatingPointError: a run overflowed (too stiff a grasp for the integrator's step):
            never a table of inf or NaN.
    """
    ex = Experiment("coordination", "4.4.2 (Figs. 4.12, 4.13)", chosen=dict(CHOSEN))
    out = {}
    with np.errstate(over="raise", invalid="raise"):
        for name in ("proposed", "master-slave", "parallel"):
            res, coord = run(name, k_grasp=k_grasp)
            out[name] = (res, coord)
        # control: the two-level scheme with equal shares
        equal, _ = run("proposed", eps=1e9, k_grasp=k_grasp)
    ex.extra["runs"] = out
    fint = {k: _internal(r) for k, (r, _) in out.items()}
    f_eq = _internal(equal)
    peak = {k: float(v.max()) for k, v in fint.items()}
    rmsv = {k: float(rms(v)) for k, v in fint.items()}
    ex.extra.update(
        peak=dict(peak, equal=float(f_eq.max())), rms=dict(rmsv, equal=float(rms(f_eq)))
    )
    ex.claims.append(lowest_claim(
        f"Fig. 4.13: the proposed scheme gives the lowest internal forces (object stiffness "
        f"{k_grasp:g})", "internal force", fint, f_eq,
    ))  # fmt: skip
    sq = {k: _squeeze(r) for k, (r, _) in out.items()}
    sq_eq = _squeeze(equal)
    sq_peak = {k: float(v.max()) for k, v in sq.items()}
    ex.claims.append(lowest_claim(
        f"Fig. 4.13: the proposed scheme gives the lowest internal forces, read as the squeeze "
        f"along the grasp line (object stiffness {k_grasp:g})", "squeeze", sq, sq_eq,
        interpretation="unequal shares are not internal force: only (f_1 - f_2) / 2 along the "
        "line through the grasp points squeezes the plate",
    ))  # fmt: skip
    ex.extra.update(squeeze_peak=dict(sq_peak, equal=float(sq_eq.max())))
    res = out["proposed"][0]
    ref = np.array([object_path(t).x for t in res.t])
    e_obj = np.linalg.norm(res.p[:, :2] - ref, axis=1)
    ex.extra["e_obj"] = {k: float(np.linalg.norm(r.p[:, :2] - ref, axis=1).max())
                         for k, (r, _) in out.items()}  # fmt: skip
    ex.claims.append(judge(
        "Fig. 4.12: the proposed scheme tracks the object and both arms satisfactorily",
        Check("max object tracking error (m)", "<", 0.01),
        float(e_obj.max()),
        {k: float(np.linalg.norm(r.p[:, :2] - ref, axis=1).max())
         for k, (r, _) in out.items() if k != "proposed"},
        interpretation="'satisfactorily' = within 10 mm",
        measured=f"RMS {1e3 * rms(e_obj):.2f} mm",
    ))  # fmt: skip
    sag = MASS * 9.81 / (2 * k_grasp)
    ex.notes.append(
        f"The grasps' compliance ({k_grasp:g} N/m each) lets the plate hang ~{1e3 * sag:.0f} mm "
        "below the grippers under its weight, so no scheme tracks the object within centimetres. "
        "The internal force of the proposed scheme comes from the distribution, not from the "
        "object-level loop: the same two-level scheme with equal shares (the control row) "
        "stays near master-slave's level, while Algorithm 4.1's unequal shares, fed forward to "
        "two arms that also position-track their nominal gripper paths, are taken up by the "
        "compliant grasps as squeeze."
    )
    return ex
