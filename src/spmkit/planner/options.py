"""The planner's options (``[planner]`` of a scenario)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any, Literal

from .._checks import Checker
from .._validation import brief
from ..errors import ScenarioError
from ..metrics import DistanceChoice

__all__ = ["CHOICES", "PLANNER_FIELDS", "Field", "PlannerOptions"]

FKChoice = Literal["neural", "network", "exact"]
ObjectiveChoice = Literal["length", "three-segment"]
ScalingChoice = Literal["paper", "absolute"]
ProfileChoice = Literal["4-5-6-7", "time-optimal"]

@dataclass(frozen=True)
class Field:
    """One planner option: its kind, bounds and help, the only statement of them.

    The TOML parser (``[planner]``), :class:`PlannerOptions` and the command line's
    options (:meth:`argparse_type`) check a value with :meth:`check`, so that a value
    refused in one is refused in all with the same message.

    Attributes
    ----------
    kind : {"choice", "number", "integer", "numbers", "file"}
        One of ``choices``; a finite number; an integer; a non-empty list of numbers
        > 0 (kept sorted); a file name.
    default : object
    choices : tuple of str
    low : float or None
        The least value (``open_low``: excluded).
    below : float or None
        Values must be below it.
    angle : bool
        An angle: in a file in the scenario's ``units``.
    optional : bool
        None is a value (the option's default is None).
    help : str
    """

    kind: str
    default: Any
    choices: tuple[str, ...] = ()
    low: float | None = None
    open_low: bool = False
    below: float | None = None
    angle: bool = False
    optional: bool = False
    help: str = ""

    def check(self, ck: Checker, value: Any, fld: str, scale: float = 1.0) -> Any:
        """``value`` checked (and converted: float, int, tuple) for field ``fld``; ``scale``:
        radians per unit of an angle's value (a file in degrees)."""
        if value is None and self.optional:
            return None
        if self.kind == "choice":
            return ck.choice(value, fld, self.choices)
        if self.kind == "integer":
            return ck.integer(value, fld, None if self.low is None else int(self.low))
        if self.kind == "file":
            if not isinstance(value, str) or not value:
                raise ck.fail(fld, f"must be a file name (a string), got {brief(value)}")
            return value
        if self.kind == "numbers":
            if isinstance(value, str | bytes) or not isinstance(value, list | tuple) \
                    or not value:
                raise ck.fail(fld, f"must be a non-empty list of numbers, got {brief(value)}")
            return tuple(sorted(ck.number(x, f"{fld}[{i}]", positive=True)
                                for i, x in enumerate(value)))
        zero = self.low == 0.0
        return ck.number(value, fld, positive=zero and self.open_low,
                         nonneg=zero and not self.open_low, below=self.below,
                         scale=scale if self.angle else 1.0)

    def argparse_type(self, option: str) -> Any:
        """The ``type=`` of a command-line option for this field (its messages the
        same as a file's, without the file)."""

        def parse(text: str) -> Any:
            try:
                value = float(text) if self.kind == "number" else text
            except ValueError:
                raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
            try:
                return self.check(Checker(""), value, option)
            except ScenarioError as exc:
                raise argparse.ArgumentTypeError(str(exc).split(": ", 1)[-1]) from None

        parse.__doc__ = f"``{option}`` checked as the planner option ({self.help})."
        return parse


#: The planner's options (``[planner]`` of a scenario, :class:`PlannerOptions`), in order.
PLANNER_FIELDS: dict[str, Field] = {
    "fk": Field("choice", "neural", ("neural", "network", "exact"),
                help="the forward kinematics used for planning"),
    "model": Field("choice", "best", ("best", "levenberg-marquardt", "paper"),
                   help="the shipped network for fk = neural or network"),
    "min_kci": Field("number", None, low=0.0, below=1.0, optional=True,
                     help="the least KCI kept along the motion"),
    "clearance": Field("number", 0.0, low=0.0, angle=True,
                       help="the margin kept from every ball (an angle)"),
    "distance": Field("choice", "euler", ("euler", "geodesic"),
                      help="the metric of the balls"),
    "objective": Field("choice", "length", ("length", "three-segment"),
                       help="what a detour minimises"),
    "scaling": Field("choice", "paper", ("paper", "absolute"),
                     help="the scaling of the detour weights"),
    "rate": Field("number", 100.0, low=0.0, open_low=True,
                  help="the planning sample rate (Hz)"),
    "max_weight": Field("number", None, low=0.0, open_low=True, optional=True,
                        help="the bound on the detour weights"),
    "amplitudes": Field("numbers", None, optional=True,
                        help="the detour amplitudes L tried in turn"),
    "kci_length_tolerance": Field("number", 0.10, low=0.0,
                                  help="the path length a KCI preference may add"),
    "max_iterations": Field("integer", 12, low=1, help="SQP iterations per window"),
    "max_backtracks": Field("integer", 16, low=0, help="window backtracks"),
    "model_file": Field("file", None, optional=True,
                        help="a model file (NeuralFK.save) instead of the shipped networks"),
    "interference_clearance": Field("number", 0.0, low=0.0,
                                    help="the least interference distance kept (length)"),
    "profile": Field("choice", "4-5-6-7", ("4-5-6-7", "time-optimal"),
                     help="the base motion: the paper's 4-5-6-7 polynomial (C3) or the "
                          "jerk-limited time-optimal one within [limits] (ruckig's, C2)"),
}

#: The choices of the planner's string options.
CHOICES: dict[str, tuple[str, ...]] = {k: f.choices for k, f in PLANNER_FIELDS.items()
                                       if f.kind == "choice"}


@dataclass(frozen=True)
class PlannerOptions:
    """Options of the planner (see ``docs/method.md`` for each; :data:`PLANNER_FIELDS`
    states their kinds and bounds)."""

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
    #: the base motion: "4-5-6-7" (Eq. 9) or "time-optimal" (ruckig's, needs the limits)
    profile: ProfileChoice = "4-5-6-7"

    def __post_init__(self) -> None:
        ck = Checker("")
        for name, fld in PLANNER_FIELDS.items():
            object.__setattr__(self, name, fld.check(ck, getattr(self, name),
                                                     f"planner.{name}"))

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
