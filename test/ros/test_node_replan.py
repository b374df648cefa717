"""Topic-driven replanning from the moving state, superseding, concurrency (issue 4)."""

import threading
import time

from conftest import (arrays, FRANKA_WAYPOINTS, hermite, joint_path, joint_request,
                      PAPER_PARAMETERS, point_ns, stamp_ns, start_with_outputs, status_lines,
                      TIMEOUT, wait_status)
import numpy as np
import pytest
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

Q0 = np.array([-1.0, -0.1, 0.4, -1.3, -0.3, 1.2, 0.3])
Q1 = np.array([0.6, -0.2, -0.2, -1.6, 0.3, 1.6, 0.6])
Q2 = Q1 + np.array([0.2, 0.0, 0.1, 0.1, -0.2, 0.1, 0.2])

# Slow, long motions (about 4 s at 0.4 rad/s) with small grids, so that replans are quick
# and land mid-motion. The lead time leaves room for a replan's blend retries on a loaded
# machine (0.3 s made the last of three back-to-back requests LATE once in a full run, 0.5 s
# once in 6 runs of this file). The paper's jerk limit (40 rad/s^3) bounds the steps of the
# acceleration between samples that the tests below check.
LEAD_TIME = 0.8
OVERRIDES = {**PAPER_PARAMETERS, 'grid_points': 200, 'replan_grid_points': 180,
             'limits.velocity': 0.4, 'replan_lead_time': LEAD_TIME, 'replan_blend_time': 0.2}


@pytest.fixture
def replanner(harness_factory):
    """Start a node with slow limits; collect its trajectory and status topics."""
    return start_with_outputs(harness_factory, OVERRIDES)


def _publish_and_wait_for_planning(harness, msg) -> None:
    """Publish a joint path request and wait until the node's worker is planning it."""
    harness.publish(JointTrajectory, 'joint_path', msg)
    deadline = time.monotonic() + TIMEOUT
    while harness.node.planning_request is None:
        assert time.monotonic() < deadline, 'the topic request was never planned'
        time.sleep(0.002)


def test_replan_mid_trajectory_is_continuous_at_the_splice(replanner):
    """A new path while moving: the published trajectory continues the old one exactly."""
    harness, trajectories, statuses = replanner
    node = harness.node
    harness.publish(JointTrajectory, 'joint_path', joint_path([Q0, Q1]))
    first = trajectories.wait_for(lambda m: len(m) >= 1)[0]
    status = wait_status(statuses, 1)[0]
    assert status['success'] and status['splice_ns'] is None, status
    first_motion = node.motion
    data = arrays(first)
    np.testing.assert_allclose(data['q'][0], Q0, atol=1e-12)
    np.testing.assert_allclose(data['q'][-1], Q1, atol=1e-9)
    duration = data['t'][-1]
    assert duration > 3.0

    # 1.2 s into the motion, a new goal; the first point is the sender's stale view (Q0)
    while node.get_clock().now().nanoseconds < stamp_ns(first) + 1_200_000_000:
        time.sleep(0.005)
    sent_ns = node.get_clock().now().nanoseconds
    harness.publish(JointTrajectory, 'joint_path', joint_path([Q0, Q2]))
    second = trajectories.wait_for(lambda m: len(m) >= 2)[1]
    status = wait_status(statuses, 2)[1]
    assert status['success'], status
    assert status['grid_points'] == 180  # replan_grid_points, not grid_points (200)
    splice = status['splice_ns']
    assert splice >= sent_ns + int(LEAD_TIME * 1e9)  # at or after now + replan_lead_time
    assert node.motion.segments[-1].start_ns == splice

    times = point_ns(second)
    assert np.all(np.diff(times) > 0)
    assert second.points[0].time_from_start.sec == 0
    assert second.points[0].time_from_start.nanosec == 0
    assert stamp_ns(second) < splice
    for point in second.points:
        assert len(point.positions) == len(point.velocities) == len(point.accelerations) == 7
    new = arrays(second)
    # before the splice: exactly the old points
    old_times = point_ns(first)
    before = times < splice
    assert before.sum() >= 1
    index = np.searchsorted(old_times, times[before])
    np.testing.assert_array_equal(old_times[index], times[before])
    np.testing.assert_array_equal(data['q'][index], new['q'][before])
    np.testing.assert_array_equal(data['qd'][index], new['qd'][before])
    # at the splice: the old trajectory's exact state, and what a controller interpolating
    # the old message (quintic between points) is commanding there
    at = int(np.flatnonzero(times == splice)[0])
    exact = first_motion.state_at(splice)
    interpolated = hermite(first, splice)
    for k, key in enumerate(('q', 'qd', 'qdd')):
        np.testing.assert_allclose(new[key][at], exact[k], atol=1e-6, rtol=0.0)
        np.testing.assert_allclose(new[key][at], interpolated[k], atol=1e-6, rtol=0.0)
    # it really was moving at the splice, and the new goal is reached at rest
    assert np.abs(new['qd'][at]).max() > 0.2
    np.testing.assert_allclose(new['q'][-1], Q2, atol=1e-9)
    np.testing.assert_allclose(new['qd'][-1], 0.0, atol=1e-9)
    # and the new part stays continuous after the splice (1 kHz samples, jerk-limited)
    step = np.abs(np.diff(new['qdd'][at:], axis=0)).max()
    assert step < 40.0 * 1e-3 * 1.05, step

    # three requests in a row: only the last is published; the others are superseded
    goals = [Q2 + np.array([-0.1 * i, 0.0, 0.05 * i, 0.0, 0.1, 0.0, -0.1]) for i in (1, 2, 3)]
    for goal in goals:
        harness.publish(JointTrajectory, 'joint_path', joint_path([Q0, goal]))
    lines = wait_status(statuses, 5)
    time.sleep(0.5)  # nothing else may arrive
    lines = status_lines(statuses)
    assert len(lines) == 5, lines
    codes = {line['request']: line['code'] for line in lines[2:]}
    assert sorted(codes.values()) == ['SUCCESS', 'SUPERSEDED', 'SUPERSEDED'], codes
    assert codes[max(codes)] == 'SUCCESS'
    assert trajectories.count() == 3
    third = arrays(trajectories.messages[2])
    np.testing.assert_allclose(third['q'][-1], goals[2], atol=1e-9)


def test_service_answers_while_a_topic_replan_runs(harness_factory):
    """A slow topic plan (2500 grid points) does not hold up a quick service request."""
    harness = harness_factory({'grid_points': 2500})
    statuses = harness.subscribe(String, 'status')
    harness.wait_matched(lambda: harness.node.count_subscribers(harness.name('status')))
    node = harness.node
    _publish_and_wait_for_planning(harness, joint_path(FRANKA_WAYPOINTS))
    answered = threading.Event()
    started = time.monotonic()
    response = harness.call(joint_request(FRANKA_WAYPOINTS[:3], grid_points=100))
    answered.set()
    service_time = time.monotonic() - started
    still_planning = node.planning_request is not None
    assert response.success, response.message
    assert response.grid_points == 100
    lines = wait_status(statuses, 1)
    topic_time = time.monotonic() - started
    assert still_planning and statuses.times[0] - started > service_time, \
        (service_time, topic_time)
    assert lines[0]['grid_points'] == 2500


def test_a_newer_request_stops_the_plan_in_progress(harness_factory):
    """A slow topic plan (2500 grid points) stops at its next check when a newer one arrives."""
    harness = harness_factory({'grid_points': 2500})
    statuses = harness.subscribe(String, 'status')
    trajectories = harness.subscribe(JointTrajectory, 'trajectory')
    harness.wait_matched(lambda: harness.node.count_subscribers(harness.name('status')))
    _publish_and_wait_for_planning(harness, joint_path(FRANKA_WAYPOINTS))
    time.sleep(0.05)  # well inside the first plan (about a second at 2500 points)
    harness.publish(JointTrajectory, 'joint_path', joint_path(FRANKA_WAYPOINTS[:3]))
    lines = sorted(wait_status(statuses, 2), key=lambda line: line['request'])
    first, second = lines
    assert first['code'] == 'SUPERSEDED', first
    assert 'planning stopped (cancelled)' in first['message'], first
    assert first['planning_time'] is None and first['motion_time'] is None
    assert second['code'] == 'SUCCESS', second
    trajectories.wait_for(lambda messages: len(messages) >= 1)
    time.sleep(0.2)
    assert trajectories.count() == 1  # only the newer plan is published


def test_a_topic_plan_past_max_planning_time_stops_with_timeout(harness_factory):
    """A topic request planned longer than max_planning_time: TIMEOUT status, nothing published."""
    harness = harness_factory({'grid_points': 2000, 'max_planning_time': 0.02})
    statuses = harness.subscribe(String, 'status')
    trajectories = harness.subscribe(JointTrajectory, 'trajectory')
    harness.wait_matched(lambda: harness.node.count_subscribers(harness.name('status')))
    harness.publish(JointTrajectory, 'joint_path', joint_path(FRANKA_WAYPOINTS))
    line = wait_status(statuses, 1)[0]
    assert line['code'] == 'TIMEOUT' and 'max_planning_time is 0.02 s' in line['message'], line
    time.sleep(0.2)
    assert trajectories.count() == 0


def test_command_stream_follows_the_trajectory(replanner):
    """With stream_commands, ~/command carries the setpoint of the motion at its stamp."""
    from rclpy.parameter import Parameter
    harness, trajectories, statuses = replanner
    node = harness.node
    commands = harness.subscribe(JointTrajectory, 'command')
    harness.wait_matched(lambda: node.count_subscribers(harness.name('command')))
    # 200 Hz: this checks what is streamed, not how fast (rate and jitter are measured by
    # scripts/measure_stream.py); subscriber and node share one executor here
    assert node.set_parameters([Parameter('interpolation_rate', value=200.0),
                                Parameter('stream_commands', value=True)])[0].successful
    harness.publish(JointTrajectory, 'joint_path', joint_path([Q0, Q1]))
    trajectory = trajectories.wait_for(lambda m: len(m) >= 1)[0]
    start = commands.count()
    # wait for the messages rather than for a fixed time: the machine may be loaded
    # in this process the subscriber shares the executor with the node and has been seen
    # to take in as few as 30 of the ~600 setpoints of the motion: what matters here is
    # that the setpoints streamed are those of the motion at their stamps
    commands.wait_for(lambda messages: len(messages) >= start + 10)
    received = commands.messages[start:]
    assert len(received) >= 10, len(received)
    # the statistics are reported, not asserted: rate and jitter are benchmark figures
    # (scripts/measure_stream.py), and in this process the subscriber shares the executor
    stats = node.stream_statistics()
    assert stats['ticks'] >= len(received), stats
    motion = node.motion
    for msg in received[-50:]:
        assert list(msg.joint_names) == list(trajectory.joint_names)
        assert len(msg.points) == 1
        when = stamp_ns(msg)
        exact = motion.state_at(when)
        # the stream interpolates the 200 Hz points (quintic Hermite, as a controller does)
        np.testing.assert_allclose(msg.points[0].positions, exact[0], atol=1e-8)
        np.testing.assert_allclose(msg.points[0].velocities, exact[1], atol=1e-5)
    assert node.set_parameters([Parameter('stream_commands', value=False)])[0].successful
    time.sleep(0.1)
    count = commands.count()
    time.sleep(0.3)
    assert commands.count() == count


def test_a_replan_not_ready_in_time_is_spliced_later_up_to_the_end(replanner):
    """With a 1 ms lead no replan is ready at its splice: later ones, the end at last."""
    from rclpy.parameter import Parameter
    harness, trajectories, statuses = replanner
    node = harness.node
    harness.publish(JointTrajectory, 'joint_path', joint_path([Q0, Q1]))
    trajectories.wait_for(lambda m: len(m) >= 1)
    wait_status(statuses, 1)
    motion = node.motion
    # a replan on 6000 points takes seconds: every splice point before the end passes
    assert node.set_parameters([Parameter('replan_lead_time', value=0.001),
                                Parameter('replan_grid_points', value=6000),
                                Parameter('max_planning_time', value=0.0)])[0].successful
    harness.publish(JointTrajectory, 'joint_path', joint_path([Q0, Q2]))
    status = wait_status(statuses, 2)[1]
    assert status['code'] == 'SUCCESS', status
    assert 'at the end of the trajectory in execution' in status['message'], status
    assert 'not ready in time' in status['message'], status
    second = trajectories.wait_for(lambda m: len(m) >= 2)[1]
    # the old motion ends at rest at Q1: the new one starts there, from rest
    data = arrays(second)
    np.testing.assert_allclose(data['q'][0], Q1, atol=1e-9)
    assert stamp_ns(second) >= motion.end_ns
    np.testing.assert_allclose(data['qd'][0], 0.0, atol=1e-12)
    np.testing.assert_allclose(data['q'][-1], Q2, atol=1e-9)
    assert status['step'] <= 1e-6


def test_a_replan_missing_the_end_of_a_moving_motion_is_late(harness_factory):
    """A motion ending moving has no later splice point: a replan not ready is LATE."""
    from rclpy.parameter import Parameter
    harness = harness_factory(OVERRIDES)
    trajectories = harness.subscribe(JointTrajectory, 'trajectory')
    statuses = harness.subscribe(String, 'status')
    harness.wait_matched(lambda: harness.node.count_subscribers(harness.name('status')))
    node = harness.node
    tangent = (Q1 - Q0) / np.linalg.norm(Q1 - Q0)
    harness.publish(JointTrajectory, 'joint_path',
                    joint_path([Q0, Q1], goal=(0.05 * tangent, np.zeros(7))))
    trajectories.wait_for(lambda m: len(m) >= 1)
    assert wait_status(statuses, 1)[0]['code'] == 'SUCCESS'
    motion = node.motion
    assert node.set_parameters([Parameter('replan_lead_time', value=0.001),
                                Parameter('replan_grid_points', value=8000)])[0].successful
    harness.publish(JointTrajectory, 'joint_path', joint_path([Q0, Q2]))
    status = wait_status(statuses, 2)[1]
    assert status['code'] == 'LATE', status
    assert 'replan_lead_time' in status['message']
    assert node.motion is motion
    assert trajectories.count() == 1
