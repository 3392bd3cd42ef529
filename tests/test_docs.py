"""The documentation site builds with warnings as errors, lists every public name and
shows a figure for every example (the build runs the examples)."""

import importlib
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("sphinx_gallery")
pytest.importorskip("pydata_sphinx_theme")

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("[0-9][0-9]_*.py"))


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    res = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html",
                          str(ROOT / "docs"), str(out)], capture_output=True, text=True,
                         timeout=900, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    return out


def test_the_site_builds_with_warnings_as_errors(site):
    for page in ("index", "getting_started", "method", "results", "api",
                 "user_guide/scenarios", "user_guide/batches", "auto_examples/index"):
        assert (site / f"{page}.html").is_file(), page


def test_the_api_reference_lists_every_public_name(site):
    sys.path.insert(0, str(ROOT / "docs"))
    try:
        conf = importlib.import_module("conf")
    finally:
        sys.path.remove(str(ROOT / "docs"))
    assert set(conf.PUBLIC) <= set(conf.MODULES)
    for name in conf.MODULES:
        page = (site / "generated" / f"{name}.html").read_text()
        mod = importlib.import_module(name)
        for item in mod.__all__:
            # documented there (an anchor with its full name) or linked to its home page
            assert f'id="{name}.{item}"' in page or f">{item}<" in page, (name, item)


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_has_a_gallery_page_with_a_figure(site, script):
    page = (site / "auto_examples" / f"{script.stem}.html").read_text()
    assert f"sphx_glr_{script.stem}_001.png" in page
    assert (site / "_images" / f"sphx_glr_{script.stem}_001.png").stat().st_size > 10_000


#: The core of the public API: these docstrings must have every numpydoc section that
#: applies (each parameter documented, a Returns section), beyond what the build checks
#: for every public name (a docstring, a summary line, no wrong type names).
CORE = [
    "spmkit.robots.get",
    *[f"spmkit.robots.base.SphericalManipulator.{m}" for m in (
        "leg_vectors", "jacobians", "kci", "kci_from_joints", "distance_to_singularity",
        "determinants", "singularity_type", "fk_path", "refine_fk")],
    "spmkit.robots.agile_eye.AgileEye.ik", "spmkit.robots.agile_eye.AgileEye.fk",
    "spmkit.robots.agile_eye.AgileEye.distance_to_singularity",
    "spmkit.robots.general.SphericalParallelManipulator.ik",
    "spmkit.robots.general.SphericalParallelManipulator.fk",
    "spmkit.planner.plan",
    "spmkit.planner.scenario.Scenario.from_file", "spmkit.planner.scenario.Scenario.from_dict",
    "spmkit.trajectory.joint.JointTrajectory.sample",
    "spmkit.trajectory.joint.JointTrajectory.times",
    *[f"spmkit.neural.fk.NeuralFK.{m}" for m in ("predict", "solve", "in_domain", "save",
                                                   "load", "train")],
    *[f"spmkit.atlas.{f}" for f in ("workspace_map", "feasibility", "sweep_grid",
                                     "geometry_sweep")],
    *[f"spmkit.rotations.{f}" for f in ("wrap_angle", "wrap_half_angle", "euler_to_matrix",
                                         "matrix_to_euler", "matrix_geodesic_distance",
                                         "geodesic_distance", "axis_angle_matrix", "cross",
                                         "euler_to_quaternion", "quaternion_to_matrix",
                                         "rotvec_compose")],
    *[f"spmkit.planner.metrics.{f}" for f in ("ball_distance", "center_distances",
                                                "pose_distance")],
    *[f"spmkit.planner.result.{f}" for f in ("via_points", "path_statistics", "report_paths")],
    *[f"spmkit.trajectory.joint.JointTrajectory.{m}" for m in ("derivatives", "with_detours")],
    "spmkit.trajectory.joint.Detour.gain",
    *[f"spmkit.calibration.{f}" for f in ("calibrate", "orientation_errors",
                                           "robot_from_parameters")],
    "spmkit.calibration.CalibrationResult.intervals",
]


@pytest.mark.parametrize("name", CORE)
def test_core_docstrings_document_every_parameter_and_the_result(name):
    numpydoc_validate = pytest.importorskip("numpydoc.validate")
    errors = [(code, msg) for code, msg in numpydoc_validate.validate(name)["errors"]
              if code in ("GL08", "PR01", "PR02", "RT01", "SS01", "PR06")]
    assert not errors, errors
