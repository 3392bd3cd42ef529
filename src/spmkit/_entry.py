"""The ``spmkit`` console script (private): Ctrl-C is handled from the first moment.

Importing the command line takes a while (NumPy, SciPy, matplotlib); a Ctrl-C
or SIGTERM in that time must give one line, not a traceback of the import
machinery.  So this module, which imports nothing heavy, installs the signal
handlers first, then imports and runs :func:`spmkit.cli.main`; once that has
returned, the outputs are complete and a late signal is ignored.

An interrupted run leaves through :func:`os._exit` once its streams are flushed:
CPython remembers a KeyboardInterrupt that escaped code run by a C extension
during an import (``PyRun_String``), even one caught later, and would kill
itself with SIGINT at exit instead of returning 130.
"""

from __future__ import annotations

import os
import signal
import sys
from typing import Any, NoReturn

_CODES = {signal.SIGINT: (130, "interrupted"), signal.SIGTERM: (143, "terminated")}
_INTERRUPTED = {code for code, _ in _CODES.values()}


def _leave(code: int) -> NoReturn:
    """Exit with ``code`` now: streams flushed, no interpreter shutdown."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed or broken pipe: nothing more to say
            pass
    os._exit(code)


def main() -> NoReturn:
    """Run the command line (``sys.argv``) and exit with its code."""
    received: list[int] = []

    def early(signum: int, frame: Any) -> None:
        received.append(signum)
        raise KeyboardInterrupt

    for signum in _CODES:
        if signal.getsignal(signum) is not signal.SIG_IGN:
            signal.signal(signum, early)
    try:
        from .cli import main as cli_main

        code = cli_main()  # it installs its own handlers (a signal before: caught here)
    except BaseException as exc:
        # a C extension interrupted during its import may turn the KeyboardInterrupt into
        # an ImportError of its own (SciPy's HiGHS does): the flag tells
        if not (isinstance(exc, KeyboardInterrupt) or received) or "--debug" in sys.argv:
            raise
        code, word = _CODES[received[0] if received else signal.SIGINT]
        print(f"spmkit: {word}", file=sys.stderr)
        _leave(code)
    if code in _INTERRUPTED:
        _leave(code)
    for signum in _CODES:  # done: the outputs are complete, a late signal changes nothing
        if signal.getsignal(signum) is not signal.SIG_IGN:
            signal.signal(signum, signal.SIG_IGN)
    sys.exit(code)
