"""The acceleration-free filtered regressor (issue 20 part 2): ``Y_beta`` and ``Y_f``.

Held-out robots: vendor URDFs of ``example-robot-data`` (tests/test_urdf.py's sub-chains and
the 6-DOF UR5), generated into a temporary folder; the oracle is Pinocchio's own model of the
URDF, never regdyn's chain. Thresholds fixed before the runs:

* ``Y_beta theta == g - C^T qd + friction`` (``computeGeneralizedGravity``,
  ``computeCoriolisMatrix``, the URDF's damping and friction) at seeded random states, 1e-9
  relative; ``W theta == H qd`` (crba) likewise; so ``tau = d/dt(W theta) + Y_beta theta``.
* ``Y_f theta`` against the filtered ``Y(q, qd, qdd) theta`` of a simulated run (Pinocchio's
  ``aba`` under a smooth PD + gravity law, integrated by DOP853 at 1e-12, the exact
  ``tau_f = F[tau]`` integrated with it): the Tustin filter is second order
  (runtime/filtered.py), so the error at sample time h is below the trapezoidal rule's
  ``h^2 / (12 lam) max|y'''|`` summed over the three filtered signals (with y''' from the
  samples), and halving h divides it by 4 (observed order within 2 +- 0.25).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from regdyn.derive.generate import generate
from regdyn.runtime.filtered import FilteredRegressor, lowpass
from regdyn.runtime.loader import load_folder
from regdyn.urdf import spec_from_urdf
from tests.test_urdf import CASES, Reference

RTOL = 1e-9
HELD_OUT = ("panda3", "ur5_3", "talos_arm4", "ur5")
LAM = 30.0  # 1/s, the filter's bandwidth


def _held_out(name: str, tmp_path_factory):
    urdf, base, tip = CASES[name]
    out = tmp_path_factory.mktemp(name)
    text, _ = spec_from_urdf(urdf, base, tip, name)
    (out / f"{name}.yaml").write_text(text)
    robot = load_folder(generate(out / f"{name}.yaml", out / "gen"))
    return name, robot, Reference(urdf, base, tip)


@pytest.fixture(scope="module", params=HELD_OUT)
def case(request, tmp_path_factory):
    return _held_out(request.param, tmp_path_factory)


@pytest.fixture(scope="module")
def ur5_3(tmp_path_factory):
    """One held-out arm for the simulated run (the identity does not depend on the robot)."""
    return _held_out("ur5_3", tmp_path_factory)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12))


def test_Y_beta_and_W_match_pinocchio(case):
    name, r, ref = case
    m, d = ref.model, ref.data
    rng = np.random.default_rng(len(name))
    for k in range(10):
        q, qd = rng.uniform(-1.5, 1.5, m.nq), rng.uniform(-2.0, 2.0, m.nv)
        g = pin.computeGeneralizedGravity(m, d, q)
        C = pin.computeCoriolisMatrix(m, d, q, qd)
        beta = g - C.T @ qd + ref.friction(qd)
        assert _rel(r.Y_beta(q, qd) @ r.theta, beta) <= RTOL, (name, k)
        H = pin.crba(m, d, q)
        H = np.triu(H) + np.triu(H, 1).T
        assert _rel(r.W(q, qd) @ r.theta, H @ qd) <= RTOL, (name, k)
    # batched: one C loop, same values
    q, qd = rng.uniform(-1.5, 1.5, (7, m.nq)), rng.uniform(-2.0, 2.0, (7, m.nv))
    assert np.allclose(r.Y_beta(q, qd), np.stack([r.Y_beta(*x) for x in zip(q, qd)]), rtol=1e-14)


def _simulate(ref: Reference, T: float, h: float):
    """Samples every h of a smooth closed-loop run and the exact filtered torque."""
    m, d = ref.model, ref.data
    n = m.nv
    w = np.linspace(1.0, 2.0, n)

    def q_des(t):
        return 0.5 * np.sin(w * t), 0.5 * w * np.cos(w * t)

    def torque(t, q, qd):
        qr, qdr = q_des(t)
        return pin.computeGeneralizedGravity(m, d, q) + 40.0 * (qr - q) + 8.0 * (qdr - qd)

    def rhs(t, x):
        q, qd, tau_f = x[:n], x[n : 2 * n], x[2 * n :]
        tau = torque(t, q, qd)
        qdd = pin.aba(m, d, q, qd, tau - ref.friction(qd))
        return np.concatenate([qd, qdd, LAM * (tau - tau_f)])

    t = np.arange(0.0, T + h / 2, h)
    x0 = np.concatenate([np.full(n, 0.2), np.zeros(2 * n)])
    sol = solve_ivp(rhs, (0, T), x0, method="DOP853", t_eval=t, rtol=1e-12, atol=1e-12)
    q, qd, tau_f = sol.y[:n].T, sol.y[n : 2 * n].T, sol.y[2 * n :].T
    tau = np.array([torque(tk, *x) for tk, x in zip(t, zip(q, qd))])
    qdd = np.array([rhs(tk, np.concatenate([a, b, c]))[n : 2 * n] for tk, a, b, c in
                    zip(t, q, qd, tau_f)])  # fmt: skip
    return t, q, qd, qdd, tau, tau_f


def test_filtered_regressor_predicts_the_filtered_torque(ur5_3):
    _, r, ref = ur5_3
    errs, bounds = [], []
    for h in (4e-3, 2e-3, 1e-3):
        t, q, qd, qdd, tau, tau_f = _simulate(ref, 2.0, h)
        assert np.allclose(r.Y(q, qd, qdd) @ r.theta, tau, atol=1e-9 * np.abs(tau).max())
        W, Yb = r.W(q, qd) @ r.theta, r.Y_beta(q, qd) @ r.theta
        Wf, _ = lowpass(W, LAM, h, y0=W[0])
        Ybf, _ = lowpass(Yb, LAM, h)
        pred = LAM * (W - Wf) + Ybf  # Y_f theta
        tau_T, _ = lowpass(tau, LAM, h)  # the filtered Y(q, qd, qdd) theta, same filter
        e = max(np.abs(pred - tau_f).max(), np.abs(pred - tau_T).max())
        # trapezoidal rule on y' = lam (u - y): local h^3 |y'''| / 12, damped by a per step,
        # so globally h^2 |y'''| / (12 lam) for each of W_f (times lam), Y_beta_f and tau_f
        d3 = [np.abs(np.diff(y, 3, axis=0)).max() / h**3 for y in (LAM * Wf, Ybf, tau_T)]
        errs.append(e)
        bounds.append(h**2 / (12 * LAM) * sum(d3))
    assert all(e <= b for e, b in zip(errs, bounds)), (errs, bounds)
    order = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(order - 2.0) <= 0.25), order


def test_streaming_filter_equals_the_record_filter(case):
    """FilteredRegressor (sample by sample, torque by the exact ZOH filter) and lowpass in
    chunks (state carried) give the record's Y_f; tau_f differs only by the torque filter."""
    name, r, _ = case
    rng = np.random.default_rng(1)
    N, h = 300, 1e-3
    t = np.arange(N) * h
    q = np.sin(np.outer(t, rng.uniform(1, 3, r.n)))
    qd = np.cos(np.outer(t, rng.uniform(1, 3, r.n)))
    W, Yb = r.W(q, qd), r.Y_beta(q, qd)
    Wf, _ = lowpass(W, LAM, h, y0=W[0])
    Ybf, _ = lowpass(Yb, LAM, h)
    Yf = LAM * (W - Wf) + Ybf
    a1, last = lowpass(W[:100], LAM, h, y0=W[0])
    a2, _ = lowpass(W[100:], LAM, h, y0=a1[-1], u_prev=last)
    assert np.allclose(np.concatenate([a1, a2]), Wf, rtol=1e-13, atol=1e-13)
    f = FilteredRegressor(LAM, h)
    for k in range(N):
        Yk, _ = f.update(W[k], Yb[k], None if k == 0 else np.zeros(r.n))
        assert np.allclose(Yk, Yf[k], rtol=1e-12, atol=1e-12), k
    with pytest.raises(ValueError, match="lam: expected a positive"):
        FilteredRegressor(-1.0, h)
    with pytest.raises(ValueError, match="dt: expected a positive"):
        lowpass(W, LAM, 0.0)
