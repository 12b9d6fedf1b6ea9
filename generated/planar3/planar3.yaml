# 3-DOF vertical planar arm, one of the two cooperating arms of thesis Chapter 4.
# Source: thesis Section 4.3.4 "A Simulation Study" (Fig. 4.1: two 3-DOF vertical planar robots
# carrying a 5 kg plate) and Section 4.4.2 (Fig. 4.11: the same arms carrying a 10 kg plate).
#
# The thesis gives no parameters for the planar arms. Chosen here:
#   - link lengths l1 = 1, l2 = 1, l3 = 0.5 m: the values the same Section 4.3.4 gives for its
#     3-DOF non-planar arms ("With link lengths l1 = 1, l2 = 1, and l3 = 0.5");
#   - masses m1 = m2 = 2 kg, m3 = 1 kg, each link a uniform slender bar of square cross-section
#     s = 0.05 m along its x-axis: com at [l/2, 0, 0], inertia about the COM
#     Ixx = m s^2/6, Iyy = Izz = m (l^2 + s^2)/12
#     (links 1, 2: 8.333333e-4, 0.1670833, 0.1670833; link 3: 4.166667e-4, 0.02104167, 0.02104167);
#   - no armature, no friction, no payload (the plate is shared by the two arms through the load
#     distribution of Section 4.3, not rigidly attached to one arm);
#   - link 3 (the gripper link) `unknown: [mass]`, so the arm can also exercise adaptation;
#   - modified DH, z out of the plane, joint angles from the x-axis; base y-axis up, so
#     gravity = [0, -9.81, 0] ("the third link ... kept vertical to the ground").
name: planar3
tool: {xyz: [0.5, 0, 0]}  # the gripper at the end of link 3 (length 0.5 m)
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
    com: [0.5, 0, 0]
    inertia: [8.333333e-4, 0.1670833, 0.1670833, 0, 0, 0]
  - joint: revolute
    alpha: 0
    a: 1.0
    d: 0
    theta: 0
    mass: 2.0
    com: [0.5, 0, 0]
    inertia: [8.333333e-4, 0.1670833, 0.1670833, 0, 0, 0]
  - joint: revolute
    alpha: 0
    a: 1.0
    d: 0
    theta: 0
    mass: 1.0
    com: [0.25, 0, 0]
    inertia: [4.166667e-4, 0.02104167, 0.02104167, 0, 0, 0]
    unknown: [mass]
