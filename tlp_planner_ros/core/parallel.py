"""
A long path on two processes: each plans one part, and a joining window links them.

Windows depend on each other (a window starts from the state the one before committed),
so one path's windows run one after another. Two parts of the path do not, once the state
where they meet is known: the second part is planned in a worker process from rest at its
first grid point m, while this process plans the windows of the first part
(:func:`.windows.plan_in_windows`) and yields their chunks as they come.

1. The worker plans the grid points [m, end] window by window from rest and spools each
   chunk's plan (without its samples) to a file that this process reads.
2. Here, once a chunk commits at c >= m - window_points / 2, a **joining window** is
   planned on [c, n]: from the exact state committed at c to the worker's exact state at
   one of its commit points n >= max(m, c) + window_points / 4, past the stretch where its
   start from rest acts (a moving goal: ILM plans it as it plans moving starts), and not
   the end of a stop (a stop of the worker before n is planned through). Its whole plan is
   kept.
3. The worker's chunks after n follow, shifted in time by the joining window's end minus
   the worker's time at n, and sampled again on the global sample grid (multiples of
   1 / rate from the motion's start) and verified here.

Position, velocity and acceleration are continuous at both ends of the joining window, as
between windows. When the joining window has no plan, or the worker fails before it
(:class:`WorkerFailed`), this process plans on from c window by window: the plan is then the
one-process plan, later.
The samples, the file written from them and the memory per process are as in one process.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import multiprocessing
import os
import pickle
import queue
import tempfile
import time
from typing import Any, Iterator, Optional

import numpy as np

from .paths.base import Stretch
from .planner import PlannerOptions, PlanResult, problem_grid
from .problem import BoundaryState, PlanningProblem
from .windows import (Chunk, committed_chunk, MAX_PATH_POINTS, plan_in_windows, plan_window,
                      reference_after, WindowFailed, WindowOptions)

#: Paths with fewer grid points plan in one process: starting the worker (a new
#: interpreter and its imports) takes about a second.
PARALLEL_MIN_POINTS = 20_000

#: How long to wait for the worker's next message before checking it is still alive [s].
POLL = 1.0


class WorkerFailed(RuntimeError):
    """The worker process raised an error (named in the message) or ended early."""


@dataclass
class _Sent:
    """A worker's chunk as it crosses to this process: its plan, without its samples."""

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
    window's own samples, ``result.trajectory`` None; the joining window's chunk has
    ``join`` set). A chunk's ``planning_time`` is the wall time since the chunk before: their
    sum is the whole planning's wall time. A path shorter than :data:`PARALLEL_MIN_POINTS`
    or in one window plans in this process only, as does one whose problem cannot go to
    another process (a robot model). Raises as :func:`.windows.plan_in_windows` does.
    """
    clock = _Clock()
    windows.validate()
    grid = problem_grid(problem, options, MAX_PATH_POINTS)
    if windows.window_points == 0 or grid.size < PARALLEL_MIN_POINTS:
        yield from plan_in_windows(problem, options, windows)
        return
    problem = replace(problem, grid=grid, grid_points=grid.size)  # the grid, once
    options = replace(options, grid_points=None)
    split = grid.size // 2  # the 100-line mould: 9.7 s; at 0.44 of it 11.5 s, at 0.38 12.9 s
    part = replace(problem, path=Stretch(problem.path, float(grid[split]), float(grid[-1])),
                   start=BoundaryState(), grid=grid[split:], grid_points=grid.size - split)
    received = _Receiver((part, options, windows, split), problem.path)
    try:
        for chunk in _joined(problem, options, windows, grid, split, received):
            clock.stamp(chunk)
            yield chunk
            clock.resume()
    finally:
        received.stop()


def _joined(problem: PlanningProblem, options: PlannerOptions, windows: WindowOptions,
            grid: np.ndarray, split: int, received: '_Receiver') -> Iterator[Chunk]:
    """Yield the first part's chunks, the joining window, then the worker's chunks."""
    own = plan_in_windows(problem, options, windows)
    before = None
    for chunk in own:
        yield chunk
        if chunk.final:
            return
        received.start()  # after the first chunk: its imports would delay it (0.13 -> 0.21 s)
        if chunk.commit >= split - windows.window_points // 2:
            before = chunk
            break
    join = _join(problem, options, windows, grid, split, before, received)
    if join is None:  # no joining window: on from ``before`` in this process
        received.stop()
        yield from own
        return
    own.close()
    chunk, target = join
    yield chunk
    delta = chunk.start_time + chunk.commit_time - (target.start_time + target.commit_time)
    index, previous = chunk.index + 1, target
    while True:
        item = received.receive()
        if item is None:
            return
        begin = previous.commit_time if item.stop else 0.0
        chunk = committed_chunk(problem, item.result, options.sample_rate, index, item.first,
                                item.commit, item.last, item.start_time + delta,
                                item.commit_time, item.commit == item.last and not item.stop,
                                begin=begin, stop=item.stop)
        yield chunk
        if chunk.final:
            return
        index, previous = index + 1, item


def _join(problem: PlanningProblem, options: PlannerOptions, windows: WindowOptions,
          grid: np.ndarray, split: int, before: Chunk, received: '_Receiver'
          ) -> Optional[tuple[Chunk, _Sent]]:
    """Return the joining window's chunk and the worker's chunk it ends at, or None."""
    reach = max(split, before.commit) + windows.window_points // 4
    try:
        while True:
            target = received.receive()
            if target is None or target.commit - before.commit > 2 * windows.window_points:
                return None  # the worker's part is one window, or no commit near enough
            if target.commit >= reach and not target.stop:
                break  # (a stop of the worker before it is planned through by the join)
    except (WindowFailed, WorkerFailed):
        return None
    first, last = before.commit, target.commit
    start_time = before.start_time + before.commit_time
    _, velocity, acceleration = before.result.state_at(before.commit_time)
    start = BoundaryState(velocity=velocity, acceleration=acceleration)
    _, velocity, acceleration = target.result.state_at(target.commit_time)
    goal = BoundaryState(velocity=velocity, acceleration=acceleration)
    # as the window after ``before`` would linearise (at nothing after a stop)
    reference = None if before.stop else reference_after(before.result,
                                                         grid[first:before.last + 1])
    try:
        result = plan_window(problem, options, grid, first, last, start, reference, None,
                             before.index + 1, goal=goal, start_time=start_time)
    except WindowFailed:
        return None
    chunk = committed_chunk(problem, result, options.sample_rate, before.index + 1, first,
                            last, last, start_time, result.timeline.duration, False,
                            join=True)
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
    """
    The worker process and what it sends, in order; raises what the worker raised.

    The worker runs ahead of this process by up to half the path, so its chunks' plans
    (about 0.8 MB per window of 2 000 points, mostly the oscillation removal's arc-length
    table) go to a spool file, not to memory: the queue carries each record's kind and
    size. The file is removed when the plan ends (the three-hour mould: about 0.2 GB).
    """

    def __init__(self, work: tuple, path: Any) -> None:
        """Keep the worker's ``work`` (its part, options, windows, first grid point)."""
        self.work = work
        self.path = path  # the whole path, whose stretches the chunks' plans are on
        self.worker: Optional[Any] = None
        self.inbox: Optional[Any] = None
        self.messages: Optional[Any] = None
        self.spool: Optional[Any] = None
        self.started = False
        self.ended = False

    def start(self) -> None:
        """
        Start the worker, once; none if its work cannot be pickled (a robot model).

        Its work goes through a queue (the queue's thread writes it): written to the pipe at
        start it would wait for the new interpreter's imports (1.6 s).
        """
        if self.started:
            return
        self.started = True
        try:
            sent = pickle.dumps(self.work)
        except (TypeError, AttributeError, pickle.PicklingError):
            self.ended = True
            return
        with tempfile.NamedTemporaryFile(prefix='tlp-part-', suffix='.spool',
                                         delete=False) as handle:
            path = handle.name
        self.spool = open(path, 'rb')
        context = multiprocessing.get_context('spawn')  # no fork: the planner has threads
        self.inbox, self.messages = context.Queue(), context.Queue()
        self.inbox.put((sent, path))
        self.worker = context.Process(target=_work, args=(self.inbox, self.messages),
                                      daemon=True, name='tlp-part-2')
        self.worker.start()

    def receive(self) -> Optional[_Sent]:
        """Return the worker's next chunk, None after its last one (or with no worker)."""
        if self.ended or self.worker is None:
            return None
        while True:
            try:
                kind, size = self.messages.get(timeout=POLL)
                break
            except queue.Empty:
                if not self.worker.is_alive():
                    raise WorkerFailed(f'parallel: the worker process ended (exit code '
                                       f'{self.worker.exitcode}) before its part was planned')
        body = pickle.loads(self.spool.read(size)) if size else None
        if kind == 'chunk':
            part, split = self.work[0], self.work[3]
            body.result.path = Stretch(self.path, float(part.grid[body.first - split]),
                                       float(part.grid[body.last - split]))
            return body
        self.ended = True
        if kind == 'failed':
            index, first, last, result = body
            raise WindowFailed(index, first, last, result)
        if kind == 'error':
            raise WorkerFailed(f'parallel: the worker process failed: {body}')
        return None

    def stop(self) -> None:
        """End the worker (its part is not needed, or the plan ends); remove the spool."""
        self.ended = True
        if self.worker is not None:
            if self.worker.is_alive():
                self.worker.terminate()
            self.worker.join()
        for channel in (self.inbox, self.messages):
            if channel is not None:
                channel.close()
                channel.cancel_join_thread()
        self.inbox = self.messages = None
        if self.spool is not None:
            self.spool.close()
            try:
                os.unlink(self.spool.name)
            except FileNotFoundError:
                pass
            self.spool = None


def _work(inbox: Any, messages: Any) -> None:
    """Plan the worker's part window by window; spool each chunk (grid points of the path)."""
    sent, path = inbox.get()
    with open(path, 'ab') as spool:
        def send(kind: str, body: Any) -> None:
            data = b'' if body is None else pickle.dumps(body)
            spool.write(data)
            spool.flush()
            messages.put((kind, len(data)))

        try:
            part, options, windows, split = pickle.loads(sent)
            for chunk in plan_in_windows(part, options, windows):
                send('chunk', _Sent(
                    first=chunk.first + split, commit=chunk.commit + split,
                    last=chunk.last + split, start_time=chunk.start_time,
                    commit_time=chunk.commit_time, stop=chunk.stop,
                    result=_light(chunk.result)))
            send('end', None)
        except WindowFailed as error:
            send('failed', (error.index, error.first + split, error.last + split,
                            _light(error.result)))
        except Exception as error:  # noqa: B902 (sent on, raised in the planning process)
            send('error', f'{type(error).__name__}: {error}')


def _light(result: PlanResult) -> PlanResult:
    """Return ``result`` without what need not cross: its samples, solves and path."""
    return replace(result, trajectory=None, solves=[], path=None)
