"""
Long paths window by window: memory bounded by the window, samples as they are produced.

A path too long to plan in one piece (a mould finishing pass: a million grid points, hours
of motion) is planned as consecutive, overlapping windows of grid points, each by the
whole pipeline (:func:`.planner.plan`: the same three programs, the same checks):

1. Window k spans grid points [i, j]; it starts from the state window k - 1 committed at
   grid point i, a moving state (ILM is what makes it plannable), and ends at rest at j:
   a state from which the stop is feasible by construction, so window k + 1 always has a
   feasible candidate, the rest of window k.
2. Only the part of window k up to its commit point c < j is kept; [c, j] is the overlap,
   planned again by window k + 1, which linearises there at window k's own profile
   (``PlanningProblem.reference``). The overlap is at least :attr:`WindowOptions.safety`
   times the arc length needed to stop from the path's top speed with the smallest axis
   acceleration and jerk (:func:`stopping_distance`), so the end at rest does not reach
   back into the committed part.
3. The committed part is sampled on the global sample grid (multiples of 1 / rate from
   the motion's start) and verified; its :class:`Chunk` goes to the caller, and nothing
   of the window stays. Position, velocity and acceleration are continuous across windows
   (window k + 1 starts at window k's exact state at the commit point); the jerk may step
   there, within its limits on both sides.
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
from .stopping import StopCondition
from .timing.profile import sample_times
from .timing.timeline import sample_at, Timeline
from .timing.trajectory import SampledTrajectory
from .validation import number, whole
from .verify import merged, Verification, verify


@dataclass(frozen=True)
class WindowOptions:
    """
    How a long path is cut into windows.

    ``window_points``: grid points per window (0: the whole path in one window). A window
    is widened to three times its overlap where the overlap needs more.
    ``overlap_points``: grid points of the overlap; None: from the limits, the grid points
    covering ``safety`` times :func:`stopping_distance` of path (arc length), at least
    ``min_overlap`` of the window (all of a window's fourth without acceleration limits).
    """

    window_points: int = 2000
    overlap_points: Optional[int] = None
    safety: float = 2.0
    min_overlap: float = 0.05

    def validate(self) -> None:
        """Raise ValueError naming the first invalid option."""
        whole('window_points', self.window_points, 0)
        if self.window_points and self.window_points < 16:
            raise ValueError(f'window_points: expected 0 or at least 16, got '
                             f'{self.window_points}')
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
    window, overlap included), for callers that need its details; a consumer that only
    streams samples drops it.
    """

    index: int
    first: int
    commit: int
    last: int
    trajectory: SampledTrajectory
    verification: Verification
    planning_time: float
    result: PlanResult

    @property
    def final(self) -> bool:
        """Return True for the last window (it commits to its end)."""
        return self.commit == self.last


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


def stopping_distance(limits: Limits) -> Optional[float]:
    """
    Return the arc length needed to stop from the top speed, or None without the limits.

    The top speed is the feedrate limit, else the norm of the axis velocity limits; the
    deceleration and its jerk are the smallest axis limits (along any direction the
    tangential limit is at least the smallest axis one): v^2 / (2 A) + v A / (2 J). With
    ``Limits.feedrate_axes`` all of it is on those axes, and so is the arc length.
    """
    velocity = limits.feed_limits('velocity')
    acceleration = limits.feed_limits('acceleration')
    if acceleration is None or (velocity is None and limits.feedrate is None):
        return None
    top = limits.feedrate if limits.feedrate is not None else float(
        np.linalg.norm(np.maximum(velocity[0], -velocity[1])))
    decelerate = float(np.min(np.minimum(acceleration[0], -acceleration[1])))
    jerk = limits.feed_limits('jerk')
    distance = top * top / (2.0 * decelerate)
    if jerk is not None:
        distance += top * decelerate / (2.0 * float(np.min(np.minimum(jerk[0], -jerk[1]))))
    return distance


def plan_in_windows(problem: PlanningProblem, options: PlannerOptions = PlannerOptions(),
                    windows: WindowOptions = WindowOptions(),
                    stop: Optional[StopCondition] = None) -> Iterator[Chunk]:
    """
    Plan ``problem`` window by window; yield each window's committed :class:`Chunk`.

    The windows follow the problem's grid (:func:`.planner.problem_grid`). Raises
    :class:`WindowFailed` when a window has no plan (the chunks before it stand),
    ValueError for invalid input, PlanningStopped as :func:`.planner.plan` does.
    """
    windows.validate()
    grid = problem_grid(problem, options)
    count = grid.size
    size = count if windows.window_points == 0 else windows.window_points
    rest = BoundaryState()
    start, first, t0, index = problem.start, 0, 0.0, 0
    reference: Optional[np.ndarray] = None
    distance = stopping_distance(problem.limits)
    while True:
        started = time.perf_counter()
        last = min(first + size - 1, count - 1)
        final = last == count - 1
        commit = last
        if not final:
            commit, last = _commit_point(problem, grid, first, last, size, windows,
                                         distance, count)
            final = last == count - 1 and commit == last
        stretch = Stretch(problem.path, float(grid[first]), float(grid[last]))
        known = None
        if reference is not None:
            known = np.full(last - first + 1, np.nan)
            known[:reference.size] = reference[:known.size]
        window = replace(problem, path=stretch, start=start,
                         goal=problem.goal if last == count - 1 else rest,
                         grid=grid[first:last + 1], grid_points=last - first + 1,
                         reference=known)
        result = plan(window, replace(options, grid_points=None), stop)
        if not result.feasible:
            raise WindowFailed(index, first, last, result)
        timeline = result.timeline
        t_commit = timeline.duration if final else _time_at(timeline, float(grid[commit]))
        trajectory = _committed_samples(timeline, stretch, t0, t_commit, options.sample_rate,
                                        final)
        chunk = Chunk(index=index, first=first, commit=commit, last=last,
                      trajectory=trajectory,
                      verification=verify(trajectory, problem.limits, problem.robot),
                      planning_time=time.perf_counter() - started, result=result)
        if not final:
            start = _state_at(timeline, stretch, t_commit)
            reference = _profile_at(result, grid[commit:last + 1])
        yield chunk
        if final:
            return
        first, t0, index = commit, t0 + t_commit, index + 1


def _commit_point(problem: PlanningProblem, grid: np.ndarray, first: int, last: int,
                  size: int, windows: WindowOptions, distance: Optional[float],
                  count: int) -> tuple[int, int]:
    """
    Return (commit, last) of a window: its overlap covers the stopping distance.

    Without a distance (no acceleration limits) the overlap is a fourth of the window. A
    window whose overlap would be more than a third of it is widened; a window that would
    leave less than its overlap to the path's end takes the rest of the path instead.
    """
    span = last - first
    if windows.overlap_points is not None:
        overlap = windows.overlap_points
    elif distance is None:
        overlap = span // 4
    else:
        overlap = _points_covering(problem, grid, last, windows.safety * distance, first)
    overlap = max(overlap, int(np.ceil(windows.min_overlap * span)), 1)
    if 3 * overlap > span:
        last = min(first + 3 * overlap, count - 1)
    if count - 1 - last < overlap:
        return count - 1, count - 1
    return last - overlap, last


def _points_covering(problem: PlanningProblem, grid: np.ndarray, last: int, length: float,
                     first: int) -> int:
    """Return how many grid points back from ``last`` cover ``length`` of arc (axis norm)."""
    low = first
    while True:
        q = problem.limits.feed(problem.path.evaluate(grid[low:last + 1]).q)
        arc = np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1)[::-1])
        reached = np.flatnonzero(arc >= length)
        if reached.size:
            return int(reached[0]) + 1
        if low == 0:
            return last
        low = max(0, low - (last - low))


def _time_at(timeline: Timeline, s: float) -> float:
    """Return the time at which ``timeline`` reaches ``s`` (bisection; s increases in t)."""
    low, high = 0.0, timeline.duration
    for _ in range(100):
        middle = 0.5 * (low + high)
        if timeline.state(np.array([middle]))[0][0] < s:
            low = middle
        else:
            high = middle
        if high - low <= 1e-12 * max(1.0, high):
            break
    return high


def _committed_samples(timeline: Timeline, stretch: Stretch, t0: float, duration: float,
                       rate: float, final: bool) -> SampledTrajectory:
    """Sample [0, duration) of a window (its end too if ``final``) on the global grid."""
    period = 1.0 / rate
    first = int(np.ceil(t0 * rate - 1e-9))
    local = first * period - t0 + np.arange(int(np.ceil((t0 + duration) * rate)) - first + 1) \
        * period
    local = local[(local >= -1e-12) & (local < duration - 1e-9)]
    if final:
        local = np.concatenate([local, [duration]]) if local.size else sample_times(
            duration, rate)
    local = np.clip(local, 0.0, duration)
    samples = sample_at(timeline, stretch, local, at_end=final)
    return replace(samples, t=samples.t + t0)


def _state_at(timeline: Timeline, stretch: Stretch, t: float) -> BoundaryState:
    """Return the joint velocity and acceleration of the motion at time ``t``."""
    s, sd, sdd, _ = timeline.state(np.array([t]))
    geometry = stretch.evaluate(np.clip(s, *stretch.domain))
    velocity = geometry.dq[0] * sd[0]
    acceleration = geometry.ddq[0] * sd[0] ** 2 + geometry.dq[0] * sdd[0]
    return BoundaryState(velocity=velocity, acceleration=acceleration)


def _profile_at(result: PlanResult, s: np.ndarray) -> Optional[np.ndarray]:
    """Return the plan's a = s-dot^2 at the grid points ``s`` of its grid (None if unknown)."""
    profile = result.profile
    if profile is None:
        return None
    index = np.searchsorted(profile.s, s)
    index = np.clip(index, 0, profile.s.size - 1)
    if not np.allclose(profile.s[index], s, rtol=0.0, atol=1e-12 * max(1.0, abs(s[-1]))):
        return None
    return np.asarray(profile.a)[index]
