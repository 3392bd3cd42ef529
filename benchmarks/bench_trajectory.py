"""Trajectory sampling speed, and the price of the 4-5-6-7 profile against time-optimal motion.

Run: ``python benchmarks/bench_trajectory.py`` (needs ``ruckig``: ``pip install '.[bench]'``).
The baseline is ruckig's time-optimal, jerk-limited, rest-to-rest duration for
the same per-joint limits, computed in the same run.
"""

from __future__ import annotations

import numpy as np
from _common import median_time, print_table, ruckig_duration, size, verdict

from spmkit.trajectory import Detour, JointTrajectory, minimum_duration

N_PAIRS = size(1000, 20)


def main() -> None:
    traj = JointTrajectory([1.3206, -0.0337, -1.1890], [1.3461, -0.1918, -0.3439], 4.0, [
        Detour(0.5, 1.0, 2000.0, [-0.05, 0.0, 0.0]),
        Detour(2.2, 1.0, 500.0, [0.0, 0.05, 0.001])])
    t_sample = median_time(lambda: traj.sample(1000.0), repeats=15, number=20)

    rng = np.random.default_rng(0)
    ratios, t_ours, t_ruckig = [], [], []
    for _ in range(N_PAIRS):
        start, goal = rng.uniform(-np.pi / 2, np.pi / 2, (2, 3))
        v, a, j = rng.uniform(0.5, 3.0, 3), rng.uniform(1.0, 10.0, 3), rng.uniform(5.0, 50.0, 3)
        t_min = minimum_duration(start, goal, v, a, j)
        ratios.append(t_min / ruckig_duration(start, goal, v, a, j))
    ratios = np.array(ratios)
    s, g = np.zeros(3), np.ones(3)
    t_ours = median_time(lambda: minimum_duration(s, g, 1, 2, 5), repeats=7, number=200)
    t_ruckig = median_time(lambda: ruckig_duration(s, g, [1] * 3, [2] * 3, [5] * 3), repeats=7,
                           number=200)
    rows = [
        ("sample 4 s, 2 detours, 1 kHz, all derivatives", f"{t_sample * 1e3:.3f} ms", "< 1 ms",
         verdict(t_sample < 1e-3)),
        ("minimum_duration, one call", f"{t_ours * 1e6:.1f} us", "-", "-"),
        ("baseline: ruckig time-optimal duration, one call", f"{t_ruckig * 1e6:.1f} us", "-",
         "-"),
    ]
    print_table("Trajectories", rows)
    q = np.percentile(ratios, [0, 5, 50, 95, 100])
    print(f"\n### Duration of the 4-5-6-7 profile / ruckig time-optimal duration "
          f"({N_PAIRS} random start/goal pairs and limits)\n")
    print("| min | p5 | median | p95 | max |\n| --- | --- | --- | --- | --- |")
    print("| " + " | ".join(f"{x:.3f}" for x in q) + " |")


if __name__ == "__main__":
    main()
