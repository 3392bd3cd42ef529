"""``spmkit design``: the SPM to build for a required workspace, certified."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .._text import printable
from .common import EXIT_OK, UsageError, emit, progress, seed_type

__all__ = ["register", "run"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``design`` sub-command's arguments."""
    p = sub.add_parser("design", parents=[common],
                       help="search the geometry for a required workspace and prove it")
    p.add_argument("spec", metavar="SPEC.toml",
                   help="the design problem: [robot] ranges, [workspace], [design]")
    p.add_argument("--out", default="spmkit-design", help="output folder (default "
                                                          "spmkit-design)")
    p.add_argument("--seed", type=seed_type, help="the search's seed (default: the spec's)")
    p.add_argument("--evaluations", type=int,
                   help="the search's budget of designs (default: the spec's, 800)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="evaluate the search's populations on this Dask cluster")
    p.add_argument("--no-figures", action="store_true", help="no figures in the report")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Design, certify and write the outputs; the exit code."""
    from .._io import check_output_folder, output_transaction
    from ..design import load_design, synthesize
    from ..design.spec import MAX_EVALUATIONS
    from ..report.design import write_design_outputs

    out = check_output_folder(args.out)
    path = Path(args.spec)
    if not path.is_file():
        raise UsageError(f"{printable(str(path))}: no such design file")
    if args.evaluations is not None and not 20 <= args.evaluations <= MAX_EVALUATIONS:
        raise UsageError(f"--evaluations must lie in [20, {MAX_EVALUATIONS}]")
    spec = load_design(path)
    client = None
    if args.scheduler is not None:
        from ..batch import connect

        client = connect(args.scheduler)
    budget = args.evaluations or spec.evaluations
    bar = progress(args, budget, "designing", "design")
    try:
        result = synthesize(spec, seed=args.seed, client=client, evaluations=budget,
                            progress=bar.update)
    finally:
        bar.close()
        if client is not None:
            client.close()
    with output_transaction(out) as tmp:
        write_design_outputs(result, tmp, figures=not args.no_figures)
    doc = result.to_dict()
    summary = {"out": str(out), "parameters_deg": doc["parameters_deg"],
               "working_mode": result.working_mode, "objective": doc["objective"],
               "certificate": doc["certificate"], "evaluations": result.evaluations,
               "seed": result.seed, "seconds": result.seconds}
    emit(args, summary, _text(result, out))
    return EXIT_OK


def _text(result: Any, out: Path) -> str:
    """What ``spmkit design`` prints."""
    import math

    p = {k: math.degrees(v) for k, v in result.parameters.items()}
    c = result.certificate
    return "\n".join([
        f"designed -> {printable(str(out))} (design.toml, design.json, scenario.toml, "
        "report.html)",
        "  alpha1 {alpha1:.4f}, alpha2 {alpha2:.4f}, beta {beta:.4f}, gamma {gamma:.4f} deg"
        .format(**p) + f", working mode {result.working_mode}",
        f"  certified over the workspace: {result.spec.objective} "
        f"{'<=' if result.spec.objective == 'max_torque' else '>='} {c.value:.5g} "
        f"(boxes' centres {c.sampled:.5g}); KCI >= {c.min_kci_lower:.5g}"
        + (f"; static torques <= {c.max_torque:.4g} N m" if c.max_torque is not None else "")
        + f"; {c.cells} boxes in {c.seconds:.2f} s",
        f"  {result.evaluations} designs evaluated, seed {result.seed}, {result.seconds:.2f} s"])
