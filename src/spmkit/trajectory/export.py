"""Export sampled trajectories: CSV, NPZ, JSON and a ROS ``JointTrajectory``-shaped YAML.

No ROS installation is needed: :func:`ros_joint_trajectory` builds a plain dict
with the fields of ``trajectory_msgs/msg/JointTrajectory`` (ROS 2:
``time_from_start`` as ``{sec, nanosec}``).  Every writer is atomic.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Sequence
from typing import IO, Any

import numpy as np
import yaml

from .._io import atomic_write
from .joint import TrajectorySample

__all__ = [
    "JOINT_NAMES",
    "read_npz",
    "ros_joint_trajectory",
    "write_csv",
    "write_json",
    "write_npz",
    "write_ros_yaml",
]

PathLike = str | os.PathLike[str]
JOINT_NAMES = ("theta1", "theta2", "theta3")
_FIELDS = (("position", "rad"), ("velocity", "rad/s"), ("acceleration", "rad/s^2"),
           ("jerk", "rad/s^3"))


def csv_header(joint_names: Sequence[str] = JOINT_NAMES) -> list[str]:
    """Column names with units: ``time [s]``, ``theta1 position [rad]``, ..."""
    return ["time [s]"] + [f"{j} {name} [{unit}]" for name, unit in _FIELDS for j in joint_names]


def write_csv(sample: TrajectorySample, path: PathLike,
              joint_names: Sequence[str] = JOINT_NAMES) -> None:
    """One row per sample: time, then positions, velocities, accelerations, jerks of each joint.

    Parameters
    ----------
    sample : TrajectorySample
        From :meth:`JointTrajectory.sample` (s, rad, rad/s, rad/s^2, rad/s^3).
    path : str or path-like
        The CSV file (written atomically).
    joint_names : sequence of str
        The joints' names in the header (:func:`csv_header`).
    """
    data = np.column_stack([sample.time] + [getattr(sample, f) for f, _ in _FIELDS])

    def write(f: IO[str]) -> None:
        w = csv.writer(f)
        w.writerow(csv_header(joint_names))
        w.writerows([[repr(float(x)) for x in row] for row in data])

    atomic_write(path, write)


def write_npz(sample: TrajectorySample, path: PathLike, metadata: dict[str, Any] | None = None,
              ) -> None:
    """Arrays ``time, position, velocity, acceleration, jerk`` plus ``metadata`` as JSON text.

    Parameters
    ----------
    sample : TrajectorySample
        From :meth:`JointTrajectory.sample` (s, rad, rad/s, rad/s^2, rad/s^3).
    path : str or path-like
        The NPZ file (written atomically).
    metadata : dict, optional
        JSON-serialisable (robot geometry, working mode, conventions, version).
    """
    arrays = {f: getattr(sample, f) for f in ("time", "position", "velocity", "acceleration",
                                             "jerk")}
    meta = json.dumps(metadata or {})
    atomic_write(path, lambda f: np.savez(f, metadata=np.array(meta), **arrays), binary=True)


def read_npz(path: PathLike) -> tuple[TrajectorySample, dict[str, Any]]:
    """Inverse of :func:`write_npz`.

    Parameters
    ----------
    path : str or path-like
        An NPZ file of :func:`write_npz`.

    Returns
    -------
    sample : TrajectorySample
    metadata : dict
    """
    with np.load(path, allow_pickle=False) as z:
        sample = TrajectorySample(*(z[f] for f in ("time", "position", "velocity",
                                                   "acceleration", "jerk")))
        return sample, json.loads(str(z["metadata"]))


def write_json(sample: TrajectorySample, path: PathLike,
               metadata: dict[str, Any] | None = None) -> None:
    """``{"metadata": ..., "units": ..., "time": [...], "position": [[...], ...], ...}``.

    Parameters
    ----------
    sample : TrajectorySample
        From :meth:`JointTrajectory.sample` (s, rad, rad/s, rad/s^2, rad/s^3).
    path : str or path-like
        The JSON file (written atomically).
    metadata : dict, optional
        JSON-serialisable run metadata.
    """
    doc = {"metadata": metadata or {}, "units": {"time": "s", **dict(_FIELDS)},
           "time": sample.time.tolist()}
    doc.update({f: getattr(sample, f).tolist() for f, _ in _FIELDS})
    atomic_write(path, lambda f: json.dump(doc, f))


def ros_joint_trajectory(sample: TrajectorySample,
                         joint_names: Sequence[str] = JOINT_NAMES,
                         frame_id: str = "base") -> dict[str, Any]:
    """A dict shaped like ``trajectory_msgs/msg/JointTrajectory`` (times from the first sample).

    Parameters
    ----------
    sample : TrajectorySample
        From :meth:`JointTrajectory.sample` (s, rad, rad/s, rad/s^2, rad/s^3).
    joint_names : sequence of str
        The message's ``joint_names``.
    frame_id : str
        The header's frame.

    Returns
    -------
    dict
        ``header``, ``joint_names`` and ``points`` (positions, velocities,
        accelerations, ``time_from_start`` as ``sec``/``nanosec``).
    """
    rel = sample.time - sample.time[0]
    sec = np.floor(rel).astype(np.int64)
    nanosec = np.minimum(np.round((rel - sec) * 1e9).astype(np.int64), 999_999_999)
    points = [{"positions": sample.position[k].tolist(),
               "velocities": sample.velocity[k].tolist(),
               "accelerations": sample.acceleration[k].tolist(),
               "effort": [],
               "time_from_start": {"sec": int(sec[k]), "nanosec": int(nanosec[k])}}
              for k in range(len(sample))]
    return {"header": {"frame_id": frame_id, "stamp": {"sec": 0, "nanosec": 0}},
            "joint_names": list(joint_names), "points": points}


def write_ros_yaml(sample: TrajectorySample, path: PathLike,
                   joint_names: Sequence[str] = JOINT_NAMES,
                   comments: Sequence[str] = ()) -> None:
    """The :func:`ros_joint_trajectory` dict as YAML, after ``comments`` as ``#`` lines.

    The message has no field for comments: the via poses go there.

    Parameters
    ----------
    sample : TrajectorySample
        From :meth:`JointTrajectory.sample` (s, rad, rad/s, rad/s^2, rad/s^3).
    path : str or path-like
        The YAML file (written atomically).
    joint_names : sequence of str
        The message's ``joint_names``.
    comments : sequence of str
        Lines written first, each as one ``#`` line.
    """
    msg = ros_joint_trajectory(sample, joint_names)

    def write(f: IO[str]) -> None:
        for line in comments:
            f.write("# " + " ".join(str(line).splitlines()) + "\n")
        yaml.safe_dump(msg, f, sort_keys=False, default_flow_style=None)

    atomic_write(path, write)
