"""Compiled loops of the legs' body (:mod:`spmkit.robots.body`): the least angles between
the links' centre-line arcs, and the distal links' rotations between two samples.

The same arithmetic as the vectorised numpy path of :mod:`.body` (its twin where numba
is absent, and the tests' reference), row by row: per configuration a few hundred
flops, where the numpy path pays a call per operation (the tracker's period calls it
on a handful of rows).  A pair with a non-finite end gives NaN, as there.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .._numba import njit

Array = NDArray[np.float64]


@njit(cache=True)
def _dot(a: Array, b: Array) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def _dist2(a: Array, b: Array) -> float:
    d0, d1, d2 = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return d0 * d0 + d1 * d1 + d2 * d2


@njit(cache=True)
def _cross(a: Array, b: Array, out: Array) -> None:
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def _circle_chord2(h: float, nn2: float, x_e0: float, x_e1: float, c: float) -> float:
    """``body._circle_chord2`` of one point."""
    safe = nn2 if nn2 > 0 else 1.0
    cos2 = (x_e0 * x_e0 + x_e1 * x_e1 - 2.0 * c * x_e0 * x_e1) / safe
    cos2 = min(max(cos2, 0.0), 1.0)
    return 2.0 * (h * h / safe) / (1.0 + math.sqrt(cos2))


@njit(cache=True)
def _on_arc(x_e0: float, x_e1: float, c: float) -> bool:
    return (x_e1 - c * x_e0 >= 0) and (x_e0 - c * x_e1 >= 0)


@njit(cache=True)
def _foot(best: float, h: float, nn2: float, xe0: float, xe1: float, c: float) -> float:
    if nn2 > 0 and _on_arc(xe0, xe1, c):
        return min(best, _circle_chord2(h, nn2, xe0, xe1, c))
    return best


@njit(cache=True)
def arc_chord2(a0: Array, a1: Array, b0: Array, b1: Array, na: Array, nb: Array) -> float:
    """``body._arc_chord2`` of one pair of arcs (``na = a0 x a1``, ``nb = b0 x b1``)."""
    ca, cb = _dot(a0, a1), _dot(b0, b1)
    nna2, nnb2 = _dot(na, na), _dot(nb, nb)
    d00, d01, d10, d11 = _dot(a0, b0), _dot(a0, b1), _dot(a1, b0), _dot(a1, b1)
    ha0, ha1, hb0, hb1 = _dot(a0, nb), _dot(a1, nb), _dot(b0, na), _dot(b1, na)
    best = min(min(_dist2(a0, b0), _dist2(a0, b1)), min(_dist2(a1, b0), _dist2(a1, b1)))
    best = _foot(best, ha0, nnb2, d00, d01, cb)
    best = _foot(best, ha1, nnb2, d10, d11, cb)
    best = _foot(best, hb0, nna2, d00, d10, ca)
    best = _foot(best, hb1, nna2, d01, d11, ca)
    pa, pb = abs(ha1), abs(ha0)
    if ha0 * ha1 < 0 and hb0 * hb1 < 0 and _on_arc(pa * d00 + pb * d10, pa * d01 + pb * d11,
                                                   cb):
        return 0.0
    return best


@njit(cache=True)
def pairs_chord2(u: Array, v: Array, w: Array, link_a: NDArray[np.intp],
                 link_b: NDArray[np.intp]) -> Array:
    """Squared unit-sphere chords (n, P) of the least angles of the link pairs
    ``(link_a[k], link_b[k])`` (links numbered link * 3 + leg: 0..2 proximal u -> w,
    3..5 distal w -> v) of configurations u, v, w (n, 3, 3)."""
    n, m = u.shape[0], len(link_a)
    out = np.empty((n, m))
    starts, stops, normals = np.empty((6, 3)), np.empty((6, 3)), np.empty((6, 3))
    finite = np.empty(6, dtype=np.bool_)
    for r in range(n):
        for i in range(3):
            starts[i], stops[i] = u[r, i], w[r, i]
            starts[3 + i], stops[3 + i] = w[r, i], v[r, i]
        for k in range(6):
            _cross(starts[k], stops[k], normals[k])
            finite[k] = True
            for j in range(3):
                finite[k] &= math.isfinite(starts[k, j]) and math.isfinite(stops[k, j])
        for p in range(m):
            a, b = link_a[p], link_b[p]
            if finite[a] and finite[b]:
                out[r, p] = arc_chord2(starts[a], stops[a], starts[b], stops[b], normals[a],
                                       normals[b])
            else:
                out[r, p] = np.nan
    return out


@njit(cache=True)
def _frame(w: Array, v: Array, out: Array) -> None:
    """``body._frames`` of one distal link: columns w, unit(w x v), w x unit(w x v)."""
    n = np.empty(3)
    _cross(w, v, n)
    nn = math.sqrt(_dot(n, n))
    if nn > 0:
        n /= nn
    e3 = np.empty(3)
    _cross(w, n, e3)
    for k in range(3):
        out[k, 0], out[k, 1], out[k, 2] = w[k], n[k], e3[k]


@njit(cache=True)
def distal_rotations(w_a: Array, v_a: Array, w_b: Array, v_b: Array) -> Array:
    """The rotation angle (n, 3) of every distal link between two samples' axes (n, 3, 3):
    the geodesic angle between its frames."""
    n = w_a.shape[0]
    out = np.empty((n, 3))
    fa, fb = np.empty((3, 3)), np.empty((3, 3))
    for r in range(n):
        for i in range(3):
            _frame(w_a[r, i], v_a[r, i], fa)
            _frame(w_b[r, i], v_b[r, i], fb)
            tr = 0.0
            for j in range(3):
                for k in range(3):
                    tr += fa[j, k] * fb[j, k]
            out[r, i] = math.acos(min(max(0.5 * (tr - 1.0), -1.0), 1.0))
    return out
