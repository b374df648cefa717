"""
Known limits found by fuzzing (docs/method.md, "Known limits"), kept as strict xfails.

Each test states what a user should get; it fails today (xfail). When a change fixes one,
the test passes, strict xfail turns that into a failure, and the marker (and the entry in
docs/method.md) is to be removed.
"""

import numpy as np
import pytest

from tlp_planner_ros.core.limits import Limits
from tlp_planner_ros.core.paths import ButterflyPath, SplinePath
from tlp_planner_ros.core.planner import plan, PlannerOptions
from tlp_planner_ros.core.problem import BoundaryState, PlanningProblem

SLOW = PlannerOptions(sample_rate=100.0)


@pytest.mark.xfail(strict=True, reason='slow feed through a near-cusp: (7) holds a = 0 '
                   'beside it (docs/method.md, known limits)')
def test_butterfly_plans_at_a_slow_feed():
    """The butterfly planned at 100 mm/s plans at 2 mm/s too (moving slower is possible)."""
    limits = Limits.symmetric(2, acceleration=800.0, jerk=3000.0, feedrate=2.0)
    result = plan(PlanningProblem(path=ButterflyPath(), limits=limits, grid_points=1000),
                  SLOW)
    assert result.feasible, result.message


@pytest.mark.xfail(strict=True, reason='a degenerate optimum of the second-order method puts '
                   'a = 0 at a grid point (docs/method.md, known limits)')
def test_second_order_method_plans_a_reversing_axis():
    """The second-order lower bound exists wherever TLP plans (here a 1-axis reversal)."""
    problem = PlanningProblem(path=SplinePath([[-0.4], [-0.2], [-0.6], [0.4], [0.3]]),
                              limits=Limits.symmetric(1, velocity=0.15, acceleration=1.0,
                                                      jerk=0.2),
                              grid_points=20)
    assert plan(problem, SLOW).feasible
    result = plan(problem, PlannerOptions(method='second-order', sample_rate=100.0))
    assert result.feasible, result.message


@pytest.mark.xfail(strict=True, raises=ValueError, reason='absolute 1e-9 floor of the '
                   'boundary consistency check (docs/method.md, known limits)')
def test_a_path_through_a_moving_state_plans_from_it_in_any_unit():
    """A path built through a cruising state plans from that state, in nanometres too."""
    waypoints = 1e6 * np.array([[0.274, -0.46, -0.918], [-0.967, 0.627, 0.826],
                                [0.213, 0.459, 0.087], [0.87, 0.632, -0.995],
                                [0.715, -0.933, 0.459], [-0.649, 0.726, 0.083]])
    chord = waypoints[1] - waypoints[0]
    velocity = 9.4e6 * chord / np.linalg.norm(chord)  # 9.4 mm/s in nm/s
    acceleration = np.zeros(3)
    path, _ = SplinePath.through_states(waypoints, velocity, acceleration)
    limits = Limits.symmetric(3, velocity=2e7, acceleration=2e8, jerk=5e9)
    result = plan(PlanningProblem(path=path, start=BoundaryState(velocity, acceleration),
                                  limits=limits, grid_points=500), SLOW)
    assert result.feasible
