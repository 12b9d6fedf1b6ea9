"""Optimal load distribution among K arms holding one object, Section 4.3.

Each arm k needs ``tau_hat_k = p_hat_k + J_k^T Lambda_k f`` (4.22) to move itself (``p_hat_k``)
and to apply its share ``Lambda_k f`` of the object's load f (m,); the shares sum to the load,
``sum_k lambda_k = e`` (4.24), ``Lambda_k = diag(lambda_k)``. Normalized by the torque bounds,
``p_k + Q_k lambda_k = tau_k`` with ``Q_k = B_k^-1 J_k^T diag(f)`` (4.25), the best distribution
minimizes ``|tau|_inf``; admissible when it is <= 1 (4.26).

* :func:`pnorm_distribution` (Algorithm 4.1, general K): Newton's method on the modified
  problem (4.28)-(4.34), ``v(x) = |r + Q x|_{2p}^{2p}`` over ``x = [lambda_1; ...;
  lambda_{K-1}]``, gradient ``2p Q^T s^{2p-1}`` and Hessian ``W^T W``, ``W = sqrt(2p(2p-1))
  S^{p-1} Q``. Load components below ``eps`` are split equally (``1/K``) and dropped from the
  problem (else ``diag(f)`` is singular), zero ``s_i`` rows dropped, ``H + mu I`` optional, warm
  start from the previous solution. Beyond the thesis: a backtracking (Armijo) line search
  keeps every step a descent step; the result says whether it was needed.
  :func:`pnorm_objective` gives the same sample's objective, gradient, start and stopping
  measure to another minimizer (the Q-A / conjugate-gradient comparison of Fig. 4.3).
* :func:`scalar_distribution` (Algorithm 4.2, K = 2): one factor for all components; the unique
  real root of the odd polynomial (4.40) by bisection in an interval around the previous
  solution, widened until it brackets the root.
* :func:`lp_distribution` (beyond the thesis): the exact problem, ``min t`` subject to
  ``-t <= r + Q x <= t``, a linear program, solved by SciPy's HiGHS: the reference the p-norm
  solutions are measured against.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .highs_lp import solve_lp_ub

# re-exported: the problem, its answer and the errors stay importable from here
from .load_problem import (
    Distribution,
    LoadProblem,
    LoadProblemError,
    SingularLoadProblemError,
    _check_problem,
    _int_at_least,
    _number,
    _real,
)

__all__ = [
    "LoadProblem",
    "Distribution",
    "pnorm_distribution",
    "scalar_distribution",
    "lp_distribution",
    "SingularLoadProblemError",
    "LoadProblemError",
    "objective",
    "assemble",
    "PnormObjective",
    "pnorm_objective",
]


def assemble(ps: list, Qs: list, fixed: np.ndarray, free: np.ndarray):
    """r, Q of (4.28) over x = [lambda_1 ... lambda_{K-1}] on the free components; the fixed
    components carry their equal share 1/K inside r."""
    K = len(ps)
    m = free.size
    r_parts, rows = [], []
    for k in range(K):
        Qk = Qs[k]
        rk = ps[k] + Qk[:, fixed].sum(axis=1) / K if fixed.size else ps[k].copy()
        Qf = Qk[:, free]
        if k < K - 1:
            row = np.zeros((Qf.shape[0], (K - 1) * m))
            row[:, k * m : (k + 1) * m] = Qf
        else:
            rk = rk + Qf.sum(axis=1)  # p_bar_K = p_K + Q_K e (4.27)
            row = np.hstack([-Qf] * (K - 1))
        r_parts.append(rk)
        rows.append(row)
    return np.concatenate(r_parts), np.vstack(rows)


def objective(
    r: np.ndarray, Q: np.ndarray, x: np.ndarray, p: int
) -> tuple[float, np.ndarray, np.ndarray]:
    """(4.31)-(4.34): ``v = sum s_i^{2p}``, its gradient ``2p Q^T s^{2p-1}`` and Hessian
    ``W^T W`` with ``W = sqrt(2p(2p-1)) S^{p-1} Q``, at x; rows with ``s_i = 0`` dropped."""
    s = r + Q @ x
    nz = s != 0.0  # (Steps 4, 5) rows with s_i = 0 do not act
    Qn, sn = Q[nz], s[nz]
    two_p = 2 * p
    W = np.sqrt(two_p * (two_p - 1)) * (sn ** (p - 1))[:, None] * Qn  # (4.33)
    return float(np.sum(sn**two_p)), two_p * Qn.T @ sn ** (two_p - 1), W.T @ W  # (4.32)


@dataclass(frozen=True)
class PnormObjective:
    """One sample's Algorithm 4.1 objective ``v(x) = |r + Q x|_{2p}^{2p}`` (4.30) on the free
    load components, with the start and the stopping measure :func:`pnorm_distribution` uses,
    so that another minimizer solves exactly Newton's problem from Newton's start.

    Attributes:
        problem: the sample. p: the half order. r: (N,), Q: (N, M) of (4.28) on the free
            components. fixed, free: indices of the load components split equally / optimized.
        x0: (M,) the start (the warm start's free components, else 1/K).
        normalized: (p_k, Q_k) of (4.25) on all components (for the torques of an answer).
    """

    problem: LoadProblem
    p: int
    r: np.ndarray
    Q: np.ndarray
    fixed: np.ndarray
    free: np.ndarray
    x0: np.ndarray
    normalized: tuple[list, list]

    def value_and_gradient(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """(4.31) v and its gradient ``2p Q^T s^{2p-1}`` at x (M,), without the Hessian."""
        s = self.r + self.Q @ x
        two_p = 2 * self.p
        return float(np.sum(s**two_p)), two_p * (self.Q.T @ s ** (two_p - 1))

    def decrement(self, x: np.ndarray, mu: float = 0.0) -> float:
        """The Newton decrement relative to v, ``g^T (H + mu I)^-1 g / v``, at x (M,):
        pnorm_distribution stops when it is <= tol. inf where it cannot be evaluated."""
        v, g, H = objective(self.r, self.Q, x, self.p)
        H = H + mu * np.eye(x.size)
        try:
            step = np.linalg.solve(H, g)
        except np.linalg.LinAlgError:
            try:
                step = np.linalg.lstsq(H, g, rcond=None)[0]
            except np.linalg.LinAlgError:  # overflow in H
                return np.inf
        d = float(g @ step) / max(v, 1e-300)
        return d if np.isfinite(d) else np.inf

    def factors(self, x: np.ndarray) -> np.ndarray:
        """The factors lam (K, m) of x (M,): free components from x, fixed ones 1/K."""
        K = self.problem.K
        lam = np.full((K, self.problem.m), 1.0 / K)
        X = np.asarray(x, dtype=float).reshape(K - 1, self.free.size)
        lam[: K - 1, self.free] = X
        lam[K - 1, self.free] = 1.0 - X.sum(axis=0)
        return lam


def pnorm_objective(
    problem: LoadProblem, p: int = 6, eps: float = 0.0, x0: np.ndarray | None = None
) -> PnormObjective:
    """The objective Algorithm 4.1 minimizes on `problem` (arguments as :func:`pnorm_distribution`).

    Raises:
        LoadProblemError: `problem` not a LoadProblem, ``p`` not an integer >= 1, ``eps`` not
            finite and >= 0, ``x0`` not finite of shape (K-1, m); the message names it.
    """
    _check_problem(problem)
    K, m = problem.K, problem.m
    p = _int_at_least("p", p, 1)
    eps = _number("eps", eps, 0.0)
    if x0 is not None:
        x0 = _real("x0", x0)
        if x0.shape != (K - 1, m):
            raise LoadProblemError(f"x0: expected shape (K-1, m) = ({K - 1}, {m}), got {x0.shape}")
    fixed, free = _split(problem, eps)
    ps, Qs = problem.normalized()
    r, Q = assemble(ps, Qs, fixed, free)
    x = np.full((K - 1) * free.size, 1.0 / K) if x0 is None else x0[:, free].ravel().copy()
    return PnormObjective(problem, p, r, Q, fixed, free, x, (ps, Qs))


def _split(problem: LoadProblem, eps: float) -> tuple[np.ndarray, np.ndarray]:
    f = np.abs(np.asarray(problem.f, dtype=float))
    return np.flatnonzero(f <= eps), np.flatnonzero(f > eps)


def _result(problem, lam, t0, normalized=None, **kw) -> Distribution:
    ps, Qs = problem.normalized() if normalized is None else normalized
    tau = np.array([np.abs(p + Q @ lk).max() for p, Q, lk in zip(ps, Qs, lam)])
    if not (np.isfinite(lam).all() and np.isfinite(tau).all()):
        kw["converged"] = False  # a NaN or inf answer is never a converged one
    return Distribution(lam, tau, seconds=time.perf_counter() - t0, **kw)


def pnorm_distribution(
    problem: LoadProblem,
    p: int = 6,
    eps: float = 0.0,
    mu: float = 0.0,
    x0: np.ndarray | None = None,
    tol: float = 1e-10,
    max_iter: int = 50,
    line_search: bool = True,
    fused: bool = False,
) -> Distribution:
    """Algorithm 4.1 for K arms: minimize ``|r + Q x|_{2p}^{2p}`` (4.30) by Newton's method.

    Args:
        problem: the sample's problem. p: the norm's half order (2p-norm). eps: threshold on
            |f_i| (components at or below it are split equally). mu: the ``H + mu I`` variant.
        x0: warm start, (K-1, m) factors of arms 1..K-1 (default 1/K each).
        tol: stop when the Newton decrement ``g^T H^-1 g / v`` falls below it (scale-free).
        line_search: backtrack when a full step does not decrease v.
        fused: evaluate each iterate's v, Newton step and decrement in one compiled C call
            (:mod:`.load_newton`; p >= 2): the same iterates to rounding, ~3x faster. Falls
            back to NumPy where it cannot be built, and on a step that is not finite.

    Returns:
        The :class:`Distribution` (``converged`` False when max_iter is reached: never a silent
        wrong answer).

    Raises:
        SingularLoadProblemError: a singular Hessian with mu = 0.
        LoadProblemError: an argument out of range (``p`` an integer >= 1, ``eps`` and ``mu``
            finite and >= 0, ``tol`` finite and > 0, ``max_iter`` an integer >= 0, ``x0``
            finite of shape (K-1, m)); the message names it.
    """
    t0 = time.perf_counter()
    _check_problem(problem)
    mu = _number("mu", mu, 0.0)
    tol = _number("tol", tol, 0.0, strict=True)
    max_iter = _int_at_least("max_iter", max_iter, 0)
    if fused:
        from .load_newton import fused_distribution

        done = fused_distribution(problem, p, eps, mu, x0, tol, max_iter, line_search, t0)
        if done is not None:
            return done
    obj = pnorm_objective(problem, p, eps, x0)  # checks p, eps, x0
    p, r, Q, x = obj.p, obj.r, obj.Q, obj.x0
    if obj.free.size == 0:
        return _result(problem, obj.factors(x), t0, method="equal split", iterations=0)
    two_p = 2 * p

    def v_of(x):
        return float(np.sum((r + Q @ x) ** two_p))

    shortened, converged, steps = False, False, 0
    v = v_of(x)
    while steps <= max_iter:
        _, grad, H = objective(r, Q, x, p)
        H = H + mu * np.eye(x.size)
        try:
            step = np.linalg.solve(H, grad)
        except np.linalg.LinAlgError:
            step = np.full_like(x, np.nan)
        if not np.isfinite(step).all():
            if mu == 0 and np.linalg.matrix_rank(Q) < Q.shape[1]:  # structurally singular
                raise SingularLoadProblemError(
                    "the Newton Hessian is singular: rank [J_1 ... J_K] < m at this "
                    "configuration (4.36), or a load component is near zero; set eps or mu"
                )
            try:
                step = np.linalg.lstsq(H, grad, rcond=None)[0]  # numerically (large p)
            except np.linalg.LinAlgError:  # overflow in H: report, do not pretend
                break
        if grad @ step <= tol * max(v, 1e-300):
            converged = True
            break
        if steps == max_iter:
            break
        steps += 1
        a = 1.0
        while True:
            x_new = x - a * step
            v_new = v_of(x_new)
            if v_new < v or not line_search or a < 1e-8:
                break
            a *= 0.5
            shortened = True
        x, v = x_new, v_new
    return _result(problem, obj.factors(x), t0, obj.normalized, method=f"Algorithm 4.1, p = {p}",
                   iterations=steps, converged=converged, line_search=shortened)  # fmt: skip


def scalar_distribution(
    problem: LoadProblem,
    p: int = 6,
    center: float = 0.5,
    width: float = 0.02,
    tol: float = 1e-6,
    max_iter: int = 100,
) -> Distribution:
    """Algorithm 4.2 (K = 2): ``lambda_1`` scalar, the root of (4.40) by bisection.

    The search starts on ``[center - width/2, center + width/2]`` (the previous solution as the
    center) and doubles the width until the derivative (4.38) changes sign; bisection then halves
    the bracket until it is shorter than `tol`. ``iterations`` counts the bisection steps.
    ``converged`` is False when no sign change was bracketed (60 widenings) or the bracket is
    still longer than `tol` after `max_iter` steps.

    Raises:
        LoadProblemError: K != 2, or an argument out of range (``p`` an integer >= 1, ``center``
            finite, ``width`` and ``tol`` finite and > 0, ``max_iter`` an integer >= 0).
    """
    t0 = time.perf_counter()
    _check_problem(problem)
    if problem.K != 2:
        raise LoadProblemError(f"problem: Algorithm 4.2 is for K = 2 arms, got {problem.K}")
    p = _int_at_least("p", p, 1)
    center = _number("center", center, -np.inf)
    width = _number("width", width, 0.0, strict=True)
    tol = _number("tol", tol, 0.0, strict=True)
    max_iter = _int_at_least("max_iter", max_iter, 0)
    ps, Qs = problem.normalized()
    e = np.ones(problem.m)
    r = np.concatenate((ps[0], ps[1] + Qs[1] @ e))
    q = np.concatenate((Qs[0] @ e, -(Qs[1] @ e)))
    two_p = 2 * p

    def dv(lam1: float) -> float:  # (4.38) / 2p
        return float(np.sum((r + lam1 * q) ** (two_p - 1) * q))

    def brackets(lo: float, hi: float) -> bool:  # False on NaN too: never a false bracket
        return bool(dv(lo) * dv(hi) <= 0)

    lo, hi = center - width / 2, center + width / 2
    widenings = 0
    while not brackets(lo, hi) and widenings < 60:
        lo, hi = center - (center - lo) * 2, center + (hi - center) * 2
        widenings += 1
    bracketed = brackets(lo, hi)
    it = 0
    while bracketed and hi - lo > tol and it < max_iter:
        mid = 0.5 * (lo + hi)
        if dv(lo) * dv(mid) <= 0:
            hi = mid
        else:
            lo = mid
        it += 1
    lam1 = 0.5 * (lo + hi)
    lam = np.vstack((np.full(problem.m, lam1), np.full(problem.m, 1.0 - lam1)))
    done = bracketed and hi - lo <= tol
    return _result(problem, lam, t0, method=f"Algorithm 4.2, p = {p}", iterations=it,
                   converged=done, info={"widenings": widenings})  # fmt: skip


def lp_distribution(problem: LoadProblem) -> Distribution:
    """The exact problem: minimize ``|tau|_inf`` over the factors, a linear program (HiGHS)."""
    t0 = time.perf_counter()
    _check_problem(problem)
    K, m = problem.K, problem.m
    ps, Qs = problem.normalized()
    r, Q = assemble(ps, Qs, np.array([], dtype=int), np.arange(m))
    N, M = Q.shape
    # variables [x (M), t]; rows: r + Q x <= t, -(r + Q x) <= t
    A = np.block([[Q, -np.ones((N, 1))], [-Q, -np.ones((N, 1))]])
    bnd = np.concatenate((-r, r))
    c = np.zeros(M + 1)
    c[-1] = 1.0
    # linprog(c, A_ub=A, b_ub=bnd, bounds=(None, None), method="highs") without its wrapper
    x, nit = solve_lp_ub(c, A, bnd)
    if x is None:
        return Distribution(np.full((K, m), np.nan), np.full(K, np.inf), converged=False,
                            seconds=time.perf_counter() - t0, method="LP (HiGHS)")  # fmt: skip
    X = x[:M].reshape(K - 1, m)
    lam = np.vstack((X, 1.0 - X.sum(axis=0)))
    return _result(problem, lam, t0, method="LP (HiGHS)", iterations=nit)
