"""``python -m experiments.figures``: run the experiments, write the figures and the table.

Writes ``figures/fig<c>_<k>_<what>.png`` (the thesis figure number in the file name and title),
prints the thesis-claim vs measured table, and writes ``experiments/README_section.md`` with the
table and the chosen values: the same numbers on every run (no timings; those are `make
bench`'s, in bench/results.json).

Options: ``--only case_study,payload,...,load_sharing`` (the keys of ``RUNNERS``) runs a subset;
``--out DIR`` writes the PNGs elsewhere.
"""

from __future__ import annotations

import argparse
import os
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import (  # noqa: E402
    case_study,
    ch4_fidelity,
    coordination,
    impedance,
    load_sharing,
    pr2_dual,
    puma,
    puma_contact,
)
from .claims import verdict  # noqa: E402
from .common import FIGURES, ROOT  # noqa: E402
from .common import save_figure as _save  # noqa: E402
from .impedance_figures import (  # noqa: E402
    coordination_figures,
    impedance_figures,
    load_sharing_figures,
    puma_contact_figures,
)
from .results import Experiment  # noqa: E402

README_SECTION = ROOT / "experiments" / "README_section.md"
README = ROOT / "README.md"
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
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|v| (V), v = 10 V tau / tau_max")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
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
    ax.set_xlabel("t (s)")
    ax.set_ylabel("payload estimate (kg)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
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
        ax.set_xlabel("t (s)")
        ax.set_ylabel("payload (kg)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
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


# ---------------------------------------------------------------------------------------------
# table and README section


def _mark(h: bool | None, thesis: str = "", discriminates: bool = True) -> str:
    return verdict(h, discriminates, thesis)


def _control_cell(c) -> str:
    """The control column: the judged controls, else where an older row names its control."""
    if c.control:
        return c.control
    if c.holds is None:
        return "-"
    return "in 'measured' (not yet a judged check)" if "control" in c.measured else "none yet"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def table_markdown(exps: list[Experiment]) -> str:
    lines = []
    prev: dict[str, str] = {}
    for ex in exps:
        lines.append(f"### Section {ex.section}\n")
        lines.append(
            "| thesis claim | check (fixed before the run) | measured | control (must be "
            "rejected) | verdict |"
        )
        lines.append("|---|---|---|---|---|")
        for c in ex.claims:
            lines.append(
                f"| {_cell(c.thesis)} | {_cell(c.check or '-')} | {_cell(c.measured)} | "
                f"{_cell(_control_cell(c))} | "
                f"{_mark(c.holds, c.thesis, c.discriminates)} |"
            )
        lines.append("")
        shared = [k for k, v in ex.chosen.items() if prev.get(k) == v]
        own = {k: v for k, v in ex.chosen.items() if k not in shared}
        lines.append(
            "Chosen where the thesis is silent"
            + (f" (and as above: {', '.join(shared)})" if shared else "")
            + ":\n"
        )
        for k, v in own.items():
            lines.append(f"- {k}: {v}")
        lines.append("")
        if ex.notes:
            lines.append("Notes:\n")
            lines += [f"- {n}" for n in ex.notes]
            lines.append("")
        prev = ex.chosen
    return "\n".join(lines)


def print_table(exps: list[Experiment]) -> None:
    for ex in exps:
        print(f"\n== Section {ex.section}")
        for c in ex.claims:
            print(f"  [{_mark(c.holds, c.thesis, c.discriminates):>5}] thesis: {c.thesis}")
            if c.check:
                print(f"        check: {c.check}")
            print(f"        measured: {c.measured}")
            if c.control:
                print(f"        control: {c.control}")
        for n in ex.notes:
            print(f"  note: {n}")


RUNNERS: dict[str, tuple[Callable[[], Experiment], Callable]] = {
    "case_study": (
        case_study.experiment,
        lambda ex, out, w: (case_study_figures(ex, out, w), sensitivity_figures(ex, out, w)),
    ),
    "payload": (puma.payload_experiment, payload_figures),
    "dynamics": (puma.dynamics_experiment, dynamics_figures),
    "sampling": (puma.sampling_experiment, sampling_figures),
    "impedance": (impedance.experiment, impedance_figures),
    "puma_contact": (puma_contact.experiment, puma_contact_figures),
    "load_sharing": (load_sharing.experiment, load_sharing_figures),
    "coordination": (coordination.experiment, coordination_figures),
    "ch4_sensitivity": (ch4_fidelity.experiment, ch4_fidelity.figures),
    "pr2_dual": (pr2_dual.experiment, pr2_dual.figures),
}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=",".join(RUNNERS), help="comma-separated experiments")
    ap.add_argument("--out", default=str(FIGURES), help="folder for the PNGs")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    exps: list[Experiment] = []
    written: list[Path] = []
    for name in args.only.split(","):
        run, draw = RUNNERS[name]
        t0 = time.perf_counter()
        ex = run()
        draw(ex, out, written)
        exps.append(ex)
        print(f"{name}: {time.perf_counter() - t0:.1f} s")
    print_table(exps)
    text = [
        "## Reproduced experiments (thesis chapters 2, 3 and 4)\n",
        "Generated by `make figures` (`python -m experiments.figures`); the figures are in "
        "`figures/`, named after the thesis figure. Plant: Pinocchio forward dynamics of the spec "
        "with the true parameters (`runtime/sim/`); controllers: `runtime/control/` "
        "on the model of `experiments.common.model_for`.\n",
        "Each judged row is a check that can fail (`experiments/claims.py`): a metric and a "
        "threshold written in the experiment's code before the run, the subject's value, and "
        "one or more control runs (the same law with its estimate frozen at the wrong guess, "
        "PD, computed torque with the wrong or the true parameters, another rate) that the "
        "same check must reject. Verdicts: **yes** (subject passes, every control rejected), "
        "**no** (subject fails), **does not discriminate** (subject passes but so does a "
        "control: the check cannot tell them apart). Rows in parentheses are not thesis "
        "claims (reported, not judged). Runs go through "
        "`experiments/sweep.py` (a local `dask.distributed` cluster; `REGDYN_SCHEDULER=tcp://"
        "host:8786` for a remote one, `serial` for this process); every run's inputs, seed, "
        "metrics and versions are written to `build/sweeps/*.parquet`. Rows marked "
        "*(realistic plant)* run on `runtime/sim/realistic.py` with the values listed under "
        "2.4.1.\n",
        table_markdown(exps),
    ]
    # measured timings are `make bench`'s (bench/results.json), not this tracked file's
    text.append("Figures: " + ", ".join(f"`{p.name}`" for p in written) + "\n")
    if args.only == ",".join(RUNNERS):
        # the docs page "Reproduced experiments" is generated from this file (docs/hooks.py);
        # the README no longer carries the section (issue 21)
        README_SECTION.write_text("\n".join(text))
        print(f"\nwrote {len(written)} figures to {out} and {README_SECTION}")


def splice_readme(section: str) -> None:
    """Replace README.md's "## Reproduced experiments" section (up to the next "## " heading)
    with `section`, so the README's verdicts are the ones just measured."""
    lines = README.read_text().splitlines(keepends=True)
    start = next(i for i, ln in enumerate(lines) if ln.startswith("## Reproduced experiments"))
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    body = section.rstrip("\n").splitlines(keepends=True)
    body[0] = "## Reproduced experiments (thesis chapters 2, 3 and 4, `make figures`)\n"
    README.write_text("".join(lines[:start] + body + ["\n\n"] + lines[end:]))


if __name__ == "__main__":
    main()
