"""The tracker's :class:`spmkit.constraints.Constraint` objects: the scenario's keep-ins
(``[workspace]``, a coaxial robot's disk separation) and the user's own.

Every period the tracker certifies them as the planner does: at the samples of the
step and of the stop from it, and between samples with the constraint's own
bound (:meth:`~spmkit.constraints.Constraint.bound`), the motion between two
samples measured as for the joint ranges (every joint moves at most ``V dt``,
``V = min(v_max, max(|v_a|, |v_b|) + a_max dt / 2)``) and the balls (the platform
turns at most ``ARC_FACTOR`` times the chord of the two rotations).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..constraints import Constraint, check_constraint, margins_of
from ..constraints.path import ARC_FACTOR
from ..errors import InvalidInputError
from ..rotations import matrix_geodesic_distance

__all__ = ["TrackedConstraints"]

Array = NDArray[np.float64]


class TrackedConstraints:
    """The constraints a tracker keeps beyond its compiled ones, bound to its robot.

    Parameters
    ----------
    constraints : sequence of Constraint
    robot : SphericalManipulator
    """

    def __init__(self, constraints: Sequence[Any], robot: Any) -> None:
        if isinstance(constraints, str | bytes) or not isinstance(constraints, list | tuple):
            raise InvalidInputError("constraints must be a list of "
                                    "spmkit.constraints.Constraint")
        self.items: list[tuple[Constraint, int, list[str]]] = []
        names: set[str] = set()
        for k, c in enumerate(constraints):
            bound = check_constraint(c, f"constraints[{k}]").for_robot(robot)
            if bound.name in names:
                raise InvalidInputError(f"constraints[{k}]: the name {bound.name!r} is taken "
                                        "by another constraint")
            names.add(bound.name)
            cols = margins_of(bound, np.zeros((1, 3)), np.eye(3)[None]).shape[1]
            self.items.append((bound, cols, list(bound.labels(cols))))

    def __bool__(self) -> bool:
        return bool(self.items)

    def lowest(self, joints: Array, rotations: Array) -> list[tuple[float, str]]:
        """Per constraint, its smallest margin over configurations (n, 3), (n, 3, 3) and
        the label of the column that has it."""
        out = []
        for c, cols, labels in self.items:
            m = margins_of(c, joints, rotations, cols)
            k = int(np.argmin(m.min(axis=0)))
            out.append((float(m[:, k].min()), labels[k]))
        return out

    def safe(self, joints: Array, rotations: Array, margin: float) -> tuple[Array, str]:
        """Which configurations (n,) keep ``margin`` from every constraint, and the label of
        the first one broken ('' if none)."""
        ok = np.ones(len(joints), dtype=bool)
        reason = ""
        for c, cols, labels in self.items:
            m = margins_of(c, joints, rotations, cols)
            bad = m < margin
            if bad.any() and not reason:
                reason = f"breaks {labels[int(np.argmax(bad.any(axis=0)))]}"
            ok &= ~bad.any(axis=1)
        return ok, reason

    def certified(self, theta: Array, rotations: Array, speed: Array, dt: Array,
                  vmax: Array, amax: Array, rest: float) -> str:
        """'' if every constraint is certified over a sampled motion (n samples; ``speed``
        (n, 3) the joints' absolute velocities, ``dt`` (n-1,) the intervals), with ``rest``
        kept at the last sample (where the motion comes to rest); else the broken one's
        label."""
        for c, cols, labels in self.items:
            m = margins_of(c, theta, rotations, cols)
            if not (m[-1] >= rest).all():
                return labels[int(np.argmin(m[-1]))]
            if len(dt):
                v = np.minimum(vmax, np.maximum(speed[:-1], speed[1:])
                               + 0.5 * amax * dt[:, None])
                joint = (v * dt[:, None]).max(axis=1)
                turn = ARC_FACTOR * matrix_geodesic_distance(rotations[:-1], rotations[1:])
                low = np.asarray(c.bound(theta, rotations, m, turn, joint))
            else:
                low = m
            if not (low >= 0).all():
                return labels[int(np.argmin(low.min(axis=0)))]
        return ""
