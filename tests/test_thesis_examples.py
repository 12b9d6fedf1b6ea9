"""The thesis's worked example of Fig. 2.1, with symbolic l1, l2 and g: (2.82) and (2.86).

The 2-DOF vertical planar arm has point-mass links at their frame origins and carries a
uniform bar (link 3 = the load, frame {3} at distance l2 along x2, mass centre p_x on x3,
diagonal inertia). theta = [m2, m3, m3 px, m3 px^2, Izz] (2.82)-(2.83).

The printed (2.82) has typesetting slips that its own derivation (the h-vectors, Y_c and Y_g
just above it) contradicts: Y(11) lost a factor l1 on qdd1, Y(12) lost c2 in its qdd1 term,
row 2 multiplies qdd2 by h11 where the derivation gives h22, and Y(23) has 2 l2^2 for 2 l2.
The reference below is the thesis's own step-2 derivation (h11, h12, h22, Y_c, Y_g), and the
second reference is the recursive example of 2.3.8 (beta, pi), which the thesis states is
identical to (2.86). Our closed form and our recursive form must equal both exactly.
"""

from __future__ import annotations

import pytest
import sympy as sp

from regdyn.derive.functions import Model, derive_Y
from regdyn.derive.kinematics import Body, Chain, Frame, Joint
from regdyn.model.parameters import BODY16, JOINT_PARAMS

l1, l2, g = sp.symbols("l1 l2 g", positive=True)
q1, q2, qd1, qd2, qdd1, qdd2 = sp.symbols("q1 q2 qd1 qd2 qdd1 qdd2", real=True)
s1, c1 = sp.sin(q1), sp.cos(q1)
s2, c2 = sp.sin(q2), sp.cos(q2)
s12, c12 = sp.sin(q1 + q2), sp.cos(q1 + q2)


def fig21_model() -> Model:
    chain = Chain(
        joints=(
            Joint("revolute", Frame(), Frame()),
            Joint("revolute", Frame(p=sp.Matrix([l1, 0, 0])), Frame()),
        ),
        bodies=(
            Body(0),
            Body(1),
            Body(1, Frame(p=sp.Matrix([l2, 0, 0]))),
        ),  # the bar: frame {3} = {2} + l2 x2
        gravity=sp.Matrix([0, -g, 0]),  # U = m2 g l1 s1 + ...: gravity along -y0
    )
    names = tuple(f"{k}_{b}" for b in (1, 2, 3) for k in BODY16)
    names += tuple(f"{k}_{j}" for j in (1, 2) for k in JOINT_PARAMS)
    return Model("fig2_1", chain, names)


#: columns of theta = [m2, m3, m3 px, m3 px^2, Izz3] in the 16-per-body layout (2.97)
COLS = [16 + BODY16.index("m")] + [32 + BODY16.index(k) for k in ("m", "mpx", "mpxx", "Izz")]


def thesis_282() -> sp.Matrix:
    """(2.82) assembled from the thesis's step-2 extraction h11, h12, h22, Y_c, Y_g."""
    h11 = sp.Matrix([[l1**2, l1**2 + 2 * l1 * l2 * c2 + l2**2, 2 * (l1 * c2 + l2), 1, 1]])
    h12 = sp.Matrix([[0, l2**2 + l1 * l2 * c2, l1 * c2 + 2 * l2, 1, 1]])
    h22 = sp.Matrix([[0, l2**2, 2 * l2, 1, 1]])
    a = qd2 * (2 * qd1 + qd2)
    Yc = sp.Matrix(
        [
            [0, -l1 * l2 * s2 * a, -l1 * s2 * a, 0, 0],
            [0, l1 * l2 * s2 * qd1**2, l1 * s2 * qd1**2, 0, 0],
        ]
    )
    Yg = sp.Matrix(
        [
            [l1 * c1 * g, (l1 * c1 + l2 * c12) * g, c12 * g, 0, 0],
            [0, l2 * c12 * g, c12 * g, 0, 0],
        ]
    )
    return (h11 * qdd1 + h12 * qdd2).col_join(h12 * qdd1 + h22 * qdd2) + Yc + Yg


def thesis_286() -> sp.Matrix:
    """The recursive example of section 2.3.8, stated there to equal (2.86)."""
    b2 = l1 * c2 * qdd1 + l1 * s2 * qd1**2 + c12 * g + l2 * (qdd1 + qdd2)
    b1 = l1 * s2 * qdd1 - l1 * c2 * qd1**2 + s12 * g - l2 * (qd1 + qd2) ** 2
    pi32 = l1**2 * qdd1 + l1 * c1 * g
    pi33 = l1 * (s2 * b1 + c2 * b2) + l2 * b2
    pi34 = (l2 + l1 * c2) * (qdd1 + qdd2) - l1 * s2 * (qd1 + qd2) ** 2 + b2
    a = qdd1 + qdd2
    return sp.Matrix([[pi32, pi33, pi34, a, a], [0, l2 * b2, l2 * a + b2, a, a]])


def _same(A: sp.Matrix, B: sp.Matrix) -> bool:
    D = (A - B).applyfunc(lambda e: sp.simplify(sp.expand(sp.expand_trig(e))))
    return D == sp.zeros(*A.shape)


@pytest.mark.parametrize("method", ["closed", "recursive"])
def test_fig21_regressor_matches_282_and_286(method):
    prog = derive_Y(fig21_model(), method).finish()
    Y = prog.expanded("Y")
    ours = Y.extract([0, 1], COLS)
    assert _same(ours, thesis_282())
    assert _same(ours, thesis_286())
    # m1 plays no role and the bar's px^2 and Izz columns coincide: Y(14) = Y(15)
    assert Y[:, BODY16.index("m")] == sp.zeros(2, 1)
    assert _same(ours[:, 3], ours[:, 4])


def test_reference_is_not_trivially_equal():
    """The comparison can fail: a one-term change of (2.82) is detected."""
    bad = thesis_282()
    bad[1, 2] += l2 * qdd2
    prog = derive_Y(fig21_model(), "closed").finish()
    ours = prog.expanded("Y").extract([0, 1], COLS)
    assert not _same(ours, bad)
