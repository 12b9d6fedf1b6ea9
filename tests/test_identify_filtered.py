"""`regdyn identify --no-accel` (issue 20 part 2): the filtered regressor, no joint acceleration.

The held-out arm is the UR3 of ``example-robot-data`` (first 3 joints), generated into a
temporary folder; its log is Pinocchio's model of the URDF plus friction, 1e-5 rad encoders,
2 % torque noise per joint (tests/test_identify_prior.py's). Threshold fixed before the run (the
issue's): the fit predicts the torque of another trajectory within 1 % of each joint's RMS, as
today's path (Butterworth + two central differences, qdd) does on the same log. On exact data
the filtered fit recovers theta_base to the filter's discretization error.
"""

from __future__ import annotations

import numpy as np
import pytest

from regdyn.cli import main as cli
from regdyn.identify import derivatives, filter_samples, normal_equations
from regdyn.identify_filtered import filtered_normal_equations
from tests.test_identify_prior import _setup

CUTOFF = 10.0  # Hz, the q low-pass (as today's path on this log)
DT = 2e-3


@pytest.fixture(scope="module")
def ur3_3(tmp_path_factory):
    return _setup(tmp_path_factory.mktemp("ur3_nacc"), "forearm_link")


def _rel(robot, arm, theta_base):
    _, q2, qd2, qdd2, tau2 = arm.log(7, 1e-2)
    pred = robot.Y_base(q2, qd2, qdd2) @ theta_base
    return np.sqrt(np.mean((pred - tau2) ** 2, axis=0) / np.mean(tau2**2, axis=0))


def test_no_accel_fit_predicts_as_well_as_todays_path(ur3_3):
    robot, arm, ne, (t, q_enc, tau_meas) = ur3_3
    today = _rel(robot, arm, ne.solve().theta_base)
    qf, qd, _, tau = derivatives(t, q_enc, tau_meas, CUTOFF)  # qdd discarded
    e = filter_samples(CUTOFF, DT)[1]
    nf = filtered_normal_equations(robot, qf[e:-e], qd[e:-e], tau[e:-e], DT, 2 * np.pi * CUTOFF)
    rel = _rel(robot, arm, nf.solve().theta_base)
    assert np.all(today <= 0.01), today
    assert np.all(rel <= 0.01), (rel, today)


def test_exact_data_recover_theta_base_to_the_filter_error(ur3_3):
    """Exact q, qd: Y_f is exact up to Tustin's O(dt^2), so against the exact-qdd fit (the
    log's true theta_base: the URDF's inertias, the log's own friction) the estimate's relative
    error falls by ~4 when dt halves (second order), and is below 1e-4 at 1 ms."""
    robot, arm, _, _ = ur3_3
    errs = []
    for dt in (2e-3, 1e-3):
        t, q, qd, qdd, tau = arm.log(1, dt)
        true = normal_equations(robot, q, qd, qdd, tau).solve(weighted=False).theta_base
        est = filtered_normal_equations(robot, q, qd, tau, dt, 30.0).solve(weighted=False)
        errs.append(np.abs(est.theta_base - true).max() / np.abs(true).max())
    assert errs[1] < 1e-4 and 3.0 < errs[0] / errs[1] < 5.0, errs


def test_cli_no_accel(ur3_3, tmp_path, capsys):
    robot, arm, _, (t, q_enc, tau_meas) = ur3_3
    log = tmp_path / "log.npz"
    np.savez(log, t=t, q=q_enc, tau=tau_meas)
    res = tmp_path / "r.json"
    argv = ["identify", str(robot.folder), str(log), "--cutoff", "10", "--no-accel"]
    assert cli([*argv, "--json", str(res)]) == 0
    out = capsys.readouterr().out
    assert "no qdd: filtered regressor, lambda 62.83 rad/s" in out
    import json

    tb = np.array([p["estimate"] for p in json.loads(res.read_text())["base_parameters"]])
    assert np.all(_rel(robot, arm, tb) <= 0.01)
    # measured qd (and qdd, ignored) instead of --cutoff: qd never differentiated at all
    t2, q2, qd2, qdd2, tau2 = arm.log(1, DT)
    np.savez(tmp_path / "m.npz", t=t2, q=q2, qd=qd2, qdd=np.full_like(qdd2, 1e3), tau=tau2)
    assert cli(["identify", str(robot.folder), str(tmp_path / "m.npz"), "--no-accel"]) == 0
    assert "measured qd; no qdd" in capsys.readouterr().out


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--lambda", "5"], "--lambda is the filtered regressor's bandwidth: add --no-accel"),
        (["--no-accel", "--lambda", "-1"], "--lambda: expected a positive bandwidth in rad/s"),
        (["--no-accel", "--lambda", "nan"], "--lambda: expected a positive bandwidth in rad/s"),
        (["--no-accel"], "log.npz: no qd: give --cutoff HZ to derive qd from q"),
    ],
)
def test_cli_no_accel_errors_are_named(ur3_3, tmp_path, capsys, extra, message):
    robot, _, _, (t, q_enc, tau_meas) = ur3_3
    np.savez(tmp_path / "log.npz", t=t, q=q_enc, tau=tau_meas)
    assert cli(["identify", str(robot.folder), str(tmp_path / "log.npz"), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("regdyn: error: ") and message in err and err.count("\n") == 1, err


def test_non_uniform_time_is_named(ur3_3, tmp_path, capsys):
    robot, arm, _, _ = ur3_3
    t, q, qd, qdd, tau = arm.log(1, DT)
    t = t.copy()
    t[5] += 0.3 * DT
    np.savez(tmp_path / "m.npz", t=t, q=q, qd=qd, qdd=qdd, tau=tau)
    assert cli(["identify", str(robot.folder), str(tmp_path / "m.npz"), "--no-accel"]) == 2
    assert "m.npz: t: not uniformly spaced" in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"qd\[3, 1\] \(joint 2\): nan is not finite"):
        bad = qd.copy()
        bad[3, 1] = np.nan
        filtered_normal_equations(robot, q, bad, tau, DT, 30.0)
    with pytest.raises(ValueError, match="lam: expected a positive"):
        filtered_normal_equations(robot, q, qd, tau, DT, 0.0)
