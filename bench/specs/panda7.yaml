# 7-DOF benchmark robot (not a shipped robot): the Franka Emika Panda.
# Kinematics: the manufacturer's published modified (Craig) DH table, metres and degrees
# (a = [0, 0, 0, 0.0825, -0.0825, 0, 0.088], d = [0.333, 0, 0.316, 0, 0.384, 0, 0],
# alpha = [0, -90, 90, 90, -90, 90, 90]); the flange (d = 0.107) is left out.
# Inertial parameters: the identified values of Gaz, Cognetti, Oliva, Robuffo Giordano and
# De Luca, "Dynamic identification of the Franka Emika Panda robot with retrieval of feasible
# parameters using penalty-based optimization", IEEE RA-L 4(4), 2019, as reproduced in common
# Panda model files: mass (kg), com (m) in link frame i, inertia about the com
# [ixx, iyy, izz, ixy, ixz, iyz] (kg m^2). Their friction model (sigmoid) is not of this
# spec's viscous + Coulomb form and is left out; so are rotor inertias. For benchmarks only:
# the figures serve to make every parameter non-zero and realistic in size.
name: panda7
convention: modified
angle_unit: deg
gravity: [0, 0, -9.81]
links:
  - joint: revolute
    alpha: 0
    a: 0
    d: 0.333
    theta: 0
    mass: 4.970684
    com: [0.003875, 0.002081, -0.04762]
    inertia: [0.70337, 0.70661, 0.009117, -0.000139, 0.006772, 0.019169]
  - joint: revolute
    alpha: -90
    a: 0
    d: 0
    theta: 0
    mass: 0.646926
    com: [-0.003141, -0.02872, 0.003495]
    inertia: [0.007962, 0.02811, 0.025995, -0.003925, 0.010254, 0.000704]
  - joint: revolute
    alpha: 90
    a: 0
    d: 0.316
    theta: 0
    mass: 3.228604
    com: [0.027518, 0.039252, -0.066502]
    inertia: [0.037242, 0.036155, 0.01083, -0.004761, -0.011396, -0.012805]
  - joint: revolute
    alpha: 90
    a: 0.0825
    d: 0
    theta: 0
    mass: 3.587895
    com: [-0.05317, 0.104419, 0.027454]
    inertia: [0.025853, 0.019552, 0.028323, 0.007796, -0.001332, 0.008641]
  - joint: revolute
    alpha: -90
    a: -0.0825
    d: 0.384
    theta: 0
    mass: 1.225946
    com: [-0.011953, 0.041065, -0.038437]
    inertia: [0.035549, 0.029474, 0.008627, -0.002117, -0.004037, 0.000229]
  - joint: revolute
    alpha: 90
    a: 0
    d: 0
    theta: 0
    mass: 1.666555
    com: [0.060149, -0.014117, -0.010517]
    inertia: [0.001964, 0.004354, 0.005433, 0.000109, -0.001158, 0.000341]
  - joint: revolute
    alpha: 90
    a: 0.088
    d: 0
    theta: 0
    mass: 0.735522
    com: [0.010517, -0.004252, 0.061597]
    inertia: [0.012516, 0.010027, 0.004815, -0.000428, -0.001196, -0.000741]
