import numpy as np
from conftest import random_euler
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from spmkit.rotations import (
    axis_angle_matrix,
    euler_to_matrix,
    geodesic_distance,
    matrix_to_euler,
    wrap_angle,
    wrap_half_angle,
)


def test_euler_to_matrix_matches_scipy(rng):
    e = random_euler(rng, 2000)
    np.testing.assert_allclose(euler_to_matrix(e), Rotation.from_euler("ZYX", e).as_matrix(),
                               rtol=0, atol=1e-15)


def test_batch_dimensions(rng):
    e = random_euler(rng, 24).reshape(2, 3, 4, 3)
    m = euler_to_matrix(e)
    assert m.shape == (2, 3, 4, 3, 3)
    np.testing.assert_array_equal(m[1, 2, 3], euler_to_matrix(e[1, 2, 3]))


def test_matrix_to_euler_round_trip(rng):
    e = random_euler(rng, 2000)
    back = matrix_to_euler(euler_to_matrix(e))
    np.testing.assert_allclose(back, Rotation.from_euler("ZYX", e).as_euler("ZYX"), atol=1e-12)


def test_gimbal_lock_keeps_the_rotation():
    e = np.array([[0.3, np.pi / 2, -0.4], [1.0, -np.pi / 2, 2.0]])
    back = matrix_to_euler(euler_to_matrix(e))
    np.testing.assert_allclose(euler_to_matrix(back), euler_to_matrix(e), atol=1e-12)


def test_geodesic_matches_scipy_magnitude(rng):
    a, b = random_euler(rng, 3000), random_euler(rng, 3000)
    ref = (Rotation.from_euler("ZYX", a).inv() * Rotation.from_euler("ZYX", b)).magnitude()
    np.testing.assert_allclose(geodesic_distance(a, b), ref, atol=1e-12)


def test_geodesic_accurate_for_tiny_angles():
    a = np.array([0.2, 0.1, -0.3])
    for eps in (1e-6, 1e-9, 1e-12):
        b = matrix_to_euler(euler_to_matrix(a) @ axis_angle_matrix([0, 0, 1.0], eps))
        np.testing.assert_allclose(geodesic_distance(a, b), eps, rtol=1e-3)


@given(st.floats(-50, 50))
def test_wrap_ranges(x):
    w, h = wrap_angle(x), wrap_half_angle(x)
    assert -np.pi < w <= np.pi and -np.pi / 2 < h <= np.pi / 2
    assert np.isclose(np.cos(w - x), 1.0, atol=1e-12)
    assert np.isclose(np.cos(2 * (h - x)), 1.0, atol=1e-12)


def test_wrap_is_half_open_at_minus_pi_and_matches_the_modulo(rng):
    np.testing.assert_array_equal(wrap_angle([-np.pi, np.pi, 3 * np.pi, -3 * np.pi]), np.pi)
    x = rng.uniform(-100, 100, 100_000)
    np.testing.assert_allclose(wrap_angle(x), np.pi - np.mod(np.pi - x, 2 * np.pi),
                               rtol=0, atol=1e-13)


def test_axis_angle_matches_scipy(rng):
    axis = rng.normal(size=(100, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    ang = rng.uniform(-4, 4, 100)
    ref = Rotation.from_rotvec(axis * ang[:, None]).as_matrix()
    np.testing.assert_allclose(axis_angle_matrix(axis, ang), ref, atol=1e-14)
