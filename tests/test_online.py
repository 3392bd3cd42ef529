"""The online tracker: its guarantees at every period, checked with independent kinematics.

The commanded pose of every set-point is recomputed here from its joint values by the
robot's own path continuation (``fk_path``: the Agile Eye's closed form, Newton with
its own branch test for other SPMs), and the balls, KCI and joint ranges are
measured with the planner's functions; the limits are checked on the set-points
themselves.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import spmkit
from spmkit._numba import HAVE_NUMBA
from spmkit.errors import InvalidInputError, ScenarioError, SpmkitError
from spmkit.metrics import center_distances, pose_distance
from spmkit.online import STATUSES, Tracker, TrackerError, track
from spmkit.online import _kernels as kern
from spmkit.online.tracker import GOAL_MARGIN
from spmkit.planner.scenario import Ball, Limits, Scenario
from spmkit.robots.joint_range import JointRange
from spmkit.rotations import euler_to_matrix, geodesic_distance, matrix_geodesic_distance
from spmkit.trajectory.target import Lissajous, TimedPoses

ruckig = pytest.importorskip("ruckig")

LIMITS = Limits(max_velocity=[4.0, 3.0, 5.0], max_acceleration=[40.0, 30.0, 50.0],
                max_jerk=[800.0, 600.0, 1000.0])
BALLS = (Ball((0.35, 0.15, 0.05), 0.08, "lamp"), Ball((-0.3, -0.2, 0.3), 0.06, "cable"),
         Ball((0.05, -0.35, -0.3), 0.05, "", "singular point"))
JOINTS = JointRange(-1.3, 1.3)
MIN_KCI = 0.35


def agile_tracker(**kw):
    opts = dict(balls=BALLS, min_kci=MIN_KCI, clearance=0.01, joint_range=JOINTS)
    opts |= kw
    t = Tracker(spmkit.AgileEye(), opts.pop("limits", LIMITS), **opts)
    t.reset(np.zeros(3), pose=np.zeros(3))
    return t


def independent_poses(robot, positions, start_joints, start_pose):
    """The FK of set-points (N, 3) by the robot's own path continuation
    (:meth:`~spmkit.robots.base.SphericalManipulator.fk_path`: its closed form for the
    Agile Eye, Newton with its own branch test otherwise), from the start's pose."""
    q = np.vstack([start_joints, np.asarray(positions).reshape(-1, 3)])
    step = float(np.abs(np.diff(q, axis=0)).max(initial=0.0))  # (a low rate: long steps)
    return robot.fk_path(q, start_pose, max_step=min(np.pi / 2, max(0.2, 4.0 * step)))[1:]


def check_run(tracker, setpoints, start, *, clearance=0.01, min_kci=MIN_KCI, joints=JOINTS,
              balls=BALLS, metric="euler"):
    """Every guarantee at every period (independent computations)."""
    lim = tracker.limits
    vmax, amax = np.asarray(lim.max_velocity), np.asarray(lim.max_acceleration)
    jmax = np.asarray(lim.max_jerk) if lim.max_jerk is not None else np.full(3, np.inf)
    dt = tracker.dt
    poses = independent_poses(tracker.robot, [sp.position for sp in setpoints], start[0],
                              start[3])
    q0, v0, a0 = start[:3]
    centers = np.array([b.center for b in balls]).reshape(-1, 3)
    radii = np.array([b.radius for b in balls])
    for sp, pose in zip(setpoints, poses, strict=True):
        assert sp.status in STATUSES
        assert (np.abs(sp.velocity) <= vmax * (1 + 1e-9)).all()
        assert (np.abs(sp.acceleration) <= amax * (1 + 1e-9)).all()
        assert (np.abs(sp.acceleration - a0) <= jmax * dt * (1 + 1e-9) + 1e-12).all()
        # continuity: the position and velocity change as integrals of bounded rates
        assert (np.abs(sp.position - q0) <= np.maximum(np.abs(v0), np.abs(sp.velocity)) * dt
                + 0.5 * amax * dt**2 + 1e-12).all()
        assert (np.abs(sp.velocity - v0) <= amax * dt * (1 + 1e-9)).all()
        assert geodesic_distance(pose, sp.pose) < 1e-9
        if len(radii):
            d = center_distances(pose, centers, metric) - radii
            assert d.min() >= clearance - 1e-9, (sp, d)
        if min_kci is not None:
            assert tracker.robot.kci(pose, tracker.working_mode) >= min_kci - 1e-9
        if joints is not None:
            assert joints.margins(sp.position[None]).min() >= -1e-12
        q0, v0, a0 = sp.position, sp.velocity, sp.acceleration


def start_of(tracker):
    q, v, a = tracker.state
    return (q, v, a, tracker._pose.copy())


# ------------------------------------------------------------------- kernels
@pytest.mark.parametrize("robot", [spmkit.AgileEye(),
                                   spmkit.SphericalParallelManipulator(60, 80, 40, 50,
                                                                       degrees=True)],
                         ids=["agile-eye", "general"])
def test_kernels_match_the_robots_kinematics(robot):
    rng = np.random.default_rng(3)
    p0 = np.array([0.1, -0.2, 0.15])
    q0 = robot.ik(p0, 0)
    theta = q0 + np.cumsum(rng.uniform(-0.01, 0.01, (40, 3)), axis=0)
    a, b, c = (np.array(x, order="C") for x in robot.legs.joint_terms)
    # (writable copies, as the tracker passes: numba compiles read-only arrays anew)
    p = np.array(robot.legs.platform_axes, order="C")
    closure = np.array(robot.legs.closure, dtype=float)
    u = np.array(robot.legs.base_axes, dtype=float, order="C")
    # the leg contract against the robot's public leg vectors (IK of poses)
    poses = rng.uniform(-0.4, 0.4, (20, 3)) + p0
    _, v_ref, w_ref = robot.leg_vectors(poses, 0)
    q = robot.ik(poses, 0)
    np.testing.assert_allclose(robot.legs.intermediate_axes(q), w_ref, atol=1e-12)
    np.testing.assert_allclose(robot.legs.platform_axes_of(euler_to_matrix(poses)), v_ref,
                               atol=1e-12)
    np.testing.assert_allclose(np.einsum("nij,nij->ni", w_ref, v_ref),
                               np.broadcast_to(robot.legs.closure, (20, 3)), atol=1e-12)
    det0 = kern.fk_samples(q0[None], euler_to_matrix(p0)[None], False, 0.0, a, b, c, p,
                           closure, u)[3][0]
    args = (theta, euler_to_matrix(p0)[None], True, np.sign(det0), a, b, c, p, closure, u)
    rots, euler, kci, _, ok = kern.fk_samples(*args)
    ref = robot.fk_path(theta, p0)
    assert ok.all()
    assert np.abs(euler - ref).max() < 1e-11
    assert matrix_geodesic_distance(rots, euler_to_matrix(ref)).max() < 1e-11
    assert np.abs(kci - robot.kci(ref, 0)).max() < 1e-11
    # the interpreted path computes the same
    py = kern.fk_samples.py_func(*args) if hasattr(kern.fk_samples, "py_func") else None
    if py is not None:
        assert np.abs(py[1] - euler).max() < 1e-14 and np.abs(py[2] - kci).max() < 1e-14
    # IK with the matched branch
    tracker = Tracker(robot, LIMITS)
    assert tracker._ik_signs is not None
    poses = ref[::5]
    j = kern.ik_samples(poses, a, b, c, p, closure, tracker._ik_signs, np.zeros(3),
                        np.full(3, -np.inf), np.full(3, np.inf))
    want = robot.ik(poses, 0)
    assert np.abs(np.angle(np.exp(1j * (j - want)))).max() < 1e-11


@pytest.mark.parametrize("metric", ["euler", "geodesic"])
def test_ball_margins_and_chords_match_the_planners_metric(metric):
    rng = np.random.default_rng(4)
    poses = rng.uniform(-3, 3, (30, 3))
    poses[:, 1] = rng.uniform(-1.5, 1.5, 30)
    centers = rng.uniform(-1, 1, (7, 3))
    radii = rng.uniform(0, 0.2, 7)
    rots = kern.euler_matrices(poses)
    m = kern.ball_margins(poses, rots, centers, kern.euler_matrices(centers), radii,
                          metric == "geodesic")
    assert np.abs(m - (center_distances(poses, centers, metric) - radii)).max() < 1e-12
    ch = kern.chords(poses, rots, metric == "geodesic")
    assert np.abs(ch - pose_distance(poses[:-1], poses[1:], metric)).max() < 1e-12
    assert np.abs(rots - euler_to_matrix(poses)).max() < 1e-15


# ------------------------------------------------------------------- guarantees
def target_sequences():
    """Random target sequences: poses held for random numbers of periods, jumps into the
    balls, out of the workspace, NaN."""
    pose = st.tuples(*[st.floats(-0.7, 0.7)] * 3)
    special = st.sampled_from(["ball", "nan", "far"])
    item = st.tuples(st.one_of(pose, special), st.integers(1, 120))
    return st.lists(item, min_size=1, max_size=6)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seq=target_sequences(), seed=st.integers(0, 2**16))
def test_every_period_keeps_every_guarantee(seq, seed):
    tracker = agile_tracker()
    start = start_of(tracker)
    rng = np.random.default_rng(seed)
    out = []
    for what, ticks in seq:
        if what == "ball":
            b = BALLS[rng.integers(len(BALLS))]
            target = np.array(b.center) + rng.uniform(-0.5, 0.5, 3) * b.radius
        elif what == "nan":
            target = np.array([np.nan, 0.0, 0.0])
        elif what == "far":
            target = np.array([2.5, 1.4, -2.0])
        else:
            target = np.array(what)
        rate = rng.uniform(-1, 1, 3) if rng.random() < 0.3 else None
        out += [tracker.step(target, rate) for _ in range(ticks)]
    check_run(tracker, out, start)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16))
def test_a_fast_moving_target_through_the_balls_is_never_followed_in(seed):
    rng = np.random.default_rng(seed)
    tracker = agile_tracker()
    start = start_of(tracker)
    # a scan about the lamp's centre (inside it at t = 0 and at every half period)
    f = rng.uniform(0.5, 2.0, 3)
    target = Lissajous(np.array(BALLS[0].center), np.array([0.45, 0.35, 0.4]), f,
                       np.zeros(3), 0.8)
    res = track(tracker, target)
    sp = [dataclasses.replace(_sp(res, k)) for k in range(len(res.time))]
    check_run(tracker, sp, start)
    assert res.limit_ratios()["jerk"] <= 1 + 1e-9
    assert {"holding", "braking"} & set(res.status.tolist())


def _sp(res, k):
    from spmkit.online.tracker import SetPoint

    return SetPoint(res.position[k], res.velocity[k], res.acceleration[k], res.pose[k],
                    str(res.status[k]), str(res.reason[k]), np.zeros(3), res.kci[k],
                    res.clearance[k], res.time[k])


def test_the_guarantees_hold_for_the_general_spm_with_the_geodesic_metric():
    robot = spmkit.SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    home = robot.fk(robot.ik(np.zeros(3)))[0]
    balls = (Ball(tuple(home + [0.25, 0.1, 0.0]), 0.08, "b"),)
    tracker = Tracker(robot, LIMITS, balls=balls, distance="geodesic", clearance=0.0,
                      min_kci=0.05)
    tracker.reset(robot.ik(home), pose=home)
    start = start_of(tracker)
    rng = np.random.default_rng(5)
    out = []
    for _ in range(6):
        target = home + rng.uniform(-0.4, 0.4, 3)
        out += [tracker.step(target) for _ in range(80)]
    check_run(tracker, out, start, clearance=0.0, min_kci=0.05, joints=None, balls=balls,
              metric="geodesic")


# ------------------------------------------------------------------- convergence
@pytest.mark.parametrize("seed", range(6))
def test_an_unobstructed_target_is_reached_within_1_5_ruckig_times(seed):
    rng = np.random.default_rng(seed)
    tracker = Tracker(spmkit.AgileEye(), LIMITS, min_kci=0.2)
    q0 = rng.uniform(-0.2, 0.2, 3)
    v0 = rng.uniform(-1, 1, 3)
    tracker.reset(q0, v0, pose=np.zeros(3))
    target = rng.uniform(-0.5, 0.5, 3)
    goal = spmkit.AgileEye().ik(target, 0)
    goal = q0 + np.angle(np.exp(1j * (goal - q0)))
    inp = ruckig.InputParameter(3)
    inp.current_position, inp.current_velocity = q0.tolist(), v0.tolist()
    inp.current_acceleration = [0.0] * 3
    inp.target_position = goal.tolist()
    inp.max_velocity = list(LIMITS.max_velocity)
    inp.max_acceleration = list(LIMITS.max_acceleration)
    inp.max_jerk = list(LIMITS.max_jerk)
    traj = ruckig.Trajectory(3)
    ruckig.Ruckig(3).calculate(inp, traj)
    budget = int(np.ceil(1.5 * traj.duration / tracker.dt)) + 1
    for _ in range(budget):
        sp = tracker.step(target)
        if np.abs(sp.position - goal).max() <= 1e-6 and np.abs(sp.velocity).max() <= 1e-9:
            break
    else:
        pytest.fail(f"not reached in {budget} periods: {sp}")
    assert sp.status == "tracking"
    assert geodesic_distance(sp.pose, target) < 1e-6
    assert sp.time <= 1.5 * traj.duration + tracker.dt


# ------------------------------------------------------------------- unsafe targets
def test_a_target_inside_a_ball_is_approached_to_its_boundary_and_held():
    tracker = agile_tracker(min_kci=None, joint_range=None)
    ball = BALLS[0]
    target = np.array(ball.center) + [0.01, 0.0, 0.0]
    for _ in range(1500):
        sp = tracker.step(target)
    assert sp.status == "holding" and "lamp" in sp.reason
    assert np.abs(sp.velocity).max() <= 1e-12
    # held near the boundary, on the side of the target
    d = center_distances(sp.pose, np.array([ball.center]), "euler")[0] - ball.radius
    assert 0.01 <= d <= 0.01 + 2 * GOAL_MARGIN
    again = tracker.step(target)
    assert np.array_equal(again.position, sp.position)


def test_a_target_below_the_kci_bound_or_unreachable_is_not_entered():
    tracker = agile_tracker(balls=())
    start = start_of(tracker)
    sing = np.array([0.3, np.pi / 2 - 0.05, 0.0])  # near cos(theta) = 0, KCI ~ 0
    out = [tracker.step(sing) for _ in range(800)]
    assert out[-1].status == "holding" and "KCI" in out[-1].reason
    check_run(tracker, out, start, balls=())
    assert out[-1].kci >= MIN_KCI
    # an unreachable target: no IK for this general SPM
    robot = spmkit.SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    home = robot.fk(robot.ik(np.zeros(3)))[0]
    t2 = Tracker(robot, LIMITS)
    t2.reset(robot.ik(home), pose=home)
    far = np.array([0.0, 0.0, 3.0])
    assert not np.isfinite(robot.ik(far, 0, on_invalid="nan")).all()
    out = [t2.step(far) for _ in range(400)]
    assert out[-1].status == "unreachable"
    assert np.isfinite(robot.ik(out[-1].pose, 0, on_invalid="nan")).all()


def test_a_target_of_another_assembly_mode_is_unreachable():
    robot = spmkit.SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    home = robot.fk(robot.ik(np.zeros(3)))[0]
    q = robot.ik(home)
    other = robot.fk(q)[1]  # the same joints, another assembly mode
    tracker = Tracker(robot, LIMITS)
    tracker.reset(q, pose=home)
    sp = tracker.step(other)
    assert sp.status == "unreachable" and "assembly mode" in sp.reason


def test_braking_keeps_the_stop_certified_before():
    # full speed toward a ball: the step into it is refused, the certified stop followed
    tracker = agile_tracker(min_kci=None, joint_range=None, balls=(BALLS[0],),
                            clearance=0.0)
    start = start_of(tracker)
    target = np.array(BALLS[0].center) + [0.4, 0.15, 0.05]  # beyond the ball
    out = [tracker.step(target) for _ in range(1200)]
    statuses = {s.status for s in out}
    assert "braking" in statuses or "holding" in statuses
    check_run(tracker, out, start, clearance=0.0, min_kci=None, joints=None,
              balls=(BALLS[0],))


def test_compiled_and_interpreted_kernels_give_the_same_setpoints():
    if not HAVE_NUMBA:
        pytest.skip("numba is not installed")
    a, b = agile_tracker(compiled=True), agile_tracker(compiled=False)
    for k in range(40):
        target = np.array([0.3 * np.sin(k / 10), 0.2, -0.1])
        sa, sb = a.step(target), b.step(target)
        assert np.abs(sa.position - sb.position).max() < 1e-12
        assert sa.status == sb.status


# ------------------------------------------------------------------- input
def test_bad_input_gets_typed_errors():
    robot = spmkit.AgileEye()
    with pytest.raises(InvalidInputError, match="max_velocity"):
        Tracker(robot, Limits(max_jerk=10.0))
    with pytest.raises(InvalidInputError, match="max_torque"):
        Tracker(robot, Limits(max_velocity=1.0, max_acceleration=1.0, max_torque=1.0))
    for bad in (dict(working_mode=8), dict(working_mode=True), dict(balls=[1]),
                dict(distance="x"), dict(rate_hz=0.0), dict(rate_hz=np.nan),
                dict(min_kci=2.0), dict(clearance=-1.0), dict(compiled="yes")):
        with pytest.raises(InvalidInputError):
            Tracker(robot, LIMITS, **bad)
    with pytest.raises(InvalidInputError):
        Tracker("robot", LIMITS)
    t = Tracker(robot, LIMITS, balls=BALLS)
    with pytest.raises(SpmkitError, match="reset"):
        t.step(np.zeros(3))
    with pytest.raises(TrackerError, match="limits"):
        t.reset(np.zeros(3), [10.0, 0.0, 0.0])
    inside = robot.ik(np.array(BALLS[0].center), 0)
    with pytest.raises(TrackerError, match="lamp"):
        t.reset(inside, pose=np.array(BALLS[0].center))
    with pytest.raises(TrackerError, match="stop"):  # 4 rad/s toward the ball, 0.1 rad off
        near = np.array(BALLS[0].center) - [0.1 + BALLS[0].radius, 0.0, 0.0]
        t.reset(robot.ik(near, 0), [0.0, 0.0, 0.0], pose=near)
        q = robot.ik(near, 0)
        qd = (robot.ik(near + [1e-6, 0, 0], 0) - q) / 1e-6
        t.reset(q, 3.9 * qd / np.abs(qd).max() * 0.7, pose=near)
    t.reset(np.zeros(3), pose=np.zeros(3))
    for bad in (np.zeros(2), np.zeros((1, 3)), "x"):
        with pytest.raises((InvalidInputError, ValueError)):
            t.step(bad)
    with pytest.raises(InvalidInputError):
        t.step(np.zeros(3), np.zeros(4))
    sp = t.step(np.array([np.inf, 0.0, 0.0]))
    assert sp.status == "unreachable" and "finite" in sp.reason


def test_from_scenario_needs_velocity_and_acceleration_limits():
    s = Scenario.from_file("examples/tracking_scenario.toml")
    t = Tracker.from_scenario(s, rate_hz=500.0)
    assert t.dt == 1 / 500 and len(t.balls) == 2 and t.min_kci == s.options.min_kci
    assert np.array_equal(t.state[0], s.start)
    for lim in (None, Limits(max_velocity=1.0)):
        with pytest.raises(ScenarioError, match="max_velocity and max_acceleration"):
            Tracker.from_scenario(dataclasses.replace(s, limits=lim))
    with pytest.raises(InvalidInputError):
        Tracker.from_scenario("examples/tracking_scenario.toml")


# ------------------------------------------------------------------- targets
def test_timed_pose_targets_interpolate_the_short_way():
    t = TimedPoses(np.array([0.0, 1.0]), np.array([[3.0, 0, 0], [-3.0, 0, 0]]))
    pose, rate = t.at(np.array([0.5, 2.0, -1.0]))
    # 3 -> -3 rad the short way passes pi, not 0
    assert abs(abs(pose[0, 0]) - np.pi) < 1e-12
    assert rate[0, 0] == pytest.approx(2 * np.pi - 6.0) and not rate[1:].any()
    assert pose[1, 0] == pytest.approx(-3.0) and pose[2, 0] == pytest.approx(3.0)
    c = TimedPoses(np.array([0.0, 1.0, 2.0]), np.zeros((3, 3)) + [[0], [0.5], [0.2]],
                   "cubic")
    p, r = c.at(np.linspace(0, 2, 201))
    fd = np.gradient(p[:, 0], 0.01)
    assert np.abs(fd[2:-2] - r[2:-2, 0]).max() < 1e-3  # the rate is the derivative
    assert r[0, 0] == 0.0 and r[-1, 0] == 0.0


def test_lissajous_rate_is_the_derivative():
    t = Lissajous(np.array([0.1, 0, 0]), np.array([0.3, 0.2, 0.1]), np.array([0.5, 1, 2]),
                  np.array([0, 1, 2.0]), 3.0)
    h = 1e-6
    p0, r = t.at(np.array(0.7))
    p1, _ = t.at(np.array(0.7 + h))
    assert np.abs((p1 - p0) / h - r).max() < 1e-5


def test_target_tables_are_validated():
    import tomllib

    with open("examples/tracking_scenario.toml", "rb") as f:
        base = tomllib.load(f)
    for bad, msg in (({"kind": "spiral"}, "kind"),
                     ({"kind": "poses", "times": [0, 0], "poses": [[0, 0, 0]] * 2}, "increase"),
                     ({"kind": "poses", "times": [0], "poses": [[0, 0]]}, "3 numbers"),
                     ({"kind": "lissajous", "center": [0, 0, 0]}, "missing"),
                     ({"kind": "lissajous", "center": [0] * 3, "amplitudes": [1] * 3,
                       "frequencies": [-1, 0, 0], "duration": 1}, ">= 0"),
                     ({"kind": "poses", "times": [0], "poses": [[0, 0, 0]], "extra": 1},
                      "extra")):
        data = dict(base, target=bad)
        with pytest.raises(ScenarioError, match=msg):
            Scenario.from_dict(data)


def test_the_legs_never_interfere_on_a_target_across_an_interference():
    from test_machine import interference_scenario

    s = dataclasses.replace(interference_scenario(), limits=LIMITS)
    tracker = Tracker.from_scenario(s)
    start = start_of(tracker)
    out = [tracker.step(np.asarray(s.goal_pose)) for _ in range(700)]
    check_run(tracker, out[::1], start, clearance=0.0, min_kci=None, joints=None, balls=())
    poses = np.array([sp.pose for sp in out])
    d = s.body.interference_distance(s.robot, poses, s.working_mode)
    assert d.min() >= s.options.interference_clearance - 1e-9
    # the straight joint motion to the goal would interfere: the tracker did not take it
    straight = np.linspace(s.start, s.goal, 400)
    every = s.robot.fk_path(straight, s.initial_pose)
    assert s.body.interference_distance(s.robot, every, s.working_mode).min() < 0
    assert {"braking", "holding"} & {sp.status for sp in out}


def test_when_ruckigs_phase_synchronised_stop_raises_a_time_synchronised_one_is_used():
    # ruckig raised "error in step 2" for the phase-synchronised stop of a state in the ROS
    # test (q = [0.0497, -0.0992, 0.208], v = [0.0997, -0.0997, 0.0997], a = [-14.09, 14.09,
    # -14.09] rad/s^2); its printed input does not reproduce it bit for bit, so the
    # failure is forced here: every phase-synchronised call raises
    tracker = agile_tracker()
    start = start_of(tracker)

    class Failing:
        def __init__(self, inner):
            self.inner, self.calls = inner, {"phase": 0, "time": 0}

        def calculate(self, inp, traj):
            if inp.synchronization == ruckig.Synchronization.Phase:
                self.calls["phase"] += 1
                raise ruckig.RuckigError("[ruckig] error in step 2 (forced)")
            self.calls["time"] += 1
            return self.inner.calculate(inp, traj)

    failing = Failing(tracker._stop_otg)
    tracker._stop_otg = failing
    out = [tracker.step(np.array([0.3, -0.2, 0.25])) for _ in range(400)]
    assert failing.calls["phase"] > 0 and failing.calls["time"] == failing.calls["phase"]
    assert out[-1].status == "tracking"
    check_run(tracker, out, start)
    # and a step whose ruckig update raises is refused: the certified stop is followed
    tracker._otg = type("Raising", (), {"update": lambda self, i, o: (_ for _ in ()).throw(
        ruckig.RuckigError("forced"))})()
    sp = tracker.step(np.array([0.0, 0.0, 0.0]))
    assert sp.status in ("braking", "holding") and "jerk-limited" in sp.reason


# ------------------------------------------------------------ careless and hostile input
def test_reset_refuses_a_state_whose_acceleration_overshoots_the_velocity_limit():
    t = Tracker(spmkit.AgileEye(), LIMITS)
    t.reset(np.zeros(3), pose=np.zeros(3))
    before = t.state
    # v + a|a| / (2 jerk) = 3.9 + 1600 / 1600 = 4.9 > 4 rad/s: no jerk-limited stop keeps it
    with pytest.raises(TrackerError, match="max_velocity"):
        t.reset(np.zeros(3), velocity=[3.9, 0, 0], acceleration=[40.0, 0, 0])
    assert all(np.array_equal(x, y) for x, y in zip(t.state, before, strict=True))
    sp = t.reset(np.zeros(3), velocity=[2.9, 0, 0], acceleration=[40.0, 0, 0], pose=np.zeros(3))
    start = start_of(t)
    out = [t.step(np.zeros(3)) for _ in range(200)]
    check_run(t, out, start, balls=(), min_kci=None, joints=None)
    assert sp.velocity[0] == 2.9


def test_track_refuses_a_duration_shorter_than_one_period():
    with pytest.raises(InvalidInputError, match="one period"):
        track(agile_tracker(), Lissajous(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3),
                                         1.0), duration=1e-13)


def test_twin_euler_forms_of_a_moving_target_give_the_same_joint_velocity():
    t = agile_tracker(balls=(), min_kci=None, joint_range=None)
    e, rate = np.array([0.2, 0.3, -0.1]), np.array([0.5, 0.4, 0.3])
    twin = np.array([e[0] + np.pi, np.pi - e[1], e[2] + np.pi])
    twin_rate = np.array([rate[0], -rate[1], rate[2]])
    t._choose_goal(e, rate)
    a = t._goal_velocity.copy()
    t._cache = None
    t._choose_goal(twin, twin_rate)
    assert np.abs(t._goal_velocity - a).max() < 1e-5 and np.abs(a).max() > 0.1
    p = TimedPoses(np.array([0.0, 1.0]), np.array([e, twin + [0.1, -0.1, 0.0]]))
    q = TimedPoses(np.array([0.0, 1.0]), np.array([e, e + [0.1, 0.1, 0.0]]))
    s = np.linspace(0, 1, 11)
    assert geodesic_distance(p.at(s)[0], q.at(s)[0]).max() < 1e-12


def test_a_ball_right_on_the_line_to_the_target_is_gone_round():
    ball = Ball((0.3, 0.0, 0.0), 0.1, "dead ahead")
    t = Tracker(spmkit.AgileEye(), LIMITS, balls=(ball,))
    t.reset(np.zeros(3), pose=np.zeros(3))
    start = start_of(t)
    target = np.array([0.6, 0.0, 0.0])
    out = [t.step(target) for _ in range(3000)]
    check_run(t, out, start, clearance=0.0, min_kci=None, joints=None, balls=(ball,))
    assert geodesic_distance(out[-1].pose, target) < 1e-6


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_ball_dead_ahead_on_any_axis_is_gone_round(axis, sign):
    # a ball straight between the pose and the target along phi, theta or psi: the slide
    # along its boundary reaches the target (along psi it held 0.39 rad short for ever:
    # the long slide's stop cut into the keep-out at every period; shorter ones do not)
    centre = np.zeros(3)
    centre[axis] = 0.3 * sign
    ball = Ball(tuple(centre), 0.1, "dead ahead")
    t = Tracker(spmkit.AgileEye(), LIMITS, balls=(ball,))
    t.reset(np.zeros(3), pose=np.zeros(3))
    start = start_of(t)
    out = [t.step(2 * centre) for _ in range(2000)]
    check_run(t, out, start, clearance=0.0, min_kci=None, joints=None, balls=(ball,))
    assert geodesic_distance(out[-1].pose, 2 * centre) < 1e-6


def test_a_low_rate_tracker_moves_and_keeps_its_limits():
    t = Tracker(spmkit.AgileEye(), LIMITS, balls=BALLS, rate_hz=2.0)
    t.reset(np.zeros(3), pose=np.zeros(3))
    start = start_of(t)
    target = np.array([-0.2, 0.25, -0.15])
    out = [t.step(target) for _ in range(20)]
    check_run(t, out, start, clearance=0.0, min_kci=None, joints=None)
    assert geodesic_distance(out[-1].pose, target) < 1e-6


# ------------------------------------------------------------------- issue 32 item 1
def _pitch_sweep(tracker, ticks=3001, target=lambda t: [0.3, 1.75 * np.sin(2 * t), 0.2]):
    return [tracker.step(np.array(target(k * tracker.dt))) for k in range(ticks)]


def _every_mode_gap(robot, setpoints):
    """Per set-point, the geodesic distance (rad) of its pose to the nearest of every FK
    solution of its position (the robot's own all-solution FK: the Agile Eye's closed
    form), and the distance between consecutive poses."""
    q = np.array([sp.position for sp in setpoints])
    pose = np.array([sp.pose for sp in setpoints])
    every = robot.fk(q, on_invalid="nan")  # (N, M, 3)
    d = matrix_geodesic_distance(euler_to_matrix(np.nan_to_num(every)),
                                 euler_to_matrix(pose)[:, None])
    d = np.where(np.isfinite(every).all(-1), d, np.inf)
    return d.min(axis=1), geodesic_distance(pose[1:], pose[:-1])


@pytest.mark.parametrize("target", [lambda t: [0.3, 1.75 * np.sin(2 * t), 0.2],
                                    lambda t: [1.75 * np.sin(2 * t), 0.3, 0.05],
                                    lambda t: [0.01, -0.3, 1.8 * np.sin(1.5 * t)]],
                         ids=["pitch", "yaw", "roll"])
def test_without_min_kci_the_pose_is_always_the_fk_of_the_position(target):
    # issue 32 item 1: sweeping through the Agile Eye's singular curves (pitch 90 deg,
    # {cos phi = 0, sin psi = 0}, {sin phi = 0, cos psi = 0}) without min_kci, the FK
    # latched onto a folded lock-up (v_i = u_i, closing for any joints) and reported it
    # for 2297 of 3001 ticks; now every reported pose is an FK solution of the commanded
    # joints, the poses move continuously, and the KCI floor is kept
    from spmkit.online.tracker import KCI_FLOOR

    robot = spmkit.AgileEye()
    lim = Limits(max_velocity=4.0, max_acceleration=40.0, max_jerk=1000.0)
    tracker = Tracker(robot, lim)
    tracker.reset(np.zeros(3), pose=np.zeros(3))
    sps = _pitch_sweep(tracker, target=target)
    gap, step = _every_mode_gap(robot, sps)
    assert gap.max() < 1e-8
    assert step.max() < 0.02  # 4 rad/s x 1 ms per joint: never a jump to another mode
    kci = robot.kci(np.array([sp.pose for sp in sps]))
    assert kci.min() >= KCI_FLOOR - 1e-9
    assert {"holding", "braking"} & {sp.status for sp in sps}  # it stopped short


def test_a_ball_on_the_real_path_is_seen_and_kept():
    # issue 32 item 1: a keep-out placed on the path the platform really takes (after the
    # tick where the FK used to latch) is kept, and the reported clearance is the true one
    robot = spmkit.AgileEye()
    lim = Limits(max_velocity=4.0, max_acceleration=40.0, max_jerk=1000.0)
    free = Tracker(robot, lim)
    free.reset(np.zeros(3), pose=np.zeros(3))
    path = np.array([sp.pose for sp in _pitch_sweep(free)])
    for tick in (900, 1500, 2400):
        ball = Ball(tuple(path[tick]), 0.08, "on the path")
        tracker = Tracker(robot, lim, balls=(ball,))
        tracker.reset(np.zeros(3), pose=np.zeros(3))
        sps = _pitch_sweep(tracker)
        gap, _ = _every_mode_gap(robot, sps)
        assert gap.max() < 1e-8
        true = center_distances(np.array([sp.pose for sp in sps]),
                                np.array([ball.center]), "euler")[:, 0] - ball.radius
        assert true.min() >= -1e-9
        np.testing.assert_allclose([sp.clearance for sp in sps], true, atol=1e-9)


# ------------------------------------------------------------------- timing
def test_every_step_is_timed_and_an_overrun_is_counted(monkeypatch):
    import gc

    import spmkit.online.tracker as tracker_module

    t = agile_tracker()
    assert gc.get_freeze_count() > 0  # reset froze the collector's view of the set-up
    assert (t.timing.calls, t.timing.overruns, t.timing.deadline) == (0, 0, t.dt)
    for k in range(20):
        t.step(np.array([0.01 * k, 0.0, 0.0]))
    assert t.timing.calls == 20 and 0 < t.timing.last <= t.timing.worst
    t.preview(np.zeros(3), 5)  # a preview is not a control period
    assert t.timing.calls == 20
    # a clock that says each call took 2 periods: every call an overrun
    clock = iter(np.arange(0.0, 1000.0, t.dt))
    monkeypatch.setattr(tracker_module.time, "perf_counter",
                        lambda: float(next(clock)) * 2.0)
    before = t.timing.overruns
    for _ in range(3):
        t.step(np.zeros(3))
    assert t.timing.overruns == before + 3
    assert t.timing.last == pytest.approx(2 * t.dt)
    d = t.timing.to_dict()
    assert d["calls"] == 23 and d["deadline_ms"] == pytest.approx(1e3 * t.dt)
    monkeypatch.undo()
    t.reset(np.zeros(3), pose=np.zeros(3))  # a reset starts the count anew
    assert t.timing.calls == 0 and t.timing.overruns == 0
    gc.unfreeze()


def test_a_stop_sampled_from_ruckigs_phases_is_ruckigs_own():
    # many stop samples are evaluated from ruckig's phases at once: against at_time
    import spmkit.online.tracker as tracker_module

    t = agile_tracker()
    for _ in range(30):
        t.step(np.array([0.25, -0.1, 0.2]))
    q, v, a = t.state
    assert np.abs(v).max() > 0.1  # moving: a stop of several phases
    si = t._stop_inp
    si.current_position, si.current_velocity, si.current_acceleration = (
        q.tolist(), v.tolist(), a.tolist())
    traj = ruckig.Trajectory(3)
    assert t._calculate_stop(si, traj) is not None
    n = 4 * tracker_module.PHASE_SAMPLES
    pos, speed, dt = t._sample_stop(traj, n, include_current=False)
    ref = np.array([traj.at_time(traj.duration * i / n)[:2] for i in range(n + 1)])
    assert np.abs(pos - ref[:, 0]).max() <= 1e-12
    assert np.abs(speed - np.abs(ref[:, 1])).max() <= 1e-11
    assert np.allclose(dt, traj.duration / n, rtol=0, atol=1e-15)
