"""Distances between orientations that the planner's balls are measured in.

Two metrics, both in radians:

* ``"euler"``: the 2-norm of the difference of ZYX Euler angles, each wrapped
  to [-pi, pi] (the paper's: its balls are balls of Euler space);
* ``"geodesic"``: the rotation angle between the two orientations (the
  distance of SO(3), chart-free).

The Euler metric depends on the chart: one rotation has two ZYX triples,
``(phi, theta, psi)`` and ``(phi + pi, pi - theta, psi + pi)``.  Poses from the
kinematics are always in the principal form (theta in [-pi/2, pi/2], phi and
psi in (-pi, pi]); :func:`principal_euler` brings a ball's centre to the same
form, so that a centre written either way is the same ball.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .rotations import geodesic_distance, wrap_angle

__all__ = ["DistanceChoice", "ball_distance", "center_distances", "pose_distance",
           "principal_euler",
           "wrapped_norm"]

Array = NDArray[np.float64]
#: how poses are compared: ZYX Euler angles wrapped, or the geodesic rotation angle
DistanceChoice = Literal["euler", "geodesic"]
_TWO_PI = 2.0 * np.pi
#: rad: a ZYX theta this little beyond +-pi/2 is +-pi/2 rounded (1.5708), not a twin triple
HALF_PI_ROUNDING = 1e-5


def principal_euler(euler: ArrayLike) -> Array:
    """The principal ZYX form (..., 3) of Euler triples: the same rotation, with theta in
    [-pi/2, pi/2] and phi, psi in (-pi, pi].

    A triple whose wrapped theta lies outside [-pi/2, pi/2] is the rotation of
    ``(phi + pi, pi - theta, psi + pi)``; triples already principal are returned
    unchanged (bit for bit).  A theta beyond +-pi/2 by at most ``HALF_PI_ROUNDING``
    (1e-5 rad: pi/2 written as 1.5708) is read as +-pi/2 itself, not flipped.

    Parameters
    ----------
    euler : array_like, shape (..., 3)
        ZYX Euler angles ``[phi, theta, psi]`` (rad), finite.

    Returns
    -------
    ndarray, shape (..., 3)
    """
    e = np.array(euler, dtype=np.float64)
    phi, theta, psi = e[..., 0], e[..., 1], e[..., 2]
    inside = ((theta >= -np.pi / 2) & (theta <= np.pi / 2) & (phi > -np.pi) & (phi <= np.pi)
              & (psi > -np.pi) & (psi <= np.pi))
    if inside.all():
        return e
    t = wrap_angle(theta)
    rounded = (np.abs(t) > np.pi / 2) & (np.abs(t) <= np.pi / 2 + HALF_PI_ROUNDING)
    t = np.where(rounded, np.copysign(np.pi / 2, t), t)
    flip = np.abs(t) > np.pi / 2
    t = np.where(flip, np.where(t > 0, np.pi - t, -np.pi - t), t)
    out = np.stack([wrap_angle(phi + np.where(flip, np.pi, 0.0)), t,
                    wrap_angle(psi + np.where(flip, np.pi, 0.0))], axis=-1)
    return np.where(inside[..., None], e, out)


def wrapped_norm(diff: Array) -> Array:
    """The 2-norm (...,) of Euler-angle differences (..., 3) wrapped to [-pi, pi] (in place)."""
    diff -= _TWO_PI * np.round(diff * (1.0 / _TWO_PI))
    return np.sqrt(np.einsum("...i,...i->...", diff, diff))


def center_distances(poses: ArrayLike, centers: ArrayLike, metric: DistanceChoice) -> Array:
    """Distances (rad, (..., n_centers)) from poses (..., 3) to centers (n_centers, 3).

    Parameters
    ----------
    poses : array_like, shape (..., 3)
        ZYX Euler poses (rad).
    centers : array_like, shape (n_centers, 3)
        Ball centres (rad), in the principal form (:func:`principal_euler`).
    metric : {"euler", "geodesic"}
        ``"euler"``: the 2-norm of the wrapped difference of ZYX Euler angles
        (the paper's); ``"geodesic"``: the rotation angle between the
        orientations.

    Returns
    -------
    ndarray, shape (..., n_centers)
    """
    p = np.asarray(poses, dtype=np.float64)[..., None, :]
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    if metric == "euler":
        return wrapped_norm(p - c)
    return geodesic_distance(p, c)


def pose_distance(a: ArrayLike, b: ArrayLike, metric: DistanceChoice) -> Array:
    """Distances (rad) between poses in the metric of the balls.

    Parameters
    ----------
    a, b : array_like, shape (..., 3)
        ZYX Euler poses (rad), broadcast against each other.
    metric : {"euler", "geodesic"}
        See :func:`center_distances`.

    Returns
    -------
    ndarray, shape (...)
    """
    if metric == "euler":
        return wrapped_norm(np.asarray(b, dtype=np.float64) - np.asarray(a, dtype=np.float64))
    return geodesic_distance(a, b)


def ball_distance(pose: ArrayLike, ball: object, metric: DistanceChoice) -> Array:
    """Distance (rad) from poses to a ball's center, in Euler space or geodesic.

    Parameters
    ----------
    pose : array_like, shape (..., 3)
        ZYX Euler poses (rad).
    ball : Ball
        Any object with a ``center`` (3 floats).
    metric : {"euler", "geodesic"}
        See :func:`center_distances`.

    Returns
    -------
    ndarray, shape (...)
    """
    return center_distances(pose, np.array(ball.center), metric)[..., 0]  # type: ignore[attr-defined]
