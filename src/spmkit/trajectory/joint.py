"""Joint-space trajectories of Eqs. (9), (15) and (16): the 4-5-6-7 profile plus detours.

A :class:`JointTrajectory` moves the joints from ``start`` to ``goal`` over
``[t0, t0 + T]``::

    theta(t) = start + S(tau) (goal - start) + sum_k detour_k(t),    tau = (t - t0) / T

or, with via points, ``base(t) + sum_k detour_k(t)`` where ``base`` passes
through every via point at its time without stopping (a minimum-snap chain of
septic segments, :mod:`.via`; exactly Eq. 9 without via points).  No detour
window may contain a via time, so the detours never move a via point.

where each :class:`Detour` adds, inside its window ``[t0*, t0* + T*]``
(``tau* = (t - t0*) / T*``), either

* ``scaling="paper"`` (Eq. 16): ``L * weights * S*(tau*) * (goal - start)``
  (Eq. 15 is ``weights = (1, 1, 1)``), or
* ``scaling="absolute"``: ``L * weights * S*(tau*)`` in radians, so that a joint
  with a small stroke can still be deflected.

Derivatives are analytic (chain rule through tau and tau*).  Position,
velocity, acceleration and jerk are continuous everywhere (C3), also at the
window edges; the 4th derivative jumps there.  Before ``t0`` and after
``t0 + T`` the joints rest at ``start`` and ``goal``.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_array, brief, check_number
from ..errors import InvalidInputError, TrajectoryError
from .profiles import (
    _check_derivative,
    avoidance_bound,
    avoidance_peak,
    avoidance_window_terms,
    normal_peak,
    normal_peak_any,
    normal_polynomials,
)
from .time_optimal import TimeOptimalProfile
from .via import ViaProfile, default_via_times

__all__ = [
    "MAX_SAMPLES",
    "Detour",
    "JointTrajectory",
    "LimitsReport",
    "TrajectorySample",
    "minimum_duration",
]

#: Grid cells per smooth piece on which :meth:`JointTrajectory.peaks` brackets extrema
_PEAK_GRID = 512
#: Most samples :meth:`JointTrajectory.times` makes (duration x rate): 10^7 samples are
#: 0.96 GB of position..jerk; beyond that a request is an input mistake, refused at once.
MAX_SAMPLES = 10_000_000

Array = NDArray[np.float64]
Scaling = Literal["paper", "absolute"]
_EDGE_TOL = 1e-9  # s: windows may touch and may end at T within this


def _finite_vector(x: ArrayLike, name: str) -> Array:
    try:
        arr = np.array(as_array(x, name, finite=False), dtype=np.float64)
    except InvalidInputError:
        raise TrajectoryError(f"{name} must be 3 numbers, got {brief(x)}") from None
    if arr.shape != (3,):
        raise TrajectoryError(f"{name} must have shape (3,), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise TrajectoryError(f"{name} must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _finite_scalar(x: Any, name: str, *, positive: bool = False) -> float:
    try:
        return check_number(x, name, positive=positive)
    except InvalidInputError as exc:
        raise TrajectoryError(str(exc)) from None


@dataclass(frozen=True)
class Detour:
    """One avoidance term S* of Eq. (16) inside the window [start_time, start_time + duration].

    Parameters
    ----------
    start_time : float
        Window start t0* (s), on the trajectory's clock.
    duration : float
        Window length T* (s), > 0.
    amplitude : float
        L of Eq. (11).
    weights : array_like, shape (3,)
        (alpha, beta, gamma) of Eq. (16), one per joint.
    scaling : {"paper", "absolute"}
        ``"paper"`` multiplies by the joint stroke ``goal - start`` (Eq. 16);
        ``"absolute"`` makes ``L * weights * S*`` an offset in radians.
    """

    start_time: float
    duration: float
    amplitude: float
    weights: Array = field(default_factory=lambda: np.ones(3))
    scaling: Scaling = "paper"

    def __post_init__(self) -> None:
        object.__setattr__(self, "start_time", _finite_scalar(self.start_time, "start_time"))
        object.__setattr__(self, "duration",
                           _finite_scalar(self.duration, "duration", positive=True))
        object.__setattr__(self, "amplitude", _finite_scalar(self.amplitude, "amplitude"))
        object.__setattr__(self, "weights", _finite_vector(self.weights, "weights"))
        if not isinstance(self.scaling, str) or self.scaling not in ("paper", "absolute"):
            raise TrajectoryError(f"scaling must be 'paper' or 'absolute', got {self.scaling!r}")

    @property
    def end_time(self) -> float:
        """Time (s) the detour's window ends."""
        return self.start_time + self.duration

    def gain(self, stroke: Array) -> Array:
        """Per-joint factor multiplying S*(tau*): L * weights (* stroke for "paper").

        Parameters
        ----------
        stroke : ndarray, shape (3,)
            ``goal - start`` of the motion (rad).

        Returns
        -------
        ndarray, shape (3,)
            rad.
        """
        g = self.amplitude * self.weights
        return g * stroke if self.scaling == "paper" else g

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: start time and duration (s), amplitude, weights, scaling."""
        return {"start_time": self.start_time, "duration": self.duration,
                "amplitude": self.amplitude, "weights": self.weights.tolist(),
                "scaling": self.scaling}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Detour:
        """The detour of :meth:`to_dict`'s form."""
        try:
            return cls(d["start_time"], d["duration"], d["amplitude"], d["weights"],
                       d.get("scaling", "paper"))
        except (KeyError, TypeError, AttributeError) as exc:
            raise TrajectoryError(f"a detour must be a dict with start_time, duration, "
                                  f"amplitude and weights ({type(exc).__name__}: {exc})") from None


@dataclass(frozen=True)
class TrajectorySample:
    """A trajectory sampled on a time grid: ``time`` (N,) s; the rest (N, 3) rad, rad/s^k."""

    time: Array
    position: Array
    velocity: Array
    acceleration: Array
    jerk: Array

    def __len__(self) -> int:
        return len(self.time)


@dataclass(frozen=True)
class LimitsReport:
    """Peak absolute velocity, acceleration and jerk per joint (each (3,)) against limits."""

    peak_velocity: Array
    peak_acceleration: Array
    peak_jerk: Array
    max_velocity: Array
    max_acceleration: Array
    max_jerk: Array
    exact: bool  # peaks in closed form (no detours) rather than from dense sampling

    @property
    def within_limits(self) -> bool:
        """Every peak is within its limit (to a relative 1e-9)."""
        return bool((self.peak_velocity <= self.max_velocity * (1 + 1e-9)).all()
                    and (self.peak_acceleration <= self.max_acceleration * (1 + 1e-9)).all()
                    and (self.peak_jerk <= self.max_jerk * (1 + 1e-9)).all())

    def ratios(self) -> dict[str, Array]:
        """Peak / limit per joint, for each of velocity, acceleration and jerk."""
        return {"velocity": self.peak_velocity / self.max_velocity,
                "acceleration": self.peak_acceleration / self.max_acceleration,
                "jerk": self.peak_jerk / self.max_jerk}


def _limits(x: ArrayLike, name: str) -> Array:
    try:
        arr = as_array(x, name)
        arr = np.broadcast_to(arr, (3,)).copy()
    except (InvalidInputError, ValueError):
        raise TrajectoryError(f"{name} must be finite and > 0 (scalar or one per joint), got "
                              f"{x!r}") from None
    if not (np.isfinite(arr).all() and (arr > 0).all()):
        raise TrajectoryError(f"{name} must be finite and > 0 (scalar or one per joint), got {x!r}")
    return arr


def _via(traj: JointTrajectory, via: ArrayLike | None, via_times: ArrayLike | None
         ) -> tuple[Array, Array, ViaProfile | None]:
    """Validated via points (K, 3), times (K,) and the base profile (None without)."""
    if via is None or np.size(via) == 0:
        if via_times is not None and np.size(via_times):
            raise TrajectoryError("via_times given without via points")
        return np.empty((0, 3)), np.empty(0), None
    try:
        q = np.array(as_array(via, "via", finite=False), dtype=np.float64)
    except InvalidInputError as exc:
        raise TrajectoryError(f"via must be K x 3 joint angles ({exc})") from None
    if q.ndim != 2 or q.shape[1] != 3:
        raise TrajectoryError(f"via must have shape (K, 3), got {q.shape}")
    if not np.isfinite(q).all():
        raise TrajectoryError("via must be finite")
    points = np.vstack([traj.start, q, traj.goal])
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if (step == 0).any():
        i = int(np.flatnonzero(step == 0)[0])
        raise TrajectoryError(f"via point {min(i, len(q) - 1)} equals its neighbour: "
                              "a via point must move the joints")
    if via_times is None:
        t = default_via_times(points, traj.t0, traj.duration)
    else:
        try:
            t = np.array(as_array(via_times, "via_times", finite=False),
                         dtype=np.float64).reshape(-1)
        except InvalidInputError as exc:
            raise TrajectoryError(f"via_times must be numbers ({exc})") from None
        if t.shape != (len(q),):
            raise TrajectoryError(f"via_times must have one time per via point ({len(q)}), "
                                  f"got {t.size}")
        if not np.isfinite(t).all():
            raise TrajectoryError("via_times must be finite")
        knots = np.r_[traj.t0, t, traj.end_time]
        bad = np.flatnonzero(~(np.diff(knots) > 0))
        if len(bad):
            i = int(bad[0])
            raise TrajectoryError(
                f"via_times[{min(i, len(q) - 1)}] = {t[min(i, len(q) - 1)]:.6g} s: the via "
                f"times must increase strictly inside ({traj.t0:.6g}, {traj.end_time:.6g}) s")
    q.setflags(write=False)
    t.setflags(write=False)
    return q, t, ViaProfile(points, np.r_[traj.t0, t, traj.end_time])


def minimum_duration(
    start: ArrayLike,
    goal: ArrayLike,
    max_velocity: ArrayLike,
    max_acceleration: ArrayLike,
    max_jerk: ArrayLike,
) -> float:
    """Shortest T for which the 4-5-6-7 profile from ``start`` to ``goal`` respects the limits.

    With stroke ``d = |goal - start|`` per joint and the normalised peaks
    ``S'max = 35/16``, ``S''max``, ``S'''max`` of the profile (exact, from the
    roots of the next derivative)::

        T = max_j max(d_j S'max / v_j, sqrt(d_j S''max / a_j), cbrt(d_j S'''max / j_j))

    Parameters
    ----------
    start, goal : array_like, shape (3,)
        Joint angles (rad).
    max_velocity, max_acceleration, max_jerk : float or array_like, shape (3,)
        Per-joint limits (rad/s, rad/s^2, rad/s^3), > 0.

    Returns
    -------
    float
        Seconds; 0.0 when start equals goal.
    """
    d = np.abs(_finite_vector(goal, "goal") - _finite_vector(start, "start"))
    v, a, j = (_limits(max_velocity, "max_velocity"), _limits(max_acceleration,
               "max_acceleration"), _limits(max_jerk, "max_jerk"))
    t = np.maximum.reduce([d * normal_peak(1) / v, np.sqrt(d * normal_peak(2) / a),
                           np.cbrt(d * normal_peak(3) / j)])
    return float(np.max(t))


class JointTrajectory:
    """A C3 joint trajectory: the 4-5-6-7 profile of Eq. (9) plus the detours of Eq. (16).

    (Or C2: ruckig's jerk-limited time-optimal base motion plus the detours,
    :meth:`time_optimal`.)

    Parameters
    ----------
    start, goal : array_like, shape (3,)
        Joint angles (rad) at ``t0`` and ``t0 + duration``.
    duration : float
        T (s), > 0.
    detours : sequence of Detour
        Non-overlapping windows inside ``[t0, t0 + duration]`` (they may touch),
        none containing a via time (a window may end or start at one).
    t0 : float
        Time origin (s).
    via : array_like, shape (K, 3), optional
        Joint angles (rad) the motion passes through, in order.
    via_times : array_like, shape (K,), optional
        Their times (s), strictly increasing inside ``(t0, t0 + duration)``;
        default: in proportion to the joint-space distances between the points.
    """

    def __init__(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        duration: float,
        detours: Sequence[Detour] = (),
        *,
        t0: float = 0.0,
        via: ArrayLike | None = None,
        via_times: ArrayLike | None = None,
    ) -> None:
        self.start = _finite_vector(start, "start")
        self.goal = _finite_vector(goal, "goal")
        self.duration = _finite_scalar(duration, "duration", positive=True)
        self.t0 = _finite_scalar(t0, "t0")
        self.via, self.via_times, self._profile = _via(self, via, via_times)
        self._set_detours(detours)

    @classmethod
    def time_optimal(cls, start: ArrayLike, goal: ArrayLike, max_velocity: ArrayLike,
                     max_acceleration: ArrayLike, max_jerk: ArrayLike, *,
                     duration: float | None = None, detours: Sequence[Detour] = (),
                     t0: float = 0.0, via: ArrayLike | None = None) -> JointTrajectory:
        """The jerk-limited time-optimal motion (ruckig's, :mod:`.time_optimal`) from rest
        at ``start`` to rest at ``goal``, through ``via`` without stopping, plus detours.

        Parameters
        ----------
        start, goal : array_like, shape (3,)
            Joint angles (rad).
        max_velocity, max_acceleration, max_jerk : float or array_like, shape (3,)
            Per-joint limits (rad/s, rad/s^2, rad/s^3), > 0.
        duration : float, optional
            s: the time-optimal motion uniformly time-scaled to last this long (below
            its own duration it breaks the limits); default: its own.
        detours, t0, via
            As in the constructor (the via times are the time-optimal chain's).

        Returns
        -------
        JointTrajectory
            C2 (the jerk steps between ruckig's phases), where the 4-5-6-7 is C3.
        """
        lim = (_limits(max_velocity, "max_velocity"),
               _limits(max_acceleration, "max_acceleration"), _limits(max_jerk, "max_jerk"))
        q0, q1 = _finite_vector(start, "start"), _finite_vector(goal, "goal")
        t0 = _finite_scalar(t0, "t0")
        rough = cls(q0, q1, 1.0, t0=t0, via=via)  # (the via points checked as everywhere)
        points = np.vstack([q0, rough.via, q1])
        if np.array_equal(q0, q1) and not len(rough.via):
            raise TrajectoryError("a time-optimal motion must move the joints (start equals "
                                  "goal)")
        profile = TimeOptimalProfile.compute(points, *lim, t0=t0)
        if duration is not None:
            profile = profile.scaled(t0, _finite_scalar(duration, "duration", positive=True))
        return cls._of_profile(profile, detours)

    @classmethod
    def _of_profile(cls, profile: TimeOptimalProfile, detours: Sequence[Detour]
                    ) -> JointTrajectory:
        """The trajectory of a time-optimal base motion plus ``detours``."""
        new = cls.__new__(cls)
        new.start, new.goal = profile.start.copy(), profile.goal.copy()
        new.t0, new.duration = float(profile.times[0]), profile.duration
        new.via, new.via_times = profile.points[1:-1], profile.times[1:-1]
        new._profile = profile
        new._set_detours(detours)
        return new

    @property
    def profile(self) -> str:
        """The base motion's profile: ``"4-5-6-7"`` (Eq. 9, or its via chain) or
        ``"time-optimal"`` (ruckig's)."""
        return "time-optimal" if isinstance(self._profile, TimeOptimalProfile) else "4-5-6-7"

    @property
    def continuity(self) -> int:
        """The highest derivative continuous everywhere: 3 (4-5-6-7), 2 (time-optimal)."""
        return 2 if isinstance(self._profile, TimeOptimalProfile) else 3

    def _set_detours(self, detours: Sequence[Detour]) -> None:
        """Validate ``detours`` against this motion and keep them, sorted."""
        self._peak_cache: tuple[Array, Array] | None = None
        if isinstance(detours, str | bytes | dict) or not isinstance(detours, Sequence | tuple):
            raise TrajectoryError(f"detours must be a sequence of Detour, got "
                                  f"{type(detours).__name__}")
        ds = list(detours)
        for d in ds:
            if not isinstance(d, Detour):
                raise TrajectoryError(f"detours must be Detour objects, got {type(d).__name__}")
        ds.sort(key=lambda d: d.start_time)
        for k, d in enumerate(ds):
            if d.start_time < self.t0 - _EDGE_TOL or d.end_time > self.end_time + _EDGE_TOL:
                raise TrajectoryError(
                    f"detour window [{d.start_time:.6g}, {d.end_time:.6g}] s is outside the "
                    f"trajectory [{self.t0:.6g}, {self.end_time:.6g}] s")
            if k and d.start_time < ds[k - 1].end_time - _EDGE_TOL:
                raise TrajectoryError(
                    f"detour windows overlap: [{ds[k - 1].start_time:.6g}, "
                    f"{ds[k - 1].end_time:.6g}] and [{d.start_time:.6g}, {d.end_time:.6g}] s")
            inside = (self.via_times > d.start_time + _EDGE_TOL) & (
                self.via_times < d.end_time - _EDGE_TOL)
            if inside.any():
                i = int(np.flatnonzero(inside)[0])
                raise TrajectoryError(
                    f"detour window [{d.start_time:.6g}, {d.end_time:.6g}] s contains via "
                    f"point {i} (t = {self.via_times[i]:.6g} s): a detour would move it")
        self.detours: tuple[Detour, ...] = tuple(ds)

    @property
    def end_time(self) -> float:
        """Time (s) the motion ends: ``t0 + duration``."""
        return self.t0 + self.duration

    @property
    def stroke(self) -> Array:
        """``goal - start`` (3,) rad: the joints' travel."""
        return self.goal - self.start

    def __repr__(self) -> str:
        via = f", via={len(self.via)}" if len(self.via) else ""
        return (f"JointTrajectory(start={self.start.tolist()}, goal={self.goal.tolist()}, "
                f"duration={self.duration}, detours={len(self.detours)}, t0={self.t0}{via})")

    def with_detours(self, detours: Sequence[Detour]) -> JointTrajectory:
        """The same motion (and via points) with other detours.

        The base motion is shared, not rebuilt (its arrays are read-only).

        Parameters
        ----------
        detours : sequence of Detour
            The new detours (an empty list: the base motion).

        Returns
        -------
        JointTrajectory
        """
        new = copy.copy(self)
        new._set_detours(detours)
        return new

    def derivatives(self, t: ArrayLike, max_derivative: int = 3) -> Array:
        """Position and time derivatives 0..``max_derivative`` at ``t``.

        Each profile's trigonometry is evaluated once for all orders.

        Parameters
        ----------
        t : array_like, shape (...)
            Times (s); outside the motion the joints rest at the ends.
        max_derivative : int
            The highest order (0 position, 1 velocity, 2 acceleration, 3 jerk, ...).

        Returns
        -------
        ndarray, shape (max_derivative + 1, ..., 3)
            rad, rad/s, rad/s^2, ...
        """
        _check_derivative(max_derivative)
        max_derivative = int(max_derivative)
        try:
            tt = as_array(t, "t")
        except InvalidInputError as exc:
            raise TrajectoryError(f"t must be numeric ({exc})") from None
        if not np.isfinite(tt).all():
            raise TrajectoryError("t must be finite")
        if tt.size == 0:
            return np.empty((max_derivative + 1,) + tt.shape + (3,))
        if self._profile is not None:
            out = self._profile.derivatives(tt, max_derivative)
        else:
            orders = np.arange(max_derivative + 1).reshape((-1,) + (1,) * (tt.ndim + 1))
            s = normal_polynomials((tt - self.t0) / self.duration, max_derivative)
            out = s[..., None] * (self.stroke / self.duration**orders)
            out[0] += self.start
        grid = tt.ndim == 1 and bool(np.all(np.diff(tt) >= 0))  # sorted: windows are slices
        for d in self.detours:
            ts = (tt - d.start_time) / d.duration
            if grid:  # the same samples as the mask below, without the boolean copies
                inside = slice(int(np.searchsorted(ts, 0.0, "left")),
                               int(np.searchsorted(ts, 1.0, "right")))
                if inside.start >= inside.stop:
                    continue
            else:
                inside = (ts >= 0.0) & (ts <= 1.0)  # S* is exactly 0 outside its window
                if not inside.any():
                    continue
            sd = avoidance_window_terms(ts[inside], max_derivative)
            scale = d.gain(self.stroke) / d.duration ** np.arange(max_derivative + 1)[:, None]
            out[:, inside] += sd[..., None] * scale[:, None, :]
        return out

    def at(self, t: ArrayLike, derivative: int = 0) -> Array:
        """Joint position or its ``derivative``-th time derivative (0..4) at times ``t``.

        Parameters
        ----------
        t : array_like, shape (...)
            Times (s) on the trajectory's clock.
        derivative : {0, 1, 2, 3, 4}
            0 position (rad), 1 velocity (rad/s), 2 acceleration, 3 jerk, 4 snap.

        Returns
        -------
        ndarray, shape (..., 3)
        """
        return self.derivatives(t, derivative)[derivative]

    def speed_bound(self) -> float:
        """An upper bound (rad/s) of the joint speed ``|theta_dot(t)|_2`` over the motion.

        ``|stroke| S'max / T + max_k |gain_k| S*'max / T*_k``: the profile's peak
        speed plus that of the fastest detour (windows do not overlap, so at most
        one S* moves at a time; where two touch, both have zero velocity).  The
        peaks are those of the normalised profiles, so the bound is rigorous.  With
        via points the base's part is the norm of its exact per-joint peaks.
        """
        v = (self._profile.speed_bound() if self._profile is not None else
             float(np.linalg.norm(self.stroke)) * normal_peak(1) / self.duration)
        v += max((float(np.linalg.norm(d.gain(self.stroke))) * avoidance_peak(1) / d.duration
                  for d in self.detours), default=0.0)
        return v

    def times(self, rate_hz: float) -> Array:
        """Sample times at ``rate_hz``: ``t0 + k / rate_hz``, plus the end time if off-grid.

        Parameters
        ----------
        rate_hz : float
            Samples per second (> 0).

        Returns
        -------
        ndarray, shape (N,)
            Times (s), from ``t0`` to the end time.

        Raises
        ------
        TrajectoryError
            ``duration * rate_hz`` exceeds :data:`MAX_SAMPLES` (checked before
            allocating anything).
        """
        rate = _finite_scalar(rate_hz, "rate_hz", positive=True)
        count = self.duration * rate
        if not count <= MAX_SAMPLES:
            raise TrajectoryError(
                f"duration x rate = {self.duration:.6g} s x {rate:.6g} Hz = {count:.3g} "
                f"samples is more than the limit of {MAX_SAMPLES:.0e}")
        n = int(np.floor(count + 1e-9)) + 1
        t = self.t0 + np.arange(n) / rate
        if self.end_time - t[-1] > 1e-9:
            t = np.append(t, self.end_time)
        else:
            t[-1] = self.end_time
        return t

    def sample(self, rate_hz: float) -> TrajectorySample:
        """Position, velocity, acceleration and jerk on the grid of :meth:`times`.

        Parameters
        ----------
        rate_hz : float
            Samples per second (> 0).

        Returns
        -------
        TrajectorySample
            ``time`` (N,) s and ``position``, ``velocity``, ``acceleration``,
            ``jerk`` (N, 3) in rad, rad/s, rad/s^2, rad/s^3.
        """
        t = self.times(rate_hz)
        return TrajectorySample(t, *self.derivatives(t, 3))

    def scaled(self, factor: float) -> JointTrajectory:
        """The same path, ``factor`` times slower: every time from ``t0`` scaled by it.

        The joint path (the curve in joint space) is unchanged, so are the poses
        along it and every constraint on them; the k-th derivative scales by
        ``factor**-k``.

        Parameters
        ----------
        factor : float
            > 0 (above 1: slower).

        Returns
        -------
        JointTrajectory
        """
        s = _finite_scalar(factor, "factor", positive=True)
        t0 = self.t0
        detours = [Detour(t0 + (d.start_time - t0) * s, d.duration * s, d.amplitude,
                          d.weights, d.scaling) for d in self.detours]
        if isinstance(self._profile, TimeOptimalProfile):
            return self._of_profile(self._profile.scaled(t0, self.duration * s), detours)
        via_times = t0 + (np.asarray(self.via_times) - t0) * s if len(self.via) else None
        return JointTrajectory(self.start, self.goal, self.duration * s, detours, t0=t0,
                               via=self.via if len(self.via) else None, via_times=via_times)

    def peaks(self) -> Array:
        """Exact maxima (3, 3) of ``|velocity|``, ``|acceleration|``, ``|jerk|`` (rows) per joint.

        Every extremum of the k-th derivative is an end of a piece (the motion's
        ends, the detour windows' edges, the via times) or a root of the
        (k+1)-th derivative: those are bracketed on a grid of each piece and
        solved (bisection and secant steps to 1e-13 s).  :meth:`peak_bounds` gives
        certified upper bounds.

        Returns
        -------
        ndarray, shape (3, 3)
            rad/s, rad/s^2, rad/s^3; row k-1 for the k-th derivative.
        """
        return self._peaks()[0].copy()

    def peak_bounds(self) -> Array:
        """Certified upper bounds (3, 3) of :meth:`peaks`.

        On every grid cell ``[a, b]`` the k-th derivative's magnitude is at most
        ``max(|f(a)|, |f(b)|, |f(root)|) + h^2 / 8 max|f''|`` (the error of linear
        interpolation), with ``max|f''|`` bounded by the profiles' exact peaks of
        the (k+2)-th derivative and ``sum |coefficient| omega^(k+2)`` for S*.
        """
        return self._peaks()[1].copy()

    def _pieces(self) -> Array:
        """Boundaries of the pieces on which the motion is smooth (C-infinity)."""
        edges = [self.t0, self.end_time, *self.via_times.tolist()]
        if isinstance(self._profile, TimeOptimalProfile):  # (the jerk steps at its phases)
            edges += self._profile.breaks.tolist()
        for d in self.detours:
            edges += [d.start_time, d.end_time]
        e = np.unique(np.clip(edges, self.t0, self.end_time))
        return e

    def _peaks(self) -> tuple[Array, Array]:
        cached = getattr(self, "_peak_cache", None)
        if cached is not None:
            return cached
        if not self.detours:  # closed form
            if self._profile is not None:
                exact = self._profile.peaks()
            else:
                exact = np.stack([np.abs(self.stroke) * normal_peak(k) / self.duration**k
                                  for k in (1, 2, 3)])
            result = (exact, exact.copy())
            self._peak_cache = result
            return result
        edges = self._pieces()
        best = np.zeros((3, 3))
        bound = np.zeros((3, 3))
        curv = self._curvature_bounds()  # (5,): bounds of |f^(k)| for k = 1..5, all joints
        for a, b in itertools.pairwise(edges):
            if b - a <= 0:
                continue
            n = _PEAK_GRID
            t = np.linspace(a, b, n + 1)
            # one-sided: evaluate just inside the piece, the derivatives jump at its edges
            eps = 1e-12 * max(1.0, abs(b))
            tt = t.copy()
            tt[0] = min(a + eps, b)
            tt[-1] = max(b - eps, a)
            der = self.derivatives(tt, 4)  # (5, n + 1, 3)
            h = (b - a) / n
            for k in (1, 2, 3):
                f, g = der[k], der[k + 1]  # the k-th derivative and its slope
                vals = np.abs(f)
                top = vals.max(axis=0)
                change = np.sign(g[:-1]) * np.sign(g[1:]) < 0  # (n, 3)
                cells, joints = np.nonzero(change)
                if len(cells):
                    roots = self._bracket_roots(tt[cells], tt[cells + 1], joints, k + 1,
                                                g[cells, joints], g[cells + 1, joints])
                    at = np.abs(self.derivatives(roots, k)[k][np.arange(len(roots)), joints])
                    np.maximum.at(top, joints, at)
                best[k - 1] = np.maximum(best[k - 1], top)
                cell_top = np.maximum(vals[:-1], vals[1:]).max(axis=0)
                bound[k - 1] = np.maximum(bound[k - 1], np.maximum(top, cell_top)
                                          + h * h / 8 * curv[k + 1])
        result = (best, np.maximum(bound, best))
        self._peak_cache = result
        return result

    def _bracket_roots(self, lo: Array, hi: Array, joints: NDArray[np.intp], order: int,
                       f_lo: Array, f_hi: Array) -> Array:
        """Roots (m,) of the ``order``-th derivative of joint ``joints`` in brackets (Illinois)."""
        lo, hi, f_lo, f_hi = lo.copy(), hi.copy(), f_lo.copy(), f_hi.copy()
        rows = np.arange(len(lo))
        x = 0.5 * (lo + hi)
        for _ in range(100):
            with np.errstate(divide="ignore", invalid="ignore"):
                x = np.where(f_hi != f_lo, hi - f_hi * (hi - lo) / (f_hi - f_lo), 0.5 * (lo + hi))
            x = np.where((x > lo) & (x < hi), x, 0.5 * (lo + hi))
            fx = self.derivatives(x, order)[order][rows, joints]
            left = np.sign(fx) == np.sign(f_lo)
            # Illinois: halve the value kept at the end that did not move
            f_hi = np.where(left, f_hi * 0.5, fx)
            hi = np.where(left, hi, x)
            f_lo = np.where(left, fx, f_lo * 0.5)
            lo = np.where(left, x, lo)
            if np.all(hi - lo <= 1e-13 * np.maximum(1.0, np.abs(x))):
                break
        return 0.5 * (lo + hi)

    def _curvature_bounds(self) -> Array:
        """Bounds (6,) of ``max_t |theta_j^(k)(t)|`` over joints, k = 0..5 (index k)."""
        base = np.zeros(6)
        if self._profile is not None:
            base[1:6] = self._profile.derivative_bounds(5)
        else:
            d = float(np.abs(self.stroke).max())
            base[1:6] = [d * normal_peak_any(k) / self.duration**k for k in range(1, 6)]
        extra = np.zeros(6)
        for d in self.detours:
            g = float(np.abs(d.gain(self.stroke)).max())
            extra = np.maximum(extra, [g * avoidance_bound(k) / d.duration**k for k in range(6)])
        return base + extra

    def limits_report(
        self,
        max_velocity: ArrayLike,
        max_acceleration: ArrayLike,
        max_jerk: ArrayLike,
        *,
        samples: int = 20001,
    ) -> LimitsReport:
        """Peak absolute velocity, acceleration, jerk per joint against limits (scalar or (3,)).

        Without detours the peaks are exact (normalised peaks of S times
        ``|stroke| / T^k``).  With detours they come from ``samples`` equally spaced
        samples plus the window edges, refined by a parabola through the largest
        sample and its neighbours.
        """
        lim = (_limits(max_velocity, "max_velocity"),
               _limits(max_acceleration, "max_acceleration"), _limits(max_jerk, "max_jerk"))
        samples = int(_finite_scalar(samples, "samples", positive=True))
        if not 3 <= samples <= MAX_SAMPLES:
            raise TrajectoryError(f"samples must be in 3..{MAX_SAMPLES}, got {samples}")
        if not self.detours:
            if self._profile is not None:
                return LimitsReport(*self._profile.peaks(), *lim, exact=True)
            peaks = [np.abs(self.stroke) * normal_peak(k) / self.duration**k for k in (1, 2, 3)]
            return LimitsReport(*peaks, *lim, exact=True)
        t = np.linspace(self.t0, self.end_time, int(samples))
        peaks = []
        for k in (1, 2, 3):
            vals = np.abs(self.at(t, k))
            i = np.clip(np.argmax(vals, axis=0), 1, len(t) - 2)
            y0, y1, y2 = (vals[i + s, np.arange(3)] for s in (-1, 0, 1))
            denom = y0 - 2 * y1 + y2
            shift = np.where(denom < 0, 0.5 * (y0 - y2) / np.where(denom < 0, denom, -1), 0.0)
            refined = self.at(t[i] + np.clip(shift, -1, 1) * (t[1] - t[0]), k)
            peaks.append(np.maximum(vals.max(axis=0), np.abs(np.diagonal(refined))))
        return LimitsReport(*peaks, *lim, exact=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description (rad, s)."""
        out = {"start": self.start.tolist(), "goal": self.goal.tolist(),
               "duration": self.duration, "t0": self.t0,
               "detours": [d.to_dict() for d in self.detours]}
        if len(self.via):
            out["via"], out["via_times"] = self.via.tolist(), self.via_times.tolist()
        if isinstance(self._profile, TimeOptimalProfile):
            out["profile"] = self._profile.to_dict()
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> JointTrajectory:
        """The trajectory of :meth:`to_dict`'s form."""
        if not isinstance(d, dict):
            raise TrajectoryError(f"a trajectory must be a dict, got {type(d).__name__}")
        detours = d.get("detours", [])
        if not isinstance(detours, list | tuple):
            raise TrajectoryError("detours must be a list of detours")
        try:
            if "profile" in d:
                traj = cls._of_profile(TimeOptimalProfile.from_dict(d["profile"]),
                                       [Detour.from_dict(x) for x in detours])
                if not (np.array_equal(traj.start, np.asarray(d["start"], dtype=float))
                        and np.array_equal(traj.goal, np.asarray(d["goal"], dtype=float))
                        and abs(traj.duration - float(d["duration"])) <= 1e-9):
                    raise TrajectoryError("the time-optimal profile's start, goal or "
                                          "duration differ from the trajectory's")
                return traj
            return cls(d["start"], d["goal"], d["duration"],
                       [Detour.from_dict(x) for x in detours], t0=d.get("t0", 0.0),
                       via=d.get("via"), via_times=d.get("via_times"))
        except (TypeError, ValueError) as exc:
            raise TrajectoryError(f"a trajectory must hold numbers ({exc})") from None
        except KeyError as exc:
            raise TrajectoryError(f"a trajectory needs {exc}") from None
