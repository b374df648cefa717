"""
Known limits found by fuzzing (docs/method.md, "Known limits"), kept as strict xfails.

Each test states what a user should get; it fails today (xfail). When a change fixes one,
the test passes, strict xfail turns that into a failure, and the marker (and the entry in
docs/method.md) is to be removed.
"""

import pytest

from tlp_planner_ros.core.limits import Limits
from tlp_planner_ros.core.paths import SplinePath
from tlp_planner_ros.core.planner import plan, PlannerOptions
from tlp_planner_ros.core.problem import PlanningProblem

SLOW = PlannerOptions(sample_rate=100.0)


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
