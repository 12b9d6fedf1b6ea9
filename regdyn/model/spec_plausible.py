"""Plausibility warnings for a validated spec: values that are physically possible but almost
surely a slip (a unit, an order of magnitude, a toolbox's data taken as they are).

The loader refuses what no rigid body can be (:class:`~.spec_fields.SpecError`); this module only
warns (:class:`SpecWarning`, naming the file, the link and the field), since a real robot may be
odd. The yardsticks come from the spec itself:

* the robot's *reach* ``L``: the sum of the DH ``|a| + |d|`` (URDF: of the origins' ``|xyz|``),
  plus the prismatic joints' travel (``max(|lower|, |upper|)`` where limits are given) and the
  tool offset; at least 0.1 m;
* its total mass ``M`` (links and payload), the inertia scale ``M L^2`` (kg m^2) and the torque
  scale ``M g L`` (N m; g = max(|gravity|, 9.81) so that a horizontal robot has one too); for a
  prismatic joint ``M`` (kg) and ``M g`` (N).

A body warns when its centre of mass lies more than ``10 L`` from its link frame (the
roboticstoolbox-python IRB140's link 2: 198 km), or when its radius of gyration
``sqrt(I_max / m)`` exceeds ``L`` (a mass in g or an inertia in kg cm^2, or a centroidal inertia
given about the joint). A joint warns when its armature exceeds ``10 M L^2`` (a reflected inertia
``G^2 Jm`` written into ``motor.inertia``), or its viscous (at 1 rad/s) or Coulomb friction
exceeds the torque scale ``M g L``.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING

import numpy as np

from .spec_fields import inertia_matrix

if TYPE_CHECKING:  # pragma: no cover
    from .spec import RobotSpec

__all__ = ["SpecWarning", "plausibility_problems", "warn_implausible", "reach"]

#: the smallest reach used as a yardstick (m): a wrist alone has DH lengths near 0
MIN_REACH = 0.1
#: a centre of mass farther than this many reaches from its link frame
COM_REACHES = 10.0
#: an armature above this many ``M L^2``
ARMATURE_SCALES = 10.0
_G_MIN = 9.81


class SpecWarning(UserWarning):
    """A spec value that is possible but implausible for the robot's size.

    Attributes:
        source: the spec's file name.
        where: the field, e.g. ``links[1].com``.
    """

    def __init__(self, source: str, where: str, message: str) -> None:
        super().__init__(f"{source}: {where}: {message}")
        self.source = source
        self.where = where


def reach(spec: RobotSpec) -> float:
    """The robot's size ``L`` (m): the sum of its fixed link lengths and prismatic travels, plus
    the tool offset; at least :data:`MIN_REACH`."""
    total = 0.0
    for lk in spec.links:
        if lk.origin is not None:  # urdf
            total += float(np.linalg.norm(lk.origin.matrix[:3, 3]))
        else:
            total += abs(lk.a) + abs(lk.d)
        if lk.joint == "prismatic":
            lim = dict(lk.limits)
            total += max(abs(lim.get("lower", 0.0)), abs(lim.get("upper", 0.0)))
    total += float(np.linalg.norm(spec.tool.matrix[:3, 3]))
    return max(total, MIN_REACH)


def plausibility_problems(spec: RobotSpec) -> list[tuple[str, str]]:
    """The spec's implausible values as ``(field, message)`` pairs, in spec order."""
    L = reach(spec)
    size = f"the robot's reach L = {L:.3g} m (sum of the link lengths)"
    out: list[tuple[str, str]] = []
    bodies = [(f"links[{i}]", lk.mass, lk.com, lk.inertia) for i, lk in enumerate(spec.links)]
    if spec.payload is not None:
        p = spec.payload
        bodies.append(("payload", p.mass, p.com, p.inertia))
    for w, mass, com, inertia in bodies:
        dist = math.sqrt(sum(v * v for v in com))
        if dist > COM_REACHES * L:
            out.append(
                (
                    f"{w}.com",
                    f"centre of mass {dist:.4g} m from the link frame, {dist / L:.3g} times "
                    f"{size}: a unit slip (mm written as m)?",
                )
            )
        if mass > 0:
            i_max = float(np.linalg.eigvalsh(inertia_matrix(inertia))[-1])
            radius = math.sqrt(max(i_max, 0.0) / mass)
            if radius > L:
                out.append(
                    (
                        f"{w}.inertia",
                        f"radius of gyration sqrt(I_max / m) = {radius:.4g} m (I_max "
                        f"{i_max:.4g} kg m^2, mass {mass:.4g} kg) exceeds {size}: mass or "
                        "inertia in other units, or an inertia about the joint, not the COM?",
                    )
                )
    M = sum(b[1] for b in bodies)
    if M <= 0:
        return out
    g = max(math.sqrt(sum(v * v for v in spec.gravity)), _G_MIN)
    for i, lk in enumerate(spec.links):
        w = f"links[{i}]"
        via = f" (includes {w}.motor reflected)" if lk.motor is not None else ""
        if lk.joint == "revolute":
            j_scale, t_scale = M * L * L, M * g * L
            j_unit, fv_unit, t_unit = "kg m^2", "N m s/rad", "N m"
        else:
            j_scale, t_scale = M, M * g
            j_unit, fv_unit, t_unit = "kg", "N s/m", "N"
        checks = (
            ("armature", lk.armature, ARMATURE_SCALES * j_scale, j_unit,
             f"{ARMATURE_SCALES:g} M L^2" if lk.joint == "revolute" else f"{ARMATURE_SCALES:g} M"),
            ("friction.viscous", lk.viscous, t_scale, fv_unit,
             "M g L at 1 rad/s" if lk.joint == "revolute" else "M g at 1 m/s"),
            # the larger of |c_plus|, |c_minus|: Fc + |Fo|
            ("friction.coulomb", lk.coulomb + abs(lk.coulomb_offset), t_scale, t_unit,
             "M g L" if lk.joint == "revolute" else "M g"),
        )  # fmt: skip
        for key, value, bound, unit, what in checks:
            if value > bound:
                out.append(
                    (
                        f"{w}.{key}",
                        f"joint-side {key} {value:.4g} {unit}{via} exceeds {what} = {bound:.4g} "
                        f"{unit} (M = {M:.4g} kg the robot's mass, L = {L:.3g} m its reach): "
                        "motor-side values reflected twice, or other units?",
                    )
                )
    return out


def warn_implausible(spec: RobotSpec, stacklevel: int = 2) -> None:
    """Issue one :class:`SpecWarning` per implausible value of `spec`."""
    for where, message in plausibility_problems(spec):
        warnings.warn(SpecWarning(spec.source, where, message), stacklevel=stacklevel + 1)
