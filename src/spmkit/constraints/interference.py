"""The legs' interference as a constraint: link tubes of different legs keep apart.

A column per pair of links of different legs (:data:`~spmkit.robots.body.LINK_PAIRS`):
``centre-line distance - 2 link_radius - planner.interference_clearance`` (the
body's length unit), exact (:meth:`~spmkit.robots.body.LegBody.pair_distances`).
Between two samples every point of a link moves at most its radius times the
link's rotation: a proximal link turns by its joint's travel (at most ``V dt``,
V the certified speed peak), a distal link by at most ``ARC_FACTOR`` times the
rotation between its frames at the samples; so the margin stays ``>= (m_a +
m_b - move_a - move_b) / 2``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..robots.body import LINK_PAIRS
from ..rotations import euler_to_matrix
from .path import ARC_FACTOR, SAFETY, PathConstraint

__all__ = ["InterferenceConstraint"]

Array = NDArray[np.float64]
Index = NDArray[np.intp]


class InterferenceConstraint(PathConstraint):
    """One column per pair of links of different legs."""

    key = "interference"
    noun = "link pairs"
    title = "leg interference"

    def __init__(self, scenario: Any) -> None:
        self.scenario = scenario
        self.body = scenario.body
        self.robot = scenario.robot
        self.clearance = scenario.options.interference_clearance
        self.unit = self.body.unit or "length"
        self.safety = SAFETY * self.body.scale

    @property
    def size(self) -> int:
        """12 link pairs."""
        return len(LINK_PAIRS)

    def legs(self, theta: Array, poses: Array) -> tuple[Array, Array, Array]:
        """u (3, 3), v and w (N, 3, 3) from joint values and poses (no IK)."""
        w = self.robot.legs.intermediate_axes(np.asarray(theta, dtype=np.float64))
        v = self.robot.legs.platform_axes_of(euler_to_matrix(np.nan_to_num(poses)))
        v = np.where(np.isfinite(poses).all(-1)[:, None, None], v, np.nan)
        return self.robot.base_axes_array, v, w

    def path_margins(self, theta: Array, poses: Array, cols: Index, *,
                     fast: bool = False) -> Array:
        """``distance - 2 link_radius - clearance`` (N, len(cols)); -inf where a pose is NaN."""
        u, v, w = self.legs(theta, poses)
        d = self.body.pair_distances(u, v, w)[:, cols] - 2 * self.body.link_radius - self.clearance
        return np.where(np.isfinite(d), d, -np.inf)

    def slack(self, theta: Array, poses: Array, times: Array, margins: Array, cols: Index,
              traj: Any) -> Array:
        """Half the two links' largest displacements (N-1, len(cols))."""
        _, v, w = self.legs(theta, poses)
        travel = np.diff(times)[:, None] * traj.peak_bounds()[0][None, :]
        move = self.body.link_motion(w[:-1], v[:-1], w[1:], v[1:], travel, ARC_FACTOR)
        return 0.5 * move[:, cols]

    def label(self, col: int) -> str:
        """``"links leg 1 proximal / leg 2 distal"``."""
        return f"links {self.body.pair_label(int(col))}"
