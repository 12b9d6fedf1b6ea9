"""The natural-geometry update of the fused ``<law>_natural`` steps, emitted once per robot.

The exponential-map step of :mod:`regdyn.runtime.control.natural` per block of
:func:`regdyn.model.natural_blocks.fused_blocks` (Cholesky, a Taylor polynomial with squarings)
is ~2,000 instructions, the same for every law. An adaptive step is therefore an MX graph of
two SX functions (:func:`compose`): the law's part (torque, outputs, the gradient on theta_u;
shared by the Euclidean step and its natural twin) and the robot's one update function
(``<robot>_natural_update``, :func:`update_function`; the Euclidean one is
:func:`regdyn.derive.control.euclidean_update`), which CasADi's codegen emits once and calls
from each step. The arithmetic is that of the inlined form (the same SX expressions in each
function; only the CSE across the two is lost, and the two share nothing but theta_hat, dt
and the gradient).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from regdyn.model.natural_blocks import fused_blocks

__all__ = ["MAX_LOG_STEP", "natural_update", "update_function", "compose"]

#: as regdyn.runtime.control.natural.MAX_LOG_STEP (a test holds the two equal)
MAX_LOG_STEP = 2.0


def _cholesky(S: ca.SX) -> ca.SX:
    """Lower Cholesky factor of a small symmetric positive definite S, in closed form."""
    d = S.shape[0]
    L = ca.SX.zeros(d, d)
    for j in range(d):
        acc = S[j, j]
        for k in range(j):
            acc = acc - L[j, k] * L[j, k]
        L[j, j] = ca.sqrt(ca.fmax(acc, 0.0))
        for i in range(j + 1, d):
            acc = S[i, j]
            for k in range(j):
                acc = acc - L[i, k] * L[j, k]
            L[i, j] = acc / L[j, j]
    return L


def _sym_mul(A: ca.SX, B: ca.SX) -> ca.SX:
    """``A B`` when the product is known symmetric (powers of one symmetric matrix, a
    congruence ``L^T G L`` of a symmetric G): the upper triangle, mirrored (40 of 64 products
    at d = 4)."""
    d = A.shape[0]
    C = ca.SX.zeros(d, d)
    for i in range(d):
        for j in range(i, d):
            C[i, j] = ca.dot(A[i, :].T, B[:, j])
            C[j, i] = C[i, j]
    return C


def _expm1_small(X: ca.SX, squarings: int = 4, degree: int = 8) -> ca.SX:
    """``expm(X) - I`` of a symmetric X with Frobenius norm <= MAX_LOG_STEP: Taylor of
    ``Y = X / 2^squarings`` (norm <= 0.125: remainder < 3e-14 of one step's change) without
    its 1, then ``(I + F)^2 - I = F (2 I + F)`` per squaring (no I + small rounding). ``I + F``
    is an even-degree Taylor polynomial of exp (no real root) squared: positive definite."""
    Y = X / float(2**squarings)
    term = Y
    F = Y
    for k in range(2, degree + 1):
        term = _sym_mul(term, Y) / float(k)
        F = F + term
    for _ in range(squarings):
        F = 2.0 * F + _sym_mul(F, F)
    return F


def _exp_map_change(S: ca.SX, G: ca.SX, step: ca.SX) -> ca.SX:
    """``S+ - S`` for ``S+ = L expm(step L^T G L) L^T``, ``S = L L^T`` (the NumPy
    ``S^1/2 expm(.) S^1/2`` of ``natural.exp_step``), the exponent limited to Frobenius norm
    MAX_LOG_STEP; written ``L (expm(X) - I) L^T`` (:func:`_expm1_small`), zero for a zero step."""
    L = _cholesky(S)
    X = step * _sym_mul(L.T, ca.mtimes(0.5 * (G + G.T), L))
    big = ca.mmax(ca.fabs(X))
    nrm = big * ca.sqrt(ca.sumsqr(X / ca.fmax(big, 1e-300)))
    X = X * ca.if_else(nrm > MAX_LOG_STEP, MAX_LOG_STEP / nrm, 1.0)
    return _sym_mul(L, ca.mtimes(_expm1_small(X), L.T))


def _blocks_update(
    th: ca.SX, g: ca.SX, dt: ca.SX, gamma_b: ca.SX, n: int, u_columns: Sequence[int]
) -> ca.SX:
    """theta_hat after one exponential-map step per block of
    :func:`regdyn.model.natural_blocks.fused_blocks` (g (r_u,): the law's ``sign * gradient``
    on theta_u): ``S = E_full theta_hat[base]``, ``G = E^+T g_b``, ``theta[rows] += E^+ vec(S+ -
    S)`` (the minimum-norm change of redundant entries, as ``NaturalGeometry.advance``); a
    block with ``gamma_b = 0`` is copied (C's ternary: a singular fixed S never reaches it)."""
    u = list(u_columns)
    blocks = fused_blocks(u, th.shape[0], n)
    assert blocks is not None  # step_functions emits natural steps only with blocks
    out = ca.SX(th)
    for k, b in enumerate(blocks):
        d, gamma = b.d, gamma_b[k]
        Ep = ca.DM(np.linalg.pinv(b.E))
        S = ca.reshape(ca.mtimes(ca.DM(b.E_full), ca.vertcat(*[th[j] for j in b.base])), d, d)
        G = ca.reshape(ca.mtimes(Ep.T, ca.vertcat(*[g[u.index(j)] for j in b.rows])), d, d)
        dp = ca.mtimes(Ep, ca.reshape(_exp_map_change(S, G, dt * gamma), d * d, 1))
        for i, j in enumerate(b.rows):
            out[j] = ca.if_else(gamma > 0, th[j] + dp[i], th[j])
    return out


def update_function(robot: str, sizes: dict[str, int], u_columns: Sequence[int]) -> ca.Function:
    """``<robot>_natural_update(theta_hat (r,), g (r_u,), dt, gamma_b (b_u,)) ->
    theta_hat_next (r,)``: :func:`_blocks_update` as one SX function, CSE on."""
    ins = {
        "theta_hat": ca.SX.sym("theta_hat", sizes["r"]),
        "g": ca.SX.sym("g", len(u_columns)),
        "dt": ca.SX.sym("dt"),
        "gamma_b": ca.SX.sym("gamma_b", sizes["b_u"]),
    }
    nxt = _blocks_update(
        ins["theta_hat"], ins["g"], ins["dt"], ins["gamma_b"], sizes["n"], u_columns
    )
    return ca.Function(
        f"{robot}_natural_update", list(ins.values()), [ca.densify(nxt)], list(ins),
        ["theta_hat_next"], {"cse": True},
    )  # fmt: skip


def compose(
    name: str, inputs: dict[str, ca.Sparsity], law: ca.Function, update: ca.Function, at: int
) -> ca.Function:
    """The step ``name`` of ``inputs`` (the step table's, in C order): an MX graph calling
    ``law`` (its inputs a subset; its output ``at`` the gradient g where the step has
    theta_hat_next) and then ``update`` on theta_hat, g and its other inputs by name: the
    inputs and outputs of the inlined step, each SX body emitted once in C."""
    x = {nm: ca.MX.sym(nm, sp) for nm, sp in inputs.items()}
    res = law.call([x[nm] for nm in law.name_in()])
    upd = {nm: x[nm] for nm in update.name_in() if nm != "g"}
    res[at] = update.call({**upd, "g": res[at]})["theta_hat_next"]
    outs = [law.name_out(i) for i in range(law.n_out())]
    outs[at] = "theta_hat_next"
    return ca.Function(name, list(x.values()), res, list(x), outs)


def natural_update(
    theta_hat: ca.SX,
    g: ca.SX,
    dt: ca.SX,
    blocks: Sequence[tuple[Sequence[int], Any, Any, Any, float]],
    u_columns: Sequence[int],
) -> ca.SX:
    """theta_hat after one exponential-map step of :mod:`regdyn.runtime.control.natural`.

    Per block ``(cols, C, E, E_pinv, gamma)`` (numbers, as ``NaturalGeometry.blocks``): the
    adapted coordinates ``p = theta_hat[u_columns]``, ``S = C + E p_b``, ``G = E_pinv^T g_b``,
    ``S+ = L expm(dt gamma L^T G L) L^T`` with ``S = L L^T`` (the same matrix as the NumPy
    ``S^1/2 expm(.) S^1/2``), the exponent limited to Frobenius norm MAX_LOG_STEP, and
    ``p_b += E_pinv (S+ - S)``. g: (p,) the law's ``sign * gradient``.
    """
    out = ca.SX(theta_hat)
    for cols, C, E, E_pinv, gamma in blocks:
        Cm, Em, Ep = (ca.DM(x) for x in (C, E, E_pinv))
        d = Cm.shape[0]
        rows = [int(u_columns[c]) for c in cols]
        p_b = ca.vertcat(*[theta_hat[j] for j in rows])
        g_b = ca.vertcat(*[g[c] for c in cols])
        S = Cm + ca.reshape(ca.mtimes(Em, p_b), d, d)  # symmetric: either vec order
        G = ca.reshape(ca.mtimes(Ep.T, g_b), d, d)
        dp = ca.mtimes(Ep, ca.reshape(_exp_map_change(S, G, dt * float(gamma)), d * d, 1))
        for k, j in enumerate(rows):
            out[j] = theta_hat[j] + dp[k]
    return out
