"""The numeric Algorithm 2.1 (runtime/recursive.py) against Pinocchio (runtime/pin_model.py).

For every shipped spec (robots/*.yaml), every test spec (tests/specs/*.yaml) and two specs written
here (standard and modified DH, mixed revolute/prismatic, products of inertia, friction,
armature, payload), at seeded random states:

* ``Y16 @ theta16 == pin.rnea + Fv qd + Fc sign(qd)`` (rnea includes ``armature * qdd``),
* ``Y16 @ map_10_to_16 @ theta10 == tau`` too,
* the mass matrix from the columns ``Y(q, 0, e_k)`` without gravity == ``pin.crba``.

The kinematics (regdyn/model/chain.py, shared by both sides) are checked separately against the
textbook DH matrices written out below.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from regdyn.model.chain import chain_from_spec
from regdyn.model.parameters import body_theta16, map_10_to_16, theta10, theta16
from regdyn.model.spec import Payload, RobotSpec, load_spec, parse_spec_text
from regdyn.runtime.pin_model import EE_FRAME, build_model, friction_coefficients, viscous_coulomb
from regdyn.runtime.recursive import RecursiveRegressor, regressor
from regdyn.runtime.recursive_model import RecursiveModel

ROOT = Path(__file__).resolve().parent.parent
SPEC_FILES = sorted((ROOT / "robots").glob("*.yaml")) + sorted(
    (ROOT / "tests" / "specs").glob("*.yaml")
)
N_STATES = 60
RTOL = 1e-9

# 3 DOF, standard DH, revolute-prismatic-revolute, arbitrary com, products of inertia, payload
MIXED_STANDARD = """
name: mixed_standard
convention: standard
angle_unit: deg
gravity: [0.3, -1.2, -9.81]
links:
  - {joint: revolute, alpha: 90, a: 0.1, d: 0.3, theta: 10, mass: 2.0, com: [0.05, -0.02, 0.1],
     inertia: [0.02, 0.03, 0.025, 0.001, -0.002, 0.0015], armature: 0.1,
     friction: {viscous: 0.5, coulomb: 0.3}}
  - {joint: prismatic, alpha: -90, a: 0.05, d: 0.2, theta: 30, mass: 1.5, com: [0.01, 0.03, -0.1],
     inertia: [0.01, 0.012, 0.008, -0.001, 0.0005, 0.0008], armature: 0.2,
     friction: {viscous: 1.0, coulomb: 0.7}}
  - {joint: revolute, alpha: 45, a: 0.2, d: -0.05, theta: -20, mass: 0.8, com: [0.1, 0.02, 0.03],
     inertia: [0.005, 0.004, 0.006, 0.0003, -0.0002, 0.0001], armature: 0.05,
     friction: {viscous: 0.1, coulomb: 0.2}}
payload: {mass: 0.5, com: [0.02, 0.01, 0.05],
          inertia: [0.001, 0.002, 0.0015, 0.0001, 0.0002, -0.0001]}
"""

# 4 DOF, modified DH, prismatic first and third joints, radians, no payload (every inertia
# physical: principal moments satisfy the triangle inequality, which the spec loader checks)
MIXED_MODIFIED = """
name: mixed_modified
convention: modified
angle_unit: rad
gravity: [0.0, 0.0, -9.81]
links:
  - {joint: prismatic, alpha: 0.0, a: 0.0, d: 0.1, theta: 0.3, mass: 3.0, com: [0.02, 0.01, -0.05],
     inertia: [0.03, 0.02, 0.04, 0.002, 0.001, -0.001], armature: 0.3,
     friction: {viscous: 2.0, coulomb: 1.0}}
  - {joint: revolute, alpha: -1.5707963267948966, a: 0.1, d: 0.05, theta: 0.2, mass: 2.0,
     com: [0.15, 0.0, 0.02], inertia: [0.01, 0.05, 0.05, 0.0, 0.003, 0.0], armature: 0.1}
  - {joint: prismatic, alpha: 1.2, a: 0.3, d: 0.0, theta: -0.4, mass: 1.0, com: [0.0, 0.04, 0.1],
     inertia: [0.008, 0.008, 0.002, 0.0001, 0.0, 0.0002], friction: {coulomb: 0.4}}
  - {joint: revolute, alpha: 0.7, a: 0.05, d: 0.12, theta: 1.0, mass: 0.5, com: [0.01, 0.02, 0.03],
     inertia: [0.002, 0.003, 0.0015, -0.0002, 0.0001, 0.0003], armature: 0.02,
     friction: {viscous: 0.05}}
"""

TEMP_SPECS = {"mixed_standard": MIXED_STANDARD, "mixed_modified": MIXED_MODIFIED}


def _load(key: str) -> RobotSpec:
    if key in TEMP_SPECS:
        return parse_spec_text(TEMP_SPECS[key], source=f"{key}.yaml")
    return load_spec(key)


SPEC_KEYS = [str(p) for p in SPEC_FILES] + list(TEMP_SPECS)
SPEC_IDS = [Path(k).stem for k in SPEC_KEYS]


@pytest.fixture(scope="module", params=SPEC_KEYS, ids=SPEC_IDS)
def robot(request):
    spec = _load(request.param)
    model = build_model(spec)
    return spec, model, model.createData(), RecursiveRegressor(spec)


def _states(spec: RobotSpec, seed: int, count: int = N_STATES):
    """Seeded random (q, qd, qdd); every 10th state has some zero velocities (sign(0) = 0)."""
    rng = np.random.default_rng(seed)
    rev = np.array([lk.joint == "revolute" for lk in spec.links])
    for k in range(count):
        q = np.where(rev, rng.uniform(-math.pi, math.pi, spec.n), rng.uniform(-0.5, 0.5, spec.n))
        qd = rng.uniform(-3.0, 3.0, spec.n)
        qdd = rng.uniform(-5.0, 5.0, spec.n)
        if k % 10 == 0:
            qd[rng.random(spec.n) < 0.5] = 0.0
        yield q, qd, qdd


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(1.0, np.linalg.norm(b)))


def _crba(model, data, q) -> np.ndarray:
    """Pinocchio's mass matrix, symmetrized from its upper triangle."""
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T


def test_spec_files_collected():
    # the shipped zoo is parametrized here; an empty glob would silently test only TEMP_SPECS
    assert any(Path(k).parent.name == "robots" for k in SPEC_KEYS), "no robots/*.yaml found"


def test_tau_matches_rnea_plus_friction(robot):
    spec, model, data, rr = robot
    th16 = theta16(spec)
    th10_as_16 = map_10_to_16(rr.bodies, spec.n) @ theta10(spec)
    assert rr(*next(_states(spec, 0))).shape == (spec.n, th16.size)
    worst = worst10 = 0.0
    for q, qd, qdd in _states(spec, seed=1):
        Y = rr(q, qd, qdd)
        tau = pin.rnea(model, data, q, qd, qdd) + viscous_coulomb(spec, qd)
        worst = max(worst, _rel(Y @ th16, tau))
        worst10 = max(worst10, _rel(Y @ th10_as_16, tau))
    assert worst <= RTOL, f"{spec.name}: Y16 theta16 vs rnea, worst relative error {worst:.3e}"
    assert worst10 <= RTOL, f"{spec.name}: Y16 N theta10 vs rnea, worst error {worst10:.3e}"


def test_without_gravity(robot):
    spec, model, _, rr = robot
    m0 = build_model(spec)
    m0.gravity.linear = np.zeros(3)
    d0 = m0.createData()
    th16 = theta16(spec)
    for q, qd, qdd in _states(spec, seed=2):
        tau = pin.rnea(m0, d0, q, qd, qdd) + viscous_coulomb(spec, qd)
        assert _rel(rr(q, qd, qdd, gravity=False) @ th16, tau) <= RTOL


def test_mass_matrix_matches_crba(robot):
    spec, model, data, rr = robot
    n, th16 = spec.n, theta16(spec)
    zero, eye = np.zeros(n), np.eye(n)
    for q, _, _ in _states(spec, seed=3, count=50):
        H = np.column_stack([rr(q, zero, eye[k], gravity=False) @ th16 for k in range(n)])
        assert _rel(H, _crba(model, data, q)) <= RTOL, f"{spec.name}: H vs crba at q={q}"


def test_gravity_columns_match_rnea(robot):
    spec, model, data, rr = robot
    zero = np.zeros(spec.n)
    for q, _, _ in _states(spec, seed=4, count=20):
        g = rr(q, zero, zero) @ theta16(spec)
        assert _rel(g, pin.rnea(model, data, q, zero, zero)) <= RTOL


def test_payload_override_and_columns():
    """Replacing the payload block of theta16 == a Pinocchio model with the new payload."""
    spec = _load("mixed_standard")
    rr = RecursiveRegressor(spec)
    n = spec.n
    new = Payload(mass=2.5, com=(-0.03, 0.04, 0.12), inertia=(0.004, 0.003, 0.005, 0.0005, 0, 0))
    th = theta16(spec)
    th_new = th.copy()
    th_new[16 * n : 16 * (n + 1)] = body_theta16(new.mass, new.com, new.inertia)
    th_none = th.copy()
    th_none[16 * n : 16 * (n + 1)] = 0.0
    variants = [
        (build_model(spec, payload=new), th_new),
        (build_model(spec, payload={"mass": 2.5, "com": new.com, "inertia": new.inertia}), th_new),
        (build_model(spec, payload=(new.mass, new.com, new.inertia)), th_new),
        (build_model(spec, with_payload=False), th_none),
    ]
    for model, theta in variants:
        data = model.createData()
        for q, qd, qdd in _states(spec, seed=5, count=20):
            tau = pin.rnea(model, data, q, qd, qdd) + viscous_coulomb(spec, qd)
            assert _rel(rr(q, qd, qdd) @ theta, tau) <= RTOL
    with pytest.raises(ValueError, match="payload"):
        build_model(spec, payload={"mass": 1.0, "colour": "red"})
    with pytest.raises(ValueError, match=r"payload\.com"):
        build_model(spec, payload=(1.0, (0.0, 0.0), (0.0,) * 6))


# --- the recursive backend (the model protocol on Algorithm 2.1 alone) -------------------------


def test_recursive_model_matches_pinocchio(robot):
    """RecursiveModel's H, C, g, tau, qdd at a perturbed theta == Pinocchio's crba,
    computeCoriolisMatrix, gravity, rnea, aba (+ friction); Y_sl by (1.33)."""
    spec, model, data, _ = robot
    rm = RecursiveModel(spec)
    Fv, Fc = friction_coefficients(spec)
    for k, (q, qd, qdd) in enumerate(_states(spec, seed=11, count=15)):
        at = f"{spec.name} state {k}"
        fric = Fv * qd + Fc * np.sign(qd)
        H = _crba(model, data, q)
        C = pin.computeCoriolisMatrix(model, data, q, qd)
        g = pin.computeGeneralizedGravity(model, data, q)
        tau = pin.rnea(model, data, q, qd, qdd) + fric
        assert _rel(rm.H(q), H) < RTOL, f"{at}: H"
        assert _rel(rm.C(q, qd), C) < RTOL, f"{at}: C"
        assert _rel(rm.g(q), g) < RTOL, f"{at}: g"
        assert _rel(rm.tau(q, qd, qdd), tau) < RTOL, f"{at}: tau"
        assert _rel(rm.qdd(q, qd, tau), qdd) < 1e-8, f"{at}: qdd"
        qd_r, qdd_r = np.roll(qd, 1) + 0.3, np.roll(qdd, 1) - 0.2
        want = H @ qdd_r + C @ qd_r + g + fric
        assert _rel(rm.Y_sl(q, qd, qd_r, qdd_r) @ rm.theta, want) < RTOL, f"{at}: Y_sl"
        assert _rel(rm.Y_sl(q, qd, qd, qdd), rm.Y(q, qd, qdd)) < RTOL, f"{at}: Y_sl(qd, qd)"
    th = rm.theta * np.linspace(0.5, 1.5, rm.theta.size)  # H at another theta: linear in it
    q = next(_states(spec, seed=12, count=1))[0]
    Y0 = [rm.Y(q, np.zeros(spec.n), e) - rm.Y(q, np.zeros(spec.n), 0 * e) for e in np.eye(spec.n)]
    assert _rel(rm.H(q, th), np.column_stack([Y @ th for Y in Y0])) < RTOL


# --- kinematics: regdyn/model/chain.py against the textbook matrices ---------------------------


def _dh_standard(theta, d, a, alpha):
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


def _dh_modified(alpha, a, theta, d):  # Craig (3.6)
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st, 0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0, 0, 0, 1],
        ]
    )


def _textbook_frames(spec: RobotSpec, q):
    T, out = np.eye(4), []
    for lk, qi in zip(spec.links, q, strict=True):
        theta, d = spec.to_rad(lk.theta), lk.d
        if lk.joint == "revolute":
            theta += qi
        else:
            d += qi
        alpha = spec.to_rad(lk.alpha)
        if spec.convention == "standard":
            T = T @ _dh_standard(theta, d, lk.a, alpha)
        else:
            T = T @ _dh_modified(alpha, lk.a, theta, d)
        out.append(T)
    return out


def test_kinematics_textbook_and_pinocchio(robot):
    spec, model, data, _ = robot
    ee = model.getFrameId(EE_FRAME)
    bodies = [(lk.mass, lk.com, k) for k, lk in enumerate(spec.links)]
    if spec.payload is not None:
        bodies.append((spec.payload.mass, spec.payload.com, spec.n - 1))
    total = sum(b[0] for b in bodies)
    for q, _, _ in _states(spec, seed=6, count=20):
        ref = _textbook_frames(spec, q)
        got = chain_from_spec(spec).link_frames(q)
        for T_ref, T in zip(ref, got, strict=True):
            np.testing.assert_allclose(T, T_ref, rtol=0, atol=1e-12)
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[ee].homogeneous, ref[-1], rtol=0, atol=1e-12)
        if total > 0:  # Pinocchio's COM == the spec's COMs placed by the textbook frames
            com = sum(m * (ref[k] @ np.r_[c, 1.0])[:3] for m, c, k in bodies) / total
            np.testing.assert_allclose(pin.centerOfMass(model, data, q), com, atol=1e-12)


# --- interface ---------------------------------------------------------------------------------


def test_regressor_function_accepts_spec_or_instance():
    spec = _load("mixed_modified")
    rr = RecursiveRegressor(spec)
    q, qd, qdd = next(_states(spec, seed=7))
    Y = rr(q, qd, qdd)
    np.testing.assert_array_equal(regressor(spec, q, qd, qdd), Y)
    np.testing.assert_array_equal(regressor(rr, list(q), tuple(qd), qdd), Y)
    assert rr.ncols == 16 * rr.bodies + 3 * spec.n and rr.bodies == spec.n


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((np.zeros(5), np.zeros(4), np.zeros(4)), r"q: expected shape \(4,\), got \(5,\)"),
        ((np.zeros(4), np.zeros((4, 1)), np.zeros(4)), r"qd: expected shape \(4,\), got \(4, 1\)"),
        ((np.zeros(4), np.zeros(4), 0.0), r"qdd: expected shape \(4,\), got \(\)"),
        ((np.zeros(4), np.zeros(4), [0, 0, np.nan, 0]), r"qdd: non-finite"),
        ((np.zeros(4), [0, np.inf, 0, 0], np.zeros(4)), r"qd: non-finite"),
        ((["a", "b", "c", "d"], np.zeros(4), np.zeros(4)), r"q: expected 4 real numbers"),
    ],
)
def test_wrong_inputs_name_the_argument(args, message):
    rr = RecursiveRegressor(_load("mixed_modified"))
    with pytest.raises(ValueError, match=message):
        rr(*args)


def test_friction_wrong_shape():
    spec = _load("mixed_modified")
    with pytest.raises(ValueError, match=r"qd: expected shape \(4,\), got \(3,\)"):
        viscous_coulomb(spec, np.zeros(3))
    with pytest.raises(ValueError, match="qd: non-finite"):
        viscous_coulomb(spec, [0.0, np.nan, 0.0, 0.0])
    np.testing.assert_allclose(
        viscous_coulomb(spec, [1.0, -2.0, 0.0, 3.0]), [2.0 + 1.0, 0.0, 0.0, 0.15]
    )


def test_runtime_does_not_import_sympy():
    code = (
        "import regdyn.runtime.recursive, regdyn.runtime.pin_model, sys; "
        "bad = [m for m in ('sympy', 'jinja2') if m in sys.modules]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
