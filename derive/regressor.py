"""Regressor dynamics: closed form (2.3.3) and symbolic recursive form (2.87)-(2.106).

Closed form. The Lagrangian is linkwise additive (2.30)-(2.31), so each body's Lagrange
expression is a block of its own, (2.36): `Y^(i) theta^(i)`. For body i and joint j <= i,
the thesis's (2.68) collapses, through (2.41)-(2.42), to the body's Newton-Euler wrench
projected on joint j's column of the link Jacobian:

    Y^(i)_j = J_v,j^(i)T [A_i  0  0] + J_w,j^(i)T [0  Phi_i  E_i]        (2.68) = (2.36)

with A_i of (A.8)/(2.88)-(2.89) (the linear momentum rate, linear in theta_2), Phi_i of
(A.20)/(2.94) (first-moment terms p x (vdot + H p), linear in theta_1, theta_4) and E_i of
(A.11)/(2.91) (rotational terms, linear in theta_3); J_v,j^(i) = o_j x z_j and
J_w,j^(i) = z_j are joint j's Jacobian column (2.45)-(2.46) in link frame {i} at its origin.
No block depends on another body: that is the closed form's defining property, and what
lets (2.37)-(2.40) pick blocks for the known/unknown split.

Recursive form. The same blocks, summed by the inward recursion (2.103), (2.105), rows
(2.106). It is kept as a second derivation (different summation order, different
cancellation pattern) and compared in tests and benchmarks.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from regdyn.model.parameters import body_slice

from .kinematics import Chain, Geometry, Motion, cross, motion
from .program import Program

__all__ = [
    "omega",
    "B_of",
    "A_block",
    "Psi_block",
    "E_block",
    "body_blocks",
    "closed_form",
    "recursive_form",
    "joint_columns",
    "body_regressor",
    "momentum_partials",
]


def omega(x: Sequence[sp.Expr]) -> sp.Matrix:
    """Skew matrix Omega(x) of (A.7): Omega(x) y = x cross y."""
    return sp.Matrix([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])


def B_of(d: Sequence[sp.Expr]) -> sp.Matrix:
    """(A.12): cI d = B(d) theta_3 with theta_3 = [Ixx Iyy Izz Ixy Ixz Iyz], (A.9) signs."""
    d1, d2, d3 = d
    return sp.Matrix([[d1, 0, 0, -d2, -d3, 0], [0, d2, 0, -d1, 0, -d3], [0, 0, d3, 0, -d1, -d2]])


def H_matrix(w: sp.Matrix, wd: sp.Matrix, w2: sp.Matrix | None = None) -> sp.Matrix:
    """(2.89): Omega(wdot) + w w^T - |w|^2 I, so that wdot x p + w x (w x p) = H p.

    With a second angular velocity w2, the symmetrized bilinear form of the velocity terms:
    (w x (w2 x p) + w2 x (w x p)) / 2 = ((w w2^T + w2 w^T) / 2 - (w . w2) I) p.
    """
    if w2 is None or w2 is w:
        return omega(wd) + w * w.T - (w.T * w)[0] * sp.eye(3)
    return omega(wd) + (w * w2.T + w2 * w.T) / 2 - (w.T * w2)[0] * sp.eye(3)


def A_block(vd: sp.Matrix, H: sp.Matrix) -> sp.Matrix:
    """(A.8)/(2.88): F = m (vdot + H p) = [vdot  H] theta_2, shape (3, 4)."""
    return vd.row_join(H)


def Psi_block(H: sp.Matrix) -> sp.Matrix:
    """(A.14), (A.19): m p x (H p) = Psi theta_4, shape (3, 6)."""
    h1, h2, h3 = H.row(0), H.row(1), H.row(2)
    z = sp.zeros(1, 3)
    psi9 = sp.Matrix.vstack(
        z.row_join(h3).row_join(-h2),
        (-h3).row_join(z).row_join(h1),
        h2.row_join(-h1).row_join(z),
    )
    # columns e1, e5, e9, e2+e4, e3+e7, e6+e8 (1-based) of the 9x9 identity
    cols = [(0,), (4,), (8,), (1, 3), (2, 6), (5, 7)]
    return sp.Matrix.hstack(*[sum((psi9[:, c] for c in cc), sp.zeros(3, 1)) for cc in cols])


def E_block(w: sp.Matrix, wd: sp.Matrix, w2: sp.Matrix | None = None) -> sp.Matrix:
    """(2.91): cI wdot + w x cI w = E theta_3, E = B(wdot) + Omega(w) B(w), shape (3, 6).

    With w2: the symmetrized (w x cI w2 + w2 x cI w) / 2 in place of w x cI w.
    """
    if w2 is None or w2 is w:
        return B_of(wd) + omega(w) * B_of(w)
    return B_of(wd) + (omega(w) * B_of(w2) + omega(w2) * B_of(w)) / 2


def body_blocks(prog: Program, w, wd, vd, w2=None) -> tuple[sp.Matrix, sp.Matrix]:
    """Force and moment (about the body frame origin) regressors of one body, each (3, 16).

    Columns follow (2.97): theta_2 (4), theta_4 (6), theta_3 (6).
        F = [A  0  0] theta^(i),   N = [0  -Omega(vdot)  Psi  E] theta^(i)   (2.92)-(2.96)
    With w2 (a bilinear pass, :func:`~regdyn.derive.kinematics.motion`), the velocity
    products are the symmetrized bilinear forms in (w, w2).
    """
    H = prog.letv(H_matrix(w, wd, w2)).reshape(3, 3)
    F = A_block(vd, H).row_join(sp.zeros(3, 12))
    Phi = (-omega(vd)).row_join(Psi_block(H))  # (2.94), on [theta_1; theta_4]
    N = sp.zeros(3, 1).row_join(Phi).row_join(E_block(w, wd, w2))
    return prog.letv(F).reshape(3, 16), prog.letv(N).reshape(3, 16)


def _body_motion(chain: Chain, mot: Motion, b: int):
    """(w, wd, vd, w2) of body b in its own frame (rigid transfer by its placement X)."""
    body = chain.bodies[b]
    k = body.link
    w, wd, vd, w2 = mot.w[k], mot.wd[k], mot.vd[k], mot.w2[k]
    if body.X.is_identity:
        return w, wd, vd, w2
    Rt, p = body.X.R.T, body.X.p
    if w2 is w:
        ww = cross(w, cross(w, p))
        return Rt * w, Rt * wd, Rt * (vd + cross(wd, p) + ww), Rt * w
    ww = (cross(w, cross(w2, p)) + cross(w2, cross(w, p))) / 2
    return Rt * w, Rt * wd, Rt * (vd + cross(wd, p) + ww), Rt * w2


def _body_axes(chain: Chain, geo: Geometry, b: int):
    """Axes and axis points of joints 0..link of body b, in the body frame."""
    body = chain.bodies[b]
    axes, origins = geo.axis[body.link], geo.origin[body.link]
    if body.X.is_identity:
        return axes, origins
    Rt, p = body.X.R.T, body.X.p
    return [Rt * a for a in axes], [Rt * (o - p) for o in origins]


def _contract(prog: Program, F: sp.Matrix, N: sp.Matrix, theta, b: int):
    """Body wrench itself, F theta^(b) and N theta^(b), when parameters are given."""
    if theta is None:
        return F, N
    tb = sp.Matrix(theta[body_slice(b)])
    return prog.letv(F * tb), prog.letv(N * tb)


def closed_form(prog: Program, chain: Chain, geo: Geometry, mot: Motion, theta=None) -> sp.Matrix:
    """Closed-form body columns of Y, shape (n, 16 * bodies): blocks Y^(i) of (2.35)-(2.36).

    With `theta` (symbols, thesis layout) the blocks are contracted with their parameters
    first, giving the body part of Y theta, shape (n, 1), at a fraction of the cost.
    """
    n = chain.n
    cols = []
    for b in range(len(chain.bodies)):
        F, N = body_blocks(prog, *_body_motion(chain, mot, b))
        F, N = _contract(prog, F, N, theta, b)
        axes, origins = _body_axes(chain, geo, b)
        block = sp.zeros(n, F.shape[1])
        for j, (z, o) in enumerate(zip(axes, origins)):
            if chain.joints[j].kind == "revolute":
                jv = cross(o, z)  # (2.45): z_j x (O_i - o_j), O_i = 0 in frame {i}
                row = z.T * N + jv.T * F
            else:
                row = z.T * F
            block[j, :] = row.applyfunc(prog.let)
        cols.append(block)
    if theta is not None:
        return sp.Matrix(n, 1, [prog.let(sum(b[j, 0] for b in cols)) for j in range(n)])
    return sp.Matrix.hstack(*cols)


def recursive_form(
    prog: Program, chain: Chain, geo: Geometry, mot: Motion, theta=None
) -> sp.Matrix:
    """Body columns of Y by the inward recursion (2.98)-(2.106), shape (n, 16 * bodies).

    With `theta` the recursion carries wrenches instead of regressor blocks: (n, 1).
    """
    n, nb = chain.n, len(chain.bodies)
    r = body_slice(nb).start if theta is None else 1  # every body's columns
    f = sp.zeros(3, r)  # (2.98): f_{n+1} regressor, starts at zero (no contact)
    nn = sp.zeros(3, r)
    rows: list[sp.Matrix] = [sp.zeros(1, r)] * n
    for i in reversed(range(n)):
        if i < n - 1:
            R, p = geo.R[i + 1], geo.p[i + 1]
            Rf = (R * f).applyfunc(prog.let)
            # (2.103) and (2.105): f_i = R f_{i+1} + F_i, n_i = R n_{i+1} + P x R f_{i+1} + N_i
            f = Rf
            nn = (R * nn + omega(p) * Rf).applyfunc(prog.let)
        else:
            f, nn = sp.zeros(3, r), sp.zeros(3, r)
        for b, body in enumerate(chain.bodies):
            if body.link != i:
                continue
            F, N = body_blocks(prog, *_body_motion(chain, mot, b))
            F, N = _contract(prog, F, N, theta, b)
            if not body.X.is_identity:  # wrench of the body about link frame i's origin
                RX, pX = body.X.R, body.X.p
                F, N = RX * F, RX * N + omega(pX) * (RX * F)
            if theta is None:
                f[:, body_slice(b)] = F
                nn[:, body_slice(b)] = N
            else:
                f, nn = f + F, nn + N
        z, o = geo.axis_own[i], -geo.arm_own[i]
        if chain.joints[i].kind == "revolute":
            row = z.T * nn + cross(o, z).T * f  # (2.106), moment about the joint axis
        else:
            row = z.T * f
        rows[i] = row.applyfunc(prog.let)
    return sp.Matrix.vstack(*rows)


def joint_columns(
    n: int,
    qd: Sequence[sp.Expr],
    qdd: Sequence[sp.Expr],
    friction: bool = True,
    offsets: Sequence[int] = (),
) -> sp.Matrix:
    """Columns of the joint parameters [Ia_j, Fv_j, Fc_j] per joint, then the Coulomb offsets
    Fo_j of the joints `offsets` (their column is [qd_j != 0] = sign(qd_j)^2, exactly 0 or 1:
    the offset acts while the joint moves), shape (n, 3n + len(offsets))."""
    Yj = sp.zeros(n, 3 * n + len(offsets))
    for j in range(n):
        Yj[j, 3 * j] = qdd[j]
        if friction:
            Yj[j, 3 * j + 1] = qd[j]
            Yj[j, 3 * j + 2] = sp.sign(qd[j])
    if friction:
        for k, j in enumerate(offsets):
            Yj[j, 3 * n + k] = sp.sign(qd[j]) ** 2
    return Yj


def body_regressor(
    prog: Program,
    chain: Chain,
    geo: Geometry,
    qd: Sequence[sp.Expr],
    qdd: Sequence[sp.Expr],
    gravity: bool,
    method: str = "closed",
    theta=None,
    qd2: Sequence[sp.Expr] | None = None,
) -> sp.Matrix:
    """Body columns of Y(q, qd, qdd) by `method` in {'closed', 'recursive'}.

    With `theta` (parameter symbols), the body part of Y theta instead, shape (n, 1).
    With `qd2`, the bilinear pass: columns of H qdd + C(q, qd) qd2 + g (Christoffel C).
    """
    q2 = None if qd2 is None else list(qd2)
    mot = motion(prog, chain, geo, list(qd), list(qdd), gravity=gravity, qd2=q2)
    if method == "closed":
        return closed_form(prog, chain, geo, mot, theta)
    if method == "recursive":
        return recursive_form(prog, chain, geo, mot, theta)
    raise ValueError(f"method: expected 'closed' or 'recursive', got {method!r}")


def _ad(S: tuple[sp.Matrix, sp.Matrix], U: tuple[sp.Matrix, sp.Matrix]):
    """Lie bracket of twists [v; w] (about one origin): ad_S U = [w_S x v_U + v_S x w_U;
    w_S x w_U]."""
    (vs, ws), (vu, wu) = S, U
    return cross(ws, vu) + cross(vs, wu), cross(ws, wu)


def momentum_partials(
    prog: Program, chain: Chain, geo: Geometry, qd: Sequence[sp.Expr]
) -> sp.Matrix:
    """Body columns of dK/dq (= C(q, qd)^T qd, Christoffel C), shape (n, 16 * bodies).

    Body i's kinetic energy K_i = 1/2 V^T M_i V, with V = [v; w] its twist in its own frame
    (origin velocity, angular velocity: (2.45)-(2.46)) and M_i constant there, so
    dK_i/dq_k = (M_i V) . dV/dq_k, and the momentum wrench M_i V = [F; N] theta^(i) is the
    body blocks at (w = 0, wdot = w_i, vdot = v_i): the W pass of (2.51). In body i's frame
    the joints k' >= k do not move with q_k and those before k turn (slide) about joint k's
    twist S_k = [o_k x z_k; z_k] ([z_k; 0] for a prismatic joint) by -dq_k, so
    dV/dq_k = -ad_{S_k} U_k with U_k = sum_{j<k} S_j qd_j the twist of link k-1 (cross
    products only, no `diff`; the closed forms of MEASURED.md's Jacobian derivatives).
    """
    n = chain.n
    zero = sp.zeros(3, 1)
    mot = motion(prog, chain, geo, [sp.Integer(0)] * n, list(qd), gravity=False)
    cols = []
    for b in range(len(chain.bodies)):
        _, wi, vi, _ = _body_motion(chain, mot, b)
        F, N = body_blocks(prog, zero, wi, vi)  # momentum: linear, angular about the origin
        axes, origins = _body_axes(chain, geo, b)
        block = sp.zeros(n, 16)
        Uv, Uw = zero, zero
        for k, (z, o) in enumerate(zip(axes, origins)):
            S = (cross(o, z), z) if chain.joints[k].kind == "revolute" else (z, zero)
            dv, dw = _ad(S, (Uv, Uw))
            block[k, :] = (-(dv.T * F) - dw.T * N).applyfunc(prog.let)
            Uv = prog.letv(Uv + S[0] * qd[k])
            Uw = prog.letv(Uw + S[1] * qd[k])
        cols.append(block)
    return sp.Matrix.hstack(*cols)
