"""Inverse dynamics of the closed chain: actuator torques from the joint motion.

Every body of a 3-RRR SPM turns about the centre O, so each one's motion is a
rotation: its angular velocity and acceleration follow exactly from the
kinematics.  With ``u_i`` the base axes, ``w_i(q)`` the intermediate axes and
``v_i = R v_i0`` the platform axes (rows, base frame) and ``t_i`` the geometric
joint rates (encoder direction x reading rate):

* proximal link i: ``omega = t_i u_i``;
* platform: the derivative of the closure ``w_i . v_i = cos(alpha2_i)`` gives
  ``(w_i x v_i) . omega = t_i (u_i x w_i) . v_i`` (three equations), and its
  second derivative the angular acceleration;
* distal link i: ``omega = t_i u_i + b_i w_i``, the passive rate ``b_i`` from
  ``(omega_p - t_i u_i) x v_i = b_i (w_i x v_i)`` (v_i is fixed in the distal
  link and in the platform).

Each body's moment about O is ``M = I_O alpha + omega x I_O omega - (R c) x m g``
(Euler's equation about a fixed point; ``I_O`` its inertia about O in the base
frame, ``R c`` its centre of mass), and the actuator torques are the virtual
power of these moments, ``tau = sum_b J_b^T M_b`` with ``omega_b = J_b qdot``:
the constraint forces of the closed chain do no work.

Body frames (where a :class:`RigidBody`'s centre of mass and inertia are given;
origin O):

* a link (proximal ``u_i -> w_i``, distal ``w_i -> v_i``): x along the arc's
  first axis, y in the arc's plane toward its second axis, z = x x y;
* the platform and the payload: the platform frame (the FK's orientation R).

Units: SI (kg, m, kg m^2, m/s^2, N m); joint values in rad.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._numba import COMPILES
from .._validation import as_vectors
from ..errors import InvalidInputError
from . import _dynamics_kernels as _kernels
from .inertia import MassModel, RigidBody, arc_frame, arc_tube
from .legs import check_robot

# (the inertial model's classes, of spmkit.robots.inertia, are also importable from here)
__all__ = ["BodyMotion", "MassModel", "RigidBody", "arc_tube", "body_motion",
           "inverse_dynamics", "static_torques"]

Array = NDArray[np.float64]
CLOSURE_TOL = 1e-7  #: the closure residual of poses given to the dynamics, at most
SINGULAR_DET = 1e-12  #: |det| of the rows w_i x v_i below which a pose is singular
_NOT_CLOSED = ("the poses do not close the legs with these joints (closure residual {:.3g}): "
               "give the FK of the joints (fk_path)")
_SINGULAR = ("a pose is singular (det of the rows w_i x v_i is 0): the platform's motion is "
             "not determined by the joints")
_CHUNK = 2048  # samples at a time


@dataclass(frozen=True)
class BodyMotion:
    """Frames, angular velocities and accelerations of the 7 bodies (base frame).

    ``...`` is the batch shape; the axis after it in the leg arrays is the leg (1..3).

    Attributes
    ----------
    proximal_frames, distal_frames : ndarray, shape (..., 3, 3, 3)
        Rotation (columns x, y, z) of each link's frame.
    platform_frame : ndarray, shape (..., 3, 3)
    proximal_omega, distal_omega, proximal_alpha, distal_alpha : ndarray, shape (..., 3, 3)
    platform_omega, platform_alpha : ndarray, shape (..., 3)
    passive_rates : ndarray, shape (..., 3)
        ``b_i``: the distal link's rate about ``w_i`` relative to the proximal one.
    platform_jacobian : ndarray, shape (..., 3, 3)
        ``omega_p = J qdot`` (qdot: the encoder readings' rates).
    distal_jacobians : ndarray, shape (..., 3, 3, 3)
        ``omega_d_i = J_i qdot``.
    """

    proximal_frames: Array
    distal_frames: Array
    platform_frame: Array
    proximal_omega: Array
    distal_omega: Array
    platform_omega: Array
    proximal_alpha: Array
    distal_alpha: Array
    platform_alpha: Array
    passive_rates: Array
    platform_jacobian: Array
    distal_jacobians: Array


def _dot(a: Array, b: Array) -> Array:
    return np.sum(a * b, axis=-1)


def _inputs(robot: Any, joints: ArrayLike, velocities: ArrayLike, accelerations: ArrayLike,
            poses: ArrayLike | None, closure: bool = True
            ) -> tuple[Array, Array, Array, Array]:
    """Validated (broadcast) joints, rates, accelerations and poses; ``closure``: check
    that given poses close the legs (the compiled torques check it themselves)."""
    check_robot(robot)
    q = as_vectors(joints, "joints")
    qd = as_vectors(velocities, "velocities", angle=False)
    qdd = as_vectors(accelerations, "accelerations", angle=False)
    try:
        shape = np.broadcast_shapes(q.shape, qd.shape, qdd.shape)
    except ValueError:
        raise InvalidInputError(f"joints {q.shape}, velocities {qd.shape} and accelerations "
                                f"{qdd.shape} do not broadcast") from None
    q, qd, qdd = (np.broadcast_to(x, shape) for x in (q, qd, qdd))
    if poses is None:
        guess = np.zeros(shape)
        e, ok = robot.refine_fk(q, guess, iterations=40)
        if not np.all(ok):
            raise InvalidInputError("the FK from the home orientation does not converge for "
                                    "every joint sample: give poses (e.g. from fk_path)")
    else:
        e = as_vectors(poses, "poses")
        try:
            e = np.broadcast_to(e, shape)
        except ValueError:
            raise InvalidInputError(f"poses {e.shape} do not match the joints {shape}") from None
        if not closure:
            return q, qd, qdd, e
        # the poses must close the legs with these joints (an assembly mode of them)
        from ..rotations import euler_to_matrix

        w = robot._intermediate_from_theta(q)
        v = robot._platform_from_matrix(euler_to_matrix(e))
        gap = np.abs(np.sum(w * v, axis=-1) - robot.closure_values)
        if gap.size and not gap.max() <= CLOSURE_TOL:
            raise InvalidInputError(_NOT_CLOSED.format(float(gap.max())))
    return q, qd, qdd, e


def body_motion(robot: Any, joints: ArrayLike, velocities: ArrayLike,
                accelerations: ArrayLike, poses: ArrayLike | None = None) -> BodyMotion:
    """Every body's rotation, angular velocity and acceleration (see the module docstring).

    Parameters
    ----------
    robot : SphericalManipulator
    joints, velocities, accelerations : array_like, shape (..., 3)
        Encoder readings (rad) and their first and second time derivatives.
    poses : array_like, shape (..., 3), optional
        ZYX Euler poses of the platform (the assembly mode; e.g. from ``fk_path``).
        Default: the FK by Newton from the home orientation.

    Returns
    -------
    BodyMotion
    """
    return _body_motion(robot, *_inputs(robot, joints, velocities, accelerations, poses))


def _body_motion(robot: Any, q: Array, qd: Array, qdd: Array, e: Array) -> BodyMotion:
    """:func:`body_motion` of validated inputs (closing poses, broadcast shapes)."""
    from ..rotations import euler_to_matrix

    d = np.asarray(robot.joint_directions, dtype=np.float64)
    t1, t2 = d * qd, d * qdd  # geometric rates
    u = np.broadcast_to(np.asarray(robot.base_axes_array, dtype=np.float64), q.shape[:-1] + (3, 3))
    w = robot._intermediate_from_theta(q)
    rot = euler_to_matrix(e)
    v = robot._platform_from_matrix(rot)
    uw = np.cross(u, w)
    a_mat = np.cross(w, v)  # rows w_i x v_i
    k = _dot(uw, v)  # (u_i x w_i) . v_i
    if not np.all(np.abs(np.linalg.det(a_mat)) >= SINGULAR_DET):
        raise InvalidInputError(_SINGULAR)
    omega = np.linalg.solve(a_mat, (t1 * k)[..., None])[..., 0]
    wd = t1[..., None] * uw
    vd = np.cross(omega[..., None, :], v)
    rhs = (t2 * k + t1 * (_dot(np.cross(u, wd), v) + _dot(uw, vd))
           + _dot(omega[..., None, :], np.cross(vd, w) + np.cross(v, wd)))
    alpha = np.linalg.solve(a_mat, rhs[..., None])[..., 0]
    # the distal links
    n = np.cross(w, v)
    dd = _dot(n, n)  # sin^2 alpha2_i
    s = omega[..., None, :] - t1[..., None] * u
    b1 = _dot(np.cross(s, v), n) / dd
    sd = alpha[..., None, :] - t2[..., None] * u
    b2 = (_dot(np.cross(sd, v) + np.cross(s, vd), n)
          + _dot(np.cross(s, v), np.cross(wd, v) + np.cross(w, vd))) / dd
    omega_d = t1[..., None] * u + b1[..., None] * w
    alpha_d = t2[..., None] * u + b2[..., None] * w + b1[..., None] * wd
    # Jacobians in the readings' rates
    jp = np.linalg.solve(a_mat, k[..., :, None] * np.eye(3)) * d
    m = np.cross(v, n)  # (s x v) . n = s . (v x n)
    db = (np.einsum("...ij,...jk->...ik", m, jp)
          - (_dot(u, m)[..., :, None] * np.eye(3) * d)) / dd[..., None]  # (..., leg, joint)
    jd = (u[..., :, :, None] * (np.eye(3) * d)[:, None, :]
          + w[..., :, :, None] * db[..., :, None, :])  # (..., leg, 3, joint)
    return BodyMotion(arc_frame(u, w), arc_frame(w, v), rot, t1[..., None] * u, omega_d,
                      omega, t2[..., None] * u, alpha_d, alpha, b1, jp, jd)


def _moment(frame: Array, body: RigidBody, omega: Array, alpha: Array, g: Array) -> Array:
    """Moment (..., 3) about O a body needs: I_O alpha + omega x I_O omega - (R c) x m g,
    evaluated in the body's frame (``R^T omega``...) and turned back to the base frame."""
    io = body.inertia_about_origin
    w = np.einsum("...ji,...j->...i", frame, omega)  # R^T omega
    a = np.einsum("...ji,...j->...i", frame, alpha)
    gb = np.einsum("...ji,j->...i", frame, g)
    mb = a @ io.T + np.cross(w, w @ io.T) - body.mass * np.cross(body.com, gb)
    return np.einsum("...ij,...j->...i", frame, mb)


def inverse_dynamics(robot: Any, masses: MassModel, joints: ArrayLike, velocities: ArrayLike,
                     accelerations: ArrayLike, poses: ArrayLike | None = None) -> Array:
    """Actuator torques (..., 3) that make the joints follow the given motion.

    Parameters
    ----------
    robot : SphericalManipulator
    masses : MassModel
    joints, velocities, accelerations : array_like, shape (..., 3)
        Encoder readings (rad), rad/s, rad/s^2.
    poses : array_like, shape (..., 3), optional
        The platform's ZYX Euler poses (the assembly mode); default the FK by Newton
        from home.

    Returns
    -------
    ndarray, shape (..., 3)
        N m about each actuated joint, in the sense of its reading (its power is
        ``tau . qdot``).
    """
    if not isinstance(masses, MassModel):
        raise InvalidInputError(f"masses must be a MassModel, got {type(masses).__name__}")
    q, qd, qdd, e = _inputs(robot, joints, velocities, accelerations, poses,
                            closure=not COMPILES)
    shape = q.shape
    q, qd, qdd, e = (x.reshape(-1, 3) for x in (q, qd, qdd, e))
    if COMPILES:  # the same arithmetic, sample by sample (robots/_dynamics_kernels.py)
        return _compiled_torques(robot, masses, q, qd, qdd, e).reshape(shape)
    out = np.empty_like(q)
    for i in range(0, len(q), _CHUNK):  # blocks that stay in the cache
        sl = slice(i, i + _CHUNK)
        out[sl] = _torques(robot, masses, q[sl], qd[sl], qdd[sl], e[sl])
    return out.reshape(shape)


def _compiled_torques(robot: Any, masses: MassModel, q: Array, qd: Array, qdd: Array,
                      e: Array) -> Array:
    """:func:`_torques` by the compiled rows (samples (n, 3) each; the poses' closure and
    regularity checked there, with :func:`_inputs`' and the numpy path's refusals)."""
    a, b, c = (np.ascontiguousarray(x) for x in robot.legs.joint_terms)
    bodies = (*masses.proximal, *masses.distal, masses.carried)
    inertia = np.array([x.inertia_about_origin for x in bodies])
    mass = np.array([x.mass for x in bodies], dtype=np.float64)
    com = np.array([x.com for x in bodies], dtype=np.float64)
    f = np.ascontiguousarray
    tau, status, gaps = _kernels.torques(
        f(q), f(qd), f(qdd), f(e), f(np.asarray(robot.joint_directions, dtype=np.float64)),
        f(np.asarray(robot.base_axes_array, dtype=np.float64)), a, b, c,
        f(robot.legs.platform_axes), inertia, mass, com, f(masses.gravity),
        f(np.asarray(robot.closure_values, dtype=np.float64)), CLOSURE_TOL, SINGULAR_DET)
    if (status == 1).any():
        raise InvalidInputError(_NOT_CLOSED.format(float(gaps.max())))
    if (status == 2).any():
        raise InvalidInputError(_SINGULAR)
    return tau


def _torques(robot: Any, masses: MassModel, q: Array, qd: Array, qdd: Array,
             e: Array) -> Array:
    bm = _body_motion(robot, q, qd, qdd, e)
    g = masses.gravity
    tau = np.einsum("...ij,...i->...j", bm.platform_jacobian,
                    _moment(bm.platform_frame, masses.carried, bm.platform_omega,
                            bm.platform_alpha, g))
    d = np.asarray(robot.joint_directions, dtype=np.float64)
    for i in range(3):
        mp = _moment(bm.proximal_frames[..., i, :, :], masses.proximal[i],
                     bm.proximal_omega[..., i, :], bm.proximal_alpha[..., i, :], g)
        tau[..., i] += d[i] * _dot(np.asarray(robot.base_axes_array)[i], mp)
        md = _moment(bm.distal_frames[..., i, :, :], masses.distal[i],
                     bm.distal_omega[..., i, :], bm.distal_alpha[..., i, :], g)
        tau += np.einsum("...ij,...i->...j", bm.distal_jacobians[..., i, :, :], md)
    return tau


def static_torques(robot: Any, joints: ArrayLike, moment: ArrayLike,
                   poses: ArrayLike | None = None) -> Array:
    """Actuator torques (..., 3) that hold an external moment on the platform at rest.

    Parameters
    ----------
    robot : SphericalManipulator
    joints : array_like, shape (..., 3)
    moment : array_like, shape (..., 3)
        N m about O, base frame, applied to the platform (a payload's weight moment,
        a tool's reaction).
    poses : array_like, shape (..., 3), optional

    Returns
    -------
    ndarray, shape (..., 3)
        ``-J^T M`` (J: the platform Jacobian of the readings).
    """
    q = as_vectors(joints, "joints")
    mom = as_vectors(moment, "moment", angle=False)
    bm = body_motion(robot, q, np.zeros_like(q), np.zeros_like(q), poses)
    return -np.einsum("...ij,...i->...j", bm.platform_jacobian, mom)
