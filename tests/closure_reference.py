"""The numpy reference of the closure solver (tests only): spmkit's earlier vectorised path.

The same algorithm as :mod:`spmkit.robots.closure` written over arrays of poses
(its numpy form before the compiled kernel became the one implementation); the
tests compare the two on well-conditioned poses.  ``reference_solve(robot,
theta)`` gives the (pose, rotation) pairs of every solution.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from spmkit.rotations import (
    cross_components,
    quaternion_matrix_components,
    rotvec_compose_components,
)

Array = NDArray[np.float64]
Index = NDArray[np.intp]

N_SAMPLES = 9  #: samples of F: exactly its 9 Fourier coefficients (trigonometric degree 4)
GRID = 64  #: cells of the grid that brackets the roots
GRID_OFFSET = 0.0123456789  #: rad: the grid's first angle
EDGE_ZERO = 1e-13  #: |F| / max|F coefficients| at a cell edge taken as a root there
REFINE = 16  #: sub-cells of a cell the interpolation bounds cannot certify
MAX_DEPTH = 3  #: refinements at most (cells of 2 pi / (64 16^3) rad, then accepted)
CHUNK = 16384  #: poses solved at once (bounded memory)
CLOSURE_TOL = 1e-10  #: closure residual a verified solution must reach
MERGE_FLOOR = 1e-12  #: rad: candidates closer than this are always one mode
MERGE_FACTOR = 8.0  #: x the candidates' error estimates (their last Newton steps)
DOUBLE_TOL = 1e-8  #: |F| / max|F coefficients| at a critical point taken as a double root
MAX_STEP = 0.3  #: rad, largest Newton step on the closure equations
PAD = 16  #: columns of :class:`Solutions` at least (the kernel's buffer of modes)
#: the solutions of a pose sort by their trace, then their entries, each rounded to this
#: (modes of equal angle from R = I, as in symmetric geometries, in one order on both
#: paths, whose roundings differ)
SORT_QUANTUM = 1e-9
COMPILED_MIN = 1024  #: poses from which solve() uses the compiled kernel by default
THREAD_MIN = 2048  #: poses per thread at least
_K = np.arange(1, 5, dtype=np.float64)


# ------------------------------------------------------------------- closure Newton
def newton_closure(w: Array, q: Array, p_axes: Array, closure: Array, iterations: int,
                   tol: float, base_axes: Array) -> tuple[Array, ...]:
    """Damped Newton steps on ``w_i . R p_i = closure_i`` from unit quaternions q (..., 4).

    ``w`` (..., 3, 3): intermediate axes (row i = leg i+1); ``p_axes`` (3, 3) the
    platform axes in the platform frame; ``closure`` (3,); ``base_axes`` (3, 3)
    the base axes u_i (for the folded-leg measure).  With ``R <- exp([d]x) R``
    the residual ``g`` changes by ``-J d`` (J of Eq. 7), so each step is ``d =
    J^-1 g``, damped to at most ``MAX_STEP`` rad.  The loop stops when every
    residual is at most ``tol`` or after ``iterations`` steps.

    Returns the rotations (..., 3, 3), the largest closure residual, ``det J``
    (rows ``w_i x v_i``), the smallest ``|K_ii| / |w_i x v_i|`` (0 for a folded
    leg), the norm of the Newton step ``|J^-1 g|`` at the returned rotation (an
    estimate of its error; inf where J is singular), each (...,), and the
    quaternions (..., 4).

    Written on separate contiguous component arrays (2-3x faster than strided
    (..., 3) arrays).
    """
    shape = q.shape[:-1]
    wc = [[np.ascontiguousarray(w[..., i, k]).ravel() for k in range(3)] for i in range(3)]
    qc = [np.ascontiguousarray(q[..., k]).ravel() for k in range(4)]
    for step in range(max(1, int(iterations)) + 1):
        rm = quaternion_matrix_components(*qc)
        v = [[_dot_constant([rm[r][k] for k in range(3)], p_axes[i]) for r in range(3)]
             for i in range(3)]
        res = [wc[i][0] * v[i][0] + wc[i][1] * v[i][1] + wc[i][2] * v[i][2] - closure[i]
               for i in range(3)]
        jac = [cross_components(wc[i], v[i]) for i in range(3)]
        bc = cross_components(jac[1], jac[2])
        det = jac[0][0] * bc[0] + jac[0][1] * bc[1] + jac[0][2] * bc[2]
        err = np.maximum(np.maximum(np.abs(res[0]), np.abs(res[1])), np.abs(res[2]))
        ca, ab = cross_components(jac[2], jac[0]), cross_components(jac[0], jac[1])
        ok = det != 0
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        d = [(bc[k] * res[0] + ca[k] * res[1] + ab[k] * res[2]) * inv for k in range(3)]
        norm = np.where(ok, np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), np.inf)
        if step == iterations or np.max(err, initial=0.0) <= tol:
            break  # res, jac, det and the step describe the returned rotation
        # no step where J is (nearly) singular; damped, so a poor guess cannot overshoot
        move = np.abs(det) > 1e-10
        scale = np.where(move, np.minimum(1.0, MAX_STEP / np.where(norm > 0, norm, 1.0)), 0.0)
        qc = rotvec_compose_components([c * scale for c in d], qc)
    rot = np.stack([np.stack(row, axis=-1) for row in rm], axis=-2).reshape(*shape, 3, 3)
    u = base_axes
    k_rel = np.full(err.shape, np.inf)
    for i in range(3):
        jn = np.sqrt(jac[i][0] ** 2 + jac[i][1] ** 2 + jac[i][2] ** 2)
        k_i = np.abs(jac[i][0] * u[i, 0] + jac[i][1] * u[i, 1] + jac[i][2] * u[i, 2])
        k_rel = np.minimum(k_rel, k_i / np.maximum(jn, 1e-300))
    quat = np.stack(qc, axis=-1).reshape(*shape, 4)
    return (rot, err.reshape(shape), det.reshape(shape), k_rel.reshape(shape),
            norm.reshape(shape), quat)


def _dot_constant(arrays: list[Array], coefficients: Array) -> Array:
    """sum_k coefficients[k] * arrays[k], skipping zero coefficients (constant axes)."""
    out = None
    for a, c in zip(arrays, coefficients, strict=True):
        if c == 0.0:
            continue
        term = a if c == 1.0 else c * a
        out = term if out is None else out + term
    return out if out is not None else np.zeros_like(arrays[0])


def quaternion_from_components(m: list[list[Array]]) -> list[Array]:
    """Unit quaternions [x, y, z, w] of rotation matrices given by their entries (Shepperd)."""
    t = m[0][0] + m[1][1] + m[2][2]
    cands = [t, m[0][0], m[1][1], m[2][2]]
    best = np.argmax(np.stack(cands), axis=0)
    out = [np.empty_like(t) for _ in range(4)]
    for k in range(4):
        sel = best == k
        if not sel.any():
            continue
        g = [[m[r][c][sel] for c in range(3)] for r in range(3)]
        if k == 0:
            s = 2.0 * np.sqrt(1.0 + g[0][0] + g[1][1] + g[2][2])
            vals = [(g[2][1] - g[1][2]) / s, (g[0][2] - g[2][0]) / s, (g[1][0] - g[0][1]) / s,
                    0.25 * s]
        elif k == 1:
            s = 2.0 * np.sqrt(1.0 + g[0][0] - g[1][1] - g[2][2])
            vals = [0.25 * s, (g[0][1] + g[1][0]) / s, (g[0][2] + g[2][0]) / s,
                    (g[2][1] - g[1][2]) / s]
        elif k == 2:
            s = 2.0 * np.sqrt(1.0 + g[1][1] - g[0][0] - g[2][2])
            vals = [(g[0][1] + g[1][0]) / s, 0.25 * s, (g[1][2] + g[2][1]) / s,
                    (g[0][2] - g[2][0]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + g[2][2] - g[0][0] - g[1][1])
            vals = [(g[0][2] + g[2][0]) / s, (g[1][2] + g[2][1]) / s, 0.25 * s,
                    (g[1][0] - g[0][1]) / s]
        for j in range(4):
            out[j][sel] = vals[j]
    norm = np.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    return [o / norm for o in out]


# ------------------------------------------------------------------- the solver
class ClosureSolver:
    """All solutions R of ``w_i . R p_i = c_i`` for a fixed leg geometry.

    Parameters
    ----------
    platform_axes : ndarray, shape (3, 3)
        ``p_i`` (row i = leg i+1), unit, in the platform frame.
    closure : ndarray, shape (3,)
        ``c_i = cos(alpha2_i)``.
    base_axes : ndarray, shape (3, 3)
        ``u_i``, for the regularity measure of the solutions.
    """

    def __init__(self, platform_axes: Array, closure: Array, base_axes: Array) -> None:
        self.p = np.array(platform_axes, dtype=np.float64)
        self.c = np.array(closure, dtype=np.float64).reshape(3)
        self.u = np.array(base_axes, dtype=np.float64)
        p1 = self.p[0]
        n = np.cross(p1, self.p[1])
        if np.linalg.norm(n) < 1e-9:
            n = np.cross(p1, self.p[2])
        if np.linalg.norm(n) < 1e-9:
            n = np.cross(p1, np.eye(3)[int(np.argmin(np.abs(p1)))])
        n /= np.linalg.norm(n)
        self._frame = np.stack([p1, n, np.cross(p1, n)])  # rows: the platform-frame triad
        self._pqr = self.p[1:] @ self._frame.T  # (2, 3): p_2, p_3 in that triad
        self._sa = float(np.sqrt(max(0.0, 1.0 - self.c[0] ** 2)))  # sin(alpha2_1) >= 0
        self._constants: tuple | None = None
        # offset: the roots of symmetric geometries (multiples of pi / 2^k) miss the grid
        self._grid = GRID_OFFSET + 2 * np.pi * np.arange(GRID) / GRID
        cos, sin = np.cos(np.outer(_K, self._grid)), np.sin(np.outer(_K, self._grid))
        # [a0, a1..4, b1..4] @ basis = F, F' on the grid (n, 2 GRID)
        self._basis_grid = np.concatenate([
            np.concatenate([np.ones((1, GRID)), cos, sin]),
            np.concatenate([np.zeros((1, GRID)), -_K[:, None] * sin, _K[:, None] * cos])],
            axis=1)

    # ------------------------------------------------------------ the elimination
    @staticmethod
    def _basis(w1: Array) -> tuple[Array, Array]:
        """Unit e1, e2 (n, 3) with (e1, e2, w1) right-handed and orthonormal."""
        helper = np.eye(3)[np.argmin(np.abs(w1), axis=-1)]
        e1 = np.cross(w1, helper)
        e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
        return e1, np.cross(w1, e1)

    def _terms(self, g: Array, cph: Array, sph: Array) -> tuple[Array, Array, Array]:
        """A, B, C (each (..., 2): legs 2, 3) at ``cos phi, sin phi`` (...).

        ``g`` (..., 2, 3): ``w_i . (w_1, e1, e2)`` for legs 2, 3.  With ``r = cos(phi)
        e1 + sin(phi) e2``: ``v1 = c1 w1 + s1 r``, ``m0 = cos(phi) e2 - sin(phi) e1``
        and ``e = v1 x m0 = s1 w1 - c1 r``.
        """
        cph, sph = cph[..., None], sph[..., None]
        g0, g1, g2 = g[..., 0], g[..., 1], g[..., 2]
        wr = cph * g1 + sph * g2
        wm = cph * g2 - sph * g1
        wv = self.c[0] * g0 + self._sa * wr
        we = self._sa * g0 - self.c[0] * wr
        pp, qq, rr = self._pqr[:, 0], self._pqr[:, 1], self._pqr[:, 2]
        return qq * wm + rr * we, qq * we - rr * wm, self.c[1:] - pp * wv

    @staticmethod
    def _big_f(a: Array, b: Array, c: Array) -> Array:
        return ((c[..., 0] * b[..., 1] - c[..., 1] * b[..., 0]) ** 2
                + (a[..., 0] * c[..., 1] - a[..., 1] * c[..., 0]) ** 2
                - (a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]) ** 2)

    # ------------------------------------------------------------ roots of F
    @staticmethod
    def _values(ab: Array, x: Array, derivative: int) -> tuple[Array, Array]:
        """The ``derivative``-th and the next derivative of F at x (m,), rows ab (m, 9).

        ``ab = [a0, a1..a4, b1..b4]``: ``F = a0 + sum_k a_k cos kx + b_k sin kx``; the
        multiple angles from powers of ``exp(ix)`` (one cos and one sin per point).
        """
        c1, s1 = np.cos(x), np.sin(x)
        c2, s2 = c1 * c1 - s1 * s1, 2 * c1 * s1
        c3, s3 = c2 * c1 - s2 * s1, s2 * c1 + c2 * s1
        c4, s4 = c2 * c2 - s2 * s2, 2 * c2 * s2
        cs, sn = (c1, c2, c3, c4), (s1, s2, s3, s4)
        out = []
        for d in (derivative, derivative + 1):
            # d^d/dx^d (a cos kx + b sin kx) = k^d (a cos(kx + d pi/2) + b sin(kx + d pi/2))
            r = d % 4
            val = None
            for j in range(4):
                a, b, c, s = ab[:, 1 + j], ab[:, 5 + j], cs[j], sn[j]
                if r == 0:
                    term = a * c + b * s
                elif r == 1:
                    term = b * c - a * s
                elif r == 2:
                    term = -(a * c + b * s)
                else:
                    term = a * s - b * c
                if d:
                    term *= (j + 1.0) ** d
                val = term if val is None else val + term
            out.append(val + ab[:, 0] if d == 0 else val)
        return out[0], out[1]

    def _bracketed(self, ab: Array, lo: Array, hi: Array, f_lo: Array, f_hi: Array,
                   derivative: int, slopes: tuple[Array, Array] | None = None,
                   iterations: int = 100) -> Array:
        """A root (m,) of the ``derivative``-th derivative of F in each bracket [lo, hi]
        over which it changes sign (``f_lo``, ``f_hi`` its end values).

        The start is the secant point, or with the end ``slopes`` the root of the cubic
        Hermite model (error O(h^4)); then Newton steps safeguarded by bisection, on the
        unconverged brackets only, until a step is below 1e-7 rad (the error after it
        is then ~1e-14; the closure Newton steps polish every candidate further).
        """
        width = hi - lo
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(f_lo != f_hi, f_lo / (f_lo - f_hi), 0.5)
            if slopes is not None:  # two Newton steps on the Hermite cubic from the secant
                m0, m1 = slopes[0] * width, slopes[1] * width
                c2 = -3 * f_lo - 2 * m0 + 3 * f_hi - m1
                c3 = 2 * f_lo + m0 - 2 * f_hi + m1
                for _ in range(2):
                    t = f_lo + s * (m0 + s * (c2 + s * c3))
                    dt = m0 + s * (2 * c2 + 3 * s * c3)
                    s = np.where(dt != 0, s - t / dt, s)
        s = np.where(np.isfinite(s) & (s > 0) & (s < 1), s, 0.5)
        x = lo + s * width
        lo, hi, f_lo = lo.copy(), hi.copy(), f_lo.copy()
        active = np.arange(len(x))
        for _ in range(iterations):
            if not len(active):
                break
            xa, la, ha, fla = x[active], lo[active], hi[active], f_lo[active]
            f, df = self._values(ab[active], xa, derivative)
            same = np.sign(f) == np.sign(fla)
            la = np.where(same, xa, la)
            fla = np.where(same, f, fla)
            ha = np.where(same, ha, xa)
            with np.errstate(divide="ignore", invalid="ignore"):
                newton = xa - f / df
            inside = np.isfinite(newton) & (newton >= la) & (newton <= ha)
            new = np.where(f == 0, xa, np.where(inside, newton, 0.5 * (la + ha)))
            done = (inside & (np.abs(newton - xa) <= 1e-7)) | (f == 0) | (ha - la <= 1e-13)
            x[active], lo[active], hi[active], f_lo[active] = new, la, ha, fla
            active = active[~done]
        return x

    def _cells(self, ab: Array, bounds: Array, pose: Index, lo: Array, h: float,
               vals: Array, depth: int) -> tuple[list[Index], list[Array]]:
        """The roots of F in cells ``[lo, lo + h]`` (m,) of poses ``pose`` (m,).

        ``vals`` (4, m, 2): F, F', F'', F''' at the two edges of every cell;
        ``bounds`` (n, 5): per pose ``max|F^(j)|`` bounds for j = 2..6.  Returns
        (pose, angle) lists.
        """
        out_p, out_x = [], []
        f, d1, d2, d3 = vals
        b = bounds[pose]
        zero = np.abs(f[:, 0]) <= EDGE_ZERO  # a root (to rounding) on the left edge
        out_p.append(pose[zero])
        out_x.append(lo[zero])
        # F keeps its sign over the cell: no root there
        far = ((f[:, 0] * f[:, 1] > 0)
               & (np.minimum(np.abs(f[:, 0]), np.abs(f[:, 1])) > h * h / 8 * b[:, 0]))
        change1 = (d1[:, 0] * d1[:, 1] < 0) | (d1[:, 0] == 0)
        unsure = np.zeros(len(lo), dtype=bool)
        if depth < MAX_DEPTH:
            # certified: F' has no root in a cell where it keeps its sign, and F' is
            # monotone (F'' has no root) in a cell where it changes sign
            test1 = np.flatnonzero(~far & ~change1)
            unsure[test1] = ~_keeps_sign(d1[test1], d2[test1], h, b[test1, 1], b[test1, 3])
            test2 = np.flatnonzero(~far & change1)
            unsure[test2] = ~_keeps_sign(d2[test2], d3[test2], h, b[test2, 2], b[test2, 4])
        # 1. F monotone: a root where F changes sign
        sel = ~far & ~change1 & ~unsure & (f[:, 0] * f[:, 1] < 0)
        if sel.any():
            out_p.append(pose[sel])
            out_x.append(self._bracketed(ab[pose[sel]], lo[sel], lo[sel] + h, f[sel, 0],
                                         f[sel, 1], 0, (d1[sel, 0], d1[sel, 1])))
        # 2. one critical point c: then [lo, c] and [c, lo + h] are monotone
        sel = np.flatnonzero(~far & change1 & ~unsure)
        if len(sel):
            ps = pose[sel]
            c = self._bracketed(ab[ps], lo[sel], lo[sel] + h, d1[sel, 0], d1[sel, 1], 1,
                                (d2[sel, 0], d2[sel, 1]))
            fc = self._values(ab[ps], c, 0)[0]
            for left, right, fl, fr in ((lo[sel], c, f[sel, 0], fc),
                                        (c, lo[sel] + h, fc, f[sel, 1])):
                s2 = fl * fr < 0
                if s2.any():
                    out_p.append(ps[s2])
                    out_x.append(self._bracketed(ab[ps[s2]], left[s2], right[s2], fl[s2],
                                                 fr[s2], 0))
            double = np.abs(fc) <= DOUBLE_TOL
            out_p.append(ps[double])
            out_x.append(c[double])
        # 3. cells the bounds cannot certify: cut into REFINE sub-cells, treated alike
        sel = np.flatnonzero(unsure)
        if len(sel):
            hs = h / REFINE
            edges = lo[sel, None] + hs * np.arange(REFINE + 1)
            rows = np.repeat(ab[pose[sel]], REFINE + 1, axis=0)
            at = np.stack([self._values(rows, edges.ravel(), d)[0] for d in range(4)])
            at = at.reshape(4, len(sel), REFINE + 1)
            sub = np.stack([at[:, :, :-1].reshape(4, -1), at[:, :, 1:].reshape(4, -1)], axis=-1)
            p2, x2 = self._cells(ab, bounds, np.repeat(pose[sel], REFINE),
                                 edges[:, :-1].ravel(), hs, sub, depth + 1)
            out_p += p2
            out_x += x2
        return out_p, out_x

    def _roots(self, ck: Array) -> tuple[Index, Array]:
        """Every real root of F (Fourier coefficients ``ck`` (n, 9), not all ~0) as
        (pose, angle) pairs."""
        scale = np.max(np.abs(ck), axis=-1)
        ab = np.concatenate([ck[:, 4:5].real, 2 * ck[:, 5:9].real, -2 * ck[:, 5:9].imag],
                            axis=1) / scale[:, None]
        absab = np.abs(ab[:, 1:5]) + np.abs(ab[:, 5:9])
        bounds = absab @ (_K[:, None] ** np.arange(2, 7))  # max|F^(j)| <= sum k^j (|a|+|b|)
        h = 2 * np.pi / GRID
        f, d1 = np.split(ab @ self._basis_grid[:, :2 * GRID], 2, axis=1)
        f1, e1 = np.roll(f, -1, axis=1), np.roll(d1, -1, axis=1)
        # only the cells that may hold a root (else F keeps its sign over the cell)
        maybe = ~((f * f1 > 0) & (np.minimum(np.abs(f), np.abs(f1)) > h * h / 8
                                  * bounds[:, :1]))
        pose, col = np.nonzero(maybe)
        if not len(pose):
            return np.empty(0, dtype=np.intp), np.empty(0)
        lo = self._grid[col]
        rows = ab[pose]
        vals = np.empty((4, len(pose), 2))
        vals[0] = np.stack([f[pose, col], f1[pose, col]], 1)
        vals[1] = np.stack([d1[pose, col], e1[pose, col]], 1)
        for d in (2, 3):
            vals[d] = np.stack([self._values(rows, lo, d)[0],
                                self._values(rows, lo + h, d)[0]], 1)
        out_p, out_x = self._cells(ab, bounds, pose, lo, h, vals, 0)
        return np.concatenate(out_p), np.concatenate(out_x)

    def _solve_chunk(self, w: Array) -> _Flat:
        w1 = w[:, 0]
        e1, e2 = self._basis(w1)
        # g[n, leg, :] = w_leg . (w1, e1, e2) for legs 2 and 3
        g = np.einsum("nlk,nmk->nlm", w[:, 1:], np.stack([w1, e1, e2], axis=1))
        phis = 2 * np.pi * np.arange(N_SAMPLES) / N_SAMPLES
        a, b, c = self._terms(g[:, None], np.cos(phis)[None, :], np.sin(phis)[None, :])
        ck = np.fft.fft(self._big_f(a, b, c), axis=-1)[:, np.arange(-4, 5) % N_SAMPLES]
        ck /= N_SAMPLES
        degenerate = np.max(np.abs(ck), axis=-1) < 1e-12
        live = np.flatnonzero(~degenerate)
        pose, phi = self._roots(ck[live])
        pose = live[pose]
        cph, sph = np.cos(phi), np.sin(phi)
        a, b, c = self._terms(g[pose], cph, sph)
        delta = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        cchi = c[:, 0] * b[:, 1] - c[:, 1] * b[:, 0]
        schi = a[:, 0] * c[:, 1] - a[:, 1] * c[:, 0]
        size = np.hypot(a[:, 0], b[:, 0]) * np.hypot(a[:, 1], b[:, 1])
        rows = [np.arange(len(pose))]
        chi = [np.arctan2(schi * np.sign(delta), cchi * np.sign(delta))]
        # dependent legs 2 and 3 (delta ~ 0): both solutions of the better-conditioned leg
        dep = np.flatnonzero(np.abs(delta) <= 1e-6 * np.maximum(size, 1e-300))
        if len(dep):
            leg = np.where(np.hypot(a[dep, 0], b[dep, 0]) >= np.hypot(a[dep, 1], b[dep, 1]),
                           0, 1)
            ai, bi, ci = a[dep, leg], b[dep, leg], c[dep, leg]
            rho = np.hypot(ai, bi)
            base = np.arctan2(bi, ai)
            ac = np.arccos(np.clip(ci / np.where(rho > 0, rho, 1.0), -1.0, 1.0))
            chi += [base + ac, base - ac]
            rows += [dep, dep]
        rows_all = np.concatenate(rows)
        chi_all = np.concatenate(chi)
        owner = pose[rows_all]
        cp, sp = cph[rows_all, None], sph[rows_all, None]
        cc, sc = np.cos(chi_all)[:, None], np.sin(chi_all)[:, None]
        r = cp * e1[owner] + sp * e2[owner]
        v1 = self.c[0] * w1[owner] + self._sa * r
        m0 = cp * e2[owner] - sp * e1[owner]
        e = self._sa * w1[owner] - self.c[0] * r
        m = cc * m0 + sc * e
        vm = cc * e - sc * m0  # v1 x m
        fr = self._frame
        rot = v1[:, :, None] * fr[0] + m[:, :, None] * fr[1] + vm[:, :, None] * fr[2]
        q0 = np.stack(quaternion_from_components(
            [[rot[:, i, j] for j in range(3)] for i in range(3)]), axis=-1)
        wk = w[owner]
        # the start is exact to ~1e-13 but for ill-conditioned roots: one step for all,
        # more where the residual is still large (near a double root Newton is linear)
        rot, err, _, _, step, quat = newton_closure(wk, q0, self.p, self.c, 1, 0.0, self.u)
        for more in (6, 40):
            slow = np.flatnonzero(err > 1e-14)
            if not len(slow):
                break
            r2, e2_, _, _, s2, q2 = newton_closure(wk[slow], quat[slow], self.p, self.c, more,
                                                   1e-15, self.u)
            better = e2_ <= err[slow]
            idx = slow[better]
            rot[idx], err[idx], step[idx], quat[idx] = r2[better], e2_[better], s2[better], \
                q2[better]
        ok = np.flatnonzero(err < CLOSURE_TOL)
        keep = ok[_distinct(owner[ok], err[ok], step[ok], quat[ok])]
        owner, rot, err = owner[keep], rot[keep], err[keep]
        det_j, det_k = self._regularity(w[owner], rot)
        return _Flat(owner, rot, err, det_j, det_k, degenerate)

    def _regularity(self, w: Array, rot: Array) -> tuple[Array, Array]:
        """Row-normalised ``det J`` and ``det K`` (m,) of solutions: 0 when singular.

        Row i of J is ``w_i x v_i``; ``K_ii = (u_i x w_i) . v_i``, normalised by
        ``|u_i x w_i| |v_i|`` (see :func:`~spmkit.singularities.normalized_determinants`).
        """
        rows, det_k = [], np.ones(len(w))
        for i in range(3):
            wi = [w[:, i, k] for k in range(3)]
            vi = [rot[:, r, 0] * self.p[i, 0] + rot[:, r, 1] * self.p[i, 1]
                  + rot[:, r, 2] * self.p[i, 2] for r in range(3)]
            j = cross_components(wi, vi)
            rows.append(j)
            uw = cross_components([np.full(len(w), x) for x in self.u[i]], wi)
            kk = uw[0] * vi[0] + uw[1] * vi[1] + uw[2] * vi[2]
            norm = np.sqrt((uw[0] ** 2 + uw[1] ** 2 + uw[2] ** 2)
                           * (vi[0] ** 2 + vi[1] ** 2 + vi[2] ** 2))
            det_k = det_k * np.where(norm > 0, kk / np.where(norm > 0, norm, 1.0), 0.0)
        bc = cross_components(rows[1], rows[2])
        det = rows[0][0] * bc[0] + rows[0][1] * bc[1] + rows[0][2] * bc[2]
        norms = np.prod([np.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2) for r in rows], axis=0)
        det_j = np.where(norms > 0, det / np.where(norms > 0, norms, 1.0), 0.0)
        return det_j, det_k


class Solutions(NamedTuple):
    """Solutions of :meth:`ClosureSolver.solve`, per pose by increasing rotation angle
    from R = I, padded with NaN (at least ``PAD`` columns).

    ``rot`` (n, m, 3, 3); ``err`` (n, m) closure residuals; ``det_j``, ``det_k`` (n, m)
    the row-normalised determinants of J and K (0 at a singularity); ``count`` (n,)
    solutions per pose; ``degenerate`` (n,): F vanishes identically for that pose (a
    continuum of solutions).
    """

    rot: Array
    err: Array
    det_j: Array
    det_k: Array
    count: NDArray[np.int64]
    degenerate: NDArray[np.bool_]


class _Flat(NamedTuple):
    """The numpy path's flat solutions: row k is a solution of pose ``owner[k]``."""

    owner: Index
    rot: Array
    err: Array
    det_j: Array
    det_k: Array
    degenerate: NDArray[np.bool_]


def _flat_empty() -> _Flat:
    return _Flat(np.empty(0, dtype=np.intp), np.empty((0, 3, 3)), np.empty(0), np.empty(0),
                 np.empty(0), np.empty(0, dtype=bool))


def _padded(flat: _Flat, n: int) -> Solutions:
    """Flat solutions of n poses as :class:`Solutions` (sorted, padded)."""
    order = np.lexsort(_sort_keys(flat.rot)[::-1] + (flat.owner,))  # by pose, then keys
    owner = flat.owner[order]
    count = np.bincount(owner, minlength=n).astype(np.int64)
    slot = np.arange(len(owner)) - np.r_[0, np.cumsum(count)[:-1]][owner]
    width = max(PAD, int(count.max(initial=0)))
    out = [np.full((n, width) + x.shape[1:], np.nan) for x in (flat.rot, flat.err, flat.det_j,
                                                              flat.det_k)]
    for full, x in zip(out, (flat.rot, flat.err, flat.det_j, flat.det_k), strict=True):
        full[owner, slot] = x[order]
    return Solutions(*out, count, flat.degenerate)


def _sort_keys(rot: Array) -> tuple[Array, ...]:
    """The sort keys of rotations (m, 3, 3), most significant first: the negated trace,
    then the 9 entries, each rounded to ``SORT_QUANTUM`` (as the kernel's ``_before``)."""
    trace = rot[:, 0, 0] + rot[:, 1, 1] + rot[:, 2, 2]
    return (-np.floor(trace / SORT_QUANTUM + 0.5),
            *(np.floor(rot[:, r, c] / SORT_QUANTUM + 0.5) for r in range(3) for c in range(3)))


def _widen(sol: Solutions, width: int) -> Solutions:
    """``sol`` with at least ``width`` columns (NaN added)."""
    extra = width - sol.rot.shape[1]
    if extra <= 0:
        return sol
    pad = [np.full((len(x), extra) + x.shape[2:], np.nan) for x in sol[:4]]
    return Solutions(*(np.concatenate([x, p], axis=1) for x, p in zip(sol[:4], pad,
                                                                     strict=True)),
                     sol.count, sol.degenerate)


def _distinct(owner: Index, err: Array, step: Array, quat: Array) -> Index:
    """Indices of the candidates that are distinct assembly modes, one per group.

    Two candidates of a pose are one mode when their rotation angle is at most
    ``max(MERGE_FLOOR, MERGE_FACTOR (step_a + step_b))``; of a group the one with
    the smallest residual stays.
    """
    order = np.lexsort((err, owner))  # by pose, the best first
    owner, step, quat = owner[order], step[order], quat[order]
    step = np.where(np.isfinite(step), step, 1.0)
    counts = np.bincount(owner) if len(owner) else np.zeros(0, dtype=np.intp)
    slot = np.arange(len(owner)) - np.r_[0, np.cumsum(counts)[:-1]][owner]
    keep = np.ones(len(owner), dtype=bool)
    for k in range(1, int(counts.max(initial=0))):  # each one against the better ones
        cur = np.flatnonzero(slot == k)
        for j in range(k):
            other = cur - (k - j)
            live = keep[other] & keep[cur]
            cu, ot = cur[live], other[live]
            dot = np.einsum("ij,ij->i", quat[cu], quat[ot])
            close = np.abs(dot) > 1.0 - 1e-6
            if not close.any():
                continue
            cu, ot = cu[close], ot[close]
            chord = np.linalg.norm(quat[cu] - np.sign(dot[close])[:, None] * quat[ot], axis=1)
            ang = 4.0 * np.arcsin(np.minimum(chord / 2.0, 1.0))
            radius = np.maximum(MERGE_FLOOR, MERGE_FACTOR * (step[cu] + step[ot]))
            keep[cu[ang <= radius]] = False
    return np.sort(order[keep])


def _keeps_sign(g: Array, dg: Array, h: float, bound2: Array, bound4: Array
                ) -> NDArray[np.bool_]:
    """A function keeps its sign on cells of width h, given its values ``g`` and slopes
    ``dg`` at both edges (m, 2) and bounds of its 2nd and 4th derivatives (m,).

    First the linear interpolation bound (``|g| >= min |g(edge)| - h^2 / 8 max |g2|``,
    g2 the second derivative), then, for the cells it cannot decide, the cubic
    Hermite one (the cubic model stays farther from 0 than ``h^4 / 384 max |g4|``).
    """
    same = g[:, 0] * g[:, 1] > 0
    ok = same & (np.minimum(np.abs(g[:, 0]), np.abs(g[:, 1])) > h * h / 8 * bound2)
    rest = np.flatnonzero(same & ~ok)
    if len(rest):
        f0, f1 = g[rest, 0], g[rest, 1]
        m0, m1 = h * dg[rest, 0], h * dg[rest, 1]
        c2 = -3 * f0 - 2 * m0 + 3 * f1 - m1
        c3 = 2 * f0 + m0 - 2 * f1 + m1
        qa, qb, qc = 3 * c3, 2 * c2, m0
        sq = np.sqrt(np.maximum(qb * qb - 4 * qa * qc, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            big = np.abs(qa) > 1e-300
            r1 = np.where(big, (-qb - sq) / (2 * qa), -qc / qb)
            r2 = np.where(big, (-qb + sq) / (2 * qa), -qc / qb)
        s = np.stack([np.zeros_like(f0), np.ones_like(f0), r1, r2], axis=1)
        s = np.where(np.isfinite(s) & (s >= 0) & (s <= 1), s, 0.0)
        t = f0[:, None] + s * (m0[:, None] + s * (c2[:, None] + s * c3[:, None]))
        ok[rest] = (t * np.sign(f0)[:, None]).min(axis=1) > h**4 / 384 * bound4[rest]
    return ok


def reference_solve(robot, theta):
    """Every solution of the closure at joint values ``theta`` (n, 3) by the numpy
    reference: (owner (m,), rot (m, 3, 3), det_j (m,), det_k (m,), degenerate (n,))."""
    solver = ClosureSolver(robot.platform_axes, np.cos(robot.alpha2_legs), robot.base_axes)
    flat = solver._solve_chunk(robot._intermediate_axes(np.asarray(theta, dtype=float)))
    return flat.owner, flat.rot, flat.det_j, flat.det_k, flat.degenerate


def high_precision_modes(geometry_deg, theta, rotvecs, digits=50):
    """The closure solutions of the symmetric SPM ``geometry_deg`` (alpha1, alpha2, beta,
    gamma, degrees) at joints ``theta`` (3,), polished by mpmath to ``digits`` digits
    from the rotation vectors ``rotvecs`` (m, 3); returns a function ``angle(i, j)``
    (rad, high precision) between solution i and j, and ``error(i, R)`` between
    solution i and a float64 rotation matrix R.  Independent of spmkit's arithmetic:
    the geometry is rebuilt here from the four angles."""
    import mpmath as mp

    ctx = mp.mp.clone()
    ctx.dps = digits
    a1, a2, b, g = (ctx.radians(ctx.mpf(float(x))) for x in geometry_deg)

    def rz(eta, v):
        c, s = ctx.cos(eta), ctx.sin(eta)
        return ctx.matrix([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])

    legs = []
    for i in range(3):
        eta = 2 * ctx.pi * i / 3
        u = rz(eta, [ctx.sin(g), 0, -ctx.cos(g)])
        a = rz(eta, [ctx.cos(g), 0, ctx.sin(g)])
        p = rz(eta, [ctx.sin(b), 0, ctx.cos(b)])
        ua = ctx.matrix([u[1] * a[2] - u[2] * a[1], u[2] * a[0] - u[0] * a[2],
                         u[0] * a[1] - u[1] * a[0]])
        t = ctx.mpf(float(theta[i]))
        legs.append((ctx.cos(a1) * u + ctx.sin(a1) * (ctx.cos(t) * a + ctx.sin(t) * ua), p))

    def rot(v):
        ang = ctx.sqrt(sum(x * x for x in v))
        k = [x / ang for x in v]
        kx = ctx.matrix([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        return ctx.eye(3) + ctx.sin(ang) * kx + (1 - ctx.cos(ang)) * kx * kx

    def closure(*v):
        r = rot(v)
        return [(w.T * (r * p))[0] - ctx.cos(a2) for w, p in legs]

    sols = [rot(list(ctx.findroot(closure, [ctx.mpf(float(x)) for x in v0], tol=ctx.mpf(10)
                                  ** (-digits + 10), maxsteps=200)))
            for v0 in rotvecs]

    def between(ra, rb):
        m = ra.T * rb
        x, y, z = m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]
        return ctx.atan2(ctx.sqrt(x * x + y * y + z * z) / 2, (m[0, 0] + m[1, 1] + m[2, 2] - 1) / 2)

    def angle(i, j):
        return float(between(sols[i], sols[j]))

    def error(i, r):
        return float(between(sols[i], ctx.matrix(np.asarray(r, dtype=float).tolist())))

    return angle, error
