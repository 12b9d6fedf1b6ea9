"""Tutorial: adaptive impedance control (Algorithm 3.2) of a 2-DOF arm against a stiff wall.

The shipped `planar2_pointmass` (section 3.7) follows a circle whose left part is pushed 2 cm
into a 1e5 N/m wall at x = -1.2 m, while adapting the unknown mass of link 2 from a 2.5 kg guess
(true: 1 kg). The plant is Pinocchio's forward dynamics with the wall as an environment; the
force sensor is noisy. Run: `.venv/bin/python docs/tutorials/impedance.py`.
"""

from __future__ import annotations

import numpy as np

import regdyn
from regdyn.runtime import control as ctl
from regdyn.runtime.sim import ForceSensor, PinocchioPlant, Wall, simulate


# --8<-- [start:example]
def virtual_trajectory(t: float) -> ctl.TaskReference:  # x_v: a circle pushed 2 cm into x = -1.2
    c, s, w = np.cos(np.pi * t), np.sin(np.pi * t), np.pi
    x = np.array([1.5 * c, s])
    xd, xdd = np.array([-1.5 * w * s, w * c]), np.array([-1.5 * w * w * c, -w * w * s])
    if x[0] < -1.22:
        x[0], xd[0], xdd[0] = -1.22, 0.0, 0.0
    return ctl.TaskReference(x, xd, xdd)


robot = regdyn.load("planar2_pointmass")
task = ctl.TaskSpace(robot, ("x", "y"))  # rows of the tool frame; singular J refused
imp = ctl.TargetImpedance(M=2.0, B=340.0, K=4000.0, m=2)  # (3.3)
unk = ctl.Unknowns.body_masses(robot.theta, [1], [2.5])  # adapt m2 from 2.5 kg
law = ctl.Algorithm32(robot, task, imp, Psi_s=30.0, K_d=100.0, Gamma=2.0, dt=1e-3, unknown=unk)
plant = PinocchioPlant(robot.spec)
wall = Wall(point=[-1.2, 0, 0], normal=[1, 0, 0], K_f=1e5)
q0 = np.array([-0.7227342478134157, 1.4454684956268313])  # tool at (1.5, 0)
res = simulate(
    plant,
    law,
    virtual_trajectory,
    2.0,
    q0=q0,
    environment=wall.environment(plant),
    sensor=ForceSensor(std=5.0),
    dt_sim=1e-4,
)  # res.extra: x, x_t, e, ...
# --8<-- [end:example]

x = np.asarray(res.extra["x"])
fx = res.wrench[:, 0]  # the wall's force on the tool along its normal, N
contact = fx > 0
print(f"in contact {contact.mean():.0%} of the run; peak force {fx.max():.0f} N")
print(f"deepest point x = {x[:, 0].min():.4f} m (wall at -1.2 m)")
# the target impedance K = 4000 N/m in series with the wall's 1e5 N/m, pushed 2 cm: ~77 N
ideal = 0.02 * 4000.0 * 1e5 / (4000.0 + 1e5)
late = contact & (res.t > 1.0)  # the second contact, after the estimate has settled
print(f"median force in the second contact {np.median(fx[late]):.1f} N (ideal {ideal:.1f} N)")
print(f"m2 estimate at the end: {res.p_hat[-1, 0]:.3f} kg (guess 2.5 kg, true 1 kg)")
assert contact.any() and not contact.all()
assert x[:, 0].min() > -1.22  # never as deep as the virtual trajectory
assert abs(np.median(fx[late]) - ideal) < 0.2 * ideal
assert abs(res.p_hat[-1, 0] - 1.0) < abs(2.5 - 1.0)  # the estimate moved towards the truth
