"""The half-turn symmetry of the Agile Eye, which folds a learned FK's domain fourfold.

Conjugating the platform orientation by a half-turn ``Q`` about a base axis,
``R -> Q R Q^T``, maps the Agile Eye onto itself.  With ``Q = diag(q)`` the
elements become ``q_i q_j R_ij``, so the IK angles ``theta1 = atan2(R32, R22)``,
``theta2 = atan2(R13, R33)`` and ``theta3 = atan2(R21, R11)`` become
``q2 q3 theta1``, ``q1 q3 theta2`` and ``q1 q2 theta3``.  Conjugating
``Rz(phi) Ry(theta) Rx(psi)`` by the half-turn about ``e_k`` negates the two
Euler angles about the other axes.  The four maps (the identity and the three
half-turns) form a group:

=========  ==================  =====================
half-turn  joint angles        ZYX Euler angles
=========  ==================  =====================
none       ( t1,  t2,  t3)     ( phi,  theta,  psi)
about x    ( t1, -t2, -t3)     (-phi, -theta,  psi)
about y    (-t1,  t2, -t3)     (-phi,  theta, -psi)
about z    (-t1, -t2,  t3)     ( phi, -theta, -psi)
=========  ==================  =====================

The Euler box of the workspace is symmetric, and a working mode's chart
``wrap(theta - pi bits)`` holds the angles of mode 0, so the same table holds in
every working mode.  A network therefore only has to learn the FK on the
quarter ``theta1 >= 0, theta3 >= 0`` of the joint domain (:func:`fold`); the
answer anywhere else is the folded answer with the Euler signs of the table
(:func:`unfold`).  On a quarter of the volume the same network and data fit
the FK 10-18x more accurately.

Why ``theta1, theta3 >= 0`` and not ``theta2 >= 0``: the fold planes are edges
of the learned domain, and the plane ``theta2 = 0`` runs through the corners of
the box where ``|phi|`` and ``|theta|`` are both large; a network folded there
was 2-3x less accurate in the same training budget.

:func:`check_symmetry` verifies the table on a robot's own IK, so a model is
folded only for a robot that has this symmetry.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ..robots.base import SphericalManipulator
from ..rotations import wrap_angle

__all__ = ["EULER_SIGNS", "JOINT_SIGNS", "SYMMETRIES", "Symmetry", "check_symmetry", "fold",
           "fold_data", "unfold"]

Array = NDArray[np.float64]
#: ``"half-turns"``: fold the data by the Agile Eye's half-turn symmetry; ``"none"``.
Symmetry = Literal["none", "half-turns"]
SYMMETRIES = ("none", "half-turns")

#: Signs of the joint angles (rows: identity, half-turn about x, y, z).
JOINT_SIGNS = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=np.float64)
#: Signs of the ZYX Euler angles for the same group elements.  Joint i turns about e_i
#: (x, y, z) and the Euler angles about z, y, x; each half-turn negates the angles about
#: the two other axes, so the Euler signs are the joint signs in reversed order.
EULER_SIGNS = JOINT_SIGNS[:, ::-1].copy()


def fold(theta: ArrayLike) -> tuple[Array, NDArray[np.int64]]:
    """Map joint angles (..., 3) into the quarter ``theta1 >= 0, theta3 >= 0``.

    Returns
    -------
    folded : ndarray, shape (..., 3)
        ``theta * JOINT_SIGNS[element]``.
    element : ndarray of int, shape (...)
        The group element used (0 identity, 1/2/3 half-turn about x/y/z).
    """
    t = np.asarray(theta, dtype=np.float64)
    neg1, neg3 = t[..., 0] < 0, t[..., 2] < 0
    # (t1 < 0, t3 < 0) -> y; (t1 < 0 only) -> z; (t3 < 0 only) -> x
    element = np.where(neg1, np.where(neg3, 2, 3), np.where(neg3, 1, 0))
    return t * JOINT_SIGNS[element], element


def unfold(euler: ArrayLike, element: ArrayLike) -> Array:
    """Euler angles (..., 3) of the folded pose back in the original frame of :func:`fold`."""
    return np.asarray(euler, dtype=np.float64) * EULER_SIGNS[np.asarray(element)]


def fold_data(theta: ArrayLike, euler: ArrayLike) -> tuple[Array, Array]:
    """Fold training pairs: joint angles (n, 3) and their Euler poses (n, 3)."""
    folded, element = fold(theta)
    return folded, unfold(euler, element)  # each sign table is its own inverse


def check_symmetry(robot: SphericalManipulator, symmetry: str, *, n: int = 64,
                   seed: int = 0, tol: float = 1e-9) -> None:
    """Raise :class:`~spmkit.errors.InvalidInputError` unless ``robot`` has ``symmetry``.

    For ``"half-turns"``: on ``n`` seeded random poses of the box
    ``(-pi/2, pi/2)^3`` the IK of every sign-flipped pose must be the
    sign-flipped IK, in working mode 0, to ``tol`` rad.
    """
    if symmetry not in SYMMETRIES:
        raise InvalidInputError(f"symmetry must be one of {SYMMETRIES}, got {symmetry!r}")
    if symmetry == "none":
        return
    poses = np.random.default_rng(seed).uniform(-1.4, 1.4, (n, 3))
    theta = robot.ik(poses, 0, on_invalid="nan")
    for k in range(1, 4):
        flipped = robot.ik(poses * EULER_SIGNS[k], 0, on_invalid="nan")
        err = np.abs(wrap_angle(flipped - theta * JOINT_SIGNS[k]))
        if not (err <= tol).all():  # NaN (unreachable) fails too
            raise InvalidInputError(
                f"{robot!r} lacks the half-turn symmetry of the Agile Eye "
                f"(joint error {np.nanmax(err):.3g} rad for element {k})")
