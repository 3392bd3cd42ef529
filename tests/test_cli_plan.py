"""spmkit plan / view / figures / singularities end to end, and every error path."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import BASE_SCENARIO
from conftest import run_main as run

from spmkit import Scenario, plan
from spmkit.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_scenario.toml"


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan")
    assert main(["plan", "--out", str(out), "--quiet"]) == 0
    return out


def test_plan_writes_everything_and_agrees_with_the_api(planned):
    names = {p.name for p in planned.iterdir()}
    for f in ("trajectory.csv", "trajectory.json", "trajectory_ros.yaml", "trajectory.npz",
              "plan.json", "report.html", "fig12_path_euler.png", "fig12_path_euler.svg",
              "kci_clearance.png", "joint_curves.png", "fig10_detour_1.png"):
        assert f in names, f
    assert not [n for n in names if n.endswith(".tmp")]
    doc = json.loads((planned / "plan.json").read_text())
    api = plan(Scenario.from_file(PAPER))
    assert doc["success"] and doc["fk"] == "neural"
    assert [d["L"] for d in doc["detours"]] == [d.amplitude for d in api.detours]
    np.testing.assert_allclose([[d["alpha"], d["beta"], d["gamma"]] for d in doc["detours"]],
                               [d.weights for d in api.detours], atol=1e-12)
    assert doc["metadata"]["robot"]["model"] == "agile-eye" and doc["metadata"]["spmkit_version"]
    csv = np.loadtxt(planned / "trajectory.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(csv[:, 1:4], api.trajectory.at(csv[:, 0]), atol=1e-12)
    html = (planned / "report.html").read_text()
    assert "feasible, verified" in html and "spmkit-robot" in html and "data:image/png" in html


def test_batch_in_parallel(tmp_path, capsys):
    folder = tmp_path / "batch"
    folder.mkdir()
    for name in ("a", "b"):
        shutil.copy(PAPER, folder / f"{name}.toml")
    code, out, _ = run(capsys, "plan", folder, "--out", tmp_path / "o", "--jobs", "2",
                       "--no-figures", "--json", "--fk", "exact")
    assert code == 0
    rows = json.loads(out)["plans"]
    assert [Path(r["out"]).name for r in rows] == ["a", "b"] and all(r["success"] for r in rows)
    assert (tmp_path / "o" / "b" / "plan.json").is_file()


BASE = BASE_SCENARIO


@pytest.mark.parametrize("text, code, message", [
    ("this is not toml = = =", 2, "not valid TOML"),
    (BASE + "\n[planner]\nturbo = true\n", 2, "planner.turbo: unknown key"),
    (BASE.replace("duration = 4.0", "duration = nan"), 2, "motion.duration: must be finite"),
    (BASE.replace("start = [1.3206, -0.0337, -1.1890]",
                  "start_pose = [1.5707963267948966, 0.4, 0.0]"), 2, "motion.start_pose"),
    (BASE + '\n[[obstacles]]\nname = "wall"\ncenter = [-0.7664, 1.0792, 0.7817]\nradius = 0.3\n'
     '[planner]\nfk = "exact"\namplitudes = [10.0]\n', 1, "no feasible plan"),
])
def test_error_paths_one_line_no_traceback(tmp_path, text, code, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "spmkit", "plan", str(p), "--out", str(out),
                          "--no-figures", "--quiet"], capture_output=True, text=True)
    assert res.returncode == code, res.stderr
    assert "Traceback" not in res.stderr and res.stderr.count("\n") == 1
    assert message in res.stderr
    if code == 2:
        assert not out.exists()  # invalid input: nothing written
    else:
        assert json.loads((out / "plan.json").read_text())["success"] is False


def test_missing_scenario_file(capsys, tmp_path):
    code, _, err = run(capsys, "plan", tmp_path / "nope.toml")
    assert code == 2 and "no such scenario file" in err


def test_view_prints_the_page(planned, capsys):
    code, out, _ = run(capsys, "view", planned, "--no-browser")
    assert code == 0 and out.strip().startswith("file://") and out.strip().endswith("report.html")
    code, _, err = run(capsys, "view", planned / "nothing-here", "--no-browser")
    assert code == 2 and "no report.html" in err


def test_figures_and_singularity_map(tmp_path, capsys):
    code, out, _ = run(capsys, "figures", "--out", tmp_path / "f", "--json")
    assert code == 0
    names = {Path(p).name for p in json.loads(out)["figures"]}
    for k in range(3, 13):
        assert any(n.startswith(f"fig{k:02d}") and n.endswith(".png") for n in names), k
    # Fig. 11 of the paper is the procedure's flowchart; the joint curves are named as such
    assert {"fig11_procedure.png", "joint_curves.png"} <= names
    assert not any(n.startswith("fig11_joint") for n in names)
    # a complete set with its manifest (the output transaction), nothing else in the folder
    manifest = json.loads((tmp_path / "f" / "manifest.json").read_text())
    assert set(manifest["files"]) == {p.name for p in (tmp_path / "f").iterdir()} - {
        "manifest.json"} == names
    code, out, _ = run(capsys, "singularities", "--out", tmp_path / "s", "--points", "41",
                       "--json", "--quiet")
    assert code == 0
    z = np.load(tmp_path / "s" / "kci_map.npz")
    assert z["kci"].shape == (41, 41) and 0 <= z["kci"].min() < z["kci"].max() <= 1


_PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
_BLOCKS = [(page, k, block) for page in _PAGES
           for k, block in enumerate(__import__("re").findall(r"```python\n(.*?)```",
                                                               page.read_text(), __import__(
                                                                   "re").S))]


@pytest.mark.parametrize(("page", "k", "code"), _BLOCKS,
                         ids=[f"{p.relative_to(ROOT)}#{k}" for p, k, _ in _BLOCKS])
def test_every_python_block_of_the_readme_and_the_docs_runs(page, k, code, tmp_path):
    # issue 32 item 16: a newcomer ran every block; the calibration page's used names it
    # never defined.  Each block runs as it is, from the repository's root
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=300,
                         env={**os.environ, "MPLBACKEND": "Agg", "TMPDIR": str(tmp_path)})
    assert res.returncode == 0, res.stderr[-3000:]


def test_the_user_guides_scenario_plans(tmp_path, capsys):
    import re

    guide = (ROOT / "docs" / "user_guide" / "scenarios.md").read_text()
    toml = re.search(r"```toml\n(.*?)```", guide, re.S).group(1)
    p = tmp_path / "readme.toml"
    p.write_text(toml)
    code, out, _ = run(capsys, "plan", p, "--out", tmp_path / "o", "--no-figures", "--json")
    assert code == 0
    row = json.loads(out)["plans"][0]
    assert row["success"] and row["detours"] and row["min_clearance"] >= 0.5 * np.pi / 180


def test_the_report_names_the_closest_item_and_both_paths_margins(tmp_path):
    # issue 32 item 15: "KCI below 0.2 at t = 5 s" on a plan whose KCI margin was positive;
    # an empty "Figures" heading without figures; the obstacles row left the straight
    # path's margin blank although it entered a ball
    from spmkit import Scenario, plan
    from spmkit.metrics import center_distances
    from spmkit.report.html import render_report
    from spmkit.report.outputs import plan_document

    s = Scenario.from_file(ROOT / "examples" / "paper_scenario.toml").with_options(fk="exact")
    r = plan(s)
    assert r.success
    page = render_report(plan_document(r), [])
    assert "closest to its bound" in page and "worst (planned)" not in page
    assert "KCI below" not in page.split("Constraints")[-1].split("Motion limits")[0]
    assert "<h2>Figures</h2>" not in page
    # the balls row: the straight path's margin, as the straight path's poses give it
    base = r.scenario.trajectory()
    t = np.linspace(0, base.duration, 20001)
    poses = s.robot.fk_path(base.at(t), s.initial_pose)
    d = center_distances(poses, s.ball_centers, "euler") - s.ball_radii
    row = r.baseline.constraints["balls"]
    assert row["min_margin"] < 0  # the premise: the straight path enters a ball
    assert abs(row["min_margin"] - d.min()) < 2e-3  # (sampled by the verification)
    assert f"{row['min_margin']:.4g}" in page
