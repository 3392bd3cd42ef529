"""The planner's result, and exact-FK statistics of a path sampled at a fixed rate.

Every result has passed :func:`spmkit.planner.verification.verify` (exact FK,
certified between samples, independent of the planning rate); a plan that
fails it is reported with ``success=False``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import PlanningError
from ..trajectory.joint import JointTrajectory
from .measures import PathStats, Verification
from .scenario import Scenario
from .verification import sampled, statistics

__all__ = ["KCI_DEFINITION", "DetourReport", "PlanResult", "path_statistics", "report_paths",
           "via_points"]

Array = NDArray[np.float64]
KCI_DEFINITION = ("KCI = 1/cond_2(K^-1 J) of Eq. (7), in [0, 1]; min over the certified "
                  "verification samples, mean weighted by time")


def via_points(scenario: Scenario, traj: JointTrajectory) -> dict[str, Any]:
    """The via points of a trajectory: ``times`` (K,) s, ``joints`` and ``poses`` (K, 3) rad.

    The poses are the exact FK tracked from the start along the trajectory (the
    assembly mode the robot is in when it passes them).

    Parameters
    ----------
    scenario : Scenario
        Gives the robot and the start pose.
    traj : JointTrajectory
        The trajectory through the via points.

    Returns
    -------
    dict
        ``times``, ``joints``, ``poses`` as lists (empty without via points).
    """
    if not len(traj.via):
        return {"times": [], "joints": [], "poses": []}
    t = np.r_[traj.t0, np.asarray(traj.via_times)]
    dense = np.unique(np.r_[np.linspace(traj.t0, traj.via_times[-1], 2001), t])
    poses = scenario.robot.fk_path(traj.at(dense), scenario.initial_pose)
    at = np.searchsorted(dense, traj.via_times)
    return {"times": traj.via_times.tolist(), "joints": traj.via.tolist(),
            "poses": poses[at].tolist()}


@dataclass(frozen=True)
class DetourReport:
    """One detour of the plan and how it was found."""

    start_time: float
    duration: float
    amplitude: float
    weights: tuple[float, float, float]
    conflict: str
    length: float
    mean_kci: float
    tried: tuple[tuple[float, int, int], ...]

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: window ``t0`` and ``T_star`` (s), ``L``, the weights, what it avoids."""
        return {"t0": self.start_time, "T_star": self.duration, "L": self.amplitude,
                "alpha": self.weights[0], "beta": self.weights[1], "gamma": self.weights[2],
                "avoids": self.conflict, "objective": self.length,
                "mean_kci_window": self.mean_kci,
                "tried": [{"L": a, "starts": s, "feasible": f} for a, s, f in self.tried]}


@dataclass
class PlanResult:
    """Everything the planner found, measured on the verified trajectory.

    Attributes
    ----------
    success : bool
        The plan passed the exact-FK verification (and the search found no failure).
    scenario : Scenario
        The scenario planned (with any ``fk`` override applied).
    trajectory : JointTrajectory
        The planned motion (base motion plus detours).
    detours : list of DetourReport
        One per detour, in time order.
    reason : str
        Why the plan failed ('' on success).
    iterations, backtracks : int
        Detours tried and returns to an earlier window choice.
    wall_time : float
        Planning time (s).
    fk : str
        The FK the planner used: "exact", "neural" or "network".
    initial_conflicts : list of str
        The base motion's conflicts.
    verification : Verification or None
        Every check of the exact-FK verification.
    stats : PathStats
        The planned trajectory measured on the verification's certified samples.
    baseline : PathStats
        The base trajectory (no detours) measured the same way.
    notes : list of str
        What the scenario's reading changed that the user should know (e.g. a
        duration lengthened to ``motion.avoidance_duration``).
    """

    success: bool
    scenario: Scenario
    trajectory: JointTrajectory
    detours: list[DetourReport]
    reason: str = ""
    iterations: int = 0
    backtracks: int = 0
    wall_time: float = 0.0
    fk: str = "exact"
    initial_conflicts: list[str] = field(default_factory=list)
    verification: Verification | None = None
    stats: PathStats = field(default_factory=lambda: PathStats(samples=0))
    baseline: PathStats = field(default_factory=lambda: PathStats(samples=0))
    notes: list[str] = field(default_factory=list)

    @cached_property
    def via(self) -> dict[str, Any]:
        """The planned trajectory's via points (:func:`via_points`), computed once."""
        return via_points(self.scenario, self.trajectory)

    def raise_for_failure(self) -> PlanResult:
        """Return ``self``, or raise :class:`~spmkit.errors.PlanningError` with the reason."""
        if not self.success:
            raise PlanningError(self.reason)
        return self

    def to_dict(self) -> dict[str, Any]:
        """The JSON form of the result (what ``plan.json`` holds, without the run metadata)."""
        return {"success": self.success, "reason": self.reason, "fk": self.fk,
                "iterations": self.iterations, "backtracks": self.backtracks,
                "wall_time_s": self.wall_time,
                "scenario": self.scenario.to_dict(),
                "trajectory": self.trajectory.to_dict(),
                "detours": [d.to_dict() for d in self.detours],
                "initial_conflicts": self.initial_conflicts,
                "verification": ({} if self.verification is None
                                 else self.verification.to_dict()),
                "stats": self.stats.to_dict(), "baseline": self.baseline.to_dict(),
                "notes": list(self.notes), "kci_definition": KCI_DEFINITION}


def path_statistics(scenario: Scenario, traj: JointTrajectory, rate: float) -> PathStats:
    """Exact-FK measures of a trajectory sampled at ``rate`` Hz (for the viewer and figures).

    The same measures as the plan's own statistics, which come from the
    certified samples of :func:`spmkit.planner.verification.verify` instead.

    Parameters
    ----------
    scenario : Scenario
        Gives the robot, the balls and the start pose.
    traj : JointTrajectory
        The trajectory measured.
    rate : float
        Samples per second.

    Returns
    -------
    PathStats

    Raises
    ------
    AssemblyModeJumpError
        The path has no continuous FK.
    """
    return statistics(scenario, sampled(scenario, traj, traj.times(rate)))


#: The report's figures and viewer share one sampling of at least this many samples
REPORT_SAMPLES = 800
#: ... at least this rate (Hz; the viewer's frames) and at most this many samples
REPORT_MIN_RATE, REPORT_MAX_SAMPLES = 25.0, 5000


def report_paths(result: PlanResult) -> tuple[PathStats, PathStats]:
    """The planned and the base (no detours) paths, sampled once for every figure and the viewer.

    Uniform samples, ``max(REPORT_SAMPLES, 25 Hz x duration)`` of them, capped at
    ``REPORT_MAX_SAMPLES``; exact FK tracked from the start.

    Parameters
    ----------
    result : PlanResult

    Returns
    -------
    planned, base : PathStats
    """
    s = result.scenario
    n = int(min(max(REPORT_SAMPLES, REPORT_MIN_RATE * s.duration), REPORT_MAX_SAMPLES))
    rate = (n - 1) / s.duration
    return (path_statistics(s, result.trajectory, rate),
            path_statistics(s, result.trajectory.with_detours([]), rate))
