"""Compiled KCI of configurations (numba): the tracker's and the planner's one kernel, with
the ZYX rotation matrix every compiled loop reads (euler_rows, euler_matrices).

``kci_rows`` is :meth:`~spmkit.robots.base.SphericalManipulator.kci_from_joints` with
``method="jacobi"``: per configuration the rows ``(w_i x v_i) / ((w_i x v_i) . u_i)``
of ``K^-1 J`` and the ratio of their extreme singular values by one-sided Jacobi
rotations (accurate to rounding, 0 where a row of K vanishes).  Conventions: joint axes
``w_i(theta_i) = a_i + b_i cos(theta_i) + c_i sin(theta_i)``, platform axes
``v_i = R p_i``; ZYX Euler angles.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .._numba import njit

__all__ = ["euler_matrices", "euler_rows", "joint_axes", "kci_of", "kci_rows", "singular_ratio"]

Array = NDArray[np.float64]


@njit(cache=True)
def euler_rows(phi: float, theta: float, psi: float):  # type: ignore[no-untyped-def]
    """The rows (three 3-tuples) of R = Rz(phi) Ry(theta) Rx(psi) (ZYX Euler angles)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return ((cf * ct, cf * st * sp - sf * cp, cf * st * cp + sf * sp),
            (sf * ct, sf * st * sp + cf * cp, sf * st * cp - cf * sp),
            (-st, ct * sp, ct * cp))


@njit(cache=True)
def euler_matrices(euler: Array) -> Array:
    """Rotation matrices (N, 3, 3) of ZYX Euler angles (N, 3): R = Rz Ry Rx."""
    n = euler.shape[0]
    out = np.empty((n, 3, 3))
    for k in range(n):
        r = euler_rows(euler[k, 0], euler[k, 1], euler[k, 2])
        for i in range(3):
            out[k, i, 0], out[k, i, 1], out[k, i, 2] = r[i][0], r[i][1], r[i][2]
    return out


@njit(cache=True)
def joint_axes(theta: Array, a: Array, b: Array, c: Array, w: Array) -> None:
    """``w_i = a_i + b_i cos(theta_i) + c_i sin(theta_i)`` (rows of ``w`` (3, 3))."""
    for i in range(3):
        ci, si = math.cos(theta[i]), math.sin(theta[i])
        for j in range(3):
            w[i, j] = a[i, j] + b[i, j] * ci + c[i, j] * si


@njit(cache=True)
def kci_of(w: Array, rot: Array, p: Array, u: Array, amat: Array) -> float:
    """1/cond2(K^-1 J) of a configuration: the singular values of A, rows ``(w_i x v_i) /
    ((w_i x v_i) . u_i)`` (0 where a row of K vanishes); ``amat`` (3, 3) work space."""
    for i in range(3):
        v0 = rot[0, 0] * p[i, 0] + rot[0, 1] * p[i, 1] + rot[0, 2] * p[i, 2]
        v1 = rot[1, 0] * p[i, 0] + rot[1, 1] * p[i, 1] + rot[1, 2] * p[i, 2]
        v2 = rot[2, 0] * p[i, 0] + rot[2, 1] * p[i, 1] + rot[2, 2] * p[i, 2]
        j0 = w[i, 1] * v2 - w[i, 2] * v1
        j1 = w[i, 2] * v0 - w[i, 0] * v2
        j2 = w[i, 0] * v1 - w[i, 1] * v0
        kk = j0 * u[i, 0] + j1 * u[i, 1] + j2 * u[i, 2]
        if kk == 0.0:
            return 0.0
        amat[i, 0], amat[i, 1], amat[i, 2] = j0 / kk, j1 / kk, j2 / kk
    return singular_ratio(amat)


@njit(cache=True)
def singular_ratio(m: Array) -> float:
    """sigma_min / sigma_max of a 3 x 3 matrix (modified in place), by one-sided Jacobi
    rotations of its columns (accurate to rounding)."""
    for _ in range(30):
        off = 0.0
        for i, j in ((0, 1), (0, 2), (1, 2)):
            alpha = m[0, i] * m[0, i] + m[1, i] * m[1, i] + m[2, i] * m[2, i]
            beta = m[0, j] * m[0, j] + m[1, j] * m[1, j] + m[2, j] * m[2, j]
            gamma = m[0, i] * m[0, j] + m[1, i] * m[1, j] + m[2, i] * m[2, j]
            if gamma == 0.0 or abs(gamma) <= 1e-17 * math.sqrt(alpha * beta):
                continue
            off = max(off, abs(gamma) / math.sqrt(alpha * beta))
            zeta = (beta - alpha) / (2.0 * gamma)
            t = (1.0 if zeta >= 0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
            c = 1.0 / math.sqrt(1.0 + t * t)
            s = c * t
            for r in range(3):
                a_ri, a_rj = m[r, i], m[r, j]
                m[r, i] = c * a_ri - s * a_rj
                m[r, j] = s * a_ri + c * a_rj
        if off <= 1e-16:
            break
    lo, hi = np.inf, 0.0
    for j in range(3):
        n = math.sqrt(m[0, j] * m[0, j] + m[1, j] * m[1, j] + m[2, j] * m[2, j])
        lo, hi = min(lo, n), max(hi, n)
    return lo / hi if hi > 0 else 0.0


@njit(cache=True)
def kci_rows(theta: Array, euler: Array, a: Array, b: Array, c: Array, p: Array,
             u: Array) -> Array:
    """KCI (n,) of configurations given by joint readings and poses (n, 3) each: the
    leg contract's joint terms ``a, b, c`` (3, 3) each, platform axes ``p`` and base
    axes ``u`` (3, 3)."""
    n = theta.shape[0]
    out = np.empty(n)
    rots = euler_matrices(euler)
    w, amat = np.empty((3, 3)), np.empty((3, 3))
    for k in range(n):
        joint_axes(theta[k], a, b, c, w)
        out[k] = kci_of(w, rots[k], p, u, amat)
    return out
