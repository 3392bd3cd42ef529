"""spmkit: kinematics, neural forward kinematics and trajectory planning for SPMs.

Conventions (everywhere): orientations are ZYX intrinsic Euler angles
``[phi, theta, psi]`` (``R = Rz(phi) Ry(theta) Rx(psi)``, as scipy's
``Rotation.from_euler("ZYX", ...)``); joint angles are ``[theta1, theta2,
theta3]``; all angles in radians unless a ``degrees=`` flag says otherwise.
"""

__version__ = "0.1.0"

from . import errors  # noqa: I001 (the version must be defined before the submodules)
from .robots import AgileEye, SphericalManipulator, SphericalParallelManipulator
from .singularities import SingularityType
from .planner import PlanResult, Scenario, plan

__all__ = [
    "AgileEye",
    "PlanResult",
    "Scenario",
    "SingularityType",
    "SphericalManipulator",
    "SphericalParallelManipulator",
    "__version__",
    "errors",
    "plan",
]
