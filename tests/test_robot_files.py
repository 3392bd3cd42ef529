"""Every command that takes a robot takes ``--robot FILE.toml``: here an asymmetric build given
by its axes (no symmetry, offsets and a reversed encoder), checked against the Python API."""

import contextlib
import io
import json

import numpy as np
import pytest
import tomli_w
from scipy.spatial.transform import Rotation

from spmkit.calibration import as_axes
from spmkit.cli import main
from spmkit.robots import AgileEye
from spmkit.robots.axes import AxesSPM
from spmkit.robots.description import describe, load

POSE = [0.1, 0.2, 0.3]


def asymmetric_robot():
    rng = np.random.default_rng(0)
    ae = as_axes(AgileEye())
    turn = lambda x: Rotation.from_rotvec(rng.normal(size=(3, 3)) * np.deg2rad(3)).apply(  # noqa: E731
        np.array(x))
    return AxesSPM(turn(ae.base_axes), turn(ae.platform_axes),
                   ae.alpha1_legs + np.deg2rad([1.0, -2.0, 0.5]),
                   ae.alpha2_legs + np.deg2rad([-1.0, 0.3, 2.0]),
                   zero_directions=ae.zero_directions, joint_offsets=np.deg2rad([3, -5, 10]),
                   joint_directions=[1, -1, 1])


ROBOT = asymmetric_robot()


@pytest.fixture(scope="module")
def robot_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("robot") / "build.toml"
    path.write_text(tomli_w.dumps({"units": "rad", "robot": describe(ROBOT)}))
    assert load(path) == ROBOT
    return path


def run(args):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main([*args, "--json"])
    assert code == 0, args
    return json.loads(buf.getvalue())


def test_the_kinematics_commands_use_the_files_robot(robot_file):
    ik = run(["ik", *map(str, POSE), "--robot", str(robot_file)])
    for mode in range(8):
        np.testing.assert_allclose(ik["joint_angles"][str(mode)], ROBOT.ik(POSE, mode),
                                   atol=1e-12)
    theta = ROBOT.ik(POSE, 0)
    fk = run(["fk", *map(str, theta), "--robot", str(robot_file)])
    assert fk["robot"]["model"] == "spm-axes" and fk["robot"]["legs"][1]["joint_direction"] == -1
    found = np.array(fk["assembly_modes"], dtype=float)
    ours = ROBOT.fk(theta)
    np.testing.assert_allclose(found, ours[np.isfinite(ours).all(axis=1)], atol=1e-12)
    assert np.abs(found - POSE).sum(axis=1).min() < 1e-9
    kci = run(["kci", *map(str, POSE), "--robot", str(robot_file)])
    assert kci["kci"] == pytest.approx(float(ROBOT.kci(POSE, 0)), abs=1e-12)
    assert kci["distance_to_singularity_rad"] == pytest.approx(
        float(ROBOT.distance_to_singularity(POSE)), abs=1e-9)


def test_singularities_plan_and_atlas_use_the_files_robot(robot_file, tmp_path):
    sg = run(["singularities", "--robot", str(robot_file), "--points", "11",
              "--out", str(tmp_path / "sg"), "--quiet"])
    maps = np.load(tmp_path / "sg" / "kci_map.npz")
    assert sg and np.isfinite(maps["kci"]).any()
    assert json.loads(str(maps["robot"]))["model"] == "spm-axes"
    e = np.stack([maps["phi"], maps["theta"], maps["psi"]], -1)
    expect = ROBOT.kci(e, 0, on_invalid="nan")
    np.testing.assert_allclose(maps["kci"], expect, atol=1e-12)
    scenario = tmp_path / "s.toml"
    scenario.write_text('[motion]\nstart_pose = [0.1, 0.0, 0.0]\ngoal_pose = [0.3, 0.2, -0.1]\n'
                        'duration = 3.0\navoidance_duration = 1.0\n[planner]\nfk = "exact"\n')
    plan = run(["plan", str(scenario), "--robot", str(robot_file), "--out",
                str(tmp_path / "p"), "--no-figures", "--quiet"])
    assert plan["plans"][0]["success"]
    doc = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert doc["verification"]["passed"]
    assert doc["scenario"]["robot"]["model"] == "spm-axes"
    assert load_robot(doc["scenario"]["robot"]) == ROBOT
    atlas = run(["atlas", str(scenario), "--robot", str(robot_file), "--points", "7",
                 "--pairs", "2", "--out", str(tmp_path / "a"), "--quiet"])
    assert atlas and (tmp_path / "a").is_dir()


def load_robot(table):
    from spmkit.robots import parse_robot

    return parse_robot(table).robot


# spmkit train --robot FILE.toml of an asymmetric build: the calibrated robot of
# tests/test_calibration.py::test_spmkit_calibrate_writes_a_robot_file_that_plans_and_loads


def test_a_robot_file_replaces_the_geometry_only(robot_file, tmp_path, capsys):
    # issue 32 item 6: --robot FILE dropped the scenario's [robot.body] and joint ranges
    # (no joint-range row in plan.json; "needs the masses" for simulate)
    from spmkit.planner.scenario import Scenario

    scenario = tmp_path / "machine.toml"
    scenario.write_text(
        '[robot]\nmodel = "agile-eye"\nworking_mode = 0\n'
        "joint_min = [-2.5, -2.5, -2.5]\njoint_max = [2.5, 2.5, 2.5]\n"
        "[robot.body]\nproximal_sphere = [0.04, 0.05, 0.06]\ndistal_sphere = [0.07, 0.08, 0.09]\n"
        'link_radius = 0.003\nunit = "m"\ndensity = 2700.0\ngravity = [0.0, 0.0, -9.81]\n'
        "[motion]\nstart_pose = [0.1, 0.0, 0.0]\ngoal_pose = [0.3, 0.2, -0.1]\n"
        'duration = 3.0\n[planner]\nfk = "exact"\n')
    from spmkit.robots import load_spec

    s = Scenario.from_file(scenario, robot=load_spec(robot_file))
    assert s.robot == ROBOT  # the file's geometry
    own = Scenario.from_file(scenario)
    assert s.joint_range == own.joint_range and s.body == own.body  # the scenario's machine
    assert s.body.has_masses
    plan = run(["plan", str(scenario), "--robot", str(robot_file), "--out",
                str(tmp_path / "p"), "--no-figures", "--quiet"])
    assert plan["plans"][0]["success"]
    doc = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert load_robot(doc["scenario"]["robot"]) == ROBOT
    rows = doc["verification"]["constraints"]
    assert rows["joint_range"]["certified_min_margin"] > 0
    assert rows["interference"]["certified_min_margin"] > 0
    assert doc["scenario"]["robot"]["joint_min"] == [-2.5, -2.5, -2.5]
    pytest.importorskip("mujoco")
    sim = main(["simulate", str(scenario), "--robot", str(robot_file), "--out",
                str(tmp_path / "sim"), "--quiet"])
    assert sim == 0, capsys.readouterr().err
