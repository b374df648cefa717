"""When the node plans the next window of a long path and when it starts the motion."""

from types import SimpleNamespace

import numpy as np

from tlp_planner_ros.online.chunks import ChunkOptions, ChunkQueue


def _chunk(planning: float, motion: float, points: int = 100):
    """Return a planned window: its planning time, the motion and grid points it commits."""
    return SimpleNamespace(planning_time=planning, commit_time=motion, stop=False, first=0,
                           commit=points, trajectory=SimpleNamespace(t=np.array([0.0, motion])))


def test_a_path_that_plans_faster_than_it_moves_starts_after_its_second_window():
    """Once two windows cover the next window's planning; slower ones plan ahead."""
    fast = ChunkQueue(ChunkOptions(), points_left=1000)
    assert fast.plan_next(0, None)
    fast.add(_chunk(0.1, 1.0))
    assert fast.plan_next(0, None)  # the first window, from rest, says little of the rest
    fast.add(_chunk(0.1, 1.0))
    assert not fast.plan_next(0, None)  # publish chunk 0 now
    even = ChunkQueue(ChunkOptions(ahead_windows=3), points_left=1000)
    even.add(_chunk(1.0, 0.5))
    even.add(_chunk(1.0, 1.0))
    assert even.plan_next(0, None)  # 1.5 s of motion do not cover the lag of 0.33 s/s
    even.add(_chunk(1.0, 1.5))
    assert not even.plan_next(0, None)  # 3 s do: as fast as the motion, no lag builds
    full = ChunkQueue(ChunkOptions(ahead_windows=2), points_left=10_000)
    full.add(_chunk(5.0, 1.0))
    full.add(_chunk(5.0, 1.0))
    assert not full.plan_next(0, None)  # at most ahead_windows wait
    done = ChunkQueue(ChunkOptions(), points_left=1000)
    done.add(_chunk(5.0, 1.0))
    done.finished = True
    assert not done.plan_next(0, None)


def test_a_path_that_plans_slower_than_it_moves_starts_when_no_chunk_will_be_late():
    """Planning 2 s per 1 s of motion: the start leaves every later chunk ready in time."""
    from tlp_planner_ros.online.chunks import START_MARGIN_NS
    planning, motion, points, total = 2.0, 1.0, 100, 1500
    queue = ChunkQueue(ChunkOptions(ahead_windows=100), points_left=total)
    while queue.plan_next(0, None):
        queue.add(_chunk(planning, motion, points))
    ahead = len(queue.pending)
    assert 1 < ahead < total // points  # it waits, but not for the whole path
    # the motion starts now; window j after it is ready after j plans, and due at the
    # splice of the chunk before it: the motion committed so far, less the margin
    windows = total // points

    def late(start: int) -> list[int]:
        return [j for j in range(1, windows - start + 1)
                if j * planning > (start + j - 1) * motion - START_MARGIN_NS * 1e-9]

    assert late(ahead) == []
    tight = ChunkQueue(ChunkOptions(ahead_windows=100, start_margin=0.0), points_left=total)
    while tight.plan_next(0, None):
        tight.add(_chunk(planning, motion, points))
    assert len(tight.pending) < ahead and late(len(tight.pending))  # earlier, and late


def test_while_moving_a_window_is_planned_only_if_the_next_chunk_is_not_due():
    """One and a half window plans must fit before the next chunk is due."""
    queue = ChunkQueue(ChunkOptions(), points_left=1000)
    queue.add(_chunk(0.2, 2.0))
    queue.started = True
    assert queue.plan_next(0, int(0.5e9))
    assert not queue.plan_next(0, int(0.25e9))
    queue.pending.clear()
    assert queue.plan_next(0, int(0.1e9))  # nothing left to publish: plan
