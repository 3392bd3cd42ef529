"""Batches of scenarios (spmkit.batch, spmkit plan on a folder)."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import BASE_SCENARIO, FREE, cli, manifest_matches, one_line_error, run_cli, run_main

from spmkit.cli import main
from spmkit.cli.common import worker_count as _worker_count

ROOT = Path(__file__).resolve().parents[1]


def test_a_scenario_without_balls_plans_in_text_json_and_batch(tmp_path, capsys):
    p = tmp_path / "free.toml"
    p.write_text(FREE)
    code, out, err = run_main(capsys, "plan", p, "--out", tmp_path / "a", "--no-figures")
    assert code == 0, err
    assert "feasible, verified" in out and "no obstacles or singular points" in out
    code, out, _ = run_main(capsys, "plan", p, "--out", tmp_path / "b", "--no-figures", "--json")
    row = json.loads(out)["plans"][0]
    assert code == 0 and row["success"] and row["min_clearance"] is None
    (tmp_path / "batch").mkdir()
    for name in ("x", "y"):
        shutil.copy(p, tmp_path / "batch" / f"{name}.toml")
    code, out, _ = run_main(capsys, "plan", tmp_path / "batch", "--out", tmp_path / "c",
                       "--no-figures", "--jobs", "1")
    assert code == 0 and out.count("feasible, verified") == 2


def test_jobs_are_capped_and_zero_refused(tmp_path, capsys):
    cpus = os.cpu_count() or 1
    assert _worker_count(1000, 2) == min(2, cpus)
    assert _worker_count(-1, 50) == cpus
    assert _worker_count(3, 1) == 1
    (tmp_path / "b").mkdir()
    for name in ("a", "b"):
        (tmp_path / "b" / f"{name}.toml").write_text(FREE)
    res = cli("plan", tmp_path / "b", "--jobs", "0", "--out", tmp_path / "o")
    assert "--jobs" in one_line_error(res) and not (tmp_path / "o").exists()
    code, out, _ = run_main(capsys, "plan", tmp_path / "b", "--jobs", "1000", "--out",
                       tmp_path / "o", "--no-figures", "--json")
    assert code == 0 and [r["success"] for r in json.loads(out)["plans"]] == [True, True]


def test_a_bad_scenario_in_a_batch_is_reported_and_the_rest_planned(tmp_path):
    folder = tmp_path / "b"
    folder.mkdir()
    (folder / "a.toml").write_text(FREE)
    (folder / "b.toml").write_text(FREE.replace("duration = 4.0", "duration = -4.0"))
    (folder / "c.toml").write_text(FREE)
    res = cli("plan", folder, "--jobs", "1", "--out", tmp_path / "o", "--no-figures", "--json")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "b.toml" in res.stderr and "motion.duration" in res.stderr
    rows = json.loads(res.stdout)["plans"]
    assert [r["success"] for r in rows] == [True, False, True]
    assert "motion.duration: must be > 0" in rows[1]["error"]
    assert (tmp_path / "o" / "c" / "plan.json").is_file()
    assert not (tmp_path / "o" / "b").exists()


def test_an_interrupted_batch_leaves_the_container_as_it_was(tmp_path):
    # issue 32 item 13: the scenarios that had finished were replaced (the docs promise
    # the output folder as it was); now they wait in a staging folder, moved in at the end
    folder = tmp_path / "in"
    folder.mkdir()
    (folder / "a.toml").write_text(FREE)
    (folder / "b.toml").write_text((ROOT / "examples" / "paper_scenario.toml").read_text())
    out = tmp_path / "o"
    assert main(["plan", str(folder), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    before = {p: (out / p / "manifest.json").read_text() for p in ("a", "b")}
    (folder / "a.toml").write_text(FREE.replace("duration = 4.0", "duration = 3.0"))
    proc = subprocess.Popen([sys.executable, "-m", "spmkit", "plan", str(folder), "--out",
                             str(out), "--quiet", "--jobs", "1"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while (not list(out.glob(".spmkit-batch.*/a/manifest.json"))
           and time.monotonic() < deadline and proc.poll() is None):
        time.sleep(0.01)  # a has finished (in the staging folder); b is planning
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    if proc.returncode == 0:
        pytest.skip("the batch finished before the signal")
    assert proc.returncode == 130 and err == "spmkit: interrupted\n", err
    assert sorted(p.name for p in out.iterdir()) == ["a", "b"]  # no staging left
    assert {p: (out / p / "manifest.json").read_text() for p in ("a", "b")} == before
    for p in ("a", "b"):
        manifest_matches(out / p)
    # run to its end, both are replaced
    assert main(["plan", str(folder), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    assert (out / "a" / "manifest.json").read_text() != before["a"]
    doc = json.loads((out / "a" / "plan.json").read_text())
    assert doc["scenario"]["motion"]["duration"] == 3.0
    assert sorted(p.name for p in out.iterdir()) == ["a", "b"]


def test_a_batch_runs_again_into_the_same_folder(tmp_path, capsys):
    src = tmp_path / "in"
    src.mkdir()
    for k in range(2):
        (src / f"s{k}.toml").write_text(FREE)
    (tmp_path / "res").mkdir()
    (tmp_path / "res" / "README.txt").write_text("the user's own notes")
    for _ in range(2):
        assert main(["plan", str(src), "--out", str(tmp_path / "res"), "--no-figures",
                     "--quiet", "--jobs", "1"]) == 0
    assert (tmp_path / "res" / "README.txt").read_text() == "the user's own notes"
    assert {p.name for p in (tmp_path / "res").iterdir()} == {"README.txt", "s0", "s1"}


def test_a_bug_in_one_scenario_of_a_batch_is_its_own_row(tmp_path, capsys, monkeypatch):
    import spmkit.cli.plan as cli

    src = tmp_path / "in"
    src.mkdir()
    for name in ("a", "b"):
        (src / f"{name}.toml").write_text(FREE)
    real = cli.plan_file

    def buggy(path, *args):
        if path.stem == "a":
            raise ZeroDivisionError("boom")
        return real(path, *args)

    monkeypatch.setattr(cli, "plan_file", buggy)
    assert main(["plan", str(src), "--out", str(tmp_path / "o"), "--json", "--jobs", "1",
                 "--no-figures"]) == 2
    rows = {Path(r["scenario"]).stem: r for r in json.loads(capsys.readouterr().out)["plans"]}
    assert "internal error (ZeroDivisionError: boom)" in rows["a"]["error"]
    assert rows["b"]["success"]


def test_one_bad_file_does_not_abort_a_batch(tmp_path, capsys):
    d = tmp_path / "batch"
    d.mkdir()
    (d / "good.toml").write_text(BASE_SCENARIO + '\n[planner]\nfk = "exact"\n')
    (d / "bad.toml").write_text(BASE_SCENARIO.replace("duration = 4.0", "duration = "
                                                      + "9" * 400))
    res = run_cli(capsys, "plan", d, "--out", tmp_path / "o", "--json", "--no-figures", "--jobs",
              "1")
    assert res.returncode == 2
    rows = {Path(r["scenario"]).name: r for r in json.loads(res.stdout)["plans"]}
    assert rows["good.toml"]["success"] and rows["bad.toml"]["error"]
    assert (tmp_path / "o" / "good" / "plan.json").is_file()


def test_a_folder_with_one_scenario_writes_into_its_stem(tmp_path, capsys):
    d = tmp_path / "scenarios"
    d.mkdir()
    (d / "only.toml").write_text(BASE_SCENARIO + '\n[planner]\nfk = "exact"\n')
    res = run_cli(capsys, "plan", d, "--out", tmp_path / "o", "--no-figures")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "o" / "only" / "plan.json").is_file()
    assert not (tmp_path / "o" / "plan.json").exists()
