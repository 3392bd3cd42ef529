"""Exact kinematics of the Agile Eye, checked against independent computations."""

import numpy as np
import pytest
from conftest import random_euler
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from spmkit import AgileEye
from spmkit.errors import AssemblyModeJumpError, InvalidInputError, SingularPoseError
from spmkit.rotations import euler_to_matrix, geodesic_distance, matrix_geodesic_distance

robot = AgileEye()
KLEIN = [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]


def closure_residual(theta, euler):
    """max_i |w_i . v_i| with w from the joint angles (Bonev's formulas) and v = R e_{2,3,1}."""
    s, c = np.sin(theta), np.cos(theta)
    r = euler_to_matrix(euler)
    w = [np.stack([0 * s[..., 0], -s[..., 0], c[..., 0]], -1),
         np.stack([c[..., 1], 0 * s[..., 1], -s[..., 1]], -1),
         np.stack([-s[..., 2], c[..., 2], 0 * s[..., 2]], -1)]
    v = [r[..., :, 1], r[..., :, 2], r[..., :, 0]]
    return np.max(np.abs([np.sum(wi * vi, -1) for wi, vi in zip(w, v, strict=True)]), axis=0)


@pytest.mark.parametrize("mode", range(8))
def test_ik_fk_round_trip_1e5_poses(mode):
    e = random_euler(np.random.default_rng(mode), 100_000)
    sols = robot.fk(robot.ik(e, mode))
    err = geodesic_distance(e[:, None], sols).min(axis=-1)
    assert err.max() < 1e-10


def test_ik_modes_are_pi_shifts(rng):
    e = random_euler(rng, 1000)
    base = robot.ik(e, 0)
    for m in range(8):
        bits = np.array([(m >> i) & 1 for i in range(3)])
        diff = np.angle(np.exp(1j * (robot.ik(e, m) - base - np.pi * bits)))
        np.testing.assert_allclose(diff, 0, atol=1e-12)


def test_ik_agrees_with_paper_eq2_modulo_pi(rng):
    e = random_euler(rng, 5000)
    f, t, p = e.T
    cf, sf, ct, st, cp, sp = np.cos(f), np.sin(f), np.cos(t), np.sin(t), np.cos(p), np.sin(p)
    paper = np.stack([
        np.arctan(ct * sp / (cf * cp + sf * st * sp)),
        np.arctan((sf * sp + cf * st * cp) / (ct * cp)),
        np.arctan(np.tan(f)),
    ], -1)
    for m in range(8):
        d = robot.ik(e, m) - paper
        np.testing.assert_allclose(np.sin(d), 0, atol=1e-9)


def test_working_mode_array_broadcasts(rng):
    e = random_euler(rng, 8)
    th = robot.ik(e, np.arange(8))
    for m in range(8):  # single poses take the math-module path: equal to an ulp or two
        np.testing.assert_allclose(th[m], robot.ik(e[m], m), rtol=0, atol=2e-15)
        np.testing.assert_allclose(robot.fk(th[m]), robot.fk(th[m:m + 1])[0], rtol=0, atol=2e-15)


def test_fk_solutions_satisfy_closure_and_klein_relation(rng):
    theta = rng.uniform(-np.pi, np.pi, (20_000, 3))
    sols = robot.fk(theta)
    assert sols.shape == (20_000, 4, 3)
    for k in range(4):
        assert closure_residual(theta, sols[:, k]).max() < 1e-12
    r0 = euler_to_matrix(sols[:, 0])
    for k, g in enumerate(KLEIN):
        np.testing.assert_allclose(euler_to_matrix(sols[:, k]), r0 @ g, atol=1e-12)
    # the canonical first mode is the one in the Euler box, and only it
    inside = (np.abs(sols) < np.pi / 2).all(axis=-1)
    assert inside[:, 0].all() and not inside[:, 1:].any()


def test_fk_never_returns_folded_lockups(rng):
    theta = rng.uniform(-np.pi, np.pi, (5000, 3))
    r = euler_to_matrix(robot.fk(theta))
    # folded: R is a signed permutation matrix, i.e. every |entry| is 0 or 1
    assert (np.abs(r).max(axis=(-1, -2)) < 1 - 1e-9).all()


def test_fk_near_picks_geodesically_nearest(rng):
    theta = rng.uniform(-np.pi, np.pi, (500, 3))
    ref = random_euler(rng, 500)
    pick = robot.fk(theta, near=ref)
    sols = robot.fk(theta)
    rel = Rotation.from_euler("ZYX", np.repeat(ref, 4, 0)).inv() * Rotation.from_euler(
        "ZYX", sols.reshape(-1, 3))
    best = sols[np.arange(500), rel.magnitude().reshape(500, 4).argmin(-1)]
    np.testing.assert_allclose(pick, best, atol=0)


def test_fk_batch_shapes_and_degrees(rng):
    theta = rng.uniform(-3, 3, (2, 5, 3))
    assert robot.fk(theta).shape == (2, 5, 4, 3)
    assert robot.fk(theta, near=np.zeros(3)).shape == (2, 5, 3)
    np.testing.assert_allclose(robot.fk(np.rad2deg(theta), degrees=True),
                               np.rad2deg(robot.fk(theta)), atol=1e-10)
    e = random_euler(np.random.default_rng(1), 10)
    np.testing.assert_allclose(robot.ik(np.rad2deg(e), 3, degrees=True),
                               np.rad2deg(robot.ik(e, 3)), atol=1e-10)


def test_fk_path_tracks_one_branch_across_the_box_boundary():
    # a smooth Euler path whose phi crosses +pi/2: the canonical box index changes
    t = np.linspace(0, 1, 2001)
    euler = np.stack([0.9 + 1.2 * t, 0.3 * np.sin(3 * t), 0.4 - 0.5 * t], -1)
    for mode in (0, 5):
        theta = robot.ik(euler, mode)
        tracked, labels = robot.fk_path(theta, euler[0], return_modes=True)
        np.testing.assert_allclose(geodesic_distance(tracked, euler), 0, atol=1e-10)
        assert len(set(labels.tolist())) > 1  # the canonical label did change
    # starting in another assembly mode follows that mode's branch all along
    other = robot.fk(theta[0])[2]
    tracked = robot.fk_path(theta, other)
    r = euler_to_matrix(euler) @ KLEIN[2]
    np.testing.assert_allclose(matrix_geodesic_distance(euler_to_matrix(tracked), r), 0,
                               atol=1e-10)


def test_fk_path_rejects_coarse_sampling():
    euler = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.2], [0.0, 0.0, 2.4]])
    with pytest.raises(AssemblyModeJumpError, match="between samples 0 and 1"):
        robot.fk_path(robot.ik(euler), euler[0])
    with pytest.raises(AssemblyModeJumpError, match="start_pose"):
        robot.fk_path(robot.ik(euler), [0.0, 1.0, 0.0])


def test_fk_path_batch_equals_one_path_at_a_time_and_nans_only_bad_paths(rng):
    # 5 smooth random Euler paths (2 x 5 batch with a broadcast start), each tracked alone
    t = np.linspace(0, 1, 400)[:, None]
    e0, e1 = random_euler(rng, 10), random_euler(rng, 10)
    euler = (e0[:, None] + t * (e1 - e0)[:, None]).reshape(2, 5, 400, 3)
    theta = robot.ik(euler, 3)
    starts = robot.fk(theta[..., 0, :])[..., 1, :]  # start every path in assembly mode 1
    batch, labels = robot.fk_path(theta, starts, return_modes=True)
    assert batch.shape == (2, 5, 400, 3) and labels.shape == (2, 5, 400)
    for i in range(2):
        for j in range(5):
            one, lab = robot.fk_path(theta[i, j], starts[i, j], return_modes=True)
            np.testing.assert_array_equal(batch[i, j], one)
            np.testing.assert_array_equal(labels[i, j], lab)
    # a path with a jump: raises naming the path, or is NaN (mode -1) with the others intact
    bad = theta.copy()
    bad[1, 2, 200:] += np.array([0.0, 0.0, 2.0])
    with pytest.raises(AssemblyModeJumpError, match=r"samples 199 and 200 of path \(1, 2\)"):
        robot.fk_path(bad, starts)
    got, lab = robot.fk_path(bad, starts, on_invalid="nan", return_modes=True)
    # NaN (mode -1) at both samples of the jump only; the tracking goes on after it
    assert np.isnan(got[1, 2, 199:201]).all() and (lab[1, 2, 199:201] == -1).all()
    assert np.isfinite(got[1, 2, :199]).all() and np.isfinite(got[1, 2, 201:]).all()
    np.testing.assert_array_equal(got[1, 2, :199], batch[1, 2, :199])
    after, _ = robot.fk_path(bad[1, 2, 201:], got[1, 2, 201], return_modes=True)
    np.testing.assert_array_equal(got[1, 2, 201:], after)
    keep = np.ones((2, 5), bool)
    keep[1, 2] = False
    np.testing.assert_array_equal(got[keep], batch[keep])
    # a start pose 0.5 rad (per Euler angle) off every path's first pose: no anchor at all
    far = robot.fk_path(theta, starts + 0.5, on_invalid="nan", max_step=0.1)
    assert np.isnan(far).all()
    with pytest.raises(InvalidInputError, match="does not broadcast"):
        robot.fk_path(theta, np.zeros((3, 3)))


# ------------------------------------------------------------- Jacobians
def _rotvec_perturb(euler, omega, h):
    """Pose after rotating by h * omega (base frame)."""
    r = Rotation.from_rotvec(h * omega) * Rotation.from_euler("ZYX", euler)
    return r.as_euler("ZYX")


def test_velocity_relation_by_finite_differences(rng):
    e = random_euler(rng, 300)
    e = e[robot.distance_to_singularity(e) > 0.05]
    omega = rng.normal(size=e.shape)
    h = 1e-6
    for mode in (0, 3, 6):
        tp = robot.ik(_rotvec_perturb(e, omega, h), mode)
        tm = robot.ik(_rotvec_perturb(e, omega, -h), mode)
        theta_dot = np.angle(np.exp(1j * (tp - tm))) / (2 * h)
        J, K = robot.jacobians(e, mode)
        lhs = np.einsum("nij,nj->ni", J, omega)
        rhs = np.einsum("nij,nj->ni", K, theta_dot)
        np.testing.assert_allclose(lhs, rhs, atol=1e-7)


def test_jacobians_are_derivatives_of_the_closure_equations(rng):
    """d(w_i.v_i)/d theta_i = K_ii, d(w_i.v_i)/d delta = -J_i (delta: base-frame rotation)."""
    e = random_euler(rng, 50)
    theta = robot.ik(e)
    J, K = robot.jacobians(e)
    h = 1e-6

    def g(th, eu):
        s, c = np.sin(th), np.cos(th)
        r = euler_to_matrix(eu)
        w = np.stack([np.stack([0 * s[:, 0], -s[:, 0], c[:, 0]], -1),
                      np.stack([c[:, 1], 0 * s[:, 1], -s[:, 1]], -1),
                      np.stack([-s[:, 2], c[:, 2], 0 * s[:, 2]], -1)], 1)
        v = np.stack([r[:, :, 1], r[:, :, 2], r[:, :, 0]], 1)
        return np.sum(w * v, -1)

    for i in range(3):
        d = np.zeros(3)
        d[i] = h
        dg = (g(theta + d, e) - g(theta - d, e)) / (2 * h)
        np.testing.assert_allclose(dg, K[:, :, i], atol=1e-8)
        plus, minus = _rotvec_perturb(e, d / h, h), _rotvec_perturb(e, d / h, -h)
        dg = (g(theta, plus) - g(theta, minus)) / (2 * h)
        np.testing.assert_allclose(dg, -J[:, :, i], atol=1e-8)


def test_home_is_isotropic():
    J, K = robot.jacobians([0.0, 0.0, 0.0])
    np.testing.assert_allclose(J, -np.eye(3), atol=1e-15)
    np.testing.assert_allclose(K, -np.eye(3), atol=1e-15)
    for norm in ("2", "frobenius"):
        assert robot.kci([0.0, 0.0, 0.0], norm=norm) == pytest.approx(1.0, abs=1e-15)


def _singular_curves(rng, n=200):
    a = rng.uniform(-np.pi, np.pi, n)
    b = rng.uniform(-np.pi, np.pi, n)
    s = rng.choice([-1.0, 1.0], n)
    pi2 = np.pi / 2
    return {
        "cos(phi)=0, sin(psi)=0": np.stack([s * pi2, a, np.where(b > 0, 0.0, np.pi)], -1),
        "sin(phi)=0, cos(psi)=0": np.stack([np.where(b > 0, 0.0, np.pi), a, s * pi2], -1),
        "cos(theta)=0": np.stack([a, s * pi2, b], -1),
    }


def test_det_and_kci_vanish_on_the_six_singular_curves(rng):
    for name, e in _singular_curves(rng).items():
        for mode in (0, 7):
            det_j, det_k = robot.determinants(e, mode)
            assert np.abs(det_j).max() < 1e-12, name
            assert np.abs(det_k).max() < 1e-12, name
            for norm in ("2", "frobenius"):
                assert robot.kci(e, mode, norm=norm).max() < 1e-12, name
            assert (robot.singularity_type(e, mode) == 3).all(), name
        assert robot.distance_to_singularity(e).max() < 1e-12, name


def test_kci_decay_rates_near_a_singular_curve():
    """J and K both lose rank on the curves: KCI(K^-1 J) ~ d^2, KCI(J) ~ d."""
    eps = np.logspace(-7, -3, 5)
    e = np.stack([np.pi / 2 - eps, 0.3 + 0 * eps, 0 * eps], -1)
    d = robot.distance_to_singularity(e)
    np.testing.assert_allclose(d, eps, rtol=1e-6)
    slope_a = np.diff(np.log(robot.kci(e))) / np.diff(np.log(d))
    slope_j = np.diff(np.log(robot.kci(e, matrix="J"))) / np.diff(np.log(d))
    np.testing.assert_allclose(slope_a, 2.0, atol=1e-3)
    np.testing.assert_allclose(slope_j, 1.0, atol=1e-3)


def test_kci_independent_of_working_and_assembly_mode(rng):
    theta = rng.uniform(-np.pi, np.pi, (2000, 3))
    sols = robot.fk(theta)
    ref = robot.kci(sols[:, 0], 0)
    for k in range(4):
        for m in range(8):
            for norm in ("2", "frobenius"):
                r = ref if norm == "2" else robot.kci(sols[:, 0], 0, norm=norm)
                np.testing.assert_allclose(robot.kci(sols[:, k], m, norm=norm), r, atol=1e-12)


def test_kci_definitions_against_numpy_cond(rng):
    e = random_euler(rng, 500)
    J, K = robot.jacobians(e)
    a = np.linalg.solve(K, J)
    np.testing.assert_allclose(robot.kci(e), 1 / np.linalg.cond(a, 2), atol=1e-10)
    fro = np.linalg.norm(a, "fro", axis=(-2, -1)) * np.linalg.norm(np.linalg.inv(a), "fro",
                                                                   axis=(-2, -1)) / 3
    np.testing.assert_allclose(robot.kci(e, norm="frobenius"), 1 / fro, atol=1e-10)
    np.testing.assert_allclose(robot.kci(e, matrix="J"), 1 / np.linalg.cond(J, 2), atol=1e-10)


def test_distance_to_singularity_is_exact_and_bounds_det_j(rng):
    e = random_euler(rng, 5000)
    u, v, _ = robot.leg_vectors(e)
    direct = np.min(np.arccos(np.clip(np.abs(np.sum(u * v, -1)), 0, 1)), axis=-1)
    np.testing.assert_allclose(robot.distance_to_singularity(e), direct, atol=1e-7)
    det_j, _ = robot.determinants(e)
    assert (np.abs(det_j) <= robot.distance_to_singularity(e) + 1e-12).all()


def test_singularity_type_none_away_from_curves(rng):
    e = random_euler(rng, 2000)
    e = e[robot.distance_to_singularity(e) > 1e-3]
    assert (robot.singularity_type(e) == 0).all()


# ------------------------------------------------------------ properties
angles = st.floats(-np.pi, np.pi, allow_nan=False)


@given(st.tuples(angles, st.floats(-1.5, 1.5), angles), st.integers(0, 7))
def test_property_round_trip_and_closure(e, mode):
    e = np.array(e)
    assume(robot.distance_to_singularity(e) > 1e-4)
    theta = robot.ik(e, mode)
    sols = robot.fk(theta)
    assert geodesic_distance(e, sols).min() < 1e-10
    assert closure_residual(theta, sols).max() < 1e-12
    np.testing.assert_allclose(robot.fk(theta, near=e), sols[geodesic_distance(e, sols).argmin()])


@given(st.tuples(angles, st.floats(-1.5, 1.5), angles), st.integers(0, 7))
def test_property_kci_in_unit_interval_and_mode_free(e, mode):
    k = robot.kci(np.array(e), mode)
    assert 0.0 <= k <= 1.0 + 1e-15
    assert k == pytest.approx(robot.kci(np.array(e), 0), abs=1e-12)


# ------------------------------------------------------------ bad input
def test_bad_input_errors():
    with pytest.raises(InvalidInputError, match=r"batch element 2"):
        robot.ik([[0, 0, 0], [0, 0, 0], [0, np.nan, 0]])
    with pytest.raises(InvalidInputError, match=r"shape \(\.\.\., 3\)"):
        robot.ik([0.0, 1.0])
    with pytest.raises(InvalidInputError, match="working_mode"):
        robot.ik([0.0, 0.0, 0.0], 8)
    with pytest.raises(InvalidInputError, match="working_mode"):
        robot.ik([0.0, 0.0, 0.0], 1.5)
    with pytest.raises(InvalidInputError, match="numeric"):
        robot.fk("abc")
    with pytest.raises(InvalidInputError, match="inf"):
        robot.fk([0.0, np.inf, 0.0])
    with pytest.raises(InvalidInputError, match="on_invalid"):
        robot.fk([0.0, 0.0, 0.0], on_invalid="ignore")


def test_singular_ik_raises_or_nans():
    e = np.array([[0.1, 0.2, 0.3], [np.pi / 2, 0.4, 0.0]])  # second: leg 1 folded
    with pytest.raises(SingularPoseError, match="batch element 1"):
        robot.ik(e)
    out = robot.ik(e, on_invalid="nan")
    assert np.isfinite(out[0]).all() and np.isnan(out[1]).all()


def test_degenerate_fk_raises_or_nans():
    # theta with N = D = 0 (theta1 = pi/2, theta2 = 0, phi = 0): folded lock-up, orientation free
    theta = np.array([[0.1, 0.2, 0.3], [np.pi / 2, 0.0, 0.0]])
    with pytest.raises(SingularPoseError, match="batch element 1"):
        robot.fk(theta)
    out = robot.fk(theta, on_invalid="nan")
    assert np.isfinite(out[0]).all() and np.isnan(out[1]).all()


def test_fk_path_tracks_across_degenerate_samples():
    # a path through the lock-up theta = (pi/2, 0, 0): the degenerate samples raise, or are
    # NaN (mode -1) while the tracking goes on, from their valid neighbours
    t = np.linspace(-0.05, 0.05, 41)[:, None]
    theta = np.array([np.pi / 2, 0.0, 0.0]) + t * np.array([0.0, 1.0, 0.5])
    theta = np.concatenate([theta[:20], np.tile([[np.pi / 2, 0.0, 0.0]], (2, 1)), theta[20:]])
    start = robot.fk(theta[0])[2]  # begin in assembly mode 2
    with pytest.raises(SingularPoseError, match="degenerate"):
        robot.fk_path(theta, start)
    got, modes = robot.fk_path(theta, start, on_invalid="nan", return_modes=True)
    bad = ~np.isfinite(robot.fk(theta, on_invalid="nan")).all(axis=(-1, -2))
    assert bad.sum() >= 2 and np.isnan(got[bad]).all() and (modes[bad] == -1).all()
    good = ~bad
    # every valid sample: the exact FK's mode nearest the previous valid pose (tracked here)
    prev = start
    for k in np.flatnonzero(good):
        want = robot.fk(theta[k], near=prev)
        np.testing.assert_allclose(got[k], want, atol=1e-12)
        prev = want
    # a degenerate first sample: the tracking starts at the first valid one
    sub, sub_bad = theta[20:], bad[20:]
    assert sub_bad[0] and not sub_bad.all()
    got2 = robot.fk_path(sub, robot.fk(sub[~sub_bad][0])[1], on_invalid="nan")
    assert np.isnan(got2[sub_bad]).all() and np.isfinite(got2[~sub_bad]).all()


def test_ik_takes_one_working_mode_per_pose(rng):
    e = rng.uniform(-0.5, 0.5, (2, 4, 3))
    modes = np.array([0, 3, 5, 7])
    out = robot.ik(e, modes)
    for i in range(2):
        for j, m in enumerate(modes):
            np.testing.assert_allclose(out[i, j], robot.ik(e[i, j], int(m)), atol=1e-12)


def test_a_folded_leg_is_named_in_the_ik_error():
    with pytest.raises(SingularPoseError, match=r"a leg is folded \(v_i = \+-u_i\), the joint "
                                                r"angle is undetermined"):
        robot.ik(np.array([[0.1, 0.2, 0.3], [np.pi / 2, 0.4, 0.0]]))


LOCKUP = np.array([np.pi / 2, 0.0, 0.0])  # a degenerate FK (folded lock-up)


def test_fk_path_with_no_valid_sample_is_all_nan():
    theta = np.tile(LOCKUP, (5, 1))
    got, lab = robot.fk_path(theta, [0.0, 0.0, 0.0], on_invalid="nan", return_modes=True)
    assert np.isnan(got).all() and (lab == -1).all()


def test_fk_path_fills_degenerate_samples_path_by_path():
    # two paths, degenerate samples at the start of one and the end of the other: the
    # batch gives what each path gives alone
    rng = np.random.default_rng(3)
    e = rng.uniform(-0.4, 0.4, 3)
    ok = robot.ik(e + np.linspace(0, 0.2, 12)[:, None] * np.array([1.0, -0.5, 0.3]))
    paths = np.stack([ok, ok[::-1]])
    paths[0, :3] = LOCKUP
    paths[1, -2:] = LOCKUP
    starts = np.stack([robot.fk(ok[3])[0], robot.fk(ok[-1])[0]])
    got, lab = robot.fk_path(paths, starts, on_invalid="nan", return_modes=True)
    for i in range(2):
        one, lab1 = robot.fk_path(paths[i], starts[i], on_invalid="nan", return_modes=True)
        np.testing.assert_array_equal(got[i], one)
        np.testing.assert_array_equal(lab[i], lab1)
    assert np.isnan(got[0, :3]).all() and np.isfinite(got[0, 3:]).all()
    assert np.isnan(got[1, -2:]).all() and np.isfinite(got[1, :-2]).all()
    np.testing.assert_allclose(got[0, 3:], robot.fk(ok[3:])[:, 0], atol=1e-12)


def test_fk_path_messages_name_the_argument_and_the_path():
    theta = robot.ik(np.array([[0.1, 0.2, 0.3], [0.12, 0.2, 0.3]]))
    with pytest.raises(InvalidInputError, match="theta_samples must have shape"):
        robot.fk_path(theta[0], [0.1, 0.2, 0.3])
    with pytest.raises(InvalidInputError, match="theta_samples"):
        robot.fk_path([[np.nan, 0.0, 0.0]], [0.1, 0.2, 0.3])
    with pytest.raises(InvalidInputError, match="start_pose"):
        robot.fk_path(theta, [np.nan, 0.2, 0.3])
    with pytest.raises(AssemblyModeJumpError,
                       match=r"start_pose is [\d.]+ rad from every assembly mode of "
                             r"theta_samples\[0\]$"):
        robot.fk_path(theta, [0.1, 0.2, 0.3 + 1.2])
    batch = np.stack([theta, theta])
    starts = np.array([[0.1, 0.2, 0.3], [0.1, 0.2, 1.5]])
    with pytest.raises(AssemblyModeJumpError,
                       match=r"start_pose is [\d.]+ rad from every assembly mode of the first "
                             r"sample of path \(1,\)$"):
        robot.fk_path(batch, starts)


def test_distance_to_singularity_in_degrees_and_its_errors(rng):
    e = rng.uniform(-1, 1, (20, 3))
    np.testing.assert_allclose(robot.distance_to_singularity(np.rad2deg(e), degrees=True),
                               robot.distance_to_singularity(e), atol=1e-12)
    with pytest.raises(InvalidInputError, match="euler"):
        robot.distance_to_singularity([np.nan, 0.0, 0.0])
