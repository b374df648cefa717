"""
``tlp_bench``: run the benchmark of issue 5 and write the JSON report, RESULTS.md and plots.

``tlp_bench`` (full run: writes ``bench/report.json``, ``bench/RESULTS.md`` and
``bench/*.png``), ``tlp_bench --quick`` (a smoke test in under two minutes, written to
``outputs/bench-quick/`` unless told otherwise), ``tlp_bench --markdown REPORT.json``
(rebuild the Markdown from a report). Same as ``python -m tlp_planner_ros.bench``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import datetime
import json
import os
import sys
import time
from typing import Any, Callable, Optional, Sequence

import numpy as np
from tqdm import tqdm

from . import plots, report, suite
from .memory import measure_in_subprocess
from .methods import Attempt, METHODS

SECTIONS = ('cases', 'acceleration', 'start', 'grid', 'memory', 'plots')

METHOD_NOTES = {
    'TLP-ILM': 'the core planner, default options (`PlannerOptions()`: 10 ILM steps, '
               'oscillation removal, velocity and second-order rows at interval '
               'midpoints in the third-order programs; its (6), only a linearisation point, '
               'without midpoint rows, where they make the optimum degenerate), on the '
               'sampled path.',
    'TLP-ILM, HiGHS only': 'the core planner as TLP-ILM, with the interior-point method off '
                           '(`SolverOptions(interior=HIGHS_ONLY)`): every program by HiGHS.',
    'LP baseline [2]': "the core's program (12): a-bar from (6) (TLP's, without midpoint "
                       'rows), then one third-order LP with f a^(-1/2) replaced by '
                       'f a-bar^(-1/2); raw profile.',
    'second-order (6)': "the core's program (6) alone (no jerk limit): the lower bound on "
                        "motion time in the core's discretisation (with midpoint velocity "
                        'and second-order rows); profile mapped as piecewise-linear a.',
    'copp-py': "a `copp.Robot` holding the same samples (`append_s`, `set_q` with q'''),"
               ' `add_velocity_limits` / `add_acceleration_limits` / `add_jerk_limits`, the '
               'feedrate as raw first-order bounds (`constraints.add_constraint_1st`), torque '
               "as the core's inverse-dynamics rows (`constraints.add_constraint_2nd`); then "
               '`solver.topp2_ra.solve`, `solver.topp3_lp.solve` linearised at that profile, '
               'and `solver.topp3_lp.solve` again linearised at its own (a, b) '
               '(`b_linearization`), `num_stationary_max=1`. Its node profile (a, b) is timed '
               'with `Profile.third_order(s, a, b)` (b piecewise linear; its constant-jerk '
               "rest intervals, a_1 = 1.5 h b_1, are the core's model). No midpoint "
               'rows (copp has none).',
    'toppra': "`algorithm.TOPPRA` with `solver_wrapper='seidel'` on the grid, a geometric "
              'path returning the same samples at the grid points, '
              '`constraint.JointVelocityConstraint` and `JointAccelerationConstraint` '
              '(interpolation scheme), the feedrate as a first-order bound and torque as the '
              "core's rows (canonical linear constraints). Its s-dot at the grid points is "
              'timed with `Profile.second_order(s, a, diff(a) / (2 h))` (a piecewise linear); '
              'a start acceleration cannot be imposed.',
    'IPOPT on (5)': "problem (5) in the core's third-order discretisation (a, b at the grid "
                    'points, c per interval, rows at both ends of each interval, midpoint '
                    'velocity and second-order rows, the same rest-end model, and every other '
                    'interval traversable, a_j + h_j b_j >= 0, so that a >= 0 between grid '
                    'points) with the exact '
                    "sqrt(a) (r a + s b + t c) <= f, CasADi `nlpsol('ipopt')` (MUMPS), "
                    "started from the LP baseline and run to IPOPT's convergence; its (a, b) "
                    'timed with `Profile.third_order`. Planning time includes the LP start, '
                    'building the CasADi problem and the solve.',
}

PLOT_NOTES = {
    'butterfly_feedrate.png': 'TLP feedrate along the butterfly, grid points classified by '
                              'the limit that binds there (Fig. 4(a)-(b)).',
    'butterfly_profiles.png': 'feedrate and tangential jerk against time for TLP, LP and '
                              'IPOPT (Fig. 4(c)-(d)).',
    'acceleration_sweep.png': 'motion time against the acceleration limit (Fig. 4(e)).',
    'start_feedrate_sweep.png': 'motion time and feasibility against the start feedrate '
                                '(Fig. 4(f)).',
    'franka_limits.png': 'Franka joint torques and jerks of TLP against their limits.',
    'planning_time_vs_grid.png': 'planning time against N for every method.',
}


@dataclass
class Settings:
    """What to run and how often (see :func:`full_settings` and :func:`quick_settings`)."""

    mode: str
    seeds: list[int]
    repeats: int
    warmup: int
    slow_repeats: int
    slow_warmup: int
    grid_sizes: list[int]
    grid_repeats: int
    accelerations: list[float]
    start_fractions: list[float]
    memory_grid: int
    memory_methods: list[str]
    methods: list[str] = field(default_factory=lambda: list(METHODS))
    cases: list[str] = field(default_factory=lambda: ['butterfly', 'franka', 'random'])
    sections: list[str] = field(default_factory=lambda: list(SECTIONS))
    case_grid: int = 1000
    random_grid: int = 1001
    sweep_grid: int = 1000
    run_budget: float = 120.0


def full_settings() -> Settings:
    """Return the full benchmark: 10 seeds, 5 repeats, N up to 16000."""
    return Settings(mode='full', seeds=list(range(10)), repeats=5, warmup=1, slow_repeats=2,
                    slow_warmup=0, grid_sizes=[250, 500, 1000, 2000, 4000, 8000, 16000],
                    grid_repeats=3, accelerations=suite.default_accelerations(),
                    start_fractions=[i / 10.0 for i in range(11)], memory_grid=16000,
                    memory_methods=list(METHODS))


def quick_settings() -> Settings:
    """Return the smoke test: 2 seeds, few repeats, small N, few sweep points."""
    return Settings(mode='quick', seeds=[0, 1], repeats=2, warmup=0, slow_repeats=1,
                    slow_warmup=0, grid_sizes=[250, 500, 1000], grid_repeats=1,
                    accelerations=suite.default_accelerations()[1::2],
                    start_fractions=[0.0, 0.5, 1.0], memory_grid=1000,
                    memory_methods=['tlp'])


def _counts(method_name: str, settings: Settings, grid: bool = False) -> tuple[int, int]:
    """Return (warmup, repeats) for a method."""
    if METHODS[method_name].slow:
        return settings.slow_warmup, settings.slow_repeats
    if grid:
        return settings.warmup, settings.grid_repeats
    return settings.warmup, settings.repeats


def _predicted(history: list[tuple[int, float]], size: int) -> Optional[float]:
    """Extrapolate a method's planning time to ``size`` points from its last two sizes."""
    if len(history) < 2:
        return None
    (n0, t0), (n1, t1) = history[-2:]
    if n1 <= n0 or t0 <= 0.0 or t1 <= 0.0:
        return None
    exponent = max(1.0, float(np.log(t1 / t0) / np.log(n1 / n0)))
    return t1 * (size / n1) ** exponent


def _run_cases(cases: Sequence[suite.Case], settings: Settings, rows: list[dict],
               log: Callable[[str], None], grid: bool = False
               ) -> dict[tuple, Optional[Attempt]]:
    """
    Measure every method on every case, append the rows, return the last attempts.

    The methods' runs on a case are interleaved (:func:`suite.measure_together`). In the
    grid sweep (``grid``) each method is measured on its own: a method whose planning time
    extrapolated from its two previous sizes exceeds ``settings.run_budget`` is not run on
    the larger grids (its row says so), and runs predicted above a tenth of the budget get
    no warm-up and one measured run.
    """
    attempts: dict[tuple, Optional[Attempt]] = {}
    history: dict[str, list[tuple[int, float]]] = {}
    with tqdm(total=len(cases), unit='case', delay=2.0, leave=False,
              disable=None) as bar:
        for case in cases:
            _run_case(case, settings, rows, log, grid, attempts, history)
            bar.update()
    return attempts


def _run_case(case: suite.Case, settings: Settings, rows: list[dict],
              log: Callable[[str], None], grid: bool,
              attempts: dict[tuple, Optional[Attempt]],
              history: dict[str, list[tuple[int, float]]]) -> None:
    """Measure every method on ``case`` (see :func:`_run_cases`)."""
    size = int(case.problem.grid_points)
    if grid:  # (measurement, when it began) per method
        measurements = []
        for name in settings.methods:
            began = time.perf_counter()
            measurements.append((_grid_measurement(name, case, settings,
                                                   history.get(name, [])), began))
    else:
        began = time.perf_counter()
        plan = [(METHODS[name], *_counts(name, settings)) for name in settings.methods]
        measurements = [(item, began) for item in suite.measure_together(plan, case)]
    for name, (measurement, began) in zip(settings.methods, measurements):
        item = suite.row(measurement)
        if grid and item['feasible'] and item['planning_time_median']:
            history.setdefault(name, []).append((size, item['planning_time_median']))
        rows.append(item)
        attempts[(case.case, case.seed, repr(sorted(case.params.items())), name)] = \
            measurement.attempt
        if item['skipped']:
            status = f'skipped ({item["message"]})'
        elif item['error']:
            status = f'ERROR {item["error"]}'
        elif item['feasible']:
            status = (f'T = {item["motion_time"]:.4f} s, planning median '
                      f'{1e3 * item["planning_time_median"]:.1f} ms')
        else:
            status = f'infeasible: {item["message"][:100]}'
        params = {k: v for k, v in case.params.items() if k != 'window'}
        log(f'  {case.case:<21} seed={case.seed!s:<4} {name:<13} {params} {status} '
            f'[{time.perf_counter() - began:.1f} s]')


def _grid_measurement(name: str, case: suite.Case, settings: Settings,
                      history: list[tuple[int, float]]) -> suite.Measurement:
    """Measure one method on one grid size within the run budget (see _run_cases)."""
    method = METHODS[name]
    warmup, repeats = _counts(name, settings, grid=True)
    guess = _predicted(history, int(case.problem.grid_points))
    if guess is not None and guess > settings.run_budget:
        return suite.Measurement(
            method, case, None, [], [],
            skipped=f'not run: about {guess:.0f} s per run extrapolated from the '
            f'smaller grids, over the budget of {settings.run_budget:.0f} s')
    if guess is not None and guess > 0.1 * settings.run_budget:
        warmup, repeats = 0, 1
    return suite.measure(method, case, warmup, repeats)


def run_benchmark(settings: Settings, log: Callable[[str], None] = print,
                  plot_dir: Optional[str] = None) -> dict[str, Any]:
    """Run the benchmark described by ``settings``; return the report (and write plots)."""
    started = time.perf_counter()
    chosen = [METHODS[name] for name in settings.methods]
    for method in chosen:
        reason = method.skip_reason()
        log(f'{method.label}: ' + (f'skipped ({reason})' if reason else
                                   f'{method.distribution} {method.version}'))
    log('warm-up')
    suite.warm_up(chosen, log)
    rows: list[dict] = []
    kept: dict[str, Any] = {}
    if 'cases' in settings.sections:
        cases = []
        if 'butterfly' in settings.cases:
            cases.append(suite.butterfly(settings.case_grid))
        if 'franka' in settings.cases:
            cases.append(suite.franka(settings.case_grid))
        if 'random' in settings.cases:
            cases += [suite.random_spline(seed, settings.random_grid)
                      for seed in settings.seeds]
        log('reference cases')
        attempts = _run_cases(cases, settings, rows, log)
        for case in cases:
            if case.case in ('butterfly', 'franka'):
                key = repr(sorted(case.params.items()))
                kept[case.case] = (case, {name: attempts.get((case.case, None, key, name))
                                          for name in settings.methods})
    if 'acceleration' in settings.sections:
        log('acceleration sweep')
        _run_cases(suite.acceleration_sweep(settings.accelerations, settings.sweep_grid),
                   settings, rows, log, grid=True)
    if 'start' in settings.sections:
        log('start-feedrate sweep')
        _run_cases(suite.start_feedrate_sweep(settings.start_fractions, settings.sweep_grid),
                   settings, rows, log, grid=True)
    if 'grid' in settings.sections:
        log('grid-size sweep')
        _run_cases(suite.grid_sweep(settings.grid_sizes), settings, rows, log, grid=True)
    memory = []
    if 'memory' in settings.sections:
        log(f'peak memory at N = {settings.memory_grid} (one subprocess per method)')
        ran = {r['method'] for r in rows if r['case'] == 'grid-sweep'
               and r['grid_points'] == settings.memory_grid and not r['skipped']}
        for name in settings.memory_methods:
            if name not in settings.methods:
                continue
            if 'grid' in settings.sections and name not in ran:
                memory.append({'method': name, 'grid_points': settings.memory_grid,
                               'skipped': 'not run at this grid size in the sweep'})
                log(f'  {name:<13} skipped (not run at N = {settings.memory_grid})')
                continue
            figures = measure_in_subprocess(name, settings.memory_grid)
            memory.append(figures)
            log(f'  {name:<13} {figures}')
    result = {
        'meta': {
            'date': datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC'),
            'mode': settings.mode,
            'machine': report.machine(),
            'command': 'tlp_bench' + (' --quick' if settings.mode == 'quick' else ''),
            'warmup': settings.warmup,
            'repeats': settings.repeats,
            'slow_repeats': settings.slow_repeats,
            'grid_repeats': settings.grid_repeats,
            'seeds': settings.seeds,
            'start_acceleration_fraction': suite.START_ACCELERATION_FRACTION,
            'methods': {m.name: {'label': m.label, 'package': m.distribution,
                                 'version': m.version, 'skipped': m.skip_reason()}
                        for m in chosen},
            'method_notes': METHOD_NOTES,
            'plots': {},
        },
        'rows': rows,
        'memory': memory,
    }
    result['summary'] = report.summarise(rows)
    result['grid_fit'] = {'planning_time': report.fit_growth(rows),
                          'solve_time': report.fit_growth(rows, 'solve_time_median')}
    if plot_dir is not None and 'plots' in settings.sections:
        log('plots')
        result['meta']['plots'] = _plots(kept, rows, result, plot_dir, log)
    result['meta']['elapsed'] = time.perf_counter() - started
    return result


def _plots(kept: dict[str, Any], rows: list[dict], result: dict, directory: str,
           log: Callable[[str], None]) -> dict[str, str]:
    """Write every plot whose data exist; return file name -> description."""
    written = {}
    labels = {name: method.label for name, method in METHODS.items()}

    def attempt_ok(attempt: Optional[Attempt]) -> bool:
        return attempt is not None and attempt.feasible and attempt.trajectory is not None

    jobs = []
    if 'butterfly' in kept:
        case, attempts = kept['butterfly']
        if attempt_ok(attempts.get('tlp')) and attempts['tlp'].profile is not None:
            jobs.append(('butterfly_feedrate.png', lambda p, a=attempts['tlp'], c=case:
                         plots.butterfly_feedrate(a, c.problem, p)))
        chosen = {n: attempts.get(n) for n in ('tlp', 'lp', 'ipopt')
                  if attempt_ok(attempts.get(n))}
        if chosen:
            jobs.append(('butterfly_profiles.png', lambda p, a=chosen, c=case:
                         plots.butterfly_profiles(a, labels, c.problem, p)))
    if 'franka' in kept:
        case, attempts = kept['franka']
        if attempt_ok(attempts.get('tlp')):
            jobs.append(('franka_limits.png', lambda p, a=attempts['tlp'], c=case:
                         plots.franka_limits(a, c.problem, p)))
    if any(r['case'] == 'acceleration-sweep' for r in rows):
        jobs.append(('acceleration_sweep.png', lambda p: plots.acceleration_sweep(rows, p)))
    if any(r['case'] == 'start-feedrate-sweep' for r in rows):
        jobs.append(('start_feedrate_sweep.png',
                     lambda p: plots.start_feedrate_sweep(rows, p)))
    if any(r['case'] == 'grid-sweep' for r in rows):
        jobs.append(('planning_time_vs_grid.png', lambda p: plots.planning_time_vs_grid(
            rows, result['grid_fit']['planning_time'], p)))
    for name, job in jobs:
        try:
            job(plots.output_path(directory, name))
            written[name] = PLOT_NOTES[name]
            log(f'  wrote {os.path.join(directory, name)}')
        except Exception as error:  # noqa: B902 - a failed plot must not lose the report
            log(f'  plot {name} failed: {type(error).__name__}: {error}')
    return written


def write_outputs(result: dict, out: str, markdown_path: Optional[str]) -> None:
    """Write the JSON report and the Markdown generated from it."""
    directory = os.path.dirname(os.path.abspath(out))
    os.makedirs(directory, exist_ok=True)
    result['meta']['report_path'] = os.path.relpath(out, os.path.dirname(
        os.path.abspath(markdown_path)) if markdown_path else directory)
    with open(out, 'w', encoding='utf-8') as handle:
        json.dump(result, handle, indent=1, allow_nan=False, default=str)
    if markdown_path:
        os.makedirs(os.path.dirname(os.path.abspath(markdown_path)), exist_ok=True)
        with open(markdown_path, 'w', encoding='utf-8') as handle:
            handle.write(report.markdown(result))


def _parser() -> argparse.ArgumentParser:
    """Return the command-line parser."""
    parser = argparse.ArgumentParser(
        prog='tlp_bench', description='Benchmark TLP-ILM against its baselines and peers '
        '(issue 5): JSON report, Markdown table and plots.')
    parser.add_argument('--quick', action='store_true',
                        help='smoke test: 2 seeds, few repeats, small grids (< 2 minutes)')
    parser.add_argument('--out', help='JSON report (default bench/report.json, '
                        'outputs/bench-quick/report.json with --quick)')
    parser.add_argument('--results', help='Markdown table (default bench/RESULTS.md, next to '
                        'the report with --quick); "-" for none')
    parser.add_argument('--plots', help='directory of the PNG plots (default bench/, next to '
                        'the report with --quick); "-" for none')
    parser.add_argument('--methods', help='comma-separated subset of ' + ','.join(METHODS))
    parser.add_argument('--sections', help='comma-separated subset of ' + ','.join(SECTIONS))
    parser.add_argument('--seeds', type=int, help='number of random seeds (0, 1, ...)')
    parser.add_argument('--repeats', type=int, help='measured runs per case and method')
    parser.add_argument('--markdown', metavar='REPORT',
                        help='only rebuild the Markdown (--results) from an existing report')
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run ``tlp_bench``."""
    args = _parser().parse_args(argv)
    settings = quick_settings() if args.quick else full_settings()
    default_dir = os.path.join('outputs', 'bench-quick') if args.quick else 'bench'
    out = args.out or os.path.join(default_dir, 'report.json')
    here = os.path.dirname(out) or '.'
    results = args.results or os.path.join(here if args.quick else default_dir, 'RESULTS.md')
    plot_dir = args.plots or (here if args.quick else default_dir)
    results = None if results == '-' else results
    plot_dir = None if plot_dir == '-' else plot_dir
    if args.markdown:
        with open(args.markdown, encoding='utf-8') as handle:
            loaded = json.load(handle)
        with open(results or 'RESULTS.md', 'w', encoding='utf-8') as handle:
            handle.write(report.markdown(loaded))
        return 0
    if args.methods:
        names = [n.strip() for n in args.methods.split(',') if n.strip()]
        unknown = [n for n in names if n not in METHODS]
        if unknown:
            print(f'tlp_bench: unknown method(s) {unknown}; choose from {list(METHODS)}',
                  file=sys.stderr)
            return 2
        settings.methods = names
    if args.sections:
        settings.sections = [s.strip() for s in args.sections.split(',') if s.strip()]
    if args.seeds is not None:
        settings.seeds = list(range(args.seeds))
    if args.repeats is not None:
        settings.repeats = args.repeats
    result = run_benchmark(settings, log=lambda text: tqdm.write(text, file=sys.stdout),
                           plot_dir=plot_dir)
    write_outputs(result, out, results)
    print(f'wrote {out}' + (f' and {results}' if results else ''), flush=True)
    return 0
