"""Forward kinematics along a path, the constraints' margins, and the conflicts of a trajectory.

A *conflict* is a maximal run of planning samples where some constraint of the
scenario (:mod:`spmkit.planner.constraints`: a ball, the KCI bound, a joint
range, the legs' interference) is violated, or where the path has no
continuous forward kinematics (it crosses a singularity).  Poses are those of
the assembly mode the robot starts in: with ``fk="exact"`` the exact FK with
continuous assembly-mode tracking, with ``fk="neural"`` the network refined by
Newton steps (exact, the field's practice), with ``fk="network"`` the raw
network (the paper's literal method; its stated error is added to the balls'
margins).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .constraints import BallConstraint, PathConstraint, scenario_constraints
from .fk_strategies import FKStrategy, fk_strategy
from .scenario import Scenario

__all__ = ["Conflict", "PathEvaluator", "find_conflicts"]

Array = NDArray[np.float64]
Index = NDArray[np.intp]
NEAR_STRIDE = 8  #: paths are queried for near balls at every 8th sample (reach widened)


@dataclass(frozen=True)
class Conflict:
    """A run of violating samples: times (s), what is violated and how deeply.

    ``constraint`` is the key of the constraint (``"balls"``, ``"kci"``,
    ``"joint_range"``, ``"interference"``; ``""`` for a singularity crossing),
    ``column`` its column (a ball's index into ``scenario.balls``, a joint, a
    pair of links), ``depth`` the most negative margin (in the constraint's unit).
    """

    t_start: float
    t_end: float
    t_worst: float
    ball: int | None  # index into scenario.balls, None for any other constraint
    depth: float
    singular: bool = False  # the FK has no continuous branch there (crossing a singularity)
    constraint: str = "balls"
    column: int | None = None
    what: str = ""

    def on_clock(self, t0: float, factor: float) -> Conflict:
        """The conflict on a motion slowed down uniformly by ``factor`` from time ``t0``."""
        if factor == 1.0:
            return self
        return replace(self, t_start=t0 + (self.t_start - t0) * factor,
                       t_end=t0 + (self.t_end - t0) * factor,
                       t_worst=t0 + (self.t_worst - t0) * factor)

    def describe(self, scenario: Scenario) -> str:
        """One line: what is violated (a ball, a bound, a singularity) and when."""
        if self.singular:
            what = "a singularity (no continuous forward kinematics)"
        elif self.what:
            what = self.what
        elif self.ball is not None:
            what = scenario.ball_label(self.ball)
        else:
            what = f"KCI below {scenario.options.min_kci}"
        return f"{what} during [{self.t_start:.3f}, {self.t_end:.3f}] s"


class PathEvaluator:
    """Poses and the constraints' margins of joint samples for one scenario and FK choice."""

    def __init__(self, scenario: Scenario, fk: str | None = None, model: Any = None, *,
                 strategy: FKStrategy | None = None) -> None:
        self.scenario = scenario
        #: How joint paths become poses (see :mod:`spmkit.planner.fk_strategies`).
        self.strategy = strategy if strategy is not None else fk_strategy(scenario, fk, model)
        self.fk = self.strategy.name
        self.extra_margin = self.strategy.margin
        #: The scenario's balls (their margins include the strategy's margin)
        self.balls = BallConstraint(scenario, self.extra_margin)
        #: The scenario's constraints, the balls among them.
        self.constraints: list[PathConstraint] = scenario_constraints(scenario,
                                                                      balls=self.balls)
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
        """What a ball's margin subtracts besides its radius: clearance + the network's error."""
        return self.balls.pad

    def near(self, poses: Array, reach: float, stride: int = 1) -> Index:
        """The balls (indices) whose margin may be ``< reach`` at one of ``poses`` (..., 3)."""
        return self.balls.active(poses, reach, stride)

    def margins(self, poses: Array, balls: Index | None = None) -> Array:
        """Ball margins (N, k): distance - radius - clearance (rad); -inf where no FK."""
        cols = np.arange(self.balls.size) if balls is None else np.asarray(balls)
        return self.balls.path_margins(None, poses, cols)  # type: ignore[arg-type]

    def kci(self, poses: Array, method: str = "svd", theta: Array | None = None) -> Array:
        """KCI (N,) of poses (N, 3); 0 where a pose has no FK (closed form from ``theta``)."""
        ok = np.isfinite(poses).all(-1)
        out = np.zeros(len(poses))
        if ok.any():
            robot = self.scenario.robot
            out[ok] = (robot.kci(poses[ok], self.scenario.working_mode, method=method)
                       if theta is None else
                       robot.kci_from_joints(theta[ok], poses[ok], method=method))
        return out


def _runs(bad: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """The maximal runs ``(first, last)`` of True samples."""
    if not bad.any():
        return []
    d = np.diff(np.r_[0, bad.astype(np.int8), 0])
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def find_conflicts(evaluator: PathEvaluator, times: Array, theta: Array) -> list[Conflict]:
    """Conflicts of a sampled path (joint values (N, 3) at ``times`` (N,)), in time order.

    Each run of samples where some constraint is violated is one conflict,
    attributed to the deepest violation (margins of different constraints are
    compared in their own units, each relative to its ``safety``).
    """
    poses = evaluator.poses(theta)
    undefined = ~np.isfinite(poses).all(-1)
    worst_rel = np.full(len(times), np.inf)  # per sample: the deepest relative violation
    owner = np.full((len(times), 2), -1, dtype=np.intp)  # (constraint, column)
    margins_by: list[tuple[PathConstraint, Index, Array]] = []
    for ci, c in enumerate(evaluator.constraints):
        cols = c.active(poses, 0.0, NEAR_STRIDE)
        if not len(cols):
            continue
        m = c.path_margins(theta, poses, cols, fast=True)
        margins_by.append((c, cols, m))
        rel = m.min(axis=1) / c.safety
        col = cols[np.argmin(m, axis=1)]
        better = rel < worst_rel
        worst_rel = np.where(better, rel, worst_rel)
        owner[better] = np.stack([np.full(better.sum(), ci), col[better]], axis=1)
    bad = (worst_rel < 0) | undefined
    conflicts = []
    for k, j in _runs(bad):
        seg = slice(k, j + 1)
        if undefined[seg].any():  # a singularity: its own kind of conflict
            i = k + int(np.argmax(undefined[seg]))
            conflicts.append(Conflict(times[k], times[j], times[i], None, -np.inf, True,
                                      constraint=""))
            continue
        i = k + int(np.argmin(worst_rel[seg]))
        ci, col = int(owner[i, 0]), int(owner[i, 1])
        c = evaluator.constraints[ci]
        # the deepest sample of that column over the run
        _, cols, m = next(x for x in margins_by if x[0] is c)
        jcol = int(np.flatnonzero(cols == col)[0])
        i = k + int(np.argmin(m[seg, jcol]))
        depth = float(m[seg, jcol].min())
        conflicts.append(Conflict(times[k], times[j], times[i], c.ball_of(col), depth,
                                  constraint=c.key, column=col, what=c.label(col)))
    return conflicts


def conflicts_from_check(scenario: Scenario, check: Any) -> list[Conflict]:
    """The conflicts a failed dense check found between the planning samples.

    ``check`` is a :class:`~spmkit.planner.verification.DenseCheck`: every run of
    its samples where a constraint is violated becomes a conflict (attributed to
    the deepest column), so the planner can detour what its own samples missed
    (a ball smaller than the planning step).  A check that failed for another
    reason (no continuous FK, an interval it could not certify) gives none.
    """
    out = []
    t = check.times
    for part in check.parts:
        if not part.margins.shape[1]:
            continue
        c = part.constraint
        worst = part.margins.min(axis=1)
        for k, j in _runs(worst < 0):
            seg = slice(k, j + 1)
            col_i = int(np.argmin(part.margins[seg].min(axis=0)))
            i = k + int(np.argmin(part.margins[seg, col_i]))
            col = int(part.cols[col_i])
            # the run spans to the neighbouring (free) samples: its true extent
            lo, hi = t[max(k - 1, 0)], t[min(j + 1, len(t) - 1)]
            out.append(Conflict(float(lo), float(hi), float(t[i]), c.ball_of(col),
                                float(part.margins[seg, col_i].min()), constraint=c.key,
                                column=col, what=c.label(col)))
    return sorted(out, key=lambda x: x.t_start)
