"""``spmkit kci``: the conditioning index of poses."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from .common import (
    EXIT_OK,
    add_triple,
    emit,
    read_triples,
    robot_of,
)

__all__ = ["register", "run"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``kci`` sub-command's arguments."""
    p = sub.add_parser("kci", parents=[common], help="conditioning index of a pose")
    add_triple(p, "ZYX Euler angles phi theta psi")
    p.add_argument("--matrix", default="K^-1 J", choices=["K^-1 J", "J"])
    p.add_argument("--norm", default="2", choices=["2", "frobenius"])
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the KCI and the distance to singularity of the poses; the exit code."""
    robot = robot_of(args.robot)
    euler = read_triples(args, "Euler-angle")
    kci = robot.kci(euler, matrix=args.matrix, norm=args.norm, degrees=args.degrees)
    dist = robot.distance_to_singularity(euler, degrees=args.degrees)
    payload = {"euler": euler.tolist(), "kci": np.asarray(kci).tolist(),
               "distance_to_singularity_rad": np.asarray(dist).tolist(),
               "definition": f"1/cond_{args.norm}({args.matrix})"}
    lines = [f"# KCI = 1/cond_{args.norm}({args.matrix}), distance to singularity (rad)"]
    lines += [f"kci {k:.10f}  distance {d:.10f}"
              for k, d in zip(np.atleast_1d(kci), np.atleast_1d(dist), strict=True)]
    emit(args, payload, "\n".join(lines))
    return EXIT_OK
