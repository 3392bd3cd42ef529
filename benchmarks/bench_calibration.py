"""Calibration of a built SPM: time and accuracy on synthetic data.

Run: ``python benchmarks/bench_calibration.py``.

Builds of the symmetric SPM with the Agile Eye's arcs, perturbed by offsets
+-2 deg, axes +-1 deg and arcs +-0.5 deg, measured at 200 poses (joint noise
0.01 deg, orientation noise 0.05 deg per axis); five seeds.  spmkit's
calibration (implicit closure residuals, :func:`spmkit.calibration.calibrate`)
is compared in the same run with the textbook baseline: the same parameters
fitted to the orientation error of the forward kinematics (Newton FK from the
measured orientation at every evaluation, ``scipy.optimize.least_squares``).
Both are scored on 300 held-out exact poses.  A third row calibrates the same data
seen through a motion-capture world frame and a marker frame at random attitudes
(``frames=True``, a hand-eye calibration), scored in the robot's frame.
"""

from __future__ import annotations

import time

import numpy as np
from _common import print_table, size
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from spmkit.calibration import (
    PARAMETER_NAMES,
    calibrate,
    orientation_errors,
    robot_from_parameters,
)
from spmkit.robots.axes import AxesSPM
from spmkit.rotations import matrix_to_euler

D = np.deg2rad
SQ, SR = D(0.01), D(0.05)


def nominal() -> AxesSPM:
    b = np.arccos(1 / np.sqrt(3))
    ang = D([0.0, 120.0, 240.0])
    ring = np.stack([np.sin(b) * np.cos(ang), np.sin(b) * np.sin(ang), np.cos(b) * np.ones(3)],
                    1)
    return AxesSPM(ring * [1, 1, -1], ring, np.pi / 2, np.pi / 2)


def measure(build: AxesSPM, n: int, rng, noisy: bool = True):
    e = rng.uniform(-0.6, 0.6, (3 * n, 3))
    q = build.ik(e, 0, on_invalid="nan")
    keep = np.isfinite(q).all(axis=1)
    q, rot = q[keep][:n], Rotation.from_euler("ZYX", e[keep][:n])
    if noisy:
        q = q + rng.normal(0, SQ, q.shape)
        rot = Rotation.from_rotvec(rng.normal(0, SR, (n, 3))) * rot
    return q, rot


def fk_baseline(nom: AxesSPM, q, rot) -> AxesSPM:
    meas = rot.as_matrix()
    guess = matrix_to_euler(meas)

    def residuals(x):
        robot = robot_from_parameters(nom, x)
        pose, ok = robot.refine_fk(q, guess)
        pred = Rotation.from_euler("ZYX", pose)
        r = (rot.inv() * pred).as_rotvec() / SR
        return np.where(ok[:, None], r, 1e3).ravel()

    fit = least_squares(residuals, np.zeros(len(PARAMETER_NAMES)), loss="soft_l1", f_scale=3.0,
                        x_scale=np.full(len(PARAMETER_NAMES), 1e-2))
    return robot_from_parameters(nom, fit.x)


def rms_deg(e) -> float:
    return float(np.rad2deg(np.sqrt(np.nanmean(e ** 2))))


def main() -> None:
    nom = nominal()
    t_ours, t_base, e_ours, e_base, e_nom = [], [], [], [], []
    t_frames, e_frames = [], []
    for seed in range(size(5, 1)):
        rng = np.random.default_rng(seed)
        error = np.concatenate([np.r_[rng.normal(0, D(0.7), 4), rng.uniform(-D(0.5), D(0.5), 2),
                                      rng.uniform(-D(2), D(2))] for _ in range(3)])
        build = robot_from_parameters(nom, error)
        q, rot = measure(build, size(200, 40), rng)
        hq, hrot = measure(build, size(300, 20), rng, noisy=False)
        t0 = time.perf_counter()
        res = calibrate(nom, q, rot, joint_noise=SQ, orientation_noise=SR)
        t_ours.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        base = fk_baseline(nom, q, rot)
        t_base.append(time.perf_counter() - t0)
        e_ours.append(rms_deg(orientation_errors(res.robot, hq, hrot)))
        e_base.append(rms_deg(orientation_errors(base, hq, hrot)))
        e_nom.append(rms_deg(orientation_errors(nom, hq, hrot)))
        world, marker = Rotation.random(2, random_state=seed)
        t0 = time.perf_counter()
        framed = calibrate(nom, q, world * rot * marker, joint_noise=SQ, orientation_noise=SR,
                           frames=True)
        t_frames.append(time.perf_counter() - t0)
        e_frames.append(rms_deg(orientation_errors(framed.robot, hq, framed.to_robot_frame(
            world * hrot * marker))))
    med = np.median
    rows = [
        ("calibrate 200 poses (spmkit, implicit)", f"{med(t_ours):.2f} s", "< 2 s",
         "yes" if med(t_ours) < 2 else "NO"),
        ("baseline: FK-residual least squares", f"{med(t_base):.2f} s", "-", "-"),
        ("held-out FK error, spmkit", f"{med(e_ours):.4f} deg", "<= 0.1 deg (2x noise)",
         "yes" if max(e_ours) <= 0.1 else "NO"),
        ("held-out FK error, baseline", f"{med(e_base):.4f} deg", "-", "-"),
        ("held-out FK error, nominal robot", f"{med(e_nom):.3f} deg", ">= 10x spmkit's",
         "yes" if min(np.array(e_nom) / np.array(e_ours)) >= 10 else "NO"),
        ("calibrate 200 poses with the mocap frames (hand-eye)", f"{med(t_frames):.2f} s",
         "< 2 s", "yes" if med(t_frames) < 2 else "NO"),
        ("held-out FK error, with the frames", f"{med(e_frames):.4f} deg",
         "<= 0.1 deg (2x noise)", "yes" if max(e_frames) <= 0.1 else "NO"),
    ]
    print_table("Calibration (5 seeded builds, 200 poses each; medians)", rows)


if __name__ == "__main__":
    main()
