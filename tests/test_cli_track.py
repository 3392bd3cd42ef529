"""spmkit track end to end: the files it writes, what they hold, and its error paths."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import run_main as run

from spmkit import Scenario
from spmkit.cli import main
from spmkit.metrics import center_distances
from spmkit.online import STATUSES
from spmkit.rotations import geodesic_distance

pytest.importorskip("ruckig")
ROOT = Path(__file__).resolve().parents[1]
TRACKING = ROOT / "examples" / "tracking_scenario.toml"


@pytest.fixture(scope="module")
def tracked(tmp_path_factory):
    out = tmp_path_factory.mktemp("track") / "out"
    assert main(["track", str(TRACKING), "--out", str(out), "--duration", "4.5",
                 "--quiet"]) == 0
    return out


def test_track_writes_the_trajectory_summary_figure_and_report(tracked):
    names = {p.name for p in tracked.iterdir()}
    assert {"trajectory.csv", "track.json", "tracking.png", "tracking.svg", "report.html",
            "manifest.json"} <= names
    doc = json.loads((tracked / "track.json").read_text())
    s = doc["summary"]
    assert s["periods"] == 4500 and s["rate_hz"] == 1000.0
    assert sum(s["statuses"].values()) == 4500
    assert all(v <= 1 + 1e-9 for v in s["limit_ratios"].values())
    assert doc["metadata"]["working_mode"] == 0 and "ZYX" in doc["metadata"]["convention"]
    html = (tracked / "report.html").read_text()
    assert "target_pointer" in html and "spmkit track: tracking" in html


def test_the_csv_rows_keep_every_constraint_checked_independently(tracked):
    s = Scenario.from_file(TRACKING)
    header = (tracked / "trajectory.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(tracked / "trajectory.csv", delimiter=",", skiprows=1)
    col = {n: i for i, n in enumerate(header)}
    assert data.shape == (4500, len(header))
    q = data[:, [col[f"theta{j}"] for j in (1, 2, 3)]]
    v = data[:, [col[f"velocity{j}"] for j in (1, 2, 3)]]
    pose = data[:, [col[f"pose_{a}"] for a in ("phi", "theta", "psi")]]
    assert (np.abs(v) <= s.limits.max_velocity * (1 + 1e-9)).all()
    # the CSV's poses are the FK of its joints (12 significant digits)
    every = s.robot.fk(q[::50])
    gap = geodesic_distance(every, pose[::50, None]).min(axis=1)
    assert gap.max() < 1e-9
    d = center_distances(pose, s.ball_centers, "euler") - s.ball_radii
    assert d.min() >= s.options.clearance - 1e-9
    assert set(np.unique(data[:, col["status_code"]]).astype(int)) <= set(range(len(STATUSES)))
    kci = s.robot.kci(pose[::100], s.working_mode)
    assert kci.min() >= s.options.min_kci - 1e-9


def test_track_refuses_what_it_cannot_run(tmp_path, capsys):
    text = TRACKING.read_text()
    no_target = tmp_path / "no_target.toml"
    no_target.write_text(text[:text.index("[target]")])
    code, _, err = run(capsys, "track", no_target, "--out", tmp_path / "a")
    assert code == 2 and "no [target]" in err and len(err.strip().splitlines()) == 1
    no_limits = tmp_path / "no_limits.toml"
    a, b = text.index("[limits]"), text.index("[[obstacles]]")
    no_limits.write_text(text[:a] + text[b:])
    code, _, err = run(capsys, "track", no_limits, "--out", tmp_path / "b")
    assert code == 2 and "max_velocity and max_acceleration" in err
    for bad in (["--rate", "0"], ["--rate", "nan"], ["--duration", "-1"],
                ["--duration", "1e9"]):
        code, _, err = run(capsys, "track", TRACKING, "--out", tmp_path / "c", *bad)
        assert code == 2 and len(err.strip().splitlines()) == 1, (bad, err)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "mine.txt").write_text("keep")
    code, _, err = run(capsys, "track", TRACKING, "--out", foreign, "--duration", "0.01")
    assert code == 2 and (foreign / "mine.txt").read_text() == "keep"
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_names_are_text_in_the_report(tmp_path, capsys):
    text = TRACKING.read_text().replace('name = "lamp"', 'name = "<script>alert(1)</script>"')
    path = tmp_path / "xss.toml"
    path.write_text(text)
    code, out, _ = run(capsys, "track", path, "--out", tmp_path / "o", "--duration", "0.2",
                       "--json")
    assert code == 0 and json.loads(out)["summary"]["periods"] == 200
    html = (tmp_path / "o" / "report.html").read_text()
    assert "<script>alert(1)" not in html


def test_a_tracking_scenario_needs_no_offline_motion(tmp_path, capsys):
    # issue 32 item 14 / issue 33: start = goal ("nothing to plan") and no duration or
    # avoidance_duration are a tracking scenario's; planning it says why it cannot
    text = (ROOT / "examples" / "tracking_scenario.toml").read_text()
    text = text.replace("goal_pose = [20, -15, 10]", "goal_pose = [0, 0, 0]")
    text = text.replace("duration = 2.0\n", "").replace("avoidance_duration = 1.0\n", "")
    p = tmp_path / "track.toml"
    p.write_text(text)
    s = Scenario.from_file(p)
    assert not s.moves and s.avoidance_duration == pytest.approx(s.duration / 4)
    assert main(["track", str(p), "--out", str(tmp_path / "t"), "--quiet"]) == 0
    doc = json.loads((tmp_path / "t" / "track.json").read_text())
    assert doc and (tmp_path / "t" / "trajectory.csv").is_file()
    capsys.readouterr()
    assert main(["plan", str(p), "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nothing to plan" in err
