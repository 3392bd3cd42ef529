"""A/B: the same measurements for two source trees, alternating, on one host.

Run: ``python benchmarks/bench_ab.py OLD_SRC NEW_SRC [--rounds 2]`` where each
argument is a ``src`` folder (e.g. of ``git worktree add /tmp/old <rev>``).
Each round runs one subprocess per tree, old first; every subprocess measures
IK, exact FK and the best network on 10^6 poses, the paper plan with the exact
FK (median of 5) and parsing a 10^4-ball scenario (median of 3). A host whose
speed drifts affects both trees alike, so this separates a regression from a
slow day.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

PROBE = r'''
import json, statistics, tempfile, time
from pathlib import Path
import numpy as np
import spmkit
from spmkit import AgileEye, Scenario, plan
from spmkit.neural import NeuralFK, Workspace

import os
SMOKE = os.environ.get("SPMKIT_BENCH_SMOKE", "") == "1"
robot = AgileEye()
e = Workspace.box().sample(2000 if SMOKE else 10**6, np.random.default_rng(0))
th = robot.ik(e)
model = NeuralFK.load_default("best")
paper = Path(spmkit.__file__).parent / "scenarios" / "paper.toml"
scenario = Scenario.from_file(paper).with_options(fk="exact")
centers = np.random.default_rng(1).uniform([-3, -1.5, -3], [3, -1.45, 3],
                                           (100 if SMOKE else 10000, 3))
big = Path(tempfile.mkdtemp()) / "big.toml"
big.write_text(paper.read_text() + "".join(
    f"\n[[obstacles]]\ncenter = [{a:.6f}, {b:.6f}, {c:.6f}]\nradius = 0.01\n"
    for a, b, c in centers))


def median(f, repeats=5):
    repeats = 1 if SMOKE else repeats
    f()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


print(json.dumps({"IK 10^6 [/s]": 1e6 / median(lambda: robot.ik(e)),
                  "FK 10^6 [/s]": 1e6 / median(lambda: robot.fk(th)),
                  "best network 10^6 [/s]": 1e6 / median(lambda: model.predict(th, 0)),
                  "paper plan, exact FK [s]": median(lambda: plan(scenario)),
                  "parse 10^4 balls [s]": median(lambda: Scenario.from_file(big), 3)}))
'''


def run(src: str) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": src, "MPLBACKEND": "Agg"}
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                         text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    results: dict[str, list[dict[str, float]]] = {"old": [], "new": []}
    for _ in range(args.rounds):
        results["old"].append(run(args.old))
        results["new"].append(run(args.new))
    keys = list(results["old"][0])
    print("\n| measurement | old | new |\n| --- | --- | --- |")
    for k in keys:
        cells = [", ".join(f"{r[k]:.3g}" for r in results[w]) for w in ("old", "new")]
        print(f"| {k} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()
