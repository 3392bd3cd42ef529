"""Scenarios and the planner: validation, the paper example, verification, failure."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import BASE_SCENARIO

from spmkit import AgileEye, Scenario, plan
from spmkit.errors import PlanningError, ScenarioError
from spmkit.planner.result import verify
from spmkit.planner.scenario import ball_distance
from spmkit.trajectory import JointTrajectory

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_scenario.toml"
robot = AgileEye()


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = BASE_SCENARIO


# ------------------------------------------------------------------ scenarios
def test_bundled_scenario_is_the_example_file():
    from importlib import resources

    packaged = (resources.files("spmkit.scenarios") / "paper.toml").read_text()
    assert packaged == PAPER.read_text()
    s = Scenario.from_file(PAPER)
    assert len(s.obstacles) == 6 and len(s.singular_points) == 4
    np.testing.assert_array_equal(s.start, [1.3206, -0.0337, -1.1890])
    assert s.duration == 4.0 and s.avoidance_duration == 1.0
    # singular points lie on the singular curves (to the file's 4-decimal rounding)
    for b in s.singular_points:
        assert robot.distance_to_singularity(np.array(b.center)) < 1e-4


@pytest.mark.parametrize("text, field", [
    (BASE + "\n[planner]\nspeed = 3\n", "planner.speed: unknown key"),
    (BASE.replace("[1.3206, -0.0337, -1.1890]", "[1.3206, -0.0337]"),
     "motion.start: must be a list of 3"),
    (BASE.replace("duration = 4.0", "duration = nan"), "motion.duration: must be finite"),
    (BASE.replace("duration = 4.0", "duration = -1.0"), "motion.duration: must be > 0"),
    (BASE + "\n[[obstacles]]\ncenter = [0, 0, 0]\nradius = -0.1\n",
     "obstacles[0].radius: must be >= 0"),
    (BASE + "\n[[obstacles]]\ncenter = [-1.189, 1.2118, 0.3707]\nradius = 0.05\n",
     "motion.start: the pose lies inside obstacles[0]"),
    (BASE.replace("avoidance_duration = 1.0", ""), "motion.avoidance_duration: is missing"),
    (BASE.replace("start = [1.3206, -0.0337, -1.1890]",
                  "start_pose = [1.5707963267948966, 0.2, 0.0]"),
     "motion.start_pose"),
    (BASE + "\n[robot]\nworking_mode = 9\n", "robot.working_mode"),
    (BASE + "\n[planner]\nfk = \"magic\"\n", "planner.fk: must be one of"),
    ("[motion\n", "not valid TOML"),
])
def test_invalid_scenarios_name_file_and_field(tmp_path, text, field):
    p = write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        Scenario.from_file(p)
    assert str(p) in str(err.value) and field in str(err.value)


def test_degrees_and_poses_and_limits(tmp_path):
    deg = BASE
    for text, v in (("[1.3206, -0.0337, -1.1890]", [1.3206, -0.0337, -1.1890]),
                    ("[1.3461, -0.1918, -0.3439]", [1.3461, -0.1918, -0.3439])):
        assert text in deg
        deg = deg.replace(text, str(np.rad2deg(v).tolist()))
    s = Scenario.from_file(write(tmp_path, 'units = "deg"\n' + deg))
    np.testing.assert_allclose(s.start, [1.3206, -0.0337, -1.1890], atol=1e-14)
    pose = robot.fk([1.3206, -0.0337, -1.1890])[0]
    text = BASE.replace("start = [1.3206, -0.0337, -1.1890]", f"start_pose = {pose.tolist()}")
    s = Scenario.from_file(write(tmp_path, text))
    np.testing.assert_allclose(s.start, [1.3206, -0.0337, -1.1890], atol=1e-12)
    lim = BASE.replace("duration = 4.0\n", "") + ("\n[limits]\nmax_velocity = 0.5\n"
                                                  "max_acceleration = 1.0\nmax_jerk = 5.0\n")
    s = Scenario.from_file(write(tmp_path, lim))
    tr = JointTrajectory(s.start, s.goal, s.duration)
    rep = tr.limits_report(0.5, 1.0, 5.0)
    assert rep.within_limits and max(r.max() for r in rep.ratios().values()) == pytest.approx(1)


# ------------------------------------------------------------------ the paper example
@pytest.fixture(scope="module")
def paper_result():
    return plan(Scenario.from_file(PAPER), fk="exact")


def test_paper_plan_succeeds_and_is_independently_verified(paper_result):
    r = paper_result
    assert r.success, r.reason
    s = r.scenario
    assert r.initial_conflicts and len(r.detours) >= 2
    tr = r.trajectory
    # independent check at 2 kHz: exact FK with mode tracking from the start's box mode
    t = np.linspace(0, s.duration, 8001)
    poses = robot.fk_path(tr.at(t), robot.fk(s.start)[0])
    for b in s.balls:
        assert ball_distance(poses, b, "euler").min() >= b.radius - 1e-9, b.label
    assert robot.kci(poses).min() >= s.options.min_kci
    np.testing.assert_array_equal(tr.at(0.0), s.start)
    np.testing.assert_allclose(tr.at(s.duration), s.goal, rtol=0, atol=1e-12)
    # the windows sit inside the motion, one after another, each of length T*
    ds = tr.detours
    assert all(d.duration == s.avoidance_duration for d in ds)
    assert all(ds[k].end_time <= ds[k + 1].start_time + 1e-12 for k in range(len(ds) - 1))
    # each detour satisfies the plane of Eq. (14) it was optimised under (deflection
    # perpendicular to the motion at the window's closest approach): checked through the
    # reported weights being inside the bound
    for d in r.detours:
        assert max(abs(w) for w in d.weights) <= s.options.weight_bound() + 1e-12
    assert r.verification["passed"] and r.verification["c3_continuous"]
    json.dumps(r.to_dict())  # serialisable


def test_neural_planning_gives_the_same_plan(paper_result):
    r = plan(Scenario.from_file(PAPER), fk="neural")
    assert r.success
    assert len(r.detours) == len(paper_result.detours)
    for a, b in zip(r.detours, paper_result.detours, strict=True):
        np.testing.assert_allclose(a.weights, b.weights, atol=1e-6)
        assert a.amplitude == b.amplitude


def test_verification_rejects_a_colliding_trajectory(paper_result):
    s = paper_result.scenario
    ok, why, checks, _ = verify(s, JointTrajectory(s.start, s.goal, s.duration))
    assert not ok and "obstacle 1" in why and checks["min_margin"] < 0


def test_infeasible_scenario_fails_with_a_reason(tmp_path):
    # a wall: a big ball across the middle of the path, start and goal outside it
    pose = robot.fk(JointTrajectory([1.3206, -0.0337, -1.1890], [1.3461, -0.1918, -0.3439],
                                    4.0).at(2.0))[0]
    text = BASE + f'\n[[obstacles]]\nname = "wall"\ncenter = {pose.tolist()}\nradius = 0.3\n'
    text += "\n[planner]\nfk = \"exact\"\namplitudes = [10.0, 100.0]\n"
    r = plan(Scenario.from_file(write(tmp_path, text)))
    assert not r.success
    assert "wall" in r.reason and "tried L = 10, 100" in r.reason
    with pytest.raises(PlanningError, match="wall"):
        r.raise_for_failure()
