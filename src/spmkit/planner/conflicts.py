"""Forward kinematics along a path, clearances, and the conflicts of a trajectory.

A *conflict* is a maximal run of samples where the platform is inside an
obstacle or singular-point ball (distance < radius + clearance) or where the
KCI is below ``min_kci``.  Poses are those of the assembly mode the robot
starts in (the one in the Euler box): with ``fk="exact"`` the closed form with
continuous assembly-mode tracking, with ``fk="neural"`` the network refined by
Newton steps (exact, the field's practice), with ``fk="network"`` the raw
network (the paper's literal method; its stated error is added to the margin).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .fk_strategies import FKStrategy, fk_strategy
from .scenario import Scenario, center_distances

__all__ = ["Conflict", "PathEvaluator", "find_conflicts"]

Array = NDArray[np.float64]
NEAR_STRIDE = 8  #: paths are queried for near balls at every 8th sample (reach widened)


@dataclass(frozen=True)
class Conflict:
    """A run of violating samples: times (s), the worst ball (or None for KCI) and depth."""

    t_start: float
    t_end: float
    t_worst: float
    ball: int | None  # index into scenario.balls, None for a KCI violation or a singularity
    depth: float  # most negative margin (rad, or KCI units for a KCI violation)
    singular: bool = False  # the FK has no continuous branch there (crossing a singularity)

    def describe(self, scenario: Scenario) -> str:
        """One line: what is violated (a ball's label, a KCI bound or a singularity) and when."""
        what = (scenario.balls[self.ball].label if self.ball is not None
                else "a singularity (no continuous forward kinematics)" if self.singular
                else f"KCI below {scenario.options.min_kci}")
        return f"{what} during [{self.t_start:.3f}, {self.t_end:.3f}] s"


class PathEvaluator:
    """Poses, KCI and clearances of joint samples for one scenario and FK choice."""

    def __init__(self, scenario: Scenario, fk: str | None = None, model: Any = None, *,
                 strategy: FKStrategy | None = None) -> None:
        self.scenario = scenario
        #: How joint paths become poses (see :mod:`spmkit.planner.fk_strategies`).
        self.strategy = strategy if strategy is not None else fk_strategy(scenario, fk, model)
        self.fk = self.strategy.name
        self.extra_margin = self.strategy.margin
        self.centers, self.radii = scenario.ball_centers, scenario.ball_radii

    def poses(self, theta: Array, first_pose: Array | None = None) -> Array:
        """Poses (..., N, 3) of joint paths (..., N, 3), from the FK strategy.

        ``first_pose`` (3,) is the pose at the paths' first sample, which selects
        the assembly mode the exact FK tracks (default: the scenario's start
        pose, for paths that begin at the start); the networks always answer in
        their trained mode.  Samples where the FK fails (refinement diverges, a
        degenerate lock-up) are NaN: they count as violations.
        """
        return self.strategy.poses(theta, first_pose)

    @property
    def pad(self) -> float:
        """What a margin subtracts besides the radius: clearance + the raw network's error."""
        return self.scenario.options.clearance + self.extra_margin

    def near(self, poses: Array, reach: float, stride: int = 1) -> NDArray[np.intp]:
        """The balls (indices) whose margin may be ``< reach`` at one of ``poses`` (..., 3).

        Every ball left out has a margin ``>= reach`` at every finite pose (see
        :meth:`~spmkit.planner.balls.BallIndex.near`, and its ``stride`` for paths).
        """
        return self.scenario.ball_index.near(poses, reach + self.pad, stride)

    def margins(self, poses: Array, balls: NDArray[np.intp] | None = None) -> Array:
        """Clearance margins (N, k): distance - radius - clearance (rad); < 0 violates.

        ``balls`` (k,) selects the balls (indices into ``scenario.balls``; default:
        all). A pose without FK (NaN) has margin -inf.
        """
        centers, radii = self.centers, self.radii
        if balls is not None:
            centers, radii = centers[balls], radii[balls]
        if not len(radii):
            return np.empty((len(poses), 0))
        dist = center_distances(poses, centers, self.scenario.options.distance)
        out = dist - radii - self.pad
        return np.where(np.isfinite(out), out, -np.inf)

    def kci(self, poses: Array, method: str = "svd", theta: Array | None = None) -> Array:
        """KCI (N,) of poses (N, 3); 0 where a pose has no FK.

        ``method``: see :func:`~spmkit.singularities.kci_from_jacobians` (the screen
        uses the closed form). With the joint angles ``theta`` (N, 3) of the poses,
        no inverse kinematics is needed (:meth:`kci_from_joints`).
        """
        ok = np.isfinite(poses).all(-1)
        out = np.zeros(len(poses))
        if ok.any():
            robot = self.scenario.robot
            out[ok] = (robot.kci(poses[ok], self.scenario.working_mode, method=method)
                       if theta is None else
                       robot.kci_from_joints(theta[ok], poses[ok], method=method))
        return out


def find_conflicts(evaluator: PathEvaluator, times: Array, theta: Array) -> list[Conflict]:
    """Conflicts of a sampled path, in time order."""
    poses = evaluator.poses(theta)
    near = evaluator.near(poses, 0.0, NEAR_STRIDE)  # the balls that can be violated
    margins = evaluator.margins(poses, near)
    min_kci = evaluator.scenario.options.min_kci
    kci_margin = (evaluator.kci(poses, "closed-form", theta) - min_kci if min_kci is not None
                  else np.full(len(times), np.inf))
    undefined = ~np.isfinite(poses).all(-1)
    bad = (margins < 0).any(axis=1) | (kci_margin < 0) | undefined
    conflicts = []
    k = 0
    while k < len(times):
        if not bad[k]:
            k += 1
            continue
        j = k
        while j + 1 < len(times) and bad[j + 1]:
            j += 1
        seg = slice(k, j + 1)
        ball_min = margins[seg].min(axis=0) if margins.shape[1] else np.array([])
        worst_ball = int(np.argmin(ball_min)) if ball_min.size else None
        if undefined[seg].any():  # a singularity: its own kind of conflict
            i = k + int(np.argmax(undefined[seg]))
            conflicts.append(Conflict(times[k], times[j], times[i], None, -np.inf, True))
        elif worst_ball is not None and ball_min[worst_ball] < 0 and (
                min_kci is None or ball_min[worst_ball] <= kci_margin[seg].min()):
            i = k + int(np.argmin(margins[seg, worst_ball]))
            conflicts.append(Conflict(times[k], times[j], times[i], int(near[worst_ball]),
                                      float(ball_min[worst_ball])))
        else:
            i = k + int(np.argmin(kci_margin[seg]))
            conflicts.append(Conflict(times[k], times[j], times[i], None,
                                      float(kci_margin[seg].min())))
        k = j + 1
    return conflicts
