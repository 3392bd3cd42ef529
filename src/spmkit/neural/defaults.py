"""Recipes of the shipped networks, and the training run that reproduces them.

``spmkit train --trainer KIND --seed 0`` (or :func:`train_default`) rebuilds
``spmkit/neural/models/KIND.npz`` bit for bit on the same platform.  Each model
records its recipe, its training history (downsampled) and its accuracy on
fresh poses (not the training set) for every working mode.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..robots import AgileEye
from .dataset import Workspace, default_workspace, make_dataset
from .evaluation import accuracy, error_vs_singularity
from .fk import NeuralFK, mode_chart
from .symmetry import fold_data

__all__ = ["RECIPES", "evaluate_default", "train_default", "train_for"]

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


def _histories(histories: dict[int, Any]) -> dict[str, Any]:
    """The training histories of a model's networks (by working mode), downsampled."""
    return {str(m): {"train": _downsample(h.train_mse), "test": _downsample(h.test_mse),
                     "stop_reason": h.stop_reason, "epochs": h.epochs}
            for m, h in histories.items()}


def train_default(kind: str, seed: int = 0, *, shared: bool = True,
                  progress: Callable[[int, float], None] | None = None,
                  evaluate: bool = True, max_epochs: int | None = None) -> NeuralFK:
    """Train the shipped model ``kind`` ("paper", "levenberg-marquardt" or "best").

    Parameters
    ----------
    kind : str
        A key of :data:`RECIPES`.
    seed : int
        Seed of the data set, the weights and the split.
    shared : bool
        Train one network on working mode 0 and share it by the mode symmetry
        (default), or one network per working mode (8 trainings, as the paper).
    progress : callable(epoch, mse), optional
    evaluate : bool
        Measure the accuracy on fresh poses and store it in the metadata.
    max_epochs : int, optional
        Stop after this many epochs (the recipe's by default): the first epochs of a
        shipped model's training, reproduced quickly (its metadata holds its history).
    """
    from .training import train_network  # JAX, only when training

    recipe = dict(RECIPES[kind])
    description = recipe.pop("description")
    n = recipe.pop("n")
    symmetry = recipe.pop("symmetry", "none")
    if max_epochs is not None:
        recipe["max_epochs"] = int(max_epochs)
    robot = AgileEye()
    workspace = Workspace.box()
    data = make_dataset(robot, n, workspace, seed=seed)
    t0 = time.perf_counter()
    nets, histories = {}, {}
    for m in ([0] if shared else range(8)):
        x, y = data.split(m, "train")
        xt, yt = data.split(m, "test")
        x, xt = mode_chart(x, m), mode_chart(xt, m)
        if symmetry == "half-turns":
            (x, y), (xt, yt) = fold_data(x, y), fold_data(xt, yt)
        net, hist = train_network(x, y, test=(xt, yt), seed=seed + m, progress=progress,
                                  **recipe)
        nets[m], histories[m] = net, hist
    if shared:
        nets = dict.fromkeys(range(8), nets[0])
    meta: dict[str, Any] = {
        "kind": kind,
        "recipe": {**recipe, "n": n, "symmetry": symmetry, "description": description},
        "dataset": {"n": n, "seed": seed, "n_train": len(data.train), "n_test": len(data.test)},
        "shared_across_modes": shared, "training_seconds": round(time.perf_counter() - t0, 2),
        "history": _histories(histories),
    }
    model = NeuralFK(robot, nets, workspace, meta, symmetry)
    if evaluate:
        model.metadata["accuracy"] = evaluate_default(model, seed)
    return model


def evaluate_default(model: NeuralFK, seed: int = 0) -> dict[str, Any]:
    """The accuracy report stored with a shipped model (fresh poses from ``seed + 10000``)."""
    workspace = model.workspace
    fresh = workspace.sample(N_EVALUATION, np.random.default_rng(seed + 10_000))
    return {
        "poses": f"{N_EVALUATION} fresh uniform poses of the workspace (seed {seed + 10_000})",
        "network": {str(m): accuracy(model, fresh, m) for m in range(8)},
        "refined": {str(m): accuracy(model, fresh, m, refine=True) for m in range(8)},
        "vs_distance_to_singularity": error_vs_singularity(model, fresh, 0),
        "grid_points": f"regular {GRID_POINTS}^3 grid of the workspace, faces included",
        "grid": accuracy(model, workspace.grid(GRID_POINTS), 0),
    }


def check_train_arguments(robot: Any, recipe: Any, seed: Any, workspace: Any,
                          working_modes: Any, progress: Any) -> tuple[int, ...]:
    """Validate :meth:`NeuralFK.train`'s arguments before any work; the modes, sorted.

    Raises :class:`~spmkit.errors.InvalidInputError` naming the argument.
    """
    from ..errors import InvalidInputError
    from ..robots.base import SphericalManipulator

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


def train_for(robot: Any, recipe: str = "best", seed: int = 0,
              workspace: Workspace | None = None, working_modes: tuple[int, ...] = (0,),
              progress: Callable[[int, float], None] | None = None,
              evaluate: bool = True) -> NeuralFK:
    """Networks for any robot, one per working mode in ``working_modes`` (see
    :meth:`NeuralFK.train`): IK data on the workspace, the mode's chart centred on
    the workspace's centre, the recipe's training, accuracy on fresh poses."""
    from ..errors import InvalidInputError
    from ..rotations import wrap_angle
    from .training import train_network  # JAX, only when training

    modes = check_train_arguments(robot, recipe, seed, workspace, working_modes, progress)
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
        "history": _histories(histories),
    }
    model = NeuralFK(robot, nets, ws, meta, "none", offsets)
    if evaluate:
        fresh = ws.sample(N_EVALUATION, np.random.default_rng(seed + 10_000))
        model.metadata["accuracy"] = {
            "poses": f"{N_EVALUATION} fresh uniform poses of the workspace (seed "
                     f"{seed + 10_000})",
            "network": {str(m): accuracy(model, fresh, m) for m in modes},
            "refined": {str(m): accuracy(model, fresh, m, refine=True) for m in modes}}
    return model
