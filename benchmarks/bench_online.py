"""The online tracker's compute time per control period, beside ruckig and plan().

Run: ``python benchmarks/bench_online.py`` (needs the extra ``online``: ruckig, numba).

The Agile Eye with 10 balls (obstacles and singular points), KCI >= 0.3, joint
ranges, exact FK, velocity/acceleration/jerk limits; a seeded Lissajous target that
sweeps through the balls, 10^4 periods at 1 kHz.  Per period, in the same run:

* ``Tracker.step``: goal selection, ruckig's step, the certified stop (FK tracked in
  the assembly mode, every constraint bounded between samples);
* ruckig's ``update`` alone toward the target's IK: the bare jerk-limited motion,
  no constraint (the lower bound of any such tracker);
* today's offline ``plan()`` from the current joints to the target (exact FK), on
  every 500th period (each call takes far longer than a period).

Targets: p99 <= 1 ms and max <= 5 ms per step, over every period including the first
(the kernels are compiled or loaded by the constructor and ``reset``).
"""

from __future__ import annotations

import dataclasses
import gc
import time

import numpy as np
from _common import print_table, size, verdict

import spmkit
from spmkit.online import Tracker
from spmkit.planner import Scenario, plan
from spmkit.planner.scenario import Ball, Limits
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


def stats(seconds: np.ndarray) -> tuple[float, float, float]:
    ms = 1e3 * np.asarray(seconds)
    return float(np.median(ms)), float(np.percentile(ms, 99)), float(ms.max())


def main() -> None:
    import ruckig

    s = scenario()
    target = Lissajous(np.zeros(3), np.array([0.5, 0.4, 0.45]), np.array([0.31, 0.43, 0.27]),
                       np.array([0.0, 1.0, 2.0]), TICKS / RATE)
    times = np.arange(TICKS) / RATE
    poses, rates = target.at(times)
    tracker = Tracker.from_scenario(s, rate_hz=RATE)
    gc.collect()
    gc.freeze()  # as spmkit.online.track and the ROS node do before their loop
    step_t = np.empty(TICKS)
    states = []
    statuses: dict[str, int] = {}
    for k in range(TICKS):
        t0 = time.perf_counter()
        sp = tracker.step(poses[k], rates[k])
        step_t[k] = time.perf_counter() - t0
        states.append(sp.position)
        statuses[sp.status] = statuses.get(sp.status, 0) + 1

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

    # today's offline planner, from the tracker's joints at rest to the target
    plan_t = []
    for k in range(0, TICKS, size(500, 150)):
        goal = s.robot.ik(poses[k], 0, on_invalid="nan")
        if not np.isfinite(goal).all():
            continue
        start = states[k]
        goal = start + np.mod(goal - start + np.pi, 2 * np.pi) - np.pi
        sc = dataclasses.replace(s, start=start, goal=goal, start_pose=None)
        object.__setattr__(sc, "_validated", False)
        t0 = time.perf_counter()
        try:
            plan(sc, fk="exact")
        except spmkit.errors.SpmkitError:
            pass
        plan_t.append(time.perf_counter() - t0)

    rows = []
    for name, t, target_text in (
            ("Tracker.step: 10 balls, KCI, joint ranges, exact FK", step_t,
             "p99 <= 1, max <= 5"),
            ("ruckig update alone (no constraint)", ruckig_t, "baseline"),
            (f"plan() from the current state ({len(plan_t)} calls)", np.array(plan_t),
             "baseline")):
        p50, p99, mx = stats(t)
        ok = "" if target_text == "baseline" else verdict(p99 <= 1.0 and mx <= 5.0)
        rows.append((name, f"p50 {p50:.3f} / p99 {p99:.3f} / max {mx:.3f} ms", target_text,
                     ok))
    print_table(f"Online tracking, {TICKS} periods at {RATE:g} Hz (statuses: "
                + ", ".join(f"{k} {v}" for k, v in statuses.items()) + ")", rows)


if __name__ == "__main__":
    main()
