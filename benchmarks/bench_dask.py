"""A batch of scenarios on Dask (1 and 2 local workers) against local processes.

Run: ``python benchmarks/bench_dask.py [--scenarios 8] [--repeats 3] [--figures]``
(needs ``spmkit[dask]``).

The batch: copies of the bundled paper scenario with avoidance durations
1.0, 1.05, ... s (each plans 3 detours), exact FK, the report without figures
unless ``--figures``.  Dask: a ``distributed.LocalCluster`` of N single-threaded
worker processes, started before the timing (the workers import spmkit on the
first task, which the warm-up run pays).  Baseline, in the same run: the local
path of ``spmkit plan`` (joblib processes, ``--jobs N``).  Also a 10^4-geometry
``spmkit atlas`` sweep on 1 and 2 workers of each kind.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import tempfile
import time
from pathlib import Path

from _common import SMOKE, print_table, size


def batch(folder: Path, n: int) -> list[Path]:
    from spmkit.cli.common import bundled_scenario as _bundled_scenario

    text = _bundled_scenario().read_text()
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(n):
        p = folder / f"s{k:03d}.toml"
        p.write_text(text.replace("avoidance_duration = 1.0",
                                  f"avoidance_duration = {1.0 + 0.05 * k}"))
        paths.append(p)
    return paths


def run_local(paths: list[Path], out: Path, jobs: int, figures: bool) -> float:
    from spmkit.cli import main

    t0 = time.perf_counter()
    argv = ["plan", *map(str, paths), "--out", str(out), "--quiet", "--jobs", str(jobs)]
    with contextlib.redirect_stdout(io.StringIO()):  # the summary is not the benchmark's
        code = main(argv + ([] if figures else ["--no-figures"]))
    assert code == 0, code
    return time.perf_counter() - t0


def run_dask(paths: list[Path], out: Path, client, figures: bool) -> float:
    from spmkit.batch import plan_on_dask
    from spmkit.cli.common import load_scenario as _load_scenario

    t0 = time.perf_counter()
    tasks = [(p, out / p.stem, _load_scenario(p, None)) for p in paths]
    rows = plan_on_dask(tasks, "", fk=None, figures=figures, client=client)
    assert all(r["success"] for r in rows)
    return time.perf_counter() - t0


def sweep(client, jobs: int) -> float:
    from spmkit.atlas import geometry_sweep, sweep_grid

    step = 10 if not SMOKE else 45
    g = sweep_grid({"alpha1": range(40, 131, step), "alpha2": range(40, 131, step),
                    "beta": range(20, 111, step), "gamma": range(0, 91, step)}, degrees=True)
    assert len(g) == (10_000 if not SMOKE else 81)
    return geometry_sweep(g, samples=size(2048, 64), client=client, jobs=jobs).wall_time_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--figures", action="store_true")
    ap.add_argument("--no-sweep", action="store_true")
    args = ap.parse_args()
    if SMOKE:
        args.scenarios, args.repeats = 2, 0
    from distributed import Client, LocalCluster

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        paths = batch(Path(tmp) / "in", args.scenarios)
        med = {}
        for workers in (1, 2):
            times = [run_local(paths, Path(tmp) / f"l{workers}-{r}", workers, args.figures)
                     for r in range(args.repeats + 1)][min(1, args.repeats):]
            med[("local", workers)] = statistics.median(times)
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster, Client(cluster) as client:
                times = [run_dask(paths, Path(tmp) / f"d{workers}-{r}", client, args.figures)
                         for r in range(args.repeats + 1)][min(1, args.repeats):]
                med[("dask", workers)] = statistics.median(times)
                if not args.no_sweep:
                    med[("sweep-dask", workers)] = sweep(client, 1)
            if not args.no_sweep:
                med[("sweep-local", workers)] = sweep(None, workers)
        n = args.scenarios
        for kind in ("local", "dask"):
            one, two = med[(kind, 1)], med[(kind, 2)]
            rows.append((f"{n}-scenario batch, {kind}, 1 worker", f"{one:.2f} s", "-", "-"))
            rows.append((f"{n}-scenario batch, {kind}, 2 workers", f"{two:.2f} s",
                         "< 1 worker", "yes" if two < one else "NO"))
        if not args.no_sweep:
            for kind in ("sweep-local", "sweep-dask"):
                one, two = med[(kind, 1)], med[(kind, 2)]
                rows.append((f"10^4-geometry sweep, {kind[6:]}, 1 worker", f"{one:.1f} s", "-",
                             "-"))
                rows.append((f"10^4-geometry sweep, {kind[6:]}, 2 workers", f"{two:.1f} s",
                             "< 1 worker", "yes" if two < one else "NO"))
    print_table(f"Batches on Dask vs local processes ({args.repeats} repeats after a warm-up; "
                f"sweeps: one run)", rows)


if __name__ == "__main__":
    main()
