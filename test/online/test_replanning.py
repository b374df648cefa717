"""Replanning from a moving, limit-riding state, without ROS (planning and splice layers)."""

import numpy as np
import pytest

from tlp_planner_ros.core.algorithm.tlp import solve_tlp
from tlp_planner_ros.core.cases import FRANKA_WAYPOINTS
from tlp_planner_ros.core.planner import (build_constraints, parameter_boundary, PlannerOptions,
                                          problem_grid)
from tlp_planner_ros.core.problem import BoundaryState, PlanningProblem
from tlp_planner_ros.core.programs.grid import GridModel
from tlp_planner_ros.core.robot.model import panda_limits, RobotModel
from tlp_planner_ros.online.requests import (Blend, plan_from_splice, plan_waypoints,
                                             Settings)
from tlp_planner_ros.online.splice import (blend_passes_through, Motion, Segment, splice_path,
                                           splice_point)

NEW_GOAL = FRANKA_WAYPOINTS[-1] + np.array([0.2, 0.0, 0.1, 0.1, -0.2, 0.1, 0.2])


@pytest.fixture(scope='module')
def franka_motion():
    """Plan the Franka example at rest (250 grid points) and wrap it as the motion executing."""
    return _franka_motion(250)


def _franka_motion(grid_points: int):
    """Plan the Franka example at rest and wrap it as the motion executing (see the fixture)."""
    robot = RobotModel.franka_panda()
    settings = Settings(limits=panda_limits(robot),
                        options=PlannerOptions(grid_points=grid_points))
    first = plan_waypoints(robot, FRANKA_WAYPOINTS, BoundaryState(), BoundaryState(), settings)
    result = first.result
    assert result.feasible
    samples = result.trajectory
    motion = Motion(point_ns=np.round(samples.t * 1e9).astype(np.int64), q=samples.q,
                    qd=samples.qd, qdd=samples.qdd,
                    segments=(Segment(start_ns=0, result=result, grid=first.grid),),
                    joint_names=robot.joint_names, columns=tuple(range(robot.dof)),
                    generation=1)
    waypoints = FRANKA_WAYPOINTS.copy()
    waypoints[-1] = NEW_GOAL
    return robot, settings, result, motion, waypoints


def _splice(franka_motion, fraction):
    """Return the splice point at ``fraction`` of the motion."""
    _, _, result, motion, _ = franka_motion
    return splice_point(motion, int(fraction * result.motion_time * 1e9))


def test_an_infeasible_replan_is_retried_with_a_longer_blend(franka_motion):
    """From a jerk-saturated state the 0.2 s blend fails; a longer one plans, within limits."""
    robot, settings, _, _, waypoints = franka_motion
    splice = _splice(franka_motion, 0.1)
    once = plan_from_splice(robot, splice, waypoints, BoundaryState(),
                            Settings(limits=settings.limits,
                                     options=PlannerOptions(grid_points=250),
                                     blend=Blend(attempts=1)))
    assert not once.result.feasible
    assert 'jerk' in once.result.message  # diagnosed: which limit, where
    planned = plan_from_splice(robot, splice, waypoints, BoundaryState(), settings)
    result = planned.result
    assert result.feasible, result.message
    assert planned.blend_time > settings.blend.time
    assert any('follows it for' in note for note in planned.notes), planned.notes
    assert result.verification.within({'velocity': 1e-3, 'acceleration': 1e-2, 'jerk': 5e-2,
                                       'torque': 1e-2}), result.verification
    # the new plan starts in the state of the motion at the splice
    np.testing.assert_allclose(result.trajectory.q[0], splice.q, atol=1e-9)
    np.testing.assert_allclose(result.trajectory.qd[0], splice.qd, atol=1e-6)
    np.testing.assert_allclose(result.trajectory.qdd[0], splice.qdd, atol=1e-4)
    np.testing.assert_allclose(result.trajectory.q[-1], NEW_GOAL, atol=1e-9)


def test_a_profile_held_at_rest_is_relinearised(franka_motion):
    """(10) linearised where (7) touched zero would stop the arm; the damped points do not."""
    robot, settings, _, _, waypoints = franka_motion
    spliced = splice_path(_splice(franka_motion, 0.65), waypoints, BoundaryState(), 0.8, 250)
    problem = PlanningProblem(path=spliced.path, limits=settings.limits, robot=robot,
                              start=_splice(franka_motion, 0.65).start, goal=BoundaryState(),
                              grid=spliced.grid, grid_points=int(spliced.grid.size),
                              reference=spliced.reference)
    grid = problem_grid(problem, PlannerOptions())
    geometry = problem.path.evaluate(grid)
    boundary = parameter_boundary(geometry, problem.start, problem.goal, 1e-6)
    model = GridModel.build(geometry, build_constraints(problem),
                            problem.path.evaluate(0.5 * (grid[:-1] + grid[1:])))
    outcome = solve_tlp(model, boundary, reference=spliced.reference)
    assert outcome.feasible
    names = [record.name for record in outcome.solves]
    assert any(name.startswith('damped re-linearisation') for name in names), names
    assert outcome.profile.rest_interval() is None
    assert np.all(outcome.profile.a[1:-1] > 0.0)


def test_blend_passes_through_the_old_waypoints_only(franka_motion):
    """Waypoints of the old path on the blend are passed; a point off the old path is not."""
    _, _, _, _, waypoints = franka_motion
    splice = _splice(franka_motion, 0.1)
    spliced = splice_path(splice, waypoints, BoundaryState(), 1.0, 250)
    assert spliced.dropped >= 2
    on_blend = waypoints[1:spliced.dropped]
    assert blend_passes_through(spliced, on_blend)
    assert not blend_passes_through(spliced, on_blend + 0.01)


def test_retries_stop_when_cancelled_or_past_the_deadline(franka_motion, monkeypatch):
    """A request superseded (or past its deadline) after the first attempt is not retried."""
    import time
    import types
    from tlp_planner_ros.online import requests as planning
    robot, settings, _, _, waypoints = franka_motion
    splice = _splice(franka_motion, 0.1)
    attempts = []
    # planning's clock jumps by an hour once the first attempt is over (the planner's own
    # deadline checks keep the real clock, so they never fire during that attempt)
    clock = types.SimpleNamespace(jump=0.0)
    clock.perf_counter = lambda: time.perf_counter() + clock.jump
    monkeypatch.setattr(planning, 'time', clock)
    plan_once = planning._plan_spliced

    def counted(*args, **kwargs):
        planned = plan_once(*args, **kwargs)
        attempts.append(1)
        clock.jump = 3600.0
        return planned

    monkeypatch.setattr(planning, '_plan_spliced', counted)
    for kwargs in ({'cancelled': lambda: bool(attempts)},
                   {'deadline': time.perf_counter() + 600.0}):
        attempts.clear()
        clock.jump = 0.0
        planned = plan_from_splice(robot, splice, waypoints, BoundaryState(), settings,
                                   **kwargs)
        assert not planned.result.feasible
        assert len(attempts) == 1 and planned.blend_time == settings.blend.time
        assert '(solver status: Infeasible)' in planned.result.message, kwargs


def test_a_stopped_first_attempt_raises(franka_motion):
    """Cancelled or past its deadline before any attempt planned: PlanningStopped, no plan."""
    import time
    from tlp_planner_ros.core.stopping import PlanningStopped
    robot, settings, _, _, waypoints = franka_motion
    splice = _splice(franka_motion, 0.1)
    with pytest.raises(PlanningStopped) as cancelled:
        plan_from_splice(robot, splice, waypoints, BoundaryState(), settings,
                         cancelled=lambda: True)
    assert cancelled.value.cancelled
    with pytest.raises(PlanningStopped) as late:
        plan_from_splice(robot, splice, waypoints, BoundaryState(), settings,
                         deadline=time.perf_counter())
    assert not late.value.cancelled and 'deadline' in str(late.value)


def test_a_path_infeasible_without_jerk_is_not_retried(franka_motion):
    """A path whose gravity torque exceeds the limits fails (6): no longer blend helps."""
    robot, settings, _, _, waypoints = franka_motion
    # folded, the arm holds itself here with 14 N m on panda_joint2; on the way it needs 37
    folded = np.array([-0.1, 0.7, 1.3, -2.6, 0.5, 1.9, -0.8])
    planned = plan_from_splice(robot, _splice(franka_motion, 0.1),
                               np.vstack([waypoints[:2], folded, waypoints[-1:]]),
                               BoundaryState(), settings)
    result = planned.result
    assert not result.feasible
    assert result.report.second_order, result.message
    assert planned.blend_time == settings.blend.time and not planned.notes
    assert 'torque' in result.message  # diagnosed


def test_a_waypoint_the_arm_cannot_hold_is_refused_by_its_label(franka_motion):
    """A waypoint ahead whose gravity torque alone exceeds the limits: ValueError naming it."""
    robot, settings, _, _, waypoints = franka_motion
    heavy = np.array([0.0, 1.0, 0.0, -0.8, 0.0, 1.5, 0.3])  # 54 N m at rest, limit 25
    rows = np.vstack([waypoints[:2], heavy, waypoints[-1:]])
    labels = [f'joint_path.points[{i}]' for i in range(len(rows))]
    with pytest.raises(ValueError, match=r'^holding panda_joint2 still at joint_path\.points'
                       r'\[2\] needs 53\.7 N m; its limit is 25 N m \(limits\.torque\)$'):
        plan_from_splice(robot, _splice(franka_motion, 0.1), rows, BoundaryState(), settings,
                         labels=labels)


def test_a_waypoint_off_the_old_path_is_never_skipped(franka_motion):
    """(Q, X, Q) with X - Q passing through the arm: the projection would skip X; it is kept."""
    _, _, _, _, waypoints = franka_motion
    splice = _splice(franka_motion, 0.1)
    join = splice_path(splice, waypoints, BoundaryState(), 0.2, 250).join
    ahead = waypoints[3]
    away = 2.0 * join - ahead  # the segment away -> ahead has the arm's position at its middle
    spliced = splice_path(splice, np.vstack([ahead, away, ahead]), BoundaryState(), 0.2, 250)
    assert spliced.dropped == 1  # only the first point, the sender's view of the start
    np.testing.assert_allclose(spliced.waypoints[1], away)
    np.testing.assert_allclose(spliced.waypoints[-1], ahead)
    # a resent path half way: the waypoints the old path went through are skipped as before
    resent = splice_path(_splice(franka_motion, 0.5), waypoints, BoundaryState(), 0.2, 250)
    assert resent.dropped >= 2


def test_settings_plan_with_the_given_options_on_the_problems_grid():
    """The request's options reach the planner; its grid size becomes the problem's grid."""
    limits = panda_limits(RobotModel.franka_panda())
    options = PlannerOptions(grid_points=300, ilm_steps=4, refine_rounds=1, reject_excess=None)
    settings = Settings(limits=limits, options=options)
    assert settings.grid_points == 300
    assert Settings(limits=limits).grid_points == PlanningProblem.grid_points
    on_grid = settings.on_grid()
    assert on_grid.grid_points is None and on_grid.solver.diagnose
    assert (on_grid.ilm_steps, on_grid.refine_rounds, on_grid.reject_excess) == (4, 1, None)
    assert not settings.on_grid(diagnose=False).solver.diagnose
    # refinement and rejection only where the limits are held between grid points
    assert PlannerOptions().held_between_grid_points
    assert not PlannerOptions(method='lp').held_between_grid_points
    assert not PlannerOptions(between_grid_points=False).held_between_grid_points


def test_a_replan_whose_interior_points_nearly_stop_is_solved_with_vertices():
    """
    A 1000-point Franka replan whose (10) by the interior method holds a at 1e-17.

    Where a vertex has a = 0 (a stop, which the programs after (7) re-linearise away) the
    interior point has a tiny positive a: the motion would have taken 3e5 s (a ValueError
    on sample_rate). solve_tlp then solves (7) again for a vertex and goes on as before
    (found by scripts/measure_replans.py).
    """
    robot, settings, result, motion, waypoints = _franka_motion(1000)
    splice = splice_point(motion, int(0.85 * result.motion_time * 1e9))
    replanned = plan_from_splice(robot, splice, waypoints, BoundaryState(), settings)
    assert replanned.result.feasible, replanned.result.message
    assert replanned.blend_time == pytest.approx(settings.blend.time)
    names = [record.name for record in replanned.result.solves]
    assert '(7) with a vertex' in names, names
    assert replanned.result.motion_time < 2.0
    assert replanned.result.verification.within(1e-3), replanned.result.verification


def test_a_replan_from_a_torque_saturated_state_is_not_refused_by_program_6():
    """
    (6) discretises b per interval: the old motion can break its rows and meet (7)'s.

    The path of the issue's integrator test, replanned 1.3 s in: the arm brakes on the
    torque limit of panda_joint2, and (6) with the start fixed at that state is infeasible
    at grid points 1-2 (its rows use the interval's mean b; the old plan's, which hold, the
    node's b). TLP then linearises at (6) with the moving end bounded, and plans.
    """
    robot = RobotModel.franka_panda()
    limits = panda_limits(robot)
    q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.5])
    a = np.array([0.8, -0.3, 0.3, -1.9, 0.4, 2.0, -0.3])
    b = np.array([-0.8, -0.45, -0.3, -2.2, -0.3, 1.6, 0.9])
    first = plan_waypoints(robot, np.array([q0, a, b, a, b, q0]), BoundaryState(),
                           BoundaryState(),
                           Settings(limits=limits, options=PlannerOptions(grid_points=1000)))
    result = first.result
    samples = result.trajectory
    motion = Motion(point_ns=np.round(samples.t * 1e9).astype(np.int64), q=samples.q,
                    qd=samples.qd, qdd=samples.qdd,
                    segments=(Segment(start_ns=0, result=result, grid=first.grid),),
                    joint_names=robot.joint_names, columns=tuple(range(robot.dof)))
    goal = np.array([0.3, -0.3, 0.2, -1.8, 0.2, 1.8, 0.2])
    splice = splice_point(motion, 1_300_000_000)
    settings = Settings(limits=limits, options=PlannerOptions(grid_points=250),
                        blend=Blend(attempts=1))
    replanned = plan_from_splice(robot, splice, np.array([q0, goal]), BoundaryState(), settings)
    names = [solve.name for solve in replanned.result.solves]
    assert '(6) with its moving ends bounded' in names, names
    # one blend of 0.2 s does not leave the old path in time there: the first program that
    # failed is reported, but it proves nothing (a longer blend is tried), and one plans
    assert not replanned.result.feasible
    assert not replanned.result.report.second_order, replanned.result.message
    replanned = plan_from_splice(robot, splice, np.array([q0, goal]), BoundaryState(),
                                 Settings(limits=limits, options=PlannerOptions(grid_points=250)))
    assert replanned.result.feasible, replanned.result.message
    assert replanned.result.verification.within(1e-3)


def test_a_replan_infeasible_at_its_first_splice_point_is_spliced_later(
        franka_motion, monkeypatch):
    """The first splice point gives no plan: the next one along the motion does, said so."""
    from tlp_planner_ros.online import replanning
    robot, settings, result, motion, waypoints = franka_motion
    real = replanning.plan_from_splice
    tried = []

    def infeasible_first(robot, splice, *args, **kwargs):
        planned = real(robot, splice, *args, **kwargs)
        tried.append(splice.t_ns)
        if len(tried) == 1:
            planned.result.feasible = False  # as a plan the old state cannot leave
        return planned

    monkeypatch.setattr(replanning, 'plan_from_splice', infeasible_first)
    now_ns = int(0.2 * result.motion_time * 1e9)
    # a clock 100 s behind the request: every plan is ready long before its splice instant
    planned = replanning.plan_while_moving(
        robot, motion, now_ns, 100_000_000, lambda q: waypoints, BoundaryState(), settings,
        clock=lambda: now_ns - 100_000_000_000)
    assert planned.result.feasible and len(tried) >= 2
    assert planned.splice.t_ns == tried[-1] > tried[0] >= now_ns + 100_000_000
    first = f'{(tried[0] - now_ns) * 1e-9:.3f} s: infeasible'
    assert any(f'(earlier splice points after the request: {first}' in note
               for note in planned.notes), planned.notes
