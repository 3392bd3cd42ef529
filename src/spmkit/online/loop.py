"""The control loop simulated: a tracker follows a target motion at its rate.

:func:`track` calls :meth:`~spmkit.online.Tracker.step` once per period with the
target's pose and rate at that time, and keeps every set-point, the compute time
of each call, and the target (:class:`TrackResult`).
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from ..rotations import geodesic_distance
from .tracker import STATUSES, Tracker

__all__ = ["MAX_TICKS", "TrackResult", "track"]

Array = NDArray[np.float64]
#: periods of one simulated loop at most
MAX_TICKS = 2_000_000


@dataclass(frozen=True)
class TrackResult:
    """A simulated loop, one row per period (N periods; joint space in rad).

    Attributes
    ----------
    time : ndarray, shape (N,)
        s, the set-point's time (the first period ends at dt).
    position, velocity, acceleration : ndarray, shape (N, 3)
        The set-points.
    pose, target : ndarray, shape (N, 3)
        The commanded pose (FK in the tracked mode) and the target, ZYX Euler (rad).
    status, reason : ndarray of str objects, shape (N,)
        Each period's status (:data:`~spmkit.online.STATUSES`) and why.
    kci, clearance : ndarray, shape (N,)
        KCI of the set-point; its smallest ``distance - radius`` to a ball (rad).
    compute : ndarray, shape (N,)
        s, the wall time of each :meth:`~spmkit.online.Tracker.step`.
    start : ndarray, shape (3, 3)
        The state before the first period (position, velocity, acceleration).
    limits : Limits
    dt : float
        s.
    margins : dict
        Per constraint of the tracker's :attr:`~spmkit.online.Tracker.constraints` (by
        name), its smallest margin (N,) at each set-point.
    """

    time: Array
    position: Array
    velocity: Array
    acceleration: Array
    pose: Array
    target: Array
    status: NDArray[np.object_]
    reason: NDArray[np.object_]
    kci: Array
    clearance: Array
    compute: Array
    start: Array
    limits: Any
    dt: float
    margins: dict[str, Array] = field(default_factory=dict)

    @property
    def tracking_error(self) -> Array:
        """Rotation angle (N,) rad between the commanded pose and the target."""
        return geodesic_distance(self.pose, self.target)

    @property
    def jerk(self) -> Array:
        """The change of acceleration over each period / dt (N, 3) rad/s^3."""
        a = np.vstack([self.start[2][None], self.acceleration])
        return np.diff(a, axis=0) / self.dt

    def limit_ratios(self) -> dict[str, float]:
        """The largest ``|x| / limit`` over periods and joints of velocity, acceleration and
        jerk (those limited)."""
        out = {}
        for name, x, lim in (("velocity", self.velocity, self.limits.max_velocity),
                             ("acceleration", self.acceleration, self.limits.max_acceleration),
                             ("jerk", self.jerk, self.limits.max_jerk)):
            if lim is not None and len(x):
                out[name] = float(np.max(np.abs(x) / lim))
        return out

    def status_counts(self) -> dict[str, int]:
        """Periods per status."""
        return {s: int(np.sum(self.status == s)) for s in STATUSES}

    def summary(self) -> dict[str, Any]:
        """The JSON summary: limit ratios, tracking error, KCI, clearance, statuses and the
        compute time per period (p50, p99, max, in ms)."""
        err = self.tracking_error
        ms = 1e3 * self.compute
        finite = self.clearance[np.isfinite(self.clearance)]
        return {
            "periods": len(self.time), "rate_hz": 1.0 / self.dt,
            "duration": float(self.time[-1]) if len(self.time) else 0.0,
            "limit_ratios": self.limit_ratios(),
            "tracking_error": {"final": float(err[-1]) if len(err) else None,
                               "median": float(np.median(err)) if len(err) else None,
                               "max": float(err.max()) if len(err) else None},
            "min_kci": float(self.kci.min()) if len(self.kci) else None,
            "min_clearance": float(finite.min()) if len(finite) else None,
            "min_margins": {name: float(m.min()) for name, m in self.margins.items()},
            "statuses": self.status_counts(),
            "compute_ms": {"p50": float(np.median(ms)) if len(ms) else None,
                           "p99": float(np.percentile(ms, 99)) if len(ms) else None,
                           "max": float(ms.max()) if len(ms) else None,
                           "overruns": int((ms > 1e3 * self.dt).sum())},
        }

    def rows(self) -> tuple[list[str], Array]:
        """CSV columns and the numeric rows (N, 20); the status is column ``status_code``
        (its index in :data:`~spmkit.online.STATUSES`)."""
        names = (["time"] + [f"{k}{j}" for k in ("theta", "velocity", "acceleration")
                             for j in (1, 2, 3)]
                 + [f"pose_{a}" for a in ("phi", "theta", "psi")]
                 + [f"target_{a}" for a in ("phi", "theta", "psi")]
                 + ["kci", "clearance", "tracking_error", "status_code", "compute_s"])
        code = np.array([STATUSES.index(s) for s in self.status], dtype=np.float64)
        data = np.column_stack([self.time, self.position, self.velocity, self.acceleration,
                                self.pose, self.target, self.kci, self.clearance,
                                self.tracking_error, code, self.compute])
        return names, data


def track(tracker: Tracker, target: Any, duration: float | None = None) -> TrackResult:
    """Run the loop: one :meth:`Tracker.step` per period toward a target motion.

    Parameters
    ----------
    tracker : Tracker
        Already reset (its state is the start).
    target : TimedPoses or Lissajous
        :mod:`spmkit.trajectory.target`; its rate is passed as the target velocity.
    duration : float, optional
        s (default: the target's).

    Returns
    -------
    TrackResult
    """
    from ..trajectory.target import Lissajous, TimedPoses

    if not isinstance(tracker, Tracker):
        raise InvalidInputError(f"tracker must be a Tracker, got {type(tracker).__name__}")
    if not isinstance(target, TimedPoses | Lissajous):
        raise InvalidInputError(f"target must be a TimedPoses or Lissajous, got "
                                f"{type(target).__name__}")
    from .._validation import check_number

    duration = check_number(target.duration if duration is None else duration, "duration",
                            positive=True)
    n = int(np.ceil(duration * tracker.rate_hz - 1e-9))
    if n < 1:
        raise InvalidInputError(f"duration {duration:g} s is shorter than one period "
                                f"({tracker.dt:g} s)")
    if n > MAX_TICKS:
        raise InvalidInputError(f"{n} periods, more than the limit of {MAX_TICKS}")
    start = np.array(tracker.state)
    times = (np.arange(n) + 1) * tracker.dt
    # the target the loop sees at the start of each period
    poses, rates = target.at(times - tracker.dt)
    rec = {k: np.empty((n, 3)) for k in ("position", "velocity", "acceleration", "pose")}
    status, reason = [], []
    kci, clearance, compute = np.empty(n), np.empty(n), np.empty(n)
    margins = {c.name: np.empty(n) for c, _, _ in tracker.constraints.items}
    clock = time.perf_counter
    gc.collect()
    gc.freeze()  # the objects of the set-up are not scanned during the loop: no long pauses
    try:
        for k in range(n):
            t0 = clock()
            sp = tracker.step(poses[k], rates[k])
            compute[k] = clock() - t0
            rec["position"][k], rec["velocity"][k] = sp.position, sp.velocity
            rec["acceleration"][k], rec["pose"][k] = sp.acceleration, sp.pose
            status.append(sp.status)
            reason.append(sp.reason)
            kci[k], clearance[k] = sp.kci, sp.clearance
            for name, value in sp.margins.items():
                margins[name][k] = value
    finally:
        gc.unfreeze()
    # (object arrays: references to the few distinct strings, not n fixed-width copies)
    return TrackResult(time=times, target=poses, status=np.array(status, dtype=object),
                       reason=np.array(reason, dtype=object), kci=kci, clearance=clearance,
                       compute=compute, start=start, limits=tracker.limits, dt=tracker.dt,
                       margins=margins, **rec)
