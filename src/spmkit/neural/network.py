"""Cascade-forward (MATLAB ``newcf``) and feed-forward networks, evaluated with NumPy.

Architecture (``newcf``): the input feeds every layer and every layer feeds all
later layers, each with a bias.  Hidden layers are ``tansig`` (= tanh), the
output layer ``purelin``.  Inputs and targets are scaled to [-1, 1] with
``mapminmax`` from the training data's ranges.  ``architecture="feedforward"``
connects each layer to the previous one only.

``features="sincos"`` adds a fixed first layer ``[sin(theta), cos(theta)]``:
the exact FK is a rational function of these (tan(theta) = N / D with N, D
polynomial in the sines and cosines of the joint angles), which a small network
fits far better than the raw angles.

``features="sincos2"`` appends their degree-2 products (a functional-link
layer): with ``f = [s1, s2, s3, c1, c2, c3]`` the inputs are ``f`` and every
``f_i f_j`` (i <= j) except ``s_k^2 = 1 - c_k^2``, 24 in all for 3 joints.
The closure equations of any revolute-jointed SPM are polynomial in these
sines and cosines, so the network starts from part of that polynomial.

``outputs="atan2"`` adds a fixed last layer: the purelin layer has two units
per output angle, ``(a_k, b_k)``, and the angle is ``atan2(a_k, b_k)`` (no
output scaling).  The network may learn any pair along the angle's direction,
e.g. the numerator and denominator ``N, D`` above, which stay smooth where the
angle itself becomes steep (near the singular curves, where both vanish).

The forward pass is written once over an array namespace ``xp`` (``numpy`` or
``jax.numpy``), so training (JAX) and inference (NumPy only) run the same code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError

__all__ = [
    "FEATURES",
    "OUTPUTS",
    "Architecture",
    "CascadeNetwork",
    "Features",
    "Outputs",
    "forward",
    "input_features",
    "mapminmax",
    "n_features",
    "output_layer",
    "unmapminmax",
]

Array = NDArray[np.float64]
#: ``"cascade"`` (MATLAB ``newcf``: the input feeds every layer) or ``"feedforward"``.
Architecture = Literal["cascade", "feedforward"]
#: The input layer: raw ``"angles"``, their ``"sincos"``, or ``"sincos2"`` (and products).
Features = Literal["angles", "sincos", "sincos2"]
FEATURES = ("angles", "sincos", "sincos2")
#: The output layer: ``"linear"`` Euler angles, or ``"atan2"`` of sine/cosine pairs.
Outputs = Literal["linear", "atan2"]
OUTPUTS = ("linear", "atan2")
_BLOCK = 8192  # rows evaluated at a time by CascadeNetwork.__call__


def input_features(x: Any, features: Features, xp: Any = np) -> Any:
    """The fixed input layer (..., n) -> (..., m): raw angles, [sin, cos], or with products.

    ``"angles"``: m = n; ``"sincos"``: ``[sin(x), cos(x)]``, m = 2n;
    ``"sincos2"``: those and their degree-2 products without ``sin(x_k)^2``,
    m = 2n + n(2n + 1) - n.
    """
    if features == "angles":
        return x
    if features not in FEATURES:
        raise InvalidInputError(f"unknown input features {features!r}")
    if features == "sincos":
        return xp.concatenate([xp.sin(x), xp.cos(x)], axis=-1)
    n = x.shape[-1]
    pairs = [(i, j) for i in range(2 * n) for j in range(i, 2 * n) if not (i == j and i < n)]
    if xp is np:  # the same numbers, built feature-major: 4x faster than gathers
        flat = np.asarray(x, dtype=np.float64).reshape(-1, n)
        out = np.empty((2 * n + len(pairs), len(flat)))
        np.sin(flat.T, out=out[:n])
        np.cos(flat.T, out=out[n:2 * n])
        for k, (i, j) in enumerate(pairs):
            np.multiply(out[i], out[j], out=out[2 * n + k])
        return np.ascontiguousarray(out.T).reshape(x.shape[:-1] + (len(out),))
    sc = xp.concatenate([xp.sin(x), xp.cos(x)], axis=-1)
    left, right = (np.array(idx) for idx in zip(*pairs, strict=True))
    return xp.concatenate([sc, sc[..., left] * sc[..., right]], axis=-1)


def n_features(n_inputs: int, features: Features) -> int:
    """Width of :func:`input_features` for ``n_inputs`` raw inputs."""
    return {"angles": n_inputs, "sincos": 2 * n_inputs,
            "sincos2": 2 * n_inputs + n_inputs * (2 * n_inputs + 1) - n_inputs}[features]


def mapminmax(x: Any, lo: Any, hi: Any) -> Any:
    """MATLAB ``mapminmax``: map [lo, hi] linearly onto [-1, 1] (per column)."""
    return 2.0 * (x - lo) / (hi - lo) - 1.0


def unmapminmax(y: Any, lo: Any, hi: Any) -> Any:
    """Inverse of :func:`mapminmax`."""
    return (y + 1.0) * 0.5 * (hi - lo) + lo


def output_layer(ys: Any, outputs: Outputs, target_range: Any, xp: Any = np) -> Any:
    """The fixed output layer: ``unmapminmax`` of the purelin outputs, or ``atan2`` of pairs."""
    if outputs == "linear":
        return unmapminmax(ys, target_range[0], target_range[1])
    return xp.arctan2(ys[..., 0::2], ys[..., 1::2])


def layer_inputs(layer_sizes: tuple[int, ...], architecture: Architecture) -> list[list[int]]:
    """For every layer after the input, the indices of the layers it reads (0 = the input)."""
    n = len(layer_sizes)
    if architecture == "cascade":
        return [list(range(k)) for k in range(1, n)]
    return [[k - 1] for k in range(1, n)]


def forward(params: list[tuple[Any, Any]], xs: Any, layer_sizes: tuple[int, ...],
            architecture: Architecture, xp: Any = np, *, batch_last: bool = False) -> Any:
    """Network output (scaled units) for scaled inputs ``xs`` (batch, n_in).

    ``params[k] = (W_k, b_k)``, ``W_k`` of shape (n_k, total inputs of layer k),
    its columns ordered as the layers listed by :func:`layer_inputs`.  With
    ``batch_last=True`` the inputs are (n_in, batch) and the output is
    (n_out, batch): the same numbers, in the layout XLA runs fastest for tiny
    layers (training).
    """
    feats = [xs]
    sources = layer_inputs(layer_sizes, architecture)
    last = len(params) - 1
    for k, (w, b) in enumerate(params):
        if batch_last:  # one product with the stacked sources
            ins = feats[sources[k][0]] if len(sources[k]) == 1 else xp.concatenate(
                [feats[src] for src in sources[k]], axis=0)
            z = w @ ins + b[:, None]
        else:
            z = b
            col = 0
            for src in sources[k]:
                width = layer_sizes[src]
                z = z + feats[src] @ w[:, col:col + width].T
                col += width
        feats.append(z if k == last else xp.tanh(z))
    return feats[-1]


@dataclass
class CascadeNetwork:
    """A trained network with its ``mapminmax`` scaling.

    Parameters
    ----------
    layer_sizes : tuple of int
        Input, hidden..., output sizes, e.g. ``(3, 20, 7, 3)``.
    params : list of (W, b)
        One pair per layer after the input.
    input_range, target_range : ndarray, shape (2, n)
        Rows min and max of the training inputs / targets.
    architecture : {"cascade", "feedforward"}
    info : dict
        Training metadata (trainer, seed, epochs, final MSE, ...).
    features : {"angles", "sincos", "sincos2"}
        The fixed input layer.
    outputs : {"linear", "atan2"}
        The fixed output layer (``"atan2"``: two purelin units per output angle).

    Notes
    -----
    The weights are read once, at construction: inference uses a copy with the
    input ``mapminmax`` folded into the weights of every layer that reads the
    input (equal to the plain pipeline to about 1e-15 relative).  Build a new
    network rather than editing ``params`` in place.
    """

    layer_sizes: tuple[int, ...]
    params: list[tuple[Array, Array]]
    input_range: Array
    target_range: Array
    architecture: Architecture = "cascade"
    info: dict[str, Any] = field(default_factory=dict)
    features: Features = "angles"
    outputs: Outputs = "linear"
    _scaled: list[tuple[Array, Array]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.layer_sizes = tuple(int(x) for x in self.layer_sizes)
        if len(self.layer_sizes) < 2 or min(self.layer_sizes) < 1:
            raise InvalidInputError(f"invalid layer sizes {self.layer_sizes}")
        if self.architecture not in ("cascade", "feedforward"):
            raise InvalidInputError(f"unknown architecture {self.architecture!r}")
        if self.features not in FEATURES:
            raise InvalidInputError(f"unknown input features {self.features!r}")
        if self.outputs not in OUTPUTS:
            raise InvalidInputError(f"unknown output layer {self.outputs!r}")
        if self.outputs == "atan2" and self.layer_sizes[-1] % 2:
            raise InvalidInputError("an atan2 output layer needs two units per output")
        sources = layer_inputs(self.layer_sizes, self.architecture)
        if len(self.params) != len(self.layer_sizes) - 1:
            raise InvalidInputError("one (W, b) pair per layer is needed")
        self.params = [(np.asarray(w, np.float64), np.asarray(b, np.float64))
                       for w, b in self.params]
        for k, (w, b) in enumerate(self.params):
            fan_in = sum(self.layer_sizes[s] for s in sources[k])
            n = self.layer_sizes[k + 1]
            if w.shape != (n, fan_in) or b.shape != (n,):
                raise InvalidInputError(
                    f"layer {k + 1}: weights {w.shape} / bias {b.shape} do not fit "
                    f"{self.architecture} layer sizes {self.layer_sizes} (want ({n}, {fan_in}))")
            if not (np.isfinite(w).all() and np.isfinite(b).all()):
                raise InvalidInputError(f"layer {k + 1} has non-finite weights")
        self.input_range = np.asarray(self.input_range, np.float64)
        self.target_range = np.asarray(self.target_range, np.float64)
        for name, rng, size in (("input_range", self.input_range, self.layer_sizes[0]),
                                ("target_range", self.target_range, self.n_outputs)):
            if rng.shape != (2, size) or not np.isfinite(rng).all() or not (rng[1] > rng[0]).all():
                raise InvalidInputError(f"{name} must be (2, {size}) finite with min < max")
        # inference weights with the input mapminmax folded in: W (a x + c) + b
        # = (W a) x + (W c + b) on the input's columns of every layer that reads it
        lo, hi = self.input_range
        a, c = 2.0 / (hi - lo), -2.0 * lo / (hi - lo) - 1.0
        n_in = self.layer_sizes[0]
        self._scaled = []
        for (w, b), src in zip(self.params, sources, strict=True):
            if src[0] == 0:  # (only the first block of a layer's inputs can be the input)
                w, b = np.concatenate([w[:, :n_in] * a, w[:, n_in:]], axis=1), b + w[:, :n_in] @ c
            self._scaled.append((w, b))

    @property
    def n_params(self) -> int:
        """Number of trainable weights and biases."""
        return sum(w.size + b.size for w, b in self.params)

    def __call__(self, x: ArrayLike) -> Array:
        """Outputs (..., n_out) for inputs (..., n_in), in the training data's units."""
        x = np.asarray(x, dtype=np.float64)
        flat = x.reshape(-1, x.shape[-1])
        y = np.empty((len(flat), self.n_outputs))
        for i in range(0, len(flat), _BLOCK):  # cache-sized blocks: the layers stay in cache
            xs = input_features(flat[i:i + _BLOCK], self.features)  # mapminmax is in _scaled
            ys = forward(self._scaled, xs, self.layer_sizes, self.architecture)
            y[i:i + _BLOCK] = output_layer(ys, self.outputs, self.target_range)
        return y.reshape(x.shape[:-1] + (self.n_outputs,))

    @property
    def n_outputs(self) -> int:
        """Number of outputs (after the fixed output layer)."""
        return self.layer_sizes[-1] // (2 if self.outputs == "atan2" else 1)

    @property
    def n_inputs(self) -> int:
        """Number of raw inputs (before the fixed feature layer)."""
        n = next((k for k in range(1, self.layer_sizes[0] + 1)
                  if n_features(k, self.features) == self.layer_sizes[0]), None)
        if n is None:
            raise InvalidInputError(
                f"{self.layer_sizes[0]} inputs do not fit {self.features!r} features")
        return n

    def arrays(self, prefix: str) -> dict[str, Array]:
        """The weights as named arrays (for saving)."""
        out = {f"{prefix}input_range": self.input_range,
               f"{prefix}target_range": self.target_range}
        for k, (w, b) in enumerate(self.params):
            out[f"{prefix}W{k}"], out[f"{prefix}b{k}"] = w, b
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description: layer sizes, architecture, features, outputs."""
        return {"layer_sizes": list(self.layer_sizes), "architecture": self.architecture,
                "features": self.features, "outputs": self.outputs,
                "hidden_activation": "tansig",
                "output_activation": "purelin" if self.outputs == "linear"
                else "purelin pairs, atan2",
                "scaling": "mapminmax [-1, 1]", "n_params": self.n_params, **self.info}

    @classmethod
    def from_arrays(cls, arrays: Any, prefix: str, description: dict[str, Any]) -> CascadeNetwork:
        """The network stored under ``prefix`` in ``arrays`` (an NPZ), as :meth:`describe` says."""
        sizes = tuple(description["layer_sizes"])
        params = [(arrays[f"{prefix}W{k}"], arrays[f"{prefix}b{k}"])
                  for k in range(len(sizes) - 1)]
        info = {k: v for k, v in description.items()
                if k not in ("layer_sizes", "architecture", "hidden_activation",
                             "output_activation", "scaling", "n_params", "features",
                             "outputs")}
        return cls(sizes, params, arrays[f"{prefix}input_range"],
                   arrays[f"{prefix}target_range"], description["architecture"], info,
                   description.get("features", "angles"), description.get("outputs", "linear"))
