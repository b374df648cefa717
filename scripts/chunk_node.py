#!/usr/bin/env python3
"""
A long joint path through the node's topic: the time to the first chunk and the steps.

    . scripts/env.sh && python scripts/chunk_node.py [--waypoints 3000] [--runs 3]

Starts the ``tlp_planner`` node in this process at its defaults (the Panda's own limits;
``--paper``: the paper's Franka limits; ``--start-margin``: its ``chunk_start_margin``),
sends a joint path of ``--waypoints`` waypoints on ``~/joint_path`` (``--path seam``: the
IK of the Franka seam of ``core.cases``, a gluing seam 0.5 mm per pose; ``--path wave``:
10.7 rad of joint travel with six waves on three joints) and
records every message on ``~/trajectory`` and ``~/status``. Prints one JSON document per
run: the time from the request to the first chunk, the chunks, the points of the largest
message, the chunks late for their splice (each a stop), the largest step where a
controller switches from one chunk to the next
(position, velocity, acceleration; quintic Hermite, as joint_trajectory_controller), the
motion time, the wall time to the last chunk, the largest use of a limit on the chunks'
samples and how many chunks held their limits by rows at their samples (no time for a grid
round).
"""

import argparse
import json
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'test', 'ros'))

from conftest import (joint_path, PAPER_PARAMETERS, point_ns, stamp_ns,  # noqa: E402,I100
                      switch_step, wait_last_chunk)
import numpy as np  # noqa: E402


def main() -> None:
    """Send the long path ``--runs`` times (one node each); print the figures."""
    from conftest import Harness
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory
    from tlp_planner_ros.core.cases import franka_seam_case, wave_waypoints

    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--waypoints', type=int, default=3000)
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--path', choices=('seam', 'wave'), default='wave')
    parser.add_argument('--paper', action='store_true',
                        help="the paper's Franka limits (config/examples/paper_franka.yaml)")
    parser.add_argument('--start-margin', type=float, help='chunk_start_margin (the '
                        "default: the node's)")
    args = parser.parse_args()
    if args.path == 'seam':
        waypoints = np.asarray(franka_seam_case(args.waypoints - 1).path.waypoints)
    else:
        waypoints = wave_waypoints(args.waypoints)
    for run in range(args.runs):
        overrides = dict(PAPER_PARAMETERS) if args.paper else {}
        if args.start_margin is not None:
            overrides['chunk_start_margin'] = args.start_margin
        harness = Harness(overrides or None)
        try:
            trajectories = harness.subscribe(JointTrajectory, 'trajectory')
            statuses = harness.subscribe(String, 'status')
            harness.wait_matched(lambda: harness.node.count_subscribers(harness.name('status')))
            sent = time.monotonic()
            harness.publish(JointTrajectory, 'joint_path', joint_path(waypoints))
            lines = wait_last_chunk(statuses, timeout=600.0)
            messages = list(trajectories.messages)
            steps = [switch_step(a, b) for a, b in zip(messages[:-1], messages[1:])]
            end = (point_ns(messages[-1])[-1] - stamp_ns(messages[0])) * 1e-9
            print(json.dumps({
                'run': run, 'path': args.path, 'waypoints': len(waypoints),
                'chunks': len(messages),
                'codes': [line['code'] for line in lines],
                'first_chunk_after': trajectories.times[0] - sent,
                'last_chunk_after': trajectories.times[-1] - sent,
                'largest_message_points': max(len(m.points) for m in messages),
                'largest_step': max(steps) if steps else 0.0,
                'late_chunks': sum(line['message'].count('was late for its splice')
                                   for line in lines),
                'motion_time': end,
                'largest_use': max((value for line in lines
                                    for kind, value in (line['utilisation'] or {}).items()
                                    if value is not None and kind != 'feedrate_overshoot'),
                                   default=None),
                'held_by_rows': sum('held by rows' in line['message'] for line in lines),
                'grid_skipped': sum('refinement skipped' in line['message']
                                    for line in lines),
                'last_message': lines[-1]['message'][:160]}), flush=True)
        finally:
            harness.close()


if __name__ == '__main__':
    main()
