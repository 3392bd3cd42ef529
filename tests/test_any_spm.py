"""Any symmetric 3-RRR SPM through the planner: general and coaxial geometries."""

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from spmkit import AgileEye, Scenario, SphericalParallelManipulator, plan
from spmkit.errors import InvalidInputError, ScenarioError
from spmkit.planner.scenario import Ball, PlannerOptions
from spmkit.robots.base import SphericalManipulator

ROOT = Path(__file__).resolve().parents[1]
GENERAL = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
COAXIAL = SphericalParallelManipulator(60, 75, 70, 0, degrees=True)


def many_start_fk(robot, theta, starts=150, seed=0):
    """Every regular assembly mode of ``theta`` by Newton (least squares) on the closure
    equations from many random orientations: independent of spmkit's FK."""
    w = robot._intermediate_from_theta(np.asarray(theta, float))
    v0 = robot.platform_axes
    target = np.cos(robot.alpha2)

    def residual(r):
        v = Rotation.from_rotvec(r).as_matrix() @ v0.T  # columns v_i
        return np.einsum("ij,ji->i", w, v) - target

    found = []
    for r0 in Rotation.random(starts, random_state=seed).as_rotvec():
        sol = least_squares(residual, r0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
        if np.abs(sol.fun).max() > 1e-11:
            continue
        rot = Rotation.from_rotvec(sol.x)
        e = rot.as_euler("ZYX")
        if float(robot.kci(e, 0)) < 1e-6 and float(robot.kci(e, 7)) < 1e-6:
            continue
        if all((rot.inv() * Rotation.from_euler("ZYX", f)).magnitude() > 1e-6 for f in found):
            found.append(e)
    return np.array(found)


@pytest.mark.parametrize("robot", [GENERAL, COAXIAL], ids=["general", "coaxial"])
def test_fk_finds_every_mode_a_many_start_newton_finds(robot):
    rng = np.random.default_rng(1)
    for _ in range(3):
        e = rng.uniform(-0.4, 0.4, 3)
        theta = robot.ik(e, 0)
        ours = robot.fk(theta)
        ours = ours[np.isfinite(ours).all(-1)]
        ref = many_start_fk(robot, theta)
        assert len(ref) >= 1 and len(ours) >= len(ref)
        for f in ref:  # each independent solution is one of ours, to 1e-8 rad
            d = (Rotation.from_euler("ZYX", ours).inv() * Rotation.from_euler("ZYX", f))
            assert d.magnitude().min() < 1e-8
        np.testing.assert_allclose(robot.ik(ours[[np.argmin(np.abs(ours - e).sum(-1))]], 0),
                                   theta[None], atol=1e-10)


def test_the_generic_mode_tracking_is_the_agile_eyes_closed_form():
    ae = AgileEye()
    rng = np.random.default_rng(2)
    e0, e1 = rng.uniform(-0.6, 0.6, (2, 3))
    path = e0 + np.linspace(0, 1, 300)[:, None] * (e1 - e0)
    theta = np.stack([ae.ik(path), ae.ik(path[::-1])])
    starts = ae.fk(theta[:, 0])[:, 0]
    np.testing.assert_allclose(SphericalManipulator.fk_path(ae, theta, starts),
                               ae.fk_path(theta, starts), rtol=0, atol=1e-12)


@pytest.mark.parametrize("robot", [GENERAL, COAXIAL], ids=["general", "coaxial"])
def test_tracking_a_path_of_a_general_spm(robot):
    e0, e1 = np.array([0.1, 0.05, 0.0]), np.array([0.4, -0.15, 0.35])
    path = e0 + np.linspace(0, 1, 257)[:, None] * (e1 - e0)
    theta = robot.ik(path)
    got = robot.fk_path(theta, e0)
    np.testing.assert_allclose(got, path, rtol=0, atol=1e-10)  # the IK's own poses back
    # a jump (a step of 2 rad in one joint) raises, or is NaN at both of its samples
    bad = theta.copy()
    bad[100:, 0] += 2.0
    with pytest.raises(Exception, match="jumps"):
        robot.fk_path(bad, e0)
    nan = robot.fk_path(bad, e0, on_invalid="nan")
    assert np.isnan(nan[99:101]).all() and np.isfinite(nan[:99]).all()


def test_a_coaxial_spm_turns_beyond_pi_about_its_axis():
    start = COAXIAL.ik(np.zeros(3))
    turn = np.deg2rad(270)
    theta = start - np.linspace(0, turn, 2001)[:, None]  # every joint: a turn about the axis
    poses = COAXIAL.fk_path(theta, np.zeros(3))
    yaw = np.unwrap(poses[:, 0])
    np.testing.assert_allclose(yaw, np.linspace(0, turn, 2001), atol=1e-9)
    np.testing.assert_allclose(poses[:, 1:], 0.0, atol=1e-9)
    kci = COAXIAL.kci(poses)
    np.testing.assert_allclose(kci, kci[0], atol=1e-12)  # the turn is a symmetry


def test_geometry_limits():
    SphericalParallelManipulator(60, 75, 70, 0, degrees=True)  # coaxial exists
    with pytest.raises(InvalidInputError, match="beta = 0: the platform joints"):
        SphericalParallelManipulator(60, 75, 0, 30, degrees=True)
    with pytest.raises(InvalidInputError, match="gamma"):
        SphericalParallelManipulator(60, 75, 70, 180, degrees=True)
    with pytest.raises(InvalidInputError, match="alpha1"):
        SphericalParallelManipulator(0, 75, 70, 30, degrees=True)


# ------------------------------------------------------------------ planning
def test_the_general_spm_scenario_file_plans_verified():
    s = Scenario.from_file(ROOT / "examples" / "general_spm_scenario.toml")
    assert isinstance(s.robot, SphericalParallelManipulator)
    assert s.robot == GENERAL and s.options.fk == "exact" and s.options.min_kci == 0.3
    np.testing.assert_allclose(s.initial_pose, np.deg2rad([17.189, 11.459, -22.918]))
    res = plan(s)
    assert res.success, res.reason
    assert len(res.trajectory.detours) == 3 and res.verification.passed
    assert res.stats.min_kci >= 0.3
    assert all(c["min_clearance"] >= 0 for c in res.stats.clearance)
    assert res.scenario.to_dict()["robot"] == {"model": "spm", "working_mode": 0,
                                               **{k: pytest.approx(np.deg2rad(v), abs=1e-12)
                                                  for k, v in zip(("alpha1", "alpha2", "beta",
                                                                   "gamma"), (60, 80, 40, 50),
                                                                  strict=True)}}


def test_a_coaxial_turn_around_obstacles_plans_verified():
    start = COAXIAL.ik(np.zeros(3))
    goal = start - np.deg2rad(150)
    free = Scenario(start, goal, 5.0, 1.0, robot=COAXIAL, start_pose=np.zeros(3),
                    options=PlannerOptions(fk="exact"))
    t = np.linspace(0, 5, 501)
    poses = COAXIAL.fk_path(free.trajectory().at(t), np.zeros(3))
    balls = tuple(Ball(tuple(poses[i]), 0.05, f"o{k}") for k, i in enumerate((150, 250, 350)))
    s = Scenario(start, goal, 5.0, 1.0, robot=COAXIAL, start_pose=np.zeros(3), obstacles=balls,
                 options=PlannerOptions(fk="exact", min_kci=0.3)).validate()
    res = plan(s)
    assert res.success, res.reason
    end = COAXIAL.fk_path(res.trajectory.at(t), np.zeros(3))[-1]
    np.testing.assert_allclose(end, [np.deg2rad(150), 0, 0], atol=1e-9)


@pytest.mark.parametrize("robot_table, expected", [
    ('model = "spm"\nalpha1 = 1.0\nalpha2 = 1.4\nbeta = 0.7',
     "robot: robot model 'spm' needs gamma"),
    ('model = "spm"\nalpha1 = 1.0\nalpha2 = 1.4\nbeta = 0.0\ngamma = 0.5',
     "robot: geometry angles must lie in (0, pi)"),
    ('model = "agile-eye"\nalpha1 = 1.0', "robot.alpha1: is not a key of robot model 'agile-eye'"),
    ('model = "spm"\nalpha1 = "x"\nalpha2 = 1.4\nbeta = 0.7\ngamma = 0.5',
     "robot.alpha1: must be a number, got 'x'"),
])
def test_robot_geometry_mistakes_name_their_field(tmp_path, robot_table, expected):
    p = tmp_path / "s.toml"
    p.write_text(f"[robot]\n{robot_table}\n[motion]\nstart_pose = [0.1, 0.1, 0.0]\n"
                 "goal_pose = [0.2, -0.1, 0.1]\nduration = 4.0\navoidance_duration = 1.0\n")
    with pytest.raises(ScenarioError) as err:
        Scenario.from_file(p)
    assert f"{p}: {expected}" in str(err.value)


def test_a_general_spm_needs_the_exact_fk_until_a_network_is_trained(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[robot]\nmodel = "spm"\nalpha1 = 1.0472\nalpha2 = 1.3963\nbeta = 0.6981\n'
                 'gamma = 0.8727\n[motion]\nstart_pose = [0.3, 0.2, -0.4]\n'
                 'goal_pose = [-0.3, -0.25, 0.5]\nduration = 4.0\navoidance_duration = 1.0\n'
                 '[planner]\nfk = "neural"\n')
    s = Scenario.from_file(p)  # a scenario is data: the network is needed to plan with it
    with pytest.raises(ScenarioError, match=r"planner\.fk: 'neural' needs a network trained"):
        plan(s)
    # issue 32 item 7: the override asks for exactly what the refusal suggests
    assert plan(s, fk="exact").success
    from spmkit.cli import main

    assert main(["plan", str(p), "--fk", "exact", "--out", str(tmp_path / "o"), "--quiet"]) == 0
    p.write_text(p.read_text().replace('fk = "neural"', 'min_kci = 0.1'))
    assert Scenario.from_file(p).options.fk == "exact"  # the default for a general SPM


def test_a_neural_override_on_a_general_spm_is_refused_in_one_line(tmp_path, capsys):
    from spmkit.cli import main

    s = Scenario.from_file(ROOT / "examples" / "general_spm_scenario.toml")
    with pytest.raises(ScenarioError, match=r"planner\.fk: 'neural' needs a network"):
        plan(s, fk="neural")
    from spmkit.neural import NeuralFK

    with pytest.raises(ScenarioError, match="the network was trained for AgileEye"):
        plan(s, fk="neural", model=NeuralFK.load_default("best"))
    code = main(["plan", str(ROOT / "examples" / "general_spm_scenario.toml"), "--fk", "neural",
                 "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "needs a network" in err
    assert not (tmp_path / "o").exists()


def test_the_agile_eyes_singularity_distance_is_the_generic_one():
    ae, spm = AgileEye(), SphericalParallelManipulator.agile_eye()
    rng = np.random.default_rng(5)
    e = rng.uniform(-np.pi, np.pi, (500, 3))
    generic = SphericalManipulator.distance_to_singularity(ae, e)
    np.testing.assert_allclose(ae.distance_to_singularity(e), generic, rtol=0, atol=1e-12)
    # and the general model of the same geometry, in its own frames
    qb, qp = _agile_frames_of(spm)
    e_gen = Rotation.from_matrix(qb @ Rotation.from_euler("ZYX", e).as_matrix()
                                 @ qp.T).as_euler("ZYX")
    np.testing.assert_allclose(spm.distance_to_singularity(e_gen), generic, rtol=0,
                               atol=1e-12)


def _agile_frames_of(spm):
    return -spm.base_axes.T, spm.platform_axes[[2, 0, 1]].T


WIDE = SphericalParallelManipulator(120, 120, 54.7, 54.7, degrees=True)  # alpha1+alpha2 > pi


@pytest.mark.parametrize("robot", [GENERAL, COAXIAL, WIDE], ids=["general", "coaxial", "wide"])
def test_the_singularity_distance_is_the_distance_to_the_workspace_boundary(robot):
    # independent of the formula: the IK (every working mode) exists for every rotation
    # of the pose by less than the distance, and fails just past it along the best axis
    rng = np.random.default_rng(8)
    e = rng.normal(0, 0.4, (300, 3))
    d = robot.distance_to_singularity(e)
    inside = d > 1e-3
    e, d = e[inside], d[inside]
    assert len(e) > 100
    start = Rotation.from_euler("ZYX", e)
    for _ in range(4):  # random directions, 0.999 of the distance: still reachable
        turn = Rotation.from_rotvec(0.999 * d[:, None] * Rotation.random(
            len(e), random_state=rng).apply([1.0, 0.0, 0.0]))
        moved = (turn * start).as_euler("ZYX")
        for mode in (0, 5):
            assert np.isfinite(robot.ik(moved, mode, on_invalid="nan")).all()
    # along u_i x v_i of the nearest leg, one way, just past d: unreachable
    v = start.as_matrix() @ robot.platform_axes.T  # columns v_i
    u = robot.base_axes
    a1, a2 = robot.alpha1, robot.alpha2
    delta = np.arccos(np.clip(np.einsum("nji,ij->ni", v, u), -1, 1))
    stretched = min(a1 + a2, 2 * np.pi - a1 - a2)
    leg = np.argmin(np.minimum(delta - abs(a1 - a2), stretched - delta), axis=-1)
    vi = v[np.arange(len(e)), :, leg]
    axis = np.cross(u[leg], vi)
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    past = []
    for sign in (1.0, -1.0):
        turn = Rotation.from_rotvec(sign * (1 + 1e-6) * d[:, None] * axis)
        past.append(~np.isfinite(robot.ik((turn * start).as_euler("ZYX"), 0,
                                          on_invalid="nan")).all(-1))
        near = Rotation.from_rotvec(sign * (1 - 1e-6) * d[:, None] * axis)
        assert np.isfinite(robot.ik((near * start).as_euler("ZYX"), 0, on_invalid="nan")).all()
    # (with alpha1 = alpha2 the folded boundary is one pose, v_i = u_i: a singular point
    # the motion passes through, not a wall; the stretched one is a wall either way)
    folded = (delta[np.arange(len(e)), leg] - abs(a1 - a2)
              < stretched - delta[np.arange(len(e)), leg])
    wall = ~folded | (abs(a1 - a2) > 1e-9)
    assert wall.sum() > 50
    assert (past[0] | past[1])[wall].all()


@pytest.mark.parametrize("robot", [GENERAL, WIDE], ids=["general", "wide"])
def test_the_singularity_distance_is_negative_outside_the_workspace(robot):
    e = np.random.default_rng(9).normal(0, 1.5, (4000, 3))
    d = robot.distance_to_singularity(e)
    reachable = np.isfinite(robot.ik(e, 0, on_invalid="nan")).all(-1)
    assert reachable.any() and (~reachable).any()
    assert (d[reachable] >= -1e-12).all() and (d[~reachable] <= 1e-12).all()


def test_conditioning_of_an_unreachable_pose_is_a_typed_error_or_nan():
    from spmkit.errors import UnreachablePoseError

    e = np.random.default_rng(10).normal(0, 1.5, (500, 3))
    reachable = np.isfinite(GENERAL.ik(e, 0, on_invalid="nan")).all(-1)
    assert reachable.any() and (~reachable).any()
    for call in (GENERAL.kci, GENERAL.jacobians, GENERAL.determinants,
                 GENERAL.singularity_type, GENERAL.leg_vectors):
        with pytest.raises(UnreachablePoseError):
            call(e, 0)
    for method in ("svd", "closed-form"):
        k = GENERAL.kci(e, 0, on_invalid="nan", method=method)
        assert np.isnan(k[~reachable]).all()
        np.testing.assert_allclose(k[reachable], GENERAL.kci(e[reachable], 0, method=method),
                                   rtol=0, atol=0)


# ------------------------------------------------------------------- multi-turn poses
ORBITA_TEXT = ('units = "deg"\n[robot]\nmodel = "spm"\nalpha1 = 54\nalpha2 = 90\nbeta = 90\n'
               "gamma = 0\n[motion]\nstart_pose = [0, 10, 0]\ngoal_pose = GOAL\nduration = 6\n"
               '[planner]\nfk = "exact"\n')


@pytest.mark.parametrize(("goal", "turned"), [(400.0, 400.0), (-190.0, -190.0),
                                               (40.0, 40.0), (760.0, 760.0)])
def test_a_coaxial_head_turns_as_many_turns_as_its_yaw_says(goal, turned):
    # issue 33 section 5: a goal_pose with yaw 400 deg was silently taken as 40 deg; on a
    # coaxial robot a yaw beyond +-180 deg is that many turns, the joints following
    import tomllib

    s = Scenario.from_dict(tomllib.loads(ORBITA_TEXT.replace("GOAL", f"[{goal}, 10, 0]")))
    yaw_rates = s.robot.legs.yaw_turns
    np.testing.assert_allclose(s.goal - s.start, yaw_rates * np.radians(turned), atol=1e-9)
    r = plan(s)
    assert r.success, r.reason
    t = np.linspace(0, r.trajectory.duration, 6001)
    poses = s.robot.fk_path(r.trajectory.at(t), s.initial_pose)
    yaw = np.unwrap(poses[:, 0])  # independent: the yaw turned along the motion
    assert yaw[-1] - yaw[0] == pytest.approx(np.radians(turned), abs=1e-6)
    # the joints' derivative per yaw, independently by finite differences of the IK
    e0, h = np.radians([5.0, 10.0, 3.0]), 1e-6
    fd = (s.robot.ik(e0 + [h, 0, 0]) - s.robot.ik(e0)) / h
    np.testing.assert_allclose(fd, yaw_rates, atol=1e-5)


def test_a_pose_of_a_whole_turn_is_refused_where_the_robot_cannot_turn_one():
    import tomllib

    text = open(ROOT / "examples" / "general_spm_scenario.toml").read()
    for field in ("goal_pose", "start_pose"):
        data = tomllib.loads(text)
        data["motion"].pop("goal", None)
        data["motion"].pop("start", None)
        data["motion"]["start_pose"] = [0.0, 0.0, 0.0]
        data["motion"]["goal_pose"] = [10.0, 5.0, 0.0]
        data["motion"][field] = [400.0, 0.0, 0.0]  # deg: more than a whole turn
        with pytest.raises(ScenarioError, match=f"motion.{field}: yaw of a whole turn"):
            Scenario.from_dict(data)
    # a coaxial robot's pitch or roll of a whole turn is refused too
    with pytest.raises(ScenarioError, match="roll of a whole turn"):
        Scenario.from_dict(tomllib.loads(ORBITA_TEXT.replace("GOAL", "[10, 10, 370]")))


def test_the_tracker_turns_a_coaxial_head_through_whole_turns():
    pytest.importorskip("ruckig")
    from spmkit.online import Tracker
    from spmkit.planner.scenario import Limits

    robot = SphericalParallelManipulator(54, 90, 90, 0, degrees=True)
    tracker = Tracker(robot, Limits(max_velocity=4.0, max_acceleration=40.0, max_jerk=1000.0))
    e0 = np.radians([0.0, 10.0, 0.0])
    tracker.reset(robot.ik(e0), pose=e0)
    sps = [tracker.step(np.array([np.radians(min(400.0, 200.0 * k / 1000)), e0[1], 0.0]))
           for k in range(4000)]
    q = np.array([sp.position for sp in sps])
    np.testing.assert_allclose(q[-1] - q[0], robot.legs.yaw_turns * np.radians(400), atol=1e-6)
    assert np.abs(np.diff(q, axis=0)).max() <= 4.0 * 1e-3 + 1e-9  # continuous, in the limits
    assert sps[-1].status == "tracking"
    np.testing.assert_allclose(sps[-1].pose, np.radians([40.0, 10.0, 0.0]), atol=1e-9)
    # a robot that is not coaxial does not take a yaw beyond 180 deg as turns
    other = Tracker(AgileEye(), Limits(max_velocity=4.0, max_acceleration=40.0))
    other.reset(np.zeros(3), pose=np.zeros(3))
    sp = other.step(np.array([np.radians(400.0), 0.0, 0.0]))
    assert sp.status == "unreachable" and "whole turn" in sp.reason
