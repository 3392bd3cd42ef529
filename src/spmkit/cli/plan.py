"""``spmkit plan``: plan scenarios, one or a batch."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .._text import printable
from ..errors import SpmkitError
from ..planner.sizes import EXPORT_RATE
from .common import (
    EXIT_INFEASIBLE,
    EXIT_OK,
    EXIT_USAGE,
    UsageError,
    add_planning_options,
    emit,
    load_scenario,
    num_text,
    progress,
    robot_spec,
    scenario_paths,
    short,
    worker_count,
)

__all__ = ["plan_file", "register", "run", "summary"]


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """The ``plan`` sub-command's arguments."""
    p = sub.add_parser("plan", parents=[common],
                       help="plan a trajectory (default: the bundled paper scenario)")
    p.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                   help="TOML scenario files or folders of them (run in parallel)")
    p.add_argument("--out", default="spmkit-out", help="output folder (default: ./spmkit-out)")
    add_planning_options(p)
    p.add_argument("--jobs", type=int, default=-1,
                   help="parallel workers for batches (default -1: all CPUs; capped by the "
                        "CPUs and the number of scenarios)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG/SVG figures")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run every scenario on this Dask cluster (dask scheduler + dask "
                        "worker; needs spmkit[dask]) instead of local processes")
    p.add_argument("--robot", metavar="FILE.toml",
                   help="plan for this file's robot (its [robot] table replaces the "
                        "scenarios')")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plan one scenario or a batch and write the outputs; the exit code (1: no plan)."""
    from .._io import check_batch_folder, check_output_folder
    from ..batch import error_row

    paths = scenario_paths(args.scenarios)
    if args.robot is not None:
        robot_spec(args.robot)  # a wrong --robot: one line, before any work
    # one scenario file: its outputs go into --out itself; a folder of scenarios or several
    # files (a batch): each scenario's into --out/<file stem>, replaced alone
    batch = len(paths) > 1 or any(Path(item).is_dir() for item in args.scenarios)
    if not batch:
        out = check_output_folder(args.out)
        folders = [out]
    else:
        worker_count(args.jobs, len(paths))  # a bad --jobs: one line, before anything
        out = check_batch_folder(args.out)
        names = [p.stem for p in paths]
        if len(set(names)) != len(names):
            raise UsageError("scenario file names must be unique within a batch")
        bad = [p for p in paths if p.stem.strip(". ") == ""]
        if bad:
            raise UsageError(f"{bad[0]}: a scenario file name must give a folder name "
                             "(its stem is empty or dots)")
        folders = [check_output_folder(out / p.stem) for p in paths]
    rows_by_path: dict[Path, dict[str, Any]] = {}
    todo = []
    for p, folder in zip(paths, folders, strict=True):  # every scenario is validated first
        try:
            todo.append((p, folder, load_scenario(p, args.rate, args.robot)))
        except SpmkitError as exc:
            if not batch:
                raise
            rows_by_path[p] = error_row(p, folder, exc)  # a bad one is its own row
    if batch:  # written beside each other, moved in together: Ctrl-C leaves --out as it was
        from .._io import batch_transaction

        with batch_transaction(out) as staging:
            done = run_plans(args, [(p, staging / f.name, sc) for p, f, sc in todo], False)
        for row, (_, folder, _) in zip(done, todo, strict=True):
            row["out"] = str(folder)
    else:
        done = run_plans(args, todo, True)
    rows_by_path.update(zip([t[0] for t in todo], done, strict=True))
    rows = [rows_by_path[p] for p in paths]
    emit(args, {"plans": rows}, summary(rows))
    errors = [r for r in rows if r.get("error")]
    failed = [r for r in rows if not r["success"] and not r.get("error")]
    bad = errors or failed
    if bad:
        first = bad[0]
        what = f"error in {first['scenario']}: {first['error']}" if errors else (
            f"no feasible plan for {first['name']}: {first['reason']}")
        print(f"spmkit: {short(what)}" + (f" (and {len(bad) - 1} more)" if len(bad) > 1
                                           else ""), file=sys.stderr)
        return EXIT_USAGE if errors else EXIT_INFEASIBLE
    return EXIT_OK


def plan_file(path: Path, out_dir: Path, fk: str | None, rate: float | None,
              figures: bool, robot: str | None = None, scenario: Any = None) -> dict[str, Any]:
    """Plan the scenario file ``path`` and write all outputs into ``out_dir``.

    The unit of work of ``spmkit plan`` (one task per scenario in a batch);
    returns the summary row (JSON-serialisable).  ``out_dir`` is replaced whole
    when the outputs are complete (see :func:`spmkit.report.outputs.write_plan_outputs`).
    ``scenario``: the file's scenario, already loaded (with the overrides).
    """
    from ..batch import result_row
    from ..planner import plan
    from ..report.outputs import write_plan_outputs

    if scenario is None:
        scenario = load_scenario(path, rate, robot)
    result = plan(scenario, fk=fk)
    write_plan_outputs(result, out_dir, rate=max(scenario.options.rate, EXPORT_RATE),
                       figures=figures)
    return result_row(path, out_dir, result)


def plan_task(k: int, path: Path, out_dir: Path, fk: str | None, rate: float | None,
               figures: bool, robot: str | None = None) -> tuple[int, dict[str, Any]]:
    """:func:`plan_file` that reports a user mistake (or an I/O error) as its row."""
    from ..batch import error_row

    try:
        return k, plan_file(path, out_dir, fk, rate, figures, robot)
    except (SpmkitError, OSError) as exc:
        return k, error_row(path, out_dir, exc)
    except Exception as exc:  # a bug shows in its own row; the other scenarios go on
        return k, error_row(path, out_dir, RuntimeError(
            f"internal error ({type(exc).__name__}: {exc}); please report it"))


def summary(rows: list[dict[str, Any]]) -> str:
    """The text summary of planned scenarios (their rows), one block each."""
    lines = []
    for r in rows:
        name = printable(r["name"])  # user text: its control characters escaped
        if r.get("error"):
            lines.append(f"{name}: ERROR: {short(r['error'], 2000)}")
            continue
        head = (f"{name}: {'feasible, verified' if r['success'] else 'NO FEASIBLE PLAN'} "
                f"(fk={r['fk']}, {r['wall_time_s']:.2f} s) -> {printable(r['out'])}")
        lines.append(head)
        lines += [f"  note: {short(note, 2000)}" for note in r.get("notes", ())]
        if not r["success"]:
            lines.append(f"  reason: {short(r['reason'], 2000)}")
            continue
        if r["detours"]:
            lines.append("  detour  t0*[s]  T*[s]       L     alpha      beta     gamma  "
                         "meanKCI  avoids")
        else:
            lines.append(f"  no detour needed: the straight {r.get('profile', '4-5-6-7')} "
                         "path is free")
        for k, d in enumerate(r["detours"], 1):
            lines.append(f"  {k:6d}  {d['t0']:6.3f}  {d['T_star']:5.2f}  {d['L']:6g}  "
                         f"{d['alpha']:8.4f}  {d['beta']:8.4f}  {d['gamma']:8.4f}  "
                         f"{d['mean_kci_window']:7.4f}  {printable(d['avoids'])}")
        clearance = ("no obstacles or singular points" if r["min_clearance"] is None
                     else f"min clearance {r['min_clearance']:.4f} rad")
        lines.append(f"  {clearance}, KCI min {num_text(r['min_kci'], '.4f')} "
                     f"mean {num_text(r['mean_kci'], '.4f')}, joint path length "
                     f"{num_text(r['joint_path_length'], '.4f')} rad")
        machine = []
        if r.get("limits"):
            machine.append(f"duration {r['duration']:.4g} s, peak / limit: " + ", ".join(
                f"{k.removeprefix('max_')} {v:.3f}" for k, v in r["limits"].items()))
        if r.get("min_joint_margin") is not None:
            machine.append(f"min joint margin {r['min_joint_margin']:.4f} rad")
        if r.get("min_interference_distance") is not None:
            unit = printable(r.get("unit") or "")
            certified = r.get("certified_min_interference_distance")
            machine.append(f"min interference distance {r['min_interference_distance']:.4g} "
                           f"{unit} at the samples".replace("  ", " ")
                           + (f" (certified >= {certified:.4g} {unit} between them)".replace(
                               "  ", " ") if certified is not None else ""))
        if machine:
            lines.append("  " + "; ".join(machine))
    return "\n".join(lines)


def run_plans(args: argparse.Namespace, todo: list[tuple[Path, Path, Any]], single: bool
               ) -> list[dict[str, Any]]:
    """Plan every (path, output folder, scenario) of ``todo``: on a Dask cluster
    (``--scheduler``), here (``single``: one scenario), or in ``--jobs`` local processes;
    the rows in order."""
    figures = not args.no_figures
    if args.scheduler is not None:
        from ..batch import connect, plan_on_dask

        client = connect(args.scheduler)  # no cluster: one line and exit 2, before any work
        try:
            with progress(args, len(todo)) as bar:
                done = plan_on_dask(todo, args.scheduler, fk=args.fk, figures=figures,
                                    on_done=lambda row: bar.update(), client=client)
        finally:
            client.close()
    elif single:
        p, folder, scenario = todo[0]
        done = [plan_file(p, folder, args.fk, args.rate, figures, args.robot, scenario)]
    else:
        workers = worker_count(args.jobs, max(len(todo), 1))
        tasks = [(k, p, folder, args.fk, args.rate, figures, args.robot)
                 for k, (p, folder, _) in enumerate(todo)]
        done_by_k: dict[int, dict[str, Any]] = {}
        with progress(args, len(tasks)) as bar:
            if workers == 1 or len(todo) <= 1:
                results: Any = (plan_task(*t) for t in tasks)
            else:
                from joblib import Parallel, delayed

                results = Parallel(n_jobs=workers, return_as="generator_unordered")(
                    delayed(plan_task)(*t) for t in tasks)
            for k, row in results:
                done_by_k[k] = row
                bar.update()
        done = [done_by_k[k] for k in range(len(tasks))]
    return done
