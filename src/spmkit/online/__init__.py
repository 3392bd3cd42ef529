"""Online motion: a jerk-limited tracker of a moving target that keeps every constraint.

* :class:`Tracker`: one :meth:`~Tracker.step` per control period, the next set-point;
* :class:`SetPoint`: what a period commands, with its status;
* :func:`track`: the loop simulated toward a target motion
  (:mod:`spmkit.trajectory.target`: timed poses, Lissajous scans).

Needs the extra ``online`` (ruckig); the kernels are compiled by numba.
"""

from .loop import TrackResult, track
from .tracker import STATUSES, SetPoint, Tracker, TrackerError

__all__ = ["STATUSES", "SetPoint", "TrackResult", "Tracker", "TrackerError", "track"]
