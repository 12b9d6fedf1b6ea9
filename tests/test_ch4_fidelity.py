"""Chapter 4 fidelity (issue 22): the baseline rule, the sweep summaries, the PR2 problem.

Bounded: the real sweep has 3 points on the serial scheduler; the PR2 arms are generated once
into build/pr2/ (about a minute on a clean checkout, then cached by the spec's hash).
"""

from __future__ import annotations

import numpy as np
import pytest

from experiments import ch4_fidelity as cf
from experiments import sweep as sw

# --- the baseline rule (Fig. 4.3's admissible distribution) ----------------------------------


def test_baseline_rule_rejects_an_inadmissible_setting_and_passes_the_chosen_one():
    ok, value = cf.baseline(1.0)
    assert ok and value <= 1.0
    # the control: bounds halved make every distribution inadmissible somewhere on the motion
    bad, worse = cf.baseline(0.5)
    assert not bad and worse > 1.0
    # the metric scales inversely with the bounds (same distribution problem, scaled torques)
    assert worse > value


# --- the summary logic ------------------------------------------------------------------------

GRID = [0.8, 0.9, 1.0, 1.1, 1.2]


def test_summary_holds_fails_and_does_not_discriminate_throughout():
    text, holds, disc = cf.summarize("s", GRID, ["yes"] * 5, [True] * 5)
    assert text == "holds for s = [0.8, 1.2]" and holds is True and disc
    text, holds, disc = cf.summarize("s", GRID, ["no"] * 5, [True] * 5)
    assert text == "fails for s = [0.8, 1.2]" and holds is False
    text, holds, disc = cf.summarize("s", GRID, ["does not discriminate"] * 5, [True] * 5)
    assert text.startswith("does not discriminate for") and holds is True and not disc


def test_summary_depends_names_each_verdicts_ranges():
    verdicts = ["yes", "yes", "no", "yes", "no"]
    text, holds, _ = cf.summarize("s", GRID, verdicts, [True] * 5)
    assert holds is None
    assert text == "depends on s: yes for [0.8, 0.9], 1.1; no for 1, 1.2"


def test_summary_judges_only_settings_that_pass_the_baseline():
    # a 'no' where the baseline fails is not judged: the claim holds where it is judged
    text, holds, _ = cf.summarize("s", GRID, ["no", "yes", "yes", "yes", "no"],
                                  [False, True, True, True, False])  # fmt: skip
    assert holds is True
    assert text == "holds for s = [0.9, 1.1]; baseline fails for s = 0.8, 1.2 (not judged)"
    text, holds, _ = cf.summarize("s", GRID, ["yes"] * 5, [False] * 5)
    assert holds is None and text.startswith("not judged")
    with pytest.raises(ValueError, match="differ in length"):
        cf.summarize("s", GRID, ["yes"], [True] * 5)


def test_three_point_real_sweep_summaries(tmp_path):
    path = tmp_path / "b.parquet"
    rows = cf.bound_scale_sweep((0.5, 1.0, 1.3), scheduler="serial", parquet=path)
    assert [r["scale"] for r in rows] == [0.5, 1.0, 1.3]
    assert len(sw.read_parquet(path)) == 3 and not sw.failures(rows)
    assert rows[0]["baseline"] is False and rows[1]["baseline"] is True
    claims = cf.sweep_rows(rows, "s", "scale", "{:.2f}", "check")
    n = rows[0]["n_claims"]
    assert len(claims) == n >= 7
    passes = [r["baseline"] for r in rows]
    for i, c in enumerate(claims):
        verdicts = [r[f"claim{i}"] for r in rows]
        text, holds, disc = cf.summarize("s", [r["scale"] for r in rows], verdicts, passes,
                                         "{:.2f}")  # fmt: skip
        assert c.measured.startswith(text) and c.holds == holds and c.discriminates == disc
        assert "baseline fails for s = 0.50" in c.measured
    # row 0 is Fig. 4.3's admissibility, the baseline's own check: never 'no' where it passes
    assert all(r["claim0"] != "no" for r in rows if r["baseline"])


def test_a_diverged_stiffness_setting_fails_the_baseline(monkeypatch):
    from experiments import coordination as co

    def blow_up(k_grasp: float):
        raise FloatingPointError("overflow encountered in multiply")

    monkeypatch.setattr(co, "experiment", blow_up)
    out = cf.stiffness_task({"k_grasp": 1e9})
    assert out["baseline"] is False and "FloatingPointError" in out["diverged"]
    text, holds, _ = cf.summarize("k", [1e6, 1e9], ["yes", "-"], [True, out["baseline"]])
    assert holds is True and "baseline fails for k = 1e+09" in text


# --- the PR2 problem ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pr2():
    from experiments import pr2_dual

    try:
        pr2_dual.pr2_urdf()
    except pr2_dual.Pr2Error as exc:
        pytest.skip(str(exc))
    return pr2_dual


def test_pr2_two_chains_from_the_torso_to_the_tool_frames(pr2):
    from regdyn.urdf import urdf_chain

    for side, other in (("r", "l"), ("l", "r")):
        chain = urdf_chain(pr2.pr2_urdf(), pr2.BASE, pr2.ARMS[side])
        assert len(chain.joints) == 7 and all(j.startswith(f"{side}_") for j in chain.joints)
        # torso lift, head and the other arm are locked
        assert {"torso_lift_joint", "head_pan_joint", "head_tilt_joint",
                f"{other}_shoulder_pan_joint"} <= set(chain.locked)  # fmt: skip
    with pytest.raises(pr2.Pr2Error, match="side"):
        pr2.arm_spec("x")


def test_pr2_bounds_from_efforts_and_a_static_distribution_admissible(pr2):
    import pinocchio as pin

    from regdyn.runtime.control.load_distribution import pnorm_distribution

    full = pin.buildModelFromUrdf(str(pr2.pr2_urdf()))
    mo = pr2.dual_motion(samples=1)  # the start, at rest: a static problem
    for k, side in enumerate("rl"):
        joints = [f"{side}_{j}" for j in ("shoulder_pan_joint", "shoulder_lift_joint",
                  "upper_arm_roll_joint", "elbow_flex_joint", "forearm_roll_joint",
                  "wrist_flex_joint", "wrist_roll_joint")]  # fmt: skip
        effort = [full.effortLimit[full.joints[full.getJointId(j)].idx_v] for j in joints]
        np.testing.assert_array_equal(mo.b[k], effort)
        # the arm's own torque at rest is its gravity torque
        model = pr2.load_arm(side)
        np.testing.assert_allclose(mo.p_hat[k][0], model.g(mo.q[k][0]), atol=1e-9)
    np.testing.assert_allclose(mo.f[0], [0.0, 0.0, pr2.BOX_MASS * 9.81])
    d = pnorm_distribution(mo.problem(0), p=6, eps=5.0)
    assert d.converged and d.tau_max <= 1.0
    np.testing.assert_allclose(d.lam.sum(axis=0), 1.0, atol=1e-9)  # the shares carry the load
    # the control: the efforts at a fifth make the same static problem inadmissible
    assert pnorm_distribution(mo.problem(0, scale=0.2), p=6, eps=5.0).tau_max > 1.0


def test_pr2_coordination_plant_starts_at_rest_holding_the_box(pr2):
    res, _ = pr2.coordination_run("proposed", t_final=0.02)
    f = pr2.internal_force(res)
    assert np.isfinite(f).all() and np.isfinite(res.p).all()
    # the box starts where the grippers hold it: the desired start, within the grasps' sag
    assert pr2.object_error(res)[0] < 1e-6
    with pytest.raises(pr2.Pr2Error, match="scheme"):
        pr2.scheme([], "leader-follower")


def test_bound_scale_rows_without_the_context_runs_are_the_same():
    """Off the chosen setting the sweep skips the runs that only the measured text's later parts
    report (CG cold-started, the spatial LP): its row (verdicts and first parts) is unchanged."""
    from experiments import load_sharing as ls

    full = cf._claim_metrics(ls.experiment(scale=0.9).claims)
    part = cf._claim_metrics(ls.experiment(scale=0.9, context=False).claims)
    assert full == part
