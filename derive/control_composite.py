"""The fused step of the composite law (regdyn.runtime.control.composite) as a CasADi graph.

One sample of :class:`~regdyn.runtime.control.composite.CompositeSlotineLi`, term by term: the
torque of the modified Slotine-Li law (2.111), (2.115), the filters of the acceleration-free
regressor ``Y_f = lam_f (W - W_f) + Y_beta_f`` (W of (2.51), Tustin) and of the held torque
(zero-order hold), the information-form gain step with bounded forgetting and the Euler step of
``p_hat`` on the spec's unknown entries theta_u (2.40), clipped to the bounds. The law's state
(filters, last torque, G and G^-1) is the vector ``z_c`` the step reads and writes
(:func:`regdyn.model.steps.composite_state_layout`). The known entries of theta_hat are
constants of the law, so their columns are filtered as the two vectors ``W theta_k`` and
``Y_beta theta_k`` (linear filters: the same ``Y_f theta_k``) and only the r_u unknown columns
as matrices.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca

from regdyn.model.steps import composite_state_layout

from .control import Expr, Fn, _reference
from .control_natural import _cholesky

__all__ = ["composite_step", "spd_inverse", "inverse_function", "CLOSED_FORM_MAX"]


def spd_inverse(S: ca.SX) -> ca.SX:
    """Inverse of a small symmetric positive definite S in closed form: S = L L^T, L^-1 by
    forward substitution, S^-1 = L^-T L^-1: its upper triangle from the nonzeros of the
    triangular L^-1 only, mirrored (d^3/6 products, not the d^3 of a dense product; the
    same sums in the same order, as the zero terms added nothing)."""
    d = S.shape[0]
    L = _cholesky(S)
    Li = ca.SX.zeros(d, d)
    for j in range(d):
        Li[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, d):
            acc = ca.SX(0.0)
            for k in range(j, i):
                acc = acc + L[i, k] * Li[k, j]
            Li[i, j] = -acc / L[i, i]
    out = ca.SX.zeros(d, d)
    for i in range(d):
        for j in range(i, d):  # (L^-T L^-1)_ij = sum over k >= j of Li_ki Li_kj
            acc = Li[j, i] * Li[j, j]
            for k in range(j + 1, d):
                acc = acc + Li[k, i] * Li[k, j]
            out[i, j] = acc
            out[j, i] = acc
    return out


#: above this r_u the gain's inverse is CasADi's LDL^T solve (loops in C), not the closed form
#: (~r_u^3 unrolled statements). Measured at r_u = 26 (planar2_load, same C loop, -O3): closed
#: form 19,357 statements, ~26 s of gcc, 12.5 us; LDL^T 480 lines, 42 us. At PUMA 560's 10
#: the closed form is ~1,500 statements.
CLOSED_FORM_MAX = 16


def inverse_function(name: str, d: int) -> ca.Function:
    """``name(S (d, d)) -> S^-1`` of a symmetric positive definite S: :func:`spd_inverse`
    (SX, CSE on) up to :data:`CLOSED_FORM_MAX`, else ``ca.solve(S, I, "ldl")`` (MX)."""
    if d <= CLOSED_FORM_MAX:
        S = ca.SX.sym("S", d, d)
        return ca.Function(name, [S], [spd_inverse(S)], ["S"], ["S_inv"], {"cse": True})
    M = ca.MX.sym("S", d, d)
    return ca.Function(name, [M], [ca.solve(M, ca.MX.eye(d), "ldl")], ["S"], ["S_inv"])


def _law_part(f: Fn, a: Expr, u: Sequence[int]) -> list[ca.SX]:
    """The SX part of one sample: tau (2.111), (2.115), the z_c blocks before G (filters,
    held torque), ``Y_f,u`` and ``R Y_f,u``, the gradient ``Y_u^T s + (R Y_f,u)^T e`` and the
    forgetting rate beta (the gain step on G is :func:`composite_step`'s MX graph)."""
    q, qd, th, z = a["q"], a["qd"], a["theta_hat"], a["z_c"]
    n, ru = q.shape[0], len(u)
    lay = composite_state_layout(n, ru)

    def block(name: str, cols: int = 1) -> ca.SX:
        off, size = lay[name]
        return ca.reshape(z[off : off + size], size // cols, cols)

    _, _, qdd_r, s = _reference(a)  # (1.36)
    Y = f["Y"](q, qd, qdd_r)
    tau = ca.mtimes(Y, th) - ca.mtimes(a["K"], s)  # (2.111), (2.115)
    th_k = ca.SX(th)
    for j in u:
        th_k[j] = 0.0
    W, Yb = f["W"](q, qd), f["Y_beta"](q, qd)
    now = {"wk": ca.mtimes(W, th_k), "bk": ca.mtimes(Yb, th_k), "Wu": W[:, list(u)]}
    now["Bu"] = Yb[:, list(u)]
    lam, ta, tb, az, cz = (a["filt"][i] for i in range(5))
    started = z[lay["started"][0]] != 0
    filt = {}
    for nm, first in (("wk", None), ("bk", 0.0), ("Wu", None), ("Bu", 0.0)):
        cols = ru if nm in ("Wu", "Bu") else 1
        prev, state = block(nm, cols), block(nm + "_f", cols)
        nxt = ta * state + tb * (now[nm] + prev)  # Tustin
        init = now[nm] if first is None else ca.SX.zeros(now[nm].shape)  # W_f(0) = W(0)
        filt[nm] = ca.if_else(started, nxt, init)
    tau_f = ca.if_else(started, az * block("tau_f") + cz * block("tau_prev"), ca.SX.zeros(n))
    Yf_k = lam * (now["wk"] - filt["wk"]) + filt["bk"]
    Yfu = lam * (now["Wu"] - filt["Wu"]) + filt["Bu"]
    th_u = ca.vertcat(*[th[j] for j in u])
    e = Yf_k + ca.mtimes(Yfu, th_u) - tau_f  # Y_f theta_hat - tau_f
    RYfu = ca.mtimes(ca.diag(a["R_w"]), Yfu)
    beta0, k0 = a["forget"][0], a["forget"][1]
    beta = beta0 * ca.fmax(0.0, 1.0 - ca.norm_fro(block("G", ru)) / k0)
    grad = ca.mtimes(Y[:, list(u)].T, s) + ca.mtimes(RYfu.T, e)
    parts = {"started": ca.SX(1.0), "tau_f": tau_f, "tau_prev": tau}
    for nm in ("wk", "bk", "Wu", "Bu"):
        parts[nm], parts[nm + "_f"] = now[nm], filt[nm]
    order = sorted((off, nm) for nm, (off, _) in lay.items() if nm in parts)
    z_rest = ca.vertcat(*[ca.vec(parts[nm]) for _, nm in order])
    return [tau, z_rest, Yfu, RYfu, grad, beta]


def composite_step(
    name: str, f: Fn, args: Expr, u: Sequence[int], inverse: ca.Function | None = None
) -> ca.Function:
    """Slotine & Li's composite law on (2.108)-(2.115) as the step ``name``: tau,
    theta_hat_next, z_c_next of (args). An MX graph: the SX law part (:func:`_law_part`),
    then the information-form gain step with bounded forgetting on the r_u x r_u G, G^-1
    (loops in C, not r_u^2 unrolled statements), G = (G^-1)^-1 by the SX function `inverse`
    (:func:`spd_inverse`; one body), the Euler step of theta_u, clipped to the bounds."""
    robot = name.split("_fused_")[0]
    n, ru = args["q"].shape[0], len(u)
    lay = composite_state_layout(n, ru)
    law = ca.Function(
        f"{robot}_law_composite_slotine_li", list(args.values()), _law_part(f, dict(args), u),
        list(args), ["tau", "z_rest", "Yfu", "RYfu", "grad", "beta"], {"cse": True},
    )  # fmt: skip
    inverse = inverse or inverse_function(f"{robot}_spd_inverse", ru)
    a = {nm: ca.MX.sym(nm, x.sparsity()) for nm, x in args.items()}
    tau, z_rest, Yfu, RYfu, grad, beta = law.call(list(a.values()))
    dt, z = a["dt"], a["z_c"]
    (og, _), (oi, _) = lay["G"], lay["G_inv"]
    G = ca.reshape(z[og : og + ru * ru], ru, ru)
    G_inv = ca.reshape(z[oi : oi + ru * ru], ru, ru)
    info = ca.mtimes(Yfu.T, RYfu)
    moved = ca.logic_or(ca.mmax(ca.fabs(info)) > 0, beta != 0)
    G_inv_new = (1.0 - dt * beta) * G_inv + dt * info
    G_inv_next = ca.if_else(moved, G_inv_new, G_inv)  # R = 0 at the bound: G stays Gamma
    G_next = ca.if_else(moved, inverse(G_inv_new), G)
    inc = dt * ca.mtimes(G_next, grad)
    th = a["theta_hat"]
    out = ca.MX(th)
    out[list(u)] = ca.fmin(ca.fmax(th[list(u)] - inc, a["theta_u_min"]), a["theta_u_max"])
    z_next = ca.vertcat(z_rest, ca.vec(G_next), ca.vec(G_inv_next))
    names = ["tau", "theta_hat_next", "z_c_next"]
    return ca.Function(name, list(a.values()), [tau, out, z_next], list(a), names)
