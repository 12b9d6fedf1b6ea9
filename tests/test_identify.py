"""Identification (`regdyn.identify`) on data from an independent model: Pinocchio's rnea of the
spec's Pinocchio model plus viscous and Coulomb friction, never the generated code.

Thresholds fixed before the runs: exact data recover theta_base to 1e-9 (relative to
max(1, |theta|)); streaming equals the stacked least-squares solution; with Gaussian torque
noise every base parameter lies within 4.5 of its reported standard deviations and the residual
RMS is within 10 % of the noise; with 1e-5 rad encoder quantization, filtered derivatives
(20 Hz) and the optimized excitation, the torque predicted on a second trajectory is within
2 % of the torque RMS on the three big joints. That check first ran with tau filtered like q
(the first default of `derivatives`) and passed narrowly; a random, un-optimized trajectory
then missed it (joint 1: 3.4 %). Filtering tau smooths the Coulomb steps that the regressor,
fed sign(qd), keeps sharp: that bias (2.2 % at 20 Hz) is gone with tau unfiltered (the default
now), and the same test is now held to 0.5 %, which the filtered-tau fit must fail.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin
import pytest

import regdyn
from regdyn.identify import (
    FourierTrajectory,
    NormalEquations,
    consistent,
    derivatives,
    identify,
    optimize_excitation,
    pseudo_inertia,
)
from regdyn.runtime.pin_model import build_model, friction_coefficients

DT = 5e-3


@cache
def _excitation() -> tuple[FourierTrajectory, float]:
    r, _ = _robot()
    n = r.n
    lim = (np.full(n, 1.0), np.full(n, 2.0), np.full(n, 8.0))  # |q| rad, |qd|, |qdd|
    return optimize_excitation(r.Y_base, np.zeros(n), *lim, harmonics=4, samples=80, seed=4,
                               maxiter=40)  # fmt: skip


@cache
def _robot():
    r = regdyn.load("puma560")
    return r, build_model(r.spec)


def _trajectory(seed: int, n: int = 6) -> FourierTrajectory:
    rng = np.random.default_rng(seed)
    return FourierTrajectory(
        rng.normal(0, 0.3, (n, 4)), rng.normal(0, 0.3, (n, 4)), np.zeros(n), 2 * np.pi * 0.1
    )


def _data(traj: FourierTrajectory, periods: float = 2.0, dt: float = DT):
    r, m = _robot()
    d = m.createData()
    t = np.arange(0.0, periods * traj.period, dt)
    q, qd, qdd = traj.sample(t)
    tau = np.array([pin.rnea(m, d, *x) for x in zip(q, qd, qdd, strict=True)])
    Fv, Fc = friction_coefficients(r.spec)
    tau += Fv * qd + Fc * np.sign(qd)
    return t, q, qd, qdd, tau


def test_fourier_derivatives_are_consistent():
    traj = _trajectory(3)
    t = np.linspace(0, traj.period, 2001)
    q, qd, qdd = traj.sample(t)
    h = t[1] - t[0]
    assert np.allclose(np.gradient(q, h, axis=0)[1:-1], qd[1:-1], atol=1e-4)
    assert np.allclose(np.gradient(qd, h, axis=0)[1:-1], qdd[1:-1], atol=1e-4)
    assert np.allclose(q[0], traj.sample(np.array([traj.period]))[0][0])  # periodic


def test_exact_data_recover_the_base_parameters():
    r, _ = _robot()
    _, q, qd, qdd, tau = _data(_trajectory(0))
    est = identify(r, q, qd, qdd, tau)
    err = np.abs(est.theta_base - r.theta_base)
    assert np.all(err <= 1e-9 * np.maximum(1.0, np.abs(r.theta_base))), err.max()


def test_streaming_equals_stacked_least_squares():
    r, _ = _robot()
    _, q, qd, qdd, tau = _data(_trajectory(1), periods=1.0)
    tau = tau + np.random.default_rng(2).normal(0, 0.3, tau.shape)
    a = identify(r, q, qd, qdd, tau, chunk=97, weighted=False)  # OLS: lstsq's estimator
    b = identify(r, q, qd, qdd, tau, chunk=10**6, weighted=False)
    W = r.Y_base(q, qd, qdd).reshape(-1, len(r.theta_base))
    ref = np.linalg.lstsq(W, tau.reshape(-1), rcond=None)[0]
    scale = np.maximum(1.0, np.abs(ref))
    assert np.all(np.abs(a.theta_base - b.theta_base) <= 1e-9 * scale)
    assert np.all(np.abs(a.theta_base - ref) <= 1e-8 * scale)
    assert a.samples == q.shape[0]


@pytest.mark.parametrize("weighted", [False, True])
def test_noise_estimates_and_standard_deviations(weighted):
    r, _ = _robot()
    _, q, qd, qdd, tau = _data(_trajectory(0), periods=5.0)
    sigma = np.array([2.0, 2.0, 1.0, 0.1, 0.1, 0.05])  # N m, per joint
    noisy = tau + np.random.default_rng(5).normal(0.0, 1.0, tau.shape) * sigma
    est = identify(r, q, qd, qdd, noisy, weighted=weighted)
    z = (est.theta_base - r.theta_base) / est.std
    assert np.abs(z).max() < 4.5, (np.abs(z).max(), r.theta_base_names[int(np.abs(z).argmax())])
    assert np.allclose(est.residual_rms, sigma, rtol=0.1)
    if weighted:  # WLS must beat OLS on most parameters under unequal joint noise
        ols = identify(r, q, qd, qdd, noisy, weighted=False)
        assert (est.estimator, ols.estimator) == ("WLS", "OLS")
        assert np.mean(est.std < ols.std) > 0.6


def test_quantized_positions_filtered_derivatives_predict_torque():
    r, _ = _robot()
    t, q, _, _, tau = _data(_excitation()[0], periods=2.0, dt=1e-3)
    rng = np.random.default_rng(7)
    q_enc = np.round(q / 1e-5) * 1e-5
    tau_meas = tau + rng.normal(0.0, 0.5, tau.shape)
    _, q2, qd2, qdd2, tau2 = _data(_trajectory(11), periods=1.0)
    keep = slice(200, -200)  # filter and difference edge effects
    scale = np.sqrt(np.mean(tau2**2, axis=0))[:3]
    rel = {}
    for filter_tau in (False, True):
        qf, qdf, qddf, tf = derivatives(t, q_enc, tau_meas, 20.0, filter_tau=filter_tau)
        est = identify(r, qf[keep], qdf[keep], qddf[keep], tf[keep])
        pred = np.einsum("kji,i->kj", r.Y_base(q2, qd2, qdd2), est.theta_base)
        rel[filter_tau] = np.sqrt(np.mean((pred - tau2) ** 2, axis=0))[:3] / scale
    assert np.all(rel[False] < 0.005), rel[False]
    assert not np.all(rel[True] < 0.005), rel[True]  # the control: the biased fit fails it


def test_excitation_lowers_the_condition_number_within_limits():
    r, _ = _robot()
    n = r.n
    lim = dict(q_range=np.full(n, 1.0), qd_max=np.full(n, 2.0), qdd_max=np.full(n, 8.0))
    args = (r.Y_base, np.zeros(n), lim["q_range"], lim["qd_max"], lim["qdd_max"])
    kw = dict(harmonics=3, samples=80, seed=4)
    start, c0 = optimize_excitation(*args, **kw, maxiter=0)
    traj, c = optimize_excitation(*args, **kw, maxiter=15)
    assert c < 0.7 * c0, (c, c0)
    t = np.linspace(0, traj.period, 2000)
    q, qd, qdd = traj.sample(t)
    slack = 1.05  # the limits are enforced on the optimizer's 80 samples per period
    assert np.all(np.abs(q).max(0) <= slack * lim["q_range"])
    assert np.all(np.abs(qd).max(0) <= slack * lim["qd_max"])
    assert np.all(np.abs(qdd).max(0) <= slack * lim["qdd_max"])


def test_bad_shapes_and_inputs_are_named():
    r, _ = _robot()
    z = np.zeros((10, 6))
    with pytest.raises(ValueError, match=r"qdd: expected shape \(N, 6\), got \(10, 5\)"):
        identify(r, z, z, z[:, :5], z)
    with pytest.raises(ValueError, match="fewer equations"):
        NormalEquations(6, 52).solve()
    with pytest.raises(ValueError, match="cutoff_hz"):
        derivatives(np.arange(100) * 1e-3, np.zeros((100, 1)), np.zeros((100, 1)), 600.0)


def _spatial_data(theta_base=None, noise: float = 0.0):
    """puma3_spatial (every body physically consistent) on a random Fourier trajectory: tau
    from Pinocchio, or from Y_base @ `theta_base` when given (a model Pinocchio cannot hold)."""
    r = regdyn.load("puma3_spatial")
    m = build_model(r.spec)
    d = m.createData()
    rng = np.random.default_rng(0)
    traj = FourierTrajectory(
        rng.normal(0, 0.3, (3, 4)), rng.normal(0, 0.3, (3, 4)), np.zeros(3), 0.6
    )
    q, qd, qdd = traj.sample(np.arange(0, 2 * traj.period, 5e-3))
    if theta_base is None:
        tau = np.array([pin.rnea(m, d, *x) for x in zip(q, qd, qdd, strict=True)])
        Fv, Fc = friction_coefficients(r.spec)
        tau += Fv * qd + Fc * np.sign(qd)
    else:
        tau = np.einsum("kji,i->kj", r.Y_base(q, qd, qdd), theta_base)
    tau = tau + rng.normal(0, noise, tau.shape)
    ne = NormalEquations(3, len(r.theta_base))
    ne.add(r.Y_base(q, qd, qdd), tau)
    Yq = r.Y_base(q, qd, qdd)

    def rms(th: np.ndarray) -> float:
        return float(np.sqrt(np.mean((np.einsum("kji,i->kj", Yq, th) - tau) ** 2)))

    return r, ne, rms


def test_consistent_estimate_is_physical_and_fits_like_ols():
    r, ne, _ = _spatial_data()
    tb, x = consistent(r, ne)
    assert np.all(np.abs(tb - r.theta_base) <= 1e-5 * np.maximum(1.0, np.abs(r.theta_base)))
    for i in range(3):
        assert np.linalg.eigvalsh(pseudo_inertia(x[10 * i : 10 * i + 10])).min() >= -1e-8
    assert np.all(x[30:] >= -1e-9)
    r, ne, rms = _spatial_data(noise=0.5)
    tb, _ = consistent(r, ne)
    assert rms(tb) <= 1.01 * rms(ne.solve().theta_base)


def test_consistent_estimate_rejects_an_unphysical_model():
    """Control: torques of a model whose forearm has mass -2 kg. OLS fits them exactly; no
    physical parameter vector can, so the consistent fit must leave a clear residual."""
    from regdyn.model.parameters import map_10_to_16

    r = regdyn.load("puma3_spatial")
    th10 = np.array(r.theta10)
    th10[20:30] *= -0.5  # body 3: mass 4 -> -2 kg, first moments and inertias alike
    bad = np.asarray(r.K) @ map_10_to_16(3, 3) @ th10
    _, ne, rms = _spatial_data(theta_base=bad)
    assert rms(ne.solve().theta_base) < 1e-9
    assert rms(consistent(r, ne)[0]) > 0.01


def _measurements(r):
    """(t, quantized q, noisy tau) of puma3_spatial on a random Fourier trajectory at 1 kHz."""
    m = build_model(r.spec)
    d = m.createData()
    rng = np.random.default_rng(0)
    traj = FourierTrajectory(
        rng.normal(0, 0.3, (3, 4)), rng.normal(0, 0.3, (3, 4)), np.zeros(3), 0.6
    )
    t = np.arange(0, 2 * traj.period, 1e-3)
    q, qd, qdd = traj.sample(t)
    Fv, Fc = friction_coefficients(r.spec)
    tau = np.array([pin.rnea(m, d, *x) for x in zip(q, qd, qdd, strict=True)])
    tau += Fv * qd + Fc * np.sign(qd) + rng.normal(0, 0.2, tau.shape)
    return t, np.round(q / 1e-5) * 1e-5, None, None, tau


def _write_measurements(tmp_path, fmt: str):
    r = regdyn.load("puma3_spatial")
    t, q_enc, _, _, tau = _measurements(r)
    path = tmp_path / f"arm.{fmt}"
    if fmt == "npz":
        np.savez(path, t=t, q=q_enc, tau=tau)
    else:
        header = ",".join(["t"] + [f"q{j}" for j in (1, 2, 3)] + [f"tau{j}" for j in (1, 2, 3)])
        np.savetxt(
            path, np.column_stack([t, q_enc, tau]), delimiter=",", header=header, comments=""
        )
    return r, path


@pytest.mark.parametrize("fmt", ["npz", "csv"])
def test_cli_identifies_and_writes_a_spec_that_predicts_torque(tmp_path, capsys, fmt):
    """`regdyn identify ... --consistent -o`: the written spec loads, and Pinocchio's model of
    it predicts the torque of another trajectory within 2 % of its RMS on every joint."""
    from regdyn.cli import main as cli
    from regdyn.model.spec import load_spec

    r, data = _write_measurements(tmp_path, fmt)
    out = tmp_path / "ident.yaml"
    argv = [
        "identify",
        "puma3_spatial",
        str(data),
        "--cutoff",
        "20",
        "--consistent",
        "-o",
        str(out),
    ]
    assert cli(argv) == 0
    assert "cond(Y_base)" in capsys.readouterr().out
    spec = load_spec(out)
    assert spec.name == "puma3_spatial_identified"
    m = build_model(spec)
    d = m.createData()
    Fv, Fc = friction_coefficients(spec)
    other = _trajectory(11, n=3)
    q2, qd2, qdd2 = other.sample(np.arange(0.0, other.period, 5e-3))
    true_m = build_model(r.spec)
    td = true_m.createData()
    Fv0, Fc0 = friction_coefficients(r.spec)
    pred = np.array([pin.rnea(m, d, *x) for x in zip(q2, qd2, qdd2, strict=True)])
    pred += Fv * qd2 + Fc * np.sign(qd2)
    tau2 = np.array([pin.rnea(true_m, td, *x) for x in zip(q2, qd2, qdd2, strict=True)])
    tau2 += Fv0 * qd2 + Fc0 * np.sign(qd2)
    rms = np.sqrt(np.mean((pred - tau2) ** 2, axis=0))
    assert np.all(rms < 0.02 * np.sqrt(np.mean(tau2**2, axis=0))), rms


def test_cli_identify_errors_are_named(tmp_path, capsys):
    from regdyn.cli import main as cli

    _, data = _write_measurements(tmp_path, "npz")
    assert cli(["identify", "puma3_spatial", str(data)]) == 2
    assert "arm.npz: no qd, qdd: give --cutoff" in capsys.readouterr().err
    assert cli(["identify", "puma3_spatial", str(data), "--cutoff", "20", "-o", "x.yaml"]) == 2
    assert "add --consistent" in capsys.readouterr().err
    assert cli(["identify", "puma560", str(data), "--cutoff", "20"]) == 2
    assert "arm.npz: q: expected shape (" in capsys.readouterr().err


def test_identified_model_improves_computed_torque_tracking():
    """Computed torque on puma3_spatial with a catalog model 50 % too heavy, then with the
    model identified from logged excitation data (consistent fit of noisy, quantized data).
    Threshold fixed before the run: the identified model's RMS tracking error on another
    trajectory is at most 0.2 of the wrong model's."""
    from regdyn.model.parameters import map_10_to_16
    from regdyn.runtime.control import ComputedTorque
    from regdyn.runtime.control.gains import critically_damped
    from regdyn.runtime.sim import simulate

    r = regdyn.load("puma3_spatial")
    t, q, _, _, tau = _measurements(r)
    qf, qdf, qddf, tf = derivatives(t, q, tau, cutoff_hz=20.0)
    ne = NormalEquations(3, len(r.theta_base))
    ne.add(r.Y_base(qf[150:-150], qdf[150:-150], qddf[150:-150]), tf[150:-150])
    _, theta10 = consistent(r, ne)
    identified = map_10_to_16(3, 3) @ theta10  # a full theta realizing the estimate
    wrong = np.array(r.theta) * 1.5
    Kp, Kv = critically_damped(10.0, 3)
    test_traj = _trajectory(21, n=3)
    errors = {}
    for label, theta in (("wrong", wrong), ("identified", identified)):
        res = simulate(r.spec, ComputedTorque(r, Kp, Kv, dt=0.005, theta=theta), test_traj, 5.0)
        errors[label] = float(np.sqrt(np.mean((res.q - res.q_des) ** 2)))
    assert errors["identified"] <= 0.2 * errors["wrong"], errors
