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
    # and the report tables them, the command line prints them
    from spmkit.report.html import render_report

    page = render_report(doc, [])
    assert "Motion limits" in page and "max jerk" in page
    from spmkit.batch import result_row
    from spmkit.cli.plan import summary as _summary

    text = _summary([result_row(p, tmp_path, r)])
    ratio = r.verification.limits["max_velocity"]["ratio"]
    assert f"duration {r.trajectory.duration:.4g} s, peak / limit: velocity {ratio:.3f}" in text


def _suggested(reason):
    """The edits the refusal suggests: {"duration": x, "avoidance_duration": t} or
    {"duration": None} (leave it out)."""
    import re

    m = re.search(r"at motion\.duration = ([0-9.e+-]+) s(?: with motion\.avoidance_duration = "
                  r"([0-9.e+-]+) s)?", reason)
    if m:
        return {"duration": float(m[1])} | (
            {"avoidance_duration": float(m[2])} if m[2] else {})
    assert "without motion.duration the limits choose" in reason, reason
    return {"duration": None}


@pytest.mark.parametrize("limits, duration", [
    ("max_velocity = 0.5\nmax_acceleration = 0.4\nmax_jerk = 0.7", 9.17),
    ("max_velocity = 0.5\nmax_acceleration = 0.4\nmax_jerk = 0.7", 4.0),
    ("max_velocity = 0.3\nmax_acceleration = 1.0", 4.0),
    ("max_acceleration = [0.2, 0.5, 0.3]\nmax_jerk = 2.0", 6.0),
    ("max_jerk = [0.3, 0.1, 0.2]", 5.0)])
def test_a_refusal_suggests_only_a_duration_at_which_the_scenario_plans(tmp_path, limits,
                                                                       duration):
    # issue 32 item 3: the shortest duration was the failed plan slowed down; planning at it
    # found other detours and failed (9.17 -> 12.18 -> 32.9 s -> no detour).  The suggestion
    # is rounded up and planned again before it is made
    text = PAPER.read_text().replace("duration = 4.0", f"duration = {duration}")
    text += f"\n[limits]\n{limits}\n"
    p = tmp_path / "hard.toml"
    p.write_text(text)
    r = plan(Scenario.from_file(p))
    assert not r.success
    assert "slowed down, it keeps the limits from" in r.reason
    shortest = float(r.reason.split("keeps the limits from ")[1].split(" s")[0])
    # rounded up: the failed plan slowed to it keeps every limit (dense, independent)
    lim = Scenario.from_file(p).limits
    slow = r.trajectory.scaled(shortest / r.trajectory.duration)
    for k, (_, order, value) in enumerate(lim.items()):
        assert np.all(dense_peaks(slow)[order - 1] <= value * (1 + 1e-9)), k
    edit = _suggested(r.reason)
    if edit["duration"] is None:
        text = text.replace(f"duration = {duration}\n", "")
    else:
        text = text.replace(f"duration = {duration}", f"duration = {edit['duration']!r}")
        if "avoidance_duration" in edit:
            text = text.replace("avoidance_duration = 1.0",
                                f"avoidance_duration = {edit['avoidance_duration']!r}")
    p.write_text(text)
    r2 = plan(Scenario.from_file(p))
    assert r2.success, r2.reason
    peaks = dense_peaks(r2.trajectory)
    for _, order, value in lim.items():
        assert np.all(peaks[order - 1] <= value * (1 + 1e-6))


def _inside_times(result, ball_index, n=40_001):
    """The times (s) at which the straight path, on the plan's final clock, is inside
    ball ``ball_index`` (independent: dense samples, the robot's own tracked FK)."""
    from spmkit.metrics import center_distances

    s = result.scenario
    base = result.trajectory.with_detours([])
    t = np.linspace(base.t0, base.end_time, n)
    poses = s.robot.fk_path(base.at(t), s.initial_pose)
    b = s.balls[ball_index]
    d = center_distances(poses, np.array([b.center]), s.options.distance)[:, 0]
    return t[d < b.radius + s.options.clearance]


def test_with_the_duration_from_the_limits_conflicts_are_on_the_final_clock(tmp_path):
    # issue 32 item 8: the windows were rescaled to the final duration, but "avoids ...
    # during [a, b] s" and initial_conflicts were not (conflict reported at [0.270, 0.320]
    # s, the straight path at the final duration inside the obstacle during [0.742, 0.920])
    p = tmp_path / "fast.toml"
    p.write_text(PAPER.read_text().replace("duration = 4.0\n", "").replace(
        "avoidance_duration = 1.0", "avoidance_duration = 0.2")
        + "\n[limits]\nmax_velocity = 4.0\nmax_acceleration = 10.0\nmax_jerk = 60.0\n")
    s = Scenario.from_file(p)
    r = plan(s)
    assert r.success, r.reason
    assert r.trajectory.duration > 1.01 * s.duration  # slowed down after planning
    import re

    spans = [(m[1], float(m[2]), float(m[3])) for m in (
        re.match(r"(.*) during \[([0-9.]+), ([0-9.]+)\] s", c) for c in r.initial_conflicts)
        if m]
    assert spans
    labels = [s.ball_label(k) for k in range(len(s.balls))]
    for what, a, b in spans:
        if what not in labels:
            continue
        inside = _inside_times(r, labels.index(what))
        assert len(inside)
        step = 1.0 / s.planning_rate * r.trajectory.duration / s.duration
        assert abs(inside[0] - a) < 2 * step and abs(inside[-1] - b) < 2 * step, (what, a, b)
    for d in r.detours:  # each detour's window holds (or meets) what it avoids
        a, b = (float(x) for x in re.search(r"\[([0-9.]+), ([0-9.]+)\] s", d.conflict).groups())
        assert d.start_time - 1e-3 <= b and a <= d.start_time + d.duration + 1e-3


@pytest.mark.parametrize("limits", [
    "max_torque = 0.45", "max_velocity = 4.0\nmax_acceleration = 40.0\nmax_jerk = 1000.0"])
def test_limits_faster_than_the_avoidance_duration_plan(tmp_path, limits):
    # issue 32 item 11: the limit-derived duration shorter than avoidance_duration was
    # refused naming motion.duration (which the user never wrote); now the motion lasts
    # avoidance_duration (and says so), or, without avoidance_duration, T* = T / 4
    text = (ROOT / "examples" / "paper_dynamics.toml").read_text().replace(
        "duration = 4.0\n", "") + f"\n[limits]\n{limits}\n"
    p = tmp_path / "fast.toml"
    p.write_text(text)
    s = Scenario.from_file(p)
    r = plan(s)
    assert r.success, r.reason
    assert s.duration == pytest.approx(1.0) and r.trajectory.duration >= 1.0
    assert any("avoidance_duration" in n for n in r.notes)
    p.write_text(text.replace("avoidance_duration = 1.0\n", ""))
    s2 = Scenario.from_file(p)
    assert s2.duration < 1.0 and s2.avoidance_duration == pytest.approx(s2.duration / 4)
    r2 = plan(s2)
    assert r2.success, r2.reason
    assert r2.scenario.avoidance_duration == pytest.approx(r2.trajectory.duration / 4)
    assert r2.trajectory.duration < r.trajectory.duration
    lim = s2.limits
    if lim.max_torque is None:
        peaks = dense_peaks(r2.trajectory)
        for _, order, value in lim.items():
            assert np.all(peaks[order - 1] <= value * (1 + 1e-6))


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
    # issue 32 item 16: a degrees file's messages are in degrees (radius = 9 said 0.1571)
    deg = ('units = "deg"\n[robot]\nmodel = "agile-eye"\njoint_min = -50\njoint_max = 50\n'
           "[motion]\nstart = [60, 0, 0]\ngoal = [10, 10, 10]\nduration = 4\n")
    with pytest.raises(ScenarioError, match=r"joint 1 is 60 deg, outside its range \[-50, 50\] "
                                            r"deg"):
        Scenario.from_dict(tomllib.loads(deg))
    e = AgileEye().fk(np.radians([10, 10, 10]))[0]
    ball = f"[[obstacles]]\ncenter = {np.degrees(e).tolist()}\nradius = 9\n"
    with pytest.raises(ScenarioError, match=r"distance [0-9.e-]+ < radius 9 deg\)"):
        Scenario.from_dict(tomllib.loads(deg.replace("start = [60", "start = [40") + ball))


@pytest.mark.parametrize("model", ["agile-eye", "spm"])
def test_poses_take_the_turn_inside_a_range_that_crosses_pi(model):
    # issue 32 item 12: "joint 1 is -2.848 rad, outside [3.136, 3.936]" although -2.848 +
    # 2 pi = 3.435 is inside: the start, via and goal poses take the turn in the range
    robot_table = ('model = "spm"\nalpha1 = 60\nalpha2 = 75\nbeta = 70\ngamma = 0\n'
                   if model == "spm" else 'model = "agile-eye"\n')
    robot = (AgileEye() if model == "agile-eye"
             else SphericalParallelManipulator(60, 75, 70, 0, degrees=True))
    rng = np.random.default_rng(4)
    e = rng.uniform([-np.pi, -0.6, -0.6], [np.pi, 0.6, 0.6], (20000, 3))
    q = robot.ik(e, 1, on_invalid="nan")  # (leg 1 on its other branch)
    near_pi = (q[:, 0] > -3.1) & (q[:, 0] < -2.8)
    near_pi &= robot.kci(e, 1, on_invalid="nan") > 0.2
    k = np.flatnonzero(near_pi)
    k = k[np.abs(e[k] - e[k[0]]).max(axis=1) < 0.3]
    assert len(k) >= 3
    start, via, goal = e[k[0]], e[k[len(k) // 2]], e[k[-1]]
    text = (f'units = "deg"\n[robot]\n{robot_table}working_mode = 1\n'
            f"joint_min = [{np.rad2deg(q[k[:3], 0].min()) + 360 - 5}, -180, -180]\n"
            f"joint_max = [{np.rad2deg(q[k[:3], 0].max()) + 360 + 5}, 180, 180]\n"
            f"[motion]\nstart_pose = {np.rad2deg(start).tolist()}\n"
            f"via_poses = [{np.rad2deg(via).tolist()}]\n"
            f"goal_pose = {np.rad2deg(goal).tolist()}\nduration = 4.0\n"
            '[planner]\nfk = "exact"\n')
    s = Scenario.from_dict(tomllib.loads(text))
    for joints, pose in ((s.start, start), (s.via[0], via), (s.goal, goal)):
        assert s.joint_range.margins(joints).min() >= 0  # inside (over +-pi)
        # independently: the same pose (the IK's angle plus whole turns)
        np.testing.assert_allclose(np.cos(joints), np.cos(robot.ik(pose, 1)), atol=1e-12)
        np.testing.assert_allclose(np.sin(joints), np.sin(robot.ik(pose, 1)), atol=1e-12)
    assert s.start[0] > np.pi
    r = plan(s)
    assert r.success, r.reason
    theta = r.trajectory.at(np.linspace(0, r.trajectory.duration, 2001))
    assert s.joint_range.margins(theta).min() >= 0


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
    assert checks.constraints["joint_range"]["min_margin"] < 0 and not checks.passed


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


def _interference_text(link_radius, clearance, start="[-0.214, 0.433, -0.568]",
                       goal="[0.51, -0.577, 0.509]"):
    return (
        "[robot]\nmodel = \"spm\"\nalpha1 = 1.5707963267948966\nalpha2 = 1.5707963267948966\n"
        "beta = 0.9553166181245093\ngamma = 0.9553166181245093\n"
        "[robot.body]\nproximal_sphere = [0.6, 0.8, 1.0]\ndistal_sphere = [1.2, 1.4, 1.6]\n"
        f"link_radius = {link_radius}\nunit = \"m\"\n"
        f"[motion]\nstart_pose = {start}\ngoal_pose = {goal}\n"
        "duration = 4.0\navoidance_duration = 1.0\n"
        f"[planner]\nfk = \"exact\"\ninterference_clearance = {clearance}\n")


def interference_scenario(link_radius=0.11, clearance=0.0, **poses):
    """A symmetric SPM with the Agile Eye's arcs, its six links on six spheres 0.2 apart
    and tubes of radius 0.11: the default straight motion (found by a search of straight
    motions) makes the projections of two distal links cross, so their tubes overlap by
    0.02 for 0.26 s."""
    return Scenario.from_dict(tomllib.loads(_interference_text(link_radius, clearance,
                                                               **poses)))


def _graze_scenario(start, goal, clearance):
    text = _interference_text(0.11, clearance).replace(
        'start_pose = [-0.214, 0.433, -0.568]\ngoal_pose = [0.51, -0.577, 0.509]',
        f"start = {start}\ngoal = {goal}")
    return Scenario.from_dict(tomllib.loads(text))


# straight motions whose closest approach of two links is inside the motion, not at an
# end, and not where the centre lines' projections cross (a crossing of tubes thicker
# than their spheres' gap cannot be undone by a detour): found by a search of motions
# tangent to the level sets of a pair's distance; the clearance is 6 mm above it
GRAZES = [([0.9314, 1.3514, 1.8613], [1.0575, 1.0467, 1.1324], 0.1769),
          ([1.2716, 1.5013, 0.9893], [1.027, 1.6011, 1.7444], 0.2737)]


@pytest.mark.parametrize(("start", "goal", "clearance"), GRAZES)
def test_a_plan_keeps_the_legs_apart_and_the_straight_path_does_not(start, goal, clearance):
    s = _graze_scenario(start, goal, clearance)
    t = np.linspace(0, 4, 8001)
    base = s.robot.fk_path(s.trajectory().at(t), s.initial_pose)
    before = s.body.interference_distance(s.robot, base, 0)
    assert before.min() < clearance - 0.005  # the premise: the straight motion comes closer
    assert min(before[0], before[-1]) > clearance  # ... inside the motion
    r = plan(s)
    assert r.success, r.reason
    poses = s.robot.fk_path(r.trajectory.at(t), s.initial_pose)
    after = s.body.interference_distance(s.robot, poses, 0)
    assert after.min() >= clearance - 1e-9
    assert r.stats.min_interference_distance >= clearance - 1e-9
    assert r.baseline.min_interference_distance < clearance
    assert r.verification.constraints["interference"]["certified_min_margin"] >= 0
    # issue 32 item 14: the sampled minimum may lie above the true one; the certified
    # bound may not (dense independent samples here)
    dense = np.linspace(0, r.trajectory.duration, 40001)
    true = s.body.interference_distance(
        s.robot, s.robot.fk_path(r.trajectory.at(dense), s.initial_pose), 0).min()
    assert clearance - 1e-9 <= r.stats.certified_min_interference_distance <= true + 1e-12
    assert r.stats.certified_min_interference_distance <= r.stats.min_interference_distance


def test_tubes_that_must_cross_give_no_plan_and_name_the_links():
    # the default motion makes the projections of two distal links cross while their tubes
    # (2 x 0.11) are thicker than their spheres' gap (0.2): no detour can undo that
    from dataclasses import replace

    s = replace(interference_scenario(clearance=0.005), avoidance_duration=0.4).with_options(
        amplitudes=(10.0, 100.0), max_backtracks=0)
    r = plan(s)
    assert not r.success and "leg 2 distal / leg 3 distal" in r.reason


def test_the_interference_bound_between_samples_holds():
    from spmkit.planner.constraints import InterferenceConstraint

    s = interference_scenario(link_radius=0.0)
    c = InterferenceConstraint(s)
    tr = s.trajectory()
    coarse = np.linspace(0, 4, 201)
    th = tr.at(coarse)
    poses = s.robot.fk_path(th, s.initial_pose)
    cols = np.arange(c.size)
    m = c.path_margins(th, poses, cols)
    lower = 0.5 * (m[:-1] + m[1:]) - c.slack(th, poses, coarse, m, cols, tr)
    fine = np.linspace(0, 4, 20001)
    fm = c.path_margins(tr.at(fine), s.robot.fk_path(tr.at(fine), s.initial_pose), cols)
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


# ------------------------------------------------------------------ 4. the atlas and the report
def test_the_atlas_maps_ranges_and_interference_as_uniform_rotations_count_them():
    # two integrations of the same Haar measure: the cos(theta)-weighted Euler grid and
    # uniform random rotations (standard error < 0.004 at 16384 samples)
    from spmkit.atlas import workspace_map

    s = interference_scenario(link_radius=0.11)
    rng_range = JointRange(-1.2, [1.0, 1.5, 2.0])
    m = workspace_map(s.robot, 0, 41, joint_range=rng_range, body=s.body).summary()
    e = Rotation.random(16384, random_state=np.random.default_rng(11)).as_euler("ZYX")
    th = s.robot.ik(e, 0, on_invalid="nan")
    reach = np.isfinite(th).all(axis=1)
    inside = reach & ((th >= rng_range.lower) & (th <= rng_range.upper)).all(axis=1)
    free = np.zeros(len(e), bool)
    u, v, w = s.robot.leg_vectors(e[reach], 0)
    free[reach] = s.body.pair_distances(u, v, w).min(axis=1) >= 2 * 0.11
    kci = np.nan_to_num(s.robot.kci(e, 0, on_invalid="nan"))
    assert 0.05 < free.mean() < 0.95 and 0.01 < inside.mean() < 0.95  # the premise
    assert abs(m["in_range_fraction"] - inside.mean()) < 0.02
    assert abs(m["interference_free_fraction"] - free.mean()) < 0.02
    assert abs(m["usable_fraction"] - np.mean(inside & free & (kci >= 0.05))) < 0.02
    assert "usable_fraction" not in workspace_map(s.robot, 0, 5).summary()


def test_the_atlas_command_maps_the_robot_files_body_and_ranges(tmp_path, capsys):
    from spmkit.cli import main

    p = tmp_path / "robot.toml"
    p.write_text(_interference_text(0.11, 0.0).replace(
        "beta = ", "joint_min = -1.2\njoint_max = 2.5\nbeta = "))
    out = tmp_path / "atlas"
    assert main(["atlas", str(p), "--out", str(out), "--points", "9", "--pairs", "0",
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)["workspace"]
    assert 0 < summary["interference_free_fraction"] < 1
    assert 0 < summary["in_range_fraction"] < 1
    with np.load(out / "workspace_map.npz") as z:
        assert z["interference"].shape == z["in_range"].shape == (9, 9, 9)
        assert np.isnan(z["interference"][~z["reachable"]]).all()


def test_the_sweep_counts_the_interference_free_and_in_range_rotations():
    from spmkit.atlas import _uniform_rotations, geometry_sweep

    s = interference_scenario(link_radius=0.11)
    rng_range = JointRange(-1.2, [1.0, 1.5, 2.0])
    g = np.array([[np.pi / 2, np.pi / 2, 0.9553166181245093, 0.9553166181245093],
                  [1.4, 1.7, 0.9, 1.0], [0.0, 1.4, 0.7, 0.9]])
    out = geometry_sweep(g, samples=512, seed=4, joint_range=rng_range, body=s.body)
    e = _uniform_rotations(512, 4)
    for i in range(2):  # a direct count, pose by pose, with the robot of each row
        robot = SphericalParallelManipulator(*g[i])
        th = robot.ik(e, 0, on_invalid="nan")
        ok = np.isfinite(th).all(axis=1)
        u, v, w = robot.leg_vectors(e[ok], 0)
        free = s.body.pair_distances(u, v, w).min(axis=1) >= 0.22
        assert out.interference_free_fraction[i] == free.sum() / 512
        assert out.in_range_fraction[i] == rng_range.contains(th[ok]).sum() / 512
    assert not out.valid[2] and np.isnan(out.interference_free_fraction[2])
    assert "interference_free_fraction" in out.rows()[0]
    assert geometry_sweep(g[:1], samples=64).interference_free_fraction is None


def test_no_plan_within_limits_beats_ruckigs_time_optimal_motion():
    # ruckig's time-optimal rest-to-rest duration is a lower bound of every motion within
    # the same limits: a shorter plan would break one
    ruckig = pytest.importorskip("ruckig")
    rng = np.random.default_rng(8)
    done = 0
    while done < 5:
        start, goal = rng.uniform(-0.8, 0.8, (2, 3))
        v, a, j = rng.uniform(0.5, 3.0, 3), rng.uniform(1.0, 10.0, 3), rng.uniform(5.0, 50.0, 3)
        try:
            s = Scenario.from_dict({
                "motion": {"start": start.tolist(), "goal": goal.tolist(),
                           "avoidance_duration": 0.5},
                "limits": {"max_velocity": v.tolist(), "max_acceleration": a.tolist(),
                           "max_jerk": j.tolist()}, "planner": {"fk": "exact"}})
        except ScenarioError:
            continue
        r = plan(s)
        if not r.success:
            continue
        otg, inp, out = ruckig.Ruckig(3), ruckig.InputParameter(3), ruckig.Trajectory(3)
        inp.current_position, inp.target_position = start.tolist(), goal.tolist()
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = v.tolist(), a.tolist(), j.tolist()
        assert otg.calculate(inp, out) == ruckig.Result.Working
        assert r.trajectory.duration >= out.duration * (1 - 1e-9)
        peaks = dense_peaks(r.trajectory, 20_001)
        assert np.all(peaks <= np.stack([v, a, j]) * (1 + 1e-6))
        done += 1


def test_the_viewer_shows_the_joint_margin_of_the_continuous_joint_angles():
    # a coaxial SPM turning 4 rad: its joints pass pi, where an angle from the pose (IK,
    # wrapped) would leave the range [-1, 5] while the joint itself never does
    from spmkit.planner.result import report_paths
    from spmkit.report.viewer import viewer_data

    s = Scenario.from_dict({
        "robot": {"model": "spm", "alpha1": 1.0471975511965976, "alpha2": 1.3089969389957472,
                  "beta": 1.2217304763960306, "gamma": 0.0, "joint_min": -1.0,
                  "joint_max": 5.0},
        "motion": {"start": [0.1, 0.2, 0.3], "goal": [4.1, 4.2, 4.3], "duration": 5.0,
                   "avoidance_duration": 1.0}, "planner": {"fk": "exact"}})
    r = plan(s)
    assert r.success, r.reason
    st, _ = report_paths(r)
    joints = viewer_data(r)["joints"]
    theta = r.trajectory.at(st.times)  # the motion's own joints, independently sampled
    expected = np.minimum(theta + 1.0, 5.0 - theta).min(axis=1)
    np.testing.assert_allclose(joints["margin"], expected, atol=1e-6)
    assert min(joints["margin"]) >= 0 and theta.max() > np.pi


@pytest.mark.parametrize("robot", [AgileEye(),
                                   SphericalParallelManipulator(60, 80, 40, 50, degrees=True)],
                         ids=["agile-eye", "general"])
def test_the_compiled_link_distances_are_the_numpy_twins(robot):
    # the compiled rows (used wherever numba compiles) against the vectorised numpy path,
    # and NaN where a pose has no IK
    from spmkit.robots import body as bodies

    rng = np.random.default_rng(4)
    e = rng.uniform(-1.2, 1.2, (4000, 3))
    u, v, w = robot.leg_vectors(e, 0, on_invalid="nan")
    w = w.copy()
    w[:5, 1, 2] = np.nan  # (as where a pose has no IK)
    fast, ref = bodies._pairs_chord2(u, v, w), bodies._pairs_chord2_numpy(u, v, w)
    assert np.array_equal(np.isnan(fast), np.isnan(ref)) and np.isnan(ref[:5]).any(axis=1).all()
    ok = np.isfinite(ref)
    assert np.abs(fast - ref)[ok].max() <= 1e-14
    _, v2, w2 = robot.leg_vectors(e + rng.normal(0, 0.02, e.shape), 0, on_invalid="nan")
    good = np.isfinite(w).all(axis=(1, 2)) & np.isfinite(w2).all(axis=(1, 2))
    fast = bodies._distal_rotations(w[good], v[good], w2[good], v2[good])
    ref = bodies._distal_rotations_numpy(w[good], v[good], w2[good], v2[good])
    assert np.abs(fast - ref).max() <= 1e-7  # (arccos near 0: the rounding of the trace)
    assert np.abs(np.cos(fast) - np.cos(ref)).max() <= 1e-14
