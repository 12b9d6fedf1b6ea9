"""The fused control steps: one C function ``<robot>_step_<name>`` per control law (chapter 2's
laws, Hogan's law and Algorithms 3.1 and 3.2 of chapter 3), law and update in one function. The
derivation (``derive/control.py``), the manifest, the templates and the controllers' ``fused=True``
all read this table; sizes are the symbols of :mod:`regdyn.model.functions` (``n``, ``r``, ...).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "Arg", "CHECK_POSITIVE", "CHECK_SPD", "NATURAL_LAWS", "STEP_ARGS", "Step", "STEPS",
    "step_by_name",
]  # fmt: skip
__all__ += ["composite_state_layout"]

#: the rules a generated step checks on its gain arguments (the rule of the Python classes,
#: :func:`regdyn.runtime.control.gains.gain_matrix`): the marker ends the argument's doc, the
#: templates emit the check where they read it, and a step refuses a bad gain by returning
#: the argument's 1-based position, nothing written
CHECK_SPD = "[checked: symmetric positive definite]"
CHECK_POSITIVE = "[checked: every entry > 0]"


@dataclass(frozen=True)
class Arg:
    """An argument of a fused control step: its shape (size symbols), unit and meaning."""

    name: str
    shape: tuple[str | int, str | int]
    doc: str


_ARGS: tuple[Arg, ...] = (
    Arg("q", ("n", 1), "measured joint positions, rad (m)"),
    Arg("qd", ("n", 1), "measured joint velocities, rad/s (m/s)"),
    Arg("qdd", ("n", 1), "measured (or filtered) joint accelerations, rad/s^2 (m/s^2)"),
    Arg("q_des", ("n", 1), "desired joint positions, rad (m)"),
    Arg("qd_des", ("n", 1), "desired joint velocities, rad/s (m/s)"),
    Arg("qdd_des", ("n", 1), "desired joint accelerations, rad/s^2 (m/s^2)"),
    Arg("Kp", ("n", "n"), f"position gain (N m/rad or 1/s^2) {CHECK_SPD}"),
    Arg("Kv", ("n", "n"), f"velocity gain (N m s/rad or 1/s) {CHECK_SPD}"),
    Arg("kp", ("n", 1), f"diagonal of the position gain Kp, 1/s^2 {CHECK_POSITIVE}"),
    Arg("kv", ("n", 1), f"diagonal of the velocity gain Kv, 1/s {CHECK_POSITIVE}"),
    Arg(
        "psi",
        ("n", 1),
        f"diagonal of the error filter Psi (1.20), 1/s, 0 < psi_j < kv_j {CHECK_POSITIVE} "
        "(psi_j < kv_j: checked by the Python class only)",
    ),
    Arg("Lambda", ("n", "n"), f"reference gain Lambda (1.32), 1/s {CHECK_SPD}"),
    Arg("K", ("n", "n"), f"feedback gain K on s, N m s/rad {CHECK_SPD}"),
    Arg(
        "lam",
        (1, 1),
        f"scalar lambda of Lambda = lam I, K = lam H_hat (2.116), 1/s {CHECK_POSITIVE}",
    ),
    Arg("theta", ("r", 1), "parameters used by the law, thesis layout (2.97), SI units"),
    Arg("theta_hat", ("r", 1), "current estimate, thesis layout (2.97), SI units"),
    Arg(
        "Gamma_u",
        ("r_u", "r_u"),
        "adaptation gain (symmetric, positive semidefinite) in the coordinates theta_u of the "
        "spec's unknown entries (2.40): Gamma_u = P_u Gamma P_u^T for theta_hat = offset + P "
        "p_hat; a zero row keeps that entry fixed",
    ),
    Arg("theta_u_min", ("r_u", 1), "lower bounds of the updated theta_u (-inf: none)"),
    Arg("theta_u_max", ("r_u", 1), "upper bounds of the updated theta_u (+inf: none)"),
    Arg("dt", (1, 1), f"sample time, s (the update is one explicit Euler step) {CHECK_POSITIVE}"),
    Arg(
        "gamma_b",
        ("b_u", 1),
        "natural adaptation gain per block of theta_u (regdyn.model.natural_blocks: a body with "
        "its 10 inertial parameters unknown, a friction or armature entry), in theta's order; "
        "0 keeps the block fixed (>= 0: checked by the Python class only)",
    ),
    # chapter 3: square task (m = n rows of the tool frame, so J is n x n)
    Arg(
        "z_t",
        ("2n", 1),
        "TIRT state [z; zd] = [x_t - x_v; xd_t - xd_v] (3.8) at this sample (zero at the start)",
    ),
    Arg(
        "Phi_t",
        ("2n", "2n"),
        "TIRT transition over one sample: the [z; zd] block of expm(A dt), A = [[0, I, 0], "
        "[-M^-1 K, -M^-1 B, -M^-1], [0, 0, 0]] on [z; zd; F_hat] (regdyn: TIRT(imp, dt).Phi)",
    ),
    Arg(
        "Gam_t",
        ("2n", "n"),
        "TIRT input over one sample, F_hat held: the [z; zd] x F block of the same expm "
        "(regdyn: TIRT(imp, dt).Gam)",
    ),
    Arg(
        "F_hat",
        ("n", 1),
        "F_ext on the task rows: the force the tool exerts on the environment (minus the "
        "sensor's reading of the environment's wrench on the tool), N (N m)",
    ),
    Arg(
        "S_task",
        ("n", 6),
        "task-row selection: row k is the unit row picking task row k out of the tool "
        "frame's [x, y, z, rx, ry, rz] (J's rows [v; w])",
    ),
    Arg("R_ref", (3, 3), "reference orientation of the rotation-vector rows rx, ry, rz"),
    Arg("Psi_s", ("n", "n"), f"error filter Psi_s (3.30), 1/s {CHECK_SPD}"),
    Arg("K_d", ("n", "n"), f"task-space damping K_d (3.32), N s/m (N m s/rad) {CHECK_SPD}"),
    # Hogan's law (3.5)-(3.7) and Algorithm 3.1: the virtual trajectory and the target impedance
    Arg("x_v", ("n", 1), "virtual trajectory x_v (3.3) on the task rows, m (rad)"),
    Arg("xd_v", ("n", 1), "virtual velocity xd_v on the task rows, m/s (rad/s)"),
    Arg("xdd_v", ("n", 1), "virtual acceleration xdd_v on the task rows, m/s^2 (rad/s^2)"),
    Arg("M_inv", ("n", "n"), "inverse target inertia M^-1 of (3.3), 1/kg (1/(kg m^2))"),
    Arg("B_imp", ("n", "n"), "target damping B of (3.3), N s/m (N m s/rad)"),
    Arg("K_imp", ("n", "n"), "target stiffness K of (3.3), N/m (N m/rad)"),
    Arg("psi_c", ("n", 1), "diagonal of Psi_c (3.14), 1/s, 0 < psi_j < b_n,j = B_jj / M_jj"),
    Arg(
        "Q_spr",
        ("2n", "2n"),
        "Q of the SPR filters (Appendix B) on X = [e_1, ed_1, ..., e_m, ed_m] (alpha = X^T Q X "
        "of (3.25))",
    ),
    Arg("delta", (1, 1), "bound delta of the force noise (3.21), N; 0 switches F_c off"),
    Arg("margin", (1, 1), "gamma's factor over its bound (3.25), > 1"),
    Arg(
        "theta_fixed",
        ("r", 1),
        "fixed parameters of H_x_hat^-1 in the update (Remark 2 of Algorithm 3.1), thesis "
        "layout (2.97)",
    ),
)
_ARGS += (  # the composite law (Slotine & Li 1989) on (2.108)-(2.115): regdyn CompositeSlotineLi
    Arg("R_w", ("n", 1), "weights R of the prediction error, (rad/s) / (N m)^2, >= 0 (0: off)"),
    Arg(
        "filt",
        (5, 1),
        "prediction filter lam_f / (s + lam_f): [lam_f (1/s), Tustin a, Tustin b, exp(-lam_f dt), "
        "1 - exp(-lam_f dt)] (regdyn.runtime.filtered's coefficients)",
    ),
    Arg(
        "forget",
        (2, 1),
        "[beta0 (1/s), k0]: forgetting rate and bound of the gain's Frobenius norm",
    ),
    Arg(
        "P_u",
        ("r_u", "r_u"),
        "the adapted directions in theta_u: theta_u = offset_u + P_u p, zero columns after the "
        "p's (the identity when p are the spec's unknown entries)",
    ),
    Arg(
        "z_c",
        ("n_zc", 1),
        "the law's state at this sample (regdyn.model.steps.composite_state_layout: started flag, "
        "the filters of W and Y_beta, tau_f, the last torque, the gain G); pass z_c_next back",
    ),
)
STEP_ARGS: dict[str, Arg] = {a.name: a for a in _ARGS}


def composite_state_layout(n: int, r_u: int) -> dict[str, tuple[int, int]]:
    """The composite step's state vector z_c: name -> (offset, size), column-major blocks.

    ``started`` (1: the filters hold a sample), then per filter its last input and its state:
    the known part ``W theta_k`` and ``Y_beta theta_k`` (n each; theta_k: theta_hat with the
    unknown entries zeroed), the unknown columns ``W_u``, ``Y_beta,u`` (n x r_u each), the
    filtered torque ``tau_f`` and the last torque (n), then the gain G in the adapted
    coordinates p (p x p, zero-padded to r_u x r_u).
    """
    blocks = [("started", 1), ("wk", n), ("wk_f", n), ("bk", n), ("bk_f", n)]
    blocks += [("Wu", n * r_u), ("Wu_f", n * r_u), ("Bu", n * r_u), ("Bu_f", n * r_u)]
    blocks += [("tau_f", n), ("tau_prev", n), ("G", r_u * r_u)]
    out, off = {}, 0
    for name, size in blocks:
        out[name] = (off, size)
        off += size
    out["size"] = (0, off)
    return out


_ADAPT = ("theta_hat", "Gamma_u", "theta_u_min", "theta_u_max", "dt")
_NATURAL = ("theta_hat", "gamma_b", "dt")  # geometry="natural": gains per block, no bounds
_TAU = ("tau", ("n", 1), "joint torque to apply over the next sample, N m (N)")
_NEXT = (
    "theta_hat_next",
    ("r", 1),
    "estimate for the next sample: theta_u entries advanced, clipped to the bounds; the other "
    "entries copied",
)


_X = (
    "x",
    ("n", 1),
    "task coordinates L(q) (orientation rows: rotation vector of R_ref^T R), m (rad)",
)
_X_T = ("x_t", ("n", 1), "TIRT sample x_t = x_v + z (3.8) on the task rows, m (rad)")
_Z_NEXT = (
    "z_t_next",
    ("2n", 1),
    "TIRT state of the next sample, Phi_t z_t + Gam_t F_hat (F_hat held over the sample)",
)
_COND = (
    "cond",
    (1, 1),
    "Frobenius condition number |J| |J^-1| of the task Jacobian (singular: not finite "
    "or huge; the caller refuses the sample, as regdyn's TaskSpace.inverse does)",
)
_E = (
    ("e", ("n", 1), "task error x - x_t, m (rad)"),
    ("ed", ("n", 1), "task velocity error J qd - xd_t, m/s (rad/s)"),
)
#: every chapter 3 step: state, virtual trajectory, TIRT state, reading, task, target impedance
_TASK_IN: tuple[str, ...] = ("q", "qd", "x_v", "xd_v", "xdd_v", "z_t", "F_hat", "S_task")
_TASK_IN += ("R_ref", "M_inv", "B_imp", "K_imp", "Phi_t", "Gam_t")
_IMP_IN = (*_TASK_IN, "theta")
_IMP_OUT = (_TAU, _X, _X_T, _Z_NEXT, _COND)
_A31_IN = (*_TASK_IN[:2], "qdd", *_TASK_IN[2:], "psi_c", "Q_spr", "delta", "margin")
_A31_OUT = (
    _TAU,
    _NEXT,
    _X,
    _X_T,
    *_E,
    ("gamma", (1, 1), "gain gamma of F_c (3.22), from (3.25); 0 when delta = 0 or e* = 0"),
    _Z_NEXT,
    _COND,
)
_A32_IN = (*_TASK_IN, "Psi_s", "K_d", *_ADAPT)
_A32_OUT = (
    _TAU,
    _NEXT,
    _X,
    _X_T,
    *_E,
    ("s", ("n", 1), "s = ed + Psi_s e (3.30), m/s (rad/s)"),
    _Z_NEXT,
    _COND,
)


@dataclass(frozen=True)
class Step:
    """One fused control step: ``<robot>_step_<name>`` in C, ``step_<name>`` in the extension.

    Attributes:
        name: short name; law: the controller class of :mod:`regdyn.runtime.control` it fuses.
        inputs: argument names (keys of :data:`STEP_ARGS`), in C order.
        outputs: (name, shape, doc) per output, in C order.
        doc: one line naming the thesis equations; adaptive: has an update.
        task: a square task-space law (m = n task rows of the 6 x n tool-frame J): emitted for
            robots with n <= 6 only.
    """

    name: str
    law: str
    inputs: tuple[str, ...]
    outputs: tuple[tuple[str, tuple[str | int, str | int], str], ...]
    doc: str
    task: bool = False

    @property
    def adaptive(self) -> bool:
        return any(o[0] == _NEXT[0] for o in self.outputs)


STEPS: tuple[Step, ...] = (
    Step(
        "pd_gravity", "PDGravity", ("q", "qd", "q_des", "qd_des", "Kp", "Kv", "theta"),
        (_TAU,), "PD with gravity compensation (1.8): tau = Kp e + Kv de + g(q), e = q_des - q",
    ),
    Step(
        "computed_torque", "ComputedTorque",
        ("q", "qd", "q_des", "qd_des", "qdd_des", "Kp", "Kv", "theta"), (_TAU,),
        "computed torque (1.9)-(1.11) as (3.6): tau = Y(q, qd, qdd_des + Kv de + Kp e) theta",
    ),
    Step(
        "craig", "Craig",
        ("q", "qd", "qdd", "q_des", "qd_des", "qdd_des", "kp", "kv", "psi", *_ADAPT),
        (_TAU, _NEXT),
        "Craig's adaptive law (1.15), (1.20), (1.30): tau = Y(q, qd, qdd_star) theta_hat; "
        "theta_u += dt Gamma_u Y_u(q, qd, qdd)^T H_hat(q)^-1 (de + Psi e)",
    ),
    Step(
        "slotine_li", "SlotineLi",
        ("q", "qd", "q_des", "qd_des", "qdd_des", "Lambda", "K", *_ADAPT),
        (_TAU, _NEXT),
        "Slotine-Li (1.32)-(1.35): tau = Y_sl(q, qd, qd_r, qdd_r) theta_hat - K s; "
        "theta_u -= dt Gamma_u Y_sl,u^T s",
    ),
    Step(
        "modified_slotine_li", "ModifiedSlotineLi",
        ("q", "qd", "q_des", "qd_des", "qdd_des", "Lambda", "K", *_ADAPT), (_TAU, _NEXT),
        "modified Slotine-Li (2.108)-(2.115): tau = Y(q, qd, qdd_r) theta_hat - K s; "
        "theta_u -= dt Gamma_u Y_u(q, qd, qdd_r)^T s",
    ),
    Step(
        "quasi_computed_torque", "QuasiComputedTorque",
        ("q", "qd", "q_des", "qd_des", "qdd_des", "lam", *_ADAPT), (_TAU, _NEXT),
        "quasi-computed torque (2.116)-(2.119): tau = Y(q, qd, qdd_des - 2 lam dq_tilde - lam^2 "
        "q_tilde) theta_hat; theta_u -= dt Gamma_u Y_u^T (dq_tilde + lam q_tilde)",
    ),
    Step(
        "algorithm32", "Algorithm32", _A32_IN, _A32_OUT,
        "adaptive impedance control, Algorithm 3.2 (3.29)-(3.36), regressor='slotine_li': "
        "tau = Y_sl(q, qd, qd_r, qdd_r) theta_hat - J^T K_d s + J^T F_hat, qd_r = J^-1 xd_r, "
        "qdd_r = J^-1 (xdd_r - Jdot qd_r); theta_u -= dt Gamma_u Y_sl,u^T J^-1 s (3.33)",
        task=True,
    ),
    Step(
        "algorithm32_modified", "Algorithm32", _A32_IN, _A32_OUT,
        "adaptive impedance control, Algorithm 3.2 (3.29)-(3.36), regressor='modified' (the "
        "printed (3.36)): tau = Y(q, qd, J^-1 (xdd_r - Jdot qd)) theta_hat - J^T K_d s + "
        "J^T F_hat; theta_u -= dt Gamma_u Y_u^T J^-1 s (3.33)",
        task=True,
    ),
    Step(
        "impedance", "ConventionalImpedance", _IMP_IN, _IMP_OUT,
        "Hogan's impedance control, form='regressor' (3.6) with the corrected (3.7): tau = "
        "Y(q, qd, J^-1 (xdd* - Jdot qd)) theta + J^T F_hat, xdd* = xdd_v + M^-1 (K (x_v - x) + "
        "B (xd_v - xd) - F_hat)",
        task=True,
    ),
    Step(
        "impedance_mobility", "ConventionalImpedance", _IMP_IN, _IMP_OUT,
        "Hogan's impedance control, form='mobility' (3.5): tau = J^T {W^-1 [M^-1 (K (x_v - x) + "
        "B (xd_v - xd)) + xdd_v + J H^-1 (C qd + g + f) - Jdot qd] + (I - W^-1 M^-1) F_hat}, "
        "W = J H^-1 J^T",
        task=True,
    ),
    Step(
        "algorithm31", "Algorithm31", (*_A31_IN, *_ADAPT), _A31_OUT,
        "adaptive impedance control, Algorithm 3.1 (3.9)-(3.26): tau = Y(q, qd, qdd*) theta_hat "
        "+ J^T F_hat - (gamma / 2) H_hat J^-1 e*, e* = ed + Psi_c e; theta_u -= dt Gamma_u "
        "Y_u(q, qd, qdd)^T H_hat^-1 J^T e* (3.19)",
        task=True,
    ),
    Step(
        "algorithm31_fixed", "Algorithm31", (*_A31_IN, "theta_fixed", *_ADAPT), _A31_OUT,
        "Algorithm 3.1 with Remark 2: as algorithm31, with H_x_hat^-1 of the update (3.19) at "
        "the fixed parameters theta_fixed",
        task=True,
    ),
)  # fmt: skip


def _natural(st: Step) -> Step:
    """`st` with geometry="natural": the update one exponential-map step per block of theta_u
    (the pseudo-inertia's cone, Lee, Kwon & Park 2018; regdyn.runtime.control.natural) in place
    of the Euler step and the clipping."""
    inputs = st.inputs[: st.inputs.index("theta_hat")] + _NATURAL
    outputs = tuple(_NEXT_NATURAL if o[0] == _NEXT[0] else o for o in st.outputs)
    doc = st.doc.split("; theta_u")[0] + (
        "; per block S of theta_u (a body's pseudo-inertia, a joint entry): "
        "S+ = L expm(dt gamma_b L^T G L) L^T, S = L L^T, G the Euclidean gradient on S"
    )
    return Step(f"{st.name}_natural", st.law, inputs, outputs, doc, st.task)


_NEXT_NATURAL = (
    _NEXT[0],
    _NEXT[1],
    "estimate for the next sample: each block of theta_u advanced by one exponential-map step "
    "(a body's pseudo-inertia stays positive definite, a joint entry positive); the other "
    "entries copied",
)
#: the laws with a natural fused step (their Euclidean steps' natural variants)
NATURAL_LAWS: tuple[str, ...] = ("craig", "slotine_li", "modified_slotine_li")
NATURAL_LAWS += ("quasi_computed_torque", "algorithm31", "algorithm31_fixed", "algorithm32")
NATURAL_LAWS += ("algorithm32_modified",)
STEPS += tuple(_natural(st) for st in STEPS if st.name in NATURAL_LAWS)
STEPS += (
    Step(
        "composite_slotine_li", "CompositeSlotineLi",
        ("q", "qd", "q_des", "qd_des", "qdd_des", "Lambda", "K", "R_w", "filt", "forget",
         "P_u", "theta_hat", "z_c", "theta_u_min", "theta_u_max", "dt"),
        (_TAU, _NEXT, ("z_c_next", ("n_zc", 1), "the law's state for the next sample")),
        "composite modified Slotine-Li (Slotine & Li 1989 on (2.108)-(2.115)): tau = Y(q, qd, "
        "qdd_r) theta_hat - K s; e = Y_f theta_hat - tau_f, Y_f = lam_f (W - W_f) + Y_beta_f; "
        "G^-1 <- (1 - dt beta) G^-1 + dt (Y_f,u P_u)^T R (Y_f,u P_u), beta = beta0 max(0, 1 - "
        "|G|_F / k0), in covariance form (L = R^1/2 Y_f,u P_u, a = 1 - dt beta): G <- (G - G L^T "
        "(a/dt I + L G L^T)^-1 L G) / a; "
        "theta_u -= dt P_u G P_u^T (Y_u^T s + Y_f,u^T R e)",
    ),
)  # fmt: skip


def step_by_name(name: str) -> Step:
    for st in STEPS:
        if st.name == name:
            return st
    raise KeyError(f"no fused step {name!r} (known: {', '.join(st.name for st in STEPS)})")
