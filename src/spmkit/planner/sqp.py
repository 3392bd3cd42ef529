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
* and clearance ``>= radius + margin`` to every ball and ``KCI >= min_kci`` at
  every window sample.

SLSQP starts from the best points of a polar grid of deflections in the plane
P, screened coarse to fine (every candidate at ``COARSE_SAMPLES`` window
samples in one batch, then lazily, shortest first, the ones feasible there at
every sample); the first L with a feasible detour ends the search.  Only after
every window's screen found nothing does the last resort run, window by window:
SLSQP from the least infeasible grid point at the largest L.  Far balls cost
(almost) nothing: the screen measures only the balls within ``SCREEN_REACH`` of
a candidate's poses (:mod:`.balls`).
Among the feasible detours the planner keeps, as the paper, the one of highest
mean KCI in the window among those at most ``kci_length_tolerance`` longer than
the shortest.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from ..rotations import wrap_angle
from ..trajectory.joint import Detour, JointTrajectory
from ..trajectory.profiles import avoidance_term
from .conflicts import NEAR_STRIDE, Conflict, PathEvaluator
from .scenario import MAX_WINDOW_SAMPLES
from .verification import BLOCK_ELEMENTS, dense_check

__all__ = ["DetourSolution", "cover_lengths", "detour_candidates", "detour_objective",
           "free_time", "place_window", "plane_grid", "preference_order"]

Array = NDArray[np.float64]
SAFETY = 2e-3  # rad (and KCI units): extra margin at planning samples, for between-sample motion
#: rad: the screen measures the balls within this margin of a candidate path exactly; the
#: farther ones cannot change a constraint below SCREEN_REACH - SAFETY
SCREEN_REACH = 0.1
#: the screen's first pass measures every candidate at this many window samples (evenly
#: spread, the ends included); the candidates feasible there are then measured at all
COARSE_SAMPLES = 9
FINE_BATCH = 16  #: candidates refined at once, in the order they are wanted
POLISH_WINDOWS = 2  #: windows given the last resort (SLSQP from an infeasible start)
POLISH_MAXITER = 20  #: SLSQP iterations of the last resort
SQP_FTOL = 1e-5  #: SLSQP's stopping precision on the objective (rad of window length)
FD_STEP = 1.5e-8  #: relative forward-difference step of SLSQP's gradients (sqrt(eps))
#: windows for a conflict longer than 0.9 x 2 T*: these multiples of its length
COVER_FACTORS = (2.0, 3.0, 4.0)


@dataclass(frozen=True)
class DetourSolution:
    """The chosen detour and how it was found."""

    detour: Detour
    conflict: Conflict
    length: float  # objective value (rad)
    mean_kci: float  # over the window samples
    min_margin: float  # over the balls within SCREEN_REACH of the window (inf if none)
    tried: tuple[tuple[float, int, int], ...]  # (L, starts run, feasible solutions)
    evaluations: int


class Tried(list):
    """What a window tried, ``(L, starts, feasible)`` per amplitude, when it found no detour.

    ``least_infeasible`` is the largest (least negative) worst constraint value of
    its grid points reachable at the largest L.
    """

    def __init__(self, entries: list[tuple[float, int, int]], least_infeasible: float) -> None:
        super().__init__(entries)
        self.least_infeasible = least_infeasible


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
    ball = s.balls[conflict.ball] if conflict.ball is not None else None
    if ball is not None and ball.kind == "obstacle":
        # the obstacle's joint-space position: IK of its centre, unwrapped next to the path
        ref = s.robot.ik(np.array(ball.center), s.working_mode, on_invalid="nan")
        ref = near + wrap_angle(ref - near) if np.isfinite(ref).all() else near
    else:
        # a singular point's IK is meaningless (the joint angles jump there), and a KCI
        # conflict has no position: use the path point of the worst violation
        ref = near
    # closest approach in joint space, searched around the conflict only
    half = s.avoidance_duration / 2
    around = (times >= conflict.t_start - half) & (times <= conflict.t_end + half)
    idx = np.flatnonzero(around)
    k = int(idx[np.argmin(np.linalg.norm(theta[idx] - ref, axis=1))])
    t_c = float(times[k])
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


def _plane_basis(n: Array, away: Array) -> tuple[Array, Array]:
    """Orthonormal (e1, e2) spanning the plane normal to ``n``; e1 along ``away`` if it can."""
    perp = away - n * (n @ away)
    if np.linalg.norm(perp) > 1e-6 * max(np.linalg.norm(away), 1e-300):
        e1 = perp
    else:  # away is (nearly) along n: any direction normal to n
        e1 = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
    e1 = e1 - n * (n @ e1)  # twice Gram-Schmidt: normal to n to rounding
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return e1, e2 - n * (n @ e2)


def plane_grid(n: Array, ref: Array, base_c: Array, shape_c: float) -> Array:
    """The screen's peak deflections (481, 3), all in the plane of Eq. (14).

    The plane is ``n . (base_c + shape_c D - ref) = 0`` (the new path meets the
    plane P through ``ref`` normal to the motion ``n`` at the time ``t_c``); row 0
    is its point nearest to ``D = 0``, the others lie on 20 circles (radii
    0.005-1.5 rad, geometric) of 24 directions around it.
    """
    d0 = n * (n @ (ref - base_c)) / shape_c
    e1, e2 = _plane_basis(n, base_c - ref)
    radii = np.geomspace(0.005, 1.5, 20)
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    grid = (radii[:, None, None] * (np.cos(angles)[None, :, None] * e1
                                    + np.sin(angles)[None, :, None] * e2)).reshape(-1, 3)
    return d0 + np.concatenate([np.zeros((1, 3)), grid])


def detour_objective(kind: str, paths: Array, cross: Array, ref: Array) -> Array:
    """The objective (C,) of window paths (C, N, 3) with crossings of P ``cross`` (C, 3).

    ``"length"`` (Eqs. 17-18): the joint path length inside the window, the sum
    of the chords between samples.  ``"three-segment"`` (Eq. 13): ``|L1| + |L2| +
    |L3|``, window start to the crossing, the crossing's offset from ``ref``,
    crossing to window end.
    """
    if kind == "three-segment":
        return (np.linalg.norm(cross - paths[:, 0], axis=1)
                + np.linalg.norm(cross - ref, axis=1)
                + np.linalg.norm(paths[:, -1] - cross, axis=1))
    return np.linalg.norm(np.diff(paths, axis=1), axis=2).sum(axis=1)


def preference_order(length: Array, mean_kci: Array, tolerance: float) -> list[int]:
    """The order (indices) in which feasible detours are offered, the paper's preference.

    Among the detours at most ``tolerance`` (relative) longer than the shortest,
    the higher mean KCI first; then the others, shortest first.
    """
    near = length <= length.min() * (1 + tolerance)
    return sorted(range(len(length)),
                  key=lambda i: (not near[i], -mean_kci[i] if near[i] else length[i]))


def _solve_window(evaluator: PathEvaluator, traj: JointTrajectory, conflict: Conflict,
                  rate: float, t0: float, t_star: float, t_c: float, ref: Array,
                  n: Array, first_pose: Array | None, polish: bool = False
                  ) -> DetourSolution | list[tuple[float, int, int]]:
    """Screen, then SQP over the L schedule in one window: the solution, or what was tried.

    With ``polish``, the last resort instead (for a window whose screen found no
    feasible grid point): SLSQP from the least infeasible grid point at the largest L.

    The window's path is ``base + S*(tau*) D`` with the peak deflection
    ``D = L w * gain`` (``gain`` = the stroke for the paper's scaling, ones for
    absolute scaling), so a deflection ``D`` is reachable at every ``L >=
    max_j |D_j| / (w_max |gain_j|)``.  The plane of Eq. (14) is linear in ``D``.
    A polar grid of deflections in that plane is evaluated in one batch; at
    each L of the schedule (ascending) the feasible grid points reachable at
    that L seed SLSQP, and the first L with a feasible detour ends the search.
    """
    s = evaluator.scenario
    o = s.options
    # the planning rate, at most MAX_WINDOW_SAMPLES samples (a window covering a long conflict)
    wt = np.linspace(t0, t0 + t_star,
                     min(max(int(np.ceil(t_star * rate)) + 1, 9), MAX_WINDOW_SAMPLES))
    base = traj.at(wt)
    base_c = traj.at(t_c)
    shape = avoidance_term((wt - t0) / t_star)[:, None]  # S*(tau*) at the window samples
    shape_c = float(avoidance_term((t_c - t0) / t_star))
    if shape_c < 0.05:  # the closest approach is at the window's edge: S* cannot move it
        return []
    wmax = o.weight_bound()
    gain = np.abs(traj.stroke) if o.scaling == "paper" else np.ones(3)
    sign = np.where(traj.stroke < 0, -1.0, 1.0) if o.scaling == "paper" else np.ones(3)
    schedule = sorted(o.amplitude_schedule())
    min_kci = o.min_kci
    evaluations = 0

    # what the window must achieve. S* vanishes at the window's edges and windows never
    # overlap, so the path at an edge sample is final: a window whose edge lies in a
    # violation can never clear it (a dead end, refused at once). Inside, every sample
    # needs SAFETY of margin, except where the current path has less without violating
    # (near the edges S* cannot add any): there it must keep what it has.
    # Only the balls within SAFETY of the current window path need less than SAFETY (the
    # others need exactly SAFETY), and a ball farther than SCREEN_REACH from a candidate
    # path enters its constraint as the cap SCREEN_REACH - SAFETY: the constraint is the
    # exact one wherever it is below the cap, whatever the number of far balls.
    base_poses = evaluator.poses(base, first_pose)
    base_near = evaluator.near(base_poses, SAFETY, NEAR_STRIDE)
    base_margins = evaluator.margins(base_poses, base_near)  # (samples, near balls)
    base_kci = evaluator.kci(base_poses) if min_kci is not None else np.ones(len(wt))
    edges = np.r_[base_margins[[0, -1]].ravel(), base_kci[[0, -1]] - (min_kci or 0.0)]
    if (edges < 0).any() or not np.isfinite(edges).all():
        return []
    need_margin = np.where(base_margins < 0, SAFETY, np.minimum(base_margins, SAFETY))
    need_kci = (min_kci + np.where(base_kci < min_kci, SAFETY,
                                   np.minimum(base_kci - min_kci, SAFETY))
                if min_kci is not None else None)

    def measure(deflections: Array, rows: Array | None = None, mean_kci: bool = False
                ) -> tuple[Array, Array, Array, Array]:
        """For deflections (C, 3): constraint values (C, M), length, mean KCI, min margin.

        ``rows`` selects window samples (default: all; the length is then that of the
        selected samples' polyline). The KCI constraint uses the closed-form KCI;
        ``mean_kci`` asks for the mean KCI by SVD (else it is NaN, unless the
        constraint computed it). In blocks of candidates, and the margins in blocks
        of at most ``BLOCK_ELEMENTS`` values, so the memory does not grow with the
        clutter.
        """
        step = max(1, BLOCK_ELEMENTS // len(wt))
        if len(deflections) <= step:
            return measure_block(deflections, rows, mean_kci)
        parts = [measure_block(deflections[i:i + step], rows, mean_kci)
                 for i in range(0, len(deflections), step)]
        return tuple(np.concatenate(p) for p in zip(*parts, strict=True))  # type: ignore

    def measure_block(deflections: Array, rows: Array | None, mean_kci: bool
                      ) -> tuple[Array, Array, Array, Array]:
        nonlocal evaluations
        evaluations += len(deflections)
        r = slice(None) if rows is None else rows
        paths = base[r] + shape[r] * deflections[:, None, :]  # (C, N, 3)
        c, m = paths.shape[:2]
        poses = evaluator.poses(paths, first_pose)
        near = evaluator.near(poses, SCREEN_REACH, NEAR_STRIDE)
        need = np.full((m, len(near)), SAFETY)
        at = np.searchsorted(base_near, near)
        hit = at < len(base_near)
        hit[hit] = base_near[at[hit]] == near[hit]
        need[:, hit] = need_margin[r][:, at[hit]]
        cap = SCREEN_REACH - SAFETY
        ball_c, low = np.full((c, m), cap), np.full(c, np.inf)
        chunk = max(1, BLOCK_ELEMENTS // (m * max(len(near), 1)))
        for i in range(0, c if len(near) else 0, chunk):
            mg = evaluator.margins(poses[i:i + chunk].reshape(-1, 3), near).reshape(-1, m,
                                                                                  len(near))
            ball_c[i:i + chunk] = np.minimum((mg - need).min(axis=2), cap)
            low[i:i + chunk] = mg.min(axis=(1, 2))
        blocks = [ball_c]
        kci = np.full((c, m), np.nan)
        if need_kci is not None or mean_kci:
            method = "svd" if mean_kci else "closed-form"
            kci = evaluator.kci(poses.reshape(-1, 3), method, paths.reshape(-1, 3)).reshape(c, m)
            if need_kci is not None:
                blocks.append(kci - need_kci[r])
        # a sample without FK (a jump across a singularity, a failed refinement) violates
        has_fk = np.isfinite(poses).all(-1)
        cons = np.concatenate([np.where(has_fk & np.isfinite(b), b, -10.0) for b in blocks],
                              axis=1)
        length = detour_objective(o.objective, paths, base_c + shape_c * deflections, ref)
        return cons, length, kci.mean(axis=1), low

    def needed(deflections: Array) -> Array:
        """Smallest L of the schedule that reaches each deflection (C,) (inf if none)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.abs(deflections) > 1e-15,
                             np.abs(deflections) / (wmax * gain), 0.0).max(axis=1)
        idx = np.searchsorted(schedule, ratio * (1 - 1e-12))
        return np.where(idx < len(schedule), np.asarray(schedule + [np.inf])[idx], np.inf)

    # the plane of Eq. (14): n . (base_c + shape_c D - ref) = 0, i.e. D = D0 + a e1 + b e2
    cands = plane_grid(n, ref, base_c, shape_c)
    d0 = cands[0]
    reach = needed(cands)
    # coarse to fine: every candidate at COARSE_SAMPLES window samples (a violation
    # there is one of the full window: ``worst`` is an upper bound), then, lazily and in
    # the order they are wanted, the candidates feasible there at every sample
    coarse = np.unique(np.linspace(0, len(wt) - 1, COARSE_SAMPLES).round().astype(np.intp))
    worst = measure(cands, coarse)[0].min(axis=1)
    exact = np.zeros(len(cands), dtype=bool)
    length = detour_objective(o.objective, base + shape * cands[:, None, :],
                              base_c + shape_c * cands, ref)

    def refine(idx: NDArray[np.intp]) -> None:
        """Make ``worst`` exact (every window sample) for the candidates ``idx``."""
        todo = idx[~exact[idx]]
        if len(todo):
            worst[todo] = measure(cands[todo])[0].min(axis=1)
            exact[todo] = True

    def sqp(start: int, amplitude: float, maxiter: int = 60) -> Array | None:
        """SLSQP from grid point ``start`` at ``amplitude``: the feasible optimum, or None.

        The objective's and the constraints' gradients are forward differences,
        the point and its three steps measured in one batch.
        """
        bound = wmax * amplitude * gain
        cache: dict[bytes, tuple[Array, Array, Array]] = {}

        def ev(d: Array) -> tuple[Array, Array, Array]:
            d = np.asarray(d, dtype=np.float64)
            key = d.tobytes()
            if key not in cache:
                h = FD_STEP * np.maximum(1.0, np.abs(d))
                c, ln, _, _ = measure(np.vstack([d, d + np.diag(h)]))
                cache[key] = (c, ln, h)
            return cache[key]

        def jac(d: Array) -> Array:
            _, ln, h = ev(d)
            return (ln[1:] - ln[0]) / h

        def cons_jac(d: Array) -> Array:
            c, _, h = ev(d)
            return ((c[1:] - c[0]) / h[:, None]).T

        res = minimize(lambda d: float(ev(d)[1][0]), np.clip(cands[start], -bound, bound),
                       jac=jac, method="SLSQP", bounds=list(zip(-bound, bound, strict=True)),
                       constraints=[{"type": "eq",
                                     "fun": lambda d: float(n @ (base_c + shape_c * d - ref)),
                                     "jac": lambda d: shape_c * n},
                                    {"type": "ineq", "fun": lambda d: ev(d)[0][0],
                                     "jac": cons_jac}],
                       options={"maxiter": maxiter, "ftol": SQP_FTOL})
        d = np.clip(res.x, -bound, bound)
        plane_ok = abs(n @ (base_c + shape_c * d - ref)) < 1e-6 * (1 + np.linalg.norm(ref))
        return d if plane_ok and np.all(ev(d)[0][0] >= -1e-9) else None

    def diverse(order: Array, k: int = 2) -> list[int]:
        """Up to ``k`` candidates from ``order``, at least 60 degrees apart in the plane."""
        chosen: list[int] = []
        for i in order:
            u = cands[i] - d0
            if all(np.dot(u, cands[j] - d0) <= 0.5 * np.linalg.norm(u)
                   * np.linalg.norm(cands[j] - d0) for j in chosen):
                chosen.append(int(i))
            if len(chosen) == k:
                break
        return chosen

    def feasible_starts(pool: NDArray[np.intp], k: int = 2) -> list[int]:
        """:func:`diverse` over the feasible candidates of ``pool`` (in its order),
        refining them in batches of ``FINE_BATCH`` until ``k`` are chosen."""
        chosen: list[int] = []
        for lo in range(0, len(pool), FINE_BATCH):
            batch = pool[lo:lo + FINE_BATCH]
            refine(batch)
            chosen = diverse(np.r_[chosen, batch[worst[batch] >= 0]].astype(np.intp), k)
            if len(chosen) == k:
                break
        return chosen

    tried: list[tuple[float, int, int]] = []
    best = None
    for amplitude in [] if polish else schedule:
        pool = np.flatnonzero((worst >= 0) & (reach <= amplitude))
        starts = feasible_starts(pool[np.argsort(length[pool], kind="stable")])
        if not starts:
            tried.append((amplitude, 0, 0))
            continue
        found = [cands[i] for i in starts]  # the grid points are feasible themselves
        found += [d for d in (sqp(i, amplitude) for i in starts) if d is not None]
        tried.append((amplitude, len(starts), len(found)))
        best = (amplitude, np.array(found))
        break
    if best is None and not polish:
        reachable = reach <= schedule[-1]
        return Tried(tried, float(worst[reachable].max()) if reachable.any() else -np.inf)
    if best is None:
        # no grid point is feasible: polish the least infeasible ones at the largest L
        top = schedule[-1]
        ok = np.flatnonzero(reach <= top)
        starts = diverse(ok[np.argsort(-worst[ok], kind="stable")], 1)
        found = [d for d in (sqp(i, top, POLISH_MAXITER) for i in starts) if d is not None]
        tried.append((top, len(starts), len(found)))
        if not found:
            return tried
        need = needed(np.array(found))
        best = (float(need.min()), np.array(found)[need <= need.min()])
    amplitude, found_arr = best
    _, f_len, f_kci, f_low = measure(found_arr, mean_kci=True)
    # the paper: among the detours at most kci_length_tolerance longer than the shortest,
    # prefer the higher mean KCI; then the others, shortest first
    order = preference_order(f_len, f_kci, o.kci_length_tolerance)
    # accept a detour only if it passes the verification's own certified check on its
    # window (exact FK, no safety margin): the planning samples prove nothing between them
    for pick in order:
        d = found_arr[pick]
        w = d * sign / (amplitude * np.where(gain > 0, gain, 1.0))
        detour = Detour(t0, t_star, amplitude, np.clip(w, -wmax, wmax), scaling=o.scaling)
        candidate = traj.with_detours([*traj.detours, detour])
        if dense_check(s, candidate, t0, t0 + t_star, first_pose, complete=False).ok:
            break
    else:
        tried.append((amplitude, 0, 0))  # feasible at the samples only: not accepted
        return tried
    return DetourSolution(detour, conflict, float(f_len[pick]), float(f_kci[pick]),
                          float(f_low[pick]), tuple(tried), evaluations)
