#!/usr/bin/env python3
"""
The window population: how often windows from a moving state have a plan, and what it costs.

    . scripts/env.sh && python scripts/window_population.py [--seeds 8] [--out rows.json]

Plans in windows (``core.windows.plan_in_windows``, TLP-ILM at the defaults) ``--seeds``
random 7-axis splines (``core.cases.random_spline_case``, 3 000 grid points, windows of
1 000), the Franka case on 3 000 grid points, a 24-line mould, a 4-turn blade, and the
node's long-path wave (``core.cases.wave_waypoints``: 3 000 joint waypoints, six waves
on three joints) at the Panda's own limits and at the paper's, on one and
two grid points per waypoint, with the node's window options. Prints per problem: the
windows, the stops (a window with no plan from the moving state: the motion stops where
the window before ends), the planning time, the motion time and the largest excess over a
limit on the samples, then the totals. Compare two versions with ``--out`` and a diff.
"""

import argparse
from dataclasses import replace
import json
import os
import time

from tlp_planner_ros.core import cases
from tlp_planner_ros.core.planner import PlannerOptions
from tlp_planner_ros.core.verify import excess
from tlp_planner_ros.core.windows import plan_in_windows, WindowOptions
import yaml

#: The paper's Franka limits, as the node takes them
PAPER_FILE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                          'config', 'examples', 'paper_franka.yaml')


def _node_problems():
    """Yield (name, problem, options, windows) of the wave as the node plans it."""
    from tlp_planner_ros.core.problem import BoundaryState
    from tlp_planner_ros.core.robot.model import RobotModel
    from tlp_planner_ros.online.chunks import long_path_problem
    from tlp_planner_ros.ros.parameters import build_config, defaults, PANDA_ARM_JOINTS
    from tlp_planner_ros.ros.planning import request_settings

    robot = RobotModel.load(None, list(PANDA_ARM_JOINTS))
    with open(PAPER_FILE) as handle:
        limits = yaml.safe_load(handle)['tlp_planner']['ros__parameters']['limits']
    paper = {f'limits.{kind}': value for kind, value in limits.items()}
    for name, overrides in (('Panda limits', {}), ("paper's limits", paper)):
        values = defaults()
        values.update(overrides)
        config = build_config(values, robot)
        settings = request_settings(config)
        for per_waypoint in (1, 2):
            options = replace(config.chunks, points_per_waypoint=per_waypoint)
            problem, _, _ = long_path_problem(robot, cases.wave_waypoints(3000),
                                              BoundaryState(), settings, options)
            yield (f'wave, {name}, {per_waypoint}/waypoint', problem, settings.on_grid(),
                   config.chunks.windows)


def problems(seeds: int):
    """Yield (name, problem, planner options, window options)."""
    options, windows = PlannerOptions(), WindowOptions(window_points=1000)
    for seed in range(seeds):
        yield f'spline {seed}', cases.random_spline_case(seed, 3000), options, windows
    yield 'franka', cases.franka_case(3000), options, windows
    yield 'mould, 24 lines', cases.mold_case(lines=24), options, WindowOptions()
    yield 'blade, 4 turns', cases.blade_case(turns=4), options, WindowOptions()
    yield from _node_problems()


def main() -> None:
    """Plan the population in windows; print one row per problem and the totals."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seeds', type=int, default=8)
    parser.add_argument('--out', help='write the rows as JSON here')
    args = parser.parse_args()
    rows = {}
    for name, problem, options, windows in problems(args.seeds):
        started = time.perf_counter()
        chunks = list(plan_in_windows(problem, options, windows))
        worst = max(excess(chunk.verification) for chunk in chunks)
        rows[name] = {'windows': sum(not chunk.stop for chunk in chunks),
                      'stops': sum(chunk.stop for chunk in chunks),
                      'planning_time': time.perf_counter() - started,
                      'motion_time': chunks[-1].trajectory.duration, 'excess': worst}
        row = rows[name]
        print(f'{name:34s} {row["windows"]:3d} windows, {row["stops"]} stops, planned in '
              f'{row["planning_time"]:6.2f} s, T = {row["motion_time"]:.6f} s, excess '
              f'{row["excess"]:.1e}', flush=True)
    total = {key: sum(row[key] for row in rows.values())
             for key in ('windows', 'stops', 'planning_time')}
    print(f'total: {total["stops"]} stops in {total["windows"]} windows, planned in '
          f'{total["planning_time"]:.1f} s')
    if args.out:
        with open(args.out, 'w') as handle:
            json.dump(rows, handle, indent=1)


if __name__ == '__main__':
    main()
