"""
Fixtures for the node tests: a planner node in this process, with its own rclpy context.

Each test gets a context, a multi-threaded executor spinning in a thread, the node under a
namespace of its own (so that tests running side by side never talk to each other) and a
helper node for clients, publishers and subscriptions. Every wait has a timeout.
"""

from __future__ import annotations

import itertools
import json
import os
from pathlib import Path
import threading
import time
from typing import Any, Callable, Optional

import numpy as np
import pytest

from tlp_planner_ros.core.cases import FRANKA_WAYPOINTS as _CASE_WAYPOINTS
import yaml

_COUNTER = itertools.count()

#: The node parameter file of the paper's Franka case study.
PAPER_PARAMETER_FILE = Path(__file__).resolve().parents[2] / 'config' / 'examples' / (
    'paper_franka.yaml')

#: Default timeout of any wait in the node tests [s] (the machine may be slow and shared).
TIMEOUT = 60.0

#: Waypoints of the bundled Franka example (config/examples/franka_moving_start.yaml).
FRANKA_WAYPOINTS = _CASE_WAYPOINTS
PANDA_JOINTS = [f'panda_joint{i}' for i in range(1, 8)]


def _paper_parameters() -> dict[str, Any]:
    """Return the ``limits.*`` of the paper's parameter file, as parameter overrides."""
    data = yaml.safe_load(PAPER_PARAMETER_FILE.read_text())
    limits = data['tlp_planner']['ros__parameters']['limits']
    return {f'limits.{kind}': value for kind, value in limits.items()}


#: The paper's limits (25 N m on joints 1-4, jerk 40 rad/s^3), for tests that need torque and
#: jerk to bind or motions slower than at the node's defaults (the robot's own limits).
PAPER_PARAMETERS = _paper_parameters()


class Collector:
    """Messages received on one topic, with a wait."""

    def __init__(self) -> None:
        """Start empty."""
        self.messages: list = []
        self.times: list[float] = []
        self._condition = threading.Condition()

    def __call__(self, msg: Any) -> None:
        """Subscription callback."""
        with self._condition:
            self.messages.append(msg)
            self.times.append(time.monotonic())
            self._condition.notify_all()

    def wait_for(self, predicate: Callable[[list], bool], timeout: float = TIMEOUT) -> list:
        """Wait until ``predicate(messages)`` holds; fail the test after ``timeout``."""
        deadline = time.monotonic() + timeout
        with self._condition:
            while not predicate(self.messages):
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    pytest.fail(f'timed out after {timeout:g} s waiting for messages; got '
                                f'{len(self.messages)}')
                self._condition.wait(remaining)
            return list(self.messages)

    def count(self) -> int:
        """Return the number of messages so far."""
        with self._condition:
            return len(self.messages)


class Harness:
    """A running planner node and a helper node in one context."""

    def __init__(self, overrides: Optional[dict] = None) -> None:
        """Start the node with parameter ``overrides`` (name -> value)."""
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import MultiThreadedExecutor
        from rclpy.parameter import Parameter

        from tlp_planner_ros.ros.node import EXECUTOR_THREADS, PlannerNode

        self.namespace = f'/test_{os.getpid()}_{next(_COUNTER)}'
        self.context = Context()
        rclpy.init(context=self.context)
        parameters = [Parameter(name, value=value) for name, value in (overrides or {}).items()]
        try:
            self.node = PlannerNode(context=self.context, namespace=self.namespace,
                                    parameter_overrides=parameters)
        except Exception:
            rclpy.try_shutdown(context=self.context)
            raise
        self.helper = rclpy.create_node('test_helper', context=self.context,
                                        namespace=self.namespace)
        self.executor = MultiThreadedExecutor(num_threads=EXECUTOR_THREADS, context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.helper)
        self._spinner = threading.Thread(target=self.executor.spin, daemon=True)
        self._spinner.start()
        self._client = None
        self._publishers: dict[str, Any] = {}

    def name(self, relative: str) -> str:
        """Return the full name of one of the node's topics or services."""
        return f'{self.namespace}/tlp_planner/{relative}'

    def call(self, request, timeout: float = TIMEOUT):
        """Call ~/plan and return the response (fails the test on timeout)."""
        from tlp_planner_interfaces.srv import PlanTrajectory
        if self._client is None:
            self._client = self.helper.create_client(PlanTrajectory, self.name('plan'))
        assert self._client.wait_for_service(timeout_sec=timeout), 'service not available'
        done = threading.Event()
        future = self._client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        assert done.wait(timeout), f'no answer from the service within {timeout:g} s'
        return future.result()

    def subscribe(self, msg_type, relative: str) -> Collector:
        """Collect the messages of one of the node's topics."""
        from tlp_planner_ros.ros.node import TRAJECTORY_QOS
        collector = Collector()
        self.helper.create_subscription(msg_type, self.name(relative), collector,
                                        TRAJECTORY_QOS)
        return collector

    def publish(self, msg_type, relative: str, msg, timeout: float = TIMEOUT) -> None:
        """Publish on one of the node's input topics once the node's subscription matched."""
        from tlp_planner_ros.ros.node import REQUEST_QOS
        publisher = self._publishers.get(relative)
        if publisher is None:
            publisher = self.helper.create_publisher(msg_type, self.name(relative), REQUEST_QOS)
            self._publishers[relative] = publisher
            deadline = time.monotonic() + timeout
            while publisher.get_subscription_count() < 1:
                assert time.monotonic() < deadline, f'nobody subscribes to {relative}'
                time.sleep(0.01)
        publisher.publish(msg)

    def wait_matched(self, collector_topic_count: Callable[[], int],
                     timeout: float = TIMEOUT) -> None:
        """Wait until a publisher of the node has a subscriber (the helper's)."""
        deadline = time.monotonic() + timeout
        while collector_topic_count() < 1:
            assert time.monotonic() < deadline, 'subscription never matched'
            time.sleep(0.01)

    def close(self) -> None:
        """Shut everything down."""
        import rclpy
        self.executor.shutdown()
        self.helper.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._spinner.join(timeout=10.0)


@pytest.fixture
def harness_factory():
    """Start planner nodes with given overrides; all are shut down after the test."""
    harnesses = []

    def start(overrides: Optional[dict] = None) -> Harness:
        harness = Harness(overrides)
        harnesses.append(harness)
        return harness

    yield start
    for harness in harnesses:
        harness.close()


def joint_request(waypoints: np.ndarray, names=None, start=None, goal=None,
                  grid_points: int = 0):
    """Build a PlanTrajectory request for a joint path (names default to the Panda's)."""
    from tlp_planner_interfaces.srv import PlanTrajectory
    request = PlanTrajectory.Request()
    request.joint_path = joint_path(waypoints, names, start, goal)
    request.grid_points = grid_points
    return request


def joint_path(waypoints, names=None, start=None, goal=None):
    """Build a JointTrajectory of waypoints; start/goal are (velocity, acceleration) or None."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    msg = JointTrajectory()
    msg.joint_names = list(names or PANDA_JOINTS)
    rows = np.asarray(waypoints, dtype=float)
    for index, row in enumerate(rows):
        point = JointTrajectoryPoint(positions=[float(v) for v in row])
        state = start if index == 0 else goal if index == rows.shape[0] - 1 else None
        if state is not None:
            point.velocities = [float(v) for v in state[0]]
            point.accelerations = [float(v) for v in state[1]]
        msg.points.append(point)
    return msg


def arrays(msg) -> dict[str, np.ndarray]:
    """Return t, q, qd, qdd of a JointTrajectory message."""
    from tlp_planner_ros.ros.conversions import trajectory_arrays
    return trajectory_arrays(msg)


def stamp_ns(msg) -> int:
    """Return the header.stamp of a message in nanoseconds."""
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def point_ns(msg) -> np.ndarray:
    """Return the absolute times (ns) of the points of a JointTrajectory."""
    offsets = np.array([int(p.time_from_start.sec) * 1_000_000_000 + int(p.time_from_start.nanosec)
                        for p in msg.points], dtype=np.int64)
    return stamp_ns(msg) + offsets


def hermite(msg, t_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Interpolate a JointTrajectory at ``t_ns`` (quintic Hermite between its points).

    That is what joint_trajectory_controller does between points that carry positions,
    velocities and accelerations; after the last point it holds that point.
    """
    times = point_ns(msg)
    data = arrays(msg)
    if t_ns >= times[-1]:
        return data['q'][-1], data['qd'][-1], data['qdd'][-1]
    k = int(np.clip(np.searchsorted(times, t_ns, side='right') - 1, 0, times.size - 2))
    h = (times[k + 1] - times[k]) * 1e-9
    x = (t_ns - times[k]) * 1e-9
    p0, v0, a0 = data['q'][k], data['qd'][k], data['qdd'][k]
    p1, v1, a1 = data['q'][k + 1], data['qd'][k + 1], data['qdd'][k + 1]
    # coefficients of p(x) = sum c_i x^i on [0, h]
    c0, c1, c2 = p0, v0, a0 / 2.0
    m = np.array([[h ** 3, h ** 4, h ** 5], [3 * h ** 2, 4 * h ** 3, 5 * h ** 4],
                  [6 * h, 12 * h ** 2, 20 * h ** 3]])
    rhs = np.stack([p1 - (c0 + c1 * h + c2 * h ** 2), v1 - (c1 + 2 * c2 * h), a1 - 2 * c2])
    c3, c4, c5 = np.linalg.solve(m, rhs)
    q = c0 + c1 * x + c2 * x ** 2 + c3 * x ** 3 + c4 * x ** 4 + c5 * x ** 5
    qd = c1 + 2 * c2 * x + 3 * c3 * x ** 2 + 4 * c4 * x ** 3 + 5 * c5 * x ** 4
    qdd = 2 * c2 + 6 * c3 * x + 12 * c4 * x ** 2 + 20 * c5 * x ** 3
    return q, qd, qdd


def status_lines(collector: Collector) -> list[dict]:
    """Return the JSON status lines received so far."""
    return [json.loads(msg.data) for msg in collector.messages]


def wait_status(statuses: Collector, count: int) -> list[dict]:
    """Wait for ``count`` status lines; return them parsed."""
    statuses.wait_for(lambda messages: len(messages) >= count)
    return status_lines(statuses)


def start_with_outputs(harness_factory, overrides: Optional[dict] = None):
    """Start a node; return it with collectors of its trajectory and status topics."""
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory
    harness = harness_factory(overrides)
    trajectories = harness.subscribe(JointTrajectory, 'trajectory')
    statuses = harness.subscribe(String, 'status')
    harness.wait_matched(lambda: harness.node.count_subscribers(harness.name('status')))
    harness.wait_matched(lambda: harness.node.count_subscribers(harness.name('trajectory')))
    return harness, trajectories, statuses


def switch_step(before, after) -> float:
    """
    Return the largest step where a controller switches from ``before`` to ``after``.

    At ``after``'s stamp both messages are interpolated (:func:`hermite`: position,
    velocity, acceleration); after its last point a controller holds a trajectory's last
    point.
    """
    at = stamp_ns(after)
    if at >= point_ns(before)[-1]:
        last = before.points[-1]
        old = (np.array(last.positions), np.array(last.velocities),
               np.array(last.accelerations))
    else:
        old = hermite(before, at)
    new = hermite(after, at)
    return max(float(np.max(np.abs(o - n))) for o, n in zip(old, new))


def wait_last_chunk(statuses: Collector, timeout: float = 120.0) -> list[dict]:
    """Wait for the status of a long path's last chunk (or a failure); return the lines."""
    statuses.wait_for(lambda messages: any(json.loads(m.data).get('final_chunk')
                                           or not json.loads(m.data)['success']
                                           for m in messages), timeout=timeout)
    return status_lines(statuses)
