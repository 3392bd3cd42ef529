"""The command line (spmkit.cli): one-line errors, printed names."""

import numpy as np
import pytest
from conftest import BASE_SCENARIO, cli, one_line_error, run_cli

from spmkit import AgileEye
from spmkit.cli import main
from spmkit.trajectory import JointTrajectory

START, GOAL = np.array([1.3206, -0.0337, -1.1890]), np.array([1.3461, -0.1918, -0.3439])


robot = AgileEye()


def straight_pose(t):
    """The exact pose of the straight paper path at time t (s), tracked from the start."""
    tr = JointTrajectory(START, GOAL, 4.0)
    return robot.fk_path(tr.at(np.array([0.0, t])), robot.fk(START)[0])[-1]


def test_huge_rate_on_the_command_line_is_refused(tmp_path):
    res = cli("plan", "--rate", "1e9", "--out", tmp_path / "o")
    assert "planner.rate" in one_line_error(res) and not (tmp_path / "o").exists()


def test_command_line_values_name_their_option(tmp_path):
    assert "--rate" in one_line_error(cli("plan", "--rate", "-5", "--out", tmp_path / "o"))
    assert "--rate" in one_line_error(cli("plan", "--rate", "nan", "--out", tmp_path / "o"))
    assert "--limit" in one_line_error(cli("singularities", "--limit", "nan", "--out",
                                           tmp_path / "s"))
    assert "empty" in one_line_error(cli("plan", "--out", ""))
    assert not list(tmp_path.iterdir())


def test_an_absurd_angle_names_the_file_and_field(tmp_path):
    p = tmp_path / "big.toml"
    p.write_text(BASE_SCENARIO.replace("start = [1.3206", "start = [1e308"))
    err = one_line_error(cli("plan", p, "--out", tmp_path / "o"))
    assert str(p) in err and "motion.start[0]" in err


def test_a_long_amplitude_list_is_not_printed_whole(tmp_path):
    pose = straight_pose(2.0)
    text = (BASE_SCENARIO + f'\n[[obstacles]]\nname = "wall"\ncenter = {pose.tolist()}\n'
            f'radius = 0.3\n[planner]\nfk = "exact"\nmax_weight = 0.0001\namplitudes = '
            f'{[float(k) for k in range(1, 1001)]}\n')
    p = tmp_path / "wall.toml"
    p.write_text(text)
    err = one_line_error(cli("plan", p, "--out", tmp_path / "o", "--no-figures"), code=1)
    assert "(1000 values)" in err and len(err) < 600


def test_warnings_of_a_run_are_shown_once_after_it(monkeypatch):
    import warnings

    import spmkit.cli.view as view

    def noisy(args):
        warnings.warn("careful", UserWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(view, "run", noisy)
    with pytest.warns(UserWarning, match="careful") as record:
        assert main(["view", "anywhere"]) == 0
    assert len(record) == 1


@pytest.mark.parametrize(("argv", "message"), [
    (["atlas", "--seed", "-1", "--no-maps", "--sweep", "alpha1=90"], "--seed"),
    (["train", "--seed", "-5"], "--seed"),
    (["atlas", "--jobs", "0"], "--jobs"),
    (["atlas", "--scheduler", "tcp://127.0.0.1:1"], "give --sweep"),
])
def test_bad_seeds_jobs_and_a_lone_scheduler_are_one_line(tmp_path, capsys, argv, message):
    try:
        code = main([*argv, "--out", str(tmp_path / "o")])
    except SystemExit as exc:  # argparse's own errors exit (with our one-line message)
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "o").exists()


def test_names_cannot_drive_the_terminal_or_forge_lines(tmp_path):
    text = (BASE_SCENARIO + '\n[planner]\nfk = "exact"\n')
    text = 'name = "x\\u001b[2J\\nfake: feasible, verified"\n' + text
    p = tmp_path / "evil.toml"
    p.write_text(text)
    res = cli("plan", p, "--out", tmp_path / "o", "--no-figures")
    assert res.returncode == 0
    assert "\x1b" not in res.stdout + res.stderr
    assert not any(line.startswith("fake:") for line in res.stdout.splitlines())
    assert "\\x1b[2J\\nfake" in res.stdout


@pytest.mark.parametrize("argv, message", [
    (["ik", "1e300", "0", "0"], "beyond"),
    (["kci", "--csv", "EMPTY"], "no rows"),
    (["atlas", "--no-maps"], "nothing to do"),
])
def test_more_one_line_errors(tmp_path, capsys, argv, message):
    empty = tmp_path / "e.csv"
    empty.write_text("")
    argv = [str(empty) if a == "EMPTY" else a for a in argv]
    res = run_cli(capsys, *argv)
    assert message in one_line_error(res)
    assert "Warning" not in res.stderr
