"""Scenarios (spmkit.planner.scenario, scenario_file): what a file or the API may say."""

import json
import re
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import BASE_SCENARIO, cli, one_line_error, run_cli

from spmkit import AgileEye, Scenario, plan
from spmkit.errors import ScenarioError
from spmkit.metrics import principal_euler
from spmkit.planner.scenario import PlannerOptions
from spmkit.rotations import geodesic_distance
from spmkit.trajectory import JointTrajectory

START, GOAL = np.array([1.3206, -0.0337, -1.1890]), np.array([1.3461, -0.1918, -0.3439])


robot = AgileEye()


def straight_pose(t):
    """The exact pose of the straight paper path at time t (s), tracked from the start."""
    tr = JointTrajectory(START, GOAL, 4.0)
    return robot.fk_path(tr.at(np.array([0.0, t])), robot.fk(START)[0])[-1]


LIMITS = "\n[limits]\nmax_velocity = 0.5\nmax_acceleration = 1.0\nmax_jerk = 5.0\n"


NO_DURATION = BASE_SCENARIO.replace("duration = 4.0\n", "")


ON_PATH = straight_pose(2.0).tolist()


def _write(tmp_path, text):
    p = tmp_path / "t.toml"
    p.write_text(text)
    return p


ROOT = Path(__file__).resolve().parents[1]


PAPER = ROOT / "examples" / "paper_scenario.toml"


GENERAL = ROOT / "examples" / "general_spm_scenario.toml"


agile = AgileEye()


def general_without_obstacles():
    text = GENERAL.read_text()
    return text[:text.index("[[obstacles]]")]


def tracked_end(result, rate=2000.0):
    """The pose the robot ends in, by an exact-FK tracking of the planned joints (dense)."""
    s = result.scenario
    t = np.linspace(0, result.trajectory.duration, int(result.trajectory.duration * rate) + 1)
    return s.robot.fk_path(result.trajectory.at(t), s.initial_pose)[-1]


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


def test_planner_option_messages_say_the_bound():
    with pytest.raises(ScenarioError, match=r"^planner.rate: must be > 0, got 0.0$"):
        PlannerOptions(rate=0.0)
    with pytest.raises(ScenarioError, match=r"^planner.kci_length_tolerance: must be >= 0"):
        PlannerOptions(kci_length_tolerance=-1e-3)
    assert PlannerOptions(kci_length_tolerance=0.0).kci_length_tolerance == 0.0
    assert PlannerOptions(min_kci=0.0).min_kci == 0.0


@pytest.mark.parametrize(("key", "bad"), [
    ("fk", "magic"), ("model", 3), ("min_kci", 1.0), ("min_kci", -0.5), ("clearance", -0.1),
    ("distance", "manhattan"), ("objective", ""), ("scaling", None), ("rate", 0),
    ("rate", True), ("max_weight", -1.0), ("amplitudes", []), ("amplitudes", [1.0, -2.0]),
    ("kci_length_tolerance", float("inf")), ("max_iterations", 0), ("max_iterations", 2.0),
    ("max_backtracks", -1), ("model_file", ""), ("interference_clearance", -1e-9),
])
def test_one_field_schema_gives_a_file_and_the_api_the_same_message(key, bad):
    # issue 33 section 4: one statement of each option's bounds, read by the TOML parser,
    # the dataclass and the command line
    from spmkit.planner.options import PLANNER_FIELDS

    assert set(PLANNER_FIELDS) == set(PlannerOptions.__dataclass_fields__)
    with pytest.raises(ScenarioError) as in_code:
        PlannerOptions(**{key: bad})
    assert str(in_code.value).startswith(f"planner.{key}")
    if bad is not None:  # (TOML has no null: a file cannot say it)
        with pytest.raises(ScenarioError) as in_file:
            Scenario.from_dict(tomllib.loads(BASE_SCENARIO) | {"planner": {key: bad}})
        assert str(in_file.value) == f"<scenario>: {in_code.value}"
    # every option's default passes its own check
    assert PlannerOptions() == PlannerOptions(**{k: f.default for k, f in
                                                 PLANNER_FIELDS.items()})


@pytest.mark.parametrize(("argv", "message"), [
    (["--rate", "0"], "argument --rate: must be > 0, got 0.0"),
    (["--rate", "x"], "argument --rate: must be a number, got 'x'"),
    (["--rate", "nan"], "argument --rate: must be finite, got nan"),
    (["--fk", "magic"], "argument --fk: invalid choice: 'magic'"),
])
def test_the_command_line_reads_the_same_fields(tmp_path, argv, message):
    res = cli("plan", tmp_path / "none.toml", "--out", tmp_path / "o", *argv)
    assert message in one_line_error(res)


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


def test_pi_over_two_written_as_1_5708_is_not_flipped():
    np.testing.assert_allclose(principal_euler([0.3, 1.5708, -0.2]), [0.3, np.pi / 2, -0.2])
    np.testing.assert_allclose(principal_euler([0.3, 1.58, -0.2]),
                               [0.3 - np.pi, np.pi - 1.58, -0.2 + np.pi])


def test_duplicate_ball_names_keep_every_ball_apart(tmp_path, capsys):
    text = PAPER.read_text()
    for k in (1, 2, 3):
        text = text.replace(f'name = "obstacle {k}"', 'name = "camera mount"')
    p = tmp_path / "dup.toml"
    p.write_text(text)
    res = run_cli(capsys, "plan", p, "--out", tmp_path / "o", "--fk", "exact", "--no-figures")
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
    one_line_error(run_cli(capsys, "plan", p, "--out", tmp_path / "o"))
    one_line_error(run_cli(capsys, "atlas", p, "--out", tmp_path / "a", "--pairs", "0"))
