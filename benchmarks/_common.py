"""Shared helpers of the benchmark scripts: medians of repeated timings and a table."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_time(fn: Callable[[], object], repeats: int = 7, number: int = 1) -> float:
    """Median wall time (s) of ``number`` calls of ``fn``, over ``repeats`` repeats, per call."""
    fn()  # warm-up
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
