"""The time-optimal base motion (``[planner] profile = "time-optimal"``): ruckig's
jerk-limited motion kept exactly, detours on top, verified as every plan."""

from __future__ import annotations

import json

import numpy as np
import pytest

from spmkit import Scenario, plan
from spmkit.errors import ScenarioError, TrajectoryError
from spmkit.planner.limits import Limits
from spmkit.trajectory import JointTrajectory
from spmkit.trajectory.time_optimal import TimeOptimalProfile

ruckig = pytest.importorskip("ruckig")


def _ruckig(start, goal, v, a, j):
    otg, inp, out = ruckig.Ruckig(3), ruckig.InputParameter(3), ruckig.Trajectory(3)
    inp.current_position, inp.target_position = list(start), list(goal)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(v), list(a), list(j)
    assert otg.calculate(inp, out) in (ruckig.Result.Working, ruckig.Result.Finished)
    return out


def _draw(rng):
    return (rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3), rng.uniform(0.5, 3, 3),
            rng.uniform(2, 20, 3), rng.uniform(20, 300, 3))


@pytest.mark.parametrize("seed", range(6))
def test_the_profile_is_ruckigs_motion_at_every_time(seed):
    # an independent evaluation: ruckig's own at_time, on times inside every phase
    start, goal, v, a, j = _draw(np.random.default_rng(seed))
    traj = JointTrajectory.time_optimal(start, goal, v, a, j)
    ref = _ruckig(start, goal, v, a, j)
    assert abs(traj.duration - ref.duration) <= 1e-12
    for t in np.linspace(0.0, ref.duration, 101):
        p, vel, acc = ref.at_time(float(t))
        d = traj.derivatives(np.array(t), 2)
        assert np.abs(d[0] - p).max() <= 1e-12
        assert np.abs(d[1] - vel).max() <= 1e-11
        assert np.abs(d[2] - acc).max() <= 1e-10
    assert traj.profile == "time-optimal" and traj.continuity == 2


@pytest.mark.parametrize("seed", range(6))
def test_its_derivatives_are_those_of_its_position_and_its_peaks_exact(seed):
    rng = np.random.default_rng(100 + seed)
    start, goal, v, a, j = _draw(rng)
    via = rng.uniform(-1, 1, (int(rng.integers(0, 3)), 3))
    traj = JointTrajectory.time_optimal(start, goal, v, a, j, via=via if len(via) else None)
    t = np.linspace(-0.05, traj.duration + 0.05, 40_001)
    d = traj.derivatives(t, 3)
    h = t[1] - t[0]
    for k in (1, 2):  # finite differences of the order below (central, O(h^2))
        fd = (d[k - 1][2:] - d[k - 1][:-2]) / (2 * h)
        scale = np.abs(d[k]).max()
        assert np.abs(fd - d[k][1:-1]).max() <= 1e-4 * scale + 10 * h * np.abs(d[k + 1]).max()
    dense = np.abs(d[1:]).max(axis=1)  # (3 orders, 3 joints)
    peaks = traj.peaks()
    assert np.all(dense <= peaks * (1 + 1e-12) + 1e-15)  # exact: never below a sample
    assert np.all(peaks <= np.stack([v, a, j]) * (1 + 1e-9))  # within the limits
    assert np.allclose(peaks, dense, rtol=2e-3, atol=1e-9)  # and reached
    for q, tv in zip(traj.via, traj.via_times, strict=True):  # through every via point
        assert np.abs(traj.at(tv) - q).max() <= 1e-12
    assert np.abs(d[0][0] - start).max() == 0 and np.abs(d[0][-1] - goal).max() <= 1e-12


@pytest.mark.parametrize("seed", range(8))
def test_it_is_never_longer_than_the_4567_within_the_same_limits(seed):
    rng = np.random.default_rng(200 + seed)
    start, goal, v, a, j = _draw(rng)
    via = rng.uniform(-1, 1, (int(rng.integers(0, 4)), 3))
    via = via if len(via) else None
    fast = JointTrajectory.time_optimal(start, goal, v, a, j, via=via)
    slow = Limits(v, a, j).minimum_duration(JointTrajectory(start, goal, 1.0, via=via))
    assert fast.duration <= slow * (1 + 1e-12)
    if via is None:  # and it is ruckig's optimum, a lower bound of any motion
        assert fast.duration == pytest.approx(_ruckig(start, goal, v, a, j).duration,
                                              abs=1e-12)


def test_scaling_keeps_the_path_and_files_keep_the_motion(tmp_path):
    start, goal, v, a, j = _draw(np.random.default_rng(3))
    traj = JointTrajectory.time_optimal(start, goal, v, a, j, via=[[0.1, 0.2, 0.3]])
    t = np.linspace(0, traj.duration, 999)
    slow = traj.scaled(1.7)
    assert slow.profile == "time-optimal"
    assert np.abs(slow.at(1.7 * t) - traj.at(t)).max() <= 1e-13
    assert np.allclose(slow.at(1.7 * t, 1) * 1.7, traj.at(t, 1), atol=1e-12)
    assert np.allclose(slow.peaks(), traj.peaks() / 1.7 ** np.arange(1, 4)[:, None])
    back = JointTrajectory.from_dict(json.loads(json.dumps(traj.to_dict())))
    assert back.profile == "time-optimal"
    assert np.array_equal(back.derivatives(t, 3), traj.derivatives(t, 3))
    bad = traj.to_dict()
    bad["profile"]["joints"][1]["knots"][3] = "x"
    with pytest.raises(TrajectoryError, match="numbers"):
        JointTrajectory.from_dict(bad)
    bad = traj.to_dict()
    bad["goal"] = [9.0, 9.0, 9.0]
    with pytest.raises(TrajectoryError, match="differ"):
        JointTrajectory.from_dict(bad)
    with pytest.raises(TrajectoryError, match="kind"):
        TimeOptimalProfile.from_dict({"kind": "4-5-6-7"})


def _scenario(profile, **extra):
    d = {"units": "deg",
         "motion": {"start": [0, 0, 0], "goal_pose": [25, -20, 15]},
         "limits": {"max_velocity": 200, "max_acceleration": 1500, "max_jerk": 30000},
         "planner": {"fk": "exact", "profile": profile, "min_kci": 0.3}}
    for key, value in extra.items():
        d.setdefault(key, {}) if isinstance(value, dict) else None
        if isinstance(value, dict):
            d[key] |= value
        else:
            d[key] = value
    return Scenario.from_dict(d)


def test_an_unobstructed_time_optimal_plan_is_ruckigs_duration_and_verified():
    s = _scenario("time-optimal")
    r = plan(s)
    assert r.success and r.verification.passed and not r.detours
    ref = _ruckig(s.start, s.goal, s.limits.max_velocity, s.limits.max_acceleration,
                  s.limits.max_jerk)
    assert r.trajectory.duration <= 1.02 * ref.duration
    assert r.trajectory.profile == "time-optimal"
    slow = plan(_scenario("4-5-6-7"))
    assert slow.success and r.trajectory.duration < slow.trajectory.duration


def test_with_an_obstacle_the_time_optimal_plan_detours_and_stays_within_the_limits():
    ball = [{"name": "lamp", "center": [12, -10, 8], "radius": 4}]
    fast = plan(_scenario("time-optimal", obstacles=ball))
    slow = plan(_scenario("4-5-6-7", obstacles=ball))
    assert fast.success and fast.verification.passed and fast.detours
    assert slow.success and fast.trajectory.duration < slow.trajectory.duration
    # independent checks: dense samples within the limits, the ball kept clear by the FK
    tr = fast.trajectory
    t = np.linspace(tr.t0, tr.end_time, 20_001)
    d = tr.derivatives(t, 3)
    lim = np.array([200, 1500, 30000]) * np.pi / 180
    assert np.all(np.abs(d[1:]).max(axis=1) <= lim[:, None] * (1 + 1e-9))
    s = fast.scenario
    poses = s.robot.fk_path(d[0], s.initial_pose)  # the tracked assembly mode
    diff = np.angle(np.exp(1j * (poses - np.radians([12, -10, 8]))))  # wrapped Euler
    assert np.linalg.norm(diff, axis=1).min() >= np.radians(4) - 1e-9


def test_a_time_optimal_plan_through_via_poses_does_not_stop_at_them():
    s = _scenario("time-optimal", motion={"via_poses": [[10, 10, -5]]})
    r = plan(s)
    assert r.success and r.verification.passed
    tr = r.trajectory
    assert len(tr.via_times) == 1
    assert np.abs(tr.at(tr.via_times[0], 1)).max() > 0.1  # moving through it


def test_the_profile_needs_the_three_limits_and_no_via_times():
    with pytest.raises(ScenarioError, match=r"planner\.profile: 'time-optimal' needs"):
        Scenario.from_dict({"motion": {"start": [0, 0, 0], "goal": [0.2, 0.1, 0.0]},
                            "limits": {"max_velocity": 2.0, "max_acceleration": 20.0},
                            "planner": {"profile": "time-optimal"}})
    with pytest.raises(ScenarioError, match=r"planner\.profile: 'time-optimal' needs"):
        Scenario.from_dict({"motion": {"start": [0, 0, 0], "goal": [0.2, 0.1, 0.0],
                                       "duration": 2.0},
                            "planner": {"profile": "time-optimal"}})
    with pytest.raises(ScenarioError, match=r"motion\.via_times: the time-optimal"):
        _scenario("time-optimal", motion={"via_poses": [[10, 10, -5]], "duration": 3.0,
                                          "via_times": [1.0]})
    with pytest.raises(ScenarioError, match=r"planner\.profile"):
        _scenario("fastest")


def test_a_duration_shorter_than_the_time_optimal_one_is_refused_with_the_shortest():
    s = _scenario("time-optimal", motion={"duration": 0.05})
    r = plan(s)
    assert not r.success and "keeps the limits from" in r.reason
    shortest = float(r.reason.split("keeps the limits from ")[1].split(" s")[0])
    again = plan(_scenario("time-optimal", motion={"duration": shortest}))
    assert again.success, again.reason
