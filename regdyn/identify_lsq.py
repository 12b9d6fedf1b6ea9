"""Least squares on the base regressor: streaming normal equations, OLS and WLS.

Part of :mod:`regdyn.identify` (which re-exports everything here): :class:`NormalEquations`
accumulates ``Y_j^T Y_j``, ``Y_j^T tau_j`` and ``tau_j^T tau_j`` per joint j over chunks of the
batched C regressor (:func:`normal_equations`), so memory does not grow with the number of
samples; :meth:`NormalEquations.solve` gives WLS (the default) or OLS with the estimator's
standard deviations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

__all__ = ["Estimate", "NormalEquations", "joint_columns", "normal_equations", "identify"]


@dataclass(frozen=True)
class Estimate:
    """theta_base estimate (r,), its standard deviations (r,), the per-joint residual RMS (n,)
    N m, the weights used (n,), the sample count and cond(Y_base stack); the covariance (r, r)
    the standard deviations come from, each joint's noise estimate (n,) N m (its residual RMS
    with the degrees of freedom counted) and the estimator, ``"WLS"`` or ``"OLS"``."""

    theta_base: np.ndarray
    std: np.ndarray
    residual_rms: np.ndarray
    weights: np.ndarray
    samples: int
    cond: float
    cov: np.ndarray | None = None
    noise: np.ndarray | None = None
    estimator: str = "WLS"


class NormalEquations:
    """Streaming least squares on the base regressor, per joint (memory O(n r^2))."""

    def __init__(self, n: int, r: int, names: Sequence[str] | None = None) -> None:
        self.n, self.r = n, r
        self.A = np.zeros((n, r, r))  # sum Y_j^T Y_j over samples, joint j
        self.b = np.zeros((n, r))  # sum Y_j^T tau_j
        self.c = np.zeros(n)  # sum tau_j^2
        self.samples = 0
        #: the base parameters' names, for the errors of :meth:`solve`
        self.names = (
            tuple(names) if names is not None else tuple(f"theta_base[{k}]" for k in range(r))
        )
        #: 0-based joints whose q never changed in the data (:func:`normal_equations` sets them)
        self.still: list[int] = []

    def add(self, Yb: np.ndarray, tau: np.ndarray) -> None:
        """Add a chunk: Yb (N, n, r) base regressor rows, tau (N, n) joint torques."""
        Yb, tau = np.asarray(Yb, dtype=float), np.asarray(tau, dtype=float)
        N = tau.shape[0]
        if Yb.shape != (N, self.n, self.r) or tau.shape != (N, self.n):
            raise ValueError(
                f"Yb, tau: expected shapes (N, {self.n}, {self.r}) and (N, {self.n}), got "
                f"{Yb.shape} and {tau.shape}"
            )
        X = np.ascontiguousarray(Yb.transpose(1, 2, 0))  # (n, r, N): one BLAS product per joint
        self.A += X @ X.transpose(0, 2, 1)
        self.b += (X @ tau.T[:, :, None])[:, :, 0]
        self.c += np.einsum("kj,kj->j", tau, tau)
        self.samples += N

    def add_rows(self, j: int, cols: np.ndarray, X: np.ndarray, tau_j: np.ndarray) -> None:
        """Add joint j's rows in compact form: X (m, N) holds the columns `cols` (m,) of its
        base regressor rows, the others being structurally zero; tau_j (N,). Call
        :meth:`count` once per chunk after its joints."""
        self.add_gram(j, cols, X @ X.T, X @ tau_j, float(tau_j @ tau_j))  # nonzero columns only

    def add_gram(self, j: int, cols: np.ndarray, G: np.ndarray, g: np.ndarray, c: float) -> None:
        """Add joint j's sums over rows whose only nonzero columns are `cols` (m,): G (m, m)
        their ``X X^T``, g (m,) ``X tau_j``, c ``tau_j^T tau_j``."""
        self.A[j][np.ix_(cols, cols)] += G
        self.b[j, cols] += g
        self.c[j] += c

    def count(self, N: int) -> None:
        """Record that a chunk of N samples was added through :meth:`add_rows`."""
        self.samples += N

    def _solve(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        A = np.einsum("j,jil->il", w, self.A)
        theta = np.linalg.solve(A, np.einsum("j,ji->i", w, self.b))
        rss = self.c - 2 * self.b @ theta + np.einsum("i,jil,l->j", theta, self.A, theta)
        return theta, A, np.maximum(rss, 0.0)

    def unexcited(self) -> str | None:
        """Why the data do not determine every base parameter, or None when they do.

        The stacked ``Y_base`` is rank deficient when its Gram matrix, with columns scaled to
        unit norm (so units do not matter), has an eigenvalue below 1e-12 of the largest:
        ``cond(Y_base)`` above 1e6 after scaling, where the normal equations lose all but 4
        digits. Names the joints that never moved and the parameters that span the deficiency.
        """
        A = self.A.sum(axis=0)
        d = np.diag(A).copy()
        live = np.flatnonzero(d > 0)
        bad = set(np.flatnonzero(d <= 0).tolist())  # a column of zeros: never excited at all
        rank = 0
        if live.size:
            s = np.sqrt(d[live])
            ev, V = np.linalg.eigh(A[np.ix_(live, live)] / np.outer(s, s))
            small = ev < 1e-12 * ev.max()
            rank = int((~small).sum())
            if small.any():  # the parameters with a large share in the null directions
                share = np.abs(V[:, small]).max(axis=1)
                bad |= set(live[share > 0.3].tolist()) or {int(live[np.argmax(share)])}
        if not bad:
            return None
        names = [self.names[k] for k in sorted(bad)]
        shown = ", ".join(names[:6]) + (f" and {len(names) - 6} more" if len(names) > 6 else "")
        still = "".join(f"q{j + 1} is constant; " for j in self.still)
        return (
            f"the data do not excite every base parameter: {still}rank {rank} of {self.r}; not "
            f"determined: {shown} (move every joint, over a richer trajectory)"
        )

    def solve(self, weighted: bool = True) -> Estimate:
        """WLS (the default), or OLS with ``weighted=False``.

        WLS is two-step feasible generalized least squares with exactly one reweighting: OLS
        first, then each joint's noise ``sigma_j^2 = RSS_j / (N - r / n)`` from the OLS
        residuals, then one fit weighted by ``w_j = sigma_max^2 / sigma_j^2``. (Iterating
        further changes the estimate only at second order in the noise-estimate error, and can
        chase a joint's residual towards zero.) The covariance is then ``s^2 (Y^T W Y)^-1`` with
        ``s^2 = sum_j w_j RSS_j / dof``; for OLS ``sigma^2 (Y^T Y)^-1`` with one pooled sigma,
        right only when every joint's torque noise is alike. Only the weights' ratios matter; a
        sigma below 1e-8 of the torques' RMS counts as that (so noise-free data, with zero
        residuals, give equal weights instead of infinite ones, which made the SDP solver fail)
        and the ratios are capped at 1e8.

        Raises:
            ValueError: fewer equations than unknowns; sums that overflowed (the data's
                magnitudes); parameters the data do not excite (:meth:`unexcited`); or any
                statistic (estimate, standard deviation, residual, condition number) that is
                not finite.
        """
        dof = self.samples * self.n - self.r
        if dof <= 0:
            raise ValueError(f"{self.samples} samples: fewer equations than {self.r} unknowns")
        if not all(np.isfinite(x).all() for x in (self.A, self.b, self.c)):
            raise ValueError(
                "the sums Y^T Y, Y^T tau, tau^T tau overflowed: the data's magnitudes are far "
                "too large (units rad, rad/s, N m expected)"
            )
        why = self.unexcited()
        if why is not None:
            raise ValueError(why)
        with np.errstate(all="ignore"):  # whatever overflows is caught by the check below
            w = np.ones(self.n)
            theta, A, rss = self._solve(w)
            s = np.linalg.svd(A, compute_uv=False)
            cond = float(np.sqrt(s[0] / s[-1])) if s[-1] > 0 else math.inf
            cov = rss.sum() / dof * np.linalg.inv(A)
            if weighted:
                sigma2 = rss / max(1, self.samples - self.r / self.n)
                # a residual below 1e-8 of the torques' RMS is round-off (noise-free data),
                # not noise; and weight ratios above 1e8 only break the solvers
                floor = 1e-16 * float(self.c.max()) / self.samples
                top = max(float(sigma2.max()), floor)
                w = top / np.maximum(sigma2, max(1e-8 * top, floor)) if top > 0 else np.ones(self.n)
                theta, A, rss = self._solve(w)
                cov = np.linalg.inv(A) * (w @ rss) / dof  # ~ (Y^T W Y)^-1 when the weights fit
            est = Estimate(
                theta_base=theta,
                std=np.sqrt(np.diag(cov)),
                residual_rms=np.sqrt(rss / self.samples),
                weights=w,
                samples=self.samples,
                cond=cond,
                cov=cov,
                noise=np.sqrt(rss / max(1.0, self.samples - self.r / self.n)),
                estimator="WLS" if weighted else "OLS",
            )
        bad = [
            self.names[k]
            for k in range(self.r)
            if not (np.isfinite(est.theta_base[k]) and np.isfinite(est.std[k]))
        ]
        if bad or not math.isfinite(cond) or not np.isfinite(est.residual_rms).all():
            raise ValueError(
                f"the fit's statistics are not finite (cond(Y_base) {cond:.3g}"
                + (f"; estimate or std of {', '.join(bad[:4])}" if bad else "")
                + "): the data's magnitudes or excitation are unusable"
            )
        return est


def joint_columns(robot, probes: int = 32, seed: int = 0) -> list[np.ndarray]:
    """Per joint j the columns of `robot`'s ``Y_base`` row j that are not structurally zero.

    A row of joint j depends on no body before j and on no other joint's friction (the chain's
    structure: the zero blocks of (2.99)-(2.102)), so about half the entries are exact zeros
    whatever the state. They are found here as the entries exactly zero at `probes` random
    states (each entry is analytic in q, qd, qdd, or sign(qd): a nonzero one vanishes at a
    random state with probability 0);
    :func:`normal_equations` re-checks them on the first chunk of the data.
    """
    rng = np.random.default_rng(seed)
    n = robot.n
    q = rng.uniform(-np.pi, np.pi, (probes, n))
    Y = robot.Y_base(q, rng.normal(0, 2, (probes, n)), rng.normal(0, 5, (probes, n)))
    nz = (Y != 0).any(axis=0)
    return [np.flatnonzero(nz[j]) for j in range(n)]


def normal_equations(
    robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, tau: np.ndarray, chunk: int = 2048
) -> NormalEquations:
    """The normal equations of `robot` (a loaded generated robot) over samples (N, n) each.

    The batched C ``Y_base`` writes `chunk` samples at a time straight into a (chunk, M)
    buffer of only its structurally nonzero entries (:func:`joint_columns`, through
    :meth:`~regdyn.runtime.robot.Robot.scatter`), joint by joint: joint j's block is a column
    slice (chunk, m_j), so every Gram product is one BLAS call on no zero column, with no copy
    or transpose of the regressor. Memory is O(chunk), whatever N.

    Raises:
        ValueError: shapes differ, a value is not finite, or (never expected) an entry taken
            as structurally zero is not zero on the first chunk.
    """
    arrays = [np.asarray(x, dtype=float) for x in (q, qd, qdd, tau)]
    n = robot.n
    for name, x in zip(("q", "qd", "qdd", "tau"), arrays, strict=True):
        if x.ndim != 2 or x.shape[1] != n or x.shape[0] != arrays[0].shape[0]:
            raise ValueError(f"{name}: expected shape (N, {n}), got {x.shape}")
        bad = ~np.isfinite(x)
        if bad.any():  # named here, not as LAPACK's "SVD did not converge" later
            k, j = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(
                f"{name}[{k}, {j}] (joint {j + 1}): {x[k, j]:g} is not finite "
                f"({int(bad.sum())} such values)"
            )
    r = len(robot.theta_base)
    ne = NormalEquations(n, r, robot.theta_base_names)
    if arrays[0].shape[0]:
        ne.still = [j for j in range(n) if np.ptp(arrays[0][:, j]) == 0]
    cols = joint_columns(robot)
    start = np.concatenate([[0], np.cumsum([len(c) for c in cols])])
    offsets = np.full(n * r, -1, dtype=np.int64)  # entry (j, c) of a sample: index j + c n
    # sample-major: a sample's nonzeros are one contiguous row of M, so the C loop's stores
    # sweep memory once (joint-major rows `chunk` doubles apart sent each of a sample's stores
    # to another cache line, all in the same L1 sets at chunk 2048: the Panda's scatter took
    # 2.6 us per sample against 0.2-0.5 us of evaluation; now ~0.3 us); joint j's block is
    # then a column slice, which BLAS reads with its leading dimension M
    M = int(start[-1])
    for j, c in enumerate(cols):
        offsets[j + c * n] = start[j] + np.arange(len(c))
    buf = np.zeros(M * chunk)
    rows = buf.reshape(chunk, M)
    blocks = [rows[:, start[j] : start[j + 1]].T for j in range(n)]  # (m_j, chunk) views
    N = arrays[0].shape[0]
    if N:
        head = robot.Y_base(*(x[:chunk] for x in arrays[:3]))
        for j, c in enumerate(cols):
            off = np.ones(r, dtype=bool)
            off[c] = False
            if np.any(head[:, j, off]):
                raise ValueError(f"{robot.name}: Y_base row {j}: a probed zero is not zero")
    # small (m, chunk) products: threaded OpenBLAS only adds contention (20x on a busy 2-core
    # machine), so one thread; the evaluation itself is one C loop anyway
    with threadpool_limits(1, user_api="blas"):
        _accumulate(robot, arrays, ne, cols, blocks, buf, offsets, chunk, M)
    return ne


def _accumulate(
    robot,
    arrays: list[np.ndarray],
    ne: NormalEquations,
    cols: list[np.ndarray],
    blocks: list[np.ndarray],
    buf: np.ndarray,
    offsets: np.ndarray,
    chunk: int,
    stride: int,
) -> None:
    N, n = arrays[0].shape
    # each joint's sums over its nonzero columns, added into `ne` once at the end (not one
    # fancy-indexed update of the (r, r) matrix per joint and chunk)
    G = [np.zeros((len(c), len(c))) for c in cols]
    g = [np.zeros(len(c)) for c in cols]
    c2 = np.zeros(n)
    for k in range(0, N, chunk):
        sl = slice(k, k + chunk)
        m = min(chunk, N - k)
        robot.scatter("Y_base", tuple(x[sl] for x in arrays[:3]), buf, stride, offsets)
        tau_t = arrays[3][sl].T
        for j in range(n):
            X = blocks[j][:, :m]
            G[j] += X @ X.T  # one BLAS product of the nonzero columns only
            g[j] += X @ tau_t[j]
            c2[j] += float(tau_t[j] @ tau_t[j])
        ne.count(m)
    for j in range(n):
        ne.add_gram(j, cols[j], G[j], g[j], float(c2[j]))


def identify(
    robot,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    tau: np.ndarray,
    *,
    weighted: bool = True,
    chunk: int = 2048,
) -> Estimate:
    """Estimate theta_base of `robot` from samples (N, n) each (WLS, or OLS if not `weighted`;
    :meth:`NormalEquations.solve`)."""
    return normal_equations(robot, q, qd, qdd, tau, chunk).solve(weighted)
