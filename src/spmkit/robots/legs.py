"""The leg contract of every 3-RRR SPM: what the mechanism is, for every consumer.

Each leg i has a base joint axis ``u_i`` (base frame), an intermediate axis
``w_i`` that its actuated joint turns about ``u_i`` (so ``w_i(q_i) = a_i + b_i
cos(q_i) + c_i sin(q_i)`` in the joint's reading ``q_i``), a platform axis
``v_i = R p_i`` (``p_i`` in the platform frame) and its two link arcs; the
closure is ``w_i . v_i = cos(alpha2_i)``.  :class:`LegGeometry` holds these
constants, read once from the robot model (:attr:`SphericalManipulator.legs
<spmkit.robots.base.SphericalManipulator.legs>`); the closure solver, the
tracker's compiled kernels, the interference distance, the dynamics, the MJCF
export and calibration read them from there.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError

__all__ = ["LegContract", "LegGeometry", "leg_geometry"]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class LegGeometry:
    """The constant geometry of the three legs (row i: leg i+1), read-only arrays.

    Attributes
    ----------
    base_axes : ndarray, shape (3, 3)
        ``u_i``, unit, base frame.
    joint_terms : ndarray, shape (3, 3, 3)
        ``(a, b, c)``, each (3, 3): ``w_i(q) = a_i + b_i cos(q_i) + c_i sin(q_i)``, with
        ``q`` the joints' readings (encoder offsets and directions included).
    platform_axes : ndarray, shape (3, 3)
        ``p_i``, unit, platform frame: ``v_i = R p_i``.
    arcs : ndarray, shape (3, 2)
        ``(alpha1_i, alpha2_i)`` rad.
    closure : ndarray, shape (3,)
        ``cos(alpha2_i)``.
    """

    base_axes: Array
    joint_terms: Array
    platform_axes: Array
    arcs: Array
    closure: Array

    def intermediate_axes(self, joints: ArrayLike) -> Array:
        """``w_i`` (..., 3, 3) of joint readings (..., 3)."""
        q = np.asarray(joints, dtype=np.float64)
        a, b, c = self.joint_terms
        return a + b * np.cos(q)[..., None] + c * np.sin(q)[..., None]

    def platform_axes_of(self, rotations: ArrayLike) -> Array:
        """``v_i = R p_i`` (..., 3, 3) of platform rotations (..., 3, 3)."""
        return np.swapaxes(np.asarray(rotations, dtype=np.float64) @ self.platform_axes.T,
                           -1, -2)

    @property
    def coaxial(self) -> bool:
        """The three base axes are one (up to their sense): the platform turns about it
        without limit when the joints turn together."""
        u = self.base_axes
        return bool(max(np.linalg.norm(np.cross(u[0], u[k])) for k in (1, 2)) < 1e-9)

    @property
    def yaw_turns(self) -> Array | None:
        """For a coaxial robot whose common axis is the base z axis: how each joint turns
        (+1 or -1, per rad) when the platform turns about +z (the ZYX yaw), so that a
        pose's yaw beyond +-pi is that many whole turns of the joints; else None."""
        if not self.coaxial or abs(abs(self.base_axes[0, 2]) - 1.0) > 1e-9:
            return None
        _, b, c = self.joint_terms
        return np.sign(np.cross(b, c)[:, 2])


def leg_geometry(intermediate: object, platform: object, base_axes: ArrayLike,
                 arcs: ArrayLike) -> LegGeometry:
    """The :class:`LegGeometry` of a robot model, from its own maps.

    ``intermediate(q)`` gives ``w`` (N, 3, 3) of readings (N, 3), ``platform(R)`` gives ``v``
    (N, 3, 3) of rotations (N, 3, 3).  A revolute joint turns ``w_i`` about a fixed axis,
    so three readings (0, pi/2, pi) give ``a, b, c`` exactly; the fit is checked at random
    readings to 1e-12.
    """
    w = intermediate(np.array([[0.0] * 3, [np.pi / 2] * 3, [np.pi] * 3]))  # type: ignore[operator]
    a = 0.5 * (w[0] + w[2])
    b = 0.5 * (w[0] - w[2])
    c = w[1] - a
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (8, 3))
    fit = a + b * np.cos(q)[:, :, None] + c * np.sin(q)[:, :, None]
    if not np.allclose(fit, intermediate(q), rtol=0.0, atol=1e-12):  # type: ignore[operator]
        raise InvalidInputError("the robot's intermediate axes do not turn about fixed axes")
    p = platform(np.eye(3)[None])[0]  # type: ignore[operator]
    arcs = np.array(arcs, dtype=np.float64)
    arrays = [np.array(base_axes, dtype=np.float64), np.stack([a, b, c]), np.array(p),
              arcs, np.cos(arcs[:, 1])]
    for x in arrays:
        x.setflags(write=False)
    return LegGeometry(*arrays)


class LegContract(ABC):
    """What every robot model gives the modules that compute with a mechanism (the
    dynamics, the link bodies, the MJCF export): its :attr:`legs`.  The kinematic robot
    models (:class:`~spmkit.robots.base.SphericalManipulator`) are the implementations;
    the consumers test ``isinstance(robot, LegContract)``, so that they need not import
    the robot models (and the robot models may call them)."""

    @property
    @abstractmethod
    def legs(self) -> LegGeometry:
        """The :class:`LegGeometry` of the robot."""


def check_robot(robot: object, name: str = "robot") -> None:
    """An :class:`~spmkit.errors.InvalidInputError` unless ``robot`` is a robot model."""
    if not isinstance(robot, LegContract):
        raise InvalidInputError(f"{name} must be a robot model, got {type(robot).__name__}")
