"""The Agile Eye: a 3-RRR spherical parallel manipulator with orthogonal joint axes.

Geometry and notation of Bonev, Chablat and Wenger ("Working and assembly modes
of the Agile Eye", ICRA 2006), which the paper adopts:

* base joint axes ``u1 = e1, u2 = e2, u3 = e3``;
* platform joint axes ``v1 = R e2, v2 = R e3, v3 = R e1`` (columns 2, 3, 1 of R);
* intermediate axes ``w1 = [0, -s1, c1], w2 = [c2, 0, -s2], w3 = [-s3, c3, 0]``
  (``w_i = Rot(u_i, theta_i) w_i0`` with ``w10 = e3, w20 = e1, w30 = e2``);
* closure ``w_i . v_i = 0``;
* ``R = Rz(phi) Ry(theta) Rx(psi)`` (ZYX intrinsic Euler angles).

Working modes
-------------
Each leg has two IK branches.  Working mode ``m`` in 0..7: bit ``i`` (value
``2**i``) set means leg ``i+1`` takes ``theta_i = atan2(...) + pi`` instead of
the principal ``atan2`` branch.  Mode 0 is ``theta1 = atan2(R32, R22),
theta2 = atan2(R13, R33), theta3 = atan2(R21, R11)``.  Joint angles are
wrapped to (-pi, pi].

Assembly modes
--------------
For regular joint angles the forward kinematics has exactly 4 solutions,
``{R, R Rx(pi), R Ry(pi), R Rz(pi)}``, the same for all working modes.  The
canonical order returned by :meth:`AgileEye.fk` is

0. the solution in the Euler box (-pi/2, pi/2]^3 (the "box" mode),
1. box @ Rx(pi) = ``(phi, theta, psi + pi)``,
2. box @ Ry(pi) = ``(phi + pi, -theta, pi - psi)``,
3. box @ Rz(pi) = ``(phi + pi, -theta, -psi)``

(angles wrapped to (-pi, pi]).  The 4 degenerate all-legs-folded "solutions"
(``v_i = +-u_i``), which satisfy closure for every input, are never returned.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import (
    MAX_ANGLE,
    OnInvalid,
    as_vectors,
    as_working_mode,
    check_on_invalid,
    fail_or_nan,
    mode_bits,
)
from .._version import __version__
from ..errors import AssemblyModeJumpError, InvalidInputError, SingularPoseError
from ..rotations import euler_to_matrix, matrix_geodesic_distance
from . import _agile_eye_core as core
from .base import SphericalManipulator

__all__ = ["KLEIN", "AgileEye"]

Array = NDArray[np.float64]

#: The Klein four-group {I, Rx(pi), Ry(pi), Rz(pi)} that relates the assembly modes.
KLEIN = np.array([np.diag([1.0, 1, 1]), np.diag([1.0, -1, -1]),
                  np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])])


_KLEIN_DIAG = np.diagonal(KLEIN, axis1=1, axis2=2)  # (4, 3)


def _nearest_klein(diag: Array) -> tuple[NDArray[np.int64], Array]:
    """For the diagonals (..., 3) of A^T B: the index of the Klein element K nearest to
    A^T B, and the rotation angle (rad) from A to B K (..., each)."""
    traces = diag @ _KLEIN_DIAG.T
    best = np.argmax(traces, axis=-1)
    trace = np.take_along_axis(traces, best[..., None], axis=-1)[..., 0]
    return best, np.arccos(np.clip(0.5 * (trace - 1.0), -1.0, 1.0))


def _mode_bits(mode: NDArray[np.int64]) -> tuple[Array, Array, Array]:
    bits = mode_bits(mode)
    return bits[..., 0], bits[..., 1], bits[..., 2]


def _single(x: Any, degrees: Any) -> tuple[float, float, float] | None:
    """The three floats of one finite 3-vector of angles, or None (then the batch path
    validates: and refuses what is not plainly one)."""
    if not isinstance(degrees, bool):
        return None
    if isinstance(x, np.ndarray):
        if x.shape != (3,):
            return None
        x = x.tolist()
    elif not isinstance(x, list | tuple) or len(x) != 3:
        return None
    if any(isinstance(v, complex | bool | np.bool_ | str | bytes) for v in x):
        return None  # np.complex128 too: the batch path refuses them
    try:
        a, b, c = (float(v) for v in x)
    except (TypeError, ValueError):
        return None
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)) or max(
            abs(a), abs(b), abs(c)) > MAX_ANGLE / (1.0 if not degrees else 180.0 / math.pi):
        return None
    if degrees:
        return math.radians(a), math.radians(b), math.radians(c)
    return a, b, c


def _filled(box: Array, bad: NDArray[np.bool_]) -> Array:
    """``box`` (..., N, 3) with each ``bad`` sample replaced by its nearest good one
    before it (the first good one after it at the start of a path)."""
    n = box.shape[-2]
    idx = np.where(bad, -1, np.arange(n))
    fwd = np.maximum.accumulate(idx, axis=-1)
    bwd = np.flip(np.minimum.accumulate(np.flip(np.where(bad, n, np.arange(n)), -1),
                                        axis=-1), -1)
    fill = np.where(fwd >= 0, fwd, np.minimum(bwd, n - 1))
    return np.take_along_axis(box, fill[..., None], axis=-2)


class AgileEye(SphericalManipulator):
    """The Agile Eye with closed-form inverse and forward kinematics.

    All methods accept leading batch dimensions: ``(..., 3)`` in, ``(..., 3)``
    (or ``(..., 4, 3)`` for all assembly modes) out, float64, radians unless
    ``degrees=True``.
    """

    name = "agile-eye"

    def metadata(self) -> dict[str, Any]:
        """JSON-serialisable description of the robot (saved with every artifact)."""
        return {
            "model": self.name,
            "alpha1_deg": 90.0,
            "alpha2_deg": 90.0,
            "convention": "ZYX intrinsic Euler [phi, theta, psi], rad; Bonev et al. 2006 frames",
            "spmkit_version": __version__,
        }

    assembly_mode_order = "box, box Rx(pi), box Ry(pi), box Rz(pi)"

    def assembly_mode_names(self, count: int = 4) -> list[str]:
        """The canonical order of :meth:`fk`: the Euler-box mode and its Klein twins."""
        return ["box", "box*Rx(pi)", "box*Ry(pi)", "box*Rz(pi)"][:count]

    def __repr__(self) -> str:
        return "AgileEye()"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, AgileEye)

    def __hash__(self) -> int:
        return hash(self.name)

    # ------------------------------------------------------------------ IK
    @staticmethod
    def _ik_terms(euler: Array) -> tuple[Array, ...]:
        c, sn = np.cos(euler), np.sin(euler)
        return core.ik_terms(core.NumpyOps, c[..., 0], sn[..., 0], c[..., 1], sn[..., 1],
                             c[..., 2], sn[..., 2])

    def ik(
        self,
        euler: ArrayLike,
        working_mode: ArrayLike = 0,
        *,
        degrees: bool = False,
        on_invalid: OnInvalid = "raise",
    ) -> Array:
        """Inverse kinematics: joint angles of platform orientations.

        Parameters
        ----------
        euler : array_like, shape (..., 3)
            ZYX Euler angles ``[phi, theta, psi]``.
        working_mode : int or array_like of int, broadcastable to (...)
            0..7, see the module docstring.
        degrees : bool
            Input and output in degrees.
        on_invalid : {"raise", "nan"}
            At a pose where a leg is folded (``v_i = +-u_i``) the joint angle is
            undetermined: raise :class:`~spmkit.errors.SingularPoseError`, or
            return NaN for that batch element.

        Returns
        -------
        ndarray, shape (..., 3)
            ``[theta1, theta2, theta3]`` wrapped to (-pi, pi].
        """
        check_on_invalid(on_invalid)
        one = _single(euler, degrees)
        if one is not None and type(working_mode) is int and 0 <= working_mode <= 7:
            m = working_mode
            f, t, p = one
            terms = core.ik_terms(core.MathOps, math.cos(f), math.sin(f), math.cos(t),
                                  math.sin(t), math.cos(p), math.sin(p))
            *th, bad = core.ik_core(core.MathOps, terms, (m & 1, (m >> 1) & 1, (m >> 2) & 1))
            if not bad:
                out = np.array(th)
                return np.rad2deg(out) if degrees else out
        e = as_vectors(euler, "euler", degrees=degrees)
        mode = as_working_mode(working_mode, e.shape[:-1])
        *th, bad = core.ik_core(core.NumpyOps, self._ik_terms(e), _mode_bits(mode))
        theta = np.stack(np.broadcast_arrays(*th), axis=-1)
        theta = fail_or_nan(theta, np.broadcast_to(bad, theta.shape[:-1]), on_invalid,
                            SingularPoseError,
                            "a leg is folded (v_i = +-u_i), the joint angle is undetermined")
        return np.rad2deg(theta) if degrees else theta

    # ------------------------------------------------------------------ FK
    @staticmethod
    def _fk_box(theta: Array) -> tuple[Array, NDArray[np.bool_]]:
        """The assembly mode inside the Euler box (..., 3), and a mask of degenerate inputs."""
        sn, c = np.sin(theta[..., :2]), np.cos(theta[..., :2])
        *box, bad = core.fk_box_core(core.NumpyOps, sn[..., 0], c[..., 0], sn[..., 1],
                                     c[..., 1], theta[..., 2])
        return np.stack(box, axis=-1), bad

    @staticmethod
    def _modes_from_box(box: Array) -> Array:
        """The 4 assembly modes (..., 4, 3) in canonical order from the box mode."""
        modes = core.modes_from_box(box[..., 0], box[..., 1], box[..., 2])
        out = np.empty(box.shape[:-1] + (4, 3))
        for k, mode in enumerate(modes):
            for j, value in enumerate(mode):
                out[..., k, j] = value
        return out

    def fk(
        self,
        theta: ArrayLike,
        near: ArrayLike | None = None,
        *,
        degrees: bool = False,
        on_invalid: OnInvalid = "raise",
    ) -> Array:
        """Exact forward kinematics (closed form).

        Parameters
        ----------
        theta : array_like, shape (..., 3)
            Joint angles.  The working mode need not be given: the 4 assembly
            modes are the same for all 8 working modes.
        near : array_like, shape (..., 3), optional
            If given, return only the assembly mode nearest (geodesic distance)
            to this reference pose; broadcasts against ``theta``.
        degrees : bool
            Input and output in degrees.
        on_invalid : {"raise", "nan"}
            Inputs where the elimination degenerates (the folded lock-ups,
            where the orientation is not determined) raise
            :class:`~spmkit.errors.SingularPoseError`, or give NaN.

        Returns
        -------
        ndarray, shape (..., 4, 3) or, with ``near``, (..., 3)
            ZYX Euler angles in the canonical order of the module docstring.
        """
        check_on_invalid(on_invalid)
        one = _single(theta, degrees) if near is None else None
        if one is not None:
            t1, t2, t3 = one
            *box1, bad1 = core.fk_box_core(core.MathOps, math.sin(t1), math.cos(t1),
                                           math.sin(t2), math.cos(t2), t3)
            if not bad1:
                out = np.array(core.modes_from_box(*box1))
                return np.rad2deg(out) if degrees else out
        t = as_vectors(theta, "theta", degrees=degrees)
        box, bad = self._fk_box(t)
        modes = fail_or_nan(self._modes_from_box(box), bad, on_invalid, SingularPoseError,
                            "the forward kinematics is degenerate (folded-leg lock-up)")
        if near is not None:
            ref = as_vectors(near, "near", degrees=degrees)
            try:
                ref = np.broadcast_to(ref, modes.shape[:-2] + (3,))
            except ValueError:
                raise InvalidInputError(f"near {ref.shape} does not broadcast against theta "
                                        f"{t.shape}") from None
            dist = matrix_geodesic_distance(euler_to_matrix(ref)[..., None, :, :],
                                            euler_to_matrix(modes))
            pick = np.argmin(dist, axis=-1)
            modes = np.take_along_axis(modes, pick[..., None, None], axis=-2)[..., 0, :]
        return np.rad2deg(modes) if degrees else modes

    def fk_path(
        self,
        theta_samples: ArrayLike,
        start_pose: ArrayLike,
        *,
        max_step: float = np.pi / 4,
        return_modes: bool = False,
        on_invalid: OnInvalid = "raise",
    ) -> Array | tuple[Array, NDArray[np.int64]]:
        """Forward kinematics along sampled joint paths, tracking one assembly mode.

        Parameters
        ----------
        theta_samples : array_like, shape (..., N, 3)
            Joint angles along each path, in order (leading dimensions: a batch
            of paths).
        start_pose : array_like, shape (..., 3)
            Pose at the first sample of each path (broadcasts against the
            batch); it selects the assembly mode (it must be within
            ``max_step`` of one of the solutions of the first sample).
        max_step : float
            Largest platform rotation (rad) accepted between consecutive
            samples.  The assembly modes are pi apart, so below pi/2 the
            continuation is unambiguous; a larger step means the path is
            sampled too coarsely or passes through a singularity, and raises
            :class:`~spmkit.errors.AssemblyModeJumpError`.
        return_modes : bool
            Also return the canonical mode index (..., N) of every sample.
        on_invalid : {"raise", "nan"}
            A path through a degenerate FK or with a jump raises
            (:class:`~spmkit.errors.SingularPoseError` /
            :class:`~spmkit.errors.AssemblyModeJumpError`), or gives NaN (mode
            index -1) at the degenerate samples and at both samples of every
            jump, the tracking going on from the nearest mode after them; a
            path whose first sample is farther than ``max_step`` from
            ``start_pose`` is all NaN.

        Returns
        -------
        ndarray, shape (..., N, 3)
            The continuous branch of each path, in ZYX Euler angles.
        """
        t, start = self._path_inputs(theta_samples, start_pose, on_invalid, max_step,
                                     return_modes)
        box, bad = self._fk_box(t)
        if bad.any() and on_invalid == "raise":
            fail_or_nan(box, bad, "raise", SingularPoseError,
                        "the path passes through a degenerate forward kinematics")
        if bad.any():  # track across degenerate samples with their nearest valid neighbour
            box = _filled(box, bad)
        mats = euler_to_matrix(box)
        # the rotation from A to B K (K in the Klein group, diagonal) has trace
        # sum_i (A^T B)_ii K_ii: the diagonal of A^T B picks the nearest K and its angle
        h0, ang0 = _nearest_klein(np.einsum("...ri,...ri->...i", euler_to_matrix(start),
                                            mats[..., 0, :, :]))
        far0 = ang0 > max_step
        if on_invalid == "raise" and far0.any():
            k = tuple(int(i) for i in np.argwhere(far0)[0])
            where = "theta_samples[0]" if not k else f"the first sample of path {k}"
            raise AssemblyModeJumpError(
                f"start_pose is {ang0[k]:.3g} rad from every assembly mode of {where}")
        # relative rotation of consecutive box modes, and the nearest Klein element
        step, ang = _nearest_klein(np.einsum("...ri,...ri->...i", mats[..., :-1, :, :],
                                             mats[..., 1:, :, :]))
        far = ang > max_step
        if on_invalid == "raise" and far.any():
            k = tuple(int(i) for i in np.argwhere(far)[0])
            at = f"samples {k[-1]} and {k[-1] + 1}" + (f" of path {k[:-1]}" if len(k) > 1 else "")
            raise AssemblyModeJumpError(
                f"platform rotates {ang[k]:.3g} rad between {at} "
                f"(more than max_step={max_step:.3g}): sample finer or avoid the singularity"
            )
        labels = np.bitwise_xor.accumulate(
            np.concatenate([h0[..., None], step], axis=-1).astype(np.int64), axis=-1)
        return self._tracked(box, labels, bad, far0, far, return_modes)

    def _tracked(self, box: Array, labels: NDArray[np.int64], bad: NDArray[np.bool_],
                 far0: NDArray[np.bool_], far: NDArray[np.bool_], return_modes: bool
                 ) -> Array | tuple[Array, NDArray[np.int64]]:
        """The poses (..., N, 3) of the mode labels (NaN, label -1, at the degenerate
        samples, after a far start and at both samples of every jump)."""
        poses = np.take_along_axis(self._modes_from_box(box), labels[..., None, None],
                                   axis=-2)[..., 0, :]
        invalid = bad | far0[..., None]
        invalid[..., :-1] |= far
        invalid[..., 1:] |= far
        if invalid.any():
            poses[invalid] = np.nan
            labels[invalid] = -1
        return (poses, labels) if return_modes else poses

    # ----------------------------------------------------------- leg vectors
    @property
    def link_arcs(self) -> tuple[float, float]:
        """``(alpha1, alpha2) = (pi/2, pi/2)``: the Agile Eye's orthogonal joint axes."""
        return (np.pi / 2, np.pi / 2)

    @property
    def base_axes_array(self) -> Array:
        """Base joint axes u (3, 3), row i = leg i+1: ``e1, e2, e3``."""
        return np.eye(3)

    def _intermediate_from_theta(self, theta: Array) -> Array:
        s, c = np.sin(theta), np.cos(theta)
        w = np.zeros(theta.shape + (3,))
        w[..., 0, 1], w[..., 0, 2] = -s[..., 0], c[..., 0]  # w1 = [0, -s1, c1]
        w[..., 1, 0], w[..., 1, 2] = c[..., 1], -s[..., 1]  # w2 = [c2, 0, -s2]
        w[..., 2, 0], w[..., 2, 1] = -s[..., 2], c[..., 2]  # w3 = [-s3, c3, 0]
        return w

    def _platform_from_matrix(self, rot: Array) -> Array:
        return np.swapaxes(rot[..., :, [1, 2, 0]], -1, -2)  # rows R e2, R e3, R e1

    def _legs(self, euler: Array, mode: NDArray[np.int64]) -> tuple[Array, Array, Array]:
        *th, _ = core.ik_core(core.NumpyOps, self._ik_terms(euler), _mode_bits(mode))
        theta = np.stack(np.broadcast_arrays(*th), axis=-1)
        w = self._intermediate_from_theta(theta)
        v = self._platform_from_matrix(euler_to_matrix(euler))
        u = np.broadcast_to(np.eye(3), v.shape)
        return u, v, w

    def distance_to_singularity(self, euler: ArrayLike, *, degrees: bool = False) -> Array:
        """Exact angular distance from the pose to the singular set.

        The singular set of the Agile Eye is the six curves ``v_i = +-u_i`` (leg
        i folded); the distance is ``min_i arccos|u_i . v_i|``, computed as
        ``atan2(|u_i x v_i|, |u_i . v_i|)`` for accuracy near 0 (the generic
        formula of :meth:`SphericalManipulator.distance_to_singularity`, in closed
        form).

        Parameters
        ----------
        euler : array_like, shape (..., 3)
            ZYX Euler poses (rad, or deg with ``degrees``).
        degrees : bool
            ``euler`` is in degrees (the distance is in radians either way).

        Returns
        -------
        ndarray, shape (...)
            Radians, in [0, pi/2].
        """
        e = as_vectors(euler, "euler", degrees=degrees)
        r = euler_to_matrix(e)
        dots = np.stack([r[..., 0, 1], r[..., 1, 2], r[..., 2, 0]], axis=-1)  # u_i . v_i
        # |u_i x v_i| from the two other components, accurate when |u_i . v_i| ~ 1
        cross = np.stack([np.hypot(r[..., 1, 1], r[..., 2, 1]),
                          np.hypot(r[..., 0, 2], r[..., 2, 2]),
                          np.hypot(r[..., 0, 0], r[..., 1, 0])], axis=-1)
        return np.min(np.arctan2(cross, np.abs(dots)), axis=-1)
