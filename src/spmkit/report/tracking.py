"""What ``spmkit track`` writes: the commanded trajectory, ``track.json``, a figure, a report.

``trajectory.csv``: one row per period (:meth:`~spmkit.online.TrackResult.rows`);
``track.json``: the summary (limit ratios, tracking error, KCI, clearance, statuses,
compute time) with the run's metadata; ``tracking.png``/``.svg``; ``report.html``
with the viewer animating the commanded platform and the target.
"""

from __future__ import annotations

import html
import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write, output_transaction
from .._version import __version__
from ..online import STATUSES, TrackResult
from .html import BASE_STYLE, VIEWER_STYLE, _fmt, _table

__all__ = ["VIEWER_FPS", "plot_tracking", "track_document", "write_track_outputs"]

#: frames per second of the report's viewer
VIEWER_FPS = 50.0
_STATUS_COLORS = {"tracking": "#2ca02c", "holding": "#ff7f0e", "braking": "#d62728",
                  "unreachable": "#9467bd"}


def track_document(result: TrackResult, scenario: Any) -> dict[str, Any]:
    """``track.json``: the summary, the limits, the scenario and the run's metadata."""
    return {"summary": result.summary(), "limits": result.limits.to_dict(),
            "metadata": {"spmkit_version": __version__, "robot": scenario.robot.metadata(),
                         "working_mode": scenario.working_mode,
                         "convention": "joint angles [theta1..3] rad; poses ZYX Euler "
                                       "[phi, theta, psi] rad, in the assembly mode of the "
                                       "start pose, tracked every period",
                         "statuses": list(STATUSES),
                         "status_codes": {str(k): name for k, name in enumerate(STATUSES)},
                         "source": scenario.source},
            "scenario": scenario.to_dict()}


def plot_tracking(result: TrackResult, min_kci: float | None = None) -> Any:
    """Tracking error, limit ratios, KCI and clearance over time, the statuses as bands."""
    from .figures import new_figure

    fig = new_figure(4, 1, (8.0, 9.0))
    ax = fig.axes
    t = result.time
    for a in ax:
        _status_bands(a, t, result.status)
    ax[0].plot(t, result.tracking_error, color="k", lw=1)
    ax[0].set_ylabel("tracking error [rad]")
    lim = result.limits
    for name, x, limit, style in (("velocity", result.velocity, lim.max_velocity, "-"),
                                  ("acceleration", result.acceleration, lim.max_acceleration,
                                   "--"), ("jerk", result.jerk, lim.max_jerk, ":")):
        if limit is not None:
            ax[1].plot(t, np.max(np.abs(x) / limit, axis=1), style, lw=1, label=name)
    ax[1].axhline(1.0, color="r", lw=0.8)
    ax[1].set_ylabel("|x| / limit")
    ax[1].legend(loc="upper right", fontsize=7)
    ax[2].plot(t, result.kci, color="C0", lw=1)
    if min_kci is not None:
        ax[2].axhline(min_kci, color="r", lw=0.8)
    ax[2].set_ylabel("KCI")
    if np.isfinite(result.clearance).any():
        ax[3].plot(t, result.clearance, color="C1", lw=1)
        ax[3].axhline(0.0, color="r", lw=0.8)
    ax[3].set_ylabel("ball clearance [rad]")
    ax[3].set_xlabel("t [s]")
    handles = [__import__("matplotlib.patches", fromlist=["Patch"]).Patch(
        color=c, alpha=0.25, label=s) for s, c in _STATUS_COLORS.items()]
    ax[0].legend(handles=handles, loc="upper right", fontsize=7, ncol=4)
    return fig


def _status_bands(ax: Any, t: Any, status: Any) -> None:
    """Shade the spans of every status but tracking."""
    if not len(t):
        return
    change = np.flatnonzero(status[1:] != status[:-1]) + 1
    edges = np.r_[0, change, len(t)]
    for a, b in itertools.pairwise(edges):
        s = str(status[a])
        if s != "tracking":
            ax.axvspan(t[a], t[b - 1], color=_STATUS_COLORS[s], alpha=0.25, lw=0)


def tracking_frames(result: TrackResult, scenario: Any) -> dict[str, object]:
    """The viewer's frames (:func:`~spmkit.report.viewer.viewer_data`'s keys) at
    ``VIEWER_FPS``: the commanded platform, and the target as ``target_pointer``."""
    from ..metrics import center_distances
    from ..rotations import euler_to_matrix
    from .viewer import MAX_DRAWN_BALLS, mode_text, pointer_directions, robot_label

    step = max(1, round(1.0 / (VIEWER_FPS * result.dt)))
    k = np.r_[np.arange(0, len(result.time), step), len(result.time) - 1]
    k = np.unique(k)
    robot = scenario.robot
    poses = result.pose[k]
    # the legs from the commanded joints and poses (no IK)
    u = robot.base_axes_array
    v = robot.legs.platform_axes_of(euler_to_matrix(poses))
    w = robot.legs.intermediate_axes(result.position[k])
    r5 = lambda a: np.round(np.asarray(a, dtype=np.float64), 5).tolist()  # noqa: E731
    shown = scenario.balls[:MAX_DRAWN_BALLS]
    clear = (center_distances(poses, scenario.ball_centers[:len(shown)],
                              scenario.options.distance).min(axis=0)
             - scenario.ball_radii[:len(shown)]) if shown else []
    balls = [{"name": b.name, "field": scenario.ball_field(i), "kind": b.kind,
              "radius": float(b.radius), "dir": r5(pointer_directions(robot, b.center)),
              "clearance": float(c)} for i, (b, c) in enumerate(zip(shown, clear,
                                                                    strict=True))]
    a1, a2 = robot.link_arcs
    target = pointer_directions(robot, result.target[k])
    return {"fps": VIEWER_FPS, "time": r5(result.time[k]), "u": r5(u), "v": r5(v),
            "w": r5(w), "pointer": r5(pointer_directions(robot, poses)),
            "base_pointer": r5(target), "target_pointer": r5(target),
            "pose": r5(poses), "kci": r5(result.kci[k]), "base_kci": r5(result.kci[k]),
            "kci_definition": "1/cond2(K^-1 J)", "definition": "1/cond2(K^-1 J)",
            "balls": balls, "balls_total": len(scenario.balls), "via_time": [],
            "via_pointer": [], "detours": [], "min_kci": scenario.options.min_kci,
            "arcs_deg": [float(np.rad2deg(a1)), float(np.rad2deg(a2))],
            "mode_text": mode_text(scenario.working_mode), "robot_label": robot_label(robot),
            "body": None, "joints": None}


def render_track_report(doc: dict[str, Any], figure_png: Path | None, viewer: str) -> str:
    """The report page (one string; the figure embedded)."""
    import base64

    s = doc["summary"]
    name = doc["scenario"].get("name") or "scenario"
    ratios = [[k, _fmt(v), "yes" if v <= 1 + 1e-9 else "NO"]
              for k, v in s["limit_ratios"].items()]
    err = s["tracking_error"]
    rows = [["periods", s["periods"]], ["rate [Hz]", _fmt(s["rate_hz"])],
            ["duration [s]", _fmt(s["duration"])],
            ["tracking error: final / median / max [rad]",
             f"{_fmt(err['final'])} / {_fmt(err['median'])} / {_fmt(err['max'])}"],
            ["smallest KCI", _fmt(s["min_kci"])],
            ["smallest ball clearance [rad]", _fmt(s["min_clearance"])],
            *([f"smallest margin: {name}", _fmt(v)]
              for name, v in s.get("min_margins", {}).items()),
            ["compute per period: p50 / p99 / max [ms]",
             " / ".join(_fmt(s["compute_ms"][k]) for k in ("p50", "p99", "max"))]]
    statuses = [[k, v] for k, v in s["statuses"].items()]
    img = ""
    if figure_png is not None and figure_png.is_file():
        data = base64.b64encode(figure_png.read_bytes()).decode("ascii")
        img = (f'<figure style="max-width: 900px"><img style="max-width: 900px" '
               f'alt="tracking" src="data:image/png;base64,{data}"><figcaption>Tracking '
               'error, limit ratios (max over joints), KCI and ball clearance; shaded: '
               'holding (orange), braking (red), unreachable (purple).</figcaption></figure>')
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>spmkit track: {html.escape(name)}</title>
<style>
{BASE_STYLE}{VIEWER_STYLE}</style></head><body>
<h1>spmkit track: {html.escape(name)}</h1>
<p>{html.escape(doc["scenario"].get("description", ""))}</p>
<p>spmkit {html.escape(__version__)}; the tracker's set-points at every period.</p>
<h2>Summary</h2>
{_table(rows, ["measure", "value"])}
<h2>Motion limits (largest |x| / limit)</h2>
{_table(ratios, ["quantity", "ratio", "within"])}
<h2>Statuses (periods)</h2>
{_table(statuses, ["status", "periods"])}
<h2>Viewer</h2>
{viewer}
<h2>Figure</h2>
{img}
<h2>Scenario</h2>
<pre>{html.escape(json.dumps(doc["scenario"], indent=2))}</pre>
</body></html>
"""


def write_track_outputs(result: TrackResult, scenario: Any, out_dir: str | Path, *,
                        figures: bool = True) -> list[Path]:
    """Write ``trajectory.csv``, ``track.json``, the figure and ``report.html`` into
    ``out_dir`` (replaced whole, with a manifest: ``spmkit._io.output_transaction``)."""
    from .viewer import viewer_html

    doc = track_document(result, scenario)
    names, data = result.rows()
    with output_transaction(out_dir) as tmp:
        written = []

        def csv(f: Any) -> None:
            f.write(",".join(names) + "\n")
            np.savetxt(f, data, delimiter=",", fmt="%.12g")

        atomic_write(tmp / "trajectory.csv", csv)
        atomic_write(tmp / "track.json", lambda f: f.write(json.dumps(doc, indent=2)))
        written += [tmp / "trajectory.csv", tmp / "track.json"]
        png = None
        if figures:
            from .figures import save_figure

            paths = save_figure(plot_tracking(result, scenario.options.min_kci),
                                tmp / "tracking")
            written += list(paths)
            png = next((p for p in paths if p.suffix == ".png"), None)
        page = render_track_report(doc, png, viewer_html(tracking_frames(result, scenario)))
        atomic_write(tmp / "report.html", lambda f: f.write(page))
        written.append(tmp / "report.html")
    final = Path(out_dir)
    return [final / p.relative_to(tmp) for p in written] + [final / "manifest.json"]
