"""Planning scenarios: start and goal, timing, obstacles and singular points, options.

A scenario file is TOML (see ``examples/paper_scenario.toml``)::

    [robot]
    model = "agile-eye"
    working_mode = 0

    [motion]
    start = [1.3206, -0.0337, -1.1890]   # joint angles; or start_pose = [phi, theta, psi]
    goal  = [1.3461, -0.1918, -0.3439]   # or goal_pose
    duration = 4.0                       # T (s); or omit it and give [limits]
    avoidance_duration = 1.0             # T* (s)
    via_poses = [[0.1, 0.2, 0.3]]        # optional: poses passed through (or via = joints)
    via_times = [2.0]                    # optional: their times (s); default by distance

    [[obstacles]]                        # balls in Euler space (phi, theta, psi)
    center = [-0.95, 1.15, 0.60]
    radius = 0.05

    [[singular_points]]                  # points to keep away from, same form
    center = [-1.5708, 1.3, 0.0]
    radius = 0.05

    [planner]
    fk = "neural"                        # "neural", "network" or "exact"
    min_kci = 0.02
    clearance = 0.0

Angles are radians unless ``units = "deg"`` at the top level.  Every problem is
reported with the file, the field and what is wrong.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .. import robots
from ..errors import ScenarioError, SpmkitError, TrajectoryError
from ..robots import AgileEye
from ..robots.base import SphericalManipulator
from ..trajectory.joint import JointTrajectory, minimum_duration
from ..trajectory.via import default_via_times, via_minimum_duration
from .balls import BallIndex

__all__ = ["Ball", "PlannerOptions", "Scenario", "ball_distance", "center_distances",
           "pose_distance"]

Array = NDArray[np.float64]
FKChoice = Literal["neural", "network", "exact"]
DistanceChoice = Literal["euler", "geodesic"]
ObjectiveChoice = Literal["length", "three-segment"]
ScalingChoice = Literal["paper", "absolute"]

#: Most planning samples (duration x max(rate, EXPORT_RATE)) a scenario may ask for.
MAX_PLAN_SAMPLES = 1_000_000
#: Most samples in one detour window (avoidance_duration x rate): the screen evaluates
#: 481 candidate paths of that many samples at once.
MAX_WINDOW_SAMPLES = 20_000
#: Most (planning samples x balls): the planner holds one margin per sample and ball.
MAX_SAMPLE_BALLS = 50_000_000
#: The rate (Hz) of the exported trajectory files when the planning rate is lower.
EXPORT_RATE = 100.0
#: Largest absolute angle (rad) accepted for joint angles and poses of a scenario.
MAX_ANGLE = 1000.0
_TWO_PI = 2.0 * np.pi

#: The robot models a scenario may name (those of :data:`spmkit.robots.MODELS` that the
#: planner supports).
PLANNER_MODELS: tuple[str, ...] = robots.MODELS

#: The choices of the planner's string options (shared by the TOML parser and the CLI).
CHOICES: dict[str, tuple[str, ...]] = {
    "fk": ("neural", "network", "exact"),
    "model": ("best", "levenberg-marquardt", "paper"),
    "distance": ("euler", "geodesic"),
    "objective": ("length", "three-segment"),
    "scaling": ("paper", "absolute"),
}

_TOP = {"name", "description", "units", "robot", "motion", "obstacles", "singular_points",
        "planner", "limits"}
_ROBOT = {"model", "working_mode", "alpha1", "alpha2", "beta", "gamma"}
_GEOMETRY = ("alpha1", "alpha2", "beta", "gamma")
_MOTION = {"start", "goal", "start_pose", "goal_pose", "duration", "avoidance_duration",
           "via", "via_poses", "via_times"}
MAX_VIA = 100  # via points in one motion
#: rad: the largest joint travel bound (speed bound x duration) the verification can check
MAX_JOINT_TRAVEL = 1e4
_BALL = {"center", "radius", "name"}
_LIMITS = {"max_velocity", "max_acceleration", "max_jerk"}
_PLANNER = {"fk", "model", "min_kci", "clearance", "distance", "objective", "scaling",
            "rate", "max_weight", "amplitudes", "kci_length_tolerance", "max_iterations",
            "max_backtracks", "model_file"}


@dataclass(frozen=True)
class Ball:
    """A ball in Euler space: an obstacle, or a singular point to keep ``radius`` away from."""

    center: tuple[float, float, float]
    radius: float
    name: str = ""
    kind: Literal["obstacle", "singular point"] = "obstacle"

    @property
    def label(self) -> str:
        """The ball's name, or its kind when it has none."""
        return self.name or self.kind

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: name, kind, center (3 floats, rad) and radius (rad)."""
        return {"name": self.name, "kind": self.kind, "center": list(self.center),
                "radius": self.radius}


@dataclass(frozen=True)
class PlannerOptions:
    """Options of the planner (see ``docs/method.md`` for each)."""

    fk: FKChoice = "neural"
    model: str = "best"
    min_kci: float | None = None
    clearance: float = 0.0
    distance: DistanceChoice = "euler"
    objective: ObjectiveChoice = "length"
    scaling: ScalingChoice = "paper"
    rate: float = 100.0
    max_weight: float | None = None
    amplitudes: tuple[float, ...] | None = None
    kci_length_tolerance: float = 0.10
    max_iterations: int = 12
    max_backtracks: int = 16
    # a model file (:meth:`NeuralFK.save`) for ``fk = "neural"``/``"network"`` instead of
    # the shipped ``model``: needed for any robot but the Agile Eye; its geometry is checked
    model_file: str | None = None

    def __post_init__(self) -> None:
        for name, options in CHOICES.items():
            if getattr(self, name) not in options:
                raise ScenarioError(f"planner.{name}: must be one of "
                                    f"{', '.join(map(repr, options))}, got {getattr(self, name)!r}")
        for name, least in (("rate", 0.0), ("max_weight", 0.0), ("kci_length_tolerance", None)):
            v = getattr(self, name)
            if v is None and name == "max_weight":
                continue
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and (v > least if least is not None else v >= 0)):
                bound = f"> {least:g}" if least is not None else ">= 0"
                raise ScenarioError(f"planner.{name}: must be a finite number {bound}, got {v!r}")
        if self.min_kci is not None and not (isinstance(self.min_kci, int | float)
                                             and 0 <= self.min_kci < 1):
            raise ScenarioError(f"planner.min_kci: must be in [0, 1), got {self.min_kci!r}")
        if not (isinstance(self.clearance, int | float) and math.isfinite(self.clearance)
                and self.clearance >= 0):
            raise ScenarioError(f"planner.clearance: must be >= 0, got {self.clearance!r}")

    def weight_bound(self) -> float:
        """Bound on the absolute weights alpha, beta, gamma (0.1 paper scaling, 1 absolute)."""
        if self.max_weight is not None:
            return self.max_weight
        return 0.1 if self.scaling == "paper" else 1.0

    def amplitude_schedule(self) -> tuple[float, ...]:
        """The values of L tried in turn, from the smallest (the paper starts at L = 0)."""
        if self.amplitudes is not None:
            return self.amplitudes
        if self.scaling == "paper":
            return (10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0)
        return (0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0, 1.5)

    def to_dict(self) -> dict[str, Any]:
        """Every option as a JSON-serialisable dict (the amplitude schedule resolved)."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["amplitudes"] = list(self.amplitude_schedule())
        d["max_weight"] = self.weight_bound()
        return d


@dataclass(frozen=True)
class Scenario:
    """A validated planning problem (all angles in radians).

    Build it with :meth:`from_file` / :meth:`from_dict` (validated), or
    directly and then call :meth:`validate`.
    """

    start: Array
    goal: Array
    duration: float
    avoidance_duration: float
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
    # the pose (3,) the goal is given as (None: joint angles), for validation only
    goal_pose: Array | None = None

    @cached_property
    def initial_pose(self) -> Array:
        """The pose at the start (3,): :attr:`start_pose`, or the first FK solution."""
        if self.start_pose is not None:
            return np.asarray(self.start_pose, dtype=np.float64)
        return self.robot.fk(self.start)[..., 0, :]

    def trajectory(self) -> JointTrajectory:
        """The base motion: start to goal over the duration, through the via points."""
        try:
            return JointTrajectory(self.start, self.goal, self.duration, via=self.via,
                                   via_times=self.via_times)
        except TrajectoryError as exc:
            raise ScenarioError(f"{self.source}: {self.via_field}: {exc}") from None

    @cached_property
    def balls(self) -> tuple[Ball, ...]:
        """The obstacles, then the singular points."""
        return self.obstacles + self.singular_points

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
        """A k-d tree over :attr:`balls` in the options' distance metric (see :mod:`.balls`)."""
        return BallIndex(self.ball_centers, self.ball_radii, self.options.distance)

    def with_options(self, **changes: Any) -> Scenario:
        """A copy with some planner options changed (``fk="exact"``, ``rate=50.0``, ...)."""
        return replace(self, options=replace(self.options, **changes))

    # ---------------------------------------------------------------- loading
    @classmethod
    def from_file(cls, path: str | Path) -> Scenario:
        """Read and validate a TOML scenario file.

        Parameters
        ----------
        path : str or path-like
            The ``.toml`` file (its angles in radians, or degrees with
            ``units = "deg"``).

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
        p = Path(path)
        if not p.is_file():
            raise ScenarioError(f"{p}: no such scenario file")
        try:
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"{p}: not valid TOML ({exc})") from None
        except RecursionError:
            raise ScenarioError(f"{p}: not valid TOML (nested too deeply)") from None
        return cls.from_dict(data, source=str(p))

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
        return _Parser(source).parse(data)

    def to_dict(self) -> dict[str, Any]:
        """The scenario as a TOML-shaped dict (radians)."""
        return {
            "name": self.name, "description": self.description,
            "robot": {"model": self.robot.name, "working_mode": self.working_mode}
            | {k: float(getattr(self.robot, k)) for k in _GEOMETRY if hasattr(self.robot, k)},
            "motion": {"start": self.start.tolist(), "goal": self.goal.tolist(),
                       "duration": self.duration,
                       "avoidance_duration": self.avoidance_duration}
            | ({"via": np.asarray(self.via).tolist(),
                "via_times": self.trajectory().via_times.tolist()} if len(self.via) else {}),
            "obstacles": [b.to_dict() for b in self.obstacles],
            "singular_points": [b.to_dict() for b in self.singular_points],
            "planner": self.options.to_dict(),
        }

    def validate(self) -> Scenario:
        """Check geometry against the robot: start and goal free, regular, reachable."""
        where = self.source
        via = np.asarray(self.via, dtype=np.float64).reshape(-1, 3)
        if len(via) > MAX_VIA:
            raise ScenarioError(f"{where}: {self.via_field}: {len(via)} via points, more than "
                                f"the limit of {MAX_VIA}")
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
        if self.start_pose is not None:
            sols = self.robot.fk(self.start)
            sols = np.asarray(sols).reshape(-1, 3)
            sols = sols[np.isfinite(sols).all(-1)]
            from ..rotations import geodesic_distance

            gap = (float(geodesic_distance(sols, self.start_pose).min()) if len(sols)
                   else np.inf)
            if not gap <= 1e-6:
                raise ScenarioError(f"{where}: motion.start_pose is {gap:.3g} rad from every "
                                    f"assembly mode of motion.start (not its pose)")
        labelled = [("motion.start", self.start), ("motion.goal", self.goal),
                    *((f"{self.via_field}[{k}]", v) for k, v in enumerate(via))]
        if (not isinstance(self.robot, AgileEye) and self.options.fk != "exact"
                and self.options.model_file is None):
            raise ScenarioError(f"{where}: planner.fk: {self.options.fk!r} needs a network "
                                f"trained for this robot (planner.model_file; the shipped ones "
                                f"are the Agile Eye's), or fk = \"exact\"")
        given = {"motion.start": self.start_pose, "motion.goal": self.goal_pose}
        for label, theta in labelled:
            try:
                pose = self.robot.fk(theta)[..., 0, :]
            except SpmkitError as exc:
                raise ScenarioError(f"{where}: {label}: {exc}") from None
            if given.get(label) is not None:
                pose = np.asarray(given[label], dtype=np.float64)
            if not np.isfinite(pose).all():
                raise ScenarioError(f"{where}: {label}: the forward kinematics has no regular "
                                    "solution there")
            kci = float(self.robot.kci(pose, self.working_mode))
            if float(self.robot.distance_to_singularity(pose)) < 1e-6 or kci < 1e-9:
                raise ScenarioError(f"{where}: {label}: the pose is singular")
            if self.options.min_kci is not None and kci < self.options.min_kci:
                raise ScenarioError(f"{where}: {label}: KCI {kci:.4g} is below "
                                    f"planner.min_kci = {self.options.min_kci}")
            for k, ball in enumerate(self.balls):
                d = ball_distance(pose, ball, self.options.distance)
                if d < ball.radius + self.options.clearance:
                    kind = "obstacles" if ball.kind == "obstacle" else "singular_points"
                    idx = k if ball.kind == "obstacle" else k - len(self.obstacles)
                    raise ScenarioError(
                        f"{where}: {label}: the pose lies inside {kind}[{idx}] "
                        f"({ball.label}: distance {d:.4g} < radius {ball.radius:.4g}"
                        f"{' + clearance' if self.options.clearance else ''})")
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
        if self.avoidance_duration > self.duration:
            raise ScenarioError(f"{where}: motion.avoidance_duration ({self.avoidance_duration}"
                                f" s) is longer than motion.duration ({self.duration} s)")
        return self


def _wrapped_norm(diff: Array) -> Array:
    """The 2-norm (...,) of Euler-angle differences (..., 3) wrapped to [-pi, pi] (in place;
    the same norm as with :func:`~spmkit.rotations.wrap_angle`, without its half-open fix)."""
    diff -= _TWO_PI * np.round(diff * (1.0 / _TWO_PI))
    return np.sqrt(np.einsum("...i,...i->...", diff, diff))


def center_distances(poses: Array, centers: Array, metric: DistanceChoice) -> Array:
    """Distances (rad, (..., n_centers)) from poses (..., 3) to centers (n_centers, 3).

    Parameters
    ----------
    poses : ndarray, shape (..., 3)
        ZYX Euler poses (rad).
    centers : ndarray, shape (n_centers, 3)
        Ball centres (rad).
    metric : {"euler", "geodesic"}
        ``"euler"``: the 2-norm of the wrapped difference of ZYX Euler angles
        (the paper's); ``"geodesic"``: the rotation angle between the
        orientations.

    Returns
    -------
    ndarray, shape (..., n_centers)
    """
    p = np.asarray(poses, dtype=np.float64)[..., None, :]
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    if metric == "euler":
        return _wrapped_norm(p - c)
    from ..rotations import geodesic_distance

    return geodesic_distance(p, c)


def pose_distance(a: Array, b: Array, metric: DistanceChoice) -> Array:
    """Distances (rad) between poses in the metric of the balls.

    Parameters
    ----------
    a, b : ndarray, shape (..., 3)
        ZYX Euler poses (rad), broadcast against each other.
    metric : {"euler", "geodesic"}
        See :func:`center_distances`.

    Returns
    -------
    ndarray, shape (...)
    """
    if metric == "euler":
        return _wrapped_norm(np.asarray(b, dtype=np.float64) - a)
    from ..rotations import geodesic_distance

    return geodesic_distance(a, b)


def ball_distance(pose: Array, ball: Ball, metric: DistanceChoice) -> Array:
    """Distance (rad) from poses to a ball's center, in Euler space or geodesic.

    Parameters
    ----------
    pose : ndarray, shape (..., 3)
        ZYX Euler poses (rad).
    ball : Ball
    metric : {"euler", "geodesic"}
        See :func:`center_distances`.

    Returns
    -------
    ndarray, shape (...)
    """
    return center_distances(pose, np.array(ball.center), metric)[..., 0]


class _Parser:
    """Validation of the TOML structure, with file/field/problem messages."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.scale = 1.0

    def fail(self, fld: str, msg: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {fld}: {msg}")

    def table(self, data: Any, fld: str, allowed: set[str]) -> dict[str, Any]:
        if not isinstance(data, dict):
            raise self.fail(fld, f"must be a table, got {type(data).__name__}")
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise self.fail(f"{fld}.{unknown[0]}" if fld else unknown[0],
                            f"unknown key (allowed: {', '.join(sorted(allowed))})")
        return data

    def number(self, v: Any, fld: str, *, positive: bool = False, nonneg: bool = False,
               angle: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(fld, f"must be a number, got {v!r}")
        x = float(v)
        if not math.isfinite(x):
            raise self.fail(fld, f"must be finite, got {x}")
        if positive and x <= 0:
            raise self.fail(fld, f"must be > 0, got {x}")
        if nonneg and x < 0:
            raise self.fail(fld, f"must be >= 0, got {x}")
        return x * self.scale if angle else x

    def vector(self, v: Any, fld: str) -> Array:
        if not isinstance(v, list) or len(v) != 3:
            n = len(v) if isinstance(v, list) else type(v).__name__
            raise self.fail(fld, f"must be a list of 3 numbers, got {n}")
        out = np.array([self.number(x, f"{fld}[{i}]", angle=True) for i, x in enumerate(v)])
        big = np.flatnonzero(np.abs(out) > MAX_ANGLE)
        if big.size:
            raise self.fail(f"{fld}[{big[0]}]", f"must be within +-{MAX_ANGLE:g} rad, got "
                                                f"{out[big[0]]:.6g} rad")
        return out

    def choice(self, v: Any, fld: str, options: tuple[str, ...]) -> str:
        if v not in options:
            raise self.fail(fld, f"must be one of {', '.join(map(repr, options))}, got {v!r}")
        return str(v)

    def balls(self, items: Any, fld: str, kind: str) -> tuple[Ball, ...]:
        if not isinstance(items, list):
            raise self.fail(fld, "must be an array of tables ([[...]])")
        out = []
        for k, item in enumerate(items):
            f = f"{fld}[{k}]"
            t = self.table(item, f, _BALL)
            for req in ("center", "radius"):
                if req not in t:
                    raise self.fail(f"{f}.{req}", "is missing")
            name = t.get("name", "")
            if not isinstance(name, str):
                raise self.fail(f"{f}.name", "must be a string")
            r = self.number(t["radius"], f"{f}.radius", angle=True)
            if r < 0:
                raise self.fail(f"{f}.radius", f"must be >= 0, got {r}")
            out.append(Ball(tuple(self.vector(t["center"], f"{f}.center")), r,
                            name or f"{kind} {k + 1}", kind))  # type: ignore[arg-type]
        return tuple(out)

    def parse(self, data: dict[str, Any]) -> Scenario:
        top = self.table(data, "", _TOP)
        units = top.get("units", "rad")
        self.choice(units, "units", ("rad", "deg"))
        self.scale = np.pi / 180 if units == "deg" else 1.0
        robot_t = self.table(top.get("robot", {}), "robot", _ROBOT)
        # the planner needs fk_path (assembly-mode tracking), which only the Agile Eye has
        name = self.choice(robot_t.get("model", AgileEye.name), "robot.model", PLANNER_MODELS)
        geometry = {k: self.number(robot_t[k], f"robot.{k}", angle=True)
                    for k in _GEOMETRY if k in robot_t}
        try:
            robot = robots.get(name, **geometry)
        except SpmkitError as exc:
            raise self.fail("robot", str(exc)) from None
        mode = robot_t.get("working_mode", 0)
        top_mode = robot.n_working_modes - 1
        if isinstance(mode, bool) or not isinstance(mode, int) or not 0 <= mode <= top_mode:
            raise self.fail("robot.working_mode",
                            f"must be an integer in 0..{top_mode}, got {mode!r}")
        if "motion" not in top:
            raise self.fail("motion", "is missing")
        motion = self.table(top["motion"], "motion", _MOTION)
        ends, given = {}, {}
        for end in ("start", "goal"):
            joint, pose = end in motion, f"{end}_pose" in motion
            if joint == pose:
                raise self.fail(f"motion.{end}", f"give exactly one of {end} (joint angles) "
                                                 f"or {end}_pose (Euler angles)")
            if joint:
                ends[end] = self.vector(motion[end], f"motion.{end}")
            else:
                e = self.vector(motion[f"{end}_pose"], f"motion.{end}_pose")
                given[end] = e
                try:
                    ends[end] = robot.ik(e, mode)
                except SpmkitError as exc:
                    raise self.fail(f"motion.{end}_pose", str(exc)) from None
        via_field, via = self.via_points(motion, robot, mode)
        if "avoidance_duration" not in motion:
            raise self.fail("motion.avoidance_duration", "is missing")
        t_star = self.number(motion["avoidance_duration"], "motion.avoidance_duration",
                             positive=True)
        if "duration" in motion:
            if "limits" in top:
                raise self.fail("limits", "give either motion.duration or [limits], not both")
            duration = self.number(motion["duration"], "motion.duration", positive=True)
        elif "limits" in top:
            lim = self.table(top["limits"], "limits", _LIMITS)
            vals = {}
            for k in sorted(_LIMITS):
                if k not in lim:
                    raise self.fail(f"limits.{k}", "is missing")
                vals[k] = self.number(lim[k], f"limits.{k}", positive=True, angle=True)
            if "via_times" in motion:
                raise self.fail("motion.via_times", "give it with motion.duration; with "
                                "[limits], spmkit chooses the via times")
            if len(via):
                points = np.vstack([ends["start"], via, ends["goal"]])
                try:
                    frac = np.r_[0.0, default_via_times(points, 0.0, 1.0), 1.0]
                    duration = via_minimum_duration(points, frac, vals["max_velocity"],
                                                    vals["max_acceleration"], vals["max_jerk"])
                except TrajectoryError as exc:
                    raise self.fail(via_field, str(exc)) from None
            else:
                duration = minimum_duration(ends["start"], ends["goal"], vals["max_velocity"],
                                            vals["max_acceleration"], vals["max_jerk"])
            if duration <= 0:
                raise self.fail("motion", "start and goal are equal: nothing to plan")
        else:
            raise self.fail("motion.duration", "is missing (or give a [limits] table)")
        popts = self.table(top.get("planner", {}), "planner", _PLANNER)
        kw: dict[str, Any] = {}
        for key, options in CHOICES.items():
            if key in popts:
                kw[key] = self.choice(popts[key], f"planner.{key}", options)
        if "model_file" in popts:
            mf = popts["model_file"]
            if not isinstance(mf, str) or not mf:
                raise self.fail("planner.model_file", "must be a file name (a string)")
            base = Path(self.source).parent if self.source != "<scenario>" else Path(".")
            path = (base / mf) if not Path(mf).is_absolute() else Path(mf)
            if not path.is_file():
                raise self.fail("planner.model_file", f"no such model file: {path}")
            kw["model_file"] = str(path)
            kw.setdefault("fk", "neural")
        if name != AgileEye.name and "fk" not in kw:
            kw["fk"] = "exact"  # the shipped networks are the Agile Eye's
        if "min_kci" in popts:
            v = self.number(popts["min_kci"], "planner.min_kci", nonneg=True)
            if v >= 1:
                raise self.fail("planner.min_kci", f"must be < 1, got {v}")
            kw["min_kci"] = v
        if "clearance" in popts:
            kw["clearance"] = self.number(popts["clearance"], "planner.clearance", nonneg=True,
                                          angle=True)
        for key in ("rate", "max_weight"):
            if key in popts:
                kw[key] = self.number(popts[key], f"planner.{key}", positive=True)
        if "kci_length_tolerance" in popts:
            kw["kci_length_tolerance"] = self.number(popts["kci_length_tolerance"],
                                                     "planner.kci_length_tolerance", nonneg=True)
        for key, least in (("max_iterations", 1), ("max_backtracks", 0)):
            if key in popts:
                v = popts[key]
                if isinstance(v, bool) or not isinstance(v, int) or v < least:
                    raise self.fail(f"planner.{key}", f"must be an integer >= {least}, got {v!r}")
                kw[key] = v
        if "amplitudes" in popts:
            a = popts["amplitudes"]
            if not isinstance(a, list) or not a:
                raise self.fail("planner.amplitudes", "must be a non-empty list of numbers")
            kw["amplitudes"] = tuple(sorted(self.number(x, f"planner.amplitudes[{i}]",
                                                        positive=True) for i, x in enumerate(a)))
        for key in ("name", "description"):
            if key in top and not isinstance(top[key], str):
                raise self.fail(key, "must be a string")
        scenario = Scenario(
            start=ends["start"], goal=ends["goal"], duration=duration,
            avoidance_duration=t_star,
            obstacles=self.balls(top.get("obstacles", []), "obstacles", "obstacle"),
            singular_points=self.balls(top.get("singular_points", []), "singular_points",
                                       "singular point"),
            working_mode=mode, options=PlannerOptions(**kw), robot=robot,
            name=top.get("name", ""), description=top.get("description", ""),
            source=self.source, via=via, via_field=via_field,
            start_pose=given.get("start"), goal_pose=given.get("goal"),
            via_times=self.times(motion["via_times"], len(via), duration)
            if "via_times" in motion else None)
        return scenario.validate()

    def via_points(self, motion: dict[str, Any], robot: SphericalManipulator, mode: int
                   ) -> tuple[str, Array]:
        """The via points as joint angles (K, 3), and the field that gave them."""
        if "via" in motion and "via_poses" in motion:
            raise self.fail("motion.via", "give via (joint angles) or via_poses (Euler "
                                          "angles), not both")
        key = "via_poses" if "via_poses" in motion else "via"
        fld = f"motion.{key}"
        items = motion.get(key, [])
        if not isinstance(items, list):
            raise self.fail(fld, "must be a list of [a, b, c] lists")
        if len(items) > MAX_VIA:
            raise self.fail(fld, f"{len(items)} via points, more than the limit of {MAX_VIA}")
        out = np.empty((len(items), 3))
        for k, item in enumerate(items):
            v = self.vector(item, f"{fld}[{k}]")
            if key == "via_poses":
                try:
                    v = robot.ik(v, mode)
                except SpmkitError as exc:
                    raise self.fail(f"{fld}[{k}]", str(exc)) from None
            out[k] = v
        if "via_times" in motion and not len(items):
            raise self.fail("motion.via_times", "given without via or via_poses")
        return fld, out

    def times(self, v: Any, count: int, duration: float) -> Array:
        """``motion.via_times``: ``count`` strictly increasing times inside (0, duration)."""
        if not isinstance(v, list) or len(v) != count:
            n = len(v) if isinstance(v, list) else type(v).__name__
            raise self.fail("motion.via_times", f"must be a list of {count} times (one per "
                                                f"via point), got {n}")
        t = np.array([self.number(x, f"motion.via_times[{i}]") for i, x in enumerate(v)])
        for i, x in enumerate(t):
            if not 0.0 < x < duration:
                raise self.fail(f"motion.via_times[{i}]", f"must lie inside (0, {duration:g}) "
                                                          f"s (the motion), got {x:g}")
            if i and not x > t[i - 1]:
                raise self.fail(f"motion.via_times[{i}]", f"must be later than via_times[{i - 1}]"
                                                          f" = {t[i - 1]:g} s, got {x:g}")
        return t
