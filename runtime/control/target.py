"""The target impedance (3.3) of chapter 3, its reference trajectory, the TIRT (3.8), and the SPR
filter pair of Appendix B that Algorithm 3.1's error analysis uses."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg

from .gains import check_dt, gain_matrix
from .records import TaskReference

__all__ = ["TargetImpedance", "TIRT", "spr_pair"]


class TargetImpedance:
    """(3.3) ``M (xdd - xdd_v) + B (xd - xd_v) + K (x - x_v) = -F_ext``: M (kg), B (N s/m),
    K (N/m) on the m task rows, each a scalar, (m,) diagonal or (m, m) positive definite."""

    def __init__(self, M: Any, B: Any, K: Any, m: int) -> None:
        self.m = int(m)
        self.M = gain_matrix("M", M, self.m)
        self.B = gain_matrix("B", B, self.m)
        self.K = gain_matrix("K", K, self.m)
        self.M_inv = np.linalg.inv(self.M)

    @property
    def diagonal(self) -> bool:
        return all(np.count_nonzero(A - np.diag(np.diag(A))) == 0 for A in (self.M, self.B, self.K))

    def xdd_star(
        self, x: np.ndarray, xd: np.ndarray, ref: TaskReference, F_ext: np.ndarray
    ) -> np.ndarray:
        """The acceleration (3.3) asks for: ``xdd_v + M^-1 (K (x_v - x) + B (xd_v - xd) - F)``."""
        return ref.xdd + self.M_inv @ (self.K @ (ref.x - x) + self.B @ (ref.xd - xd) - F_ext)


class TIRT:
    """(3.8) the target impedance reference trajectory, one control sample at a time.

    ``z = x_t - x_v`` obeys ``M zdd + B zd + K z = -F_hat`` with ``z(0) = zd(0) = 0``, whatever
    x_v is, so the TIRT is advanced exactly over a sample with the zero-order-held reading
    (``[z; zd]_{k+1} = Phi [z; zd]_k + Gam F_hat_k``, Phi and Gam from one matrix exponential);
    without a force ``z`` stays 0 and ``x_t = x_v``.
    """

    def __init__(self, imp: TargetImpedance, dt: float) -> None:
        m = imp.m
        self.imp, self.dt = imp, check_dt(dt)
        A = np.zeros((3 * m, 3 * m))  # [z; zd; F] with F held
        A[:m, m : 2 * m] = np.eye(m)
        A[m : 2 * m, :m] = -imp.M_inv @ imp.K
        A[m : 2 * m, m : 2 * m] = -imp.M_inv @ imp.B
        A[m : 2 * m, 2 * m :] = -imp.M_inv
        E = scipy.linalg.expm(A * self.dt)
        self._Phi, self._Gam = E[: 2 * m, : 2 * m], E[: 2 * m, 2 * m :]
        self.reset()

    @property
    def Phi(self) -> np.ndarray:
        """(2m, 2m) the exact transition of ``[z; zd]`` over one sample (a copy)."""
        return self._Phi.copy()

    @property
    def Gam(self) -> np.ndarray:
        """(2m, m) the input matrix of the held reading F_hat over one sample (a copy)."""
        return self._Gam.copy()

    def reset(self) -> None:
        self.z = np.zeros(2 * self.imp.m)

    def at(self, ref: TaskReference, F_hat: np.ndarray) -> TaskReference:
        """``(x_t, xd_t, xdd_t)`` now, with the current reading F_hat (for ``xdd_t``)."""
        m, imp = self.imp.m, self.imp
        z, zd = self.z[:m], self.z[m:]
        zdd = imp.M_inv @ (-F_hat - imp.B @ zd - imp.K @ z)
        return TaskReference(ref.x + z, ref.xd + zd, ref.xdd + zdd)

    def advance(self, F_hat: np.ndarray) -> None:
        """To the next sample, F_hat held."""
        self.z = self._Phi @ self.z + self._Gam @ F_hat


def spr_pair(k_n: float, b_n: float, psi: float) -> tuple[np.ndarray, np.ndarray]:
    """Appendix B: (P, Q) of one row, ``A^T P + P A = -Q``, ``P b = c^T`` for
    ``A = [[0, 1], [-k_n, -b_n]]``, ``b = [0, 1]``, ``c = [psi, 1]``, ``0 < psi < b_n``."""
    P = np.array([[k_n + psi * b_n, psi], [psi, 1.0]])
    Q = np.diag([2.0 * psi * k_n, 2.0 * (b_n - psi)])
    return P, Q
