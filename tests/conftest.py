import os

import numpy as np
import pytest
from hypothesis import settings

os.environ.setdefault("MPLBACKEND", "Agg")


def _share_the_imported_spmkit_with_subprocesses() -> None:
    """Tests that start ``python -m spmkit.cli`` must run the spmkit these tests import
    (under mutmut: the mutated copy, which no installation knows)."""
    from pathlib import Path

    import spmkit

    here = str(Path(spmkit.__file__).resolve().parents[1])
    paths = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    if here not in paths:
        os.environ["PYTHONPATH"] = os.pathsep.join([here, *paths])


_share_the_imported_spmkit_with_subprocesses()
settings.register_profile("spmkit", max_examples=60, deadline=None, derandomize=True)
settings.load_profile("spmkit")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def random_euler(rng, n):
    """Uniformly distributed orientations (Haar measure), as ZYX Euler angles."""
    from scipy.spatial.transform import Rotation

    return Rotation.random(n, random_state=rng).as_euler("ZYX")


#: A minimal valid scenario (the paper's joints and timing), for tests to extend.
BASE_SCENARIO = """
[motion]
start = [1.3206, -0.0337, -1.1890]
goal = [1.3461, -0.1918, -0.3439]
duration = 4.0
avoidance_duration = 1.0
"""
#: BASE_SCENARIO planned with the exact forward kinematics.
FREE = BASE_SCENARIO + '\n[planner]\nfk = "exact"\n'


def manifest_matches(folder):
    """The manifest of an output folder, checked against its files (names, sizes, SHA-256)."""
    import hashlib
    import json

    doc = json.loads((folder / "manifest.json").read_text())
    files = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
    assert files - {"manifest.json"} == set(doc["files"])
    for name, info in doc["files"].items():
        data = (folder / name).read_bytes()
        assert len(data) == info["bytes"] and hashlib.sha256(data).hexdigest() == info["sha256"]
    return doc


def _interruptible() -> None:
    """A pytest-xdist worker starts with SIGINT ignored: give it Python's handler back, so
    that the tests of Ctrl-C (in this process, and in the children it starts, which
    inherit an ignored signal) see what a terminal's Ctrl-C does."""
    import signal

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


_interruptible()


def pytest_configure(config):
    """Compile the numba kernels (the general SPM's FK, the tracker's period) once, in
    the controlling process, before the workers start: they (and every subprocess) then
    load them from numba's cache instead of each compiling them at the same time."""
    if hasattr(config, "workerinput"):
        return
    from spmkit import SphericalParallelManipulator
    from spmkit._numba import HAVE_NUMBA

    if not HAVE_NUMBA:
        return
    robot = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    robot.fk(np.zeros((2, 3)) + 0.1)  # (and the closure Newton)
    robot.refine_fk(np.zeros(3) + 0.1, np.zeros(3))
    try:
        from spmkit.online import Tracker
        from spmkit.planner.scenario import Ball, Limits
        from spmkit.robots import AgileEye, JointRange
    except ImportError:  # (the extra online is not installed)
        return
    limits = Limits(max_velocity=4.0, max_acceleration=40.0, max_jerk=800.0)
    tracker = Tracker(AgileEye(), limits, balls=(Ball((0.3, 0.0, 0.0), 0.1, "warm-up"),),
                      min_kci=0.1, joint_range=JointRange(-2.0, 2.0))
    tracker.reset(np.zeros(3), pose=np.zeros(3))
    for target in ([0.6, 0.0, 0.0], [0.35, 0.0, 0.0]):
        for _ in range(60):
            tracker.step(np.array(target), np.zeros(3))


# ------------------------------------------------------------------ the command line
def run_main(capsys, *argv):
    """``spmkit ARGV`` in this process: (exit code, stdout, stderr)."""
    from spmkit.cli import main

    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


class CliResult:
    """What a command gave, as :class:`subprocess.CompletedProcess` holds it."""

    def __init__(self, code, out, err):
        self.returncode, self.stdout, self.stderr = code, out, err


def run_cli(capsys, *argv):
    """``spmkit ARGV`` in this process (no interpreter start-up), as a CliResult."""
    return CliResult(*run_main(capsys, *argv))


def cli(*argv, timeout=180, **kw):
    """``python -m spmkit ARGV`` in a subprocess."""
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "spmkit", *map(str, argv)],
                          capture_output=True, text=True, timeout=timeout, **kw)


def one_line_error(res, code=2):
    """The one line of stderr of a command that failed with ``code``, no traceback."""
    assert res.returncode == code, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr and res.stderr.count("\n") == 1, res.stderr
    return res.stderr
