"""A :class:`~spmkit.constraints.Constraint` (a user's, or a built-in keep-in) on a path.

Its margins at the path's samples come from the constraint itself (joints and
the platform's rotation of each sample, in the tracked assembly mode); its bound
between two samples from :meth:`~spmkit.constraints.Constraint.bound`, with the
motion between them measured as for the balls: the platform turns by at most
``ARC_FACTOR`` times the chord of the interval's rotations, and every joint
travels at most its certified speed peak times the interval's duration.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..rotations import euler_to_matrix, matrix_geodesic_distance
from .base import Constraint, margins_of
from .path import ARC_FACTOR, SAFETY, PathConstraint

__all__ = ["ConfigurationConstraint"]

Array = NDArray[np.float64]
Index = NDArray[np.intp]


class ConfigurationConstraint(PathConstraint):
    """A :class:`~spmkit.constraints.Constraint` of a scenario, on its paths.

    Parameters
    ----------
    constraint : Constraint
        Bound to the scenario's robot (:meth:`Constraint.for_robot`).
    scenario : Scenario
        Its start configuration fixes the constraint's columns.
    """

    noun = "constraints"

    def __init__(self, constraint: Constraint, scenario: Any) -> None:
        self.constraint = constraint
        self.key = constraint.name
        self.title = constraint.name
        self.unit = constraint.unit
        self.rotation_lipschitz = constraint.rotation_lipschitz
        self.joint_lipschitz = constraint.joint_lipschitz
        self.safety = SAFETY
        start = euler_to_matrix(np.asarray(scenario.initial_pose)[None])
        self._size = margins_of(constraint, np.asarray(scenario.start)[None], start).shape[1]
        self._labels = list(constraint.labels(self._size))

    @property
    def size(self) -> int:
        """Its columns (fixed: what it gave at the start)."""
        return self._size

    def margins(self, joints: Array, rotations: Array) -> Array:
        """The wrapped constraint's margins (N, size), checked (:func:`margins_of`)."""
        return margins_of(self.constraint, joints, rotations, self._size)

    def bound(self, joints: Array, rotations: Array, margins: Array, rotation_steps: Array,
              joint_steps: Array) -> Array:
        """The wrapped constraint's bound."""
        return np.asarray(self.constraint.bound(joints, rotations, margins, rotation_steps,
                                                joint_steps))

    def path_margins(self, theta: Array, poses: Array, cols: Index, *,
                     fast: bool = False) -> Array:
        """The constraint's margins (N, len(cols)) at the samples (-inf without FK)."""
        shape = poses.shape[:-1]
        flat_t, flat_p = theta.reshape(-1, 3), poses.reshape(-1, 3)
        m = margins_of(self.constraint, flat_t, euler_to_matrix(flat_p), self._size)
        return m[:, cols].reshape(*shape, len(cols))

    def slack(self, theta: Array, poses: Array, times: Array, margins: Array, cols: Index,
              traj: Any) -> Array:
        """``(m_a + m_b) / 2`` minus the constraint's bound on each interval (N-1, len(cols))."""
        rot = euler_to_matrix(poses)
        full = margins_of(self.constraint, theta, rot, self._size)
        rotation = ARC_FACTOR * matrix_geodesic_distance(rot[:-1], rot[1:])
        joint = np.diff(times) * float(np.max(traj.peak_bounds()[0]))
        lower = np.asarray(self.constraint.bound(theta, rot, full, rotation, joint))[:, cols]
        return 0.5 * (margins[:-1] + margins[1:]) - lower

    def label(self, col: int) -> str:
        """The constraint's label of column ``col``."""
        return self._labels[int(col)]

    def item(self, col: int) -> str:
        """The column's label ('' for a constraint of one column)."""
        return self._labels[int(col)] if self._size > 1 else ""
