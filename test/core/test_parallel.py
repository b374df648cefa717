"""A long path on two processes: the joining window, the same motion, the fallbacks."""

import copy
from dataclasses import replace
import multiprocessing
import os
import threading

import numpy as np
import pytest

from tlp_planner_ros.core import parallel
from tlp_planner_ros.core.cases import mold_case
from tlp_planner_ros.core.planner import PlannerOptions
from tlp_planner_ros.core.verify import merged
from tlp_planner_ros.core.windows import plan_in_windows, WindowFailed, WindowOptions

WINDOWS = WindowOptions(window_points=400)


@pytest.fixture(scope='module')
def mould():
    """Eight lines of 120 mm of the mould pass: about 2 100 grid points, 65 s of motion."""
    return mold_case(lines=8, line_length=120.0)


@pytest.fixture(scope='module')
def one_process(mould):
    """Plan the windows in this process."""
    return list(plan_in_windows(mould, windows=WINDOWS))


@pytest.fixture
def small_paths_too(monkeypatch):
    """Let paths of a thousand grid points go to two processes."""
    monkeypatch.setattr(parallel, 'PARALLEL_MIN_POINTS', 1000)


@pytest.fixture
def two_processes(mould, small_paths_too):
    """Plan the windows on two processes; check that their worker ended."""
    chunks = list(parallel.plan_in_parallel(mould, windows=WINDOWS))
    assert multiprocessing.active_children() == []
    return chunks


def _state(chunk, t):
    """Return (q, qd, qdd) of a chunk's plan at its time ``t``."""
    return np.concatenate(chunk.result.state_at(t))


def test_two_processes_plan_the_motion_of_one(two_processes, one_process):
    """A joining window between the halves; the motion time and limit use as in one process."""
    joins = [chunk for chunk in two_processes if chunk.join]
    assert len(joins) == 1 and not joins[0].final
    assert two_processes[-1].final and not any(chunk.final for chunk in two_processes[:-1])
    assert two_processes[-1].last == one_process[-1].last
    duration = two_processes[-1].trajectory.t[-1]
    assert duration == pytest.approx(one_process[-1].trajectory.t[-1], rel=1e-3)
    both, one = (merged([c.verification for c in chunks])
                 for chunks in (two_processes, one_process))
    for kind in ('acceleration', 'jerk'):
        assert getattr(both, kind) == pytest.approx(getattr(one, kind), abs=1e-3)


def test_the_chunks_follow_each_other_on_the_sample_grid(two_processes):
    """Consecutive grid points, samples 1 ms apart from the motion's start, no jump."""
    times = np.concatenate([chunk.trajectory.t for chunk in two_processes])
    np.testing.assert_allclose(np.diff(times)[:-1], 1e-3, atol=1e-9)
    np.testing.assert_allclose(times[:-1] * 1e3, np.round(times[:-1] * 1e3), atol=1e-6)
    for before, after in zip(two_processes[:-1], two_processes[1:]):
        assert after.first == before.commit
        assert after.start_time == pytest.approx(before.start_time + before.commit_time,
                                                 abs=1e-9)


def test_the_state_is_continuous_at_both_ends_of_the_joining_window(two_processes):
    """q, qd and qdd where every chunk hands over, the joining window's two ends included."""
    for before, after in zip(two_processes[:-1], two_processes[1:]):
        np.testing.assert_allclose(_state(after, 0.0), _state(before, before.commit_time),
                                   atol=1e-8)


def test_without_a_joining_window_one_process_plans_on(mould, one_process, small_paths_too,
                                                       monkeypatch):
    """The joining window has no plan: the chunks of one process, the worker ended."""
    def no_plan(problem, options, grid, first, last, *args, **kwargs):
        raise WindowFailed(0, first, last, one_process[0].result)

    monkeypatch.setattr(parallel, 'plan_window', no_plan)
    chunks = list(parallel.plan_in_parallel(mould, windows=WINDOWS))
    assert multiprocessing.active_children() == []
    assert [c.commit for c in chunks] == [c.commit for c in one_process]
    assert chunks[-1].trajectory.t[-1] == pytest.approx(one_process[-1].trajectory.t[-1],
                                                        abs=1e-12)


def test_a_short_path_plans_in_one_process(mould, one_process):
    """Below PARALLEL_MIN_POINTS no worker starts: the chunks of plan_in_windows."""
    chunks = parallel.plan_in_parallel(mould, windows=WINDOWS)
    first = next(chunks)
    assert multiprocessing.active_children() == []
    rest = list(chunks)
    assert [c.commit for c in [first] + rest] == [c.commit for c in one_process]


def test_closing_the_plan_early_ends_the_worker(mould, small_paths_too):
    """A consumer that stops after two chunks leaves no process behind."""
    chunks = parallel.plan_in_parallel(mould, windows=WINDOWS)
    next(chunks)
    next(chunks)
    assert len(multiprocessing.active_children()) == 1
    chunks.close()
    assert multiprocessing.active_children() == []


def test_a_worker_error_is_raised_here(mould):
    """The worker's exception, by name, and a worker that died, by exit code."""
    broken = replace(PlannerOptions(), sample_rate=-1.0)
    received = parallel._Receiver((mould, broken, WINDOWS, 0), mould.path)
    received.start()
    spool = received.spool.name
    with pytest.raises(parallel.WorkerFailed, match='failed: ValueError: sample_rate'):
        received.receive()
    received.stop()
    assert not os.path.exists(spool)  # removed with the worker
    received = parallel._Receiver((mould, PlannerOptions(), WINDOWS, 0), mould.path)
    context = multiprocessing.get_context('spawn')
    received.worker = context.Process(target=os._exit, args=(3,))
    received.messages = context.Queue()
    received.worker.start()
    with pytest.raises(parallel.WorkerFailed, match='exit code 3'):
        received.receive()
    received.stop()


def test_a_problem_that_cannot_be_pickled_plans_in_one_process(
        mould, one_process, small_paths_too):
    """A lock (as a robot model holds) cannot go to a worker: the chunks of one process."""
    received = parallel._Receiver((threading.Lock(),), None)
    received.start()
    assert received.worker is None and received.receive() is None
    received.stop()
    path = copy.copy(mould.path)
    path.lock = threading.Lock()
    locked = replace(mould, path=path)
    chunks = list(parallel.plan_in_parallel(locked, windows=WINDOWS))
    assert multiprocessing.active_children() == []
    assert not any(chunk.join for chunk in chunks)
    assert [c.commit for c in chunks] == [c.commit for c in one_process]


def test_a_worker_that_dies_before_the_join_leaves_the_plan_to_this_process(
        mould, one_process, small_paths_too, monkeypatch):
    """Its exit is seen while waiting for its chunks: the chunks of one process follow."""
    def start_a_dying_worker(received):
        received.started = True
        context = multiprocessing.get_context('spawn')
        received.messages = context.Queue()
        received.worker = context.Process(target=os._exit, args=(3,))
        received.worker.start()

    monkeypatch.setattr(parallel._Receiver, 'start', start_a_dying_worker)
    chunks = list(parallel.plan_in_parallel(mould, windows=WINDOWS))
    assert multiprocessing.active_children() == []
    assert not any(chunk.join for chunk in chunks)
    assert [c.commit for c in chunks] == [c.commit for c in one_process]
