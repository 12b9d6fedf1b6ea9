"""Generated code through the runtime loader, against Pinocchio and the numeric Algorithm 2.1.

Robots: planar2_load, puma3_planar and puma4 generated into a temporary folder, a 3-DOF
standard-DH revolute-prismatic-revolute arm whose spec is written here (nobody prepared it), and
every robot committed under ``generated/``. For each, at seeded random states, the compiled C
(CPython-extension and ctypes bindings) and the CasADi (pure Python) backend are compared with:

* Pinocchio: ``tau`` = ``rnea`` + viscous/Coulomb friction, ``H`` = ``crba``,
  ``g`` = ``computeGeneralizedGravity``, ``C`` = ``computeCoriolisMatrix``, ``qdd`` = ``aba``,
  ``fk`` / ``J`` / ``Jdot_qd`` = frame ``"ee"`` placement, LOCAL_WORLD_ALIGNED Jacobian and
  classical acceleration, ``computeJointTorqueRegressor`` (``Y_pin theta_pin == Y theta`` for the
  rigid-body part; column by column ``Y_pin == Y16 map_10_to_16`` for modified DH without payload);
* Algorithm 2.1 (``RecursiveRegressor``) for ``Y``;
* identities: ``Y_sl(q, qd, qd, qdd) == Y``, ``W theta == H qd``, ``Y_base theta_base == tau``,
  ``Y == Y_base K``, ``Y_k theta_k + Y_u theta_u == tau``.

All to relative 1e-9 (max-abs error over the array's max-abs, floored at 1). Then: batches equal
the per-sample loop, inputs are checked, the spec-staleness warning, the C-compiler fallback, the
cache, and that the loader imports neither SymPy nor jinja2.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import subprocess
import sys
import textwrap
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import regdyn
from regdyn.derive.generate import generate
from regdyn.model.parameters import map_10_to_16
from regdyn.model.spec import RobotSpec, load_spec
from regdyn.runtime.loader import (
    GeneratedCodeError,
    ModifiedGeneratedCode,
    SlowBackendWarning,
    StaleGeneratedCode,
    UnknownRobotError,
    load_folder,
)
from regdyn.runtime.pin_model import TOOL_FRAME, build_model, viscous_coulomb
from regdyn.runtime.recursive import RecursiveRegressor

ROOT = Path(__file__).resolve().parent.parent
N_STATES = 50
RTOL = 1e-9
TMP_ROBOTS = ("planar2_load", "puma3_planar", "puma4")
# pathlib's `*` matches hidden folders too: a killed writer's `.puma560.x1y2z3w4` is no robot
COMMITTED = sorted(
    p.parent.name
    for p in (ROOT / "generated").glob("*/manifest.json")
    if not p.parent.name.startswith(".")
)

# Written here, shipped nowhere: 3 DOF standard DH, R-P-R, full inertia tensors (products of
# inertia), armature, viscous and Coulomb friction, tilted gravity, unknowns of every kind and
# a payload with an unknown mass.
CUSTOM_SPEC = """\
name: rpr_custom
convention: standard
angle_unit: rad
gravity: [0.2, 0.4, -9.81]
links:
  - joint: revolute
    alpha: 1.5707963267948966
    a: 0.05
    d: 0.35
    theta: 0.1
    mass: 3.2
    com: [0.01, -0.12, 0.02]
    inertia: [0.031, 0.018, 0.027, 0.0012, -0.0009, 0.0021]
    armature: 0.4
    friction: {viscous: 0.8, coulomb: 0.35}
  - joint: prismatic
    alpha: -1.5707963267948966
    a: 0.0
    d: 0.25
    theta: -1.5707963267948966
    mass: 1.9
    com: [0.0, 0.03, -0.18]
    inertia: [0.024, 0.022, 0.004, -0.0007, 0.0011, 0.0005]
    armature: 0.15
    friction: {viscous: 6.0, coulomb: 1.2}
    unknown: [mass, com]
  - joint: revolute
    alpha: 0.6
    a: 0.12
    d: 0.04
    theta: 0.0
    mass: 0.7
    com: [0.05, 0.01, 0.015]
    inertia: [0.0021, 0.0034, 0.0029, 0.0002, -0.0003, 0.0001]
    armature: 0.05
    friction: {viscous: 0.12, coulomb: 0.06}
    unknown: [inertia, viscous]
payload: {mass: 0.4, com: [0.02, 0.0, 0.03], inertia: [0.0005, 0.0004, 0.0006, 0, 0, 0],
          unknown: [mass]}
"""

ROBOT_IDS = [f"tmp-{n}" for n in (*TMP_ROBOTS, "rpr_custom")] + [
    f"committed-{n}" for n in COMMITTED
]


# --- fixtures ------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def cache(tmp_path_factory) -> Path:
    """A fresh compile cache: the tests compile, nothing else's cache is touched."""
    return tmp_path_factory.mktemp("regdyn_cache")


@pytest.fixture(scope="session")
def gen_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("gen")
    specs = root / "specs"
    specs.mkdir()
    (specs / "rpr_custom.yaml").write_text(CUSTOM_SPEC)
    out = root / "out"
    for name in TMP_ROBOTS:
        generate(ROOT / "robots" / f"{name}.yaml", out)
    generate(specs / "rpr_custom.yaml", out)
    return out


def _folder(robot_id: str, gen_root: Path) -> Path:
    kind, name = robot_id.split("-", 1)
    return gen_root / name if kind == "tmp" else ROOT / "generated" / name


@dataclass
class Case:
    folder: Path
    spec: RobotSpec
    robots: dict  # binding/backend -> Robot
    model: pin.Model
    data: pin.Data
    rr: RecursiveRegressor
    states: list

    @property
    def c(self):
        return self.robots["cpython"]


_CASES: dict[str, Case] = {}


def _states(spec: RobotSpec, seed: int, count: int = N_STATES) -> list:
    rng = np.random.default_rng(seed)
    rev = np.array([lk.joint == "revolute" for lk in spec.links])
    out = []
    for _ in range(count):
        q = np.where(rev, rng.uniform(-math.pi, math.pi, spec.n), rng.uniform(-0.5, 0.5, spec.n))
        out.append((q, rng.uniform(-3, 3, spec.n), rng.uniform(-5, 5, spec.n)))
    return out


@pytest.fixture(params=ROBOT_IDS)
def case(request, gen_root, cache) -> Case:
    if request.param not in _CASES:
        folder = _folder(request.param, gen_root)
        man = json.loads((folder / "manifest.json").read_text())
        spec = load_spec(folder / man["files"]["spec"])  # the copy the code was generated from
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", StaleGeneratedCode)  # checked separately
            robots = {
                "cpython": load_folder(folder, "c", cache_dir=cache),
                "ctypes": load_folder(folder, "c", binding="ctypes", cache_dir=cache),
                "casadi": load_folder(folder, "casadi"),
            }
        assert robots["cpython"].binding == "cpython"
        model = build_model(spec)
        _CASES[request.param] = Case(
            folder,
            spec,
            robots,
            model,
            model.createData(),
            RecursiveRegressor(spec),
            _states(spec, seed=sum(map(ord, spec.name))),
        )
    return _CASES[request.param]


def assert_close(a, b, what: str, rtol: float = RTOL) -> None:
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, f"{what}: shape {a.shape} != {b.shape}"
    scale = max(1.0, float(np.abs(b).max(initial=0.0)))
    err = float(np.abs(a - b).max(initial=0.0))
    assert err <= rtol * scale, f"{what}: max error {err:.3e} > {rtol:g} * {scale:.3e}"


def _crba(model, data, q) -> np.ndarray:
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T


def _rigid(robot) -> np.ndarray:
    """theta without the joint parameters (armature, friction): what Pinocchio's regressor has."""
    th = robot.theta.copy()
    th[16 * robot.manifest["bodies"] :] = 0.0
    return th


# --- equivalence ---------------------------------------------------------------------------------


def test_committed_robots_collected():
    assert "puma560" in COMMITTED, "generated/ has no puma560: run `make generate`"


@pytest.mark.parametrize("which", ["cpython", "ctypes", "casadi"])
def test_dynamics_match_pinocchio(case, which):
    r, m, d, spec = case.robots[which], case.model, case.data, case.spec
    assert r.backend == ("casadi" if which == "casadi" else "c")
    for k, (q, qd, qdd) in enumerate(case.states):
        at = f"{spec.name}/{which} state {k}"
        fric = viscous_coulomb(spec, qd)
        tau = pin.rnea(m, d, q, qd, qdd) + fric
        H = r.H(q)
        assert_close(r.tau(q, qd, qdd), tau, f"{at}: tau vs rnea + friction")
        assert_close(H, _crba(m, d, q), f"{at}: H vs crba")
        assert_close(r.g(q), pin.computeGeneralizedGravity(m, d, q), f"{at}: g")
        assert_close(r.C(q, qd), pin.computeCoriolisMatrix(m, d, q, qd), f"{at}: C")
        assert_close(r.qdd(q, qd, tau), pin.aba(m, d, q, qd, tau - fric), f"{at}: qdd vs aba")
        assert_close(r.qdd(q, qd, tau), qdd, f"{at}: qdd(tau(qdd))", rtol=1e-7)
        assert_close(H, H.T, f"{at}: H symmetric")
        # also with a theta given explicitly (the spec's, scaled: linear in theta)
        assert_close(r.tau(q, qd, qdd, 2.0 * r.theta), 2.0 * tau, f"{at}: tau(2 theta)")
    Y = r.Y(*case.states[0])
    assert Y.shape == (spec.n, r.theta.size) and r.g(case.states[0][0]).shape == (spec.n,)


@pytest.mark.parametrize("which", ["cpython", "ctypes", "casadi"])
def test_kinematics_match_pinocchio(case, which):
    r, m, d = case.robots[which], case.model, case.data
    fid = m.getFrameId(TOOL_FRAME)
    for k, (q, qd, _) in enumerate(case.states):
        at = f"{case.spec.name}/{which} state {k}"
        pin.forwardKinematics(m, d, q, qd, np.zeros(m.nv))
        pin.updateFramePlacements(m, d)
        pin.computeJointJacobians(m, d, q)
        acc = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        assert_close(r.fk(q), d.oMf[fid].homogeneous, f"{at}: fk")
        assert_close(r.J(q), pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED), f"{at}: J")
        assert_close(r.Jdot_qd(q, qd), np.r_[acc.linear, acc.angular], f"{at}: Jdot_qd")
        pin.computeJointJacobiansTimeVariation(m, d, q, qd)
        Jdot = pin.getFrameJacobianTimeVariation(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        assert_close(r.Jdot(q, qd), Jdot, f"{at}: Jdot")


@pytest.mark.parametrize("which", ["cpython", "ctypes", "casadi"])
def test_regressors(case, which):
    r, spec = case.robots[which], case.spec
    m, d = case.model, case.data
    assert r.Y_u(*case.states[0]).shape == (spec.n, r.u_columns.size)
    for k, (q, qd, qdd) in enumerate(case.states):
        at = f"{spec.name}/{which} state {k}"
        tau = pin.rnea(m, d, q, qd, qdd) + viscous_coulomb(spec, qd)
        Y = r.Y(q, qd, qdd)
        assert_close(Y, case.rr(q, qd, qdd), f"{at}: Y vs Algorithm 2.1")
        assert_close(Y @ r.theta, tau, f"{at}: Y theta vs rnea")
        assert_close(r.Y_sl(q, qd, qd, qdd), Y, f"{at}: Y_sl(q, qd, qd, qdd) vs Y")
        # Y_sl theta = H qdd_r + C(q, qd) qd_r + g + friction(qd) (friction at the measured qd)
        qd_r, qdd_r = np.roll(qd, 1) - 0.5, np.roll(qdd, 2) + 0.25
        want = r.H(q) @ qdd_r + r.C(q, qd) @ qd_r + r.g(q) + viscous_coulomb(spec, qd)
        assert_close(r.Y_sl(q, qd, qd_r, qdd_r) @ r.theta, want, f"{at}: Y_sl theta")
        assert_close(r.W(q, qd) @ r.theta, _crba(m, d, q) @ qd, f"{at}: W theta vs H qd")
        Yb = r.Y_base(q, qd, qdd)
        assert_close(Yb @ r.theta_base, tau, f"{at}: Y_base theta_base")
        assert_close(Yb, Y[:, r.base_columns], f"{at}: Y_base columns")
        assert_close(Yb @ r.K, Y, f"{at}: Y == Y_base K")
        split = r.Y_k(q, qd, qdd) @ r.theta_k + r.Y_u(q, qd, qdd) @ r.theta_u
        assert_close(split, tau, f"{at}: Y_k theta_k + Y_u theta_u")
    assert_close(r.K @ r.theta, r.theta_base, f"{spec.name}: theta_base == K theta")


def test_pinocchio_joint_torque_regressor(case):
    r, m, d, spec = case.c, case.model, case.data, case.spec
    theta_pin = np.concatenate([m.inertias[i].toDynamicParameters() for i in range(1, m.njoints)])
    bodies = r.manifest["bodies"]
    columnwise = spec.convention == "modified" and bodies == spec.n
    N10 = map_10_to_16(bodies, spec.n)
    th_rigid = _rigid(r)
    for k, (q, qd, qdd) in enumerate(case.states):
        at = f"{spec.name} state {k}"
        Y = r.Y(q, qd, qdd)
        Y_pin = pin.computeJointTorqueRegressor(m, d, q, qd, qdd)
        assert_close(Y_pin @ theta_pin, Y @ th_rigid, f"{at}: Y_pin theta_pin vs Y theta (rigid)")
        if columnwise:
            Y10 = (Y @ N10)[:, : 10 * bodies]
            assert_close(Y10, Y_pin, f"{at}: Y16 map_10_to_16 vs Y_pin, column by column")
    if columnwise:
        assert_close(r.theta10[: 10 * bodies], theta_pin, f"{spec.name}: theta10 vs Pinocchio")


@pytest.mark.parametrize("which", ["cpython", "casadi"])
def test_batched_equals_loop(case, which):
    r, n = case.robots[which], case.spec.n
    Q, QD, QDD = (np.array(x) for x in zip(*case.states))
    N = len(Q)
    TH = r.theta * (1.0 + 0.1 * np.arange(N))[:, None]
    calls = {
        "Y": (Q, QD, QDD),
        "Y_sl": (Q, QD, QD[::-1], QDD),
        "W": (Q, QD),
        "Y_base": (Q, QD, QDD),
        "Y_k": (Q, QD, QDD),
        "Y_u": (Q, QD, QDD),
        "H": (Q, TH),
        "C": (Q, QD, TH),
        "g": (Q,),
        "tau": (Q, QD, QDD),
        "qdd": (Q, QD, QDD, TH),
        "fk": (Q,),
        "J": (Q,),
        "Jdot_qd": (Q, QD),
    }
    for fn, args in calls.items():
        f = getattr(r, fn)
        got = f(*args)
        want = np.array([f(*(a[k] for a in args)) for k in range(N)])
        assert got.shape == want.shape and got.shape[0] == N, fn
        assert_close(got, want, f"{case.spec.name}/{which}: batched {fn}", rtol=1e-14)
    # a single theta broadcast over the batch, a single q with batched qd
    assert_close(r.tau(Q, QD, QDD, r.theta), r.tau(Q, QD, QDD), "tau with theta (r,)", rtol=0)
    assert_close(r.C(Q[0], QD), np.array([r.C(Q[0], v) for v in QD]), "C with q (n,)", rtol=0)
    assert r.tau(Q[:0], QD[:0], QDD[:0]).shape == (0, n)
    assert r.Y(Q[:0], QD[:0], QDD[:0]).shape == (0, n, r.theta.size)


def test_backends_agree_exactly_enough(case):
    """The two C bindings run the same code; CasADi's virtual machine the same graph."""
    for q, qd, qdd in case.states[:10]:
        a, b, c = (case.robots[k].Y(q, qd, qdd) for k in ("cpython", "ctypes", "casadi"))
        assert np.array_equal(a, b)
        assert_close(c, a, "casadi vs C", rtol=1e-12)


def test_outputs_are_fresh_and_oriented(case):
    r = case.c
    q, qd, qdd = case.states[0]
    Y1 = r.Y(q, qd, qdd)
    Y1[:] = 0.0
    assert np.abs(r.Y(q, qd, qdd)).max() > 0  # the caller's copy is not the library's buffer
    H = r.H(q)
    assert H.shape == (r.n, r.n) and r.fk(q).shape == (4, 4) and r.J(q).shape == (6, r.n)
    assert r.Jdot_qd(q, qd).shape == (6,) and r.tau(q, qd, qdd).shape == (r.n,)
    assert_close(r.fk(q)[3], [0, 0, 0, 1], "fk last row", rtol=0)
    with pytest.raises(ValueError):
        r.theta[0] = 1.0  # read-only: the default of every theta=None


def test_committed_generated_code_is_not_stale(case):
    if case.folder.parent == ROOT / "generated":
        assert case.c.is_stale() is False, f"{case.folder.name}: regenerate (make generate)"


# --- inputs, errors, loader behaviour ------------------------------------------------------------


@pytest.fixture
def small(gen_root, cache):
    return load_folder(gen_root / "puma4", "c", cache_dir=cache)


def test_input_checks(small):
    r, n = small, small.n
    q = np.zeros(n)
    with pytest.raises(
        ValueError, match=rf"puma4\.tau: qd: expected shape \({n},\) or \(N, {n}\), got \(5,\)"
    ):
        r.tau(q, np.zeros(5), q)
    with pytest.raises(ValueError, match=r"q: expected shape \(4,\) or \(N, 4\), got \(4, 1\)"):
        r.Y(q[:, None], q, q)
    with pytest.raises(
        ValueError, match=r"theta: expected shape \(92,\) or \(N, 92\), got \(91,\)"
    ):
        r.H(q, np.zeros(91))
    with pytest.raises(ValueError, match=r"qdd: non-finite value nan at index 2"):
        r.tau(q, q, np.array([0.0, 0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match=r"qd: non-finite value inf at index \(1, 3\)"):
        r.Y(np.zeros((2, n)), np.array([[0.0] * 4, [0, 0, 0, np.inf]]), np.zeros((2, n)))
    with pytest.raises(ValueError, match=r"theta: non-finite value -inf"):
        r.g(q, np.r_[-np.inf, r.theta[1:]])
    with pytest.raises(ValueError, match=r"qd: batch of 3 samples, but q has 2"):
        r.W(np.zeros((2, n)), np.zeros((3, n)))
    with pytest.raises(ValueError, match=r"q: expected real numbers, got dtype"):
        r.fk(np.array(["a"] * n))
    with pytest.raises(ValueError, match=r"q: expected real numbers, got dtype complex"):
        r.fk(np.zeros(n, dtype=complex))
    with pytest.raises(TypeError):
        r.tau(q, q)  # missing argument
    # accepted conversions: lists, ints, float32, non-contiguous views, read-only arrays
    ref = r.tau(q + 0.5, q + 1, q - 1)
    qq = np.full(2 * n, 0.5)[::2]
    ro = np.full(n, 1.0)
    ro.flags.writeable = False
    assert_close(r.tau([0.5] * n, ro, np.full(n, -1, dtype=np.int64)), ref, "converted", rtol=0)
    assert_close(r.tau(qq.astype(np.float32), ro, -ro), ref, "strided float32", rtol=1e-7)


def _odd_layouts(x: np.ndarray) -> dict[str, np.ndarray]:
    """The same values as `x` in every memory layout an input path must read correctly."""
    buf = np.zeros(x.size * 8 + 1, dtype=np.uint8)
    unaligned = buf[1:].view(np.float64).reshape(x.shape)  # 1-byte offset: not 8-aligned
    unaligned[...] = x
    strided = np.zeros((2,) + x.shape)
    strided[0] = x
    return {
        "big-endian": x.astype(">f8"),
        "little-endian": x.astype("<f8"),
        "unaligned": unaligned,
        "strided": np.moveaxis(strided, 0, -1)[..., 0],
        "fortran": np.asfortranarray(x),
        "big-endian strided": x.astype(">f8").repeat(2, axis=-1)[..., ::2],
    }


@pytest.mark.parametrize("binding", ["cpython", "ctypes", "casadi"])
def test_inputs_in_any_byte_order_and_layout(gen_root, cache, binding):
    """Issue 7: '>f8' input was read as native doubles by the CPython fast path."""
    if binding == "casadi":
        r = load_folder(gen_root / "puma4", "casadi")
    else:
        r = load_folder(gen_root / "puma4", "c", binding=binding, cache_dir=cache)
    assert r.binding == (None if binding == "casadi" else binding)
    rng = np.random.default_rng(7)
    n = r.n
    q, qd, qdd = rng.uniform(-1, 1, (3, n))
    Q, QD, QDD = rng.uniform(-1, 1, (3, 5, n))
    ref = r.tau(q, qd, qdd)
    refY = r.Y(Q, QD, QDD)
    refH = r.H(q, r.theta * 1.1)
    for what, qq in _odd_layouts(q).items():
        assert_close(r.tau(qq, qd, qdd), ref, f"{binding} {what} q", rtol=0)
        assert_close(r.tau(q, qd, _odd_layouts(qdd)[what]), ref, f"{binding} {what} qdd", rtol=0)
        th = _odd_layouts(r.theta * 1.1)[what]
        assert_close(r.H(q, th), refH, f"{binding} {what} theta", rtol=0)
    for what, QQ in _odd_layouts(Q).items():
        assert_close(r.Y(QQ, QD, QDD), refY, f"{binding} batched {what} Q", rtol=0)
    # outputs never alias an input
    out = r.tau(q, qd, qdd)
    assert not any(np.shares_memory(out, a) for a in (q, qd, qdd, r.theta))


def test_casadi_backend_checks_inputs_too(gen_root):
    r = load_folder(gen_root / "planar2_load", "casadi")
    with pytest.raises(ValueError, match=r"q: expected shape \(2,\) or \(N, 2\), got \(3,\)"):
        r.Y(np.zeros(3), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="non-finite"):
        r.qdd(np.zeros(2), np.zeros(2), np.array([np.nan, 0.0]))


def test_stale_spec_warns(tmp_path, cache, monkeypatch):
    spec = tmp_path / "specs" / "planar2_load.yaml"
    spec.parent.mkdir()
    shutil.copy(ROOT / "robots" / "planar2_load.yaml", spec)
    folder = generate(spec, tmp_path / "out")
    with warnings.catch_warnings():
        warnings.simplefilter("error", StaleGeneratedCode)
        r = load_folder(folder, cache_dir=cache)
    assert r.is_stale() is False and r.spec_file.resolve() == spec.resolve()
    spec.write_text(spec.read_text().replace("mass: 0.5", "mass: 0.6", 1))
    monkeypatch.chdir(tmp_path)
    with pytest.warns(
        StaleGeneratedCode, match=r"planar2_load: .* is stale: its spec .*planar2_load\.yaml"
    ) as rec:
        r2 = load_folder(folder, cache_dir=cache)
    # issue 7: the command rewrites the folder the code came from (here not generated/)
    assert str(rec[0].message).endswith("regdyn generate specs/planar2_load.yaml --out out")
    assert rec[0].filename == __file__  # the warning points at the caller
    assert r2.is_stale() is True and r.is_stale() is True
    spec.unlink()
    assert r.is_stale() is False  # the source is gone: the folder's own spec copy is compared


def test_no_compiler_falls_back_to_casadi(gen_root, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.warns(SlowBackendWarning, match=r"no C compiler .*CasADi"):
        r = load_folder(gen_root / "planar2_load", cache_dir=tmp_path / "c1")
    assert r.backend == "casadi" and r.binding is None and r.library is None
    q = np.array([0.3, -0.2])
    assert_close(r.Y(q, q, q) @ r.theta, r.tau(q, q, q), "casadi fallback")
    with pytest.raises(GeneratedCodeError, match="cannot build the C backend: no C compiler"):
        load_folder(gen_root / "planar2_load", "c", cache_dir=tmp_path / "c2")


def test_broken_compiler_falls_back(gen_root, tmp_path, monkeypatch):
    fake = tmp_path / "fakecc"
    fake.write_text("#!/bin/sh\necho 'fakecc: internal error' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    with pytest.warns(SlowBackendWarning, match="compilation failed"):
        r = load_folder(gen_root / "planar2_load", cache_dir=tmp_path / "c")
    assert r.backend == "casadi"
    assert not list((tmp_path / "c").rglob("*.so")) and not list((tmp_path / "c").rglob("*.tmp"))


def test_compiled_once_into_cache_never_into_folder(gen_root, tmp_path):
    folder = gen_root / "planar2_load"
    before = {p.name: p.stat().st_mtime_ns for p in folder.iterdir()}
    cache = tmp_path / "cache"
    r1 = load_folder(folder, cache_dir=cache)
    lib = r1.library
    assert lib is not None and lib.is_file() and cache in lib.parents
    c_hash = hashlib.sha256((folder / "planar2_load_dynamics.c").read_bytes()).hexdigest()
    assert lib.parent.name == c_hash
    mtime = lib.stat().st_mtime_ns
    r2 = load_folder(folder, cache_dir=cache)
    assert r2.library == lib and lib.stat().st_mtime_ns == mtime  # reused, not rebuilt
    assert {p.name: p.stat().st_mtime_ns for p in folder.iterdir()} == before
    assert not list(cache.rglob("*.tmp"))


def test_concurrent_processes_compile_safely(gen_root, tmp_path):
    code = textwrap.dedent(
        f"""
        import numpy as np
        from regdyn.runtime.loader import load_folder
        r = load_folder({str(gen_root / "planar2_load")!r}, "c", cache_dir={str(tmp_path)!r})
        q = np.array([0.1, 0.2])
        assert abs(r.Y(q, q, q) @ r.theta - r.tau(q, q, q)).max() < 1e-12
        print(r.library)
        """
    )
    procs = [
        subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        for _ in range(3)
    ]
    outs = [p.communicate(timeout=300)[0].strip() for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert len(set(outs)) == 1 and Path(outs[0]).is_file()
    assert not list(tmp_path.rglob("*.tmp"))


def test_regdyn_load_by_name_and_path(gen_root, cache):
    r = regdyn.load(gen_root / "planar2_load", cache_dir=cache)  # a PathLike
    assert r.name == "planar2_load" and r.folder == (gen_root / "planar2_load").resolve()
    assert regdyn.load(str(gen_root / "planar2_load"), backend="casadi").n == 2
    if COMMITTED:
        name = COMMITTED[0]
        assert regdyn.load(name, cache_dir=cache).folder == (ROOT / "generated" / name).resolve()
    with pytest.raises(UnknownRobotError, match=r"unknown robot 'no_such_robot'; available: .*"):
        regdyn.load("no_such_robot")
    with pytest.raises(LookupError):
        regdyn.load("no_such_robot")
    for name in COMMITTED:
        with pytest.raises(UnknownRobotError, match=name):
            regdyn.load("no_such_robot")


def test_missing_and_corrupt_manifest(gen_root, tmp_path):
    with pytest.raises(GeneratedCodeError, match="not a folder"):
        load_folder(tmp_path / "nowhere")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(GeneratedCodeError, match="no manifest.json here"):
        load_folder(empty)
    bad = tmp_path / "bad"
    shutil.copytree(gen_root / "planar2_load", bad)
    (bad / "manifest.json").write_text('{"robot": "planar2_load", ')
    with pytest.raises(GeneratedCodeError, match=r"corrupt manifest: invalid JSON at line 1"):
        load_folder(bad)
    man = json.loads((gen_root / "planar2_load" / "manifest.json").read_text())
    del man["functions"]["tau"]
    (bad / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(GeneratedCodeError, match=r"functions: missing 'tau'"):
        load_folder(bad)
    man = json.loads((gen_root / "planar2_load" / "manifest.json").read_text())
    del man["theta"]
    (bad / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(GeneratedCodeError, match=r"missing 'theta'"):
        with pytest.warns(ModifiedGeneratedCode, match="manifest.json: edited"):
            load_folder(bad, "casadi")
    with pytest.raises(ValueError, match="backend: expected"):
        load_folder(gen_root / "planar2_load", "fortran")


def test_generated_module_imports_and_calls(gen_root, cache, monkeypatch):
    monkeypatch.setenv("REGDYN_CACHE", str(cache))
    monkeypatch.syspath_prepend(str(gen_root))
    import importlib

    mod = importlib.import_module("puma3_planar")
    try:
        q = np.array([0.1, -0.4, 0.7])
        assert mod.robot.backend == "c" and mod.n == 3
        assert_close(mod.Y(q, q, q) @ mod.theta, mod.tau(q, q, q), "generated module")
        assert mod.g(q).shape == (3,) and "shape (3, 3)" in mod.H.__doc__
    finally:
        sys.modules.pop("puma3_planar", None)


def test_docstrings_from_manifest(small):
    doc = small.Y_sl.__doc__
    assert "Slotine-Li" in doc and "qd_r" in doc and "shape (4, 92)" in doc and "(N, 4, 92)" in doc
    assert "default None: the spec's `theta`" in small.tau.__doc__
    assert small.tau.__name__ == "tau"


def test_Y_sl_friction_documented_where_it_is_computed(small):
    """Issue 7: Y_sl carries friction at the measured qd (pinned numerically in
    test_regressors); the manifest, the C header, the Python docstrings and the README say so."""
    term = "Fv qd + Fc sign(qd)"
    assert term in small.manifest["functions"]["Y_sl"]["doc"]
    assert term in small.Y_sl.__doc__
    header = (small.folder / small.manifest["files"]["h"]).read_text()
    block = header[header.index("Slotine-Li") : header.index("_Y_sl_eval")]
    assert term in block, block
    for name in COMMITTED:
        h = (ROOT / "generated" / name / f"{name}_dynamics.h").read_text()
        assert term in h, f"{name}: regenerate (make generate)"
    glossary = (ROOT / "README.md").read_text().split("## Glossary")[1]
    row = next(line for line in glossary.splitlines() if line.startswith("| `Y_sl`"))
    assert term in row and "measured `qd`" in row, row


def test_loader_imports_no_sympy_or_jinja2():
    code = (
        "import sys, regdyn, regdyn.runtime.loader as L\n"
        "r = regdyn.load('planar2_load', backend='casadi') if L.available() else None\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('sympy', 'jinja2')"
        " or m.startswith('regdyn.derive'))\n"
        "print(bad)\n"
        "assert not bad, bad\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    light = subprocess.run(
        [sys.executable, "-c", "import sys, regdyn; print('casadi' in sys.modules)"],
        capture_output=True,
        text=True,
    )
    assert light.stdout.strip() == "False", "import regdyn must stay light"


def test_hidden_folders_are_not_robots(gen_root, tmp_path, monkeypatch):
    """Issue 7: a killed writer's `.puma4.b9tjtsc9` (a complete copy) was listed and loaded."""
    import regdyn.runtime.loader as loader

    root = tmp_path / "generated"
    root.mkdir()
    shutil.copytree(gen_root / "planar2_load", root / "planar2_load")
    shutil.copytree(gen_root / "planar2_load", root / ".planar2_load.b9tjtsc9")
    monkeypatch.setattr(loader, "generated_root", lambda: root)
    monkeypatch.chdir(tmp_path)
    assert loader.available() == ["planar2_load"]
    with pytest.raises(UnknownRobotError, match=r"available: planar2_load;"):
        regdyn.load(".planar2_load.b9tjtsc9")


# --- issue 7: integrity of the generated files ------------------------------------------------


def test_manifest_records_the_hash_of_every_generated_file(gen_root):
    folder = gen_root / "planar2_load"
    man = json.loads((folder / "manifest.json").read_text())
    files = man["integrity"]["files"]
    assert set(files) == {p.name for p in folder.iterdir()} - {"manifest.json"}
    for name, digest in files.items():
        assert hashlib.sha256((folder / name).read_bytes()).hexdigest() == digest, name
    assert files["planar2_load.yaml"] == man["spec"]["sha256"]


@pytest.mark.parametrize(
    ("name", "edit", "problem"),
    [
        ("planar2_load_dynamics.c", lambda s: s.replace("1.", "2.", 1), "planar2_load_dynamics.c"),
        ("manifest.json", None, "manifest.json: edited since generation"),
        (
            "planar2_load.yaml",
            lambda s: s.replace("mass: 0.5", "mass: 0.6", 1),
            "planar2_load.yaml",
        ),
        ("__init__.py", lambda s: s + "# a comment\n", "__init__.py: edited"),
    ],
    ids=["c", "theta-in-manifest", "spec-copy", "module"],
)
def test_hand_edited_generated_files_warn_or_are_refused(gen_root, tmp_path, name, edit, problem):
    """Issue 7: editing the C, theta in manifest.json or the spec copy changed results silently."""
    folder = tmp_path / "planar2_load"
    shutil.copytree(gen_root / "planar2_load", folder)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the unedited copy loads without a warning
        load_folder(folder, "casadi", verify="strict")
    path = folder / name
    if edit is None:  # theta, in the manifest
        man = json.loads(path.read_text())
        man["theta"]["values"][0] *= 1.5
        path.write_text(json.dumps(man, indent=1, sort_keys=True) + "\n")
    else:
        path.write_text(edit(path.read_text()))
    with pytest.warns(ModifiedGeneratedCode, match=rf"was modified since generation \(.*{problem}"):
        load_folder(folder, "casadi")
    with pytest.raises(GeneratedCodeError, match=rf"modified since generation \(.*{problem}"):
        load_folder(folder, "casadi", verify="strict")
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModifiedGeneratedCode)
        load_folder(folder, "casadi", verify="off")


def test_strict_refuses_a_folder_without_hashes_and_a_missing_file(gen_root, tmp_path):
    folder = tmp_path / "planar2_load"
    shutil.copytree(gen_root / "planar2_load", folder)
    (folder / "planar2_load_pyext.c").unlink()
    with pytest.warns(ModifiedGeneratedCode, match="planar2_load_pyext.c: missing"):
        load_folder(folder, "casadi")
    man = json.loads((folder / "manifest.json").read_text())
    del man["integrity"]  # as written by an older generator
    (folder / "manifest.json").write_text(json.dumps(man))
    # issue 18: a missing record is itself a modification (it loaded without a word)
    with pytest.warns(ModifiedGeneratedCode, match=r"\(manifest\.json: no integrity record"):
        load_folder(folder, "casadi")
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModifiedGeneratedCode)
        load_folder(folder, "casadi", verify="off")
    with pytest.raises(GeneratedCodeError, match="no integrity record"):
        load_folder(folder, "casadi", verify="strict")
    with pytest.raises(ValueError, match="verify: expected"):
        load_folder(folder, "casadi", verify="yes")


def test_moved_folder_compares_its_own_spec_copy(gen_root, tmp_path):
    """Issue 7: a moved folder reported is_stale() -> None (its spec path no longer resolves)."""
    folder = tmp_path / "elsewhere" / "deeper" / "planar2_load"
    shutil.copytree(gen_root / "planar2_load", folder)
    r = load_folder(folder, "casadi")
    assert not r.spec_file.is_file()
    assert r.is_stale() is False
    copy = folder / "planar2_load.yaml"
    copy.write_text(copy.read_text().replace("mass: 0.5", "mass: 0.6", 1))
    assert r.is_stale() is True
    copy.unlink()
    assert r.is_stale() is None  # nothing left to compare with


def test_cached_library_is_used_without_a_compiler(gen_root, tmp_path, monkeypatch):
    """Issue 7: a missing compiler ignored a cache that held the library (the compiler was part
    of the cache key); a sidecar records the sources and the ABI instead."""
    folder = gen_root / "planar2_load"
    cache = tmp_path / "cache"
    built = {b: load_folder(folder, "c", binding=b, cache_dir=cache) for b in ("cpython", "ctypes")}
    sidecar = json.loads(Path(str(built["cpython"].library) + ".json").read_text())
    assert (
        sidecar["ext"] is True
        and sidecar["sources"]["h"]
        == hashlib.sha256((folder / "planar2_load_dynamics.h").read_bytes()).hexdigest()
    )
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", SlowBackendWarning)
        for b, r0 in built.items():
            r = load_folder(folder, binding=b, cache_dir=cache)
            assert (r.backend, r.binding, r.library) == ("c", b, r0.library)
    q = np.array([0.3, -0.2])
    assert_close(r.Y(q, q, q) @ r.theta, r.tau(q, q, q), "cached library")
    # another robot's sources (here: an edited header) are not taken for these
    edited = tmp_path / "edited"
    shutil.copytree(folder, edited)
    h = edited / "planar2_load_dynamics.h"
    h.write_text(h.read_text() + "/* edited */\n")
    with pytest.raises(GeneratedCodeError, match="no library built from these sources"):
        load_folder(edited, "c", cache_dir=cache, verify="off")


def test_compile_failure_warning_shows_the_command_and_the_output_tail(
    gen_root, tmp_path, monkeypatch
):
    """Issue 7: the warning said only `compilation failed:` (the first line of the log)."""
    fake = tmp_path / "fakecc"
    lines = "".join(f"echo 'line {k} of the compiler output' >&2\n" for k in range(30))
    fake.write_text(f"#!/bin/sh\n{lines}echo 'fakecc: the real error' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    with pytest.warns(SlowBackendWarning) as rec:
        load_folder(gen_root / "planar2_load", cache_dir=tmp_path / "c")
    msg = str(rec[0].message)
    assert "compilation failed (" in msg and f"$ {fake} -O3" in msg, msg
    assert "fakecc: the real error" in msg and "line 29 of" in msg and "line 3 of" not in msg
    assert "using the CasADi functions" in msg


def test_load_warnings_point_at_the_callers_line(gen_root, tmp_path, monkeypatch):
    """Issue 7: warnings pointed at runtime/loader.py instead of the user's call."""
    import importlib

    folder = tmp_path / "planar2_load"
    shutil.copytree(gen_root / "planar2_load", folder)
    c = folder / "planar2_load_dynamics.c"
    c.write_text(c.read_text() + "/* edited */\n")
    monkeypatch.setenv("REGDYN_BACKEND", "casadi")
    calls = [
        lambda: regdyn.load(str(folder)),
        lambda: load_folder(folder),
        lambda: importlib.import_module("planar2_load"),  # the generated module, imported
    ]
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        for call in calls:
            with warnings.catch_warnings(record=True) as rec:
                warnings.simplefilter("always")
                call()
            mods = [w for w in rec if issubclass(w.category, ModifiedGeneratedCode)]
            assert mods and all(w.filename == __file__ for w in mods), [w.filename for w in rec]
    finally:
        sys.modules.pop("planar2_load", None)
