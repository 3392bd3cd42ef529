"""Kinematic calibration of a 3-RRR SPM from measured joint readings and orientations.

A built SPM is never its drawing: its axes, arcs and encoder zeros are off by
tenths of a degree to degrees.  :func:`calibrate` identifies them from N
measured pairs of joint readings ``q`` (N, 3) and platform orientations ``R``
(``scipy.spatial.transform.Rotation``, base frame; from motion capture, an IMU
or vision), starting from the nominal :class:`~spmkit.robots.axes.AxesSPM`.

The parameters (21): per leg, the base axis ``u_i`` and the platform axis
``v_i0`` (two angles each, in the plane normal to the nominal axis), the arcs
``alpha1_i`` and ``alpha2_i``, and the encoder offset ``o_i`` (the encoder
directions are known).  The zero directions follow the base axes (the nominal
ones made normal to the new ``u_i``): a turn of ``a_i`` about ``u_i`` is an
offset.

The residuals are the closure equations at the measurements, one per leg and
pose, ``g_i = w_i(q) . R v_i0 - cos(alpha2_i)`` (implicit calibration: no
forward kinematics inside the fit), each divided by its standard deviation
predicted from the stated noise, ``var g_i = sigma_q^2 ((u_i x w_i) . v_i)^2 +
sigma_R^2 |v_i x w_i|^2`` (joint noise ``sigma_q`` per reading, orientation
noise ``sigma_R`` per axis of the small rotation error), so the normalised
residuals have unit variance where the model and the noise are right.  A
robust loss (``soft_l1``) bounds the pull of gross errors; poses whose
normalised residual exceeds ``OUTLIER_SIGMA`` after the fit are flagged.

What the data can tell: the singular values of the identification Jacobian
(normalised residuals by parameters), the parameter combinations it cannot see
(right singular vectors below ``OBSERVABLE_RTOL`` of the largest, or whose
standard deviation, ``1 / singular value`` with the residuals normalised by the
stated noise, exceeds ``IDENTIFIED_STD``: noise on poses that cannot tell a
combination lifts its singular value off zero, never to a useful size; the
covariance leaves them out, the fit's values along them are arbitrary, and
:func:`calibrate` warns, :class:`~spmkit.errors.CalibrationWarning`), the parameters' standard
deviations (the covariance ``(J^T J)^+``) and their 99 % intervals, and the
orientation error of the calibrated robot's FK this uncertainty predicts over the
workspace (:meth:`CalibrationResult.predicted_error`).

Measurement frames (``frames=True``, a hand-eye calibration): the measured
orientation ``M = B R P`` holds two more unknown fixed rotations, ``B`` (the
measurement system's world frame <- the robot's base frame) and ``P`` (the
robot's platform frame <- the measured body's frame, a marker or an IMU).  A
rotation of the whole base (or platform) frame is then seen twice, in ``B``
(``P``) and in the axes: the gauge keeps the axis and offset deviations free
of any rigid rotation of the base (platform) to first order (orthogonal to
:func:`rigid_directions`), so the frames carry it and the calibrated robot
stays in its nominal frame.  The fit starts from the frames a Park-Martin
hand-eye estimate gives (the rotation between the axes of relative motions),
so they may be any rotations.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import null_space
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation
from scipy.stats import norm

from ._validation import check_number
from .errors import CalibrationWarning, InvalidInputError
from .robots.axes import AxesSPM
from .rotations import geodesic_distance, matrix_to_euler, wrap_angle

__all__ = ["FRAME_NAMES", "IDENTIFIED_STD", "JOINT_NOISE", "OBSERVABLE_RTOL",
           "ORIENTATION_NOISE", "OUTLIER_SIGMA", "PARAMETER_NAMES", "CalibrationResult",
           "as_axes", "calibrate", "orientation_errors", "rigid_directions",
           "robot_from_parameters", "suggest_poses", "unidentified_message"]

Array = NDArray[np.float64]

OUTLIER_SIGMA = 5.0  #: a pose whose largest normalised residual exceeds this is flagged
JOINT_NOISE = float(np.deg2rad(0.01))  #: rad: the default noise of a joint reading
ORIENTATION_NOISE = float(np.deg2rad(0.05))  #: rad: the default noise per orientation axis
OBSERVABLE_RTOL = 1e-6  #: singular values below this x the largest: not observable
#: rad: a parameter combination known no better than this (1 sigma) is not identified
IDENTIFIED_STD = float(np.deg2rad(5.0))
_KINDS = ("u_a", "u_b", "v_a", "v_b", "alpha1", "alpha2", "offset")
#: The 21 parameters, leg by leg: base axis and platform axis turns (rad, about the two
#: directions normal to the nominal axis), arcs (rad), encoder offset (rad).
PARAMETER_NAMES: tuple[str, ...] = tuple(f"leg{i + 1}.{k}" for i in range(3) for k in _KINDS)
#: The frame parameters of ``calibrate(..., frames=True)``: the rotation vectors of ``B``
#: (world <- base) and ``P`` (platform <- measured body), rad.
FRAME_NAMES: tuple[str, ...] = tuple(f"{f}.r{a}" for f in ("base", "platform") for a in "xyz")


def as_axes(robot: Any) -> AxesSPM:
    """The :class:`AxesSPM` with the same kinematics as ``robot`` (any spmkit robot).

    Its axes, arcs, zero directions and encoder directions are read off the robot's
    own leg vectors: ``u_i``, ``v_i0`` at the home orientation, ``w_i`` at zero
    readings (the zero direction) and a small reading (the direction).

    Parameters
    ----------
    robot : SphericalManipulator

    Returns
    -------
    AxesSPM
        Equal IK and FK (to rounding) for every working mode.
    """
    from .robots.base import SphericalManipulator

    if isinstance(robot, AxesSPM):
        return robot
    if not isinstance(robot, SphericalManipulator):
        raise InvalidInputError(f"robot must be a robot model, got {type(robot).__name__}")
    u = np.array(robot.base_axes_array, dtype=np.float64)
    v = np.array(robot.legs.platform_axes, dtype=np.float64)
    w0 = robot.legs.intermediate_axes(np.zeros(3))
    w1 = robot.legs.intermediate_axes(np.full(3, 1e-3))
    a1 = np.arccos(np.clip(np.einsum("ij,ij->i", u, w0), -1, 1))
    closure = np.asarray(robot.closure_values, dtype=np.float64)
    a2 = np.arccos(np.clip(closure, -1, 1))
    zero = w0 - np.einsum("ij,ij->i", w0, u)[:, None] * u
    turn = np.einsum("ij,ij->i", np.cross(w0, w1), u)
    return AxesSPM(u, v, a1, a2, zero_directions=zero,
                   joint_directions=np.where(turn > 0, 1, -1))


def suggest_poses(robot: AxesSPM, n: int, *, candidates: int = 4000, working_mode: int = 0,
                  min_kci: float = 0.1, seed: int = 0, span: float = 0.6) -> Array:
    """The ``n`` most informative poses for a calibration (greedy D-optimal design).

    From ``candidates`` seeded random poses within ``span`` rad of the home
    orientation on every ZYX axis, reachable in ``working_mode`` with ``KCI >=
    min_kci``, poses are added one at a time, each the one that most increases
    ``log det`` of the information matrix ``J^T J`` of the identification
    (normalised residuals of the default noise, :data:`JOINT_NOISE` and
    :data:`ORIENTATION_NOISE`).

    Parameters
    ----------
    robot : AxesSPM
        The nominal robot.
    n : int
        Poses wanted, 8 .. ``candidates``.
    candidates : int
        Random poses to choose from.
    working_mode : int
    min_kci : float
        Candidates nearer a singularity are left out.
    seed : int
    span : float
        Half-width (rad) of the box of Euler angles the candidates are drawn from.

    Returns
    -------
    ndarray, shape (n, 3)
        ZYX Euler poses (rad), in the order chosen.
    """
    robot = as_axes(robot)
    n = int(check_number(n, "n", integer=True, low=8))
    candidates = int(check_number(candidates, "candidates", integer=True, low=n))
    check_number(min_kci, "min_kci", nonneg=True)
    check_number(span, "span", positive=True)
    rng = np.random.default_rng(int(check_number(seed, "seed", integer=True, nonneg=True)))
    e = rng.uniform(-span, span, (candidates, 3))
    q = robot.ik(e, working_mode, on_invalid="nan")
    kci = np.nan_to_num(robot.kci(e, working_mode, on_invalid="nan"))
    ok = np.isfinite(q).all(axis=1) & (kci >= min_kci)
    if ok.sum() < n:
        raise InvalidInputError(f"only {int(ok.sum())} of {candidates} candidate poses are "
                                f"reachable with KCI >= {min_kci:g}; fewer than n = {n}")
    e, q = e[ok], q[ok]
    rot = Rotation.from_euler("ZYX", e).as_matrix()
    # per pose, the (3, 21) Jacobian of its normalised residuals, by central differences
    jac = _jacobian(lambda x: _normalised(robot_from_parameters(robot, x), q, rot,
                                          JOINT_NOISE, ORIENTATION_NOISE).ravel(),
                    np.zeros(len(PARAMETER_NAMES))).reshape(len(e), 3, -1)
    info = 1e-9 * np.eye(len(PARAMETER_NAMES))
    chosen: list[int] = []
    free = np.ones(len(e), dtype=bool)
    for _ in range(n):
        inv = np.linalg.inv(info)
        # log det(A + J^T J) - log det A = log det(I + J A^-1 J^T) (3 x 3 per pose)
        m = np.eye(3) + np.einsum("pik,kl,pjl->pij", jac, inv, jac)
        gain = np.where(free, np.linalg.slogdet(m)[1], -np.inf)
        best = int(np.argmax(gain))
        chosen.append(best)
        free[best] = False
        info = info + jac[best].T @ jac[best]
    return e[chosen]


def _tangent_basis(axes: Array) -> tuple[Array, Array]:
    """Two unit vectors (3, 3) each normal to every row of ``axes`` and to each other."""
    helper = np.where(np.abs(axes[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(axes, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(axes, e1)


def _turned(axes: Array, e1: Array, e2: Array, a: Array, b: Array) -> Array:
    """The unit axes turned by the small angles a, b (3,) about the tangent directions."""
    x = axes + a[:, None] * e1 + b[:, None] * e2
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def robot_from_parameters(nominal: AxesSPM, parameters: ArrayLike) -> AxesSPM:
    """The robot (a new :class:`AxesSPM`) of the parameter deviations (21,) from ``nominal``.

    Parameters
    ----------
    nominal : AxesSPM
    parameters : array_like, shape (21,)
        Deviations in the order of :data:`PARAMETER_NAMES` (rad); zeros give ``nominal``.

    Returns
    -------
    AxesSPM
    """
    p = np.asarray(parameters, dtype=np.float64).reshape(3, len(_KINDS))
    eu = _tangent_basis(nominal.base_axes)
    ev = _tangent_basis(nominal.platform_axes)
    return AxesSPM(_turned(nominal.base_axes, *eu, p[:, 0], p[:, 1]),
                   _turned(nominal.platform_axes, *ev, p[:, 2], p[:, 3]),
                   nominal.alpha1_legs + p[:, 4], nominal.alpha2_legs + p[:, 5],
                   zero_directions=nominal.zero_directions,
                   joint_offsets=nominal.joint_offsets + p[:, 6],
                   joint_directions=nominal.joint_directions.astype(int))


def rigid_directions(nominal: AxesSPM) -> Array:
    """The parameter directions (6, 21) of small rigid rotations of the whole robot.

    Row ``k < 3``: the deviations (per unit angle, to first order) that turn the base
    axes, their zero directions and so the whole base frame about the base frame's
    axis ``k`` (x, y, z)
    (the base-axis turns and the encoder offsets); row ``3 + k``: those that turn every
    platform axis about the platform frame's axis ``k``.  With ``frames=True`` the measurement
    frames carry these rotations: the fitted deviations are kept orthogonal to them.

    Parameters
    ----------
    nominal : AxesSPM

    Returns
    -------
    ndarray, shape (6, 21)
        In the order of :data:`PARAMETER_NAMES`.
    """
    g = np.zeros((6, 3, len(_KINDS)))
    u, v = nominal.base_axes, nominal.platform_axes
    # u + w x u = u + a e1 + b e2: a = w . (u x e1), b = w . (u x e2); the zero direction
    # turns by w . u about u, which is an encoder offset
    e1, e2 = _tangent_basis(u)
    g[:3, :, 0], g[:3, :, 1], g[:3, :, 6] = np.cross(u, e1).T, np.cross(u, e2).T, u.T
    e1, e2 = _tangent_basis(v)
    g[3:, :, 2], g[3:, :, 3] = np.cross(v, e1).T, np.cross(v, e2).T
    return g.reshape(6, -1)


def _initial_frames(robot: AxesSPM, joints: Array, measured: Rotation
                    ) -> tuple[Rotation, Rotation]:
    """Park-Martin estimate of ``B`` and ``P`` in ``M = B R P`` from the nominal FK.

    The relative motions ``M_j M_k^T = B (R_j R_k^T) B^T`` have rotation axes ``B``
    turns into each other; ``P`` is the mean of ``R^T B^T M``.
    """
    sols = robot.fk(joints)  # (N, K, 3), the mode nearest home first
    pose = sols[:, 0]
    ok = np.isfinite(pose).all(axis=1)
    if ok.sum() < 3:
        raise InvalidInputError("the nominal robot has no forward kinematics for the "
                                "readings: cannot estimate the measurement frames")
    r = Rotation.from_euler("ZYX", pose[ok])
    m = measured[np.flatnonzero(ok)]
    order = np.random.default_rng(0).permutation(len(r))
    rel_r = (r[order] * r.inv()).as_rotvec()
    rel_m = (m[order] * m.inv()).as_rotvec()
    sv = np.linalg.svd(rel_r, compute_uv=False)
    if len(sv) < 2 or not sv[1] > 1e-3 * sv[0]:
        raise InvalidInputError("the measured poses turn about one axis only: the measurement "
                                "frames cannot be identified (measure poses that turn about "
                                "different axes, spmkit.calibration.suggest_poses)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # checked above: at least two axes
        base, _ = Rotation.align_vectors(rel_m, rel_r)
    platform = (r.inv() * base.inv() * m).mean()
    return base, platform


def _closure_terms(robot: AxesSPM, joints: Array, rot: Array) -> tuple[Array, Array, Array]:
    """Closure residuals g (N, 3), dg/dq (N, 3) and |v_i x w_i| (N, 3)."""
    w = robot.legs.intermediate_axes(joints)  # (N, 3, 3)
    v = np.swapaxes(rot @ robot.platform_axes.T, -1, -2)  # (N, 3, 3), rows v_i
    g = np.einsum("nij,nij->ni", w, v) - robot.closure_values
    dq = np.einsum("nij,nij->ni", np.cross(robot.base_axes, w), v) * robot.joint_directions
    vw = np.linalg.norm(np.cross(v, w), axis=-1)
    return g, dq, vw


def _normalised(robot: AxesSPM, joints: Array, rot: Array, sigma_q: float,
                sigma_r: float) -> Array:
    g, dq, vw = _closure_terms(robot, joints, rot)
    return g / np.sqrt(sigma_q ** 2 * dq ** 2 + sigma_r ** 2 * vw ** 2)


@dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate` found, and what the data could tell.

    Attributes
    ----------
    robot : AxesSPM
        The calibrated robot.
    nominal : AxesSPM
        The robot the fit started from.
    parameters : ndarray, shape (21,)
        The deviations from ``nominal`` (:data:`PARAMETER_NAMES`, rad).
    std : ndarray, shape (21,)
        Their standard deviations (rad; inf for a parameter in an unobservable
        combination: the data cannot tell it, and its fitted value is arbitrary).
    singular_values : ndarray, shape (21,)
        Of the identification Jacobian (normalised residuals by parameters), descending.
    unobservable : ndarray, shape (K, 21)
        Unit parameter combinations the data cannot see (K may be 0).
    outliers : ndarray of bool, shape (N,)
        Poses whose largest normalised residual exceeds :data:`OUTLIER_SIGMA`.
    rms_before, rms_after : float
        RMS normalised residual of the nominal and of the calibrated robot over the
        poses that are not outliers (about 1 when the model and the stated noise fit).
    joint_noise, orientation_noise : float
        The stated noise (rad) the residuals were normalised by.
    residuals_nominal, residuals : ndarray, shape (N, 3)
        The normalised closure residuals (one per leg and pose) of the nominal and of the
        calibrated robot.
    covariance : ndarray, shape (P, P)
        Of the parameters (rad^2; the pseudo-inverse: unobservable combinations left out).
    names : tuple of str
        The parameters' names: :data:`PARAMETER_NAMES`, then :data:`FRAME_NAMES` with
        ``frames=True``.
    base_frame, platform_frame : scipy.spatial.transform.Rotation
        ``B`` (measurement world <- robot base) and ``P`` (robot platform <- measured
        body) of ``M = B R P``; identities unless ``frames=True``.  Their entries of
        :attr:`parameters` are their rotation vectors; their std, that of a small
        rotation about each axis.
    metadata : dict
        Poses, outliers, function evaluations and the robust loss used.
    """

    robot: AxesSPM
    nominal: AxesSPM
    parameters: Array
    std: Array
    singular_values: Array
    unobservable: Array
    outliers: NDArray[np.bool_]
    rms_before: float
    rms_after: float
    joint_noise: float
    orientation_noise: float
    residuals_nominal: Array
    residuals: Array
    covariance: Array
    names: tuple[str, ...] = PARAMETER_NAMES
    base_frame: Rotation = field(default_factory=Rotation.identity)
    platform_frame: Rotation = field(default_factory=Rotation.identity)
    metadata: dict[str, Any] = field(default_factory=dict)

    def to_robot_frame(self, orientations: Rotation) -> Rotation:
        """Measured orientations ``M`` as the robot's platform orientations ``B^T M P^T``.

        Parameters
        ----------
        orientations : scipy.spatial.transform.Rotation
            In the measurement system's frames.

        Returns
        -------
        scipy.spatial.transform.Rotation
            Platform frame in the robot's base frame.
        """
        if not isinstance(orientations, Rotation):
            raise InvalidInputError(f"orientations must be a scipy Rotation, got "
                                    f"{type(orientations).__name__}")
        return self.base_frame.inv() * orientations * self.platform_frame.inv()

    def predicted_error(self, poses: ArrayLike | None = None, *, working_mode: int = 0,
                        n: int = 500, span: float = 0.6, seed: int = 0) -> Array:
        """The calibrated robot's FK error (1 sigma) the parameter uncertainty predicts.

        At each pose, with the readings fixed, the closure ``g(R, p) = 0`` gives the
        orientation's change ``delta = -A^-1 (dg/dp) dp`` (rows of ``A``: ``v_i x w_i``),
        so its covariance is ``A^-1 G C G^T A^-T`` with ``C`` :attr:`covariance` of the
        robot's parameters; the error is the root of its trace (the RMS rotation angle
        of the FK error).  Where a combination the data cannot see moves the FK, the
        error is inf.  The frames' uncertainty is not part of it (the robot's own FK).

        Parameters
        ----------
        poses : array_like, shape (M, 3), optional
            ZYX Euler poses (rad); default ``n`` seeded random poses within ``span`` rad
            of home on every axis, reachable in ``working_mode`` (the workspace).
        working_mode : int
        n, span, seed
            The default poses.

        Returns
        -------
        ndarray, shape (M,)
            Predicted 1-sigma orientation error (rad), at most pi (a rotation error cannot
            exceed it); inf where an unidentified combination moves the FK; NaN at
            unreachable poses.
        """
        robot = self.robot
        if poses is None:
            check_number(span, "span", positive=True)
            rng = np.random.default_rng(int(check_number(seed, "seed", integer=True,
                                                         nonneg=True)))
            count = int(check_number(n, "n", integer=True, low=1))
            if count > 10 ** 6:
                raise InvalidInputError(f"n must be at most 10^6 (poses), got {count}")
            e = rng.uniform(-span, span, (count, 3))
        else:
            from ._validation import as_vectors

            try:
                e = as_vectors(poses, "poses")
            except InvalidInputError as exc:
                raise InvalidInputError(f"poses must be finite with shape (M, 3) ({exc})"
                                        ) from None
            if e.ndim != 2:
                raise InvalidInputError(f"poses must be finite with shape (M, 3), got "
                                        f"{e.shape}")
        q = robot.ik(e, working_mode, on_invalid="nan")
        out = np.full(len(e), np.nan)
        ok = np.isfinite(q).all(axis=1)
        if not ok.any():
            return out
        q, rot = q[ok], Rotation.from_euler("ZYX", e[ok]).as_matrix()
        x = self.parameters[:len(PARAMETER_NAMES)]
        grad = _jacobian(lambda y: _closure_terms(robot_from_parameters(self.nominal, y), q,
                                                  rot)[0].ravel(), x).reshape(len(q), 3, -1)
        w = robot.legs.intermediate_axes(q)
        v = np.swapaxes(rot @ robot.platform_axes.T, -1, -2)
        sens = -np.linalg.solve(np.cross(v, w), grad)  # (M, 3, 21): d delta / dp
        k = len(PARAMETER_NAMES)
        cov = np.einsum("mik,kl,mjl->mij", sens, self.covariance[:k, :k], sens)
        # (an RMS rotation angle: at most pi, where the linearisation has long failed)
        err = np.minimum(np.sqrt(np.clip(np.trace(cov, axis1=1, axis2=2), 0.0, None)), np.pi)
        if len(self.unobservable):
            blind = np.linalg.norm(np.einsum("mik,uk->mui", sens, self.unobservable[:, :k]),
                                   axis=-1).max(axis=1)
            err = np.where(blind > 1e-9 * max(1.0, float(np.abs(sens).max())), np.inf, err)
        out[ok] = err
        return out

    def intervals(self, level: float = 0.99) -> Array:
        """Symmetric confidence intervals of the parameter deviations.

        Parameters
        ----------
        level : float
            The confidence level, in (0, 1).

        Returns
        -------
        ndarray, shape (21, 2)
            Lower and upper bounds (rad), from the normal quantile and :attr:`std`.
        """
        check_number(level, "level")
        if not 0 < level < 1:
            raise InvalidInputError(f"level must lie in (0, 1), got {level!r}")
        z = float(norm.ppf(0.5 + level / 2))
        return np.stack([self.parameters - z * self.std, self.parameters + z * self.std],
                        axis=1)

    def table(self) -> list[dict[str, Any]]:
        """One row per parameter: name, deviation, standard deviation, 99 % interval (deg;
        None where the data cannot identify the parameter)."""
        ci = np.rad2deg(self.intervals(0.99))
        return [{"name": n, "deviation_deg": float(np.rad2deg(wrap_angle(p))),
                 "std_deg": float(np.rad2deg(s)) if np.isfinite(s) else None,
                 "ci99_deg": [float(a), float(b)] if np.isfinite(s) else None}
                for n, p, s, (a, b) in zip(self.names, self.parameters, self.std, ci,
                                           strict=True)]


def _inputs(robot: Any, joints: ArrayLike, orientations: Any, min_poses: int = 8
            ) -> tuple[Array, Array]:
    if not isinstance(robot, AxesSPM):
        raise InvalidInputError(f"robot must be an AxesSPM (the nominal build), got "
                                f"{type(robot).__name__}")
    q = np.asarray(joints, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 3:
        raise InvalidInputError(f"joints must have shape (N, 3), got {q.shape}")
    if not np.isfinite(q).all():
        raise InvalidInputError("joints must be finite")
    if not isinstance(orientations, Rotation):
        raise InvalidInputError(f"orientations must be a scipy Rotation, got "
                                f"{type(orientations).__name__}")
    rot = np.asarray(orientations.as_matrix()).reshape(-1, 3, 3)
    if len(rot) != len(q):
        raise InvalidInputError(f"{len(q)} joint readings but {len(rot)} orientations")
    if len(q) < min_poses:
        raise InvalidInputError(f"calibration needs at least {min_poses} poses (21 "
                                f"parameters, 3 equations a pose), got {len(q)}")
    return q, rot


def calibrate(robot: AxesSPM, joints: ArrayLike, orientations: Rotation, *,
              joint_noise: float = JOINT_NOISE,
              orientation_noise: float = ORIENTATION_NOISE,
              frames: bool = False) -> CalibrationResult:
    """Identify the geometry of a built SPM from measured joints and orientations.

    Parameters
    ----------
    robot : AxesSPM
        The nominal robot (its encoder directions are kept).
    joints : array_like, shape (N, 3)
        Encoder readings (rad), N >= 8.
    orientations : scipy.spatial.transform.Rotation, N rotations
        The measured platform orientations: in the base frame, or with ``frames=True``
        those of a body fixed to the platform in the measurement system's world frame.
    joint_noise : float
        Standard deviation of each reading (rad).
    orientation_noise : float
        Standard deviation of each axis of the small rotation error of a measured
        orientation (rad).
    frames : bool
        Also identify the fixed rotations ``B`` (world <- base) and ``P`` (platform <-
        measured body) of ``M = B R P`` (a hand-eye calibration; any rotations).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    InvalidInputError
        Bad input, or measurements that do not fit the robot (fewer than 8 poses
        within :data:`OUTLIER_SIGMA` after the fit).
    """
    q, meas = _inputs(robot, joints, orientations)
    sq = check_number(joint_noise, "joint_noise", positive=True)
    sr = check_number(orientation_noise, "orientation_noise", positive=True)
    if not isinstance(frames, bool | np.bool_):
        raise InvalidInputError(f"frames must be True or False, got {frames!r}")
    k = len(PARAMETER_NAMES)
    base0, plat0, basis = _coordinates(robot, q, meas, frames)
    residuals = _Residuals(robot, q, meas, sq, sr, frames, base0, plat0, basis)
    z0 = np.zeros(basis.shape[1])
    before = residuals(z0).reshape(-1, 3)
    fit = least_squares(residuals, z0, method="trf", loss="soft_l1", f_scale=3.0,
                        x_scale=np.full(len(z0), 1e-2), xtol=1e-12, ftol=1e-12,
                        gtol=1e-12, max_nfev=200)
    z = fit.x
    after = residuals(z).reshape(-1, 3)
    outliers = np.abs(after).max(axis=1) > OUTLIER_SIGMA
    # the statistics from the inliers' plain least-squares Jacobian at the optimum
    if np.count_nonzero(~outliers) < 8:
        raise InvalidInputError(
            f"the measurements do not fit the robot: {int(outliers.sum())} of {len(q)} poses "
            f"stay beyond {OUTLIER_SIGMA:g} standard deviations (another robot, frame, unit "
            "or quaternion order?)")
    jac = _jacobian(residuals, z)[np.repeat(~outliers, 3)]
    sv, cov, std, unseen = _statistics(jac, basis)
    x = basis @ z
    names = PARAMETER_NAMES
    base = plat = Rotation.identity()
    if frames:
        base = Rotation.from_rotvec(x[k:k + 3]) * base0
        plat = Rotation.from_rotvec(x[k + 3:]) * plat0
        x = np.concatenate([x[:k], base.as_rotvec(), plat.as_rotvec()])
        names = PARAMETER_NAMES + FRAME_NAMES
    if len(unseen):
        warnings.warn(CalibrationWarning(unidentified_message(len(unseen))), stacklevel=2)
    return CalibrationResult(
        robot_from_parameters(robot, x[:k]), robot, x, std, sv, unseen, outliers,
        _rms(before, outliers), _rms(after, outliers), sq, sr, before, after, cov, names,
        base, plat, {"poses": len(q), "outliers": int(outliers.sum()), "nfev": int(fit.nfev),
                     "loss": "soft_l1", "f_scale": 3.0, "frames": frames})


@dataclass(frozen=True)
class _Residuals:
    """The normalised residuals (3 N,) of the fit at its coordinates ``z`` (the robot's
    parameters, with ``frames`` the rotations of B and P from their initial values)."""

    robot: AxesSPM
    q: Array
    meas: Array
    sq: float
    sr: float
    frames: bool
    base0: Rotation
    plat0: Rotation
    basis: Array

    def __call__(self, z: Array) -> Array:
        x, k, rot = self.basis @ z, len(PARAMETER_NAMES), self.meas
        try:
            r = robot_from_parameters(self.robot, x[:k])
        except InvalidInputError:  # an arc left (0, pi): as far as it gets
            return np.full(3 * len(self.q), 1e6)
        if self.frames:
            b = (Rotation.from_rotvec(x[k:k + 3]) * self.base0).as_matrix()
            p = (Rotation.from_rotvec(x[k + 3:]) * self.plat0).as_matrix()
            rot = b.T @ self.meas @ p.T
        return _normalised(r, self.q, rot, self.sq, self.sr).ravel()


def _rms(r: Array, outliers: Array) -> float:
    """The RMS of the normalised residuals (N, 3) of the inliers."""
    return float(np.sqrt(np.mean(r[~outliers] ** 2)))


def _coordinates(robot: AxesSPM, q: Array, meas: Array, frames: bool
                 ) -> tuple[Rotation, Rotation, Array]:
    """The initial frames B and P, and the basis (k [+ 6], m) of the fit's coordinates:
    with ``frames`` the robot's deviations orthogonal to rigid rotations, and the frames'."""
    k = len(PARAMETER_NAMES)
    if not frames:
        return Rotation.identity(), Rotation.identity(), np.eye(k)
    base0, plat0 = _initial_frames(robot, q, Rotation.from_matrix(meas))
    basis = np.zeros((k + 6, k))
    basis[:k, :k - 6] = null_space(rigid_directions(robot))
    basis[k:, k - 6:] = np.eye(6)
    return base0, plat0, basis


def _statistics(jac: Array, basis: Array) -> tuple[Array, Array, Array, Array]:
    """From the inliers' Jacobian (in the fit's coordinates): its singular values, the
    parameters' covariance and standard deviations (inf where not identified) and the
    unit combinations of parameters the data cannot see."""
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    seen = ((sv > OBSERVABLE_RTOL * sv[0]) & (sv * IDENTIFIED_STD > 1.0) if sv[0] > 0
            else np.zeros(len(sv), dtype=bool))
    cov = basis @ ((vt[seen].T / sv[seen] ** 2) @ vt[seen]) @ basis.T
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    unseen = vt[~seen] @ basis.T  # unit combinations in the parameters (basis orthonormal)
    # a parameter in a combination the data cannot see is not identified: no finite std
    blind = (np.linalg.norm(unseen, axis=0) > 1e-6 if len(unseen)
             else np.zeros(len(std), dtype=bool))
    return sv, cov, np.where(blind, np.inf, std), unseen


def unidentified_message(count: int) -> str:
    """The warning of :func:`calibrate` for ``count`` unidentified combinations."""
    return (f"{count} parameter combination{'s' if count > 1 else ''} of the robot cannot be "
            f"identified from these poses (1-sigma above {np.rad2deg(IDENTIFIED_STD):g} deg "
            "at the stated noise): their values are arbitrary; measure poses that turn the "
            "platform about different axes (spmkit.calibration.suggest_poses)")


def _jacobian(fun: Any, x: Array, h: float = 1e-7) -> Array:
    """Central differences of ``fun`` at ``x`` (M, len(x))."""
    cols = []
    for k in range(len(x)):
        e = np.zeros_like(x)
        e[k] = h
        cols.append((fun(x + e) - fun(x - e)) / (2 * h))
    return np.stack(cols, axis=1)


def orientation_errors(robot: AxesSPM, joints: ArrayLike, orientations: Rotation) -> Array:
    """Geodesic errors between the robot's FK of ``joints`` and ``orientations``.

    The FK is the assembly mode nearest each orientation (Newton from it), so the error
    is the model's, not a choice of mode.

    Parameters
    ----------
    robot : AxesSPM
    joints : array_like, shape (N, 3)
        Encoder readings (rad).
    orientations : scipy.spatial.transform.Rotation, N rotations
        The platform orientations to compare with (base frame).

    Returns
    -------
    ndarray, shape (N,)
        Errors (rad); NaN where the FK does not converge.
    """
    q, rot = _inputs(robot, joints, orientations, min_poses=1)
    guess = matrix_to_euler(rot)
    pose, ok = robot.refine_fk(q, guess)
    err = geodesic_distance(pose, guess)
    return np.where(ok, err, np.nan)
