"""Identification without joint accelerations: the filtered regressor, ``Y_f theta = tau_f``.

``tau = d/dt(W theta) + Y_beta theta`` (W the momentum regressor (2.51), Y_beta the generated
regressor of ``g - C^T qd + F(qd)``), filtered by ``lam / (s + lam)`` on both sides:
``Y_f = lam (W - W_f) + Y_beta_f``, ``tau_f = F[tau]`` (:mod:`regdyn.runtime.filtered`; the
Tustin filter on samples, second order). No qdd is formed and qd is never differentiated: qd
is measured, or one central difference of low-passed q. The same filter acts on the torque and
on every regressor column (the Coulomb ``sign(qd)`` included), so filtering biases nothing, as
it does for ``derivatives(filter_tau=True)``.

The base columns carry over: every direction that leaves Y unchanged leaves H, hence W and
Y_beta, unchanged, so ``W = W[:, base_columns] K`` and ``Y_beta = Y_beta[:, base_columns] K``
as for Y, and ``Y_f[:, base_columns] theta_base = tau_f``. The normal equations are those of
:class:`regdyn.identify_lsq.NormalEquations` (OLS / WLS, the same checks and statistics),
accumulated in chunks with the filter states carried over (memory O(chunk)).
"""

from __future__ import annotations

import math

import numpy as np
from threadpoolctl import threadpool_limits

from regdyn.identify_lsq import NormalEquations
from regdyn.runtime.filtered import lowpass

__all__ = ["filtered_normal_equations", "check_uniform"]


def check_uniform(t: np.ndarray) -> float:
    """The sample time (s) of uniformly spaced times `t` (N,).

    Raises:
        ValueError: ``t: ...`` when fewer than 2 samples, not finite, not strictly increasing
            or not uniform (the filtered regressor's filter assumes one sample time).
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.isfinite(t).all():
        raise ValueError(f"t: expected at least 2 finite times (N,), got shape {t.shape}")
    dt = np.diff(t)
    if not (dt > 0).all():
        k = int(np.flatnonzero(dt <= 0)[0])
        raise ValueError(f"t: not strictly increasing (t[{k + 1}] = {t[k + 1]:g} s after {t[k]:g})")
    if np.ptp(dt) > 1e-6 * dt.mean() + 8 * np.finfo(float).eps * float(np.abs(t).max()):
        raise ValueError(f"t: not uniformly spaced (steps {dt.min():g} to {dt.max():g} s)")
    return float(dt.mean())


def filtered_normal_equations(
    robot,
    q: np.ndarray,
    qd: np.ndarray,
    tau: np.ndarray,
    dt: float,
    lam: float,
    chunk: int = 2048,
) -> NormalEquations:
    """Normal equations of ``Y_f[:, base_columns] theta_base = tau_f`` over samples (N, n) each,
    `dt` s apart, filter bandwidth `lam` (rad/s); the filter starts at the first sample.

    Raises:
        ValueError: shapes differ, a value is not finite (named: array, sample, joint), or
            `lam`, `dt` not positive and finite.
    """
    if not (math.isfinite(lam) and lam > 0):
        raise ValueError(f"lam: expected a positive filter bandwidth (rad/s), got {lam:g}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: expected a positive sample time (s), got {dt:g}")
    arrays = [np.asarray(x, dtype=float) for x in (q, qd, tau)]
    n = robot.n
    for name, x in zip(("q", "qd", "tau"), arrays, strict=True):
        if x.ndim != 2 or x.shape[1] != n or x.shape[0] != arrays[0].shape[0]:
            raise ValueError(f"{name}: expected shape (N, {n}), got {x.shape}")
        bad = ~np.isfinite(x)
        if bad.any():
            k, j = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(
                f"{name}[{k}, {j}] (joint {j + 1}): {x[k, j]:g} is not finite "
                f"({int(bad.sum())} such values)"
            )
    q, qd, tau = arrays
    cols = np.asarray(robot.base_columns)
    ne = NormalEquations(n, cols.size, robot.theta_base_names)
    N = q.shape[0]
    if N:
        ne.still = [j for j in range(n) if np.ptp(q[:, j]) == 0]
    state: dict[str, tuple] = {}  # per filtered signal: (last output, last input)

    def filt(key: str, u: np.ndarray, y0: np.ndarray | None = None) -> np.ndarray:
        if key in state:
            y, last = lowpass(u, lam, dt, *state[key])
        else:
            y, last = lowpass(u, lam, dt, y0)
        state[key] = (y[-1], last)
        return y

    with threadpool_limits(1, user_api="blas"):
        for k in range(0, N, chunk):
            sl = slice(k, k + chunk)
            W = robot.W(q[sl], qd[sl])[:, :, cols]
            Yb = robot.Y_beta(q[sl], qd[sl])[:, :, cols]
            Yf = lam * (W - filt("W", W, W[0])) + filt("Y_beta", Yb)
            ne.add(Yf, filt("tau", tau[sl]))
    return ne
