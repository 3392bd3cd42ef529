"""Output folders (spmkit._io): transactions, locks, interruptions."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import FREE, manifest_matches, one_line_error, run_cli, run_main

from spmkit import Scenario, plan
from spmkit.cli import main
from spmkit.errors import OutputError

ROOT = Path(__file__).resolve().parents[1]


PAPER = ROOT / "examples" / "paper_scenario.toml"


def test_a_new_plan_leaves_no_stale_file(tmp_path):
    from spmkit.report.outputs import write_plan_outputs

    out = tmp_path / "o"
    write_plan_outputs(plan(Scenario.from_file(PAPER), fk="exact"), out)
    assert (out / "fig10_detour_3.png").is_file()
    manifest_matches(out)
    write_plan_outputs(plan(Scenario.from_dict(__import__("tomllib").loads(FREE))), out)
    assert not list(out.glob("fig10_detour_*"))
    manifest_matches(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no temporary folder left


def test_output_folders_that_spmkit_did_not_write_are_refused(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep me")
    p = tmp_path / "free.toml"
    p.write_text(FREE)
    for out, what in ((mine, "did not write"), ("", "empty"), (p, "not a folder")):
        code, _, err = run_main(capsys, "plan", p, "--out", out)
        assert code == 2 and what in err
    assert (mine / "thesis.tex").read_text() == "keep me"
    with pytest.raises(OutputError):
        from spmkit._io import check_output_folder

        check_output_folder(mine)


def test_two_runs_into_one_folder_leave_one_complete_set(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(FREE)
    b.write_text(FREE.replace("duration = 4.0", "duration = 3.0"))
    out = tmp_path / "o"
    procs = [subprocess.Popen([sys.executable, "-m", "spmkit", "plan", str(p), "--out",
                               str(out), "--quiet"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for p in (a, b)]
    errs = [pr.communicate(timeout=180)[1] for pr in procs]
    assert [pr.returncode for pr in procs] == [0, 0], errs
    manifest_matches(out)
    doc = json.loads((out / "plan.json").read_text())
    csv = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert csv[-1, 0] == doc["scenario"]["motion"]["duration"]  # files of one run
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.toml", "b.toml", "o"]


@pytest.mark.parametrize(("when", "signum", "code", "line"), [
    ("planning", signal.SIGINT, 130, "spmkit: interrupted\n"),
    ("writing", signal.SIGINT, 130, "spmkit: interrupted\n"),
    ("writing", signal.SIGTERM, 143, "spmkit: terminated\n")])
def test_ctrl_c_prints_one_line_and_leaves_nothing(tmp_path, when, signum, code, line):
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "spmkit", "plan", "--out", str(out),
                             "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    if when == "planning":
        time.sleep(1.5)
    else:  # wait until the run writes its temporary folder
        while not list(tmp_path.glob(".o.*")) and time.monotonic() < deadline:
            time.sleep(0.01)
    proc.send_signal(signum)
    err = proc.communicate(timeout=60)[1]
    if proc.returncode == 0:  # finished before the signal: nothing to test on this machine
        pytest.skip("the run finished before the signal")
    assert proc.returncode == code and err == line, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc (Linux)")
def test_an_unwritable_out_is_refused_before_any_work(capsys):
    # issue 32 item 14: found after the work, with errno text naming a temporary folder
    for out in ("/proc/spmkit-out", "/proc/spmkit/deeper/out"):
        t0 = time.perf_counter()
        code, _, err = run_main(capsys, "plan", "--out", out)
        assert code == 2 and err.count("\n") == 1 and "cannot be written" in err, err
        assert out in err and ".tmp" not in err
        assert time.perf_counter() - t0 < 5  # (no plan: the bundled one takes longer)
    code, _, err = run_main(capsys, "track", ROOT / "examples" / "tracking_scenario.toml", "--out",
                       "/proc/spmkit-track")
    assert code == 2 and "cannot be written" in err


@pytest.mark.parametrize("where", ["folder", "file"])
def test_a_ctrl_c_just_after_the_temporary_is_made_leaves_nothing(tmp_path, monkeypatch,
                                                                   where):
    # the signal lands right after mkdtemp/mkstemp made its entry, while Python code still
    # runs before the clean-up is armed (the window a CI run once hit)
    import tempfile

    from spmkit._io import atomic_write, output_transaction

    name = "mkdtemp" if where == "folder" else "mkstemp"
    real = getattr(tempfile, name)

    def make_then_signal(*args, **kwargs):
        made = real(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # Python code: an unheld handler would raise here
        return made

    monkeypatch.setattr(tempfile, name, make_then_signal)
    with pytest.raises(KeyboardInterrupt):
        if where == "folder":
            with output_transaction(tmp_path / "o") as tmp:
                (tmp / "a.txt").write_text("x")
        else:
            atomic_write(tmp_path / "a.txt", lambda f: f.write("x"))
    assert list(tmp_path.iterdir()) == []


def test_a_ctrl_c_that_waits_at_the_swap_leaves_the_old_folder(tmp_path, monkeypatch):
    # a signal that arrives while the swap waits for the lock acts before the commit
    import fcntl

    from spmkit import _io

    with _io.output_transaction(tmp_path / "o") as tmp:
        (tmp / "a.txt").write_text("old")
    real = fcntl.flock

    def flock_then_signal(fd, op):
        real(fd, op)
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(_io.fcntl, "flock", flock_then_signal)
    with pytest.raises(KeyboardInterrupt):
        with _io.output_transaction(tmp_path / "o") as tmp:
            (tmp / "a.txt").write_text("new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]
    assert (tmp_path / "o" / "a.txt").read_text() == "old"


def test_a_folder_with_someone_elses_manifest_or_added_files_is_not_replaced(tmp_path):
    from spmkit._io import check_output_folder, output_transaction
    from spmkit.errors import OutputError

    web = tmp_path / "web"
    web.mkdir()
    (web / "manifest.json").write_text("{}")  # a web app's, not spmkit's
    (web / "index.html").write_text("precious")
    with pytest.raises(OutputError, match="not one spmkit wrote"):
        check_output_folder(web)
    out = tmp_path / "o"
    with output_transaction(out) as tmp:
        (tmp / "a.txt").write_text("x")
    check_output_folder(out)  # spmkit's own folder: replaceable
    (out / "notes.txt").write_text("mine")  # added by the user since
    with pytest.raises(OutputError, match="does not list"):
        check_output_folder(out)
    assert main(["atlas", "--no-maps", "--sweep", "alpha1=90", "--samples", "16",
                 "--out", str(web)]) == 2
    assert (web / "index.html").read_text() == "precious"


def test_a_scenario_file_whose_name_is_dots_is_refused(tmp_path, capsys):
    src = tmp_path / "in"
    src.mkdir()
    (src / "..toml").write_text(FREE)
    (src / "a.toml").write_text(FREE)
    assert main(["plan", str(src / "..toml"), str(src / "a.toml"), "--out",
                 str(tmp_path / "o")]) == 2
    assert "folder name" in capsys.readouterr().err


def test_ctrl_c_while_waiting_for_the_folder_lock_acts_at_once(tmp_path):
    import fcntl

    lock = os.open(tmp_path, os.O_RDONLY)
    fcntl.flock(lock, fcntl.LOCK_EX)  # another run is swapping its folder in
    try:
        proc = subprocess.Popen([sys.executable, "-m", "spmkit", "plan", "--out",
                                 str(tmp_path / "o"), "--no-figures", "--quiet", "--fk",
                                 "exact"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                text=True)
        deadline = time.monotonic() + 120
        # the manifest is the last file written before the swap waits for the lock
        while not list(tmp_path.glob(".o.*/manifest.json")) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()[1]
            time.sleep(0.02)
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        err = proc.communicate(timeout=10)[1]  # acts at once, with the lock still held
    finally:
        os.close(lock)
    assert proc.returncode == 130 and err == "spmkit: interrupted\n", err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", [["singularities", "--points", "5"], ["figures"]])
def test_figures_and_singularities_never_overwrite_a_foreign_folder(tmp_path, capsys, command):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    res = run_cli(capsys, *command, "--out", foreign)
    assert "did not write" in one_line_error(res)
    assert (foreign / "notes.txt").read_text() == "keep me"


def test_singularities_write_a_complete_set_and_replace_their_own(tmp_path, capsys):
    # (figures: test_cli_plan.test_figures_and_singularity_map checks its manifest)
    out = tmp_path / "o"
    for _ in range(2):  # the second run replaces the first's folder
        res = run_cli(capsys, "singularities", "--points", "5", "--out", out, "--quiet")
        assert res.returncode == 0, res.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert set(manifest["files"]) == {p.name for p in out.iterdir()} - {"manifest.json"}


def test_a_large_foreign_folder_is_refused_without_a_walk(tmp_path):
    big = tmp_path / "big"
    big.mkdir()
    for k in range(200):
        sub = big / f"d{k}"
        sub.mkdir()
        for j in range(100):
            (sub / f"f{j}").touch()
    from spmkit._io import check_output_folder
    from spmkit.errors import OutputError

    t0 = time.perf_counter()
    with pytest.raises(OutputError, match="did not write"):
        check_output_folder(big)
    assert time.perf_counter() - t0 < 0.05  # the 20000 files are never listed


def test_an_out_symlink_is_refused(tmp_path, capsys):
    target = tmp_path / "real"
    target.mkdir()
    link = tmp_path / "link"
    link.symlink_to(target)
    res = run_cli(capsys, "plan", "--out", link, "--fk", "exact", "--no-figures")
    assert "symbolic link" in one_line_error(res)
    assert link.is_symlink()


@pytest.mark.parametrize("delay", [0.15, 0.3, 0.45, 0.6])
def test_ctrl_c_during_start_up_is_one_line(tmp_path, delay):
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "spmkit", "plan", "--out",
                             str(tmp_path / "o"), "--quiet"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    if proc.returncode == 0:
        pytest.skip("finished first")
    if proc.returncode == -signal.SIGINT and "_entry" not in err:
        # on a loaded machine the signal can arrive while the interpreter itself is still
        # starting (runpy importing the package, before any spmkit code has run and can
        # handle it): nothing of spmkit's to test
        pytest.skip("the signal came before spmkit's first line ran")
    assert proc.returncode == 130 and err == "spmkit: interrupted\n", err
