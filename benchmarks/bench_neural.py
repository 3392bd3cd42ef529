"""Neural forward kinematics: batch throughput, with refinement, against the exact closed form.

Run: ``python benchmarks/bench_neural.py``.  The exact closed-form FK (all 4
assembly modes, and the box mode alone) is timed in the same run.  Training
time is read from the shipped models' metadata (``spmkit train --trainer all``
measures and stores it); pass ``--train`` to retrain and time it here.
"""

from __future__ import annotations

import sys

import numpy as np
from _common import median_time, print_table, size, verdict

from spmkit import AgileEye
from spmkit.neural import DEFAULT_MODELS, NeuralFK, Workspace

N = size(1_000_000, 2000)


def main() -> None:
    robot = AgileEye()
    euler = Workspace.box().sample(N, np.random.default_rng(0))
    theta = robot.ik(euler)
    rows = []
    t_exact = median_time(lambda: robot.fk(theta), repeats=5)
    rows.append(("exact closed-form FK (4 modes), 10^6", f"{N / t_exact:.3g} /s", "-", "-"))
    total_train = 0.0
    for kind in DEFAULT_MODELS:
        model = NeuralFK.load_default(kind)
        t_net = median_time(lambda m=model: m.predict(theta), repeats=5)
        t_ref = median_time(lambda m=model: m.solve(theta), repeats=3)
        rows.append((f"{kind}: network only, 10^6", f"{N / t_net:.3g} /s", ">= 2e6",
                     verdict(N / t_net >= 2e6)))
        rows.append((f"{kind}: network + Newton refinement, 10^6", f"{N / t_ref:.3g} /s",
                     ">= 5e5", verdict(N / t_ref >= 5e5)))
        total_train += model.metadata["training_seconds"]
        rows.append((f"{kind}: training time (metadata)",
                     f"{model.metadata['training_seconds']:.0f} s", "-", "-"))
    rows.append(("all default networks: training time", f"{total_train:.0f} s", "<= 600 s",
                 verdict(total_train <= 600)))
    if "--train" in sys.argv:
        import time

        from spmkit.neural.defaults import train_default

        t0 = time.perf_counter()
        for kind in DEFAULT_MODELS:
            train_default(kind, 0, evaluate=False)
        rows.append(("retrained here: all default networks", f"{time.perf_counter() - t0:.0f} s",
                     "<= 600 s", verdict(time.perf_counter() - t0 <= 600)))
    print_table("Neural forward kinematics (batch of 10^6 workspace poses)", rows)


if __name__ == "__main__":
    main()
