"""The planner's result, and the verification every result passes before it is returned.

Verification resamples the trajectory at ``VERIFY_FACTOR`` times the planning
rate with the **exact** forward kinematics and continuous assembly-mode
tracking (whatever FK planned it) and checks: no assembly-mode jump, no
clearance violation, no KCI below the bound, C3 continuity at every window edge
(one-sided limits of position, velocity, acceleration and jerk), and exact
endpoints.  A plan that fails any check is reported with ``success=False``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import AssemblyModeJumpError, PlanningError, SingularPoseError
from ..rotations import geodesic_distance, wrap_angle
from ..trajectory.joint import JointTrajectory
from .scenario import Scenario, ball_distance

__all__ = ["KCI_DEFINITION", "VERIFY_FACTOR", "DetourReport", "PlanResult", "verify"]

Array = NDArray[np.float64]
VERIFY_FACTOR = 10
KCI_DEFINITION = ("KCI = 1/cond_2(K^-1 J) of Eq. (7), in [0, 1]; mean and min over the "
                  "trajectory sampled at the verification rate")


@dataclass(frozen=True)
class DetourReport:
    """One detour of the plan and how it was found."""

    start_time: float
    duration: float
    amplitude: float
    weights: tuple[float, float, float]
    conflict: str
    length: float
    mean_kci: float
    tried: tuple[tuple[float, int, int], ...]

    def to_dict(self) -> dict[str, Any]:
        return {"t0": self.start_time, "T_star": self.duration, "L": self.amplitude,
                "alpha": self.weights[0], "beta": self.weights[1], "gamma": self.weights[2],
                "avoids": self.conflict, "objective": self.length,
                "mean_kci_window": self.mean_kci,
                "tried": [{"L": a, "starts": s, "feasible": f} for a, s, f in self.tried]}


@dataclass
class PlanResult:
    """Everything the planner found, measured on the verified trajectory."""

    success: bool
    scenario: Scenario
    trajectory: JointTrajectory
    detours: list[DetourReport]
    reason: str = ""
    iterations: int = 0
    backtracks: int = 0
    wall_time: float = 0.0
    fk: str = "exact"
    initial_conflicts: list[str] = field(default_factory=list)
    verification: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)
    baseline: dict[str, Any] = field(default_factory=dict)

    def raise_for_failure(self) -> PlanResult:
        if not self.success:
            raise PlanningError(self.reason)
        return self

    def to_dict(self) -> dict[str, Any]:
        return {"success": self.success, "reason": self.reason, "fk": self.fk,
                "iterations": self.iterations, "backtracks": self.backtracks,
                "wall_time_s": self.wall_time,
                "scenario": self.scenario.to_dict(),
                "trajectory": self.trajectory.to_dict(),
                "detours": [d.to_dict() for d in self.detours],
                "initial_conflicts": self.initial_conflicts,
                "verification": self.verification, "stats": self.stats,
                "baseline": self.baseline, "kci_definition": KCI_DEFINITION}


def path_statistics(scenario: Scenario, traj: JointTrajectory, rate: float) -> dict[str, Any]:
    """Exact-FK measures of a trajectory: clearances, KCI, lengths (see :func:`verify`)."""
    t = traj.times(rate)
    theta = traj.at(t)
    robot = scenario.robot
    start_pose = robot.fk(scenario.start)[0]
    poses = robot.fk_path(theta, start_pose)
    o = scenario.options
    kci = robot.kci(poses, scenario.working_mode)
    clear = {}
    for b in scenario.balls:
        d = ball_distance(poses, b, o.distance) - b.radius
        clear[b.label] = {"kind": b.kind, "min_clearance": float(d.min()),
                          "t_min": float(t[int(np.argmin(d))])}
    euler_steps = np.linalg.norm(wrap_angle(np.diff(poses, axis=0)), axis=1)
    return {"samples": len(t), "rate_hz": rate, "clearance": clear,
            "min_kci": float(kci.min()), "mean_kci": float(kci.mean()),
            "t_min_kci": float(t[int(np.argmin(kci))]),
            "min_distance_to_singularity": float(robot.distance_to_singularity(poses).min()),
            "joint_path_length": float(np.sum(np.linalg.norm(np.diff(theta, axis=0), axis=1))),
            "euler_path_length": float(np.sum(euler_steps)),
            "geodesic_path_length": float(np.sum(geodesic_distance(poses[:-1], poses[1:]))),
            "_poses": poses, "_times": t, "_kci": kci}


def _c3_ok(traj: JointTrajectory, h: float = 1e-9) -> tuple[bool, float]:
    """One-sided limits of derivatives 0..3 agree at every window edge (see the tests)."""
    edges = sorted({e for d in traj.detours for e in (d.start_time, d.end_time)})
    worst = 0.0
    for e in edges:
        for k in range(4):
            jump = np.abs(traj.at(e + h, k) - traj.at(e - h, k))
            slope = np.maximum(np.abs(traj.at(e + h, k + 1)), np.abs(traj.at(e - h, k + 1)))
            floor = 1e-12 * max([np.abs(d.gain(traj.stroke)).max()
                                 * (2 * np.pi / d.duration) ** k for d in traj.detours] + [1.0])
            excess = float(np.max(jump - 2.2 * h * slope - floor))
            worst = max(worst, excess)
    return worst <= 0.0, worst


def verify(scenario: Scenario, traj: JointTrajectory) -> tuple[bool, str, dict[str, Any],
                                                               dict[str, Any]]:
    """Check a trajectory densely with the exact FK; returns (ok, reason, checks, stats)."""
    o = scenario.options
    rate = VERIFY_FACTOR * o.rate
    checks: dict[str, Any] = {"rate_hz": rate, "fk": "exact (closed form, mode tracking)"}
    try:
        stats = path_statistics(scenario, traj, rate)
    except (AssemblyModeJumpError, SingularPoseError) as exc:
        checks["assembly_mode_continuous"] = False
        return False, f"verification: {exc}", checks, {}
    checks["assembly_mode_continuous"] = True
    failures = []
    worst = {k: v["min_clearance"] - o.clearance for k, v in stats["clearance"].items()}
    checks["min_margin"] = min(worst.values()) if worst else None
    for label, m in worst.items():
        if m < 0:
            failures.append(f"{label} violated by {-m:.3g} rad")
    if o.min_kci is not None:
        checks["kci_bound"] = stats["min_kci"] >= o.min_kci
        if not checks["kci_bound"]:
            failures.append(f"KCI {stats['min_kci']:.4g} < min_kci {o.min_kci}")
    c3, excess = _c3_ok(traj)
    checks["c3_continuous"], checks["c3_excess"] = c3, excess
    if not c3:
        failures.append(f"derivative jump {excess:.3g} at a window edge")
    end_err = float(max(np.abs(traj.at(traj.t0) - scenario.start).max(),
                        np.abs(traj.at(traj.end_time) - scenario.goal).max()))
    checks["endpoint_error"] = end_err
    if end_err > 1e-12:
        failures.append(f"endpoints off by {end_err:.3g} rad")
    checks["passed"] = not failures
    return not failures, "; ".join(failures), checks, stats
