"""A ball in Euler space: an obstacle, or a singular point to keep away from."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._checks import Checker
from ..metrics import principal_euler

__all__ = ["BALL_KINDS", "Ball"]

Array = NDArray[np.float64]
#: The kinds of ball.
BALL_KINDS = ("obstacle", "singular point")


@dataclass(frozen=True)
class Ball:
    """A ball in Euler space: an obstacle, or a singular point to keep ``radius`` away from.

    Parameters
    ----------
    center : sequence of 3 floats
        ZYX Euler angles (rad); kept in the principal form (theta in [-pi/2, pi/2],
        phi and psi in (-pi, pi]: :func:`~spmkit.metrics.principal_euler`),
        so ``(phi + pi, pi - theta, psi + pi)``, the same rotation, is the same ball.
    radius : float
        rad, >= 0.
    name : str
        Free text (names may repeat: results are kept by index).
    kind : {"obstacle", "singular point"}
    """

    center: tuple[float, float, float]
    radius: float
    name: str = ""
    kind: Literal["obstacle", "singular point"] = "obstacle"

    def __post_init__(self) -> None:
        ck = Checker("Ball")
        c = principal_euler(ck.vector(self.center, "center"))
        object.__setattr__(self, "center", tuple(float(x) for x in c))
        object.__setattr__(self, "radius", ck.number(self.radius, "radius", nonneg=True))
        ck.text(self.name, "name")
        ck.choice(self.kind, "kind", BALL_KINDS)

    @classmethod
    def many(cls, centers: Array, radii: Array, names: list[str], kind: str
             ) -> tuple[Ball, ...]:
        """Balls from arrays already checked (finite centres (n, 3), radii (n,) >= 0, str
        names): the centres made principal at once, not ball by ball."""
        c = principal_euler(np.asarray(centers, dtype=np.float64).reshape(-1, 3))
        out = []
        for row, r, name in zip(c.tolist(), np.asarray(radii, dtype=np.float64).tolist(),
                                names, strict=True):
            b = object.__new__(cls)
            object.__setattr__(b, "center", tuple(row))
            object.__setattr__(b, "radius", r)
            object.__setattr__(b, "name", name)
            object.__setattr__(b, "kind", kind)
            out.append(b)
        return tuple(out)

    @property
    def label(self) -> str:
        """The ball's name, or its kind when it has none."""
        return self.name or self.kind

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: name, kind, center (3 floats, rad) and radius (rad)."""
        return {"name": self.name, "kind": self.kind, "center": list(self.center),
                "radius": self.radius}
