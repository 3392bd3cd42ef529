"""The spmkit CLI for single poses and CSV batches (ik, fk, kci)."""

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import run_main as run

from spmkit import AgileEye, __version__
from spmkit.cli import main

robot = AgileEye()


def test_fk_json_agrees_with_api(capsys):
    code, out, _ = run(capsys, "fk", "1.3206", "-0.0337", "-1.1890", "--json")
    assert code == 0
    data = json.loads(out)
    np.testing.assert_allclose(data["assembly_modes"], robot.fk([1.3206, -0.0337, -1.1890]),
                               rtol=0, atol=0)


def test_ik_all_modes_and_degrees(capsys):
    code, out, _ = run(capsys, "ik", "10", "20", "-30", "--degrees", "--json")
    assert code == 0
    data = json.loads(out)
    assert sorted(data["joint_angles"]) == [str(m) for m in range(8)]
    for m, th in data["joint_angles"].items():
        np.testing.assert_allclose(th, robot.ik([10, 20, -30], int(m), degrees=True), atol=1e-12)
    code, out, _ = run(capsys, "ik", "0.1", "0.2", "0.3", "--mode", "5")
    assert code == 0 and out.count("mode 5:") == 1


def test_csv_batch(tmp_path, capsys, rng):
    e = rng.uniform(-1, 1, (5, 3))
    path = tmp_path / "poses.csv"
    np.savetxt(path, e, delimiter=",", header="phi,theta,psi")
    code, out, _ = run(capsys, "kci", "--csv", str(path), "--json")
    assert code == 0
    np.testing.assert_allclose(json.loads(out)["kci"], robot.kci(e), atol=0)


@pytest.mark.parametrize("argv, message", [
    (["ik", "0.1", "nan", "0.3"], "NaN"),
    (["ik", "0.1", "0.3"], "expected 3"),
    (["fk", "a", "b", "c"], "must be numbers"),
    (["kci", "--csv", "/nonexistent.csv"], "no such file"),
    (["ik", "1.5707963267948966", "0.4", "0"], "folded"),
])
def test_errors_are_one_line_with_exit_2(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("spmkit: error:") and message in err


def test_argparse_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["plan", "--fk", "magic"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1 and "invalid choice" in err


def test_console_script_version_and_no_traceback():
    exe = [sys.executable, "-m", "spmkit"]
    res = subprocess.run([*exe, "--version"], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == f"spmkit {__version__}"
    res = subprocess.run([*exe, "fk", "0", "inf", "0"], capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    res = subprocess.run([*exe, "fk", "0", "inf", "0", "--debug"], capture_output=True, text=True)
    assert res.returncode != 0 and "Traceback" in res.stderr
