"""
A constraint of your own
========================

The Agile Eye carries a camera along its platform's x axis; a lamp hangs in the
direction the camera looks at midway through the paper's motion, and the camera
must never look within 2 degrees of it.  The constraint is a few lines of
:class:`spmkit.constraints.Constraint`: its margin at configurations and how fast
the margin can change (1 per radian of the platform's rotation).  The straight
path breaks it; :func:`spmkit.plan` plans around it and certifies it between
samples like its own constraints; the online tracker, given a target inside the
forbidden cone, holds the camera at its boundary.
"""

from importlib import resources

import matplotlib.pyplot as plt
import numpy as np

from spmkit import Scenario, plan
from spmkit.constraints import Constraint
from spmkit.rotations import euler_to_matrix


class LampGlare(Constraint):
    """The camera (the platform's x axis) at least ``angle`` rad from the lamp."""

    name = "lamp glare"
    unit = "rad"
    rotation_lipschitz = 1.0  # the camera axis turns at most as far as the platform
    joint_lipschitz = 0.0

    def __init__(self, lamp, angle):
        self.lamp = np.asarray(lamp, dtype=float) / np.linalg.norm(lamp)
        self.angle = angle

    def margins(self, joints, rotations):
        camera = rotations[:, :, 0]  # (N, 3): the platform's x axis in the base frame
        return np.arccos(np.clip(camera @ self.lamp, -1.0, 1.0)) - self.angle


scenario = Scenario.from_file(str(resources.files("spmkit.scenarios") / "paper.toml")).with_options(
    fk="exact")
straight = scenario.trajectory()
t = np.linspace(0.0, straight.duration, 2001)
base_rot = euler_to_matrix(scenario.robot.fk_path(straight.at(t), scenario.initial_pose))
lamp = LampGlare(base_rot[len(t) // 2][:, 0], np.radians(2.0))  # where it looks at 2 s
before = lamp.margins(straight.at(t), base_rot)
print(f"straight path: closest to the lamp {np.degrees(before.min() + lamp.angle):.2f} deg "
      f"(margin {before.min():.4f} rad)")

result = plan(scenario, constraints=[lamp])
row = result.verification.constraints["lamp glare"]
print(f"planned: success {result.success}, {len(result.detours)} detours, lamp margin "
      f"{row['min_margin']:.4f} rad (certified between samples >= "
      f"{row['certified_min_margin']:.4f})")
assert result.success
tp = np.linspace(0.0, result.trajectory.duration, 2001)
planned_rot = euler_to_matrix(scenario.robot.fk_path(result.trajectory.at(tp),
                                                     scenario.initial_pose))
after = lamp.margins(result.trajectory.at(tp), planned_rot)

# online: the tracker takes the same constraint; a target that looks straight at the
# lamp is approached until the camera reaches the cone's boundary, and held there
from spmkit.online import Tracker  # noqa: E402
from spmkit.planner.scenario import Limits  # noqa: E402

tracker = Tracker(scenario.robot, Limits(max_velocity=2.0, max_acceleration=20.0,
                                         max_jerk=500.0), constraints=[lamp])
mid_pose = scenario.robot.fk_path(straight.at(t), scenario.initial_pose)[len(t) // 2]
tracker.reset(scenario.start, pose=scenario.initial_pose)
sps = [tracker.step(mid_pose) for _ in range(2000)]
online = np.array([sp.margins["lamp glare"] for sp in sps])
print(f"tracker: {sps[-1].status} ({sps[-1].reason}); smallest lamp margin "
      f"{online.min():.4f} rad")

fig, ax = plt.subplots(figsize=(7, 3.5))
ax.plot(t, np.degrees(before + lamp.angle), label="straight path")
ax.plot(tp, np.degrees(after + lamp.angle), label="planned path")
ax.axhline(np.degrees(lamp.angle), color="r", lw=0.8, label="the lamp's cone")
ax.set_xlabel("t [s]")
ax.set_ylabel("camera to lamp [deg]")
ax.legend()
fig.tight_layout()
