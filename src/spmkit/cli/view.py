"""``spmkit view``: open a plan's report."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .common import (
    EXIT_OK,
    UsageError,
)

__all__ = ["register", "run"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``view`` sub-command's arguments."""
    p = sub.add_parser("view", parents=[common], help="open a plan's report.html and viewer")
    p.add_argument("dir", help="an output folder of spmkit plan")
    p.add_argument("--no-browser", action="store_true", help="only print the page's URI")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Open (or print) a plan's report page; the exit code."""
    import webbrowser

    page = Path(args.dir) / "report.html" if Path(args.dir).is_dir() else Path(args.dir)
    if not page.is_file():
        raise UsageError(f"{page}: no report.html here (run spmkit plan --out DIR first)")
    print(page.resolve().as_uri())
    if not args.no_browser:
        webbrowser.open(page.resolve().as_uri())
    return EXIT_OK
