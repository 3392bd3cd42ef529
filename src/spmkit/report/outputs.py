"""Everything ``spmkit plan`` writes for one scenario, each file atomically."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .._io import atomic_write, output_transaction
from .._version import __version__
from ..planner.result import PlanResult, report_paths
from ..trajectory.export import write_csv, write_json, write_npz, write_ros_yaml

__all__ = ["LARGE_DOCUMENT_BALLS", "plan_document", "write_plan_outputs"]

#: Above this many balls plan.json is written compact in one go (the C encoder; indented
#: or streamed JSON is encoded by pure Python: 15 s for 10^5 balls)
LARGE_DOCUMENT_BALLS = 2000


def plan_document(result: PlanResult) -> dict[str, Any]:
    """``plan.json``: every diagnostic of the result plus the metadata of the run."""
    doc = result.to_dict()
    doc["via"] = result.via
    doc["metadata"] = {"spmkit_version": __version__, "robot": result.scenario.robot.metadata(),
                       "working_mode": result.scenario.working_mode,
                       "convention": "joint angles [theta1..3] rad; poses ZYX Euler "
                                     "[phi, theta, psi] rad, in the assembly mode of the "
                                     "start pose, tracked along the motion",
                       "source": result.scenario.source}
    return doc


def torque_document(result: PlanResult, times: Any) -> dict[str, Any] | None:
    """The actuator torques of the plan at ``times`` (and their dense peaks), or None
    without masses."""
    sc = result.scenario
    if sc.body is None or not sc.body.has_masses:
        return None
    from ..planner.torques import torque_profile

    # the dense peaks: the verification's torque row has them, when there is a limit
    row = (result.verification.limits or {}).get("max_torque")
    if row is None:
        dense = torque_profile(sc, result.trajectory)
        row = {"peak": dense.peak.tolist(), "peak_bound": dense.bound.tolist()}
    at = torque_profile(sc, result.trajectory, times=times)
    masses = sc.body.mass_model_of(sc.robot)
    return {"unit": "N m", "times": at.times.tolist(), "torque": at.torque.tolist(),
            "gravity_torque": at.gravity.tolist(), "peak": row["peak"],
            "peak_bound": row["peak_bound"],
            "max_torque": (sc.limits.max_torque.tolist() if sc.limits is not None
                           and sc.limits.max_torque is not None else None),
            "masses": masses.to_dict()}


def write_plan_outputs(result: PlanResult, out_dir: str | Path, *, rate: float = 100.0,
                       figures: bool = True, viewer: bool = True,
                       simulation: Any = None) -> list[Path]:
    """Write trajectory files, ``plan.json``, figures (PNG, SVG) and ``report.html``.

    The files are written into a temporary folder that then replaces ``out_dir``
    whole, with a ``manifest.json`` (see ``spmkit._io.output_transaction``):
    ``out_dir`` must be absent, empty or an earlier spmkit output folder
    (:class:`~spmkit.errors.OutputError` otherwise).  Returns the final paths.
    """
    with output_transaction(out_dir) as tmp:
        written = write_all(result, tmp, rate=rate, figures=figures, viewer=viewer,
                             simulation=simulation)
    final = Path(out_dir)
    return [final / p.relative_to(tmp) for p in written] + [final / "manifest.json"]


def _write_trajectory(sample: Any, doc: dict[str, Any], out: Path, rate: float,
                      success: bool) -> list[Path]:
    """The sampled trajectory as CSV, JSON, NPZ and ROS YAML (and the via points' CSV)."""
    via = doc["via"]
    meta = doc["metadata"] | {"rate_hz": rate, "success": success, "via": via}
    write_csv(sample, out / "trajectory.csv")
    write_json(sample, out / "trajectory.json", meta)
    write_npz(sample, out / "trajectory.npz", meta)
    notes = [f"via point {k}: t = {t:.9g} s, joints {list(q)} rad, pose {list(p)} rad"
             for k, (t, q, p) in enumerate(zip(via["times"], via["joints"], via["poses"],
                                               strict=True))]
    write_ros_yaml(sample, out / "trajectory_ros.yaml", comments=notes)
    written = [out / n for n in ("trajectory.csv", "trajectory.json", "trajectory.npz",
                                 "trajectory_ros.yaml")]
    if via["times"]:  # the CSV holds samples only: the via points get their own file
        rows = ["time,theta1,theta2,theta3,phi,theta,psi"] + [
            ",".join(f"{x:.12g}" for x in (t, *q, *p))
            for t, q, p in zip(via["times"], via["joints"], via["poses"], strict=True)]
        atomic_write(out / "via_points.csv", lambda f: f.write("\n".join(rows) + "\n"))
        written.append(out / "via_points.csv")
    return written


def _write_figures(result: PlanResult, paths: Any, torques: Any, simulation: Any,
                   out: Path) -> list[Path]:
    """The plan's figures (the paths, KCI, joints, detours; torques and the simulation
    where given), each as PNG and SVG."""
    from .figures import (
        plot_detour_geometry,
        plot_joint_trajectory,
        plot_kci,
        plot_path_3d,
        save_figure,
    )

    figs = {"fig12_path_euler": plot_path_3d(result, paths),
            "kci_clearance": plot_kci(result, paths),
            "joint_curves": plot_joint_trajectory(result.trajectory)}
    if torques is not None:
        from .figures import plot_torques

        figs["torque_curves"] = plot_torques(torques)
    if simulation is not None:
        from .figures import plot_simulation

        figs["simulation"] = plot_simulation(simulation)
    for k in range(len(result.trajectory.detours)):
        figs[f"fig10_detour_{k + 1}"] = plot_detour_geometry(result, k)
    written: list[Path] = []
    for name, fig in figs.items():
        written += save_figure(fig, out / name)
    return written


def write_all(result: PlanResult, out: Path, *, rate: float, figures: bool,
               viewer: bool, simulation: Any = None) -> list[Path]:
    """Write every output of a plan into the folder ``out`` (plan.json, the trajectory
    files at ``rate`` Hz, report.html, the figures and the viewer when asked); the paths
    written."""
    doc = plan_document(result)
    sample = result.trajectory.sample(rate)
    torques = torque_document(result, sample.time)
    if torques is not None:
        doc["torques"] = torques
    if simulation is not None:
        doc["simulation"] = simulation.to_dict()
    written = _write_trajectory(sample, doc, out, rate, result.success)
    # indented for a reader; a large document (thousands of balls) compact, in C
    big = len(result.scenario.balls) > LARGE_DOCUMENT_BALLS
    atomic_write(out / "plan.json",
                 lambda f: f.write(json.dumps(doc) if big else json.dumps(doc, indent=2)))
    written.append(out / "plan.json")
    if simulation is not None:
        import numpy as np

        def dump(f: Any) -> None:
            np.savez(f, times=simulation.times, planned=simulation.planned,
                     simulated=simulation.simulated, torque=simulation.torque,
                     feedback=simulation.feedback)

        atomic_write(out / "simulation.npz", dump, binary=True)
        written.append(out / "simulation.npz")
    paths = report_paths(result) if figures or viewer else None  # one sampling for all
    fig_paths = _write_figures(result, paths, torques, simulation, out) if figures else []
    written += fig_paths
    viewer_html = ""
    if viewer:
        from .viewer import viewer_section

        viewer_html = viewer_section(result, paths)
    from .html import render_report

    page = render_report(doc, fig_paths, viewer_html)
    atomic_write(out / "report.html", lambda f: f.write(page))
    written.append(out / "report.html")
    return written
