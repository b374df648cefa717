"""Stopping a plan in progress: a cancel request or a deadline, checked inside the core."""

import time

import pytest

from tlp_planner_ros.core import cases
from tlp_planner_ros.core.planner import (build_constraints, parameter_boundary, plan,
                                          PlannerOptions, problem_grid)
from tlp_planner_ros.core.programs.grid import GridModel
from tlp_planner_ros.core.programs.third_order import third_order_lp
from tlp_planner_ros.core.solvers import interior_point as ipm
from tlp_planner_ros.core.solvers import solve, SolverOptions
from tlp_planner_ros.core.solvers.interior_point import solve_interior
from tlp_planner_ros.core.stopping import PlanningStopped, StopCondition


class _Flag:
    """A cancel request raised after ``after`` checks; counts the checks made after that."""

    def __init__(self, after: int) -> None:
        self.after = after
        self.calls = 0

    def __call__(self) -> bool:
        self.calls += 1
        return self.calls > self.after

    @property
    def late_calls(self) -> int:
        return max(0, self.calls - self.after)


@pytest.fixture(scope='module')
def butterfly():
    """Return the butterfly at 1000 points and the number of stop checks one plan makes."""
    problem = cases.butterfly_case(1000)
    counter = _Flag(after=10 ** 9)
    result = plan(problem, stop=StopCondition(cancelled=counter))
    assert result.feasible
    return problem, counter.calls


def test_a_plan_checks_before_every_program_and_interior_iteration(butterfly):
    """One full plan asks the cancel callable many times (programs, rounds, iterations)."""
    _, checks = butterfly
    assert checks >= 20  # 5 programs, their rounds, about 20 interior iterations


@pytest.mark.parametrize('fraction', (0.0, 0.3, 0.7, 0.95))
def test_a_cancelled_plan_stops_at_once(butterfly, fraction):
    """Cancelled part way: PlanningStopped (cancelled) at once, no result."""
    problem, checks = butterfly
    flag = _Flag(after=int(fraction * checks))
    with pytest.raises(PlanningStopped) as stopped:
        plan(problem, stop=StopCondition(cancelled=flag))
    assert stopped.value.cancelled and 'cancelled' in str(stopped.value)
    # the check that saw it, the interior method's caller confirming it, and the worker
    # thread's coarse program at most
    assert 1 <= flag.late_calls <= 3, flag.late_calls


def test_the_last_check_is_before_sampling(butterfly):
    """Cancelled after the programs: stopped before the 1 kHz samples are made."""
    problem, checks = butterfly
    with pytest.raises(PlanningStopped, match='before sampling'):
        plan(problem, stop=StopCondition(cancelled=_Flag(after=checks - 1)))


def test_a_plan_past_its_deadline_stops_soon_after_it(butterfly):
    """A deadline inside the plan: PlanningStopped (not cancelled), soon after the deadline."""
    problem, _ = butterfly
    started = time.perf_counter()
    plan(problem)
    duration = time.perf_counter() - started
    for share in (0.0, 0.1, 0.3):
        started = time.perf_counter()
        deadline = started + share * duration
        with pytest.raises(PlanningStopped) as stopped:
            plan(problem, stop=StopCondition(deadline=deadline))
        assert not stopped.value.cancelled and 'deadline' in str(stopped.value)
        # within one program of the deadline (generous: the machines are shared)
        assert time.perf_counter() - deadline < duration + 1.0


def test_a_deadline_that_moves_while_the_plan_runs_stops_it_once_set(butterfly):
    """``due``: none at first, then a deadline set while planning, which the plan meets."""
    problem, _ = butterfly
    due = [None]
    checks = []

    def moving() -> float:
        checks.append(1)
        if len(checks) == 5:  # set while the plan runs: already passed
            due[0] = time.perf_counter()
        return due[0]

    with pytest.raises(PlanningStopped) as stopped:
        plan(problem, stop=StopCondition(due=moving))
    assert not stopped.value.cancelled and len(checks) >= 5
    both = StopCondition(deadline=10.0, due=lambda: 5.0)
    assert both.end() == 5.0 and StopCondition(deadline=4.0, due=lambda: 5.0).end() == 4.0
    assert StopCondition(due=lambda: None).end() is None
    assert StopCondition(due=lambda: None).remaining() == float('inf')


def test_no_stop_condition_leaves_the_plan_unchanged(butterfly):
    """A stop condition that never fires gives the same plan as none."""
    problem, _ = butterfly
    free = plan(problem)
    watched = plan(problem, stop=StopCondition(deadline=time.perf_counter() + 3600.0,
                                               cancelled=lambda: False))
    assert watched.feasible and free.feasible
    assert watched.motion_time == free.motion_time


def _butterfly_seven():
    """Program (7) of the butterfly at 1000 points, linearised at a constant point."""
    problem = cases.butterfly_case(1000)
    options = PlannerOptions()
    grid = problem_grid(problem, options)
    geometry = problem.path.evaluate(grid)
    boundary = parameter_boundary(geometry, problem.start, problem.goal, 1e-6)
    model = GridModel.build(geometry, build_constraints(problem),
                            problem.path.evaluate(0.5 * (grid[:-1] + grid[1:])))
    return third_order_lp(model, boundary, 0.5 * model.a_max.clip(max=1e3))


@pytest.mark.parametrize('native', (False, True) if ipm.native_iterations is not None
                         else (False,))
def test_the_interior_method_stops_when_asked(native):
    """should_stop answered at iteration 4: not converged after 4 iterations, says why."""
    lp = _butterfly_seven()
    asked = []

    def should_stop():
        asked.append(1)
        return 'told to' if len(asked) > 4 else None

    inner = solve_interior(lp, should_stop=should_stop, native=native)
    assert not inner.converged and inner.reason == 'stopped: told to'
    assert inner.iterations == 4


def test_highs_time_is_bounded_by_the_deadline():
    """A cold simplex solve with 5 ms left: PlanningStopped soon after, not a late optimum."""
    lp = _butterfly_seven()
    options = SolverOptions(lazy_rows=False)
    started = time.perf_counter()
    full = solve(lp, options)
    duration = time.perf_counter() - started
    assert full.optimal and duration > 0.02  # long enough for a 5 ms deadline to bind
    started = time.perf_counter()
    with pytest.raises(PlanningStopped) as stopped:
        solve(lp, options, stop=StopCondition(deadline=started + 0.005))
    assert not stopped.value.cancelled
    assert time.perf_counter() - started < 0.5 * duration + 0.2
