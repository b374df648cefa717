"""Long paths window by window: continuity, stop-feasible ends, one-window agreement."""

import numpy as np
import pytest

from tlp_planner_ros.core.limits import Limits
from tlp_planner_ros.core.paths.raster import HeightField, RasterPath, Wave
from tlp_planner_ros.core.planner import plan, PlanResult
from tlp_planner_ros.core.problem import PlanningProblem
from tlp_planner_ros.core.programs.boundary import tangential_state
from tlp_planner_ros.core.timing.timeline import sample_at
from tlp_planner_ros.core.verify import excess, merged, verify
from tlp_planner_ros.core.windows import (grid_offset, plan_in_windows, stopping_distance,
                                          WindowFailed, WindowOptions)

#: The paper's mould machine: feedrate 50 mm/s, axis acceleration 500 mm/s^2, jerk 1e4 mm/s^3.
MOULD = Limits.symmetric(3, acceleration=500.0, jerk=10000.0, feedrate=50.0)
SURFACE = HeightField([Wave(8.0, 2 * np.pi / 400, 2 * np.pi / 300),
                       Wave(1.5, 2 * np.pi / 90, 2 * np.pi / 70, 0.3, 1.1)])


@pytest.fixture(scope='module')
def raster():
    """Four raster lines of 200 mm (about 17 s of motion) on 1 600 grid points."""
    path = RasterPath(4, 200.0, 0.5, SURFACE, turn=3.0, turn_points=24)
    return PlanningProblem(path=path, limits=MOULD, grid_points=1600)


@pytest.fixture(scope='module')
def windowed(raster):
    """Plan the raster in windows of 500 grid points."""
    return list(plan_in_windows(raster, windows=WindowOptions(window_points=500)))


def test_the_stopping_distance_comes_from_the_limits():
    """v^2 / (2 A) + v A / (2 J) from the feedrate (or the velocity norm) and the axis limits."""
    assert stopping_distance(MOULD) == pytest.approx(50.0 ** 2 / 1000.0 + 50.0 * 500.0 / 2e4)
    joints = Limits.symmetric(2, velocity=[3.0, 4.0], acceleration=[10.0, 20.0])
    assert stopping_distance(joints) == pytest.approx(25.0 / 20.0)
    assert stopping_distance(Limits.symmetric(2, velocity=1.0)) is None


def test_windows_follow_each_other_on_the_sample_grid(windowed):
    """Chunk k + 1 starts one sample after chunk k, on multiples of 1 ms from the start."""
    assert len(windowed) >= 3
    for before, after in zip(windowed[:-1], windowed[1:]):
        assert after.first == before.commit
        assert after.trajectory.t[0] == pytest.approx(before.trajectory.t[-1] + 1e-3, abs=1e-9)
        np.testing.assert_allclose(np.diff(after.trajectory.t[:-1]), 1e-3, atol=1e-9)
        assert np.allclose(after.trajectory.t[:-1] * 1e3, np.round(after.trajectory.t[:-1] * 1e3),
                           atol=1e-6)
    assert windowed[-1].final and not any(chunk.final for chunk in windowed[:-1])


def test_the_state_is_continuous_where_a_window_hands_over(windowed):
    """Window k + 1 starts at window k's exact state at the commit point: q, qd, qdd."""
    for before, after in zip(windowed[:-1], windowed[1:]):
        timeline = before.result.timeline
        s_commit = after.result.grid[0]
        low, high = 0.0, timeline.duration
        for _ in range(100):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if timeline.state(np.array([middle]))[0][0] < s_commit \
                else (low, middle)
        old = sample_at(timeline, before.result.path, np.array([high]))
        new = after.result.trajectory
        for name in ('q', 'qd', 'qdd'):
            np.testing.assert_allclose(getattr(new, name)[0], getattr(old, name)[0], atol=1e-9)


def test_every_window_but_the_last_ends_at_rest_beyond_the_stopping_distance(windowed, raster):
    """The stop is feasible by construction; the overlap covers twice the stopping distance."""
    distance = stopping_distance(MOULD)
    grid = raster.path.default_grid(raster.grid_points)
    for chunk in windowed[:-1]:
        np.testing.assert_allclose(chunk.result.trajectory.qd[-1], 0.0, atol=1e-12)
        q = raster.path.evaluate(grid[chunk.commit:chunk.last + 1]).q
        overlap = np.linalg.norm(np.diff(q, axis=0), axis=1).sum()
        assert overlap >= 2.0 * distance


def test_windows_plan_what_one_window_plans(windowed, raster):
    """Motion time within 0.5 % of one window, the same limit use to 1e-3, merged checks."""
    one = plan(raster)
    assert one.feasible, one.message
    duration = windowed[-1].trajectory.t[-1]
    assert duration == pytest.approx(one.motion_time, rel=5e-3)
    check = merged([chunk.verification for chunk in windowed])
    for kind in ('acceleration', 'jerk'):
        assert getattr(check, kind) == pytest.approx(getattr(one.verification, kind), abs=1e-3)
    assert check.feedrate_overshoot <= one.verification.feedrate_overshoot + 1e-3
    # the merged figures are those of the whole trajectory
    whole = np.concatenate([chunk.trajectory.qdd for chunk in windowed])
    assert np.abs(whole).max() / 500.0 == pytest.approx(check.acceleration, rel=1e-12)


def test_no_windows_means_one_plan(raster):
    """window_points 0: one chunk, the problem's own plan."""
    chunks = list(plan_in_windows(raster, windows=WindowOptions(window_points=0)))
    assert len(chunks) == 1 and chunks[0].final
    assert chunks[0].trajectory.duration == pytest.approx(plan(raster).motion_time, rel=1e-12)


def test_a_window_without_a_plan_is_named():
    """A goal at 45 mm/s 2 mm after a turn: WindowFailed names the window and why."""
    path = RasterPath(3, 2.0, 0.5, SURFACE, turn=3.0, turn_points=24)
    end = path.evaluate(np.array([path.domain[1]]))
    goal = tangential_state(end.dq[0], end.ddq[0], feedrate=45.0, tangential_acceleration=0.0)
    problem = PlanningProblem(path=path, limits=MOULD, goal=goal, grid_points=600)
    with pytest.raises(WindowFailed, match=r'^window \d+ \(grid points \d+ to 600\): infeasible'):
        list(plan_in_windows(problem, windows=WindowOptions(window_points=200)))


def test_merged_checks_of_pieces_are_the_check_of_the_whole(raster):
    """merged(verify(piece) for pieces) == verify(whole) on a plan cut in three."""
    trajectory = plan(raster).trajectory
    cuts = np.array_split(np.arange(len(trajectory)), 3)
    pieces = [verify(trajectory.part(cut[0], cut[-1] + 1), MOULD) for cut in cuts]
    whole = verify(trajectory, MOULD)
    together = merged(pieces)
    for kind in ('acceleration', 'jerk'):
        assert getattr(together, kind) == getattr(whole, kind)
        assert together.peaks[kind].time == whole.peaks[kind].time
    assert together.feedrate_max == whole.feedrate_max


def test_the_first_window_is_short_and_the_next_ones_double(raster):
    """first_points, then twice as many each window up to window_points: early first output."""
    chunks = list(plan_in_windows(raster, windows=WindowOptions(window_points=800,
                                                                first_points=100)))
    spans = [chunk.last - chunk.first + 1 for chunk in chunks]
    assert spans[:3] == [100, 200, 400], spans
    # each window reaches at least as far as the one before: its stop is a candidate
    assert all(after.last >= before.last for before, after in zip(chunks[:-1], chunks[1:]))
    assert max(spans[:-1]) <= 800 and len(chunks) >= 4  # the last one takes the rest
    with pytest.raises(ValueError, match='first_points'):
        WindowOptions(first_points=8).validate()


def test_an_arm_path_in_windows_plans_what_one_window_plans():
    """A Franka seam (torque, jerk, moving handovers): the motion time of one window."""
    from tlp_planner_ros.core.cases import franka_seam_case
    problem = franka_seam_case(1500)
    chunks = list(plan_in_windows(problem, windows=WindowOptions(window_points=1000)))
    one = plan(problem)
    assert len(chunks) >= 2 and one.feasible, one.message
    assert chunks[-1].trajectory.duration == pytest.approx(one.motion_time, rel=1e-3)
    check = merged([chunk.verification for chunk in chunks])
    for kind in ('velocity', 'acceleration', 'jerk', 'torque'):
        assert getattr(check, kind) <= 1.0 + 2e-3, (kind, getattr(check, kind))


def test_a_window_hands_over_a_state_within_the_joint_limits():
    """The commit steps back to a node whose velocity is within the limits exactly."""
    from dataclasses import replace
    from tlp_planner_ros.core.cases import random_spline_case
    problem = replace(random_spline_case(1), grid_points=3000)
    chunks = list(plan_in_windows(problem, windows=WindowOptions(window_points=1000)))
    upper, lower = problem.limits.bounds('velocity')
    assert len(chunks) >= 3
    for before, after in zip(chunks[:-1], chunks[1:]):
        assert before.commit_time > 0.0 and before.commit == after.first
        start = after.result.trajectory.qd[0]  # the state handed over, exactly
        assert np.all(start <= upper) and np.all(start >= lower), start


def test_a_window_without_a_plan_from_the_moving_state_starts_from_rest(raster, monkeypatch):
    """The window before stops at its end, as planned (a stop chunk); the path goes on."""
    from tlp_planner_ros.core import windows as windows_module
    original = windows_module.plan_window
    failed = []

    def no_plan_from_window_3(problem, options, grid, first, last, start, reference, stop,
                              index, start_time):
        if index == 3 and start.velocity is not None and not failed:
            failed.append(first)
            raise WindowFailed(index, first, last, PlanResult(
                feasible=False, message='no plan (test)', method='tlp', grid_points=0))
        return original(problem, options, grid, first, last, start, reference, stop, index,
                        start_time=start_time)

    monkeypatch.setattr(windows_module, 'plan_window', no_plan_from_window_3)
    chunks = list(plan_in_windows(raster, windows=WindowOptions(window_points=500)))
    stops = [chunk for chunk in chunks if chunk.stop]
    assert failed and len(stops) == 1 and not stops[0].final and chunks[-1].final
    before, stop_chunk, after = chunks[2], stops[0], chunks[stops[0].index + 1]
    assert stop_chunk.first == before.commit and after.first == stop_chunk.last
    np.testing.assert_allclose(stop_chunk.trajectory.qd[-1], 0.0, atol=1e-2)
    t = np.concatenate([chunk.trajectory.t for chunk in chunks])
    assert np.all(np.diff(t) > 0.0) and np.diff(t).max() <= 1e-3 + 1e-9
    q = np.vstack([chunk.trajectory.q for chunk in chunks])
    assert np.abs(np.diff(q, axis=0)).max() < 0.1  # no jump where the motion stops
    check = merged([chunk.verification for chunk in chunks])
    for kind in ('acceleration', 'jerk'):
        assert getattr(check, kind) <= 1.0 + 2e-3, (kind, getattr(check, kind))
    one = plan(raster)
    assert chunks[-1].trajectory.duration > one.motion_time  # the stop costs time


def test_windows_go_on_from_rest_after_a_chunk_the_consumer_could_not_follow(raster):
    """stopped_after: that chunk's window runs to its end at rest, the path goes on from it."""
    windows = WindowOptions(window_points=500, first_points=100)
    chunks = plan_in_windows(raster, windows=windows)
    kept = [next(chunks), next(chunks)]  # the consumer follows two, then falls behind
    chunks.close()
    after = list(plan_in_windows(raster, windows=windows, stopped_after=kept[-1]))
    stop_chunk, resumed = after[0], after[1:]
    assert stop_chunk.stop and stop_chunk.index == kept[-1].index + 1
    assert stop_chunk.first == kept[-1].commit and resumed[0].first == stop_chunk.last
    assert resumed[0].last - resumed[0].first + 1 == 100  # the doubling starts again
    assert resumed[-1].final and [chunk.index for chunk in after] == list(
        range(kept[-1].index + 1, kept[-1].index + 1 + len(after)))
    np.testing.assert_allclose(stop_chunk.result.trajectory.qd[-1], 0.0, atol=1e-9)
    np.testing.assert_allclose(stop_chunk.trajectory.qd[-1], 0.0, atol=1e-2)  # 1 ms before
    np.testing.assert_allclose(resumed[0].result.trajectory.qd[0], 0.0, atol=1e-12)
    every = kept + after
    t = np.concatenate([chunk.trajectory.t for chunk in every])
    assert np.all(np.diff(t) > 0.0) and np.diff(t).max() <= 1e-3 + 1e-9  # one sample grid
    q = np.vstack([chunk.trajectory.q for chunk in every])
    np.testing.assert_allclose(q[-1], raster.path.evaluate(
        np.array([raster.path.domain[1]])).q[0], atol=1e-9)  # the whole path, to its end
    assert np.abs(np.diff(q, axis=0)).max() < 0.1
    check = merged([chunk.verification for chunk in every])
    for kind in ('acceleration', 'jerk'):
        assert getattr(check, kind) <= 1.0 + 2e-3, (kind, getattr(check, kind))


def test_a_window_commits_where_its_plan_is_not_slowing():
    """
    A commit on a braking curve leaves the next window no slack, so it is not made there.

    From a state on the curve that brakes into a slow point, the one continuation is that
    curve; the next window's programs, discretised and linearised at another profile, miss
    it by 1e-4 of a limit and have no plan (random spline 5 stopped there).
    """
    from dataclasses import replace
    from tlp_planner_ros.core.cases import random_spline_case
    problem = replace(random_spline_case(5), grid_points=3000)
    chunks = list(plan_in_windows(problem, windows=WindowOptions(window_points=1000)))
    assert len(chunks) >= 3 and not any(chunk.stop for chunk in chunks)
    for chunk in chunks[:-1]:
        profile = chunk.result.profile
        s = chunk.result.grid[chunk.commit - chunk.first]
        node = int(np.searchsorted(profile.s, s))
        assert profile.s[node] == pytest.approx(s, abs=1e-12)
        assert profile.b[node] >= 0.0 and profile.c[node] >= 0.0, (chunk.index, node)


def test_a_window_reaches_past_the_one_before_by_its_overlap():
    """
    Window k + 1 ends at least window k's overlap past window k's end, and so needs no stop.

    Ending where window k does, window k + 1 must repeat its stop, which rides the jerk
    limit on the Franka case: its programs missed that one continuation, and the motion
    stopped (2.97 s instead of 2.43 s).
    """
    from tlp_planner_ros.core.cases import franka_case
    problem = franka_case(3000)
    chunks = list(plan_in_windows(problem, windows=WindowOptions(window_points=1000)))
    assert len(chunks) >= 3 and not any(chunk.stop for chunk in chunks)
    for before, after in zip(chunks[:-1], chunks[1:]):
        assert after.first == before.commit
        assert after.last >= min(2 * before.last - before.commit, 2999)
    one = plan(problem)
    assert chunks[-1].trajectory.duration <= 1.005 * one.motion_time
    assert excess(merged([chunk.verification for chunk in chunks])) <= 2e-3  # refine_tolerance


def test_a_chunk_keeps_the_very_samples_its_window_was_checked_on(windowed):
    """Each window samples on the motion's grid; its chunk is those samples, not new ones."""
    for chunk in windowed:
        own = chunk.result.trajectory
        local = chunk.trajectory.t - chunk.start_time
        first = int(np.searchsorted(own.t, local[0] - 1e-9))
        np.testing.assert_array_equal(chunk.trajectory.q, own.q[first:first + len(local)])
        np.testing.assert_array_equal(chunk.trajectory.qdd, own.qdd[first:first + len(local)])
        grid = (own.t[1:-1] + chunk.start_time) * 1e3  # on multiples of 1 ms from the start
        np.testing.assert_allclose(grid, np.round(grid), atol=1e-6)
        assert own.t[0] == 0.0  # and the window's own start


def test_windows_sample_on_the_grid_of_any_rate(raster):
    """At 100 Hz too every window's samples are on multiples of 10 ms; a bad offset is named."""
    from tlp_planner_ros.core.planner import PlannerOptions
    options = PlannerOptions(sample_rate=100.0)
    chunks = list(plan_in_windows(raster, options, WindowOptions(window_points=500)))
    t = np.concatenate([chunk.trajectory.t for chunk in chunks])
    np.testing.assert_allclose(t[:-1] * 100.0, np.arange(t.size - 1), atol=1e-6)
    assert grid_offset(0.5 + 1e-13, 100.0) == 0.0  # on the grid up to rounding: no -1e-13
    assert grid_offset(0.0004, 1000.0) == pytest.approx(6e-4, abs=1e-15)
    for bad in (-1e-3, 0.01, float('nan')):
        with pytest.raises(ValueError, match='sample_offset'):
            PlannerOptions(sample_rate=100.0, sample_offset=bad).validate()
