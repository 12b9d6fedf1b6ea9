# 4-DOF arm with the geometry of the first 4 links of the PUMA 560 (adaptive control case study).
# Source: thesis Section 2.3.10 "A Case Study", Fig. 2.2; kinematics from Table 2.1 (first four
# rows, modified DH, degrees; thesis values d2 = 0.234, d3 = -0.094, a2 = 0.432, a3 = -0.020,
# d4 = 0.433).
#
# From the thesis: all 4 links are point masses, m1 = m2 = m3 = 2 kg, m4 = 0.5 kg; the mass
# centre of links 1-3 is at the link's geometric centre point, that of link 4 at its distal end;
# the robot carries a 0.5 kg point-mass load whose mass is unknown (true m4 + load = 1 kg,
# initial guess 0.5 kg) -> payload `unknown: [mass]`. Gravity along -z0 (z0 up, joint 1 vertical).
#
# Interpretation (ours): link i runs from the origin of frame i to the origin of frame i+1, which
# in frame i is p = Rx(alpha_i) [a_i, 0, d_{i+1}] = [a_i, -sin(alpha_i) d_{i+1}, cos(alpha_i) d_{i+1}]
# (independent of theta_{i+1}); the "geometric centre point" is the midpoint p/2:
#   link 1: alpha1 = -90, a1 = 0,      d2 = 0.234  -> p = [0, 0.234, 0]        -> com [0, 0.117, 0]
#   link 2: alpha2 = 0,   a2 = 0.432,  d3 = -0.094 -> p = [0.432, 0, -0.094]   -> com [0.216, 0, -0.047]
#   link 3: alpha3 = 90,  a3 = -0.020, d4 = 0.433  -> p = [-0.020, -0.433, 0]  -> com [-0.010, -0.2165, 0]
#           (the forearm runs along -y3 to the wrist centre)
#   link 4: distal end = joint 5 = wrist centre = origin of frame 4 (alpha4 = -90, a4 = 0, d5 = 0)
#           -> com [0, 0, 0]; the point-mass payload is held there too (com [0, 0, 0] in frame 4),
#           which is why the thesis can say the robot behaves "as if m4 = 1 kg with no load".
# All inertias are zero (point masses).
#
# Chosen here (not in Section 2.3.10): joint 4 gets armature 0.2 kg m^2 (the wrist-motor I_motor
# of Table 2.2, row "456"). With only point masses on the joint-4 axis, H44 = 0 and the mass
# matrix is singular, so the arm could not be simulated (nor Craig's algorithm, which inverts the
# estimated H). The rotor inertia on joint 4 only adds H44 = 0.2 and leaves joints 1-3 exactly as
# in the thesis model. No friction.
name: puma4
convention: modified
angle_unit: deg
gravity: [0, 0, -9.81]
links:
  - joint: revolute
    alpha: 0
    a: 0
    d: 0
    theta: 0
    mass: 2.0
    com: [0, 0.117, 0]
    inertia: [0, 0, 0, 0, 0, 0]
  - joint: revolute
    alpha: -90
    a: 0
    d: 0.234
    theta: 0
    mass: 2.0
    com: [0.216, 0, -0.047]
    inertia: [0, 0, 0, 0, 0, 0]
  - joint: revolute
    alpha: 0
    a: 0.432
    d: -0.094
    theta: 0
    mass: 2.0
    com: [-0.010, -0.2165, 0]
    inertia: [0, 0, 0, 0, 0, 0]
  - joint: revolute
    alpha: 90
    a: -0.020
    d: 0.433
    theta: 0
    mass: 0.5
    com: [0, 0, 0]
    inertia: [0, 0, 0, 0, 0, 0]
    armature: 0.2
payload:
  mass: 0.5
  com: [0, 0, 0]
  inertia: [0, 0, 0, 0, 0, 0]
  unknown: [mass]
