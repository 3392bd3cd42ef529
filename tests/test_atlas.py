"""Workspace atlases: maps, planner feasibility and geometry sweeps, each against an
independent computation."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spmkit import AgileEye, SphericalParallelManipulator
from spmkit.atlas import feasibility, geometry_sweep, sweep_grid, workspace_map
from spmkit.cli import main
from spmkit.errors import InvalidInputError

AGILE = np.array([np.pi / 2, np.pi / 2, np.arccos(1 / np.sqrt(3)), np.arccos(1 / np.sqrt(3))])
GENERAL = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)


def test_the_grid_and_the_monte_carlo_gci_agree():
    # two integrations of the same Haar average: a cos(theta)-weighted Euler grid and
    # uniform random rotations (standard error ~0.005 at 2048 samples)
    for robot, g in ((AgileEye(), AGILE), (GENERAL, np.deg2rad([60, 80, 40, 50]))):
        grid = workspace_map(robot, 0, 61).summary()
        mc = geometry_sweep(g[None], samples=8192, seed=3)
        assert abs(grid["gci"] - mc.gci[0]) < 0.01
        assert abs(grid["reachable_fraction"] - mc.reachable_fraction[0]) < 0.02
        assert abs(grid["singularity_free_fraction"]
                   - mc.singularity_free_fraction[0]) < 0.02


def test_the_agile_eye_reaches_all_of_so3_and_the_map_says_where_a_mode_exists():
    m = workspace_map(AgileEye(), 0, 21)
    assert m.reachable.all() and m.summary()["reachable_fraction"] == 1.0
    g = workspace_map(GENERAL, 0, 21)
    e = np.stack(np.meshgrid(g.phi, g.theta, g.psi, indexing="ij"), -1)
    # independent criterion: the IK exists iff the distance to the legs' singular set >= 0
    np.testing.assert_array_equal(g.reachable, GENERAL.distance_to_singularity(e) >= 0)
    assert 0 < g.reachable.mean() < 1
    assert (g.kci[~g.reachable] == 0).all() and (g.kci[g.reachable] > 0).any()


def test_sweep_measures_against_a_direct_count():
    g = np.deg2rad([[60, 80, 40, 50], [45, 70, 80, 0]])
    out = geometry_sweep(g, samples=1000, kci_threshold=0.2, seed=5)
    e = Rotation.random(1000, random_state=np.random.default_rng(5)).as_euler("ZYX")
    for i, row in enumerate(g):
        robot = SphericalParallelManipulator(*row)
        kci = robot.kci(e, 0, on_invalid="nan")  # the SVD, not the sweep's closed form
        ok = np.isfinite(kci)
        assert out.reachable_fraction[i] == ok.mean()
        assert out.gci[i] == pytest.approx(kci[ok].mean(), abs=1e-9)
        assert out.singularity_free_fraction[i] == np.mean(ok & (kci >= 0.2 - 1e-9))


def test_a_sweep_is_the_same_whichever_way_it_runs():
    g = sweep_grid({"alpha1": [50, 70, 90], "alpha2": [60, 90], "beta": [40, 60],
                    "gamma": [0, 50]}, degrees=True)
    one = geometry_sweep(g, samples=256, chunk=1000)
    chunked = geometry_sweep(g, samples=256, chunk=5, jobs=2)
    for name in ("reachable_fraction", "gci", "singularity_free_fraction", "valid"):
        np.testing.assert_array_equal(getattr(one, name), getattr(chunked, name))


def test_geometries_that_do_not_exist_are_marked_not_dropped():
    g = np.deg2rad([[60, 80, 40, 50], [0, 80, 40, 50], [60, 80, 40, 180]])
    out = geometry_sweep(g, samples=64)
    np.testing.assert_array_equal(out.valid, [True, False, False])
    assert np.isnan(out.gci[1:]).all() and len(out.rows()) == 3


@pytest.mark.parametrize(("call", "match"), [
    (lambda: geometry_sweep(np.zeros((0, 4))), "shape"),
    (lambda: geometry_sweep(AGILE[None], samples=3), "samples"),
    (lambda: geometry_sweep(AGILE[None], kci_threshold=float("nan")), "kci_threshold"),
    (lambda: sweep_grid({"alpha1": [1.0]}), "missing"),
    (lambda: sweep_grid({"alpha1": 1, "alpha2": 1, "beta": 1, "gamma": [np.nan]}), "finite"),
    (lambda: sweep_grid({k: np.ones(40) for k in ("alpha1", "alpha2", "beta", "gamma")}),
     "more than"),
    (lambda: workspace_map(AgileEye(), 0, 2), "points"),
    (lambda: workspace_map(AgileEye(), 8), "working_mode"),
    (lambda: feasibility(AgileEye(), 0, -1), "pairs"),
])
def test_bad_atlas_arguments_are_typed_errors(call, match):
    with pytest.raises(InvalidInputError, match=match):
        call()


def test_feasibility_pairs_are_regular_and_planned():
    rows = feasibility(GENERAL, 0, 3, min_kci=0.2, seed=1)
    assert len(rows) == 3
    for r in rows:
        for pose in (r["start_pose"], r["goal_pose"]):
            assert GENERAL.kci(pose, 0) >= 0.2
        assert isinstance(r["success"], bool) and r["wall_time_s"] > 0
    assert any(r["success"] for r in rows)


def test_spmkit_atlas_writes_maps_pairs_and_a_sweep(tmp_path, capsys):
    out = tmp_path / "atlas"
    assert main(["atlas", "--out", str(out), "--points", "15", "--pairs", "3", "--json",
                 "--sweep", "alpha1=60:90:2,beta=40:60:3", "--samples", "128",
                 "--jobs", "1"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["robot"]["model"] == "agile-eye" and summary["sweep"]["geometries"] == 6
    assert summary == json.loads((out / "atlas.json").read_text())
    names = {p.name for p in out.iterdir()}
    assert {"workspace_map.npz", "workspace_map.png", "feasibility.csv", "feasibility.png",
            "sweep.csv", "sweep.png", "atlas.json", "manifest.json"} <= names
    table = np.genfromtxt(out / "sweep.csv", delimiter=",", names=True)
    assert len(table) == 6 and set(np.round(table["alpha1_deg"], 6)) == {60, 90}
    with np.load(out / "workspace_map.npz") as z:
        assert z["kci"].shape == (15, 15, 15)
        assert json.loads(str(z["metadata"]))["spmkit_version"]


@pytest.mark.parametrize(("argv", "message"), [
    (["--sweep", "alpha9=1:2:3"], "--sweep: expected KEY"),
    (["--sweep", "alpha1=a:b:c"], "--sweep: alpha1"),
    (["--sweep", "alpha1=1:2:0"], "N must be"),
    (["--sweep", "alpha1=1,alpha1=2"], "twice"),
    (["--sweep", ","], "at least one"),
    (["--points", "1"], "--points"),
    (["--min-kci", "1.5"], "--min-kci"),
    (["--mode", "9"], "--mode"),
])
def test_atlas_mistakes_are_one_line_and_exit_2(tmp_path, capsys, argv, message):
    assert main(["atlas", "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "o").exists()


def test_the_atlas_maps_and_plans_within_a_constraint(tmp_path, capsys):
    # issue 33: the atlas honours the constraint set (here the scenario's [workspace] tilt)
    from spmkit.constraints import TiltTorsion

    robot = AgileEye()
    cone = TiltTorsion(np.radians(30))
    wmap = workspace_map(robot, 0, 11, constraints=[cone])
    assert wmap.constraints == ("tilt and torsion",)
    # independently: the tilt of the platform's axis R s from s, s = (1, 1, 1)/sqrt(3)
    grid = np.stack(np.meshgrid(wmap.phi, wmap.theta, wmap.psi, indexing="ij"), axis=-1)
    s = np.ones(3) / np.sqrt(3)
    axis = Rotation.from_euler("ZYX", grid.reshape(-1, 3)).apply(s).reshape(grid.shape)
    tilt = np.arccos(np.clip(axis @ s, -1, 1))
    np.testing.assert_allclose(wmap.constraint_margin[wmap.reachable],
                               np.radians(30) - tilt[wmap.reachable], atol=1e-12)
    assert np.isnan(wmap.constraint_margin[~wmap.reachable]).all()
    frac = wmap.summary()
    w = np.broadcast_to(np.cos(wmap.theta)[None, :, None], tilt.shape)
    inside = wmap.reachable & (tilt <= np.radians(30))
    assert frac["within_constraints_fraction"] == pytest.approx(w[inside].sum() / w.sum(),
                                                                abs=1e-12)
    assert frac["usable_fraction"] < frac["singularity_free_fraction"]
    assert not wmap.usable()[~inside].any()
    # the planner's pairs start and end inside the cone, and the plans keep it
    rows = feasibility(robot, 0, 2, min_kci=0.2, seed=3, constraints=[cone])
    for r in rows:
        for pose in (r["start_pose"], r["goal_pose"]):
            z = Rotation.from_euler("ZYX", pose).apply(s)
            assert np.arccos(np.clip(z @ s, -1, 1)) <= np.radians(30)
    with pytest.raises(InvalidInputError, match="Constraint"):
        workspace_map(robot, 0, 5, constraints=[object()])
    # the command reads it from the scenario
    scen = tmp_path / "cone.toml"
    scen.write_text("[motion]\nstart_pose = [0.0, 0.0, 0.0]\ngoal_pose = [0.1, 0.0, 0.0]\n"
                    "duration = 4.0\n[workspace]\ntilt = 0.5\n")
    out = tmp_path / "atlas"
    assert main(["atlas", str(scen), "--out", str(out), "--points", "9", "--pairs", "1",
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert 0 < summary["workspace"]["within_constraints_fraction"] < 0.5
    with np.load(out / "workspace_map.npz") as z:
        assert z["constraint_margin"].shape == (9, 9, 9)


def test_a_sweep_measures_the_share_within_the_constraints():
    from spmkit.constraints import DiskSeparation, TiltTorsion

    geometry = sweep_grid({"alpha1": [54, 90], "alpha2": 90, "beta": 90, "gamma": [0, 60]},
                          degrees=True)
    cone = TiltTorsion(np.radians(40))
    sweep = geometry_sweep(geometry, samples=256, seed=2, constraints=[cone])
    e = Rotation.random(256, random_state=np.random.default_rng(2)).as_euler("ZYX")
    for g, frac in zip(geometry, sweep.within_constraints_fraction, strict=True):
        robot = SphericalParallelManipulator(*g)
        th = robot.ik(e, 0, on_invalid="nan")
        ok = np.isfinite(th).all(axis=1)
        s = robot.symmetry_axis  # each geometry's own axis
        z = Rotation.from_euler("ZYX", e).apply(s)
        inside = ok & (np.arccos(np.clip(z @ s, -1, 1)) <= np.radians(40))
        assert frac == pytest.approx(inside.mean(), abs=1e-12)
    assert "within_constraints_fraction" in sweep.rows()[0]
    # a separation limit applies to the coaxial geometries (gamma = 0) only: NaN elsewhere
    sep = geometry_sweep(geometry, samples=64, constraints=[DiskSeparation(0.5, 3.0)])
    coaxial = geometry[:, 3] == 0
    assert np.isfinite(sep.within_constraints_fraction[coaxial]).all()
    assert np.isnan(sep.within_constraints_fraction[~coaxial]).all()
