"""Every solution of the closure equations of a 3-RRR SPM (any leg geometry), compiled.

For intermediate axes ``w_i`` (base frame), platform axes ``p_i`` (platform frame)
and ``c_i = cos(alpha2_i)``, :class:`ClosureSolver` finds every rotation R with
``w_i . R p_i = c_i``: the elimination to ``F(phi) = 0``
(:mod:`~spmkit.robots.closure.elimination`), every real root of F, certified
(:mod:`~spmkit.robots.closure.roots`), one candidate per root (two more where legs
2 and 3 are dependent), each polished by the closure Newton
(:func:`~spmkit.robots.closure.newton.newton`: one step for all, more where the
residual is still above 1e-14, as near a double root Newton converges linearly).
Two polished candidates are one assembly mode when they are closer than a radius
tied to the local conditioning: ``MERGE_FACTOR`` times the sum of their last
Newton steps (``|J^-1 g|``, which estimates each one's error), at least
``MERGE_FLOOR``.

One implementation, one loop per pose without allocations (numba, run in threads
on blocks of poses; interpreted where numba cannot compile, as under
``NUMBA_DISABLE_JIT``, with the same arithmetic): no path or host can give a
different count.  IEEE arithmetic throughout (no fast-math).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..._numba import njit
from .elimination import FLAG_DEGENERATE, FLAG_OVERFLOW, N_SAMPLES, candidates, fourier
from .newton import is_regular, newton, quaternion_of, regularity
from .parallel import block_edges, threads
from .roots import GRID, GRID_OFFSET, STACK, roots

__all__ = ["CHUNK", "CLOSURE_TOL", "ClosureSolver", "Solutions"]

Array = NDArray[np.float64]

CHUNK = 16384  #: poses solved at once (bounded memory)
CLOSURE_TOL = 1e-10  #: closure residual a polished candidate must reach
MERGE_FLOOR = 1e-12  #: rad: candidates closer than this are always one mode
MERGE_FACTOR = 8.0  #: x the candidates' error estimates (their last Newton steps)
#: solutions of a pose sort by their trace, then their entries, each rounded to this (the
#: twin modes of symmetric geometries, at equal angles from R = I, in one fixed order)
SORT_QUANTUM = 1e-9
MAX_ROOTS = 32  #: roots of F kept per pose (F has at most 8; the rest is headroom)
MAX_CANDIDATES = 3 * MAX_ROOTS  #: a root gives 1 candidate, 3 where legs 2 and 3 are dependent
MAX_MODES = 16  #: distinct solutions returned per pose (columns of :class:`Solutions`)
_K = np.arange(1, 5, dtype=np.float64)


class Solutions(NamedTuple):
    """Solutions of :meth:`ClosureSolver.solve`, per pose by increasing rotation angle
    from R = I (ties in a fixed order of their entries), padded with NaN.

    ``rot`` (n, MAX_MODES, 3, 3); ``err`` (n, MAX_MODES) closure residuals; ``det_j``,
    ``det_k`` (n, MAX_MODES) the row-normalised determinants of J and K (0 at a
    singularity); ``regular`` (n, MAX_MODES): the solution counts
    (:func:`~spmkit.robots.closure.newton.is_regular`: no parallel singularity, no folded
    leg); ``count`` (n,) solutions per pose; ``degenerate`` (n,): F vanishes identically
    for that pose (a continuum of solutions).
    """

    rot: Array
    err: Array
    det_j: Array
    det_k: Array
    regular: NDArray[np.bool_]
    count: NDArray[np.int64]
    degenerate: NDArray[np.bool_]


class ClosureSolver:
    """All solutions R of ``w_i . R p_i = c_i`` for a fixed leg geometry.

    Parameters
    ----------
    platform_axes : ndarray, shape (3, 3)
        ``p_i`` (row i = leg i+1), unit, in the platform frame.
    closure : ndarray, shape (3,)
        ``c_i = cos(alpha2_i)``.
    base_axes : ndarray, shape (3, 3)
        ``u_i``, for the regularity of the solutions.
    """

    def __init__(self, platform_axes: Array, closure: Array, base_axes: Array) -> None:
        p = np.array(platform_axes, dtype=np.float64)
        c = np.array(closure, dtype=np.float64).reshape(3)
        u = np.array(base_axes, dtype=np.float64)
        p1 = p[0]
        n = np.cross(p1, p[1])
        if np.linalg.norm(n) < 1e-9:
            n = np.cross(p1, p[2])
        if np.linalg.norm(n) < 1e-9:
            n = np.cross(p1, np.eye(3)[int(np.argmin(np.abs(p1)))])
        n /= np.linalg.norm(n)
        frame = np.stack([p1, n, np.cross(p1, n)])  # rows: the platform-frame triad
        sa = float(np.sqrt(max(0.0, 1.0 - c[0] ** 2)))  # sin(alpha2_1) >= 0
        # offset: the roots of symmetric geometries (multiples of pi / 2^k) miss the grid
        grid = GRID_OFFSET + 2 * np.pi * np.arange(GRID) / GRID
        k = _K[:, None] * grid
        angles = 2 * np.pi * np.arange(N_SAMPLES) / N_SAMPLES
        multiples = 2 * np.pi * ((np.arange(5)[:, None] * np.arange(N_SAMPLES)) % N_SAMPLES
                                 ) / N_SAMPLES
        # the kernel's constants (writable C-contiguous arrays: one numba signature)
        self._constants = (
            p, c, u, frame, np.ascontiguousarray(p[1:] @ frame.T), sa, grid, np.cos(k),
            np.sin(k), np.stack([np.cos(angles), np.sin(angles)]),
            np.stack([np.cos(multiples), np.sin(multiples)]), _K ** np.arange(2, 7)[:, None])

    def solve(self, w: Array) -> Solutions:
        """All solutions for intermediate axes ``w`` (n, 3, 3), in chunks of ``CHUNK``
        poses, each in threads (:func:`~spmkit.robots.closure.parallel.threads`)."""
        parts = list(self.solve_blocks(w[lo:lo + CHUNK] for lo in range(0, len(w), CHUNK)))
        if len(parts) == 1:
            return parts[0]
        if not parts:
            return self._empty(0)
        return Solutions(*(np.concatenate(x) for x in zip(*parts, strict=True)))

    def solve_blocks(self, blocks: Iterable[Array]) -> Iterator[Solutions]:
        """:meth:`solve` of each block of intermediate axes (m, 3, 3) in turn, the next
        block solved (in threads) while the caller handles this one."""
        pending: Callable[[], Solutions] | None = None
        with ThreadPoolExecutor(threads()) as pool:
            for w in blocks:
                job = self._launch(pool, w)
                if pending is not None:
                    yield pending()
                pending = job
            if pending is not None:
                yield pending()

    @staticmethod
    def _empty(n: int) -> Solutions:
        return Solutions(np.empty((n, MAX_MODES, 3, 3)), np.empty((n, MAX_MODES)),
                         np.empty((n, MAX_MODES)), np.empty((n, MAX_MODES)),
                         np.empty((n, MAX_MODES), dtype=np.bool_),
                         np.empty(n, dtype=np.int64), np.empty(n, dtype=np.bool_))

    def _launch(self, pool: ThreadPoolExecutor, w: Array) -> Callable[[], Solutions]:
        """Start the kernel on ``w`` in the pool; returns the function that waits for it."""
        w = np.require(w, np.float64, ("C", "W"))  # one compiled signature for every array
        n = len(w)
        sol = self._empty(n)
        flags = np.empty(n, dtype=np.int64)
        out = (sol.rot, sol.err, sol.det_j, sol.det_k, sol.regular, sol.count, flags)
        jobs = [pool.submit(solve, w[a:b], *self._constants, *(x[a:b] for x in out))
                for a, b in block_edges(n)]

        def finish() -> Solutions:
            for job in jobs:
                job.result()
            if (flags == FLAG_OVERFLOW).any():  # NaN axes (a buffer never overflows)
                sol.count[flags == FLAG_OVERFLOW] = 0
            sol.degenerate[:] = flags == FLAG_DEGENERATE
            return sol

        return finish


@njit(cache=True, error_model="numpy", nogil=True)
def solve(w: Array, p: Array, c: Array, u: Array, frame: Array, pqr: Array, sa: float,
          grid: Array, gcos: Array, gsin: Array, samples: Array, dft: Array, powers: Array,
          rot_out: Array, err_out: Array, detj_out: Array, detk_out: Array,
          regular_out: NDArray[np.bool_], count: NDArray[np.int64],
          flags: NDArray[np.int64]) -> None:
    """Every solution of ``w_i . R p_i = c_i`` for each pose of ``w`` (n, 3, 3).

    The constants as :class:`ClosureSolver` holds them: ``p`` (3, 3), ``c`` (3,), ``u``
    (3, 3), the platform triad ``frame`` (3, 3), ``pqr`` (2, 3) p_2 and p_3 in it, ``sa``
    = sin(alpha2_1), the root grid (GRID,) and the tables ``gcos``/``gsin`` (4, GRID):
    cos/sin of k x there, and the DFT tables of
    :func:`~spmkit.robots.closure.elimination.fourier`.  Writes per pose ``count``
    solutions, by increasing rotation angle from R = I and NaN after the last, into
    ``rot_out`` (n, MAX_MODES, 3, 3), ``err_out``, ``detj_out``, ``detk_out``,
    ``regular_out`` (n, MAX_MODES), and ``flags`` (FLAG_DEGENERATE: a continuum;
    FLAG_OVERFLOW: NaN axes or a full buffer, no solution; else 0).
    """
    found = np.empty(MAX_ROOTS)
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
        wp = w[pose]
        kept = 0
        flag = fourier(wp, c, pqr, sa, samples, dft, powers, basis, g, abc, ab, bounds)
        if not flag:
            n = roots(ab, bounds, grid, gcos, gsin, found, stack, fg, v)
            if n >= 0:
                n = candidates(found, n, g, c, pqr, sa, abc, turns)
            if n < 0:
                flag = FLAG_OVERFLOW
            else:
                for j in range(n):
                    cerr[j], cstep[j] = _polish(wp, p, c, frame, sa, basis, turns[j], cq[j],
                                                crot[j], scratch, q2)
                kept = _distinct(cq, cerr, cstep, n, order)
                if kept > MAX_MODES:
                    flag, kept = FLAG_OVERFLOW, 0
        flags[pose], count[pose] = flag, kept
        _sort_modes(crot, order, kept)
        _write(pose, kept, order, crot, cerr, wp, p, u, rot_out, err_out, detj_out, detk_out,
               regular_out)


@njit(cache=True, error_model="numpy")
def _sort_modes(crot: Array, order: NDArray[np.int64], kept: int) -> None:
    """The first ``kept`` entries of ``order`` by :func:`_before` (insertion: few)."""
    for a in range(1, kept):
        j, at = order[a], a
        while at > 0 and _before(crot[j], crot[order[at - 1]]):
            order[at] = order[at - 1]
            at -= 1
        order[at] = j


@njit(cache=True, error_model="numpy")
def _write(pose: int, kept: int, order: NDArray[np.int64], crot: Array, cerr: Array,
           wp: Array, p: Array, u: Array, rot_out: Array, err_out: Array, detj_out: Array,
           detk_out: Array, regular_out: NDArray[np.bool_]) -> None:
    """Row ``pose`` of the outputs: the kept modes in ``order``, NaN after them."""
    for k in range(MAX_MODES):
        j = order[k] if k < kept else 0
        for a in range(3):
            for b in range(3):
                rot_out[pose, k, a, b] = crot[j, a, b] if k < kept else math.nan
        if k < kept:
            dj, dk = regularity(wp, crot[j], p, u)
            err_out[pose, k], detj_out[pose, k], detk_out[pose, k] = cerr[j], dj, dk
            regular_out[pose, k] = is_regular(cerr[j], dj, dk, CLOSURE_TOL)
        else:
            err_out[pose, k] = detj_out[pose, k] = detk_out[pose, k] = math.nan
            regular_out[pose, k] = False


@njit(cache=True, error_model="numpy")
def _before(a: Array, b: Array) -> bool:
    """Rotation a sorts before b: by decreasing trace (increasing angle from R = I),
    then by its entries, each rounded to ``SORT_QUANTUM``."""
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


@njit(cache=True, error_model="numpy")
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
    quaternion_of(m, q)
    err, _, step = newton(wp, q, p, c, 1, 0.0, rot)
    r2 = scratch[1]
    for more in (6, 40):
        if not err > 1e-14:
            break
        for j in range(4):
            q2[j] = q[j]
        e_, _, s_ = newton(wp, q2, p, c, more, 1e-15, r2)
        if e_ <= err:
            err, step = e_, s_
            for j in range(4):
                q[j] = q2[j]
            for a in range(3):
                for b in range(3):
                    rot[a, b] = r2[a, b]
    return err, step


@njit(cache=True, error_model="numpy")
def _distinct(cq: Array, cerr: Array, cstep: Array, n: int, order: NDArray[np.int64]) -> int:
    """The distinct assembly modes among n candidates: their indices first in
    ``order``, best first; returns their count.  A candidate (closure residual below
    CLOSURE_TOL) is dropped when a better one kept is within ``max(MERGE_FLOOR,
    MERGE_FACTOR (step_a + step_b))`` rad.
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
        close = False
        for b in range(out):
            if _angle(cq, ja, order[b]) <= max(MERGE_FLOOR, MERGE_FACTOR * (
                    _error(cstep[ja]) + _error(cstep[order[b]]))):
                close = True
                break
        if not close:
            order[out] = ja
            out += 1
    return out


@njit(cache=True, error_model="numpy")
def _error(step: float) -> float:
    """A candidate's error estimate: its last Newton step (1 rad where J is singular)."""
    return step if math.isfinite(step) else 1.0


@njit(cache=True, error_model="numpy")
def _angle(cq: Array, ja: int, jb: int) -> float:
    """The rotation angle between candidates ja and jb (rows of quaternions ``cq``), from
    the chord of their quaternions (accurate for small angles); pi past 1e-6 in |dot|."""
    dot = cq[ja, 0] * cq[jb, 0] + cq[ja, 1] * cq[jb, 1] + cq[ja, 2] * cq[jb, 2] \
        + cq[ja, 3] * cq[jb, 3]
    if not abs(dot) > 1.0 - 1e-6:
        return math.pi
    sd = 1.0 if dot > 0 else -1.0
    chord = 0.0
    for k in range(4):
        chord += (cq[ja, k] - sd * cq[jb, k]) ** 2
    return 4.0 * math.asin(min(math.sqrt(chord) / 2.0, 1.0))
