"""Contact environment and wrist force sensor of chapter 3's simulations.

:class:`Wall`: a plane (a point on it and its outward normal, base frame) acting on the tool
point. With penetration ``d = (p0 - p) . n > 0`` it pushes along n with
``f_n = K_f d + D_f max(0, -v . n)`` (never pulling, (3.1)'s environment of stiffness K_f), plus
optional Coulomb friction ``mu f_n`` against the tangential velocity (smoothed over
``v_slip``). Frictionless and undamped by default, as the thesis's environment. The wall's
stiffness sets the integration step: the contact mode's frequency ``sqrt(K_f / m_eff)`` must stay
well inside RK4's stability region (h ``sqrt(K_f / m_eff)`` < 2.8; the experiments use < 0.2).

:class:`ForceSensor`: what a wrist sensor reports: the true wrench plus seeded Gaussian noise
(per component standard deviation) and an optional bias, sampled at its own rate and held.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .plant import PinocchioPlant

__all__ = ["Wall", "WallEnvironment", "ForceSensor"]


@dataclass
class Wall:
    """A stiff plane: ``point`` (3,) m on it, outward ``normal`` (3,) (into free space),
    stiffness K_f (N/m), damping D_f (N s/m), friction coefficient mu (0: frictionless); a
    finite ``half_width`` (m) limits it to the points within that in-plane distance of `point`
    (a block's top face: the tool leaves it over the edge)."""

    point: Any
    normal: Any
    K_f: float = 1e5
    D_f: float = 0.0
    mu: float = 0.0
    v_slip: float = 1e-3
    half_width: float = np.inf

    def __post_init__(self) -> None:
        self.point = np.asarray(self.point, dtype=float)
        n = np.asarray(self.normal, dtype=float)
        if self.point.shape != (3,) or n.shape != (3,) or not np.linalg.norm(n) > 0:
            raise ValueError(f"wall: point and normal must be 3-vectors, normal non-zero; got {n}")
        self.normal = n / np.linalg.norm(n)
        for name, positive in (("K_f", True), ("D_f", False), ("mu", False), ("v_slip", True)):
            v = float(getattr(self, name))
            if not (np.isfinite(v) and (v > 0 if positive else v >= 0)):
                raise ValueError(f"wall: {name} must be {'> 0' if positive else '>= 0'}, got {v}")

    def force(self, p: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(3,) force of the wall on the tool point at position p, velocity v (base frame)."""
        n = self.normal
        r = self.point - p
        d = float(r @ n)
        if d <= 0 or np.linalg.norm(r - d * n) > self.half_width:
            return np.zeros(3)
        vn = float(v @ n)
        fn = self.K_f * d + self.D_f * max(0.0, -vn)
        f = fn * n
        if self.mu > 0:
            vt = v - vn * n
            speed = float(np.linalg.norm(vt))
            if speed > 0:
                f = f - self.mu * fn * vt / max(speed, self.v_slip)
        return f

    def environment(self, plant: PinocchioPlant) -> WallEnvironment:
        """The environment of :func:`~.loop.simulate` for this plant: (q, qd) -> wrench (6,)."""
        return WallEnvironment(self, plant)

    def params(self) -> np.ndarray:
        """(11,) [point, normal, K_f, D_f, mu, v_slip, half_width]: what the C loop reads."""
        scal = [self.K_f, self.D_f, self.mu, self.v_slip, self.half_width]
        return np.concatenate((self.point, self.normal, np.array(scal, dtype=float)))


class WallEnvironment:
    """A :class:`Wall` acting on the tool frame of `plant`: ``(q, qd) -> (6,)`` [f; 0], base
    axes. A class (not a closure), so that ``simulate(engine="c")`` recognizes the wall and
    evaluates the same force in C."""

    def __init__(self, wall: Wall, plant: PinocchioPlant) -> None:
        self.wall, self.plant = wall, plant

    def __call__(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        p = self.plant.tool_pose(q)[:3, 3]
        v = (self.plant.tool_jacobian(q) @ qd)[:3]
        return np.concatenate((self.wall.force(p, v), np.zeros(3)))


@dataclass
class ForceSensor:
    """A wrist force sensor: reading = true wrench + N(0, std^2) per component + bias, sampled
    every ``period`` s (0: at every control sample) and held in between.

    Args:
        std: noise standard deviation per component (6,) or scalar (N, N m).
        bias: constant offset (6,) or scalar. period: sampling period (s). seed: noise seed.
    """

    std: Any = 0.0
    bias: Any = 0.0
    period: float = 0.0
    seed: int = 0
    _rng: np.random.Generator = field(init=False, repr=False)
    _next: float = field(init=False, repr=False, default=-np.inf)
    _held: np.ndarray = field(init=False, repr=False, default_factory=lambda: np.zeros(6))

    def __post_init__(self) -> None:
        self.std = np.broadcast_to(np.asarray(self.std, dtype=float), (6,)).copy()
        self.bias = np.broadcast_to(np.asarray(self.bias, dtype=float), (6,)).copy()
        if not (np.isfinite(self.std).all() and (self.std >= 0).all()):
            raise ValueError(f"sensor: std must be finite and >= 0, got {self.std}")
        if not (np.isfinite(self.period) and self.period >= 0):
            raise ValueError(f"sensor: period must be >= 0 (s), got {self.period}")
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._next = -np.inf
        self._held = np.zeros(6)

    def read(self, t: float, true: np.ndarray) -> np.ndarray:
        """The reading at time t (s) of the true wrench (6,)."""
        if t >= self._next - 1e-12:
            noise = self.std * self._rng.standard_normal(6) if self.std.any() else 0.0
            self._held = np.asarray(true, dtype=float) + self.bias + noise
            self._next = t + self.period if self.period > 0 else -np.inf
        return self._held.copy()
