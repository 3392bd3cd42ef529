"""Shared helpers of the benchmark scripts: medians of repeated timings and a table.

``SPMKIT_BENCH_SMOKE=1`` runs every script at a tiny size, one repeat (CI does, so that
no script can rot; its figures then mean nothing).
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable

#: every script at a tiny size, one repeat (``SPMKIT_BENCH_SMOKE=1``)
SMOKE = os.environ.get("SPMKIT_BENCH_SMOKE", "") == "1"


def size(full: int, smoke: int) -> int:
    """``full``, or ``smoke`` under ``SPMKIT_BENCH_SMOKE=1``."""
    return smoke if SMOKE else full


def median_time(fn: Callable[[], object], repeats: int = 7, number: int = 1) -> float:
    """Median wall time (s) of ``number`` calls of ``fn``, over ``repeats`` repeats, per call."""
    fn()  # warm-up
    if SMOKE:
        repeats, number = 1, 1
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)


def print_table(title: str, rows: list[tuple[str, str, str, str]]) -> None:
    """Print rows of (measurement, value, target, verdict) as a Markdown table."""
    header = ("measurement", "median", "target", "met")
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(4)]
    print(f"\n### {title}\n")
    for r in [header, tuple("-" * w for w in widths), *rows]:
        print("| " + " | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) + " |")


def verdict(ok: bool) -> str:
    return "yes" if ok else "NO"


def ruckig_duration(start, goal, v, a, j) -> float:
    """ruckig's time-optimal, jerk-limited duration (s), rest to rest, per-joint limits
    (the baseline of the trajectory and machine benchmarks; needs ``ruckig``)."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    otg, inp, out = Ruckig(len(start)), InputParameter(len(start)), Trajectory(len(start))
    inp.current_position, inp.target_position = list(start), list(goal)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(v), list(a), list(j)
    if otg.calculate(inp, out) != Result.Working:
        raise RuntimeError("ruckig failed")
    return out.duration
