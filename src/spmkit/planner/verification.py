"""Verification of a trajectory: exact FK, every constraint certified between samples.

Every plan passes :func:`verify` before it is returned.  The samples are not
the planner's: the check builds its own grid and refines it until every
interval between two samples is *certified* for every constraint of the
scenario (:mod:`spmkit.planner.constraints`):

1. **Initial grid.** ``theta_dot`` is bounded on the whole motion by
   :meth:`~spmkit.trajectory.JointTrajectory.speed_bound` (rigorous: the
   normalised peaks of S and S*), so a grid of spacing ``JOINT_STEP / bound``
   moves the joints at most ``JOINT_STEP`` rad between samples.  The planning
   rate plays no part.
2. **Poses** come from the exact FK with assembly-mode tracking (:meth:`fk_path`
   on the grid; a refined sample takes the mode nearest its left neighbour).  A
   jump or a degenerate FK fails the check.
3. **Certificate of an interval** ``[a, b]`` with pose chord ``c``: ``c <=
   POSE_STEP`` (0.02 rad), and for every constraint and column its margin
   stays ``>= (m_a + m_b) / 2 - slack >= 0`` (each constraint's bound:
   1-Lipschitz balls over a pose arc of at most ``ARC_FACTOR c``; the joints'
   certified speed for the ranges; the links' rotations for the interference;
   a sampled-slope estimate for the KCI).  An interval that is not certified is
   bisected (a new exact-FK sample at its midpoint) until it is, or until it is
   shorter than ``MIN_INTERVAL``; a sample that violates fails the check at once.
   So no ball, however small, can lie between two samples.

Besides the path: the motion limits against the exact maxima of the
derivatives (:meth:`~spmkit.trajectory.JointTrajectory.peaks`), C3 continuity (C2 on
a time-optimal base),
the joint values at the ends and via points, the poses reached there against
the poses given (the assembly mode the robot is in), and the assembly mode's
continuity (the sign of det J never changes along the samples, and every sample
is the Newton continuation of the one before it).

The one assumption, written down: between two samples whose poses are at
most ``POSE_STEP`` apart, the pose path (and any distal link's rotation) is at
most ``ARC_FACTOR = 2`` times longer than its chord.  A smooth path doubles back
within 0.02 rad only at a singularity, where the mode tracking and the KCI bound
already fail it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import AssemblyModeJumpError, SingularPoseError
from ..metrics import pose_distance
from ..robots.closure import newton_closure
from ..rotations import euler_to_quaternion, geodesic_distance, wrap_angle
from ..trajectory.joint import JointTrajectory
from .constraints import (
    ARC_FACTOR,
    BLOCK_ELEMENTS,
    POSE_STEP,
    PathConstraint,
    scenario_constraints,
)
from .measures import Check, PathStats, Verification
from .scenario import Scenario
from .sizes import POSE_TOL

__all__ = [
    "ARC_FACTOR",
    "BLOCK_ELEMENTS",
    "JOINT_STEP",
    "MAX_VERIFY_SAMPLES",
    "POSE_STEP",
    "CheckPart",
    "DenseCheck",
    "dense_check",
    "limit_rows",
    "measure_path",
    "sampled",
    "statistics",
    "verify",
]

Array = NDArray[np.float64]
Index = NDArray[np.intp]
JOINT_STEP = 0.005  # rad of joint motion between samples of the initial grid
MAX_ROUNDS = 60  # bisection rounds
MIN_INTERVAL = 1e-9  # s: an interval this short that is still not certified fails
MAX_VERIFY_SAMPLES = 2_000_000
MAX_LISTED = 3  # violated columns named in a reason (the deepest); the others are counted
LIMIT_TOL = 1e-9  # relative: a peak this much above its limit still respects it


@dataclass
class CheckPart:
    """One constraint's share of a check: its columns measured at every sample.

    ``cols`` (k,) the columns kept (for the balls: those near the path; the
    others were certified on the first grid with ``far_bound``); ``margins``
    (N, k) at the samples; ``lowest`` / ``t_lowest`` (size,) every column's
    smallest sampled margin and its time; ``certified`` the smallest lower bound
    of any column's margin between samples.
    """

    constraint: PathConstraint
    cols: Index
    margins: Array
    lowest: Array
    t_lowest: Array
    far_bound: float = np.inf
    certified: float = np.inf

    def update_lowest(self, times: Array) -> None:
        """Fold the measured columns' margins into ``lowest`` / ``t_lowest``."""
        if self.margins.shape[1] and len(times):
            k = np.argmin(self.margins, axis=0)
            low = self.margins[k, np.arange(len(k))]
            better = low < self.lowest[self.cols]
            self.lowest[self.cols[better]] = low[better]
            self.t_lowest[self.cols[better]] = times[k[better]]


@dataclass
class DenseCheck:
    """The samples of a certified (or failed) check and what was found.

    ``times`` (N,), ``theta`` and ``poses`` (N, 3), ``kci`` (N,) (SVD, for the
    statistics); ``parts``: one :class:`CheckPart` per constraint.  ``ok`` is
    True only if every interval is certified; ``reason`` says why not.
    """

    ok: bool
    reason: str = ""
    times: Array = field(default_factory=lambda: np.empty(0))
    theta: Array = field(default_factory=lambda: np.empty((0, 3)))
    poses: Array = field(default_factory=lambda: np.empty((0, 3)))
    kci: Array = field(default_factory=lambda: np.empty(0))
    parts: list[CheckPart] = field(default_factory=list)
    rounds: int = 0

    def part(self, key: str) -> CheckPart | None:
        """The part of the constraint ``key`` ("balls", "kci", ...), or None."""
        return next((p for p in self.parts if p.constraint.key == key), None)

    # the balls' part, as before the constraints were general
    @property
    def margins(self) -> Array:
        """The near balls' margins (N, k)."""
        p = self.part("balls")
        return p.margins if p is not None else np.empty((len(self.times), 0))

    @property
    def near(self) -> Index:
        """The balls measured at every sample (indices into ``scenario.balls``)."""
        p = self.part("balls")
        return p.cols if p is not None else np.empty(0, dtype=np.intp)

    @property
    def lowest(self) -> Array:
        """Every ball's smallest sampled margin (n_balls,)."""
        p = self.part("balls")
        return p.lowest if p is not None else np.empty(0)

    @property
    def t_lowest(self) -> Array:
        """When each ball's smallest margin was sampled (n_balls,)."""
        p = self.part("balls")
        return p.t_lowest if p is not None else np.empty(0)

    @property
    def certified_margin(self) -> float:
        """The smallest lower bound of any ball's margin between samples (inf without)."""
        p = self.part("balls")
        return p.certified if p is not None and p.constraint.size else np.inf

    def update_lowest(self) -> None:
        """Fold every part's measured margins into its ``lowest``."""
        for p in self.parts:
            p.update_lowest(self.times)


def _kci(scenario: Scenario, poses: Array) -> Array:
    return np.nan_to_num(scenario.robot.kci(poses, scenario.working_mode, on_invalid="nan"))


def _parts(scenario: Scenario, constraints: list[PathConstraint], t: Array, theta: Array,
           poses: Array, complete: bool) -> list[CheckPart]:
    """The first grid's parts: the balls culled (far ones certified at once), the others
    measured in full."""
    parts = []
    for c in constraints:
        cols, m, lowest, t_lowest, far = c.first_grid(t, theta, poses, complete)
        parts.append(CheckPart(c, cols, m, lowest, t_lowest, far, far))
    return parts


def sampled(scenario: Scenario, traj: JointTrajectory, times: Array) -> DenseCheck:
    """The samples of ``traj`` at ``times`` (exact FK tracked from the start), unrefined.

    Bounded memory whatever the number of balls: every ball's smallest margin
    comes from the k-d tree of :mod:`spmkit.planner.balls` (exact for the balls
    near the path), only the near ones are measured at every sample.

    Parameters
    ----------
    scenario : Scenario
    traj : JointTrajectory
    times : ndarray, shape (N,)
        Increasing times (s).

    Returns
    -------
    DenseCheck
        Poses, the constraints' margins and KCI at those times.

    Raises
    ------
    AssemblyModeJumpError
        The path jumps between assembly modes.
    """
    theta = traj.at(times)
    poses = scenario.robot.fk_path(theta, scenario.initial_pose)
    check = DenseCheck(True, times=times, theta=theta, poses=poses,
                       kci=_kci(scenario, poses),
                       parts=_parts(scenario, scenario_constraints(scenario), times, theta,
                                    poses, True))
    check.update_lowest()
    return check


def _uncertified(check: DenseCheck, traj: JointTrajectory, metric: str) -> Array:
    """The intervals (n - 1,) of the samples not yet certified: a pose step beyond
    :data:`POSE_STEP`, or a constraint's bound between the samples below 0 (each part's
    ``certified`` updated)."""
    t, poses, theta = check.times, check.poses, check.theta
    need = ~(pose_distance(poses[:-1], poses[1:], metric) <= POSE_STEP)
    for part in check.parts:
        if not part.margins.shape[1]:
            continue
        c = part.constraint
        low = (0.5 * (part.margins[:-1] + part.margins[1:])
               - c.slack(theta, poses, t, part.margins, part.cols, traj))
        part.certified = min(part.far_bound, float(low.min()))
        need |= (low < 0).any(axis=1)
    return need


def _refine(check: DenseCheck, scenario: Scenario, traj: JointTrajectory,
            idx: Array) -> str:
    """Insert the midpoints of the intervals ``idx`` (their poses by the FK near the
    sample before, their margins); what failed ('' if none)."""
    t, poses = check.times, check.poses
    tm = 0.5 * (t[idx] + t[idx + 1])
    th = traj.at(tm)
    pm = scenario.robot.fk(th, near=poses[idx], on_invalid="nan")
    if not np.isfinite(pm).all():
        k = int(np.flatnonzero(~np.isfinite(pm).all(-1))[0])
        return f"the forward kinematics is degenerate at t = {tm[k]:.6f} s"
    at = idx + 1
    check.times = np.insert(t, at, tm)
    check.theta = np.insert(check.theta, at, th, axis=0)
    check.poses = np.insert(poses, at, pm, axis=0)
    check.kci = np.insert(check.kci, at, _kci(scenario, pm))
    for part in check.parts:
        part.margins = np.insert(part.margins, at,
                                 part.constraint.path_margins(th, pm, part.cols), axis=0)
    return ""


def dense_check(scenario: Scenario, traj: JointTrajectory, t_lo: float | None = None,
                t_hi: float | None = None, first_pose: Array | None = None,
                complete: bool = True) -> DenseCheck:
    """Certify ``traj`` on ``[t_lo, t_hi]`` against every constraint of the scenario.

    Parameters
    ----------
    scenario : Scenario
    traj : JointTrajectory
    t_lo, t_hi : float, optional
        The interval (s); default: the whole motion.
    first_pose : ndarray, shape (3,), optional
        The pose at ``t_lo``, which selects the assembly mode (default: the
        scenario's start pose).
    complete : bool
        Also every ball's smallest sampled margin (``lowest``, for the
        statistics).  False: only the verdict (the planner's window checks).

    Returns
    -------
    DenseCheck
    """
    robot = scenario.robot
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
    constraints = scenario_constraints(scenario)
    check = DenseCheck(True, times=t, theta=theta, poses=poses, kci=_kci(scenario, poses),
                       parts=_parts(scenario, constraints, t, theta, poses, complete))
    metric = scenario.options.distance
    try:
        for rounds in range(MAX_ROUNDS + 1):
            check.rounds = rounds
            why = _violation(check)
            if why:
                check.ok, check.reason = False, why
                return check
            need = _uncertified(check, traj, metric)
            if not need.any():
                return check
            t = check.times
            stuck = need & (np.diff(t) < MIN_INTERVAL)
            if stuck.any() or rounds == MAX_ROUNDS:
                k = int(np.flatnonzero(stuck if stuck.any() else need)[0])
                check.ok = False
                check.reason = (f"cannot certify the path near t = {t[k]:.6f} s ("
                                + _closest(check, k) + " is within its bound there)")
                return check
            idx = np.flatnonzero(need)
            if len(t) + len(idx) > MAX_VERIFY_SAMPLES:
                check.ok, check.reason = False, "too many samples needed to certify the path"
                return check
            why = _refine(check, scenario, traj, idx)
            if why:
                check.ok, check.reason = False, why
                return check
    finally:  # every way out: the measured columns' smallest margins
        check.update_lowest()
    return check  # pragma: no cover - the loop returns


def _closest(check: DenseCheck, k: int) -> str:
    """Which constraint is nearest to its bound on interval ``k`` (for a message)."""
    best, what = np.inf, "a margin"
    for part in check.parts:
        if part.margins.shape[1]:
            m = np.minimum(part.margins[k], part.margins[k + 1])
            j = int(np.argmin(m))
            rel = m[j] / part.constraint.safety
            if rel < best:
                best, what = rel, part.constraint.label(int(part.cols[j]))
    if what == "a margin":
        return "the pose step"
    return what


def _violation(check: DenseCheck) -> str:
    """What the samples violate (the deepest columns of every constraint), or ''."""
    parts = []
    for part in check.parts:
        if not part.margins.shape[1]:
            continue
        worst = part.margins.min(axis=0)
        bad = np.flatnonzero(worst < 0)
        bad = bad[np.argsort(worst[bad], kind="stable")]  # the deepest first
        c = part.constraint
        unit = f" {c.unit}" if c.unit else ""
        for j in bad[:MAX_LISTED]:
            k = int(np.argmin(part.margins[:, j]))
            parts.append(f"{c.label(int(part.cols[j]))} violated by {-worst[j]:.3g}{unit} at "
                         f"t = {check.times[k]:.4f} s")
        if len(bad) > MAX_LISTED:
            parts.append(f"{len(bad) - MAX_LISTED} more {c.noun} violated")
    return "; ".join(parts)


def statistics(scenario: Scenario, check: DenseCheck) -> PathStats:
    """Clearances, KCI, the constraints' margins and path lengths of a check's samples.

    Parameters
    ----------
    scenario : Scenario
    check : DenseCheck
        Samples with their poses, margins and KCI.

    Returns
    -------
    PathStats
        Means are time-weighted; every ball's row is kept by its index (names
        may repeat).
    """
    o = scenario.options
    t, theta, poses, kci = check.times, check.theta, check.poses, check.kci
    balls = check.part("balls")
    clear = []
    if balls is not None:
        for k, (b, c, tm) in enumerate(zip(scenario.balls,
                                           (balls.lowest + o.clearance).tolist(),
                                           balls.t_lowest.tolist(), strict=True)):
            clear.append({"index": k, "field": scenario.ball_field(k), "name": b.label,
                          "kind": b.kind, "min_clearance": c, "t_min": tm})
    span = t[-1] - t[0]
    mean = (float(np.sum(0.5 * (kci[1:] + kci[:-1]) * np.diff(t)) / span) if span > 0
            else float(kci.mean()))
    summaries = {p.constraint.key: p.constraint.summary(p.lowest, p.t_lowest)
                 for p in check.parts}
    joint = check.part("joint_range")
    inter = check.part("interference")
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
        geodesic_path_length=float(np.sum(geodesic_distance(poses[:-1], poses[1:]))),
        min_joint_margin=(float(joint.lowest.min()) if joint is not None else None),
        min_interference_distance=(float(inter.lowest.min() + o.interference_clearance)
                                   if inter is not None else None),
        certified_min_interference_distance=(
            float(min(inter.certified, inter.lowest.min()) + o.interference_clearance)
            if inter is not None and np.isfinite(inter.certified) else None),
        constraints=summaries, final_pose=poses[-1].tolist())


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
    """One-sided limits of derivatives 0..``traj.continuity`` (3; 2 on a time-optimal base,
    whose jerk steps between its phases) agree at every window edge and via time."""
    edges = np.array(sorted({e for d in traj.detours for e in (d.start_time, d.end_time)}
                            | {float(t) for t in traj.via_times}))
    worst = 0.0
    if not len(edges):
        return True, worst
    top = traj.continuity
    # both sides of every edge at once: orders 0..top and the slope of each
    der = traj.derivatives(np.concatenate([edges + h, edges - h]), top + 1)
    right, left = der[:, :len(edges)], der[:, len(edges):]
    for k in range(top + 1):
        jump = np.abs(right[k] - left[k])
        slope = np.maximum(np.abs(right[k + 1]), np.abs(left[k + 1]))
        floor = 1e-12 * max([np.abs(d.gain(traj.stroke)).max()
                             * (2 * np.pi / d.duration) ** k for d in traj.detours] + [1.0])
        worst = max(worst, float(np.max(jump - 2.2 * h * slope - floor)))
    return worst <= 0.0, worst


def limit_rows(scenario: Scenario, traj: JointTrajectory) -> dict[str, dict[str, Any]]:
    """The motion limits against the exact maxima of the trajectory's derivatives.

    Returns
    -------
    dict
        Per limit name (``max_velocity``, ...): ``limit`` and ``peak`` (3,) per
        joint, ``peak_bound`` (the certified bound), ``ratio`` (peak / limit, the
        largest) and ``ok``.  Empty without limits.
    """
    if scenario.limits is None:
        return {}
    peaks, bounds = traj.peaks(), traj.peak_bounds()
    rows = {}
    for name, k, lim in scenario.limits.items():
        ratio = peaks[k - 1] / lim
        rows[name] = {"limit": lim.tolist(), "peak": peaks[k - 1].tolist(),
                      "peak_bound": bounds[k - 1].tolist(), "ratio": float(ratio.max()),
                      "joint": int(np.argmax(ratio)) + 1,
                      "ok": bool((ratio <= 1 + LIMIT_TOL).all())}
    if scenario.limits.max_torque is not None:
        from .torques import torque_profile

        prof = torque_profile(scenario, traj)
        lim = scenario.limits.max_torque
        ratio = prof.bound / lim
        j = int(np.argmax(ratio))  # the joint nearest its limit, and when it peaks
        k = int(np.argmax(np.abs(prof.torque[:, j])))
        rows["max_torque"] = {"limit": lim.tolist(), "peak": prof.peak.tolist(),
                              "peak_bound": prof.bound.tolist(),
                              "ratio": float((prof.peak / lim).max()),
                              "bound_ratio": float(ratio.max()), "joint": j + 1,
                              "time": float(prof.times[k]),
                              "ok": bool((ratio <= 1 + LIMIT_TOL).all())}
    return rows


def _continuity(scenario: Scenario, check: DenseCheck) -> tuple[bool, str]:
    """The assembly mode is one along the samples: det J keeps its sign, and each sample
    is the Newton continuation of the one before it."""
    robot = scenario.robot
    theta, poses = check.theta, check.poses
    if len(theta) < 2:
        return True, ""
    j, _ = robot.jacobians(poses, scenario.working_mode, on_invalid="nan")
    det = np.linalg.det(j)
    sign = np.sign(det)
    if not (np.isfinite(det).all() and (sign == sign[0]).all() and sign[0] != 0):
        k = int(np.flatnonzero(~np.isfinite(det) | (sign != sign[0]))[0])
        return False, f"det J changes sign near t = {check.times[k]:.6f} s"
    w = robot.legs.intermediate_axes(theta[1:])
    legs = robot.legs
    sol = newton_closure(w, euler_to_quaternion(poses[:-1]), legs.platform_axes, legs.closure,
                         legs.base_axes, 12, 1e-13)
    from ..rotations import matrix_to_euler

    gap = geodesic_distance(matrix_to_euler(sol["rot"]), poses[1:])
    bad = ~(sol["ok"] & (gap <= 1e-7))  # (a regular solution: no folded leg)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        return False, (f"the pose at t = {check.times[k + 1]:.6f} s is not the continuation "
                       "of the one before it")
    return True, ""


def verify(scenario: Scenario, traj: JointTrajectory
           ) -> tuple[bool, str, Verification, PathStats]:
    """Certify a trajectory with the exact FK against every constraint of the scenario.

    Parameters
    ----------
    scenario : Scenario
        The constraints, the limits, the start pose (the assembly mode) and the
        given goal and via poses.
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
        The clearances, KCI, margins and lengths on the certified samples
        (``samples == 0`` if the pose path does not exist).
    """
    check = dense_check(scenario, traj)
    method = (f"exact FK with mode tracking; samples refined until every interval is "
              f"certified for every constraint (pose step <= {POSE_STEP} rad, each "
              f"constraint's margin bounded between samples); independent of the planning "
              f"rate")
    limits = limit_rows(scenario, traj)
    if not len(check.times):
        outcomes = [Check("pose path", False, None, check.reason), *_limit_checks(limits)]
        return (False, "verification: " + "; ".join(c.message for c in outcomes
                                                     if not c.passed),
                Verification(passed=False, method=method, samples=0,
                             refinement_rounds=check.rounds,
                             assembly_mode_continuous=False, limits=limits,
                             checks=tuple(outcomes)),
                PathStats(samples=0))
    stats = statistics(scenario, check)
    outcomes = [c for run in CHECKS for c in run(scenario, traj, check)]
    outcomes += _limit_checks(limits)
    value = {c.name: c.value for c in outcomes}
    o, margins = scenario.options, check.lowest
    rows = {p.constraint.key: {"title": p.constraint.title, "unit": p.constraint.unit,
                               "min_margin": (float(p.lowest.min()) if p.constraint.size
                                              else None),
                               "certified_min_margin": (float(p.certified)
                                                        if check.ok and p.constraint.size
                                                        else None)}
            for p in check.parts}
    failures = [c.message for c in outcomes if not c.passed]
    checks = Verification(
        passed=not failures, method=method, samples=len(check.times),
        refinement_rounds=check.rounds,
        assembly_mode_continuous=bool(next(c.passed for c in outcomes
                                           if c.name == "assembly mode")),
        certified=check.ok,
        min_margin=float(margins.min()) if margins.size else None,
        certified_min_margin=(check.certified_margin if margins.size and check.ok
                              else None),
        kci_bound=None if o.min_kci is None else bool(stats.min_kci >= o.min_kci),
        c3_continuous=bool(next(c.passed for c in outcomes if c.name == _smooth(traj))),
        c3_excess=value[_smooth(traj)], endpoint_error=value["endpoints"],
        via_error=value.get("via points"), goal_pose_error=value.get("goal pose"),
        via_pose_error=value.get("via poses"), constraints=rows, limits=limits,
        checks=tuple(outcomes))
    reason = "; ".join(failures)
    return not failures, (f"verification: {reason}" if reason else ""), checks, stats


def _certified(scenario: Scenario, traj: JointTrajectory, check: DenseCheck) -> list[Check]:
    """Every interval between samples certified for every constraint."""
    return [Check("certified", check.ok, check.certified_margin if check.lowest.size else None,
                  "" if check.ok else check.reason)]


def _assembly_mode(scenario: Scenario, traj: JointTrajectory,
                   check: DenseCheck) -> list[Check]:
    """The exact FK follows one assembly mode along the whole path."""
    continuous, why = _continuity(scenario, check)
    return [Check("assembly mode", continuous, None,
                  "" if continuous else f"the assembly mode is not continuous: {why}")]


def _smooth(traj: JointTrajectory) -> str:
    """The name of the continuity check: "C3 continuity" (4-5-6-7), "C2 continuity"."""
    return f"C{traj.continuity} continuity"


def _c3(scenario: Scenario, traj: JointTrajectory, check: DenseCheck) -> list[Check]:
    """Derivatives 0..3 (0..2 on a time-optimal base) continuous at every window edge and
    via time."""
    c3, excess = _c3_ok(traj)
    return [Check(_smooth(traj), c3, excess,
                  "" if c3 else f"derivative jump {excess:.3g} at a window edge")]


def _endpoints(scenario: Scenario, traj: JointTrajectory, check: DenseCheck) -> list[Check]:
    """The motion starts at the start and ends at the goal (joints, 1e-12 rad), through
    the via points (1e-9 rad)."""
    end_err = float(max(np.abs(traj.at(traj.t0) - scenario.start).max(),
                        np.abs(traj.at(traj.end_time) - scenario.goal).max()))
    out = [Check("endpoints", end_err <= 1e-12, end_err,
                 "" if end_err <= 1e-12 else f"endpoints off by {end_err:.3g} rad")]
    if len(scenario.via):
        via_err = float(np.abs(traj.at(traj.via_times) - scenario.via).max()) if len(
            traj.via) == len(scenario.via) else np.inf
        ok = bool(via_err <= 1e-9)
        out.append(Check("via points", ok, via_err,
                         "" if ok else f"via points off by {via_err:.3g} rad"))
    return out


def _given_poses(scenario: Scenario, traj: JointTrajectory, check: DenseCheck) -> list[Check]:
    """The poses reached (the tracked assembly mode) are the goal and via poses given,
    within :data:`POSE_TOL`."""
    out = []
    if scenario.goal_pose is not None:
        err = float(geodesic_distance(check.poses[-1], scenario.goal_pose))
        ok = bool(err <= POSE_TOL)
        out.append(Check("goal pose", ok, err, "" if ok else
                         f"the motion ends {err:.3g} rad from motion.goal_pose "
                         "(another assembly mode)"))
    if scenario.via_poses is not None and len(traj.via) == len(scenario.via):
        at = _pose_at(scenario, check, traj, traj.via_times)
        gaps = geodesic_distance(at, scenario.via_poses)
        err, ok = float(gaps.max()), bool(gaps.max() <= POSE_TOL)
        out.append(Check("via poses", ok, err, "" if ok else
                         f"the motion passes {err:.3g} rad from motion.via_poses"
                         f"[{int(np.argmax(gaps))}] (another assembly mode)"))
    return out


def _limit_checks(limits: dict[str, dict[str, Any]]) -> list[Check]:
    """Each motion limit kept (the exact peaks; a torque's bound between samples)."""
    out = []
    for name, row in limits.items():
        what = ("its torque bound between samples reaches" if name == "max_torque"
                else "the motion reaches")
        ratio = row["bound_ratio"] if name == "max_torque" else row["ratio"]
        out.append(Check(f"limits.{name}", bool(row["ok"]), float(ratio), "" if row["ok"] else
                         f"limits.{name}: {what} {ratio:.6g} x the limit on joint "
                         f"{row['joint']}" + (f" (near t = {row['time']:.4g} s)"
                                              if "time" in row else "")))
    return out


#: The checks of :func:`verify` on a pose path that exists, in order (then the limits').
CHECKS = (_certified, _assembly_mode, _c3, _endpoints, _given_poses)


def _pose_at(scenario: Scenario, check: DenseCheck, traj: JointTrajectory,
             times: Array) -> Array:
    """The tracked poses (K, 3) at ``times``: the FK solution nearest the pose of the
    certified sample just before each (the samples are 0.02 rad apart at most)."""
    k = np.clip(np.searchsorted(check.times, times, side="right") - 1, 0,
                len(check.times) - 1)
    return scenario.robot.fk(traj.at(times), near=check.poses[k], on_invalid="nan")
