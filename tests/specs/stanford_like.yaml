# Test fixture (not a shipped robot): a Stanford-arm-like 4-DOF R-R-P-R arm in the STANDARD DH
# convention (roboticstoolbox-python style: T = Rz(theta) Tz(d) Tx(a) Rx(alpha), link frame i at
# the distal end of link i; com and inertia expressed in that frame), angles in RADIANS.
# Kinematics after roboticstoolbox-python's DH Stanford model (d1 = 0.412, d2 = 0.154, prismatic
# joint 3 with fixed theta = -pi/2 and a = 0.0203); masses after Paul 1981 (9.29, 5.01, 4.25,
# 1.08 kg). Everything else is invented to exercise the code: non-zero, non-axis-aligned com;
# full inertia tensors R diag(p) R^T with products of inertia, principal moments p satisfying the
# triangle inequality (link 1: 0.276, 0.255, 0.071; link 2: 0.108, 0.018, 0.100;
# link 3: 2.51, 2.51, 0.006; link 4: 0.002, 0.0015, 0.001 kg m^2); a prismatic offset d3 = 0.3;
# a theta offset on joint 4; armature, viscous and Coulomb friction on every joint; a slightly
# tilted gravity vector (base mounted off-level); unknowns covering every parameter kind; a tool
# frame off every axis of link frame 4 (xyz and rpy), for the task-space functions.
name: stanford_like
tool: {xyz: [0.03, -0.02, 0.11], rpy: [0.3, -0.5, 1.1]}
convention: standard
angle_unit: rad
gravity: [0.3, -0.2, -9.8]
links:
  - joint: revolute
    alpha: -1.5707963267948966
    a: 0
    d: 0.412
    theta: 0
    mass: 9.29
    com: [0.012, 0.0175, -0.1105]
    inertia: [0.270421, 0.237053, 0.0945261, 0.00688279, 0.00787492, 0.0623156]
    armature: 0.95
    friction: {viscous: 1.2, coulomb: 0.4}
  - joint: revolute
    alpha: 1.5707963267948966
    a: 0
    d: 0.154
    theta: 0
    mass: 5.01
    com: [0.021, -0.105, 0.034]
    inertia: [0.102895, 0.0342896, 0.0888158, 0.0182277, -0.00910211, 0.0274452]
    armature: 0.8
    friction: {viscous: 0.9, coulomb: 0.3}
    unknown: [mass, com, inertia]
  - joint: prismatic
    alpha: 0
    a: 0.0203
    d: 0.3
    theta: -1.5707963267948966
    mass: 4.25
    com: [0.015, -0.02, -0.64]
    inertia: [2.28995, 2.41361, 0.32244, 0.145639, -0.693808, 0.459197]
    armature: 0.35
    friction: {viscous: 12.0, coulomb: 2.5}
    unknown: [armature, viscous, coulomb]
  - joint: revolute
    alpha: -1.5707963267948966
    a: 0
    d: 0
    theta: 0.3
    mass: 1.08
    com: [0.004, 0.092, -0.054]
    inertia: [0.00177774, 0.00123011, 0.00149215, 0.000237052, 0.000312532, -0.000145291]
    armature: 0.12
    friction: {viscous: 0.25, coulomb: 0.08}
    unknown: [mass]
