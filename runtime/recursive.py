"""Numeric regressor by the thesis's recursive Algorithm 2.1, (2.87)-(2.106): O(n), numpy only.

This is the independent check of the symbolic derivation: it shares no code with ``derive/``
beyond the spec and the parameter layout. ``Y @ theta16(spec) == tau`` where tau is the inverse
dynamics including armature ``Ia qdd``, viscous ``Fv qd`` and Coulomb ``Fc sign(qd)`` friction
(plus the Coulomb offset ``Fo [qd != 0]`` when the spec's Coulomb friction is asymmetric).

Columns: 16 per body in the order (2.97) (links 1..n, then the payload as body n+1), each block
``[theta2 (m, m p), theta4 (m p p), theta3 (I about the COM, signs (A.9))]``, then
``[Ia_j, Fv_j, Fc_j]`` per joint, then ``Fo_j`` per joint for an asymmetric spec (see
:mod:`regdyn.model.parameters`).

Frames. The thesis recurses over link frames whose z axis is the joint axis (modified DH). Here
every joint is ``T_{i-1,i} = A_i Joint(q_i) B_i`` (:mod:`regdyn.model.chain`); the recursion runs
over the *joint frames* J_i (after ``A_i Joint(q_i)``, before ``B_i``), whose z axis is the joint
axis and whose origin lies on it, so (2.3)-(2.5), (2.103), (2.105), (2.106) hold as printed with
``R, P`` of ``B_{i-1} A_i Joint(q_i)``. A body's parameters live in its link frame L_i = J_i B_i:
its kinematics are carried from J_i into L_i (rigid transform), its blocks A_i (2.88),
Pi_i = [0 Phi_i E_i] (2.94), (2.91) are formed there, and mapped back to J_i as a force/moment
pair (moment about the J_i origin): ``A^J = R_B A^L``, ``Pi^J = R_B Pi^L + Omega(t_B) R_B A^L``.
For the modified convention B_i = I and this is the thesis's algorithm verbatim.

The thesis's (2.5a) (prismatic joint) is misprinted; used here:
``vdot_{i+1} = R^T (wdot_i x P + w_i x (w_i x P) + vdot_i) + 2 w_{i+1} x (d_dot e_z) + d_ddot e_z``.
Gravity enters as the base acceleration ``vdot_0 = -g``.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from regdyn.model.chain import chain_from_spec
from regdyn.model.parameters import layout

from .control.gains import as_vec

if TYPE_CHECKING:  # pragma: no cover
    from regdyn.model.spec import RobotSpec

__all__ = ["RecursiveRegressor", "regressor", "skew", "B_of", "Psi_of"]


# --- the thesis's small matrices, written out as printed (one 3-vector / 3x3 at a time) ----------


def skew(x) -> np.ndarray:
    """(A.7) Omega(x): ``Omega(x) y = x cross y``, shape (3, 3)."""
    x1, x2, x3 = x
    return np.array([[0.0, -x3, x2], [x3, 0.0, -x1], [-x2, x1, 0.0]])


def B_of(d) -> np.ndarray:
    """(A.12) B(d), shape (3, 6): ``cI d = B(d) theta3`` with theta3 = [Ixx Iyy Izz Ixy Ixz Iyz]."""
    d1, d2, d3 = d
    return np.array(
        [
            [d1, 0.0, 0.0, -d2, -d3, 0.0],
            [0.0, d2, 0.0, -d1, 0.0, -d3],
            [0.0, 0.0, d3, 0.0, -d1, -d2],
        ]
    )


# (A.19): Psi = Psi~ [e1 e5 e9 e2+e4 e3+e7 e6+e8] (e_k: columns of the 9x9 identity)
_SEL = np.zeros((9, 6))
for _col, _rows in enumerate(((0,), (4,), (8,), (1, 3), (2, 6), (5, 7))):
    _SEL[list(_rows), _col] = 1.0


def Psi_of(H) -> np.ndarray:
    """(A.14), (A.19) Psi(H), shape (3, 6): ``m p x (H p) = Psi theta4``."""
    h1, h2, h3 = np.asarray(H, dtype=float)
    z = np.zeros(3)
    Psi_t = np.block([[z, h3, -h2], [-h3, z, h1], [h2, -h1, z]])  # (A.14), 3x9
    return Psi_t @ _SEL


# Batched versions: each of the above is linear in its argument, so ``f(x).ravel() = x @ MAP``.
_SKEW_MAP = np.stack([skew(e).ravel() for e in np.eye(3)])  # (3, 9)
_B_MAP = np.stack([B_of(e).ravel() for e in np.eye(3)])  # (3, 18)
_PSI_MAP = np.stack([Psi_of(e.reshape(3, 3)).ravel() for e in np.eye(9)])  # (9, 18)
_EYE3 = np.eye(3)


def _skew_b(x: np.ndarray) -> np.ndarray:
    """Omega of each row of x (k, 3) -> (k, 3, 3)."""
    return (x @ _SKEW_MAP).reshape(-1, 3, 3)


def _vector(name: str, value: Any, n: int) -> tuple[np.ndarray, list[float]]:
    """`value` as a finite float array of shape (n,) (:func:`.control.gains.as_vec`) and as a
    list; ValueError naming `name`."""
    a = as_vec(value, n, name)
    lst = a.tolist()
    if not math.isfinite(sum(lst)) and not all(map(math.isfinite, lst)):
        raise ValueError(f"{name}: non-finite values {lst}")
    return a, lst


class RecursiveRegressor:
    """Algorithm 2.1 for one spec; spec-dependent constants are precomputed.

    ``rr = RecursiveRegressor(spec); Y = rr(q, qd, qdd)`` with Y of shape
    ``(n, 16 * bodies + 3 n)`` (+ n offset columns); q in rad / m, qd, qdd likewise per s, s^2.
    """

    def __init__(self, spec: RobotSpec) -> None:
        chain = chain_from_spec(spec)
        jps = chain.joints
        n = len(jps)
        self.spec = spec
        self.n = n
        lay = layout(spec)
        self.bodies = lay.bodies
        self.ncols = lay.size
        self.revolute = np.array([jp.revolute for jp in jps])
        self._rev = self.revolute.tolist()
        self._rev_f = self.revolute.astype(float)
        self._pri_f = 1.0 - self._rev_f
        self._Rz_template = np.zeros((n, 3, 3))
        self._Rz_template[:, 2, 2] = 1.0
        # J_{i-1} -> J_i at q = 0: C_i = B_{i-1} A_i (B_0 = I); then Rz(q_i) or Tz(q_i)
        placements = []
        prev_B = np.eye(4)
        for jp in jps:
            placements.append(prev_B @ jp.A.matrix)
            prev_B = jp.B.matrix
        C = np.array(placements)
        self._Rc = C[:, :3, :3].copy()
        self._tc = C[:, :3, 3].copy()
        self._Rc_z = self._Rc[:, :, 2].copy()  # prismatic axis in J_{i-1}
        # body b lives in link frame L_{link(b)} = J_{link(b)} B_{link(b)} (payload: link n)
        link_of = [min(b, n - 1) for b in range(self.bodies)]
        self._link_of = np.array(link_of)
        self._payload = self.bodies > n
        B = np.array([jps[k].B.matrix for k in link_of])
        Rb, tb = B[:, :3, :3], B[:, :3, 3]
        self._B_identity = bool(np.allclose(B, np.eye(4), rtol=0, atol=0))
        self._RbT = np.ascontiguousarray(Rb.transpose(0, 2, 1))
        self._tb = tb.copy()
        self._neg_skew_tb = -_skew_b(tb)
        # force/moment pair in L -> J (moment about the J origin): [[Rb, Omega(tb) Rb], [0, Rb]]
        XB = np.zeros((self.bodies, 6, 6))
        XB[:, :3, :3] = Rb
        XB[:, 3:, 3:] = Rb
        XB[:, :3, 3:] = _skew_b(tb) @ Rb
        self._XB = XB
        self._g = chain.base_gravity  # the spec's world gravity in the base frame, R_base^T g
        self._minus_g = (-self._g).tolist()
        # rows of the stacked [Pi~; A~] read by (2.106): e_z^T Pi~ (revolute) or e_z^T A~
        self._row = [2 if r else 5 for r in self._rev]
        # flat indices of Y's joint entries: [Ia_j] rows j, then [Fv_j], then [Fc_j]
        jflat = np.arange(n) * self.ncols + np.array([lay.joint_index(j, "Ia") for j in range(n)])
        self._nb = lay.joints_start  # the body columns: 16 per body (2.97)
        self._start = [lay.body_slice(b).start for b in range(n + 1)]  # body b's first column
        self._jflat = np.concatenate((jflat, jflat + 1, jflat + 2))
        # Coulomb offsets: [qd_j != 0] in row j, column Fo_j (asymmetric specs only)
        self._oj = np.array(lay.offsets, dtype=int)
        self._oflat = self._oj * self.ncols + np.array(
            [lay.joint_index(j, "Fo") for j in lay.offsets], dtype=int
        )

    # ------------------------------------------------------------------------------------------
    def __call__(self, q: Any, qd: Any, qdd: Any, gravity: bool = True) -> np.ndarray:
        """Y(q, qd, qdd) of (2.106) plus the joint columns, shape (n, 16 * bodies + 3 n (+ n)).

        Args:
            q, qd, qdd: joint positions, velocities, accelerations, shape (n,).
            gravity: include gravity (base acceleration -g); False gives H qdd + C qd + friction.

        Raises:
            ValueError: an argument is not of shape (n,) or not finite.
        """
        n = self.n
        q_a, q_l = _vector("q", q, n)
        qd_a, qd_l = _vector("qd", qd, n)
        qdd_a, qdd_l = _vector("qdd", qdd, n)

        # rotations R_i and positions P_i of J_i in J_{i-1}
        ang = q_a * self._rev_f
        Rz = self._Rz_template.copy()
        Rz[:, 0, 0] = Rz[:, 1, 1] = np.cos(ang)
        Rz[:, 1, 0] = np.sin(ang)
        Rz[:, 0, 1] = -Rz[:, 1, 0]
        R = self._Rc @ Rz
        P = self._tc + self._Rc_z * (q_a * self._pri_f)[:, None]

        # outward recursion (2.3)-(2.5), (2.3a)-(2.5a) over the joint frames, scalar floats
        kin = np.array(self._outward(R.tolist(), P.tolist(), qd_l, qdd_l, gravity))
        # kin (n, 9): w, wdot, vdot of J_i in J_i axes
        if self._payload:
            kin = kin[self._link_of]
        w, wd, vd = kin[:, 0:3], kin[:, 3:6], kin[:, 6:9]

        # carry the kinematics into the link frames L = J B (rigid): vdot at the L origin
        if not self._B_identity:
            tb = self._tb
            vd = (
                vd
                + (self._neg_skew_tb @ wd[:, :, None])[:, :, 0]  # wdot x tb
                + (w * tb).sum(1)[:, None] * w  # w x (w x tb) = (w.tb) w - |w|^2 tb
                - (w * w).sum(1)[:, None] * tb
            )
            wvv = self._RbT @ np.stack((w, wd, vd), axis=2)
            w, wd, vd = wvv[:, :, 0], wvv[:, :, 1], wvv[:, :, 2]

        blk = self._body_blocks(w, wd, vd)  # (bodies, 6, 16) = [Pi_b; A_b] in L_b
        if not self._B_identity:
            blk = self._XB @ blk  # -> J frames

        # inward recursion (2.103), (2.105) on S_i = [Pi~_i; A~_i] (6, 16 bodies), rows (2.106)
        # S holds every body's own block [Pi_b; A_b] in its columns from the start; after step i
        # its columns of bodies >= i are S_i (bodies < i are not yet part of it and not read).
        # The payload (body n+1) is rigid in L_n: R_{n,n+1} = I, P_{n,n+1} = 0.
        nb16 = self._nb
        Y = np.zeros((n, self.ncols))
        S = blk.transpose(1, 0, 2).reshape(6, nb16)  # a copy: [Pi_1 .. Pi_b; A_1 .. A_b]
        X = self._force_transforms(R, P)
        row = self._row
        for i in range(n - 1, -1, -1):
            own, lo = self._start[i], self._start[i + 1]
            if i < n - 1:  # (2.103), (2.105): S_i = X_{i,i+1} S_{i+1} + [.. Pi_i; A_i ..]
                S[:, lo:] = X[i + 1] @ S[:, lo:]
            Y[i, own:nb16] = S[row[i], own:]  # (2.106)

        # joint columns: Ia qdd, Fv qd, Fc sign(qd)
        Y.ravel()[self._jflat] = np.concatenate((qdd_a, qd_a, np.sign(qd_a)))
        if self._oj.size:  # Fo [qd != 0]
            Y.ravel()[self._oflat] = (qd_a[self._oj] != 0).astype(float)
        return Y

    # ------------------------------------------------------------------------------------------
    def _outward(self, R, P, qd, qdd, gravity: bool) -> list[list[float]]:
        """(2.3)-(2.5) / (2.3a)-(2.5a): [w, wdot, vdot] of every joint frame in its own axes."""
        w0 = w1 = w2 = 0.0
        a0 = a1 = a2 = 0.0  # wdot
        v0, v1, v2 = self._minus_g if gravity else (0.0, 0.0, 0.0)
        out = []
        for i, rev in enumerate(self._rev):
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R[i]
            p0, p1, p2 = P[i]
            # wdot x P + w x (w x P) + vdot (in J_{i-1})
            wp = w0 * p0 + w1 * p1 + w2 * p2
            ww = w0 * w0 + w1 * w1 + w2 * w2
            u0 = a1 * p2 - a2 * p1 + wp * w0 - ww * p0 + v0
            u1 = a2 * p0 - a0 * p2 + wp * w1 - ww * p1 + v1
            u2 = a0 * p1 - a1 * p0 + wp * w2 - ww * p2 + v2
            # R^T times w, wdot, u
            rw0 = r00 * w0 + r10 * w1 + r20 * w2
            rw1 = r01 * w0 + r11 * w1 + r21 * w2
            rw2 = r02 * w0 + r12 * w1 + r22 * w2
            ra0 = r00 * a0 + r10 * a1 + r20 * a2
            ra1 = r01 * a0 + r11 * a1 + r21 * a2
            ra2 = r02 * a0 + r12 * a1 + r22 * a2
            v0 = r00 * u0 + r10 * u1 + r20 * u2
            v1 = r01 * u0 + r11 * u1 + r21 * u2
            v2 = r02 * u0 + r12 * u1 + r22 * u2
            qdi, qddi = qd[i], qdd[i]
            if rev:
                # (2.3) w' = R^T w + qd e_z; (2.4) wdot' = R^T wdot + (R^T w) x qd e_z + qdd e_z
                w0, w1, w2 = rw0, rw1, rw2 + qdi
                a0, a1, a2 = ra0 + rw1 * qdi, ra1 - rw0 * qdi, ra2 + qddi
                # (2.5) vdot' = R^T u
            else:
                # (2.3a), (2.4a); (2.5a) corrected: + 2 w' x (d_dot e_z) + d_ddot e_z
                w0, w1, w2 = rw0, rw1, rw2
                a0, a1, a2 = ra0, ra1, ra2
                v0, v1, v2 = v0 + 2.0 * w1 * qdi, v1 - 2.0 * w0 * qdi, v2 + qddi
            out.append([w0, w1, w2, a0, a1, a2, v0, v1, v2])
        return out

    @staticmethod
    def _body_blocks(w: np.ndarray, wd: np.ndarray, vd: np.ndarray) -> np.ndarray:
        """Per body, in its link frame: ``[[0, Phi, E], [A, 0]]``, shape (bodies, 6, 16).

        A = [vdot, H] (2.88), H = Omega(wdot) + w w^T - |w|^2 I (2.89), E = B(wdot) + Omega(w) B(w)
        (2.91), Phi = [-Omega(vdot), Psi(H)] (2.94), so that F = A theta2 and the moment about
        the frame origin N + p x F = [0 Phi E] theta (2.92)-(2.96).
        """
        k = w.shape[0]
        H = _skew_b(wd) + w[:, :, None] * w[:, None, :] - (w * w).sum(1)[:, None, None] * _EYE3
        E = (wd @ _B_MAP).reshape(k, 3, 6) + _skew_b(w) @ (w @ _B_MAP).reshape(k, 3, 6)
        blk = np.zeros((k, 6, 16))
        blk[:, 0:3, 1:4] = -_skew_b(vd)
        blk[:, 0:3, 4:10] = (H.reshape(k, 9) @ _PSI_MAP).reshape(k, 3, 6)
        blk[:, 0:3, 10:16] = E
        blk[:, 3:6, 0] = vd
        blk[:, 3:6, 1:4] = H
        return blk

    @staticmethod
    def _force_transforms(R: np.ndarray, P: np.ndarray) -> np.ndarray:
        """(n, 6, 6) ``[[R, Omega(P) R], [0, R]]``: (2.105) and (2.103) as one product."""
        X = np.zeros((R.shape[0], 6, 6))
        X[:, :3, :3] = R
        X[:, 3:, 3:] = R
        X[:, :3, 3:] = _skew_b(P) @ R
        return X


@lru_cache(maxsize=32)
def _cached(spec: RobotSpec) -> RecursiveRegressor:
    return RecursiveRegressor(spec)


def regressor(
    spec_or_regressor: RobotSpec | RecursiveRegressor,
    q: Any,
    qd: Any,
    qdd: Any,
    gravity: bool = True,
) -> np.ndarray:
    """(2.106) Y16(q, qd, qdd), shape (n, layout size), with ``Y16 @ theta16(spec) = tau``.

    Args:
        spec_or_regressor: a RobotSpec (its RecursiveRegressor is built once and cached) or a
            RecursiveRegressor.
        q, qd, qdd: shape (n,). gravity: include gravity.
    """
    rr = (
        spec_or_regressor
        if isinstance(spec_or_regressor, RecursiveRegressor)
        else _cached(spec_or_regressor)
    )
    return rr(q, qd, qdd, gravity=gravity)
