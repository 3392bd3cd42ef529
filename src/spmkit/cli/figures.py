"""``spmkit figures``: the paper's figures."""

from __future__ import annotations

import argparse
from typing import Any

from .._text import printable
from .common import (
    EXIT_OK,
    bundled_scenario,
    emit,
)

__all__ = ["register", "run"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``figures`` sub-command's arguments."""
    p = sub.add_parser("figures", parents=[common], help="regenerate the paper's Figs. 3-12")
    p.add_argument("--out", default="figures")
    p.add_argument("--model", default="paper", choices=["paper", "levenberg-marquardt", "best"],
                   help="network of Figs. 3-6 (default: the paper's)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Regenerate the paper's figures; the exit code."""
    from .._io import check_output_folder, output_transaction
    from ..neural import NeuralFK
    from ..planner import Scenario, plan
    from ..report import figures as F

    out = check_output_folder(args.out)  # replaced whole, with a manifest, never mixed
    result = plan(Scenario.from_file(bundled_scenario()), fk="exact")
    model = NeuralFK.load_default(args.model)
    figs = dict(zip(("fig03_exact_vs_network_3d", "fig04_phi_theta", "fig05_phi_psi"),
                    F.plot_neural_comparison(model), strict=True))
    figs["fig06_training_performance"] = F.plot_training_performance(model)
    figs["fig07_singular_set"] = F.plot_singular_set()
    figs["fig08_avoidance_term"] = F.plot_avoidance_term("fig8")
    figs["fig09_avoidance_term"] = F.plot_avoidance_term("fig9")
    if result.trajectory.detours:  # Fig. 10 shows a detour: the bundled scenario has three
        figs["fig10_detour_geometry"] = F.plot_detour_geometry(result, 0)
    figs["fig11_procedure"] = F.plot_procedure()
    figs["joint_curves"] = F.plot_joint_trajectory(result.trajectory)
    figs["fig12_path_euler"] = F.plot_path_3d(result)
    figs["kci_clearance"] = F.plot_kci(result)
    written = []
    with output_transaction(out) as tmp:
        for name, fig in figs.items():
            written += [str(out / p.name) for p in F.save_figure(fig, tmp / name)]
    emit(args, {"figures": written}, "\n".join(printable(w) for w in written))
    return EXIT_OK
