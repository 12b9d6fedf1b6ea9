"""The closed form is the Lagrangian route: an independent Euler-Lagrange derivation agrees.

Written here from the thesis's link quantities alone, without regdyn's kinematics: world poses of
the link frames from the DH table, then per body (2.44)-(2.47)

    k = 1/2 m |v + w x p|^2 + 1/2 w^T cI w,     u = -m g^T (o + R p)

(v, w the frame's velocity and angular velocity in body axes, (2.45)-(2.46)), written linearly in
the 16 parameters (2.97) by (2.41)-(2.42): m |w x p|^2 = |w|^2 m|p|^2 - w^T (m p p^T) w. The
Lagrangian is summed over the bodies (2.30)-(2.31), Lagrange's equations (2.32) are applied with
CasADi's automatic differentiation (d/dt f(q, qd) = f_q qd + f_qd qdd), and each column of Y is
the coefficient of its parameter, (2.33)-(2.36). The momentum dL/dqd gives W of (2.51) the same
way. (Blind symbolic differentiation of the Lagrangian is what derive/ avoids; with SymPy it
would take minutes already at 4 DOF.)
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from regdyn.derive.functions import derive_W, derive_Y, model_from_spec
from regdyn.model.parameters import BODY16
from regdyn.model.spec import RobotSpec, load_spec

ROOT = Path(__file__).resolve().parent.parent
CASES = {
    p.stem: p
    for p in sorted((ROOT / "robots").glob("*.yaml"))
    + sorted((ROOT / "tests/specs").glob("*.yaml"))
}


def _rx(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(
        ca.horzcat(1, 0, 0, 0),
        ca.horzcat(0, c, -s, 0),
        ca.horzcat(0, s, c, 0),
        ca.horzcat(0, 0, 0, 1),
    )


def _rz(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(
        ca.horzcat(c, -s, 0, 0),
        ca.horzcat(s, c, 0, 0),
        ca.horzcat(0, 0, 1, 0),
        ca.horzcat(0, 0, 0, 1),
    )


def _tr(x, y, z):
    T = ca.SX.eye(4)
    T[0, 3], T[1, 3], T[2, 3] = x, y, z
    return T


def _dh(spec: RobotSpec, q):
    """World poses of link frames 1..n straight from the DH table (textbook formulas)."""
    T, out = ca.SX.eye(4), []
    for i, lk in enumerate(spec.links):
        alpha, theta = spec.to_rad(lk.alpha), spec.to_rad(lk.theta)
        th = q[i] + theta if lk.joint == "revolute" else theta
        d = lk.d if lk.joint == "revolute" else q[i] + lk.d
        if spec.convention == "modified":
            A = _rx(alpha) @ _tr(lk.a, 0, 0) @ _rz(th) @ _tr(0, 0, d)
        else:
            A = _rz(th) @ _tr(0, 0, d) @ _tr(lk.a, 0, 0) @ _rx(alpha)
        T = T @ A
        out.append(T)
    return out


@cache
def lagrange(name: str):
    """Numeric Y(q, qd, qdd) and W(q, qd) by the Euler-Lagrange equations, body columns."""
    spec = load_spec(CASES[name])
    n = spec.n
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    frames = _dh(spec, q)
    if spec.payload is not None:
        frames = frames + [frames[-1]]
    g = ca.DM(spec.gravity)
    theta = ca.SX.sym("theta", 16 * len(frames))
    L = 0
    for b, T in enumerate(frames):
        th = dict(zip(BODY16, ca.vertsplit(theta[16 * b : 16 * b + 16])))
        R, o = T[:3, :3], T[:3, 3]
        Rdot = ca.reshape(ca.jacobian(ca.vec(R), q) @ qd, 3, 3)
        Wm = R.T @ Rdot  # body-axes angular velocity, skew form
        w = ca.vertcat(Wm[2, 1], Wm[0, 2], Wm[1, 0])
        v = R.T @ (ca.jacobian(o, q) @ qd)
        mp = ca.vertcat(th["mpx"], th["mpy"], th["mpz"])
        mpp = ca.vertcat(
            ca.horzcat(th["mpxx"], th["mpxy"], th["mpxz"]),
            ca.horzcat(th["mpxy"], th["mpyy"], th["mpyz"]),
            ca.horzcat(th["mpxz"], th["mpyz"], th["mpzz"]),
        )
        Ic = ca.vertcat(
            ca.horzcat(th["Ixx"], -th["Ixy"], -th["Ixz"]),
            ca.horzcat(-th["Ixy"], th["Iyy"], -th["Iyz"]),
            ca.horzcat(-th["Ixz"], -th["Iyz"], th["Izz"]),
        )
        k = (
            th["m"] * ca.dot(v, v) / 2
            + ca.dot(v, ca.cross(w, mp))
            + (ca.dot(w, w) * ca.trace(mpp) - ca.dot(w, mpp @ w)) / 2
            + ca.dot(w, Ic @ w) / 2
        )
        u = -ca.dot(g, th["m"] * o + R @ mp)
        L = L + k - u
    p = ca.gradient(L, qd)  # momentum, (2.48)
    tau = ca.jacobian(p, q) @ qd + ca.jacobian(p, qd) @ qdd - ca.gradient(L, q)  # (2.32)
    fY = ca.Function("Y", [q, qd, qdd], [ca.jacobian(tau, theta)])
    fW = ca.Function("W", [q, qd], [ca.jacobian(p, theta)])
    return spec, fY, fW, int(theta.numel())


@pytest.mark.parametrize("name", list(CASES))
def test_closed_form_equals_euler_lagrange(name):
    spec, fY, fW, nb = lagrange(name)
    model = model_from_spec(spec)
    Y = derive_Y(model, "closed").finish().compile_python()
    W = derive_W(model, "closed").finish().compile_python()
    rng = np.random.default_rng(11)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-2, 2, (3, spec.n))
        ours = Y(q, qd, qdd)["Y"][:, :nb]  # body columns (joint terms are not in L)
        ref = np.asarray(fY(q, qd, qdd), dtype=float)
        assert np.linalg.norm(ours - ref) <= 1e-9 * max(1.0, np.linalg.norm(ref))
        ours_w = W(q, qd)["W"][:, :nb]
        ref_w = np.asarray(fW(q, qd), dtype=float)
        assert np.linalg.norm(ours_w - ref_w) <= 1e-9 * max(1.0, np.linalg.norm(ref_w))
