"""The acceleration-free filtered regressor: ``Y_f theta = tau_f``, no joint acceleration.

With the momentum regressor (2.51) ``p = H qd = W(q, qd) theta`` and the generated
``Y_beta(q, qd) theta = g - C^T qd + F(qd)`` (table :mod:`regdyn.model.functions`), the
dynamics read ``tau = d/dt (W theta) + Y_beta theta``. Filter both sides by the first-order
low-pass ``F(s) = lam / (s + lam)``: since ``lam s / (s + lam) = lam (1 - F(s))``,

    tau_f = F[tau] = lam (W - F[W]) theta + F[Y_beta] theta = Y_f theta,
    Y_f = lam (W - W_f) + Y_beta_f,   W_f = F[W],  Y_beta_f = F[Y_beta]

(Slotine & Li 1989; the filtered "prediction" regressor of composite adaptation). Initial
states: ``W_f(0) = W(0)``, ``Y_beta_f(0) = 0``, ``tau_f(0) = 0``: then the identity holds from
t = 0 for any initial velocity (``lam (W - W_f)`` starts at 0, as ``F[d/dt W]`` does).

Discretization (samples ``dt`` apart): the trapezoidal rule on ``y' = lam (u - y)`` (Tustin),
``y_k = a y_{k-1} + b (u_k + u_{k-1})``, ``a = (1 - lam dt / 2) / (1 + lam dt / 2)``,
``b = (lam dt / 2) / (1 + lam dt / 2)``: exact for piecewise-linear u, local error
``dt^3 y''' / 12``, so the discrete ``Y_f theta - tau_f`` is O(dt^2) on smooth signals (second
order; ``tests/test_filtered.py`` measures the order). A torque held constant between samples
(a digital controller's) is filtered exactly by :func:`zoh_coefficients` instead.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["tustin_coefficients", "zoh_coefficients", "lowpass", "FilteredRegressor"]


def _check(lam: float, dt: float) -> tuple[float, float]:
    lam, dt = float(lam), float(dt)
    if not (math.isfinite(lam) and lam > 0):
        raise ValueError(f"lam: expected a positive filter bandwidth (rad/s), got {lam:g}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: expected a positive sample time (s), got {dt:g}")
    return lam, dt


def tustin_coefficients(lam: float, dt: float) -> tuple[float, float]:
    """(a, b) of ``y_k = a y_{k-1} + b (u_k + u_{k-1})``: lam / (s + lam) by the trapezoidal
    rule (second order). Raises ValueError for lam or dt not positive and finite."""
    lam, dt = _check(lam, dt)
    h = 0.5 * lam * dt
    return (1.0 - h) / (1.0 + h), h / (1.0 + h)


def zoh_coefficients(lam: float, dt: float) -> tuple[float, float]:
    """(a, c) of ``y_k = a y_{k-1} + c u_{k-1}``: lam / (s + lam) exact for u held constant
    over each sample interval (a = exp(-lam dt), c = 1 - a)."""
    lam, dt = _check(lam, dt)
    a = math.exp(-lam * dt)
    return a, 1.0 - a


def lowpass(
    u: np.ndarray, lam: float, dt: float, y0: Any = None, u_prev: Any = None
) -> tuple[np.ndarray, np.ndarray]:
    """Tustin low-pass of samples `u` (N, ...) along axis 0: (y (N, ...), last input).

    ``y_0 = y0`` (default 0) when `u_prev` is None (the start of a record), else the chunk
    continues a record: `y0` is the previous chunk's last output, `u_prev` its last input.
    """
    from scipy.signal import lfilter

    a, b = tustin_coefficients(lam, dt)
    u = np.asarray(u, dtype=float)
    y0 = np.zeros(u.shape[1:]) if y0 is None else np.asarray(y0, dtype=float)
    if u_prev is None:
        zi = y0 - b * u[0]  # direct form II transposed: y_0 = b u_0 + zi
    else:
        zi = b * np.asarray(u_prev, dtype=float) + a * y0
    y, _ = lfilter([b, b], [1.0, -a], u, axis=0, zi=zi[None])
    return y, u[-1]


class FilteredRegressor:
    """The filtered regressor sample by sample (a controller's, or a stream's), ``lam`` (1/s),
    sample time ``dt`` (s).

    :meth:`update` takes W_k (n, r), Y_beta_k (n, r) and the torque ``tau_prev`` (n,) that was
    held over the last interval (None on the first sample), and returns (Y_f (n, r),
    tau_f (n,)): W and Y_beta by Tustin, the held torque exactly (:func:`zoh_coefficients`).
    """

    def __init__(self, lam: float, dt: float) -> None:
        self.lam, self.dt = _check(lam, dt)
        self._a, self._b = tustin_coefficients(lam, dt)
        self._az, self._cz = zoh_coefficients(lam, dt)
        self.reset()

    def reset(self) -> None:
        self._W: np.ndarray | None = None  # last inputs and filter states
        self._Yb: np.ndarray | None = None
        self.W_f: np.ndarray | None = None
        self.Y_beta_f: np.ndarray | None = None
        self.tau_f: np.ndarray | None = None

    def update(
        self, W: np.ndarray, Y_beta: np.ndarray, tau_prev: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        W, Y_beta = np.asarray(W, dtype=float), np.asarray(Y_beta, dtype=float)
        if self._W is None or self.W_f is None or self.Y_beta_f is None or self.tau_f is None:
            self.W_f, self.Y_beta_f = W.copy(), np.zeros_like(Y_beta)
            self.tau_f = np.zeros(W.shape[0])
        else:
            a, b = self._a, self._b
            self.W_f = a * self.W_f + b * (W + self._W)
            self.Y_beta_f = a * self.Y_beta_f + b * (Y_beta + self._Yb)
            if tau_prev is not None:
                self.tau_f = self._az * self.tau_f + self._cz * np.asarray(tau_prev, dtype=float)
        self._W, self._Yb = W, Y_beta
        return self.lam * (W - self.W_f) + self.Y_beta_f, self.tau_f
