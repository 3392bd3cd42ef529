"""The disks of a coaxial SPM kept apart: the angle between adjacent proximal links.

On a coaxial SPM (the three base joints on one axis: Orbita-like heads, gimbals)
the proximal links are disks stacked on one shaft; adjacent legs' links must stay
between ``separation_min`` and ``separation_max`` apart about the shaft (Orbita3D:
40 to 180 deg).  The separation of legs i and i+1 (in their cyclic order about
the axis, legs 1, 2, 3 at home) is the angle about the common axis from leg i's
intermediate axis ``w_i`` to leg i+1's, measured in the sense in which the legs
follow each other (the three sum to 360 deg); for the symmetric coaxial SPM it
is ``120 deg`` plus the difference of the two joints' angles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from .base import Constraint

__all__ = ["DiskSeparation"]

Array = NDArray[np.float64]


@dataclass(frozen=True, repr=False, eq=False)
class DiskSeparation(Constraint):
    """Adjacent legs of a coaxial SPM between ``minimum`` and ``maximum`` apart (rad).

    Parameters
    ----------
    minimum, maximum : float
        ``0 <= minimum < maximum <= 2 pi``; the angle about the common axis between
        adjacent legs' intermediate axes.
    name : str

    Notes
    -----
    Columns: per pair (legs 1-2, 2-3, 3-1), ``separation - minimum`` and ``maximum -
    separation`` (6, rad).  A joint turning by ``d`` moves its two separations by
    ``d`` each: ``joint_lipschitz = 2`` (the difference of two joints).  The robot
    (:meth:`for_robot`) must be coaxial.
    """

    minimum: float = 0.0
    maximum: float = 2 * math.pi
    name: str = "disk separation"
    unit: str = "rad"
    rotation_lipschitz: float = 0.0
    joint_lipschitz: float = 2.0
    legs: Any = None  # (axis (3,), frame (3, 3), joint terms (3, 3, 3), sense): for_robot

    def __post_init__(self) -> None:
        lo, hi = self.minimum, self.maximum
        if any(isinstance(x, bool) or not isinstance(x, int | float | np.floating)
               for x in (lo, hi)) or not (0.0 <= lo < hi <= 2 * math.pi):
            raise InvalidInputError(f"separation limits must satisfy 0 <= min < max <= 360 "
                                    f"deg, got ({lo!r}, {hi!r}) rad")
        object.__setattr__(self, "minimum", float(lo))
        object.__setattr__(self, "maximum", float(hi))

    def for_robot(self, robot: Any) -> DiskSeparation:
        """Bound to a coaxial robot's legs (an :class:`~spmkit.errors.InvalidInputError`
        for any other robot)."""
        legs = robot.legs
        if not legs.coaxial:
            raise InvalidInputError(f"{self.name!r}: separation limits need a coaxial SPM "
                                    "(the three base joints on one axis)")
        s = legs.base_axes[0] / np.linalg.norm(legs.base_axes[0])
        ref = np.array([1.0, 0.0, 0.0]) if abs(s[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = ref - (ref @ s) * s
        x /= np.linalg.norm(x)
        frame = np.stack([x, np.cross(s, x), s])
        home = _gaps(_azimuths(legs.joint_terms, frame, np.zeros((1, 3))), 1.0)[0]
        sense = 1.0 if abs(home.sum() - 2 * math.pi) < 1e-6 else -1.0
        return replace(self, legs=(frame, legs.joint_terms, sense))

    def to_dict(self) -> dict[str, Any]:
        """The name, type and limits (rad)."""
        return {"name": self.name, "type": "DiskSeparation", "unit": "rad",
                "minimum": self.minimum, "maximum": self.maximum}

    def separations(self, joints: Array) -> Array:
        """The separations (N, 3) rad of legs 1-2, 2-3, 3-1 at joint readings (N, 3)."""
        if self.legs is None:
            raise InvalidInputError(f"{self.name!r}: no robot: the planner and the tracker "
                                    "bind it (for_robot)")
        frame, terms, sense = self.legs
        return _gaps(_azimuths(terms, frame, np.asarray(joints, dtype=np.float64)), sense)

    def margins(self, joints: Array, rotations: Array) -> Array:
        """``separation - min`` then ``max - separation`` per pair (N, 6) rad."""
        sep = self.separations(joints)
        return np.concatenate([sep - self.minimum, self.maximum - sep], axis=1)

    def labels(self, count: int) -> list[str]:
        """Each pair's lower and upper bound."""
        pairs = ("legs 1-2", "legs 2-3", "legs 3-1")
        lo, hi = math.degrees(self.minimum), math.degrees(self.maximum)
        return ([f"{self.name} {p} >= {lo:.4g} deg" for p in pairs]
                + [f"{self.name} {p} <= {hi:.4g} deg" for p in pairs])[:count]

    def __repr__(self) -> str:
        return (f"DiskSeparation(minimum={self.minimum:.6g}, maximum={self.maximum:.6g}, "
                f"name={self.name!r})")


def _azimuths(terms: Array, frame: Array, joints: Array) -> Array:
    """Azimuths (N, 3) about the frame's z axis of the legs' intermediate axes."""
    a, b, c = terms
    w = a + b * np.cos(joints)[..., None] + c * np.sin(joints)[..., None]  # (N, 3, 3)
    local = w @ frame.T
    return np.arctan2(local[..., 1], local[..., 0])


def _gaps(az: Array, sense: float) -> Array:
    """Angles in [0, 2 pi) from leg i to leg i+1 (cyclic), in the given sense."""
    d = sense * (np.roll(az, -1, axis=-1) - az)
    return np.mod(d, 2 * math.pi)
