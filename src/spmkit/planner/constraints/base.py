"""The constraint protocol: one kind of constraint on the configurations along a path.

Like Drake's ``Constraint`` (bounds and one evaluation over the decision
variables) and OMPL's split of a state check from a motion check, every
constraint gives

* its **margins** at samples of a path (``>= 0`` feasible; one column per
  scalar constraint: a ball, the KCI bound, a joint's range, a pair of links);
* a **certified bound between two samples**: on ``[t_a, t_b]`` the margin stays
  ``>= (m_a + m_b) / 2 - slack_ab`` (:meth:`PathConstraint.slack`), so the
  verification can refine until every interval is certified;
* which columns can matter near given poses (:meth:`PathConstraint.active`:
  thousands of far balls cost nothing), a label for every column, and the
  joint-space position of a conflict for the detour's plane.

The planner's conflict search, its window problem, the verification and the
reports iterate over the scenario's constraints
(:func:`spmkit.planner.constraints.scenario_constraints`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import NDArray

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


class PathConstraint(ABC):
    """One kind of constraint on the configurations (joint values and poses) of a path."""

    #: short id, the key of plan.json's rows: "balls", "kci", "joint_range", "interference"
    key: str = ""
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

    @abstractmethod
    def margins(self, theta: Array, poses: Array, cols: Index, *, fast: bool = False) -> Array:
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
