"""The machine's constraints: limit-respecting plans against ruckig, and the interference
distance against a brute-force one.

Run: ``python benchmarks/bench_machine.py`` (needs ``ruckig``: ``pip install '.[bench]'``).

For 100 seeded random motions of the Agile Eye (start and goal joints, no
obstacles) and random per-joint limits of velocity, acceleration and jerk, the
planner (``spmkit.plan``, no ``motion.duration``: the shortest duration within
the limits) is compared with the baseline computed in the same run: ruckig's
time-optimal, jerk-limited, rest-to-rest duration for the same start, goal and
limits, a lower bound of any motion between them.  The same motions are planned
with ``[planner] profile = "time-optimal"`` (target: at most 1.02x ruckig's), and
the first 40 again with a ball (0.08 rad) on the straight motion's way, with both
profiles (target: the time-optimal plan shorter in every case; the ratio printed).
The planned motion is checked against the limits by the verification (exact
derivative peaks).  A straight motion that crosses a singularity is refused by the
verification (its assembly mode changes); such draws are counted and replaced.

The interference distance of a symmetric SPM with the Agile Eye's arcs and a
body (six spheres, tubes) is timed per pose over 10^5 random poses, against the
baseline of the same run: the least distance between 64 points on each link of
every pair (its error is printed too; the exact distance is never above it).
"""

from __future__ import annotations

import time

import numpy as np
from _common import median_time, print_table, ruckig_duration, size, verdict

from spmkit import Scenario, SphericalParallelManipulator, plan
from spmkit.robots import LegBody
from spmkit.robots.body import LINK_PAIRS

N_MOTIONS = size(100, 2)


def scenario(start, goal, v, a, j, profile="4-5-6-7", obstacles=()) -> Scenario:
    return Scenario.from_dict({
        "motion": {"start": list(start), "goal": list(goal), "avoidance_duration": 0.5},
        "limits": {"max_velocity": list(v), "max_acceleration": list(a),
                   "max_jerk": list(j)},
        "obstacles": list(obstacles),
        "planner": {"fk": "exact", "profile": profile}})


def obstacle_on_the_way(s: Scenario) -> dict:
    """A ball (0.08 rad) centred on the straight motion's pose at 45 % of its duration."""
    traj = s.trajectory()
    poses = s.robot.fk_path(traj.at(np.linspace(traj.t0, traj.end_time, 201)),
                            s.initial_pose)
    return {"name": "on the way", "center": poses[90].tolist(), "radius": 0.08}


def _arc_points(a, b, radius, n=64):
    """Points (N, n, 3) of the great arcs from unit a to unit b (N, 3), times radius."""
    ang = np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1, 1))[:, None, None]
    t = np.linspace(0, 1, n)[None, :, None]
    s = np.sin(ang)
    return radius * (np.sin((1 - t) * ang) * a[:, None] + np.sin(t * ang) * b[:, None]) / s


def brute_interference(body, u, v, w):
    """The least distance between 64 points of each link of every pair, minus 2 r (N,)."""
    links = {}
    for i in range(3):
        links[(i, 0)] = _arc_points(np.broadcast_to(u[..., i, :], w[..., i, :].shape),
                                    w[..., i, :], body.proximal_sphere[i])
        links[(i, 1)] = _arc_points(w[..., i, :], v[..., i, :], body.distal_sphere[i])
    best = np.full(len(w), np.inf)
    for p, q in LINK_PAIRS:
        d = np.linalg.norm(links[p][:, :, None] - links[q][:, None], axis=-1)
        best = np.minimum(best, d.min(axis=(1, 2)))
    return best - 2 * body.link_radius


def interference_rows():
    robot = SphericalParallelManipulator(90, 90, 54.7356103172, 54.7356103172, degrees=True)
    body = LegBody([0.6, 0.8, 1.0], [1.2, 1.4, 1.6], 0.05, "m")
    e = np.random.default_rng(1).uniform(-0.6, 0.6, (size(100_000, 3000), 3))
    t_exact = median_time(lambda: body.interference_distance(robot, e, 0), repeats=5)
    m = size(2000, 100)
    u, v, w = robot.leg_vectors(e[:m], 0)
    t_brute = median_time(lambda: brute_interference(body, u, v, w), repeats=3) / m
    exact = body.interference_distance(robot, e[:m], 0)
    gap = brute_interference(body, u, v, w) - exact
    return [
        ("interference distance, exact, per pose (10^5 poses)",
         f"{t_exact / len(e) * 1e6:.2f} us", "-", "-"),
        ("baseline: 64 points per link, per pose", f"{t_brute * 1e6:.1f} us", "-", "-"),
        ("baseline - exact (never below 0), largest", f"{gap.max():.2e} m", ">= 0",
         verdict(gap.min() >= -1e-12)),
    ]


def main() -> None:
    rng = np.random.default_rng(0)
    ratios, times, failures, singular = [], [], 0, 0
    fast_ratios, motions = [], []
    while len(ratios) < N_MOTIONS:
        start, goal = rng.uniform(-1.2, 1.2, (2, 3))
        v, a, j = rng.uniform(0.5, 3.0, 3), rng.uniform(1.0, 10.0, 3), rng.uniform(5.0, 50.0, 3)
        try:
            s = scenario(start, goal, v, a, j)
        except Exception:  # a start or goal at a singular pose: draw again
            continue
        t0 = time.perf_counter()
        r = plan(s)
        times.append(time.perf_counter() - t0)
        if not r.success and "limits" not in r.reason:
            singular += 1  # the straight motion changes assembly mode: refused, draw again
            continue
        if not (r.success and all(row["ok"] for row in r.verification.limits.values())):
            failures += 1
            continue
        fast = plan(scenario(start, goal, v, a, j, "time-optimal"))
        motions.append((start, goal, v, a, j, s))
        ratios.append(r.trajectory.duration / ruckig_duration(start, goal, v, a, j))
        fast_ratios.append(fast.trajectory.duration / ruckig_duration(start, goal, v, a, j)
                           if fast.success and fast.verification.passed else np.inf)
    ratios, fast_ratios = np.array(ratios), np.array(fast_ratios)
    obstructed = []  # (time-optimal / 4-5-6-7 duration) with a ball on the way
    for start, goal, v, a, j, s in motions[:size(40, 2)]:
        ball = obstacle_on_the_way(s)
        slow = plan(scenario(start, goal, v, a, j, obstacles=[ball]))
        fast = plan(scenario(start, goal, v, a, j, "time-optimal", [ball]))
        if not slow.success:
            continue
        obstructed.append(fast.trajectory.duration / slow.trajectory.duration
                          if fast.success and fast.verification.passed else np.inf)
    obstructed = np.array(obstructed)
    rows = [
        ("plan within limits, no obstacles (one plan)", f"{np.median(times) * 1e3:.1f} ms",
         "-", "-"),
        ("plans verified within their limits", f"{len(ratios)} of {len(ratios) + failures}",
         "all", verdict(failures == 0)),
        ("motions through a singularity (refused, drawn again)", str(singular), "-", "-"),
        ("duration / ruckig time-optimal duration, median", f"{np.median(ratios):.3f}",
         ">= 1", verdict(ratios.min() >= 1 - 1e-9)),
        ("duration / ruckig time-optimal duration, worst", f"{ratios.max():.3f}", "-", "-"),
        ("duration / ruckig time-optimal duration, best", f"{ratios.min():.3f}", "-", "-"),
        ('profile = "time-optimal": duration / ruckig\'s, worst (all verified)',
         f"{fast_ratios.max():.6f}", "<= 1.02", verdict(fast_ratios.max() <= 1.02)),
        (f'with a ball on the way ({len(obstructed)} plans): time-optimal / 4-5-6-7 '
         "duration, median", f"{np.median(obstructed):.3f}", "< 1", "-"),
        ("with a ball on the way: time-optimal / 4-5-6-7 duration, worst",
         f"{obstructed.max():.3f}", "< 1 in every case", verdict(obstructed.max() < 1.0)),
    ]
    print_table(f"Limit-respecting plans against ruckig ({N_MOTIONS} random motions)", rows)
    print_table("Leg interference distance", interference_rows())


if __name__ == "__main__":
    main()
