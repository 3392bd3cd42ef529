"""The rules that bound a margin between two samples, written once for every consumer.

A margin measured at consecutive samples ``m_a``, ``m_b`` stays, on the motion between
them, at least ``(m_a + m_b - change) / 2`` where ``change`` bounds how far it can move
along that motion (:func:`interval_bound`): a ball's margin by the platform's turn
(``ARC_FACTOR`` times the pose chord), a joint's by its travel, the KCI's by its local
slope times the turn (:func:`kci_change`).  The planner's constraints
(:mod:`spmkit.constraints`) call these functions on arrays; the tracker's compiled
kernels (:mod:`spmkit.online._kernels`) compile the same functions (numba), so the two
cannot state a rule differently.  Only array operations numba compiles are used.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["interval_bound", "kci_change"]

Array = NDArray[np.float64]


def interval_bound(margins: Array, change: Array) -> Array:
    """The lower bound (N-1,) of a margin between its samples (N,), given a bound (N-1,)
    of how far it moves over each interval: ``(m_a + m_b - change) / 2``."""
    return 0.5 * (margins[:-1] + margins[1:] - change)


def kci_change(kci: Array, chord: Array, slope_factor: float, arc_factor: float) -> Array:
    """How far (N-1,) the KCI can move over each interval: ``slope_factor`` times the
    largest sampled slope (per rad of pose chord) of the interval and its two neighbours,
    times the platform's turn ``arc_factor x chord``.

    Parameters
    ----------
    kci : ndarray, shape (N,)
        The KCI (or the KCI minus a bound) at the samples.
    chord : ndarray, shape (N-1,)
        The pose chords of the intervals (rad).
    slope_factor, arc_factor : float
    """
    slope = np.abs(kci[1:] - kci[:-1]) / np.maximum(chord, 1e-300)
    local = slope.copy()
    if len(slope) > 1:
        local[1:] = np.maximum(local[1:], slope[:-1])
        local[:-1] = np.maximum(local[:-1], slope[1:])
    return slope_factor * local * arc_factor * chord
