"""The constraints a plan keeps over its whole motion (:func:`scenario_constraints`).

Each is a :class:`~spmkit.constraints.path.PathConstraint` of :mod:`spmkit.constraints`
(re-exported here):

* :class:`BallConstraint`: obstacles and singular points (``planner.clearance``);
* :class:`KCIConstraint`: ``planner.min_kci``;
* :class:`JointRangeConstraint`: ``[robot] joint_min`` / ``joint_max``;
* :class:`InterferenceConstraint`: ``[robot.body]`` with ``planner.interference_clearance``;
* :class:`ConfigurationConstraint`: every :class:`spmkit.constraints.Constraint` of the
  scenario (``[workspace]`` tilt and torsion, a coaxial robot's disk separation, and the
  user's own, :func:`spmkit.plan`'s ``constraints``).

The motion limits (velocity, acceleration, jerk) bound the time law, not the
path: :mod:`spmkit.planner.limits`.
"""

from __future__ import annotations

from typing import Any

from ...constraints.balls import BLOCK_ELEMENTS, BallConstraint
from ...constraints.configuration import ConfigurationConstraint
from ...constraints.interference import InterferenceConstraint
from ...constraints.joints import JointRangeConstraint
from ...constraints.kci import KCIConstraint
from ...constraints.path import (
    ARC_FACTOR,
    KCI_SLOPE_FACTOR,
    POSE_STEP,
    SAFETY,
    SCREEN_REACH,
    PathConstraint,
)

__all__ = ["ARC_FACTOR", "BLOCK_ELEMENTS", "KCI_SLOPE_FACTOR", "POSE_STEP", "SAFETY",
           "SCREEN_REACH", "BallConstraint", "ConfigurationConstraint",
           "InterferenceConstraint", "JointRangeConstraint", "KCIConstraint", "PathConstraint",
           "scenario_constraints"]


def scenario_constraints(scenario: Any, pad: float = 0.0, *,
                         balls: PathConstraint | None = None) -> list[PathConstraint]:
    """The constraints of a scenario, in a fixed order: balls, KCI, joint ranges, interference,
    then the scenario's :class:`~spmkit.constraints.Constraint` objects in their order.

    Parameters
    ----------
    scenario : Scenario
    pad : float
        Extra ball margin (rad): the raw network's stated error.
    balls : BallConstraint, optional
        The scenario's balls, already made (``pad`` is then theirs).

    Returns
    -------
    list of PathConstraint
        Only the kinds the scenario declares (the balls always: their column set
        may be empty).
    """
    out: list[PathConstraint] = [balls if balls is not None else BallConstraint(scenario, pad)]
    if scenario.options.min_kci is not None:
        out.append(KCIConstraint(scenario))
    if scenario.joint_range is not None:
        out.append(JointRangeConstraint(scenario))
    if scenario.body is not None:
        out.append(InterferenceConstraint(scenario))
    out += [ConfigurationConstraint(c.for_robot(scenario.robot), scenario)
            for c in scenario.constraints]
    return out
