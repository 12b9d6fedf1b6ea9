"""Kinematics in exact SymPy: the neutral chain's placements, joint motions, velocities.

The chain comes from :mod:`regdyn.model.chain` (the one place a DH table or a URDF becomes
joints): each joint is ``T_{i-1,i} = A_i * Joint_z(q_i) * B_i`` with fixed placements ``A_i``,
``B_i`` and a rotation about (or translation along) the z axis of the joint frame. Here every
placement's elementary steps become exact SymPy numbers (:func:`~.symbols.exact`,
:func:`~.symbols.exact_angle`: 90 deg is pi/2, so its cosine folds to 0); nothing below depends
on DH.

Bodies (links 1..n, then the payload, link n+1 of (2.31)) are fixed to a link frame with a
placement `X` (identity for spec bodies); their parameters are expressed in the body frame.

All vectors of link i are expressed in link frame {i}, as in the Newton-Euler recursion of
section 2.2.1. Everything goes through a :class:`~regdyn.derive.program.Program`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from regdyn.model import chain as neutral
from regdyn.model.placement import ROTATIONS, Placement

from .program import Program
from .symbols import exact, exact_angle

__all__ = ["Frame", "Joint", "Body", "Chain", "exact_chain", "Motion", "Geometry"]

EZ = sp.Matrix([0, 0, 1])


def rot(axis: str, a: sp.Expr) -> sp.Matrix:
    """3x3 rotation about `axis` in {'x', 'y', 'z'} by `a`."""
    c, s = sp.cos(a), sp.sin(a)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    R = sp.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def cross(a: sp.Matrix, b: sp.Matrix) -> sp.Matrix:
    return sp.Matrix(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


@dataclass(frozen=True)
class Frame:
    """A rigid placement: rotation R (3x3) and origin p (3,), of a child frame in its parent."""

    R: sp.Matrix = field(default_factory=lambda: sp.eye(3))
    p: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 1))

    def __mul__(self, other: Frame) -> Frame:
        return Frame(self.R * other.R, self.p + self.R * other.p)

    @property
    def is_identity(self) -> bool:
        return self.R == sp.eye(3) and self.p == sp.zeros(3, 1)

    @staticmethod
    def exact(placement: Placement) -> Frame:
        """A neutral placement with exact numbers: the product of its steps."""
        F = Frame()
        for st in placement.steps:
            axis = st.kind[1]
            if st.kind in ROTATIONS:
                F = F * Frame(R=rot(axis, exact_angle(st.value, st.unit)))
            else:
                p = sp.zeros(3, 1)
                p["xyz".index(axis)] = exact(st.value)
                F = F * Frame(p=p)
        return F


@dataclass(frozen=True)
class Joint:
    """Joint i: `kind` in {revolute, prismatic}; placements A (before) and B (after)."""

    kind: str
    A: Frame
    B: Frame


@dataclass(frozen=True)
class Body:
    """A rigid body fixed to link frame `link` (0-based) with placement X in that frame."""

    link: int
    X: Frame = field(default_factory=Frame)


@dataclass(frozen=True)
class Chain:
    """Serial chain: joints, bodies, gravity (3,) in the BASE frame (what the recursion uses),
    tool frame in link n, base frame in the world (fk and J are composed with it)."""

    joints: tuple[Joint, ...]
    bodies: tuple[Body, ...]
    gravity: sp.Matrix
    tool: Frame = field(default_factory=Frame)
    base: Frame = field(default_factory=Frame)

    @property
    def n(self) -> int:
        return len(self.joints)


def exact_chain(chain: neutral.Chain) -> Chain:
    """The neutral chain with exact SymPy numbers for its geometry.

    The neutral chain's gravity is in the world frame; here it is rotated into the base frame
    exactly (``R_base^T g``: a wall mount's quarter turn leaves exact zeros, not 6e-17), so
    every dynamics function picks the base up through gravity alone.
    """
    joints = tuple(Joint(j.kind, Frame.exact(j.A), Frame.exact(j.B)) for j in chain.joints)
    bodies = tuple(Body(b.link, Frame.exact(b.X)) for b in chain.bodies)
    g = sp.Matrix([exact(v) for v in chain.gravity])
    base = Frame.exact(chain.base)
    if not base.is_identity:
        g = base.R.T * g
    return Chain(joints, bodies, g, Frame.exact(chain.tool), base)


@dataclass
class Geometry:
    """Configuration-dependent quantities (functions of q only), shared by all passes.

    Attributes:
        R: R[i] rotation of link frame i in link frame i-1 (i = 0: in the base).
        p: p[i] origin of link frame i in link frame i-1.
        axis: axis[i][j] (j <= i) unit axis of joint j in link frame i.
        origin: origin[i][j] a point of the axis of joint j, in link frame i.
        axis_own: axis of joint i in link frame i; arm_own: joint-i point to link-i origin.
    """

    R: list[sp.Matrix]
    p: list[sp.Matrix]
    axis: list[list[sp.Matrix]]
    origin: list[list[sp.Matrix]]
    axis_own: list[sp.Matrix]
    arm_own: list[sp.Matrix]


def geometry(prog: Program, chain: Chain, q: list[sp.Symbol]) -> Geometry:
    """Link-to-link transforms and joint axes in every later link frame."""
    R, p, axis_own, arm_own = [], [], [], []
    for i, jt in enumerate(chain.joints):
        if jt.kind == "revolute":
            M = Frame(R=rot("z", q[i]))
        else:
            M = Frame(p=sp.Matrix([0, 0, q[i]]))
        T = jt.A * M * jt.B
        R.append(prog.letv(T.R).reshape(3, 3))
        p.append(prog.letv(T.p))
        # joint axis and the link origin relative to the joint origin, in link frame i
        axis_own.append(jt.B.R.T * EZ)
        arm_own.append(jt.B.R.T * jt.B.p)
    axis: list[list[sp.Matrix]] = []
    origin: list[list[sp.Matrix]] = []
    for i in range(chain.n):
        row_a, row_o = [], []
        for j in range(i):
            # transfer vectors/points of frame i-1 into frame i
            row_a.append(prog.letv(R[i].T * axis[i - 1][j]))
            row_o.append(prog.letv(R[i].T * (origin[i - 1][j] - p[i])))
        row_a.append(axis_own[i])
        row_o.append(-arm_own[i])
        axis.append(row_a)
        origin.append(row_o)
    return Geometry(R, p, axis, origin, axis_own, arm_own)


@dataclass
class Motion:
    """Angular velocity w, angular acceleration wd and linear acceleration vd of the origin
    of every link frame, in that frame (gravity included as a base acceleration -g when
    requested), each a list of (3, 1) matrices. For a bilinear pass (see :func:`motion`)
    w2 holds the second velocity's angular velocities (w2 is w otherwise)."""

    w: list[sp.Matrix]
    wd: list[sp.Matrix]
    vd: list[sp.Matrix]
    w2: list[sp.Matrix]


def _sym(a, b, a2, b2, f):
    """Symmetrized product (f(a, b2) + f(a2, b)) / 2; f(a, b) itself when a2 is a, b2 is b."""
    if a2 is a and b2 is b:
        return f(a, b)
    return (f(a, b2) + f(a2, b)) / 2


def motion(
    prog: Program,
    chain: Chain,
    geo: Geometry,
    qd: list[sp.Expr],
    qdd: list[sp.Expr],
    gravity: bool = True,
    qd2: list[sp.Expr] | None = None,
) -> Motion:
    """Outward recursion (2.3)-(2.5), (2.3a)-(2.5a) for general placements.

    Passing through joint i: frame i-1's motion transferred rigidly to the origin of link
    frame i, plus the joint's relative motion, which for a revolute joint whose axis misses
    the link origin (standard DH) adds the relative and Coriolis accelerations of that point.

    The accelerations are linear in qdd and gravity and quadratic in qd. With `qd2`, every
    product of two velocity terms is replaced by its symmetrized bilinear form in (qd, qd2),
    so that the inverse dynamics of this pass is H qdd + C(q, qd) qd2 + g with the
    Christoffel C (the polarization of the quadratic velocity terms); qd2 = qd is the plain
    pass.
    """
    zero = sp.zeros(3, 1)
    w, wd = zero, zero
    w2 = w
    vd = -chain.gravity if gravity else zero
    out = Motion([], [], [], [])
    bilinear = qd2 is not None
    for i, jt in enumerate(chain.joints):
        Rt, pi = geo.R[i].T, geo.p[i]
        z, r = geo.axis_own[i], geo.arm_own[i]
        # rigid transfer of frame i-1's motion to the origin of frame i
        w_rig = Rt * w
        w2_rig = Rt * w2 if bilinear else w_rig
        wd_rig = Rt * wd
        if bilinear:
            ww = (cross(w, cross(w2, pi)) + cross(w2, cross(w, pi))) / 2
        else:
            ww = cross(w, cross(w, pi))
        vd_new = Rt * (vd + cross(wd, pi) + ww)
        u = qd[i] * z  # the joint's own rate (and the second velocity's, u2)
        u2 = qd2[i] * z if qd2 is not None else u
        if jt.kind == "revolute":
            w_new = w_rig + u
            w2_new = w2_rig + u2 if bilinear else w_new
            wd_new = wd_rig + _sym(w_rig, u, w2_rig, u2, cross) + qdd[i] * z
            # relative acceleration of the link origin, at r from the axis (zero on it):
            # qdd z x r + u x (u x r) + 2 w x (u x r)
            if r != zero:
                ur = cross(u, r)
                ur2 = cross(u2, r) if bilinear else ur
                uur = _sym(u, ur, u2, ur2, cross)
                wur = _sym(w_rig, ur, w2_rig, ur2, cross)
                vd_new = vd_new + cross(qdd[i] * z, r) + uur + 2 * wur
        else:
            w_new, wd_new = w_rig, wd_rig
            w2_new = w2_rig
            vd_new = vd_new + 2 * _sym(w_rig, u, w2_rig, u2, cross) + qdd[i] * z
        w, wd, vd = prog.letv(w_new), prog.letv(wd_new), prog.letv(vd_new)
        w2 = prog.letv(w2_new) if bilinear else w
        out.w.append(w)
        out.w2.append(w2)
        out.wd.append(wd)
        out.vd.append(vd)
    return out
