"""The legs' bodies: link tubes on their spheres, and the exact distance between them.

Every link of an SPM turns about the centre O.  The proximal link of leg i is
modelled as a tube of radius ``link_radius`` around the great-circle arc from
``u_i`` to ``w_i`` on the sphere of radius ``proximal_sphere[i]``; the distal
link, around the arc from ``w_i`` to ``v_i`` on the sphere of radius
``distal_sphere[i]`` (the radii are lengths, in a unit of the user's choice).

The *interference distance* of a configuration is the least distance between
the centre lines of two links of different legs, minus ``2 link_radius``: the
tubes touch when it is 0 and overlap when it is negative.

Exact distance between two link centre lines
---------------------------------------------
Points ``r1 a`` and ``r2 b`` (a, b unit, on the two arcs' directions) are
``|r1 a - r2 b| = sqrt((r1 - r2)^2 + 4 r1 r2 sin^2(g / 2))`` apart, g the
angle between a and b: increasing in g.  So the distance of the two centre
lines is that formula at the least angle g between the two arcs on the unit
sphere, which is 0 where the arcs cross and otherwise is reached at an end of
one of them (the only interior local minima of the distance between two great
circles are their crossings), i.e. the least of the four end-to-arc angles.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_vectors, check_flag, check_number, check_on_invalid, fail_or_nan
from ..errors import InvalidInputError, UnreachablePoseError

__all__ = ["LINK_PAIRS", "LegBody", "arc_angle", "point_arc_angle"]

Array = NDArray[np.float64]

#: The 12 pairs of links of different legs: ((leg, link), (leg, link)), link 0 the
#: proximal (u -> w), 1 the distal (w -> v); legs 0..2.
LINK_PAIRS: tuple[tuple[tuple[int, int], tuple[int, int]], ...] = tuple(
    ((i, a), (j, b)) for i, j in combinations(range(3), 2) for a in (0, 1) for b in (0, 1))
_LINK_NAMES = ("proximal", "distal")


def _dot(a: Array, b: Array) -> Array:
    return np.einsum("...i,...i->...", a, b)


def _angle(a: Array, b: Array) -> Array:
    """Angle (...,) between vectors (..., 3), accurate near 0 and pi."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), _dot(a, b))


def point_arc_angle(x: ArrayLike, e0: ArrayLike, e1: ArrayLike) -> Array:
    """Least angle (...,) between unit vectors x and the minor great-circle arc e0 -> e1.

    Parameters
    ----------
    x, e0, e1 : array_like, shape (..., 3)
        Unit vectors; the arc is shorter than pi.

    Returns
    -------
    ndarray, shape (...)
        Radians: the angle to the great circle where the foot of x lies on the
        arc, else to the nearer end.
    """
    x, e0, e1 = (np.asarray(v, dtype=np.float64) for v in (x, e0, e1))
    n = np.cross(e0, e1)
    nn = np.linalg.norm(n, axis=-1, keepdims=True)
    nh = n / np.where(nn > 0, nn, 1.0)
    h = _dot(x, nh)
    foot = x - h[..., None] * nh
    on = (_dot(np.cross(e0, foot), n) >= 0) & (_dot(np.cross(foot, e1), n) >= 0) & (nn[..., 0] > 0)
    to_circle = np.arctan2(np.abs(h), np.linalg.norm(foot, axis=-1))
    return np.where(on, to_circle, np.minimum(_angle(x, e0), _angle(x, e1)))


def arc_angle(a0: ArrayLike, a1: ArrayLike, b0: ArrayLike, b1: ArrayLike) -> Array:
    """Least angle (...,) between the minor great-circle arcs a0 -> a1 and b0 -> b1.

    Parameters
    ----------
    a0, a1, b0, b1 : array_like, shape (..., 3)
        Unit vectors; each arc is shorter than pi.

    Returns
    -------
    ndarray, shape (...)
        Radians; 0 where the arcs cross.
    """
    a0, a1, b0, b1 = (np.asarray(v, dtype=np.float64) for v in (a0, a1, b0, b1))
    na, nb = np.cross(a0, a1), np.cross(b0, b1)
    p = np.cross(na, nb)
    pn = np.linalg.norm(p, axis=-1, keepdims=True)
    p = p / np.where(pn > 0, pn, 1.0)
    cross = np.zeros(p.shape[:-1], dtype=bool)
    for s in (p, -p):
        on_a = (_dot(np.cross(a0, s), na) >= 0) & (_dot(np.cross(s, a1), na) >= 0)
        on_b = (_dot(np.cross(b0, s), nb) >= 0) & (_dot(np.cross(s, b1), nb) >= 0)
        cross |= on_a & on_b
    cross &= pn[..., 0] > 1e-15
    ends = np.minimum(np.minimum(point_arc_angle(a0, b0, b1), point_arc_angle(a1, b0, b1)),
                      np.minimum(point_arc_angle(b0, a0, a1), point_arc_angle(b1, a0, a1)))
    return np.where(cross, 0.0, ends)


def _radii(x: Any, name: str) -> Array:
    if isinstance(x, bool | np.bool_):
        raise InvalidInputError(f"{name} must be a length or one per leg, got {x!r}")
    vals = as_vectors([x, x, x] if np.ndim(x) == 0 else x, name, angle=False)
    if vals.shape != (3,) or not (vals > 0).all():
        raise InvalidInputError(f"{name} must be a length > 0, or 3 of them (one per leg), "
                                f"got {x!r}")
    return vals


@dataclass(frozen=True, eq=False)
class LegBody:
    """The link tubes of the legs (see the module docstring).

    Parameters
    ----------
    proximal_sphere, distal_sphere : float or array_like, shape (3,)
        Radii (length) of the spheres carrying the proximal and distal links'
        centre lines, one per leg or one for all.
    link_radius : float
        Radius (same length unit) of every link tube, >= 0.
    unit : str
        The length unit's name (for reports), e.g. ``"mm"``.
    """

    proximal_sphere: Any
    distal_sphere: Any
    link_radius: float = 0.0
    unit: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "proximal_sphere", _radii(self.proximal_sphere,
                                                           "proximal_sphere"))
        object.__setattr__(self, "distal_sphere", _radii(self.distal_sphere, "distal_sphere"))
        object.__setattr__(self, "link_radius",
                           check_number(self.link_radius, "link_radius", nonneg=True))
        if not isinstance(self.unit, str):
            raise InvalidInputError(f"unit must be a string, got {self.unit!r}")

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, LegBody)
                and np.array_equal(self.proximal_sphere, other.proximal_sphere)
                and np.array_equal(self.distal_sphere, other.distal_sphere)
                and self.link_radius == other.link_radius)

    __hash__ = None  # type: ignore[assignment]

    @property
    def scale(self) -> float:
        """The largest sphere radius: the body's size (length)."""
        return float(max(self.proximal_sphere.max(), self.distal_sphere.max()))

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (lengths in the body's unit)."""
        return {"proximal_sphere": self.proximal_sphere.tolist(),
                "distal_sphere": self.distal_sphere.tolist(),
                "link_radius": self.link_radius, "unit": self.unit}

    def pair_label(self, pair: int) -> str:
        """``"leg 1 proximal / leg 2 distal"`` for index ``pair`` of :data:`LINK_PAIRS`."""
        (i, a), (j, b) = LINK_PAIRS[pair]
        return f"leg {i + 1} {_LINK_NAMES[a]} / leg {j + 1} {_LINK_NAMES[b]}"

    def _radius(self, leg: int, link: int) -> float:
        return float((self.proximal_sphere if link == 0 else self.distal_sphere)[leg])

    def pair_distances(self, u: ArrayLike, v: ArrayLike, w: ArrayLike) -> Array:
        """Centre-line distances (..., 12) of the :data:`LINK_PAIRS` from the leg axes.

        Parameters
        ----------
        u, v, w : array_like, shape (..., 3, 3)
            Base, platform and intermediate axes (row i = leg i+1), unit, as
            :meth:`~spmkit.robots.SphericalManipulator.leg_vectors` gives them.

        Returns
        -------
        ndarray, shape (..., 12)
            Lengths, in the body's unit (NaN where w is NaN).
        """
        u, v, w = (np.asarray(x, dtype=np.float64) for x in (u, v, w))
        u = np.broadcast_to(u, v.shape)
        ends = ((u, w), (w, v))  # link 0: u -> w, link 1: w -> v
        out = np.empty(v.shape[:-2] + (len(LINK_PAIRS),))
        for k, ((i, a), (j, b)) in enumerate(LINK_PAIRS):
            g = arc_angle(ends[a][0][..., i, :], ends[a][1][..., i, :],
                          ends[b][0][..., j, :], ends[b][1][..., j, :])
            r1, r2 = self._radius(i, a), self._radius(j, b)
            out[..., k] = np.sqrt((r1 - r2) ** 2 + 4.0 * r1 * r2 * np.sin(0.5 * g) ** 2)
        return out

    def link_motion(self, w_a: ArrayLike, v_a: ArrayLike, w_b: ArrayLike, v_b: ArrayLike,
                    joint_travel: ArrayLike, arc_factor: float) -> Array:
        """Bounds (..., 12) of how far the two links of each pair move between two samples.

        A point of a link at radius r moves at most ``r x`` the link's rotation
        angle.  A proximal link turns about its base axis by at most the joint's
        travel ``joint_travel`` (..., 3) (rigorous, from the trajectory's speed
        bound); a distal link turns by at most ``arc_factor`` times the rotation
        between its two frames ``(w, v)`` at the samples (the verification's
        assumption for every body that is not a joint).

        Returns
        -------
        ndarray, shape (..., 12)
            Length bounds: the sum of the two links' largest displacements.
        """
        wa, va, wb, vb = (np.asarray(x, dtype=np.float64) for x in (w_a, v_a, w_b, v_b))
        # the rotation of each distal link: the geodesic angle between its frames
        tr = np.einsum("...kij,...kij->...k", _frames(wa, va), _frames(wb, vb))
        distal = np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0)) * arc_factor
        prox = np.abs(np.asarray(joint_travel, dtype=np.float64))
        out = np.empty(distal.shape[:-1] + (len(LINK_PAIRS),))
        for k, ((i, a), (j, b)) in enumerate(LINK_PAIRS):
            m1 = self._radius(i, a) * (prox[..., i] if a == 0 else distal[..., i])
            m2 = self._radius(j, b) * (prox[..., j] if b == 0 else distal[..., j])
            out[..., k] = m1 + m2
        return out

    def interference_distance(self, robot: Any, euler: ArrayLike, working_mode: ArrayLike = 0,
                              *, degrees: bool = False, return_pair: bool = False,
                              on_invalid: str = "raise") -> Array | tuple[Array, NDArray[np.int64]]:
        """The interference distance of poses: least link centre-line distance - 2 link_radius.

        Parameters
        ----------
        robot : SphericalManipulator
            The kinematics (its leg axes).
        euler : array_like, shape (..., 3)
            ZYX Euler poses (rad, or deg with ``degrees``).
        working_mode : int or array_like of int
            The IK branch (which gives the intermediate axes).
        degrees : bool
            ``euler`` in degrees.
        return_pair : bool
            Also return the index (...,) into :data:`LINK_PAIRS` of the closest pair.
        on_invalid : {"raise", "nan"}
            Unreachable poses: :class:`~spmkit.errors.UnreachablePoseError`, or NaN.

        Returns
        -------
        ndarray, shape (...)
            Length (the body's unit); negative where two tubes overlap.
        """
        from .base import SphericalManipulator

        if not isinstance(robot, SphericalManipulator):
            raise InvalidInputError(f"robot must be a robot model, got {type(robot).__name__}")
        check_flag(return_pair, "return_pair")
        check_on_invalid(on_invalid)
        u, v, w = robot.leg_vectors(euler, working_mode, degrees=degrees, on_invalid="nan")
        d = self.pair_distances(u, v, w) - 2.0 * self.link_radius
        bad = ~np.isfinite(d).all(axis=-1)
        best = np.min(np.where(np.isfinite(d), d, np.inf), axis=-1)
        best = fail_or_nan(np.where(bad, np.nan, best), bad, on_invalid, UnreachablePoseError,
                           "the pose is unreachable in this working mode")
        if return_pair:
            return best, np.argmin(np.where(np.isfinite(d), d, np.inf), axis=-1)
        return best


def _frames(w: Array, v: Array) -> Array:
    """Orthonormal frames (..., 3, 3, 3) of the distal links from their axes (..., 3, 3)."""
    e1 = w
    n = np.cross(w, v)
    nn = np.linalg.norm(n, axis=-1, keepdims=True)
    e2 = n / np.where(nn > 0, nn, 1.0)
    e3 = np.cross(e1, e2)
    return np.stack([e1, e2, e3], axis=-1)
