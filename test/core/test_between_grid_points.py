"""Limits between grid points (core/constraints/between.py): rows where a plan bulges over."""

import numpy as np
import pytest

from tlp_planner_ros.core.algorithm.tlp import solve_tlp
from tlp_planner_ros.core.cases import butterfly_case, random_spline_case
from tlp_planner_ros.core.constraints.between import BetweenGridPoints, TOLERANCE
from tlp_planner_ros.core.constraints.kinematic import kinematic_constraints
from tlp_planner_ros.core.limits import Limits
from tlp_planner_ros.core.paths.butterfly import ButterflyPath
from tlp_planner_ros.core.paths.sampled import SampledPath
from tlp_planner_ros.core.paths.spline import SplinePath
from tlp_planner_ros.core.planner import plan, PlannerOptions
from tlp_planner_ros.core.problem import PlanningProblem
from tlp_planner_ros.core.programs.grid import GridModel, ParameterBoundary
from tlp_planner_ros.core.programs.program import continues
from tlp_planner_ros.core.programs.third_order import third_order_lp
from tlp_planner_ros.core.solvers import solve, SolverOptions

GRID_ONLY = PlannerOptions(between_grid_points=False)


def test_butterfly_jerk_held_between_grid_points():
    """The butterfly's jerk bulged 3.9 % over its limit inside intervals; now it does not."""
    problem = butterfly_case(1000)
    grid_only = plan(problem, GRID_ONLY)
    held = plan(problem)
    assert grid_only.feasible and held.feasible
    assert grid_only.verification.jerk > 1.03  # the defect this guards against
    assert held.objectives['rows_between_points'] > 0
    assert held.verification.within({'velocity': 1e-3, 'acceleration': 1e-3, 'jerk': 1e-3,
                                     'feedrate': 1e-3})
    assert held.motion_time == pytest.approx(grid_only.motion_time, rel=1e-4)
    assert held.motion_time >= grid_only.motion_time


def test_random_spline_every_kind_held_between_grid_points():
    """On a 7-axis spline velocity, acceleration and jerk all bulged over; none does now."""
    problem = random_spline_case(0)
    grid_only = plan(problem, GRID_ONLY)
    held = plan(problem)
    assert grid_only.verification.acceleration > 1.005
    assert grid_only.verification.jerk > 1.005
    for kind in ('velocity', 'acceleration', 'jerk'):
        assert getattr(held.verification, kind) <= 1.0 + 1e-3, kind
    assert held.motion_time == pytest.approx(grid_only.motion_time, rel=5e-4)


def test_other_methods_keep_the_paper_programs():
    """The LP baseline and the second-order optimum are the paper's, rows at grid points."""
    problem = butterfly_case(300)
    for method in ('lp', 'second-order'):
        default = plan(problem, PlannerOptions(method=method))
        grid_only = plan(problem, PlannerOptions(method=method, between_grid_points=False))
        assert default.motion_time == grid_only.motion_time
        assert 'rows_between_points' not in default.objectives


def _hump(h=0.5, excess=0.25):
    """
    Return a 1-axis straight line on 4 grid points and a profile peaking mid-interval.

    On [h, 2 h], a regular interval: b goes from +1 to -1, so a(theta) = 1 + 2 h theta
    (1 - theta) peaks at the midpoint, and the jerk sqrt(a) c (c = -2 / h) is largest in
    magnitude there. The jerk limit is met at the grid points (a = 1) and exceeded where
    a > 1 + ``excess`` h. On the end intervals b is constant (no jerk).
    """
    s = np.array([0.0, h, 2 * h, 3 * h])
    ones, zeros = np.ones((4, 1)), np.zeros((4, 1))
    path = SampledPath(s, s[:, None], ones, zeros, zeros)
    jerk = 2.0 / h * np.sqrt(1.0 + excess * h)
    limits = Limits.symmetric(1, velocity=10.0, acceleration=10.0, jerk=jerk)
    constraints = kinematic_constraints(limits)
    model = GridModel.build(path.evaluate(s), constraints)
    a = np.array([1.0, 1.0, 1.0, 1.0])
    b = np.array([1.0, 1.0, -1.0, -1.0])
    return path, constraints, model, a, b, jerk


def test_cuts_are_the_jerk_limit_where_the_profile_exceeds_it():
    """Every fraction where |jerk| > J gets the tangent row, violated by the profile."""
    h = 0.5
    path, constraints, model, a, b, jerk = _hump(h)
    between = BetweenGridPoints.build(path, constraints, model.s)
    lp = third_order_lp(model, ParameterBoundary(1.0, 1.0, 1.0, -1.0), a)
    matrix, upper, label, node = between.cuts(a, b, lp)
    x = np.concatenate([a, b])
    theta = np.arange(1, 8) / 8.0
    a_theta = 1.0 + 2.0 * h * theta * (1.0 - theta)
    over = 2.0 / h * np.sqrt(a_theta) > jerk * (1.0 + TOLERANCE)
    # the middle interval, where a(theta) > 1 + h / 4: fractions 2/8 .. 6/8, the lower limit
    # (c < 0); on the end intervals c = 0, so the jerk is 0
    assert upper.size == over.sum() == 5
    assert {lp.labels[k] for k in label} == {'jerk lower limit, axis 0'}
    assert list(node) == [1] * 5
    # at the profile the tangent row reads |c| - J / sqrt(a(theta)) > 0, a difference of
    # terms about 4 (this machine: 3.7e-12 off, to 1e-12 relative before)
    residual = matrix @ x - upper
    expected = np.sort(2.0 / h - jerk / np.sqrt(a_theta[over]))
    assert np.sort(residual) == pytest.approx(expected, rel=1e-12, abs=1e-10)
    assert np.all(residual > 0.0)


def test_no_cuts_for_a_profile_within_its_limits():
    """A profile that meets every limit between grid points needs no rows."""
    path, constraints, model, a, b, _ = _hump(excess=0.3)
    between = BetweenGridPoints.build(path, constraints, model.s)
    lp = third_order_lp(model, ParameterBoundary(1.0, 1.0, 1.0, -1.0), a)
    assert between.cuts(a, 0.4 * b, lp) is None  # a flatter hump


def test_rows_appended_to_a_program_warm_start_from_its_basis():
    """A program with cuts appended continues the last one: warm started, same optimum."""
    problem = butterfly_case(400)
    grid = problem.path.default_grid(problem.grid_points)
    geometry = problem.path.evaluate(grid)
    constraints = kinematic_constraints(problem.limits)
    midpoints = problem.path.evaluate(0.5 * (grid[:-1] + grid[1:]))
    model = GridModel.build(geometry, constraints, midpoints)
    boundary = ParameterBoundary()
    outcome = solve_tlp(model, boundary)
    points = model.points
    a = np.maximum(outcome.profile.a, 0.0)
    lp = third_order_lp(model, boundary, a)
    base = solve(lp)
    b = base.x[points:]
    between = BetweenGridPoints.build(problem.path, constraints, grid)
    cuts = between.cuts(np.maximum(base.x[:points], 0.0), b, lp)
    assert cuts is not None
    extended = lp.with_rows(*cuts)
    assert continues(lp.structure, extended.structure)
    assert not continues(extended.structure, lp.structure)
    assert extended.appended == cuts[1].size
    fresh = np.zeros(extended.matrix.shape[0], dtype=bool)
    fresh[lp.matrix.shape[0]:] = True
    warm = solve(extended, warm_start=base, seed_rows=fresh)
    cold = solve(extended, SolverOptions(lazy_rows=False))
    assert warm.optimal and cold.optimal
    # the same optimum to within the solver's tolerances (1e-7 on the rows)
    assert warm.objective == pytest.approx(cold.objective, rel=1e-6)
    assert warm.objective <= base.objective + 1e-12
    assert warm.iterations < 0.2 * cold.iterations


@pytest.mark.parametrize('value', ['yes', 1, None])
def test_between_grid_points_must_be_a_bool(value):
    """The option names itself when it is not True or False."""
    with pytest.raises(ValueError, match=r'^between_grid_points: expected true or false'):
        plan(butterfly_case(60), PlannerOptions(between_grid_points=value))


def test_results_do_not_depend_on_the_time_scale_of_the_limits():
    """Limits (k v, k^2 a, k^3 j) plan the same motion k times faster, even a slow one."""
    path = SplinePath(np.array([[0, 0], [1, 0.5], [2, -0.5], [3, 0.5], [4, 0]], dtype=float))
    results = []
    for k in (1.0, 1000.0):
        limits = Limits.symmetric(2, velocity=0.002 * k, acceleration=0.002 * k ** 2,
                                  jerk=0.002 * k ** 3)
        result = plan(PlanningProblem(path=path, limits=limits, grid_points=500),
                      PlannerOptions(sample_rate=10.0 * k))
        assert result.feasible
        results.append(result)
    slow, fast = results
    # a = s-dot^2 about 1e-7 at k = 1: before the programs were scaled, HiGHS's absolute
    # tolerance let the velocity go 15 % over its limit there
    # the same to within the solver's tolerances (the two land on different scales)
    assert slow.motion_time == pytest.approx(1000.0 * fast.motion_time, rel=1e-6)
    for kind in ('velocity', 'acceleration', 'jerk'):
        assert getattr(slow.verification, kind) == pytest.approx(
            getattr(fast.verification, kind), rel=1e-6), kind
    assert slow.verification.velocity < 1.001


def test_rest_intervals_follow_the_constant_jerk_model_the_cuts_assume():
    """In a rest interval a = a_far theta^(4/3), b = b_far theta^(1/3) from the rest end."""
    result = plan(butterfly_case(200))
    profile = result.profile
    s, h = profile.s, profile.h
    times = profile.node_times()
    for interval, far, toward in ((0, 1, 1.0), (h.size - 1, h.size - 1, -1.0)):
        t = np.linspace(times[interval], times[interval + 1], 41)[1:-1]
        position, speed, acceleration, _ = profile.state(t, times)
        theta = np.abs(position - s[interval + (toward < 0)]) / h[interval]
        far_b = profile.b_end()[0] if toward > 0 else profile.b[-1]
        np.testing.assert_allclose(speed ** 2, profile.a[far] * theta ** (4.0 / 3.0),
                                   rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(acceleration, far_b * theta ** (1.0 / 3.0), rtol=1e-6,
                                   atol=1e-12)


def test_a_rest_interval_is_held_to_the_feedrate():
    """Butterfly stretch at 1.09 mm/s: its last interval went 3.5 % over the feedrate."""
    path = ButterflyPath(5.0, 0.45912136972129436, 0.8786272416946289)
    limits = Limits.symmetric(2, acceleration=515.4548345373601, jerk=49074.43304140804,
                              feedrate=1.0862578771247162)
    result = plan(PlanningProblem(path=path, limits=limits, grid_points=243))
    assert result.feasible, result.message
    assert result.verification.feedrate_overshoot < 0.01, result.verification


def test_the_evaluation_by_blocks_is_the_evaluation_at_once(monkeypatch):
    """Blocks of intervals give the very arrays of one evaluation; a cancel stops it."""
    from tlp_planner_ros.core.constraints import between as between_module
    from tlp_planner_ros.core.robot.model import RobotModel
    from tlp_planner_ros.core.cases import franka_case
    from tlp_planner_ros.core.planner import build_constraints
    problem = franka_case(300)
    constraints = build_constraints(problem)
    grid = problem.path.default_grid(problem.grid_points)
    assert isinstance(problem.robot, RobotModel)
    monkeypatch.setattr(between_module, 'BLOCK_INTERVALS', 10 ** 6)
    whole = BetweenGridPoints.build(problem.path, constraints, grid, time_scale=2.0)
    monkeypatch.setattr(between_module, 'BLOCK_INTERVALS', 37)  # 9 blocks, the last short
    blocks = BetweenGridPoints.build(problem.path, constraints, grid, time_scale=2.0)
    assert len(whole.sets) == len(blocks.sets) == 2  # kinematic and torque (costly)
    assert blocks.second_labels == whole.second_labels
    assert blocks.third_labels == whole.third_labels
    for one, other in zip(whole.sets, blocks.sets):
        for name in ('interval', 'theta', 'a_max', 'n', 'm', 'g', 'r', 's3', 't', 'f',
                     'second', 'third', 'wa', 'wb', 'wc'):
            if getattr(one, name) is None:
                assert getattr(other, name) is None, name
                continue
            np.testing.assert_array_equal(getattr(one, name), getattr(other, name), name)
    asked = []

    def cancelled() -> bool:
        asked.append(True)
        return len(asked) > 2  # the plan ends while the third block is due

    assert BetweenGridPoints.build(problem.path, constraints, grid, cancelled=cancelled) is None
    assert len(asked) == 3


def test_a_plan_that_ends_early_cancels_its_evaluation_between_grid_points():
    """An infeasible plan returns at (6): its evaluation on the worker is told to stop."""
    problem = butterfly_case(400)
    grid = problem.path.default_grid(problem.grid_points)
    constraints = kinematic_constraints(problem.limits)
    model = GridModel.build(problem.path.evaluate(grid), constraints,
                            problem.path.evaluate(0.5 * (grid[:-1] + grid[1:])))
    seen = []

    def evaluate(cancelled):
        seen.append(cancelled)
        return BetweenGridPoints.build(problem.path, constraints, grid, cancelled=cancelled)

    # a start far faster than the path allows: (6) infeasible, the plan fails at once
    fast = ParameterBoundary(a_start=1e6 * float(np.max(model.a_max[np.isfinite(model.a_max)])))
    outcome = solve_tlp(model, fast, between=evaluate)
    assert not outcome.feasible
    assert outcome.report is not None
    if seen:  # started on the worker (or never, when cancelled before it ran)
        assert seen[0]()
    seen.clear()
    planned = solve_tlp(model, ParameterBoundary(), between=evaluate)
    assert planned.feasible and planned.objectives['rows_between_points'] >= 0
    assert len(seen) == 1 and seen[0]()  # the plan used it, then ended


def test_the_rows_at_given_points_are_those_between_grid_points_there():
    """BetweenGridPoints.at at points that build checks: the same rows, the costly ones too."""
    from tlp_planner_ros.core.cases import franka_case
    from tlp_planner_ros.core.planner import build_constraints
    problem = franka_case(120)
    constraints = build_constraints(problem)
    grid = problem.path.default_grid(problem.grid_points)
    between = BetweenGridPoints.build(problem.path, constraints, grid, time_scale=2.0)
    costly = between.sets[1]  # the torque rows, at the quarter points only
    s = grid[costly.interval] + costly.theta * np.diff(grid)[costly.interval]
    at = BetweenGridPoints.at(problem.path, constraints, grid, s, time_scale=2.0)
    assert at.second_labels == between.second_labels
    assert at.third_labels == between.third_labels
    np.testing.assert_array_equal(at.sets[1].interval, costly.interval)
    np.testing.assert_allclose(at.sets[1].theta, costly.theta, rtol=0, atol=1e-12)
    for name in ('n', 'm', 'g', 'r', 's3', 't', 'f', 'wa', 'wb', 'wc'):
        np.testing.assert_allclose(getattr(at.sets[1], name), getattr(costly, name),
                                   rtol=1e-9, atol=1e-12, err_msg=name)
    # the kinematic rows there too: build's at those fractions, the same points
    kinematic = between.sets[0]
    pick = np.isin(kinematic.theta, (0.25, 0.75))
    np.testing.assert_allclose(at.sets[0].a_max, kinematic.a_max[pick], rtol=1e-9)
    np.testing.assert_allclose(at.sets[0].n, kinematic.n[pick], rtol=1e-9, atol=1e-12)
    # and a point off every fraction is checked where it is
    off = np.array([grid[3] + 0.92 * (grid[4] - grid[3])])
    single = BetweenGridPoints.at(problem.path, constraints, grid, off)
    assert single.sets[0].interval.tolist() == [3]
    assert single.sets[0].theta == pytest.approx([0.92], abs=1e-12)
    # a parameter on a grid point is left out (the programs' rows are there), and alone: None
    both = BetweenGridPoints.at(problem.path, constraints, grid, np.append(off, grid[7]))
    assert both.sets[0].interval.tolist() == [3]
    assert BetweenGridPoints.at(problem.path, constraints, grid, grid[[0, 7, -1]]) is None
