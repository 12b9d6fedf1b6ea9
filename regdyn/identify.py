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
  definite by a stated margin (which implies m > 0 and the triangle inequality) and the joint
  terms >= 0, regularized toward the spec's own parameters by the log-det divergence of each
  body's pseudo-inertia: one convex program in CVXPY, solved by Clarabel.

The least squares live in :mod:`regdyn.identify_lsq`, the consistent fit in
:mod:`regdyn.identify_consistent`, the identifiability report and the JSON / CSV results in
:mod:`regdyn.identify_report`; everything is importable from here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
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
    "joint_columns",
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
    # one SVD of a (samples n, r) matrix per evaluation: threaded OpenBLAS only adds contention
    # (0.28 s instead of 1.6 ms per SVD on a busy 2-core machine), as in normal_equations
    with threadpool_limits(1, user_api="blas"):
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

    from regdyn.identify_filtered import check_uniform

    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or not np.isfinite(t).all():
        raise ValueError(f"t: expected finite times (N,), got shape {t.shape}")
    if t.size < 3 * (order + 1) + 1:
        raise ValueError(f"t: {t.size} samples; the filter needs at least {3 * (order + 1) + 1}")
    fs = 1.0 / check_uniform(t)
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


# the least squares and the consistent fit live in their own modules (this one's size);
# re-exported here, where they have always been imported from
from regdyn.identify_consistent import (  # noqa: E402
    MARGIN,
    PRIOR_WEIGHT,
    InaccurateSolution,
    consistent,
    divergence,
    pseudo_inertia,
)
from regdyn.identify_lsq import (  # noqa: E402
    Estimate,
    NormalEquations,
    identify,
    joint_columns,
    normal_equations,
)
