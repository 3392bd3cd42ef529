"""The constraint protocol: margins at configurations and a certified bound between two.

A :class:`Constraint` keeps something of the robot's configurations (joint values
and the platform's rotation) at ``margin >= 0``.  It states

* its **margins** at configurations: ``margins(joints, rotations)`` with
  ``joints`` (N, 3) rad and ``rotations`` (N, 3, 3) the platform's rotation
  matrices (base frame), returning (N,) or (N, k): one column per scalar
  constraint, ``>= 0`` where it holds;
* how fast a margin can change: ``rotation_lipschitz`` (per rad of platform
  rotation) and ``joint_lipschitz`` (per rad of the largest joint change), so
  that between two configurations the margin stays at least the mean of their
  margins minus half that change (:meth:`Constraint.bound`; a built-in that
  knows a tighter bound overrides it);
* a ``name`` and a ``unit``, which plan.json, the reports and the messages show.

The consumers (the planner's conflict search, its detours, the verification,
the online tracker's certificate of every period) measure the motion between
two configurations themselves: an upper bound of the platform's rotation along
it and of every joint's travel; the constraint turns those into the bound.
Like Drake's ``Constraint`` (bounds plus one evaluation) and OMPL's split of a
state check from a motion check.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError

__all__ = ["Constraint", "check_constraint", "margins_of"]

Array = NDArray[np.float64]


class Constraint:
    """A constraint on configurations (joints and platform rotation); subclass it.

    Attributes
    ----------
    name : str
        What it is called in plan.json, the reports and errors (unique in a plan).
    unit : str
        The unit of its margins.
    rotation_lipschitz : float
        ``|margin(b) - margin(a)| <= rotation_lipschitz x angle(R_a^T R_b)`` (rad) plus
        the joint term: how fast a margin changes as the platform turns.
    joint_lipschitz : float
        ... ``+ joint_lipschitz x max_i |q_b,i - q_a,i|`` (rad).

    Examples
    --------
    A camera that must look within 35 deg of a direction::

        class CameraCone(Constraint):
            name = "camera cone"
            unit = "rad"
            rotation_lipschitz = 1.0
            joint_lipschitz = 0.0

            def margins(self, joints, rotations):
                axis = np.ones(3) / np.sqrt(3)
                return np.radians(35) - np.arccos(np.clip(rotations[:, :, 0] @ axis, -1, 1))
    """

    name: str = ""
    unit: str = "rad"
    rotation_lipschitz: float = 0.0
    joint_lipschitz: float = 0.0

    def margins(self, joints: Array, rotations: Array) -> Array:
        """Margins at configurations: ``joints`` (N, 3) rad, ``rotations`` (N, 3, 3).

        Returns
        -------
        ndarray, shape (N,) or (N, k)
            ``>= 0`` where the constraint holds (a NaN counts as broken).
        """
        raise NotImplementedError(f"{type(self).__name__} must define margins()")

    def labels(self, count: int) -> list[str]:
        """What each of the ``count`` columns is (messages name the broken one)."""
        return [self.name] if count == 1 else [f"{self.name} [{k}]" for k in range(count)]

    def bound(self, joints: Array, rotations: Array, margins: Array, rotation_steps: Array,
              joint_steps: Array) -> Array:
        """A lower bound of the margins between consecutive configurations.

        Parameters
        ----------
        joints, rotations : ndarray, shapes (N, 3), (N, 3, 3)
            The configurations.
        margins : ndarray, shape (N, k)
            Their margins (:meth:`margins`, as columns).
        rotation_steps : ndarray, shape (N-1,)
            An upper bound of the platform's rotation (rad) along the motion from
            configuration n to n+1.
        joint_steps : ndarray, shape (N-1,)
            An upper bound of the largest joint's travel (rad) along it.

        Returns
        -------
        ndarray, shape (N-1, k)
            The margin stays at least this along each motion: the mean of its ends
            minus half the change the Lipschitz constants allow (the least of two
            lines through the ends that meet inside).
        """
        slack = 0.5 * (self.rotation_lipschitz * rotation_steps
                       + self.joint_lipschitz * joint_steps)
        return 0.5 * (margins[:-1] + margins[1:]) - slack[:, None]

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (plan.json's scenario): its name, type, unit and constants."""
        return {"name": self.name, "type": type(self).__name__, "unit": self.unit,
                "rotation_lipschitz": float(self.rotation_lipschitz),
                "joint_lipschitz": float(self.joint_lipschitz)}

    def for_robot(self, robot: Any) -> Constraint:
        """This constraint for ``robot`` (a built-in that needs the robot's geometry, as
        its axis of symmetry, returns a copy that holds it; by default ``self``)."""
        return self

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


def check_constraint(c: Any, where: str = "constraints") -> Constraint:
    """``c`` if it is a usable :class:`Constraint`, else an
    :class:`~spmkit.errors.InvalidInputError` naming what is wrong."""
    if not isinstance(c, Constraint):
        raise InvalidInputError(f"{where}: {type(c).__name__} is not a "
                                "spmkit.constraints.Constraint (subclass it)")
    name = getattr(c, "name", None)
    if not isinstance(name, str) or not name.strip() or len(name) > 200:
        raise InvalidInputError(f"{where}: a {type(c).__name__} needs a name (a non-empty "
                                "string of at most 200 characters)")
    if not isinstance(getattr(c, "unit", None), str):
        raise InvalidInputError(f"{where}: {name!r}: unit must be a string")
    for attr in ("rotation_lipschitz", "joint_lipschitz"):
        value = getattr(c, attr, None)
        if isinstance(value, bool) or not isinstance(value, int | float | np.floating) \
                or not (math.isfinite(value) and value >= 0):
            raise InvalidInputError(f"{where}: {name!r}: {attr} must be a finite number "
                                    f">= 0, got {value!r}")
    return c


def margins_of(c: Constraint, joints: Array, rotations: Array,
               columns: int | None = None) -> Array:
    """``c.margins(joints, rotations)`` as (N, k) floats, checked.

    A configuration that is not known (NaN joints or rotation: no forward
    kinematics there) is not passed to ``c`` and counts as broken (-inf), as does a
    NaN margin.  ``columns``: the k the constraint gave before (its columns are
    fixed).  A wrong shape or type is an :class:`~spmkit.errors.InvalidInputError`
    naming the constraint.
    """
    joints = np.asarray(joints, dtype=np.float64)
    rotations = np.asarray(rotations, dtype=np.float64)
    n = len(joints)
    known = np.isfinite(rotations).all(axis=(1, 2)) & np.isfinite(joints).all(axis=1)
    if not known.any() and columns is not None:
        return np.full((n, columns), -np.inf)
    idx = np.flatnonzero(known) if not known.all() else slice(None)
    m = int(known.sum())
    try:
        raw = np.asarray(c.margins(joints[idx], rotations[idx]), dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"constraint {c.name!r}: margins() must return numbers "
                                f"({exc})") from None
    if raw.ndim == 1:
        raw = raw[:, None]
    if raw.ndim != 2 or raw.shape[0] != m or raw.shape[1] < 1 or (
            columns is not None and raw.shape[1] != columns):
        want = f"({m},) or ({m}, k)" if columns is None else f"({m}, {columns})"
        raise InvalidInputError(f"constraint {c.name!r}: margins() must return shape {want} "
                                f"for {m} configurations, got {raw.shape}")
    out = np.full((n, raw.shape[1]), -np.inf)
    out[idx] = np.where(np.isnan(raw), -np.inf, raw)
    return out
