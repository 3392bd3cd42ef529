"""Motion limits of the joints, and the shortest duration of a motion within them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._checks import Checker
from ..errors import TrajectoryError
from ..trajectory.joint import JointTrajectory
from .torques import body_masses, motion_torques, torque_stretch

__all__ = ["LIMIT_ORDERS", "PROFILES", "Limits", "base_motion", "check_profile",
           "limits_duration"]

Array = NDArray[np.float64]
#: The motion limits and the derivative order each bounds.
LIMIT_ORDERS = {"max_velocity": 1, "max_acceleration": 2, "max_jerk": 3}
#: The base motions (``[planner] profile``): the paper's 4-5-6-7 polynomial (C3), or
#: ruckig's jerk-limited time-optimal motion under the limits (C2)
PROFILES = ("4-5-6-7", "time-optimal")


@dataclass(frozen=True, eq=False)
class Limits:
    """Motion limits of the joints: each None (no limit), a number, or one per joint (3,).

    ``max_velocity`` rad/s, ``max_acceleration`` rad/s^2, ``max_jerk`` rad/s^3,
    each > 0.  A plan keeps ``|theta^(k)(t)| <= limit`` at every time (the exact
    maxima of its derivatives, :meth:`~spmkit.trajectory.JointTrajectory.peaks`).
    ``max_torque`` (N m, > 0): the actuator torques of the closed chain's inverse
    dynamics (:mod:`spmkit.planner.torques`; needs the masses of ``[robot.body]``).
    """

    max_velocity: Any = None
    max_acceleration: Any = None
    max_jerk: Any = None
    max_torque: Any = None

    def __post_init__(self) -> None:
        ck = Checker("limits")
        given = 0
        for name in (*LIMIT_ORDERS, "max_torque"):
            v = getattr(self, name)
            if v is not None:
                arr = ck.per_joint(v, name, positive=True)
                arr.setflags(write=False)
                object.__setattr__(self, name, arr)
                given += 1
        if not given:
            raise ck.fail("", "give at least one of max_velocity, max_acceleration, max_jerk, "
                              "max_torque")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Limits) and all(
            (a is None and b is None) or (a is not None and b is not None
                                          and np.array_equal(a, b))
            for a, b in ((getattr(self, n), getattr(other, n))
                         for n in (*LIMIT_ORDERS, "max_torque")))

    __hash__ = None  # type: ignore[assignment]

    def items(self) -> list[tuple[str, int, Array]]:
        """``(name, derivative order, limit (3,))`` of every limit given."""
        return [(n, k, getattr(self, n)) for n, k in LIMIT_ORDERS.items()
                if getattr(self, n) is not None]

    def stretch(self, peaks: Array) -> float:
        """The factor >= 0 by which a motion with these ``peaks`` (3, 3) (rows: absolute
        velocity, acceleration and jerk per joint) must be slowed down uniformly to respect the
        limits: ``max(peak_k / limit_k) ** (1 / k)`` (below 1: it could go faster; 0
        with only a torque limit)."""
        return max([float(np.max(peaks[k - 1] / lim)) ** (1.0 / k)
                    for _, k, lim in self.items()], default=0.0)

    def minimum_duration(self, traj: JointTrajectory) -> float:
        """The shortest duration (s) of ``traj``'s path, uniformly time-scaled, within the
        limits."""
        return traj.duration * self.stretch(traj.peaks())

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (rad/s^k per joint, N m; absent limits omitted)."""
        out = {n: lim.tolist() for n, _, lim in self.items()}
        if self.max_torque is not None:
            out["max_torque"] = self.max_torque.tolist()
        return out


def base_motion(start: Array, goal: Array, duration: float | None, via: Array,
                via_times: Array | None, limits: Limits | None, profile: str,
                source: str = "<scenario>") -> JointTrajectory:
    """A scenario's base motion: start to goal through ``via``, the 4-5-6-7 over
    ``duration`` (at ``via_times``), or the time-optimal one within ``limits``
    uniformly time-scaled to ``duration`` (None: its own, the shortest).

    Raises
    ------
    ScenarioError
        ``profile = "time-optimal"`` without the three kinematic limits, or with
        ``via_times`` (the time-optimal chain times its via points).
    TrajectoryError
        The motion is invalid (a via point equal to its neighbour, ...).
    """
    resting = not len(via) and np.array_equal(start, goal)  # (a tracking scenario's)
    if profile == "4-5-6-7" or resting:
        return JointTrajectory(start, goal, 1.0 if duration is None else duration, via=via,
                               via_times=via_times)
    check_profile(profile, limits, via_times, source)
    return JointTrajectory.time_optimal(start, goal, limits.max_velocity,
                                        limits.max_acceleration, limits.max_jerk,
                                        duration=duration, via=via if len(via) else None)


def check_profile(profile: str, limits: Limits | None, via_times: Array | None,
                  source: str = "<scenario>") -> None:
    """Refuse (ScenarioError) a time-optimal ``profile`` without the three kinematic limits,
    or with ``via_times`` (the time-optimal chain times its via points)."""
    if profile != "time-optimal":
        return
    ck = Checker(source)
    if limits is None or any(getattr(limits, n) is None for n in LIMIT_ORDERS):
        raise ck.fail("planner.profile", "'time-optimal' needs [limits] max_velocity, "
                                         "max_acceleration and max_jerk")
    if via_times is not None and len(via_times):
        raise ck.fail("motion.via_times", "the time-optimal profile times its via points "
                                          "itself: leave via_times out")


def limits_duration(start: Array, goal: Array, via: Array, limits: Limits, robot: Any,
                    body: Any, start_pose: Any, source: str,
                    via_field: str = "motion.via", profile: str = "4-5-6-7") -> float:
    """The shortest duration (s) of the base motion (start to goal through ``via``, the
    ``profile``'s, uniformly time-scaled) within ``limits``, the torque limit's included
    (the dynamics with ``body``'s masses, from ``start_pose``'s assembly mode).

    Raises
    ------
    ScenarioError
        The base motion is invalid, gravity alone exceeds the torque limit, or no
        limit can choose a duration (a torque limit on a massless, gravity-free robot).
    """
    ck = Checker(source)
    try:
        unit = base_motion(start, goal, None, via, None, limits, profile, source)
    except TrajectoryError as exc:
        raise ck.fail(via_field if len(via) else "motion", str(exc)) from None
    duration = limits.minimum_duration(unit)
    unit = unit.scaled(1.0 / unit.duration)  # (the shape at 1 s, for the torques)
    if limits.max_torque is None:
        return duration
    first = (np.asarray(start_pose, dtype=np.float64) if start_pose is not None
             else robot.fk(unit.start)[..., 0, :])
    profile = motion_torques(robot, body_masses(robot, body), first, unit)
    factor, j, t = torque_stretch(profile, limits.max_torque)
    if not np.isfinite(factor):
        raise ck.fail("limits.max_torque", f"gravity alone needs more than "
                      f"{limits.max_torque[j]:g} N m on joint {j + 1} (at {t:.3g} of the "
                      "motion): no duration is slow enough")
    if factor <= 0 and limits.stretch(unit.peaks()) <= 0:
        raise ck.fail("limits.max_torque", "the motion needs no torque (massless bodies "
                      "and no gravity): it cannot choose a duration; give "
                      "motion.duration or another limit")
    return max(duration, factor)
