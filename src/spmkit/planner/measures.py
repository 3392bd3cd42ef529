"""Typed measures of a path and of a plan's verification (plain data, JSON via ``to_dict``).

:class:`PathStats` holds what the exact FK says about one sampled path
(clearances, KCI, distances to singularity, lengths) together with the samples
themselves, so the report draws its figures and viewer from the same object
the plan reports.  :class:`Verification` holds the outcome of every check of
:func:`spmkit.planner.verification.verify`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["PathStats", "Verification"]

Array = NDArray[np.float64]
_EMPTY = np.empty(0)


@dataclass(frozen=True)
class PathStats:
    """Exact-FK measures of one sampled path (angles in rad, times in s).

    Attributes
    ----------
    samples : int
        Number of samples (0: the path has no continuous FK; see ``reason``).
    times : ndarray, shape (N,)
    theta : ndarray, shape (N, 3)
        Joint angles.
    poses : ndarray, shape (N, 3)
        ZYX Euler poses, tracked from the start in its assembly mode.
    kci : ndarray, shape (N,)
        KCI = 1/cond2(K^-1 J) in [0, 1] at each sample.
    clearance : list of dict
        One row per ball, in the scenario's order (obstacles, then singular
        points): ``{"index", "field", "name", "kind", "min_clearance", "t_min"}``
        (rad, s); names may repeat, the index and field identify the ball.
    min_kci, mean_kci, t_min_kci : float
        Smallest and time-weighted mean KCI, and when the smallest occurs.
    min_distance_to_singularity : float
        Smallest :meth:`~spmkit.robots.base.SphericalManipulator.distance_to_singularity`.
    max_pose_step : float
        Largest pose distance between two neighbouring samples.
    joint_path_length, euler_path_length, geodesic_path_length : float
        Lengths of the path in joint space, Euler space and SO(3).
    min_joint_margin : float or None
        Smallest distance (rad) of a joint to its nearer stop (None without ranges).
    min_interference_distance : float or None
        Smallest interference distance of the legs at the samples (the body's length
        unit; None without a body).
    certified_min_interference_distance : float or None
        A lower bound of the interference distance over the whole motion, between the
        samples too (the verification's certified margin plus the clearance; None
        without a body).
    constraints : dict
        Per constraint key: its summary row (smallest margin, when, and which item:
        the ball, joint or pair of links closest to its bound).
    final_pose : list of float or None
        The pose (3,) at the last sample, in the tracked assembly mode.
    verified : bool or None
        For a whole trajectory measured on certified samples: the verdict.
    reason : str
        Why it is not verified, or why there are no samples.
    """

    samples: int
    times: Array = field(default_factory=lambda: _EMPTY, repr=False, compare=False)
    theta: Array = field(default_factory=lambda: _EMPTY.reshape(0, 3), repr=False,
                         compare=False)
    poses: Array = field(default_factory=lambda: _EMPTY.reshape(0, 3), repr=False,
                         compare=False)
    kci: Array = field(default_factory=lambda: _EMPTY, repr=False, compare=False)
    clearance: list[dict[str, Any]] = field(default_factory=list)
    min_kci: float | None = None
    mean_kci: float | None = None
    t_min_kci: float | None = None
    min_distance_to_singularity: float | None = None
    max_pose_step: float | None = None
    joint_path_length: float | None = None
    euler_path_length: float | None = None
    geodesic_path_length: float | None = None
    min_joint_margin: float | None = None
    min_interference_distance: float | None = None
    certified_min_interference_distance: float | None = None
    constraints: dict[str, dict[str, Any]] = field(default_factory=dict)
    final_pose: list[float] | None = None
    verified: bool | None = None
    reason: str = ""

    @property
    def min_clearance(self) -> float | None:
        """The smallest clearance over every ball (None without balls)."""
        values = [c["min_clearance"] for c in self.clearance]
        return min(values) if values else None

    def closest_balls(self, count: int) -> list[dict[str, Any]]:
        """The ``count`` rows of :attr:`clearance` with the smallest clearance, closest first."""
        return sorted(self.clearance, key=lambda c: c["min_clearance"])[:count]

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (no sample arrays): what ``plan.json`` holds."""
        if not self.samples:
            return {} if self.verified is None else {"verified": False, "reason": self.reason}
        out: dict[str, Any] = {
            "samples": self.samples, "max_pose_step": self.max_pose_step,
            "clearance": self.clearance, "min_kci": self.min_kci, "mean_kci": self.mean_kci,
            "t_min_kci": self.t_min_kci,
            "min_distance_to_singularity": self.min_distance_to_singularity,
            "joint_path_length": self.joint_path_length,
            "euler_path_length": self.euler_path_length,
            "geodesic_path_length": self.geodesic_path_length,
            "min_joint_margin": self.min_joint_margin,
            "min_interference_distance": self.min_interference_distance,
            "certified_min_interference_distance": self.certified_min_interference_distance,
            "constraints": self.constraints, "final_pose": self.final_pose}
        if self.verified is not None:
            out |= {"verified": self.verified, "reason": self.reason}
        return out


@dataclass(frozen=True)
class Check:
    """The outcome of one check of a verification.

    Attributes
    ----------
    name : str
        What is checked (``"certified"``, ``"endpoints"``, ``"limits.max_jerk"``, ...).
    passed : bool
    value : float or None
        The measure the check compares with its tolerance (an error in rad, a ratio to a
        limit; None where the check is a yes or no).
    message : str
        What failed ('' if it passed).
    """

    name: str
    passed: bool
    value: float | None = None
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The JSON form."""
        value = (float(self.value) if self.value is not None and np.isfinite(self.value)
                 else None)  # (JSON has no inf: a via point missing altogether)
        out: dict[str, Any] = {"name": self.name, "passed": self.passed, "value": value}
        if self.message:
            out["message"] = self.message
        return out


@dataclass(frozen=True)
class Verification:
    """The outcome of every check of a plan's verification.

    Attributes
    ----------
    passed : bool
        Every check passed: the plan is a success only then.
    method : str
        How the samples were chosen and certified.
    samples, refinement_rounds : int
        Certified samples and refinement rounds used.
    assembly_mode_continuous : bool
        The exact FK follows one assembly mode along the whole path.
    certified : bool or None
        Every interval between samples was certified (None: no pose path).
    min_margin, certified_min_margin : float or None
        Smallest sampled ball margin (rad) and the margin certified between samples.
    kci_bound : bool or None
        ``min_kci`` holds (None: no bound asked).
    c3_continuous : bool or None
        Derivatives 0..3 are continuous at every window edge and via time (0..2 on a
        time-optimal base: its jerk steps between ruckig's phases).
    c3_excess : float or None
        Largest derivative jump beyond the finite-difference allowance.
    endpoint_error, via_error : float or None
        Largest joint error (rad) at the endpoints and at the via points.
    goal_pose_error, via_pose_error : float or None
        Geodesic distance (rad) between the poses reached (the tracked assembly
        mode) and the goal and via poses given (None: not given as poses).
    constraints : dict
        Per constraint key: ``title``, ``unit``, ``min_margin`` (sampled) and
        ``certified_min_margin`` (between samples).
    limits : dict
        Per motion limit: the limit and the exact peak per joint, the certified
        bound, the largest ratio and ``ok`` (empty without limits).
    checks : tuple of Check
        Every check made, in order: ``passed`` is that all of them passed.
    """

    passed: bool
    method: str
    samples: int
    refinement_rounds: int
    assembly_mode_continuous: bool
    certified: bool | None = None
    min_margin: float | None = None
    certified_min_margin: float | None = None
    kci_bound: bool | None = None
    c3_continuous: bool | None = None
    c3_excess: float | None = None
    endpoint_error: float | None = None
    via_error: float | None = None
    goal_pose_error: float | None = None
    via_pose_error: float | None = None
    constraints: dict[str, dict[str, Any]] = field(default_factory=dict)
    limits: dict[str, dict[str, Any]] = field(default_factory=dict)
    checks: tuple[Check, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: what ``plan.json`` holds (checks that were not made are absent)."""
        out: dict[str, Any] = {"method": self.method, "samples": self.samples,
                               "refinement_rounds": self.refinement_rounds,
                               "assembly_mode_continuous": self.assembly_mode_continuous}
        if self.certified is not None:
            out |= {"certified": self.certified, "min_margin": self.min_margin,
                    "certified_min_margin": self.certified_min_margin}
            if self.kci_bound is not None:
                out["kci_bound"] = self.kci_bound
            out |= {"c3_continuous": self.c3_continuous, "c3_excess": self.c3_excess,
                    "endpoint_error": self.endpoint_error}
            if self.via_error is not None:
                out["via_error"] = self.via_error
            for key in ("goal_pose_error", "via_pose_error"):
                if getattr(self, key) is not None:
                    out[key] = getattr(self, key)
            out["constraints"] = self.constraints
        if self.limits:
            out["limits"] = self.limits
        out["checks"] = [c.to_dict() for c in self.checks]
        out["passed"] = self.passed
        return out
