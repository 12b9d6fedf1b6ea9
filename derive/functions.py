"""Every derived quantity of a robot as a straight-line :class:`Program`.

Inputs are joint-space vectors (`q`, `qd`, `qdd`, `qd_r`, `qdd_r`, shape (n,)) and, for the
model functions, the parameter vector `theta` in the thesis layout (2.97).

    Y(q, qd, qdd)            (n, r)   Y theta = tau                       (2.21), (2.106)
    Y_sl(q, qd, qd_r, qdd_r) (n, r)   Y_sl theta = H qdd_r + C qd_r + g + F(qd)   (1.33), (2.109)
    W(q, qd)                 (n, r)   W theta = H qd = dK/dqd             (2.51)
    H(q, theta)              (n, n)   mass matrix                          (2.14)
    C(q, qd, theta)          (n, n)   Coriolis, Christoffel form           (2.20), Property 3
    g(q, theta)              (n,)     gravity torque                       (2.20)
    tau(q, qd, qdd, theta)   (n,)     inverse dynamics incl. joint terms   (2.20)
    fk(q)                    (4, 4)   base -> last link frame
    J(q)                     (6, n)   [v; w] of the last link frame's origin, base axes
    Jdot_qd(q, qd)           (6,)     Jdot qd in the same convention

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

from .kinematics import Chain, Frame, chain_from_spec, geometry, motion
from .parameters import layout
from .program import Program
from .regressor import body_regressor, joint_columns
from .spec import RobotSpec
from .symbols import joint_symbols, theta_symbols

__all__ = ["Model", "model_from_spec", "FUNCTIONS", "EMIT_METHOD"]


@dataclass
class Model:
    """What the derivations need: the chain and the parameter names (thesis layout)."""

    name: str
    chain: Chain
    theta_names: tuple[str, ...]

    @property
    def n(self) -> int:
        return self.chain.n

    @property
    def bodies(self) -> int:
        return len(self.chain.bodies)


def model_from_spec(spec: RobotSpec) -> Model:
    return Model(spec.name, chain_from_spec(spec), layout(spec, 16).names)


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
    """(2.21): Y(q, qd, qdd), shape (n, 16 bodies + 3n)."""
    prog, s = _new(model, "q", "qd", "qdd")
    geo = geometry(prog, model.chain, s["q"])
    Yb = body_regressor(prog, model.chain, geo, s["qd"], s["qdd"], True, method)
    prog.outputs["Y"] = Yb.row_join(joint_columns(model.n, s["qd"], s["qdd"]))
    return prog


def derive_Y_sl(model: Model, method: str = "closed") -> Program:
    """(1.33), (2.109): Y_sl(q, qd, qd_r, qdd_r) theta = H qdd_r + C(q, qd) qd_r + g + F(qd).

    One bilinear pass (qdd = qdd_r, velocities qd and qd_r, gravity on).
    """
    prog, s = _new(model, "q", "qd", "qd_r", "qdd_r")
    geo = geometry(prog, model.chain, s["q"])
    n = model.n
    Yb = body_regressor(prog, model.chain, geo, s["qd"], s["qdd_r"], True, method, qd2=s["qd_r"])
    prog.outputs["Y_sl"] = Yb.row_join(joint_columns(n, s["qd"], s["qdd_r"]))
    return prog


def derive_W(model: Model, method: str = "closed") -> Program:
    """(2.51): W(q, qd) theta = H(q) qd, the momentum dK/dqd (armature included)."""
    prog, s = _new(model, "q", "qd")
    geo = geometry(prog, model.chain, s["q"])
    n = model.n
    Yb = body_regressor(prog, model.chain, geo, _zeros(n), s["qd"], False, method)
    prog.outputs["W"] = Yb.row_join(joint_columns(n, _zeros(n), s["qd"], friction=False))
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
        col[k] = col[k] + th[16 * model.bodies + 3 * k]  # armature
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
    joint = joint_columns(n, s["qd"], s["qdd"]) * sp.Matrix(th[16 * model.bodies :])
    prog.outputs["tau"] = (body + joint).applyfunc(prog.let)
    return prog


def _tip(prog: Program, model: Model, geo) -> Frame:
    T = Frame()
    for R, p in zip(geo.R, geo.p):
        T = Frame(prog.letv(T.R * R).reshape(3, 3), prog.letv(T.p + T.R * p))
    return T


def derive_kinematics(model: Model) -> Program:
    """fk(q) (4, 4), J(q) (6, n) and Jdot_qd(q, qd) (6,) of the last link frame.

    J maps qd to [v; w]: the velocity of the frame's origin and the angular velocity, both in
    base axes (Pinocchio's LOCAL_WORLD_ALIGNED). Jdot qd is the classical acceleration of
    the origin and the angular acceleration at qdd = 0, same axes.
    """
    prog, s = _new(model, "q", "qd")
    chain, n = model.chain, model.n
    geo = geometry(prog, chain, s["q"])
    T = _tip(prog, model, geo)
    fk = T.R.row_join(T.p).col_join(sp.Matrix([[0, 0, 0, 1]]))
    cols = []
    for j in range(n):
        z, o = geo.axis[n - 1][j], geo.origin[n - 1][j]
        if chain.joints[j].kind == "revolute":
            v, w = o.cross(z), z
        else:
            v, w = z, sp.zeros(3, 1)
        cols.append((T.R * v).col_join(T.R * w))
    J = sp.Matrix.hstack(*cols).applyfunc(prog.let)
    mot = motion(prog, chain, geo, s["qd"], _zeros(n), gravity=False)
    jdqd = (T.R * mot.vd[-1]).col_join(T.R * mot.wd[-1]).applyfunc(prog.let)
    prog.outputs.update({"fk": fk, "J": J, "Jdot_qd": jdqd})
    return prog


#: function name -> builder(model, method) (kinematics ignore the method)
FUNCTIONS: dict[str, Callable[..., Program]] = {
    "Y": derive_Y,
    "Y_sl": derive_Y_sl,
    "W": derive_W,
    "H": derive_H,
    "C": derive_C,
    "g": derive_g,
    "tau": derive_tau,
    "kin": lambda model, method="closed": derive_kinematics(model),
}

#: Emitted derivation per function: the cheaper one after CSE (see `make bench`). The
#: regressors are cheaper in closed form (no regressor blocks are rotated link to link);
#: the parameter-contracted functions are cheaper by the recursion, which then carries
#: 6-vector wrenches (Newton-Euler) instead of 6 x 16 blocks.
EMIT_METHOD: dict[str, str] = {
    "Y": "closed",
    "Y_sl": "closed",
    "W": "closed",
    "H": "recursive",
    "C": "recursive",
    "g": "recursive",
    "tau": "recursive",
    "kin": "closed",
}
