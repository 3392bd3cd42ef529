"""The sampled objective the search climbs: a design's score on a grid of the workspace.

A design (values of the design variables) is scored on one grid of the workspace
(:meth:`~spmkit.design.workspace.Workspace.samples`, shared by every design) in each
working mode allowed, and keeps its best mode.  The score orders designs so that a
search can climb it:

* ``-2 < score < -1``: some grid orientation is unreachable (``-1 -`` the unreachable
  share);
* ``-1 < score < 0``: reachable, but a requirement fails (``-v / (1 + v)``, ``v`` the
  sum of the shortfalls: ``min_kci - KCI``, each margin's deficit over its scale, the
  static torque's excess over ``max_torque`` relative to it);
* ``score >= 0``: every requirement holds on the grid; the score is the objective (the
  least KCI, or its Haar-weighted mean; for ``max_torque``, ``1 / (1 + tau)`` with
  ``tau`` the largest static joint torque in N m).

``-3`` marks a geometry that does not exist (an angle out of its range).  The winner's
value is then proven over the continuous workspace (:mod:`spmkit.design.certificate`);
the grid only guides the search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from ..robots.kci_kernels import kci_rows
from ..rotations import matrix_to_euler
from .certificate import Requirements, requirement_margins
from .workspace import Workspace

__all__ = ["INVALID", "Evaluator"]

Array = NDArray[np.float64]
INVALID = -3.0  #: the score of a geometry that does not exist


def torque_score(torque: float) -> float:
    """The score of a design of largest static torque ``torque`` (N m) under the objective
    ``max_torque``: ``1 / (1 + torque)``, in (0, 1], larger for a smaller torque."""
    return 1.0 / (1.0 + torque)


@dataclass
class Evaluator:
    """The score of designs on the workspace grid (picklable: it runs on Dask workers).

    Parameters
    ----------
    names : tuple of str
        The design variables (keys of the geometry), in the order of ``x``.
    fixed : dict of str to float
        The geometry keys that are not variables (rad).
    workspace : Workspace
    requirements : Requirements
    objective : {"min_kci", "mean_kci", "max_torque"}
    modes : tuple of int
        The working modes a design may take.
    grid : (int, int, int)
        Tilts, azimuths and torsions of the grid.
    extra : ndarray, shape (K, 3)
        More orientations (tilt-and-torsion angles, rad) where the requirements are
        checked (where an earlier certificate failed; they carry no weight in a mean).
    backoff : dict of str to float
        Requirements tightened on the grid by these amounts: ``"kci"`` (KCI above
        ``min_kci``), ``"joint"`` (rad), ``"body"`` (the body's unit), ``"user"``.
    """

    names: tuple[str, ...]
    fixed: dict[str, float]
    workspace: Workspace
    requirements: Requirements
    objective: str
    modes: tuple[int, ...]
    grid: tuple[int, int, int] = (9, 24, 7)
    extra: Array = field(default_factory=lambda: np.empty((0, 3)))
    backoff: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        angles, weights = self.workspace.samples(*self.grid)
        extra = np.asarray(self.extra, dtype=np.float64).reshape(-1, 3)
        self.weights = np.r_[weights, np.zeros(len(extra))]
        self.rotations = self.workspace.rotations(np.concatenate([angles, extra]))
        self.euler = np.ascontiguousarray(matrix_to_euler(self.rotations))

    def geometry(self, x: Array) -> dict[str, float]:
        """The four geometry keys (rad) of a design ``x``."""
        return {**self.fixed, **dict(zip(self.names, (float(v) for v in x), strict=True))}

    def robot(self, x: Array) -> Any:
        """The robot of design ``x`` (:class:`~spmkit.robots.SphericalParallelManipulator`),
        or None where the geometry does not exist."""
        from ..robots.general import SphericalParallelManipulator

        g = self.geometry(x)
        try:
            return SphericalParallelManipulator(g["alpha1"], g["alpha2"], g["beta"],
                                                g["gamma"])
        except InvalidInputError:
            return None

    def __call__(self, x: Array) -> float:
        """Minus the score of ``x`` (what a minimiser takes)."""
        return -self.score(x)[0]

    def score(self, x: Array) -> tuple[float, int]:
        """The best score of design ``x`` over the allowed modes, and that mode."""
        robot = self.robot(np.asarray(x, dtype=np.float64))
        if robot is None:
            return INVALID, self.modes[0]
        branches = [robot.ik(self.euler, m, on_invalid="nan") for m in (0, 7)]
        masses = (self.requirements.body.mass_model_of(robot) if self.requirements.static
                  else None)
        best, mode = -np.inf, self.modes[0]
        for m in self.modes:
            bits = np.array([(m >> i) & 1 for i in range(3)], dtype=bool)
            q = np.where(bits, branches[1], branches[0])
            s = self._mode_score(robot, q, masses, best)
            if s > best:
                best, mode = s, m
        return float(best), int(mode)

    def _mode_score(self, robot: Any, q: Array, masses: Any, best: float) -> float:
        """The score of one mode's joints ``q`` on the grid; where it cannot beat
        ``best`` (a feasible score), a value not above ``best`` before the costlier
        margins and torques are computed."""
        ok = np.isfinite(q).all(axis=1)
        if not ok.all():
            return -1.0 - float(np.count_nonzero(~ok)) / len(ok)
        racing = masses is not None and self.objective == "max_torque" and best >= 0
        if racing:
            # a mode that cannot beat the best: its torque on every 4th orientation
            # already reaches the best's (the largest of a subset is at most the whole's)
            part = self._static_torque(robot, q, masses, slice(None, None, 4))
            if torque_score(part) <= best:
                return torque_score(part)
        legs = robot.legs
        a, b, c = (np.ascontiguousarray(t) for t in legs.joint_terms)
        kci = kci_rows(np.ascontiguousarray(q), self.euler, a, b, c,
                       np.ascontiguousarray(legs.platform_axes),
                       np.ascontiguousarray(legs.base_axes))
        req = self.requirements
        short = max(0.0, req.min_kci + self.backoff.get("kci", 0.0) - float(kci.min()),
                    -float(kci.min()))
        if req.min_kci <= 0 and kci.min() <= 0:
            short += 1e-3  # a singular grid orientation: never feasible
        if best >= 0 and (short > 0 or (self.objective == "min_kci" and kci.min() <= best)
                          or (self.objective == "mean_kci" and self.weights @ kci <= best)):
            return -short / (1.0 + short) if short > 0 else float(
                kci.min() if self.objective == "min_kci" else self.weights @ kci)
        torque = 0.0
        if masses is not None:
            torque = self._static_torque(robot, q, masses)
            if racing and torque_score(torque) <= best:
                return torque_score(torque)
        short += self._margin_deficit(robot, q)
        if req.max_torque is not None:
            short += max(0.0, torque + self.backoff.get("torque", 0.0)
                         - req.max_torque) / req.max_torque
        if short > 0:
            return -short / (1.0 + short)
        if self.objective == "min_kci":
            return float(kci.min())
        if self.objective == "max_torque":
            return torque_score(torque)
        return float(self.weights @ kci)

    def _static_torque(self, robot: Any, q: Array, masses: Any,
                       part: slice = slice(None)) -> float:
        """The largest static joint torque (N m) on the grid's orientations ``part`` (inf
        at a singular pose)."""
        from ..robots.dynamics import inverse_dynamics

        zero = np.zeros_like(q[part])
        try:
            tau = inverse_dynamics(robot, masses, q[part], zero, zero, poses=self.euler[part])
        except InvalidInputError:
            return math.inf
        return float(np.abs(tau).max())

    def _margin_deficit(self, robot: Any, q: Array) -> float:
        """The requirements' deficits on the grid, each tightened by its backoff and over
        its scale (a joint range's rad, the body's largest sphere, a constraint's unit)."""
        req = self.requirements
        out = 0.0
        for kind, m in requirement_margins(robot, req, q, self.rotations):
            scale = (float(max(req.body.proximal_sphere.max(), req.body.distal_sphere.max()))
                     if kind == "body" else 1.0)
            out += max(0.0, self.backoff.get(kind, 0.0) - float(m.min())) / scale
        return out
