"""The ROS 2 node: real rclpy nodes on this machine (a private ROS_DOMAIN_ID, localhost).

``spmkit ros2`` runs in a subprocess; a test node plays the robot (joint_states echo
the commands) and the target, and checks what the node publishes: the limits, no
keep-out entered (independent FK), convergence to the IK of a target that stops, a
horizon for a trajectory controller, an offline plan on request, and a clean exit on
SIGINT and SIGTERM.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("ruckig")

from geometry_msgs.msg import QuaternionStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from spmkit.integrations.ros2 import euler_to_quaternion_xyzw, quaternion_to_euler  # noqa: E402
from spmkit.metrics import center_distances  # noqa: E402
from spmkit.planner.scenario import Scenario  # noqa: E402
from spmkit.rotations import geodesic_distance  # noqa: E402

SCENARIO = "examples/tracking_scenario.toml"
RATE = 250.0


def _env():
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(100 + os.getpid() % 100)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _start():
    env = _env()
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    proc = subprocess.Popen([sys.executable, "-m", "spmkit", "ros2", SCENARIO, "--rate",
                             str(RATE)], env=env, stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    assert "running" in line, line
    return proc


def _stop(proc, sig):
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("the node did not stop within 15 s")
    assert "Traceback" not in err, err
    # stopped while spinning (exit 0), or while the node was still starting (the command
    # line's one line and 130 / 143, as every spmkit command)
    assert (proc.returncode == 0 and "stopped" in err) or (
        proc.returncode in (130, 143) and err.strip().endswith(("interrupted",
                                                                 "terminated"))), err
    return err


def test_quaternion_conversions_round_trip():
    rng = np.random.default_rng(0)
    for e in rng.uniform(-1.2, 1.2, (20, 3)):
        q = euler_to_quaternion_xyzw(e)
        assert np.abs(quaternion_to_euler(*q) - e).max() < 1e-12


def test_the_node_tracks_a_target_within_limits_and_stops_cleanly():
    s = Scenario.from_file(SCENARIO)
    proc = _start()
    try:
        rclpy.init()
        node = rclpy.create_node("spmkit_test")
        commands, statuses, horizons, plans = [], [], [], []
        node.create_subscription(JointState, "/spmkit/joint_command",
                                 lambda m: commands.append(m), 100)
        node.create_subscription(String, "/spmkit/status",
                                 lambda m: statuses.append(json.loads(m.data)), 100)
        node.create_subscription(JointTrajectory, "/spmkit/joint_trajectory",
                                 lambda m: horizons.append(m), 10)
        node.create_subscription(JointTrajectory, "/spmkit/planned_trajectory",
                                 lambda m: plans.append(m), 10)
        joints = node.create_publisher(JointState, "/joint_states", 10)
        target = node.create_publisher(QuaternionStamped, "/spmkit/target", 10)
        plan = node.create_publisher(QuaternionStamped, "/spmkit/plan", 10)
        final = np.radians([10.0, -8.0, 6.0])  # a safe pose the target stops at
        t0 = time.monotonic()
        measured = s.start.copy()

        def send(pub, euler):
            m = QuaternionStamped()
            m.header.stamp = node.get_clock().now().to_msg()
            m.header.frame_id = "base"
            x, y, z, w = euler_to_quaternion_xyzw(euler)
            m.quaternion.x, m.quaternion.y, m.quaternion.z, m.quaternion.w = x, y, z, w
            pub.publish(m)

        asked = False
        while time.monotonic() - t0 < 7.0:
            t = time.monotonic() - t0
            js = JointState()
            js.name = ["theta1", "theta2", "theta3"]
            js.position = (commands[-1].position.tolist() if commands else measured.tolist())
            # issue 32 item 4: NaN and inf readings before the first valid one are ignored
            if not any(st.get("joint_states") == "ignored" for st in statuses) and t < 3.0:
                js.position = [np.nan if int(10 * t) % 2 else np.inf, 0.0, 0.0]
            joints.publish(js)
            if t < 1.5:  # a moving target (0.25 rad circle)
                send(target, [0.25 * np.sin(2 * t), 0.25 * np.cos(2 * t) - 0.25, 0.1 * t])
            else:
                send(target, final)
            if t > 4.0 and not asked:
                send(plan, np.radians([-15.0, 10.0, 5.0]))
                asked = True
            rclpy.spin_once(node, timeout_sec=0.01)
        node.destroy_node()
        rclpy.shutdown()
    finally:
        err = _stop(proc, signal.SIGTERM)
    assert len(commands) > 200, err
    vmax = np.asarray(s.limits.max_velocity)
    fk_pose = s.initial_pose
    for m in commands:
        assert list(m.name) == ["theta1", "theta2", "theta3"]
        v = np.asarray(m.velocity)
        assert (np.abs(v) <= vmax * (1 + 1e-9)).all()
        every = s.robot.fk(np.asarray(m.position))
        fk_pose = every[int(np.argmin(geodesic_distance(every, fk_pose)))]
        d = center_distances(fk_pose, s.ball_centers, "euler") - s.ball_radii
        assert d.min() >= s.options.clearance - 1e-9
    goal = s.robot.ik(final, s.working_mode)
    assert np.abs(np.asarray(commands[-1].position) - goal).max() < 1e-6
    assert any(st.get("status") == "tracking" for st in statuses)
    ticks = [st for st in statuses if "status" in st]  # each reports its missed deadlines
    assert all(isinstance(st["overruns"], int) and st["worst_compute_ms"] >= 0 for st in ticks)
    assert horizons and len(horizons[-1].points) >= 1
    assert len(horizons[-1].points[0].accelerations) == 3
    assert plans and len(plans[-1].points) > 10, statuses[-5:]
    assert any(st.get("plan") == "feasible" for st in statuses)
    assert any(st.get("joint_states") == "ignored" for st in statuses)
    assert "leaked" not in err  # (nanobind's reference-count report at exit: none)


def test_the_node_stops_cleanly_on_sigint():
    _stop(_start(), signal.SIGINT)
