"""``spmkit train``: train the neural FK networks."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .common import (
    EXIT_OK,
    UsageError,
    emit,
    progress_bar,
    robot_spec,
    seed_type,
    writable_folder,
)

__all__ = ["register", "run"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``train`` sub-command's arguments."""
    p = sub.add_parser("train", parents=[common],
                       help="train the neural FK networks (needs the 'train' extra: JAX)")
    p.add_argument("--trainer", default="best",
                   choices=["paper", "levenberg-marquardt", "best", "all"],
                   help="which shipped recipe to reproduce (default: best)")
    p.add_argument("--seed", type=seed_type, default=0)
    p.add_argument("--out", default="models", help="output folder (default: ./models)")
    p.add_argument("--per-mode", action="store_true",
                   help="train one network per working mode (8 trainings) instead of sharing one")
    p.add_argument("--robot", metavar="FILE.toml",
                   help="train for this file's robot and working mode (a scenario or robot "
                        "file: any SPM) instead of reproducing the shipped Agile Eye models; "
                        "writes OUT/<name>-<trainer>.npz for planner.model_file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Train the networks asked for and write them; the exit code."""
    try:
        from ..neural.defaults import RECIPES, train_default
        from ..neural.training import jax_x64

        jax_x64()
    except ImportError as exc:
        raise UsageError(f"{exc}") from None
    kinds = list(RECIPES) if args.trainer == "all" else [args.trainer]
    out_dir = writable_folder(args.out)  # checked before minutes of training
    if args.robot is not None:
        if args.per_mode:
            raise UsageError("--per-mode trains the shipped Agile Eye models mode by mode; with "
                             "--robot the network is for the robot file's working mode")
        return train_for_scenario(args, kinds, out_dir)
    summary = {}
    for kind in kinds:
        recipe = RECIPES[kind]
        bar = progress_bar(args, recipe.get("max_epochs"), f"train {kind}")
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
    emit(args, summary, "\n".join(lines))
    return EXIT_OK


def train_for_scenario(args: argparse.Namespace, kinds: list[str], out_dir: Path) -> int:
    """``spmkit train --robot FILE.toml``: networks for that file's robot and working mode."""
    from ..neural import NeuralFK

    spec = robot_spec(args.robot)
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
    emit(args, summary, "\n".join(lines))
    return EXIT_OK
