"""runtime.control.coordination with spatial arms: SpatialArm's base transform, the schemes'
load balance in 3-D, and the named errors. The closed-loop PR2 run is in test_ch4_fidelity."""

from __future__ import annotations

import re

import numpy as np
import pytest

import regdyn
from regdyn.runtime.control import coordination as co
from regdyn.runtime.control.records import JointState, TaskReference
from regdyn.runtime.sim.multi import ObjectState

RNG = np.random.default_rng(7)


def _transform(axis: np.ndarray, angle: float, p: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).as_matrix()
    T[:3, 3] = p
    return T


class _InBase:
    """The PUMA 560 described in a base frame T_b: fk, J, Jdot in the base axes, the same
    joint torques (a second, independent description of one arm placed in the world)."""

    def __init__(self, robot, T_b: np.ndarray) -> None:
        self.r, self.Ti, self.Rt = robot, np.linalg.inv(T_b), T_b[:3, :3].T

    def fk(self, q):
        return self.Ti @ self.r.fk(q)

    def J(self, q):
        J = self.r.J(q)
        return np.vstack((self.Rt @ J[:3], self.Rt @ J[3:]))

    def Jdot(self, q, qd):
        Jd = self.r.Jdot(q, qd)
        return np.vstack((self.Rt @ Jd[:3], self.Rt @ Jd[3:]))

    def tau(self, q, qd, qdd):
        return self.r.tau(q, qd, qdd)


@pytest.fixture(scope="module")
def puma():
    return regdyn.load("puma560")


def test_a_base_transform_gives_the_same_arm_in_the_world(puma):
    T_b = _transform(np.array([0.3, -0.5, 1.0]), 1.1, np.array([0.4, -0.2, 0.7]))
    b = np.full(6, 50.0)
    R_hold = _transform(np.array([1.0, 0.2, 0.0]), 2.0, np.zeros(3))[:3, :3]
    world = co.SpatialArm(puma, np.array([0.1, 0.0, -0.05]), R_hold, b)
    placed = co.SpatialArm(_InBase(puma, T_b), world.offset, R_hold, b, base=T_b)
    for _ in range(5):
        s = JointState(RNG.uniform(-1, 1, 6), RNG.uniform(-1, 1, 6))
        ref = TaskReference(*(RNG.uniform(-0.5, 0.5, 3) for _ in range(3)))
        tw, Jw = world.computed_torque(s, world.desired(ref))
        tp, Jp = placed.computed_torque(s, placed.desired(ref))
        np.testing.assert_allclose(tp, tw, rtol=1e-9, atol=1e-9 * np.abs(tw).max())
        np.testing.assert_allclose(Jp, Jw, rtol=1e-9, atol=1e-12)
        for a, c in zip(placed.actual(s), world.actual(s)):
            np.testing.assert_allclose(a, c, rtol=1e-12, atol=1e-12)
    # a wrong base would not pass: the same model with the base left out disagrees
    wrong = co.SpatialArm(_InBase(puma, T_b), world.offset, R_hold, b)
    s = JointState(RNG.uniform(-1, 1, 6), RNG.uniform(-1, 1, 6))
    ref = TaskReference(np.zeros(3), np.zeros(3), np.zeros(3))
    assert not np.allclose(wrong.actual(s)[0], world.actual(s)[0])


def _pair(puma):
    """Two PUMA 560s facing each other, each holding one end of a box at rest."""
    q0 = np.array([0.1, -0.6, 0.5, 0.2, 0.7, -0.3])
    T1 = puma.fk(q0)
    T_b2 = _transform(np.array([0.0, 0.0, 1.0]), np.pi, np.array([2 * T1[0, 3] + 0.3, 0, 0]))
    tips = [T1[:3, 3], (T_b2 @ T1)[:3, 3]]
    centre = 0.5 * (tips[0] + tips[1])
    b = np.array([97.6, 186.4, 89.4, 24.2, 20.1, 21.3])
    arms = [
        co.SpatialArm(puma, tips[0] - centre, T1[:3, :3], b),
        co.SpatialArm(puma, tips[1] - centre, (T_b2 @ T1)[:3, :3], b, base=T_b2),
    ]
    hold = lambda t: TaskReference(centre, np.zeros(3), np.zeros(3))  # noqa: E731
    states = [JointState(q0, np.zeros(6))] * 2
    obj = ObjectState(centre, np.eye(3), np.zeros(3), np.zeros(3))
    return arms, hold, states, obj


@pytest.mark.parametrize("scheme", ["two-level", "master-slave", "parallel"])
def test_the_arms_together_apply_the_objects_load(puma, scheme):
    arms, hold, states, obj = _pair(puma)
    mass = 2.0
    if scheme == "two-level":
        c = co.TwoLevel(arms, mass, hold, 1e-3)
    else:
        c = (co.MasterSlave if scheme == "master-slave" else co.ParallelControl)(
            arms, mass, hold, 1e-3
        )
    taus = c.step(0.0, states, None, obj)
    force = np.zeros(3)
    for arm, s, tau in zip(arms, states, taus):
        t0, Jp = arm.computed_torque(s, arm.desired(hold(0.0)))
        # the torque beyond the arm's own law is J_p^T f_k: recover f_k (J_p has full rank)
        f_k = np.linalg.lstsq(Jp.T, tau - t0, rcond=None)[0]
        np.testing.assert_allclose(Jp.T @ f_k, tau - t0, atol=1e-9)
        force += f_k
    np.testing.assert_allclose(force, [0.0, 0.0, mass * 9.81], rtol=1e-9, atol=1e-9)
    if scheme == "two-level":
        assert c.log["lam"][0].shape == (3,) and np.all(c.log["lam"][0] >= 0)


def test_spatial_errors_name_the_argument(puma):
    arms, hold, _, _ = _pair(puma)
    with pytest.raises(ValueError, match="offset must be"):
        co.SpatialArm(puma, np.zeros(2), np.eye(3), np.ones(6))
    with pytest.raises(ValueError, match="SpatialArm.base"):
        co.SpatialArm(puma, np.zeros(3), np.eye(3), np.ones(6), base=2 * np.eye(4))
    for bad in (np.diag([1.0, 1.0, -1.0, 1.0]), np.vstack((np.eye(4)[:3], [1.0, 0, 0, 1])),
                np.full((4, 4), np.nan)):  # fmt: skip
        with pytest.raises(ValueError, match="SpatialArm.base"):
            co.SpatialArm(puma, np.zeros(3), np.eye(3), np.ones(6), base=bad)
    planar = regdyn.load("planar3")
    flat = co.Arm(planar, co.TaskSpace(planar, ("x", "y", "rz")), np.zeros(2), np.zeros(2), 0.0,
                  100.0, 20.0, np.ones(3))  # fmt: skip
    with pytest.raises(ValueError, match="all planar"):
        co.TwoLevel([arms[0], flat], 1.0, hold, 1e-3)
    with pytest.raises(ValueError, match="at least one arm"):
        co.ParallelControl([], 1.0, hold, 1e-3)


def test_rotation_error_is_scipys_rotation_vector_up_to_pi():
    from scipy.spatial.transform import Rotation

    for angle in (0.0, 1e-9, 0.5, 3.0, np.pi - 1e-7):
        axis = RNG.normal(size=3)
        v = angle * axis / np.linalg.norm(axis)
        R = Rotation.from_rotvec(v).as_matrix()
        np.testing.assert_allclose(co.rotation_error(R), v, atol=1e-9)


def test_internal_force_takes_the_schemes_dimension():
    """(f_1 - f_2) / 2 of the first `dim` force components, one wrench or a time series; a
    spatial arm's z component is not dropped (it was: the function read x, y only), and a
    missing or wrong dimension, a third arm or a wrench that is not 6-D is refused."""
    w1 = np.array([3.0, 1.0, 8.0, 0.5, 0.5, 0.5])
    w2 = np.array([1.0, 1.0, -2.0, 9.0, 9.0, 9.0])
    assert np.array_equal(co.internal_force([w1, w2], 3), [1.0, 0.0, 5.0])
    assert np.array_equal(co.internal_force([w1, w2], 2), [1.0, 0.0])
    series = co.internal_force([np.tile(w1, (4, 1)), np.tile(w2, (4, 1))], 3)
    assert series.shape == (4, 3) and np.array_equal(series[2], [1.0, 0.0, 5.0])
    for args, what in (
        (([w1, w2], 6), "dim must be 2"),
        (([w1, w2], True), "dim must be 2"),
        (([w1, w2, w1], 3), "two arms"),
        (([w1[:3], w2[:3]], 3), "shape (6,) or (N, 6)"),
        (([w1, np.tile(w2, (2, 1))], 3), "shape (6,) or (N, 6)"),
    ):
        with pytest.raises(ValueError, match=re.escape(what)):
            co.internal_force(*args)
    with pytest.raises(TypeError):
        co.internal_force([w1, w2])  # the dimension is not guessed
