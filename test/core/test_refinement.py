"""
Refinement where the samples still exceed a limit (``planner._refined``, ``refinement``).

The programs hold the limits at the grid points and at fractions of every interval; what
lies between shows only on the samples. Where they exceed a limit by more than
``PlannerOptions.refine_tolerance``, the planner splits the intervals there and plans
again (a grid round), or, where that would not end before the deadline, adds the rows at
those samples to the last program and solves it again (a cut round).
"""

from dataclasses import replace
import time

import numpy as np
import pytest

from tlp_planner_ros.core import planner as planner_module, refinement
from tlp_planner_ros.core.cases import butterfly_case
from tlp_planner_ros.core.limits import Limits
from tlp_planner_ros.core.paths.spline import SplinePath
from tlp_planner_ros.core.planner import plan, PlannerOptions
from tlp_planner_ros.core.problem import BoundaryState, PlanningProblem
from tlp_planner_ros.core.refinement import REFINE_SPLIT, refined_grid
from tlp_planner_ros.core.stopping import PlanningStopped, StopCondition
from tlp_planner_ros.core.verify import excess, sample_excess, verify

# a 2-axis spline with a short hook between its second and third waypoints, found by
# fuzzing: on 50 grid points 1.0055 x its acceleration limit on the samples
HOOK = np.array([[-0.0105, -0.0127], [-0.0099, -0.0139], [-0.0103, -0.0139],
                 [-0.4556, -0.068], [-0.4422, -0.0732]])
HOOK_LIMITS = Limits.symmetric(2, velocity=[2.95, 2.95], acceleration=[0.611, 0.611],
                               jerk=[10.605, 10.605])
UNREFINED = PlannerOptions(refine_rounds=0)


def _hook_problem() -> PlanningProblem:
    return PlanningProblem(path=SplinePath(HOOK), limits=HOOK_LIMITS, grid_points=50)


def test_refined_grid_splits_the_intervals_around_each_point_and_keeps_the_rest():
    """The interval of each s and its neighbours split in REFINE_SPLIT; every point kept."""
    grid = np.array([0.0, 1.0, 2.0, 4.0, 8.0, 9.0])
    refined, split = refined_grid(grid, np.array([2.5, 2.7]))
    assert split == 3  # intervals 1, 2 (both points) and 3
    assert refined.size == grid.size + 3 * (REFINE_SPLIT - 1)
    assert np.all(np.isin(grid, refined))  # exactly, not approximately
    assert np.all(np.diff(refined) > 0.0)
    np.testing.assert_allclose(refined[refined < 1.0], [0.0])  # interval 0 untouched
    np.testing.assert_allclose(np.diff(refined[(refined >= 2.0) & (refined <= 4.0)]),
                               2.0 / REFINE_SPLIT)
    # at the ends the neighbourhood is clipped to the grid
    ends, split = refined_grid(grid, np.array([0.0, 9.0]))
    assert split == 4 and ends.size == grid.size + 4 * (REFINE_SPLIT - 1)


def test_sample_excess_is_the_verification_per_sample():
    """The largest per-sample excess is verify's (one definition of a limit check)."""
    result = plan(_hook_problem(), UNREFINED)
    over = sample_excess(result.trajectory, HOOK_LIMITS)
    assert over.shape == result.trajectory.t.shape
    assert over.max() == pytest.approx(excess(verify(result.trajectory, HOOK_LIMITS)),
                                       rel=1e-12)
    assert over.max() == pytest.approx(result.verification.acceleration - 1.0, rel=1e-12)
    assert np.count_nonzero(over > 2e-3) < 0.2 * over.size  # a local feature


def test_a_plan_over_its_limits_between_the_checks_is_refined_within_the_tolerance():
    """0.55 % over the acceleration limit on 50 points: refined, within 0.2 %, shorter."""
    problem = _hook_problem()
    coarse = plan(problem, UNREFINED)
    assert coarse.feasible, coarse.message
    assert coarse.verification.acceleration > 1.004
    refined = plan(problem)
    assert refined.feasible, refined.message
    assert refined.verification.within(PlannerOptions().refine_tolerance), refined.verification
    assert problem.grid_points < refined.grid_points <= 2 * problem.grid_points
    assert refined.grid.size == refined.grid_points
    assert np.all(np.isin(coarse.grid, refined.grid))
    assert f'{problem.grid_points} -> {refined.grid_points} points' in refined.message
    assert refined.motion_time < coarse.motion_time
    # the planning time is the whole wait: every round (the first one's stages are in it)
    assert refined.stage_times['refinement'] > 0.0
    assert refined.planning_time > refined.stage_times['refinement']
    assert f'in {refined.planning_time * 1e3:.1f} ms' in refined.message
    # the trajectory ends where the path ends, at rest, as any plan
    np.testing.assert_allclose(refined.trajectory.q[-1], HOOK[-1], atol=1e-9)
    np.testing.assert_allclose(refined.trajectory.qd[-1], 0.0, atol=1e-9)


def test_a_plan_within_the_tolerance_is_not_refined():
    """The butterfly (1.0001 of its jerk limit at most): one plan on the grid as given."""
    problem = butterfly_case(300)
    result = plan(problem)
    assert result.feasible, result.message
    assert result.grid_points == 300 and 'refinement' not in result.stage_times
    assert 'refined' not in result.message
    assert excess(result.verification) <= PlannerOptions().refine_tolerance


@pytest.mark.parametrize('options', [PlannerOptions(method='lp'),
                                     PlannerOptions(method='second-order'),
                                     PlannerOptions(between_grid_points=False)],
                         ids=['lp', 'second-order', 'grid-points-only'])
def test_baselines_and_grid_point_limits_are_not_refined_by_default(options):
    """The baselines and the limits-at-grid-points variant show their raw profile."""
    result = plan(_hook_problem(), options)
    assert result.feasible, result.message
    assert result.grid_points == 50 and 'refinement' not in result.stage_times


def test_refinement_rounds_and_growth_are_bounded(monkeypatch):
    """At most refine_rounds plans after the first; none on more than twice the grid."""
    grids = []
    plan_on = planner_module._plan_on

    def recorded(problem, options, stop, grid, reference, started, **how):
        grids.append(grid.size)
        return plan_on(problem, options, stop, grid, reference, started, **how)

    monkeypatch.setattr(planner_module, '_plan_on', recorded)
    result = plan(_hook_problem(), PlannerOptions(refine_rounds=1))
    assert len(grids) == 2 and grids[0] == 50 < grids[1]
    assert result.grid_points == grids[1] and '(1 round(s), ' in result.message
    grids.clear()
    # a tolerance the samples exceed nearly everywhere: the refined grid would be more
    # than REFINE_GROWTH times the first (and REFINE_EXTRA points more), so the first
    # plan stands
    problem = replace(_hook_problem(), grid_points=400)
    result = plan(problem, PlannerOptions(refine_tolerance=1e-12))
    assert grids == [400] and result.grid_points == 400
    assert 'refine' not in result.message
    # nor more than refine_max_points (the node's max_grid_points)
    grids.clear()
    result = plan(_hook_problem(), PlannerOptions(refine_max_points=55))
    assert grids == [50] and result.grid_points == 50
    with pytest.raises(ValueError, match='refine_max_points'):
        plan(_hook_problem(), PlannerOptions(refine_max_points=2))
    with pytest.raises(ValueError, match='refine_rounds'):
        plan(_hook_problem(), PlannerOptions(refine_rounds=-1))
    with pytest.raises(ValueError, match='refine_tolerance'):
        plan(_hook_problem(), PlannerOptions(refine_tolerance=0.0))


def test_a_round_stopped_or_refused_returns_the_plan_so_far(monkeypatch):
    """A deadline or refused input in a round: the first plan, said why; a cancel raises."""
    plan_on = planner_module._plan_on
    calls = []

    def stopped_after_the_first(problem, options, stop, grid, reference, started, **how):
        calls.append(grid.size)
        if len(calls) > 1:
            raise PlanningStopped('planning stopped (deadline passed) before a linear program',
                                  cancelled=False)
        return plan_on(problem, options, stop, grid, reference, started, **how)

    monkeypatch.setattr(planner_module, '_plan_on', stopped_after_the_first)
    result = plan(_hook_problem(), stop=StopCondition())
    assert result.feasible and result.grid_points == 50
    assert '(refinement stopped before the deadline)' in result.message
    assert 'warning' not in result.message  # 0.55 %: under the warning's 1 %

    def cancelled_after_the_first(problem, options, stop, grid, reference, started, **how):
        if grid.size > 50:
            raise PlanningStopped('planning stopped (cancelled) before a linear program',
                                  cancelled=True)
        return plan_on(problem, options, stop, grid, reference, started, **how)

    monkeypatch.setattr(planner_module, '_plan_on', cancelled_after_the_first)
    with pytest.raises(PlanningStopped, match='cancelled'):
        plan(_hook_problem(), stop=StopCondition())

    def refused_after_the_first(problem, options, stop, grid, reference, started, **how):
        if grid.size > 50:
            raise ValueError('path: joint axis0 reaches 2 at s = 0.5, outside its position '
                             'limits [-1, 1]')
        return plan_on(problem, options, stop, grid, reference, started, **how)

    # new grid points the input checks refuse: the first plan stands, and why is said
    monkeypatch.setattr(planner_module, '_plan_on', refused_after_the_first)
    result = plan(_hook_problem())
    assert result.feasible and result.grid_points == 50
    assert '(grid refinement stopped: path: joint axis0 reaches 2' in result.message


class _TimeLeft(StopCondition):
    """A deadline far away that says ``left`` seconds remain once ``short`` is set."""

    def __init__(self, left: float) -> None:
        super().__init__(deadline=time.perf_counter() + 1e6)
        object.__setattr__(self, 'left', left)
        object.__setattr__(self, 'short', False)

    def remaining(self) -> float:
        return self.left if self.short else super().remaining()


@pytest.mark.parametrize('left', [1e-4, 60.0])
def test_a_grid_round_starts_only_with_time_for_it_before_the_deadline(monkeypatch, left):
    """Too little time left for a grid round: a cut round on the grid as given; plenty: refined."""
    seen = []
    plan_on = planner_module._plan_on
    stop = _TimeLeft(left)

    def recorded(problem, options, round_stop, grid, reference, started, **how):
        seen.append(round_stop)
        planned = plan_on(problem, options, round_stop, grid, reference, started, **how)
        object.__setattr__(stop, 'short', True)  # after the first plan
        return planned

    monkeypatch.setattr(planner_module, '_plan_on', recorded)
    result = plan(_hook_problem(), stop=stop)
    assert result.feasible, result.message
    if left < 1.0:
        # no second plan: the rows at the samples over the tolerance, on the 50 points
        assert len(seen) == 1 and result.grid_points == 50
        assert 'limits held by rows at' in result.message and 'grid refined' not in result.message
        assert result.verification.within(PlannerOptions().refine_tolerance)
        return
    assert len(seen) >= 2 and result.grid_points > 50
    # a round's own deadline leaves the caller a fifth of the time that was left
    for round_stop in seen[1:]:
        assert round_stop.deadline == pytest.approx(
            stop.deadline - refinement.REFINE_RESERVE * left, abs=1e-9)
        assert round_stop.cancelled is stop.cancelled


def test_without_time_for_a_grid_round_or_rows_to_add_the_refinement_is_skipped(monkeypatch):
    """A plan with no last program to add rows to (None) and no time: the first plan, said why."""
    plan_on = planner_module._plan_on
    stop = _TimeLeft(1e-4)

    def without_rows(problem, options, round_stop, grid, reference, started, **how):
        planned, _ = plan_on(problem, options, round_stop, grid, reference, started, **how)
        object.__setattr__(stop, 'short', True)
        return planned, None

    monkeypatch.setattr(planner_module, '_plan_on', without_rows)
    result = plan(_hook_problem(), stop=stop)
    assert result.feasible and result.grid_points == 50
    assert '(grid refinement skipped: it would not end before the deadline)' in result.message
    assert result.verification.acceleration > 1.004  # as planned


def test_a_cut_round_is_one_program_on_the_grid_as_given(monkeypatch):
    """The rows at the samples: one more solve, the same grid, the first plan's motion."""
    problem = _hook_problem()
    first = plan(problem, UNREFINED)
    held = plan(problem, stop=_short_after_the_first_plan(monkeypatch))
    assert held.feasible, held.message
    assert held.grid_points == 50 and np.array_equal(held.grid, first.grid)
    assert excess(first.verification) > 4e-3 >= 2e-3 >= excess(held.verification)
    # the hook's first plan and the cut round's differ by the rows at the samples only
    assert held.motion_time == pytest.approx(first.motion_time, rel=2e-3)
    added = held.solves[len(first.solves):]
    assert added and all(record.name.startswith('rows between grid points')
                         for record in added)
    assert held.stage_times['refinement'] > 0.0
    assert f'in {held.planning_time * 1e3:.1f} ms' in held.message
    # still a motion along the path that ends at rest
    np.testing.assert_allclose(held.trajectory.q[-1], HOOK[-1], atol=1e-9)
    np.testing.assert_allclose(held.trajectory.qd[-1], 0.0, atol=1e-9)


def _short_after_the_first_plan(monkeypatch) -> StopCondition:
    """Return a stop condition with too little time left for a grid round after one plan."""
    stop = _TimeLeft(1e-4)
    plan_on = planner_module._plan_on

    def first_then_short(problem, options, round_stop, grid, reference, started, **how):
        planned = plan_on(problem, options, round_stop, grid, reference, started, **how)
        object.__setattr__(stop, 'short', True)
        return planned

    monkeypatch.setattr(planner_module, '_plan_on', first_then_short)
    return stop


def test_a_reference_profile_is_kept_on_the_first_grid_points(monkeypatch):
    """A replan's reference (NaN where unknown) moves to the refined grid, NaN on new points."""
    problem = _hook_problem()
    coarse = plan(problem, UNREFINED)
    reference = np.full(coarse.grid.size, np.nan)
    reference[:10] = coarse.profile.a[:10]
    seen = []
    plan_on = planner_module._plan_on

    def recorded(problem, options, stop, grid, reference, started, **how):
        seen.append((grid.copy(), None if reference is None else reference.copy()))
        return plan_on(problem, options, stop, grid, reference, started, **how)

    monkeypatch.setattr(planner_module, '_plan_on', recorded)
    result = plan(replace(problem, grid=coarse.grid, reference=reference))
    assert result.feasible, result.message
    assert len(seen) >= 2
    first_grid = seen[0][0]
    np.testing.assert_array_equal(seen[0][1], reference)
    for grid, carried in seen[1:]:
        kept = np.searchsorted(grid, first_grid)
        np.testing.assert_array_equal(grid[kept], first_grid)
        np.testing.assert_array_equal(carried[kept], reference)
        new = np.ones(grid.size, dtype=bool)
        new[kept] = False
        assert np.all(np.isnan(carried[new]))


def _moving_fuzz_problem() -> PlanningProblem:
    """Return a fuzzed 2-axis spline (``scripts/fuzz_limits.py --seed 2``, problem 119)."""
    path = SplinePath(np.array(
        [[0.007783, 0.000998], [0.008777, 0.000993], [-0.00718, -1.263381],
         [-0.016167, -1.346171], [-0.008598, -1.360026], [-0.007696, -1.358976],
         [-0.000823, -1.373801], [-0.013191, -1.371644], [0.114445, -1.733538],
         [-0.07821, -2.785342], [-0.079211, -2.786404]]))
    velocity = 2.265459353615326
    limits = Limits.symmetric(2, velocity=velocity, acceleration=338.38629804154306,
                              jerk=128.3670027075039)
    ends = path.evaluate(np.array(path.domain))
    start, goal = (BoundaryState(velocity=0.2 * velocity * dq / np.max(np.abs(dq)),
                                 acceleration=np.zeros(2)) for dq in ends.dq)
    return PlanningProblem(path=path, limits=limits, start=start, goal=goal, grid_points=1000)


def test_a_grid_round_of_a_plan_by_ilm_plans_by_ilm_at_once(monkeypatch):
    """(7) infeasible on the first grid: the refined grid's plan skips (6) and (7)."""
    seen = []
    plan_on = planner_module._plan_on

    def recorded(problem, options, stop, grid, reference, started, **how):
        planned = plan_on(problem, options, stop, grid, reference, started, **how)
        seen.append((how.get('incremental', False), planned[0]))
        return planned

    monkeypatch.setattr(planner_module, '_plan_on', recorded)
    result = plan(_moving_fuzz_problem())
    assert result.feasible, result.message
    assert 'grid refined' in result.message
    incremental, first = seen[0]
    assert not incremental and first.ilm_steps > 0  # (7), then ILM
    assert [record.status for record in first.solves if record.name == '(7)'] == ['Infeasible']
    assert len(seen) >= 2
    for incremental, planned in seen[1:]:
        assert incremental and planned.ilm_steps > 0
        names = [record.name for record in planned.solves]
        assert '(7)' not in names and '(6)' not in names and '(7) at rest' in names


def test_rows_at_points_within_the_limits_change_nothing():
    """A cut round at samples within every limit: no row, no solve, None (the plan stands)."""
    problem = butterfly_case(300)
    options = PlannerOptions()
    grid = problem.path.default_grid(problem.grid_points)
    planned, tighten = planner_module._plan_on(problem, options, None, grid, None,
                                               time.perf_counter())
    assert planned.feasible and tighten is not None
    solves = len(planned.solves)
    within = planned.trajectory.s[sample_excess(planned.trajectory, problem.limits) <= 0.0]
    assert within.size > 100
    assert tighten(within[::10], None) is None
    assert len(planned.solves) == solves
    # on the grid points themselves (the first and last sample among them): no point left
    assert tighten(grid[[0, 5, -1]], None) is None
    # the baselines have no last program to add rows to
    _, none = planner_module._plan_on(problem, PlannerOptions(method='lp'), None, grid, None,
                                      time.perf_counter())
    assert none is None
