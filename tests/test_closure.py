"""The closure core (:mod:`spmkit.robots.closure`): the all-solution FK against the numpy
reference and independent checks, the closure Newton and the regularity test.

The compiled kernel is the one implementation (interpreted, with the same arithmetic,
under ``NUMBA_DISABLE_JIT``); ``closure_reference`` is spmkit's earlier vectorised numpy
path, kept in the tests as an independent reference.
"""

import os
import subprocess
import sys

import numpy as np
import pytest
from closure_reference import reference_solve
from conftest import random_euler
from scipy.spatial.transform import Rotation

from spmkit import AgileEye, SphericalParallelManipulator
from spmkit.errors import InvalidInputError
from spmkit.robots import closure
from spmkit.robots.closure import parallel, solver
from spmkit.rotations import euler_to_matrix, euler_to_quaternion, matrix_geodesic_distance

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
def test_the_kernel_finds_the_modes_of_the_numpy_reference(geom):
    robot = SphericalParallelManipulator(*geom, degrees=True)
    rng = np.random.default_rng(11)
    theta = np.concatenate([robot.ik(rng.normal(0, 0.4, (1500, 3)), 0, on_invalid="nan"),
                            rng.uniform(-np.pi, np.pi, (1500, 3))])
    theta = theta[np.isfinite(theta).all(-1)]
    a = robot._solver.solve(robot._intermediate_axes(theta))
    owner, rot, det_j, det_k, degenerate = reference_solve(robot, theta)
    np.testing.assert_array_equal(a.count, np.bincount(owner, minlength=len(theta)))
    np.testing.assert_array_equal(a.degenerate, degenerate)
    assert a.count.sum() > len(theta)  # most poses have several modes
    mask = np.arange(a.rot.shape[1]) < a.count[:, None]
    assert np.isnan(a.rot[~mask]).all() and np.isnan(a.err[~mask]).all()
    assert not a.regular[~mask].any()
    # the same modes; rotation error ~ residual x conditioning
    for k in range(0, len(theta), 7):
        ours, ref = a.rot[k, :a.count[k]], rot[owner == k]
        if not len(ours):
            continue
        d = matrix_geodesic_distance(ours[:, None], ref[None])
        assert (d.min(axis=1) < 1e-8).all() and (d.min(axis=0) < 1e-8).all()
        well = np.abs(a.det_j[k, :a.count[k]]) > 1e-3
        assert (d.min(axis=1)[well] < 1e-11).all()
        pair = d.argmin(axis=1)
        np.testing.assert_allclose(a.det_j[k, :a.count[k]], det_j[owner == k][pair], atol=1e-9)
        np.testing.assert_allclose(a.det_k[k, :a.count[k]], det_k[owner == k][pair], atol=1e-9)
    # each one closes the legs (independently recomputed), sorted away from R = I
    assert _legs_close(robot, theta[np.nonzero(mask)[0]], a.rot[mask]).max() < 1e-12
    # by decreasing trace (increasing angle from R = I); traces that agree to
    # SORT_QUANTUM sort by the entries
    trace = np.trace(a.rot, axis1=-2, axis2=-1)
    pairs = mask[:, 1:]  # (both of each consecutive pair are solutions)
    assert (trace[:, :-1][pairs] - trace[:, 1:][pairs] >= -2 * solver.SORT_QUANTUM).all()
    # regular: both row-normalised determinants at least SINGULAR_TOL (from the reference)
    np.testing.assert_array_equal(
        a.regular[mask], (np.abs(a.det_j[mask]) >= closure.SINGULAR_TOL)
        & (np.abs(a.det_k[mask]) >= closure.SINGULAR_TOL) & (a.err[mask] <= 1e-10))


_SPECIAL = [((102.14745356167538, 46.14053915426857, 38.17372619779783, 56.68679293490785),
             (1.0481118994706309, -2.3636269551353526, -2.366029274378757), 6),
            ((74.38319313879781, 52.38509575922219, 106.54026815951953, 70.04746955359512),
             (0.7420845694246618, -3.0318320734804125, 2.0366357780985522), 4)]


def test_close_modes_are_kept_apart_and_copies_merged():
    # issue 22 item 6: 6 modes where two are 3e-5 rad apart (not 7), and genuine twins
    # 1.5e-7 rad apart (det J = +-1e-7): two modes, not one.  Issue 32 item 2: one path
    # now (IEEE arithmetic, no fast-math), so no host can count them otherwise; a
    # many-start Newton from 2000 random rotations finds no mode the solver misses
    rng = np.random.default_rng(3)
    for geom, th, modes in _SPECIAL:
        robot = SphericalParallelManipulator(*geom, degrees=True)
        for batch in (1, 3000):  # one pose, and inside a threaded batch
            w = robot._intermediate_axes(np.tile(th, (batch, 1)))
            sol = robot._solver.solve(w)
            assert (sol.count == modes).all()
            assert _legs_close(robot, np.array(th), sol.rot[0, :modes]).max() < 1e-12
        start = euler_to_quaternion(random_euler(rng, 2000))
        found = closure.newton_closure(np.broadcast_to(w[0], (2000, 3, 3)), start,
                                       robot.platform_axes, np.cos(robot.alpha2_legs),
                                       robot.base_axes, 60, 1e-15)
        hits = found["rot"][found["err"] < 1e-12]
        d = matrix_geodesic_distance(hits[:, None], sol.rot[0, :modes][None])
        assert (d.min(axis=1) < 1e-6).all()


def test_the_interpreted_kernel_gives_the_compiled_modes():
    # NUMBA_DISABLE_JIT=1 runs the same source interpreted: the same modes, the same
    # counts (the special cases above included), rotations equal to rounding
    rng = np.random.default_rng(0)
    cases = [(g, rng.uniform(-3, 3, (60, 3))) for g in GEOMETRIES[:3]]
    cases += [(g, np.array([th])) for g, th, _ in _SPECIAL]
    code = ("import numpy as np, pickle, sys\n"
            "from spmkit import SphericalParallelManipulator as S\n"
            "from spmkit._numba import COMPILES\n"
            "assert not COMPILES\n"
            "cases = pickle.loads(sys.stdin.buffer.read())\n"
            "out = [S(*g, degrees=True)._solver.solve(S(*g, degrees=True)._intermediate_axes(t))"
            " for g, t in cases]\n"
            "sys.stdout.buffer.write(pickle.dumps([(o.rot, o.count, o.regular) for o in out]))\n")
    import pickle

    res = subprocess.run([sys.executable, "-c", code], input=pickle.dumps(cases),
                         capture_output=True, timeout=300,
                         env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    assert res.returncode == 0, res.stderr.decode()
    for (g, t), (rot, count, regular) in zip(cases, pickle.loads(res.stdout), strict=True):
        robot = SphericalParallelManipulator(*g, degrees=True)
        sol = robot._solver.solve(robot._intermediate_axes(t))
        np.testing.assert_array_equal(sol.count, count)
        np.testing.assert_array_equal(sol.regular, regular)
        np.testing.assert_allclose(sol.rot, rot, rtol=0, atol=1e-12)


def test_a_large_batch_gives_what_each_pose_gives_alone():
    robot = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    rng = np.random.default_rng(5)
    theta = rng.uniform(-np.pi, np.pi, (solver.CHUNK + 7, 3))  # two chunks, in threads
    near = rng.normal(0, 0.5, theta.shape)
    big, count = robot.fk(theta, return_count=True)
    picked = robot.fk(theta, near=near, on_invalid="nan")
    _, every_count = robot.fk(theta, include_singular=True, return_count=True)
    for k in range(0, len(theta), 97):  # one pose at a time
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
    # as test_general_spm's check (400 poses), with 1200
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
    w = robot._intermediate_axes(np.zeros((parallel.THREAD_MIN * 2, 3)))
    w[3] = np.nan
    sol = robot._solver.solve(w)
    assert sol.count[3] == 0 and not sol.degenerate[3]
    assert (sol.count[4:] == sol.count[4]).all() and sol.count[4] > 0
    # the Agile Eye's arcs at the home joints: a continuum of poses (F vanishes
    # identically), beside isolated modes at other joints
    spm = SphericalParallelManipulator(90, 90, 90, 90, degrees=True)
    w = spm._intermediate_axes(np.array([[0.1, 0.2, 0.3], [0.0, 0.0, 0.0], [0.3, -0.2, 0.1]]))
    sol = spm._solver.solve(w)
    assert sol.degenerate.tolist() == [False, True, False]
    assert sol.count[1] == 0


def test_threads_give_the_same_bits_and_the_setting_is_checked(monkeypatch):
    robot = SphericalParallelManipulator(75, 65, 55, 35, degrees=True)
    theta = np.random.default_rng(9).uniform(-3, 3, (3 * parallel.THREAD_MIN, 3))
    monkeypatch.setenv("SPMKIT_NUM_THREADS", "1")
    one = robot.fk(theta)
    monkeypatch.setenv("SPMKIT_NUM_THREADS", "3")
    assert closure.threads() == 3
    assert len(parallel.block_edges(len(theta))) == 3
    np.testing.assert_array_equal(robot.fk(theta), one)
    for bad in ("0", "-2", "two", "1.5"):
        monkeypatch.setenv("SPMKIT_NUM_THREADS", bad)
        with pytest.raises(InvalidInputError, match="SPMKIT_NUM_THREADS"):
            robot.fk(theta)
    monkeypatch.delenv("SPMKIT_NUM_THREADS")
    assert closure.threads() >= 1


def test_modes_of_equal_angle_come_in_one_order():
    # symmetric poses and geometries give pairs of modes at the same angle from R = I
    # (to 12 digits): their order must not depend on the batch they are solved in
    cases = [((60, 80, 40, 50), np.array([[-1.0, 0.0, 1.0], [0.5, 0.5, 0.5], [2.0, 1.0, 0.0]])),
             ((90, 90, 90, 0), np.random.default_rng(8).uniform(-3, 3, (40, 3)))]
    for geom, theta in cases:
        robot = SphericalParallelManipulator(*geom, degrees=True)
        batch = np.tile(theta, (3 * parallel.THREAD_MIN // len(theta) + 1, 1))
        big = robot.fk(batch)[:len(theta)]  # in threads
        for k in range(len(theta)):
            np.testing.assert_allclose(big[k], robot.fk(theta[k]), atol=1e-9)


def _closure_of(robot):
    return robot._platform_from_matrix(np.eye(3)), robot.closure_values, robot.base_axes_array


def test_the_newton_converges_quadratically_and_its_residual_is_independent():
    robot = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    rng = np.random.default_rng(2)
    e = rng.uniform(-0.5, 0.5, (500, 3))
    theta = robot.ik(e, 0)
    w = robot._intermediate_axes(theta)
    start = euler_to_quaternion(e + rng.normal(0, 0.02, e.shape))
    out = closure.newton_closure(w, start, *_closure_of(robot), 12, 1e-15)
    np.testing.assert_allclose(matrix_geodesic_distance(out["rot"], euler_to_matrix(e)), 0,
                               atol=1e-12)
    assert out["ok"].all()
    assert _legs_close(robot, theta, out["rot"]).max() < 1e-13
    np.testing.assert_allclose(np.linalg.norm(out["quat"], axis=-1), 1, atol=1e-15)
    # 0 iterations: the start itself, evaluated; its residual as recomputed here
    r0 = Rotation.from_quat(start).as_matrix()
    ev = closure.newton_closure(w, start, *_closure_of(robot), 0, 0.0)
    np.testing.assert_allclose(ev["rot"], r0, atol=1e-14)
    np.testing.assert_allclose(ev["err"], _legs_close(robot, theta, r0).max(-1), atol=1e-15)
    # quadratic: the error after 3 steps is far below the square of that after 2
    two = closure.newton_closure(w, start, *_closure_of(robot), 2, 0.0)
    three = closure.newton_closure(w, start, *_closure_of(robot), 3, 0.0)
    d2 = matrix_geodesic_distance(two["rot"], euler_to_matrix(e))
    d3 = matrix_geodesic_distance(three["rot"], euler_to_matrix(e))
    assert (d3 <= 100 * d2 ** 2 + 1e-14).all()
    # the regularity (row-normalised dets) against numpy's determinant of J and K
    j = np.cross(w, np.einsum("nij,lj->nli", out["rot"], _closure_of(robot)[0]))
    ref = np.linalg.det(j / np.linalg.norm(j, axis=-1, keepdims=True))
    np.testing.assert_allclose(out["det_j"], ref, atol=1e-12)


def test_the_regularity_test_rejects_every_folded_leg():
    # the Agile Eye's lock-ups (v_i = +-u_i: R a signed permutation with det 1) close for
    # any joints; Newton started on them stays there, and they never count as solutions
    robot = AgileEye()
    rng = np.random.default_rng(7)
    theta = rng.uniform(-np.pi, np.pi, (200, 3))
    w = robot._intermediate_from_theta(theta)
    lock = Rotation.from_euler("ZYX", [-np.pi / 2, np.pi / 2, 0]).as_matrix()
    v = lock @ _closure_of(robot)[0].T
    assert np.allclose(np.abs(np.einsum("ij,ji->i", robot.base_axes_array, v)), 1)
    out = closure.newton_closure(w, Rotation.from_matrix(lock).as_quat(), *_closure_of(robot),
                                 12, 1e-15)
    assert (out["err"] < 1e-14).all()  # it closes
    assert (np.abs(out["det_k"]) < 1e-12).all() and not out["ok"].any()
    # its regular neighbours count
    e = rng.uniform(-1.2, 1.2, (200, 3))
    good = closure.newton_closure(robot._intermediate_from_theta(robot.ik(e, 0)),
                                  euler_to_quaternion(e), *_closure_of(robot), 12, 1e-15)
    d = robot.distance_to_singularity(e)
    assert good["ok"][d > 1e-3].all()
