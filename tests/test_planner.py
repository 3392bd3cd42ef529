"""Scenarios and the planner: validation, the paper example, verification, failure."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import BASE_SCENARIO
from scipy.spatial.transform import Rotation

from spmkit import AgileEye, Scenario, plan
from spmkit.errors import AssemblyModeJumpError, PlanningError, ScenarioError
from spmkit.metrics import ball_distance, principal_euler
from spmkit.planner.scenario import Ball, PlannerOptions
from spmkit.planner.verification import verify
from spmkit.rotations import geodesic_distance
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
    (BASE.replace("start = [1.3206, -0.0337, -1.1890]",
                  "start_pose = [1.5707963267948966, 0.2, 0.0]"),
     "motion.start_pose"),
    (BASE + "\n[robot]\nworking_mode = 9\n", "robot.working_mode"),
    (BASE + "\n[planner]\nfk = \"magic\"\n", "planner.fk: must be one of"),
    (BASE + "\n[planner]\nmax_backtracks = -1\n", "planner.max_backtracks: must be an integer"),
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
    # the weights respect their bound (the plane of Eq. (14) is tested in
    # test_planner_parts.py, against an independent computation of t_c, theta_ref and n)
    for d in r.detours:
        assert max(abs(w) for w in d.weights) <= s.options.weight_bound() + 1e-12
    assert r.verification.passed and r.verification.c3_continuous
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
    assert not ok and "obstacle 1" in why and checks.min_margin < 0


def test_infeasible_scenario_fails_with_a_reason(tmp_path):
    # a wall: a big ball across the middle of the path, start and goal outside it
    pose = robot.fk(JointTrajectory([1.3206, -0.0337, -1.1890], [1.3461, -0.1918, -0.3439],
                                    4.0).at(2.0))[0]
    text = BASE + f'\n[[obstacles]]\nname = "wall"\ncenter = {pose.tolist()}\nradius = 0.3\n'
    # with |w| <= 0.001 and L <= 100 no deflection reaches out of it
    text += "\n[planner]\nfk = \"exact\"\namplitudes = [10.0, 100.0]\nmax_weight = 0.001\n"
    r = plan(Scenario.from_file(write(tmp_path, text)))
    assert not r.success
    assert "wall" in r.reason and "tried L = 10, 100" in r.reason
    with pytest.raises(PlanningError, match="wall"):
        r.raise_for_failure()


# ------------------------------------------------------------------ crowded scenarios
def _random_like(start, goal, balls, **options):
    """A scenario of benchmarks/bench_planner.py's kind (T = 4 s, T* = 1 s, min KCI 0.02)."""
    return Scenario(np.array(start), np.array(goal), 4.0, 1.0,
                    obstacles=tuple(Ball(c, r, f"ball {k + 1}") for k, (c, r) in enumerate(balls)),
                    options=PlannerOptions(fk="exact", min_kci=0.02, **options)).validate()


def _independently_clear(r):
    """Exact FK at 2 kHz with mode tracking: outside every ball, KCI above the bound."""
    s = r.scenario
    t = np.linspace(0, s.duration, 8001)
    poses = robot.fk_path(r.trajectory.at(t), robot.fk(s.start)[0])
    return (all(ball_distance(poses, b, "euler").min() >= b.radius for b in s.balls)
            and robot.kci(poses).min() >= s.options.min_kci)


# three balls (benchmark scenario 11): the first conflict's own window leaves a later one
# unsolvable; going back and moving the first window solves them all
CROWDED = ([0.040170100887615634, -0.3856657510151881, 0.9945448190988845],
           [0.6221170263810081, -1.0749373548340728, -1.0669685125808226],
           [((-0.3554894136108725, -0.7058643527726053, 0.5598222107745497), 0.052273419602159615),
            ((-0.27919905385252125, -0.7056761239725824, 0.5215675940712254), 0.0558418009426542),
            ((0.07054410398203681, -0.7226731852170097, 0.3577707915081747), 0.0696809291432578)])


def test_backtracking_solves_what_greedy_windows_cannot():
    greedy = plan(_random_like(*CROWDED, max_backtracks=0))
    assert not greedy.success and "0 backtracks" in greedy.reason
    assert not _independently_clear(greedy)
    r = plan(_random_like(*CROWDED))
    assert r.success, r.reason
    assert r.backtracks >= 1 and r.to_dict()["backtracks"] == r.backtracks
    assert _independently_clear(r)


def test_crowded_balls_use_a_cluster_window():
    # six balls crowded in the middle of the motion (benchmark scenario 4): neither T*
    # windows nor shorter ones clear them all; the last resort, one wider hump, does
    s = _random_like(
        [0.760939641901207, 0.32002827414939206, 0.11793357547877958],
        [0.961215557212224, -0.8352864149914513, -0.7947039123042527],
        [((-0.49146476216648355, 0.03000670556403553, 0.8232415193649737), 0.04661536149484899),
         ((-0.4310423390839253, 0.0576114579303325, 0.8186603838685859), 0.04095396394398229),
         ((-0.1469289564109067, 0.12304950556573965, 0.8109795532112977), 0.04523082033243558),
         ((-0.24573447544393595, 0.11867046134612143, 0.8137571236952839), 0.04079347142003201),
         ((-0.551671125973785, -0.01728866160247848, 0.8450539647728584), 0.04263774181470801),
         ((-0.5508350356343159, -0.003965482709537137, 0.8270020062711335), 0.06702858308857676)])
    r = plan(s)
    assert r.success, r.reason
    assert _independently_clear(r)
    t_star = s.avoidance_duration
    assert [d.duration for d in r.detours] == [1.5 * t_star]


def test_a_straight_path_through_a_singularity_is_detoured():
    # the straight joint path's platform jumps between assembly modes near t = 2.26 s
    # (it crosses a singular curve): a conflict of its own, that a detour removes
    start = [-2.052371232921372, 1.1882847629361788, -0.8533749585650799]
    goal = [-1.3091470595058448, 0.1062460195764321, 0.4745780731237814]
    straight = JointTrajectory(start, goal, 4.0).at(np.linspace(0, 4, 401))
    with pytest.raises(AssemblyModeJumpError):
        robot.fk_path(straight, robot.fk(start)[0])
    r = plan(_random_like(start, goal, []))
    assert r.success, r.reason
    assert r.initial_conflicts and "singularity" in r.initial_conflicts[0]
    assert _independently_clear(r)  # fk_path at 2 kHz raises on any jump


# ------------------------------------------------------------ careless and hostile input
# (each failed on the code before the fix it guards: the trust rounds' findings)
# a motion whose KCI dips in the middle (0.354 at the start, 0.120 at t = 1.98 s, 0.407 at
# the goal): the KCI bound is then tested between samples, away from the ends
DIP_START, DIP_GOAL = np.array([0.939, 0.2691, -0.8432]), np.array([-0.851, -0.0749, -0.8974])


def dip_scenario(min_kci=None, **kw):
    s, g = robot.ik(DIP_START), robot.ik(DIP_GOAL)
    return Scenario(s, g, 4.0, 1.0, options=PlannerOptions(fk="exact", min_kci=min_kci, **kw))


START, GOAL = np.array([1.3206, -0.0337, -1.1890]), np.array([1.3461, -0.1918, -0.3439])


agile = AgileEye()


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
