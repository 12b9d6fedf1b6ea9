"""The plants: the tool-frame wrench of the one-arm plant, and several arms holding an object.

* the wrench's joint torque ``J^T w`` equals Pinocchio's own forward dynamics with an external
  force on the last joint (``aba`` with ``fext``), on a 3D arm with a tool frame off every axis;
* a torque ``g(q) - J^T w`` holds the arm still against a constant environment wrench, and the
  loop passes the wrench to the controller and records it;
* one arm holding an object through a stiff grasp moves as the same arm carrying the object as a
  rigid payload (Pinocchio), under the same torques;
* two arms sharing an object's weight: the grasps yield by ``m g / (2 K)`` and the arms stay put;
  with the weight left to one arm the object swings away (the check can fail).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import regdyn
from regdyn.model.chain import Placement
from regdyn.model.spec import load_spec
from regdyn.runtime.control import Controller, JointReference, JointState
from regdyn.runtime.sim import Constant, PinocchioPlant, simulate
from regdyn.runtime.sim.loop import SimInputError
from regdyn.runtime.sim.multi import ArmsAndObject, Grasp, RigidObject, simulate_arms

ROOT = Path(__file__).resolve().parent.parent
SPEC3D = load_spec(ROOT / "tests" / "specs" / "stanford_like.yaml")  # tool off every axis


def _state(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-5, 5, n)


def test_tool_wrench_equals_pinocchio_external_force():
    plant = PinocchioPlant(SPEC3D)
    m, d = plant.model, plant.data
    for k in range(5):
        q, qd, tau = _state(plant.n, k)
        w = np.random.default_rng(10 + k).normal(size=6) * [20, 20, 20, 2, 2, 2]
        # the same wrench as Pinocchio's fext: a spatial force in the last joint's frame
        pin.framesForwardKinematics(m, d, q)
        p_tool = d.oMf[plant.tool].translation
        f0 = pin.Force(w[:3], w[3:] + np.cross(p_tool, w[:3]))  # about the world origin
        fext = [pin.Force.Zero() for _ in range(m.njoints)]
        fext[-1] = d.oMi[m.njoints - 1].actInv(f0)
        Fv, Fc = plant.Fv, plant.Fc
        ref = pin.aba(m, d, q, qd, tau - Fv * qd - Fc * np.sign(qd), fext)
        np.testing.assert_allclose(plant.qdd(q, qd, tau, w), ref, rtol=1e-10, atol=1e-10)
        assert np.abs(plant.qdd(q, qd, tau, w) - plant.qdd(q, qd, tau)).max() > 1e-3


class _HoldAgainst(Controller):
    """tau = g(q) - J(q)^T w: static balance against the measured environment wrench."""

    def __init__(self, plant: PinocchioPlant, dt: float) -> None:
        self.plant, self.n, self.dt = plant, plant.n, dt
        self.seen: list[np.ndarray] = []

    def step(self, state: JointState, desired: JointReference, wrench=None) -> np.ndarray:
        self.seen.append(np.array(wrench))
        return self.plant.g(state.q) - self.plant.tool_jacobian(state.q).T @ wrench


class _Torque(Controller):
    """Open loop: tau(t) = tau0 + amp sin(omega t), t counted in samples."""

    def __init__(self, tau0: np.ndarray, dt: float, amp: np.ndarray | None = None) -> None:
        self.tau0, self.amp, self.dt, self.n, self.k = tau0, amp, dt, len(tau0), 0

    def step(self, state: JointState, desired: JointReference, wrench=None) -> np.ndarray:
        t, self.k = self.k * self.dt, self.k + 1
        return self.tau0 if self.amp is None else self.tau0 + self.amp * np.sin(7.0 * t)


def test_arm_holds_still_against_a_constant_wrench():
    plant = PinocchioPlant(SPEC3D)
    q0 = np.array([0.3, -0.4, 0.2, 0.5])
    w = np.array([5.0, -3.0, 8.0, 0.2, -0.1, 0.3])
    ctrl = _HoldAgainst(plant, 0.005)
    r = simulate(plant, ctrl, Constant(q0), 0.5, q0=q0, environment=lambda q, qd: w)
    assert np.abs(r.q - q0).max() < 1e-6  # roundoff, flipped by Coulomb friction at qd ~ 0
    np.testing.assert_array_equal(r.wrench[0], w)
    np.testing.assert_array_equal(ctrl.seen[-1], w)
    # control: gravity compensation alone does not hold the arm against the wrench
    moved = simulate(plant, _Torque(plant.g(q0), 0.005), Constant(q0), 0.5, q0=q0,
                     environment=lambda q, qd: w)  # fmt: skip
    assert np.abs(moved.q - q0).max() > 1e-3


class _Coordinated:
    """Per arm: tau_k = tau0_k + amp_k sin(7 t) + Kp (q_ref_k - q_k) - Kd qd_k."""

    def __init__(self, tau0, dt, amp=None, q_ref=None, kp=0.0, kd=0.0) -> None:
        self.tau0, self.dt, self.amp, self.q_ref, self.kp, self.kd = tau0, dt, amp, q_ref, kp, kd

    def step(self, t, states, wrenches, obj):
        out = []
        for k, x in enumerate(states):
            tau = self.tau0[k] + (0 if self.amp is None else self.amp[k] * np.sin(7.0 * t))
            if self.q_ref is not None:
                tau = tau + self.kp * (self.q_ref[k] - x.q) - self.kd * x.qd
            out.append(tau)
        return out


def _payload_of(grasp: Grasp, obj: RigidObject, spec) -> tuple:
    """The object as a rigid payload in link frame n: placement tool frame * grasp^-1."""
    T = spec.tool.matrix @ np.linalg.inv(grasp.placement)
    R = T[:3, :3]
    return obj.mass, T[:3, 3], R @ np.diag(obj.inertia) @ R.T


def test_one_arm_with_a_stiff_grasp_moves_as_with_a_rigid_payload():
    obj = RigidObject(1.2, (0.010, 0.020, 0.015), gravity=SPEC3D.gravity)
    Tg = Placement.xyz_rpy((-0.04, 0.03, -0.08), (0.2, -0.3, 0.4), "rad").matrix
    grasp = Grasp(Tg, k_lin=1e6, d_lin=2e3, k_rot=1e4, d_rot=20.0)
    arm = PinocchioPlant(SPEC3D)
    q0 = np.array([0.3, -0.4, 0.2, 0.5])
    arm.reset(q0, np.zeros(4))
    system = ArmsAndObject([arm], [np.eye(4)], obj, [grasp])
    system.grasp_at_rest()
    rigid = PinocchioPlant(SPEC3D, payload=_payload_of(grasp, obj, SPEC3D))
    tau0 = rigid.g(q0)
    amp = np.array([3.0, 2.0, 5.0, 0.3])
    dt, T = 0.002, 0.6
    res = simulate_arms(system, _Coordinated([tau0], dt, [amp]), T, substeps=4)
    ref = simulate(rigid, _Torque(tau0, dt, amp), Constant(q0), T, q0=q0, dt_sim=dt / 4)
    span = np.abs(ref.q - q0).max()
    assert span > 0.02  # the torques move the arm
    err = np.abs(res.q[0] - ref.q).max()
    assert err < 2e-3 * span, (err, span)
    # control: the same arm without the object ends elsewhere
    bare = PinocchioPlant(SPEC3D, payload=(0.0, np.zeros(3), np.zeros(6)))
    r0 = simulate(bare, _Torque(tau0, dt, amp), Constant(q0), T, q0=q0, dt_sim=dt / 4)
    assert np.abs(r0.q - ref.q).max() > 50 * err


def _two_arms_holding(k_lin: float):
    """Two planar3 arms (chapter 4) at the same joint angles, the second's base 0.3 m along x,
    holding a 2 kg object between their tools, grasps relaxed."""
    spec = regdyn.load("planar3").spec
    arms = [PinocchioPlant(spec), PinocchioPlant(spec)]
    q1 = np.array([0.4, 0.9, -0.6])
    base2 = np.eye(4)
    base2[0, 3] = 0.3
    bases = [np.eye(4), base2]
    tools = []
    for arm, base in zip(arms, bases):
        arm.reset(q1, np.zeros(3))
        tools.append(base @ arm.tool_pose(q1))
    T_obj = np.eye(4)
    T_obj[:3, 3] = 0.5 * (tools[0][:3, 3] + tools[1][:3, 3])
    grasps = [
        Grasp(np.linalg.inv(T_obj) @ T, k_lin=k_lin, d_lin=150.0, k_rot=20.0, d_rot=0.5)
        for T in tools
    ]
    obj = RigidObject(2.0, (0.01, 0.01, 0.02), gravity=spec.gravity)
    system = ArmsAndObject(arms, bases, obj, grasps)
    system.grasp_at_rest()
    return system, q1, bases


def test_two_arms_share_an_objects_weight():
    """Feed-forward of half the weight on each gripper plus joint PD about the grasp posture:
    the grasps yield by m g / (2 K) and the arms stay put (averaged over the last 0.5 s, the
    closed chain's slow internal mode is lightly damped)."""
    k, dt, T = 2e4, 0.002, 2.0
    system, q1, bases = _two_arms_holding(k)
    p0 = system.obj_state.p.copy()
    share = system.obj.mass * np.asarray(system.obj.gravity) / 2  # on each tool, world axes
    ff = []
    for arm, base in zip(system.arms, bases):
        w = np.concatenate((base[:3, :3].T @ share, np.zeros(3)))
        ff.append(arm.g(q1) - arm.tool_jacobian(q1).T @ w)
    pd = dict(q_ref=[q1, q1], kp=400.0, kd=30.0)
    res = simulate_arms(system, _Coordinated(ff, dt, **pd), T, substeps=2)
    late = res.t >= T - 0.5
    expected = share / k
    tol = 0.05 * np.abs(expected).max()
    np.testing.assert_allclose((res.p[late] - p0).mean(axis=0), expected, atol=tol)
    for i in range(2):
        assert np.abs(res.q[i][late] - q1).max() < 1e-4
        np.testing.assert_allclose(res.wrench[i][late].mean(axis=0)[:3], share, atol=0.02)
    # control: without the load share in the feed-forward, the same check fails
    system, q1, bases = _two_arms_holding(k)
    g_only = [arm.g(q1) for arm in system.arms]
    bad = simulate_arms(system, _Coordinated(g_only, dt, **pd), T, substeps=2)
    assert np.abs((bad.p[late] - p0).mean(axis=0) - expected).max() > 10 * tol


def test_bad_multi_arm_input_is_rejected():
    system, _, bases = _two_arms_holding(1e4)
    with pytest.raises(ValueError, match="one each per arm"):
        ArmsAndObject(system.arms, bases[:1], system.obj, system.grasps)
    with pytest.raises(ValueError, match="object mass: must be positive"):
        RigidObject(0.0, (0.1, 0.1, 0.1))


# --- issue 18: a trajectory may return the documented tuple (q_des, qd_des, qdd_des) ---


class _TrackPD(Controller):
    """tau = g(q) + Kp (q_des - q) + Kd (qd_des - qd); reads the sample by field name."""

    def __init__(self, plant: PinocchioPlant, dt: float) -> None:
        self.plant, self.n, self.dt = plant, plant.n, dt
        self.kinds: set[type] = set()

    def step(self, state: JointState, desired: JointReference, wrench=None) -> np.ndarray:
        self.kinds.add(type(desired))
        e, de = desired.q - state.q, desired.qd - state.qd
        return self.plant.g(state.q) + 200.0 * e + 20.0 * de


def _sines(n: int):
    from regdyn.runtime.sim import Sinusoids

    return Sinusoids(np.full(n, 0.2), np.full(n, 0.3), np.linspace(1.0, 2.0, n), np.zeros(n))


def test_a_tuple_trajectory_runs_as_its_joint_reference():
    plant = PinocchioPlant(SPEC3D)
    traj = _sines(plant.n)
    as_tuple = lambda t: tuple(np.asarray(x) for x in traj(t))  # noqa: E731
    as_list = lambda t: [list(x) for x in traj(t)]  # noqa: E731
    ref = simulate(plant, _TrackPD(plant, 0.005), traj, 0.3)
    for tr in (as_tuple, as_list):
        ctrl = _TrackPD(plant, 0.005)
        r = simulate(plant, ctrl, tr, 0.3)
        assert ctrl.kinds == {JointReference}  # the controller gets the record
        np.testing.assert_array_equal(r.q, ref.q)
        np.testing.assert_array_equal(r.q_des, ref.q_des)
    assert np.abs(ref.q_des - ref.q).max() < 0.1  # it tracks: the check can fail


@pytest.mark.parametrize(
    "sample, match",
    [
        (lambda z: (z, z[:2], z), r"trajectory\(0\)\[1\] \(qd_des\): expected shape \(4,\), got"),
        (lambda z: (z, z, z.reshape(4, 1)), r"\[2\] \(qdd_des\): expected shape \(4,\)"),
        (lambda z: (z, z), r"trajectory\(0\): expected a JointReference .* of 2 entries"),
        (lambda z: z, r"trajectory\(0\): expected a JointReference .*got ndarray"),
        (lambda z: (z + np.nan, z, z), r"\[0\] \(q_des\): not finite"),
        (lambda z: (z, z, ["a"] * 4), r"\[2\] \(qdd_des\): expected numbers"),
    ],
)
def test_a_bad_trajectory_sample_names_its_entry(sample, match):
    plant = PinocchioPlant(SPEC3D)
    z = np.zeros(plant.n)
    with pytest.raises(SimInputError, match=match):
        simulate(plant, _TrackPD(plant, 0.005), lambda t: sample(z), 0.05, q0=z)


def test_a_bad_sample_later_in_the_run_names_its_time():
    plant = PinocchioPlant(SPEC3D)
    traj = _sines(plant.n)
    late = lambda t: traj(t) if t < 0.02 else (traj(t).q, traj(t).qd)  # noqa: E731
    with pytest.raises(SimInputError, match=r"trajectory\(0.02\): expected"):
        simulate(plant, _TrackPD(plant, 0.005), late, 0.05)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(t_final=float("nan")), r"^t_final: expected a finite duration"),
        (dict(t_final=float("inf")), r"^t_final: expected a finite duration"),
        (dict(t_final=-1.0), r"^t_final: expected a finite duration"),
        (dict(t_final="1"), r"^t_final: expected a finite duration"),
        (dict(t_final=None), r"^t_final: expected a number of seconds"),
        (dict(q0=[0.0, np.nan, 0.0, 0.0]), r"^q0: not finite \(nan at joint 2\)"),
        (dict(qd0=[0.0, 0.0, 0.0, np.inf]), r"^qd0: not finite \(inf at joint 4\)"),
        (dict(q0=["a"] * 4), r"^q0, qd0: expected numbers"),
    ],
)
def test_bad_simulate_arguments_are_named(kw, match):
    plant = PinocchioPlant(SPEC3D)
    args = {"t_final": 0.05, **kw}
    with pytest.raises(SimInputError, match=match) as info:
        simulate(plant, _TrackPD(plant, 0.005), _sines(plant.n), args.pop("t_final"), **args)
    assert "\n" not in str(info.value)


def test_a_long_non_finite_sample_is_named_on_one_line():
    plant = PinocchioPlant(SPEC3D)
    z = np.full(plant.n, 0.123456789)
    bad = z.copy()
    bad[-1] = np.nan
    with pytest.raises(SimInputError, match=rf"\(q_des\): not finite \(nan at joint {plant.n}\)$"):
        simulate(plant, _TrackPD(plant, 0.005), lambda t: (bad, z, z), 0.05, q0=z)
