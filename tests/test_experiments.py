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
