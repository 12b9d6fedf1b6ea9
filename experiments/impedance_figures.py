"""Figures of chapters 3 and 4 (called by ``python -m experiments.figures``)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from regdyn.runtime.sim import SimResult

from . import impedance as im
from .common import label_axes
from .common import save_figure as _save
from .results import Experiment

__all__ = [
    "impedance_figures",
    "puma_contact_figures",
    "load_sharing_figures",
    "coordination_figures",
]


def _panels(r: SimResult, title: str, second: str, out: Path, name: str, written) -> None:
    """(a) trajectories, (b) torques or the m2 estimate, (c) tracking error, (d) contact force."""
    fig, axs = plt.subplots(2, 2, figsize=(10, 7.5))
    x, x_t, x_v = r.extra["x"], r.extra["x_t"], r.q_des
    ax = axs[0, 0]
    ax.plot(x_v[:, 0], x_v[:, 1], "--", color="0.5", label="virtual x_v")
    ax.plot(x_t[:, 0], x_t[:, 1], "-.", label="TIRT x_t")
    ax.plot(x[:, 0], x[:, 1], "-", lw=1.2, label="actual x")
    ax.axvline(im.X_WALL, color="k", lw=2, label="wall")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("(a) trajectories")
    ax.legend(fontsize=8, loc="upper right")
    ax = axs[0, 1]
    if second == "torque":
        for j, ls in ((0, "-"), (1, "--")):
            ax.plot(r.t, r.tau[:, j], ls, label=f"joint {j + 1}")
        ax.set_ylabel("applied torque (N m)")
        ax.set_title("(b) control torques")
        ax.legend(fontsize=8)
    else:
        ax.plot(r.t, r.p_hat[:, 0], "-", label="estimated m2")
        ax.axhline(im.M2_TRUE, color="k", ls="--", label="true m2 = 1 kg")
        ax.axhspan(0.8, 1.2, color="g", alpha=0.12, label="20 %")
        ax.set_ylabel("m2 (kg)")
        ax.set_title("(b) estimated m2")
        ax.legend(fontsize=8)
    ax = axs[1, 0]
    e = x - x_t
    ax.plot(r.t, e[:, 0], "-", label="x - x_t")
    ax.plot(r.t, e[:, 1], "--", label="y - y_t")
    ax.set_ylabel("tracking error (m)")
    ax.set_title("(c) tracking error against the TIRT")
    ax.legend(fontsize=8)
    ax = axs[1, 1]
    ax.plot(r.t, r.wrench[:, 0], "-", label="true (wall on tool, x)")
    if np.abs(r.wrench_meas - r.wrench).max() > 0:
        ax.plot(r.t, r.wrench_meas[:, 0], ",", color="0.5", label="sensor reading")
    ax.set_ylabel("contact force (N)")
    ax.set_title("(d) contact force")
    ax.legend(fontsize=8)
    for a in (axs[0, 1], axs[1, 0], axs[1, 1]):
        a.set_xlabel("t (s)")
        a.grid(alpha=0.3)
    axs[0, 0].grid(alpha=0.3)
    fig.suptitle("\n".join(textwrap.wrap(title, 100)))
    _save(fig, out, name, written)


def impedance_figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    R = ex.runs
    title = "Fig. 3.5: conventional impedance control (3.5), true m2 = 1 kg, perfect sensor"
    _panels(R["conventional, m2 = 1 kg"], title, "torque", out, "fig3_5_conventional_true.png",
            written)  # fmt: skip
    r = R["conventional, m2 = 1 kg"]
    fig, axs = plt.subplots(1, 2, figsize=(10, 4))
    for j, (ax, lab) in enumerate(zip(axs, ("x", "y"))):
        ax.plot(r.t, r.q_des[:, j], "-", label=f"virtual {lab}_v")
        ax.plot(r.t, r.extra["x_t"][:, j], "--", label=f"TIRT {lab}_t")
        label_axes(ax, "t (s)", f"{lab} (m)")
    fig.suptitle("Fig. 3.6: the TIRT versus the virtual trajectory (conventional, true m2)")
    _save(fig, out, "fig3_6_tirt_vs_virtual.png", written)
    title = "Fig. 3.7: conventional impedance control with m2 = 2.5 kg in the model"
    _panels(R["conventional, m2 = 2.5 kg"], title, "torque", out,
            "fig3_7_conventional_wrong_m2.png", written)  # fmt: skip
    reading = "sustained"
    for key, fig_no, what, slug in (
        ("3.1", "3.8", "Algorithm 3.1 without saturation", "alg31"),
        ("3.1 at 75 %", "3.9", "Algorithm 3.1, torques limited to 75 % of Fig. 3.8's peak",
         "alg31_saturated"),
        ("3.2 at 75 %", "3.10", "Algorithm 3.2, same torque limits", "alg32"),
    ):  # fmt: skip
        label = f"Algorithm {key}, noise of the {reading} peak"
        if label in R:
            _panels(R[label], f"Fig. {fig_no}: {what} (m2 guessed 2.5 kg, sensor noise 3 sigma = "
                    f"15 % of the {reading} contact-force peak)", "m2", out,
                    f"fig{fig_no.replace('.', '_')}_{slug}.png", written)  # fmt: skip
    sw = ex.extra.get("sweep")
    if sw:
        fig, axs = plt.subplots(1, 2, figsize=(9, 3.8))
        for ax, name in zip(axs, ("3.1", "3.2")):
            ax.imshow(sw["ok"][name].astype(float), cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
            ax.set_xticks(range(len(sw["gammas"])), [f"{g:g}" for g in sw["gammas"]])
            ax.set_yticks(range(len(sw["fractions"])), [f"{f:g}" for f in sw["fractions"]])
            ax.set_xlabel("Gamma")
            ax.set_ylabel("Psi / b_n")
            ax.set_title(f"Algorithm {name}: {int(sw['ok'][name].sum())} successes (green)")
        fig.suptitle("Section 3.7 sensitivity remark: success over the same (Psi, Gamma) grid")
        _save(fig, out, "fig3_sensitivity_psi_gamma.png", written)


def puma_contact_figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    """Figs. 3.12-3.16 of Section 3.8 for both algorithms."""
    from . import puma_contact as pc

    ts = np.linspace(0, pc.T_FINAL, 801)
    path = np.array([pc.tip_path(t).x for t in ts])
    fig, ax = plt.subplots(figsize=(6, 5))
    half = ts <= 4.0
    ax.plot(path[half, 0], path[half, 1], "-", label="out (0-4 s)")
    ax.plot(path[~half, 0], path[~half, 1], "--", label="back (4-8 s)")
    x0, x1 = pc.X_WALL - pc.HALF_WIDTH, pc.X_WALL + pc.HALF_WIDTH
    ax.fill_between([x0, x1], pc.Y_WALL - 0.1, pc.Y_WALL, color="0.6", label="block")
    ax.set_aspect("equal")
    label_axes(ax, "x (m)", "y (m)")
    ax.set_title("Fig. 3.12: desired tip trajectory (puma3_planar, tool 0.25 m)")
    _save(fig, out, "fig3_12_puma_tip_path.png", written)
    names = ("Algorithm 3.1", "Algorithm 3.2")
    fig, axs = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for c, name in enumerate(names):
        r = ex.runs[name]
        for row, (j, lab) in enumerate(((1, "Y (normal)"), (0, "X (tangent)"))):
            axs[row, c].plot(r.t, r.wrench_meas[:, j], ",", color="0.5", label="sensor reading")
            axs[row, c].plot(r.t, r.wrench[:, j], "-", label="true")
            axs[row, c].set_title(f"{name}: contact force, {lab}")
            axs[row, c].set_ylabel("N")
            axs[row, c].grid(alpha=0.3)
        axs[1, c].set_xlabel("t (s)")
    axs[0, 0].legend(fontsize=8)
    fig.suptitle("Fig. 3.13: contact forces (block top, 200 Hz sensor, 3 sigma = 10 N noise)")
    _save(fig, out, "fig3_13_puma_contact_forces.png", written)
    fig, axs = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for c, name in enumerate(names):
        r = ex.runs[name]
        e = r.extra["x"] - r.extra["x_t"]
        for row, (j, lab) in enumerate(((1, "Y (normal)"), (0, "X (tangent)"))):
            axs[row, c].plot(r.t, e[:, j] * 1e3, "-")
            axs[row, c].set_title(f"{name}: tracking error, {lab}")
            axs[row, c].set_ylabel("mm")
            axs[row, c].grid(alpha=0.3)
        axs[1, c].set_xlabel("t (s)")
    fig.suptitle("Fig. 3.14: tip tracking errors against the TIRT")
    _save(fig, out, "fig3_14_puma_tracking_errors.png", written)
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, name in enumerate((*names, "control: Gamma = 0")):
        ax.plot(ex.runs[name].t, ex.runs[name].p_hat[:, 0], ("-", "--", ":")[k], label=name)
    ax.axhline(pc.M3_TRUE, color="k", lw=0.8, label="true 1.36 kg")
    label_axes(ax, "t (s)", "m3 (kg)")
    ax.set_title("Fig. 3.15: estimated mass of the third link (sensor included)")
    _save(fig, out, "fig3_15_puma_mass_estimate.png", written)
    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for j, ax in enumerate(axs):
        for k, name in enumerate(names):
            r = ex.runs[name]
            ax.plot(r.t, 10.0 * r.tau[:, j] / pc.TAU_MAX[j], ("-", "--")[k], label=name)
        ax.axhline(10, color="r", lw=0.6)
        ax.axhline(-10, color="r", lw=0.6)
        ax.set_ylabel(f"joint {j + 1} (V)")
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[-1].set_xlabel("t (s)")
    fig.suptitle("Fig. 3.16: control voltages (applied, 10 V = the torque limit)")
    _save(fig, out, "fig3_16_puma_voltages.png", written)


def _arm_norms(t, dists, title: str, out: Path, name: str, written: list[Path]) -> None:
    """|tau_k|_inf of both arms over time, the admissibility line at 1."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for k in range(2):
        ax.plot(t, [d.tau_inf[k] for d in dists], ("-", "--")[k], label=f"arm {k + 1}")
    ax.axhline(1.0, color="r", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|tau_k|_inf")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title)
    _save(fig, out, name, written)


def load_sharing_figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    """Figs. 4.3-4.7, 4.9-4.10 of Section 4.3.4."""
    from . import load_sharing as ls

    def four(motion, dists, title, name):
        t = motion.t
        fig, axs = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
        for j, lab in enumerate("xyz"[: motion.f.shape[1]]):
            axs[0, 0].plot(t, motion.f[:, j], ("-", "--", ":")[j], label=f"f_{lab}")
            axs[0, 1].plot(t, [d.lam[0, j] for d in dists], ("-", "--", ":")[j],
                           label=f"lambda_1 ({lab})")  # fmt: skip
        axs[0, 0].set_title("(a) load to distribute (N)")
        axs[0, 1].set_title("(b) distribution factor of arm 1")
        b = ls.bounds(motion)
        for k in range(2):
            tau = np.array([motion.problem(i, b).torques(d.lam)[k] for i, d in enumerate(dists)])
            for j in range(tau.shape[1]):
                axs[1, k].plot(t, tau[:, j], ("-", "--", ":")[j], label=f"joint {j + 1}")
            axs[1, k].axhspan(-1, 1, color="g", alpha=0.08)
            axs[1, k].set_title(f"({'cd'[k]}) normalized joint forces, arm {k + 1}")
        for ax in axs.flat:
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        for ax in axs[1]:
            ax.set_xlabel("t (s)")
        fig.suptitle(title)
        _save(fig, out, name, written)

    mo, sp = ex.extra["planar"], ex.extra["spatial"]
    four(mo, ex.extra["a41"], "Fig. 4.3: load distribution by Algorithm 4.1, p = 6, eps = 15",
         "fig4_3_alg41_p6.png")  # fmt: skip
    four(mo, ex.extra["ls"], "Fig. 4.4: Algorithm 4.1 with p = 1 (least squares), eps = 15",
         "fig4_4_alg41_p1.png")  # fmt: skip
    four(mo, ex.extra["a42"], "Fig. 4.5: load distribution by Algorithm 4.2 (scalar), p = 6",
         "fig4_5_alg42_p6.png")  # fmt: skip
    fig, ax = plt.subplots(figsize=(8, 4))
    cases = (("a41", "Algorithm 4.1, p = 6"), ("ls", "p = 1"), ("a42", "Algorithm 4.2, p = 6"),
             ("lp", "LP optimum"))  # fmt: skip
    for k, (key, lab) in enumerate(cases):
        ax.plot(mo.t, [d.tau_max for d in ex.extra[key]], ("-", "--", "-.", ":")[k], label=lab)
    ax.axhline(1.0, color="r", lw=0.8)
    label_axes(ax, "t (s)", "|tau|_inf (normalized)")
    ax.set_title("Fig. 4.6: |tau|_inf for the three cases (and the LP optimum)")
    _save(fig, out, "fig4_6_norms.png", written)
    _arm_norms(mo.t, ex.extra["heavy"], "Fig. 4.7: Algorithm 4.1, p = 6, eps = 15, plate 5.5 kg",
               out, "fig4_7_heavy_plate.png", written)  # fmt: skip
    four(sp, ex.extra["s41"], "Fig. 4.9: spatial arms, Algorithm 4.1 with p = 6 and mu = 0.02",
         "fig4_9_spatial_alg41.png")  # fmt: skip
    _arm_norms(sp.t, ex.extra["s41"], "Fig. 4.10: |tau_1|_inf and |tau_2|_inf, spatial arms",
               out, "fig4_10_spatial_norms.png", written)  # fmt: skip


def coordination_figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    """Figs. 4.12 (the proposed scheme) and 4.13 (internal forces of the three schemes)."""
    from . import coordination as co

    runs = ex.extra["runs"]
    res, coord = runs["proposed"]
    ref = np.array([co.object_path(t).x for t in res.t])
    fig, axs = plt.subplots(2, 2, figsize=(10, 7))
    axs[0, 0].plot(ref[:, 0], ref[:, 1], "--", label="desired")
    axs[0, 0].plot(res.p[:, 0], res.p[:, 1], "-", label="actual")
    axs[0, 0].set_title("(a) object tracking (m)")
    axs[0, 0].set_aspect("equal")
    axs[0, 1].plot(res.t, 1e3 * (res.p[:, 0] - ref[:, 0]), "-", label="x")
    axs[0, 1].plot(res.t, 1e3 * (res.p[:, 1] - ref[:, 1]), "--", label="y")
    axs[0, 1].set_title("(b) object tracking error (mm)")
    lam = np.array(coord.log["lam"])
    axs[1, 0].plot(res.t, lam[:, 0], "-", label="lambda_1 (x)")
    axs[1, 0].plot(res.t, lam[:, 1], "--", label="lambda_1 (y)")
    axs[1, 0].plot(res.t, 1 - lam[:, 1], ":", label="lambda_2 (y)")
    axs[1, 0].set_title("(c, d) load sharing")
    for k, arm in enumerate(coord.arms):
        des = np.array([arm.desired(co.object_path(t)).x[:2] for t in res.t])
        act = np.array([arm.task.x(q)[:2] for q in res.q[k]])
        axs[1, 1].plot(res.t, 1e3 * np.linalg.norm(act - des, axis=1), ("-", "--")[k],
                       label=f"arm {k + 1}")  # fmt: skip
    axs[1, 1].set_title("(f, h) gripper tracking error (mm)")
    for ax in axs.flat:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in (axs[0, 1], axs[1, 0], axs[1, 1]):
        ax.set_xlabel("t (s)")
    fig.suptitle("Fig. 4.12: coordination results, proposed two-level scheme (10 kg plate)")
    _save(fig, out, "fig4_12_coordination.png", written)
    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, (name, (r, _)) in zip(axs, runs.items()):
        f = np.array([0.5 * (w1[:2] - w2[:2]) for w1, w2 in zip(r.wrench[0], r.wrench[1])])
        ax.plot(r.t, f[:, 0], "-", label="x")
        ax.plot(r.t, f[:, 1], "--", label="y")
        ax.set_title(f"internal force, {name} (object stiffness 1000 N/m)")
        ax.set_ylabel("N")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axs[-1].set_xlabel("t (s)")
    fig.suptitle("Fig. 4.13: internal force comparison")
    _save(fig, out, "fig4_13_internal_forces.png", written)
