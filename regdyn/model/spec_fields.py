"""The field checks of a robot spec: each names the file and the field of a problem.

Used by :func:`regdyn.model.spec.parse_spec` (which re-exports :class:`SpecError` and
:func:`inertia_matrix`).
"""

from __future__ import annotations

import difflib
import math
import re
from typing import Any

import numpy as np

__all__ = ["SpecError", "Checks", "inertia_matrix", "ALLOW_TRIANGLE", "INERTIA_NAMES"]

_EXP_FLOAT = re.compile(r"[-+]?(\d+(\.\d*)?|\.\d+)[eE][-+]?\d+")
#: per link / payload: accept principal moments that break the triangle inequality (the
#: value, a non-empty string, says why: e.g. published data kept as printed)
ALLOW_TRIANGLE = "allow_triangle_violation"
# PSD check tolerance, relative to the largest principal moment
_PSD_TOL = 1e-9
# triangle inequality tolerance, relative to the largest principal moment
_TRIANGLE_TOL = 1e-9
# symmetry of a 3x3 inertia (relative to its largest entry) and of a [Tc_plus, Tc_minus] pair:
# round-off only, a real difference is a typo (or, for friction, asymmetry)
_SYMMETRY_TOL = 1e-12
#: the names of the six tensor entries of an inertia, in the order of the spec's list form
INERTIA_NAMES = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
# angles in radians beyond this are almost surely degrees
_MAX_RAD = 2 * math.pi
#: the largest magnitude of a spec's physical number (m, kg, kg m^2, m/s^2, N m s/rad, ...):
#: no arm comes near it, and the dynamics multiply up to four such numbers, which stays far
#: from float64 overflow; a larger value is a typo or a unit slip of many orders
MAX_MAGNITUDE = 1e9


def beyond_bound(value: float, shown: str, bound: float | None = MAX_MAGNITUDE) -> str:
    """Why the finite `value` (written `shown`) is not a physical value of a robot: its magnitude
    exceeds `bound` (None: no bound); '' when it does not (specs and URDFs alike)."""
    if bound is None or abs(value) <= bound:
        return ""
    return (
        f"{shown} is larger than {bound:g} in magnitude: not a physical value of a robot (SI "
        "units: m, kg, kg m^2); the dynamics would overflow"
    )


class SpecError(ValueError):
    """A robot spec is malformed. The message names the file and the field."""


def inertia_matrix(inertia: tuple[float, ...] | np.ndarray) -> np.ndarray:
    """[ixx, iyy, izz, ixy, ixz, iyz] tensor entries -> symmetric 3x3 tensor (kg m^2)."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in inertia)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


class Checks:
    """The checks of one spec file: carries its name so every error names file and field."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, msg: str) -> SpecError:
        return SpecError(f"{self.source}: {where}: {msg}" if where else f"{self.source}: {msg}")

    def mapping(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected a mapping, got {type(value).__name__}")
        return value

    def keys(
        self, m: dict[str, Any], where: str, required: tuple[str, ...], optional: tuple[str, ...]
    ) -> None:
        missing = [key for key in required if key not in m]
        allowed = ", ".join(required + optional)
        for key in m:
            if key not in required and key not in optional:
                # a typo of a required key is reported as the typo, not as the missing key
                close = difflib.get_close_matches(str(key), missing, n=1, cutoff=0.6)
                if close:
                    hint = f"did you mean {close[0]!r} (required, missing)?"
                else:
                    close = difflib.get_close_matches(str(key), required + optional, 1, 0.6)
                    hint = f"did you mean {close[0]!r}? " if close else ""
                    hint += f"(allowed: {allowed})"
                raise self.fail(f"{where}.{key}" if where else str(key), f"unknown field; {hint}")
        if missing:
            key = missing[0]
            raise self.fail(f"{where}.{key}" if where else key, "missing required field")

    def number(self, value: Any, where: str, bound: float | None = MAX_MAGNITUDE) -> float:
        """A finite number of magnitude <= `bound` (None: any finite one, e.g. a URDF's
        effort limit standing for "unlimited")."""
        # PyYAML (YAML 1.1) reads 1e-3 (no dot) as a string; YAML 1.2 and people say number
        if isinstance(value, str) and _EXP_FLOAT.fullmatch(value.strip()):
            value = float(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected a number, got {type(value).__name__} {value!r}")
        if not math.isfinite(value):
            raise self.fail(where, f"expected a finite number, got {value!r}")
        too_large = beyond_bound(value, repr(value), bound)
        if too_large:
            raise self.fail(where, too_large)
        return float(value)

    def numbers(self, value: Any, where: str, count: int) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)):
            raise self.fail(where, f"expected {count} numbers, got {type(value).__name__}")
        if len(value) != count:
            raise self.fail(where, f"expected {count} numbers, got {len(value)}")
        return tuple(self.number(v, f"{where}[{k}]") for k, v in enumerate(value))

    def choice(self, value: Any, where: str, choices: tuple[str, ...], what: str) -> str:
        if value not in choices:
            raise self.fail(
                where, f"unknown {what} {value!r} (expected one of {', '.join(choices)})"
            )
        return str(value)

    def mass(self, value: Any, where: str) -> float:
        m = self.number(value, where)
        if m < 0:
            raise self.fail(where, f"negative mass {m}")
        return m

    def angle(self, value: Any, where: str, unit: str) -> float:
        a = self.number(value, where)
        if unit == "rad" and abs(a) > _MAX_RAD:
            raise self.fail(
                where,
                f"{a:g} rad is outside [-2 pi, 2 pi]: degrees? (then set angle_unit: deg)",
            )
        return a

    def inertia(self, value: Any, where: str, body: str, allow: str | None) -> tuple[float, ...]:
        """A PSD inertia whose principal moments satisfy the triangle inequality, unless
        `allow` (the spec's reason) accepts a violation; `body` names the body in messages.

        `value` is one of three forms (kg m^2, tensor entries about the COM): the list
        ``[ixx, iyy, izz, ixy, ixz, iyz]``, the mapping ``{ixx: .., iyy: .., izz: .., ixy: ..,
        ixz: .., iyz: ..}`` (all six), or the 3x3 matrix ``[[..], [..], [..]]`` (symmetric).

        Returns:
            (6,) ``(ixx, iyy, izz, ixy, ixz, iyz)``.
        """
        vals = self._inertia_entries(value, where)
        eig = np.linalg.eigvalsh(inertia_matrix(vals))  # ascending
        scale = max(1.0, float(np.max(np.abs(eig))))
        if eig[0] < -_PSD_TOL * scale:
            raise self.fail(
                where, f"inertia is not positive semi-definite (eigenvalues {np.round(eig, 12)})"
            )
        i1, i2, i3 = (float(v) for v in eig)
        breaks = i1 + i2 < i3 - _TRIANGLE_TOL * max(i3, 0.0)
        owner = where.rsplit(".", 1)[0]
        if breaks and allow is None:
            raise self.fail(
                where,
                f"{body}: principal moments {i1:.6g}, {i2:.6g}, {i3:.6g} break the triangle "
                f"inequality I1 + I2 >= I3 ({i1 + i2:.6g} < {i3:.6g}): no rigid body has this "
                f"inertia (MuJoCo refuses it too). Fix the data, or keep it and say why in "
                f'{owner}.{ALLOW_TRIANGLE}: "<reason>"',
            )
        if not breaks and allow is not None:
            raise self.fail(
                f"{owner}.{ALLOW_TRIANGLE}",
                f"{body}: the inertia satisfies the triangle inequality; remove this field",
            )
        return vals

    def _inertia_entries(self, value: Any, where: str) -> tuple[float, ...]:
        """The six tensor entries of an inertia in any of its three forms."""
        if isinstance(value, dict):
            # named: the order cannot be mixed up (roboticstoolbox-python's 6-vector is
            # [Ixx, Iyy, Izz, Ixy, Iyz, Ixz], the spec's list ends ixz, iyz)
            self.keys(value, where, INERTIA_NAMES, ())
            return tuple(self.number(value[k], f"{where}.{k}") for k in INERTIA_NAMES)
        if (
            isinstance(value, (list, tuple))
            and len(value) == 3
            and any(isinstance(row, (list, tuple)) for row in value)
        ):
            rows = [self.numbers(row, f"{where}[{i}]", 3) for i, row in enumerate(value)]
            scale = max(abs(v) for row in rows for v in row)
            for i, j in ((0, 1), (0, 2), (1, 2)):
                if abs(rows[i][j] - rows[j][i]) > _SYMMETRY_TOL * scale:
                    raise self.fail(
                        where,
                        f"3x3 inertia matrix is not symmetric: [{i}][{j}] = {rows[i][j]!r} but "
                        f"[{j}][{i}] = {rows[j][i]!r}",
                    )
            # within the tolerance: the mean of the two, so neither triangle wins
            off = [(rows[i][j] + rows[j][i]) / 2 for i, j in ((0, 1), (0, 2), (1, 2))]
            return (rows[0][0], rows[1][1], rows[2][2], *off)
        if not isinstance(value, (list, tuple)):
            raise self.fail(
                where,
                f"expected 6 numbers [ixx, iyy, izz, ixy, ixz, iyz], a mapping of them or a 3x3 "
                f"matrix, got {type(value).__name__}",
            )
        return self.numbers(value, where, 6)

    def coulomb(self, value: Any, where: str) -> tuple[float, float]:
        """Coulomb friction (N m or N) as ``(c_plus, c_minus)``, the torque for qd > 0 and for
        qd < 0: one number ``Tc >= 0`` (symmetric, ``(Tc, -Tc)``), or the pair
        ``[c_plus, c_minus]`` as roboticstoolbox-python writes ``Tc``, with ``c_plus >= 0`` and
        ``c_minus <= 0`` (friction opposes the motion in both directions; the pair may be
        asymmetric).

        Raises:
            SpecError: a negative coefficient, or a pair that aids the motion.
        """
        if isinstance(value, (list, tuple)):
            c_plus, c_minus = self.numbers(value, where, 2)
            if c_plus < 0 or c_minus > 0:
                raise self.fail(
                    where,
                    f"[Tc_plus, Tc_minus] = [{c_plus!r}, {c_minus!r}]: expected Tc_plus >= 0 and "
                    "Tc_minus <= 0 (the friction torque for qd > 0 and for qd < 0: it opposes "
                    "the motion)",
                )
            # + 0.0: -0.0 -> 0.0, so a zero pair equals the default
            return (c_plus + 0.0, c_minus + 0.0)
        tc = self.number(value, where)
        if tc < 0:
            raise self.fail(where, f"negative friction coefficient {tc}")
        return (tc, -tc + 0.0)

    def reason(self, value: Any, where: str) -> str | None:
        """None when absent; else a non-empty string."""
        if value is None:
            return None
        if not isinstance(value, str) or not value.strip():
            raise self.fail(
                where,
                f"expected a non-empty reason (a string), got {type(value).__name__} {value!r}",
            )
        return value.strip()

    def joint_name(self, value: Any, where: str, seen: dict[str, int]) -> str | None:
        """None when absent; else the joint's name in logs and URDFs (``joint_name``): the URDF
        reader's rule (a non-empty string without control characters or line breaks), and no
        two links with one name (`seen` maps the names so far to their link index)."""
        if value is None:
            return None
        if not isinstance(value, str) or not value:
            raise self.fail(
                where,
                f"expected a joint name (a non-empty string), got {type(value).__name__} {value!r}",
            )
        if not value.isprintable():  # names go into comments, messages and bag mappings
            raise self.fail(where, f"{value!r}: the name holds a control character or line break")
        if value in seen:
            raise self.fail(where, f"joint name {value!r} again (first at links[{seen[value]}])")
        return value

    def unknown(self, value: Any, where: str, allowed: tuple[str, ...]) -> tuple[str, ...]:
        if not isinstance(value, list):
            raise self.fail(where, f"expected a list of names, got {type(value).__name__}")
        out = []
        for k, name in enumerate(value):
            if name not in allowed:
                raise self.fail(
                    f"{where}[{k}]",
                    f"unknown parameter {name!r} (expected one of {', '.join(allowed)})",
                )
            if name in out:
                raise self.fail(f"{where}[{k}]", f"parameter {name!r} listed twice")
            out.append(str(name))
        return tuple(out)
