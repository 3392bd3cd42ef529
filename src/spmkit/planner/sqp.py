"""One avoidance detour by SQP (paper Sec. 7): weights (alpha, beta, gamma) at increasing L.

For a conflict, the window ``[t0*, t0* + T*]`` is centred on the time ``t_c`` of
closest approach (in joint space, near the conflict) of the current path to the
conflict's joint-space position ``theta_ref``: the IK of an obstacle's centre;
for a singular point (whose IK is meaningless) or a KCI conflict, the path
point of the worst violation.  For each amplitude L of the schedule
(the paper starts at L = 0 and increases it while a collision remains),
``scipy.optimize.minimize(method="SLSQP")`` finds the weights, bounded by
``|w_j| <= max_weight``, that

* minimise the detour length inside the window (Eqs. 17-18; or Eq. 13's
  three-segment form ``|L1| + |L2| + |L3|``: window start to the crossing of P,
  the in-plane offset of that crossing from ``theta_ref``, crossing to window end),
* subject to the plane of Eq. (14), ``n . (theta_new(t_c) - theta_ref) = 0`` with
  ``n`` the unit tangent of the path at ``t_c`` (the new path meets P at the time
  the old path did: the deflection is perpendicular to the motion),
* and clearance ``>= radius + margin`` to every ball and ``KCI >= min_kci`` at
  every window sample -- except where a violation of the current path runs across
  a window edge (S* vanishes there, so no detour in this window can clear it):
  there the detour must only not make it worse, and a later window handles it.

SLSQP runs from several starts (deflections of maximal size in the plane P, to
both sides).  Among the feasible local optima the planner keeps, as the paper,
the one of highest mean KCI in the window among those at most
``kci_length_tolerance`` longer than the shortest.  The first L with a feasible
solution ends the search.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from ..rotations import wrap_angle
from ..trajectory.joint import Detour, JointTrajectory
from ..trajectory.profiles import avoidance_term
from .conflicts import Conflict, PathEvaluator

__all__ = ["DetourSolution", "optimize_detour", "place_window"]

Array = NDArray[np.float64]
SAFETY = 2e-3  # rad (and KCI units): extra margin at planning samples, for between-sample motion


@dataclass(frozen=True)
class DetourSolution:
    """The chosen detour and how it was found."""

    detour: Detour
    conflict: Conflict
    length: float  # objective value (rad)
    mean_kci: float  # over the window samples
    min_margin: float
    tried: tuple[tuple[float, int, int], ...]  # (L, starts run, feasible solutions)
    evaluations: int


def place_window(conflict_time: float, length: float, traj: JointTrajectory) -> tuple[float, float]:
    """A window of ``length`` centred on ``conflict_time``, shifted to fit in the trajectory
    and beside the existing windows. Returns (start, length); raises ValueError if none fits."""
    lo, hi = traj.t0, traj.end_time
    length = min(length, traj.duration)
    busy = sorted((d.start_time, d.end_time) for d in traj.detours)
    free = []
    cur = lo
    for a, b in busy:
        if a > cur:
            free.append((cur, a))
        cur = max(cur, b)
    if hi > cur:
        free.append((cur, hi))
    best = None
    for a, b in free:
        if b - a < length - 1e-12:
            continue
        start = min(max(conflict_time - length / 2, a), b - length)
        cost = abs(start + length / 2 - conflict_time)
        if best is None or cost < best[0]:
            best = (cost, start)
    if best is None:
        raise ValueError(f"no free window of {length:.3g} s near t = {conflict_time:.3f} s")
    return best[1], length


def _reference(evaluator: PathEvaluator, traj: JointTrajectory, conflict: Conflict,
               times: Array, theta: Array) -> tuple[float, Array, Array]:
    """(t_c, theta_ref, n): closest approach time, conflict position and path tangent."""
    s = evaluator.scenario
    near = theta[np.argmin(np.abs(times - conflict.t_worst))]
    ball = s.balls[conflict.ball] if conflict.ball is not None else None
    if ball is not None and ball.kind == "obstacle":
        # the obstacle's joint-space position: IK of its centre, unwrapped next to the path
        ref = s.robot.ik(np.array(ball.center), s.working_mode, on_invalid="nan")
        ref = near + wrap_angle(ref - near) if np.isfinite(ref).all() else near
    else:
        # a singular point's IK is meaningless (the joint angles jump there), and a KCI
        # conflict has no position: use the path point of the worst violation
        ref = near
    # closest approach in joint space, searched around the conflict only
    half = s.avoidance_duration / 2
    around = (times >= conflict.t_start - half) & (times <= conflict.t_end + half)
    idx = np.flatnonzero(around)
    k = int(idx[np.argmin(np.linalg.norm(theta[idx] - ref, axis=1))])
    t_c = float(times[k])
    vel = traj.at(t_c, 1)
    n = vel / np.linalg.norm(vel) if np.linalg.norm(vel) > 1e-9 else traj.stroke / max(
        np.linalg.norm(traj.stroke), 1e-12)
    return t_c, ref, n


def optimize_detour(evaluator: PathEvaluator, traj: JointTrajectory, conflict: Conflict,
                    rate: float) -> DetourSolution | None:
    """Find the detour that removes ``conflict`` from ``traj`` (None if nothing works).

    Windows are tried in order: length T* centred on the closest approach (the
    paper), the same shifted by -T*/4 and +T*/4, then the same three placements
    with T*/2 and T*/4 (an extension: when conflicts cluster closer than T*, one
    hump cannot clear them all, shorter windows can take them one at a time).
    """
    s = evaluator.scenario
    times = traj.times(rate)
    theta = traj.at(times)
    t_c, ref, n = _reference(evaluator, traj, conflict, times, theta)
    lengths = [s.avoidance_duration * f for f in (1.0, 0.5, 0.25)]
    seen: set[tuple[float, float]] = set()
    for length in lengths:
        for shift in (0.0, -0.25, 0.25):
            try:
                t0, t_star = place_window(t_c + shift * length, length, traj)
            except ValueError:
                continue
            key = (round(t0, 9), round(t_star, 9))
            if key in seen:
                continue
            seen.add(key)
            sol = _solve_window(evaluator, traj, conflict, rate, t0, t_star, t_c, ref, n)
            if isinstance(sol, DetourSolution):
                return sol
    return None


def _solve_window(evaluator: PathEvaluator, traj: JointTrajectory, conflict: Conflict,
                  rate: float, t0: float, t_star: float, t_c: float, ref: Array,
                  n: Array) -> DetourSolution | list[tuple[float, int, int]]:
    """SQP over the L schedule in one window: the solution, or what was tried."""
    s = evaluator.scenario
    o = s.options
    wt = np.linspace(t0, t0 + t_star, max(int(np.ceil(t_star * rate)) + 1, 9))
    base = traj.at(wt)
    base_c = traj.at(t_c)
    shape = avoidance_term((wt - t0) / t_star)[:, None]  # S*(tau*) at the window samples
    shape_c = float(avoidance_term((t_c - t0) / t_star))
    wmax = o.weight_bound()
    stroke = traj.stroke
    gain_unit = stroke if o.scaling == "paper" else np.ones(3)  # per-joint factor of L w
    min_kci = o.min_kci
    evaluations = 0
    # starts: maximal deflections in the plane P, to both sides
    away = base_c - ref
    away -= n * (n @ away)
    e1 = away / np.linalg.norm(away) if np.linalg.norm(away) > 1e-9 else None
    if e1 is None:
        helper = np.eye(3)[int(np.argmin(np.abs(n)))]
        e1 = np.cross(n, helper)
        e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    directions = [e1, -e1, e2, -e2, (e1 + e2) / np.sqrt(2), (e1 - e2) / np.sqrt(2)]

    def path(w: Array, amplitude: float) -> Array:
        return base + shape * (amplitude * w * gain_unit)

    # what the window must achieve, ball by ball: clear every violation that lies inside
    # it; a violation run that crosses a window edge (S* = 0 there) cannot be cleared by
    # this window, so there the detour must only not make it worse (a later window will)
    base_poses = evaluator.poses(base)
    base_margins = evaluator.margins(base_poses)  # (samples, balls)
    floor = np.zeros_like(base_margins)
    for b in range(base_margins.shape[1]):
        bad = base_margins[:, b] < 0
        if bad[0] or bad[-1]:
            floor[:, b] = np.where(bad, np.maximum(base_margins[:, b], -1e3), 0.0)
    base_kci = evaluator.kci(base_poses)
    kci_floor = np.full(len(wt), min_kci if min_kci is not None else -np.inf)
    if min_kci is not None:
        low = base_kci < min_kci
        if low[0] or low[-1]:
            kci_floor = np.where(low, np.maximum(base_kci, -1e3), min_kci)

    def evaluate(w: Array, amplitude: float) -> tuple[Array, Array, Array]:
        nonlocal evaluations
        evaluations += 1
        th = path(w, amplitude)
        poses = evaluator.poses(th)
        excess = evaluator.margins(poses) - floor  # >= 0 required
        margins = excess.min(axis=1) if len(s.balls) else np.full(len(th), 1.0)
        kci = evaluator.kci(poses)
        return th, margins, kci

    tried: list[tuple[float, int, int]] = []
    best = None
    schedule = list(o.amplitude_schedule())
    # With |w| bounded, the deflections reachable at L grow with L. The paper
    # increases L until the collision is gone; when the smallest L fails, the
    # largest is tried next: if even it fails, no L can work in this window.
    order = schedule[:1] + schedule[-1:] + schedule[1:-1] if len(schedule) > 2 else schedule
    for amplitude in order:
        if len(tried) == 2 and tried[-1][0] == schedule[-1] and not tried[-1][2]:
            break  # infeasible at the largest L: give up this window
        cache: dict[bytes, tuple[Array, Array, Array]] = {}

        def ev(w: Array, amplitude: float = amplitude,
               cache: dict[bytes, Any] = cache) -> tuple[Array, Array, Array]:
            key = np.asarray(w, float).tobytes()
            if key not in cache:
                cache[key] = evaluate(np.asarray(w, float), amplitude)
            return cache[key]

        def objective(w: Array, amplitude: float = amplitude) -> float:
            th = ev(w)[0]
            if o.objective == "length":
                return float(np.sum(np.linalg.norm(np.diff(th, axis=0), axis=1)))
            cross = base_c + shape_c * amplitude * w * gain_unit
            return float(np.linalg.norm(cross - th[0]) + np.linalg.norm(cross - ref)
                         + np.linalg.norm(th[-1] - cross))

        def plane(w: Array, amplitude: float = amplitude) -> float:
            return float(n @ (base_c + shape_c * amplitude * w * gain_unit - ref))

        def clearance(w: Array) -> Array:
            _, margins, kci = ev(w)
            out = margins - SAFETY
            if min_kci is not None:
                out = np.concatenate([out, kci - kci_floor - SAFETY])
            return np.where(np.isfinite(out), out, -10.0)

        # starts: maximal deflections in the plane P, to both sides; above the smallest L
        # also the deflections the smallest L allowed (and their geometric mean), so a
        # larger L never loses the small detours a smaller L could reach
        ratio = schedule[0] / amplitude
        fractions = (1.0,) if ratio >= 1.0 else (1.0, float(np.sqrt(ratio)), ratio)
        starts = []
        for d in directions:
            with np.errstate(divide="ignore", invalid="ignore"):
                limit = np.where(np.abs(d) > 1e-12,
                                 wmax * amplitude * np.abs(gain_unit) / np.abs(d), np.inf)
            m = float(np.min(limit))
            if np.isfinite(m) and m > 0:
                for frac in fractions:
                    w0 = np.clip(frac * m * d / (amplitude * np.where(gain_unit != 0,
                                                                       gain_unit, 1.0)),
                                 -wmax, wmax)
                    starts.append(w0)
        feasible = []
        for w0 in starts:
            res = minimize(objective, w0, method="SLSQP", bounds=[(-wmax, wmax)] * 3,
                           constraints=[{"type": "eq", "fun": plane},
                                        {"type": "ineq", "fun": clearance}],
                           options={"maxiter": 60, "ftol": 1e-10})
            w = np.clip(res.x, -wmax, wmax)
            c = clearance(w)
            if np.all(c >= -1e-9) and abs(plane(w)) < 1e-6 * (1 + np.linalg.norm(ref)):
                _, margins, kci = ev(w)
                feasible.append((objective(w), float(np.mean(kci)), w, float(margins.min())))
        tried.append((amplitude, len(starts), len(feasible)))
        if not feasible:
            continue
        shortest = min(f[0] for f in feasible)
        near = [f for f in feasible if f[0] <= shortest * (1 + o.kci_length_tolerance)]
        length, mean_kci, w, min_margin = max(near, key=lambda f: f[1])
        found = (amplitude, length, mean_kci, w, min_margin)
        if amplitude == schedule[-1] and len(schedule) > 2 and len(tried) == 2:
            best = found  # feasible at the largest L: now look for the smallest that works
            continue
        best = found
        break
    if best is None:
        return tried
    amplitude, length, mean_kci, w, min_margin = best
    detour = Detour(t0, t_star, amplitude, w, scaling=o.scaling)
    return DetourSolution(detour, conflict, length, mean_kci, min_margin, tuple(tried),
                          evaluations)
