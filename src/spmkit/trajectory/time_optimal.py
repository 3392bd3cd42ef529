"""The jerk-limited time-optimal base motion (ruckig's), as an exact piecewise cubic.

:class:`TimeOptimalProfile` is the motion from rest at the start to rest at the
goal, through via points without stopping, that is shortest under per-joint
velocity, acceleration and jerk limits with the joints time-synchronised (they
start and arrive together): `ruckig <https://github.com/pantor/ruckig>`_
computes each segment (Berscheid and Kroeger, *Jerk-limited real-time trajectory
generation with arbitrary target states*, RSS 2021), and this module keeps its
phases (up to seven per joint and segment, each of constant jerk) and evaluates
them exactly.

Between two via points a segment is time-optimal for its boundary states; the
states at the via points are those of the 4-5-6-7 via chain (:mod:`.via`) at
its shortest duration within the limits, clipped into the limits, so that the
chain of time-optimal segments is never longer than the 4-5-6-7 chain (each
4-5-6-7 segment is a feasible motion between the same states).

Trade-off: the profile is C2 (position, velocity and acceleration continuous; the
jerk steps between phases), where the 4-5-6-7 profile is C3.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._numba import njit
from ..errors import SpmkitError, TrajectoryError
from .via import PointsProfile, ViaProfile, default_via_times, via_minimum_duration

__all__ = ["TimeOptimalProfile", "phase_derivatives", "ruckig_phases"]

Array = NDArray[np.float64]
#: The share of a limit a via point's velocity or acceleration may take (ruckig needs
#: target states strictly inside the limits)
_VIA_SHARE = 1.0 - 1e-9


class TimeOptimalProfile(PointsProfile):
    """A piecewise-cubic joint motion: per joint, phases of constant jerk.

    Build it with :meth:`compute` (ruckig) or :meth:`from_dict`; evaluate it with
    :meth:`derivatives`.

    Parameters
    ----------
    points : array_like, shape (K + 2, 3)
        Joint angles (rad): start, the K via points, goal.
    times : array_like, shape (K + 2,)
        The times (s) the motion is at each point: t0, the via times, the end.
    knots : sequence of 3 arrays, shape (n_j + 1,)
        Per joint, the times (s) its phases start and the last one ends
        (non-decreasing, from ``times[0]`` to ``times[-1]``).
    states : sequence of 3 arrays, shape (n_j + 1, 3)
        Per joint, position (rad), velocity (rad/s) and acceleration (rad/s^2) at
        each knot.
    jerks : sequence of 3 arrays, shape (n_j,)
        Per joint, the jerk (rad/s^3) of each phase.
    """

    kind = "time-optimal"
    #: The highest derivative that is continuous everywhere
    continuity = 2

    def __init__(self, points: ArrayLike, times: ArrayLike, knots: Any, states: Any,
                 jerks: Any) -> None:
        q = np.array(points, dtype=np.float64)
        t = np.array(times, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != 3 or len(q) < 2 or t.shape != (len(q),):
            raise TrajectoryError(f"time-optimal profile: points (K+2, 3) and times (K+2,), "
                                  f"got {q.shape} and {t.shape}")
        if not (np.isfinite(q).all() and np.isfinite(t).all() and np.all(np.diff(t) > 0)):
            raise TrajectoryError("time-optimal profile: points and times must be finite, "
                                  "the times increasing")
        if len(knots) != 3 or len(states) != 3 or len(jerks) != 3:
            raise TrajectoryError("time-optimal profile: knots, states and jerks per joint (3)")
        self.points, self.times = q, t
        rows: list[tuple[Array, Array, Array]] = []
        for j in range(3):
            k = np.array(knots[j], dtype=np.float64).reshape(-1)
            s = np.array(states[j], dtype=np.float64)
            jk = np.array(jerks[j], dtype=np.float64).reshape(-1)
            if len(k) < 2 or s.shape != (len(k), 3) or jk.shape != (len(k) - 1,):
                raise TrajectoryError(f"time-optimal profile, joint {j + 1}: knots (n+1,), "
                                      f"states (n+1, 3), jerks (n,), got {k.shape}, {s.shape}"
                                      f", {jk.shape}")
            if not (np.isfinite(k).all() and np.isfinite(s).all() and np.isfinite(jk).all()):
                raise TrajectoryError(f"time-optimal profile, joint {j + 1}: not finite")
            if np.any(np.diff(k) < 0) or abs(k[0] - t[0]) > 1e-9 or abs(k[-1] - t[-1]) > 1e-9:
                raise TrajectoryError(f"time-optimal profile, joint {j + 1}: its knots must "
                                      f"rise from {t[0]:.6g} to {t[-1]:.6g} s")
            rows.append((k, s, jk))
        if len({len(k) for k, _, _ in rows}) != 1:
            raise TrajectoryError("time-optimal profile: every joint needs as many phases")
        #: per joint (rows): knots (3, m + 1), states (3, m + 1, 3), jerks (3, m)
        self.knots = np.ascontiguousarray(np.stack([r[0] for r in rows]))
        self.states = np.ascontiguousarray(np.stack([r[1] for r in rows]))
        self.jerks = np.ascontiguousarray(np.stack([r[2] for r in rows]))
        for arr in (self.points, self.times, self.knots, self.states, self.jerks):
            arr.setflags(write=False)
        self._peaks: Array | None = None

    # ------------------------------------------------------------ construction
    @classmethod
    def compute(cls, points: ArrayLike, max_velocity: ArrayLike, max_acceleration: ArrayLike,
                max_jerk: ArrayLike, t0: float = 0.0) -> TimeOptimalProfile:
        """The time-optimal motion through ``points`` (K + 2, 3) from rest to rest within
        per-joint limits (each a number or (3,), > 0), starting at ``t0`` (s).

        Raises
        ------
        SpmkitError
            ruckig is not installed (the extra ``online``).
        TrajectoryError
            ruckig finds no motion (it does for any finite input within its range).
        """
        try:
            import ruckig
        except ImportError:
            raise SpmkitError("the time-optimal profile needs ruckig: "
                              "pip install 'spmkit[online]'") from None
        q = np.asarray(points, dtype=np.float64)
        lim = [np.broadcast_to(np.asarray(x, dtype=np.float64), (3,)).copy()
               for x in (max_velocity, max_acceleration, max_jerk)]
        vel, acc = _via_states(q, *lim)
        knots, states, jerks = [np.full((3, 1), t0)], [np.zeros((3, 1, 3))], []
        states[0][:, 0, 0] = q[0]
        times = [t0]
        for i in range(len(q) - 1):
            traj, phases = _segment(ruckig, q[i], vel[i], acc[i], q[i + 1], vel[i + 1],
                                    acc[i + 1], lim)
            start, end = times[-1], times[-1] + traj.duration
            # each joint's phases end when the segment does, at the state asked there
            k = np.minimum(start + phases[0], end)
            k[:, -1] = end
            st = phases[1].copy()
            st[:, -1] = np.stack([q[i + 1], vel[i + 1], acc[i + 1]], axis=1)
            knots.append(k[:, 1:])
            states.append(st[:, 1:])
            jerks.append(phases[2])
            times.append(end)
        knots, states, jerks = (np.concatenate(x, axis=1) for x in (knots, states, jerks))
        return cls(q, times, knots, states, jerks)

    # ------------------------------------------------------------ the motion
    @property
    def duration(self) -> float:
        """Seconds from the start to the goal."""
        return float(self.times[-1] - self.times[0])

    @property
    def breaks(self) -> Array:
        """Every joint's phase boundaries (sorted, unique): where the jerk may step."""
        return np.unique(self.knots)

    def derivatives(self, t: Array, max_derivative: int) -> Array:
        """Position and derivatives 0..max_derivative (D+1, ..., 3) at times t; rest
        outside ``[times[0], times[-1]]``; derivatives above 3 are 0 (inside a phase)."""
        tt = np.asarray(t, dtype=np.float64)
        flat = tt.ravel()
        out = phase_derivatives(self.knots, self.states, self.jerks,
                                np.ascontiguousarray(flat), int(max_derivative))
        before, after = flat < self.times[0], flat > self.times[-1]
        out[1:, before | after] = 0.0
        out[0, before], out[0, after] = self.points[0], self.points[-1]
        return out.reshape((max_derivative + 1,) + tt.shape + (3,))

    def peaks(self) -> Array:
        """Exact peaks (3, 3): ``max_t |q^(k)_j(t)|`` for k = 1, 2, 3 (rows) and joints j
        (the velocity's at the knots and where the acceleration crosses 0 inside a
        phase, the acceleration's at the knots, the jerk's of every phase)."""
        if self._peaks is None:
            out = np.zeros((3, 3))
            for j in range(3):
                k, s, jk = self.knots[j], self.states[j], self.jerks[j]
                h = np.diff(k)
                live = h > 0
                v, a = s[:-1, 1], s[:-1, 2]
                with np.errstate(divide="ignore", invalid="ignore"):
                    r = np.where(jk != 0, -a / jk, -1.0)
                inside = live & (r > 0) & (r < h)
                v_in = v + r * (a + r * jk / 2)
                out[0, j] = max(np.abs(s[:, 1]).max(), np.abs(v_in[inside]).max(initial=0.0))
                out[1, j] = np.abs(s[:, 2]).max()
                out[2, j] = np.abs(jk[live]).max(initial=0.0)
            self._peaks = out
        return self._peaks.copy()

    def derivative_bounds(self, highest: int) -> Array:
        """Maxima (highest,) over the joints and the motion of ``|q^(k)|``, k = 1..highest,
        inside the phases (0 above the jerk)."""
        out = np.zeros(highest)
        m = min(highest, 3)
        out[:m] = self.peaks().max(axis=1)[:m]
        return out

    def scaled(self, t0: float, duration: float) -> TimeOptimalProfile:
        """The same path on ``[t0, t0 + duration]``, uniformly time-scaled (the k-th
        derivative by ``(self.duration / duration)**k``)."""
        f = duration / self.duration
        rate = np.array([1.0, 1.0 / f, 1.0 / f**2])
        return TimeOptimalProfile(
            self.points, t0 + (self.times - self.times[0]) * f,
            [t0 + (k - self.times[0]) * f for k in self.knots],
            [s * rate for s in self.states], [jk / f**3 for jk in self.jerks])

    # ------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """JSON form: the points, times and every joint's phases (s, rad, rad/s^k)."""
        return {"kind": self.kind, "points": self.points.tolist(), "times": self.times.tolist(),
                "joints": [{"knots": k.tolist(), "states": s.tolist(), "jerks": jk.tolist()}
                           for k, s, jk in zip(self.knots, self.states, self.jerks,
                                               strict=True)]}

    @classmethod
    def from_dict(cls, d: Any) -> TimeOptimalProfile:
        """The profile of :meth:`to_dict`'s form (checked: a TrajectoryError if not)."""
        if not isinstance(d, dict) or d.get("kind") != cls.kind:
            raise TrajectoryError("a profile must be a dict with kind 'time-optimal'")
        joints = d.get("joints")
        if not isinstance(joints, list) or len(joints) != 3 or not all(
                isinstance(x, dict) for x in joints):
            raise TrajectoryError("a time-optimal profile needs 'joints': 3 dicts")
        try:
            return cls(d["points"], d["times"], [x["knots"] for x in joints],
                       [x["states"] for x in joints], [x["jerks"] for x in joints])
        except KeyError as exc:
            raise TrajectoryError(f"a time-optimal profile needs {exc}") from None
        except (TypeError, ValueError) as exc:
            raise TrajectoryError(f"a time-optimal profile must hold numbers ({exc})") from None


@njit(cache=True)
def phase_derivatives(knots: Array, states: Array, jerks: Array, t: Array,
                      max_derivative: int) -> Array:
    """Derivatives 0..max_derivative (D+1, n, 3) at times t (n,) of per-joint phases of
    constant jerk: ``knots`` (3, m + 1) (non-decreasing per joint), ``states`` (3, m + 1,
    3) (position, velocity, acceleration at each knot), ``jerks`` (3, m); a time outside
    the knots takes the nearest phase's end state (compiled: the tracker samples its
    stops with it)."""
    n, m = t.size, jerks.shape[1]
    out = np.zeros((max_derivative + 1, n, 3))
    for j in range(3):
        k = knots[j]
        for r in range(n):
            i = min(max(np.searchsorted(k, t[r], side="right") - 1, 0), m - 1)
            h = min(max(t[r] - k[i], 0.0), k[i + 1] - k[i])
            p, v, a, jj = states[j, i, 0], states[j, i, 1], states[j, i, 2], jerks[j, i]
            out[0, r, j] = p + h * (v + h * (a / 2 + h * jj / 6))
            if max_derivative >= 1:
                out[1, r, j] = v + h * (a + h * jj / 2)
            if max_derivative >= 2:
                out[2, r, j] = a + h * jj
            if max_derivative >= 3:
                out[3, r, j] = jj
    return out


def ruckig_phases(traj: Any) -> tuple[Array, Array, Array] | None:
    """The per-joint phases (knots from 0 (3, 8), states (3, 8, 3), jerks (3, 7)) of a
    one-segment ruckig trajectory, or None where it has brake or accel pre-phases (then
    ask ruckig)."""
    knots, states, jerks = np.zeros((3, 8)), np.empty((3, 8, 3)), np.empty((3, 7))
    for j, prof in enumerate(traj.profiles[0]):
        if prof.brake.duration != 0.0 or prof.accel.duration != 0.0:
            return None
        np.cumsum(prof.t, out=knots[j, 1:])
        states[j, :, 0], states[j, :, 1], states[j, :, 2] = prof.p, prof.v, prof.a
        jerks[j] = prof.j
    return knots, states, jerks


def _via_states(q: Array, vmax: Array, amax: Array, jmax: Array) -> tuple[Array, Array]:
    """Velocities and accelerations (K + 2, 3) at the points: rest at the ends; at a via
    point the 4-5-6-7 via chain's at its shortest duration within the limits, clipped."""
    vel, acc = np.zeros_like(q), np.zeros_like(q)
    if len(q) > 2:
        fractions = default_via_times(q, 0.0, 1.0)
        f = np.r_[0.0, fractions, 1.0]
        duration = via_minimum_duration(q, f, vmax, amax, jmax)
        chain = ViaProfile(q, duration * f)
        d = chain.knot_derivatives  # (knot, order, joint)
        vel[1:-1] = np.clip(d[1:-1, 1], -_VIA_SHARE * vmax, _VIA_SHARE * vmax)
        acc[1:-1] = np.clip(d[1:-1, 2], -_VIA_SHARE * amax, _VIA_SHARE * amax)
    return vel, acc


def _segment(ruckig: Any, q0: Array, v0: Array, a0: Array, q1: Array, v1: Array, a1: Array,
             lim: list[Array]) -> tuple[Any, tuple[Array, Array, Array]]:
    """ruckig's time-synchronised time-optimal motion between two states and its phases
    (:func:`ruckig_phases`); where it finds
    none, the target's acceleration is dropped, then its velocity halved down to rest (a
    motion from a state within the limits to rest always exists)."""
    otg = ruckig.Ruckig(3)
    inp = ruckig.InputParameter(3)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = (x.tolist() for x in lim)
    inp.synchronization = ruckig.Synchronization.Time
    inp.current_position, inp.current_velocity = q0.tolist(), v0.tolist()
    inp.current_acceleration = a0.tolist()
    inp.target_position = q1.tolist()
    tries = [(v1, a1), (v1, np.zeros(3))] + [(v1 * 0.5**n, np.zeros(3)) for n in range(1, 6)]
    tries.append((np.zeros(3), np.zeros(3)))
    for v, a in tries:
        inp.target_velocity, inp.target_acceleration = v.tolist(), a.tolist()
        traj = ruckig.Trajectory(3)
        try:
            res = otg.calculate(inp, traj)
        except ruckig.RuckigError:
            continue
        if res not in (ruckig.Result.Working, ruckig.Result.Finished):
            continue
        phases = ruckig_phases(traj)  # (None: pre-phases, a target outside the limits)
        if phases is not None:
            v1[:], a1[:] = v, a  # (the state the next segment starts from)
            return traj, phases
    raise TrajectoryError(f"ruckig finds no time-optimal motion from {q0.tolist()} to "
                          f"{q1.tolist()}")
