"""Fig. 4.3's Q-A comparison (Section 4.3.4, :mod:`experiments.load_sharing`): SciPy's
conjugate-gradient method on Algorithm 4.1's objective against Newton's, with the same samples,
start and stopping rule, and the two judged rows ("about 30 iterations", "the same solution").
Its choices and thresholds are :mod:`experiments.load_sharing`'s (``ls.ABOUT_30``, ...: set in
the experiment's one place, read from there at each call)."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
import scipy.optimize

from regdyn.runtime.control.load_distribution import (
    Distribution,
    LoadProblem,
    LoadProblemError,
    PnormObjective,
    _real,
    objective,
    pnorm_distribution,
    pnorm_objective,
)

from . import load_sharing as ls
from .claims import Check, judge
from .load_sharing import Motion, bounds
from .results import Claim

__all__ = ["cg_distribution", "qa_comparison"]


def cg_distribution(
    problem: LoadProblem,
    p: int = 6,
    eps: float = 15.0,
    x0: np.ndarray | None = None,
    tol: float = ls.NEWTON_TOL,
    max_iter: int = ls.CG_MAX_ITER,
) -> Distribution:
    """Fig. 4.3's Q-A comparison: Algorithm 4.1's objective (4.30) minimized by SciPy's CG.

    The problem, start and stopping rule are :func:`pnorm_distribution`'s (arguments alike): CG
    stops at the first iterate whose Newton decrement ``g^T H^-1 g / v`` is <= `tol`.

    Returns:
        A :class:`Distribution`; ``iterations`` is SciPy's ``nit``, ``converged`` whether the rule
        was met (False where SciPy's line search stopped first, or at `max_iter`); ``info`` holds
        ``nfev``, ``njev``, SciPy's ``message`` and ``path`` (the start and every iterate, (M,)).

    Raises:
        LoadProblemError: a bad argument (``tol`` finite and > 0, ``max_iter`` an integer >= 0,
            and those :func:`pnorm_objective` checks); the message names it.
    """
    t0 = time.perf_counter()
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0 < tol < math.inf:
        raise LoadProblemError(f"tol: expected a finite number > 0, got {tol!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise LoadProblemError(f"max_iter: expected an integer >= 0, got {max_iter!r}")
    obj = pnorm_objective(problem, p, eps, x0)
    path = [obj.x0.copy()]
    info: dict = {"nfev": 0, "njev": 0, "message": "the start meets the rule", "path": path}
    x, nit, met = obj.x0, 0, True
    with np.errstate(over="ignore", invalid="ignore"):  # a wild trial step: inf, then refused
        if obj.free.size and obj.decrement(x) > tol:
            last: list = [None, math.inf]  # the iterate the callback judged last, its decrement

            def stop(intermediate_result: scipy.optimize.OptimizeResult) -> None:
                path.append(intermediate_result.x.copy())
                last[:] = path[-1], obj.decrement(intermediate_result.x)
                if last[1] <= tol:
                    raise StopIteration  # Newton's rule met: SciPy returns this iterate

            opts = {"gtol": 0.0, "maxiter": int(max_iter)}  # SciPy's own test off: Newton's rule
            res = scipy.optimize.minimize(
                obj.value_and_gradient, x, jac=True, method="CG", callback=stop, options=opts
            )
            x, nit = res.x, int(res.nit)
            # SciPy returns the iterate its callback judged last (bit for bit), or another one
            same = last[0] is not None and last[0].tobytes() == np.asarray(x, float).tobytes()
            met = (last[1] if same else obj.decrement(x)) <= tol
            info.update(nfev=int(res.nfev), njev=int(res.njev), message=str(res.message))
        lam = obj.factors(x)
        tau = np.array([np.abs(t).max() for t in problem.torques(lam)])
    ok = met and bool(np.isfinite(lam).all() and np.isfinite(tau).all())
    return Distribution(lam, tau, iterations=nit, converged=ok, method=f"SciPy CG, p = {p}",
                        seconds=time.perf_counter() - t0, info=info)  # fmt: skip


def _at(obj: PnormObjective, d: Distribution) -> np.ndarray:
    """`d`'s answer as a point of `obj` (its free components), as ``pnorm_objective(problem, p,
    eps, d.lam[:-1]).x0`` gives it, without assembling the objective again."""
    return _real("x0", d.lam[:-1])[:, obj.free].ravel().copy()


def _h_distance(obj: PnormObjective, a: Distribution, b: Distribution, tol: float) -> float:
    """``|x_a - x_b|_H / sqrt(tol v)`` with H and v of the sample's objective `obj` at b's answer
    (Newton's): answers that both meet the decrement rule lie within 1 of the optimum, so
    within 2 of each other."""
    if obj.free.size == 0:
        return 0.0
    xb = _at(obj, b)
    d = _at(obj, a) - xb
    v, _, H = objective(obj.r, obj.Q, xb, obj.p)
    return float(np.sqrt(max(d @ H @ d, 0.0) / (tol * max(v, 1e-300))))


def _halfway(obj: PnormObjective, d: Distribution) -> Distribution:
    """The CG run `d` stopped at half its iterations (the control of the same-solution check)."""
    x = d.info["path"][d.iterations // 2]
    return Distribution(obj.factors(x), d.tau_inf, iterations=d.iterations // 2,
                        converged=False)  # fmt: skip


def qa_comparison(
    motion: Motion,
    samples: Sequence[int] | None = None,
    scale: float = 1.0,
    problems: Sequence[LoadProblem] | None = None,
    cold_cg: bool = True,
) -> tuple[list[Claim], dict]:
    """Fig. 4.3's Q-A rows: Newton (Algorithm 4.1) and SciPy's CG, warm- and cold-started.

    Args:
        motion: the planar motion. samples: consecutive sample indices (default all); the warm
            chains start from the equal split at the first. scale: the torque-bound scale.
        problems: ``motion.problems(bounds(motion, scale))`` when already built (every
            sample's; `samples` picks from it).
        cold_cg: also run CG cold-started (context in the rows' measured text after its first
            "; ", no check or control reads it; a sweep that keeps only the first part skips it).

    Returns:
        The two judged rows ("about 30 iterations", "the same solution") and the runs: ``runs``
        (name -> Distributions), ``seconds`` (name -> median wall time per sample, not in a row).
    """
    idx = list(range(len(motion.t))) if samples is None else list(samples)
    names = ("newton warm", "cg warm", "newton cold") + (("cg cold",) if cold_cg else ())
    runs: dict[str, list[Distribution]] = {k: [] for k in names}
    if problems is None:
        b = bounds(motion, scale)
        problems = [motion.problem(i, b) for i in idx]
    else:
        problems = [problems[i] for i in idx]
    for pr in problems:  # interleaved per sample, so a busy machine slows all four alike
        for name in names:
            prev = runs[name][-1] if runs[name] and name.endswith("warm") else None
            solve = pnorm_distribution if name.startswith("newton") else cg_distribution
            x0 = None if prev is None else prev.lam[:-1]
            runs[name].append(solve(pr, p=ls.QA_P, eps=ls.QA_EPS, x0=x0, tol=ls.NEWTON_TOL))

    def its(name: str) -> np.ndarray:  # a sample short of the rule never got there: inf
        return np.array([d.iterations if d.converged else np.inf for d in runs[name]])

    def med(name: str) -> float:
        return float(np.median(its(name)))

    cg, nw = runs["cg warm"], runs["newton warm"]
    objs = [pnorm_objective(pr, ls.QA_P, ls.QA_EPS) for pr in problems]  # one per sample
    free = np.array([ob.free.size for ob in objs])
    short = {k: int(sum(not d.converged for d in runs[k])) for k in names}
    by_size = ", ".join(f"{n}-variable samples {np.median(its('cg warm')[free == n]):g}"
                        for n in (2, 1) if (free == n).any())  # fmt: skip
    fin = its("cg warm")[np.isfinite(its("cg warm"))]
    ev = {}
    for k in ("cg warm", "cg cold")[: 1 + cold_cg]:
        nfev = [d.info["nfev"] for d in runs[k]]
        ev[k] = (np.median(nfev), max(nfev), np.median([d.info["njev"] for d in runs[k]]))
    one_var_short = int(sum(not d.converged for d, n in zip(cg, free) if n == 1))
    cold_text = (f"cold start: median {med('cg cold'):g}, evaluations {ev['cg cold'][0]:g} / "
                 f"{ev['cg cold'][2]:g}, short in {short['cg cold']}" if cold_cg
                 else "cold start: not run")  # fmt: skip
    rows = [judge(
        "Fig. 4.3: the Q-A (conjugate-gradient) method needs about 30 iterations per sample "
        "where Newton needs about 3 (SciPy's CG, same samples and tolerance)",
        [Check("median SciPy CG iterations per sample, warm start", ">=", ls.ABOUT_30[0]),
         Check("median SciPy CG iterations per sample, warm start", "<=", ls.ABOUT_30[1])],
        [med("cg warm")] * 2,
        {"Newton (Algorithm 4.1), warm start": [med("newton warm")] * 2,
         "Newton, cold start": [med("newton cold")] * 2},
        interpretation="'about 30' = within a factor 2 of 30; SciPy's nit (one line search "
        "each); both stop at Newton decrement <= 1e-10 v; a sample where CG stopped short of "
        "that counts as never (inf)",
        measured=f"{by_size}; max {fin.max() if fin.size else float('nan'):g} where met; "
        f"function / gradient evaluations median {ev['cg warm'][0]:g} / {ev['cg warm'][2]:g} "
        f"(max {ev['cg warm'][1]:g}); stopped short of the rule in {short['cg warm']} of "
        f"{len(cg)} samples ({one_var_short} with one variable: SciPy's Polak-Ribiere+ descent "
        "test accepts only steps that stop short of the line minimum, its line search then "
        f"reports precision loss); {cold_text}; Newton median {med('newton warm'):g} warm, "
        f"{med('newton cold'):g} cold",
    )]  # fmt: skip
    met = [i for i, d in enumerate(cg) if d.converged and nw[i].converged]
    dist = [_h_distance(objs[i], cg[i], nw[i], ls.NEWTON_TOL) for i in met]
    half = [_h_distance(objs[i], _halfway(objs[i], cg[i]), nw[i], ls.NEWTON_TOL)
            for i in met if cg[i].iterations >= 1]  # fmt: skip
    cold_runs = runs.get("cg cold", [])
    cold_met = [i for i, d in enumerate(cold_runs) if d.converged and nw[i].converged]
    cold = [_h_distance(objs[i], cold_runs[i], nw[i], ls.NEWTON_TOL) for i in cold_met]
    dlam = max((np.abs(cg[i].lam - nw[i].lam).max() for i in met), default=float("nan"))
    miss = max((np.abs(d.lam - nw[i].lam).max() for i, d in enumerate(cg) if not d.converged),
               default=0.0)  # fmt: skip
    rows.append(judge(
        "Fig. 4.3: the Q-A method achieves the same solution as Newton's (where SciPy's CG met "
        "the stopping rule)",
        Check("max |x_cg - x_newton|_H / sqrt(1e-10 v) over those samples", "<=", ls.SAME_SOLUTION),
        max(dist, default=float("nan")),
        {"CG stopped at half its iterations": max(half, default=float("nan"))},
        interpretation="each answer within sqrt(tol v) of the optimum in the H-norm, so 2 apart "
        "at most",
        measured=f"{len(met)} of {len(cg)} samples; max |lambda_cg - lambda_newton| {dlam:.2g}; "
        f"cold start {max(cold, default=float('nan')):.3g} on {len(cold_met)}; where CG stopped "
        f"short: max |lambda_cg - lambda_newton| {miss:.2g}",
    ))  # fmt: skip
    seconds = {k: float(np.median([d.seconds for d in v])) for k, v in runs.items()}
    return rows, {"runs": runs, "seconds": seconds, "free": free}


if __name__ == "__main__":  # the Q-A comparison with its wall times (kept out of the README rows)
    rows, qa = qa_comparison(ls.planar_motion())
    for c in rows:
        print(f"{c.thesis}\n  check: {c.check}\n  measured: {c.measured}\n  control: {c.control}")
    print(
        "median wall time per sample (us):",
        ", ".join(f"{k} {1e6 * v:.0f}" for k, v in qa["seconds"].items()),
    )
