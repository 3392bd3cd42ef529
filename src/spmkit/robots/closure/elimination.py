"""The elimination of the closure equations to one trigonometric polynomial (numba).

Given, for every leg i, its intermediate axis ``w_i`` (base frame), its platform
axis ``p_i`` in the platform frame and ``c_i = cos(alpha2_i)``, every rotation R
with ``w_i . R p_i = c_i`` (i = 1, 2, 3) is found so: the platform axis ``v_1 = R
p_1`` runs on the circle of angle alpha2_1 about ``w_1`` (angle ``phi``); the
platform then turns about ``v_1`` (angle ``chi``).  Legs 2 and 3 are linear in
``(cos chi, sin chi)``: ``A_i cos chi + B_i sin chi = C_i``.  Eliminating chi
leaves ``F(phi) = 0``, F a real trigonometric polynomial of degree 4 whose 9
Fourier coefficients come exactly from 9 samples (a DFT).  Each root of F
(:mod:`spmkit.robots.closure.roots`) yields one platform turn chi, or both
solutions of one leg where legs 2 and 3 are dependent (as for the Agile Eye).

Scalar loops without allocations, IEEE arithmetic (no fast-math).
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..._numba import njit
from .roots import sign

Array = NDArray[np.float64]

N_SAMPLES = 9  #: samples of F: exactly its 9 Fourier coefficients (trigonometric degree 4)
FLAG_DEGENERATE = 1  #: F vanishes identically: a continuum of solutions
FLAG_OVERFLOW = 2  #: a buffer overflowed (or NaN axes)
#: ``|delta| / (|A_2, B_2| |A_3, B_3|)`` below this: legs 2 and 3 are dependent
DEPENDENT = 1e-6


@njit(cache=True, error_model="numpy")
def fourier(wp: Array, c: Array, pqr: Array, sa: float, samples: Array, dft: Array,
             powers: Array, basis: Array, g: Array, abc: Array, ab: Array, bounds: Array
             ) -> int:
    """F's normalised Fourier coefficients ``ab`` (9,) and derivative ``bounds`` (5,) of
    one pose (intermediate axes ``wp`` (3, 3)), its basis rows (w1, e1, e2): ``basis``
    (3, 3), unit, right-handed, and ``g`` (2, 3): ``w_i . (w1, e1, e2)`` for legs 2, 3.
    ``samples`` (2, N_SAMPLES): cos/sin of F's sample angles; ``dft`` (2, 5,
    N_SAMPLES): cos/sin of their multiples; ``powers`` (5, 4): k^(j + 2); ``abc``
    (3, 2) is work space.

    Returns FLAG_DEGENERATE where F vanishes identically, else 0 (FLAG_OVERFLOW, with
    no coefficients, for NaN axes: no solution).
    """
    k = 0
    for j in (1, 2):
        if abs(wp[0, j]) < abs(wp[0, k]):
            k = j
    for j in range(3):
        basis[0, j] = wp[0, j]
    e1, e2 = basis[1], basis[2]
    hx = 1.0 if k == 0 else 0.0
    hy = 1.0 if k == 1 else 0.0
    hz = 1.0 if k == 2 else 0.0
    e1[0] = wp[0, 1] * hz - wp[0, 2] * hy
    e1[1] = wp[0, 2] * hx - wp[0, 0] * hz
    e1[2] = wp[0, 0] * hy - wp[0, 1] * hx
    size = math.sqrt(e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2)
    for j in range(3):
        e1[j] /= size
    e2[0] = wp[0, 1] * e1[2] - wp[0, 2] * e1[1]
    e2[1] = wp[0, 2] * e1[0] - wp[0, 0] * e1[2]
    e2[2] = wp[0, 0] * e1[1] - wp[0, 1] * e1[0]
    for leg in range(2):
        for m in range(3):
            g[leg, m] = (wp[leg + 1, 0] * basis[m, 0] + wp[leg + 1, 1] * basis[m, 1]
                         + wp[leg + 1, 2] * basis[m, 2])
    for j in range(9):
        ab[j] = 0.0
    for j in range(N_SAMPLES):  # F at the samples, and at once its DFT
        _terms(g, samples[0, j], samples[1, j], c, pqr, sa, abc)
        f = ((abc[2, 0] * abc[1, 1] - abc[2, 1] * abc[1, 0]) ** 2
             + (abc[0, 0] * abc[2, 1] - abc[0, 1] * abc[2, 0]) ** 2
             - (abc[0, 0] * abc[1, 1] - abc[0, 1] * abc[1, 0]) ** 2)
        ab[0] += f
        for kk in range(1, 5):
            ab[kk] += f * dft[0, kk, j]
            ab[4 + kk] += f * dft[1, kk, j]
    ab[0] /= N_SAMPLES
    scale = abs(ab[0])
    for kk in range(1, 5):  # |c_k| = |a_k - i b_k| / 2 with a_k = 2 Re c_k, b_k = -2 Im c_k
        ab[kk] *= 2.0 / N_SAMPLES
        ab[4 + kk] *= 2.0 / N_SAMPLES
        scale = max(scale, 0.5 * math.hypot(ab[kk], ab[4 + kk]))
    if scale < 1e-12:
        return FLAG_DEGENERATE
    if not math.isfinite(scale):
        return FLAG_OVERFLOW
    for j in range(9):
        ab[j] /= scale
    for j in range(5):
        bounds[j] = 0.0
        for kk in range(4):
            bounds[j] += powers[j, kk] * (abs(ab[1 + kk]) + abs(ab[5 + kk]))
    return 0


@njit(cache=True, error_model="numpy")
def _terms(g: Array, cph: float, sph: float, c: Array, pqr: Array, sa: float, abc: Array
           ) -> None:
    """A, B, C (rows of ``abc`` (3, 2); columns: legs 2, 3) at ``cos phi, sin phi``.

    With ``r = cos(phi) e1 + sin(phi) e2``: ``v1 = c1 w1 + s1 r``, ``m0 = cos(phi) e2 -
    sin(phi) e1`` and ``e = v1 x m0 = s1 w1 - c1 r`` (``s1 = sa = sin(alpha2_1)``);
    ``pqr`` (2, 3): p_2, p_3 in the platform triad (p_1, n, p_1 x n)."""
    for leg in range(2):
        g0, g1, g2 = g[leg, 0], g[leg, 1], g[leg, 2]
        wr = cph * g1 + sph * g2
        wm = cph * g2 - sph * g1
        wv = c[0] * g0 + sa * wr
        we = sa * g0 - c[0] * wr
        pp, qq, rr = pqr[leg, 0], pqr[leg, 1], pqr[leg, 2]
        abc[0, leg] = qq * wm + rr * we
        abc[1, leg] = qq * we - rr * wm
        abc[2, leg] = c[1 + leg] - pp * wv


@njit(cache=True, error_model="numpy")
def candidates(roots: Array, n_roots: int, g: Array, c: Array, pqr: Array, sa: float,
                abc: Array, turns: Array) -> int:
    '''Every candidate as ``(cos phi, sin phi, cos chi, sin chi)`` (rows of ``turns``):
    each root phi with its platform turn chi, and both turns of the better-conditioned
    leg where legs 2 and 3 are dependent (cosines and sines formed directly, not through
    angles).  Returns the count
    (-1 if the buffers overflowed).'''
    n = 0
    for r in range(n_roots):
        cph, sph = math.cos(roots[r]), math.sin(roots[r])
        _terms(g, cph, sph, c, pqr, sa, abc)
        a0, a1, b0, b1, c0, c1 = abc[0, 0], abc[0, 1], abc[1, 0], abc[1, 1], abc[2, 0], abc[2, 1]
        delta = a0 * b1 - a1 * b0
        sg = sign(delta)
        x, y = (c0 * b1 - c1 * b0) * sg, (a0 * c1 - a1 * c0) * sg  # chi = atan2(y, x)
        size = math.hypot(x, y)
        n = _turn(turns, n, cph, sph, x / size if size > 0 else 1.0,
                  y / size if size > 0 else 0.0)
        h0, h1 = math.hypot(a0, b0), math.hypot(a1, b1)
        if n >= 0 and abs(delta) <= DEPENDENT * max(h0 * h1, 1e-300):
            leg = 0 if h0 >= h1 else 1  # chi = base +- acos(C / rho), base = atan2(B, A)
            ai, bi, ci = abc[0, leg], abc[1, leg], abc[2, leg]
            rho = math.hypot(ai, bi)
            cb, sb = (ai / rho, bi / rho) if rho > 0 else (1.0, 0.0)
            ct = min(1.0, max(-1.0, ci / (rho if rho > 0 else 1.0)))
            st = math.sqrt(max(0.0, 1.0 - ct * ct))
            n = _turn(turns, n, cph, sph, cb * ct - sb * st, sb * ct + cb * st)
            n = _turn(turns, n, cph, sph, cb * ct + sb * st, sb * ct - cb * st)
        if n < 0:
            return -1
    return n


@njit(cache=True)
def _turn(turns: Array, n: int, cph: float, sph: float, cchi: float, schi: float) -> int:
    if n < 0 or n >= len(turns):
        return -1
    turns[n, 0], turns[n, 1], turns[n, 2], turns[n, 3] = cph, sph, cchi, schi
    return n + 1
