"""roboticstoolbox-python's DH models with dynamics as an oracle (issue 23).

Each model (Puma560, Stanford, Panda (modified DH), IRB140, P8, UR3/5/10, TwoLink) is converted
here into a regdyn spec as a user would write it: the DH rows, masses, COMs, the inertia as the
toolbox's 3x3 matrix, and the drive as the new ``motor`` block (Jm, G, B, [Tc+, Tc-] motor side,
negative gear ratios as given). regdyn's numpy reference dynamics (Algorithm 2.1 behind the model
protocol, :class:`regdyn.runtime.recursive_model.RecursiveModel`, no generated code) and its chain
(``tool_pose``) are compared with the toolbox's pure-Python ``rne_python``, its compiled ``rne``,
``inertia``, ``gravload`` and ``fkine`` at seeded random states, to 1e-12 relative.

The P8 (base Ry(90 deg), a prismatic first joint) and the TwoLink (base Rx(90 deg)) keep their
base transforms on both sides: the spec's ``base: {xyz, rpy}`` with the toolbox's gravity in the
world frame, so the torques, the gravity, ``fkine`` (a world pose) and ``jacob0`` (world axes,
against the spec's Pinocchio model) exercise the base, and the generated code of the TwoLink is
compared too; a control test shows the same specs without ``base`` fail.

Coulomb friction is compared as the toolbox has it: the Puma560's and P8's ``Tc+ != -Tc-`` go
into the motor block as the pair, regdyn carries it as ``Fc sign(qd) + Fo [qd != 0]``, and the
states include qd of both signs and qd = 0 entries. A test checks on the toolbox itself that it
applies ``|G| Tc+`` for qd > 0 and ``|G| Tc-`` for qd < 0 (joint velocity, also for a negative
gear ratio), and a control shows that the symmetric part alone misses the Puma560's torque.

The compiled ``rne`` of the P8 with its base transform disagrees with ``rne_python`` (relative
difference ~5), and so does ``gravload``, which calls it: a toolbox bug, recorded below as an
expected failure; the P8 is compared with ``rne_python`` alone (its gravity: ``rne_python`` at
rest).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import yaml

from regdyn.derive.generate import generate
from regdyn.model.chain import chain_from_spec
from regdyn.model.spec import SpecWarning, parse_spec
from regdyn.runtime.loader import load_folder
from regdyn.runtime.pin_model import TOOL_FRAME, build_model
from regdyn.runtime.recursive_model import RecursiveModel

rtb = pytest.importorskip("roboticstoolbox")

MODELS = ("Puma560", "Stanford", "Panda", "IRB140", "P8", "UR3", "UR5", "UR10", "TwoLink")
WITH_BASE = ("P8", "TwoLink")
#: the toolbox's compiled rne (and gravload, which calls it) is wrong for these (see above)
RNE_BUG = ("P8",)
RTOL = 1e-12
STATES = 4


def _toolbox(name: str) -> Any:
    """The toolbox's model as shipped (asymmetric Coulomb friction included)."""
    return getattr(rtb.models.DH, name)()


def _symmetrized(doc: dict[str, Any]) -> dict[str, Any]:
    """The spec with each motor's Coulomb pair replaced by its symmetric part (the control)."""
    for lk in doc["links"]:
        tc_plus, tc_minus = lk["motor"]["coulomb"]
        lk["motor"]["coulomb"] = (tc_plus - tc_minus) / 2
    return doc


def _rpy(R: np.ndarray) -> list[float]:
    """URDF's fixed-axis roll, pitch, yaw of R = Rz(y) Ry(p) Rx(r)."""
    return [
        math.atan2(R[2, 1], R[2, 2]),
        math.asin(max(-1.0, min(1.0, -R[2, 0]))),
        math.atan2(R[1, 0], R[0, 0]),
    ]


def _triangle_ok(I: np.ndarray) -> bool:
    e = np.linalg.eigvalsh(I)
    return bool(e[0] + e[1] >= e[2] * (1 - 1e-9))


def to_spec(robot: Any, name: str) -> dict[str, Any]:
    """The regdyn spec (as YAML would give it) of a toolbox DH model."""
    links = []
    for lk in robot.links:
        prismatic = bool(lk.isprismatic)
        I = np.asarray(lk.I, dtype=float)
        row: dict[str, Any] = {
            "joint": "prismatic" if prismatic else "revolute",
            "alpha": float(lk.alpha),
            "a": float(lk.a),
            # the toolbox adds q to theta + offset (revolute) or d + offset (prismatic)
            "d": float(lk.offset) if prismatic else float(lk.d),
            "theta": float(lk.theta) if prismatic else float(lk.offset),
            "mass": float(lk.m),
            "com": [float(v) for v in lk.r],
            "inertia": I.tolist(),
            "motor": {
                "gear_ratio": float(lk.G),
                "inertia": float(lk.Jm),
                "viscous": float(lk.B),
                "coulomb": [float(v) for v in lk.Tc],
            },
        }
        if not _triangle_ok(I):
            row["allow_triangle_violation"] = "roboticstoolbox-python's data as published"
        if lk.qlim is not None:
            row["limits"] = {"lower": float(lk.qlim[0]), "upper": float(lk.qlim[1])}
        links.append(row)
    T = robot.tool.A
    doc = {
        "name": name.lower(),
        "convention": "modified" if robot.mdh else "standard",
        "angle_unit": "rad",
        "gravity": [float(v) for v in robot.gravity],  # the world frame's
        "links": links,
        "tool": {"xyz": [float(v) for v in T[:3, 3]], "rpy": _rpy(T[:3, :3])},
    }
    Tb = robot.base.A
    if not np.array_equal(Tb, np.eye(4)):
        doc["base"] = {"xyz": [float(v) for v in Tb[:3, 3]], "rpy": _rpy(Tb[:3, :3])}
    return doc


def _load(name: str, without_base: bool = False, symmetric: bool = False) -> tuple[Any, Any]:
    robot = _toolbox(name)
    doc = to_spec(robot, name)
    if without_base:
        doc.pop("base", None)
    if symmetric:
        _symmetrized(doc)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spec = parse_spec(doc, f"{name.lower()}.yaml")
    warned = sorted({w.message.where for w in caught if isinstance(w.message, SpecWarning)})
    if name == "IRB140":  # its links 2 and 3 have COMs in km and in m where mm were meant
        assert warned == ["links[1].com", "links[2].com"]
    return robot, spec


def _states(robot: Any, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    lo = np.array([lk.qlim[0] if lk.qlim is not None else -np.pi for lk in robot.links])
    hi = np.array([lk.qlim[1] if lk.qlim is not None else np.pi for lk in robot.links])
    out = []
    for k in range(STATES):
        q, qd, qdd = rng.uniform(lo, hi), rng.uniform(-2, 2, robot.n), rng.uniform(-3, 3, robot.n)
        qd[k % robot.n] = 0.0  # at rest: no Coulomb term (neither Tc+ nor Tc-)
        qd[(k + 1) % robot.n] = (-1.0) ** k * abs(qd[(k + 1) % robot.n])  # both signs, surely
        out.append((q, qd, qdd))
    return out


def _close(got: np.ndarray, want: np.ndarray, scale: float, what: str) -> None:
    """max |got - want| <= RTOL * max(max |want|, scale): relative, with the model's own scale
    as the floor where the quantity is zero (TwoLink's gravity along its joint axes)."""
    err = float(np.abs(np.asarray(got) - np.asarray(want)).max())
    ref = max(float(np.abs(want).max()), scale)
    assert err <= RTOL * ref, f"{what}: |error| {err:.3g} > {RTOL:g} * {ref:.3g}"


def _gravload(name: str, robot: Any, q: np.ndarray) -> np.ndarray:
    """The toolbox's gravity torque: ``gravload``, or ``rne_python`` at rest where the compiled
    rne behind ``gravload`` is wrong (friction is zero at rest: sign(0) = 0)."""
    if name in RNE_BUG:
        z = np.zeros(robot.n)
        return robot.rne_python(q, z, z)
    return robot.gravload(q)


def _scales(robot: Any) -> tuple[float, float, float]:
    """Torque (N m), inertia (kg m^2) and length (m) scales of the model."""
    M = max(sum(float(lk.m) for lk in robot.links), 1.0)
    L = max(sum(abs(float(lk.a)) + abs(float(lk.d)) for lk in robot.links), 0.1)
    return M * 9.81 * L, M * L * L, L


@pytest.fixture(scope="module", params=MODELS)
def pair(request: pytest.FixtureRequest) -> tuple[str, Any, Any, RecursiveModel]:
    robot, spec = _load(request.param)
    return request.param, robot, spec, RecursiveModel(spec)


def test_inverse_dynamics_matches_rne_python_and_rne(pair) -> None:
    name, robot, _, model = pair
    t_scale = _scales(robot)[0]
    for k, (q, qd, qdd) in enumerate(_states(robot, 1)):
        tau = model.tau(q, qd, qdd)
        _close(tau, robot.rne_python(q, qd, qdd), t_scale, f"{name} rne_python, state {k}")
        if name not in RNE_BUG:
            _close(tau, robot.rne(q, qd, qdd), t_scale, f"{name} rne (compiled), state {k}")


def test_mass_matrix_matches_inertia(pair) -> None:
    name, robot, _, model = pair
    j_scale = _scales(robot)[1]
    for k, (q, _, _) in enumerate(_states(robot, 2)):
        _close(model.H(q), robot.inertia(q), j_scale, f"{name} inertia, state {k}")


def test_gravity_matches_gravload(pair) -> None:
    name, robot, _, model = pair
    t_scale = _scales(robot)[0]
    for k, (q, _, _) in enumerate(_states(robot, 3)):
        want = _gravload(name, robot, q)
        _close(model.g(q), want, t_scale, f"{name} gravload, state {k}")


def test_velocity_terms_match(pair) -> None:
    """C(q, qd) qd (Christoffel C) and the friction: rne_python at qdd = 0 less gravload, less
    the toolbox's own friction (``Link.friction`` returns it with the sign of a reaction)."""
    name, robot, _, model = pair
    t_scale = _scales(robot)[0]
    z = np.zeros(robot.n)
    for k, (q, qd, _) in enumerate(_states(robot, 4)):
        want = robot.rne_python(q, qd, z) - _gravload(name, robot, q)
        friction = -np.array([lk.friction(v) for lk, v in zip(robot.links, qd)])
        _close(model.tau(q, qd, z) - model.g(q), want, t_scale, f"{name} C qd + F, state {k}")
        _close(model.C(q, qd) @ qd, want - friction, t_scale, f"{name} C qd, state {k}")


def test_tool_pose_matches_fkine(pair) -> None:
    name, robot, spec, _ = pair
    chain = chain_from_spec(spec)
    L = _scales(robot)[2]
    for k, (q, _, _) in enumerate(_states(robot, 5)):
        got, want = chain.tool_pose(q), robot.fkine(q).A
        _close(got[:3, :3], want[:3, :3], 1.0, f"{name} fkine rotation, state {k}")
        _close(got[:3, 3], want[:3, 3], L, f"{name} fkine position, state {k}")


def test_world_jacobian_matches_jacob0(pair) -> None:
    """The Pinocchio model of the spec (joint 1 placed at the base) and the toolbox's jacob0:
    the tool Jacobian in world axes, base rotation included."""
    name, robot, spec, _ = pair
    model = build_model(spec)
    data = model.createData()
    fid = model.getFrameId(TOOL_FRAME)
    L = _scales(robot)[2]
    for k, (q, _, _) in enumerate(_states(robot, 8)):
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        want = robot.jacob0(q)
        _close(J[:3], want[:3], L, f"{name} jacob0 v rows, state {k}")
        _close(J[3:], want[3:], 1.0, f"{name} jacob0 w rows, state {k}")


def test_generated_two_link_with_its_base(tmp_path) -> None:
    """The generated code of the TwoLink (base Rx(90 deg)): tau, g, fk and J against
    rne_python, gravload, fkine and jacob0."""
    robot, spec = _load("TwoLink")
    path = tmp_path / "twolink.yaml"
    path.write_text(yaml.safe_dump(to_spec(robot, "TwoLink"), sort_keys=False))
    gen = load_folder(generate(path, tmp_path / "gen"))
    assert gen.spec.base.steps
    t_scale, _, L = _scales(robot)
    for k, (q, qd, qdd) in enumerate(_states(robot, 9)):
        _close(gen.tau(q, qd, qdd), robot.rne_python(q, qd, qdd), t_scale, f"tau, state {k}")
        _close(gen.g(q), robot.gravload(q), t_scale, f"g, state {k}")
        T = robot.fkine(q).A
        _close(gen.fk(q)[:3, :3], T[:3, :3], 1.0, f"fk rotation, state {k}")
        _close(gen.fk(q)[:3, 3], T[:3, 3], L, f"fk position, state {k}")
        _close(gen.J(q), robot.jacob0(q), L, f"J, state {k}")


def test_motor_block_is_what_the_toolbox_adds() -> None:
    """Without the motor blocks the Puma560 misses exactly the toolbox's G^2 Jm qdd and friction
    (the drive matters: the test cannot pass with the motor data ignored)."""
    robot, spec = _load("Puma560")
    doc = to_spec(robot, "Puma560")
    for lk in doc["links"]:
        del lk["motor"]
    bare = RecursiveModel(parse_spec(doc, "puma560.yaml"))
    q, qd, qdd = _states(robot, 6)[0]
    drive = np.array(
        [
            lk.G**2 * lk.Jm * a - lk.friction(v, coulomb=True)
            for lk, v, a in zip(robot.links, qd, qdd)
        ]
    )
    _close(RecursiveModel(spec).tau(q, qd, qdd) - bare.tau(q, qd, qdd), drive, 1.0, "drive")
    assert np.abs(drive).max() > 0.1 * np.abs(robot.rne_python(q, qd, qdd)).max()


@pytest.mark.parametrize("name", WITH_BASE)
def test_without_its_base_the_comparison_fails(name: str) -> None:
    """Control: the same spec without ``base`` (gravity unrotated, fk in the base frame) misses
    the toolbox's gravity and pose by far more than the tolerance: the base is what passes."""
    robot, spec = _load(name, without_base=True)
    assert spec.base.steps == ()
    model, chain = RecursiveModel(spec), chain_from_spec(spec)
    t_scale, _, L = _scales(robot)
    g_err = pose_err = 0.0
    for q, _, _ in _states(robot, 3):
        g_err = max(g_err, float(np.abs(model.g(q) - _gravload(name, robot, q)).max()) / t_scale)
        pose_err = max(pose_err, float(np.abs(chain.tool_pose(q) - robot.fkine(q).A).max()) / L)
    assert g_err > 1e3 * RTOL and pose_err > 1e3 * RTOL, (g_err, pose_err)


@pytest.mark.xfail(reason="toolbox bug: compiled rne with a prismatic first joint and a base")
def test_toolbox_compiled_rne_of_p8_with_its_base() -> None:
    robot = rtb.models.DH.P8()
    q, qd, qdd = _states(robot, 7)[0]
    _close(robot.rne(q, qd, qdd), robot.rne_python(q, qd, qdd), 1.0, "P8 rne vs rne_python")


@pytest.mark.parametrize("name", ("Puma560", "P8"))
def test_toolbox_applies_tc_plus_for_positive_joint_velocity(name: str) -> None:
    """On the toolbox itself, not through regdyn: a tiny joint velocity +eps (-eps) adds
    ``|G| Tc+`` (``|G| Tc-``) to rne_python's torque at rest, by the joint velocity's sign, for
    negative gear ratios too (Puma560 joints 1 and 3). This is the convention the spec's
    ``coulomb: [Tc_plus, Tc_minus]`` follows."""
    robot = _toolbox(name)
    q = _states(robot, 10)[0][0]
    z = np.zeros(robot.n)
    rest = robot.rne_python(q, z, z)
    eps = 1e-9  # velocity terms O(eps): far below the tolerance
    asymmetric = 0
    for j, lk in enumerate(robot.links):
        e = np.zeros(robot.n)
        e[j] = eps
        up = robot.rne_python(q, e, z) - rest
        down = robot.rne_python(q, -e, z) - rest
        tc_plus, tc_minus = (abs(float(lk.G)) * float(v) for v in lk.Tc)
        assert abs(up[j] - tc_plus) <= 1e-6 * max(1.0, abs(tc_plus)), (j, up[j], tc_plus)
        assert abs(down[j] - tc_minus) <= 1e-6 * max(1.0, abs(tc_minus)), (j, down[j], tc_minus)
        asymmetric += tc_plus != -tc_minus
    assert asymmetric == robot.n - (2 if name == "P8" else 0)  # P8: 2 joints without a drive


def test_asymmetric_coulomb_is_its_own_parameter() -> None:
    """The Puma560's spec carries the asymmetry as Fo_j (one per joint) and its values are the
    toolbox's ``|G| (Tc+ + Tc-) / 2``."""
    robot, spec = _load("Puma560")
    model = RecursiveModel(spec)
    names = list(model.theta_names)
    for j, lk in enumerate(robot.links):
        fo = abs(float(lk.G)) * (float(lk.Tc[0]) + float(lk.Tc[1])) / 2
        fc = abs(float(lk.G)) * (float(lk.Tc[0]) - float(lk.Tc[1])) / 2
        assert model.theta[names.index(f"Fo_{j + 1}")] == pytest.approx(fo, rel=1e-14)
        assert model.theta[names.index(f"Fc_{j + 1}")] == pytest.approx(fc, rel=1e-14)


def test_symmetric_coulomb_alone_fails_the_puma560() -> None:
    """Control: the same Puma560 spec with each motor's Coulomb pair replaced by its symmetric
    part (the only form regdyn took before) misses rne_python by far more than the tolerance,
    while the asymmetric spec passes (test_inverse_dynamics_matches_rne_python_and_rne)."""
    robot, spec = _load("Puma560", symmetric=True)
    assert "Fo_1" not in RecursiveModel(spec).theta_names  # the symmetric layout
    model = RecursiveModel(spec)
    t_scale = _scales(robot)[0]
    err = max(
        float(np.abs(model.tau(q, qd, qdd) - robot.rne_python(q, qd, qdd)).max())
        for q, qd, qdd in _states(robot, 1)
    )
    assert err > 1e6 * RTOL * t_scale, err


@pytest.mark.slow  # a 6-DOF derivation: ~40 s here; the 3-DOF tests/test_coulomb_asym.py runs in CI
def test_generated_puma560_with_asymmetric_coulomb(tmp_path) -> None:
    """The generated code of the toolbox's Puma560 (motor blocks, asymmetric Tc, negative gear
    ratios): tau, Y theta, Y_base theta_base (1e-10) and Y_sl(q, qd, qd, qdd) theta against
    rne_python, and qdd inverts it, at states with qd of both signs and at rest."""
    robot, spec = _load("Puma560")
    path = tmp_path / "puma560_rtb.yaml"
    doc = to_spec(robot, "Puma560")
    doc["name"] = "puma560_rtb"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    gen = load_folder(generate(path, tmp_path / "gen"))
    assert [n for n in gen.theta_names if n.startswith("Fo_")] == [f"Fo_{j}" for j in range(1, 7)]
    t_scale = _scales(robot)[0]
    for k, (q, qd, qdd) in enumerate(_states(robot, 11)):
        want = robot.rne_python(q, qd, qdd)
        _close(gen.tau(q, qd, qdd), want, t_scale, f"tau, state {k}")
        _close(gen.Y(q, qd, qdd) @ gen.theta, want, t_scale, f"Y theta, state {k}")
        # base parameters: K's coefficients are snapped to decimals within 1e-11 (derive/base.py),
        # which costs 1.6e-9 N m here with or without the offsets: held to 1e-10 relative
        yb = gen.Y_base(q, qd, qdd) @ gen.theta_base
        assert float(np.abs(yb - want).max()) <= 1e-10 * t_scale, f"Y_base, state {k}"
        _close(gen.Y_sl(q, qd, qd, qdd) @ gen.theta, want, t_scale, f"Y_sl, state {k}")
        # forward dynamics solves with H (cond ~1e3 here): 1e-9
        err = float(np.abs(gen.qdd(q, qd, want) - qdd).max())
        assert err <= 1e-9 * max(1.0, float(np.abs(qdd).max())), (k, err)
