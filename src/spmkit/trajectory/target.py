"""Target motions for the tracker: timed poses, or a Lissajous scan (ZYX Euler, rad).

A scenario's ``[target]`` table gives one (:func:`target_from_dict`):

* ``kind = "poses"``: ``times`` (s, increasing, from 0) and ``poses`` (one per
  time), ``interpolation = "linear"`` (default) or ``"cubic"`` (a C2 spline,
  at rest at both ends), each Euler angle taken the short way from the last;
  before the first time the first pose, after the last one the last pose;
* ``kind = "lissajous"``: ``center`` + ``amplitudes`` x sin(2 pi ``frequencies`` t +
  ``phases``) per Euler angle.

``duration`` (s): how long the loop is simulated (default: the last time + 1 s
for poses; required for a scan).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError
from ..rotations import euler_to_matrix, matrix_to_euler, wrap_angle

__all__ = ["MAX_TARGET_POSES", "MAX_TRACK_DURATION", "Lissajous", "TimedPoses",
           "target_from_dict"]

Array = NDArray[np.float64]
#: poses of a timed target at most
MAX_TARGET_POSES = 100_000
#: s: longest simulated loop
MAX_TRACK_DURATION = 3600.0
_TWO_PI = 2.0 * np.pi


def principal_euler(euler: Array) -> Array:
    """The principal ZYX form (..., 3) of Euler triples (the same rotations)."""
    return matrix_to_euler(euler_to_matrix(euler))


@dataclass(frozen=True, eq=False)
class TimedPoses:
    """Poses (K, 3) at times (K,) s, interpolated ``"linear"`` or ``"cubic"``."""

    times: Array
    poses: Array
    interpolation: str = "linear"
    duration: float = 0.0

    def __post_init__(self) -> None:
        t = _finite(self.times, "times", 1)
        p = _finite(self.poses, "poses", 2)
        if p.shape != (len(t), 3) or not len(t):
            raise InvalidInputError(f"give one pose (3 angles) per time, got times "
                                    f"{t.shape} and poses {p.shape}")
        if (np.diff(t) <= 0).any():
            raise InvalidInputError("times must increase strictly")
        if self.interpolation not in ("linear", "cubic"):
            raise InvalidInputError(f"interpolation must be 'linear' or 'cubic', got "
                                    f"{self.interpolation!r}")
        object.__setattr__(self, "duration", _duration(self.duration, float(t[-1]) + 1.0))
        # the short way: each pose (in its principal form: a twin triple is the same
        # rotation) the representative nearest the previous one
        p = principal_euler(p)
        for k in range(1, len(p)):
            p[k] = p[k - 1] + wrap_angle(p[k] - p[k - 1])
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "poses", p)
        if self.interpolation == "cubic" and len(t) > 1:
            from scipy.interpolate import CubicSpline

            object.__setattr__(self, "_spline", CubicSpline(t, p, bc_type="clamped"))

    def at(self, t: ArrayLike) -> tuple[Array, Array]:
        """Poses and ZYX Euler rates (..., 3) at times t (...) s."""
        t = np.asarray(t, dtype=np.float64)
        ts, ps = self.times, self.poses
        if len(ts) == 1:
            return (np.broadcast_to(principal_euler(ps[0]), t.shape + (3,)).copy(),
                    np.zeros(t.shape + (3,)))
        c = np.clip(t, ts[0], ts[-1])
        moving = ((t > ts[0]) & (t < ts[-1]))[..., None]
        if self.interpolation == "cubic":
            s = self.__dict__["_spline"]
            return principal_euler(s(c)), np.where(moving, s(c, 1), 0.0)
        k = np.clip(np.searchsorted(ts, c, side="right") - 1, 0, len(ts) - 2)
        span = ts[k + 1] - ts[k]
        rate = (ps[k + 1] - ps[k]) / span[..., None]
        pose = ps[k] + rate * (c - ts[k])[..., None]
        return principal_euler(pose), np.where(moving, rate, 0.0)

    def to_dict(self) -> dict[str, Any]:
        """The ``[target]`` table (rad)."""
        return {"kind": "poses", "times": self.times.tolist(),
                "poses": principal_euler(self.poses).tolist(),
                "interpolation": self.interpolation, "duration": self.duration}


@dataclass(frozen=True, eq=False)
class Lissajous:
    """``center + amplitudes sin(2 pi frequencies t + phases)`` (each (3,): rad, Hz, rad)."""

    center: Array
    amplitudes: Array
    frequencies: Array
    phases: Array
    duration: float

    def __post_init__(self) -> None:
        for name in ("center", "amplitudes", "frequencies", "phases"):
            v = _finite(getattr(self, name), name, 1)
            if v.shape != (3,):
                raise InvalidInputError(f"{name} must be 3 numbers, got shape {v.shape}")
            object.__setattr__(self, name, v)
        if (self.amplitudes < 0).any() or (self.frequencies < 0).any():
            raise InvalidInputError("amplitudes and frequencies must be >= 0")
        object.__setattr__(self, "duration", _duration(self.duration, None))

    def at(self, t: ArrayLike) -> tuple[Array, Array]:
        """Poses and ZYX Euler rates (..., 3) at times t (...) s."""
        t = np.asarray(t, dtype=np.float64)[..., None]
        w = _TWO_PI * self.frequencies
        arg = w * t + self.phases
        return (principal_euler(self.center + self.amplitudes * np.sin(arg)),
                self.amplitudes * w * np.cos(arg))

    def to_dict(self) -> dict[str, Any]:
        """The ``[target]`` table (rad, Hz)."""
        return {"kind": "lissajous", "center": self.center.tolist(),
                "amplitudes": self.amplitudes.tolist(),
                "frequencies": self.frequencies.tolist(), "phases": self.phases.tolist(),
                "duration": self.duration}


def _finite(v: Any, name: str, ndim: int) -> Array:
    """A finite float array of ``ndim`` dimensions, or InvalidInputError."""
    if isinstance(v, str | bytes) or (isinstance(v, np.ndarray) and v.dtype.kind not in "iuf"):
        raise InvalidInputError(f"{name} must be numbers, got {type(v).__name__}")
    try:
        a = np.array(v, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{name} must be numbers") from None
    if a.ndim != ndim or not np.isfinite(a).all():
        raise InvalidInputError(f"{name} must be a finite array of {ndim} dimension(s)")
    return a


def _duration(value: Any, default: float | None) -> float:
    """A duration in (0, MAX_TRACK_DURATION + 1] s (``default`` for 0 or None)."""
    if (value is None or (isinstance(value, int | float) and not isinstance(value, bool)
                          and value == 0)) and default is not None:
        return default
    from .._validation import check_number

    return check_number(value, "duration", positive=True, high=MAX_TRACK_DURATION + 1.0)


def target_from_dict(table: Any, ck: Any, scale: float = 1.0) -> TimedPoses | Lissajous:
    """The target of a ``[target]`` table (angles times ``scale`` to rad).

    Parameters
    ----------
    table : dict
    ck : Checker
        The scenario file's checker (messages name the file and field).
    scale : float
        pi / 180 for a file in degrees.

    Raises
    ------
    ScenarioError
    """
    kind = table.get("kind", "poses") if isinstance(table, dict) else None
    if kind == "lissajous":
        t = ck.table(table, "target", {"kind", "center", "amplitudes", "frequencies",
                                       "phases", "duration"})
        for key in ("center", "amplitudes", "frequencies", "duration"):
            if key not in t:
                raise ck.fail(f"target.{key}", "is missing")
        vec = {k: ck.vector(t[k], f"target.{k}", scale=scale, max_abs=100.0)
               for k in ("center", "amplitudes")}
        freq = ck.vector(t["frequencies"], "target.frequencies", max_abs=1000.0, unit="Hz")
        if (freq < 0).any() or (vec["amplitudes"] < 0).any():
            raise ck.fail("target", "amplitudes and frequencies must be >= 0")
        phases = (ck.vector(t["phases"], "target.phases", scale=scale, max_abs=100.0)
                  if "phases" in t else np.zeros(3))
        duration = ck.number(t["duration"], "target.duration", positive=True,
                             below=MAX_TRACK_DURATION + 1e-9)
        return Lissajous(vec["center"], vec["amplitudes"], freq, phases, duration)
    if kind != "poses":
        raise ck.fail("target.kind", f"must be 'poses' or 'lissajous', got {kind!r}")
    t = ck.table(table, "target", {"kind", "times", "poses", "interpolation", "duration"})
    for key in ("times", "poses"):
        if key not in t:
            raise ck.fail(f"target.{key}", "is missing")
    times, poses = t["times"], t["poses"]
    if not isinstance(times, list) or not isinstance(poses, list) or not times:
        raise ck.fail("target", "times and poses must be non-empty arrays")
    if len(times) > MAX_TARGET_POSES or len(times) != len(poses):
        raise ck.fail("target", f"give one pose per time (at most {MAX_TARGET_POSES}), got "
                                f"{len(times)} times and {len(poses)} poses")
    ts = np.array([ck.number(x, f"target.times[{k}]", nonneg=True,
                             below=MAX_TRACK_DURATION + 1e-9) for k, x in enumerate(times)])
    if (np.diff(ts) <= 0).any():
        raise ck.fail("target.times", "must increase strictly")
    ps = ck.matrix(poses, "target.poses", scale=scale, max_abs=100.0)
    interp = t.get("interpolation", "linear")
    ck.choice(interp, "target.interpolation", ("linear", "cubic"))
    duration = ck.number(t.get("duration", float(ts[-1]) + 1.0), "target.duration",
                         positive=True, below=MAX_TRACK_DURATION + 1.0 + 1e-9)
    return TimedPoses(ts, ps, interp, duration)

