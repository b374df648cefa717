"""Tests of the reference planning problems."""

import numpy as np
import pytest

from tlp_planner_ros.core.cases import (butterfly_case, franka_case, FRANKA_WAYPOINTS,
                                        random_spline_case, wave_waypoints)
from tlp_planner_ros.core.paths.butterfly import ButterflyPath
from tlp_planner_ros.core.paths.spline import random_spline_path, SplinePath
from tlp_planner_ros.core.problem import BoundaryState, PlanningProblem


def test_butterfly_case():
    problem = butterfly_case()
    assert isinstance(problem, PlanningProblem) and isinstance(problem.path, ButterflyPath)
    assert problem.grid_points == 1000 and problem.robot is None
    limits = problem.limits
    assert limits.dof == 2 and limits.feedrate == 100.0
    np.testing.assert_array_equal(limits.acceleration_upper, [800.0, 800.0])
    np.testing.assert_array_equal(limits.acceleration_lower, [-800.0, -800.0])
    np.testing.assert_array_equal(limits.jerk_upper, [3000.0, 3000.0])
    np.testing.assert_array_equal(limits.jerk_lower, [-3000.0, -3000.0])
    assert limits.bounds('velocity') is None and limits.bounds('torque') is None
    assert problem.start.at_rest and problem.goal.at_rest
    moving = BoundaryState(velocity=np.array([10.0, 0.0]))
    other = butterfly_case(grid_points=200, start=moving)
    assert other.grid_points == 200 and other.start is moving and other.goal.at_rest


def test_franka_case_stays_inside_joint_limits_and_can_hold_itself():
    problem = franka_case()
    robot, limits = problem.robot, problem.limits
    assert problem.grid_points == 1000 and robot.dof == 7 and limits.dof == 7
    assert isinstance(problem.path, SplinePath)
    assert 4 <= FRANKA_WAYPOINTS.shape[0] <= 6
    samples = problem.path.evaluate(np.linspace(0.0, 1.0, 4001))
    assert np.all(samples.q.min(axis=0) - robot.position_lower > 0.75)
    assert np.all(robot.position_upper - samples.q.max(axis=0) > 0.75)
    sweep = samples.q.max(axis=0) - samples.q.min(axis=0)
    assert 1.5 <= sweep[0] <= 2.5 and sweep.max() == sweep[0]
    # Gravity alone must leave room under the torque limit everywhere (else infeasible).
    _, _, gravity = robot.torque_coefficients(samples)
    assert np.all(np.abs(gravity) < 0.92 * limits.torque_upper)
    assert np.abs(gravity).max() > 0.8 * 25.0
    np.testing.assert_allclose(limits.torque_upper, [25, 25, 25, 25, 12, 12, 12])
    np.testing.assert_allclose(limits.jerk_upper, 40.0)
    assert problem.start.at_rest and problem.goal.at_rest


def test_the_wave_is_a_long_joint_path_inside_the_joint_limits():
    """The node's long joint path: 10.7 rad of travel, six waves, 1 rad from every limit."""
    from tlp_planner_ros.core.robot.model import RobotModel
    robot = RobotModel.franka_panda()
    waypoints = wave_waypoints(3000)
    assert waypoints.shape == (3000, 7)
    np.testing.assert_array_equal(waypoints[0], FRANKA_WAYPOINTS[0])
    travel = np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum()
    assert travel == pytest.approx(10.7, abs=0.05)  # chord length in joint space
    assert np.all(waypoints.min(axis=0) - robot.position_lower > 1.0)
    assert np.all(robot.position_upper - waypoints.max(axis=0) > 1.0)


def test_random_spline_case_is_seeded():
    problem = random_spline_case(3)
    again = random_spline_case(3)
    other = random_spline_case(4)
    assert problem.grid_points == 1001 and problem.limits.dof == 7
    np.testing.assert_array_equal(problem.path.waypoints, again.path.waypoints)
    np.testing.assert_array_equal(problem.path.waypoints, random_spline_path(3).waypoints)
    assert not np.array_equal(problem.path.waypoints, other.path.waypoints)
    for kind, nominal in (('velocity', 1.0), ('acceleration', 5.0), ('jerk', 50.0)):
        upper, lower = problem.limits.bounds(kind)
        np.testing.assert_array_equal(upper, again.limits.bounds(kind)[0])
        assert np.all((upper >= 0.9 * nominal) & (upper <= 1.1 * nominal))
        assert np.all((-lower >= 0.9 * nominal) & (-lower <= 1.1 * nominal))
        assert not np.allclose(upper, -lower)
        assert not np.allclose(upper, other.limits.bounds(kind)[0])
    # The factors come from the same generator, after the waypoints.
    rng = np.random.default_rng(3)
    rng.uniform(-0.5, 0.5, (50, 7))
    np.testing.assert_array_equal(problem.limits.velocity_upper, rng.uniform(0.9, 1.1, 7))
    np.testing.assert_array_equal(problem.limits.velocity_lower, -rng.uniform(0.9, 1.1, 7))


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_random_spline_case_paths_are_regular(seed):
    samples = random_spline_case(seed).path.evaluate(np.linspace(0.0, 1.0, 2001))
    assert np.all(np.isfinite(samples.dddq))
    assert np.linalg.norm(samples.dq, axis=1).min() > 0.0
