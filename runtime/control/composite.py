"""Composite adaptive control (Slotine & Li 1989) on the modified Slotine-Li law (2.108)-(2.115).

The plain law adapts on the tracking error s alone, (2.112). The composite law adds the
prediction error of the acceleration-free filtered model, ``e = Y_f theta_hat - tau_f``
(:mod:`regdyn.runtime.filtered`: ``Y_f = lam_f (W - W_f) + Y_beta_f`` with the generated W
(2.51) and Y_beta, ``tau_f`` the filtered applied torque; ``Y_f theta = tau_f`` exactly, so
``e = Y_f P p_tilde``), with a least-squares gain G(t) and bounded-gain forgetting::

    tau = Y(q, qd, qdd_r) theta_hat - K s                                (2.111), (2.115)
    p_hat_dot = -G ((Y P)^T s + (Y_f P)^T R e)
    d/dt G^-1 = (Y_f P)^T R (Y_f P) - beta G^-1,   beta = beta0 (1 - ||G|| / k0)

With ``V = 1/2 (s^T H s + p_tilde^T G^-1 p_tilde)`` (2.113 with G for Gamma):
``V_dot = -s^T (K - C_bar) s - 1/2 e^T R e - beta/2 p_tilde^T G^-1 p_tilde`` (2.114 plus the
two new terms, both <= 0): the prediction error is driven to zero too, which is what
identifies the parameters sooner. ``G(0) = Gamma`` and ``k0 = ||Gamma||`` (Frobenius) by
default, so ``||G|| <= k0`` throughout and beta >= 0 (the forgetting only restores the gain the
information term took). With ``R = 0`` (``prediction=False``) G stays Gamma and the law is the
plain modified Slotine-Li (tests/test_composite.py holds them equal to 1e-12 over a run).
The gain's norm is the Frobenius norm (closed form, as the fused C step computes it; it is
monotone on positive semidefinite matrices, which is what keeps ``||G|| <= k0``).

Discrete time (one sample ``dt``): the information form ``G^-1 <- (1 - dt beta) G^-1 +
dt (Y_f P)^T R (Y_f P)`` stays positive definite for ``dt beta0 < 1``, then the Euler step of
``p_hat`` and the bounds' projection as in :meth:`.base.Adaptive._advance`; the applied torque
is held over the sample, so ``tau_f`` is filtered exactly (zero-order hold) and W, Y_beta by
Tustin (second order).

``fused=True`` runs the generated step ``composite_slotine_li`` (``derive/control_composite.py``):
one C call per sample advances the whole law state (estimate, filters, gain) and returns tau.
Its state vector ``z_c`` (:func:`regdyn.model.steps.composite_state_layout`) lives in the
object. The step takes the information step above in covariance form (the matrix inversion
lemma, an n x n inverse per sample), with G in the adapted coordinates and their directions
``P_u`` in the spec's unknown entries a constant, so any adapted coordinates within those
entries run fused (one payload mass as well as the entries themselves); equal to this law's
equations to 1e-12 relative (tests/test_fused_composite.py).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from regdyn.model.steps import composite_state_layout
from regdyn.runtime.filtered import FilteredRegressor, tustin_coefficients, zoh_coefficients

from .adaptive import ModifiedSlotineLi
from .base import Adaptation, DynamicsModel
from .fused import FusedStep, FusedUpdate
from .gains import apply
from .records import JointReference, JointState

if TYPE_CHECKING:  # pragma: no cover
    from typing_extensions import Unpack  # Python >= 3.11: typing.Unpack

__all__ = ["CompositeSlotineLi"]


class CompositeSlotineLi(ModifiedSlotineLi):
    """Composite modified Slotine-Li: the update driven by s and by ``Y_f theta_hat - tau_f``.

    Args:
        model: dynamics model (needs ``Y``, ``W``, ``Y_beta``: a generated robot). Lambda, K,
            Gamma, dt, theta0, unknown, bounds: as :class:`.ModifiedSlotineLi` (Gamma is G(0)).
        lam_f: the prediction filter's bandwidth lam / (s + lam) (1/s), positive.
        R: weight of the prediction error ((rad/s) / (N m)^2 per N m: makes ``Y_f^T R e``
            comparable to ``Y^T s``), a scalar or (n,) >= 0; 0 switches the prediction off.
        beta0: forgetting rate (1/s), >= 0 with ``dt beta0 < 1``. k0: gain bound (default
            ``||Gamma||``), at least ``||Gamma||``.
        prediction: False sets R = 0 (the control: the plain law).

    Raises:
        ValueError: a gain out of range (named); ``fused=True`` with adapted coordinates
            that move a theta entry outside the spec's unknown ones, or more of them than
            those entries. (Euclidean geometry only.)
    """

    _zc: np.ndarray | None = None

    def __init__(
        self,
        model: DynamicsModel,
        Lambda: float | np.ndarray,
        K: float | np.ndarray,
        Gamma: float | np.ndarray,
        lam_f: float,
        R: Any = 1.0,
        beta0: float = 1.0,
        k0: float | None = None,
        prediction: bool = True,
        dt: float = 0.005,
        **adaptation: Unpack[Adaptation],
    ) -> None:
        fused = bool(adaptation.pop("fused", False))  # not the plain law's step: ours below
        super().__init__(model, Lambda, K, Gamma, dt, **adaptation)
        R = np.broadcast_to(np.asarray(R, dtype=float), (self.n,)).copy()
        if not (np.isfinite(R).all() and (R >= 0).all()):
            raise ValueError(f"R: expected weights >= 0 (scalar or ({self.n},)), got {R}")
        self.R = R if prediction else np.zeros(self.n)
        if not (np.isfinite(beta0) and 0 <= beta0 and beta0 * self.dt < 1):
            raise ValueError(f"beta0: expected 0 <= beta0 < 1 / dt (1/s), got {beta0!r}")
        self.beta0 = float(beta0)
        norm = float(np.linalg.norm(self.Gamma))
        self.k0 = norm if k0 is None else float(k0)
        if not (np.isfinite(self.k0) and self.k0 >= norm * (1 - 1e-12)):
            raise ValueError(f"k0: the gain bound must be >= ||Gamma|| = {norm:g}, got {k0!r}")
        self._filter = FilteredRegressor(lam_f, self.dt)
        self.reset()
        if fused:
            self._fuse_composite()

    def _fuse_composite(self) -> None:
        """Bind the generated step ``composite_slotine_li`` (its constants checked once)."""
        model: Any = self.model
        u_columns = np.asarray(getattr(model, "u_columns", np.flatnonzero(model.unknown)))
        upd = FusedUpdate(self.unknowns, self.Gamma, self.bounds, u_columns, "CompositeSlotineLi")
        lam, dt = self._filter.lam, self.dt
        consts = {"Lambda": self.Lambda, "K": self.K, "R_w": self.R, "dt": dt}
        consts["filt"] = np.array([lam, *tustin_coefficients(lam, dt), *zoh_coefficients(lam, dt)])
        consts["forget"] = np.array([self.beta0, self.k0])
        P_u = self.unknowns.P[u_columns]
        if P_u.shape[1] > len(u_columns):  # G is zero-padded into the r_u x r_u block
            raise ValueError(
                f"fused=True: CompositeSlotineLi: {P_u.shape[1]} adapted coordinates for the "
                f"spec's {len(u_columns)} unknown entries (the fused gain holds at most that "
                "many); use fewer coordinates or fused=False"
            )
        consts["P_u"] = np.zeros((len(u_columns), len(u_columns)))
        consts["P_u"][:, : P_u.shape[1]] = P_u  # zero columns after p's: G zero-padded
        consts["theta_u_min"], consts["theta_u_max"] = upd.lo, upd.hi
        live = ("q", "qd", "q_des", "qd_des", "qdd_des", "theta_hat", "z_c")
        self._fuse(self.model, "composite_slotine_li", live, consts)
        self._fupd = upd
        self.reset()

    @property
    def G(self) -> np.ndarray:
        """(p, p) the current least-squares gain (a copy when fused)."""
        if self._zc is not None:
            off, size = self._layout["G"]
            ru, p = round(size**0.5), self._G.shape[0]
            return self._zc[off : off + size].reshape((ru, ru), order="F")[:p, :p].copy()
        return self._G

    def _step_fused(
        self, state: JointState, desired: Any, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """:meth:`step` on the generated step: the estimate and the law's state advance."""
        f: FusedStep = self._fused  # type: ignore[assignment]  # set by _fuse
        pre = state[: self._n_state] + desired[: self._n_desired]
        args = pre + f.gains + (self._th, self._zc) + f.adapt
        r = f.fn(*args)
        if r is None:
            r = f.explain(args)
        tau, self._th, self._zc = r
        return tau

    def reset(self) -> None:
        super().reset()
        if not hasattr(self, "_filter"):
            return  # the base constructor's reset, before the filter exists
        self._filter.reset()
        self._G = np.array(self.Gamma, dtype=float)
        self._Ginv = np.linalg.inv(self._G)
        self._tau_prev: np.ndarray | None = None
        self.prediction_error = np.zeros(self.n)
        if self._fused is not None:  # the fused step's state: the same start
            ru, p = self._fupd.Gamma_u.shape[0], self._G.shape[0]
            self._layout = lay = composite_state_layout(self.n, ru)
            z = np.zeros(lay["size"][1])
            G = np.zeros((ru, ru))
            G[:p, :p] = self._G  # Gamma in p, zero-padded
            off, size = lay["G"]
            z[off : off + size] = G.ravel(order="F")
            self._zc = z

    def equations(
        self, state: JointState, desired: JointReference, wrench: np.ndarray | None = None
    ) -> np.ndarray:
        """(2.115) torque (n,) N m, then one step of the composite update."""
        q, qd = state.q, state.qd
        _, qdd_r, s = self.reference(state, desired)  # (1.36)
        Y = self.model.Y(q, qd, qdd_r)
        Yu = self._Yu(Y)
        tau = self._torque(Y, Yu) - apply(self._k, s)
        model: Any = self.model
        Yf, tau_f = self._filter.update(model.W(q, qd), model.Y_beta(q, qd), self._tau_prev)
        Yfu = self._Yu(Yf)
        e = self._torque(Yf, Yfu) - tau_f  # Y_f theta_hat - tau_f
        self.prediction_error = e
        Re = self.R * e
        info = Yfu.T @ (self.R[:, None] * Yfu)
        beta = self.beta0 * max(0.0, 1.0 - float(np.linalg.norm(self._G)) / self.k0)
        if info.any() or beta:  # with R = 0 and G at its bound, G stays Gamma exactly
            self._Ginv = (1.0 - self.dt * beta) * self._Ginv + self.dt * info
            self._G = np.linalg.inv(self._Ginv)
        p = self.p_hat - self.dt * (self._G @ (s @ Yu + Re @ Yfu))
        if self.bounds is not None:
            np.clip(p, self.bounds[0], self.bounds[1], out=p)
        self.p_hat = p
        self._tau_prev = tau
        return tau
