"""The neutral serial chain that every robot description becomes (numpy only).

A joint is ``T_{i-1,i}(q_i) = A_i Joint(q_i) B_i``: a fixed placement ``A_i`` from link frame
i-1 to the *joint frame* (at q_i = 0), the joint's motion about (``Rz(q_i)``, revolute) or along
(``Tz(q_i)``, prismatic) the joint frame's z axis, and a fixed placement ``B_i`` from the joint
frame to link frame i, where link i's COM and inertia are given. A placement is a product of
elementary steps (rotations about, translations along x, y, z) that keep the numbers as written,
so the symbolic side can make them exact (90 deg -> pi/2, cos = 0) and the numeric side uses
floats: both evaluate the same chain.

The DH conventions, written once here (theta_i, d_i are the table's offsets; the joint variable
adds to theta_i or d_i, and Tz(q) Rz(theta) = Rz(theta) Tz(q), so one table serves both joint
types)::

    modified DH (Craig): A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i),   B_i = I
    standard DH:         A_i = I,   B_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)

A URDF joint (``convention: urdf``) is ``A_i = Txyz(origin) Rrpy(origin) R_a``, ``B_i = R_a^T``,
where ``R_a`` takes z onto the joint axis (one exact quarter or half turn for a coordinate axis,
``Rz(phi) Ry(beta)`` otherwise), so link frame i is the URDF child link frame; nothing
downstream depends on DH. Bodies: links 1..n (body i fixed to
link frame i), then the payload (body n+1 of (2.31)) fixed to link frame n. The tool frame
(chapter 3's contact point, the task-space frame) is a fixed placement in link frame n.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .placement import Placement, Step, rot, trans

if TYPE_CHECKING:  # pragma: no cover
    from .spec import RobotSpec

__all__ = [
    "Step",
    "Placement",
    "Joint",
    "Body",
    "Chain",
    "chain_from_spec",
    "joint_motion",
    "rot",
    "trans",
]


def joint_motion(kind: str, q: float) -> np.ndarray:
    """4x4 joint motion: ``Rz(q)`` (revolute, rad) or ``Tz(q)`` (prismatic, m)."""
    if kind == "revolute":
        return rot("z", q)
    if kind == "prismatic":
        return trans(z=q)
    raise ValueError(f"kind: expected 'revolute' or 'prismatic', got {kind!r}")


@dataclass(frozen=True)
class Joint:
    """Joint i: ``T_{i-1,i}(q) = A Joint(q) B`` (see the module docstring)."""

    kind: str
    A: Placement
    B: Placement

    @property
    def revolute(self) -> bool:
        return self.kind == "revolute"

    def transform(self, q: float) -> np.ndarray:
        """(4, 4) ``T_{i-1,i}(q)``: link frame i in link frame i-1."""
        return self.A.matrix @ joint_motion(self.kind, q) @ self.B.matrix


@dataclass(frozen=True)
class Body:
    """A rigid body fixed to link frame `link` (0-based) with placement `X` in that frame:
    mass (kg), com (m) and inertia [ixx, iyy, izz, ixy, ixz, iyz] (tensor entries about the
    COM, kg m^2) in the body frame."""

    link: int
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]
    X: Placement = field(default_factory=Placement)


@dataclass(frozen=True)
class Chain:
    """A serial chain: joints base to tip, bodies, gravity (3,) m/s^2 in the world frame, the
    tool frame's placement in link frame n and the base frame's in the world frame."""

    name: str
    joints: tuple[Joint, ...]
    bodies: tuple[Body, ...]
    gravity: tuple[float, float, float]
    tool: Placement = field(default_factory=Placement)
    base: Placement = field(default_factory=Placement)

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def base_gravity(self) -> np.ndarray:
        """(3,) gravity in the base frame, ``R_base^T g`` (m/s^2)."""
        return self.base.matrix[:3, :3].T @ np.asarray(self.gravity, dtype=float)

    def link_frames(self, q) -> list[np.ndarray]:
        """World poses ``T_base T_{0,i}`` (4, 4) of link frames 1..n at `q` (n,) rad / m."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,):
            raise ValueError(f"q: expected shape ({self.n},), got {q.shape}")
        T = self.base.matrix.copy()
        out = []
        for jt, qi in zip(self.joints, q, strict=True):
            T = T @ jt.transform(float(qi))
            out.append(T)
        return out

    def tool_pose(self, q) -> np.ndarray:
        """(4, 4) world pose of the tool frame at `q`."""
        return self.link_frames(q)[-1] @ self.tool.matrix


def _dh_joint(convention: str, kind: str, alpha: float, a: float, d: float, theta: float, unit):
    rx, tx, rz, tz = Step("rx", alpha, unit), Step("tx", a), Step("rz", theta, unit), Step("tz", d)
    if convention == "modified":
        return Joint(
            kind, Placement(tuple(s for s in (rx, tx, rz, tz) if s.value != 0)), Placement()
        )
    if convention == "standard":
        return Joint(
            kind, Placement(), Placement(tuple(s for s in (rz, tz, tx, rx) if s.value != 0))
        )
    raise ValueError(f"convention: unknown convention {convention!r}")


#: z onto a coordinate axis by one exact step (deg), and back
_AXIS_STEPS = {
    (0.0, 0.0, 1.0): (),
    (0.0, 0.0, -1.0): (("rx", 180.0),),
    (1.0, 0.0, 0.0): (("ry", 90.0),),
    (-1.0, 0.0, 0.0): (("ry", -90.0),),
    (0.0, 1.0, 0.0): (("rx", -90.0),),
    (0.0, -1.0, 0.0): (("rx", 90.0),),
}


def _axis_alignment(axis: tuple[float, float, float]) -> tuple[Placement, Placement]:
    """(R_a, R_a^T): R_a maps z onto the unit vector `axis`."""
    key = tuple(float(v) + 0.0 for v in axis)  # + 0.0: -0.0 -> 0.0
    if key in _AXIS_STEPS:
        steps = [Step(k, v, "deg") for k, v in _AXIS_STEPS[key]]  # type: ignore[index]
    else:
        # not acos(z): near a coordinate axis z rounds to 1 and a 1e-8 rad tilt is lost
        beta = math.atan2(math.hypot(key[0], key[1]), key[2])
        phi = math.atan2(key[1], key[0])
        steps = [Step(k, v, "rad") for k, v in (("rz", phi), ("ry", beta)) if v != 0]
    inverse = [Step(st.kind, -st.value, st.unit) for st in reversed(steps)]
    return Placement(tuple(steps)), Placement(tuple(inverse))


def _urdf_joint(kind: str, origin: Placement, axis: tuple[float, float, float]) -> Joint:
    align, back = _axis_alignment(axis)
    return Joint(kind, Placement(origin.steps + align.steps), back)


def chain_from_spec(spec: RobotSpec) -> Chain:
    """The chain of a spec: joints by the DH table or the URDF origins above, bodies, gravity
    (world frame), tool frame, base frame."""
    if spec.convention == "urdf":
        joints = tuple(
            _urdf_joint(lk.joint, lk.origin or Placement(), lk.axis or (0.0, 0.0, 1.0))
            for lk in spec.links
        )
    else:
        joints = tuple(
            _dh_joint(spec.convention, lk.joint, lk.alpha, lk.a, lk.d, lk.theta, spec.angle_unit)
            for lk in spec.links
        )
    bodies = [Body(i, lk.mass, lk.com, lk.inertia) for i, lk in enumerate(spec.links)]
    if spec.payload is not None:
        p = spec.payload
        bodies.append(Body(spec.n - 1, p.mass, p.com, p.inertia))
    return Chain(spec.name, joints, tuple(bodies), spec.gravity, spec.tool, spec.base)
