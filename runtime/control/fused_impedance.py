"""The chapter 3 laws on their generated fused steps (``<robot>_control.h``): Hogan's law
(``step_impedance``, ``step_impedance_mobility``) behind ``ConventionalImpedance(...,
fused=True)``, Algorithm 3.1 (``step_algorithm31``, ``step_algorithm31_fixed``) behind
``Algorithm31(..., fused=True)`` and Algorithm 3.2 (``step_algorithm32``,
``step_algorithm32_modified``) behind ``Algorithm32(..., fused=True)``.

In C, per sample: the TIRT (3.8) sample x_t, xd_t, xdd_t from its state ``[z; zd]`` and the
reading, and its exact step to the next sample (``Phi_t``, ``Gam_t`` of :class:`~.target.TIRT`),
the task rows' J (rows ``task.index`` of the generated 6 x n J), J^-1, x, xd, Jdot qd (or
Jdot), the errors, the reference signals, the regressor, the torque and the Euler step of the
update: the arithmetic of the NumPy ``step`` of each law. In Python: the wrench check, the log
(x, x_t, e, ed, s or gamma come back from C), the TIRT state (``ctrl.tirt.z``, written back) and
the singular-Jacobian check: the step returns ``cond = |J|_F |J^-1|_F``, and wherever that is
not clearly below ``1 / task.tol`` (or the outputs are not finite) :meth:`TaskSpace.inverse`
decides on the NumPy J exactly as the NumPy law does, raising
:class:`~.task.SingularJacobianError`, so a singular J never yields a torque (and nothing is
logged or advanced).

Supported: square tasks (m = n rows of ``x, y, z, rx, ry, rz``, any order, position and
rotation-vector rows, any ``R_ref``) on a robot of ``regdyn.load`` with n <= 6; the task must be
built on the controller's own model. Anything else is refused at construction (ValueError naming
the argument); the NumPy law (``fused=False``) keeps working for it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .fused import FusedStep
from .records import JointState, TaskReference

__all__ = [
    "fuse_impedance",
    "step_impedance",
    "fuse_algorithm31",
    "step_algorithm31",
    "fuse_algorithm32",
    "step_algorithm32",
]

#: the per-sample arguments of each family's steps, in C order
LIVE_IMP = ("q", "qd", "x_v", "xd_v", "xdd_v", "z_t", "F_hat")
LIVE_A31 = ("q", "qd", "qdd", "x_v", "xd_v", "xdd_v", "z_t", "F_hat", "theta_hat")
LIVE_A32 = (*LIVE_IMP, "theta_hat")
#: C's cond and NumPy's differ by about n cond eps (two inverses of J): within that of the
#: threshold NumPy decides, so the verdict is the NumPy law's
_REL = 1e-9
_PER_COND = 1e-13


def _check_task(ctrl: Any) -> dict[str, np.ndarray]:
    """The task constants of every chapter 3 step, or ValueError (square, own model)."""
    task, model, n = ctrl.task, ctrl.model, ctrl.n
    if task.m != n:
        raise ValueError(
            f"task: fused=True needs a square task, m = n = {n} rows (J^-1 in C), got rows "
            f"{task.rows}; use fused=False"
        )
    if task.model is not model:
        raise ValueError(
            "task: built on another model than `model`; the fused step evaluates the tool frame "
            "of `model` (build the TaskSpace on it, or use fused=False)"
        )
    S = np.eye(6)[task.index]  # (n, 6) row selection, exact in C (products with 0 and 1)
    imp, tirt = ctrl.imp, ctrl.tirt  # (3.3) with the NumPy law's own M^-1, and the TIRT's step
    return {"S_task": S, "R_ref": task.R_ref, "M_inv": imp.M_inv, "B_imp": imp.B,
            "K_imp": imp.K, "Phi_t": tirt.Phi, "Gam_t": tirt.Gam}  # fmt: skip


def fuse_impedance(ctrl: Any) -> None:
    """Bind ``ctrl`` (a :class:`~.impedance.ConventionalImpedance`) to ``step_impedance``
    (``form="regressor"``) or ``step_impedance_mobility``; ValueError as
    :func:`fuse_algorithm32`."""
    name = "impedance" if ctrl.form == "regressor" else "impedance_mobility"
    consts = {**_check_task(ctrl), "theta": ctrl.theta}
    ctrl._fuse(ctrl.model, name, LIVE_IMP, consts)


def fuse_algorithm31(ctrl: Any) -> None:
    """Bind ``ctrl`` (an :class:`~.impedance.Algorithm31`) to ``step_algorithm31`` (or, with
    ``fixed_theta``, ``step_algorithm31_fixed``); ValueError as :func:`fuse_algorithm32`."""
    gains = _check_task(ctrl)
    gains.update(psi_c=ctrl.psi, Q_spr=ctrl.Q_spr, delta=ctrl.delta, margin=ctrl.margin)
    name = "algorithm31"
    if ctrl.fixed_theta is not None:
        name, gains["theta_fixed"] = "algorithm31_fixed", ctrl.fixed_theta
    ctrl._fuse_adaptive(name, LIVE_A31, gains)


def fuse_algorithm32(ctrl: Any) -> None:
    """Bind ``ctrl`` (an :class:`~.impedance.Algorithm32`) to its generated step.

    Raises:
        ValueError: the task is not square (m != n), is built on another model, or the robot
            has no such step (not a generated robot with the C extension, n > 6, no unknowns).
    """
    gains = {**_check_task(ctrl), "Psi_s": ctrl.Psi, "K_d": ctrl.K_d}
    name = "algorithm32" if ctrl.regressor == "slotine_li" else "algorithm32_modified"
    ctrl._fuse_adaptive(name, LIVE_A32, gains)


def _explain(ctrl: Any, f: FusedStep, args: tuple) -> Any:
    """The call declined: name a bad argument, or refuse a singular J as the NumPy law does."""
    try:
        return f.explain(args)
    except (ValueError, np.linalg.LinAlgError) as exc:
        if isinstance(exc, ValueError) and "non-finite output" not in str(exc):
            raise  # a bad argument, named
        q = np.asarray(args[0], dtype=float)
        ctrl.task.inverse(ctrl.task.J(q), q)  # a singular J first, as the NumPy laws check it
        raise


def _call(ctrl: Any, f: FusedStep, args: tuple) -> Any:
    """The step's outputs; the task J refused where NumPy's ``TaskSpace.inverse`` refuses it
    (cond, the last output, not clearly below ``1 / task.tol``)."""
    r = f.fn(*args)
    if r is None:
        r = _explain(ctrl, f, args)
    task = ctrl.task
    c = float(r[-1][0])
    if not c * task.tol < 1.0 - _REL - _PER_COND * c:  # at or near singular: NumPy decides
        q = np.asarray(args[0], dtype=float)
        task.inverse(task.J(q), q)
    return r


def _record(ctrl: Any, F: np.ndarray, **logged: Any) -> None:
    """The sample in the controller's log, as its NumPy law logs it: F_ext and the step's
    logged outputs."""
    log = ctrl.log
    log["F_ext"].append(F)
    for k, v in logged.items():
        log[k].append(v)


def step_impedance(
    ctrl: Any, f: FusedStep, state: JointState, desired: TaskReference, F: np.ndarray
) -> np.ndarray:
    """One sample of Hogan's law on the fused step: torque (n,) N m; log and TIRT as
    :meth:`~.impedance.ConventionalImpedance.step`. ``F``: (m,) F_ext on the task rows (N)."""
    tirt = ctrl.tirt
    args = (state.q, state.qd, desired.x, desired.xd, desired.xdd, tirt.z, F, *f.gains)
    tau, x, x_t, tirt.z, _ = _call(ctrl, f, args)
    _record(ctrl, F, x=x, x_t=x_t)
    return tau


def step_algorithm31(
    ctrl: Any, f: FusedStep, state: JointState, desired: TaskReference, F: np.ndarray
) -> np.ndarray:
    """One sample of Algorithm 3.1 on the fused step: torque (n,) N m; estimate, log, TIRT
    advance as :meth:`~.impedance.Algorithm31.step`. ``F``: (m,) F_ext on the task rows (N)."""
    if state.qdd is None:
        raise ValueError("qdd: Algorithm 3.1's update (3.19) needs the measured acceleration")
    tirt = ctrl.tirt
    args: tuple[Any, ...] = (state.q, state.qd, state.qdd, desired.x, desired.xd, desired.xdd)
    args = (*args, tirt.z, F, *f.gains, ctrl._th, *f.adapt)
    tau, th, x, x_t, e, ed, gamma, z, _ = _call(ctrl, f, args)
    _record(ctrl, F, x=x, x_t=x_t, e=e, ed=ed, gamma=float(gamma[0]))
    ctrl._th, tirt.z = th, z
    return tau


def step_algorithm32(
    ctrl: Any, f: FusedStep, state: JointState, desired: TaskReference, F: np.ndarray
) -> np.ndarray:
    """One sample of Algorithm 3.2 on the fused step: torque (n,) N m; estimate, log, TIRT
    advance as :meth:`~.impedance.Algorithm32.step`. ``F``: (m,) F_ext on the task rows (N)."""
    tirt = ctrl.tirt
    args = (state.q, state.qd, desired.x, desired.xd, desired.xdd, tirt.z, F, *f.gains)
    tau, th, x, x_t, e, ed, s, z, _ = _call(ctrl, f, (*args, ctrl._th, *f.adapt))
    _record(ctrl, F, x=x, x_t=x_t, e=e, ed=ed, s=s)
    ctrl._th, tirt.z = th, z
    return tau
