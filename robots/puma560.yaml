# PUMA 560, 6 DOF, as used in the real-time experiments of thesis Section 2.4.
# Sources:
#   - kinematics: thesis Table 2.1 (modified DH, Craig convention, degrees). The thesis values
#     d2 = 0.234, d3 = -0.094, a2 = 0.432, a3 = -0.020, d4 = 0.433 are used as printed (Craig and
#     Corke's mdl_puma560akb have 0.2435, -0.0934, 0.4318, -0.0203, 0.4331).
#   - dynamics, links 1-3: thesis Table 2.2 (mass, centre of mass p_x p_y p_z in link frame i,
#     diagonal inertia about the COM, I_motor = `armature`, "Friction Coe." = `viscous`).
#   - Table 2.2 is silent on link 1's mass/com: mass 0, com [0, 0, 0] as in Armstrong, Khatib &
#     Burdick 1986 (AKB; Corke's mdl_puma560akb: "L(1).m = 0"). Only Izz1 = 0.35 matters since
#     joint 1 is vertical; Ixx1 = Iyy1 = 0 as in AKB (they play no role either).
#   - Table 2.2 lumps links 4-6 into one "456" row (m = 1.25 kg = 0.82 + 0.34 + 0.09). It is split
#     with AKB's per-link values (mdl_puma560akb): m4 = 0.82, m5 = 0.34, m6 = 0.09 kg;
#     com4 = [0, 0, -0.019], com5 = [0, 0, 0], com6 = [0, 0, 0.032] m;
#     I4 = diag(1.8e-3, 1.8e-3, 1.3e-3), I5 = diag(0.3e-3, 0.3e-3, 0.4e-3),
#     I6 = diag(0.15e-3, 0.15e-3, 0.04e-3) kg m^2.
#   - armature of joints 4-6: the "456" row's I_motor = 0.200 for each wrist joint (it matches
#     AKB's Jm G^2 = 35e-6 * G^2 = 0.202, 0.181, 0.206; the row's 0.200 is per motor, unlike its
#     mass which is the sum). Table 2.2's I_motor of joints 1-3 equals AKB's Jm G^2 (1.14, 4.75,
#     0.86), confirming that I_motor is the link-side reflected rotor inertia.
#   - friction not in Table 2.2 (AKB gives none either): from Corke & Armstrong-Helouvry 1994,
#     "A search for consensus among model parameters reported for the PUMA 560 robot", as in
#     Corke's mdl_puma560 / roboticstoolbox-python Puma560 (motor-referenced B, Tc and gear
#     ratios G), reflected to the link side:
#       viscous of joints 4-6 = B G^2 = 71.2e-6, 82.6e-6, 36.7e-6 x G^2 -> 0.4116, 0.4273, 0.2158;
#       coulomb of joints 1-6 = |G| (|Tc+| + |Tc-|)/2 (the spec has one symmetric coefficient;
#       the source's two directions are averaged) -> 25.98, 10.62, 6.364, 1.068, 0.8544, 0.5544 N m.
#     (Joints 1-3 viscous are the thesis's 7.50, 27.63, 4.53, not the source's 5.80, 9.50, 3.98.)
#   - payload: the thesis experiments carry an unknown payload of 6 kg (later 6.42 and 6.93 kg,
#     Section 2.4.1, Figs. 2.9-2.12), estimated online -> `unknown: [mass]`. Chosen here: a 6 kg
#     point mass at [0, 0, 0.1] m in frame 6 (the thesis gives no location; 0.1 m along z6 is just
#     beyond the PUMA's tool flange, 56 mm from the wrist centre).
# Notes: Table 2.2's link 3 inertia (0.066, 0.013, 0.086) violates the triangle inequality
# (Ixx + Iyy < Izz), as AKB's data does; it is positive definite and kept as published
# (`allow_triangle_violation` says so; the loader refuses such a body otherwise, as MuJoCo does
# without `balanceinertia`). Link 1's Ixx1 = Iyy1 = 0 < Izz1 breaks it too (see above).
# Gravity along -z0 (z0 up). Angles in degrees; theta offsets 0 (Table 2.1).
name: puma560
convention: modified
angle_unit: deg
gravity: [0, 0, -9.81]
links:
  - joint: revolute
    alpha: 0
    a: 0
    d: 0
    theta: 0
    mass: 0.0
    com: [0, 0, 0]
    inertia: [0, 0, 0.350, 0, 0, 0]
    allow_triangle_violation: "AKB's Ixx1 = Iyy1 = 0: only Izz1 acts about the vertical joint 1"
    armature: 1.140
    friction: {viscous: 7.50, coulomb: 25.98}
  - joint: revolute
    alpha: -90
    a: 0
    d: 0.234
    theta: 0
    mass: 16.8
    com: [0.068, 0.006, -0.016]
    inertia: [0.130, 0.524, 0.539, 0, 0, 0]
    armature: 4.710
    friction: {viscous: 27.63, coulomb: 10.62}
  - joint: revolute
    alpha: 0
    a: 0.432
    d: -0.094
    theta: 0
    mass: 5.80
    com: [0, -0.070, 0.014]
    inertia: [0.066, 0.013, 0.086, 0, 0, 0]
    allow_triangle_violation: "thesis Table 2.2 as printed (AKB's link 3 data breaks it too)"
    armature: 0.830
    friction: {viscous: 4.53, coulomb: 6.364}
  - joint: revolute
    alpha: 90
    a: -0.020
    d: 0.433
    theta: 0
    mass: 0.82
    com: [0, 0, -0.019]
    inertia: [1.8e-3, 1.8e-3, 1.3e-3, 0, 0, 0]
    armature: 0.200
    friction: {viscous: 0.4116, coulomb: 1.068}
  - joint: revolute
    alpha: -90
    a: 0
    d: 0
    theta: 0
    mass: 0.34
    com: [0, 0, 0]
    inertia: [0.3e-3, 0.3e-3, 0.4e-3, 0, 0, 0]
    armature: 0.200
    friction: {viscous: 0.4273, coulomb: 0.8544}
  - joint: revolute
    alpha: 90
    a: 0
    d: 0
    theta: 0
    mass: 0.09
    com: [0, 0, 0.032]
    inertia: [0.15e-3, 0.15e-3, 0.04e-3, 0, 0, 0]
    armature: 0.200
    friction: {viscous: 0.2158, coulomb: 0.5544}
payload:
  mass: 6.0
  com: [0, 0, 0.1]
  inertia: [0, 0, 0, 0, 0, 0]
  unknown: [mass]
