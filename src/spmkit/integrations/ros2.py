"""A ROS 2 node around the online tracker (extra ``ros``: ROS 2 Jazzy's rclpy wheels).

Node ``spmkit`` (:class:`TrackerNode`):

* subscribes ``~/target`` (``geometry_msgs/QuaternionStamped``: the platform's
  target orientation in the base frame; its rate is estimated from consecutive
  messages) and ``joint_states`` (``sensor_msgs/JointState``: the measured joints;
  the first one starts the tracker there, the later ones give the tracking error);
* publishes, every period of ``rate_hz``, ``~/joint_command``
  (``sensor_msgs/JointState``: positions and velocities), at ``trajectory_rate_hz``
  ``~/joint_trajectory`` (``trajectory_msgs/JointTrajectory``: the next
  ``horizon_s`` of certified set-points with positions, velocities and
  accelerations, as ros2_control's joint_trajectory_controller takes on its
  ``~/joint_trajectory`` topic) and ``~/status`` (``std_msgs/String``, JSON: the
  status, its reason, KCI, clearance, measured tracking error, compute time);
* on ``~/plan`` (``geometry_msgs/QuaternionStamped``) plans the whole offline motion
  from the commanded joints to that orientation (:func:`spmkit.planner.plan`, in a
  background thread) and publishes it on ``~/planned_trajectory``
  (``trajectory_msgs/JointTrajectory``) with a JSON line on ``~/status``.

Parameters: ``rate_hz``, ``joint_names``, ``frame_id``, ``horizon_s`` (0.05 s) and
``trajectory_rate_hz`` (10 Hz): each horizon costs ``horizon_s x rate_hz`` tracker
periods of compute (:meth:`~spmkit.online.Tracker.preview`).  The set-points advance
one period per timer call: a late timer slows the commanded motion in wall time, never
breaks its limits.
"""

from __future__ import annotations

import gc
import json
import threading
import time
from typing import Any, ClassVar

import numpy as np

from ..rotations import wrap_angle

__all__ = ["DEFAULT_JOINT_NAMES", "STALE_TARGET", "TrackerNode", "quaternion_to_euler", "run_node"]

DEFAULT_JOINT_NAMES = ("theta1", "theta2", "theta3")
#: s without a new target after which its estimated rate is dropped
STALE_TARGET = 0.1


def quaternion_to_euler(x: float, y: float, z: float, w: float) -> np.ndarray:
    """ZYX Euler angles (3,) rad of a unit quaternion (scalar last, as ROS)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat([x, y, z, w]).as_euler("ZYX")


def euler_to_quaternion_xyzw(euler: Any) -> np.ndarray:
    """Quaternion (4,) (x, y, z, w) of ZYX Euler angles (3,) rad."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("ZYX", euler).as_quat()


class _NodeLogic:
    """The node's behaviour (its rclpy class is made at run time: :func:`_make_node_class`,
    so that importing this module needs no ROS).  ``self._msgs``: the message types."""

    _msgs: ClassVar[dict[str, Any]] = {}

    def __init__(self, scenario: Any, rate_hz: float | None = None) -> None:
        super().__init__("spmkit")
        from ..online import Tracker

        self.scenario = scenario
        rate = float(self.declare_parameter("rate_hz", rate_hz or 1000.0).value)
        names = list(self.declare_parameter("joint_names",
                                            list(DEFAULT_JOINT_NAMES)).value)
        self.frame_id = str(self.declare_parameter("frame_id", "base").value)
        self.horizon_s = float(self.declare_parameter("horizon_s", 0.05).value)
        traj_rate = float(self.declare_parameter("trajectory_rate_hz", 10.0).value)
        if len(names) != 3 or len(set(names)) != 3:
            raise ValueError(f"joint_names must be 3 distinct names, got {names}")
        self.joint_names = names
        self.tracker = Tracker.from_scenario(scenario, rate_hz=rate)
        self.started = False
        self.target: np.ndarray | None = None
        self.target_rate = np.zeros(3)
        self._last_target: tuple[float, np.ndarray] | None = None
        self._target_seen = 0.0
        self.measured: np.ndarray | None = None
        self.last_sp: Any = None
        self.compute_ms = 0.0
        self._lock = threading.Lock()
        self._planning = False
        self._connect(rate, traj_rate)

    def _connect(self, rate: float, traj_rate: float) -> None:
        """The publishers, subscriptions and timers."""
        JointState, JointTrajectory = self._msgs["JointState"], self._msgs["JointTrajectory"]
        QuaternionStamped, String = self._msgs["QuaternionStamped"], self._msgs["String"]
        self.pub_cmd = self.create_publisher(JointState, "~/joint_command", 10)
        self.pub_traj = self.create_publisher(JointTrajectory, "~/joint_trajectory", 10)
        self.pub_status = self.create_publisher(String, "~/status", 10)
        self.pub_plan = self.create_publisher(JointTrajectory, "~/planned_trajectory", 10)
        self.create_subscription(QuaternionStamped, "~/target", self._on_target, 10)
        self.create_subscription(JointState, "joint_states", self._on_joints, 10)
        self.create_subscription(QuaternionStamped, "~/plan", self._on_plan, 10)
        self.create_timer(1.0 / rate, self._tick)
        self.create_timer(1.0 / traj_rate, self._publish_horizon)

    # -------------------------------------------------------------- inputs
    def _on_target(self, msg: Any) -> None:
        q = msg.quaternion
        try:
            e = quaternion_to_euler(q.x, q.y, q.z, q.w)
        except ValueError:  # a zero or non-finite quaternion: ignored, said once
            self._status({"target": "ignored", "reason": "not a rotation quaternion"})
            return
        self._target_seen = time.monotonic()
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        now = stamp if stamp > 0 else time.monotonic()
        with self._lock:
            if self._last_target is not None and now > self._last_target[0]:
                d = wrap_angle(e - self._last_target[1])
                self.target_rate = d / (now - self._last_target[0])
            self._last_target = (now, e)
            self.target = e

    def _on_joints(self, msg: Any) -> None:
        pos = dict(zip(msg.name, msg.position, strict=False))
        if not all(n in pos for n in self.joint_names):
            return
        q = np.array([pos[n] for n in self.joint_names], dtype=np.float64)
        if not np.isfinite(q).all():  # a bad reading: ignored, said, the node stays up
            self._status({"joint_states": "ignored",
                          "reason": "a joint position is NaN or infinite"})
            return
        with self._lock:
            self.measured = q
            if not self.started:
                from ..errors import SpmkitError

                try:
                    self.tracker.reset(q, pose=self.scenario.initial_pose)
                    self.started = True
                except SpmkitError as exc:  # (TrackerError, InvalidInputError)
                    self._status({"status": "error", "reason": str(exc)})

    def _on_plan(self, msg: Any) -> None:
        if self._planning:
            self._status({"plan": "busy"})
            return
        q = msg.quaternion
        try:
            goal = quaternion_to_euler(q.x, q.y, q.z, q.w)
        except ValueError:
            self._status({"plan": "failed", "reason": "not a rotation quaternion"})
            return
        start = self.tracker.state[0] if self.started else self.scenario.start
        self._planning = True
        threading.Thread(target=self._plan, args=(start.copy(), goal), daemon=True).start()

    def _plan(self, start: np.ndarray, goal_pose: np.ndarray) -> None:
        import dataclasses

        from ..errors import SpmkitError
        from ..planner import plan
        from ..planner.scenario_file import nearest_turn

        try:
            s = self.scenario
            # the short way, the turn inside the joint ranges
            goal = nearest_turn(s.robot.ik(goal_pose, s.working_mode), start,
                                s.joint_range)
            sc = dataclasses.replace(s, start=start, goal=goal, goal_pose=goal_pose,
                                     start_pose=None, via=np.empty((0, 3)), via_poses=None,
                                     via_times=None, target=None)
            object.__setattr__(sc, "_validated", False)
            result = plan(sc, fk="exact")
            sample = result.trajectory.sample(100.0)
            m = self._trajectory_msg(zip(sample.time, sample.position, sample.velocity,
                                         sample.acceleration, strict=True))
            self.pub_plan.publish(m)
            self._status({"plan": "feasible" if result.success else "failed",
                          "reason": result.reason, "duration": result.trajectory.duration,
                          "points": len(m.points)})
        except SpmkitError as exc:
            self._status({"plan": "failed", "reason": str(exc)})
        finally:
            self._planning = False

    # -------------------------------------------------------------- outputs
    def _tick(self) -> None:
        with self._lock:
            if not self.started:
                return
            target = self.target if self.target is not None else self.tracker._pose
            rate = self.target_rate if self.target is not None else None
            if rate is not None and time.monotonic() - self._target_seen > STALE_TARGET:
                rate = None  # no new target for a while: it is taken as standing still
            t0 = time.perf_counter()
            sp = self.tracker.step(target, rate)
            self.compute_ms = 1e3 * (time.perf_counter() - t0)
            self.last_sp = sp
        JointState_ = self._msgs["JointState"]
        msg = JointState_()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.frame_id
        msg.name = self.joint_names
        msg.position = sp.position.tolist()
        msg.velocity = sp.velocity.tolist()
        self.pub_cmd.publish(msg)

    def _publish_horizon(self) -> None:
        with self._lock:
            if not self.started or self.last_sp is None:
                return
            target = self.target if self.target is not None else self.tracker._pose
            n = max(1, round(self.horizon_s * self.tracker.rate_hz))
            every = max(1, n // 20)
            points = self.tracker.preview(target, n, every)
            sp = self.last_sp
            err = (None if self.measured is None
                   else float(np.abs(self.measured - sp.position).max()))
        m = self._trajectory_msg((p.time - sp.time, p.position, p.velocity, p.acceleration)
                                 for p in points)
        self.pub_traj.publish(m)
        self._status({"status": sp.status, "reason": sp.reason, "kci": sp.kci,
                      "clearance": None if not np.isfinite(sp.clearance) else sp.clearance,
                      "measured_tracking_error": err, "compute_ms": self.compute_ms,
                      "overruns": self.tracker.timing.overruns,
                      "worst_compute_ms": 1e3 * self.tracker.timing.worst, "time": sp.time})

    def _trajectory_msg(self, points: Any) -> Any:
        """A ``trajectory_msgs/JointTrajectory`` stamped now, of ``(time from start,
        positions, velocities, accelerations)`` tuples."""
        m = self._msgs["JointTrajectory"]()
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = self.frame_id
        m.joint_names = self.joint_names
        point = self._msgs["JointTrajectoryPoint"]
        for t, p, v, a in points:
            m.points.append(_point(point, t, p, v, a))
        return m

    def _status(self, payload: dict[str, Any]) -> None:
        self.pub_status.publish(self._msgs["String"](data=json.dumps(payload)))


def _make_node_class() -> type:
    """The rclpy node class of :class:`_NodeLogic` (rclpy and the message packages imported
    here, when a node is made)."""
    from geometry_msgs.msg import QuaternionStamped
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    class _TrackerNode(_NodeLogic, Node):
        _msgs: ClassVar[dict[str, Any]] = {
            "QuaternionStamped": QuaternionStamped, "JointState": JointState,
            "String": String, "JointTrajectory": JointTrajectory,
            "JointTrajectoryPoint": JointTrajectoryPoint}

    return _TrackerNode


def _point(Point: Any, t: float, p: Any, v: Any, a: Any) -> Any:
    """A JointTrajectoryPoint at ``t`` s from the start."""
    pt = Point()
    pt.positions = [float(x) for x in p]
    pt.velocities = [float(x) for x in v]
    pt.accelerations = [float(x) for x in a]
    sec = int(t)
    pt.time_from_start.sec = sec
    pt.time_from_start.nanosec = min(999_999_999, round((t - sec) * 1e9))
    return pt


def TrackerNode(scenario: Any, rate_hz: float | None = None) -> Any:
    """The ``spmkit`` node of a scenario (rclpy must be initialised)."""
    return _make_node_class()(scenario, rate_hz)


def run_node(scenario: Any, rate_hz: float | None = None,
             stop: threading.Event | None = None) -> None:
    """Spin the node until ``stop`` is set or KeyboardInterrupt (the CLI turns SIGINT and
    SIGTERM into one); then destroy it and shut rclpy down."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = TrackerNode(scenario, rate_hz)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        gc.collect()
        gc.freeze()  # the set-up's objects are never scanned again: no long GC pauses
        while rclpy.ok() and not (stop is not None and stop.is_set()):
            executor.spin_once(timeout_sec=0.05)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        # the frozen set-up is never collected, not even at exit, where nanobind (ruckig's
        # bindings) would report every instance it still holds as leaked: free it now
        node = None
        gc.unfreeze()
        gc.collect()
