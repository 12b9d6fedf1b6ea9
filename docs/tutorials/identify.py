"""Tutorial: identifying an arm's base parameters from a log of q and tau.

The "arm" is Pinocchio's inverse dynamics of the shipped `puma3_spatial` plus its friction, with
quantized encoders and torque noise; the log is written to an `.npz` file the way a real one
would be, then identified from Python and with `regdyn identify`. Run:
`.venv/bin/python docs/tutorials/identify.py`.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
from threadpoolctl import threadpool_limits

import regdyn
from regdyn.cli import main as regdyn_cli
from regdyn.identify import derivatives, identify, optimize_excitation
from regdyn.runtime.pin_model import build_model, viscous_coulomb
from regdyn.runtime.sim import Sinusoids

robot = regdyn.load("puma3_spatial")
n = robot.n

# --8<-- [start:api]
# 1. an exciting trajectory within the joint limits (few iterations: this is a tutorial)
with threadpool_limits(1):  # one BLAS thread: small SVDs, see MEASURED.md
    traj, cond = optimize_excitation(
        robot.Y_base,
        np.zeros(n),
        q_range=np.full(n, 1.0),
        qd_max=np.full(n, 2.0),
        qdd_max=np.full(n, 8.0),
        harmonics=3,
        maxiter=20,
    )
print(f"excitation: period {traj.period:.1f} s, cond(Y_base stack) = {cond:.0f}")


# 2. "run it on the arm": true torques + friction, 1e-5 rad encoders, 0.05 N m noise, 1 kHz
def measured_torque(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    model = build_model(robot.spec)
    data = model.createData()
    rnea = np.array([pin.rnea(model, data, *x) for x in zip(q, qd, qdd)])
    return rnea + np.array([viscous_coulomb(robot.spec, v) for v in qd])


rng = np.random.default_rng(1)
t = np.arange(0.0, 2 * traj.period, 1e-3)  # two periods
q_true, qd_true, qdd_true = traj.sample(t)
tau_log = measured_torque(q_true, qd_true, qdd_true) + rng.normal(0.0, 0.05, q_true.shape)
q_log = np.round(q_true / 1e-5) * 1e-5

# 3. identify from Python: filter q, differentiate, least squares on Y_base
q, qd, qdd, tau = derivatives(t, q_log, tau_log, cutoff_hz=20.0)
keep = slice(500, -500)  # the zero-phase filter's start and end transients
est = identify(robot, q[keep], qd[keep], qdd[keep], tau[keep], weighted=True)
# --8<-- [end:api]
print(f"{est.theta_base.size} base parameters, residual RMS {est.residual_rms.round(3)} N m")

# 4. check it where it was not fitted: another trajectory's torque, from exact states
other = Sinusoids(c=np.zeros(n), a=np.full(n, 0.3), w=np.array([1.1, 1.7, 2.3]), phi=np.zeros(n))
q2, qd2, qdd2 = other(np.arange(0.0, 5.0, 1e-2)[:, None])  # (N, n) each
tau2 = measured_torque(q2, qd2, qdd2)
pred = robot.Y_base(q2, qd2, qdd2) @ est.theta_base
rel = np.sqrt(((pred - tau2) ** 2).mean(axis=0) / (tau2**2).mean(axis=0))
print("prediction error on another trajectory, % of each joint's RMS:", (100 * rel).round(3))
assert rel.max() < 0.01

# 5. the same from the command line, on the log file: WLS (the default), the physically
# consistent fit regularized toward the spec's own parameters, results as JSON for a program
with tempfile.TemporaryDirectory() as tmp:
    log = Path(tmp) / "arm.npz"
    np.savez(log, t=t, q=q_log, tau=tau_log)
    out, res = Path(tmp) / "arm_identified.yaml", Path(tmp) / "results.json"
    status = regdyn_cli(
        ["identify", "puma3_spatial", str(log), "--cutoff", "20", "--consistent",
         "-o", str(out), "--json", str(res)]
    )  # fmt: skip
    assert status == 0 and out.exists()
    print(f"regdyn identify wrote {out.name} ({len(out.read_text().splitlines())} lines)")
    # --8<-- [start:json]
    results = json.loads(res.read_text())
    data = results["data"]
    print(f"{results['estimator']}, cond {results['cond']:.3g}, {data['file']} {data['sha256']}")
    for p in results["base_parameters"][:3]:
        print(f"  {p['name']} = {p['estimate']:.5g} +- {p['std']:.2g}")
    for b in results["consistent"]["bodies"]:  # how far the fit moved from the spec
        print(f"  {b['body']}: {b['mass']:.4g} kg (spec {b['spec_mass']:.4g} kg)")
    # --8<-- [end:json]
    assert results["estimator"] == "WLS"
    assert len(results["base_parameters"]) == len(est.theta_base)

# 6. without accelerations: `--no-accel` fits the filtered regressor Y_f theta = tau_f
# (lam / (s + lam) on the torque and on lam (W - W_f) + Y_beta_f), so qd is differentiated
# never and qdd never formed; the same log, the same check on the other trajectory
with tempfile.TemporaryDirectory() as tmp:
    log, res = Path(tmp) / "arm.npz", Path(tmp) / "no_accel.json"
    np.savez(log, t=t, q=q_log, tau=tau_log)
    # --8<-- [start:no_accel]
    status = regdyn_cli(
        ["identify", "puma3_spatial", str(log), "--cutoff", "20", "--no-accel",
         "--json", str(res)]
    )  # fmt: skip
    theta_f = np.array([p["estimate"] for p in json.loads(res.read_text())["base_parameters"]])
    # --8<-- [end:no_accel]
    assert status == 0
rel_f = np.sqrt(((robot.Y_base(q2, qd2, qdd2) @ theta_f - tau2) ** 2).mean(0) / (tau2**2).mean(0))
print("--no-accel: prediction error, % of each joint's RMS:", (100 * rel_f).round(3))
assert rel_f.max() < 0.01
