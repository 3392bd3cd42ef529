"""The conditioning bound as a constraint: ``KCI >= planner.min_kci``.

The KCI is smooth away from singularities but has no global Lipschitz
constant, so its bound between two samples is an estimate, written down:
``KCI_SLOPE_FACTOR`` times the largest sampled slope (per rad of pose) of the
interval and its two neighbours, over a pose arc of at most ``ARC_FACTOR``
times the chord.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..metrics import pose_distance
from .path import ARC_FACTOR, KCI_SLOPE_FACTOR, SAFETY, PathConstraint
from .rules import kci_change

__all__ = ["KCIConstraint"]

Array = NDArray[np.float64]
Index = NDArray[np.intp]


class KCIConstraint(PathConstraint):
    """``KCI - min_kci >= 0`` (one column); KCI = 1/cond2(K^-1 J)."""

    key = "kci"
    noun = "KCI bounds"
    unit = ""

    def __init__(self, scenario: Any) -> None:
        self.scenario = scenario
        self.min_kci = float(scenario.options.min_kci)
        self.title = f"KCI >= {self.min_kci:g}"
        self.safety = SAFETY

    @property
    def size(self) -> int:
        """One column."""
        return 1

    def kci(self, theta: Array | None, poses: Array, *, fast: bool = False) -> Array:
        """KCI (N,) of samples; 0 where a pose has no FK.  ``fast``: from the joints and poses
        (no IK; the compiled kernel, the tracker's); else the SVD of the working mode's
        Jacobians."""
        s = self.scenario
        ok = np.isfinite(poses).all(-1)
        out = np.zeros(len(poses))
        if ok.any():
            if fast and theta is not None:
                out[ok] = s.robot.kci_from_joints(theta[ok], poses[ok], method="jacobi")
            else:
                out[ok] = np.nan_to_num(s.robot.kci(poses[ok], s.working_mode,
                                                    on_invalid="nan"))
        return out

    def path_margins(self, theta: Array, poses: Array, cols: Index, *,
                     fast: bool = False) -> Array:
        """``KCI - min_kci`` (N, 1); -inf where a pose has no FK."""
        m = self.kci(theta, poses, fast=fast) - self.min_kci
        m = np.where(np.isfinite(poses).all(-1), m, -np.inf)
        return m[:, None][:, : len(cols)]

    def slack(self, theta: Array, poses: Array, times: Array, margins: Array, cols: Index,
              traj: Any) -> Array:
        """``KCI_SLOPE_FACTOR x local slope x ARC_FACTOR c / 2`` (N-1, 1)."""
        chord = pose_distance(poses[:-1], poses[1:], self.scenario.options.distance)
        k = np.ascontiguousarray(margins[:, 0], dtype=np.float64)
        return (0.5 * kci_change(k, chord, KCI_SLOPE_FACTOR, ARC_FACTOR))[:, None]

    def label(self, col: int) -> str:
        """``"KCI below 0.02"``."""
        return f"KCI below {self.min_kci:g}"

    def item(self, col: int) -> str:
        """'': the KCI is one column."""
        return ""
