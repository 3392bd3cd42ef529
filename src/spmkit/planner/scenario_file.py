"""The TOML form of a scenario (see ``examples/paper_scenario.toml``)::

    units = "rad"                        # or "deg" (every angle of the file)
    [robot]                              # see spmkit.robots.description
    model = "agile-eye"
    working_mode = 0

    [motion]
    start = [1.3206, -0.0337, -1.1890]   # joint angles; or start_pose = [phi, theta, psi]
    goal  = [1.3461, -0.1918, -0.3439]   # or goal_pose
    duration = 4.0                       # T (s); or omit it and give [limits]
    avoidance_duration = 1.0             # T* (s); default T / 4 (the paper's T* / T)
    via_poses = [[0.1, 0.2, 0.3]]        # optional: poses passed through (or via = joints)
    via_times = [2.0]                    # optional: their times (s); default by distance

    [limits]                             # optional: any of the three, a number or one per joint
    max_velocity = 1.0                   # rad/s (units/s)
    max_acceleration = 4.0
    max_jerk = 20.0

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

A pose given for the goal or a via point (``goal_pose``, ``via_poses``) is
reached the short way: each joint's value is the inverse kinematics' angle plus
the multiple of 2 pi nearest to the previous point's value, among those inside
the joint's range (``robot.joint_min`` / ``joint_max``) where one is; a
``start_pose``'s joints are the turns inside the ranges (joint angles given as
such are taken as they are).  Without ``motion.duration`` the duration is the
shortest for which the base motion keeps ``[limits]`` (the planner lengthens it
if its detours need more; at least ``avoidance_duration`` where one is given); with
both, the limits are hard.  Without ``motion.avoidance_duration`` the detour
windows' T* is a quarter of the duration (the paper's T* / T), whatever sets it.  Every problem is
reported with the file, the field and what is wrong.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._checks import Checker, read_toml
from ..errors import ScenarioError, SpmkitError
from ..robots.description import RobotSpec, parse_robot
from ..trajectory.target import target_from_dict
from .ball import Ball
from .limits import LIMIT_ORDERS, Limits, limits_duration
from .options import PLANNER_FIELDS, PlannerOptions
from .sizes import MAX_ANGLE, MAX_BALLS, MAX_VIA

__all__ = ["nearest_turn", "read_fields", "scenario_fields", "with_geometry_of"]

Array = NDArray[np.float64]
_TOP = {"name", "description", "units", "robot", "motion", "obstacles", "singular_points",
        "planner", "limits", "target", "workspace"}
_WORKSPACE = {"tilt", "torsion"}
_MOTION = {"start", "goal", "start_pose", "goal_pose", "duration", "avoidance_duration",
           "via", "via_poses", "via_times"}
_BALL = {"center", "radius", "name"}
_LIMITS = {*LIMIT_ORDERS, "max_torque"}
_PLANNER = set(PLANNER_FIELDS)
_TWO_PI = 2.0 * np.pi


def read_fields(path: str | Path, robot: RobotSpec | None = None) -> dict[str, Any]:
    """The fields of the scenario of a TOML file, checked (see :meth:`Scenario.from_file
    <spmkit.planner.scenario.Scenario.from_file>`); ``robot``'s geometry replaces the
    file's (:func:`with_geometry_of`)."""
    data = read_toml(path, "scenario file")
    return scenario_fields(data, source=str(Path(path)), robot=robot)


def scenario_fields(data: Any, source: str = "<scenario>", robot: RobotSpec | None = None
                    ) -> dict[str, Any]:
    """The fields of a scenario given as a dict (the TOML structure), checked (see
    :meth:`Scenario.from_dict <spmkit.planner.scenario.Scenario.from_dict>`); ``robot``'s
    geometry replaces its robot's (:func:`with_geometry_of`)."""
    return _Parser(source, robot).parse(data)


def with_geometry_of(own: RobotSpec, other: RobotSpec, own_mode: bool) -> RobotSpec:
    """The scenario's robot ``own`` with the kinematics of ``other`` (``spmkit plan
    --robot FILE``): the scenario's joint ranges, body (and masses) and working mode
    stay; where the scenario gives none, ``other``'s (``own_mode``: the scenario gives
    its working mode)."""
    body = own.body if own.body is not None else other.body
    joints = own.joint_range if own.joint_range is not None else other.joint_range
    separation = own.separation if own.separation is not None else other.separation
    return RobotSpec(robot=other.robot.with_machine(body=body, joint_range=joints,
                                                    separation=separation),
                     working_mode=own.working_mode if own_mode else other.working_mode,
                     joint_range=own.joint_range if own.joint_range is not None
                     else other.joint_range,
                     body=own.body if own.body is not None else other.body,
                     separation=own.separation if own.separation is not None
                     else other.separation)


def nearest_turn(value: Array, previous: Array | None, joint_range: Any = None) -> Array:
    """``value + 2 pi k`` per joint, the nearest to ``previous`` (the short way; None: to
    ``value`` itself), among the turns inside the joint's range where one is (a range
    may cross +-pi, or span more than a turn)."""
    ref = value if previous is None else previous
    k0 = np.round((ref - value) / _TWO_PI)
    out = value + _TWO_PI * k0
    if joint_range is None:
        return out
    turns = value[None] + _TWO_PI * (k0[None] + np.arange(-3, 4)[:, None])  # (7, 3)
    inside = (turns >= joint_range.lower) & (turns <= joint_range.upper)
    gap = np.where(inside, np.abs(turns - ref), np.inf)
    best = np.argmin(gap, axis=0)
    return np.where(inside.any(axis=0), turns[best, np.arange(3)], out)


class _Parser:
    """Validation of the TOML structure, with file/field/problem messages."""

    def __init__(self, source: str, robot: RobotSpec | None = None) -> None:
        self.source = source
        self.ck = Checker(source)
        self.scale = 1.0
        self.robot = robot

    def fail(self, fld: str, msg: str) -> ScenarioError:
        return self.ck.fail(fld, msg)

    def angle_vector(self, v: Any, fld: str) -> Array:
        return self.ck.vector(v, fld, scale=self.scale, max_abs=MAX_ANGLE)

    def balls(self, items: Any, fld: str, kind: str) -> tuple[Ball, ...]:
        if not isinstance(items, list):
            raise self.fail(fld, "must be an array of tables ([[...]])")
        if len(items) > MAX_BALLS:
            raise self.fail(fld, f"{len(items)} balls, more than the limit of {MAX_BALLS}")
        centers = np.empty((len(items), 3))
        radii = np.empty(len(items))
        names = []
        for k, item in enumerate(items):
            f = f"{fld}[{k}]"
            t = item if isinstance(item, dict) and item.keys() <= _BALL else self.ck.table(
                item, f, _BALL)
            for req in ("center", "radius"):
                if req not in t:
                    raise self.fail(f"{f}.{req}", "is missing")
            c = t["center"]
            if (isinstance(c, list) and len(c) == 3
                    and all(type(x) is float or type(x) is int for x in c)
                    and all(-1e300 < x < 1e300 for x in c)):  # the common case, checked fast
                centers[k] = c
                centers[k] *= self.scale
                if not (np.abs(centers[k]) <= MAX_ANGLE).all():
                    self.angle_vector(c, f"{f}.center")  # raises, naming the value
            else:
                centers[k] = self.angle_vector(c, f"{f}.center")
            r = t["radius"]
            if type(r) is float and 0.0 <= r < 1e300:
                radii[k] = r * self.scale
            else:
                radii[k] = self.ck.number(r, f"{f}.radius", nonneg=True, scale=self.scale)
            name = t.get("name", "")
            if type(name) is not str:
                self.ck.text(name, f"{f}.name")
            names.append(name or f"{kind} {k + 1}")
        if not np.isfinite(centers).all() or not np.isfinite(radii).all():
            k = int(np.flatnonzero(~(np.isfinite(centers).all(1) & np.isfinite(radii)))[0])
            raise self.fail(f"{fld}[{k}]", "must be finite")
        return Ball.many(centers, radii, names, kind)

    def parse(self, data: Any) -> dict[str, Any]:
        """The fields of the :class:`~spmkit.planner.scenario.Scenario` of ``data``."""
        ck = self.ck
        top = ck.table(data, "", _TOP)
        units = top.get("units", "rad")
        ck.choice(units, "units", ("rad", "deg"))
        self.scale = np.pi / 180 if units == "deg" else 1.0
        spec = parse_robot(top.get("robot", {}), self.source, self.scale)
        if self.robot is not None:  # --robot FILE: its geometry, the scenario's machine
            spec = with_geometry_of(spec, self.robot, "working_mode" in top.get("robot", {}))
        if "motion" not in top:
            raise self.fail("motion", "is missing")
        motion = ck.table(top["motion"], "motion", _MOTION)
        path = self.motion_path(motion, spec)
        t_star = None  # (absent: a quarter of the duration, as the paper's T* / T)
        if "avoidance_duration" in motion:
            t_star = ck.number(motion["avoidance_duration"], "motion.avoidance_duration",
                               positive=True)
        limits = self.limits(top, spec)
        popts = ck.table(top.get("planner", {}), "planner", _PLANNER)
        kw = self.planner_options(popts, spec.robot)
        duration, from_limits, notes = self.duration(motion, limits, t_star, path, spec,
                                                     kw.get("profile", "4-5-6-7"))
        for key in ("name", "description"):
            if key in top:
                ck.text(top[key], key)
        via_times = None
        if "via_times" in motion:
            if not len(path["via"]):
                raise self.fail("motion.via_times", "given without via or via_poses")
            via_times = motion["via_times"]  # checked by the scenario (one time per point)
        return dict(
            **path, duration=duration, avoidance_duration=t_star,
            obstacles=self.balls(top.get("obstacles", []), "obstacles", "obstacle"),
            singular_points=self.balls(top.get("singular_points", []), "singular_points",
                                       "singular point"),
            working_mode=spec.working_mode, options=PlannerOptions(**kw), robot=spec.robot,
            name=top.get("name", ""), description=top.get("description", ""),
            source=self.source, via_times=via_times, limits=limits,
            duration_from_limits=from_limits, notes=tuple(notes), units=units,
            constraints=self.constraints(top, spec),
            joint_range=spec.joint_range, body=spec.body,
            target=(target_from_dict(top["target"], ck, self.scale) if "target" in top
                    else None))

    def motion_path(self, motion: dict[str, Any], spec: RobotSpec) -> dict[str, Any]:
        """The base motion's points: start, goal (joints) and the poses given for them,
        the via points (joints), their poses and their field."""
        for end in ("start", "goal"):
            joint, pose = end in motion, f"{end}_pose" in motion
            if joint == pose:
                raise self.fail(f"motion.{end}", f"give exactly one of {end} (joint angles) "
                                                 f"or {end}_pose (Euler angles)")
        chain = _PoseChain(self, spec)
        ends: dict[str, Array] = {}
        given: dict[str, Array] = {}
        if "start" in motion:
            ends["start"] = chain.joints(self.angle_vector(motion["start"], "motion.start"))
        else:
            ends["start"], given["start"] = chain.pose(motion["start_pose"], "motion.start_pose")
        via_field, via, via_poses = self.via_points(motion, chain)
        if "goal" in motion:
            ends["goal"] = chain.joints(self.angle_vector(motion["goal"], "motion.goal"))
        else:
            ends["goal"], given["goal"] = chain.pose(motion["goal_pose"], "motion.goal_pose")
        return {"start": ends["start"], "goal": ends["goal"], "via": via,
                "via_field": via_field, "via_poses": via_poses,
                "start_pose": given.get("start"), "goal_pose": given.get("goal")}

    def limits(self, top: dict[str, Any], spec: RobotSpec) -> Limits | None:
        """The ``[limits]`` table (None without one)."""
        if "limits" not in top:
            return None
        ck = self.ck
        lim = ck.table(top["limits"], "limits", _LIMITS)
        vals = {k: ck.per_joint(lim[k], f"limits.{k}", positive=True,
                                scale=1.0 if k == "max_torque" else self.scale)
                for k in sorted(_LIMITS) if k in lim}
        if not vals:
            raise self.fail("limits", "give at least one of max_velocity, "
                                      "max_acceleration, max_jerk, max_torque")
        if "max_torque" in vals and (spec.body is None or not spec.body.has_masses):
            raise self.fail("limits.max_torque", "needs the masses: give [robot.body] a "
                            "density (unit m, cm or mm) or the bodies' masses")
        return Limits(**vals)

    def duration(self, motion: dict[str, Any], limits: Limits | None, t_star: float | None,
                 path: dict[str, Any], spec: RobotSpec, profile: str = "4-5-6-7"
                 ) -> tuple[float, bool, list[str]]:
        """``motion.duration``, or the shortest the limits allow: (s, from the limits,
        notes)."""
        if "duration" in motion:
            return self.ck.number(motion["duration"], "motion.duration", positive=True), \
                False, []
        if limits is None:
            raise self.fail("motion.duration", "is missing (or give a [limits] table)")
        if "via_times" in motion:
            raise self.fail("motion.via_times", "give it with motion.duration; with "
                            "[limits] alone, spmkit chooses the via times")
        notes: list[str] = []
        if np.array_equal(path["start"], path["goal"]) and not len(path["via"]):
            duration = 1.0  # (a tracking scenario's: nothing to plan, any duration)
        else:
            duration = limits_duration(path["start"], path["goal"], path["via"], limits,
                                       spec.robot, spec.body, path["start_pose"],
                                       self.source, path["via_field"], profile)
        if t_star is not None and t_star > duration:
            notes.append(f"motion.duration: the limits allow {duration:.4g} s, shorter than "
                         f"motion.avoidance_duration = {t_star:g} s; the motion takes "
                         f"{t_star:g} s (leave avoidance_duration out to scale it with "
                         "the duration)")
            duration = t_star
        return duration, True, notes

    def constraints(self, top: dict[str, Any], spec: RobotSpec) -> tuple[Any, ...]:
        """The file's constraints on the configurations: ``[workspace]`` tilt (and
        torsion) about the robot's axis of symmetry, a coaxial robot's disk separation."""
        from ..constraints import DiskSeparation, TiltTorsion

        out: list[Any] = []
        if "workspace" in top:
            w = self.ck.table(top["workspace"], "workspace", _WORKSPACE)
            if "tilt" not in w:
                raise self.fail("workspace.tilt", "is missing")
            tilt = self.ck.number(w["tilt"], "workspace.tilt", positive=True, scale=self.scale)
            torsion = None
            if "torsion" in w:
                t = self.ck.vector(w["torsion"], "workspace.torsion", 2, scale=self.scale)
                torsion = (float(t[0]), float(t[1]))
            try:
                out.append(TiltTorsion(tilt, torsion, name="workspace"))
            except SpmkitError as exc:
                raise self.fail("workspace", str(exc)) from None
        if spec.separation is not None:
            out.append(DiskSeparation(*spec.separation, name="disk separation"))
        return tuple(out)

    def planner_options(self, popts: dict[str, Any], robot: Any) -> dict[str, Any]:
        """The ``[planner]`` table's options, each checked by its field
        (:data:`~spmkit.planner.options.PLANNER_FIELDS`); a model file found next to
        the scenario."""
        kw = {key: PLANNER_FIELDS[key].check(self.ck, value, f"planner.{key}", self.scale)
              for key, value in popts.items()}
        if "model_file" in kw:
            base = Path(self.source).parent if self.source != "<scenario>" else Path(".")
            mf = kw["model_file"]
            path = (base / mf) if not Path(mf).is_absolute() else Path(mf)
            if not path.is_file():
                raise self.fail("planner.model_file", f"no such model file: {path}")
            kw["model_file"] = str(path)
            kw.setdefault("fk", "neural")
        if robot.name != "agile-eye" and "fk" not in kw:
            kw["fk"] = "exact"  # the shipped networks are the Agile Eye's
        return kw

    def via_points(self, motion: dict[str, Any], chain: _PoseChain
                   ) -> tuple[str, Array, Array | None]:
        """The via points as joint angles (K, 3), the field that gave them, and the poses
        (K, 3) they were given as, principal (None: joint angles)."""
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
        poses = np.empty((len(items), 3))
        for k, item in enumerate(items):
            if key == "via_poses":
                out[k], poses[k] = chain.pose(item, f"{fld}[{k}]")
            else:
                out[k] = chain.joints(self.angle_vector(item, f"{fld}[{k}]"))
        return fld, out, (poses if key == "via_poses" else None)


class _PoseChain:
    """The joint values of the motion's points in order (start, via points, goal): a pose
    is reached the short way from the point before it (each joint the turn of its IK
    nearest there, inside the joint range where one is); on a coaxial robot the yaw's
    change from the point before, as written, is that many turns of the joints (a yaw of
    400 deg is one turn and 40 deg)."""

    def __init__(self, parser: _Parser, spec: RobotSpec) -> None:
        self.parser, self.spec = parser, spec
        self.robot, self.mode = spec.robot, spec.working_mode
        rates = self.robot.legs.yaw_turns
        self.rates = np.zeros(3) if rates is None else rates
        self.previous: Array | None = None  # joints of the point before
        self.yaw: float | None = None  # its yaw as written (a pose), None: from its joints

    def joints(self, q: Array) -> Array:
        """A point given as joint values: taken as it is."""
        self.previous, self.yaw = q, None
        return q

    def pose(self, value: Any, fld: str) -> tuple[Array, Array]:
        """A point given as a pose: its joints and its principal form."""
        e = self.parser.angle_vector(value, fld)
        try:
            principal, turns = self.robot.turn_split(e, fld)
            q = self.robot.ik(principal, self.mode)
        except SpmkitError as exc:
            raise self.parser.fail(fld, str(exc).removeprefix(f"{fld}: ")) from None
        if self.previous is None:  # the start: its whole turns, inside the ranges
            reference = q + self.rates * turns
        else:
            before = self.yaw
            if before is None and self.rates.any():  # (a joint point: the yaw of its FK)
                before = float(self.robot.fk(self.previous, on_invalid="nan")[0, 0])
            step = 0.0 if before is None or not np.isfinite(before) else e[0] - before
            reference = self.previous + self.rates * step
        q = nearest_turn(q, reference, self.spec.joint_range)
        self.previous, self.yaw = q, float(e[0])
        return q, principal
