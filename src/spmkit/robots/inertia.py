"""Rigid bodies and the inertial model of an SPM (masses, centres of mass, inertias).

A :class:`RigidBody` is given in its own frame (origin the centre O of the
spheres): a link's frame has x along the arc's first axis, y in the arc's plane
toward its second axis, z = x x y (:func:`arc_frame`); the platform and its
payload are in the platform frame.  :class:`MassModel` holds every body of the
closed chain and gravity; :func:`~spmkit.robots.dynamics.inverse_dynamics` turns
it into actuator torques.  Units: SI (kg, m, kg m^2, m/s^2).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import as_vectors, check_number, to_float_array
from ..errors import InvalidInputError

__all__ = ["LENGTH_UNITS", "MassModel", "RigidBody", "arc_frame", "arc_tube", "check_density"]

Array = NDArray[np.float64]
#: Metres per length unit of a body model, for masses computed from a density.
LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
#: The largest mass (kg), inertia (kg m^2), centre-of-mass offset (m) and density
#: (kg/m^3) taken: beyond them a torque overflows, or the input is a unit mistake.
MAX_MASS, MAX_INERTIA, MAX_OFFSET, MAX_DENSITY = 1e6, 1e6, 1e3, 1e6


def check_density(density: Any, unit: str) -> float:
    """``density`` (kg/m^3) checked: >= 0, at most :data:`MAX_DENSITY`, and a body ``unit``
    of :data:`LENGTH_UNITS` when it is > 0 (the tubes' volumes in m^3)."""
    rho = check_number(density, "density", nonneg=True)
    if rho > MAX_DENSITY:
        raise InvalidInputError(f"density must be at most {MAX_DENSITY:g} kg/m^3, got {rho:g}")
    if rho > 0 and unit not in LENGTH_UNITS:
        raise InvalidInputError(f"masses from a density need the body's unit to be one of "
                                f"{', '.join(LENGTH_UNITS)}, got {unit!r}")
    return rho


@dataclass(frozen=True, eq=False)
class RigidBody:
    """Mass (kg), centre of mass (3,) (m) and inertia about it (3, 3) (kg m^2), in the
    body's frame (see the module docstring)."""

    mass: float = 0.0
    com: Any = (0.0, 0.0, 0.0)
    inertia: Any = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        m = check_number(self.mass, "mass", nonneg=True)
        c = as_vectors(self.com, "com", angle=False)
        i = to_float_array(self.inertia, "inertia")
        if i.shape == (6,):  # Ixx, Iyy, Izz, Ixy, Ixz, Iyz
            i = np.array([[i[0], i[3], i[4]], [i[3], i[1], i[5]], [i[4], i[5], i[2]]])
        if c.shape != (3,) or i.shape != (3, 3) or not np.isfinite(i).all():
            raise InvalidInputError("a rigid body needs com (3,) and a finite inertia (3, 3) "
                                    "or (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)")
        if (m > MAX_MASS or np.abs(i).max() > MAX_INERTIA
                or np.abs(c).max() > MAX_OFFSET):
            raise InvalidInputError(f"a rigid body's mass, inertia and com must be at most "
                                    f"{MAX_MASS:g} kg, {MAX_INERTIA:g} kg m^2 and "
                                    f"{MAX_OFFSET:g} m (SI units)")
        if not np.allclose(i, i.T, rtol=0, atol=1e-12 * max(1.0, np.abs(i).max())):
            raise InvalidInputError("inertia must be symmetric")
        ev = np.linalg.eigvalsh(i)
        tol = 1e-9 * max(float(ev.max()), 1e-300)
        if ev.min() < -tol or any(ev[k] > ev[(k + 1) % 3] + ev[(k + 2) % 3] + tol
                                  for k in range(3)):
            raise InvalidInputError(f"inertia is not physical (principal moments "
                                    f"{np.round(ev, 12).tolist()} must be >= 0 and obey the "
                                    "triangle inequality)")
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "com", c)
        object.__setattr__(self, "inertia", i)

    @classmethod
    def _built(cls, mass: float, com: Array, inertia: Array) -> RigidBody:
        """A body computed from checked ones (a tube, a combination): not checked again."""
        out = object.__new__(cls)
        object.__setattr__(out, "mass", float(mass))
        object.__setattr__(out, "com", np.asarray(com, dtype=np.float64))
        object.__setattr__(out, "inertia", np.asarray(inertia, dtype=np.float64))
        return out

    @property
    def inertia_about_origin(self) -> Array:
        """Inertia (3, 3) about the frame's origin O (the centre), kg m^2."""
        c = self.com
        return self.inertia + self.mass * (c @ c * np.eye(3) - np.outer(c, c))

    def to_dict(self) -> dict[str, Any]:
        i = self.inertia
        return {"mass": self.mass, "com": self.com.tolist(),
                "inertia": [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]}

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, RigidBody) and self.mass == other.mass
                and np.array_equal(self.com, other.com)
                and np.array_equal(self.inertia, other.inertia))

    __hash__ = None  # type: ignore[assignment]

    @staticmethod
    def combine(parts: list[tuple[RigidBody, Array]]) -> RigidBody:
        """One body of ``(body, rotation from its frame to this one)`` parts."""
        m = sum(b.mass for b, _ in parts)
        io = sum(r @ b.inertia_about_origin @ r.T for b, r in parts)
        if m == 0:
            return RigidBody()
        c = sum(b.mass * (r @ b.com) for b, r in parts) / m
        return RigidBody._built(m, c, io - m * (c @ c * np.eye(3) - np.outer(c, c)))


def arc_tube(radius: float, angle: float, tube_radius: float, density: float) -> RigidBody:
    """A tube of ``tube_radius`` along an arc of ``angle`` (rad) at ``radius`` (m) from O.

    In the arc's frame (x the arc's start, y in its plane toward its end).  Thin-tube
    model: the arc's wire inertia plus each cross-section's disc about the centre line
    (exact as ``tube_radius / radius -> 0``).

    Returns
    -------
    RigidBody
        Mass ``density pi tube_radius^2 radius angle``.
    """
    r = check_number(radius, "radius", positive=True)
    a = check_number(angle, "angle", positive=True)
    rho = check_number(density, "density", nonneg=True)
    tube_radius = check_number(tube_radius, "tube_radius", nonneg=True)
    if a > np.pi:
        raise InvalidInputError(f"angle must be at most pi, got {a!r}")
    lam = rho * np.pi * tube_radius ** 2  # kg per metre
    m = lam * r * a
    if m == 0:
        return RigidBody()
    s2, c2 = np.sin(2 * a), np.sin(a) ** 2
    dd = np.array([[a / 2 + s2 / 4, c2 / 2, 0], [c2 / 2, a / 2 - s2 / 4, 0], [0, 0, 0]])
    tt = np.array([[a / 2 - s2 / 4, -c2 / 2, 0], [-c2 / 2, a / 2 + s2 / 4, 0], [0, 0, 0]])
    io = lam * r * (r ** 2 * (a * np.eye(3) - dd) + tube_radius ** 2 / 4 * (a * np.eye(3) + tt))
    c = r * np.array([np.sin(a), 1 - np.cos(a), 0.0]) / a
    return RigidBody._built(m, c, io - m * (c @ c * np.eye(3) - np.outer(c, c)))


def arc_frame(a: Array, b: Array) -> Array:
    """Frames (..., 3, 3) (columns x, y, z) of arcs from unit a to unit b (..., 3)."""
    a, b = np.broadcast_arrays(a, b)
    y = b - np.sum(a * b, axis=-1, keepdims=True) * a
    y = y / np.linalg.norm(y, axis=-1, keepdims=True)
    return np.stack([a, y, np.cross(a, y)], axis=-1)


@dataclass(frozen=True, eq=False)
class MassModel:
    """The inertial model of an SPM: every body, and gravity.

    Parameters
    ----------
    proximal, distal : sequence of 3 RigidBody
        The links of legs 1..3, each in its arc frame.
    platform : RigidBody
        In the platform frame.
    payload : RigidBody
        Carried by the platform, in the platform frame.
    gravity : array_like, shape (3,)
        m/s^2, base frame (zeros: none).
    """

    proximal: tuple[RigidBody, RigidBody, RigidBody]
    distal: tuple[RigidBody, RigidBody, RigidBody]
    platform: RigidBody = field(default_factory=RigidBody)
    payload: RigidBody = field(default_factory=RigidBody)
    gravity: Any = (0.0, 0.0, 0.0)
    source: str = ""  #: how the values were obtained (for reports)

    def __post_init__(self) -> None:
        for name in ("proximal", "distal"):
            parts = getattr(self, name)
            if not (isinstance(parts, tuple | list) and len(parts) == 3
                    and all(isinstance(p, RigidBody) for p in parts)):
                raise InvalidInputError(f"{name} must be 3 RigidBody, one per leg")
            object.__setattr__(self, name, tuple(parts))
        for name in ("platform", "payload"):
            if not isinstance(getattr(self, name), RigidBody):
                raise InvalidInputError(f"{name} must be a RigidBody")
        g = as_vectors(self.gravity, "gravity", angle=False)
        if g.shape != (3,) or np.abs(g).max() > 1e4:
            raise InvalidInputError(f"gravity must be 3 numbers (m/s^2, at most 1e4), got "
                                    f"shape {g.shape}")
        object.__setattr__(self, "gravity", g)

    @cached_property
    def carried(self) -> RigidBody:
        """The platform and its payload as one body (platform frame)."""
        return RigidBody.combine([(self.platform, np.eye(3)), (self.payload, np.eye(3))])

    @classmethod
    def from_tubes(cls, robot: Any, body: Any, density: float, *,
                   gravity: ArrayLike = (0.0, 0.0, 0.0), **overrides: RigidBody) -> MassModel:
        """Masses of the link tubes of ``body`` at ``density`` (kg/m^3).

        The links are :func:`arc_tube` s on their spheres; the platform is the triangle
        of tubes joining its axes on the distal spheres (radius the mean).  The body's
        unit must be one of :data:`LENGTH_UNITS`.  ``overrides``: any of ``proximal``,
        ``distal`` (a RigidBody or 3), ``platform``, ``payload``.
        """
        if not all(hasattr(body, k) for k in ("proximal_sphere", "distal_sphere",
                                              "link_radius", "unit")):
            raise InvalidInputError(f"body must be a LegBody, got {type(body).__name__}")
        rho = check_density(density, body.unit)
        k = LENGTH_UNITS.get(body.unit, 1.0)
        arcs = np.asarray(robot.arcs, dtype=np.float64)
        a = body.link_radius * k
        prox = tuple(arc_tube(body.proximal_sphere[i] * k, arcs[i, 0], a, rho) for i in range(3))
        dist = tuple(arc_tube(body.distal_sphere[i] * k, arcs[i, 1], a, rho) for i in range(3))
        v0 = robot.legs.platform_axes
        rp = float(np.mean(body.distal_sphere)) * k
        tri = []
        for i in range(3):
            p, q = v0[i], v0[(i + 1) % 3]
            ang = float(np.arccos(np.clip(p @ q, -1.0, 1.0)))
            if ang > 1e-9:
                tri.append((arc_tube(rp, ang, a, rho), arc_frame(p, q)))
        plat = RigidBody.combine(tri)
        parts: dict[str, Any] = {"proximal": prox, "distal": dist, "platform": plat,
                                 "payload": RigidBody()}
        for key, val in overrides.items():
            if key not in parts:
                raise InvalidInputError(f"unknown body {key!r}")
            if key in ("proximal", "distal") and isinstance(val, RigidBody):
                val = (val,) * 3
            elif key in ("platform", "payload") and not isinstance(val, RigidBody):
                raise InvalidInputError(f"{key} must be a RigidBody, got {type(val).__name__}")
            parts[key] = val
        return cls(**parts, gravity=gravity,
                   source=f"link tubes of density {rho:g} kg/m^3"
                          + (f", given: {', '.join(sorted(overrides))}" if overrides else ""))

    def to_dict(self) -> dict[str, Any]:
        return {"proximal": [b.to_dict() for b in self.proximal],
                "distal": [b.to_dict() for b in self.distal],
                "platform": self.platform.to_dict(), "payload": self.payload.to_dict(),
                "gravity": self.gravity.tolist(), "source": self.source}

    def __eq__(self, other: object) -> bool:
        return isinstance(other, MassModel) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

