"""URDF front end (`regdyn.urdf`, `regdyn urdf`): vendor URDFs of `example-robot-data` against
Pinocchio's own model of the same file.

The reference never goes through regdyn's chain: it is ``pinocchio.buildModelFromUrdf`` of the
URDF, reduced with ``buildReducedModel`` (joints off the base-to-tip path locked at neutral),
with gravity ``[0, 0, -9.81]`` of the base link frame rotated into the URDF's world. The
generated closed-form functions (derived from the spec `regdyn urdf` writes) must match it at
random states to 1e-9 relative: tau (rnea + <dynamics> damping and friction), H, g, C, the
tip frame's pose and Jacobians, and ``Y theta = tau``. Sub-chains of the Panda, the UR5 and a
Talos humanoid's arm (a tree: legs, torso, other arm, head and fingers locked), and the whole
Panda (7 DOF) and UR5 (6 DOF): about 10 s for the two whole arms here, so all run in CI.
"""

from __future__ import annotations

import importlib.metadata
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from regdyn.cli import main as cli
from regdyn.derive.generate import generate
from regdyn.identify import joint_limits
from regdyn.runtime.loader import load_folder
from regdyn.urdf import UrdfError, spec_from_urdf, urdf_chain

RTOL = 1e-9
ROBOTS = Path(
    str(
        importlib.metadata.distribution("example-robot-data").locate_file(
            "cmeel.prefix/share/example-robot-data/robots"
        )
    )
)
PANDA = ROBOTS / "panda_description/urdf/panda.urdf"
UR5 = ROBOTS / "ur_description/urdf/ur5_robot.urdf"
TALOS = ROBOTS / "talos_data/robots/talos_reduced.urdf"

CASES = {
    "panda3": (PANDA, "panda_link0", "panda_link3"),
    "ur5_3": (UR5, "base_link", "forearm_link"),
    "talos_arm4": (TALOS, "torso_2_link", "arm_left_4_link"),
    "panda": (PANDA, "panda_link0", "panda_hand"),
    "ur5": (UR5, "base_link", "tool0"),
}


def assert_close(a, b, what: str) -> None:
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, f"{what}: shape {a.shape} != {b.shape}"
    scale = max(1.0, float(np.abs(b).max(initial=0.0)))
    err = float(np.abs(a - b).max(initial=0.0))
    assert err <= RTOL * scale, f"{what}: max error {err:.3e} > {RTOL:g} * {scale:.3e}"


class Reference:
    """Pinocchio's reduced model of the URDF chain, seen from the base link frame."""

    def __init__(self, urdf: Path, base: str, tip: str) -> None:
        full = pin.buildModelFromUrdf(str(urdf))
        fb, ft = full.getFrameId(base, pin.BODY), full.getFrameId(tip, pin.BODY)
        path = list(full.supports[full.frames[ft].parentJoint])
        path = path[path.index(full.frames[fb].parentJoint) + 1 :]
        lock = [j for j in range(1, full.njoints) if j not in path]
        self.model = pin.buildReducedModel(full, lock, pin.neutral(full))
        self.data = self.model.createData()
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        self.base = self.data.oMf[self.model.getFrameId(base, pin.BODY)].copy()
        self.model.gravity.linear = self.base.rotation @ np.array([0.0, 0.0, -9.81])
        self.tip = self.model.getFrameId(tip, pin.BODY)

    def friction(self, qd: np.ndarray) -> np.ndarray:
        return self.model.damping * qd + self.model.friction * np.sign(qd)


@pytest.fixture(scope="module", params=list(CASES))
def case(request, tmp_path_factory):
    urdf, base, tip = CASES[request.param]
    out = tmp_path_factory.mktemp(request.param)
    text, spec = spec_from_urdf(urdf, base, tip, request.param)
    spec_path = out / f"{request.param}.yaml"
    spec_path.write_text(text)
    robot = load_folder(generate(spec_path, out / "gen"))
    return request.param, robot, Reference(urdf, base, tip)


def _states(n: int, seed: int, k: int = 5):
    rng = np.random.default_rng(seed)
    return [tuple(rng.uniform(-1.5, 1.5, n) for _ in range(3)) for _ in range(k)]


def test_generated_functions_match_pinocchio_urdf_model(case):
    name, r, ref = case
    m, d = ref.model, ref.data
    R = ref.base.rotation.T
    for k, (q, qd, qdd) in enumerate(_states(m.nq, seed=len(name))):
        at = f"{name} state {k}"
        tau = pin.rnea(m, d, q, qd, qdd) + ref.friction(qd)
        assert_close(r.tau(q, qd, qdd), tau, f"{at}: tau vs rnea + friction")
        assert_close(r.Y(q, qd, qdd) @ r.theta, tau, f"{at}: Y theta")
        M = pin.crba(m, d, q)
        assert_close(r.H(q), np.triu(M) + np.triu(M, 1).T, f"{at}: H vs crba")
        assert_close(r.g(q), pin.computeGeneralizedGravity(m, d, q), f"{at}: g")
        assert_close(r.C(q, qd), pin.computeCoriolisMatrix(m, d, q, qd), f"{at}: C")
        pin.forwardKinematics(m, d, q, qd, np.zeros(m.nv))
        pin.updateFramePlacements(m, d)
        pin.computeJointJacobians(m, d, q)
        pose = (ref.base.inverse() * d.oMf[ref.tip]).homogeneous
        assert_close(r.fk(q), pose, f"{at}: fk of the tip link")
        J = pin.getFrameJacobian(m, d, ref.tip, pin.LOCAL_WORLD_ALIGNED)
        assert_close(r.J(q), np.vstack([R @ J[:3], R @ J[3:]]), f"{at}: J of the tip link")
        pin.computeJointJacobiansTimeVariation(m, d, q, qd)
        Jd = pin.getFrameJacobianTimeVariation(m, d, ref.tip, pin.LOCAL_WORLD_ALIGNED)
        assert_close(r.Jdot(q, qd), np.vstack([R @ Jd[:3], R @ Jd[3:]]), f"{at}: Jdot")
    # the URDF's <limit> elements reach the manifest, and the excitation's bounds from them
    for j, lim in enumerate(r.limits):
        assert lim["velocity"] == m.velocityLimit[j] and lim["effort"] == m.effortLimit[j]
        assert (lim["lower"], lim["upper"]) == (m.lowerPositionLimit[j], m.upperPositionLimit[j])
    q0, q_range, qd_max = joint_limits(r, margin=0.1)
    lo, hi = m.lowerPositionLimit, m.upperPositionLimit
    np.testing.assert_allclose([q0, q_range], [(lo + hi) / 2, 0.9 * (hi - lo) / 2], rtol=1e-12)
    np.testing.assert_allclose(qd_max, 0.9 * m.velocityLimit, rtol=1e-12)


def test_spec_text_is_deterministic_and_names_its_source():
    a, spec = spec_from_urdf(*CASES["talos_arm4"], "talos_arm4")
    b, _ = spec_from_urdf(*CASES["talos_arm4"], "talos_arm4")
    assert a == b and spec.convention == "urdf" and spec.n == 4
    chain = urdf_chain(*CASES["talos_arm4"])
    assert "talos_reduced.urdf" in a and chain.sha256[:16] in a
    # a humanoid tree: legs, torso, the other arm, the head and this arm's wrist are locked
    assert {"leg_left_1_joint", "torso_2_joint", "arm_right_1_joint", "arm_left_5_joint"} <= set(
        chain.locked
    )
    assert chain.joints == tuple(f"arm_left_{i}_joint" for i in range(1, 5))
    lim = dict(spec.links[0].limits)
    assert set(lim) == {"lower", "upper", "velocity", "effort"} and lim["lower"] < lim["upper"]


def test_panda_damping_becomes_viscous_friction():
    _, spec = spec_from_urdf(*CASES["panda3"], "panda3")
    assert [lk.viscous for lk in spec.links] == [0.003] * 3  # <dynamics damping="0.003"/>


_INERT = (
    '<inertial><mass value="{m}"/><origin xyz="0 0 0.1"/><inertia ixx="{ixx}" iyy="0.01" '
    'izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
)


def _tiny(tmp_path: Path, j2: str = "revolute", extra: str = "", m2: str = "1.0", ixx="0.01"):
    inert2 = "" if m2 == "none" else _INERT.format(m=m2, ixx=ixx)
    text = f"""<robot name="tiny">
<link name="base"/>
<link name="l1">{_INERT.format(m=1.0, ixx=0.01)}</link>
<link name="l2">{inert2}</link>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
<origin xyz="0 0 0.3" rpy="0.1 0.2 0.3"/><limit lower="-1" upper="1" effort="10" velocity="2"/>
</joint>
<joint name="j2" type="{j2}"><parent link="l1"/><child link="l2"/><axis xyz="0.6 0 0.8"/>
<origin xyz="0.1 0 0.2"/><limit lower="-1" upper="1" effort="10" velocity="2"/>{extra}</joint>
</robot>"""
    p = tmp_path / "tiny.urdf"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "kw, base, tip, match",
    [
        ({}, "base", "l9", r"tiny.urdf: --tip 'l9': no such link \(links: .*l2"),
        ({}, "l2", "base", r"tiny.urdf: --tip 'base' is not below --base 'l2'"),
        ({"j2": "floating"}, "base", "l2", r"tiny.urdf: joint 'j2': floating joint in the chain"),
        ({"j2": "planar"}, "base", "l2", r"tiny.urdf: joint 'j2': planar joint in the chain"),
        (
            {"extra": '<mimic joint="j1" multiplier="2"/>'},
            "base",
            "l2",
            r"tiny.urdf: joint 'j2': mimic joint in the chain",
        ),
        ({"m2": "none"}, "base", "l2", r"tiny.urdf: link 'l2' .*no mass.*--allow-massless"),
        (
            {"ixx": "0.05"},
            "base",
            "l2",
            r"tiny.urdf: link 'l2' \(moved by joint 'j2'\): <inertial><inertia>: .*triangle",
        ),
    ],
)
def test_bad_urdf_is_refused_naming_file_and_element(tmp_path, kw, base, tip, match):
    with pytest.raises(UrdfError, match=match):
        spec_from_urdf(_tiny(tmp_path, **kw), base, tip)


def test_general_axis_continuous_and_prismatic_joints(tmp_path):
    """A tilted axis (0.6, 0, 0.8), continuous and prismatic joints: the spec's own Pinocchio
    model (regdyn's chain) equals Pinocchio's model of the URDF."""
    from regdyn.runtime.pin_model import build_model

    for j2 in ("revolute", "continuous", "prismatic"):
        p = _tiny(tmp_path, j2=j2)
        _, spec = spec_from_urdf(p, "base", "l2")
        ref = Reference(p, "base", "l2")
        mine = build_model(spec)
        md = mine.createData()
        for k, (q, qd, qdd) in enumerate(_states(2, seed=3)):
            qr = q if j2 != "continuous" else np.r_[q[0], np.cos(q[1]), np.sin(q[1])]
            tau = pin.rnea(ref.model, ref.data, qr, qd, qdd)
            assert_close(pin.rnea(mine, md, q, qd, qdd), tau, f"{j2} state {k}: rnea")
            pin.framesForwardKinematics(ref.model, ref.data, qr)
            pin.framesForwardKinematics(mine, md, q)
            pose = ref.data.oMf[ref.tip].homogeneous
            assert_close(md.oMf[mine.getFrameId("tool")].homogeneous, pose, f"{j2}: tool pose")


def test_cli_writes_the_spec_and_refuses_bad_links(tmp_path, capsys):
    out = tmp_path / "panda3.yaml"
    argv = ["urdf", str(PANDA), "--base", "panda_link0", "--tip", "panda_link3"]
    assert cli([*argv, "--name", "panda3", "-o", str(out)]) == 0
    assert out.read_text() == spec_from_urdf(*CASES["panda3"], "panda3")[0]
    assert "panda3: 3 joints; locked: panda_joint4" in capsys.readouterr().err
    assert cli(["urdf", str(PANDA), "--base", "panda_link0", "--tip", "nope"]) == 2
    assert "panda.urdf: --tip 'nope': no such link" in capsys.readouterr().err
    assert not list(tmp_path.glob(".*.tmp"))


def test_urdf_and_dh_pandas_agree_up_to_frame_conventions():
    """The Panda of the URDF (link0 to link7) and of its published modified DH table
    (bench/specs/panda7.yaml, flange left out) place every link frame alike: the URDF's link
    frames are Craig's DH frames, so the poses agree at random q."""
    from regdyn.model.chain import chain_from_spec
    from regdyn.model.spec import load_spec

    _, su = spec_from_urdf(PANDA, "panda_link0", "panda_link7", "panda_urdf")
    dh = chain_from_spec(load_spec(Path(__file__).parents[1] / "bench/specs/panda7.yaml"))
    urdf = chain_from_spec(su)
    for k, (q, _, _) in enumerate(_states(7, seed=7)):
        for i, (a, b) in enumerate(zip(urdf.link_frames(q), dh.link_frames(q), strict=True)):
            assert_close(a, b, f"state {k}: link frame {i + 1}")


def test_urdf_spec_yaml_and_direct_urdf_generate_the_same_code(tmp_path, capsys):
    """`urdf:` in a YAML spec (what `make generate ROBOT=...` takes) and `regdyn generate
    ARM.urdf --base --tip` give the same derived spec as `regdyn urdf`; the folder keeps that
    spec, its manifest the limits and both source files' hashes (staleness follows the URDF)."""
    urdf = tmp_path / "tiny.urdf"
    urdf.write_text(_tiny(tmp_path).read_text())
    wrapper = tmp_path / "arm.yaml"
    wrapper.write_text(
        "urdf: tiny.urdf\nbase: base\ntip: l2\nname: tiny\ngravity: [0, 0, -9.8]\n"
        "unknown: {l2: [mass]}\n"
    )
    out = tmp_path / "gen"
    assert cli(["generate", str(wrapper), "--out", str(out)]) == 0
    assert "tiny: 2 joints from tiny.urdf; locked: none" in capsys.readouterr().err
    kept = (out / "tiny" / "tiny.yaml").read_text()
    text, spec = spec_from_urdf(urdf, "base", "l2", "tiny", (0, 0, -9.8), unknown={"l2": ["mass"]})
    assert kept == text
    robot = load_folder(out / "tiny")
    assert robot.spec.links[1].unknown == ("mass",) and robot.unknown.any()
    assert all(nm.endswith("_2") for nm in np.array(robot.theta_names)[robot.unknown])
    assert robot.limits == ({"lower": -1.0, "upper": 1.0, "velocity": 2.0, "effort": 10.0},) * 2
    assert robot.is_stale() is False
    urdf.write_text(urdf.read_text().replace('xyz="0.1 0 0.2"', 'xyz="0.1 0 0.25"'))
    assert robot.is_stale() is True  # the URDF changed, the spec file did not

    direct = tmp_path / "gen2"
    argv = ["generate", str(urdf), "--base", "base", "--tip", "l2", "--out", str(direct)]
    assert cli([*argv, "--name", "tiny2", "--gravity", "0", "0", "-9.8"]) == 0
    kept2 = (direct / "tiny2" / "tiny2.yaml").read_text()
    assert kept2 == spec_from_urdf(urdf, "base", "l2", "tiny2", (0, 0, -9.8))[0]


@pytest.mark.parametrize(
    "body, argv, match",
    [
        ("urdf: tiny.urdf\nbase: base\n", [], r"arm.yaml: tip: .*missing|arm.yaml: .*'tip'"),
        ("urdf: tiny.urdf\nbase: base\ntip: l2\nmass: 1\n", [], r"arm.yaml: mass: unknown field"),
        ("urdf: nope.urdf\nbase: base\ntip: l2\n", [], r"cannot read URDF 'nope.urdf'"),
        ("urdf: tiny.urdf\nbase: base\ntip: l9\n", [], r"arm.yaml: tiny.urdf: --tip 'l9'"),
        ("urdf: tiny.urdf\nbase: base\ntip: l2\nunknown: {l9: [mass]}\n", [], r"unknown.l9"),
        ("urdf: tiny.urdf\nbase: base\ntip: l2\n", ["--tip", "l1"], r"apply to a \.urdf"),
    ],
)
def test_bad_urdf_spec_yaml_is_refused_naming_file_and_field(tmp_path, capsys, body, argv, match):
    _tiny(tmp_path)
    (tmp_path / "arm.yaml").write_text(body)
    out = tmp_path / "gen"
    assert cli(["generate", str(tmp_path / "arm.yaml"), "--out", str(out), *argv]) == 2
    assert re.search(match, capsys.readouterr().err)
    assert not out.exists()  # nothing written


def test_generate_urdf_needs_base_and_tip(tmp_path, capsys):
    assert cli(["generate", str(_tiny(tmp_path)), "--tip", "l2", "--out", str(tmp_path)]) == 2
    assert "tiny.urdf: a URDF needs --base LINK" in capsys.readouterr().err


def test_vendor_urdf_to_consistent_parameters_in_two_commands(tmp_path, capsys):
    """The README's two commands on the 3-joint Panda: `regdyn generate` of a URDF spec, then
    `regdyn identify --consistent -o` of a log simulated by Pinocchio's model of the URDF
    (quantized q, noisy tau). The written spec's Pinocchio model predicts another trajectory's
    torque within 1 % of its RMS on every joint (threshold fixed before the run; measured
    0.26 %, 0.0075 %, 0.13 %)."""
    from regdyn.identify import FourierTrajectory
    from regdyn.model.spec import load_spec
    from regdyn.runtime.pin_model import build_model, friction_coefficients

    (tmp_path / "arm.yaml").write_text(f"urdf: {PANDA}\nbase: panda_link0\ntip: panda_link3\n")
    assert cli(["generate", str(tmp_path / "arm.yaml"), "--out", str(tmp_path / "gen")]) == 0
    ref = Reference(*CASES["panda3"])
    rng = np.random.default_rng(0)

    def log(seed: int, dt: float):
        g = np.random.default_rng(seed)
        traj = FourierTrajectory(g.normal(0, 0.3, (3, 4)), g.normal(0, 0.3, (3, 4)),
                                 np.zeros(3), 0.6)  # fmt: skip
        t = np.arange(0, 2 * traj.period, dt)
        q, qd, qdd = traj.sample(t)
        tau = np.array([pin.rnea(ref.model, ref.data, *x) for x in zip(q, qd, qdd, strict=True)])
        return t, q, qd, qdd, tau + ref.friction(qd)

    t, q, _, _, tau = log(1, 1e-3)
    q_enc = np.round(q / 1e-5) * 1e-5
    np.savez(tmp_path / "log.npz", t=t, q=q_enc, tau=tau + rng.normal(0, 0.05, tau.shape))
    argv = ["identify", str(tmp_path / "gen" / "arm"), str(tmp_path / "log.npz"), "--cutoff"]
    assert cli([*argv, "20", "--consistent", "-o", str(tmp_path / "ident.yaml")]) == 0
    spec = load_spec(tmp_path / "ident.yaml")
    m = build_model(spec)
    d = m.createData()
    Fv, Fc = friction_coefficients(spec)
    _, q2, qd2, qdd2, tau2 = log(7, 5e-3)
    pred = np.array([pin.rnea(m, d, *x) for x in zip(q2, qd2, qdd2, strict=True)])
    pred += Fv * qd2 + Fc * np.sign(qd2)
    rms = np.sqrt(np.mean((pred - tau2) ** 2, axis=0))
    assert np.all(rms < 0.01 * np.sqrt(np.mean(tau2**2, axis=0))), rms
