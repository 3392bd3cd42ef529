"""spmkit.constraints: the public protocol, its built-ins (tilt and torsion, disk separation),
and user constraints honoured by the planner and the tracker, each checked independently
(dense samples of the final motion, scipy's rotations, the protocol's own definitions)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import spmkit
from spmkit import AgileEye, Scenario, SphericalParallelManipulator, plan
from spmkit.constraints import Constraint, DiskSeparation, TiltTorsion, margins_of
from spmkit.errors import InvalidInputError, ScenarioError
from spmkit.rotations import euler_to_matrix, tilt_torsion

PAPER = "examples/paper_scenario.toml"


class KeepAway(Constraint):
    """The platform's x axis at least ``angle`` from a direction (one column)."""

    name = "keep away"
    unit = "rad"
    rotation_lipschitz = 1.0

    def __init__(self, direction, angle):
        self.d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
        self.a = float(angle)

    def margins(self, joints, rotations):
        return np.arccos(np.clip(rotations[:, :, 0] @ self.d, -1, 1)) - self.a


class JointBox(Constraint):
    """Every joint inside a box, and their sum below a bound (4 columns, joints only)."""

    name = "joint box"
    unit = "rad"
    joint_lipschitz = 3.0  # (the sum moves by up to 3 x the largest joint change)

    def __init__(self, lo, hi, total):
        self.lo, self.hi, self.total = np.asarray(lo), np.asarray(hi), float(total)

    def margins(self, joints, rotations):
        return np.column_stack([np.minimum(joints - self.lo, self.hi - joints),
                                self.total - joints.sum(axis=1)])


def _dense(result, n=20001):
    """Joints, poses and rotations of n samples of a plan (independent: the robot's
    own tracked FK)."""
    s = result.scenario
    t = np.linspace(0, result.trajectory.duration, n)
    q = result.trajectory.at(t)
    poses = s.robot.fk_path(q, s.initial_pose)
    return q, poses, euler_to_matrix(poses)


# ------------------------------------------------------------------- the protocol
def test_bad_constraints_are_typed_errors():
    class NoName(Constraint):
        def margins(self, joints, rotations):
            return np.zeros(len(joints))

    class Wrong(KeepAway):
        def margins(self, joints, rotations):
            return np.zeros((len(joints) + 1,))

    s = Scenario.from_file(PAPER)
    for bad, what in ((object(), "not a spmkit.constraints.Constraint"), (NoName(), "name"),
                      (KeepAway([1, 0, 0], 0.1), None)):
        if what is None:
            bad.rotation_lipschitz = float("nan")
            what = "rotation_lipschitz"
        with pytest.raises(ScenarioError, match=what):
            plan(s, constraints=[bad])
    with pytest.raises(ScenarioError, match="taken"):
        plan(s, constraints=[KeepAway([1, 0, 0], 0.1), KeepAway([0, 1, 0], 0.1)])
    with pytest.raises(InvalidInputError, match=r"keep away.*shape"):
        margins_of(Wrong([1, 0, 0], 0.1), np.zeros((4, 3)), np.tile(np.eye(3), (4, 1, 1)))
    with pytest.raises(ScenarioError, match="must be a list"):
        plan(s, constraints=KeepAway([1, 0, 0], 0.1))
    # NaN margins and unknown configurations count as broken
    class Nan(KeepAway):
        def margins(self, joints, rotations):
            return np.full(len(joints), np.nan)

    rots = np.tile(np.eye(3), (3, 1, 1))
    rots[1] = np.nan
    assert (margins_of(Nan([1, 0, 0], 0), np.zeros((3, 3)), rots) == -np.inf).all()
    assert margins_of(KeepAway([0, 1, 0], 0), np.zeros((3, 3)), rots)[1, 0] == -np.inf


@pytest.mark.parametrize("seed", range(3))
def test_the_default_bound_holds_between_samples(seed):
    # between two rotations a path of rotation length <= ARC x chord, joints moving
    # <= joint step: the bound is below every dense sample of the path (a slerp here,
    # with a wobble, so its length is up to ARC x the chord)
    rng = np.random.default_rng(seed)
    c = KeepAway(rng.normal(size=3), 0.3)
    a, b = Rotation.random(2, random_state=seed)
    t = np.linspace(0, 1, 2001)
    wobble = Rotation.from_rotvec(np.outer(np.sin(np.pi * t), rng.normal(size=3))
                                  * 0.4 * (a.inv() * b).magnitude())
    path = Rotation.concatenate([a, b])
    slerp = __import__("scipy.spatial.transform", fromlist=["Slerp"]).Slerp([0, 1], path)
    rots = (slerp(t) * wobble).as_matrix()
    length = np.sum(Rotation.from_matrix(rots[1:]).inv().__mul__(
        Rotation.from_matrix(rots[:-1])).magnitude())
    ends = np.stack([rots[0], rots[-1]])
    m = margins_of(c, np.zeros((2, 3)), ends)
    low = c.bound(np.zeros((2, 3)), ends, m, np.array([length]), np.zeros(1))
    dense = margins_of(c, np.zeros((len(t), 3)), rots)
    assert low[0, 0] <= dense.min() + 1e-12


# ------------------------------------------------------------------- tilt and torsion
@pytest.mark.parametrize("axis", [[0, 0, 1], [1, 1, 1], [0.3, -0.5, 0.8]])
def test_tilt_and_torsion_are_bonevs(axis):
    # R = Rs(phi) Ra(theta) Rs(sigma - phi), built here with scipy in a frame whose z is s
    rng = np.random.default_rng(1)
    s = np.asarray(axis, float) / np.linalg.norm(axis)
    frame = Rotation.align_vectors([s], [[0, 0, 1]])[0].as_matrix()  # frame @ z = s
    phi, th, sg = (rng.uniform(-np.pi, np.pi, 400), rng.uniform(0, 0.99 * np.pi, 400),
                   rng.uniform(-np.pi, np.pi, 400))
    local = Rotation.from_euler("ZYZ", np.stack([phi, th, sg - phi], 1)).as_matrix()
    rots = frame @ local @ frame.T
    out = tilt_torsion(rots, s)
    np.testing.assert_allclose(out[:, 1], th, atol=1e-12)  # frame-independent
    # the tilt is the angle of R s from s; the torsion the twist about s (frame-independent)
    np.testing.assert_allclose(np.arccos(np.clip(np.einsum("nij,j,i->n", rots, s, s), -1, 1)),
                               th, atol=1e-7)
    twist = np.angle(np.exp(1j * (out[:, 2] - sg)))
    assert np.abs(twist).max() < 1e-9


def test_the_tilt_and_torsion_bound_holds_near_a_large_tilt():
    c = TiltTorsion(math.radians(150), (-2.5, 2.5), axis=[0, 0, 1])
    rng = np.random.default_rng(3)
    for _ in range(40):
        a = Rotation.from_euler("ZYZ", [rng.uniform(-3, 3), rng.uniform(2.0, 2.6),
                                        rng.uniform(-3, 3)])
        b = a * Rotation.from_rotvec(rng.normal(size=3) * 0.05)
        t = np.linspace(0, 1, 501)
        rots = (a * Rotation.from_rotvec(np.outer(t, (a.inv() * b).as_rotvec()))).as_matrix()
        ends = rots[[0, -1]]
        m = margins_of(c, np.zeros((2, 3)), ends)
        step = np.array([(a.inv() * b).magnitude()])
        low = c.bound(np.zeros((2, 3)), ends, m, step, np.zeros(1))
        dense = margins_of(c, np.zeros((len(t), 3)), rots)
        assert (low[0] <= dense.min(axis=0) + 1e-12).all()


def test_tilt_and_torsion_take_the_robots_axis():
    assert np.allclose(TiltTorsion(0.5).for_robot(AgileEye()).axis, np.ones(3) / np.sqrt(3))
    spm = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    assert np.allclose(TiltTorsion(0.5).for_robot(spm).axis, [0, 0, 1])
    for bad in (0.0, 4.0, True):
        with pytest.raises(InvalidInputError, match="tilt"):
            TiltTorsion(bad)
    with pytest.raises(InvalidInputError, match="torsion"):
        TiltTorsion(0.5, (1.0, -1.0))


def test_a_workspace_table_plans_and_tracks_inside_the_tilt(tmp_path):
    text = open(PAPER).read().replace('fk = "neural"', 'fk = "exact"')
    start = Scenario.from_dict(__import__("tomllib").loads(text))
    tilts = [tilt_torsion(euler_to_matrix(start.initial_pose), AgileEye().symmetry_axis)[1]]
    p = tmp_path / "w.toml"
    limit = math.degrees(max(tilts)) + 25
    p.write_text(text + f"\n[workspace]\ntilt = {math.radians(limit)}\n")
    s = Scenario.from_file(p)
    r = plan(s)
    assert r.success, r.reason
    _, _, rots = _dense(r)
    tilt = tilt_torsion(rots, AgileEye().symmetry_axis)[:, 1]
    assert tilt.max() <= math.radians(limit) + 1e-9
    doc = json.loads(json.dumps(r.to_dict()))
    assert doc["verification"]["constraints"]["workspace"]["certified_min_margin"] >= 0
    assert doc["scenario"]["constraints"][0]["type"] == "TiltTorsion"


# ------------------------------------------------------------------- the planner
def _paper_exact():
    return Scenario.from_file(PAPER).with_options(fk="exact")


def test_a_users_constraints_are_planned_around_and_verified_between_samples():
    s = _paper_exact()
    base = s.trajectory()
    t = np.linspace(0, base.duration, 4001)
    rots = euler_to_matrix(s.robot.fk_path(base.at(t), s.initial_pose))
    mid = rots[len(t) // 2][:, 0]
    away = KeepAway(mid, math.radians(2.0))  # the straight path passes through it
    q = base.at(t)
    box = JointBox(q.min(axis=0) - 0.2, q.max(axis=0) + 0.2, q.sum(axis=1).max() + 0.05)
    assert margins_of(away, q, rots).min() < 0  # the premise
    r = plan(s, constraints=[away, box])
    assert r.success, r.reason
    qd, _, rd = _dense(r)
    assert margins_of(away, qd, rd).min() >= -1e-12
    assert margins_of(box, qd, rd).min() >= -1e-12
    rows = r.verification.constraints
    assert rows["keep away"]["certified_min_margin"] >= 0
    assert rows["joint box"]["certified_min_margin"] >= 0
    # the certified bound is below the true minimum
    assert rows["keep away"]["certified_min_margin"] <= margins_of(away, qd, rd).min() + 1e-12
    from spmkit.report.html import render_report
    from spmkit.report.outputs import plan_document

    page = render_report(plan_document(r), [])
    assert "keep away" in page and "joint box" in page
    assert any("keep away" in c for c in r.initial_conflicts)


def test_a_constraint_that_cannot_be_kept_fails_naming_it():
    s = _paper_exact()
    wall = JointBox([-10, -10, -10], [10, 10, 10], 0.0)  # the joints' sum stays <= 0
    with pytest.raises(ScenarioError, match="breaks joint box"):
        plan(s, constraints=[wall])  # the start already breaks it
    # both ends keep it, the motion between cannot: a joint must cross a band
    q0, q1 = s.start, s.goal
    j = int(np.argmax(np.abs(q1 - q0)))

    class Band(Constraint):
        name = "forbidden band"
        joint_lipschitz = 1.0

        def margins(self, joints, rotations):
            mid = 0.5 * (q0[j] + q1[j])
            return np.abs(joints[:, j] - mid) - 0.2 * abs(q1[j] - q0[j])

    r = plan(s, constraints=[Band()])
    assert not r.success and "forbidden band" in r.reason


# ------------------------------------------------------------------- the tracker
def _tracker(constraints, **kw):
    pytest.importorskip("ruckig")
    from spmkit.online import Tracker
    from spmkit.planner.scenario import Limits

    t = Tracker(AgileEye(), Limits(max_velocity=4.0, max_acceleration=40.0, max_jerk=1000.0),
                constraints=constraints, **kw)
    t.reset(np.zeros(3), pose=np.zeros(3))
    return t


def test_the_tracker_holds_a_target_outside_a_users_constraint_at_its_boundary():
    # the platform's x axis must stay 0.5 rad from a direction the target crosses
    away = KeepAway(Rotation.from_euler("ZYX", [0.6, 0.0, 0.0]).apply([1, 0, 0]), 0.3)
    box = JointBox([-1.5] * 3, [1.5] * 3, 2.0)
    tracker = _tracker([away, box])
    sps = [tracker.step(np.array([0.8, 0.0, 0.0])) for _ in range(1500)]
    q = np.array([sp.position for sp in sps])
    poses = AgileEye().fk_path(np.vstack([np.zeros(3), q]), np.zeros(3))[1:]
    rots = euler_to_matrix(poses)
    m = margins_of(away, q, rots)[:, 0]
    assert m.min() >= 0  # never inside
    assert m[-1] < 0.02  # held at its boundary (within the approach's margin)
    assert sps[-1].status == "holding" and "keep away" in sps[-1].reason
    # the goal it holds is the boundary's safe side, not the target inside the keep-out
    goal = sps[-1].goal
    goal_rot = euler_to_matrix(AgileEye().fk_path(np.stack([q[-1], goal]), poses[-1])[1:])
    assert margins_of(away, goal[None], goal_rot)[0, 0] >= 0
    np.testing.assert_allclose([sp.margins["keep away"] for sp in sps], m, atol=1e-9)
    assert margins_of(box, q, rots).min() >= 0
    # and released: a target on the other side is tracked again
    more = [tracker.step(np.array([-0.3, 0.1, 0.0])) for _ in range(1000)]
    assert more[-1].status == "tracking"


def test_a_tracker_of_a_scenario_keeps_its_workspace():
    pytest.importorskip("ruckig")
    from spmkit.online import Tracker

    text = open("examples/tracking_scenario.toml").read() + "\n[workspace]\ntilt = 28\n"
    s = Scenario.from_dict(__import__("tomllib").loads(text))
    tracker = Tracker.from_scenario(s)
    assert [c.name for c, _, _ in tracker.constraints.items] == ["workspace"]
    from spmkit.online import track

    res = track(tracker, s.target, 3.0)
    tilt = tilt_torsion(euler_to_matrix(res.pose), AgileEye().symmetry_axis)[:, 1]
    assert tilt.max() <= math.radians(28) + 1e-9
    assert res.summary()["min_margins"]["workspace"] >= 0


# ------------------------------------------------------------------- disk separation
ORBITA = SphericalParallelManipulator(54, 90, 90, 0, degrees=True)


def test_disk_separation_is_the_angle_between_adjacent_proximal_links():
    rng = np.random.default_rng(2)
    q = rng.uniform(-1.0, 1.0, (500, 3))
    sep = DiskSeparation(0.0, 2 * np.pi).for_robot(ORBITA).separations(q)
    # the azimuths of the legs' intermediate axes about the common axis, independently
    w = ORBITA._intermediate_axes(q)
    az = np.arctan2(w[..., 1], w[..., 0])
    gaps = np.mod(np.roll(az, -1, axis=1) - az, 2 * np.pi)
    np.testing.assert_allclose(sep, gaps, atol=1e-12)
    # and, for the symmetric coaxial SPM, 120 deg minus the difference of the joints
    np.testing.assert_allclose(
        sep, np.mod(2 * np.pi / 3 - (np.roll(q, -1, axis=1) - q), 2 * np.pi), atol=1e-12)
    np.testing.assert_allclose(sep.sum(axis=1), 2 * np.pi, atol=1e-9)
    with pytest.raises(InvalidInputError, match="coaxial"):
        DiskSeparation(0.5, 3.0).for_robot(AgileEye())


def test_separation_limits_are_kept_by_the_planner_and_the_tracker(tmp_path):
    text = ('units = "deg"\n[robot]\nmodel = "spm"\nalpha1 = 54\nalpha2 = 90\nbeta = 90\n'
            "gamma = 0\nseparation_min = 40\nseparation_max = 180\n"
            "[motion]\nstart_pose = [0, 0, 0]\ngoal_pose = [0, 30, 0]\nduration = 4\n"
            '[planner]\nfk = "exact"\n[limits]\nmax_velocity = 200\nmax_acceleration = 2000\n')
    s = Scenario.from_dict(__import__("tomllib").loads(text))
    assert [c.name for c in s.constraints] == ["disk separation"]
    sep = DiskSeparation(math.radians(40), math.radians(180)).for_robot(s.robot)
    r = plan(s)
    assert r.success, r.reason
    qd, _, _ = _dense(r)
    assert (sep.separations(qd) >= math.radians(40) - 1e-12).all()
    assert (sep.separations(qd) <= math.radians(180) + 1e-12).all()
    # a goal whose links would come more than 180 deg apart is refused, naming the limit
    with pytest.raises(ScenarioError, match="disk separation legs 1-2 <= 180 deg"):
        Scenario.from_dict(__import__("tomllib").loads(text.replace("[0, 30, 0]", "[0, 50, 0]")))
    pytest.importorskip("ruckig")
    from spmkit.online import Tracker

    tracker = Tracker.from_scenario(s)
    sps = [tracker.step(np.radians([0.0, 50.0, 0.0])) for _ in range(1500)]
    q = np.array([sp.position for sp in sps])
    assert (sep.separations(q) <= math.radians(180) + 1e-12).all()
    assert (sep.separations(q) >= math.radians(40) - 1e-12).all()
    assert sps[-1].status == "holding" and "disk separation" in sps[-1].reason
    assert sep.separations(q[-1:]).max() > math.radians(179)  # at the boundary


def test_spmkit_constraints_resolves_after_a_bare_import():
    import subprocess
    import sys

    code = "import spmkit; assert spmkit.constraints.Constraint and spmkit.constraints.TiltTorsion"
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0
    assert spmkit.constraints.DiskSeparation is DiskSeparation


def test_the_built_ins_are_constraints_of_the_same_class():
    # issue 33 section 1: balls, KCI, joint ranges and interference are Constraints (their
    # margins at configurations, names, units, labels and Lipschitz bounds), the planner's
    # path protocol a part of that one class; nothing outside spmkit.constraints tests types
    from spmkit.constraints import (
        BallConstraint,
        ConfigurationConstraint,
        InterferenceConstraint,
        JointRangeConstraint,
        KCIConstraint,
        PathConstraint,
    )
    from spmkit.planner.constraints import scenario_constraints
    from spmkit.planner.scenario import Ball, PlannerOptions
    from spmkit.robots.body import LegBody
    from spmkit.robots.joint_range import JointRange

    robot = AgileEye()
    start, goal = np.array([1.3206, -0.0337, -1.1890]), np.array([1.3461, -0.1918, -0.3439])
    s = Scenario(start, goal, 4.0, 1.0, robot=robot,
                 obstacles=(Ball((0.1, 0.0, 0.0), 0.05, "a"), Ball((-0.2, 0.1, 0.3), 0.1, "b")),
                 options=PlannerOptions(fk="exact", min_kci=0.02, distance="geodesic"),
                 joint_range=JointRange([-2.0] * 3, [2.0] * 3),
                 body=LegBody([0.04, 0.05, 0.06], [0.07, 0.08, 0.09], 0.003, "m"),
                 constraints=(TiltTorsion(3.0),)).validate()
    built = scenario_constraints(s)
    kinds = [BallConstraint, KCIConstraint, JointRangeConstraint, InterferenceConstraint,
             ConfigurationConstraint]
    assert [type(c) for c in built] == kinds
    assert all(isinstance(c, Constraint) and isinstance(c, PathConstraint) for c in built)
    rng = np.random.default_rng(5)
    q = robot.ik(rng.uniform(-0.4, 0.4, (20, 3)), 0)
    poses = robot.fk_path(np.linspace(q[0], q[1], 400), robot.fk(q[0])[0])
    theta = np.linspace(q[0], q[1], 400)
    rots = euler_to_matrix(poses)
    for c in built:
        assert c.name == c.key and c.labels(c.size) == [c.label(k) for k in range(c.size)]
        m = c.margins(theta, rots)  # the public protocol, at configurations
        np.testing.assert_allclose(m, c.path_margins(theta, poses, np.arange(c.size)),
                                   rtol=0, atol=1e-12)
        assert np.array_equal(margins_of(c, theta, rots), m)
    # independently: a ball's geodesic margin, and a joint's distance to its stops
    ball = built[0]
    d = (Rotation.from_matrix(rots).inv() * Rotation.from_euler("ZYX", [0.1, 0.0, 0.0])
         ).magnitude()
    np.testing.assert_allclose(ball.margins(theta, rots)[:, 0], d - 0.05, atol=1e-12)
    joints = built[2]
    np.testing.assert_allclose(joints.margins(theta, rots),
                               np.minimum(theta + 2.0, 2.0 - theta), atol=1e-15)
    # the bounds of the constants they state hold between every other sample of the path
    every = slice(None, None, 8)
    for c in (ball, joints):
        sub_t, sub_r = theta[every], rots[every]
        sub_m = c.margins(sub_t, sub_r)
        turn = Rotation.from_matrix(sub_r[:-1]).inv() * Rotation.from_matrix(sub_r[1:])
        # the platform's rotation between the samples, bounded by the dense path's turn
        dense = Rotation.from_matrix(rots[:-1]).inv() * Rotation.from_matrix(rots[1:])
        steps = np.add.reduceat(dense.magnitude(), np.arange(0, len(rots) - 1, 8))[:len(turn)]
        jsteps = np.abs(np.diff(sub_t, axis=0)).max(axis=1)
        low = c.bound(sub_t, sub_r, sub_m, steps, jsteps)
        full = c.margins(theta, rots)
        for k in range(len(low)):
            seg = full[8 * k:8 * k + 9]
            assert (seg.min(axis=0) >= low[k] - 1e-12).all()
    # no Lipschitz constant is claimed where none holds: the bound is then -inf
    kci = built[1]
    assert math.isinf(kci.rotation_lipschitz)
    mk = kci.margins(theta[:3], rots[:3])
    assert np.all(kci.bound(theta[:3], rots[:3], mk, np.full(2, 0.01), np.full(2, 0.01))
                  == -np.inf)


def test_the_tracker_and_the_planner_bound_a_margin_by_the_same_rules():
    # issue 33: the tracker's kernels restated the planner's between-sample rules; both
    # now compile or call spmkit.constraints.rules: the same bounds on the same samples
    from spmkit.constraints import BallConstraint, KCIConstraint
    from spmkit.metrics import pose_distance
    from spmkit.online import _kernels as kern
    from spmkit.planner.constraints import ARC_FACTOR, KCI_SLOPE_FACTOR
    from spmkit.planner.scenario import Ball, PlannerOptions

    robot = AgileEye()
    start, goal = np.array([1.3206, -0.0337, -1.1890]), np.array([1.3461, -0.1918, -0.3439])
    balls = (Ball((0.2, -0.1, 0.0), 0.05, "a"), Ball((-0.1, 0.3, 0.2), 0.1, "b"))
    s = Scenario(start, goal, 4.0, 1.0, robot=robot, obstacles=balls,
                 options=PlannerOptions(fk="exact", min_kci=0.01, clearance=0.01,
                                        distance="geodesic")).validate()
    theta = np.linspace(start, goal, 40)
    poses = robot.fk_path(theta, s.initial_pose)
    rots = euler_to_matrix(poses)
    kci = robot.kci_from_joints(theta, poses)
    chord = pose_distance(poses[:-1], poses[1:], "geodesic")
    centers = np.array([b.center for b in balls])
    ball_low, k, kci_low, _ = kern.path_bounds(
        theta, poses, rots, kci, np.zeros((40, 3)), np.full(39, 0.1), chord, centers,
        kern.euler_matrices(centers), np.array([b.radius for b in balls]), 0.01, True, 0.01,
        np.full(3, -10.0), np.full(3, 10.0), np.ones(3), np.ones(3), ARC_FACTOR,
        KCI_SLOPE_FACTOR)
    for c, low in ((BallConstraint(s), ball_low), (KCIConstraint(s), kci_low)):
        cols = np.arange(c.size)
        m = c.path_margins(theta, poses, cols)
        planner = (0.5 * (m[:-1] + m[1:]) - c.slack(theta, poses, np.arange(40.0), m, cols,
                                                    s.trajectory())).min()
        assert low == pytest.approx(planner, rel=0, abs=1e-12)
    assert k in (0, 1)
