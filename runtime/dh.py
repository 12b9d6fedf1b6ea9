"""DH tables as per-joint placements ``T_{i-1,i}(q_i) = A_i Joint(q_i) B_i`` (numpy only).

Every joint ``i`` is a fixed placement ``A_i``, a motion about the z axis of the *joint frame*
(``Rz(q_i)`` for a revolute joint, ``Tz(q_i)`` for a prismatic one) and a fixed placement ``B_i``
from the joint frame to link frame ``i`` (where the link's COM and inertia are given)::

    modified DH: A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i),   B_i = I
    standard DH: A_i = I,   B_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)

(theta_i, d_i are the offsets of the table; the joint variable adds to theta_i or d_i, and
``Tz(q) Rz(theta) = Rz(theta) Tz(q)`` so one formula serves both joint types.)

The joint frame of joint i is link frame i for the modified convention; for the standard one it is
link frame i-1 rotated by q_i (revolute) or shifted by q_i along z_{i-1} (prismatic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from regdyn.derive.spec import RobotSpec

__all__ = [
    "JointPlacement",
    "rot_x",
    "rot_z",
    "trans",
    "joint_motion",
    "joint_placements",
    "link_transform",
    "link_frames",
]


def rot_x(angle: float) -> np.ndarray:
    """4x4 homogeneous rotation about x by `angle` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[1, 1], T[1, 2], T[2, 1], T[2, 2] = c, -s, s, c
    return T


def rot_z(angle: float) -> np.ndarray:
    """4x4 homogeneous rotation about z by `angle` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[0, 0], T[0, 1], T[1, 0], T[1, 1] = c, -s, s, c
    return T


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """4x4 homogeneous translation (m)."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


@dataclass(frozen=True)
class JointPlacement:
    """One joint: ``T_{i-1,i}(q) = A @ joint_motion(kind, q) @ B``.

    Attributes:
        kind: 'revolute' or 'prismatic'.
        A: (4, 4) fixed placement of the joint frame (at q = 0) in link frame i-1.
        B: (4, 4) fixed placement of link frame i in the joint frame.
    """

    kind: str
    A: np.ndarray
    B: np.ndarray

    @property
    def revolute(self) -> bool:
        return self.kind == "revolute"


def joint_motion(kind: str, q: float) -> np.ndarray:
    """4x4 joint motion: ``Rz(q)`` (revolute, rad) or ``Tz(q)`` (prismatic, m)."""
    if kind == "revolute":
        return rot_z(q)
    if kind == "prismatic":
        return trans(z=q)
    raise ValueError(f"kind: expected 'revolute' or 'prismatic', got {kind!r}")


def joint_placements(spec: RobotSpec) -> list[JointPlacement]:
    """The spec's joints as (A_i, B_i) placements, in the project-wide DH conventions."""
    out = []
    for lk in spec.links:
        alpha, theta = spec.to_rad(lk.alpha), spec.to_rad(lk.theta)
        if spec.convention == "modified":
            A = rot_x(alpha) @ trans(x=lk.a) @ rot_z(theta) @ trans(z=lk.d)
            B = np.eye(4)
        elif spec.convention == "standard":
            A = np.eye(4)
            B = rot_z(theta) @ trans(z=lk.d) @ trans(x=lk.a) @ rot_x(alpha)
        else:
            raise ValueError(f"{spec.source}: convention: unknown convention {spec.convention!r}")
        out.append(JointPlacement(kind=lk.joint, A=A, B=B))
    return out


def link_transform(jp: JointPlacement, q: float) -> np.ndarray:
    """(4, 4) ``T_{i-1,i}(q)``: link frame i in link frame i-1."""
    return jp.A @ joint_motion(jp.kind, q) @ jp.B


def link_frames(spec: RobotSpec, q) -> list[np.ndarray]:
    """World poses ``T_{0,i}`` of link frames 1..n at `q` (n,); the last is the end effector."""
    q = np.asarray(q, dtype=float)
    if q.shape != (spec.n,):
        raise ValueError(f"q: expected shape ({spec.n},), got {q.shape}")
    T = np.eye(4)
    out = []
    for jp, qi in zip(joint_placements(spec), q, strict=True):
        T = T @ link_transform(jp, float(qi))
        out.append(T)
    return out
