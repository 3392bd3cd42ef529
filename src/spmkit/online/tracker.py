"""The online generator: the next joint set-point toward a moving target, every period.

Each :meth:`Tracker.step` (one control period ``dt``)

1. turns the target pose into a **goal**: its IK in the working mode, if the
   pose is safe (outside every ball by ``GOAL_MARGIN``, KCI, joint ranges,
   interference, and in the tracked assembly mode); else the nearest safe pose
   (pushed out of the balls radially, then, if still unsafe, the farthest safe
   pose on the way from the commanded pose to the target) is held;
2. asks ruckig for the time-optimal jerk-limited step toward the goal (and the
   target's joint velocity) from the current state;
3. **certifies** that candidate: the step itself and the time-optimal stop from
   it (ruckig's velocity interface, phase-synchronised: the joints decelerate
   together) are sampled every ``JOINT_STEP`` of joint travel, their FK tracked in
   the assembly mode, and every constraint's margin is bounded between the
   samples as the offline verification does
   (:mod:`spmkit.planner.constraints`);
4. takes the candidate if the bound is >= 0, else follows the stop certified at
   the previous period (status ``"braking"``).

So at every period a certified stop exists from the commanded state: the tracker
never enters a keep-out, whatever the target does.  The set-points are samples
of jerk-limited trajectories that start from the current state, so position,
velocity and acceleration are continuous and ``|Delta a| <= max_jerk dt``.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._numba import HAVE_NUMBA
from .._validation import as_vectors, check_number
from ..constraints import rules
from ..constraints.path import ARC_FACTOR, KCI_SLOPE_FACTOR, POSE_STEP, SAFETY
from ..errors import InvalidInputError, SpmkitError
from ..metrics import principal_euler
from ..robots.base import WHOLE_TURN
from ..rotations import wrap_angle
from ..trajectory.time_optimal import phase_derivatives, ruckig_phases
from . import _kernels as kern
from .constraints import TrackedConstraints

__all__ = ["GOAL_MARGIN", "JOINT_STEP", "KCI_FLOOR", "MAX_SAMPLES", "REST_MARGIN", "STATUSES",
           "SetPoint", "StepTiming", "Tracker", "TrackerError"]

Array = NDArray[np.float64]

#: the statuses of a set-point
STATUSES = ("tracking", "holding", "braking", "unreachable")
#: rad: largest joint travel between two samples of a certified stop
JOINT_STEP = 0.006
#: samples of one certified stop at most (a longer stop is sampled more coarsely; its
#: bound is then weaker, never wrong)
MAX_SAMPLES = 64
#: samples of one certified stop at most after refinement near a boundary (where a bound
#: between samples needs chords below the margin)
MAX_REFINED_SAMPLES = 256
#: samples of one period's step at most (a low rate: the step is long)
MAX_STEP_SAMPLES = 2048
#: margin (each constraint's unit; x the body's size for interference) kept where a
#: certified stop comes to rest: on a boundary itself no motion could be certified again
REST_MARGIN = 0.25 * SAFETY
#: extra margin (each constraint's unit; x the body's size for interference) a goal keeps
GOAL_MARGIN = 2.0 * SAFETY
#: samples of the search for the farthest safe pose toward an unsafe target
SEGMENT_SAMPLES = 32
#: rounds of BOUNDARY_SAMPLES samples (one batch each) between its last safe and first
#: unsafe sample: the boundary to 1/32/64 of the segment (each batch one call: a call
#: costs more than the poses in it)
BOUNDARY_ROUNDS = 1
BOUNDARY_SAMPLES = 63
#: why a target is not the goal, by :func:`~spmkit.online._kernels.goal_of`'s code
_GOAL_REASONS = {1: "has no IK in the working mode",
                 2: "is in another assembly mode than the tracked one",
                 3: "is inside the keep-out of {}", 4: "is below the KCI bound",
                 5: "is outside the joint ranges", 6: "makes the legs interfere"}
#: rad: how far ahead along a blocking ball's boundary the tracker slides (at most)
SLIDE_STEP = 0.1
#: rad: how far outside the blocking ball's keep-out the slide aims
SLIDE_HEIGHT = 4.0 * GOAL_MARGIN
#: the slides tried in turn, as fractions of the full one
SLIDE_SCALES = (1.0, 0.3, 0.1)
#: velocities below this (rad/s) count as at rest
REST = 1e-9
#: stop samples from which they are evaluated from ruckig's phases at once
PHASE_SAMPLES = 24
#: the KCI kept without ``min_kci``: near a singularity the forward kinematics cannot
#: tell the tracked assembly mode from its neighbours (the Agile Eye's folded lock-ups
#: close for any joints), so the tracker certifies a distance from every singularity
KCI_FLOOR = 1e-3


class TrackerError(SpmkitError, ValueError):
    """The tracker cannot start from a state: it violates a constraint or a limit."""


@dataclass(frozen=True)
class SetPoint:
    """One period's command (joint space, rad, rad/s, rad/s^2; each shape (3,)).

    Attributes
    ----------
    position, velocity, acceleration : ndarray, shape (3,)
        The joint set-point.
    pose : ndarray, shape (3,)
        Its FK in the tracked assembly mode (ZYX Euler, rad).
    status : {"tracking", "holding", "braking", "unreachable"}
        ``tracking``: moving to (or at) the target; ``holding``: the target is
        unsafe, the nearest safe pose is approached or held; ``braking``: no
        certified step toward the goal, the certified stop is followed;
        ``unreachable``: the target has no IK in the working mode or lies in
        another assembly mode (the nearest reachable pose is approached).
    reason : str
        Why (empty while tracking).
    goal : ndarray, shape (3,)
        The joint goal approached.
    kci : float
        KCI of the set-point.
    clearance : float
        Smallest ``distance - radius`` (rad) of the set-point to a ball (inf
        without balls).
    time : float
        s since :meth:`Tracker.reset`.
    margins : dict
        The smallest margin of each of the tracker's :attr:`~Tracker.constraints` at the
        set-point, by name (empty without them).
    """

    position: Array
    velocity: Array
    acceleration: Array
    pose: Array
    status: str
    reason: str
    goal: Array
    kci: float
    clearance: float
    time: float
    margins: dict[str, float] = field(default_factory=dict)


@dataclass
class _Stop:
    """A certified stop: a ruckig trajectory and the time reached on it."""

    traj: Any
    t: float = 0.0


class Tracker:
    """Online jerk-limited tracking of a moving orientation, keeping every constraint.

    Parameters
    ----------
    robot : SphericalManipulator
    limits : Limits
        ``max_velocity`` and ``max_acceleration`` are required, ``max_jerk``
        optional (none: acceleration jumps allowed); ``max_torque`` is not
        enforced online and is refused.
    working_mode : int
        IK branch 0..7.
    balls : sequence of Ball
        Obstacles and singular points (kept ``clearance`` away).
    min_kci : float or None
        The set-points keep KCI >= min_kci; None: KCI >= ``KCI_FLOOR`` (the tracker
        never commands a configuration at, or certifies a stop through, a
        singularity: there the forward kinematics loses the assembly mode).
    clearance : float
        rad, extra distance to every ball.
    distance : {"euler", "geodesic"}
        The balls' metric (:mod:`spmkit.metrics`).
    joint_range : JointRange or None
        Default: the robot's (:attr:`~spmkit.robots.base.SphericalManipulator.joint_range`).
    body : LegBody or None
        The legs' link tubes: their interference is kept >= ``interference_clearance``.
        Default: the robot's.
    interference_clearance : float
        In the body's unit.
    rate_hz : float
        Control rate (Hz), 1 .. 100000.
    compiled : bool or None
        Use the numba kernels (None: if numba is installed); False runs the same
        loops interpreted (correct, far slower).
    constraints : sequence of spmkit.constraints.Constraint
        Constraints on the configurations (a scenario's ``[workspace]``, a coaxial
        robot's disk separation, your own): every step and stop certified to keep
        them, a target outside one approached and held at its boundary.
    """

    def __init__(self, robot: Any, limits: Any, *, working_mode: int = 0,
                 balls: Any = (), min_kci: float | None = None, clearance: float = 0.0,
                 distance: str = "euler", joint_range: Any = None, body: Any = None,
                 interference_clearance: float = 0.0, rate_hz: float = 1000.0,
                 compiled: bool | None = None, constraints: Any = ()) -> None:
        try:
            import ruckig
        except ImportError:
            raise SpmkitError("the tracker needs ruckig: pip install 'spmkit[online]'") from None
        _check_tracker_inputs(robot, limits, working_mode, balls, distance, joint_range, body,
                              compiled)
        self.robot, self.limits = robot, limits
        self.working_mode = int(working_mode)
        self.balls = tuple(balls)
        self.min_kci = (None if min_kci is None
                        else check_number(min_kci, "min_kci", low=0.0, high=1.0))
        self.clearance = check_number(clearance, "clearance", nonneg=True)
        self.distance = distance
        # (the robot's own, where it carries them: spmkit.robots.load of a robot file)
        self.joint_range = joint_range if joint_range is not None else robot.joint_range
        self.body = body if body is not None else robot.body
        self.interference_clearance = check_number(interference_clearance,
                                                   "interference_clearance", nonneg=True)
        self.rate_hz = check_number(rate_hz, "rate_hz", low=1.0, high=1e5)
        self.dt = 1.0 / self.rate_hz
        if compiled and not HAVE_NUMBA:
            raise SpmkitError("compiled=True needs numba (a dependency of spmkit), which "
                              "could not be imported")
        self.compiled = HAVE_NUMBA if compiled is None else compiled
        self._k = _Kernels(self.compiled)
        self._kernel_arrays()
        #: the KCI every set-point and certified stop keeps
        self.kci_bound = KCI_FLOOR if self.min_kci is None else self.min_kci
        self._min_kci = self.kci_bound
        #: the constraints on the configurations beyond the compiled ones (with the robot's
        #: disk separation where it carries one and no constraint of that name is given)
        self.constraints = TrackedConstraints(_with_separation(constraints, robot), robot)
        # a coaxial robot about z: how the joints turn with the yaw (whole turns), else None
        self._turns = robot.legs.yaw_turns
        self._yaw = 0.0  # the commanded pose's yaw, with its whole turns
        self._ik_signs = _ik_branch(robot, self.working_mode, self._legs, self._p,
                                    self._closure, self._k)
        # compile (or load) the kernels before the loop
        self._k.principal(np.zeros((1, 3)))
        self._k.chords(np.zeros((2, 3)), np.tile(np.eye(3), (2, 1, 1)), True)  # (_follow's)
        phase_derivatives(np.tile(np.arange(8.0), (3, 1)), np.zeros((3, 8, 3)),
                          np.zeros((3, 7)), np.zeros(2), 1)  # (_sample_stop's)
        self._ruckig = ruckig
        self._generators(ruckig)
        self._state: tuple[Array, Array, Array] | None = None
        #: the compute times of :meth:`step` since the last :meth:`reset`
        self.timing = StepTiming(self.dt)
        # the side a ball is gone round on, once chosen (its coordinates' tangent), by ball
        self._sides: dict[int, Array] = {}

    def _kernel_arrays(self) -> None:
        """The arrays the compiled kernels read: limits, balls, the leg contract, ranges.
        (Writable C-contiguous copies: numba compiles a read-only or strided array as
        another type, so every robot shares one compiled kernel.)"""
        limits = self.limits
        self._vmax = np.array(limits.max_velocity, dtype=np.float64)
        self._amax = np.array(limits.max_acceleration, dtype=np.float64)
        self._jmax = (np.full(3, np.inf) if limits.max_jerk is None
                      else np.array(limits.max_jerk, dtype=np.float64))
        self._geodesic = self.distance == "geodesic"
        if self.balls:
            self._centers = np.array([b.center for b in self.balls], dtype=np.float64)
            self._radii = np.array([b.radius for b in self.balls], dtype=np.float64)
        else:
            self._centers, self._radii = np.zeros((0, 3)), np.zeros(0)
        self._center_rots = kern.euler_matrices(self._centers)
        legs = self.robot.legs  # the robot's leg contract (one copy of the mechanism)
        self._legs = tuple(np.array(x, order="C") for x in legs.joint_terms)
        self._p = np.array(legs.platform_axes, dtype=np.float64, order="C")
        self._closure = np.array(legs.closure, dtype=np.float64)
        self._u = np.array(legs.base_axes, dtype=np.float64, order="C")
        self._zero3 = np.zeros(3)
        if self.joint_range is None:
            self._lower, self._upper = np.full(3, -np.inf), np.full(3, np.inf)
        else:
            self._lower = np.array(self.joint_range.lower, dtype=np.float64)
            self._upper = np.array(self.joint_range.upper, dtype=np.float64)

    def _generators(self, ruckig: Any) -> None:
        """Ruckig's generators: the period's (position control, the joints in step) and
        the stop's (velocity control to rest)."""
        self._otg = ruckig.Ruckig(3, self.dt)
        self._inp, self._out = ruckig.InputParameter(3), ruckig.OutputParameter(3)
        self._stop_otg = ruckig.Ruckig(3)
        self._stop_inp = ruckig.InputParameter(3)
        self._stop_inp.control_interface = ruckig.ControlInterface.Velocity
        self._stop_inp.synchronization = ruckig.Synchronization.Phase
        for inp in (self._inp, self._stop_inp):
            inp.max_velocity = self._vmax.tolist()
            inp.max_acceleration = self._amax.tolist()
            inp.max_jerk = self._jmax.tolist()
            inp.target_acceleration = [0.0, 0.0, 0.0]
        self._stop_inp.target_velocity = [0.0, 0.0, 0.0]
        # the joints move in step: a rest-to-rest move is a straight line in joint space
        # (its pose path starts along the chord), as the planner's motions are
        self._inp.synchronization = ruckig.Synchronization.Phase

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_scenario(cls, scenario: Any, rate_hz: float = 1000.0, *,
                      compiled: bool | None = None, constraints: Any = ()) -> Tracker:
        """The tracker of a scenario's robot, working mode, ``[limits]``, balls, ``min_kci``,
        clearances, joint ranges and body; reset at the scenario's start (at rest, in
        the assembly mode of its start pose).

        Parameters
        ----------
        scenario : Scenario
            Its ``[limits]`` (velocity and acceleration at least) are required.
        rate_hz : float
        compiled : bool or None
            See :class:`Tracker`.
        constraints : sequence of spmkit.constraints.Constraint
            Besides the scenario's own (``scenario.constraints``).
        """
        from ..errors import ScenarioError
        from ..planner.scenario import Scenario

        if not isinstance(scenario, Scenario):
            raise InvalidInputError(f"scenario must be a Scenario, got "
                                    f"{type(scenario).__name__}")
        scenario.validate()
        lim = scenario.limits
        if lim is None or lim.max_velocity is None or lim.max_acceleration is None:
            raise ScenarioError(f"{scenario.source}: the tracker needs [limits] max_velocity "
                                "and max_acceleration")
        if lim.max_torque is not None:
            raise ScenarioError(f"{scenario.source}: [limits] max_torque is not enforced by "
                                "the tracker; remove it to track")
        o = scenario.options
        tracker = cls(scenario.robot, lim, working_mode=scenario.working_mode,
                      balls=scenario.balls, min_kci=o.min_kci, clearance=o.clearance,
                      distance=o.distance, joint_range=scenario.joint_range,
                      body=scenario.body, interference_clearance=o.interference_clearance,
                      rate_hz=rate_hz, compiled=compiled,
                      constraints=(*scenario.constraints, *constraints))
        tracker.reset(scenario.start, pose=scenario.initial_pose)
        return tracker

    # ----------------------------------------------------------------- state
    def reset(self, joints: ArrayLike, velocity: ArrayLike | None = None,
              acceleration: ArrayLike | None = None, *, pose: ArrayLike | None = None
              ) -> SetPoint:
        """Start from a state (joint values, velocities, accelerations, each (3,)).

        Parameters
        ----------
        joints : array_like, shape (3,)
            rad.
        velocity, acceleration : array_like, shape (3,), optional
            rad/s, rad/s^2 (default 0); within the limits.
        pose : array_like, shape (3,), optional
            A pose near the platform's, selecting the assembly mode to track
            (default: the last commanded pose, else the first FK solution).

        Returns
        -------
        SetPoint
            The state as a set-point.

        Raises
        ------
        TrackerError
            The state violates a limit or a constraint, or no certified stop
            from it exists.
        """
        q = as_vectors(joints, "joints")
        v = np.zeros(3) if velocity is None else as_vectors(velocity, "velocity")
        a = np.zeros(3) if acceleration is None else as_vectors(acceleration, "acceleration")
        for name, x in (("joints", q), ("velocity", v), ("acceleration", a)):
            if x.shape != (3,):
                raise InvalidInputError(f"{name} must have shape (3,), got {x.shape}")
        if (np.abs(v) > self._vmax).any() or (np.abs(a) > self._amax).any():
            raise TrackerError("the velocity or acceleration exceeds the limits")
        # the velocity it reaches before the acceleration can be brought to 0 (jerk-limited)
        peak = np.abs(v + a * np.abs(a) / (2.0 * self._jmax))
        if (peak > self._vmax * (1 + 1e-12)).any():
            raise TrackerError("the acceleration drives the velocity beyond max_velocity "
                               "before the jerk limit can stop it (|v + a|a| / (2 jerk)| > "
                               "max_velocity)")
        every = self.robot.fk(q, on_invalid="nan")
        every = every[np.isfinite(every).all(-1)]
        if not len(every):
            raise TrackerError("these joint values have no forward kinematics")
        if pose is not None:
            near = as_vectors(pose, "pose")
            if near.shape != (3,):
                raise InvalidInputError(f"pose must have shape (3,), got {near.shape}")
        elif self._state is not None:
            near = self._pose
        else:
            near = every[0]
        from ..rotations import geodesic_distance

        guess = every[int(np.argmin(geodesic_distance(every, near)))]
        saved = self._snapshot() if self._state is not None else None
        try:
            first = self._start(q, v, a, guess)
        except TrackerError:
            if saved is None:
                self._state = None
            else:  # a refused reset keeps the tracker where it was
                self._restore(saved)
            raise
        # the loop's garbage: none of what exists now is ever collected again (a full
        # collection over it takes tens of ms, a deadline missed; the loop allocates little)
        gc.collect()
        gc.freeze()
        self.timing = StepTiming(self.dt)
        return first

    def _start(self, q: Array, v: Array, a: Array, guess: Array) -> SetPoint:
        """:meth:`reset` of a validated state, near the pose ``guess``."""
        rots, euler, kci, det, ok = self._k.fk(q[None], kern.euler_matrices(guess[None]),
                                                False, 0.0, self._legs, self._p,
                                                self._closure, self._u)
        if not ok[0]:
            raise TrackerError("the state is at a singularity (det J or det K vanishes: a "
                               "folded leg) or its forward kinematics does not converge")
        self._sign = float(np.sign(det[0]))
        self._rot, self._pose, self._kci = rots[0], euler[0], float(kci[0])
        self._yaw = float(self._pose[0])
        if self._turns is not None:  # the whole turns the joints hold beyond the pose's IK
            wrapped = self.robot.ik(self._pose, self.working_mode, on_invalid="nan")
            if np.isfinite(wrapped).all():
                turns = np.round(np.median(self._turns * (q - wrapped)) / (2 * math.pi))
                self._yaw += 2 * math.pi * float(turns)
        self._state = (q.copy(), v.copy(), a.copy())
        self._time = 0.0
        self._goal, self._goal_pose = q.copy(), self._pose.copy()
        self._goal_velocity = np.zeros(3)
        self._blocker = -1
        self._sides = {}
        self._cache: tuple[Any, ...] | None = None
        self._status, self._reason = "tracking", ""
        ok_now, reason = self._pose_safe(q[None], euler, rots, kci, margin=0.0)
        if not ok_now[0]:
            raise TrackerError(f"the state violates a constraint: {reason}")
        certified, reason, stop = self._certify(q, v, a, include_current=False)
        if not certified:
            raise TrackerError(f"no certified stop from this state: {reason}")
        self._stop = stop
        self._choose_goal(self._pose.copy(), None)  # hold here until a target comes
        self._cache = None
        self._goal_safe(q[None], self._pose[None])  # (loads every kernel before the loop)
        if self._ik_signs is not None:
            self._safe_on_segment(self._pose, np.zeros(3), np.zeros(1))
        return self._setpoint()

    @property
    def state(self) -> tuple[Array, Array, Array]:
        """The commanded joint position, velocity and acceleration, each (3,)."""
        if self._state is None:
            raise SpmkitError("the tracker has no state: call reset() first")
        q, v, a = self._state
        return q.copy(), v.copy(), a.copy()

    # ----------------------------------------------------------------- the period
    def step(self, target_pose: ArrayLike, target_velocity: ArrayLike | None = None
             ) -> SetPoint:
        """The next set-point toward ``target_pose``.

        Parameters
        ----------
        target_pose : array_like, shape (3,)
            ZYX Euler target (rad); it may change at every call.  A non-finite
            target is treated as unreachable: the current goal is held.
        target_velocity : array_like, shape (3,), optional
            The target's ZYX Euler rates (rad/s): the goal's joint velocity follows
            it (scaled into the velocity limits; zero for an unsafe target).

        Returns
        -------
        SetPoint

        Notes
        -----
        Each call measures itself: :attr:`timing` holds the last and the worst compute
        time and the overruns (calls longer than the control period).
        """
        begin = time.perf_counter()
        try:
            return self._step(target_pose, target_velocity)
        finally:
            self.timing.record(time.perf_counter() - begin)

    def _step(self, target_pose: ArrayLike, target_velocity: ArrayLike | None) -> SetPoint:
        """:meth:`step`, untimed."""
        if self._state is None:
            raise SpmkitError("the tracker has no state: call reset() first")
        target = _triple(target_pose, "target_pose")
        rate = None if target_velocity is None else _triple(target_velocity,
                                                            "target_velocity")
        self._choose_goal(target, rate)
        reason = self._try(self._goal, self._goal_velocity)
        if not reason:
            return self._setpoint()
        # blocked by a ball on the way to a goal beyond it: slide along its boundary
        if self._blocker >= 0:
            k = self._blocker
            for via in self._slides(k):  # a shorter slide where a long one's stop cuts in
                if not self._try(via, np.zeros(3)):
                    return self._setpoint(reason=f"sliding along {self._label(k)}")
        # follow the stop certified at the previous period
        stop = self._stop
        stop.t += self.dt
        p, vel, acc = stop.traj.at_time(min(stop.t, stop.traj.duration))
        if stop.t >= stop.traj.duration:
            vel, acc = [0.0] * 3, [0.0] * 3
        q1 = np.array(p)
        self._follow(q1)
        self._state = (q1, np.array(vel), np.array(acc))
        self._time += self.dt
        moving = np.abs(self._state[1]).max() > REST or np.abs(self._state[2]).max() > REST
        if moving:
            return self._setpoint("braking", reason)
        # at rest short of the goal: an unreachable target stays unreachable
        return self._setpoint("unreachable" if self._status == "unreachable" else "holding",
                              reason)

    def _follow(self, q1: Array) -> None:
        """The pose of the joints ``q1`` on the certified stop: the FK continued from the
        commanded pose in steps of at most ``JOINT_STEP`` (the stop's samples are that
        dense), each a regular solution on the tracked branch and within ``POSE_STEP`` of
        the one before (never a jump to another mode).  Where that fails (it cannot at
        the KCI the stop was certified with) the pose is unknown: NaN."""
        q0 = self._state[0]  # type: ignore[index]
        m = max(1, math.ceil(float(np.abs(q1 - q0).max()) / JOINT_STEP))
        path = q0 + np.outer(np.arange(1, m + 1) / m, q1 - q0)
        rots, euler, kci, _, ok = self._k.fk(path, self._rot[None], True, self._sign,
                                             self._legs, self._p, self._closure, self._u)
        chords = self._k.chords(np.vstack([self._pose[None], euler]),
                                np.concatenate([self._rot[None], rots]), True)
        if ok.all() and chords.max() <= POSE_STEP:
            self._rot, self._pose, self._kci = rots[-1], euler[-1], float(kci[-1])
        else:
            self._rot = np.full((3, 3), np.nan)
            self._pose, self._kci = np.full(3, np.nan), math.nan

    def preview(self, target_pose: ArrayLike, periods: int, every: int = 1) -> list[SetPoint]:
        """The set-points of the next ``periods`` periods if the target stays at
        ``target_pose`` (every ``every``-th), without changing the tracker's state.

        Each is certified as :meth:`step`'s are: a horizon for a trajectory
        controller (``spmkit ros2`` publishes it on ``~/joint_trajectory``).
        """
        n = int(check_number(periods, "periods", integer=True, low=1, high=100_000))
        k = int(check_number(every, "every", integer=True, low=1, high=100_000))
        saved = self._snapshot()
        try:
            out = []
            for i in range(1, n + 1):
                sp = self._step(target_pose, None)
                if i % k == 0:
                    out.append(sp)
            return out
        finally:
            self._restore(saved)

    _MUTABLE = ("_state", "_rot", "_pose", "_kci", "_time", "_goal", "_goal_pose",
                "_goal_velocity", "_cache", "_status", "_reason", "_blocker", "_sign", "_yaw")

    def _snapshot(self) -> dict[str, Any]:
        d = {name: getattr(self, name, None) for name in self._MUTABLE}
        d["_stop"] = _Stop(self._stop.traj, self._stop.t)
        return d

    def _restore(self, saved: dict[str, Any]) -> None:
        for name, value in saved.items():
            setattr(self, name, value)

    # ----------------------------------------------------------------- internals
    def _try(self, goal: Array, goal_velocity: Array) -> str:
        """Take ruckig's step toward ``goal`` if it is certified ("" then), else say why
        (and keep in ``_blocker`` the ball that blocked it, -1 if none)."""
        q, v, a = self._state  # type: ignore[misc]
        inp = self._inp
        inp.current_position, inp.current_velocity = q.tolist(), v.tolist()
        inp.current_acceleration = a.tolist()
        inp.target_position = goal.tolist()
        inp.target_velocity = goal_velocity.tolist()
        self._blocker = -1
        try:
            res = self._otg.update(inp, self._out)
        except self._ruckig.RuckigError:  # (ruckig raises on some numerically hard inputs)
            return "no jerk-limited step toward the goal"
        if res not in (self._ruckig.Result.Working, self._ruckig.Result.Finished):
            return "no jerk-limited step toward the goal"
        out = self._out
        q1, v1, a1 = np.array([out.new_position, out.new_velocity, out.new_acceleration])
        # a long step (a low rate): ruckig's motion inside the period, sampled too
        m = math.ceil(float(np.abs(q1 - q).max()) / JOINT_STEP)
        nominal = (out.trajectory, out.time - self.dt, m) if m > 1 else None
        certified, reason, stop = self._certify(q1, v1, a1, include_current=True,
                                                nominal=nominal)
        if not certified:
            return reason
        self._state, self._stop = (q1, v1, a1), stop
        self._time += self.dt
        return ""

    def _slides(self, k: int) -> Iterator[Array]:
        """The slides along ball k's boundary to try in turn (:meth:`_slide`): SLIDE_STEP
        ahead, then shorter (a slower approach whose stop stays outside the keep-out);
        each made only when the one before it failed."""
        for scale in SLIDE_SCALES:
            via = self._slide(k, scale)
            if via is None:
                return
            yield via

    def _slide(self, k: int, scale: float = 1.0) -> Array | None:
        """Joints of a pose ``scale`` x SLIDE_STEP along ball k's boundary toward the goal
        pose, from the commanded pose (the step's component into the ball removed), or
        None."""
        x0 = self._ball_coords(self._pose, k)
        xg = self._ball_coords(self._goal_pose, k)
        r0 = float(np.linalg.norm(x0))
        if r0 < 1e-12:
            return None
        n = x0 / r0
        d = xg - x0
        into = float(d @ n)
        if into >= 0.0:
            return None
        tangent = d - into * n
        size = float(np.linalg.norm(tangent))
        if size < 0.05 * float(np.linalg.norm(d)):
            # the goal (nearly) right behind the ball's centre: go round on one side, kept
            # from step to step (a side chosen again at every step can swing back)
            side = self._sides.get(k)
            if side is None:
                side = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
                self._sides[k] = side
            tangent = side - float(side @ n) * n
            if float(np.linalg.norm(tangent)) < 1e-9:
                tangent = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
            size = float(np.linalg.norm(d))
            tangent *= size / float(np.linalg.norm(tangent))
        else:
            self._sides.pop(k, None)
        # a chord of length s between boundary points dips s^2 / (2 r) below the outer one:
        # the slide's target lies SLIDE_HEIGHT out, s short enough for the chord to clear
        radius = self._radii[k] + self.clearance + SLIDE_HEIGHT
        step = scale * min(SLIDE_STEP, 0.7 * math.sqrt(2.0 * radius * SLIDE_HEIGHT))
        x = x0 + step * tangent / size
        x *= radius / float(np.linalg.norm(x))
        return self._safe_joints(self._from_ball_coords(x, k))

    def _safe_joints(self, pose: Array) -> Array | None:
        """The IK (3,) of a pose if it is a safe goal (GOAL_MARGIN from every constraint, in
        the tracked assembly mode), else None."""
        if self._ik_signs is None:
            joints = self._ik(pose[None])
            ok = joints is not None and self._goal_safe(joints, pose[None])[0][0]
            return joints[0] if ok else None  # type: ignore[index]
        a, b, c = self._legs
        code, _, pose, j, _, _, _ = self._k.goal(
            pose, self._zero3, False, self._state[0], self._sign,  # type: ignore[index]
            a, b, c, self._p, self._closure, self._u, self._ik_signs, self._centers,
            self._center_rots, self._radii, self.clearance, self._geodesic, self._min_kci,
            self._lower, self._upper, self._vmax, GOAL_MARGIN)
        if code != 0 or self._goal_beyond_kernels(j, pose):
            return None
        return j

    def _goal_beyond_kernels(self, joints: Array, pose: Array) -> str:
        """Why a goal the compiled kernels took (joints and pose (3,)) is not safe after all:
        the legs interfere, or it breaks a constraint of :attr:`constraints`, within
        ``GOAL_MARGIN``; '' if it is safe."""
        if self.body is None and not self.constraints:
            return ""
        return self._beyond(joints[None], kern.euler_matrices(pose[None]), GOAL_MARGIN)[1]

    def _beyond(self, joints: Array, rots: Array, margin: float
                ) -> tuple[NDArray[np.bool_], str]:
        """Whether configurations (joints (n, 3), rotations (n, 3, 3)) keep ``margin`` from
        what the compiled kernels do not check, the legs' interference (in the body's
        size) and :attr:`constraints`, and the reason of the first that does not."""
        ok = np.ones(len(joints), dtype=bool)
        reason = ""
        if self.body is not None:
            ok &= (self._interference(joints, rots) >= margin * self.body.scale).all(axis=1)
            if not ok.all():
                reason = _GOAL_REASONS[6]
        if self.constraints:
            safe, why = self.constraints.safe(joints, rots, margin)
            reason = reason or why
            ok &= safe
        return ok, reason

    def _ball_coords(self, pose: Array, k: int) -> Array:
        """Coordinates (3,) of a pose about ball k's centre whose norm is the ball metric's
        distance: wrapped Euler differences, or the rotation vector of Rc^T R."""
        c = self._centers[k]
        if not self._geodesic:
            return wrap_angle(pose - c)
        from scipy.spatial.transform import Rotation

        return (Rotation.from_euler("ZYX", c).inv()
                * Rotation.from_euler("ZYX", pose)).as_rotvec()

    def _from_ball_coords(self, x: Array, k: int) -> Array:
        """The principal pose (3,) of coordinates about ball k's centre."""
        c = self._centers[k]
        if not self._geodesic:
            return self._k.principal((c + x)[None])[0]
        from scipy.spatial.transform import Rotation

        r = Rotation.from_euler("ZYX", c) * Rotation.from_rotvec(x)
        return self._k.principal(r.as_euler("ZYX")[None])[0]

    def _setpoint(self, status: str | None = None, reason: str | None = None) -> SetPoint:
        q, v, a = self._state  # type: ignore[misc]
        if np.isfinite(self._pose[0]):  # the yaw followed through its turns
            self._yaw += float(wrap_angle(self._pose[0] - self._yaw))
        clearance = np.inf
        if len(self._radii):
            m = self._k.balls(self._pose[None], self._rot[None], self._centers,
                              self._center_rots, self._radii, self._geodesic)
            clearance = float(m.min())
        margins = {}
        if self.constraints:
            margins = {c.name: low for (c, _, _), (low, _) in zip(
                self.constraints.items, self.constraints.lowest(q[None], self._rot[None]),
                strict=True)}
        return SetPoint(position=q.copy(), velocity=v.copy(), acceleration=a.copy(),
                        pose=self._pose.copy(), status=status or self._status,
                        reason=self._reason if reason is None else reason,
                        goal=self._goal.copy(), kci=self._kci, clearance=clearance,
                        time=self._time, margins=margins)

    def _choose_goal(self, target: Array, rate: Array | None) -> None:
        """Set the goal (joints), its velocity, the status and reason of a target."""
        key = (target.tobytes(), None if rate is None else rate.tobytes())
        if self._cache is not None and self._cache[0] == key:
            return
        q = self._state[0]  # type: ignore[index]
        why = _target_problem(target, rate, self._turns is not None)
        if why:
            self._goal_velocity = np.zeros(3)
            self._status, self._reason = "unreachable", f"the target {why}"
            self._cache = (key,)
            return
        near = q  # (each joint the turn of the target's IK nearest this; on a coaxial robot
        if self._turns is not None:  # the target's yaw beyond the commanded one, in turns)
            near = q + self._turns * (target[0] - self._yaw)
        if self._ik_signs is not None:  # one kernel call: IK, rate, branch and margins
            a, b, c = self._legs
            code, k, pose, j, qd, _, _ = self._k.goal(
                target, np.zeros(3) if rate is None else rate, rate is not None, near,
                self._sign, a, b, c, self._p, self._closure, self._u, self._ik_signs,
                self._centers, self._center_rots, self._radii, self.clearance,
                self._geodesic, self._min_kci, self._lower, self._upper, self._vmax,
                GOAL_MARGIN)
            beyond = self._goal_beyond_kernels(j, pose) if code == 0 else ""
            if beyond:
                self._hold(pose, "holding", f"the target {beyond}", key)
                return
            if code == 0:
                self._goal, self._goal_pose, self._goal_velocity = j, pose, qd
                self._status, self._reason = "tracking", ""
                self._cache = (key,)
                return
            why = _GOAL_REASONS[code].format(self._label(k) if k >= 0 else "")
            self._hold(pose, "unreachable" if code in (1, 2) else "holding",
                       f"the target {why}", key)
            return
        pose = self._k.principal(target[None])[0]
        joints = self._ik(pose[None])
        status, reason = "tracking", ""
        if joints is None:
            status, reason = "unreachable", "the target has no IK in the working mode"
        else:
            ok, why = self._goal_safe(joints, pose[None])
            if ok[0]:
                self._goal, self._goal_pose = joints[0], pose
                self._goal_velocity = self._joint_rate(pose, joints[0], rate)
                self._status, self._reason = status, reason
                self._cache = (key,)
                return
            status = "unreachable" if "assembly mode" in why else "holding"
            reason = f"the target {why}"
        self._hold(pose, status, reason, key)

    def _hold(self, pose: Array, status: str, reason: str, key: Any) -> None:
        """Aim at the nearest safe pose to an unsafe target (or stay), at rest."""
        goal = self._nearest_safe(pose)
        q = self._state[0]  # type: ignore[index]
        self._goal, self._goal_pose = (q.copy(), self._pose.copy()) if goal is None else goal
        self._goal_velocity = np.zeros(3)
        self._status, self._reason = status, reason
        self._cache = (key,)

    def _ik(self, poses: Array) -> Array | None:
        """IK (n, 3) in the working mode, each joint the turn nearest the commanded one
        (inside the joint range where one is); None if any pose has none."""
        j = self._ik_rows(poses)
        return j if np.isfinite(j).all() else None

    def _ik_rows(self, poses: Array) -> Array:
        """:meth:`_ik`, with NaN rows where a pose has no IK."""
        q = self._state[0]  # type: ignore[index]
        if self._ik_signs is None:  # the robot's own IK
            j = self.robot.ik(poses, self.working_mode, on_invalid="nan")
            j = q + wrap_angle(j - q)
            return np.where(j > self._upper, j - 2 * np.pi,
                            np.where(j < self._lower, j + 2 * np.pi, j))
        a, b, c = self._legs
        return self._k.ik(np.ascontiguousarray(poses), a, b, c, self._p, self._closure,
                          self._ik_signs, q, self._lower, self._upper)

    def _goal_safe(self, joints: Array, poses: Array) -> tuple[NDArray[np.bool_], str]:
        """Whether goal configurations (n, 3) keep GOAL_MARGIN from every constraint, and in
        the tracked assembly mode (the reason of the first that does not)."""
        rots = kern.euler_matrices(poses)
        r, euler, kci, _, ok = self._k.fk(joints, rots, False, self._sign, self._legs,
                                            self._p, self._closure, self._u)
        same = ok & (np.einsum("nij,nij->n", r, rots) > 3.0 - 1e-9)
        safe, reason = self._pose_safe(joints, euler, r, kci, margin=GOAL_MARGIN)
        if not same[0]:
            reason = "is in another assembly mode than the tracked one"
        return safe & same, reason

    def _pose_safe(self, joints: Array, euler: Array, rots: Array, kci: Array, *,
                   margin: float) -> tuple[NDArray[np.bool_], str]:
        """Whether configurations (n, 3) keep ``margin`` from every constraint, and the reason
        of the first failing one."""
        m = self._k.margins(joints, euler, rots, kci, self._centers, self._center_rots,
                            self._radii, self.clearance, self._geodesic, self._min_kci,
                            self._lower, self._upper)
        bad = m < margin
        safe = ~bad.any(axis=1)
        reason = ""
        if bad[:, 0].any():
            b = self._k.balls(euler[:1], rots[:1], self._centers, self._center_rots,
                              self._radii, self._geodesic)[0]
            reason = f"is inside the keep-out of {self._label(int(np.argmin(b)))}"
        elif bad[:, 1].any():
            reason = f"has KCI {float(kci.min()):.3g} < {self._kci_text()}"
        elif bad[:, 2].any():
            reason = "is outside the joint ranges"
        if self.body is not None or self.constraints:
            ok, why = self._beyond(joints, rots, margin)
            reason = reason or why
            safe &= ok
        return safe, reason

    def _kci_text(self) -> str:
        """The KCI bound as reasons name it."""
        if self.min_kci is None:
            return f"{KCI_FLOOR:g} (the tracker's floor near singularities; min_kci not given)"
        return f"{self.min_kci:g}"

    def _label(self, k: int) -> str:
        b = self.balls[k]
        from .._text import printable

        return f"{b.kind} {printable(b.name)!r}" if b.name else f"{b.kind} {k + 1}"

    def _interference(self, joints: Array, rots: Array) -> Array:
        """Interference margins (n, 12): distance - 2 link_radius - clearance."""
        return self._interference_axes(joints, rots)[0]

    def _interference_axes(self, joints: Array, rots: Array) -> tuple[Array, Array, Array]:
        """:meth:`_interference` and the intermediate and platform axes (n, 3, 3) it used."""
        w = self.robot.legs.intermediate_axes(joints)
        v = self.robot.legs.platform_axes_of(rots)
        d = self.body.pair_distances(self._u, v, w)  # type: ignore[union-attr]
        return (d - 2.0 * self.body.link_radius - self.interference_clearance,  # type: ignore
                w, v)

    def _joint_rate(self, pose: Array, joints: Array, rate: Array | None) -> Array:
        """The goal's joint velocity: d IK / d pose . rate, scaled into 0.9 x the limits."""
        if rate is None or not rate.any():
            return np.zeros(3)
        h = 1e-6 / max(1.0, float(np.abs(rate).max()))
        ahead = self._ik((pose + h * rate)[None])
        if ahead is None:
            return np.zeros(3)
        qd = (ahead[0] - joints) / h
        scale = float((np.abs(qd) / (0.9 * self._vmax)).max())
        return qd / scale if scale > 1.0 else qd

    def _nearest_safe(self, pose: Array) -> tuple[Array, Array] | None:
        """Joints and pose of the nearest safe pose to an unsafe target: pushed radially out
        of the balls, else the farthest safe pose on the segment from the commanded pose;
        None: hold where it is."""
        p = pose.copy()
        if len(self._radii):
            want = self._radii + self.clearance + 1.5 * GOAL_MARGIN
            for _ in range(8):
                d = self._k.balls(p[None], kern.euler_matrices(p[None]), self._centers,
                                  self._center_rots, np.zeros_like(self._radii),
                                  self._geodesic)[0]
                inside = np.flatnonzero(d < want - 0.5 * GOAL_MARGIN)
                if not len(inside):
                    break
                k = int(inside[np.argmin(d[inside] - want[inside])])
                p = self._push_out(p, k, float(want[k]))
            joints = self._safe_joints(p)
            if joints is not None:
                return joints, p
        # the farthest safe pose on the way from the commanded pose to the target: the
        # segment sampled, then the boundary between the last safe and the first unsafe
        # sample refined by rounds of samples between them (each round one batch)
        here = self._pose
        diff = wrap_angle(p - here)
        s = np.linspace(1.0, 0.0, SEGMENT_SAMPLES + 1)[:-1]
        good, cand, poses = self._safe_on_segment(here, diff, s)
        if not good.any():
            return None
        k = int(np.argmax(good))
        best = (cand[k], poses[k])
        if k == 0:
            return best
        lo, hi = float(s[k]), float(s[k - 1])
        for _ in range(BOUNDARY_ROUNDS):
            mid = np.linspace(lo, hi, BOUNDARY_SAMPLES + 2)[1:-1]
            ok, cm, pm = self._safe_on_segment(here, diff, mid)
            below = np.flatnonzero(~ok)
            first_bad = int(below[0]) if len(below) else len(mid)
            if first_bad > 0:  # the farthest safe sample before the first unsafe one
                lo, best = float(mid[first_bad - 1]), (cm[first_bad - 1], pm[first_bad - 1])
            if first_bad < len(mid):
                hi = float(mid[first_bad])
        return best

    def _safe_on_segment(self, here: Array, diff: Array, s: Array
                         ) -> tuple[NDArray[np.bool_], Array, Array]:
        """Which poses ``here + s diff`` (s (n,)) are safe goals, their joints and poses
        (n, 3) (NaN joints where there is no IK)."""
        poses = principal_euler(here + s[:, None] * diff)
        if self._ik_signs is not None:  # one kernel call: IK, branch and margins of each
            a, b, c = self._legs
            codes, cand, poses = self._k.goals(
                np.ascontiguousarray(poses), self._state[0], self._sign,  # type: ignore[index]
                a, b, c, self._p, self._closure, self._u, self._ik_signs, self._centers,
                self._center_rots, self._radii, self.clearance, self._geodesic, self._min_kci,
                self._lower, self._upper, self._vmax, GOAL_MARGIN)
            good = codes == 0
            if good.any() and (self.body is not None or self.constraints):
                idx = np.flatnonzero(good)
                good[idx] = self._beyond(cand[idx], kern.euler_matrices(poses[idx]),
                                         GOAL_MARGIN)[0]
            return good, cand, poses
        cand = self._ik_rows(poses)
        reach = np.isfinite(cand).all(axis=1)
        good = np.zeros(len(s), dtype=bool)
        if reach.any():
            good[reach] = self._goal_safe(cand[reach], poses[reach])[0]
        return good, cand, poses

    def _push_out(self, p: Array, k: int, radius: float) -> Array:
        """The pose at distance ``radius`` from ball k's centre, on the ray through ``p``
        (from the commanded pose's side if p is the centre)."""
        c = self._centers[k]
        if self._geodesic:
            from scipy.spatial.transform import Rotation

            rc = Rotation.from_euler("ZYX", c)
            rel = (rc.inv() * Rotation.from_euler("ZYX", p)).as_rotvec()
            if np.linalg.norm(rel) < 1e-12:
                rel = (rc.inv() * Rotation.from_euler("ZYX", self._pose)).as_rotvec()
            n = np.linalg.norm(rel)
            rel = rel / n if n > 0 else np.array([1.0, 0.0, 0.0])
            return principal_euler((rc * Rotation.from_rotvec(radius * rel)).as_euler("ZYX"))
        d = wrap_angle(p - c)
        if np.linalg.norm(d) < 1e-12:
            d = wrap_angle(self._pose - c)
        n = np.linalg.norm(d)
        d = d / n if n > 0 else np.array([1.0, 0.0, 0.0])
        return principal_euler(c + radius * d)

    def _certify(self, q: Array, v: Array, a: Array, *, include_current: bool,
                 nominal: tuple[Any, float, int] | None = None) -> tuple[bool, str, _Stop]:
        """Certify the state (q, v, a) one period ahead: the step to it from the current
        state (``include_current``; ``nominal``: ruckig's trajectory of the step, the time
        the period starts on it and the samples to take inside the period) and the
        time-optimal stop from it."""
        si = self._stop_inp
        si.current_position, si.current_velocity = q.tolist(), v.tolist()
        si.current_acceleration = a.tolist()
        traj = self._ruckig.Trajectory(3)
        res = self._calculate_stop(si, traj)
        stop = _Stop(traj)
        if res not in (self._ruckig.Result.Working, self._ruckig.Result.Finished):
            return False, "no jerk-limited stop", stop
        duration = traj.duration
        end = np.array(traj.at_time(duration)[0])
        n = min(MAX_SAMPLES, max(1, math.ceil(np.abs(end - q).max() / JOINT_STEP)))
        a_, b_, c_ = self._legs
        inside, m = None, 0
        while True:
            if nominal is not None and m != min(MAX_STEP_SAMPLES, nominal[2]):
                m = min(MAX_STEP_SAMPLES, nominal[2])
                path, t0 = nominal[0], nominal[1]
                end = min(t0 + self.dt, path.duration)  # (it may come to rest earlier)
                inside = [path.at_time(t0 + (end - t0) * i / m) for i in range(1, m)]
            theta, speed, dt = self._sample_stop(traj, n, include_current, inside)
            code, k, longest, rots, euler, kci = self._k.certify(
                theta, speed, dt, self._rot[None], self._sign, a_, b_, c_, self._p,
                self._closure, self._u, self._centers, self._center_rots, self._radii,
                self.clearance, self._geodesic, self._min_kci, self._lower, self._upper,
                self._vmax, self._amax, ARC_FACTOR, KCI_SLOPE_FACTOR, POSE_STEP, REST_MARGIN)
            if code == 6 and n < MAX_REFINED_SAMPLES:  # near a boundary: finer samples
                n = min(MAX_REFINED_SAMPLES, 16 * n)
                continue
            if code != 2:
                break
            if n >= MAX_SAMPLES and (nominal is None or m >= MAX_STEP_SAMPLES):
                return False, "the stop is too fast to certify", stop
            n = min(MAX_SAMPLES, math.ceil(1.25 * n * longest / POSE_STEP))
            if nominal is not None:  # the step inside the period, finer too
                nominal = (nominal[0], nominal[1], 2 * m)
        if code == 6:
            return False, "the stop cannot be certified this close to a boundary", stop
        if code == 1:
            return False, "the assembly mode cannot be tracked along the stop", stop
        if not include_current:  # the state itself: its pose and KCI
            self._rot, self._pose, self._kci = rots[0], euler[0], float(kci[0])
        if code == 3:
            self._blocker = k
            return False, f"the stop would enter the keep-out of {self._label(k)}", stop
        if code == 4:
            return False, f"the stop would bring the KCI below {self._kci_text()}", stop
        if code == 5:
            return False, "the stop would leave the joint ranges", stop
        if self.body is not None and not self._interference_bound(theta, rots, speed, dt):
            return False, "the stop would make the legs interfere", stop
        if self.constraints:
            broken = self.constraints.certified(theta, rots, speed, dt, self._vmax, self._amax,
                                                REST_MARGIN)
            if broken:
                return False, f"the stop would break {broken}", stop
        if include_current:
            k = 1 + (len(inside) if inside else 0)
            self._rot, self._pose, self._kci = rots[k], euler[k], float(kci[k])
        return True, "", stop

    def _calculate_stop(self, si: Any, traj: Any) -> Any:
        """ruckig's stop, the joints decelerating together (phase-synchronised), else each in
        its time (time-synchronised: ruckig's phase step fails on some inputs); None if
        neither is found."""
        sync = self._ruckig.Synchronization
        for mode in (sync.Phase, sync.Time):
            si.synchronization = mode
            try:
                res = self._stop_otg.calculate(si, traj)
            except self._ruckig.RuckigError:
                continue
            if res in (self._ruckig.Result.Working, self._ruckig.Result.Finished):
                si.synchronization = sync.Phase
                return res
        si.synchronization = sync.Phase
        return None

    def _sample_stop(self, traj: Any, n: int, include_current: bool,
                     inside: list[Any] | None = None) -> tuple[Array, Array, Array]:
        """Joint values and speeds (m, 3) at n + 1 times of a stop (after the current state
        with ``include_current``, and the samples ``inside`` the period), and the m - 1
        intervals' durations."""
        duration = traj.duration
        h = duration / n
        # many samples: the phases evaluated at once (compiled); few: ruckig's, one by one
        phases = ruckig_phases(traj) if n >= PHASE_SAMPLES else None
        if phases is not None:
            d = phase_derivatives(*phases, np.arange(n + 1) * h, 1)
            pos, vel = d[0], d[1]
            end = traj.at_time(duration)
            pos[-1], vel[-1] = end[0], end[1]  # (the end exactly as ruckig's)
        else:
            rows = np.array([traj.at_time(duration * i / n)[:2] for i in range(n + 1)])
            pos, vel = np.ascontiguousarray(rows[:, 0]), rows[:, 1]
        if not include_current:
            return pos, np.abs(vel), np.full(n, h)
        q, v, _ = self._state  # type: ignore[misc]
        first = [(q, v)] + [(x[0], x[1]) for x in inside or []]
        pos = np.vstack([np.array([f[0] for f in first]), pos])
        vel = np.vstack([np.array([f[1] for f in first]), vel])
        dt = np.concatenate([np.full(len(first), self.dt / len(first)), np.full(n, h)])
        return pos, np.abs(vel), dt

    def _interference_bound(self, theta: Array, rots: Array, speed: Array, dt: Array
                            ) -> bool:
        """The legs' interference margin certified >= 0 over a sampled motion (the rule of
        :class:`~spmkit.constraints.InterferenceConstraint`: the interval bound of
        :mod:`spmkit.constraints.rules` on the links' motion)."""
        m, w, v = self._interference_axes(theta, rots)
        if not m[-1].min() >= REST_MARGIN * self.body.scale:  # type: ignore[union-attr]
            return False
        if not len(dt):
            return bool(m.min() >= 0.0)
        vmax = np.minimum(self._vmax, np.maximum(speed[:-1], speed[1:])
                          + 0.5 * self._amax * dt[:, None])
        move = self.body.link_motion(w[:-1], v[:-1], w[1:], v[1:],  # type: ignore[union-attr]
                                     dt[:, None] * vmax, ARC_FACTOR)
        return bool(rules.interval_bound(m, move).min() >= 0.0)


class StepTiming:
    """The compute times of a tracker's :meth:`Tracker.step` calls.

    Attributes
    ----------
    deadline : float
        s: the control period; a call that takes longer is an overrun.
    calls, overruns : int
    last, worst : float
        s: the last call's and the longest call's compute time.
    """

    __slots__ = ("calls", "deadline", "last", "overruns", "worst")

    def __init__(self, deadline: float) -> None:
        self.deadline = float(deadline)
        self.calls = self.overruns = 0
        self.last = self.worst = 0.0

    def record(self, seconds: float) -> None:
        """Count one call of ``seconds``."""
        self.calls += 1
        self.last = seconds
        if seconds > self.worst:
            self.worst = seconds
        if seconds > self.deadline:
            self.overruns += 1

    def to_dict(self) -> dict[str, Any]:
        """JSON form (ms)."""
        return {"calls": self.calls, "overruns": self.overruns,
                "last_ms": 1e3 * self.last, "worst_ms": 1e3 * self.worst,
                "deadline_ms": 1e3 * self.deadline}


class _Kernels:
    """The kernels, compiled (numba) or interpreted."""

    def __init__(self, compiled: bool) -> None:
        pick = (lambda f: f) if compiled else (lambda f: getattr(f, "py_func", f))
        self._fk = pick(kern.fk_samples)
        self.balls = pick(kern.ball_margins)
        self.chords = pick(kern.chords)
        self.ik = pick(kern.ik_samples)
        self.margins = pick(kern.config_margins)
        self.principal = pick(kern.principal)
        self.certify = pick(kern.certify_samples)
        self.goal = pick(kern.goal_of)
        self.goals = pick(kern.goals_of)

    def fk(self, theta: Array, guesses: Array, chain: bool, sign: float,
           legs: tuple[Array, Array, Array], p: Array, closure: Array, u: Array
           ) -> tuple[Array, Array, Array, Array, NDArray[np.bool_]]:
        a, b, c = legs
        return self._fk(np.ascontiguousarray(theta), np.ascontiguousarray(guesses), chain,
                        sign, a, b, c, p, closure, u)


def _ik_branch(robot: Any, mode: int, legs: tuple[Array, Array, Array], p: Array,
               closure: Array, kernels: _Kernels) -> Array | None:
    """The root (+1 or -1 per leg) of :func:`~spmkit.online._kernels.ik_samples` that is the
    robot's working mode, matched on poses of the workspace; None if a leg matches
    neither everywhere (the robot's own IK is used then)."""
    rng = np.random.default_rng(1)
    poses = np.vstack([np.zeros(3), rng.uniform(-0.6, 0.6, (40, 3))])
    ref = robot.ik(poses, mode, on_invalid="nan")
    keep = np.isfinite(ref).all(axis=1)
    if keep.sum() < 5:
        return None
    poses, ref = poses[keep], ref[keep]
    a, b, c = legs
    signs = np.zeros(3)
    for sign in (1.0, -1.0):
        j = kernels.ik(np.ascontiguousarray(poses), a, b, c, p, closure, np.full(3, sign),
                       np.zeros(3), np.full(3, -np.inf), np.full(3, np.inf))
        match = (np.abs(wrap_angle(j - ref)) < 1e-9).all(axis=0)
        signs = np.where(match & (signs == 0), sign, signs)
    return signs if (signs != 0).all() else None


def _with_separation(constraints: Any, robot: Any) -> Any:
    """``constraints`` with the robot's disk separation limits, if it carries them and none
    of the constraints is called so."""
    from ..constraints import DiskSeparation

    if robot.separation is None or not isinstance(constraints, list | tuple) or any(
            getattr(c, "name", None) == "disk separation" for c in constraints):
        return constraints
    return (*constraints, DiskSeparation(*robot.separation, name="disk separation"))


def _target_problem(target: Array, rate: Array | None, turns: bool) -> str:
    """Why a target (3,) and its rate cannot be tracked ('' if they can): not finite, or an
    angle of a whole turn where the robot cannot turn whole turns (only a coaxial robot's
    yaw may)."""
    t = target.tolist()  # (scalars: a period's budget has no room for array calls here)
    if not all(map(math.isfinite, t)) or (rate is not None
                                          and not all(map(math.isfinite, rate.tolist()))):
        return "is not finite"
    if (not turns and abs(t[0]) >= WHOLE_TURN) or abs(t[1]) >= WHOLE_TURN \
            or abs(t[2]) >= WHOLE_TURN:
        return ("has an angle of a whole turn or more (360 deg): whole turns exist only in "
                "the yaw of a robot coaxial about the base z axis")
    return ""


def _triple(value: Any, name: str) -> Array:
    """A float array of shape (3,) (NaN allowed: the loop holds), or InvalidInputError."""
    if isinstance(value, np.ndarray) and value.dtype == np.float64 and value.shape == (3,):
        return value
    if isinstance(value, str | bytes) or (isinstance(value, np.ndarray)
                                          and value.dtype.kind not in "iuf"):
        raise InvalidInputError(f"{name} must be 3 numbers, got {type(value).__name__}")
    try:
        out = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{name} must be 3 numbers") from None
    if out.shape != (3,):
        raise InvalidInputError(f"{name} must have shape (3,), got {out.shape}")
    return out


def _check_tracker_inputs(robot: Any, limits: Any, working_mode: Any, balls: Any,
                          distance: Any, joint_range: Any, body: Any, compiled: Any) -> None:
    """The arguments of :class:`Tracker` checked (typed errors naming them)."""
    from ..planner.scenario import Ball, Limits
    from ..robots.base import SphericalManipulator
    from ..robots.body import LegBody
    from ..robots.joint_range import JointRange

    if not isinstance(robot, SphericalManipulator):
        raise InvalidInputError(f"robot must be a spmkit robot, got {type(robot).__name__}")
    if not isinstance(limits, Limits):
        raise InvalidInputError(f"limits must be a Limits, got {type(limits).__name__}")
    if limits.max_velocity is None or limits.max_acceleration is None:
        raise InvalidInputError("the tracker needs limits.max_velocity and "
                                "limits.max_acceleration")
    if limits.max_torque is not None:
        raise InvalidInputError("the tracker does not enforce max_torque; remove it from "
                                "the limits (plan offline to keep a torque limit)")
    if isinstance(working_mode, bool) or not isinstance(working_mode, int | np.integer) \
            or not 0 <= int(working_mode) < robot.n_working_modes:
        raise InvalidInputError(f"working_mode must be an integer 0..."
                                f"{robot.n_working_modes - 1}, got {working_mode!r}")
    if not isinstance(balls, list | tuple) or not all(isinstance(b, Ball) for b in balls):
        raise InvalidInputError("balls must be a list or tuple of Ball")
    if not isinstance(distance, str) or distance not in ("euler", "geodesic"):
        raise InvalidInputError(f"distance must be 'euler' or 'geodesic', got {distance!r}")
    if joint_range is not None and not isinstance(joint_range, JointRange):
        raise InvalidInputError("joint_range must be a JointRange or None")
    if body is not None and not isinstance(body, LegBody):
        raise InvalidInputError("body must be a LegBody or None")
    if compiled is not None and not isinstance(compiled, bool):
        raise InvalidInputError(f"compiled must be True, False or None, got {compiled!r}")
