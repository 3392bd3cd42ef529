"""The ``spmkit`` command line.

Every sub-command validates its input first.  A user mistake prints one line
``spmkit: error: ...`` on stderr and exits with code 2 (no traceback unless
``--debug``); an infeasible plan exits with 1.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .errors import PlanningError, SpmkitError

EXIT_OK, EXIT_INFEASIBLE, EXIT_USAGE = 0, 1, 2


class UsageError(SpmkitError):
    """A command-line argument is wrong."""


def _robot(name: str) -> Any:
    from .robots import AgileEye

    if name != "agile-eye":
        raise UsageError(f"unknown robot {name!r} (available: agile-eye)")
    return AgileEye()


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
    modes = range(8) if args.mode == "all" else [int(args.mode)]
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


def _add_triple(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("values", nargs="*", metavar="X", help=f"three {what} (rad unless --degrees)")
    p.add_argument("--csv", metavar="FILE", help="a CSV file with one row of 3 values per line")
    p.add_argument("--degrees", action="store_true", help="angles in degrees (input and output)")
    p.add_argument("--robot", default="agile-eye", help="robot model (default: agile-eye)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spmkit",
        description="Kinematics and trajectory planning for spherical parallel manipulators.")
    parser.add_argument("--version", action="version", version=f"spmkit {__version__}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", help="machine-readable JSON output")
    common.add_argument("--quiet", action="store_true", help="no progress output")
    common.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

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

    p = sub.add_parser("train", parents=[common],
                       help="train the neural FK networks (needs the 'train' extra: JAX)")
    p.add_argument("--trainer", default="best",
                   choices=["paper", "levenberg-marquardt", "best", "all"],
                   help="which shipped recipe to reproduce (default: best)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="models", help="output folder (default: ./models)")
    p.add_argument("--per-mode", action="store_true",
                   help="train one network per working mode (8 trainings) instead of sharing one")
    p.set_defaults(func=cmd_train)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``spmkit`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args.func(args))
    except PlanningError as exc:
        if args.debug:
            raise
        print(f"spmkit: no feasible plan: {exc}", file=sys.stderr)
        return EXIT_INFEASIBLE
    except (SpmkitError, OSError) as exc:
        if args.debug:
            raise
        print(f"spmkit: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
