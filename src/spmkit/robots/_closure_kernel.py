"""The closure solver of :mod:`spmkit.robots._closure` compiled as one loop per pose (numba).

Same elimination, same certified root bracketing, same polishing and merging
rules as :class:`~spmkit.robots._closure.ClosureSolver`'s numpy path, written as
scalar loops without allocations, so that a pose costs about 10 us of one CPU
instead of the numpy path's 50-70 (whose arrays of a few candidates per pose pay
numpy's per-call cost many times over).  Differences, none visible beyond
rounding times the local conditioning: a simple root of F is bracketed to a
Newton step of 1e-5 rad instead of 1e-7 (the closure's Newton steps then polish
it, as every candidate; a root where F's slope is below ``SIMPLE_SLOPE``, near a
double root, still to 1e-7); sums may be fused and reassociated (``_FAST``);
cosines and sines of the platform turn are formed directly.  The two paths find
the same modes, their rotations within 1e-11 rad where |det J| > 1e-3
(``tests/test_closure_kernel.py``).

``solve`` releases the GIL: :class:`~spmkit.robots._closure.ClosureSolver` runs it
on blocks of poses in threads.  A pose whose candidates overflow the fixed
buffers below (never seen: F has at most 8 real roots) is flagged and left to
the numpy path.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .._numba import njit
from ._closure import (
    CLOSURE_TOL,
    DOUBLE_TOL,
    EDGE_ZERO,
    GRID,
    MAX_DEPTH,
    MAX_STEP,
    MERGE_FACTOR,
    MERGE_FLOOR,
    N_SAMPLES,
    PAD,
    REFINE,
    SORT_QUANTUM,
)

Array = NDArray[np.float64]

MAX_ROOTS = 32  #: roots of F kept per pose (F has at most 8; the rest is headroom)
MAX_CANDIDATES = 3 * MAX_ROOTS  #: a root gives 1 candidate, 3 where legs 2 and 3 are dependent
MAX_MODES = PAD  #: distinct solutions returned per pose
STACK = MAX_DEPTH * REFINE + 1  #: cells waiting for refinement (depth-first)
#: LLVM may fuse multiply-adds and reassociate sums (rounding-level changes), never
#: assume away NaN or infinity (which the kernel tests)
_FAST = {"contract", "reassoc", "nsz", "arcp"}
SIMPLE_SLOPE = 1e-3  #: |F^(d+1)| (F normalised) from which a root of F^(d) is simple
FLAG_DEGENERATE = 1  #: F vanishes identically: a continuum of solutions
FLAG_OVERFLOW = 2  #: a buffer overflowed: solve this pose with the numpy path


# ------------------------------------------------------------------- F and its roots
@njit(cache=True, error_model="numpy", fastmath=_FAST)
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


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _bracketed(ab: Array, lo: float, hi: float, f_lo: float, f_hi: float, d: int,
               slopes: bool, sl0: float, sl1: float) -> float:
    """A root of F^(d) in [lo, hi], over which it changes sign (see ``_bracketed`` in
    :mod:`spmkit.robots._closure`)."""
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
        if _sign(f) == _sign(fla):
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


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _keeps_sign(g0: float, g1: float, dg0: float, dg1: float, h: float, bound2: float,
                bound4: float) -> bool:
    """A function keeps its sign over a cell of width h (see :func:`_closure._keeps_sign`)."""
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


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _cell(ab: Array, bounds: Array, lo: float, h: float, v: Array, depth: int,
          roots: Array, n: int, stack: Array, top: int) -> tuple[int, int]:
    """The roots of F in the cell [lo, lo + h] (see ``ClosureSolver._cells``).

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
def _sign(x: float) -> float:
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


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _edges(ab: Array, lo: float, hi: float, v: Array) -> None:
    for col, x in ((0, lo), (1, hi)):
        v[0, col], v[1, col] = _values(ab, x, 0)
        v[2, col], v[3, col] = _values(ab, x, 2)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _roots(ab: Array, bounds: Array, grid: Array, gcos: Array, gsin: Array,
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


@njit(cache=True, error_model="numpy", fastmath=_FAST)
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


# ------------------------------------------------------------------- polishing
@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _newton(w: Array, q: Array, p: Array, c: Array, iterations: int, tol: float,
            rot: Array) -> tuple[float, float]:
    """Damped Newton steps on ``w_i . R p_i = c_i`` from the unit quaternion ``q`` (4,),
    in place (see :func:`~spmkit.robots._closure.newton_closure`); ``rot`` (3, 3)
    receives the rotation.  Returns the largest residual and the last step's norm.
    (Scalars throughout: arrays as scratch cost 2x.)"""
    err = norm = 0.0
    x, y, z, s = q[0], q[1], q[2], q[3]
    for step in range(max(1, iterations) + 1):
        r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - z * s), 2 * (x * z + y * s)
        r10, r11, r12 = 2 * (x * y + z * s), 1 - 2 * (x * x + z * z), 2 * (y * z - x * s)
        r20, r21, r22 = 2 * (x * z - y * s), 2 * (y * z + x * s), 1 - 2 * (x * x + y * y)
        g0, a0, a1, a2 = _leg(w, p, c, 0, r00, r01, r02, r10, r11, r12, r20, r21, r22)
        g1, b0, b1, b2 = _leg(w, p, c, 1, r00, r01, r02, r10, r11, r12, r20, r21, r22)
        g2, c0, c1, c2 = _leg(w, p, c, 2, r00, r01, r02, r10, r11, r12, r20, r21, r22)
        err = max(abs(g0), abs(g1), abs(g2))
        # J^-1 = adj(J) / det J: its columns are cross products of J's rows a, b, c
        bc0, bc1, bc2 = b1 * c2 - b2 * c1, b2 * c0 - b0 * c2, b0 * c1 - b1 * c0
        ca0, ca1, ca2 = c1 * a2 - c2 * a1, c2 * a0 - c0 * a2, c0 * a1 - c1 * a0
        ab0, ab1, ab2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        det = a0 * bc0 + a1 * bc1 + a2 * bc2
        inv = 1.0 / det if det != 0 else 0.0
        d0 = (bc0 * g0 + ca0 * g1 + ab0 * g2) * inv
        d1 = (bc1 * g0 + ca1 * g1 + ab1 * g2) * inv
        d2 = (bc2 * g0 + ca2 * g1 + ab2 * g2) * inv
        norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) if det != 0 else math.inf
        if step == iterations or err <= tol:
            rot[0, 0], rot[0, 1], rot[0, 2] = r00, r01, r02
            rot[1, 0], rot[1, 1], rot[1, 2] = r10, r11, r12
            rot[2, 0], rot[2, 1], rot[2, 2] = r20, r21, r22
            break
        scale = 0.0
        if abs(det) > 1e-10:
            scale = min(1.0, MAX_STEP / (norm if norm > 0 else 1.0))
        d0, d1, d2 = d0 * scale, d1 * scale, d2 * scale
        angle = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        half = 0.5 * angle
        if angle > 1e-3:
            k, dw = math.sin(half) / angle, math.cos(half)
        else:  # their series, to rounding (the next terms are below 1e-20)
            h2 = half * half
            k = 0.5 * (1.0 - h2 / 6.0 * (1.0 - h2 / 20.0))
            dw = 1.0 - h2 / 2.0 * (1.0 - h2 / 12.0)
        dx, dy, dz = k * d0, k * d1, k * d2
        x, y, z, s = (dw * x + dx * s + dy * z - dz * y, dw * y - dx * z + dy * s + dz * x,
                      dw * z + dx * y - dy * x + dz * s, dw * s - dx * x - dy * y - dz * z)
    q[0], q[1], q[2], q[3] = x, y, z, s
    return err, norm


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _leg(w: Array, p: Array, c: Array, i: int, r00: float, r01: float, r02: float,
         r10: float, r11: float, r12: float, r20: float, r21: float, r22: float
         ) -> tuple[float, float, float, float]:
    """Leg i's closure residual ``w_i . v_i - c_i`` and Jacobian row ``w_i x v_i``
    (``v_i = R p_i``, R given by its entries)."""
    v0 = r00 * p[i, 0] + r01 * p[i, 1] + r02 * p[i, 2]
    v1 = r10 * p[i, 0] + r11 * p[i, 1] + r12 * p[i, 2]
    v2 = r20 * p[i, 0] + r21 * p[i, 1] + r22 * p[i, 2]
    w0, w1, w2 = w[i, 0], w[i, 1], w[i, 2]
    return (w0 * v0 + w1 * v1 + w2 * v2 - c[i], w1 * v2 - w2 * v1, w2 * v0 - w0 * v2,
            w0 * v1 - w1 * v0)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _quaternion(m: Array, q: Array) -> None:
    """Unit quaternion [x, y, z, w] of the rotation m (Shepperd, as
    :func:`~spmkit.robots._closure.quaternion_from_components`)."""
    t = m[0, 0] + m[1, 1] + m[2, 2]
    best, k = t, 0
    for j in range(3):
        if m[j, j] > best:
            best, k = m[j, j], j + 1
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] + m[1, 1] + m[2, 2])
        q[0], q[1], q[2], q[3] = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s,
                                  (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q[0], q[1], q[2], q[3] = (0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s,
                                  (m[2, 1] - m[1, 2]) / s)
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q[0], q[1], q[2], q[3] = ((m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s,
                                  (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q[0], q[1], q[2], q[3] = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s,
                                  (m[1, 0] - m[0, 1]) / s)
    norm = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    for j in range(4):
        q[j] /= norm


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _regularity(w: Array, rot: Array, p: Array, u: Array) -> tuple[float, float]:
    """Row-normalised det J and det K of one solution (see ``ClosureSolver._regularity``)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = (rot[0, 0], rot[0, 1], rot[0, 2], rot[1, 0],
                                                   rot[1, 1], rot[1, 2], rot[2, 0], rot[2, 1],
                                                   rot[2, 2])
    a0, a1, a2, ka = _regular_leg(w, p, u, 0, r00, r01, r02, r10, r11, r12, r20, r21, r22)
    b0, b1, b2, kb = _regular_leg(w, p, u, 1, r00, r01, r02, r10, r11, r12, r20, r21, r22)
    c0, c1, c2, kc = _regular_leg(w, p, u, 2, r00, r01, r02, r10, r11, r12, r20, r21, r22)
    det = a0 * (b1 * c2 - b2 * c1) + a1 * (b2 * c0 - b0 * c2) + a2 * (b0 * c1 - b1 * c0)
    norms = (math.sqrt(a0 * a0 + a1 * a1 + a2 * a2) * math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
             * math.sqrt(c0 * c0 + c1 * c1 + c2 * c2))
    return (det / norms if norms > 0 else 0.0), ka * kb * kc


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _regular_leg(w: Array, p: Array, u: Array, i: int, r00: float, r01: float, r02: float,
                 r10: float, r11: float, r12: float, r20: float, r21: float, r22: float
                 ) -> tuple[float, float, float, float]:
    """Leg i's row ``w_i x v_i`` of J and normalised ``K_ii = (u_i x w_i) . v_i``."""
    v0 = r00 * p[i, 0] + r01 * p[i, 1] + r02 * p[i, 2]
    v1 = r10 * p[i, 0] + r11 * p[i, 1] + r12 * p[i, 2]
    v2 = r20 * p[i, 0] + r21 * p[i, 1] + r22 * p[i, 2]
    w0, w1, w2 = w[i, 0], w[i, 1], w[i, 2]
    uw0, uw1, uw2 = u[i, 1] * w2 - u[i, 2] * w1, u[i, 2] * w0 - u[i, 0] * w2, \
        u[i, 0] * w1 - u[i, 1] * w0
    kk = uw0 * v0 + uw1 * v1 + uw2 * v2
    size = math.sqrt((uw0 ** 2 + uw1 ** 2 + uw2 ** 2) * (v0 ** 2 + v1 ** 2 + v2 ** 2))
    return (w1 * v2 - w2 * v1, w2 * v0 - w0 * v2, w0 * v1 - w1 * v0,
            kk / size if size > 0 else 0.0)


# ------------------------------------------------------------------- the solver
@njit(cache=True, error_model="numpy", nogil=True, fastmath=_FAST)
def solve(w: Array, p: Array, c: Array, u: Array, frame: Array, pqr: Array, sa: float,
          grid: Array, gcos: Array, gsin: Array, samples: Array, dft: Array, powers: Array,
          rot_out: Array, err_out: Array, detj_out: Array, detk_out: Array,
          count: NDArray[np.int64], flags: NDArray[np.int64]) -> None:
    """Every solution of ``w_i . R p_i = c_i`` for each pose of ``w`` (n, 3, 3).

    Solutions are written by increasing rotation angle from R = I, NaN after the
    last.  Constants as :class:`~spmkit.robots._closure.ClosureSolver` holds them, with
    the tables ``gcos``/``gsin`` (4, GRID): cos/sin of k x on the grid;
    ``samples`` (2, N_SAMPLES): cos/sin of F's sample angles; ``dft`` (2, 5,
    N_SAMPLES): cos/sin of their multiples; ``powers`` (5, 4): k^(j + 2).  Writes
    per pose ``count`` solutions into ``rot_out`` (n, MAX_MODES, 3, 3), ``err_out``,
    ``detj_out``, ``detk_out`` (n, MAX_MODES), and ``flags`` (FLAG_DEGENERATE,
    FLAG_OVERFLOW or 0).
    """
    roots = np.empty(MAX_ROOTS)
    stack = np.empty((STACK, 3))
    fg, v = np.empty((4, GRID)), np.empty((4, 2))
    ab, bounds = np.empty(9), np.empty(5)
    cq = np.empty((MAX_CANDIDATES, 4))
    crot = np.empty((MAX_CANDIDATES, 3, 3))
    cerr, cstep = np.empty(MAX_CANDIDATES), np.empty(MAX_CANDIDATES)
    turns = np.empty((MAX_CANDIDATES, 4))
    order = np.empty(MAX_CANDIDATES, dtype=np.int64)
    basis, g = np.empty((3, 3)), np.empty((2, 3))
    abc = np.empty((3, 2))
    scratch, q2 = np.empty((2, 3, 3)), np.empty(4)
    for pose in range(w.shape[0]):
        count[pose], flags[pose] = 0, 0
        wp = w[pose]
        flag = _fourier(wp, c, pqr, sa, samples, dft, powers, basis, g, abc, ab, bounds)
        if flag:
            flags[pose] = flag
            continue
        n = _roots(ab, bounds, grid, gcos, gsin, roots, stack, fg, v)
        if n >= 0:
            n = _candidates(roots, n, g, c, pqr, sa, abc, turns)
        if n < 0:
            flags[pose] = FLAG_OVERFLOW
            continue
        for j in range(n):
            cerr[j], cstep[j] = _polish(wp, p, c, frame, sa, basis, turns[j], cq[j], crot[j],
                                        scratch, q2)
        kept = _distinct(cq, cerr, cstep, n, order)
        if kept > MAX_MODES:
            flags[pose] = FLAG_OVERFLOW
            continue
        for a in range(1, kept):  # by SORT_KEY (insertion: at most MAX_MODES)
            j, at = order[a], a
            while at > 0 and _before(crot[j], crot[order[at - 1]]):
                order[at] = order[at - 1]
                at -= 1
            order[at] = j
        for k in range(MAX_MODES):
            j = order[k] if k < kept else 0
            for a in range(3):
                for b in range(3):
                    rot_out[pose, k, a, b] = crot[j, a, b] if k < kept else math.nan
            if k < kept:
                err_out[pose, k] = cerr[j]
                detj_out[pose, k], detk_out[pose, k] = _regularity(wp, crot[j], p, u)
            else:
                err_out[pose, k] = detj_out[pose, k] = detk_out[pose, k] = math.nan
        count[pose] = kept


@njit(cache=True, error_model="numpy")
def _before(a: Array, b: Array) -> bool:
    """Rotation a sorts before b: by decreasing trace (increasing angle from R = I),
    then by its entries, each rounded to ``SORT_QUANTUM`` (see ``_closure._sort_keys``:
    the same order on both paths, whose roundings differ)."""
    ka = -math.floor((a[0, 0] + a[1, 1] + a[2, 2]) / SORT_QUANTUM + 0.5)
    kb = -math.floor((b[0, 0] + b[1, 1] + b[2, 2]) / SORT_QUANTUM + 0.5)
    if ka != kb:
        return ka < kb
    for r in range(3):
        for c in range(3):
            ka = math.floor(a[r, c] / SORT_QUANTUM + 0.5)
            kb = math.floor(b[r, c] / SORT_QUANTUM + 0.5)
            if ka != kb:
                return ka < kb
    return False


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _fourier(wp: Array, c: Array, pqr: Array, sa: float, samples: Array, dft: Array,
             powers: Array, basis: Array, g: Array, abc: Array, ab: Array, bounds: Array
             ) -> int:
    """F's normalised Fourier coefficients ``ab`` (9,) and derivative ``bounds`` (5,) of
    one pose, its basis rows (w1, e1, e2) and ``g`` (see ``ClosureSolver._solve_chunk``).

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


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _candidates(roots: Array, n_roots: int, g: Array, c: Array, pqr: Array, sa: float,
                abc: Array, turns: Array) -> int:
    '''Every candidate as ``(cos phi, sin phi, cos chi, sin chi)`` (rows of ``turns``):
    each root phi with its platform turn chi, and both turns of the better-conditioned
    leg where legs 2 and 3 are dependent (as ``ClosureSolver._solve_chunk``, with the
    cosines and sines taken directly instead of through angles).  Returns the count
    (-1 if the buffers overflowed).'''
    n = 0
    for r in range(n_roots):
        cph, sph = math.cos(roots[r]), math.sin(roots[r])
        _terms(g, cph, sph, c, pqr, sa, abc)
        a0, a1, b0, b1, c0, c1 = abc[0, 0], abc[0, 1], abc[1, 0], abc[1, 1], abc[2, 0], abc[2, 1]
        delta = a0 * b1 - a1 * b0
        sg = _sign(delta)
        x, y = (c0 * b1 - c1 * b0) * sg, (a0 * c1 - a1 * c0) * sg  # chi = atan2(y, x)
        size = math.hypot(x, y)
        n = _turn(turns, n, cph, sph, x / size if size > 0 else 1.0,
                  y / size if size > 0 else 0.0)
        h0, h1 = math.hypot(a0, b0), math.hypot(a1, b1)
        if n >= 0 and abs(delta) <= 1e-6 * max(h0 * h1, 1e-300):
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


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _polish(wp: Array, p: Array, c: Array, frame: Array, sa: float, basis: Array,
            turn: Array, q: Array, rot: Array, scratch: Array, q2: Array
            ) -> tuple[float, float]:
    """The rotation of the candidate ``turn`` = (cos phi, sin phi, cos chi, sin chi),
    polished by Newton steps on the closure (one for all, more where the residual stays
    above 1e-14: near a double root Newton converges linearly).  Writes its quaternion
    ``q`` (4,) and ``rot`` (3, 3); returns its closure residual and the norm of its last
    Newton step.  ``scratch`` (2, 3, 3) and ``q2`` (4,) are work space."""
    m = scratch[0]
    cp, sp, cx, sx = turn[0], turn[1], turn[2], turn[3]
    for a in range(3):
        rr = cp * basis[1, a] + sp * basis[2, a]
        v1 = c[0] * basis[0, a] + sa * rr
        m0 = cp * basis[2, a] - sp * basis[1, a]
        ee = sa * basis[0, a] - c[0] * rr
        mm = cx * m0 + sx * ee
        vm = cx * ee - sx * m0
        for b in range(3):
            m[a, b] = v1 * frame[0, b] + mm * frame[1, b] + vm * frame[2, b]
    _quaternion(m, q)
    err, step = _newton(wp, q, p, c, 1, 0.0, rot)
    r2 = scratch[1]
    for more in (6, 40):
        if not err > 1e-14:
            break
        for j in range(4):
            q2[j] = q[j]
        e_, s_ = _newton(wp, q2, p, c, more, 1e-15, r2)
        if e_ <= err:
            err, step = e_, s_
            for j in range(4):
                q[j] = q2[j]
            for a in range(3):
                for b in range(3):
                    rot[a, b] = r2[a, b]
    return err, step


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _distinct(cq: Array, cerr: Array, cstep: Array, n: int, order: NDArray[np.int64]) -> int:
    """The distinct assembly modes among n candidates: their indices first in
    ``order``, best first; returns their count.  A candidate (closure residual below
    CLOSURE_TOL) is dropped when a better one kept is within ``max(MERGE_FLOOR,
    MERGE_FACTOR (step_a + step_b))`` rad (see :func:`~spmkit.robots._closure._distinct`).
    """
    kept = 0
    for j in range(n):  # insertion by residual (stable: ties keep their order)
        if not cerr[j] < CLOSURE_TOL:
            continue
        at = kept
        while at > 0 and cerr[order[at - 1]] > cerr[j]:
            order[at] = order[at - 1]
            at -= 1
        order[at] = j
        kept += 1
    out = 0
    for a in range(kept):
        ja = order[a]
        sa = cstep[ja] if math.isfinite(cstep[ja]) else 1.0
        close = False
        for b in range(out):
            jb = order[b]
            dot = (cq[ja, 0] * cq[jb, 0] + cq[ja, 1] * cq[jb, 1] + cq[ja, 2] * cq[jb, 2]
                   + cq[ja, 3] * cq[jb, 3])
            if not abs(dot) > 1.0 - 1e-6:
                continue
            sd = 1.0 if dot > 0 else -1.0
            chord = math.sqrt((cq[ja, 0] - sd * cq[jb, 0]) ** 2 + (cq[ja, 1] - sd * cq[jb, 1]) ** 2
                              + (cq[ja, 2] - sd * cq[jb, 2]) ** 2
                              + (cq[ja, 3] - sd * cq[jb, 3]) ** 2)
            sb = cstep[jb] if math.isfinite(cstep[jb]) else 1.0
            if 4.0 * math.asin(min(chord / 2.0, 1.0)) <= max(MERGE_FLOOR, MERGE_FACTOR * (sa + sb)):
                close = True
                break
        if not close:
            order[out] = ja
            out += 1
    return out


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _terms(g: Array, cph: float, sph: float, c: Array, pqr: Array, sa: float, abc: Array
           ) -> None:
    """A, B, C (rows of ``abc`` (3, 2); columns: legs 2, 3) at ``cos phi, sin phi`` (see
    ``ClosureSolver._terms``)."""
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
