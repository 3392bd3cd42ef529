"""Methods shared by every 3-RRR SPM model, built on its leg vectors."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_vectors, as_working_mode
from ..singularities import (
    KCIMatrix,
    KCINorm,
    jacobians_from_legs,
    kci_from_jacobians,
    normalized_determinants,
    singularity_type_from_jacobians,
)

Array = NDArray[np.float64]


class SphericalManipulator(ABC):
    """Common interface of spmkit's SPM models.

    Subclasses provide :meth:`ik`, :meth:`fk` and :meth:`leg_vectors`; the
    Jacobians, KCI and singularity classification follow from the leg vectors.
    """

    #: Number of working modes (IK branches, 2 per leg).
    n_working_modes: int = 8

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
    def metadata(self) -> dict[str, Any]:
        """JSON-serialisable description of the geometry (saved with artifacts)."""

    def leg_vectors(
        self, euler: ArrayLike, working_mode: ArrayLike = 0, *, degrees: bool = False
    ) -> tuple[Array, Array, Array]:
        """Unit joint axes ``u, v, w`` (each (..., 3, 3), row i = leg i+1) in the base frame.

        At a singular pose where a joint angle is undetermined (a folded leg),
        the intermediate axis of that leg is the one of joint angle 0.
        """
        e = as_vectors(euler, "euler", degrees=degrees)
        return self._legs(e, as_working_mode(working_mode, e.shape[:-1]))

    def jacobians(
        self, euler: ArrayLike, working_mode: ArrayLike = 0, *, degrees: bool = False
    ) -> tuple[Array, Array]:
        """Jacobians J and K of Eq. (7), each shape (..., 3, 3).

        They satisfy ``J @ omega = K @ theta_dot`` with ``omega`` the platform
        angular velocity in the base frame (verified by finite differences in
        the test suite; the paper's Eq. (6) has the opposite sign).
        """
        return jacobians_from_legs(*self.leg_vectors(euler, working_mode, degrees=degrees))

    def kci(
        self,
        euler: ArrayLike,
        working_mode: ArrayLike = 0,
        *,
        matrix: KCIMatrix = "K^-1 J",
        norm: KCINorm = "2",
        degrees: bool = False,
    ) -> Array:
        """Kinematic conditioning index (...,) in [0, 1]; see :func:`kci_from_jacobians`."""
        J, K = self.jacobians(euler, working_mode, degrees=degrees)
        return kci_from_jacobians(J, K, matrix=matrix, norm=norm)

    def determinants(
        self, euler: ArrayLike, working_mode: ArrayLike = 0, *, degrees: bool = False
    ) -> tuple[Array, Array]:
        """Row-normalized ``det J`` and ``det K`` (each (...,), in [-1, 1])."""
        return normalized_determinants(*self.jacobians(euler, working_mode, degrees=degrees))

    def singularity_type(
        self,
        euler: ArrayLike,
        working_mode: ArrayLike = 0,
        *,
        tol: float = 1e-9,
        degrees: bool = False,
    ) -> NDArray[np.int64]:
        """:class:`~spmkit.singularities.SingularityType` values (...,) (0 none, 1 I, 2 II, 3 III).

        ``tol`` bounds the row-normalized determinants of J and K.
        """
        J, K = self.jacobians(euler, working_mode, degrees=degrees)
        return singularity_type_from_jacobians(J, K, tol)
