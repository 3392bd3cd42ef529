"""Jerk-continuous joint trajectories: the 4-5-6-7 profile, the avoidance term S*, export."""

from .joint import Detour, JointTrajectory, LimitsReport, TrajectorySample, minimum_duration
from .profiles import AVOIDANCE_COEFFICIENTS, avoidance_term, normal_polynomial

__all__ = [
    "AVOIDANCE_COEFFICIENTS",
    "Detour",
    "JointTrajectory",
    "LimitsReport",
    "TrajectorySample",
    "avoidance_term",
    "minimum_duration",
    "normal_polynomial",
]
