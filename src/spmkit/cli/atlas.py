"""``spmkit atlas``: workspace maps and geometry sweeps."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from .common import (
    EXIT_OK,
    UsageError,
    bundled_scenario,
    emit,
    load_scenario,
    progress,
    seed_type,
    worker_count,
)

__all__ = ["register", "run"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``atlas`` sub-command's arguments."""
    p = sub.add_parser("atlas", parents=[common],
                       help="workspace maps of a robot, and a sweep over geometries")
    p.add_argument("scenario", nargs="?", metavar="SCENARIO",
                   help="a TOML scenario whose robot and working mode to map (default: the "
                        "bundled paper scenario, the Agile Eye)")
    p.add_argument("--out", default="spmkit-atlas", help="output folder")
    p.add_argument("--robot", metavar="FILE.toml",
                   help="map this file's robot (its [robot] table replaces the scenario's)")
    p.add_argument("--mode", type=int, help="working mode (default: the scenario's)")
    p.add_argument("--points", type=int, help="workspace map grid points per axis "
                                               "(default 41)")
    p.add_argument("--pairs", type=int, default=40,
                   help="random start/goal pairs the planner is run on (default 40)")
    p.add_argument("--min-kci", type=float, default=0.1,
                   help="the planner's KCI bound for the pairs (default 0.1)")
    p.add_argument("--no-maps", action="store_true",
                   help="only the sweep (no workspace map, no planner pairs)")
    p.add_argument("--sweep", metavar="SPEC",
                   help='geometries in degrees, e.g. "alpha1=40:100:10,alpha2=40:100:10,'
                        'beta=30:80:10,gamma=30:80:10" (KEY=LO:HI:N or KEY=VALUE; keys '
                        "not given keep the robot's value)")
    p.add_argument("--samples", type=int, default=2048,
                   help="uniform random rotations per geometry of the sweep (default 2048)")
    p.add_argument("--kci-threshold", type=float, default=0.05,
                   help="KCI below this counts as near-singular (default 0.05)")
    p.add_argument("--seed", type=seed_type, default=0)
    p.add_argument("--jobs", type=int, default=-1, help="local processes for the sweep")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run the sweep's chunks on this Dask cluster")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Map the workspace of the scenario's robot and sweep geometries; the exit code."""
    from .. import atlas
    from .._io import atomic_write, check_output_folder, output_transaction

    out = check_output_folder(args.out)
    path = Path(args.scenario) if args.scenario else bundled_scenario()
    if not path.is_file():
        raise UsageError(f"{path}: no such scenario file")
    if args.no_maps and not args.sweep:
        raise UsageError("--no-maps leaves nothing to do without --sweep")
    scenario = load_scenario(path, None, args.robot)
    robot = scenario.robot
    mode = scenario.working_mode if args.mode is None else args.mode
    if not 0 <= mode < robot.n_working_modes:
        raise UsageError(f"--mode must lie in [0, {robot.n_working_modes - 1}]")
    geometry = sweep_spec(args.sweep, robot) if args.sweep else None
    jobs = worker_count(args.jobs, len(geometry) if geometry is not None else 1)
    _check_sizes(args, geometry)
    client = None
    if args.scheduler is not None and geometry is not None:
        from ..batch import connect

        client = connect(args.scheduler)
    summary: dict[str, Any] = atlas.atlas_metadata(
        robot, working_mode=mode, seed=args.seed, scenario=str(path))
    say = (lambda *a: None) if args.quiet or args.json else (
        lambda *a: print(*a, file=sys.stderr))
    try:
        with output_transaction(out) as tmp:
            if not args.no_maps:
                _write_maps(args, tmp, scenario, mode, summary, say)
            if geometry is not None:
                _write_sweep(args, tmp, scenario, mode, geometry, jobs, client, summary, say)
            atomic_write(tmp / "atlas.json", lambda f: json.dump(summary, f, indent=2))
    finally:
        if client is not None:
            client.close()
    emit(args, summary, _summary_text(summary, path, mode, out))
    return EXIT_OK


def _check_sizes(args: argparse.Namespace, geometry: Any) -> None:
    """The sizes and thresholds of the arguments within their ranges (UsageError)."""
    from .. import atlas

    if args.scheduler is not None and geometry is None:
        raise UsageError("--scheduler runs the sweep's chunks on Dask: give --sweep too")
    if args.points is not None and not 3 <= args.points <= atlas.MAX_MAP_POINTS:
        raise UsageError(f"--points must lie in [3, {atlas.MAX_MAP_POINTS}]")
    if not 0 <= args.pairs <= atlas.MAX_PAIRS:
        raise UsageError(f"--pairs must lie in [0, {atlas.MAX_PAIRS}]")
    if not 0 < args.min_kci < 1:
        raise UsageError("--min-kci must lie in (0, 1)")
    if not 16 <= args.samples <= atlas.MAX_SAMPLES:
        raise UsageError(f"--samples must lie in [16, {atlas.MAX_SAMPLES}]")
    if not 0 <= args.kci_threshold < 1:
        raise UsageError("--kci-threshold must lie in [0, 1)")


def _write_maps(args: argparse.Namespace, tmp: Path, scenario: Any, mode: int,
                summary: dict[str, Any], say: Any) -> None:
    """The workspace map and the planner's start-goal pairs, into ``tmp`` and ``summary``."""
    from .. import atlas
    from .._io import atomic_write
    from ..report.atlas_figures import plot_feasibility, plot_workspace_map
    from ..report.figures import save_figure

    robot = scenario.robot
    t0 = time.perf_counter()
    wmap = atlas.workspace_map(robot, mode, args.points or 41,
                               joint_range=scenario.joint_range, body=scenario.body,
                               constraints=scenario.constraints)
    summary["workspace"] = wmap.summary(args.kci_threshold) | {
        "points": len(wmap.phi), "wall_time_s": time.perf_counter() - t0}
    atomic_write(tmp / "workspace_map.npz", lambda f: np.savez_compressed(
        f, phi=wmap.phi, theta=wmap.theta, psi=wmap.psi,
        reachable=wmap.reachable, kci=wmap.kci, distance=wmap.distance,
        **({"in_range": wmap.in_range} if wmap.in_range is not None else {}),
        **({"interference": wmap.interference}
           if wmap.interference is not None else {}),
        **({"constraint_margin": wmap.constraint_margin}
           if wmap.constraint_margin is not None else {}),
        metadata=json.dumps(summary)), binary=True)
    save_figure(plot_workspace_map(wmap, float(scenario.initial_pose[2])),
                tmp / "workspace_map")
    say(f"workspace map: {len(wmap.phi)}^3 poses in "
        f"{summary['workspace']['wall_time_s']:.2f} s")
    t0 = time.perf_counter()
    with progress(args, args.pairs, "planner pairs", "pair") as bar:
        pairs = atlas.feasibility(robot, mode, args.pairs, min_kci=args.min_kci,
                                  seed=args.seed, progress=bar.update,
                                  constraints=scenario.constraints)
    summary["feasibility"] = {
        "pairs": len(pairs), "feasible": sum(r["success"] for r in pairs),
        "min_kci": args.min_kci, "wall_time_s": time.perf_counter() - t0}
    rows = ["start_phi,start_theta,start_psi,goal_phi,goal_theta,goal_psi,"
            "success,detours,wall_time_s"] + [
        ",".join([*(f"{x:.12g}" for x in (*r["start_pose"], *r["goal_pose"])),
                  str(int(r["success"])), str(r["detours"]),
                  f"{r['wall_time_s']:.4f}"]) for r in pairs]
    atomic_write(tmp / "feasibility.csv", lambda f: f.write("\n".join(rows) + "\n"))
    if pairs:
        save_figure(plot_feasibility(pairs), tmp / "feasibility")


def _write_sweep(args: argparse.Namespace, tmp: Path, scenario: Any, mode: int,
                 geometry: Any, jobs: int, client: Any, summary: dict[str, Any],
                 say: Any) -> None:
    """The geometry sweep, into ``tmp`` and ``summary``."""
    from .. import atlas
    from .._io import atomic_write
    from ..report.atlas_figures import plot_sweep
    from ..report.figures import save_figure

    with progress(args, len(geometry), "sweep", "geometry") as bar:
        sweep = atlas.geometry_sweep(
            geometry, working_mode=mode, samples=args.samples,
            kci_threshold=args.kci_threshold, seed=args.seed, client=client,
            jobs=jobs, progress=bar.update, joint_range=scenario.joint_range,
            body=scenario.body, constraints=scenario.constraints)
    summary["sweep"] = {"geometries": len(geometry), "samples": args.samples,
                        "valid": int(sweep.valid.sum()),
                        "kci_threshold": args.kci_threshold,
                        "scheduler": args.scheduler,
                        "wall_time_s": sweep.wall_time_s}
    table = sweep.rows()
    if sweep.valid.any():
        best = int(np.nanargmax(np.where(sweep.valid, sweep.gci, np.nan)))
        summary["sweep"]["best_gci"] = table[best]
    head = list(table[0])
    lines = [",".join(head)] + [",".join(
        f"{r[k]:.10g}" if isinstance(r[k], float) else str(int(r[k]))
        for k in head) for r in table]
    atomic_write(tmp / "sweep.csv", lambda f: f.write("\n".join(lines) + "\n"))
    save_figure(plot_sweep(sweep), tmp / "sweep")
    say(f"sweep: {len(geometry)} geometries in {sweep.wall_time_s:.2f} s")


def _summary_text(summary: dict[str, Any], path: Path, mode: int, out: Path) -> str:
    """The lines printed after an atlas run."""
    text = [f"atlas of {path.name} (working mode {mode}) -> {out}"]
    if "workspace" in summary:
        w = summary["workspace"]
        text.append(f"  reachable {w['reachable_fraction']:.3f} of SO(3), GCI {w['gci']:.4f}, "
                    f"singularity-free {w['singularity_free_fraction']:.3f}")
        f = summary["feasibility"]
        text.append(f"  planner: {f['feasible']}/{f['pairs']} start-goal pairs feasible "
                    f"(min_kci {f['min_kci']})")
    if "sweep" in summary:
        sw = summary["sweep"]
        text.append(f"  sweep: {sw['geometries']} geometries ({sw['valid']} exist) in "
                    f"{sw['wall_time_s']:.2f} s")
        if "best_gci" in sw:
            b = sw["best_gci"]
            text.append("  best GCI {:.4f} at alpha1 {:.4g}, alpha2 {:.4g}, beta {:.4g}, "
                        "gamma {:.4g} deg".format(b["gci"], b["alpha1_deg"], b["alpha2_deg"],
                                                  b["beta_deg"], b["gamma_deg"]))
    return "\n".join(text)


def sweep_spec(text: str, robot: Any) -> Any:
    """The geometries (G, 4) rad of ``--sweep "alpha1=30:120:10,beta=40,..."`` (degrees).

    ``key=lo:hi:n`` is n evenly spaced values from lo to hi, ``key=v`` one
    value; keys not given keep the robot's value.
    """
    from ..atlas import GEOMETRY_KEYS, sweep_grid
    from ..robots.general import SphericalParallelManipulator

    if isinstance(robot, SphericalParallelManipulator):
        own = robot
    else:
        own = SphericalParallelManipulator.agile_eye()
    spec: dict[str, Any] = {k: np.rad2deg(getattr(own, k)) for k in GEOMETRY_KEYS}
    seen = set()
    for item in filter(None, (t.strip() for t in text.split(","))):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or key not in GEOMETRY_KEYS:
            raise UsageError(f"--sweep: expected KEY=VALUE or KEY=LO:HI:N with KEY one of "
                             f"{', '.join(GEOMETRY_KEYS)}, got {item!r}")
        if key in seen:
            raise UsageError(f"--sweep: {key} is given twice")
        seen.add(key)
        parts = value.split(":")
        try:
            if len(parts) == 1:
                spec[key] = float(parts[0])
            elif len(parts) == 3:
                lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
                if not 1 <= n <= 100_000:
                    raise ValueError(f"N must be in [1, 100000], got {n}")
                spec[key] = np.linspace(lo, hi, n)
            else:
                raise ValueError("use VALUE or LO:HI:N")
        except ValueError as exc:
            raise UsageError(f"--sweep: {key}: {exc}") from None
    if not seen:
        raise UsageError("--sweep: give at least one KEY=LO:HI:N")
    return sweep_grid(spec, degrees=True)
