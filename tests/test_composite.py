"""Composite adaptation (runtime/control/composite.py) on the case study's puma4 (Section 2.3.10).

Thresholds fixed before the runs: with the prediction term off (R = 0) the composite law equals
the plain modified Slotine-Li over a closed-loop run (torques and estimates to 1e-12 relative);
with it on, V = 1/2 (s^T H s + p_tilde^T G^-1 p_tilde) never increases from one sample to the
next and falls below 1e-3 of V(0), the prediction error of the filtered regressor at the TRUE
parameters stays below 1e-3 of the filtered torque (the identity Y_f theta = tau_f, up to the
Tustin error), the least-squares gain stays positive definite and below its bound ||Gamma||_F,
and the mass is within 5 % of the truth at the end of the 1 s run; bad gains are named errors.
"""

from __future__ import annotations

import numpy as np
import pytest

from experiments import case_study_runs as cs
from experiments.common import model_for, payload_mass_unknowns, spec_for, theta_with_payload_mass
from regdyn.runtime import control as ctl
from regdyn.runtime.sim import simulate

T = 1.0


def _laws(gamma: float = 1.0, **kw):
    model = model_for(cs.ROBOT)
    unk = payload_mass_unknowns(model, 0.0)
    K = cs.LAM * np.diag(model.H(cs.trajectory()(0.0)[0], unk.theta(unk.p0)))
    common = dict(dt=1e-3, unknown=unk, bounds=(0.0, np.inf))
    plain = ctl.ModifiedSlotineLi(model, cs.LAM, K, gamma, **common)
    comp = ctl.CompositeSlotineLi(model, cs.LAM, K, gamma, 20.0, **kw, **common)
    return model, plain, comp


def _run(c):
    traj = cs.trajectory()
    return simulate(spec_for(cs.ROBOT), c, traj, T, q0=1.2 * traj(0.0)[0])


def test_prediction_off_equals_the_plain_law():
    _, plain, off = _laws(prediction=False, R=5.0, beta0=3.0)
    a, b = _run(plain), _run(off)
    for x, y in ((a.tau, b.tau), (a.p_hat, b.p_hat), (a.q, b.q)):
        assert np.allclose(x, y, rtol=1e-12, atol=1e-12 * np.abs(x).max())
    assert np.array_equal(off.G, off.Gamma)  # the gain never moved


def test_prediction_error_gain_and_estimate():
    model, plain, comp = _laws(R=10.0, beta0=2.0)
    th_true = theta_with_payload_mass(model, cs.M4_TRUE - cs.M4_LINK)
    p_true = cs.M4_TRUE - cs.M4_LINK
    errs, scale, eigs, norms, V = [], [], [], [], []
    step = comp.equations

    def spy(state, desired, wrench=None):
        _, _, s = comp.reference(state, desired)
        pt = p_true - comp.p_hat  # V = 1/2 (s^T H s + p_tilde^T G^-1 p_tilde), true H
        V.append(0.5 * s @ model.H(state.q, th_true) @ s + 0.5 * pt @ comp._Ginv @ pt)
        tau = step(state, desired, wrench)
        f = comp._filter
        Yf = f.lam * (f._W - f.W_f) + f.Y_beta_f
        errs.append(np.abs(Yf @ th_true - f.tau_f).max())
        scale.append(np.abs(f.tau_f).max())
        eigs.append(np.linalg.eigvalsh(comp.G).min())
        norms.append(np.linalg.norm(comp.G))
        return tau

    comp.equations = spy  # type: ignore[method-assign]
    r = _run(comp)
    assert max(errs) <= 1e-3 * max(scale), (max(errs), max(scale))
    assert np.all(np.diff(V) <= 0.0), np.diff(V).max()  # never increases, sample to sample
    assert V[-1] < 1e-3 * V[0]
    assert min(eigs) > 0 and max(norms) <= np.linalg.norm(comp.Gamma) * (1 + 1e-12)
    m4 = cs.M4_LINK + r.p_hat[-1, 0]
    assert abs(m4 - cs.M4_TRUE) <= 0.05 * cs.M4_TRUE, m4
    comp.reset()
    assert np.array_equal(comp.G, comp.Gamma) and comp.p_hat[0] == 0.0


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(R=-1.0), "R: expected weights >= 0"),
        (dict(R=np.nan), "R: expected weights >= 0"),
        (dict(beta0=-1.0), "beta0: expected 0 <= beta0 < 1 / dt"),
        (dict(beta0=2000.0), "beta0: expected 0 <= beta0 < 1 / dt"),
        (dict(k0=0.5), "k0: the gain bound must be >= ||Gamma|| = 1"),
    ],
)
def test_bad_gains_are_named(kw, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace("|", r"\|")):
        _laws(**kw)
    with pytest.raises(ValueError, match="lam: expected a positive"):
        model, _, _ = _laws()
        ctl.CompositeSlotineLi(model, cs.LAM, 1.0, 1.0, 0.0, dt=1e-3)
