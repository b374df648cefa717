"""When the node plans the next window of a long path and when it starts the motion."""

from types import SimpleNamespace

import numpy as np

from tlp_planner_ros.online.chunks import ChunkOptions, ChunkQueue


def _chunk(planning: float, motion: float):
    """Return a planned window: its planning time and the motion time it commits."""
    return SimpleNamespace(planning_time=planning, commit_time=motion, stop=False,
                           trajectory=SimpleNamespace(t=np.array([0.0, motion])))


def test_the_motion_starts_once_planning_is_twice_as_fast_as_the_motion():
    """Slow windows are planned ahead first; a fast first window starts at once."""
    fast = ChunkQueue(ChunkOptions())
    assert fast.plan_next(0, None)
    fast.add(_chunk(0.1, 1.0))
    assert not fast.plan_next(0, None)  # publish chunk 0 now
    slow = ChunkQueue(ChunkOptions(ahead_windows=3))
    slow.add(_chunk(1.0, 1.0))
    assert slow.plan_next(0, None)  # planning as slow as the motion: plan ahead
    slow.add(_chunk(1.0, 1.0))
    slow.add(_chunk(1.0, 1.0))
    assert not slow.plan_next(0, None)  # at most ahead_windows wait
    done = ChunkQueue(ChunkOptions())
    done.add(_chunk(5.0, 1.0))
    done.finished = True
    assert not done.plan_next(0, None)


def test_while_moving_a_window_is_planned_only_if_the_next_chunk_is_not_due():
    """One and a half window plans must fit before the next chunk is due."""
    queue = ChunkQueue(ChunkOptions())
    queue.add(_chunk(0.2, 2.0))
    queue.started = True
    assert queue.plan_next(0, int(0.5e9))
    assert not queue.plan_next(0, int(0.25e9))
    queue.pending.clear()
    assert queue.plan_next(0, int(0.1e9))  # nothing left to publish: plan
