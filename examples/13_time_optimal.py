"""
Time-optimal motions: the jerk-limited base motion, certified
=============================================================

With ``[planner] profile = "time-optimal"`` the base motion is ruckig's
jerk-limited, time-synchronised time-optimal motion within the limits instead of
the paper's 4-5-6-7 polynomial: the joints reach their velocity, acceleration
or jerk limit and keep it as long as they can. The detours are added on top
and the plan is verified as every plan (the limits as exact peaks, every
constraint between samples). The price: the profile is C2, its jerk steps
between ruckig's phases, where the 4-5-6-7 is C3.

The same motion of the Agile Eye, within the same limits, with a lamp in the
way, planned with both profiles (needs the extra ``online`` for ruckig).
"""

import matplotlib.pyplot as plt
import numpy as np

from spmkit import Scenario, plan


def scenario(profile: str) -> Scenario:
    return Scenario.from_dict({
        "units": "deg",
        "motion": {"start": [0, 0, 0], "goal_pose": [25, -20, 15]},
        "limits": {"max_velocity": 200, "max_acceleration": 1500, "max_jerk": 30000},
        "obstacles": [{"name": "lamp", "center": [12, -10, 8], "radius": 4}],
        "planner": {"fk": "exact", "profile": profile, "min_kci": 0.3}})


fig, axes = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True)
for profile, style in (("4-5-6-7", "--"), ("time-optimal", "-")):
    result = plan(scenario(profile))
    traj = result.trajectory
    peaks = traj.peaks()
    print(f"{profile:>12}: verified {result.verification.passed}, {len(result.detours)} "
          f"detour(s), duration {traj.duration:.3f} s, C{traj.continuity}, peak velocity "
          f"{np.degrees(peaks[0].max()):.1f} deg/s")
    t = np.linspace(traj.t0, traj.end_time, 801)
    for j, color in enumerate(("tab:blue", "tab:orange", "tab:green")):
        label = f"{profile}, joint {j + 1}"
        axes[0].plot(t, np.degrees(traj.at(t, 1))[:, j], style, color=color, label=label)
        axes[1].plot(t, np.degrees(traj.at(t, 2))[:, j], style, color=color)
    assert result.success
axes[0].set_ylabel("joint velocity [deg/s]")
axes[1].set_ylabel("joint acceleration [deg/s^2]")
axes[1].set_xlabel("time [s]")
axes[0].legend(fontsize=7, ncol=2)
fig.tight_layout()
