"""Fixed rigid placements as products of elementary steps (numpy only).

A step keeps its number as written (an angle in 'deg' or 'rad', a length in m), so the symbolic
side can make it exact (90 deg -> pi/2, cos = 0) while the numeric side uses floats: both
evaluate the same placement. Used by the spec (the tool frame) and the chain (joint placements).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["ROTATIONS", "TRANSLATIONS", "rot", "trans", "Step", "Placement"]

ROTATIONS = ("rx", "ry", "rz")
TRANSLATIONS = ("tx", "ty", "tz")


def rot(axis: str, angle: float) -> np.ndarray:
    """4x4 homogeneous rotation about `axis` in {'x', 'y', 'z'} by `angle` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    T = np.eye(4)
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """4x4 homogeneous translation (m)."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


@dataclass(frozen=True)
class Step:
    """One elementary transform: `kind` in rx, ry, rz (angle `value` in `unit` 'deg' or 'rad')
    or tx, ty, tz (`value` in m, `unit` 'm')."""

    kind: str
    value: float
    unit: str = "m"

    def matrix(self) -> np.ndarray:
        axis = self.kind[1]
        if self.kind in ROTATIONS:
            angle = math.radians(self.value) if self.unit == "deg" else float(self.value)
            return rot(axis, angle)
        v = [0.0, 0.0, 0.0]
        v["xyz".index(axis)] = float(self.value)
        return trans(*v)


@dataclass(frozen=True)
class Placement:
    """A fixed rigid placement: the product of its steps, left to right (identity if none)."""

    steps: tuple[Step, ...] = ()

    @cached_property
    def matrix(self) -> np.ndarray:
        """(4, 4) homogeneous transform."""
        T = np.eye(4)
        for s in self.steps:
            T = T @ s.matrix()
        return T

    @staticmethod
    def xyz_rpy(xyz: tuple[float, float, float], rpy: tuple[float, float, float], unit: str):
        """Translation `xyz` (m), then fixed-axis roll-pitch-yaw `rpy` (R = Rz(y) Ry(p) Rx(r),
        as URDF), angles in `unit`."""
        steps = [Step(k, v) for k, v in zip(TRANSLATIONS, xyz) if v != 0]
        steps += [Step(k, v, unit) for k, v in zip(("rz", "ry", "rx"), rpy[::-1]) if v != 0]
        return Placement(tuple(steps))
