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
from . import recipes
from .dataset import Workspace, make_dataset
from .evaluation import accuracy, error_vs_singularity
from .fk import NeuralFK, mode_chart
from .recipes import RECIPES, histories_metadata
from .symmetry import fold_data

__all__ = ["evaluate_default", "train_default"]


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
        "history": histories_metadata(histories),
    }
    model = NeuralFK(robot, nets, workspace, meta, symmetry)
    if evaluate:
        model.metadata["accuracy"] = evaluate_default(model, seed)
    return model


def evaluate_default(model: NeuralFK, seed: int = 0) -> dict[str, Any]:
    """The accuracy report stored with a shipped model (fresh poses from ``seed + 10000``)."""
    workspace = model.workspace
    n = recipes.N_EVALUATION
    fresh = workspace.sample(n, np.random.default_rng(seed + 10_000))
    return {
        "poses": f"{n} fresh uniform poses of the workspace (seed {seed + 10_000})",
        "network": {str(m): accuracy(model, fresh, m) for m in range(8)},
        "refined": {str(m): accuracy(model, fresh, m, refine=True) for m in range(8)},
        "vs_distance_to_singularity": error_vs_singularity(model, fresh, 0),
        "grid_points": f"regular {recipes.GRID_POINTS}^3 grid of the workspace, faces "
                       "included",
        "grid": accuracy(model, workspace.grid(recipes.GRID_POINTS), 0),
    }
