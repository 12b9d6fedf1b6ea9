"""Issue 20, part 1: physically consistent (natural) adaptation against the boxed Euclidean law.

With a body's 10 inertial parameters unknown, the thesis's Euclidean update clipped to a box
(``physical_bounds``: masses and principal-moment-like entries >= 0) can leave the set where the
body's pseudo-inertia is positive definite; ``geometry="natural"`` (log-det mirror descent, one
exponential-map step per sample: :mod:`regdyn.runtime.control.natural`) cannot. Both laws run on
their generated fused steps in the C loop (``simulate(engine="c")``).

Chosen here, before any run (the thresholds are issue 20's):

* the law: modified Slotine-Li (2.111)-(2.112), the thesis's law in both sections; the
  payload's 10 inertial parameters unknown (the spec's unknown entries: the payload body's m,
  m p, m p p^T of (2.97), which span its 10 standard parameters), the initial guess a different
  physical body, :data:`GUESS` (1 kg, off-centre, a box inertia);
* Section 2.4.1 (PUMA 560, 6 kg point payload at 0.1 m on z6): the 2.4.1 trajectory, rate, lambda
  and ``K = lam diag(H_hat(q_des(0)))`` of :mod:`.puma_setup`, 20 s, ideal plant (no torque
  limits), Euclidean Gamma = 20 (2.4.1's value) on every coordinate;
* Section 2.3.10 (the 4-DOF case-study arm, 0.5 kg point load at the wrist; the issue's "two-link
  case" read as 2.3.10's only case study): its trajectory at w = pi, rate, lambda, K and the 20 %
  initial joint error of :mod:`.case_study_runs`, 2 s, Euclidean Gamma = 1 (its primary value);
* the natural gain: one gamma per body, fixed so that the natural metric at the initial
  estimate has the Euclidean Gamma's largest eigenvalue (never faster than the Euclidean law
  in any direction at the start);
* the fallback the issue asks for: when the boxed Euclidean estimate stays physical on a case,
  its Gamma is raised along :data:`GAMMA_LADDER` (high gain on the same, low-excitation, run)
  and the first step at which it leaves the set is the compared run; the rule looks at the
  Euclidean run only;
* checks: the natural estimate's smallest pseudo-inertia eigenvalue > 0 at every sample and its
  tracking RMS (all joints, the whole run) <= :data:`RMS_RATIO` times the Euclidean law's; the
  control, the boxed Euclidean law itself, must fail the first (it leaves the set);
* Lyapunov (the two-link arm of 2.3.5 with its bar payload, whose true pseudo-inertia is
  positive definite, so the Bregman term is finite): ``V = 1/2 s^T H s + D(P || P_hat) /
  gamma`` never rises by more than :data:`V_RISE` V(0) per sample and ends below V(0); the
  control, the update with the wrong sign, must fail.

Amendments after the first run (committed separately, with its outcome): (1) a run that diverges
keeps its history up to two samples before (when the Euclidean estimate left the set) and its
tracking RMS counts as inf, a diverged wrong-sign control as an unbounded rise of V; (2) at
2.4.1's Gamma = 20 both laws diverge (the natural one at 0.075 s, its metric growing as the mass
estimate does), so the same case also runs at Euclidean Gamma :data:`PUMA_SWEEP`, every value a
row of its own.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from regdyn.model.parameters import body_theta16
from regdyn.runtime import control as ctl
from regdyn.runtime.control.natural import body_pseudo_inertia
from regdyn.runtime.sim import PinocchioPlant, SimResult, Sinusoids, simulate

from . import case_study_runs, puma_setup
from .claims import Check, judge
from .common import model_for, spec_for
from .results import Experiment

__all__ = ["experiment", "figures", "CASES", "GUESS", "RMS_RATIO", "GAMMA_LADDER", "V_RISE"]

#: the initial guess of the payload: 1 kg, com off the true one, a box inertia about the com
GUESS = {"mass": 1.0, "com": [0.02, 0.03, 0.05], "inertia": [2e-3, 3e-3, 2.5e-3, 0, 0, 0]}
RMS_RATIO = 1.2  # issue 20: natural tracking RMS no worse than 1.2x the Euclidean law's
GAMMA_LADDER = (1.0, 10.0, 100.0)  # multiples of the Euclidean Gamma (the fallback)
V_RISE = 1e-5  # allowed per-sample rise of V / V(0) (the sampled law's discretization)


@dataclass(frozen=True)
class Case:
    """One compared run: robot, trajectory, rate (Hz), lambda, Euclidean Gamma, duration (s),
    initial joint error factor (q0 = factor q_des(0))."""

    section: str
    robot: str
    trajectory: Sinusoids
    rate: float
    lam: float
    gamma: float
    t_final: float
    q0_factor: float


CASES = {
    "2.4.1": Case("2.4.1 (PUMA 560)", puma_setup.ROBOT, puma_setup.TRAJECTORY, puma_setup.RATE,
                  puma_setup.LAM, puma_setup.GAMMA, 20.0, 1.0),
    "2.3.10": Case("2.3.10 (4-DOF case study)", case_study_runs.ROBOT,
                   case_study_runs.TRAJECTORY, case_study_runs.RATE, case_study_runs.LAM, 1.0,
                   case_study_runs.T_FINAL, 1.2),
}  # fmt: skip
#: amendment 2 (after the first run: at 2.4.1's Gamma = 20 both laws diverge, the natural one at
#: 0.075 s): the same 2.4.1 case at lower Euclidean gains, every one reported, none selected
PUMA_SWEEP = (0.02, 0.2, 2.0)
CASES.update({f"2.4.1, Gamma {g:g}": replace(CASES["2.4.1"], gamma=g) for g in PUMA_SWEEP})

CHOSEN = {
    "natural adaptation": "modified Slotine-Li, payload's 10 inertial parameters unknown, guess "
    f"{GUESS['mass']:g} kg at {GUESS['com']} m; Euclidean: box physical_bounds; natural: metric "
    "at the guess = Euclidean Gamma's largest eigenvalue",
    "natural runs": "; ".join(
        f"{c.section}: {c.rate:g} Hz, lam {c.lam:g}, Gamma {c.gamma:g}, {c.t_final:g} s"
        for c in CASES.values()
    )
    + f"; fallback Gamma multiples {GAMMA_LADDER}",
    "natural thresholds": f"min eig P_hat > 0 at every sample; RMS ratio <= {RMS_RATIO:g}; "
    f"Lyapunov rise per sample <= {V_RISE:g} V(0)",
}


def _unknowns(model, rows=None) -> ctl.Unknowns:
    """Theta entries `rows` unknown (default: the spec's, the payload's 10), the payload's
    guess :data:`GUESS`."""
    mask = np.zeros(model.theta.size, dtype=bool)
    mask[model.u_columns if rows is None else rows] = True
    th0 = model.theta.copy()
    b = 16 * model.n
    th0[b : b + 16] = body_theta16(GUESS["mass"], GUESS["com"], GUESS["inertia"])
    return ctl.Unknowns.from_mask(th0, mask, model.theta_names)


def law(case: Case, geometry: str, gamma_scale: float = 1.0) -> ctl.ModifiedSlotineLi:
    """The case's modified Slotine-Li law on its fused step (`geometry`: euclidean, boxed, or
    natural with the matched metric)."""
    model = model_for(case.robot)
    unk = _unknowns(model)
    K = case.lam * np.diag(model.H(case.trajectory(0.0)[0], unk.theta(unk.p0)))
    kw = {"dt": 1.0 / case.rate, "unknown": unk, "fused": True}
    G = case.gamma * gamma_scale
    if geometry == "euclidean":
        kw["bounds"] = ctl.physical_bounds(unk.names)
        return ctl.ModifiedSlotineLi(model, case.lam, K, G, **kw)
    probe = ctl.ModifiedSlotineLi(model, case.lam, K, 1.0, geometry="natural", **kw)
    M = probe._nat.metric()  # type: ignore[union-attr]
    g = G / float(np.linalg.eigvalsh(0.5 * (M + M.T)).max())
    return ctl.ModifiedSlotineLi(model, case.lam, K, g, geometry="natural", **kw)


def run(case: Case, make: Callable[[], ctl.Controller]) -> tuple[SimResult | None, float]:
    """The closed loop in C on the spec's plant, and the time it diverged (nan: it did not);
    a diverged run is run again up to two samples before it diverged (its history then)."""
    q0, qd0, _ = case.trajectory(0.0)

    def sim(t_final: float) -> SimResult:
        return simulate(spec_for(case.robot), make(), case.trajectory, t_final,
                        q0=case.q0_factor * q0, qd0=qd0, engine="c")  # fmt: skip

    try:
        return sim(case.t_final), float("nan")
    except FloatingPointError as exc:
        found = re.search(r"diverged at t = ([0-9.eE+-]+) s", str(exc))
        t_div = float(found.group(1)) if found else 0.0
    t_keep = t_div - 2.0 / case.rate
    return (sim(t_keep) if t_keep > 0 else None), t_div


def min_eig(r: SimResult | None, n: int) -> np.ndarray:
    """(N,) smallest eigenvalue of the payload's pseudo-inertia at theta_hat, per sample."""
    if r is None:
        return np.array([np.nan])
    b = 16 * n
    return np.array([np.linalg.eigvalsh(body_pseudo_inertia(th[b : b + 16])).min()
                     for th in r.theta_hat])  # fmt: skip


def _rms(r: SimResult | None, t_div: float) -> float:
    """Tracking RMS (rad) over the run; inf for a run that diverged (amendment 1)."""
    if r is None or not np.isnan(t_div):
        return float("inf")
    return float(np.sqrt(np.mean(r.q_tilde**2)))


def _min(eig: np.ndarray) -> float:
    """The smallest eigenvalue over the samples; nan for a run that diverged before any."""
    return float(np.min(eig)) if eig.size and np.all(np.isfinite(eig)) else float("nan")


def _mass(r: SimResult | None, case: Case) -> str:
    """The payload mass (kg) at the end of `r` (None: the plant's true one), as text."""
    model = model_for(case.robot)
    th = model.theta if r is None else r.theta_hat[-1]
    return f"{th[16 * model.n]:.3g}"


def compare(case: Case) -> dict:
    """The fallback rule, then the natural run at the chosen Gamma."""
    n = model_for(case.robot).n
    for scale in GAMMA_LADDER:
        euc, div_e = run(case, lambda s=scale: law(case, "euclidean", s))
        eig_e = min_eig(euc, n)
        if not _min(eig_e) > 0:
            break
    nat, div_n = run(case, lambda: law(case, "natural", scale))
    eig_n = min_eig(nat, n)
    bad = np.flatnonzero(~(eig_e > 0))
    t_out = float(euc.t[bad[0]]) if euc is not None and bad.size else float("nan")
    return {"scale": scale, "euclidean": euc, "natural": nat, "eig_e": eig_e, "eig_n": eig_n,
            "t_out": t_out, "div_e": div_e, "div_n": div_n, "rms_e": _rms(euc, div_e),
            "rms_n": _rms(nat, div_n)}  # fmt: skip


def lyapunov(flip: bool) -> tuple[float, float]:
    """(max per-sample rise of V / V(0), V(T) / V(0)) of the natural modified Slotine-Li law on
    the two-link arm with its bar (2 s, 1 kHz; NumPy law: the control flips the update)."""
    model = model_for("planar2_load")
    payload = np.arange(16 * model.n, 16 * model.n + 16)  # all 16 entries of the bar's body
    unk = _unknowns(model, payload)
    p_true = model.theta[payload]
    ctrl = ctl.ModifiedSlotineLi(model, 5.0, 20.0, 2.0, 1e-3, unknown=unk, geometry="natural")
    if flip:
        right = ctrl._advance
        ctrl._advance = lambda grad, sign: right(grad, -sign)  # type: ignore[method-assign]
    w = np.array([2.1, 3.3])
    traj = Sinusoids(c=np.full(2, 0.3), a=np.full(2, 0.5), w=w, phi=np.array([0.0, 0.7]))
    try:
        r = simulate(model.spec, ctrl, traj, 2.0, qd0=traj(0.0)[1], dt_sim=1e-3)
    except (FloatingPointError, ValueError):  # V grew without bound (amendment 1)
        return float("inf"), float("inf")
    plant = PinocchioPlant(model.spec)
    H = np.array([plant.H(q) for q in r.q])
    s = (r.qd - r.qd_des) + r.q_tilde @ ctrl.Lambda.T
    D = np.array([ctrl._nat.divergence(p_true, p) for p in r.p_hat])  # type: ignore[union-attr]
    V = 0.5 * np.einsum("ki,kij,kj->k", s, H, s) + D
    return float(np.diff(V).max() / V[0]), float(V[-1] / V[0])


def experiment() -> Experiment:
    ex = Experiment("natural", "issue 20 (natural adaptation, Sections 2.3.10 and 2.4.1)",
                    chosen=dict(CHOSEN))  # fmt: skip
    for key, case in CASES.items():
        res = compare(case)
        ex.extra[key] = res
        with np.errstate(invalid="ignore"):  # inf / inf: both diverged
            ratio = res["rms_n"] / res["rms_e"]
        ex.claims.append(judge(
            f"Sec. {case.section}, Gamma {case.gamma:g}: with the payload's 10 inertial "
            "parameters unknown, the natural "
            "law's estimate stays physical at every sample (the boxed Euclidean one does not), "
            f"tracking no worse than {RMS_RATIO:g}x",
            [Check("min over samples of min eig P_hat (kg m^2)", ">", 0.0),
             Check("RMS(q_tilde) natural / Euclidean", "<=", RMS_RATIO)],
            [_min(res["eig_n"]), ratio],
            {"boxed Euclidean law": [_min(res["eig_e"]), 1.0]},
            interpretation="the control is the Euclidean law itself: it must leave the set; a "
            "diverged run's RMS is inf",
            measured=f"Euclidean Gamma {case.gamma * res['scale']:g}; it leaves the set at t = "
            f"{res['t_out']:.3g} s, diverges at {res['div_e']:.3g} s; natural diverges at "
            f"{res['div_n']:.3g} s; RMS {res['rms_n']:.3g} rad (natural), {res['rms_e']:.3g} rad "
            f"(Euclidean); payload mass at the end {_mass(res['natural'], case)} (natural), "
            f"{_mass(res['euclidean'], case)} (Euclidean), true {_mass(None, case)} kg",
        ))  # fmt: skip
    rise, end = lyapunov(False)
    rise_w, end_w = lyapunov(True)
    ex.claims.append(judge(
        "(issue 20) the Bregman Lyapunov function V = 1/2 s^T H s + D(P || P_hat) / gamma of the "
        "natural modified Slotine-Li law decreases (2.114)",
        [Check("max per-sample rise of V / V(0)", "<=", V_RISE), Check("V(T) / V(0)", "<", 1.0)],
        [rise, end],
        {"update with the wrong sign": [rise_w, end_w]},
        interpretation="sampled law: a rise up to V_RISE V(0) per sample is discretization",
        measured="two-link arm with its bar (2.3.5), 2 s at 1 kHz",
    ))  # fmt: skip
    return ex


def figures(ex: Experiment, out: Path, written: list[Path]) -> None:
    """The payload estimate's smallest pseudo-inertia eigenvalue over time, both laws."""
    import matplotlib.pyplot as plt

    from .common import save_figure

    cols = 3
    rows = -(-len(CASES) // cols)
    fig, axs = plt.subplots(rows, cols, figsize=(15, 4 * rows), squeeze=False)
    for ax in axs.ravel()[len(CASES) :]:
        ax.set_visible(False)
    for ax, (key, case) in zip(axs.ravel(), CASES.items()):
        res = ex.extra[key]
        for name, style in (("euclidean", "r-"), ("natural", "b-")):
            r = res[name]
            if r is None:
                continue
            eig = res["eig_e" if name == "euclidean" else "eig_n"]
            ax.plot(r.t, eig, style, label=f"{name}" + (" (box)" if name == "euclidean" else ""))
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_yscale("symlog", linthresh=1e-4)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("min eig of the payload's P_hat (kg m^2)")
        ax.set_title(f"Sec. {case.section}, Euclidean Gamma {case.gamma * res['scale']:g}",
                     fontsize=10)  # fmt: skip
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Natural (log-det) vs boxed Euclidean adaptation: is the estimate a body?")
    save_figure(fig, out, "natural_min_eig.png", written)
