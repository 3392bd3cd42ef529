"""One robot description everywhere: the ``[robot]`` table of scenario and robot files.

The same table builds the robot in every place that takes one (``spmkit plan``,
``ik``, ``fk``, ``kci``, ``singularities``, ``train``, ``atlas``,
``calibrate``, the model files): :func:`parse_robot` reads it,
:func:`describe` writes it back (``describe`` then ``parse_robot`` rebuilds an
equal robot), :func:`load` reads a file (a scenario file, or one that holds only
``units`` and ``[robot]``).

Keys (angles in the file's ``units``, radians by default)::

    [robot]
    model = "agile-eye"            # or "spm" (symmetric), or "spm-axes" (leg by leg)
    working_mode = 0               # 0..7
    # model = "spm": alpha1, alpha2, beta, gamma
    # model = "spm-axes": one [[robot.legs]] table per leg:
    #   base_axis = [x, y, z], platform_axis = [x, y, z], alpha1, alpha2,
    #   zero_direction = [x, y, z] (optional), joint_offset (optional, 0),
    #   joint_direction = 1 or -1 (optional)
    joint_min = -1.5               # optional: a number or one per joint
    joint_max = [1.5, 1.5, 2.0]
    separation_min = 0.7           # optional, coaxial robots: adjacent legs' proximal
    separation_max = 3.14          #   links' angle about the common axis (Orbita: 40-180 deg)
    [robot.body]                   # optional: the link tubes (interference)
    proximal_sphere = 1.0          # lengths, any unit (a number or one per leg)
    distal_sphere = 1.2
    link_radius = 0.05
    unit = "m"                     # its name, for reports (m, cm or mm for a density)
    density = 2700.0               # optional: kg/m^3 of the tubes (the default masses)
    gravity = [0.0, 0.0, -9.81]    # optional: m/s^2, base frame (default: none)
    [robot.body.payload]           # optional, also proximal, distal (or 3 [[...]]), platform:
    mass = 0.2                     #   kg; com [m] and inertia [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]
    com = [0.0, 0.0, 0.03]         #   (kg m^2 about the com) in the body's frame
    inertia = [1e-4, 1e-4, 5e-5, 0.0, 0.0, 0.0]
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import Checker, read_toml
from ..errors import ScenarioError, SpmkitError
from .agile_eye import AgileEye
from .axes import AxesSPM
from .base import SphericalManipulator
from .body import LegBody
from .general import SphericalParallelManipulator
from .joint_range import JointRange

__all__ = ["ROBOT_KEYS", "RobotSpec", "describe", "load", "load_spec", "parse_robot"]

#: Every key of the ``[robot]`` table.
ROBOT_KEYS = {"model", "working_mode", "alpha1", "alpha2", "beta", "gamma", "legs",
              "joint_min", "joint_max", "body", "separation_min", "separation_max"}
_GEOMETRY = ("alpha1", "alpha2", "beta", "gamma")
_LEG_KEYS = {"base_axis", "platform_axis", "alpha1", "alpha2", "zero_direction",
             "joint_offset", "joint_direction"}
_BODY_KEYS = {"proximal_sphere", "distal_sphere", "link_radius", "unit", "density", "gravity",
              "proximal", "distal", "platform", "payload"}
_INERTIA_KEYS = {"mass", "com", "inertia"}
_MODELS = ("agile-eye", "spm", "spm-axes")


@dataclass(frozen=True)
class RobotSpec:
    """What a ``[robot]`` table describes: the kinematics and the machine around it.

    Attributes
    ----------
    robot : SphericalManipulator
    working_mode : int
    joint_range : JointRange or None
    body : LegBody or None
    separation : (float, float) or None
        A coaxial robot's disk separation limits (min, max) rad.
    """

    robot: SphericalManipulator
    working_mode: int = 0
    joint_range: JointRange | None = None
    body: LegBody | None = None
    separation: tuple[float, float] | None = None


def _read_toml(path: str | Path) -> tuple[dict[str, Any], str]:
    return read_toml(path), str(Path(path))


def _scale(data: dict[str, Any], ck: Checker) -> float:
    units = data.get("units", "rad")
    ck.choice(units, "units", ("rad", "deg"))
    return np.pi / 180 if units == "deg" else 1.0


def load_spec(path: str | Path) -> RobotSpec:
    """The :class:`RobotSpec` of a file's ``[robot]`` table (and its ``units``).

    Parameters
    ----------
    path : str or path-like
        A TOML file: a scenario, or one holding only ``units`` and ``[robot]``.

    Returns
    -------
    RobotSpec

    Raises
    ------
    ScenarioError
        No such file, not TOML, no ``[robot]`` table or a wrong key (the message
        names the file and the field).
    """
    data, source = _read_toml(path)
    ck = Checker(source)
    if not isinstance(data.get("robot"), dict):
        raise ck.fail("robot", "is missing (a robot file holds a [robot] table)")
    return parse_robot(data["robot"], source, _scale(data, ck))


def load(path: str | Path) -> SphericalManipulator:
    """The robot (kinematics) of a file's ``[robot]`` table; see :func:`load_spec`.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    SphericalManipulator
    """
    return load_spec(path).robot


def _joint_range(t: dict[str, Any], ck: Checker, scale: float) -> JointRange | None:
    """``joint_min`` and ``joint_max`` of a ``[robot]`` table (both or neither)."""
    if "joint_min" not in t and "joint_max" not in t:
        return None
    if "joint_min" not in t or "joint_max" not in t:
        missing = "joint_min" if "joint_min" not in t else "joint_max"
        raise ck.fail(f"robot.{missing}", "is missing (give both joint_min and joint_max)")
    lo = ck.per_joint(t["joint_min"], "robot.joint_min", scale=scale)
    hi = ck.per_joint(t["joint_max"], "robot.joint_max", scale=scale)
    try:
        return JointRange(lo, hi)
    except SpmkitError as exc:
        raise ck.fail("robot.joint_max", str(exc)) from None


def _body(table: Any, ck: Checker, robot: SphericalManipulator) -> LegBody:
    """The ``[robot.body]`` table (its masses checked for ``robot``'s links)."""
    b = ck.table(table, "robot.body", _BODY_KEYS)
    for req in ("proximal_sphere", "distal_sphere"):
        if req not in b:
            raise ck.fail(f"robot.body.{req}", "is missing")
    radii = {k: ck.per_joint(b[k], f"robot.body.{k}", positive=True)
             for k in ("proximal_sphere", "distal_sphere")}
    r = ck.number(b.get("link_radius", 0.0), "robot.body.link_radius", nonneg=True)
    unit = ck.text(b.get("unit", ""), "robot.body.unit")
    density = (ck.number(b["density"], "robot.body.density", nonneg=True)
               if "density" in b else None)
    gravity = ck.vector(b["gravity"], "robot.body.gravity") if "gravity" in b else None
    inertias = {key: _rigid_bodies(b[key], f"robot.body.{key}", ck,
                                   key in ("proximal", "distal"))
                for key in ("proximal", "distal", "platform", "payload") if key in b}
    try:
        body = LegBody(radii["proximal_sphere"], radii["distal_sphere"], r, unit, density,
                       gravity, inertias)
        body.mass_model_of(robot)  # the masses of this robot's links, checked now
    except SpmkitError as exc:
        raise ck.fail("robot.body", str(exc)) from None
    return body


def parse_robot(table: Any, source: str = "<robot>", scale: float = 1.0) -> RobotSpec:
    """Build the robot, its working mode, joint range and body from a ``[robot]`` table.

    Parameters
    ----------
    table : dict
        The table, as :func:`tomllib.loads` gives it.
    source : str
        What messages call the file.
    scale : float
        Radians per unit of the file's angles (``pi / 180`` for ``units = "deg"``).

    Returns
    -------
    RobotSpec

    Raises
    ------
    ScenarioError
    """
    ck = Checker(source)
    t = ck.table(table, "robot", ROBOT_KEYS)
    model = ck.choice(t.get("model", AgileEye.name), "robot.model", _MODELS)
    allowed = {"agile-eye": set(), "spm": set(_GEOMETRY), "spm-axes": {"legs"}}[model]
    extra = sorted(set(t) & (set(_GEOMETRY) | {"legs"}) - allowed)
    if extra:
        raise ck.fail(f"robot.{extra[0]}", f"is not a key of robot model {model!r}")
    try:
        if model == "agile-eye":
            robot: SphericalManipulator = AgileEye()
        elif model == "spm":
            missing = [k for k in _GEOMETRY if k not in t]
            if missing:
                raise ck.fail("robot", f"robot model 'spm' needs {', '.join(missing)}")
            vals = [ck.number(t[k], f"robot.{k}", scale=scale) for k in _GEOMETRY]
            robot = SphericalParallelManipulator(*vals)
        else:
            robot = _axes_robot(t, ck, scale)
    except SpmkitError as exc:
        if isinstance(exc, ScenarioError) and str(exc).startswith(source):
            raise
        raise ck.fail("robot", str(exc)) from None
    mode = ck.integer(t.get("working_mode", 0), "robot.working_mode", 0,
                      robot.n_working_modes - 1)
    joint_range = _joint_range(t, ck, scale)
    body = _body(t["body"], ck, robot) if "body" in t else None
    separation = _separation(t, ck, scale, robot)
    robot = robot.with_machine(body=body, joint_range=joint_range, separation=separation)
    return RobotSpec(robot, mode, joint_range, body, separation)


def _separation(t: dict[str, Any], ck: Checker, scale: float, robot: SphericalManipulator
                ) -> tuple[float, float] | None:
    """``[robot] separation_min``, ``separation_max`` (both, file units; a coaxial robot)."""
    keys = ("separation_min", "separation_max")
    if not any(k in t for k in keys):
        return None
    missing = [k for k in keys if k not in t]
    if missing:
        raise ck.fail(f"robot.{missing[0]}", "is missing (give both separation_min and "
                                             "separation_max)")
    lo, hi = (ck.number(t[k], f"robot.{k}", nonneg=True, scale=scale) for k in keys)
    if not lo < hi <= 2 * np.pi:
        raise ck.fail("robot.separation_max", "must be above separation_min and at most "
                                              "360 deg")
    if not robot.coaxial:
        raise ck.fail("robot.separation_min", "separation limits need a coaxial SPM (its "
                                              "three base joints on one axis)")
    return (lo, hi)


def _rigid_bodies(x: Any, field: str, ck: Checker, per_leg: bool) -> Any:
    """A RigidBody of a ``{mass, com, inertia}`` table (or 3 of them, one per leg)."""
    from .dynamics import RigidBody

    if per_leg and isinstance(x, list):
        if len(x) != 3:
            raise ck.fail(field, f"give one table for every leg or 3, got {len(x)}")
        return tuple(_rigid_bodies(t, f"{field}[{i}]", ck, False) for i, t in enumerate(x))
    t = ck.table(x, field, _INERTIA_KEYS)
    if "mass" not in t:
        raise ck.fail(f"{field}.mass", "is missing")
    mass = ck.number(t["mass"], f"{field}.mass", nonneg=True)
    com = ck.vector(t.get("com", [0.0, 0.0, 0.0]), f"{field}.com")
    inertia = t.get("inertia", [0.0] * 6)
    if not (isinstance(inertia, list) and len(inertia) == 6):
        raise ck.fail(f"{field}.inertia", "must be [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] (kg m^2 about "
                                          "the centre of mass, in the body's frame)")
    vals = [ck.number(v, f"{field}.inertia") for v in inertia]
    try:
        return RigidBody(mass, com, vals)
    except SpmkitError as exc:
        raise ck.fail(field, str(exc)) from None


def _axes_robot(t: dict[str, Any], ck: Checker, scale: float) -> AxesSPM:
    legs = t.get("legs")
    if not isinstance(legs, list) or len(legs) != 3:
        n = len(legs) if isinstance(legs, list) else "none"
        raise ck.fail("robot.legs", f"robot model 'spm-axes' needs 3 [[robot.legs]] tables, "
                                    f"got {n}")
    cols: dict[str, list[Any]] = {k: [] for k in _LEG_KEYS}
    for i, leg in enumerate(legs):
        f = f"robot.legs[{i}]"
        lt = ck.table(leg, f, _LEG_KEYS)
        for req in ("base_axis", "platform_axis", "alpha1", "alpha2"):
            if req not in lt:
                raise ck.fail(f"{f}.{req}", "is missing")
        cols["base_axis"].append(ck.vector(lt["base_axis"], f"{f}.base_axis"))
        cols["platform_axis"].append(ck.vector(lt["platform_axis"], f"{f}.platform_axis"))
        for k in ("alpha1", "alpha2"):
            cols[k].append(ck.number(lt[k], f"{f}.{k}", scale=scale))
        cols["zero_direction"].append(ck.vector(lt["zero_direction"], f"{f}.zero_direction")
                                      if "zero_direction" in lt else None)
        cols["joint_offset"].append(ck.number(lt.get("joint_offset", 0.0), f"{f}.joint_offset",
                                              scale=scale))
        d = ck.integer(lt.get("joint_direction", 1), f"{f}.joint_direction", -1, 1)
        if d == 0:
            raise ck.fail(f"{f}.joint_direction", "must be 1 or -1, got 0")
        cols["joint_direction"].append(d)
    zero = cols["zero_direction"]
    if any(z is None for z in zero) and not all(z is None for z in zero):
        raise ck.fail("robot.legs", "give zero_direction for every leg or for none")
    return AxesSPM(np.array(cols["base_axis"]), np.array(cols["platform_axis"]),
                   np.array(cols["alpha1"]), np.array(cols["alpha2"]),
                   zero_directions=None if zero[0] is None else np.array(zero),
                   joint_offsets=np.array(cols["joint_offset"]),
                   joint_directions=np.array(cols["joint_direction"]))


def describe(robot: SphericalManipulator, *, scale: float = 1.0) -> dict[str, Any]:
    """The ``[robot]`` keys of a robot's kinematics (model and geometry, no working mode).

    Parameters
    ----------
    robot : SphericalManipulator
    scale : float
        Radians per unit of the angles written (``pi / 180`` for degrees).

    Returns
    -------
    dict
        ``{"model": ...}`` plus the model's geometry keys; :func:`parse_robot` of it
        (with the same ``scale``) rebuilds an equal robot.
    """
    out: dict[str, Any] = {"model": robot.name}
    if isinstance(robot, SphericalParallelManipulator):
        out |= {k: float(getattr(robot, k)) / scale for k in _GEOMETRY}
    elif isinstance(robot, AxesSPM):
        out["legs"] = [{"base_axis": robot.base_axes[i].tolist(),
                        "platform_axis": robot.platform_axes[i].tolist(),
                        "alpha1": float(robot.alpha1_legs[i]) / scale,
                        "alpha2": float(robot.alpha2_legs[i]) / scale,
                        "zero_direction": robot.zero_directions[i].tolist(),
                        "joint_offset": float(robot.joint_offsets[i]) / scale,
                        "joint_direction": int(robot.joint_directions[i])} for i in range(3)]
    elif not isinstance(robot, AgileEye):
        raise ScenarioError(f"cannot describe a robot of type {type(robot).__name__}")
    return out
