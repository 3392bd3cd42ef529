"""What the sub-commands share: exit codes, argument types, reading their inputs."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from .._text import printable
from ..errors import SpmkitError
from ..planner.options import PLANNER_FIELDS

__all__ = ["EXIT_INFEASIBLE", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_TERMINATED", "EXIT_USAGE",
           "Parser", "UsageError", "add_planning_options", "add_triple", "bundled_scenario",
           "check_file_target", "emit", "finite_float", "finite_or_none", "fmt_row",
           "load_scenario", "masses_of", "num_text", "positive_float", "progress",
           "progress_bar", "read_triples", "robot_of", "robot_spec", "scenario_paths",
           "seed_type", "short", "worker_count", "writable_folder"]

EXIT_OK, EXIT_INFEASIBLE, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_TERMINATED = 143


class UsageError(SpmkitError):
    """A command-line argument is wrong."""


class Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit code 2), like every other user mistake."""

    def error(self, message: str) -> NoReturn:
        """One line on stderr and exit code 2 (a usage mistake)."""
        print(f"spmkit: error: {short(message)} (see '{self.prog} --help')", file=sys.stderr)
        sys.exit(EXIT_USAGE)


def number_type(*, positive: bool) -> Any:
    """An argparse type: a finite number (> 0 if ``positive``); argparse names the option."""
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        if not math.isfinite(x) or (positive and x <= 0):
            raise argparse.ArgumentTypeError(
                f"must be a finite number{' > 0' if positive else ''}, got {text!r}")
        return x

    parse.__doc__ = f"``text`` as a finite float{' > 0' if positive else ''} (argparse type)."
    return parse


positive_float = number_type(positive=True)
finite_float = number_type(positive=False)


def seed_type(text: str) -> int:
    """An argparse type: a seed, an integer in [0, 2**63)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2**63), got {text!r}")
    return value


def robot_spec(spec: str) -> Any:
    """``--robot``: a model name without geometry (``agile-eye``) or a robot file (TOML)."""
    from .. import robots

    if not spec.strip():
        raise UsageError("--robot: empty (give a model name or a robot file, FILE.toml)")
    if spec in robots.MODELS:
        try:
            return robots.RobotSpec(robots.get(spec))
        except SpmkitError as exc:  # "spm" needs a geometry: a file gives it
            raise UsageError(f"--robot: {exc}") from None
    if not Path(spec).is_file():
        raise UsageError(f"--robot: {spec!r} is neither a robot model ({', '.join(robots.MODELS)})"
                         " nor a robot file")
    return robots.load_spec(spec)


def robot_of(spec: str) -> Any:
    """The robot (kinematics) of ``--robot``."""
    return robot_spec(spec).robot


def read_triples(args: argparse.Namespace, what: str) -> np.ndarray:
    """The 3 values on the command line, or the rows of ``--csv FILE``."""
    if args.csv is not None:
        if args.values:
            raise UsageError(f"give either 3 {what} values or --csv, not both")
        path = Path(args.csv)
        if not path.is_file():
            raise UsageError(f"{path}: no such file")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy warns of an empty file: the check says it
            try:
                data = np.loadtxt(path, delimiter=",", ndmin=2, comments="#")
            except (ValueError, UnicodeDecodeError) as exc:
                raise UsageError(f"{path}: not a CSV of numbers ({short(str(exc), 120)})"
                                 ) from None
        if data.size == 0:
            raise UsageError(f"{path}: no rows (a CSV of 3 numbers per line)")
        if data.shape[1] != 3:
            raise UsageError(f"{path}: expected 3 columns, found {data.shape[1]}")
        if not np.isfinite(data).all():
            raise UsageError(f"{path}: a value is NaN or infinite")
        return data
    if len(args.values) != 3:
        raise UsageError(f"expected 3 {what} values, got {len(args.values)}")
    try:
        out = np.array([float(v) for v in args.values])
    except ValueError as exc:
        raise UsageError(f"{what} values must be numbers ({exc})") from None
    if not np.isfinite(out).all():
        raise UsageError(f"{what} values must be finite, got a NaN or inf")
    return out


def emit(args: argparse.Namespace, payload: dict[str, Any], text: str) -> None:
    """Print the JSON payload, or the text (whose user strings the commands escape with
    :func:`~spmkit._text.printable`: a name cannot clear the screen or forge a line)."""
    if args.json:
        print(json.dumps(payload, indent=2))  # JSON escapes control characters itself
    else:
        print(text)  # every user string in it went through printable()


def fmt_row(row: Sequence[float]) -> str:
    """A row of numbers as aligned text (10 decimals)."""
    return "  ".join(f"{x: .10f}" for x in row)


def short(text: str, limit: int = 400) -> str:
    """One line of at most ``limit`` characters, its control characters escaped."""
    line = printable(" ".join(str(text).split()))
    return line if len(line) <= limit else line[: limit - 3] + "..."


def check_file_target(path: Path, flag: str) -> None:
    """A file can be written at ``path``: its nearest existing ancestor is a folder one can
    write in."""
    from .._io import check_writable

    try:
        check_writable(path.parent)
    except SpmkitError as exc:
        raise UsageError(f"{flag}: cannot write {printable(str(path))} ({printable(str(exc))})"
                         ) from None


def finite_or_none(x: Any) -> float | None:
    """A float, or None where it is not finite (JSON has no inf)."""
    return float(x) if np.isfinite(x) else None


def masses_of(scenario: Any, command: str) -> Any:
    """The scenario's MassModel, or one line saying that ``command`` needs it."""
    body = scenario.body
    masses = body.mass_model_of(scenario.robot) if body is not None else None
    if masses is None:
        raise UsageError(f"{printable(scenario.source)}: {command} needs the masses: give "
                         "[robot.body] a density (unit m, cm or mm) or the bodies' masses")
    return masses


def progress_bar(args: argparse.Namespace, total: int | None, desc: str) -> Any:
    """A tqdm bar on stderr (off with --quiet or --json), of ``total`` steps."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="epoch", disable=args.quiet or args.json,
                file=sys.stderr, leave=False)


def progress(args: argparse.Namespace, total: int, what: str = "planning",
              unit: str = "scenario") -> Any:
    """A progress bar on stderr counting finished scenarios (off with --quiet or --json)."""
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, desc=what, file=sys.stderr,
                disable=args.quiet or args.json or total < 2, leave=False)


def writable_folder(folder: str) -> Path:
    """A folder files can be written into (made if absent), checked before any work."""
    import tempfile

    if not str(folder).strip():
        raise UsageError("--out: the folder name is empty")
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=out).close()
    except OSError as exc:
        raise UsageError(f"--out: cannot write into {out} ({exc.strerror or exc})") from None
    return out


def bundled_scenario() -> Path:
    """The bundled paper scenario's file."""
    from importlib import resources

    return Path(str(resources.files("spmkit.scenarios") / "paper.toml"))


def scenario_paths(items: list[str]) -> list[Path]:
    """The scenario files of the command line (files, or the .toml files of folders)."""
    if not items:
        return [bundled_scenario()]
    out: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = sorted(p.glob("*.toml"))
            if not found:
                raise UsageError(f"{p}: no .toml scenario files in this folder")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise UsageError(f"{p}: no such scenario file or folder")
    return out


def load_scenario(path: Path, rate: float | None, robot: str | None = None) -> Any:
    """The validated scenario of ``path``, with the ``--rate`` and ``--robot`` overrides."""
    from ..planner import Scenario

    scenario = Scenario.from_file(path, robot=None if robot is None else robot_spec(robot))
    if rate is not None:
        scenario = scenario.with_options(rate=rate).validate()
    return scenario


def worker_count(jobs: int, tasks: int) -> int:
    """joblib-style ``--jobs`` (N > 0 workers, -1 all CPUs, -2 all but one, ...), capped."""
    cpus = os.cpu_count() or 1
    if jobs == 0:
        raise UsageError("--jobs must be a positive number of workers, or -1 for all CPUs")
    n = jobs if jobs > 0 else cpus + 1 + jobs
    if n < 1:
        raise UsageError(f"--jobs {jobs} leaves no worker on {cpus} CPUs")
    return max(1, min(n, cpus, tasks))


def add_triple(p: argparse.ArgumentParser, what: str) -> None:
    """The three values (or ``--csv``), ``--degrees`` and ``--robot`` of ik, fk and kci."""
    p.add_argument("values", nargs="*", metavar="X", help=f"three {what} (rad unless --degrees)")
    p.add_argument("--csv", metavar="FILE", help="a CSV file with one row of 3 values per line")
    p.add_argument("--degrees", action="store_true", help="angles in degrees (input and output)")
    p.add_argument("--robot", default="agile-eye",
                   help="a robot file (TOML with a [robot] table: a scenario or a robot "
                        "description) or the model name agile-eye (the default)")


def add_planning_options(p: argparse.ArgumentParser) -> None:
    """``--fk`` and ``--rate``: how the commands that plan (plan, simulate) plan."""
    for name in ("fk", "rate"):
        fld = PLANNER_FIELDS[name]
        p.add_argument(f"--{name}", choices=fld.choices or None,
                       type=fld.argparse_type(f"--{name}") if not fld.choices else None,
                       help=f"{fld.help} (default: the scenario's planner.{name})")


def num_text(x: float | None, spec: str) -> str:
    """``x`` formatted, or "n/a" for None."""
    return "n/a" if x is None else format(x, spec)

