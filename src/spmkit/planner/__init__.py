"""The planner of the paper (Fig. 11): a 4-5-6-7 trajectory reshaped by S* detours.

:func:`plan` samples the straight joint-space trajectory, finds its conflicts
with the chosen FK, removes them one at a time in time order with
:func:`~spmkit.planner.sqp.optimize_detour`, and verifies the result densely
with the exact FK.  See ``docs/method.md`` for how every equation maps to code.
"""

from __future__ import annotations

import time
from typing import Any

from .conflicts import Conflict, PathEvaluator, find_conflicts
from .result import DetourReport, PlanResult, path_statistics, verify
from .scenario import Ball, PlannerOptions, Scenario
from .sqp import optimize_detour

__all__ = ["Ball", "Conflict", "PlanResult", "PlannerOptions", "Scenario", "plan"]


def _public(stats: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in stats.items() if not k.startswith("_")}


def plan(scenario: Scenario, *, fk: str | None = None, model: Any = None) -> PlanResult:
    """Plan a smooth (C3) trajectory that avoids the scenario's obstacles and singular points.

    Parameters
    ----------
    scenario : Scenario
    fk : {"neural", "network", "exact"}, optional
        Overrides ``scenario.options.fk``.
    model : NeuralFK, optional
        The network for ``fk="neural"`` / ``"network"`` (default: the shipped one
        named by ``scenario.options.model``).

    Returns
    -------
    PlanResult
        ``success`` is True only if the verification with the exact FK passed.
    """
    from ..trajectory.joint import JointTrajectory

    t_begin = time.perf_counter()
    if fk is not None:
        scenario = scenario.with_options(fk=fk)
    o = scenario.options
    evaluator = PathEvaluator(scenario, model=model)
    traj = JointTrajectory(scenario.start, scenario.goal, scenario.duration)
    base_stats = _public(path_statistics(scenario, traj, o.rate * 10))
    reports: list[DetourReport] = []
    initial: list[str] = []
    reason = ""
    iterations = 0
    for iterations in range(1, o.max_iterations + 1):
        times = traj.times(o.rate)
        conflicts = find_conflicts(evaluator, times, traj.at(times))
        if iterations == 1:
            initial = [c.describe(scenario) for c in conflicts]
        if not conflicts:
            break
        conflict = conflicts[0]
        try:
            sol = optimize_detour(evaluator, traj, conflict, o.rate)
        except ValueError as exc:
            reason = f"cannot avoid {conflict.describe(scenario)}: {exc}"
            break
        if sol is None:
            tried = ", ".join(f"{a:g}" for a in o.amplitude_schedule())
            t_star = scenario.avoidance_duration
            reason = (f"no feasible detour for {conflict.describe(scenario)} "
                      f"(windows of {t_star:g}, {t_star / 2:g} and {t_star / 4:g} s at 3 "
                      f"placements each; tried L = {tried} with |weights| <= "
                      f"{o.weight_bound():g})")
            break
        traj = traj.with_detours([*traj.detours, sol.detour])
        reports.append(DetourReport(sol.detour.start_time, sol.detour.duration,
                                    sol.detour.amplitude, tuple(sol.detour.weights.tolist()),
                                    conflict.describe(scenario), sol.length, sol.mean_kci,
                                    sol.tried))
    else:
        reason = f"conflicts remain after {o.max_iterations} detours"
    ok, why, checks, stats = verify(scenario, traj)
    success = ok and not reason
    if not ok:
        reason = "; ".join(filter(None, [reason, why]))
    return PlanResult(success=success, scenario=scenario, trajectory=traj, detours=reports,
                      reason=reason, iterations=iterations,
                      wall_time=time.perf_counter() - t_begin, fk=o.fk,
                      initial_conflicts=initial, verification=checks, stats=_public(stats),
                      baseline=base_stats)
