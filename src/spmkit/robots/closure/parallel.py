"""Threads for the compiled closure loops (they release the GIL)."""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from itertools import pairwise

import numpy as np

from ...errors import InvalidInputError

__all__ = ["THREAD_MIN", "block_edges", "run_in_blocks", "threads"]

#: poses per thread at least (below, one thread: starting one costs more)
THREAD_MIN = 2048


def threads() -> int:
    """Threads the compiled loops may use: the environment variable
    ``SPMKIT_NUM_THREADS`` if set (a positive integer), else the CPUs this process may
    run on."""
    raw = os.environ.get("SPMKIT_NUM_THREADS", "").strip()
    if raw:
        try:
            value = int(raw)
        except ValueError:
            value = 0
        if value < 1:
            raise InvalidInputError(f"SPMKIT_NUM_THREADS must be a positive integer, got {raw!r}")
        return value
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # (not on every platform)
        return max(1, os.cpu_count() or 1)


def block_edges(n: int, workers: int | None = None) -> list[tuple[int, int]]:
    """Contiguous blocks ``[a, b)`` of n poses, one per thread (at least ``THREAD_MIN``
    poses each)."""
    count = min(threads() if workers is None else workers, max(1, n // THREAD_MIN))
    edges = np.linspace(0, n, count + 1).astype(int)
    return list(pairwise(edges.tolist()))


def run_in_blocks(job: Callable[[int, int], None], n: int) -> None:
    """``job(a, b)`` over the blocks of :func:`block_edges`, in threads where there are
    several (each block writes its own rows)."""
    blocks = block_edges(n)
    if len(blocks) == 1:
        job(*blocks[0])
        return
    with ThreadPoolExecutor(len(blocks)) as pool:
        for future in [pool.submit(job, a, b) for a, b in blocks]:
            future.result()
