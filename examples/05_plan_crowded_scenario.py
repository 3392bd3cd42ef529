"""
Plan through crowded balls, with backtracking
=============================================

Three balls across the straight path, built in code, lie within less than T*
of each other. The first conflict's own window leaves a later one unsolvable;
the planner goes back, moves the first window and clears all three
(``result.backtracks``). With ``max_backtracks = 0`` (the greedy, time-ordered
planner) it fails and says why.
"""

import numpy as np

from spmkit import AgileEye, Scenario, plan
from spmkit.planner import Ball, PlannerOptions

robot = AgileEye()
start = np.array([0.040170100887615634, -0.3856657510151881, 0.9945448190988845])
goal = np.array([0.6221170263810081, -1.0749373548340728, -1.0669685125808226])
balls = (Ball((-0.35549, -0.70586, 0.55982), 0.0523, "ball 1"),
         Ball((-0.27920, -0.70568, 0.52157), 0.0558, "ball 2"),
         Ball((0.07054, -0.72267, 0.35777), 0.0697, "ball 3"))
scenario = Scenario(start, goal, duration=4.0, avoidance_duration=1.0, obstacles=balls,
                    options=PlannerOptions(fk="exact", min_kci=0.02)).validate()

greedy = plan(scenario.with_options(max_backtracks=0))
print("greedy:", greedy.success, "-", greedy.reason)

result = plan(scenario)
print(f"success: {result.success} | {result.wall_time:.2f} s | {result.backtracks} backtrack(s)")
for d in result.detours:
    print(f"window [{d.start_time:.2f}, {d.start_time + d.duration:.2f}] s  L = {d.amplitude:g}"
          f"  weights = {np.round(d.weights, 4).tolist()}  ({d.conflict})")
for c in result.stats.clearance:  # one row per ball, in the scenario's order
    print(f"{c['name']} ({c['field']}): min clearance {c['min_clearance']:+.4f} rad at "
          f"t = {c['t_min']:.2f} s")
print("verified:", result.verification.passed, "| C3:", result.verification.c3_continuous)
assert result.success and not greedy.success

from spmkit.report.figures import plot_kci  # noqa: E402

fig = plot_kci(result)
