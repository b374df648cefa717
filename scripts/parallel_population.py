#!/usr/bin/env python3
"""
Two processes against one on long paths: wall time, motion time, the joining window.

    . scripts/env.sh && python scripts/parallel_population.py [--seeds 2] [--out rows.json]

Plans each problem window by window in this process (``core.windows.plan_in_windows``)
and on two (``core.parallel.plan_in_parallel``), in the same run, the order alternating
from one problem to the next: ``--seeds`` random 7-axis splines
(``core.cases.random_spline_case``) on 24 000 grid points, moulds of 100 and 300 lines
and blades of 40 and 80 turns. Prints per problem the wall time of each, their ratio, the
motion times' difference, whether a joining window planned, and the largest excess over a
limit on the samples of each; then the totals.
"""

import argparse
import json
import time

from tlp_planner_ros.core import cases
from tlp_planner_ros.core.parallel import plan_in_parallel
from tlp_planner_ros.core.verify import excess, merged
from tlp_planner_ros.core.windows import plan_in_windows


def problems(seeds: int):
    """Yield (name, problem): long paths of each kind."""
    for seed in range(seeds):
        yield f'random spline {seed}', cases.random_spline_case(seed, grid_points=24_000)
    for lines in (100, 300):
        yield f'mould, {lines} lines', cases.mold_case(lines=lines)
    for turns in (40, 80):
        yield f'blade, {turns} turns', cases.blade_case(turns=turns)


def run(planner, problem) -> dict:
    """Plan ``problem`` with ``planner``; return its wall time, motion, join and excess."""
    started = time.perf_counter()
    chunks = [(chunk.trajectory.t[-1], chunk.verification, chunk.join, chunk.stop)
              for chunk in planner(problem)]
    return {'wall': time.perf_counter() - started, 'motion': chunks[-1][0],
            'joined': any(c[2] for c in chunks), 'stops': sum(c[3] for c in chunks),
            'excess': excess(merged([c[1] for c in chunks]))}


def main() -> None:
    """Run the population, print its rows and totals."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--seeds', type=int, default=2)
    parser.add_argument('--out', help='write the rows as JSON')
    args = parser.parse_args()
    rows = []
    print(f'{"problem":<18} {"one [s]":>8} {"two [s]":>8} {"ratio":>6} {"motion diff":>12} '
          f'{"joined":>6} {"stops":>5} {"excess one/two":>15}')
    for index, (name, problem) in enumerate(problems(args.seeds)):
        order = (('one', plan_in_windows), ('two', plan_in_parallel))
        results = {key: run(planner, problem)
                   for key, planner in (order if index % 2 == 0 else order[::-1])}
        one, two = results['one'], results['two']
        row = {'problem': name, 'one': one, 'two': two}
        rows.append(row)
        print(f'{name:<18} {one["wall"]:8.2f} {two["wall"]:8.2f} '
              f'{one["wall"] / two["wall"]:6.2f} {two["motion"] - one["motion"]:+12.2e} '
              f'{str(two["joined"]):>6} {one["stops"]:>2}/{two["stops"]:<2} '
              f'{one["excess"]:7.4f}/{two["excess"]:.4f}', flush=True)
    total_one = sum(r['one']['wall'] for r in rows)
    total_two = sum(r['two']['wall'] for r in rows)
    worst = max(abs(r['two']['motion'] / r['one']['motion'] - 1.0) for r in rows)
    print(f'total: one process {total_one:.1f} s, two {total_two:.1f} s '
          f'({total_one / total_two:.2f} x); motion times within {worst:.1e} (relative); '
          f'joined {sum(r["two"]["joined"] for r in rows)} of {len(rows)}')
    if args.out:
        with open(args.out, 'w') as handle:
            json.dump(rows, handle, indent=2)


if __name__ == '__main__':
    main()
