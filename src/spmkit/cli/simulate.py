"""``spmkit simulate``: plan, then replay the plan in MuJoCo."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from ..planner.sizes import EXPORT_RATE
from .common import (
    EXIT_INFEASIBLE,
    EXIT_OK,
    UsageError,
    add_planning_options,
    emit,
    load_scenario,
    masses_of,
)
from .plan import summary

__all__ = ["register", "run"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``simulate`` sub-command's arguments."""
    p = sub.add_parser("simulate", parents=[common],
                       help="plan, then replay the plan in MuJoCo (the closed chain)")
    p.add_argument("scenario", metavar="SCENARIO.toml",
                   help="a scenario whose [robot.body] holds masses")
    p.add_argument("--out", default="spmkit-sim", help="output folder (default: ./spmkit-sim)")
    add_planning_options(p)
    p.add_argument("--robot", metavar="FILE.toml",
                   help="this file's robot instead of the scenario's")
    p.add_argument("--timestep", type=float, default=1e-4,
                   help="MuJoCo's time step (s; 1e-6 .. 2e-4, default 1e-4)")
    p.add_argument("--bandwidth", type=float, default=10.0,
                   help="the weak PD's bandwidth (Hz; 0: open loop; default 10)")
    p.add_argument("--no-contacts", action="store_true",
                   help="no collisions between the links")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG/SVG figures")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plan, replay the plan in MuJoCo and write both; the exit code."""
    from .._io import check_output_folder
    from ..batch import result_row
    from ..planner import plan
    from ..report.outputs import write_plan_outputs

    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise UsageError("spmkit simulate needs MuJoCo: pip install 'spmkit[sim]'") from None
    from ..integrations.mujoco import simulate

    if not (np.isfinite(args.timestep) and 1e-6 <= args.timestep <= 2e-4):
        raise UsageError("--timestep must lie in [1e-6, 2e-4] s (larger steps do not hold the "
                         "closed chain's loops)")
    if not (np.isfinite(args.bandwidth) and 0 <= args.bandwidth <= 0.01 / args.timestep):
        raise UsageError(f"--bandwidth must lie in [0, {0.01 / args.timestep:g}] Hz (0.01 / "
                         "--timestep; a stiffer PD is unstable at this time step)")
    out = check_output_folder(args.out)
    path = Path(args.scenario)
    scenario = load_scenario(path, args.rate, args.robot)
    masses_of(scenario, "simulate")
    result = plan(scenario, fk=args.fk)
    sim = simulate(result.scenario, result.trajectory, timestep=args.timestep,
                   bandwidth_hz=args.bandwidth, contacts=not args.no_contacts)
    write_plan_outputs(result, out, rate=max(result.scenario.options.rate, EXPORT_RATE),
                       figures=not args.no_figures, simulation=sim)
    planned = result_row(path, out, result)
    d = sim.to_dict()
    row = planned | {"simulation": d}
    text = (summary([planned])
            + f"\n  MuJoCo: joint tracking error {d['tracking_error_rad']:.3g} rad, platform vs "
            f"FK {sim.pose_gap:.3g} rad, loop closure {d['loop_error_m']:.3g} m, "
            f"{d['contact_steps']} steps in contact; peak torque "
            + ", ".join(f"{x:.3g}" for x in d["peak_feedforward_nm"]) + " N m")
    emit(args, row, text)
    return EXIT_OK if result.success else EXIT_INFEASIBLE
