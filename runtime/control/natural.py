"""Physically consistent ("natural") adaptation: each body's estimate stays in the cone of
positive definite pseudo-inertias.

The pseudo-inertia of a body (Wensing, Kim & Slotine, RA-L 2018), from its standard parameters
``phi = [m, h = m c, Ibar]`` (inertia tensor about the frame origin)::

    P(phi) = [[Sigma, h], [h^T, m]],   Sigma = 1/2 tr(Ibar) I - Ibar  (= integral of x x^T dm)

is positive definite exactly for the physical bodies (m > 0, triangle inequality, ...), and it is
linear in phi, so in the thesis layout (2.97) too (``phi = M_BODY theta16``).

The law (Lee, Kwon & Park, IROS 2018): mirror descent with ``F(P) = -log det P``. Where the
Euclidean law writes ``p_hat_dot = sign Gamma g`` (g the law's gradient, e.g. ``-(Y P)^T s`` of
(1.35)), the natural law writes ``d/dt grad F(P_hat) = sign gamma G``, i.e.::

    P_hat_dot = sign gamma P_hat G P_hat                                     (metric: Hess F^-1)

with ``G`` the symmetric matrix of g on pseudo-inertia space (``<G, dP(dp)> = g . dp``). One
sample is the exponential map of the cone, which is positive definite by construction (a
congruence of a matrix exponential)::

    P+ = P^1/2 expm(sign dt gamma P^1/2 G P^1/2) P^1/2

It agrees with the Euler step to O(dt^2). The exponent is scaled down to Frobenius norm
``MAX_LOG_STEP`` when larger (at most a factor e^2 per sample along any direction): never
active at sane gains, it keeps one step finite and positive for absurd ones. The metric grows
with P^2: under a persistent one-signed gradient (an open loop) the continuous law escapes
like ``x_dot = x^2``, and the sampled one grows geometrically; an estimate that overflows
raises FloatingPointError naming the body.

Lyapunov function. The Bregman divergence of F, ``D(A || B) = tr(B^-1 A) - log det(B^-1 A) - d``,
replaces the quadratic term of (1.37)/(2.113)::

    V = 1/2 s^T H s + sum_b D(P_b || P_hat_b) / gamma_b

With ``B = P_hat``: ``dD/dt = -<d/dt grad F(B), A - B> = gamma_b g_b . (p_hat_b - p_b)`` (sign
-1), and ``g = -(Y P)^T s``, so the sum gives ``-s^T Y theta_tilde``, which cancels the
``+s^T Y theta_tilde`` of ``d/dt 1/2 s^T H s`` exactly as ``p_tilde^T Gamma^-1 p_tilde_dot`` does in
(1.38): ``V_dot = -s^T K s`` (1.39), ``-s^T (K - C_bar) s`` (2.114). D >= 0 with equality iff
``P_hat = P``, so V is a Lyapunov function; it needs the true P positive definite (a point mass is
on the boundary, D = inf).

Which coordinates (the rule). The adapted coordinates ``theta_hat = offset + P p_hat``
(:class:`.unknowns.Unknowns`) are grouped by what they touch; every group is a *block* with a
positive definite matrix ``S = C + sum_j p_j E_j`` that the map above advances:

* a body whose unknown directions span all 10 of its standard parameters (spec marks ``mass``,
  with or without ``com`` / ``inertia``: in the thesis layout m, m p, m p p^T are then free):
  ``S = P`` (4x4). Redundant coordinates (16 for 10) move by the minimum-norm change.
* a body with only its rotational inertia unknown (``inertia``; m > 0 and m c known):
  ``S = Sigma - h h^T / m`` (3x3, the Schur complement: P > 0 iff S > 0), the known part fixed.
* one coordinate scaling a body (:meth:`.unknowns.Unknowns.body_masses`: the mass with a known
  centre of mass): ``S = [m]`` (1x1), when the body is physical (P >= 0, a point mass too) for
  every m > 0.
* a friction or armature entry: ``S = [x]`` (1x1): ``x+ = x exp(sign dt gamma x g)``, so x > 0.

Anything else (a body with m known but its com unknown, a direction mixing bodies) is refused
with a ValueError naming the body: the affine slice of the cone it lives in has no closed-form
step that provably stays inside. Gamma must be diagonal with one gain per block.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from regdyn.model.natural_blocks import fused_gains, pseudo_inertia, pseudo_lin
from regdyn.model.parameters import M_BODY
from regdyn.model.steps import NATURAL_LAWS

from .base import Adaptive
from .unknowns import Unknowns

__all__ = ["pseudo_inertia", "exp_step", "bregman", "NaturalGeometry", "MAX_LOG_STEP"]

#: bound on |eigenvalues| of the exponent of one step (see module docstring)
MAX_LOG_STEP = 2.0
_ABS = 1e-12  # entries below this (relative) count as structural zeros of a basis


def body_pseudo_inertia(theta16_body: np.ndarray) -> np.ndarray:
    """(4, 4) pseudo-inertia of one body's thesis block (16,) (2.97)."""
    return pseudo_inertia(M_BODY @ np.asarray(theta16_body, dtype=float))


def _sqrt_psd(S: np.ndarray) -> np.ndarray:
    lam, V = np.linalg.eigh(S)
    return (V * np.sqrt(np.maximum(lam, 0.0))) @ V.T


def exp_step(S: np.ndarray, G: np.ndarray, step: float) -> np.ndarray:
    """One sample of ``S_dot = step/dt S G S`` on the cone: ``S^1/2 expm(step S^1/2 G S^1/2)
    S^1/2`` (positive definite for positive definite S), the exponent scaled down to Frobenius
    norm MAX_LOG_STEP when it is larger. S, G: (d, d) symmetric; step: dt * sign * gamma.

    ``L expm(step L^T G L) L^T`` with the Cholesky factor ``S = L L^T`` is the same matrix
    (``L = S^1/2 Q``, Q orthogonal): the closed form of
    :func:`regdyn.derive.control.natural_update`."""
    R = _sqrt_psd(S)
    X = step * (R @ (0.5 * (G + G.T)) @ R)
    X = 0.5 * (X + X.T)
    big = np.abs(X).max()
    if not np.isfinite(big):  # the gradient times the state overflowed: so does the step
        return np.full_like(S, np.inf)
    if big > 0:  # Frobenius >= spectral norm: every |eigenvalue| <= MAX_LOG_STEP
        nrm = big * np.sqrt(np.sum((X / big) ** 2))  # scaled: no overflow in the squares
        if nrm > MAX_LOG_STEP:
            X = X * (MAX_LOG_STEP / nrm)
    mu, U = np.linalg.eigh(X)
    W = (R @ U) * np.exp(0.5 * mu)
    return W @ W.T  # a Gram matrix: symmetric, PD while W is nonsingular


def bregman(A: np.ndarray, B: np.ndarray) -> float:
    """Log-det Bregman divergence ``D(A || B) = tr(B^-1 A) - log det(B^-1 A) - d`` (>= 0);
    inf when A is singular."""
    X = np.linalg.solve(B, A)
    sign, logdet = np.linalg.slogdet(X)
    if sign <= 0:
        return float("inf")
    return float(np.trace(X) - logdet - A.shape[0])


@dataclass
class _Block:
    """``S(p_b) = C + E @ p_b`` (E: (d*d, k)) of the coordinates `cols`, one gain."""

    what: str
    cols: np.ndarray
    C: np.ndarray  # (d, d)
    E: np.ndarray  # (d*d, k)
    E_pinv: np.ndarray  # (k, d*d)
    gamma: float

    @property
    def d(self) -> int:
        return self.C.shape[0]

    def S_of(self, p: np.ndarray) -> np.ndarray:
        d = self.d
        return self.C + (self.E @ p[self.cols]).reshape(d, d)


class NaturalGeometry:
    """The blocks of an :class:`Unknowns`, their states S and the exponential-map step.

    Args:
        unknowns: the adapted coordinates (thesis layout, ``bodies`` blocks of 16, then 3 per
            joint). bodies: number of bodies. Gamma: (p, p) diagonal, one value per block.
        names: the model's theta names (for messages).

    Raises:
        ValueError: a coordinate set outside the rule of the module docstring, a gain that
            differs inside a block, or an initial estimate that is not positive definite.
    """

    def __init__(
        self, unknowns: Unknowns, bodies: int, Gamma: np.ndarray, names: tuple[str, ...] = ()
    ) -> None:
        P, off = np.asarray(unknowns.P, float), np.asarray(unknowns.offset, float)
        if not np.all(Gamma == np.diag(np.diag(Gamma))):
            raise ValueError(
                "Gamma: geometry='natural' needs a diagonal Gamma (one gain per block)"
            )
        gains = np.diag(Gamma)
        scale = np.abs(P).max(axis=0)
        owners: dict[tuple[str, int], list[int]] = {}
        for j in range(P.shape[1]):
            rows = np.flatnonzero(np.abs(P[:, j]) > _ABS * max(scale[j], 1e-300))
            if rows.size == 0:
                raise ValueError(f"unknown: coordinate {unknowns.names[j]} moves nothing")
            nb = 16 * bodies
            key = ("body", rows[0] // 16) if rows[0] < nb else ("joint", int(rows[0]))
            same = rows // 16 == key[1] if key[0] == "body" else rows == key[1]
            if not np.all(same):
                raise ValueError(
                    f"unknown: coordinate {unknowns.names[j]} mixes bodies/joint entries "
                    f"(theta rows {rows.tolist()}); geometry='natural' adapts each body on its own"
                )
            owners.setdefault(key, []).append(j)
        self.blocks: list[_Block] = []
        for (kind, i), cols in sorted(owners.items()):
            c = np.array(cols)
            g = gains[c]
            what = f"body {i + 1}" if kind == "body" else f"joint entry {_name(names, i)}"
            if not np.all(g == g[0]):
                raise ValueError(
                    f"Gamma: geometry='natural' needs one gain per block; {what} has {g.tolist()}"
                )
            if kind == "body":
                C, E = self._body_block(what, P[16 * i : 16 * i + 16, c], off[16 * i : 16 * i + 16])
            else:
                C, E = np.array([[off[i]]]), P[i : i + 1, c]
            self.blocks.append(_Block(what, c, C, E, np.linalg.pinv(E), float(g[0])))
        self.reset(unknowns.p0)

    @staticmethod
    def _body_block(what: str, B: np.ndarray, o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(C, E) of one body: the rule of the module docstring."""
        A = M_BODY @ B  # (10, k) directions in standard parameters
        phi0 = M_BODY @ o
        rank = np.linalg.matrix_rank(A, tol=1e-10 * max(np.abs(A).max(), 1.0))
        lin = pseudo_lin(A)  # (16, k)
        P0 = pseudo_inertia(phi0)
        if rank == 10:  # the full pseudo-inertia
            return P0, lin
        if rank == 6 and np.allclose(A[:4], 0.0) and phi0[0] > 0:  # rotational inertia only
            m, h = phi0[0], phi0[1:4]
            C = P0[:3, :3] - np.outer(h, h) / m
            E = lin.reshape(4, 4, -1)[:3, :3].reshape(9, -1)
            return C, E
        if A.shape[1] == 1:  # one scale, e.g. the mass with a known com
            D = lin[:, 0].reshape(4, 4)
            tol = 1e-12 * max(np.abs(D).max(), np.abs(P0).max())
            if np.linalg.eigvalsh(P0).min() >= -tol and np.linalg.eigvalsh(D).min() >= -tol:
                # P(p) = P0 + p D is positive semidefinite for every p > 0 (a point mass is on
                # the cone's boundary, as the true body is), definite iff P0 + D is
                return np.zeros((1, 1)), np.ones((1, 1))
        raise ValueError(
            f"unknown: geometry='natural' needs {what}'s unknowns to cover its 10 inertial "
            f"parameters, its rotational inertia only, or its mass only (Unknowns.body_masses); "
            f"got {A.shape[1]} coordinate(s) spanning {rank} standard parameter(s)"
        )

    def reset(self, p0: np.ndarray) -> None:
        """States S of every block at coordinates p0; ValueError when one is not PD."""
        self.p0 = self.p = np.asarray(p0, dtype=float).copy()
        self.S: list[np.ndarray] = []
        for b in self.blocks:
            S = b.S_of(self.p)
            if np.linalg.eigvalsh(S).min() <= 0:
                raise ValueError(
                    f"theta0: geometry='natural' needs a physical initial estimate; {b.what}'s "
                    f"{'pseudo-inertia' if b.d > 1 else 'coordinate'} has eigenvalues "
                    f"{np.linalg.eigvalsh(S).round(12).tolist()} (need all > 0)"
                )
            self.S.append(S)
        self._S0 = [S.copy() for S in self.S]

    def advance(self, g: np.ndarray, step: float) -> np.ndarray:
        """One sample of every block for the Euclidean direction `g` (p,) (the law's
        ``sign * gradient``), step ``dt`` (s); returns the new coordinates (p,)."""
        g = np.asarray(g, dtype=float)
        if not np.all(np.isfinite(g)):
            raise FloatingPointError(
                "geometry='natural': non-finite adaptation gradient (has the closed loop diverged?)"
            )
        p = self.p.copy()
        for k, b in enumerate(self.blocks):
            d = b.d
            G = (b.E_pinv.T @ g[b.cols]).reshape(d, d)  # <G, E_j> = g_j
            with np.errstate(over="ignore", invalid="ignore"):  # checked on the next line
                S = exp_step(self.S[k], G, step * b.gamma)
            if not np.all(np.isfinite(S)):  # a persistent one-signed gradient (docstring)
                raise FloatingPointError(
                    f"geometry='natural': {b.what}'s estimate overflowed (an open loop or a "
                    f"diverged closed loop drives it without bound; lower Gamma)"
                )
            # the minimum-norm change of the (possibly redundant) coordinates since reset, so
            # that S(p) = S without accumulating rounding from step to step
            p[b.cols] = self.p0[b.cols] + b.E_pinv @ (S - self._S0[k]).ravel()
            self.S[k] = S
        self.p = p
        return p

    def divergence(self, p_true: np.ndarray, p_hat: np.ndarray | None = None) -> float:
        """``sum_b D(S_b(p_true) || S_b(p_hat)) / gamma_b``: the Bregman term of the Lyapunov
        function (module docstring), at the current estimate by default; inf when a true
        block is not positive definite."""
        pt = np.asarray(p_true, dtype=float)
        if p_hat is None:
            hats = self.S
        else:
            hats = [b.S_of(np.asarray(p_hat, dtype=float)) for b in self.blocks]
        return sum(bregman(b.S_of(pt), S) / b.gamma for b, S in zip(self.blocks, hats))

    def metric(self) -> np.ndarray:
        """(p, p) the linearized law's metric at the current estimate, gains included:
        ``p_hat_dot = metric @ (sign * gradient)`` (block diagonal)."""
        out = np.zeros((self.p.size, self.p.size))
        for b, S in zip(self.blocks, self.S):
            d, k = b.d, b.cols.size
            cols = []
            for j in range(k):
                G = (b.E_pinv.T @ np.eye(k)[j]).reshape(d, d)
                cols.append(b.gamma * b.E_pinv @ (S @ G @ S).ravel())
            out[np.ix_(b.cols, b.cols)] = np.stack(cols, axis=1)
        return out


def _name(names: tuple[str, ...], i: int) -> str:
    return names[i] if i < len(names) else f"theta[{i}]"


#: the update geometries of the adaptive laws
GEOMETRIES = ("euclidean", "natural")


class _GeometryAdaptive(Adaptive):
    """:class:`~.base.Adaptive` with the choice of the update's geometry.

    ``geometry="euclidean"``: the Euler step of ``p_hat_dot = sign Gamma g``, optionally clipped
    to `bounds` (the thesis's laws). ``geometry="natural"``: the same law in the geometry of the
    bodies' pseudo-inertias, one exponential-map step per sample (:mod:`.natural`, which states
    which unknown sets it accepts): every estimate stays physical by construction, so `bounds`
    must be None and Gamma diagonal with one gain per body / joint entry. With ``fused=True``
    the law runs on its generated ``<step>_natural`` (:meth:`_fuse_adaptive`).
    """

    _nat: NaturalGeometry | None = None

    def _init_geometry(self, geometry: str, fused: bool) -> None:
        if geometry not in GEOMETRIES:
            raise ValueError(f"geometry: expected one of {GEOMETRIES}, got {geometry!r}")
        self.geometry = geometry
        if geometry == "euclidean":
            return
        if self.bounds is not None:
            raise ValueError(
                "bounds: geometry='natural' keeps the estimate physical itself; pass bounds=None"
            )
        n = self.n
        bodies = (np.size(self.model.theta) - 3 * n) // 16
        names = tuple(self.model.theta_names)
        self._nat = NaturalGeometry(self.unknowns, bodies, self.Gamma, names)
        self.reset()

    def reset(self) -> None:
        super().reset()  # sets p_hat = p0, which re-bases the natural state

    def _fuse_adaptive(self, name: str, live: tuple[str, ...], gains: dict) -> None:
        """geometry="natural": the step ``<name>_natural`` (:mod:`regdyn.model.steps`), one
        gain per block of :func:`~regdyn.model.natural_blocks.fused_blocks` (0: fixed)."""
        if self._nat is None:
            super()._fuse_adaptive(name, live, gains)
            return
        where = f"fused=True: {type(self).__name__}: geometry='natural'"
        if name not in NATURAL_LAWS:
            raise ValueError(f"{where} has no generated step for {name!r} yet; use fused=False")
        super()._fuse_adaptive(f"{name}_natural", live, {**gains, "gamma_b": self._gains(where)})

    def _gains(self, where: str) -> np.ndarray:
        """(b_u,) gamma per generated block: this law's blocks must be blocks of the step."""
        assert self._nat is not None
        idx = self.unknowns.index
        if idx is None:
            raise ValueError(f"{where} needs unknowns that select theta entries (from_mask)")
        u_cols = getattr(self.model, "u_columns", np.flatnonzero(self.model.unknown))
        ours = [
            (b.what, tuple(sorted(idx[b.cols].tolist())), b.d, b.gamma) for b in self._nat.blocks
        ]
        return fused_gains(where, u_cols, int(np.size(self.model.theta)), self.n, ours)

    @property
    def p_hat(self) -> np.ndarray:
        """(p,) adapted coordinates of the current estimate."""
        return Adaptive.p_hat.fget(self)  # type: ignore[attr-defined]

    @p_hat.setter
    def p_hat(self, p: Any) -> None:
        # an estimate set from outside re-bases the natural state there (checked physical)
        Adaptive.p_hat.fset(self, p)  # type: ignore[attr-defined]
        if self._nat is not None:
            self._nat.reset(self._p)

    def _advance(self, grad: np.ndarray, sign: int) -> None:
        if self._nat is None:
            super()._advance(grad, sign)
        else:
            p = self._nat.advance(sign * np.asarray(grad, dtype=float), self.dt)
            Adaptive.p_hat.fset(self, p)  # type: ignore[attr-defined]  # the state moved itself

    def bregman(self, p_true: Any) -> float:
        """The adaptation term of the Lyapunov function at the true coordinates `p_true` (p,):
        ``p_tilde^T Gamma^-1 p_tilde / 2`` (1.37) (Euclidean), ``sum_b D_b / gamma_b``
        (natural, :meth:`.natural.NaturalGeometry.divergence`)."""
        pt = np.asarray(p_true, dtype=float)
        if self._nat is not None:  # fused: the estimate lives in theta_hat, not in _nat.S
            return self._nat.divergence(pt, self.p_hat if self._fupd is not None else None)
        e = pt - self.p_hat
        return 0.5 * float(e @ np.linalg.solve(self.Gamma, e))

    def pseudo_inertia_min_eig(self) -> np.ndarray:
        """(bodies,) smallest eigenvalue of each body's pseudo-inertia at ``theta_hat``
        (> 0: physical; Wensing, Kim & Slotine 2018)."""
        th = self.theta_hat
        bodies = (th.size - 3 * self.n) // 16
        return np.array(
            [
                np.linalg.eigvalsh(body_pseudo_inertia(th[16 * b : 16 * b + 16])).min()
                for b in range(bodies)
            ]
        )
