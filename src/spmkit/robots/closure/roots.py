"""Every real root of F, the closure's trigonometric polynomial of degree 4 (numba).

``F(phi) = a0 + sum_k a_k cos(k phi) + b_k sin(k phi)`` (k = 1..4; the
coefficients normalised, see :mod:`spmkit.robots.closure.elimination`).  F and
its first three derivatives are evaluated on a grid of ``GRID`` angles.  In a
grid cell where F' keeps its sign and cannot vanish, F is monotone: it has a root
exactly when it changes sign over the cell.  A cell where F' changes sign holds a
critical point c (Newton steps safeguarded by bisection); the halves ``[a, c]``
and ``[c, b]`` are then monotone, each with a root exactly when F changes sign
over it, and c itself is a (near-)double root where F nearly vanishes.  So two
assembly modes however close (two roots with a critical point between them) are
found as two.  That F' cannot vanish in a cell without a sign change is
*certified* by the error bound of its linear interpolation, ``h^2 / 8 max|F^(3)|``
with ``max|F^(3)| <= sum_k k^3 (|a_k| + |b_k|)``, and where that is too coarse by
the cubic Hermite one, ``h^4 / 384 max|F^(5)|``; the rare cells that neither
certifies are cut into ``REFINE`` sub-cells, treated alike (depth-first, at most
``MAX_DEPTH`` times).

Scalar loops without allocations, IEEE arithmetic (no fast-math).
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..._numba import njit

Array = NDArray[np.float64]

GRID = 64  #: cells of the grid that brackets the roots
GRID_OFFSET = 0.0123456789  #: rad: the grid's first angle
EDGE_ZERO = 1e-13  #: |F| / max|F coefficients| at a cell edge taken as a root there
REFINE = 16  #: sub-cells of a cell the interpolation bounds cannot certify
MAX_DEPTH = 3  #: refinements at most (cells of 2 pi / (64 16^3) rad, then accepted)
DOUBLE_TOL = 1e-8  #: |F| / max|F coefficients| at a critical point taken as a double root
STACK = MAX_DEPTH * REFINE + 1  #: cells waiting for refinement (depth-first)
SIMPLE_SLOPE = 1e-3  #: |F^(d+1)| (F normalised) from which a root of F^(d) is simple


@njit(cache=True, error_model="numpy")
def _values(ab: Array, x: float, d: int) -> tuple[float, float]:
    """The ``d``-th and the next derivative of F at x (``ab`` = [a0, a1..4, b1..4]).

    ``d/dx (a cos kx + b sin kx) = k (b cos kx - a sin kx)``: with ``P_k = a_k cos kx
    + b_k sin kx`` and ``Q_k = b_k cos kx - a_k sin kx``, F^(d) is ``sum k^d P_k``,
    ``sum k^d Q_k``, ``-sum k^d P_k``, ``-sum k^d Q_k`` for d = 0, 1, 2, 3 (mod 4); the
    multiple angles from powers of exp(ix).
    """
    c1, s1 = math.cos(x), math.sin(x)
    c2, s2 = c1 * c1 - s1 * s1, 2 * c1 * s1
    c3, s3 = c2 * c1 - s2 * s1, s2 * c1 + c2 * s1
    c4, s4 = c2 * c2 - s2 * s2, 2 * c2 * s2
    p1, q1 = ab[1] * c1 + ab[5] * s1, ab[5] * c1 - ab[1] * s1
    p2, q2 = ab[2] * c2 + ab[6] * s2, ab[6] * c2 - ab[2] * s2
    p3, q3 = ab[3] * c3 + ab[7] * s3, ab[7] * c3 - ab[3] * s3
    p4, q4 = ab[4] * c4 + ab[8] * s4, ab[8] * c4 - ab[4] * s4
    return _term(p1, p2, p3, p4, q1, q2, q3, q4, d) + (ab[0] if d == 0 else 0.0), \
        _term(p1, p2, p3, p4, q1, q2, q3, q4, d + 1)


@njit(cache=True, inline="always")
def _term(p1: float, p2: float, p3: float, p4: float, q1: float, q2: float, q3: float,
          q4: float, e: int) -> float:
    """``sum k^e P_k`` or ``sum k^e Q_k``, signed as the e-th derivative (see :func:`_values`)."""
    k2, k3, k4 = 1.0, 1.0, 1.0
    for _ in range(e):
        k2, k3, k4 = 2.0 * k2, 3.0 * k3, 4.0 * k4
    val = p1 + k2 * p2 + k3 * p3 + k4 * p4 if e % 2 == 0 else q1 + k2 * q2 + k3 * q3 + k4 * q4
    return -val if e % 4 >= 2 else val


@njit(cache=True, error_model="numpy")
def _bracketed(ab: Array, lo: float, hi: float, f_lo: float, f_hi: float, d: int,
               slopes: bool, sl0: float, sl1: float) -> float:
    """A root of F^(d) in [lo, hi], over which it changes sign."""
    width = hi - lo
    s = f_lo / (f_lo - f_hi) if f_lo != f_hi else 0.5
    if slopes:
        m0, m1 = sl0 * width, sl1 * width
        c2 = -3 * f_lo - 2 * m0 + 3 * f_hi - m1
        c3 = 2 * f_lo + m0 - 2 * f_hi + m1
        for _ in range(2):
            t = f_lo + s * (m0 + s * (c2 + s * c3))
            dt = m0 + s * (2 * c2 + 3 * s * c3)
            if dt != 0:
                s = s - t / dt
    if not (math.isfinite(s) and 0 < s < 1):
        s = 0.5
    x = lo + s * width
    la, ha, fla = lo, hi, f_lo
    for _ in range(100):
        f, df = _values(ab, x, d)
        if sign(f) == sign(fla):
            la, fla = x, f
        else:
            ha = x
        newton = x - f / df
        inside = math.isfinite(newton) and la <= newton <= ha
        if f == 0:
            new = x
        elif inside:
            new = newton
        else:
            new = 0.5 * (la + ha)
        # a simple root is done at a step of 1e-5 (error ~1e-10, which the closure's
        # Newton steps remove); one where F^(d+1) is small (near a double root, where
        # that Newton converges slowly) at 1e-7, as the numpy path
        step = abs(newton - x)
        done = ((inside and (step <= 1e-7 or (step <= 1e-5 and abs(df) >= SIMPLE_SLOPE)))
                or f == 0 or ha - la <= 1e-13)
        x = new
        if done:
            break
    return x


@njit(cache=True, error_model="numpy")
def _keeps_sign(g0: float, g1: float, dg0: float, dg1: float, h: float, bound2: float,
                bound4: float) -> bool:
    """A function keeps its sign over a cell of width h, given its values ``g0, g1`` and
    slopes ``dg0, dg1`` at both edges and bounds of its 2nd and 4th derivatives.

    First the linear interpolation bound (``|g| >= min |g(edge)| - h^2 / 8 max |g2|``),
    then, if it cannot decide, the cubic Hermite one (the cubic model stays farther from
    0 than ``h^4 / 384 max |g4|``)."""
    if not g0 * g1 > 0:
        return False
    if min(abs(g0), abs(g1)) > h * h / 8 * bound2:
        return True
    m0, m1 = h * dg0, h * dg1
    c2 = -3 * g0 - 2 * m0 + 3 * g1 - m1
    c3 = 2 * g0 + m0 - 2 * g1 + m1
    qa, qb, qc = 3 * c3, 2 * c2, m0
    sq = math.sqrt(max(qb * qb - 4 * qa * qc, 0.0))
    if abs(qa) > 1e-300:
        r1, r2 = (-qb - sq) / (2 * qa), (-qb + sq) / (2 * qa)
    else:
        r1 = r2 = -qc / qb
    sign = 1.0 if g0 > 0 else -1.0
    least = math.inf
    for s in (0.0, 1.0, r1, r2):
        if not (math.isfinite(s) and 0 <= s <= 1):
            s = 0.0
        least = min(least, sign * (g0 + s * (m0 + s * (c2 + s * c3))))
    return least > h ** 4 / 384 * bound4


@njit(cache=True, error_model="numpy")
def _cell(ab: Array, bounds: Array, lo: float, h: float, v: Array, depth: int,
          roots: Array, n: int, stack: Array, top: int) -> tuple[int, int]:
    """The roots of F in the cell [lo, lo + h] (the module's rules).

    ``v`` (4, 2): F, F', F'', F''' at both edges.  Adds roots to ``roots`` (count
    ``n``; -1 once full) and cells to refine to ``stack`` (rows lo, h, depth; count
    ``top``); returns both counts.
    """
    f0, f1 = v[0, 0], v[0, 1]
    if abs(f0) <= EDGE_ZERO:
        n = _add(roots, n, lo)
    if f0 * f1 > 0 and min(abs(f0), abs(f1)) > h * h / 8 * bounds[0]:
        return n, top  # F keeps its sign over the cell
    d10, d11 = v[1, 0], v[1, 1]
    change1 = d10 * d11 < 0 or d10 == 0
    unsure = False
    if depth < MAX_DEPTH:
        if change1:
            unsure = not _keeps_sign(v[2, 0], v[2, 1], v[3, 0], v[3, 1], h, bounds[2], bounds[4])
        else:
            unsure = not _keeps_sign(d10, d11, v[2, 0], v[2, 1], h, bounds[1], bounds[3])
    if unsure:  # cut into REFINE sub-cells
        hs = h / REFINE
        for k in range(REFINE - 1, -1, -1):
            stack[top, 0], stack[top, 1], stack[top, 2] = lo + hs * k, hs, depth + 1
            top += 1
        return n, top
    if not change1:  # F monotone: a root where it changes sign
        if f0 * f1 < 0:
            n = _add(roots, n, _bracketed(ab, lo, lo + h, f0, f1, 0, True, d10, d11))
        return n, top
    # one critical point c: [lo, c] and [c, lo + h] are monotone
    c = _bracketed(ab, lo, lo + h, d10, d11, 1, True, v[2, 0], v[2, 1])
    fc = _values(ab, c, 0)[0]
    if f0 * fc < 0:
        n = _add(roots, n, _bracketed(ab, lo, c, f0, fc, 0, False, 0.0, 0.0))
    if fc * f1 < 0:
        n = _add(roots, n, _bracketed(ab, c, lo + h, fc, f1, 0, False, 0.0, 0.0))
    if abs(fc) <= DOUBLE_TOL:
        n = _add(roots, n, c)
    return n, top


@njit(cache=True)
def sign(x: float) -> float:
    """np.sign of a float (NaN stays NaN)."""
    if x > 0:
        return 1.0
    if x < 0:
        return -1.0
    return x


@njit(cache=True)
def _add(buffer: Array, n: int, x: float) -> int:
    if n < 0 or n >= len(buffer):
        return -1
    buffer[n] = x
    return n + 1


@njit(cache=True, error_model="numpy")
def _edges(ab: Array, lo: float, hi: float, v: Array) -> None:
    for col, x in ((0, lo), (1, hi)):
        v[0, col], v[1, col] = _values(ab, x, 0)
        v[2, col], v[3, col] = _values(ab, x, 2)


@njit(cache=True, error_model="numpy")
def roots(ab: Array, bounds: Array, grid: Array, gcos: Array, gsin: Array,
           roots: Array, stack: Array, fg: Array, v: Array) -> int:
    """Every real root of F on the grid's cells (count, or -1 if ``roots`` overflowed).

    ``fg`` (4, GRID) receives F (and, at the edges of the cells that may hold a
    root, its first three derivatives) on the grid, from the tables ``gcos``,
    ``gsin``: cos/sin of k x there.
    """
    h = 2 * math.pi / GRID
    for i in range(GRID):
        f = ab[0]
        for k in range(4):
            f += ab[1 + k] * gcos[k, i] + ab[5 + k] * gsin[k, i]
        fg[0, i] = f
    n = 0
    done = -1  # the grid point whose derivatives fg holds from the previous cell
    for i in range(GRID):
        j = (i + 1) % GRID
        f0, f1 = fg[0, i], fg[0, j]
        if f0 * f1 > 0 and min(abs(f0), abs(f1)) > h * h / 8 * bounds[0]:
            continue
        if i != done:  # the derivatives at the cell's edges, once per grid point
            _grid_derivatives(ab, gcos, gsin, i, fg)
        _grid_derivatives(ab, gcos, gsin, j, fg)
        done = j
        lo = grid[i]
        for d in range(4):
            v[d, 0], v[d, 1] = fg[d, i], fg[d, j]
        n, top = _cell(ab, bounds, lo, h, v, 0, roots, n, stack, 0)
        while top > 0:
            top -= 1
            lo_s, h_s, depth = stack[top, 0], stack[top, 1], int(stack[top, 2])
            _edges(ab, lo_s, lo_s + h_s, v)
            n, top = _cell(ab, bounds, lo_s, h_s, v, depth, roots, n, stack, top)
    return n


@njit(cache=True, error_model="numpy")
def _grid_derivatives(ab: Array, gcos: Array, gsin: Array, i: int, fg: Array) -> None:
    """The first three derivatives of F at grid point i into ``fg[1:4, i]`` (see
    :func:`_values`)."""
    d1 = d2 = d3 = 0.0
    for k in range(4):
        pk = ab[1 + k] * gcos[k, i] + ab[5 + k] * gsin[k, i]
        qk = ab[5 + k] * gcos[k, i] - ab[1 + k] * gsin[k, i]
        kk = k + 1.0
        d1 += kk * qk
        d2 -= kk * kk * pk
        d3 -= kk * kk * kk * qk
    fg[1, i], fg[2, i], fg[3, i] = d1, d2, d3
