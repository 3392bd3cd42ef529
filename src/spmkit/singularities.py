"""Jacobians, singularity classification and conditioning of 3-RRR SPMs.

All functions work on *leg vectors*: arrays ``u, v, w`` of shape (..., 3, 3)
whose row ``i`` is the unit axis of the base joint, platform joint and
intermediate joint of leg ``i+1``, in the base frame.

Velocity relation (paper Eq. 7, sign of Eq. 6 corrected, see
``docs/method.md``)::

    J @ omega = K @ theta_dot,   J[i] = (w_i x v_i)^T,   K = diag((w_i x v_i) . u_i)

with ``omega`` the platform angular velocity in the base frame.  Type I
singularity: det K = 0; type II: det J = 0; type III: both.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ._validation import as_array, check_choice, check_number
from .errors import InvalidInputError

__all__ = [
    "SingularityType",
    "jacobians_from_legs",
    "kci_from_jacobians",
    "kci_of_matrix",
    "normalized_determinants",
    "singularity_type_from_jacobians",
]

Array = NDArray[np.float64]
KCIMatrix = Literal["K^-1 J", "J"]
KCINorm = Literal["2", "frobenius"]
KCIMethod = Literal["svd", "closed-form"]


class SingularityType(IntEnum):
    """Singularity classes of the paper (Sec. 5), usable as bit flags."""

    NONE = 0
    I = 1
    II = 2  # det J = 0 (the vectors w_i x v_i coplanar)
    III = 3  # both at once


def _pair(J: Array, K: Array) -> tuple[Array, Array]:
    """Validated Jacobians (..., 3, 3) each, of broadcastable shapes."""
    J, K = as_array(J, "J", (3, 3), finite=False), as_array(K, "K", (3, 3), finite=False)
    try:
        np.broadcast_shapes(J.shape, K.shape)
    except ValueError:
        raise InvalidInputError(f"J {J.shape} and K {K.shape} do not broadcast") from None
    return J, K


def jacobians_from_legs(u: Array, v: Array, w: Array) -> tuple[Array, Array]:
    """Jacobians J and K of Eq. (7) from leg vectors.

    Parameters
    ----------
    u, v, w : ndarray, shape (..., 3, 3)
        Rows are the base, platform and intermediate joint axes of legs 1..3.

    Returns
    -------
    J, K : ndarray, shape (..., 3, 3)
        ``J[..., i, :] = w_i x v_i`` and ``K = diag((w_i x v_i) . u_i)``.
    """
    u, v, w = (as_array(x, n, (3, 3), finite=False) for x, n in ((u, "u"), (v, "v"), (w, "w")))
    try:
        wxv = np.cross(w, v)
        k = np.einsum("...ij,...ij->...i", wxv, u)
    except ValueError:
        raise InvalidInputError(f"u {u.shape}, v {v.shape} and w {w.shape} do not "
                                "broadcast") from None
    K = np.zeros(k.shape + (3,))
    idx = np.arange(3)
    K[..., idx, idx] = k
    return wxv, K


def normalized_determinants(J: Array, K: Array) -> tuple[Array, Array]:
    """det J and det K with every row scaled by ``|w_i x v_i|`` (dimensionless, in [-1, 1]).

    Parameters
    ----------
    J, K : ndarray, shape (..., 3, 3)
        The Jacobians of Eq. (7).

    Returns
    -------
    det_J, det_K : ndarray, each shape (...)
    """
    J, K = _pair(J, K)
    norms = np.linalg.norm(J, axis=-1)
    safe = np.where(norms > 0, norms, 1.0)
    det_j = np.linalg.det(J / safe[..., None]) * (norms > 0).all(axis=-1)
    det_k = np.prod(np.diagonal(K, axis1=-2, axis2=-1) / safe, axis=-1)
    return det_j, det_k


def singularity_type_from_jacobians(J: Array, K: Array, tol: float = 1e-9) -> NDArray[np.int64]:
    """Classify configurations as :class:`SingularityType` values.

    Parameters
    ----------
    J, K : ndarray, shape (..., 3, 3)
        The Jacobians of Eq. (7).
    tol : float
        Bound on the normalized determinants of :func:`normalized_determinants`.

    Returns
    -------
    ndarray of int, shape (...)
        0 none, 1 type I (det K = 0), 2 type II (det J = 0), 3 type III (both).
    """
    tol = check_number(tol, "tol", nonneg=True)
    det_j, det_k = normalized_determinants(J, K)
    return (np.abs(det_k) <= tol).astype(np.int64) + 2 * (np.abs(det_j) <= tol).astype(np.int64)


def _gram_extremes(a: Array) -> tuple[Array, Array]:
    """Largest and smallest eigenvalues (...,) of ``a a^T`` for a (..., 3, 3), closed form.

    The largest by the trigonometric solution of the characteristic cubic (Smith,
    1961); the smallest from the two others' sum ``tr - lambda_max`` and product
    ``det(a)^2 / lambda_max`` (the stable root of their quadratic), so it keeps its
    relative accuracy where the small singular values coincide (the cubic alone
    loses half the digits where two roots merge). Vectorised on contiguous
    component arrays.
    """
    shape = a.shape[:-2]
    flat = np.ascontiguousarray(a.reshape(-1, 9).T)
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = flat
    det_a = a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) \
        + a02 * (a10 * a21 - a11 * a20)
    g00 = a00 * a00 + a01 * a01 + a02 * a02
    g11 = a10 * a10 + a11 * a11 + a12 * a12
    g22 = a20 * a20 + a21 * a21 + a22 * a22
    g01 = a00 * a10 + a01 * a11 + a02 * a12
    g02 = a00 * a20 + a01 * a21 + a02 * a22
    g12 = a10 * a20 + a11 * a21 + a12 * a22
    trace = g00 + g11 + g22
    q = trace / 3.0
    d0, d1, d2 = g00 - q, g11 - q, g22 - q
    p = np.sqrt((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * (g01 * g01 + g02 * g02 + g12 * g12))
                / 6.0)
    inv = 1.0 / np.where(p > 0, p, 1.0)
    # det((G - q I) / p) / 2, in [-1, 1]
    det = (d0 * (d1 * d2 - g12 * g12) - g01 * (g01 * d2 - g12 * g02)
           + g02 * (g01 * g12 - d1 * g02)) * (0.5 * inv * inv * inv)
    big = q + 2.0 * p * np.cos(np.arccos(np.clip(det, -1.0, 1.0)) / 3.0)
    safe = np.where(big > 0, big, 1.0)
    rest = np.maximum(trace - big, 0.0)  # the two other eigenvalues: sum and product
    prod = np.maximum(det_a * det_a / safe, 0.0)
    root = rest + np.sqrt(np.maximum(rest * rest - 4.0 * prod, 0.0))
    small = np.where(root > 0, 2.0 * prod / np.where(root > 0, root, 1.0), 0.0)
    return big.reshape(shape), np.minimum(small, big).reshape(shape)


def kci_from_jacobians(
    J: Array, K: Array, matrix: KCIMatrix = "K^-1 J", norm: KCINorm = "2",
    method: KCIMethod = "svd",
) -> Array:
    """Kinematic conditioning index, the inverse condition number, in [0, 1].

    Parameters
    ----------
    J, K : ndarray, shape (..., 3, 3)
    matrix : {"K^-1 J", "J"}
        The matrix whose conditioning is measured.  ``K^-1 J`` (default) is the
        dimensionless input-output Jacobian of SPMs.
    norm : {"2", "frobenius"}
        ``"2"``: sigma_min / sigma_max.  ``"frobenius"``: the weighted
        Frobenius norm of Gosselin and Angeles, ``||A|| = sqrt(tr(A A^T) / 3)``,
        giving ``KCI = 3 / sqrt(sum(sigma^2) sum(sigma^-2))``; both equal 1 only
        at isotropy.  A singular matrix has KCI 0.
    method : {"svd", "closed-form"}
        ``"svd"``: batched LAPACK SVD (exact to rounding).  ``"closed-form"`` (2-norm
        only): the extreme eigenvalues of the 3x3 Gram matrix by the trigonometric
        formula, faster, with an absolute error below 1e-7 (about 1e-8 where
        singular values coincide; 1e-13 measured over 2e5 random Agile Eye poses,
        see the tests); the planner's screen uses it, its verification the SVD.

    Returns
    -------
    ndarray, shape (...)
    """
    check_choice(matrix, "matrix", ("K^-1 J", "J"))
    check_choice(norm, "norm", ("2", "frobenius"))
    check_choice(method, "method", ("svd", "closed-form"))
    J, K = _pair(J, K)
    if matrix == "K^-1 J":
        k = np.diagonal(K, axis1=-2, axis2=-1)
        ok = (k != 0).all(axis=-1)
        a = J / np.where(k != 0, k, 1.0)[..., None]
    elif matrix == "J":
        ok = np.ones(J.shape[:-2], dtype=bool)
        a = J
    return np.where(ok, kci_of_matrix(a, norm, method), 0.0)


def kci_of_matrix(a: Array, norm: KCINorm = "2", method: KCIMethod = "svd") -> Array:
    """Inverse condition number of 3 x 3 matrices, in [0, 1] (0 if singular).

    Parameters
    ----------
    a : ndarray, shape (..., 3, 3)
        The matrices (NaN matrices give NaN).
    norm : {"2", "frobenius"}
        As in :func:`kci_from_jacobians`.
    method : {"svd", "closed-form"}
        As in :func:`kci_from_jacobians`.

    Returns
    -------
    ndarray, shape (...)
    """
    check_choice(norm, "norm", ("2", "frobenius"))
    check_choice(method, "method", ("svd", "closed-form"))
    a = as_array(a, "a", (3, 3), finite=False)
    finite = np.isfinite(a).all(axis=(-2, -1))
    if not finite.all():  # NaN matrices (unreachable poses) give NaN, the rest as usual
        out = np.full(a.shape[:-2], np.nan)
        out[finite] = kci_of_matrix(a[finite], norm, method)
        return out
    if method == "closed-form":
        if norm != "2":
            raise InvalidInputError("method='closed-form' computes the 2-norm KCI only")
        big, small = _gram_extremes(a)
        out = np.sqrt(np.where(big > 0, small / np.where(big > 0, big, 1.0), 0.0))
        return np.minimum(out, 1.0)
    s = np.linalg.svd(a, compute_uv=False)
    smax, smin = s[..., 0], s[..., -1]
    if norm == "2":
        out = np.where(smax > 0, smin / np.where(smax > 0, smax, 1.0), 0.0)
    else:  # "frobenius"
        ratio = np.where(s > 0, smin[..., None] / np.where(s > 0, s, 1.0), 1.0)
        denom = np.sqrt(np.sum(s**2, axis=-1) * np.sum(ratio**2, axis=-1))
        out = np.where(denom > 0, 3.0 * smin / np.where(denom > 0, denom, 1.0), 0.0)
    return out
