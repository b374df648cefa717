"""
The machining benchmark: the long passes of :mod:`..core.cases`, planned by ``tlp_plan``.

``python -m tlp_planner_ros.bench.machining`` plans each pass (a mould raster, a 5-axis
blade, a Franka Cartesian seam; ``--cases mold-3h`` adds the three-hour mould) with TLP-ILM
and with the paper's LP baseline, each in a fresh ``tlp_plan`` process that writes the
trajectory file as it goes, and reports per run: grid points, windows, motion time,
planning time (the whole pipeline of every window), the process's wall time end to end,
how much faster than real time that is, the time to the first chunk, the peak resident
memory and the limit utilisation on the samples. A pass that TLP-ILM plans on two
processes (:mod:`..core.parallel`) is planned again on one: what the second process gives,
in the same run. It also plans a short version of each
pass in one window and in windows (what windowing costs) and draws the feedrate along the
start of the mould pass with its window commits marked. Results: ``bench/machining.json``,
``bench/MACHINING.md`` and ``bench/mold_feedrate.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from typing import Any, Optional, Sequence

from tqdm import tqdm

# the passes as tlp_plan request cases: (case, what it is)
CASES = {
    'mold': ({'name': 'mold', 'lines': 720}, '3-axis mould raster, 720 lines of 250 mm'),
    'mold-3h': ({'name': 'mold', 'lines': 2000}, '3-axis mould raster, 2000 lines of 250 mm'),
    'blade': ({'name': 'blade', 'turns': 120}, '5-axis blade, 120 turns (x, y, z, A, C)'),
    'seam': ({'name': 'seam', 'poses': 3000}, 'Franka Cartesian seam, 3000 poses'),
}
# passes that fit in one window, planned in one window and in windows
SHORT = {'mold': {'name': 'mold', 'lines': 12}, 'blade': {'name': 'blade', 'turns': 4},
         'seam': {'name': 'seam', 'poses': 3000}}
METHODS = ('tlp', 'lp')
# passes the LP baseline plans in one window (they fit in one: at most 200 000 grid points)
ONE_WINDOW_LP = ('blade', 'seam')
# the paper's Table I: the LP baseline's motion time over TLP's, as a saving
PAPER_SAVING = {'mold': 0.328, 'blade': 0.126}


def run_plan(case: dict, method: str, directory: str, window_points: Optional[int] = None,
             keep_trajectory: bool = True, processes: Optional[int] = None) -> dict[str, Any]:
    """Run ``tlp_plan`` on ``case`` in a new process; return its summary and wall time."""
    stem = os.path.join(directory, f'{case["name"]}_{method}_{window_points}_{processes}')
    request = f'{stem}.yaml'
    with open(request, 'w') as handle:
        json.dump({'case': case, 'method': method}, handle)  # JSON is YAML
    command = [sys.executable, '-m', 'tlp_planner_ros.offline.cli', request,
               '--json', f'{stem}.json', '--trajectory', f'{stem}.npz']
    if window_points is not None:
        command += ['--window-points', str(window_points)]
    if processes is not None:
        command += ['--processes', str(processes)]
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - started
    row: dict[str, Any] = {'case': case, 'method': method, 'window_points': window_points,
                           'wall_time': wall, 'exit': done.returncode}
    try:
        with open(f'{stem}.json') as handle:
            row.update(json.load(handle))
    except (OSError, ValueError):
        tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
        row.update(feasible=False, message=f'exit {done.returncode}: {" | ".join(tail)}')
    if os.path.exists(f'{stem}.npz'):
        row['trajectory_bytes'] = os.path.getsize(f'{stem}.npz')
        if not keep_trajectory:
            os.remove(f'{stem}.npz')
    return row


def feedrate_plot(path: str, lines: int = 12, window_points: int = 2000) -> dict[str, Any]:
    """Plot the feedrate along a short mould pass, windowed and in one window; mark commits."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    from ..core.cases import mold_case
    from ..core.planner import plan
    from ..core.windows import plan_in_windows, WindowOptions

    problem = mold_case(lines=lines)
    chunks = list(plan_in_windows(problem, windows=WindowOptions(window_points)))
    whole = plan(problem)
    figure, axis = plt.subplots(figsize=(11, 3.6))
    one = whole.trajectory
    axis.plot(one.t, np.linalg.norm(one.qd, axis=1), color='0.6', linewidth=2.2,
              label=f'one window, T = {one.duration:.2f} s')
    for chunk in chunks:
        samples = chunk.trajectory
        axis.plot(samples.t, np.linalg.norm(samples.qd, axis=1), linewidth=0.9,
                  label='windows' if chunk.index == 0 else None, color='tab:blue')
        if not chunk.final:
            axis.axvline(samples.t[-1], color='tab:red', linewidth=0.7, linestyle=':')
    axis.axvline(np.nan, color='tab:red', linewidth=0.7, linestyle=':', label='window commit')
    axis.axhline(problem.limits.feedrate, color='k', linestyle='--', linewidth=0.8)
    axis.set_xlabel('time [s]')
    axis.set_ylabel('feedrate [mm/s]')
    motion = chunks[-1].trajectory.t[-1]
    axis.set_title(f'{problem.name}: {len(chunks)} windows, T = {motion:.2f} s '
                   f'({(motion / one.duration - 1.0):+.3%} against one window)')
    axis.legend(loc='lower right', fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return {'windows': len(chunks), 'motion_time': motion, 'one_window': one.duration}


def markdown(report: dict[str, Any]) -> str:
    """Return the report as Markdown tables."""
    machine = report['machine']
    if isinstance(machine, dict):
        machine = (f'{machine.get("cpu")}, {machine.get("cores")} cores, Python '
                   f'{machine.get("python")}, commit {machine.get("commit")}')
    out = ['# Machining benchmark', '',
           f'{report["date"]}, {machine}; `python -m tlp_planner_ros.bench.'
           'machining`. Each run is a fresh `tlp_plan` process writing its trajectory (NPZ, '
           '1 kHz) as it goes. *x real time*: motion time over the wall time of the process. '
           '*Utilisation*: the largest value / limit on the samples.', '',
           '| Pass | Method | Processes | Grid points | Windows | Motion time [s] | '
           'Planning [s] | Wall [s] | x real time | First output [s] | Peak memory [MiB] | '
           'Utilisation |', '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for row in report['rows']:
        if not row.get('feasible'):
            out.append(f'| {row["pass"]} | {row["method"]} | | | | {row.get("message", "")} '
                       '| | | | | | |')
            continue
        use = max((v for v in row['utilisation'].values()
                   if v is not None and v > 0.0 and v < 10.0), default=float('nan'))
        out.append(f'| {row["pass"]} | {row["method"]} | {row.get("processes", 1)} | '
                   f'{row["grid_points"]} | '
                   f'{row.get("windows", 1)} | {row["motion_time"]:.1f} | '
                   f'{row["planning_time"]:.1f} | {row["wall_time"]:.1f} | '
                   f'{row["motion_time"] / row["wall_time"]:.1f} | '
                   f'{row["first_output_time"]:.3f} | {row["peak_memory"]:.0f} | {use:.4f} |')
    out += ['', '| Pass | TLP-ILM [s] | LP baseline [s] | saved by TLP-ILM | the paper |',
            '|---|---|---|---|---|']
    for name, saving in report['savings'].items():
        paper = PAPER_SAVING.get(name.split('-')[0])
        out.append(f'| {name} | {saving["tlp"]:.3f} | {saving["lp"]:.3f} | '
                   f'{saving["saved"]:.3%} | {"" if paper is None else f"{paper:.1%}"} |')
    out += ['', 'Two processes against one (TLP-ILM, the same run):', '',
            '| Pass | Wall, one process [s] | two [s] | speed-up | motion time difference |',
            '|---|---|---|---|---|']
    for name, pair in report.get('processes', {}).items():
        out.append(f'| {name} | {pair["one"]:.1f} | {pair["two"]:.1f} | '
                   f'{pair["one"] / pair["two"]:.2f} | {pair["difference"]:+.1e} |')
    out += ['', 'Windows against one window (TLP-ILM, passes that fit in one):', '',
            '| Pass | Grid points | Windows | Motion time, windows [s] | one window [s] | '
            'difference | utilisation difference |', '|---|---|---|---|---|---|---|']
    for row in report['one_window']:
        out.append(f'| {row["pass"]} | {row["grid_points"]} | {row["windows"]} | '
                   f'{row["windowed"]:.4f} | {row["one_window"]:.4f} | '
                   f'{row["difference"]:+.3%} | {row["utilisation_difference"]:.1e} |')
    out += [''] + list(report.get('notes', [])) if report.get('notes') else []
    if report.get('plot'):
        out += ['', f'![feedrate along the mould pass]({os.path.basename(report["plot"])})']
    return '\n'.join(out) + '\n'


def _utilisation_difference(first: dict, second: dict) -> float:
    """Return the largest difference of the two runs' limit utilisations."""
    kinds = set(first['utilisation']) & set(second['utilisation'])
    return max((abs(first['utilisation'][k] - second['utilisation'][k]) for k in kinds
                if first['utilisation'][k] is not None
                and second['utilisation'][k] is not None), default=0.0)


def run(names: Sequence[str], directory: str, log=print, plot: Optional[str] = None,
        keep: bool = False) -> dict[str, Any]:
    """Run the passes ``names``, the one-window comparison and the plot; return the report."""
    from .report import machine
    rows, savings, single, pairs = [], {}, [], {}
    # TLP-ILM on the default processes (two where the pass is long), then on one
    jobs = [(name, method, processes) for name in names for method in METHODS
            for processes in ((None, 1) if method == 'tlp' else (None,))]
    with tqdm(total=len(jobs) + len(SHORT), unit='run', delay=2.0, disable=None) as bar:
        for name, method, processes in jobs:
            # the LP baseline has no ILM: from a window's moving start its (6) is often
            # infeasible, so it plans in one window where the pass fits in one
            one = method == 'lp' and name in ONE_WINDOW_LP
            default = next((r for r in rows if r['pass'] == name and r['method'] == method),
                           None)
            if processes == 1 and (default is None or default.get('processes', 1) != 2):
                bar.update()
                continue  # the pass plans on one process anyway
            row = run_plan(CASES[name][0], method, directory, keep_trajectory=keep,
                           window_points=0 if one else None, processes=processes)
            row['pass'] = name
            if processes == 1 and row.get('feasible') and default.get('feasible'):
                pairs[name] = {'one': row['wall_time'], 'two': default['wall_time'],
                               'difference': default['motion_time'] - row['motion_time']}
            rows.append(row)
            log(f'{name:<8} {method:<4} {row.get("processes", "")} ' + (
                f'T = {row["motion_time"]:.1f} s in {row["wall_time"]:.1f} s, '
                f'{row.get("windows")} windows, first output {row["first_output_time"]:.3f} s,'
                f' peak {row["peak_memory"]:.0f} MiB' if row.get('feasible')
                else row.get('message', '')))
            bar.update()
        for name in names:
            done = {}  # each method's first run: on the default processes
            for r in rows:
                if r['pass'] == name and r.get('feasible'):
                    done.setdefault(r['method'], r)
            if 'tlp' in done and 'lp' in done:
                savings[name] = {'tlp': done['tlp']['motion_time'],
                                 'lp': done['lp']['motion_time'],
                                 'saved': 1.0 - done['tlp']['motion_time']
                                 / done['lp']['motion_time']}
        for name, case in SHORT.items():
            windowed = run_plan(case, 'tlp', directory, window_points=1000,
                                keep_trajectory=False)
            whole = run_plan(case, 'tlp', directory, window_points=0, keep_trajectory=False)
            bar.update()
            if not (windowed.get('feasible') and whole.get('feasible')):
                log(f'{name:<8} one-window comparison failed: {windowed.get("message")} / '
                    f'{whole.get("message")}')
                continue
            single.append({'pass': name, 'grid_points': whole['grid_points'],
                           'windows': windowed['windows'],
                           'windowed': windowed['motion_time'],
                           'one_window': whole['motion_time'],
                           'difference': windowed['motion_time'] / whole['motion_time'] - 1.0,
                           'utilisation_difference': _utilisation_difference(windowed, whole)})
            log(f'{name:<8} windows {windowed["motion_time"]:.4f} s, one window '
                f'{whole["motion_time"]:.4f} s ({single[-1]["difference"]:+.3%})')
    report = {'date': time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime()),
              'machine': machine(), 'rows': rows, 'savings': savings, 'one_window': single,
              'processes': pairs}
    if plot:
        report['plot'] = plot
        report['plot_figures'] = feedrate_plot(plot)
    return report


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the machining benchmark; write the JSON, Markdown and plot."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--cases', default='mold,blade,seam',
                        help=f'comma-separated subset of {",".join(CASES)}')
    parser.add_argument('--out', default='bench/machining.json')
    parser.add_argument('--results', default='bench/MACHINING.md')
    parser.add_argument('--plot', default='bench/mold_feedrate.png')
    parser.add_argument('--keep', metavar='DIR', help='keep the requests, summaries and '
                        'trajectories in DIR (default: a temporary directory)')
    args = parser.parse_args(argv)
    names = [name for name in args.cases.split(',') if name]
    unknown = [name for name in names if name not in CASES]
    if unknown:
        parser.error(f'unknown case(s) {unknown}; choose from {list(CASES)}')
    with tempfile.TemporaryDirectory() as scratch:
        directory = args.keep or scratch
        os.makedirs(directory, exist_ok=True)
        report = run(names, directory, log=lambda text: tqdm.write(text, file=sys.stdout),
                     plot=args.plot or None, keep=bool(args.keep))
    with open(args.out, 'w') as handle:
        json.dump(report, handle, indent=2)
    with open(args.results, 'w') as handle:
        handle.write(markdown(report))
    tqdm.write(f'wrote {args.out} and {args.results}', file=sys.stdout)
    return 0


if __name__ == '__main__':
    sys.exit(main())
