"""The verification of a plan (spmkit.planner.verification): every interval certified."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from spmkit import AgileEye, Scenario, plan
from spmkit.metrics import ball_distance
from spmkit.planner.scenario import Ball, PlannerOptions
from spmkit.planner.verification import POSE_STEP, verify
from spmkit.trajectory import JointTrajectory

ROOT = Path(__file__).resolve().parents[1]


PAPER = ROOT / "examples" / "paper_scenario.toml"


START, GOAL = np.array([1.3206, -0.0337, -1.1890]), np.array([1.3461, -0.1918, -0.3439])


robot = AgileEye()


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


# a motion whose KCI dips in the middle (0.354 at the start, 0.120 at t = 1.98 s, 0.407 at
# the goal): the KCI bound is then tested between samples, away from the ends
DIP_START, DIP_GOAL = np.array([0.939, 0.2691, -0.8432]), np.array([-0.851, -0.0749, -0.8974])


def dip_scenario(min_kci=None, **kw):
    s, g = robot.ik(DIP_START), robot.ik(DIP_GOAL)
    return Scenario(s, g, 4.0, 1.0, options=PlannerOptions(fk="exact", min_kci=min_kci, **kw))


agile = AgileEye()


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
