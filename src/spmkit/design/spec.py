"""The design problem: a TOML file of design variables, the workspace and the objective.

::

    units = "deg"              # of every angle of the file (default "rad")
    name = "camera head"       # optional
    [robot]
    model = "spm"              # the symmetric 3-RRR SPM
    alpha1 = [45, 110]         # a range [min, max] is a design variable, a number is fixed
    alpha2 = [45, 110]
    beta = [0, 90]             # (0 and 180 themselves are no geometry: the search avoids
    gamma = [0, 90]            #  them; gamma = 0 is the coaxial SPM)
    # working_mode = 0         # optional: fix it; default: the design chooses the best
    # joint_min, joint_max     # optional: joint ranges every pose must keep
    # [robot.body]             # optional: the link tubes (as in a robot file)
    [workspace]                # the orientations every design must reach
    tilt = 40                  #   the platform's axis within 40 deg of the symmetry axis
    torsion = [-30, 30]        #   optional (default: every torsion)
    [design]
    objective = "min_kci"      # maximise the least KCI; or "mean_kci" (the GCI), or
                               #   "max_torque" (minimise the largest static joint torque)
    min_kci = 0.2              # required at every orientation of the workspace
    interference_clearance = 0.0   # with [robot.body]: the legs' tubes at least this apart
    max_torque = 0.5           # N m, every joint's static torque (needs [robot.body] with
                               #   masses and gravity, e.g. a payload)
    evaluations = 800          # the search's budget of design evaluations
    tolerance = 0.01           # the certificate's relative gap (default 0.01; mean_kci
                               #   0.03; max_torque 0.01)
    seed = 0

:func:`load_design` reads a file, :func:`parse_design` a table; both raise
:class:`~spmkit.errors.ScenarioError` naming the file and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import Checker, read_toml
from ..errors import ScenarioError, SpmkitError
from ..robots.description import parse_robot
from .certificate import Requirements
from .workspace import Workspace

__all__ = ["GEOMETRY", "MAX_EVALUATIONS", "OBJECTIVES", "DesignSpec", "geometry_table",
           "load_design", "parse_design"]

GEOMETRY = ("alpha1", "alpha2", "beta", "gamma")
OBJECTIVES = ("min_kci", "mean_kci", "max_torque")
MAX_EVALUATIONS = 100_000
#: the certificate's default relative gap per objective
TOLERANCES = {"min_kci": 0.01, "mean_kci": 0.03, "max_torque": 0.01}
_TOP = {"units", "name", "robot", "workspace", "design"}
_ROBOT = {"model", "alpha1", "alpha2", "beta", "gamma", "working_mode", "joint_min",
          "joint_max", "body"}
_WORKSPACE = {"tilt", "torsion"}
_DESIGN = {"objective", "min_kci", "interference_clearance", "evaluations", "tolerance",
           "seed", "max_torque"}
#: Each geometry key's range of definition (rad): (least, greatest, the ends allowed)
_LIMITS = {"alpha1": (0.0, math.pi, False), "alpha2": (0.0, math.pi, False),
           "beta": (0.0, math.pi, False), "gamma": (0.0, math.pi, True)}


@dataclass(frozen=True)
class DesignSpec:
    """A design problem (angles in rad).

    Attributes
    ----------
    variables : tuple of (str, float, float)
        The design variables: geometry key, least and greatest value.
    fixed : dict of str to float
        The geometry keys that are given.
    workspace : Workspace
    objective : {"min_kci", "mean_kci", "max_torque"}
    requirements : Requirements
        ``min_kci``, joint ranges, body and clearance, ``max_torque``.
    working_mode : int or None
        None: every mode is tried.
    evaluations : int
        The search's budget.
    tolerance : float
        The certificate's relative gap.
    seed : int
    name : str
    units : {"rad", "deg"}
        The file's angle unit (the designed robot's file is written in it).
    robot_table : dict
        The file's ``[robot]`` table without the geometry (joint ranges, body).
    source : str
    """

    variables: tuple[tuple[str, float, float], ...]
    fixed: dict[str, float]
    workspace: Workspace
    objective: str = "min_kci"
    requirements: Requirements = field(default_factory=Requirements)
    working_mode: int | None = None
    evaluations: int = 800
    tolerance: float = 0.01
    seed: int = 0
    name: str = ""
    units: str = "rad"
    robot_table: dict[str, Any] = field(default_factory=dict)
    source: str = "<design>"

    @property
    def names(self) -> tuple[str, ...]:
        """The variables' keys."""
        return tuple(v[0] for v in self.variables)

    @property
    def bounds(self) -> list[tuple[float, float]]:
        """The variables' (least, greatest) (rad)."""
        return [(v[1], v[2]) for v in self.variables]

    @property
    def modes(self) -> tuple[int, ...]:
        """The working modes a design may take."""
        return tuple(range(8)) if self.working_mode is None else (self.working_mode,)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (angles in degrees)."""
        ws = self.workspace
        return {"name": self.name, "source": self.source,
                "variables": {k: [math.degrees(lo), math.degrees(hi)]
                              for k, lo, hi in self.variables},
                "fixed_deg": {k: math.degrees(v) for k, v in self.fixed.items()},
                "workspace": {"tilt_deg": math.degrees(ws.tilt),
                              "torsion_deg": [math.degrees(t) for t in ws.torsion],
                              "axis": list(ws.axis)},
                "objective": self.objective, "min_kci": self.requirements.min_kci,
                "interference_clearance": self.requirements.clearance,
                "max_torque_nm": self.requirements.max_torque,
                "joint_range": (None if self.requirements.joint_range is None
                                else self.requirements.joint_range.to_dict()),
                "body": self.requirements.body is not None,
                "working_mode": self.working_mode, "evaluations": self.evaluations,
                "tolerance": self.tolerance, "seed": self.seed}


def load_design(path: str | Path) -> DesignSpec:
    """The :class:`DesignSpec` of a TOML file (see the module docstring).

    Raises
    ------
    ScenarioError
        No such file, not TOML, or a wrong field (the message names both).
    """
    return parse_design(read_toml(path), str(Path(path)))


def _geometry(t: dict[str, Any], ck: Checker, scale: float
              ) -> tuple[list[tuple[str, float, float]], dict[str, float]]:
    variables, fixed = [], {}
    for k in GEOMETRY:
        if k not in t:
            raise ck.fail(f"robot.{k}", "is missing (a number, or a range [min, max])")
        lo_lim, hi_lim, closed = _LIMITS[k]
        if isinstance(t[k], list):
            if len(t[k]) != 2:
                raise ck.fail(f"robot.{k}", f"a range is [min, max], got {len(t[k])} values")
            lo, hi = (ck.number(x, f"robot.{k}", scale=scale) for x in t[k])
            if not lo < hi:
                raise ck.fail(f"robot.{k}", "the range is empty (give min < max)")
            if lo < lo_lim - 1e-12 or hi > hi_lim + 1e-12:
                raise ck.fail(f"robot.{k}", "the range must lie within [0, 180] deg")
            variables.append((k, max(lo, lo_lim), min(hi, hi_lim)))
        else:
            x = ck.number(t[k], f"robot.{k}", scale=scale)
            if not (lo_lim < x < hi_lim or (closed and x == lo_lim)):
                raise ck.fail(f"robot.{k}", "must lie in (0, 180) deg"
                              + (" (0 allowed)" if closed else ""))
            fixed[k] = x
    if not variables:
        raise ck.fail("robot", "has no design variable: give at least one geometry key a "
                               "range [min, max]")
    return variables, fixed


def _workspace(data: dict[str, Any], ck: Checker, scale: float) -> Workspace:
    if "workspace" not in data:
        raise ck.fail("workspace", "is missing (tilt, and optionally torsion)")
    w = ck.table(data["workspace"], "workspace", _WORKSPACE)
    if "tilt" not in w:
        raise ck.fail("workspace.tilt", "is missing")
    tilt = ck.number(w["tilt"], "workspace.tilt", positive=True, scale=scale)
    if not tilt < math.pi:
        raise ck.fail("workspace.tilt", "must lie in (0, 180) deg")
    torsion = (-math.pi, math.pi)
    if "torsion" in w:
        lo, hi = ck.vector(w["torsion"], "workspace.torsion", 2, scale=scale)
        if not -math.pi - 1e-12 <= lo < hi <= math.pi + 1e-12:
            raise ck.fail("workspace.torsion", "must be [min, max] with -180 <= min < max "
                                               "<= 180 deg")
        torsion = (max(lo, -math.pi), min(hi, math.pi))
    return Workspace(tilt, torsion, (0.0, 0.0, 1.0))


def parse_design(data: Any, source: str = "<design>") -> DesignSpec:
    """The :class:`DesignSpec` of a parsed TOML document (see the module docstring)."""
    ck = Checker(source)
    top = ck.table(data, "", _TOP)
    units = ck.choice(top.get("units", "rad"), "units", ("rad", "deg"))
    scale = math.pi / 180 if units == "deg" else 1.0
    name = ck.text(top.get("name", ""), "name")
    if "robot" not in top:
        raise ck.fail("robot", "is missing (model = \"spm\" and its geometry)")
    t = ck.table(top["robot"], "robot", _ROBOT)
    ck.choice(t.get("model", "spm"), "robot.model", ("spm",))
    variables, fixed = _geometry(t, ck, scale)
    machine = {k: v for k, v in t.items() if k not in GEOMETRY and k != "working_mode"}
    # the machine (joint ranges, body) checked by the robot parser, on a middle design
    middle = {**fixed, **{k: 0.5 * (lo + hi) for k, lo, hi in variables}}
    probe = {"model": "spm", **{k: middle[k] / scale for k in GEOMETRY}, **machine}
    try:
        probed = parse_robot(probe, source, scale)
    except ScenarioError:
        raise
    except SpmkitError as exc:
        raise ck.fail("robot", str(exc)) from None
    mode = (ck.integer(t["working_mode"], "robot.working_mode", 0, 7)
            if "working_mode" in t else None)
    d = ck.table(top.get("design", {}), "design", _DESIGN)
    objective = ck.choice(d.get("objective", "min_kci"), "design.objective", OBJECTIVES)
    max_torque = (ck.number(d["max_torque"], "design.max_torque", positive=True)
                  if "max_torque" in d else None)
    statics = Requirements(body=probed.body).static
    for needs, fld in ((max_torque is not None, "design.max_torque"),
                       (objective == "max_torque", "design.objective")):
        if needs and not statics:
            raise ck.fail(fld, "static torques need [robot.body] with masses (a density, "
                               "or the bodies' masses) and gravity")
    min_kci = ck.number(d.get("min_kci", 0.0), "design.min_kci", nonneg=True)
    if not min_kci < 1:
        raise ck.fail("design.min_kci", "must lie in [0, 1)")
    clearance = ck.number(d.get("interference_clearance", 0.0),
                          "design.interference_clearance", nonneg=True)
    if "interference_clearance" in d and probed.body is None:
        raise ck.fail("design.interference_clearance", "needs [robot.body] (the link tubes)")
    evaluations = ck.integer(d.get("evaluations", 800), "design.evaluations", 20,
                             MAX_EVALUATIONS)
    tolerance = ck.number(d.get("tolerance", TOLERANCES[objective]), "design.tolerance",
                          positive=True)
    if not tolerance < 0.5:
        raise ck.fail("design.tolerance", "must lie in (0, 0.5)")
    seed = ck.integer(d.get("seed", 0), "design.seed", 0)
    req = Requirements(min_kci, probed.joint_range, probed.body, clearance,
                       max_torque=max_torque)
    return DesignSpec(tuple(variables), fixed, _workspace(top, ck, scale), objective, req,
                      mode, evaluations, tolerance, seed, name, units, dict(machine), source)


def geometry_table(parameters: dict[str, float], units: str) -> dict[str, float]:
    """The geometry keys of a ``[robot]`` table in ``units`` (from rad)."""
    scale = 180 / math.pi if units == "deg" else 1.0
    return {k: float(np.round(parameters[k] * scale, 12)) for k in GEOMETRY}
