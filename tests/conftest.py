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


def _interruptible() -> None:
    """A pytest-xdist worker starts with SIGINT ignored: give it Python's handler back, so
    that the tests of Ctrl-C (in this process, and in the children it starts, which
    inherit an ignored signal) see what a terminal's Ctrl-C does."""
    import signal

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


_interruptible()
