"""Robot models: the Agile Eye (closed forms) and the general symmetric 3-RRR SPM."""

from .agile_eye import AgileEye
from .base import SphericalManipulator
from .general import SphericalParallelManipulator

__all__ = ["AgileEye", "SphericalManipulator", "SphericalParallelManipulator"]
