"""The path protocol: what the planner and its verification measure of a constraint.

A :class:`PathConstraint` is a :class:`~spmkit.constraints.Constraint` (its
``margins(joints, rotations)`` at configurations, its ``name`` and ``unit``) that
the planner measures along sampled paths.  Every built-in is one (the balls, the
KCI bound, the joint ranges, the interference of the links); a user's constraint
becomes one on a scenario's paths (:class:`~spmkit.constraints.configuration.
ConfigurationConstraint`).  Like Drake's ``Constraint`` (bounds and one
evaluation over the decision variables) and OMPL's split of a state check from a
motion check, every path constraint gives

* its **margins** at samples of a path (:meth:`PathConstraint.path_margins`: ``>= 0``
  feasible; one column per scalar constraint: a ball, the KCI bound, a joint's range,
  a pair of links);
* a **certified bound between two samples**: on ``[t_a, t_b]`` the margin stays
  ``>= (m_a + m_b) / 2 - slack_ab`` (:meth:`PathConstraint.slack`), so the
  verification can refine until every interval is certified;
* which columns can matter near given poses (:meth:`PathConstraint.active`:
  thousands of far balls cost nothing), a label for every column, and the
  joint-space position of a conflict for the detour's plane.

The planner's conflict search, its window problem, the verification and the
reports iterate over the scenario's constraints
(:func:`spmkit.planner.constraints.scenario_constraints`) through this protocol
alone: none of them tests a constraint's type or key.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..rotations import matrix_to_euler
from .base import Constraint

__all__ = ["ARC_FACTOR", "KCI_SLOPE_FACTOR", "POSE_STEP", "SAFETY", "SCREEN_REACH",
           "PathConstraint"]

Array = NDArray[np.float64]
Index = NDArray[np.intp]

#: rad: the largest pose chord of a certified interval of the verification
POSE_STEP = 0.02
#: the pose arc (and any link's rotation) of an interval is at most this times its chord
ARC_FACTOR = 2.0
#: safety factor on the sampled KCI slope
KCI_SLOPE_FACTOR = 2.0
#: extra margin (in each constraint's unit; x the body's size for interference) the
#: planner asks at its samples, for the motion between them
SAFETY = 2e-3
#: rad: the screen measures the balls within this margin of a candidate path exactly; the
#: farther ones cannot change a constraint below SCREEN_REACH - SAFETY
SCREEN_REACH = 0.1


class PathConstraint(Constraint, ABC):
    """One kind of constraint on the configurations (joint values and poses) of a path.

    Its public face is the :class:`~spmkit.constraints.Constraint` protocol
    (:meth:`margins` at configurations, :attr:`name`, :attr:`unit`, :meth:`labels`,
    :meth:`bound` from :attr:`rotation_lipschitz` and :attr:`joint_lipschitz`, inf
    where no such constant holds); the planner measures it along paths with
    :meth:`path_margins` and certifies it between samples with :meth:`slack`.
    """

    #: short id, the key of plan.json's rows: "balls", "kci", "joint_range", "interference"
    key: str = ""
    #: no Lipschitz constant in the rotation or the joints is known (a built-in that
    #: has one states it): the planner certifies it with :meth:`slack`
    rotation_lipschitz: float = float("inf")
    joint_lipschitz: float = float("inf")
    #: what it keeps, for reports
    title: str = ""
    #: what its columns are, in the plural ("balls", "joints", "link pairs")
    noun: str = "constraints"
    #: the unit of its margins
    unit: str = "rad"
    #: the extra margin the planner's screen asks for at its samples
    safety: float = SAFETY
    #: the screen caps this constraint's value at this (a far ball cannot matter)
    cap: float = np.inf

    @property
    @abstractmethod
    def size(self) -> int:
        """Number of scalar constraints (columns)."""

    def active(self, poses: Array, reach: float, stride: int = 1) -> Index:
        """Columns whose margin may be ``< reach`` at one of ``poses`` (..., 3) (a superset).

        ``stride > 1``: ``poses`` (..., N, 3) are paths, queried at every
        ``stride``-th sample (see :meth:`spmkit.planner.balls.BallIndex.near`).
        """
        return np.arange(self.size)

    @property  # type: ignore[override]
    def name(self) -> str:
        """Its name: :attr:`key`."""
        return self.key

    def margins(self, joints: Array, rotations: Array) -> Array:
        """Margins (N, size) at configurations: joints (N, 3) rad, platform rotations
        (N, 3, 3) (the :class:`~spmkit.constraints.Constraint` protocol)."""
        rotations = np.asarray(rotations, dtype=np.float64)
        return self.path_margins(np.asarray(joints, dtype=np.float64),
                                 matrix_to_euler(rotations), np.arange(self.size))

    def labels(self, count: int) -> list[str]:
        """Column ``k``'s :meth:`label`."""
        return [self.label(k) for k in range(count)]

    def bound(self, joints: Array, rotations: Array, margins: Array, rotation_steps: Array,
              joint_steps: Array) -> Array:
        """:meth:`Constraint.bound <spmkit.constraints.Constraint.bound>` from the Lipschitz
        constants (-inf where a step needs an infinite one)."""
        steps = [(self.rotation_lipschitz, np.asarray(rotation_steps, dtype=np.float64)),
                 (self.joint_lipschitz, np.asarray(joint_steps, dtype=np.float64))]
        with np.errstate(invalid="ignore"):
            slack = sum(np.where(step > 0, lip * step, 0.0) for lip, step in steps)
        return 0.5 * (margins[:-1] + margins[1:]) - 0.5 * np.asarray(slack)[:, None]

    @abstractmethod
    def path_margins(self, theta: Array, poses: Array, cols: Index, *,
                     fast: bool = False) -> Array:
        """Margins (N, len(cols)) at samples: joint values and poses (N, 3) each.

        ``>= 0`` is feasible.  A pose without FK (NaN) has margin -inf.  ``fast``:
        the planner's screen, which may use a cheaper evaluation of the same value.
        """

    @abstractmethod
    def slack(self, theta: Array, poses: Array, times: Array, margins: Array, cols: Index,
              traj: Any) -> Array:
        """How far (N-1, len(cols)) the margin can fall below the mean of two neighbours.

        On ``[t_k, t_k+1]`` the margin is at least ``(m_k + m_k+1) / 2 -
        slack_k`` (a Lipschitz bound along the interval).
        """

    @abstractmethod
    def label(self, col: int) -> str:
        """What column ``col`` is, for messages."""

    def ball_of(self, col: int) -> int | None:
        """The index into ``scenario.balls`` of column ``col``, or None (a column that is
        not a ball)."""
        return None

    def first_grid(self, times: Array, theta: Array, poses: Array, complete: bool
                   ) -> tuple[Index, Array, Array, Array, float]:
        """The verification's first grid: the columns measured at every sample, their
        margins (N, k), every column's smallest sampled margin and when (those not
        measured: their bound), and the bound certified for the columns not measured
        (inf: every column is measured; a constraint of many far columns, as the balls,
        culls them at once)."""
        cols = np.arange(self.size)
        return (cols, self.path_margins(theta, poses, cols), np.full(self.size, np.inf),
                np.zeros(self.size), np.inf)

    def reference(self, col: int, near: Array) -> Array | None:
        """The joint-space position (3,) of a violation of ``col`` near joint values ``near``
        (the detour's plane passes through it), or None: the path point of the worst
        violation."""
        return None

    def summary(self, lowest: Array, t_lowest: Array) -> dict[str, Any]:
        """The JSON row of a path: the smallest margin of every column and when."""
        if not len(lowest):
            return {"title": self.title, "unit": self.unit, "min_margin": None}
        k = int(np.argmin(lowest))
        return {"title": self.title, "unit": self.unit, "min_margin": float(lowest[k]),
                "t_min": float(t_lowest[k]), "worst": self.item(k)}

    def item(self, col: int) -> str:
        """Which item column ``col`` is, where a report names the one closest to its bound
        (a ball, a joint, a pair of links; '' for a constraint of one column)."""
        return self.label(col)
