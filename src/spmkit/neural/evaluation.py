"""Accuracy of neural forward kinematics against the exact solver."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..rotations import geodesic_distance, wrap_angle

__all__ = ["accuracy", "error_statistics", "error_vs_singularity"]

Array = NDArray[np.float64]


def error_statistics(err: Array) -> dict[str, float]:
    """RMS, median, p95, p99 and max of absolute errors (any shape), in their units."""
    e = np.abs(np.asarray(err, dtype=np.float64)).ravel()
    return {"rms": float(np.sqrt(np.mean(e**2))), "median": float(np.median(e)),
            "p95": float(np.percentile(e, 95)), "p99": float(np.percentile(e, 99)),
            "max": float(e.max())}


def accuracy(model: Any, euler: Array, working_mode: int = 0, *,
             refine: bool = False) -> dict[str, Any]:
    """Errors of ``model`` on poses ``euler`` (n, 3) of the workspace, in degrees.

    The joint angles come from exact IK of the given working mode, so the
    reference is exact.  Reports the geodesic rotation error and the per-angle
    errors (phi, theta, psi), each as RMS / median / p95 / p99 / max, and, with
    refinement, the convergence rate and the largest error in radians, and the
    share of poses where Newton converged from the network's answer alone
    (``newton_converged_fraction``; :meth:`NeuralFK.solve` falls back to the
    exact FK's nearest assembly mode elsewhere).
    """
    theta = model.robot.ik(euler, working_mode, on_invalid="nan")
    reach = np.isfinite(theta).all(-1)  # any robot: poses of the box it cannot reach
    theta, euler = theta[reach], np.asarray(euler)[reach]
    if refine:
        pose, ok = model.solve(theta, working_mode, refine=True, on_invalid="nan",
                               return_converged=True)
    else:
        pose, ok = model.predict(theta, working_mode), np.ones(len(theta), bool)
    good = np.isfinite(pose).all(-1)
    geo = geodesic_distance(pose[good], euler[good])
    per = np.abs(wrap_angle(pose[good] - euler[good]))
    out: dict[str, Any] = {
        "working_mode": working_mode, "n": len(euler), "refined": refine,
        "geodesic_deg": error_statistics(np.rad2deg(geo)),
        "per_angle_deg": {name: error_statistics(np.rad2deg(per[:, i]))
                          for i, name in enumerate(("phi", "theta", "psi"))},
    }
    if refine:
        out["converged_fraction"] = float(ok.mean())
        out["max_error_rad"] = float(geo.max()) if geo.size else float("nan")
        # from the network's answer alone, without the exact-FK fallback of solve()
        _, newton = model.solve(theta, working_mode, on_invalid="nan", return_converged=True,
                                fallback_radius=0.0)
        out["newton_converged_fraction"] = float(newton.mean())
    return out


def error_vs_singularity(model: Any, euler: Array, working_mode: int = 0,
                         edges: tuple[float, ...] = (0.0, 0.15, 0.25, 0.4, 0.6, np.inf),
                         ) -> list[dict[str, float]]:
    """Geodesic network error (deg) binned by the pose's distance to the singular set (rad)."""
    theta = model.robot.ik(euler, working_mode)
    geo = np.rad2deg(geodesic_distance(model.predict(theta, working_mode), euler))
    dist = model.robot.distance_to_singularity(euler)
    rows = []
    for lo, hi in itertools.pairwise(edges):
        sel = (dist >= lo) & (dist < hi)
        if sel.any():
            rows.append({"distance_from": lo, "distance_to": hi, "n": int(sel.sum()),
                         **error_statistics(geo[sel])})
    return rows
