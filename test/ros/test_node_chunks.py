"""Long joint paths through the topic: planned in windows, published in spliced chunks."""

import json

from conftest import (arrays, hermite, joint_path, PAPER_PARAMETERS, point_ns, stamp_ns,
                      start_with_outputs, status_lines, wait_last_chunk)
from nav_msgs.msg import Path
import numpy as np
import pytest
from trajectory_msgs.msg import JointTrajectory

Q0 = np.array([-1.0, -0.1, 0.4, -1.3, -0.3, 1.2, 0.3])
Q1 = np.array([0.6, -0.2, -0.2, -1.6, 0.3, 1.6, 0.6])

# a slow arm (0.4 rad/s) on a long, wavy path: several seconds of motion, several windows
OVERRIDES = {**PAPER_PARAMETERS, 'limits.velocity': 0.4, 'chunk_waypoints': 100,
             'chunk_window_points': 400, 'replan_lead_time': 0.5}


def _long_path(count: int = 600) -> np.ndarray:
    """Return ``count`` waypoints from Q0 to Q1 with two waves on three joints."""
    u = np.linspace(0.0, 1.0, count)[:, None]
    wave = np.zeros(7)
    wave[[0, 2, 4]] = (0.25, -0.2, 0.3)
    return Q0 + (Q1 - Q0) * u + wave * np.sin(4.0 * np.pi * u)


@pytest.fixture
def chunker(harness_factory):
    """Start a node that publishes paths of more than 100 waypoints in chunks."""
    return start_with_outputs(harness_factory, OVERRIDES)


def _assert_continuous(before, after) -> None:
    """Assert that the new message starts, at its stamp, where the old one is then."""
    t_ns = stamp_ns(after)
    old = hermite(before, t_ns)
    data = arrays(after)
    for was, now in zip(old, (data['q'][0], data['qd'][0], data['qdd'][0])):
        np.testing.assert_allclose(now, was, atol=1e-6)


def test_a_long_path_goes_out_in_chunks_each_continuing_the_one_before(chunker):
    """Chunks 0..n: the first from where the arm is, each spliced, the last ends at Q1."""
    harness, trajectories, statuses = chunker
    waypoints = _long_path()
    harness.publish(JointTrajectory, 'joint_path', joint_path(waypoints))
    lines = wait_last_chunk(statuses)
    assert all(line['success'] for line in lines), lines[-1]
    assert [line['chunk'] for line in lines] == list(range(len(lines)))
    assert len(lines) >= 3 and lines[-1]['final_chunk']
    messages = trajectories.messages
    assert len(messages) == len(lines)
    first = arrays(messages[0])
    np.testing.assert_allclose(first['q'][0], Q0, atol=1e-12)
    assert not np.any(first['qd'][0]) and not np.any(first['qdd'][0])
    for before, after in zip(messages[:-1], messages[1:]):
        _assert_continuous(before, after)
        # each chunk but the last ends at rest on the path: the arm stops if none follows
        np.testing.assert_allclose(arrays(before)['qd'][-1], 0.0, atol=1e-9)
    last = arrays(messages[-1])
    np.testing.assert_allclose(last['q'][-1], Q1, atol=1e-6)
    # a message holds about a window, not the motion: bounded output per message
    assert max(len(m.points) for m in messages) < 0.8 * sum(len(m.points) for m in messages)


def test_the_next_window_is_planned_while_a_chunk_waits_for_its_instant(
        harness_factory, monkeypatch):
    """Each window's plan begins as the one before ends, not after a chunk goes out."""
    import time
    from tlp_planner_ros.ros import worker
    harness, trajectories, statuses = start_with_outputs(harness_factory, OVERRIDES)
    original = worker.plan_in_windows
    ended, begun = [], []

    def timed(*args, **kwargs):
        for chunk in original(*args, **kwargs):
            ended.append(time.monotonic())
            yield chunk
            begun.append(time.monotonic())  # the next window's plan begins

    monkeypatch.setattr(worker, 'plan_in_windows', timed)
    harness.publish(JointTrajectory, 'joint_path', joint_path(_long_path()))
    lines = wait_last_chunk(statuses)
    assert all(line['success'] for line in lines), lines[-1]
    assert len(lines) >= 4  # chunks 1.. each wait for their instant, 1 s before the splice
    gaps = [start - end for end, start in zip(ended, begun)]
    assert len(gaps) == len(lines) and max(gaps) < 0.1, gaps


def test_a_newer_request_stops_the_chunks_and_is_spliced_onto_it(chunker):
    """After the first chunk a new goal: the chunks end, the replan continues the motion."""
    harness, trajectories, statuses = chunker
    harness.publish(JointTrajectory, 'joint_path', joint_path(_long_path()))
    first = trajectories.wait_for(lambda messages: len(messages) >= 1)[0]
    goal = Q0 + np.array([0.2, 0.0, 0.1, 0.0, 0.0, 0.1, 0.0])
    harness.publish(JointTrajectory, 'joint_path', joint_path([Q0, goal]))
    statuses.wait_for(lambda messages: sum(1 for m in messages
                                           if json.loads(m.data)['request'] == 2) >= 1,
                      timeout=120.0)
    lines = status_lines(statuses)
    chunks = [line for line in lines if line['request'] == 1]
    replan = [line for line in lines if line['request'] == 2]
    assert chunks[-1]['code'] == 'SUPERSEDED', chunks[-1]
    assert replan[0]['success'], replan[0]
    assert replan[0]['start_from'] == 'trajectory'  # spliced onto the chunk in force
    messages = trajectories.messages
    _assert_continuous(messages[-2], messages[-1])
    np.testing.assert_allclose(arrays(messages[-1])['q'][-1], goal, atol=1e-6)
    assert stamp_ns(messages[-1]) > stamp_ns(first)


def test_a_long_cartesian_seam_goes_out_in_chunks_from_the_joint_state(harness_factory):
    """300 poses 0.5 mm apart: IK from the JointState, then chunks, the last at the seam's end."""
    import time

    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from test_node_cartesian import _path
    from tlp_planner_ros.core.cases import SEAM_READY, seam_poses
    from tlp_planner_ros.core.robot.ik import forward_kinematics
    from tlp_planner_ros.ros.node import REQUEST_QOS
    harness, trajectories, statuses = start_with_outputs(harness_factory, OVERRIDES)
    node = harness.node
    assert node.set_parameters([Parameter('joint_state_timeout', value=600.0)])[0].successful
    publisher = harness.helper.create_publisher(JointState, f'{harness.namespace}/joint_states',
                                                REQUEST_QOS)
    state = JointState(name=[f'panda_joint{i}' for i in range(1, 8)],
                       position=SEAM_READY.tolist())
    deadline = time.monotonic() + 30.0
    while node._joint_state is None:
        assert time.monotonic() < deadline, 'no joint state received'
        publisher.publish(state)
        time.sleep(0.05)
    poses = seam_poses(300)
    harness.publish(Path, 'cartesian_path', _path(poses))
    lines = wait_last_chunk(statuses)
    assert all(line['success'] for line in lines), lines[-1]
    assert len(lines) >= 2 and lines[-1]['final_chunk']
    messages = trajectories.messages
    np.testing.assert_allclose(arrays(messages[0])['q'][0], SEAM_READY, atol=1e-12)
    for before, after in zip(messages[:-1], messages[1:]):
        _assert_continuous(before, after)
    frame = node.robot.frame_id('panda_hand_tcp')
    end = forward_kinematics(node.robot, frame, arrays(messages[-1])['q'][-1])
    assert np.linalg.norm(end.actInv(poses[-1]).translation) < 1e-5


def test_a_chunk_late_for_its_splice_stops_the_arm_and_the_path_goes_on(
        harness_factory, monkeypatch):
    """A window planned after its splice: the chunk before ends at rest, then on to Q1."""
    import time
    from tlp_planner_ros.ros import worker
    harness, trajectories, statuses = start_with_outputs(
        harness_factory, {**OVERRIDES, 'chunk_start_margin': 0.0})  # start at once
    original = worker.plan_in_windows

    def late_window_2(*args, **kwargs):
        before = None
        for chunk in original(*args, **kwargs):
            if chunk.index == 2 and kwargs.get('stopped_after') is None:
                # ready only after the arm has passed chunk 1's commit point, its splice
                start_ns = int(point_ns(trajectories.messages[0])[0])
                splice_ns = start_ns + int((before.start_time + before.commit_time) * 1e9)
                while time.time_ns() < splice_ns + 200_000_000:
                    time.sleep(0.05)
            before = chunk
            yield chunk

    monkeypatch.setattr(worker, 'plan_in_windows', late_window_2)
    harness.publish(JointTrajectory, 'joint_path', joint_path(_long_path()))
    lines = wait_last_chunk(statuses)
    assert all(line['success'] for line in lines), lines[-1]
    chunks = [line['chunk'] for line in lines]
    # chunk 2 is late, or chunk 1 if it was still waiting to go out (planned ahead)
    late = next(k for k in range(len(chunks)) if chunks[k] != k)
    assert late in (1, 2) and chunks[late] == late + 1, chunks
    assert (f'chunk {late} was late for its splice: chunk {late - 1} ends at rest'
            in lines[late]['message'])
    messages = trajectories.messages
    assert len(messages) == len(lines)
    for before, after in zip(messages[:-1], messages[1:]):
        _assert_continuous(before, after)
    # the chunk after the stop goes on from where the one before ends at rest
    end = arrays(messages[late - 1])
    resumed = arrays(messages[late])
    at_end = np.flatnonzero(np.all(np.abs(resumed['q'] - end['q'][-1]) < 1e-9, axis=1))
    assert at_end.size and np.abs(resumed['qd'][at_end]).max(axis=1).min() < 1e-9, at_end
    assert np.linalg.norm(resumed['q'][-1] - end['q'][-1]) > 1e-3  # and moves on
    np.testing.assert_allclose(arrays(messages[-1])['q'][-1], Q1, atol=1e-6)
