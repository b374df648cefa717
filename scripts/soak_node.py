#!/usr/bin/env python3
"""
Soak test of the node through the middleware: service clients and topic replans at once.

    . scripts/env.sh && python scripts/soak_node.py [--seconds 60] [--clients 4] [--period 0.5]

Starts the ``tlp_planner`` node in this process (the paper's Franka parameters,
``config/examples/paper_franka.yaml``, where torque and jerk bind), ``--clients`` threads
that call ``~/plan`` back to back with random joint paths, and a publisher that sends a new
joint path on ``~/joint_path`` every ``--period`` seconds: a random goal, with a first point
that is sometimes where the arm is, sometimes stale (the start of the last request), and
sometimes 0.7 rad off. Every message on ``~/trajectory`` is recorded; for each one the step
a controller sees where it switches to it (its stamp) is computed by interpolating it and
the message in force before it (quintic Hermite, as joint_trajectory_controller does), in
position, velocity and acceleration. Prints one JSON document: trajectories published,
status codes, service answers, the largest step, and every step above 1e-6.
"""

import argparse
import json
import os
import sys
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'test', 'ros'))

from conftest import joint_path, joint_request, switch_step  # noqa: E402,I100
import numpy as np  # noqa: E402
from tlp_planner_ros.core.robot.model import panda_limits, RobotModel  # noqa: E402
import yaml  # noqa: E402

CENTRE = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.7, 0.5])
SPREAD = np.array([1.3, 0.45, 0.9, 0.5, 1.0, 0.5, 1.2])


def _poses(seed: int, count: int) -> list[np.ndarray]:
    """Draw holdable Panda poses inside the joint limits (with a margin)."""
    rng = np.random.default_rng(seed)
    robot = RobotModel.franka_panda()
    torque = panda_limits(robot).torque_upper
    lower = np.asarray(robot.position_lower) + 0.3
    upper = np.asarray(robot.position_upper) - 0.3
    zero = np.zeros((1, robot.dof))
    poses = []
    while len(poses) < count:
        q = np.clip(CENTRE + SPREAD * rng.uniform(-1.0, 1.0, robot.dof), lower, upper)
        if np.all(np.abs(robot.inverse_dynamics(q[None], zero, zero)[0]) <= 0.8 * torque):
            poses.append(q)
    return poses


def _parameters() -> dict:
    """Return the paper's parameters as node overrides."""
    path = os.path.join(ROOT, 'config', 'examples', 'paper_franka.yaml')
    with open(path) as handle:
        limits = yaml.safe_load(handle)['tlp_planner']['ros__parameters']['limits']
    return {f'limits.{kind}': value for kind, value in limits.items()}


def main() -> None:
    """Run the soak test and print its JSON summary."""
    from conftest import Harness
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--clients', type=int, default=4)
    parser.add_argument('--period', type=float, default=0.5)
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args()
    poses = _poses(args.seed, 400)
    harness = Harness(_parameters())
    stop = threading.Event()
    answers: dict[str, int] = {}
    lock = threading.Lock()
    try:
        trajectories = harness.subscribe(JointTrajectory, 'trajectory')
        statuses = harness.subscribe(String, 'status')
        harness.wait_matched(lambda: harness.node.count_subscribers(harness.name('status')))

        def client(index: int) -> None:
            rng = np.random.default_rng(1000 + index)
            while not stop.is_set():
                picks = rng.choice(len(poses), size=int(rng.integers(2, 5)), replace=False)
                response = harness.call(joint_request(np.array([poses[i] for i in picks])))
                with lock:
                    key = f'code {response.error_code}'
                    answers[key] = answers.get(key, 0) + 1

        threads = [threading.Thread(target=client, args=(i,), daemon=True)
                   for i in range(args.clients)]
        for thread in threads:
            thread.start()
        rng = np.random.default_rng(args.seed)
        start = poses[0]
        sent = 0
        ends = time.monotonic() + args.seconds
        while time.monotonic() < ends:
            motion = harness.node.motion
            here = (motion.state_at(harness.node.get_clock().now().nanoseconds)[0]
                    if motion is not None else poses[0])
            kind = rng.choice(['arm', 'stale', 'off'])
            first = {'arm': here, 'stale': start,
                     'off': here + 0.7 * np.eye(7)[int(rng.integers(7))]}[kind]
            goal = poses[int(rng.integers(1, len(poses)))]
            harness.publish(JointTrajectory, 'joint_path', joint_path([first, goal]))
            start, sent = goal, sent + 1
            time.sleep(args.period)
        stop.set()
        for thread in threads:
            thread.join(timeout=60.0)
        time.sleep(2.0)
        published = list(trajectories.messages)
        steps = [switch_step(before, after)
                 for before, after in zip(published[:-1], published[1:])]
        codes: dict[str, int] = {}
        for msg in statuses.messages:
            code = json.loads(msg.data)['code']
            codes[code] = codes.get(code, 0) + 1
        summary = {
            'seconds': args.seconds, 'clients': args.clients, 'topic_requests': sent,
            'published': len(published), 'status_codes': codes, 'service_answers': answers,
            'largest_step': max(steps, default=0.0),
            'steps_above_1e-6': [s for s in steps if s > 1e-6],
        }
    finally:
        stop.set()
        harness.close()
    print(json.dumps(summary, indent=2))


if __name__ == '__main__':
    main()
