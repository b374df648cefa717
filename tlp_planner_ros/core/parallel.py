"""
A long path on two processes: each plans one part, and a joining window links them.

Windows depend on each other (a window starts from the state the one before committed),
so one path's windows run one after another. Two parts of the path do not, once the state
where they meet is known: the second part is planned in a worker process from rest at its
first grid point m, while this process plans the windows of the first part
(:func:`.windows.plan_in_windows`) and yields their chunks as they come.

1. The worker plans the grid points [m, end] window by window from rest and sends each
   chunk's plan (without its samples) back.
2. Here, once a chunk commits at c >= m - window_points / 2, a **joining window** is
   planned on [c, n]: from the exact state committed at c to the worker's exact state at
   one of its commit points n >= max(m, c) + window_points / 4, past the stretch where its
   start from rest acts (a moving goal: ILM plans it as it plans moving starts). Its whole
   plan is kept.
3. The worker's chunks after n follow, shifted in time by the joining window's end minus
   the worker's time at n, and sampled again on the global sample grid (multiples of
   1 / rate from the motion's start) and verified here.

Position, velocity and acceleration are continuous at both ends of the joining window, as
between windows. When the joining window has no plan, or the worker fails before it, this
process plans on from c window by window: the plan is then the one-process plan, later.
The samples, the file written from them and the memory per process are as in one process.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import multiprocessing
import pickle
import queue
import time
from typing import Any, Iterator, Optional

import numpy as np

from .paths.base import Stretch
from .planner import PlannerOptions, PlanResult, problem_grid
from .problem import BoundaryState, PlanningProblem
from .verify import verify
from .windows import (_committed_samples, _plan_window, _profile_at, Chunk, MAX_PATH_POINTS,
                      plan_in_windows, REFERENCE_SHARE, WindowFailed, WindowOptions)

#: Paths with fewer grid points plan in one process: starting the worker (a new
#: interpreter and its imports) takes about a second.
PARALLEL_MIN_POINTS = 20_000

#: How long to wait for the worker's next message before checking it is still alive [s].
POLL = 1.0


@dataclass
class _Sent:
    """A worker's chunk as it crosses to this process: its plan, without its samples."""

    index: int
    first: int
    commit: int
    last: int
    start_time: float
    commit_time: float
    stop: bool
    result: PlanResult


def plan_in_parallel(problem: PlanningProblem, options: PlannerOptions = PlannerOptions(),
                     windows: WindowOptions = WindowOptions()) -> Iterator[Chunk]:
    """
    Plan ``problem`` as :func:`.windows.plan_in_windows` does, on two processes.

    Yields the same kind of chunks in order (a worker's chunk carries its plan without the
    window's own samples, ``result.trajectory`` None). A chunk's ``planning_time`` is the
    wall time since the chunk before: their sum is the whole planning's wall time. A path
    shorter than :data:`PARALLEL_MIN_POINTS`, in one window, or whose problem cannot go to
    another process (a robot model) plans in this process only. Raises as
    :func:`.windows.plan_in_windows` does.
    """
    clock = _Clock()
    windows.validate()
    sent = _sendable(problem, options, windows)
    if sent is None:
        yield from plan_in_windows(problem, options, windows)
        return
    grid = problem_grid(problem, options, MAX_PATH_POINTS)
    split = _split_point(grid.size)
    context = multiprocessing.get_context('spawn')  # no fork: the planner has threads
    inbox, messages = context.Queue(), context.Queue()
    inbox.put(sent)  # by the queue's thread: a pipe written at start would wait for the
    # worker's imports (1.6 s)
    worker = context.Process(target=_work, args=(inbox, messages), daemon=True,
                             name='tlp-part-2')
    received = _Receiver(worker, messages)
    try:
        yield from _joined(problem, options, windows, grid, split, received, clock)
    finally:
        received.stop()
        for channel in (inbox, messages):
            channel.close()
            channel.cancel_join_thread()


def two_processes(problem: PlanningProblem, options: PlannerOptions,
                  windows: WindowOptions) -> bool:
    """Return True if :func:`plan_in_parallel` plans ``problem`` on two processes."""
    return _sendable(problem, options, windows) is not None


def _sendable(problem: PlanningProblem, options: PlannerOptions, windows: WindowOptions
              ) -> Optional[bytes]:
    """Return what the worker needs, pickled; None where one process plans."""
    grid = problem_grid(problem, options, MAX_PATH_POINTS)
    if windows.window_points == 0 or grid.size < PARALLEL_MIN_POINTS:
        return None
    try:
        return pickle.dumps((problem, options, windows, _split_point(grid.size)))
    except (TypeError, AttributeError, pickle.PicklingError):
        return None


def _split_point(count: int) -> int:
    """Return the worker's first grid point: half of the grid's ``count``."""
    return count // 2  # the 100-line mould: 9.7 s; at 0.44 of it 11.5 s, at 0.38 12.9 s


def _joined(problem: PlanningProblem, options: PlannerOptions, windows: WindowOptions,
            grid: np.ndarray, split: int, received: '_Receiver', clock: '_Clock'
            ) -> Iterator[Chunk]:
    """Yield the first part's chunks, the joining window, then the worker's chunks."""
    own = plan_in_windows(problem, options, windows)
    before = None
    for chunk in own:
        clock.stamp(chunk)
        yield chunk
        clock.resume()
        if chunk.final:
            return
        received.start()  # after the first chunk: its imports would delay it (0.13 -> 0.21 s)
        if chunk.commit >= split - windows.window_points // 2:
            before = chunk
            break
    join = _join(problem, options, windows, grid, split, before, received)
    if join is None:  # no joining window: on from ``before`` in this process
        received.stop()
        for chunk in own:
            clock.stamp(chunk)
            yield chunk
            clock.resume()
        return
    own.close()
    chunk, target = join
    clock.stamp(chunk)
    yield chunk
    clock.resume()
    delta = chunk.start_time + chunk.commit_time - (target.start_time + target.commit_time)
    index, previous = chunk.index + 1, target
    while True:
        item = received.receive()
        if item is None:
            return
        begin = previous.commit_time if item.stop else 0.0
        item.result.path = Stretch(problem.path, float(grid[item.first]), float(grid[item.last]))
        final = item.commit == item.last and not item.stop
        trajectory = _committed_samples(item.result.timeline, item.result.path,
                                        item.start_time + delta, item.commit_time,
                                        options.sample_rate, final, begin=begin)
        chunk = Chunk(index=index, first=item.first, commit=item.commit, last=item.last,
                      trajectory=trajectory,
                      verification=verify(trajectory, problem.limits, problem.robot),
                      planning_time=0.0, result=item.result,
                      start_time=item.start_time + delta, commit_time=item.commit_time,
                      stop=item.stop)
        clock.stamp(chunk)
        yield chunk
        clock.resume()
        if final:
            return
        index, previous = index + 1, item


def _join(problem: PlanningProblem, options: PlannerOptions, windows: WindowOptions,
          grid: np.ndarray, split: int, before: Chunk, received: '_Receiver'
          ) -> Optional[tuple[Chunk, _Sent]]:
    """Return the joining window's chunk and the worker's chunk it ends at, or None."""
    started = time.perf_counter()
    reach = max(split, before.commit) + windows.window_points // 4
    try:
        while True:
            target = received.receive()
            if target is None or target.stop:
                return None  # the worker's part is one window, or it stopped before reach
            if target.commit >= reach:
                break
    except WindowFailed:
        return None
    first, last = before.commit, target.commit
    target.result.path = Stretch(problem.path, float(grid[target.first]),
                                 float(grid[target.last]))
    _, velocity, acceleration = before.result.state_at(before.commit_time)
    start = BoundaryState(velocity=velocity, acceleration=acceleration)
    _, velocity, acceleration = target.result.state_at(target.commit_time)
    goal = BoundaryState(velocity=velocity, acceleration=acceleration)
    reference = _profile_at(before.result, grid[first:before.last + 1])
    if reference is not None:
        reference = reference[:max(2, int(np.ceil(REFERENCE_SHARE * reference.size)))]
    try:
        result = _plan_window(problem, options, grid, first, last, start, reference, None,
                              before.index + 1, goal=goal)
    except WindowFailed:
        return None
    t0, duration = before.start_time + before.commit_time, result.timeline.duration
    trajectory = _committed_samples(result.timeline, result.path, t0, duration,
                                    options.sample_rate, False)
    chunk = Chunk(index=before.index + 1, first=first, commit=last, last=last,
                  trajectory=trajectory,
                  verification=verify(trajectory, problem.limits, problem.robot),
                  planning_time=time.perf_counter() - started, result=result, start_time=t0,
                  commit_time=duration, join=True)
    return chunk, target


class _Clock:
    """Sets each chunk's ``planning_time`` to the wall time since the chunk before."""

    def __init__(self) -> None:
        """Start at the first chunk's planning."""
        self.mark = time.perf_counter()

    def stamp(self, chunk: Chunk) -> None:
        """Set ``chunk``'s planning time: the time since the last stamp or resume."""
        now = time.perf_counter()
        chunk.planning_time = now - self.mark
        self.mark = now

    def resume(self) -> None:
        """Restart the clock when the consumer hands back control."""
        self.mark = time.perf_counter()


class _Receiver:
    """The worker's messages, in order; raises what the worker raised."""

    def __init__(self, worker: Any, messages: Any) -> None:
        """Read ``messages`` of the process ``worker``."""
        self.worker = worker
        self.messages = messages
        self.ended = False
        self.started = False

    def start(self) -> None:
        """Start the worker, once."""
        if not self.started:
            self.worker.start()
            self.started = True

    def receive(self) -> Optional[_Sent]:
        """Return the worker's next chunk, None after its last one."""
        if self.ended:
            return None
        while True:
            try:
                kind, body = self.messages.get(timeout=POLL)
                break
            except queue.Empty:
                if not self.worker.is_alive():
                    raise RuntimeError(f'parallel: the worker process ended (exit code '
                                       f'{self.worker.exitcode}) before its part was planned')
        if kind == 'chunk':
            return body
        self.ended = True
        if kind == 'end':
            return None
        if kind == 'failed':
            index, first, last, result = body
            raise WindowFailed(index, first, last, result)
        raise RuntimeError(f'parallel: the worker process failed: {body}')

    def stop(self) -> None:
        """End the worker (its part is not needed, or the plan ends)."""
        self.ended = True
        if not self.started:
            return
        if self.worker.is_alive():
            self.worker.terminate()
        self.worker.join()


def _work(inbox: Any, messages: Any) -> None:
    """Plan the grid points from ``split`` to the end from rest; send each chunk."""
    problem, options, windows, split = pickle.loads(inbox.get())
    try:
        grid = problem_grid(problem, options, MAX_PATH_POINTS)
        part = replace(problem, path=Stretch(problem.path, float(grid[split]), float(grid[-1])),
                       start=BoundaryState(), grid=grid[split:], grid_points=grid.size - split)
        for chunk in plan_in_windows(part, options, windows):
            messages.put(('chunk', _Sent(
                index=chunk.index, first=chunk.first + split, commit=chunk.commit + split,
                last=chunk.last + split, start_time=chunk.start_time,
                commit_time=chunk.commit_time, stop=chunk.stop, result=_light(chunk.result))))
        messages.put(('end', None))
    except WindowFailed as error:
        messages.put(('failed', (error.index, error.first + split, error.last + split,
                                 _light(error.result))))
    except Exception as error:  # noqa: B902 (sent on, raised in the planning process)
        messages.put(('error', f'{type(error).__name__}: {error}'))


def _light(result: PlanResult) -> PlanResult:
    """Return ``result`` without what need not cross: its samples, solves and path."""
    return replace(result, trajectory=None, solves=[], path=None)
