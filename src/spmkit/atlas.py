"""Workspace atlases: maps of one geometry's orientation workspace, and sweeps over geometries.

* :func:`workspace_map` -- on a grid of ZYX Euler angles covering SO(3): where
  the working mode is reachable, its KCI, and the distance to the legs'
  singular set;
* :func:`feasibility` -- the planner's verdict between seeded random start and
  goal poses of the geometry's default workspace (no obstacles, a KCI bound);
* :func:`geometry_sweep` -- over a grid of geometries (alpha1, alpha2, beta,
  gamma): the reachable fraction of SO(3), the global conditioning index and
  the singularity-free fraction, chunked over local processes or a Dask
  cluster.

Definitions (every measure uses the Haar measure of SO(3), in which a uniformly
random rotation is uniform):

* *reachable fraction*: the share of SO(3) where the working mode's IK exists;
* *GCI* (global conditioning index, Gosselin & Angeles 1991): the
  workspace average of the KCI, ``int_W KCI dW / int_W dW`` over the reachable
  set W;
* *singularity-free fraction*: the share of SO(3) that is reachable with
  ``KCI >= kci_threshold`` (default 0.05), i.e. at a distance from every
  singularity, serial or parallel.

The sweep's integrals are Monte-Carlo means over one seeded set of uniform
random rotations shared by every geometry (so geometries are compared on the
same samples); with ``samples = 2048`` the standard error of a fraction is at
most 0.011 and that of the GCI about 0.005.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validation import as_array, check_flag
from ._version import __version__
from .constraints import Constraint, check_constraint, margins_of
from .errors import InvalidInputError, SpmkitError
from .robots.base import SphericalManipulator
from .robots.body import LegBody
from .robots.joint_range import JointRange
from .rotations import euler_to_matrix

__all__ = ["GEOMETRY_KEYS", "MAX_GEOMETRIES", "SweepResult", "WorkspaceMap", "atlas_metadata",
           "feasibility", "geometry_sweep", "sweep_chunk", "sweep_grid", "workspace_map"]

Array = NDArray[np.float64]
GEOMETRY_KEYS = ("alpha1", "alpha2", "beta", "gamma")
MAX_GEOMETRIES = 1_000_000  #: a sweep of more geometries is refused at once
MAX_MAP_POINTS = 201  #: grid points per Euler axis of a workspace map
MAX_PAIRS = 10_000
MAX_SAMPLES = 1_000_000  #: uniform rotations per geometry of a sweep, at most


def _haar_weights(theta: Array) -> Array:
    """Haar density of ZYX Euler angles: ``cos(theta)`` (theta the middle angle)."""
    return np.cos(theta)


@dataclass(frozen=True)
class WorkspaceMap:
    """One working mode's orientation workspace on a ZYX Euler grid.

    Attributes
    ----------
    phi, theta, psi : ndarray, shapes (P,), (Q,), (R,)
        The grid axes (rad): phi and psi over [-pi, pi), theta cell centres in
        (-pi/2, pi/2).
    reachable : ndarray of bool, shape (P, Q, R)
        The working mode's IK exists.
    kci : ndarray, shape (P, Q, R)
        KCI where reachable, 0 elsewhere.
    distance : ndarray, shape (P, Q, R)
        :meth:`~spmkit.robots.base.SphericalManipulator.distance_to_singularity`
        (rad; negative where the pose is outside the workspace).
    working_mode : int
    robot : dict
        The robot's metadata.
    in_range : ndarray of bool, shape (P, Q, R), or None
        Reachable with every actuated joint inside its range (None: no ranges given).
    interference : ndarray, shape (P, Q, R), or None
        The legs' interference distance (the body's unit; NaN where unreachable;
        None: no body given), see :meth:`~spmkit.robots.body.LegBody.interference_distance`.
    constraint_margin : ndarray, shape (P, Q, R), or None
        The least margin of the constraints given (:mod:`spmkit.constraints`; each in its
        unit, ``>= 0`` holds; NaN where unreachable; None: no constraint given).
    constraints : tuple of str
        Their names.
    """

    phi: Array
    theta: Array
    psi: Array
    reachable: NDArray[np.bool_]
    kci: Array
    distance: Array
    working_mode: int
    robot: dict[str, Any] = field(default_factory=dict)
    in_range: NDArray[np.bool_] | None = None
    interference: Array | None = None
    constraint_margin: Array | None = None
    constraints: tuple[str, ...] = ()

    def usable(self, kci_threshold: float = 0.05) -> NDArray[np.bool_]:
        """Poses (P, Q, R) the machine can hold: reachable, ``KCI >= kci_threshold``,
        inside the joint ranges, free of leg interference and within the constraints
        (those given)."""
        ok = self.reachable & (self.kci >= kci_threshold)
        if self.in_range is not None:
            ok &= self.in_range
        if self.interference is not None:
            ok &= self._interference_free()
        if self.constraint_margin is not None:
            ok &= np.nan_to_num(self.constraint_margin, nan=-1.0) >= 0
        return ok

    def _interference_free(self) -> NDArray[np.bool_]:
        """Reachable poses (P, Q, R) without leg interference (needs a body)."""
        assert self.interference is not None
        return np.nan_to_num(self.interference, nan=-1.0) >= 0

    def summary(self, kci_threshold: float = 0.05) -> dict[str, float]:
        """Haar-weighted reachable and singularity-free fractions of SO(3), and the GCI.

        Parameters
        ----------
        kci_threshold : float
            KCI below this counts as near-singular.

        Returns
        -------
        dict
            ``reachable_fraction``, ``gci`` (the workspace-averaged KCI),
            ``singularity_free_fraction`` and ``kci_threshold``; with joint ranges
            ``in_range_fraction``, with a body ``interference_free_fraction``
            (reachable without leg interference), with constraints
            ``within_constraints_fraction`` (reachable, every margin >= 0), and with
            any of these ``usable_fraction`` (:meth:`usable`).
        """
        w = np.broadcast_to(_haar_weights(self.theta)[None, :, None], self.kci.shape)
        total = float(w.sum())
        reach = float(w[self.reachable].sum())
        out = {"reachable_fraction": reach / total,
               "gci": float((w * self.kci)[self.reachable].sum() / reach) if reach else 0.0,
               "singularity_free_fraction": float(
                   w[self.reachable & (self.kci >= kci_threshold)].sum() / total),
               "kci_threshold": kci_threshold}
        if self.in_range is not None:
            out["in_range_fraction"] = float(w[self.in_range].sum() / total)
        if self.interference is not None:
            out["interference_free_fraction"] = float(w[self._interference_free()].sum()
                                                      / total)
        if self.constraint_margin is not None:
            within = np.nan_to_num(self.constraint_margin, nan=-1.0) >= 0
            out["within_constraints_fraction"] = float(w[within].sum() / total)
        if (self.in_range is not None or self.interference is not None
                or self.constraint_margin is not None):
            out["usable_fraction"] = float(w[self.usable(kci_threshold)].sum() / total)
        return out


def workspace_map(robot: SphericalManipulator, working_mode: int = 0, points: int = 41, *,
                  joint_range: JointRange | None = None, body: LegBody | None = None,
                  constraints: Sequence[Constraint] = ()) -> WorkspaceMap:
    """Reachability, KCI and distance to singularity on a cubic grid of ZYX Euler angles.

    ``points`` (3..201) per axis: phi and psi over [-pi, pi) (periodic, no
    duplicate), theta at the centres of ``points`` equal cells of [-pi/2, pi/2]
    (never at the poles, where ZYX angles are degenerate).  "Reachable": the
    working mode's IK exists and is determined there.

    Parameters
    ----------
    robot : SphericalManipulator
    working_mode : int
        0 .. ``robot.n_working_modes - 1``.
    points : int
        Grid points per axis, 3..201.
    joint_range : JointRange, optional
        Also map where the joints stay inside their ranges.
    body : LegBody, optional
        Also map the legs' interference distance.
    constraints : sequence of Constraint
        Also map their least margin (:mod:`spmkit.constraints`).

    Returns
    -------
    WorkspaceMap
    """
    points = _integer("points", points, 3, MAX_MAP_POINTS)
    mode = _mode(robot, working_mode)
    _check_machine(joint_range, body)
    bound = _bound_constraints(constraints, robot)
    ang = np.linspace(-np.pi, np.pi, points, endpoint=False)
    edges = np.linspace(-np.pi / 2, np.pi / 2, points + 1)
    pitch = 0.5 * (edges[:-1] + edges[1:])  # cell centres: no pole, the midpoint rule
    shape = (points, points, points)
    reachable = np.zeros(shape, dtype=bool)
    kci, distance = np.zeros(shape), np.zeros(shape)
    in_range = np.zeros(shape, dtype=bool) if joint_range is not None else None
    interference = np.full(shape, np.nan) if body is not None else None
    margin = np.full(shape, np.nan) if bound else None
    for i, phi in enumerate(ang):  # one phi slice at a time: memory ~ points^2
        e = np.stack(np.meshgrid([phi], pitch, ang, indexing="ij"), axis=-1)[0]
        th = robot.ik(e, mode, on_invalid="nan")
        ok = np.isfinite(th).all(axis=-1)
        reachable[i] = ok
        if ok.any():
            kci[i][ok] = robot.kci_from_joints(th[ok], e[ok])
            if in_range is not None:
                in_range[i][ok] = joint_range.contains(th[ok])
            if interference is not None:
                interference[i][ok] = body.interference_distance(robot, e[ok], mode)
            if margin is not None:
                margin[i][ok] = _least_margin(bound, th[ok], euler_to_matrix(e[ok]))
        distance[i] = robot.distance_to_singularity(e)
    return WorkspaceMap(ang, pitch, ang, reachable, kci, distance, mode, robot.metadata(),
                        in_range, interference, margin, tuple(c.name for c in bound))


def _bound_constraints(constraints: Any, robot: SphericalManipulator) -> list[Constraint]:
    """The constraints checked (:func:`~spmkit.constraints.check_constraint`), each bound
    to ``robot`` (:meth:`~spmkit.constraints.Constraint.for_robot`)."""
    if isinstance(constraints, Constraint) or not isinstance(constraints, Sequence | tuple):
        raise InvalidInputError(f"constraints must be a sequence of Constraint, got "
                                f"{type(constraints).__name__}")
    return [check_constraint(c, f"constraints[{k}]").for_robot(robot)
            for k, c in enumerate(constraints)]


def _least_margin(constraints: Sequence[Constraint], joints: Array, rotations: Array) -> Array:
    """The least margin (N,) of ``constraints`` at configurations (joints (N, 3) rad,
    platform rotations (N, 3, 3)): every column of every constraint (each in its unit);
    ``>= 0``: all hold."""
    out = np.full(len(joints), np.inf)
    for c in constraints:
        out = np.minimum(out, margins_of(c, joints, rotations).min(axis=1))
    return out


def _check_machine(joint_range: Any, body: Any) -> None:
    if joint_range is not None and not isinstance(joint_range, JointRange):
        raise InvalidInputError(f"joint_range must be a JointRange, got "
                                f"{type(joint_range).__name__}")
    if body is not None and not isinstance(body, LegBody):
        raise InvalidInputError(f"body must be a LegBody, got {type(body).__name__}")


def _integer(name: str, value: Any, lo: int, hi: int | None = None) -> int:
    """``value`` as an int in ``[lo, hi]`` (no upper bound if ``hi`` is None), else an error."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lo or (
            hi is not None and value > hi):
        bound = f"in [{lo}, {hi}]" if hi is not None else f">= {lo}"
        raise InvalidInputError(f"{name} must be an integer {bound}, got {value!r}")
    return int(value)


def _mode(robot: SphericalManipulator, working_mode: int) -> int:
    if not isinstance(robot, SphericalManipulator):
        raise InvalidInputError(f"robot must be a robot model (spmkit.robots), got "
                                f"{type(robot).__name__}")
    return _integer("working_mode", working_mode, 0, robot.n_working_modes - 1)


def feasibility(robot: SphericalManipulator, working_mode: int = 0, pairs: int = 40, *,
                min_kci: float = 0.1, duration: float = 4.0, seed: int = 0,
                progress: Callable[[], None] | None = None,
                constraints: Sequence[Constraint] = ()) -> list[dict[str, Any]]:
    """The planner (exact FK) between ``pairs`` seeded random start/goal poses.

    Start and goal are drawn uniformly from the robot's default workspace
    (:func:`spmkit.neural.dataset.default_workspace`) among the poses where the
    working mode is reachable with ``KCI >= min_kci``; the scenario has no
    obstacles, ``planner.min_kci = min_kci`` and the given duration (s), so a
    plan is feasible when the planner finds a verified motion that keeps the
    KCI bound.

    Parameters
    ----------
    robot : SphericalManipulator
    working_mode : int
        The mode planned in.
    pairs : int
        Number of start/goal pairs, 0..10 000.
    min_kci : float
        The planner's KCI bound, in (0, 1); also the bound the poses are drawn with.
    duration : float
        Motion time T (s); the detour window T* is a quarter of it.
    seed : int
        Seed of the poses.
    progress : callable(), optional
        Called after each pair.
    constraints : sequence of Constraint
        Kept by the planner (:mod:`spmkit.constraints`); the poses are drawn where they
        hold.

    Returns
    -------
    list of dict
        One per pair: ``start_pose``, ``goal_pose`` (rad), ``success``,
        ``detours``, ``reason``, ``wall_time_s``.
    """
    from .planner import PlannerOptions, Scenario, plan

    pairs = _integer("pairs", pairs, 0, MAX_PAIRS)
    if not (isinstance(min_kci, int | float) and 0 < min_kci < 1):
        raise InvalidInputError(f"min_kci must lie in (0, 1), got {min_kci!r}")
    mode = _mode(robot, working_mode)
    seed = _integer("seed", seed, 0)
    bound = _bound_constraints(constraints, robot)
    poses = _regular_poses(robot, mode, 2 * pairs, min_kci, bound, seed)
    rows = []
    options = PlannerOptions(fk="exact", min_kci=float(min_kci))
    for k in range(pairs):
        a, b = poses[2 * k], poses[2 * k + 1]
        start, goal = robot.ik(a, mode), robot.ik(b, mode)
        t0 = time.perf_counter()
        try:
            scenario = Scenario(start, goal, duration, 0.25 * duration, working_mode=mode,
                                options=options, robot=robot, start_pose=a, goal_pose=b,
                                name=f"pair {k}", constraints=tuple(constraints)).validate()
            result = plan(scenario)
            row = {"success": bool(result.success), "detours": len(result.detours),
                   "reason": result.reason}
        except SpmkitError as exc:
            row = {"success": False, "detours": 0, "reason": str(exc)}
        rows.append({"start_pose": a.tolist(), "goal_pose": b.tolist(), **row,
                     "wall_time_s": time.perf_counter() - t0})
        if progress is not None:
            progress()
    return rows


def _regular_poses(robot: SphericalManipulator, mode: int, count: int, min_kci: float,
                   constraints: list[Constraint], seed: int) -> Array:
    """At least ``count`` seeded uniform poses (k, 3) of the robot's default workspace where
    the mode is reachable with ``KCI >= min_kci`` within the constraints (rejection)."""
    from .neural.dataset import default_workspace

    box = default_workspace(robot, (mode,))
    rng = np.random.default_rng(seed)
    poses = np.empty((0, 3))
    for _ in range(50):
        cand = box.sample(max(2 * count, 64), rng)
        th = robot.ik(cand, mode, on_invalid="nan")
        ok = np.isfinite(th).all(axis=-1)
        ok[ok] = robot.kci(cand[ok], mode) >= min_kci
        if constraints and ok.any():
            ok[ok] = _least_margin(constraints, th[ok], euler_to_matrix(cand[ok])) >= 0
        poses = np.r_[poses, cand[ok]]
        if len(poses) >= count:
            return poses
    raise InvalidInputError(f"the default workspace has too few poses with KCI >= "
                            f"{min_kci} in working mode {mode}"
                            + (" within the constraints" if constraints else ""))


@dataclass(frozen=True)
class SweepResult:
    """Measures over a grid of geometries (one row per geometry).

    Attributes
    ----------
    geometry : ndarray, shape (G, 4)
        alpha1, alpha2, beta, gamma (rad).
    valid : ndarray of bool, shape (G,)
        The geometry exists (the others' measures are NaN).
    reachable_fraction, gci, singularity_free_fraction : ndarray, shape (G,)
        See the module docstring.
    samples, working_mode, seed : int
    kci_threshold : float
    wall_time_s : float
    in_range_fraction : ndarray, shape (G,), or None
        With joint ranges: the share of SO(3) reachable with every joint in range.
    interference_free_fraction : ndarray, shape (G,), or None
        With a body: the share of SO(3) reachable without leg interference.
    within_constraints_fraction : ndarray, shape (G,), or None
        With constraints: the share of SO(3) reachable within every one (each bound to
        the geometry, :meth:`~spmkit.constraints.Constraint.for_robot`).
    """

    geometry: Array
    valid: NDArray[np.bool_]
    reachable_fraction: Array
    gci: Array
    singularity_free_fraction: Array
    samples: int
    working_mode: int
    kci_threshold: float
    seed: int
    wall_time_s: float = 0.0
    in_range_fraction: Array | None = None
    interference_free_fraction: Array | None = None
    within_constraints_fraction: Array | None = None

    def rows(self) -> list[dict[str, Any]]:
        """One dict per geometry (angles in degrees), for CSV and JSON.

        Returns
        -------
        list of dict
            ``alpha1_deg`` .. ``gamma_deg``, ``valid``, ``reachable_fraction``,
            ``gci``, ``singularity_free_fraction`` (and ``in_range_fraction``,
            ``interference_free_fraction``, ``within_constraints_fraction`` when
            measured).
        """
        deg = np.rad2deg(self.geometry)
        extra = {k: v for k, v in (("in_range_fraction", self.in_range_fraction),
                                   ("interference_free_fraction",
                                    self.interference_free_fraction),
                                   ("within_constraints_fraction",
                                    self.within_constraints_fraction)) if v is not None}
        return [{**{f"{k}_deg": float(deg[i, j]) for j, k in enumerate(GEOMETRY_KEYS)},
                 "valid": bool(self.valid[i]),
                 "reachable_fraction": float(self.reachable_fraction[i]),
                 "gci": float(self.gci[i]),
                 "singularity_free_fraction": float(self.singularity_free_fraction[i]),
                 **{k: float(v[i]) for k, v in extra.items()}}
                for i in range(len(self.valid))]


def sweep_grid(spec: Mapping[str, Sequence[float] | float], *, degrees: bool = False) -> Array:
    """The geometries (G, 4) (rad) of a grid: every combination of the values per key.

    Parameters
    ----------
    spec : mapping
        Each of alpha1, alpha2, beta, gamma to a value or a list of values;
        all four are needed.
    degrees : bool
        The values are in degrees.

    Returns
    -------
    ndarray, shape (G, 4)
        alpha1, alpha2, beta, gamma (rad); G at most :data:`MAX_GEOMETRIES`.
    """
    check_flag(degrees, "degrees")
    if not isinstance(spec, Mapping):
        raise InvalidInputError(f"spec must be a mapping of alpha1, alpha2, beta, gamma to "
                                f"values, got {type(spec).__name__}")
    unknown = set(spec) - set(GEOMETRY_KEYS)
    missing = set(GEOMETRY_KEYS) - set(spec)
    if unknown or missing:
        raise InvalidInputError(
            "a sweep needs exactly the keys alpha1, alpha2, beta, gamma"
            + (f"; unknown: {', '.join(sorted(unknown))}" if unknown else "")
            + (f"; missing: {', '.join(sorted(missing))}" if missing else ""))
    axes = []
    for k in GEOMETRY_KEYS:
        v = np.atleast_1d(as_array(spec[k], f"sweep values of {k}", finite=False))
        if v.ndim != 1 or not len(v) or not np.isfinite(v).all():
            raise InvalidInputError(f"sweep values of {k} must be finite numbers")
        axes.append(np.deg2rad(v) if degrees else v)
    count = int(np.prod([len(a) for a in axes], dtype=np.float64))
    if count > MAX_GEOMETRIES:
        raise InvalidInputError(f"the sweep has {count} geometries, more than "
                                f"{MAX_GEOMETRIES}")
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 4)


def _uniform_rotations(samples: int, seed: int) -> Array:
    from scipy.spatial.transform import Rotation

    return Rotation.random(samples, random_state=np.random.default_rng(seed)).as_euler("ZYX")


def sweep_chunk(geometry: Array, working_mode: int, samples: int, kci_threshold: float,
                seed: int, joint_range: JointRange | None = None,
                body: LegBody | None = None, constraints: Sequence[Constraint] = ()) -> Array:
    """The measures (G, 7) of geometries (G, 4): valid, reachable, GCI, singularity-free,
    in range, interference-free, within the constraints (the last three NaN without
    ranges, body or constraints).

    The unit of work of :func:`geometry_sweep` (runs on a worker).
    """
    from .robots.general import SphericalParallelManipulator

    e = _uniform_rotations(samples, seed)
    out = np.full((len(geometry), 7), np.nan)
    out[:, 0] = 0.0
    for i, g in enumerate(np.asarray(geometry, dtype=np.float64)):
        try:
            robot = SphericalParallelManipulator(*g)
        except InvalidInputError:
            continue
        th = robot.ik(e, working_mode, on_invalid="nan")
        ok = np.isfinite(th).all(axis=-1)
        # the KCI from the joints and the pose (no second IK), closed-form eigenvalues
        # (absolute error < 1e-7, far below the Monte-Carlo error of the averages)
        kci = (robot.kci_from_joints(th[ok], e[ok], method="closed-form") if ok.any()
               else np.empty(0))
        out[i, :4] = (1.0, ok.mean(), kci.mean() if len(kci) else 0.0,
                      np.count_nonzero(kci >= kci_threshold) / samples)
        if joint_range is not None:
            out[i, 4] = np.count_nonzero(joint_range.contains(th[ok])) / samples
        if body is not None:
            d = body.interference_distance(robot, e[ok], working_mode) if ok.any() else []
            out[i, 5] = np.count_nonzero(np.asarray(d) >= 0) / samples
        if constraints:
            try:
                bound = [c.for_robot(robot) for c in constraints]
            except InvalidInputError:  # one that needs what this geometry lacks (a
                continue               # separation limit on a non-coaxial SPM): NaN
            m = (_least_margin(bound, th[ok], euler_to_matrix(e[ok])) if ok.any()
                 else np.empty(0))
            out[i, 6] = np.count_nonzero(m >= 0) / samples
    return out


def geometry_sweep(geometry: Array, *, working_mode: int = 0, samples: int = 2048,
                   kci_threshold: float = 0.05, seed: int = 0, chunk: int = 250,
                   jobs: int = 1, client: Any = None,
                   progress: Callable[[int], None] | None = None,
                   joint_range: JointRange | None = None,
                   body: LegBody | None = None,
                   constraints: Sequence[Constraint] = ()) -> SweepResult:
    """Reachable fraction, GCI and singularity-free fraction of every geometry (G, 4) (rad).

    The geometries are cut into chunks of ``chunk``; they run on the Dask
    ``client`` if given (a lost worker's chunk is re-run), else on ``jobs``
    local processes (joblib).  The result does not depend on how it was run:
    every chunk uses the same seeded rotations.

    Parameters
    ----------
    geometry : array_like, shape (G, 4)
        alpha1, alpha2, beta, gamma (rad), e.g. from :func:`sweep_grid`.
    working_mode : int
        The working mode measured.
    samples : int
        Uniform random rotations per geometry (16..1e6).
    kci_threshold : float
        KCI below this counts as near-singular, in [0, 1).
    seed : int
        Seed of the rotations.
    chunk : int
        Geometries per task.
    jobs : int
        Local processes (without ``client``).
    client : distributed.Client, optional
        Run the chunks on this Dask cluster.
    progress : callable(int), optional
        Called with the number of geometries of each finished chunk.
    joint_range : JointRange, optional
        Also measure the share of SO(3) reachable inside these joint ranges.
    body : LegBody, optional
        Also measure the share of SO(3) reachable without leg interference.
    constraints : sequence of Constraint
        Also measure the share of SO(3) reachable within them (each bound to every
        geometry in turn).

    Returns
    -------
    SweepResult
    """
    g = np.asarray(geometry, dtype=np.float64)
    if g.ndim != 2 or g.shape[1] != 4 or not len(g):
        raise InvalidInputError(f"geometry must have shape (G, 4) with G >= 1, got {g.shape}")
    if len(g) > MAX_GEOMETRIES:
        raise InvalidInputError(f"the sweep has {len(g)} geometries, more than "
                                f"{MAX_GEOMETRIES}")
    samples = _integer("samples", samples, 16, MAX_SAMPLES)
    if not (isinstance(kci_threshold, int | float) and 0 <= kci_threshold < 1):
        raise InvalidInputError(f"kci_threshold must lie in [0, 1), got {kci_threshold!r}")
    chunk = _integer("chunk", chunk, 1)
    working_mode = _integer("working_mode", working_mode, 0, 7)  # every symmetric SPM: 8
    seed = _integer("seed", seed, 0)
    _check_machine(joint_range, body)
    if isinstance(constraints, Constraint) or not isinstance(constraints, Sequence | tuple):
        raise InvalidInputError(f"constraints must be a sequence of Constraint, got "
                                f"{type(constraints).__name__}")
    checked = tuple(check_constraint(c, f"constraints[{k}]") for k, c in enumerate(constraints))
    t0 = time.perf_counter()
    pieces = [g[i:i + chunk] for i in range(0, len(g), chunk)]
    args = (working_mode, samples, float(kci_threshold), seed, joint_range, body, checked)
    out = np.concatenate(_run_chunks(pieces, args, client, jobs, progress))
    return SweepResult(g, out[:, 0] == 1.0, out[:, 1], out[:, 2], out[:, 3], samples,
                       working_mode, float(kci_threshold), seed,
                       time.perf_counter() - t0,
                       out[:, 4] if joint_range is not None else None,
                       out[:, 5] if body is not None else None,
                       out[:, 6] if checked else None)


def _run_chunks(pieces: list[Array], args: tuple[Any, ...], client: Any, jobs: int,
                progress: Callable[[int], None] | None) -> list[Array]:
    """:func:`sweep_chunk` of every piece, in order: on the Dask ``client``, else on
    ``jobs`` local processes."""
    results: list[Array | None] = [None] * len(pieces)
    if client is not None:
        import uuid

        from distributed import as_completed

        run = uuid.uuid4().hex
        futures = [client.submit(sweep_chunk, p, *args, key=f"spmkit-sweep-{run}-{k}",
                                 retries=2, pure=False) for k, p in enumerate(pieces)]
        index = {f.key: k for k, f in enumerate(futures)}
        for f in as_completed(futures, loop=client.loop):
            k = index[f.key]
            try:
                results[k] = f.result()
            except Exception as exc:  # a chunk that failed its retries (e.g. KilledWorker)
                from .errors import ClusterError

                raise ClusterError(f"a sweep chunk failed on the cluster "
                                   f"({type(exc).__name__}: {exc})") from None
            f.release()
            if progress is not None:
                progress(len(pieces[k]))
    elif jobs == 1 or len(pieces) == 1:
        for k, p in enumerate(pieces):
            results[k] = sweep_chunk(p, *args)
            if progress is not None:
                progress(len(p))
    else:
        from joblib import Parallel, delayed

        def run(k: int, p: Array) -> tuple[int, Array]:
            return k, sweep_chunk(p, *args)

        for k, r in Parallel(n_jobs=jobs, return_as="generator_unordered")(
                delayed(run)(k, p) for k, p in enumerate(pieces)):
            results[k] = r
            if progress is not None:
                progress(len(pieces[k]))
    return [r for r in results if r is not None]


def atlas_metadata(robot: SphericalManipulator, **extra: Any) -> dict[str, Any]:
    """What every atlas file carries: spmkit version, robot, conventions, parameters."""
    return {"spmkit_version": __version__, "robot": robot.metadata(),
            "convention": "ZYX intrinsic Euler [phi, theta, psi], rad; geometry in deg",
            "measure": "Haar measure of SO(3)", **extra}
