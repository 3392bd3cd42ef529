"""Verification of a trajectory: exact FK, certified between samples, whatever the planning rate.

Every plan passes :func:`verify` before it is returned.  The samples are not
the planner's: the check builds its own grid and refines it until every
interval between two samples is *certified*:

1. **Initial grid.** ``theta_dot`` is bounded on the whole motion by
   :meth:`~spmkit.trajectory.JointTrajectory.speed_bound` (rigorous: the
   normalised peaks of S and S*), so a grid of spacing ``JOINT_STEP / bound``
   moves the joints at most ``JOINT_STEP`` rad between samples.  The planning
   rate plays no part.
2. **Poses** come from the exact closed-form FK with assembly-mode tracking
   (:meth:`fk_path` on the grid; a refined sample takes the mode nearest its
   left neighbour).  A jump or a degenerate FK fails the check.
3. **Certificate of an interval** ``[a, b]`` with pose chord ``c`` (the
   scenario's distance metric between the two poses):

   * ``c <= POSE_STEP`` (0.02 rad);
   * every ball: its margin ``m = distance - radius - clearance`` is
     1-Lipschitz along the pose path (a distance to a point), so on an arc of
     length ``l`` it stays ``>= (m_a + m_b - l) / 2``.  With ``l <=
     ARC_FACTOR c`` the interval is certified for the ball when
     ``m_a + m_b >= ARC_FACTOR c``;
   * the KCI, with a Lipschitz estimate ``KCI_SLOPE_FACTOR`` times the largest
     KCI slope (per rad of pose) of the interval and its two neighbours:
     ``KCI_a + KCI_b - slope ARC_FACTOR c >= 2 min_kci``.

   An interval that is not certified is bisected (a new exact-FK sample at its
   midpoint) until it is, or until it is shorter than ``MIN_INTERVAL``; a sample
   that violates fails the check at once.  So no ball, however small, can lie
   between two samples: a ball of radius 0 on the chord's midpoint makes
   ``m_a + m_b ~ c < ARC_FACTOR c`` and forces a sample onto it.

The one assumption, written down: between two samples whose poses are at
most ``POSE_STEP`` apart, the pose path is at most ``ARC_FACTOR = 2`` times
longer than its chord.  A smooth path doubles back within 0.02 rad only at a
singularity, where the mode tracking and the KCI bound already fail it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from ..errors import AssemblyModeJumpError, SingularPoseError
from ..rotations import geodesic_distance, wrap_angle
from ..trajectory.joint import JointTrajectory
from .measures import PathStats, Verification
from .scenario import Scenario, center_distances, pose_distance

__all__ = [
    "ARC_FACTOR",
    "JOINT_STEP",
    "MAX_VERIFY_SAMPLES",
    "POSE_STEP",
    "DenseCheck",
    "dense_check",
    "measure_path",
    "sampled",
    "statistics",
    "verify",
]

Array = NDArray[np.float64]
JOINT_STEP = 0.005  # rad of joint motion between samples of the initial grid
POSE_STEP = 0.02  # rad: the largest pose chord of a certified interval
ARC_FACTOR = 2.0  # the pose arc of an interval is at most this times its chord
KCI_SLOPE_FACTOR = 2.0  # safety factor on the sampled KCI slope
MAX_ROUNDS = 60  # bisection rounds
MIN_INTERVAL = 1e-9  # s: an interval this short that is still not certified fails
MAX_VERIFY_SAMPLES = 2_000_000
MAX_LISTED = 3  # violated balls named in a reason (the deepest); the others are counted
#: Most margins (values) measured at once, by this check and by the detour screen.
BLOCK_ELEMENTS = 4_000_000


@dataclass
class DenseCheck:
    """The samples of a certified (or failed) check and what was found.

    ``times`` (N,), ``theta`` and ``poses`` (N, 3), ``kci`` (N,); ``margins``
    (N, len(near)) the margins (``distance - radius - clearance``, rad) of the
    balls ``near`` (indices into ``scenario.balls``): the others were certified
    on the first grid, and ``lowest`` / ``t_lowest`` (n_balls,) hold every
    ball's smallest sampled margin and its time.  ``ok`` is True only if every
    interval is certified; ``reason`` says why not.  ``certified_margin`` is
    the smallest lower bound of any ball's margin between samples (inf without
    balls).
    """

    ok: bool
    reason: str = ""
    times: Array = field(default_factory=lambda: np.empty(0))
    theta: Array = field(default_factory=lambda: np.empty((0, 3)))
    poses: Array = field(default_factory=lambda: np.empty((0, 3)))
    margins: Array = field(default_factory=lambda: np.empty((0, 0)))
    kci: Array = field(default_factory=lambda: np.empty(0))
    near: NDArray[np.int64] = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    lowest: Array = field(default_factory=lambda: np.empty(0))
    t_lowest: Array = field(default_factory=lambda: np.empty(0))
    certified_margin: float = np.inf
    rounds: int = 0

    def update_lowest(self) -> None:
        """Fold the margins of the near balls into ``lowest`` / ``t_lowest``."""
        if self.margins.shape[1]:
            k = np.argmin(self.margins, axis=0)
            low = self.margins[k, np.arange(len(k))]
            better = low < self.lowest[self.near]
            self.lowest[self.near[better]] = low[better]
            self.t_lowest[self.near[better]] = self.times[k[better]]


def _kci(scenario: Scenario, poses: Array) -> Array:
    return scenario.robot.kci(poses, scenario.working_mode)


def _margins(scenario: Scenario, poses: Array, balls: NDArray[np.int64] | None = None
             ) -> Array:
    """``distance - radius - clearance`` (N, k) of poses (N, 3) to the balls ``balls``
    (indices; default: all)."""
    o = scenario.options
    centers, radii = scenario.ball_centers, scenario.ball_radii
    if balls is not None:
        centers, radii = centers[balls], radii[balls]
    if not len(radii):
        return np.empty((len(poses), 0))
    return center_distances(poses, centers, o.distance) - radii - o.clearance


def _evaluated(scenario: Scenario, t: Array, theta: Array, poses: Array) -> DenseCheck:
    """All balls' margins at the samples (no culling)."""
    n = len(scenario.balls)
    check = DenseCheck(True, times=t, theta=theta, poses=poses, kci=_kci(scenario, poses),
                       margins=_margins(scenario, poses), near=np.arange(n),
                       lowest=np.full(n, np.inf), t_lowest=np.zeros(n))
    check.update_lowest()
    return check


def _culled(scenario: Scenario, t: Array, theta: Array, poses: Array,
            complete: bool = True) -> DenseCheck:
    """The first grid's check, keeping the margins of only the balls that need them.

    Every ball gets a lower bound of its distance to the samples and a sample
    near it (:meth:`~spmkit.planner.balls.BallIndex.nearest`, k-d trees; exact for
    every ball that could need a sample, the distance itself always exact).  A
    ball's lower bound between samples, ``(m_a + m_b - ARC_FACTOR c) / 2``, is at
    least ``lower - radius - clearance - ARC_FACTOR c_max / 2``; a ball whose
    bound is at least ``ARC_FACTOR POSE_STEP`` keeps that margin everywhere on
    the path, so every refined interval (chord <= POSE_STEP) is certified for
    it: it is dropped.  The others are measured at every sample, in blocks, so
    the memory does not grow with the clutter.  ``lowest`` is a sampled margin:
    the smallest one for every ball that is measured, and for a far ball that of
    the sample :meth:`nearest` found (its smallest near that sample).
    """
    o = scenario.options
    chord = pose_distance(poses[:-1], poses[1:], o.distance)
    half = 0.5 * ARC_FACTOR * (chord.max() if len(chord) else 0.0)
    index = scenario.ball_index
    if complete:
        k, dist, lower = index.nearest(poses, ARC_FACTOR * POSE_STEP + half + index.r_max
                                       + o.clearance + 1e-9)
        lowest = dist - scenario.ball_radii - o.clearance
        t_lowest = t[k]
        reach = lower - scenario.ball_radii - o.clearance - half
        maybe = np.flatnonzero(~(reach >= ARC_FACTOR * POSE_STEP))
        far = np.flatnonzero(reach >= ARC_FACTOR * POSE_STEP)
        far_bound = float(reach[far].min()) if len(far) else np.inf
    else:  # only the verdict: the balls that can need a sample (their margins are exact)
        n = len(index)
        maybe = index.near(poses, ARC_FACTOR * POSE_STEP + half + o.clearance)
        lowest, t_lowest = np.full(n, np.inf), np.zeros(n)
        far_bound = ARC_FACTOR * POSE_STEP if len(maybe) < n else np.inf
    near, columns = [], []
    step = max(1, BLOCK_ELEMENTS // len(t))
    for lo in range(0, len(maybe), step):
        idx = maybe[lo:lo + step]
        m = _margins(scenario, poses, idx)
        j = np.argmin(m, axis=0)
        lowest[idx], t_lowest[idx] = m[j, np.arange(len(idx))], t[j]
        bound = 0.5 * (m[:-1] + m[1:] - ARC_FACTOR * chord[:, None]).min(axis=0)
        keep = bound < ARC_FACTOR * POSE_STEP
        near.append(idx[keep])
        columns.append(m[:, keep])
        if (~keep).any():
            far_bound = min(far_bound, float(bound[~keep].min()))
    near_idx = np.concatenate(near) if near else np.empty(0, dtype=np.int64)
    margins = np.concatenate(columns, axis=1) if columns else np.empty((len(t), 0))
    return DenseCheck(True, times=t, theta=theta, poses=poses, kci=_kci(scenario, poses),
                      margins=margins, near=near_idx, lowest=lowest, t_lowest=t_lowest,
                      certified_margin=far_bound)


def sampled(scenario: Scenario, traj: JointTrajectory, times: Array) -> DenseCheck:
    """The samples of ``traj`` at ``times`` (exact FK tracked from the start), unrefined.

    Parameters
    ----------
    scenario : Scenario
    traj : JointTrajectory
    times : ndarray, shape (N,)
        Increasing times (s).

    Returns
    -------
    DenseCheck
        Poses, margins and KCI at those times.

    Raises
    ------
    AssemblyModeJumpError
        The path jumps between assembly modes.
    """
    theta = traj.at(times)
    poses = scenario.robot.fk_path(theta, scenario.initial_pose)
    return _evaluated(scenario, times, theta, poses)


def dense_check(scenario: Scenario, traj: JointTrajectory, t_lo: float | None = None,
                t_hi: float | None = None, first_pose: Array | None = None,
                complete: bool = True) -> DenseCheck:
    """Certify ``traj`` on ``[t_lo, t_hi]`` against the scenario's balls and KCI bound.

    Parameters
    ----------
    scenario : Scenario
    traj : JointTrajectory
    t_lo, t_hi : float, optional
        The interval (s); default: the whole motion.
    first_pose : ndarray, shape (3,), optional
        The pose at ``t_lo``, which selects the assembly mode (default: the
        scenario's start pose, in the box mode).
    complete : bool
        Also every ball's smallest sampled margin (``lowest``, for the
        statistics).  False: only the verdict, the same, with ``lowest`` inf for
        the balls that cannot need a sample (the planner's window checks).

    Returns
    -------
    DenseCheck
    """
    robot, o = scenario.robot, scenario.options
    lo = traj.t0 if t_lo is None else float(t_lo)
    hi = traj.end_time if t_hi is None else float(t_hi)
    ref = scenario.initial_pose if first_pose is None else first_pose
    bound = traj.speed_bound()
    n = (hi - lo) * bound / JOINT_STEP
    if not n <= MAX_VERIFY_SAMPLES:
        return DenseCheck(False, f"the joint path (speed bound {bound:.3g} rad/s over "
                                 f"{hi - lo:.3g} s) is too long to verify")
    t = np.linspace(lo, hi, max(int(np.ceil(n)), 8) + 1)
    theta = traj.at(t)
    try:
        poses = robot.fk_path(theta, ref)
    except (AssemblyModeJumpError, SingularPoseError) as exc:
        return DenseCheck(False, f"the assembly mode is not continuous: {exc}")
    min_kci = o.min_kci

    check = _culled(scenario, t, theta, poses, complete)
    far_bound = check.certified_margin
    try:
        for rounds in range(MAX_ROUNDS + 1):
            check.rounds = rounds
            t, poses, margins, kci = check.times, check.poses, check.margins, check.kci
            why = _violation(scenario, check)
            if why:
                check.ok, check.reason = False, why
                return check
            chord = pose_distance(poses[:-1], poses[1:], o.distance)
            need = ~(chord <= POSE_STEP)
            if margins.shape[1]:
                low = 0.5 * ((margins[:-1] + margins[1:]).min(axis=1) - ARC_FACTOR * chord)
                check.certified_margin = min(far_bound, float(low.min()))
                need |= low < 0
            if min_kci is not None:
                slope = np.abs(np.diff(kci)) / np.maximum(chord, 1e-300)
                local = np.maximum(slope, np.maximum(np.r_[slope[1:], 0.0], np.r_[0.0, slope[:-1]]))
                low_kci = 0.5 * (kci[:-1] + kci[1:] - KCI_SLOPE_FACTOR * local * ARC_FACTOR * chord)
                need |= low_kci < min_kci
            if not need.any():
                return check
            stuck = need & (np.diff(t) < MIN_INTERVAL)
            if stuck.any() or rounds == MAX_ROUNDS:
                k = int(np.flatnonzero(stuck if stuck.any() else need)[0])
                check.ok = False
                check.reason = (f"cannot certify the path near t = {t[k]:.6f} s (a margin or the "
                                f"KCI bound is touched there)")
                return check
            idx = np.flatnonzero(need)
            if len(t) + len(idx) > MAX_VERIFY_SAMPLES:
                check.ok, check.reason = False, "too many samples needed to certify the path"
                return check
            tm = 0.5 * (t[idx] + t[idx + 1])
            th = traj.at(tm)
            pm = robot.fk(th, near=poses[idx], on_invalid="nan")
            if not np.isfinite(pm).all():
                k = int(np.flatnonzero(~np.isfinite(pm).all(-1))[0])
                check.ok = False
                check.reason = f"the forward kinematics is degenerate at t = {tm[k]:.6f} s"
                return check
            at = idx + 1
            check.times = np.insert(t, at, tm)
            check.theta = np.insert(check.theta, at, th, axis=0)
            check.poses = np.insert(poses, at, pm, axis=0)
            check.margins = np.insert(margins, at, _margins(scenario, pm, check.near), axis=0)
            check.kci = np.insert(kci, at, _kci(scenario, pm))
    finally:  # every way out: the near balls' smallest margins
        check.update_lowest()
    return check  # pragma: no cover - the loop returns


def _violation(scenario: Scenario, check: DenseCheck) -> str:
    """What the samples violate (the worst ball, or the KCI bound), or ''."""
    o = scenario.options
    parts = []
    if check.margins.shape[1]:
        worst = check.margins.min(axis=0)
        bad = np.flatnonzero(worst < 0)
        bad = bad[np.argsort(worst[bad], kind="stable")]  # the deepest first
        for j in bad[:MAX_LISTED]:
            k = int(np.argmin(check.margins[:, j]))
            parts.append(f"{scenario.balls[check.near[j]].label} violated by {-worst[j]:.3g} "
                         f"rad at t = {check.times[k]:.4f} s")
        if len(bad) > MAX_LISTED:
            parts.append(f"{len(bad) - MAX_LISTED} more balls violated")
    if o.min_kci is not None and (check.kci < o.min_kci).any():
        k = int(np.argmin(check.kci))
        parts.append(f"KCI {check.kci[k]:.4g} < min_kci {o.min_kci} at t = "
                     f"{check.times[k]:.4f} s")
    return "; ".join(parts)


def statistics(scenario: Scenario, check: DenseCheck) -> PathStats:
    """Clearances, KCI and path lengths of a check's samples (time-weighted means).

    Parameters
    ----------
    scenario : Scenario
    check : DenseCheck
        Samples with their poses, margins and KCI.

    Returns
    -------
    PathStats
    """
    o = scenario.options
    t, theta, poses, kci = check.times, check.theta, check.poses, check.kci
    clear = {b.label: {"kind": b.kind, "min_clearance": c, "t_min": tm}
             for b, c, tm in zip(scenario.balls, (check.lowest + o.clearance).tolist(),
                                 check.t_lowest.tolist(), strict=True)}
    span = t[-1] - t[0]
    mean = (float(np.sum(0.5 * (kci[1:] + kci[:-1]) * np.diff(t)) / span) if span > 0
            else float(kci.mean()))
    return PathStats(
        samples=len(t), times=t, theta=theta, poses=poses, kci=kci, clearance=clear,
        min_kci=float(kci.min()), mean_kci=mean, t_min_kci=float(t[int(np.argmin(kci))]),
        min_distance_to_singularity=float(
            scenario.robot.distance_to_singularity(poses).min()),
        max_pose_step=float(pose_distance(poses[:-1], poses[1:], o.distance).max()
                            if len(t) > 1 else 0.0),
        joint_path_length=float(np.sum(np.linalg.norm(np.diff(theta, axis=0), axis=1))),
        euler_path_length=float(np.sum(np.linalg.norm(
            wrap_angle(np.diff(poses, axis=0)), axis=1))),
        geodesic_path_length=float(np.sum(geodesic_distance(poses[:-1], poses[1:]))))


def measure_path(scenario: Scenario, traj: JointTrajectory) -> PathStats:
    """Exact-FK statistics of a whole trajectory on the certified samples of :func:`verify`.

    Parameters
    ----------
    scenario : Scenario
    traj : JointTrajectory

    Returns
    -------
    PathStats
        ``verified`` and ``reason`` say whether the samples were certified;
        ``samples == 0`` means no pose path exists (``reason`` says why).
    """
    check = dense_check(scenario, traj)
    if not len(check.times):
        return PathStats(samples=0, verified=False, reason=check.reason)
    return replace(statistics(scenario, check), verified=check.ok, reason=check.reason)


def _c3_ok(traj: JointTrajectory, h: float = 1e-9) -> tuple[bool, float]:
    """One-sided limits of derivatives 0..3 agree at every window edge and via time."""
    edges = sorted({e for d in traj.detours for e in (d.start_time, d.end_time)}
                   | {float(t) for t in traj.via_times})
    worst = 0.0
    for e in edges:
        for k in range(4):
            jump = np.abs(traj.at(e + h, k) - traj.at(e - h, k))
            slope = np.maximum(np.abs(traj.at(e + h, k + 1)), np.abs(traj.at(e - h, k + 1)))
            floor = 1e-12 * max([np.abs(d.gain(traj.stroke)).max()
                                 * (2 * np.pi / d.duration) ** k for d in traj.detours] + [1.0])
            excess = float(np.max(jump - 2.2 * h * slope - floor))
            worst = max(worst, excess)
    return worst <= 0.0, worst


def verify(scenario: Scenario, traj: JointTrajectory
           ) -> tuple[bool, str, Verification, PathStats]:
    """Certify a trajectory with the exact FK.

    Parameters
    ----------
    scenario : Scenario
        The balls, the KCI bound and the start pose (the assembly mode).
    traj : JointTrajectory
        The trajectory to certify.

    Returns
    -------
    ok : bool
        Every check passed.
    reason : str
        What failed ('' if ok).
    verification : Verification
        Every check's outcome.
    stats : PathStats
        The clearances, KCI and lengths on the certified samples
        (``samples == 0`` if the pose path does not exist).
    """
    o = scenario.options
    check = dense_check(scenario, traj)
    method = (f"exact FK with mode tracking; samples refined until every interval is "
              f"certified (pose step <= {POSE_STEP} rad, margins and KCI bounded "
              f"between samples); independent of the planning rate")
    if not len(check.times):
        return (False, f"verification: {check.reason}",
                Verification(passed=False, method=method, samples=0,
                             refinement_rounds=check.rounds,
                             assembly_mode_continuous=False), PathStats(samples=0))
    stats = statistics(scenario, check)
    failures = [check.reason] if not check.ok else []
    margins = check.lowest
    kci_bound = None if o.min_kci is None else bool(stats.min_kci >= o.min_kci)
    c3, excess = _c3_ok(traj)
    if not c3:
        failures.append(f"derivative jump {excess:.3g} at a window edge")
    end_err = float(max(np.abs(traj.at(traj.t0) - scenario.start).max(),
                        np.abs(traj.at(traj.end_time) - scenario.goal).max()))
    if end_err > 1e-12:
        failures.append(f"endpoints off by {end_err:.3g} rad")
    via_err = None
    if len(scenario.via):
        via_err = float(np.abs(traj.at(traj.via_times) - scenario.via).max()) if len(
            traj.via) == len(scenario.via) else np.inf
        if not via_err <= 1e-9:
            failures.append(f"via points off by {via_err:.3g} rad")
    checks = Verification(
        passed=not failures, method=method, samples=len(check.times),
        refinement_rounds=check.rounds, assembly_mode_continuous=True, certified=check.ok,
        min_margin=float(margins.min()) if margins.size else None,
        certified_min_margin=(check.certified_margin if margins.size and check.ok
                              else None),
        kci_bound=kci_bound, c3_continuous=c3, c3_excess=excess, endpoint_error=end_err,
        via_error=via_err)
    reason = "; ".join(failures)
    return not failures, (f"verification: {reason}" if reason else ""), checks, stats
