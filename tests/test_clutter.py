"""Clutter and long motions: the ball index, far balls that change nothing, long conflicts."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spmkit import AgileEye, Scenario, plan
from spmkit.metrics import center_distances
from spmkit.planner import sqp
from spmkit.planner.balls import DENSE_BALLS, BallIndex
from spmkit.planner.conflicts import Conflict
from spmkit.planner.scenario import Ball, PlannerOptions
from spmkit.planner.verification import verify
from spmkit.trajectory import Detour, JointTrajectory

robot = AgileEye()
START = np.array([1.3206, -0.0337, -1.1890])
GOAL = np.array([1.3461, -0.1918, -0.3439])


def straight(duration, n=2001):
    tr = JointTrajectory(START, GOAL, duration)
    return robot.fk_path(tr.at(np.linspace(0, duration, n)), robot.fk(START)[0])


def two_obstacles(duration, **options):
    p = straight(duration)
    balls = tuple(Ball(tuple(p[int(f * (len(p) - 1))]), 0.05, f"obstacle {k + 1}")
                  for k, f in enumerate((0.35, 0.65)))
    return Scenario(START, GOAL, duration, 1.2, obstacles=balls,
                    options=PlannerOptions(fk="exact", **options)).validate()


def far_balls(n, seed=0, gap=0.6):
    rng = np.random.default_rng(seed)
    path = straight(5.0)
    out = []
    while len(out) < n:
        c = rng.uniform(-np.pi / 2, np.pi / 2, (2 * n, 3))
        out.extend(c[center_distances(c, path, "euler").min(axis=1) >= gap])
    return tuple(Ball(tuple(c), 0.01, f"far {k}") for k, c in enumerate(out[:n]))


# ------------------------------------------------------------------ the index
@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(DENSE_BALLS + 1, 300), st.integers(1, 600),
       st.floats(0.0, 0.6), st.sampled_from(["euler", "geodesic"]))
def test_near_is_a_superset_of_the_balls_within_reach(seed, n, m, reach, metric):
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-4, 4, (n, 3))
    radii = rng.uniform(0, 0.3, n)
    poses = rng.uniform(-4, 4, (m, 3)) if rng.random() < 0.5 else (
        rng.uniform(-4, 4, 3) + rng.normal(scale=0.3, size=(m, 3)))  # spread, or a cluster
    index = BallIndex(centers, radii, metric)
    got = index.near(poses, reach)
    margin = (center_distances(poses, centers, metric) - radii).min(axis=0)  # independent
    assert set(np.flatnonzero(margin < reach)) <= set(got.tolist())
    assert np.all(np.diff(got) > 0)
    # and nearest: exact within the given distance, bounds elsewhere, on paths or scatter
    dense = center_distances(poses, centers, metric)
    true = dense.min(axis=0)
    k, d, low = index.nearest(poses)  # exact everywhere
    np.testing.assert_allclose(d, true, atol=1e-12)
    np.testing.assert_allclose(dense[k, np.arange(n)], d, atol=1e-12)
    np.testing.assert_array_equal(low, d)
    path = np.cumsum(rng.normal(scale=0.01, size=(m, 3)), axis=0) + rng.uniform(-3, 3, 3)
    dense = center_distances(path, centers, metric)
    true = dense.min(axis=0)
    k, d, low = index.nearest(path, exact_within=reach)
    np.testing.assert_allclose(dense[k, np.arange(n)], d, atol=1e-12)  # a row's distance
    assert np.all(low <= true + 1e-12) and np.all(d >= true - 1e-12)
    exact = low < reach
    np.testing.assert_allclose(d[exact], true[exact], atol=1e-12)
    np.testing.assert_array_equal(low[exact], d[exact])


def test_the_euler_index_wraps_around_pi():
    centers = np.tile([np.pi - 0.01, 0.0, 0.0], (DENSE_BALLS + 2, 1))
    centers[1:, 1] = np.linspace(1.0, 2.0, DENSE_BALLS + 1)  # the others far
    index = BallIndex(centers, np.zeros(len(centers)), "euler")
    pose = np.array([[-np.pi + 0.01, 0.0, 0.0]])
    assert index.near(pose, 0.021).tolist() == [0]  # 0.02 rad away across the seam
    assert index.near(pose, 0.019).tolist() == []
    assert index.near(np.tile(pose, (100, 1)), 0.021).tolist() == [0]  # the pose-tree branch


def test_non_finite_poses_are_ignored_and_no_pose_means_no_ball():
    index = BallIndex(np.zeros((60, 3)), np.full(60, 0.1), "euler")
    assert index.near(np.full((5, 3), np.nan), 1.0).tolist() == []
    assert index.near(np.empty((0, 3)), 1.0).tolist() == []
    assert index.near(np.array([[np.nan, 0, 0], [0.0, 0.0, 0.05]]), 0.0).tolist() == list(
        range(60))


# ------------------------------------------------------------------ far clutter
def test_far_balls_change_neither_the_plan_nor_its_verification():
    s = two_obstacles(5.0)
    crowded = replace(s, obstacles=s.obstacles + far_balls(400))
    a, b = plan(s), plan(crowded)
    assert a.success and b.success
    assert len(a.trajectory.detours) == len(b.trajectory.detours) == 2
    for da, db in zip(a.trajectory.detours, b.trajectory.detours, strict=True):
        assert (da.start_time, da.duration, da.amplitude) == (db.start_time, db.duration,
                                                              db.amplitude)
        np.testing.assert_allclose(da.weights, db.weights, atol=1e-12)
    for k in (0, 1):  # obstacle 1 and 2, the same in both (the far ones come after them)
        assert a.stats.clearance[k] == b.stats.clearance[k]
    assert len(b.stats.clearance) == 402  # every ball is reported


def test_many_violated_balls_are_counted_not_listed():
    p = straight(4.0)
    balls = tuple(Ball(tuple(p[i]), 0.02, f"b{i}") for i in range(400, 1700, 100))
    s = Scenario(START, GOAL, 4.0, 1.0, obstacles=balls,
                 options=PlannerOptions(fk="exact")).validate()
    ok, why, _, _ = verify(s, JointTrajectory(START, GOAL, 4.0))
    assert not ok and why.count("violated by") == 3
    assert why.endswith(f"{len(balls) - 3} more balls violated")


# ------------------------------------------------------------------ long conflicts
def test_free_time_between_windows():
    tr = JointTrajectory(START, GOAL, 10.0, [Detour(2.0, 1.0, 1.0), Detour(6.0, 2.0, 1.0)])
    assert sqp.free_time(tr, 4.0) == pytest.approx(3.0, abs=1e-12)  # [3, 6]
    assert sqp.free_time(tr, 9.0) == pytest.approx(2.0, abs=1e-12)  # [8, 10]
    assert sqp.free_time(tr, 1.0) == pytest.approx(2.0, abs=1e-12)  # [0, 2]
    assert sqp.free_time(tr, 2.5) == 0.0  # inside a window


def test_a_long_conflict_gets_windows_that_cover_it():
    c = Conflict(10.0, 14.0, 12.0, 0, -0.05)  # 4 s, T* = 1 s
    assert sqp.cover_lengths(c, 1.0, 100.0) == [8.0, 12.0, 16.0]
    assert sqp.cover_lengths(c, 1.0, 10.0) == [8.0, 10.0]  # up to the free time
    assert sqp.cover_lengths(c, 1.0, 3.0) == []  # no room: nothing longer than it fits
    assert sqp.cover_lengths(c, 3.0, 100.0) == []  # the 2 T* windows cover it
    out = sqp._placements(c, [c], 12.0, 1.0, free=100.0)
    assert (12.0, 8.0) in out and (12.0, 16.0) in out
    assert out.index((12.0, 8.0)) > out.index((12.0, 2.0))  # after the T*-based ones


def test_a_slow_motion_with_a_long_conflict_plans_verified():
    s = two_obstacles(80.0)
    res = plan(s)
    assert res.success, res.reason
    assert res.verification.passed is True
    for d in res.trajectory.detours:  # windows longer than 2 T*: covering the conflicts
        assert d.duration > 2 * s.avoidance_duration


def test_a_long_conflict_that_cannot_be_cleared_says_what_it_needs():
    s = two_obstacles(80.0, rate=20.0, amplitudes=(10.0,), max_weight=1e-6, max_backtracks=0)
    res = plan(s)
    assert not res.success
    span = 29.9 - 25.9  # the conflict at 20 Hz
    assert (f"the conflict lasts {span:.3g} s, longer than windows of 2 T* = 2.4 s can clear "
            f"(windows covering it, up to {4 * span:.3g} s, were tried too); the planner's "
            f"2 T* windows cover it from motion.avoidance_duration >= {span / 1.8:.3g} s"
            ) in res.reason


@pytest.mark.parametrize("offset", [0.0, 0.03, 0.2])  # through, grazing, clear of a ball
def test_a_verdict_only_check_agrees_with_the_complete_one(offset):
    from spmkit.planner.verification import dense_check

    p = straight(4.0)
    side = np.cross(p[1001] - p[999], [0.0, 0.0, 1.0])
    c = p[1000] + offset * side / np.linalg.norm(side)
    s = Scenario(START, GOAL, 4.0, 1.0,
                 obstacles=(Ball(tuple(c), 0.02, "near"), *far_balls(300)),
                 options=PlannerOptions(fk="exact")).validate()
    tr = JointTrajectory(START, GOAL, 4.0)
    full, quick = dense_check(s, tr), dense_check(s, tr, complete=False)
    assert full.ok == quick.ok and full.reason == quick.reason
    np.testing.assert_array_equal(full.times, quick.times)
    assert sorted(full.near.tolist()) == sorted(quick.near.tolist())
    assert np.isfinite(full.lowest).all()
    assert np.isinf(quick.lowest[1:]).sum() >= 290  # the far balls are not measured
    assert quick.lowest[0] in (full.lowest[0], np.inf)  # measured, or certified far


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 9), st.sampled_from(["euler", "geodesic"]))
def test_a_strided_query_of_paths_is_still_a_superset(seed, stride, metric):
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-2, 2, (200, 3))
    radii = rng.uniform(0, 0.1, 200)
    paths = (np.cumsum(rng.normal(scale=0.02, size=(3, 120, 3)), axis=1)
             + rng.uniform(-2, 2, (3, 1, 3)))
    if rng.random() < 0.3:
        paths[1, 50] = np.nan  # a sample without FK: every sample is queried
    index = BallIndex(centers, radii, metric)
    got = set(index.near(paths, 0.05, stride).tolist())
    finite = paths[np.isfinite(paths).all(-1)]
    margin = (center_distances(finite, centers, metric) - radii).min(axis=0)
    assert set(np.flatnonzero(margin < 0.05)) <= got
