"""Load distribution of Section 4.3: the p-norm Newton method (Algorithm 4.1, K arms), the scalar
bisection (Algorithm 4.2) and the LP reference.

* the factors sum to one per load component (4.24), for K = 2 and 3;
* gradient and Hessian (4.32)-(4.34) == central finite differences of v (4.31);
* as p grows the p-norm solution's |tau|_inf approaches the LP optimum, and never beats it;
* two identical arms under the same load share it equally; one arm twice as strong takes more;
* the threshold eps splits small components equally; bad input and a singular problem give
  clear errors; an iteration limit gives a flagged, unconverged result.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize

from regdyn.runtime.control import highs_lp
from regdyn.runtime.control.load_distribution import (
    LoadProblem,
    LoadProblemError,
    SingularLoadProblemError,
    assemble,
    lp_distribution,
    objective,
    pnorm_distribution,
    scalar_distribution,
)


def _problem(K: int = 2, m: int = 3, n: int = 3, seed: int = 0, scale_b=None) -> LoadProblem:
    rng = np.random.default_rng(seed)
    J = [rng.normal(size=(m, n)) for _ in range(K)]
    p_hat = [rng.normal(size=n) * 5 for _ in range(K)]
    b = [np.full(n, 60.0) * (1.0 if scale_b is None else scale_b[k]) for k in range(K)]
    return LoadProblem(rng.normal(size=m) * 40 + 20, J, p_hat, b)


@pytest.mark.parametrize("K", [2, 3])
def test_factors_sum_to_one_and_torques_match(K):
    pr = _problem(K=K, seed=K)
    d = pnorm_distribution(pr, p=6)
    assert d.converged
    np.testing.assert_allclose(d.lam.sum(axis=0), 1.0, atol=1e-12)
    for k, tau in enumerate(pr.torques(d.lam)):
        direct = (pr.p_hat[k] + pr.J[k].T @ (d.lam[k] * pr.f)) / pr.b[k]  # (4.22), (4.25)
        np.testing.assert_allclose(tau, direct, atol=1e-12)


def test_gradient_and_hessian_match_finite_differences():
    pr = _problem(K=3, seed=4)
    ps, Qs = pr.normalized()
    r, Q = assemble(ps, Qs, np.array([], dtype=int), np.arange(pr.m))
    x = np.random.default_rng(1).uniform(0.2, 0.6, Q.shape[1])
    v, g, H = objective(r, Q, x, 4)
    h = 1e-6
    E = np.eye(x.size)
    g_fd = np.array(
        [(objective(r, Q, x + h * e, 4)[0] - objective(r, Q, x - h * e, 4)[0]) / (2 * h) for e in E]
    )
    H_fd = np.array(
        [(objective(r, Q, x + h * e, 4)[1] - objective(r, Q, x - h * e, 4)[1]) / (2 * h) for e in E]
    )
    np.testing.assert_allclose(g, g_fd, rtol=1e-6, atol=1e-6 * np.abs(g).max())
    np.testing.assert_allclose(H, H_fd, rtol=1e-6, atol=1e-6 * np.abs(H).max())
    assert v == pytest.approx(np.sum((r + Q @ x) ** 8))


def test_large_p_approaches_the_lp_optimum():
    for seed in range(5):
        pr = _problem(seed=seed)
        lp = lp_distribution(pr)
        gaps = []
        for p in (1, 3, 8, 20):
            d = pnorm_distribution(pr, p=p, max_iter=200)
            assert d.tau_max >= lp.tau_max - 1e-9  # the LP is the true optimum
            gaps.append(d.tau_max / lp.tau_max - 1)
        assert gaps[-1] < 0.05 and gaps[-1] <= gaps[0] + 1e-12, gaps


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize("sparse", [False, True])
def test_direct_highs_call_is_linprogs_answer(sparse, fast, monkeypatch):
    """solve_lp_ub = linprog(method="highs") bit for bit (x, iterations, success), zeros in A
    (scipy's sparse conversion drops them), an infeasible and an unbounded LP included."""
    rng = np.random.default_rng(7)
    cases = []
    for _ in range(40):
        rows, n = rng.integers(2, 16), rng.integers(1, 8)
        A = rng.normal(size=(rows, n))
        if sparse:
            A[rng.random(A.shape) < 0.4] = 0.0
        cases.append((rng.normal(size=n), A, rng.normal(size=rows) + 1.0))
    cases.append((np.array([1.0]), np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0])))  # none
    cases.append((np.array([-1.0]), np.array([[-1.0]]), np.array([0.0])))  # unbounded
    if fast and not highs_lp._FAST:
        pytest.skip("this SciPy has no private HiGHS module: solve_lp_ub calls linprog")
    monkeypatch.setattr(highs_lp, "_FAST", fast)  # False: the linprog fallback
    outcomes = set()
    for c, A, b in cases:
        x, nit = highs_lp.solve_lp_ub(c, A, b)
        ref = scipy.optimize.linprog(c, A_ub=A, b_ub=b, bounds=[(None, None)] * c.size,
                                     method="highs")  # fmt: skip
        assert (x is not None) == ref.success
        if x is not None:
            assert np.array_equal(x, ref.x)
        assert nit == ref.nit
        outcomes.add(ref.success)
    assert outcomes == {True, False}


def test_symmetric_arms_share_equally_and_a_stronger_arm_takes_more():
    rng = np.random.default_rng(2)
    J, p_hat = rng.normal(size=(3, 3)), rng.normal(size=3)
    f = np.array([30.0, -50.0, 10.0])
    same = LoadProblem(f, [J, J], [p_hat, p_hat], [np.full(3, 60.0)] * 2)
    for d in (pnorm_distribution(same, p=6), scalar_distribution(same, p=6)):
        np.testing.assert_allclose(d.lam, 0.5, atol=1e-6)
    strong = LoadProblem(f, [J, J], [p_hat, p_hat], [np.full(3, 120.0), np.full(3, 60.0)])
    assert (pnorm_distribution(strong, p=6).lam[0] > 0.55).all()


def test_threshold_splits_small_components_equally():
    pr = _problem(seed=3)
    f = pr.f.copy()
    f[1] = 2.0
    pr2 = LoadProblem(f, pr.J, pr.p_hat, pr.b)
    d = pnorm_distribution(pr2, p=6, eps=5.0)
    assert d.lam[0, 1] == 0.5 and d.lam[1, 1] == 0.5
    np.testing.assert_allclose(d.lam.sum(axis=0), 1.0)


def test_scalar_algorithm_bisection_brackets_and_converges():
    pr = _problem(seed=6)
    d = scalar_distribution(pr, p=6, center=0.5, width=0.02, tol=1e-6)
    bracket = 0.02 * 2 ** d.info["widenings"]
    assert d.converged and d.iterations == int(np.ceil(np.log2(bracket / 1e-6)))
    ps, Qs = pr.normalized()
    e = np.ones(pr.m)
    r = np.concatenate((ps[0], ps[1] + Qs[1] @ e))
    q = np.concatenate((Qs[0] @ e, -(Qs[1] @ e)))
    lam1 = d.lam[0, 0]
    dv = lambda a: np.sum((r + a * q) ** 11 * q)  # noqa: E731
    assert dv(lam1 - 1e-5) * dv(lam1 + 1e-5) <= 0  # (4.40) changes sign at the answer


def test_bad_input_singular_and_unconverged():
    pr = _problem()
    with pytest.raises(ValueError, match=r"b\[1\]: torque bounds must be > 0"):
        LoadProblem(pr.f, pr.J, pr.p_hat, [pr.b[0], -pr.b[1]])
    with pytest.raises(ValueError, match="J must be"):
        LoadProblem(np.ones(4), pr.J, pr.p_hat, pr.b)
    zero_J = [np.zeros((3, 3)), np.zeros((3, 3))]
    singular = LoadProblem(pr.f, zero_J, pr.p_hat, pr.b)
    with pytest.raises(SingularLoadProblemError, match=r"rank \[J_1 ... J_K\] < m"):
        pnorm_distribution(singular, p=6)
    ok = pnorm_distribution(singular, p=6, mu=0.02)  # the H + mu I variant copes
    assert ok.converged
    d = pnorm_distribution(pr, p=10, max_iter=1)
    assert not d.converged and d.iterations == 1


# --- issue 18: bad arguments and bad data are named, never an equal split marked converged ---


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(mu=-1.0), "mu"),
        (dict(mu=float("nan")), "mu"),
        (dict(p=0), "p"),
        (dict(p=-2), "p"),
        (dict(p=2.5), "p"),
        (dict(p=True), "p"),
        (dict(eps=float("nan")), "eps"),
        (dict(eps=-1.0), "eps"),
        (dict(tol=0.0), "tol"),
        (dict(tol=float("inf")), "tol"),
        (dict(max_iter=-1), "max_iter"),
        (dict(mu="1"), "mu"),
        (dict(eps=True), "eps"),
        (dict(x0=np.full((2, 3), 0.5)), "x0"),  # K = 2: (1, 3) expected
        (dict(x0=np.full(3, 0.5)), "x0"),
        (dict(x0=np.array([[0.5, np.nan, 0.5]])), "x0"),
    ],
)
def test_pnorm_refuses_bad_arguments_naming_them(kw, name):
    with pytest.raises(LoadProblemError, match=rf"^{name}: "):
        pnorm_distribution(_problem(), **kw)


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(p=0), "p"),
        (dict(width=0.0), "width"),
        (dict(width=-0.1), "width"),
        (dict(center=float("nan")), "center"),
        (dict(tol=float("nan")), "tol"),
        (dict(max_iter=1.5), "max_iter"),
    ],
)
def test_scalar_refuses_bad_arguments_naming_them(kw, name):
    with pytest.raises(LoadProblemError, match=rf"^{name}: "):
        scalar_distribution(_problem(), **kw)


@pytest.mark.parametrize("field, k", [("p_hat", 0), ("p_hat", 1), ("J", 1), ("b", 0)])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_problem_refuses_non_finite_data_naming_the_field(field, k, bad):
    pr = _problem()
    data = {"J": list(pr.J), "p_hat": list(pr.p_hat), "b": list(pr.b)}
    a = np.array(data[field][k], dtype=float)
    a.flat[1] = bad
    data[field][k] = a
    with pytest.raises(LoadProblemError, match=rf"^{field}\[{k}\]: not finite"):
        LoadProblem(pr.f, data["J"], data["p_hat"], data["b"])


def test_a_nan_answer_is_never_converged():
    """The solvers' own guard, past the problem's checks (data altered after construction):
    a NaN in the data gives converged=False, never a NaN or an equal split marked converged."""
    pr = _problem()
    bad_p = [np.array([np.nan, 1.0, 1.0]), pr.p_hat[1]]
    object.__setattr__(pr, "p_hat", bad_p)  # what __post_init__ now refuses
    with np.errstate(invalid="ignore"):
        for d in (pnorm_distribution(pr, p=6), scalar_distribution(pr, p=6)):
            assert not d.converged, d.method


@pytest.mark.parametrize("solver", [pnorm_distribution, scalar_distribution, lp_distribution])
def test_a_problem_that_is_not_a_load_problem_is_named(solver):
    with pytest.raises(LoadProblemError, match=r"^problem: expected a LoadProblem, got dict"):
        solver({"f": [1.0]})


def test_scalar_distribution_names_k_and_nan_p_hat():
    with pytest.raises(LoadProblemError, match=r"^problem: Algorithm 4.2 is for K = 2 arms, got 3"):
        scalar_distribution(_problem(K=3))
    pr = _problem()
    with pytest.raises(LoadProblemError, match=r"^p_hat\[1\]: not finite \(nan at flat index 2\)"):
        LoadProblem(pr.f, pr.J, [pr.p_hat[0], np.array([1.0, 2.0, np.nan])], pr.b)


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(f=np.ones((3, 1))), r"^f: expected a load vector \(m,\), got shape \(3, 1\)"),
        (dict(f=["a", "b", "c"]), r"^f: expected numbers"),
        (dict(f=[1.0, np.inf, 0.0]), r"^f: not finite"),
        (dict(J=5), r"^J, p_hat, b: expected one entry per arm each"),
        (dict(b=[np.full(3, 60.0), -np.ones(3)]), r"^b\[1\]: torque bounds must be > 0"),
        (dict(J=[np.zeros((3, 3)), np.zeros((2, 3))]), r"^arm 2: J must be \(m, n\) = \(3, 3\)"),
    ],
)
def test_bad_problem_data_is_named_on_one_line(change, match):
    pr = _problem()
    data = {"f": pr.f, "J": pr.J, "p_hat": pr.p_hat, "b": pr.b, **change}
    with pytest.raises(LoadProblemError, match=match) as info:
        LoadProblem(**data)
    assert "\n" not in str(info.value)


def test_a_long_array_in_a_message_stays_on_one_line():
    n = 40  # numpy would wrap this array over several lines
    rng = np.random.default_rng(1)
    J = [rng.normal(size=(3, n)) for _ in range(2)]
    b = [np.full(n, 60.0), np.linspace(-1.0, 1.0, n)]
    with pytest.raises(LoadProblemError, match=r"^b\[1\]: torque bounds must be > 0") as info:
        LoadProblem(np.ones(3), J, [np.zeros(n)] * 2, b)
    assert "\n" not in str(info.value) and "(shape (40,))" in str(info.value)


# --- issue 22: Algorithm 4.1's objective for another minimizer (the Q-A comparison) ---


@pytest.mark.parametrize("K, eps", [(2, 0.0), (3, 0.0), (2, 25.0)])
def test_pnorm_objective_is_the_problem_newton_solves(K, eps):
    """Same v and gradient as (4.31)-(4.32), Newton's start, and its stopping measure: Newton's
    answer meets decrement <= tol, its start does not; factors sum to one."""
    from regdyn.runtime.control.load_distribution import pnorm_objective

    pr = _problem(K=K, seed=7)
    obj = pnorm_objective(pr, 6, eps)
    assert obj.free.size + obj.fixed.size == pr.m and obj.free.size > 0
    np.testing.assert_allclose(obj.x0, 1.0 / K)
    v, g = obj.value_and_gradient(obj.x0)
    v_ref, g_ref, _ = objective(obj.r, obj.Q, obj.x0, 6)
    assert v == pytest.approx(v_ref, rel=1e-14)
    np.testing.assert_allclose(g, g_ref, rtol=1e-12, atol=1e-14 * np.abs(g_ref).max())
    d = pnorm_distribution(pr, p=6, eps=eps, tol=1e-10)
    at = pnorm_objective(pr, 6, eps, d.lam[:-1])
    assert d.converged and at.decrement(at.x0) <= 1e-10 < obj.decrement(obj.x0)
    np.testing.assert_allclose(at.factors(at.x0), d.lam, atol=1e-15)
    np.testing.assert_allclose(obj.factors(obj.x0).sum(axis=0), 1.0)


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(p=0), "p"),
        (dict(eps=float("nan")), "eps"),
        (dict(x0=np.ones(3)), "x0"),
        (dict(problem={"f": 1}), "problem"),
    ],  # fmt: skip
)
def test_pnorm_objective_refuses_bad_arguments_naming_them(kw, name):
    from regdyn.runtime.control.load_distribution import pnorm_objective

    args = {"problem": _problem(), **kw}
    with pytest.raises(LoadProblemError, match=rf"^{name}: "):
        pnorm_objective(**args)


def test_a_problem_keeps_its_own_read_only_data():
    """normalized() is kept on the problem, so the problem copies its data: changing the
    caller's arrays afterwards changes neither the problem nor its answer."""
    rng = np.random.default_rng(5)
    J, p_hat = [rng.normal(size=(3, 3)) for _ in range(2)], [rng.normal(size=3) for _ in range(2)]
    b, f = [np.full(3, 60.0), np.full(3, 40.0)], np.array([30.0, -50.0, 10.0])
    pr = LoadProblem(f, J, p_hat, b)
    before = pnorm_distribution(pr, p=6).lam
    J[0][:] = 0.0
    b[1][:] = 1.0
    f[:] = 1e3
    np.testing.assert_array_equal(pnorm_distribution(pr, p=6).lam, before)
    fresh = LoadProblem([30.0, -50.0, 10.0], pr.J, pr.p_hat, pr.b)
    np.testing.assert_array_equal(pnorm_distribution(fresh, p=6).lam, before)
    with pytest.raises(ValueError, match="read-only"):
        pr.J[0][0, 0] = 1.0
