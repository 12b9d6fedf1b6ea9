"""Section 4.3.4: optimal load distribution along two arms' motions (Figs. 4.3-4.10).

Along the desired motion (arms tracking exactly, as in the thesis's study), each sample gives
the load ``f = M_o (xdd_o + g_o)`` (4.20) of the carried object, each arm's own torque ``p_hat_k``
(inverse dynamics of its joint trajectory, the generated ``tau``) and its gripper Jacobian; the
load is then distributed by Algorithm 4.1, 4.2 and the LP reference
(:mod:`regdyn.runtime.control.load_distribution`).

Chosen here, before any distribution was computed (the thesis gives no geometry or bounds):

* planar case: two ``planar3`` arms (links 1, 1, 0.5 m), bases at (0, 0) and (2, 0); a 5 kg plate
  0.5 m wide held at its ends by the two grippers; its centre moves from A = (1.3, 0.6) to B =
  (0.7, 0.6) along the upper half of the circle of radius 0.3 m about (1.0, 0.6) in 1 s (angle
  pi s(t), s the quintic 10 t^3 - 15 t^4 + 6 t^5); third links vertical, pointing down; elbows
  up; the load has m = 2 components (f_x, f_y) and each gripper's Jacobian the rows x, y;
* torque bounds b: per joint, the peak over the motion of either arm's torque when each carries
  exactly half of a 5.25 kg plate, the midpoint of the masses the thesis calls admissible (5 kg)
  and overloaded (5.5 kg): a rule that sets the scale without looking at any distribution;
* spatial case: two ``puma3_spatial`` arms (PUMA-like, l1 = 1, l2 = 1, l3 = 0.5 m), bases at
  (-0.6, 0, 0) and (0.6, 0, 0), holding a 5 kg point mass on the thesis's curve ``(0.25 sin 2t,
  cos t, 1 + 0.75 sin t)``, 0 <= t <= pi; bounds by the same rule (half of 5.25 kg); m = 3;
* 200 Hz sampling; Newton stops at a Newton decrement below 1e-10 of v; Algorithm 4.2 brackets
  the root in 0.02 around the previous solution and bisects to 1e-6;
* thresholds: "about 3 iterations": median <= 4; "slightly greater": ratio of peaks in (1, 1.2];
  "fairly uniformly": mean |tau_1|_inf / mean |tau_2|_inf in [0.8, 1.25].

The Q-A comparison of Fig. 4.3 (the thesis: Newton "usually after 3 iterations ... as compared to
about 30 iterations to achieve the same solution if the Q-A method is employed"), fixed before its
first run: the conjugate-gradient method through SciPy (``scipy.optimize.minimize(method="CG")``,
Polak-Ribiere+ with a Wolfe line search; the thesis's Q-A variant needs none) minimizes the same
objective as Newton (``pnorm_objective``: same samples, p = 6, eps = 15, same analytic gradient,
same warm or cold start) and stops by Newton's own rule, at the first iterate whose Newton
decrement ``g^T H^-1 g / v`` is <= 1e-10 (a callback; SciPy's own gradient test is off, gtol = 0).
Below that decrement an answer lies within ``sqrt(1e-10 v)`` of the optimum in the H-norm, so the
two methods stop at the same relative optimality. Checks: "about 30" = median CG iterations per
sample (SciPy's ``nit``, warm start, a sample where CG stops short of the rule counts as never) in
[15, 60], a factor 2 either side; its control, Newton's own median, must fail it. "The same
solution" = ``|x_cg - x_newton|_H <= 2 sqrt(1e-10 v)`` on every sample where CG met the rule; its
control, CG stopped at half its iterations, must fail it. Wall times (each call's own, CG's with
its stopping test, one 2x2 Hessian solve per iteration that Newton gets from its step) are
measured but kept out of the rows (the README table holds the same numbers on every run):
``python -m experiments.qa_comparison`` prints them. The comparison's code is
:mod:`experiments.qa_comparison`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from regdyn.runtime import control as ctl
from regdyn.runtime.control.load_distribution import (
    Distribution,
    LoadProblem,
    lp_distribution,
    pnorm_distribution,
    scalar_distribution,
)

from .claims import Check, Claim, judge
from .common import model_for, remembered_experiment
from .results import Experiment

# cg_distribution, qa_comparison: from experiments.qa_comparison through __getattr__ below
__all__ = ["experiment", "Motion", "cg_distribution", "qa_comparison"]  # noqa: F822

RATE = 200.0
G = 9.81
PLATE_HALF = 0.25
CENTER, RADIUS = np.array([1.0, 0.6]), 0.3
BASES_PLANAR = [np.array([0.0, 0.0]), np.array([2.0, 0.0])]
BASES_SPATIAL = [np.array([-0.6, 0.0, 0.0]), np.array([0.6, 0.0, 0.0])]
M_REF = 5.25  # the bounds' reference mass (see the docstring)
CHOSEN = {
    "planar arms": "two planar3, bases (0, 0), (2, 0); plate 0.5 m wide, centre on the upper "
    "half circle r = 0.3 m about (1, 0.6) in 1 s (quintic); third links vertical down",
    "torque bounds": "per joint, the peak torque of either arm carrying half of 5.25 kg",
    "spatial arms": "two puma3_spatial (l = 1, 1, 0.5 m), bases (-0.6, 0, 0), (0.6, 0, 0); the "
    "thesis's curve, 5 kg point mass",
    "sampling / tolerances": "200 Hz; Newton decrement < 1e-10 v; bisection to 1e-6 in 0.02",
    "thresholds": "about 3 iterations: median <= 4; slightly greater: peak ratio in (1, 1.2]; "
    "fairly even: mean ratio in [0.8, 1.25]",
    "Q-A comparison": "SciPy CG on Algorithm 4.1's objective (same samples, p = 6, eps = 15, "
    "start), stopped by Newton's rule (decrement <= 1e-10 v); about 30: median in [15, 60]; "
    "same solution: H-distance <= 2 sqrt(1e-10 v)",
}


# Fig. 4.3's Q-A comparison (the module docstring; its code is experiments/qa_comparison.py),
# fixed before its first run
NEWTON_TOL = 1e-10  # pnorm_distribution's default: the one stopping rule for both methods
CG_MAX_ITER = 1000  # far above "about 30": a cap that never decides the verdict by itself
ABOUT_30 = (15.0, 60.0)  # 'about 30' = median iterations within a factor 2 of 30
SAME_SOLUTION = 2.0  # each answer within sqrt(tol v) of the optimum (H-norm): 2 apart at most
QA_P, QA_EPS = 6, 15.0  # Fig. 4.3's row: Algorithm 4.1 with p = 6, eps = 15


def __getattr__(name: str) -> Any:
    """``cg_distribution`` and ``qa_comparison``, which live in :mod:`experiments.qa_comparison`
    (imported on first use: it imports this module's motion and choices)."""
    if name in ("cg_distribution", "qa_comparison"):
        from . import qa_comparison as qa

        return getattr(qa, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _quintic(t: float) -> tuple[float, float, float]:
    t = min(max(t, 0.0), 1.0)
    return (
        10 * t**3 - 15 * t**4 + 6 * t**5,
        30 * t**2 - 60 * t**3 + 30 * t**4,
        60 * t - 180 * t**2 + 120 * t**3,
    )


@dataclass
class Motion:
    """Along the motion (N samples): the load f (N, m), per arm J (N, m, n), p_hat (N, n)."""

    t: np.ndarray
    f: np.ndarray
    J: list[np.ndarray]
    p_hat: list[np.ndarray]
    mass: float

    def problem(self, i: int, b: list[np.ndarray], mass: float | None = None) -> LoadProblem:
        scale = 1.0 if mass is None else mass / self.mass
        return LoadProblem(self.f[i] * scale, [J[i] for J in self.J], [p[i] for p in self.p_hat], b)

    def problems(self, b: list[np.ndarray], mass: float | None = None) -> list[LoadProblem]:
        """:meth:`problem` at every sample: built once, shared by the solvers of one setting."""
        return [self.problem(i, b, mass) for i in range(len(self.t))]


def _ik(task: ctl.TaskSpace, x: np.ndarray, q: np.ndarray) -> np.ndarray:
    for _ in range(50):
        dq = np.linalg.lstsq(task.J(q), x - task.x(q), rcond=None)[0]
        q = q + dq
        if np.abs(dq).max() < 1e-13:
            break
    return q


def _arm_torques(name: str, rows, xs, xds, xdds, q0):
    """Inverse dynamics of an arm whose tool follows (xs, xds, xdds) in its base frame."""
    model = model_for(name)
    task = ctl.TaskSpace(model, rows)
    q = q0
    taus, Js = [], []
    for x, xd, xdd in zip(xs, xds, xdds):
        q = _ik(task, x, q)
        J = task.J(q)
        qd = np.linalg.solve(J, xd)
        qdd = np.linalg.solve(J, xdd - task.Jdot(q, qd) @ qd)
        taus.append(model.tau(q, qd, qdd))
        Js.append(model.J(q)[: len(x) if rows[-1] != "rz" else 2])
    return np.array(taus), np.array(Js)


@cache
def planar_motion(mass: float = 5.0) -> Motion:
    t = np.arange(0, round(RATE) + 1) / RATE
    th, thd, thdd = (np.array(v) for v in zip(*(_quintic(ti) for ti in t)))
    a, ad, add = math.pi * th, math.pi * thd, math.pi * thdd
    c = CENTER + RADIUS * np.column_stack((np.cos(a), np.sin(a)))
    cd = RADIUS * ad[:, None] * np.column_stack((-np.sin(a), np.cos(a)))
    cdd = RADIUS * (add[:, None] * np.column_stack((-np.sin(a), np.cos(a)))
                    - (ad**2)[:, None] * np.column_stack((np.cos(a), np.sin(a))))  # fmt: skip
    f = mass * (cdd + np.array([0.0, G]))  # (4.20) on the desired motion
    J, P = [], []
    for base, side, q0 in zip(BASES_PLANAR, (-1, 1), ([0.2, 1.6, -3.4], [2.9, -1.6, -2.87])):
        grip = c + np.array([side * PLATE_HALF, 0.0]) - base
        xs = np.column_stack((grip, np.full(len(t), -math.pi / 2)))
        xds = np.column_stack((cd, np.zeros(len(t))))
        xdds = np.column_stack((cdd, np.zeros(len(t))))
        tau, Jk = _arm_torques("planar3", ("x", "y", "rz"), xs, xds, xdds, np.array(q0))
        P.append(tau)
        J.append(Jk)
    return Motion(t, f, J, P, mass)


@cache
def spatial_motion(mass: float = 5.0) -> Motion:
    t = np.arange(0, round(math.pi * RATE) + 1) / RATE
    p = np.column_stack((0.25 * np.sin(2 * t), np.cos(t), 1 + 0.75 * np.sin(t)))
    pd = np.column_stack((0.5 * np.cos(2 * t), -np.sin(t), 0.75 * np.cos(t)))
    pdd = np.column_stack((-np.sin(2 * t), -np.cos(t), -0.75 * np.sin(t)))
    f = mass * (pdd + np.array([0.0, 0.0, G]))
    J, P = [], []
    for base, q0 in zip(BASES_SPATIAL, ([0.9, 0.9, -1.6], [2.2, 0.9, -1.6])):
        tau, Jk = _arm_torques("puma3_spatial", ("x", "y", "z"), p - base, pd, pdd, np.array(q0))
        P.append(tau)
        J.append(Jk[:, :3])
    return Motion(t, f, J, P, mass)


def bounds(motion: Motion, scale: float = 1.0) -> list[np.ndarray]:
    """Per joint, the peak torque of either arm carrying half of M_REF (the docstring's rule),
    times `scale` (the sensitivity sweep's torque-bound scale, :mod:`experiments.ch4_fidelity`)."""
    half = 0.5 * M_REF / motion.mass
    peaks = [np.abs(P + np.einsum("nmj,nm->nj", J, half * motion.f)).max(axis=0)
             for P, J in zip(motion.p_hat, motion.J)]  # fmt: skip
    b = scale * np.maximum(*peaks)
    return [b, b]


def solve_along(
    motion: Motion,
    method: str,
    mass: float | None = None,
    scale: float = 1.0,
    problems: list[LoadProblem] | None = None,
    **kw,
) -> list[Distribution]:
    """`method` ("newton", "scalar" or "lp") at every sample, warm-started from the previous
    one; `problems`: ``motion.problems(bounds(motion, scale), mass)`` when already built."""
    if problems is None:
        problems = motion.problems(bounds(motion, scale), mass)
    out: list[Distribution] = []
    prev = None
    for pr in problems:
        if method == "newton":
            d = pnorm_distribution(
                pr, x0=None if prev is None else prev.lam[:-1], fused=True, **kw
            )  # the compiled iterates (Algorithm 4.1 to rounding)
        elif method == "scalar":
            d = scalar_distribution(pr, center=0.5 if prev is None else prev.lam[0, 0], **kw)
        else:
            d = lp_distribution(pr)
        out.append(d)
        prev = d if method != "newton" or kw.get("warm", True) else None
    return out


def _intervals(t: np.ndarray, mask: np.ndarray) -> str:
    if not mask.any():
        return "none"
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = t[i]
        if (not m or i == len(mask) - 1) and start is not None:
            out.append(f"[{start:.3f}, {t[i if m else i - 1]:.3f}]")
            start = None
    return ", ".join(out)


# Figs. 4.5-4.6's "joint forces slightly above Algorithm 4.1's": the peak ratio in (1, 1.2]
SLIGHTLY_ABOVE = (
    Check("peak |tau|_inf, Algorithm 4.2 / 4.1", ">", 1.0),
    Check("peak |tau|_inf, Algorithm 4.2 / 4.1", "<=", 1.2),
)
SLIGHTLY_ABOVE_MEANS = "'slightly above' = within 20 % above"


def admissible_claim(
    thesis: str, tmax: dict[str, np.ndarray], control: str, key: str, more: str = ""
) -> Claim:
    """Fig. 4.3's admissibility row: Algorithm 4.1's ``|tau|_inf`` (`tmax["a41"]`, per sample)
    stays <= 1 over the motion; the control `control` (its series `tmax[key]`) must exceed it.
    The measured column gives the LP optimum (`tmax["lp"]`) and the gap to it, then `more`."""
    gap = tmax["a41"] / tmax["lp"] - 1
    return judge(
        thesis,
        Check("max |tau|_inf over the motion", "<=", 1.0),
        float(tmax["a41"].max()),
        {control: float(tmax[key].max())},
        measured=f"LP optimum {tmax['lp'].max():.3f}; gap to it {100 * gap.max():.1f} % at most"
        + more,
    )


def newton_claim(
    thesis: str, warm: list, cold: list, cold_start: str, note: str = "", more: str = ""
) -> Claim:
    """Fig. 4.3's convergence row: the median Newton iterations per sample of Algorithm 4.1,
    warm-started (`warm`, its per-sample results), is at most 4 ("about 3"); the control, every
    sample cold-started (`cold`, from `cold_start`), must fail it. `note` follows the warm
    maximum in the measured column, `more` ends it."""
    its = np.array([d.iterations for d in warm])
    cold_its = np.array([d.iterations for d in cold])
    return judge(
        thesis,
        Check("median Newton iterations per sample", "<=", 4),
        float(np.median(its)),
        {cold_start: float(np.median(cold_its))},
        interpretation="'about 3' = at most 4",
        measured=f"max {its.max()}{note}; cold start max {cold_its.max()}{more}",
    )


@remembered_experiment  # s = 1 also in ch4_fidelity's bound-scale sweep: run once
def experiment(scale: float = 1.0, context: bool = True) -> Experiment:
    """Section 4.3.4's rows with the torque bounds times `scale` (1: the chosen bounds; the
    sweep over `scale` is :func:`experiments.ch4_fidelity.bound_scale_sweep`). `context`: also
    the runs that only the measured text after its first "; " reports (CG cold-started, the
    spatial LP); no check or control reads them, and the sweep keeps only the first part."""
    ex = Experiment("load_sharing", "4.3.4 (Figs. 4.3-4.10)", chosen=dict(CHOSEN))
    mo = planar_motion()
    t = mo.t
    prs = mo.problems(bounds(mo, scale))  # every solver's samples (the same data each time)
    a41 = solve_along(mo, "newton", problems=prs, p=6, eps=15.0)
    cold = [pnorm_distribution(pr, p=6, eps=15.0, fused=True) for pr in prs]
    ls = solve_along(mo, "newton", problems=prs, p=1, eps=15.0)
    a42 = solve_along(mo, "scalar", problems=prs, p=6)
    lp = solve_along(mo, "lp", problems=prs)
    heavy = solve_along(mo, "newton", mass=5.5, scale=scale, p=6, eps=15.0)
    ex.extra.update(planar=mo, a41=a41, ls=ls, a42=a42, lp=lp, heavy=heavy)
    tmax = {k: np.array([d.tau_max for d in v]) for k, v in
            {"a41": a41, "ls": ls, "a42": a42, "lp": lp, "heavy": heavy}.items()}  # fmt: skip
    ex.claims.append(admissible_claim(
        "Fig. 4.3: Algorithm 4.1 (p = 6, eps = 15): |tau|_inf <= 1 over the whole motion",
        tmax, "p = 1 (least squares)", "ls",
    ))  # fmt: skip
    ex.claims.append(newton_claim(
        "Fig. 4.3: Newton converges in about 3 iterations at 200 Hz (Q-A method: about 30)",
        a41, cold, "cold start from 0.5",
        f" (warm start; line search needed in {sum(d.line_search for d in a41)} of {len(a41)} "
        "samples)", "; the Q-A method: the next two rows",
    ))  # fmt: skip
    from .qa_comparison import qa_comparison

    qa_rows, qa = qa_comparison(mo, scale=scale, problems=prs, cold_cg=context)
    ex.claims += qa_rows
    ex.extra.update(qa=qa)
    bad = tmax["ls"] > 1.0
    ex.claims.append(judge(
        "Fig. 4.4: p = 1 (least squares) not admissible on t in [0, 0.09] and [0.69, 1]",
        Check("samples with |tau|_inf > 1", ">", 0),
        int(bad.sum()),
        {"p = 6": int((tmax["a41"] > 1.0).sum())},
        measured=f"inadmissible on {_intervals(t, bad)}; p = 6: "
        f"{_intervals(t, tmax['a41'] > 1.0)}",
    ))  # fmt: skip
    its42 = np.array([d.iterations for d in a42])
    ratio = tmax["a42"].max() / tmax["a41"].max()
    lp_ratio = tmax["lp"].max() / tmax["a41"].max()
    ex.claims.append(judge(
        "Figs. 4.5-4.6: Algorithm 4.2 (p = 6) admissible; 3 iterations in a 0.02 interval give "
        "an error < 1e-6; joint forces slightly above Algorithm 4.1's",
        [Check("max |tau|_inf of Algorithm 4.2", "<=", 1.0),
         Check("median bisection steps to 1e-6", "<=", 3), *SLIGHTLY_ABOVE],
        [tmax["a42"].max(), float(np.median(its42)), ratio, ratio],
        {"the LP's distribution in place of Algorithm 4.2's (same steps)": [
            tmax["lp"].max(), float(np.median(its42)), lp_ratio, lp_ratio]},
        interpretation=SLIGHTLY_ABOVE_MEANS,
        measured=f"bisection steps to 1e-6: median {np.median(its42):.0f} (a 0.02 bracket "
        "needs log2(0.02 / 1e-6) = 14.3 halvings; golden section 20.6)",
    ))  # fmt: skip
    over = np.array([(d.tau_inf > 1.0).all() for d in heavy])
    over5 = np.array([(d.tau_inf > 1.0).all() for d in a41])
    ex.claims.append(judge(
        "Fig. 4.7: with a 5.5 kg plate both arms are overloaded on t in [0.78, 1]",
        Check("samples with both arms above |tau|_inf = 1", ">", 0),
        int(over.sum()),
        {"5 kg plate": int(over5.sum())},
        measured=f"both above 1 on {_intervals(t, over)}; 5 kg: {_intervals(t, over5)}",
    ))  # fmt: skip
    sp = spatial_motion()
    sps = sp.problems(bounds(sp, scale))
    sa = solve_along(sp, "newton", problems=sps, p=6, mu=0.02)
    sl = solve_along(sp, "lp", problems=sps) if context else []
    ex.extra.update(spatial=sp, s41=sa, slp=sl)
    sits = np.array([d.iterations for d in sa])
    share = np.array([d.tau_inf for d in sa])
    r12 = share[:, 0].mean() / share[:, 1].mean()
    cold = [pnorm_distribution(pr, p=6, mu=0.02, fused=True) for pr in sps]
    cits = np.array([d.iterations for d in cold])
    ex.claims.append(judge(
        "Figs. 4.9-4.10: spatial arms, mu = 0.02, p = 6: 6 iterations for the first sample, then "
        "about 3; the load fairly uniformly distributed",
        [Check("median Newton iterations after the first sample", "<=", 4),
         Check("mean |tau_1|_inf / |tau_2|_inf", ">=", 0.8),
         Check("mean |tau_1|_inf / |tau_2|_inf", "<=", 1.25)],
        [float(np.median(sits[1:])), r12, r12],
        {"every sample cold-started from the equal split": [float(np.median(cits[1:])), r12, r12]},
        interpretation="'about 3' = at most 4 (as Fig. 4.3's row); 'fairly uniformly' = the "
        "mean shares within 25 %",
        measured=f"first sample {sits[0]}, max {sits[1:].max()} "
        f"({sum(not d.converged for d in sa)} samples stopped unconverged at 50: mu = 0.02 is "
        "negligible against this Hessian's scale where f_x crosses 0); "
        f"max |tau|_inf {share.max():.3f}"
        + (f" (LP {max(d.tau_max for d in sl):.3f})" if sl else ""),
    ))  # fmt: skip
    return ex
