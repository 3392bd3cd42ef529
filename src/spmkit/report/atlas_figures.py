"""Figures of a workspace atlas (:mod:`spmkit.atlas`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .figures import new_figure

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..atlas import SweepResult, WorkspaceMap

__all__ = ["plot_feasibility", "plot_sweep", "plot_workspace_map"]


def plot_workspace_map(wmap: WorkspaceMap, psi: float = 0.0) -> Figure:
    """KCI (0 = unreachable) and distance to singularity on the slice nearest ``psi`` (rad)."""
    k = int(np.argmin(np.abs(np.angle(np.exp(1j * (wmap.psi - psi))))))
    fig = new_figure(1, 2, (11.0, 4.6))
    ext = np.rad2deg([wmap.phi[0], wmap.phi[-1], wmap.theta[0], wmap.theta[-1]])
    a0, a1 = fig.axes
    im = a0.imshow(wmap.kci[:, :, k].T, origin="lower", extent=ext, aspect="auto",
                   vmin=0, vmax=1, cmap="viridis")
    fig.colorbar(im, ax=a0, label="KCI (0: unreachable)")
    a0.set_title(f"working mode {wmap.working_mode}: KCI at psi = "
                 f"{np.rad2deg(wmap.psi[k]):.1f} deg", fontsize=9)
    d = np.rad2deg(wmap.distance[:, :, k].T)
    lim = float(np.nanmax(np.abs(d))) or 1.0
    im = a1.imshow(d, origin="lower", extent=ext, aspect="auto", cmap="RdBu", vmin=-lim,
                   vmax=lim)
    a1.contour(np.rad2deg(wmap.phi), np.rad2deg(wmap.theta), d, levels=[0], colors="k",
               linewidths=0.8)
    fig.colorbar(im, ax=a1, label="distance to the legs' singular set [deg]")
    a1.set_title("distance to singularity (< 0: outside the workspace)", fontsize=9)
    for a in fig.axes[:2]:
        a.set_xlabel("phi [deg]")
        a.set_ylabel("theta [deg]")
    return fig


def plot_feasibility(rows: list[dict[str, Any]]) -> Figure:
    """Start-goal pairs in (phi, theta): green where the planner found a verified plan."""
    fig = new_figure(1, 1, (6.0, 5.0))
    ax = fig.axes[0]
    for r in rows:
        a, b = np.rad2deg(r["start_pose"]), np.rad2deg(r["goal_pose"])
        ax.plot([a[0], b[0]], [a[1], b[1]], color="tab:green" if r["success"] else "tab:red",
                lw=1, alpha=0.8)
        ax.scatter(*a[:2], s=8, color="k")
    ok = sum(r["success"] for r in rows)
    ax.set_title(f"planner feasibility: {ok}/{len(rows)} pairs (green) feasible", fontsize=9)
    ax.set_xlabel("phi [deg]")
    ax.set_ylabel("theta [deg]")
    ax.grid(alpha=0.3)
    return fig


def plot_sweep(sweep: SweepResult) -> Figure:
    """GCI over each pair of swept parameters (best over the others), and its histogram."""
    from ..atlas import GEOMETRY_KEYS

    deg = np.round(np.rad2deg(sweep.geometry), 9)
    varying = [j for j in range(4) if len(np.unique(deg[:, j])) > 1]
    pairs = [(i, j) for n, i in enumerate(varying) for j in varying[n + 1:]]
    cols = max(1, min(3, len(pairs) + 1))
    rows = int(np.ceil((len(pairs) + 1) / cols))
    fig = new_figure(rows, cols, (4.2 * cols, 3.6 * rows))
    gci = np.where(sweep.valid, sweep.gci, np.nan)
    for ax, (i, j) in zip(fig.axes, pairs, strict=False):
        xs, ys = np.unique(deg[:, i]), np.unique(deg[:, j])
        grid = np.full((len(ys), len(xs)), np.nan)
        xi, yi = np.searchsorted(xs, deg[:, i]), np.searchsorted(ys, deg[:, j])
        for x, y, v in zip(xi, yi, gci, strict=True):
            if np.isfinite(v) and not (v <= grid[y, x]):
                grid[y, x] = v
        im = ax.pcolormesh(xs, ys, grid, shading="nearest", cmap="viridis", vmin=0,
                           vmax=np.nanmax(gci) if np.isfinite(gci).any() else 1)
        fig.colorbar(im, ax=ax, label="best GCI")
        ax.set_xlabel(f"{GEOMETRY_KEYS[i]} [deg]")
        ax.set_ylabel(f"{GEOMETRY_KEYS[j]} [deg]")
    ax = fig.axes[len(pairs)]
    ax.hist(gci[np.isfinite(gci)], bins=40, color="tab:blue")
    ax.set_xlabel("GCI (workspace-averaged KCI)")
    ax.set_ylabel("geometries")
    ax.set_title(f"{int(sweep.valid.sum())} of {len(sweep.valid)} geometries exist",
                 fontsize=9)
    for ax in fig.axes[len(pairs) + 1:]:
        ax.set_visible(False)
    return fig
