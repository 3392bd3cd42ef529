"""Rotation helpers in the ZYX intrinsic Euler convention used throughout spmkit.

Convention: an orientation is ``euler = [phi, theta, psi]`` (radians) with
``R = Rz(phi) @ Ry(theta) @ Rx(psi)`` -- identical to
``scipy.spatial.transform.Rotation.from_euler("ZYX", [phi, theta, psi])``.

scipy's ``Rotation`` is the reference these closed forms are tested against.
They exist because the kinematics hot path needs them much faster than a
``Rotation`` object is built (about 17 us for one pose and 1.1 s for 10^6 poses
with scipy 1.17 on the reference machine, against the 20 us single-pose and
5e6 poses/s targets of the kinematics), and over arbitrary leading batch
dimensions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import as_array
from .errors import InvalidInputError

__all__ = [
    "axis_angle_matrix",
    "cross",
    "euler_to_matrix",
    "euler_to_quaternion",
    "geodesic_distance",
    "matrix_geodesic_distance",
    "matrix_to_euler",
    "quaternion_to_matrix",
    "rotvec_compose",
    "symmetry_frame",
    "tilt_torsion",
    "tilt_torsion_matrix",
    "wrap_angle",
    "wrap_half_angle",
]

Array = NDArray[np.float64]
_TWO_PI = 2.0 * np.pi


def wrap_angle(x: ArrayLike) -> Array:
    """Wrap angles to the half-open interval (-pi, pi].

    Parameters
    ----------
    x : array_like, any shape
        Angles in radians.

    Returns
    -------
    ndarray, same shape as ``x``
    """
    x = as_array(x, "x", finite=False)
    y = x - _TWO_PI * np.round(x * (1.0 / _TWO_PI))  # in [-pi, pi], 2.5x faster than np.mod
    y = np.where(y <= -np.pi, y + _TWO_PI, y)  # half-open: -pi becomes pi
    return np.where(y > np.pi, y - _TWO_PI, y)


def wrap_half_angle(x: ArrayLike) -> Array:
    """Wrap angles modulo pi to the half-open interval (-pi/2, pi/2].

    Parameters
    ----------
    x : array_like
        Angles (rad), any shape.

    Returns
    -------
    ndarray
        The same shape, in (-pi/2, pi/2].
    """
    x = as_array(x, "x", finite=False)
    return 0.5 * np.pi - np.mod(0.5 * np.pi - x, np.pi)


def euler_to_matrix(euler: ArrayLike) -> Array:
    """Rotation matrices of ZYX intrinsic Euler angles.

    Parameters
    ----------
    euler : array_like, shape (..., 3)
        ``[phi, theta, psi]`` in radians; ``R = Rz(phi) Ry(theta) Rx(psi)``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    e = as_array(euler, "euler", (3,), finite=False)
    cf, sf = np.cos(e[..., 0]), np.sin(e[..., 0])
    ct, st = np.cos(e[..., 1]), np.sin(e[..., 1])
    cp, sp = np.cos(e[..., 2]), np.sin(e[..., 2])
    out = np.empty(e.shape[:-1] + (3, 3))
    out[..., 0, 0] = cf * ct
    out[..., 0, 1] = cf * st * sp - sf * cp
    out[..., 0, 2] = cf * st * cp + sf * sp
    out[..., 1, 0] = sf * ct
    out[..., 1, 1] = sf * st * sp + cf * cp
    out[..., 1, 2] = sf * st * cp - cf * sp
    out[..., 2, 0] = -st
    out[..., 2, 1] = ct * sp
    out[..., 2, 2] = ct * cp
    return out


def matrix_to_euler(matrix: ArrayLike) -> Array:
    """ZYX intrinsic Euler angles of rotation matrices.

    Parameters
    ----------
    matrix : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
        ``[phi, theta, psi]`` with phi, psi in (-pi, pi] and theta in
        [-pi/2, pi/2].  At gimbal lock (cos(theta) = 0) only phi -/+ psi is
        defined; psi is then set to 0, as scipy does.
    """
    m = as_array(matrix, "matrix", (3, 3), finite=False)
    r11, r21, r31 = m[..., 0, 0], m[..., 1, 0], m[..., 2, 0]
    ct = np.hypot(r11, r21)
    theta = np.arctan2(-r31, ct)
    lock = ct < 1e-12
    phi = np.where(lock, np.arctan2(-m[..., 0, 1], m[..., 1, 1]), np.arctan2(r21, r11))
    psi = np.where(lock, 0.0, np.arctan2(m[..., 2, 1], m[..., 2, 2]))
    return np.stack([wrap_angle(phi), theta, wrap_angle(psi)], axis=-1)


def matrix_geodesic_distance(a: ArrayLike, b: ArrayLike) -> Array:
    """Angle (rad, in [0, pi]) of the relative rotation ``a^T b``; broadcasts.

    Uses ``atan2(|axis|, cos)`` of the relative rotation, accurate near 0 and pi.

    Parameters
    ----------
    a, b : array_like, shape (..., 3, 3)
        Rotation matrices (broadcast against each other).

    Returns
    -------
    ndarray, shape (...)
        The geodesic distance in SO(3).
    """
    a, b = as_array(a, "a", (3, 3), finite=False), as_array(b, "b", (3, 3), finite=False)
    try:
        m = np.swapaxes(a, -1, -2) @ b
    except ValueError:
        raise InvalidInputError(f"a {a.shape} and b {b.shape} do not broadcast") from None
    sin_vec = 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]],
        axis=-1,
    )
    cos = 0.5 * (np.trace(m, axis1=-2, axis2=-1) - 1.0)
    return np.arctan2(np.linalg.norm(sin_vec, axis=-1), cos)


def geodesic_distance(euler_a: ArrayLike, euler_b: ArrayLike) -> Array:
    """Geodesic (rotation-angle) distance between ZYX Euler poses, in radians.

    Parameters
    ----------
    euler_a, euler_b : array_like, shape (..., 3), broadcastable

    Returns
    -------
    ndarray, shape (...)
        Values in [0, pi].
    """
    return matrix_geodesic_distance(euler_to_matrix(euler_a), euler_to_matrix(euler_b))


def axis_angle_matrix(axis: ArrayLike, angle: ArrayLike) -> Array:
    """Rotation matrices about a unit axis by an angle (Rodrigues' formula).

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Unit rotation axes.
    angle : array_like, shape (...)
        Angles (rad), right-handed about ``axis``; broadcast against it.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    k = as_array(axis, "axis", (3,), finite=False)
    a = as_array(angle, "angle", finite=False)[..., None, None]
    kx = np.zeros(np.broadcast_shapes(k.shape[:-1], a.shape[:-2]) + (3, 3))
    kx[..., 0, 1], kx[..., 0, 2] = -k[..., 2], k[..., 1]
    kx[..., 1, 0], kx[..., 1, 2] = k[..., 2], -k[..., 0]
    kx[..., 2, 0], kx[..., 2, 1] = -k[..., 1], k[..., 0]
    return np.eye(3) + np.sin(a) * kx + (1.0 - np.cos(a)) * (kx @ kx)


def cross(a: ArrayLike, b: ArrayLike) -> Array:
    """Cross product over the last axis (size 3), component-wise (faster than ``np.cross``).

    Parameters
    ----------
    a, b : array_like, shape (..., 3)
        Vectors (broadcast against each other).

    Returns
    -------
    ndarray, shape (..., 3)
    """
    a = as_array(a, "a", (3,), finite=False)
    b = as_array(b, "b", (3,), finite=False)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    for k, c in enumerate(cross_components([a[..., i] for i in range(3)],
                                           [b[..., i] for i in range(3)])):
        out[..., k] = c
    return out


def cross_components(a: list[Array], b: list[Array]) -> list[Array]:
    """Cross product of vectors given as lists of 3 component arrays (structure of arrays)."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def euler_to_quaternion(euler: ArrayLike) -> Array:
    """Unit quaternions ``[x, y, z, w]`` (scalar last, as scipy) of ZYX Euler angles.

    Parameters
    ----------
    euler : array_like, shape (..., 3)
        ZYX intrinsic Euler angles ``[phi, theta, psi]`` (rad).

    Returns
    -------
    ndarray, shape (..., 4)
        ``[x, y, z, w]``; the sign is the one of the closed form (``q`` and ``-q``
        are the same rotation).
    """
    e = 0.5 * as_array(euler, "euler", (3,), finite=False)
    cf, sf = np.cos(e[..., 0]), np.sin(e[..., 0])
    ct, st = np.cos(e[..., 1]), np.sin(e[..., 1])
    cp, sp = np.cos(e[..., 2]), np.sin(e[..., 2])
    return np.stack([cf * ct * sp - sf * st * cp, cf * st * cp + sf * ct * sp,
                     sf * ct * cp - cf * st * sp, cf * ct * cp + sf * st * sp], axis=-1)


def quaternion_to_matrix(q: ArrayLike) -> Array:
    """Rotation matrices of unit quaternions ``[x, y, z, w]``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions, scalar last.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    q = as_array(q, "q", (4,), finite=False)
    out = np.empty(q.shape[:-1] + (3, 3))
    for i, row in enumerate(quaternion_matrix_components(*(q[..., k] for k in range(4)))):
        for j, entry in enumerate(row):
            out[..., i, j] = entry
    return out


def quaternion_matrix_components(x: Array, y: Array, z: Array, w: Array) -> list[list[Array]]:
    """The 3 x 3 entries (nested lists) of the rotations of unit quaternions [x, y, z, w]."""
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, xw, yw, zw = x * y, x * z, y * z, x * w, y * w, z * w
    return [[1 - 2 * (yy + zz), 2 * (xy - zw), 2 * (xz + yw)],
            [2 * (xy + zw), 1 - 2 * (xx + zz), 2 * (yz - xw)],
            [2 * (xz - yw), 2 * (yz + xw), 1 - 2 * (xx + yy)]]


def rotvec_compose(rotvec: ArrayLike, q: ArrayLike) -> Array:
    """Quaternion of ``exp([rotvec]x) @ R(q)``: a base-frame rotation applied to ``q``.

    Parameters
    ----------
    rotvec : array_like, shape (..., 3)
        Rotation vectors (axis times angle, rad) in the base frame.
    q : array_like, shape (..., 4)
        Unit quaternions ``[x, y, z, w]``.

    Returns
    -------
    ndarray, shape (..., 4)
        Unit quaternions of the composed rotations.
    """
    r = as_array(rotvec, "rotvec", (3,), finite=False)
    q = as_array(q, "q", (4,), finite=False)
    return np.stack(rotvec_compose_components([r[..., k] for k in range(3)],
                                              [q[..., k] for k in range(4)]), axis=-1)


def rotvec_compose_components(r: list[Array], q: list[Array]) -> list[Array]:
    """:func:`rotvec_compose` on component arrays: rotation vector [rx, ry, rz] and
    quaternion [x, y, z, w] in, quaternion components out."""
    angle = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    half = 0.5 * angle
    k = np.where(angle > 1e-8, np.sin(half) / np.where(angle > 0, angle, 1.0), 0.5 - angle**2 / 48)
    dx, dy, dz, dw = k * r[0], k * r[1], k * r[2], np.cos(half)
    x, y, z, w = q
    return [dw * x + dx * w + dy * z - dz * y, dw * y - dx * z + dy * w + dz * x,
            dw * z + dx * y - dy * x + dz * w, dw * w - dx * x - dy * y - dz * z]


def symmetry_frame(axis: ArrayLike) -> Array:
    """The fixed frame (3, 3) (rows x, y, z) in which tilt-and-torsion angles are measured:
    ``z`` the axis of symmetry ``s`` (normalised), ``x`` the base x axis made normal to
    ``s`` (the base y axis where ``s`` is within 26 deg of x), ``y = z x x``."""
    s = as_array(axis, "axis", (3,))
    if s.shape != (3,) or not np.linalg.norm(s) > 1e-12:
        raise InvalidInputError(f"axis must be a non-zero vector (3,), got {np.shape(axis)}")
    z = s / np.linalg.norm(s)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = ref - (ref @ z) * z
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def tilt_torsion_matrix(angles: ArrayLike, axis: ArrayLike) -> Array:
    """Rotation matrices (..., 3, 3) of tilt-and-torsion angles: the inverse of
    :func:`tilt_torsion`.

    Parameters
    ----------
    angles : array_like, shape (..., 3)
        ``(phi, theta, sigma)`` rad: azimuth, tilt and torsion,
        ``R = Rs(phi) Ra(theta) Rs(sigma - phi)`` in :func:`symmetry_frame` of ``axis``.
    axis : array_like, shape (3,)
        The axis of symmetry ``s``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    a = as_array(angles, "angles", (3,))
    frame = symmetry_frame(axis)
    phi, theta, sigma = a[..., 0], a[..., 1], a[..., 2]
    # Rz(phi) Ry(theta) Rz(sigma - phi) in the frame, as ZYZ Euler angles
    c1, s1 = np.cos(phi), np.sin(phi)
    c2, s2 = np.cos(theta), np.sin(theta)
    c3, s3 = np.cos(sigma - phi), np.sin(sigma - phi)
    r = np.stack([np.stack([c1 * c2 * c3 - s1 * s3, -c1 * c2 * s3 - s1 * c3, c1 * s2], -1),
                  np.stack([s1 * c2 * c3 + c1 * s3, -s1 * c2 * s3 + c1 * c3, s1 * s2], -1),
                  np.stack([-s2 * c3, s2 * s3, c2], -1)], -2)
    return frame.T @ r @ frame


def tilt_torsion(matrix: ArrayLike, axis: ArrayLike) -> Array:
    """Bonev's tilt-and-torsion angles of rotations about an axis of symmetry ``s``.

    ``R = Rs(phi) Ra(theta) Rs(sigma - phi)``: the platform's axis ``R s`` lies at the
    *tilt* ``theta`` from ``s``, in the direction of azimuth ``phi`` about ``s``, and the
    platform has turned by the *torsion* ``sigma`` about its own axis (the twist of the
    swing-twist decomposition ``R = swing . Rs(sigma)``, the swing about an axis normal
    to ``s``).  Azimuths are measured in a fixed frame whose z axis is ``s`` (its x axis
    the base x axis made normal to ``s``, else the base y axis).

    Parameters
    ----------
    matrix : array_like, shape (..., 3, 3)
        Rotation matrices (base frame).
    axis : array_like, shape (3,)
        The axis of symmetry ``s`` (normalised here).

    Returns
    -------
    ndarray, shape (..., 3)
        ``(phi, theta, sigma)`` rad: ``phi`` and ``sigma`` in (-pi, pi], the tilt in
        [0, pi] (``phi`` is 0 where the tilt is 0; ``sigma`` is undefined at a tilt of
        pi and given as 0 there).
    """
    m = as_array(matrix, "matrix", (3, 3), finite=False)
    frame = symmetry_frame(axis)
    r = frame @ m @ frame.T  # the rotations in that frame
    tilt = np.arctan2(np.hypot(r[..., 0, 2], r[..., 1, 2]), r[..., 2, 2])
    phi = np.where(tilt > 0, np.arctan2(r[..., 1, 2], r[..., 0, 2]), 0.0)
    # the twist about z from the quaternion (w, z) of r: sigma = 2 atan2(q_z, q_w)
    qw2 = 1.0 + r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2]  # 4 q_w^2
    qz_qw = r[..., 1, 0] - r[..., 0, 1]  # 4 q_w q_z
    # (q_w, q_z) ~ (4 q_w^2, 4 q_w q_z) / (4 q_w): the same angle when q_w > 0; at q_w = 0
    # (a half-turn) from the diagonal instead: 4 q_z^2 = 1 - r00 - r11 + r22
    qz2 = 1.0 - r[..., 0, 0] - r[..., 1, 1] + r[..., 2, 2]
    use_z = qw2 < qz2
    sigma = np.where(use_z, 2.0 * np.arctan2(qz2, np.where(use_z, qz_qw, 1.0)),
                     2.0 * np.arctan2(qz_qw, qw2))
    sigma = np.where(tilt < np.pi - 1e-12, wrap_angle(sigma), 0.0)
    return np.stack([phi, tilt, sigma], axis=-1)
