"""Physically consistent adaptation (runtime/control/natural.py, ``geometry="natural"``).

What is asserted (thresholds fixed before the runs):

* the exponential-map step keeps a positive definite matrix positive definite for any gradient
  (hypothesis, huge gradients included), where the Euler step does not (the control), and it is
  the continuous law ``S_dot = gamma S G S`` to first order;
* on a run where the Euclidean law with box bounds leaves the physical set (the payload's 10
  inertial parameters unknown, a gain the box cannot hold: its pseudo-inertia goes indefinite),
  the natural law keeps every body's pseudo-inertia positive definite at every sample and tracks
  no worse than 1.2x the Euclidean law's RMS error (issue 20's threshold), with the metric
  fixed first: the natural metric at the initial estimate has the Euclidean Gamma's largest
  eigenvalue (never faster than the Euclidean law in any direction at the start);
* the Bregman Lyapunov function ``V = 1/2 s^T H s + D(P || P_hat) / gamma`` does not increase
  (per sample, up to 1e-5 V(0) of discretization), its decrease matches the integral of
  ``-s^T K s`` (1.39) within 2 %, and a wrong-sign update (the control) makes it grow;
* the rule of which unknown sets are accepted, and the errors for the others.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import regdyn
from regdyn.model.parameters import body_theta16
from regdyn.runtime import control as ctl
from regdyn.runtime.control.natural import body_pseudo_inertia, exp_step
from regdyn.runtime.sim import PinocchioPlant, Sinusoids, simulate


@pytest.fixture(scope="module")
def load2():
    return regdyn.load("planar2_load")  # payload (body 3) with a real inertia: P_true > 0


PAYLOAD = slice(32, 48)  # planar2_load: bodies 1, 2, payload 3 (16 entries each, (2.97))


def _payload_unknowns(model, sl=PAYLOAD):
    """All 16 thesis entries (the 10 inertial parameters) of the last body unknown; the
    initial guess a different physical body (1 kg box, com off the true one)."""
    mask = np.zeros(model.theta.size, dtype=bool)
    mask[sl] = True
    th0 = model.theta.copy()
    com = [0.02, 0.03, 0.05] if model.n == 6 else [0.5, 0.05, 0.02]
    th0[sl] = body_theta16(1.0, com, [2e-3, 3e-3, 2.5e-3, 0, 0, 0])
    return ctl.Unknowns.from_mask(th0, mask, model.theta_names), model.theta[mask]


def _traj(n: int, amp: float) -> Sinusoids:
    w = np.array([2.1, 3.3, 1.7, 2.9, 1.3, 3.7])[:n]
    return Sinusoids(c=np.full(n, 0.3), a=np.full(n, amp), w=w, phi=np.arange(n) * 0.7)


def _min_eig(theta_hist: np.ndarray, sl: slice) -> np.ndarray:
    return np.array([np.linalg.eigvalsh(body_pseudo_inertia(th[sl])).min() for th in theta_hist])


def _spd(draw_vals, d):
    """A positive definite (d, d) matrix with eigenvalues in [1e-4, 1e2]."""
    lam = 10.0 ** np.asarray(draw_vals[:d])
    A = np.asarray(draw_vals[d : d + d * d]).reshape(d, d)
    Q, _ = np.linalg.qr(A + 3 * np.eye(d))
    return (Q * lam) @ Q.T


# ------------------------------------------------------------------------- the one step


@settings(max_examples=60, deadline=None)
@given(
    d=st.sampled_from([1, 3, 4]),
    vals=st.lists(st.floats(-4, 2), min_size=20, max_size=20),
    gvals=st.lists(st.floats(-1, 1), min_size=16, max_size=16),
    log_scale=st.floats(-3, 15),
    sign=st.sampled_from([-1.0, 1.0]),
)
def test_exp_step_stays_positive_definite_for_any_gradient(d, vals, gvals, log_scale, sign):
    S = _spd(vals, d)
    G = np.asarray(gvals[: d * d]).reshape(d, d) * 10.0**log_scale
    G = G + G.T
    S1 = exp_step(S, G, sign * 1e-3)
    assert np.all(np.isfinite(S1))
    np.linalg.cholesky(S1)  # raises LinAlgError unless positive definite
    assert np.linalg.eigvalsh(S1).min() > 0


def test_euler_step_leaves_the_cone_where_the_exponential_map_does_not():
    """The control: the same huge gradient, Euler ``S + h S G S`` goes indefinite."""
    S = np.diag([1e-3, 2e-3, 5e-3, 1.0])
    G = np.diag([1e7, 0.0, 0.0, 0.0])
    h = -1e-3
    assert np.linalg.eigvalsh(S + h * S @ G @ S).min() < 0
    np.linalg.cholesky(exp_step(S, G, h))


def test_exp_step_is_the_continuous_law_to_first_order():
    rng = np.random.default_rng(0)
    S = _spd(rng.uniform(-2, 1, 20).tolist(), 4)
    G = rng.normal(size=(4, 4))
    G = G + G.T
    errs = []
    for h in (1e-3, 5e-4):
        errs.append(np.abs((exp_step(S, G, h) - S) / h - S @ G @ S).max())
    assert errs[0] < 1e-2 * np.abs(S @ G @ S).max()
    assert errs[1] == pytest.approx(errs[0] / 2, rel=0.05)  # O(h): second-order step error


@pytest.fixture(scope="module")
def payload_geometry(load2):
    unk, _ = _payload_unknowns(load2)
    ctrl = ctl.SlotineLi(load2, 5.0, 20.0, 1.0, 1e-3, unknown=unk, geometry="natural")
    return ctrl._nat


@settings(max_examples=40, deadline=None)
@given(
    g=st.lists(st.floats(-1.0, 1.0), min_size=16, max_size=16),
    log_scale=st.floats(-3, 18),
    steps=st.integers(1, 5),
)
def test_body_block_step_stays_physical_and_consistent(payload_geometry, g, log_scale, steps):
    """Whole 16-coordinate body block, any gradient: the pseudo-inertia of theta_hat (read
    from the coordinates p, as the torque uses them) stays positive definite and equal to the
    block's state."""
    nat = payload_geometry
    nat.reset(nat.p0)
    blk = nat.blocks[0]
    for _ in range(steps):
        p = nat.advance(np.asarray(g) * 10.0**log_scale, 1e-3)
    S = blk.S_of(p)
    assert np.allclose(S, nat.S[0], rtol=0, atol=1e-9 * np.abs(nat.S[0]).max())
    np.linalg.cholesky(nat.S[0])
    assert np.linalg.eigvalsh(nat.S[0]).min() > 0


def test_non_finite_gradient_is_a_named_error(payload_geometry):
    payload_geometry.reset(payload_geometry.p0)
    with pytest.raises(FloatingPointError, match="non-finite adaptation gradient"):
        payload_geometry.advance(np.full(16, np.nan), 1e-3)
    # an open loop grows the estimate geometrically (~e^0.03 per sample here); near the top of
    # the floats the next step overflows: a named error, not inf in theta_hat
    payload_geometry.reset(payload_geometry.p0)
    payload_geometry.S[0] = payload_geometry.S[0] * 1e300
    with pytest.raises(FloatingPointError, match="body 3's estimate overflowed"):
        for _ in range(2000):
            payload_geometry.advance(np.full(16, 1e3), 1e-3)


# ------------------------------------------------------------------ closed-loop physics


def _natural_with_matched_metric(make, model, unk, Gamma):
    """The natural law whose metric at the initial estimate has Gamma's largest eigenvalue."""
    probe = make(model, unk, 1.0, "natural")
    M = probe._nat.metric()
    return make(model, unk, Gamma / np.linalg.eigvalsh(0.5 * (M + M.T)).max(), "natural")


LAWS = {
    "slotine_li": lambda m, u, G, geo, **kw: ctl.SlotineLi(
        m, 5.0, 20.0, Gamma=G, dt=1e-3, unknown=u, geometry=geo, **kw
    ),
    "craig": lambda m, u, G, geo, **kw: ctl.Craig(
        m, 64.0, 16.0, 8.0, Gamma=G, dt=1e-3, unknown=u, geometry=geo, **kw
    ),
}


def _compare(model, law, Gamma, T, amp, sl):
    unk, _ = _payload_unknowns(model, sl)
    make = LAWS[law]
    lo, hi = ctl.physical_bounds(unk.names)
    euc = make(model, unk, Gamma, "euclidean", bounds=(lo, hi))
    nat = _natural_with_matched_metric(make, model, unk, Gamma)
    traj = _traj(model.n, amp)
    r_e = simulate(model.spec, euc, traj, T, qd0=traj(0.0)[1])
    r_n = simulate(model.spec, nat, traj, T, qd0=traj(0.0)[1])
    rms = [float(np.sqrt(np.mean(r.q_tilde**2))) for r in (r_e, r_n)]
    return r_e, r_n, rms


# Euclidean gains at which the boxed estimate leaves the set on this run (Craig at 2.0: the
# Euclidean closed loop diverges at t = 0.87 s, the natural one tracks to 0.018 rad RMS)
AGGRESSIVE = {"slotine_li": 2.0, "craig": 0.5}


@pytest.mark.parametrize("law", sorted(LAWS))
def test_natural_law_stays_physical_where_the_box_does_not(load2, law):
    r_e, r_n, (rms_e, rms_n) = _compare(load2, law, AGGRESSIVE[law], 3.0, 0.8, PAYLOAD)
    eig_e = _min_eig(r_e.theta_hat, PAYLOAD)
    assert eig_e.min() < 0, "the control: the boxed Euclidean estimate must leave the set"
    # the adapted body at every sample (links 1, 2 are known point masses: P fixed, singular)
    assert _min_eig(r_n.theta_hat, PAYLOAD).min() > 0
    assert rms_n <= 1.2 * rms_e, (rms_n, rms_e)


@pytest.mark.slow
def test_puma560_payload_natural_law_stays_physical():
    """Issue 20's check on the PUMA 560 (Section 2.4.1): payload's 10 parameters unknown."""
    puma = regdyn.load("puma560")
    sl = slice(16 * 6, 16 * 7)
    r_e, r_n, (rms_e, rms_n) = _compare(puma, "slotine_li", 0.5, 2.0, 0.3, sl)
    assert _min_eig(r_e.theta_hat, sl).min() < 0
    assert _min_eig(r_n.theta_hat, sl).min() > 0
    assert rms_n <= 1.2 * rms_e, (rms_n, rms_e)


def _bregman_lyapunov(model, law: str, flip: bool):
    unk, p_true = _payload_unknowns(model)
    make = ctl.SlotineLi if law == "slotine_li (1.39)" else ctl.ModifiedSlotineLi
    ctrl = make(model, 5.0, 20.0, Gamma=2.0, dt=1e-3, unknown=unk, geometry="natural")
    if flip:  # the control: the update with the wrong sign
        right = ctrl._advance
        ctrl._advance = lambda grad, sign: right(grad, -sign)  # type: ignore[method-assign]
    traj = _traj(model.n, 0.5)
    r = simulate(model.spec, ctrl, traj, 2.0, qd0=traj(0.0)[1], dt_sim=1e-3)
    plant = PinocchioPlant(model.spec)
    H = np.array([plant.H(q) for q in r.q])
    s = (r.qd - r.qd_des) + r.q_tilde @ ctrl.Lambda.T
    D = np.array([ctrl._nat.divergence(p_true, p) for p in r.p_hat])
    V = 0.5 * np.einsum("ki,kij,kj->k", s, H, s) + D
    M = np.broadcast_to(ctrl.K, H.shape)  # (1.39)
    if law != "slotine_li (1.39)":  # (2.114): K - C_bar
        Cb = np.array([model.C(q, qd) for q, qd in zip(r.q, r.qd)])
        M = M - 0.5 * (Cb + Cb.transpose(0, 2, 1))
    vdot = -np.einsum("ki,kij,kj->k", s, M, s)
    predicted = np.sum(0.5 * (vdot[1:] + vdot[:-1]) * np.diff(r.t))
    return V, predicted


@pytest.mark.parametrize("law", ["slotine_li (1.39)", "modified (2.114)"])
def test_bregman_lyapunov_function_decreases(load2, law):
    V, predicted = _bregman_lyapunov(load2, law, flip=False)
    assert np.all(np.isfinite(V)) and V[0] > 0
    assert np.diff(V).max() <= 1e-5 * V[0]
    assert V[-1] < V[0]
    assert V[-1] - V[0] == pytest.approx(predicted, rel=0.02)
    Vw, _ = _bregman_lyapunov(load2, law, flip=True)
    assert np.diff(Vw).max() > 1e-5 * Vw[0]
    assert Vw[-1] > 2 * Vw[0]


def test_task_space_algorithms_take_the_option():
    """Algorithms 3.1 and 3.2 (free motion on the ellipse of tests/test_impedance.py): the
    natural Algorithm 3.2 identifies the mass (guess 2.5 kg, true 1) within 5 %, as the
    Euclidean one does there;
    setting p_hat from outside re-bases the natural state (and is checked physical)."""
    r = regdyn.load("planar2_pointmass")
    task = ctl.TaskSpace(r, ("x", "y"))
    imp = ctl.TargetImpedance(2.0, 340.0, 4000.0, 2)
    unk = ctl.Unknowns.body_masses(r.theta, [1], [2.5])

    def ellipse(t: float) -> ctl.TaskReference:
        c, s = np.cos(np.pi * t), np.sin(np.pi * t)
        return ctl.TaskReference(
            np.array([1.5 * c, s]),
            np.pi * np.array([-1.5 * s, c]),
            -(np.pi**2) * np.array([1.5 * c, s]),
        )

    q0 = np.array([-0.7227, 1.4454])  # tool at (1.5, 0)
    # the metric fixed first: gamma m0^2 = the Euclidean Gamma 2.0 at the 2.5 kg guess (with
    # gamma = 2.0 itself the transient pushes m up, the metric grows as m^2 and the loop escapes)
    gamma = 2.0 / 2.5**2
    a32 = ctl.Algorithm32(r, task, imp, 20.0, 60.0, gamma, 5e-4, unknown=unk, geometry="natural")
    res = simulate(r.spec, a32, ellipse, 2.0, q0=q0, dt_sim=a32.dt / 2)
    assert abs(res.p_hat[-1, 0] - 1.0) < 0.05
    a31 = ctl.Algorithm31(r, task, imp, 50.0, 20.0, 1e-4, unknown=unk, geometry="natural")
    assert a31._nat is not None and [b.d for b in a31._nat.blocks] == [1]
    a31.p_hat = np.array([0.7])
    assert a31._nat.S[0][0, 0] == 0.7
    with pytest.raises(ValueError, match="theta0: geometry='natural' needs a physical"):
        a31.p_hat = np.array([-0.1])


# --------------------------------------------------------------- the rule, the errors


def _mask(model, rows):
    m = np.zeros(model.theta.size, dtype=bool)
    m[rows] = True
    return m


def test_subsets_inertia_only_mass_only_and_friction(load2):
    """Rotational inertia only (3x3 Schur block), a mass with a known com (1x1) and friction
    entries (1x1, multiplicative) are accepted and stay physical at a gain (100) where the
    Euclidean law's estimates leave the set (the controls)."""
    th = load2.theta.copy()
    fv = [load2.theta_names.index("Fv_1"), load2.theta_names.index("Fv_2")]
    th[fv] = 0.05
    unk = ctl.Unknowns.from_mask(th, _mask(load2, list(range(42, 48)) + fv), load2.theta_names)
    traj = _traj(2, 0.8)
    runs = {}
    for geo in ("natural", "euclidean"):
        ctrl = ctl.SlotineLi(load2, 5.0, 20.0, 100.0, 1e-3, unknown=unk, geometry=geo)
        runs[geo] = simulate(load2.spec, ctrl, traj, 0.5, qd0=traj(0.0)[1]).theta_hat
        if geo == "natural":
            assert [b.d for b in ctrl._nat.blocks] == [3, 1, 1]
    assert _min_eig(runs["natural"], PAYLOAD).min() > 0
    assert runs["natural"][:, fv].min() > 0
    assert _min_eig(runs["euclidean"], PAYLOAD).min() < 0
    assert runs["euclidean"][:, fv].min() < 0
    masses = ctl.Unknowns.body_masses(load2.theta, [2], [0.2])
    p_min = {}
    for geo in ("natural", "euclidean"):
        ctrl = ctl.SlotineLi(load2, 5.0, 20.0, 100.0, 1e-3, unknown=masses, geometry=geo)
        if geo == "natural":
            assert [b.d for b in ctrl._nat.blocks] == [1]
        p_min[geo] = simulate(load2.spec, ctrl, traj, 0.5, q0=traj(0)[0] + 0.3).p_hat.min()
    assert p_min["natural"] > 0 > p_min["euclidean"]


REFUSED = {
    "com only": (lambda m: {"unknown": _mask(m, range(33, 42))}, "body 3's unknowns"),
    "mixing bodies": (
        lambda m: {
            "unknown": ctl.Unknowns.linear(
                _mask(m, [0, 16]).astype(float), np.where(_mask(m, [0, 16]), 0, m.theta), [1.0]
            )
        },
        "mixes bodies",
    ),
    "bounds": (
        lambda m: {"unknown": _mask(m, PAYLOAD), "bounds": (0.0, np.inf)},
        "bounds: geometry='natural'",
    ),
    "fused, part of a generated block": (  # the payload's 10 mass entries of its 16
        lambda m: {"unknown": _mask(m, list(range(32, 42))), "fused": True},
        "body 3's adapted entries theta.32, 33, 34, 35, 36, 37, 38, 39, 40, 41. are not one block",
    ),
    "fused, one direction": (
        lambda m: {"unknown": ctl.Unknowns.body_masses(m.theta, [2], [0.7]), "fused": True},
        "needs unknowns that select theta entries",
    ),
    "gain per block": (
        lambda m: {"unknown": _mask(m, PAYLOAD), "Gamma": np.arange(1.0, 17.0)},
        "one gain per block; body 3",
    ),
    "full Gamma": (
        lambda m: {"unknown": _mask(m, PAYLOAD), "Gamma": np.eye(16) + 0.01},
        "diagonal Gamma",
    ),
    "unphysical theta0": (
        lambda m: {
            "unknown": _mask(m, PAYLOAD),
            "theta0": np.where(_mask(m, [32]), -1.0, m.theta),
        },
        "theta0: geometry='natural' needs a physical initial estimate; body 3",
    ),
    "zero friction": (
        lambda m: {"unknown": _mask(m, [m.theta_names.index("Fv_1")])},
        "joint entry Fv_1",
    ),
    "geometry name": (lambda m: {"unknown": _mask(m, PAYLOAD), "geometry": "riemann"}, "geometry"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_refused_unknown_sets_and_options_name_the_cause(load2, case):
    make, match = REFUSED[case]
    kw = {"Gamma": 1.0, "geometry": "natural", **make(load2)}
    with pytest.raises(ValueError, match=match.replace("(", r"\(")):
        ctl.SlotineLi(load2, 5.0, 20.0, dt=1e-3, **kw)


def test_euclidean_default_is_unchanged(load2):
    """The default geometry is the thesis's Euler step: equal to the explicit option."""
    unk, _ = _payload_unknowns(load2)
    traj = _traj(2, 0.5)
    a = ctl.SlotineLi(load2, 5.0, 20.0, 2.0, 1e-3, unknown=unk)
    b = ctl.SlotineLi(load2, 5.0, 20.0, 2.0, 1e-3, unknown=unk, geometry="euclidean")
    ra = simulate(load2.spec, a, traj, 0.2)
    rb = simulate(load2.spec, b, traj, 0.2)
    assert np.array_equal(ra.p_hat, rb.p_hat)
    assert a.geometry == "euclidean" and a._nat is None


# ------------------------------------------------------- the closed form for a fused C step


def test_closed_form_update_in_c_equals_numpy(load2, tmp_path):
    """derive/control.py's natural_update (Cholesky, Taylor + squaring), compiled to C, equals
    NaturalGeometry.advance (eigh) to 1e-12: a 4x4 body block and a 1x1 friction entry, with
    the exponent's limit inactive and active (the fused steps: tests/test_fused_natural.py)."""
    import shutil
    import subprocess

    import casadi as ca

    from regdyn.derive.control import MAX_LOG_STEP, natural_update
    from regdyn.runtime.control import natural

    if shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    assert MAX_LOG_STEP == natural.MAX_LOG_STEP
    th = load2.theta.copy()
    fv = load2.theta_names.index("Fv_1")
    th[fv] = 0.05
    unk0, _ = _payload_unknowns(load2)
    mask = _mask(load2, list(range(32, 48)) + [fv])
    theta0 = th.copy()
    theta0[PAYLOAD] = unk0.offset[PAYLOAD] + unk0.P[PAYLOAD] @ unk0.p0
    unk = ctl.Unknowns.from_mask(theta0, mask, load2.theta_names)
    nat = ctl.SlotineLi(load2, 5.0, 20.0, 3.0, 1e-3, unknown=unk, geometry="natural")._nat
    blocks = [(b.cols.tolist(), b.C, b.E, b.E_pinv, b.gamma) for b in nat.blocks]
    r, p = th.size, unk.p0.size
    th_s, g_s, dt_s = ca.SX.sym("theta_hat", r), ca.SX.sym("g", p), ca.SX.sym("dt")
    out = natural_update(th_s, g_s, dt_s, blocks, unk.index.tolist())
    f = ca.Function("nat_update", [th_s, g_s, dt_s], [out], {"cse": True})
    src = f.generate("nat_update.c", {"with_header": False})
    shutil.move(src, tmp_path / "nat_update.c")
    lib = tmp_path / "nat_update.so"
    subprocess.run(
        ["gcc", "-O2", "-shared", "-fPIC", str(tmp_path / "nat_update.c"), "-o", str(lib), "-lm"],
        check=True,
    )
    fc = ca.external("nat_update", str(lib))
    rng = np.random.default_rng(3)
    for scale in (1e-2, 1e4, 1e6):  # the last ones hit the exponent's limit
        g = rng.normal(size=p) * scale
        nat.reset(unk.p0)
        R = np.linalg.cholesky(nat.S[0])
        G = (nat.blocks[0].E_pinv.T @ g[nat.blocks[0].cols]).reshape(4, 4)
        limited = np.linalg.norm(1e-3 * 3.0 * R.T @ G @ R) > MAX_LOG_STEP
        assert limited == (scale > 1.0)
        p_np = nat.advance(g, 1e-3)
        th_np = unk.theta(p_np)
        th_c = np.asarray(fc(unk.theta(unk.p0), g, 1e-3)).ravel()
        assert np.abs(th_c - th_np).max() <= 1e-12 * max(1.0, np.abs(th_np).max()), scale
        assert not np.allclose(th_np, unk.theta(unk.p0))  # the step moved
