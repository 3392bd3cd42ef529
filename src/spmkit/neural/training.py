"""Training of the forward-kinematics networks with JAX (the optional ``train`` extra).

Trainers
--------
``"paper"``
    Batch gradient descent with momentum exactly as MATLAB ``traingdm``:
    ``dX = mc dX_prev - lr (1 - mc) dperf/dX``, ``X <- X + dX`` with the paper's
    ``lr = 0.4, mc = 0.95``, stopping at the MSE goal 9.97717e-5 (the paper's
    final training performance) or at ``max_epochs``.  It can run in float32
    (``precision="float32"``, about 2.5x faster an epoch; it then aims 1e-4 below
    the goal and the float64 MSE of the result is checked against the goal).
    The loss is summed over two halves of the batch, which XLA evaluates
    concurrently, and the layers run batch-last; the test MSE is evaluated
    every :data:`TEST_EVERY` epochs.
``"levenberg-marquardt"``
    Like MATLAB ``trainlm``: ``(J^T J + mu I) dX = -J^T e`` with adaptive ``mu``
    (start 1e-3, x0.1 on success, x10 on failure, stop above 1e10), early
    stopping when the validation error has not improved for ``max_fail = 6``
    epochs (the best-validation weights are kept), ``min_grad = 1e-7``.
    Per-sample Jacobians come from JAX in blocks; ``J^T J`` and ``J^T e`` are
    formed by NumPy's BLAS.

Performance (``perf``) is the mean squared error over all outputs in the
targets' units (rad^2), as MATLAB computes it with output ``mapminmax``
(``normalization = 'none'``).  Gradients and Jacobians come from JAX; nothing
is hand-differentiated.  Weights are initialised from the seed (Glorot, or
MATLAB's Nguyen-Widrow with ``init="nguyen-widrow"``); a run is reproducible
for a given seed on a given platform, and the weights are float64.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidInputError
from .network import (
    OUTPUTS,
    Architecture,
    CascadeNetwork,
    Features,
    Outputs,
    forward,
    input_features,
    layer_inputs,
    mapminmax,
    output_layer,
)

__all__ = ["PAPER_GOAL", "TEST_EVERY", "TrainingHistory", "gdm_step", "init_params",
           "train_network"]

Array = NDArray[np.float64]
Trainer = Literal["paper", "levenberg-marquardt"]
Init = Literal["glorot", "nguyen-widrow"]
Precision = Literal["float64", "float32"]

#: The paper's final training MSE, used as the goal of the ``"paper"`` trainer.
PAPER_GOAL = 9.97717e-5
#: LM forms ``J^T J`` from per-sample Jacobian blocks of at most this size.
JACOBIAN_BLOCK_BYTES = 64 << 20
#: The ``"paper"`` trainer evaluates the test MSE every this many epochs (held in between).
TEST_EVERY = 10


def jax_x64() -> Any:
    """The ``jax`` module with 64-bit floats enabled (an ImportError naming the extra
    without JAX)."""
    try:
        import jax
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("training needs JAX: pip install 'spmkit[train]'") from exc
    jax.config.update("jax_enable_x64", True)
    return jax


@dataclass
class TrainingHistory:
    """Per-epoch performance (MSE, rad^2) and why training stopped."""

    train_mse: list[float] = field(default_factory=list)
    test_mse: list[float] = field(default_factory=list)
    validation_mse: list[float] = field(default_factory=list)
    stop_reason: str = ""
    wall_time: float = 0.0

    @property
    def epochs(self) -> int:
        """Number of epochs trained."""
        return len(self.train_mse)


def gdm_step(params: Any, velocity: Any, grad: Any, lr: float, mc: float) -> tuple[Any, Any]:
    """One ``traingdm`` update on matching pytrees: returns (new params, new dX)."""
    jax = jax_x64()
    dx = jax.tree_util.tree_map(lambda v, g: mc * v - lr * (1.0 - mc) * g, velocity, grad)
    return jax.tree_util.tree_map(lambda p, d: p + d, params, dx), dx


def init_params(layer_sizes: tuple[int, ...], architecture: Architecture, seed: int,
                method: Init = "glorot") -> list[tuple[Array, Array]]:
    """Initial weights ``[(W, b), ...]`` for :func:`~spmkit.neural.network.forward`.

    Parameters
    ----------
    layer_sizes : tuple of int
        Input, hidden..., output sizes.
    architecture : {"cascade", "feedforward"}
    seed : int
        Seed of the random numbers (the result is reproducible).
    method : {"glorot", "nguyen-widrow"}
        ``"glorot"``: uniform in +-sqrt(6 / (fan_in + fan_out)), zero biases.
        ``"nguyen-widrow"``: MATLAB ``initnw`` (``calcnw``) for inputs in
        [-1, 1]: a tansig layer of S units reading R inputs gets rows of norm
        ``0.7 S^(1/R)`` in random directions and biases spread evenly over
        ``+-0.7 S^(1/R)`` (sign of the first weight), both scaled by 2 for
        tansig's active input range [-2, 2]; the purelin output layer gets
        uniform [-1, 1] weights and biases (``rands``).
    """
    if method not in ("glorot", "nguyen-widrow"):
        raise InvalidInputError(f"init must be 'glorot' or 'nguyen-widrow', got {method!r}")
    rng = np.random.default_rng(seed)
    params = []
    sources = layer_inputs(layer_sizes, architecture)
    for k, src in enumerate(sources):
        fan_in, fan_out = sum(layer_sizes[s] for s in src), layer_sizes[k + 1]
        if method == "glorot":
            lim = np.sqrt(6.0 / (fan_in + fan_out))
            params.append((rng.uniform(-lim, lim, (fan_out, fan_in)), np.zeros(fan_out)))
        elif k == len(sources) - 1:  # purelin: rands
            params.append((rng.uniform(-1, 1, (fan_out, fan_in)), rng.uniform(-1, 1, fan_out)))
        else:
            magnitude = 0.7 * fan_out ** (1.0 / fan_in)
            direction = rng.uniform(-1, 1, (fan_out, fan_in))
            w = magnitude * direction / np.linalg.norm(direction, axis=1, keepdims=True)
            b = (magnitude * np.linspace(-1, 1, fan_out) * np.sign(w[:, 0]) if fan_out > 1
                 else np.zeros(1))
            params.append((2.0 * w, 2.0 * b))
    return params


def train_network(
    inputs: Array, targets: Array, *, trainer: Trainer = "levenberg-marquardt",
    hidden: tuple[int, ...] = (20, 7), architecture: Architecture = "cascade",
    features: Features = "angles", outputs: Outputs = "linear", seed: int = 0,
    test: tuple[Array, Array] | None = None, max_epochs: int | None = None,
    goal: float | None = None, lr: float = 0.4, mc: float = 0.95,
    validation_fraction: float = 0.15, max_fail: int = 6, min_grad: float = 1e-7,
    init: Init = "glorot", precision: Precision = "float64",
    progress: Callable[[int, float], None] | None = None,
) -> tuple[CascadeNetwork, TrainingHistory]:
    """Train a network mapping ``inputs`` (n, d_in) to ``targets`` (n, d_out).

    Parameters
    ----------
    trainer : {"paper", "levenberg-marquardt"}
    hidden : tuple of int
        Hidden layer sizes (the paper's network: (20, 7)).
    architecture : {"cascade", "feedforward"}
    features : {"angles", "sincos", "sincos2"}
        Fixed input layer (see :mod:`spmkit.neural.network`).
    outputs : {"linear", "atan2"}
        Fixed output layer; with ``"atan2"`` the targets are angles and the
        error is their wrapped difference.
    seed : int
        Seed of the initial weights and of the validation split.
    test : (inputs, targets), optional
        Held-out data whose MSE is recorded every epoch (not used to train).
    max_epochs : int, optional
        Default 200000 for "paper", 1000 for "levenberg-marquardt".
    goal : float, optional
        MSE goal; default :data:`PAPER_GOAL` for "paper", 0 for LM.
    lr, mc : float
        ``traingdm`` learning rate and momentum constant.
    validation_fraction, max_fail : float, int
        LM early stopping: share of ``inputs`` held out for validation, and
        how many epochs without improvement end training.
    min_grad : float
        LM stops when the largest gradient component of the MSE falls below it
        (``trainlm``'s default 1e-7; 0 never stops there, for MSEs far below 1e-7).
    init : {"glorot", "nguyen-widrow"}
        Initial weights (:func:`init_params`; MATLAB's ``newcf`` uses Nguyen-Widrow).
    precision : {"float64", "float32"}
        Arithmetic of the ``"paper"`` trainer.  float32 runs an epoch about
        2.5x as fast; the final weights are float64 either way and the
        reported final MSE is recomputed in float64.  LM always runs in float64.
    progress : callable(epoch, mse), optional
        Called as training advances.

    Returns
    -------
    network, history : CascadeNetwork, TrainingHistory
    """
    jax, x, y = jax_x64(), np.asarray(inputs, np.float64), np.asarray(targets, np.float64)
    _check_training(x, y, trainer, outputs, precision)
    fx = input_features(x, features)
    sizes = (fx.shape[1], *(int(h) for h in hidden), y.shape[1] * (2 if outputs == "atan2" else 1))
    params0 = _initial_params(sizes, architecture, seed, init, outputs)
    losses = _Losses(jax.numpy, np.stack([fx.min(0), fx.max(0)]),
                     np.stack([y.min(0), y.max(0)]), features, sizes, architecture, outputs)
    error, mse = losses(jax.numpy.float64)
    t0 = time.perf_counter()
    if trainer == "paper":
        goal = PAPER_GOAL if goal is None else goal
        params, hist = _train_paper(jax, losses, params0, x, y, test, max_epochs or 200_000,
                                    goal, lr, mc, precision, progress)
        info = {"trainer": "paper (traingdm)", "lr": lr, "mc": mc, "precision": precision}
    else:
        params, hist = _train_lm(jax, error, mse, params0, x, y, test, max_epochs or 1000,
                                 0.0 if goal is None else goal, validation_fraction, max_fail,
                                 min_grad, seed, progress)
        info = {"trainer": "levenberg-marquardt (trainlm)", "max_fail": max_fail,
                "min_grad": min_grad}
    hist.wall_time = time.perf_counter() - t0
    info.update({"seed": seed, "init": init, "epochs": hist.epochs,
                 "stop_reason": hist.stop_reason, "final_train_mse": float(mse(params, x, y)),
                 "train_seconds": round(hist.wall_time, 3), "n_train": len(x)})
    net = CascadeNetwork(sizes, [(np.asarray(w), np.asarray(b)) for w, b in params],
                         losses.in_range, losses.out_range, architecture, info, features,
                         outputs)
    return net, hist


def _initial_params(sizes: tuple[int, ...], architecture: str, seed: int, init: str,
                    outputs: str) -> list[tuple[Array, Array]]:
    """:func:`init_params`, with an ``"atan2"`` output layer started near angle 0."""
    params0 = init_params(sizes, architecture, seed, init)
    if outputs == "atan2":
        # start every angle near 0 and away from atan2's singular point (0, 0): the
        # pairs (a, b) begin near (0, 1)
        w_last, b_last = params0[-1]
        b_last[1::2] = 1.0
        params0[-1] = (0.1 * w_last, b_last)
    return params0


def _check_training(x: Array, y: Array, trainer: str, outputs: str, precision: str) -> None:
    """The arguments of :func:`train_network` checked before any work (typed errors)."""
    if x.ndim != 2 or y.ndim != 2 or len(x) != len(y) or len(x) < 4:
        raise InvalidInputError(f"inputs {x.shape} and targets {y.shape} must be (n, d), n >= 4")
    if trainer not in ("paper", "levenberg-marquardt"):
        raise InvalidInputError(
            f"trainer must be 'paper' or 'levenberg-marquardt', got {trainer!r}")
    if outputs not in OUTPUTS:
        raise InvalidInputError(f"outputs must be 'linear' or 'atan2', got {outputs!r}")
    if precision not in ("float64", "float32"):
        raise InvalidInputError(f"precision must be 'float64' or 'float32', got {precision!r}")
    if precision == "float32" and trainer != "paper":
        raise InvalidInputError("precision='float32' is for the 'paper' trainer; LM needs float64")


@dataclass(frozen=True)
class _Losses:
    """The training losses of a network: ``losses(dtype, batch_last)`` gives ``error``
    (n, d_out) and ``mse`` in arithmetic ``dtype`` (batch-last layers)."""

    jnp: Any
    in_range: Array
    out_range: Array
    features: str
    sizes: tuple[int, ...]
    architecture: str
    outputs: str

    def __call__(self, dtype: Any, batch_last: bool = False) -> tuple[Any, Any]:
        jnp, outputs = self.jnp, self.outputs
        lo, hi = (jnp.asarray(a, dtype) for a in self.in_range)
        target_range = jnp.asarray(self.out_range, dtype)

        def error(params: Any, xr: Any, yr: Any) -> Any:
            xs = mapminmax(input_features(xr, self.features, jnp), lo, hi)
            ys = (forward(params, xs.T, self.sizes, self.architecture, jnp, batch_last=True).T
                  if batch_last else forward(params, xs, self.sizes, self.architecture, jnp))
            e = output_layer(ys, outputs, target_range, jnp) - yr
            return e if outputs == "linear" else jnp.mod(e + jnp.pi, 2 * jnp.pi) - jnp.pi

        def mse(params: Any, xr: Any, yr: Any) -> Any:
            return jnp.mean(error(params, xr, yr) ** 2)

        return error, mse


def _train_paper(jax: Any, losses: _Losses, params0: Any, x: Array, y: Array,
                 test: tuple[Array, Array] | None, max_epochs: int, goal: float, lr: float,
                 mc: float, precision: str, progress: Any) -> tuple[Any, TrainingHistory]:
    """The ``"paper"`` trainer (``traingdm``) in ``precision``; float64 weights."""
    jnp = jax.numpy
    dtype = np.float32 if precision == "float32" else np.float64
    cast = (lambda a: np.asarray(a, dtype))  # noqa: E731
    test_cast = (cast(test[0]), cast(test[1])) if test is not None else None
    # float32 sums carry ~1e-6 relative error: aim 1e-4 below the goal, so the
    # float64 MSE of the result meets it too (checked below)
    params, hist = _train_gdm(jax, losses(dtype, batch_last=True)[0],
                              jax.tree_util.tree_map(cast, params0), cast(x), cast(y),
                              test_cast, max_epochs,
                              goal * (1 - 1e-4) if dtype == np.float32 else goal,
                              lr, mc, progress)
    params = jax.tree_util.tree_map(lambda a: jnp.asarray(a, jnp.float64), params)
    if hist.stop_reason == "goal" and float(losses(jnp.float64)[1](params, x, y)) > goal:
        hist.stop_reason = "goal in float32 only"
    return params, hist


def _train_gdm(jax: Any, error: Any, params0: Any, x: Array, y: Array,
               test: tuple[Array, Array] | None, max_epochs: int, goal: float, lr: float,
               mc: float, progress: Any) -> tuple[Any, TrainingHistory]:
    jnp, lax = jax.numpy, jax.lax
    xt, yt = (test if test is not None else (x[:1], y[:1]))

    def mse(params: Any, xr: Any, yr: Any) -> Any:
        # the same mean as one batch, summed over halves: XLA runs the independent
        # halves concurrently (1.4x faster an epoch on 2 cores)
        cut = len(xr) // 2
        parts = [(xr[:cut], yr[:cut]), (xr[cut:], yr[cut:])] if cut else [(xr, yr)]
        return sum(jnp.sum(error(params, a, b) ** 2) for a, b in parts) / yr.size

    value_and_grad = jax.value_and_grad(mse)
    chunk = 2000

    @jax.jit
    def run(params: Any, vel: Any, epoch0: Any, limit: Any) -> Any:
        hist = jnp.full((chunk, 2), jnp.nan)

        def cond(c: Any) -> Any:
            _, _, e, loss, _ = c
            return (e < limit) & (loss > goal)

        def body(c: Any) -> Any:
            p, v, e, _, h = c
            loss, g = value_and_grad(p, x, y)
            # the test MSE every TEST_EVERY epochs, held in between (13 % of an epoch)
            i = e - epoch0
            held = h[jnp.maximum(i - 1, 0), 1]
            test_mse = lax.cond((e % TEST_EVERY == 0) | (i == 0),
                                lambda: mse(p, xt, yt).astype(held.dtype), lambda: held)
            h = h.at[i].set(jnp.array([loss, test_mse]))
            # traingdm: dX = mc dX_prev - lr (1 - mc) grad; but stop before stepping
            # once the goal is met, so the returned weights have that performance
            done = loss <= goal
            p2, v2 = gdm_step(p, v, g, lr, mc)
            p = jax.tree_util.tree_map(lambda a, b: jnp.where(done, a, b), p, p2)
            v = jax.tree_util.tree_map(lambda a, b: jnp.where(done, a, b), v, v2)
            return p, v, e + 1, loss, h

        return lax.while_loop(cond, body, (params, vel, epoch0, jnp.inf, hist))

    params = jax.tree_util.tree_map(jnp.asarray, params0)
    vel = jax.tree_util.tree_map(jnp.zeros_like, params)
    hist = TrainingHistory()
    epoch, loss = 0, np.inf
    while epoch < max_epochs and loss > goal:
        limit = min(epoch + chunk, max_epochs)
        params, vel, e, _, h = run(params, vel, epoch, limit)
        n = int(e) - epoch  # epochs run in this chunk
        h = np.asarray(h[:n])
        hist.train_mse += h[:, 0].tolist()
        if test is not None:
            hist.test_mse += h[:, 1].tolist()
        epoch, loss = int(e), float(h[-1, 0]) if n else np.inf
        if progress:
            progress(epoch, loss)
    hist.stop_reason = "goal" if loss <= goal else "max_epochs"
    return params, hist


def _train_lm(jax: Any, error: Any, mse: Any, params0: Any, x: Array, y: Array,
              test: tuple[Array, Array] | None, max_epochs: int, goal: float,
              validation_fraction: float, max_fail: int, min_grad: float, seed: int,
              progress: Any) -> tuple[Any, TrainingHistory]:
    from jax.flatten_util import ravel_pytree

    jnp = jax.numpy
    rng = np.random.default_rng(seed + 1)
    perm = rng.permutation(len(x))
    n_val = round(validation_fraction * len(x)) if validation_fraction > 0 else 0
    val_idx, tr_idx = perm[:n_val], perm[n_val:]
    xtr, ytr, xv, yv = x[tr_idx], y[tr_idx], x[val_idx], y[val_idx]
    flat0, unravel = ravel_pytree(jax.tree_util.tree_map(jnp.asarray, params0))

    linearize = _linearizer(jax, error, unravel, flat0.size, xtr, ytr)

    @jax.jit
    def train_loss(flat: Any) -> Any:
        return jnp.mean(error(unravel(flat), xtr, ytr).ravel() ** 2)

    @jax.jit
    def losses(flat: Any) -> Any:
        p = unravel(flat)
        out = [mse(p, xtr, ytr), mse(p, xv, yv) if n_val else jnp.nan]
        out.append(mse(p, *test) if test is not None else jnp.nan)
        return jnp.stack(out)

    hist = TrainingHistory()
    flat, mu = flat0, 1e-3
    best_val, best_flat, fails = np.inf, flat, 0
    hist.stop_reason = "max_epochs"
    for epoch in range(max_epochs):
        r, jtj, jtr = linearize(flat)
        loss = float(np.mean(r**2))
        if np.max(np.abs(jtr)) * 2 / len(r) < min_grad:
            hist.stop_reason = "min_grad"
            break
        flat, mu, improved = _lm_step(flat, mu, loss, jtj, jtr, train_loss)
        if not improved:
            hist.stop_reason = "mu_max"
            break
        tr_mse, val_mse, test_mse = (float(v) for v in losses(flat))
        hist.train_mse.append(tr_mse)
        hist.validation_mse.append(val_mse)
        if test is not None:
            hist.test_mse.append(test_mse)
        if progress:
            progress(epoch + 1, tr_mse)
        if n_val:
            if val_mse < best_val:
                best_val, best_flat, fails = val_mse, flat, 0
            else:
                fails += 1
                if fails >= max_fail:
                    hist.stop_reason = "validation"
                    break
        else:
            best_flat = flat
        if tr_mse <= goal:
            hist.stop_reason = "goal"
            break
    return unravel(best_flat if n_val else flat), hist


def _linearizer(jax: Any, error: Any, unravel: Any, n_params: int, xtr: Array,
                ytr: Array) -> Any:
    """``linearize(flat)`` -> the residuals (m,), ``J^T J`` and ``J^T r`` of the training
    set at the flat parameters."""

    def one(flat: Any, xi: Any, yi: Any) -> Any:
        return error(unravel(flat), xi[None], yi[None])[0]

    # per-sample Jacobians by reverse mode (3 outputs each), vectorised over samples:
    # ~20x faster than forward mode over all parameters
    sample_jacobians = jax.vmap(jax.jacrev(one), in_axes=(None, 0, 0))

    @jax.jit
    def block_jacobian(flat: Any, xb: Any, yb: Any) -> Any:
        r = error(unravel(flat), xb, yb)  # (n, d_out)
        return r.ravel(), sample_jacobians(flat, xb, yb).reshape(r.size, -1)

    # J^T J by BLAS (NumPy's matmul is 2x faster than XLA's einsum here), from
    # Jacobian blocks of <= 64 MB (at most two block shapes, so two compilations)
    n_blocks = max(1, -(-ytr.size * n_params * 8 // JACOBIAN_BLOCK_BYTES))
    blocks = list(zip(np.array_split(xtr, n_blocks), np.array_split(ytr, n_blocks),
                      strict=True))

    def linearize(flat: Any) -> tuple[Array, Array, Array]:
        r_all, jtj, jtr = [], 0.0, 0.0
        for xb, yb in blocks:
            r, jac = (np.asarray(a) for a in block_jacobian(flat, xb, yb))
            jtj, jtr = jtj + jac.T @ jac, jtr + jac.T @ r
            r_all.append(r)
        return np.concatenate(r_all), jtj, jtr

    return linearize


def _lm_step(flat: Any, mu: float, loss: float, jtj: Array, jtr: Array,
             train_loss: Any) -> tuple[Any, float, bool]:
    """One Levenberg-Marquardt step: the damping raised tenfold until the loss falls
    (then lowered tenfold), up to 1e10; (parameters, damping, whether it fell)."""
    while mu <= 1e10:
        step = np.linalg.solve(jtj + mu * np.eye(len(jtj)), -jtr)
        cand = flat + step
        if float(train_loss(cand)) < loss:
            return cand, max(mu * 0.1, 1e-20), True
        mu *= 10.0
    return flat, mu, False
