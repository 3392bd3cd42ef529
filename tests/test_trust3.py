"""Trust, round 3: what a hostile tester found, each checked independently.

Each test failed on the code before the fix it guards (issue "Trust, round 3");
the critical ones check the result with an independent computation (the FK of
the final joints against the given pose; the distance to the twin centre).
"""

import json
import os
import resource
import socket
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import BASE_SCENARIO
from scipy.spatial.transform import Rotation

from spmkit import AgileEye, Scenario, SphericalParallelManipulator, plan
from spmkit.errors import ScenarioError
from spmkit.planner.metrics import principal_euler
from spmkit.planner.scenario import Ball, PlannerOptions
from spmkit.rotations import geodesic_distance
from spmkit.trajectory import JointTrajectory

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_scenario.toml"
GENERAL = ROOT / "examples" / "general_spm_scenario.toml"
START, GOAL = np.array([1.3206, -0.0337, -1.1890]), np.array([1.3461, -0.1918, -0.3439])
agile = AgileEye()


def cli(*argv, timeout=180, **kw):
    return subprocess.run([sys.executable, "-m", "spmkit", *map(str, argv)],
                          capture_output=True, text=True, timeout=timeout, **kw)


class _Res:
    def __init__(self, code, out, err):
        self.returncode, self.stdout, self.stderr = code, out, err


def run(capsys, *argv):
    """The command line in this process (no interpreter start-up)."""
    from spmkit.cli import main

    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return _Res(code, out.out, out.err)


def one_line_error(res, code=2):
    assert res.returncode == code, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr and res.stderr.count("\n") == 1, res.stderr
    return res.stderr


def general_without_obstacles():
    text = GENERAL.read_text()
    return text[:text.index("[[obstacles]]")]


def tracked_end(result, rate=2000.0):
    """The pose the robot ends in, by an exact-FK tracking of the planned joints (dense)."""
    s = result.scenario
    t = np.linspace(0, result.trajectory.duration, int(result.trajectory.duration * rate) + 1)
    return s.robot.fk_path(result.trajectory.at(t), s.initial_pose)[-1]


# ------------------------------------------------------------------ 1. poses in another mode
def test_a_goal_pose_in_another_assembly_mode_is_refused_naming_the_modes(tmp_path):
    text = general_without_obstacles()
    s0 = Scenario.from_dict(tomllib.loads(text))
    sols = s0.robot.fk(s0.goal)
    sols = sols[np.isfinite(sols).all(-1)]
    # independently: the second FK solution of the goal's joints, not the tracked one
    other = np.rad2deg(sols[1])
    p = tmp_path / "s.toml"
    p.write_text(text.replace("goal_pose = [-17.189, -14.324, 28.648]",
                              f"goal_pose = {other.tolist()}"))
    with pytest.raises(ScenarioError, match=r"motion.goal_pose: the motion from the start's "
                                            r"assembly mode arrives at .*assembly mode 0 of 4.*"
                                            r"given \(assembly mode 1 of 4\)"):
        Scenario.from_file(p)
    # the command line: one line, exit 2, nothing written
    res = cli("plan", p, "--out", tmp_path / "o")
    assert "assembly mode 1 of 4" in one_line_error(res)
    assert not (tmp_path / "o").exists()
    # the original goal pose plans, and the robot really ends there (dense exact FK)
    r = plan(Scenario.from_dict(tomllib.loads(text)))
    assert r.success and r.verification.goal_pose_error < 1e-9
    end = tracked_end(r)
    assert geodesic_distance(end, r.scenario.goal_pose) < 1e-9


def test_a_via_pose_in_another_assembly_mode_is_refused():
    text = general_without_obstacles()
    s0 = Scenario.from_dict(tomllib.loads(text))
    mid = 0.5 * (s0.start + s0.goal)
    sols = s0.robot.fk(mid)
    sols = sols[np.isfinite(sols).all(-1)]
    via = np.rad2deg(sols[1])  # not the mode the motion passes in
    t = text.replace("duration = 4.0", f"duration = 4.0\nvia_poses = [{via.tolist()}]")
    with pytest.raises(ScenarioError, match=r"motion.via_poses\[0\]: the motion from the "
                                            r"start's assembly mode arrives"):
        Scenario.from_dict(tomllib.loads(t))
    t = text.replace("duration = 4.0",
                     f"duration = 4.0\nvia_poses = [{np.rad2deg(sols[0]).tolist()}]")
    r = plan(Scenario.from_dict(tomllib.loads(t)))
    assert r.success and r.verification.via_pose_error < 1e-9


def test_a_scenario_in_code_with_an_inconsistent_goal_pose_is_refused():
    pose = agile.fk(GOAL)[0]
    Scenario(START, GOAL, 4.0, 1.0, goal_pose=pose, options=PlannerOptions(fk="exact")).validate()
    with pytest.raises(ScenarioError, match=r"motion.goal_pose is [\d.]+ rad from every "
                                            r"assembly mode of motion.goal"):
        Scenario(START, GOAL, 4.0, 1.0, goal_pose=pose + 0.1).validate()
    # a pose of the goal's joints in another assembly mode than the one reached
    with pytest.raises(ScenarioError, match="assembly mode 1 of 4"):
        Scenario(START, GOAL, 4.0, 1.0, goal_pose=agile.fk(GOAL)[1]).validate()


def test_the_verification_checks_the_pose_reached_against_the_pose_given():
    from spmkit.planner.verification import verify

    pose = agile.fk(GOAL)[0]
    s = Scenario(START, GOAL, 4.0, 1.0, goal_pose=pose, options=PlannerOptions(fk="exact"))
    s.validate()
    # a scenario whose goal_pose changed behind the validation (a bypass): the verification
    # still measures the pose the motion reaches
    object.__setattr__(s, "goal_pose", agile.fk(GOAL)[2])
    ok, why, checks, _ = verify(s, s.trajectory())
    assert not ok and "ends" in why and checks.goal_pose_error > 1.0


def test_a_near_degenerate_coaxial_spm_never_claims_a_pose_it_does_not_reach():
    text = ('units = "deg"\n[robot]\nmodel = "spm"\nalpha1 = 89.999\nalpha2 = 90.001\n'
            'beta = 90\ngamma = 0\n[motion]\nstart_pose = [0, 0, 0]\ngoal_pose = [-5, -3, 4]\n'
            'duration = 4.0\navoidance_duration = 1.0\n[planner]\nfk = "exact"\n')
    try:
        r = plan(Scenario.from_dict(tomllib.loads(text)))
    except ScenarioError:
        return  # refused: fine
    if r.success:  # then it is true: the final joints' FK holds the goal pose, tracked
        end = tracked_end(r)
        assert geodesic_distance(end, np.deg2rad([-5, -3, 4])) < 1e-6


# ------------------------------------------------------------------ 2. twin Euler centres
def test_a_ball_centre_in_its_twin_euler_form_is_the_same_ball(tmp_path):
    text = PAPER.read_text()
    c = np.array([-1.0716, 1.1632, 0.4888])
    twin = np.array([c[0] + np.pi, np.pi - c[1], c[2] + np.pi])
    # independently (scipy): the twin is the same rotation
    assert Rotation.from_euler("ZYX", twin).approx_equal(Rotation.from_euler("ZYX", c))
    np.testing.assert_allclose(principal_euler(twin), c, atol=1e-12)
    p = tmp_path / "twin.toml"
    p.write_text(text.replace("center = [-1.0716, 1.1632, 0.4888]",
                              f"center = {twin.tolist()}"))
    a, b = plan(Scenario.from_file(PAPER), fk="exact"), plan(Scenario.from_file(p), fk="exact")
    assert a.success and b.success and len(b.detours) == len(a.detours) >= 1
    assert b.stats.clearance[0]["min_clearance"] == pytest.approx(
        a.stats.clearance[0]["min_clearance"], abs=1e-9)
    # the planned path keeps the ball's radius from the centre, measured from the twin
    # form with scipy's own Euler angles of the dense exact path
    t = np.linspace(0, 4, 8001)
    poses = agile.fk_path(b.trajectory.at(t), agile.fk(START)[0])
    d = np.linalg.norm(np.angle(np.exp(1j * (
        Rotation.from_euler("ZYX", poses).as_euler("ZYX")
        - Rotation.from_euler("ZYX", twin).as_euler("ZYX")))), axis=1)
    assert d.min() >= 0.05 - 1e-6
    # and the straight path would not (the premise: this ball needs its detour)
    base = agile.fk_path(JointTrajectory(START, GOAL, 4.0).at(t), agile.fk(START)[0])
    assert (geodesic_distance(base, principal_euler(twin)) < 0.05).any()


def test_pi_over_two_written_as_1_5708_is_not_flipped():
    np.testing.assert_allclose(principal_euler([0.3, 1.5708, -0.2]), [0.3, np.pi / 2, -0.2])
    np.testing.assert_allclose(principal_euler([0.3, 1.58, -0.2]),
                               [0.3 - np.pi, np.pi - 1.58, -0.2 + np.pi])


# ------------------------------------------------------------------ 4. duplicate names
def test_duplicate_ball_names_keep_every_ball_apart(tmp_path, capsys):
    text = PAPER.read_text()
    for k in (1, 2, 3):
        text = text.replace(f'name = "obstacle {k}"', 'name = "camera mount"')
    p = tmp_path / "dup.toml"
    p.write_text(text)
    res = run(capsys, "plan", p, "--out", tmp_path / "o", "--fk", "exact", "--no-figures")
    assert res.returncode == 0, res.stderr
    doc = json.loads((tmp_path / "o" / "plan.json").read_text())
    rows = doc["stats"]["clearance"]
    assert [r["name"] for r in rows[:3]] == ["camera mount"] * 3
    assert [r["field"] for r in rows[:3]] == ["obstacles[0]", "obstacles[1]", "obstacles[2]"]
    # the true smallest clearance (dense exact FK of the planned path, every ball)
    traj = JointTrajectory.from_dict(doc["trajectory"])
    t = np.linspace(0, traj.duration, 20001)
    poses = agile.fk_path(traj.at(t), agile.fk(START)[0])
    s = Scenario.from_file(p)
    true = min(np.linalg.norm(np.angle(np.exp(1j * (poses - np.array(b.center)))),
                              axis=1).min() - b.radius for b in s.balls)
    shown = float(res.stdout.split("min clearance ")[1].split(" rad")[0])
    assert shown == pytest.approx(true, abs=2e-4)
    base = doc["baseline"]["clearance"]
    assert min(r["min_clearance"] for r in base[:3]) < 0  # the straight path hits them


# ------------------------------------------------------------------ 5. many balls, bounded
def test_outputs_of_many_balls_cost_little(tmp_path):
    # 3 x 10^4 far balls (the tester's 10^5 took 5.9 GB in the report's samples; the
    # benchmarks measure 10^5): bounded memory, and the outputs cost little beside planning
    rng = np.random.default_rng(5)
    far = rng.uniform([-3, -1.5, -3], [3, -1.45, 3], (30_000, 3))
    lines = [PAPER.read_text().replace('fk = "neural"', 'fk = "exact"')]
    lines += [f"[[obstacles]]\ncenter = [{a:.6f}, {b:.6f}, {c:.6f}]\nradius = 0.001\n"
              for a, b, c in far]
    p = tmp_path / "many.toml"
    p.write_text("\n".join(lines))

    def limit():  # 2.5 GB of address space (the tester's limit was 3.5 GB)
        resource.setrlimit(resource.RLIMIT_AS, (2_500_000_000, 2_500_000_000))

    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "spmkit", "plan", str(p), "--out",
                          str(tmp_path / "o"), "--quiet", "--rate", "50"],
                         capture_output=True, text=True, timeout=600, preexec_fn=limit,
                         env=os.environ | {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"})
    wall = time.perf_counter() - t0
    assert res.returncode == 0, res.stderr[-2000:]
    doc = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert doc["success"] and len(doc["stats"]["clearance"]) == 30_010
    assert (tmp_path / "o" / "report.html").stat().st_size < 5_000_000
    assert wall < 120, wall


# ------------------------------------------------------------------ 6. general FK, bounded
def test_general_fk_memory_is_bounded_and_its_special_cases_are_right():
    code = ("import numpy as np, resource\n"
            "from spmkit import SphericalParallelManipulator as S\n"
            "r = S(60, 80, 40, 50, degrees=True)\n"
            "th = np.random.default_rng(0).uniform(-3, 3, (60000, 3))\n"
            "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
            "out = r.fk(th, on_invalid='nan')\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert int(res.stdout) < 250_000  # kB: 60000 poses in bounded chunks (was ~5.4 GB)
    # 6 modes where two of them are 3e-5 rad apart (det J ~ 1e-5): not 7
    r = SphericalParallelManipulator(102.14745356167538, 46.14053915426857, 38.17372619779783,
                                     56.68679293490785, degrees=True)
    th = np.array([1.0481118994706309, -2.3636269551353526, -2.366029274378757])
    assert r.fk(th, include_singular=True, return_count=True)[1] == 6
    # genuine twins 1.5e-7 rad apart (det J = +-9.4e-8): two modes, not one
    r = SphericalParallelManipulator(74.38319313879781, 52.38509575922219, 106.54026815951953,
                                     70.04746955359512, degrees=True)
    th = np.array([0.7420845694246618, -3.0318320734804125, 2.0366357780985522])
    sols, count = r.fk(th, include_singular=True, return_count=True)
    assert count == 4
    rot = Rotation.from_euler("ZYX", sols[:count]).as_matrix()
    # each within the twins' conditioning (sqrt(eps / F'') ~ 1e-8 rad) of the solutions
    # polished to 50 digits by mpmath, whose closest pair is the twins, 1.483e-7 rad apart
    from closure_reference import high_precision_modes

    angle, error = high_precision_modes(
        (74.38319313879781, 52.38509575922219, 106.54026815951953, 70.04746955359512), th,
        Rotation.from_matrix(rot).as_rotvec())
    assert max(error(i, rot[i]) for i in range(count)) < 2e-8
    gaps = sorted(angle(i, j) for i in range(count) for j in range(i + 1, count))
    assert 1e-7 < gaps[0] < 2e-7 < 1e-3 < gaps[1]
    # independently: each solution closes the three legs (w_i . v_i = cos alpha2)
    w = r._intermediate_axes(th)
    v = np.einsum("kij,lj->kli", rot, r.platform_axes)
    np.testing.assert_allclose(np.einsum("lj,klj->kl", w, v), np.cos(r.alpha2), atol=1e-12)


# ------------------------------------------------------------------ 7. a silent server
def test_a_server_that_accepts_and_never_answers_is_refused_within_the_timeout(tmp_path):
    pytest.importorskip("distributed")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    port = server.getsockname()[1]
    held = []
    stop = threading.Event()

    def accept():
        server.settimeout(0.5)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])  # accept, then stay silent
            except OSError:
                continue

    threading.Thread(target=accept, daemon=True).start()
    try:
        t0 = time.perf_counter()
        other = tmp_path / "other.toml"
        other.write_text(PAPER.read_text())
        res = cli("plan", PAPER, other, "--out", tmp_path / "o", "--scheduler",
                  f"tcp://127.0.0.1:{port}", timeout=60)
        assert "sent no Dask handshake" in one_line_error(res)
        assert time.perf_counter() - t0 < 20
    finally:
        stop.set()
        for c in held:
            c.close()
        server.close()


# ------------------------------------------------------------------ 8. names are text
def test_a_name_with_matplotlib_markup_plans_and_draws(tmp_path):
    from spmkit.report.figures import plot_kci, plot_path_3d, save_figure

    # the tester's name, as TOML writes it: "$\\frac{a}{$ mount"
    text = PAPER.read_text().replace('name = "obstacle 1"', r'name = "$\\frac{a}{$ mount"')
    p = tmp_path / "math.toml"
    p.write_text(text)
    r = plan(Scenario.from_file(p), fk="exact")
    assert r.success and r.scenario.balls[0].name == "$\\frac{a}{$ mount"
    for fig in (plot_kci(r), plot_path_3d(r)):  # drawing parses no mathtext of a name
        paths = save_figure(fig, tmp_path / "f", formats=("png",))
        assert paths[0].stat().st_size > 10_000


# ------------------------------------------------------------------ 10. train checks first
@pytest.mark.parametrize("argv, message", [
    (["--out", "FILE"], "exists and is not a folder"),
    (["--out", ""], "the folder name is empty"),
    (["--out", "/proc/spmkit-no"], "cannot write into"),
    (["--robot", ""], "--robot: empty"),
    (["--robot", "PAPER", "--per-mode"], "--per-mode"),
])
def test_train_refuses_its_arguments_before_training(tmp_path, capsys, argv, message):
    pytest.importorskip("jax")
    f = tmp_path / "file"
    f.write_text("x")
    argv = [str(f) if a == "FILE" else str(PAPER) if a == "PAPER" else a for a in argv]
    t0 = time.perf_counter()
    res = run(capsys, "train", *argv, "--quiet")
    assert message in one_line_error(res)
    assert time.perf_counter() - t0 < 30  # long before a network would train


# ------------------------------------------------------------------ 11. a tiny ball
def test_a_tiny_ball_between_planning_samples_is_detoured_and_verified():
    tr = JointTrajectory(START, GOAL, 4.0)
    t_ball = 2.035  # between the 100 Hz samples 2.03 and 2.04
    c = agile.fk_path(tr.at(np.array([0.0, t_ball])), agile.fk(START)[0])[-1]
    s = Scenario(START, GOAL, 4.0, 1.0, obstacles=(Ball(tuple(c), 0.003, "tiny"),),
                 options=PlannerOptions(fk="exact")).validate()
    r = plan(s)
    assert r.success and r.verification.passed and len(r.detours) >= 1, r.reason
    # independently: 20 kHz exact FK keeps the radius
    t = np.linspace(0, 4, 80001)
    poses = agile.fk_path(r.trajectory.at(t), agile.fk(START)[0])
    d = np.linalg.norm(np.angle(np.exp(1j * (poses - c))), axis=1)
    assert d.min() >= 0.003
    # and the planning samples alone never see it (the premise)
    samples = agile.fk_path(tr.at(tr.times(100.0)), agile.fk(START)[0])
    assert np.linalg.norm(np.angle(np.exp(1j * (samples - c))), axis=1).min() > 0.003


# ------------------------------------------------------------------ 12. huge integers
@pytest.mark.parametrize("edit", [
    ("duration = 4.0", "duration = " + "9" * 400),
    ("radius = 0.05", "radius = " + "1" * 400),
    ("working_mode = 0", "working_mode = " + "7" * 400),
    ('fk = "neural"', 'fk = "neural"\nmax_iterations = ' + "5" * 400 + ".0"),
])
def test_integers_of_400_digits_are_one_line_errors(tmp_path, capsys, edit):
    text = PAPER.read_text()
    assert edit[0] in text
    p = tmp_path / "big.toml"
    p.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(ScenarioError):
        Scenario.from_file(p)
    one_line_error(run(capsys, "plan", p, "--out", tmp_path / "o"))
    one_line_error(run(capsys, "atlas", p, "--out", tmp_path / "a", "--pairs", "0"))


def test_one_bad_file_does_not_abort_a_batch(tmp_path, capsys):
    d = tmp_path / "batch"
    d.mkdir()
    (d / "good.toml").write_text(BASE_SCENARIO + '\n[planner]\nfk = "exact"\n')
    (d / "bad.toml").write_text(BASE_SCENARIO.replace("duration = 4.0", "duration = "
                                                      + "9" * 400))
    res = run(capsys, "plan", d, "--out", tmp_path / "o", "--json", "--no-figures", "--jobs",
              "1")
    assert res.returncode == 2
    rows = {Path(r["scenario"]).name: r for r in json.loads(res.stdout)["plans"]}
    assert rows["good.toml"]["success"] and rows["bad.toml"]["error"]
    assert (tmp_path / "o" / "good" / "plan.json").is_file()


# ------------------------------------------------------------------ 13. batch folders
def test_a_folder_with_one_scenario_writes_into_its_stem(tmp_path, capsys):
    d = tmp_path / "scenarios"
    d.mkdir()
    (d / "only.toml").write_text(BASE_SCENARIO + '\n[planner]\nfk = "exact"\n')
    res = run(capsys, "plan", d, "--out", tmp_path / "o", "--no-figures")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "o" / "only" / "plan.json").is_file()
    assert not (tmp_path / "o" / "plan.json").exists()


# ------------------------------------------------------------------ 14. transactions
@pytest.mark.parametrize("command", [["singularities", "--points", "5"], ["figures"]])
def test_figures_and_singularities_never_overwrite_a_foreign_folder(tmp_path, capsys, command):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    res = run(capsys, *command, "--out", foreign)
    assert "did not write" in one_line_error(res)
    assert (foreign / "notes.txt").read_text() == "keep me"


def test_singularities_write_a_complete_set_and_replace_their_own(tmp_path, capsys):
    # (figures: test_cli_plan.test_figures_and_singularity_map checks its manifest)
    out = tmp_path / "o"
    for _ in range(2):  # the second run replaces the first's folder
        res = run(capsys, "singularities", "--points", "5", "--out", out, "--quiet")
        assert res.returncode == 0, res.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert set(manifest["files"]) == {p.name for p in out.iterdir()} - {"manifest.json"}


# ------------------------------------------------------------------ 15. via directions
def test_coaxial_vias_turn_the_way_the_poses_go(tmp_path):
    text = ('units = "deg"\n[robot]\nmodel = "spm"\nalpha1 = 60\nalpha2 = 75\nbeta = 70\n'
            'gamma = 0\n[motion]\nstart_pose = [0, 0, 0]\nvia_poses = [[120, 0, 0]]\n'
            'goal_pose = [240, 0, 0]\nduration = 6.0\navoidance_duration = 1.0\n'
            '[planner]\nfk = "exact"\n')
    s = Scenario.from_dict(tomllib.loads(text))
    r = plan(s)
    assert r.success, r.reason
    t = np.linspace(0, 6, 6001)
    th = r.trajectory.at(t)
    # the common turn of the three coaxial joints (about the downward axis) goes one way
    # through 120 deg to 240 deg, never back through 0
    turn = np.rad2deg(th.mean(axis=1) - th[0].mean())
    assert np.all(np.diff(turn) <= 1e-9) and turn[-1] == pytest.approx(-240, abs=1e-6)
    # independently: the platform's yaw (exact FK, tracked) is unwrapped monotone to 240
    poses = s.robot.fk_path(th, s.initial_pose)
    yaw = np.rad2deg(np.unwrap(poses[:, 0]))
    assert yaw[-1] - yaw[0] == pytest.approx(240, abs=1e-3)


# ------------------------------------------------------------------ 16. large --out
def test_a_large_foreign_folder_is_refused_without_a_walk(tmp_path):
    big = tmp_path / "big"
    big.mkdir()
    for k in range(200):
        sub = big / f"d{k}"
        sub.mkdir()
        for j in range(100):
            (sub / f"f{j}").touch()
    from spmkit._io import check_output_folder
    from spmkit.errors import OutputError

    t0 = time.perf_counter()
    with pytest.raises(OutputError, match="did not write"):
        check_output_folder(big)
    assert time.perf_counter() - t0 < 0.05  # the 20000 files are never listed


def test_an_out_symlink_is_refused(tmp_path, capsys):
    target = tmp_path / "real"
    target.mkdir()
    link = tmp_path / "link"
    link.symlink_to(target)
    res = run(capsys, "plan", "--out", link, "--fk", "exact", "--no-figures")
    assert "symbolic link" in one_line_error(res)
    assert link.is_symlink()


# ------------------------------------------------------------------ 17. printed names
def test_names_cannot_drive_the_terminal_or_forge_lines(tmp_path):
    text = (BASE_SCENARIO + '\n[planner]\nfk = "exact"\n')
    text = 'name = "x\\u001b[2J\\nfake: feasible, verified"\n' + text
    p = tmp_path / "evil.toml"
    p.write_text(text)
    res = cli("plan", p, "--out", tmp_path / "o", "--no-figures")
    assert res.returncode == 0
    assert "\x1b" not in res.stdout + res.stderr
    assert not any(line.startswith("fake:") for line in res.stdout.splitlines())
    assert "\\x1b[2J\\nfake" in res.stdout


# ------------------------------------------------------------------ 18. continuity
def test_the_assembly_mode_check_is_real():
    from spmkit.planner.verification import DenseCheck, _continuity

    s = Scenario(START, GOAL, 4.0, 1.0, options=PlannerOptions(fk="exact")).validate()
    tr = s.trajectory()
    t = np.linspace(0, 4, 401)
    theta = tr.at(t)
    poses = agile.fk_path(theta, s.initial_pose)
    assert _continuity(s, DenseCheck(True, times=t, theta=theta, poses=poses))[0]
    # the same joints with one sample's pose in another assembly mode: not continuous
    jumped = poses.copy()
    jumped[200] = agile.fk(theta[200])[1]
    ok, why = _continuity(s, DenseCheck(True, times=t, theta=theta, poses=jumped))
    assert not ok and ("det J" in why or "continuation" in why)


def test_general_fk_path_never_switches_between_twin_branches():
    # near a fold (det J = 0) two assembly modes merge; a path that crosses the fold
    # must end (NaN), never continue on the other branch (det J of the other sign)
    r = SphericalParallelManipulator(74.38319313879781, 52.38509575922219, 106.54026815951953,
                                     70.04746955359512, degrees=True)
    th0 = np.array([0.7420845694246618, -3.0318320734804125, 2.0366357780985522])
    assert r.fk(th0, include_singular=True, return_count=True)[1] == 4  # the twins are there
    rng = np.random.default_rng(4)
    for _ in range(20):
        d = rng.normal(size=3)
        d *= 2e-3 / np.linalg.norm(d)
        path = th0 + np.linspace(-1, 1, 81)[:, None] * d
        start = r.fk(path[0], on_invalid="nan")
        start = start[np.isfinite(start).all(-1)]
        for p0 in start:
            poses = r.fk_path(path, p0, on_invalid="nan")
            ok = np.isfinite(poses).all(-1)
            if ok.sum() < 2:
                continue
            j, _ = r.jacobians(poses[ok], 0, on_invalid="nan")
            det = np.linalg.det(j)
            assert np.all(np.sign(det) == np.sign(det[0]))


# ------------------------------------------------------------------ low: start-up, exits
@pytest.mark.parametrize("delay", [0.15, 0.3, 0.45, 0.6])
def test_ctrl_c_during_start_up_is_one_line(tmp_path, delay):
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "spmkit", "plan", "--out",
                             str(tmp_path / "o"), "--quiet"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    if proc.returncode == 0:
        pytest.skip("finished first")
    if proc.returncode == -signal.SIGINT and "_entry" not in err:
        # on a loaded machine the signal can arrive while the interpreter itself is still
        # starting (runpy importing the package, before any spmkit code has run and can
        # handle it): nothing of spmkit's to test
        pytest.skip("the signal came before spmkit's first line ran")
    assert proc.returncode == 130 and err == "spmkit: interrupted\n", err


def test_model_files_with_bad_arrays_or_numbers_are_refused(tmp_path):
    from spmkit.errors import ModelFileError
    from spmkit.neural import NeuralFK
    from spmkit.neural.fk import DEFAULT_MODELS  # noqa: F401

    src = ROOT / "src" / "spmkit" / "neural" / "models" / "best.npz"
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["metadata"]))
    key = next(k for k in arrays if k.endswith("W0"))
    for bad in (arrays[key].astype(np.float16), arrays[key].astype(complex),
                arrays[key].astype(str), np.full_like(arrays[key], np.nan)):
        p = tmp_path / "bad.npz"
        np.savez(p, **(arrays | {key: bad}))
        with pytest.raises(ModelFileError):
            NeuralFK.load(p)
    m = json.loads(json.dumps(meta))
    mode = next(iter(m["accuracy"]["network"]))
    m["accuracy"]["network"][mode]["geodesic_deg"]["p99"] = float("nan")
    p = tmp_path / "nan.npz"
    np.savez(p, **(arrays | {"metadata": np.array(json.dumps(m))}))
    with pytest.raises(ModelFileError, match="p99"):
        NeuralFK.load(p)


@pytest.mark.parametrize("argv, message", [
    (["ik", "1e300", "0", "0"], "beyond"),
    (["kci", "--csv", "EMPTY"], "no rows"),
    (["atlas", "--no-maps"], "nothing to do"),
])
def test_more_one_line_errors(tmp_path, capsys, argv, message):
    empty = tmp_path / "e.csv"
    empty.write_text("")
    argv = [str(empty) if a == "EMPTY" else a for a in argv]
    res = run(capsys, *argv)
    assert message in one_line_error(res)
    assert "Warning" not in res.stderr


def test_flags_are_bools_and_angles_are_numbers():
    from spmkit.errors import InvalidInputError

    for bad in ("yes", 1, None):
        with pytest.raises(InvalidInputError, match="degrees must be True or False"):
            agile.ik([0.1, 0.2, 0.3], degrees=bad)
    for bad in ("0.1 0.2 0.3", ["a", "b", "c"], [True, 0.2, 0.3]):
        with pytest.raises(InvalidInputError):
            agile.kci(bad)
