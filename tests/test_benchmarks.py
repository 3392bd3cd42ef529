"""Every benchmark script runs (issue 32 item 9: ``bench_planner.py`` had rotted after its
first table): each at a tiny size (``SPMKIT_BENCH_SMOKE=1``), to its end, printing its
tables.  Their figures are measured with the full sizes, by hand (README, results page)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted(p.name for p in (ROOT / "benchmarks").glob("bench_*.py"))
#: the extra each script needs beyond the test set's, if any
NEEDS = {"bench_planner.py": "ompl", "bench_dask.py": "distributed",
         "bench_dynamics.py": "mujoco", "bench_online.py": "ruckig",
         "bench_machine.py": "ruckig", "bench_trajectory.py": "ruckig"}


def test_every_script_is_listed():
    assert len(SCRIPTS) >= 12 and "bench_planner.py" in SCRIPTS


@pytest.mark.parametrize("script", SCRIPTS)
def test_a_benchmark_runs_to_its_end(script, tmp_path):
    if script in NEEDS:
        pytest.importorskip(NEEDS[script])
    args = [sys.executable, str(ROOT / "benchmarks" / script)]
    if script == "bench_ab.py":  # old and new: the same tree, once
        src = str(Path(__import__("spmkit").__file__).resolve().parents[1])
        args += [src, src, "--rounds", "1"]
    env = {**os.environ, "SPMKIT_BENCH_SMOKE": "1", "MPLBACKEND": "Agg"}
    res = subprocess.run(args, capture_output=True, text=True, timeout=600, env=env,
                         cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "| " in res.stdout and "Traceback" not in res.stderr, res.stdout[-2000:]
