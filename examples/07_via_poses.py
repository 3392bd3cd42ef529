"""
Via poses: a camera head scanning without stopping
==================================================

The motion passes through two via poses (a scan) on its way from the start to
the goal; between them two small obstacles lie on the base path. The base
trajectory is a minimum-snap chain of septic segments, C3 (jerk-continuous) and
at rest only at the ends; the planner's S* detours are added in windows that
never contain a via time, so every via pose is still hit exactly.
"""

import numpy as np

from spmkit import AgileEye, Scenario, plan
from spmkit.planner import Ball, PlannerOptions
from spmkit.report.figures import plot_path_3d

robot = AgileEye()
start, goal = robot.ik([0.3, 0.1, -0.2]), robot.ik([-0.3, -0.1, 0.4])
via = robot.ik(np.array([[0.35, -0.3, 0.25], [-0.2, 0.3, 0.1]]))  # the scan's poses
free = Scenario(start, goal, duration=6.0, avoidance_duration=1.0, via=via).validate()
base = free.trajectory()  # via times by joint distance
t = np.linspace(0.0, 6.0, 601)
poses = robot.fk_path(base.at(t), robot.fk(start)[0])
between = [0.5 * (base.via_times[0] + base.via_times[1]), 0.5 * (base.via_times[1] + 6.0)]
balls = tuple(Ball(tuple(poses[int(np.searchsorted(t, tb))]), 0.03, f"obstacle {k + 1}")
              for k, tb in enumerate(between))  # on the base path, between the via poses
scenario = Scenario(start, goal, duration=6.0, avoidance_duration=1.0, via=via, obstacles=balls,
                    options=PlannerOptions(fk="exact", min_kci=0.1)).validate()

result = plan(scenario)
traj = result.trajectory
print(f"success: {result.success} | {result.wall_time:.2f} s | via times "
      f"{np.round(traj.via_times, 3).tolist()} s")
for d in result.detours:
    print(f"window [{d.start_time:.2f}, {d.start_time + d.duration:.2f}] s  L = {d.amplitude:g}"
          f"  ({d.conflict})")
hit = np.abs(traj.at(traj.via_times) - via).max()
speed = np.linalg.norm(traj.at(traj.via_times, 1), axis=1)
print(f"via poses hit to {hit:.1e} rad, joint speed there {np.round(speed, 3).tolist()} rad/s")
print("verified:", result.verification.passed, "| C3:", result.verification.c3_continuous)
fig = plot_path_3d(result)
assert result.success and hit <= 1e-9 and speed.min() > 0.05
