"""Robot models: the Agile Eye (closed forms) and the general symmetric 3-RRR SPM.

:func:`get` builds a model by name (the names scenario files and the CLI use).
"""

from __future__ import annotations

from typing import Any

from ..errors import InvalidInputError
from .agile_eye import AgileEye
from .base import SphericalManipulator
from .general import SphericalParallelManipulator

__all__ = ["MODELS", "AgileEye", "SphericalManipulator", "SphericalParallelManipulator", "get"]

#: The registered models: name -> (class, the geometry keywords it takes).
_REGISTRY: dict[str, tuple[type[SphericalManipulator], tuple[str, ...]]] = {
    AgileEye.name: (AgileEye, ()),
    "spm": (SphericalParallelManipulator, ("alpha1", "alpha2", "beta", "gamma", "degrees")),
}
#: The names :func:`get` accepts.
MODELS: tuple[str, ...] = tuple(_REGISTRY)


def get(name: str, **geometry: Any) -> SphericalManipulator:
    """The robot model ``name`` with its geometry.

    Parameters
    ----------
    name : {"agile-eye", "spm"}
        ``"agile-eye"`` takes no geometry; ``"spm"`` takes ``alpha1, alpha2,
        beta, gamma`` (rad, or deg with ``degrees=True``), see
        :class:`SphericalParallelManipulator`.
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
    if name not in _REGISTRY:
        raise InvalidInputError(f"unknown robot model {name!r} (available: {', '.join(MODELS)})")
    cls, keys = _REGISTRY[name]
    unknown = sorted(set(geometry) - set(keys))
    if unknown:
        allowed = ", ".join(keys) or "none"
        raise InvalidInputError(f"robot model {name!r} takes no {unknown[0]!r} (geometry: "
                                f"{allowed})")
    missing = [k for k in keys if k != "degrees" and k not in geometry]
    if missing:
        raise InvalidInputError(f"robot model {name!r} needs {', '.join(missing)}")
    return cls(**geometry)
