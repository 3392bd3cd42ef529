"""``spmkit track``: the online tracker following a scenario's [target]."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from .._text import printable
from .common import (
    EXIT_OK,
    UsageError,
    emit,
    load_scenario,
)

__all__ = ["register", "run"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``track`` sub-command's arguments."""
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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Simulate the tracker following the scenario's target and write the outputs; the exit code."""
    from .._io import check_output_folder

    try:
        from ..online import Tracker, track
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
    scenario = load_scenario(path, None, args.robot)
    if scenario.target is None:
        raise UsageError(f"{printable(str(path))} has no [target] table (the motion to track)")
    tracker = Tracker.from_scenario(scenario, rate_hz=args.rate)
    result = track(tracker, scenario.target, args.duration)
    from ..report.tracking import track_document, write_track_outputs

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
    emit(args, track_document(result, scenario) | {"files": [str(p) for p in written]}, text)
    return EXIT_OK
