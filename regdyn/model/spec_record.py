"""The validated spec as frozen data: :class:`RobotSpec` and its :class:`Link`, :class:`Motor`
and :class:`Payload` records (what :func:`regdyn.model.spec.parse_spec` returns), the Coulomb
pair's symmetric and offset parts, and the JSON-ready motor and base records of the manifest."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .placement import Placement
from .spec_fields import _SYMMETRY_TOL

__all__ = ["Link", "Motor", "Payload", "RobotSpec", "motor_records", "base_record"]


def _symmetric(c_plus: float, c_minus: float) -> bool:
    """A pair written as symmetric (to the last digits): it keeps the symmetric layout."""
    return math.isclose(c_plus, -c_minus, rel_tol=_SYMMETRY_TOL, abs_tol=0.0)


def _symmetric_part(c_plus: float, c_minus: float) -> float:
    """``Fc = (c_plus - c_minus) / 2`` (exactly c_plus for a symmetric pair)."""
    return c_plus if _symmetric(c_plus, c_minus) else (c_plus - c_minus) / 2


def _offset_part(c_plus: float, c_minus: float) -> float:
    """``Fo = (c_plus + c_minus) / 2``: 0.0 for a symmetric pair (no offset parameter)."""
    return 0.0 if _symmetric(c_plus, c_minus) else (c_plus + c_minus) / 2


@dataclass(frozen=True)
class Motor:
    """One joint's drive on the motor side, as datasheets and roboticstoolbox-python give it.

    Reflected to the joint exactly as the toolbox's ``rne`` does (its ``Link.friction``):
    armature ``G^2 Jm``, viscous ``G^2 B``, Coulomb ``|G| Tc``, chosen by the sign of the
    *joint* velocity (``|G| Tc_plus`` for qd > 0, ``|G| Tc_minus`` for qd < 0, whatever the sign
    of G: the toolbox's ``Link.friction`` uses ``|G|`` and the joint velocity, so a negative
    gear ratio does not swap the pair). The spec's :class:`Link` holds those joint-side values
    (plus the link's own ``armature`` and ``friction``); this record keeps the motor-side numbers
    as written.

    Attributes:
        gear_ratio: G, motor angle per joint angle (rad/rad; rad/m for a prismatic joint);
            non-zero, negative when the motor turns the other way (Puma560 joints 1 and 3).
        inertia: Jm, rotor inertia about the motor shaft, kg m^2.
        viscous: B, viscous friction at the motor, N m s/rad.
        coulomb: (Tc_plus, Tc_minus), Coulomb friction at the motor for joint velocity qd > 0
            and qd < 0, N m (Tc_plus >= 0 >= Tc_minus; asymmetric when Tc_plus != -Tc_minus).
    """

    gear_ratio: float
    inertia: float = 0.0
    viscous: float = 0.0
    coulomb: tuple[float, float] = (0.0, -0.0)

    @property
    def joint_armature(self) -> float:
        """``G^2 Jm``: the rotor inertia seen at the joint (kg m^2, or kg when prismatic)."""
        return self.gear_ratio**2 * self.inertia

    @property
    def joint_viscous(self) -> float:
        """``G^2 B``: viscous friction at the joint (N m s/rad, or N s/m when prismatic)."""
        return self.gear_ratio**2 * self.viscous

    @property
    def joint_coulomb(self) -> float:
        """``|G| (Tc_plus - Tc_minus) / 2``: the symmetric part of the Coulomb friction at the
        joint, ``Fc`` (N m, or N when prismatic)."""
        return abs(self.gear_ratio) * _symmetric_part(*self.coulomb)

    @property
    def joint_coulomb_offset(self) -> float:
        """``|G| (Tc_plus + Tc_minus) / 2``: the offset of the Coulomb friction at the joint
        while it moves, ``Fo`` (N m, or N when prismatic); 0 when symmetric."""
        return abs(self.gear_ratio) * _offset_part(*self.coulomb)

    def record(self) -> dict[str, dict[str, Any]]:
        """JSON-ready: the motor side as written and its reflection to the joint side."""
        return {
            "motor": {
                "gear_ratio": self.gear_ratio,
                "inertia": self.inertia,
                "viscous": self.viscous,
                "coulomb": list(self.coulomb),
            },
            "joint": {
                "armature": self.joint_armature,
                "viscous": self.joint_viscous,
                "coulomb": self.joint_coulomb,
                "coulomb_offset": self.joint_coulomb_offset,
            },
        }


@dataclass(frozen=True)
class Link:
    """One joint's placement (a DH row, or a URDF origin and axis) plus the link's inertial data.

    Lengths in m, angles as written in the spec (`RobotSpec.angle_unit`), mass in kg,
    `com` in the link frame (m), `inertia` = [ixx, iyy, izz, ixy, ixz, iyz] tensor entries
    about the COM in link-frame axes (kg m^2). `allow_triangle_violation`: the spec's reason for
    principal moments that break the triangle inequality, else None. DH specs set
    alpha/a/d/theta; ``urdf`` specs set `origin` (xyz, rpy) and `axis` (unit (3,)) instead.
    `limits`: the spec's (name, value) pairs (lower, upper, velocity, effort), else empty.
    `armature` (kg m^2), `viscous` (N m s/rad) and `coulomb` (N m) are joint-side (kg, N s/m, N
    for a prismatic joint) and include the reflected `motor` (motor-side data, else None).
    `coulomb` is the symmetric part ``Fc = (c_plus - c_minus) / 2`` of the Coulomb pair and
    `coulomb_offset` its offset ``Fo = (c_plus + c_minus) / 2`` (0 for symmetric friction), so
    the friction torque is ``Fc sign(qd) + Fo [qd != 0]``: c_plus for qd > 0, c_minus for qd < 0.
    """

    joint: str
    alpha: float
    a: float
    d: float
    theta: float
    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6
    armature: float = 0.0
    viscous: float = 0.0
    coulomb: float = 0.0
    unknown: tuple[str, ...] = ()
    allow_triangle_violation: str | None = None
    coulomb_offset: float = 0.0
    origin: Placement | None = None
    axis: tuple[float, float, float] | None = None
    limits: tuple[tuple[str, float], ...] = ()
    motor: Motor | None = None
    #: the joint's name in URDFs and logs (``joint_name``, e.g. a JointState's), else None
    joint_name: str | None = None


@dataclass(frozen=True)
class Payload:
    """Rigid load fixed to the last link frame, treated as link n+1 of (2.31)."""

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6
    unknown: tuple[str, ...] = ()
    allow_triangle_violation: str | None = None


@dataclass(frozen=True)
class RobotSpec:
    """A validated robot spec. `sha256` is the hash of the file's bytes.

    `gravity` (m/s^2) is in the world frame, `base` the base frame (link frame 0) in the world
    frame (identity when the spec has none, and then the two frames are one).
    """

    name: str
    convention: str
    angle_unit: str
    gravity: tuple[float, float, float]
    links: tuple[Link, ...]
    payload: Payload | None = None
    #: the tool (task-space) frame in the last link frame; identity when the spec has none
    tool: Placement = field(default_factory=Placement)
    #: the base frame in the world frame; identity when the spec has none
    base: Placement = field(default_factory=Placement)
    source: str = "<string>"
    sha256: str = ""
    raw: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.links)

    @property
    def base_gravity(self) -> tuple[float, float, float]:
        """Gravity (3,) m/s^2 in the base frame, ``R_base^T g``: what the dynamics use.

        Numeric (the derivation rotates it exactly, see derive/kinematics.py); `gravity`
        itself when the spec has no base.
        """
        if not self.base.steps:
            return self.gravity
        g = self.base.matrix[:3, :3].T @ np.asarray(self.gravity, dtype=float)
        return (float(g[0]), float(g[1]), float(g[2]))

    def to_rad(self, angle: float) -> float:
        """An angle of this spec (alpha or theta) in radians."""
        return math.radians(angle) if self.angle_unit == "deg" else float(angle)


def motor_records(spec: RobotSpec) -> list[dict[str, Any] | None]:
    """Per joint the motor block (motor side as written, SI: kg m^2, N m s/rad, N m), its
    reflection to the joint side (G^2 Jm, G^2 B, |G| Tc) and the joint-side totals the model
    uses (``armature``, ``viscous``, ``coulomb``, the link's own values included); None for a
    joint without a motor block. The manifest records it (``motors``)."""
    out: list[dict[str, Any] | None] = []
    for lk in spec.links:
        if lk.motor is None:
            out.append(None)
            continue
        rec: dict[str, Any] = lk.motor.record()
        rec["total"] = {
            "armature": lk.armature,
            "viscous": lk.viscous,
            "coulomb": lk.coulomb,
            "coulomb_offset": lk.coulomb_offset,
        }
        out.append(rec)
    return out


def base_record(spec: RobotSpec) -> dict[str, Any] | None:
    """The spec's base transform, JSON-ready (None without one): ``xyz`` m and ``rpy`` as
    written (``angle_unit``), the 4x4 ``matrix`` (base frame in the world frame, row-major),
    ``gravity_world`` (the spec's) and ``gravity_base`` (``R^T g``, what the dynamics use),
    m/s^2. The manifest records it (``base_frame``)."""
    if not spec.base.steps:
        return None
    raw = spec.raw.get("base") or {}
    return {
        "xyz": [float(v) for v in raw.get("xyz", [0, 0, 0])],
        "rpy": [float(v) for v in raw.get("rpy", [0, 0, 0])],
        "angle_unit": spec.angle_unit,
        "matrix": [[float(v) for v in row] for row in spec.base.matrix],
        "gravity_world": [float(v) for v in spec.gravity],
        "gravity_base": [float(v) for v in spec.base_gravity],
    }
