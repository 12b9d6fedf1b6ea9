"""Smoke tests of the thesis experiments (the full runs are `make figures`).

Short versions of each set-up, on the generated code, so a change that breaks `make figures`
fails CI: the case study of 2.3.10 (full 2 s, one Gamma) and 1 s of the PUMA 560 runs of 2.4.
"""

from __future__ import annotations

import numpy as np

from experiments import case_study, puma


def test_case_study_slotine_li_tracks_and_identifies():
    ctrls = case_study.controllers(3.0)
    m = case_study.metrics(case_study.run(ctrls["slotine_li"]))
    assert m["t_settle"] < 0.5  # thesis: < 0.3 s
    assert abs(m["m4_final"] - case_study.M4_TRUE) < 0.05 * case_study.M4_TRUE


def test_puma_runs_are_bounded_and_respect_torque_limits():
    for ctrl in (puma.adaptive(), puma.computed_torque(6.0), puma.pd()):
        r = puma.run(ctrl, 6.0, t_final=1.0)
        assert np.isfinite(r.q).all()
        assert np.abs(puma.err_deg(r))[r.t >= 0.5].max() < 5.0
        assert (np.abs(r.tau) <= np.asarray(puma.TAU_MAX) + 1e-9).all()


def test_impedance_runs_contact_the_wall_and_stay_bounded():
    """Section 3.7's set-up, 1.3 s (through the whole contact): the wall is hit at point a, the
    sustained force sits near the statics K K_f delta / (K + K_f), the TIRT is x_v before it."""
    from experiments import impedance as im

    r = im.run(im.conventional(im.M2_TRUE), T=1.3)
    m = im.metrics(r)
    assert abs(m.t_contact - 0.795) < 0.01 and m.t_leave < 1.3
    statics = im.K * im.K_F * im.DELTA / (im.K + im.K_F)
    hold = (r.t > 1.0) & (r.t < 1.15)
    assert np.abs(r.wrench[hold, 0] - statics).max() < 0.3 * statics
    before = r.t < m.t_contact
    assert np.array_equal(r.extra["x_t"][before], r.q_des[before])
    sensor, _ = im._sensor(m.f_sustained)
    r32 = im.run(im.algorithm32(), sensor, T=1.3)
    assert np.isfinite(r32.q).all() and im.metrics(r32).e_max < im.ACCEPTABLE_M


def test_load_sharing_along_the_planar_motion():
    """Section 4.3.4's set-up: the factors sum to one at every sample, Algorithm 4.1 is never
    better than the LP optimum, and p = 6 is admissible where the bounds' rule says it should be
    (half of 5.25 kg each is within the bounds, so 5 kg optimally shared must be)."""
    from experiments import load_sharing as ls

    mo = ls.planar_motion()
    a41 = ls.solve_along(mo, "newton", p=6, eps=15.0)
    lp = ls.solve_along(mo, "lp")
    for d, ref in zip(a41, lp):
        assert np.allclose(d.lam.sum(axis=0), 1.0)
        assert d.converged and d.tau_max >= ref.tau_max - 1e-9
    assert max(d.tau_max for d in a41) <= 1.0


def test_coordination_schemes_run_bounded():
    from experiments import coordination as co
    from regdyn.runtime.control.coordination import internal_force

    assert np.array_equal(internal_force([np.ones(6), np.ones(6)], 2), np.zeros(2))
    for name in ("proposed", "parallel"):
        arms = co._arms()
        system = co._system(arms)
        make = co.TwoLevel if name == "proposed" else co.ParallelControl
        coord = make(arms, co.MASS, co.object_path, co.DT)
        res = co.simulate_arms(system, coord, 0.2, substeps=co.SUBSTEPS)
        assert np.isfinite(res.p).all()
        sag = co.MASS * 9.81 / (2 * co.K_GRASP)
        ref = np.array([co.object_path(t).x for t in res.t])
        assert np.abs(res.p[:, :2] - ref).max() < 3 * sag  # compliance-limited, bounded
        if name == "proposed":  # one distribution per sample, finite shares
            lam = np.array(coord.log["lam"])
            assert lam.shape == (len(res.t), 2) and np.isfinite(lam).all()
