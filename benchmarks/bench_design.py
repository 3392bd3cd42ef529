"""Design synthesis against a brute-force grid of the same variables, in the same run.

Run: ``python benchmarks/bench_design.py`` (or with words of the problems' titles, e.g.
``gimbal``, to run those only).

Four design problems of spmkit's own (below).  spmkit: ``spmkit.design.synthesize``
(differential evolution + Nelder-Mead on the grid score, then the certificate over the
continuous workspace), median of three seeds.  The baseline: every design of a grid of
the same variables (10 values per variable for four variables, 22 for three: about
10^4 designs), each scored on the same workspace grid in its best working mode (what
``spmkit atlas --sweep`` does for its measures); the grid's best *grid score* (a
sampled value, so optimistic for the grid) and the best certified value of the grid's
five best designs (the same proof as synthesize's; "none" when none of them can be
proven, as a design whose legs touch between the grid's orientations).  Also a dense
independent check of each winner: the least KCI of 200 000 uniform random orientations
of the workspace (in the winner's mode), their reach and (with masses) their largest
static torque.

Targets (issue 35): the certified objective at least the grid's best, with at most
1/10 of its evaluations; a four-variable design in under 30 s.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from _common import SMOKE, print_table, size, verdict
from scipy.spatial.transform import Rotation

from spmkit.design import certify, parse_design, synthesize
from spmkit.design.evaluate import Evaluator
from spmkit.design.search import certified_score
from spmkit.rotations import matrix_to_euler, tilt_torsion

SPECS = {
    "camera head (4 variables, least KCI)": """
units = "deg"
[robot]
model = "spm"
alpha1 = [45, 110]
alpha2 = [45, 110]
beta = [0, 90]
gamma = [0, 90]
[workspace]
tilt = 40
torsion = [-30, 30]
[design]
objective = "min_kci"
min_kci = 0.2
""",
    "wrist (4 variables, mean KCI)": """
units = "deg"
[robot]
model = "spm"
alpha1 = [40, 120]
alpha2 = [40, 120]
beta = [10, 90]
gamma = [10, 90]
[workspace]
tilt = 30
torsion = [-60, 60]
[design]
objective = "mean_kci"
min_kci = 0.15
""",
    "gimbal with link tubes (3 variables)": """
units = "deg"
[robot]
model = "spm"
alpha1 = [50, 100]
alpha2 = [50, 100]
beta = [20, 90]
gamma = 50
joint_min = -170
joint_max = 170
[robot.body]
proximal_sphere = 1.0
distal_sphere = 1.2
link_radius = 0.04
unit = "m"
[workspace]
tilt = 35
torsion = [-45, 45]
[design]
objective = "min_kci"
min_kci = 0.1
interference_clearance = 0.01
""",
    "heavy camera (4 variables, least static torque)": """
units = "deg"
[robot]
model = "spm"
alpha1 = [60, 100]
alpha2 = [60, 100]
beta = [20, 80]
gamma = [20, 80]
[robot.body]
proximal_sphere = 0.06
distal_sphere = 0.09
link_radius = 0.002
unit = "m"
density = 2700.0
gravity = [0.0, 0.0, -9.81]
[robot.body.payload]
mass = 0.3
com = [0.0, 0.0, 0.03]
[workspace]
tilt = 30
torsion = [-20, 20]
[design]
objective = "max_torque"
min_kci = 0.25
""",
}


def _grid(spec, per_axis):
    lo, hi = np.array(spec.bounds).T
    axes = [np.linspace(a, b, per_axis) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(lo))


def _dense(result, count, seed=0):
    """Least KCI and reach of ``count`` uniform random orientations of the workspace."""
    ws = result.spec.workspace
    rng = np.random.default_rng(seed)
    kept = []
    while sum(len(k) for k in kept) < count:
        r = Rotation.random(20 * count, random_state=rng).as_matrix()
        tt = tilt_torsion(r, ws.axis)
        kept.append(r[(tt[:, 1] <= ws.tilt) & (tt[:, 2] >= ws.torsion[0])
                      & (tt[:, 2] <= ws.torsion[1])])
    rot = np.concatenate(kept)[:count]
    e = matrix_to_euler(rot)
    kci = result.robot.kci(e, result.working_mode, on_invalid="nan")
    torque = None
    if result.spec.requirements.static and np.isfinite(kci).all():
        q = result.robot.ik(e, result.working_mode)
        z = np.zeros_like(q)
        torque = float(np.abs(result.robot.inverse_dynamics(q, z, z, poses=e)).max())
    return float(np.nanmin(kci)), float(np.isfinite(kci).mean()), torque


def main() -> None:
    import sys

    seeds = [0] if SMOKE else [0, 1, 2]
    chosen = sys.argv[1:]  # words of the problems' titles to run (default: every one)
    for title, text in SPECS.items():
        if chosen and not any(word in title for word in chosen):
            continue
        spec = parse_design(__import__("tomllib").loads(text), title)
        if SMOKE:
            spec = type(spec)(**{**spec.__dict__, "evaluations": 40})
        runs = []
        for seed in seeds:
            t0 = time.perf_counter()
            res = synthesize(spec, seed=seed)
            runs.append((time.perf_counter() - t0, res))
        seconds = statistics.median(t for t, _ in runs)
        objective = statistics.median(r.objective for _, r in runs)
        better = (lambda a, b: a <= b) if spec.objective == "max_torque" else (
            lambda a, b: a >= b)
        evaluations = statistics.median(r.evaluations for _, r in runs)
        score = statistics.median(r.score for _, r in runs)
        best = max((r for _, r in runs), key=lambda r: certified_score(spec.objective,
                                                                       r.objective))

        ev = Evaluator(spec.names, spec.fixed, spec.workspace, spec.requirements,
                       spec.objective, spec.modes)
        per_axis = size(10 if len(spec.names) == 4 else 22, 3)
        grid = _grid(spec, per_axis)
        t0 = time.perf_counter()
        scores = [ev.score(x) for x in grid]
        grid_seconds = time.perf_counter() - t0
        order = np.argsort([-s for s, _ in scores], kind="stable")
        grid_best = scores[order[0]][0]
        grid_value = None  # the best certified value of the grid's 5 best designs
        for k in order[:size(5, 1)]:
            score_k, mode_k = scores[k]
            if score_k < 0:
                break
            c = certify(ev.robot(grid[k]), mode_k, spec.workspace, spec.requirements,
                        objective=spec.objective, tolerance=spec.tolerance,
                        max_cells=250_000)
            if c.proven and (grid_value is None or better(c.value, grid_value)):
                grid_value = c.value
        dense_min, reach, dense_torque = _dense(best, size(200_000, 2000))
        rows = [
            ("synthesize: wall time (median of seeds)", f"{seconds:.1f} s",
             "< 30 s" if len(spec.names) == 4 else "-",
             verdict(seconds < 30) if len(spec.names) == 4 else "-"),
            ("synthesize: designs evaluated", f"{evaluations:.0f}",
             f"<= {len(grid) // 10} (grid / 10)", verdict(evaluations <= len(grid) / 10)),
            (f"synthesize: certified {spec.objective}", f"{objective:.4f}",
             ("<=" if spec.objective == "max_torque" else ">=")
             + " the grid's 5 best, certified " + ("none" if grid_value is None
                                                 else f"{grid_value:.4f}"),
             verdict(grid_value is None or better(objective, grid_value))),
            ("  (per seed)", ", ".join(f"{r.objective:.4f}" for _, r in runs), "-", "-"),
            ("synthesize: the winner's grid score", f"{score:.4f}",
             f">= the grid's best grid score {grid_best:.4f}", verdict(score >= grid_best)),
            (f"grid: {len(grid)} designs, wall time", f"{grid_seconds:.1f} s", "-", "-"),
            ("dense check of the best winner: least KCI of random poses",
             f"{dense_min:.4f}", f">= certified KCI {best.certificate.min_kci_lower:.4f}",
             verdict(dense_min >= best.certificate.min_kci_lower)),
            ("dense check: share of poses reachable", f"{reach:.6f}", "1", verdict(reach == 1)),
        ]
        if dense_torque is not None:
            rows.append(("dense check: largest static torque of random poses [N m]",
                         f"{dense_torque:.4f}",
                         f"<= certified {best.certificate.max_torque:.4f}",
                         verdict(dense_torque <= best.certificate.max_torque)))
        print_table(title, rows)


if __name__ == "__main__":
    main()
