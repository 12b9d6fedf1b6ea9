"""Section 2.3.10 case study: the 4-DOF arm (robots/puma4.yaml), modified Slotine-Li vs Craig.

From the thesis: the first four PUMA links as point masses (m1 = m2 = m3 = 2 kg, m4 = 0.5 kg)
carrying a 0.5 kg point load at the wrist centre, so that the arm behaves as if m4 = 1 kg; the
user guesses m4 = 0.5 kg (load mass 0, the only unknown); 20 % initial joint error; trajectory
``q = c + a [sin(w t), cos(w t / 2), sin(w t / 3), cos(w t / 4)]`` with the printed c, a for
0 <= t <= 2 s. Claims: the tracking error reaches an acceptable tolerance in < 0.3 s (modified
Slotine-Li) and about 0.35 s (Craig); both identify the mass, Slotine-Li quicker; lambda and
Gamma of Slotine-Li are less sensitive than Craig's.

The choices (gains, rate, tolerance, the unprinted w), the laws and the sweep task are in
:mod:`.case_study_runs` (re-exported here); this module runs the sweep and judges the claims.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import sweep as sw
from .case_study_runs import (
    COMPARED,
    FLOOR_FACTOR,
    FROZEN,
    GAMMA_SWEEP,
    ID_TOL,
    LABELS,
    LAM,
    LAM_SWEEP,
    M4_LINK,
    M4_TRUE,
    OMEGA,
    OMEGAS,
    PI,
    RATE,
    ROBOT,
    SWEEPS,
    T_FINAL,
    TOL_DEG,
    TRAJECTORY,
    A,
    C,
    controller,
    controllers,
    metrics,
    run,
    sweep_grid,
    sweep_task,
    trajectory,
)
from .claims import Check, judge
from .results import Claim, Experiment

__all__ = [
    "ROBOT",
    "PI",
    "C",
    "A",
    "OMEGAS",
    "OMEGA",
    "T_FINAL",
    "RATE",
    "LAM",
    "GAMMA_SWEEP",
    "TOL_DEG",
    "ID_TOL",
    "M4_LINK",
    "M4_TRUE",
    "COMPARED",
    "SWEEPS",
    "trajectory",
    "TRAJECTORY",
    "FROZEN",
    "LAM_SWEEP",
    "FLOOR_FACTOR",
    "LABELS",
    "controller",
    "controllers",
    "sweep_task",
    "run",
    "metrics",
    "sweep_grid",
    "experiment",
]


def _fmt_t(t: float) -> str:
    return "not in 2 s" if not np.isfinite(t) else f"{t:.3f} s"


def _best(by_gamma: dict[float, dict[str, float]]) -> float:
    """Gamma with the shortest time to tolerance, then to identification (the selection rule)."""
    return min(by_gamma, key=lambda g: (by_gamma[g]["t_settle"], by_gamma[g]["t_identify"]))


def experiment(scheduler: str | None = None, parquet: Path | None = SWEEPS) -> Experiment:
    """Run the case study's sweep (:func:`sweep_grid`, on `scheduler`, rows written to
    `parquet`) and judge the claims."""
    ex = Experiment(name="case_study", section="2.3.10 (Figs. 2.3-2.8)")
    if parquet is not None:
        parquet.parent.mkdir(parents=True, exist_ok=True)  # run_sweep refuses a missing folder
        if parquet == SWEEPS:  # make figures' own build/ file: a stale journal is recomputed here
            sw.journal_path(parquet).unlink(missing_ok=True)
    rows = sw.run_sweep(sweep_task, sweep_grid(), scheduler=scheduler, label="2.3.10", path=parquet)
    bad = sw.failures(rows)
    if bad:
        raise RuntimeError(f"case study: {len(bad)} runs failed, first: {bad[0]['traceback']}")
    ex.extra["rows"] = rows

    def pick(label: str, om: float, lam: float = LAM, frozen: bool = False) -> dict[float, dict]:
        return {
            r["gamma"]: r
            for r in rows
            if r["controller"] == label
            and r["omega"] == om
            and r["lam"] == lam
            and (r["gamma"] == FROZEN) == frozen
        }

    def floor(om: float, lam: float = LAM) -> float:
        return next(
            r["t_settle"]
            for r in rows
            if r["controller"] == "ct" and r["omega"] == om and r["lam"] == lam
        )

    def frozen(label: str, om: float, lam: float = LAM) -> dict:
        return pick(label, om, lam, frozen=True)[FROZEN]

    sweep = {om: {k: pick(k, om) for k in ("slotine_li", "craig", "quasi_ct")} for om in OMEGAS}
    best = {om: {k: _best(sweep[om][k]) for k in sweep[om]} for om in OMEGAS}
    ex.extra["sweep"] = sweep
    ex.extra["best_gamma"] = best
    for label in COMPARED:  # figures: primary w, each controller at its best Gamma
        ex.runs[label] = run(controller(label, best[OMEGA][label]), TRAJECTORY)

    def at_best(om: float, label: str) -> dict:
        return sweep[om][label][best[om][label]]

    names = {PI: "w = pi", 2 * PI: "w = 2 pi"}

    def per_w(fn) -> str:
        return "; ".join(f"{names[om]}: {fn(om)}" for om in OMEGAS)

    worst = max  # a claim about both w holds if it holds at the worse one
    # --- row 1: < 0.3 s. Subject: SL at lam = 20, its best Gamma (rule above), worse w.
    # Controls: the same law with the estimate frozen at the 0 kg guess, and computed torque
    # with the TRUE load at the same lam (the floor: if it passes, 0.3 s measures lam).
    t_sl = worst(at_best(om, "slotine_li")["t_settle"] for om in OMEGAS)
    ex.claims.append(
        judge(
            "modified Slotine-Li: tracking error within tolerance in < 0.3 s",
            Check("t to 1 deg on all joints (s), worse of the two w", "<", 0.3),
            t_sl,
            {
                "SL, estimate frozen at the guess": worst(
                    frozen("slotine_li", om)["t_settle"] for om in OMEGAS
                ),
                "CT, true load (floor at lam = 20)": worst(floor(om) for om in OMEGAS),
            },
            interpretation=f"lam = {LAM:g}, Gamma by the rule 'shortest t, then t_identify'",
            measured=per_w(
                lambda om: (
                    f"{_fmt_t(at_best(om, 'slotine_li')['t_settle'])} "
                    f"(Gamma = {best[om]['slotine_li']:g})"
                )
            )
            + "; floor (CT, true load) at lam = "
            + ", ".join(f"{lam:g}: {_fmt_t(floor(OMEGA, lam))}" for lam in LAM_SWEEP),
        )
    )
    # --- row 2: Craig "about 0.35 s", read as |t - 0.35| <= 0.1 s at the worse w.
    ex.claims.append(
        judge(
            "Craig: about 0.35 s",
            Check("|t to 1 deg - 0.35 s| (s), worse w", "<=", 0.1),
            worst(abs(at_best(om, "craig")["t_settle"] - 0.35) for om in OMEGAS),
            {
                "Craig, estimate frozen at the guess": worst(
                    abs(frozen("craig", om)["t_settle"] - 0.35) for om in OMEGAS
                ),
                "CT, true load (floor)": worst(abs(floor(om) - 0.35) for om in OMEGAS),
            },
            interpretation="'about' = within 0.1 s",
            measured=per_w(
                lambda om: (
                    f"{_fmt_t(at_best(om, 'craig')['t_settle'])} (Gamma = {best[om]['craig']:g})"
                )
            ),
        )
    )
    # --- row 3: both identify: |m4_hat(2 s) - 1 kg| < 5 % at each law's chosen Gamma.
    ex.claims.append(
        judge(
            "both identify the load mass (true m4 = 1 kg)",
            Check("|m4_hat(2 s) - 1 kg| (kg), worse law and w", "<", ID_TOL),
            worst(abs(at_best(om, k)["m4_final"] - M4_TRUE) for om in OMEGAS for k in COMPARED),
            interpretation="at each law's Gamma chosen by the rule of row 1",
            controls={
                "estimates frozen at the guess": worst(
                    abs(frozen(k, om)["m4_final"] - M4_TRUE) for om in OMEGAS for k in COMPARED
                )
            },
            measured=per_w(
                lambda om: ", ".join(f"{k} {at_best(om, k)['m4_final']:.3f} kg" for k in COMPARED)
            ),
        )
    )

    # --- row 4: SL quicker: fastest t_identify over the Gamma grid (lam = 20), Craig minus SL.
    def fastest_id(om: float, label: str) -> float:
        return min(m["t_identify"] for m in sweep[om][label].values())

    ex.claims.append(
        judge(
            "Slotine-Li identifies the mass quicker",
            Check("t_id(Craig) - t_id(SL) (s), fastest over the Gamma grid, worse w", ">", 0.0),
            min(fastest_id(om, "craig") - fastest_id(om, "slotine_li") for om in OMEGAS),
            {
                "SL frozen in place of SL": min(
                    fastest_id(om, "craig") - frozen("slotine_li", om)["t_identify"]
                    for om in OMEGAS
                )
            },
            measured=per_w(
                lambda om: (
                    f"SL {_fmt_t(fastest_id(om, 'slotine_li'))} vs Craig "
                    f"{_fmt_t(fastest_id(om, 'craig'))}"
                )
            ),
        )
    )

    # --- row 5: sensitivity over lam x Gamma (both w): share of grid points within
    # FLOOR_FACTOR x the true-parameter time at the same lam and w; SL's share minus Craig's.
    def share(label: str, frz: bool = False) -> float:
        ok = [
            r["t_settle"] <= FLOOR_FACTOR * floor(r["omega"], r["lam"])
            for r in rows
            if r["controller"] == label and (r["gamma"] == FROZEN) == frz
        ]
        return float(np.mean(ok))

    sens = share("slotine_li") - share("craig")
    ex.extra["share"] = {k: share(k) for k in COMPARED}
    n_pts = len(LAM_SWEEP) * len(GAMMA_SWEEP) * len(OMEGAS)
    ex.claims.append(
        judge(
            "lambda, Gamma of Slotine-Li less sensitive than Craig's",
            Check(
                f"share(SL) - share(Craig) of the {n_pts} (lam, Gamma, w) points reaching "
                f"1 deg within {FLOOR_FACTOR:g} x the true-load CT time at that lam, w",
                ">",
                0.1,
            ),
            sens,
            {"SL frozen at the guess in place of SL": share("slotine_li", True) - share("craig")},
            interpretation="one threshold for both laws, lam and Gamma both swept",
            measured=f"share SL {share('slotine_li'):.2f}, Craig {share('craig'):.2f}; "
            "estimate peaks up to "
            + ", ".join(
                f"{k} {np.nanmax([r['m4_max'] for r in rows if r['controller'] == k]):.1f} kg"
                for k in COMPARED
            )
            + " (heat maps: fig2_sens_*.png)",
        )
    )
    ex.claims.append(
        Claim(
            "(quasi-computed-torque variant (2.116)-(2.119), not a thesis claim)",
            per_w(
                lambda om: (
                    f"best {_fmt_t(at_best(om, 'quasi_ct')['t_settle'])}, estimate "
                    f"peaks up to {max(m['m4_max'] for m in sweep[om]['quasi_ct'].values()):.1f} kg"
                )
            ),
            None,
        )
    )
    same = all(at_best(om, "slotine_li")["t_settle"] == floor(om) for om in OMEGAS)
    ex.notes = [
        f"Row 1: at lam = {LAM:g} Slotine-Li's time to tolerance "
        + ("equals" if same else "differs from")
        + " the true-load computed torque's (the floor), and the floor moves with lam (see the "
        "row): below 0.3 s is a statement about lam as much as about the adaptation; the "
        "frozen-guess control shows what the adaptation adds.",
        "The ranking depends on the unprinted w: at w = 2 pi the richer motion lets Craig "
        "identify faster.",
        "Same Gamma does not mean the same adaptation speed: Craig's update (1.30) is scaled by "
        "H_hat^-1 (this light arm's H_hat is 0.2-1.5 kg m^2); its estimate overshoots to many "
        "times the true mass while Slotine-Li's stays near it.",
        "The quasi-computed-torque variant's update contains + Gamma lam s^T H_load s, positive "
        "in the initial transient: its estimate overshoots and the tolerance is reached late.",
    ]
    ex.chosen = {
        "trajectory w": "pi rad/s (figures) and 2 pi rad/s",
        "initial state": "q(0) = 1.2 q_des(0), qd(0) = 0",
        "control rate / RK4 step": f"{RATE:.0f} Hz / 0.5 ms; exact q, qd; Craig: plant qdd",
        "lambda": f"{LAM:g} 1/s for rows 1-4, sweep {list(LAM_SWEEP)} for row 5 (Craig Kp = "
        "lam^2, Kv = 2 lam, Psi = lam; SL K = lam diag H_hat(q_des(0)))",
        "Gamma": f"grid {list(GAMMA_SWEEP)}; rows 1-3 and figures at each law's best by the rule "
        f"(w = pi: SL {best[OMEGA]['slotine_li']:g}, Craig {best[OMEGA]['craig']:g})",
        "controls": f"same law with Gamma = {FROZEN:g} (estimate frozen at the 0 kg guess); "
        "computed torque with the true load (floor)",
        "bounds": "load mass >= 0 (both)",
        "tolerance": f"{TOL_DEG:g} deg on every joint; identification 5 % of 1 kg",
    }
    return ex
