"""``spmkit ik``: inverse kinematics of poses."""

from __future__ import annotations

import argparse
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
    """The ``ik`` sub-command's arguments."""
    p = sub.add_parser("ik", parents=[common], help="inverse kinematics of a pose")
    add_triple(p, "ZYX Euler angles phi theta psi")
    p.add_argument("--mode", default="all", choices=["all", *map(str, range(8))],
                   help="working mode 0..7 (bit i: leg i+1 on its second branch), or all")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the joint values of the poses in the working modes asked; the exit code."""
    robot = robot_of(args.robot)
    euler = read_triples(args, "Euler-angle")
    modes = range(robot.n_working_modes) if args.mode == "all" else [int(args.mode)]
    result = {m: robot.ik(euler, m, degrees=args.degrees) for m in modes}
    unit = "deg" if args.degrees else "rad"
    payload = {"euler": euler.tolist(), "unit": unit,
               "joint_angles": {str(m): t.tolist() for m, t in result.items()}}
    lines = [f"# IK of ZYX Euler [phi, theta, psi] ({unit}); joint angles [theta1..3]"]
    for m, t in result.items():
        for row in np.atleast_2d(t):
            lines.append(f"mode {m}: {fmt_row(row)}")
    emit(args, payload, "\n".join(lines))
    return EXIT_OK
