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

from .control import Expr, Fn, _cholesky, _reference

__all__ = ["composite_slotine_li", "spd_inverse"]


def spd_inverse(S: ca.SX) -> ca.SX:
    """Inverse of a small symmetric positive definite S in closed form: S = L L^T, L^-1 by
    forward substitution, S^-1 = L^-T L^-1 (symmetric by construction)."""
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
    return ca.mtimes(Li.T, Li)


def composite_slotine_li(f: Fn, a: Expr, u: Sequence[int]) -> list[ca.SX]:
    """Slotine & Li's composite law on (2.108)-(2.115): tau, theta_hat_next, z_c_next."""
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
    info = ca.mtimes(Yfu.T, RYfu)
    G, G_inv = block("G", ru), block("G_inv", ru)
    beta0, k0 = a["forget"][0], a["forget"][1]
    beta = beta0 * ca.fmax(0.0, 1.0 - ca.norm_fro(G) / k0)
    moved = ca.logic_or(ca.mmax(ca.fabs(info)) > 0, beta != 0)
    G_inv_new = (1.0 - a["dt"] * beta) * G_inv + a["dt"] * info
    G_inv_next = ca.if_else(moved, G_inv_new, G_inv)  # R = 0 at the bound: G stays Gamma
    G_next = ca.if_else(moved, spd_inverse(G_inv_new), G)
    grad = ca.mtimes(Y[:, list(u)].T, s) + ca.mtimes(RYfu.T, e)
    inc = a["dt"] * ca.mtimes(G_next, grad)
    out = ca.SX(th)
    for k, j in enumerate(u):
        out[j] = ca.fmin(ca.fmax(th[j] - inc[k], a["theta_u_min"][k]), a["theta_u_max"][k])
    parts = {"started": ca.SX(1.0), "tau_f": tau_f, "tau_prev": tau, "G": G_next}
    parts["G_inv"] = G_inv_next
    for nm in ("wk", "bk", "Wu", "Bu"):
        parts[nm], parts[nm + "_f"] = now[nm], filt[nm]
    order = sorted((off, nm) for nm, (off, _) in lay.items() if nm != "size")
    z_next = ca.vertcat(*[ca.vec(parts[nm]) for _, nm in order])
    return [tau, out, z_next]
