"""The interactive WebGL view of the mechanism embedded in ``report.html`` (three.js).

The page stays one file that opens offline: three.js (vendored, MIT, see
``vendor/``), the viewer script and the data (JSON) are inlined; nothing is
fetched.  Every vector is computed here with the exact kinematics (in the base
frame, unit sphere centred on the rotation centre); the script only draws:

* the base, the three actuators on their axes ``u_i``, the proximal links as
  arcs from ``u_i`` to ``w_i`` (arc alpha1) and the distal links from ``w_i`` to
  ``v_i`` (arc alpha2), the moving platform on the ``v_i`` and its pointer (the
  platform's symmetry axis, a camera's optical axis);
* the pointer's path (planned, and the base path as a grey ghost) on an outer
  sphere, with the obstacle and singular balls as keep-out circles of the
  pointing direction (each ball's centre pose's pointer, with the ball's radius
  as angular radius: the pointing-direction shadow of a 3-D ball of
  orientations);
* the KCI along the path, with the current time;
* with a body (``[robot.body]``): each link on its own sphere with its real tube
  radius (scaled together: the largest sphere at radius 1.3), the closest pair
  of links highlighted (red where it is nearer than the clearance) and the
  interference distance in the status line; with joint ranges, the smallest
  joint margin and its joint.

``window.spmkitViewer = {frames, setFrame(i), play(), pause(), highlighted(), state}``
(``highlighted()``: the links drawn highlighted, as ``[leg, link]``); the
WebGL canvas has the id ``spmkit-robot``.
"""

from __future__ import annotations

from importlib import resources
from typing import Any

import numpy as np

from ...planner.measures import PathStats
from ...planner.result import KCI_DEFINITION, PlanResult, report_paths
from ...robots.body import LINK_PAIRS
from ...rotations import euler_to_matrix
from ..html import script_json

__all__ = ["MAX_DRAWN_BALLS", "pointer_directions", "viewer_data", "viewer_html",
           "viewer_section"]

#: At most this many balls are drawn (the closest to the planned path): a 10^4-ball
#: scenario stays readable and light.
MAX_DRAWN_BALLS = 200


def _platform_axis(robot: Any) -> np.ndarray:
    """The platform's symmetry axis in the moving frame (3,): the mean of the v_i0, unit."""
    v0 = robot.legs.platform_axes  # (3, 3), rows v_i at the home pose
    s = v0.sum(axis=0)
    if np.linalg.norm(s) < 1e-9:  # beta = 90 deg: the normal of the platform plane
        s = np.cross(v0[1] - v0[0], v0[2] - v0[0])
    return s / np.linalg.norm(s)


def pointer_directions(robot: Any, poses: np.ndarray) -> np.ndarray:
    """Unit pointer directions (..., 3) of ZYX Euler poses (..., 3): the platform's axis."""
    return euler_to_matrix(np.asarray(poses, dtype=np.float64)) @ _platform_axis(robot)


def mode_text(mode: int) -> str:
    """``"working mode 5 (legs - + -)"``: a working mode and its legs' branches."""
    bits = [(mode >> i) & 1 for i in range(3)]
    return f"working mode {mode} (legs {' '.join('+-'[b] for b in bits)})"


def viewer_data(result: PlanResult,
                paths: tuple[PathStats, PathStats] | None = None) -> dict[str, object]:
    """Frames of the planned motion: joint axes, pointer, KCI (exact FK, mode tracking).

    ``paths``: the planned and base paths' samples, one per frame (default:
    :func:`~spmkit.planner.result.report_paths`).  Vectors are unit, in the base
    frame; ``u`` (3, 3), ``w`` and ``v`` (N, 3, 3) with row i = leg i+1.
    """
    s = result.scenario
    st, base = paths if paths is not None else report_paths(result)
    u, v, w = s.robot.leg_vectors(st.poses, s.working_mode)
    via = result.via
    r5 = lambda a: np.round(np.asarray(a, dtype=np.float64), 5).tolist()  # noqa: E731
    balls = []
    if s.balls:
        rows = st.closest_balls(MAX_DRAWN_BALLS)
        centers = np.array([s.balls[r["index"]].center for r in rows])
        dirs = pointer_directions(s.robot, centers)
        balls = [{"name": r["name"], "field": r["field"], "kind": r["kind"],
                  "radius": float(s.balls[r["index"]].radius), "dir": r5(d),
                  "clearance": float(r["min_clearance"])}
                 for r, d in zip(rows, dirs, strict=True)]
    a1, a2 = s.robot.link_arcs
    return {"fps": (len(st.times) - 1) / s.duration, "time": r5(st.times),
            "u": r5(u[0]), "v": r5(v), "w": r5(w),
            "pointer": r5(pointer_directions(s.robot, st.poses)),
            "base_pointer": r5(pointer_directions(s.robot, base.poses)),
            "pose": r5(st.poses), "kci": r5(st.kci), "base_kci": r5(base.kci),
            "kci_definition": "1/cond2(K^-1 J)", "definition": KCI_DEFINITION,
            "balls": balls, "balls_total": len(s.balls),
            "via_time": r5(via["times"]),
            "via_pointer": r5(pointer_directions(s.robot, np.reshape(via["poses"], (-1, 3)))),
            "detours": [[d.start_time, d.end_time] for d in result.trajectory.detours],
            "min_kci": s.options.min_kci, "arcs_deg": [float(np.rad2deg(a1)),
                                                      float(np.rad2deg(a2))],
            "mode_text": mode_text(s.working_mode), "robot_label": robot_label(s.robot),
            "body": _body_data(s, st.poses), "joints": _joint_data(s, st.theta)}


def _body_data(s: Any, poses: np.ndarray) -> dict[str, object] | None:
    """The links' spheres and tube radius (scaled: the largest sphere drawn at radius
    1.3), and per frame the interference distance and the closest pair."""
    if s.body is None:
        return None
    b = s.body
    radii = np.concatenate([b.proximal_sphere, b.distal_sphere])
    k = 1.3 / float(radii.max())
    d, pair = b.interference_distance(s.robot, poses, s.working_mode, return_pair=True,
                                      on_invalid="nan")
    return {"proximal": (b.proximal_sphere * k).round(5).tolist(),
            "distal": (b.distal_sphere * k).round(5).tolist(),
            "tube": round(b.link_radius * k, 5), "unit": b.unit,
            "clearance": float(s.options.interference_clearance),
            "interference": np.round(np.nan_to_num(d, nan=-np.inf), 6).tolist(),
            "pair": pair.tolist(),
            "pairs": [[list(x) for x in p] for p in LINK_PAIRS],
            "labels": [b.pair_label(i) for i in range(len(LINK_PAIRS))]}


def _joint_data(s: Any, theta: np.ndarray) -> dict[str, object] | None:
    """The joint ranges and, per frame, the smallest margin of the motion's joints (N, 3)
    (their continuous angles, as the ranges are) and its joint."""
    if s.joint_range is None:
        return None
    m = s.joint_range.margins(theta)
    return {"lower": s.joint_range.lower.tolist(), "upper": s.joint_range.upper.tolist(),
            "margin": np.round(np.nan_to_num(m.min(axis=-1), nan=-np.inf), 6).tolist(),
            "joint": (np.argmin(np.nan_to_num(m, nan=-np.inf), axis=-1) + 1).tolist()}


def robot_label(robot: object) -> str:
    """A short name of the robot for the viewer: the model and its geometry."""
    geometry = [getattr(robot, k) for k in ("alpha1", "alpha2", "beta", "gamma")
                if hasattr(robot, k)]
    if len(geometry) == 4:
        return "SPM ({}) deg".format(", ".join(f"{np.rad2deg(g):.4g}" for g in geometry))
    if getattr(robot, "name", "") == "agile-eye":
        return "Agile Eye"
    arcs = getattr(robot, "arcs", None)
    if arcs is not None:  # a robot given by its axes: every leg's arcs
        return "SPM by its axes, arcs ({}) deg".format(
            "; ".join(", ".join(f"{np.rad2deg(a):.4g}" for a in leg) for leg in arcs))
    return str(getattr(robot, "name", type(robot).__name__))


def _asset(name: str) -> str:
    return (resources.files(__package__) / name).read_text(encoding="utf-8")


def viewer_section(result: PlanResult,
                   paths: tuple[PathStats, PathStats] | None = None) -> str:
    """The HTML of the viewer: WebGL canvas, controls, KCI strip, data and scripts."""
    return viewer_html(viewer_data(result, paths))


def viewer_html(frames: dict[str, object]) -> str:
    """The viewer's HTML for frames (the keys of :func:`viewer_data`; with
    ``target_pointer`` (N, 3) a moving target is drawn)."""
    data = script_json(frames)
    three = _asset("vendor/three-spmkit.min.js")
    if "</script" in three.lower() or "<!--" in three:  # pragma: no cover - checked by tests
        raise RuntimeError("the vendored three.js cannot be inlined")
    return f"""<div id="spmkit-viewer">
<div class="spmkit-controls"><button id="spmkit-play" type="button">play</button>
<input id="spmkit-slider" type="range" min="0" value="0" step="1" aria-label="time">
<span id="spmkit-time"></span> <span id="spmkit-mode"></span></div>
<div class="spmkit-stage"><canvas id="spmkit-robot" width="900" height="560"></canvas>
<div id="spmkit-legend"></div></div>
<canvas id="spmkit-kci" width="900" height="170"></canvas>
<script>window.SPMKIT_DATA = {data};</script>
<script>/* three.js r187, MIT licence (c) 2010-2026 three.js authors */
{three}</script>
<script>{_asset("viewer.js")}</script>
</div>"""
