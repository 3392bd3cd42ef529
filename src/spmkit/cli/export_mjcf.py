"""``spmkit export-mjcf``: the closed chain as a MuJoCo model (MJCF)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .._text import printable
from .._version import __version__
from .common import (
    EXIT_OK,
    UsageError,
    check_file_target,
    emit,
    load_scenario,
    masses_of,
)

__all__ = ["register", "run"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``export-mjcf`` sub-command's arguments."""
    p = sub.add_parser("export-mjcf", parents=[common],
                       help="the closed chain as a MuJoCo model (MJCF)")
    p.add_argument("scenario", metavar="SCENARIO.toml",
                   help="its robot, [robot.body] with masses, balls and start")
    p.add_argument("--out", required=True, metavar="ROBOT.xml")
    p.add_argument("--robot", metavar="FILE.toml",
                   help="this file's robot instead of the scenario's")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the scenario's closed chain as MJCF; the exit code."""
    from .._io import atomic_write
    from ..integrations.mujoco import to_mjcf

    out = Path(args.out)
    if out.suffix != ".xml" or out.is_dir():
        raise UsageError(f"--out must name a .xml file, got {out}")
    check_file_target(out, "--out")
    scenario = load_scenario(Path(args.scenario), None, args.robot)
    masses = masses_of(scenario, "export-mjcf")
    xml = to_mjcf(scenario.robot, masses, scenario.body, working_mode=scenario.working_mode,
                  reference_pose=scenario.initial_pose, start_joints=scenario.start,
                  start_pose=scenario.initial_pose,
                  balls=list(scenario.obstacles) + list(scenario.singular_points),
                  joint_range=scenario.joint_range,
                  model_name=printable(scenario.name or out.stem))
    atomic_write(out, lambda f: f.write(xml))
    emit(args, {"mjcf": str(out), "bodies": 7, "joints": 7, "loop_constraints": 2,
                 "spmkit_version": __version__},
          f"wrote {printable(str(out))}: the closed chain (7 hinges, 2 loop constraints, "
          "actuators theta1..3, keyframe start)")
    return EXIT_OK
