"""Planning scenarios: the robot and its machine, the motion, the constraints, the options.

A :class:`Scenario` is plain data, validated by :meth:`Scenario.validate` (every
field's type and range, then the geometry against the robot); the TOML form
is read by :meth:`Scenario.from_file` (see :mod:`.scenario_file` and
``docs/user_guide/scenarios.md`` for every key).  All angles are radians.

The constraints a plan must keep over its whole motion:

* the balls (obstacles and singular points, :class:`Ball`), in the options'
  distance metric, with ``planner.clearance``;
* ``planner.min_kci``;
* the joint ranges (:class:`~spmkit.robots.joint_range.JointRange`);
* the legs' interference distance (:class:`~spmkit.robots.body.LegBody`) with
  ``planner.interference_clearance``;
* the motion limits (:class:`Limits`: velocity, acceleration, jerk).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import robots
from .._checks import Checker
from ..errors import ScenarioError, SpmkitError, TrajectoryError
from ..robots import AgileEye
from ..robots.base import SphericalManipulator
from ..robots.body import LegBody
from ..robots.description import describe
from ..robots.joint_range import JointRange
from ..trajectory.joint import JointTrajectory
from .ball import Ball
from .balls import BallIndex
from .limits import Limits, base_motion, check_profile, limits_duration
from .options import PlannerOptions
from .scenario_file import read_fields, scenario_fields
from .sizes import (
    AVOIDANCE_FRACTION,
    EXPORT_RATE,
    MAX_ANGLE,
    MAX_BALLS,
    MAX_JOINT_TRAVEL,
    MAX_PLAN_JOINT_STEP,
    MAX_PLAN_SAMPLES,
    MAX_SAMPLE_BALLS,
    MAX_VIA,
    MAX_WINDOW_SAMPLES,
    POSE_TOL,
)

# (Ball, Limits and PlannerOptions, the scenario's parts, are also importable from here)
__all__ = ["Ball", "Limits", "PlannerOptions", "Scenario"]

Array = NDArray[np.float64]

#: The robot models a scenario may name (those of :data:`spmkit.robots.MODELS`).
PLANNER_MODELS: tuple[str, ...] = robots.MODELS


@dataclass(frozen=True)
class Scenario:
    """A planning problem (all angles in radians).

    Build it with :meth:`from_file` / :meth:`from_dict` (validated), or
    directly and then call :meth:`validate` (:func:`~spmkit.planner.plan` calls
    it too).
    """

    start: Array
    goal: Array
    duration: float
    # T* (s) of the detour windows; None: AVOIDANCE_FRACTION x duration (the paper's T*/T)
    avoidance_duration: float | None = None
    obstacles: tuple[Ball, ...] = ()
    singular_points: tuple[Ball, ...] = ()
    working_mode: int = 0
    options: PlannerOptions = field(default_factory=PlannerOptions)
    robot: SphericalManipulator = field(default_factory=AgileEye)
    name: str = ""
    description: str = ""
    source: str = "<scenario>"
    # joint angles (K, 3) the motion passes through, and their times (K,) s (None: by
    # distance); ``via_field`` names them in messages (``motion.via`` or ``via_poses``)
    via: Array = field(default_factory=lambda: np.empty((0, 3)))
    via_times: Array | None = None
    via_field: str = "motion.via"
    # the pose (3,) at the start, which selects the assembly mode the robot is in;
    # default: the first solution of ``robot.fk(start)`` (the Agile Eye's box mode,
    # the general SPM's mode nearest the home orientation)
    start_pose: Array | None = None
    # the poses the goal (3,) and the via points (K, 3) are given as (None: joint
    # angles): the motion must reach them in the assembly mode it tracks
    goal_pose: Array | None = None
    via_poses: Array | None = None
    # the motion limits (None: none)
    limits: Limits | None = None
    # the duration was chosen from the limits (the planner may lengthen it); False: given
    duration_from_limits: bool = False
    # the actuated joints' ranges (None: unbounded)
    joint_range: JointRange | None = None
    # the legs' link tubes, for the interference distance (None: not modelled)
    body: LegBody | None = None
    # the moving target of ``spmkit track`` (``[target]``; None: none)
    target: Any = None
    # what the file's reading changed and the plan should say (e.g. a duration that grew)
    notes: tuple[str, ...] = ()
    # the unit of the file's angles ("rad" or "deg"): messages give angles in it
    units: str = "rad"
    # constraints on the configurations (spmkit.constraints): the file's [workspace], a
    # coaxial robot's disk separation, and the user's own (spmkit.plan's ``constraints``)
    constraints: tuple[Any, ...] = ()

    @cached_property
    def planning_rate(self) -> float:
        """Planning samples per second (Hz): ``planner.rate``, raised for a fast motion so
        that no joint of the straight motion moves more than ``MAX_PLAN_JOINT_STEP``
        between two samples (within the limits on samples per motion, per window and
        per ball)."""
        o = self.options
        speed = float(np.max(self.trajectory().peaks()[0]))
        cap = min(MAX_PLAN_SAMPLES / self.duration,
                  MAX_WINDOW_SAMPLES / self.avoidance_duration,
                  MAX_SAMPLE_BALLS / (self.duration * max(1, len(self.balls))))
        return float(max(o.rate, min(speed / MAX_PLAN_JOINT_STEP, cap)))

    @cached_property
    def initial_pose(self) -> Array:
        """The pose at the start (3,): :attr:`start_pose`, or the first FK solution."""
        if self.start_pose is not None:
            return np.asarray(self.start_pose, dtype=np.float64)
        return self.robot.fk(self.start)[..., 0, :]

    def trajectory(self) -> JointTrajectory:
        """The base motion: start to goal over the duration, through the via points."""
        try:
            return base_motion(self.start, self.goal, self.duration, self.via,
                               self.via_times, self.limits, self.options.profile, self.source)
        except TrajectoryError as exc:
            raise ScenarioError(f"{self.source}: {self.via_field}: {exc}") from None

    @cached_property
    def balls(self) -> tuple[Ball, ...]:
        """The obstacles, then the singular points."""
        return tuple(self.obstacles) + tuple(self.singular_points)

    def ball_field(self, k: int) -> str:
        """The field of ball ``k`` of :attr:`balls`: ``obstacles[i]`` or ``singular_points[i]``."""
        n = len(self.obstacles)
        return f"obstacles[{k}]" if k < n else f"singular_points[{k - n}]"

    def ball_label(self, k: int) -> str:
        """Ball ``k``'s name and field, e.g. ``"camera mount (obstacles[2])"``."""
        return f"{self.balls[k].label} ({self.ball_field(k)})"

    @cached_property
    def ball_centers(self) -> Array:
        """Centres (n_balls, 3) of :attr:`balls` (rad; read-only)."""
        out = np.array([b.center for b in self.balls], dtype=np.float64).reshape(-1, 3)
        out.setflags(write=False)
        return out

    @cached_property
    def ball_radii(self) -> Array:
        """Radii (n_balls,) of :attr:`balls` (rad; read-only)."""
        out = np.array([b.radius for b in self.balls], dtype=np.float64)
        out.setflags(write=False)
        return out

    @cached_property
    def ball_index(self) -> BallIndex:
        """A k-d tree over :attr:`balls` in the options' distance metric (see
        :mod:`spmkit.planner.balls`)."""
        return BallIndex(self.ball_centers, self.ball_radii, self.options.distance)

    @property
    def moves(self) -> bool:
        """The base motion moves the joints (a start equal to the goal, without via points,
        is a tracking scenario's: nothing to plan)."""
        return bool(len(self.via)) or not np.array_equal(self.start, self.goal)

    def without_duration(self) -> Scenario | None:
        """The scenario with the duration chosen from its ``[limits]`` (as a file without
        ``motion.duration``: the shortest the base motion keeps them in, the via times
        left to spmkit), validated; None without limits or where they cannot choose one."""
        if self.limits is None:
            return None
        try:
            duration = limits_duration(self.start, self.goal, self.via, self.limits,
                                       self.robot, self.body, self.start_pose, self.source,
                                       self.via_field, self.options.profile)
            return replace(self, duration=max(duration, self.avoidance_duration),
                           via_times=None, duration_from_limits=True).validate()
        except ScenarioError:
            return None

    def with_options(self, **changes: Any) -> Scenario:
        """A copy with some planner options changed (``fk="exact"``, ``rate=50.0``, ...)."""
        return replace(self, options=replace(self.options, **changes))

    # ---------------------------------------------------------------- loading
    @classmethod
    def from_file(cls, path: str | Path, *, robot: Any = None) -> Scenario:
        """Read and validate a TOML scenario file.

        Parameters
        ----------
        path : str or path-like
            The ``.toml`` file (its angles in radians, or degrees with
            ``units = "deg"``).
        robot : RobotSpec, optional
            Its geometry replaces the file's robot (``spmkit plan --robot FILE``;
            :func:`spmkit.robots.load_spec`); the file's joint ranges, body (masses) and
            working mode stay, the spec's filling in what the file does not give.

        Returns
        -------
        Scenario
            Validated; its ``source`` is the path (errors name it).

        Raises
        ------
        ScenarioError
            The file is missing, not TOML, or any field is wrong (the message
            names the file and the field).
        """
        return cls(**read_fields(path, robot)).validate()

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<scenario>") -> Scenario:
        """Validate a scenario given as a dict (the TOML structure).

        Parameters
        ----------
        data : dict
            The scenario's tables, as :func:`tomllib.loads` gives them.
        source : str
            What error messages call it.

        Returns
        -------
        Scenario
        """
        return cls(**scenario_fields(data, source)).validate()

    def to_dict(self) -> dict[str, Any]:
        """The scenario as a TOML-shaped dict (radians)."""
        robot = {"model": self.robot.name, "working_mode": self.working_mode}
        robot |= describe(self.robot)
        if self.joint_range is not None:
            robot |= {"joint_min": self.joint_range.lower.tolist(),
                      "joint_max": self.joint_range.upper.tolist()}
        if self.body is not None:
            robot["body"] = self.body.to_dict()
        out = {
            "name": self.name, "description": self.description, "robot": robot,
            "motion": {"start": self.start.tolist(), "goal": self.goal.tolist(),
                       "duration": self.duration,
                       "avoidance_duration": self.avoidance_duration}
            | ({"via": np.asarray(self.via).tolist()} if len(self.via) else {})
            | ({"via_times": self.trajectory().via_times.tolist()}
               if len(self.via) and self.options.profile == "4-5-6-7" else {})
            | ({"start_pose": np.asarray(self.start_pose).tolist()}
               if self.start_pose is not None else {})
            | ({"goal_pose": np.asarray(self.goal_pose).tolist()}
               if self.goal_pose is not None else {})
            | ({"via_poses": np.asarray(self.via_poses).tolist()}
               if self.via_poses is not None else {}),
            "obstacles": [b.to_dict() for b in self.obstacles],
            "singular_points": [b.to_dict() for b in self.singular_points],
            "planner": self.options.to_dict(),
        }
        if self.limits is not None:
            out["limits"] = self.limits.to_dict() | {
                "duration_from_limits": self.duration_from_limits}
        if self.target is not None:
            out["target"] = self.target.to_dict()
        if self.constraints:
            out["constraints"] = [c.to_dict() for c in self.constraints]
        return out

    # ---------------------------------------------------------------- validation
    def validate(self) -> Scenario:
        """Check every field, then the geometry against the robot; returns ``self``.

        Types and ranges first (each a :class:`~spmkit.errors.ScenarioError`
        naming the field), then: start, goal and via points reachable, regular,
        inside the joint ranges, outside every ball and with the KCI and the
        interference distance asked for; given poses (``start_pose``,
        ``goal_pose``, ``via_poses``) are poses of their joints, and the motion from
        the start's assembly mode reaches them in that mode (else the message says
        which mode the pose is in).

        Raises
        ------
        ScenarioError
        """
        if self.__dict__.get("_validated") is True:
            return self
        self._check_types()
        self._check_geometry()
        object.__setattr__(self, "_validated", True)
        return self

    def _check_types(self) -> None:
        ck = Checker(self.source if isinstance(self.source, str) else "<scenario>")
        ck.text(self.source, "source")
        ck.text(self.name, "name")
        ck.text(self.description, "description")
        if not isinstance(self.robot, SphericalManipulator):
            raise ck.fail("robot", f"must be a robot model (spmkit.robots), got "
                                   f"{type(self.robot).__name__}")
        if not isinstance(self.options, PlannerOptions):
            raise ck.fail("planner", f"must be PlannerOptions, got {type(self.options).__name__}")
        ck.integer(self.working_mode, "robot.working_mode", 0, self.robot.n_working_modes - 1)
        for name in ("start", "goal"):
            object.__setattr__(self, name, ck.vector(getattr(self, name), f"motion.{name}",
                                                     max_abs=MAX_ANGLE))
        object.__setattr__(self, "duration", ck.number(self.duration, "motion.duration",
                                                       positive=True))
        if self.avoidance_duration is None:
            object.__setattr__(self, "avoidance_duration", AVOIDANCE_FRACTION * self.duration)
        object.__setattr__(self, "avoidance_duration", ck.number(
            self.avoidance_duration, "motion.avoidance_duration", positive=True))
        if not isinstance(self.notes, tuple) or not all(isinstance(n, str) for n in self.notes):
            raise ck.fail("notes", "must be a tuple of strings")
        if self.avoidance_duration > self.duration:
            raise ck.fail("motion.avoidance_duration",
                          f"({self.avoidance_duration:g} s) is longer than motion.duration "
                          f"({self.duration:g} s)")
        via = ck.matrix(self.via, self.via_field, max_rows=MAX_VIA, max_abs=MAX_ANGLE)
        object.__setattr__(self, "via", via)
        if self.via_times is not None:
            object.__setattr__(self, "via_times", self._checked_via_times(ck, len(via)))
        for name in ("start_pose", "goal_pose"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, ck.vector(v, f"motion.{name}",
                                                         max_abs=MAX_ANGLE))
        if self.via_poses is not None:
            vp = ck.matrix(self.via_poses, "motion.via_poses", max_rows=MAX_VIA,
                           max_abs=MAX_ANGLE)
            if len(vp) != len(via):
                raise ck.fail("motion.via_poses", f"{len(vp)} poses for {len(via)} via points")
            object.__setattr__(self, "via_poses", vp)
        for name, kinds in (("obstacles", "obstacle"), ("singular_points", "singular point")):
            object.__setattr__(self, name, _checked_balls(ck, getattr(self, name), name, kinds))
        if self.limits is not None and not isinstance(self.limits, Limits):
            raise ck.fail("limits", f"must be Limits, got {type(self.limits).__name__}")
        ck.boolean(self.duration_from_limits, "duration_from_limits")
        if self.duration_from_limits and self.limits is None:
            raise ck.fail("duration_from_limits", "needs limits")
        if self.joint_range is not None and not isinstance(self.joint_range, JointRange):
            raise ck.fail("robot.joint_min", f"must be a JointRange, got "
                                             f"{type(self.joint_range).__name__}")
        if self.body is not None and not isinstance(self.body, LegBody):
            raise ck.fail("robot.body", f"must be a LegBody, got {type(self.body).__name__}")
        from ..trajectory.target import Lissajous, TimedPoses

        if self.target is not None and not isinstance(self.target, TimedPoses | Lissajous):
            raise ck.fail("target", f"must be a TimedPoses or Lissajous target, got "
                                    f"{type(self.target).__name__}")
        check_profile(self.options.profile, self.limits, self.via_times, ck.source)
        ck.text(self.via_field, "via_field")
        ck.choice(self.units, "units", ("rad", "deg"))
        object.__setattr__(self, "constraints", checked_constraints(self.constraints, ck))

    def _checked_via_times(self, ck: Checker, count: int) -> Array:
        """``via_times``: one time per via point, increasing, inside the motion."""
        vt = self.via_times
        if isinstance(vt, np.ndarray):
            vt = vt.tolist() if vt.ndim == 1 else vt
        if not isinstance(vt, list | tuple) or len(vt) != count:
            n = len(vt) if isinstance(vt, list | tuple) else type(vt).__name__
            raise ck.fail("motion.via_times", f"must be a list of {count} times (one per "
                                              f"via point), got {n}")
        t = ck.vector(vt, "motion.via_times", count)
        for i, x in enumerate(t):
            if not 0.0 < x < self.duration:
                raise ck.fail(f"motion.via_times[{i}]", f"must lie inside (0, "
                              f"{self.duration:g}) s (the motion), got {x:g}")
            if i and not x > t[i - 1]:
                raise ck.fail(f"motion.via_times[{i}]", f"must be later than via_times["
                              f"{i - 1}] = {t[i - 1]:g} s, got {x:g}")
        return t

    def _check_geometry(self) -> None:
        where = self.source
        via = self.via
        points = np.vstack([self.start, via, self.goal])
        same = np.flatnonzero(np.linalg.norm(np.diff(points, axis=0), axis=1) == 0)
        if len(via) and len(same):
            k = min(int(same[0]), len(via) - 1)
            raise ScenarioError(f"{where}: {self.via_field}[{k}]: equals its neighbour (a via "
                                f"point must move the joints)")
        travel = self.trajectory().speed_bound() * self.duration
        if not travel <= MAX_JOINT_TRAVEL:
            raise ScenarioError(
                f"{where}: {self.via_field if len(via) else 'motion'}: the base motion would "
                f"move the joints at up to {travel / self.duration:.3g} rad/s "
                f"({travel:.3g} rad of travel bound, more than the verifiable "
                f"{MAX_JOINT_TRAVEL:.0e}; via times too close together?)")
        o = self.options
        samples = self.duration * max(o.rate, EXPORT_RATE)
        if not samples <= MAX_PLAN_SAMPLES:
            raise ScenarioError(
                f"{where}: motion.duration x planner.rate: {self.duration:.6g} s x "
                f"{max(o.rate, EXPORT_RATE):.6g} Hz = {samples:.3g} samples, more than the "
                f"limit of {MAX_PLAN_SAMPLES:.0e} (shorten the motion or lower the rate)")
        window = self.avoidance_duration * o.rate
        if not window <= MAX_WINDOW_SAMPLES:
            raise ScenarioError(
                f"{where}: motion.avoidance_duration x planner.rate: {window:.3g} samples in "
                f"one detour window, more than the limit of {MAX_WINDOW_SAMPLES}")
        if samples * len(self.balls) > MAX_SAMPLE_BALLS:
            raise ScenarioError(
                f"{where}: obstacles: {len(self.balls)} balls x {samples:.3g} samples is more "
                f"than the planner's limit of {MAX_SAMPLE_BALLS:.0e} (lower planner.rate)")
        labelled = [("motion.start", self.start, self.start_pose, "motion.start_pose"),
                    ("motion.goal", self.goal, self.goal_pose, "motion.goal_pose"),
                    *((f"{self.via_field}[{k}]", v,
                       None if self.via_poses is None else self.via_poses[k],
                       f"motion.via_poses[{k}]") for k, v in enumerate(via))]
        for label, theta, given, pose_field in labelled:
            self._check_point(label, theta, given, pose_field)
        self._check_reached()

    def _check_point(self, label: str, theta: Array, given: Array | None,
                     pose_field: str) -> Array:
        """One of start, goal, via points: its pose (3,), checked against every constraint."""
        where, robot, o = self.source, self.robot, self.options
        if self.joint_range is not None:
            m = self.joint_range.margins(theta)
            if (m < 0).any():
                j = int(np.argmin(m))
                lo, hi = self.joint_range.lower[j], self.joint_range.upper[j]
                raise ScenarioError(
                    f"{where}: {label}: joint {j + 1} is {self._angle(theta[j])}, outside its "
                    f"range [{self._angle(lo, False)}, {self._angle(hi, False)}] {self.units} "
                    "(robot.joint_min / joint_max)")
        try:
            sols = np.asarray(robot.fk(theta)).reshape(-1, 3)
        except SpmkitError as exc:
            raise ScenarioError(f"{where}: {label}: {exc}") from None
        sols = sols[np.isfinite(sols).all(-1)]
        if not len(sols):
            raise ScenarioError(f"{where}: {label}: the forward kinematics has no regular "
                                "solution there")
        if given is not None:
            from ..rotations import geodesic_distance

            gap = geodesic_distance(sols, given)
            if not gap.min() <= POSE_TOL:
                raise ScenarioError(f"{where}: {pose_field} is {gap.min():.3g} rad from every "
                                    f"assembly mode of {label} (not its pose)")
            pose = np.asarray(given, dtype=np.float64)
        else:
            pose = sols[0]
        kci = float(robot.kci(pose, self.working_mode, on_invalid="nan"))
        if not np.isfinite(kci) or float(robot.distance_to_singularity(pose)) < 1e-6 or (
                kci < 1e-9):
            raise ScenarioError(f"{where}: {label}: the pose is singular")
        if o.min_kci is not None and kci < o.min_kci:
            raise ScenarioError(f"{where}: {label}: KCI {kci:.4g} is below "
                                f"planner.min_kci = {o.min_kci}")
        if len(self.balls):
            from ..metrics import center_distances

            d = center_distances(pose, self.ball_centers, o.distance)
            inside = np.flatnonzero(d < self.ball_radii + o.clearance)
            if len(inside):
                k = int(inside[np.argmin((d - self.ball_radii)[inside])])
                ball = self.balls[k]
                raise ScenarioError(
                    f"{where}: {label}: the pose lies inside {self.ball_field(k)} "
                    f"({ball.label}: distance {self._angle(d[k], False, 4)} < radius "
                    f"{self._angle(ball.radius, not o.clearance, 4)}"
                    f"{' + clearance ' + self._angle(o.clearance, True, 4) if o.clearance else ''}"
                    ")")
        self._check_constraints(label, theta, pose)
        if self.body is not None:
            d_int = self.body.interference_distance(robot, pose, self.working_mode,
                                                    on_invalid="nan")
            if not d_int >= o.interference_clearance:
                raise ScenarioError(
                    f"{where}: {label}: the legs interfere (interference distance "
                    f"{float(d_int):.4g} < planner.interference_clearance = "
                    f"{o.interference_clearance:g} {self.body.unit})".replace(" )", ")"))
        return pose

    def _check_constraints(self, label: str, theta: Array, pose: Array) -> None:
        """The configuration (joints and pose) keeps every constraint of the scenario."""
        from ..constraints import margins_of
        from ..rotations import euler_to_matrix

        for c in self.constraints:
            bound = c.for_robot(self.robot)
            m = margins_of(bound, theta[None], euler_to_matrix(pose[None]))[0]
            if not (m >= 0).all():
                k = int(np.argmin(m))
                raise ScenarioError(f"{self.source}: {label}: breaks "
                                    f"{bound.labels(len(m))[k]} (margin {m[k]:.4g} "
                                    f"{bound.unit})".replace(" )", ")"))

    def _angle(self, x: float, unit: bool = True, digits: int = 6) -> str:
        """An angle (rad) as messages give it: in the file's unit (with it, ``unit``)."""
        value = math.degrees(x) if self.units == "deg" else x
        return f"{value:.{digits}g}" + (f" {self.units}" if unit else "")

    def _check_reached(self) -> None:
        """The motion from the start pose, tracked, reaches the given goal and via poses."""
        given = [(1, "motion.goal_pose", self.goal_pose)]
        if self.via_poses is not None:
            given += [(2 + k, f"motion.via_poses[{k}]", p) for k, p in enumerate(self.via_poses)]
        if all(p is None for _, _, p in given):
            return
        traj = self.trajectory()
        knots = np.r_[traj.via_times, traj.end_time]  # via points, then the goal
        step = 0.02 / max(traj.speed_bound(), 1e-9)  # at most 0.02 rad of joint motion
        n = int(min(max(np.ceil(traj.duration / step), 50), 200_000))
        t = np.unique(np.r_[np.linspace(traj.t0, traj.end_time, n + 1), knots])
        try:
            tracked = self.robot.fk_path(traj.at(t), self.initial_pose)
        except SpmkitError:
            return  # the base motion crosses a singularity: the planner's detours decide
        at = np.searchsorted(t, knots)
        reached = dict(zip([*range(2, 2 + len(traj.via_times)), 1], tracked[at], strict=True))
        from ..rotations import geodesic_distance

        for idx, label, pose in given:
            if pose is None:
                continue
            arrive = reached[idx]
            gap = float(geodesic_distance(arrive, pose))
            if gap > POSE_TOL:
                theta = traj.at(knots[idx - 2] if idx >= 2 else traj.end_time)
                raise ScenarioError(
                    f"{self.source}: {label}: the motion from the start's assembly mode "
                    f"arrives at {_deg(arrive)} deg ({_mode_name(self.robot, theta, arrive)}), "
                    f"{gap:.3g} rad from the pose given ({_mode_name(self.robot, theta, pose)}"
                    "): give the pose of the mode the robot arrives in, or a start_pose in "
                    "the given pose's mode")


#: the keys of the built-in path constraints: a constraint of the scenario may not take one
BUILT_IN_KEYS = ("balls", "kci", "joint_range", "interference")


def _checked_balls(ck: Checker, items: Any, name: str, kind: str) -> tuple[Ball, ...]:
    """A scenario's obstacles or singular points: a tuple of at most :data:`MAX_BALLS`
    Ball of ``kind``."""
    if isinstance(items, str | bytes | dict) or not isinstance(items, tuple | list):
        raise ck.fail(name, f"must be a tuple of Ball, got {type(items).__name__}")
    if len(items) > MAX_BALLS:
        raise ck.fail(name, f"{len(items)} balls, more than the limit of {MAX_BALLS}")
    for k, b in enumerate(items):
        if not isinstance(b, Ball):
            raise ck.fail(f"{name}[{k}]", f"must be a Ball, got {type(b).__name__}")
        if b.kind != kind:
            raise ck.fail(f"{name}[{k}]", f"is a {b.kind!r} ball among the {name}")
    return tuple(items)


def checked_constraints(items: Any, ck: Checker) -> tuple[Any, ...]:
    """A scenario's :class:`~spmkit.constraints.Constraint` objects, checked: a tuple of
    constraints with distinct names that are not the built-in constraints' keys."""
    from ..constraints import check_constraint
    from ..errors import InvalidInputError

    if isinstance(items, str | bytes | dict) or not isinstance(items, tuple | list):
        raise ck.fail("constraints", f"must be a list of spmkit.constraints.Constraint, got "
                                     f"{type(items).__name__}")
    seen: set[str] = set()
    for k, c in enumerate(items):
        try:
            check_constraint(c, f"constraints[{k}]")
        except InvalidInputError as exc:
            raise ck.fail(f"constraints[{k}]", str(exc).split(": ", 1)[-1]) from None
        if c.name in seen or c.name in BUILT_IN_KEYS:
            raise ck.fail(f"constraints[{k}]", f"the name {c.name!r} is taken (by another "
                          "constraint or a built-in one): constraints need distinct names")
        seen.add(c.name)
    return tuple(items)


def _deg(pose: Array) -> str:
    return "[" + ", ".join(f"{x:.6g}" for x in np.rad2deg(pose)) + "]"


def _mode_name(robot: SphericalManipulator, theta: Array, pose: Array) -> str:
    """``"assembly mode 2 of 6"``: the index of ``pose`` among ``robot.fk(theta)``."""
    from ..rotations import geodesic_distance

    sols = np.asarray(robot.fk(theta, on_invalid="nan")).reshape(-1, 3)
    ok = np.isfinite(sols).all(-1)
    d = np.where(ok, geodesic_distance(np.nan_to_num(sols), pose), np.inf)
    k = int(np.argmin(d))
    return f"assembly mode {k} of {int(ok.sum())}" if d[k] <= POSE_TOL else "no assembly mode"
