"""experiments/natural.py's rules on its cheapest case (Section 2.3.10's arm, 2 s in the C loop):
the boxed Euclidean run leaves the physical set and diverges, and the run keeps its history up
to the divergence; the natural run stays physical at every sample; the row's checks read it."""

from __future__ import annotations

import numpy as np

from experiments import natural as nat


def test_case_study_arm_box_leaves_the_set_natural_does_not():
    case = nat.CASES["2.3.10"]
    res = nat.compare(case)
    assert res["scale"] == nat.GAMMA_LADDER[0]  # left the set at the first gain: no fallback
    assert res["eig_e"].min() < 0 and res["t_out"] < res["div_e"]  # left the set, then diverged
    assert res["euclidean"].t[-1] < res["div_e"] and res["rms_e"] == np.inf
    assert np.isnan(res["div_n"]) and res["eig_n"].min() > 0  # every sample physical
    assert np.isfinite(res["rms_n"]) and res["rms_n"] <= nat.RMS_RATIO * res["rms_e"]
