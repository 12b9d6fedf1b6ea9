"""Chapter 3 fidelity (issue 22): the baseline rules of 3.7 and 3.8, the 2-D summary, the window.

Bounded: a handful of 2 s (3.7, at most 1 kHz) and 8 s (3.8, 200 Hz) runs in the C loop.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments import ch3_fidelity as cf
from experiments import ch3_fidelity_puma as cp
from experiments import impedance as im
from experiments import puma_contact as pc

# --- 3.7: the ideal reference and the baseline rule (Fig. 3.5) -------------------------------


def _baseline37(rate: float, k_f: float) -> tuple[bool, list[float]]:
    conventional, _, _ = cf._laws(1.0 / rate)
    return cf.baseline_checks(cf._metrics(cf._run(conventional(im.M2_TRUE), k_f), k_f, im.B_CONV))


def test_ideal_is_the_virtual_trajectory_until_the_wall_then_pushes_back():
    t = np.linspace(0.0, im.T_FINAL, 2001)
    x_i, f_i = cf.ideal(1e5, im.B_CONV, t)
    free = t < 0.79  # x_v reaches the wall at t = 0.795 s
    np.testing.assert_allclose(x_i[free, 0], 1.5 * np.cos(np.pi * t[free]), atol=1e-7)
    np.testing.assert_allclose(x_i[:, 1], np.sin(np.pi * t))
    assert (f_i[free] == 0).all() and f_i.max() > 0
    # in contact the tip sits near the wall: the target stiffness K against K_f
    mid = np.abs(t - 1.0) < 0.05
    assert np.abs(x_i[mid, 0] - im.X_WALL).max() < 2 * im.DELTA * im.K / (im.K + 1e5) + 1e-4


def test_virtual_samples_are_the_sample_by_sample_reference_bit_for_bit():
    """The one-call form a C run takes (virtual.samples) against virtual(t) itself, through the
    wall segment, at the control rates of the runs (1 and 20 kHz)."""
    for dt, N in ((1e-3, 2000), (5e-5, 40000)):
        t = np.arange(N + 1) * dt
        ref = np.array([tuple(im.virtual(float(tk))) for tk in t]).transpose(1, 0, 2)
        got = np.array(im.virtual.samples(t))
        assert got.shape == (3, N + 1, 2) and np.array_equal(got, ref)
        assert (got[0, :, 0] == im.X_WALL - im.DELTA).any()  # the segment is sampled
        again = im.virtual.samples(t.copy())  # remembered: the same arrays, read-only
        assert all(a is b for a, b in zip(again, im.virtual.samples(t)))
        assert not again[0].flags.writeable


def test_tip_path_samples_are_the_sample_by_sample_reference_bit_for_bit():
    """3.8's PUMA tip path (puma_contact.tip_path): its one-call form against tip_path(t), on
    the runs' 200 Hz grid and on another one (a new grid is evaluated, not an old one reused)."""
    for dt, N in ((1.0 / 200.0, 1600), (1e-3, 8000)):
        t = np.arange(N + 1) * dt
        ref = np.array([tuple(pc.tip_path(float(tk))) for tk in t]).transpose(1, 0, 2)
        got = np.array(pc.tip_path.samples(t))
        assert got.shape == (3, N + 1, 3) and np.array_equal(got, ref)


def test_baseline37_passes_at_1khz_and_fails_a_200hz_run_against_a_stiff_wall():
    ok, values = _baseline37(1000.0, 1e5)
    assert ok and values[0] < cf.SMALL_MM
    bad, worse = _baseline37(200.0, 1e6)  # the sampled contact rings: a large force error
    assert not bad and worse[1] > cf.F_REL
    # a diverged run has no metrics: it fails every check
    lost, values = cf.baseline_checks(cf._metrics(None, 1e5, im.B_CONV))
    assert not lost and all(math.isinf(v) for v in values)


def test_a_1khz_setting_task_judges_every_row():
    out = cf.setting_task({"rate": 1000.0, "k_f": 1e4})
    assert out["baseline"] is True and out["n_claims"] == 11
    words = {out[f"claim{i}"] for i in range(out["n_claims"])}
    assert words <= {"yes", "no", "does not discriminate"}
    assert out["claim0_thesis"].startswith("Fig. 3.7")
    assert out["peak_sustained"] < out["peak_impact"]


# --- the 2-D summary --------------------------------------------------------------------------

A, B = (1.0, 5.0, 20.0), (1e4, 1e5)
KEYS = [(a, b) for a in A for b in B]
ALL = dict.fromkeys(KEYS, True)


def test_summary2_one_verdict_throughout():
    text, holds, disc = cf.summarize2(("rate", "K_f"), (A, B), dict.fromkeys(KEYS, "yes"), ALL)
    assert text == "holds for all 6 judged settings" and holds is True and disc
    text, holds, _ = cf.summarize2(("rate", "K_f"), (A, B), dict.fromkeys(KEYS, "no"), ALL)
    assert text.startswith("fails for all 6") and holds is False
    w = dict.fromkeys(KEYS, "does not discriminate")
    text, holds, disc = cf.summarize2(("rate", "K_f"), (A, B), w, ALL)
    assert holds is True and not disc


def test_summary2_depends_on_the_one_setting_that_flips_the_verdict():
    by_rate = {k: "no" if k[0] == 1.0 else "yes" for k in KEYS}
    text, holds, _ = cf.summarize2(("rate", "K_f"), (A, B), by_rate, ALL)
    assert holds is None and text == "depends on rate: yes for [5, 20]; no for 1"
    by_wall = {k: "yes" if k[1] == 1e4 else "no" for k in KEYS}
    text, _, _ = cf.summarize2(("rate", "K_f"), (A, B), by_wall, ALL, ("{:g}", "{:.0e}"))
    assert text == "depends on K_f: yes for 1e+04; no for 1e+05"
    # neither setting alone explains it: the cells are named
    mixed = {k: "yes" if k in ((1.0, 1e4), (20.0, 1e5)) else "no" for k in KEYS}
    text, holds, _ = cf.summarize2(("rate", "K_f"), (A, B), mixed, ALL)
    assert holds is None and text.startswith("depends on rate and K_f: yes for (1, 10000), (20,")


def test_summary2_judges_only_settings_that_pass_the_baseline():
    verdicts = {k: "no" if k[0] == 1.0 else "yes" for k in KEYS}
    passes = {k: k[0] != 1.0 for k in KEYS}  # the flipping cells are not judged
    text, holds, _ = cf.summarize2(("rate", "K_f"), (A, B), verdicts, passes)
    assert holds is True
    assert text == "holds for all 4 judged settings; baseline fails for (1, 10000), (1, 100000) " \
        "(not judged)"  # fmt: skip
    text, holds, _ = cf.summarize2(("rate", "K_f"), (A, B), verdicts, dict.fromkeys(KEYS, False))
    assert holds is None and text.startswith("not judged")
    with pytest.raises(ValueError, match="cover the grid"):
        cf.summarize2(("rate", "K_f"), (A, B), {KEYS[0]: "yes"}, ALL)


# --- 3.8: the contact window and the baseline rule (Figs. 3.12-3.13) --------------------------


def test_window_is_the_longest_stretch_above_eps():
    reading = np.array([0, 12, 0, 0, 30, 40, 35, 8, 50, 0, 11, 11])
    assert cp.window(reading, 10.0) == (4, 6)
    assert cp.window(reading, 45.0) == (8, 8)
    assert cp.window(reading, 60.0) is None


def test_baseline38_passes_a_light_target_inertia_and_fails_a_heavy_one():
    def base(s: float) -> tuple[bool, list[float]]:
        conventional, _, _ = cp._laws(s)
        return cp.baseline_checks(cp._run(conventional()))

    ok, values = base(0.25)
    assert ok and values[1] >= 0.9 and values[3] < 5.0
    bad, worse = base(2.0)  # the heavy target lags the path: free-motion error above 5 mm
    assert not bad and worse[3] > values[3]
    assert cp.baseline_checks(None) == (False, [0.0, 0.0, 0.0, math.inf])
