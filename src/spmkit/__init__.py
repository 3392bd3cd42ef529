"""spmkit: kinematics, neural forward kinematics and trajectory planning for SPMs.

Conventions (everywhere): orientations are ZYX intrinsic Euler angles
``[phi, theta, psi]`` (``R = Rz(phi) Ry(theta) Rx(psi)``, as scipy's
``Rotation.from_euler("ZYX", ...)``); joint angles are ``[theta1, theta2,
theta3]``; all angles in radians unless a ``degrees=`` flag says otherwise.
"""

from . import errors
from ._version import __version__
from .planner import PlanResult, Scenario, plan
from .robots import AgileEye, SphericalManipulator, SphericalParallelManipulator
from .singularities import SingularityType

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
