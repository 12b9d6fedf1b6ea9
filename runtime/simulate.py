"""Digital-control simulation: a Pinocchio plant under a sampled controller (numpy, Pinocchio).

The plant is independent of the generated code and of the controller's model: Pinocchio's
forward dynamics (``pin.aba``, armature included) of a model built from the spec with the *true*
parameters (payload included, :func:`regdyn.runtime.pin_model.build_model`), plus viscous and
Coulomb friction ``Fv qd + Fc sign(qd)``::

    H(q) qdd + C(q, qd) qd + g(q) + Fv qd + Fc sign(qd) = tau                  (1.1) + friction

integrated by fixed-step RK4 with a step ``dt_sim`` finer than the control period. Digital
control as on the real robot:

* the controller runs every ``controller.dt`` s (200 Hz is the thesis default) and its torque is
  held until the next sample (zero-order hold), optionally after ``delay_samples`` samples of
  computation delay;
* the applied torque is saturated at ``tau_limit`` (actuator limits);
* the controller sees measured positions and velocities: exact, with seeded Gaussian noise, or
  (``velocity="difference"``) velocities from the backward difference of the sampled positions
  (a robot with position sensors only, like the thesis's PUMA); the measured acceleration passed
  to ``step(..., qdd=)`` is the plant's acceleration just before the sample (torque of the
  previous period);
* payload changes at given times (rounded up to the next control sample) rebuild the plant
  model; initial-state errors come from ``q0``, ``qd0``.

Results are a :class:`SimResult` of plain numpy arrays, saved with :meth:`SimResult.save`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from .pin_model import build_model, friction_coefficients

if TYPE_CHECKING:  # pragma: no cover
    from regdyn.model.spec import RobotSpec

    from .controllers import Controller

__all__ = [
    "Plant",
    "PayloadChange",
    "SensorNoise",
    "Sinusoids",
    "Constant",
    "SimResult",
    "simulate",
]

#: a desired trajectory: t (s) -> (q_des, qd_des, qdd_des), each (n,)
Trajectory = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


# --------------------------------------------------------------------------------------------
# trajectories


@dataclass(frozen=True)
class Sinusoids:
    """``q_j(t) = c_j + a_j sin(w_j t + phi_j)`` per joint (rad, rad/s, rad); arrays (n,)."""

    c: np.ndarray
    a: np.ndarray
    w: np.ndarray
    phi: np.ndarray

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        arg = self.w * t + self.phi
        sn, cs = np.sin(arg), np.cos(arg)
        return self.c + self.a * sn, self.a * self.w * cs, -self.a * self.w * self.w * sn


@dataclass(frozen=True)
class Constant:
    """A constant set point ``q_des`` (n,), zero velocity and acceleration."""

    q: np.ndarray

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z = np.zeros_like(self.q)
        return self.q.copy(), z, z.copy()


# --------------------------------------------------------------------------------------------
# plant


class Plant:
    """The true robot: Pinocchio forward dynamics of the spec (true parameters) plus friction.

    Args:
        spec: the robot spec (true parameters).
        payload: payload carried (a Payload, mapping ``{mass, com, inertia}`` or tuple); None:
            the spec's own payload.
    """

    def __init__(self, spec: RobotSpec, payload: Any = None) -> None:
        self.spec = spec
        self.n = spec.n
        self.Fv, self.Fc = friction_coefficients(spec)
        self.set_payload(payload)

    def set_payload(self, payload: Any = None) -> None:
        """Rebuild the model with another payload (None: the spec's)."""
        self.model = build_model(self.spec, with_payload=True, payload=payload)
        self.data = self.model.createData()
        self.payload = payload if payload is not None else self.spec.payload
        mass = getattr(self.payload, "mass", None)
        if mass is None and isinstance(self.payload, dict):
            mass = self.payload.get("mass")
        if mass is None and isinstance(self.payload, (tuple, list)):
            mass = self.payload[0]
        self.payload_mass = float(mass) if mass is not None else 0.0

    def qdd(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics (n,) (rad/s^2) under torque tau (n,) N m, friction included."""
        tau_net = tau - self.Fv * qd - self.Fc * np.sign(qd)
        return pin.aba(self.model, self.data, q, qd, tau_net).copy()

    def H(self, q: np.ndarray) -> np.ndarray:
        """True mass matrix (n, n), armature included."""
        M = pin.crba(self.model, self.data, np.asarray(q, dtype=float))
        return np.triu(M) + np.triu(M, 1).T

    def g(self, q: np.ndarray) -> np.ndarray:
        """True gravity torque (n,) N m."""
        return pin.computeGeneralizedGravity(
            self.model, self.data, np.asarray(q, dtype=float)
        ).copy()

    def rk4(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One classical RK4 step of length h (s) with tau held constant."""
        f = self.qdd
        a1 = f(q, qd, tau)
        v2 = qd + 0.5 * h * a1
        a2 = f(q + 0.5 * h * qd, v2, tau)
        v3 = qd + 0.5 * h * a2
        a3 = f(q + 0.5 * h * v2, v3, tau)
        v4 = qd + h * a3
        a4 = f(q + h * v3, v4, tau)
        q_new = q + (h / 6.0) * (qd + 2.0 * v2 + 2.0 * v3 + v4)
        qd_new = qd + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return q_new, qd_new


@dataclass(frozen=True)
class PayloadChange:
    """At time ``t`` (s) the plant's payload becomes ``payload`` (see :meth:`Plant.set_payload`)."""

    t: float
    payload: Any


@dataclass(frozen=True)
class SensorNoise:
    """Zero-mean Gaussian measurement noise: standard deviations (rad, rad/s), scalar or (n,)."""

    q_std: Any = 0.0
    qd_std: Any = 0.0


# --------------------------------------------------------------------------------------------
# results


@dataclass
class SimResult:
    """A simulation run, sampled at the control instants ``t_k = k dt_control``.

    Arrays (N samples, n joints, r parameters, p adapted coordinates):
        t (N,) s; q, qd (N, n) true state; q_meas, qd_meas (N, n) what the controller saw;
        q_des, qd_des, qdd_des (N, n); tau_cmd (N, n) controller output; tau (N, n) applied
        (saturated, held over [t_k, t_k+1)); saturated (N, n) bool; theta_hat (N, r) and
        p_hat (N, p): the estimate used at sample k (empty for non-adaptive controllers);
        payload_mass (N,) true payload (kg). Scalars: dt_control, dt_sim (s), wall_time (s).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_meas: np.ndarray
    qd_meas: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    theta_hat: np.ndarray
    p_hat: np.ndarray
    payload_mass: np.ndarray
    dt_control: float = 0.0
    dt_sim: float = 0.0
    wall_time: float = 0.0
    controller: str = ""
    p_names: tuple[str, ...] = field(default_factory=tuple)

    @property
    def q_tilde(self) -> np.ndarray:
        """(N, n) position error ``q - q_des`` (rad)."""
        return self.q - self.q_des

    def save(self, path: str | Path) -> None:
        """Write every field into an ``.npz`` file (plain arrays; strings as 0-d arrays)."""
        arrays: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            arrays[f.name] = np.asarray(v)
        np.savez(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> SimResult:
        """Read a file written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as z:
            kw: dict[str, Any] = {}
            for f in fields(cls):
                v = z[f.name]
                if f.name in ("dt_control", "dt_sim", "wall_time"):
                    kw[f.name] = float(v)
                elif f.name == "controller":
                    kw[f.name] = str(v)
                elif f.name == "p_names":
                    kw[f.name] = tuple(str(s) for s in v)
                else:
                    kw[f.name] = v
        return cls(**kw)


# --------------------------------------------------------------------------------------------
# the loop


def _vec_or_scalar(name: str, v: Any, n: int) -> np.ndarray:
    a = np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: non-finite values")
    return a


def simulate(
    spec: RobotSpec,
    controller: Controller,
    trajectory: Trajectory,
    t_final: float,
    *,
    q0: Any = None,
    qd0: Any = None,
    dt_sim: float | None = None,
    tau_limit: Any = None,
    noise: SensorNoise | None = None,
    seed: int = 0,
    payload: Any = None,
    payload_changes: Sequence[PayloadChange] = (),
    velocity: str = "measured",
    delay_samples: int = 0,
) -> SimResult:
    """Run `controller` on the true plant of `spec` for ``0 <= t <= t_final``.

    Args:
        spec: robot spec with the TRUE parameters (the plant).
        controller: has ``dt`` (control period, s) and ``step``.
        trajectory: t -> (q_des, qd_des, qdd_des).
        t_final: duration (s), rounded to a whole number of control periods.
        q0, qd0: initial state (n,) (default: the desired state at t = 0, at rest).
        dt_sim: RK4 step (s); must divide the control period. Default: the largest step
            <= 1 ms that divides it into at least 2 steps.
        tau_limit: actuator limits |tau_j| <= tau_limit_j (N m), scalar or (n,); None: none.
        noise: measurement noise (seeded by `seed`); None: exact sensors.
        payload: plant payload at t = 0 (None: the spec's).
        payload_changes: plant payload changes, applied at the first control sample >= t.
        velocity: ``"measured"`` (velocity sensor) or ``"difference"`` (backward difference of
            the measured positions, ``(q_k - q_{k-1}) / dt``; the first sample uses qd0).
        delay_samples: computation delay; the torque computed at sample k is applied from
            sample k + delay_samples (zero torque before the first one arrives).

    Returns:
        SimResult at the control samples (N = t_final / dt + 1).
    """
    n = spec.n
    dt = float(controller.dt)
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"controller.dt: must be positive, got {dt}")
    if dt_sim is None:
        sub = max(2, math.ceil(dt / 1e-3 - 1e-9))
    else:
        if not dt_sim > 0:
            raise ValueError(f"dt_sim: must be positive, got {dt_sim}")
        sub = round(dt / dt_sim)
        if sub < 1 or abs(sub * dt_sim - dt) > 1e-9 * dt:
            raise ValueError(f"dt_sim: {dt_sim} s must divide the control period {dt} s")
    h = dt / sub
    if velocity not in ("measured", "difference"):
        raise ValueError(f"velocity: expected 'measured' or 'difference', got {velocity!r}")
    if delay_samples < 0:
        raise ValueError(f"delay_samples: must be >= 0, got {delay_samples}")
    N = round(t_final / dt)
    limit = None if tau_limit is None else _vec_or_scalar("tau_limit", tau_limit, n)
    if limit is not None and np.any(limit <= 0):
        raise ValueError(f"tau_limit: must be positive, got {limit}")
    rng = np.random.default_rng(seed)
    q_std = _vec_or_scalar("noise.q_std", noise.q_std, n) if noise else np.zeros(n)
    qd_std = _vec_or_scalar("noise.qd_std", noise.qd_std, n) if noise else np.zeros(n)

    plant = Plant(spec, payload)
    changes = sorted(payload_changes, key=lambda c: c.t)
    qdes0, qddes0, _ = trajectory(0.0)
    q = np.array(qdes0 if q0 is None else q0, dtype=float)
    qd = np.zeros(n) if qd0 is None else np.array(qd0, dtype=float)
    if q.shape != (n,) or qd.shape != (n,):
        raise ValueError(f"q0, qd0: expected shape ({n},)")

    adaptive = bool(getattr(controller, "adaptive", False))
    r = np.size(controller.theta_hat) if adaptive else 0  # type: ignore[attr-defined]
    p = np.size(controller.p_hat) if adaptive else 0  # type: ignore[attr-defined]
    out = {
        k: np.zeros((N + 1, n))
        for k in ("q", "qd", "q_meas", "qd_meas", "q_des", "qd_des", "qdd_des", "tau_cmd", "tau")
    }
    saturated = np.zeros((N + 1, n), dtype=bool)
    theta_hist = np.zeros((N + 1, r))
    p_hist = np.zeros((N + 1, p))
    mass_hist = np.zeros(N + 1)
    pending: list[np.ndarray] = [np.zeros(n)] * delay_samples
    tau_applied = np.zeros(n)
    q_meas_prev: np.ndarray | None = None
    ci = 0
    t_start = time.perf_counter()
    for k in range(N + 1):
        t = k * dt
        while ci < len(changes) and changes[ci].t <= t + 1e-12:
            plant.set_payload(changes[ci].payload)
            ci += 1
        # measurement
        q_m = q + q_std * rng.standard_normal(n) if noise else q.copy()
        if velocity == "difference":
            qd_m = qd.copy() if q_meas_prev is None else (q_m - q_meas_prev) / dt
        else:
            qd_m = qd + qd_std * rng.standard_normal(n) if noise else qd.copy()
        q_meas_prev = q_m
        qdd_m = plant.qdd(q, qd, tau_applied)
        q_des, qd_des, qdd_des = trajectory(t)
        if adaptive:
            theta_hist[k] = controller.theta_hat  # type: ignore[attr-defined]
            p_hist[k] = controller.p_hat  # type: ignore[attr-defined]
        tau_cmd = np.asarray(controller.step(q_m, qd_m, q_des, qd_des, qdd_des, qdd=qdd_m))
        if delay_samples:
            pending.append(tau_cmd)
            tau_next = pending.pop(0)
        else:
            tau_next = tau_cmd
        if limit is not None:
            tau_applied = np.clip(tau_next, -limit, limit)
            saturated[k] = np.abs(tau_next) > limit
        else:
            tau_applied = np.array(tau_next, dtype=float)
        for key, val in (
            ("q", q),
            ("qd", qd),
            ("q_meas", q_m),
            ("qd_meas", qd_m),
            ("q_des", q_des),
            ("qd_des", qd_des),
            ("qdd_des", qdd_des),
            ("tau_cmd", tau_cmd),
            ("tau", tau_applied),
        ):
            out[key][k] = val
        mass_hist[k] = plant.payload_mass
        if k == N:
            break
        for _ in range(sub):
            q, qd = plant.rk4(q, qd, tau_applied, h)
        if not (np.isfinite(q).all() and np.isfinite(qd).all()):
            raise FloatingPointError(f"simulation diverged at t = {t + dt:.4f} s")
    wall = time.perf_counter() - t_start
    unknowns = getattr(controller, "unknowns", None)
    return SimResult(
        t=np.arange(N + 1) * dt,
        saturated=saturated,
        theta_hat=theta_hist,
        p_hat=p_hist,
        payload_mass=mass_hist,
        dt_control=dt,
        dt_sim=h,
        wall_time=wall,
        controller=type(controller).__name__,
        p_names=tuple(unknowns.names) if unknowns is not None else (),
        **out,
    )
