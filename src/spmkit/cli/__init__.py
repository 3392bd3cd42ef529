"""The ``spmkit`` command line: one module per sub-command, each registering its own
arguments (:func:`register`) and running them (:func:`run`).

Every sub-command validates its input first.  A user mistake prints one line
``spmkit: error: ...`` on stderr and exits with code 2 (no traceback unless
``--debug``); an infeasible plan exits with 1.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import warnings
from collections.abc import Sequence
from typing import Any

from .._version import __version__
from ..errors import DesignError, PlanningError, SpmkitError
from . import (
    atlas,
    calibrate,
    design,
    export_mjcf,
    figures,
    fk,
    ik,
    kci,
    plan,
    ros2,
    simulate,
    singularities,
    track,
    train,
    view,
)
from .common import (
    EXIT_INFEASIBLE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    EXIT_USAGE,
    Parser,
    UsageError,
    short,
)
from .plan import plan_file

__all__ = [
    "COMMANDS",
    "EXIT_INFEASIBLE",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_TERMINATED",
    "EXIT_USAGE",
    "UsageError",
    "build_parser",
    "main",
    "plan_file",
]

#: the sub-commands, in the order ``spmkit --help`` lists them
COMMANDS = (ik, fk, calibrate, export_mjcf, simulate, track, ros2, kci, plan, atlas, design,
            view, figures, singularities, train)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``spmkit`` command and its sub-commands."""
    parser = Parser(
        prog="spmkit",
        description="Kinematics and trajectory planning for spherical parallel manipulators.")
    parser.add_argument("--version", action="version", version=f"spmkit {__version__}")
    common = Parser(add_help=False)
    common.add_argument("--json", action="store_true", help="machine-readable JSON output")
    common.add_argument("--quiet", action="store_true", help="no progress output")
    common.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)

    for command in COMMANDS:
        command.register(sub, common)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``spmkit`` console script; returns the exit code.

    Ctrl-C (SIGINT) prints one line and returns 130, and SIGTERM (``kill``,
    ``timeout``) returns 143, whatever the code it interrupted made of it; an
    interrupted ``plan`` leaves its output folder as it was (outputs are
    swapped in only when complete).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    received: list[int] = []

    def on_signal(signum: int, frame: Any) -> None:
        received.append(signum)
        raise KeyboardInterrupt

    # (a signal that the caller ignores, as SIGINT for a background job, stays ignored)
    hooked = {}
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(signum) is not signal.SIG_IGN:
                hooked[signum] = signal.signal(signum, on_signal)
    # warnings are held back until the end: an interrupted import makes some libraries
    # warn (matplotlib: "Unable to import Axes3D"), which must not add to the one line
    try:
        with warnings.catch_warnings(record=True) as caught:
            try:
                parser = build_parser()
                args = parser.parse_args(argv)
                if args.command is None:
                    parser.print_help()
                    return EXIT_USAGE
                return _run(args)
            except BaseException:
                # a library may also turn the KeyboardInterrupt into an error of its own
                # (matplotlib does, inside an interrupted import): the flag tells
                if not received or "--debug" in argv:
                    raise
                if received[0] == signal.SIGTERM:
                    print("spmkit: terminated", file=sys.stderr)
                    return EXIT_TERMINATED
                print("spmkit: interrupted", file=sys.stderr)
                return EXIT_INTERRUPTED
    finally:
        for signum, previous in hooked.items():
            signal.signal(signum, previous)
        if not received:  # outside the catch: showwarning is the real one again
            for w in caught:
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)


def _run(args: argparse.Namespace) -> int:
    try:
        return int(args.func(args))
    except PlanningError as exc:
        if args.debug:
            raise
        print(f"spmkit: no feasible plan: {short(str(exc))}", file=sys.stderr)
        return EXIT_INFEASIBLE
    except DesignError as exc:
        if args.debug:
            raise
        print(f"spmkit: no feasible design: {short(str(exc))}", file=sys.stderr)
        return EXIT_INFEASIBLE
    except (SpmkitError, OSError) as exc:
        if args.debug:
            raise
        print(f"spmkit: error: {short(str(exc))}", file=sys.stderr)
        return EXIT_USAGE
