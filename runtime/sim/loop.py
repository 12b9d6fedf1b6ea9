"""The digital-control loop: a sampled controller on a plant (one arm).

Digital control as on the real robot:

* the plant (:class:`~.plant.PinocchioPlant` by default) is integrated by fixed-step RK4 with a
  step ``dt_sim`` finer than the control period;
* the controller runs every ``controller.dt`` s (200 Hz is the thesis default) and its torque is
  held until the next sample (zero-order hold), optionally after ``delay_samples`` samples of
  computation delay;
* the applied torque is saturated at ``tau_limit`` (actuator limits);
* the controller sees measured positions and velocities: exact, with seeded Gaussian noise,
  through the plant's encoders if it has them (``plant.read_encoders``), or
  (``velocity="difference"``) velocities from the backward difference of the sampled positions
  (a robot with position sensors only, like the thesis's PUMA); the measured acceleration in
  ``JointState.qdd`` is the plant's acceleration just before the sample (torque of the previous
  period);
* an environment (a contact model) applies a wrench at the tool frame, evaluated at every
  integration stage; the controller reads it at the sample;
* payload changes at given times (rounded up to the next control sample) rebuild the plant
  model; initial-state errors come from ``q0``, ``qd0``.

Results are a :class:`~.result.SimResult` of plain numpy arrays.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from regdyn.model.spec import RobotSpec

from ..control.records import JointState
from . import c_engine
from .contact import ForceSensor
from .loop_inputs import (
    Environment,
    PayloadChange,
    SensorNoise,
    SimEngineError,
    SimInputError,
    _reference,
    _vec_or_scalar,
)
from .plant import PinocchioPlant
from .result import SimResult, run_result
from .trajectory import Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from ..control.base import Controller

__all__ = [
    "PayloadChange",
    "SensorNoise",
    "Environment",
    "simulate",
    "SimInputError",
    "SimEngineError",
]


def simulate(
    spec: RobotSpec | Any,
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
    environment: Environment | None = None,
    sensor: ForceSensor | None = None,
    engine: str = "auto",
) -> SimResult:
    """Run `controller` on the true plant of `spec` for ``0 <= t <= t_final``.

    Args:
        spec: robot spec with the TRUE parameters (a Pinocchio plant is built from it), or a
            plant (:class:`~.plant.Plant`: Pinocchio, MuJoCo).
        controller: has ``dt`` (control period, s) and ``step``.
        trajectory: ``t -> JointReference(q_des, qd_des, qdd_des)`` (each (n,): rad, rad/s,
            rad/s^2); a plain tuple ``(q_des, qd_des, qdd_des)`` is converted to one, after a
            shape check naming the entry; a task-space law's ``TaskReference`` is passed as is.
            The controller's ``step`` receives the record.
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
        environment: the environment's wrench on the tool, ``(q, qd) -> (6,)`` [f; m] in base
            axes (a contact model), evaluated at every integration stage; the controller reads
            its value at the sample as ``step``'s `wrench` (exact, or through `sensor`).
        sensor: the wrist force sensor between the environment and the controller (noise,
            bias, its own rate); None: an exact reading.
        engine: ``"python"`` (this loop), ``"c"`` (the same run in the robot's generated C,
            :mod:`.c_engine`: every law with a fused step, joint-space and chapter 3, on the
            spec's own plant (a spec, a PinocchioPlant or a RealisticPlant), with a Wall's
            environment and a ForceSensor) or ``"auto"``: C when supported, else Python with
            the reason in ``result.engine_reason``.

    Returns:
        SimResult at the control samples (N = t_final / dt + 1).

    Raises:
        SimInputError: a bad argument (named) or a bad trajectory sample (entry and time named).
        SimEngineError: engine="c" for a run the C loop does not support (the reason).
        FloatingPointError: the simulation diverged (the time named).
    """
    if engine not in ("auto", "python", "c"):
        raise SimInputError(f"engine: expected 'auto', 'python' or 'c', got {engine!r}")
    n = spec.n
    dt = float(controller.dt)
    if not (dt > 0 and math.isfinite(dt)):
        raise SimInputError(f"controller.dt: must be positive, got {dt}")
    if dt_sim is None:
        sub = max(2, math.ceil(dt / 1e-3 - 1e-9))
    else:
        if not dt_sim > 0:
            raise SimInputError(f"dt_sim: must be positive, got {dt_sim}")
        sub = round(dt / dt_sim)
        if sub < 1 or abs(sub * dt_sim - dt) > 1e-9 * dt:
            raise SimInputError(f"dt_sim: {dt_sim} s must divide the control period {dt} s")
    h = dt / sub
    if velocity not in ("measured", "difference"):
        raise SimInputError(f"velocity: expected 'measured' or 'difference', got {velocity!r}")
    if delay_samples < 0:
        raise SimInputError(f"delay_samples: must be >= 0, got {delay_samples}")
    try:
        t_end = float(t_final)
    except (TypeError, ValueError):
        raise SimInputError(f"t_final: expected a number of seconds, got {t_final!r}") from None
    if isinstance(t_final, (bool, str, bytes)) or not (math.isfinite(t_end) and t_end >= 0):
        raise SimInputError(f"t_final: expected a finite duration >= 0 s, got {t_final!r}")
    N = round(t_end / dt)
    limit = None if tau_limit is None else _vec_or_scalar("tau_limit", tau_limit, n)
    if limit is not None and np.any(limit <= 0):
        raise SimInputError(f"tau_limit: must be positive, got {limit}")
    rng = np.random.default_rng(seed)
    q_std = _vec_or_scalar("noise.q_std", noise.q_std, n) if noise else np.zeros(n)
    qd_std = _vec_or_scalar("noise.qd_std", noise.qd_std, n) if noise else np.zeros(n)

    own = isinstance(spec, RobotSpec)
    plant: Any = PinocchioPlant(spec, payload) if own else spec
    if not own and payload is not None:
        plant.set_payload(payload)
    spec = plant.spec
    encoders = getattr(plant, "read_encoders", None)
    changes = sorted(payload_changes, key=lambda c: c.t)
    qdes0 = _reference(trajectory(0.0), 0.0, n)[0]
    try:
        q = np.array(qdes0 if q0 is None else q0, dtype=float)
        qd = np.zeros(n) if qd0 is None else np.array(qd0, dtype=float)
    except (TypeError, ValueError):
        raise SimInputError(f"q0, qd0: expected numbers, shape ({n},)") from None
    if q.shape != (n,) or qd.shape != (n,):
        raise SimInputError(f"q0, qd0: expected shape ({n},)")
    for name, v in (("q0", q), ("qd0", qd)):
        if not np.isfinite(v).all():
            raise SimInputError(f"{name}: not finite ({v[~np.isfinite(v)][0]} at joint "
                                f"{int(np.flatnonzero(~np.isfinite(v))[0]) + 1})")  # fmt: skip
    plant.reset(q, qd)

    reason = "engine='python' asked for"
    if engine != "python":
        cplan, reason = c_engine.plan(
            spec if own else plant, controller, payload=payload, payload_changes=changes,
            environment=environment, sensor=sensor,
        )  # fmt: skip
        if cplan is not None:
            reason = c_engine.same_model(cplan, plant, environment)
        if reason and engine == "c":
            raise SimEngineError(f"engine='c': {reason}")
        if not reason:
            assert cplan is not None
            if not own:  # the plant object's payload at t = 0 (None: the spec's)
                payload = None if plant.payload is spec.payload else plant.payload
            return _run_c(
                cplan, controller, plant, trajectory, q, qd, N, dt, sub, h, limit, noise, rng,
                q_std, qd_std, velocity, delay_samples, payload, changes, environment, sensor,
            )  # fmt: skip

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
    wrench_hist = np.zeros((N + 1, 6))
    reading_hist = np.zeros((N + 1, 6))
    if sensor is not None:
        sensor.reset()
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
        # measurement: the plant's true state, then the sensors' view of it
        w_now: np.ndarray | None = None
        if environment is not None:
            w_now = np.asarray(environment(plant.q, plant.qd))
            q, qd, qdd_m = plant.sensors(tau_applied, w_now)
        else:  # a plant that models its own contacts reports them (MuJoCo)
            q, qd, qdd_m = plant.sensors(tau_applied)
            if hasattr(plant, "contact_wrench"):
                w_now = plant.contact_wrench()
        q_m = q + q_std * rng.standard_normal(n) if noise else q.copy()
        if encoders is not None:  # a plant with encoders (RealisticPlant) quantizes them
            q_m = encoders(q_m)
        if velocity == "difference":
            qd_m = qd.copy() if q_meas_prev is None else (q_m - q_meas_prev) / dt
        else:
            qd_m = qd + qd_std * rng.standard_normal(n) if noise else qd.copy()
        q_meas_prev = q_m
        desired = _reference(trajectory(t), t, n)
        q_des, qd_des, qdd_des = desired
        if adaptive:
            theta_hist[k] = controller.theta_hat  # type: ignore[attr-defined]
            p_hist[k] = controller.p_hat  # type: ignore[attr-defined]
        w_read = w_now if sensor is None or w_now is None else sensor.read(t, w_now)
        tau_cmd = np.asarray(controller.step(JointState(q_m, qd_m, qdd_m), desired, w_read))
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
        mass_hist[k] = getattr(plant, "payload_mass", 0.0)
        if w_now is not None:
            wrench_hist[k], reading_hist[k] = w_now, w_read
        if k == N:
            break
        for _ in range(sub):
            plant.step(tau_applied, h, environment)
        if not (np.isfinite(plant.q).all() and np.isfinite(plant.qd).all()):
            raise FloatingPointError(f"simulation diverged at t = {t + dt:.4f} s")
    wall = time.perf_counter() - t_start
    out.update(saturated=saturated, theta_hat=theta_hist, p_hat=p_hist, payload_mass=mass_hist)
    out.update(wrench=wrench_hist, wrench_meas=reading_hist)
    extra = {k: np.asarray(v) for k, v in getattr(controller, "log", {}).items()}
    shown = reason if engine == "auto" else ""
    return run_result(
        controller, dt, h, wall, out, extra=extra, engine="python", engine_reason=shown
    )


def _run_c(
    cplan: Any, controller: Any, plant: Any, trajectory: Trajectory, q: np.ndarray,
    qd: np.ndarray, N: int, dt: float, sub: int, h: float, limit: np.ndarray | None,
    noise: SensorNoise | None, rng: np.random.Generator, q_std: np.ndarray, qd_std: np.ndarray,
    velocity: str, delay_samples: int, payload: Any, changes: list[PayloadChange],
    environment: Any = None, sensor: ForceSensor | None = None,
) -> SimResult:  # fmt: skip
    """The run in C (:mod:`.c_engine`): the trajectory's samples, the noise (in this loop's
    order of draws) and the payload changes' samples evaluated here first."""
    n = plant.n
    ts = np.arange(N + 1) * dt  # k * dt, as the Python loop's t
    got: np.ndarray | None = None
    batch = getattr(trajectory, "samples", None)
    if callable(batch):  # the whole run in one call (trajectory.py); checked, else per sample
        try:
            got = np.array(batch(ts), dtype=float)
        except (TypeError, ValueError):
            got = None
        if got is not None and (got.shape != (3, N + 1, n) or not np.isfinite(got).all()):
            got = None
    if got is None:
        try:
            got = np.array([tuple(trajectory(float(t))) for t in ts], dtype=float)
            got = got.transpose(1, 0, 2) if got.shape == (N + 1, 3, n) else None
        except (TypeError, ValueError):
            got = None
    if got is None or not np.isfinite(got).all():  # let _reference name the sample
        got = np.zeros((3, N + 1, n))
        for k, t in enumerate(ts):
            got[:, k] = _reference(trajectory(float(t)), float(t), n)
    refs = got
    nq: np.ndarray | None = None
    nqd: np.ndarray | None = None
    if noise:
        z = rng.standard_normal((N + 1, n if velocity == "difference" else 2 * n))
        nq = q_std * z[:, :n]
        nqd = None if velocity == "difference" else qd_std * z[:, n:]
    at: list[tuple[int, Any]] = []
    for ch in changes:  # its first sample k: t <= k dt + 1e-12, where the Python loop applies it
        t = float(ch.t)
        k = max(0, math.ceil((t - 1e-12) / dt) - 2) if math.isfinite(t) else N + 1
        k = 0 if t == -math.inf else k  # NaN and +inf: never, as the loop's comparison
        while k <= N and not ch.t <= k * dt + 1e-12:
            k += 1
        if k <= N:
            at.append((k, ch.payload))
    return c_engine.run(
        cplan, controller, plant, (refs[0], refs[1], refs[2]), q=q, qd=qd, N=N, dt=dt,
        sub=sub, h=h, limit=limit, noise_q=nq, noise_qd=nqd, velocity=velocity,
        delay_samples=delay_samples, payload0=payload, change_samples=at,
        environment=environment, sensor=sensor,
    )  # fmt: skip
