"""The online tracker's compute time per control period and path, beside ruckig and plan().

Run: ``python benchmarks/bench_online.py`` (needs the extra ``online``: ruckig, numba).

Three configurations, each with 10 balls (obstacles and singular points), KCI >= 0.3,
exact FK and velocity/acceleration/jerk limits: the Agile Eye with joint ranges, the
same with a leg body (its interference kept), and a general SPM (60, 80, 40, 50) deg.
A seeded Lissajous target sweeps through the balls and jumps every second (now and
then far out: unreachable, inside a ball, below the KCI bound); 10^4 periods at 1 kHz
in a plain loop with the garbage collector on.  Per period, in the same run:

* ``Tracker.step``, by the path the period took (tracking, holding, braking, sliding
  round a ball, unreachable) and over every period: p50, p99, p99.9, max;
* ruckig's ``update`` alone toward the target's IK: the bare jerk-limited motion,
  no constraint (the lower bound of any such tracker);
* today's offline ``plan()`` from rest at home to the target (exact FK), on every
  500th period (each call takes far longer than a period).

Targets: p99 <= 1 ms and max <= 5 ms on every path, including the first period (the
kernels are compiled or loaded by the constructor and ``reset``).
"""

from __future__ import annotations

import dataclasses
import gc
import math
import time

import numpy as np
from _common import print_table, size, verdict

import spmkit
from spmkit.online import Tracker
from spmkit.planner import Scenario, plan
from spmkit.planner.scenario import Ball, Limits
from spmkit.robots import LegBody
from spmkit.robots.joint_range import JointRange
from spmkit.trajectory.target import Lissajous

TICKS = size(10_000, 300)
RATE = 1000.0


def scenario() -> Scenario:
    rng = np.random.default_rng(7)
    balls = []
    while len(balls) < 10:
        c = rng.uniform(-0.5, 0.5, 3)
        if np.linalg.norm(c) > 0.15:  # not on the start (home)
            balls.append(Ball(tuple(c), float(rng.uniform(0.03, 0.08)), f"ball {len(balls)}",
                              "obstacle" if len(balls) < 7 else "singular point"))
    limits = Limits(max_velocity=4.0, max_acceleration=40.0, max_jerk=1000.0)
    robot = spmkit.AgileEye()
    s = Scenario(start=np.zeros(3), goal=robot.ik(np.array([0.3, -0.2, 0.1]), 0),
                 duration=2.0, avoidance_duration=1.0, obstacles=tuple(balls[:7]),
                 singular_points=tuple(balls[7:]), robot=robot, limits=limits,
                 joint_range=JointRange(-1.4, 1.4), start_pose=np.zeros(3),
                 options=spmkit.planner.PlannerOptions(fk="exact", min_kci=0.3))
    return s.validate()


def stats(seconds: np.ndarray) -> tuple[float, float, float, float]:
    ms = 1e3 * np.asarray(seconds)
    if not len(ms):
        return (math.nan,) * 4
    return (float(np.median(ms)), float(np.percentile(ms, 99)),
            float(np.percentile(ms, 99.9)), float(ms.max()))


def jumping_target(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Poses and rates (TICKS, 3): a Lissajous sweep around home whose centre jumps every
    second to a seeded pose (some far out: unreachable, inside a ball or below the KCI
    bound), so that every path of the tracker is taken."""
    rng = np.random.default_rng(seed)
    times = np.arange(TICKS) / RATE
    target = Lissajous(np.zeros(3), np.array([0.5, 0.4, 0.45]), np.array([0.31, 0.43, 0.27]),
                       np.array([0.0, 1.0, 2.0]), TICKS / RATE)
    poses, rates = target.at(times)
    offsets = rng.uniform(-0.6, 0.6, (int(TICKS / RATE) + 1, 3))
    offsets[::3] = 0.0  # every third second the plain sweep
    offsets[1::4] *= 2.5  # and now and then far out
    jump = offsets[(times // 1.0).astype(int)]
    return poses + jump, rates


def configurations():
    """(name, tracker, compiled interference?) for the Agile Eye and a general SPM, with
    10 balls, KCI >= 0.3, joint ranges, and with a leg body."""
    s = scenario()
    body = LegBody([0.6, 0.8, 1.0], [1.2, 1.4, 1.6], 0.02, "m")
    general = spmkit.SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    out = [("Agile Eye", Tracker.from_scenario(s, rate_hz=RATE))]
    out.append(("Agile Eye + leg body", Tracker.from_scenario(
        dataclasses.replace(s, body=body), rate_hz=RATE)))
    g = dataclasses.replace(s, robot=general, start=general.ik(np.zeros(3), 0),
                            goal=general.ik(np.array([0.3, -0.2, 0.1]), 0), joint_range=None)
    object.__setattr__(g, "_validated", False)
    out.append(("general SPM (60, 80, 40, 50) deg", Tracker.from_scenario(g, rate_hz=RATE)))
    return out


def path_of(sp) -> str:
    """The tracker's path of one period, by its set-point."""
    if sp.reason.startswith("sliding"):
        return "sliding round a ball"
    return sp.status


def run(tracker, poses, rates):
    """Per-period compute times (s) by path, in a plain loop with the collector on."""
    by: dict[str, list[float]] = {}
    clock = time.perf_counter
    for k in range(TICKS):
        t0 = clock()
        sp = tracker.step(poses[k], rates[k])
        dt = clock() - t0
        by.setdefault(path_of(sp), []).append(dt)
    return by


def main() -> None:
    import ruckig

    poses, rates = jumping_target(7)
    rows = []
    worst_ok = True
    for name, tracker in configurations():
        by = run(tracker, poses, rates)
        every = np.concatenate([np.array(v) for v in by.values()])
        for path, t in [("every period", every), *sorted(by.items())]:
            p50, p99, p999, mx = stats(np.array(t))
            ok = p99 <= 1.0 and mx <= 5.0
            worst_ok &= ok
            rows.append((f"{name}: {path} ({len(t)})",
                         f"p50 {p50:.3f} / p99 {p99:.3f} / p99.9 {p999:.3f} / max {mx:.3f} ms",
                         "p99 <= 1, max <= 5", verdict(ok)))
        gc.unfreeze()  # (each tracker's reset froze the collector's view)
    s = scenario()
    # the bare jerk-limited motion: ruckig's update toward the target's IK every period
    otg, inp, out = ruckig.Ruckig(3, 1.0 / RATE), ruckig.InputParameter(3), \
        ruckig.OutputParameter(3)
    inp.current_position = s.start.tolist()
    inp.max_velocity = s.limits.max_velocity.tolist()
    inp.max_acceleration = s.limits.max_acceleration.tolist()
    inp.max_jerk = s.limits.max_jerk.tolist()
    goals = s.robot.ik(poses, 0, on_invalid="nan")
    goals = np.where(np.isfinite(goals), goals, 0.0)
    ruckig_t = np.empty(TICKS)
    for k in range(TICKS):
        inp.target_position = goals[k].tolist()
        t0 = time.perf_counter()
        otg.update(inp, out)
        ruckig_t[k] = time.perf_counter() - t0
        out.pass_to_input(inp)
    # today's offline planner, from rest at home to the target
    plan_t = []
    for k in range(0, TICKS, size(500, 150)):
        goal = s.robot.ik(poses[k], 0, on_invalid="nan")
        if not np.isfinite(goal).all():
            continue
        sc = dataclasses.replace(s, goal=goal, start_pose=None)
        object.__setattr__(sc, "_validated", False)
        t0 = time.perf_counter()
        try:
            plan(sc, fk="exact")
        except spmkit.errors.SpmkitError:
            pass
        plan_t.append(time.perf_counter() - t0)
    for name, t in (("ruckig update alone (no constraint)", ruckig_t),
                    (f"plan() from rest at home ({len(plan_t)} calls)", np.array(plan_t))):
        p50, p99, p999, mx = stats(t)
        rows.append((name, f"p50 {p50:.3f} / p99 {p99:.3f} / p99.9 {p999:.3f} / max {mx:.3f} "
                           "ms", "baseline", ""))
    print_table(f"Online tracking, {TICKS} periods at {RATE:g} Hz per configuration and path "
                f"(every target met: {verdict(worst_ok)})", rows)


if __name__ == "__main__":
    main()
