"""The one-page report of a calibration: residual histograms and the parameter table."""

from __future__ import annotations

import base64
import html
import io
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._version import __version__
from .figures import new_figure
from .html import BASE_STYLE, _fmt, _table

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["plot_calibration_residuals", "render_calibration_report"]


def plot_calibration_residuals(before: ArrayLike, after: ArrayLike) -> Figure:
    """Histograms of the normalised closure residuals of the nominal and calibrated robot.

    Parameters
    ----------
    before, after : array_like, shape (N, 3)
        Normalised residuals (one per leg and pose; unit variance where the model and the
        stated noise are right), of the nominal and of the calibrated robot.

    Returns
    -------
    matplotlib.figure.Figure
        Two panels, each with the standard normal density for reference.
    """
    fig = new_figure(1, 2, (9.0, 3.4))
    grid = np.linspace(-6, 6, 241)
    density = np.exp(-grid ** 2 / 2) / np.sqrt(2 * np.pi)
    for ax, values, title in zip(fig.axes, (before, after), ("nominal robot", "calibrated robot"),
                                 strict=True):
        r = np.asarray(values, dtype=np.float64).ravel()
        r = r[np.isfinite(r)]
        if r.size == 0:
            continue
        span = max(6.0, float(np.percentile(np.abs(r), 99)))
        ax.hist(np.clip(r, -span, span), bins=60, range=(-span, span), density=True,
                color="tab:blue" if title.startswith("cal") else "tab:gray", alpha=0.8)
        ax.plot(grid, density, "k--", lw=1, label="N(0, 1)")
        ax.set_title(f"{title}: RMS {np.sqrt(np.mean(r ** 2)):.3g}")
        ax.set_xlabel("normalised closure residual [sigma]")
        ax.legend(loc="upper right", fontsize=8)
    fig.axes[0].set_ylabel("density")
    return fig


def render_calibration_report(summary: dict[str, Any], figure: Figure) -> str:
    """The report page (one self-contained HTML string; the figure embedded as PNG).

    Parameters
    ----------
    summary : dict
        What ``spmkit calibrate --json`` prints.
    figure : matplotlib.figure.Figure
        :func:`plot_calibration_residuals` of the fit.
    """
    buf = io.BytesIO()
    figure.savefig(buf, format="png", dpi=110)
    png = base64.b64encode(buf.getvalue()).decode("ascii")
    rows = [[r["name"], _fmt(r["deviation_deg"]), _fmt(r["std_deg"]),
             "unobservable (value arbitrary)" if r["ci99_deg"] is None else
             f"[{r['ci99_deg'][0]:.4g}, {r['ci99_deg'][1]:.4g}]"] for r in summary["parameters"]]
    pe = summary.get("predicted_error_deg") or {}
    fk = summary.get("fk_error_rms_deg")
    facts = [["poses", summary["poses"]],
             ["outliers (beyond 5 sigma after the fit)",
              ", ".join(str(i) for i in summary["outliers"][:50]) or "none"],
             ["normalised residual RMS: nominal -> calibrated",
              f"{summary['rms_before']:.4g} -> {summary['rms_after']:.4g}"],
             ["FK error RMS of the calibrated robot at the measurements [deg]",
              "no pose converged" if fk is None else f"{fk:.4g}"],
             ["unobservable parameter combinations", summary["unobservable"]],
             ["measurement frames identified", "yes" if summary.get("frames") else "no"]]
    if pe:
        facts.append([f"predicted FK error (1 sigma) over {pe['poses']} workspace poses "
                      "[deg]: median / 95 % / max",
                      f"{_fmt(pe['median'])} / {_fmt(pe['p95'])} / {_fmt(pe['max'])}"])
    sv = summary["singular_values"]
    facts.append(["identification Jacobian: singular values (largest, smallest)",
                  f"{sv[0]:.4g}, {sv[-1]:.4g}" if sv else "-"])
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>spmkit calibration</title>
<style>
{BASE_STYLE}</style></head><body>
<h1>spmkit calibration</h1>
<p>spmkit {html.escape(__version__)}: the calibrated robot is written to
{html.escape(str(summary.get("robot_file", "")))}.</p>
{_table(facts, ["", ""])}
<h2>Residuals</h2>
<figure><img alt="residual histograms" src="data:image/png;base64,{png}"><figcaption>
Closure residuals, each divided by its standard deviation predicted from the stated noise,
of the nominal and of the calibrated robot (outliers included).</figcaption></figure>
<h2>Parameters</h2>
<p>Deviations from the nominal robot, their standard deviations and 99 % intervals
(degrees; frames: rotation vectors, std of a small rotation about each axis).</p>
{_table(rows, ["parameter", "deviation [deg]", "std [deg]", "99 % interval [deg]"])}
</body></html>
"""
