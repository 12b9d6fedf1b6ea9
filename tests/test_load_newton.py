"""Algorithm 4.1 on the compiled Newton evaluation (``pnorm_distribution(..., fused=True)``,
:mod:`regdyn.runtime.control.load_newton`) against the NumPy Newton, the independent check:

* the same solution to 1e-10, with the same step count, convergence and line-search flags, on
  random loads (K = 2 and 3, m = 3 and 6, components fixed by eps or not, cold and warm starts);
* the same iterates (the answer after 0, 1, 2, ... steps) to 1e-10 plus the forward-error bound
  of the Newton solves, ``cond(H) eps |lam|`` with cond the largest along the way: two backward
  stable solves of one system agree to that and no better (a cold start's Hessian reaches a
  condition of 1e13, where the first steps differ by 1e-7 between LAPACK and the C Cholesky);
* a backtracking line search is among the cases compared;
* a singular problem raises the NumPy path's error; a bad x0 is named.
"""

from __future__ import annotations

import numpy as np
import pytest

from regdyn.runtime.control.load_distribution import (
    LoadProblem,
    LoadProblemError,
    SingularLoadProblemError,
    objective,
    pnorm_distribution,
    pnorm_objective,
)
from regdyn.runtime.control.load_newton import kernel


def _problems(K: int, m: int, n: int, seed: int, count: int = 12) -> list[LoadProblem]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        J = [rng.normal(size=(m, n)) for _ in range(K)]
        p_hat = [rng.normal(size=n) * 5 for _ in range(K)]
        b = [rng.uniform(40, 90, n) for _ in range(K)]
        f = rng.normal(size=m) * 40
        f[rng.random(m) < 0.25] *= 0.01  # some small components, fixed by eps = 1
        out.append(LoadProblem(f, J, p_hat, b))
    return out


def _same(a, b, cond: float = 0.0) -> None:
    assert a.iterations == b.iterations
    assert a.converged == b.converged and a.line_search == b.line_search
    atol = 1e-10 + cond * np.finfo(float).eps * np.abs(b.lam).max()
    np.testing.assert_allclose(a.lam, b.lam, rtol=0, atol=atol)
    np.testing.assert_allclose(a.tau_inf, b.tau_inf, rtol=1e-10, atol=atol)


def _cond(pr: LoadProblem, d, eps: float) -> float:
    """cond of the NumPy Newton Hessian at the answer `d`."""
    ob = pnorm_objective(pr, 6, eps, d.lam[:-1])
    return float(np.linalg.cond(objective(ob.r, ob.Q, ob.x0, 6)[2]))


@pytest.mark.parametrize(("K", "m", "n"), [(2, 3, 3), (3, 3, 3), (2, 6, 6)])
@pytest.mark.parametrize("eps", [0.0, 1.0])
def test_fused_newton_has_the_numpy_iterates_and_solution(K, m, n, eps):
    assert kernel((n,) * K, m, 6) is not None  # a C compiler is needed, as for regdyn.load
    shortened = 0
    for pr in _problems(K, m, n, seed=10 * K + m + int(eps)):
        ref = pnorm_distribution(pr, p=6, eps=eps)
        _same(pnorm_distribution(pr, p=6, eps=eps, fused=True), ref)
        shortened += ref.line_search
        cond = 0.0
        for it in range(min(ref.iterations, 4)):  # the iterates themselves
            kw = dict(p=6, eps=eps, max_iter=it)
            d = pnorm_distribution(pr, **kw)
            _same(pnorm_distribution(pr, fused=True, **kw), d, cond)
            cond = max(cond, _cond(pr, d, eps))
        # warm start from a perturbed answer, as along a path
        x0 = ref.lam[:-1] + 0.01
        _same(
            pnorm_distribution(pr, p=6, eps=eps, x0=x0, fused=True),
            pnorm_distribution(pr, p=6, eps=eps, x0=x0),
        )
    if (K, m, eps) == (2, 3, 0.0):
        assert shortened, "no case took the line search: the comparison does not cover it"


@pytest.mark.parametrize("p", [2, 3, 10])
def test_fused_newton_other_orders_and_mu(p):
    for pr in _problems(2, 3, 3, seed=p, count=4):
        _same(pnorm_distribution(pr, p=p, mu=0.1, fused=True), pnorm_distribution(pr, p=p, mu=0.1))


def test_fused_singular_problem_and_bad_x0_are_the_numpy_errors():
    J = [np.ones((3, 3)), np.ones((3, 3))]  # rank 1: a singular Hessian (4.36)
    pr = LoadProblem(np.array([10.0, 20.0, 30.0]), J, [np.zeros(3)] * 2, [np.full(3, 50.0)] * 2)
    with pytest.raises(SingularLoadProblemError):
        pnorm_distribution(pr, fused=True)
    ok = _problems(2, 3, 3, seed=1, count=1)[0]
    with pytest.raises(LoadProblemError, match="x0: expected shape"):
        pnorm_distribution(ok, x0=np.zeros((2, 3)), fused=True)
    with pytest.raises(LoadProblemError, match="x0: not finite"):
        pnorm_distribution(ok, x0=np.array([[np.nan, 0.0, 0.0]]), fused=True)
