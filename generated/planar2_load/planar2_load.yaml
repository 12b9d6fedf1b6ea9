# 2-DOF vertical planar arm handling a uniform rectangular bar.
# Source: thesis Fig. 2.1 and Section 2.3.5 "An Example" (closed-form regressor (2.82)/(2.83)),
# reused by Section 2.3.8 (recursive Algorithm 2.1).
#
# From the thesis:
#   - links are point masses, each mass centre at the origin of its own link frame: m1 at joint 1
#     (plays no role in the dynamics), m2 at joint 2, i.e. at distance l1 from joint 1;
#   - joint angles measured from the horizontal x-axis; the potential energy
#     U = m2 g l1 s1 + m3 g [l1 s1 + (l2 + p_x) s12] puts gravity along -y of the base frame;
#   - the load (link 3 = our `payload`) is a uniform rectangular bar, frame 3 at distance l2 along
#     x2, mass centre 3p_C3 = [p_x 0 0], inertia cI_C3 = diag(Ixx, Iyy, Izz);
#   - parameters of interest: m2, m3, m3 p_x, m3 p_x^2, Izz -> link 2 `unknown: [mass]`,
#     payload `unknown: [mass, com, inertia]`.
# Modified DH (Craig), z out of the plane: link 1 alpha0 = 0, a0 = 0; link 2 alpha1 = 0, a1 = l1.
#
# Chosen here (the thesis example is symbolic):
#   - l1 = l2 = 0.5 m, m1 = m2 = 1 kg;
#   - bar: 0.5 kg, length L = 0.2 m along x3, width w = 0.04 m (y3), thickness t = 0.02 m (z3),
#     gripped at one end so p_x = L/2 = 0.1 m; uniform box inertia about its centre:
#     Ixx = m (w^2 + t^2)/12 = 8.333333e-5, Iyy = m (L^2 + t^2)/12 = 1.683333e-3,
#     Izz = m (L^2 + w^2)/12 = 1.733333e-3 kg m^2;
#   - the payload com is expressed in the LAST LINK frame (frame 2), so com = [l2 + p_x, 0, 0];
#   - payload unknown: [mass, com, inertia] (the full load is unknown, as in (2.83); only m3,
#     m3 p_x, m3 p_x^2 and Izz are identifiable in the plane).
name: planar2_load
convention: modified
angle_unit: deg
gravity: [0, -9.81, 0]
links:
  - joint: revolute
    alpha: 0
    a: 0
    d: 0
    theta: 0
    mass: 1.0
    com: [0, 0, 0]
    inertia: [0, 0, 0, 0, 0, 0]
  - joint: revolute
    alpha: 0
    a: 0.5
    d: 0
    theta: 0
    mass: 1.0
    com: [0, 0, 0]
    inertia: [0, 0, 0, 0, 0, 0]
    unknown: [mass]
payload:
  mass: 0.5
  com: [0.6, 0, 0]
  inertia: [8.333333e-5, 1.683333e-3, 1.733333e-3, 0, 0, 0]
  unknown: [mass, com, inertia]
