"""Any 3-RRR spherical parallel manipulator with concurrent axes, given leg by leg.

A real build is never the symmetric drawing: every leg has its own axes, arcs
and encoder zero.  :class:`AxesSPM` describes each leg i by

* its base joint axis ``u_i`` (unit, base frame);
* its platform joint axis ``v_i0`` (unit, platform frame; ``v_i = R v_i0``);
* its link arcs ``alpha1_i`` (``u_i`` to ``w_i``) and ``alpha2_i`` (``w_i`` to
  ``v_i``), each in (0, pi);
* the zero direction ``a_i`` (unit, normal to ``u_i``) from which its geometric
  joint angle turns (right-handed about ``u_i``): ``w_i = cos(alpha1_i) u_i +
  sin(alpha1_i) (cos(t_i) a_i + sin(t_i) u_i x a_i)``; by default the
  direction normal to ``u_i`` nearest the base z axis (the x axis where ``u_i``
  is along z);
* its encoder: the reading ``q_i`` (what the motor reports, the joint value of
  every spmkit API) gives ``t_i = d_i q_i + o_i`` with direction ``d_i`` (+1 or
  -1) and offset ``o_i``.

Inverse kinematics, per leg: ``A cos(t) + B sin(t) = C`` with two solutions
``atan2(B, A) +- arccos(C / hypot(A, B))`` or none (unreachable); working-mode
bit ``i`` set selects the ``-`` branch of leg ``i+1``.  Forward kinematics: all
real assembly modes (up to 8) by :mod:`spmkit.robots.closure` (an exact
elimination to one trigonometric equation of degree 4, every real root
bracketed and certified).

The symmetric SPM (:class:`~spmkit.SphericalParallelManipulator`) is the
instance whose legs are the same leg turned by 120 degrees.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import (
    OnInvalid,
    as_vectors,
    as_working_mode,
    check_on_invalid,
    fail_or_nan,
    mode_bits,
)
from .._version import __version__
from ..errors import InvalidInputError, SingularPoseError, UnreachablePoseError
from ..rotations import euler_to_matrix, matrix_geodesic_distance, matrix_to_euler, wrap_angle
from .base import SphericalManipulator
from .closure import CHUNK, ClosureSolver

__all__ = ["AxesSPM", "default_zero_directions"]

Array = NDArray[np.float64]

_MAX_MODES = 8  # real assembly modes of a 3-RRR SPM


def default_zero_directions(base_axes: ArrayLike) -> Array:
    """The default zero directions (3, 3): per leg the unit vector normal to ``u_i``
    nearest the base z axis, or, where ``u_i`` is (anti)parallel to z, to the x axis."""
    u = np.asarray(base_axes, dtype=np.float64)
    out = np.empty((3, 3))
    for i in range(3):
        for ref in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])):
            a = ref - (ref @ u[i]) * u[i]
            if np.linalg.norm(a) > 1e-6:
                out[i] = a / np.linalg.norm(a)
                break
    return out


def _unit_rows(x: ArrayLike, name: str) -> Array:
    """Rows (3, 3) of ``x`` as unit vectors (each finite and non-zero)."""
    arr = as_vectors(x, name, angle=False)
    if arr.shape != (3, 3):
        raise InvalidInputError(f"{name} must have shape (3, 3) (one unit vector per leg), "
                                f"got {arr.shape}")
    norm = np.linalg.norm(arr, axis=1)
    if not (norm > 1e-9).all():
        raise InvalidInputError(f"{name}: the axis of leg {int(np.argmin(norm)) + 1} is zero")
    return arr / norm[:, None]


def _per_leg(x: ArrayLike, name: str, degrees: bool) -> Array:
    """A number or one per leg, as a finite (3,) array (rad)."""
    if isinstance(x, bool | np.bool_) or np.asarray(x).dtype == bool:
        raise InvalidInputError(f"{name} must be a number or one per leg, got {x!r}")
    if np.ndim(x) == 0:
        x = [x, x, x]
    arr = as_vectors(x, name, degrees=degrees)
    if arr.shape != (3,):
        raise InvalidInputError(f"{name} must be a number or 3 numbers (one per leg), got "
                                f"shape {arr.shape}")
    return np.array(arr, dtype=np.float64)


class AxesSPM(SphericalManipulator):
    """A 3-RRR SPM with concurrent axes, every leg given by its own axes, arcs and encoder.

    Parameters
    ----------
    base_axes : array_like, shape (3, 3)
        Row i: the base joint axis ``u_i`` of leg i+1 in the base frame (normalised).
    platform_axes : array_like, shape (3, 3)
        Row i: the platform joint axis ``v_i0`` in the platform frame (normalised); at
        least two legs' axes must differ.
    alpha1, alpha2 : float or array_like, shape (3,)
        The proximal and distal link arcs of each leg, in (0, pi).
    zero_directions : array_like, shape (3, 3), optional
        Row i: the direction ``a_i`` of ``w_i``'s swing at geometric angle 0; made
        normal to ``u_i``.  Default: :func:`default_zero_directions`.
    joint_offsets : float or array_like, shape (3,)
        Encoder offsets ``o_i``: geometric angle = ``d_i`` x reading + ``o_i``.
    joint_directions : int or array_like, shape (3,)
        Encoder directions ``d_i``, each +1 or -1.
    degrees : bool
        ``alpha1``, ``alpha2`` and ``joint_offsets`` in degrees.
    """

    name = "spm-axes"

    def __init__(self, base_axes: ArrayLike, platform_axes: ArrayLike, alpha1: ArrayLike,
                 alpha2: ArrayLike, *, zero_directions: ArrayLike | None = None,
                 joint_offsets: ArrayLike = 0.0, joint_directions: ArrayLike = 1,
                 degrees: bool = False) -> None:
        u = _unit_rows(base_axes, "base_axes")
        p = _unit_rows(platform_axes, "platform_axes")
        a1 = _per_leg(alpha1, "alpha1", degrees)
        a2 = _per_leg(alpha2, "alpha2", degrees)
        for name, arc in (("alpha1", a1), ("alpha2", a2)):
            bad = np.flatnonzero(~((arc > 0) & (arc < np.pi)))
            if len(bad):
                raise InvalidInputError(f"{name} of leg {bad[0] + 1} must lie in (0, pi), got "
                                        f"{arc[bad[0]]:.6g} rad")
        pairs = [np.linalg.norm(np.cross(p[i], p[j])) for i, j in ((0, 1), (0, 2), (1, 2))]
        if max(pairs) < 1e-9:
            raise InvalidInputError("platform_axes: all three legs' platform axes are parallel "
                                    "(the platform would turn freely about them)")
        a = default_zero_directions(u) if zero_directions is None else _unit_rows(
            zero_directions, "zero_directions")
        a = a - np.einsum("ij,ij->i", a, u)[:, None] * u
        norm = np.linalg.norm(a, axis=1)
        if not (norm > 1e-9).all():
            raise InvalidInputError(f"zero_directions: leg {int(np.argmin(norm)) + 1}'s is "
                                    "along its base axis (it must be normal to it)")
        a = a / norm[:, None]
        off = _per_leg(joint_offsets, "joint_offsets", degrees)
        try:
            d = np.broadcast_to(np.asarray(joint_directions), (3,))
        except (ValueError, TypeError):
            d = np.array([0])
        if d.dtype.kind not in "iuf" or not np.all(np.isin(d, (-1, 1))):
            raise InvalidInputError(f"joint_directions must be +1 or -1 per leg, got "
                                    f"{joint_directions!r}")
        self._init_geometry(u, p, a1, a2, a, off, np.broadcast_to(d, (3,)).astype(np.float64))

    def _init_geometry(self, u: Array, p: Array, a1: Array, a2: Array, a: Array, off: Array,
                       d: Array) -> None:
        """Set every derived quantity from the validated per-leg description."""
        for x in (u, p, a1, a2, a, off, d):
            x.setflags(write=False)
        self.base_axes, self.platform_axes = u, p
        self.alpha1_legs, self.alpha2_legs = a1, a2
        self.zero_directions = a
        self.joint_offsets, self._directions = off, d
        self._b = np.cross(u, a)
        self._b.setflags(write=False)
        self._closure = np.cos(a2)
        self._closure.setflags(write=False)
        self._solver = ClosureSolver(p, self._closure, u)

    # ------------------------------------------------------------------ description
    @property
    def closure_values(self) -> Array:
        """``cos(alpha2_i)`` (3,): the closure ``w_i . v_i = cos(alpha2_i)``."""
        return self._closure

    @property
    def joint_directions(self) -> Array:
        """Encoder directions ``d_i`` (3,), each +1 or -1."""
        return self._directions

    @property
    def arcs(self) -> Array:
        """``(alpha1_i, alpha2_i)`` per leg (3, 2), rad."""
        return np.stack([self.alpha1_legs, self.alpha2_legs], axis=1)

    @property
    def base_axes_array(self) -> Array:
        """Base joint axes u (3, 3), row i = leg i+1."""
        return self.base_axes

    @property
    def link_arcs(self) -> tuple[float, float]:
        """``(alpha1, alpha2)`` of leg 1 (rad); :attr:`arcs` gives every leg's."""
        return (float(self.alpha1_legs[0]), float(self.alpha2_legs[0]))

    def legs_description(self) -> list[dict[str, Any]]:
        """Per leg: axes, arcs (deg), zero direction, encoder offset (deg) and direction."""
        return [{"base_axis": self.base_axes[i].tolist(),
                 "platform_axis": self.platform_axes[i].tolist(),
                 "alpha1_deg": float(np.rad2deg(self.alpha1_legs[i])),
                 "alpha2_deg": float(np.rad2deg(self.alpha2_legs[i])),
                 "zero_direction": self.zero_directions[i].tolist(),
                 "joint_offset_deg": float(np.rad2deg(self.joint_offsets[i])),
                 "joint_direction": int(self.joint_directions[i])} for i in range(3)]

    def metadata(self) -> dict[str, Any]:
        """JSON-serialisable description of the robot (saved with every artifact)."""
        return {"model": self.name, "legs": self.legs_description(),
                "convention": "ZYX intrinsic Euler [phi, theta, psi], rad; joint values are "
                              "encoder readings (geometric angle = direction x reading + "
                              "offset)",
                "spmkit_version": __version__}

    def _parameters(self) -> Array:
        return np.concatenate([self.base_axes.ravel(), self.platform_axes.ravel(),
                               self.alpha1_legs, self.alpha2_legs,
                               self.zero_directions.ravel(), self.joint_offsets,
                               self.joint_directions])

    def __repr__(self) -> str:
        return (f"AxesSPM(base_axes={np.round(self.base_axes, 6).tolist()}, "
                f"platform_axes={np.round(self.platform_axes, 6).tolist()}, "
                f"alpha1={np.round(np.rad2deg(self.alpha1_legs), 6).tolist()}, "
                f"alpha2={np.round(np.rad2deg(self.alpha2_legs), 6).tolist()}, "
                f"joint_offsets={np.round(np.rad2deg(self.joint_offsets), 6).tolist()}, "
                f"joint_directions={self.joint_directions.astype(int).tolist()}, "
                "degrees=True)")

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, AxesSPM) and type(other).name == type(self).name
                and np.allclose(self._parameters(), other._parameters(), rtol=0, atol=1e-12))

    def __hash__(self) -> int:
        return hash((self.name, tuple(np.round(self._parameters(), 9))))

    # ------------------------------------------------------------------ encoders
    def _geometric(self, reading: Array) -> Array:
        """Geometric joint angles of encoder readings (..., 3)."""
        return self.joint_directions * reading + self.joint_offsets

    def _reading(self, geometric: Array) -> Array:
        """Encoder readings of geometric joint angles (..., 3), wrapped to (-pi, pi]."""
        return wrap_angle(self.joint_directions * (geometric - self.joint_offsets))

    # ------------------------------------------------------------------ IK
    def _ik_terms(self, euler: Array) -> tuple[Array, Array, Array, Array]:
        v = np.swapaxes(euler_to_matrix(euler) @ self.platform_axes.T, -1, -2)  # rows v_i
        s1 = np.sin(self.alpha1_legs)
        a = s1 * np.einsum("...ij,ij->...i", v, self.zero_directions)
        b = s1 * np.einsum("...ij,ij->...i", v, self._b)
        c = self._closure - np.cos(self.alpha1_legs) * np.einsum("...ij,ij->...i", v,
                                                                  self.base_axes)
        return a, b, c, v

    def _intermediate_axes(self, reading: Array) -> Array:
        t = self._geometric(np.asarray(reading, dtype=np.float64))
        c, s = np.cos(t)[..., None], np.sin(t)[..., None]
        ca, sa = np.cos(self.alpha1_legs)[:, None], np.sin(self.alpha1_legs)[:, None]
        return ca * self.base_axes + sa * (c * self.zero_directions + s * self._b)

    def _intermediate_from_theta(self, theta: Array) -> Array:
        return self._intermediate_axes(theta)

    def _platform_from_matrix(self, rot: Array) -> Array:
        return np.swapaxes(rot @ self.platform_axes.T, -1, -2)

    def _ik_raw(self, euler: Array, mode: NDArray[np.int64]) -> tuple[Array, Array, Array, Array]:
        a, b, c, v = self._ik_terms(euler)
        rho = np.hypot(a, b)
        ratio = c / np.where(rho > 0, rho, 1.0)
        sign = 1.0 - 2.0 * mode_bits(mode)
        geometric = np.arctan2(b, a) + sign * np.arccos(np.clip(ratio, -1.0, 1.0))
        unreachable = (np.abs(c) > rho + 1e-12).any(axis=-1)
        singular = (rho < 1e-12).any(axis=-1)
        return self._reading(geometric), v, unreachable, singular

    def ik(
        self,
        euler: ArrayLike,
        working_mode: ArrayLike = 0,
        *,
        degrees: bool = False,
        on_invalid: OnInvalid = "raise",
    ) -> Array:
        """Inverse kinematics (closed form per leg): encoder readings of poses.

        Parameters
        ----------
        euler : array_like, shape (..., 3)
            ZYX Euler poses ``[phi, theta, psi]``.
        working_mode : int or array_like of int, broadcastable to (...)
            0..7: bit i set puts leg i+1 on its second IK branch.
        degrees : bool
            Input and output in degrees.
        on_invalid : {"raise", "nan"}
            Unreachable poses raise :class:`~spmkit.errors.UnreachablePoseError`;
            poses where a joint angle is undetermined raise
            :class:`~spmkit.errors.SingularPoseError`; or NaN.

        Returns
        -------
        ndarray, shape (..., 3)
            Joint values (encoder readings), wrapped to (-pi, pi].
        """
        check_on_invalid(on_invalid)
        e = as_vectors(euler, "euler", degrees=degrees)
        mode = as_working_mode(working_mode, e.shape[:-1])
        theta, _, unreachable, singular = self._ik_raw(e, mode)
        theta = fail_or_nan(theta, unreachable, on_invalid, UnreachablePoseError,
                            "the pose is unreachable (a leg has no IK solution)")
        theta = fail_or_nan(theta, singular, on_invalid, SingularPoseError,
                            "a joint angle is undetermined (leg singular)")
        return np.rad2deg(theta) if degrees else theta

    def _legs(self, euler: Array, mode: NDArray[np.int64]) -> tuple[Array, Array, Array]:
        theta, v, unreachable, _ = self._ik_raw(euler, mode)
        w = self._intermediate_axes(theta)
        w = np.where(unreachable[..., None, None], np.nan, w)
        return np.broadcast_to(self.base_axes, v.shape), v, w

    # ------------------------------------------------------------------ FK
    def fk(
        self,
        theta: ArrayLike,
        near: ArrayLike | None = None,
        *,
        include_singular: bool = False,
        degrees: bool = False,
        on_invalid: OnInvalid = "raise",
        return_count: bool = False,
    ) -> Array | tuple[Array, NDArray[np.int64]]:
        """Forward kinematics: every real assembly mode (see :mod:`spmkit.robots.closure`).

        Parameters
        ----------
        theta : array_like, shape (..., 3)
            Joint values (encoder readings).
        near : array_like, shape (..., 3), optional
            Return only the assembly mode nearest (geodesic) to this pose.
        include_singular : bool
            Also return the solutions whose row-normalized ``|det J|`` or ``|det K|``
            is below ``SINGULAR_TOL`` = 1e-10 (:func:`spmkit.robots.closure.is_regular`):
            the singular ones (the Agile Eye geometry's folded lock-ups), and genuine
            solutions within 1e-10 of a singularity, which are dropped by default.
        degrees : bool
            Input and output in degrees.
        on_invalid : {"raise", "nan"}
            Joint values with a continuum of solutions (self-motion) or, with
            ``near``, no solution at all raise
            :class:`~spmkit.errors.SingularPoseError`; or NaN.
        return_count : bool
            Also return the number of solutions returned (...,).

        Returns
        -------
        ndarray, shape (..., 8, 3), or with ``near`` (..., 3)
            ZYX Euler angles sorted by increasing rotation angle from the home
            orientation (R = I; rotations whose traces agree to 1e-9, as the twin
            modes of symmetric geometries, in a fixed order of their entries),
            padded with NaN rows.
        """
        check_on_invalid(on_invalid)
        t = as_vectors(theta, "theta", degrees=degrees)
        batch = t.shape[:-1]
        flat = t.reshape(-1, 3)
        ref = None
        if near is not None:
            r0 = as_vectors(near, "near", degrees=degrees)
            try:
                ref = np.broadcast_to(r0, batch + (3,)).reshape(-1, 3)
            except ValueError:
                raise InvalidInputError(f"near {r0.shape} does not broadcast against theta "
                                        f"{t.shape}") from None
        euler, count, picked, degenerate = self._solve_all(flat, ref, include_singular)
        if ref is not None:
            bad = (count == 0) | degenerate
            out = fail_or_nan(picked.reshape(batch + (3,)), bad.reshape(batch), on_invalid,
                              SingularPoseError, "no assembly mode exists")
        else:  # a continuum of poses (self-motion): no isolated assembly mode
            euler[degenerate] = np.nan
            count[degenerate] = 0
            out = euler.reshape(batch + (_MAX_MODES, 3))
        if degrees:
            out = np.rad2deg(out)
        return (out, count.reshape(batch)) if return_count else out

    def _solve_all(self, flat: Array, ref: Array | None, include_singular: bool
                   ) -> tuple[Array, NDArray[np.int64], Array, NDArray[np.bool_]]:
        """The closure solver on joint values (n, 3), in blocks: the ZYX poses (n, 8, 3)
        kept (NaN padded), their count (n,), the one nearest ``ref`` (n, 3) (NaN without
        ``ref`` or any), and which joint values have a continuum of poses (n,)."""
        n = len(flat)
        euler = np.full((n, _MAX_MODES, 3), np.nan)
        count = np.zeros(n, dtype=np.int64)
        picked = np.full((n, 3), np.nan)
        degenerate = np.zeros(n, dtype=bool)
        blocks = [slice(lo, min(lo + CHUNK, n)) for lo in range(0, n, CHUNK)]
        # (the next block is solved in threads while this one is sorted and converted)
        solved = self._solver.solve_blocks(self._intermediate_axes(flat[b]) for b in blocks)
        for blk, sol in zip(blocks, solved, strict=True):
            lo = blk.start
            degenerate[blk] = sol.degenerate
            keep = np.arange(sol.rot.shape[1]) < sol.count[:, None]
            if not include_singular:
                keep &= sol.regular
            # the kept ones in order (by increasing angle from R = I), at most _MAX_MODES
            rank = np.cumsum(keep, axis=1) - 1
            keep &= rank < _MAX_MODES
            rot = sol.rot[keep]
            pose, slot = np.nonzero(keep)
            slot = rank[pose, slot]
            euler[lo + pose, slot] = matrix_to_euler(rot)
            count[blk] = keep.sum(axis=1)
            if ref is not None and len(rot):
                d = np.full((len(keep), _MAX_MODES), np.inf)
                d[pose, slot] = matrix_geodesic_distance(euler_to_matrix(ref[lo + pose]), rot)
                rows = np.flatnonzero(np.isfinite(d).any(axis=1))
                picked[lo + rows] = euler[lo + rows, np.argmin(d[rows], axis=1)]
        return euler, count, picked, degenerate
