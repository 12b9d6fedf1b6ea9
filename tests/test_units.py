"""Unit tests of the building blocks: SymPy -> CasADi translator, programs, parameter maps."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from regdyn.derive.casadi_gen import Translator, function, to_sx
from regdyn.derive.program import Program
from regdyn.model.parameters import (
    BODY10,
    M_BODY,
    N_BODY,
    body_theta10,
    body_theta16,
    layout,
    map_10_to_16,
    map_16_to_10,
    theta10,
    theta16,
)
from regdyn.model.spec import load_spec, shipped_specs

x, y, z = sp.symbols("x y z", real=True)
EXPRS = [
    x + y * z,
    -x,
    -3 * x * y,
    sp.Rational(54, 125) * x - sp.Rational(1, 3),
    x**2 + y**3 - 1 / (1 + z**2),
    sp.sqrt(1 + x**2) + (2 + y**2) ** sp.Rational(3, 2),
    sp.sin(x + sp.pi / 3) * sp.cos(y) - sp.sign(z),
    sp.pi * x + sp.Float(0.25) * y,
]


@pytest.mark.parametrize("expr", EXPRS, ids=str)
def test_translator_matches_sympy(expr):
    X = ca.SX.sym("X", 3)
    tr = Translator({x: X[0], y: X[1], z: X[2]})
    f = ca.Function("f", [X], [tr(expr)])
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = rng.uniform(-2, 2, 3)
        ref = float(expr.subs({x: v[0], y: v[1], z: v[2]}).evalf(30))
        assert float(f(v)) == pytest.approx(ref, rel=1e-13, abs=1e-13)


def test_translator_rejects_what_it_does_not_know():
    tr = Translator({x: ca.SX.sym("a")})
    with pytest.raises(ValueError, match="cannot translate"):
        tr(sp.tan(x))
    with pytest.raises(ValueError, match="neither an input nor assigned"):
        tr(y)


def test_translator_shares_subexpressions():
    """One SX node per distinct SymPy subexpression: the DAG walk is memoized."""
    X = ca.SX.sym("X")
    tr = Translator({x: X})
    big = sp.sin(x) * sp.cos(x)
    out = tr(big + big**2)
    f = ca.Function("f", [X], [out])
    assert f.n_instructions() < 10


def test_program_let_cse_and_evaluation_agree():
    prog = Program(inputs={"q": [x, y]})
    a = prog.let(sp.sin(x) * y)
    b = prog.let(sp.sin(x) * y)  # same expression, same symbol
    assert a is b
    prog.outputs["out"] = sp.Matrix([[a + sp.cos(x) * a], [a * a + 1]])
    prog.let(x * 7)  # dead: pruned
    fin = prog.finish()
    assert all(e != 7 * x for _, e in fin.assigns)  # the dead assignment is gone
    f = fin.compile_python()
    ins, outs = to_sx(fin)
    g = function("g", list(ins.items()), [("out", outs["out"])])
    for v in np.random.default_rng(1).uniform(-1, 1, (10, 2)):
        ref = prog.expanded("out").subs({x: v[0], y: v[1]})
        ref = np.array(ref, dtype=float).ravel()
        assert np.allclose(f(v)["out"].ravel(), ref, rtol=1e-14)
        assert np.allclose(np.asarray(g(v)).ravel(), ref, rtol=1e-14)


@st.composite
def bodies(draw):
    m = draw(st.floats(0.0, 50.0))
    com = draw(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3))
    # a physical inertia: principal moments with the triangle inequality, random rotation
    a, b = draw(st.floats(0.0, 1.0)), draw(st.floats(0.0, 1.0))
    c = draw(st.floats(abs(a - b), a + b)) if a + b > 0 else 0.0
    angles = draw(st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3))
    R = _rot(*angles)
    tensor = R @ np.diag([a, b, c]) @ R.T
    inertia = [tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2]]
    return m, np.array(com), np.array(inertia), tensor


def _rot(r, p, yaw):
    cr, sr, cp, spp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(yaw), np.sin(yaw)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, spp], [0, 1, 0], [-spp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


@settings(max_examples=200, deadline=None)
@given(bodies())
def test_parameter_maps_follow_the_parallel_axis_theorem(body):
    m, com, inertia, tensor = body
    th16 = body_theta16(m, com, inertia)
    th10 = body_theta10(m, com, inertia)
    assert np.allclose(M_BODY @ th16, th10, atol=1e-12)
    # standard layout by hand: I_o = I_c + m (|c|^2 I - c c^T), Pinocchio's order
    Io = tensor + m * (com @ com * np.eye(3) - np.outer(com, com))
    ref = [m, *(m * com), Io[0, 0], Io[0, 1], Io[1, 1], Io[0, 2], Io[1, 2], Io[2, 2]]
    assert np.allclose(th10, ref, atol=1e-12)
    assert len(BODY10) == 10
    # N is a right inverse, and N theta10 is a thesis vector with the same standard image
    assert np.allclose(M_BODY @ N_BODY, np.eye(10))
    assert np.allclose(M_BODY @ (N_BODY @ th10), th10, atol=1e-12)


@pytest.mark.parametrize("path", shipped_specs(), ids=lambda p: p.stem)
def test_full_parameter_maps(path):
    """theta10 = M theta16 for the whole vector (bodies and joint entries), and M N = I."""
    spec = load_spec(path)
    lay = layout(spec)
    M, N = map_16_to_10(lay.bodies, spec.n), map_10_to_16(lay.bodies, spec.n)
    np.testing.assert_allclose(M @ theta16(spec), theta10(spec), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(M @ N, np.eye(M.shape[0]), atol=1e-14)
    assert M.shape == (len(theta10(spec)), lay.size)
