"""The multi-arm plant's RK4 in C (runtime/sim/multi_c.py) against ArmsAndObject.step in Python:
the same run (non-chaotic: joint PD about the grasp posture, a sinusoidal torque), in the plane
(two planar3 arms) and in space (one puma3_spatial arm, rotational grasp); and the fallback when
the models are not the plants.

Tolerances, relative to each series' peak: positions (q, p) 1e-12; velocities, orientation and
grasp wrenches 1e-10. The generated forward dynamics and Pinocchio's ABA differ by ~1e-16 per
call, and the grasped object's lightly damped modes (the rotation about the line through two
point grasps is held by no spring) carry that to 1e-12 ... 2e-11 in w, qd and the wrenches over
the 0.4 s (measured: planar w 8.7e-12, spatial wrench 1.5e-11)."""

from __future__ import annotations

import numpy as np
import pytest

import regdyn
from regdyn.runtime.sim import PinocchioPlant
from regdyn.runtime.sim.multi import ArmsAndObject, Grasp, RigidObject, simulate_arms


class _PD:
    """Joint PD about q_ref plus a sinusoidal torque per arm, sample time dt."""

    def __init__(self, q_ref, amp, dt):
        self.q_ref, self.amp, self.dt = q_ref, amp, dt

    def step(self, t, states, wrenches, obj):
        return [300.0 * (r - x.q) - 20.0 * x.qd + a * np.sin(9.0 * t)
                for r, a, x in zip(self.q_ref, self.amp, states)]  # fmt: skip


def _system(robot: str, qs, bases, k_rot: float, models=True) -> ArmsAndObject:
    model = regdyn.load(robot)
    arms, tools = [], []
    for q, base in zip(qs, bases):
        arm = PinocchioPlant(model.spec)
        arm.reset(np.asarray(q, float), np.zeros(len(q)))
        arms.append(arm)
        tools.append(base @ arm.tool_pose(arm.q))
    T_obj = np.eye(4)
    T_obj[:3, 3] = np.mean([T[:3, 3] for T in tools], axis=0) + np.array([0.01, -0.02, 0.03])
    grasps = [Grasp(np.linalg.inv(T_obj) @ T, k_lin=2e4, d_lin=150.0, k_rot=k_rot, d_rot=0.5)
              for T in tools]  # fmt: skip
    obj = RigidObject(1.5, (0.01, 0.02, 0.015), gravity=model.spec.gravity)
    system = ArmsAndObject(arms, bases, obj, grasps, models=[model] * len(arms) if models else None)
    system.grasp_at_rest()
    return system


CASES = {
    "planar3 pair": ("planar3", [[0.4, 0.9, -0.6], [0.5, 0.8, -0.7]], 0.3, 0.0),
    "puma3_spatial": ("puma3_spatial", [[0.3, 0.8, -1.4]], None, 5.0),
}


def _bases(offset):
    if offset is None:
        return [np.eye(4)]
    b = np.eye(4)
    b[0, 3] = offset
    return [np.eye(4), b]


@pytest.mark.parametrize("case", list(CASES))
def test_the_c_steps_are_the_python_steps(case):
    robot, qs, offset, k_rot = CASES[case]
    amp = [np.full(len(q), 2.0) * (k + 1) for k, q in enumerate(qs)]
    runs = {}
    for engine in ("python", "c"):
        system = _system(robot, qs, _bases(offset), k_rot)
        runs[engine] = simulate_arms(system, _PD(qs, amp, 2e-3), 0.4, substeps=3, engine=engine)
    py, c = runs["python"], runs["c"]
    assert (py.engine, c.engine) == ("python", "c"), c.engine_note
    moved = np.abs(py.p - py.p[0]).max()
    assert moved > 1e-3  # the run does something
    tol = {"p": 1e-12, "q": 1e-12}  # the module docstring's tolerances
    for key in ("p", "R", "v", "w"):
        a, b = getattr(py, key), getattr(c, key)
        assert np.abs(a - b).max() <= tol.get(key, 1e-10) * np.abs(a).max(), key
    for k in range(len(qs)):
        for key in ("q", "qd", "tau", "wrench"):
            a, b = getattr(py, key)[k], getattr(c, key)[k]
            assert np.abs(a - b).max() <= tol.get(key, 1e-10) * np.abs(a).max(), (k, key)


def test_c_needs_models_that_are_the_plants():
    robot, qs, offset, k_rot = CASES["planar3 pair"]
    system = _system(robot, qs, _bases(offset), k_rot, models=False)
    res = simulate_arms(system, _PD(qs, [0, 0], 2e-3), 0.01)
    assert res.engine == "python" and "no generated models" in res.engine_note
    with pytest.raises(ValueError, match="engine='c': the system has no generated models"):
        simulate_arms(system, _PD(qs, [0, 0], 2e-3), 0.01, engine="c")
    # another robot's model (same joint count, other dynamics) is refused, by its difference
    system = _system(robot, qs, _bases(offset), k_rot)
    system.models = [regdyn.load("puma3_planar")] * 2
    res = simulate_arms(system, _PD(qs, [0, 0], 2e-3), 0.01)
    assert res.engine == "python" and "arm 0:" in res.engine_note, res.engine_note
    with pytest.raises(ValueError, match="models: expected one per arm"):
        ArmsAndObject(system.arms, system.bases, system.obj, system.grasps, models=[None])
    with pytest.raises(ValueError, match="engine: expected"):
        simulate_arms(system, _PD(qs, [0, 0], 2e-3), 0.01, engine="fast")
