"""The fused control steps (table :data:`regdyn.model.steps.STEPS`) as CasADi functions.

Each law of chapter 2 (and Hogan's law, Algorithms 3.1 and 3.2 of chapter 3) becomes one SX
function of the measured state, the desired sample, the gains, the estimate and the sample time:
the torque and, for the adaptive laws, the estimate of the next sample, with the regressor
inlined, so that one CSE pass covers the regressor, the torque and the update. The arithmetic is
that of :mod:`regdyn.runtime.control` term by term (same errors, same reference signals, the same
explicit Euler step and clipping), which is what lets a test hold the two to 1e-12.

An adaptive step is an MX graph of two SX functions: the law's part (torque, outputs and the
gradient on theta_u), shared by the law's Euclidean step and its ``<law>_natural`` twin, then
the robot's one update function of that geometry (:func:`euclidean_update`,
:func:`.control_natural.update_function`): CasADi's C holds each body once and calls it. The
composite law's step is an MX graph of its own (:mod:`.control_composite`).

The unknowns map is a constant of the function: the update acts on the spec's unknown entries
theta_u (2.40) (the manifest's ``unknown.u_columns``) through ``Gamma_u = P_u Gamma P_u^T``;
every other entry of theta_hat is copied.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from importlib import import_module

import casadi as ca

from regdyn.model import functions as table
from regdyn.model import steps as step_table

from .control_natural import MAX_LOG_STEP, compose, natural_update, update_function

__all__ = ["step_functions", "euclidean_update", "natural_update", "MAX_LOG_STEP"]

Fn = dict[str, ca.Function]
Expr = dict[str, ca.SX]


#: a step's inputs that only its estimate update reads (not its law part)
UPDATE_ARGS = ("Gamma_u", "theta_u_min", "theta_u_max", "gamma_b", "dt")


def _update(a: Expr, Yu: ca.SX, v: ca.SX, sign: int, u_columns: Sequence[int]) -> ca.SX:
    """The law's side of its estimate update: ``sign Yu^T v`` (sign +1: (1.30); -1: (1.35),
    (2.112), (2.117)) goes to ``a["g"]``, the input of the robot's update functions
    (:func:`euclidean_update`, :func:`.control_natural.update_function`); theta_hat is
    returned as the placeholder of theta_hat_next."""
    grad = ca.mtimes(Yu.T, v)
    a["g"] = grad if sign > 0 else -grad
    return a["theta_hat"]


def euclidean_update(robot: str, sizes: dict[str, int], u_columns: Sequence[int]) -> ca.Function:
    """``<robot>_update(theta_hat, g, Gamma_u, theta_u_min, theta_u_max, dt) ->
    theta_hat_next``: theta_u <- clip(theta_u + dt Gamma_u g) (g: the law's ``sign *
    gradient``), one Euler step clipped as the NumPy laws clip; every other entry copied."""
    r, ru = sizes["r"], len(u_columns)
    a = {"theta_hat": ca.SX.sym("theta_hat", r), "g": ca.SX.sym("g", ru)}
    a["Gamma_u"] = ca.SX.sym("Gamma_u", ru, ru)
    a["theta_u_min"], a["theta_u_max"] = ca.SX.sym("theta_u_min", ru), ca.SX.sym("theta_u_max", ru)
    a["dt"] = ca.SX.sym("dt")
    th = a["theta_hat"]
    inc = a["dt"] * ca.mtimes(a["Gamma_u"], a["g"])
    out = ca.SX(th)
    for k, j in enumerate(u_columns):
        out[j] = ca.fmin(ca.fmax(th[j] + inc[k], a["theta_u_min"][k]), a["theta_u_max"][k])
    return ca.Function(
        f"{robot}_update", list(a.values()), [ca.densify(out)], list(a), ["theta_hat_next"],
        {"cse": True},
    )  # fmt: skip


def _pd_gravity(f: Fn, a: Expr, u: Sequence[int]) -> list[ca.SX]:
    """(1.8) tau = Kp e + Kv de + g(q, theta)."""
    e, de = a["q_des"] - a["q"], a["qd_des"] - a["qd"]
    return [ca.mtimes(a["Kp"], e) + ca.mtimes(a["Kv"], de) + f["g"](a["q"], a["theta"])]


def _computed_torque(f: Fn, a: Expr, u: Sequence[int]) -> list[ca.SX]:
    """(1.9)-(1.11) tau = Y(q, qd, qdd_star) theta, qdd_star = qdd_des + Kv de + Kp e."""
    e, de = a["q_des"] - a["q"], a["qd_des"] - a["qd"]
    qdd_star = a["qdd_des"] + ca.mtimes(a["Kv"], de) + ca.mtimes(a["Kp"], e)
    return [ca.mtimes(f["Y"](a["q"], a["qd"], qdd_star), a["theta"])]


def _craig(f: Fn, a: Expr, u: Sequence[int]) -> list[ca.SX]:
    """(1.15), (1.20), (1.30): the update uses the measured qdd and H_hat(q)^-1 e1."""
    q, qd, th = a["q"], a["qd"], a["theta_hat"]
    e, de = a["q_des"] - q, a["qd_des"] - qd
    qdd_star = a["qdd_des"] + a["kv"] * de + a["kp"] * e
    tau = ca.mtimes(f["Y"](q, qd, qdd_star), th)
    e1 = de + a["psi"] * e
    w = ca.solve(f["H"](q, th), e1)  # a singular H_hat gives non-finite values: checked above C
    Yu = f["Y"](q, qd, a["qdd"])[:, list(u)]
    return [tau, _update(a, Yu, w, +1, u)]


def _reference(a: Expr) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """(1.32), (1.36): q_tilde, dq_tilde, qdd_r, s with Lambda applied as a matrix."""
    q_tilde, dq_tilde = a["q"] - a["q_des"], a["qd"] - a["qd_des"]
    lq = ca.mtimes(a["Lambda"], q_tilde)
    qdd_r = a["qdd_des"] - ca.mtimes(a["Lambda"], dq_tilde)
    return q_tilde, lq, qdd_r, dq_tilde + lq


def _slotine_li(f: Fn, a: Expr, u: Sequence[int]) -> list[ca.SX]:
    """(1.34), (1.35) with the Slotine-Li regressor Y_sl(q, qd, qd_r, qdd_r)."""
    _, lq, qdd_r, s = _reference(a)
    qd_r = a["qd_des"] - lq
    Y = f["Y_sl"](a["q"], a["qd"], qd_r, qdd_r)
    tau = ca.mtimes(Y, a["theta_hat"]) - ca.mtimes(a["K"], s)
    return [tau, _update(a, Y[:, list(u)], s, -1, u)]


def _modified_slotine_li(f: Fn, a: Expr, u: Sequence[int]) -> list[ca.SX]:
    """(2.111), (2.112), (2.115) with the plain regressor Y(q, qd, qdd_r)."""
    _, _, qdd_r, s = _reference(a)
    Y = f["Y"](a["q"], a["qd"], qdd_r)
    tau = ca.mtimes(Y, a["theta_hat"]) - ca.mtimes(a["K"], s)
    return [tau, _update(a, Y[:, list(u)], s, -1, u)]


def _quasi_computed_torque(f: Fn, a: Expr, u: Sequence[int]) -> list[ca.SX]:
    """(2.116)-(2.119): qdd_star = qdd_des - 2 lam dq_tilde - lam^2 q_tilde."""
    lam = a["lam"]
    q_tilde, dq_tilde = a["q"] - a["q_des"], a["qd"] - a["qd_des"]
    s = dq_tilde + lam * q_tilde
    qdd_star = a["qdd_des"] - (2.0 * lam) * dq_tilde - (lam * lam) * q_tilde
    Y = f["Y"](a["q"], a["qd"], qdd_star)
    return [ca.mtimes(Y, a["theta_hat"]), _update(a, Y[:, list(u)], s, -1, u)]


def _rotvec(R: ca.SX) -> ca.SX:
    """Rotation vector of R (3, 3) as regdyn.runtime.control.task's ``rotation_vector``: the
    small-angle branch (a < 1e-12: v / 2) by ``if_else``, whose C is a ternary, so the other
    branch's 0/0 never reaches the result."""
    c = ca.fmax(-1.0, ca.fmin(1.0, (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0))
    a = ca.acos(c)
    v = ca.vertcat(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
    return ca.if_else(a < 1e-12, 0.5 * v, a / (2.0 * ca.sin(a)) * v)


def _task(f: Fn, a: Expr) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """(3.2) on the task rows ``S_task`` of the tool frame: x = L(q), xd = J qd, J, J^-1
    (square: ``ca.solve``), as ``TaskSpace.state``."""
    q, S = a["q"], a["S_task"]
    T = f["fk"](q)
    full = ca.vertcat(T[0:3, 3], _rotvec(ca.mtimes(a["R_ref"].T, T[0:3, 0:3])))
    J = ca.mtimes(S, f["J"](q))
    Ji = ca.solve(J, ca.SX.eye(J.shape[0]))
    return ca.mtimes(S, full), ca.mtimes(J, a["qd"]), J, Ji


def _tirt(a: Expr) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """(3.8) as ``TIRT.at`` and ``TIRT.advance``: x_t, xd_t, xdd_t from the state [z; zd] and
    the reading, and the next state ``Phi_t [z; zd] + Gam_t F_hat``."""
    m = a["x_v"].shape[0]
    z, zd, F = a["z_t"][:m], a["z_t"][m:], a["F_hat"]
    zdd = ca.mtimes(a["M_inv"], -F - ca.mtimes(a["B_imp"], zd) - ca.mtimes(a["K_imp"], z))
    nxt = ca.mtimes(a["Phi_t"], a["z_t"]) + ca.mtimes(a["Gam_t"], F)
    return a["x_v"] + z, a["xd_v"] + zd, a["xdd_v"] + zdd, nxt


def _algorithm32(f: Fn, a: Expr, u: Sequence[int], modified: bool) -> list[ca.SX]:
    """Algorithm 3.2 (3.29)-(3.36) as ``Algorithm32.step``: e, s, xd_r, xdd_r, qd_r, the torque
    with Y_sl(q, qd, qd_r, qdd_r) (or, modified, the printed Y(q, qd, J^-1 (xdd_r - Jdot qd))),
    the Euler step of (3.33) with Y_s^T s = Y^T J^-1 s; plus x, e, ed, s and cond(J) for the
    caller's log and singularity check, the TIRT sample and its next state."""
    q, qd, Psi, S = a["q"], a["qd"], a["Psi_s"], a["S_task"]
    x, xd, J, Ji = _task(f, a)
    x_t, xd_t, xdd_t, z_next = _tirt(a)
    e, ed = x - x_t, xd - xd_t
    s = ed + ca.mtimes(Psi, e)  # (3.30)
    xd_r = xd_t - ca.mtimes(Psi, e)  # (3.31)
    xdd_r = xdd_t - ca.mtimes(Psi, ed)
    qd_r = ca.mtimes(Ji, xd_r)
    if modified:  # the printed (3.36)
        jdqd = ca.mtimes(S, f["Jdot_qd"](q, qd))
        Y = f["Y"](q, qd, ca.mtimes(Ji, xdd_r - jdqd))
    else:
        qdd_r = ca.mtimes(Ji, xdd_r - ca.mtimes(ca.mtimes(S, f["Jdot"](q, qd)), qd_r))
        Y = f["Y_sl"](q, qd, qd_r, qdd_r)
    tau = ca.mtimes(Y, a["theta_hat"]) - ca.mtimes(J.T, ca.mtimes(a["K_d"], s))
    tau = tau + ca.mtimes(J.T, a["F_hat"])  # (3.36)
    nxt = _update(a, Y[:, list(u)], ca.mtimes(Ji, s), -1, u)  # (3.33)
    cond = ca.norm_fro(J) * ca.norm_fro(Ji)
    return [tau, nxt, x, x_t, e, ed, s, z_next, cond]


def _xdd_star(a: Expr, x: ca.SX, xd: ca.SX) -> ca.SX:
    """(3.3) solved for the acceleration: xdd_v + M^-1 (K (x_v - x) + B (xd_v - xd) - F_hat),
    as ``TargetImpedance.xdd_star``."""
    force = ca.mtimes(a["K_imp"], a["x_v"] - x) + ca.mtimes(a["B_imp"], a["xd_v"] - xd)
    return a["xdd_v"] + ca.mtimes(a["M_inv"], force - a["F_hat"])


def _impedance(f: Fn, a: Expr, u: Sequence[int], mobility: bool) -> list[ca.SX]:
    """Hogan's law as ``ConventionalImpedance.step``: (3.6) with the corrected (3.7)
    (``- M Jdot qd``), or the mobility form (3.5); plus x, the TIRT sample x_t and its next
    state (logged; the law does not use them) and cond(J) for the caller."""
    q, qd, th, F, S = a["q"], a["qd"], a["theta"], a["F_hat"], a["S_task"]
    x, xd, J, Ji = _task(f, a)
    x_t, _, _, z_next = _tirt(a)  # reported, not used by the law
    jdqd = ca.mtimes(S, f["Jdot_qd"](q, qd))
    cond = ca.norm_fro(J) * ca.norm_fro(Ji)
    if not mobility:
        qdd_star = ca.mtimes(Ji, _xdd_star(a, x, xd) - jdqd)
        tau = ca.mtimes(f["Y"](q, qd, qdd_star), th) + ca.mtimes(J.T, F)
        return [tau, x, x_t, z_next, cond]
    H = f["H"](q, th)
    h = f["tau"](q, qd, ca.SX.zeros(q.shape), th)  # C qd + g + f
    W = ca.mtimes(J, ca.solve(H, J.T))
    W_inv = ca.solve(W, ca.SX.eye(W.shape[0]))
    force = ca.mtimes(a["K_imp"], a["x_v"] - x) + ca.mtimes(a["B_imp"], a["xd_v"] - xd)
    acc = ca.mtimes(a["M_inv"], force) + a["xdd_v"]
    acc = acc + ca.mtimes(J, ca.solve(H, h)) - jdqd
    eye = ca.SX.eye(W.shape[0])
    wrench = ca.mtimes(W_inv, acc) + ca.mtimes(eye - ca.mtimes(W_inv, a["M_inv"]), F)
    return [ca.mtimes(J.T, wrench), x, x_t, z_next, cond]


def _algorithm31(f: Fn, a: Expr, u: Sequence[int], fixed: bool) -> list[ca.SX]:
    """Algorithm 3.1 (3.9)-(3.26) as ``Algorithm31.step``: e* (3.14), gamma (3.25), J^T F_c
    = -(gamma / 2) H_hat J^-1 e* (3.22), the torque (3.9)-(3.10) and the Euler step of (3.19)
    with Y(q, qd, qdd) at the measured acceleration and H_x_hat^-1 e* = J H_hat^-1 J^T e* (at
    ``theta_fixed`` with Remark 2); plus x, x_t, e, ed, gamma, the TIRT's next state and
    cond(J) for the caller."""
    q, qd, th, F, S = a["q"], a["qd"], a["theta_hat"], a["F_hat"], a["S_task"]
    x, xd, J, Ji = _task(f, a)
    x_t, xd_t, _, z_next = _tirt(a)
    jdqd = ca.mtimes(S, f["Jdot_qd"](q, qd))
    e, ed = x - x_t, xd - xd_t
    e_star = ed + a["psi_c"] * e  # (3.14)
    H_hat = f["H"](q, th)
    Jt_e = ca.mtimes(J.T, e_star)
    Hi_Jt_e = ca.solve(H_hat, Jt_e)
    beta = ca.norm_2(e_star)
    X = ca.vec(ca.horzcat(e, ed).T)  # [e_1, ed_1, ..., e_m, ed_m]
    alpha = ca.mtimes(X.T, ca.mtimes(a["Q_spr"], X))
    mu = ca.norm_2(ca.mtimes(J, Hi_Jt_e))  # |H_x_hat^-1 e*|
    bound = (2.0 * mu * a["delta"] - alpha) / (beta * beta)
    # C's ternary: the untaken 0/0 at e* = 0 never reaches gamma
    gamma = ca.if_else(
        ca.logic_and(a["delta"] > 0, beta > 0), a["margin"] * ca.fmax(0.0, bound), 0.0
    )
    Jt_Fc = -0.5 * gamma * ca.mtimes(H_hat, ca.mtimes(Ji, e_star))  # (3.22)
    qdd_star = ca.mtimes(Ji, _xdd_star(a, x, xd) - jdqd)  # (3.10)
    tau = ca.mtimes(f["Y"](q, qd, qdd_star), th) + ca.mtimes(J.T, F) + Jt_Fc  # (3.9)
    if fixed:  # Remark 2
        Hi_Jt_e = ca.solve(f["H"](q, a["theta_fixed"]), Jt_e)
    Yu = f["Y"](q, qd, a["qdd"])[:, list(u)]
    nxt = _update(a, Yu, Hi_Jt_e, -1, u)  # (3.19)
    cond = ca.norm_fro(J) * ca.norm_fro(Ji)
    return [tau, nxt, x, x_t, e, ed, gamma, z_next, cond]


_BUILDERS: dict[str, Callable[[Fn, Expr, Sequence[int]], list[ca.SX]]] = {
    "pd_gravity": _pd_gravity,
    "computed_torque": _computed_torque,
    "craig": _craig,
    "slotine_li": _slotine_li,
    "modified_slotine_li": _modified_slotine_li,
    "quasi_computed_torque": _quasi_computed_torque,
    "algorithm32": lambda f, a, u: _algorithm32(f, a, u, modified=False),
    "algorithm32_modified": lambda f, a, u: _algorithm32(f, a, u, modified=True),
    "impedance": lambda f, a, u: _impedance(f, a, u, mobility=False),
    "impedance_mobility": lambda f, a, u: _impedance(f, a, u, mobility=True),
    "algorithm31": lambda f, a, u: _algorithm31(f, a, u, fixed=False),
    "algorithm31_fixed": lambda f, a, u: _algorithm31(f, a, u, fixed=True),
}


def step_functions(
    robot: str, fns: Fn, sizes: dict[str, int], u_columns: Sequence[int]
) -> dict[str, ca.Function]:
    """One CasADi Function ``<robot>_fused_<name>`` per fused step of the table.

    Args:
        robot: name. fns: the robot's table functions (``Y``, ``Y_sl``, ``H``, ``g`` are
            inlined). sizes: the size symbols (``n``, ``r``, ``r_u``, ...).
        u_columns: theta's unknown entries (2.40); without any, no adaptive step is emitted.
    """
    out: dict[str, ca.Function] = {}
    zc = step_table.composite_state_layout(sizes["n"], len(u_columns))["size"][1]
    sizes = {**sizes, "n_zc": zc}  # the composite law's state vector
    u = [int(j) for j in u_columns]
    updates: dict[str, ca.Function] = {}  # "gamma_b" (natural) / "Gamma_u": on first use
    laws: dict[str, ca.Function] = {}  # an adaptive law's part, shared by its two steps
    for st in step_table.STEPS:
        if (st.adaptive and not u_columns) or (st.task and sizes["n"] > 6):
            continue  # nothing to adapt; no square task of the 6-row tool frame
        if "gamma_b" in st.inputs and not sizes.get("b_u"):
            continue  # theta_u has no natural blocks (regdyn.model.natural_blocks)
        args = {}
        for nm in st.inputs:
            rows, cols = (table.resolve(v, sizes) for v in step_table.STEP_ARGS[nm].shape)
            args[nm] = ca.SX.sym(nm, rows, cols)
        law = st.name.removesuffix("_natural")  # the same law, another update
        name = f"{robot}_fused_{st.name}"  # CasADi's; the C wrapper is <robot>_step_<name>
        names = [o[0] for o in st.outputs]
        if law == "composite_slotine_li":  # an MX graph of its own (control_composite)
            composite = import_module(".control_composite", __package__)  # imports this one
            out[st.name] = composite.composite_step(name, fns, args, u)
            continue
        if "theta_hat_next" not in names:  # no estimate: one SX function
            res = _BUILDERS[law](fns, args, u)
            out[st.name] = ca.Function(
                name, list(args.values()), [ca.densify(r) for r in res], list(args), names,
                {"cse": True},
            )  # fmt: skip
            continue
        at = names.index("theta_hat_next")
        if law not in laws:
            part = {k: v for k, v in args.items() if k not in UPDATE_ARGS}
            a = dict(part)
            res = _BUILDERS[law](fns, a, u)
            res[at] = a["g"]
            laws[law] = ca.Function(
                f"{robot}_law_{law}", list(part.values()), [ca.densify(r) for r in res],
                list(part), [*names[:at], "g", *names[at + 1 :]], {"cse": True},
            )  # fmt: skip
        kind = "gamma_b" if "gamma_b" in args else "Gamma_u"
        if kind not in updates:
            make = update_function if kind == "gamma_b" else euclidean_update
            updates[kind] = make(robot, sizes, u)
        sparsity = {k: v.sparsity() for k, v in args.items()}
        out[st.name] = compose(name, sparsity, laws[law], updates[kind], at)
    return out
