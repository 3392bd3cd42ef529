"""General symmetric 3-RRR SPM: IK per leg, numerical FK (all modes), Agile Eye equivalence."""

import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import random_euler
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from spmkit import AgileEye, SphericalParallelManipulator
from spmkit.errors import InvalidInputError, UnreachablePoseError
from spmkit.rotations import euler_to_matrix, geodesic_distance, matrix_geodesic_distance

GEOMETRIES = [
    (60.0, 80.0, 40.0, 50.0),
    (45.0, 90.0, 30.0, 60.0),
    (75.0, 65.0, 55.0, 35.0),
    (90.0, 90.0, 54.7356103172, 54.7356103172),
]


def closure(spm, theta, euler):
    u, v, _ = spm.leg_vectors(euler)
    wth = spm._intermediate_axes(theta)
    return np.max(np.abs(np.concatenate([
        np.sum(wth * v, -1) - np.cos(spm.alpha2),
        np.sum(wth * u, -1) - np.cos(spm.alpha1)], -1)), axis=-1)


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_round_trip_all_modes(geom):
    spm = SphericalParallelManipulator(*geom, degrees=True)
    rng = np.random.default_rng(7)
    e = rng.normal(0, 0.35, (1500, 3))
    for mode in (0, 2, 5, 7):
        theta = spm.ik(e, mode, on_invalid="nan")
        ok = np.isfinite(theta).all(-1)
        assert ok.mean() > 0.5
        _, count = spm.fk(theta[ok], include_singular=True, return_count=True)
        assert (count % 2 == 0).all() and count.max() <= 8  # real roots come in pairs
        sols = spm.fk(theta[ok])
        d = np.nanmin(geodesic_distance(e[ok][:, None], sols), axis=-1)
        near_singular = np.abs(spm.determinants(e[ok], mode)[0]) < 1e-3
        assert (d[~near_singular] < 1e-10).all()
        for k in range(8):
            has = np.isfinite(sols[:, k, 0])
            if has.any():
                assert closure(spm, theta[ok][has], sols[has, k]).max() < 1e-10


def test_fk_solutions_are_distinct_sorted_and_padded():
    spm = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    theta = spm.ik(np.random.default_rng(3).normal(0, 0.3, (300, 3)), 0, on_invalid="nan")
    theta = theta[np.isfinite(theta).all(-1)]
    sols, count = spm.fk(theta, return_count=True)
    r = euler_to_matrix(np.nan_to_num(sols))
    home = matrix_geodesic_distance(r, np.eye(3))
    for i in range(len(theta)):
        c = count[i]
        assert np.isnan(sols[i, c:]).all() and np.isfinite(sols[i, :c]).all()
        assert (np.diff(home[i, :c]) >= -1e-12).all()
        d = matrix_geodesic_distance(r[i, :c, None], r[i, None, :c])
        assert (d[~np.eye(c, dtype=bool)] > 1e-6).all()


def test_a_geometry_with_eight_real_assembly_modes_exists():
    spm = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    theta = spm.ik(np.random.default_rng(3).normal(0, 0.3, (300, 3)), 0, on_invalid="nan")
    _, count = spm.fk(theta[np.isfinite(theta).all(-1)], return_count=True)
    assert set(np.unique(count)) >= {2, 4, 8}


def _agile_frames(spm):
    """Fixed rotations between the general model's frames and the Agile Eye's.

    Base: u_i(general) = -Q_b e_i (the general base triad is left-handed, so the
    axis directions are flipped: that only reverses the sense of the joint angles);
    platform: (v_10, v_20, v_30) = Q_p (e2, e3, e1).
    """
    qb = -spm.base_axes.T
    qp = spm.platform_axes[[2, 0, 1]].T
    assert np.allclose(qb.T @ qb, np.eye(3)) and np.isclose(np.linalg.det(qb), 1)
    assert np.allclose(qp.T @ qp, np.eye(3)) and np.isclose(np.linalg.det(qp), 1)
    return qb, qp


def test_agile_eye_through_the_general_model():
    ae, spm = AgileEye(), SphericalParallelManipulator.agile_eye()
    qb, qp = _agile_frames(spm)
    rng = np.random.default_rng(11)
    e_ae = random_euler(rng, 400)
    r_gen = qb @ euler_to_matrix(e_ae) @ qp.T
    e_gen = Rotation.from_matrix(r_gen).as_euler("ZYX")
    # same conditioning (KCI and |det J| are frame and sign invariant)
    for m in (0, 3):
        np.testing.assert_allclose(spm.kci(e_gen, m), ae.kci(e_ae, m), atol=1e-12)
        np.testing.assert_allclose(np.abs(spm.determinants(e_gen, m)[0]),
                                   np.abs(ae.determinants(e_ae, m)[0]), atol=1e-12)
    # joint angles: theta_gen = -theta_ae + delta, the same set over the 8 working modes
    th_ae = np.stack([ae.ik(e_ae, m) for m in range(8)], 1)
    th_gen = np.stack([spm.ik(e_gen, m) for m in range(8)], 1)
    delta = th_gen[0, 0] + th_ae[0, 0]
    for m in range(8):
        cand = np.angle(np.exp(1j * (th_gen[:, m, None] + th_ae - delta)))
        assert (np.abs(cand).max(axis=-1).min(axis=-1) < 1e-10).all()
    # forward kinematics: the 4 regular modes are the Agile Eye's, in the general frames
    sols_gen, count = spm.fk(th_gen[:, 0], return_count=True)
    assert (count == 4).all()
    sols_ae = euler_to_matrix(ae.fk(ae.ik(e_ae, 0)))
    mapped = qb @ sols_ae @ qp.T
    d = matrix_geodesic_distance(euler_to_matrix(sols_gen[:, :4])[:, :, None], mapped[:, None])
    assert (d.min(axis=-1) < 1e-10).all() and (d.min(axis=-2) < 1e-10).all()
    # the 4 folded lock-ups are found too, but only on request
    _, count = spm.fk(th_gen[:, 0], include_singular=True, return_count=True)
    assert (count == 8).all()


def test_velocity_relation_general(rng):
    spm = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    e = rng.normal(0, 0.3, (200, 3))
    e = e[np.isfinite(spm.ik(e, on_invalid="nan")).all(-1)]
    omega = rng.normal(size=e.shape)
    h = 1e-6

    def turn(s):
        return (Rotation.from_rotvec(s * omega) * Rotation.from_euler("ZYX", e)).as_euler("ZYX")

    theta_dot = np.angle(np.exp(1j * (spm.ik(turn(h)) - spm.ik(turn(-h))))) / (2 * h)
    J, K = spm.jacobians(e)
    keep = np.abs(spm.determinants(e)[1]) > 1e-2
    np.testing.assert_allclose(np.einsum("nij,nj->ni", J, omega)[keep],
                               np.einsum("nij,nj->ni", K, theta_dot)[keep], atol=1e-6)


@given(st.tuples(*[st.floats(-0.5, 0.5)] * 3), st.integers(0, 7))
def test_property_round_trip(e, mode):
    spm = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    theta = spm.ik(np.array(e), mode, on_invalid="nan")
    assume(np.isfinite(theta).all())
    assume(min(np.abs(spm.determinants(np.array(e), mode))) > 1e-3)
    sols = spm.fk(theta)
    assert np.nanmin(geodesic_distance(np.array(e), sols)) < 1e-10
    np.testing.assert_allclose(geodesic_distance(spm.fk(theta, near=e), e), 0, atol=1e-10)


def test_unreachable_and_invalid_geometry():
    spm = SphericalParallelManipulator(60, 60, 40, 40, degrees=True)
    far = np.array([[0.0, 0.0, 0.0], [np.pi, 0.0, 0.0]])  # u_i, v_i 180 deg apart > 120
    with pytest.raises(UnreachablePoseError, match="batch element 1"):
        spm.ik(far)
    out = spm.ik(far, on_invalid="nan")
    assert np.isfinite(out[0]).all() and np.isnan(out[1]).all()
    with pytest.raises(InvalidInputError, match="alpha2"):
        SphericalParallelManipulator(60, 0, 40, 50, degrees=True)
    with pytest.raises(InvalidInputError, match="NaN"):
        SphericalParallelManipulator(60, np.nan, 40, 50)


def test_the_count_says_which_solutions_it_counts():
    # a near-Agile-Eye geometry whose closure has 8 isolated real solutions, 3 of them with a
    # nearly folded leg (normalised det K ~ 1e-12): the default count is the regular ones,
    # include_singular counts all; the difference is exactly the nearly singular ones
    spm = SphericalParallelManipulator(90.00768018, 89.999680206, 54.723715311, 54.740158923,
                                       degrees=True)
    theta = np.array([1.861963097056, -1.358395077689, 2.926220228072])
    regular, n_regular = spm.fk(theta, return_count=True)
    every, n_all = spm.fk(theta, return_count=True, include_singular=True)
    every = every[np.isfinite(every).all(-1)]
    assert len(every) == n_all == 8
    assert np.isfinite(regular).all(-1).sum() == n_regular
    # each of the 8 solves the closure equations (independent residual)
    assert closure(spm, np.broadcast_to(theta, every.shape), every).max() < 1e-9
    det_j, det_k = spm.determinants(every)
    nearly_singular = (np.abs(det_j) < 1e-10) | (np.abs(det_k) < 1e-10)
    assert n_all - n_regular == nearly_singular.sum() == 3
    # and they are isolated: pairwise apart
    d = geodesic_distance(every[:, None], every[None, :])
    assert (d + np.eye(8) * 9).min() > 1e-3


def test_the_registry_builds_every_model_and_refuses_mistakes():
    from spmkit import robots

    assert set(robots.MODELS) == {"agile-eye", "spm", "spm-axes"}
    assert robots.get("agile-eye") == AgileEye()
    spm = robots.get("spm", alpha1=60, alpha2=80, beta=40, gamma=50, degrees=True)
    assert spm == SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    for name, geometry, message in (("agile eye", {}, "unknown robot model"),
                                    ("agile-eye", {"alpha1": 1.0}, "takes no 'alpha1'"),
                                    ("spm", {"alpha1": 1.0}, "needs alpha2, beta, gamma"),
                                    ("spm", {"alpha1": 1, "alpha2": 1, "beta": 1, "gamma": 4},
                                     "(0, pi)"),
                                    ("spm-axes", {"base_axes": np.eye(3)}, "needs platform_axes")):
        with pytest.raises(InvalidInputError, match=re.escape(message)):
            robots.get(name, **geometry)


def test_fk_path_tracks_the_same_branch_for_few_paths_and_for_many():
    # few paths track through fk's every solution, many through sequential Newton steps:
    # two independent continuations that must agree on every sample
    from spmkit.robots.base import FEW_PATHS, LONG_PATH

    robot = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    rng = np.random.default_rng(3)
    start = rng.uniform(-0.4, 0.4, (FEW_PATHS + 1, 3))
    goal = start + rng.uniform(-0.5, 0.5, (FEW_PATHS + 1, 3))
    s = np.linspace(0, 1, max(400, LONG_PATH))[:, None]
    theta = robot.ik(start, 0)[:, None] * (1 - s) + robot.ik(goal, 0)[:, None] * s
    many = robot.fk_path(theta, start, on_invalid="nan")
    for k in range(3):
        few = robot.fk_path(theta[k], start[k], on_invalid="nan")
        np.testing.assert_allclose(few, many[k], atol=1e-12, equal_nan=True)
    ok = np.isfinite(many).all(axis=(1, 2))
    assert ok.sum() >= FEW_PATHS // 2
    # and each tracked pose solves the closure (the IK of the pose gives the joints back)
    back = robot.ik(many[ok], 0)
    assert np.abs(np.angle(np.exp(1j * (back - theta[ok])))).max() < 1e-9


def test_a_fast_motion_is_sampled_densely_enough_to_track():
    # a coaxial SPM turning 30 rad in 10 s: planner.rate (100 Hz) would step 0.07 rad per
    # sample at the peak speed; the planning rate rises to keep the joints' steps small
    from spmkit import Scenario, plan
    from spmkit.planner.sizes import MAX_PLAN_JOINT_STEP

    s = Scenario.from_dict({
        "robot": {"model": "spm", "alpha1": 1.0471975511965976, "alpha2": 1.3089969389957472,
                  "beta": 1.2217304763960306, "gamma": 0.0},
        "motion": {"start": [0.1, 0.2, 0.3], "goal": [30.1, 30.2, 30.3], "duration": 10.0,
                   "avoidance_duration": 1.0}, "planner": {"fk": "exact"}})
    peak = np.abs(s.trajectory().at(np.linspace(0, 10, 100001), 1)).max()
    assert s.planning_rate == pytest.approx(peak / MAX_PLAN_JOINT_STEP, rel=1e-6)
    assert s.planning_rate > s.options.rate
    r = plan(s)
    assert r.success and r.verification.passed, r.reason
    np.testing.assert_allclose(r.stats.final_pose, s.robot.fk_path(
        s.trajectory().at(np.linspace(0, 10, 20001)), s.initial_pose)[-1], atol=1e-9)


# ------------------------------------------------------------ careless and hostile input
# (each failed on the code before the fix it guards: the trust rounds' findings)
def test_general_fk_memory_is_bounded_and_its_special_cases_are_right():
    code = ("import numpy as np, resource\n"
            "from spmkit import SphericalParallelManipulator as S\n"
            "r = S(60, 80, 40, 50, degrees=True)\n"
            "th = np.random.default_rng(0).uniform(-3, 3, (60000, 3))\n"
            "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
            "out = r.fk(th, on_invalid='nan')\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert int(res.stdout) < 250_000  # kB: 60000 poses in bounded chunks (was ~5.4 GB)
    # 6 modes where two of them are 3e-5 rad apart (det J ~ 1e-5): not 7
    r = SphericalParallelManipulator(102.14745356167538, 46.14053915426857, 38.17372619779783,
                                     56.68679293490785, degrees=True)
    th = np.array([1.0481118994706309, -2.3636269551353526, -2.366029274378757])
    assert r.fk(th, include_singular=True, return_count=True)[1] == 6
    # genuine twins 1.5e-7 rad apart (det J = +-9.4e-8): two modes, not one
    r = SphericalParallelManipulator(74.38319313879781, 52.38509575922219, 106.54026815951953,
                                     70.04746955359512, degrees=True)
    th = np.array([0.7420845694246618, -3.0318320734804125, 2.0366357780985522])
    sols, count = r.fk(th, include_singular=True, return_count=True)
    assert count == 4
    rot = Rotation.from_euler("ZYX", sols[:count]).as_matrix()
    # each within the twins' conditioning (sqrt(eps / F'') ~ 1e-8 rad) of the solutions
    # polished to 50 digits by mpmath, whose closest pair is the twins, 1.483e-7 rad apart
    from closure_reference import high_precision_modes

    angle, error = high_precision_modes(
        (74.38319313879781, 52.38509575922219, 106.54026815951953, 70.04746955359512), th,
        Rotation.from_matrix(rot).as_rotvec())
    assert max(error(i, rot[i]) for i in range(count)) < 2e-8
    gaps = sorted(angle(i, j) for i in range(count) for j in range(i + 1, count))
    assert 1e-7 < gaps[0] < 2e-7 < 1e-3 < gaps[1]
    # independently: each solution closes the three legs (w_i . v_i = cos alpha2)
    w = r._intermediate_axes(th)
    v = np.einsum("kij,lj->kli", rot, r.platform_axes)
    np.testing.assert_allclose(np.einsum("lj,klj->kl", w, v), np.cos(r.alpha2), atol=1e-12)


def test_general_fk_path_never_switches_between_twin_branches():
    # near a fold (det J = 0) two assembly modes merge; a path that crosses the fold
    # must end (NaN), never continue on the other branch (det J of the other sign)
    r = SphericalParallelManipulator(74.38319313879781, 52.38509575922219, 106.54026815951953,
                                     70.04746955359512, degrees=True)
    th0 = np.array([0.7420845694246618, -3.0318320734804125, 2.0366357780985522])
    assert r.fk(th0, include_singular=True, return_count=True)[1] == 4  # the twins are there
    rng = np.random.default_rng(4)
    for _ in range(20):
        d = rng.normal(size=3)
        d *= 2e-3 / np.linalg.norm(d)
        path = th0 + np.linspace(-1, 1, 81)[:, None] * d
        start = r.fk(path[0], on_invalid="nan")
        start = start[np.isfinite(start).all(-1)]
        for p0 in start:
            poses = r.fk_path(path, p0, on_invalid="nan")
            ok = np.isfinite(poses).all(-1)
            if ok.sum() < 2:
                continue
            j, _ = r.jacobians(poses[ok], 0, on_invalid="nan")
            det = np.linalg.det(j)
            assert np.all(np.sign(det) == np.sign(det[0]))
