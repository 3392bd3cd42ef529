"""The planner of the paper (Fig. 11): a 4-5-6-7 trajectory reshaped by S* detours.

:func:`plan` samples the straight joint-space trajectory, finds its conflicts
with the chosen FK, removes them one at a time in time order with
:func:`~spmkit.planner.sqp.detour_candidates`, and verifies the result densely
with the exact FK.  See ``docs/method.md`` for how every equation maps to code.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..trajectory.joint import JointTrajectory
from .conflicts import Conflict, PathEvaluator, conflicts_from_check, find_conflicts
from .constraints import PathConstraint, scenario_constraints
from .fk_strategies import ExactFK, FKStrategy, RawNetworkFK, RefinedNetworkFK, fk_strategy
from .measures import PathStats, Verification
from .result import DetourReport, PlanResult
from .scenario import Ball, Limits, PlannerOptions, Scenario
from .sqp import DetourSolution, cover_lengths, detour_candidates, free_time
from .verification import dense_check, measure_path, verify

__all__ = [
    "Ball",
    "Conflict",
    "ExactFK",
    "FKStrategy",
    "Limits",
    "PathConstraint",
    "PathStats",
    "PlanResult",
    "PlannerOptions",
    "RawNetworkFK",
    "RefinedNetworkFK",
    "Scenario",
    "Verification",
    "fk_strategy",
    "plan",
    "scenario_constraints",
]


def _listing(values: tuple[float, ...], most: int = 6) -> str:
    """``1, 2, 3`` or, for a long list, ``1, 2, 3, ..., 99, 100 (100 values)``."""
    text = [f"{a:g}" for a in values]
    if len(text) > most:
        text = [*text[:3], "...", *text[-2:]]
        return ", ".join(text) + f" ({len(values)} values)"
    return ", ".join(text)


_Stack = list[tuple[JointTrajectory, Iterator[DetourSolution], DetourSolution]]


@dataclass
class _Search:
    """The detour search's outcome (on the planning clock)."""

    traj: JointTrajectory
    stack: _Stack
    reason: str  # a failure that is not a conflict ('' if none)
    stuck: Conflict | None  # the conflict no detour could remove
    iterations: int
    backtracks: int
    initial: list[Conflict]


def _search(scenario: Scenario, evaluator: PathEvaluator, polish: bool) -> _Search:
    """The detour search. ``polish``: see :func:`detour_candidates`."""
    o = scenario.options
    rate = scenario.planning_rate
    traj = scenario.trajectory()
    # depth-first over the detours: each conflict (in time order) takes the first window
    # that admits a detour; when a later conflict admits none, the planner goes back to the
    # latest decision and takes its next window (at most max_backtracks times)
    stack: _Stack = []
    initial: list[Conflict] = []
    reason, stuck = "", None
    iterations = backtracks = 0
    while True:
        times = traj.times(rate)
        conflicts = find_conflicts(evaluator, times, traj.at(times))
        if iterations == 0:
            initial = list(conflicts)
        if not conflicts:
            # free at the planning samples: the verification's own dense check may still
            # find a constraint violated between them; such a conflict is detoured too
            check = dense_check(scenario, traj, complete=False)
            conflicts = [] if check.ok else conflicts_from_check(scenario, check)
            if iterations == 0:
                initial += conflicts
        if not conflicts:
            break
        if len(stack) >= o.max_iterations:
            reason = f"conflicts remain after {o.max_iterations} detours"
            break
        iterations += 1
        conflict = conflicts[0]
        candidates = detour_candidates(evaluator, traj, conflict, rate, conflicts,
                                       polish=polish)
        sol = next(candidates, None)
        while sol is None and stack and backtracks < o.max_backtracks:
            backtracks += 1
            traj, candidates, _ = stack.pop()
            sol = next(candidates, None)
        if sol is None:
            stuck = conflict
            break
        stack.append((traj, candidates, sol))
        traj = traj.with_detours([*traj.detours, sol.detour])
    return _Search(traj, stack, reason, stuck, iterations, backtracks, initial)


def _stuck_reason(scenario: Scenario, traj: JointTrajectory, conflict: Conflict,
                  backtracks: int) -> str:
    """Why no detour removes ``conflict`` (on the plan's final clock)."""
    o = scenario.options
    tried = _listing(o.amplitude_schedule())
    t_star = scenario.avoidance_duration
    reason = (f"no feasible detour for {conflict.describe(scenario)} "
              f"(windows of {t_star / 4:g} to {2 * t_star:g} s around it and "
              f"around its cluster; tried L = {tried} with |weights| <= "
              f"{o.weight_bound():g}; {backtracks} backtracks)")
    span = conflict.t_end - conflict.t_start
    if span > 0.9 * 2.0 * t_star:
        free = free_time(traj, 0.5 * (conflict.t_start + conflict.t_end))
        cover = cover_lengths(conflict, t_star, free)
        reason += (f"; the conflict lasts {span:.3g} s, longer than windows of 2 T* = "
                   f"{2 * t_star:g} s can clear"
                   + (f" (windows covering it, up to {max(cover):.3g} s, were tried "
                      "too)" if cover else
                      f" (only {free:.3g} s around it are free of other windows)")
                   + f"; the planner's 2 T* windows cover it from "
                   f"motion.avoidance_duration >= {span / 1.8:.3g} s")
    return reason


def _report(sol: DetourSolution, scenario: Scenario, t0: float, factor: float) -> DetourReport:
    """A detour as the result reports it, on the final clock (slowed by ``factor``)."""
    d = sol.detour
    return DetourReport(t0 + (d.start_time - t0) * factor, d.duration * factor, d.amplitude,
                        tuple(d.weights.tolist()),
                        sol.conflict.on_clock(t0, factor).describe(scenario), sol.length,
                        sol.mean_kci, sol.tried)


def plan(scenario: Scenario, *, fk: str | FKStrategy | None = None,
         model: Any = None, constraints: Any = ()) -> PlanResult:
    """Plan a smooth (C3) trajectory that avoids the scenario's obstacles and singular points.

    (C2 with ``[planner] profile = "time-optimal"``: ruckig's jerk-limited time-optimal
    base motion within the limits, the detours on top; where the detours slow the plan
    down, it is planned again with windows as long as the slowed plan's and the shorter
    verified plan is kept.)

    Parameters
    ----------
    scenario : Scenario
    fk : {"neural", "network", "exact"} or FKStrategy, optional
        Overrides ``scenario.options.fk`` (before the scenario is validated).  A
        strategy object (:class:`ExactFK`, :class:`RefinedNetworkFK`,
        :class:`RawNetworkFK`, or your own with ``name``, ``margin`` and ``poses``) is
        used as given.
    model : NeuralFK, optional
        The network for ``fk="neural"`` / ``"network"`` (default: the file
        ``planner.model_file``, else the shipped one named by
        ``planner.model``).
    constraints : sequence of spmkit.constraints.Constraint
        Constraints on the configurations besides the scenario's (your own, see
        :mod:`spmkit.constraints`): the conflict search, the detours and the
        verification keep them, plan.json and the report list them; a plan that
        cannot keep one fails naming it.

    Returns
    -------
    PlanResult
        ``success`` is True only if the verification with the exact FK passed.  Where
        ``motion.duration`` is too short for ``[limits]``, the reason names the
        duration from which the plan slowed down keeps them (rounded up), and suggests
        only a change at which the same scenario was planned again and verified.
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"plan() needs a Scenario, got {type(scenario).__name__}")
    if isinstance(constraints, str | bytes) or not isinstance(constraints, list | tuple):
        raise ScenarioError(f"constraints must be a list of spmkit.constraints.Constraint, "
                            f"got {type(constraints).__name__}")
    if constraints:
        scenario = replace(scenario, constraints=(*scenario.constraints, *constraints))
    result = _plan(scenario, fk, model, suggest=True)
    again = _with_longer_windows(scenario, result)
    if again is not None:
        other = _plan(again, fk, model, suggest=False)
        if other.success and (not result.success
                              or other.trajectory.duration < result.trajectory.duration):
            return other
    return result


def _with_longer_windows(scenario: Scenario, result: PlanResult) -> Scenario | None:
    """A time-optimal base is at its limits nearly everywhere, so a detour's peaks add to
    the base's and the plan slows down, its windows with it: the scenario again with
    windows as long as the slowed plan's (their detours' peaks far lower), else None."""
    final = result.scenario
    if (scenario.options.profile != "time-optimal" or not scenario.duration_from_limits
            or not result.detours
            or not final.avoidance_duration > scenario.avoidance_duration * (1 + 1e-9)):
        return None
    try:
        return replace(scenario, avoidance_duration=min(final.avoidance_duration,
                                                        scenario.duration)).validate()
    except ScenarioError:
        return None


def _plan(scenario: Scenario, fk: str | FKStrategy | None, model: Any, *,
          suggest: bool) -> PlanResult:
    t_begin = time.perf_counter()
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"plan() needs a Scenario, got {type(scenario).__name__}")
    strategy = None if fk is None or isinstance(fk, str) else fk
    if strategy is not None and not (isinstance(getattr(strategy, "name", None), str)
                                     and callable(getattr(strategy, "poses", None))):
        raise ScenarioError(f"fk must be 'neural', 'network', 'exact' or an FK strategy (with "
                            f"name, margin and poses), got {type(fk).__name__}")
    if fk is not None:
        if strategy is None and fk not in ("neural", "network", "exact"):
            raise ScenarioError(f"fk must be 'neural', 'network', 'exact' or a strategy, got "
                                f"{fk!r}")
        # only the FK changes: fk_strategy below checks that a network exists for it
        validated = scenario.__dict__.get("_validated") is True
        scenario = scenario.with_options(fk=fk if strategy is None else strategy.name)
        if validated:
            object.__setattr__(scenario, "_validated", True)
    scenario.validate()
    if not scenario.moves:
        raise ScenarioError(f"{scenario.source}: motion: start and goal are equal: nothing to "
                            "plan (a scenario for spmkit track needs no motion)")
    o = scenario.options
    evaluator = PathEvaluator(scenario, model=model, strategy=strategy)
    base_stats = measure_path(scenario, scenario.trajectory())
    # the screens' grid points first, over every window and every backtrack; only if that
    # fails, again with the last resort (SLSQP from infeasible grid points) in the search
    found = _search(scenario, evaluator, polish=False)
    if found.reason or found.stuck is not None:
        found = _search(scenario, evaluator, polish=True)
    t0 = found.traj.t0
    final, traj, factor, why_limits = _time_law(scenario, found.traj)
    reason = found.reason
    if found.stuck is not None:
        reason = _stuck_reason(final, traj, found.stuck.on_clock(t0, factor), found.backtracks)
    if why_limits:
        if suggest and not scenario.duration_from_limits:
            why_limits += _suggestion(scenario, fk, model, _slowed_duration(why_limits))
        reason = "; ".join(filter(None, [reason, why_limits]))
    ok, why, checks, stats = verify(final, traj)
    success = ok and not reason
    if not ok:
        reason = "; ".join(filter(None, [reason, why]))
    return PlanResult(success=success, scenario=final, trajectory=traj,
                      detours=[_report(e[2], final, t0, factor) for e in found.stack],
                      reason=reason, iterations=found.iterations, backtracks=found.backtracks,
                      wall_time=time.perf_counter() - t_begin, fk=o.fk,
                      initial_conflicts=[c.on_clock(t0, factor).describe(final)
                                         for c in found.initial],
                      verification=checks, stats=stats, baseline=base_stats,
                      notes=list(final.notes))


def _time_law(scenario: Scenario, traj: JointTrajectory
              ) -> tuple[Scenario, JointTrajectory, float, str]:
    """The plan within the motion limits: (scenario, trajectory, the factor the plan was
    slowed down by, failure or '').

    With a duration chosen from the limits, the whole plan (detours and via
    chain included) is slowed down uniformly by the least factor that brings every
    exact peak within its limit: the path, and so its verification, is unchanged
    (the factor is then > 1).  With a duration given, the limits are hard: a plan
    beyond them fails (factor 1), naming the limit and the duration from which the
    plan slowed down would respect them.
    """
    limits = scenario.limits
    if limits is None:
        return scenario, traj, 1.0, ""
    peaks = traj.peaks()
    other = factor = limits.stretch(peaks)  # the kinematic limits' factor
    torque = None
    if limits.max_torque is not None:
        from .torques import torque_profile, torque_stretch

        base = torque_profile(scenario, traj)
        torque = torque_stretch(base, limits.max_torque)
        if not np.isfinite(torque[0]):
            return scenario, traj, 1.0, (
                f"limits.max_torque: gravity alone needs more than "
                f"{limits.max_torque[torque[1]]:g} N m on joint {torque[1] + 1} at t = "
                f"{torque[2]:.4g} s: no duration is slow enough")
        factor = max(factor, torque[0])
    fit_torque = scenario.duration_from_limits and torque is not None
    if factor <= 1.0 + 1e-12 and not fit_torque:  # (a torque bound may still need more)
        return scenario, traj, 1.0, ""
    if scenario.duration_from_limits:
        factor = max(factor, 1.0) * (1.0 + 1e-9)  # the rounding of the slower motion's peaks
        slow = traj.scaled(factor)
        if torque is not None:  # the torque's bound between samples within the limit too
            for _ in range(8):
                prof = torque_profile(replace(scenario, duration=slow.duration), slow)
                if (prof.bound <= limits.max_torque).all():
                    break
                # the allowance between samples, taken off the limit (it shrinks as it slows)
                room = limits.max_torque - 1.1 * (prof.bound - prof.peak)
                k = torque_stretch(base, np.maximum(room, 1e-300))[0]
                if not np.isfinite(k):
                    break
                factor = max(factor * (1.0 + 1e-6), other, k) * (1.0 + 1e-9)
                slow = traj.scaled(factor)
        return (replace(scenario, duration=slow.duration,
                        avoidance_duration=min(scenario.avoidance_duration * factor,
                                               slow.duration)).validate(), slow, factor, "")
    slowest = round_up(traj.duration * factor)
    if torque is not None and torque[0] >= other:
        return scenario, traj, 1.0, (
            f"limits.max_torque: the plan needs more than {limits.max_torque[torque[1]]:g} N m "
            f"on joint {torque[1] + 1} at t = {torque[2]:.4g} s; slowed down, it keeps the "
            f"limits from {slowest:g} s (motion.duration = {traj.duration:g} s)")
    worst = max(limits.items(), key=lambda item: float(np.max(peaks[item[1] - 1] / item[2])))
    name, k, lim = worst
    j = int(np.argmax(peaks[k - 1] / lim))
    unit = ("rad/s", "rad/s^2", "rad/s^3")[k - 1]
    return scenario, traj, 1.0, (
        f"limits.{name}: the plan reaches {peaks[k - 1][j]:.4g} {unit} on joint {j + 1} "
        f"(limit {lim[j]:.4g}); slowed down, it keeps the limits from {slowest:g} s "
        f"(motion.duration = {traj.duration:g} s)")


def _slowed_duration(why: str) -> float:
    """The duration a limit failure names (``... keeps the limits from X s``)."""
    return float(why.split("keeps the limits from ")[1].split(" s")[0])


def round_up(x: float, digits: int = 5) -> float:
    """``x`` rounded up to ``digits`` significant digits (a duration that is not shorter
    than the one it stands for)."""
    if not (np.isfinite(x) and x > 0):
        return float(x)
    step = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return float(math.ceil(x / step * (1.0 - 1e-12)) * step)


def _suggestion(scenario: Scenario, fk: Any, model: Any, slowest: float) -> str:
    """What to change where ``motion.duration`` is too short for the limits: only a change
    at which this scenario was planned again and verified (the failed plan slowed down
    keeps the limits, but planning at that duration may find other detours).  The
    duration left to the limits where that is no longer than the slowed plan, else the
    slowed plan's duration alone, or with ``avoidance_duration`` (and via times) on its
    clock."""
    x = round_up(slowest)
    f = x / scenario.duration
    vt = scenario.via_times
    free = _plans(scenario.without_duration(), fk, model)
    if free is not None and free.trajectory.duration <= x:
        return _free_text(free)
    tries = [("; at motion.duration = {x:g} s this scenario plans, verified",
              replace(scenario, duration=x)),
             ("; at motion.duration = {x:g} s with motion.avoidance_duration = {t:g} s"
              + (" and the via times x {f:.4g}" if vt is not None else "")
              + " (the plan slowed down) this scenario plans, verified",
              replace(scenario, duration=x, avoidance_duration=round_up(
                  min(scenario.avoidance_duration * f, x)),
                      via_times=None if vt is None else np.asarray(vt) * f))]
    for text, trial in tries:
        if _plans(trial, fk, model) is not None:
            return text.format(x=x, t=trial.avoidance_duration, f=f)
    if free is not None:
        return _free_text(free)
    return (f"; planning again at {x:g} s did not succeed either (other detours): see the "
            "other reasons")


def _plans(scenario: Scenario | None, fk: Any, model: Any) -> PlanResult | None:
    """The verified plan of ``scenario``, or None (no scenario, refused, or failed)."""
    if scenario is None:
        return None
    try:
        result = _plan(scenario, fk, model, suggest=False)
    except ScenarioError:
        return None
    return result if result.success else None


def _free_text(result: PlanResult) -> str:
    return (f"; without motion.duration the limits choose "
            f"{round_up(result.trajectory.duration):g} s and this scenario plans, verified")
