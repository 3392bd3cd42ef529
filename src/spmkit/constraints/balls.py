"""The balls (obstacles and singular points) as a constraint: ``distance - radius >= clearance``.

A margin is ``distance - radius - clearance`` in the scenario's distance
metric (plus the raw network's stated error, when the planner uses it).  It is
1-Lipschitz along the pose path (a distance to a point), so on an interval
whose pose arc is at most ``ARC_FACTOR`` times its chord ``c`` it stays
``>= (m_a + m_b - ARC_FACTOR c) / 2``.  Thousands of balls cost little: the
k-d tree of :mod:`spmkit.planner.balls` gives the few that can matter.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..metrics import center_distances, pose_distance
from ..rotations import wrap_angle
from .path import ARC_FACTOR, POSE_STEP, SAFETY, SCREEN_REACH, PathConstraint

__all__ = ["BLOCK_ELEMENTS", "BallConstraint"]

Array = NDArray[np.float64]
Index = NDArray[np.intp]
#: Most margins (values) measured at once, by the verification and the detour screen.
BLOCK_ELEMENTS = 4_000_000


class BallConstraint(PathConstraint):
    """Every obstacle and singular point of a scenario, one column each.

    Parameters
    ----------
    scenario : Scenario
    pad : float
        Extra margin (rad) besides ``planner.clearance``: the raw network's error.
    """

    key = "balls"
    noun = "balls"
    title = "obstacles and singular points"
    unit = "rad"

    def __init__(self, scenario: Any, pad: float = 0.0) -> None:
        self.scenario = scenario
        self.index = scenario.ball_index
        self.centers, self.radii = scenario.ball_centers, scenario.ball_radii
        self.metric = scenario.options.distance
        self.clearance = scenario.options.clearance
        self.pad = self.clearance + pad
        self.safety = SAFETY
        self.cap = SCREEN_REACH - SAFETY
        # the geodesic distance to a point is 1-Lipschitz in the platform's rotation; the
        # wrapped Euler distance has no such constant (near theta = +-pi/2)
        self.rotation_lipschitz = 1.0 if self.metric == "geodesic" else float("inf")
        self.joint_lipschitz = 0.0

    @property
    def size(self) -> int:
        """Number of balls."""
        return len(self.radii)

    def active(self, poses: Array, reach: float, stride: int = 1) -> Index:
        """The balls whose margin may be ``< reach`` at one of ``poses``
        (:meth:`~spmkit.planner.balls.BallIndex.near`)."""
        return self.index.near(poses, reach + self.pad, stride)

    def path_margins(self, theta: Array, poses: Array, cols: Index, *,
                     fast: bool = False) -> Array:
        """``distance - radius - clearance - pad`` (N, len(cols)); -inf where a pose is NaN."""
        if not len(cols):
            return np.empty((len(poses), 0))
        out = center_distances(poses, self.centers[cols], self.metric) - self.radii[cols] - self.pad
        return np.where(np.isfinite(out), out, -np.inf)

    def slack(self, theta: Array, poses: Array, times: Array, margins: Array, cols: Index,
              traj: Any) -> Array:
        """``ARC_FACTOR c / 2`` for every ball (N-1, len(cols)), c the pose chord."""
        chord = pose_distance(poses[:-1], poses[1:], self.metric)
        return np.broadcast_to((0.5 * ARC_FACTOR * chord)[:, None], (len(chord), len(cols)))

    def label(self, col: int) -> str:
        """The ball's name and field: ``"camera mount (obstacles[2])"``."""
        return self.scenario.ball_label(int(col))

    def reference(self, col: int, near: Array) -> Array | None:
        """An obstacle's joint-space position: the IK of its centre, unwrapped next to
        ``near``; None for a singular point (its IK is meaningless)."""
        s = self.scenario
        ball = s.balls[int(col)]
        if ball.kind != "obstacle":
            return None
        ref = s.robot.ik(np.array(ball.center), s.working_mode, on_invalid="nan")
        return near + wrap_angle(ref - near) if np.isfinite(ref).all() else None

    def ball_of(self, col: int) -> int | None:
        """Column ``col`` is ball ``col`` of ``scenario.balls``."""
        return int(col)

    def first_grid(self, t: Array, theta: Array, poses: Array, complete: bool
                   ) -> tuple[Index, Array, Array, Array, float]:
        """The verification's first grid: the balls that need their margins kept.

        Every ball gets a lower bound of its distance to the samples and a sample
        near it (:meth:`~spmkit.planner.balls.BallIndex.nearest`).  A ball's lower
        bound between samples, ``(m_a + m_b - ARC_FACTOR c) / 2``, is at least
        ``lower - radius - clearance - ARC_FACTOR c_max / 2``; a ball whose bound is
        at least ``ARC_FACTOR POSE_STEP`` keeps that margin everywhere on the path
        (every refined interval has a chord <= POSE_STEP): it is dropped.  The
        others are measured at every sample, in blocks, so memory does not grow
        with the clutter.

        Returns
        -------
        cols : ndarray of int
            The balls kept (their margins measured at every sample).
        margins : ndarray, shape (N, len(cols))
        lowest, t_lowest : ndarray, shape (n_balls,)
            Every ball's smallest sampled margin (for a far ball, that of the sample
            ``nearest`` found) and its time; with ``complete=False`` inf and 0 for
            the balls that cannot need a sample.
        far_bound : float
            A lower bound of every dropped ball's margin along the whole path.
        """
        chord = pose_distance(poses[:-1], poses[1:], self.metric)
        half = 0.5 * ARC_FACTOR * (chord.max() if len(chord) else 0.0)
        index, pad = self.index, self.pad
        if complete:
            k, dist, lower = index.nearest(poses, ARC_FACTOR * POSE_STEP + half + index.r_max
                                           + pad + 1e-9)
            lowest = dist - self.radii - pad
            t_lowest = t[k]
            reach = lower - self.radii - pad - half
            maybe = np.flatnonzero(~(reach >= ARC_FACTOR * POSE_STEP))
            far = np.flatnonzero(reach >= ARC_FACTOR * POSE_STEP)
            far_bound = float(reach[far].min()) if len(far) else np.inf
        else:  # only the verdict: the balls that can need a sample (their margins are exact)
            n = len(index)
            maybe = index.near(poses, ARC_FACTOR * POSE_STEP + half + pad)
            lowest, t_lowest = np.full(n, np.inf), np.zeros(n)
            far_bound = ARC_FACTOR * POSE_STEP if len(maybe) < n else np.inf
        near, columns = [], []
        step = max(1, BLOCK_ELEMENTS // max(len(t), 1))
        for lo in range(0, len(maybe), step):
            idx = maybe[lo:lo + step]
            m = self.path_margins(None, poses, idx)  # type: ignore[arg-type]
            j = np.argmin(m, axis=0)
            lowest[idx], t_lowest[idx] = m[j, np.arange(len(idx))], t[j]
            bound = 0.5 * (m[:-1] + m[1:] - ARC_FACTOR * chord[:, None]).min(axis=0)
            keep = bound < ARC_FACTOR * POSE_STEP
            near.append(idx[keep])
            columns.append(m[:, keep])
            if (~keep).any():
                far_bound = min(far_bound, float(bound[~keep].min()))
        cols = np.concatenate(near) if near else np.empty(0, dtype=np.intp)
        margins = np.concatenate(columns, axis=1) if columns else np.empty((len(t), 0))
        return cols, margins, lowest, t_lowest, far_bound
