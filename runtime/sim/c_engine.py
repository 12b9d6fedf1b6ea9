"""The closed-loop simulation in generated C (``simulate(..., engine="c")``).

The loop of :func:`~.loop.simulate` for every law with a fused step: the joint-space laws (PD
with gravity, computed torque, Craig (its filtered qdd too), Slotine-Li, modified Slotine-Li,
quasi-computed torque) and chapter 3's (Hogan's impedance in both forms, Algorithms 3.1 and 3.2
with their TIRT), run by ``sim_run`` of the robot's control extension
(``templates/c/ROBOT_control_pyext.c.jinja``): zero-order hold, delay, torque limits, noise,
backward-difference velocity and RK4 sub-steps on the generated forward dynamics
``<robot>_qdd_eval`` (called through its address in the dynamics library) with the plant's TRUE
theta, the payload a body of theta, switched at the sample the Python loop changes it; a
:class:`~.contact.Wall` at the tool frame (the generated ``fk`` and ``J``) at every RK4 stage,
a :class:`~.contact.ForceSensor` between it and the law, and a
:class:`~.realistic.RealisticPlant`'s imperfections (encoder quantization, amplifier lag,
Coulomb per direction with Stribeck, torque noise). Everything random or Python-side (noise,
the sensor's and the plant's torque noise, the trajectory) is evaluated in NumPy before, in the
Python loop's order, so both engines compute the same run. A chapter 3 law's log comes back in
``result.extra``; the controller's own log lists are not appended to (see :func:`_write_log`).

:func:`plan` (:mod:`.c_plan`) says whether a run can go to C (and why not); :func:`run` runs it
in blocks of samples, so that KeyboardInterrupt still stops a long run between blocks.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..control.fused_impedance import _explain as _explain_task
from .c_plan import _TASK, CPlan, _plant_theta, plan, same_model
from .contact import ForceSensor, WallEnvironment
from .plant import PinocchioPlant
from .result import SimResult, run_result

__all__ = ["CPlan", "plan", "same_model", "run", "BLOCK"]

#: samples per call into C (between two calls Python handles signals)
BLOCK = 1000

_OPT_NOISE_Q, _OPT_NOISE_QD, _OPT_DIFF, _OPT_LIMIT = 1, 2, 4, 8
_OPT_ENV, _OPT_SENSOR, _OPT_ACCEPT0, _OPT_QDD_FILTER = 16, 32, 64, 128
_OPT_REAL, _OPT_ENC, _OPT_TNOISE = 256, 512, 1024


def _sensor_draws(sensor: ForceSensor, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The samples where `sensor` takes a reading (1.0), its noise there (N + 1, 6) drawn from
    its own generator in the order ForceSensor.read draws it, and its next reading time."""
    sensor.reset()
    N1 = ts.size
    nxt = -np.inf
    if sensor.period > 0:
        fresh = np.zeros(N1)
        for k, t in enumerate(ts.tolist()):  # ForceSensor.read's comparison, sample by sample
            if t >= nxt - 1e-12:
                fresh[k] = 1.0
                nxt = t + sensor.period
    else:
        fresh = np.ones(N1)
    if not sensor.std.any():
        noise = np.zeros((N1, 6))
    elif sensor.period > 0:
        noise = np.zeros((N1, 6))
        sel = fresh != 0.0
        noise[sel] = sensor.std * sensor._rng.standard_normal((int(sel.sum()), 6))
    else:  # a reading at every sample
        noise = sensor.std * sensor._rng.standard_normal((N1, 6))
    return fresh, noise, nxt


def _log_split(f: Any) -> list[tuple[str, int]]:
    """The logged outputs of a chapter 3 step (name, size), in C order: what sim_run writes
    after F_ext in each log row."""
    steps = f.model.manifest["steps"][f.name]["outputs"]
    skip = ("tau", "theta_hat_next", "z_t_next", "cond")
    return [(str(o), int(r) * int(c)) for o, (r, c) in steps if o not in skip]


def run(
    plan_: CPlan,
    controller: Any,
    plant: PinocchioPlant,
    trajectory_samples: tuple[np.ndarray, np.ndarray, np.ndarray],
    *,
    q: np.ndarray,
    qd: np.ndarray,
    N: int,
    dt: float,
    sub: int,
    h: float,
    limit: np.ndarray | None,
    noise_q: np.ndarray | None,
    noise_qd: np.ndarray | None,
    velocity: str,
    delay_samples: int,
    payload0: Any,
    change_samples: list[tuple[int, Any]],
    environment: WallEnvironment | None = None,
    sensor: ForceSensor | None = None,
) -> SimResult:
    """The run in C; the arguments as :func:`~.loop.simulate` prepared them (references and
    scaled noise per sample, the payload at t = 0 (None: the spec's), payload changes as
    (first sample, payload)), the wall's environment and the force sensor.

    Raises:
        FloatingPointError: the simulation diverged (the time named), as the Python engine.
        ValueError, numpy.linalg.LinAlgError: the step refused a sample (named by the fused
            step's own explanation; a singular task J as
            :class:`~regdyn.runtime.control.task.SingularJacobianError`).
    """
    n = plant.n
    f = controller._fused
    spec = plant.spec
    name = type(controller).__name__
    task_law = name in _TASK
    r_th = int(np.size(plan_.theta0))
    # plant thetas per sample, and the payload mass the Python engine logs
    thetas = [_plant_theta(spec, payload0, r_th, plant)]
    mass = np.zeros(N + 1)
    tidx = np.zeros(N + 1)
    masses = [plant.payload_mass]
    starts = [0]
    for k, pl in change_samples:
        plant.set_payload(pl)
        thetas.append(_plant_theta(spec, pl, r_th, plant))
        masses.append(plant.payload_mass)
        starts.append(k)
    for i, k in enumerate(starts):
        tidx[k:] = i
        mass[k:] = masses[i]
    q_des, qd_des, qdd_des = trajectory_samples
    ref = np.ascontiguousarray(np.concatenate([q_des, qd_des, qdd_des], axis=1))
    # arrays the C writes whole (or reads only under its option bit) are left uninitialized
    noise = np.empty((N + 1, 2 * n)) if (noise_q is None and noise_qd is None) else (
        np.zeros((N + 1, 2 * n)))  # fmt: skip
    opts = 0
    if noise_q is not None:
        noise[:, :n] = noise_q
        opts |= _OPT_NOISE_Q
    if noise_qd is not None:
        noise[:, n:] = noise_qd
        opts |= _OPT_NOISE_QD
    if velocity == "difference":
        opts |= _OPT_DIFF
    if limit is not None:
        opts |= _OPT_LIMIT
    lim = np.ascontiguousarray(limit if limit is not None else np.zeros(n), dtype=float)
    adaptive = bool(getattr(controller, "adaptive", False))
    th = np.array(controller._th, dtype=float) if adaptive else np.zeros(1)
    r = th.size
    zc = getattr(controller, "_zc", None)  # a law state (composite): rides after theta_hat
    if zc is not None:
        th = np.concatenate([th, zc])
    state = np.zeros(4 * n + 2)
    state[:n], state[n : 2 * n] = q, qd
    ring = np.zeros(max(1, delay_samples) * n)
    out = np.empty((N + 1, 6 * n))
    sat = np.zeros((N + 1, n))
    th_hist = np.empty((N + 1, r))
    thetas_a = np.ascontiguousarray(np.stack(thetas))
    gains = tuple(np.ascontiguousarray(g, dtype=float) for g in f.gains)
    adapt = tuple(np.ascontiguousarray(a, dtype=float) for a in f.adapt)
    # contact, sensor, chapter 3 state (TIRT z, held reading), Craig's qdd filter
    wall = np.zeros(11)
    fresh, snoise, bias = np.zeros(N + 1), np.zeros((N + 1, 6)), np.zeros(6)
    nxt = -np.inf
    wrench = np.zeros((N + 1, 6))
    reading = np.zeros((N + 1, 6))
    if sensor is not None:
        sensor.reset()  # as the Python loop, also without an environment (never read then)
    if environment is not None:
        opts |= _OPT_ENV
        wall = np.ascontiguousarray(environment.wall.params())
        if sensor is not None:
            opts |= _OPT_SENSOR
            fresh, snoise, nxt = _sensor_draws(sensor, np.arange(N + 1) * dt)
            bias = np.ascontiguousarray(sensor.bias, dtype=float)
    aux = np.zeros(5 * n + 9)
    real, tnoise = np.zeros(3 * n + 6), np.zeros(1)
    if plan_.realistic:  # RealisticPlant: friction, amplifier, encoders, torque noise
        opts |= _OPT_REAL
        im = plant.imperfections  # type: ignore[attr-defined]
        T = float(im.amp_time_constant)
        if T > 0:
            a = np.exp(-h / T)  # as RealisticPlant.step computes them
            real[:4] = 1.0, T / h, 1 - a, a
        real[4:6] = im.stiction, im.stribeck_velocity
        real[6 : 6 + n] = plant.Fc_pos  # type: ignore[attr-defined]
        real[6 + n : 6 + 2 * n] = plant.Fc_neg  # type: ignore[attr-defined]
        res_ = plant.resolution  # type: ignore[attr-defined]
        if res_ is not None:
            opts |= _OPT_ENC
            real[6 + 2 * n :] = res_
        std = plant.noise_std  # type: ignore[attr-defined]
        if np.any(std > 0):  # drawn per integration step, in RealisticPlant.step's order
            opts |= _OPT_TNOISE
            z = plant.rng.standard_normal((N * sub, n))  # type: ignore[attr-defined]
            tnoise = np.ascontiguousarray(std * z)
        aux[4 * n + 9 :] = plant.tau_applied  # type: ignore[attr-defined]
    rows = np.zeros(n)
    tol = 1.0
    logged = _log_split(f) if task_law else []
    L = n + sum(sz for _, sz in logged) if task_law else 0
    log = np.empty((N + 1, L)) if task_law else np.zeros(1)
    if task_law:
        rows = np.asarray(controller.task.index, dtype=float)
        tol = float(controller.task.tol)
        aux[: 2 * n] = controller.tirt.z
    filtered = name == "Craig" and getattr(controller, "qdd_source", "measured") == "filtered"
    if filtered:
        opts |= _OPT_QDD_FILTER
        prev = getattr(controller, "_qd_prev", None)
        o = 2 * n + 6
        if prev is not None:
            aux[o : o + n], aux[o + 2 * n] = prev, 1.0
        aux[o + n : o + 2 * n] = controller._qdd_est
        aux[o + 2 * n + 1] = controller.dt / (controller.qdd_filter_tc + controller.dt)
        aux[o + 2 * n + 2] = controller.dt
    t0 = time.perf_counter()
    k = 0
    accept = 0
    while k <= N:
        k1 = min(N + 1, k + BLOCK)
        res = plan_.ext.sim_run(
            plan_.law, plan_.fd, k, k1, N, sub, h, dt, opts | accept, delay_samples, state, ring,
            th, gains, adapt, ref, noise, thetas_a, tidx, lim, out, sat, th_hist, wall,
            plan_.fk, plan_.J, fresh, snoise, bias, rows, tol, aux, log, wrench, reading, real,
            tnoise,
        )  # fmt: skip
        if res is None:  # an argument the C declined: a bug of this module, not of the user
            raise RuntimeError("sim_run declined its arguments")
        status, k = res
        accept = 0
        if status == 4:  # the task J near the threshold: NumPy's TaskSpace decides
            q_m = out[k, 2 * n : 3 * n]
            controller.task.inverse(controller.task.J(q_m), q_m)  # raises if singular
            accept = _OPT_ACCEPT0
            continue
        if status == 1:  # let the fused step name the problem
            _refused(plan_, controller, plant, f, out[k], state, aux, reading[k], wrench[k], th,
                     (q_des[k], qd_des[k], qdd_des[k]), thetas_a[int(tidx[k])], gains, adapt,
                     filtered)  # fmt: skip
            raise ValueError(f"{f.where}: refused sample {k} (t = {k * dt:g} s)")
        if status == 2:
            raise FloatingPointError(f"simulation diverged at t = {(k + 1) * dt:.4f} s")
        if status == 3:
            raise FloatingPointError(f"forward dynamics failed at t = {k * dt:.4f} s")
    wall_time = time.perf_counter() - t0
    plant.q, plant.qd = state[:n].copy(), state[n : 2 * n].copy()
    if plan_.realistic:
        plant.tau_applied = aux[4 * n + 9 :].copy()  # type: ignore[attr-defined]
    if adaptive:
        controller._th = th[:r].copy()  # the estimate after the run, as the Python loop leaves it
        if zc is not None:
            controller._zc = th[r:].copy()
    extra: dict[str, np.ndarray] = {}
    if task_law:
        controller.tirt.z = aux[: 2 * n].copy()
        extra = _write_log(controller, log, logged, n)
    if filtered:
        o = 2 * n + 6
        if aux[o + 2 * n] != 0.0:
            controller._qd_prev = aux[o : o + n].copy()
        controller._qdd_est = aux[o + n : o + 2 * n].copy()
    if sensor is not None and environment is not None:
        sensor._next, sensor._held = nxt, aux[2 * n : 2 * n + 6].copy()
    blocks = ("q", "qd", "q_meas", "qd_meas", "tau_cmd", "tau")  # out's column blocks of n
    arrays = {k: out[:, i * n : (i + 1) * n].copy() for i, k in enumerate(blocks)}
    if adaptive:
        upd = controller._fupd
        if upd.index is not None:
            p_hist = th_hist[:, upd.index].copy()
        else:  # FusedUpdate.p_of for every sample at once; einsum, not a BLAS matmul, whose
            # threads on a busy 2-core machine took 10-40 ms here against einsum's 0.3 ms
            p_hist = np.einsum("kr,pr->kp", th_hist - upd.offset, np.asarray(upd._pinv))
    else:
        th_hist, p_hist = np.zeros((N + 1, 0)), np.zeros((N + 1, 0))
    arrays.update(q_des=np.array(q_des), qd_des=np.array(qd_des), qdd_des=np.array(qdd_des))
    arrays.update(saturated=sat != 0.0, theta_hat=th_hist, p_hat=p_hist, payload_mass=mass)
    arrays.update(wrench=wrench, wrench_meas=reading)
    return run_result(controller, dt, h, wall_time, arrays, extra=extra, engine="c")


def _write_log(ctrl: Any, log: np.ndarray, logged: list[tuple[str, int]], n: int) -> dict:
    """``result.extra`` of a chapter 3 law as the Python engine makes it from the law's log
    (its earlier entries, then this run's F_ext and the step's logged outputs; gamma a float
    per sample). The controller's own log lists are left as they were: appending 40,000 rows
    per key as Python objects would cost more than the C run itself (~10 ms per key)."""
    cols: dict[str, np.ndarray] = {"F_ext": log[:, :n]}
    o = n
    for nm, sz in logged:
        cols[nm] = log[:, o] if nm == "gamma" else log[:, o : o + sz]
        o += sz
    extra = {}
    for key, lst in ctrl.log.items():
        new = cols[key]
        extra[key] = np.concatenate((np.asarray(lst).reshape(-1, *new.shape[1:]), new)) if (
            lst) else new.copy()  # fmt: skip
    return extra


def _refused(
    plan_: CPlan, ctrl: Any, plant: Any, f: Any, o: np.ndarray, state: np.ndarray, aux: np.ndarray,
    reading: np.ndarray, wrench: np.ndarray, th: np.ndarray, ref: tuple, theta: np.ndarray,
    gains: tuple, adapt: tuple, filtered: bool,
) -> None:  # fmt: skip
    """A sample was refused in C (`o` its outputs row): the fused step's own explanation raises
    the Python engine's error (a bad gain or argument, a singular H, a singular task J)."""
    n = ctrl.n if hasattr(ctrl, "n") else plan_.model.n
    model = plan_.model
    live: list[Any] = [o[2 * n : 3 * n], o[3 * n : 4 * n]]
    if "qdd" in f.names:
        if filtered:
            live.append(aux[3 * n + 6 : 4 * n + 6])
        else:
            q, qd, tau = o[:n], o[n : 2 * n], state[2 * n : 3 * n]
            ext = model.J(q).T @ wrench if wrench.any() else 0.0
            if plan_.realistic:  # RealisticPlant.qdd: less its Coulomb friction
                ext = ext - plant.coulomb(qd)
            live.append(model.qdd(q, qd, tau + ext, theta))
    if type(ctrl).__name__ in _TASK:
        F = -reading[ctrl.task.index]
        live += [*ref, aux[: 2 * n], F]
        args = (*live, *gains, th, *adapt) if "theta_hat" in f.names else (*live, *gains)
        _explain_task(ctrl, f, tuple(args))
        return
    live += list(ref)
    est = (th[: np.size(plan_.theta0)], th[np.size(plan_.theta0) :]) if "z_c" in f.names else (th,)
    args = (*live, *gains, *est, *adapt) if "theta_hat" in f.names else (*live, *gains)
    f.explain(tuple(args))
