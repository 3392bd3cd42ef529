"""Motions through via poses: the C3 base, the planner on top of it, and every bad input."""

import json
import tomllib

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from spmkit import AgileEye, Scenario, plan
from spmkit.cli import main
from spmkit.errors import ScenarioError, TrajectoryError
from spmkit.planner import sqp
from spmkit.planner.scenario import Ball, PlannerOptions
from spmkit.trajectory import Detour, JointTrajectory
from spmkit.trajectory.profiles import normal_polynomials
from spmkit.trajectory.via import ViaProfile, _segment_coefficients

robot = AgileEye()
START_POSE, GOAL_POSE = [0.3, 0.1, -0.2], [-0.3, -0.1, 0.4]
VIA_POSES = [[0.35, -0.3, 0.25], [-0.2, 0.3, 0.1]]
START, GOAL = robot.ik(START_POSE), robot.ik(GOAL_POSE)
VIA = robot.ik(np.array(VIA_POSES))


def traj(**kw):
    return JointTrajectory(START, GOAL, 6.0, via=VIA, **kw)


# ------------------------------------------------------------------ the base motion
def test_without_via_points_it_is_eq_9_exactly():
    plain = JointTrajectory(START, GOAL, 4.0)
    t = np.linspace(-1, 5, 997)
    np.testing.assert_array_equal(JointTrajectory(START, GOAL, 4.0, via=[]).derivatives(t, 4),
                                  plain.derivatives(t, 4))
    # and the septic chain with no via point is the 4-5-6-7 polynomial itself
    s = normal_polynomials(t / 4.0, 3)
    ref = s[..., None] * ((GOAL - START) / 4.0 ** np.arange(4)[:, None, None])
    ref[0] += START
    np.testing.assert_allclose(ViaProfile([START, GOAL], [0.0, 4.0]).derivatives(t, 3), ref,
                               rtol=0, atol=1e-12)


def test_the_via_points_are_hit_at_their_times_without_stopping():
    tr = traj(via_times=[2.0, 4.5])
    np.testing.assert_allclose(tr.at(tr.via_times), VIA, rtol=0, atol=1e-9)
    assert np.linalg.norm(tr.at(tr.via_times, 1), axis=1).min() > 0.05
    for k in (1, 2, 3):  # at rest at both ends
        np.testing.assert_allclose(tr.at(np.array([0.0, 6.0]), k), 0.0, atol=1e-9)
    np.testing.assert_allclose(tr.at(np.array([-1.0, 0.0, 6.0, 7.0])),
                               [START, START, GOAL, GOAL], atol=1e-12)


def test_default_via_times_are_the_least_snap_allocation():
    from spmkit.trajectory.via import distance_via_times, snap_cost

    tr = traj()
    points = np.vstack([START, VIA, GOAL])
    h = np.diff(np.r_[0.0, tr.via_times, 6.0])
    cost, grad = snap_cost(points, h)
    # the gradient is exact (finite differences), and along the simplex (sum h fixed) it
    # vanishes at the chosen times: no other split of the 6 s has less snap
    fd = np.array([(snap_cost(points, h + e)[0] - snap_cost(points, h - e)[0]) / 2e-7
                   for e in 1e-7 * np.eye(len(h))])
    np.testing.assert_allclose(grad, fd, rtol=1e-5)
    tangent = grad - grad.mean()
    assert np.abs(tangent).max() < 1e-5 * np.abs(grad).max()
    by_distance = np.diff(np.r_[0.0, distance_via_times(points, 0.0, 6.0), 6.0])
    assert cost <= snap_cost(points, by_distance)[0]
    rng = np.random.default_rng(2)
    for _ in range(20):  # and it is the minimum among nearby allocations
        x = h * np.exp(rng.normal(0, 0.05, len(h)))
        assert cost <= snap_cost(points, x * 6.0 / x.sum())[0] * (1 + 1e-9)


def test_a_via_chain_does_not_overshoot_its_points():
    # modest via poses in a 40-degree box of a coaxial SPM: with distance-based times the
    # minimum-snap chain swung a joint to 351 deg (issue: trust round 3, item 15); the
    # least-snap allocation keeps every joint within 30 % of the points' range of it (a C3
    # chain passes a via point moving, so it goes a little beyond an extreme one)
    from spmkit import SphericalParallelManipulator
    from spmkit.trajectory.via import distance_via_times

    robot = SphericalParallelManipulator(60, 75, 70, 0, degrees=True)
    rng = np.random.default_rng(3)
    new, old_excess = [], []
    for _ in range(15):
        poses = np.deg2rad(rng.uniform(-20, 20, (5, 3)))
        poses[0] = 0.0
        points = robot.ik(poses, 0)
        points = points[0] + np.angle(np.exp(1j * (points - points[0])))  # the short way
        span = (points.max(0) - points.min(0)).max()

        def excess(tr, points=points):
            th = tr.at(np.linspace(0, 6, 3001))
            return max((th.max(0) - points.max(0)).max(), (points.min(0) - th.min(0)).max())

        tr = JointTrajectory(points[0], points[-1], 6.0, via=points[1:-1])
        new.append(excess(tr) / span)
        old = JointTrajectory(points[0], points[-1], 6.0, via=points[1:-1],
                              via_times=distance_via_times(points, 0.0, 6.0))
        old_excess.append(excess(old) / span)
    assert max(new) <= 0.3
    assert max(old_excess) > 0.9 and np.mean(new) < np.mean(old_excess) / 4


def test_the_base_is_c3_by_finite_differences_and_one_sided_limits():
    tr = traj(via_times=[1.5, 4.0])
    t = np.linspace(0.01, 5.99, 1500)
    h = 1e-5
    for k in range(4):  # derivative k+1 is the central difference of derivative k
        fd = (tr.at(t + h, k) - tr.at(t - h, k)) / (2 * h)
        np.testing.assert_allclose(fd, tr.at(t, k + 1), rtol=0,
                                   atol=1e-6 * max(1.0, np.abs(tr.at(t, k + 1)).max()))
    for tk in tr.via_times:  # one-sided limits agree at every junction, up to the jerk
        eps = 1e-9
        for k in range(4):
            left, right = tr.at(tk - eps, k), tr.at(tk + eps, k)
            bound = 2.2 * eps * np.abs(tr.at(np.array([tk - eps, tk + eps]), k + 1)).max()
            assert np.abs(left - right).max() <= bound + 1e-12


def _snap_cost(points, times, knot_derivatives, n=20001):
    """int |q''''|^2 dt by dense trapezoid sampling of the septic chain (independent)."""
    h = np.diff(times)
    c = _segment_coefficients(knot_derivatives[:-1], knot_derivatives[1:], h)
    total = 0.0
    s = np.linspace(0, 1, n)
    for i in range(len(h)):
        snap = sum(c[i, k] * (k * (k - 1) * (k - 2) * (k - 3)) * s[:, None] ** (k - 4)
                   for k in range(4, 8)) / h[i] ** 4
        total += np.trapezoid((snap ** 2).sum(axis=1), s) * h[i]
    return total


def test_the_via_derivatives_minimise_the_snap():
    tr = traj(via_times=[1.5, 4.0])
    prof = tr._profile
    best = _snap_cost(prof.points, prof.times, prof.knot_derivatives)
    rng = np.random.default_rng(0)
    for _ in range(20):
        d = prof.knot_derivatives.copy()
        d[1:-1, 1:] += rng.normal(scale=0.05, size=d[1:-1, 1:].shape)
        assert _snap_cost(prof.points, prof.times, d) > best
    # the optimum's signature: the snap itself is continuous at the via points
    for tk in tr.via_times:
        assert np.abs(tr.at(tk + 1e-9, 4) - tr.at(tk - 1e-9, 4)).max() < 1e-5


def test_exact_peaks_and_the_shortest_duration_for_limits(tmp_path):
    tr = traj(via_times=[1.5, 4.0])
    t = np.linspace(0, 6, 600_001)
    peaks = tr._profile.peaks()
    for k in (1, 2, 3):
        sampled = np.abs(tr.at(t, k)).max(axis=0)
        assert np.all(peaks[k - 1] >= sampled - 1e-12)
        np.testing.assert_allclose(peaks[k - 1], sampled, rtol=1e-6)
    p = tmp_path / "lim.toml"
    p.write_text(f"[motion]\nstart = {START.tolist()}\ngoal = {GOAL.tolist()}\n"
                 f"via = {VIA.tolist()}\navoidance_duration = 0.5\n"
                 "[limits]\nmax_velocity = 0.8\nmax_acceleration = 2.0\nmax_jerk = 10.0\n")
    s = Scenario.from_file(p)
    rep = s.trajectory().limits_report(0.8, 2.0, 10.0)
    ratios = np.concatenate(list(rep.ratios().values()))
    assert rep.within_limits and ratios.max() == pytest.approx(1.0, abs=1e-9)
    assert s.trajectory().speed_bound() >= np.linalg.norm(rep.peak_velocity) - 1e-12


def test_a_detour_window_may_not_contain_a_via_time():
    tr = traj(via_times=[2.0, 4.0])
    with pytest.raises(TrajectoryError, match="contains via point 0"):
        tr.with_detours([Detour(1.8, 0.5, 10.0, [0.05, 0, 0])])
    touching = tr.with_detours([Detour(1.0, 1.0, 10.0, [0.05, 0, 0]),
                                Detour(2.0, 1.0, 10.0, [0.0, 0.05, 0])])
    np.testing.assert_allclose(touching.at(touching.via_times), VIA, atol=1e-9)
    back = JointTrajectory.from_dict(json.loads(json.dumps(touching.to_dict())))
    np.testing.assert_array_equal(back.at(np.linspace(0, 6, 101)),
                                  touching.at(np.linspace(0, 6, 101)))


@given(st.floats(0.0, 6.0), st.floats(0.1, 3.0))
def test_placed_windows_never_contain_a_via_time(centre, length):
    tr = traj(via_times=[2.0, 4.0])
    try:
        t0, t_star = sqp.place_window(centre, length, tr)
    except ValueError:
        return
    assert not np.any((tr.via_times > t0 + 1e-9) & (tr.via_times < t0 + t_star - 1e-9))
    tr.with_detours([Detour(t0, t_star, 1.0)])  # and the trajectory accepts it


@pytest.mark.parametrize("kwargs, match", [
    ({"via": [[0.1, 0.2]]}, "shape"),
    ({"via": [[0.1, np.nan, 0.2]]}, "finite"),
    ({"via_times": [2.0]}, "one time per via point"),
    ({"via_times": [4.0, 2.0]}, r"via_times\[1\]"),
    ({"via_times": [0.0, 2.0]}, r"via_times\[0\]"),
    ({"via_times": [2.0, 6.0]}, r"via_times\[1\]"),
])
def test_bad_via_arguments_raise_trajectory_errors(kwargs, match):
    with pytest.raises(TrajectoryError, match=match):
        JointTrajectory(START, GOAL, 6.0, **({"via": VIA} | kwargs))


# ------------------------------------------------------------------ planning through via poses
def scan_scenario(**options):
    base = Scenario(START, GOAL, 6.0, 1.0, via=VIA).trajectory()
    t = np.linspace(0, 6, 601)
    poses = robot.fk_path(base.at(t), robot.fk(START)[0])
    between = [0.5 * (base.via_times[0] + base.via_times[1]), 0.5 * (base.via_times[1] + 6)]
    balls = tuple(Ball(tuple(poses[int(np.searchsorted(t, tb))]), 0.03, f"obstacle {k + 1}")
                  for k, tb in enumerate(between))
    return Scenario(START, GOAL, 6.0, 1.0, via=VIA, obstacles=balls,
                    options=PlannerOptions(fk="exact", min_kci=0.1, **options)).validate()


def test_a_scan_through_two_via_poses_around_two_obstacles_plans_verified():
    s = scan_scenario()
    res = plan(s)
    assert res.success, res.reason
    tr = res.trajectory
    assert len(tr.detours) >= 2 and res.verification.passed
    assert res.verification.via_error <= 1e-9
    np.testing.assert_allclose(tr.at(tr.via_times), VIA, rtol=0, atol=1e-9)
    for d in tr.detours:
        assert not np.any((tr.via_times > d.start_time + 1e-9) & (tr.via_times < d.end_time - 1e-9))
    # the via poses themselves, from the exact FK along the plan
    from spmkit.planner.result import via_points

    np.testing.assert_allclose(via_points(s, tr)["poses"], VIA_POSES, atol=1e-9)


def test_the_outputs_show_the_via_poses(tmp_path):
    p = tmp_path / "scan.toml"
    s = scan_scenario()
    doc = s.to_dict()
    lines = ["[motion]", f"start = {START.tolist()}", f"goal = {GOAL.tolist()}",
             "duration = 6.0", "avoidance_duration = 1.0", f"via_poses = {VIA_POSES}",
             '[planner]\nfk = "exact"\nmin_kci = 0.1']
    for b in doc["obstacles"]:
        lines.append(f"[[obstacles]]\ncenter = {list(map(float, b['center']))}\n"
                     f"radius = {b['radius']}")
    p.write_text("\n".join(lines) + "\n")
    assert main(["plan", str(p), "--out", str(tmp_path / "o")]) == 0
    plan_doc = json.loads((tmp_path / "o" / "plan.json").read_text())
    np.testing.assert_allclose(plan_doc["via"]["poses"], VIA_POSES, atol=1e-9)
    assert len(plan_doc["trajectory"]["via"]) == 2
    meta = json.loads((tmp_path / "o" / "trajectory.json").read_text())["metadata"]
    np.testing.assert_allclose(meta["via"]["times"], plan_doc["via"]["times"])
    html = (tmp_path / "o" / "report.html").read_text()
    assert '"via_pointer"' in html and "via poses (green)" in html
    data = json.loads(html.split("window.SPMKIT_DATA = ", 1)[1].split(";</script>", 1)[0])
    assert len(data["via_pointer"]) == 2 and len(data["via_time"]) == 2
    rows = np.loadtxt(tmp_path / "o" / "via_points.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 0], plan_doc["via"]["times"], rtol=1e-11)
    np.testing.assert_allclose(rows[:, 1:4], VIA, atol=1e-11)
    np.testing.assert_allclose(rows[:, 4:], VIA_POSES, atol=1e-9)
    import yaml

    text = (tmp_path / "o" / "trajectory_ros.yaml").read_text()
    assert text.startswith("# via point 0: t = ") and text.count("# via point") == 2
    assert len(yaml.safe_load(text)["points"]) > 100  # still the message


# ------------------------------------------------------------------ bad scenario files
BASE = (f"[motion]\nstart_pose = {START_POSE}\ngoal_pose = {GOAL_POSE}\n"
        "duration = 6.0\navoidance_duration = 1.0\n")


@pytest.mark.parametrize("extra, expected", [
    ("via_poses = [[1.5707963267948966, 0.4, 0.0]]", "motion.via_poses[0]: a leg is folded"),
    ("via_poses = [[0.1, 0.2]]", "motion.via_poses[0]: must be a list of 3 numbers, got 2"),
    ("via_poses = 3", "motion.via_poses: must be a list of [a, b, c] lists"),
    (f"via_poses = [{VIA_POSES[0]}, {VIA_POSES[0]}]", "motion.via_poses[1]: equals its neighbour"),
    (f"via_poses = [{START_POSE}]", "motion.via_poses[0]: equals its neighbour"),
    (f"via_poses = {VIA_POSES}\nvia_times = [4.0, 2.0]",
     "motion.via_times[1]: must be later than via_times[0] = 4 s, got 2"),
    (f"via_poses = {VIA_POSES}\nvia_times = [2.0, 6.0]",
     "motion.via_times[1]: must lie inside (0, 6) s (the motion), got 6"),
    (f"via_poses = {VIA_POSES}\nvia_times = [2.0]",
     "motion.via_times: must be a list of 2 times (one per via point), got 1"),
    ("via_times = [2.0]", "motion.via_times: given without via or via_poses"),
    (f"via_poses = {VIA_POSES}\nvia = {VIA.tolist()}", "motion.via: give via (joint angles) "
                                                       "or via_poses"),
    (f"via_poses = {VIA_POSES}\n[[obstacles]]\ncenter = {VIA_POSES[1]}\nradius = 0.05",
     "motion.via_poses[1]: the pose lies inside obstacles[0]"),
])
def test_every_via_mistake_names_its_field_and_index(tmp_path, extra, expected):
    p = tmp_path / "s.toml"
    text = BASE + extra + "\n"
    if "[[obstacles]]" in extra or "[planner]" in extra:
        head, tail = extra.split("\n", 1)
        text = BASE + head + "\n" + tail + "\n"
    p.write_text(text)
    with pytest.raises(ScenarioError) as err:
        Scenario.from_file(p)
    assert f"{p}: {expected}" in str(err.value)


def test_a_via_pose_below_min_kci_or_singular_is_refused(tmp_path):
    # start 0.68, goal 0.62, the via pose (1.2, 0.3, 0.2) 0.17: min_kci 0.3 refuses the via
    p = tmp_path / "s.toml"
    p.write_text(BASE + "via_poses = [[1.2, 0.3, 0.2]]\n[planner]\nmin_kci = 0.3\n")
    with pytest.raises(ScenarioError, match=r"s.toml: motion.via_poses\[0\]: KCI 0.1745 is "
                                            r"below planner.min_kci = 0.3"):
        Scenario.from_file(p)
    s = Scenario(START, GOAL, 6.0, 1.0, via=np.array([[np.pi / 2, 0.0, 0.0]]))  # a lock-up
    with pytest.raises(ScenarioError, match=r"motion.via\[0\]"):
        s.validate()


def test_via_times_with_limits_are_refused_and_the_cli_says_so_in_one_line(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(f"[motion]\nstart_pose = {START_POSE}\ngoal_pose = {GOAL_POSE}\n"
                 f"avoidance_duration = 1.0\nvia_poses = {VIA_POSES}\nvia_times = [1.0, 2.0]\n"
                 "[limits]\nmax_velocity = 1.0\nmax_acceleration = 2.0\nmax_jerk = 5.0\n")
    assert main(["plan", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "motion.via_times: give it with motion.duration" in err
    assert not (tmp_path / "o").exists()


def test_via_times_too_close_together_are_refused_with_the_speed():
    s = Scenario(START, GOAL, 6.0, 1.0, via=VIA, via_times=np.array([2.0, 2.0 + 1e-9]))
    with pytest.raises(ScenarioError, match=r"motion.via: the base motion would move the "
                                            r"joints at up to .* via times too close"):
        s.validate()


def test_too_many_via_points_are_refused(tmp_path):
    p = tmp_path / "s.toml"
    many = [[0.01 * k, 0.0, 0.0] for k in range(101)]
    p.write_text(BASE + f"via_poses = {many}\n")
    with pytest.raises(ScenarioError, match=r"motion.via_poses: 101 via points, more than the "
                                            r"limit of 100"):
        Scenario.from_file(p)


def test_a_start_pose_that_is_not_the_starts_pose_is_refused():
    s = Scenario(START, GOAL, 6.0, 1.0, start_pose=np.array(START_POSE) + 0.1)
    with pytest.raises(ScenarioError, match=r"motion.start_pose is [\d.]+ rad from every "
                                            r"assembly mode of motion.start"):
        s.validate()
    Scenario(START, GOAL, 6.0, 1.0, start_pose=np.array(START_POSE)).validate()


# ------------------------------------------------------------ careless and hostile input
# (each failed on the code before the fix it guards: the trust rounds' findings)
def test_coaxial_vias_turn_the_way_the_poses_go(tmp_path):
    text = ('units = "deg"\n[robot]\nmodel = "spm"\nalpha1 = 60\nalpha2 = 75\nbeta = 70\n'
            'gamma = 0\n[motion]\nstart_pose = [0, 0, 0]\nvia_poses = [[120, 0, 0]]\n'
            'goal_pose = [240, 0, 0]\nduration = 6.0\navoidance_duration = 1.0\n'
            '[planner]\nfk = "exact"\n')
    s = Scenario.from_dict(tomllib.loads(text))
    r = plan(s)
    assert r.success, r.reason
    t = np.linspace(0, 6, 6001)
    th = r.trajectory.at(t)
    # the common turn of the three coaxial joints (about the downward axis) goes one way
    # through 120 deg to 240 deg, never back through 0
    turn = np.rad2deg(th.mean(axis=1) - th[0].mean())
    assert np.all(np.diff(turn) <= 1e-9) and turn[-1] == pytest.approx(-240, abs=1e-6)
    # independently: the platform's yaw (exact FK, tracked) is unwrapped monotone to 240
    poses = s.robot.fk_path(th, s.initial_pose)
    yaw = np.rad2deg(np.unwrap(poses[:, 0]))
    assert yaw[-1] - yaw[0] == pytest.approx(240, abs=1e-3)
