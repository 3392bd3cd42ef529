"""Verified on the machine: motion limits, joint ranges and leg interference.

Every check is independent of the planner's own: dense samples of the
derivatives (and finite differences of the positions), dense exact FK, and a
brute-force distance between points of the link arcs.
"""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from spmkit import AgileEye, Scenario, SphericalParallelManipulator, plan
from spmkit.errors import ScenarioError
from spmkit.planner.scenario import Ball, Limits, PlannerOptions
from spmkit.planner.verification import verify
from spmkit.robots import JointRange, LegBody
from spmkit.robots.body import LINK_PAIRS, arc_angle
from spmkit.trajectory import Detour, JointTrajectory

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_scenario.toml"
GENERAL = ROOT / "examples" / "general_spm_scenario.toml"
START, GOAL = np.array([1.3206, -0.0337, -1.1890]), np.array([1.3461, -0.1918, -0.3439])
agile = AgileEye()
LIMITS = "\n[limits]\nmax_velocity = 0.5\nmax_acceleration = 0.4\nmax_jerk = 0.7\n"


def dense_peaks(traj, n=200_001):
    """|velocity|, |acceleration|, |jerk| maxima (3, 3) from dense samples and, for the
    velocity, central differences of the positions (independent of the profiles)."""
    t = np.linspace(traj.t0, traj.end_time, n)
    out = np.stack([np.abs(traj.at(t, k)).max(axis=0) for k in (1, 2, 3)])
    q = traj.at(t)
    fd = np.abs(np.diff(q, axis=0) / np.diff(t)[:, None]).max(axis=0)
    assert np.all(fd <= out[0] * (1 + 1e-6))  # the positions move no faster
    return out


def limited(text):
    return text.replace("duration = 4.0\n", "") + LIMITS


# ------------------------------------------------------------------ 1. motion limits
def test_the_limits_of_the_issue_become_a_limit_respecting_plan(tmp_path):
    # the paper scenario with [limits] and no duration: before, "verified" at 2.8x the
    # acceleration and 14x the jerk limit (detours ignored the limits)
    p = tmp_path / "lim.toml"
    p.write_text(limited(PAPER.read_text()))
    s = Scenario.from_file(p)
    assert s.duration_from_limits and s.limits is not None
    r = plan(s)
    assert r.success and r.verification.passed, r.reason
    assert len(r.detours) >= 1
    lim = np.array([0.5, 0.4, 0.7])
    dense = dense_peaks(r.trajectory)
    assert np.all(dense <= lim[:, None] * (1 + 1e-9)), dense
    # the exact peaks are the dense ones (from above), and one limit is reached: tight
    peaks = r.trajectory.peaks()
    np.testing.assert_allclose(peaks, dense, rtol=1e-6)
    assert max(r.verification.limits[k]["ratio"] for k in r.verification.limits) == \
        pytest.approx(1.0, abs=1e-6)
    # the path is the one planned at the shorter duration: the same poses, slower
    assert r.trajectory.duration > s.duration
    # plan.json records the limits, the peaks and their ratios
    from spmkit.report.outputs import plan_document

    doc = json.loads(json.dumps(plan_document(r)))
    rows = doc["verification"]["limits"]
    assert set(rows) == {"max_velocity", "max_acceleration", "max_jerk"}
    assert all(row["ok"] and row["ratio"] <= 1 + 1e-9 for row in rows.values())
    assert doc["scenario"]["limits"]["max_jerk"] == [0.7, 0.7, 0.7]


def test_hard_limits_with_a_duration_fail_naming_the_limit_and_the_duration(tmp_path):
    p = tmp_path / "hard.toml"
    p.write_text(PAPER.read_text().replace("duration = 4.0", "duration = 12.0") + LIMITS)
    s = Scenario.from_file(p)
    assert not s.duration_from_limits
    r = plan(s)
    assert not r.success
    assert "limits.max_" in r.reason and "the shortest duration within the limits is" in r.reason
    shortest = float(r.reason.split("limits is ")[1].split(" s")[0])
    # that duration works
    p.write_text(PAPER.read_text().replace("duration = 4.0", f"duration = {shortest * 1.001}")
                 + LIMITS)
    r2 = plan(Scenario.from_file(p))
    assert r2.success, r2.reason
    assert np.all(dense_peaks(r2.trajectory) <= np.array([0.5, 0.4, 0.7])[:, None] * 1.000001)


def test_limits_hold_through_via_chains_and_on_a_general_spm():
    text = GENERAL.read_text().replace("duration = 4.0\n", "") + (
        "\n[limits]\nmax_velocity = 20.0\nmax_acceleration = [30.0, 40.0, 30.0]\n"
        "max_jerk = 200.0\n")
    text = text.replace("avoidance_duration = 1.0",
                        "avoidance_duration = 1.0\nvia_poses = [[0.0, 0.0, 0.0]]")
    s = Scenario.from_dict(tomllib.loads(text))  # units = deg: the limits are deg/s^k
    r = plan(s)
    assert r.success, r.reason
    lim = np.deg2rad(np.array([[20.0] * 3, [30.0, 40.0, 30.0], [200.0] * 3]))
    assert np.all(dense_peaks(r.trajectory) <= lim * (1 + 1e-9))
    assert r.verification.via_pose_error < 1e-9


def test_a_plan_that_breaks_a_limit_never_verifies():
    s = Scenario(START, GOAL, 4.0, 1.0, options=PlannerOptions(fk="exact"),
                 limits=Limits(max_jerk=0.01)).validate()
    ok, why, checks, _ = verify(s, s.trajectory())
    assert not ok and "limits.max_jerk" in why and not checks.limits["max_jerk"]["ok"]
    assert checks.limits["max_jerk"]["ratio"] == pytest.approx(
        dense_peaks(s.trajectory())[2].max() / 0.01, rel=1e-6)


@given(st.lists(st.floats(-1, 1), min_size=9, max_size=9), st.floats(0.5, 8))
def test_exact_peaks_of_any_trajectory_bound_dense_samples(v, duration):
    tr = JointTrajectory(v[:3], v[3:6], duration,
                         [Detour(0.2 * duration, 0.5 * duration, 1.0, v[6:9],
                                 scaling="absolute")])
    peaks, bounds = tr.peaks(), tr.peak_bounds()
    dense = np.stack([np.abs(tr.at(np.linspace(0, duration, 20001), k)).max(0)
                      for k in (1, 2, 3)])
    assert np.all(peaks >= dense * (1 - 1e-9) - 1e-12)
    assert np.all(peaks <= dense * (1 + 1e-4) + 1e-12)
    assert np.all(bounds >= peaks)


def test_time_scaling_keeps_the_path_and_scales_the_derivatives():
    tr = JointTrajectory(START, GOAL, 4.0, [Detour(1.0, 1.0, 10.0, [0.05, -0.05, 0.01])],
                         via=[[1.33, -0.1, -0.8]], via_times=[3.0])
    slow = tr.scaled(2.5)
    t = np.linspace(0, 4, 1001)
    np.testing.assert_allclose(slow.at(t * 2.5), tr.at(t), atol=1e-12)
    for k in (1, 2, 3):
        np.testing.assert_allclose(slow.at(t * 2.5, k), tr.at(t, k) / 2.5**k, atol=1e-9)


# ------------------------------------------------------------------ 2. joint ranges
def paper_with(extra_robot="", planner=""):
    text = PAPER.read_text().replace('fk = "neural"', 'fk = "exact"' + planner)
    return text.replace("working_mode = 0", "working_mode = 0\n" + extra_robot)


def test_start_goal_or_via_outside_the_range_is_one_line(tmp_path, capsys):
    from spmkit.cli import main

    p = tmp_path / "r.toml"
    p.write_text(paper_with("joint_min = -1.0\njoint_max = 1.0"))  # start's theta1 = 1.32
    with pytest.raises(ScenarioError, match=r"motion.start: joint 1 is 1.3206 rad, outside "
                                            r"its range \[-1, 1\]"):
        Scenario.from_file(p)
    assert main(["plan", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "outside its range" in err


def test_every_plan_keeps_every_joint_inside_its_range():
    free = plan(Scenario.from_dict(tomllib.loads(paper_with())))
    t = np.linspace(0, 4, 40001)
    th = free.trajectory.at(t)
    # a range that the detours of the free plan leave: beyond the ends' values, at the
    # joint and on the side where the free plan goes farthest past them
    ends = np.vstack([START, GOAL])
    over = np.stack([th.max(0) - ends.max(0), ends.min(0) - th.min(0)])  # (side, joint)
    side, j = np.unravel_index(np.argmax(over), over.shape)
    assert over[side, j] > 1e-3  # the premise: the free plan goes past its ends
    lo, hi = np.full(3, -3.0), np.full(3, 3.0)
    if side == 0:
        hi[j] = ends[:, j].max() + 0.3 * over[side, j]
    else:
        lo[j] = ends[:, j].min() - 0.3 * over[side, j]
    text = paper_with(f"joint_min = {lo.tolist()}\njoint_max = {hi.tolist()}")
    r = plan(Scenario.from_dict(tomllib.loads(text)))
    assert r.success, r.reason
    got = r.trajectory.at(t)
    assert np.all(got >= lo) and np.all(got <= hi)
    assert r.verification.constraints["joint_range"]["min_margin"] >= 0
    assert r.stats.min_joint_margin >= 0


def test_the_verification_refuses_a_joint_beyond_its_stop():
    s = Scenario(START, GOAL, 4.0, 1.0, options=PlannerOptions(fk="exact"),
                 joint_range=JointRange(-2.0, [2.0, 2.0, 2.0])).validate()
    tr = s.trajectory().with_detours([Detour(1.0, 1.0, 1.0, [0.0, 0.0, -1.0],
                                             scaling="absolute")])
    low = tr.at(np.linspace(0, 4, 40001))[:, 2].min()
    s2 = Scenario(START, GOAL, 4.0, 1.0, options=PlannerOptions(fk="exact"),
                  joint_range=JointRange(-2.0, 2.0) if low < -2.0 else
                  JointRange([-2.0, -2.0, low + 0.01], 2.0)).validate()
    ok, why, checks, _ = verify(s2, tr)
    assert not ok and "joint 3 range" in why


# ------------------------------------------------------------------ 3. leg interference
def _slerp(a, b, t):
    ang = np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b)
    return (np.sin((1 - t) * ang)[:, None] * a + np.sin(t * ang)[:, None] * b) / np.sin(ang)


@given(st.integers(0, 2**31 - 1))
def test_the_arc_distance_against_dense_points_on_both_arcs(seed):
    rng = np.random.default_rng(seed)
    a0, a1, b0, b1 = Rotation.random(4, random_state=rng).apply([0.0, 0.0, 1.0])
    r1, r2 = rng.uniform(0.5, 2.0, 2)
    t = np.linspace(0, 1, 1201)
    pa, pb = r1 * _slerp(a0, a1, t), r2 * _slerp(b0, b1, t)
    brute = np.linalg.norm(pa[:, None] - pb[None], axis=-1).min()
    g = arc_angle(a0, a1, b0, b1)
    exact = np.sqrt((r1 - r2) ** 2 + 4 * r1 * r2 * np.sin(g / 2) ** 2)
    assert exact <= brute + 1e-12  # a lower bound of every sampled pair
    assert brute - exact < 1e-2 * max(r1, r2)  # and reached between the samples


def test_the_arc_distance_at_hand_made_configurations():
    e = np.eye(3)
    # two crossing arcs on the unit sphere (the equator and a meridian): 0
    assert arc_angle(e[0], e[1], (e[0] + e[2]) / np.sqrt(2), (e[0] - e[2]) / np.sqrt(2)) == 0
    # parallel arcs 0.1 rad apart (the equator, and a small piece of the circle above it
    # at its middle's longitude): the angle between them is 0.1
    c, s = np.cos(0.1), np.sin(0.1)
    mid = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0])
    assert arc_angle(e[0], e[1], c * mid + s * e[2],
                     c * mid + s * e[2] + 1e-9 * np.cross(e[2], mid)) == pytest.approx(0.1)
    # touching tubes: leg 1's proximal link is the equator's quarter e1 -> e2, leg 2's a
    # meridian arc from latitude g (at longitude 45 deg) to the pole: g apart, on spheres of
    # radius 2; tubes of radius 2 sin(g/2) touch (interference distance 0), and the closest
    # points are the meridian's foot and its start
    g = 0.3
    body = LegBody(2.0, 3.0, 2.0 * np.sin(g / 2))
    u = np.stack([e[0], np.cos(g) * mid + np.sin(g) * e[2], -e[0]])
    w = np.stack([e[1], e[2], -e[1]])
    v = np.stack([-e[2], e[0], e[1]])
    d = body.pair_distances(u, v, w)
    k = LINK_PAIRS.index(((0, 0), (1, 0)))  # the two proximal links
    assert d[k] - 2 * body.link_radius == pytest.approx(0.0, abs=1e-12)
    assert arc_angle(u[0], w[0], u[1], w[1]) == pytest.approx(g, abs=1e-12)
    # and on spheres of radii 2 and 3 the distance is sqrt(1 + 24 sin^2(g/2)) (closed form)
    body2 = LegBody([2.0, 3.0, 2.0], 3.0, 0.0)
    assert body2.pair_distances(u, v, w)[k] == pytest.approx(
        np.sqrt(1.0 + 24.0 * np.sin(g / 2) ** 2), abs=1e-12)


def interference_scenario(link_radius=0.11, clearance=0.0):
    """A symmetric SPM with the Agile Eye's arcs, its six links on six spheres 0.2 apart
    and tubes of radius 0.11: a straight motion (found by a search of straight motions)
    makes two tubes of different legs overlap by 0.02 for 0.26 s."""
    text = (
        "[robot]\nmodel = \"spm\"\nalpha1 = 1.5707963267948966\nalpha2 = 1.5707963267948966\n"
        "beta = 0.9553166181245093\ngamma = 0.9553166181245093\n"
        "[robot.body]\nproximal_sphere = [0.6, 0.8, 1.0]\ndistal_sphere = [1.2, 1.4, 1.6]\n"
        f"link_radius = {link_radius}\nunit = \"m\"\n"
        "[motion]\nstart_pose = [-0.214, 0.433, -0.568]\ngoal_pose = [0.51, -0.577, 0.509]\n"
        "duration = 4.0\navoidance_duration = 1.0\n"
        f"[planner]\nfk = \"exact\"\ninterference_clearance = {clearance}\n")
    return Scenario.from_dict(tomllib.loads(text))


def test_a_plan_keeps_the_legs_apart_and_the_straight_path_does_not():
    s = interference_scenario(clearance=0.005)
    t = np.linspace(0, 4, 8001)
    base = s.robot.fk_path(s.trajectory().at(t), s.initial_pose)
    before = s.body.interference_distance(s.robot, base, 0)
    assert before.min() < 0  # the premise: the straight motion makes two tubes overlap
    r = plan(s)
    assert r.success, r.reason
    poses = s.robot.fk_path(r.trajectory.at(t), s.initial_pose)
    after = s.body.interference_distance(s.robot, poses, 0)
    assert after.min() >= 0.005
    assert r.stats.min_interference_distance >= 0.005
    assert r.baseline.min_interference_distance < 0
    assert r.verification.constraints["interference"]["certified_min_margin"] >= 0


def test_the_interference_bound_between_samples_holds():
    from spmkit.planner.constraints import InterferenceConstraint

    s = interference_scenario(link_radius=0.0)
    c = InterferenceConstraint(s)
    tr = s.trajectory()
    coarse = np.linspace(0, 4, 201)
    th = tr.at(coarse)
    poses = s.robot.fk_path(th, s.initial_pose)
    cols = np.arange(c.size)
    m = c.margins(th, poses, cols)
    lower = 0.5 * (m[:-1] + m[1:]) - c.slack(th, poses, coarse, m, cols, tr)
    fine = np.linspace(0, 4, 20001)
    fm = c.margins(tr.at(fine), s.robot.fk_path(tr.at(fine), s.initial_pose), cols)
    k = np.clip(np.searchsorted(coarse, fine, side="right") - 1, 0, len(coarse) - 2)
    assert np.all(fm >= lower[k] - 1e-12)  # the certified bound is below every fine sample


def test_a_robot_without_a_body_behaves_as_before():
    s = Scenario(START, GOAL, 4.0, 1.0, obstacles=(Ball((0.5, 0.5, 0.5), 0.01),),
                 options=PlannerOptions(fk="exact")).validate()
    r = plan(s)
    assert r.success and r.stats.min_interference_distance is None
    assert "interference" not in r.verification.constraints


def test_bad_body_and_range_tables_name_their_field(tmp_path):
    base = PAPER.read_text().replace('fk = "neural"', 'fk = "exact"')
    for table, message in (
            ("[robot.body]\ndistal_sphere = 1.0\n", "robot.body.proximal_sphere: is missing"),
            ("[robot.body]\nproximal_sphere = -1.0\ndistal_sphere = 1.0\n",
             "robot.body.proximal_sphere: must be > 0"),
            ("[robot.body]\nproximal_sphere = 1.0\ndistal_sphere = 1.0\nlink_radius = \"x\"\n",
             "robot.body.link_radius: must be a number"),
    ):
        p = tmp_path / "b.toml"
        p.write_text(base.replace("[motion]", table + "\n[motion]"))
        with pytest.raises(ScenarioError, match=message.replace(".", r"\.")):
            Scenario.from_file(p)
    p = tmp_path / "r.toml"
    p.write_text(base.replace("working_mode = 0", "working_mode = 0\njoint_min = 1.0\n"
                                                  "joint_max = -1.0"))
    with pytest.raises(ScenarioError, match="is not below the upper"):
        Scenario.from_file(p)


def test_the_python_api_gives_the_interference_distance_of_poses():
    r = SphericalParallelManipulator(90, 90, 54.7356, 54.7356, degrees=True)
    body = LegBody(1.0, 1.25, 0.01)
    e = np.random.default_rng(0).uniform(-0.5, 0.5, (50, 3))
    d, pair = body.interference_distance(r, e, 0, return_pair=True)
    u, v, w = r.leg_vectors(e, 0)
    brute = body.pair_distances(u, v, w).min(axis=1) - 0.02
    np.testing.assert_allclose(d, brute, atol=1e-15)
    assert d.shape == (50,) and pair.shape == (50,) and pair.max() < len(LINK_PAIRS)
