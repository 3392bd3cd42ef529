"""numba's ``njit``, or where numba is absent a decorator that leaves the function as is.

Compiled loops in spmkit (the general SPM's all-solution FK, the tracker's period)
each have a twin for when numba is missing: the FK a vectorised numpy path (also
used where ``COMPILES`` is false, under ``NUMBA_DISABLE_JIT``), the tracker the same
loops interpreted.  ``HAVE_NUMBA``: numba imports.
"""

from __future__ import annotations

from typing import Any

try:
    from numba import config, njit
    HAVE_NUMBA = True
    #: numba compiles (``NUMBA_DISABLE_JIT=1`` leaves every function interpreted)
    COMPILES = not config.DISABLE_JIT
except ImportError:  # pragma: no cover - exercised where numba is absent
    HAVE_NUMBA = COMPILES = False

    def njit(*args: Any, **kwargs: Any) -> Any:  # type: ignore[no-redef]
        """No numba: the plain Python function."""
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

__all__ = ["COMPILES", "HAVE_NUMBA", "njit"]
