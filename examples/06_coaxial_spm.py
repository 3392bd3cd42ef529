"""
A coaxial SPM turning 150 degrees around obstacles
==================================================

A coaxial SPM (a camera gimbal) has its three base joints on one axis
(gamma = 0): turning the three joints by the same angle turns the platform
about that axis, without limit. Here link arcs alpha1 = 60, alpha2 = 75 deg and
platform axes at beta = 70 deg from the platform's axis. The motion turns the
platform 150 degrees about the base axis (joint angles given directly: poses
alone could not say which way round), with three obstacles on the way and
min_kci = 0.3; the planner works with the exact FK of the general SPM,
tracking the assembly mode from the start pose.
"""

import numpy as np

from spmkit import Scenario, SphericalParallelManipulator, plan
from spmkit.planner import Ball, PlannerOptions
from spmkit.report.figures import plot_path_3d

robot = SphericalParallelManipulator(60, 75, 70, 0, degrees=True)  # gamma = 0: coaxial
start_pose = np.zeros(3)  # the home orientation (KCI 0.69 for this geometry)
start = robot.ik(start_pose)
goal = start - np.deg2rad(150)  # every joint -150 deg: a +150 deg turn about the axis
free = Scenario(start, goal, duration=5.0, avoidance_duration=1.0, robot=robot,
                start_pose=start_pose, options=PlannerOptions(fk="exact")).validate()
t = np.linspace(0.0, 5.0, 501)
poses = robot.fk_path(free.trajectory().at(t), start_pose)
balls = tuple(Ball(tuple(poses[i]), 0.05, f"obstacle {k + 1}")
              for k, i in enumerate((150, 250, 350)))  # on the straight turn
scenario = Scenario(start, goal, duration=5.0, avoidance_duration=1.0, robot=robot,
                    start_pose=start_pose, obstacles=balls,
                    options=PlannerOptions(fk="exact", min_kci=0.3)).validate()

result = plan(scenario)
end = robot.fk_path(result.trajectory.at(t), start_pose)[-1]
print(f"{robot!r}")
print(f"success: {result.success} | {result.wall_time:.2f} s | final yaw "
      f"{np.rad2deg(end[0]):.1f} deg | min KCI {result.stats.min_kci:.3f}")
for d in result.detours:
    print(f"window [{d.start_time:.2f}, {d.start_time + d.duration:.2f}] s  L = {d.amplitude:g}"
          f"  ({d.conflict})")
print("verified:", result.verification.passed, "| C3:", result.verification.c3_continuous)
fig = plot_path_3d(result)
assert result.success and abs(np.rad2deg(end[0]) - 150) < 1e-6
