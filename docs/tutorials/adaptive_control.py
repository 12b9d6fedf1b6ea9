"""Tutorial: adaptive position control (Slotine-Li, thesis (1.32)-(1.36)) with unknown masses.

The shipped 2-DOF arm `planar2_pointmass` (section 3.7) follows an exciting joint trajectory
while the controller estimates both link masses from a wrong start; a fixed computed-torque law
with the same wrong masses is the comparison. Run:
`.venv/bin/python docs/tutorials/adaptive_control.py`.
"""

from __future__ import annotations

import numpy as np

import regdyn
from regdyn.runtime import control as ctl
from regdyn.runtime.sim import Sinusoids, simulate

robot = regdyn.load("planar2_pointmass")  # true link masses 2 kg and 1 kg
true = np.array([2.0, 1.0])

# which parameters adapt: the two link masses, starting from a 50 % / 100 % wrong guess
unk = ctl.Unknowns.body_masses(robot.theta, [0, 1], [1.0, 2.0])
# Slotine-Li: Lambda = 8 (1/s), K = 10 (N m s), Gamma = 2, control period 2 ms
law = ctl.SlotineLi(robot, 8.0, 10.0, Gamma=2.0, dt=0.002, unknown=unk)

# q_j(t) = c_j + a_j sin(w_j t + phi_j): two frequencies per arm keep the masses identifiable
traj = Sinusoids(
    c=np.full(2, 0.3), a=np.full(2, 0.8), w=np.array([2.1, 3.3]), phi=np.array([0, 0.7])
)
T = 5.0
res = simulate(robot.spec, law, traj, T, qd0=traj(0.0)[1])  # Pinocchio plant, true parameters

# the comparison: computed torque on the same wrong masses, not adapting
wrong = unk.theta(np.array([1.0, 2.0]))
ct = ctl.ComputedTorque(robot, *ctl.critically_damped(8.0, robot.n), dt=0.002, theta=wrong)
res_ct = simulate(robot.spec, ct, traj, T, qd0=traj(0.0)[1])

late = res.t > 4.0
err = np.abs(res.q_tilde[late]).max()
err_ct = np.abs(res_ct.q_tilde[late]).max()
print(f"estimated masses at t = {T} s: {res.p_hat[-1].round(3).tolist()} (true {true.tolist()})")
print(
    f"max |q - q_des| over the last second: adaptive {err:.2e} rad, fixed wrong model {err_ct:.2e}"
)
assert np.abs(res.p_hat[late].mean(axis=0) - true).max() < 0.05 * true.min()
assert err < 1e-3 and err < 0.1 * err_ct
