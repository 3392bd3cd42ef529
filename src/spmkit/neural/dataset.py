"""Training data for neural forward kinematics, made by inverse kinematics (paper Sec. 4).

Poses are sampled uniformly in a :class:`Workspace` (a box of ZYX Euler
angles), their joint angles computed by exact IK for each of the 8 working
modes, and split into training and test sets (75/25, as in the paper).

Default workspace: the box ``(-pi/2 + 0.3, pi/2 - 0.3)^3``.  The open box
(-pi/2, pi/2)^3 holds exactly one assembly mode of every joint vector and no
singularity, so the forward kinematics is single-valued there; but singular
curves lie on its boundary (``cos(theta) = 0``; ``phi = +-pi/2, psi = 0``;
``phi = 0, psi = +-pi/2``), where the FK has unbounded derivatives.  The
0.3 rad margin keeps every pose at least 0.0874 rad from the singular set (the
minimum, at the box corners such as ``(-0.2873, -1.2708, -1.2708)``; KCI >= 0.0235
there), and still contains the straight path of the paper's example, whose
largest absolute joint angle is 1.212 rad.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._io import atomic_write
from .._version import __version__
from ..errors import InvalidInputError, ModelFileError
from ..robots.base import SphericalManipulator

__all__ = ["DEFAULT_MARGIN", "Dataset", "Workspace", "default_workspace", "load_dataset",
           "make_dataset"]

Array = NDArray[np.float64]
DEFAULT_MARGIN = 0.3


@dataclass(frozen=True)
class Workspace:
    """An axis-aligned box of ZYX Euler angles, ``lower <= euler <= upper`` (rad)."""

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.lower, float), np.asarray(self.upper, float)
        if lo.shape != (3,) or hi.shape != (3,) or not (np.isfinite(lo).all()
                                                      and np.isfinite(hi).all()):
            raise InvalidInputError("workspace bounds must be 3 finite numbers each")
        if not (lo < hi).all():
            raise InvalidInputError(f"workspace lower {lo.tolist()} must be < upper {hi.tolist()}")
        object.__setattr__(self, "lower", tuple(float(x) for x in lo))
        object.__setattr__(self, "upper", tuple(float(x) for x in hi))

    @classmethod
    def box(cls, margin: float = DEFAULT_MARGIN) -> Workspace:
        """The box ``(-pi/2 + margin, pi/2 - margin)^3``."""
        h = np.pi / 2 - float(margin)
        return cls((-h, -h, -h), (h, h, h))

    def contains(self, euler: ArrayLike, tol: float = 0.0) -> NDArray[np.bool_]:
        """Whether poses (..., 3) lie in the box (widened by ``tol``)."""
        e = np.asarray(euler, dtype=np.float64)
        return ((e >= np.asarray(self.lower) - tol) & (e <= np.asarray(self.upper) + tol)).all(-1)

    def sample(self, n: int, rng: np.random.Generator) -> Array:
        """``n`` poses uniform in the box, (n, 3)."""
        return rng.uniform(self.lower, self.upper, (n, 3))

    def grid(self, points_per_axis: int) -> Array:
        """A regular grid over the box, (points_per_axis^3, 3)."""
        axes = [np.linspace(lo, hi, points_per_axis)
                for lo, hi in zip(self.lower, self.upper, strict=True)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)

    def to_dict(self) -> dict[str, Any]:
        """The box as ``{"lower": [3 floats], "upper": [3 floats]}`` (rad)."""
        return {"lower": list(self.lower), "upper": list(self.upper)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Workspace:
        """The workspace of :meth:`to_dict`'s form."""
        return cls(tuple(d["lower"]), tuple(d["upper"]))


@dataclass(frozen=True)
class Dataset:
    """IK data: poses (n, 3), joint angles for every working mode (8, n, 3), a train/test split."""

    euler: Array
    theta: Array
    train: NDArray[np.int64]
    test: NDArray[np.int64]
    workspace: Workspace
    seed: int
    robot: dict[str, Any]

    def split(self, working_mode: int, part: str = "train") -> tuple[Array, Array]:
        """``(theta, euler)`` of one working mode's training or test set."""
        idx = {"train": self.train, "test": self.test}[part]
        return self.theta[working_mode, idx], self.euler[idx]

    def metadata(self) -> dict[str, Any]:
        """JSON-serialisable description: robot, workspace, seed, sizes (saved with it)."""
        return {"kind": "spmkit-ik-dataset", "robot": self.robot,
                "workspace": self.workspace.to_dict(), "seed": self.seed,
                "n": len(self.euler), "n_train": len(self.train), "n_test": len(self.test),
                "working_modes": list(range(self.theta.shape[0])),
                "convention": "euler: ZYX intrinsic [phi, theta, psi] (rad), the assembly mode "
                              "in the box; theta[m]: joint angles of working mode m",
                "spmkit_version": __version__}

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write an NPZ with arrays and a JSON ``metadata`` entry (atomically)."""
        meta = json.dumps(self.metadata())
        atomic_write(path, lambda f: np.savez(f, euler=self.euler, theta=self.theta,
                                              train=self.train, test=self.test,
                                              metadata=np.array(meta)), binary=True)


def load_dataset(path: str | os.PathLike[str]) -> Dataset:
    """Read a dataset written by :meth:`Dataset.save`."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["metadata"]))
            return Dataset(z["euler"], z["theta"], z["train"], z["test"],
                           Workspace.from_dict(meta["workspace"]), int(meta["seed"]),
                           meta["robot"])
    except (OSError, KeyError, ValueError) as exc:
        raise ModelFileError(f"{path}: not a valid spmkit dataset ({exc})") from exc


def make_dataset(
    robot: SphericalManipulator,
    n: int = 3000,
    workspace: Workspace | None = None,
    seed: int = 0,
    test_fraction: float = 0.25,
) -> Dataset:
    """Sample ``n`` poses in ``workspace`` and their IK for all 8 working modes.

    Parameters
    ----------
    robot : SphericalManipulator
    n : int
        Number of poses (the paper: about 3000).
    workspace : Workspace, optional
        Default :func:`default_workspace` for all working modes (the Agile Eye:
        :meth:`Workspace.box` with the 0.3 rad margin of the module docstring).
    seed : int
        Seed of the pose sampling and of the split.
    test_fraction : float
        Share of the poses held out for testing (the paper: 25 %).
    """
    if int(n) < 4:
        raise InvalidInputError(f"n must be >= 4, got {n}")
    if not 0.0 < test_fraction < 1.0:
        raise InvalidInputError(f"test_fraction must be in (0, 1), got {test_fraction}")
    ws = workspace or default_workspace(robot, tuple(range(robot.n_working_modes)), seed=seed)
    rng = np.random.default_rng(seed)
    euler = ws.sample(int(n), rng)
    theta = np.stack([robot.ik(euler, m) for m in range(robot.n_working_modes)])
    perm = rng.permutation(int(n))
    n_test = max(1, round(test_fraction * int(n)))
    return Dataset(euler, theta, np.sort(perm[n_test:]), np.sort(perm[:n_test]), ws, int(seed),
                   robot.metadata())


#: Half-widths (rad) tried by :func:`default_workspace`, largest first.
WORKSPACE_HALF_WIDTHS = (1.2, 1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1)
#: The KCI every pose of a default workspace keeps (away from the singular set).
WORKSPACE_MIN_KCI = 0.02


def default_workspace(robot: SphericalManipulator, working_modes: tuple[int, ...] = (0,),
                      n: int = 4000, seed: int = 0) -> Workspace:
    """The default training workspace of ``robot`` (a cube of ZYX Euler angles, rad).

    The Agile Eye: :meth:`Workspace.box`.  Any other robot: the largest cube
    ``[-h, h]^3`` around the home orientation, ``h`` from
    :data:`WORKSPACE_HALF_WIDTHS`, in which every one of ``n`` seeded sample
    poses, the corners and the face centres has an IK solution in every mode
    asked for with ``KCI >= WORKSPACE_MIN_KCI`` (reachable and regular there).

    Raises
    ------
    InvalidInputError
        Not even the smallest cube is reachable and regular.
    """
    from ..robots import AgileEye

    if isinstance(robot, AgileEye):
        return Workspace.box()
    rng = np.random.default_rng(seed)
    unit = np.r_[rng.uniform(-1, 1, (n, 3)),
                 np.array(np.meshgrid(*[[-1, 0, 1]] * 3)).reshape(3, -1).T]
    for h in WORKSPACE_HALF_WIDTHS:
        e = h * unit
        ok = True
        for m in working_modes:
            theta = robot.ik(e, m, on_invalid="nan")
            good = np.isfinite(theta).all(-1)
            if not good.all() or not (robot.kci(e, m) >= WORKSPACE_MIN_KCI).all():
                ok = False
                break
        if ok:
            return Workspace((-h, -h, -h), (h, h, h))
    raise InvalidInputError(f"no cube of half-width >= {WORKSPACE_HALF_WIDTHS[-1]} rad around "
                            f"the home orientation is reachable and regular in working modes "
                            f"{list(working_modes)} of {robot!r}")
