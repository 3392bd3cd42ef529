"""The actuated joints' ranges: hard stops, cables, what the machine allows.

A :class:`JointRange` bounds every joint value (the encoder reading, the
joint's continuous angle along the motion: a coaxial joint that turns twice is
at 4 pi, not 0) between ``lower`` and ``upper``.  Its margin at a
configuration is the distance to the nearer stop, per joint.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_vectors
from ..errors import InvalidInputError

__all__ = ["JointRange"]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class JointRange:
    """Per-joint ranges ``lower <= theta <= upper`` (rad).

    Parameters
    ----------
    lower, upper : float or array_like, shape (3,)
        The stops of each joint (one value for all, or one per joint), finite,
        ``lower < upper``.
    degrees : bool
        The stops are in degrees.
    """

    lower: Any
    upper: Any
    degrees: bool = False

    def __post_init__(self) -> None:
        vals = []
        for name in ("lower", "upper"):
            x = getattr(self, name)
            if isinstance(x, bool | np.bool_):
                raise InvalidInputError(f"{name} must be an angle or one per joint, got {x!r}")
            arr = as_vectors([x, x, x] if np.ndim(x) == 0 else x, name, degrees=self.degrees)
            if arr.shape != (3,):
                raise InvalidInputError(f"{name} must be an angle or 3 angles (one per joint), "
                                        f"got shape {arr.shape}")
            arr.setflags(write=False)
            vals.append(arr)
        lo, hi = vals
        bad = np.flatnonzero(~(lo < hi))
        if len(bad):
            raise InvalidInputError(f"joint {bad[0] + 1}: the lower stop {lo[bad[0]]:.6g} rad "
                                    f"is not below the upper {hi[bad[0]]:.6g} rad")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "degrees", False)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, JointRange) and np.array_equal(self.lower, other.lower)
                and np.array_equal(self.upper, other.upper))

    __hash__ = None  # type: ignore[assignment]

    def margins(self, theta: ArrayLike) -> Array:
        """Distance (..., 3) of every joint value (..., 3) to its nearer stop (rad); < 0 outside."""
        t = np.asarray(theta, dtype=np.float64)
        return np.minimum(t - self.lower, self.upper - t)

    def contains(self, theta: ArrayLike) -> NDArray[np.bool_]:
        """Every joint within its range (...,)."""
        return (self.margins(theta) >= 0).all(axis=-1)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: ``lower``, ``upper`` (rad)."""
        return {"lower": self.lower.tolist(), "upper": self.upper.tolist()}
