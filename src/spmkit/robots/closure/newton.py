"""The closure Newton and the regularity test: the only copies, compiled (numba).

The closure of a 3-RRR SPM: for every leg i, its intermediate axis ``w_i`` (base
frame), its platform axis ``p_i`` (platform frame, ``v_i = R p_i``) and
``c_i = cos(alpha2_i)``: ``w_i . R p_i = c_i``.  With ``R <- exp([d]x) R`` the
residual ``g`` changes by ``-J d`` (row i of J: ``w_i x v_i``, Eq. 7), so each
Newton step is ``d = J^-1 g`` (adjugate over det J), damped to at most
``MAX_STEP`` rad.

Every consumer (the all-solution FK, path continuation, ``refine_fk``, the
verification, calibration, the online tracker's kernels) polishes and accepts
solutions here, with :func:`is_regular` as the one test of a solution that
counts: closure residual within a tolerance, ``|det J|`` and ``|det K|``
(row-normalised, see :func:`regularity`) at least ``SINGULAR_TOL``.  The last
rejects every folded leg (``K_ii = (u_i x w_i) . v_i = 0``), among them the
Agile Eye's lock-ups ``v_i = +-u_i``, which close for any joint values.

The scalar functions are written without allocations so that other numba kernels
call them; :func:`newton_closure` runs them over a batch.  IEEE arithmetic
throughout (no fast-math): a host's fused multiply-adds cannot change a result.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..._numba import njit
from .parallel import run_in_blocks

__all__ = ["MAX_STEP", "SINGULAR_TOL", "is_regular", "newton", "newton_closure",
           "quaternion_of", "regularity"]

Array = NDArray[np.float64]

#: rad: the largest Newton step on the closure equations
MAX_STEP = 0.3
#: row-normalised ``|det J|`` or ``|det K|`` below this: a singular solution (not counted)
SINGULAR_TOL = 1e-10
#: raw ``|det J|`` at or below which Newton takes no step (J numerically singular)
STEP_DET_FLOOR = 1e-10


@njit(cache=True, error_model="numpy")
def leg(w: Array, p: Array, c: Array, i: int, r00: float, r01: float, r02: float,
        r10: float, r11: float, r12: float, r20: float, r21: float, r22: float
        ) -> tuple[float, float, float, float]:
    """Leg i's closure residual ``w_i . v_i - c_i`` and Jacobian row ``w_i x v_i``
    (``v_i = R p_i``, R given by its entries; ``w`` (3, 3), ``p`` (3, 3), ``c`` (3,))."""
    v0 = r00 * p[i, 0] + r01 * p[i, 1] + r02 * p[i, 2]
    v1 = r10 * p[i, 0] + r11 * p[i, 1] + r12 * p[i, 2]
    v2 = r20 * p[i, 0] + r21 * p[i, 1] + r22 * p[i, 2]
    w0, w1, w2 = w[i, 0], w[i, 1], w[i, 2]
    return (w0 * v0 + w1 * v1 + w2 * v2 - c[i], w1 * v2 - w2 * v1, w2 * v0 - w0 * v2,
            w0 * v1 - w1 * v0)


@njit(cache=True, error_model="numpy")
def newton(w: Array, q: Array, p: Array, c: Array, iterations: int, tol: float,
           rot: Array) -> tuple[float, float, float]:
    """Damped Newton steps on ``w_i . R p_i = c_i`` from the unit quaternion ``q`` (4,)
    [x, y, z, w], in place.

    Stops when the largest residual is at most ``tol`` or after ``iterations``
    steps (0: evaluate only).  ``rot`` (3, 3) receives the rotation.  Returns the
    largest residual, the raw ``det J`` and the norm of the Newton step ``|J^-1 g|``
    at the returned rotation (an estimate of its error; inf where J is singular).
    """
    err = det = norm = 0.0
    x, y, z, s = q[0], q[1], q[2], q[3]
    for step in range(max(0, iterations) + 1):
        r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - z * s), 2 * (x * z + y * s)
        r10, r11, r12 = 2 * (x * y + z * s), 1 - 2 * (x * x + z * z), 2 * (y * z - x * s)
        r20, r21, r22 = 2 * (x * z - y * s), 2 * (y * z + x * s), 1 - 2 * (x * x + y * y)
        g0, a0, a1, a2 = leg(w, p, c, 0, r00, r01, r02, r10, r11, r12, r20, r21, r22)
        g1, b0, b1, b2 = leg(w, p, c, 1, r00, r01, r02, r10, r11, r12, r20, r21, r22)
        g2, c0, c1, c2 = leg(w, p, c, 2, r00, r01, r02, r10, r11, r12, r20, r21, r22)
        err = max(abs(g0), abs(g1), abs(g2))
        if not err == err:  # NaN axes
            err = math.inf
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
        # (no step where J is numerically singular: the rotation stays)
        if step == iterations or err <= tol or not abs(det) > STEP_DET_FLOOR:
            rot[0, 0], rot[0, 1], rot[0, 2] = r00, r01, r02
            rot[1, 0], rot[1, 1], rot[1, 2] = r10, r11, r12
            rot[2, 0], rot[2, 1], rot[2, 2] = r20, r21, r22
            break
        scale = min(1.0, MAX_STEP / norm) if norm > 0 else 0.0
        x, y, z, s = _compose(d0 * scale, d1 * scale, d2 * scale, x, y, z, s)
    q[0], q[1], q[2], q[3] = x, y, z, s
    return err, det, norm


@njit(cache=True, error_model="numpy")
def _compose(d0: float, d1: float, d2: float, x: float, y: float, z: float, s: float
             ) -> tuple[float, float, float, float]:
    """The quaternion of ``exp([d]x) R`` (R's quaternion x, y, z, s), renormalised."""
    angle = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    half = 0.5 * angle
    if angle > 1e-3:
        k, dw = math.sin(half) / angle, math.cos(half)
    else:  # their series, to rounding (the next terms are below 1e-20)
        h2 = half * half
        k = 0.5 * (1.0 - h2 / 6.0 * (1.0 - h2 / 20.0))
        dw = 1.0 - h2 / 2.0 * (1.0 - h2 / 12.0)
    dx, dy, dz = k * d0, k * d1, k * d2
    nx = dw * x + dx * s + dy * z - dz * y
    ny = dw * y - dx * z + dy * s + dz * x
    nz = dw * z + dx * y - dy * x + dz * s
    ns = dw * s - dx * x - dy * y - dz * z
    size = math.sqrt(nx * nx + ny * ny + nz * nz + ns * ns)
    return nx / size, ny / size, nz / size, ns / size


@njit(cache=True, error_model="numpy")
def regularity(w: Array, rot: Array, p: Array, u: Array) -> tuple[float, float]:
    """Row-normalised ``det J`` and ``det K`` of a configuration, each in [-1, 1], 0 at a
    singularity.

    Row i of J is ``w_i x v_i`` (normalised); ``K_ii = (u_i x w_i) . v_i``, normalised
    by ``|u_i x w_i| |v_i|`` (0 for a folded or stretched leg).  ``w`` (3, 3)
    intermediate axes, ``rot`` (3, 3) the platform rotation, ``p`` (3, 3) platform
    axes in the platform frame, ``u`` (3, 3) base axes (rows: legs).
    """
    a0, a1, a2, ka = _leg_regularity(w, rot, p, u, 0)
    b0, b1, b2, kb = _leg_regularity(w, rot, p, u, 1)
    c0, c1, c2, kc = _leg_regularity(w, rot, p, u, 2)
    det_j = a0 * (b1 * c2 - b2 * c1) + a1 * (b2 * c0 - b0 * c2) + a2 * (b0 * c1 - b1 * c0)
    return det_j, ka * kb * kc


@njit(cache=True, error_model="numpy")
def _leg_regularity(w: Array, rot: Array, p: Array, u: Array, i: int
                    ) -> tuple[float, float, float, float]:
    """Leg i's unit row of J, ``(w_i x v_i) / |w_i x v_i|`` (0 if it vanishes), and its
    normalised ``K_ii`` (see :func:`regularity`)."""
    v0 = rot[0, 0] * p[i, 0] + rot[0, 1] * p[i, 1] + rot[0, 2] * p[i, 2]
    v1 = rot[1, 0] * p[i, 0] + rot[1, 1] * p[i, 1] + rot[1, 2] * p[i, 2]
    v2 = rot[2, 0] * p[i, 0] + rot[2, 1] * p[i, 1] + rot[2, 2] * p[i, 2]
    w0, w1, w2 = w[i, 0], w[i, 1], w[i, 2]
    j0, j1, j2 = w1 * v2 - w2 * v1, w2 * v0 - w0 * v2, w0 * v1 - w1 * v0
    size = math.sqrt(j0 * j0 + j1 * j1 + j2 * j2)
    inv = 1.0 / size if size > 0 else 0.0
    uw0 = u[i, 1] * w2 - u[i, 2] * w1
    uw1 = u[i, 2] * w0 - u[i, 0] * w2
    uw2 = u[i, 0] * w1 - u[i, 1] * w0
    kk = uw0 * v0 + uw1 * v1 + uw2 * v2
    norm = math.sqrt((uw0 * uw0 + uw1 * uw1 + uw2 * uw2) * (v0 * v0 + v1 * v1 + v2 * v2))
    return j0 * inv, j1 * inv, j2 * inv, (kk / norm if norm > 0 else 0.0)


@njit(cache=True, error_model="numpy")
def is_regular(err: float, det_j: float, det_k: float, tol: float) -> bool:
    """A closure solution that counts: residual at most ``tol``, and the row-normalised
    determinants of J and K (:func:`regularity`) at least ``SINGULAR_TOL`` in size (no
    parallel singularity, no folded leg)."""
    return err <= tol and abs(det_j) >= SINGULAR_TOL and abs(det_k) >= SINGULAR_TOL


@njit(cache=True, error_model="numpy")
def quaternion_of(m: Array, q: Array) -> None:
    """Unit quaternion [x, y, z, w] (into ``q`` (4,)) of the rotation matrix m (Shepperd)."""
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
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for j in range(4):
        q[j] /= norm


@njit(cache=True, error_model="numpy", nogil=True)
def _newton_block(w: Array, q: Array, p: Array, c: Array, u: Array, iterations: int,
                  tol: float, accept: float, rot: Array, err: Array, det_j: Array,
                  det_k: Array, step: Array, ok: NDArray[np.bool_]) -> None:
    """:func:`newton` and :func:`regularity` of every pose of a block (outputs in place)."""
    for k in range(w.shape[0]):
        e, _, s = newton(w[k], q[k], p, c, iterations, tol, rot[k])
        dj, dk = regularity(w[k], rot[k], p, u)
        err[k], det_j[k], det_k[k], step[k] = e, dj, dk, s
        ok[k] = is_regular(e, dj, dk, accept)


def newton_closure(w: Array, q: Array, p: Array, c: Array, u: Array, iterations: int,
                   tol: float, accept: float | None = None) -> dict[str, Array]:
    """:func:`newton` from every quaternion of a batch, and :func:`is_regular` of the result.

    Parameters
    ----------
    w : ndarray, shape (..., 3, 3)
        Intermediate axes (row i: leg i+1), base frame.
    q : ndarray, shape (..., 4)
        Start quaternions [x, y, z, w] (broadcast against ``w``'s batch).
    p, u : ndarray, shape (3, 3)
        Platform axes (platform frame) and base axes.
    c : ndarray, shape (3,)
        ``cos(alpha2_i)``.
    iterations : int
        Newton steps at most (0: evaluate the start).
    tol : float
        Residual at which a pose stops.
    accept : float, optional
        The residual :func:`is_regular` accepts (default ``max(tol, 1e-12)``).

    Returns
    -------
    dict
        ``rot`` (..., 3, 3), ``quat`` (..., 4), ``err`` (largest residual), ``det_j``,
        ``det_k`` (row-normalised), ``step`` (the last Newton step's norm) and
        ``ok`` (:func:`is_regular`), each (...).
    """
    w = np.asarray(w, dtype=np.float64)
    batch = np.broadcast_shapes(w.shape[:-2], np.shape(q)[:-1])
    wf = np.ascontiguousarray(np.broadcast_to(w, batch + (3, 3))).reshape(-1, 3, 3)
    quat = np.array(np.broadcast_to(q, batch + (4,)), dtype=np.float64).reshape(-1, 4)
    n = len(wf)
    out = {"rot": np.empty((n, 3, 3)), "err": np.empty(n), "det_j": np.empty(n),
           "det_k": np.empty(n), "step": np.empty(n), "ok": np.empty(n, dtype=np.bool_)}
    consts = (np.ascontiguousarray(p, dtype=np.float64),
              np.ascontiguousarray(c, dtype=np.float64),
              np.ascontiguousarray(u, dtype=np.float64))
    limit = float(max(tol, 1e-12) if accept is None else accept)
    keys = ("rot", "err", "det_j", "det_k", "step", "ok")

    def block(a: int, b: int) -> None:
        _newton_block(wf[a:b], quat[a:b], *consts, int(iterations), float(tol), limit,
                      *(out[k][a:b] for k in keys))

    run_in_blocks(block, n)
    out["quat"] = quat
    return {k: v.reshape(batch + v.shape[1:]) for k, v in out.items()}
