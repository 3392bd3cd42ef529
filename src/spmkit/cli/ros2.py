"""``spmkit ros2``: the tracker as the ROS 2 node spmkit."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .._text import printable
from .common import (
    EXIT_OK,
    UsageError,
    load_scenario,
)

__all__ = ["register", "run"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``ros2`` sub-command's arguments."""
    p = sub.add_parser("ros2", parents=[common],
                       help="run the tracker as the ROS 2 node spmkit (extra ros)")
    p.add_argument("scenario", metavar="SCENARIO.toml",
                   help="a scenario with [limits] (velocity, acceleration)")
    p.add_argument("--rate", type=float, help="the tracker's rate in Hz (default: the "
                                              "node's rate_hz parameter, 1000)")
    p.add_argument("--robot", metavar="FILE.toml",
                   help="this file's robot instead of the scenario's")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the ROS 2 node until Ctrl-C or SIGTERM; the exit code."""
    try:
        import rclpy  # noqa: F401
    except ImportError:
        raise UsageError("spmkit ros2 needs ROS 2 Jazzy's rclpy: pip install "
                         "'spmkit[ros]'") from None
    from ..integrations.ros2 import run_node

    if args.rate is not None and not (np.isfinite(args.rate) and 1.0 <= args.rate <= 1e4):
        raise UsageError("--rate must lie in [1, 10000] Hz")
    path = Path(args.scenario)
    scenario = load_scenario(path, None, args.robot)
    from ..online import Tracker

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
