"""Long motions of a coaxial SPM: the planner's time against the turned angle.

Run: ``python benchmarks/bench_long_motion.py [--full]`` (``--full`` adds the 999 rad
motion, about 1.5 min).

A coaxial SPM (60, 75, 70, 0 deg) turns all three joints by the same angle in
10 s, no obstacles, exact FK: the verification certifies every interval of the
motion, so its samples grow with the angle.  The baseline, in the same run, is
the generic sequential Newton continuation of ``fk_path`` (what every path used
before: ``FEW_PATHS = 0`` routes every path through it) on the 30 rad motion.
"""

from __future__ import annotations

import sys
import time

from _common import SMOKE, print_table

import spmkit.robots.base as base
from spmkit import Scenario, plan


def coaxial(turn: float) -> Scenario:
    return Scenario.from_dict({
        "robot": {"model": "spm", "alpha1": 1.0471975511965976,
                  "alpha2": 1.3089969389957472, "beta": 1.2217304763960306, "gamma": 0.0},
        "motion": {"start": [0.1, 0.2, 0.3],
                   "goal": [turn + 0.1, turn + 0.2, turn + 0.3], "duration": 10.0,
                   "avoidance_duration": 1.0},
        "planner": {"fk": "exact"}})


def timed(turn: float) -> tuple[float, bool, int]:
    s = coaxial(turn)
    t0 = time.perf_counter()
    r = plan(s)
    return time.perf_counter() - t0, r.success, r.verification.samples if r.verification else 0


def main() -> None:
    turns = ([3.0, 30.0, 100.0] if not SMOKE else [3.0]) + (
        [999.0] if "--full" in sys.argv else [])
    rows = []
    for turn in turns:
        dt, ok, n = timed(turn)
        rows.append((f"{turn:g} rad in 10 s ({n} verification samples)", f"{dt:.2f} s",
                     "verified", "yes" if ok else "NO"))
    few = base.FEW_PATHS
    base.FEW_PATHS = 0
    try:
        dt, ok, n = timed(30.0 if not SMOKE else 3.0)
    finally:
        base.FEW_PATHS = few
    rows.append(("baseline: 30 rad, sequential Newton tracking", f"{dt:.2f} s", "verified",
                 "yes" if ok else "NO"))
    print_table("Long motions of a coaxial SPM (one run each)", rows)


if __name__ == "__main__":
    main()
