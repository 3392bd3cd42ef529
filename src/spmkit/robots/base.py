"""Methods shared by every 3-RRR SPM model, built on its leg vectors."""

from __future__ import annotations

import copy
from abc import abstractmethod
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import (
    as_vectors,
    as_working_mode,
    check_choice,
    check_flag,
    check_number,
    check_on_invalid,
    fail_or_nan,
)
from ..errors import AssemblyModeJumpError, InvalidInputError, UnreachablePoseError
from ..rotations import (
    euler_to_matrix,
    euler_to_quaternion,
    matrix_geodesic_distance,
    matrix_to_euler,
    wrap_angle,
)
from ..singularities import (
    KCIMatrix,
    KCIMethod,
    KCINorm,
    jacobians_from_legs,
    kci_from_jacobians,
    kci_of_matrix,
    normalized_determinants,
    singularity_type_from_jacobians,
)
from .closure import newton_closure
from .legs import LegContract, LegGeometry, leg_geometry

__all__ = ["PATH_STRIDE", "LegGeometry", "SphericalManipulator"]

Array = NDArray[np.float64]
_REFINE_BLOCK = 4096
_MAX_STEP = 0.3  # rad, largest Newton step of refine_fk
PATH_STRIDE = 8  # fk_path's sequential continuation visits every 8th sample
# fk_path tracks at most FEW_PATHS paths of at least LONG_PATH samples through fk's every
# solution (its cost is mostly fixed); others by sequential Newton steps (measured: the
# better of the two on 1-16 paths of 80-2000 samples)
FEW_PATHS = 4
LONG_PATH = 256
#: rad: an Euler angle this large is a whole turn (only a coaxial robot's yaw may be)
WHOLE_TURN = 2.0 * np.pi - 1e-9


def _jumps(first: Array, rots: Array, max_step: float) -> NDArray[np.bool_]:
    """The samples (P, N) of rotation paths (P, N, 3, 3) more than ``max_step`` (rad)
    from their neighbours (the first from ``first`` (P, 3, 3)): both samples of a jump."""
    jump = np.zeros(rots.shape[:2], dtype=bool)
    jump[:, 0] = matrix_geodesic_distance(first, rots[:, 0]) > max_step
    if rots.shape[1] > 1:
        far = matrix_geodesic_distance(rots[:, :-1], rots[:, 1:]) > max_step
        jump[:, :-1] |= far
        jump[:, 1:] |= far
    return jump


class SphericalManipulator(LegContract):
    """Common interface of spmkit's SPM models.

    Subclasses provide :meth:`ik`, :meth:`fk` and :meth:`leg_vectors`; the
    Jacobians, KCI and singularity classification follow from the leg vectors.
    """

    #: Number of working modes (IK branches, 2 per leg).
    n_working_modes: int = 8
    # The machine around the kinematics, which a robot file's ``[robot]`` table describes
    # (spmkit.robots.load, a scenario's robot); None where not given (with_machine).
    _machine: tuple[Any, Any, Any] = (None, None, None)

    @property
    def body(self) -> Any:
        """The legs' link tubes and masses (:class:`~spmkit.robots.body.LegBody`), or
        None."""
        return self._machine[0]

    @property
    def joint_range(self) -> Any:
        """The joints' ranges (:class:`~spmkit.robots.joint_range.JointRange`), or None."""
        return self._machine[1]

    @property
    def separation(self) -> Any:
        """A coaxial robot's disk separation limits ``(min, max)`` (rad), or None."""
        return self._machine[2]

    @abstractmethod
    def ik(self, euler: ArrayLike, working_mode: ArrayLike = 0, **kwargs: Any) -> Array:
        """Joint angles (..., 3) of ZYX Euler poses (..., 3)."""

    @abstractmethod
    def fk(self, theta: ArrayLike, near: ArrayLike | None = None, **kwargs: Any) -> Array:
        """Assembly modes of joint angles."""

    @abstractmethod
    def _legs(self, euler: Array, mode: NDArray[np.int64]) -> tuple[Array, Array, Array]:
        """Leg vectors of validated inputs, never raising at singular poses."""

    @abstractmethod
    def _intermediate_from_theta(self, theta: Array) -> Array:
        """Intermediate axes w (..., 3, 3) of joint angles (..., 3)."""

    @abstractmethod
    def _platform_from_matrix(self, rot: Array) -> Array:
        """Platform axes v (..., 3, 3) of platform rotation matrices (..., 3, 3)."""

    @cached_property
    def legs(self) -> LegGeometry:
        """The leg contract (:class:`~spmkit.robots.legs.LegGeometry`): base axes, the
        intermediate axes' joint terms, platform axes, arcs; what every consumer of the
        mechanism reads."""
        return leg_geometry(self._intermediate_from_theta, self._platform_from_matrix,
                            self.base_axes_array, self.arcs)

    @property
    def symmetry_axis(self) -> Array:
        """The axis of symmetry ``s`` (3,), unit, base frame: the platform's axis ``R s``
        tilts away from it (:func:`spmkit.rotations.tilt_torsion`).  By default the mean
        direction of the platform axes at home (R = I): the base z axis for the
        symmetric SPM, (1, 1, 1)/sqrt(3) for the Agile Eye."""
        mean = self.legs.platform_axes.mean(axis=0)
        size = float(np.linalg.norm(mean))
        return mean / size if size > 1e-9 else np.array([0.0, 0.0, 1.0])

    @property
    def coaxial(self) -> bool:
        """The base joints share one axis (:attr:`LegGeometry.coaxial
        <spmkit.robots.legs.LegGeometry.coaxial>`): the platform turns about it without
        limit, poses beyond +-180 deg about it are that many turns."""
        return self.legs.coaxial

    def turn_split(self, euler: ArrayLike, field: str = "pose") -> tuple[Array, Array]:
        """Split ZYX poses (..., 3) into their principal form and the whole turns of the yaw
        beyond +-pi (..., rad, multiples of 2 pi), which a coaxial robot about the base z
        axis makes by turning its joints (:attr:`LegGeometry.yaw_turns
        <spmkit.robots.legs.LegGeometry.yaw_turns>`).

        Raises
        ------
        InvalidInputError
            An angle of a whole turn or more where the robot cannot turn whole turns (any
            angle of a robot that is not coaxial about z, the pitch and roll of one that
            is): it is refused, not wrapped (within a turn, any Euler form of a rotation is
            taken as that rotation).
        """
        e = as_vectors(euler, field)
        limit = np.array([np.inf if self.legs.yaw_turns is not None else WHOLE_TURN,
                          WHOLE_TURN, WHOLE_TURN])
        beyond = np.abs(e) >= limit
        if beyond.any():
            k = int(np.argmax(beyond.reshape(-1, 3).any(axis=0)))
            raise InvalidInputError(
                f"{field}: {('yaw', 'pitch', 'roll')[k]} of a whole turn or more (360 deg): "
                "whole turns exist only in the yaw of a robot coaxial about the base z axis")
        turns = e[..., 0] - wrap_angle(e[..., 0])
        return np.concatenate([wrap_angle(e[..., :1]), e[..., 1:]], axis=-1), turns

    @property
    def closure_values(self) -> Array:
        """``cos(alpha2_i)`` (3,): the closure ``w_i . v_i = cos(alpha2_i)`` (0 for the Agile
        Eye)."""
        return np.cos(self.arcs[:, 1])

    @property
    def arcs(self) -> Array:
        """``(alpha1_i, alpha2_i)`` of every leg (3, 2), rad."""
        return np.tile(np.asarray(self.link_arcs, dtype=np.float64), (3, 1))

    @property
    def joint_directions(self) -> Array:
        """Encoder directions (3,): +1 or -1 per joint (the joint value's sense about u_i)."""
        return np.ones(3)

    @property
    @abstractmethod
    def base_axes_array(self) -> Array:
        """Base joint axes u (3, 3), row i = leg i+1."""

    #: How :meth:`fk` orders the assembly modes (for reports).
    assembly_mode_order: str = "sorted by rotation angle from the home orientation"

    def assembly_mode_names(self, count: int) -> list[str]:
        """Labels of the ``count`` assembly modes :meth:`fk` returns, in its order."""
        return [f"mode {k}" for k in range(count)]

    @abstractmethod
    def metadata(self) -> dict[str, Any]:
        """JSON-serialisable description of the geometry (saved with artifacts)."""

    def leg_vectors(
        self, euler: ArrayLike, working_mode: ArrayLike = 0, *, degrees: bool = False,
        on_invalid: str = "raise",
    ) -> tuple[Array, Array, Array]:
        """Unit joint axes ``u, v, w`` in the base frame.

        At a singular pose where a joint angle is undetermined (a folded leg),
        the intermediate axis of that leg is the one of joint angle 0.

        Parameters
        ----------
        euler : array_like, shape (..., 3)
            ZYX Euler poses ``[phi, theta, psi]`` (rad, or deg with ``degrees``).
        working_mode : int or array_like of int, broadcastable to (...)
            The IK branch of every leg, 0..7.
        degrees : bool
            ``euler`` is in degrees.
        on_invalid : {"raise", "nan"}
            Where the pose is unreachable (no IK in the working mode): raise
            :class:`~spmkit.errors.UnreachablePoseError`, or give NaN ``w``.

        Returns
        -------
        u, v, w : ndarray, each shape (..., 3, 3)
            Base, platform and intermediate joint axes; row i is leg i+1.
        """
        check_on_invalid(on_invalid)
        e = as_vectors(euler, "euler", degrees=degrees)
        u, v, w = self._legs(e, as_working_mode(working_mode, e.shape[:-1]))
        bad = ~np.isfinite(w).all(axis=(-2, -1))
        w = fail_or_nan(w, bad, on_invalid, UnreachablePoseError,
                        "the pose is unreachable in this working mode (a leg has no IK "
                        "solution)")
        return u, v, w

    def jacobians(
        self, euler: ArrayLike, working_mode: ArrayLike = 0, *, degrees: bool = False,
        on_invalid: str = "raise",
    ) -> tuple[Array, Array]:
        """Jacobians J and K of Eq. (7).

        They satisfy ``J @ omega = K @ theta_dot`` with ``omega`` the platform
        angular velocity in the base frame (verified by finite differences in
        the test suite; the paper's Eq. (6) has the opposite sign).

        Parameters
        ----------
        euler, working_mode, degrees, on_invalid
            As in :meth:`leg_vectors` (NaN matrices with ``on_invalid="nan"``).

        Returns
        -------
        J, K : ndarray, each shape (..., 3, 3)
            Row i of J is ``(w_i x v_i)^T``; K is diagonal, ``K_ii = (u_i x w_i) . v_i``.
        """
        j, k = jacobians_from_legs(*self.leg_vectors(euler, working_mode, degrees=degrees,
                                                     on_invalid=on_invalid))
        d = self.joint_directions
        return j, (k if np.all(d == 1) else k * d)

    def kci(
        self,
        euler: ArrayLike,
        working_mode: ArrayLike = 0,
        *,
        matrix: KCIMatrix = "K^-1 J",
        norm: KCINorm = "2",
        degrees: bool = False,
        method: KCIMethod = "svd",
        on_invalid: str = "raise",
    ) -> Array:
        """Kinematic conditioning index: the inverse condition number, in [0, 1].

        Parameters
        ----------
        euler : array_like, shape (..., 3)
            ZYX Euler poses (rad, or deg with ``degrees``).
        working_mode : int or array_like of int, broadcastable to (...)
            The IK branch of every leg, 0..7.
        matrix : {"K^-1 J", "J"}
            The matrix whose conditioning is measured (default: the dimensionless
            input-output Jacobian).
        norm : {"2", "frobenius"}
            ``sigma_min / sigma_max``, or Gosselin and Angeles' weighted Frobenius
            form; see :func:`~spmkit.singularities.kci_from_jacobians`.
        degrees : bool
            ``euler`` is in degrees.
        method : {"svd", "closed-form"}
            Batched SVD (exact to rounding), or the closed-form Gram eigenvalues
            (2-norm only, absolute error below 1e-7).
        on_invalid : {"raise", "nan"}
            Unreachable poses: :class:`~spmkit.errors.UnreachablePoseError`, or NaN.

        Returns
        -------
        ndarray, shape (...)
            1 at isotropy, 0 at a singularity.
        """
        check_choice(matrix, "matrix", ("K^-1 J", "J"))
        check_choice(norm, "norm", ("2", "frobenius"))
        check_choice(method, "method", ("svd", "closed-form"))
        J, K = self.jacobians(euler, working_mode, degrees=degrees, on_invalid=on_invalid)
        return kci_from_jacobians(J, K, matrix=matrix, norm=norm, method=method)

    def kci_from_joints(self, theta: ArrayLike, euler: ArrayLike, *,
                        method: KCIMethod | str = "svd") -> Array:
        """KCI of configurations given by their joint angles and pose together.

        No inverse kinematics: the intermediate axes come from ``theta``, the
        platform axes from ``euler``, so the working mode is the one ``theta`` is
        in.  Where ``euler`` is the FK of ``theta`` this is :meth:`kci` of that
        pose and working mode (2-norm of ``K^-1 J``); the planner's screen uses it,
        as it has both.

        Parameters
        ----------
        theta : array_like, shape (..., 3)
            Joint angles (rad).
        euler : array_like, shape (..., 3)
            The ZYX Euler poses of those joint angles (rad).
        method : {"svd", "closed-form", "jacobi"}
            As in :meth:`kci`; ``"jacobi"``: compiled one-sided Jacobi rotations per
            configuration (:mod:`spmkit.robots.kci_kernels`, the tracker's kernel too;
            accurate to rounding, the fastest).

        Returns
        -------
        ndarray, shape (...)
            The KCI in [0, 1].
        """
        check_choice(method, "method", ("svd", "closed-form", "jacobi"))
        t, e = as_vectors(theta, "theta"), as_vectors(euler, "euler")
        try:
            t, e = np.broadcast_arrays(t, e)
        except ValueError:
            raise InvalidInputError(f"theta {t.shape} and euler {e.shape} do not "
                                    "broadcast") from None
        if method == "jacobi":
            from .kci_kernels import kci_rows

            legs = self.legs
            a, b, c = (np.ascontiguousarray(x) for x in legs.joint_terms)
            rows = kci_rows(np.ascontiguousarray(t.reshape(-1, 3)),
                            np.ascontiguousarray(e.reshape(-1, 3)), a, b, c,
                            np.ascontiguousarray(legs.platform_axes),
                            np.ascontiguousarray(legs.base_axes))
            return rows.reshape(t.shape[:-1])
        w = self._intermediate_from_theta(t)
        v = self._platform_from_matrix(euler_to_matrix(e))
        w0, w1, w2 = w[..., 0], w[..., 1], w[..., 2]
        v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
        j = np.stack([w1 * v2 - w2 * v1, w2 * v0 - w0 * v2, w0 * v1 - w1 * v0], axis=-1)
        k = np.einsum("...ij,ij->...i", j, self.base_axes_array)
        ok = (k != 0).all(axis=-1)
        a = j / np.where(k != 0, k, 1.0)[..., None]
        return np.where(ok, kci_of_matrix(a, "2", method), 0.0)

    @property
    @abstractmethod
    def link_arcs(self) -> tuple[float, float]:
        """``(alpha1, alpha2)``: arcs (rad) of the proximal and distal links."""

    def with_machine(self, *, body: Any = None, joint_range: Any = None,
                     separation: Any = None) -> SphericalManipulator:
        """A copy of the robot carrying the machine around its kinematics.

        Parameters
        ----------
        body : LegBody, optional
            The legs' link tubes and masses.
        joint_range : JointRange, optional
        separation : (float, float), optional
            A coaxial robot's disk separation limits (rad).

        Returns
        -------
        SphericalManipulator
            Equal to this one (the kinematics); its :attr:`body`, :attr:`joint_range` and
            :attr:`separation` are the ones given.
        """
        out = copy.copy(self)
        out._machine = (body, joint_range, separation)
        return out

    def masses(self) -> Any:
        """The :class:`~spmkit.robots.inertia.MassModel` of the robot's :attr:`body`, or an
        :class:`~spmkit.errors.InvalidInputError` saying what to give."""
        if self.body is None or not self.body.has_masses:
            raise InvalidInputError("the robot carries no masses: load it from a file whose "
                                    "[robot.body] has a density or the bodies' masses "
                                    "(spmkit.robots.load), or pass masses=")
        return self.body.mass_model_of(self)

    def inverse_dynamics(self, joints: ArrayLike, velocities: ArrayLike,
                         accelerations: ArrayLike, masses: Any = None, *,
                         poses: ArrayLike | None = None) -> Array:
        """Actuator torques (..., 3) (N m) of a joint motion; see
        :func:`spmkit.robots.dynamics.inverse_dynamics`.

        Parameters
        ----------
        joints, velocities, accelerations : array_like, shape (..., 3)
            Readings (rad), rad/s, rad/s^2.
        masses : MassModel, optional
            Default: the robot's own (:meth:`masses`, from the ``[robot.body]`` it was
            loaded with).
        poses : array_like, shape (..., 3), optional
            The platform's ZYX poses (the assembly mode); default Newton from home.

        Returns
        -------
        ndarray, shape (..., 3)
        """
        from .dynamics import inverse_dynamics

        return inverse_dynamics(self, self.masses() if masses is None else masses, joints,
                                velocities, accelerations, poses)

    def distance_to_singularity(self, euler: ArrayLike, *, degrees: bool = False) -> Array:
        """Angular distance from the pose to the legs' singular set.

        Leg i is singular (stretched or folded: ``u_i, w_i, v_i`` coplanar, its
        two IK branches merge) exactly when the angle between its base and
        platform axes, ``delta_i = angle(u_i, v_i)``, reaches ``|alpha1 -
        alpha2|`` (folded) or ``s = min(alpha1 + alpha2, 2 pi - alpha1 -
        alpha2)`` (stretched; an angle between axes is at most pi).  A
        platform rotation by an angle ``a`` moves ``v_i`` by at most ``a`` (and
        the rotation about ``u_i x v_i`` moves it by exactly ``a``), so the
        geodesic distance in SO(3) from the pose to that
        set is ``min_i min(delta_i - |alpha1 - alpha2|, s - delta_i)`` (with every
        leg's own arcs); it does not depend on the working mode.

        This is the boundary of every working mode's workspace.  The *parallel*
        (type II) singularities inside it, where ``det J = 0``, depend on the
        working mode: :meth:`kci` and :meth:`determinants` measure them.  For
        the Agile Eye (alpha1 = alpha2 = 90 deg) the formula reads ``min_i
        arccos|u_i . v_i|``.

        Parameters
        ----------
        euler : array_like, shape (..., 3)
            ZYX Euler poses (rad, or deg with ``degrees``).
        degrees : bool
            ``euler`` is in degrees (the distance is in radians either way).

        Returns
        -------
        ndarray, shape (...)
            Radians; negative outside the workspace (no IK), by that distance.
        """
        e = as_vectors(euler, "euler", degrees=degrees)
        v = self._platform_from_matrix(euler_to_matrix(e))
        u = self.base_axes_array
        cross = np.linalg.norm(np.cross(u, v), axis=-1)
        delta = np.arctan2(cross, np.einsum("...ij,ij->...i", v, u))
        a1, a2 = self.arcs[:, 0], self.arcs[:, 1]
        # the stretched leg: u_i and v_i at a1 + a2, or at 2 pi - a1 - a2 the other way round
        stretched = np.minimum(a1 + a2, 2.0 * np.pi - a1 - a2)
        return np.min(np.minimum(delta - np.abs(a1 - a2), stretched - delta), axis=-1)

    def determinants(
        self, euler: ArrayLike, working_mode: ArrayLike = 0, *, degrees: bool = False
    ) -> tuple[Array, Array]:
        """Row-normalized determinants of J and K.

        Parameters
        ----------
        euler, working_mode, degrees
            As in :meth:`kci`.

        Returns
        -------
        det_J, det_K : ndarray, each shape (...)
            In [-1, 1]; 0 at a parallel (J) or serial (K) singularity.
        """
        return normalized_determinants(*self.jacobians(euler, working_mode, degrees=degrees))

    def singularity_type(
        self,
        euler: ArrayLike,
        working_mode: ArrayLike = 0,
        *,
        tol: float = 1e-9,
        degrees: bool = False,
    ) -> NDArray[np.int64]:
        """Singularity classification of poses.

        Parameters
        ----------
        euler, working_mode, degrees
            As in :meth:`kci`.
        tol : float
            Bound on the row-normalized determinants of J and K below which the
            pose counts as singular.

        Returns
        -------
        ndarray of int, shape (...)
            :class:`~spmkit.singularities.SingularityType` values: 0 none, 1 type I
            (serial, det K = 0), 2 type II (parallel, det J = 0), 3 type III (both).
        """
        tol = check_number(tol, "tol", nonneg=True)
        J, K = self.jacobians(euler, working_mode, degrees=degrees)
        return singularity_type_from_jacobians(J, K, tol)

    def fk_path(
        self,
        theta_samples: ArrayLike,
        start_pose: ArrayLike,
        *,
        max_step: float = np.pi / 4,
        return_modes: bool = False,
        on_invalid: str = "raise",
    ) -> Array | tuple[Array, NDArray[np.int64]]:
        """Forward kinematics along sampled joint paths, tracking one assembly mode.

        Generic continuation: each sample's pose is the damped Newton solution of
        the closure equations (as :meth:`refine_fk`) started from the previous
        sample's pose, the first from ``start_pose``, so the assembly mode is the
        one continuous with the start.  Models with a closed form override it
        (:class:`~spmkit.AgileEye`).

        Parameters
        ----------
        theta_samples : array_like, shape (..., N, 3)
            Joint angles along each path, in order (leading dimensions: a batch).
        start_pose : array_like, shape (..., 3)
            Pose near the first sample of each path (broadcasts against the batch).
        max_step : float
            Largest platform rotation (rad) accepted between consecutive samples
            (and from ``start_pose`` to the first): more means the path is sampled
            too coarsely or crosses a singularity.
        return_modes : bool
            Also return, for every sample, the index (...,  N) of its pose among
            the sorted solutions of :meth:`fk` (-1 where it has none).
        on_invalid : {"raise", "nan"}
            A sample where Newton does not converge to a regular solution, or that
            jumps more than ``max_step``, raises
            :class:`~spmkit.errors.AssemblyModeJumpError`, or is NaN (the tracking
            goes on from the last valid pose).

        Returns
        -------
        ndarray, shape (..., N, 3)
            ZYX Euler angles of the continuous branch.
        """
        t, start = self._path_inputs(theta_samples, start_pose, on_invalid, max_step,
                                     return_modes)
        batch, n = t.shape[:-2], t.shape[-2]
        flat = t.reshape(-1, n, 3)
        w = self._intermediate_from_theta(flat)  # (P, N, 3, 3)
        ref0 = euler_to_matrix(start.reshape(-1, 3))  # (P, 3, 3)
        q = euler_to_quaternion(start.reshape(-1, 3))
        # 1. continuation, sequential, on every PATH_STRIDE-th sample (and the last); the
        # sign of det J is fixed along a path that crosses no parallel singularity, so a
        # sample whose sign differs from the first one's has switched to another branch
        coarse = np.unique(np.r_[np.arange(0, n, PATH_STRIDE), n - 1])
        if len(flat) <= FEW_PATHS and n >= LONG_PATH:
            c_quat, c_good, sign = self._track_solutions(flat[:, coarse], w[:, coarse], q,
                                                         max_step)
        else:
            c_quat, c_good, sign = self._track_newton(w[:, coarse], q, ref0, max_step)
        # 2. every sample at once, Newton from the tracked pose of the coarse sample
        # before it; then each must stay within max_step of its neighbours, on the branch
        # (the sign of det J) of the first sample
        left = np.searchsorted(coarse, np.arange(n), side="right") - 1
        guess = c_quat[:, left]
        sol = self._newton_closure(w, guess, 12, 1e-13)
        rots = sol["rot"]
        good = sol["ok"] & c_good[:, left] & (np.sign(sol["det_j"]) == sign[:, None])
        good &= ~_jumps(ref0, rots, max_step)
        poses = np.where(good[..., None], matrix_to_euler(rots), np.nan)
        poses = fail_or_nan(poses.reshape(batch + (n, 3)), ~good.reshape(batch + (n,)),
                            on_invalid, AssemblyModeJumpError,
                            "the path jumps or passes a degenerate forward kinematics "
                            "(sample finer or avoid the singularity)")
        if not return_modes:
            return poses
        return poses, self._mode_indices(t, poses, good.reshape(batch + (n,)))

    def _mode_indices(self, t: Array, poses: Array, good: NDArray[np.bool_]
                      ) -> NDArray[np.int64]:
        """The index (..., N) of each tracked pose among the sorted solutions of
        :meth:`fk` of its joints (-1 where none is within 1e-6 rad, or not ``good``)."""
        every = self.fk(t, on_invalid="nan")  # (..., N, 8, 3)
        d = matrix_geodesic_distance(euler_to_matrix(np.nan_to_num(poses))[..., None, :, :],
                                     euler_to_matrix(np.nan_to_num(every)))
        d = np.where(np.isfinite(every).all(-1), d, np.inf)
        return np.where(good & (d.min(-1) < 1e-6), d.argmin(-1), -1)

    def _track_newton(self, w: Array, q: Array, prev: Array, max_step: float
                      ) -> tuple[Array, NDArray[np.bool_], Array]:
        """Sequential continuation over samples (P, C, 3, 3) of the intermediate axes:
        Newton from the last tracked pose.  Returns the quaternions (P, C, 4), which
        samples were tracked (P, C) and the first sample's sign of det J (P,)."""
        c_quat = np.empty(w.shape[:2] + (4,))
        c_good = np.zeros(w.shape[:2], dtype=bool)
        sign = None
        for i in range(w.shape[1]):
            sol = self._newton_closure(w[:, i], q, 12, 1e-13)
            rot, qk = sol["rot"], sol["quat"]
            if sign is None:
                sign = np.sign(sol["det_j"])
            ok = (sol["ok"] & (np.sign(sol["det_j"]) == sign)
                  & (matrix_geodesic_distance(prev, rot) <= max_step))
            c_quat[:, i], c_good[:, i] = qk, ok
            prev = np.where(ok[:, None, None], rot, prev)
            q = np.where(ok[:, None], qk, q)
        assert sign is not None
        return c_quat, c_good, sign

    def _track_solutions(self, theta: Array, w: Array, q: Array, max_step: float
                         ) -> tuple[Array, NDArray[np.bool_], Array]:
        """As :meth:`_track_newton`, for few paths: every solution of every sample at once
        (:meth:`fk`, vectorised), then, sample after sample, the regular one of the first
        sample's det J sign nearest the last tracked pose (a cheap loop)."""
        p, c = theta.shape[:2]
        every = self.fk(theta, on_invalid="nan")  # (P, C, M, 3)
        m = every.shape[-2]
        found = np.isfinite(every).all(axis=-1)
        quat = euler_to_quaternion(np.where(found[..., None], every, 0.0))
        # regularity and det J of every solution (Newton's step 0: no move)
        sol = self._newton_closure(np.broadcast_to(w[:, :, None], (p, c, m, 3, 3)), quat, 0,
                                   0.0)
        regular, det = found & sol["ok"], sol["det_j"]
        c_quat = np.empty((p, c, 4))
        c_good = np.zeros((p, c), dtype=bool)
        rows = np.arange(p)
        last = q  # (P, 4), of the start pose
        sign = np.zeros(p)
        for i in range(c):
            gap = 2.0 * np.arccos(np.clip(np.abs(np.einsum("pmk,pk->pm", quat[:, i], last)),
                                          0.0, 1.0))
            allowed = regular[:, i] & ((np.sign(det[:, i]) == sign[:, None]) if i else True)
            gap = np.where(allowed, gap, np.inf)
            best = np.argmin(gap, axis=1)
            ok = gap[rows, best] <= max_step
            if i == 0:
                sign = np.where(ok, np.sign(det[rows, 0, best]), 0.0)
            c_quat[:, i] = np.where(ok[:, None], quat[rows, i, best], last)
            c_good[:, i] = ok
            last = np.where(ok[:, None], quat[rows, i, best], last)
        return c_quat, c_good, sign

    @staticmethod
    def _path_inputs(theta_samples: ArrayLike, start_pose: ArrayLike, on_invalid: str,
                     max_step: Any = np.pi / 4, return_modes: Any = False
                     ) -> tuple[Array, Array]:
        """:meth:`fk_path`'s validated inputs: paths (..., N, 3) and start poses (..., 3)."""
        check_on_invalid(on_invalid)
        check_number(max_step, "max_step", positive=True)
        check_flag(return_modes, "return_modes")
        t = as_vectors(theta_samples, "theta_samples")
        if t.ndim < 2 or t.shape[-2] < 1:
            raise InvalidInputError(f"theta_samples must have shape (..., N, 3), got {t.shape}")
        start = as_vectors(start_pose, "start_pose")
        try:
            start = np.broadcast_to(start, t.shape[:-2] + (3,))
        except ValueError:
            raise InvalidInputError(f"start_pose {start.shape} does not broadcast against the "
                                    f"paths {t.shape[:-2]}") from None
        return t, start

    def refine_fk(
        self,
        theta: ArrayLike,
        guess: ArrayLike,
        *,
        iterations: int = 12,
        tol: float = 1e-13,
        degrees: bool = False,
    ) -> tuple[Array, NDArray[np.bool_]]:
        """Newton iterations on the closure equations from approximate poses.

        Solves ``w_i(theta) . v_i(R) = cos(alpha2)`` for R, starting at
        ``guess``.  With ``R <- exp([delta]x) R`` the closure residual ``g``
        changes by ``-J delta`` (J of Eq. 7), so each step is ``delta = J^-1 g``
        (closed-form 3 x 3 solve), damped to at most 0.3 rad.  The iteration
        converges quadratically to the assembly mode whose basin holds the guess.

        Parameters
        ----------
        theta : array_like, shape (..., 3)
            Joint angles.
        guess : array_like, shape (..., 3)
            Initial ZYX Euler poses (e.g. a neural network's answer).
        iterations : int
            Maximum Newton steps (all batch elements stop once every residual <= tol).
        tol : float
            Closure residual (max over legs) counted as converged.
        degrees : bool
            ``theta``, ``guess`` and the result in degrees.

        Returns
        -------
        euler : ndarray, shape (..., 3)
        converged : ndarray of bool, shape (...)
            Residual <= ``max(tol, 1e-12)``, and the solution regular (J invertible,
            no leg folded): a guess far off may fall into a folded lock-up instead.
        """
        iterations = int(check_number(iterations, "iterations", integer=True, low=1,
                                      high=10_000))
        tol = check_number(tol, "tol", nonneg=True)
        t = as_vectors(theta, "theta", degrees=degrees)
        g0 = as_vectors(guess, "guess", degrees=degrees)
        try:
            t, g0 = np.broadcast_arrays(t, g0)
        except ValueError:
            raise InvalidInputError(f"theta {t.shape} and guess {g0.shape} do not "
                                    "broadcast") from None
        batch = t.shape[:-1]
        t, g0 = t.reshape(-1, 3), g0.reshape(-1, 3)
        euler = np.empty_like(t)
        converged = np.empty(len(t), dtype=bool)
        for i in range(0, len(t), _REFINE_BLOCK):  # cache-sized blocks: 3-4x faster on 10^6
            blk = slice(i, i + _REFINE_BLOCK)
            euler[blk], converged[blk] = self._refine_block(t[blk], g0[blk], iterations, tol)
        euler, converged = euler.reshape(batch + (3,)), converged.reshape(batch)
        return (np.rad2deg(euler) if degrees else euler), converged

    def _refine_block(self, t: Array, g0: Array, iterations: int,
                      tol: float) -> tuple[Array, NDArray[np.bool_]]:
        sol = self._newton_closure(self._intermediate_from_theta(t), euler_to_quaternion(g0),
                                   iterations, tol)
        return matrix_to_euler(sol["rot"]), sol["ok"]

    def _newton_closure(self, w: Array, q: Array, iterations: int,
                        tol: float) -> dict[str, Array]:
        """Damped Newton steps on ``w_i . v_i(R) = cos(alpha2_i)`` from quaternions q (..., 4)
        (``w`` (..., 3, 3) the intermediate axes), and whether each result is a regular
        solution (residual <= ``max(tol, 1e-12)``); see
        :func:`spmkit.robots.closure.newton_closure`."""
        return newton_closure(w, q, self._platform_from_matrix(np.eye(3)), self.closure_values,
                              self.base_axes_array, iterations, tol)
