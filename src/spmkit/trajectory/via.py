"""Motions through via points: a minimum-snap chain of septic (degree-7) polynomials.

Knots ``t_0 < t_1 < ... < t_{K+1}`` (the start, the K via times, the end) with
joint positions ``q_0, ..., q_{K+1}``.  On every segment ``[t_i, t_{i+1}]`` the
motion is the degree-7 polynomial in ``s = (t - t_i) / h_i`` that matches
position, velocity, acceleration and jerk at both knots (a septic Hermite
segment), so the whole motion is C3 by construction (its 4th derivative, the
snap, jumps at the knots).  At the start and the end the velocity,
acceleration and jerk are zero (the robot rests, as with the 4-5-6-7 profile);
at the via knots they are the unknowns, chosen to minimise the total squared
snap ``sum_i int |q''''(t)|^2 dt`` (a linear least-squares problem, one
system shared by the three joints).  Without via points this is the 4-5-6-7
profile of Eq. (9) itself (the septic with zero end derivatives).

With time fractions fixed, the motion over a duration T is that over 1 s
with the time scaled, so the k-th derivative scales as ``1 / T^k``: the
shortest T for velocity, acceleration and jerk limits follows from the peaks
at T = 1 (:func:`via_minimum_duration`).  The peaks are exact: the extrema of
each segment's polynomial, from the real roots of its next derivative.
"""

from __future__ import annotations

from functools import cache
from math import factorial

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import TrajectoryError

__all__ = ["PointsProfile", "ViaProfile", "default_via_times", "distance_via_times", "snap_cost",
           "via_minimum_duration"]

Array = NDArray[np.float64]


@cache
def _hermite_right() -> Array:
    """(4, 4) inverse mapping the right end's scaled derivatives to c4..c7.

    With ``p(s) = sum_k c_k s^k`` and c0..c3 fixed by the left end, the right end
    conditions ``p^(m)(1) = r_m`` (m = 0..3) are linear in c4..c7.
    """
    m = np.array([[factorial(k) / factorial(k - d) for k in range(4, 8)] for d in range(4)])
    return np.linalg.inv(m)


@cache
def _right_of_left() -> Array:
    """(4, 4): ``p^(m)(1)`` (m = 0..3) of the cubic part ``sum_{k<4} c_k s^k`` per c_k."""
    return np.array([[factorial(k) / factorial(k - d) if k >= d else 0.0 for k in range(4)]
                     for d in range(4)])


@cache
def _snap_gram() -> Array:
    """(4, 4): ``int_0^1 s4_a s4_b ds`` for the snaps of s^4..s^7 (as functions of s)."""
    f = np.array([factorial(k) / factorial(k - 4) for k in range(4, 8)])
    e = np.arange(4)
    return f[:, None] * f[None, :] / (e[:, None] + e[None, :] + 1.0)


def _segment_coefficients(left: Array, right: Array, h: Array) -> Array:
    """Monomial coefficients (n, 8, ...) in s of septic segments of length h (n,).

    ``left``, ``right`` (n, 4, ...): position, velocity, acceleration, jerk at the
    two ends (time derivatives).
    """
    scale = h[:, None] ** np.arange(4)  # d^m/ds^m = h^m d^m/dt^m
    extra = (1,) * (left.ndim - 2)
    sl = left * scale.reshape(scale.shape + extra)
    sr = right * scale.reshape(scale.shape + extra)
    low = sl / np.array([factorial(k) for k in range(4)]).reshape((4,) + extra)
    rhs = sr - np.einsum("mk,nk...->nm...", _right_of_left(), low)
    high = np.einsum("km,nm...->nk...", _hermite_right(), rhs)
    return np.concatenate([low, high], axis=1)


def _snap_quadratic(h: Array) -> Array:
    """Per segment (n, 8, 8): the snap cost ``int |q''''|^2 dt`` as a quadratic form of
    its boundary vector ``(q0, v0, a0, j0, q1, v1, a1, j1)``."""
    n = len(h)
    high = np.empty((n, 4, 8))  # c4..c7 (the only ones with a snap) per boundary value
    eye = np.eye(8)
    for i in range(8):  # the coefficients are linear in the boundary vector: one column each
        col = _segment_coefficients(np.broadcast_to(eye[i, :4, None], (n, 4, 1)),
                                    np.broadcast_to(eye[i, 4:, None], (n, 4, 1)), h)
        high[:, :, i] = col[:, 4:, 0]
    # int_0^1 |d^4 p/ds^4|^2 ds / h^7 = int |d^4 p/dt^4|^2 dt
    return np.einsum("nki,kl,nlj->nij", high, _snap_gram(), high) / h[:, None, None] ** 7


def distance_via_times(points: Array, t0: float, duration: float) -> Array:
    """Via times (K,) spread in proportion to the joint-space distances between the points.

    ``points`` (K + 2, 3): start, via points, goal (rad).
    """
    d = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.cumsum(d)
    if not cum[-1] > 0:
        raise TrajectoryError("the via points and the ends are all the same joint angles")
    return t0 + duration * cum[:-1] / cum[-1]


@cache
def _unit_snap() -> Array:
    """(8, 8): the snap cost of a segment of length 1 as a quadratic form of its
    boundary vector ``(q0, v0, a0, j0, q1, v1, a1, j1)``."""
    return _snap_quadratic(np.array([1.0]))[0]


def snap_cost(points: Array, h: Array) -> tuple[float, Array]:
    """The least total snap of the chain through ``points`` (K + 2, 3) with segment
    durations ``h`` (K + 1,), and its gradient (K + 1,) with respect to ``h``.

    The total snap is the integral of the squared 4th derivative, minimised over
    the via knots' velocities, accelerations and jerks.  A segment of length h
    has the quadratic form ``S Q1 S / h^7`` with ``S = diag(1, h, h^2, h^3, 1, h,
    h^2, h^3)`` (time scaling of the unit segment's ``Q1``); the gradient follows
    from the envelope theorem (the optimal knot derivatives are stationary):
    ``dJ/dh_i = x_i^T (dQ_i/dh_i) x_i``.
    """
    q = np.asarray(points, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    k = len(q) - 2
    powers = np.array([0, 1, 2, 3, 0, 1, 2, 3])
    q1 = _unit_snap()
    sc = h[:, None] ** powers  # (K+1, 8)
    qs = sc[:, :, None] * q1 * sc[:, None, :] / h[:, None, None] ** 7
    n_vals = 4 * (k + 2)
    big = np.zeros((n_vals, n_vals))
    for i in range(k + 1):
        big[4 * i:4 * i + 8, 4 * i:4 * i + 8] += qs[i]
    x = np.zeros((n_vals, 3))
    x[0::4] = q
    if k:
        free = np.array([4 * i + d for i in range(1, k + 1) for d in (1, 2, 3)], dtype=int)
        known = np.setdiff1d(np.arange(n_vals), free)
        x[free] = np.linalg.solve(big[np.ix_(free, free)], -big[np.ix_(free, known)] @ x[known])
    seg = np.stack([x[4 * i:4 * i + 8] for i in range(k + 1)])  # (K+1, 8, 3)
    cost = float(np.einsum("nai,nab,nbi->", seg, qs, seg))
    # each entry of Q(h) scales as h^(p_a + p_b - 7)
    expo = powers[:, None] + powers[None, :] - 7
    dq = qs * expo[None] / h[:, None, None]
    grad = np.einsum("nai,nab,nbi->n", seg, dq, seg)
    return cost, grad


def default_via_times(points: Array, t0: float, duration: float) -> Array:
    """Via times (K,): the time allocation of least snap for the whole motion.

    With the duration fixed, the fractions of it spent on each segment are chosen
    to minimise the total squared snap (L-BFGS over the segments' log-weights,
    with the exact gradient of :func:`snap_cost`), starting from times in
    proportion to the joint-space distances (:func:`distance_via_times`).  A
    minimum-snap chain with distance-based times overshoots its via points badly
    where segments differ in length (joints swinging far beyond every point, even
    through a singularity); the least-snap allocation keeps the chain close to
    the polygon of its points.

    Parameters
    ----------
    points : ndarray, shape (K + 2, 3)
        Start, via points, goal (rad).
    t0, duration : float
        The motion (s).

    Returns
    -------
    ndarray, shape (K,)
        Strictly increasing times inside ``(t0, t0 + duration)``.
    """
    from scipy.optimize import minimize

    times = distance_via_times(points, t0, duration)
    if len(times) == 0:
        return times
    d = np.diff(np.r_[t0, times, t0 + duration])
    z0 = np.log(d / duration)

    def fun(z: Array) -> tuple[float, Array]:
        w = np.exp(z - z.max())
        w /= w.sum()
        cost, grad = snap_cost(points, w)  # over a duration of 1: the fractions are the same
        gw = grad * w
        return float(np.log(cost)), (gw - w * gw.sum()) / cost

    res = minimize(fun, z0, jac=True, method="L-BFGS-B",
                   options={"maxiter": 300, "gtol": 1e-9})
    z = res.x if np.all(np.isfinite(res.x)) else z0
    w = np.exp(z - z.max())
    w /= w.sum()
    w = np.maximum(w, 1e-6)  # no vanishing segment
    w /= w.sum()
    return t0 + duration * np.cumsum(w)[:-1]


class PointsProfile:
    """A base motion through ``points`` (K + 2, 3): start, via points, goal (rad); the
    subclasses define its derivatives and :meth:`peaks`."""

    points: Array

    @property
    def start(self) -> Array:
        """Joint angles (3,) rad at the start."""
        return self.points[0]

    @property
    def goal(self) -> Array:
        """Joint angles (3,) rad at the goal."""
        return self.points[-1]

    def peaks(self) -> Array:
        """Exact peaks (3, 3) of ``|velocity|``, ``|acceleration|``, ``|jerk|`` (rows) per
        joint."""
        raise NotImplementedError

    def speed_bound(self) -> float:
        """An upper bound (rad/s) of ``|q'(t)|_2``: the norm of the per-joint velocity peaks."""
        return float(np.linalg.norm(self.peaks()[0]))


class ViaProfile(PointsProfile):
    """The base motion through via points (see the module docstring).

    Parameters
    ----------
    points : array_like, shape (K + 2, 3)
        Joint angles (rad): start, the K via points, goal.
    times : array_like, shape (K + 2,)
        Strictly increasing knot times (s): t0, the via times, t0 + T.
    """

    def __init__(self, points: ArrayLike, times: ArrayLike) -> None:
        q = np.asarray(points, dtype=np.float64)
        t = np.asarray(times, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != 3 or len(q) < 2 or t.shape != (len(q),):
            raise TrajectoryError(f"via profile: points (K+2, 3) and times (K+2,), got "
                                  f"{q.shape} and {t.shape}")
        if not (np.isfinite(q).all() and np.isfinite(t).all()):
            raise TrajectoryError("via profile: points and times must be finite")
        if not np.all(np.diff(t) > 0):
            raise TrajectoryError(f"via times must increase strictly, got {t.tolist()}")
        self.points, self.times = q, t
        h = np.diff(t)
        k = len(q) - 2
        # unknowns: v, a, j at the K via knots; knowns: the positions, zeros at the ends
        n_vals = 4 * (k + 2)
        big = np.zeros((n_vals, n_vals))
        seg = _snap_quadratic(h)
        for i in range(k + 1):
            idx = np.r_[4 * i:4 * i + 8]
            big[np.ix_(idx, idx)] += seg[i]
        free = np.array([4 * i + d for i in range(1, k + 1) for d in (1, 2, 3)], dtype=int)
        fixed_vals = np.zeros((n_vals, 3))
        fixed_vals[0::4] = q  # positions
        x = fixed_vals.copy()
        if len(free):
            known = np.setdiff1d(np.arange(n_vals), free)
            rhs = -big[np.ix_(free, known)] @ fixed_vals[known]
            x[free] = np.linalg.solve(big[np.ix_(free, free)], rhs)
        self.knot_derivatives = x.reshape(k + 2, 4, 3)  # (knot, order 0..3, joint)
        d = self.knot_derivatives
        self.coefficients = _segment_coefficients(d[:-1], d[1:], h)  # (K+1, 8, 3)
        self._peaks: Array | None = None

    def derivatives(self, t: Array, max_derivative: int) -> Array:
        """Position and derivatives 0..max_derivative (D+1, ..., 3) at times t; rests outside."""
        tt = np.asarray(t, dtype=np.float64)
        flat = tt.ravel()
        h = np.diff(self.times)
        seg = np.clip(np.searchsorted(self.times, flat, side="right") - 1, 0, len(h) - 1)
        s = np.clip((flat - self.times[seg]) / h[seg], 0.0, 1.0)
        c = self.coefficients[seg]  # (N, 8, 3)
        out = np.empty((max_derivative + 1, flat.size, 3))
        for d in range(max_derivative + 1):
            # d-th derivative in s by Horner, then / h^d
            coef = c[:, d:, :] * np.array([factorial(k) / factorial(k - d)
                                           for k in range(d, 8)])[None, :, None]
            acc = coef[:, -1, :].copy()
            for k in range(coef.shape[1] - 2, -1, -1):
                acc = acc * s[:, None] + coef[:, k, :]
            out[d] = acc / h[seg][:, None] ** d
        before, after = flat < self.times[0], flat > self.times[-1]
        out[1:, before | after] = 0.0
        out[0, before], out[0, after] = self.points[0], self.points[-1]
        return out.reshape((max_derivative + 1,) + tt.shape + (3,))

    def peaks(self) -> Array:
        """Exact peaks (3, 3): ``max_t |q^(k)_j(t)|`` for k = 1, 2, 3 (rows) and joints j.

        From each segment's extrema: its ends and the real roots in [0, 1] of the
        next derivative's polynomial (computed once: the profile does not change).
        """
        if self._peaks is None:
            self._peaks = self._exact_peaks()
        return self._peaks.copy()

    def _exact_peaks(self) -> Array:
        h = np.diff(self.times)
        out = np.zeros((3, 3))
        for i, c in enumerate(self.coefficients):
            for j in range(3):
                p = np.polynomial.Polynomial(c[:, j])
                for k in (1, 2, 3):
                    pk = p.deriv(k)
                    roots = pk.deriv().roots()
                    s = np.r_[0.0, 1.0, roots.real[(np.abs(roots.imag) < 1e-12)
                                                   & (roots.real >= 0) & (roots.real <= 1)]]
                    out[k - 1, j] = max(out[k - 1, j], float(np.abs(pk(s)).max()) / h[i] ** k)
        return out

    def derivative_bounds(self, highest: int) -> Array:
        """Exact maxima (highest,) over the joints and the motion of ``|q^(k)|``, k = 1..highest
        (the extrema of every segment's polynomial), for k <= 7."""
        h = np.diff(self.times)
        out = np.zeros(highest)
        for i, c in enumerate(self.coefficients):
            for j in range(3):
                p = np.polynomial.Polynomial(c[:, j])
                for k in range(1, highest + 1):
                    pk = p.deriv(k)
                    q = pk.deriv()
                    roots = q.roots() if q.degree() > 0 else np.array([])
                    s = np.r_[0.0, 1.0, roots.real[(np.abs(roots.imag) < 1e-12)
                                                   & (roots.real >= 0) & (roots.real <= 1)]]
                    out[k - 1] = max(out[k - 1], float(np.abs(pk(s)).max()) / h[i] ** k)
        return out

    def scaled(self, t0: float, duration: float) -> ViaProfile:
        """The same motion on ``[t0, t0 + duration]`` (time fractions kept)."""
        f = (self.times - self.times[0]) / (self.times[-1] - self.times[0])
        return ViaProfile(self.points, t0 + duration * f)


def via_minimum_duration(points: ArrayLike, fractions: ArrayLike, max_velocity: Array,
                         max_acceleration: Array, max_jerk: Array) -> float:
    """Shortest T for which the motion through ``points`` at time ``fractions`` of T
    (``0 = f_0 < ... < f_{K+1} = 1``) respects per-joint velocity, acceleration and
    jerk limits (3,) each: ``max_j max(v1_j / v_j, sqrt(a1_j / a_j), cbrt(j1_j / j_j))``
    with the peaks at T = 1."""
    pk = ViaProfile(points, fractions).peaks()
    t = np.maximum.reduce([pk[0] / max_velocity, np.sqrt(pk[1] / max_acceleration),
                           np.cbrt(pk[2] / max_jerk)])
    return float(np.max(t))
