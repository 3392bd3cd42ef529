"""``spmkit calibrate``: identify a build from measured joints and orientations."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .._text import printable
from .._version import __version__
from .common import (
    EXIT_OK,
    UsageError,
    check_file_target,
    emit,
    finite_or_none,
    robot_spec,
    short,
)

__all__ = ["register", "run"]


CALIBRATION_HEADER = ("theta1", "theta2", "theta3", "qx", "qy", "qz", "qw")


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``calibrate`` sub-command's arguments."""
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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Calibrate the robot from the measurements and write its file and report; the exit code."""
    from scipy.spatial.transform import Rotation

    from .. import calibration
    from .._io import atomic_write

    out = Path(args.out)
    if out.suffix != ".toml" or out.is_dir():
        raise UsageError(f"--out must name a .toml file for the calibrated robot, got {out}")
    report = Path(args.report) if args.report else out.with_suffix(".html")
    if report.suffix != ".html" or report.is_dir() or report == out:
        raise UsageError(f"--report must name a .html file, got {report}")
    for flag, target in (("--out", out), ("--report", report)):  # before anything is written
        check_file_target(target, flag)
    for name in ("joint_noise_deg", "orientation_noise_deg"):
        value = getattr(args, name)
        if not (np.isfinite(value) and value > 0):
            raise UsageError(f"--{name.replace('_', '-')} must be a positive number")
    spec = robot_spec(args.robot)
    nominal = calibration.as_axes(spec.robot)
    joints, quat = read_measurements(Path(args.data))
    measured = Rotation.from_quat(quat)

    with warnings.catch_warnings():  # (said below, in one line)
        warnings.simplefilter("ignore", calibration.CalibrationWarning)
        res = calibration.calibrate(nominal, joints, measured,
                                    joint_noise=np.deg2rad(args.joint_noise_deg),
                                    orientation_noise=np.deg2rad(args.orientation_noise_deg),
                                    frames=args.frames)
    if len(res.unobservable) and not args.force:
        raise UsageError(calibration.unidentified_message(len(res.unobservable))
                         + "; nothing written (--force writes the file anyway)")
    summary = _summary(args, res, spec, joints, measured, out)
    from ..report.calibration import plot_calibration_residuals, render_calibration_report

    page = render_calibration_report(summary, plot_calibration_residuals(
        res.residuals_nominal, res.residuals))
    text = _robot_file(args, res, spec, len(joints), len(summary["outliers"]))
    atomic_write(out, lambda f: f.write(text))
    atomic_write(report, lambda f: f.write(page))
    emit(args, summary, _lines(res, summary, out, report))
    return EXIT_OK


def _summary(args: argparse.Namespace, res: Any, spec: Any, joints: np.ndarray,
             measured: Any, out: Path) -> dict[str, Any]:
    """The JSON summary of a calibration (``--json``, and the report's)."""
    from .. import calibration
    from ..robots.description import describe

    fit = calibration.orientation_errors(res.robot, joints, res.to_robot_frame(measured))
    fit = fit[~res.outliers & np.isfinite(fit)]
    fk_rms = float(np.rad2deg(np.sqrt(np.mean(fit ** 2)))) if fit.size else None
    predicted = np.rad2deg(res.predicted_error(working_mode=spec.working_mode))
    predicted = predicted[~np.isnan(predicted)]
    return {"robot": describe(res.robot), "robot_file": str(out), "poses": len(joints),
            "outliers": np.flatnonzero(res.outliers).tolist(),
            "rms_before": res.rms_before, "rms_after": res.rms_after,
            "fk_error_rms_deg": fk_rms,
            "predicted_error_deg": {"poses": int(predicted.size)} | {
                k: finite_or_none(f(predicted)) if np.isfinite(predicted).all() else None
                for k, f in (
                    ("median", np.median), ("p95", lambda x: np.percentile(x, 95)),
                    ("max", np.max))} if predicted.size else None,
            "frames": {"base_quat": res.base_frame.as_quat().tolist(),
                       "platform_quat": res.platform_frame.as_quat().tolist()}
            if args.frames else None,
            "singular_values": res.singular_values.tolist(),
            "unobservable": len(res.unobservable), "parameters": res.table(),
            "spmkit_version": __version__}


def _robot_file(args: argparse.Namespace, res: Any, spec: Any, poses: int,
                outliers: int) -> str:
    """The calibrated robot's TOML file (a comment saying how it was made)."""
    import tomli_w

    from .. import calibration
    from ..robots.description import describe

    robot_table = describe(res.robot) | {"working_mode": spec.working_mode}
    blind = args.frames and not np.isfinite(res.std[len(calibration.PARAMETER_NAMES):]).all()
    frames = (f"# measurement frames (x, y, z, w): base {quat_text(res.base_frame)}, platform "
              f"{quat_text(res.platform_frame)}"
              + (" (not identified: the poses cannot tell them)" if blind else "") + "\n"
              if args.frames else "")
    return (f"# calibrated by spmkit {__version__} from {poses} poses "
            f"({outliers} outliers); normalised residual RMS "
            f"{res.rms_before:.3g} -> {res.rms_after:.3g}\n{frames}"
            + tomli_w.dumps({"units": "rad", "robot": robot_table}))


def _lines(res: Any, summary: dict[str, Any], out: Path, report: Path) -> str:
    """What ``spmkit calibrate`` prints."""
    from .. import calibration

    pe, fk_rms = summary["predicted_error_deg"], summary["fk_error_rms_deg"]
    lines = [f"calibrated {summary['poses']} poses -> {printable(str(out))} (report "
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
              for r in summary["parameters"]]
    return "\n".join(lines)


def read_measurements(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Joints (N, 3) and unit quaternions (N, 4) of a calibration CSV (messages name the
    file's line numbers; ``#`` starts a comment)."""
    if not path.is_file():
        raise UsageError(f"{path}: no such file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path}: cannot read it ({short(str(exc), 120)})") from None
    numbered = [(k, line.split("#", 1)[0].strip())
                for k, line in enumerate(text.splitlines(), 1)]
    numbered = [(k, line) for k, line in numbered if line]
    head = numbered[0][1] if numbered else ""
    if tuple(c.strip() for c in head.split(",")) != CALIBRATION_HEADER:
        raise UsageError(f"{path}: the header must be {','.join(CALIBRATION_HEADER)}, got "
                         f"{printable(short(head, 120))}")
    width = len(CALIBRATION_HEADER)
    rows = []
    for k, line in numbered[1:]:
        try:
            values = [float(c) for c in line.split(",")]
        except ValueError:
            raise UsageError(f"{path}: line {k}: not {width} numbers "
                             f"({printable(short(line, 80))})") from None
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


def quat_text(rot: Any) -> str:
    """A rotation's quaternion (x, y, z, w) as text, 9 decimals."""
    return "[" + ", ".join(f"{c:.9f}" for c in rot.as_quat()) + "]"
