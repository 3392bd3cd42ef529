"""``spmkit singularities``: a map of the KCI and the singular set."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np

from .._text import printable
from .common import (
    EXIT_OK,
    UsageError,
    emit,
    finite_float,
    positive_float,
    robot_of,
)

__all__ = ["register", "run"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``singularities`` sub-command's arguments."""
    p = sub.add_parser("singularities", parents=[common],
                       help="KCI and singular-set map over a (phi, theta) grid")
    p.add_argument("--out", default="singularities")
    p.add_argument("--points", type=int, default=301, help="grid points per axis")
    p.add_argument("--limit", type=positive_float, default=np.pi / 2, help="grid half-width")
    p.add_argument("--psi", type=finite_float, default=0.3, help="the fixed psi of the map")
    p.add_argument("--degrees", action="store_true")
    p.add_argument("--robot", default="agile-eye",
                   help="a robot file (TOML with a [robot] table) or agile-eye (the default)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the KCI and singular-set map; the exit code."""
    from .._io import atomic_write, check_output_folder, output_transaction
    from ..report.figures import new_figure, save_figure

    robot = robot_of(args.robot)
    n = args.points
    if n < 2 or n > 2000:
        raise UsageError("--points must be in 2..2000")
    out = check_output_folder(args.out)
    lim = np.deg2rad(args.limit) if args.degrees else args.limit
    axis = np.linspace(-lim, lim, n)
    phi, theta = np.meshgrid(axis, axis, indexing="ij")
    psi = np.full_like(phi, np.deg2rad(args.psi) if args.degrees else args.psi)
    euler = np.stack([phi, theta, psi], -1)
    from tqdm import tqdm

    kci = np.empty(phi.shape)
    dist = np.empty(phi.shape)
    for i in tqdm(range(n), desc="KCI map", disable=args.quiet or args.json, file=sys.stderr,
                  leave=False):
        kci[i] = robot.kci(euler[i], on_invalid="nan")  # NaN: no IK (outside the workspace)
        dist[i] = robot.distance_to_singularity(euler[i])
    fig = new_figure(1, 1, (6.5, 5.5))
    ax = fig.axes[0]
    im = ax.pcolormesh(phi, theta, kci, shading="auto", cmap="viridis")
    ax.contour(phi, theta, dist, levels=[0.05], colors="r", linewidths=0.8)
    fig.colorbar(im, ax=ax, label="KCI = 1/cond2(K^-1 J)")
    ax.set_xlabel("phi [rad]")
    ax.set_ylabel("theta [rad]")
    ax.set_title(f"KCI map at psi = {psi.flat[0]:.3f} rad (red: 0.05 rad from singular)")
    with output_transaction(out) as tmp:
        atomic_write(tmp / "kci_map.npz", lambda f: np.savez(
            f, phi=phi, theta=theta, psi=psi, kci=kci, distance_to_singularity=dist,
            robot=json.dumps(robot.metadata())), binary=True)
        saved = save_figure(fig, tmp / "kci_map")
    paths = [str(out / p.name) for p in saved] + [str(out / "kci_map.npz")]
    payload = {"files": paths, "min_kci": float(np.nanmin(kci)) if np.isfinite(kci).any()
               else None}
    emit(args, payload, "\n".join(printable(p) for p in paths))
    return EXIT_OK
