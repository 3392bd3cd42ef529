"""The closed chain of an SPM in MuJoCo: MJCF export and configurations.

:func:`to_mjcf` writes the mechanism as a kinematic tree closed by equality
constraints:

* leg i (1..3): body ``proximal{i}`` on hinge ``theta{i}`` (the actuated joint,
  its position the encoder reading), body ``distal{i}`` on hinge ``beta{i}``
  (about ``w_i``); the platform (body ``platform``, its frame the platform frame
  of spmkit's FK) hangs from ``distal1`` on hinge ``gamma1`` (about ``v_1``);
* legs 2 and 3 close on the platform with a ``connect`` constraint at the point
  of ``v_i`` on the distal sphere: both bodies already turn about the centre, so
  one common point makes the pair a hinge about ``v_i``;
* every body's frame at ``qpos0`` is its frame at the reference pose (bodies in
  spmkit's link frames, :mod:`spmkit.robots.dynamics`), so the inertias are the
  :class:`~spmkit.robots.inertia.MassModel` 's as they are;
* the link tubes as chains of capsules along their arcs (collisions between links
  of different legs; a body never collides with its parent), the keep-out balls
  as markers (the platform's z axis at each ball's centre orientation, on the
  sphere of radius 1.3 x the body's size, radius the ball's angle on it), motor
  actuators ``theta1..3`` (torque, N m) and a keyframe ``start``.

Solver settings that hold the loops: the equality constraints with ``solref``
``EQUALITY_SOLREF`` (a time constant of 4 time steps) and ``solimp``
``EQUALITY_SOLIMP``, RK4 at ``timestep`` (default 2e-4 s), no contact margin.
The loop-closure error this leaves is measured in ``tests/test_mujoco.py``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from .._text import printable
from .._validation import as_vectors, check_number
from ..errors import InvalidInputError, SimulationError
from ..planner.scenario import Ball
from ..planner.torques import scenario_masses
from ..robots.body import LegBody
from ..robots.dynamics import body_motion
from ..robots.inertia import LENGTH_UNITS, MassModel, RigidBody, arc_frame
from ..robots.joint_range import JointRange
from ..rotations import euler_to_matrix, geodesic_distance, matrix_to_euler

__all__ = ["EQUALITY_SOLIMP", "JOINT_ORDER", "PD_BANDWIDTH_HZ", "Simulation", "configuration",
           "joint_velocities", "simulate", "to_mjcf"]

Array = NDArray[np.float64]

#: The hinges of the tree in MuJoCo's order (depth first): qpos follows it.
JOINT_ORDER = ("theta1", "beta1", "gamma1", "theta2", "beta2", "theta3", "beta3")
EQUALITY_SOLIMP = (0.999, 0.9999, 0.001, 0.5, 2.0)
_MIN_MASS = 1e-9  # kg: MuJoCo needs mass on every moving body


def _fmt(x: ArrayLike) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(x))


def _quat(mat: Array) -> str:
    x, y, z, w = Rotation.from_matrix(mat).as_quat()
    return _fmt([w, x, y, z])


def _frames(robot: Any, q: Array, pose: Array) -> tuple[Array, Array, Array]:
    """Proximal and distal link frames (3, 3, 3) and the platform frame (3, 3)."""
    u = np.asarray(robot.base_axes_array, dtype=np.float64)
    w = robot.legs.intermediate_axes(q)
    rot = euler_to_matrix(pose)
    v = robot.legs.platform_axes_of(rot)
    return arc_frame(u, w), arc_frame(w, v), rot


def configuration(robot: Any, joints: ArrayLike, poses: ArrayLike,
                  reference_pose: ArrayLike = (0.0, 0.0, 0.0),
                  working_mode: int = 0) -> Array:
    """MuJoCo's ``qpos`` (..., 7) (order :data:`JOINT_ORDER`) of joint readings and poses.

    Parameters
    ----------
    robot : SphericalManipulator
    joints : array_like, shape (..., 3)
        Encoder readings (rad).
    poses : array_like, shape (..., 3)
        The platform's ZYX Euler poses (the assembly mode).
    reference_pose, working_mode
        As given to :func:`to_mjcf`.

    Returns
    -------
    ndarray, shape (..., 7)
        The readings, and the passive hinges' angles from the reference configuration.
    """
    q = as_vectors(joints, "joints")
    e = as_vectors(poses, "poses")
    ref = as_vectors(reference_pose, "reference_pose")
    q0 = robot.ik(ref, working_mode)
    fp0, fd0, r0 = _frames(robot, q0, ref)
    fp, fd, rot = _frames(robot, q, e)

    def hinge(parent0: Array, child0: Array, parent: Array, child: Array, axis: Array) -> Array:
        rel0 = np.swapaxes(parent0, -1, -2) @ child0
        rel = np.swapaxes(parent, -1, -2) @ child
        turn = Rotation.from_matrix((np.swapaxes(rel0, -1, -2) @ rel).reshape(-1, 3, 3))
        return (turn.as_rotvec() @ axis).reshape(rel.shape[:-2])

    ex = np.array([1.0, 0.0, 0.0])
    beta = np.stack([hinge(fp0[i], fd0[i], fp[..., i, :, :], fd[..., i, :, :], ex)
                     for i in range(3)], axis=-1)
    v1 = np.asarray(robot.legs.platform_axes, dtype=np.float64)[0]
    gamma = hinge(fd0[0], r0, fd[..., 0, :, :], rot, v1)
    return np.stack([q[..., 0], beta[..., 0], gamma, q[..., 1], beta[..., 1], q[..., 2],
                     beta[..., 2]], axis=-1)


def joint_velocities(robot: Any, joints: ArrayLike, velocities: ArrayLike,
                     poses: ArrayLike) -> Array:
    """MuJoCo's ``qvel`` (..., 7) (order :data:`JOINT_ORDER`) of a joint motion: the
    readings' rates and the passive hinges' exact rates (:func:`body_motion`).

    Parameters
    ----------
    robot : SphericalManipulator
    joints, velocities, poses : array_like, shape (..., 3)
        Readings (rad), their rates (rad/s) and the platform's ZYX poses.

    Returns
    -------
    ndarray, shape (..., 7)
    """
    qd = as_vectors(velocities, "velocities", angle=False)
    bm = body_motion(robot, joints, qd, np.zeros_like(qd), poses)
    v1 = bm.platform_frame @ np.asarray(robot.legs.platform_axes,
                                        dtype=np.float64)[0]
    gamma = np.sum((bm.platform_omega - bm.distal_omega[..., 0, :]) * v1, axis=-1)
    b = bm.passive_rates
    return np.stack([qd[..., 0], b[..., 0], gamma, qd[..., 1], b[..., 1], qd[..., 2],
                     b[..., 2]], axis=-1)


def _inertial(parent: ET.Element, body: RigidBody) -> None:
    i = body.inertia
    m = max(body.mass, _MIN_MASS)
    floor = _MIN_MASS * 1e-6
    ET.SubElement(parent, "inertial", pos=_fmt(body.com), mass=f"{m:.17g}",
                  fullinertia=_fmt([i[0, 0] + floor, i[1, 1] + floor, i[2, 2] + floor,
                                    i[0, 1], i[0, 2], i[1, 2]]))


def _arc_capsules(parent: ET.Element, name: str, radius: float, angle: float, tube: float,
                  rgba: str) -> None:
    """Capsules along the arc from the frame's x axis toward its y axis."""
    if tube <= 0:
        return
    # enough segments that the chords stay within 2 % of the tube radius of the arc
    n = int(np.clip(np.ceil(angle / (2 * np.arccos(max(0.0, 1 - 0.02 * tube / radius)))),
                    4, 64))
    s = np.linspace(0.0, angle, n + 1)
    pts = radius * np.stack([np.cos(s), np.sin(s), np.zeros_like(s)], axis=1)
    for k in range(n):
        ET.SubElement(parent, "geom", name=f"{name}_{k}", type="capsule",
                      fromto=_fmt(np.r_[pts[k], pts[k + 1]]), size=f"{tube:.17g}", rgba=rgba,
                      contype="1", conaffinity="1", margin="0", group="1")


def to_mjcf(robot: Any, masses: MassModel | None = None, body: Any = None, *,
            working_mode: int = 0, reference_pose: ArrayLike = (0.0, 0.0, 0.0),
            start_joints: ArrayLike | None = None, start_pose: ArrayLike | None = None,
            balls: Any = (), joint_range: Any = None, timestep: float = 2e-4,
            model_name: str = "spmkit") -> str:
    """The MJCF (XML text) of the closed chain (see the module docstring).

    Parameters
    ----------
    robot : SphericalManipulator
    masses : MassModel, optional
        Default: the robot's own (``robot.masses()``, from the ``[robot.body]`` it was
        loaded with).
    body : LegBody, optional
        The link tubes (capsule geometry; lengths in its unit, written in metres).
        Default the robot's ``body``; without one no geometry is written (the sizes of
        the markers: 1 m).
    working_mode : int
    reference_pose : array_like, shape (3,)
        The pose of ``qpos0`` (must be reachable and regular; default home).
    start_joints, start_pose : array_like, shape (3,), optional
        The keyframe ``start`` (default the reference).
    balls : sequence of Ball
        Keep-out balls, drawn as markers.
    joint_range : JointRange, optional
        Limits of the actuated hinges; default the robot's ``joint_range``.
    timestep : float
        s.
    model_name : str

    Returns
    -------
    str
        MJCF that ``mujoco.MjModel.from_xml_string`` loads.
    """
    masses = robot.masses() if masses is None else masses
    body = getattr(robot, "body", None) if body is None else body
    joint_range = getattr(robot, "joint_range", None) if joint_range is None else joint_range
    balls = _checked_mjcf_inputs(masses, body, balls, joint_range, timestep)
    model_name = printable(str(model_name))  # no control character reaches the XML
    ref = as_vectors(reference_pose, "reference_pose")
    q0 = robot.ik(ref, working_mode)
    if abs(float(np.linalg.det(robot.jacobians(ref, working_mode)[0]))) < 1e-9:
        raise InvalidInputError("the reference pose is singular: give another reference_pose")
    if body is not None and body.unit not in LENGTH_UNITS:
        raise InvalidInputError(f"the body's unit must be one of {', '.join(LENGTH_UNITS)} for "
                                f"MuJoCo (metres), got {body.unit!r}")
    k = LENGTH_UNITS[body.unit] if body is not None else 1.0
    size = body.scale * k if body is not None else 1.0

    root = ET.Element("mujoco", model=str(model_name))
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(root, "option", timestep=f"{timestep:.17g}", gravity=_fmt(masses.gravity),
                  integrator="RK4", cone="elliptic")
    world = _world(root, balls, size)
    fp, fd, r0 = _frames(robot, q0, ref)
    for i in range(3):
        distal = _leg(world, i, robot, masses, body, joint_range, q0, fp, fd, k)
        if i == 0:
            _platform(distal, robot, masses, fd[0].T @ r0, size)
    eq = ET.SubElement(root, "equality")
    v0 = np.asarray(robot.legs.platform_axes, dtype=np.float64)
    for i in (1, 2):
        # the point of v_i at the distal sphere's radius, in distal_i's frame at qpos0
        radius = (body.distal_sphere[i] * k) if body is not None else 1.0
        point = radius * (fd[i].T @ (r0 @ v0[i]))
        ET.SubElement(eq, "connect", name=f"close_leg{i + 1}", body1=f"distal{i + 1}",
                      body2="platform", anchor=_fmt(point), solref=f"{4 * timestep:.17g} 1",
                      solimp=_fmt(EQUALITY_SOLIMP))
    act = ET.SubElement(root, "actuator")
    for i in range(3):
        ET.SubElement(act, "motor", name=f"theta{i + 1}", joint=f"theta{i + 1}", gear="1")
    sq = as_vectors(start_joints, "start_joints") if start_joints is not None else q0
    se = as_vectors(start_pose, "start_pose") if start_pose is not None else ref
    if sq.shape != (3,) or se.shape != (3,):
        raise InvalidInputError("start_joints and start_pose must have shape (3,)")
    ET.SubElement(ET.SubElement(root, "keyframe"), "key", name="start",
                  qpos=_fmt(configuration(robot, sq, se, ref, working_mode)))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _checked_mjcf_inputs(masses: Any, body: Any, balls: Any, joint_range: Any,
                         timestep: float) -> list[Any]:
    """The inputs of :func:`to_mjcf` checked (typed errors); the balls as a list."""
    if not isinstance(masses, MassModel):
        raise InvalidInputError(f"masses must be a MassModel, got {type(masses).__name__}")
    if body is not None and not isinstance(body, LegBody):
        raise InvalidInputError(f"body must be a LegBody, got {type(body).__name__}")
    check_number(timestep, "timestep", positive=True)
    balls = list(balls)
    if not all(isinstance(b, Ball) for b in balls):
        raise InvalidInputError("balls must be Ball objects (a scenario's obstacles and "
                                "singular points)")
    if joint_range is not None and not isinstance(joint_range, JointRange):
        raise InvalidInputError(f"joint_range must be a JointRange, got "
                                f"{type(joint_range).__name__}")
    return balls


def _world(root: ET.Element, balls: list[Any], size: float) -> ET.Element:
    """The world body: a light, the centre and the balls' markers."""
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos="0 0 3", dir="0 0 -1", directional="true")
    ET.SubElement(world, "geom", name="centre", type="sphere", size=f"{0.03 * size:.17g}",
                  rgba="0.3 0.3 0.3 1", contype="0", conaffinity="0", group="2")
    for n, ball in enumerate(balls):
        z = euler_to_matrix(np.asarray(ball.center))[:, 2]
        rr = 1.3 * size
        ET.SubElement(world, "site", name=f"ball{n}", type="sphere", pos=_fmt(rr * z),
                      size=f"{rr * ball.radius:.17g}",
                      rgba="0.9 0.2 0.2 0.35" if ball.kind == "obstacle" else "0.6 0.2 0.8 0.35")
    return world


_LEG_COLOURS = ("0.12 0.47 0.71 1", "1 0.5 0.05 1", "0.17 0.63 0.17 1")


def _leg(world: ET.Element, i: int, robot: Any, masses: MassModel, body: Any,
         joint_range: Any, q0: Array, fp: Array, fd: Array, k: float) -> ET.Element:
    """Leg ``i``'s proximal and distal bodies (with their hinges); the distal body."""
    d = np.asarray(robot.joint_directions, dtype=np.float64)
    arcs = np.asarray(robot.arcs, dtype=np.float64)
    prox = ET.SubElement(world, "body", name=f"proximal{i + 1}", pos="0 0 0",
                         quat=_quat(fp[i]))
    attrs = {"name": f"theta{i + 1}", "type": "hinge", "pos": "0 0 0",
             "axis": _fmt([d[i], 0, 0]), "ref": f"{float(q0[i]):.17g}"}
    if joint_range is not None:
        attrs["range"] = _fmt([joint_range.lower[i], joint_range.upper[i]])
    ET.SubElement(prox, "joint", **attrs)
    _inertial(prox, masses.proximal[i])
    if body is not None:
        _arc_capsules(prox, f"proximal{i + 1}", body.proximal_sphere[i] * k, arcs[i, 0],
                      body.link_radius * k, _LEG_COLOURS[i])
    dist = ET.SubElement(prox, "body", name=f"distal{i + 1}", pos="0 0 0",
                         quat=_quat(fp[i].T @ fd[i]))
    ET.SubElement(dist, "joint", name=f"beta{i + 1}", type="hinge", pos="0 0 0",
                  axis="1 0 0")
    _inertial(dist, masses.distal[i])
    if body is not None:
        _arc_capsules(dist, f"distal{i + 1}", body.distal_sphere[i] * k, arcs[i, 1],
                      body.link_radius * k, _LEG_COLOURS[i])
    return dist


def _platform(distal: ET.Element, robot: Any, masses: MassModel, rel: Array,
              size: float) -> None:
    """The platform, hung from leg 1's distal body on hinge ``gamma1`` about ``v_1``."""
    platform = ET.SubElement(distal, "body", name="platform", pos="0 0 0", quat=_quat(rel))
    v1 = np.asarray(robot.legs.platform_axes, dtype=np.float64)[0]
    ET.SubElement(platform, "joint", name="gamma1", type="hinge", pos="0 0 0", axis=_fmt(v1))
    _inertial(platform, masses.carried)
    ET.SubElement(platform, "site", name="platform_frame", pos="0 0 0",
                  size=f"{0.05 * size:.17g}", type="sphere", rgba="0.2 0.2 0.2 0.6")
    ET.SubElement(platform, "geom", name="platform_z", type="capsule",
                  fromto=_fmt([0, 0, 0, 0, 0, 0.6 * size]),
                  size=f"{0.02 * size:.17g}", rgba="0.2 0.2 0.2 0.6",
                  contype="0", conaffinity="0", group="2")


#: The replay's feedback: a PD of this bandwidth (Hz, critically damped) on each actuated
#: joint, scaled by the joint-space inertia at the start; weak beside the feed-forward.
PD_BANDWIDTH_HZ = 10.0


@dataclass(frozen=True)
class Simulation:
    """A plan replayed in MuJoCo (:func:`simulate`).

    Attributes
    ----------
    times : ndarray, shape (n,)
        s, at the simulation's time step.
    planned, simulated : ndarray, shape (n, 3)
        The plan's joints and MuJoCo's (rad).
    torque : ndarray, shape (n - 1, 3)
        The feed-forward torques (N m, at each step's midpoint).
    feedback : ndarray, shape (n - 1, 3)
        The PD's part of the applied torques (N m).
    pose_gap : float
        Largest geodesic distance (rad) between MuJoCo's platform and spmkit's FK of
        MuJoCo's joints (checked every 10 ms).
    loop_error : float
        Largest violation (m) of the loop constraints.
    contacts : int
        Steps with a contact between links.
    gains : dict
        ``kp`` (N m/rad) and ``kd`` (N m s/rad) per joint, the bandwidth, the time step.
    """

    times: Array
    planned: Array
    simulated: Array
    torque: Array
    feedback: Array
    pose_gap: float
    loop_error: float
    contacts: int
    gains: dict[str, Any]

    @property
    def tracking_error(self) -> float:
        """Largest joint error (rad) over the replay."""
        return float(np.abs(self.simulated - self.planned).max())

    def to_dict(self) -> dict[str, Any]:
        return {"tracking_error_rad": self.tracking_error,
                "pose_gap_rad": self.pose_gap if np.isfinite(self.pose_gap) else None,
                "loop_error_m": self.loop_error, "contact_steps": self.contacts,
                "peak_feedforward_nm": np.abs(self.torque).max(axis=0).tolist(),
                "peak_feedback_nm": np.abs(self.feedback).max(axis=0).tolist(),
                "duration_s": float(self.times[-1] - self.times[0]),
                "steps": len(self.times) - 1, "gains": self.gains}


def _pd_gains(robot: Any, masses: MassModel, q0: Array, pose0: Array,
              bandwidth_hz: float) -> tuple[Array, Array]:
    """The PD's gains (3,), (3,): critically damped at ``bandwidth_hz`` on the joint-space
    inertia at the start (the torques of unit accelerations, without gravity)."""
    bare = MassModel(masses.proximal, masses.distal, masses.platform, masses.payload)
    inertia = np.abs(np.diagonal(robot.inverse_dynamics(
        np.broadcast_to(q0, (3, 3)), np.zeros((3, 3)), np.eye(3), bare,
        poses=np.broadcast_to(pose0, (3, 3)))))
    w = 2 * np.pi * bandwidth_hz
    return w ** 2 * inertia, 2 * w * inertia


def _platform_gap(robot: Any, m: Any, d: Any, joints: Array, near: Array) -> float:
    """The rotation (rad) between MuJoCo's platform and spmkit's FK of its joints (inf
    where the FK does not converge)."""
    fk, ok = robot.refine_fk(joints, near)
    here = matrix_to_euler(d.xmat[m.body("platform").id].reshape(3, 3))
    return float(geodesic_distance(here, fk)) if ok else np.inf


def simulate(scenario: Any, trajectory: Any, *, timestep: float = 1e-4,
             bandwidth_hz: float = PD_BANDWIDTH_HZ, contacts: bool = True) -> Simulation:
    """Replay a trajectory in MuJoCo: spmkit's torques as feed-forward, plus a weak PD.

    The model is :func:`to_mjcf` of the scenario (reference: its start pose); the
    simulation starts from the exact initial state (every joint's position and rate),
    and each step's motor torque is the inverse dynamics at the step's midpoint (RK4
    holds the control over a step) plus the PD on the actuated joints.

    Parameters
    ----------
    scenario : Scenario
        With the masses of ``[robot.body]``.
    trajectory : JointTrajectory
    timestep : float
        s.
    bandwidth_hz : float
        Of the PD (0: open loop).
    contacts : bool
        Collisions between the links' capsules.

    Returns
    -------
    Simulation
    """
    import mujoco

    masses = scenario_masses(scenario)
    check_number(timestep, "timestep", positive=True)
    check_number(bandwidth_hz, "bandwidth_hz", nonneg=True)
    robot, e0 = scenario.robot, scenario.initial_pose
    xml = to_mjcf(robot, masses, scenario.body, working_mode=scenario.working_mode,
                  reference_pose=e0, start_joints=scenario.start, start_pose=e0,
                  timestep=timestep, joint_range=None)
    m = mujoco.MjModel.from_xml_string(xml)
    if not contacts:
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    d = mujoco.MjData(m)
    n = int(np.ceil(trajectory.duration / timestep))
    t = trajectory.t0 + np.arange(n + 1) * timestep
    q, qd = trajectory.derivatives(t, 1)
    poses = robot.fk_path(q, e0)
    mid = t[:-1] + timestep / 2
    qm, qdm, qddm = trajectory.derivatives(mid, 2)
    tau = robot.inverse_dynamics(qm, qdm, qddm, masses, poses=robot.fk_path(qm, e0))
    kp, kd = _pd_gains(robot, masses, q[0], poses[0], bandwidth_hz)
    d.qpos[:] = configuration(robot, q[0], poses[0], e0, scenario.working_mode)
    d.qvel[:] = joint_velocities(robot, q[0], qd[0], poses[0])
    act = np.array([m.joint(f"theta{i}").qposadr[0] for i in (1, 2, 3)])
    sim = np.empty_like(q)
    sim[0] = d.qpos[act]
    fb = np.empty_like(tau)
    gap = loop = 0.0
    touching = 0
    every = max(1, round(0.01 / timestep))
    previous = mujoco.get_mju_user_warning()
    unstable: list[str] = []
    # MuJoCo's warnings (an unstable step) become one error here, not a log file
    mujoco.set_mju_user_warning(lambda text: unstable.append(str(text)))
    try:
        for k in range(n):
            fb[k] = kp * (q[k] - d.qpos[act]) + kd * (qd[k] - d.qvel[act])
            d.ctrl[:] = tau[k] + fb[k]
            mujoco.mj_step(m, d)
            if unstable or not np.all(np.abs(d.qpos) < 1e5):  # NaN or runaway
                raise SimulationError(
                    f"the simulation became unstable at t = {t[k + 1]:.4g} s (time step "
                    f"{timestep:g} s, PD bandwidth {bandwidth_hz:g} Hz): use a smaller time "
                    "step")
            sim[k + 1] = d.qpos[act]
            touching += int(d.ncon > 0)
            if d.ne:
                loop = max(loop, float(np.abs(d.efc_pos[:d.ne]).max()))
            if k % every == 0 or k == n - 1:
                gap = max(gap, _platform_gap(robot, m, d, sim[k + 1], poses[k + 1]))
    finally:
        mujoco.set_mju_user_warning(previous)
    return Simulation(t, q, sim, tau, fb, gap, loop, touching,
                      {"kp": kp.tolist(), "kd": kd.tolist(), "bandwidth_hz": bandwidth_hz,
                       "timestep_s": timestep})
