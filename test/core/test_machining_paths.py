"""The machining paths: a raster over a free-form surface, a 5-axis pass around a blade."""

import numpy as np
import pytest

from tlp_planner_ros.core.paths import power
from tlp_planner_ros.core.paths.blade import BladePath
from tlp_planner_ros.core.paths.raster import HeightField, RasterPath, Wave

SURFACE = HeightField([Wave(8.0, 2 * np.pi / 400, 2 * np.pi / 300),
                       Wave(1.5, 2 * np.pi / 90, 2 * np.pi / 70, 0.3, 1.1)])


def _derivatives_agree(path, s, step, tolerance):
    """Central differences of q, q', q'' against q', q'', q''' at ``s``."""
    here, up, down = path.evaluate(s), path.evaluate(s + step), path.evaluate(s - step)
    for lower, higher in (('q', 'dq'), ('dq', 'ddq'), ('ddq', 'dddq')):
        difference = (getattr(up, lower) - getattr(down, lower)) / (2.0 * step)
        scale = np.abs(getattr(here, higher)).max(axis=0) + 1.0
        np.testing.assert_array_less(np.abs(difference - getattr(here, higher)).max(axis=0),
                                     tolerance * scale)


def test_the_height_field_partials_are_its_derivatives():
    """Every partial up to third order against central differences of the one below."""
    x, y = np.linspace(0.0, 200.0, 37), np.linspace(0.0, 100.0, 37)
    step = 1e-4
    here = SURFACE.partials(x, y)
    for key in ('', 'x', 'y', 'xx', 'xy', 'yy'):
        for axis in 'xy':
            up = SURFACE.partials(x + step * (axis == 'x'), y + step * (axis == 'y'))
            down = SURFACE.partials(x - step * (axis == 'x'), y - step * (axis == 'y'))
            target = ''.join(sorted(key + axis))
            np.testing.assert_allclose((up[key] - down[key]) / (2 * step), here[target],
                                       atol=1e-7)


def test_a_raster_is_c3_and_its_derivatives_are_exact():
    """Lines and turns join with q, q', q'', q''' continuous; derivatives match differences."""
    path = RasterPath(4, 200.0, 0.5, SURFACE, turn=3.0)
    _derivatives_agree(path, np.linspace(0.5, path.domain[1] - 0.5, 301), 1e-4, 1e-6)
    for junction in path._xy.breaks[1:-1]:
        before, after = path.evaluate(np.array([junction - 1e-10])), path.evaluate(
            np.array([junction + 1e-10]))
        for name in ('q', 'dq', 'ddq', 'dddq'):
            np.testing.assert_allclose(getattr(before, name), getattr(after, name), atol=1e-6)
    # lines at unit speed in x-y, y steps by the step-over line after line
    line = path.evaluate(np.linspace(10.0, 190.0, 5))
    np.testing.assert_allclose(np.linalg.norm(line.dq[:, :2], axis=1), 1.0, atol=1e-12)
    second = path.evaluate(np.array([path.length + path.turn + 100.0]))
    assert second.q[0, 1] == pytest.approx(0.5) and second.dq[0, 0] == pytest.approx(-1.0)


@pytest.mark.skipif(power._path_native is None, reason='_path_native not built')
@pytest.mark.parametrize('waves', [2, 20])
def test_the_compiled_raster_evaluation_equals_numpy(waves):
    """The compiled z pass against numpy: lines and turns, sorted or not, few or many waves."""
    rng = np.random.default_rng(waves)
    surface = HeightField([Wave(rng.uniform(0.1, 8.0), rng.uniform(0.001, 0.3),
                                rng.uniform(0.001, 0.3), rng.uniform(0, 6), rng.uniform(0, 6))
                           for _ in range(waves)])
    path = RasterPath(5, 200.0, 0.5, surface, turn=3.0)
    grid = path.default_grid(4000)
    for s in (grid, rng.permutation(grid), np.repeat(grid[::7], 3)):
        compiled, numpy = path.evaluate(s, native=True), path.evaluate(s, native=False)
        for name in ('q', 'dq', 'ddq', 'dddq'):
            value, expected = getattr(compiled, name), getattr(numpy, name)
            assert value.shape == (s.size, 3)
            np.testing.assert_allclose(value, expected, rtol=1e-12,
                                       atol=1e-12 * np.abs(expected).max())


def test_a_raster_grid_is_dense_at_the_turns():
    """turn_points per turn; on a line the spacing runs from 0.4 to 1.6 of its mean."""
    path = RasterPath(3, 200.0, 0.5, SURFACE, turn=3.0, turn_points=24)
    grid = path.default_grid(1000)
    assert grid[0] == 0.0 and grid[-1] == path.domain[1]
    assert np.all(np.diff(grid) > 0.0)
    on_turn = (grid > 200.0) & (grid < 203.0)
    assert on_turn.sum() == 23
    spacing = np.diff(grid[grid <= 200.0])
    assert spacing.max() / spacing.min() == pytest.approx(4.0, rel=0.05)


def test_a_blade_pass_has_exact_derivatives_and_a_continuous_rotary_axis():
    """Five axes; C turns once per turn, fastest at the section's edges."""
    path = BladePath(3.0)
    s = np.linspace(0.01, 2.99, 997)
    _derivatives_agree(path, s, 1e-6, 1e-5)
    samples = path.evaluate(np.linspace(0.0, 3.0, 30001))
    assert np.abs(np.diff(samples.q[:, 4])).max() < 0.05  # unwrapped, no jump of 2 pi
    assert samples.q[-1, 4] - samples.q[0, 4] == pytest.approx(3 * 2 * np.pi + 3 * 0.002)
    # C' = 2 pi nu'(phi) + twist: a / b at the edges, b / a on the flanks
    rates = samples.dq[:, 4] - 0.002
    assert rates.max() / rates.min() == pytest.approx((30.0 / 4.0) ** 2, rel=1e-6)
    np.testing.assert_allclose(samples.q[:, 2], 0.5 * np.linspace(0.0, 3.0, 30001))


@pytest.mark.skipif(power._path_native is None, reason='_path_native not built')
@pytest.mark.parametrize('native', [True, False])
def test_a_blade_pass_evaluates_the_same_compiled_and_in_numpy(native):
    """The compiled pass against numpy, sorted or not; both meet the derivative checks."""
    path = BladePath(7.5, chord=40.0, thickness=6.0, pitch=0.8, twist=0.01, lean=0.2,
                     tilt=0.1)
    s = np.linspace(0.0, 7.5, 6001)
    for points in (s, np.random.default_rng(3).permutation(s)):
        compiled = path.evaluate(points, native=True)
        numpy = path.evaluate(points, native=False)
        for name in ('q', 'dq', 'ddq', 'dddq'):
            expected = getattr(numpy, name)
            np.testing.assert_allclose(getattr(compiled, name), expected, rtol=1e-12,
                                       atol=1e-12 * np.abs(expected).max())
    inner = np.linspace(0.01, 7.49, 501)
    here, up, down = (path.evaluate(x, native=native)
                      for x in (inner, inner + 1e-6, inner - 1e-6))
    np.testing.assert_allclose((up.ddq - down.ddq) / 2e-6, here.dddq, rtol=1e-5, atol=1e-3)


@pytest.mark.skipif(power._path_native is None, reason='_path_native not built')
def test_the_compiled_passes_refuse_arrays_of_the_wrong_size_or_type():
    """A ValueError naming what was expected, never a write out of bounds."""
    native = power._path_native
    waves, xy = np.ones((2, 5)), np.zeros((4, 10, 2))
    with pytest.raises(ValueError, match='out \\(4, K, 3\\)'):
        native.surface(waves, xy, np.empty((4, 10, 2)))
    with pytest.raises(ValueError, match='waves: expected float64'):
        native.surface(np.ones((2, 5), dtype=np.int64), xy, np.empty((4, 10, 3)))
    with pytest.raises(ValueError, match='numbers \\(7,\\)'):
        native.blade(np.ones(6), np.zeros(10), np.empty((4, 10, 5)))
    with pytest.raises(ValueError, match='out \\(4, K, 5\\)'):
        native.blade(np.ones(7), np.zeros(10), np.empty((4, 9, 5)))
    with pytest.raises(ValueError, match='u: expected float64'):
        native.blade(np.ones(7), np.zeros(10, dtype=np.int64), np.empty((4, 10, 5)))
    with pytest.raises(ValueError, match='s: expected float64'):  # the spline evaluation's
        native.evaluate(np.array([0.0, 1.0]), np.zeros(4), 1, 1, 4, np.zeros(3, dtype=np.int64),
                        np.empty(12))
