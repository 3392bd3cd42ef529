"""Robot models: the Agile Eye (closed forms), the symmetric 3-RRR SPM, and any 3-RRR SPM
given leg by leg; the machine around the kinematics (joint ranges, the legs' bodies).

:func:`get` builds a model by name (the names scenario files and the CLI use);
:func:`load` reads the ``[robot]`` table of a TOML file (see
:mod:`spmkit.robots.description`).
"""

from __future__ import annotations

from typing import Any

from ..errors import InvalidInputError
from .agile_eye import AgileEye
from .axes import AxesSPM
from .base import SphericalManipulator
from .body import LegBody
from .description import RobotSpec, describe, load, load_spec, parse_robot
from .general import SphericalParallelManipulator
from .joint_range import JointRange

__all__ = ["MODELS", "AgileEye", "AxesSPM", "JointRange", "LegBody", "RobotSpec",
           "SphericalManipulator", "SphericalParallelManipulator", "describe", "get", "load",
           "load_spec", "parse_robot"]

#: The registered models: name -> (class, the geometry keywords it takes).
_REGISTRY: dict[str, tuple[type[SphericalManipulator], tuple[str, ...]]] = {
    AgileEye.name: (AgileEye, ()),
    "spm": (SphericalParallelManipulator, ("alpha1", "alpha2", "beta", "gamma", "degrees")),
    AxesSPM.name: (AxesSPM, ("base_axes", "platform_axes", "alpha1", "alpha2",
                             "zero_directions", "joint_offsets", "joint_directions",
                             "degrees")),
}
_OPTIONAL = {"degrees", "zero_directions", "joint_offsets", "joint_directions"}
#: The names :func:`get` accepts.
MODELS: tuple[str, ...] = tuple(_REGISTRY)


def get(name: str, **geometry: Any) -> SphericalManipulator:
    """The robot model ``name`` with its geometry.

    Parameters
    ----------
    name : {"agile-eye", "spm", "spm-axes"}
        ``"agile-eye"`` takes no geometry; ``"spm"`` takes ``alpha1, alpha2,
        beta, gamma`` (rad, or deg with ``degrees=True``), see
        :class:`SphericalParallelManipulator`; ``"spm-axes"`` the arguments of
        :class:`AxesSPM`.
    **geometry : float or bool
        The model's geometry keywords.

    Returns
    -------
    SphericalManipulator
        A new model.

    Raises
    ------
    InvalidInputError
        An unknown name, an unknown or missing geometry keyword, or a geometry
        that does not exist.
    """
    if not isinstance(name, str) or name not in _REGISTRY:
        raise InvalidInputError(f"unknown robot model {name!r} (available: {', '.join(MODELS)}"
                                "; or a robot file: --robot FILE.toml)")
    cls, keys = _REGISTRY[name]
    unknown = sorted(set(geometry) - set(keys))
    if unknown:
        allowed = ", ".join(keys) or "none"
        raise InvalidInputError(f"robot model {name!r} takes no {unknown[0]!r} (geometry: "
                                f"{allowed})")
    missing = [k for k in keys if k not in _OPTIONAL and k not in geometry]
    if missing:
        raise InvalidInputError(f"robot model {name!r} needs {', '.join(missing)} (or give "
                                "--robot a robot file, FILE.toml)")
    return cls(**geometry)
