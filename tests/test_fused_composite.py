"""The fused C step of the composite law (``composite_slotine_li``) against its NumPy law.

Thresholds fixed before the runs: on the case study's puma4 (Section 2.3.10, the payload's
unknown entries of the spec adapted), the fused step equals CompositeSlotineLi's equations over
a 1 s closed-loop run, with the prediction term on and off: torques, estimates, joint
positions and the final gain G to 1e-12 relative; with it off, the fused composite equals the
fused plain modified Slotine-Li step. The C simulation loop runs the fused step with its law
state and equals the Python loop to 1e-12 (state, torques, estimates, the law state left in
the controller), plain and with noise, a velocity by difference and a torque limit. Bad input
is a named error: the law's state vector of the wrong size or not finite, adapted directions
outside the spec's unknown entries. Adapting the payload mass alone (one coordinate moving
ten entries) runs fused and equals the NumPy law to 1e-12 on both loops.
"""

from __future__ import annotations

import numpy as np
import pytest

from experiments import case_study_runs as cs
from experiments.common import model_for, payload_mass_unknowns, spec_for
from regdyn.runtime import control as ctl
from regdyn.runtime.control import JointReference, JointState
from regdyn.runtime.sim import SensorNoise, Sinusoids, simulate

TOL = 1e-12
GAMMA = 0.01  # the plain law with the 10 entries free diverges at 0.1 on this run


def _law(fused: bool, gamma: float = GAMMA, **kw) -> ctl.CompositeSlotineLi:
    model = model_for(cs.ROBOT)
    K = cs.LAM * np.diag(model.H(cs.trajectory()(0.0)[0]))
    return ctl.CompositeSlotineLi(model, cs.LAM, K, gamma, 20.0, dt=1e-3, fused=fused, **kw)


def _run(c: ctl.Controller, engine: str = "python", t_final: float = 1.0, **kw):
    traj = cs.trajectory()
    return simulate(
        spec_for(cs.ROBOT), c, traj, t_final, q0=1.2 * traj(0.0)[0], engine=engine, **kw
    )


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize("kw", [dict(R=10.0, beta0=2.0), dict(prediction=False, R=5.0)])
def test_fused_equals_numpy_over_a_run(kw):
    ref, fus = _law(False, **kw), _law(True, **kw)
    a, b = _run(ref), _run(fus)
    for nm in ("tau", "p_hat", "q"):
        assert _rel(getattr(b, nm), getattr(a, nm)) <= TOL, nm
    assert _rel(fus.G, ref.G) <= TOL
    moved = np.abs(a.p_hat[-1] - a.p_hat[0]).max()
    assert moved > 1e-3 * np.abs(a.p_hat[0]).max()  # the estimate did adapt
    if kw.get("prediction", True):
        assert not np.array_equal(ref.G, ref.Gamma)  # the gain moved
    else:
        assert np.array_equal(fus.G, fus.Gamma)
        model = model_for(cs.ROBOT)
        plain = ctl.ModifiedSlotineLi(model, cs.LAM, ref.K, GAMMA, dt=1e-3, fused=True)
        c = _run(plain)
        assert _rel(b.tau, c.tau) <= TOL and _rel(b.p_hat, c.p_hat) <= TOL
    fus.reset()  # back to the start: the same run again
    assert _rel(_run(fus).tau, b.tau) == 0.0


def test_bad_input_is_named():
    c = _law(True)
    n = c.n
    x = JointState(np.full(n, 0.3), np.zeros(n), None)
    d = JointReference(np.zeros(n), np.zeros(n), np.zeros(n))
    good = c._zc
    c._zc = good[:-1]
    with pytest.raises(
        ValueError, match=rf"step_composite_slotine_li: z_c: expected shape \({good.size},\)"
    ):
        c.step(x, d)
    c._zc = good.copy()
    c._zc[3] = np.nan
    with pytest.raises(ValueError, match="z_c: non-finite value nan at index 3"):
        c.step(x, d)
    c._zc = good
    with pytest.raises(ValueError, match="q_des: non-finite value inf at index 0"):
        c.step(x, JointReference(np.full(n, np.inf), np.zeros(n), np.zeros(n)))
    assert np.isfinite(c.step(x, d)).all()  # the state was not touched by the refusals
    model = model_for(cs.ROBOT)
    known = int(np.flatnonzero(~np.asarray(model.unknown))[0])  # a link's mass, known
    outside = ctl.Unknowns.body_masses(model.theta, [0], [float(model.theta[0])])
    assert outside.P[known] != 0
    with pytest.raises(ValueError, match=f"move theta entry {known}, not one of the spec's"):
        ctl.CompositeSlotineLi(model, cs.LAM, 1.0, 1.0, 20.0, dt=1e-3, fused=True,
                               unknown=outside)  # fmt: skip
    u = np.flatnonzero(model.unknown)  # 12 coordinates on the payload's 10 entries
    P = np.zeros((model.theta.size, 12))
    P[u[0]], P[u[1:], np.arange(9)] = 1.0, 1.0
    offset = np.where(np.asarray(model.unknown), 0.0, model.theta)
    many = ctl.Unknowns.linear(P, offset, np.zeros(12))
    ctl.CompositeSlotineLi(model, cs.LAM, 1.0, 1.0, 20.0, dt=1e-3, unknown=many)  # NumPy: fine
    with pytest.raises(ValueError, match="12 adapted coordinates for the spec's 10 unknown"):
        ctl.CompositeSlotineLi(model, cs.LAM, 1.0, 1.0, 20.0, dt=1e-3, fused=True, unknown=many)


def _payload_mass_off_centre(model) -> ctl.Unknowns:
    """The payload mass alone with its centre of mass 5-8 cm off the flange: one coordinate
    moving all ten entries [m, m c, m c c^T] of the payload, 0 kg at the start."""
    u = np.flatnonzero(model.unknown)
    ref = model.theta.copy()
    c = np.array([0.05, -0.03, 0.08])
    ref[u] = [1.0, *c, *(np.outer(c, c)[np.triu_indices(3)])]
    return ctl.Unknowns.body_masses(ref, [model.n], [0.0])


@pytest.mark.parametrize("kw", [dict(R=10.0, beta0=2.0, gamma=1.0), dict(R=10.0, beta0=0.0)])
@pytest.mark.parametrize("centre", ["on the flange", "off centre"])
def test_fused_equals_numpy_adapting_the_payload_mass_alone(kw, centre):
    """One coordinate (the payload mass) bounded at 0 kg: on the flange (experiments/
    composite.py's; it moves the payload's mass entry) and off centre (it moves all ten
    entries): the fused step (its gain in p, the directions P_u a constant) equals the NumPy
    law's information form over a 2 s run to 1e-12 relative, on the Python and the C loop."""
    model = model_for(cs.ROBOT)
    unk = payload_mass_unknowns(model, 0.0)
    if centre == "off centre":
        unk = _payload_mass_off_centre(model)
        assert np.count_nonzero(unk.P) == 10
    laws, runs = [], []
    for fused, engine in ((False, "python"), (True, "python"), (True, "c")):
        c = _law(fused, unknown=unk, bounds=(0.0, np.inf), **kw)
        laws.append(c)
        runs.append(_run(c, engine, 2.0))
    a, b, c = runs
    assert c.engine == "c"
    for nm in ("tau", "p_hat", "theta_hat", "q"):
        assert _rel(getattr(b, nm), getattr(a, nm)) <= TOL, nm
        assert _rel(getattr(c, nm), getattr(a, nm)) <= TOL, nm
    assert laws[1].G.shape == (1, 1) and _rel(laws[1].G, laws[0].G) <= TOL
    assert _rel(laws[2].G, laws[0].G) <= TOL
    assert not np.array_equal(laws[0].G, laws[0].Gamma)  # the gain moved
    assert abs(a.p_hat[-1, 0] - a.p_hat[0, 0]) > 0.1  # the mass estimate moved (kg)
    if centre == "off centre":  # the 0 kg bound acted after the start (a box on all ten entries)
        assert (a.p_hat[1:, 0] == 0.0).sum() >= 1 and (c.p_hat[1:, 0] == 0.0).sum() >= 1


FIELDS = ("q", "qd", "q_meas", "qd_meas", "tau_cmd", "tau", "theta_hat", "p_hat")


@pytest.mark.parametrize(
    "kw",
    [{}, dict(noise=SensorNoise(1e-5), velocity="difference", tau_limit=0.85)],
)
def test_c_loop_equals_python_loop(kw):
    a_law, b_law = _law(True, R=10.0, beta0=2.0), _law(True, R=10.0, beta0=2.0)
    if "tau_limit" in kw:  # clip the peaks only (a limit far below them makes a chaotic run)
        free = _run(_law(True, R=10.0, beta0=2.0), "python", 0.5)
        kw = dict(kw, tau_limit=kw["tau_limit"] * np.abs(free.tau).max(axis=0))
    a = _run(a_law, "python", 0.5, seed=4, **kw)
    b = _run(b_law, "c", 0.5, seed=4, **kw)
    assert (a.engine, b.engine) == ("python", "c")
    for nm in FIELDS:
        x, y = getattr(b, nm), getattr(a, nm)
        assert x.shape == y.shape and _rel(x, y) <= TOL, nm
    assert _rel(b_law._zc, a_law._zc) <= TOL and _rel(b_law.G, a_law.G) <= TOL
    assert _rel(b_law.theta_hat, a_law.theta_hat) <= TOL
    if "tau_limit" in kw:
        assert a.saturated.any()  # the limit acted


def test_gain_inverse_closed_form_and_ldl_equal_numpy():
    """The gain's inverse in both forms (derive/control_composite.py: closed form up to
    CLOSED_FORM_MAX unknowns, CasADi's LDL^T solve above) equals NumPy's on SPD matrices of
    condition 100 to 1e-12 relative to the inverse's largest entry."""
    from regdyn.derive.control_composite import CLOSED_FORM_MAX, inverse_function

    rng = np.random.default_rng(8)
    for d in (CLOSED_FORM_MAX, CLOSED_FORM_MAX + 1, 26):
        f = inverse_function("inv", d)
        assert f.is_a("SXFunction") == (d <= CLOSED_FORM_MAX)
        Q = np.linalg.qr(rng.normal(size=(d, d)))[0]
        S = (Q * np.logspace(-1, 1, d)) @ Q.T
        S = 0.5 * (S + S.T)
        want = np.linalg.inv(S)
        assert _rel(np.asarray(f(S).full()), want) <= TOL


def test_fused_equals_numpy_with_many_unknowns():
    """planar2_load adapts 26 entries (its gain inverse is the LDL^T solve): the fused step
    equals CompositeSlotineLi's equations over a 0.3 s closed-loop run to 1e-12 relative."""
    robot = "planar2_load"
    model = model_for(robot)
    n = model.n
    traj = Sinusoids(c=np.zeros(n), a=np.full(n, 0.5), w=np.full(n, 3.0), phi=np.zeros(n))
    runs, laws = [], []
    for fused in (False, True):
        c = ctl.CompositeSlotineLi(model, 5.0, 2.0, GAMMA, 20.0, dt=1e-3, fused=fused, R=10.0)
        laws.append(c)
        runs.append(simulate(spec_for(robot), c, traj, 0.3, q0=np.full(n, 0.2)))
    a, b = runs
    for nm in ("tau", "p_hat", "q"):
        assert _rel(getattr(b, nm), getattr(a, nm)) <= TOL, nm
    assert _rel(laws[1].G, laws[0].G) <= TOL
    assert not np.array_equal(laws[0].G, laws[0].Gamma)  # the gain moved
