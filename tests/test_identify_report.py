"""Identifiability warnings and machine-readable results of `regdyn identify` (issue 19, 3-4),
and the estimator options (item 2) on the command line."""

from __future__ import annotations

import csv
import hashlib
import io
import json

import numpy as np
import pytest

import regdyn
from regdyn.cli import main as cli
from regdyn.identify import FourierTrajectory, NormalEquations, normal_equations
from regdyn.identify_report import COND_WARN, identifiability, scaled_cond

ROBOT = "puma3_spatial"


def _traj_data(r, noise: float, seed: int = 0):
    g = np.random.default_rng(seed)
    a, b = g.normal(0, 0.3, (2, r.n, 4))
    tr = FourierTrajectory(a, b, np.zeros(r.n), 0.6)
    t = np.arange(0, 2 * tr.period, 1e-2)
    q, qd, qdd = tr.sample(t)
    sigma = noise * np.array([1.0, 0.5, 0.1])  # unequal per joint, as on an arm
    tau = r.Y_base(q, qd, qdd) @ r.theta_base + g.normal(size=q.shape) * sigma
    return t, q, qd, qdd, tau


def test_well_excited_data_give_no_warning():
    """The control: the checks below must stay silent on a good fit."""
    r = regdyn.load(ROBOT)
    _, q, qd, qdd, tau = _traj_data(r, 0.01)
    ne = normal_equations(r, q, qd, qdd, tau)
    assert identifiability(ne, ne.solve(), r.theta_base_names) == []


@pytest.mark.parametrize("pair", [(0, 1), (2, 5), (3, 7)])
@pytest.mark.parametrize("eps", [1e-3, 1e-4])
def test_near_collinear_columns_are_warned_naming_the_direction(pair, eps):
    """Two base parameters whose regressor columns nearly coincide: cond above the threshold,
    and the warning names both (their definitions, combinations of theta entries)."""
    r = regdyn.load(ROBOT)
    _, q, qd, qdd, _ = _traj_data(r, 0.0)
    Yb = r.Y_base(q, qd, qdd)
    k, m = pair
    g = np.random.default_rng(1)
    Yb[:, :, m] = Yb[:, :, k] * (1 + eps * g.normal(size=Yb.shape[:2]))
    tau = Yb @ r.theta_base + g.normal(0, 0.01, Yb.shape[:2])
    ne = NormalEquations(r.n, len(r.theta_base), r.theta_base_names)
    ne.add(Yb, tau)
    est = ne.solve()
    assert scaled_cond(ne, est.weights)[0] > COND_WARN
    msgs = identifiability(ne, est, r.theta_base_names)
    assert msgs and "cond(Y_base)" in msgs[0]
    for j in pair:
        assert f"[{r.theta_base_names[j]}]" in msgs[0], msgs[0]


@pytest.mark.parametrize("noise", [20.0, 80.0])
def test_parameters_the_noise_swamps_are_warned_by_name(noise):
    r = regdyn.load(ROBOT)
    _, q, qd, qdd, tau = _traj_data(r, noise)
    ne = normal_equations(r, q, qd, qdd, tau)
    est = ne.solve()
    msgs = identifiability(ne, est, r.theta_base_names)
    rel = est.std / np.abs(est.theta_base)
    worst = r.theta_base_names[int(np.argmax(rel))]
    assert any("std above" in m and worst in m for m in msgs), (msgs, worst)


@pytest.fixture
def log(tmp_path):
    r = regdyn.load(ROBOT)
    t, q, qd, qdd, tau = _traj_data(r, 0.05)
    p = tmp_path / "log.npz"
    np.savez(p, t=t, q=q, qd=qd, qdd=qdd, tau=tau)
    return r, p, (q, qd, qdd, tau)


@pytest.mark.parametrize("flags", [[], ["--ols"], ["--consistent"]])
def test_json_and_csv_hold_the_fit_at_full_precision(log, tmp_path, capsys, flags):
    r, p, (q, qd, qdd, tau) = log
    js, cs = tmp_path / "res.json", tmp_path / "res.csv"
    assert cli(["identify", ROBOT, str(p), "--json", str(js), "--csv", str(cs), *flags]) == 0
    capsys.readouterr()
    res = json.loads(js.read_text())
    est = normal_equations(r, q, qd, qdd, tau).solve("--ols" not in flags)
    assert res["estimator"] == est.estimator == ("OLS" if "--ols" in flags else "WLS")
    got = np.array([b["estimate"] for b in res["base_parameters"]])
    std = np.array([b["std"] for b in res["base_parameters"]])
    assert np.array_equal(got, est.theta_base) and np.array_equal(std, est.std)
    cov = np.array(res["covariance"])
    assert np.allclose(np.sqrt(np.diag(cov)), std, rtol=1e-12) and np.allclose(cov, cov.T)
    # the definitions are theta_base = K theta
    defs = [b["definition"] for b in res["base_parameters"]]
    th = dict(zip(r.theta_names, r.theta, strict=True))
    assert np.allclose([sum(c * th[k] for k, c in d.items()) for d in defs], r.theta_base)
    assert res["data"]["sha256"] == hashlib.sha256(p.read_bytes()).hexdigest()
    assert res["regdyn_version"] == regdyn.__version__
    assert np.allclose(res["joints"]["residual_rms"], est.residual_rms)
    assert len(res["joints"]["noise"]) == r.n and res["cond"] == est.cond
    assert (res["consistent"] is not None) == ("--consistent" in flags)
    rows = list(csv.DictReader(io.StringIO(cs.read_text())))
    assert [row["name"] for row in rows] == list(r.theta_base_names)
    assert np.array_equal([float(row["estimate"]) for row in rows], got)
    if "--consistent" in flags:
        bodies = res["consistent"]["bodies"]
        assert [b["body"] for b in bodies] == ["link 1", "link 2", "link 3"]
        assert all(np.isfinite(b["divergence"]) and b["divergence"] >= 0 for b in bodies)


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--prior", "none"], "--prior/--prior-weight"),
        (["--prior-weight", "2"], "--prior/--prior-weight"),
        (["--consistent", "--prior", "none", "--prior-weight", "1"], "--prior none has none"),
        (["--consistent", "--prior-weight", "-1"], "--prior-weight: expected"),
        (["--consistent", "--prior-weight", "nan"], "--prior-weight: expected"),
        (["--json", "{d}/log.npz"], "is an input"),
        (["--csv", "{d}/log.npz"], "is an input"),
        (["--json", "{d}/x.json", "--csv", "{d}/x.json"], "the same file as --json"),
        (["--consistent", "-o", "{d}/x.yaml", "--json", "{d}/x.yaml"], "the same file as -o"),
        (["--json", "{d}/nofolder/x.json"], "no such folder"),
    ],
)
def test_new_options_are_checked_before_the_fit(log, tmp_path, capsys, argv, needle):
    _, p, _ = log
    argv = [a.replace("{d}", str(tmp_path)) for a in argv]
    rc = cli(["identify", ROBOT, str(p), *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("regdyn: error: "), err
    assert needle in err[0], err
    assert sorted(f.name for f in tmp_path.iterdir()) == ["log.npz"]  # nothing written


def test_weighted_and_ols_exclude_each_other(log, capsys):
    _, p, _ = log
    with pytest.raises(SystemExit) as exc:
        cli(["identify", ROBOT, str(p), "--weighted", "--ols"])
    assert exc.value.code == 2 and "not allowed with" in capsys.readouterr().err


@pytest.mark.parametrize("seed", [0, 1])
def test_wls_is_the_default_and_each_std_follows_its_estimator(seed):
    """Against a stacked reference: OLS with one pooled sigma; WLS with each joint's noise from
    the OLS residuals and one reweighting, its covariance s^2 (Y^T W Y)^-1."""
    from regdyn.identify import identify

    r = regdyn.load(ROBOT)
    _, q, qd, qdd, tau = _traj_data(r, 0.5, seed)
    N, n, nb = q.shape[0], r.n, len(r.theta_base)
    Y = r.Y_base(q, qd, qdd)
    W, y = Y.reshape(-1, nb), tau.reshape(-1)
    ols = np.linalg.lstsq(W, y, rcond=None)[0]
    res = (y - W @ ols).reshape(N, n)
    dof = N * n - nb
    std_ols = np.sqrt(np.diag(np.linalg.inv(W.T @ W)) * (res**2).sum() / dof)
    s2 = (res**2).sum(axis=0) / (N - nb / n)
    w = np.tile(s2.max() / s2, N)
    wls = np.linalg.solve(W.T @ (w[:, None] * W), W.T @ (w * y))
    rw = (y - W @ wls) ** 2
    std_wls = np.sqrt(np.diag(np.linalg.inv(W.T @ (w[:, None] * W))) * (w @ rw) / dof)
    default = identify(r, q, qd, qdd, tau)
    assert default.estimator == "WLS"
    assert np.allclose(default.theta_base, wls, rtol=1e-7, atol=1e-9)
    assert np.allclose(default.std, std_wls, rtol=1e-6)
    o = identify(r, q, qd, qdd, tau, weighted=False)
    assert o.estimator == "OLS"
    assert np.allclose(o.theta_base, ols, rtol=1e-7, atol=1e-9)
    assert np.allclose(o.std, std_ols, rtol=1e-6)
    assert not np.allclose(default.std, o.std, rtol=0.05)  # the two really differ here


def test_a_folder_log_is_hashed_by_its_files(tmp_path):
    """A rosbag2 log is a folder: its hash covers each file's name and bytes."""
    from regdyn.identify_report import sha256

    d = tmp_path / "run"
    d.mkdir()
    (d / "a.db3").write_bytes(b"x")
    (d / "metadata.yaml").write_text("y")
    h = sha256(d)
    (d / "a.db3").write_bytes(b"z")
    assert sha256(d) != h
    (d / "a.db3").rename(d / "b.db3")
    assert len({h, sha256(d)}) == 2
