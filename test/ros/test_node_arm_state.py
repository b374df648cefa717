"""Every published trajectory starts where the arm is: near the end, idle, later splices."""

import re
import time

from conftest import (arrays, hermite, joint_path, PAPER_PARAMETERS, stamp_ns,
                      start_with_outputs, TIMEOUT, wait_status)
import numpy as np
import pytest
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

Q0 = np.array([-1.0, -0.1, 0.4, -1.3, -0.3, 1.2, 0.3])
Q1 = np.array([0.6, -0.2, -0.2, -1.6, 0.3, 1.6, 0.6])
Q3 = Q1 + np.array([-0.3, 0.1, 0.2, 0.1, -0.2, -0.1, -0.3])
JOINT1 = np.eye(7)[0]

# slow motions (about 4 s at 0.4 rad/s) on small grids, so that requests land where meant
SLOW = {**PAPER_PARAMETERS, 'grid_points': 200, 'replan_grid_points': 180,
        'limits.velocity': 0.4, 'replan_lead_time': 0.8}

# a path whose first splice points are infeasible for a new goal sent 0.1-0.3 s in (the
# randomized replanning benchmark, scripts/replan_bench.py, seed 0): the replan is spliced
# 1.9-3.9 s after the request
HARD_PATH = np.array([[-0.5986, -0.8131, -0.8703, -1.6867, 0.8255, 1.8066, 1.0508],
                      [0.1134, -0.0084, 0.5685, -2.4973, 0.7148, 1.2336, 1.0512],
                      [0.7465, -0.6346, 0.6777, -2.4414, -0.3278, 1.3503, 0.3808],
                      [0.7704, -0.6424, -0.8064, -2.0954, -0.603, 1.2908, 0.6928],
                      [0.8382, -0.418, -0.4817, -1.6981, 0.8471, 1.4661, 0.5934]])
HARD_GOAL = np.array([-0.7127, -0.7379, -0.381, -1.9139, 0.1082, 2.0097, 0.6451])


def _sleep_until(node, t_ns):
    """Wait until the node's clock reaches ``t_ns``."""
    while node.get_clock().now().nanoseconds < t_ns:
        time.sleep(0.002)


def _assert_continues(old_motion, msg):
    """Assert that ``msg`` commands, at its stamp, the state the old motion commands there."""
    start = stamp_ns(msg)
    new = hermite(msg, start)
    old = old_motion.sample_at(start)
    for before, after in zip(old, new):
        np.testing.assert_allclose(after, before, atol=1e-6)


def _first_motion(harness, trajectories, statuses, waypoints):
    """Publish a joint path from idle, wait for it; return the node's motion."""
    harness.publish(JointTrajectory, 'joint_path', joint_path(waypoints))
    trajectories.wait_for(lambda m: len(m) >= 1)
    assert wait_status(statuses, 1)[0]['code'] == 'SUCCESS'
    return harness.node.motion


@pytest.mark.parametrize('first', ['stale', 'exact'])
def test_a_request_near_the_end_starts_at_the_end_of_the_motion(harness_factory, first):
    """0.25 s before the end (inside the lead time): no jump, the new plan starts at the end."""
    harness, trajectories, statuses = start_with_outputs(harness_factory, SLOW)
    node = harness.node
    motion = _first_motion(harness, trajectories, statuses, [Q0, Q1])
    _sleep_until(node, motion.end_ns - 250_000_000)
    start = Q1 + 0.7 * JOINT1 if first == 'stale' else Q1
    harness.publish(JointTrajectory, 'joint_path', joint_path([start, Q3]))
    status = wait_status(statuses, 2)[1]
    assert status['code'] == 'SUCCESS', status
    assert status['start_from'] == 'trajectory' and status['step'] <= 1e-6, status
    second = trajectories.wait_for(lambda m: len(m) >= 2)[1]
    _assert_continues(motion, second)
    # the old motion goes on to its end at rest at Q1, the new plan starts there
    assert status['splice_ns'] == motion.end_ns
    data = arrays(second)
    at_end = int(np.argmin(np.abs(stamp_ns(second) + np.round(data['t'] * 1e9) - motion.end_ns)))
    np.testing.assert_allclose(data['q'][at_end], Q1, atol=1e-9)
    np.testing.assert_allclose(data['qd'][at_end], 0.0, atol=1e-12)
    np.testing.assert_allclose(data['q'][-1], Q3, atol=1e-9)
    # the stale first point is not visited: the arm never goes 0.7 rad off on joint 1
    assert np.max(np.abs(data['q'][:, 0] - Q1[0])) < 0.35


def test_an_idle_request_far_from_the_arm_is_refused_naming_the_joint(harness_factory):
    """Idle at Q1: a first point 0.7 rad off on joint 1 is refused; start_from_arm goes there."""
    from rclpy.parameter import Parameter
    harness, trajectories, statuses = start_with_outputs(harness_factory, SLOW)
    node = harness.node
    motion = _first_motion(harness, trajectories, statuses, [Q0, Q1])
    _sleep_until(node, motion.end_ns + 100_000_000)
    far = Q1 + 0.7 * JOINT1
    harness.publish(JointTrajectory, 'joint_path', joint_path([far, Q3]))
    status = wait_status(statuses, 2)[1]
    assert status['code'] == 'INVALID_REQUEST', status
    assert 'joint_path.points[0]: panda_joint1 is 0.7 rad from where the arm is' in \
        status['message'], status
    assert 'start_tolerance is 0.01 rad' in status['message']
    assert 'the end of the last trajectory' in status['message']
    assert trajectories.count() == 1
    # within the tolerance the plan starts exactly where the arm is
    harness.publish(JointTrajectory, 'joint_path', joint_path([Q1 + 0.005 * JOINT1, Q3]))
    assert wait_status(statuses, 3)[2]['code'] == 'SUCCESS'
    third = trajectories.wait_for(lambda m: len(m) >= 2)[1]
    np.testing.assert_allclose(arrays(third)['q'][0], Q1, atol=1e-12)
    # start_from_arm: from the arm (now at Q3) through every given point
    _sleep_until(node, node.motion.end_ns + 100_000_000)
    assert node.set_parameters([Parameter('start_from_arm', value=True)])[0].successful
    harness.publish(JointTrajectory, 'joint_path', joint_path([far, Q1]))
    status = wait_status(statuses, 4)[3]
    assert status['code'] == 'SUCCESS', status
    assert 'start_from_arm' in status['message']
    data = arrays(trajectories.wait_for(lambda m: len(m) >= 3)[2])
    np.testing.assert_allclose(data['q'][0], Q3, atol=1e-12)
    np.testing.assert_allclose(data['qd'][0], 0.0, atol=1e-12)
    assert np.min(np.max(np.abs(data['q'] - far), axis=1)) < 1e-3
    np.testing.assert_allclose(data['q'][-1], Q1, atol=1e-9)


def test_an_idle_arm_is_where_a_fresh_joint_state_says(harness_factory):
    """With no trajectory yet, a fresh JointState is where the arm is."""
    from tlp_planner_ros.ros.node import REQUEST_QOS
    harness, trajectories, statuses = start_with_outputs(harness_factory, SLOW)
    publisher = harness.helper.create_publisher(JointState, 'joint_states', REQUEST_QOS)
    deadline = time.monotonic() + TIMEOUT
    while publisher.get_subscription_count() < 1:
        assert time.monotonic() < deadline, 'nobody subscribes to joint_states'
        time.sleep(0.01)
    names = [f'panda_joint{i}' for i in range(1, 8)]
    publisher.publish(JointState(name=names, position=[float(v) for v in Q0]))
    deadline = time.monotonic() + TIMEOUT
    while harness.node._joint_state is None:
        assert time.monotonic() < deadline, 'the JointState never arrived'
        time.sleep(0.01)
    harness.publish(JointTrajectory, 'joint_path', joint_path([Q0 + 0.05 * JOINT1, Q1]))
    status = wait_status(statuses, 1)[0]
    assert status['code'] == 'INVALID_REQUEST' and 'the latest JointState' in status['message']
    harness.publish(JointTrajectory, 'joint_path', joint_path([Q0, Q1]))
    status = wait_status(statuses, 2)[1]
    assert status['code'] == 'SUCCESS' and status['start_from'] == 'joint_states', status
    np.testing.assert_allclose(arrays(trajectories.wait_for(lambda m: m)[0])['q'][0], Q0,
                               atol=1e-12)


def test_a_replan_infeasible_at_its_splice_is_spliced_later(harness_factory):
    """No plan can leave the old motion at the first splice points: a later one, said so."""
    harness, trajectories, statuses = start_with_outputs(harness_factory, PAPER_PARAMETERS)
    node = harness.node
    motion = _first_motion(harness, trajectories, statuses, HARD_PATH)
    _sleep_until(node, motion.stamp_ns + 200_000_000)
    sent_ns = node.get_clock().now().nanoseconds
    harness.publish(JointTrajectory, 'joint_path', joint_path([HARD_PATH[0], HARD_GOAL]))
    status = wait_status(statuses, 2)[1]
    assert status['code'] == 'SUCCESS', status
    # on the old motion or at its end, whichever is the first with a plan; the first splice
    # point's plan is infeasible, or on a slow machine not ready before its instant (the
    # infeasible case alone, with every plan in time: test/online/test_replanning.py)
    assert re.search(r'\(earlier splice points after the request: 0\.5\d* s: '
                     r'(infeasible|not ready in time)', status['message']), status
    assert status['splice_ns'] - sent_ns > 0.6e9
    second = trajectories.wait_for(lambda m: len(m) >= 2)[1]
    _assert_continues(motion, second)
    np.testing.assert_allclose(arrays(second)['q'][-1], HARD_GOAL, atol=1e-9)


def test_status_lines_echo_the_request_header(harness_factory):
    """Each status line carries the message's header; superseded messages are counted."""
    harness, trajectories, statuses = start_with_outputs(harness_factory, {'grid_points': 2500})
    msgs = []
    for index in range(3):
        msg = joint_path([Q0, Q1 if index % 2 == 0 else Q3])
        msg.header.frame_id = f'sender_{index}'
        msg.header.stamp.sec = 100 + index
        msgs.append(msg)
    for msg in msgs:
        harness.publish(JointTrajectory, 'joint_path', msg)
    lines = wait_status(statuses, 3)
    by_frame = {line['frame_id']: line for line in lines}
    assert set(by_frame) == {'sender_0', 'sender_1', 'sender_2'}, lines
    for index in range(3):
        assert by_frame[f'sender_{index}']['header_stamp'] == 100 + index
    last = by_frame['sender_2']
    assert last['code'] == 'SUCCESS', last
    superseded = [line for line in lines if line['code'] == 'SUPERSEDED']
    assert superseded, lines
    # each message the worker takes counts those dropped unplanned since it took the last
    dropped = [line for line in superseded if 'before it was planned' in line['message']]
    taken = [line for line in lines if line not in dropped]
    assert sum(line['superseded_before_planning'] for line in taken) == len(dropped), lines
