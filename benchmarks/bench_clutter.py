"""Planning cost against clutter and motion length (issue: cost grows with the work).

Run: ``python benchmarks/bench_clutter.py [--quick]``.

Scenario: the paper's start and goal, two obstacles (radius 0.05 rad) on the
straight path at 35 % and 65 % of the motion, T* = 1.2 s, exact FK, 100 Hz.

* **Far clutter**: balls of radius 0.01 rad, centres uniform in the Euler box
  ``[-pi/2, pi/2]^3`` at least 0.6 rad from every pose of the straight path
  (the same balls, seeded, in every row).  Baseline: the same plan without them,
  in the same run.
* **Duration**: the same scenario with T = 5, 20, 80, 320 s (the obstacles at
  the same fractions of the path; slower motions have longer conflicts).
* **Validation** of a scenario with 10^4 balls (parsing its TOML file and
  checking start and goal against every ball).
* **A crowded corridor**: 100 balls of radius 0.02-0.04 rad along and beside a
  4 s path.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import SMOKE, print_table, size, verdict

from spmkit import AgileEye, Scenario, plan
from spmkit.metrics import center_distances
from spmkit.planner.scenario import Ball, PlannerOptions
from spmkit.trajectory import JointTrajectory

robot = AgileEye()
START = np.array([1.3206, -0.0337, -1.1890])
GOAL = np.array([1.3461, -0.1918, -0.3439])


def straight(duration: float, n: int = 2001) -> np.ndarray:
    tr = JointTrajectory(START, GOAL, duration)
    return robot.fk_path(tr.at(np.linspace(0, duration, n)), robot.fk(START)[0])


def obstacles(duration: float) -> tuple[Ball, ...]:
    p = straight(duration)
    return tuple(Ball(tuple(p[int(f * (len(p) - 1))]), 0.05, f"obstacle {k + 1}")
                 for k, f in enumerate((0.35, 0.65)))


def far_balls(n: int, seed: int = 0) -> tuple[Ball, ...]:
    rng = np.random.default_rng(seed)
    path = straight(5.0)
    out: list[np.ndarray] = []
    while len(out) < n:
        c = rng.uniform(-np.pi / 2, np.pi / 2, (max(2 * n, 64), 3))
        d = center_distances(c, path, "euler").min(axis=1)
        out.extend(c[d >= 0.6])
    return tuple(Ball(tuple(c), 0.01, f"far {k}") for k, c in enumerate(out[:n]))


def scenario(duration: float = 5.0, extra: tuple[Ball, ...] = ()) -> Scenario:
    return Scenario(START, GOAL, duration, 1.2, obstacles=obstacles(duration) + extra,
                    options=PlannerOptions(fk="exact")).validate()


def timed(s: Scenario, repeats: int) -> tuple[float, bool, int]:
    times, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = plan(s)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), res.success, len(res.trajectory.detours)


def corridor(seed: int = 0) -> Scenario:
    rng = np.random.default_rng(seed)
    p = straight(4.0)
    balls = []
    for k in range(100):
        i = rng.integers(200, 1800)
        side = rng.normal(size=3)
        side *= rng.uniform(0.0, 0.12) / np.linalg.norm(side)
        balls.append(Ball(tuple(p[i] + side), float(rng.uniform(0.02, 0.04)), f"ball {k}"))
    keep = [b for b in balls  # the ends must stay free for the scenario to exist
            if min(np.linalg.norm(np.array(b.center) - p[0]),
                   np.linalg.norm(np.array(b.center) - p[-1])) > b.radius + 0.01]
    return Scenario(START, GOAL, 4.0, 1.0, obstacles=tuple(keep),
                    options=PlannerOptions(fk="exact")).validate()


def toml_with_balls(n: int) -> str:
    lines = [f"[motion]\nstart = {START.tolist()}\ngoal = {GOAL.tolist()}\nduration = 5.0\n"
             "avoidance_duration = 1.2\n"]
    lines += [f"[[obstacles]]\ncenter = {[float(x) for x in b.center]}\nradius = {b.radius}\n"
              for b in far_balls(n)]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repeats, smaller sizes")
    args = ap.parse_args()
    args.quick = args.quick or SMOKE
    reps = 1 if args.quick else 3
    counts = (0, 10, 100, 1000) if args.quick else (0, 10, 100, 1000, 3000, 10_000)
    counts = (0, 10) if SMOKE else counts

    rows = []
    base = None
    for n in counts:
        t, ok, nd = timed(scenario(extra=far_balls(n)), reps)
        base = t if n == 0 else base
        target = {1000: 1.5, 10_000: 3.0}.get(n)
        rows.append((f"{n} far balls ({nd} detours, {'ok' if ok else 'FAILED'})",
                     f"{t:.3f} s ({t / base:.2f}x)",
                     f"<= {target}x" if target else "", verdict(t <= target * base)
                     if target else ""))
    print_table("Planning time with far clutter (radius 0.01 rad, >= 0.6 rad from the path)",
                rows)

    rows = []
    durations = (5.0, 20.0, 80.0) if args.quick else (5.0, 20.0, 80.0, 320.0)
    durations = (5.0,) if SMOKE else durations
    first = None
    for T in durations:
        t, ok, nd = timed(scenario(T), 1 if T > 20 else reps)
        first = t if first is None else first
        rows.append((f"T = {T:g} s ({nd} detours, {'ok' if ok else 'FAILED'})",
                     f"{t:.3f} s ({t / first:.2f}x)", f"<= {T / 5:g}x (linear)",
                     verdict(ok and t <= T / 5 * first)))
    print_table("Planning time against the motion's duration (100 Hz)", rows)

    rows = []
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "clutter.toml"
        f.write_text(toml_with_balls(size(10_000, 100)))
        t0 = time.perf_counter()
        s = Scenario.from_file(f)
        t = time.perf_counter() - t0
    rows.append((f"parse + validate {len(s.balls)} balls", f"{t:.3f} s", "< 0.5 s",
                 verdict(t < 0.5)))
    s = corridor()
    t0 = time.perf_counter()
    res = plan(s)
    t = time.perf_counter() - t0
    rows.append((f"corridor of {len(s.balls)} balls: "
                 f"{'planned' if res.success else 'refused: ' + res.reason[:60]}",
                 f"{t:.3f} s", "< 5 s", verdict(t < 5)))
    print_table("Validation and a crowded corridor", rows)


if __name__ == "__main__":
    main()
