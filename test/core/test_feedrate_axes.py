"""A feedrate over some axes only: the tool tip of a 5-axis pass, its rotary axes apart."""

from dataclasses import replace

import numpy as np
import pytest

from tlp_planner_ros.core.cases import blade_case, BLADE_FEEDRATE
from tlp_planner_ros.core.constraints.kinematic import FeedrateConstraint
from tlp_planner_ros.core.limits import Limits
from tlp_planner_ros.core.paths.base import AxisSubset
from tlp_planner_ros.core.planner import plan
from tlp_planner_ros.core.problem import BoundaryState
from tlp_planner_ros.offline.limits_file import limits_from_mapping


def test_the_feedrate_bounds_only_its_axes():
    """V^2 / |q'_xyz|^2: the rotary axes' rates do not enter the bound."""
    path = blade_case(2.0).path
    samples = path.evaluate(np.linspace(0.0, 2.0, 50))
    tip = FeedrateConstraint(10.0, (0, 1, 2)).velocity_bound(samples)
    np.testing.assert_allclose(tip, 100.0 / np.sum(samples.dq[:, :3] ** 2, axis=1))
    every = FeedrateConstraint(10.0).velocity_bound(samples)
    assert np.all(every < tip)
    view = AxisSubset(path, (0, 1, 2)).evaluate(samples.s)
    np.testing.assert_array_equal(view.dddq, samples.dddq[:, :3])


def test_a_blade_pass_plans_at_its_tool_tip_feedrate():
    """The tip runs at 1 000 mm/min on the flanks, A and C slow it at the edges."""
    problem = blade_case(2.0)
    result = plan(problem)
    assert result.feasible, result.message
    check = result.verification
    tip = np.linalg.norm(result.trajectory.qd[:, :3], axis=1)
    assert check.feedrate_max == pytest.approx(tip.max())
    assert check.feedrate_max <= BLADE_FEEDRATE * (1.0 + 1e-3)
    assert check.feedrate_max >= 0.98 * BLADE_FEEDRATE  # the feedrate binds somewhere
    # the whole velocity vector (mm and rad mixed) is faster than the feedrate: not bounded
    assert np.linalg.norm(result.trajectory.qd, axis=1).max() > tip.max()
    for kind in ('velocity', 'acceleration', 'jerk'):
        assert getattr(check, kind) <= 1.0 + 2e-3, (kind, getattr(check, kind))
    # the rotary axes' limits bind (at the edges C turns fast)
    assert max(check.velocity, check.acceleration, check.jerk) > 0.99


def test_feedrate_axes_are_checked_and_read_from_files():
    """Indices in range and distinct; names or indices in a limits file."""
    with pytest.raises(ValueError, match='feedrate_axes'):
        Limits.symmetric(3, velocity=1.0, feedrate=1.0, feedrate_axes=(0, 3))
    with pytest.raises(ValueError, match='feedrate_axes'):
        Limits.symmetric(3, velocity=1.0, feedrate=1.0, feedrate_axes=(1, 1))
    limits = limits_from_mapping({'velocity': 1.0, 'feedrate': 2.0,
                                  'feedrate_axes': ['x', 2]}, ['x', 'y', 'z', 'A'])
    assert limits.feedrate_axes == (0, 2)
    with pytest.raises(ValueError, match="limits.feedrate_axes: 'B' is not an axis"):
        limits_from_mapping({'feedrate': 2.0, 'feedrate_axes': ['B']}, ['x', 'y', 'z', 'A'])


def test_a_start_state_is_held_to_the_feedrate_of_its_axes():
    """A moving start within the limits plans; one over the tip's feedrate is refused for it."""
    problem = blade_case(1.0)
    ends = problem.path.evaluate(np.array([0.0]))
    # the pass starts at an edge, where C turns fast: start at half of C's limit
    sd = 0.5 * problem.limits.velocity_upper[4] / abs(ends.dq[0, 4])
    start = BoundaryState(velocity=ends.dq[0] * sd, acceleration=ends.ddq[0] * sd * sd)
    result = plan(replace(problem, start=start))
    assert result.feasible, result.message
    # every per-axis velocity limit far away, so that only the feedrate can refuse the start
    loose = replace(problem.limits, velocity_upper=problem.limits.velocity_upper * 100.0,
                    velocity_lower=problem.limits.velocity_lower * 100.0)
    tip = float(np.linalg.norm(ends.dq[0, :3]))
    too_fast = BoundaryState(velocity=ends.dq[0] * 1.2 * BLADE_FEEDRATE / tip)
    with pytest.raises(ValueError, match='start feedrate 20 exceeds the feedrate limit 16.6667'):
        plan(replace(problem, limits=loose, start=too_fast))
