"""Hostile and careless input: a "verified" plan is verified, and no input crashes the tool.

Each test here failed on the code before the fix it guards (issue "Trust").
"""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import BASE_SCENARIO
from hypothesis import given
from hypothesis import strategies as st

from spmkit import AgileEye, Scenario, plan
from spmkit.cli import main
from spmkit.cli.common import worker_count as _worker_count
from spmkit.errors import (
    InvalidInputError,
    ModelFileError,
    OutputError,
    ScenarioError,
    TrajectoryError,
)
from spmkit.neural import NeuralFK
from spmkit.planner.metrics import ball_distance
from spmkit.planner.scenario import Ball, PlannerOptions
from spmkit.planner.verification import POSE_STEP, verify
from spmkit.trajectory import JointTrajectory

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_scenario.toml"
START, GOAL = [1.3206, -0.0337, -1.1890], [1.3461, -0.1918, -0.3439]
robot = AgileEye()
FREE = BASE_SCENARIO + '\n[planner]\nfk = "exact"\n'


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def cli(*argv, timeout=120, **kw):
    return subprocess.run([sys.executable, "-m", "spmkit", *map(str, argv)],
                          capture_output=True, text=True, timeout=timeout, **kw)


def one_line_error(res, code=2):
    assert res.returncode == code, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr and res.stderr.count("\n") == 1, res.stderr
    return res.stderr


def straight_pose(t):
    """The exact pose of the straight paper path at time t (s), tracked from the start."""
    tr = JointTrajectory(START, GOAL, 4.0)
    return robot.fk_path(tr.at(np.array([0.0, t])), robot.fk(START)[0])[-1]


def scenario_with(balls, **options):
    return Scenario(np.array(START), np.array(GOAL), 4.0, 1.0,
                    obstacles=tuple(Ball(tuple(c), r, f"ball {k + 1}")
                                    for k, (c, r) in enumerate(balls)),
                    options=PlannerOptions(fk="exact", **options)).validate()


def independently_clear(result, rate=20_000.0):
    """Exact FK at ``rate`` Hz with mode tracking (independent of the verification)."""
    s = result.scenario
    t = np.linspace(0, s.duration, int(s.duration * rate) + 1)
    poses = robot.fk_path(result.trajectory.at(t), robot.fk(s.start)[0])
    return all(ball_distance(poses, b, s.options.distance).min() >= b.radius + s.options.clearance
               for b in s.balls)


# ------------------------------------------------------------------ 1. no balls at all
def test_a_scenario_without_balls_plans_in_text_json_and_batch(tmp_path, capsys):
    p = tmp_path / "free.toml"
    p.write_text(FREE)
    code, out, err = run(capsys, "plan", p, "--out", tmp_path / "a", "--no-figures")
    assert code == 0, err
    assert "feasible, verified" in out and "no obstacles or singular points" in out
    code, out, _ = run(capsys, "plan", p, "--out", tmp_path / "b", "--no-figures", "--json")
    row = json.loads(out)["plans"][0]
    assert code == 0 and row["success"] and row["min_clearance"] is None
    (tmp_path / "batch").mkdir()
    for name in ("x", "y"):
        shutil.copy(p, tmp_path / "batch" / f"{name}.toml")
    code, out, _ = run(capsys, "plan", tmp_path / "batch", "--out", tmp_path / "c",
                       "--no-figures", "--jobs", "1")
    assert code == 0 and out.count("feasible, verified") == 2


# ------------------------------------------------------------------ 2. verification
@pytest.mark.parametrize("rate", [0.5, 2.0, 10.0, 100.0])
def test_no_planning_rate_turns_a_collision_into_a_verified_plan(rate):
    # a small ball centred on the straight path half-way between two samples of the old
    # verification grid (10x the planning rate)
    step = 1.0 / (10 * rate)
    t_ball = (np.floor(1.3 / step) + 0.5) * step
    s = scenario_with([(straight_pose(t_ball), 0.012)], rate=rate)
    r = plan(s)
    if r.success:  # then the path must really clear the ball
        assert independently_clear(r)
    else:
        assert "ball 1" in r.reason
    assert not (r.success and not independently_clear(r))


@pytest.mark.parametrize("radius", [0.0, 1e-6, 1e-4, 0.003])
def test_verification_finds_a_tiny_ball_on_the_path(radius):
    s = scenario_with([(straight_pose(2.345678), radius)], clearance=1e-5)
    ok, why, checks, _ = verify(s, JointTrajectory(s.start, s.goal, s.duration))
    assert not ok and "ball 1" in why and not checks.passed


@given(st.floats(0.05, 3.95), st.floats(1e-5, 0.05), st.floats(0.2, 0.99))
def test_verification_never_passes_a_path_through_a_ball(t_ball, radius, depth):
    # the ball's centre is off the path by depth * radius: the path enters the ball
    c = straight_pose(t_ball)
    c = c + np.array([1.0, -1.0, 1.0]) / np.sqrt(3) * depth * radius
    s = Scenario(np.array(START), np.array(GOAL), 4.0, 1.0,
                 obstacles=(Ball(tuple(c), radius, "b"),), options=PlannerOptions(fk="exact"))
    if min(ball_distance(robot.fk(p)[0], s.obstacles[0], "euler") for p in (s.start, s.goal)) \
            < radius:
        return  # the start or goal itself is inside
    ok, why, _, _ = verify(s, JointTrajectory(s.start, s.goal, s.duration))
    assert not ok and "b (obstacles[0]) violated" in why


def test_verification_is_independent_of_the_planning_rate():
    s = Scenario.from_file(PAPER)
    traj = plan(s, fk="exact").trajectory
    runs = [verify(s.with_options(rate=rate), traj) for rate in (0.5, 100.0, 5000.0)]
    assert all(ok for ok, *_ in runs)
    assert len({c.samples for _, _, c, _ in runs}) == 1
    stats = runs[0][3]
    assert stats.max_pose_step <= POSE_STEP


def test_verification_certifies_a_path_that_grazes_a_ball():
    # a clean path with one ball just off it: verified, and the certified lower bound of
    # the margin is below the sampled minimum and above 0
    tangent = straight_pose(1.701) - straight_pose(1.699)
    side = np.cross(tangent, [0.0, 0.0, 1.0])
    c = straight_pose(1.7) + 0.0105 * side / np.linalg.norm(side)
    s = scenario_with([(c, 0.01)])
    ok, why, checks, _ = verify(s, JointTrajectory(s.start, s.goal, s.duration))
    assert ok, why
    assert 0 <= checks.certified_min_margin <= checks.min_margin <= 1e-3


def test_verification_finds_a_kci_dip_between_samples():
    # min_kci just above the straight path's true minimum KCI (found by minimize_scalar)
    from scipy.optimize import minimize_scalar

    tr = JointTrajectory(START, GOAL, 4.0)
    start_pose = robot.fk(START)[0]

    def kci_at(t):
        return float(robot.kci(robot.fk(tr.at(t), near=start_pose if t < 1e-9 else
                                        straight_pose(t))))

    base = Scenario(np.array(START), np.array(GOAL), 4.0, 1.0,
                    options=PlannerOptions(fk="exact"))
    _, _, _, stats = verify(base, tr)
    t_min = stats.t_min_kci
    res = minimize_scalar(kci_at, bounds=(max(t_min - 0.05, 0), t_min + 0.05), method="bounded",
                          options={"xatol": 1e-10})
    true_min = min(res.fun, kci_at(0.0))
    strict = Scenario(np.array(START), np.array(GOAL), 4.0, 1.0,
                      options=PlannerOptions(fk="exact", min_kci=true_min + 1e-7))
    ok, why, _, _ = verify(strict, tr)
    assert not ok and "KCI" in why
    loose = Scenario(np.array(START), np.array(GOAL), 4.0, 1.0,
                     options=PlannerOptions(fk="exact", min_kci=true_min - 1e-4))
    assert verify(loose, tr)[0]


def test_the_speed_bound_is_an_upper_bound():
    from spmkit.trajectory import Detour

    tr = JointTrajectory(START, GOAL, 4.0, [Detour(0.5, 1.0, 10, [0.1, -0.05, 0.02]),
                                            Detour(2.0, 0.7, 200, [0.01, 0.1, -0.1])])
    t = np.linspace(0, 4, 400_001)
    peak = np.linalg.norm(tr.at(t, 1), axis=1).max()
    assert peak <= tr.speed_bound() and peak >= 0.5 * tr.speed_bound()


# ------------------------------------------------------------------ 3. bounded work
@pytest.mark.parametrize("edit, field", [
    (("duration = 4.0", "duration = 1e12"), "motion.duration x planner.rate"),
    (("duration = 4.0", "duration = 1e300"), "motion.duration x planner.rate"),
    (("avoidance_duration = 1.0", "avoidance_duration = 1.0\n[planner]\nrate = 1e9"),
     "motion.duration x planner.rate"),
    (("avoidance_duration = 1.0", "avoidance_duration = 1.0\n[planner]\nrate = 30000"),
     "motion.avoidance_duration x planner.rate"),
])
def test_huge_sample_counts_are_refused_at_once(tmp_path, edit, field):
    p = tmp_path / "huge.toml"
    p.write_text(BASE_SCENARIO.replace(*edit))
    t = time.perf_counter()
    with pytest.raises(ScenarioError, match=re.escape(field)) as err:
        Scenario.from_file(p)
    assert time.perf_counter() - t < 1.0 and str(p) in str(err.value)
    res = cli("plan", p, "--out", tmp_path / "o", "--no-figures")
    assert field in one_line_error(res) and not (tmp_path / "o").exists()


def test_huge_rate_on_the_command_line_is_refused(tmp_path):
    res = cli("plan", "--rate", "1e9", "--out", tmp_path / "o")
    assert "planner.rate" in one_line_error(res) and not (tmp_path / "o").exists()


@pytest.mark.parametrize("rate", [1e300, 1e9])
def test_sampling_a_trajectory_is_bounded(rate):
    tr = JointTrajectory(START, GOAL, 4.0)
    t = time.perf_counter()
    with pytest.raises(TrajectoryError, match="samples is more than the limit"):
        tr.sample(rate)
    with pytest.raises(TrajectoryError):
        JointTrajectory(START, GOAL, 1e300).times(1.0)
    assert time.perf_counter() - t < 1.0


# ------------------------------------------------------------------ 4. batches
def test_jobs_are_capped_and_zero_refused(tmp_path, capsys):
    cpus = os.cpu_count() or 1
    assert _worker_count(1000, 2) == min(2, cpus)
    assert _worker_count(-1, 50) == cpus
    assert _worker_count(3, 1) == 1
    (tmp_path / "b").mkdir()
    for name in ("a", "b"):
        (tmp_path / "b" / f"{name}.toml").write_text(FREE)
    res = cli("plan", tmp_path / "b", "--jobs", "0", "--out", tmp_path / "o")
    assert "--jobs" in one_line_error(res) and not (tmp_path / "o").exists()
    code, out, _ = run(capsys, "plan", tmp_path / "b", "--jobs", "1000", "--out",
                       tmp_path / "o", "--no-figures", "--json")
    assert code == 0 and [r["success"] for r in json.loads(out)["plans"]] == [True, True]


def test_a_bad_scenario_in_a_batch_is_reported_and_the_rest_planned(tmp_path):
    folder = tmp_path / "b"
    folder.mkdir()
    (folder / "a.toml").write_text(FREE)
    (folder / "b.toml").write_text(FREE.replace("duration = 4.0", "duration = -4.0"))
    (folder / "c.toml").write_text(FREE)
    res = cli("plan", folder, "--jobs", "1", "--out", tmp_path / "o", "--no-figures", "--json")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "b.toml" in res.stderr and "motion.duration" in res.stderr
    rows = json.loads(res.stdout)["plans"]
    assert [r["success"] for r in rows] == [True, False, True]
    assert "motion.duration: must be > 0" in rows[1]["error"]
    assert (tmp_path / "o" / "c" / "plan.json").is_file()
    assert not (tmp_path / "o" / "b").exists()


# ------------------------------------------------------------------ 5. markup in names
HOSTILE = ["<!--<script>", "</script><script>document.title='pwned'</script>", "a & b > c",
           "line\u2028sep\u2029", "quote\" ' `"]


def test_names_cannot_break_the_report_scripts(tmp_path):
    from spmkit.report.outputs import write_plan_outputs

    balls = "".join(f'\n[[obstacles]]\nname = {json.dumps(n)}\ncenter = [0.0, 0.0, {k}.0]\n'
                    f'radius = 0.01\n' for k, n in enumerate(HOSTILE))
    s = Scenario.from_dict(__import__("tomllib").loads(
        f'name = {json.dumps(HOSTILE[1])}\n' + FREE + balls))
    write_plan_outputs(plan(s), tmp_path / "o", figures=False)
    page = (tmp_path / "o" / "report.html").read_text()
    scripts = re.findall(r"<script>(.*?)</script>", page, re.S)
    # the data, three.js and the viewer: no script was opened by a name
    assert len(scripts) == 3 and scripts[1].startswith("/* three.js")
    data = re.fullmatch(r"window\.SPMKIT_DATA = (.*);", scripts[0], re.S).group(1)
    assert not set(data) & {"<", ">", "&", "\u2028", "\u2029"}
    assert sorted(b["name"] for b in json.loads(data)["balls"]) == sorted(HOSTILE)
    assert "<script>document" not in page and "<!--<script>" not in page


# ------------------------------------------------------------------ 6. output folders
def manifest_matches(folder):
    import hashlib

    doc = json.loads((folder / "manifest.json").read_text())
    files = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
    assert files - {"manifest.json"} == set(doc["files"])
    for name, info in doc["files"].items():
        data = (folder / name).read_bytes()
        assert len(data) == info["bytes"] and hashlib.sha256(data).hexdigest() == info["sha256"]
    return doc


def test_a_new_plan_leaves_no_stale_file(tmp_path):
    from spmkit.report.outputs import write_plan_outputs

    out = tmp_path / "o"
    write_plan_outputs(plan(Scenario.from_file(PAPER), fk="exact"), out)
    assert (out / "fig10_detour_3.png").is_file()
    manifest_matches(out)
    write_plan_outputs(plan(Scenario.from_dict(__import__("tomllib").loads(FREE))), out)
    assert not list(out.glob("fig10_detour_*"))
    manifest_matches(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no temporary folder left


def test_output_folders_that_spmkit_did_not_write_are_refused(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep me")
    p = tmp_path / "free.toml"
    p.write_text(FREE)
    for out, what in ((mine, "did not write"), ("", "empty"), (p, "not a folder")):
        code, _, err = run(capsys, "plan", p, "--out", out)
        assert code == 2 and what in err
    assert (mine / "thesis.tex").read_text() == "keep me"
    with pytest.raises(OutputError):
        from spmkit._io import check_output_folder

        check_output_folder(mine)


def test_two_runs_into_one_folder_leave_one_complete_set(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(FREE)
    b.write_text(FREE.replace("duration = 4.0", "duration = 3.0"))
    out = tmp_path / "o"
    procs = [subprocess.Popen([sys.executable, "-m", "spmkit", "plan", str(p), "--out",
                               str(out), "--quiet"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for p in (a, b)]
    errs = [pr.communicate(timeout=180)[1] for pr in procs]
    assert [pr.returncode for pr in procs] == [0, 0], errs
    manifest_matches(out)
    doc = json.loads((out / "plan.json").read_text())
    csv = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert csv[-1, 0] == doc["scenario"]["motion"]["duration"]  # files of one run
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.toml", "b.toml", "o"]


# ------------------------------------------------------------------ 7. Ctrl-C
@pytest.mark.parametrize(("when", "signum", "code", "line"), [
    ("planning", signal.SIGINT, 130, "spmkit: interrupted\n"),
    ("writing", signal.SIGINT, 130, "spmkit: interrupted\n"),
    ("writing", signal.SIGTERM, 143, "spmkit: terminated\n")])
def test_ctrl_c_prints_one_line_and_leaves_nothing(tmp_path, when, signum, code, line):
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "spmkit", "plan", "--out", str(out),
                             "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    if when == "planning":
        time.sleep(1.5)
    else:  # wait until the run writes its temporary folder
        while not list(tmp_path.glob(".o.*")) and time.monotonic() < deadline:
            time.sleep(0.01)
    proc.send_signal(signum)
    err = proc.communicate(timeout=60)[1]
    if proc.returncode == 0:  # finished before the signal: nothing to test on this machine
        pytest.skip("the run finished before the signal")
    assert proc.returncode == code and err == line, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc (Linux)")
def test_an_unwritable_out_is_refused_before_any_work(capsys):
    # issue 32 item 14: found after the work, with errno text naming a temporary folder
    for out in ("/proc/spmkit-out", "/proc/spmkit/deeper/out"):
        t0 = time.perf_counter()
        code, _, err = run(capsys, "plan", "--out", out)
        assert code == 2 and err.count("\n") == 1 and "cannot be written" in err, err
        assert out in err and ".tmp" not in err
        assert time.perf_counter() - t0 < 5  # (no plan: the bundled one takes longer)
    code, _, err = run(capsys, "track", ROOT / "examples" / "tracking_scenario.toml", "--out",
                       "/proc/spmkit-track")
    assert code == 2 and "cannot be written" in err


def test_an_interrupted_batch_leaves_the_container_as_it_was(tmp_path):
    # issue 32 item 13: the scenarios that had finished were replaced (the docs promise
    # the output folder as it was); now they wait in a staging folder, moved in at the end
    folder = tmp_path / "in"
    folder.mkdir()
    (folder / "a.toml").write_text(FREE)
    (folder / "b.toml").write_text((ROOT / "examples" / "paper_scenario.toml").read_text())
    out = tmp_path / "o"
    assert main(["plan", str(folder), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    before = {p: (out / p / "manifest.json").read_text() for p in ("a", "b")}
    (folder / "a.toml").write_text(FREE.replace("duration = 4.0", "duration = 3.0"))
    proc = subprocess.Popen([sys.executable, "-m", "spmkit", "plan", str(folder), "--out",
                             str(out), "--quiet", "--jobs", "1"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while (not list(out.glob(".spmkit-batch.*/a/manifest.json"))
           and time.monotonic() < deadline and proc.poll() is None):
        time.sleep(0.01)  # a has finished (in the staging folder); b is planning
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    if proc.returncode == 0:
        pytest.skip("the batch finished before the signal")
    assert proc.returncode == 130 and err == "spmkit: interrupted\n", err
    assert sorted(p.name for p in out.iterdir()) == ["a", "b"]  # no staging left
    assert {p: (out / p / "manifest.json").read_text() for p in ("a", "b")} == before
    for p in ("a", "b"):
        manifest_matches(out / p)
    # run to its end, both are replaced
    assert main(["plan", str(folder), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    assert (out / "a" / "manifest.json").read_text() != before["a"]
    doc = json.loads((out / "a" / "plan.json").read_text())
    assert doc["scenario"]["motion"]["duration"] == 3.0
    assert sorted(p.name for p in out.iterdir()) == ["a", "b"]


@pytest.mark.parametrize("where", ["folder", "file"])
def test_a_ctrl_c_just_after_the_temporary_is_made_leaves_nothing(tmp_path, monkeypatch,
                                                                   where):
    # the signal lands right after mkdtemp/mkstemp made its entry, while Python code still
    # runs before the clean-up is armed (the window a CI run once hit)
    import tempfile

    from spmkit._io import atomic_write, output_transaction

    name = "mkdtemp" if where == "folder" else "mkstemp"
    real = getattr(tempfile, name)

    def make_then_signal(*args, **kwargs):
        made = real(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # Python code: an unheld handler would raise here
        return made

    monkeypatch.setattr(tempfile, name, make_then_signal)
    with pytest.raises(KeyboardInterrupt):
        if where == "folder":
            with output_transaction(tmp_path / "o") as tmp:
                (tmp / "a.txt").write_text("x")
        else:
            atomic_write(tmp_path / "a.txt", lambda f: f.write("x"))
    assert list(tmp_path.iterdir()) == []


def test_a_ctrl_c_that_waits_at_the_swap_leaves_the_old_folder(tmp_path, monkeypatch):
    # a signal that arrives while the swap waits for the lock acts before the commit
    import fcntl

    from spmkit import _io

    with _io.output_transaction(tmp_path / "o") as tmp:
        (tmp / "a.txt").write_text("old")
    real = fcntl.flock

    def flock_then_signal(fd, op):
        real(fd, op)
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(_io.fcntl, "flock", flock_then_signal)
    with pytest.raises(KeyboardInterrupt):
        with _io.output_transaction(tmp_path / "o") as tmp:
            (tmp / "a.txt").write_text("new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]
    assert (tmp_path / "o" / "a.txt").read_text() == "old"


# ------------------------------------------------------------------ 8. typed errors
@pytest.mark.parametrize("metadata", ["1.0", "[1, 2]", "null", '"text"',
                                      '{"format": "spmkit-neural-fk", "format_version": 1, '
                                      '"robot": "agile-eye"}'])
def test_model_files_with_odd_metadata_raise_model_file_error(tmp_path, metadata):
    p = tmp_path / "m.npz"
    np.savez(p, metadata=np.array(metadata))
    with pytest.raises(ModelFileError):
        NeuralFK.load(p)


def test_a_single_array_file_is_not_a_model(tmp_path):
    p = tmp_path / "m.npy"
    np.save(p, np.zeros(3))
    with pytest.raises(ModelFileError, match=r"not an \.npz"):
        NeuralFK.load(p)


@pytest.mark.parametrize("call", [
    lambda: robot.kci([0.1, 0.2, 0.3], norm="bogus"),
    lambda: robot.kci([0.1, 0.2, 0.3], matrix="bogus"),
    lambda: robot.ik([0.1 + 1e-3j, 0.2, 0.3]),
    lambda: robot.ik(np.array([0.1, 0.2, 0.3], dtype=complex)),
    lambda: robot.ik([np.complex128(0.1), 0.2, 0.3]),
    lambda: robot.fk(np.zeros((5, 3), dtype=complex)),
])
def test_bad_arguments_raise_spmkit_errors(call):
    with pytest.raises(InvalidInputError):
        call()


def test_a_deeply_nested_toml_is_a_scenario_error(tmp_path):
    p = tmp_path / "deep.toml"
    p.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(ScenarioError, match="nested too deeply"):
        Scenario.from_file(p)


def test_planner_options_are_validated():
    for kw in ({"rate": -5.0}, {"rate": float("nan")}, {"fk": "magic"}, {"min_kci": 1.5},
               {"clearance": -1.0}, {"kci_length_tolerance": -0.1}):
        with pytest.raises(ScenarioError, match=f"planner.{next(iter(kw))}"):
            PlannerOptions(**kw)


# ------------------------------------------------------------------ 9. smaller mistakes
def test_command_line_values_name_their_option(tmp_path):
    assert "--rate" in one_line_error(cli("plan", "--rate", "-5", "--out", tmp_path / "o"))
    assert "--rate" in one_line_error(cli("plan", "--rate", "nan", "--out", tmp_path / "o"))
    assert "--limit" in one_line_error(cli("singularities", "--limit", "nan", "--out",
                                           tmp_path / "s"))
    assert "empty" in one_line_error(cli("plan", "--out", ""))
    assert not list(tmp_path.iterdir())


def test_an_absurd_angle_names_the_file_and_field(tmp_path):
    p = tmp_path / "big.toml"
    p.write_text(BASE_SCENARIO.replace("start = [1.3206", "start = [1e308"))
    err = one_line_error(cli("plan", p, "--out", tmp_path / "o"))
    assert str(p) in err and "motion.start[0]" in err


def test_a_long_amplitude_list_is_not_printed_whole(tmp_path):
    pose = straight_pose(2.0)
    text = (BASE_SCENARIO + f'\n[[obstacles]]\nname = "wall"\ncenter = {pose.tolist()}\n'
            f'radius = 0.3\n[planner]\nfk = "exact"\nmax_weight = 0.0001\namplitudes = '
            f'{[float(k) for k in range(1, 1001)]}\n')
    p = tmp_path / "wall.toml"
    p.write_text(text)
    err = one_line_error(cli("plan", p, "--out", tmp_path / "o", "--no-figures"), code=1)
    assert "(1000 values)" in err and len(err) < 600


def test_warnings_of_a_run_are_shown_once_after_it(monkeypatch):
    import warnings

    import spmkit.cli.view as view

    def noisy(args):
        warnings.warn("careful", UserWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(view, "run", noisy)
    with pytest.warns(UserWarning, match="careful") as record:
        assert main(["view", "anywhere"]) == 0
    assert len(record) == 1


def test_far_clutter_changes_no_verdict_and_no_margin():
    # 2000 small balls far from the paper plan: the verification drops them after its
    # first grid; the verdict, the samples and every margin are those without them
    s = Scenario.from_file(PAPER).with_options(fk="exact")
    traj = plan(s).trajectory
    rng = np.random.default_rng(5)
    far = tuple(Ball(tuple(c), 0.01, f"far {k}")
                for k, c in enumerate(rng.uniform([-3, -1.5, -3], [3, -1.45, 3], (2000, 3))))
    from dataclasses import replace

    crowded = replace(s, obstacles=s.obstacles + far)
    ok, _, checks, stats = verify(crowded, traj)
    ok0, _, checks0, stats0 = verify(s, traj)
    assert ok and ok0 and checks.samples == checks0.samples
    assert checks.certified_min_margin == checks0.certified_min_margin
    by_field = {row["field"]: row for row in stats.clearance}
    for v in stats0.clearance:
        assert by_field[v["field"]] | {"index": v["index"]} == v
    # and each far ball's reported clearance is its true distance from the path (exact FK)
    t = np.linspace(0, 4, 20_001)
    poses = robot.fk_path(traj.at(t), robot.fk(s.start)[0])
    for k, b in enumerate(far[:20]):
        true = ball_distance(poses, b, "euler").min() - b.radius
        row = stats.clearance[len(s.obstacles) + k]  # the far ones follow the obstacles
        assert row["name"] == b.label and abs(row["min_clearance"] - true) < 0.01


def test_a_tiny_ball_in_clutter_is_still_found():
    c = straight_pose(2.5)
    rng = np.random.default_rng(6)
    balls = [(tuple(x), 0.01) for x in rng.uniform([-3, -1.5, -3], [3, -1.45, 3], (500, 3))]
    s = scenario_with([*balls, (c, 1e-4)])
    ok, why, _, _ = verify(s, JointTrajectory(s.start, s.goal, s.duration))
    assert not ok and "ball 501 (obstacles[500]) violated" in why


# a motion whose KCI dips in the middle (0.354 at the start, 0.120 at t = 1.98 s, 0.407 at
# the goal): the KCI bound is then tested between samples, away from the ends
DIP_START, DIP_GOAL = np.array([0.939, 0.2691, -0.8432]), np.array([-0.851, -0.0749, -0.8974])


def dip_scenario(min_kci=None, **kw):
    s, g = robot.ik(DIP_START), robot.ik(DIP_GOAL)
    return Scenario(s, g, 4.0, 1.0, options=PlannerOptions(fk="exact", min_kci=min_kci, **kw))


def test_verification_finds_an_interior_kci_dip():
    from scipy.optimize import minimize_scalar

    s0 = dip_scenario()
    tr = JointTrajectory(s0.start, s0.goal, 4.0)
    t = np.linspace(0, 4, 4001)
    poses = robot.fk_path(tr.at(t), robot.fk(s0.start)[0])
    kci = robot.kci(poses)
    i = int(np.argmin(kci))
    assert 500 < i < 3500  # an interior minimum
    res = minimize_scalar(lambda x: float(robot.kci(robot.fk(tr.at(x), near=poses[i]))),
                          bounds=(t[i - 1], t[i + 1]), method="bounded",
                          options={"xatol": 1e-12})
    for rate in (0.5, 100.0):
        ok, why, _, _ = verify(dip_scenario(res.fun + 1e-9, rate=rate), tr)
        assert not ok and "KCI" in why
        ok, why, _, _ = verify(dip_scenario(res.fun - 1e-5, rate=rate), tr)
        assert ok, why


def test_the_planner_detours_around_a_kci_dip():
    s = dip_scenario(0.15).validate()
    r = plan(s)
    assert r.initial_conflicts and r.initial_conflicts[0].startswith("KCI below 0.15")
    assert r.success, r.reason
    assert r.stats.min_kci >= 0.15


def test_the_first_grid_moves_the_joints_by_at_most_the_joint_step():
    from spmkit.planner.verification import JOINT_STEP, dense_check

    s = Scenario.from_file(PAPER).with_options(fk="exact")
    for traj in (JointTrajectory(s.start, s.goal, s.duration), plan(s).trajectory):
        check = dense_check(s.with_options(min_kci=None), traj)
        steps = np.linalg.norm(np.diff(check.theta, axis=0), axis=1)
        assert steps.max() <= JOINT_STEP
        assert check.times[0] == 0.0 and check.times[-1] == s.duration


def test_a_ball_that_touches_the_path_cannot_be_certified():
    # the ball's surface 1e-13 rad from the path at one sample: no finite sampling proves
    # the margin, so the plan is refused (not passed on a guess)
    t_touch = 2.0
    p = straight_pose(t_touch)
    side = np.cross(straight_pose(t_touch + 1e-3) - straight_pose(t_touch - 1e-3), [0, 0, 1.0])
    side /= np.linalg.norm(side)
    c = p + 0.01 * side
    radius = float(ball_distance(p, Ball(tuple(c), 0.0), "euler")) - 1e-13
    s = scenario_with([(c, radius)])
    ok, why, checks, _ = verify(s, JointTrajectory(s.start, s.goal, s.duration))
    assert not ok and ("cannot certify" in why or "violated" in why)
    assert checks.passed is False


# ------------------------------------------------------------------ every scenario message
LIMITS = "\n[limits]\nmax_velocity = 0.5\nmax_acceleration = 1.0\nmax_jerk = 5.0\n"
NO_DURATION = BASE_SCENARIO.replace("duration = 4.0\n", "")
ON_PATH = straight_pose(2.0).tolist()


@pytest.mark.parametrize("text, expected", [
    ('units = "kelvin"\n' + BASE_SCENARIO, "units: must be one of 'rad', 'deg', got 'kelvin'"),
    (BASE_SCENARIO + "\n[robot]\nbogus = 1\n", "robot.bogus: unknown key"),
    (BASE_SCENARIO + '\n[robot]\nmodel = "x"\n', "robot.model: must be one of 'agile-eye'"),
    ('name = "n"\n', "motion: is missing"),
    (NO_DURATION + "\n[limits]\n", "limits: give at least one of max_velocity"),
    (NO_DURATION + LIMITS.replace("max_jerk = 5.0", "max_jerk = 0"),
     "limits.max_jerk: must be > 0, got 0"),
    (NO_DURATION + LIMITS + "bogus = 1\n", "limits.bogus: unknown key"),
    (BASE_SCENARIO + "\n[[obstacles]]\ncenter = [0, 0, 0]\n", "obstacles[0].radius: is missing"),
    (BASE_SCENARIO + "\n[[obstacles]]\ncenter = [0, 0, 0]\nradius = 0.1\nname = 5\n",
     "obstacles[0].name: must be a string"),
    (BASE_SCENARIO + '\n[[obstacles]]\ncenter = [0, 0, 0]\nradius = "x"\n',
     "obstacles[0].radius: must be a number, got 'x'"),
    (BASE_SCENARIO + '\n[[obstacles]]\ncenter = [0, "y", 0]\nradius = 0.1\n',
     "obstacles[0].center[1]: must be a number, got 'y'"),
    (BASE_SCENARIO + "\n[[singular_points]]\ncenter = [0, 0, 0]\n",
     "singular_points[0].radius: is missing"),
    (BASE_SCENARIO + "\n[planner]\nmin_kci = -0.1\n", "planner.min_kci: must be >= 0, got -0.1"),
    (BASE_SCENARIO + "\n[planner]\nmin_kci = 1.5\n", "planner.min_kci: must be < 1, got 1.5"),
    (BASE_SCENARIO + "\n[planner]\nclearance = -1.0\n",
     "planner.clearance: must be >= 0, got -1.0"),
    (BASE_SCENARIO + "\n[planner]\nkci_length_tolerance = -1.0\n",
     "planner.kci_length_tolerance: must be >= 0, got -1.0"),
    (BASE_SCENARIO + "\n[planner]\nmax_iterations = 0\n",
     "planner.max_iterations: must be an integer >= 1, got 0"),
    (BASE_SCENARIO + "\n[planner]\nmax_backtracks = -1\n",
     "planner.max_backtracks: must be an integer >= 0, got -1"),
    (BASE_SCENARIO + "\n[planner]\namplitudes = []\n",
     "planner.amplitudes: must be a non-empty list of numbers"),
    (BASE_SCENARIO + '\n[planner]\namplitudes = [1.0, "x"]\n',
     "planner.amplitudes[1]: must be a number, got 'x'"),
    (BASE_SCENARIO + "\n[planner]\nrate = true\n", "planner.rate: must be a number, got True"),
    (BASE_SCENARIO.replace("start = [1.3206", "start = [1000.5"),
     "motion.start[0]: must be within +-1000 rad, got 1000.5 rad"),
    (BASE_SCENARIO + f"\n[[obstacles]]\ncenter = {robot.fk(GOAL)[0].tolist()}\nradius = 0.05\n",
     "motion.goal: the pose lies inside obstacles[0]"),
    (BASE_SCENARIO + f"\n[[singular_points]]\ncenter = {robot.fk(START)[0].tolist()}\n"
     "radius = 0.05\n", "motion.start: the pose lies inside singular_points[0]"),
    ('name = 3\n' + BASE_SCENARIO, "name: must be a string"),
])
def test_every_scenario_mistake_names_its_field(tmp_path, text, expected):
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError) as err:
        Scenario.from_file(p)
    assert f"{p}: {expected}" in str(err.value)


def test_the_scenario_keeps_what_the_file_says(tmp_path):
    pose = robot.fk(START)[0]
    text = ('name = "my <name>"\ndescription = "d"\n[robot]\nworking_mode = 5\n'
            + BASE_SCENARIO.replace("start = [1.3206, -0.0337, -1.1890]",
                                    f"start_pose = {pose.tolist()}")
            + "\n[planner]\nmax_backtracks = 0\nmin_kci = 0.0\nkci_length_tolerance = 0.0\n"
            f"\n[[singular_points]]\ncenter = {ON_PATH}\nradius = 0.01\n")
    p = tmp_path / "s.toml"
    p.write_text(text)
    s = Scenario.from_file(p)
    assert s.name == "my <name>" and s.description == "d" and s.working_mode == 5
    np.testing.assert_allclose(s.start, robot.ik(pose, 5), atol=1e-12)  # the mode's joints
    assert s.options.max_backtracks == 0 and s.options.min_kci == 0.0
    assert s.singular_points[0].kind == "singular point"
    assert s.singular_points[0].label == "singular point 1"
    # an angle of exactly the limit is accepted
    Scenario.from_file(_write(tmp_path, BASE_SCENARIO.replace("goal = [1.3461",
                                                              "goal = [1000.0")))


def _write(tmp_path, text):
    p = tmp_path / "t.toml"
    p.write_text(text)
    return p


def test_planner_option_messages_say_the_bound():
    with pytest.raises(ScenarioError, match=r"planner.rate: must be a finite number > 0"):
        PlannerOptions(rate=0.0)
    with pytest.raises(ScenarioError, match=r"planner.kci_length_tolerance: must be a finite "
                                            r"number >= 0"):
        PlannerOptions(kci_length_tolerance=-1e-3)
    assert PlannerOptions(kci_length_tolerance=0.0).kci_length_tolerance == 0.0
    assert PlannerOptions(min_kci=0.0).min_kci == 0.0


# ------------------------------------------------------------------ review findings
def test_a_folder_with_someone_elses_manifest_or_added_files_is_not_replaced(tmp_path):
    from spmkit._io import check_output_folder, output_transaction
    from spmkit.errors import OutputError

    web = tmp_path / "web"
    web.mkdir()
    (web / "manifest.json").write_text("{}")  # a web app's, not spmkit's
    (web / "index.html").write_text("precious")
    with pytest.raises(OutputError, match="not one spmkit wrote"):
        check_output_folder(web)
    out = tmp_path / "o"
    with output_transaction(out) as tmp:
        (tmp / "a.txt").write_text("x")
    check_output_folder(out)  # spmkit's own folder: replaceable
    (out / "notes.txt").write_text("mine")  # added by the user since
    with pytest.raises(OutputError, match="does not list"):
        check_output_folder(out)
    assert main(["atlas", "--no-maps", "--sweep", "alpha1=90", "--samples", "16",
                 "--out", str(web)]) == 2
    assert (web / "index.html").read_text() == "precious"


def test_a_batch_runs_again_into_the_same_folder(tmp_path, capsys):
    src = tmp_path / "in"
    src.mkdir()
    for k in range(2):
        (src / f"s{k}.toml").write_text(FREE)
    (tmp_path / "res").mkdir()
    (tmp_path / "res" / "README.txt").write_text("the user's own notes")
    for _ in range(2):
        assert main(["plan", str(src), "--out", str(tmp_path / "res"), "--no-figures",
                     "--quiet", "--jobs", "1"]) == 0
    assert (tmp_path / "res" / "README.txt").read_text() == "the user's own notes"
    assert {p.name for p in (tmp_path / "res").iterdir()} == {"README.txt", "s0", "s1"}


def test_a_scenario_file_whose_name_is_dots_is_refused(tmp_path, capsys):
    src = tmp_path / "in"
    src.mkdir()
    (src / "..toml").write_text(FREE)
    (src / "a.toml").write_text(FREE)
    assert main(["plan", str(src / "..toml"), str(src / "a.toml"), "--out",
                 str(tmp_path / "o")]) == 2
    assert "folder name" in capsys.readouterr().err


def test_a_bug_in_one_scenario_of_a_batch_is_its_own_row(tmp_path, capsys, monkeypatch):
    import spmkit.cli.plan as cli

    src = tmp_path / "in"
    src.mkdir()
    for name in ("a", "b"):
        (src / f"{name}.toml").write_text(FREE)
    real = cli.plan_file

    def buggy(path, *args):
        if path.stem == "a":
            raise ZeroDivisionError("boom")
        return real(path, *args)

    monkeypatch.setattr(cli, "plan_file", buggy)
    assert main(["plan", str(src), "--out", str(tmp_path / "o"), "--json", "--jobs", "1",
                 "--no-figures"]) == 2
    rows = {Path(r["scenario"]).stem: r for r in json.loads(capsys.readouterr().out)["plans"]}
    assert "internal error (ZeroDivisionError: boom)" in rows["a"]["error"]
    assert rows["b"]["success"]


@pytest.mark.parametrize(("argv", "message"), [
    (["atlas", "--seed", "-1", "--no-maps", "--sweep", "alpha1=90"], "--seed"),
    (["train", "--seed", "-5"], "--seed"),
    (["atlas", "--jobs", "0"], "--jobs"),
    (["atlas", "--scheduler", "tcp://127.0.0.1:1"], "give --sweep"),
])
def test_bad_seeds_jobs_and_a_lone_scheduler_are_one_line(tmp_path, capsys, argv, message):
    try:
        code = main([*argv, "--out", str(tmp_path / "o")])
    except SystemExit as exc:  # argparse's own errors exit (with our one-line message)
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "o").exists()


def test_ctrl_c_while_waiting_for_the_folder_lock_acts_at_once(tmp_path):
    import fcntl

    lock = os.open(tmp_path, os.O_RDONLY)
    fcntl.flock(lock, fcntl.LOCK_EX)  # another run is swapping its folder in
    try:
        proc = subprocess.Popen([sys.executable, "-m", "spmkit", "plan", "--out",
                                 str(tmp_path / "o"), "--no-figures", "--quiet", "--fk",
                                 "exact"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                text=True)
        deadline = time.monotonic() + 120
        # the manifest is the last file written before the swap waits for the lock
        while not list(tmp_path.glob(".o.*/manifest.json")) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()[1]
            time.sleep(0.02)
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        err = proc.communicate(timeout=10)[1]  # acts at once, with the lock still held
    finally:
        os.close(lock)
    assert proc.returncode == 130 and err == "spmkit: interrupted\n", err
    assert list(tmp_path.iterdir()) == []
