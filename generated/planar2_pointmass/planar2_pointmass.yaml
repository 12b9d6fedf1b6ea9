# 2-DOF vertical planar arm of the adaptive impedance control simulation.
# Source: thesis Section 3.7 "A Simulation Study", Fig. 3.4.
#
# From the thesis: point masses at the distal end of each link, m1 = 2 kg, m2 = 1 kg (0.5 kg
# link mass plus a 0.5 kg payload, lumped into one point mass), l1 = l2 = 1 m; the arm moves in
# a vertical plane (start point (1.5, 0), elliptic virtual trajectory x_2v = sin(pi t)); m2 is the
# parameter estimated online (Figs. 3.8-3.10) -> link 2 `unknown: [mass]`.
#
# Modified DH (Craig), z out of the plane, so link frame i is at joint i:
#   link 1: alpha0 = 0, a0 = 0; its mass "at the distal end" is at [l1, 0, 0] in frame 1;
#   link 2: alpha1 = 0, a1 = l1; its mass at [l2, 0, 0] in frame 2 (the end point).
# Chosen here: the thesis does not write the gravity vector; the base y-axis is taken as the
# upward vertical of Fig. 3.4 (x horizontal), so gravity = [0, -9.81, 0]. m2 is kept as one
# lumped link mass (as the thesis estimates it) rather than split into link + payload.
# The end point (where the wall is touched) is the tool frame: [l2, 0, 0] in frame 2.
name: planar2_pointmass
tool: {xyz: [1.0, 0, 0]}
convention: modified
angle_unit: deg
gravity: [0, -9.81, 0]
links:
  - joint: revolute
    alpha: 0
    a: 0
    d: 0
    theta: 0
    mass: 2.0
    com: [1.0, 0, 0]
    inertia: [0, 0, 0, 0, 0, 0]
  - joint: revolute
    alpha: 0
    a: 1.0
    d: 0
    theta: 0
    mass: 1.0
    com: [1.0, 0, 0]
    inertia: [0, 0, 0, 0, 0, 0]
    unknown: [mass]
