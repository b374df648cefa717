"""
``tlp_plan``: plan from a request file offline (no ROS needed), or through a running node.

    tlp_plan REQUEST.yaml|PATH.npz [--json SUMMARY.json] [--trajectory TRAJECTORY.npz|.csv]
             [--method tlp|lp|second-order] [--grid-points N] [--window-points N]
             [--plot PLOT.png]
    tlp_plan REQUEST.yaml --service [/tlp_planner/plan] [--timeout S]
             [--velocity-scaling F] [--acceleration-scaling F] [--jerk-scaling F]
             [--torque-scaling F] [--json ...] [--trajectory ...] [--plot ...]

The JSON summary holds ``feasible``, ``message``, ``motion_time``, ``planning_time`` (the
whole pipeline), ``grid_points``, ``ilm_steps``, ``utilisation`` (per kind, from the same
verification the service reports) and ``method``, plus diagnostics, ``windows``,
``first_output_time`` (to the first samples) and ``peak_memory`` (the process's peak
resident set, MiB).

A path of more than :data:`AUTO_WINDOW_POINTS` grid points is planned window by window
(:func:`.core.windows.plan_in_windows`, ``--window-points`` to choose, 0 for one window):
samples go to the trajectory file as each window commits them, memory is bounded by the
window, and a progress bar shows on a terminal for plans over two seconds. On two
processes (``--processes``, :func:`.core.parallel.plan_in_parallel`) a worker plans the
second half of a path of more than :data:`.core.parallel.PARALLEL_MIN_POINTS` grid points;
``processes`` in the summary says how many planned, ``peak_memory`` then adds the
worker's. The exit status is 0 for a plan, 1 for an infeasible problem, 2 for invalid input
and 4 for an internal error (a bug: the traceback is printed).

With ``--service`` the request goes to the PlanTrajectory service of a running
``tlp_planner_node`` (see :mod:`.client`): the node's limits (its parameters) times the
scaling factors (``--*-scaling``, or ``scaling:`` in the file) apply, and the summary adds
the service round-trip time. rclpy is imported only in this mode. Exit status 3 when the
service cannot be reached or does not answer within ``--timeout``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import json
import os
import sys
from typing import Optional, Sequence

EXIT_OK = 0
EXIT_INFEASIBLE = 1
EXIT_INVALID = 2
EXIT_INTERNAL = 4
EXIT_UNREACHABLE = 3

#: Paths with more grid points are planned window by window unless --window-points says:
#: one window of 10 000 points peaks near 250 MiB, and below it one window is as fast or
#: faster (the Franka seam, 6 000 points: 6.8 s in one window, 14.2 s in windows).
AUTO_WINDOW_POINTS = 10_000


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
    parser.add_argument('--window-points', type=int, metavar='N',
                        help='grid points per window of a long path (default: windows of '
                        f'2000 above {AUTO_WINDOW_POINTS} grid points; 0: one window)')
    parser.add_argument('--processes', type=int, choices=(1, 2), metavar='P',
                        help='processes for the windows of a long path (default: 2 on a '
                        'machine with two cores or more; 1: this one only)')
    parser.add_argument('--refine-rounds', type=int, metavar='R',
                        help='rounds of grid refinement where the samples exceed a limit by '
                        "more than 0.2 %% (default: the request's, else 3; 0: none)")
    parser.add_argument('--reject-excess', type=float, metavar='F',
                        help='report a plan infeasible whose samples still exceed a limit by '
                        'more than this fraction (default 0.05; 0: never, warn only)')
    parser.add_argument('--plot', metavar='PLOT.png',
                        help='write a plot of feedrate, accelerations and jerks')
    service = parser.add_argument_group('planning through a running node')
    service.add_argument('--service', nargs='?', const='/tlp_planner/plan', metavar='NAME',
                         help='call the PlanTrajectory service NAME of a running '
                         'tlp_planner_node (default /tlp_planner/plan) instead of planning '
                         'here')
    service.add_argument('--timeout', type=float, default=30.0, metavar='S',
                         help='seconds to wait for the service and its answer (default 30)')
    for kind in ('velocity', 'acceleration', 'jerk', 'torque'):
        service.add_argument(f'--{kind}-scaling', type=float, metavar='F',
                             help=f"scale the node's {kind} limits by F in (0, 1]")
    return parser


def _summary_text(summary: dict) -> str:
    """Readable lines for the terminal."""
    lines = [summary['message']]
    if summary['feasible']:
        lines.append(f"motion time    {summary['motion_time']:.4f} s")
        steps = f", {summary['ilm_steps']} ILM steps" if 'ilm_steps' in summary else ''
        lines.append(f"planning time  {summary['planning_time'] * 1e3:.1f} ms "
                     f"({summary['grid_points']} grid points, method {summary['method']}"
                     f'{steps})')
        for kind, value in summary['utilisation'].items():
            if value is not None:
                lines.append(f'{kind:<19}{value:.4f}')
    return '\n'.join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``tlp_plan``."""
    args = _parser().parse_args(argv)
    if args.service:
        return _service_main(args)
    from ..core.planner import plan
    from .request import load_request, write_trajectory
    try:
        problem, options = load_request(args.request)
        if args.method:
            options = replace(options, method=args.method)
        if args.grid_points:
            options = replace(options, grid_points=args.grid_points)
        if args.refine_rounds is not None:
            options = replace(options, refine_rounds=args.refine_rounds)
        if args.reject_excess is not None:
            options = replace(options, reject_excess=args.reject_excess or None)
        options.validate()
        windows = _windows(problem, options, args.window_points)
        if windows is not None:
            return _windowed_main(args, problem, options, windows)
        result = plan(problem, options)
    except (ValueError, FileNotFoundError) as error:
        print(f'tlp_plan: invalid request: {error}', file=sys.stderr)
        if args.json:
            with open(args.json, 'w') as handle:
                json.dump({'feasible': False, 'message': f'invalid request: {error}',
                           'method': args.method or 'tlp'}, handle, indent=2)
        return EXIT_INVALID
    except Exception as error:  # noqa: B902 - a bug, not the user's input: say so, exit 4
        import traceback
        traceback.print_exc(file=sys.stderr)
        print(f'tlp_plan: internal error ({type(error).__name__}: {error}); please report it '
              'with the request file', file=sys.stderr)
        return EXIT_INTERNAL
    summary = result.summary()
    summary.update(windows=1, first_output_time=result.planning_time,
                   peak_memory=peak_memory())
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
                        title=f'{problem.name}: {result.message}', robot=problem.robot)
    return EXIT_OK if result.feasible else EXIT_INFEASIBLE


def peak_memory(children: bool = False) -> float:
    """
    Return this process's peak resident set size so far, MiB; with its children's.

    Linux's ``VmHWM`` (the high-water mark of this address space) where available:
    ``ru_maxrss`` keeps the parent's peak across fork and exec, so a ``tlp_plan`` started by
    a large process would report that process's figure. Elsewhere ``ru_maxrss`` (KiB).
    ``children`` adds the largest peak of the child processes that have ended (the worker
    of a plan on two processes): an upper bound of the two at once.
    """
    import resource
    extra = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0 if children \
        else 0.0
    try:
        with open('/proc/self/status', encoding='ascii') as handle:
            for line in handle:
                if line.startswith('VmHWM:'):
                    return float(line.split()[1]) / 1024.0 + extra
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0 + extra


def _windows(problem, options, window_points: Optional[int]):
    """Return the WindowOptions to plan with, or None for one window (a short path)."""
    from ..core.planner import problem_grid
    from ..core.windows import MAX_PATH_POINTS, WindowOptions
    if window_points is None:
        if problem_grid(problem, options, MAX_PATH_POINTS).size <= AUTO_WINDOW_POINTS:
            return None
        return WindowOptions()
    if window_points == 0:
        return None
    windows = WindowOptions(window_points=window_points)
    windows.validate()
    return windows


def _windowed_main(args: argparse.Namespace, problem, options, windows) -> int:
    """Plan window by window, writing the samples to ``--trajectory`` as they come."""
    from tqdm import tqdm

    from ..core.parallel import plan_in_parallel
    from ..core.planner import problem_grid
    from ..core.windows import MAX_PATH_POINTS, plan_in_windows, Progress, WindowFailed
    from .plotting import plot_trajectory, Thinned
    from .writers import open_writer

    names = list(problem.limits.axis_names) or [f'axis{i}' for i in range(problem.path.dof)]
    points = problem_grid(problem, options, MAX_PATH_POINTS).size
    progress = Progress(grid_points=points)
    writer = open_writer(args.trajectory, names) if args.trajectory else None
    thinned = Thinned() if args.plot else None
    failure = None
    bar = tqdm(total=points - 1, unit='pt', desc='tlp_plan', delay=2.0, leave=False,
               file=sys.stderr, disable=None)
    two = (args.processes or (2 if (os.cpu_count() or 1) >= 2 else 1)) == 2
    processes = 1  # 2 once a joining window shows that a worker planned
    try:
        for chunk in (plan_in_parallel if two else plan_in_windows)(problem, options, windows):
            processes = 2 if chunk.join else processes
            progress.add(chunk)
            bar.update(chunk.commit - chunk.first)
            if writer is not None:
                writer.write(chunk.trajectory)
            if thinned is not None:
                thinned.add(chunk.trajectory)
    except WindowFailed as error:
        failure = error
    except BaseException:
        if writer is not None:
            writer.discard()
        raise
    finally:
        bar.close()
    summary = {'feasible': failure is None, 'method': options.method, 'name': problem.name,
               'grid_points': points, 'windows': progress.windows,
               'motion_time': progress.motion_time if failure is None else None,
               'planning_time': progress.planning_time,
               'first_output_time': progress.first_output_time,
               'samples': progress.samples, 'peak_memory': peak_memory(children=True),
               'processes': processes,
               'utilisation': progress.verification.as_dict() if progress.verification
               else {}, 'joint_names': names}
    if failure is not None:
        if writer is not None:
            writer.discard()
        summary['message'] = f'infeasible: {failure}'
    else:
        if writer is not None:
            writer.close()
        summary['message'] = (f'planned in {progress.windows} windows of at most '
                              f'{windows.window_points} grid points')
    print(_summary_text(summary))
    if summary['feasible']:
        print(f'windows        {progress.windows}, first output after '
              f'{progress.first_output_time * 1e3:.1f} ms, peak memory '
              f"{summary['peak_memory']:.0f} MiB")
    if args.json:
        with open(args.json, 'w') as handle:
            json.dump(summary, handle, indent=2)
    if failure is None and thinned is not None:
        plot_trajectory(thinned.trajectory(), problem.limits, args.plot, robot=problem.robot,
                        title=f'{problem.name}: {summary["message"]} (every '
                        f'{thinned.stride}. sample)')
    return EXIT_OK if failure is None else EXIT_INFEASIBLE


def _service_main(args: argparse.Namespace) -> int:
    """Plan through a running node's service: ``tlp_plan REQUEST.yaml --service``."""
    from ..ros.client import call, load_service_request, response_summary, sampled_trajectory
    from ..ros.client import summary_text
    scaling = {kind: getattr(args, f'{kind}_scaling')
               for kind in ('velocity', 'acceleration', 'jerk', 'torque')}
    try:
        built = load_service_request(args.request, scaling, args.method, args.grid_points)
    except (ValueError, FileNotFoundError) as error:
        print(f'tlp_plan: invalid request: {error}', file=sys.stderr)
        return EXIT_INVALID
    if built.ignored:
        print(f'tlp_plan: note: {", ".join(built.ignored)} of the request file are not sent; '
              'the node plans with its own parameters', file=sys.stderr)
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    import threading
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('tlp_plan_client', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        response, round_trip = call(node, args.service, built.request, args.timeout)
    except (TimeoutError, RuntimeError) as error:
        print(f'tlp_plan: {error}', file=sys.stderr)
        return EXIT_UNREACHABLE
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        spinner.join(timeout=5.0)
    summary = response_summary(response, round_trip)
    summary['name'] = built.name
    summary['service'] = args.service
    print(summary_text(summary))
    if args.json:
        with open(args.json, 'w') as handle:
            json.dump(summary, handle, indent=2)
    if not response.success:
        return EXIT_INVALID if response.error_code == 1 else EXIT_INFEASIBLE
    trajectory = sampled_trajectory(response)
    names = list(response.trajectory.joint_names)
    if args.trajectory:
        from .request import write_trajectory
        write_trajectory(args.trajectory, trajectory, names)
    if args.plot:
        from .plotting import plot_trajectory
        limits = built.problem.limits.scaled(**{kind: value or 1.0
                                                for kind, value in _factors(built).items()})
        plot_trajectory(trajectory, limits, args.plot, title=f'{built.name} via '
                        f'{args.service}: {response.message} (jerk by finite differences; '
                        'limits of the request file)', joint_names=names)
    return EXIT_OK


def _factors(built) -> dict:
    """Return the scaling factors sent in a request (0 meaning 1)."""
    return {kind: getattr(built.request, f'{kind}_scaling') or 1.0
            for kind in ('velocity', 'acceleration', 'jerk', 'torque')}


if __name__ == '__main__':
    sys.exit(main())
