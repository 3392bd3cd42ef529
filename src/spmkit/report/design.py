"""The outputs of a design: design.toml, design.json, scenario.toml, figures, report.html.

``design.toml`` is the winner as a robot file (``units`` and ``[robot]``, the keys of a
scenario's, loadable by :func:`spmkit.robots.load` and ``--robot``); ``scenario.toml``
a motion across the workspace for it (``spmkit plan`` plans it, inside the workspace as
a ``[workspace]`` constraint); ``report.html`` one page: the certificate, convergence,
the winner's KCI over the workspace, the best designs, the Pareto front of the score
against compactness and the viewer of the winner touring the workspace's boundary.
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from .html import BASE_STYLE, VIEWER_STYLE, _fmt, _table

__all__ = ["design_frames", "design_robot_file", "design_scenario_file", "plot_convergence",
           "plot_kci_map", "plot_pareto", "render_design_report", "write_design_outputs"]

_CAPTIONS = {
    "convergence": "The search: every design's grid score (dots) and the best so far (line); "
                   "a negative score misses a requirement on the grid.",
    "kci_map": "The winner's KCI over the workspace (tilt outward, azimuth around) at the "
               "least, middle and greatest torsion; the certified bound holds everywhere.",
    "pareto": "Grid score against compactness (alpha1 + alpha2) of every design that meets "
              "the requirements on the grid; the line: the Pareto front; the star: the "
              "winner (its certified value in red).",
}


def _robot_table(result: Any) -> dict[str, Any]:
    from ..design.spec import geometry_table

    spec = result.spec
    return {"model": "spm", **geometry_table(result.parameters, spec.units),
            "working_mode": int(result.working_mode), **spec.robot_table}


def design_robot_file(result: Any) -> str:
    """design.toml: the winner as a robot file (a comment says how it was made)."""
    import tomli_w

    c = result.certificate
    sense = "<=" if result.spec.objective == "max_torque" else ">="
    return (f"# designed by spmkit {__version__} ({result.evaluations} evaluations, seed "
            f"{result.seed}); certified over the workspace: {result.spec.objective} {sense} "
            f"{c.value:.6g}, KCI >= {c.min_kci_lower:.6g}\n"
            + tomli_w.dumps({"units": result.spec.units, "robot": _robot_table(result)}))


def design_scenario_file(result: Any) -> str:
    """scenario.toml: the winner and a motion across its workspace, kept in it."""
    import tomli_w

    spec = result.spec
    ws = spec.workspace
    scale = 180 / math.pi if spec.units == "deg" else 1.0
    mid = 0.5 * (ws.torsion[0] + ws.torsion[1]) if not ws.full_torsion else 0.0
    ends = ws.rotations(np.array([[math.pi, 0.5 * ws.tilt, mid], [0.0, 0.5 * ws.tilt, mid]]))
    from ..rotations import matrix_to_euler

    start, goal = (np.round(e * scale, 9).tolist() for e in matrix_to_euler(ends))
    workspace: dict[str, Any] = {"tilt": round(ws.tilt * scale, 9)}
    if not ws.full_torsion:
        workspace["torsion"] = [round(t * scale, 9) for t in ws.torsion]
    planner: dict[str, Any] = {"fk": "exact"}
    if spec.requirements.min_kci > 0:
        planner["min_kci"] = spec.requirements.min_kci
    if spec.requirements.body is not None:
        planner["interference_clearance"] = spec.requirements.clearance
    # a scan for the tracker (spmkit track) about the workspace's centre: yaw within the
    # torsion range, pitch and roll within the tilt cone
    half = 0.5 * (ws.torsion[1] - ws.torsion[0]) if not ws.full_torsion else math.pi / 2
    target = {"kind": "lissajous", "center": [round(mid * scale, 9), 0.0, 0.0],
              "amplitudes": [round(0.6 * half * scale, 9), round(0.45 * ws.tilt * scale, 9),
                             round(0.45 * ws.tilt * scale, 9)],
              "frequencies": [0.3, 0.4, 0.5],
              "phases": [0.0, round(math.pi / 2 * scale, 9), round(math.pi / 4 * scale, 9)],
              "duration": 6.0}
    limits = {k: round(v * scale, 9) for k, v in (("max_velocity", 3.0),
                                                  ("max_acceleration", 30.0),
                                                  ("max_jerk", 1000.0))}
    return (f"# a motion and a scan across the workspace of the robot designed by spmkit "
            f"{__version__}\n# (spmkit plan scenario.toml, spmkit track scenario.toml)\n"
            + tomli_w.dumps({"name": spec.name or "design", "units": spec.units,
                             "description": "across the designed workspace, inside it",
                             "robot": _robot_table(result),
                             "motion": {"start_pose": start, "goal_pose": goal,
                                        "duration": 2.0, "avoidance_duration": 0.5},
                             "planner": planner, "limits": limits, "workspace": workspace,
                             "target": target}))


def _score_label(objective: str) -> str:
    return ("grid score: 1 / (1 + largest static torque [N m])" if objective == "max_torque"
            else f"grid score ({objective})")


def plot_convergence(result: Any) -> Any:
    """Every design's score and the best so far, against the evaluation count."""
    import matplotlib.pyplot as plt

    s = result.history[:, -1]
    fig, ax = plt.subplots(figsize=(6.4, 3.6), constrained_layout=True)
    k = np.arange(1, len(s) + 1)
    ax.plot(k, np.maximum(s, -1.05), ".", ms=2.5, color="0.6", label="design (clipped at -1)")
    ax.plot(k, np.maximum.accumulate(s), color="C0", lw=1.6, label="best so far")
    from ..design.search import certified_score

    ax.axhline(certified_score(result.spec.objective, result.objective), color="C3", ls="--",
               lw=1, label="certified winner")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(_score_label(result.spec.objective))
    ax.set_ylim(max(-1.05, float(np.percentile(s, 5)) - 0.05), 1.0)
    ax.legend(fontsize=8, loc="lower right")
    return fig


def kci_map(result: Any, tilts: int = 25, azimuths: int = 72) -> tuple[Any, ...]:
    """The winner's KCI on a tilt x azimuth grid at three torsions: the torsions (3,),
    tilts (T,), azimuths (A,) and the KCI (3, T, A) (NaN: unreachable)."""
    from ..rotations import matrix_to_euler

    ws = result.spec.workspace
    lo, hi = ws.torsion
    torsions = np.array([lo, 0.5 * (lo + hi), hi]) if not ws.full_torsion else np.array(
        [-math.pi / 2, 0.0, math.pi / 2])
    tilt = np.linspace(0.0, ws.tilt, tilts)
    phi = np.linspace(-math.pi, math.pi, azimuths)
    grid = np.stack(np.meshgrid(torsions, tilt, phi, indexing="ij"), -1)[..., [2, 1, 0]]
    e = matrix_to_euler(ws.rotations(grid.reshape(-1, 3)))
    k = result.robot.kci(e, result.working_mode, on_invalid="nan")
    return torsions, tilt, phi, k.reshape(len(torsions), tilts, azimuths)


def plot_kci_map(result: Any) -> Any:
    """Three polar maps of the winner's KCI (tilt as the radius), one per torsion."""
    import matplotlib.pyplot as plt

    torsions, tilt, phi, k = kci_map(result)
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.6), subplot_kw={"projection": "polar"},
                             constrained_layout=True)
    top = float(np.nanmax(k)) if np.isfinite(k).any() else 1.0
    for ax, sig, kk in zip(axes, torsions, k, strict=True):
        mesh = ax.pcolormesh(phi, np.degrees(tilt), kk, shading="auto", vmin=0.0, vmax=top,
                             cmap="viridis")
        ax.set_title(f"torsion {math.degrees(sig):.3g} deg", fontsize=9)
        ax.tick_params(labelsize=7)
    fig.colorbar(mesh, ax=list(axes), shrink=0.8, label="KCI")
    return fig


def plot_pareto(result: Any) -> Any:
    """Grid score against alpha1 + alpha2 of the feasible designs, with the front."""
    import matplotlib.pyplot as plt

    from ..design.search import pareto_front

    spec = result.spec
    h = result.history[result.history[:, -1] >= 0]
    fig, ax = plt.subplots(figsize=(6.4, 3.6), constrained_layout=True)
    if len(h):
        g = {k: np.full(len(h), v) for k, v in spec.fixed.items()}
        g |= {k: h[:, i] for i, k in enumerate(spec.names)}
        ax.plot(np.degrees(g["alpha1"] + g["alpha2"]), h[:, -1], ".", ms=3, color="0.6",
                label="designs (grid score)")
        front = pareto_front(result)
        ax.step([p["alpha1_plus_alpha2_deg"] for p in front], [p["score"] for p in front],
                where="post", color="C0", lw=1.5, label="Pareto front")
    size = math.degrees(result.parameters["alpha1"] + result.parameters["alpha2"])
    ax.plot([size], [result.score], "*", ms=12, color="C1", label="winner")
    from ..design.search import certified_score

    ax.plot([size], [certified_score(spec.objective, result.objective)], "_", ms=16, mew=2,
            color="C3", label="certified")
    ax.set_xlabel("alpha1 + alpha2 [deg] (compactness)")
    ax.set_ylabel(_score_label(spec.objective))
    ax.legend(fontsize=8, loc="lower right")
    return fig


def design_frames(result: Any, frames: int = 240) -> dict[str, object]:
    """The viewer's frames: the winner touring the workspace's boundary (full tilt, the
    azimuth once around, the torsion swinging between its ends)."""
    from ..rotations import matrix_to_euler
    from .viewer import mode_text, pointer_directions, robot_label

    ws = result.spec.workspace
    robot = result.robot
    s = np.linspace(0.0, 1.0, frames)
    lo, hi = ws.torsion if not ws.full_torsion else (-math.pi / 2, math.pi / 2)
    sigma = 0.5 * (lo + hi) + 0.5 * (hi - lo) * np.sin(4 * math.pi * s)
    angles = np.stack([-math.pi + 2 * math.pi * s, np.full(frames, ws.tilt), sigma], -1)
    rots = ws.rotations(angles)
    poses = matrix_to_euler(rots)
    q = robot.ik(poses, result.working_mode, on_invalid="nan")
    good = np.isfinite(q).all(axis=1)
    poses, q, rots = poses[good], q[good], rots[good]
    u = robot.base_axes_array
    v = robot.legs.platform_axes_of(rots)
    w = robot.legs.intermediate_axes(q)
    kci = robot.kci_from_joints(q, poses) if len(q) else np.empty(0)
    r5 = lambda a: np.round(np.asarray(a, dtype=np.float64), 5).tolist()  # noqa: E731
    t = np.linspace(0.0, 8.0, len(poses))
    pointer = pointer_directions(robot, poses)
    a1, a2 = robot.link_arcs
    return {"fps": 30.0, "time": r5(t), "u": r5(u), "v": r5(v), "w": r5(w),
            "pointer": r5(pointer), "base_pointer": r5(pointer), "pose": r5(poses),
            "kci": r5(kci), "base_kci": r5(kci), "kci_definition": "1/cond2(K^-1 J)",
            "definition": "1/cond2(K^-1 J)", "balls": [], "balls_total": 0,
            "via_time": [], "via_pointer": [], "detours": [],
            "min_kci": result.spec.requirements.min_kci,
            "arcs_deg": [math.degrees(a1), math.degrees(a2)],
            "mode_text": mode_text(result.working_mode), "robot_label": robot_label(robot),
            "body": None, "joints": None}


def render_design_report(doc: dict[str, Any], figures: list[Path], viewer: str) -> str:
    """The report page (one string; PNG figures embedded)."""
    spec, c = doc["spec"], doc["certificate"]
    name = spec.get("name") or "design"
    status = ("certified" if c["proven"] else f"NOT certified: {c['reason']}")
    params = [[k.removesuffix("_deg"), _fmt(v, 6)] for k, v in doc["parameters_deg"].items()]
    params.append(["working mode", doc["working_mode"]])
    sense = "<=" if doc["objective"]["name"] == "max_torque" else ">="
    cert = [["objective", f"{doc['objective']['name']} {sense} {_fmt(c['value'], 6)}"],
            ["KCI everywhere >=", _fmt(c["min_kci_lower"], 6)],
            ["on the boxes' centres", _fmt(c["sampled"], 6)],
            ["boxes", c["cells"]],
            ["box radius [rad]", f"{c['min_radius_rad']:.3g} .. {c['max_radius_rad']:.3g}"],
            *[[f"margin: {k}", _fmt(v, 6)] for k, v in c["margins"].items()],
            *([["static joint torques <= [N m]", _fmt(c["max_static_torque_nm"], 6)]]
              if c.get("max_static_torque_nm") is not None else []),
            ["proof time [s]", _fmt(c["seconds"], 3)]]
    best = [[k + 1, *(_fmt(r[f"{g}_deg"], 5) for g in ("alpha1", "alpha2", "beta", "gamma")),
             _fmt(r["score"], 5)] for k, r in enumerate(doc["best_designs"])]
    certified = [[_fmt(r["alpha1_deg"], 5), _fmt(r["alpha2_deg"], 5), _fmt(r["beta_deg"], 5),
                  _fmt(r["gamma_deg"], 5), r["working_mode"], _fmt(r["score"], 5),
                  "yes" if r["certificate"]["proven"] else r["certificate"]["reason"],
                  _fmt(r["certificate"]["value"], 6)] for r in doc["certified_designs"]]
    imgs = []
    for p in figures:
        if p.suffix == ".png" and p.is_file():
            data = base64.b64encode(p.read_bytes()).decode("ascii")
            cap = _CAPTIONS.get(p.stem, p.stem)
            imgs.append(f'<figure><img alt="{html.escape(cap)}" src="data:image/png;base64,'
                        f'{data}"><figcaption>{html.escape(cap)}</figcaption></figure>')
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>spmkit design: {html.escape(name)}</title>
<style>
{BASE_STYLE}{VIEWER_STYLE}</style></head><body>
<h1>spmkit design: {html.escape(name)}</h1>
<p class="{"ok" if c["proven"] else "bad"}"><b>{html.escape(status)}</b> &mdash;
{doc["evaluations"]} designs evaluated (seed {doc["seed"]}), {doc["seconds"]:.2f} s;
spmkit {__version__}.</p>
<h2>The winner</h2>
{_table(params, ["parameter", "value [deg]"])}
<h2>Certificate</h2>
<p>{html.escape(c["method"])}. Every orientation of the workspace (tilt &le;
{_fmt(spec["workspace"]["tilt_deg"], 5)} deg, torsion in
{html.escape(str([round(t, 4) for t in spec["workspace"]["torsion_deg"]]))} deg) has an inverse
kinematics solution in the working mode, with the values below or better.</p>
{_table(cert, ["proven", "value"])}
<h2>Designs certified</h2>
{_table(certified, ["alpha1", "alpha2", "beta", "gamma", "mode", "grid score", "proven",
                    "certified value"])}
<h2>Best designs evaluated (grid scores)</h2>
{_table(best, ["#", "alpha1", "alpha2", "beta", "gamma", "score"])}
<h2>Figures</h2>
{"".join(imgs)}
<h2>Viewer: the winner along the workspace's boundary</h2>
{viewer}
<h2>Design problem</h2>
<pre>{html.escape(json.dumps(spec, indent=2))}</pre>
</body></html>
"""


def write_design_outputs(result: Any, out: Path, *, figures: bool = True) -> list[Path]:
    """Every output of ``result`` into the folder ``out`` (already made; the caller swaps
    it in whole)."""
    from .._io import atomic_write
    from .figures import save_figure
    from .viewer import viewer_html

    doc = result.to_dict()
    written = [atomic_write(out / "design.toml",
                            lambda f: f.write(design_robot_file(result))),
               atomic_write(out / "scenario.toml",
                            lambda f: f.write(design_scenario_file(result))),
               atomic_write(out / "design.json",
                            lambda f: json.dump(doc, f, indent=2, allow_nan=False))]
    pngs: list[Path] = []
    if figures:
        import matplotlib.pyplot as plt

        for stem, plot in (("convergence", plot_convergence), ("kci_map", plot_kci_map),
                           ("pareto", plot_pareto)):
            fig = plot(result)
            pngs += save_figure(fig, out / stem, formats=("png",))
            plt.close(fig)
    page = render_design_report(doc, pngs, viewer_html(design_frames(result)))
    written.append(atomic_write(out / "report.html", lambda f: f.write(page)))
    return written + pngs
