"""Tutorial: two arms sharing a load (thesis section 4.3, Algorithms 4.1 and 4.2).

Two shipped `planar3` arms (bases 2 m apart, the second with weaker motors) hold a 10 kg plate
at rest, gripping it 0.25 m either side of its centre. How much of the plate's weight should
each carry? The shares lam_k (columns sum to 1) decide each arm's joint torques
`p_k + J_k^T (lam_k * f)`; the best shares minimize the largest torque relative to each joint's
bound. Equal shares are the comparison; the LP gives the exact optimum. Run:
`.venv/bin/python docs/tutorials/two_arms.py`.
"""

from __future__ import annotations

import numpy as np

import regdyn
from regdyn.runtime import control as ctl
from regdyn.runtime.control.load_distribution import (
    LoadProblem,
    lp_distribution,
    pnorm_distribution,
    scalar_distribution,
)

robot = regdyn.load("planar3")
task = ctl.TaskSpace(robot, ("x", "y", "rz"))  # gripper position and angle in the plane


def inverse_kinematics(x_goal: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Newton's method on the task rows (the gripper pose in the arm's base frame)."""
    for _ in range(50):
        q = q + np.linalg.solve(task.J(q), x_goal - task.x(q))
    assert np.allclose(task.x(q), x_goal, atol=1e-10)
    return q


mass, g = 10.0, 9.81
bases = [np.array([0.0, 0.0]), np.array([2.0, 0.0])]
grips = [np.array([0.75, 0.6]), np.array([1.25, 0.6])]  # world frame; plate centre (1.0, 0.6)
guesses = [np.array([0.2, 1.6, -3.4]), np.array([2.9, -1.6, -2.87])]
J, p_hat = [], []
for base, grip, q0 in zip(bases, grips, guesses):
    q = inverse_kinematics(np.r_[grip - base, -np.pi / 2], q0)  # gripper pointing down
    J.append(task.J(q))  # (3, 3): J^T maps a gripper force [fx, fy, mz] to joint torques
    p_hat.append(robot.g(q))  # the torque for the arm's own weight (4.22)
f = np.array([0.0, mass * g, 0.0])  # the force the arms must apply to the plate (4.20)
# torque bounds per joint, N m (4.18): arm 2 has weaker motors
b = [np.array([150.0, 100.0, 40.0]), np.array([90.0, 60.0, 25.0])]
problem = LoadProblem(f, J, p_hat, b)

equal = problem.torques(np.full((2, 3), 0.5))
results = {
    "equal shares": max(np.abs(t).max() for t in equal),
    "Algorithm 4.1 (2p-norm, p = 6)": pnorm_distribution(problem, p=6).tau_max,
    "Algorithm 4.2 (one scalar)": scalar_distribution(problem).tau_max,
    "LP (exact min of the largest)": lp_distribution(problem).tau_max,
}
for name, worst in results.items():
    print(f"{name:32s} largest |tau| / bound = {worst:.4f}")
best = lp_distribution(problem)
print("LP shares of the vertical load, arm 1 / arm 2:", best.lam[:, 1].round(3).tolist())
assert results["LP (exact min of the largest)"] <= min(results.values()) + 1e-9
assert results["Algorithm 4.1 (2p-norm, p = 6)"] < results["equal shares"]
