# Test fixture (not a shipped robot): a SCARA R-R-P-R arm in the STANDARD DH convention
# (T = Rz(theta) Tz(d) Tx(a) Rx(alpha), link frame i at the distal end of link i), degrees.
# Kinematics after roboticstoolbox-python's DH Cobra600 (d1 = 0.387, a1 = 0.325, a2 = 0.275,
# alpha2 = 180 deg, so the prismatic joint 3 moves along -z0, parallel to gravity). Inertial
# data invented to exercise the code: non-zero, non-axis-aligned com; full inertia tensors
# R diag(p) R^T with products of inertia and principal moments satisfying the triangle inequality
# (link 1: 0.22, 0.20, 0.05; link 2: 0.10, 0.09, 0.02; link 3: 0.004, 0.004, 0.0005;
# link 4: 0.0009, 0.0006, 0.0005; payload: 0.0025, 0.0018, 0.0012 kg m^2); a theta offset on
# joint 1 and a prismatic offset d3 = -0.1; armature and friction on every joint; a payload with
# off-axis com and a full inertia tensor, entirely unknown; a tool 0.12 m along -z4, yawed 30 deg.
name: scara_std
tool: {xyz: [0, 0, -0.12], rpy: [0, 0, 30]}
convention: standard
angle_unit: deg
gravity: [0, 0, -9.81]
links:
  - joint: revolute
    alpha: 0
    a: 0.325
    d: 0.387
    theta: 10
    mass: 6.5
    com: [-0.16, 0.012, -0.035]
    inertia: [0.0740185, 0.178457, 0.217524, 0.0532091, 0.0139727, -0.0101144]
    armature: 1.5
    friction: {viscous: 3.0, coulomb: 1.1}
  - joint: revolute
    alpha: 180
    a: 0.275
    d: 0
    theta: 0
    mass: 3.8
    com: [-0.13, -0.008, 0.045]
    inertia: [0.0306296, 0.0865608, 0.0928096, -0.0147801, 0.0214732, 0.00693992]
    armature: 0.6
    friction: {viscous: 1.4, coulomb: 0.6}
    unknown: [inertia]
  - joint: prismatic
    alpha: 0
    a: 0
    d: -0.1
    theta: 0
    mass: 1.2
    com: [0.006, -0.004, 0.11]
    inertia: [0.00383313, 0.00373513, 0.000931742, 0.000210236, -0.000715541, 0.000901496]
    armature: 0.25
    friction: {viscous: 8.0, coulomb: 3.0}
    unknown: [mass, viscous]
  - joint: revolute
    alpha: 0
    a: 0
    d: 0
    theta: 0
    mass: 0.45
    com: [0.008, 0.005, 0.02]
    inertia: [0.000550529, 0.000672962, 0.000776509, 3.0657e-05, -4.2782e-05, 0.000166633]
    armature: 0.05
    friction: {viscous: 0.1, coulomb: 0.04}
    unknown: [coulomb, armature]
payload:
  mass: 0.8
  com: [0.02, -0.015, 0.06]
  inertia: [0.00134582, 0.00181101, 0.00234316, -0.000203366, -0.000167812, -0.000323683]
  unknown: [mass, com, inertia]
