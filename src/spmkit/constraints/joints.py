"""The joint ranges as a constraint: every joint between its stops.

A joint's margin is ``min(theta - lower, upper - theta)`` (rad), 1-Lipschitz in
the joint value; the joint moves at most ``V dt`` in ``dt`` seconds (V the
certified peak of its speed, :meth:`~spmkit.trajectory.JointTrajectory.peak_bounds`),
so on ``[t_a, t_b]`` the margin stays ``>= (m_a + m_b - V (t_b - t_a)) / 2``:
rigorous, no assumption.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .path import SAFETY, PathConstraint

__all__ = ["JointRangeConstraint"]

Array = NDArray[np.float64]
Index = NDArray[np.intp]


class JointRangeConstraint(PathConstraint):
    """One column per actuated joint: its distance to the nearer stop."""

    key = "joint_range"
    noun = "joints"
    title = "joint ranges"
    unit = "rad"
    #: a joint's distance to a stop changes by at most its own travel
    rotation_lipschitz = 0.0
    joint_lipschitz = 1.0

    def __init__(self, scenario: Any) -> None:
        self.range = scenario.joint_range
        self.safety = SAFETY

    @property
    def size(self) -> int:
        """Three joints."""
        return 3

    def path_margins(self, theta: Array, poses: Array, cols: Index, *,
                     fast: bool = False) -> Array:
        """Distance (N, len(cols)) of each joint to its nearer stop (rad)."""
        m = self.range.margins(theta)[:, cols]
        return np.where(np.isfinite(m), m, -np.inf)

    def slack(self, theta: Array, poses: Array, times: Array, margins: Array, cols: Index,
              traj: Any) -> Array:
        """``V_j dt / 2`` (N-1, len(cols)) with V_j the joint's certified speed peak."""
        speed = traj.peak_bounds()[0][cols]
        return 0.5 * np.diff(times)[:, None] * speed[None, :]

    def label(self, col: int) -> str:
        """``"joint 2 range [-1.5, 1.5] rad"``."""
        j = int(col)
        return (f"joint {j + 1} range [{self.range.lower[j]:.4g}, {self.range.upper[j]:.4g}] "
                "rad")
