"""The symbolic derivations (derive/) against Pinocchio and the numeric Algorithm 2.1.

For every shipped spec (robots/*.yaml) and every test spec (tests/specs/*.yaml), for both
derivations of each function ("closed" and "recursive", see `EMIT_METHOD`), at N_STATES seeded
random states, with norm-relative tolerances (`_close`):

* ``Y @ theta16 == pin.rnea + Fv qd + Fc sign(qd)``; ``Y`` == runtime Algorithm 2.1, every
  column; ``Y @ map_10_to_16 @ theta10 == tau``;
* ``H == pin.crba`` (symmetrized), H symmetric positive definite;
* ``Hdot - 2 C`` skew with Hdot by a central finite difference of ``pin.crba`` along qd
  (looser tolerance FD_RTOL), and ``C == pin.computeCoriolisMatrix``;
* ``Y_sl(q, qd, qd, qdd) == Y(q, qd, qdd)``; ``Y_sl theta == H qdd_r + C qd_r + g + friction(qd)``
  at independent qd, qd_r, qdd_r; ``W theta == H qd``; ``g``, ``tau`` against Pinocchio;
* ``fk``, ``J``, ``Jdot_qd`` against Pinocchio's frame "ee" (LOCAL_WORLD_ALIGNED, qdd = 0);
* the parameter-contracted programs (H, C, g, tau) and the regressors at *random* physical
  parameters too, so that entries the spec leaves at zero (point masses) are exercised;
* base parameters: count == numerical rank of a fresh stack, ``Y = Y_base K``,
  ``Y_base theta_base == tau``, and the Fig. 2.1 grouping (payload m px^2 with Izz, (2.82));
* the known/unknown split (2.37)-(2.40) from the spec's `unknown` marks.

Derivations are cached per (spec, function, method) for the whole session. The 6-DOF
derivations of the non-emitted method carry the `slow` marker; the emitted method of every
function, C and Y_sl included, is derived and checked for the 6-DOF PUMA 560 in the default suite.
"""

from __future__ import annotations

import dataclasses
import zlib
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from regdyn.derive.base import BaseParameters, base_parameters
from regdyn.derive.functions import EMIT_METHOD, PROGRAMS, model_from_spec
from regdyn.model.parameters import BODY16, JOINT_PARAMS, layout, map_10_to_16, theta10, theta16
from regdyn.model.spec import RobotSpec, load_spec
from regdyn.runtime.pin_model import TOOL_FRAME, build_model, viscous_coulomb
from regdyn.runtime.recursive import RecursiveRegressor

ROOT = Path(__file__).resolve().parent.parent
SPEC_FILES = sorted((ROOT / "robots").glob("*.yaml")) + sorted(
    (ROOT / "tests" / "specs").glob("*.yaml")
)
SPECS = {p.stem: p for p in SPEC_FILES}
METHODS = ("closed", "recursive")
N_STATES = 50
RTOL = 1e-9
# Hdot by a central difference with step FD_STEP: truncation ~ FD_STEP^2, roundoff ~ eps/FD_STEP
FD_STEP = 1e-6
FD_RTOL = 1e-6
# norm-relative comparisons divide by max(|expected|, FLOOR): only matters for a quantity that
# vanishes at a state, where it asks for an absolute error below RTOL * FLOOR
FLOOR = 1e-12
SLOW_DOF = 6  # derivations of this many joints and more are slow in the non-emitted method


# --- session caches --------------------------------------------------------------------------


@cache
def _spec(name: str) -> RobotSpec:
    return load_spec(SPECS[name])


@cache
def _model(name: str):
    return model_from_spec(_spec(name))


@cache
def _fn(name: str, function: str, method: str):
    """Compiled evaluator of one derived function: derived once per session."""
    if function == "kin":
        method = "closed"  # the kinematics ignore the method
    return PROGRAMS[function](_model(name), method).finish().compile_python()


@cache
def _pin(name: str):
    model = build_model(_spec(name))
    return model, model.createData()


@cache
def _recursive(name: str) -> RecursiveRegressor:
    return RecursiveRegressor(_spec(name))


@cache
def _base(name: str) -> BaseParameters:
    m = _model(name)
    Y = _fn(name, "Y", "closed")
    return base_parameters(lambda q, qd, qdd: Y(q, qd, qdd)["Y"], m.n, m.theta_names, m.bodies)


# --- helpers ---------------------------------------------------------------------------------


def _rng(*key) -> np.random.Generator:
    """A generator seeded by a fixed function of `key` (test name, spec, method)."""
    return np.random.default_rng(zlib.crc32(repr(key).encode()))


def _state(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, qd, qdd), each (n,): rad or m, per s, per s^2."""
    return rng.uniform(-np.pi, np.pi, n), rng.uniform(-2.0, 2.0, n), rng.uniform(-4.0, 4.0, n)


def _close(actual, expected, what: str, rtol: float = RTOL) -> None:
    """Assert ``|actual - expected| <= rtol * max(|expected|, FLOOR)`` (Frobenius norms)."""
    a = np.asarray(actual, dtype=float)
    e = np.asarray(expected, dtype=float)
    assert a.shape == e.shape, f"{what}: shape {a.shape} != {e.shape}"
    err = float(np.linalg.norm(a - e))
    scale = max(float(np.linalg.norm(e)), FLOOR)
    assert err <= rtol * scale, f"{what}: |error| {err:.3e} > {rtol:g} * {scale:.3e}"


def _crba(model, data, q) -> np.ndarray:
    H = pin.crba(model, data, q)
    return np.triu(H) + np.triu(H, 1).T


def _rnea(spec, model, data, q, qd, qdd) -> np.ndarray:
    """Inverse dynamics by Pinocchio plus the spec's joint friction, (n,)."""
    return pin.rnea(model, data, q, qd, qdd) + viscous_coulomb(spec, qd)


def _coriolis(model, data, q, qd) -> np.ndarray:
    return pin.computeCoriolisMatrix(model, data, q, qd).copy()


def _cases(*functions: str, emitted: bool = False):
    """pytest params (spec, method): the non-emitted method of a >= 6-DOF robot is `slow`.

    With `emitted`, a third method "emitted" stands for `EMIT_METHOD` of each function.
    """
    out = []
    for name in SPECS:
        n = _spec(name).n
        for method in METHODS + (("emitted",) if emitted else ()):
            other = any(EMIT_METHOD[f] != method for f in functions) and method != "emitted"
            marks = [pytest.mark.slow] if (other and n >= SLOW_DOF) else []
            out.append(pytest.param(name, method, marks=marks, id=f"{name}-{method}"))
    return out


def _random_spec(spec: RobotSpec, rng: np.random.Generator) -> RobotSpec:
    """The same kinematics with random (physical) masses, com, full inertia, joint terms."""

    def inertia():
        p = rng.uniform(0.01, 0.1, 3)
        p[2] = rng.uniform(abs(p[0] - p[1]), p[0] + p[1])  # triangle inequality
        Q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        Ic = Q @ np.diag(p) @ Q.T
        return (Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2])

    def body():
        return {
            "mass": float(rng.uniform(0.5, 3.0)),
            "com": tuple(rng.uniform(-0.2, 0.2, 3)),
            "inertia": inertia(),
        }

    links = tuple(
        dataclasses.replace(
            lk,
            **body(),
            armature=float(rng.uniform(0.0, 0.5)),
            viscous=float(rng.uniform(0.0, 2.0)),
            coulomb=float(rng.uniform(0.0, 1.0)),
        )
        for lk in spec.links
    )
    payload = None if spec.payload is None else dataclasses.replace(spec.payload, **body())
    return dataclasses.replace(spec, links=links, payload=payload)


# --- regressor Y -----------------------------------------------------------------------------


@pytest.mark.parametrize("name, method", _cases("Y"))
def test_Y_theta_equals_rnea(name, method):
    """(2.21) Y theta16 == rnea (armature included) + viscous + Coulomb friction."""
    spec, Y = _spec(name), _fn(name, "Y", method)
    th, model, data = theta16(spec), *_pin(name)
    rng = _rng("Y_rnea", name, method)
    for k in range(N_STATES):
        q, qd, qdd = _state(rng, spec.n)
        _close(Y(q, qd, qdd)["Y"] @ th, _rnea(spec, model, data, q, qd, qdd), f"state {k}")


@pytest.mark.parametrize("name, method", _cases("Y"))
def test_Y_equals_algorithm_2_1(name, method):
    """Every column of the derived Y equals the numeric Algorithm 2.1 (runtime/recursive.py)."""
    spec, Y, rr = _spec(name), _fn(name, "Y", method), _recursive(name)
    names = _model(name).theta_names
    rng = _rng("Y_alg21", name, method)
    for k in range(N_STATES):
        q, qd, qdd = _state(rng, spec.n)
        Ys, Yr = Y(q, qd, qdd)["Y"], rr(q, qd, qdd)
        assert Ys.shape == Yr.shape == (spec.n, len(names))
        worst = names[int(np.argmax(np.abs(Ys - Yr).max(axis=0)))]
        _close(Ys, Yr, f"state {k} (worst column {worst})")


@pytest.mark.parametrize("name, method", _cases("Y"))
def test_Y_standard_layout(name, method):
    """Y16 @ map_10_to_16 is the standard-layout regressor: Y10 theta10 == tau."""
    spec, Y = _spec(name), _fn(name, "Y", method)
    m = _model(name)
    N = map_10_to_16(m.bodies, m.n)
    th10, model, data = theta10(spec), *_pin(name)
    rng = _rng("Y10", name, method)
    for k in range(N_STATES):
        q, qd, qdd = _state(rng, spec.n)
        tau = _rnea(spec, model, data, q, qd, qdd)
        _close(Y(q, qd, qdd)["Y"] @ N @ th10, tau, f"state {k}")


# --- H, C, g, tau ----------------------------------------------------------------------------


@pytest.mark.parametrize("name, method", _cases("H"))
def test_H_equals_crba_and_is_spd(name, method):
    """(2.14) H(q, theta) == pin.crba (armature included); H symmetric positive definite."""
    spec, H = _spec(name), _fn(name, "H", method)
    th, model, data = theta16(spec), *_pin(name)
    rng = _rng("H", name, method)
    for k in range(N_STATES):
        q = _state(rng, spec.n)[0]
        Hs = H(q, th)["H"]
        _close(Hs, _crba(model, data, q), f"state {k}")
        _close(Hs, Hs.T, f"state {k}: symmetry")
        eig = np.linalg.eigvalsh(Hs)
        assert eig.min() > 0.0, f"state {k}: H not positive definite, eigenvalues {eig}"


@pytest.mark.parametrize("name, method", _cases("C"))
def test_C_christoffel(name, method):
    """Hdot - 2C skew (Hdot by central differences of pin.crba), C == computeCoriolisMatrix."""
    spec, C = _spec(name), _fn(name, "C", method)
    th, model, data = theta16(spec), *_pin(name)
    rng = _rng("C", name, method)
    h = FD_STEP
    for k in range(N_STATES):
        q, qd, _ = _state(rng, spec.n)
        Cs = C(q, qd, th)["C"]
        _close(Cs, _coriolis(model, data, q, qd), f"state {k}: C vs Pinocchio")
        Hdot = (_crba(model, data, q + h * qd) - _crba(model, data, q - h * qd)) / (2 * h)
        N = Hdot - 2 * Cs
        scale = max(np.linalg.norm(Hdot), 2 * np.linalg.norm(Cs), FLOOR)
        err = np.linalg.norm(N + N.T)
        assert err <= FD_RTOL * scale, f"state {k}: |N + N^T| {err:.3e} vs scale {scale:.3e}"
        _close(Cs + Cs.T, Hdot, f"state {k}: C + C^T vs Hdot", rtol=FD_RTOL)


@pytest.mark.parametrize("name, method", _cases("g"))
def test_g_equals_pinocchio(name, method):
    """(2.20) g(q, theta) == computeGeneralizedGravity."""
    spec, g = _spec(name), _fn(name, "g", method)
    th, model, data = theta16(spec), *_pin(name)
    rng = _rng("g", name, method)
    for k in range(N_STATES):
        q = _state(rng, spec.n)[0]
        ref = pin.computeGeneralizedGravity(model, data, q)
        _close(g(q, th)["g"].ravel(), ref, f"state {k}")


@pytest.mark.parametrize("name, method", _cases("tau"))
def test_tau_equals_rnea(name, method):
    """tau(q, qd, qdd, theta) == rnea + friction."""
    spec, tau = _spec(name), _fn(name, "tau", method)
    th, model, data = theta16(spec), *_pin(name)
    rng = _rng("tau", name, method)
    for k in range(N_STATES):
        q, qd, qdd = _state(rng, spec.n)
        ref = _rnea(spec, model, data, q, qd, qdd)
        _close(tau(q, qd, qdd, th)["tau"].ravel(), ref, f"state {k}")


# --- Y_sl, W ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name, method", _cases("Y_sl", "Y"))
def test_Y_sl_reduces_to_Y(name, method):
    """Y_sl(q, qd, qd, qdd) == Y(q, qd, qdd), every column."""
    spec, Ysl, Y = _spec(name), _fn(name, "Y_sl", method), _fn(name, "Y", method)
    rng = _rng("Ysl_Y", name, method)
    for k in range(N_STATES):
        q, qd, qdd = _state(rng, spec.n)
        _close(Ysl(q, qd, qd, qdd)["Y_sl"], Y(q, qd, qdd)["Y"], f"state {k}")


@pytest.mark.parametrize("name, method", _cases("Y_sl"))
def test_Y_sl_theta(name, method):
    """(1.33) Y_sl theta == H qdd_r + C(q, qd) qd_r + g + friction(qd), Pinocchio's H, C, g."""
    spec, Ysl = _spec(name), _fn(name, "Y_sl", method)
    th, model, data = theta16(spec), *_pin(name)
    rng = _rng("Ysl", name, method)
    for k in range(N_STATES):
        q, qd, qdd_r = _state(rng, spec.n)
        qd_r = rng.uniform(-2.0, 2.0, spec.n)
        ref = (
            _crba(model, data, q) @ qdd_r
            + _coriolis(model, data, q, qd) @ qd_r
            + pin.computeGeneralizedGravity(model, data, q)
            + viscous_coulomb(spec, qd)
        )
        _close(Ysl(q, qd, qd_r, qdd_r)["Y_sl"] @ th, ref, f"state {k}")


@pytest.mark.parametrize("name, method", _cases("W"))
def test_W_momentum(name, method):
    """(2.51) W(q, qd) theta == H(q) qd."""
    spec, W = _spec(name), _fn(name, "W", method)
    th, model, data = theta16(spec), *_pin(name)
    rng = _rng("W", name, method)
    for k in range(N_STATES):
        q, qd, _ = _state(rng, spec.n)
        _close(W(q, qd)["W"] @ th, _crba(model, data, q) @ qd, f"state {k}")


@pytest.mark.parametrize("name, method", _cases("Y_beta", "W", "Y"))
def test_Y_beta(name, method):
    """Y_beta(q, qd) theta == g - C^T qd + friction (Pinocchio), and column by column
    Y(q, qd, qdd) == d/dt W(q, qd) + Y_beta(q, qd) with the derivative along (qd, qdd) by a
    central difference (FD_RTOL): the filtered regressor's identity, no qdd in Y_beta."""
    spec, Yb, W, Y = (_spec(name), *(_fn(name, f, method) for f in ("Y_beta", "W", "Y")))
    th, model, data = theta16(spec), *_pin(name)
    rng = _rng("Y_beta", name, method)
    for k in range(N_STATES // 5):
        q, qd, qdd = _state(rng, spec.n)
        beta = (
            pin.computeGeneralizedGravity(model, data, q)
            - _coriolis(model, data, q, qd).T @ qd
            + viscous_coulomb(spec, qd)
        )
        _close(Yb(q, qd)["Y_beta"] @ th, beta, f"state {k}: Y_beta theta")
        h = FD_STEP
        Wd = (W(q + h * qd, qd + h * qdd)["W"] - W(q - h * qd, qd - h * qdd)["W"]) / (2 * h)
        _close(Wd + Yb(q, qd)["Y_beta"], Y(q, qd, qdd)["Y"], f"state {k}: Y", FD_RTOL)


# --- random physical parameters --------------------------------------------------------------


_ALL = ("Y", "Y_sl", "W", "Y_beta", "H", "C", "g", "tau")


@pytest.mark.parametrize("name, method", _cases(*_ALL, emitted=True))
def test_random_parameters(name, method):
    """All programs at random masses, com, full inertia tensors, armature and friction.

    The derivation does not depend on the spec's inertial values; the spec's own values leave
    many entries at zero (point masses), which this test exercises against Pinocchio.
    """
    spec = _spec(name)
    rng = _rng("random", name, method)
    f = {k: _fn(name, k, EMIT_METHOD[k] if method == "emitted" else method) for k in _ALL}
    for trial in range(5):
        rs = _random_spec(spec, rng)
        th = theta16(rs)
        model = build_model(rs)
        data = model.createData()
        for k in range(N_STATES // 5):
            at = f"parameters {trial}, state {k}"
            q, qd, qdd = _state(rng, spec.n)
            qd_r = rng.uniform(-2.0, 2.0, spec.n)
            tau = _rnea(rs, model, data, q, qd, qdd)
            H, C = _crba(model, data, q), _coriolis(model, data, q, qd)
            g = pin.computeGeneralizedGravity(model, data, q)
            _close(f["Y"](q, qd, qdd)["Y"] @ th, tau, f"{at}: Y")
            _close(f["tau"](q, qd, qdd, th)["tau"].ravel(), tau, f"{at}: tau")
            _close(f["H"](q, th)["H"], H, f"{at}: H")
            _close(f["C"](q, qd, th)["C"], C, f"{at}: C")
            _close(f["g"](q, th)["g"].ravel(), g, f"{at}: g")
            _close(f["W"](q, qd)["W"] @ th, H @ qd, f"{at}: W")
            beta = g - C.T @ qd + viscous_coulomb(rs, qd)
            _close(f["Y_beta"](q, qd)["Y_beta"] @ th, beta, f"{at}: Y_beta")
            ref = H @ qdd + C @ qd_r + g + viscous_coulomb(rs, qd)
            _close(f["Y_sl"](q, qd, qd_r, qdd)["Y_sl"] @ th, ref, f"{at}: Y_sl")


# --- kinematics ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(SPECS))
def test_kinematics(name):
    """fk, J, Jdot, Jdot_qd of the tool frame == Pinocchio's frame "tool": placement,
    LOCAL_WORLD_ALIGNED J and its time variation, classical acceleration."""
    spec, kin = _spec(name), _fn(name, "kin", "closed")
    model, data = _pin(name)
    fid = model.getFrameId(TOOL_FRAME)
    rng = _rng("kin", name)
    for k in range(N_STATES):
        q, qd, _ = _state(rng, spec.n)
        out = kin(q, qd)
        pin.forwardKinematics(model, data, q, qd, np.zeros(spec.n))
        pin.updateFramePlacements(model, data)
        T = data.oMf[fid].homogeneous.copy()
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        pin.computeJointJacobiansTimeVariation(model, data, q, qd)
        Jdot = pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        _close(out["fk"], T, f"state {k}: fk")
        _close(out["J"], J, f"state {k}: J")
        _close(out["Jdot"], Jdot, f"state {k}: Jdot")
        _close(out["Jdot_qd"].ravel(), acc, f"state {k}: Jdot_qd")
        _close(out["Jdot"] @ qd, acc, f"state {k}: Jdot qd")
        _close(
            out["J"] @ qd,
            pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector,
            f"state {k}: J qd",
        )


def test_Jdot_is_the_time_derivative_of_J():
    """Independent of Pinocchio: Jdot == (J(q + h qd) - J(q - h qd)) / 2h, tool frame off axis."""
    name = "stanford_like"
    spec, kin = _spec(name), _fn(name, "kin", "closed")
    assert not np.allclose(spec.tool.matrix, np.eye(4))
    rng = _rng("Jdot-fd", name)
    for k in range(10):
        q, qd, _ = _state(rng, spec.n)
        h = 1e-6
        fd = (kin(q + h * qd, qd)["J"] - kin(q - h * qd, qd)["J"]) / (2 * h)
        _close(kin(q, qd)["Jdot"], fd, f"state {k}: Jdot vs central difference", rtol=1e-7)


# --- base parameters -------------------------------------------------------------------------


def _stack(name: str, states: int, key) -> np.ndarray:
    Y, n = _fn(name, "Y", "closed"), _spec(name).n
    rng = _rng(*key)
    return np.vstack([Y(*_state(rng, n))["Y"] for _ in range(states)])


@pytest.mark.parametrize("name", list(SPECS))
def test_base_count_equals_rank(name):
    """The number of base parameters is the numerical rank of a fresh stack of regressors."""
    bp = _base(name)
    r = len(_model(name).theta_names)
    S = _stack(name, 3 * r // _spec(name).n + 10, ("rank", name))
    rank = int(np.linalg.matrix_rank(S))
    assert len(bp.columns) == bp.rank == rank
    assert bp.K.shape == (rank, r)
    # the kept columns alone have full rank, and map to themselves
    assert np.linalg.matrix_rank(S[:, list(bp.columns)]) == rank
    np.testing.assert_array_equal(bp.K[:, list(bp.columns)], np.eye(rank))


@pytest.mark.parametrize("name", list(SPECS))
def test_base_regressor(name):
    """Y == Y_base K at fresh states, and Y_base theta_base == tau (theta_base = K theta16)."""
    spec, bp, Y = _spec(name), _base(name), _fn(name, "Y", "closed")
    th_base = bp.K @ theta16(spec)
    model, data = _pin(name)
    cols = list(bp.columns)
    rng = _rng("base", name)
    for k in range(N_STATES):
        q, qd, qdd = _state(rng, spec.n)
        Ys = Y(q, qd, qdd)["Y"]
        _close(Ys[:, cols] @ bp.K, Ys, f"state {k}: Y_base K")
        tau = _rnea(spec, model, data, q, qd, qdd)
        _close(Ys[:, cols] @ th_base, tau, f"state {k}: Y_base theta_base")


def test_base_fig_2_1_grouping():
    """Fig. 2.1 (planar2_load): (2.82)'s Y(14) = Y(15), so the base set merges m3 px^2, Izz3.

    The thesis keeps 5 parameters of interest (m2, m3, m3 px, m3 px^2, Izz); they span only 3
    independent columns, and appear in fewer than 5 base parameters. m1 plays no role at all.
    """
    name = "planar2_load"
    names = list(_model(name).theta_names)
    idx = {nm: i for i, nm in enumerate(names)}
    S = _stack(name, 40, ("fig21", name))
    # (2.82): Y(14) == Y(15), the payload's m px^2 and Izz columns (body 3)
    np.testing.assert_allclose(S[:, idx["mpxx_3"]], S[:, idx["Izz_3"]], rtol=0, atol=1e-12)
    assert np.linalg.norm(S[:, idx["Izz_3"]]) > 1.0
    assert np.abs(S[:, idx["m_1"]]).max() == 0.0
    bp = _base(name)
    assert idx["m_1"] not in bp.columns
    # one base parameter holds both, with coefficient 1 each
    rows = [i for i in range(len(bp.columns)) if bp.K[i, idx["Izz_3"]] != 0.0]
    assert len(rows) == 1, bp.names
    row = bp.K[rows[0]]
    assert row[idx["Izz_3"]] == 1.0 and row[idx["mpxx_3"]] == 1.0, bp.names[rows[0]]
    interest = [idx[nm] for nm in ("m_2", "m_3", "mpx_3", "mpxx_3", "Izz_3")]
    assert np.linalg.matrix_rank(S[:, interest]) == 3
    involved = {i for i in range(len(bp.columns)) if np.any(bp.K[i, interest] != 0.0)}
    assert len(involved) < 5, [bp.names[i] for i in sorted(involved)]


# --- known / unknown split (2.37)-(2.40) -----------------------------------------------------

# entries of theta16 that involve each mark ((2.97): theta2 = m, m p; theta4 = m p p; theta3 = I)
_BODY_MARKS = {
    "mass": BODY16[0:10],
    "com": BODY16[1:10],
    "inertia": BODY16[10:16],
}
_JOINT_MARKS = {"armature": "Ia", "viscous": "Fv", "coulomb": "Fc"}


def _expected_unknown(spec: RobotSpec) -> set[str]:
    out: set[str] = set()
    bodies = [lk.unknown for lk in spec.links]
    if spec.payload is not None:
        bodies.append(spec.payload.unknown)
    for b, marks in enumerate(bodies):
        for mk in marks:
            out |= {f"{k}_{b + 1}" for k in _BODY_MARKS.get(mk, ())}
    for j, lk in enumerate(spec.links):
        out |= {f"{_JOINT_MARKS[mk]}_{j + 1}" for mk in lk.unknown if mk in _JOINT_MARKS}
    return out


def test_unknown_marks_examples():
    """Two specs written out: puma4's unknown payload mass, Fig. 2.1's m2 and whole load."""
    u4 = layout(_spec("puma4")).unknown
    names4 = np.array(layout(_spec("puma4")).names)
    assert set(names4[u4]) == {f"{k}_5" for k in BODY16[:10]}  # m, m p, m p p of the payload
    lay = layout(_spec("planar2_load"))
    got = set(np.array(lay.names)[lay.unknown])
    assert got == {f"{k}_2" for k in BODY16[:10]} | {f"{k}_3" for k in BODY16}
    assert not any(nm.startswith(JOINT_PARAMS) for nm in got)


@pytest.mark.parametrize("name", list(SPECS))
def test_unknown_partition(name):
    """(2.37)-(2.40): Y_k theta_k + Y_u theta_u == Y theta; theta_u = entries involving marks."""
    spec = _spec(name)
    lay = layout(spec)
    u = lay.unknown
    assert lay.names == _model(name).theta_names
    assert set(np.array(lay.names)[u]) == _expected_unknown(spec)
    # the entries outside theta_u do not change when the marked quantities do
    rng = _rng("unknown", name)
    base = _random_spec(spec, rng)
    changed = _random_spec(spec, rng)

    def merge(lk_base, lk_new):
        # the spec's marks are field names of Link / Payload
        return dataclasses.replace(lk_base, **{mk: getattr(lk_new, mk) for mk in lk_base.unknown})

    links = tuple(merge(a, b) for a, b in zip(base.links, changed.links))
    payload = None if base.payload is None else merge(base.payload, changed.payload)
    moved = dataclasses.replace(base, links=links, payload=payload)
    d = theta16(moved) - theta16(base)
    assert np.all(d[~u] == 0.0), np.array(lay.names)[(~u) & (d != 0)]
    assert np.all(d[u] != 0.0), np.array(lay.names)[u & (d == 0)]
    # the partition itself
    Y, th = _fn(name, "Y", "closed"), theta16(spec)
    for k in range(N_STATES):
        Ys = Y(*_state(rng, spec.n))["Y"]
        _close(Ys[:, ~u] @ th[~u] + Ys[:, u] @ th[u], Ys @ th, f"state {k}")
