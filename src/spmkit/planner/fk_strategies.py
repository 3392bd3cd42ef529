"""How the planner turns joint paths into poses: one strategy object per FK choice.

The planner asks a strategy for the poses of joint samples and for the extra
margin its answers need; it never looks at a model's metadata itself.

* :class:`ExactFK` -- the robot's closed form (or generic solver) with
  continuous assembly-mode tracking from a known pose;
* :class:`RefinedNetworkFK` -- a trained network refined by Newton steps on the
  closure equations (exact to ~1e-12 rad, the field's practice);
* :class:`RawNetworkFK` -- the network alone (the paper's literal method); its
  measured 99th-percentile error is added to every clearance.

:func:`fk_strategy` builds the one a scenario asks for (``planner.fk``,
``planner.model`` / ``planner.model_file``), validating that a network was
trained for the scenario's robot.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..errors import ModelFileError, ScenarioError
from .scenario import Scenario

__all__ = ["ExactFK", "FKStrategy", "RawNetworkFK", "RefinedNetworkFK", "fk_strategy"]

Array = NDArray[np.float64]


class FKStrategy(Protocol):
    """What the planner needs from a forward kinematics."""

    #: The ``planner.fk`` value it implements ("exact", "neural", "network").
    name: str
    #: Extra margin (rad) subtracted from every ball's clearance for its error.
    margin: float

    def poses(self, theta: Array, first_pose: Array | None = None) -> Array:
        """Poses (..., N, 3) of joint paths (..., N, 3); NaN where the FK fails.

        ``first_pose`` (3,) is the pose at the paths' first sample where the FK
        needs it to choose the assembly mode (default: the scenario's start).
        """
        ...


@dataclass(frozen=True)
class ExactFK:
    """The robot's exact FK, tracking the assembly mode from ``start_pose`` (3,)."""

    robot: Any
    start_pose: Array
    name: str = field(default="exact", init=False)
    margin: float = field(default=0.0, init=False)

    def poses(self, theta: Array, first_pose: Array | None = None) -> Array:
        """Poses (..., N, 3) of joint paths (..., N, 3), the mode tracked from ``first_pose``."""
        ref = self.start_pose if first_pose is None else first_pose
        # NaN at a jump across a singularity or at a degenerate sample
        return self.robot.fk_path(theta, ref, on_invalid="nan")


@dataclass(frozen=True)
class RefinedNetworkFK:
    """A network's answer in ``working_mode``, refined by Newton steps (exact)."""

    model: Any
    working_mode: int
    name: str = field(default="neural", init=False)
    margin: float = field(default=0.0, init=False)

    def poses(self, theta: Array, first_pose: Array | None = None) -> Array:
        """Poses (..., N, 3) of joint paths (..., N, 3): network + Newton; NaN where it fails."""
        return self.model.solve(theta, self.working_mode, on_invalid="nan")


@dataclass(frozen=True)
class RawNetworkFK:
    """A network's raw answer in ``working_mode``, with ``margin`` (rad) for its error."""

    model: Any
    working_mode: int
    margin: float = 0.0
    name: str = field(default="network", init=False)

    @classmethod
    def from_model(cls, model: Any, working_mode: int) -> RawNetworkFK:
        """The margin is the model's measured p99 geodesic error in that mode (0 if absent)."""
        acc = model.metadata.get("accuracy", {})
        p99 = acc.get("network", {}).get(str(working_mode), {}).get(
            "geodesic_deg", {}).get("p99")
        return cls(model, working_mode, float(np.deg2rad(p99)) if p99 is not None else 0.0)

    def poses(self, theta: Array, first_pose: Array | None = None) -> Array:
        """Poses (..., N, 3) of joint paths (..., N, 3): the raw network's answers."""
        return self.model.predict(theta, self.working_mode)


def _network_for(scenario: Scenario, model: Any) -> Any:
    """The scenario's network: ``model``, else ``planner.model_file``, else a shipped one."""
    from ..neural import NeuralFK
    from ..robots import AgileEye

    if model is None and scenario.options.model_file is not None:
        try:
            model = NeuralFK.load(scenario.options.model_file, robot=scenario.robot)
        except ModelFileError as exc:
            raise ScenarioError(f"{scenario.source}: planner.model_file: {exc}") from None
    if model is None:
        if not isinstance(scenario.robot, AgileEye):
            raise ScenarioError(f"{scenario.source}: planner.fk: {scenario.options.fk!r} "
                                f"needs a network trained for this robot (planner.model_file; "
                                f"the shipped ones are the Agile Eye's), or fk = \"exact\"")
        model = NeuralFK.load_default(scenario.options.model)
    if getattr(model, "robot", scenario.robot) != scenario.robot:
        raise ScenarioError(f"{scenario.source}: the network was trained for "
                            f"{model.robot!r}, the scenario's robot is {scenario.robot!r}")
    return model


def fk_strategy(scenario: Scenario, fk: str | None = None, model: Any = None) -> FKStrategy:
    """The FK strategy for ``fk`` (default ``scenario.options.fk``).

    ``model`` is the network for ``"neural"`` / ``"network"`` (default: the
    file ``planner.model_file``, else the shipped model ``planner.model``, which
    exists for the Agile Eye only).  Raises :class:`~spmkit.errors.ScenarioError`
    for a model trained for another robot, or a missing one.
    """
    kind = fk or scenario.options.fk
    if kind == "exact":
        return ExactFK(scenario.robot, scenario.initial_pose)
    net = _network_for(scenario, model)
    if kind == "neural":
        return RefinedNetworkFK(net, scenario.working_mode)
    return RawNetworkFK.from_model(net, scenario.working_mode)
