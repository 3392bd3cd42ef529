"""
Calibrating a built SPM from measured poses
===========================================

A built SPM is never its drawing. Here a build of the symmetric SPM with the
Agile Eye's arcs has its axes off by up to a degree, its arcs by up to half a
degree and its encoder zeros by up to two degrees. 150 measured pairs of
joint readings (noise 0.01 deg) and platform orientations (noise 0.05 deg per
axis, as from motion capture) identify its 21 parameters with
:func:`spmkit.calibration.calibrate`; the calibrated robot's forward
kinematics is then checked on 300 held-out poses, beside the error its
parameter uncertainty predicts over the workspace. Last, the same measurements
seen through a motion-capture world frame and a marker frame at arbitrary
attitudes are calibrated with ``frames=True`` (a hand-eye calibration).
"""

import matplotlib.pyplot as plt
import numpy as np
from scipy.spatial.transform import Rotation

from spmkit.calibration import PARAMETER_NAMES, calibrate, orientation_errors, robot_from_parameters
from spmkit.robots.axes import AxesSPM

rng = np.random.default_rng(7)
b = np.arccos(1 / np.sqrt(3))
ang = np.deg2rad([0.0, 120.0, 240.0])
ring = np.stack([np.sin(b) * np.cos(ang), np.sin(b) * np.sin(ang), np.cos(b) * np.ones(3)], 1)
nominal = AxesSPM(ring * [1, 1, -1], ring, np.pi / 2, np.pi / 2)

# the build: every parameter off by a realistic error (rad)
d = np.deg2rad
error = np.concatenate([np.r_[rng.normal(0, d(0.7), 4), rng.uniform(-d(0.5), d(0.5), 2),
                              rng.uniform(-d(2), d(2))] for _ in range(3)])
build = robot_from_parameters(nominal, error)


def measure(n, noisy=True):
    """n measured (joints, orientations) of the build, poses within +-0.6 rad."""
    e = rng.uniform(-0.6, 0.6, (2 * n, 3))
    q = build.ik(e, 0, on_invalid="nan")
    keep = np.isfinite(q).all(axis=1)
    q, rot = q[keep][:n], Rotation.from_euler("ZYX", e[keep][:n])
    if noisy:
        q = q + rng.normal(0, d(0.01), q.shape)
        rot = Rotation.from_rotvec(rng.normal(0, d(0.05), (n, 3))) * rot
    return q, rot


q, rot = measure(150)
res = calibrate(nominal, q, rot, joint_noise=d(0.01), orientation_noise=d(0.05))
hq, hrot = measure(300, noisy=False)
before = np.rad2deg(orientation_errors(nominal, hq, hrot))
after = np.rad2deg(orientation_errors(res.robot, hq, hrot))
print(f"normalised residual RMS: nominal {res.rms_before:.1f}, calibrated {res.rms_after:.2f}")
print(f"held-out FK error RMS: nominal {np.sqrt(np.mean(before ** 2)):.3f} deg, "
      f"calibrated {np.sqrt(np.mean(after ** 2)):.4f} deg")
inside = np.mean([lo <= t <= hi for (lo, hi), t in zip(res.intervals(0.99), error, strict=True)])
print(f"parameters inside their 99 % intervals: {inside:.0%}; unobservable combinations: "
      f"{len(res.unobservable)}; outliers flagged: {res.outliers.sum()}")

predicted = np.rad2deg(res.predicted_error(n=500))
print(f"predicted FK error (1 sigma) over 500 workspace poses: median {np.median(predicted):.4f}"
      f" deg, max {predicted.max():.4f} deg")

# the same data through a mocap world frame (Y up) and a marker frame of unknown attitude
world = Rotation.from_euler("xyz", [90, 0, 25], degrees=True)
marker = Rotation.from_euler("xyz", [10, 175, -40], degrees=True)
framed = calibrate(nominal, q, world * rot * marker, joint_noise=d(0.01),
                   orientation_noise=d(0.05), frames=True)
seen = np.rad2deg(orientation_errors(framed.robot, hq, framed.to_robot_frame(world * hrot
                                                                             * marker)))
# the frames also carry the build's own rigid turn of its axes (the gauge: the calibrated
# robot keeps the nominal robot's frame), so they differ from world and marker by that turn
print(f"with the mocap frames: held-out FK error RMS {np.sqrt(np.mean(seen ** 2)):.4f} deg; "
      f"frames' std at most {np.rad2deg(framed.std[21:]).max():.4f} deg per axis; the "
      f"build's rigid turn they carry: "
      f"{np.rad2deg((framed.base_frame * world.inv()).magnitude()):.2f} deg (base), "
      f"{np.rad2deg((framed.platform_frame * marker.inv()).magnitude()):.2f} deg (platform)")

fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
bins = np.logspace(-4, 1, 40)
a1.hist(before, bins, alpha=0.6, label="nominal robot")
a1.hist(after, bins, alpha=0.6, label="calibrated robot")
a1.set_xscale("log")
a1.set_xlabel("held-out orientation error [deg]")
a1.set_ylabel("poses")
a1.legend()
k = np.arange(len(PARAMETER_NAMES))
a2.errorbar(k, np.rad2deg(res.parameters), yerr=np.rad2deg(2.576 * res.std), fmt="o", ms=3,
            label="identified, 99 % interval")
a2.plot(k, np.rad2deg(error), "x", label="the build's")
a2.set_xticks(k, PARAMETER_NAMES, rotation=90, fontsize=6)
a2.set_ylabel("deviation from nominal [deg]")
a2.legend(fontsize=8)
fig.tight_layout()
plt.show()
