"""Inverse dynamics of the closed chain: spmkit's vectorised torques vs MuJoCo's.

Run: ``python benchmarks/bench_dynamics.py`` (needs ``mujoco``, extra ``sim``).

The paper's robot with the masses of ``examples/paper_dynamics.toml``, a seeded
random smooth motion sampled N times.  spmkit: ``robot.inverse_dynamics`` on the
whole batch.  The baseline in the same run: MuJoCo's recursive Newton-Euler
(``mj_inverse`` on the exported tree with the loop constraints off) per sample,
given every hinge's position, velocity and acceleration (the passive ones from
spmkit's kinematics, accelerations by central differences in time), its
generalised forces projected on the actuated joints by the virtual power of the
loop-closed velocities: the actuator torques by another algorithm.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from _common import median_time, print_table, size, verdict

from spmkit import Scenario
from spmkit.integrations.mujoco import configuration, joint_velocities, to_mjcf

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    import mujoco

    s = Scenario.from_file(ROOT / "examples" / "paper_dynamics.toml")
    robot, masses = s.robot, s.body.mass_model_of(s.robot)
    rng = np.random.default_rng(0)
    w, phase = rng.uniform(1.0, 4.0, 3), rng.uniform(0, 2 * np.pi, 3)
    e0 = s.initial_pose
    q0 = robot.ik(e0, s.working_mode)

    def motion(t):
        return (q0 + 0.2 * np.sin(np.outer(t, w) + phase) - 0.2 * np.sin(phase),
                0.2 * w * np.cos(np.outer(t, w) + phase),
                -0.2 * w ** 2 * np.sin(np.outer(t, w) + phase))

    n = size(100_000, 2000)
    t = np.linspace(0.0, 2.0, n)
    q, qd, qdd = motion(t)
    poses = robot.fk_path(q, e0)
    ours = median_time(lambda: robot.inverse_dynamics(q, qd, qdd, masses, poses=poses),
                       repeats=5)
    tau = robot.inverse_dynamics(q, qd, qdd, masses, poses=poses)

    m = mujoco.MjModel.from_xml_string(to_mjcf(robot, masses, s.body, reference_pose=e0,
                                               working_mode=s.working_mode))
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    d = mujoco.MjData(m)
    k = size(2000, 50)  # samples for the per-sample baseline
    idx = np.linspace(0, n - 1, k).astype(int)
    h = 1e-6
    qa, qb = motion(t[idx] - h), motion(t[idx] + h)
    va = joint_velocities(robot, qa[0], qa[1], robot.fk_path(qa[0], e0))
    vb = joint_velocities(robot, qb[0], qb[1], robot.fk_path(qb[0], e0))
    qacc = (vb - va) / (2 * h)
    qpos = configuration(robot, q[idx], poses[idx], e0, s.working_mode)
    qvel = joint_velocities(robot, q[idx], qd[idx], poses[idx])
    # the loop-closed velocities of unit actuated rates: qvel = G qdot, per sample
    g = np.stack([joint_velocities(robot, q[idx], np.broadcast_to(np.eye(3)[j], (k, 3)),
                                   poses[idx]) for j in range(3)], axis=-1)  # (k, 7, 3)

    def baseline():
        out = np.empty((k, 3))
        for i in range(k):
            d.qpos[:], d.qvel[:], d.qacc[:] = qpos[i], qvel[i], qacc[i]
            mujoco.mj_inverse(m, d)
            out[i] = d.qfrc_inverse @ g[i]
        return out

    t0 = time.perf_counter()
    theirs = baseline()
    base = (time.perf_counter() - t0) / k
    gap = float(np.abs(theirs - tau[idx]).max())
    peak = float(np.abs(tau).max())
    rows = [
        ("spmkit inverse dynamics, 10^5 samples", f"{ours / n * 1e6:.2f} us / sample",
         "-", "-"),
        ("baseline: MuJoCo mj_inverse per sample (+ projection)", f"{base * 1e6:.1f} us / "
         "sample", "-", "-"),
        ("spmkit / baseline time per sample", f"{(ours / n) / base:.2f}", "<= 0.2",
         verdict((ours / n) / base <= 0.2)),
        ("largest difference of the torques (2000 samples)", f"{gap:.2g} N m "
         f"(peak {peak:.3g})", "<= 1e-6 N m", verdict(gap <= 1e-6)),
    ]
    print_table("Inverse dynamics of the closed chain (Agile Eye with masses)", rows)


if __name__ == "__main__":
    main()
