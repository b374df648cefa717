"""
Long paths window by window: memory bounded by the window, samples as they are produced.

A path too long to plan in one piece (a mould finishing pass: a million grid points, hours
of motion) is planned as consecutive, overlapping windows of grid points, each by the
whole pipeline (:func:`.planner.plan`: the same three programs, the same checks):

1. Window k spans grid points [i, j]; it starts from the state window k - 1 committed at
   grid point i, a moving state (ILM is what makes it plannable), and ends at rest at j:
   a state from which the stop is feasible by construction. Window k + 1 reaches past j
   by window k's overlap [c, j] at least: ending at j too it would have to repeat window
   k's own stop, which rides the jerk limit, and its programs, linearised at another
   profile, miss that one continuation (the Franka case stopped there).
2. Only the part of window k up to its commit point c < j is kept; [c, j] is the overlap,
   planned again by window k + 1, which linearises at window k's own profile on the first
   :data:`REFERENCE_SHARE` of it (``PlanningProblem.reference``). c is chosen on window
   k's plan: the last grid node from which the arc to j is at least
   :attr:`WindowOptions.safety` times the distance needed to stop from the fastest speed
   the plan has after c (:func:`stopping_distance`, with the tangential acceleration and
   jerk limits of the path's directions there), so the end at rest does not reach back
   into the kept part; a window too short for that is widened and planned again. Of
   those nodes, the last one where the plan does not slow down (s-ddot and its slope
   >= 0) is taken: from a state braking into a slow point the one continuation is that
   braking, which the next window's programs miss by 1e-4 of a limit. The commit steps
   back to a node whose state is within the joint limits (to half the tolerance the
   planner allows a start state; :func:`_handover`).
3. Each window is sampled on the global sample grid (multiples of 1 / rate from the
   motion's start, and its own start), so its checks and refinement see the samples its
   committed part keeps; that part is verified, its :class:`Chunk` goes to the caller,
   and nothing of the window stays. Position, velocity and acceleration are continuous
   across windows (window k + 1 starts at window k's exact state at the commit point); the
   jerk may step there, within its limits on both sides.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import time
from typing import Iterator, Optional

import numpy as np

from .limits import Limits
from .paths.base import Stretch
from .planner import plan, PlannerOptions, PlanResult, problem_grid
from .problem import BoundaryState, PlanningProblem
from .programs.boundary import check_joint_states, LIMIT_TOLERANCE
from .stopping import StopCondition
from .timing.profile import sample_times
from .timing.timeline import sample_at, Timeline
from .timing.trajectory import SampledTrajectory
from .validation import number, whole
from .verify import merged, Verification, verify


#: The largest path grid planned in windows (its array: 160 MB; each window is one plan,
#: bounded by :data:`.planner.MAX_GRID_POINTS`). A three-hour mould pass has 1.05e6.
MAX_PATH_POINTS = 20_000_000

#: The next window linearises at this window's profile on this share of the overlap, the
#: stretch next to its start (a moving state is only met by a tangent at itself); beyond
#: it this window brakes for its own end, and a linearisation there would hold the next
#: window to that braking (the Franka seam: +14.9 % motion time on the whole overlap).
REFERENCE_SHARE = 0.25


@dataclass(frozen=True)
class WindowOptions:
    """
    How a long path is cut into windows.

    ``window_points``: grid points per window (0: the whole path in one window); a
    window too short for its own stop is doubled. ``first_points``: grid points of the
    first window; each next one doubles, up to ``window_points``, so that the first samples
    come out early (250 grid points plan in about a tenth of a second, 2000 in one).
    ``overlap_points``: a fixed overlap in grid points; None: from the plan (see the module
    docstring), ``safety`` times the stopping distance, at least ``min_overlap`` of the
    window (a fourth of it without acceleration limits).
    """

    window_points: int = 2000
    first_points: int = 250
    overlap_points: Optional[int] = None
    safety: float = 2.0
    min_overlap: float = 0.05

    def validate(self) -> None:
        """Raise ValueError naming the first invalid option."""
        whole('window_points', self.window_points, 0)
        if self.window_points and self.window_points < 16:
            raise ValueError(f'window_points: expected 0 or at least 16, got '
                             f'{self.window_points}')
        whole('first_points', self.first_points, 16)
        if self.overlap_points is not None:
            whole('overlap_points', self.overlap_points, 1)
        number('safety', self.safety, 1.0)
        number('min_overlap', self.min_overlap, 0.0, 0.5)


@dataclass
class Chunk:
    """
    The committed part of one window: its samples (global times) and their verification.

    ``first`` and ``last`` are the window's grid points, ``commit`` where its kept part
    ends (``last`` for the last window); ``planning_time`` is the window's whole pipeline
    and its sampling. ``result`` is the window's plan (its trajectory covers the whole
    window, overlap included, ending at rest), for callers that need its details, such as
    the node, which publishes it whole so that the arm stops if no next chunk comes; a
    consumer that only writes the samples drops it. ``start_time`` is the window's start in
    the motion, ``commit_time`` the commit's time in the window. A ``stop`` chunk is the rest
    of the window before, from its commit to its end at rest: where the next window has no
    plan from the moving state, the motion stops there and goes on from rest. A ``join``
    chunk is a whole window that ends moving, at the next chunk's start
    (:mod:`.parallel`).
    """

    index: int
    first: int
    commit: int
    last: int
    trajectory: SampledTrajectory
    verification: Verification
    planning_time: float
    result: PlanResult
    start_time: float = 0.0
    commit_time: float = 0.0
    stop: bool = False
    join: bool = False

    @property
    def final(self) -> bool:
        """Return True for the last window (it commits to its end)."""
        return self.commit == self.last and not (self.stop or self.join)


@dataclass
class Progress:
    """
    What a windowed plan has produced so far, for its summary (:meth:`add` each chunk).

    ``planning_time`` is the whole pipeline of every window (programs, sampling,
    verification; not what the caller does with the samples), ``first_output_time`` the
    time from the start to the first chunk. ``motion_time`` is the time of the last sample
    so far: the duration of the sampled trajectory once the last chunk is in.
    """

    grid_points: int
    windows: int = 0
    samples: int = 0
    motion_time: float = 0.0
    planning_time: float = 0.0
    first_output_time: Optional[float] = None
    committed: int = 0
    verification: Optional[Verification] = None

    def add(self, chunk: 'Chunk') -> None:
        """Count ``chunk`` in."""
        self.windows += 1
        self.samples += len(chunk.trajectory)
        self.motion_time = chunk.trajectory.duration
        self.planning_time += chunk.planning_time
        if self.first_output_time is None:
            self.first_output_time = chunk.planning_time
        self.committed = chunk.commit
        self.verification = chunk.verification if self.verification is None else merged(
            [self.verification, chunk.verification])


class WindowFailed(Exception):
    """A window has no plan: ``result`` says why (``index``, grid points ``first``-``last``)."""

    def __init__(self, index: int, first: int, last: int, result: PlanResult) -> None:
        """Keep the window and its infeasible result."""
        super().__init__(f'window {index} (grid points {first} to {last}): {result.message}')
        self.index = index
        self.first = first
        self.last = last
        self.result = result


def stopping_distance(limits: Limits, speed: Optional[np.ndarray] = None,
                      direction: Optional[np.ndarray] = None) -> Optional[np.ndarray]:
    """
    Return the arc length needed to stop from ``speed``, or None without the limits.

    ``speed`` (feed axes, arc length per second; any shape) defaults to the top speed: the
    feedrate limit, else the norm of the axis velocity limits. The deceleration and its jerk
    are the tangential limits along the unit ``direction`` rows (feed axes), min_i A_i / |u_i|
    at the worst row, or without directions the smallest axis limits (along any direction
    the tangential limit is at least that): v^2 / (2 A) + v A / (2 J). With
    ``Limits.feedrate_axes`` all of it is on those axes, and so is the arc length.
    """
    velocity = limits.feed_limits('velocity')
    if limits.feed_limits('acceleration') is None:
        return None
    if speed is None:
        if velocity is None and limits.feedrate is None:
            return None
        speed = limits.feedrate if limits.feedrate is not None else float(
            np.linalg.norm(np.maximum(velocity[0], -velocity[1])))
    speed = np.asarray(speed, dtype=float)
    decelerate = _tangential(limits, 'acceleration', direction)
    distance = speed * speed / (2.0 * decelerate)
    if limits.feed_limits('jerk') is not None:
        distance = distance + speed * decelerate / (
            2.0 * _tangential(limits, 'jerk', direction))
    return distance


def _tangential(limits: Limits, kind: str, direction: Optional[np.ndarray]) -> float:
    """Return the smallest tangential ``kind`` limit along the rows of ``direction``."""
    upper, lower = limits.feed_limits(kind)
    axis = np.minimum(upper, -lower)
    if direction is None:
        return float(np.min(axis))
    with np.errstate(divide='ignore'):
        along = np.min(axis[None, :] / np.abs(np.atleast_2d(direction)), axis=1)
    return float(max(np.min(along), np.min(axis)))


def plan_in_windows(problem: PlanningProblem, options: PlannerOptions = PlannerOptions(),
                    windows: WindowOptions = WindowOptions(),
                    stop: Optional[StopCondition] = None,
                    stopped_after: Optional[Chunk] = None) -> Iterator[Chunk]:
    """
    Plan ``problem`` window by window; yield each window's committed :class:`Chunk`.

    The windows follow the problem's grid (:func:`.planner.problem_grid`). With
    ``stopped_after`` (a chunk of an earlier call on the same problem and options), the
    motion runs that chunk's window to its end at rest instead: the first chunk is that
    stop (the rest of its window), and the windows go on from rest there (a consumer that
    could not use the chunks after it in time). Raises :class:`WindowFailed` when a window
    has no plan (the chunks before it stand), ValueError for invalid input,
    PlanningStopped as :func:`.planner.plan` does.
    """
    started = time.perf_counter()  # the grid counts in the first window's planning time
    windows.validate()
    grid = problem_grid(problem, options, MAX_PATH_POINTS)
    count = grid.size
    start, first, t0, index = problem.start, 0, 0.0, 0
    reference: Optional[np.ndarray] = None
    previous: Optional[Chunk] = None  # the window before: it stops, should this one fail
    if stopped_after is not None:
        stop_chunk = _stop_chunk(problem, stopped_after, stopped_after.index + 1,
                                 options.sample_rate)
        stop_chunk.planning_time = time.perf_counter() - started
        yield stop_chunk
        started = time.perf_counter()
        start, first, t0, index = _after_stop(stop_chunk)
    moving = 0  # windows since the motion (re)started: each doubles, from first_points
    while True:
        last = _window_end(first, _window_size(windows, count, moving), count)
        if previous is not None:  # past the window before by its overlap (see the module)
            last = min(max(last, 2 * previous.last - previous.commit), count - 1)
        while True:
            try:
                result = plan_window(problem, options, grid, first, last, start, reference,
                                     stop, index, start_time=t0)
            except WindowFailed:
                if previous is None:
                    raise
                # no plan from the moving state: the window before stops at its end, as
                # planned, and the next one starts there from rest
                stop_chunk = _stop_chunk(problem, previous, index, options.sample_rate)
                stop_chunk.planning_time = time.perf_counter() - started  # the window failed
                yield stop_chunk
                started = time.perf_counter()
                start, first, t0, index = _after_stop(stop_chunk)
                reference, previous, moving = None, None, 0
                last = _window_end(first, _window_size(windows, count, moving), count)
                continue
            commit = count - 1 if last == count - 1 else _commit_point(
                problem, grid, first, last, result, windows)
            if commit is not None:
                break
            last = min(first + 2 * (last - first), count - 1)  # too short for its stop
        final = commit == count - 1
        timeline = result.timeline
        if not final:
            commit, t_commit, handed = _handover(problem, result, grid, first, commit)
        else:
            t_commit = timeline.duration
        chunk = committed_chunk(problem, result, options.sample_rate, index, first, commit,
                                last, t0, t_commit, final)
        chunk.planning_time = time.perf_counter() - started
        if not final:
            start, previous = handed, chunk
            reference = reference_after(result, grid[commit:last + 1])
        yield chunk
        if final:
            return
        started = time.perf_counter()
        first, t0, index, moving = commit, t0 + t_commit, index + 1, moving + 1


def _window_size(windows: WindowOptions, count: int, moving: int) -> int:
    """Return the grid points of the window ``moving`` windows after the motion (re)started."""
    if windows.window_points == 0:
        return count
    return min(windows.window_points, windows.first_points << min(moving, 30))


def _after_stop(stop_chunk: Chunk) -> tuple[BoundaryState, int, float, int]:
    """Return where the windows go on after a stop: rest, grid point, time, chunk index."""
    return (BoundaryState(), stop_chunk.last, stop_chunk.start_time + stop_chunk.commit_time,
            stop_chunk.index + 1)


def _window_end(first: int, size: int, count: int) -> int:
    """Return the last grid point of a window of ``size`` from ``first``; no short last one."""
    last = min(first + size - 1, count - 1)
    return count - 1 if count - 1 - last < size // 4 else last


def _stop_chunk(problem: PlanningProblem, before: Chunk, index: int, rate: float) -> Chunk:
    """Return the rest of the window of ``before``, from its commit to its end at rest."""
    return committed_chunk(problem, before.result, rate, index, before.commit, before.last,
                           before.last, before.start_time, before.result.timeline.duration,
                           False, begin=before.commit_time, stop=True)


def committed_chunk(problem: PlanningProblem, result: PlanResult, rate: float, index: int,
                    first: int, commit: int, last: int, start_time: float, commit_time: float,
                    final: bool, begin: float = 0.0, stop: bool = False,
                    join: bool = False) -> Chunk:
    """
    Return the chunk of a window's plan ``result`` that the motion keeps, sampled and verified.

    Its samples are the plan's [begin, commit_time) (its end too if ``final``) on the global
    sample grid, the window starting at ``start_time`` of the motion: the plan's own samples
    where they are on that grid (:func:`plan_window`), else sampled again (a window planned
    with another start time, the worker's in :mod:`.parallel`). ``planning_time`` is left
    to the caller.
    """
    trajectory = _committed_samples(result, start_time, commit_time, rate, final, begin)
    return Chunk(index=index, first=first, commit=commit, last=last, trajectory=trajectory,
                 verification=verify(trajectory, problem.limits, problem.robot),
                 planning_time=0.0, result=result, start_time=start_time,
                 commit_time=commit_time, stop=stop, join=join)


def _handover(problem: PlanningProblem, result: PlanResult, grid: np.ndarray, first: int,
              commit: int) -> tuple[int, float, BoundaryState]:
    """
    Return (commit, its time, its state): the last node from ``commit`` back within limits.

    A plan meets its limits at the grid nodes to the solvers' tolerance (about 1e-6 of a
    limit where it rides one); the next window's start must be within the joint limits
    to half the tolerance that the planner allows a start state (LIMIT_TOLERANCE), so the
    commit steps back to the nearest node whose state is.
    """
    for node in range(commit, first, -1):
        t_node = _time_at(result.timeline, float(grid[node]))
        _, velocity, acceleration = result.state_at(t_node)
        state = BoundaryState(velocity=velocity, acceleration=acceleration)
        try:
            check_joint_states(problem.limits, state, BoundaryState(),
                               relative_tolerance=0.5 * LIMIT_TOLERANCE)
        except ValueError:
            continue
        return node, t_node, state
    raise ValueError(f'windows: no grid node from {first + 1} to {commit} has a state within '
                     'the joint limits to hand over to the next window')


def plan_window(problem: PlanningProblem, options: PlannerOptions, grid: np.ndarray,
                first: int, last: int, start: BoundaryState,
                reference: Optional[np.ndarray], stop: Optional[StopCondition],
                index: int, goal: Optional[BoundaryState] = None,
                start_time: float = 0.0) -> PlanResult:
    """
    Plan grid points [first, last] from ``start`` to ``goal``, starting at ``start_time``.

    ``goal`` None: at rest at ``last``, the problem's goal at the path's end. The result's
    path is the window's stretch of the path (its parameter is the path's). Its samples
    after the start are on the motion's sample grid (``start_time`` into the motion,
    :func:`grid_offset`): its checks and refinement see the samples its chunk keeps.
    """
    count = grid.size
    stretch = Stretch(problem.path, float(grid[first]), float(grid[last]))
    known = None
    if reference is not None:
        known = np.full(last - first + 1, np.nan)
        known[:min(reference.size, known.size)] = reference[:known.size]
    if goal is None:
        goal = problem.goal if last == count - 1 else BoundaryState()
    window = replace(problem, path=stretch, start=start, goal=goal,
                     grid=grid[first:last + 1], grid_points=last - first + 1,
                     reference=known)
    offset = grid_offset(start_time, options.sample_rate)
    result = plan(window, replace(options, grid_points=None, sample_offset=offset), stop)
    if not result.feasible:
        raise WindowFailed(index, first, last, result)
    return result


def _commit_point(problem: PlanningProblem, grid: np.ndarray, first: int, last: int,
                  result: PlanResult, windows: WindowOptions) -> Optional[int]:
    """
    Return where a window's kept part ends, from its own plan; None if it is too short.

    The commit c is the last grid point such that the arc from c to the window's end is at
    least ``safety`` times the distance needed to stop from the fastest speed the plan has
    there (:func:`stopping_distance`): the stop at the end then does not reach back before
    c. With no such c in the window's first three quarters the window is too short for its
    own stop (it is widened). Of those c, the last one where the plan does not slow down
    (s-ddot >= 0 and db/ds >= 0 on its interval) is taken, where it keeps at least a
    fourth of the window (the window population: 20 stops -> 3). Without acceleration
    limits, or without the profile at the grid points, the overlap is a fourth of the
    window.
    """
    span = last - first
    least = max(int(np.ceil(windows.min_overlap * span)), 1)
    if windows.overlap_points is not None:
        overlap = max(windows.overlap_points, least)
        return last - overlap if 4 * overlap <= 3 * span else None
    points = grid[first:last + 1]
    nodes, profile = _profile_nodes(result, points), result.profile
    if nodes is None or stopping_distance(problem.limits, 0.0) is None:
        return last - max(span // 4, least)
    geometry = problem.path.evaluate(points)
    q, dq = problem.limits.feed(geometry.q), problem.limits.feed(geometry.dq)
    norm = np.linalg.norm(dq, axis=1)
    speed = np.sqrt(np.maximum(np.asarray(profile.a)[nodes], 0.0)) * norm
    fastest = np.maximum.accumulate(speed[::-1])[::-1]  # over [c, last]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    moving = norm > 0.0
    direction = dq[moving] / norm[moving, None] if np.any(moving) else None
    needed = windows.safety * stopping_distance(problem.limits, fastest, direction)
    candidate = (arc[-1] - arc >= needed) & (np.arange(span + 1) <= span - least)
    valid = np.flatnonzero(candidate)
    if not valid.size or 4 * (span - int(valid[-1])) > 3 * span:
        return None
    at = np.minimum(nodes, profile.b.size - 1)  # s-ddot and its slope on the node's interval
    slowing = (np.asarray(profile.b)[at] < 0.0) | (np.asarray(profile.c)[at] < 0.0)
    steady = np.flatnonzero(candidate & ~slowing)
    if steady.size and 4 * (span - int(steady[-1])) <= 3 * span:
        return first + int(steady[-1])
    return first + int(valid[-1])


def _time_at(timeline: Timeline, s: float) -> float:
    """
    Return the time at which ``timeline`` reaches ``s`` (s increases in t).

    A search in 64 parts per step: 7 evaluations of the timeline to 1e-12 instead of the
    40 of a bisection (the handover was 5 % of a mould window's plan).
    """
    low, high = 0.0, timeline.duration
    for _ in range(20):
        times = np.linspace(low, high, 65)
        reached = np.flatnonzero(timeline.parameter(times) >= s)
        k = int(reached[0]) if reached.size else 64
        low, high = times[max(k - 1, 0)], times[k]
        if high - low <= 1e-12 * max(1.0, high):
            break
    return float(high)


def grid_offset(start_time: float, rate: float) -> float:
    """Return when the motion's first sample at or after ``start_time`` is, from there."""
    period = 1.0 / rate
    return max(float(np.ceil(start_time * rate - 1e-9) * period - start_time), 0.0)


def _committed_samples(result: PlanResult, t0: float, duration: float, rate: float,
                       final: bool, begin: float) -> SampledTrajectory:
    """Return [begin, duration) of a window (its end too if ``final``) on the global grid."""
    period = 1.0 / rate
    offset = grid_offset(t0 + begin, rate) + begin
    local = offset + np.arange(int(np.ceil((duration - offset) * rate)) + 1) * period
    local = local[(local >= begin - 1e-12) & (local < duration - 1e-9)]
    if final:
        local = np.concatenate([local, [duration]]) if local.size else sample_times(
            duration, rate)
    local = np.clip(local, 0.0, duration)
    own = result.trajectory  # None where the worker of :mod:`.parallel` dropped it
    first = int(np.searchsorted(own.t, local[0] - 1e-9)) if own and local.size else 0
    if own and first + local.size <= len(own) and np.allclose(
            own.t[first:first + local.size], local, rtol=0.0, atol=1e-9):
        samples = own.part(first, first + local.size)
    else:
        samples = sample_at(result.timeline, result.path, local, at_end=final)
    return replace(samples, t=samples.t + t0)


def _profile_nodes(result: PlanResult, s: np.ndarray) -> Optional[np.ndarray]:
    """Return the indices of the grid points ``s`` in the plan's profile (None if unknown)."""
    profile = result.profile
    if profile is None:
        return None
    index = np.searchsorted(profile.s, s)
    index = np.clip(index, 0, profile.s.size - 1)
    if not np.allclose(profile.s[index], s, rtol=0.0, atol=1e-12 * max(1.0, abs(s[-1]))):
        return None
    return index


def reference_after(result: PlanResult, overlap: np.ndarray) -> Optional[np.ndarray]:
    """Return what the next window linearises at: the plan's a on its overlap's first share."""
    reference = _profile_at(result, overlap)
    if reference is None:
        return None
    return reference[:max(2, int(np.ceil(REFERENCE_SHARE * reference.size)))]


def _profile_at(result: PlanResult, s: np.ndarray) -> Optional[np.ndarray]:
    """Return the plan's a = s-dot^2 at the grid points ``s`` of its grid (None if unknown)."""
    nodes = _profile_nodes(result, s)
    return None if nodes is None else np.asarray(result.profile.a)[nodes]
