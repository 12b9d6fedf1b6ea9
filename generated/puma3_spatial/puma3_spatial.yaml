# 3-DOF spatial arm shaped like the first three joints of a PUMA 560, for the non-planar load
# distribution study of thesis Section 4.3.4 (Figs. 4.8-4.10).
# Source: thesis Section 4.3.4 "Simulation Using Two 3 DOF Non-Planar Robots": "each of which has
# 3 DOF with a structure similar to the first three joints of a PUMA 560 robot", link lengths
# l1 = 1, l2 = 1, l3 = 0.5 m.
#
# Modified DH (Craig): joint 1 vertical at the top of a column of height l1 (frame 1 at d1 = 1 m),
# joint 2 horizontal (alpha1 = 90 deg), joint 3 parallel to it at a2 = l2 = 1 m; the gripper (tool
# frame) at l3 = 0.5 m along x3.
# Chosen here (the thesis gives no inertial data): uniform rods, 10 kg column (COM mid-height,
# [0, 0, -0.5] in frame 1), 8 kg upper arm and 4 kg forearm (COMs at mid-length), inertias of
# slender rods about their COMs (m L^2 / 12 across, a small value along); no armature, no
# friction; gravity along -z0; link 3 (forearm, carrying the gripper) `unknown: [mass]`, as in
# planar3, so the arm can also exercise adaptation.
name: puma3_spatial
convention: modified
angle_unit: deg
gravity: [0, 0, -9.81]
tool: {xyz: [0.5, 0, 0]}
links:
  - joint: revolute
    alpha: 0
    a: 0
    d: 1.0
    theta: 0
    mass: 10.0
    com: [0, 0, -0.5]
    inertia: [0.8333, 0.8333, 0.02, 0, 0, 0]
  - joint: revolute
    alpha: 90
    a: 0
    d: 0
    theta: 0
    mass: 8.0
    com: [0.5, 0, 0]
    inertia: [0.01, 0.6667, 0.6667, 0, 0, 0]
  - joint: revolute
    alpha: 0
    a: 1.0
    d: 0
    theta: 0
    mass: 4.0
    com: [0.25, 0, 0]
    inertia: [0.005, 0.0833, 0.0833, 0, 0, 0]
    unknown: [mass]
