"""The spec's base transform (issue 23): ``base: {xyz, rpy}`` with gravity in the world frame.

Frames: the dynamics (H, C, g, Y, theta) see the base only through gravity, ``R_base^T g`` in
the base frame; ``fk``, ``J``, ``Jdot`` and the task space are in the world frame (the base
composed in), as are the Pinocchio and MuJoCo plants built from the spec.

* A wall-mounted 2-DOF arm (base rpy = (pi/2, 0, 0), world gravity (0, 0, -9.81)) generates the
  same tau, g, Y, Y_sl, H, C, W as the shipped ``planar2_pointmass`` (the same arm without a
  base, gravity R^T g), to 1e-12; a SCARA (standard DH, a prismatic joint, payload, tool) on a
  generic tilted mount likewise against the numeric recursion of its unmounted twin.
* Its fk, J, Jdot and Jdot qd equal Pinocchio's (LOCAL_WORLD_ALIGNED) and the unmounted twin's
  composed with the base by hand; the plants agree with the generated kinematics.
* A task-space impedance law on the mounted arm holds a world-frame target on the mounted plant.
* Controls: the same specs without ``base`` fail each comparison.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import yaml

import regdyn
from regdyn.derive.functions import model_from_spec
from regdyn.derive.generate import generate
from regdyn.model.chain import chain_from_spec
from regdyn.model.placement import Placement
from regdyn.model.spec import SpecError, base_record, parse_spec
from regdyn.runtime import control as ctl
from regdyn.runtime.control import TaskReference
from regdyn.runtime.loader import load_folder
from regdyn.runtime.pin_model import TOOL_FRAME, build_model, viscous_coulomb
from regdyn.runtime.recursive_model import RecursiveModel
from regdyn.runtime.sim import PinocchioPlant, simulate
from regdyn.sources import read_spec

ROOT = Path(__file__).resolve().parent.parent
RTOL = 1e-12
G_WORLD = [0.0, 0.0, -9.81]
WALL = {"xyz": [0.0, 0.0, 0.8], "rpy": [math.pi / 2, 0.0, 0.0]}  # rad: a wall mount
TILT = {"xyz": [0.4, -0.25, 1.3], "rpy": [20.0, -35.0, 110.0]}  # deg: a generic mount


def _rpy_matrix(rpy: Any) -> np.ndarray:
    """URDF's R = Rz(yaw) Ry(pitch) Rx(roll) (rad), written out here independently."""
    r, p, y = (float(v) for v in rpy)
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _T(base: dict, deg: bool) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = _rpy_matrix(np.radians(base["rpy"]) if deg else base["rpy"])
    T[:3, 3] = base["xyz"]
    return T


def _doc(path: Path, name: str, base: dict | None, gravity: Any) -> dict:
    doc = yaml.safe_load(path.read_text())
    doc["name"] = name
    doc["gravity"] = [float(v) for v in gravity]
    if base is not None:
        doc["base"] = copy.deepcopy(base)
    return doc


def _planar_wall_doc() -> dict:
    """planar2_pointmass on a wall, in rad (its DH angles are all 0)."""
    doc = _doc(ROOT / "robots" / "planar2_pointmass.yaml", "planar2_wall", WALL, G_WORLD)
    doc["angle_unit"] = "rad"
    return doc


def _scara(base: dict | None, gravity: Any, name: str = "scara_tilt") -> dict:
    return _doc(ROOT / "tests" / "specs" / "scara_std.yaml", name, base, gravity)


def _write(folder: Path, doc: dict) -> Path:
    p = folder / f"{doc['name']}.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


@pytest.fixture(scope="module")
def gen(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The mounted planar arm and the tilted SCARA, generated into a temporary folder."""
    tmp = tmp_path_factory.mktemp("base")
    out = {}
    for doc in (_planar_wall_doc(), _scara(TILT, G_WORLD)):
        out[doc["name"]] = load_folder(generate(_write(tmp, doc), tmp / "gen"))
    return out


def _states(n: int, seed: int, count: int = 5):
    rng = np.random.default_rng(seed)
    return [tuple(rng.uniform(-1.5, 1.5, (3, n))) for _ in range(count)]


def _rel(got: Any, want: Any) -> float:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    return float(np.abs(got - want).max()) / max(1.0, float(np.abs(want).max()))


def _dynamics_gap(a: Any, b: Any, n: int) -> float:
    """The largest relative gap of tau, g, Y, H, C over seeded states between two models (the
    generated robot or the numeric recursion: the same protocol)."""
    gap = 0.0
    for q, qd, qdd in _states(n, 11):
        gap = max(
            gap,
            _rel(a.tau(q, qd, qdd), b.tau(q, qd, qdd)),
            _rel(a.g(q), b.g(q)),
            _rel(a.Y(q, qd, qdd), b.Y(q, qd, qdd)),
            _rel(a.H(q), b.H(q)),
            _rel(a.C(q, qd), b.C(q, qd)),
        )
    return gap


# ---------------------------------------------------------------------------------------------
# (1) the dynamics: the base enters through gravity alone


def test_wall_mount_equals_the_unmounted_arm_with_rotated_gravity(gen) -> None:
    wall, flat = gen["planar2_wall"], regdyn.load("planar2_pointmass")
    R = _rpy_matrix(WALL["rpy"])
    # the shipped arm is the mounted one without its base, gravity R^T g in the base frame
    assert np.abs(R.T @ G_WORLD - np.asarray(flat.spec.gravity)).max() < 1e-15
    assert flat.spec.base.steps == ()
    assert _dynamics_gap(wall, flat, 2) <= RTOL
    for q, qd, qdd in _states(2, 12):
        qd_r = qd[::-1].copy()
        assert _rel(wall.Y_sl(q, qd, qd_r, qdd), flat.Y_sl(q, qd, qd_r, qdd)) <= RTOL
        assert _rel(wall.W(q, qd), flat.W(q, qd)) <= RTOL
    # the base parameters (what identification fits) are the same too
    assert wall.theta_base_names == flat.theta_base_names
    assert _rel(wall.theta_base, flat.theta_base) <= RTOL
    for q, qd, qdd in _states(2, 18, 2):
        assert _rel(wall.Y_base(q, qd, qdd), flat.Y_base(q, qd, qdd)) <= RTOL
    # the numeric recursion takes the base the same way
    assert _dynamics_gap(RecursiveModel(wall.spec), flat, 2) <= RTOL


def test_fused_steps_pick_the_base_up(gen) -> None:
    """The generated control steps (gravity compensation, computed torque) of the wall mount
    give the unmounted arm's torques; control: they are not those of the arm without the base
    (no gravity torque in its plane)."""
    wall, flat = gen["planar2_wall"], regdyn.load("planar2_pointmass")
    laws = [
        (ctl.PDGravity(m, 50.0, 10.0, fused=True), ctl.ComputedTorque(m, 50.0, 10.0, fused=True))
        for m in (wall, flat)
    ]
    z = np.zeros(2)
    doc = _planar_wall_doc()
    del doc["base"]
    bare = RecursiveModel(parse_spec(doc, "planar2_wall.yaml"))
    for q, qd, qdd in _states(2, 17):
        state, ref = ctl.JointState(q, qd), ctl.JointReference(qdd, qd[::-1].copy(), q)
        for a, b in zip(*laws):
            assert _rel(a.step(state, ref), b.step(state, ref)) <= RTOL
        # control: at rest on target, gravity compensation alone is g, zero without the base
        rest = ctl.JointState(q, z)
        tau = laws[0][0].step(rest, ctl.JointReference(q, z, z))
        assert _rel(tau, wall.g(q)) <= RTOL and np.abs(tau).max() > 1.0
        assert np.abs(bare.g(q)).max() < 1e-9


def test_tilted_scara_equals_its_unmounted_twin(gen) -> None:
    tilt = gen["scara_tilt"]
    R = _rpy_matrix(np.radians(TILT["rpy"]))
    twin = RecursiveModel(parse_spec(_scara(None, R.T @ G_WORLD, "scara_twin"), "twin.yaml"))
    assert _dynamics_gap(tilt, twin, 4) <= RTOL
    assert _dynamics_gap(RecursiveModel(tilt.spec), twin, 4) <= RTOL


def test_without_the_base_the_dynamics_comparison_fails(gen) -> None:
    """Control: the same specs with the base left out (world gravity read as base-frame
    gravity) are far from the mounted robots."""
    doc = _planar_wall_doc()
    del doc["base"]
    bare = RecursiveModel(parse_spec(doc, "planar2_wall.yaml"))
    assert _dynamics_gap(gen["planar2_wall"], bare, 2) > 1e-2
    R = _rpy_matrix(np.radians(TILT["rpy"]))
    twin = RecursiveModel(parse_spec(_scara(None, R.T @ G_WORLD, "scara_twin"), "twin.yaml"))
    bare = RecursiveModel(parse_spec(_scara(None, G_WORLD), "scara_tilt.yaml"))
    assert _dynamics_gap(bare, twin, 4) > 1e-2


def test_gravity_in_the_base_frame_is_exact_for_a_quarter_turn() -> None:
    """The derivation rotates gravity exactly: the wall mount's R^T g has exact zeros."""
    spec = parse_spec(_planar_wall_doc(), "planar2_wall.yaml")
    g = model_from_spec(spec).chain.gravity
    assert g[0] == 0 and g[2] == 0 and float(g[1]) == -9.81
    assert spec.base_gravity[0] == 0.0 and abs(spec.base_gravity[2]) < 1e-15


# ---------------------------------------------------------------------------------------------
# (2) the kinematics: world frame


def _pin_kinematics(spec: Any, q: np.ndarray, qd: np.ndarray):
    model = build_model(spec)
    data = model.createData()
    fid = model.getFrameId(TOOL_FRAME)
    frame = pin.LOCAL_WORLD_ALIGNED
    pin.forwardKinematics(model, data, q, qd, np.zeros_like(q))
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q)
    pin.computeJointJacobiansTimeVariation(model, data, q, qd)
    T = data.oMf[fid].homogeneous.copy()
    J = pin.getFrameJacobian(model, data, fid, frame)
    Jdot = pin.getFrameJacobianTimeVariation(model, data, fid, frame)
    a = pin.getFrameClassicalAcceleration(model, data, fid, frame)
    return T, J, Jdot, np.r_[a.linear, a.angular]


@pytest.mark.parametrize("name", ["planar2_wall", "scara_tilt"])
def test_fk_and_jacobians_are_in_the_world_frame(gen, name: str) -> None:
    robot = gen[name]
    deg = robot.spec.angle_unit == "deg"
    base = WALL if name == "planar2_wall" else TILT
    Tb = _T(base, deg)
    Rb = np.kron(np.eye(2), Tb[:3, :3])  # blockdiag(R, R) for [v; w]
    doc = robot.spec.raw.copy()
    doc.pop("base")
    doc["gravity"] = list(robot.spec.base_gravity)
    flat = parse_spec(doc, "flat.yaml")
    bare_chain = chain_from_spec(flat)
    for q, qd, _ in _states(robot.n, 13):
        T, J, Jdot, jdqd = _pin_kinematics(robot.spec, q, qd)
        assert _rel(robot.fk(q), T) <= RTOL
        assert _rel(robot.J(q), J) <= RTOL
        assert _rel(robot.Jdot(q, qd), Jdot) <= RTOL
        assert _rel(robot.Jdot_qd(q, qd), jdqd) <= RTOL
        # and by hand: the unmounted robot's pose and Jacobian composed with the base
        _, J0, Jdot0, jdqd0 = _pin_kinematics(flat, q, qd)
        assert _rel(robot.fk(q), Tb @ bare_chain.tool_pose(q)) <= RTOL
        assert _rel(robot.J(q), Rb @ J0) <= RTOL
        assert _rel(robot.Jdot(q, qd), Rb @ Jdot0) <= RTOL
        assert _rel(robot.Jdot_qd(q, qd), Rb @ jdqd0) <= RTOL
        assert _rel(chain_from_spec(robot.spec).tool_pose(q), robot.fk(q)) <= RTOL
        # control: the base-frame pose is not the world pose
        assert _rel(bare_chain.tool_pose(q), robot.fk(q)) > 1e-2


def test_plants_are_placed_at_the_base(gen) -> None:
    """The Pinocchio plant's tool pose and Jacobian are the generated fk and J; MuJoCo's tool
    site is at the same world pose and its forward dynamics equal Pinocchio's."""
    robot = gen["scara_tilt"]
    plant = PinocchioPlant(robot.spec)
    for q, _, _ in _states(robot.n, 14, 3):
        assert _rel(plant.tool_pose(q), robot.fk(q)) <= RTOL
        assert _rel(plant.tool_jacobian(q), robot.J(q)) <= RTOL
    mujoco_plant = pytest.importorskip("regdyn.runtime.sim.mujoco_plant")
    pytest.importorskip("mujoco")
    from dataclasses import replace

    # MuJoCo models no Coulomb friction: the same mounted SCARA without it
    spec = replace(robot.spec, links=tuple(replace(lk, coulomb=0.0) for lk in robot.spec.links))
    mj, pn = mujoco_plant.MujocoPlant(spec), PinocchioPlant(spec)
    for q, qd, tau in _states(spec.n, 15, 3):
        mj.reset(q, qd)
        T = np.eye(4)
        T[:3, :3] = mj.data.site_xmat[mj._site].reshape(3, 3)
        T[:3, 3] = mj.data.site_xpos[mj._site]
        assert _rel(T, robot.fk(q)) <= 1e-9
        assert _rel(mj.qdd(q, qd, 5 * tau), pn.qdd(q, qd, 5 * tau)) <= 1e-7


def test_task_space_impedance_holds_a_world_target(gen) -> None:
    """Chapter 3's conventional impedance law on the wall-mounted arm, task rows (x, z) of the
    world frame: in free motion the tool settles on the world-frame virtual point. Control: the
    same law on the plant of the spec without its base (gravity along the joint axes) misses
    it by the uncompensated gravity over the stiffness."""
    robot = gen["planar2_wall"]
    task = ctl.TaskSpace(robot, ("x", "z"))
    q0 = np.array([0.3, 1.2])
    target = task.x(q0) + np.array([0.05, -0.03])

    def ref(t: float) -> TaskReference:
        return TaskReference(target, np.zeros(2), np.zeros(2))

    def settle(plant_spec: Any) -> np.ndarray:
        M, K = 2.0, 4000.0
        imp = ctl.TargetImpedance(M, 2 * np.sqrt(M * K), K, 2)
        law = ctl.ConventionalImpedance(robot, task, imp, 1e-3)
        res = simulate(PinocchioPlant(plant_spec), law, ref, 0.6, q0=q0, qd0=np.zeros(2))
        return res.extra["x"][-1]

    assert np.abs(settle(robot.spec) - target).max() < 1e-5
    doc = _planar_wall_doc()
    del doc["base"]
    miss = np.abs(settle(parse_spec(doc, "planar2_wall.yaml")) - target).max()
    assert miss > 1e-3  # ~ m g / K: 3 kg * 9.81 / 4000 N/m ~ 7 mm


# ---------------------------------------------------------------------------------------------
# the spec field, the manifest, URDF specs


def test_manifest_records_the_base(gen) -> None:
    robot = gen["scara_tilt"]
    man = json.loads((Path(robot.folder) / "manifest.json").read_text())
    rec = man["base_frame"]
    assert rec == base_record(robot.spec)
    assert rec["xyz"] == TILT["xyz"] and rec["rpy"] == TILT["rpy"] and rec["angle_unit"] == "deg"
    assert _rel(rec["matrix"], _T(TILT, deg=True)) <= RTOL
    assert rec["gravity_world"] == G_WORLD
    assert _rel(rec["gravity_base"], _rpy_matrix(np.radians(TILT["rpy"])).T @ G_WORLD) <= RTOL
    # the kinematics are documented in the world frame
    for fn in ("fk", "J", "Jdot", "Jdot_qd"):
        doc = man["functions"][fn]["docstring"]
        assert "world" in doc and "base frame" not in doc and "base axes" not in doc, fn
    # a spec without a base records none (the shipped folders stay byte-identical)
    shipped = json.loads((ROOT / "generated" / "planar2_pointmass" / "manifest.json").read_text())
    assert "base_frame" not in shipped
    assert "base frame" in shipped["functions"]["fk"]["docstring"]


@pytest.mark.parametrize(
    "base", [None, {}, {"xyz": [0, 0, 0]}, {"xyz": [0, 0, 0], "rpy": [0, 0, 0]}]
)
def test_an_identity_base_is_no_base(base: Any) -> None:
    doc = _scara(None, G_WORLD, "scara_std")
    if base is not None:
        doc["base"] = base
    spec = parse_spec(doc, "scara_std.yaml")
    assert spec.base == Placement() and base_record(spec) is None
    assert spec.base_gravity == spec.gravity
    plain = parse_spec(_scara(None, G_WORLD, "scara_std"), "scara_std.yaml")
    assert chain_from_spec(spec) == chain_from_spec(plain)


def test_rad_base_angles_are_range_checked() -> None:
    doc = _planar_wall_doc()
    doc["base"]["rpy"] = [90, 0, 0]  # degrees written under angle_unit: rad
    with pytest.raises(SpecError, match=r"^planar2_wall\.yaml: base\.rpy\[0\]: 90 rad is outside"):
        parse_spec(doc, "planar2_wall.yaml")


def _urdf_spec(base: dict | None, gravity: Any) -> dict:
    """A 3-joint ``convention: urdf`` spec (as `regdyn urdf` writes it), tilted axes."""
    link = {"mass": 1.5, "com": [0.1, 0.02, -0.03], "inertia": [0.02, 0.03, 0.025, 0.001, 0, 0]}
    doc = {
        "name": "urdf_arm",
        "convention": "urdf",
        "angle_unit": "rad",
        "gravity": [float(v) for v in gravity],
        "tool": {"xyz": [0.1, 0, 0]},
        "links": [
            {"joint": "revolute", "origin": {"xyz": [0, 0, 0.3], "rpy": [0, 0, 0]},
             "axis": [0, 0, 1], **link},
            {"joint": "revolute", "origin": {"xyz": [0.1, 0, 0.2], "rpy": [0.3, 0, 0]},
             "axis": [0, 1, 0], **link},
            {"joint": "prismatic", "origin": {"xyz": [0.4, 0, 0], "rpy": [0, 0.2, 0]},
             "axis": [0.6, 0, 0.8], **link},
        ],
    }  # fmt: skip
    if base is not None:
        doc["base"] = base
    return doc


def test_a_urdf_convention_spec_may_carry_a_base() -> None:
    base = {"xyz": [1.0, 2.0, 0.5], "rpy": [0.0, math.pi, 0.7]}  # a ceiling mount, turned
    spec = parse_spec(_urdf_spec(base, G_WORLD), "urdf_arm.yaml")
    R = _rpy_matrix(base["rpy"])
    twin = parse_spec(_urdf_spec(None, R.T @ G_WORLD), "urdf_arm.yaml")
    assert _dynamics_gap(RecursiveModel(spec), RecursiveModel(twin), 3) <= RTOL
    model = build_model(spec)
    data = model.createData()
    for q, qd, qdd in _states(3, 16, 3):
        want = pin.rnea(model, data, q, qd, qdd) + viscous_coulomb(spec, qd)
        assert _rel(RecursiveModel(spec).tau(q, qd, qdd), want) <= RTOL
        T, *_ = _pin_kinematics(spec, q, qd)
        assert _rel(T, _T(base, deg=False) @ chain_from_spec(twin).tool_pose(q)) <= RTOL


def test_a_urdf_front_end_file_refuses_a_base_transform(tmp_path: Path) -> None:
    """In a URDF spec file (``urdf:``) ``base`` is the chain's base link: a transform there is
    refused with a pointer to where it goes."""
    p = tmp_path / "arm.yaml"
    p.write_text("urdf: arm.urdf\nbase: {xyz: [0, 0, 1], rpy: [0, 0, 0]}\ntip: tool0\n")
    with pytest.raises(SpecError, match=r"^arm\.yaml: base: in a URDF spec file `base` names"):
        read_spec(p)
