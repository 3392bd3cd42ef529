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

from .._numba import COMPILES
from .._validation import as_vectors, check_flag, check_number, check_on_invalid, fail_or_nan
from ..errors import InvalidInputError, UnreachablePoseError
from . import _body_kernels as _kernels
from .inertia import MassModel, RigidBody, check_density
from .legs import check_robot

__all__ = ["LINK_PAIRS", "LegBody", "arc_angle", "point_arc_angle"]

Array = NDArray[np.float64]

#: The 12 pairs of links of different legs: ((leg, link), (leg, link)), link 0 the
#: proximal (u -> w), 1 the distal (w -> v); legs 0..2.
LINK_PAIRS: tuple[tuple[tuple[int, int], tuple[int, int]], ...] = tuple(
    ((i, a), (j, b)) for i, j in combinations(range(3), 2) for a in (0, 1) for b in (0, 1))
_LINK_NAMES = ("proximal", "distal")
_PAIR_A = np.array([a for a, _ in LINK_PAIRS])  # (12, 2): (leg, link) of each pair's first
_PAIR_B = np.array([b for _, b in LINK_PAIRS])
_LINK_A = _PAIR_A[:, 1] * 3 + _PAIR_A[:, 0]  # the pairs' links as link * 3 + leg
_LINK_B = _PAIR_B[:, 1] * 3 + _PAIR_B[:, 0]
_CHUNK = 4096  # rows of pair_distances at a time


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
    x, e0, e1 = (_split(np.asarray(v, dtype=np.float64)) for v in (x, e0, e1))
    n = _cross3(e0, e1)
    nn2, c, x0, x1 = _dot3(n, n), _dot3(e0, e1), _dot3(x, e0), _dot3(x, e1)
    ends = np.minimum(_dist2(x, e0), _dist2(x, e1))
    on = _on_arc(x0, x1, c) & (nn2 > 0)
    c2 = np.where(on, np.minimum(ends, _circle_chord2(_dot3(x, n), nn2, x0, x1, c)), ends)
    return _chord_angle(c2)


def _chord_angle(c2: Array) -> Array:
    """The angle of a squared chord of the unit sphere."""
    return 2.0 * np.arcsin(np.minimum(0.5 * np.sqrt(c2), 1.0))


Vec = tuple[Array, Array, Array]


def _split(a: Array) -> Vec:
    """Contiguous component arrays (the arithmetic on them is 5x faster than strided)."""
    return tuple(np.ascontiguousarray(a[..., k]) for k in range(3))  # type: ignore[return-value]


def _cross3(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot3(a: Vec, b: Vec) -> Array:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _dist2(a: Vec, b: Vec) -> Array:
    d0, d1, d2 = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return d0 * d0 + d1 * d1 + d2 * d2


def _circle_chord2(h: Array, nn2: Array, x_e0: Array, x_e1: Array, c: Array) -> Array:
    """Squared chord ``2 (1 - cos)`` from a unit vector x to its foot on the great circle
    of e0, e1 (``n = e0 x e1``, ``|n|^2 = nn2``, ``c = e0 . e1``), without cancellation:
    ``sin = |x . n| / |n|`` and ``cos = |x x n| / |n|``, where
    ``x x n = (x . e1) e0 - (x . e0) e1``; then ``2 (1 - cos) = 2 sin^2 / (1 + cos)``."""
    safe = np.where(nn2 > 0, nn2, 1.0)
    cos2 = (x_e0 * x_e0 + x_e1 * x_e1 - 2.0 * c * x_e0 * x_e1) / safe
    return 2.0 * (h * h / safe) / (1.0 + np.sqrt(np.clip(cos2, 0.0, 1.0)))


def _on_arc(x_e0: Array, x_e1: Array, c: Array) -> Array:
    """Whether the foot of x on the circle of the arc e0 -> e1 (``c = e0 . e1``) lies on the
    arc, from ``x . e0`` and ``x . e1``: ``(e0 x x) . n >= 0`` and ``(x x e1) . n >= 0``."""
    return (x_e1 - c * x_e0 >= 0) & (x_e0 - c * x_e1 >= 0)


def _arc_chord2(a0: Vec, a1: Vec, b0: Vec, b1: Vec, na: Vec, nb: Vec) -> Array:
    """Squared chord ``(2 sin(g / 2))^2`` of the least angle g between two minor arcs.

    Everything from dot products (no trigonometry): 0 where the arcs cross, else
    the least of the four end-to-end chords and of the end-to-circle chords whose
    foot lies on the other arc.  ``na = a0 x a1`` and ``nb = b0 x b1``.
    """
    ca, cb = _dot3(a0, a1), _dot3(b0, b1)
    nna2, nnb2 = _dot3(na, na), _dot3(nb, nb)
    d00, d01, d10, d11 = _dot3(a0, b0), _dot3(a0, b1), _dot3(a1, b0), _dot3(a1, b1)
    ha0, ha1, hb0, hb1 = _dot3(a0, nb), _dot3(a1, nb), _dot3(b0, na), _dot3(b1, na)
    best = np.minimum(np.minimum(_dist2(a0, b0), _dist2(a0, b1)),
                      np.minimum(_dist2(a1, b0), _dist2(a1, b1)))
    inf = np.inf
    for h, nn2, xe0, xe1, c in ((ha0, nnb2, d00, d01, cb), (ha1, nnb2, d10, d11, cb),
                                (hb0, nna2, d00, d10, ca), (hb1, nna2, d01, d11, ca)):
        on = _on_arc(xe0, xe1, c) & (nn2 > 0)
        best = np.minimum(best, np.where(on, _circle_chord2(h, nn2, xe0, xe1, c), inf))
    # crossing: a0, a1 on both sides of B's plane, b0, b1 of A's, and the point of A on
    # B's plane (|ha1| a0 + |ha0| a1, a positive combination) on the arc B
    pa, pb = np.abs(ha1), np.abs(ha0)
    p_b0, p_b1 = pa * d00 + pb * d10, pa * d01 + pb * d11
    cross = (ha0 * ha1 < 0) & (hb0 * hb1 < 0) & _on_arc(p_b0, p_b1, cb)
    return np.where(cross, 0.0, best)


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
    a0, a1, b0, b1 = (_split(np.asarray(v, dtype=np.float64)) for v in (a0, a1, b0, b1))
    return _chord_angle(_arc_chord2(a0, a1, b0, b1, _cross3(a0, a1), _cross3(b0, b1)))


def _pairs_chord2(u: Array, v: Array, w: Array) -> Array:
    """Squared unit-sphere chords (N, 12) of the least angles of the link pairs (the
    compiled rows where numba compiles, else :func:`_pairs_chord2_numpy`)."""
    if COMPILES:
        return _kernels.pairs_chord2(np.ascontiguousarray(u), np.ascontiguousarray(v),
                                     np.ascontiguousarray(w), _LINK_A, _LINK_B)
    return _pairs_chord2_numpy(u, v, w)


def _pairs_chord2_numpy(u: Array, v: Array, w: Array) -> Array:
    """:func:`_pairs_chord2`, vectorised numpy (the compiled rows' twin and reference)."""
    starts = _split(np.concatenate([u, w], axis=-2))  # the six links (N, 6): link * 3 + leg
    stops = _split(np.concatenate([w, v], axis=-2))
    normals = _cross3(starts, stops)

    def pick(x: Vec, k: NDArray[np.intp]) -> Vec:
        return (x[0][:, k], x[1][:, k], x[2][:, k])

    return _arc_chord2(pick(starts, _LINK_A), pick(stops, _LINK_A), pick(starts, _LINK_B),
                       pick(stops, _LINK_B), pick(normals, _LINK_A), pick(normals, _LINK_B))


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
        The length unit's name (for reports), e.g. ``"mm"``; ``m``, ``cm`` or ``mm``
        for masses from a density.
    density : float, optional
        kg/m^3 of the link tubes (the inertial model's default masses:
        :meth:`~spmkit.robots.inertia.MassModel.from_tubes`).
    gravity : array_like, shape (3,), optional
        m/s^2 in the base frame (default: none).
    inertias : dict, optional
        Given bodies, replacing the tubes' values: ``proximal``, ``distal`` (a
        :class:`~spmkit.robots.inertia.RigidBody` or 3), ``platform``, ``payload``.
    """

    proximal_sphere: Any
    distal_sphere: Any
    link_radius: float = 0.0
    unit: str = ""
    density: float | None = None
    gravity: Any = None
    inertias: Any = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "proximal_sphere", _radii(self.proximal_sphere,
                                                           "proximal_sphere"))
        object.__setattr__(self, "distal_sphere", _radii(self.distal_sphere, "distal_sphere"))
        object.__setattr__(self, "link_radius",
                           check_number(self.link_radius, "link_radius", nonneg=True))
        if not isinstance(self.unit, str):
            raise InvalidInputError(f"unit must be a string, got {self.unit!r}")
        if self.density is not None:

            object.__setattr__(self, "density", check_density(self.density, self.unit))
        if self.gravity is not None:
            g = as_vectors(self.gravity, "gravity", angle=False)
            if g.shape != (3,):
                raise InvalidInputError(f"gravity must be 3 numbers (m/s^2), got shape "
                                        f"{g.shape}")
            object.__setattr__(self, "gravity", g)
        if self.inertias is not None and not isinstance(self.inertias, dict):
            raise InvalidInputError(f"inertias must be a dict of bodies, got "
                                    f"{type(self.inertias).__name__}")
        object.__setattr__(self, "inertias", dict(self.inertias or {}))
        if self.has_masses:
            self.mass_model_of(None)  # checks the unit and the bodies now

    @property
    def has_masses(self) -> bool:
        """Whether an inertial model is given (a density or a body's inertia)."""
        return self.density is not None or bool(self.inertias)

    def mass_model_of(self, robot: Any) -> Any:
        """The :class:`~spmkit.robots.inertia.MassModel` of ``robot``'s legs in this body,
        or None without masses (``robot`` None: only check the inputs)."""

        if not self.has_masses:
            return None
        for key, val in self.inertias.items():
            ok = isinstance(val, RigidBody) or (key in ("proximal", "distal") and isinstance(
                val, tuple | list) and len(val) == 3 and all(isinstance(b, RigidBody)
                                                             for b in val))
            if key not in ("proximal", "distal", "platform", "payload") or not ok:
                raise InvalidInputError(f"inertias[{key!r}] must be a RigidBody (or 3 for "
                                        "proximal and distal) of proximal, distal, platform, "
                                        "payload")
        if robot is None:
            return None
        return MassModel.from_tubes(robot, self, self.density or 0.0,
                                    gravity=np.zeros(3) if self.gravity is None
                                    else self.gravity, **self.inertias)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, LegBody)
                and np.array_equal(self.proximal_sphere, other.proximal_sphere)
                and np.array_equal(self.distal_sphere, other.distal_sphere)
                and self.link_radius == other.link_radius
                and self.to_dict() == other.to_dict())

    __hash__ = None  # type: ignore[assignment]

    @property
    def scale(self) -> float:
        """The largest sphere radius: the body's size (length)."""
        return float(max(self.proximal_sphere.max(), self.distal_sphere.max()))

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (lengths in the body's unit)."""
        out: dict[str, Any] = {"proximal_sphere": self.proximal_sphere.tolist(),
                               "distal_sphere": self.distal_sphere.tolist(),
                               "link_radius": self.link_radius, "unit": self.unit}
        if self.density is not None:
            out["density"] = self.density
        if self.gravity is not None:
            out["gravity"] = self.gravity.tolist()
        for key, val in self.inertias.items():
            out[key] = ([b.to_dict() for b in val] if isinstance(val, tuple | list)
                        else val.to_dict())
        return out

    def pair_label(self, pair: int) -> str:
        """``"leg 1 proximal / leg 2 distal"`` for index ``pair`` of :data:`LINK_PAIRS`."""
        (i, a), (j, b) = LINK_PAIRS[pair]
        return f"leg {i + 1} {_LINK_NAMES[a]} / leg {j + 1} {_LINK_NAMES[b]}"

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
        shape = np.broadcast_shapes(u.shape, v.shape, w.shape)
        u, v, w = (np.broadcast_to(x, shape).reshape(-1, 3, 3) for x in (u, v, w))
        radii = np.concatenate([self.proximal_sphere, self.distal_sphere])  # (6,)
        r1, r2 = radii[_LINK_A], radii[_LINK_B]
        out = np.empty((len(v), len(LINK_PAIRS)))
        for i in range(0, len(v), _CHUNK):  # blocks that stay in the cache
            c2 = _pairs_chord2(u[i:i + _CHUNK], v[i:i + _CHUNK], w[i:i + _CHUNK])
            out[i:i + _CHUNK] = np.sqrt((r1 - r2) ** 2 + r1 * r2 * c2)
        return out.reshape(shape[:-2] + (len(LINK_PAIRS),))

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
        distal = _distal_rotations(wa, va, wb, vb) * arc_factor
        return self.pair_motion(joint_travel, distal)

    def pair_motion(self, proximal_turn: ArrayLike, distal_turn: ArrayLike) -> Array:
        """Bounds (..., 12) of how far the two links of each pair move, given how far each
        link turns: a point of a link at radius r moves at most ``r x`` its turn.

        Parameters
        ----------
        proximal_turn, distal_turn : array_like, shape (..., 3)
            Bounds of the proximal and distal links' turns (rad), per leg; for a distal
            link any bound of the displacement of its unit centre-line points also serves.

        Returns
        -------
        ndarray, shape (..., 12)
            The sum of the two links' largest displacements (the body's unit).
        """
        prox, distal = np.broadcast_arrays(np.abs(np.asarray(proximal_turn, dtype=np.float64)),
                                           np.asarray(distal_turn, dtype=np.float64))
        radii = np.concatenate([self.proximal_sphere, self.distal_sphere])  # (6,)
        move = np.concatenate([prox, distal], axis=-1) * radii  # (..., 6): link * 3 + leg
        return move[..., _LINK_A] + move[..., _LINK_B]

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
        check_robot(robot)
        check_flag(return_pair, "return_pair")
        check_on_invalid(on_invalid)
        u, v, w = robot.leg_vectors(euler, working_mode, degrees=degrees, on_invalid="nan")
        d = self.pair_distances(u, v, w) - 2.0 * self.link_radius
        bad = ~np.isfinite(d).all(axis=-1)
        d = np.where(np.isfinite(d), d, np.inf)
        best = np.min(d, axis=-1)
        best = fail_or_nan(np.where(bad, np.nan, best), bad, on_invalid, UnreachablePoseError,
                           "the pose is unreachable in this working mode")
        if return_pair:
            return best, np.argmin(d, axis=-1)
        return best


def _distal_rotations(wa: Array, va: Array, wb: Array, vb: Array) -> Array:
    """The rotation angle (..., 3) of each distal link between two samples' axes
    (..., 3, 3): the geodesic angle between its frames (compiled rows where numba
    compiles)."""
    if COMPILES:
        shape = np.broadcast_shapes(wa.shape, va.shape, wb.shape, vb.shape)
        rows = [np.ascontiguousarray(np.broadcast_to(x, shape).reshape(-1, 3, 3))
                for x in (wa, va, wb, vb)]
        return _kernels.distal_rotations(*rows).reshape(shape[:-1])
    return _distal_rotations_numpy(wa, va, wb, vb)


def _distal_rotations_numpy(wa: Array, va: Array, wb: Array, vb: Array) -> Array:
    """:func:`_distal_rotations`, vectorised numpy (the twin and reference)."""
    tr = np.einsum("...kij,...kij->...k", _frames(wa, va), _frames(wb, vb))
    return np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))


def _frames(w: Array, v: Array) -> Array:
    """Orthonormal frames (..., 3, 3, 3) of the distal links from their axes (..., 3, 3)."""
    e1 = w
    n = np.cross(w, v)
    nn = np.linalg.norm(n, axis=-1, keepdims=True)
    e2 = n / np.where(nn > 0, nn, 1.0)
    e3 = np.cross(e1, e2)
    return np.stack([e1, e2, e3], axis=-1)
