"""
Peak memory of one planning call, measured in a fresh subprocess.

``python -m tlp_planner_ros.bench.memory METHOD GRID_POINTS`` builds the butterfly case on
GRID_POINTS points, imports the method's packages, then plans once and prints a JSON object:
the process's peak resident set size before and after the call (``VmHWM``, which also
counts native allocations such as HiGHS's, IPOPT's and the peers'), and the peak of Python
allocations during the call (``tracemalloc``, which sees numpy arrays but no native
memory). A subprocess keeps earlier runs from raising the high-water mark.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tracemalloc
from typing import Any, Optional

from ..offline.cli import peak_memory


def measure_here(method_name: str, grid_points: int) -> dict[str, Any]:
    """Plan once with ``method_name`` on the butterfly and return the memory figures."""
    from .methods import METHODS
    from .suite import butterfly

    method = METHODS[method_name]
    reason = method.skip_reason()
    if reason is not None:
        return {'method': method_name, 'grid_points': grid_points, 'skipped': reason}
    case = butterfly(grid_points)
    before = peak_memory()
    tracemalloc.start()
    attempt = method.run(case.problem)
    _, python_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    after = peak_memory()
    return {'method': method_name, 'grid_points': grid_points, 'feasible': attempt.feasible,
            'rss_before_mib': before, 'rss_peak_mib': after,
            'rss_increase_mib': max(0.0, after - before),
            'python_peak_mib': python_peak / 2.0 ** 20}


def measure_in_subprocess(method_name: str, grid_points: int,
                          timeout: Optional[float] = None) -> dict[str, Any]:
    """Run :func:`measure_here` in a new interpreter and return its figures."""
    command = [sys.executable, '-m', 'tlp_planner_ros.bench.memory', method_name,
               str(int(grid_points))]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                              check=False)
    except subprocess.TimeoutExpired:
        return {'method': method_name, 'grid_points': grid_points,
                'error': f'no result within {timeout} s'}
    lines = [line for line in done.stdout.splitlines() if line.startswith('{')]
    if done.returncode != 0 or not lines:
        tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
        return {'method': method_name, 'grid_points': grid_points,
                'error': f'exit {done.returncode}: {" | ".join(tail)}'}
    return json.loads(lines[-1])


def main(argv: Optional[list[str]] = None) -> int:
    """Command-line entry of the subprocess: METHOD GRID_POINTS."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print('usage: python -m tlp_planner_ros.bench.memory METHOD GRID_POINTS',
              file=sys.stderr)
        return 2
    print(json.dumps(measure_here(args[0], int(args[1]))))
    return 0


if __name__ == '__main__':
    sys.exit(main())
