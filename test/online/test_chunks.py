"""When the node plans the next window of a long path and when it starts the motion."""

import time
from types import SimpleNamespace

import numpy as np
import pytest

from tlp_planner_ros.online.chunks import ChunkOptions, ChunkQueue


def _chunk(planning: float, motion: float, points: int = 100, final: bool = False):
    """Return a planned window: its planning time, the motion and grid points it commits."""
    return SimpleNamespace(planning_time=planning, commit_time=motion, stop=False, first=0,
                           commit=points, trajectory=SimpleNamespace(t=np.array([0.0, motion])),
                           final=final)


def _take(queue: ChunkQueue, planning: float, motion: float, points: int = 100) -> int:
    """Add windows of one cost while the queue needs one; return how many it took."""
    taken = 0
    while queue.needs():
        queue.add(_chunk(planning, motion, points))
        taken += 1
    return taken


def test_a_path_that_plans_faster_than_it_moves_starts_after_its_second_window():
    """Once two windows cover the next window's planning; slower ones plan ahead."""
    fast = ChunkQueue(ChunkOptions(), points_left=1000)
    assert fast.needs()
    fast.add(_chunk(0.1, 1.0))
    assert fast.needs()  # the first window, from rest, says little of the rest
    fast.add(_chunk(0.1, 1.0))
    assert not fast.needs() and fast.starts()  # publish chunk 0 now
    even = ChunkQueue(ChunkOptions(ahead_windows=3), points_left=1000)
    even.add(_chunk(1.0, 0.5))
    even.add(_chunk(1.0, 1.0))
    assert even.needs()  # 1.5 s of motion do not cover the lag of 0.33 s/s
    even.add(_chunk(1.0, 1.5))
    assert not even.needs()  # 3 s do: as fast as the motion, no lag builds
    full = ChunkQueue(ChunkOptions(ahead_windows=2), points_left=10_000)
    full.add(_chunk(5.0, 1.0))
    full.add(_chunk(5.0, 1.0))
    assert not full.needs() and full.starts()  # at most ahead_windows wait
    done = ChunkQueue(ChunkOptions(), points_left=1000)
    done.add(_chunk(5.0, 1.0, final=True))  # the last window: nothing more to wait for
    assert done.finished and not done.needs() and done.starts()


def test_a_path_that_plans_slower_than_it_moves_starts_when_no_chunk_will_be_late():
    """Planning 2 s per 1 s of motion: the start leaves every later chunk ready in time."""
    from tlp_planner_ros.online.chunks import START_MARGIN_NS
    planning, motion, points, total = 2.0, 1.0, 100, 1500
    queue = ChunkQueue(ChunkOptions(ahead_windows=100), points_left=total)
    ahead = _take(queue, planning, motion, points)
    assert 1 < ahead < total // points  # it waits, but not for the whole path
    # the motion starts now; window j after it is ready after j plans, and due at the
    # splice of the chunk before it: the motion committed so far, less the margin
    windows = total // points

    def late(start: int) -> list[int]:
        return [j for j in range(1, windows - start + 1)
                if j * planning > (start + j - 1) * motion - START_MARGIN_NS * 1e-9]

    assert late(ahead) == []
    tight = ChunkQueue(ChunkOptions(ahead_windows=100, start_margin=0.0), points_left=total)
    early = _take(tight, planning, motion, points)
    assert early < ahead and late(early)  # earlier, and late


def test_once_moving_the_caller_waits_for_a_window_only_with_none_left_to_publish():
    """After the start the queue asks for a window only when it has none to publish."""
    queue = ChunkQueue(ChunkOptions(), points_left=1000)
    queue.add(_chunk(0.2, 2.0))
    queue.started = True
    assert not queue.needs()
    queue.pending.clear()
    assert queue.needs()
    queue.finished = True
    assert not queue.needs()


def _planned(count: int, delay: float = 0.0, fail: Exception = None):
    """Return plan(stop): ``count`` chunks, each after ``delay`` s, checking ``stop``."""
    def plan(stop):
        for index in range(count):
            deadline = time.monotonic() + delay
            while time.monotonic() < deadline:
                stop.check(f'window {index}')
                time.sleep(0.005)
            yield SimpleNamespace(index=index, start_time=1.0 * index, commit_time=0.5,
                                  stop=False)
        if fail is not None:
            raise fail
    return plan


def test_the_window_feed_hands_on_every_window_in_order_then_the_end():
    """Every chunk of the iterator, in its order, then None."""
    from tlp_planner_ros.online.chunks import WindowFeed
    feed = WindowFeed(_planned(5), lambda: False, ahead=2, now_ns=time.monotonic_ns)
    taken = [feed.take() for _ in range(6)]
    assert [chunk.index for chunk in taken[:5]] == [0, 1, 2, 3, 4] and taken[5] is None
    feed.close()


def test_the_window_feed_plans_ahead_while_the_caller_waits():
    """Windows planned while nobody asks: the caller finds them ready, at most ``ahead``."""
    from tlp_planner_ros.online.chunks import WindowFeed
    feed = WindowFeed(_planned(10, delay=0.02), lambda: False, ahead=3, now_ns=time.monotonic_ns)
    time.sleep(0.5)  # 25 plans' worth: it stops at three waiting and one handed over
    started = time.monotonic()
    assert [feed.take().index for _ in range(3)] == [0, 1, 2]
    assert time.monotonic() - started < 0.1  # already planned
    assert feed._ready.qsize() <= 3
    feed.close()


def test_the_window_feed_raises_what_planning_raised_in_the_callers_thread():
    """A window with no plan (or bad input) reaches the caller as the same exception."""
    from tlp_planner_ros.online.chunks import WindowFeed
    failure = ValueError('window 2: no plan')
    feed = WindowFeed(_planned(2, fail=failure), lambda: False, ahead=1, now_ns=time.monotonic_ns)
    assert feed.take().index == 0 and feed.take().index == 1
    with pytest.raises(ValueError) as raised:
        feed.take()
    assert raised.value is failure


def test_a_newer_request_or_closing_stops_the_window_feed():
    """Cancelled: the plan in progress stops at its next check; closed: the thread ends."""
    from tlp_planner_ros.core.stopping import PlanningStopped
    from tlp_planner_ros.online.chunks import WindowFeed
    newer = []
    feed = WindowFeed(_planned(100, delay=0.05), lambda: bool(newer), ahead=1,
                      now_ns=time.monotonic_ns)
    assert feed.take().index == 0
    newer.append(1)
    with pytest.raises(PlanningStopped) as stopped:
        while True:
            feed.take()
    assert stopped.value.cancelled
    closed = WindowFeed(_planned(100, delay=0.05), lambda: False, ahead=1,
                        now_ns=time.monotonic_ns)
    closed.close()
    closed._thread.join(timeout=2.0)
    assert not closed._thread.is_alive()


def test_once_anchored_each_window_plans_against_its_splice_instant():
    """The deadline of window w: where chunk w - 1's part ends on the clock, less a margin."""
    import threading
    from tlp_planner_ros.online.chunks import DUE_MARGIN_NS, WindowFeed
    clock = [10_000_000_000]  # the node's clock [ns], frozen for the test
    seen = {}
    began, go, stale, done = (threading.Event() for _ in range(4))

    def plan(stop):
        for index in range(5):
            seen[index] = stop.end()  # when window ``index`` begins
            if index == 3:
                began.set()
                go.wait(2.0)  # the caller anchors while window 3 plans
                seen['anchored'] = stop.end()
            yield SimpleNamespace(index=index, start_time=1.0 * index, commit_time=0.5,
                                  stop=index == 4)
        seen['after stop'] = stop.end()
        stale.wait(2.0)
        seen['stale anchor'] = stop.end()
        done.set()

    feed = WindowFeed(plan, lambda: False, ahead=10, now_ns=lambda: clock[0])
    assert [feed.take().index for _ in range(3)] == [0, 1, 2]
    assert began.wait(2.0)
    assert seen[0] is None and seen[3] is None  # not anchored: the arm has not moved
    # chunk 0 went out; its part ends at motion time 0.5 s, 2 s from now on the clock
    before = time.perf_counter()
    feed.anchor(0, 0.5, clock[0] + 2_000_000_000)
    go.set()
    assert feed.take().index == 3
    # window 3 is due where chunk 2's part ends: motion time 2.5 s, 2 s after chunk 0's
    expected = before + 4.0 - DUE_MARGIN_NS * 1e-9
    assert abs(seen['anchored'] - expected) < 0.05, (seen['anchored'], expected)
    assert feed.take().stop
    feed.anchor(3, 3.5, clock[0])  # from before the stop: the arm rests there, no deadline
    stale.set()
    assert done.wait(2.0)
    assert seen['after stop'] is None and seen['stale anchor'] is None
    assert feed.take() is None
    feed.close()


def test_a_window_still_planning_at_its_splice_instant_stops_not_cancelled():
    """Its chunk would be late: the plan stops at the deadline, and the caller goes on."""
    from tlp_planner_ros.core.stopping import PlanningStopped
    from tlp_planner_ros.online.chunks import WindowFeed

    def plan(stop):
        yield SimpleNamespace(index=0, start_time=0.0, commit_time=0.1, stop=False)
        while True:  # window 1 never ends by itself
            stop.check('window 1')
            time.sleep(0.005)

    clock = time.monotonic_ns
    feed = WindowFeed(plan, lambda: False, ahead=2, now_ns=clock)
    assert feed.take().index == 0
    feed.anchor(0, 0.1, clock() + 200_000_000)  # chunk 1 due in 0.2 s
    started = time.monotonic()
    with pytest.raises(PlanningStopped) as stopped:
        feed.take()
    assert not stopped.value.cancelled
    assert 0.1 < time.monotonic() - started < 1.0
