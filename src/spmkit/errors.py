"""Typed exceptions raised by spmkit.

Every error a user can cause derives from :class:`SpmkitError`, so callers (and
the CLI) can tell a user mistake from a bug.  Input-shape and value problems are
also :class:`ValueError` subclasses, so generic ``except ValueError`` code keeps
working.  Messages say *what* is wrong and *where* (which batch element, which
file and field).
"""

from __future__ import annotations

__all__ = [
    "AssemblyModeJumpError",
    "CalibrationWarning",
    "ClusterError",
    "InvalidInputError",
    "ModelFileError",
    "OutputError",
    "PlanningError",
    "ScenarioError",
    "SimulationError",
    "SingularPoseError",
    "SpmkitError",
    "TrajectoryError",
    "UnreachablePoseError",
]


class SpmkitError(Exception):
    """Base class of every error that spmkit raises on purpose."""


class InvalidInputError(SpmkitError, ValueError):
    """An argument has the wrong shape, is NaN/inf, or is out of its range."""


class UnreachablePoseError(SpmkitError, ValueError):
    """A pose lies outside the workspace: some leg has no inverse-kinematics solution."""


class SingularPoseError(SpmkitError, ValueError):
    """A unique answer was asked for at a singular configuration, where none exists."""


class AssemblyModeJumpError(SpmkitError):
    """Assembly-mode tracking along a sampled path could not stay on one branch."""


class TrajectoryError(SpmkitError, ValueError):
    """A trajectory definition is invalid (duration, detour windows, limits)."""


class ScenarioError(SpmkitError, ValueError):
    """A scenario file or scenario object is invalid."""


class ModelFileError(SpmkitError, ValueError):
    """A saved neural model is corrupt, incomplete, or does not fit the robot."""


class PlanningError(SpmkitError):
    """The planner could not find a feasible trajectory."""


class DesignError(SpmkitError):
    """The design search found no design that meets the requirements over the workspace."""


class OutputError(SpmkitError):
    """An output folder cannot be written as asked (it holds files spmkit did not write)."""


class ClusterError(SpmkitError):
    """The Dask scheduler cannot be reached, or its workers cannot run spmkit."""


class SimulationError(SpmkitError):
    """A simulation (MuJoCo) became unstable: NaN or huge accelerations."""


class CalibrationWarning(UserWarning):
    """A calibration's poses cannot identify some parameter combinations: their values are
    arbitrary (see :attr:`spmkit.calibration.CalibrationResult.unobservable`)."""
