"""Feedrate oscillation removal on constant-feedrate plateaus (section III-D of the paper)."""

import numpy as np
import pytest

from tlp_planner_ros.core.limits import Limits
from tlp_planner_ros.core.paths.butterfly import ButterflyPath
from tlp_planner_ros.core.paths.spline import SplinePath
from tlp_planner_ros.core.planner import plan, PlannerOptions
from tlp_planner_ros.core.problem import BoundaryState, PlanningProblem
from tlp_planner_ros.core.timing import oscillation
from tlp_planner_ros.core.timing.oscillation import (check_times, JerkSegments,
                                                     minimum_plateau_length, reach_cruise)
from tlp_planner_ros.core.timing.profile import sample_times
from tlp_planner_ros.core.timing.timeline import ProfilePiece, sample_at, Timeline

FEEDRATE, ACCELERATION, JERK = 100.0, 800.0, 3000.0


def _straight_problem(grid_points: int = 500) -> PlanningProblem:
    """Plan a 2-axis path of two long straight stretches joined by a gentle S bend (mm)."""
    waypoints = np.array([[0, 0], [150, 0], [300, 0], [450, 0], [500, 40], [550, 80],
                          [700, 80], [850, 80], [1000, 80]], dtype=float)
    limits = Limits.symmetric(2, acceleration=ACCELERATION, jerk=JERK, feedrate=FEEDRATE)
    return PlanningProblem(path=SplinePath(waypoints), limits=limits, grid_points=grid_points)


@pytest.mark.parametrize('feedrate, acceleration', [
    (95.0, 400.0), (95.0, -400.0), (99.9, 200.0), (100.0, 0.0), (60.0, 0.0), (120.0, -100.0)])
def test_reach_cruise_lands_exactly_on_the_target(feedrate, acceleration):
    """The jerk profile ends at (V, 0) with |jerk| = J; (16)'s two phases if A is not reached."""
    durations, jerks = reach_cruise(feedrate, acceleration, FEEDRATE, JERK)
    assert np.all(durations >= 0.0) and durations[1] == 0.0
    assert np.allclose(np.abs(jerks[[0, 2]]), JERK) and jerks[1] == 0.0
    motion = JerkSegments(durations, jerks, 0.0, feedrate, acceleration)
    _, end_feedrate, end_acceleration = motion.end()
    assert end_feedrate == pytest.approx(FEEDRATE, abs=1e-9)
    assert end_acceleration == pytest.approx(0.0, abs=1e-9)
    coast = feedrate + acceleration * abs(acceleration) / (2 * JERK)
    if coast <= FEEDRATE:
        # approached from below: the feedrate never passes the target on the way
        t = np.linspace(0.0, motion.duration, 2001)
        assert motion.state(t)[1].max() <= FEEDRATE + 1e-9


@pytest.mark.parametrize('feedrate, acceleration', [(0.0, 0.0), (10.0, -300.0),
                                                    (190.0, 100.0), (20.0, 500.0)])
def test_reach_cruise_holds_the_acceleration_limit(feedrate, acceleration):
    """Far from the target the profile holds |acceleration| at the limit, then lands on it."""
    limit = 500.0
    free = reach_cruise(feedrate, acceleration, FEEDRATE, JERK)
    free_peak = np.abs(JerkSegments(*free, 0.0, feedrate, acceleration).state(
        np.linspace(0.0, free[0].sum(), 4001))[2]).max()
    assert free_peak > limit  # (16)'s two phases would pass the limit
    durations, jerks = reach_cruise(feedrate, acceleration, FEEDRATE, JERK, limit)
    assert np.all(durations >= 0.0) and durations[1] > 0.0
    motion = JerkSegments(durations, jerks, 0.0, feedrate, acceleration)
    _, end_feedrate, end_acceleration = motion.end()
    assert end_feedrate == pytest.approx(FEEDRATE, abs=1e-9)
    assert end_acceleration == pytest.approx(0.0, abs=1e-9)
    peak = np.abs(motion.state(np.linspace(0.0, motion.duration, 4001))[2]).max()
    assert peak == pytest.approx(limit, rel=1e-9)
    assert motion.duration > free[0].sum()  # slower than the profile that passes the limit


def test_minimum_plateau_length_covers_the_worst_transitions_of_fig_3():
    """L_min is a length that holds both transitions when entering at V with A_max."""
    length = minimum_plateau_length(FEEDRATE, ACCELERATION, JERK)
    expected = ((9 * np.sqrt(2) + 4) * ACCELERATION ** 3 / (6 * JERK ** 2)
                + (2 * np.sqrt(2) + 2) * FEEDRATE * ACCELERATION / JERK)
    assert length == pytest.approx(expected, rel=1e-12)
    durations, jerks = reach_cruise(FEEDRATE, ACCELERATION, FEEDRATE, JERK)
    entering = JerkSegments(durations, jerks, 0.0, FEEDRATE, ACCELERATION).end()[0]
    # leaving mirrors entering; together they need less than L_min
    assert 2 * entering == pytest.approx(
        2 * (1 + np.sqrt(2)) * FEEDRATE * ACCELERATION / JERK
        + 1.3738 * ACCELERATION ** 3 / JERK ** 2, rel=1e-3)
    assert 2 * entering < length
    # doubling the jerk limit divides the V A / J term by 2 and the A^3 / J^2 term by 4
    assert minimum_plateau_length(FEEDRATE, ACCELERATION, 2 * JERK) < length / 2


def test_plateau_is_run_at_exactly_the_feedrate_limit():
    """The long straight plateau is replaced: no overshoot at all, same motion time."""
    problem = _straight_problem()
    raw = plan(problem, PlannerOptions(remove_oscillations=False))
    smooth = plan(problem)
    assert raw.verification.feedrate_overshoot > 1e-6, raw.verification
    assert smooth.verification.feedrate_overshoot <= 1e-9, smooth.verification
    assert any(p.replaced for p in smooth.plateaus)
    assert smooth.motion_time == pytest.approx(raw.motion_time, rel=1e-3)
    assert smooth.verification.jerk <= max(1.0, raw.verification.jerk) + 1e-3
    assert smooth.verification.acceleration <= max(1.0, raw.verification.acceleration) + 1e-3
    # continuity at the joins: acceleration never jumps between 1 kHz samples
    trajectory = smooth.trajectory
    steps = np.abs(np.diff(trajectory.qdd, axis=0)) / np.diff(trajectory.t)[:, None]
    assert steps.max() <= JERK * 1.05
    speed = np.linalg.norm(trajectory.qd, axis=1)
    cruise = speed > FEEDRATE * (1 - 1e-6)
    assert cruise.mean() > 0.5  # most of the motion at exactly V


def test_a_plateau_evaluates_the_path_once_to_the_same_motion():
    """A plateau's joint motion from its own path samples equals the path's chain rule."""
    smooth = plan(_straight_problem())
    timeline, path = smooth.timeline, smooth.path
    piece = next(p for p in timeline.pieces if isinstance(p, oscillation.PlateauPiece))
    local = np.linspace(0.0, piece.duration, 501)
    state, joints = piece.motion(local, path)
    expected = path.motion(*piece.state(local))
    for got, want in zip(joints, expected):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(piece.parameter(local), state[0], rtol=0.0, atol=1e-12)
    t = np.linspace(0.0, timeline.duration, 3001)
    np.testing.assert_allclose(timeline.parameter(t), timeline.state(t)[0], rtol=0.0,
                               atol=1e-12)
    shuffled = np.random.default_rng(0).permutation(t)  # masks instead of slices
    np.testing.assert_allclose(timeline.state(shuffled)[0], timeline.parameter(t)[
        np.argsort(np.argsort(shuffled))], rtol=0.0, atol=1e-12)


def test_one_arc_length_table_serves_every_stretch():
    """The table over the whole grid gives each stretch's length and inverse as its own."""
    problem = _straight_problem()
    grid = problem.path.default_grid(problem.grid_points)
    whole = oscillation.ArcLength.over(problem.path, grid)
    own = oscillation.ArcLength.over(problem.path, grid[120:301])
    view = whole.between(120, 300)
    assert view.length == pytest.approx(own.length, rel=1e-12)
    sigma = np.linspace(0.0, own.length, 777)
    np.testing.assert_allclose(view.parameter(sigma), own.parameter(sigma), rtol=0.0,
                               atol=1e-9 * (grid[-1] - grid[0]))


def test_an_arc_length_table_over_a_stretch_where_the_path_stands_still():
    """A stretch of length 0 (q' = 0 on it) leaves the table valid on either side of it."""
    from tlp_planner_ros.core.paths.base import Path, PathSamples

    class Pausing(Path):
        """q = s, then still on [1, 2], then q = s - 1."""

        dof = 1
        domain = (0.0, 3.0)

        def evaluate(self, s):
            s = np.asarray(s, dtype=float)
            q = np.where(s < 1.0, s, np.where(s <= 2.0, 1.0, s - 1.0))[:, None]
            dq = np.where((s >= 1.0) & (s <= 2.0), 0.0, 1.0)[:, None]
            zero = np.zeros_like(q)
            return PathSamples(s=s, q=q, dq=dq, ddq=zero, dddq=zero)

    grid = np.linspace(0.0, 3.0, 31)
    table = oscillation.ArcLength.over(Pausing(), grid)
    assert table.length == pytest.approx(2.0, rel=1e-9)
    after = table.between(21, 30)  # s from 2.1 to 3
    assert after.length == pytest.approx(0.9, rel=1e-9)
    np.testing.assert_allclose(after.parameter(np.array([0.0, 0.45, 0.9])), [2.1, 2.55, 3.0],
                               atol=1e-9)


def test_short_plateaus_are_kept_under_the_papers_minimum_length():
    """With the paper's L_min, a plateau shorter than the transitions is left as planned."""
    problem = _straight_problem()
    smooth = plan(problem, PlannerOptions(plateau_min_length=1e6))
    assert smooth.plateaus and not any(p.replaced for p in smooth.plateaus)
    assert all(p.reason == 'shorter than L_min' for p in smooth.plateaus)


def test_a_plateau_held_below_the_feedrate_by_an_axis_limit_is_kept():
    """An axis velocity limit just under V holds the plateau: a cruise at V would break it."""
    problem = _straight_problem()
    limits = Limits.symmetric(2, velocity=[0.995 * FEEDRATE, 10.0 * FEEDRATE],
                              acceleration=ACCELERATION, jerk=JERK, feedrate=FEEDRATE)
    problem = PlanningProblem(path=problem.path, limits=limits, grid_points=problem.grid_points)
    raw = plan(problem, PlannerOptions(remove_oscillations=False))
    smooth = plan(problem)
    assert smooth.plateaus and not any(p.replaced for p in smooth.plateaus)
    assert any('velocity limit' in p.reason for p in smooth.plateaus), smooth.plateaus
    assert smooth.verification.velocity == raw.verification.velocity
    assert smooth.motion_time == raw.motion_time


def test_check_times_are_the_rate_unless_that_is_too_many():
    """Short stretches: the uniform times of the rate; long ones: at most the caps."""
    knots = np.array([0.0, 0.01, 0.5, 0.51])
    np.testing.assert_array_equal(check_times(knots, 4000.0, np.full(3, 10_000)),
                                  sample_times(0.51, 4000.0))
    knots = np.array([0.0, 0.01, 1266.0, 1266.01])
    times = check_times(knots, 4000.0, np.array([256, 256 * 100, 256]))
    assert times.size <= 256 * 102 + 1
    assert np.all(np.diff(times) > 0.0) and times[0] == 0.0 and times[-1] == 1266.01
    assert np.all(np.isin(knots, times))
    # the short transitions keep the rate; the cruise gets its cap
    assert np.sum(times < 0.01) == 40 and np.sum((times >= 0.01) & (times < 1266.0)) == 25_600


def test_a_slow_feed_plateau_is_checked_with_bounded_samples(monkeypatch):
    """A 21-minute plateau (1 mm/min-class feed): replaced, checked on ~1e5 samples, not 1e7."""
    waypoints = np.array([[0.0, 0.0], [0.5, 0.3], [1.0, 0.0]])
    limits = Limits.symmetric(2, acceleration=1.0, jerk=10.0, feedrate=1e-3)
    counts = []
    original = oscillation.sample_at

    def counting(timeline, path, t):
        counts.append(len(t))
        return original(timeline, path, t)

    monkeypatch.setattr(oscillation, 'sample_at', counting)
    result = plan(PlanningProblem(path=SplinePath(waypoints), limits=limits, grid_points=100))
    assert result.feasible, result.message
    assert result.motion_time > 1200.0
    assert any(p.replaced for p in result.plateaus)
    assert counts and max(counts) <= 256 * 100 + 64
    # 0.09 % on the grid profile between the rest start and the plateau (known limits)
    assert result.verification.feedrate_overshoot <= 2e-3


def test_a_stretch_is_sampled_up_to_its_own_end_not_the_paths():
    """sample_at on a piece in the middle of a path: its last sample is the piece's end."""
    result = plan(_straight_problem(200))
    profile = result.profile
    piece = ProfilePiece(profile, profile.node_times(), 50, 120)
    stretch = sample_at(Timeline([piece]), result.path, np.array([0.0, piece.duration]))
    np.testing.assert_allclose(stretch.s, profile.s[[50, 120]], rtol=0.0, atol=1e-9)
    whole = sample_at(Timeline([piece]), result.path, np.array([0.0, piece.duration]),
                      at_end=True)
    assert whole.s[-1] == result.path.domain[1]


def test_a_replacement_over_an_acceleration_limit_is_refused():
    """Butterfly stretch at 26.5 mm/s: a cruise 1.8 % over the x acceleration was accepted."""
    path = ButterflyPath(5.0, 0.4746881851281839, 0.7130025678145555)
    limits = Limits.symmetric(2, acceleration=56.58186340927546, jerk=1229.9704279162706,
                              feedrate=26.534871491048865)
    result = plan(PlanningProblem(path=path, limits=limits, grid_points=861))
    assert result.feasible, result.message
    assert result.verification.acceleration <= 1.0 + 1e-3, result.verification
    # transitions that hold the acceleration below its limit (reach_cruise's middle phase at
    # TRANSITION_FACTORS of it) replace every plateau longer than L_min within the limits
    long = [p for p in result.plateaus if p.reason != 'shorter than L_min']
    assert len(long) == 5 and all(p.replaced for p in long), result.plateaus


def test_a_transition_shorter_than_the_check_rate_is_still_checked():
    """Jerk phases of 80 and 90 us fell between 4 kHz samples: 1.94 x an acceleration limit."""
    waypoints = np.array([
        [-0.13312604069527906, 0.15643260717522087],
        [0.034000701184320976, 0.19445560844032034],
        [0.034034272966614196, 0.1944411188310583],
        [-0.15241598396153727, 0.01213700601123903],
        [0.09599050255307258, -0.18325639453601517],
        [-0.12903970780157112, -0.1467441870006699],
        [0.015249271561151155, 0.018676129094008575],
        [0.015250422318570838, 0.018676455810288112],
        [0.12325263844610869, 0.09695243773730734],
        [0.15251248008220014, -0.04755480941413301],
        [0.15240376243770995, -0.04768352689479324],
        [-0.13484473596747154, 0.15382476099555595],
        [0.013135003885652969, -0.024823933981722692],
        [0.163230682715486, -0.00817768838339763],
        [0.19169283930334363, -0.05114589579947793],
        [0.14081111947232772, 0.11262135970505609]])
    start = BoundaryState(np.array([1.244953102769199, 1.2475416351453346]),
                          np.array([0.014540931140118226, 2.521220475871036]))
    goal = BoundaryState(np.array([-1.2852236980196394, -1.2399053970362834]),
                         np.array([0.001966191069879564, 0.34091360017367023]))
    path = SplinePath.through_states(waypoints, start.velocity, start.acceleration,
                                     goal.velocity, goal.acceleration)
    limits = Limits.symmetric(2, acceleration=np.array([97.01296061320916, 16820.866584538726]),
                              jerk=np.array([6858817.883459718, 9359570.228673555]),
                              feedrate=4.720829925417311)
    result = plan(PlanningProblem(path=path, limits=limits, start=start, goal=goal,
                                  grid_points=533))
    assert result.feasible, result.message
    assert result.verification.acceleration <= 1.0 + 1e-3, result.verification
    # the short jerk phases of these are over the acceleration limit (one more of them is
    # within it since the transitions hold the acceleration at 95 % of its limit)
    refused = [p for p in result.plateaus if not p.replaced and 'acceleration' in p.reason]
    assert len(refused) >= 5


def test_check_times_cover_every_short_segment():
    """A segment shorter than 8 samples at the rate gets 8, knots included."""
    knots = np.array([0.0, 79e-6, 168e-6, 0.0153, 0.01538])
    times = check_times(knots, 4000.0, np.full(4, 256))
    for start, end in zip(knots[:-1], knots[1:]):
        inside = times[(times >= start) & (times <= end)]
        assert inside.size >= 9
    assert np.all(np.isin(knots, times)) and np.all(np.diff(times) > 0.0)
