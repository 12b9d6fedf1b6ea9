"""Fig. 4.3's Q-A comparison (issue 22): SciPy's conjugate gradient on Algorithm 4.1's objective.

* CG stops by Newton's own rule (the first iterate with decrement <= tol) and lands on Newton's
  answer to that tolerance, on planar-motion samples and random problems (K = 2 and 3);
* a CG run short of the rule (iteration cap, SciPy's line search giving up) is flagged, never
  an answer marked converged;
* the experiment's rows are produced on a few samples, and their controls are really rejected
  (and a check widened until the control passes is reported as not discriminating);
* bad arguments are named on one line; on random problems (fuzz) a converged answer meets
  Newton's rule, never an exception.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from experiments import load_sharing as ls
from regdyn.runtime.control.load_distribution import (
    LoadProblem,
    LoadProblemError,
    objective,
    pnorm_distribution,
    pnorm_objective,
)

TOL = ls.NEWTON_TOL


def _h_dist(pr: LoadProblem, a, b, eps: float) -> float:
    """|x_a - x_b|_H / sqrt(tol v), H and v at b (what the experiment's row measures)."""
    ob = pnorm_objective(pr, 6, eps, b.lam[:-1])
    d = pnorm_objective(pr, 6, eps, a.lam[:-1]).x0 - ob.x0
    v, _, H = objective(ob.r, ob.Q, ob.x0, 6)
    return float(np.sqrt(d @ H @ d / (TOL * v)))


def _random(K: int, m: int, n: int, seed: int) -> LoadProblem:
    rng = np.random.default_rng(seed)
    J = [rng.normal(size=(m, n)) for _ in range(K)]
    return LoadProblem(rng.normal(size=m) * 40 + 20, J, [rng.normal(size=n) * 5 for _ in range(K)],
                       [np.full(n, 60.0)] * K)  # fmt: skip


@pytest.fixture(scope="module")
def motion():
    return ls.planar_motion()


@pytest.mark.parametrize("i", [45, 60, 75, 130, 150])  # two free load components (|f| > eps)
def test_cg_reaches_newtons_answer_on_planar_samples(motion, i):
    pr = motion.problem(i, ls.bounds(motion))
    nw = pnorm_distribution(pr, p=6, eps=15.0, tol=TOL)
    cg = ls.cg_distribution(pr, p=6, eps=15.0, tol=TOL)
    assert nw.converged and cg.converged and cg.iterations >= 1
    assert _h_dist(pr, cg, nw, 15.0) <= ls.SAME_SOLUTION
    np.testing.assert_allclose(cg.lam.sum(axis=0), 1.0, atol=1e-12)


def test_on_random_problems_cg_meets_the_rule_and_agrees_or_says_it_stopped_short():
    """K = 2 and 3. SciPy's CG often stops short of a 1e-10 decrement on these (its line search
    reports precision loss); then the result must say so, and where it met the rule it must be
    Newton's answer to the tolerance."""
    met = set()
    for K, m, seed in [(2, 3, 0), (2, 2, 1), (3, 3, 2), (3, 2, 3), (2, 3, 5), (2, 2, 6)]:
        pr = _random(K, m, 3, seed)
        nw = pnorm_distribution(pr, p=6, tol=TOL)
        cg = ls.cg_distribution(pr, p=6, eps=0.0, tol=TOL)
        obj = pnorm_objective(pr, 6, 0.0, cg.lam[:-1])
        assert nw.converged and cg.converged == (obj.decrement(obj.x0) <= TOL)
        if cg.converged:
            assert _h_dist(pr, cg, nw, 0.0) <= ls.SAME_SOLUTION
            met.add(K)
    assert met == {2, 3}


@pytest.mark.parametrize("i", [45, 130])
def test_cg_stops_at_the_first_iterate_meeting_newtons_rule(motion, i):
    pr = motion.problem(i, ls.bounds(motion))
    cg = ls.cg_distribution(pr, p=6, eps=15.0)
    obj = pnorm_objective(pr, 6, 15.0)
    dec = [obj.decrement(x) for x in cg.info["path"]]
    assert len(dec) == cg.iterations + 1  # the start and one per SciPy iteration
    assert all(d > TOL for d in dec[:-1]) and dec[-1] <= TOL


def test_a_start_that_meets_the_rule_takes_no_iteration(motion):
    pr = motion.problem(50, ls.bounds(motion))
    nw = pnorm_distribution(pr, p=6, eps=15.0)
    cg = ls.cg_distribution(pr, p=6, eps=15.0, x0=nw.lam[:-1])
    assert cg.converged and cg.iterations == 0 and cg.info["nfev"] == 0


def test_cg_short_of_the_rule_is_flagged_not_converged(motion):
    b = ls.bounds(motion)
    pr = motion.problem(45, b)
    capped = ls.cg_distribution(pr, p=6, eps=15.0, max_iter=1)
    assert capped.iterations == 1 and not capped.converged
    # one free variable, warm start: SciPy's line search gives up on some samples (the row's
    # "stopped short"); wherever the rule is not met the result says so
    prev = pnorm_distribution(motion.problem(3, b), p=6, eps=15.0)
    d = ls.cg_distribution(motion.problem(4, b), p=6, eps=15.0, x0=prev.lam[:-1])
    obj = pnorm_objective(motion.problem(4, b), 6, 15.0, d.lam[:-1])
    assert d.converged == (obj.decrement(obj.x0) <= TOL)


def test_the_rows_are_produced_and_their_controls_rejected(motion):
    rows, qa = ls.qa_comparison(motion, range(40, 52))
    assert len(rows) == 2
    assert set(qa["runs"]) == {"newton warm", "cg warm", "newton cold", "cg cold"}
    about30, same = rows
    assert ">= 15" in about30.check and "<= 60" in about30.check
    assert about30.discriminates and about30.control.count("(rejected)") == 2
    assert same.holds and same.discriminates and "(rejected)" in same.control
    assert all(len(v) == 12 for v in qa["runs"].values())
    # the iteration metric is what the runs give (inf where CG stopped short)
    its = [d.iterations if d.converged else np.inf for d in qa["runs"]["cg warm"]]
    assert about30.measured.startswith(f"metric = {np.median(its):.4g} / ")


def test_without_cold_cg_the_judged_parts_are_the_same(motion):
    """The bound-scale sweep skips CG cold-started off the chosen setting: every check, verdict,
    control and the measured text's first part (what the sweep keeps) stay as with it."""
    full, _ = ls.qa_comparison(motion, range(40, 52))
    part, qa = ls.qa_comparison(motion, range(40, 52), cold_cg=False)
    assert "cg cold" not in qa["runs"] and "cold start: not run" in part[0].measured
    for a, b in zip(full, part, strict=True):
        assert (a.thesis, a.check, a.control, a.holds, a.discriminates) == (
            b.thesis, b.check, b.control, b.holds, b.discriminates)  # fmt: skip
        assert a.measured.split(";")[0] == b.measured.split(";")[0]


def test_a_check_wide_enough_for_newton_does_not_discriminate(motion, monkeypatch):
    """The control is live: widen 'about 30' to include Newton's count and the row must say so."""
    monkeypatch.setattr(ls, "ABOUT_30", (0.0, 60.0))
    about30, _ = ls.qa_comparison(motion, range(40, 46))[0]
    assert not about30.discriminates and "(passes)" in about30.control


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(tol=0.0), "tol"),
        (dict(tol=float("nan")), "tol"),
        (dict(tol="1e-10"), "tol"),
        (dict(max_iter=-1), "max_iter"),
        (dict(max_iter=2.0), "max_iter"),
        (dict(max_iter=True), "max_iter"),
        (dict(p=0), "p"),
        (dict(eps=-1.0), "eps"),
        (dict(x0=np.full((2, 3), 0.5)), "x0"),
    ],
)
def test_cg_refuses_bad_arguments_naming_them(kw, name):
    with pytest.raises(LoadProblemError, match=rf"^{name}: ") as info:
        ls.cg_distribution(_random(2, 3, 3, 0), **kw)
    assert "\n" not in str(info.value)


_PROBLEMS = dict(
    K=st.integers(2, 3),
    m=st.integers(1, 3),
    n=st.integers(1, 4),
    seed=st.integers(0, 2**16),
    scale=st.sampled_from([1e-3, 1.0, 1e3]),
    eps=st.sampled_from([0.0, 15.0]),
)


def _cg_flagged_or_right(K, m, n, seed, scale, eps):
    rng = np.random.default_rng(seed)
    J = [rng.normal(size=(m, n)) * scale for _ in range(K)]
    pr = LoadProblem(rng.normal(size=m) * 40, J, [rng.normal(size=n) for _ in range(K)],
                     [rng.uniform(0.1, 100.0, n) for _ in range(K)])  # fmt: skip
    d = ls.cg_distribution(pr, p=6, eps=eps, max_iter=200)
    np.testing.assert_allclose(d.lam.sum(axis=0), 1.0, atol=1e-9)
    if d.converged:  # a converged answer meets Newton's rule
        obj = pnorm_objective(pr, 6, eps, d.lam[:-1])
        assert obj.free.size == 0 or obj.decrement(obj.x0) <= TOL


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**_PROBLEMS)
def test_fuzz_cg_meets_newtons_rule_or_says_it_did_not(K, m, n, seed, scale, eps):
    _cg_flagged_or_right(K, m, n, seed, scale, eps)


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**_PROBLEMS)
def test_fuzz_cg_many_problems(K, m, n, seed, scale, eps):
    _cg_flagged_or_right(K, m, n, seed, scale, eps)
