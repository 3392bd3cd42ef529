"""
Exact kinematics of the Agile Eye
=================================

IK in all 8 working modes, the 4 assembly modes of the FK, the Jacobians of Eq. (7),
the KCI and the distance to the singular set; the figure maps the KCI and the
singular curves on a slice of orientations.
"""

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

# %%
# The KCI on the slice psi = 0.5 rad, and where the singular set crosses it.
import matplotlib.pyplot as plt  # noqa: E402

phi, th = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, 181),
                      np.linspace(-np.pi / 2, np.pi / 2, 181))
grid = np.stack([phi, th, np.full_like(phi, 0.5)], axis=-1)
fig, ax = plt.subplots(figsize=(6, 4.8), layout="constrained")
im = ax.pcolormesh(np.rad2deg(phi), np.rad2deg(th), robot.kci(grid), cmap="viridis")
ax.contour(np.rad2deg(phi), np.rad2deg(th), robot.distance_to_singularity(grid),
           levels=[0.02], colors="w", linewidths=0.8)
fig.colorbar(im, label="KCI (working mode 0)")
ax.set(xlabel="phi [deg]", ylabel="theta [deg]",
       title="KCI at psi = 0.5 rad; white: within 0.02 rad of a singularity")
