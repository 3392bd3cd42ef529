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

from ._text import printable
from ._version import __version__
from .errors import PlanningError, SpmkitError
from .planner.scenario import CHOICES, EXPORT_RATE

__all__ = ["EXIT_INFEASIBLE", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_TERMINATED", "EXIT_USAGE",
           "UsageError", "build_parser", "main", "plan_file"]

EXIT_OK, EXIT_INFEASIBLE, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_TERMINATED = 143


class UsageError(SpmkitError):
    """A command-line argument is wrong."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit code 2), like every other user mistake."""

    def error(self, message: str) -> NoReturn:
        print(f"spmkit: error: {_short(message)} (see '{self.prog} --help')", file=sys.stderr)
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


def _seed(text: str) -> int:
    """An argparse type: a seed, an integer in [0, 2**63)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2**63), got {text!r}")
    return value


def _robot_spec(spec: str) -> Any:
    """``--robot``: a model name without geometry (``agile-eye``) or a robot file (TOML)."""
    from . import robots

    if not spec.strip():
        raise UsageError("--robot: empty (give a model name or a robot file, FILE.toml)")
    if spec in robots.MODELS:
        try:
            return robots.RobotSpec(robots.get(spec))
        except SpmkitError as exc:  # "spm" needs a geometry: a file gives it
            raise UsageError(f"--robot: {exc}") from None
    if not Path(spec).is_file():
        raise UsageError(f"--robot: {spec!r} is neither a robot model ({', '.join(robots.MODELS)})"
                         " nor a robot file")
    return robots.load_spec(spec)


def _robot(spec: str) -> Any:
    """The robot (kinematics) of ``--robot``."""
    return _robot_spec(spec).robot


def _read_triples(args: argparse.Namespace, what: str) -> np.ndarray:
    """The 3 values on the command line, or the rows of ``--csv FILE``."""
    if args.csv is not None:
        if args.values:
            raise UsageError(f"give either 3 {what} values or --csv, not both")
        path = Path(args.csv)
        if not path.is_file():
            raise UsageError(f"{path}: no such file")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy warns of an empty file: the check says it
            try:
                data = np.loadtxt(path, delimiter=",", ndmin=2, comments="#")
            except (ValueError, UnicodeDecodeError) as exc:
                raise UsageError(f"{path}: not a CSV of numbers ({_short(str(exc), 120)})"
                                 ) from None
        if data.size == 0:
            raise UsageError(f"{path}: no rows (a CSV of 3 numbers per line)")
        if data.shape[1] != 3:
            raise UsageError(f"{path}: expected 3 columns, found {data.shape[1]}")
        if not np.isfinite(data).all():
            raise UsageError(f"{path}: a value is NaN or infinite")
        return data
    if len(args.values) != 3:
        raise UsageError(f"expected 3 {what} values, got {len(args.values)}")
    try:
        out = np.array([float(v) for v in args.values])
    except ValueError as exc:
        raise UsageError(f"{what} values must be numbers ({exc})") from None
    if not np.isfinite(out).all():
        raise UsageError(f"{what} values must be finite, got a NaN or inf")
    return out


def _emit(args: argparse.Namespace, payload: dict[str, Any], text: str) -> None:
    """Print the JSON payload, or the text (whose user strings the commands escape with
    :func:`~spmkit._text.printable`: a name cannot clear the screen or forge a line)."""
    if args.json:
        print(json.dumps(payload, indent=2))  # JSON escapes control characters itself
    else:
        print(text)  # every user string in it went through printable()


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
    modes = robot.fk(theta, degrees=args.degrees, on_invalid="nan")
    count = modes.shape[-2]
    names = robot.assembly_mode_names(count)
    unit = "deg" if args.degrees else "rad"
    payload = {"joint_angles": theta.tolist(), "unit": unit, "robot": robot.metadata(),
               "assembly_modes": np.where(np.isfinite(modes), modes, np.nan).tolist(),
               "order": names}
    payload = json.loads(json.dumps(payload).replace("NaN", "null"))
    width = max(len(n) for n in names)
    lines = [f"# FK of joint angles ({unit}): ZYX Euler [phi, theta, psi] of every assembly "
             f"mode ({robot.assembly_mode_order})"]
    for k, block in enumerate(np.reshape(modes, (-1, count, 3))):
        if theta.ndim == 2:
            lines.append(f"row {k}:")
        found = [i for i in range(count) if np.isfinite(block[i]).all()]
        lines += [f"{names[i]:<{width}}  {_fmt(block[i])}" for i in found]
        if not found:
            lines.append("no regular assembly mode")
    _emit(args, payload, "\n".join(lines))
    return EXIT_OK


CALIBRATION_HEADER = ("theta1", "theta2", "theta3", "qx", "qy", "qz", "qw")


def _read_measurements(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Joints (N, 3) and unit quaternions (N, 4) of a calibration CSV (messages name the
    file's line numbers; ``#`` starts a comment)."""
    if not path.is_file():
        raise UsageError(f"{path}: no such file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path}: cannot read it ({_short(str(exc), 120)})") from None
    numbered = [(k, line.split("#", 1)[0].strip())
                for k, line in enumerate(text.splitlines(), 1)]
    numbered = [(k, line) for k, line in numbered if line]
    head = numbered[0][1] if numbered else ""
    if tuple(c.strip() for c in head.split(",")) != CALIBRATION_HEADER:
        raise UsageError(f"{path}: the header must be {','.join(CALIBRATION_HEADER)}, got "
                         f"{printable(_short(head, 120))}")
    width = len(CALIBRATION_HEADER)
    rows = []
    for k, line in numbered[1:]:
        try:
            values = [float(c) for c in line.split(",")]
        except ValueError:
            raise UsageError(f"{path}: line {k}: not {width} numbers "
                             f"({printable(_short(line, 80))})") from None
        if len(values) != width:
            raise UsageError(f"{path}: line {k}: {len(values)} columns, expected {width}")
        rows.append(values)
    if not rows:
        raise UsageError(f"{path}: no rows of measurements")
    data = np.array(rows, dtype=np.float64)
    lines = [k for k, _ in numbered[1:]]
    if not np.isfinite(data).all():
        k = int(np.flatnonzero(~np.isfinite(data).all(axis=1))[0])
        raise UsageError(f"{path}: line {lines[k]} holds a NaN or infinite value")
    quat = data[:, 3:]
    bad = np.flatnonzero(np.abs(np.linalg.norm(quat, axis=1) - 1) > 1e-6)
    if len(bad):
        raise UsageError(f"{path}: line {lines[bad[0]]}: (qx, qy, qz, qw) is not a unit "
                         f"quaternion (norm {np.linalg.norm(quat[bad[0]]):.6g})")
    return data[:, :3], quat


def _check_file_target(path: Path, flag: str) -> None:
    """A file can be written at ``path``: its nearest existing ancestor is a folder one can
    write in."""
    from ._io import check_writable

    try:
        check_writable(path.parent)
    except SpmkitError as exc:
        raise UsageError(f"{flag}: cannot write {printable(str(path))} ({printable(str(exc))})"
                         ) from None


def _finite_or_none(x: Any) -> float | None:
    return float(x) if np.isfinite(x) else None


def _quat(rot: Any) -> str:
    return "[" + ", ".join(f"{c:.9f}" for c in rot.as_quat()) + "]"


def cmd_calibrate(args: argparse.Namespace) -> int:
    import tomli_w
    from scipy.spatial.transform import Rotation

    from . import calibration
    from ._io import atomic_write
    from .robots.description import describe

    out = Path(args.out)
    if out.suffix != ".toml" or out.is_dir():
        raise UsageError(f"--out must name a .toml file for the calibrated robot, got {out}")
    report = Path(args.report) if args.report else out.with_suffix(".html")
    if report.suffix != ".html" or report.is_dir() or report == out:
        raise UsageError(f"--report must name a .html file, got {report}")
    for flag, target in (("--out", out), ("--report", report)):  # before anything is written
        _check_file_target(target, flag)
    for name in ("joint_noise_deg", "orientation_noise_deg"):
        value = getattr(args, name)
        if not (np.isfinite(value) and value > 0):
            raise UsageError(f"--{name.replace('_', '-')} must be a positive number")
    spec = _robot_spec(args.robot)
    nominal = calibration.as_axes(spec.robot)
    joints, quat = _read_measurements(Path(args.data))
    measured = Rotation.from_quat(quat)
    import warnings

    with warnings.catch_warnings():  # (said below, in one line)
        warnings.simplefilter("ignore", calibration.CalibrationWarning)
        res = calibration.calibrate(nominal, joints, measured,
                                    joint_noise=np.deg2rad(args.joint_noise_deg),
                                    orientation_noise=np.deg2rad(args.orientation_noise_deg),
                                    frames=args.frames)
    if len(res.unobservable) and not args.force:
        raise UsageError(calibration.unidentified_message(len(res.unobservable))
                         + "; nothing written (--force writes the file anyway)")
    fit = calibration.orientation_errors(res.robot, joints, res.to_robot_frame(measured))
    fit = fit[~res.outliers & np.isfinite(fit)]
    fk_rms = float(np.rad2deg(np.sqrt(np.mean(fit ** 2)))) if fit.size else None
    predicted = np.rad2deg(res.predicted_error(working_mode=spec.working_mode))
    predicted = predicted[~np.isnan(predicted)]
    table = res.table()
    summary = {"robot": describe(res.robot), "robot_file": str(out), "poses": len(joints),
               "outliers": np.flatnonzero(res.outliers).tolist(),
               "rms_before": res.rms_before, "rms_after": res.rms_after,
               "fk_error_rms_deg": fk_rms,
               "predicted_error_deg": {"poses": int(predicted.size)} | {
                   k: _finite_or_none(f(predicted)) if np.isfinite(predicted).all() else None
                   for k, f in (
                       ("median", np.median), ("p95", lambda x: np.percentile(x, 95)),
                       ("max", np.max))} if predicted.size else None,
               "frames": {"base_quat": res.base_frame.as_quat().tolist(),
                          "platform_quat": res.platform_frame.as_quat().tolist()}
               if args.frames else None,
               "singular_values": res.singular_values.tolist(),
               "unobservable": len(res.unobservable), "parameters": table,
               "spmkit_version": __version__}
    robot_table = describe(res.robot) | {"working_mode": spec.working_mode}
    blind = args.frames and not np.isfinite(res.std[len(calibration.PARAMETER_NAMES):]).all()
    frames = (f"# measurement frames (x, y, z, w): base {_quat(res.base_frame)}, platform "
              f"{_quat(res.platform_frame)}"
              + (" (not identified: the poses cannot tell them)" if blind else "") + "\n"
              if args.frames else "")
    text = (f"# calibrated by spmkit {__version__} from {len(joints)} poses "
            f"({len(summary['outliers'])} outliers); normalised residual RMS "
            f"{res.rms_before:.3g} -> {res.rms_after:.3g}\n{frames}"
            + tomli_w.dumps({"units": "rad", "robot": robot_table}))
    from .report.calibration import plot_calibration_residuals, render_calibration_report

    page = render_calibration_report(summary, plot_calibration_residuals(
        res.residuals_nominal, res.residuals))
    atomic_write(out, lambda f: f.write(text))
    atomic_write(report, lambda f: f.write(page))
    pe = summary["predicted_error_deg"]
    lines = [f"calibrated {len(joints)} poses -> {printable(str(out))} (report "
             f"{printable(str(report))})",
             f"  normalised residual RMS {res.rms_before:.3g} (nominal) -> "
             f"{res.rms_after:.3g}; FK error RMS "
             + (f"{fk_rms:.4g} deg" if fk_rms is not None else "- (no pose converged)")
             + f"; {len(summary['outliers'])} outliers; {len(res.unobservable)} unobservable "
             "combinations",
             "  predicted FK error (1 sigma) over the workspace: "
             + ("- (no reachable pose)" if not pe else "unbounded (unobservable combinations)"
                if pe["max"] is None else f"median {pe['median']:.3g} deg, max "
                f"{pe['max']:.3g} deg ({pe['poses']} poses)"),
             "  parameter            deviation [deg]   std [deg]   99 % interval [deg]"]
    if len(res.unobservable):
        lines.insert(2, "  warning: " + calibration.unidentified_message(len(res.unobservable))
                     + " (written with --force)")
    lines += [f"  {r['name']:<18} {r['deviation_deg']:>15.4f} {r['std_deg']:>11.4f}   "
              f"[{r['ci99_deg'][0]:.4f}, {r['ci99_deg'][1]:.4f}]" if r["std_deg"] is not None
              else f"  {r['name']:<18} {r['deviation_deg']:>15.4f} {'inf':>11}   unobservable"
              for r in table]
    _emit(args, summary, "\n".join(lines))
    return EXIT_OK


def _masses_of(scenario: Any, command: str) -> Any:
    """The scenario's MassModel, or one line saying that ``command`` needs it."""
    body = scenario.body
    masses = body.mass_model_of(scenario.robot) if body is not None else None
    if masses is None:
        raise UsageError(f"{printable(scenario.source)}: {command} needs the masses: give "
                         "[robot.body] a density (unit m, cm or mm) or the bodies' masses")
    return masses


def cmd_export_mjcf(args: argparse.Namespace) -> int:
    from ._io import atomic_write
    from .integrations.mujoco import to_mjcf

    out = Path(args.out)
    if out.suffix != ".xml" or out.is_dir():
        raise UsageError(f"--out must name a .xml file, got {out}")
    _check_file_target(out, "--out")
    scenario = _load_scenario(Path(args.scenario), None, args.robot)
    masses = _masses_of(scenario, "export-mjcf")
    xml = to_mjcf(scenario.robot, masses, scenario.body, working_mode=scenario.working_mode,
                  reference_pose=scenario.initial_pose, start_joints=scenario.start,
                  start_pose=scenario.initial_pose,
                  balls=list(scenario.obstacles) + list(scenario.singular_points),
                  joint_range=scenario.joint_range,
                  model_name=printable(scenario.name or out.stem))
    atomic_write(out, lambda f: f.write(xml))
    _emit(args, {"mjcf": str(out), "bodies": 7, "joints": 7, "loop_constraints": 2,
                 "spmkit_version": __version__},
          f"wrote {printable(str(out))}: the closed chain (7 hinges, 2 loop constraints, "
          "actuators theta1..3, keyframe start)")
    return EXIT_OK


def cmd_simulate(args: argparse.Namespace) -> int:
    from ._io import check_output_folder
    from .batch import result_row
    from .planner import plan
    from .report.outputs import write_plan_outputs

    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise UsageError("spmkit simulate needs MuJoCo: pip install 'spmkit[sim]'") from None
    from .integrations.mujoco import simulate

    if not (np.isfinite(args.timestep) and 1e-6 <= args.timestep <= 2e-4):
        raise UsageError("--timestep must lie in [1e-6, 2e-4] s (larger steps do not hold the "
                         "closed chain's loops)")
    if not (np.isfinite(args.bandwidth) and 0 <= args.bandwidth <= 0.01 / args.timestep):
        raise UsageError(f"--bandwidth must lie in [0, {0.01 / args.timestep:g}] Hz (0.01 / "
                         "--timestep; a stiffer PD is unstable at this time step)")
    out = check_output_folder(args.out)
    path = Path(args.scenario)
    scenario = _load_scenario(path, args.rate, args.robot)
    _masses_of(scenario, "simulate")
    result = plan(scenario, fk=args.fk)
    sim = simulate(result.scenario, result.trajectory, timestep=args.timestep,
                   bandwidth_hz=args.bandwidth, contacts=not args.no_contacts)
    write_plan_outputs(result, out, rate=max(result.scenario.options.rate, EXPORT_RATE),
                       figures=not args.no_figures, simulation=sim)
    planned = result_row(path, out, result)
    d = sim.to_dict()
    row = planned | {"simulation": d}
    text = (_summary([planned])
            + f"\n  MuJoCo: joint tracking error {d['tracking_error_rad']:.3g} rad, platform vs "
            f"FK {sim.pose_gap:.3g} rad, loop closure {d['loop_error_m']:.3g} m, "
            f"{d['contact_steps']} steps in contact; peak torque "
            + ", ".join(f"{x:.3g}" for x in d["peak_feedforward_nm"]) + " N m")
    _emit(args, row, text)
    return EXIT_OK if result.success else EXIT_INFEASIBLE


def cmd_track(args: argparse.Namespace) -> int:
    from ._io import check_output_folder

    try:
        from .online import Tracker, track
    except ImportError:  # pragma: no cover - the online package itself imports no extra
        raise UsageError("spmkit track needs the extra online: pip install "
                         "'spmkit[online]'") from None
    if not (np.isfinite(args.rate) and 1.0 <= args.rate <= 1e5):
        raise UsageError("--rate must lie in [1, 100000] Hz")
    if args.duration is not None and not (np.isfinite(args.duration)
                                          and 0 < args.duration <= 3600):
        raise UsageError("--duration must lie in (0, 3600] s")
    out = check_output_folder(args.out)
    path = Path(args.scenario)
    scenario = _load_scenario(path, None, args.robot)
    if scenario.target is None:
        raise UsageError(f"{printable(str(path))} has no [target] table (the motion to track)")
    tracker = Tracker.from_scenario(scenario, rate_hz=args.rate)
    result = track(tracker, scenario.target, args.duration)
    from .report.tracking import track_document, write_track_outputs

    written = write_track_outputs(result, scenario, out, figures=not args.no_figures)
    s = result.summary()
    err, ms = s["tracking_error"], s["compute_ms"]
    text = (f"{printable(scenario.name or path.stem)}: tracked {s['duration']:.3g} s at "
            f"{s['rate_hz']:g} Hz; "
            + ", ".join(f"{k} {n}" for k, n in s["statuses"].items() if n)
            + f" periods\n  tracking error final {err['final']:.3g} rad, median "
            f"{err['median']:.3g} rad; limit ratios "
            + ", ".join(f"{k} {v:.3f}" for k, v in s["limit_ratios"].items())
            + f"; min KCI {s['min_kci']:.3g}"
            + (f", min clearance {s['min_clearance']:.3g} rad"
               if s["min_clearance"] is not None else "")
            + "".join(f", min margin {printable(name)} {v:.3g}"
                      for name, v in s.get("min_margins", {}).items())
            + f"\n  compute per period p50 {ms['p50']:.3f} ms, p99 {ms['p99']:.3f} ms, max "
            f"{ms['max']:.3f} ms\n  wrote {printable(str(out))}/ ({len(written)} files)")
    _emit(args, track_document(result, scenario) | {"files": [str(p) for p in written]}, text)
    return EXIT_OK


def cmd_ros2(args: argparse.Namespace) -> int:
    try:
        import rclpy  # noqa: F401
    except ImportError:
        raise UsageError("spmkit ros2 needs ROS 2 Jazzy's rclpy: pip install "
                         "'spmkit[ros]'") from None
    from .integrations.ros2 import run_node

    if args.rate is not None and not (np.isfinite(args.rate) and 1.0 <= args.rate <= 1e4):
        raise UsageError("--rate must lie in [1, 10000] Hz")
    path = Path(args.scenario)
    scenario = _load_scenario(path, None, args.robot)
    from .online import Tracker

    Tracker.from_scenario(scenario)  # its limits and start, checked before the node starts
    if not args.quiet:
        print(f"spmkit: node spmkit running ({printable(scenario.name or path.stem)}); "
              "Ctrl-C stops it", file=sys.stderr, flush=True)
    try:
        run_node(scenario, args.rate)
    except KeyboardInterrupt:
        pass
    if not args.quiet:
        print("spmkit: node spmkit stopped", file=sys.stderr)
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
    out_dir = _writable_folder(args.out)  # checked before minutes of training
    if args.robot is not None:
        if args.per_mode:
            raise UsageError("--per-mode trains the shipped Agile Eye models mode by mode; with "
                             "--robot the network is for the robot file's working mode")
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


def _writable_folder(folder: str) -> Path:
    """A folder files can be written into (made if absent), checked before any work."""
    import tempfile

    if not str(folder).strip():
        raise UsageError("--out: the folder name is empty")
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=out).close()
    except OSError as exc:
        raise UsageError(f"--out: cannot write into {out} ({exc.strerror or exc})") from None
    return out


def _train_for_scenario(args: argparse.Namespace, kinds: list[str], out_dir: Path) -> int:
    """``spmkit train --robot FILE.toml``: networks for that file's robot and working mode."""
    from .neural import NeuralFK

    spec = _robot_spec(args.robot)
    stem = Path(args.robot).stem if Path(args.robot).is_file() else args.robot
    summary = {}
    for kind in kinds:
        model = NeuralFK.train(spec.robot, kind, args.seed, working_modes=(spec.working_mode,))
        path = model.save(out_dir / f"{stem}-{kind}.npz")
        acc = model.metadata["accuracy"]
        m = str(spec.working_mode)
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


def _load_scenario(path: Path, rate: float | None, robot: str | None = None) -> Any:
    """The validated scenario of ``path``, with the ``--rate`` and ``--robot`` overrides."""
    from .planner import Scenario

    scenario = Scenario.from_file(path, robot=None if robot is None else _robot_spec(robot))
    if rate is not None:
        scenario = scenario.with_options(rate=rate).validate()
    return scenario


def plan_file(path: Path, out_dir: Path, fk: str | None, rate: float | None,
              figures: bool, robot: str | None = None, scenario: Any = None) -> dict[str, Any]:
    """Plan the scenario file ``path`` and write all outputs into ``out_dir``.

    The unit of work of ``spmkit plan`` (one task per scenario in a batch);
    returns the summary row (JSON-serialisable).  ``out_dir`` is replaced whole
    when the outputs are complete (see :func:`spmkit.report.outputs.write_plan_outputs`).
    ``scenario``: the file's scenario, already loaded (with the overrides).
    """
    from .batch import result_row
    from .planner import plan
    from .report.outputs import write_plan_outputs

    if scenario is None:
        scenario = _load_scenario(path, rate, robot)
    result = plan(scenario, fk=fk)
    write_plan_outputs(result, out_dir, rate=max(scenario.options.rate, EXPORT_RATE),
                       figures=figures)
    return result_row(path, out_dir, result)


def _plan_task(k: int, path: Path, out_dir: Path, fk: str | None, rate: float | None,
               figures: bool, robot: str | None = None) -> tuple[int, dict[str, Any]]:
    """:func:`plan_file` that reports a user mistake (or an I/O error) as its row."""
    from .batch import error_row

    try:
        return k, plan_file(path, out_dir, fk, rate, figures, robot)
    except (SpmkitError, OSError) as exc:
        return k, error_row(path, out_dir, exc)
    except Exception as exc:  # a bug shows in its own row; the other scenarios go on
        return k, error_row(path, out_dir, RuntimeError(
            f"internal error ({type(exc).__name__}: {exc}); please report it"))


def _progress(args: argparse.Namespace, total: int, what: str = "planning",
              unit: str = "scenario") -> Any:
    """A progress bar on stderr counting finished scenarios (off with --quiet or --json)."""
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, desc=what, file=sys.stderr,
                disable=args.quiet or args.json or total < 2, leave=False)


def _num(x: float | None, spec: str) -> str:
    return "n/a" if x is None else format(x, spec)


def _summary(rows: list[dict[str, Any]]) -> str:
    lines = []
    for r in rows:
        name = printable(r["name"])  # user text: its control characters escaped
        if r.get("error"):
            lines.append(f"{name}: ERROR: {_short(r['error'], 2000)}")
            continue
        head = (f"{name}: {'feasible, verified' if r['success'] else 'NO FEASIBLE PLAN'} "
                f"(fk={r['fk']}, {r['wall_time_s']:.2f} s) -> {printable(r['out'])}")
        lines.append(head)
        lines += [f"  note: {_short(note, 2000)}" for note in r.get("notes", ())]
        if not r["success"]:
            lines.append(f"  reason: {_short(r['reason'], 2000)}")
            continue
        if r["detours"]:
            lines.append("  detour  t0*[s]  T*[s]       L     alpha      beta     gamma  "
                         "meanKCI  avoids")
        else:
            lines.append("  no detour needed: the straight 4-5-6-7 path is free")
        for k, d in enumerate(r["detours"], 1):
            lines.append(f"  {k:6d}  {d['t0']:6.3f}  {d['T_star']:5.2f}  {d['L']:6g}  "
                         f"{d['alpha']:8.4f}  {d['beta']:8.4f}  {d['gamma']:8.4f}  "
                         f"{d['mean_kci_window']:7.4f}  {printable(d['avoids'])}")
        clearance = ("no obstacles or singular points" if r["min_clearance"] is None
                     else f"min clearance {r['min_clearance']:.4f} rad")
        lines.append(f"  {clearance}, KCI min {_num(r['min_kci'], '.4f')} "
                     f"mean {_num(r['mean_kci'], '.4f')}, joint path length "
                     f"{_num(r['joint_path_length'], '.4f')} rad")
        machine = []
        if r.get("limits"):
            machine.append(f"duration {r['duration']:.4g} s, peak / limit: " + ", ".join(
                f"{k.removeprefix('max_')} {v:.3f}" for k, v in r["limits"].items()))
        if r.get("min_joint_margin") is not None:
            machine.append(f"min joint margin {r['min_joint_margin']:.4f} rad")
        if r.get("min_interference_distance") is not None:
            unit = printable(r.get("unit") or "")
            certified = r.get("certified_min_interference_distance")
            machine.append(f"min interference distance {r['min_interference_distance']:.4g} "
                           f"{unit} at the samples".replace("  ", " ")
                           + (f" (certified >= {certified:.4g} {unit} between them)".replace(
                               "  ", " ") if certified is not None else ""))
        if machine:
            lines.append("  " + "; ".join(machine))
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
    from ._io import check_batch_folder, check_output_folder
    from .batch import error_row

    paths = _scenario_paths(args.scenarios)
    if args.robot is not None:
        _robot_spec(args.robot)  # a wrong --robot: one line, before any work
    # one scenario file: its outputs go into --out itself; a folder of scenarios or several
    # files (a batch): each scenario's into --out/<file stem>, replaced alone
    batch = len(paths) > 1 or any(Path(item).is_dir() for item in args.scenarios)
    if not batch:
        out = check_output_folder(args.out)
        folders = [out]
    else:
        _worker_count(args.jobs, len(paths))  # a bad --jobs: one line, before anything
        out = check_batch_folder(args.out)
        names = [p.stem for p in paths]
        if len(set(names)) != len(names):
            raise UsageError("scenario file names must be unique within a batch")
        bad = [p for p in paths if p.stem.strip(". ") == ""]
        if bad:
            raise UsageError(f"{bad[0]}: a scenario file name must give a folder name "
                             "(its stem is empty or dots)")
        folders = [check_output_folder(out / p.stem) for p in paths]
    rows_by_path: dict[Path, dict[str, Any]] = {}
    todo = []
    for p, folder in zip(paths, folders, strict=True):  # every scenario is validated first
        try:
            todo.append((p, folder, _load_scenario(p, args.rate, args.robot)))
        except SpmkitError as exc:
            if not batch:
                raise
            rows_by_path[p] = error_row(p, folder, exc)  # a bad one is its own row
    if batch:  # written beside each other, moved in together: Ctrl-C leaves --out as it was
        from ._io import batch_transaction

        with batch_transaction(out) as staging:
            done = _run_plans(args, [(p, staging / f.name, sc) for p, f, sc in todo], False)
        for row, (_, folder, _) in zip(done, todo, strict=True):
            row["out"] = str(folder)
    else:
        done = _run_plans(args, todo, True)
    rows_by_path.update(zip([t[0] for t in todo], done, strict=True))
    rows = [rows_by_path[p] for p in paths]
    _emit(args, {"plans": rows}, _summary(rows))
    errors = [r for r in rows if r.get("error")]
    failed = [r for r in rows if not r["success"] and not r.get("error")]
    bad = errors or failed
    if bad:
        first = bad[0]
        what = f"error in {first['scenario']}: {first['error']}" if errors else (
            f"no feasible plan for {first['name']}: {first['reason']}")
        print(f"spmkit: {_short(what)}" + (f" (and {len(bad) - 1} more)" if len(bad) > 1
                                           else ""), file=sys.stderr)
        return EXIT_USAGE if errors else EXIT_INFEASIBLE
    return EXIT_OK


def _run_plans(args: argparse.Namespace, todo: list[tuple[Path, Path, Any]], single: bool
               ) -> list[dict[str, Any]]:
    """Plan every (path, output folder, scenario) of ``todo``: on a Dask cluster
    (``--scheduler``), here (``single``: one scenario), or in ``--jobs`` local processes;
    the rows in order."""
    figures = not args.no_figures
    if args.scheduler is not None:
        from .batch import connect, plan_on_dask

        client = connect(args.scheduler)  # no cluster: one line and exit 2, before any work
        try:
            with _progress(args, len(todo)) as bar:
                done = plan_on_dask(todo, args.scheduler, fk=args.fk, figures=figures,
                                    on_done=lambda row: bar.update(), client=client)
        finally:
            client.close()
    elif single:
        p, folder, scenario = todo[0]
        done = [plan_file(p, folder, args.fk, args.rate, figures, args.robot, scenario)]
    else:
        workers = _worker_count(args.jobs, max(len(todo), 1))
        tasks = [(k, p, folder, args.fk, args.rate, figures, args.robot)
                 for k, (p, folder, _) in enumerate(todo)]
        done_by_k: dict[int, dict[str, Any]] = {}
        with _progress(args, len(tasks)) as bar:
            if workers == 1 or len(todo) <= 1:
                results: Any = (_plan_task(*t) for t in tasks)
            else:
                from joblib import Parallel, delayed

                results = Parallel(n_jobs=workers, return_as="generator_unordered")(
                    delayed(_plan_task)(*t) for t in tasks)
            for k, row in results:
                done_by_k[k] = row
                bar.update()
        done = [done_by_k[k] for k in range(len(tasks))]
    return done


def _short(text: str, limit: int = 400) -> str:
    """One line of at most ``limit`` characters, its control characters escaped."""
    line = printable(" ".join(str(text).split()))
    return line if len(line) <= limit else line[: limit - 3] + "..."


def _sweep_spec(text: str, robot: Any) -> Any:
    """The geometries (G, 4) rad of ``--sweep "alpha1=30:120:10,beta=40,..."`` (degrees).

    ``key=lo:hi:n`` is n evenly spaced values from lo to hi, ``key=v`` one
    value; keys not given keep the robot's value.
    """
    from .atlas import GEOMETRY_KEYS, sweep_grid
    from .robots.general import SphericalParallelManipulator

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


def cmd_atlas(args: argparse.Namespace) -> int:
    import time

    from . import atlas
    from ._io import atomic_write, check_output_folder, output_transaction

    out = check_output_folder(args.out)
    path = Path(args.scenario) if args.scenario else _bundled_scenario()
    if not path.is_file():
        raise UsageError(f"{path}: no such scenario file")
    if args.no_maps and not args.sweep:
        raise UsageError("--no-maps leaves nothing to do without --sweep")
    scenario = _load_scenario(path, None, args.robot)
    robot = scenario.robot
    mode = scenario.working_mode if args.mode is None else args.mode
    if not 0 <= mode < robot.n_working_modes:
        raise UsageError(f"--mode must lie in [0, {robot.n_working_modes - 1}]")
    geometry = _sweep_spec(args.sweep, robot) if args.sweep else None
    jobs = _worker_count(args.jobs, len(geometry) if geometry is not None else 1)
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
    client = None
    if args.scheduler is not None and geometry is not None:
        from .batch import connect

        client = connect(args.scheduler)
    from .report.atlas_figures import plot_feasibility, plot_sweep, plot_workspace_map
    from .report.figures import save_figure

    summary: dict[str, Any] = atlas.atlas_metadata(
        robot, working_mode=mode, seed=args.seed, scenario=str(path))
    say = (lambda *a: None) if args.quiet or args.json else (
        lambda *a: print(*a, file=sys.stderr))
    try:
        with output_transaction(out) as tmp:
            if not args.no_maps:
                t0 = time.perf_counter()
                wmap = atlas.workspace_map(robot, mode, args.points or 41,
                                           joint_range=scenario.joint_range,
                                           body=scenario.body)
                summary["workspace"] = wmap.summary(args.kci_threshold) | {
                    "points": len(wmap.phi), "wall_time_s": time.perf_counter() - t0}
                atomic_write(tmp / "workspace_map.npz", lambda f: np.savez_compressed(
                    f, phi=wmap.phi, theta=wmap.theta, psi=wmap.psi,
                    reachable=wmap.reachable, kci=wmap.kci, distance=wmap.distance,
                    **({"in_range": wmap.in_range} if wmap.in_range is not None else {}),
                    **({"interference": wmap.interference}
                       if wmap.interference is not None else {}),
                    metadata=json.dumps(summary)), binary=True)
                save_figure(plot_workspace_map(wmap, float(scenario.initial_pose[2])),
                            tmp / "workspace_map")
                say(f"workspace map: {len(wmap.phi)}^3 poses in "
                    f"{summary['workspace']['wall_time_s']:.2f} s")
                t0 = time.perf_counter()
                with _progress(args, args.pairs, "planner pairs", "pair") as bar:
                    pairs = atlas.feasibility(robot, mode, args.pairs, min_kci=args.min_kci,
                                              seed=args.seed, progress=bar.update)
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
            if geometry is not None:
                with _progress(args, len(geometry), "sweep", "geometry") as bar:
                    sweep = atlas.geometry_sweep(
                        geometry, working_mode=mode, samples=args.samples,
                        kci_threshold=args.kci_threshold, seed=args.seed, client=client,
                        jobs=jobs, progress=bar.update, joint_range=scenario.joint_range,
                        body=scenario.body)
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
            atomic_write(tmp / "atlas.json", lambda f: json.dump(summary, f, indent=2))
    finally:
        if client is not None:
            client.close()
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
    _emit(args, summary, "\n".join(text))
    return EXIT_OK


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
    from ._io import check_output_folder, output_transaction
    from .neural import NeuralFK
    from .planner import Scenario, plan
    from .report import figures as F

    out = check_output_folder(args.out)  # replaced whole, with a manifest, never mixed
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
    with output_transaction(out) as tmp:
        for name, fig in figs.items():
            written += [str(out / p.name) for p in F.save_figure(fig, tmp / name)]
    _emit(args, {"figures": written}, "\n".join(printable(w) for w in written))
    return EXIT_OK


def cmd_singularities(args: argparse.Namespace) -> int:
    from ._io import atomic_write, check_output_folder, output_transaction
    from .report.figures import _figure, save_figure

    robot = _robot(args.robot)
    n = args.points
    if n < 2 or n > 2000:
        raise UsageError("--points must be in 2..2000")
    out = check_output_folder(args.out)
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
        kci[i] = robot.kci(euler[i], on_invalid="nan")  # NaN: no IK (outside the workspace)
        dist[i] = robot.distance_to_singularity(euler[i])
    fig = _figure(1, 1, (6.5, 5.5))
    ax = fig.axes[0]
    im = ax.pcolormesh(phi, theta, kci, shading="auto", cmap="viridis")
    ax.contour(phi, theta, dist, levels=[0.05], colors="r", linewidths=0.8)
    fig.colorbar(im, ax=ax, label="KCI = 1/cond2(K^-1 J)")
    ax.set_xlabel("phi [rad]")
    ax.set_ylabel("theta [rad]")
    ax.set_title(f"KCI map at psi = {psi.flat[0]:.3f} rad (red: 0.05 rad from singular)")
    with output_transaction(out) as tmp:
        atomic_write(tmp / "kci_map.npz", lambda f: np.savez(
            f, phi=phi, theta=theta, psi=psi, kci=kci, distance_to_singularity=dist,
            robot=json.dumps(robot.metadata())), binary=True)
        saved = save_figure(fig, tmp / "kci_map")
    paths = [str(out / p.name) for p in saved] + [str(out / "kci_map.npz")]
    payload = {"files": paths, "min_kci": float(np.nanmin(kci)) if np.isfinite(kci).any()
               else None}
    _emit(args, payload, "\n".join(printable(p) for p in paths))
    return EXIT_OK


def _add_triple(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("values", nargs="*", metavar="X", help=f"three {what} (rad unless --degrees)")
    p.add_argument("--csv", metavar="FILE", help="a CSV file with one row of 3 values per line")
    p.add_argument("--degrees", action="store_true", help="angles in degrees (input and output)")
    p.add_argument("--robot", default="agile-eye",
                   help="a robot file (TOML with a [robot] table: a scenario or a robot "
                        "description) or the model name agile-eye (the default)")


def _add_planning_options(p: argparse.ArgumentParser) -> None:
    """``--fk`` and ``--rate``: how the commands that plan (plan, simulate) plan."""
    p.add_argument("--fk", choices=CHOICES["fk"],
                   help="forward kinematics used for planning (default: the scenario's)")
    p.add_argument("--rate", type=_positive_float,
                   help="planning sample rate in Hz (default: the scenario's, 100)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``spmkit`` command and its sub-commands."""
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

    p = sub.add_parser("calibrate", parents=[common],
                       help="identify a build's geometry from measured joints and orientations")
    p.add_argument("data", metavar="DATA.csv",
                   help="measurements: header theta1,theta2,theta3,qx,qy,qz,qw (readings in "
                        "rad, the platform's unit quaternion in the base frame, scipy's order)")
    p.add_argument("--robot", required=True, metavar="FILE.toml",
                   help="the nominal robot (a robot or scenario file, or agile-eye)")
    p.add_argument("--out", required=True, metavar="CALIBRATED.toml",
                   help="the calibrated robot's file (units and [robot], model spm-axes)")
    p.add_argument("--report", metavar="REPORT.html",
                   help="the one-page report (default: CALIBRATED.html beside --out)")
    p.add_argument("--frames", action="store_true",
                   help="also identify the measurement system's world frame and the measured "
                        "body's frame (hand-eye): the quaternions are then those of a marker "
                        "or IMU in its own world frame")
    p.add_argument("--force", action="store_true",
                   help="write the calibrated robot even where the poses cannot identify "
                        "some parameter combinations (their values are then arbitrary)")
    p.add_argument("--joint-noise-deg", type=float, default=0.01,
                   help="standard deviation of each reading (deg; default 0.01)")
    p.add_argument("--orientation-noise-deg", type=float, default=0.05,
                   help="standard deviation of each axis of an orientation's error (deg; "
                        "default 0.05)")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("export-mjcf", parents=[common],
                       help="the closed chain as a MuJoCo model (MJCF)")
    p.add_argument("scenario", metavar="SCENARIO.toml",
                   help="its robot, [robot.body] with masses, balls and start")
    p.add_argument("--out", required=True, metavar="ROBOT.xml")
    p.add_argument("--robot", metavar="FILE.toml",
                   help="this file's robot instead of the scenario's")
    p.set_defaults(func=cmd_export_mjcf)

    p = sub.add_parser("simulate", parents=[common],
                       help="plan, then replay the plan in MuJoCo (the closed chain)")
    p.add_argument("scenario", metavar="SCENARIO.toml",
                   help="a scenario whose [robot.body] holds masses")
    p.add_argument("--out", default="spmkit-sim", help="output folder (default: ./spmkit-sim)")
    _add_planning_options(p)
    p.add_argument("--robot", metavar="FILE.toml",
                   help="this file's robot instead of the scenario's")
    p.add_argument("--timestep", type=float, default=1e-4,
                   help="MuJoCo's time step (s; 1e-6 .. 2e-4, default 1e-4)")
    p.add_argument("--bandwidth", type=float, default=10.0,
                   help="the weak PD's bandwidth (Hz; 0: open loop; default 10)")
    p.add_argument("--no-contacts", action="store_true",
                   help="no collisions between the links")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG/SVG figures")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("track", parents=[common],
                       help="simulate the online tracker following the scenario's [target]")
    p.add_argument("scenario", metavar="SCENARIO.toml",
                   help="a scenario with [limits] (velocity, acceleration) and [target]")
    p.add_argument("--out", default="spmkit-track", help="output folder (default: "
                                                         "./spmkit-track)")
    p.add_argument("--rate", type=float, default=1000.0,
                   help="the tracker's rate in Hz (default 1000)")
    p.add_argument("--duration", type=float,
                   help="s to simulate (default: the target's duration)")
    p.add_argument("--robot", metavar="FILE.toml",
                   help="this file's robot instead of the scenario's")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG/SVG figure")
    p.set_defaults(func=cmd_track)

    p = sub.add_parser("ros2", parents=[common],
                       help="run the tracker as the ROS 2 node spmkit (extra ros)")
    p.add_argument("scenario", metavar="SCENARIO.toml",
                   help="a scenario with [limits] (velocity, acceleration)")
    p.add_argument("--rate", type=float, help="the tracker's rate in Hz (default: the "
                                              "node's rate_hz parameter, 1000)")
    p.add_argument("--robot", metavar="FILE.toml",
                   help="this file's robot instead of the scenario's")
    p.set_defaults(func=cmd_ros2)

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
    _add_planning_options(p)
    p.add_argument("--jobs", type=int, default=-1,
                   help="parallel workers for batches (default -1: all CPUs; capped by the "
                        "CPUs and the number of scenarios)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG/SVG figures")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run every scenario on this Dask cluster (dask scheduler + dask "
                        "worker; needs spmkit[dask]) instead of local processes")
    p.add_argument("--robot", metavar="FILE.toml",
                   help="plan for this file's robot (its [robot] table replaces the "
                        "scenarios')")
    p.set_defaults(func=cmd_plan)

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
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--jobs", type=int, default=-1, help="local processes for the sweep")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run the sweep's chunks on this Dask cluster")
    p.set_defaults(func=cmd_atlas)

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
    p.add_argument("--robot", default="agile-eye",
                   help="a robot file (TOML with a [robot] table) or agile-eye (the default)")
    p.set_defaults(func=cmd_singularities)

    p = sub.add_parser("train", parents=[common],
                       help="train the neural FK networks (needs the 'train' extra: JAX)")
    p.add_argument("--trainer", default="best",
                   choices=["paper", "levenberg-marquardt", "best", "all"],
                   help="which shipped recipe to reproduce (default: best)")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--out", default="models", help="output folder (default: ./models)")
    p.add_argument("--per-mode", action="store_true",
                   help="train one network per working mode (8 trainings) instead of sharing one")
    p.add_argument("--robot", metavar="FILE.toml",
                   help="train for this file's robot and working mode (a scenario or robot "
                        "file: any SPM) instead of reproducing the shipped Agile Eye models; "
                        "writes OUT/<name>-<trainer>.npz for planner.model_file")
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
