"""Chapter 3: task space, target impedance, TIRT, Hogan's law and the adaptive Algorithms 3.1, 3.2.

Identities at random states (generated code, 2-DOF point-mass arm of 3.7 and the 3-DOF PUMA of
3.8 with task rows [x, y, rz]):

* ``Y_c = J^-T Y(q, qd, qdd)``: ``Y_c theta == H_x xdd + C_x xd + g_x + f_x`` with H_x, C_x of (3.2)
  built from H, C, J, Jdot;
* (3.5) (mobility tensor) == (3.6) with the corrected (3.7); the printed (3.7) is not, for M != I;
* Appendix B's (P, Q) solve (3.16); the TIRT's exact sample update == an ODE solution.

Closed loop on the Pinocchio plant with a stiff wall: the end point obeys the target impedance
(3.3) to the sampling accuracy, the TIRT equals the virtual trajectory in free motion, the
sustained contact force matches the statics ``K K_f delta / (K + K_f)``; Algorithm 3.2's Lyapunov
function does not increase without noise; bad input gives clear errors.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import regdyn
from regdyn.runtime import control as ctl
from regdyn.runtime.control import JointState, TaskReference
from regdyn.runtime.sim import ForceSensor, PinocchioPlant, Wall, simulate

RTOL = 1e-9


@pytest.fixture(scope="module")
def arm2():
    r = regdyn.load("planar2_pointmass")
    return r, ctl.TaskSpace(r, ("x", "y"))


@pytest.fixture(scope="module")
def puma3():
    r = regdyn.load("puma3_planar")
    return r, ctl.TaskSpace(r, ("x", "y", "rz"))


def _state(n: int, seed: int):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.2, 1.2, n) + np.r_[0.0, 0.8, np.zeros(n - 2)]  # away from q2 = 0
    return q, rng.uniform(-1, 1, n), rng.uniform(-3, 3, n)


def _close(a, b, what, rtol=RTOL):
    a, b = np.asarray(a), np.asarray(b)
    scale = max(1.0, float(np.abs(b).max()))
    assert np.abs(a - b).max() <= rtol * scale, f"{what}: {np.abs(a - b).max():.3e}"


@pytest.mark.parametrize("which", ["arm2", "puma3"])
def test_task_regressor_identity(which, request):
    """(3.13): J^-T Y(q, qd, qdd) theta == H_x xdd + C_x xd + g_x + f_x, (3.2) term by term."""
    r, task = request.getfixturevalue(which)
    for k in range(10):
        q, qd, qdd = _state(r.n, k)
        th = r.theta * np.linspace(0.7, 1.3, r.theta.size)
        J, Jd = task.J(q), task.Jdot(q, qd)
        Ji = np.linalg.inv(J)
        H, C = r.H(q, th), r.C(q, qd, th)
        gf = r.tau(q, qd, np.zeros(r.n), th) - C @ qd  # g + f
        Hx = Ji.T @ H @ Ji
        Cx = Ji.T @ (C - H @ Ji @ Jd) @ Ji
        xd, xdd = J @ qd, J @ qdd + Jd @ qd
        Yc = np.linalg.solve(J.T, r.Y(q, qd, qdd))
        _close(Yc @ th, Hx @ xdd + Cx @ xd + Ji.T @ gf, f"state {k}")
        _close(task.Jdot(q, qd) @ qd, r.Jdot_qd(q, qd)[task.index], f"state {k}: Jdot qd")


def test_hogan_law_two_forms_agree(puma3):
    """(3.5) with W = J H^-1 J^T equals (3.6) with qdd* = J^-1 (xdd* - Jdot qd); the printed
    (3.7), ``- Jdot qd`` without M, does not when M != I."""
    r, task = puma3
    imp = ctl.TargetImpedance([2.0, 3.0, 0.5], [120.0, 150.0, 20.0], [4000.0, 3000.0, 200.0], 3)
    a = ctl.ConventionalImpedance(r, task, imp, 1e-3, form="regressor")
    b = ctl.ConventionalImpedance(r, task, imp, 1e-3, form="mobility")
    for k in range(10):
        q, qd, _ = _state(3, 10 + k)
        x, xd, J, _, jdqd = task.state(q, qd)
        rng = np.random.default_rng(k)
        ref = TaskReference(x + 0.01 * rng.normal(size=3), xd + 0.1 * rng.normal(size=3),
                            rng.normal(size=3))  # fmt: skip
        w = np.r_[rng.normal(size=3) * 30, 0, 0, 4.0]
        ta, tb = a.step(JointState(q, qd), ref, w), b.step(JointState(q, qd), ref, w)
        _close(ta, tb, f"state {k}")
        # the print's (3.7): K(x_v - x) + B(xd_v - xd) + M xdd_v - Jdot qd - F, all over M J
        F = -w[task.index]
        bracket = imp.K @ (ref.x - x) + imp.B @ (ref.xd - xd) + imp.M @ ref.xdd - jdqd - F
        printed = r.Y(q, qd, np.linalg.solve(imp.M @ J, bracket)) @ r.theta + J.T @ F
        # differs by H J^-1 (I - M^-1) Jdot qd
        gap = r.H(q) @ np.linalg.solve(J, (np.eye(3) - imp.M_inv) @ jdqd)
        _close(printed - ta, gap, f"state {k}: print - corrected", rtol=1e-8)
        assert np.abs(gap).max() > 1e-5 * np.abs(ta).max()  # a real gap, far above rounding


def test_spr_pair_solves_3_16():
    for k_n, b_n, psi in ((2000.0, 170.0, 50.0), (10.0, 3.0, 2.9), (1.0, 1.0, 1e-3)):
        P, Q = ctl.spr_pair(k_n, b_n, psi)
        A = np.array([[0.0, 1.0], [-k_n, -b_n]])
        np.testing.assert_allclose(A.T @ P + P @ A, -Q, atol=1e-9 * k_n)
        np.testing.assert_allclose(P @ [0.0, 1.0], [psi, 1.0])
        assert np.linalg.eigvalsh(P).min() > 0 and np.diag(Q).min() > 0


def test_tirt_exact_sample_update():
    """(3.8) over samples of held force == an accurate ODE solution; no force: x_t = x_v."""
    imp = ctl.TargetImpedance(2.0, 2 * np.sqrt(2 * 4000.0), 4000.0, 2)
    dt = 2e-3
    tirt = ctl.TIRT(imp, dt)
    rng = np.random.default_rng(3)
    forces = rng.normal(size=(50, 2)) * 20

    def rhs(t, y):
        F = forces[min(int(t / dt + 1e-9), 49)]
        z, zd = y[:2], y[2:]
        return np.r_[zd, (-F - imp.B @ zd - imp.K @ z) / 2.0]

    sol = solve_ivp(rhs, (0, 50 * dt), np.zeros(4), max_step=dt / 50, rtol=1e-11, atol=1e-13,
                    t_eval=np.arange(51) * dt)  # fmt: skip
    zs = [tirt.z.copy()]
    for F in forces:
        tirt.advance(F)
        zs.append(tirt.z.copy())
    np.testing.assert_allclose(np.array(zs), sol.y.T, atol=1e-9 * np.abs(sol.y).max())
    tirt.reset()
    ref = TaskReference(np.ones(2), np.zeros(2), np.zeros(2))
    for _ in range(5):
        assert np.array_equal(tirt.at(ref, np.zeros(2)).x, ref.x)
        tirt.advance(np.zeros(2))


def _ellipse(t: float) -> TaskReference:
    c, s = np.cos(np.pi * t), np.sin(np.pi * t)
    return TaskReference(np.array([1.5 * c, s]), np.pi * np.array([-1.5 * s, c]),
                         -np.pi**2 * np.array([1.5 * c, s]))  # fmt: skip


def test_free_motion_tracks_virtual_trajectory_and_tirt_equals_it(arm2):
    r, task = arm2
    imp = ctl.TargetImpedance(2.0, 2 * np.sqrt(2 * 4000.0), 4000.0, 2)
    ctrl = ctl.ConventionalImpedance(r, task, imp, 1e-3)
    q0 = np.array([-0.7227, 1.4454])  # tool at (1.5, 0): x = cos q1 + cos(q1 + q2)
    res = simulate(
        r.spec, ctrl, _ellipse, 0.5, q0=q0, qd0=np.linalg.solve(task.J(q0), _ellipse(0).xd)
    )
    x, x_t = res.extra["x"], res.extra["x_t"]
    np.testing.assert_array_equal(x_t, res.q_des)  # no force: the TIRT is x_v
    assert np.abs(x - x_t).max() < 2e-3


def _wall_run(r, task, ctrl, x_wall, delta, T=1.0, sensor=None):
    """Press into a wall at x = x_wall (normal +x) with the virtual point delta beyond it."""
    plant = PinocchioPlant(r.spec)
    wall = Wall([x_wall, 0, 0], [1, 0, 0], K_f=1e5)
    target = np.array([x_wall - delta, 0.5])
    ref = lambda t: TaskReference(target, np.zeros(2), np.zeros(2))  # noqa: E731
    # start at rest touching the wall
    q0 = np.array([0.3, 1.2])
    for _ in range(50):  # Newton on the tool position
        x = task.x(q0)
        q0 = q0 + np.linalg.solve(task.J(q0), np.array([x_wall, 0.5]) - x)
    return simulate(plant, ctrl, ref, T, q0=q0, dt_sim=1e-4, environment=wall.environment(plant),
                    sensor=sensor)  # fmt: skip


def test_contact_statics_and_target_impedance(arm2):
    """At rest against the wall the force is K K_f delta / (K + K_f); along the run (3.3) holds
    with the measured force to the sampling accuracy."""
    r, task = arm2
    M, K = 2.0, 4000.0
    imp = ctl.TargetImpedance(M, 2 * np.sqrt(M * K), K, 2)
    ctrl = ctl.ConventionalImpedance(r, task, imp, 1e-3)
    delta, x_wall = 0.01, 0.8
    res = _wall_run(r, task, ctrl, x_wall, delta)
    F = res.wrench[:, 0]  # the wall pushes the tool along +x (its normal)
    expected = K * 1e5 * delta / (K + 1e5)
    assert F[-1] == pytest.approx(expected, rel=1e-3)
    # (3.3) residual per sample, xdd by differences of the logged x
    x, t = res.extra["x"], res.t
    xd = np.gradient(x, t, axis=0)
    xdd = np.gradient(xd, t, axis=0)
    Fx = res.extra["F_ext"]
    resid = M * xdd + xd @ imp.B.T + (x - res.q_des) @ imp.K.T + Fx  # x_v constant
    late = t > 0.3
    assert np.abs(resid[late]).max() < 0.02 * expected
    # control: the same check on a controller that ignores the force reading fails
    blind = ctl.ConventionalImpedance(r, task, imp, 1e-3)
    res_b = _wall_run(r, task, _NoForce(blind), x_wall, delta)
    assert abs(res_b.wrench[-1, 0] - expected) > 0.05 * expected


class _NoForce(ctl.Controller):
    """A law that never sees the force reading (a broken sensor line)."""

    def __init__(self, inner) -> None:
        self.inner, self.n, self.dt = inner, inner.n, inner.dt
        self.log = inner.log

    def step(self, state, desired, wrench=None):
        return self.inner.step(state, desired, np.zeros(6))


def test_algorithm32_lyapunov_does_not_increase(arm2):
    """Without noise, V_s = 1/2 (s^T H_x s + p~^T Gamma^-1 p~) (Section 3.5) never increases
    (sampled at 2 kHz, checked against the sampling error), in free motion and in contact."""
    r, task = arm2
    imp = ctl.TargetImpedance(2.0, 340.0, 4000.0, 2)
    unk = ctl.Unknowns.body_masses(r.theta, [1], [2.5])  # m2 true 1 kg
    ctrl = ctl.Algorithm32(r, task, imp, Psi_s=20.0, K_d=60.0, Gamma=2.0, dt=5e-4, unknown=unk)
    res = _wall_run(r, task, ctrl, 0.8, 0.01, T=0.6)
    plant = PinocchioPlant(r.spec)
    V = []
    for k, (q, s) in enumerate(zip(res.q, res.extra["s"])):
        ctrl.p_hat = res.p_hat[k]
        V.append(ctrl.lyapunov(plant.H(q), task.J(q), s, np.array([1.0])))
    V = np.array(V)
    assert V[-1] < V[0]
    assert np.diff(V).max() <= 1e-3 * V[0]


def _free_run(r, task, ctrl, T=2.0):
    q0 = np.array([-0.7227, 1.4454])  # tool at (1.5, 0)
    return simulate(r.spec, ctrl, _ellipse, T, q0=q0, dt_sim=ctrl.dt / 2)


def test_algorithm31_lyapunov_and_both_estimates_converge(arm2):
    """Free motion on the ellipse, perfect sensor, m2 guessed 2.5 kg (true 1): V_c = X^T P X +
    p~^T Gamma^-1 p~ (3.17) does not increase (3.20) once the loop is sampled finely enough for
    its stiff error dynamics (20 kHz; at 10 kHz and below the first samples after the velocity
    jump raise it), and both algorithms bring m2 to within 5 % of 1 kg; without adaptation (the
    control) the same check fails."""
    r, task = arm2
    imp = ctl.TargetImpedance(2.0, 340.0, 4000.0, 2)
    unk = ctl.Unknowns.body_masses(r.theta, [1], [2.5])
    a31 = ctl.Algorithm31(r, task, imp, Psi_c=50.0, Gamma=20.0, dt=5e-5, unknown=unk)
    res = _free_run(r, task, a31, T=0.3)
    e, ed = res.extra["e"], res.extra["ed"]
    X = np.column_stack((e[:, 0], ed[:, 0], e[:, 1], ed[:, 1]))
    pt = 1.0 - res.p_hat[:, 0]
    V = np.einsum("ki,ij,kj->k", X, a31.P_spr, X) + pt**2 / 20.0
    assert V[-1] < 0.9 * V[0]
    assert np.diff(V).max() <= 0.0
    a31 = ctl.Algorithm31(r, task, imp, Psi_c=50.0, Gamma=20.0, dt=1e-4, unknown=unk)
    assert abs(_free_run(r, task, a31).p_hat[-1, 0] - 1.0) < 0.05
    a32 = ctl.Algorithm32(r, task, imp, Psi_s=20.0, K_d=60.0, Gamma=2.0, dt=5e-4, unknown=unk)
    assert abs(_free_run(r, task, a32).p_hat[-1, 0] - 1.0) < 0.05
    frozen = ctl.Algorithm32(r, task, imp, Psi_s=20.0, K_d=60.0, Gamma=1e-12, dt=5e-4, unknown=unk)
    assert abs(_free_run(r, task, frozen, T=0.5).p_hat[-1, 0] - 1.0) > 0.05


def test_bad_input_is_rejected(arm2):
    r, task = arm2
    imp = ctl.TargetImpedance(2.0, 340.0, 4000.0, 2)
    with pytest.raises(ctl.SingularJacobianError, match="singular"):
        task.state(np.array([0.3, 0.0]), np.zeros(2))  # stretched arm
    with pytest.raises(ValueError, match=r"Psi_c: psi_1 = 200 must lie in \(0, b_n\)"):
        ctl.Algorithm31(r, task, imp, Psi_c=200.0, Gamma=1.0, dt=1e-3)
    with pytest.raises(ValueError, match="K: must be positive"):
        ctl.TargetImpedance(2.0, 340.0, -4000.0, 2)
    ctrl = ctl.ConventionalImpedance(r, task, imp, 1e-3)
    with pytest.raises(ValueError, match="wrench: expected a finite reading"):
        ref = TaskReference(np.ones(2), np.zeros(2), np.zeros(2))
        ctrl.step(JointState(np.array([0.3, 1.0]), np.zeros(2)), ref, np.full(6, np.nan))
    with pytest.raises(ValueError, match="rows"):
        ctl.TaskSpace(r, ("x", "q"))
    with pytest.raises(ValueError, match="K_f must be > 0"):
        Wall([0, 0, 0], [1, 0, 0], K_f=-1.0)
    with pytest.raises(ValueError, match="needs the measured acceleration"):
        a31 = ctl.Algorithm31(r, task, imp, Psi_c=50.0, Gamma=1.0, dt=1e-3)
        a31.step(JointState(np.array([0.3, 1.0]), np.zeros(2)), _ellipse(0.0))


def test_force_sensor_noise_rate_and_bias():
    s = ForceSensor(std=[2.0, 0, 0, 0, 0, 0], bias=0.5, period=0.005, seed=1)
    w = np.array([10.0, 0, 0, 0, 0, 0])
    reads = np.array([s.read(k * 1e-3, w) for k in range(20000)])
    # held for 5 samples, then a new draw
    assert np.array_equal(reads[0], reads[4]) and not np.array_equal(reads[4], reads[5])
    fresh = reads[::5, 0]
    assert fresh.mean() == pytest.approx(10.5, abs=0.05) and fresh.std() == pytest.approx(
        2.0, rel=0.05
    )
    assert np.array_equal(reads[:, 1], np.full(20000, 0.5))
