"""The one validation layer of scenarios (private): typed checks naming file and field.

The TOML parsers (:mod:`spmkit.planner.scenario_file`, the robot tables of
:mod:`spmkit.robots.description`) and the dataclasses built in code
(:class:`~spmkit.planner.Scenario`, :class:`~spmkit.planner.Ball`,
:class:`~spmkit.planner.PlannerOptions`, ...) check their values here, so a
value refused in a file is refused in code with the same message, always as a
:class:`~spmkit.errors.ScenarioError` (never a ``TypeError``, ``OverflowError``
or ``ZeroDivisionError`` later).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validation import brief
from .errors import ScenarioError

__all__ = ["Checker", "is_number", "read_toml"]

Array = NDArray[np.float64]


def read_toml(path: Any, what: str = "file") -> dict[str, Any]:
    """The tables of a TOML file; a :class:`~spmkit.errors.ScenarioError` naming it when it
    is absent (``no such {what}``) or not TOML."""
    import tomllib
    from pathlib import Path

    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"{p}: no such {what}")
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{p}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ScenarioError(f"{p}: not valid TOML (nested too deeply)") from None


def is_number(v: Any) -> bool:
    """A real number (int, float, or a NumPy real scalar), not a bool."""
    return (isinstance(v, int | float | np.integer | np.floating)
            and not isinstance(v, bool | np.bool_))


class Checker:
    """Checks of values that raise :class:`~spmkit.errors.ScenarioError` ``"source: field: ..."``.

    Parameters
    ----------
    source : str
        What the messages call the scenario (a file name, or ``<scenario>``).
    """

    def __init__(self, source: str = "<scenario>") -> None:
        self.source = source

    def fail(self, fld: str, msg: str) -> ScenarioError:
        """The error for field ``fld`` (``""``: the scenario as a whole)."""
        where = f"{self.source}: " if self.source else ""
        return ScenarioError(f"{where}{fld}: {msg}" if fld else f"{where}{msg}")

    def number(self, v: Any, fld: str, *, positive: bool = False, nonneg: bool = False,
               below: float | None = None, scale: float = 1.0) -> float:
        """A finite real number (times ``scale``); ``positive``: > 0; ``nonneg``: >= 0;
        ``below``: < that bound (after scaling)."""
        if not is_number(v):
            raise self.fail(fld, f"must be a number, got {brief(v)}")
        try:
            x = float(v)
        except OverflowError:
            raise self.fail(fld, f"must be a finite number, got an integer of "
                                 f"{len(str(abs(int(v))))} digits") from None
        if not math.isfinite(x):
            raise self.fail(fld, f"must be finite, got {x}")
        x *= scale
        if not math.isfinite(x):
            raise self.fail(fld, f"must be finite, got {v!r} (too large)")
        shown = brief(v) if scale == 1.0 else f"{x:g}"
        if positive and not x > 0:
            raise self.fail(fld, f"must be > 0, got {shown}")
        if nonneg and not x >= 0:
            raise self.fail(fld, f"must be >= 0, got {shown}")
        if below is not None and not x < below:
            raise self.fail(fld, f"must be < {below:g}, got {shown}")
        return x

    def integer(self, v: Any, fld: str, least: int | None = None,
                most: int | None = None) -> int:
        """An integer (not a bool, not a float) in [least, most]."""
        if isinstance(v, bool | np.bool_) or not isinstance(v, int | np.integer):
            raise self.fail(fld, f"must be an integer, got {brief(v)}")
        x = int(v)
        if (least is not None and x < least) or (most is not None and x > most):
            span = (f"in {least}..{most}" if least is not None and most is not None
                    else f">= {least}" if least is not None else f"<= {most}")
            raise self.fail(fld, f"must be an integer {span}, got {brief(x)}")
        return x

    def vector(self, v: Any, fld: str, size: int = 3, *, scale: float = 1.0,
               max_abs: float | None = None, unit: str = "rad") -> Array:
        """``size`` finite numbers (a list, tuple or 1-D array), times ``scale``."""
        if isinstance(v, np.ndarray):
            if v.ndim != 1:
                raise self.fail(fld, f"must be a list of {size} numbers, got an array of shape "
                                     f"{v.shape}")
            v = v.tolist()
        if not isinstance(v, list | tuple) or len(v) != size:
            n = f"{len(v)} values" if isinstance(v, list | tuple) else brief(v)
            raise self.fail(fld, f"must be a list of {size} numbers, got {n}")
        out = np.array([self.number(x, f"{fld}[{i}]", scale=scale) for i, x in enumerate(v)])
        if max_abs is not None:
            big = np.flatnonzero(np.abs(out) > max_abs)
            if big.size:
                raise self.fail(f"{fld}[{big[0]}]", f"must be within +-{max_abs:g} {unit}, got "
                                                    f"{out[big[0]]:.6g} {unit}")
        return out

    def matrix(self, v: Any, fld: str, columns: int = 3, *, scale: float = 1.0,
               max_rows: int | None = None, max_abs: float | None = None) -> Array:
        """Rows of ``columns`` numbers (a list of lists or a 2-D array): shape (K, columns)."""
        if isinstance(v, np.ndarray):
            if v.ndim != 2 or v.shape[1] != columns:
                raise self.fail(fld, f"must be K x {columns} numbers, got an array of shape "
                                     f"{v.shape}")
            v = v.tolist()
        if not isinstance(v, list | tuple):
            raise self.fail(fld, f"must be a list of [{', '.join('x' * columns)}] lists, got "
                                 f"{brief(v)}")
        if max_rows is not None and len(v) > max_rows:
            raise self.fail(fld, f"{len(v)} rows, more than the limit of {max_rows}")
        out = np.empty((len(v), columns))
        for k, row in enumerate(v):
            out[k] = self.vector(row, f"{fld}[{k}]", columns, scale=scale, max_abs=max_abs)
        return out

    def per_joint(self, v: Any, fld: str, *, positive: bool = False, scale: float = 1.0
                  ) -> Array:
        """A number or one per joint (3): a (3,) array, times ``scale``."""
        if is_number(v):
            x = self.number(v, fld, positive=positive, scale=scale)
            return np.full(3, x)
        out = self.vector(v, fld, scale=scale)
        if positive:
            bad = np.flatnonzero(~(out > 0))
            if bad.size:
                raise self.fail(f"{fld}[{bad[0]}]", f"must be > 0, got {out[bad[0]]:g}")
        return out

    def choice(self, v: Any, fld: str, options: Sequence[str]) -> str:
        """One of ``options`` (strings)."""
        if not isinstance(v, str) or v not in options:
            raise self.fail(fld, f"must be one of {', '.join(map(repr, options))}, got "
                                 f"{brief(v)}")
        return v

    def text(self, v: Any, fld: str, *, nonempty: bool = False) -> str:
        """A string."""
        if not isinstance(v, str):
            raise self.fail(fld, f"must be a string, got {brief(v)}")
        if nonempty and not v:
            raise self.fail(fld, "must not be empty")
        return v

    def boolean(self, v: Any, fld: str) -> bool:
        """``true`` or ``false``."""
        if not isinstance(v, bool | np.bool_):
            raise self.fail(fld, f"must be true or false, got {brief(v)}")
        return bool(v)

    def table(self, data: Any, fld: str, allowed: set[str]) -> dict[str, Any]:
        """A TOML table (dict) with only the ``allowed`` keys."""
        if not isinstance(data, dict):
            raise self.fail(fld, f"must be a table, got {type(data).__name__}")
        unknown = sorted(str(k) for k in set(data) - allowed)
        if unknown:
            raise self.fail(f"{fld}.{unknown[0]}" if fld else unknown[0],
                            f"unknown key (allowed: {', '.join(sorted(allowed))})")
        return data
