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

It is the :class:`~spmkit.robots.AxesSPM` whose three legs are one leg turned
by 120 degrees about the symmetry axis (no encoder offsets), so its inverse
kinematics (``A cos(theta) + B sin(theta) = C`` per leg, working-mode bit ``i``
set selecting the ``-`` branch of leg ``i+1``) and its forward kinematics (all
real assembly modes, up to 8, by the certified elimination of
:mod:`spmkit.robots.closure`) are those of that class.

With ``alpha1 = alpha2 = 90 deg`` and ``beta = gamma = arccos(1/sqrt(3))`` this
is the Agile Eye, up to fixed rotations of the base and platform frames (see
:meth:`SphericalParallelManipulator.agile_eye`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validation import as_vectors
from .._version import __version__
from ..errors import InvalidInputError
from .axes import AxesSPM

__all__ = ["SphericalParallelManipulator"]


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class SphericalParallelManipulator(AxesSPM):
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
        if any(isinstance(x, bool | np.bool_) for x in (alpha1, alpha2, beta, gamma)):
            raise InvalidInputError("geometry angles must be numbers, got a bool")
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
        eta = 2.0 * np.pi * np.arange(3) / 3.0
        rz = np.stack([_rz(a) for a in eta])
        sg, cg = np.sin(self.gamma), np.cos(self.gamma)
        sb, cb = np.sin(self.beta), np.cos(self.beta)
        u = rz @ np.array([sg, 0.0, -cg])  # u_i, (3, 3)
        a = rz @ np.array([cg, 0.0, sg])  # theta_i = 0 direction
        p = rz @ np.array([sb, 0.0, cb])  # v_i0 in the moving frame, (3, 3)
        self._init_geometry(u, p, np.full(3, self.alpha1), np.full(3, self.alpha2), a,
                            np.zeros(3), np.ones(3))

    @classmethod
    def agile_eye(cls) -> SphericalParallelManipulator:
        """The Agile Eye geometry: alpha1 = alpha2 = 90 deg, beta = gamma = arccos(1/sqrt(3)).

        Its frames relate to :class:`~spmkit.AgileEye`'s by fixed rotations: the
        base axes satisfy ``u_i = Q_b e_i`` and the platform axes
        ``(v_10, v_20, v_30) = Q_p (e2, e3, e1)``, so ``R_general = Q_b R_agile Q_p^T``.
        """
        g = float(np.arccos(1.0 / np.sqrt(3.0)))
        return cls(np.pi / 2, np.pi / 2, g, g)

    @property
    def link_arcs(self) -> tuple[float, float]:
        """``(alpha1, alpha2)``: arcs (rad) of the proximal and distal links."""
        return (self.alpha1, self.alpha2)

    def metadata(self) -> dict[str, Any]:
        """JSON-serialisable description of the geometry (degrees; saved with artifacts)."""
        return {
            "model": self.name,
            "alpha1_deg": float(np.rad2deg(self.alpha1)),
            "alpha2_deg": float(np.rad2deg(self.alpha2)),
            "beta_deg": float(np.rad2deg(self.beta)),
            "gamma_deg": float(np.rad2deg(self.gamma)),
            "legs": self.legs_description(),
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
