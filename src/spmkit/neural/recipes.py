"""The training recipes of spmkit's networks, and the training of networks for any robot.

:data:`RECIPES` are the recipes of the shipped models (:mod:`spmkit.neural.defaults`
rebuilds those); :meth:`NeuralFK.train <spmkit.neural.fk.NeuralFK.train>` trains them for
any robot through :func:`check_train_arguments` and :func:`train_networks`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import InvalidInputError
from ..robots.base import SphericalManipulator
from ..rotations import wrap_angle
from .dataset import Workspace, default_workspace
from .evaluation import accuracy

__all__ = ["GRID_POINTS", "N_EVALUATION", "RECIPES", "check_train_arguments",
           "fresh_accuracy", "histories_metadata", "train_networks"]

#: Training recipes of the shipped models (all on the default workspace, shared across modes).
RECIPES: dict[str, dict[str, Any]] = {
    "paper": {"trainer": "paper", "hidden": (20, 7), "features": "angles", "n": 3000,
              "max_epochs": 2_000_000, "precision": "float32",
              "description": "the paper: cascade-forward 3-20-7-3, tansig/purelin, mapminmax, "
                             "traingdm lr 0.4 mc 0.95 until MSE 9.97717e-5, ~3000 poses "
                             "(float32 arithmetic, float64 weights)"},
    "levenberg-marquardt": {"trainer": "levenberg-marquardt", "hidden": (20, 7),
                            "features": "angles", "n": 6000, "symmetry": "half-turns",
                            "description": "the paper's network 3-20-7-3 trained like trainlm "
                                           "on 6000 poses folded by the half-turn symmetry"},
    "best": {"trainer": "levenberg-marquardt", "hidden": (15, 8), "features": "sincos2",
             "outputs": "atan2", "n": 6000, "symmetry": "half-turns", "max_fail": 20,
             "max_epochs": 250, "min_grad": 0.0,
             "description": "cascade-forward with a fixed input layer of sines, cosines and "
                            "their degree-2 products and a fixed atan2 output layer (two "
                            "purelin units per angle), 3-(24)-15-8-(6)-3, Levenberg-Marquardt, "
                            "6000 poses folded by the half-turn symmetry"},
}

N_EVALUATION = 20_000  # fresh poses per working mode for the reported accuracy
#: Points per axis of the regular grid of the workspace (its faces included: 5.8 % of
#: the 101^3 points lie on the box boundary, where the error is largest).
GRID_POINTS = 101


def _downsample(values: list[float], points: int = 1000) -> dict[str, list[float]]:
    if not values:
        return {"epoch": [], "mse": []}
    idx = np.unique(np.linspace(0, len(values) - 1, min(points, len(values))).astype(int))
    return {"epoch": (idx + 1).tolist(), "mse": [float(values[i]) for i in idx]}


def histories_metadata(histories: dict[int, Any]) -> dict[str, Any]:
    """The training histories of a model's networks (by working mode), downsampled."""
    return {str(m): {"train": _downsample(h.train_mse), "test": _downsample(h.test_mse),
                     "stop_reason": h.stop_reason, "epochs": h.epochs}
            for m, h in histories.items()}


def check_train_arguments(robot: Any, recipe: Any, seed: Any, workspace: Any,
                          working_modes: Any, progress: Any) -> tuple[int, ...]:
    """Validate :meth:`NeuralFK.train`'s arguments before any work; the modes, sorted.

    Raises :class:`~spmkit.errors.InvalidInputError` naming the argument.
    """
    if not isinstance(robot, SphericalManipulator):
        raise InvalidInputError(f"robot must be a robot model (spmkit.robots), got "
                                f"{type(robot).__name__}")
    if not isinstance(recipe, str) or recipe not in RECIPES:
        raise InvalidInputError(f"recipe must be one of {tuple(RECIPES)}, got {recipe!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not (
            0 <= int(seed) < 2**63):
        raise InvalidInputError(f"seed must be an integer in [0, 2**63), got {seed!r}")
    if workspace is not None and not isinstance(workspace, Workspace):
        raise InvalidInputError(f"workspace must be a Workspace or None, got "
                                f"{type(workspace).__name__}")
    if isinstance(working_modes, str | bytes) or not isinstance(working_modes,
                                                                tuple | list | range):
        raise InvalidInputError(f"working_modes must be a tuple of mode numbers, got "
                                f"{working_modes!r}")
    top = robot.n_working_modes - 1
    for m in working_modes:
        if isinstance(m, bool | np.bool_) or not isinstance(m, int | np.integer) or not (
                0 <= int(m) <= top):
            raise InvalidInputError(f"working_modes must be integers in 0..{top}, got {m!r}")
    if not len(working_modes):
        raise InvalidInputError("working_modes is empty: give at least one mode")
    if progress is not None and not callable(progress):
        raise InvalidInputError(f"progress must be a callable(epoch, mse) or None, got "
                                f"{progress!r}")
    return tuple(sorted({int(m) for m in working_modes}))


def train_networks(robot: Any, recipe: str, seed: int, workspace: Workspace | None,
                   modes: tuple[int, ...], progress: Callable[[int, float], None] | None
                   ) -> tuple[dict[int, Any], Workspace, dict[str, Any], dict[int, Any]]:
    """The networks of :meth:`NeuralFK.train <spmkit.neural.fk.NeuralFK.train>` (arguments
    checked by :func:`check_train_arguments`), one per working mode of ``modes``: IK data on
    the workspace, the mode's chart centred on the workspace's centre, the recipe's
    training.  Returns the networks and the chart offsets by mode, the workspace and the
    model's metadata."""
    from .training import train_network  # JAX, only when training

    params = dict(RECIPES[recipe])
    description = params.pop("description")
    n = params.pop("n")
    params.pop("symmetry", None)  # the Agile Eye's half-turn fold: not for any robot
    ws = workspace or default_workspace(robot, modes, seed=seed)
    rng = np.random.default_rng(seed)
    centre = 0.5 * (np.asarray(ws.lower) + np.asarray(ws.upper))
    nets, histories, offsets = {}, {}, {}
    t0 = time.perf_counter()
    for m in modes:
        euler = ws.sample(int(n * 4 // 3), rng)
        theta = robot.ik(euler, m, on_invalid="nan")
        good = np.isfinite(theta).all(-1)
        if good.mean() < 0.9:
            raise InvalidInputError(f"only {100 * good.mean():.0f} % of the workspace is "
                                    f"reachable in working mode {m}: give a smaller workspace")
        euler, theta = euler[good], theta[good]
        offsets[m] = robot.ik(centre, m)
        chart = wrap_angle(theta - offsets[m])
        cut = int(0.75 * len(euler))
        net, hist = train_network(chart[:cut], euler[:cut], test=(chart[cut:], euler[cut:]),
                                  seed=seed + m, progress=progress, **params)
        nets[m], histories[m] = net, hist
    meta: dict[str, Any] = {
        "kind": recipe,
        "recipe": {**params, "n": n, "description": description},
        "dataset": {"n": n, "seed": seed, "working_modes": list(modes)},
        "shared_across_modes": False, "training_seconds": round(time.perf_counter() - t0, 2),
        "history": histories_metadata(histories),
    }
    return nets, ws, meta, offsets


def fresh_accuracy(model: Any, seed: int, modes: tuple[int, ...]) -> dict[str, Any]:
    """The accuracy of a trained model on :data:`N_EVALUATION` fresh poses of its workspace
    (seed ``seed + 10000``), without and with the Newton refinement, per mode."""
    fresh = model.workspace.sample(N_EVALUATION, np.random.default_rng(seed + 10_000))
    return {"poses": f"{N_EVALUATION} fresh uniform poses of the workspace (seed "
                     f"{seed + 10_000})",
            "network": {str(m): accuracy(model, fresh, m) for m in modes},
            "refined": {str(m): accuracy(model, fresh, m, refine=True) for m in modes}}
