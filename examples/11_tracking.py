"""
Online tracking at 1 kHz: a Lissajous scan through an obstacle, within the limits
==================================================================================

The Agile Eye follows a moving target with :class:`spmkit.online.Tracker`: every
control period (1 ms) one :meth:`~spmkit.online.Tracker.step` returns the next joint
set-point.  The scan of ``examples/tracking_scenario.toml`` passes through obstacle
"cable": the tracker slides along its keep-out instead of entering it, and every
set-point keeps the velocity, acceleration and jerk limits, the KCI bound and the
joint ranges.  A target that stops is reached in ruckig's time-optimal duration.
"""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from spmkit import Scenario
from spmkit.online import Tracker, track
from spmkit.report.tracking import plot_tracking

here = Path(__file__).resolve().parent if "__file__" in globals() else Path.cwd()
s = Scenario.from_file(here / "tracking_scenario.toml")
tracker = Tracker.from_scenario(s, rate_hz=1000.0)
result = track(tracker, s.target)
summary = result.summary()
print(f"{summary['periods']} periods: " + ", ".join(
    f"{k} {v}" for k, v in summary["statuses"].items() if v))
print("largest |x| / limit:", {k: round(v, 4) for k, v in summary["limit_ratios"].items()})
print(f"smallest KCI {summary['min_kci']:.3f} (bound {s.options.min_kci}), smallest ball "
      f"clearance {summary['min_clearance']:.4f} rad (asked {s.options.clearance:.4f})")
print(f"tracking error: median {summary['tracking_error']['median']:.3f} rad, final "
      f"{summary['tracking_error']['final']:.3f} rad")

# %%
# A target that stops at a safe pose: reached to 1e-6 rad, here against ruckig's
# time-optimal duration from the same state (the bare jerk-limited motion).
import ruckig  # noqa: E402

tracker.reset(s.start, pose=s.initial_pose)
stop_at = np.radians([12.0, -10.0, 8.0])
goal = s.robot.ik(stop_at, s.working_mode)
inp = ruckig.InputParameter(3)
inp.current_position, inp.target_position = s.start.tolist(), goal.tolist()
inp.max_velocity = s.limits.max_velocity.tolist()
inp.max_acceleration = s.limits.max_acceleration.tolist()
inp.max_jerk = s.limits.max_jerk.tolist()
optimal = ruckig.Trajectory(3)
ruckig.Ruckig(3).calculate(inp, optimal)
for _ in range(5000):
    sp = tracker.step(stop_at)
    if np.abs(sp.position - goal).max() <= 1e-6 and np.abs(sp.velocity).max() <= 1e-9:
        break
print(f"reached in {sp.time:.3f} s; ruckig's time-optimal duration {optimal.duration:.3f} s")

fig = plot_tracking(result, s.options.min_kci)
plt.show()
