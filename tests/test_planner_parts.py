"""The planner's parts, each against an independent computation (each test kills a mutant).

The mutants these tests were written against: the SLSQP call deleted, the plane
equality of Eq. (14) removed, the plane grid's offset removed, the KCI
preference rule dropped, Eq. (13) and Eqs. (17)-(18) swapped, overlapping windows
allowed, the raw network's p99 margin dropped (and, in test_verification.py,
verification at the planning rate).
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from spmkit import AgileEye, Scenario, plan
from spmkit.metrics import center_distances
from spmkit.planner import sqp, window
from spmkit.planner import verification as ver
from spmkit.planner.conflicts import PathEvaluator, find_conflicts
from spmkit.planner.constraints import PathConstraint
from spmkit.planner.scenario import Ball, Limits, PlannerOptions
from spmkit.rotations import wrap_angle
from spmkit.trajectory import Detour, JointTrajectory

START, GOAL = np.array([1.3206, -0.0337, -1.1890]), np.array([1.3461, -0.1918, -0.3439])
robot = AgileEye()
vectors = st.lists(st.floats(-1, 1), min_size=3, max_size=3).map(np.array)


def one_obstacle(t_ball=1.6, radius=0.04, offset=0.0, **options):
    """One ball on the straight path at ``t_ball``, or ``offset`` (rad) beside it."""
    tr = JointTrajectory(START, GOAL, 4.0)
    p = robot.fk_path(tr.at(np.array([0.0, t_ball - 1e-3, t_ball, t_ball + 1e-3])),
                      robot.fk(START)[0])
    side = np.cross(p[3] - p[1], [0.0, 0.0, 1.0])
    c = p[2] + offset * side / np.linalg.norm(side)
    return Scenario(START, GOAL, 4.0, 1.0, obstacles=(Ball(tuple(c), radius, "ball"),),
                    options=PlannerOptions(fk="exact", **options)).validate()


def first_detour(scenario):
    ev = PathEvaluator(scenario)
    traj = JointTrajectory(scenario.start, scenario.goal, scenario.duration)
    rate = scenario.options.rate
    times = traj.times(rate)
    conflicts = find_conflicts(ev, times, traj.at(times))
    assert conflicts
    sol = next(sqp.detour_candidates(ev, traj, conflicts[0], rate, conflicts))
    return traj, sol


# ------------------------------------------------------------------ the plane of Eq. (14)
@given(vectors, vectors, vectors, st.floats(0.05, 0.6))
def test_the_screen_grid_lies_in_the_plane(n, ref, base_c, shape_c):
    if np.linalg.norm(n) < 1e-3:
        return
    n = n / np.linalg.norm(n)
    grid = sqp.plane_grid(n, ref, base_c, shape_c)
    assert grid.shape == (481, 3)
    residual = (base_c + shape_c * grid - ref) @ n
    np.testing.assert_allclose(residual, 0.0, atol=1e-12)
    # it spans the plane: the offsets from row 0 have rank 2 and are normal to n
    offsets = grid[1:] - grid[0]
    assert np.linalg.matrix_rank(offsets, tol=1e-9) == 2


@pytest.mark.parametrize("offset", [0.0, 0.025])
def test_the_sqp_detour_meets_the_plane_at_the_closest_approach(offset):
    # the shortest detour (an SLSQP optimum), for a ball on the path and one beside it
    s = one_obstacle(offset=offset, kci_length_tolerance=0.0)
    traj, sol = first_detour(s)
    # independently: theta_ref = IK of the ball's centre next to the path, t_c the planning
    # sample nearest to it in joint space, n the unit velocity there
    times = traj.times(s.options.rate)
    theta = traj.at(times)
    ik = robot.ik(np.array(s.obstacles[0].center), s.working_mode)
    k_near = int(np.argmin(np.linalg.norm(wrap_angle(theta - ik), axis=1)))
    ref = theta[k_near] + wrap_angle(ik - theta[k_near])
    t_c = times[int(np.argmin(np.linalg.norm(theta - ref, axis=1)))]
    n = traj.at(t_c, 1) / np.linalg.norm(traj.at(t_c, 1))
    new = traj.with_detours([sol.detour])
    assert abs(n @ (new.at(t_c) - ref)) < 1e-6
    assert sol.detour.start_time <= t_c <= sol.detour.end_time


def test_sqp_improves_on_the_best_screened_deflection(monkeypatch):
    s = one_obstacle(kci_length_tolerance=0.0)
    _, with_sqp = first_detour(s)

    class Unmoved:  # SLSQP that stays where it starts: the screen's grid points only
        def __init__(self, x):
            self.x = np.asarray(x, float)

    monkeypatch.setattr(window, "minimize", lambda fun, x0, **kw: Unmoved(x0))
    _, grid_only = first_detour(s)
    assert with_sqp.detour.amplitude == grid_only.detour.amplitude
    assert with_sqp.length < grid_only.length * (1 - 1e-4)


def test_an_sqp_answer_off_the_plane_is_refused(monkeypatch):
    s = one_obstacle(kci_length_tolerance=0.0)

    class Answer:
        def __init__(self, x):
            self.x = np.asarray(x, float)

    monkeypatch.setattr(window, "minimize", lambda fun, x0, **kw: Answer(x0))
    _, grid_only = first_detour(s)
    def off_plane(fun, x0, constraints, **kw):
        # an "optimum" 2 % shorter than its start and 1e-3 off the plane of Eq. (14)
        plane = next(c["fun"] for c in constraints if c["type"] == "eq")
        x0 = np.asarray(x0, float)
        grad = np.array([plane(x0 + h) - plane(x0 - h) for h in 1e-6 * np.eye(3)]) / 2e-6
        return Answer(0.98 * x0 + 1e-3 * grad / np.linalg.norm(grad))

    monkeypatch.setattr(window, "minimize", off_plane)
    _, off_plane = first_detour(s)
    np.testing.assert_array_equal(off_plane.detour.weights, grid_only.detour.weights)


# ------------------------------------------------------------------ objective and choice
def test_the_two_objectives():
    # two paths of 3 samples; crossing points and reference chosen by hand
    paths = np.array([[[0, 0, 0], [3, 4, 0], [3, 4, 12]],
                      [[1, 1, 1], [1, 1, 1], [1, 1, 2]]], dtype=float)
    cross = np.array([[3, 0, 0], [1, 1, 1]], dtype=float)
    ref = np.array([3.0, 0.0, 4.0])
    # Eqs. (17)-(18): the sum of the chords
    np.testing.assert_allclose(sqp.detour_objective("length", paths, cross, ref), [5 + 12, 1])
    # Eq. (13): start -> crossing, crossing -> ref, crossing -> end
    want = [3 + 4 + np.sqrt(16 + 144), 0 + np.sqrt(4 + 1 + 9) + 1]
    np.testing.assert_allclose(sqp.detour_objective("three-segment", paths, cross, ref), want)


def test_the_kci_preference_of_the_paper():
    length = np.array([1.00, 1.05, 1.50, 1.08, 1.20])
    kci = np.array([0.10, 0.30, 0.90, 0.20, 0.95])
    # within 10 % of the shortest (1.00, 1.05, 1.08): highest KCI first; then by length
    assert sqp.preference_order(length, kci, 0.10) == [1, 3, 0, 4, 2]
    assert sqp.preference_order(length, kci, 0.0) == [0, 1, 3, 4, 2]


# ------------------------------------------------------------------ windows
busy_windows = st.lists(st.tuples(st.floats(0, 9.5), st.floats(0.1, 2.0)), max_size=4)


@given(busy_windows, st.floats(0, 10), st.floats(0.05, 3.0))
def test_a_placed_window_never_overlaps_an_existing_one(busy, centre, length):
    detours = []
    for start, dur in sorted(busy):
        end = min(start + dur, 10.0)
        if end - start > 1e-3 and all(start >= d.end_time or end <= d.start_time
                                      for d in detours):
            detours.append(Detour(start, end - start, 1.0))
    traj = JointTrajectory(START, GOAL, 10.0, detours)
    # the free gaps, computed here by brute force on a fine grid
    grid = np.linspace(0, 10, 100_001)
    free = np.ones(len(grid), bool)
    for d in detours:
        free &= ~((grid > d.start_time + 1e-9) & (grid < d.end_time - 1e-9))
    try:
        t0, t_len = sqp.place_window(centre, length, traj)
    except ValueError:
        # then no free run of the grid is as long as the window
        runs = np.diff(np.flatnonzero(np.diff(np.r_[0, free.astype(int), 0])).reshape(-1, 2))
        assert runs.size == 0 or runs.max() * 1e-4 < length + 2e-4
        return
    assert t_len == pytest.approx(min(length, 10.0))
    assert 0 <= t0 and t0 + t_len <= 10 + 1e-9
    for d in detours:
        assert t0 + t_len <= d.start_time + 1e-9 or t0 >= d.end_time - 1e-9
    traj.with_detours([*detours, Detour(t0, t_len, 1.0)])  # accepted: no overlap


# ------------------------------------------------------------------ the raw network's margin
def test_the_raw_network_adds_its_p99_error_to_every_margin():
    from spmkit.neural import NeuralFK

    model = NeuralFK.load_default("best")
    p99_deg = model.metadata["accuracy"]["network"]["0"]["geodesic_deg"]["p99"]
    s = one_obstacle(clearance=0.01)
    poses = robot.fk(np.array([START, GOAL]))[:, 0]
    exact = PathEvaluator(s).margins(poses)
    raw = PathEvaluator(s.with_options(fk="network"), model=model).margins(poses)
    plain = center_distances(poses, np.array([s.obstacles[0].center]), "euler") - 0.04 - 0.01
    np.testing.assert_allclose(exact, plain, atol=1e-15)
    np.testing.assert_allclose(exact - raw, np.deg2rad(p99_deg), atol=1e-15)
    assert p99_deg > 0


# ------------------------------------------------------------------ what the result says
def test_the_amplitude_listing_is_short_and_exact():
    from spmkit.planner import _listing

    assert _listing((10.0, 20.0, 50.0)) == "10, 20, 50"
    assert _listing(tuple(float(k) for k in range(1, 7))) == "1, 2, 3, 4, 5, 6"
    assert _listing(tuple(float(k) for k in range(1, 8))) == "1, 2, 3, ..., 6, 7 (7 values)"


def test_a_detour_report_names_every_field_of_plan_json():
    from spmkit.planner.result import DetourReport

    rep = DetourReport(0.5, 1.0, 20.0, (0.1, -0.02, 0.0), "ball", 0.9, 0.3,
                       ((10.0, 2, 0), (20.0, 2, 3)))
    assert rep.to_dict() == {
        "t0": 0.5, "T_star": 1.0, "L": 20.0, "alpha": 0.1, "beta": -0.02, "gamma": 0.0,
        "avoids": "ball", "objective": 0.9, "mean_kci_window": 0.3,
        "tried": [{"L": 10.0, "starts": 2, "feasible": 0}, {"L": 20.0, "starts": 2,
                                                           "feasible": 3}]}


def test_the_windows_are_tried_in_the_documented_order():
    from spmkit.planner.conflicts import Conflict

    a, b, c, d = (Conflict(t0, t0 + 0.1, t0 + 0.05, 0, -0.01) for t0 in (1.0, 1.3, 1.6, 3.0))
    got = sqp._placements(a, [a, b, c, d], 1.05, 1.0)
    clusters = lambda n: [(1.35, n), (1.2, n), (1.05, n)]  # noqa: E731 (ends 1.7, 1.4, 1.1)
    want = ([(1.05, 1.0), (0.8, 1.0), (1.3, 1.0)] + clusters(1.0)
            + [(1.05, 0.5), (0.925, 0.5), (1.175, 0.5)]
            + [(1.05, 0.25), (0.9875, 0.25), (1.1125, 0.25)]
            + clusters(1.5) + [(1.05, 1.5)] + clusters(2.0) + [(1.05, 2.0)])
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_conflicts_describe_what_they_are():
    from spmkit.planner.conflicts import Conflict

    s = one_obstacle(min_kci=0.02)
    assert (Conflict(1.0, 1.2, 1.1, 0, -0.01).describe(s)
            == "ball (obstacles[0]) during [1.000, 1.200] s")
    assert Conflict(1.0, 1.2, 1.1, None, -0.01).describe(s).startswith("KCI below 0.02")
    assert "singularity" in Conflict(1.0, 1.2, 1.1, None, -np.inf, True).describe(s)


def test_windows_far_from_the_start_track_their_own_assembly_mode():
    # a long motion (the pose turns 2.2 rad) with a ball late on it: the window's paths must
    # be tracked from the pose at the window's start, not from the start pose
    a, b = np.array([-0.8, -0.6, -0.7]), np.array([0.8, 0.6, 0.7])
    start, goal = robot.ik(a), robot.ik(b)
    tr = JointTrajectory(start, goal, 4.0)
    c = robot.fk_path(tr.at(np.linspace(0.0, 3.3, 331)), robot.fk(start)[0])[-1]
    assert geodesic(a, c) > np.pi / 4
    for scaling in ("paper", "absolute"):
        s = Scenario(start, goal, 4.0, 1.0, obstacles=(Ball(tuple(c), 0.04, "late"),),
                     options=PlannerOptions(fk="exact", scaling=scaling)).validate()
        r = plan(s)
        assert r.success, r.reason
        assert r.detours and r.detours[0].start_time > 2.0


def geodesic(a, b):
    from spmkit.rotations import geodesic_distance

    return float(geodesic_distance(a, b))


def test_serialised_results_keep_their_keys():
    s = one_obstacle()
    r = plan(s)
    doc = r.to_dict()
    assert set(doc) == {"success", "reason", "fk", "iterations", "backtracks", "wall_time_s",
                        "scenario", "trajectory", "detours", "initial_conflicts",
                        "verification", "stats", "baseline", "notes", "kci_definition"}
    assert set(doc["scenario"]) == {"name", "description", "robot", "motion", "obstacles",
                                    "singular_points", "planner"}
    assert doc["scenario"]["robot"] == {"model": "agile-eye", "working_mode": 0}
    assert doc["scenario"]["obstacles"] == [{"name": "ball", "kind": "obstacle",
                                             "center": list(s.obstacles[0].center),
                                             "radius": 0.04}]
    assert doc["reason"] == r.reason and doc["trajectory"] == r.trajectory.to_dict()
    meta = robot.metadata()
    assert meta["convention"].startswith("ZYX intrinsic Euler [phi, theta, psi]")


# ------------------------------------------------------------------ statistics and checks
def test_statistics_against_a_dense_uniform_sampling():
    from spmkit.planner.verification import verify
    from spmkit.rotations import geodesic_distance

    s = Scenario.from_file(Path(__file__).resolve().parents[1] / "examples" /
                           "paper_scenario.toml").with_options(fk="exact")
    r = plan(s)
    ok, _, _, st = verify(s, r.trajectory)
    assert ok
    t = np.linspace(0, s.duration, 40_001)
    theta = r.trajectory.at(t)
    poses = robot.fk_path(theta, robot.fk(s.start)[0])
    kci = robot.kci(poses)
    assert st.mean_kci == pytest.approx(kci.mean(), rel=2e-3)
    assert st.min_kci == pytest.approx(kci.min(), rel=1e-3)
    assert st.joint_path_length == pytest.approx(
        np.linalg.norm(np.diff(theta, axis=0), axis=1).sum(), rel=1e-4)
    assert st.geodesic_path_length == pytest.approx(
        geodesic_distance(poses[:-1], poses[1:]).sum(), rel=1e-4)
    assert st.euler_path_length == pytest.approx(
        np.linalg.norm(wrap_angle(np.diff(poses, axis=0)), axis=1).sum(), rel=1e-4)
    assert st.min_distance_to_singularity == pytest.approx(
        robot.distance_to_singularity(poses).min(), rel=1e-3)
    for k, b in enumerate(s.balls):
        true = center_distances(poses, np.array([b.center]), "euler")[:, 0].min() - b.radius
        # sampled (certified samples): at most a little above the true minimum
        row = st.clearance[k]
        assert row["index"] == k and row["name"] == b.label and row["kind"] == b.kind
        assert true - 1e-9 <= row["min_clearance"] <= true + 5e-5
    # the plan's own record of the run
    assert r.reason == "" and r.iterations == len(r.detours) == 3 and r.backtracks == 0
    assert 0 < r.wall_time < 60
    assert all(d.conflict.endswith(" s") and d.conflict.split(" during ")[0] in
               {s.ball_label(k) for k in range(len(s.balls))} for d in r.detours)


def test_a_path_without_pose_path_is_reported_as_such():
    from spmkit.planner.verification import measure_path, verify

    # the straight path of this motion crosses a singular curve (see test_planner.py)
    start = [-2.052371232921372, 1.1882847629361788, -0.8533749585650799]
    goal = [-1.3091470595058448, 0.1062460195764321, 0.4745780731237814]
    s = Scenario(np.array(start), np.array(goal), 4.0, 1.0, options=PlannerOptions(fk="exact"))
    traj = JointTrajectory(start, goal, 4.0)
    out = measure_path(s, traj)
    assert out.verified is False and "assembly mode" in out.reason
    ok, why, checks, stats = verify(s, traj)
    assert not ok and checks.passed is False and stats.samples == 0
    assert why.startswith("verification")


def test_c3_check_finds_a_small_jump_at_a_window_edge():
    from spmkit.planner.verification import _c3_ok

    class Jumpy(JointTrajectory):
        def __init__(self, *args, jump, order, **kw):
            super().__init__(*args, **kw)
            self.jump, self.order = jump, order

        def derivatives(self, t, max_derivative=3):
            out = super().derivatives(t, max_derivative)
            if self.order <= max_derivative:
                out[self.order] += self.jump * (np.asarray(t)[..., None] > 1.5)
            return out

    detours = [Detour(0.5, 1.0, 10.0, [0.05, 0.02, -0.03])]
    smooth = JointTrajectory(START, GOAL, 4.0, detours)
    assert _c3_ok(smooth)[0]
    for order in range(4):
        assert not _c3_ok(Jumpy(START, GOAL, 4.0, detours, jump=1e-5, order=order))[0], order


def test_a_failed_c3_check_is_a_failed_plan(monkeypatch):
    from spmkit.planner import verification

    monkeypatch.setattr(verification, "_c3_ok", lambda traj: (False, 0.25))
    s = one_obstacle()
    ok, why, checks, _ = verification.verify(s, JointTrajectory(START, GOAL, 4.0))
    assert not ok and "derivative jump 0.25 at a window edge" in why
    assert checks.c3_continuous is False and checks.passed is False


def test_the_default_schedules_are_the_documented_ones():
    assert PlannerOptions().amplitude_schedule() == (10.0, 20.0, 50.0, 100.0, 200.0, 500.0,
                                                     1000.0, 2000.0, 5000.0)
    assert PlannerOptions(scaling="absolute").amplitude_schedule() == (
        0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0, 1.5)
    assert PlannerOptions().weight_bound() == 0.1
    assert PlannerOptions(scaling="absolute").weight_bound() == 1.0


def test_a_window_is_centred_on_its_conflict_where_it_fits():
    traj = JointTrajectory(START, GOAL, 4.0, [Detour(0.2, 0.6, 10.0, [0.1, 0.0, 0.0])])
    assert sqp.place_window(2.0, 1.0, traj) == pytest.approx((1.5, 1.0))
    assert sqp.place_window(3.9, 1.0, traj) == pytest.approx((3.0, 1.0))  # shifted inside
    assert sqp.place_window(0.9, 1.0, traj) == pytest.approx((0.8, 1.0))  # beside the detour


def test_the_grid_circles_start_along_the_offset_direction():
    n = np.array([0.0, 0.0, 1.0])
    ref, base_c = np.zeros(3), np.array([0.3, 0.0, 0.0])  # offset along x, in the plane
    grid = sqp.plane_grid(n, ref, base_c, 0.5)
    first_circle = grid[1:25] - grid[0]
    angles = np.degrees(np.arctan2(first_circle[:, 1], first_circle[:, 0])) % 360
    np.testing.assert_allclose(angles, np.arange(24) * 15.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(first_circle, axis=1), 0.005)


# ------------------------------------------------------------------ the dense check's branches


def test_a_path_too_long_to_verify_is_refused_with_its_bound():
    s = one_obstacle()
    tr = JointTrajectory([0.0, 0.0, 0.0], [6000.0, 0.0, 0.0], 2.0)
    check = ver.dense_check(s, tr)
    bound = tr.speed_bound()
    assert 2.0 * bound / ver.JOINT_STEP > ver.MAX_VERIFY_SAMPLES  # the premise
    assert check.ok is False
    assert check.reason == (f"the joint path (speed bound {bound:.3g} rad/s over 2 s) "
                            "is too long to verify")
    assert len(check.times) == 0


def test_a_late_time_origin_does_not_lengthen_the_check():
    s = one_obstacle(offset=0.2)
    tr = JointTrajectory(START, GOAL, 4.0, t0=20_000.0)
    check = ver.dense_check(s, tr)
    assert check.ok, check.reason
    assert check.times[0] == 20_000.0 and check.times[-1] == 20_004.0


def test_refined_samples_lie_between_their_neighbours_on_the_exact_path():
    s = one_obstacle(offset=0.042)  # a ball beside the path: refinement near it
    tr = JointTrajectory(START, GOAL, 4.0)
    check = ver.dense_check(s, tr)
    assert check.ok and check.rounds > 0
    assert np.all(np.diff(check.times) > 0)
    np.testing.assert_allclose(check.theta, tr.at(check.times), atol=1e-12)
    np.testing.assert_allclose(check.poses, robot.fk_path(check.theta, robot.fk(START)[0]),
                               atol=1e-9)
    # the margins kept are the near balls' exact margins at every sample
    m = center_distances(check.poses, s.ball_centers[check.near], "euler") - s.ball_radii[
        check.near]
    np.testing.assert_allclose(check.margins, m, atol=1e-12)


def test_the_bisection_stops_after_max_rounds(monkeypatch):
    monkeypatch.setattr(ver, "MAX_ROUNDS", 1)
    s = one_obstacle(offset=0.042)
    check = ver.dense_check(s, JointTrajectory(START, GOAL, 4.0))
    assert check.ok is False and check.rounds == 1
    assert check.reason.startswith("cannot certify the path near t = ")


def test_too_many_refined_samples_are_refused(monkeypatch):
    s = one_obstacle(offset=0.042)
    tr = JointTrajectory(START, GOAL, 4.0)
    first = len(ver.dense_check(s, tr).times)
    n0 = int(np.ceil(4.0 * tr.speed_bound() / ver.JOINT_STEP)) + 1
    assert first > n0  # the premise: refinement was needed
    monkeypatch.setattr(ver, "MAX_VERIFY_SAMPLES", n0)
    check = ver.dense_check(s, tr)
    assert check.ok is False
    assert check.reason == "too many samples needed to certify the path"


def test_a_degenerate_refined_sample_is_reported_with_its_time(monkeypatch):
    s = one_obstacle(offset=0.042)
    tr = JointTrajectory(START, GOAL, 4.0)
    fk = type(s.robot).fk
    seen = {}

    def nan_fk(self, theta, *a, near=None, **kw):
        out = fk(self, theta, *a, near=near, **kw)
        if near is not None and "t" not in seen:
            out = np.array(out)
            out[1] = np.nan
            seen["t"] = theta[1]
        return out

    monkeypatch.setattr(type(s.robot), "fk", nan_fk)
    check = ver.dense_check(s, tr)
    assert check.ok is False
    t_bad = check.reason.removeprefix("the forward kinematics is degenerate at t = ")
    t_bad = float(t_bad.removesuffix(" s"))
    np.testing.assert_allclose(tr.at(t_bad), seen["t"], atol=1e-5)


def test_without_balls_a_sample_has_no_margins():
    s = Scenario(START, GOAL, 4.0, 1.0, options=PlannerOptions(fk="exact")).validate()
    check = ver.sampled(s, JointTrajectory(START, GOAL, 4.0), np.linspace(0, 4, 9))
    assert check.margins.shape == (9, 0)


def test_far_balls_are_culled_in_blocks_and_near_ones_kept(monkeypatch):
    tr = JointTrajectory(START, GOAL, 4.0)
    path = robot.fk_path(tr.at(np.linspace(0, 4, 9)), robot.fk(START)[0])
    near = [Ball(tuple(p + [0.0, 0.0, 0.06]), 0.03, f"near {k}") for k, p in enumerate(path)]
    far = [Ball(tuple(p + [0.0, 0.0, 1.5]), 0.01, f"far {k}") for k, p in enumerate(path)]
    balls = tuple(b for pair in zip(near, far, strict=True) for b in pair)  # interleaved
    s = Scenario(START, GOAL, 4.0, 1.0, obstacles=balls,
                 options=PlannerOptions(fk="exact")).validate()
    monkeypatch.setattr(ver, "BLOCK_ELEMENTS", 3 * 1000)  # a few balls per block
    check = ver.dense_check(s, tr)
    assert check.ok, check.reason
    assert sorted(check.near.tolist()) == list(range(0, 18, 2))  # the near ones, once each
    # every ball's lowest margin against an independent dense sampling
    t = np.linspace(0, 4, 40_001)
    poses = robot.fk_path(tr.at(t), robot.fk(START)[0])
    m = center_distances(poses, s.ball_centers, "euler") - s.ball_radii
    true_min = m.min(axis=0)
    # a sampled minimum: never below the true one, and within one certified step of it
    assert np.all(check.lowest >= true_min - 1e-9)
    assert np.all(check.lowest <= true_min + ver.POSE_STEP)
    assert 0 < check.certified_margin <= true_min.min()


def test_two_failures_are_both_reported():
    s = one_obstacle()
    ok, why, checks, _ = ver.verify(s, JointTrajectory(START + 1e-6, GOAL, 4.0))
    assert not ok and checks.passed is False
    assert why.startswith("verification: ball (obstacles[0]) violated by ")
    assert "; endpoints off by 1e-06 rad" in why
    # the verification is a list of checks, each an outcome: the reason is their messages
    by_name = {c.name: c for c in checks.checks}
    assert [c.name for c in checks.checks] == ["certified", "assembly mode", "C3 continuity",
                                               "endpoints"]
    assert not by_name["certified"].passed and not by_name["endpoints"].passed
    assert by_name["assembly mode"].passed and by_name["C3 continuity"].passed
    assert by_name["endpoints"].value == pytest.approx(1e-6, rel=1e-6)
    assert why == "verification: " + "; ".join(c.message for c in checks.checks
                                                if not c.passed)
    doc = checks.to_dict()["checks"]
    assert [d["passed"] for d in doc] == [False, True, True, False]
    # a clean motion passes every check, the limits' among them
    clean = replace(s, obstacles=(), limits=Limits(max_velocity=1.0)).validate()
    ok, why, checks, _ = ver.verify(clean, JointTrajectory(START, GOAL, 4.0))
    assert ok and why == "" and all(c.passed for c in checks.checks)
    assert "limits.max_velocity" in {c.name for c in checks.checks}


def test_geodesic_verification_measures_geodesic_margins():
    s = one_obstacle(offset=0.07, distance="geodesic")
    check = ver.dense_check(s, JointTrajectory(START, GOAL, 4.0))
    assert check.ok, check.reason
    r = Rotation.from_euler("ZYX", check.poses)
    c = Rotation.from_euler("ZYX", np.array(s.balls[0].center))
    d = (r.inv() * c).magnitude()
    np.testing.assert_allclose(check.margins[:, 0], d - s.balls[0].radius, atol=1e-9)


class _Given(PathConstraint):
    """A constraint whose margins (N, k) are given."""

    def __init__(self, key, margins, safety=2e-3):
        self.key, self._m, self.safety = key, np.asarray(margins, float), safety

    @property
    def size(self):
        return self._m.shape[1]

    def path_margins(self, theta, poses, cols, fast=False):
        return self._m[:, cols]

    def slack(self, *args):
        raise NotImplementedError

    def label(self, col):
        return f"{self.key} {col}"

    def ball_of(self, col):  # (the stand-in of the balls: its columns are balls)
        return int(col) if self.key == "balls" else None


class _Fixed:
    """An evaluator whose poses, ball margins and KCI are given (find_conflicts' inputs)."""

    def __init__(self, poses, margins, kci, min_kci=None):
        self.scenario = one_obstacle(min_kci=min_kci)
        self._p = np.asarray(poses)
        self.constraints = [_Given("balls", margins)]
        if min_kci is not None:
            self.constraints.append(_Given("kci", (np.asarray(kci) - min_kci)[:, None]))

    def poses(self, theta):
        return self._p


def test_a_conflict_is_located_at_its_deepest_sample():
    t = np.arange(8.0)
    m = np.array([[0.1], [-0.01], [-0.03], [-0.05], [-0.02], [0.1], [0.1], [0.1]])
    (c,) = find_conflicts(_Fixed(np.zeros((8, 3)), m, np.ones(8)), t, np.zeros((8, 3)))
    assert (c.t_start, c.t_end, c.t_worst, c.ball, c.depth) == (1.0, 4.0, 3.0, 0, -0.05)
    assert not c.singular


def test_a_singular_run_is_its_own_kind_of_conflict():
    t = np.arange(6.0)
    poses = np.zeros((6, 3))
    poses[3:5] = np.nan
    m = np.full((6, 1), 0.1)
    m[3:5] = -np.inf
    (c,) = find_conflicts(_Fixed(poses, m, np.ones(6), min_kci=0.03), t, np.zeros((6, 3)))
    assert (c.t_start, c.t_end, c.t_worst, c.ball, c.depth, c.singular) == (
        3.0, 4.0, 3.0, None, -np.inf, True)
    assert "a singularity" in c.describe(one_obstacle())


def test_a_kci_run_is_located_at_its_lowest_kci():
    t = np.arange(6.0)
    kci = np.array([0.5, 0.02, 0.01, 0.025, 0.5, 0.5])
    (c,) = find_conflicts(_Fixed(np.zeros((6, 3)), np.full((6, 1), 0.1), kci, min_kci=0.03),
                          t, np.zeros((6, 3)))
    assert (c.t_start, c.t_end, c.t_worst, c.ball) == (1.0, 3.0, 2.0, None)
    assert c.depth == pytest.approx(-0.02, abs=1e-15)


class _Net:
    """A network stand-in: answers with its working mode, records nothing else."""

    def __init__(self, metadata):
        self.metadata = metadata

    def predict(self, theta, working_mode):
        return np.full(np.shape(theta), float(working_mode))


def test_the_raw_network_without_accuracy_metadata_adds_no_margin():
    s = one_obstacle()
    ev = PathEvaluator(s, "network", model=_Net({}))
    assert ev.extra_margin == 0.0
    ev = PathEvaluator(s, "network", model=_Net({"accuracy": {"network": {"0": {
        "geodesic_deg": {"p99": 0.5}}}}}))
    assert ev.extra_margin == pytest.approx(np.deg2rad(0.5), rel=1e-15)


def test_the_raw_network_answers_in_the_scenarios_working_mode():
    s = one_obstacle()
    s = Scenario(s.start, s.goal, s.duration, s.avoidance_duration, obstacles=s.obstacles,
                 working_mode=3, options=s.options)
    out = PathEvaluator(s, "network", model=_Net({})).poses(np.zeros((4, 3)))
    np.testing.assert_array_equal(out, np.full((4, 3), 3.0))


# ------------------------------------------------------------------ the screen's bookkeeping
def test_a_small_conflict_is_solved_at_the_smallest_amplitude():
    s = one_obstacle(radius=0.01, amplitudes=(10.0, 20.0, 50.0))
    _, sol = first_detour(s)
    assert sol.detour.amplitude == 10.0
    assert sol.tried[0][0] == 10.0 and sol.tried[0][1] >= 1
    assert np.abs(sol.detour.weights).max() <= s.options.weight_bound()


def test_what_was_tried_lists_each_amplitude_in_turn():
    s = one_obstacle(radius=0.08, amplitudes=(0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0))
    _, sol = first_detour(s)
    L = [t[0] for t in sol.tried]
    assert L == [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0][:len(L)] and len(L) > 1
    assert all(t[1:] == (0, 0) for t in sol.tried[:-1])  # nothing reachable below
    assert sol.tried[-1][1] >= 1 and sol.tried[-1][2] >= sol.tried[-1][1]
    assert sol.detour.amplitude == L[-1]


def test_the_evaluations_count_every_deflection_measured(monkeypatch):
    s = one_obstacle()
    counted = []
    poses = PathEvaluator.poses

    def counting(self, theta, first_pose=None):
        if np.ndim(theta) == 3:
            counted.append(len(theta))
        return poses(self, theta, first_pose)

    monkeypatch.setattr(PathEvaluator, "poses", counting)
    _, sol = first_detour(s)
    assert sol.evaluations == sum(counted) > 481


def test_an_infeasible_sqp_answer_is_refused(monkeypatch):
    s = one_obstacle(kci_length_tolerance=0.0)

    class Answer:
        def __init__(self, x):
            self.x = np.asarray(x, float)

    def to_the_plane_origin(fun, x0, constraints, **kw):
        # the plane's point nearest to no deflection: the closest approach at the ball's centre
        plane = next(c["fun"] for c in constraints if c["type"] == "eq")
        grad = np.array([plane(h) - plane(-h) for h in 1e-6 * np.eye(3)]) / 2e-6
        return Answer(-plane(np.zeros(3)) * grad / (grad @ grad))

    monkeypatch.setattr(window, "minimize", to_the_plane_origin)
    _, sol = first_detour(s)
    assert sol.tried[-1][2] == sol.tried[-1][1]  # only the grid points were kept


def test_a_detour_that_fails_the_certified_check_is_not_accepted(monkeypatch):
    from spmkit.planner.verification import DenseCheck

    s = one_obstacle()
    _, good = first_detour(s)
    monkeypatch.setattr(window, "dense_check", lambda *a, **k: DenseCheck(False, "refused"))
    ev = PathEvaluator(s)
    traj = JointTrajectory(s.start, s.goal, s.duration)
    times = traj.times(s.options.rate)
    conflicts = find_conflicts(ev, times, traj.at(times))
    assert next(sqp.detour_candidates(ev, traj, conflicts[0], s.options.rate, conflicts),
                None) is None
    t_c, ref, n = sqp._reference(ev, traj, conflicts[0], times, traj.at(times))
    tried = sqp._solve_window(ev, traj, conflicts[0], s.options.rate,
                              good.detour.start_time, good.detour.duration, t_c, ref, n, None)
    assert isinstance(tried, list)
    assert tried[-1] == (good.detour.amplitude, 0, 0)
    assert tried[-2][0] == good.detour.amplitude and tried[-2][1] >= 1


@pytest.mark.parametrize("edge", ["start", "end"])
def test_a_window_with_an_edge_inside_the_ball_is_a_dead_end(edge):
    s = one_obstacle(radius=0.04)
    ev = PathEvaluator(s)
    traj = JointTrajectory(s.start, s.goal, s.duration)
    times = traj.times(s.options.rate)
    (c,) = find_conflicts(ev, times, traj.at(times))
    _, ref, n = sqp._reference(ev, traj, c, times, traj.at(times))
    t0 = c.t_worst if edge == "start" else c.t_worst - 1.0  # that edge inside the ball
    assert sqp._solve_window(ev, traj, c, s.options.rate, t0, 1.0, t0 + 0.5, ref, n,
                             None) == []
    # the window centred on the ball is searched
    assert sqp._solve_window(ev, traj, c, s.options.rate, c.t_worst - 0.5, 1.0, c.t_worst,
                             ref, n, None) != []


# ------------------------------------------------------------------ injected FK strategies
def test_an_injected_fk_strategy_is_what_the_planner_asks():
    from spmkit.planner import ExactFK, fk_strategy

    s = one_obstacle()
    calls = []

    class Counting:
        name, margin = "exact", 0.0

        def __init__(self):
            self.inner = ExactFK(s.robot, s.initial_pose)

        def poses(self, theta, first_pose=None):
            calls.append(np.shape(theta))
            return self.inner.poses(theta, first_pose)

    injected = plan(s, fk=Counting())
    assert injected.success and calls  # every pose came through the strategy
    reference = plan(s, fk="exact")
    assert [d.to_dict()["L"] for d in injected.detours] == \
        [d.to_dict()["L"] for d in reference.detours]
    np.testing.assert_array_equal(injected.trajectory.at(np.linspace(0, 4, 50)),
                                  reference.trajectory.at(np.linspace(0, 4, 50)))
    assert isinstance(fk_strategy(s), ExactFK)


def test_a_strategys_margin_widens_every_clearance():
    from spmkit.planner import ExactFK

    s = one_obstacle()
    exact = ExactFK(s.robot, s.initial_pose)

    class Wider:
        name, margin = "exact", 0.01

        def poses(self, theta, first_pose=None):
            return exact.poses(theta, first_pose)

    poses = exact.poses(JointTrajectory(START, GOAL, 4.0).at(np.linspace(0, 4, 30)))
    np.testing.assert_allclose(PathEvaluator(s, strategy=Wider()).margins(poses),
                               PathEvaluator(s).margins(poses) - 0.01, rtol=0, atol=1e-15)
