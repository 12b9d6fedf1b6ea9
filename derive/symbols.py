"""The one place that creates SymPy symbols. Names are 1-based like the thesis (`q1`)."""

from __future__ import annotations

import sympy as sp

__all__ = ["joint_symbols", "theta_symbols", "exact"]

#: input vector name -> symbol stem
STEMS = {
    "q": "q",
    "qd": "qd",
    "qdd": "qdd",
    "qd_r": "qdr",
    "qdd_r": "qddr",
}


def joint_symbols(name: str, n: int) -> list[sp.Symbol]:
    """Symbols of one joint-space input vector, e.g. `joint_symbols('qd', 2) -> [qd1, qd2]`."""
    stem = STEMS[name]
    return [sp.Symbol(f"{stem}{i + 1}", real=True) for i in range(n)]


def theta_symbols(names: tuple[str, ...]) -> list[sp.Symbol]:
    """Symbols for a parameter vector given its entry names (`m_1`, `Ixx_3`, ...)."""
    return [sp.Symbol(f"th_{nm}", real=True) for nm in names]


def exact(value: float) -> sp.Expr:
    """A spec number as an exact SymPy number: the decimal it was written as (0.432 -> 54/125)."""
    if float(value) == int(value):
        return sp.Integer(int(value))
    return sp.Rational(repr(float(value)))


def exact_angle(value: float, unit: str) -> sp.Expr:
    """An angle of the spec in radians, exact where it is a rational multiple of degrees/pi.

    Degrees map to pi * value / 180 exactly, so cos(90 deg) is exactly 0. Radians that are
    a multiple of pi/12 within 1e-12 are taken as that multiple; others stay floats.
    """
    if unit == "deg":
        return sp.pi * exact(value) / 180
    r = float(value) / float(sp.pi)
    k = round(r * 12)
    if abs(r * 12 - k) < 1e-12:
        return sp.pi * sp.Rational(k, 12)
    return sp.Float(float(value))
