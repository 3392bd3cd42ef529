"""The ``spmkit`` command line.

Every sub-command validates its input first.  A user mistake prints one line
``spmkit: error: ...`` on stderr and exits with code 2 (no traceback unless
``--debug``); an infeasible plan exits with 1.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from ._version import __version__
from .errors import PlanningError, SpmkitError
from .planner.scenario import CHOICES

EXIT_OK, EXIT_INFEASIBLE, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_TERMINATED = 143


class UsageError(SpmkitError):
    """A command-line argument is wrong."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit code 2), like every other user mistake."""

    def error(self, message: str) -> NoReturn:
        print(f"spmkit: error: {message} (see '{self.prog} --help')", file=sys.stderr)
        sys.exit(EXIT_USAGE)


def _number_type(*, positive: bool) -> Any:
    """An argparse type: a finite number (> 0 if ``positive``); argparse names the option."""
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        if not math.isfinite(x) or (positive and x <= 0):
            raise argparse.ArgumentTypeError(
                f"must be a finite number{' > 0' if positive else ''}, got {text!r}")
        return x

    return parse


_positive_float = _number_type(positive=True)
_finite_float = _number_type(positive=False)


def _robot(name: str) -> Any:
    from . import robots

    try:
        return robots.get(name)
    except SpmkitError as exc:  # "spm" needs a geometry, which no option gives yet
        raise UsageError(f"--robot: {exc}") from None


def _read_triples(args: argparse.Namespace, what: str) -> np.ndarray:
    """The 3 values on the command line, or the rows of ``--csv FILE``."""
    if args.csv is not None:
        if args.values:
            raise UsageError(f"give either 3 {what} values or --csv, not both")
        path = Path(args.csv)
        if not path.is_file():
            raise UsageError(f"{path}: no such file")
        try:
            data = np.loadtxt(path, delimiter=",", ndmin=2, comments="#")
        except ValueError as exc:
            raise UsageError(f"{path}: not a CSV of numbers ({exc})") from None
        if data.shape[1] != 3:
            raise UsageError(f"{path}: expected 3 columns, found {data.shape[1]}")
        return data
    if len(args.values) != 3:
        raise UsageError(f"expected 3 {what} values, got {len(args.values)}")
    try:
        return np.array([float(v) for v in args.values])
    except ValueError as exc:
        raise UsageError(f"{what} values must be numbers ({exc})") from None


def _emit(args: argparse.Namespace, payload: dict[str, Any], text: str) -> None:
    if args.json:
        print(json.dumps(payload, indent=2))
    else:
        print(text)


def _fmt(row: Sequence[float]) -> str:
    return "  ".join(f"{x: .10f}" for x in row)


def cmd_ik(args: argparse.Namespace) -> int:
    robot = _robot(args.robot)
    euler = _read_triples(args, "Euler-angle")
    modes = range(robot.n_working_modes) if args.mode == "all" else [int(args.mode)]
    result = {m: robot.ik(euler, m, degrees=args.degrees) for m in modes}
    unit = "deg" if args.degrees else "rad"
    payload = {"euler": euler.tolist(), "unit": unit,
               "joint_angles": {str(m): t.tolist() for m, t in result.items()}}
    lines = [f"# IK of ZYX Euler [phi, theta, psi] ({unit}); joint angles [theta1..3]"]
    for m, t in result.items():
        for row in np.atleast_2d(t):
            lines.append(f"mode {m}: {_fmt(row)}")
    _emit(args, payload, "\n".join(lines))
    return EXIT_OK


def cmd_fk(args: argparse.Namespace) -> int:
    robot = _robot(args.robot)
    theta = _read_triples(args, "joint-angle")
    modes = robot.fk(theta, degrees=args.degrees)
    unit = "deg" if args.degrees else "rad"
    payload = {"joint_angles": theta.tolist(), "unit": unit,
               "assembly_modes": modes.tolist(),
               "order": ["box", "box*Rx(pi)", "box*Ry(pi)", "box*Rz(pi)"]}
    names = ["box       ", "box*Rx(pi)", "box*Ry(pi)", "box*Rz(pi)"]
    lines = [f"# FK of joint angles ({unit}): ZYX Euler [phi, theta, psi] of the 4 assembly modes"]
    for k, block in enumerate(np.reshape(modes, (-1, 4, 3))):
        if theta.ndim == 2:
            lines.append(f"row {k}:")
        lines += [f"{names[i]}  {_fmt(block[i])}" for i in range(4)]
    _emit(args, payload, "\n".join(lines))
    return EXIT_OK


def cmd_kci(args: argparse.Namespace) -> int:
    robot = _robot(args.robot)
    euler = _read_triples(args, "Euler-angle")
    kci = robot.kci(euler, matrix=args.matrix, norm=args.norm, degrees=args.degrees)
    dist = robot.distance_to_singularity(euler, degrees=args.degrees)
    payload = {"euler": euler.tolist(), "kci": np.asarray(kci).tolist(),
               "distance_to_singularity_rad": np.asarray(dist).tolist(),
               "definition": f"1/cond_{args.norm}({args.matrix})"}
    lines = [f"# KCI = 1/cond_{args.norm}({args.matrix}), distance to singularity (rad)"]
    lines += [f"kci {k:.10f}  distance {d:.10f}"
              for k, d in zip(np.atleast_1d(kci), np.atleast_1d(dist), strict=True)]
    _emit(args, payload, "\n".join(lines))
    return EXIT_OK


def _progress_bar(args: argparse.Namespace, total: int | None, desc: str) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="epoch", disable=args.quiet or args.json,
                file=sys.stderr, leave=False)


def cmd_train(args: argparse.Namespace) -> int:
    try:
        from .neural.defaults import RECIPES, train_default
        from .neural.training import _jax

        _jax()
    except ImportError as exc:
        raise UsageError(f"{exc}") from None
    kinds = list(RECIPES) if args.trainer == "all" else [args.trainer]
    out_dir = Path(args.out)
    if args.robot:
        return _train_for_scenario(args, kinds, out_dir)
    summary = {}
    for kind in kinds:
        recipe = RECIPES[kind]
        bar = _progress_bar(args, recipe.get("max_epochs"), f"train {kind}")
        last = [0]

        def progress(epoch: int, mse: float, bar: Any = bar, last: list[int] = last) -> None:
            bar.update(epoch - last[0])
            last[0] = epoch
            bar.set_postfix(mse=f"{mse:.3e}")

        model = train_default(kind, args.seed, shared=not args.per_mode, progress=progress)
        bar.close()
        path = model.save(out_dir / f"{kind}.npz")
        acc = model.metadata["accuracy"]
        summary[kind] = {"path": str(path), "seconds": model.metadata["training_seconds"],
                         "rms_deg": acc["network"]["0"]["geodesic_deg"]["rms"],
                         "refined_max_rad": acc["refined"]["0"]["max_error_rad"]}
    lines = [f"{k}: {v['path']}  {v['seconds']:.1f} s  network RMS {v['rms_deg']:.4f} deg  "
             f"refined max {v['refined_max_rad']:.2e} rad" for k, v in summary.items()]
    _emit(args, summary, "\n".join(lines))
    return EXIT_OK


def _train_for_scenario(args: argparse.Namespace, kinds: list[str], out_dir: Path) -> int:
    """``spmkit train --robot SCENARIO.toml``: networks for that scenario's robot and mode."""
    from .neural import NeuralFK
    from .planner import Scenario

    scenario = Scenario.from_file(args.robot)
    summary = {}
    for kind in kinds:
        model = NeuralFK.train(scenario.robot, kind, args.seed,
                               working_modes=(scenario.working_mode,))
        path = model.save(out_dir / f"{Path(args.robot).stem}-{kind}.npz")
        acc = model.metadata["accuracy"]
        m = str(scenario.working_mode)
        summary[kind] = {"path": str(path), "seconds": model.metadata["training_seconds"],
                         "workspace": model.workspace.to_dict(),
                         "rms_deg": acc["network"][m]["geodesic_deg"]["rms"],
                         "refined_max_rad": acc["refined"][m]["max_error_rad"]}
    lines = [f"{k}: {v['path']}  {v['seconds']:.1f} s  network RMS {v['rms_deg']:.4f} deg  "
             f"refined max {v['refined_max_rad']:.2e} rad" for k, v in summary.items()]
    _emit(args, summary, "\n".join(lines))
    return EXIT_OK


def _bundled_scenario() -> Path:
    from importlib import resources

    return Path(str(resources.files("spmkit.scenarios") / "paper.toml"))


def _scenario_paths(items: list[str]) -> list[Path]:
    if not items:
        return [_bundled_scenario()]
    out: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = sorted(p.glob("*.toml"))
            if not found:
                raise UsageError(f"{p}: no .toml scenario files in this folder")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise UsageError(f"{p}: no such scenario file or folder")
    return out


def _load_scenario(path: Path, rate: float | None) -> Any:
    """The validated scenario of ``path``, with the ``--rate`` override applied."""
    from .planner import Scenario

    scenario = Scenario.from_file(path)
    if rate is not None:
        scenario = scenario.with_options(rate=rate).validate()
    return scenario


def plan_file(path: Path, out_dir: Path, fk: str | None, rate: float | None,
              figures: bool) -> dict[str, Any]:
    """Plan the scenario file ``path`` and write all outputs into ``out_dir``.

    The unit of work of ``spmkit plan`` (one task per scenario in a batch);
    returns the summary row (JSON-serialisable).  ``out_dir`` is replaced whole
    when the outputs are complete (see :func:`spmkit.report.outputs.write_plan_outputs`).
    """
    from .planner import plan
    from .report.outputs import write_plan_outputs

    scenario = _load_scenario(path, rate)
    result = plan(scenario, fk=fk)
    write_plan_outputs(result, out_dir, rate=max(scenario.options.rate, 100.0), figures=figures)
    return {"scenario": str(path), "name": scenario.name or path.stem, "out": str(out_dir),
            "success": result.success, "reason": result.reason, "error": None, "fk": result.fk,
            "wall_time_s": result.wall_time,
            "detours": [d.to_dict() for d in result.detours],
            "min_kci": result.stats.min_kci, "mean_kci": result.stats.mean_kci,
            "min_clearance": result.stats.min_clearance,
            "joint_path_length": result.stats.joint_path_length}


def _error_row(path: Path, out_dir: Path, exc: BaseException) -> dict[str, Any]:
    return {"scenario": str(path), "name": path.stem, "out": str(out_dir), "success": False,
            "reason": "", "error": str(exc), "fk": None, "wall_time_s": 0.0, "detours": []}


def _plan_task(path: Path, out_dir: Path, fk: str | None, rate: float | None,
               figures: bool) -> dict[str, Any]:
    """:func:`plan_file` that reports a user mistake (or an I/O error) as its row."""
    try:
        return plan_file(path, out_dir, fk, rate, figures)
    except (SpmkitError, OSError) as exc:
        return _error_row(path, out_dir, exc)


def _num(x: float | None, spec: str) -> str:
    return "n/a" if x is None else format(x, spec)


def _summary(rows: list[dict[str, Any]]) -> str:
    lines = []
    for r in rows:
        if r.get("error"):
            lines.append(f"{r['name']}: ERROR: {r['error']}")
            continue
        head = (f"{r['name']}: {'feasible, verified' if r['success'] else 'NO FEASIBLE PLAN'} "
                f"(fk={r['fk']}, {r['wall_time_s']:.2f} s) -> {r['out']}")
        lines.append(head)
        if not r["success"]:
            lines.append(f"  reason: {r['reason']}")
            continue
        if r["detours"]:
            lines.append("  detour  t0*[s]  T*[s]       L     alpha      beta     gamma  "
                         "meanKCI  avoids")
        else:
            lines.append("  no detour needed: the straight 4-5-6-7 path is free")
        for k, d in enumerate(r["detours"], 1):
            lines.append(f"  {k:6d}  {d['t0']:6.3f}  {d['T_star']:5.2f}  {d['L']:6g}  "
                         f"{d['alpha']:8.4f}  {d['beta']:8.4f}  {d['gamma']:8.4f}  "
                         f"{d['mean_kci_window']:7.4f}  {d['avoids']}")
        clearance = ("no obstacles or singular points" if r["min_clearance"] is None
                     else f"min clearance {r['min_clearance']:.4f} rad")
        lines.append(f"  {clearance}, KCI min {_num(r['min_kci'], '.4f')} "
                     f"mean {_num(r['mean_kci'], '.4f')}, joint path length "
                     f"{_num(r['joint_path_length'], '.4f')} rad")
    return "\n".join(lines)


def _worker_count(jobs: int, tasks: int) -> int:
    """joblib-style ``--jobs`` (N > 0 workers, -1 all CPUs, -2 all but one, ...), capped."""
    cpus = os.cpu_count() or 1
    if jobs == 0:
        raise UsageError("--jobs must be a positive number of workers, or -1 for all CPUs")
    n = jobs if jobs > 0 else cpus + 1 + jobs
    if n < 1:
        raise UsageError(f"--jobs {jobs} leaves no worker on {cpus} CPUs")
    return max(1, min(n, cpus, tasks))


def cmd_plan(args: argparse.Namespace) -> int:
    from ._io import check_output_folder

    paths = _scenario_paths(args.scenarios)
    out = check_output_folder(args.out)
    if len(paths) == 1:  # one scenario: its outputs go into --out itself
        _load_scenario(paths[0], args.rate)  # every mistake before any work
        rows = [plan_file(paths[0], out, args.fk, args.rate, not args.no_figures)]
    else:
        names = [p.stem for p in paths]
        if len(set(names)) != len(names):
            raise UsageError("scenario file names must be unique within a batch")
        for p in paths:
            check_output_folder(out / p.stem)
        rows_by_path: dict[Path, dict[str, Any]] = {}
        todo = []
        for p in paths:  # every scenario is validated first; a bad one is its own row
            try:
                _load_scenario(p, args.rate)
                todo.append(p)
            except SpmkitError as exc:
                rows_by_path[p] = _error_row(p, out / p.stem, exc)
        workers = _worker_count(args.jobs, max(len(todo), 1))
        tasks = [(p, out / p.stem, args.fk, args.rate, not args.no_figures) for p in todo]
        if workers == 1 or len(todo) <= 1:
            done = [_plan_task(*t) for t in tasks]
        else:
            from joblib import Parallel, delayed

            done = Parallel(n_jobs=workers, verbose=0 if args.quiet or args.json else 5)(
                delayed(_plan_task)(*t) for t in tasks)
        rows_by_path.update(zip(todo, done, strict=True))
        rows = [rows_by_path[p] for p in paths]
    _emit(args, {"plans": rows}, _summary(rows))
    errors = [r for r in rows if r.get("error")]
    failed = [r for r in rows if not r["success"] and not r.get("error")]
    bad = errors or failed
    if bad:
        first = bad[0]
        what = f"error in {first['scenario']}: {first['error']}" if errors else (
            f"no feasible plan for {first['name']}: {_short(first['reason'])}")
        print(f"spmkit: {what}" + (f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""),
              file=sys.stderr)
        return EXIT_USAGE if errors else EXIT_INFEASIBLE
    return EXIT_OK


def _short(text: str, limit: int = 400) -> str:
    """One line of at most ``limit`` characters."""
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


def cmd_view(args: argparse.Namespace) -> int:
    import webbrowser

    page = Path(args.dir) / "report.html" if Path(args.dir).is_dir() else Path(args.dir)
    if not page.is_file():
        raise UsageError(f"{page}: no report.html here (run spmkit plan --out DIR first)")
    print(page.resolve().as_uri())
    if not args.no_browser:
        webbrowser.open(page.resolve().as_uri())
    return EXIT_OK


def cmd_figures(args: argparse.Namespace) -> int:
    from .neural import NeuralFK
    from .planner import Scenario, plan
    from .report import figures as F

    out = Path(args.out)
    result = plan(Scenario.from_file(_bundled_scenario()), fk="exact")
    model = NeuralFK.load_default(args.model)
    figs = dict(zip(("fig03_exact_vs_network_3d", "fig04_phi_theta", "fig05_phi_psi"),
                    F.plot_neural_comparison(model), strict=True))
    figs["fig06_training_performance"] = F.plot_training_performance(model)
    figs["fig07_singular_set"] = F.plot_singular_set()
    figs["fig08_avoidance_term"] = F.plot_avoidance_term("fig8")
    figs["fig09_avoidance_term"] = F.plot_avoidance_term("fig9")
    if result.trajectory.detours:  # Fig. 10 shows a detour: the bundled scenario has three
        figs["fig10_detour_geometry"] = F.plot_detour_geometry(result, 0)
    figs["fig11_procedure"] = F.plot_procedure()
    figs["joint_curves"] = F.plot_joint_trajectory(result.trajectory)
    figs["fig12_path_euler"] = F.plot_path_3d(result)
    figs["kci_clearance"] = F.plot_kci(result)
    written = []
    for name, fig in figs.items():
        written += [str(p) for p in F.save_figure(fig, out / name)]
    _emit(args, {"figures": written}, "\n".join(written))
    return EXIT_OK


def cmd_singularities(args: argparse.Namespace) -> int:
    import numpy as np

    from ._io import atomic_write
    from .report.figures import _figure, save_figure

    robot = _robot(args.robot)
    n = args.points
    if n < 2 or n > 2000:
        raise UsageError("--points must be in 2..2000")
    lim = np.deg2rad(args.limit) if args.degrees else args.limit
    axis = np.linspace(-lim, lim, n)
    phi, theta = np.meshgrid(axis, axis, indexing="ij")
    psi = np.full_like(phi, np.deg2rad(args.psi) if args.degrees else args.psi)
    euler = np.stack([phi, theta, psi], -1)
    from tqdm import tqdm

    kci = np.empty(phi.shape)
    dist = np.empty(phi.shape)
    for i in tqdm(range(n), desc="KCI map", disable=args.quiet or args.json, file=sys.stderr,
                  leave=False):
        kci[i] = robot.kci(euler[i])
        dist[i] = robot.distance_to_singularity(euler[i])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "kci_map.npz", lambda f: np.savez(f, phi=phi, theta=theta, psi=psi,
                 kci=kci, distance_to_singularity=dist), binary=True)
    fig = _figure(1, 1, (6.5, 5.5))
    ax = fig.axes[0]
    im = ax.pcolormesh(phi, theta, kci, shading="auto", cmap="viridis")
    ax.contour(phi, theta, dist, levels=[0.05], colors="r", linewidths=0.8)
    fig.colorbar(im, ax=ax, label="KCI = 1/cond2(K^-1 J)")
    ax.set_xlabel("phi [rad]")
    ax.set_ylabel("theta [rad]")
    ax.set_title(f"KCI map at psi = {psi.flat[0]:.3f} rad (red: 0.05 rad from singular)")
    paths = [str(p) for p in save_figure(fig, out / "kci_map")] + [str(out / "kci_map.npz")]
    _emit(args, {"files": paths, "min_kci": float(kci.min())}, "\n".join(paths))
    return EXIT_OK


def _add_triple(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("values", nargs="*", metavar="X", help=f"three {what} (rad unless --degrees)")
    p.add_argument("--csv", metavar="FILE", help="a CSV file with one row of 3 values per line")
    p.add_argument("--degrees", action="store_true", help="angles in degrees (input and output)")
    p.add_argument("--robot", default="agile-eye", help="robot model (default: agile-eye)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="spmkit",
        description="Kinematics and trajectory planning for spherical parallel manipulators.")
    parser.add_argument("--version", action="version", version=f"spmkit {__version__}")
    common = _Parser(add_help=False)
    common.add_argument("--json", action="store_true", help="machine-readable JSON output")
    common.add_argument("--quiet", action="store_true", help="no progress output")
    common.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("ik", parents=[common], help="inverse kinematics of a pose")
    _add_triple(p, "ZYX Euler angles phi theta psi")
    p.add_argument("--mode", default="all", choices=["all", *map(str, range(8))],
                   help="working mode 0..7 (bit i: leg i+1 on its second branch), or all")
    p.set_defaults(func=cmd_ik)

    p = sub.add_parser("fk", parents=[common], help="forward kinematics (all assembly modes)")
    _add_triple(p, "joint angles theta1 theta2 theta3")
    p.set_defaults(func=cmd_fk)

    p = sub.add_parser("kci", parents=[common], help="conditioning index of a pose")
    _add_triple(p, "ZYX Euler angles phi theta psi")
    p.add_argument("--matrix", default="K^-1 J", choices=["K^-1 J", "J"])
    p.add_argument("--norm", default="2", choices=["2", "frobenius"])
    p.set_defaults(func=cmd_kci)

    p = sub.add_parser("plan", parents=[common],
                       help="plan a trajectory (default: the bundled paper scenario)")
    p.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                   help="TOML scenario files or folders of them (run in parallel)")
    p.add_argument("--out", default="spmkit-out", help="output folder (default: ./spmkit-out)")
    p.add_argument("--fk", choices=CHOICES["fk"],
                   help="forward kinematics used for planning (default: the scenario's)")
    p.add_argument("--rate", type=_positive_float,
                   help="planning sample rate in Hz (default: the scenario's, 100)")
    p.add_argument("--jobs", type=int, default=-1,
                   help="parallel workers for batches (default -1: all CPUs; capped by the "
                        "CPUs and the number of scenarios)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG/SVG figures")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("view", parents=[common], help="open a plan's report.html and viewer")
    p.add_argument("dir", help="an output folder of spmkit plan")
    p.add_argument("--no-browser", action="store_true", help="only print the page's URI")
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("figures", parents=[common], help="regenerate the paper's Figs. 3-12")
    p.add_argument("--out", default="figures")
    p.add_argument("--model", default="paper", choices=["paper", "levenberg-marquardt", "best"],
                   help="network of Figs. 3-6 (default: the paper's)")
    p.set_defaults(func=cmd_figures)

    p = sub.add_parser("singularities", parents=[common],
                       help="KCI and singular-set map over a (phi, theta) grid")
    p.add_argument("--out", default="singularities")
    p.add_argument("--points", type=int, default=301, help="grid points per axis")
    p.add_argument("--limit", type=_positive_float, default=np.pi / 2, help="grid half-width")
    p.add_argument("--psi", type=_finite_float, default=0.3, help="the fixed psi of the map")
    p.add_argument("--degrees", action="store_true")
    p.add_argument("--robot", default="agile-eye")
    p.set_defaults(func=cmd_singularities)

    p = sub.add_parser("train", parents=[common],
                       help="train the neural FK networks (needs the 'train' extra: JAX)")
    p.add_argument("--trainer", default="best",
                   choices=["paper", "levenberg-marquardt", "best", "all"],
                   help="which shipped recipe to reproduce (default: best)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="models", help="output folder (default: ./models)")
    p.add_argument("--per-mode", action="store_true",
                   help="train one network per working mode (8 trainings) instead of sharing one")
    p.add_argument("--robot", metavar="SCENARIO.toml",
                   help="train for this scenario's robot and working mode (any SPM) instead of "
                        "reproducing the shipped Agile Eye models; writes OUT/<name>-<trainer>.npz "
                        "for planner.model_file")
    p.set_defaults(func=cmd_train)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``spmkit`` console script; returns the exit code.

    Ctrl-C (SIGINT) prints one line and returns 130, and SIGTERM (``kill``,
    ``timeout``) returns 143, whatever the code it interrupted made of it; an
    interrupted ``plan`` leaves its output folder as it was (outputs are
    swapped in only when complete).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    received: list[int] = []

    def on_signal(signum: int, frame: Any) -> None:
        received.append(signum)
        raise KeyboardInterrupt

    # (a signal that the caller ignores, as SIGINT for a background job, stays ignored)
    hooked = {}
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(signum) is not signal.SIG_IGN:
                hooked[signum] = signal.signal(signum, on_signal)
    # warnings are held back until the end: an interrupted import makes some libraries
    # warn (matplotlib: "Unable to import Axes3D"), which must not add to the one line
    try:
        with warnings.catch_warnings(record=True) as caught:
            try:
                parser = build_parser()
                args = parser.parse_args(argv)
                if args.command is None:
                    parser.print_help()
                    return EXIT_USAGE
                return _run(args)
            except BaseException:
                # a library may also turn the KeyboardInterrupt into an error of its own
                # (matplotlib does, inside an interrupted import): the flag tells
                if not received or "--debug" in argv:
                    raise
                if received[0] == signal.SIGTERM:
                    print("spmkit: terminated", file=sys.stderr)
                    return EXIT_TERMINATED
                print("spmkit: interrupted", file=sys.stderr)
                return EXIT_INTERRUPTED
    finally:
        for signum, previous in hooked.items():
            signal.signal(signum, previous)
        if not received:  # outside the catch: showwarning is the real one again
            for w in caught:
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)


def _run(args: argparse.Namespace) -> int:
    try:
        return int(args.func(args))
    except PlanningError as exc:
        if args.debug:
            raise
        print(f"spmkit: no feasible plan: {_short(str(exc))}", file=sys.stderr)
        return EXIT_INFEASIBLE
    except (SpmkitError, OSError) as exc:
        if args.debug:
            raise
        print(f"spmkit: error: {_short(str(exc))}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
