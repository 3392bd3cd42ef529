"""One avoidance detour by SQP (paper Sec. 7): weights (alpha, beta, gamma) at increasing L.

For a conflict, windows ``[t0*, t0* + T*]`` are tried in the order of
:func:`_placements` (centred on the time ``t_c`` of closest approach, in joint
space, of the current path to the conflict's joint-space position
``theta_ref``; or on a cluster of conflicts; shorter, then longer windows).
``theta_ref`` is the IK of an obstacle's centre; for a singular point (whose IK
is meaningless) or a KCI conflict, the path point of the worst violation.

In a window the path is ``base + S*(tau*) D`` with the peak deflection ``D = L
w * gain`` (Eq. 16: ``gain`` is the stroke ``theta_F - theta_I``, or ones with
absolute scaling).  For each amplitude L of the schedule (the paper starts at
L = 0 and increases it while a collision remains),
``scipy.optimize.minimize(method="SLSQP")`` finds the deflection, bounded by
``|w_j| <= max_weight``, that

* minimises the detour length inside the window (Eqs. 17-18; or Eq. 13's
  three-segment form ``|L1| + |L2| + |L3|``: window start to the crossing of P,
  the in-plane offset of that crossing from ``theta_ref``, crossing to window end),
* subject to the plane of Eq. (14), ``n . (theta_new(t_c) - theta_ref) = 0`` with
  ``n`` the unit tangent of the path at ``t_c`` (the new path meets P at the time
  the old path did: the deflection is perpendicular to the motion),
* and every constraint of the scenario (:mod:`spmkit.planner.constraints`: the
  balls' clearance, ``KCI >= min_kci``, the joint ranges, the legs' interference)
  at every window sample.

The window's problem is :class:`~spmkit.planner.window.WindowProblem`; this
module places the windows and offers their detours in turn.

SLSQP starts from the best points of a polar grid of deflections in the plane
P, screened coarse to fine (every candidate at ``COARSE_SAMPLES`` window
samples in one batch, then lazily, shortest first, the ones feasible there at
every sample); the first L with a feasible detour ends the search.  Only after
every window's screen found nothing does the last resort run, window by window:
SLSQP from the least infeasible grid point at the largest L.  Far balls cost
(almost) nothing: the screen measures only the balls within ``SCREEN_REACH`` of
a candidate's poses (:mod:`spmkit.planner.balls`).
Among the feasible detours the planner keeps, as the paper, the one of highest
mean KCI in the window among those at most ``kci_length_tolerance`` longer than
the shortest.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np
from numpy.typing import NDArray

from ..trajectory.joint import JointTrajectory
from .conflicts import Conflict, PathEvaluator
from .constraints import SAFETY, SCREEN_REACH
from .window import (
    DetourSolution,
    Tried,
    WindowProblem,
    detour_objective,
    plane_grid,
    preference_order,
)

__all__ = ["SAFETY", "SCREEN_REACH", "DetourSolution", "Tried", "cover_lengths",
           "detour_candidates", "detour_objective", "free_time", "place_window", "plane_grid",
           "preference_order"]

Array = NDArray[np.float64]
POLISH_WINDOWS = 2  #: windows given the last resort (SLSQP from an infeasible start)
#: windows for a conflict longer than 0.9 x 2 T*: these multiples of its length
COVER_FACTORS = (2.0, 3.0, 4.0)


def _busy(traj: JointTrajectory) -> list[tuple[float, float]]:
    """The times (start, end) no new window may overlap, sorted: the detour windows, and
    every via time as an empty interval (a window may end or start there)."""
    return sorted([(d.start_time, d.end_time) for d in traj.detours]
                  + [(float(t), float(t)) for t in traj.via_times])


def place_window(conflict_time: float, length: float, traj: JointTrajectory) -> tuple[float, float]:
    """A window of ``length`` centred on ``conflict_time``, shifted to fit in the trajectory
    and beside the existing windows. Returns (start, length); raises ValueError if none fits."""
    lo, hi = traj.t0, traj.end_time
    length = min(length, traj.duration)
    busy = _busy(traj)
    free = []
    cur = lo
    for a, b in busy:
        if a > cur:
            free.append((cur, a))
        cur = max(cur, b)
    if hi > cur:
        free.append((cur, hi))
    best = None
    for a, b in free:
        if b - a < length - 1e-12:
            continue
        start = min(max(conflict_time - length / 2, a), b - length)
        cost = abs(start + length / 2 - conflict_time)
        if best is None or cost < best[0]:
            best = (cost, start)
    if best is None:
        raise ValueError(f"no free window of {length:.3g} s near t = {conflict_time:.3f} s")
    return best[1], length


def free_time(traj: JointTrajectory, t: float) -> float:
    """Length (s) of the interval around ``t`` free of ``traj``'s detour windows and via times."""
    lo, hi = traj.t0, traj.end_time
    for a, b in _busy(traj):
        if b <= t:
            lo = max(lo, b)
        elif a >= t:
            hi = min(hi, a)
        else:
            return 0.0
    return max(hi - lo, 0.0)


def _reference(evaluator: PathEvaluator, traj: JointTrajectory, conflict: Conflict,
               times: Array, theta: Array) -> tuple[float, Array, Array]:
    """(t_c, theta_ref, n): closest approach time, conflict position and path tangent."""
    s = evaluator.scenario
    near = theta[np.argmin(np.abs(times - conflict.t_worst))]
    # the constraint's own position of the conflict (an obstacle's IK, unwrapped next to
    # the path); a singular point's IK is meaningless (the joint angles jump there) and
    # a KCI, range or interference conflict has no position: the path point of the worst
    # violation
    ref = None
    for c in evaluator.constraints:
        if c.key == conflict.constraint and conflict.column is not None:
            ref = c.reference(conflict.column, near)
    if ref is None:
        ref = near
    # closest approach in joint space, searched around the conflict only (the planning
    # samples there, and a fine grid: a conflict may lie between two planning samples)
    half = s.avoidance_duration / 2
    lo, hi = max(conflict.t_start - half, traj.t0), min(conflict.t_end + half, traj.end_time)
    around = times[(times >= lo) & (times <= hi)]
    local = np.unique(np.r_[around, np.linspace(lo, hi, 65), conflict.t_worst])
    k = int(np.argmin(np.linalg.norm(traj.at(local) - ref, axis=1)))
    t_c = float(local[k])
    vel = traj.at(t_c, 1)
    n = vel / np.linalg.norm(vel) if np.linalg.norm(vel) > 1e-9 else traj.stroke / max(
        np.linalg.norm(traj.stroke), 1e-12)
    return t_c, ref, n


def _placements(conflict: Conflict, conflicts: Sequence[Conflict], t_c: float,
                t_star: float, free: float = np.inf) -> list[tuple[float, float]]:
    """Candidate windows (centre, length) for ``conflict``, in the order they are tried.

    1. T* centred on the closest approach (the paper), then shifted by -T*/4, +T*/4;
    2. T* centred on a *cluster*: this conflict and the later ones it can cover
       (their span at most 0.9 T*), so one hump clears them together;
    3. the same with T*/2 and T*/4 (conflicts taken one at a time);
    4. 1.5 T* and 2 T* on the clusters they can cover (the last resort: a wider
       hump for balls crowded closer than one T* window can clear);
    5. a conflict longer than ``0.9 x 2 T*`` (a slow motion through a ball): windows
       of ``COVER_FACTORS`` times its length centred on it, then the whole free
       time around it (``free``, s: between its neighbouring windows), each also on
       the clusters it covers.
    """
    later = sorted({c.t_end for c in conflicts if c.t_start >= conflict.t_start - 1e-12}
                   | {conflict.t_end})

    def clusters(length: float) -> list[tuple[float, float]]:
        ends = [e for e in later if e - conflict.t_start <= 0.9 * length]
        return [(0.5 * (conflict.t_start + e), length) for e in ends[::-1]]

    out: list[tuple[float, float]] = []
    for factor in (1.0, 0.5, 0.25):
        length = t_star * factor
        out += [(t_c, length), (t_c - 0.25 * length, length), (t_c + 0.25 * length, length)]
        if factor == 1.0:
            out += clusters(length)
    for factor in (1.5, 2.0):
        out += clusters(t_star * factor) + [(t_c, t_star * factor)]
    centre = 0.5 * (conflict.t_start + conflict.t_end)
    for length in cover_lengths(conflict, t_star, free):
        out += [(centre, length)] + clusters(length)
    return out


def cover_lengths(conflict: Conflict, t_star: float, free: float) -> list[float]:
    """Window lengths (s) tried to cover a conflict longer than ``0.9 x 2 T*`` ([] if shorter).

    ``COVER_FACTORS`` times its length that fit in ``free`` (s, the time around it
    free of other windows), then ``free`` itself if the longest of them does not.
    """
    span = conflict.t_end - conflict.t_start
    if not span > 0.9 * 2.0 * t_star:
        return []
    lengths = [f * span for f in COVER_FACTORS if f * span <= free + 1e-9]
    if span < free < COVER_FACTORS[-1] * span - 1e-9:
        lengths.append(free)  # the longest do not fit: the whole free time around it
    return lengths


def detour_candidates(evaluator: PathEvaluator, traj: JointTrajectory, conflict: Conflict,
                      rate: float, conflicts: Sequence[Conflict] = (), polish: bool = True
                      ) -> Iterator[DetourSolution]:
    """The detours that remove ``conflict`` from ``traj``, one per window that admits one.

    Lazily, in the order of :func:`_placements` (``conflicts``, all the conflicts
    of ``traj``, define the clusters); the planner takes the first and comes
    back for the next when a later conflict cannot be solved after it.  With
    ``polish``, after every window's screen, the last resort: SLSQP from the least
    infeasible grid point of the ``POLISH_WINDOWS`` least infeasible windows
    (:func:`~spmkit.planner.plan` searches without it first, over every
    backtrack, and with it only if that fails).
    """
    s = evaluator.scenario
    times = traj.times(rate)
    theta = traj.at(times)
    t_c, ref, n = _reference(evaluator, traj, conflict, times, theta)
    poses = evaluator.poses(theta)  # the current path, tracked from the start
    seen: set[tuple[float, float]] = set()
    free = free_time(traj, 0.5 * (conflict.t_start + conflict.t_end))
    windows = []
    for centre, length in _placements(conflict, conflicts, t_c, s.avoidance_duration, free):
        try:
            t0, t_star = place_window(centre, length, traj)
        except ValueError:
            continue
        key = (round(t0, 6), round(t_star, 6))
        if key in seen:
            continue
        seen.add(key)
        # the pose at the window start selects the assembly mode of the window's paths
        # (where the current path has no FK, e.g. through a singularity: from the start's)
        near = poses[int(np.argmin(np.abs(times - t0)))]
        first = (s.robot.fk(traj.at(t0), near=near, on_invalid="nan")
                 if np.isfinite(near).all() else None)
        if first is not None and not np.isfinite(first).all():
            first = None
        sol = _solve_window(evaluator, traj, conflict, rate, t0, t_star, t_c, ref, n, first)
        if isinstance(sol, DetourSolution):
            yield sol
        elif isinstance(sol, Tried):
            windows.append((sol.least_infeasible, t0, t_star, first))
    # the last resort (``polish``), after every window's screen: SLSQP from the least
    # infeasible grid point at the largest L (a detour no grid point of any window
    # found), in the POLISH_WINDOWS windows whose best grid point is the least infeasible
    windows.sort(key=lambda w: -w[0])
    for _, t0, t_star, first in windows[:POLISH_WINDOWS] if polish else []:
        sol = _solve_window(evaluator, traj, conflict, rate, t0, t_star, t_c, ref, n, first,
                            polish=True)
        if isinstance(sol, DetourSolution):
            yield sol




def _solve_window(evaluator: PathEvaluator, traj: JointTrajectory, conflict: Conflict,
                  rate: float, t0: float, t_star: float, t_c: float, ref: Array, n: Array,
                  first_pose: Array | None, polish: bool = False
                  ) -> DetourSolution | Tried | list[tuple[float, int, int]]:
    """The detour of one window (:class:`~spmkit.planner.window.WindowProblem`), or what
    was tried (``[]``: a window that cannot clear the conflict)."""
    return WindowProblem(evaluator, traj, conflict, rate, t0, t_star, t_c, ref, n,
                         first_pose).solve(polish)
