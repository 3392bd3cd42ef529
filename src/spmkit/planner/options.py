"""The planner's options (``[planner]`` of a scenario)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._checks import Checker, is_number
from .._validation import brief
from ..errors import ScenarioError
from .metrics import DistanceChoice

__all__ = ["CHOICES", "PlannerOptions"]

FKChoice = Literal["neural", "network", "exact"]
ObjectiveChoice = Literal["length", "three-segment"]
ScalingChoice = Literal["paper", "absolute"]

#: The choices of the planner's string options (shared by the TOML parser and the CLI).
CHOICES: dict[str, tuple[str, ...]] = {
    "fk": ("neural", "network", "exact"),
    "model": ("best", "levenberg-marquardt", "paper"),
    "distance": ("euler", "geodesic"),
    "objective": ("length", "three-segment"),
    "scaling": ("paper", "absolute"),
}


@dataclass(frozen=True)
class PlannerOptions:
    """Options of the planner (see ``docs/method.md`` for each)."""

    fk: FKChoice = "neural"
    model: str = "best"
    min_kci: float | None = None
    clearance: float = 0.0
    distance: DistanceChoice = "euler"
    objective: ObjectiveChoice = "length"
    scaling: ScalingChoice = "paper"
    rate: float = 100.0
    max_weight: float | None = None
    amplitudes: tuple[float, ...] | None = None
    kci_length_tolerance: float = 0.10
    max_iterations: int = 12
    max_backtracks: int = 16
    # a model file (:meth:`NeuralFK.save`) for ``fk = "neural"``/``"network"`` instead of
    # the shipped ``model``: needed for any robot but the Agile Eye; its geometry is checked
    model_file: str | None = None
    #: length (the body's unit): the least interference distance kept (with a body)
    interference_clearance: float = 0.0

    def __post_init__(self) -> None:
        ck = Checker("planner")
        ck.source = "planner"
        for name, options in CHOICES.items():
            v = getattr(self, name)
            if not isinstance(v, str) or v not in options:
                raise ScenarioError(f"planner.{name}: must be one of "
                                    f"{', '.join(map(repr, options))}, got {v!r}")
        for name, least in (("rate", 0.0), ("max_weight", 0.0), ("kci_length_tolerance", None)):
            v = getattr(self, name)
            if v is None and name == "max_weight":
                continue
            bound = f"> {least:g}" if least is not None else ">= 0"
            if not is_number(v):
                raise ScenarioError(f"planner.{name}: must be a finite number {bound}, got "
                                    f"{v!r}")
            try:
                x = float(v)
            except OverflowError:
                x = math.inf
            if not (math.isfinite(x) and (x > least if least is not None else x >= 0)):
                raise ScenarioError(f"planner.{name}: must be a finite number {bound}, got {v!r}")
            object.__setattr__(self, name, x)
        if self.min_kci is not None:
            x = _as_float(self.min_kci)
            if x is None or not 0 <= x < 1:
                raise ScenarioError(f"planner.min_kci: must be in [0, 1), got "
                                    f"{brief(self.min_kci)}")
            object.__setattr__(self, "min_kci", x)
        for name in ("clearance", "interference_clearance"):
            v = getattr(self, name)
            x = _as_float(v)
            if x is None or not x >= 0:
                raise ScenarioError(f"planner.{name}: must be >= 0, got {brief(v)}")
            object.__setattr__(self, name, x)
        for name, least in (("max_iterations", 1), ("max_backtracks", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < least:
                raise ScenarioError(f"planner.{name}: must be an integer >= {least}, got {v!r}")
            object.__setattr__(self, name, int(v))
        if self.amplitudes is not None:
            a = self.amplitudes
            if isinstance(a, str | bytes) or not isinstance(a, tuple | list) or not a:
                raise ScenarioError(f"planner.amplitudes: must be a non-empty list of numbers, "
                                    f"got {a!r}")
            vals = tuple(sorted(ck.number(x, f"amplitudes[{i}]", positive=True)
                                for i, x in enumerate(a)))
            object.__setattr__(self, "amplitudes", vals)
        if self.model_file is not None and (not isinstance(self.model_file, str)
                                            or not self.model_file):
            raise ScenarioError(f"planner.model_file: must be a file name (a string), got "
                                f"{self.model_file!r}")

    def weight_bound(self) -> float:
        """Bound on the absolute weights alpha, beta, gamma (0.1 paper scaling, 1 absolute)."""
        if self.max_weight is not None:
            return self.max_weight
        return 0.1 if self.scaling == "paper" else 1.0

    def amplitude_schedule(self) -> tuple[float, ...]:
        """The values of L tried in turn, from the smallest (the paper starts at L = 0)."""
        if self.amplitudes is not None:
            return self.amplitudes
        if self.scaling == "paper":
            return (10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0)
        return (0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0, 1.5)

    def to_dict(self) -> dict[str, Any]:
        """Every option as a JSON-serialisable dict (the amplitude schedule resolved)."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["amplitudes"] = list(self.amplitude_schedule())
        d["max_weight"] = self.weight_bound()
        return d


def _as_float(v: Any) -> float | None:
    """A finite float of a real number (not a bool), or None."""
    if not is_number(v):
        return None
    try:
        x = float(v)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None
