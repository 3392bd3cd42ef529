"""Which of a scenario's balls can come near given poses: a k-d tree over the centres.

The planner's screen evaluates tens of thousands of poses per window; with
thousands of balls (a point cloud, a mesh turned into spheres) measuring every
pose against every ball costs far more than the search itself.  :class:`BallIndex`
answers, for a set of poses and a reach ``r``, a *superset* of the balls whose
margin ``distance - radius`` is below ``r`` at one of the poses or more (every
ball left out has a margin ``>= r`` at every pose), so the caller measures only
those, exactly.

Distances are the scenario's metric:

* ``"euler"``: the 2-norm of the wrapped difference of ZYX Euler angles is the
  flat-torus distance, which :class:`scipy.spatial.cKDTree` measures directly
  with ``boxsize = 2 pi``;
* ``"geodesic"``: the rotation angle ``a`` between two orientations is
  ``2 arccos |q1 . q2|``, and the quaternion chord ``min(|q1 - q2|, |q1 + q2|)
  = 2 sin(a / 4)`` is monotone in it, so a tree over both signs of the centres'
  unit quaternions (4-D) answers the same question.

The tree is built over the smaller of the two sets: the centres (once, cached)
when there are fewer poses than balls, otherwise the poses (per query, with each
ball's own radius).  Below ``DENSE_BALLS`` balls every ball is returned: the
exact margins are then cheaper than any tree.
"""

from __future__ import annotations

from functools import cached_property
from itertools import chain

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

__all__ = ["DENSE_BALLS", "NEAREST_STRIDE", "BallIndex"]

Array = NDArray[np.float64]
Index = NDArray[np.intp]
_TWO_PI = 2.0 * np.pi
DENSE_BALLS = 48  #: up to this many balls, :meth:`BallIndex.near` returns them all
NEAREST_STRIDE = 8  #: :meth:`BallIndex.nearest`: the far balls' search uses every 8th row
_SLACK = 1e-9  # rad: the tree's radii are widened by this (rounding of the distances)


class BallIndex:
    """A spatial index of ball centres (n, 3) and radii (n,) in a distance metric.

    Parameters
    ----------
    centers : ndarray, shape (n, 3)
        ZYX Euler angles (rad) of the ball centres.
    radii : ndarray, shape (n,)
        Radii (rad), ``>= 0``.
    metric : {"euler", "geodesic"}
    """

    def __init__(self, centers: Array, radii: Array, metric: str) -> None:
        self.centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
        self.radii = np.asarray(radii, dtype=np.float64).reshape(-1)
        self.metric = metric
        self.r_max = float(self.radii.max()) if len(self.radii) else 0.0

    def __len__(self) -> int:
        return len(self.radii)

    def _points(self, euler: Array) -> Array:
        """Tree coordinates of poses (m, 3): torus angles in [0, 2 pi) or unit quaternions."""
        if self.metric == "euler":
            p = np.mod(euler, _TWO_PI)
            return np.where(p >= _TWO_PI, 0.0, p)  # mod can round up to the period
        return Rotation.from_euler("ZYX", euler).as_quat()

    def _chord(self, angle: Array | float) -> Array:
        """The tree distance of a metric distance (rad)."""
        a = np.asarray(angle, dtype=np.float64) + _SLACK
        if self.metric == "euler":
            return a
        return 2.0 * np.sin(np.minimum(a, np.pi) / 4.0) + _SLACK

    @cached_property
    def _center_tree(self) -> cKDTree:
        pts = self._points(self.centers)
        if self.metric == "euler":
            return cKDTree(pts, boxsize=_TWO_PI)
        return cKDTree(np.concatenate([pts, -pts]))

    def near(self, poses: Array, reach: float, stride: int = 1) -> Index:
        """Indices (sorted) of the balls whose margin may be ``< reach`` at one of ``poses``.

        Parameters
        ----------
        poses : ndarray, shape (..., 3)
            ZYX Euler angles (rad); rows with a non-finite entry are ignored.
        reach : float
            Margin (rad) below which a ball is wanted: ``distance - radius < reach``.
        stride : int
            With ``stride > 1``, ``poses`` (..., N, 3) are paths (axis -2): only
            every ``stride``-th sample (and the last) is queried, with ``reach``
            widened by the largest distance of a sample from its nearest queried
            one (the triangle inequality keeps the answer a superset).

        Returns
        -------
        ndarray of int, shape (k,)
            A superset of those balls: every ball left out has ``distance - radius
            >= reach`` at every (finite) pose.
        """
        n = len(self)
        p = np.asarray(poses, dtype=np.float64)
        if stride > 1 and n > DENSE_BALLS and p.ndim >= 2 and p.shape[-2] > 2 * stride:
            from ..metrics import pose_distance

            m = p.shape[-2]
            keep = np.unique(np.r_[np.arange(0, m, stride), m - 1])
            step = pose_distance(p[..., :-1, :], p[..., 1:, :], self.metric)
            arc = np.concatenate([np.zeros(step.shape[:-1] + (1,)),
                                  np.cumsum(np.where(np.isfinite(step), step, np.inf),
                                            axis=-1)], axis=-1)
            right = np.searchsorted(keep, np.arange(m))
            with np.errstate(invalid="ignore"):  # inf - inf after a NaN sample
                gap = np.minimum(arc[..., keep[right]] - arc,
                                 arc - arc[..., keep[np.maximum(right - 1, 0)]])
            widen = float(np.max(gap))
            if np.isfinite(widen):  # a NaN sample breaks the path: query every sample
                p, reach = p[..., keep, :], reach + widen
        p = p.reshape(-1, 3)
        p = p[np.isfinite(p).all(axis=1)]
        if n <= DENSE_BALLS or not len(p):
            return np.arange(n) if len(p) else np.empty(0, dtype=np.intp)
        if self.metric == "euler" and reach + self.r_max >= np.pi * np.sqrt(3.0):
            return np.arange(n)  # farther than any two points of the torus
        pts = self._points(p)
        if len(p) < n:  # few poses: the cached tree of the centres
            hits = self._center_tree.query_ball_point(pts, self._chord(reach + self.r_max),
                                                      return_sorted=False)
            idx = np.fromiter(chain.from_iterable(hits), dtype=np.intp)
            return np.unique(idx % n)
        # many poses: a tree of the poses, each ball with its own radius
        tree = cKDTree(pts, boxsize=_TWO_PI) if self.metric == "euler" else cKDTree(pts)
        r = self._chord(reach + self.radii)
        q = self._points(self.centers)
        count = tree.query_ball_point(q, r, return_length=True)
        if self.metric == "geodesic":
            count = count + tree.query_ball_point(-q, r, return_length=True)
        return np.flatnonzero(count > 0)

    def nearest(self, poses: Array, exact_within: float = np.inf
                ) -> tuple[Index, Array, Array]:
        """For every ball, a pose near its centre, that distance, and a lower bound.

        Parameters
        ----------
        poses : ndarray, shape (m, 3)
            Finite ZYX Euler angles (rad) along a path (consecutive rows close), m >= 1.
        exact_within : float
            Balls whose lower bound is below this (rad) get the exact nearest pose.

        Returns
        -------
        index : ndarray of int, shape (n,)
            A row of ``poses``: the nearest to the ball's centre for every ball
            within ``exact_within``; for the others, the nearest among the rows
            around the nearest of every ``NEAREST_STRIDE``-th row.
        distance : ndarray, shape (n,)
            The distance (rad) of that row, computed exactly in the metric: never
            below the smallest distance of any row.
        lower : ndarray, shape (n,)
            A lower bound (rad) of the smallest distance of any row (equal to
            ``distance`` where that is exact): every row lies within the path's
            arc length ``h`` of a strided row, so no row is closer than the
            strided rows' nearest minus ``h`` (the triangle inequality).
        """
        from ..metrics import center_distances, pose_distance

        p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        n, m = len(self), len(p)
        if n <= DENSE_BALLS or m <= 2 * NEAREST_STRIDE:
            d = center_distances(p, self.centers, self.metric)  # (m, n)
            k = np.argmin(d, axis=0) if n else np.empty(0, dtype=np.intp)
            dist = d[k, np.arange(n)]
            return k, dist, dist.copy()
        sub = np.unique(np.r_[np.arange(0, m, NEAREST_STRIDE), m - 1])
        arc = np.r_[0.0, np.cumsum(pose_distance(p[:-1], p[1:], self.metric))]
        right = np.searchsorted(sub, np.arange(m))  # the strided row at or after each row
        h = float(np.max(np.minimum(arc[sub[right]] - arc,
                                    arc - arc[sub[np.maximum(right - 1, 0)]])))
        k = sub[self._tree_nearest(p[sub])]
        lower = pose_distance(p[k], self.centers, self.metric) - h
        window = np.clip(k[:, None] + np.arange(-NEAREST_STRIDE, NEAREST_STRIDE + 1), 0, m - 1)
        dw = pose_distance(p[window], self.centers[:, None, :], self.metric)  # (n, 2S+1)
        best = np.argmin(dw, axis=1)
        k, dist = window[np.arange(n), best], dw[np.arange(n), best]
        lower = np.minimum(lower, dist)
        close = np.flatnonzero(lower < exact_within)
        if len(close):  # exact: the nearest of every row
            ke = self._tree_nearest(p, close)
            de = pose_distance(p[ke], self.centers[close], self.metric)
            k[close], dist[close], lower[close] = ke, de, de
        return k, dist, lower

    def _tree_nearest(self, p: Array, balls: Index | None = None) -> Index:
        """Row of ``p`` (m, 3) nearest to each ball centre (of ``balls``; default all)."""
        pts = self._points(p)
        q = self._points(self.centers if balls is None else self.centers[balls])
        if self.metric == "euler":
            _, k = cKDTree(pts, boxsize=_TWO_PI).query(q, k=1)
        else:
            tree = cKDTree(pts)
            d1, k1 = tree.query(q, k=1)
            d2, k2 = tree.query(-q, k=1)
            k = np.where(d2 < d1, k2, k1)
        return np.asarray(k, dtype=np.intp)
