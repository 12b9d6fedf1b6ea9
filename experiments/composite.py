"""Composite adaptation (Slotine & Li 1989) on Section 2.3.10's case study (issue 20 part 3).

The arm, trajectory, initial error, rate, lambda, K, bounds and the identification tolerance are
the case study's (:mod:`.case_study_runs`). Compared at each w in (pi, 2 pi), at the same lambda
and the same Gamma (the plain law's best Gamma by the case study's rule: shortest time to 1 deg,
then to identification, over its Gamma grid):

* plain: modified Slotine-Li (2.111)-(2.112);
* composite: :class:`regdyn.runtime.control.CompositeSlotineLi` (update driven by s and by the
  prediction error ``Y_f theta_hat - tau_f`` of the acceleration-free filtered regressor,
  least-squares gain with bounded-gain forgetting, G(0) = Gamma, bound ||Gamma||);
* composite with its prediction term off (R = 0): must equal plain.

Thresholds, fixed before the runs (this module's first commit, before any claim run):

1. composite identifies sooner: ``max over w of t_id(composite) - t_id(plain) < 0`` s (t_id:
   the time from which |m4_hat - 1 kg| <= 5 % to the end); controls: the plain law itself and
   the composite with the prediction off (both 0: rejected);
2. tracking no worse: ``max over w of RMS(q_tilde, composite) / RMS(q_tilde, plain) <= 1`` over
   t in [0.5, 2] s (after the initial 20 % transient); control: the plain law with its estimate
   frozen at the 0 kg guess (must be worse);
3. prediction off equals plain: ``max |m4_hat(off) - m4_hat(plain)|`` over both runs <= 1e-9 kg;
   control: the composite with the prediction on (must differ).

The composite's own choices (filter bandwidth LAM_F, weight R, forgetting BETA0) are not the
thesis's; R and BETA0 are picked by a stated rule on a tuning trajectory that no claim uses
(w = 1.5 pi, Gamma = 1): the grid point with the shortest time to identification there (ties:
smaller R, then smaller BETA0). The whole tuning grid is reported.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from regdyn.runtime import control as ctl

from . import case_study_runs as cs
from .claims import Check, judge
from .common import model_for, payload_mass_unknowns
from .results import Claim, Experiment

__all__ = ["controller", "experiment", "figures", "LAM_F", "R_GRID", "BETA0_GRID", "W_TUNE"]

#: the prediction filter's bandwidth (1/s): the tracking loop's own lambda, so the filtered
#: model sees the band the closed loop acts in
LAM_F = cs.LAM
R_GRID = (0.1, 1.0, 10.0, 100.0)  # (rad/s) / (N m)^2 per N m: weight of the prediction error
BETA0_GRID = (0.5, 2.0, 8.0)  # 1/s: bounded-gain forgetting rate
W_TUNE = 1.5 * np.pi  # the tuning trajectory's w (no claim uses it)
GAMMA_TUNE = 1.0
T_TRACK = 0.5  # s: tracking RMS from here to the end (after the initial transient)
EQUAL_KG = 1e-9


def controller(
    label: str, gamma: float, omega: float, R: float = 1.0, beta0: float = 1.0
) -> ctl.Controller:
    """``plain``, ``frozen`` (plain, Gamma ~ 0 at the 0 kg guess), ``true_frozen`` (plain's K,
    estimate frozen at the true load), ``composite`` or ``composite_off`` on puma4."""
    if label == "plain":
        return cs.controller("slotine_li", gamma, omega=omega)
    if label == "frozen":
        return cs.controller("slotine_li", cs.FROZEN, omega=omega)
    model = model_for(cs.ROBOT)
    unk = payload_mass_unknowns(model, 0.0)
    K = cs.LAM * np.diag(model.H(cs.trajectory(omega)(0.0)[0], unk.theta(unk.p0)))
    if label == "true_frozen":  # the plain law's K, the estimate frozen at the TRUE load
        true = payload_mass_unknowns(model, cs.M4_TRUE - cs.M4_LINK)
        return ctl.ModifiedSlotineLi(
            model,
            cs.LAM,
            K,
            cs.FROZEN,
            dt=1.0 / cs.RATE,
            unknown=true,
            bounds=(0.0, np.inf),
            fused=True,
        )
    return ctl.CompositeSlotineLi(
        model, cs.LAM, K, gamma, LAM_F, R=R, beta0=beta0, prediction=label == "composite",
        dt=1.0 / cs.RATE, unknown=unk, bounds=(0.0, np.inf), fused=True,
    )  # fmt: skip


def _tracking_rms(r) -> float:
    keep = r.t >= T_TRACK
    return float(np.sqrt(np.mean(r.q_tilde[keep] ** 2)))


def _best_gamma(om: float) -> tuple[float, dict[float, dict], dict[float, Any]]:
    """The plain law's Gamma by the case study's rule, its metrics and its runs per Gamma (the
    best one's is the experiment's plain run: the same controller, not run again)."""
    rs = {g: cs.run(controller("plain", g, om), cs.trajectory(om)) for g in cs.GAMMA_SWEEP}
    by = {g: cs.metrics(r) for g, r in rs.items()}
    return min(by, key=lambda g: (by[g]["t_settle"], by[g]["t_identify"])), by, rs


def _tune() -> tuple[float, float, dict[tuple[float, float], float]]:
    grid = {}
    for R in R_GRID:
        for b in BETA0_GRID:
            c = controller("composite", GAMMA_TUNE, W_TUNE, R, b)
            grid[(R, b)] = cs.metrics(cs.run(c, cs.trajectory(W_TUNE)))["t_identify"]
    R, b = min(grid, key=lambda k: (grid[k], k[0], k[1]))
    return R, b, grid


def experiment() -> Experiment:
    ex = Experiment(name="composite", section="2.3.10 + Slotine & Li 1989 (issue 20)")
    R, b, grid = _tune()
    runs: dict[float, dict] = {}
    for om in cs.OMEGAS:
        g, _, plain = _best_gamma(om)
        traj = cs.trajectory(om)
        runs[om] = {"gamma": g}
        for label in ("plain", "composite", "composite_off", "frozen", "true_frozen"):
            r = plain[g] if label == "plain" else cs.run(controller(label, g, om, R, b), traj)
            runs[om][label] = r
            ex.runs[f"{label} w={om:.4g}"] = r
    ex.extra["runs"] = runs
    ex.extra["tuning"] = grid

    def tid(om: float, label: str) -> float:
        return cs.metrics(runs[om][label])["t_identify"]

    def dt_id(label: str) -> float:
        return max(tid(om, label) - tid(om, "plain") for om in cs.OMEGAS)

    def ratio(label: str) -> float:
        return max(
            _tracking_rms(runs[om][label]) / _tracking_rms(runs[om]["plain"]) for om in cs.OMEGAS
        )

    def m4_gap(label: str) -> float:
        return max(
            float(np.abs(runs[om][label].p_hat[:, 0] - runs[om]["plain"].p_hat[:, 0]).max())
            for om in cs.OMEGAS
        )

    names = {cs.PI: "w = pi", 2 * cs.PI: "w = 2 pi"}

    def per_w(fn) -> str:
        return "; ".join(f"{names[om]}: {fn(om)}" for om in cs.OMEGAS)

    def fmt_t(t: float) -> str:
        return "not in 2 s" if not np.isfinite(t) else f"{t:.3f} s"

    ex.claims.append(
        judge(
            "composite adaptation identifies the load mass (5 %) sooner than plain modified "
            "Slotine-Li at the same lambda and Gamma",
            Check("t_id(composite) - t_id(plain) (s), worse of the two w", "<", 0.0),
            dt_id("composite"),
            {"plain law": dt_id("plain"), "composite, prediction off": dt_id("composite_off")},
            interpretation="t_id: from then on |m4_hat - 1 kg| <= 5 %; Gamma: plain's best",
            measured=per_w(
                lambda om: (
                    f"composite {fmt_t(tid(om, 'composite'))} vs plain "
                    f"{fmt_t(tid(om, 'plain'))} (Gamma {runs[om]['gamma']:g})"
                )
            )
            + f"; R = {R:g}, beta0 = {b:g} /s, lam_f = {LAM_F:g} /s (tuned at w = 1.5 pi)",
        )
    )
    ex.claims.append(
        judge(
            "composite adaptation tracks no worse",
            Check(f"RMS q_tilde for t >= {T_TRACK:g} s, composite / plain, worse w", "<=", 1.0),
            ratio("composite"),
            {"plain, estimate frozen at the 0 kg guess": ratio("frozen")},
            measured=per_w(
                lambda om: (
                    f"RMS {_tracking_rms(runs[om]['composite']):.3g} vs "
                    f"{_tracking_rms(runs[om]['plain']):.3g} rad, time to 1 deg "
                    f"{fmt_t(cs.metrics(runs[om]['composite'])['t_settle'])} vs "
                    f"{fmt_t(cs.metrics(runs[om]['plain'])['t_settle'])}"
                )
            ),
        )
    )
    ex.claims.append(
        judge(
            "control: the composite law with its prediction term off equals the plain law",
            Check("max |m4_hat(off) - m4_hat(plain)| (kg), both w", "<=", EQUAL_KG),
            m4_gap("composite_off"),
            {"composite, prediction on": m4_gap("composite")},
        )
    )
    ex.claims.append(
        Claim(
            "(context: the plain law's K with the estimate frozen at the TRUE load; not a claim)",
            per_w(
                lambda om: (
                    f"RMS {_tracking_rms(runs[om]['true_frozen']):.3g} rad, time to 1 deg "
                    f"{fmt_t(cs.metrics(runs[om]['true_frozen'])['t_settle'])}"
                )
            ),
            None,
        )
    )
    ex.claims.append(
        Claim(
            "(tuning grid at w = 1.5 pi, Gamma = 1: t_id per (R, beta0); not a claim)",
            ", ".join(f"({k[0]:g}, {k[1]:g}): {fmt_t(v)}" for k, v in grid.items()),
            None,
        )
    )
    ex.notes = [
        "Row 2 fails because the composite law identifies the mass within milliseconds and "
        "then behaves like the law that knows it: the context row (the same K, the estimate "
        "frozen at the true load) tracks like the composite. The plain law tracks better than "
        "knowing the true mass with this K: its adapting estimate (clipped at 0 kg, then "
        "overshooting, Fig.) acts as extra feedback on s during the transient: a faster "
        "identification does not buy tracking here.",
        "R and beta0 were tuned on w = 1.5 pi for identification time only (the rule above); "
        "the tracking check was not part of the rule.",
    ]
    ex.chosen = {
        "plant, trajectory, lambda, K, rate, bounds": "the case study's (2.3.10)",
        "Gamma": "the plain law's best on the case study's grid, per w (both laws use it)",
        "lam_f": f"{LAM_F:g} 1/s (the loop's lambda)",
        "R, beta0": f"{R:g}, {b:g} 1/s: shortest t_id on the tuning run (w = 1.5 pi, Gamma = 1) "
        f"over R in {list(R_GRID)}, beta0 in {list(BETA0_GRID)}",
        "gain bound k0": "||Gamma|| (G never exceeds the plain law's gain)",
    }
    return ex


def figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    """Composite vs plain identification: m4_hat(t) at both w."""
    import matplotlib.pyplot as plt

    runs = ex.extra["runs"]
    fig, axs = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, om in zip(axs, cs.OMEGAS):
        for label, style in (("plain", "-"), ("composite", "-"), ("composite_off", ":")):
            r = runs[om][label]
            ax.plot(r.t, cs.M4_LINK + r.p_hat[:, 0], style, label=label.replace("_", ", "))
        ax.axhspan(cs.M4_TRUE * 0.95, cs.M4_TRUE * 1.05, color="g", alpha=0.15, label="5 %")
        ax.set_title(f"w = {om / np.pi:g} pi, Gamma = {runs[om]['gamma']:g}")
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
    axs[0].set_ylabel("m4_hat (kg)")
    axs[0].legend(fontsize=8)
    fig.suptitle("Load mass estimate: composite vs plain modified Slotine-Li (puma4, 2.3.10)")
    p = out / "fig_composite_identification.png"
    fig.savefig(p, dpi=110, bbox_inches="tight")
    plt.close(fig)
    written.append(p)
