"""01 - Exact kinematics of the Agile Eye: IK in all 8 working modes, FK, Jacobians, KCI."""

import numpy as np

from spmkit import AgileEye

robot = AgileEye()
euler = np.array([0.2, -0.3, 0.5])  # ZYX [phi, theta, psi], rad
for mode in range(8):
    theta = robot.ik(euler, working_mode=mode)
    print(f"working mode {mode}: joint angles {np.round(theta, 4)}")

theta = robot.ik(euler, working_mode=0)
modes = robot.fk(theta)  # the 4 assembly modes: box, box Rx(pi), box Ry(pi), box Rz(pi)
print("assembly modes:\n", np.round(modes, 4))
J, K = robot.jacobians(euler)  # J omega = K theta_dot
print("KCI =", robot.kci(euler), " distance to singularity =", robot.distance_to_singularity(euler))
assert np.allclose(robot.fk(theta, near=euler), euler)
