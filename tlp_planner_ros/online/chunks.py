"""
Long joint paths for the node: planned window by window, published chunk by chunk.

ROS-free; times are integers in nanoseconds of the node's clock. A joint path with many
waypoints is planned by :func:`.core.windows.plan_in_windows`; the node publishes each
window's plan as it comes (:func:`chunk_plan`):

- chunk 0 starts where the arm is, as any idle plan;
- chunk k + 1 is spliced onto chunk k at chunk k's commit point, exactly as a replan is
  spliced onto the motion in force (:func:`.replanning.continued`: the old points up to the
  splice, then the new plan), and the step there is checked the same way;
- each chunk is its window's whole plan, overlap included, so it ends at rest: if no next
  chunk comes (a newer request, a failure, a chunk late for its splice), the arm stops
  there, on the path.

A chunk goes out ``ahead_ns`` before its splice instant (:func:`publish_at`), not as soon
as it is planned, so that each message holds one window of points. The windows are
planned in a thread of their own (:class:`WindowFeed`), one after the other, while the
caller waits to publish; the motion starts once enough of it is planned to cover the lag
that planning the rest will build (:class:`ChunkQueue`; or every window is planned, or
``ahead_windows`` are), so that a plan slower than real time delays the start instead of
leaving a chunk late for its splice.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import queue
import threading
import time
from typing import Callable, Iterator, Optional, Sequence

import numpy as np

from .requests import Planned, Settings, through_states, waypoint_labels
from .splice import Motion, SplicePoint
from ..core.constraints.torque import check_holding_torque
from ..core.paths.spline import drop_repeats
from ..core.problem import BoundaryState, PlanningProblem
from ..core.stopping import StopCondition
from ..core.windows import Chunk, WindowOptions

#: The motion starts with this much more motion planned than the rule needs [ns]: the
#: splice margin of a replan and the time to publish
START_MARGIN_NS = 100_000_000
#: A window's plan must end this long before its splice instant [ns]: the splice margin
#: of a replan and the time to publish (:class:`WindowFeed`)
DUE_MARGIN_NS = 20_000_000


@dataclass(frozen=True)
class ChunkOptions:
    """
    When the node publishes a joint path in chunks, and how.

    A path with more than ``min_waypoints`` waypoints (0: never) is planned in ``windows``
    on at least ``points_per_waypoint`` grid points per waypoint; a chunk is published
    ``ahead_ns`` before its splice instant. At most ``ahead_windows`` windows wait to be
    published, and as many more planned by the :class:`WindowFeed`; the motion starts once
    the motion planned covers what planning will lag behind, times ``start_margin`` (see
    :class:`ChunkQueue`).
    """

    min_waypoints: int = 500
    points_per_waypoint: int = 2
    windows: WindowOptions = WindowOptions()
    ahead_ns: int = 1_000_000_000
    ahead_windows: int = 8
    start_margin: float = 1.25

    def applies(self, waypoints: int) -> bool:
        """Return True when a path of ``waypoints`` waypoints is published in chunks."""
        return 0 < self.min_waypoints < waypoints


def long_path_problem(robot, waypoints: np.ndarray, goal: BoundaryState, settings: Settings,
                      options: ChunkOptions, labels: Optional[Sequence[str]] = None
                      ) -> tuple[PlanningProblem, np.ndarray, list[str]]:
    """
    Return the problem of a long path from rest at ``waypoints[0]``, its waypoints, notes.

    As :func:`.requests.plan_waypoints` builds it (repeats dropped, a quintic spline, every
    waypoint checked for its holding torque), on the larger of the settings' grid and
    ``points_per_waypoint`` per waypoint.
    """
    notes: list[str] = []
    names = waypoint_labels(labels, len(waypoints))
    points, repeated = drop_repeats(waypoints)
    if repeated:
        notes.append(f'removed {len(repeated)} repeated waypoint(s), each equal to the one '
                     'before it')
    path = through_states(points, BoundaryState(), goal, notes)
    check_holding_torque(robot, settings.limits, waypoints, names, settings.torque_source)
    count = max(settings.grid_points, options.points_per_waypoint * len(points))
    grid = path.default_grid(count)
    problem = PlanningProblem(path=path, limits=settings.limits, robot=robot, goal=goal,
                              grid=grid, grid_points=int(grid.size), name='long path')
    return problem, points, notes


def next_splice(motion: Motion, chunk: Chunk) -> SplicePoint:
    """
    Return where the chunk after ``chunk`` starts: ``chunk``'s commit point on the motion.

    ``chunk`` must be the last segment of ``motion`` (the chunk published last).
    """
    segment = motion.segments[-1]
    t_ns = segment.start_ns + int(round(chunk.commit_time * 1e9))
    q, qd, qdd = segment.result.state_at(chunk.commit_time)
    s = float(segment.result.timeline.parameter(np.array([chunk.commit_time]))[0])
    node = int(np.argmin(np.abs(np.asarray(segment.grid) - s)))
    return SplicePoint(t_ns=t_ns, segment=segment, segment_index=len(motion.segments) - 1,
                       node=node, s=s, q=q[0], qd=qd[0], qdd=qdd[0])


def chunk_plan(chunk: Chunk, waypoints: np.ndarray, splice: Optional[SplicePoint]) -> Planned:
    """Return ``chunk``'s window plan as a :class:`Planned` to publish, spliced at ``splice``."""
    result = chunk.result
    grid = result.grid if result.grid is not None else np.asarray(result.profile.s)
    return Planned(result=result, grid=grid, waypoints=waypoints, splice=splice,
                   total_time=chunk.planning_time)


def publish_at(splice: SplicePoint, options: ChunkOptions) -> int:
    """Return the clock time at which the chunk starting at ``splice`` is published."""
    return splice.t_ns - options.ahead_ns


@dataclass
class ChunkQueue:
    """
    The windows planned and not yet published, and when the motion starts.

    Before the motion starts, windows are taken until the motion they commit, B, covers
    the lag that planning the rest will build: with r the planning time per second of
    motion so far and M the motion still to plan (the motion so far per grid point, times
    the ``points_left``), chunk j is ready before its splice when
    B >= margin + (last window's planning) + max(0, r - 1) M, the last term times
    ``start_margin``, and r is measured on two windows at least: the first starts from
    rest, and its cost per second of motion says little of the rest (the 3 000-waypoint
    wave at the paper's limits: 0.95 s of planning per second there, up to 6 s in the
    windows after it, and started on the first alone 6 of its 7 chunks were late; at the
    Panda's limits 3.3 s, then 2.8 and 1.0-1.5 s). So a path that plans faster than it
    moves starts after its second window, and one that plans slower starts as early as it
    can without a stop on the way. Every window planned (the last one taken), or
    ``ahead_windows`` waiting, starts it too (:meth:`starts`).
    """

    options: ChunkOptions
    points_left: int = 0
    pending: deque = field(default_factory=deque)
    planning_time: float = 0.0
    motion_time: float = 0.0
    points_done: int = 0
    last_planning_time: float = 0.0
    windows_planned: int = 0
    finished: bool = False
    started: bool = False

    def add(self, chunk: Chunk) -> None:
        """Queue a planned window (the last one finishes the queue)."""
        self.pending.append(chunk)
        self.planning_time += chunk.planning_time
        times = chunk.trajectory.t
        self.motion_time += float(times[-1] - times[0]) if len(times) > 1 else 0.0
        self.points_done += max(chunk.commit - chunk.first, 0)
        if not chunk.stop:
            self.last_planning_time = chunk.planning_time
            self.windows_planned += 1
        self.finished = self.finished or chunk.final

    def buffer_needed(self) -> float:
        """Return the motion [s] to have planned before the motion starts (see the class)."""
        margin = START_MARGIN_NS * 1e-9 + self.last_planning_time
        if self.motion_time <= 0.0 or self.points_done <= 0:
            return margin
        rate = self.planning_time / self.motion_time
        left = max(self.points_left - self.points_done, 0)
        remaining = self.motion_time * left / self.points_done
        return margin + self.options.start_margin * max(rate - 1.0, 0.0) * remaining

    def starts(self) -> bool:
        """Return True when the motion may start with the windows queued (see the class)."""
        return (self.finished or len(self.pending) >= self.options.ahead_windows
                or (self.windows_planned >= 2 and self.motion_time >= self.buffer_needed()))

    def needs(self) -> bool:
        """Return True while the caller must wait for another window before publishing."""
        if self.finished or len(self.pending) >= self.options.ahead_windows:
            return False
        return not self.pending or not (self.started or self.starts())


class WindowFeed:
    """
    The windows of a long path, planned in a thread of their own, ahead of the arm.

    ``plan(stop)`` returns the chunk iterator (:func:`.core.windows.plan_in_windows` with
    the StopCondition ``stop``). Its thread plans one window after another and keeps up to
    ``ahead`` of them for :meth:`take`: planning goes on while the caller waits to publish
    a chunk at its instant (in one thread the next window waited behind that wait, and on
    the 3 000-waypoint wave the window after it came late). ``cancelled()`` (a newer
    request) and :meth:`close` stop the plan at its next check.

    Once the motion runs (:meth:`anchor`), the window in progress is due at its splice
    instant, the commit point of the chunk before it, less :data:`DUE_MARGIN_NS`: that is
    the deadline of its plan (``now_ns()``: the node's clock), as for a replan. A grid
    refinement that would not end before it is skipped (the plan goes out within
    ``reject_excess``, not late), and a plan still running at it stops with
    PlanningStopped (not cancelled): the chunk would be late.
    """

    def __init__(self, plan: Callable[[StopCondition], Iterator[Chunk]],
                 cancelled: Callable[[], bool], ahead: int,
                 now_ns: Callable[[], int]) -> None:
        """Start planning at once."""
        self._closed = threading.Event()
        self._ready: queue.Queue = queue.Queue(maxsize=max(int(ahead), 1))
        self._now_ns = now_ns
        self._deadline: Optional[float] = None  # of the window in progress
        self._stop = StopCondition(cancelled=lambda: self._closed.is_set() or cancelled(),
                                   due=lambda: self._deadline)
        self._anchor: Optional[tuple[float, int]] = None  # (motion time, clock ns)
        self._due: Optional[float] = None  # motion time of the splice of the window planned
        self._stopped_at = -1  # the last stop chunk's index
        self._lock = threading.Lock()
        self._chunks = plan(self._stop)
        self._thread = threading.Thread(target=self._run, name='tlp_window_feed', daemon=True)
        self._thread.start()

    def anchor(self, index: int, motion_time: float, t_ns: int) -> None:
        """
        Tell that chunk ``index`` went out and its committed part ends at ``t_ns``.

        ``motion_time`` is that end's time in the motion. An anchor from before a stop
        chunk is ignored: the arm rests at the stop for as long as it takes.
        """
        with self._lock:
            if index > self._stopped_at:
                self._anchor = (float(motion_time), int(t_ns))
                self._set_deadline()

    def _set_deadline(self) -> None:
        """Bound the plan of the window in progress by its splice instant (holding the lock)."""
        anchor, due = self._anchor, self._due
        if anchor is None or due is None:
            self._deadline = None
            return
        due_ns = anchor[1] + int(round((due - anchor[0]) * 1e9)) - DUE_MARGIN_NS
        self._deadline = time.perf_counter() + (due_ns - self._now_ns()) * 1e-9

    def _run(self) -> None:
        """Plan every window; hand on each chunk, then the end or what the plan raised."""
        try:
            for chunk in self._chunks:
                with self._lock:
                    if chunk.stop:  # the next window starts from rest: the arm waits for it
                        self._stopped_at, self._anchor, self._due = chunk.index, None, None
                    else:  # the next window is spliced where this chunk's committed part ends
                        self._due = chunk.start_time + chunk.commit_time
                    self._set_deadline()
                if not self._put((chunk, None)):
                    return
            self._put((None, None))
        except Exception as error:  # noqa: B902 - raised again in the caller's thread
            self._put((None, error))

    def _put(self, item: tuple) -> bool:
        """Wait for room for ``item``; False once closed."""
        while not self._closed.is_set():
            try:
                self._ready.put(item, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def take(self) -> Optional[Chunk]:
        """Wait for the next chunk and return it (None after the last); raise what planning did."""
        while True:
            try:
                chunk, error = self._ready.get(timeout=0.05)
            except queue.Empty:
                if not self._thread.is_alive() and self._ready.empty():
                    raise RuntimeError('the window planner ended without a result')
                continue
            if error is not None:
                raise error
            return chunk

    def close(self) -> None:
        """Stop planning: the thread ends at the plan's next check, or with room to hand on."""
        self._closed.set()
