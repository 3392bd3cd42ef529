"""The interactive 3D viewer embedded in ``report.html`` (plain JavaScript on a canvas).

It needs no server, no library and no network: the page carries its data as
JSON and the script inline.  ``window.spmkitViewer`` exposes the state
(``state.frame``, ``play()``, ``pause()``, ``setFrame(k)``) for tests.
"""

from __future__ import annotations

from importlib import resources

import numpy as np

from ...planner.measures import PathStats
from ...planner.result import KCI_DEFINITION, PlanResult, report_paths, via_points
from ..html import script_json

__all__ = ["viewer_data", "viewer_section"]



def viewer_data(result: PlanResult,
                paths: tuple[PathStats, PathStats] | None = None) -> dict[str, object]:
    """Frames of the planned motion: leg vectors, poses, KCI (exact FK, mode tracking).

    ``paths``: the planned and base paths' samples, one per frame (default:
    :func:`~spmkit.planner.result.report_paths`).
    """
    s = result.scenario
    st, base = paths if paths is not None else report_paths(result)
    u, v, w = s.robot.leg_vectors(st.poses, s.working_mode)
    via = via_points(s, result.trajectory)
    r6 = lambda a: np.round(np.asarray(a), 6).tolist()  # noqa: E731
    fps = (len(st.times) - 1) / s.duration
    return {"fps": fps, "time": r6(st.times), "u": r6(u[0]), "v": r6(v), "w": r6(w),
            "pose": r6(st.poses), "base_pose": r6(base.poses), "kci": r6(st.kci),
            "base_kci": r6(base.kci), "kci_definition": "1/cond2(K^-1 J)",
            "balls": [b.to_dict() for b in s.balls], "definition": KCI_DEFINITION,
            "via_time": r6(via["times"]), "via_pose": r6(via["poses"]),
            "robot_label": _label(s.robot)}


def _label(robot: object) -> str:
    """A short name of the robot for the viewer: the model and its geometry."""
    geometry = [getattr(robot, k) for k in ("alpha1", "alpha2", "beta", "gamma")
                if hasattr(robot, k)]
    if not geometry:
        return "Agile Eye"
    return "SPM ({}) deg".format(", ".join(f"{np.rad2deg(g):.4g}" for g in geometry))


def viewer_section(result: PlanResult,
                   paths: tuple[PathStats, PathStats] | None = None) -> str:
    """The HTML of the viewer: canvases, controls, data and script."""
    script = (resources.files(__package__) / "viewer.js").read_text(encoding="utf-8")
    data = script_json(viewer_data(result, paths))
    return f"""<div id="spmkit-viewer">
<div><button id="spmkit-play" type="button">play</button>
<input id="spmkit-slider" type="range" min="0" value="0" step="1" style="width:60%">
<span id="spmkit-time"></span></div>
<canvas id="spmkit-robot" width="460" height="460"></canvas>
<canvas id="spmkit-path" width="460" height="460"></canvas>
<canvas id="spmkit-kci" width="930" height="220"></canvas>
<script>window.SPMKIT_DATA = {data};</script>
<script>{script}</script>
</div>"""
