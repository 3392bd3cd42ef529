"""Actuator torques along a planned motion, and the time scaling a torque limit needs.

The torques of a trajectory are the closed chain's inverse dynamics
(:mod:`spmkit.robots.dynamics`) at dense samples of it, the platform poses
tracked from the scenario's start pose.  Slowing a motion down uniformly by a
factor ``k`` (the same path) divides its velocities by ``k`` and its
accelerations by ``k^2``, so the torque is ``tau_dyn / k^2 + tau_grav``: the
motion part scales exactly, the gravity part does not.  The least ``k`` with
``|tau| <= max_torque`` then has a closed form per sample: ``k^2 >= a / (m - g)``
for ``a = tau_dyn > 0`` (``-a / (m + g)`` for ``a < 0``), possible only where the
gravity torque alone is within the limit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ScenarioError

__all__ = ["TORQUE_RATE_HZ", "TorqueProfile", "torque_profile", "torque_stretch"]

Array = NDArray[np.float64]

TORQUE_RATE_HZ = 1000.0  #: the samples per second of a torque profile (at least 2001 samples)


@dataclass(frozen=True)
class TorqueProfile:
    """Torques along a trajectory.

    Attributes
    ----------
    times : ndarray, shape (n,)
        s.
    torque : ndarray, shape (n, 3)
        N m per actuated joint (in the sense of its reading).
    gravity : ndarray, shape (n, 3)
        Its gravity part (the torque at rest at the same pose).
    bound : ndarray, shape (3,)
        A bound of ``|torque|`` between the samples: the sampled peak plus half a
        sample step times twice the largest sampled rate of change.
    """

    times: Array
    torque: Array
    gravity: Array
    bound: Array

    @property
    def peak(self) -> Array:
        """The sampled peak of ``|torque|`` per joint (3,)."""
        return np.abs(self.torque).max(axis=0)


def body_masses(robot: Any, body: Any) -> Any:
    """The :class:`~spmkit.robots.inertia.MassModel` of ``robot``'s legs in ``body`` (a
    LegBody or None), or a :class:`~spmkit.errors.ScenarioError` saying what to give."""
    masses = body.mass_model_of(robot) if body is not None else None
    if masses is None:
        raise ScenarioError("torques need an inertial model: give [robot.body] a density (and "
                            "a unit of m, cm or mm) or the bodies' masses")
    return masses


def scenario_masses(scenario: Any) -> Any:
    """:func:`body_masses` of a scenario's robot and ``[robot.body]``."""
    return body_masses(scenario.robot, scenario.body)


def torque_profile(scenario: Any, traj: Any, rate_hz: float = TORQUE_RATE_HZ, *,
                   times: Any = None) -> TorqueProfile:
    """The actuator torques of ``traj`` (a JointTrajectory of ``scenario``'s robot).

    Parameters
    ----------
    scenario : Scenario
        Its robot, ``[robot.body]`` masses and gravity, and start pose (the assembly mode).
    traj : JointTrajectory
    rate_hz : float
        Samples per second (at least 2001 samples over the motion).
    times : array_like, shape (n,), optional
        Increasing times (s) instead (n >= 2).

    Returns
    -------
    TorqueProfile
    """
    return motion_torques(scenario.robot, scenario_masses(scenario), scenario.initial_pose,
                          traj, rate_hz, times=times)


def motion_torques(robot: Any, masses: Any, start_pose: Any, traj: Any,
                   rate_hz: float = TORQUE_RATE_HZ, *, times: Any = None) -> TorqueProfile:
    """:func:`torque_profile` of a robot's joint motion ``traj`` with ``masses`` (a
    MassModel), in the assembly mode of ``start_pose`` (3,) (the pose at its start)."""
    if times is None:
        n = max(2001, int(np.ceil(traj.duration * rate_hz)) + 1)
        t = np.linspace(traj.t0, traj.end_time, n)
    else:
        t = np.asarray(times, dtype=np.float64)
    q, qd, qdd = traj.derivatives(t, 2)
    poses = robot.fk_path(q, start_pose)
    tau = robot.inverse_dynamics(q, qd, qdd, masses, poses=poses)
    zero = np.zeros_like(q)
    grav = (robot.inverse_dynamics(q, zero, zero, masses, poses=poses)
            if np.any(masses.gravity) else zero)
    h = np.diff(t)
    rate = (np.abs(np.diff(tau, axis=0)) / h[:, None]).max(axis=0)
    return TorqueProfile(t, tau, grav, np.abs(tau).max(axis=0) + h.max() * rate)


def torque_stretch(profile: TorqueProfile, max_torque: Array) -> tuple[float, int, float]:
    """The least uniform slow-down factor that keeps ``|tau| <= max_torque``.

    Returns
    -------
    factor : float
        ``k`` (below 1: the motion could go faster; inf: gravity alone exceeds the limit).
    joint : int
        0-based, the joint that sets it.
    time : float
        s, where it is set.
    """
    m = np.asarray(max_torque, dtype=np.float64)
    g = profile.gravity
    a = profile.torque - g
    over = np.abs(g) > m
    if over.any():
        k, j = np.argwhere(over)[0]
        return np.inf, int(j), float(profile.times[k])
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.where(a > 0, a / (m - g), np.where(a < 0, -a / (m + g), 0.0))
    need = np.nan_to_num(need, nan=0.0, posinf=np.inf)
    k, j = np.unravel_index(int(np.argmax(need)), need.shape)
    return float(np.sqrt(need[k, j])), int(j), float(profile.times[k])
