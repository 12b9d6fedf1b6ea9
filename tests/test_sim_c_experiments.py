"""PD (1.2) in the C loop: ``PD(model=..., fused=True)`` runs the generated ``pd_gravity`` step
at theta = 0 (g(q, 0) = 0), so it equals the NumPy PD sample by sample and a whole run in C
equals the Python engine's run of the NumPy PD to 1e-12 (ideal and realistic plant, the
options make figures uses); a PD with gravity must differ (the check can fail)."""

from __future__ import annotations

import numpy as np
import pytest

import regdyn
from regdyn.runtime import control as ctl
from regdyn.runtime.control import JointReference, JointState
from regdyn.runtime.sim import Imperfections, RealisticPlant, SensorNoise, Sinusoids, simulate

TOL = 1e-12
GAMMA = 2.0
FIELDS = ("q", "qd", "q_meas", "qd_meas", "tau_cmd", "tau")


def _close(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(1.0, float(np.abs(b).max())))


def _pd(r, fused: bool, dt: float = 2e-3) -> ctl.PD:
    n = r.n
    Kp, Kv = np.linspace(40.0, 20.0, n), np.diag(np.linspace(8.0, 4.0, n)) + 0.3
    return ctl.PD(Kp, Kv, dt=dt, model=r, fused=fused)


def _traj(n: int) -> Sinusoids:
    return Sinusoids(c=np.zeros(n), a=np.full(n, 0.4), w=np.linspace(1.5, 2.5, n), phi=np.zeros(n))


@pytest.mark.parametrize("name", ["planar2_load", "puma560"])
def test_fused_pd_is_numpy_pd(name):
    r = regdyn.load(name)
    ref, fus = _pd(r, False), _pd(r, True)
    assert fus._fused is not None and ref._fused is None
    rng = np.random.default_rng(4)
    for _ in range(30):
        q, qd, q_des, qd_des, qdd_des = rng.normal(size=(5, r.n))
        x, d = JointState(q, qd, None), JointReference(q_des, qd_des, qdd_des)
        assert _close(fus.step(x, d), ref.step(x, d)) <= TOL


@pytest.mark.parametrize("plant", ["ideal", "realistic"])
def test_pd_run_in_c_equals_python(plant):
    """The experiments' options: torque limits, velocity by difference, noise; the realistic
    plant with its encoders, amplifier, friction, torque noise and a sample of delay."""
    r = regdyn.load("planar2_load")
    spec: object = r.spec
    kw: dict = {"velocity": "difference", "noise": SensorNoise(1e-5), "seed": 3}
    if plant == "realistic":
        im = Imperfections(
            encoder_counts=2**16, amp_time_constant=2e-3, coulomb_pos=[0.3, 0.1],
            coulomb_neg=[0.2, 0.15], stiction=1.5, torque_noise=0.01, seed=2,
        )  # fmt: skip
        kw["delay_samples"] = 1
        spec = RealisticPlant(r.spec, im)
        spec2: object = RealisticPlant(r.spec, im)
    else:
        spec2 = r.spec
    args = (_traj(r.n), 0.6)
    free = simulate(spec2, _pd(r, False), *args, engine="python", **kw)
    kw["tau_limit"] = 0.85 * np.abs(free.tau).max(axis=0)
    a = simulate(spec2, _pd(r, False), *args, engine="python", **kw)
    b = simulate(spec, _pd(r, True), *args, engine="c", **kw)
    assert (a.engine, b.engine) == ("python", "c")
    errs = {f: _close(getattr(b, f), getattr(a, f)) for f in FIELDS}
    assert max(errs.values()) <= TOL, errs
    assert np.array_equal(a.saturated, b.saturated) and a.saturated.any()
    # control: PD with gravity compensation (the same step at the spec's theta) is another run
    g = ctl.PDGravity(r, np.linspace(40.0, 20.0, r.n), np.diag(np.linspace(8.0, 4.0, r.n)) + 0.3,
                      dt=2e-3, fused=True)  # fmt: skip
    c = simulate(spec, g, *args, engine="c", **kw)
    assert _close(c.q, a.q) > 1e-6


def test_pd_fused_needs_a_model():
    with pytest.raises(ValueError, match="model"):
        ctl.PD(1.0, 1.0, n=2, fused=True)


def _bounded(r, fused: bool, bounded: bool = True) -> ctl.ModifiedSlotineLi:
    """Section 2.3.10's law: the payload mass adapted (Unknowns.body_masses, com known) from
    0 kg, bounded to [0, inf) kg."""
    unk = ctl.Unknowns.body_masses(r.theta, [r.n], [0.0], names=["m_payload"])
    return ctl.ModifiedSlotineLi(r, 6.0, 8.0, GAMMA, dt=2e-3, unknown=unk, fused=fused,
                                 bounds=(0.0, np.inf) if bounded else None)  # fmt: skip


def test_body_mass_bounds_fused_and_in_c():
    """A bound on a body's mass (theta entries offset + P m, P not a selection) is a box on
    each moved entry: the fused law and the C loop equal the NumPy law to 1e-12 over a run in
    which the bound holds the estimate at 0 kg; without the bound the estimate goes negative
    (the bound did something)."""
    r = regdyn.load("planar2_load")
    traj, kw = _traj(r.n), {"q0": np.full(r.n, 0.2)}
    a = simulate(r.spec, _bounded(r, False), traj, 0.6, engine="python", **kw)
    b = simulate(r.spec, _bounded(r, True), traj, 0.6, engine="python", **kw)
    c = simulate(r.spec, _bounded(r, True), traj, 0.6, engine="c", **kw)
    for other in (b, c):
        errs = {f: _close(getattr(other, f), getattr(a, f)) for f in (*FIELDS, "p_hat")}
        assert max(errs.values()) <= TOL, errs
    assert (a.p_hat[:, 0] >= 0).all() and (a.p_hat[:, 0] == 0).any()
    free = simulate(r.spec, _bounded(r, True, False), traj, 0.6, engine="c", **kw)
    assert free.p_hat[:, 0].min() < 0
