"""The sizes a scenario may ask for, and the planner's fixed resolutions.

Every bound on the work one scenario can cause (samples, balls, via points, angles) is
here, read by the scenario's validation, the TOML parser and the planner alike.
"""

from __future__ import annotations

__all__ = ["AVOIDANCE_FRACTION", "EXPORT_RATE", "MAX_ANGLE", "MAX_BALLS", "MAX_JOINT_TRAVEL",
           "MAX_PLAN_JOINT_STEP", "MAX_PLAN_SAMPLES", "MAX_SAMPLE_BALLS", "MAX_VIA",
           "MAX_WINDOW_SAMPLES", "POSE_TOL"]

#: Most planning samples (duration x max(rate, EXPORT_RATE)) a scenario may ask for.
MAX_PLAN_SAMPLES = 1_000_000
#: Most samples in one detour window (avoidance_duration x rate): the screen evaluates
#: 481 candidate paths of that many samples at once.
MAX_WINDOW_SAMPLES = 20_000
#: Most (planning samples x balls): the planner holds one margin per sample and ball.
MAX_SAMPLE_BALLS = 50_000_000
#: The rate (Hz) of the exported trajectory files when the planning rate is lower.
EXPORT_RATE = 100.0
#: rad: the planning samples are at least this dense in every joint (planner.rate is
#: raised for a fast motion, within the sample limits)
MAX_PLAN_JOINT_STEP = 0.05
#: Largest absolute angle (rad) accepted for joint angles and poses of a scenario.
MAX_ANGLE = 1000.0
MAX_VIA = 100  #: via points in one motion
#: rad: the largest joint travel bound (speed bound x duration) the verification can check
MAX_JOINT_TRAVEL = 1e4
#: Most balls in one scenario.
MAX_BALLS = 1_000_000
#: rad: a given pose must be this close to the pose the robot is in (FK, tracked mode)
POSE_TOL = 1e-6
#: T* / T without ``motion.avoidance_duration``: the paper's (T* = 1 s of T = 4 s)
AVOIDANCE_FRACTION = 0.25
