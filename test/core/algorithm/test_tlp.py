"""Acceptance of the TLP-ILM planner on the paper's reference cases (issue 3)."""

from dataclasses import replace

import numpy as np
import pytest

from tlp_planner_ros.core.algorithm import profiles
from tlp_planner_ros.core.cases import butterfly_case, franka_case, random_spline_case
from tlp_planner_ros.core.limits import Limits
from tlp_planner_ros.core.paths.butterfly import ButterflyPath
from tlp_planner_ros.core.planner import build_constraints, plan, PlannerOptions
from tlp_planner_ros.core.problem import PlanningProblem
from tlp_planner_ros.core.programs.boundary import tangential_state
from tlp_planner_ros.core.programs.grid import GridModel
from tlp_planner_ros.core.programs.third_order import third_order_lp
from tlp_planner_ros.core.solvers import (HIGHS_ONLY, INTERIOR_OPTIMAL, InteriorPointPolicy,
                                          LpSolution, SolverOptions)

# (7) by the interior method, then a vertex by HiGHS (no points alone)
VERTEX = SolverOptions(interior=InteriorPointPolicy(third_order='vertex'))
HIGHS = SolverOptions(interior=HIGHS_ONLY)

# A stretch of the butterfly that can be entered moving: u = 0.22 .. 0.74 (the curve near
# u = 0 is so tight that its 800 mm/s^2 limit caps the speed at 8.5 mm/s there).
WINDOW = (0.22, 0.74)


@pytest.fixture(scope='module')
def butterfly_results():
    """Plan the three methods on the butterfly at rest, 1000 grid points."""
    problem = butterfly_case(1000)
    return {method: plan(problem, PlannerOptions(method=method))
            for method in ('tlp', 'lp', 'second-order')}


def test_butterfly_at_rest_orders_the_methods(butterfly_results):
    """T(second-order) <= T(TLP) < T(LP), and J* >= J-tilde."""
    tlp, lp, second = (butterfly_results[m] for m in ('tlp', 'lp', 'second-order'))
    assert tlp.feasible and lp.feasible and second.feasible
    assert second.motion_time <= tlp.motion_time < lp.motion_time
    assert tlp.objectives['J_star'] >= tlp.objectives['J_tilde']
    assert tlp.ilm_steps == 0
    # the paper reports more than 10 % shorter motions than the LP baseline
    assert tlp.motion_time < 0.9 * lp.motion_time, (tlp.motion_time, lp.motion_time)


def test_butterfly_at_rest_respects_the_limits_on_1khz_samples(butterfly_results):
    """Feedrate never above V by more than 0.1 %, acceleration and jerk within 5 %."""
    result = butterfly_results['tlp']
    trajectory = result.trajectory
    assert np.allclose(np.diff(trajectory.t[:-1]), 1e-3)
    check = result.verification
    assert check.feedrate_overshoot <= 1e-3, check
    assert check.acceleration <= 1.05, check
    assert check.jerk <= 1.05, check
    assert result.motion_time == trajectory.t[-1]
    # starts and ends at rest at the ends of the path
    np.testing.assert_allclose(trajectory.q[[0, -1]],
                               ButterflyPath().evaluate(np.array([0.0, 1.0])).q, atol=1e-9)
    assert np.abs(trajectory.qd[[0, -1]]).max() < 1e-12


def _window_problem(feedrate: float, start: tuple, goal: tuple,
                    grid_points: int = 1000) -> PlanningProblem:
    """Butterfly window with feedrate limit ``feedrate`` and (F, A) boundary states."""
    path = ButterflyPath(start=WINDOW[0], end=WINDOW[1])
    ends = path.evaluate(np.array(WINDOW))
    limits = Limits.symmetric(2, acceleration=800.0, jerk=3000.0, feedrate=feedrate)
    return PlanningProblem(path=path, limits=limits, grid_points=grid_points,
                           start=tangential_state(ends.dq[0], ends.ddq[0], *start),
                           goal=tangential_state(ends.dq[1], ends.ddq[1], *goal))


def _assert_meets_boundary(problem: PlanningProblem, result) -> None:
    """Check that the sampled trajectory starts and ends in the requested states to 1e-6."""
    trajectory = result.trajectory
    zero = np.zeros(trajectory.dof)

    def state(value):
        return zero if value is None else value

    np.testing.assert_allclose(trajectory.qd[0], state(problem.start.velocity), atol=1e-6)
    np.testing.assert_allclose(trajectory.qdd[0], state(problem.start.acceleration), atol=1e-6)
    np.testing.assert_allclose(trajectory.qd[-1], state(problem.goal.velocity), atol=1e-6)
    np.testing.assert_allclose(trajectory.qdd[-1], state(problem.goal.acceleration), atol=1e-6)


@pytest.mark.parametrize('start', [(5.0, 100.0), (25.0, 100.0), (50.0, -100.0)],
                         ids=['10%V-accelerating', '50%V-accelerating', '100%V-decelerating'])
def test_non_stationary_starts_end_moving(start):
    """Moving starts (10 %, 50 %, 100 % of V) and a moving goal are met to 1e-6."""
    feedrate = 50.0
    problem = _window_problem(feedrate, start, goal=(0.3 * feedrate, -100.0))
    result = plan(problem)
    assert result.feasible, result.message
    _assert_meets_boundary(problem, result)
    check = result.verification
    assert check.acceleration <= 1.05 and check.jerk <= 1.05, check
    assert check.feedrate_overshoot <= 1e-3, check


def test_ilm_succeeds_where_the_second_program_is_infeasible():
    """Starting at 10 mm/s accelerating at 300 mm/s^2: (7) is infeasible, ILM finds a plan."""
    problem = _window_problem(100.0, start=(10.0, 300.0), goal=(30.0, -200.0))
    result = plan(problem)
    assert result.feasible, result.message
    names = {solve.name: solve.status for solve in result.solves}
    assert names['(7)'] == 'Infeasible'
    assert result.ilm_steps == 10
    assert '(11) step 10' in names
    _assert_meets_boundary(problem, result)
    check = result.verification
    assert check.acceleration <= 1.05 and check.jerk <= 1.05, check
    # the LP baseline has no way out of the same start
    baseline = plan(problem, PlannerOptions(method='lp'))
    assert not baseline.feasible
    assert 'baseline program (12)' in baseline.message and 'jerk' in baseline.message


def test_infeasible_start_is_reported_with_limit_place_and_step():
    """An ILM failure names the program, the ILM step, the limit and where it binds."""
    problem = _window_problem(50.0, start=(50.0, 300.0), goal=(15.0, -100.0))
    result = plan(problem)
    assert not result.feasible
    assert result.trajectory is None and np.isnan(result.motion_time)
    report = result.report
    assert report.ilm_step is not None and 1 <= report.ilm_step <= 10
    assert report.violations and 'jerk' in report.violations[0].label
    assert report.violations[0].s >= WINDOW[0]
    assert 'ILM step' in result.message and 'grid point' in result.message


def test_goal_reached_at_zero_speed_while_still_braking():
    """A goal at zero feedrate with a backward acceleration (a turning point): planned, met."""
    problem = _window_problem(50.0, (20.0, 0.0), (0.0, -200.0), grid_points=400)
    result = plan(problem)
    assert result.feasible, result.message
    _assert_meets_boundary(problem, result)
    # the discretisation's between-grid-point excess on this 400-point window, as elsewhere
    assert result.verification.within({'acceleration': 0.05, 'jerk': 0.1,
                                       'feedrate': 0.005})
    assert result.motion_time == pytest.approx(result.profile.duration(), rel=1e-12)
    assert result.profile.a[-1] == 0.0 and result.profile.b_end()[-1] < 0.0


def test_boundary_states_off_the_tangent_or_over_a_limit_are_rejected():
    """A start velocity across the path, or a start beyond a limit, is a ValueError."""
    path = ButterflyPath(start=WINDOW[0], end=WINDOW[1])
    ends = path.evaluate(np.array(WINDOW))
    limits = Limits.symmetric(2, acceleration=800.0, jerk=3000.0, feedrate=100.0)
    normal = np.array([-ends.dq[0][1], ends.dq[0][0]])
    sideways = replace(butterfly_case(), path=path, limits=limits,
                       start=tangential_state(ends.dq[0], ends.ddq[0], 10.0, 0.0))
    sideways = replace(sideways, start=replace(sideways.start,
                                               velocity=sideways.start.velocity + normal * 1e-3))
    with pytest.raises(ValueError, match='start velocity is not along the path tangent'):
        plan(sideways)
    too_fast = replace(sideways, start=tangential_state(ends.dq[0], ends.ddq[0], 150.0, 0.0))
    with pytest.raises(ValueError, match='start'):
        plan(too_fast)
    slow = tangential_state(ends.dq[0], ends.ddq[0], 10.0, 0.0)
    backwards = replace(sideways, start=replace(slow, velocity=-slow.velocity))
    with pytest.raises(ValueError, match='backwards'):
        plan(backwards)


def test_third_program_by_the_interior_method_alone_never_loses_to_the_second():
    """
    By default the butterfly's (7) and (10) are interior points, J* >= J-tilde.

    (10) gets the rows between grid points near (7)'s limits (``cuts_near_limit``): at 1000
    points that spares the second solve for the rows its own profile exceeds there (47 of
    them before), at 600 points 77 rows are still left for it (by the interior method too).
    """
    for points, solved in ((1000, 3), (600, 4)):
        result = plan(butterfly_case(points))
        solves = {s.name: s for s in result.solves}
        assert [s.status for s in result.solves] == [INTERIOR_OPTIMAL] * solved, result.solves
        assert not solves['(10)'].warm
        assert solves['(10)'].objective >= solves['(7)'].objective - 1e-12
        assert result.verification.within(1e-3), result.verification
    vertex = plan(butterfly_case(600), PlannerOptions(solver=VERTEX))
    # the rows near (7)'s limits are linearised at (7)'s profile, as (10)'s own rows at the
    # grid points are, where a pass after (10) linearises at (10)'s: a little more careful
    assert vertex.motion_time <= result.motion_time <= vertex.motion_time * (1 + 1e-4)


def test_programs_after_an_interior_point_start_on_its_near_rows(monkeypatch):
    """
    (10) and the pass after it start on the rows near the last point: the same plan.

    Also after a point whose own solve started again (the method's rule for setting rows
    aside, brought to a slack of 1e-6 here, fails on every program): the same plan.
    """
    from tlp_planner_ros.core.algorithm import runner
    problem = butterfly_case(600)
    started = plan(problem)
    notes = {s.name: s.interior for s in started.solves}
    assert 'started on' in notes['(10)'] and 'started on' in notes[
        'rows between grid points 1 (77)'], notes
    monkeypatch.setattr(runner, 'rows_to_start', lambda *args: None)
    whole = plan(problem)
    assert all('started on' not in s.interior for s in whole.solves)
    assert started.motion_time == pytest.approx(whole.motion_time, rel=1e-9)
    monkeypatch.undo()
    restarting = InteriorPointPolicy(reduce_slack=1e-6)  # every solve restarts
    restarted = plan(problem, PlannerOptions(solver=SolverOptions(interior=restarting)))
    notes = {s.name: s.interior for s in restarted.solves}
    assert 'started on' not in notes['(7)'] and 'started on' in notes['(10)'], notes
    assert restarted.motion_time == pytest.approx(whole.motion_time, rel=1e-9)


@pytest.mark.parametrize('interior', [True, False], ids=['interior-point', 'simplex'])
def test_third_program_never_loses_to_the_second_and_warm_starts(interior):
    """With a vertex of (7) (HiGHS), J* >= J-tilde and (10) starts from the basis of (7)."""
    result = plan(butterfly_case(600), PlannerOptions(solver=VERTEX if interior else HIGHS))
    solves = {s.name: s for s in result.solves}
    assert solves['(10)'].warm and not solves['(7)'].warm
    assert bool(solves['(7)'].interior) == interior
    if interior:  # HiGHS finishes from the basis guessed at the interior point
        # the optimum is degenerate (symmetric about the middle of the path: one binding
        # row too many, see basis._independent), so a few pivots remain (4); the slack basis
        # took 1 240
        assert solves['(7)'].iterations <= 10
    else:
        assert solves['(10)'].iterations < solves['(7)'].iterations
    assert solves['(10)'].objective >= solves['(7)'].objective - 1e-12


def test_tangent_linearisation_is_tighter_than_the_substitution():
    """Program (7) contains the feasible set of (12): its objective is at least as large."""
    problem = butterfly_case(400)
    grid = problem.path.default_grid(400)
    model = GridModel.build(problem.path.evaluate(grid), build_constraints(problem))
    from tlp_planner_ros.core.programs.grid import ParameterBoundary
    from tlp_planner_ros.core.programs.second_order import second_order_lp
    from tlp_planner_ros.core.solvers import solve
    bar = solve(second_order_lp(model, ParameterBoundary()))
    a_bar = bar.x[:model.points]
    tangent = solve(third_order_lp(model, ParameterBoundary(), a_bar, 'tangent'))
    substitution = solve(third_order_lp(model, ParameterBoundary(), a_bar, 'substitution'))
    assert tangent.optimal and substitution.optimal
    assert bar.objective >= tangent.objective >= substitution.objective


def test_franka_torque_limits_hold_on_independent_inverse_dynamics():
    """The Panda case is feasible; torques from RNEA on the 1 kHz samples stay within 2 %."""
    problem = franka_case(1000)
    result = plan(problem)
    assert result.feasible, result.message
    check = result.verification
    assert check.torque is not None and check.torque <= 1.02, check
    assert check.velocity <= 1.02 and check.acceleration <= 1.05 and check.jerk <= 1.05, check
    second = plan(problem, PlannerOptions(method='second-order'))
    baseline = plan(problem, PlannerOptions(method='lp'))
    assert second.motion_time <= result.motion_time <= baseline.motion_time


def _franka_replan(fraction: float) -> PlanningProblem:
    """Plan the Panda case, then a new spline from its moving state at ``fraction`` of it."""
    from tlp_planner_ros.core.cases import FRANKA_WAYPOINTS
    from tlp_planner_ros.core.paths.spline import SplinePath
    from tlp_planner_ros.core.problem import BoundaryState
    problem = franka_case(250)
    first = plan(problem)
    instant = fraction * first.motion_time
    q, qd, qdd = first.state_at(instant)
    s_now = first.timeline.state(np.array([instant]))[0][0]
    remaining = FRANKA_WAYPOINTS[problem.path.knots > s_now + 1e-6]
    path = SplinePath.through_states(np.vstack([q, remaining]), qd, qdd)
    return PlanningProblem(path=path, limits=problem.limits, robot=problem.robot,
                           start=BoundaryState(qd, qdd), grid_points=250)


def test_ilm_raises_the_linearisation_next_to_a_moving_start(monkeypatch):
    """A replan from the Panda in motion needs ILM; step 1 fails with plain a*_{p-1}."""
    from tlp_planner_ros.core.algorithm import tlp
    problem = _franka_replan(0.75)
    result = plan(problem)
    assert result.feasible, result.message
    assert result.ilm_steps == 10
    _assert_meets_boundary(problem, result)
    check = result.verification
    assert check.torque <= 1.02 and check.jerk <= 1.05, check
    # the paper's linearisation point alone: infeasible at the first step
    monkeypatch.setattr(tlp, 'boundary_linearisation', lambda model, previous, boundary:
                        previous)
    plain = plan(problem)
    assert not plain.feasible and plain.report.ilm_step == 1, plain.message


def test_reference_profile_is_used_and_checked():
    """A known profile as linearisation point: its own plan again; a wrong shape is refused."""
    problem = franka_case(250)
    first = plan(problem)
    again = plan(replace(problem, grid=first.grid, reference=first.profile.a))
    assert again.feasible, again.message
    assert again.motion_time == pytest.approx(first.motion_time, rel=1e-3)
    with pytest.raises(ValueError, match='reference: expected one value per grid point'):
        plan(replace(problem, grid=first.grid, reference=first.profile.a[:-1]))
    with pytest.raises(ValueError, match='reference: values must be'):
        plan(replace(problem, grid=first.grid, reference=-first.profile.a))


@pytest.mark.parametrize('solver', [
    SolverOptions(coarse_factor=0),  # no coarse grid: seeds from the velocity bounds
    SolverOptions(seed_basis=False, interior=HIGHS_ONLY),  # coarse working set only
    SolverOptions(lazy_rows=False),  # every row, no seeding at all
    SolverOptions(scale_columns=False),  # HiGHS's own scaling instead of column_scale
    SolverOptions(),  # the default: (7) by the interior-point method first
], ids=['no-coarse-grid', 'no-seed-basis', 'all-rows', 'highs-scaling', 'interior-point'])
def test_seeds_change_the_speed_never_the_optimum(solver):
    """(6), (7) and (10) reach the same optima with or without seeds and column scaling."""
    problem = franka_case(400)
    seeded = plan(problem, PlannerOptions(solver=HIGHS))
    other = plan(problem, PlannerOptions(solver=solver))
    assert seeded.feasible and other.feasible
    for name in ('J_bar', 'J_tilde', 'J_star'):
        assert seeded.objectives[name] == pytest.approx(other.objectives[name], rel=1e-7), name
    assert seeded.motion_time == pytest.approx(other.motion_time, rel=1e-5)
    # the default solves (7) from a basis guessed on the coarse grid: fewer iterations
    if solver.coarse_factor and solver.lazy_rows and not solver.seed_basis:
        first = {record.name: record for record in seeded.solves}['(7)']
        plain = {record.name: record for record in other.solves}['(7)']
        assert first.iterations < plain.iterations


@pytest.mark.parametrize('second_density', [np.inf, InteriorPointPolicy().second_order_density],
                         ids=['coarse-7', 'coarse-6-decides'])
def test_coarse_program_on_the_worker_thread_changes_nothing(second_density):
    """
    The coarse programs solved alongside the fine (6) give the sequential plan exactly.

    With the fine (6) by the interior method (400 points have a coarse grid) the coarse (6)
    runs on the worker too, then, unless its density already decides (7), the coarse (7).
    """
    problem = franka_case(400)
    # by default the coarse (6) alone sends this case to the interior method, no coarse (7)
    solve_both = SolverOptions(interior=InteriorPointPolicy(second_order_density=second_density))
    overlapped = plan(problem, PlannerOptions(solver=solve_both))
    sequential = plan(problem, PlannerOptions(solver=replace(solve_both, overlap_seeds=False)))
    assert overlapped.feasible and sequential.feasible
    assert overlapped.objectives == sequential.objectives
    assert [(r.name, r.iterations) for r in overlapped.solves] == [
        (r.name, r.iterations) for r in sequential.solves]
    np.testing.assert_array_equal(overlapped.trajectory.q, sequential.trajectory.q)


def test_interior_method_is_chosen_by_the_coarse_simplex():
    """
    (7) by the interior method on the butterfly; the simplex on a random spline, small grids.

    The butterfly's coarse (7) takes about 3.2 simplex iterations per coarse grid point, a
    random 7-axis spline's about 2 (below ``third_order_density``); a grid under 320 points has
    no coarse grid.
    """
    def first_third(problem):
        result = plan(problem)
        assert result.feasible
        return {record.name: record for record in result.solves}['(7)']

    assert 'interior point' in first_third(butterfly_case(1000)).interior
    assert first_third(random_spline_case(0)).interior == ''
    assert first_third(butterfly_case(300)).interior == ''


def test_a_busy_coarse_second_order_program_decides_alone(monkeypatch):
    """
    The butterfly's coarse (6) takes 2.4 iterations per point: no coarse (7), same plan.

    A random spline's coarse (6) takes about 1.7, so its coarse (7) is solved and decides.
    """
    from tlp_planner_ros.core.algorithm import seeds
    coarse_thirds = []
    build = seeds.third_order_lp

    def counted(model, *args, **kwargs):
        if model.points < 300:  # the coarse grid of a 1000-point plan
            coarse_thirds.append(model.points)
        return build(model, *args, **kwargs)

    monkeypatch.setattr(seeds, 'third_order_lp', counted)
    problem = butterfly_case(1000)
    direct = plan(problem)
    assert coarse_thirds == []
    confirmed = plan(problem, PlannerOptions(solver=SolverOptions(
        interior=InteriorPointPolicy(second_order_density=np.inf))))
    assert len(coarse_thirds) == 1
    for result in (direct, confirmed):
        assert 'interior point' in {r.name: r for r in result.solves}['(7)'].interior
    assert direct.objectives == confirmed.objectives
    coarse_thirds.clear()
    assert plan(random_spline_case(0)).feasible
    assert len(coarse_thirds) == 1


def test_a_program_without_a_verdict_is_solved_whole():
    """A butterfly stretch whose (7) HiGHS left 'Unknown' from its seeds: planned now."""
    path = ButterflyPath(5.0, 0.029297927260135137, 0.08442408237195231)
    limits = Limits.symmetric(2, acceleration=101.804091, jerk=4499.563158,
                              feedrate=15.575559382129272)
    problem = PlanningProblem(path=path, limits=limits, grid_points=1702)
    result = plan(problem, PlannerOptions(solver=VERTEX))
    assert result.feasible, result.message
    # (6) by the interior method alone, (7) whole after 'Unknown', (10)
    statuses = [record.status for record in result.solves[:3]]
    assert statuses == [INTERIOR_OPTIMAL, 'Optimal', 'Optimal']
    assert result.verification.within(1e-3), result.verification
    # by default (7) and (10) are interior points: no HiGHS finish to leave 'Unknown'
    points = plan(problem)
    assert points.feasible, points.message
    assert [record.status for record in points.solves[:3]] == [INTERIOR_OPTIMAL] * 3
    assert points.verification.within(1e-3), points.verification
    # other rows between grid points (near (7)'s limits, linearised at its profile): here
    # 2e-4 shorter
    assert points.motion_time == pytest.approx(result.motion_time, rel=1e-3)


@pytest.mark.parametrize('case', ['butterfly', 'franka', 'random'])
def test_plans_are_the_same_without_the_compiled_kernels(monkeypatch, case):
    """
    The numpy interior iterations and path evaluation plan what the compiled ones plan.

    Both (6) and (7) go to the interior method on these grids (400 points: a coarse grid),
    so every compiled kernel is used; the motion times agree to 1e-6 (the random spline's
    (6) and (7) have optimal faces, where the two stop at different points of them).
    """
    from tlp_planner_ros.core.paths import power as paths
    from tlp_planner_ros.core.solvers import interior_point as ipm
    problem = {'butterfly': lambda: butterfly_case(400), 'franka': lambda: franka_case(400),
               'random': lambda: random_spline_case(0, 400)}[case]()
    compiled = plan(problem)
    assert compiled.feasible, compiled.message
    monkeypatch.setattr(ipm, 'NATIVE_DEFAULT', False)
    monkeypatch.setattr(paths, 'NATIVE_PATHS', False)
    numpy_only = plan(problem)
    assert numpy_only.feasible, numpy_only.message
    assert numpy_only.motion_time == pytest.approx(compiled.motion_time, rel=1e-6)
    assert [s.name for s in numpy_only.solves] == [s.name for s in compiled.solves]
    for kind in ('velocity', 'acceleration', 'jerk', 'torque'):
        expected = getattr(compiled.verification, kind)
        assert getattr(numpy_only.verification, kind) == (
            None if expected is None else pytest.approx(expected, rel=1e-5)), kind


def test_a_profile_held_near_zero_counts_as_a_stop_for_interior_points():
    """A profile with a at 1e-17 of its largest inside the path stops for nearly_stops."""
    problem = butterfly_case(250)
    grid = problem.path.default_grid(250)
    model = GridModel.build(problem.path.evaluate(grid), build_constraints(problem))
    points = model.points
    a = np.full(points, 0.5)
    a[0] = a[-1] = 0.0
    b = np.zeros(points)
    held = a.copy()
    held[100] = held[101] = 1e-17
    for values, stops in ((a, False), (held, True)):
        solution = LpSolution(status=INTERIOR_OPTIMAL, optimal=True,
                              x=np.concatenate([values, b]), objective=0.0, iterations=0,
                              basis=None, solve_time=0.0)
        zero = InteriorPointPolicy().zero_fraction
        assert profiles.nearly_stops(model, solution, None, zero) == stops
        assert not profiles.stops(model, solution)  # the exact check does not see it
