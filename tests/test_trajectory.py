"""The 4-5-6-7 profile, the avoidance term S*, and C3 joint trajectories."""

import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from spmkit.errors import InvalidInputError, TrajectoryError
from spmkit.trajectory import (
    AVOIDANCE_COEFFICIENTS,
    Detour,
    JointTrajectory,
    avoidance_term,
    minimum_duration,
    normal_polynomial,
)
from spmkit.trajectory.profiles import avoidance_system, normal_peak

START = np.array([1.3206, -0.0337, -1.1890])
GOAL = np.array([1.3461, -0.1918, -0.3439])


# ------------------------------------------------------------- S(tau)
def test_normal_polynomial_closed_forms():
    t = np.linspace(0, 1, 1001)
    np.testing.assert_allclose(normal_polynomial(t, 1), 140 * t**3 * (1 - t) ** 3, atol=1e-12)
    np.testing.assert_allclose(normal_polynomial(t, 2),
                               420 * t**2 * (1 - t) ** 2 * (1 - 2 * t), atol=1e-11)
    assert normal_polynomial(0.0) == 0.0 and normal_polynomial(1.0) == pytest.approx(1, abs=1e-15)
    for k in (1, 2, 3):
        assert abs(normal_polynomial(0.0, k)) < 1e-15 and abs(normal_polynomial(1.0, k)) < 1e-11
    # outside [0, 1] the profile holds
    assert normal_polynomial(-0.5) == 0.0 and normal_polynomial(1.5) == 1.0
    assert normal_polynomial(1.5, 2) == 0.0


@pytest.mark.parametrize("fn", [normal_polynomial, avoidance_term])
def test_analytic_derivatives_match_finite_differences(fn):
    t = np.linspace(0.01, 0.99, 97)
    h = 1e-5
    for k in range(4):
        fd = (fn(t + h, k) - fn(t - h, k)) / (2 * h)
        np.testing.assert_allclose(fn(t, k + 1), fd, rtol=1e-6, atol=1e-5)


def test_normal_peaks_are_exact():
    assert normal_peak(1) == pytest.approx(35 / 16, abs=1e-14)
    t = np.linspace(0, 1, 2_000_001)
    for k in (1, 2, 3):
        dense = np.abs(normal_polynomial(t, k)).max()
        assert dense <= normal_peak(k) + 1e-12 and dense >= normal_peak(k) * (1 - 1e-9)


# ------------------------------------------------------------- S*(tau*)
def test_avoidance_coefficients_satisfy_all_nine_conditions():
    m, rhs = avoidance_system()
    assert 1e5 < np.linalg.cond(m) < 1e6  # badly conditioned, as documented
    np.testing.assert_allclose(m @ AVOIDANCE_COEFFICIENTS, rhs, atol=1e-12)
    assert avoidance_term(0.5) == pytest.approx(0.5, abs=1e-12)
    for edge in (0.0, 1.0):
        for k in range(4):  # float64 floor: |coef| ~ 400 times eps, times w^k <= (2 pi)^k
            assert abs(avoidance_term(edge, k)) < 1e-12 * (2 * np.pi) ** k, (edge, k)
    # only C3: the 4th derivative does not vanish at the ends
    assert abs(avoidance_term(0.0, 4)) > 100 and abs(avoidance_term(1.0, 4)) > 100


def test_avoidance_coefficients_are_not_a_hand_typed_constant():
    with pytest.raises(ValueError):
        AVOIDANCE_COEFFICIENTS[0] = 0.0  # read-only, derived from Eq. (12) at import


def test_avoidance_term_shape_facts():
    t = np.linspace(0, 1, 200_001)
    s = avoidance_term(t)
    assert 0.5 < s.max() < 0.501 and 0.5 < t[s.argmax()] < 0.52  # asymmetric peak
    assert np.all(avoidance_term(np.array([-1e-9, 1 + 1e-9, -3.0, 7.0]), 0) == 0.0)
    for k in range(5):
        assert avoidance_term(-0.1, k) == 0.0 and avoidance_term(1.1, k) == 0.0


def test_bad_derivative_order():
    with pytest.raises(InvalidInputError, match="derivative"):
        normal_polynomial(0.5, 5)
    with pytest.raises(InvalidInputError, match="derivative"):
        avoidance_term(0.5, -1)


# ------------------------------------------------------------- JointTrajectory
def paper_like():
    return JointTrajectory(START, GOAL, 4.0, [
        Detour(0.5, 1.0, 2000.0, [-0.05, 0.0, 0.0]),
        Detour(2.5, 1.0, 0.4, [0.3, -1.0, 0.5], scaling="absolute"),
    ])


def test_endpoints_are_exact_and_at_rest():
    tr = paper_like()
    np.testing.assert_array_equal(tr.at(0.0), START)
    np.testing.assert_allclose(tr.at(4.0), GOAL, rtol=0, atol=1e-15)
    for k in (1, 2, 3):
        np.testing.assert_allclose(tr.at(np.array([0.0, 4.0]), k), 0, atol=1e-12)
    np.testing.assert_array_equal(tr.at(-1.0), START)
    np.testing.assert_array_equal(tr.at(9.0), tr.at(4.0))


def test_eq16_scalings():
    t = np.linspace(0, 4, 401)
    plain = JointTrajectory(START, GOAL, 4.0)
    w = np.array([0.1, -0.2, 0.3])
    paper = JointTrajectory(START, GOAL, 4.0, [Detour(1.0, 1.0, 7.0, w)])
    absolute = JointTrajectory(START, GOAL, 4.0, [Detour(1.0, 1.0, 7.0, w, scaling="absolute")])
    sstar = avoidance_term((t - 1.0) / 1.0)[:, None]
    np.testing.assert_allclose(paper.at(t) - plain.at(t), 7.0 * w * sstar * (GOAL - START),
                               atol=1e-14)
    np.testing.assert_allclose(absolute.at(t) - plain.at(t), 7.0 * w * sstar, atol=1e-14)
    # Eq. (9) itself
    np.testing.assert_allclose(plain.at(t), START + normal_polynomial(t / 4)[:, None]
                               * (GOAL - START), atol=1e-15)


def test_detour_is_exactly_zero_outside_its_window():
    tr = paper_like()
    plain = JointTrajectory(START, GOAL, 4.0)
    eps = 1e-12  # strictly outside the windows [0.5, 1.5] and [2.5, 3.5]
    t = np.concatenate([np.linspace(0, 0.5 - eps, 50), np.linspace(1.5 + eps, 2.5 - eps, 50),
                        np.linspace(3.5 + eps, 4.0, 50)])
    for k in range(5):
        np.testing.assert_array_equal(tr.at(t, k), plain.at(t, k))


def test_time_derivatives_match_finite_differences():
    tr = paper_like()
    t = np.linspace(0.01, 3.99, 400)
    h = 1e-6
    for k in range(3):
        fd = (tr.at(t + h, k) - tr.at(t - h, k)) / (2 * h)
        scale = np.abs(tr.at(t, k + 1)).max()
        np.testing.assert_allclose(tr.at(t, k + 1), fd, atol=1e-6 * scale)


def _edges(tr):
    return sorted({tr.t0, tr.end_time, *[d.start_time for d in tr.detours],
                   *[d.end_time for d in tr.detours]})


def _jumps(tr, k, h=1e-9):
    e = np.array(_edges(tr))
    return np.abs(tr.at(e + h, k) - tr.at(e - h, k)).max(axis=-1)


def assert_c3(tr, h=1e-9):
    """One-sided limits of x^(k), k = 0..3, agree at every edge (window or trajectory).

    Across [e - h, e + h] a continuous x^(k) changes by at most 2h max|x^(k+1)|;
    on top of that comes the float64 floor of evaluating the profiles: S* has
    coefficients ~400 that cancel (~1e-13 of the gain, times (2 pi / T*)^k for
    the k-th derivative), S^(k)(1) is ~1e-13 of the stroke times (8 / T)^k.
    """
    e = np.array(_edges(tr))
    for k in range(4):
        slope = np.maximum(np.abs(tr.at(e + h, k + 1)), np.abs(tr.at(e - h, k + 1)))
        floor = 1e-12 * max([np.abs(d.gain(tr.stroke)).max() * (2 * np.pi / d.duration) ** k
                             for d in tr.detours]
                            + [np.abs(tr.stroke).max() * (8 / tr.duration) ** k, 1e-3])
        jump = np.abs(tr.at(e + h, k) - tr.at(e - h, k))
        assert (jump <= 1.1 * 2 * h * slope + floor).all(), (k, jump, slope, floor)


def test_c3_at_every_window_edge():
    tr = paper_like()
    assert_c3(tr)
    # the 4th derivative does jump by far more than such a bound: the check can fail
    slope5 = 1e4 * 1e-9  # |x^(5)| ~ 1e4 here, times 2h
    assert _jumps(tr, 4).max() > 1e6 * slope5


@given(st.lists(st.tuples(st.floats(0.05, 1.0), st.floats(-50, 50),
                          st.tuples(*[st.floats(-1, 1)] * 3), st.booleans()),
                min_size=1, max_size=3),
       st.floats(-5, 5), st.floats(0.5, 10))
def test_property_random_detours_are_c3(windows, t0, duration):
    # lay the windows out in order inside [t0, t0 + duration]
    total = sum(w for w, *_ in windows)
    scale = 0.95 * duration / max(total, 1e-9)
    t, detours = t0 + 0.01 * duration, []
    for w, amp, weights, absolute in windows:
        detours.append(Detour(t, w * scale, amp, weights,
                              scaling="absolute" if absolute else "paper"))
        t += w * scale
    tr = JointTrajectory(START, GOAL, duration, detours, t0=t0)
    assert_c3(tr, h=1e-9)
    np.testing.assert_allclose(tr.at(t0 + duration), GOAL, atol=1e-12)


def test_zero_stroke_joint_and_time_origin():
    start, goal = np.array([0.1, 0.2, 0.3]), np.array([0.1, 0.5, 0.3])
    d = Detour(11.0, 1.0, 10.0, [1.0, 1.0, 1.0])
    tr = JointTrajectory(start, goal, 3.0, [d], t0=10.0)
    t = np.linspace(10, 13, 301)
    np.testing.assert_array_equal(tr.at(t)[:, [0, 2]], np.tile(start[[0, 2]], (301, 1)))
    moved = JointTrajectory(start, goal, 3.0, [Detour(11.0, 1.0, 0.5, [1, 1, 1], "absolute")],
                            t0=10.0)
    assert np.abs(moved.at(t)[:, 0] - 0.1).max() > 0.2  # absolute scaling deflects it
    np.testing.assert_array_equal(tr.at(10.0), start)


@pytest.mark.parametrize("kwargs, match", [
    ({"duration": 0.0}, "duration must be > 0"),
    ({"duration": -1.0}, "duration must be > 0"),
    ({"duration": np.nan}, "finite"),
    ({"start": [0.0, np.nan, 0.0]}, "finite"),
    ({"goal": [0.0, 1.0]}, "shape"),
    ({"detours": [Detour(0.5, 1.0, 1.0), Detour(1.2, 1.0, 1.0)]}, "overlap"),
    ({"detours": [Detour(3.5, 1.0, 1.0)]}, "outside"),
    ({"detours": [Detour(-0.1, 1.0, 1.0)]}, "outside"),
])
def test_invalid_trajectories(kwargs, match):
    args = {"start": START, "goal": GOAL, "duration": 4.0, **kwargs}
    with pytest.raises(TrajectoryError, match=match):
        JointTrajectory(**args)


def test_touching_windows_are_allowed():
    tr = JointTrajectory(START, GOAL, 4.0, [Detour(1.0, 1.0, 1.0), Detour(2.0, 1.0, 1.0)])
    assert len(tr.detours) == 2


@pytest.mark.parametrize("kwargs, match", [
    ({"duration": 0.0}, "> 0"), ({"amplitude": np.inf}, "finite"),
    ({"weights": [1.0, 2.0]}, "shape"), ({"scaling": "relative"}, "scaling"),
])
def test_invalid_detours(kwargs, match):
    args = {"start_time": 0.0, "duration": 1.0, "amplitude": 1.0, **kwargs}
    with pytest.raises(TrajectoryError, match=match):
        Detour(**args)


def test_sampling_grid():
    tr = paper_like()
    s = tr.sample(1000.0)
    assert len(s) == 4001 and s.time[0] == 0.0 and s.time[-1] == 4.0
    np.testing.assert_allclose(np.diff(s.time), 1e-3, atol=1e-12)
    odd = JointTrajectory(START, GOAL, 1.0005).sample(1000.0)
    assert odd.time[-1] == 1.0005 and len(odd) == 1002
    np.testing.assert_array_equal(s.jerk, tr.at(s.time, 3))
    with pytest.raises(TrajectoryError):
        tr.sample(0.0)


def test_dict_round_trip():
    tr = paper_like()
    back = JointTrajectory.from_dict(tr.to_dict())
    t = np.linspace(0, 4, 101)
    np.testing.assert_array_equal(back.at(t), tr.at(t))


# ------------------------------------------------------------- timing and limits
def test_minimum_duration_is_tight(rng):
    for _ in range(50):
        a, b = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
        v, acc, j = rng.uniform(0.2, 3, 3), rng.uniform(0.2, 5, 3), rng.uniform(0.5, 20, 3)
        T = minimum_duration(a, b, v, acc, j)
        rep = JointTrajectory(a, b, T).limits_report(v, acc, j)
        assert rep.exact and rep.within_limits
        top = max(r.max() for r in rep.ratios().values())
        assert top == pytest.approx(1.0, abs=1e-12)
        assert not JointTrajectory(a, b, 0.99 * T).limits_report(v, acc, j).within_limits
    assert minimum_duration(START, START, 1, 1, 1) == 0.0
    with pytest.raises(TrajectoryError, match="max_jerk"):
        minimum_duration(START, GOAL, 1, 1, 0)


def test_limits_report_with_detours_against_dense_sampling():
    tr = paper_like()
    rep = tr.limits_report(1.0, 1.0, 1.0)
    assert not rep.exact
    t = np.linspace(0, 4, 400_001)
    for k, peak in zip((1, 2, 3), (rep.peak_velocity, rep.peak_acceleration, rep.peak_jerk),
                       strict=True):
        dense = np.abs(tr.at(t, k)).max(axis=0)
        np.testing.assert_allclose(peak, dense, rtol=1e-6)


@pytest.mark.parametrize("call, name", [
    (lambda: minimum_duration([0, 0, 0], [0, np.nan, 0], 1, 1, 1), "goal"),
    (lambda: minimum_duration([0, np.inf, 0], [0, 0, 0], 1, 1, 1), "start"),
    (lambda: minimum_duration([0, 0, 0], [1, 1, 1], 0, 1, 1), "max_velocity"),
    (lambda: minimum_duration([0, 0, 0], [1, 1, 1], 1, -1, 1), "max_acceleration"),
    (lambda: minimum_duration([0, 0, 0], [1, 1, 1], 1, 1, np.nan), "max_jerk"),
    (lambda: JointTrajectory([0, 0, 0], [1, 1, 1], 1).limits_report(0, 1, 1), "max_velocity"),
    (lambda: JointTrajectory([0, 0, 0], [1, 1, 1], 1).limits_report(1, 0, 1),
     "max_acceleration"),
    (lambda: JointTrajectory([0, 0, 0], [1, 1, 1], 1).limits_report(1, 1, 0), "max_jerk"),
])
def test_errors_name_the_argument(call, name):
    with pytest.raises(TrajectoryError, match=rf"^{name} "):
        call()


def test_limit_ratios_are_peak_over_limit():
    traj = JointTrajectory([0.0, 0.2, -0.1], [0.5, -0.4, 0.3], 2.0)
    rep = traj.limits_report([1.0, 2.0, 3.0], 4.0, [5.0, 6.0, 7.0])
    t = np.linspace(0, 2, 200_001)
    ratios = rep.ratios()
    assert set(ratios) == {"velocity", "acceleration", "jerk"}
    for k, (key, lim) in enumerate((("velocity", [1, 2, 3]), ("acceleration", [4, 4, 4]),
                                    ("jerk", [5, 6, 7])), start=1):
        sampled = np.abs(traj.at(t, k)).max(axis=0) / np.array(lim, float)
        np.testing.assert_allclose(ratios[key], sampled, rtol=1e-6)


def test_a_detour_without_scaling_in_its_dict_is_the_papers():
    d = Detour.from_dict({"start_time": 0.5, "duration": 1.0, "amplitude": 10.0,
                          "weights": [0.1, 0.0, -0.1]})
    assert d.scaling == "paper"


def test_the_basis_of_eq11_and_its_derivatives():
    from spmkit.trajectory.profiles import _basis

    tau = np.linspace(-0.3, 1.4, 37)
    b = _basis(tau, 3)
    assert b.shape == (4, 37, 9)
    w = np.array([0.5, 1.0, 1.5, 2.0]) * np.pi
    np.testing.assert_allclose(b[0, :, 0:8:2], np.sin(np.outer(tau, w)), atol=1e-15)
    np.testing.assert_allclose(b[0, :, 1:8:2], np.cos(np.outer(tau, w)), atol=1e-15)
    np.testing.assert_array_equal(b[0, :, 8], tau)
    h = 1e-5  # every derivative row against a central difference of the row before
    for n in (1, 2, 3):
        fd = (_basis(tau + h, n - 1)[n - 1] - _basis(tau - h, n - 1)[n - 1]) / (2 * h)
        np.testing.assert_allclose(b[n], fd, rtol=1e-6, atol=1e-6 * 40**n)


def test_a_time_origin_survives_new_detours_and_dicts():
    traj = JointTrajectory([0, 0, 0], [0.3, -0.2, 0.1], 2.0, t0=5.0)
    moved = traj.with_detours([Detour(5.5, 1.0, 10.0, [0.1, 0.1, 0.1])])
    assert moved.t0 == 5.0 and moved.end_time == 7.0
    back = JointTrajectory.from_dict(moved.to_dict())
    assert back.t0 == 5.0 and back.to_dict() == moved.to_dict()
    assert set(moved.to_dict()) == {"start", "goal", "duration", "t0", "detours"}


@pytest.mark.parametrize("kwargs, name", [
    ({"start_time": np.nan}, "start_time"), ({"duration": -1.0}, "duration"),
    ({"amplitude": np.inf}, "amplitude"), ({"weights": [1, 2]}, "weights"),
])
def test_detour_errors_name_the_field(kwargs, name):
    args = {"start_time": 0.0, "duration": 1.0, "amplitude": 1.0, "weights": [1, 1, 1]} | kwargs
    with pytest.raises(TrajectoryError, match=rf"^{name} "):
        Detour(**args)


def test_the_limits_report_refines_its_peaks_between_samples():
    # few samples: the parabola through the largest sample and its neighbours finds the
    # peak far better than the samples do (truth: 200 001 samples)
    traj = JointTrajectory([0, 0, 0], [0.5, -0.3, 0.2], 2.0,
                           [Detour(0.4, 1.1, 10.0, [0.05, -0.08, 0.02])])
    rep = traj.limits_report(1.0, 1.0, 1.0, samples=61)
    t = np.linspace(0, 2, 200_001)
    t_coarse = np.linspace(0, 2, 61)
    for k, peak in ((1, rep.peak_velocity), (2, rep.peak_acceleration), (3, rep.peak_jerk)):
        truth = np.abs(traj.at(t, k)).max(axis=0)
        coarse = np.abs(traj.at(t_coarse, k)).max(axis=0)
        assert np.all(np.abs(peak - truth) <= 0.2 * np.abs(coarse - truth) + 1e-6 * truth), k
        assert np.abs(coarse - truth).max() > 1e-3 * truth.max()  # there was something to do


@pytest.mark.parametrize("kwargs, message", [
    ({"start": [0.0, np.nan, 0.0]}, "start must be finite, got [0.0, nan, 0.0]"),
    ({"start": "abc"}, "start must be 3 numbers, got 'abc'"),
    ({"t0": np.nan}, "t0 must be finite"),
    ({"detours": [Detour(0.2, 0.5, 1.0), Detour(1.0, 1.0, 1.0), Detour(1.5, 1.0, 1.0)]},
     "detour windows overlap: [1, 2] and [1.5, 2.5] s"),
])
def test_trajectory_errors_name_the_argument(kwargs, message):
    args = {"start": START, "goal": GOAL, "duration": 4.0, **kwargs}
    with pytest.raises(TrajectoryError) as err:
        JointTrajectory(**args)
    assert message in str(err.value)


def test_a_bad_sampling_rate_names_rate_hz():
    with pytest.raises(TrajectoryError, match="rate_hz"):
        JointTrajectory(START, GOAL, 4.0).times(0.0)


# ------------------------------------------------------------ careless and hostile input
# (each failed on the code before the fix it guards: the trust rounds' findings)
def test_the_speed_bound_is_an_upper_bound():
    from spmkit.trajectory import Detour

    tr = JointTrajectory(START, GOAL, 4.0, [Detour(0.5, 1.0, 10, [0.1, -0.05, 0.02]),
                                            Detour(2.0, 0.7, 200, [0.01, 0.1, -0.1])])
    t = np.linspace(0, 4, 400_001)
    peak = np.linalg.norm(tr.at(t, 1), axis=1).max()
    assert peak <= tr.speed_bound() and peak >= 0.5 * tr.speed_bound()


@pytest.mark.parametrize("rate", [1e300, 1e9])
def test_sampling_a_trajectory_is_bounded(rate):
    tr = JointTrajectory(START, GOAL, 4.0)
    t = time.perf_counter()
    with pytest.raises(TrajectoryError, match="samples is more than the limit"):
        tr.sample(rate)
    with pytest.raises(TrajectoryError):
        JointTrajectory(START, GOAL, 1e300).times(1.0)
    assert time.perf_counter() - t < 1.0
