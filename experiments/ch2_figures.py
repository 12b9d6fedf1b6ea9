"""Figures of chapter 2 (called by ``python -m experiments.figures``): the case study
(Figs. 2.3-2.8) and its sensitivity heat maps, and the PUMA payload, dynamics and sampling
figures."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from . import case_study, puma
from .common import label_axes
from .common import save_figure as _save
from .results import Experiment

__all__ = [
    "case_study_figures",
    "sensitivity_figures",
    "payload_figures",
    "dynamics_figures",
    "sampling_figures",
    "heatmap",
]

DEG = 180.0 / np.pi
STYLES = ("-", "--", "-.", ":")


def _width(k: int) -> float:
    """Line width of the k-th compared curve: the first widest, each later one drawn on top."""
    return max(0.7, 2.6 - 0.6 * k)


# ---------------------------------------------------------------------------------------------
# case study (Figs. 2.3-2.8)


def case_study_figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    """Figs. 2.3-2.5 (modified Slotine-Li) and 2.6-2.8 (Craig)."""
    tol = np.deg2rad(case_study.TOL_DEG)
    for label, first, title in (
        ("slotine_li", 3, "modified Slotine-Li"),
        ("craig", 6, "Craig's adaptive algorithm"),
    ):
        r = ex.runs[label]
        slug = "slotine_li" if label == "slotine_li" else "craig"
        fig, axs = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
        for j, ax in enumerate(axs.flat):
            ax.plot(r.t, r.q[:, j], "-", label="actual")
            ax.plot(r.t, r.q_des[:, j], "--", label="desired")
            ax.set_title(f"joint {j + 1}")
            ax.set_ylabel("q (rad)")
            ax.grid(alpha=0.3)
        axs[0, 0].legend()
        for ax in axs[1]:
            ax.set_xlabel("t (s)")
        g = ex.extra["best_gamma"][case_study.OMEGA][label]
        fig.suptitle(f"Fig. 2.{first}: joint trajectory tracking, {title} (puma4, Gamma = {g:g})")
        _save(fig, out, f"fig2_{first}_{slug}_tracking.png", written)

        ts = case_study.metrics(r)["t_settle"]
        fig, axs = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
        for j, ax in enumerate(axs.flat):
            ax.plot(r.t, r.q_tilde[:, j], "-")
            ax.axhspan(-tol, tol, color="g", alpha=0.15, label="1 deg tolerance")
            if np.isfinite(ts):
                ax.axvline(ts, color="k", lw=0.8, ls=":", label=f"within tolerance: {ts:.3f} s")
            ax.set_title(f"joint {j + 1}")
            ax.set_ylabel("q - q_des (rad)")
            ax.grid(alpha=0.3)
        axs[0, 0].legend(fontsize=8)
        for ax in axs[1]:
            ax.set_xlabel("t (s)")
        fig.suptitle(f"Fig. 2.{first + 1}: joint tracking errors, {title} (puma4, Gamma = {g:g})")
        _save(fig, out, f"fig2_{first + 1}_{slug}_errors.png", written)

        fig, ax = plt.subplots(figsize=(7, 4))
        m4 = case_study.M4_LINK + r.p_hat[:, 0]
        ax.plot(r.t, m4, "-", label="estimated m4")
        ax.axhline(case_study.M4_TRUE, color="k", ls="--", label="true m4 = 1 kg")
        ax.axhspan(0.95, 1.05, color="g", alpha=0.15, label="5 %")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("m4 (kg)")
        ax.grid(alpha=0.3)
        ax.legend()
        ax.set_title(
            f"Fig. 2.{first + 2}: estimation of the unknown load mass, {title}, Gamma = {g:g}",
            fontsize=10,
        )
        _save(fig, out, f"fig2_{first + 2}_{slug}_mass.png", written)


def heatmap(ax, xs, ys, z, title: str, xlabel: str, ylabel: str, vmax: float, fmt="{:.2f}"):
    """One heat map of a sweep (:func:`experiments.sweep.table`); inf/NaN cells grey, labelled."""
    shown = np.where(np.isfinite(z), z, np.nan)
    im = ax.imshow(shown, origin="lower", cmap="viridis", vmin=0, vmax=vmax, aspect="auto")
    ax.set_facecolor("0.75")
    for i in range(len(ys)):
        for j in range(len(xs)):
            v = z[i, j]
            ax.text(
                j,
                i,
                fmt.format(v) if np.isfinite(v) else "never",
                ha="center",
                va="center",
                fontsize=7,
                color="w" if np.isfinite(v) and v < 0.6 * vmax else "k",
            )
    ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
    ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    return im


def sensitivity_figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    """Heat maps of the 2.3.10 sweep: time to 1 deg over lam x Gamma, SL and Craig, per w."""
    from .sweep import table

    rows = [r for r in ex.extra["rows"] if r["gamma"] != case_study.FROZEN]
    for om, slug in ((np.pi, "w_pi"), (2 * np.pi, "w_2pi")):
        fig, axs = plt.subplots(1, 2, figsize=(11, 4.2))
        for ax, (label, title) in zip(
            axs, (("slotine_li", "modified Slotine-Li"), ("craig", "Craig"))
        ):
            xs, ys, z = table(rows, "gamma", "lam", "t_settle", controller=label, omega=om)
            im = heatmap(
                ax,
                xs,
                ys,
                z,
                f"{title}: time to 1 deg (s)",
                "Gamma",
                "lambda (1/s)",
                vmax=case_study.T_FINAL,
            )
        fig.colorbar(im, ax=axs, shrink=0.8)
        fig.suptitle(
            f"Sec. 2.3.10 sensitivity sweep, w = {'pi' if om == np.pi else '2 pi'} "
            "(grey 'never': not within 1 deg in 2 s, or diverged)",
            fontsize=10,
        )
        path = out / f"fig2_sens_{slug}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)


# ---------------------------------------------------------------------------------------------
# PUMA (Figs. 2.9-2.20)


def _error_panels(
    runs: dict, joints: list[int], title: str, out: Path, name: str, written, marker_last=False
):
    """One column per joint: the whole run (top) and t >= 2 s zoomed (bottom)."""
    width = max(9.0, 5.5 * len(joints))
    fig, axs = plt.subplots(2, len(joints), figsize=(width, 6.5), squeeze=False)
    for c, j in enumerate(joints):
        for k, (label, r) in enumerate(runs.items()):
            e = puma.err_deg(r)[:, j]
            z = r.t >= 2.0
            last = marker_last and k == len(runs) - 1
            # later curves thinner and on top, so none hides an earlier one (issue 7)
            kw: dict = dict(ls=STYLES[k % 4], lw=_width(k), zorder=2 + k, alpha=0.9)
            if last:
                kw.update(ls="-", marker="+", markevery=250, ms=7)
            axs[0, c].plot(r.t, e, label=label, **kw)
            axs[1, c].plot(r.t[z], e[z], label=label, **kw)
        axs[0, c].set_title(f"joint {j + 1}")
        axs[1, c].set_title(f"joint {j + 1}, t >= 2 s")
        for ax in axs[:, c]:
            ax.set_ylabel("error (deg)")
            ax.set_xlabel("t (s)")
            ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    fig.suptitle("\n".join(textwrap.wrap(title, 95)))
    _save(fig, out, name, written)


def _voltage(runs: dict, title: str, out: Path, name: str, written) -> None:
    fig, ax = plt.subplots(figsize=(8, 4))
    for k, (label, r) in enumerate(runs.items()):
        v = puma.voltage_norm(r)
        ax.plot(r.t, v, ls=STYLES[k % 4], lw=_width(k), zorder=2 + k, alpha=0.85, label=label)
    label_axes(ax, "t (s)", "|v| (V), v = 10 V tau / tau_max")
    ax.set_title(title)
    _save(fig, out, name, written)


def _estimate(runs: dict, truth: list[float], title: str, out: Path, name: str, written, ylim=None):
    fig, ax = plt.subplots(figsize=(8, 4))
    for k, (label, r) in enumerate(runs.items()):
        ax.plot(r.t, r.p_hat[:, 0], ls=STYLES[k % 4], label=label)
    for m in sorted(set(truth)):
        ax.axhline(m, color="k", lw=0.6, ls=":")
    if ylim is not None:
        ax.set_ylim(*ylim)
    label_axes(ax, "t (s)", "payload estimate (kg)")
    ax.set_title(title)
    _save(fig, out, name, written)


def payload_figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    """Figs. 2.9-2.12."""
    three = {k: v for k, v in ex.runs.items() if not k.startswith("online")}
    _error_panels(
        three,
        [0, 1],
        "Fig. 2.9: tracking errors of joints 1 and 2, payload 6 / 6.42 / 6.93 kg, 200 Hz",
        out,
        "fig2_9_payload_errors_joints12.png",
        written,
    )
    _error_panels(
        three,
        [2],
        "Fig. 2.10: tracking error of joint 3, payload 6 / 6.42 / 6.93 kg, 200 Hz",
        out,
        "fig2_10_payload_errors_joint3.png",
        written,
    )
    _voltage(
        three,
        "Fig. 2.11: norm of the control voltage, three payloads",
        out,
        "fig2_11_payload_voltage_norm.png",
        written,
    )
    fig, axs = plt.subplots(2, 1, figsize=(8, 7))
    for k, (label, r) in enumerate(three.items()):
        axs[0].plot(r.t, r.p_hat[:, 0], ls=STYLES[k % 4], label=f"payload {label}")
    for m in (6.0, 6.42, 6.93):
        axs[0].axhline(m, color="k", lw=0.6, ls=":")
    peak = max(float(r.p_hat[:, 0].max()) for r in three.values())
    axs[0].set_ylim(4, 12)
    axs[0].set_title(
        f"three runs, estimate started at 6 kg (dotted: true values; axis clipped, the start "
        f"transient peaks at {peak:.0f} kg)",
        fontsize=9,
    )
    online = ex.runs["online 6 -> 6.42 -> 6.93 kg"]
    axs[1].plot(online.t, online.p_hat[:, 0], label="estimate")
    axs[1].plot(online.t, online.payload_mass, "k--", label="true payload")
    axs[1].set_ylim(4, 12)
    axs[1].set_title("one run, payload changed at t = 20 s and 40 s (not a thesis run)")
    for ax in axs:
        label_axes(ax, "t (s)", "payload (kg)")
    fig.suptitle("Fig. 2.12: estimation of the payload weight")
    _save(fig, out, "fig2_12_payload_estimate.png", written)


def dynamics_figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    """Figs. 2.13-2.16."""
    r = ex.runs["adaptive, m0 = 10 kg"]
    fig, axs = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    for j in range(3):
        axs[j, 0].plot(r.t, r.q[:, j] * DEG, "-", label="actual")
        axs[j, 0].plot(r.t, r.q_des[:, j] * DEG, "--", label="desired")
        axs[j, 0].set_ylabel(f"joint {j + 1} (deg)")
        axs[j, 1].plot(r.t, puma.err_deg(r)[:, j])
        axs[j, 1].set_ylabel(f"error {j + 1} (deg)")
        for ax in axs[j]:
            ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    for ax in axs[2]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Fig. 2.13: tracking and tracking errors, payload 6 kg, adaptive started at 10 kg")
    _save(fig, out, "fig2_13_wrong_guess_tracking.png", written)
    for j in range(3):
        _error_panels(
            ex.runs,
            [j],
            f"Fig. 2.{14 + j}: joint {j + 1} error: PD (solid), CT 6 kg (dashed), "
            "CT 10 kg (dash-dot), adaptive (+)",
            out,
            f"fig2_{14 + j}_compare_joint{j + 1}.png",
            written,
            marker_last=True,
        )


def sampling_figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    """Figs. 2.17-2.20."""
    _error_panels(
        ex.runs,
        [0, 1],
        "Fig. 2.17: joints 1, 2 errors at 200 (solid), 133 (dashed), 100 Hz (dash-dot); "
        "40 Hz, lower gain (dotted)",
        out,
        "fig2_17_rate_errors_joints12.png",
        written,
    )
    _error_panels(
        ex.runs,
        [2],
        "Fig. 2.18: joint 3 error at 200 / 133 / 100 Hz; 40 Hz, lower gain",
        out,
        "fig2_18_rate_errors_joint3.png",
        written,
    )
    _voltage(
        ex.runs,
        "Fig. 2.19: norm of the control voltage at 200 / 133 / 100 Hz; 40 Hz, lower gain",
        out,
        "fig2_19_rate_voltage_norm.png",
        written,
    )
    _estimate(
        ex.runs,
        [6.0],
        "Fig. 2.20: payload estimate at 200 / 133 / 100 Hz; 40 Hz, lower gain (true 6 kg)",
        out,
        "fig2_20_rate_estimate.png",
        written,
    )
