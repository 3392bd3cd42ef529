"""Figures of trajectories and of the paper (matplotlib, Agg-safe).

Every ``plot_*`` function returns a :class:`matplotlib.figure.Figure`;
:func:`save_figure` writes it atomically as PNG and/or SVG.
"""

from __future__ import annotations

import io
import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_write
from ..trajectory.joint import JointTrajectory
from ..trajectory.profiles import avoidance_term

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d import Axes3D

    from ..neural.fk import NeuralFK
    from ..planner.measures import PathStats
    from ..planner.result import PlanResult

__all__ = [
    "plot_avoidance_term",
    "plot_detour_geometry",
    "plot_joint_trajectory",
    "plot_kci",
    "plot_neural_comparison",
    "plot_path_3d",
    "plot_singular_set",
    "plot_training_performance",
    "save_figure",
]

_JOINT_COLORS = ("tab:blue", "tab:orange", "tab:green")


def _text(label: str, limit: int = 40) -> str:
    """A user's text (a ball's name) for matplotlib: its mathtext marker ``$`` escaped,
    control characters shown as escapes, shortened to ``limit`` characters."""
    from .._text import printable

    text = printable(label)
    text = text if len(text) <= limit else text[: limit - 3] + "..."
    return text.replace("$", r"\$")


def new_figure(rows: int, cols: int, size: tuple[float, float]) -> Figure:
    """A matplotlib Figure (no pyplot state) of ``rows`` x ``cols`` axes, ``size`` inches."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    fig.subplots(rows, cols, squeeze=False)
    return fig


def save_figure(fig: Figure, stem: str | os.PathLike[str],
                formats: Iterable[str] = ("png", "svg"), dpi: int = 130) -> list[Path]:
    """Write ``fig`` to ``stem.png`` / ``stem.svg`` atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    stem : str or path-like
        The files' path without the suffix.
    formats : iterable of str
        Matplotlib formats, each one file.
    dpi : int
        Resolution of raster formats.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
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
        Which of the paper's figures.
    samples : int
        Points on tau* in [0, 1].

    Returns
    -------
    matplotlib.figure.Figure
        Not managed by pyplot (safe in threads and servers); save it with
        :func:`save_figure`.
    """
    panels = {"fig8": (0, 1), "fig9": (2, 3), "both": (0, 1, 2, 3)}[which]
    names = ["displacement S*", "velocity dS*/dtau*", "acceleration d2S*/dtau*2",
             "jerk d3S*/dtau*3"]
    tau = np.linspace(0.0, 1.0, samples)
    fig = new_figure(1, len(panels), (3.6 * len(panels), 3.0))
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
    """Joint position, velocity, acceleration and jerk over time; detour windows shaded.

    Parameters
    ----------
    traj : JointTrajectory
        The motion.
    rate_hz : float
        Samples per second of the curves.
    title : str, optional
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        Not managed by pyplot (safe in threads and servers); save it with
        :func:`save_figure`.
    """
    s = traj.sample(rate_hz)
    fig = new_figure(4, 1, (8.0, 8.5))
    labels = [("position", "rad"), ("velocity", "rad/s"), ("acceleration", "rad/s^2"),
              ("jerk", "rad/s^3")]
    for ax, (name, unit) in zip(fig.axes, labels, strict=True):
        data = getattr(s, name)
        for j in range(3):
            ax.plot(s.time, data[:, j], color=_JOINT_COLORS[j], label=f"theta{j + 1}")
        for d in traj.detours:
            ax.axvspan(d.start_time, d.end_time, color="tab:red", alpha=0.08)
        for tv in traj.via_times:
            ax.axvline(tv, color="tab:green", ls=":", lw=1)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    fig.axes[0].legend(loc="best", fontsize=8)
    fig.axes[-1].set_xlabel("time [s]")
    if len(traj.via):
        fig.axes[0].plot(traj.via_times, traj.via, "D", color="tab:green", ms=4)
    fig.suptitle(title or "Joint trajectory (shaded: avoidance windows"
                 + (", dotted: via times)" if len(traj.via) else ")"))
    return fig


def plot_torques(torques: dict[str, Any]) -> Figure:
    """Actuator torques along the plan (and their gravity part), with the limit.

    Parameters
    ----------
    torques : dict
        ``plan.json``'s ``torques``: ``times`` (n,), ``torque`` and ``gravity_torque``
        (n, 3) N m, ``max_torque`` (3,) or None.

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = np.asarray(torques["times"])
    tau, grav = np.asarray(torques["torque"]), np.asarray(torques["gravity_torque"])
    fig = new_figure(1, 1, (8.0, 3.6))
    ax = fig.axes[0]
    for j in range(3):
        ax.plot(t, tau[:, j], color=_JOINT_COLORS[j], label=f"theta{j + 1}")
        if np.any(grav):
            ax.plot(t, grav[:, j], color=_JOINT_COLORS[j], ls=":", lw=1)
    lim = torques.get("max_torque")
    if lim is not None:
        for j in range(3):
            for sign in (1, -1):
                ax.axhline(sign * lim[j], color=_JOINT_COLORS[j], ls="--", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("actuator torque [N m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Actuator torques (dotted: the gravity part; dashed: max_torque)")
    return fig


def plot_simulation(sim: Any) -> Figure:
    """A plan replayed in MuJoCo: the joints' tracking error and the applied torques.

    Parameters
    ----------
    sim : spmkit.integrations.mujoco.Simulation

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = new_figure(2, 1, (8.0, 5.5))
    err = sim.simulated - sim.planned
    mid = 0.5 * (sim.times[1:] + sim.times[:-1])
    for j in range(3):
        fig.axes[0].plot(sim.times, err[:, j], color=_JOINT_COLORS[j], label=f"theta{j + 1}")
        fig.axes[1].plot(mid, sim.torque[:, j] + sim.feedback[:, j], color=_JOINT_COLORS[j])
        fig.axes[1].plot(mid, sim.feedback[:, j], color=_JOINT_COLORS[j], ls=":", lw=1)
    fig.axes[0].set_ylabel("MuJoCo - plan [rad]")
    fig.axes[1].set_ylabel("torque [N m]")
    fig.axes[1].set_xlabel("time [s]")
    fig.axes[0].legend(loc="best", fontsize=8)
    for ax in fig.axes:
        ax.grid(alpha=0.3)
    fig.suptitle("The plan in MuJoCo: tracking error (top), applied torque (bottom; dotted: "
                 "the PD's part)")
    return fig


#: The boxes of the procedure (Fig. 11): (text, x, y); arrows join them in order.
_PROCEDURE = (
    ("start and goal poses\n-> IK (working mode)", 0.5, 0.95),
    ("4-5-6-7 joint path, Eq. (9)", 0.5, 0.83),
    ("sample at planner.rate;\nFK (network + Newton, raw network, or exact)", 0.5, 0.70),
    ("conflicts: inside a ball,\nKCI < min_kci, or no continuous FK", 0.5, 0.56),
    ("verify: exact FK, certified\nbetween samples, C3, endpoints", 0.5, 0.40),
    ("plan: trajectory + detours\n(success only if verified)", 0.5, 0.24),
    ("window at the first conflict;\nplane P (Eq. 14) through its position", 0.15, 0.40),
    ("screen deflections in P, then SQP over\nL = 10, 20, ... (Eqs. 13/17-18, 16)",
     0.15, 0.24),
    ("add the S* detour (Eq. 16);\nnone found: backtrack or fail", 0.15, 0.08),
)


def plot_procedure() -> Figure:
    """The planning procedure as a flowchart (the paper's Fig. 11), as spmkit runs it."""
    fig = new_figure(1, 1, (9.0, 7.5))
    ax = fig.axes[0]
    ax.set_axis_off()
    ax.set_xlim(-0.02, 0.82)
    ax.set_ylim(0.0, 1.02)
    box = {"boxstyle": "round,pad=0.4", "facecolor": "#eef3fa", "edgecolor": "#4a6fa5"}
    boxes = [ax.text(x, y, text, ha="center", va="center", fontsize=8.5, bbox=box)
             for text, x, y in _PROCEDURE]

    def arrow(a: int, b: int, start: tuple[float, float] = (0.5, 0.0),
              end: tuple[float, float] = (0.5, 1.0), style: str = "arc3",
              label: str = "", at: tuple[float, float] = (0.0, 0.0)) -> None:
        # points are fractions of the two boxes' frames: arrows run from edge to edge
        ax.annotate("", xy=end, xycoords=boxes[b], xytext=start, textcoords=boxes[a],
                    arrowprops={"arrowstyle": "-|>", "color": "#333", "shrinkA": 4,
                                "shrinkB": 4, "connectionstyle": style})
        if label:
            ax.text(*at, label, fontsize=8, color="#a33", ha="center", va="center")

    for k in range(3):
        arrow(k, k + 1)
    arrow(3, 4, label="none", at=(0.54, 0.48))
    arrow(4, 5)
    arrow(3, 6, start=(0.0, 0.5), style="angle,angleA=180,angleB=90,rad=0",
          label="conflict", at=(0.25, 0.58))
    arrow(6, 7)
    arrow(7, 8)
    arrow(8, 2, start=(1.0, 0.5), end=(0.15, 0.0), style="angle,angleA=0,angleB=-90,rad=0",
          label="re-sample", at=(0.44, 0.12))
    ax.set_title("Fig. 11: trajectory planning procedure (spmkit.planner.plan)")
    return fig


# ---------------------------------------------------------------- planner figures
def _ball_wire(ax: Axes3D, center: tuple[float, float, float], radius: float,
               color: str) -> None:
    u, v = np.mgrid[0:2 * np.pi:16j, 0:np.pi:9j]
    c = np.asarray(center)
    ax.plot_wireframe(c[0] + radius * np.cos(u) * np.sin(v), c[1] + radius * np.sin(u) * np.sin(v),
                      c[2] + radius * np.cos(v), color=color, linewidth=0.4, alpha=0.6)


def plot_path_3d(result: PlanResult, paths: tuple[PathStats, PathStats] | None = None
                 ) -> Figure:
    """The paper's Fig. 12: original and planned paths in Euler space, with all balls.

    Parameters
    ----------
    result : PlanResult
        The plan.
    paths : (PathStats, PathStats), optional
        The planned and base paths' samples (default:
        :func:`~spmkit.planner.result.report_paths`).

    Returns
    -------
    matplotlib.figure.Figure
        Not managed by pyplot; save it with :func:`save_figure`.
    """
    from ..planner.result import report_paths

    s = result.scenario
    fig = new_figure(1, 1, (7.5, 6.5))
    fig.clf()
    ax = fig.add_subplot(projection="3d")
    planned, baseline = paths if paths is not None else report_paths(result)
    base, new = baseline.poses, planned.poses
    ax.plot(*base.T, color="0.5", ls="--", label="base path through the via poses"
            if len(result.trajectory.via) else f"straight {result.trajectory.profile} path")
    ax.plot(*new.T, color="tab:blue", lw=2, label="planned path")
    ax.scatter(*new[0], color="k", marker="o", label="start")
    ax.scatter(*new[-1], color="k", marker="^", label="goal")
    via = np.asarray(result.via["poses"]).reshape(-1, 3)
    if len(via):
        ax.scatter(*via.T, color="tab:green", marker="D", s=30, label="via poses")
    shown = [s.balls[row["index"]] for row in planned.closest_balls(MAX_BALL_WIRES)]
    for b in shown:
        color = "tab:red" if b.kind == "obstacle" else "tab:purple"
        _ball_wire(ax, b.center, b.radius, color)
        if b.kind != "obstacle":
            ax.scatter(*b.center, color=color, marker="x")
    lo = np.minimum(base.min(0), new.min(0)) - 0.15
    hi = np.maximum(base.max(0), new.max(0)) + 0.15
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_xlabel("phi [rad]")
    ax.set_ylabel("theta [rad]")
    ax.set_zlabel("psi [rad]")
    ax.legend(loc="upper left", fontsize=8)
    more = len(s.balls) - len(shown)
    ax.set_title("Optimal path in Euler space (red: obstacles, purple: singular points)"
                 + (f"\nthe {len(shown)} balls closest to the path of {len(s.balls)}" if more
                    else ""), fontsize=10 if more else None)
    return fig


MAX_BALL_CURVES = 12  #: plot_kci draws the clearance of at most this many (the closest) balls
MAX_BALL_WIRES = 40  #: plot_path_3d draws at most this many balls (the closest to the path)


def plot_kci(result: PlanResult, paths: tuple[PathStats, PathStats] | None = None) -> Figure:
    """KCI and clearance along the straight and the planned paths.

    Parameters
    ----------
    result : PlanResult
        The plan.
    paths : (PathStats, PathStats), optional
        The planned and base paths' samples (default:
        :func:`~spmkit.planner.result.report_paths`).

    Returns
    -------
    matplotlib.figure.Figure
        Not managed by pyplot; save it with :func:`save_figure`.
    """
    from ..planner.result import report_paths

    s = result.scenario
    new, base = paths if paths is not None else report_paths(result)
    fig = new_figure(2, 1, (8.0, 6.0))
    ax = fig.axes[0]
    ax.plot(base.times, base.kci, color="0.5", ls="--", label="straight path")
    ax.plot(new.times, new.kci, color="tab:blue", label="planned path")
    if s.options.min_kci is not None:
        ax.axhline(s.options.min_kci, color="tab:red", lw=0.8, label="min_kci")
    ax.set_ylabel("KCI = 1/cond2(K^-1 J)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax = fig.axes[1]
    from ..metrics import ball_distance

    shown = new.closest_balls(MAX_BALL_CURVES)
    for row in shown:
        b = s.balls[row["index"]]
        d = ball_distance(new.poses, b, s.options.distance) - b.radius
        ax.plot(new.times, d, lw=1, label=_text(s.ball_label(row["index"])))
    if len(s.balls) > len(shown):
        ax.set_title(f"the {len(shown)} closest of {len(s.balls)} balls", fontsize=8)
    ax.axhline(s.options.clearance, color="k", lw=0.8)
    ax.set_ylim(-0.05, 0.4)
    ax.set_ylabel("clearance [rad]")
    ax.set_xlabel("time [s]")
    if s.balls:
        ax.legend(fontsize=6, ncol=3)
    else:
        ax.text(0.5, 0.5, "no obstacles or singular points", transform=ax.transAxes,
                ha="center", va="center", color="0.4")
    ax.grid(alpha=0.3)
    for a in fig.axes:
        for d in result.trajectory.detours:
            a.axvspan(d.start_time, d.end_time, color="tab:red", alpha=0.07)
        for tv in result.trajectory.via_times:
            a.axvline(tv, color="tab:green", ls=":", lw=1)
    return fig


def plot_detour_geometry(result: PlanResult, index: int = 0) -> Figure:
    """The paper's Fig. 10: one detour in joint space, with the plane P of Eq. (14).

    Parameters
    ----------
    result : PlanResult
        A plan with at least ``index + 1`` detours.
    index : int
        Which detour.

    Returns
    -------
    matplotlib.figure.Figure
        Not managed by pyplot (safe in threads and servers); save it with
        :func:`save_figure`.
    """
    traj = result.trajectory
    d = traj.detours[index]
    t = np.linspace(d.start_time, d.end_time, 200)
    others = [x for x in traj.detours if x is not d]
    before = traj.with_detours(others).at(t)
    after = traj.at(t)
    fig = new_figure(1, 1, (7.0, 6.0))
    fig.clf()
    ax = fig.add_subplot(projection="3d")
    ax.plot(*before.T, color="0.5", ls="--", label="path before the detour")
    ax.plot(*after.T, color="tab:blue", lw=2, label="path with the detour")
    k = int(np.argmax(np.linalg.norm(after - before, axis=1)))
    tangent = traj.with_detours(others).at(t[k], 1)
    n = tangent / np.linalg.norm(tangent)
    a = np.cross(n, [0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    size = 1.5 * np.linalg.norm(after[k] - before[k]) + 1e-3
    corners = np.array([before[k] + size * (i * a + j * b) for i, j in
                        ((-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1))])
    ax.plot(*corners.T, color="tab:green", lw=1, label="plane P (Eq. 14)")
    for p0, p1, name in ((after[0], after[k], "L1"), (before[k], after[k], "L2"),
                         (after[k], after[-1], "L3")):
        ax.plot(*np.stack([p0, p1]).T, color="tab:orange", lw=1)
        m = (p0 + p1) / 2
        ax.text(m[0], m[1], m[2], name, color="tab:orange")
    ax.set_xlabel("theta1 [rad]")
    ax.set_ylabel("theta2 [rad]")
    ax.set_zlabel("theta3 [rad]")
    w = d.weights
    ax.set_title(f"Detour {index + 1} in joint space: L = {d.amplitude:g}, "
                 f"(alpha, beta, gamma) = ({w[0]:.3g}, {w[1]:.3g}, {w[2]:.3g})", fontsize=9)
    ax.legend(fontsize=8)
    return fig


def plot_singular_set(limit: float = np.pi, samples: int = 200) -> Figure:
    """The paper's Fig. 7: the Agile Eye's singular set in ZYX Euler space.

    It is the six curves v_i = +-u_i; in Euler coordinates: {cos(phi) = 0,
    sin(psi) = 0} and {sin(phi) = 0, cos(psi) = 0} (lines along theta), and the
    planes cos(theta) = 0 (where the ZYX chart itself degenerates).

    Parameters
    ----------
    limit : float
        Half-width (rad) of the Euler box drawn.
    samples : int
        Points along each curve.

    Returns
    -------
    matplotlib.figure.Figure
        Not managed by pyplot (safe in threads and servers); save it with
        :func:`save_figure`.
    """
    fig = new_figure(1, 1, (7.0, 6.0))
    fig.clf()
    ax = fig.add_subplot(projection="3d")
    th = np.linspace(-limit, limit, samples)
    for f in (-np.pi / 2, np.pi / 2):
        for p in (0.0, np.pi, -np.pi):
            if abs(p) <= limit:
                ax.plot(np.full_like(th, f), th, np.full_like(th, p), color="tab:purple")
    for f in (0.0, np.pi, -np.pi):
        for p in (-np.pi / 2, np.pi / 2):
            if abs(f) <= limit:
                ax.plot(np.full_like(th, f), th, np.full_like(th, p), color="tab:red")
    g = np.linspace(-limit, limit, 13)
    gf, gp = np.meshgrid(g, g)
    for t in (-np.pi / 2, np.pi / 2):
        ax.plot_wireframe(gf, np.full_like(gf, t), gp, color="tab:blue", linewidth=0.3)
    ax.set_xlabel("phi [rad]")
    ax.set_ylabel("theta [rad]")
    ax.set_zlabel("psi [rad]")
    ax.set_title("Type II (= I = III) singularities of the Agile Eye\n"
                 "purple: cos(phi)=0, sin(psi)=0; red: sin(phi)=0, cos(psi)=0; "
                 "blue: cos(theta)=0", fontsize=9)
    return fig


# ---------------------------------------------------------------- neural figures
def plot_neural_comparison(model: NeuralFK, n: int = 300, seed: int = 1,
                           working_mode: int = 0) -> list[Figure]:
    """The paper's Figs. 3, 4 and 5: exact vs network poses in 3D, (phi, theta), (phi, psi).

    Parameters
    ----------
    model : NeuralFK
        The networks compared with the exact FK.
    n : int
        Random poses of the model's workspace.
    seed : int
        Seed of the poses.
    working_mode : int
        The working mode compared.

    Returns
    -------
    list of matplotlib.figure.Figure
        Figs. 3, 4 and 5.
    """
    rng = np.random.default_rng(seed)
    exact = model.workspace.sample(n, rng)
    net = model.predict(model.robot.ik(exact, working_mode), working_mode)
    fig3 = new_figure(1, 1, (6.5, 6.0))
    fig3.clf()
    ax = fig3.add_subplot(projection="3d")
    ax.scatter(*exact.T, s=12, facecolors="none", edgecolors="tab:blue", label="exact (IK data)")
    ax.scatter(*net.T, s=5, color="tab:red", marker="x", label="network")
    ax.set_xlabel("phi")
    ax.set_ylabel("theta")
    ax.set_zlabel("psi")
    ax.legend(fontsize=8)
    ax.set_title("Exact vs network FK on test poses (Fig. 3)")
    figs = [fig3]
    for j, name, num in ((1, "theta", 4), (2, "psi", 5)):
        f = new_figure(1, 1, (6.0, 5.0))
        ax = f.axes[0]
        ax.scatter(exact[:, 0], exact[:, j], s=14, facecolors="none", edgecolors="tab:blue",
                   label="exact")
        ax.scatter(net[:, 0], net[:, j], s=5, color="tab:red", marker="x", label="network")
        ax.set_xlabel("phi [rad]")
        ax.set_ylabel(f"{name} [rad]")
        ax.legend(fontsize=8)
        ax.set_title(f"Exact vs network, (phi, {name}) projection (Fig. {num})")
        figs.append(f)
    return figs


def plot_training_performance(model: NeuralFK) -> Figure:
    """The paper's Fig. 6: training and test MSE per epoch (from the model's metadata).

    Parameters
    ----------
    model : NeuralFK
        A model whose metadata holds its training history.

    Returns
    -------
    matplotlib.figure.Figure
        Not managed by pyplot (safe in threads and servers); save it with
        :func:`save_figure`.
    """
    hist = model.metadata["history"]["0"]
    fig = new_figure(1, 1, (6.5, 4.5))
    ax = fig.axes[0]
    ax.semilogy(hist["train"]["epoch"], hist["train"]["mse"], label="train")
    if hist["test"]["mse"]:
        ax.semilogy(hist["test"]["epoch"], hist["test"]["mse"], label="test")
    ax.axhline(9.97717e-5, color="k", lw=0.8, ls=":", label="paper's final MSE 9.97717e-5")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE [rad^2]")
    ax.set_title(f"Training performance: {model.metadata.get('kind', '')} "
                 f"({hist['stop_reason']}, {hist['epochs']} epochs)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    return fig
