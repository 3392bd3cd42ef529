"""Figures of trajectories and of the paper (matplotlib, Agg-safe).

Every ``plot_*`` function returns a :class:`matplotlib.figure.Figure`;
:func:`save_figure` writes it atomically as PNG and/or SVG.
"""

from __future__ import annotations

import io
import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._io import atomic_write
from ..trajectory.joint import JointTrajectory
from ..trajectory.profiles import avoidance_term

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["plot_avoidance_term", "plot_joint_trajectory", "save_figure"]

_JOINT_COLORS = ("tab:blue", "tab:orange", "tab:green")


def _figure(rows: int, cols: int, size: tuple[float, float]) -> Figure:
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    fig.subplots(rows, cols, squeeze=False)
    return fig


def save_figure(fig: Figure, stem: str | os.PathLike[str],
                formats: Iterable[str] = ("png", "svg"), dpi: int = 130) -> list[Path]:
    """Write ``fig`` to ``stem.png`` / ``stem.svg`` atomically; returns the paths."""
    out = []
    for fmt in formats:
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=dpi)
        out.append(atomic_write(Path(f"{stem}.{fmt}"), lambda f, b=buf: f.write(b.getvalue()),
                                binary=True))
    return out


def plot_avoidance_term(which: str = "both", samples: int = 1001) -> Figure:
    """The paper's Fig. 8 (S* displacement and velocity) and Fig. 9 (acceleration and jerk).

    Parameters
    ----------
    which : {"fig8", "fig9", "both"}
    samples : int
        Points on tau* in [0, 1].
    """
    panels = {"fig8": (0, 1), "fig9": (2, 3), "both": (0, 1, 2, 3)}[which]
    names = ["displacement S*", "velocity dS*/dtau*", "acceleration d2S*/dtau*2",
             "jerk d3S*/dtau*3"]
    tau = np.linspace(0.0, 1.0, samples)
    fig = _figure(1, len(panels), (3.6 * len(panels), 3.0))
    for ax, k in zip(fig.axes, panels, strict=True):
        ax.plot(tau, avoidance_term(tau, k), color="tab:red")
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_xlabel("tau*")
        ax.set_title(names[k])
        ax.grid(alpha=0.3)
    fig.suptitle("Avoidance term S* of Eq. (11) (L = 1): continuous up to the jerk")
    return fig


def plot_joint_trajectory(traj: JointTrajectory, rate_hz: float = 500.0,
                          title: str | None = None) -> Figure:
    """Joint position, velocity, acceleration and jerk over time; detour windows shaded."""
    s = traj.sample(rate_hz)
    fig = _figure(4, 1, (8.0, 8.5))
    labels = [("position", "rad"), ("velocity", "rad/s"), ("acceleration", "rad/s^2"),
              ("jerk", "rad/s^3")]
    for ax, (name, unit) in zip(fig.axes, labels, strict=True):
        data = getattr(s, name)
        for j in range(3):
            ax.plot(s.time, data[:, j], color=_JOINT_COLORS[j], label=f"theta{j + 1}")
        for d in traj.detours:
            ax.axvspan(d.start_time, d.end_time, color="tab:red", alpha=0.08)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    fig.axes[0].legend(loc="best", fontsize=8)
    fig.axes[-1].set_xlabel("time [s]")
    fig.suptitle(title or "Joint trajectory (shaded: avoidance windows)")
    return fig
