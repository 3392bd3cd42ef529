"""Neural forward kinematics: networks trained on IK data, one per working mode (paper Sec. 4).

Input chart.  The joint angles of working mode ``m`` are those of mode 0 shifted
by pi on the legs whose bit is set, wrapped to (-pi, pi]; on the workspace box
the raw angles of a mode with a bit set wrap around +-pi, a discontinuity no
network can fit.  Each network therefore sees its mode's angles in that mode's
own continuous chart, ``wrap(theta - pi * bits(m))``.  In that chart the 8 IK
data sets of the paper are the same data; networks may be trained per mode
(``shared=False``, the paper's 8 networks, differing by seed) or once and shared
by all 8 modes (``shared=True``, exact by this symmetry).

Symmetry fold.  With ``symmetry="half-turns"`` the network sees the chart
angles folded into the quarter ``theta1, theta3 >= 0`` by the Agile Eye's
half-turn symmetry, and its answer is unfolded by the matching Euler signs
(:mod:`spmkit.neural.symmetry`), again exact.

Inference needs NumPy only.  :meth:`NeuralFK.solve` with ``refine=True`` uses
the network's answer as the initial guess of Newton steps on the exact closure
equations (:meth:`~spmkit.robots.base.SphericalManipulator.refine_fk`), the
practice of the field: the result is exact in the trained assembly mode.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._io import atomic_write
from .._validation import as_vectors, as_working_mode, mode_bits
from .._version import __version__
from ..errors import InvalidInputError, ModelFileError, SingularPoseError
from ..robots import AgileEye
from ..robots.base import SphericalManipulator
from ..robots.description import describe
from ..rotations import geodesic_distance, wrap_angle
from . import recipes
from .dataset import Workspace
from .network import CascadeNetwork, input_features
from .symmetry import Symmetry, check_symmetry, fold, unfold

__all__ = ["DEFAULT_MODELS", "FORMAT", "NeuralFK", "mode_chart"]

Array = NDArray[np.float64]
FORMAT = "spmkit-neural-fk"
FORMAT_VERSION = 1
#: Default ``fallback_radius`` of :meth:`NeuralFK.solve` (rad): the 4 regular assembly
#: modes of the Agile Eye are pi apart, so the nearest one within 0.5 rad is unambiguous.
FALLBACK_RADIUS = 0.5
#: Names of the models shipped in ``spmkit/neural/models`` (see :meth:`NeuralFK.load_default`).
DEFAULT_MODELS = ("best", "levenberg-marquardt", "paper")


def mode_chart(theta: ArrayLike, working_mode: ArrayLike) -> Array:
    """Joint angles (..., 3) of a working mode in its continuous chart ``wrap(theta - pi bits)``."""
    return wrap_angle(np.asarray(theta, dtype=np.float64) - np.pi * mode_bits(working_mode))


def _geometry(meta: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in meta.items() if k not in ("spmkit_version", "convention")}


def _same_geometry(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Equal keys, and equal values (numbers to 1e-9: degrees written as decimals)."""
    if set(a) != set(b):
        return False
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, int | float) and isinstance(y, int | float) and not isinstance(
                x, bool) and not isinstance(y, bool):
            if abs(float(x) - float(y)) > 1e-9:
                return False
        elif x != y:
            return False
    return True


def _robot_of(meta: Mapping[str, Any], name: str) -> SphericalManipulator:
    """The robot a model's metadata describes: from its ``description`` (the ``[robot]``
    keys, :func:`spmkit.robots.describe`), or, in files written before it, from the
    Agile Eye's name or a symmetric SPM's four ``*_deg`` angles."""
    from .. import robots
    from ..errors import ScenarioError

    if "description" in meta:
        try:
            return robots.parse_robot(meta["description"], f"{name}: the metadata's robot").robot
        except ScenarioError as exc:
            raise ModelFileError(str(exc)) from None
    model = meta.get("model", AgileEye.name)
    try:
        if model == AgileEye.name:
            return AgileEye()
        return robots.get(str(model), degrees=True, **{
            k: float(meta[f"{k}_deg"]) for k in ("alpha1", "alpha2", "beta", "gamma")})
    except (KeyError, TypeError, ValueError, InvalidInputError) as exc:
        raise ModelFileError(f"{name}: the metadata's robot {dict(meta)} is not a robot "
                             f"spmkit knows ({exc})") from None


def _check_arrays(arrays: Mapping[str, Any], name: str) -> None:
    """Every stored array is finite float32 or float64 (a network's weights and ranges)."""
    for key, a in arrays.items():
        if a.dtype.kind != "f" or a.dtype.itemsize < 4:
            raise ModelFileError(f"{name}: array {key!r} is {a.dtype}, not float32/float64")
        if not np.isfinite(a).all():
            raise ModelFileError(f"{name}: array {key!r} has a NaN or inf value")


def _check_numbers(value: Any, name: str, where: str) -> None:
    """Every number of the metadata (accuracy, chart offsets) is finite."""
    if isinstance(value, dict):
        for k, v in value.items():
            _check_numbers(v, name, f"{where}.{k}")
    elif isinstance(value, list):
        for k, v in enumerate(value):
            _check_numbers(v, name, f"{where}[{k}]")
    elif isinstance(value, float) and not math.isfinite(value):
        raise ModelFileError(f"{name}: the metadata's {where} is {value}")


class NeuralFK:
    """Forward kinematics of one robot by trained networks, one per working mode.

    Parameters
    ----------
    robot : SphericalManipulator
        The robot the networks were trained for (used for refinement).
    networks : mapping of int to CascadeNetwork
        A network for each working mode 0..7 (the same object may serve several).
    workspace : Workspace
        The Euler box the training poses were drawn from.
    metadata : dict, optional
        Training and accuracy information saved with the model.
    symmetry : {"none", "half-turns"}
        ``"half-turns"``: the networks were trained on joint angles folded by
        :func:`~spmkit.neural.symmetry.fold` (checked against ``robot``'s IK).
    chart_offsets : mapping of int to array (3,), optional
        Any robot: the networks see ``wrap(theta - offset[m])`` (the offset: the
        joint angles of the workspace's centre in mode m), and only the modes
        given have a network.  Default: the Agile Eye's charts ``wrap(theta - pi
        bits(m))``, a network for every mode.
    """

    def __init__(self, robot: SphericalManipulator, networks: Mapping[int, CascadeNetwork],
                 workspace: Workspace, metadata: dict[str, Any] | None = None,
                 symmetry: Symmetry = "none",
                 chart_offsets: Mapping[int, ArrayLike] | None = None) -> None:
        self.chart_offsets = (None if chart_offsets is None else
                              {int(m): np.asarray(v, dtype=np.float64).reshape(3)
                               for m, v in chart_offsets.items()})
        wanted = (set(range(robot.n_working_modes)) if self.chart_offsets is None
                  else set(self.chart_offsets))
        missing = sorted(wanted - set(networks))
        if missing:
            raise InvalidInputError(f"no network for working modes {missing}")
        for m, net in networks.items():
            if net.n_inputs != 3 or net.n_outputs != 3:
                raise InvalidInputError(f"network of mode {m} must map 3 inputs to 3 outputs")
        check_symmetry(robot, symmetry)
        self.symmetry = symmetry
        self.robot = robot
        self.networks = {int(m): networks[m] for m in sorted(wanted)}
        self.workspace = workspace
        self.metadata = dict(metadata or {})

    @property
    def shared(self) -> bool:
        """True when one network serves all working modes (of the robot)."""
        return (len(self.networks) == self.robot.n_working_modes
                and len({id(n) for n in self.networks.values()}) == 1)

    def __repr__(self) -> str:
        net = self.networks[0]
        return (f"NeuralFK({self.robot!r}, layers={net.layer_sizes}, "
                f"architecture={net.architecture!r}, shared={self.shared}, "
                f"symmetry={self.symmetry!r})")

    # ------------------------------------------------------------ inference
    def _by_mode(self, theta: Array, mode: NDArray[np.int64], fn: Any,
                 tail: tuple[int, ...] = (3,), dtype: Any = np.float64) -> Any:
        """``fn(m, theta[mode == m])`` for each working mode m present, gathered (..., *tail)."""
        mode = np.broadcast_to(mode, theta.shape[:-1])
        out = np.empty(theta.shape[:-1] + tail, dtype=dtype)
        for m in np.unique(mode):
            sel = mode == m
            out[sel] = fn(int(m), theta[sel])
        return out

    def _network_input(self, theta: Array, m: int) -> tuple[Array, NDArray[np.int64] | None]:
        """The network's raw input for mode ``m``: the chart angles, folded if so trained."""
        if m not in self.networks:
            raise InvalidInputError(f"no network for working mode {m} (trained for "
                                    f"{sorted(self.networks)})")
        chart = (mode_chart(theta, m) if self.chart_offsets is None
                 else wrap_angle(theta - self.chart_offsets[m]))
        return (chart, None) if self.symmetry == "none" else fold(chart)

    def _predict_mode(self, m: int, theta: Array) -> Array:
        x, element = self._network_input(theta, m)
        out = self.networks[m](x)
        return out if element is None else unfold(out, element)

    def predict(self, theta: ArrayLike, working_mode: ArrayLike = 0, *,
                degrees: bool = False) -> Array:
        """The networks' poses for joint angles (no refinement).

        Parameters
        ----------
        theta : array_like, shape (..., 3)
            Joint angles (rad, or deg with ``degrees``).
        working_mode : int or array_like of int, broadcastable to (...)
            The working mode the joint angles are in (a network must exist for it).
        degrees : bool
            Input and output in degrees.

        Returns
        -------
        ndarray, shape (..., 3)
            ZYX Euler poses of the trained assembly mode.
        """
        t = as_vectors(theta, "theta", degrees=degrees)
        mode = as_working_mode(working_mode, t.shape[:-1])
        if mode.ndim == 0:
            out = self._predict_mode(int(mode), t)
        else:
            out = self._by_mode(t, mode, self._predict_mode)
        return np.rad2deg(out) if degrees else out

    def in_domain(self, theta: ArrayLike, working_mode: ArrayLike = 0, *,
                  tol: float = 1e-9) -> NDArray[np.bool_]:
        """Whether joint angles give network inputs inside the range it was trained on.

        The test is on the network's own inputs (after its fixed feature layer,
        e.g. the sines and cosines), against the per-input minimum and maximum of
        its training data, widened by ``tol``.

        Parameters
        ----------
        theta : array_like, shape (..., 3)
            Joint angles (rad).
        working_mode : int or array_like of int, broadcastable to (...)
            Their working mode.
        tol : float
            Widening of the training range.

        Returns
        -------
        ndarray of bool, shape (...)
        """
        t = as_vectors(theta, "theta")

        def inside(m: int, x: Array) -> NDArray[np.bool_]:
            net = self.networks[m]
            f = input_features(self._network_input(x, m)[0], net.features)
            return ((f >= net.input_range[0] - tol) & (f <= net.input_range[1] + tol)).all(-1)

        return self._by_mode(t, as_working_mode(working_mode, t.shape[:-1]), inside, (), bool)

    def solve(
        self,
        theta: ArrayLike,
        working_mode: ArrayLike = 0,
        *,
        refine: bool = True,
        iterations: int = 12,
        fallback_radius: float = FALLBACK_RADIUS,
        degrees: bool = False,
        on_invalid: str = "raise",
        return_converged: bool = False,
    ) -> Array | tuple[Array, NDArray[np.bool_]]:
        """Forward kinematics of joint angles of a working mode, in the trained assembly mode.

        Parameters
        ----------
        theta : array_like, shape (..., 3)
            Joint angles (rad, or deg with ``degrees``).
        working_mode : int or array_like of int, broadcastable to (...)
            The working mode the joint angles are in (a network must exist for it).
        refine : bool
            Newton-refine the network's answer on the exact closure equations.
            Where Newton does not converge from the network's answer (a rare
            answer far off near the workspace boundary, outside Newton's
            basin), the exact FK's assembly mode nearest that answer is taken
            if it lies within ``fallback_radius`` of it and the next nearest
            mode is more than twice as far (never a mode the answer does not
            clearly point at).
        iterations : int
            Newton steps at most.
        fallback_radius : float
            Largest geodesic distance (rad) between the network's answer and
            the exact assembly mode taken in its place; 0 disables the fallback.
        on_invalid : {"raise", "nan"}
            If refinement does not converge for some element (an input far
            outside the workspace or at a singularity): raise
            :class:`~spmkit.errors.SingularPoseError`, or return NaN there.
        return_converged : bool
            Also return the convergence mask (...,).
        degrees : bool
            Input and output in degrees.

        Returns
        -------
        ndarray, shape (..., 3)
            ZYX Euler angles.
        """
        if on_invalid not in ("raise", "nan"):
            raise InvalidInputError(f"on_invalid must be 'raise' or 'nan', got {on_invalid!r}")
        t = as_vectors(theta, "theta", degrees=degrees)
        guess = self.predict(t, working_mode)
        if not refine:
            ok = np.ones(t.shape[:-1], dtype=bool)
            out = guess
        else:
            out, ok = self.robot.refine_fk(t, guess, iterations=iterations)
            if not ok.all() and fallback_radius > 0:
                bad = ~ok
                out[bad], ok[bad] = self._nearest_exact_mode(t[bad], guess[bad],
                                                             fallback_radius, iterations)
            if not ok.all():
                if on_invalid == "raise":
                    idx = tuple(int(i) for i in np.argwhere(~ok)[0])
                    raise SingularPoseError(
                        f"Newton refinement did not converge at batch element {idx} "
                        f"({int((~ok).sum())} in all): outside the trained workspace or singular")
                out = np.where(ok[..., None], out, np.nan)
        if degrees:
            out = np.rad2deg(out)
        return (out, ok) if return_converged else out

    # ------------------------------------------------------------ storage
    def _nearest_exact_mode(self, theta: Array, guess: Array, radius: float,
                            iterations: int) -> tuple[Array, NDArray[np.bool_]]:
        """The exact assembly mode nearest each guess (k, 3), if near and unambiguous.

        Taken only if it lies within ``radius`` of the guess and the next
        nearest mode is more than twice as far, so the guess clearly points at it.
        """
        modes = self.robot.fk(theta, on_invalid="nan")  # (k, M, 3), NaN rows padded
        dist = geodesic_distance(modes, guess[:, None, :])
        dist = np.where(np.isnan(dist), np.inf, dist)
        order = np.sort(dist, axis=1)
        second = order[:, 1] if order.shape[1] > 1 else np.full(len(order), np.inf)
        take = (order[:, 0] <= radius) & (2 * order[:, 0] < second)
        nearest = modes[np.arange(len(modes)), np.argmin(dist, axis=1)]
        exact, ok = self.robot.refine_fk(theta, np.where(take[:, None], nearest, guess),
                                         iterations=iterations)  # polish, and check regular
        return exact, ok & take

    def to_metadata(self) -> tuple[dict[str, Any], dict[str, Array]]:
        """The JSON metadata and the weight arrays that :meth:`save` writes."""
        nets: list[CascadeNetwork] = []
        index: dict[int, int] = {}
        for m, net in self.networks.items():
            ids = [id(n) for n in nets]
            if id(net) not in ids:
                nets.append(net)
            index[m] = [id(n) for n in nets].index(id(net))
        arrays: dict[str, Array] = {}
        for i, net in enumerate(nets):
            arrays.update(net.arrays(f"net{i}_"))
        meta = {"format": FORMAT, "format_version": FORMAT_VERSION,
                "robot": self.robot.metadata() | {"description": describe(self.robot)},
                "workspace": self.workspace.to_dict(),
                "convention": "input: joint angles of the working mode in its chart "
                              "wrap(theta - pi*bits)"
                              + ("" if self.symmetry == "none" else
                                 ", folded into theta1, theta3 >= 0 by the half-turn symmetry "
                                 "(spmkit.neural.symmetry; output unfolded)")
                              + "; output: ZYX Euler [phi, theta, psi] (rad) "
                                "of the assembly mode in the workspace box",
                "symmetry": self.symmetry,
                **({} if self.chart_offsets is None else
                   {"chart_offsets": {str(m): v.tolist() for m, v in self.chart_offsets.items()},
                    "convention": "input: joint angles of the working mode in the chart "
                                  "wrap(theta - chart_offsets[mode]); output: ZYX Euler [phi, "
                                  "theta, psi] (rad) of the assembly mode at the workspace's "
                                  "centre, tracked over the workspace"}),
                "working_modes": {str(m): i for m, i in index.items()},
                "networks": [n.describe() for n in nets],
                "spmkit_version": __version__, **self.metadata}
        return meta, arrays

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the model as one NPZ (weights plus a JSON ``metadata`` entry), atomically.

        Parameters
        ----------
        path : str or path-like
            The file to write (replaced whole, never left half written).

        Returns
        -------
        pathlib.Path
            The path written.
        """
        meta, arrays = self.to_metadata()
        text = np.array(json.dumps(meta))
        return atomic_write(path, lambda f: np.savez(f, metadata=text, **arrays), binary=True)

    @classmethod
    def load(cls, path: str | os.PathLike[str] | Any,
             robot: SphericalManipulator | None = None) -> NeuralFK:
        """Load and validate a model written by :meth:`save`.

        Parameters
        ----------
        path : str, path-like or file-like
            The NPZ file.
        robot : SphericalManipulator, optional
            The robot the model must have been trained for.

        Returns
        -------
        NeuralFK

        Raises
        ------
        ModelFileError
            The file is missing, corrupt or incomplete, is not an spmkit model,
            or was trained for another robot geometry than ``robot``.
        """
        name = getattr(path, "name", str(path))
        try:
            loaded = np.load(path, allow_pickle=False)
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise ModelFileError(f"{name}: not a readable model file ({exc})") from None
        if not isinstance(loaded, np.lib.npyio.NpzFile):
            raise ModelFileError(f"{name}: not a model file (a single array, not an .npz "
                                 f"archive)")
        try:
            with loaded as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise ModelFileError(f"{name}: not a readable model file ({exc})") from None
        try:
            meta = json.loads(str(arrays.pop("metadata")))
        except (KeyError, ValueError, RecursionError) as exc:
            raise ModelFileError(f"{name}: no valid metadata ({exc})") from None
        if not isinstance(meta, dict):
            raise ModelFileError(f"{name}: the metadata is a {type(meta).__name__}, not an "
                                 f"object")
        if meta.get("format") != FORMAT:
            raise ModelFileError(f"{name}: not an spmkit neural FK model "
                                 f"(format {meta.get('format')!r})")
        if meta.get("format_version") != FORMAT_VERSION:
            raise ModelFileError(f"{name}: unsupported format version {meta.get('format_version')}")
        if not isinstance(meta.get("robot"), dict):
            raise ModelFileError(f"{name}: the metadata's robot is not an object "
                                 f"(got {type(meta.get('robot')).__name__})")
        trained = _robot_of(meta["robot"], name)
        if robot is not None and robot != trained:
            raise ModelFileError(f"{name}: trained for robot {trained!r}, not {robot!r}")
        robot = trained if robot is None else robot
        _check_arrays(arrays, name)
        _check_numbers(meta.get("chart_offsets"), name, "chart_offsets")
        acc = meta.get("accuracy", {})
        for mode, row in (acc.get("network", {}) if isinstance(acc, dict) else {}).items():
            p99 = row.get("geodesic_deg", {}).get("p99") if isinstance(row, dict) else None
            if p99 is not None and not (isinstance(p99, int | float) and math.isfinite(p99)
                                        and p99 >= 0):  # the raw network's stated error
                raise ModelFileError(f"{name}: the metadata's p99 error of working mode "
                                     f"{mode} is {p99!r}, not a finite number >= 0")
        try:
            nets = [CascadeNetwork.from_arrays(arrays, f"net{i}_", d)
                    for i, d in enumerate(meta["networks"])]
            modes = {int(m): nets[int(i)] for m, i in meta["working_modes"].items()}
            workspace = Workspace.from_dict(meta["workspace"])
            extra = {k: v for k, v in meta.items()
                     if k not in ("format", "format_version", "robot", "workspace", "convention",
                                  "working_modes", "networks", "spmkit_version", "symmetry",
                                  "chart_offsets")}
            offsets = meta.get("chart_offsets")
            return cls(robot, modes, workspace, extra, meta.get("symmetry", "none"),
                       None if offsets is None else {int(m): v for m, v in offsets.items()})
        except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
            raise ModelFileError(f"{name}: inconsistent model ({exc})") from None

    @classmethod
    def train(cls, robot: SphericalManipulator, recipe: str = "best", seed: int = 0,
              workspace: Workspace | None = None, working_modes: tuple[int, ...] = (0,),
              progress: Any = None) -> NeuralFK:
        """Train networks for any robot (JAX needed): one per working mode asked for.

        Parameters
        ----------
        robot : SphericalManipulator
        recipe : {"best", "levenberg-marquardt", "paper"}
            The recipes of the shipped models (:data:`spmkit.neural.recipes.RECIPES`),
            without the Agile Eye's half-turn fold.
        seed : int
            Seed of the data, the weights and the split.
        workspace : Workspace, optional
            Default :func:`~spmkit.neural.dataset.default_workspace` (the Agile Eye's
            box; for another robot the largest cube around the home orientation in
            which every mode asked for is reachable and regular).
        working_modes : tuple of int
            The modes that get a network (each trained on its own IK data).
        progress : callable(epoch, mse), optional

        Returns
        -------
        NeuralFK
            With its recipe, history, workspace and accuracy (fresh poses) in its
            metadata.
        """
        modes = recipes.check_train_arguments(robot, recipe, seed, workspace, working_modes,
                                              progress)
        nets, ws, meta, offsets = recipes.train_networks(robot, recipe, seed, workspace, modes,
                                                         progress)
        model = cls(robot, nets, ws, meta, "none", offsets)
        model.metadata["accuracy"] = recipes.fresh_accuracy(model, seed, modes)
        return model

    @classmethod
    def load_default(cls, kind: str = "best") -> NeuralFK:
        """Load a pretrained model shipped with spmkit (Agile Eye, default workspace).

        Parameters
        ----------
        kind : {"best", "levenberg-marquardt", "paper"}
            ``"paper"``: the paper's cascade network (3-20-7-3) and ``traingdm``;
            ``"levenberg-marquardt"``: the same network trained like ``trainlm``;
            ``"best"``: spmkit's most accurate network (see its metadata).
        """
        if kind not in DEFAULT_MODELS:
            raise InvalidInputError(f"kind must be one of {DEFAULT_MODELS}, got {kind!r}")
        ref = resources.files("spmkit.neural") / "models" / f"{kind}.npz"
        if not ref.is_file():
            raise ModelFileError(f"the pretrained model {kind!r} is not installed ({ref})")
        with resources.as_file(ref) as p:
            return cls.load(p)
