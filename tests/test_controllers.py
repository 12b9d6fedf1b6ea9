"""Closed-loop physics of the controllers (runtime/control/) on the simulated plant.

The plant (runtime/sim/) is Pinocchio's forward dynamics of the spec; the controllers see
the dynamics through the generated code (`regdyn.load`) and, as a cross-check independent of the
code generator, through the Pinocchio-backed reference model (tests/reference_model.py). Short
horizons and small robots keep the file fast.

What is asserted is physics, not snapshots:

* computed torque with exact parameters follows the linear error dynamics (1.12) and drives the
  error to ~0;
* PD without gravity compensation settles at the fixed point ``q = q_des - Kp^-1 g(q)``
  (Section 1.1.1), PD with gravity compensation (1.8) at q_des;
* the Lyapunov function (1.37)/(2.113) ``V = 1/2 (s^T H s + p~^T Gamma^-1 p~)`` never increases
  and its decrease matches the integral of the predicted V_dot: -s^T K s (1.39),
  -s^T (K - C_bar) s (2.114), -s^T (lam H - C_bar) s (2.116);
* estimates converge on an exciting trajectory (every adaptive law, Craig with measured and with
  filtered-difference accelerations), and follow a payload change;
* applied torques respect the limits under saturation;
* bad gains are rejected with messages naming the gain.
"""

from __future__ import annotations

import numpy as np
import pytest
from reference_model import reference_model
from scipy.optimize import fsolve

import regdyn
from regdyn.runtime import control as ctl
from regdyn.runtime.control import JointReference, JointState
from regdyn.runtime.recursive_model import RecursiveModel
from regdyn.runtime.sim import (
    Constant,
    PayloadChange,
    PinocchioPlant,
    SensorNoise,
    SimResult,
    Sinusoids,
    simulate,
)


def _recursive(name: str) -> RecursiveModel:
    """Algorithm 2.1 as the controllers' model: no generated code."""
    return RecursiveModel(regdyn.load(name).spec)


BACKENDS = {"generated": regdyn.load, "reference": reference_model, "recursive": _recursive}


@pytest.fixture(scope="module", params=list(BACKENDS))
def puma3(request):
    return BACKENDS[request.param]("puma3_planar")


@pytest.fixture(scope="module", params=list(BACKENDS))
def planar2(request):
    return BACKENDS[request.param]("planar2_pointmass")


def _exciting(n: int, amp: float = 0.6) -> Sinusoids:
    """Incommensurate sinusoids about a non-singular posture."""
    w = np.array([2.1, 3.3, 1.7, 2.9, 1.3, 3.7])[:n]
    return Sinusoids(c=np.full(n, 0.3), a=np.full(n, amp), w=w, phi=np.arange(n) * 0.7)


# -------------------------------------------------------------------------------------------
# computed torque and PD


def test_computed_torque_follows_linear_error_dynamics(puma3):
    """Exact parameters: (1.12) holds, and the residual error is the zero-order hold's, O(dt)."""
    n = puma3.n
    omega = 15.0
    Kp, Kv = ctl.critically_damped(omega, n)
    traj = _exciting(n)
    e0 = np.array([0.1, -0.08, 0.05])
    residual = []
    for dt in (1e-3, 5e-4):
        ct = ctl.ComputedTorque(puma3, Kp, Kv, dt=dt)
        r = simulate(puma3.spec, ct, traj, 1.0, q0=traj(0.0)[0] + e0, qd0=traj(0.0)[1])
        # (1.12) with (1.13): q_tilde(t) = q_tilde(0) (1 + omega t) exp(-omega t)
        pred = np.outer((1 + omega * r.t) * np.exp(-omega * r.t), e0)
        assert np.abs(r.q_tilde - pred).max() < 5e-3 * np.abs(e0).max()
        residual.append(np.abs(r.q_tilde[r.t > 0.8]).max())
    assert residual[1] < 1e-3 * np.abs(e0).max()
    assert 1.6 < residual[0] / residual[1] < 2.4  # -> 0 in the continuous-time limit


def test_pd_settles_with_gravity_offset(planar2):
    n = planar2.n
    Kp = np.array([200.0, 80.0])
    Kv = np.array([30.0, 10.0])
    q_des = np.array([0.4, 0.6])
    pd = ctl.PD(Kp, Kv, dt=0.005)
    r = simulate(planar2.spec, pd, Constant(q_des), 10.0, q0=np.zeros(n))
    plant = PinocchioPlant(planar2.spec)
    # equilibrium of (1.1) under (1.2): Kp (q_des - q) = g(q), i.e. offset Kp^-1 g(q)
    q_star = fsolve(lambda q: Kp * (q_des - q) - plant.g(q), q_des, xtol=1e-13)
    offset = q_des - q_star
    assert np.abs(offset).min() > 0.05  # the offset is not negligible
    np.testing.assert_allclose(r.q[-1], q_star, atol=1e-6)
    np.testing.assert_allclose(
        q_des - r.q[-1], np.linalg.solve(np.diag(Kp), plant.g(r.q[-1])), atol=1e-6
    )
    # with gravity compensation (1.8) the offset vanishes
    pdg = ctl.PDGravity(planar2, Kp, Kv, dt=0.005)
    r = simulate(planar2.spec, pdg, Constant(q_des), 10.0, q0=np.zeros(n))
    np.testing.assert_allclose(r.q[-1], q_des, atol=1e-6)


def test_quasi_computed_torque_is_computed_torque_at_exact_parameters(puma3):
    """(2.118)-(2.119): with theta_hat = theta, the torque equals CT with Kp = lam^2, Kv = 2 lam;
    and the modified Slotine-Li with K = lam H equals the quasi-CT torque."""
    n, lam = puma3.n, 7.0
    rng = np.random.default_rng(1)
    Kp, Kv = ctl.critically_damped(lam, n)
    ct = ctl.ComputedTorque(puma3, Kp, Kv)
    qct = ctl.QuasiComputedTorque(puma3, lam, Gamma=1.0, unknown=puma3.unknown)
    for _ in range(5):
        q, qd, q_des, qd_des, qdd_des = rng.normal(size=(5, n))
        x, ref = JointState(q, qd), JointReference(q_des, qd_des, qdd_des)
        t_ct = ct.step(x, ref)
        np.testing.assert_allclose(qct.step(x, ref), t_ct, atol=1e-10)
        qct.reset()
        msl = ctl.ModifiedSlotineLi(puma3, lam, lam * puma3.H(q), Gamma=1.0)
        np.testing.assert_allclose(msl.step(x, ref), t_ct, atol=1e-10)


# -------------------------------------------------------------------------------------------
# Lyapunov functions


def _lyapunov_run(model, ctrl, p_true, T=0.5, dt=5e-4):
    traj = _exciting(model.n, 0.5)
    q0 = traj(0.0)[0] + np.array([0.2, -0.2, 0.1])
    r = simulate(model.spec, ctrl, traj, T, q0=q0, dt_sim=dt)
    plant = PinocchioPlant(model.spec)
    H = np.array([plant.H(q) for q in r.q])
    s = (r.qd - r.qd_des) + r.q_tilde @ ctrl.Lambda.T
    pt = p_true - r.p_hat
    V = 0.5 * (
        np.einsum("ki,kij,kj->k", s, H, s)
        + np.einsum("ki,ij,kj->k", pt, np.linalg.inv(ctrl.Gamma), pt)
    )
    return r, H, s, V


LYAPUNOV_CASES = {
    "slotine_li (1.39)": lambda m, u: ctl.SlotineLi(m, 5.0, 20.0, Gamma=2.0, dt=5e-4, unknown=u),
    "modified (2.114)": lambda m, u: ctl.ModifiedSlotineLi(
        m, 5.0, 20.0, Gamma=2.0, dt=5e-4, unknown=u
    ),
    "quasi_ct (2.116)": lambda m, u: ctl.QuasiComputedTorque(m, 5.0, Gamma=2.0, dt=5e-4, unknown=u),
}


@pytest.mark.parametrize("case", sorted(LYAPUNOV_CASES))
def test_lyapunov_function_does_not_increase(puma3, case):
    unk = ctl.Unknowns.body_masses(puma3.theta, [1, 2], [4.0, 2.0])  # true 5.8, 1.25 kg
    p_true = np.array([5.8, 1.25])
    ctrl = LYAPUNOV_CASES[case](puma3, unk)
    r, H, s, V = _lyapunov_run(puma3, ctrl, p_true)
    assert V[-1] < 0.5 * V[0]
    assert np.diff(V).max() <= 1e-7 * V[0]  # non-increasing up to the sampling error
    # the decrease equals the integral of the predicted V_dot (continuous-time limit)
    if isinstance(ctrl, ctl.SlotineLi):
        M = np.broadcast_to(ctrl.K, H.shape)
    else:
        Cb = np.array([puma3.C(q, qd) for q, qd in zip(r.q, r.qd)])
        Cb = 0.5 * (Cb + Cb.transpose(0, 2, 1))
        K = ctrl.lam * H if isinstance(ctrl, ctl.QuasiComputedTorque) else ctrl.K
        M = K - Cb
    vdot = -np.einsum("ki,kij,kj->k", s, M, s)
    assert vdot.max() < 0
    predicted = np.sum(0.5 * (vdot[1:] + vdot[:-1]) * np.diff(r.t))
    assert V[-1] - V[0] == pytest.approx(predicted, rel=0.01)


# -------------------------------------------------------------------------------------------
# parameter convergence


ADAPTIVE = {
    "slotine_li": lambda m, u, dt: ctl.SlotineLi(m, 8.0, 10.0, Gamma=2.0, dt=dt, unknown=u),
    "modified": lambda m, u, dt: ctl.ModifiedSlotineLi(m, 8.0, 10.0, Gamma=2.0, dt=dt, unknown=u),
    "quasi_ct": lambda m, u, dt: ctl.QuasiComputedTorque(m, 8.0, Gamma=2.0, dt=dt, unknown=u),
    "craig": lambda m, u, dt: ctl.Craig(m, 64.0, 16.0, 8.0, Gamma=2.0, dt=dt, unknown=u),
    "craig_filtered_qdd": lambda m, u, dt: ctl.Craig(
        m, 64.0, 16.0, 8.0, Gamma=2.0, dt=dt, unknown=u, qdd_source="filtered", qdd_filter_tc=0.01
    ),
}


@pytest.mark.parametrize("name", sorted(ADAPTIVE))
def test_estimates_converge_on_exciting_trajectory(planar2, name):
    """Both link masses start 50% / 100% off; the exciting motion identifies them."""
    true = np.array([2.0, 1.0])  # link masses of planar2_pointmass (kg)
    unk = ctl.Unknowns.body_masses(planar2.theta, [0, 1], [1.0, 2.0])
    ctrl = ADAPTIVE[name](planar2, unk, 0.002)
    traj = _exciting(2, 0.8)
    r = simulate(planar2.spec, ctrl, traj, 5.0, qd0=traj(0.0)[1])
    late = r.t > 4.0
    # the zero-order hold leaves a small fluctuation (~1%) about the true values
    assert np.abs(r.p_hat[late].mean(axis=0) - true).max() < 0.02 * true.min(), (name, r.p_hat[-1])
    assert np.abs(r.p_hat[late] - true).max() < 0.05 * true.min()
    assert np.abs(r.q_tilde[late]).max() < 1e-3


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_estimate_follows_payload_change(backend):
    model = BACKENDS[backend]("planar2_load")  # payload 0.5 kg at 0.6 m
    unk = ctl.Unknowns.body_masses(model.theta, [2], [0.5], names=["m_payload"])
    ctrl = ctl.QuasiComputedTorque(model, 10.0, Gamma=5.0, dt=0.002, unknown=unk)
    heavy = {"mass": 1.5, "com": [0.6, 0, 0], "inertia": [0] * 6}
    traj = _exciting(2, 0.8)
    changes = [PayloadChange(2.0, heavy)]
    r = simulate(model.spec, ctrl, traj, 5.0, qd0=traj(0.0)[1], payload_changes=changes)
    assert r.payload_mass[r.t < 2.0].max() == pytest.approx(0.5)
    assert r.payload_mass[-1] == pytest.approx(1.5)
    assert abs(r.p_hat[np.searchsorted(r.t, 1.99), 0] - 0.5) < 0.02
    assert abs(r.p_hat[-1, 0] - 1.5) < 0.03


def test_physical_bounds_keep_mass_nonnegative(planar2):
    """Start at 0 kg with a large initial error: without bounds the estimate goes negative."""
    unk = ctl.Unknowns.body_masses(planar2.theta, [1], [0.0])
    lo, hi = ctl.physical_bounds(unk.names)
    assert lo[0] == 0.0 and hi[0] == np.inf
    traj = _exciting(2, 0.8)
    free = ctl.SlotineLi(planar2, 8.0, 10.0, Gamma=20.0, dt=0.002, unknown=unk)
    boxed = ctl.SlotineLi(planar2, 8.0, 10.0, Gamma=20.0, dt=0.002, unknown=unk, bounds=(lo, hi))
    r_free = simulate(planar2.spec, free, traj, 1.0, q0=traj(0)[0] + 0.3)
    r_box = simulate(planar2.spec, boxed, traj, 1.0, q0=traj(0)[0] + 0.3)
    assert r_free.p_hat.min() < 0
    assert r_box.p_hat.min() >= 0


# -------------------------------------------------------------------------------------------
# simulation features


def test_torques_respect_limits_under_saturation(puma3):
    n = puma3.n
    limit = np.array([40.0, 20.0, 5.0])
    pd = ctl.PD(np.full(n, 2000.0), np.full(n, 100.0), dt=0.005)
    r = simulate(puma3.spec, pd, _exciting(n), 1.0, q0=np.zeros(n), tau_limit=limit)
    assert (np.abs(r.tau) <= limit).all()
    assert r.saturated.any(axis=0).all()  # every joint hit its limit
    assert (np.abs(r.tau_cmd) > limit).any()
    np.testing.assert_array_equal(r.tau, np.clip(r.tau_cmd, -limit, limit))


def test_digital_control_zero_order_hold_and_options(planar2, tmp_path):
    """The torque is constant between samples; noise is seeded; results round-trip."""
    n = planar2.n
    Kp, Kv = ctl.critically_damped(10.0, n)
    ct = ctl.ComputedTorque(planar2, Kp, Kv, dt=0.01)
    kw = dict(noise=SensorNoise(q_std=1e-3, qd_std=1e-2), seed=3)
    r1 = simulate(planar2.spec, ct, _exciting(n), 0.3, **kw)
    r2 = simulate(planar2.spec, ct, _exciting(n), 0.3, **kw)
    np.testing.assert_array_equal(r1.q, r2.q)
    assert r1.dt_sim < r1.dt_control and len(r1.t) == 31
    assert np.abs(r1.q_meas - r1.q).max() > 0
    rd = simulate(planar2.spec, ct, _exciting(n), 0.3, velocity="difference", delay_samples=1)
    np.testing.assert_allclose(rd.qd_meas[1:], np.diff(rd.q_meas, axis=0) / 0.01)
    np.testing.assert_array_equal(rd.tau[1:], rd.tau_cmd[:-1])
    r1.save(tmp_path / "run.npz")
    back = SimResult.load(tmp_path / "run.npz")
    np.testing.assert_array_equal(back.tau, r1.tau)
    assert back.controller == "ComputedTorque" and back.dt_control == 0.01


# -------------------------------------------------------------------------------------------
# gains


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda m: ctl.PD(-1.0, 1.0, n=2), r"Kp: must be positive"),
        (lambda m: ctl.PD([10.0, 0.0], 1.0), r"Kp: diagonal entries must be positive.*Kp\[1\] = 0"),
        (lambda m: ctl.PD(1.0, [[1.0, 2.0], [0.0, 1.0]]), r"Kv: must be symmetric"),
        (lambda m: ctl.PD(1.0, [[1.0, 2.0], [2.0, 1.0]]), r"Kv: must be positive definite"),
        (lambda m: ctl.PD([1.0, 2.0, 3.0], 1.0, n=2), r"Kp: expected a scalar, shape \(2,\)"),
        (lambda m: ctl.PD(1.0, np.nan, n=2), r"Kv: non-finite"),
        (lambda m: ctl.PD(1.0, 1.0, n=2, dt=0.0), r"dt: sample time must be positive"),
        (lambda m: ctl.ComputedTorque(m, [1.0, -2.0], 1.0), r"Kp"),
        (
            lambda m: ctl.Craig(m, 100.0, 20.0, [5.0, 20.0], 1.0),
            r"Psi: psi_2 = 20.*kv_j = 20.*(1\.21)",
        ),
        (lambda m: ctl.Craig(m, 100.0, 20.0, 0.0, 1.0), r"Psi: must be positive"),
        (
            lambda m: ctl.Craig(m, [[100.0, 1.0], [1.0, 100.0]], 20.0, 5.0, 1.0),
            r"Kp: must be diagonal",
        ),
        (lambda m: ctl.SlotineLi(m, 5.0, -1.0, 1.0), r"K: must be positive"),
        (lambda m: ctl.SlotineLi(m, 0.0, 1.0, 1.0), r"Lambda: must be positive"),
        (lambda m: ctl.ModifiedSlotineLi(m, 5.0, 1.0, -1.0), r"Gamma: must be positive"),
        (lambda m: ctl.QuasiComputedTorque(m, [5.0, 6.0], 1.0), r"lam: .*Lambda = lam I"),
        (lambda m: ctl.QuasiComputedTorque(m, 5.0, np.ones(3)), r"Gamma: expected a scalar"),
    ],
)
def test_bad_gains_are_rejected(planar2, make, match):
    with pytest.raises(ValueError, match=match):
        make(planar2)


def test_craig_needs_acceleration(planar2):
    ctrl = ctl.Craig(planar2, 100.0, 20.0, 5.0, 1.0)
    z = np.zeros(2)
    with pytest.raises(ValueError, match="qdd: Craig's update"):
        ctrl.step(JointState(z, z), JointReference(z, z, z))
