# PUMA 560 used as a 3-DOF vertical planar arm (joints 2, 3 and 5; joints 1, 4, 6 locked).
# Source: thesis Section 3.8 "Real-Time Implementation", Fig. 3.11, Table 3.1 (modified DH,
# degrees) and Table 3.2 (dynamic parameters). Links 1, 2, 3 here are PUMA links 2, 3, "456".
#
# From the thesis (used as printed):
#   - DH rows 2, 3, 5 of Table 3.1: all alpha = 0 (parallel joint axes, motion in the x-y plane);
#     a = 0, 0.432, 0.433; d = 0, -0.094, 0; theta offsets 0;
#   - Table 3.2: masses 16.8, 5.80, 1.25 kg; centres of mass [0.432, 0, -0.094], [0.433, 0, 0],
#     [0.062, 0, 0] in link frames 1, 2, 3 (i.e. links 2 and 3 have their mass centre at the next
#     joint, the wrist/tool lump 0.062 m beyond joint 5); diagonal inertias about the COM;
#     I_motor = `armature` (4.710, 0.830, 0.200); "Friction Coe." = `viscous` (27.63, 4.53, -).
#   - the mass of the third link (wrist, tool and force sensor) is estimated online
#     -> link 3 `unknown: [mass]`. The table's 1.25 kg is kept; the thesis reports the estimate
#     converging to a "true value" of 1.36 kg with the force sensor (Fig. 3.15).
#
# Chosen here:
#   - gravity: the thesis only says "vertical planar ... in x-y plane"; the base y-axis is taken
#     as the upward vertical of Figs. 3.11-3.12 (tip trajectory from (1.2, 0) up to (-0.6, 1)),
#     so gravity = [0, -9.81, 0]. (The PUMA's own frame 2 has y pointing down at theta2 = 0; this
#     planar model uses its own base frame.)
#   - viscous friction of the third joint (PUMA joint 5, "-" in Table 3.2): 0.4273 N m s/rad, the
#     same Corke & Armstrong-Helouvry 1994 value (B G^2 = 82.6e-6 * 71.923^2) as in puma560.yaml.
#   - no Coulomb friction (Table 3.2 gives none).
#   - the tool (task-space) frame, the tip touching the wall of Fig. 3.11: 0.25 m along x of
#     link frame 3 (the thesis gives no tool length; with it the tip reaches 1.115 m).
name: puma3_planar
tool: {xyz: [0.25, 0, 0]}
convention: modified
angle_unit: deg
gravity: [0, -9.81, 0]
links:
  - joint: revolute
    alpha: 0
    a: 0
    d: 0
    theta: 0
    mass: 16.8
    com: [0.432, 0, -0.094]
    inertia: [0.130, 0.524, 0.539, 0, 0, 0]
    armature: 4.710
    friction: {viscous: 27.63}
  - joint: revolute
    alpha: 0
    a: 0.432
    d: -0.094
    theta: 0
    mass: 5.80
    com: [0.433, 0, 0]
    inertia: [0.066, 0.013, 0.086, 0, 0, 0]
    allow_triangle_violation: "thesis Table 3.2 as printed (PUMA link 3, as Table 2.2)"
    armature: 0.830
    friction: {viscous: 4.53}
  - joint: revolute
    alpha: 0
    a: 0.433
    d: 0
    theta: 0
    mass: 1.25
    com: [0.062, 0, 0]
    inertia: [0.020, 0.020, 0.015, 0, 0, 0]
    armature: 0.200
    friction: {viscous: 0.4273}
    unknown: [mass]
