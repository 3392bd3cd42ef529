"""Throughput and latency of the exact Agile Eye kinematics, and of a general SPM's FK.

Run: ``python benchmarks/bench_kinematics.py``.  Baselines, timed in the same
run: a per-pose ``scipy.optimize.least_squares`` forward kinematics on the same
joint angles, and scipy's ``Rotation.from_euler`` for the rotation matrices.
"""

from __future__ import annotations

import numpy as np
from _common import median_time, print_table, size, verdict
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from spmkit import AgileEye
from spmkit.rotations import euler_to_matrix

N = size(1_000_000, 4000)
N_BASELINE = size(300, 10)


def least_squares_fk(robot: AgileEye, theta: np.ndarray, guess: np.ndarray) -> np.ndarray:
    """Baseline FK of one joint vector: solve the closure equations w_i . v_i = 0."""
    s, c = np.sin(theta), np.cos(theta)
    w = np.array([[0, -s[0], c[0]], [c[1], 0, -s[1]], [-s[2], c[2], 0]])

    def residual(e: np.ndarray) -> np.ndarray:
        r = euler_to_matrix(e)
        return np.array([w[0] @ r[:, 1], w[1] @ r[:, 2], w[2] @ r[:, 0]])

    return least_squares(residual, guess, xtol=1e-14, ftol=1e-14, gtol=1e-14).x


def main() -> None:
    robot = AgileEye()
    rng = np.random.default_rng(0)
    euler = Rotation.random(N, random_state=rng).as_euler("ZYX")
    theta = robot.ik(euler)
    t_ik = median_time(lambda: robot.ik(euler), repeats=5)
    t_fk = median_time(lambda: robot.fk(theta), repeats=5)
    t_rot = median_time(lambda: Rotation.from_euler("ZYX", euler).as_matrix(), repeats=3)
    t_mat = median_time(lambda: euler_to_matrix(euler), repeats=5)
    one_e, one_t = euler[0], theta[0]
    t_ik1 = median_time(lambda: robot.ik(one_e), repeats=7, number=2000)
    t_fk1 = median_time(lambda: robot.fk(one_t), repeats=7, number=2000)
    guesses = robot.fk(theta[:N_BASELINE])[:, 0] + 0.05
    t_ls = median_time(lambda: [least_squares_fk(robot, theta[i], guesses[i])
                                for i in range(N_BASELINE)], repeats=3) / N_BASELINE
    per_pose_fk = t_fk / N
    rows = [
        ("IK throughput, batch of 10^6", f"{N / t_ik:.3g} poses/s", ">= 5e6",
         verdict(N / t_ik >= 5e6)),
        ("exact FK throughput (4 modes), 10^6", f"{N / t_fk:.3g} poses/s", ">= 2e6",
         verdict(N / t_fk >= 2e6)),
        ("baseline: least_squares FK, per pose", f"{t_ls * 1e6:.0f} us", "-", "-"),
        ("FK speedup over least_squares (batched)", f"{t_ls / per_pose_fk:.0f}x", ">= 1000x",
         verdict(t_ls / per_pose_fk >= 1000)),
        ("FK speedup over least_squares (one call)", f"{t_ls / t_fk1:.0f}x", "-", "-"),
        ("single-pose ik latency", f"{t_ik1 * 1e6:.1f} us", "<= 20 us", verdict(t_ik1 <= 20e-6)),
        ("single-pose fk latency", f"{t_fk1 * 1e6:.1f} us", "<= 20 us", verdict(t_fk1 <= 20e-6)),
        ("euler_to_matrix, 10^6", f"{t_mat * 1e3:.0f} ms", "-", "-"),
        ("baseline: scipy Rotation.from_euler().as_matrix(), 10^6", f"{t_rot * 1e3:.0f} ms",
         "-", "-"),
    ]
    print_table("Exact kinematics (AgileEye)", rows)
    print_table("All-solution FK of a general SPM (60, 80, 40, 50) deg", general_rows())


def general_rows() -> list[tuple[str, str, str, str]]:
    """Every assembly mode of 10^6 poses (the compiled kernel, on every CPU this process
    may use) and its peak memory (tracemalloc); the baseline, in the same run: the same
    algorithm vectorised in numpy (spmkit's earlier path, now the tests' reference,
    ``tests/closure_reference.py``) on 2 x 10^4 poses."""
    import sys
    import tracemalloc
    from pathlib import Path

    from spmkit import SphericalParallelManipulator
    from spmkit.robots.closure import threads

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from closure_reference import reference_solve

    robot = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    e = np.random.default_rng(1).uniform(-0.5, 0.5, (N, 3))
    theta = robot.ik(e, 0)
    robot.fk(theta[:size(20_000, 200)])  # load (or, the first time, compile) the kernel
    t_all = median_time(lambda: robot.fk(theta), repeats=3)
    few = theta[:size(20_000, 200)]
    t_np = median_time(lambda: reference_solve(robot, few), repeats=3)
    tracemalloc.start()
    robot.fk(theta)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return [(f"general FK, all modes, 10^6 poses ({threads()} threads)", f"{t_all:.2f} s",
             "< 10 s", verdict(t_all < 10)),
            ("  per pose", f"{t_all / N * 1e6:.2f} us", "-", "-"),
            ("baseline: the same solver vectorised in numpy, per pose (2e4 poses)",
             f"{t_np / len(few) * 1e6:.1f} us", "-", "-"),
            ("peak memory of the 10^6-pose call (chunks of 16384)", f"{peak / 1e6:.0f} MB",
             "< 2 GB", verdict(peak < 2e9))]


if __name__ == "__main__":
    main()
