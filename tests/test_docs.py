"""The documentation site builds with warnings as errors, lists every public name and
shows a figure for every example: the build runs the examples (the only place the tests
run them), and every example output the pages quote is what the example prints."""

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


def test_there_are_examples():
    assert len(EXAMPLES) >= 11


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_has_a_gallery_page_with_a_figure(site, script):
    # the build ran it (the gallery is where the examples run: a failing one fails the
    # build), and it printed what it measured
    assert _printed(site, script.stem), script.name
    page = (site / "auto_examples" / f"{script.stem}.html").read_text()
    assert f"sphx_glr_{script.stem}_001.png" in page
    assert (site / "_images" / f"sphx_glr_{script.stem}_001.png").stat().st_size > 10_000


#: every quoted output: ``<!-- output of examples/NAME.py -->`` before a fenced block
_QUOTE = __import__("re").compile(r"<!-- output of examples/(\w+)\.py -->\s*\n\s*```\n(.*?)```",
                                  __import__("re").S)
_QUOTES = [(page, stem, block) for page in [ROOT / "README.md", *sorted((ROOT / "docs").rglob(
    "*.md"))] for stem, block in _QUOTE.findall(page.read_text())]


def _printed(site, stem):
    """The lines an example printed, as the gallery page shows them (the build ran it)."""
    import html
    import re

    page = (site / "auto_examples" / f"{stem}.html").read_text()
    blocks = re.findall(r'class="sphx-glr-script-out[^"]*".*?<pre>(.*?)</pre>', page, re.S)
    text = html.unescape(re.sub(r"<[^>]+>", "", "\n".join(blocks)))
    return {line.strip() for line in text.splitlines() if line.strip()}


def test_there_are_quoted_outputs():
    assert {stem for _, stem, _ in _QUOTES} >= {"04_plan_paper_scenario", "10_dynamics",
                                                 "11_tracking"}


@pytest.mark.parametrize(("page", "stem", "block"), _QUOTES,
                         ids=[f"{p.relative_to(ROOT)}:{s}" for p, s, _ in _QUOTES])
def test_quoted_example_output_is_what_the_example_prints(site, page, stem, block):
    # issue 32 item 10: figures drifted from the code (0.700 s quoted, 0.588 s printed);
    # a quoted line is one the example prints in this build, character for character
    printed = _printed(site, stem)
    assert printed, stem
    for line in block.splitlines():
        if line.strip():
            assert line.strip() in printed, (str(page), line.strip(), sorted(printed))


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
    *[f"spmkit.metrics.{f}" for f in ("ball_distance", "center_distances",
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
