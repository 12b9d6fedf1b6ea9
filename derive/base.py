"""Base (minimal) parameters, found automatically from the regressor.

The thesis keeps every parameter its extraction produces (16 per body, (2.97)); several of
them never act (m1 of Fig. 2.1) or act only in fixed combinations (Y(14) = Y(15) in (2.82):
m3 px^2 and Izz3 enter as their sum). Here the columns of Y, stacked over seeded random
states, are scanned in a preferred order; a column is kept when it raises the numerical
rank, else it is expressed in the kept columns:

    Y = Y_base K,   theta_base = K theta,   Y theta = Y_base theta_base

K's coefficients are fitted by least squares, then snapped to the decimal they stand for
(the spec's geometry is written in decimals, so the exact coefficients are decimals) when
that changes them by less than 1e-11 relative; a fresh set of random states checks the
result. Preference order within a body: mass, first moments, rotational inertia (theta3),
then the m p p^T terms (theta4), so that a kept inertia absorbs its parallel-axis partner.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from regdyn.model.parameters import JOINT_PARAMS, body_slice, joint_index

__all__ = ["BaseParameters", "base_parameters", "preferred_order"]

_BODY_ORDER = list(range(4)) + list(range(10, 16)) + list(range(4, 10))


def preferred_order(bodies: int, n: int, size: int | None = None) -> list[int]:
    """Column scan order: bodies base to tip (theta2, theta3, theta4), then joint terms (and
    any Coulomb offsets after them, up to `size` columns in all)."""
    order = [body_slice(b).start + k for b in range(bodies) for k in _BODY_ORDER]
    start = joint_index(bodies, 0, JOINT_PARAMS[0])
    end = start + len(JOINT_PARAMS) * n if size is None else size
    return order + list(range(start, end))


@dataclass(frozen=True)
class BaseParameters:
    """Result of :func:`base_parameters`.

    Attributes:
        columns: indices (into theta) of the kept columns, in theta's order; Y_base = Y[:, columns].
        K: (len(columns), r) with theta_base = K theta and Y = Y_base K on every state.
        names: a readable name per base parameter, e.g. `Izz_3 + mpxx_3`.
        rank: numerical rank of the stacked regressor (== len(columns)).
        check_error: max relative error of Y theta vs Y_base K theta on fresh states.
    """

    columns: tuple[int, ...]
    K: np.ndarray
    names: tuple[str, ...]
    rank: int
    check_error: float


def _snap(x: float) -> float:
    """The shortest decimal within 1e-11 (relative) of x, else x itself.

    Spec geometry is written in decimals, so every exact coefficient (sums of products of
    lengths) is a decimal; least squares leaves ~1e-14 of noise on it.
    """
    if x == 0.0:
        return 0.0
    for digits in range(0, 13):
        d = round(x, digits)
        if abs(d - x) <= 1e-11 * max(1.0, abs(x)):
            return d
    return x


def _stack(Y: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray], n, states, rng):
    rows = []
    for _ in range(states):
        q = rng.uniform(-np.pi, np.pi, n)
        qd = rng.uniform(-2.0, 2.0, n)
        qdd = rng.uniform(-4.0, 4.0, n)
        rows.append(np.asarray(Y(q, qd, qdd), dtype=float))
    return np.vstack(rows)


def _names_for(theta_names, columns, K):
    out = []
    for i, c in enumerate(columns):
        terms = []
        for j in np.flatnonzero(np.abs(K[i]) > 1e-14):
            coef = K[i, j]
            nm = theta_names[j]
            if j == c and coef == 1.0:
                terms.insert(0, nm)
            elif coef == 1.0:
                terms.append(f"+ {nm}")
            elif coef == -1.0:
                terms.append(f"- {nm}")
            else:
                terms.append(f"{'-' if coef < 0 else '+'} {abs(coef):.12g}*{nm}")
        out.append(" ".join(terms))
    return tuple(out)


def base_parameters(
    Y: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    n: int,
    theta_names: tuple[str, ...],
    bodies: int,
    states: int | None = None,
    seed: int = 0,
    rtol: float = 1e-9,
) -> BaseParameters:
    """Base parameters of a regressor.

    Args:
        Y: numeric regressor, Y(q, qd, qdd) -> (n, r), thesis layout (2.97).
        n: joints. theta_names: (r,) parameter names. bodies: bodies in the layout.
        states: random states to stack (default: enough for 3x more rows than columns).
        seed: seed of the sampler (the result is deterministic for a given seed).
        rtol: a column is independent when its residual, after projection on the kept
            columns, exceeds rtol times the largest column norm.

    Raises:
        RuntimeError: the grouped regressor fails the check on fresh states.
    """
    r = len(theta_names)
    rng = np.random.default_rng(seed)
    states = states or max(10, (3 * r) // n + 1)
    S = _stack(Y, n, states, rng)
    scale = np.linalg.norm(S, axis=0)
    tol = rtol * max(1.0, float(scale.max()))
    kept: list[int] = []
    Q = np.zeros((S.shape[0], 0))
    for c in preferred_order(bodies, n, r):
        if scale[c] <= tol:
            continue
        col = S[:, c]
        res = col - Q @ (Q.T @ col)
        res = res - Q @ (Q.T @ res)  # re-orthogonalize
        nr = np.linalg.norm(res)
        if nr > tol:
            kept.append(c)
            Q = np.column_stack([Q, res / nr])
    columns = tuple(sorted(kept))
    Yb = S[:, columns]
    # column scaling, then one step of iterative refinement, for coefficients to ~1e-14
    sb = np.linalg.norm(Yb, axis=0)
    coef = np.linalg.lstsq(Yb / sb, S, rcond=None)[0] / sb[:, None]  # (kb, r): S = Yb coef
    coef += np.linalg.lstsq(Yb / sb, S - Yb @ coef, rcond=None)[0] / sb[:, None]
    K = np.vectorize(_snap)(coef)
    K[np.abs(K) < 1e-12] = 0.0
    for i, c in enumerate(columns):  # kept columns map to themselves exactly
        K[:, c] = 0.0
        K[i, c] = 1.0
    rank = int(np.linalg.matrix_rank(S, tol=tol))
    # fresh states: Y theta = Y_base K theta for random theta
    S2 = _stack(Y, n, 5, np.random.default_rng(seed + 1))
    th = np.random.default_rng(seed + 2).normal(size=r)
    lhs, rhs = S2 @ th, S2[:, columns] @ (K @ th)
    err = float(np.linalg.norm(lhs - rhs)) / max(1e-300, float(np.linalg.norm(lhs)))
    if err > 1e-9 or rank != len(columns):
        raise RuntimeError(
            f"base parameters failed their check: rank {rank}, kept {len(columns)}, "
            f"relative error {err:.2e}"
        )
    return BaseParameters(columns, K, _names_for(theta_names, columns, K), rank, err)
