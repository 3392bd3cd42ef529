"""``spmkit fk``: forward kinematics: every assembly mode."""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from .common import (
    EXIT_OK,
    add_triple,
    emit,
    fmt_row,
    read_triples,
    robot_of,
)

__all__ = ["register", "run"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``fk`` sub-command's arguments."""
    p = sub.add_parser("fk", parents=[common], help="forward kinematics (all assembly modes)")
    add_triple(p, "joint angles theta1 theta2 theta3")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print every assembly mode of the joint values; the exit code."""
    robot = robot_of(args.robot)
    theta = read_triples(args, "joint-angle")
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
        lines += [f"{names[i]:<{width}}  {fmt_row(block[i])}" for i in found]
        if not found:
            lines.append("no regular assembly mode")
    emit(args, payload, "\n".join(lines))
    return EXIT_OK
