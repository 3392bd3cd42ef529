"""spmkit: kinematics, neural forward kinematics and trajectory planning for SPMs.

Conventions (everywhere): orientations are ZYX intrinsic Euler angles
``[phi, theta, psi]`` (``R = Rz(phi) Ry(theta) Rx(psi)``, as scipy's
``Rotation.from_euler("ZYX", ...)``); joint angles are ``[theta1, theta2,
theta3]``; all angles in radians unless a ``degrees=`` flag says otherwise.

The names below are imported on first use (``import spmkit`` itself is
instant, so the command line can take Ctrl-C from its first moment).
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from ._version import __version__

__all__ = [
    "AgileEye",
    "AxesSPM",
    "PlanResult",
    "Scenario",
    "SingularityType",
    "SphericalManipulator",
    "SphericalParallelManipulator",
    "__version__",
    "calibrate",
    "errors",
    "plan",
]

#: The subpackages and modules ``spmkit.<name>`` gives after a bare ``import spmkit``.
SUBMODULES = ("atlas", "batch", "calibration", "cli", "constraints", "errors", "integrations",
              "metrics", "neural", "online", "planner", "report", "robots", "rotations",
              "singularities", "trajectory")

_LAZY = {
    "AgileEye": ("robots", "AgileEye"),
    "AxesSPM": ("robots", "AxesSPM"),
    "SphericalManipulator": ("robots", "SphericalManipulator"),
    "SphericalParallelManipulator": ("robots", "SphericalParallelManipulator"),
    "PlanResult": ("planner", "PlanResult"),
    "Scenario": ("planner", "Scenario"),
    "plan": ("planner", "plan"),
    "SingularityType": ("singularities", "SingularityType"),
    "calibrate": ("calibration", "calibrate"),
}


def __getattr__(name: str) -> Any:
    if name in SUBMODULES:
        value = import_module(f".{name}", __name__)
        globals()[name] = value
        return value
    if name not in _LAZY:
        raise AttributeError(f"module 'spmkit' has no attribute {name!r}")
    module, attr = _LAZY[name]
    mod = import_module(f".{module}", __name__)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | set(SUBMODULES))
