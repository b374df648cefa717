"""
``tlp_plan``: plan from a request file offline (no ROS needed) and write the results.

    tlp_plan REQUEST.yaml|PATH.npz [--json SUMMARY.json] [--trajectory TRAJECTORY.npz|.csv]
             [--method tlp|lp|second-order] [--grid-points N] [--plot PLOT.png]

The JSON summary holds ``feasible``, ``message``, ``motion_time``, ``planning_time`` (the
whole pipeline), ``grid_points``, ``ilm_steps``, ``utilisation`` (per kind, from the same
verification the service reports) and ``method``, plus diagnostics. The exit status is 0
for a plan, 1 for an infeasible problem and 2 for invalid input.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import json
import sys
from typing import Optional, Sequence

EXIT_OK = 0
EXIT_INFEASIBLE = 1
EXIT_INVALID = 2


def _parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    parser = argparse.ArgumentParser(
        prog='tlp_plan', description='Plan a jerk-limited time-optimal trajectory along a path '
        '(TLP-ILM) from a YAML request or a sampled path (NPZ).')
    parser.add_argument('request', help='request file: .yaml/.yml, or .npz sampled path')
    parser.add_argument('--json', metavar='SUMMARY.json', help='write the summary as JSON')
    parser.add_argument('--trajectory', metavar='FILE',
                        help='write the sampled trajectory (.npz: t, q, qd, qdd; or .csv)')
    parser.add_argument('--method', choices=('tlp', 'lp', 'second-order'),
                        help="planning method (default: the request's, else tlp)")
    parser.add_argument('--grid-points', type=int, metavar='N',
                        help="grid points (default: the request's)")
    parser.add_argument('--plot', metavar='PLOT.png',
                        help='write a plot of feedrate, accelerations and jerks')
    return parser


def _summary_text(summary: dict) -> str:
    """Readable lines for the terminal."""
    lines = [summary['message']]
    if summary['feasible']:
        lines.append(f"motion time    {summary['motion_time']:.4f} s")
        lines.append(f"planning time  {summary['planning_time'] * 1e3:.1f} ms "
                     f"({summary['grid_points']} grid points, method {summary['method']}, "
                     f"{summary['ilm_steps']} ILM steps)")
        for kind, value in summary['utilisation'].items():
            if value is not None:
                lines.append(f'{kind:<19}{value:.4f}')
    return '\n'.join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``tlp_plan``."""
    args = _parser().parse_args(argv)
    from .core.planner import plan
    from .core.request import load_request, write_trajectory
    try:
        problem, options = load_request(args.request)
        if args.method:
            options = replace(options, method=args.method)
        if args.grid_points:
            options = replace(options, grid_points=args.grid_points)
        result = plan(problem, options)
    except (ValueError, FileNotFoundError) as error:
        print(f'tlp_plan: invalid request: {error}', file=sys.stderr)
        if args.json:
            with open(args.json, 'w') as handle:
                json.dump({'feasible': False, 'message': f'invalid request: {error}',
                           'method': args.method or 'tlp'}, handle, indent=2)
        return EXIT_INVALID
    summary = result.summary()
    summary['name'] = problem.name
    summary['joint_names'] = list(problem.limits.axis_names)
    print(_summary_text(summary))
    if args.json:
        with open(args.json, 'w') as handle:
            json.dump(summary, handle, indent=2)
    if result.feasible and args.trajectory:
        write_trajectory(args.trajectory, result.trajectory, list(problem.limits.axis_names))
    if result.feasible and args.plot:
        from .plotting import plot_trajectory
        plot_trajectory(result.trajectory, problem.limits, args.plot,
                        title=f'{problem.name}: {result.message}')
    return EXIT_OK if result.feasible else EXIT_INFEASIBLE


if __name__ == '__main__':
    sys.exit(main())
