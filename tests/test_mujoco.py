"""MuJoCo as a second plant, built from the same spec (issue 9), held to the Pinocchio plant.

* free motion: forward dynamics equal at random states (standard and modified DH, prismatic
  joints, full inertia tensors, armature, viscous friction, a payload, a tool frame), and a
  0.5 s trajectory under the same torques agrees to integration accuracy;
* contact: the wall as a MuJoCo geom with the wall's stiffness: pressing into it gives the
  same sustained force as the Pinocchio plant's wall to a few percent (MuJoCo's soft contact is
  not a pure spring), with the force along the wall's normal.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import regdyn
from regdyn.model.spec import load_spec
from regdyn.runtime import control as ctl
from regdyn.runtime.control import TaskReference
from regdyn.runtime.sim import PinocchioPlant, Wall, simulate
from regdyn.runtime.sim.mujoco_plant import MujocoPlant

ROOT = Path(__file__).resolve().parent.parent


def _no_coulomb(path: Path):
    spec = load_spec(path)
    return replace(spec, links=tuple(replace(lk, coulomb=0.0) for lk in spec.links))


SPECS = {
    "scara_std": _no_coulomb(ROOT / "tests" / "specs" / "scara_std.yaml"),
    "stanford_like": _no_coulomb(ROOT / "tests" / "specs" / "stanford_like.yaml"),
    "planar3": load_spec(ROOT / "robots" / "planar3.yaml"),
}


@pytest.mark.parametrize("name", sorted(SPECS))
def test_forward_dynamics_equal_pinocchio(name):
    spec = SPECS[name]
    mj, pn = MujocoPlant(spec), PinocchioPlant(spec)
    rng = np.random.default_rng(4)
    for k in range(20):
        q, qd, tau = rng.uniform(-1, 1, (3, spec.n)) * [[1.0], [1.0], [5.0]]
        mj.reset(q, qd)
        a, b = mj.qdd(q, qd, tau), pn.qdd(q, qd, tau)
        scale = max(1.0, float(np.abs(b).max()))
        assert np.abs(a - b).max() <= 1e-7 * scale, f"{name} state {k}: {a} vs {b}"


def test_free_motion_trajectories_agree():
    spec = SPECS["stanford_like"]
    mj, pn = MujocoPlant(spec, h=2e-4), PinocchioPlant(spec)
    q0, qd0 = np.array([0.3, -0.4, 0.1, 0.5]), np.zeros(4)
    mj.reset(q0, qd0)
    pn.reset(q0, qd0)
    tau0 = pn.g(q0)
    for k in range(2500):
        tau = tau0 + 2.0 * np.sin(7.0 * k * 2e-4)
        mj.step(tau, 2e-4)
        pn.step(tau, 2e-4)
    span = np.abs(pn.q - q0).max()
    assert span > 0.01
    assert np.abs(mj.q - pn.q).max() < 1e-6 * max(1.0, span)


def test_wall_contact_matches_the_pinocchio_wall():
    """Hold the 2-DOF arm of 3.7 pressed 1 cm into a wall by impedance control, on both plants."""
    r = regdyn.load("planar2_pointmass")
    task = ctl.TaskSpace(r, ("x", "y"))
    imp = ctl.TargetImpedance(2.0, 2 * np.sqrt(2 * 4000.0), 4000.0, 2)
    x_wall, delta = 0.8, 0.01
    target = np.array([x_wall - delta, 0.5])
    q0 = np.array([0.3, 1.2])
    for _ in range(50):
        q0 = q0 + np.linalg.solve(task.J(q0), np.array([x_wall, 0.5]) - task.x(q0))
    wall = Wall([x_wall, 0, 0], [1, 0, 0], K_f=1e5)
    forces = {}
    for name in ("pinocchio", "mujoco"):
        ctrl = ctl.ConventionalImpedance(r, task, imp, 1e-3)
        ref = lambda t: TaskReference(target, np.zeros(2), np.zeros(2))  # noqa: E731
        if name == "mujoco":
            plant = MujocoPlant(r.spec, h=1e-4, wall=wall)
            res = simulate(plant, ctrl, ref, 0.6, q0=q0, dt_sim=1e-4)
        else:
            plant = PinocchioPlant(r.spec)
            res = simulate(plant, ctrl, ref, 0.6, q0=q0, dt_sim=1e-4,
                           environment=wall.environment(plant))  # fmt: skip
        forces[name] = res.wrench[-1]
    statics = 4000.0 * 1e5 * delta / (4000.0 + 1e5)
    assert forces["pinocchio"][0] == pytest.approx(statics, rel=1e-3)
    assert forces["mujoco"][0] == pytest.approx(statics, rel=0.05)
    assert abs(forces["mujoco"][1]) < 0.01 * statics  # along the normal
