"""Design synthesis (issue 35): the design file, the workspace's boxes, the certificate
(checked against dense independent evaluations), the search and ``spmkit design``."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest
from conftest import cli, one_line_error
from scipy.spatial.transform import Rotation

from spmkit import design
from spmkit.design.certificate import Requirements, bound_cells, certify
from spmkit.design.search import KCI_SHORT, SHARE, _backoff
from spmkit.errors import DesignError, InvalidInputError, ScenarioError
from spmkit.robots import JointRange, LegBody, SphericalParallelManipulator, load_spec
from spmkit.rotations import matrix_geodesic_distance, matrix_to_euler, tilt_torsion

DEG = math.pi / 180
#: a design that reaches the workspace of SMALL in mode 0 (KCI about 0.45 at worst)
GOOD = SphericalParallelManipulator(*np.radians([91.37, 90.75, 33.16, 63.78]))
SMALL = """units = "deg"
name = "small"
[robot]
model = "spm"
alpha1 = 90
alpha2 = 90
beta = [20, 60]
gamma = [30, 80]
[workspace]
tilt = 30
torsion = [-20, 20]
[design]
min_kci = 0.2
evaluations = 80
"""


def _ws(tilt=40.0, torsion=(-30.0, 30.0)):
    return design.Workspace(tilt * DEG, (torsion[0] * DEG, torsion[1] * DEG))


def _inside(ws, count, seed):
    """``count`` uniform random rotations of the workspace (rejection from SO(3))."""
    r = Rotation.random(40 * count, random_state=np.random.default_rng(seed)).as_matrix()
    tt = tilt_torsion(r, ws.axis)
    ok = (tt[:, 1] <= ws.tilt) & (tt[:, 2] >= ws.torsion[0]) & (tt[:, 2] <= ws.torsion[1])
    return r[ok][:count]


def _points_in(cells, idx, count, rng):
    """``count`` uniform random points (len(idx), count, 3) of each box ``idx`` (in its
    tilt-and-torsion coordinates)."""
    return (cells.lower[idx, None] + (cells.upper - cells.lower)[idx, None]
            * rng.random((len(idx), count, 3)))


def _spec(tmp_path, text=SMALL, name="spec.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


# ----------------------------------------------------------------------------- workspace
def test_tilt_torsion_angles_are_zyz_euler_angles_in_the_symmetry_frame():
    rng = np.random.default_rng(0)
    a = np.c_[rng.uniform(-np.pi, np.pi, 200), rng.uniform(0.01, 3.1, 200),
              rng.uniform(-np.pi, np.pi, 200)]
    ws = design.Workspace(1.0, (-1.0, 1.0))
    ref = Rotation.from_euler("ZYZ", np.c_[a[:, 0], a[:, 1], a[:, 2] - a[:, 0]]).as_matrix()
    assert np.abs(ws.rotations(a) - ref).max() < 1e-14
    back = tilt_torsion(ws.rotations(a), ws.axis)
    assert np.abs(np.angle(np.exp(1j * (back - a)))).max() < 1e-9


def test_the_boxes_partition_the_workspace_and_their_radius_bounds_every_turn():
    ws = _ws()
    cells = ws.cells(4, 8, 3)
    assert math.isclose(cells.measure.sum(), ws.measure, rel_tol=1e-12)
    halves = cells.split(np.arange(0, len(cells), 3))
    assert len(halves) == len(cells) + len(np.arange(0, len(cells), 3))
    assert math.isclose(halves.measure.sum(), ws.measure, rel_tol=1e-12)
    rng = np.random.default_rng(1)
    for c in (cells, halves):
        pts = _points_in(c, np.arange(len(c)), 50, rng)
        d = matrix_geodesic_distance(ws.rotations(pts),
                                     ws.rotations(c.centres)[:, None])
        assert (d <= c.radius()[:, None] + 1e-12).all()
        # and the radius is not loose by more than the shares' sum (some point is far)
        assert (d.max(axis=1) > 0.3 * c.radius()).all()


def test_the_grid_weights_are_the_haar_measure():
    ws = _ws(50.0, (-40.0, 40.0))
    angles, w = ws.samples(31, 60, 21)
    assert math.isclose(w.sum(), 1.0, rel_tol=1e-12)
    # the weighted mean of cos(tilt) against the exact Haar mean over the region
    exact = (0.5 * math.sin(ws.tilt) ** 2) / (1 - math.cos(ws.tilt))
    assert abs(w @ np.cos(angles[:, 1]) - exact) < 2e-3


# ----------------------------------------------------------------------------- certificate
@pytest.mark.parametrize("seed", range(4))
def test_every_bound_holds_inside_its_box(seed):
    """Random geometries, workspaces and modes: at random points of every proven box the
    IK exists in the mode and the KCI, the joint margins and the legs' clearances are at
    least the box's bounds (an independent evaluation: robot.kci, the body's distances)."""
    rng = np.random.default_rng(seed)
    body = LegBody(1.0, 1.3, 0.03)
    joints = JointRange(-2.5, 2.5)
    proven = 0
    while proven < 300:
        g = rng.uniform([50, 50, 10, 10], [110, 110, 85, 85])
        robot = SphericalParallelManipulator(*np.radians(g))
        lo, hi = np.sort(rng.uniform(-80, 80, 2))
        ws = _ws(rng.uniform(10, 70), (lo, hi))
        mode = int(rng.integers(8))
        cells = ws.cells(*(int(n) for n in rng.choice([2, 4, 8], 3)))
        req = Requirements(0.0, joints, body, 0.0)
        b = bound_cells(robot, mode, ws, cells, req)
        idx = np.flatnonzero(np.isfinite(b.lower))
        if not len(idx):
            continue
        proven += len(idx)
        pts = _points_in(cells, idx, 40, rng)
        rot = ws.rotations(pts.reshape(-1, 3))
        e = matrix_to_euler(rot)
        q = robot.ik(e, mode, on_invalid="nan")
        assert np.isfinite(q).all()
        kci = robot.kci(e, mode).reshape(len(idx), -1)
        assert (kci.min(axis=1) >= b.lower[idx]).all()
        m = joints.margins(q).reshape(len(idx), -1, 3)
        assert (m.min(axis=1) >= b.margin_lower[idx, :3]).all()
        u, v, w = robot.leg_vectors(e, mode)
        d = (body.pair_distances(u, v, w) - 2 * body.link_radius).reshape(len(idx), -1, 12)
        assert (d.min(axis=1) >= b.margin_lower[idx, 3:15]).all()


def test_the_bounds_close_on_the_centre_values_as_the_boxes_shrink():
    ws = _ws()
    gaps = []
    for n in ((24, 48, 18), (48, 96, 36)):
        b = bound_cells(GOOD, 0, ws, ws.cells(*n), Requirements())
        ok = np.isfinite(b.lower) & (b.lower > 0)
        gaps.append(float(np.median(b.kci[ok] - b.lower[ok])))
    assert ok.all()  # every box of the finest partition proven
    assert gaps[0] > 1.7 * gaps[1] > 0  # halving the boxes halves the gap (or better)


def test_a_certified_minimum_is_never_undercut_by_a_dense_check():
    ws = _ws()
    c = certify(GOOD, 0, ws, Requirements(min_kci=0.2), tolerance=0.02)
    assert c.proven and c.reason == "" and c.weak.shape == (0, 3)
    rot = _inside(ws, 50_000, seed=2)
    kci = GOOD.kci(matrix_to_euler(rot), 0)
    assert kci.min() >= c.value and c.value >= 0.2
    # tight: within the tolerance of the least value at the boxes' centres
    assert c.value >= (1 - 0.02) * c.sampled - 1e-12 and c.sampled >= c.value
    assert kci.min() - c.value < 0.05


def test_a_certified_mean_is_below_the_monte_carlo_mean():
    ws = _ws(30.0, (-20.0, 20.0))
    c = certify(GOOD, 0, ws, Requirements(min_kci=0.2), objective="mean_kci",
                tolerance=0.05, max_cells=150_000)
    rot = _inside(ws, 40_000, seed=3)
    kci = GOOD.kci(matrix_to_euler(rot), 0)
    stderr = kci.std() / math.sqrt(len(kci))
    assert c.proven and c.value <= kci.mean() + 4 * stderr
    assert c.value > 0.85 * kci.mean() and c.min_kci_lower <= kci.min()


def test_an_unreachable_workspace_is_refused_with_a_witness_outside_the_ik():
    ws = _ws(60.0, (-90.0, 90.0))
    short = SphericalParallelManipulator(*np.radians([60, 60, 40, 50]))
    c = certify(short, 0, ws, Requirements(min_kci=0.05))
    assert not c.proven and "unreachable" in c.reason and c.value == -math.inf
    w = np.radians(c.witness)
    assert w[1] <= ws.tilt and ws.torsion[0] <= w[2] <= ws.torsion[1]
    e = matrix_to_euler(ws.rotations(w))
    assert not np.isfinite(short.ik(e, 0, on_invalid="nan")).all()
    assert c.to_dict()["value"] is None and len(c.weak) > 0


def test_a_kci_requirement_above_the_workspace_minimum_fails():
    c = certify(GOOD, 0, _ws(), Requirements(min_kci=0.6))
    assert not c.proven and "KCI" in c.reason


def test_a_user_constraint_is_certified_with_its_own_bound():
    from spmkit.constraints import TiltTorsion

    ws = _ws()
    inside = TiltTorsion(45 * DEG, name="cone 45")
    c = certify(GOOD, 0, ws, Requirements(0.2, constraints=(inside,)), tolerance=0.05)
    assert c.proven and 5 * DEG - 1e-9 >= c.margins["cone 45"] > 0
    tight = TiltTorsion(39 * DEG, name="cone 39")  # the workspace reaches 40 deg
    c = certify(GOOD, 0, ws, Requirements(0.2, constraints=(tight,)), tolerance=0.05)
    assert not c.proven and "cone 39" in c.reason


def test_certify_refuses_bad_arguments():
    with pytest.raises(InvalidInputError, match="objective"):
        certify(GOOD, 0, _ws(), Requirements(), objective="max")
    with pytest.raises(InvalidInputError, match="tolerance"):
        certify(GOOD, 0, _ws(), Requirements(), tolerance=0.0)
    with pytest.raises(InvalidInputError, match="tilt"):
        design.Workspace(math.pi, (-1.0, 1.0))
    with pytest.raises(InvalidInputError, match="torsion"):
        design.Workspace(1.0, (1.0, -1.0))


# ----------------------------------------------------------------------------- the file
@pytest.mark.parametrize("change, match", [
    (("beta = [20, 60]", "beta = [60, 20]"), "robot.beta: the range is empty"),
    (("beta = [20, 60]", "beta = [20, 200]"), "robot.beta: the range must lie"),
    (("beta = [20, 60]", "beta = [20]"), "robot.beta: a range is"),
    (("beta = [20, 60]", "beta = nan"), "robot.beta"),
    (("beta = [20, 60]", "beta = 0"), "robot.beta: must lie in"),
    (("alpha1 = 90\n", ""), "robot.alpha1: is missing"),
    (("beta = [20, 60]\ngamma = [30, 80]", "beta = 40\ngamma = 50"), "no design variable"),
    (('model = "spm"', 'model = "agile-eye"'), "robot.model"),
    (("tilt = 30", "tilt = 180"), "workspace.tilt"),
    (("tilt = 30", "tilt = -3"), "workspace.tilt"),
    (("torsion = [-20, 20]", "torsion = [20, -20]"), "workspace.torsion"),
    (("[workspace]\ntilt = 30\ntorsion = [-20, 20]\n", ""), "workspace: is missing"),
    (("min_kci = 0.2", "min_kci = 1.5"), "design.min_kci"),
    (("min_kci = 0.2", 'objective = "max_gci"'), "design.objective"),
    (("min_kci = 0.2", "interference_clearance = 0.1"), "needs \\[robot.body\\]"),
    (("min_kci = 0.2", "max_torque = -1.0"), "design.max_torque"),
    (("evaluations = 80", "evaluations = 5"), "design.evaluations"),
    (("min_kci = 0.2", "speed = 3"), "design.speed: unknown key"),
    (('units = "deg"', 'units = "grad"'), "units"),
])
def test_a_wrong_design_file_names_its_field(tmp_path, change, match):
    text = SMALL.replace(*change)
    assert text != SMALL
    with pytest.raises(ScenarioError, match=match):
        design.load_design(_spec(tmp_path, text))


def test_the_file_reads_its_units_ranges_and_machine(tmp_path):
    text = SMALL.replace("min_kci = 0.2", "min_kci = 0.2\ninterference_clearance = 0.01") \
        .replace("gamma = [30, 80]", "gamma = [30, 80]\njoint_min = -170\njoint_max = 170\n"
                 "working_mode = 3\n[robot.body]\nproximal_sphere = 1.0\ndistal_sphere = 1.2\n"
                 "link_radius = 0.02")
    s = design.load_design(_spec(tmp_path, text))
    assert s.names == ("beta", "gamma") and s.modes == (3,)
    assert np.allclose(s.bounds, np.radians([[20, 60], [30, 80]]), rtol=0, atol=1e-15)
    assert s.fixed == {"alpha1": math.pi / 2, "alpha2": math.pi / 2}
    assert np.allclose(s.requirements.joint_range.upper, np.radians(170))
    assert s.requirements.body.link_radius == 0.02 and s.requirements.clearance == 0.01
    assert s.workspace.torsion == pytest.approx((-20 * DEG, 20 * DEG), abs=1e-15)
    assert s.tolerance == 0.01 and s.objective == "min_kci"
    with pytest.raises(ScenarioError, match="no such file"):
        design.load_design(tmp_path / "absent.toml")
    (tmp_path / "bad.toml").write_text("units = [", encoding="utf-8")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        design.load_design(tmp_path / "bad.toml")


# ----------------------------------------------------------------------------- the search
@pytest.fixture(scope="module")
def small_result(tmp_path_factory):
    return design.synthesize(design.load_design(_spec(tmp_path_factory.mktemp("d"))))


def test_the_search_returns_a_certified_design_that_a_dense_check_confirms(small_result):
    r = small_result
    c = r.certificate
    assert c.proven and r.objective == c.value >= 0.2 and r.evaluations == len(r.history)
    assert r.evaluations <= 80 + 1
    assert isinstance(r.robot, SphericalParallelManipulator)
    assert r.parameters["alpha1"] == math.pi / 2 and 20 * DEG <= r.parameters["beta"] <= 60 * DEG
    rot = _inside(r.spec.workspace, 30_000, seed=4)
    kci = r.robot.kci(matrix_to_euler(rot), r.working_mode, on_invalid="nan")
    assert np.isfinite(kci).all() and kci.min() >= r.objective
    # the winner's grid score is the best of the history's (that was certified)
    assert r.score <= r.history[:, -1].max() + 1e-12
    doc = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert doc["objective"]["certified"] == r.objective and doc["pareto_front"]


def test_the_search_is_reproducible_and_the_seed_is_a_parameter(small_result, tmp_path):
    spec = design.load_design(_spec(tmp_path))
    again = design.synthesize(spec)
    assert np.array_equal(again.history, small_result.history)
    assert again.parameters == small_result.parameters
    other = design.synthesize(spec, seed=7, evaluations=40)
    assert other.seed == 7 and other.evaluations <= 41
    assert not np.array_equal(other.history[:40], small_result.history[:40])


def test_the_search_beats_a_grid_of_the_same_budget(small_result):
    """The certified objective is at least the best grid score of an 8 x 8 grid of the
    two variables (64 designs, each scored on the same workspace grid)."""
    from spmkit.design.evaluate import Evaluator

    spec = small_result.spec
    ev = Evaluator(spec.names, spec.fixed, spec.workspace, spec.requirements,
                   spec.objective, spec.modes)
    lo, hi = np.array(spec.bounds).T
    axes = [np.linspace(a, b, 8) for a, b in zip(lo, hi, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 2)
    assert small_result.objective >= max(ev.score(x)[0] for x in grid)


def test_a_workspace_no_design_reaches_is_said_with_the_best_reach(tmp_path):
    text = SMALL.replace("tilt = 30", "tilt = 120").replace(
        "torsion = [-20, 20]", "torsion = [-90, 90]").replace("alpha1 = 90", "alpha1 = 50")
    spec = design.load_design(_spec(tmp_path, text))
    with pytest.raises(DesignError, match=r"reaches (\d+\.\d) % of its grid") as err:
        design.synthesize(spec, evaluations=40)
    import re

    reach = float(re.search(r"reaches (\d+\.\d) % of its grid", str(err.value)).group(1))
    # the best reach of the designs the search tried, counted independently: the share of
    # the grid each design's IK reaches in some working mode
    from spmkit.design.evaluate import Evaluator

    ev = Evaluator(spec.names, spec.fixed, spec.workspace, spec.requirements,
                   spec.objective, spec.modes)
    rng = np.random.default_rng(0)
    lo, hi = np.array(spec.bounds).T
    best = 0.0
    for x in lo + (hi - lo) * rng.random((20, 2)):
        robot = ev.robot(x)
        q = np.stack([robot.ik(ev.euler, m, on_invalid="nan") for m in range(8)])
        best = max(best, float(np.isfinite(q).all(axis=2).mean(axis=1).max()))
    assert 0 < reach < 100 and reach >= 100 * best - 0.05


def test_synthesize_refuses_bad_arguments(small_result):
    spec = small_result.spec
    with pytest.raises(InvalidInputError, match="DesignSpec"):
        design.synthesize({"robot": {}})
    with pytest.raises(InvalidInputError, match="seed"):
        design.synthesize(spec, seed=-1)
    with pytest.raises(InvalidInputError, match="evaluations"):
        design.synthesize(spec, evaluations=3)
    with pytest.raises(InvalidInputError, match="Constraint"):
        design.synthesize(spec, constraints=[object()])


def test_a_failed_proof_tightens_what_failed_by_its_shortfall():
    from spmkit.design.certificate import Certificate

    def cert(kci, margins):
        return Certificate(False, "min_kci", -math.inf, 0.5, kci, margins, 10, 0.1, 0.01)

    req = Requirements(min_kci=0.3)
    out = _backoff({}, [cert(0.25, {"joint 1 range": 0.1, "links leg 1 distal / leg 2 "
                                    "distal": -0.02})], req)
    assert out == pytest.approx({"kci": 0.05 * SHARE, "body": 0.02 * SHARE})
    out = _backoff(out, [cert(0.29, {"cone": -0.5, "joint 2 range": -math.inf})], req)
    assert out == pytest.approx({"kci": 0.1 * SHARE, "body": 0.02 * SHARE,
                                 "user": 0.5 * SHARE})
    # a proof stopped with boxes unproven (their bound 0) counts KCI_SHORT of min_kci
    assert _backoff({}, [cert(-1e-12, {})], req) == pytest.approx(
        {"kci": KCI_SHORT * 0.3 * SHARE})


# ----------------------------------------------------------------------------- the command
def test_spmkit_design_writes_a_robot_file_that_plans(tmp_path, small_result):
    spec = _spec(tmp_path, SMALL.replace('name = "small"', 'name = "<b>x</b> & </script>"'))
    out = tmp_path / "out"
    res = cli("design", spec, "--out", out, "--json", "--quiet")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["certificate"]["proven"] and doc["evaluations"] == small_result.evaluations
    assert {p.name for p in out.iterdir()} >= {"design.toml", "design.json", "scenario.toml",
                                               "report.html", "kci_map.png", "pareto.png",
                                               "convergence.png", "manifest.json"}
    robot = load_spec(out / "design.toml")
    assert robot.robot == small_result.robot and robot.working_mode == doc["working_mode"]
    saved = json.loads((out / "design.json").read_text())
    assert saved["parameters_deg"] == pytest.approx(
        {k: math.degrees(v) for k, v in small_result.parameters.items()}, abs=1e-9)
    page = (out / "report.html").read_text()
    assert "<b>x</b>" not in page and "&lt;b&gt;x&lt;/b&gt;" in page
    assert page.count("</script>") == page.count("<script")  # the name closed no script
    from spmkit.planner import Scenario, plan

    assert plan(Scenario.from_file(out / "scenario.toml")).success
    assert tomllib.loads((out / "scenario.toml").read_text())["workspace"]["tilt"] == 30
    # and it tracks its scan inside the workspace (the tracker keeps the [workspace])
    res = cli("track", out / "scenario.toml", "--out", tmp_path / "track", "--json",
              "--duration", "2")
    assert res.returncode == 0, res.stderr


def test_spmkit_design_errors_are_one_line(tmp_path):
    bad = _spec(tmp_path, SMALL.replace("beta = [20, 60]", "beta = [60, 20]"), "bad.toml")
    err = one_line_error(cli("design", bad, "--out", tmp_path / "o"))
    assert "range is empty" in err and not (tmp_path / "o").exists()
    err = one_line_error(cli("design", tmp_path / "none.toml", "--out", tmp_path / "o"))
    assert "no such design file" in err
    assert "--evaluations" in one_line_error(cli("design", bad, "--evaluations", "3"))
    far = _spec(tmp_path, SMALL.replace("tilt = 30", "tilt = 120"), "far.toml")
    err = one_line_error(cli("design", far, "--out", tmp_path / "o", "--evaluations", "30",
                             "--quiet"), code=1)
    assert "no feasible design" in err and not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------- torques
def _heavy_body(link_radius=0.003):
    from spmkit.robots.dynamics import RigidBody

    return LegBody(0.06, 0.07, link_radius, "m", 2700.0, [0.0, 0.0, -9.81],
                   {"payload": RigidBody(0.3, [0.01, 0.0, 0.03], [1e-4, 1e-4, 1e-4, 0, 0, 0])})


@pytest.mark.parametrize("seed", range(2))
def test_the_static_torque_bound_holds_inside_its_box(seed):
    """At random points of every box the static torques of the closed chain
    (spmkit.robots.dynamics.inverse_dynamics at rest, an independent computation) are
    at most the box's bound."""
    from spmkit.robots.dynamics import inverse_dynamics

    rng = np.random.default_rng(10 + seed)
    body = _heavy_body()
    req = Requirements(0.0, None, body, 0.0, interference=False)
    checked = 0
    while checked < 200:
        robot = SphericalParallelManipulator(*np.radians(rng.uniform([50, 50, 10, 10],
                                                                     [110, 110, 85, 85])))
        lo, hi = np.sort(rng.uniform(-60, 60, 2))
        ws = _ws(rng.uniform(10, 60), (lo, hi))
        mode = int(rng.integers(8))
        cells = ws.cells(16, 32, 12)
        b = bound_cells(robot, mode, ws, cells, req)
        idx = np.flatnonzero(np.isfinite(b.torque_upper))
        if not len(idx):
            continue
        checked += len(idx)
        pts = _points_in(cells, idx, 20, rng)
        e = matrix_to_euler(ws.rotations(pts.reshape(-1, 3)))
        q = robot.ik(e, mode)
        z = np.zeros_like(q)
        tau = inverse_dynamics(robot, body.mass_model_of(robot), q, z, z, poses=e)
        assert (np.abs(tau).max(axis=1).reshape(len(idx), -1).max(axis=1)
                <= b.torque_upper[idx]).all()
        assert (b.torque[idx] <= b.torque_upper[idx]).all()


def _centre_terms(robot, mode, rot, masses):
    """The certificate's static torques and gradients at rotations ``rot`` (the legs'
    axes recomputed here from the IK)."""
    from spmkit.design.certificate import _row_derivatives, _static_terms

    legs = robot.legs
    q = robot.ik(matrix_to_euler(rot), mode)
    _, b, c = legs.joint_terms
    w = legs.intermediate_axes(q)
    t = -b * np.sin(q)[..., None] + c * np.cos(q)[..., None]  # dw/dq
    v, u = legs.platform_axes_of(rot), legs.base_axes
    j = np.cross(w, v)
    k = np.einsum("nij,ij->ni", j, u)
    deriv = _row_derivatives(t, j, k, np.einsum("nij,nij->ni", t, v), u, w, v)
    one = np.ones(len(q))
    tau, grad, _ = _static_terms(masses, rot, j / k[..., None], w, v, u, deriv, np.abs(k),
                                 np.sin(legs.arcs[:, 0]), np.sin(legs.arcs[:, 1]), one, one,
                                 one, 0.01 * one)
    return q, tau * robot.joint_directions, grad * robot.joint_directions[:, None]


@pytest.mark.parametrize("seed", range(3))
def test_the_torque_bounds_terms_are_the_dynamics_torques_and_their_derivatives(seed):
    """The certificate's closed form of the static torques (``P^T Y + Z``) is the closed
    chain's inverse dynamics at rest, and its gradient the central differences of
    inverse_dynamics along turns of the platform about the base axes."""
    from spmkit.robots.dynamics import inverse_dynamics

    rng = np.random.default_rng(40 + seed)
    rot = np.empty((0, 3, 3))
    while len(rot) < 30:  # a random design and mode with 30 poses away from singular ones
        robot = SphericalParallelManipulator(*np.radians(rng.uniform([50, 50, 10, 10],
                                                                     [110, 110, 85, 85])))
        mode = int(rng.integers(8))
        rot = _inside(_ws(30.0, (-30.0, 30.0)), 400, seed=seed)
        # (where the central differences' error h^2 tau''' stays small)
        rot = rot[robot.kci(matrix_to_euler(rot), mode, on_invalid="nan") > 0.1][:100]
    masses = _heavy_body().mass_model_of(robot)
    q, tau, grad = _centre_terms(robot, mode, rot, masses)
    z = np.zeros_like(q)
    e = matrix_to_euler(rot)
    exact = inverse_dynamics(robot, masses, q, z, z, poses=e)
    # two roundings of the same torques (~1 N m near singular poses): 1e-12 relative
    assert (np.abs(tau - exact) <= 1e-12 * (1.0 + np.abs(exact).max())).all()
    h = 1e-5
    for a in range(3):
        turns = [Rotation.from_rotvec(s * h * np.eye(3)[a]).as_matrix() @ rot for s in (1, -1)]
        ends = [inverse_dynamics(robot, masses, robot.ik(matrix_to_euler(x), mode), z, z,
                                 poses=matrix_to_euler(x)) for x in turns]
        fd = (ends[0] - ends[1]) / (2 * h)
        assert (np.abs(fd - grad[:, :, a]) <= 1e-6 * (1.0 + np.abs(fd))).all()


def _mass_on(part):
    """A body whose only mass is ``part`` (the tubes weightless), or the heavy body."""
    from spmkit.robots.dynamics import RigidBody

    if part == "all":
        return _heavy_body()
    one = RigidBody(0.05, [0.02, 0.01, 0.015], [1e-5, 1e-5, 1e-5, 0, 0, 0])
    return LegBody(0.06, 0.07, 0.0, "m", 2700.0, [0.0, 0.0, -9.81], {part: one})


@pytest.mark.parametrize("seed, part", [(0, "all"), (1, "all"), (2, "proximal"),
                                        (3, "distal"), (4, "payload")])
def test_the_torque_bound_holds_along_the_worst_turns(seed, part, monkeypatch):
    """Along the turn of length r from a box's centre that raises a joint's torque
    fastest (its gradient's direction), and along random turns, the static torque
    (inverse_dynamics at rest) stays within the box's bound; its change beyond the
    first order within ``s^2 / 2`` times the second-derivative bound.  With the mass
    on one kind of body only, each body's share of the bound is checked alone."""
    from spmkit.design import certificate as cert
    from spmkit.robots.dynamics import inverse_dynamics

    seen = []

    def spy(*args):
        out = static_terms(*args)
        seen.append((out, args))
        return out

    static_terms = cert._static_terms
    monkeypatch.setattr(cert, "_static_terms", spy)
    rng = np.random.default_rng(60 + seed)
    body = _mass_on(part)
    req = Requirements(0.0, None, body, 0.0, interference=False)
    checked = 0
    while checked < 150:
        robot = SphericalParallelManipulator(*np.radians(rng.uniform([50, 50, 10, 10],
                                                                     [110, 110, 85, 85])))
        mode = int(rng.integers(8))
        ws = _ws(rng.uniform(10, 50), tuple(np.sort(rng.uniform(-50, 50, 2))))
        seen.clear()
        b = bound_cells(robot, mode, ws, ws.cells(32, 64, 24), req)
        if not seen:
            continue
        (tau0, grad, second), args = seen[0]
        rot, r = args[1], args[-1]
        upper = b.torque_upper[np.isfinite(b.torque_upper)]
        masses = body.mass_model_of(robot)
        pick = rng.choice(len(rot), min(len(rot), 60), replace=False)
        for n in pick:
            joint = int(rng.integers(3))
            g = grad[n, joint] * np.sign(tau0[n, joint])
            dirs = [g / np.linalg.norm(g), *Rotation.random(3, random_state=rng).as_rotvec()]
            for d in dirs:
                d = d / np.linalg.norm(d)
                s = r[n] * np.array([0.25, 0.5, 1.0])
                turned = Rotation.from_rotvec(s[:, None] * d).as_matrix() @ rot[n]
                e = matrix_to_euler(turned)
                q = robot.ik(e, mode)
                z = np.zeros_like(q)
                tau = inverse_dynamics(robot, masses, q, z, z, poses=e)
                tau = tau * robot.joint_directions  # the certificate's geometric sense
                assert (np.abs(tau).max(axis=1) <= upper[n]).all()
                rest = np.abs(tau - tau0[n] - s[:, None] * (grad[n] @ d))
                assert (rest <= 0.5 * s[:, None] ** 2 * second[n] + 1e-12).all()
        checked += len(pick)


def test_a_certified_torque_is_within_its_tolerance_of_a_dense_check():
    """The torque bound is exact to first order, so the proof closes on the sampled
    largest torque: the certified value is above every one of 50 000 random poses and
    within 2 % (its tolerance) of the largest at the boxes' centres."""
    from spmkit.robots.dynamics import inverse_dynamics

    body = _heavy_body()
    ws = _ws(30.0, (-20.0, 20.0))
    c = certify(GOOD, 0, ws, Requirements(0.2, None, body, 0.0, interference=False),
                objective="max_torque", tolerance=0.02, max_cells=150_000)
    assert c.proven and c.max_torque == c.value
    rot = _inside(ws, 50_000, seed=3)
    e = matrix_to_euler(rot)
    q = GOOD.ik(e, 0)
    z = np.zeros_like(q)
    dense = float(np.abs(inverse_dynamics(GOOD, body.mass_model_of(GOOD), q, z, z,
                                          poses=e)).max())
    assert dense <= c.value <= 1.02 * c.sampled + 1e-12
    assert c.value <= 1.05 * dense  # (random poses miss the boundary's largest by ~2 %)


def test_a_design_without_static_torques_is_proven_without_refining_for_them():
    """Weightless links and a payload at the centre: every torque is 0, the bound is its
    rounding term, and the boxes are refined for the KCI requirement only."""
    from spmkit.robots.dynamics import RigidBody

    body = LegBody(0.06, 0.07, 0.0, "m", 2700.0, [0.0, 0.0, -9.81],
                   {"payload": RigidBody(0.3, [0.0, 0.0, 0.0], [1e-4, 1e-4, 1e-4, 0, 0, 0])})
    ws = _ws(30.0, (-20.0, 20.0))
    req = Requirements(0.2, None, body, 0.0, interference=False)
    c = certify(GOOD, 0, ws, req, objective="max_torque", tolerance=0.01)
    kci_only = certify(GOOD, 0, ws, Requirements(0.2), objective="min_kci", tolerance=0.99)
    assert c.proven and c.sampled == 0.0 and 0.0 <= c.value <= 1e-11
    assert c.cells == kci_only.cells


HEAVY = SMALL.replace("gamma = [30, 80]\n", """gamma = [30, 80]
[robot.body]
proximal_sphere = 0.06
distal_sphere = 0.09
link_radius = 0.002
unit = "m"
density = 2700.0
gravity = [0.0, 0.0, -9.81]
[robot.body.payload]
mass = 0.3
com = [0.0, 0.0, 0.03]
""")


def test_torque_requirements_need_masses_and_gravity(tmp_path):
    with pytest.raises(ScenarioError, match=r"design\.max_torque: static torques need"):
        design.load_design(_spec(tmp_path, SMALL.replace("min_kci = 0.2",
                                                         "min_kci = 0.2\nmax_torque = 1")))
    with pytest.raises(ScenarioError, match=r"design\.objective: static torques need"):
        design.load_design(_spec(tmp_path, SMALL.replace(
            "min_kci = 0.2", 'min_kci = 0.2\nobjective = "max_torque"')))
    s = design.load_design(_spec(tmp_path, HEAVY.replace(
        "min_kci = 0.2", 'min_kci = 0.2\nobjective = "max_torque"\nmax_torque = 0.5')))
    assert s.requirements.static and s.requirements.max_torque == 0.5
    assert s.tolerance == 0.01


def test_a_torque_design_is_certified_above_every_sampled_torque(tmp_path):
    from spmkit.robots.dynamics import inverse_dynamics

    text = HEAVY.replace("min_kci = 0.2", 'min_kci = 0.2\nobjective = "max_torque"') \
        .replace("evaluations = 80", "evaluations = 60")
    r = design.synthesize(design.load_design(_spec(tmp_path, text)))
    c = r.certificate
    assert c.proven and c.max_torque == r.objective and r.objective >= c.sampled > 0
    rot = _inside(r.spec.workspace, 20_000, seed=5)
    e = matrix_to_euler(rot)
    q = r.robot.ik(e, r.working_mode)
    z = np.zeros_like(q)
    tau = inverse_dynamics(r.robot, r.robot.masses(), q, z, z, poses=e)
    assert np.abs(tau).max() <= r.objective
    assert "static joint torques" in design_report(r)


def design_report(result):
    from spmkit.report.design import render_design_report

    return render_design_report(result.to_dict(), [], "")
