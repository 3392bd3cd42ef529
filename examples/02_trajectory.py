"""
A jerk-continuous joint trajectory
==================================

The 4-5-6-7 polynomial of Eq. (9) with one S* avoidance detour (Eqs. 15-16),
sampled and exported as CSV and ROS-style YAML; the figure shows the joint
angles and their derivatives.
"""

import tempfile
from pathlib import Path

import numpy as np

from spmkit.trajectory import Detour, JointTrajectory, minimum_duration
from spmkit.trajectory.export import write_csv, write_ros_yaml

start, goal = np.array([1.3206, -0.0337, -1.1890]), np.array([1.3461, -0.1918, -0.3439])
T = minimum_duration(start, goal, max_velocity=1.0, max_acceleration=2.0, max_jerk=10.0)
print(f"shortest 4-5-6-7 duration for the limits: {T:.3f} s")
traj = JointTrajectory(start, goal, 4.0, [Detour(1.0, 1.0, 0.2, [0.0, 1.0, 0.5],
                                                 scaling="absolute")])
sample = traj.sample(rate_hz=500)
print("peak |jerk| per joint:", np.abs(sample.jerk).max(axis=0))
out = Path(tempfile.mkdtemp())
write_csv(sample, out / "trajectory.csv")
write_ros_yaml(sample, out / "trajectory.yaml")
print("written to", out)

from spmkit.report.figures import plot_joint_trajectory  # noqa: E402

fig = plot_joint_trajectory(traj)
