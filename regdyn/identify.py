"""Parameter identification on the base regressor: excitation, derivatives, streaming least squares.

The model is ``tau = Y_base(q, qd, qdd) theta_base + noise`` with the generated ``Y_base``
(``theta_base = K theta``, ``Y = Y_base K``; the columns of Y that are identifiable, (2.70)-(2.72)).

- Excitation: per joint a finite Fourier series (the usual identification practice, Swevers et
  al. 1997) ``q_j(t) = q0_j + sum_l a_jl/(l wf) sin(l wf t) - b_jl/(l wf) cos(l wf t)``, periodic
  with base frequency ``wf``; :func:`optimize_excitation` minimizes the condition number of the
  stacked ``Y_base`` (SciPy, L-BFGS-B) with every candidate scaled down until it meets the joint
  position, velocity and acceleration limits, so the optimum is always feasible.
- Data: :func:`derivatives` gives qd and qdd from sampled q by a zero-phase Butterworth low-pass
  (``scipy.signal.sosfiltfilt``) and central differences; tau stays as measured (filtering it
  biases the Coulomb terms).
- Estimates: :class:`NormalEquations` accumulates ``Y_j^T Y_j``, ``Y_j^T tau_j`` and
  ``tau_j^T tau_j`` per joint j over chunks of the batched C regressor, so memory does not grow
  with the number of samples; :meth:`NormalEquations.solve` gives ordinary least squares and,
  with per-joint weights ``1 / sigma_j^2`` from the OLS residuals, weighted least squares, each
  with standard deviations from the covariance ``sigma^2 (Y^T Y)^-1`` / ``(Y^T W Y)^-1``.
  WLS is the default: one pooled sigma weighs every joint's N m alike, so the small wrist
  torques are fitted to a few tens of % on a UR3; WLS fits them like the others.

- Physically consistent estimates: :func:`consistent` solves the same least squares over the
  full standard parameters (10 per body, then armature, viscous, Coulomb per joint) mapped to
  the base ones, ``theta_base = K N theta10``, with every body's 4x4 pseudo-inertia positive
  semi-definite (which implies m >= 0 and the triangle inequality) and the joint terms >= 0:
  a semidefinite program in CVXPY, solved by Clarabel.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from regdyn.runtime.control.records import JointReference

__all__ = [
    "FourierTrajectory",
    "optimize_excitation",
    "limit_scale",
    "derivatives",
    "filter_samples",
    "NormalEquations",
    "Estimate",
    "identify",
    "normal_equations",
    "consistent",
    "pseudo_inertia",
    "divergence",
    "InaccurateSolution",
    "MARGIN",
    "PRIOR_WEIGHT",
]


@dataclass(frozen=True)
class FourierTrajectory:
    """Finite Fourier-series joint trajectory: `a`, `b` (n, L) rad/s, `q0` (n,) rad, `wf` rad/s.

    Calling it with t (s) gives a ``JointReference(q, qd, qdd)``, (n,) each: the simulation's
    trajectory protocol (:func:`regdyn.runtime.sim.simulate`).
    """

    a: np.ndarray
    b: np.ndarray
    q0: np.ndarray
    wf: float

    def __call__(self, t: float) -> JointReference:
        q, qd, qdd = self.sample(np.array([t]))
        return JointReference(q[0], qd[0], qdd[0])

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd), each (N, n), at times `t` (N,) s."""
        t = np.asarray(t, dtype=float)
        L = self.a.shape[1]
        w = self.wf * np.arange(1, L + 1)  # (L,)
        s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))  # (N, L)
        q = self.q0 + (s / w) @ self.a.T - (c / w) @ self.b.T
        qd = c @ self.a.T + s @ self.b.T
        qdd = (-s * w) @ self.a.T + (c * w) @ self.b.T
        return q, qd, qdd

    @property
    def period(self) -> float:
        """One period 2 pi / wf (s)."""
        return 2 * np.pi / self.wf

    def scaled(self, k: float) -> FourierTrajectory:
        """The same shape with every amplitude times `k` (q - q0, qd and qdd scale by k)."""
        return FourierTrajectory(self.a * k, self.b * k, self.q0, self.wf)


def limit_scale(
    traj: FourierTrajectory,
    t: np.ndarray,
    q_range: np.ndarray,
    qd_max: np.ndarray,
    qdd_max: np.ndarray,
) -> float:
    """The largest k <= 1 with |q - q0| <= q_range, |qd| <= qd_max, |qdd| <= qdd_max."""
    q, qd, qdd = traj.sample(t)
    peaks = (np.abs(q - traj.q0).max(0), np.abs(qd).max(0), np.abs(qdd).max(0))
    k = 1.0
    for peak, lim in zip(peaks, (q_range, qd_max, qdd_max), strict=True):
        with np.errstate(divide="ignore"):
            k = min(k, float(np.min(np.where(peak > 0, lim / peak, np.inf))))
    return k


def joint_limits(robot, margin: float = 0.1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q0, q_range, qd_max) for :func:`optimize_excitation` from `robot`'s limits (the spec's
    or URDF's ``limits``): the centre of each joint's range, its half-width shrunk by `margin`
    (a fraction), the velocity limit shrunk alike. Acceleration limits are not in a URDF; give
    them to the optimizer yourself.

    Raises:
        ValueError: naming the joints whose position or velocity limits are missing.
    """
    lim = robot.limits
    missing = [
        f"joint {j + 1} {k}"
        for j, d in enumerate(lim)
        for k in ("lower", "upper", "velocity")
        if k not in d
    ]
    if missing:
        raise ValueError(f"{robot.name}: no limits for {', '.join(missing)} (pass them yourself)")
    lo, hi = (np.array([d[k] for d in lim]) for k in ("lower", "upper"))
    qd = np.array([d["velocity"] for d in lim])
    return (lo + hi) / 2, (1 - margin) * (hi - lo) / 2, (1 - margin) * qd


def optimize_excitation(
    Y_base: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    q0: np.ndarray,
    q_range: np.ndarray,
    qd_max: np.ndarray,
    qdd_max: np.ndarray,
    *,
    harmonics: int = 5,
    wf: float = 2 * np.pi * 0.1,
    samples: int = 200,
    seed: int = 0,
    maxiter: int = 200,
) -> tuple[FourierTrajectory, float]:
    """An excitation trajectory minimizing cond(stacked Y_base) within the limits.

    Args:
        Y_base: batched base regressor ``(N, n) x 3 -> (N, n, r_base)`` (a generated robot's).
        q0: (n,) centre configuration (rad); q_range (n,): allowed |q - q0| (rad);
            qd_max, qdd_max (n,): velocity (rad/s) and acceleration (rad/s^2) limits.
        harmonics, wf: L terms of base frequency wf (rad/s); period 2 pi / wf.
        samples: points per period where the condition number and the limits are evaluated.

    Returns:
        (trajectory, condition number reached).
    """
    from scipy.optimize import minimize

    q0 = np.asarray(q0, dtype=float)
    n = q0.size
    t = np.linspace(0.0, 2 * np.pi / wf, samples, endpoint=False)
    rng = np.random.default_rng(seed)

    def make(x: np.ndarray) -> FourierTrajectory:
        a, b = x.reshape(2, n, harmonics)
        raw = FourierTrajectory(a, b, q0, wf)
        return raw.scaled(limit_scale(raw, t, q_range, qd_max, qdd_max))

    def cond(x: np.ndarray) -> float:
        q, qd, qdd = make(x).sample(t)
        W = Y_base(q, qd, qdd).reshape(samples * n, -1)
        s = np.linalg.svd(W, compute_uv=False)
        return float(np.log(s[0] / max(s[-1], 1e-300)))

    x0 = rng.normal(size=2 * n * harmonics)
    res = minimize(cond, x0, method="L-BFGS-B", options={"maxiter": maxiter})
    best = res.x if res.fun <= cond(x0) else x0
    return make(best), float(np.exp(cond(best)))


def filter_samples(cutoff_hz: float, dt: float, order: int = 4) -> tuple[int, int]:
    """(samples needed, samples to drop at each end) for :func:`derivatives` at `cutoff_hz`
    (Hz) on samples `dt` (s) apart.

    The zero-phase filter's transient lasts about 3 / cutoff s at each end: those samples are
    dropped, and at least as many must remain in the middle, so a log needs 12 / cutoff s (and
    ``sosfiltfilt``'s 3 (order + 1) samples). Without this a cutoff of 1e-9 Hz kept only the
    transient and fitted 1e61 to a joint's armature, silently.
    """
    edge = math.ceil(min(3.0 / (cutoff_hz * dt), 1e15))
    return max(3 * (order + 1) + 1, 4 * edge), edge


def derivatives(
    t: np.ndarray,
    q: np.ndarray,
    tau: np.ndarray,
    cutoff_hz: float,
    order: int = 4,
    *,
    filter_tau: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(q, qd, qdd, tau) from uniformly sampled q and tau (N, n): zero-phase Butterworth of
    `order` at `cutoff_hz` (``sosfiltfilt``, so no delay) on q, then central differences
    (``np.gradient``) for qd and qdd.

    tau is returned as measured unless `filter_tau`: its noise enters least squares linearly and
    averages out, while the filter would smooth the Coulomb steps that ``Y``'s ``sign(qd)``
    keeps sharp, a bias of 2.2 % of the predicted torque on the PUMA 560 at 20 Hz, 100x the
    unfiltered fit's (``experiments/identification.py``).

    The filter's transient is not removed here: drop :func:`filter_samples`' edge at each end.

    Raises:
        ValueError: t not finite, not strictly increasing or not uniform, too few samples, or
            `cutoff_hz` not in (0, Nyquist) (each named).
    """
    from scipy.signal import butter, sosfiltfilt

    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or not np.isfinite(t).all():
        raise ValueError(f"t: expected finite times (N,), got shape {t.shape}")
    dt = np.diff(t)
    if t.size < 3 * (order + 1) + 1:
        raise ValueError(f"t: {t.size} samples; the filter needs at least {3 * (order + 1) + 1}")
    if not (dt > 0).all():
        k = int(np.flatnonzero(dt <= 0)[0])
        raise ValueError(f"t: not strictly increasing (t[{k + 1}] = {t[k + 1]:g} s after {t[k]:g})")
    if np.ptp(dt) > 1e-6 * dt.mean() + 8 * np.finfo(float).eps * float(np.abs(t).max()):
        raise ValueError(f"t: not uniformly spaced (steps {dt.min():g} to {dt.max():g} s)")
    fs = 1.0 / dt.mean()
    if not 0 < cutoff_hz < fs / 2:
        raise ValueError(f"cutoff_hz: {cutoff_hz} is not in (0, {fs / 2:g}) (Nyquist)")
    # second-order sections: the (b, a) form loses every digit at low cutoffs (0.01 Hz at 1 kHz
    # turned a unit sine into 6e10, silently); the sections give the same filter, stably
    sos = butter(order, cutoff_hz / (fs / 2), output="sos")
    qf = sosfiltfilt(sos, np.asarray(q, dtype=float), axis=0)
    qd = np.gradient(qf, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    tau = np.asarray(tau, dtype=float)
    return qf, qd, qdd, sosfiltfilt(sos, tau, axis=0) if filter_tau else tau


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
        G = X @ X.T  # (m, m): one BLAS product of the nonzero columns only
        self.A[j][np.ix_(cols, cols)] += G
        self.b[j, cols] += X @ tau_j
        self.c[j] += float(tau_j @ tau_j)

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

    The batched C ``Y_base`` writes `chunk` samples at a time straight into per-joint blocks of
    only its structurally nonzero columns (:func:`joint_columns`, through
    :meth:`~regdyn.runtime.robot.Robot.scatter`): each block is a contiguous (m_j, chunk)
    matrix, so every Gram product is one BLAS call on no zero column, with no copy or transpose
    of the regressor. Memory is O(chunk), whatever N.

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
    for j, c in enumerate(cols):
        offsets[j + c * n] = (start[j] + np.arange(len(c))) * chunk
    buf = np.zeros(int(start[-1]) * chunk)
    blocks = [buf[start[j] * chunk : start[j + 1] * chunk].reshape(-1, chunk) for j in range(n)]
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
        _accumulate(robot, arrays, ne, cols, blocks, buf, offsets, chunk)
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
) -> None:
    N, n = arrays[0].shape
    for k in range(0, N, chunk):
        sl = slice(k, k + chunk)
        m = min(chunk, N - k)
        robot.scatter("Y_base", tuple(x[sl] for x in arrays[:3]), buf, 1, offsets)
        tau_t = arrays[3][sl].T
        for j in range(n):
            ne.add_rows(j, cols[j], blocks[j][:, :m], tau_t[j])
        ne.count(m)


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


# the consistent fit and its prior live in their own module (this one's size); re-exported here
from regdyn.identify_consistent import (  # noqa: E402
    MARGIN,
    PRIOR_WEIGHT,
    InaccurateSolution,
    consistent,
    divergence,
    pseudo_inertia,
)
