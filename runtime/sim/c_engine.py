"""The closed-loop simulation in generated C (``simulate(..., engine="c")``).

The loop of :func:`~.loop.simulate` for the joint-space laws with a fused step (PD with gravity,
computed torque, Craig, Slotine-Li, modified Slotine-Li, quasi-computed torque), run by
``sim_run`` of the robot's control extension (``templates/c/ROBOT_control_pyext.c.jinja``):
zero-order hold, delay, torque limits, noise, backward-difference velocity and RK4 sub-steps on
the generated forward dynamics ``<robot>_qdd_eval`` (called through its address in the dynamics
library) with the plant's TRUE theta, the payload a body of theta, switched at the sample the
Python loop changes it. Everything random or Python-side (noise, the trajectory) is evaluated in
NumPy before, in the Python loop's order, so both engines compute the same run.

:func:`plan` says whether a run can go to C (and why not); :func:`run` runs it in blocks of
samples, so that KeyboardInterrupt still stops a long run between blocks.
"""

from __future__ import annotations

import ctypes
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from regdyn.model.parameters import body_slice, body_theta16, theta16
from regdyn.model.spec import RobotSpec

from ..pin_model import _payload_fields
from .result import SimResult

if TYPE_CHECKING:  # pragma: no cover
    from .plant import PinocchioPlant

__all__ = ["CPlan", "plan", "run", "BLOCK"]

#: samples per call into C (between two calls Python handles signals)
BLOCK = 1000

#: the laws whose whole state is the estimate the fused step advances (class -> step names)
_LAWS = {
    "PDGravity": ("pd_gravity",),
    "ComputedTorque": ("computed_torque",),
    "Craig": ("craig",),
    "SlotineLi": ("slotine_li",),
    "ModifiedSlotineLi": ("modified_slotine_li",),
    "QuasiComputedTorque": ("quasi_computed_torque",),
}
_OPT_NOISE_Q, _OPT_NOISE_QD, _OPT_DIFF, _OPT_LIMIT = 1, 2, 4, 8


@dataclass
class CPlan:
    """What :func:`run` needs: the extension, the law's index, the FD's address, the thetas."""

    ext: Any
    law: int
    fd: int
    theta0: np.ndarray
    fd_lib: Any  # keeps the ctypes handle (and so the address) alive
    model: Any  # the controller's generated robot


def _theta_of(spec: RobotSpec, payload: Any, r: int) -> np.ndarray:
    """The plant's theta (r,): the spec's, the payload body replaced by `payload` (None: the
    spec's payload)."""
    th = theta16(spec)
    if payload is not None:
        th = th.copy()
        th[body_slice(spec.n)] = body_theta16(*_payload_fields(payload))
    return th


def plan(
    spec: Any,
    controller: Any,
    *,
    payload: Any,
    payload_changes: Any,
    environment: Any,
    sensor: Any,
) -> tuple[CPlan | None, str]:
    """(plan, "") when this run can go to C, else (None, the reason, one line)."""
    if not isinstance(spec, RobotSpec):
        return None, (
            f"the plant is a {type(spec).__name__}, not the spec's own rigid model (the C loop "
            "integrates the generated forward dynamics)"
        )
    if environment is not None or sensor is not None:
        return None, "an environment (contact) or force sensor is not in the C loop yet"
    f = getattr(controller, "_fused", None)
    name = type(controller).__name__
    if f is None:
        return None, f"{name} has no fused step (fused=True on a generated robot)"
    if f.name not in _LAWS.get(name, ()):
        return None, f"{name}'s fused step {f.name!r} is not in the C loop yet (joint-space laws)"
    if name == "Craig" and getattr(controller, "qdd_source", "measured") != "measured":
        return None, "Craig with qdd_source='filtered' (its filter state) is not in the C loop"
    if getattr(controller, "log", None):
        return None, f"{name} logs signals the C loop does not write"
    model = f.model
    ext = model.control_extension()
    laws = tuple(getattr(ext, "sim_laws", ()))
    if f.name not in laws or not hasattr(ext, "sim_run"):
        return None, f"{model.name}'s control extension has no C loop (regenerate the robot)"
    fd_entry = model.manifest.get("functions", {}).get("qdd")
    lib_path = getattr(model, "library", None)
    if fd_entry is None or lib_path is None:
        return None, f"{model.name} has no compiled forward dynamics qdd"
    r = int(np.size(model.theta))
    if spec.n != model.n:
        return None, f"the spec has {spec.n} joints, the controller's model {model.n}"
    th = theta16(spec)
    if th.size != r:
        return None, (
            f"the spec's theta has {th.size} entries, {model.name}'s generated model {r} "
            "(a payload body in one and not the other)"
        )
    if (payload is not None or payload_changes) and spec.payload is None:
        return None, "payload changes need a robot generated with a payload body"
    th = _theta_of(spec, payload, r)  # the plant at t = 0
    lib = ctypes.CDLL(str(lib_path))
    addr = ctypes.cast(getattr(lib, f"{fd_entry['c_name']}_eval"), ctypes.c_void_p).value
    return CPlan(ext, laws.index(f.name), int(addr or 0), th, lib, model), ""


def same_model(plan_: CPlan, plant: PinocchioPlant) -> str:
    """"" when the generated forward dynamics with the plant's theta equal the Pinocchio plant's
    at three seeded states (relative 1e-9: the same kinematics and layout), else the reason."""
    rng = np.random.default_rng(12345)
    th, model = plan_.theta0, plan_.model
    for _ in range(3):
        q, qd, tau = rng.uniform(-1.0, 1.0, size=(3, plant.n))
        a, b = model.qdd(q, qd, tau, th), plant.qdd(q, qd, tau)
        if not np.all(np.abs(a - b) <= 1e-9 * max(1.0, float(np.abs(b).max()))):
            return (
                f"the generated forward dynamics of {model.name} differ from this spec's plant "
                "(another kinematics or parameter layout)"
            )
    return ""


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
) -> SimResult:
    """The run in C; the arguments as :func:`~.loop.simulate` prepared them (references and
    scaled noise per sample, the payload at t = 0 (None: the spec's), payload changes as
    (first sample, payload)).

    Raises:
        FloatingPointError: the simulation diverged (the time named), as the Python engine.
        ValueError, numpy.linalg.LinAlgError: the step refused a sample (named by the fused
            step's own explanation).
    """
    n = plant.n
    f = controller._fused
    spec = plant.spec
    r_th = int(np.size(plan_.theta0))
    # plant thetas per sample, and the payload mass the Python engine logs
    thetas = [_theta_of(spec, payload0, r_th)]
    mass = np.zeros(N + 1)
    tidx = np.zeros(N + 1)
    masses = [plant.payload_mass]
    starts = [0]
    for k, pl in change_samples:
        plant.set_payload(pl)
        thetas.append(_theta_of(spec, pl, r_th))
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
    state = np.zeros(4 * n + 2)
    state[:n], state[n : 2 * n] = q, qd
    ring = np.zeros(max(1, delay_samples) * n)
    out = np.empty((N + 1, 6 * n))
    sat = np.zeros((N + 1, n))
    th_hist = np.empty((N + 1, r))
    thetas_a = np.ascontiguousarray(np.stack(thetas))
    gains = tuple(np.ascontiguousarray(g, dtype=float) for g in f.gains)
    adapt = tuple(np.ascontiguousarray(a, dtype=float) for a in f.adapt)
    t0 = time.perf_counter()
    k = 0
    while k <= N:
        k1 = min(N + 1, k + BLOCK)
        res = plan_.ext.sim_run(
            plan_.law, plan_.fd, k, k1, N, sub, h, dt, opts, delay_samples, state, ring, th,
            gains, adapt, ref, noise, thetas_a, tidx, lim, out, sat, th_hist,
        )  # fmt: skip
        if res is None:  # an argument the C declined: a bug of this module, not of the user
            raise RuntimeError("sim_run declined its arguments")
        status, k = res
        if status == 1:  # let the fused step name the problem
            o = out[k]
            live = [o[2 * n : 3 * n], o[3 * n : 4 * n]]
            if "qdd" in f.names:
                live.append(plant.qdd(o[:n], o[n : 2 * n], state[2 * n : 3 * n]))
            live += [q_des[k], qd_des[k], qdd_des[k]]
            args = (*live, *gains, th, *adapt) if adaptive else (*live, *gains)
            f.explain(tuple(args))
            raise ValueError(f"{f.where}: refused sample {k} (t = {k * dt:g} s)")
        if status == 2:
            raise FloatingPointError(f"simulation diverged at t = {(k + 1) * dt:.4f} s")
        if status == 3:
            raise FloatingPointError(f"forward dynamics failed at t = {k * dt:.4f} s")
    wall = time.perf_counter() - t0
    if adaptive:
        controller._th = th  # the estimate after the run, as the Python loop leaves it
    q_o, qd_o, q_m, qd_m, tau_cmd, tau = (out[:, i * n : (i + 1) * n].copy() for i in range(6))
    if adaptive:
        upd = controller._fupd
        if upd.index is not None:
            p_hist = th_hist[:, upd.index].copy()
        else:  # FusedUpdate.p_of for every sample at once
            p_hist = (th_hist - upd.offset) @ np.asarray(upd._pinv).T
    else:
        th_hist, p_hist = np.zeros((N + 1, 0)), np.zeros((N + 1, 0))
    unknowns = getattr(controller, "unknowns", None)
    return SimResult(
        t=np.arange(N + 1) * dt,
        q_des=np.array(q_des),
        qd_des=np.array(qd_des),
        qdd_des=np.array(qdd_des),
        saturated=sat != 0.0,
        theta_hat=th_hist,
        p_hat=p_hist,
        payload_mass=mass,
        wrench=np.zeros((N + 1, 6)),
        wrench_meas=np.zeros((N + 1, 6)),
        extra={},
        dt_control=dt,
        dt_sim=h,
        wall_time=wall,
        controller=type(controller).__name__,
        p_names=tuple(unknowns.names) if unknowns is not None else (),
        engine="c",
        q=q_o,
        qd=qd_o,
        q_meas=q_m,
        qd_meas=qd_m,
        tau_cmd=tau_cmd,
        tau=tau,
    )
