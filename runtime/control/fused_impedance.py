"""The chapter 3 laws on their generated fused steps (``<robot>_control.h``): Hogan's law
(``step_impedance``, ``step_impedance_mobility``) behind ``ConventionalImpedance(...,
fused=True)``, Algorithm 3.1 (``step_algorithm31``, ``step_algorithm31_fixed``) behind
``Algorithm31(..., fused=True)`` and Algorithm 3.2 (``step_algorithm32``,
``step_algorithm32_modified``) behind ``Algorithm32(..., fused=True)``.

In C, per sample: the task rows' J (rows ``task.index`` of the generated 6 x n J), J^-1, x, xd,
Jdot qd (or Jdot), the errors, the reference signals, the regressor, the torque and the Euler
step of the update: the arithmetic of the NumPy ``step`` of each law. In Python, what is stateful
or branchy: the TIRT (3.8) (its sample goes in, its advance stays NumPy), the log (x, e, ed, s or
gamma come back from C) and the singular-Jacobian check: the step returns ``cond = |J|_F
|J^-1|_F``, and wherever that is not clearly below ``1 / task.tol`` (or the outputs are not
finite) :meth:`TaskSpace.inverse` decides on the NumPy J exactly as the NumPy law does, raising
:class:`~.task.SingularJacobianError`, so a singular J never yields a torque.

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
LIVE_IMP = ("q", "qd", "x_v", "xd_v", "xdd_v", "F_hat")
LIVE_A31 = ("q", "qd", "qdd", "x_v", "xd_v", "xdd_v", "x_t", "xd_t", "F_hat", "theta_hat")
LIVE_A32 = ("q", "qd", "x_t", "xd_t", "xdd_t", "F_hat", "theta_hat")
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
    return {"S_task": S, "R_ref": task.R_ref}


def _impedance_consts(imp: Any) -> dict[str, np.ndarray]:
    """The target impedance (3.3) as the steps take it: M^-1 (the NumPy law's own), B, K."""
    return {"M_inv": imp.M_inv, "B_imp": imp.B, "K_imp": imp.K}


def fuse_impedance(ctrl: Any) -> None:
    """Bind ``ctrl`` (a :class:`~.impedance.ConventionalImpedance`) to ``step_impedance``
    (``form="regressor"``) or ``step_impedance_mobility``; ValueError as
    :func:`fuse_algorithm32`."""
    name = "impedance" if ctrl.form == "regressor" else "impedance_mobility"
    consts = {**_check_task(ctrl), **_impedance_consts(ctrl.imp), "theta": ctrl.theta}
    ctrl._fuse(ctrl.model, name, LIVE_IMP, consts)


def fuse_algorithm31(ctrl: Any) -> None:
    """Bind ``ctrl`` (an :class:`~.impedance.Algorithm31`) to ``step_algorithm31`` (or, with
    ``fixed_theta``, ``step_algorithm31_fixed``); ValueError as :func:`fuse_algorithm32`."""
    gains = {**_check_task(ctrl), **_impedance_consts(ctrl.imp)}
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


def step_impedance(
    ctrl: Any, f: FusedStep, state: JointState, desired: TaskReference, F: np.ndarray
) -> np.ndarray:
    """One sample of Hogan's law on the fused step: torque (n,) N m; log and TIRT as
    :meth:`~.impedance.ConventionalImpedance.step`. ``F``: (m,) F_ext on the task rows (N)."""
    args = (state.q, state.qd, desired.x, desired.xd, desired.xdd, F, *f.gains)
    tau, x, _ = _call(ctrl, f, args)
    log = ctrl.log
    log["x"].append(x)
    log["x_t"].append(ctrl.tirt.at(desired, F).x)
    log["F_ext"].append(F)
    ctrl.tirt.advance(F)
    return tau


def step_algorithm31(
    ctrl: Any, f: FusedStep, state: JointState, desired: TaskReference, F: np.ndarray
) -> np.ndarray:
    """One sample of Algorithm 3.1 on the fused step: torque (n,) N m; estimate, log, TIRT
    advance as :meth:`~.impedance.Algorithm31.step`. ``F``: (m,) F_ext on the task rows (N)."""
    if state.qdd is None:
        raise ValueError("qdd: Algorithm 3.1's update (3.19) needs the measured acceleration")
    ref_t = ctrl.tirt.at(desired, F)
    args = (state.q, state.qd, state.qdd, desired.x, desired.xd, desired.xdd, ref_t.x, ref_t.xd)
    args = (*args, F, *f.gains, ctrl._th, *f.adapt)
    tau, th, x, e, ed, gamma, _ = _call(ctrl, f, args)
    log = ctrl.log
    log["x"].append(x)
    log["x_t"].append(ref_t.x)
    log["F_ext"].append(F)
    log["e"].append(e)
    log["ed"].append(ed)
    log["gamma"].append(float(gamma[0]))
    ctrl._th = th
    ctrl.tirt.advance(F)
    return tau


def step_algorithm32(
    ctrl: Any, f: FusedStep, state: JointState, desired: TaskReference, F: np.ndarray
) -> np.ndarray:
    """One sample of Algorithm 3.2 on the fused step: torque (n,) N m; estimate, log, TIRT
    advance as :meth:`~.impedance.Algorithm32.step`. ``F``: (m,) F_ext on the task rows (N)."""
    ref_t = ctrl.tirt.at(desired, F)
    args = (state.q, state.qd, ref_t.x, ref_t.xd, ref_t.xdd, F, *f.gains, ctrl._th, *f.adapt)
    tau, th, x, e, ed, s, _ = _call(ctrl, f, args)
    log = ctrl.log
    log["x"].append(x)
    log["x_t"].append(ref_t.x)
    log["F_ext"].append(F)
    log["e"].append(e)
    log["ed"].append(ed)
    log["s"].append(s)
    ctrl._th = th
    ctrl.tirt.advance(F)
    return tau
