"""Keep-in regions of the platform: tilt and torsion about the robot's axis of symmetry.

Bonev's tilt-and-torsion angles (:func:`spmkit.rotations.tilt_torsion`):
``R = Rs(phi) Ra(theta) Rs(sigma - phi)`` about the axis ``s``; the platform's
axis ``R s`` lies at the tilt ``theta`` from ``s`` and the platform has turned by
the torsion ``sigma`` about its own axis.  Camera heads and gimbals state their
workspace so (Reachy 2's head: a tilt cone of 42.5 deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from ..rotations import tilt_torsion
from .base import Constraint

__all__ = ["TiltTorsion"]

Array = NDArray[np.float64]


@dataclass(frozen=True, repr=False)
class TiltTorsion(Constraint):
    """The platform's tilt at most ``tilt``, its torsion within ``torsion`` (rad).

    Parameters
    ----------
    tilt : float
        The largest tilt of the platform's axis ``R s`` from ``s``, in (0, pi).
    torsion : (float, float), optional
        ``(min, max)`` of the torsion, inside (-pi, pi); None: any torsion.
    axis : array_like, shape (3,), optional
        The axis of symmetry ``s``; None: the robot's
        (:attr:`~spmkit.robots.base.SphericalManipulator.symmetry_axis`, set by the
        planner and the tracker).
    name : str

    Notes
    -----
    Columns: ``tilt - theta``, then with a torsion range ``sigma - min`` and ``max -
    sigma`` (rad).  The tilt is 1-Lipschitz in the platform's rotation; the torsion is
    ``1 / cos(theta / 2)``-Lipschitz where the tilt is ``theta`` (the twist angle of
    the unit quaternion), so its bound between two configurations uses the largest
    tilt the motion between them can reach.
    """

    tilt: float = math.pi / 2
    torsion: tuple[float, float] | None = None
    axis: Any = None
    name: str = "tilt and torsion"
    unit: str = "rad"
    rotation_lipschitz: float = 1.0
    joint_lipschitz: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.tilt, bool) or not (isinstance(self.tilt, int | float | np.floating)
                                               and 0.0 < float(self.tilt) < math.pi):
            raise InvalidInputError(f"tilt must be a number in (0, pi) rad, got {self.tilt!r}")
        object.__setattr__(self, "tilt", float(self.tilt))
        if self.torsion is not None:
            try:
                lo, hi = (float(x) for x in self.torsion)
            except (TypeError, ValueError):
                raise InvalidInputError("torsion must be (min, max) rad or None") from None
            if not (-math.pi < lo < hi < math.pi):
                raise InvalidInputError(f"torsion must satisfy -pi < min < max < pi, got "
                                        f"({lo:g}, {hi:g}) rad")
            object.__setattr__(self, "torsion", (lo, hi))
        if self.axis is not None:
            s = np.asarray(self.axis, dtype=np.float64)
            if s.shape != (3,) or not (np.isfinite(s).all() and np.linalg.norm(s) > 1e-9):
                raise InvalidInputError(f"axis must be a non-zero vector (3,), got {self.axis!r}")
            object.__setattr__(self, "axis", tuple((s / np.linalg.norm(s)).tolist()))

    def for_robot(self, robot: Any) -> TiltTorsion:
        """With the robot's axis of symmetry where none is given."""
        if self.axis is not None:
            return self
        return replace(self, axis=tuple(np.asarray(robot.symmetry_axis, dtype=float)))

    def to_dict(self) -> dict[str, Any]:
        """The name, type and limits (rad), and the axis if given."""
        return {"name": self.name, "type": "TiltTorsion", "unit": "rad", "tilt": self.tilt,
                "torsion": None if self.torsion is None else list(self.torsion),
                "axis": None if self.axis is None else list(self.axis)}

    def _axis(self) -> Array:
        if self.axis is None:
            raise InvalidInputError(f"{self.name!r}: no axis of symmetry: give axis=, or let "
                                    "the planner or the tracker take the robot's")
        return np.asarray(self.axis)

    def margins(self, joints: Array, rotations: Array) -> Array:
        """``tilt - theta`` (and ``sigma - min``, ``max - sigma``), (N, 1) or (N, 3) rad."""
        tt = tilt_torsion(rotations, self._axis())
        cols = [self.tilt - tt[..., 1]]
        if self.torsion is not None:
            cols += [tt[..., 2] - self.torsion[0], self.torsion[1] - tt[..., 2]]
        return np.stack(cols, axis=-1)

    def labels(self, count: int) -> list[str]:
        """The tilt bound, then the torsion's two bounds."""
        out = [f"{self.name}: tilt <= {math.degrees(self.tilt):.4g} deg"]
        if self.torsion is not None:
            lo, hi = (math.degrees(x) for x in self.torsion)
            out += [f"{self.name}: torsion >= {lo:.4g} deg",
                    f"{self.name}: torsion <= {hi:.4g} deg"]
        return out[:count]

    def bound(self, joints: Array, rotations: Array, margins: Array, rotation_steps: Array,
              joint_steps: Array) -> Array:
        """The tilt 1-Lipschitz; the torsion ``1 / cos(theta_max / 2)``-Lipschitz with
        ``theta_max`` the largest tilt along the motion (-inf bound if it can reach pi)."""
        mean = 0.5 * (margins[:-1] + margins[1:])
        out = mean - 0.5 * rotation_steps[:, None]
        if margins.shape[1] > 1:
            tilt = self.tilt - margins[:, 0]
            reach = np.maximum(tilt[:-1], tilt[1:]) + rotation_steps
            with np.errstate(divide="ignore"):
                lip = np.where(reach < math.pi, 1.0 / np.cos(0.5 * np.minimum(reach, math.pi)),
                               np.inf)
            out[:, 1:] = mean[:, 1:] - 0.5 * (lip * rotation_steps)[:, None]
        return out

    def __repr__(self) -> str:
        return (f"TiltTorsion(tilt={self.tilt:.6g}, torsion={self.torsion!r}, "
                f"axis={self.axis!r}, name={self.name!r})")
