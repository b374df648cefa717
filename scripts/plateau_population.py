#!/usr/bin/env python3
"""
The plateau population: what oscillation removal does on random feedrate-limited paths.

    . scripts/env.sh && python scripts/plateau_population.py [--seeds 16] [--out rows.json]

Plans, with TLP-ILM at the defaults, ``--seeds`` natural quintic splines through 6-13
random points in [-100, 100]^3 mm at random limits around the mould's (feedrate 25-100
mm/s, acceleration 250-1000 mm/s^2, jerk 3 000-30 000 mm/s^3; 2 000 grid points), the
butterfly, a 4-line mould raster and a 2-turn blade, and prints per problem: the motion
time, the plateaus found and replaced, the time spent removing oscillations, the whole
planning time and the largest excess over a limit on the samples (``core.verify``), then
the totals. Compare two versions of the oscillation removal on the same seeds with
``--out`` and a diff of the files.
"""

import argparse
import json
import time

import numpy as np

from tlp_planner_ros.core import cases, planner
from tlp_planner_ros.core.limits import Limits
from tlp_planner_ros.core.paths.spline import random_spline_path
from tlp_planner_ros.core.planner import plan, PlannerOptions
from tlp_planner_ros.core.problem import PlanningProblem
from tlp_planner_ros.core.verify import excess


def problems(seeds: int):
    """Yield (name, problem): the random splines, then the reference feedrate cases."""
    for seed in range(seeds):
        rng = np.random.default_rng(1000 + seed)
        path = random_spline_path(rng, waypoints=int(rng.integers(6, 14)), dof=3, low=-100.0,
                                  high=100.0)
        limits = Limits.symmetric(3, acceleration=500.0 * rng.uniform(0.5, 2.0),
                                  jerk=10000.0 * rng.uniform(0.3, 3.0),
                                  feedrate=50.0 * rng.uniform(0.5, 2.0),
                                  axis_names=('x', 'y', 'z'))
        yield f'spline {seed}', PlanningProblem(path=path, limits=limits, grid_points=2000,
                                                name=f'spline {seed}')
    yield 'butterfly', cases.butterfly_case()
    yield 'mould, 4 lines', cases.mold_case(lines=4)
    yield 'blade, 2 turns', cases.blade_case(turns=2)


def main() -> None:
    """Plan the population; print one row per problem and the totals."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seeds', type=int, default=16)
    parser.add_argument('--out', help='write the rows as JSON here')
    args = parser.parse_args()
    spent = [0.0]
    remove = planner.remove_oscillations

    def timed(*positional, **named):
        started = time.perf_counter()
        try:
            return remove(*positional, **named)
        finally:
            spent[0] += time.perf_counter() - started

    planner.remove_oscillations = timed  # the planner's own call, timed
    rows = {}
    for name, problem in problems(args.seeds):
        spent[0] = 0.0
        result = plan(problem, PlannerOptions())
        plateaus = result.plateaus or []
        rows[name] = {'feasible': result.feasible,
                      'motion_time': result.motion_time if result.feasible else None,
                      'plateaus': len(plateaus),
                      'replaced': sum(plateau.replaced for plateau in plateaus),
                      'oscillation_time': spent[0], 'planning_time': result.planning_time,
                      'excess': excess(result.verification) if result.feasible else None}
        row = rows[name]
        print(f'{name:16s} T = {row["motion_time"]:.9f} s, plateaus {row["plateaus"]} '
              f'({row["replaced"]} replaced), oscillation removal '
              f'{row["oscillation_time"]:.3f} s of {row["planning_time"]:.3f} s, '
              f'excess {row["excess"]:.1e}', flush=True)
    total = {key: sum(row[key] for row in rows.values())
             for key in ('plateaus', 'replaced', 'oscillation_time', 'planning_time')}
    print(f'total: {total["replaced"]} of {total["plateaus"]} plateaus replaced, '
          f'oscillation removal {total["oscillation_time"]:.2f} s of '
          f'{total["planning_time"]:.2f} s')
    if args.out:
        with open(args.out, 'w') as handle:
            json.dump(rows, handle, indent=1)


if __name__ == '__main__':
    main()
