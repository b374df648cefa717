"""Time mapping of planned profiles: exactness of the closed form, rest models, sampling."""

import numpy as np
import pytest

from tlp_planner_ros.core.timing.profile import (_stumpff, Profile, ProfileStops, REGULAR,
                                                 REST_GOAL, REST_START, sample_times)


def test_stumpff_series_and_closed_form_agree_at_the_switch():
    """The series used near z = 0 and the closed forms match on both sides of the switch."""
    for z in (-1.001e-3, -0.999e-3, 0.999e-3, 1.001e-3, 0.0):
        s, c, ch = _stumpff(np.array([z]))
        root = np.sqrt(abs(z)) if z else 1.0
        if z > 0:
            exact = (np.sinh(root) / root, (np.cosh(root) - 1) / z, np.cosh(root))
        elif z < 0:
            exact = (np.sin(root) / root, (1 - np.cos(root)) / -z, np.cos(root))
        else:
            exact = (1.0, 0.5, 1.0)
        assert s[0] == pytest.approx(exact[0], rel=1e-13)
        assert c[0] == pytest.approx(exact[1], rel=1e-11)
        assert ch[0] == pytest.approx(exact[2], rel=1e-13)


def _random_profile(seed: int, points: int = 40) -> Profile:
    """Return a third-order profile with positive a and random b (a from exact kinematics)."""
    rng = np.random.default_rng(seed)
    s = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, points - 1)]))
    s /= s[-1]
    b = rng.uniform(-0.5, 0.5, points)
    a = np.empty(points)
    a[0] = 1.0
    a[1:] = a[0] + np.cumsum(np.diff(s) * (b[:-1] + b[1:]))
    assert np.all(a > 0.2)
    return Profile.third_order(s, a, b)


def test_regular_intervals_follow_the_quadratic_exactly():
    """Sampled s-dot^2 equals a_i + 2 b_i x + c_i x^2 and s-ddot equals b_i + c_i x."""
    profile = _random_profile(1)
    times = profile.node_times()
    t = np.linspace(0.0, times[-1], 5000)
    s, sd, sdd, sddd = profile.state(t, times)
    index = np.clip(np.searchsorted(profile.s, s, side='right') - 1, 0, profile.h.size - 1)
    x = s - profile.s[index]
    a_expected = profile.a[index] + 2 * profile.b[index] * x + profile.c[index] * x ** 2
    np.testing.assert_allclose(sd ** 2, a_expected, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sdd, profile.b[index] + profile.c[index] * x, atol=1e-9)
    np.testing.assert_allclose(sddd, profile.c[index] * sd, atol=1e-9)


def test_node_times_match_quadrature_of_inverse_velocity():
    """Interval durations equal the integral of 1 / sqrt(a(s)) (Gauss-Legendre, 40 nodes)."""
    profile = _random_profile(2)
    nodes, weights = np.polynomial.legendre.leggauss(40)
    expected = []
    for i, h in enumerate(profile.h):
        x = (nodes + 1) * h / 2
        a = profile.a[i] + 2 * profile.b[i] * x + profile.c[i] * x ** 2
        expected.append(np.sum(weights / np.sqrt(a)) * h / 2)
    np.testing.assert_allclose(profile.interval_durations(), expected, rtol=1e-12)


def test_sampled_positions_are_continuous_and_reach_the_end():
    """s(t) is continuous and monotone and s-dot is continuous across grid points."""
    profile = _random_profile(3)
    times = profile.node_times()
    s, sd, _, _ = profile.state(np.linspace(0, times[-1], 20001), times)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0, abs=1e-14)
    assert np.all(np.diff(s) > 0)
    eps = 1e-10
    left = profile.state(times[1:-1] - eps, times)[1]
    right = profile.state(times[1:-1] + eps, times)[1]
    np.testing.assert_allclose(left, right, rtol=1e-7)


def test_rest_models_start_and_stop_with_constant_jerk():
    """At rest ends s = j t^3 / 6: a_1 = 1.5 h b_1, finite time, smooth joins."""
    s = np.linspace(0.0, 1.0, 11)
    h = s[1] - s[0]
    b = np.array([0.0, 0.4, 0.5, 0.5, 0.4, 0.0, -0.3, -0.5, -0.5, -0.4, 0.0])
    a = np.zeros(11)
    a[1] = 1.5 * h * b[1]
    for i in range(1, 8):
        a[i + 1] = a[i] + h * (b[i] + b[i + 1])
    # the last interval is the rest model: a_9 = a_8 + h (b_8 + b_9) and a_9 = -1.5 h b_9
    b[9] = -(a[8] + h * b[8]) / (2.5 * h)
    a[9] = -1.5 * h * b[9]
    profile = Profile.third_order(s, a, b)
    assert profile.kind[0] == REST_START and profile.kind[-1] == REST_GOAL
    assert np.all(profile.kind[1:-1] == REGULAR)
    tau = profile.interval_durations()
    assert tau[0] == pytest.approx(3 * h / np.sqrt(a[1]))
    assert tau[-1] == pytest.approx(3 * h / np.sqrt(a[9]))
    times = profile.node_times()
    t = np.linspace(0, tau[0], 50, endpoint=False)
    s_t, sd, sdd, sddd = profile.state(t, times)
    jerk = b[1] ** 1.5 / np.sqrt(6 * h)
    np.testing.assert_allclose(s_t, jerk * t ** 3 / 6, atol=1e-15)
    np.testing.assert_allclose(sddd, jerk)
    # joins: velocity and acceleration continuous at the first and last interior nodes
    for node in (1, 9):
        before = profile.state(np.array([times[node] - 1e-9]), times)
        after = profile.state(np.array([times[node] + 1e-9]), times)
        assert before[1][0] == pytest.approx(after[1][0], rel=1e-6)
        assert before[2][0] == pytest.approx(after[2][0], rel=1e-5, abs=1e-9)
    end = profile.state(np.array([times[-1]]), times)
    assert end[0][0] == pytest.approx(1.0) and end[1][0] == 0.0 and end[2][0] == 0.0


def test_profile_that_stops_inside_an_interval_is_rejected():
    """A quadratic a(s) that reaches zero between grid points cannot be timed."""
    s = np.array([0.0, 0.5, 1.0])
    profile = Profile(s=s, a=np.array([0.01, 0.01, 0.01]), b=np.array([-1.0, 0.0]),
                      c=np.array([4.0, 0.0]), kind=np.array([REGULAR, REGULAR]), order=3)
    with pytest.raises(ValueError, match='interval 0'):
        profile.interval_durations()


def _one_interval(h: float, a0: float, a1: float, b0: float, c: float) -> Profile:
    """Return a single regular interval with the given ends and s-ddot = b0 + c x."""
    return Profile(s=np.array([0.0, h]), a=np.array([a0, a1]), b=np.array([b0]),
                   c=np.array([c]), kind=np.array([REGULAR]), order=3)


@pytest.mark.parametrize('h', (0.5, 0.95, 0.99, 0.999999))
def test_an_interval_near_the_turning_point_of_its_closed_form_is_timed_exactly(h):
    """Time a = 1 - x^2 (x = sin t): the guess lies past the turning point, tau = asin h."""
    profile = _one_interval(h, 1.0, 1.0 - h * h, 0.0, -1.0)
    assert profile.interval_durations()[0] == pytest.approx(np.arcsin(h), rel=1e-12)


def test_an_interval_ending_at_zero_speed_while_braking_is_timed():
    """Time a = (1 - x)(1 - x / 2): s-dot is zero at the end, s-ddot < 0 (x touches h)."""
    profile = _one_interval(1.0, 1.0, 0.0, -0.75, 0.5)
    # integral of (a(x))^(-1/2): with u = sqrt(1 - x), 2 sqrt(2) asinh(1)
    expected = 2.0 * np.sqrt(2.0) * np.arcsinh(1.0)
    assert profile.interval_durations()[0] == pytest.approx(expected, rel=1e-9)
    end = profile.state(np.array([expected]))
    assert end[0][0] == pytest.approx(1.0, abs=1e-12) and end[1][0] == pytest.approx(0.0)
    assert end[2][0] == pytest.approx(-0.25, rel=1e-6)  # s-ddot = b0 + c h


def test_sample_times_are_uniform_and_end_exactly():
    """Uniform at the rate, strictly increasing, last sample at the end, no tiny last step."""
    t = sample_times(0.01234, 1000.0)
    np.testing.assert_allclose(np.diff(t[:-1]), 1e-3)
    assert t[0] == 0.0 and t[-1] == 0.01234 and np.all(np.diff(t) > 0)
    t = sample_times(0.012 + 1e-12, 1000.0)
    assert t[-1] == pytest.approx(0.012) and np.min(np.diff(t)) > 0.5e-3
    with pytest.raises(ValueError, match='sample rate'):
        sample_times(1.0, 0.0)


def test_sample_times_with_an_offset_fall_on_a_grid_that_started_before():
    """The start, then 0.4 ms + k ms (a window of a long path), then the exact end."""
    t = sample_times(0.0052, 1000.0, offset=4e-4)
    np.testing.assert_allclose(t, [0.0, 4e-4, 1.4e-3, 2.4e-3, 3.4e-3, 4.4e-3, 5.2e-3],
                               atol=1e-15)
    t = sample_times(0.0052, 1000.0, offset=-1e-13)  # on the grid up to rounding
    assert t[0] == 0.0 and t[1] == pytest.approx(1e-3) and t[-1] == 0.0052
    assert list(sample_times(3e-4, 1000.0, offset=4e-4)) == [0.0, 3e-4]  # ends before it
    t = sample_times(0.0052, 1000.0, offset=1e-13)  # a grid instant just after the start
    assert t[0] == 0.0 and t[1] == pytest.approx(1e-3) and np.all(np.diff(t) > 1e-9)
    assert np.all(np.diff(sample_times(0.0044 + 1e-10, 1000.0, offset=4e-4))[1:] > 0.5e-3)


def test_interval_crossing_zero_before_its_end_is_a_stop():
    """
    Report an interval whose a(x) falls through zero as a stop, not an error of the input.

    An LP solution can end an interval at a tiny negative a (here -3e-8, clipped to 0) with
    s-ddot < 0 all along: the quadratic never gets to the end (fuzz case 410). The time
    mapping used to raise a plain ValueError from its Newton iteration, which the planner
    passed on as if the input were wrong.
    """
    s = np.array([0.0, 1.0, 2.0])
    profile = Profile.third_order(s, np.array([1.7e-15, -3.06e-8, 1.0]),
                                  np.array([-6.6e-9, -2.4e-8, 1.0]))
    assert profile.rest_interval() == (0, 's-dot reaches zero between its grid points')
    with pytest.raises(ProfileStops, match='profile stops on interval 0'):
        profile.interval_durations()
