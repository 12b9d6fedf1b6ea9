"""The fused step of the composite law (regdyn.runtime.control.composite) as a CasADi graph.

One sample of :class:`~regdyn.runtime.control.composite.CompositeSlotineLi`, term by term: the
torque of the modified Slotine-Li law (2.111), (2.115), the filters of the acceleration-free
regressor ``Y_f = lam_f (W - W_f) + Y_beta_f`` (W of (2.51), Tustin) and of the held torque
(zero-order hold), the gain step with bounded forgetting and the Euler step of ``p_hat`` on
the spec's unknown entries theta_u (2.40), clipped to the bounds. The law's state (filters,
last torque, the gain) is the vector ``z_c`` the step reads and writes
(:func:`regdyn.model.steps.composite_state_layout`).

The gain G lives in the adapted coordinates p of ``theta_u = offset_u + P_u p`` (a column
selection, or one payload mass moving ten entries), zero-padded to r_u x r_u with P_u's zero
columns. The Python law's information step ``G^-1 <- a G^-1 + dt L^T L`` (``L = R^1/2 Y_f,u
P_u``, ``a = 1 - dt beta``) is taken by the matrix inversion lemma in covariance form,

    G <- (G - G L^T (a/dt I_n + L G L^T)^-1 L G) / a

one n x n SPD inverse per sample instead of an r_u x r_u one; the padding stays zero. (Measured
against the information form over 1-2 s puma4 runs, the spec's ten unknowns and one payload
mass: estimates within 2.3e-13 relative.)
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


#: above this size an SPD inverse is CasADi's LDL^T solve (loops in C), not the closed form
#: (~d^3 unrolled statements). Measured at d = 26 (the r_u x r_u inverse the composite step
#: took before its covariance form; planar2_load, same C loop, -O3): closed form 19,357
#: statements, ~26 s of gcc, 12.5 us; LDL^T 480 lines, 42 us. The step now inverts n x n.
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
    held torque), ``L_u = R^1/2 Y_f,u`` and the gradient ``Y_u^T s + (R Y_f,u)^T e`` in
    theta_u (the gain step is :func:`composite_step`'s MX graph)."""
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
    L_u = ca.mtimes(ca.diag(ca.sqrt(a["R_w"])), Yfu)  # L_u^T L_u = Y_f,u^T R Y_f,u
    grad = ca.mtimes(Y[:, list(u)].T, s) + ca.mtimes(RYfu.T, e)
    parts = {"started": ca.SX(1.0), "tau_f": tau_f, "tau_prev": tau}
    for nm in ("wk", "bk", "Wu", "Bu"):
        parts[nm], parts[nm + "_f"] = now[nm], filt[nm]
    order = sorted((off, nm) for nm, (off, _) in lay.items() if nm in parts)
    z_rest = ca.vertcat(*[ca.vec(parts[nm]) for _, nm in order])
    return [tau, z_rest, L_u, grad]


def composite_step(
    name: str, f: Fn, args: Expr, u: Sequence[int], inverse: ca.Function | None = None
) -> ca.Function:
    """Slotine & Li's composite law on (2.108)-(2.115) as the step ``name``: tau,
    theta_hat_next, z_c_next of (args). An MX graph: the SX law part (:func:`_law_part`),
    then the gain step with bounded forgetting on G in covariance form (module docstring;
    loops in C, not r_u^2 unrolled statements) with the n x n SPD inverse `inverse`
    (:func:`spd_inverse`; one body), the Euler step of theta_u, clipped to the bounds."""
    robot = name.split("_fused_")[0]
    n, ru = args["q"].shape[0], len(u)
    lay = composite_state_layout(n, ru)
    law = ca.Function(
        f"{robot}_law_composite_slotine_li", list(args.values()), _law_part(f, dict(args), u),
        list(args), ["tau", "z_rest", "L_u", "grad"], {"cse": True},
    )  # fmt: skip
    inverse = inverse or inverse_function(f"{robot}_spd_inverse", n)
    a = {nm: ca.MX.sym(nm, x.sparsity()) for nm, x in args.items()}
    tau, z_rest, L_u, grad = law.call(list(a.values()))
    dt, z, P = a["dt"], a["z_c"], a["P_u"]
    og, _ = lay["G"]
    G = ca.reshape(z[og : og + ru * ru], ru, ru)
    beta0, k0 = a["forget"][0], a["forget"][1]
    beta = beta0 * ca.fmax(0.0, 1.0 - ca.norm_fro(G) / k0)
    L = ca.mtimes(L_u, P)  # R^1/2 Y_f,u P_u
    moved = ca.logic_or(ca.mmax(ca.fabs(L)) > 0, beta != 0)
    keep = 1.0 - dt * beta  # > 0: dt beta0 < 1
    GL = ca.mtimes(G, L.T)
    S = keep / dt * ca.MX.eye(n) + ca.mtimes(L, GL)
    G_new = (G - ca.mtimes([GL, inverse(S), GL.T])) / keep
    G_next = ca.if_else(moved, 0.5 * (G_new + G_new.T), G)  # R = 0 at the bound: G stays Gamma
    inc = dt * ca.mtimes(P, ca.mtimes(G_next, ca.mtimes(P.T, grad)))
    th = a["theta_hat"]
    out = ca.MX(th)
    out[list(u)] = ca.fmin(ca.fmax(th[list(u)] - inc, a["theta_u_min"]), a["theta_u_max"])
    z_next = ca.vertcat(z_rest, ca.vec(G_next))
    names = ["tau", "theta_hat_next", "z_c_next"]
    return ca.Function(name, list(a.values()), [tau, out, z_next], list(a), names)
