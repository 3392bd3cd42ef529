"""The compiled all-solution FK (numba kernel) against the numpy path and independent checks.

The kernel (``spmkit.robots._closure_kernel``) runs for batches of ``COMPILED_MIN``
poses or more; the numpy path of ``spmkit.robots._closure`` below.  Both must find
the same assembly modes, each closing the three legs.
"""

import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import random_euler
from scipy.spatial.transform import Rotation

from spmkit import AgileEye, SphericalParallelManipulator
from spmkit.errors import InvalidInputError
from spmkit.robots import _closure
from spmkit.rotations import euler_to_matrix, matrix_geodesic_distance

numba = pytest.importorskip("numba")

GEOMETRIES = [
    (60.0, 80.0, 40.0, 50.0),
    (45.0, 90.0, 30.0, 60.0),
    (75.0, 65.0, 55.0, 35.0),
    (90.0, 90.0, 90.0, 90.0),  # the Agile Eye's arcs: legs 2 and 3 dependent
    (102.14745356167538, 46.14053915426857, 38.17372619779783, 56.68679293490785),
]


def _legs_close(robot, theta, rot):
    """|w_i . R p_i - cos(alpha2_i)| (..., 3), computed here from the robot's axes."""
    w = robot._intermediate_axes(theta)  # (..., 3, 3): row l = leg l's w
    v = np.einsum("...ij,lj->...li", rot, robot.platform_axes)  # row l = R p_l
    return np.abs(np.sum(w * v, axis=-1) - np.cos(robot.alpha2_legs))


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_the_kernel_finds_the_modes_of_the_numpy_path(geom):
    robot = SphericalParallelManipulator(*geom, degrees=True)
    rng = np.random.default_rng(11)
    theta = np.concatenate([robot.ik(rng.normal(0, 0.4, (1500, 3)), 0, on_invalid="nan"),
                            rng.uniform(-np.pi, np.pi, (1500, 3))])
    theta = theta[np.isfinite(theta).all(-1)]
    w = robot._intermediate_axes(theta)
    a = robot._solver.solve(w, compiled=True)
    b = robot._solver.solve(w, compiled=False)
    np.testing.assert_array_equal(a.count, b.count)
    np.testing.assert_array_equal(a.degenerate, b.degenerate)
    assert a.count.sum() > len(theta)  # most poses have several modes
    mask = np.arange(a.rot.shape[1]) < a.count[:, None]
    assert np.isnan(a.rot[~mask]).all() and np.isnan(a.err[~mask]).all()
    # same modes in the same order; rotation error ~ residual x conditioning
    d = matrix_geodesic_distance(a.rot[mask], b.rot[mask])
    regular = np.abs(a.det_j[mask]) > 1e-3
    assert d[regular].max(initial=0) < 1e-11
    assert d.max(initial=0) < 1e-8
    np.testing.assert_allclose(a.det_j[mask], b.det_j[mask], atol=1e-9)
    np.testing.assert_allclose(a.det_k[mask], b.det_k[mask], atol=1e-9)
    # each one closes the legs (independently recomputed), sorted away from R = I
    assert _legs_close(robot, theta[np.nonzero(mask)[0]], a.rot[mask]).max() < 1e-12
    # by decreasing trace (increasing angle from R = I); traces that agree to
    # SORT_QUANTUM sort by the entries
    trace = np.trace(a.rot, axis1=-2, axis2=-1)
    pairs = mask[:, 1:]  # (both of each consecutive pair are solutions)
    assert (trace[:, :-1][pairs] - trace[:, 1:][pairs] >= -2 * _closure.SORT_QUANTUM).all()


def test_close_modes_are_kept_apart_and_copies_merged_by_the_kernel_too():
    # issue 22 item 6: 6 modes where two are 3e-5 rad apart (not 7), and genuine twins
    # 1.5e-7 rad apart (det J = +-9.4e-8): two modes, not one
    cases = [((102.14745356167538, 46.14053915426857, 38.17372619779783, 56.68679293490785),
              (1.0481118994706309, -2.3636269551353526, -2.366029274378757), 6),
             ((74.38319313879781, 52.38509575922219, 106.54026815951953, 70.04746955359512),
              (0.7420845694246618, -3.0318320734804125, 2.0366357780985522), 4)]
    for geom, th, modes in cases:
        robot = SphericalParallelManipulator(*geom, degrees=True)
        w = robot._intermediate_axes(np.array([th]))
        for compiled in (True, False):
            sol = robot._solver.solve(w, compiled=compiled)
            assert sol.count[0] == modes
            assert _legs_close(robot, np.array(th), sol.rot[0, :modes]).max() < 1e-12


def test_a_large_batch_gives_what_each_pose_gives_alone():
    robot = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    rng = np.random.default_rng(5)
    theta = rng.uniform(-np.pi, np.pi, (2 * _closure.COMPILED_MIN + 7, 3))
    near = rng.normal(0, 0.5, theta.shape)
    big, count = robot.fk(theta, return_count=True)  # the kernel
    picked = robot.fk(theta, near=near, on_invalid="nan")
    _, every_count = robot.fk(theta, include_singular=True, return_count=True)
    for k in range(0, len(theta), 97):  # one pose at a time: the numpy path
        sol, c = robot.fk(theta[k], return_count=True)
        assert c == count[k]
        np.testing.assert_allclose(big[k], sol, atol=1e-9)
        assert every_count[k] >= c
        one = robot.fk(theta[k], near=near[k], on_invalid="nan")
        np.testing.assert_allclose(picked[k], one, atol=1e-9)
        if c:  # the pick is the mode nearest to ``near``
            rot = Rotation.from_euler("ZYX", sol[:c]).as_matrix()
            ref = Rotation.from_euler("ZYX", near[k]).as_matrix()
            best = sol[np.argmin(matrix_geodesic_distance(rot, ref))]
            np.testing.assert_allclose(one, best, atol=1e-12)


def test_the_agile_eye_through_the_kernel_is_its_closed_form():
    # as test_general_spm's check (400 poses, the numpy path), with 1200 (the kernel)
    from test_general_spm import _agile_frames

    ae, spm = AgileEye(), SphericalParallelManipulator.agile_eye()
    qb, qp = _agile_frames(spm)
    e_ae = random_euler(np.random.default_rng(4), 1200)
    e_gen = Rotation.from_matrix(qb @ euler_to_matrix(e_ae) @ qp.T).as_euler("ZYX")
    sols_gen, count = spm.fk(spm.ik(e_gen, 0), return_count=True)
    assert (count == 4).all()
    mapped = qb @ euler_to_matrix(ae.fk(ae.ik(e_ae, 0))) @ qp.T
    d = matrix_geodesic_distance(euler_to_matrix(sols_gen[:, :4])[:, :, None], mapped[:, None])
    assert (d.min(axis=-1) < 1e-10).all() and (d.min(axis=-2) < 1e-10).all()
    _, count = spm.fk(spm.ik(e_gen, 0), include_singular=True, return_count=True)
    assert (count == 8).all()  # and the 4 folded lock-ups on request


def test_nan_and_degenerate_axes_have_no_isolated_mode():
    robot = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    w = robot._intermediate_axes(np.zeros((_closure.COMPILED_MIN, 3)))
    w[3] = np.nan
    for compiled in (True, False):
        sol = robot._solver.solve(w, compiled=compiled)
        assert sol.count[3] == 0 and not sol.degenerate[3]
        assert (sol.count[4:] == sol.count[4]).all() and sol.count[4] > 0
    # the Agile Eye's arcs at the home joints: a continuum of poses (F vanishes
    # identically), beside isolated modes at other joints
    spm = SphericalParallelManipulator(90, 90, 90, 90, degrees=True)
    w = spm._intermediate_axes(np.array([[0.1, 0.2, 0.3], [0.0, 0.0, 0.0], [0.3, -0.2, 0.1]]))
    for compiled in (True, False):
        sol = spm._solver.solve(w, compiled=compiled)
        assert sol.degenerate.tolist() == [False, True, False]
        assert sol.count[1] == 0


def test_threads_give_the_same_bits_and_the_setting_is_checked(monkeypatch):
    robot = SphericalParallelManipulator(75, 65, 55, 35, degrees=True)
    theta = np.random.default_rng(9).uniform(-3, 3, (3 * _closure.THREAD_MIN, 3))
    monkeypatch.setenv("SPMKIT_NUM_THREADS", "1")
    one = robot.fk(theta)
    monkeypatch.setenv("SPMKIT_NUM_THREADS", "3")
    assert _closure.threads() == 3
    np.testing.assert_array_equal(robot.fk(theta), one)
    for bad in ("0", "-2", "two", "1.5"):
        monkeypatch.setenv("SPMKIT_NUM_THREADS", bad)
        with pytest.raises(InvalidInputError, match="SPMKIT_NUM_THREADS"):
            robot.fk(theta)
    monkeypatch.delenv("SPMKIT_NUM_THREADS")
    assert _closure.threads() >= 1


def test_with_numba_disabled_the_numpy_path_runs(tmp_path):
    # NUMBA_DISABLE_JIT=1 would run the kernel interpreted (hours for 10^6 poses): the
    # numpy path runs instead, and gives the same modes
    code = ("import numpy as np, time\n"
            "from spmkit import SphericalParallelManipulator as S\n"
            "from spmkit.robots import _closure\n"
            "r = S(60, 80, 40, 50, degrees=True)\n"
            "th = np.random.default_rng(0).uniform(-3, 3, (3000, 3))\n"
            "t = time.perf_counter(); out = r.fk(th); dt = time.perf_counter() - t\n"
            "assert _closure._kernel() is None\n"
            "np.save({!r}, out)\n"
            "print(dt)\n").format(str(tmp_path / "out.npy"))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    assert res.returncode == 0, res.stderr
    assert float(res.stdout) < 30  # numpy speed (interpreted loops: minutes)
    robot = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    th = np.random.default_rng(0).uniform(-3, 3, (3000, 3))
    np.testing.assert_allclose(np.load(tmp_path / "out.npy"), robot.fk(th), atol=1e-8)


def test_modes_of_equal_angle_come_in_one_order_on_both_paths():
    # symmetric poses and geometries give pairs of modes at the same angle from R = I
    # (to 12 digits): their order must not depend on which path solved them
    cases = [((60, 80, 40, 50), np.array([[-1.0, 0.0, 1.0], [0.5, 0.5, 0.5], [2.0, 1.0, 0.0]])),
             ((90, 90, 90, 0), np.random.default_rng(8).uniform(-3, 3, (40, 3)))]
    for geom, theta in cases:
        robot = SphericalParallelManipulator(*geom, degrees=True)
        batch = np.tile(theta, (_closure.COMPILED_MIN // len(theta) + 1, 1))
        big = robot.fk(batch)[:len(theta)]  # the kernel
        for k in range(len(theta)):
            np.testing.assert_allclose(big[k], robot.fk(theta[k]), atol=1e-9)
