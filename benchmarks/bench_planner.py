"""Planning time of the paper scenario, and spmkit's planner against OMPL on random scenarios.

Run: ``python benchmarks/bench_planner.py [--n 100]`` (needs ``ompl``: ``pip install '.[bench]'``).

Baseline: OMPL's RRT-Connect in joint space with the same validity checker
(exact FK pose outside every ball + clearance, KCI >= min_kci), path
simplification, then time-parametrised over the same duration T by the 4-5-6-7
profile along the polyline's arc length (its velocity direction jumps at every
corner: not C1, so not C3).  Both results are checked densely with the exact
FK.  Random scenarios: start and goal poses in the workspace box, 1-6 balls
placed across the straight path, T = 4 s, T* = 1 s.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import statistics
import time

import numpy as np
from _common import median_time, print_table, size, verdict

from spmkit import AgileEye, Scenario, plan
from spmkit.metrics import ball_distance
from spmkit.neural import Workspace
from spmkit.planner.scenario import Ball, PlannerOptions
from spmkit.trajectory import JointTrajectory
from spmkit.trajectory.profiles import normal_polynomial

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
robot = AgileEye()


def random_scenario(rng: np.random.Generator) -> Scenario:
    ws = Workspace.box(0.45)
    while True:
        a, b = ws.sample(2, rng)
        if np.linalg.norm(a - b) < 0.6:
            continue
        start, goal = robot.ik(a), robot.ik(b)
        traj = JointTrajectory(start, goal, 4.0)
        t = np.linspace(0, 4, 401)
        poses = robot.fk(traj.at(t))[:, 0]
        balls = []
        for k in range(rng.integers(1, 7)):
            f = rng.uniform(0.25, 0.75)
            i = int(np.searchsorted(normal_polynomial(t / 4), f))
            r = rng.uniform(0.03, 0.07)
            off = rng.normal(size=3)
            off *= rng.uniform(0, 0.6 * r) / np.linalg.norm(off)
            balls.append(Ball(tuple(poses[i] + off), r, f"ball {k + 1}"))
        try:
            return Scenario(start, goal, 4.0, 1.0, obstacles=tuple(balls),
                            options=PlannerOptions(fk="exact", min_kci=0.02)).validate()
        except ValueError:
            continue


def valid_dense(s: Scenario, times: np.ndarray, theta: np.ndarray) -> tuple[bool, float]:
    poses = robot.fk(theta)[:, 0]
    for b in s.balls:
        if (ball_distance(poses, b, "euler") < b.radius).any():
            return False, float("nan")
    kci = robot.kci(poses)
    return bool(kci.min() >= s.options.min_kci), float(kci.min())


def ompl_plan(s: Scenario, timeout: float = 2.0) -> dict:
    from ompl import base as ob
    from ompl import geometric as og

    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    bounds.setLow(-np.pi)
    bounds.setHigh(np.pi)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    centers = np.array([b.center for b in s.balls])
    radii = np.array([b.radius for b in s.balls])

    def valid(state) -> bool:
        th = np.array([state[0], state[1], state[2]])
        try:
            pose = robot.fk(th)[0]
        except ValueError:
            return False
        if (np.linalg.norm(pose - centers, axis=1) < radii).any():
            return False
        return bool(robot.kci(pose) >= s.options.min_kci)

    ss.setStateValidityChecker(valid)
    st, gl = space.allocState(), space.allocState()
    for j in range(3):
        st[j], gl[j] = float(s.start[j]), float(s.goal[j])
    ss.setStartAndGoalStates(st, gl)
    ss.getSpaceInformation().setStateValidityCheckingResolution(0.002)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        solved = bool(ss.solve(timeout)) and ss.haveExactSolutionPath()
        if solved:
            ss.simplifySolution()
    elapsed = time.perf_counter() - t0
    if not solved:
        return {"success": False, "time": elapsed}
    path = ss.getSolutionPath()
    pts = np.array([[path.getState(i)[j] for j in range(3)] for i in range(path.getStateCount())])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0], np.cumsum(seg)])
    t = np.linspace(0, s.duration, 4001)
    arc = normal_polynomial(t / s.duration) * cum[-1]
    theta = np.stack([np.interp(arc, cum, pts[:, j]) for j in range(3)], -1)
    ok, min_kci = valid_dense(s, t, theta)
    return {"success": ok, "time": elapsed, "length": float(cum[-1]), "min_kci": min_kci,
            "c3": len(pts) <= 2}


class Breakdown:
    """Where the planner's time goes: exclusive phase times and FK/KCI time within them.

    Phases (each excluding the phases nested in it): finding conflicts, the detour
    screen, SLSQP, verification (the certified dense checks, of accepted windows
    and of the whole plan); "other" is the rest of ``plan()``.  FK and KCI are the
    time spent in the robot's forward kinematics and KCI across all phases.
    """

    PHASES = ("conflicts", "screen", "SLSQP", "verification", "other")

    def __init__(self) -> None:
        self.total = dict.fromkeys((*self.PHASES, "FK", "KCI"), 0.0)
        self.stack: list[list] = []
        self.depth = {"FK": 0, "KCI": 0}

    def phase(self, fn, name):
        def wrapped(*a, **k):
            frame = [name, time.perf_counter(), 0.0]
            self.stack.append(frame)
            try:
                return fn(*a, **k)
            finally:
                self.stack.pop()
                dt = time.perf_counter() - frame[1]
                self.total[name] += dt - frame[2]
                if self.stack:
                    self.stack[-1][2] += dt
        return wrapped

    def gen_phase(self, fn, name):  # a generator: time each resumption
        def wrapped(*a, **k):
            it = fn(*a, **k)
            while True:
                try:
                    value = self.phase(lambda: next(it), name)()
                except StopIteration:
                    return
                yield value
        return wrapped

    def counter(self, fn, name):
        def wrapped(*a, **k):
            self.depth[name] += 1
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.depth[name] -= 1
                if not self.depth[name]:
                    self.total[name] += time.perf_counter() - t0
        return wrapped

    def _patch(self, obj, name: str, wrap, category: str) -> None:
        original = vars(obj)[name] if isinstance(obj, type) else getattr(obj, name)
        self.saved.append((obj, name, original))
        setattr(obj, name, wrap(original, category))

    def install(self) -> None:
        import spmkit.planner as planner
        from spmkit.neural import NeuralFK
        from spmkit.planner import sqp, verification, window
        from spmkit.robots.base import SphericalManipulator

        self.saved: list = []
        self._patch(planner, "find_conflicts", self.phase, "conflicts")
        self._patch(planner, "detour_candidates", self.gen_phase, "screen")
        self._patch(window, "minimize", self.phase, "SLSQP")
        for mod in (planner, sqp, verification):
            for name in ("dense_check", "verify", "measure_path"):
                if hasattr(mod, name):
                    self._patch(mod, name, self.phase, "verification")
        for cls in (type(robot), SphericalManipulator):
            for name in ("fk", "fk_path"):
                if name in vars(cls):
                    self._patch(cls, name, self.counter, "FK")
        for name in ("kci", "kci_from_joints"):
            if name in vars(SphericalManipulator):
                self._patch(SphericalManipulator, name, self.counter, "KCI")
        for name in ("solve", "predict"):
            self._patch(NeuralFK, name, self.counter, "FK")
        self.plan = self.phase(planner.plan, "other")

    def uninstall(self) -> None:
        for obj, name, original in reversed(self.saved):
            setattr(obj, name, original)

    def table(self, title: str) -> None:
        total = sum(self.total[p] for p in self.PHASES)
        print(f"\n### {title}\n")
        print("| phase | time [s] | share |")
        print("| --- | --- | --- |")
        for p in self.PHASES:
            print(f"| {p} | {self.total[p]:.3f} | {100 * self.total[p] / total:.0f} % |")
        for p in ("FK", "KCI"):
            print(f"| of which {p} (all phases) | {self.total[p]:.3f} | "
                  f"{100 * self.total[p] / total:.0f} % |")
        print(f"| total | {total:.3f} | 100 % |")


def ours(s: Scenario, planner=plan) -> dict:
    r = planner(s)
    out = {"success": r.success, "time": r.wall_time,
           "c3": r.verification.c3_continuous,
           "extended": r.backtracks > 0 or any(d.duration != s.avoidance_duration
                                               for d in r.detours)}
    if r.success:
        out["length"] = r.stats.joint_path_length
        out["min_kci"] = r.stats.min_kci
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=size(100, 3))
    ap.add_argument("--seed", type=int, default=0, help="seed of the scenarios and of OMPL")
    args = ap.parse_args()
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_WARN)  # OMPL's C++ info lines would drown the table
    ou.RNG.setSeed(args.seed + 1)  # OMPL seeds must be > 0
    paper = Scenario.from_file(os.path.join(ROOT, "examples", "paper_scenario.toml"))
    t_exact = median_time(lambda: plan(paper, fk="exact"), repeats=7)  # (1 in smoke mode)
    t_neural = median_time(lambda: plan(paper, fk="neural"), repeats=7)
    print_table("Planning the paper scenario", [
        ("plan, fk=exact", f"{t_exact:.3f} s", "<= 0.1 s", verdict(t_exact <= 0.1)),
        ("plan, fk=neural (network + refinement)", f"{t_neural:.3f} s", "<= 0.2 s",
         verdict(t_neural <= 0.2))])
    for fk in ("exact", "neural"):
        b = Breakdown()
        b.install()
        for _ in range(size(5, 1)):
            b.plan(paper, fk=fk)
        b.table(f"Where the time goes: the paper scenario, fk={fk} (5 plans)")
        b.uninstall()
    rng = np.random.default_rng(args.seed)
    res = {"spmkit": [], "OMPL RRT-Connect": []}
    scenarios = [random_scenario(rng) for _ in range(args.n)]
    for s in scenarios:
        res["spmkit"].append(ours(s))
        res["OMPL RRT-Connect"].append(ompl_plan(s))
    b = Breakdown()
    b.install()
    for s in scenarios:
        b.plan(s)
    b.table(f"Where the time goes: the {args.n} random scenarios (a second, instrumented run)")
    b.uninstall()
    print(f"\n### spmkit vs OMPL on {args.n} random scenarios (1-6 balls, exact FK)\n")
    print("| planner | success | median time [s] | median joint path length [rad] "
          "| median min KCI | C3 |")
    print("| --- | --- | --- | --- | --- | --- |")
    both = [i for i in range(args.n) if all(res[k][i]["success"] for k in res)]
    for name, rows in res.items():
        ok = [r for r in rows if r["success"]]
        lengths = [rows[i]["length"] for i in both]
        med_t = statistics.median(r["time"] for r in rows)
        med_l = statistics.median(lengths) if lengths else float("nan")
        med_k = statistics.median(r["min_kci"] for r in ok) if ok else float("nan")
        print(f"| {name} | {len(ok)}/{len(rows)} | {med_t:.3f} | {med_l:.4f} (the {len(both)} "
              f"solved by both) | {med_k:.4f} | {sum(r['c3'] for r in ok)}/{len(ok)} |")
    ext = sum(r["extended"] for r in res["spmkit"])
    print(f"\nspmkit used backtracking or a window other than T* in {ext}/{args.n} scenarios; "
          f"slowest plan {max(r['time'] for r in res['spmkit']):.2f} s")
    ours_rows, ompl_rows = res["spmkit"], res["OMPL RRT-Connect"]
    t_ours = statistics.median(r["time"] for r in ours_rows)
    t_ompl = statistics.median(r["time"] for r in ompl_rows)
    n_ours = sum(r["success"] for r in ours_rows)
    n_ompl = sum(r["success"] for r in ompl_rows)
    l_ours = statistics.median(ours_rows[i]["length"] for i in both) if both else np.nan
    l_ompl = statistics.median(ompl_rows[i]["length"] for i in both) if both else np.nan
    slowest = max(r["time"] for r in ours_rows)
    print_table(f"Targets on these {args.n} scenarios (seed {args.seed})", [
        ("median time, spmkit / OMPL", f"{t_ours:.3f} / {t_ompl:.3f} s = "
         f"{t_ours / t_ompl:.2f}", "<= 1/3", verdict(t_ours <= t_ompl / 3)),
        ("success, spmkit vs OMPL", f"{n_ours} vs {n_ompl}", ">=", verdict(n_ours >= n_ompl)),
        ("median joint path, spmkit vs OMPL", f"{l_ours:.3f} vs {l_ompl:.3f} rad", "<=",
         verdict(l_ours <= l_ompl)),
        ("slowest spmkit plan", f"{slowest:.3f} s", "<= 0.5 s", verdict(slowest <= 0.5))])


if __name__ == "__main__":
    main()
