"""The general symmetric 3-RRR spherical parallel manipulator.

Geometry (all axes unit vectors through the common centre O, base frame):

* ``eta_i = 2 pi (i - 1) / 3``;
* base joint axes ``u_i = Rz(eta_i) [sin(gamma), 0, -cos(gamma)]`` (gamma: angle
  of the base axes from the downward symmetry axis);
* platform joint axes ``v_i = R v_i0``, ``v_i0 = Rz(eta_i) [sin(beta), 0, cos(beta)]``
  in the moving frame (beta: angle from the upward symmetry axis);
* intermediate axes ``w_i = cos(alpha1) u_i + sin(alpha1) (cos(theta_i) a_i +
  sin(theta_i) u_i x a_i)`` with ``a_i = Rz(eta_i) [cos(gamma), 0, sin(gamma)]``
  (the proximal link points "up" at ``theta_i = 0``);
* closure ``w_i . u_i = cos(alpha1)``, ``w_i . v_i = cos(alpha2)``.

Inverse kinematics, per leg: ``A cos(theta) + B sin(theta) = C`` with two
solutions ``atan2(B, A) +- arccos(C / hypot(A, B))`` or none (unreachable).
Working-mode bit ``i`` set selects the ``-`` branch of leg ``i+1``.

Forward kinematics (all real assembly modes, up to 8): the platform axis
``v_1`` runs on the circle of angle alpha2 about ``w_1`` (angle ``phi1``), the
platform then turns about ``v_1`` (angle ``chi``).  Legs 2 and 3 are linear in
``(cos chi, sin chi)``; eliminating chi leaves one equation ``F(phi1) = 0``
where F is a trigonometric polynomial of degree 4.  Its 9 Fourier
coefficients come exactly from 16 samples (FFT); its roots are the roots on the
unit circle of a degree-8 polynomial in ``z = exp(i phi1)``.  Every candidate
yields up to two platform turns chi (both solutions of leg 2 where legs 2 and
3 are dependent, as for the Agile Eye), is polished by Newton steps on the
closure equations and verified.  Singular solutions (det J = 0 or det K = 0,
e.g. the Agile Eye's all-legs-folded lock-ups) are dropped unless
``include_singular=True``.

With ``alpha1 = alpha2 = 90 deg`` and ``beta = gamma = arccos(1/sqrt(3))`` this
is the Agile Eye, up to fixed rotations of the base and platform frames (see
:meth:`SphericalParallelManipulator.agile_eye`).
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
from ..rotations import (
    euler_to_matrix,
    euler_to_quaternion,
    matrix_geodesic_distance,
    matrix_to_euler,
    wrap_angle,
)
from ..singularities import jacobians_from_legs, normalized_determinants
from .base import SphericalManipulator

__all__ = ["SphericalParallelManipulator"]

Array = NDArray[np.float64]

_N_SAMPLES = 16  # samples of F(phi1); F has trigonometric degree 4
_ROOT_TOL = 1e-5  # | |z| - 1 | accepted before polishing (double roots split ~ sqrt(eps))
_CLOSURE_TOL = 1e-10  # closure residual a verified solution must reach
_DEDUP_TOL = 1e-6  # rad: two candidates closer than this are the same assembly mode
_SINGULAR_TOL = 1e-10  # normalized |det J| or |det K| below this: a singular solution


def _rz(angle: float) -> Array:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class SphericalParallelManipulator(SphericalManipulator):
    """A symmetric 3-RRR SPM with link arcs alpha1, alpha2 and axis angles beta, gamma.

    Parameters
    ----------
    alpha1 : float
        Arc of the proximal links (angle between ``u_i`` and ``w_i``), in (0, pi).
    alpha2 : float
        Arc of the distal links (angle between ``w_i`` and ``v_i``), in (0, pi).
    beta : float
        Angle between the platform joint axes and the platform symmetry axis, in (0, pi).
    gamma : float
        Angle between the base joint axes and the (downward) base symmetry axis, in
        [0, pi).  ``gamma = 0`` is the *coaxial* SPM: the three base joints share one
        axis (camera gimbals, wrists, Orbita-like heads), and turning all three
        joints by the same angle turns the platform about it, without limit.
    degrees : bool
        The four angles are given in degrees.
    """

    name = "spm"

    def __init__(
        self, alpha1: float, alpha2: float, beta: float, gamma: float, *, degrees: bool = False
    ) -> None:
        vals = as_vectors([alpha1, alpha2, beta, gamma], "geometry", size=4, degrees=degrees)
        bad = (vals <= 0) | (vals >= np.pi)
        bad[3] = not 0 <= vals[3] < np.pi  # gamma = 0: coaxial base joints (a camera gimbal)
        if bad.any():
            names = np.array(["alpha1", "alpha2", "beta", "gamma"])[bad]
            raise InvalidInputError(
                f"geometry angles must lie in (0, pi) (gamma in [0, pi)): {', '.join(names)}"
                + (" (beta = 0: the platform joints would be coaxial and the platform turn "
                   "freely about them)" if vals[2] == 0 else ""))
        self.alpha1, self.alpha2, self.beta, self.gamma = (float(x) for x in vals)
        self.closure_value = float(np.cos(self.alpha2))
        eta = 2.0 * np.pi * np.arange(3) / 3.0
        rz = np.stack([_rz(a) for a in eta])
        sg, cg = np.sin(self.gamma), np.cos(self.gamma)
        sb, cb = np.sin(self.beta), np.cos(self.beta)
        self.base_axes = rz @ np.array([sg, 0.0, -cg])  # u_i, (3, 3)
        self._a = rz @ np.array([cg, 0.0, sg])  # theta_i = 0 direction
        self._b = np.cross(self.base_axes, self._a)
        self.platform_axes = rz @ np.array([sb, 0.0, cb])  # v_i0 in the moving frame, (3, 3)
        v10, v20 = self.platform_axes[0], self.platform_axes[1]
        n = np.cross(v10, v20)
        n /= np.linalg.norm(n)
        frame = np.stack([v10, n, np.cross(v10, n)])  # rows
        self._pqr = self.platform_axes[1:] @ frame.T  # (2, 3): p_i, q_i, r_i for legs 2, 3
        self._frame0 = frame.T  # columns = moving-frame triad

    @classmethod
    def agile_eye(cls) -> SphericalParallelManipulator:
        """The Agile Eye geometry: alpha1 = alpha2 = 90 deg, beta = gamma = arccos(1/sqrt(3)).

        Its frames relate to :class:`~spmkit.AgileEye`'s by fixed rotations: the
        base axes satisfy ``u_i = Q_b e_i`` and the platform axes
        ``(v_10, v_20, v_30) = Q_p (e2, e3, e1)``, so ``R_general = Q_b R_agile Q_p^T``.
        """
        g = float(np.arccos(1.0 / np.sqrt(3.0)))
        return cls(np.pi / 2, np.pi / 2, g, g)

    def metadata(self) -> dict[str, Any]:
        """JSON-serialisable description of the geometry (degrees; saved with artifacts)."""
        return {
            "model": self.name,
            "alpha1_deg": float(np.rad2deg(self.alpha1)),
            "alpha2_deg": float(np.rad2deg(self.alpha2)),
            "beta_deg": float(np.rad2deg(self.beta)),
            "gamma_deg": float(np.rad2deg(self.gamma)),
            "convention": "ZYX intrinsic Euler [phi, theta, psi], rad",
            "spmkit_version": __version__,
        }

    def __repr__(self) -> str:
        d = np.rad2deg([self.alpha1, self.alpha2, self.beta, self.gamma])
        return ("SphericalParallelManipulator(alpha1={:.6g}, alpha2={:.6g}, beta={:.6g}, "
                "gamma={:.6g}, degrees=True)").format(*d)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SphericalParallelManipulator) and np.allclose(
            [self.alpha1, self.alpha2, self.beta, self.gamma],
            [other.alpha1, other.alpha2, other.beta, other.gamma], rtol=0, atol=1e-12)

    def __hash__(self) -> int:
        return hash((self.name, round(self.alpha1, 10), round(self.alpha2, 10)))

    # ------------------------------------------------------------------ IK
    def _ik_terms(self, euler: Array) -> tuple[Array, Array, Array, Array]:
        v = euler_to_matrix(euler) @ self.platform_axes.T  # (..., 3, 3): column i = v_i
        v = np.swapaxes(v, -1, -2)
        s1 = np.sin(self.alpha1)
        a = s1 * np.einsum("...ij,ij->...i", v, self._a)
        b = s1 * np.einsum("...ij,ij->...i", v, self._b)
        c = np.cos(self.alpha2) - np.cos(self.alpha1) * np.einsum("...ij,ij->...i", v,
                                                                   self.base_axes)
        return a, b, c, v

    def _intermediate_axes(self, theta: Array) -> Array:
        c, s = np.cos(theta)[..., None], np.sin(theta)[..., None]
        return np.cos(self.alpha1) * self.base_axes + np.sin(self.alpha1) * (
            c * self._a + s * self._b)

    @property
    def base_axes_array(self) -> Array:
        """Base joint axes u (3, 3), row i = leg i+1."""
        return self.base_axes

    @property
    def link_arcs(self) -> tuple[float, float]:
        """``(alpha1, alpha2)``: arcs (rad) of the proximal and distal links."""
        return (self.alpha1, self.alpha2)

    def _intermediate_from_theta(self, theta: Array) -> Array:
        return self._intermediate_axes(theta)

    def _platform_from_matrix(self, rot: Array) -> Array:
        return np.swapaxes(rot @ self.platform_axes.T, -1, -2)

    def _ik_raw(self, euler: Array, mode: NDArray[np.int64]) -> tuple[Array, Array, Array, Array]:
        a, b, c, v = self._ik_terms(euler)
        rho = np.hypot(a, b)
        ratio = c / np.where(rho > 0, rho, 1.0)
        sign = 1.0 - 2.0 * mode_bits(mode)
        theta = wrap_angle(np.arctan2(b, a) + sign * np.arccos(np.clip(ratio, -1.0, 1.0)))
        unreachable = (np.abs(c) > rho + 1e-12).any(axis=-1)
        singular = (rho < 1e-12).any(axis=-1)
        return theta, v, unreachable, singular

    def ik(
        self,
        euler: ArrayLike,
        working_mode: ArrayLike = 0,
        *,
        degrees: bool = False,
        on_invalid: OnInvalid = "raise",
    ) -> Array:
        """Inverse kinematics (closed form per leg).

        Parameters
        ----------
        euler : array_like, shape (..., 3)
        working_mode : int or array_like of int, broadcastable to (...), 0..7
        degrees : bool
        on_invalid : {"raise", "nan"}
            Unreachable poses raise :class:`~spmkit.errors.UnreachablePoseError`;
            poses where a joint angle is undetermined raise
            :class:`~spmkit.errors.SingularPoseError`; or NaN.

        Returns
        -------
        ndarray, shape (..., 3), wrapped to (-pi, pi]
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
    def _fk_candidates(self, w: Array) -> tuple[Array, Array]:
        """Candidate rotation matrices (n, 24, 3, 3) and their validity (n, 24)."""
        n = w.shape[0]
        ca2, sa2 = np.cos(self.alpha2), np.sin(self.alpha2)
        w1 = w[:, 0]
        helper = np.eye(3)[np.argmin(np.abs(w1), axis=-1)]
        p = np.cross(w1, helper)
        p /= np.linalg.norm(p, axis=-1, keepdims=True)
        q = np.cross(w1, p)

        def coeffs(phi: Array) -> tuple[Array, ...]:
            cph, sph = np.cos(phi)[..., None], np.sin(phi)[..., None]
            pp, qq, ww1 = p[:, None], q[:, None], w1[:, None]
            v1 = ca2 * ww1 + sa2 * (cph * pp + sph * qq)
            m0 = cph * qq - sph * pp
            e = np.cross(v1, m0)
            wi = w[:, None, 1:]  # (n, 1, 2, 3)
            wm = np.einsum("nkij,nkj->nki", np.broadcast_to(wi, phi.shape + (2, 3)), m0)
            we = np.einsum("nkij,nkj->nki", np.broadcast_to(wi, phi.shape + (2, 3)), e)
            wv = np.einsum("nkij,nkj->nki", np.broadcast_to(wi, phi.shape + (2, 3)), v1)
            pi_, qi, ri = self._pqr[:, 0], self._pqr[:, 1], self._pqr[:, 2]
            a = qi * wm + ri * we
            b = qi * we - ri * wm
            c = ca2 - pi_ * wv
            return v1, m0, e, a, b, c

        phis = np.broadcast_to(2 * np.pi * np.arange(_N_SAMPLES) / _N_SAMPLES, (n, _N_SAMPLES))
        *_, a, b, c = coeffs(phis)

        def big_f(a: Array, b: Array, c: Array) -> Array:
            return ((c[..., 0] * b[..., 1] - c[..., 1] * b[..., 0]) ** 2
                    + (a[..., 0] * c[..., 1] - a[..., 1] * c[..., 0]) ** 2
                    - (a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]) ** 2)

        fourier = np.fft.fft(big_f(a, b, c), axis=-1) / _N_SAMPLES  # C_k, k = 0..15 (mod 16)
        ks = np.arange(-4, 5)
        ck = fourier[:, ks % _N_SAMPLES]  # C_-4 .. C_4
        scale = np.max(np.abs(ck), axis=-1)
        degenerate = scale < 1e-12  # F identically zero: a continuum of solutions
        roots = np.full((n, 8), np.nan + 0j)
        for i in np.flatnonzero(~degenerate):
            coef = ck[i, ::-1] / scale[i]  # descending powers of z
            nz = np.flatnonzero(np.abs(coef) > 1e-13)
            r = np.roots(coef[nz[0]:nz[-1] + 1]) if nz.size > 1 else np.array([])
            roots[i, : r.size] = r
        on_circle = np.abs(np.abs(roots) - 1.0) < _ROOT_TOL
        phi = np.where(on_circle, np.angle(roots), 0.0)
        # Newton polish of phi on F using its Fourier series
        for _ in range(4):
            ez = np.exp(1j * phi[..., None] * ks)
            f = np.real(np.sum(ck[:, None] * ez, axis=-1))
            df = np.real(np.sum(1j * ks * ck[:, None] * ez, axis=-1))
            ok = np.abs(df) > 1e-8 * scale[:, None]
            phi = phi - np.where(ok, f / np.where(ok, df, 1.0), 0.0)
        v1, m0, e, a, b, c = coeffs(phi)
        delta = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
        cchi = c[..., 0] * b[..., 1] - c[..., 1] * b[..., 0]
        schi = a[..., 0] * c[..., 1] - a[..., 1] * c[..., 0]
        chi_lin = np.arctan2(schi * np.sign(delta), cchi * np.sign(delta))
        # fallback for dependent legs: the two solutions of leg 2 alone
        rho2 = np.hypot(a[..., 0], b[..., 0])
        base2 = np.arctan2(b[..., 0], a[..., 0])
        acos2 = np.arccos(np.clip(c[..., 0] / np.where(rho2 > 0, rho2, 1.0), -1, 1))
        # every phi1 root yields up to two platform turns chi: for a double root or
        # dependent legs 2 and 3 (the Agile Eye) both solutions of leg 2 are real
        chi = np.concatenate([chi_lin, base2 + acos2, base2 - acos2], axis=-1)  # (n, 24)
        v1, m0, e = (np.concatenate([x] * 3, axis=1) for x in (v1, m0, e))
        on_circle = np.concatenate([on_circle] * 3, axis=1)
        m = np.cos(chi)[..., None] * m0 + np.sin(chi)[..., None] * e
        triad = np.stack([v1, m, np.cross(v1, m)], axis=-1)  # columns
        rot = triad @ self._frame0.T
        # polish every candidate by the Newton steps of refine_fk
        rot, closure, _, _, _ = self._newton_closure(np.broadcast_to(w[:, None], rot.shape),
                                                  euler_to_quaternion(matrix_to_euler(rot)),
                                                  6, 1e-13)
        valid = on_circle & ~degenerate[:, None] & (closure < _CLOSURE_TOL)
        return rot, valid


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
        """Forward kinematics: all real assembly modes (numerical, see module docstring).

        Parameters
        ----------
        theta : array_like, shape (..., 3)
        near : array_like, shape (..., 3), optional
            Return only the assembly mode nearest (geodesic) to this pose.
        include_singular : bool
            Also return the solutions whose row-normalized ``|det J|`` or ``|det K|``
            is below 1e-10: the singular ones (the Agile Eye's all-legs-folded
            lock-ups), but also genuine isolated solutions within 1e-10 of a
            singularity (a nearly folded leg), which are dropped by default.
        degrees : bool
        on_invalid : {"raise", "nan"}
            Joint angles with a continuum of solutions (self-motion) or, with
            ``near``, no solution at all raise
            :class:`~spmkit.errors.SingularPoseError`; or NaN.
        return_count : bool
            Also return the number of solutions *returned* (...,): the regular
            ones, or with ``include_singular`` all real ones.  The difference of
            the two counts is the number of singular or nearly singular solutions.

        Returns
        -------
        ndarray, shape (..., 8, 3), or with ``near`` (..., 3)
            ZYX Euler angles sorted by increasing rotation angle from the home
            orientation (R = I), padded with NaN rows.
        """
        check_on_invalid(on_invalid)
        t = as_vectors(theta, "theta", degrees=degrees)
        batch = t.shape[:-1]
        flat = t.reshape(-1, 3)
        w = self._intermediate_axes(flat)
        rot, valid = self._fk_candidates(w)
        if not include_singular:
            x = np.swapaxes(rot @ self.platform_axes.T, -1, -2)
            jj, kk = jacobians_from_legs(np.broadcast_to(self.base_axes, x.shape), x,
                                         np.broadcast_to(w[:, None], x.shape))
            det_j, det_k = normalized_determinants(jj, kk)
            valid &= (np.abs(det_j) >= _SINGULAR_TOL) & (np.abs(det_k) >= _SINGULAR_TOL)
        # de-duplicate, then sort by distance from home
        d = matrix_geodesic_distance(rot[:, :, None], rot[:, None, :])
        earlier = np.tril(np.ones((d.shape[-1],) * 2, dtype=bool), k=-1)
        dup = (valid[:, None, :] & (d < _DEDUP_TOL) & earlier).any(axis=-1)
        valid &= ~dup
        home = matrix_geodesic_distance(rot, np.eye(3))
        order = np.argsort(np.where(valid, home, np.inf), axis=-1, kind="stable")
        order = order[:, :8]  # at most 8 real assembly modes
        rot = np.take_along_axis(rot, order[..., None, None], axis=1)
        valid = np.take_along_axis(valid, order, axis=1)
        euler = np.where(valid[..., None], matrix_to_euler(rot), np.nan)
        count = valid.sum(axis=-1)
        degenerate = ~np.isfinite(w).all(axis=(-1, -2))
        if near is not None:
            ref = np.broadcast_to(as_vectors(near, "near", degrees=degrees), batch + (3,))
            dist = matrix_geodesic_distance(euler_to_matrix(ref.reshape(-1, 3))[:, None], rot)
            pick = np.argmin(np.where(valid, dist, np.inf), axis=-1)
            out = euler[np.arange(len(pick)), pick]
            bad = (count == 0) | degenerate
            out = fail_or_nan(out.reshape(batch + (3,)), bad.reshape(batch), on_invalid,
                              SingularPoseError, "no assembly mode exists")
        else:
            out = euler.reshape(batch + (8, 3))
        if degrees:
            out = np.rad2deg(out)
        return (out, count.reshape(batch)) if return_count else out
