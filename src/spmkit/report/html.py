"""A self-contained HTML report of a plan: scenario, results, figures, and the 3D viewer."""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

from .._version import __version__

__all__ = ["BASE_STYLE", "VIEWER_STYLE", "render_report", "script_json"]

MAX_TABLE_BALLS = 50  #: the report's clearance table lists at most this many (the closest)
_VERIFICATION_LABELS = {
    "samples": "certified samples", "refinement_rounds": "refinement rounds",
    "assembly_mode_continuous": "one assembly mode along the path",
    "certified": "every interval certified",
    "min_margin": "smallest sampled ball margin [rad]",
    "certified_min_margin": "ball margin certified between samples [rad]",
    "goal_pose_error": "goal pose error [rad]", "via_pose_error": "via pose error [rad]",
    "kci_bound": "KCI >= min_kci",
    "c3_continuous": "C3 (C2 time-optimal) at window edges and via times",
    "c3_excess": "largest derivative jump beyond tolerance",
    "endpoint_error": "endpoint error [rad]", "via_error": "via point error [rad]",
    "passed": "passed"}
_CAPTIONS = {
    "fig12_path_euler": "The base and planned paths in ZYX Euler space with every obstacle "
                        "(red) and singular (purple) ball (the paper's Fig. 12).",
    "kci_clearance": "KCI (top) and each ball's clearance (bottom) along the base and planned "
                     "paths; shaded: the detour windows.",
    "joint_curves": "Joint angles, speeds and accelerations of the planned trajectory.",
    "fig10_detour": "The detour in joint space with the plane P of Eq. (14) "
                    "(the paper's Fig. 10)",
    "torque_curves": "Actuator torques of the planned motion (inverse dynamics of the closed "
                     "chain; dotted: the gravity part, dashed: max_torque).",
    "simulation": "The plan replayed in MuJoCo with spmkit's torques as feed-forward and a "
                  "weak PD: joint tracking error and applied torque.",
}
#: The CSS of the 3D viewer (:mod:`spmkit.report.viewer`).
VIEWER_STYLE = """.spmkit-controls { margin: 0.4em 0; }
#spmkit-slider { width: 55%; vertical-align: middle; }
.spmkit-stage { display: flex; gap: 1em; align-items: flex-start; }
#spmkit-robot { width: 100%; max-width: 900px; height: auto; border: 1px solid #ddd; }
#spmkit-kci { width: 100%; max-width: 900px; height: auto; }
#spmkit-legend { font-size: 0.85em; min-width: 170px; }
.spmkit-swatch { display: inline-block; width: 12px; height: 12px; vertical-align: middle; }
.spmkit-note { margin-top: 0.6em; color: #555; max-width: 200px; }
"""
_SCRIPT_ESCAPES = {ord("<"): "\\u003c", ord(">"): "\\u003e", ord("&"): "\\u0026",
                   0x2028: "\\u2028", 0x2029: "\\u2029"}


#: The CSS every spmkit report page starts with.
BASE_STYLE = """body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1160px;
       padding: 0 1em; color: #222; overflow-wrap: anywhere; }
pre { white-space: pre-wrap; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
td, th { border: 1px solid #ccc; padding: 3px 8px; font-size: 0.9em; text-align: left; }
th { background: #f0f0f0; }
figure { display: inline-block; margin: 0.5em; max-width: 520px; vertical-align: top; }
img { max-width: 520px; width: 100%; }
figcaption { font-size: 0.85em; color: #444; }
.ok { color: #1a7f37; } .bad { color: #cf222e; }
"""


def script_json(value: Any) -> str:
    """JSON for inline ``<script>`` text: ``<``, ``>``, ``&``, U+2028/9 as \\u escapes.

    No string of the data (a ball's name, say) can then close the script
    (``</script>``), open a comment (``<!--``) or end a JavaScript line.
    """
    return json.dumps(value, ensure_ascii=False).translate(_SCRIPT_ESCAPES)


def _table(rows: list[list[Any]], header: list[str]) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _section(title: str, rows: list[list[Any]], header: list[str]) -> str:
    """A titled table, or nothing when there are no rows."""
    return f"<h3>{html.escape(title)}</h3>\n{_table(rows, header)}" if rows else ""


def _fmt(x: Any, digits: int = 4) -> str:
    if x is None:
        return "-"
    return f"{x:.{digits}g}" if isinstance(x, float) else str(x)


def _constraint_rows(plan: dict[str, Any]) -> list[list[Any]]:
    """One row per constraint of the scenario: its margin on the straight path, on the
    planned path (where and which item is worst) and certified between samples."""
    ver = plan.get("verification", {}).get("constraints") or {}
    st = plan.get("stats", {}).get("constraints") or {}
    base = plan.get("baseline", {}).get("constraints") or {}
    rows = []
    for key, v in ver.items():
        if v.get("min_margin") is None:  # nothing declared of this kind (no balls)
            continue
        s, b = st.get(key, {}), base.get(key, {})
        unit = v.get("unit", "")
        worst = s.get("worst", "")
        if s.get("t_min") is not None:
            worst = f"{worst} at t = {s['t_min']:.4g} s" if worst else f"t = {s['t_min']:.4g} s"
        rows.append([v.get("title", key), unit, _fmt(b.get("min_margin", "")),
                     _fmt(s.get("min_margin", v.get("min_margin", ""))), worst,
                     _fmt(v.get("certified_min_margin", ""))])
    return rows


def _limit_rows(limits: dict[str, Any]) -> list[list[Any]]:
    """One row per motion limit: the limit and the exact peak per joint, the ratio."""
    def per_joint(values: Any) -> str:
        return ", ".join(_fmt(float(x)) for x in values) if values is not None else ""
    names = {"max_torque": "max torque [N m] (peak sampled at 1 kHz; bound estimated between "
                           "samples)"}
    return [[names.get(name, name.replace("_", " ")), per_joint(r.get("limit")),
             per_joint(r.get("peak")),
             per_joint(r.get("peak_bound")), f"{_fmt(r.get('ratio'))} (joint {r.get('joint')})",
             "yes" if r.get("ok") else "NO"] for name, r in limits.items()]


MAX_LISTED_BALLS = 50  #: the report's scenario listing shows at most this many of each kind
def _shown_scenario(sc: dict[str, Any]) -> dict[str, Any]:
    """The scenario for the report: at most ``MAX_LISTED_BALLS`` balls of each kind
    (plan.json holds them all)."""
    out = dict(sc)
    for key in ("obstacles", "singular_points"):
        items = sc.get(key, [])
        if len(items) > MAX_LISTED_BALLS:
            out[key] = items[:MAX_LISTED_BALLS] + [
                f"... and {len(items) - MAX_LISTED_BALLS} more (plan.json lists every one)"]
    return out


def _simulation_section(sim: dict[str, Any] | None) -> str:
    if not sim:
        return ""
    rows = [["joint tracking error (max) [rad]", _fmt(sim["tracking_error_rad"])],
            ["MuJoCo platform vs spmkit FK of its joints (max) [rad]",
             _fmt(sim["pose_gap_rad"])],
            ["loop-closure violation (max) [m]", _fmt(sim["loop_error_m"])],
            ["steps with a contact between links", sim["contact_steps"]],
            ["peak feed-forward torque [N m]",
             ", ".join(_fmt(x) for x in sim["peak_feedforward_nm"])],
            ["peak PD torque [N m]", ", ".join(_fmt(x) for x in sim["peak_feedback_nm"])],
            ["time step [s], PD bandwidth [Hz]",
             f"{_fmt(sim['gains']['timestep_s'])}, {_fmt(sim['gains']['bandwidth_hz'])}"]]
    return "<h2>Simulation (MuJoCo)</h2>\n" + _table(rows, ["measure", "value"])


def render_report(plan: dict[str, Any], figures: list[Path], viewer_html: str = "") -> str:
    """The report page as one string; PNG figures are embedded as data URIs."""
    sc = plan["scenario"]
    profile = html.escape(str(sc.get("planner", {}).get("profile", "4-5-6-7")))
    status = "feasible, verified" if plan["success"] else f"FAILED: {plan['reason']}"
    detours = [[k + 1, _fmt(d["t0"]), _fmt(d["T_star"]), _fmt(d["L"]), _fmt(d["alpha"]),
                _fmt(d["beta"]), _fmt(d["gamma"]), _fmt(d["mean_kci_window"]), d["avoids"]]
               for k, d in enumerate(plan["detours"])]
    st, base = plan.get("stats", {}), plan.get("baseline", {})
    measures = []
    for key, name in (("min_kci", "min KCI"), ("mean_kci", "mean KCI"),
                      ("joint_path_length", "joint path length [rad]"),
                      ("euler_path_length", "Euler path length [rad]"),
                      ("min_distance_to_singularity", "min distance to singularity [rad]")):
        measures.append([name, _fmt(base.get(key, "")), _fmt(st.get(key, ""))])
    by_clearance = sorted(st.get("clearance", []), key=lambda row: row["min_clearance"])
    base_rows = {row["index"]: row for row in base.get("clearance", [])}
    clear = [[f"{v['name']} ({v['field']})", v["kind"],
              _fmt(base_rows.get(v["index"], {}).get("min_clearance", "")),
              _fmt(v["min_clearance"])] for v in by_clearance[:MAX_TABLE_BALLS]]
    more = len(by_clearance) - len(clear)
    clear_note = (f"<p>The {len(clear)} closest of {len(by_clearance)} balls; every ball's "
                  f"clearance is in plan.json.</p>" if more > 0 else "")
    verification = [[_VERIFICATION_LABELS.get(k, k), _fmt(v)]
                    for k, v in plan.get("verification", {}).items()
                    if k not in ("method", "constraints", "limits") and v is not None]
    constraints = _constraint_rows(plan)
    limits = _limit_rows(plan.get("verification", {}).get("limits") or {})
    method = plan.get("verification", {}).get("method", "")
    imgs = []
    for p in figures:
        if p.suffix == ".png" and p.is_file():
            data = base64.b64encode(p.read_bytes()).decode("ascii")
            caption = _CAPTIONS.get(p.stem.split("_detour_")[0] if "_detour_" in p.stem
                                    else p.stem, p.stem)
            if "_detour_" in p.stem:
                caption = f"{caption} (detour {p.stem.rsplit('_', 1)[-1]})"
            imgs.append(f'<figure><img alt="{html.escape(caption)}" '
                        f'src="data:image/png;base64,{data}"><figcaption>'
                        f'{html.escape(caption)}</figcaption></figure>')
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>spmkit plan: {html.escape(sc.get("name") or "scenario")}</title>
<style>
{BASE_STYLE}{VIEWER_STYLE}</style></head><body>
<h1>spmkit plan: {html.escape(sc.get("name") or "scenario")}</h1>
<p>{html.escape(sc.get("description", ""))}</p>
<p class="{"ok" if plan["success"] else "bad"}"><b>{html.escape(status)}</b> &mdash;
FK used for planning: {html.escape(plan["fk"])}; planning time {plan["wall_time_s"]:.3f} s;
{plan["iterations"]} iterations, {plan.get("backtracks", 0)} backtracks; spmkit {__version__}.</p>
<h2>Detours (Eq. 16)</h2>
{_table(detours, ["#", "t0* [s]", "T* [s]", "L", "alpha", "beta", "gamma", "mean KCI (window)",
                  "avoids"])}
<h2>Straight path vs planned path</h2>
<p>{html.escape(plan["kci_definition"])}.</p>
{_table(measures, ["measure", f"straight {profile} path", "planned path"])}
{_table(clear, ["ball", "kind", "straight path: min clearance [rad]",
                "planned: min clearance [rad]"])}
{clear_note}
<h2>Verification</h2>
<p>{html.escape(method)}.</p>
{_table(verification, ["check", "result"])}
{_section("Constraints", constraints, ["constraint", "unit", "straight path: min margin",
                                       "planned: min margin",
                                       "planned: closest to its bound",
                                       "planned: margin certified between samples"])}
{_section("Motion limits (rad/s, rad/s², rad/s³, N m per joint)", limits,
          ["quantity", "limit", "planned: exact peak", "certified bound", "peak / limit",
           "respected"])}
{_simulation_section(plan.get("simulation"))}
<h2>Viewer</h2>
{viewer_html or "<p>(viewer not included)</p>"}
{"<h2>Figures</h2>" + "".join(imgs) if imgs else ""}
<h2>Scenario</h2>
<pre>{html.escape(json.dumps(_shown_scenario(sc), indent=2))}</pre>
</body></html>
"""
