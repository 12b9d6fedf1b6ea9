"""Every derived quantity of a robot as a straight-line :class:`Program`.

What is emitted, with shapes, units and equations, is the table
:data:`regdyn.model.functions.FUNCTIONS`; this module holds the derivations behind it:
:data:`PROGRAMS` (SymPy programs; each table function with method ``closed`` / ``recursive``
is the output of the program of its name, the ``kinematics`` functions are outputs of the one
program ``kin``) and, in :mod:`.compose`, the functions composed from other functions'
expressions. Inputs are joint-space vectors (`q`, `qd`, `qdd`, `qd_r`, `qdd_r`, shape (n,)) and,
for the model functions, the parameter vector `theta` in the thesis layout (2.97).

The Christoffel-form C is unique, and C(q, u) w is a symmetric bilinear form in (u, w): the
polarization of c(v) = C(q, v) v, the velocity terms of the inverse dynamics. Y_sl and C are
built by a bilinear pass of the recursion (every product of two velocity terms symmetrized in
(qd, qd_r)), which is that polarization term by term: C(q, qd) qd_r with no second pass.
Friction F(qd) = Fv qd + Fc sign(qd) enters Y_sl at the measured qd: the plant feels friction at
qd, so tau = Y_sl theta_hat - K s leaves H s_dot + (C + K) s = Y_sl theta_tilde exactly and
(1.39) V_dot = -s^T K s holds. At qd_r it would leave F(qd) - F(qd_r) in the error dynamics
(for Coulomb a jump of up to 2 Fc that no gain absorbs). It also gives
Y_sl(q, qd, qd, qdd) = Y(q, qd, qdd).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

from regdyn.model import functions as table
from regdyn.model.chain import chain_from_spec
from regdyn.model.parameters import joint_index, layout
from regdyn.model.spec import RobotSpec

from .kinematics import Chain, Frame, cross, exact_chain, geometry, motion
from .program import Program
from .regressor import body_regressor, joint_columns, momentum_partials
from .symbols import joint_symbols, theta_symbols

__all__ = ["Model", "model_from_spec", "PROGRAMS", "EMIT_METHOD", "program_key"]


@dataclass
class Model:
    """What the derivations need: the chain and the parameter names (thesis layout)."""

    name: str
    chain: Chain
    theta_names: tuple[str, ...]
    #: joints (0-based) with a Coulomb offset parameter Fo_j (asymmetric Coulomb friction)
    offsets: tuple[int, ...] = ()

    @property
    def n(self) -> int:
        return self.chain.n

    @property
    def bodies(self) -> int:
        return len(self.chain.bodies)


def model_from_spec(spec: RobotSpec) -> Model:
    lay = layout(spec, 16)
    return Model(spec.name, exact_chain(chain_from_spec(spec)), lay.names, lay.offsets)


def _new(model: Model, *names: str, theta: bool = False) -> tuple[Program, dict]:
    prog = Program()
    syms = {nm: joint_symbols(nm, model.n) for nm in names}
    prog.inputs.update(syms)
    if theta:
        syms["theta"] = theta_symbols(model.theta_names)
        prog.inputs["theta"] = syms["theta"]
    return prog, syms


def _zeros(n: int) -> list[sp.Expr]:
    return [sp.Integer(0)] * n


def derive_Y(model: Model, method: str = "closed") -> Program:
    """(2.21): Y(q, qd, qdd), shape (n, 16 bodies + 3n (+ n Coulomb offsets))."""
    prog, s = _new(model, "q", "qd", "qdd")
    geo = geometry(prog, model.chain, s["q"])
    Yb = body_regressor(prog, model.chain, geo, s["qd"], s["qdd"], True, method)
    prog.outputs["Y"] = Yb.row_join(
        joint_columns(model.n, s["qd"], s["qdd"], offsets=model.offsets)
    )
    return prog


def derive_Y_sl(model: Model, method: str = "closed") -> Program:
    """(1.33), (2.109): Y_sl(q, qd, qd_r, qdd_r) theta = H qdd_r + C(q, qd) qd_r + g + F(qd).

    One bilinear pass (qdd = qdd_r, velocities qd and qd_r, gravity on).
    """
    prog, s = _new(model, "q", "qd", "qd_r", "qdd_r")
    geo = geometry(prog, model.chain, s["q"])
    n = model.n
    Yb = body_regressor(prog, model.chain, geo, s["qd"], s["qdd_r"], True, method, qd2=s["qd_r"])
    prog.outputs["Y_sl"] = Yb.row_join(joint_columns(n, s["qd"], s["qdd_r"], offsets=model.offsets))
    return prog


def derive_W(model: Model, method: str = "closed") -> Program:
    """(2.51): W(q, qd) theta = H(q) qd, the momentum dK/dqd (armature included)."""
    prog, s = _new(model, "q", "qd")
    geo = geometry(prog, model.chain, s["q"])
    n = model.n
    Yb = body_regressor(prog, model.chain, geo, _zeros(n), s["qd"], False, method)
    prog.outputs["W"] = Yb.row_join(
        joint_columns(n, _zeros(n), s["qd"], friction=False, offsets=model.offsets)
    )
    return prog


def derive_Y_beta(model: Model, method: str = "closed") -> Program:
    """Y_beta(q, qd) theta = g - C(q, qd)^T qd + F(qd): the regressor (2.68) without W_dot.

    (2.43) with p = dK/dqd = H qd = W theta (2.51): tau = d/dt(W theta) - dK/dq + du/dq + F.
    For the Christoffel C, (C^T qd)_k = 1/2 qd^T (dH/dq_k) qd = dK/dq_k, so p_dot =
    H qdd + (C + C^T) qd gives the same: tau = d/dt(W theta) + Y_beta theta, and Y_beta is
    (2.68)-(2.69)'s [Y_hat_1 Y_2] (gravity (2.64)-(2.67), the velocity products (2.54)-(2.63))
    plus the friction columns at qd. No joint acceleration enters it.

    ``closed``: dK/dq body by body without `diff` (:func:`.regressor.momentum_partials`).
    ``recursive``: the polarization (C^T qd)_k = qd^T C(q, qd) e_k, one bilinear recursive pass
    per joint (the C columns of :func:`derive_C`, uncontracted): an independent derivation.
    """
    prog, s = _new(model, "q", "qd")
    geo = geometry(prog, model.chain, s["q"])
    n, qd = model.n, s["qd"]
    G = body_regressor(prog, model.chain, geo, _zeros(n), _zeros(n), True, method)
    if method == "closed":
        CTqd = momentum_partials(prog, model.chain, geo, qd)
    else:
        rows = []
        for k in range(n):
            ek = [sp.Integer(int(i == k)) for i in range(n)]
            Ck = body_regressor(prog, model.chain, geo, qd, _zeros(n), False, method, qd2=ek)
            rows.append((sp.Matrix([qd]) * Ck).applyfunc(prog.let))
        CTqd = sp.Matrix.vstack(*rows)
    body = (G - CTqd).applyfunc(prog.let)
    prog.outputs["Y_beta"] = body.row_join(joint_columns(n, qd, _zeros(n), offsets=model.offsets))
    return prog


def derive_H(model: Model, method: str = "closed") -> Program:
    """(2.14): H(q, theta), column k = body regressor at (qd = 0, qdd = e_k) times theta."""
    prog, s = _new(model, "q", theta=True)
    geo = geometry(prog, model.chain, s["q"])
    n, th = model.n, s["theta"]
    cols = []
    for k in range(n):
        ek = [sp.Integer(int(i == k)) for i in range(n)]
        col = body_regressor(prog, model.chain, geo, _zeros(n), ek, False, method, th)
        col[k] = col[k] + th[joint_index(model.bodies, k, "Ia")]  # armature
        cols.append(col)
    prog.outputs["H"] = sp.Matrix.hstack(*cols)
    return prog


def derive_C(model: Model, method: str = "closed") -> Program:
    """Christoffel-form C(q, qd, theta): column j = C(q, qd) e_j, a bilinear pass each."""
    prog, s = _new(model, "q", "qd", theta=True)
    geo = geometry(prog, model.chain, s["q"])
    n, qd, th = model.n, s["qd"], s["theta"]
    cols = []
    for j in range(n):
        ej = [sp.Integer(int(i == j)) for i in range(n)]
        z = _zeros(n)
        cols.append(body_regressor(prog, model.chain, geo, qd, z, False, method, th, qd2=ej))
    prog.outputs["C"] = sp.Matrix.hstack(*cols)
    return prog


def derive_g(model: Model, method: str = "closed") -> Program:
    """(2.20): gravity torque g(q, theta)."""
    prog, s = _new(model, "q", theta=True)
    geo = geometry(prog, model.chain, s["q"])
    n = model.n
    th = s["theta"]
    prog.outputs["g"] = body_regressor(
        prog, model.chain, geo, _zeros(n), _zeros(n), True, method, th
    )
    return prog


def derive_tau(model: Model, method: str = "closed") -> Program:
    """Inverse dynamics tau(q, qd, qdd, theta) = Y theta, joint terms included."""
    prog, s = _new(model, "q", "qd", "qdd", theta=True)
    geo = geometry(prog, model.chain, s["q"])
    n, th = model.n, s["theta"]
    body = body_regressor(prog, model.chain, geo, s["qd"], s["qdd"], True, method, th)
    joint = joint_columns(n, s["qd"], s["qdd"], offsets=model.offsets) * sp.Matrix(
        th[joint_index(model.bodies, 0, "Ia") :]
    )
    prog.outputs["tau"] = (body + joint).applyfunc(prog.let)
    return prog


def _tip(prog: Program, model: Model, geo) -> Frame:
    """Pose of the last link frame in the base frame."""
    T = Frame()
    for R, p in zip(geo.R, geo.p):
        T = Frame(prog.letv(T.R * R).reshape(3, 3), prog.letv(T.p + T.R * p))
    return T


def derive_kinematics(model: Model) -> Program:
    """The tool frame's fk(q) (4, 4), J(q) (6, n), Jdot(q, qd) (6, n), Jdot_qd(q, qd) (6,).

    fk is the tool pose in the world frame (the spec's base composed in; the base frame
    without one). J maps qd to [v; w]: the velocity of the tool frame's origin and the angular
    velocity, both in world axes (Pinocchio's LOCAL_WORLD_ALIGNED). Jdot qd is the classical
    acceleration of the origin and the angular acceleration at qdd = 0, same axes, so that the
    task-space acceleration of (3.2) is xdd = J qdd + Jdot qd.

    Jdot column by column, without `diff`: in link frame n's axes (derivatives taken in the
    base), with z_k, o_k joint k's axis and axis point, p_t the tool origin, w_k the angular
    velocity of link k and v(x) the velocity of point x on the link before joint k,
    revolute column [z_k x (p_t - o_k); z_k] has the rate
    [(w_{k-1} x z_k) x (p_t - o_k) + z_k x (v(p_t) - v(o_k)); w_{k-1} x z_k], prismatic [z_k; 0]
    has [w_{k-1} x z_k; 0], with w_{k-1} = sum_{m<k, revolute} z_m qd_m and
    v(x) = sum_m J_m(x) qd_m over the joints before x's link.
    """
    prog, s = _new(model, "q", "qd")
    chain, n, qd = model.chain, model.n, s["qd"]
    geo = geometry(prog, chain, s["q"])
    Tn = _tip(prog, model, geo)
    if not chain.base.is_identity:  # world frame: the base composed in (constant, so the
        # derivatives below only rotate with it); skipped without one (byte-identical output)
        B = chain.base
        Tn = Frame(prog.letv(B.R * Tn.R).reshape(3, 3), prog.letv(B.p + B.R * Tn.p))
    T = Tn * chain.tool if not chain.tool.is_identity else Tn
    fk = T.R.applyfunc(prog.let).row_join(T.p.applyfunc(prog.let))
    fk = fk.col_join(sp.Matrix([[0, 0, 0, 1]]))
    Rn = Tn.R  # link frame n in the world: rotates J's columns into world axes
    pt = chain.tool.p  # tool origin in link frame n
    z = [geo.axis[n - 1][j] for j in range(n)]
    o = [geo.origin[n - 1][j] for j in range(n)]
    rev = [chain.joints[j].kind == "revolute" for j in range(n)]

    def jv(k: int, x: sp.Matrix) -> sp.Matrix:  # linear velocity of point x per unit qd_k
        return cross(z[k], x - o[k]) if rev[k] else z[k]

    cols, dcols = [], []
    v_t = prog.letv(sum((jv(k, pt) * qd[k] for k in range(n)), sp.zeros(3, 1)))
    w = sp.zeros(3, 1)  # angular velocity of the link before joint k
    for k in range(n):
        zd = prog.letv(cross(w, z[k]))
        if rev[k]:
            v_o = prog.letv(sum((jv(m, o[k]) * qd[m] for m in range(k)), sp.zeros(3, 1)))
            col = cross(z[k], pt - o[k]).col_join(z[k])
            dcol = (cross(zd, pt - o[k]) + cross(z[k], v_t - v_o)).col_join(zd)
            w = prog.letv(w + z[k] * qd[k])
        else:
            col = z[k].col_join(sp.zeros(3, 1))
            dcol = zd.col_join(sp.zeros(3, 1))
        cols.append((Rn * col[:3, 0]).col_join(Rn * col[3:, 0]))
        dcols.append((Rn * dcol[:3, 0]).col_join(Rn * dcol[3:, 0]))
    J = sp.Matrix.hstack(*cols).applyfunc(prog.let)
    Jdot = sp.Matrix.hstack(*dcols).applyfunc(prog.let)
    mot = motion(prog, chain, geo, qd, _zeros(n), gravity=False)
    w_n, wd_n = mot.w[-1], mot.wd[-1]
    a_t = mot.vd[-1] + cross(wd_n, pt) + cross(w_n, cross(w_n, pt))  # rigid point of link n
    jdqd = (Rn * a_t).col_join(Rn * wd_n).applyfunc(prog.let)
    prog.outputs.update({"fk": fk, "J": J, "Jdot": Jdot, "Jdot_qd": jdqd})
    return prog


#: program name -> builder(model, method) (the kinematics ignore the method)
PROGRAMS: dict[str, Callable[..., Program]] = {
    "Y": derive_Y,
    "Y_sl": derive_Y_sl,
    "W": derive_W,
    "Y_beta": derive_Y_beta,
    "H": derive_H,
    "C": derive_C,
    "g": derive_g,
    "tau": derive_tau,
    "kin": lambda model, method="closed": derive_kinematics(model),
}


def program_key(f: table.Function) -> str | None:
    """The program whose output `f` is (None for a composed function)."""
    if f.method == "composed":
        return None
    return "kin" if f.method == "kinematics" else f.name


#: Emitted derivation per program: the cheaper one after CSE (see `make bench`), as the table
#: says. The regressors are cheaper in closed form (no regressor blocks are rotated link to
#: link); the parameter-contracted functions are cheaper by the recursion, which then carries
#: 6-vector wrenches (Newton-Euler) instead of 6 x 16 blocks.
EMIT_METHOD: dict[str, str] = {
    **{f.name: f.method for f in table.FUNCTIONS if f.method in ("closed", "recursive")},
    "kin": "closed",
}
