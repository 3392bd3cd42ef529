"""The required workspace of a design: a tilt-and-torsion region, its samples and its cells.

The orientations ``R = Rs(phi) Ra(theta) Rs(sigma - phi)`` (Bonev's tilt-and-torsion
angles about the robot's axis of symmetry ``s``, :func:`spmkit.rotations.tilt_torsion`)
with the tilt ``theta <= tilt`` and the torsion ``sigma`` in ``torsion``, every
azimuth ``phi``.  In these coordinates the Haar measure of SO(3) has the density
``sin(theta)`` (they are ZYZ Euler angles up to the shift ``psi = sigma - phi``, of
Jacobian 1), so a box ``[phi] x [theta_a, theta_b] x [sigma]`` has the measure
``d_phi d_sigma (cos(theta_a) - cos(theta_b))``.

A *cell* is such a box.  Along the straight segment (in these coordinates) from its
centre to any of its points the platform's angular speed is at most ``|phi'| 2
sin(theta / 2) + |theta'| + |sigma'|`` (the angular velocity is ``phi' (s - n) +
theta' a + sigma' n`` with ``n`` the platform's axis), so every orientation of the
cell is reached from the centre by a motion of the platform of at most
``h_phi 2 sin(theta_max / 2) + h_theta + h_sigma`` rad (``h`` the half-widths):
:meth:`Cells.radius`, on which the certificate (:mod:`spmkit.design.certificate`) rests.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..constraints import TiltTorsion
from ..errors import InvalidInputError
from ..rotations import tilt_torsion_matrix

__all__ = ["Cells", "Workspace"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Workspace:
    """Every orientation with the tilt at most ``tilt`` and the torsion within ``torsion``.

    Parameters
    ----------
    tilt : float
        The largest tilt (rad), in (0, pi).
    torsion : (float, float)
        ``(min, max)`` of the torsion (rad), ``-pi <= min < max <= pi``; ``(-pi, pi)``
        is every torsion.
    axis : array_like, shape (3,)
        The axis of symmetry ``s`` (base frame), e.g. the robot's
        :attr:`~spmkit.robots.base.SphericalManipulator.symmetry_axis`.
    """

    tilt: float
    torsion: tuple[float, float]
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if not (isinstance(self.tilt, int | float) and 0.0 < self.tilt < math.pi):
            raise InvalidInputError(f"the workspace's tilt must lie in (0, 180) deg, got "
                                    f"{self.tilt!r} rad")
        lo, hi = self.torsion
        if not (-math.pi - 1e-12 <= lo < hi <= math.pi + 1e-12):
            raise InvalidInputError("the workspace's torsion must be (min, max) with "
                                    "-180 <= min < max <= 180 deg")
        s = np.asarray(self.axis, dtype=np.float64)
        if s.shape != (3,) or not np.linalg.norm(s) > 1e-9:
            raise InvalidInputError("the workspace's axis must be a non-zero vector (3,)")
        object.__setattr__(self, "axis", tuple((s / np.linalg.norm(s)).tolist()))

    @property
    def full_torsion(self) -> bool:
        """The torsion covers the whole turn."""
        return self.torsion[1] - self.torsion[0] >= 2 * math.pi - 1e-12

    @property
    def measure(self) -> float:
        """The Haar measure (in the coordinates' units: ``2 pi (1 - cos tilt) x torsion
        width``)."""
        return 2 * math.pi * (1 - math.cos(self.tilt)) * (self.torsion[1] - self.torsion[0])

    def constraint(self) -> TiltTorsion:
        """The region as a :class:`~spmkit.constraints.TiltTorsion` constraint (what the
        planner and the tracker of the designed robot keep)."""
        return TiltTorsion(self.tilt, None if self.full_torsion else self.torsion,
                           axis=self.axis, name="workspace")

    def rotations(self, angles: Array) -> Array:
        """Rotation matrices (..., 3, 3) of tilt-and-torsion angles (..., 3)."""
        return tilt_torsion_matrix(angles, self.axis)

    def samples(self, tilts: int = 9, azimuths: int = 24, torsions: int = 7
                ) -> tuple[Array, Array]:
        """A grid of the region with its boundary: angles (N, 3) and Haar weights (N,).

        ``tilts`` rings from 0 to ``tilt`` (the last on the boundary), on ring k
        ``ceil(azimuths sin(theta_k) / sin(theta_max))`` azimuths (one at the pole),
        ``torsions`` torsions with both ends (without the repeated end of a whole turn).
        The weights sum to 1 (each sample the measure of the ring's share about it).
        """
        theta = np.linspace(0.0, self.tilt, max(tilts, 2))
        half = 0.5 * (theta[1] - theta[0])
        band = (np.cos(np.clip(theta - half, 0.0, self.tilt))
                - np.cos(np.clip(theta + half, 0.0, self.tilt)))
        if self.full_torsion:
            sig = np.linspace(-math.pi, math.pi, torsions, endpoint=False)
        else:
            sig = np.linspace(*self.torsion, torsions)
        top = max(math.sin(min(self.tilt, math.pi / 2)), 1e-12)
        rows, weights = [], []
        for k, th in enumerate(theta):
            n = max(1, math.ceil(azimuths * math.sin(th) / top - 1e-9))
            phi = np.linspace(-math.pi, math.pi, n, endpoint=False)
            grid = np.stack(np.meshgrid(phi, [th], sig, indexing="ij"), -1).reshape(-1, 3)
            rows.append(grid)
            weights.append(np.full(len(grid), band[k] / len(grid)))
        w = np.concatenate(weights)
        return np.concatenate(rows), w / w.sum()

    def cells(self, tilts: int = 8, azimuths: int = 16, torsions: int = 6) -> Cells:
        """A partition of the region into boxes: ``tilts`` bands, on each
        ``ceil(azimuths sin(theta_b) / sin(theta_max))`` azimuth sectors, ``torsions``
        torsion slices."""
        tb = np.linspace(0.0, self.tilt, tilts + 1)
        sb = np.linspace(*self.torsion, torsions + 1)
        top = max(math.sin(min(self.tilt, math.pi / 2)), 1e-12)
        lo, hi = [], []
        for a, b in itertools.pairwise(tb):
            n = max(1, math.ceil(azimuths * math.sin(min(b, math.pi / 2)) / top - 1e-9))
            pb = np.linspace(-math.pi, math.pi, n + 1)
            p0, s0 = (x.ravel() for x in np.meshgrid(pb[:-1], sb[:-1], indexing="ij"))
            p1, s1 = (x.ravel() for x in np.meshgrid(pb[1:], sb[1:], indexing="ij"))
            lo.append(np.stack([p0, np.full(len(p0), a), s0], -1))
            hi.append(np.stack([p1, np.full(len(p1), b), s1], -1))
        return Cells(np.concatenate(lo), np.concatenate(hi))


@dataclass(frozen=True)
class Cells:
    """Boxes of tilt-and-torsion angles: lower and upper corners (N, 3) each,
    ``(phi, theta, sigma)`` rad."""

    lower: Array
    upper: Array

    def __len__(self) -> int:
        return len(self.lower)

    @property
    def centres(self) -> Array:
        """The boxes' centres (N, 3)."""
        return 0.5 * (self.lower + self.upper)

    @property
    def measure(self) -> Array:
        """The Haar measure (N,) of each box (``d_phi d_sigma (cos theta_a - cos theta_b)``)."""
        d = self.upper - self.lower
        return d[:, 0] * d[:, 2] * (np.cos(self.lower[:, 1]) - np.cos(self.upper[:, 1]))

    def parts(self) -> Array:
        """The three terms (N, 3) of :meth:`radius`: the azimuth's, the tilt's and the
        torsion's share of the largest turn from the centre."""
        h = 0.5 * (self.upper - self.lower)
        return np.stack([h[:, 0] * 2 * np.sin(0.5 * np.minimum(self.upper[:, 1], math.pi)),
                         h[:, 1], h[:, 2]], -1)

    def radius(self) -> Array:
        """An upper bound (N,) of the platform's turn (rad) from each box's centre to any
        orientation in it (see the module docstring)."""
        return self.parts().sum(axis=1)

    def split(self, index: NDArray[np.intp]) -> Cells:
        """The boxes ``index`` halved along the coordinate of their largest share of the
        radius (two boxes each), the other boxes kept, the halves last."""
        keep = np.ones(len(self), dtype=bool)
        keep[index] = False
        lo, hi = self.lower[index], self.upper[index]
        axis = np.argmax(self.parts()[index], axis=1)
        mid = 0.5 * (lo[np.arange(len(index)), axis] + hi[np.arange(len(index)), axis])
        hi_a, lo_b = hi.copy(), lo.copy()
        hi_a[np.arange(len(index)), axis] = mid
        lo_b[np.arange(len(index)), axis] = mid
        return Cells(np.concatenate([self.lower[keep], lo, lo_b]),
                     np.concatenate([self.upper[keep], hi_a, hi]))
