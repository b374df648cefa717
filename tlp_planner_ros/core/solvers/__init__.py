"""
The solvers of the linear programs behind one call: HiGHS and the interior-point method.

:func:`solve` takes a program (:class:`..programs.program.LinearProgram`), the options
(:class:`SolverOptions`) and what is known of its solution (a warm start, a guess, rows
known to bind) and returns an :class:`LpSolution`. HiGHS (:mod:`.highs`: the dual simplex
with lazy rows, warm starts, column scaling and retries) gives a vertex; the banded
interior-point method (:mod:`.interior_point`) gives a point at the optimum in a number of
iterations that does not grow with the grid, from which HiGHS finishes in a few pivots
(:mod:`.basis`), or which is the solution itself where only the optimum's values are
needed. When the method runs is the policy's (:mod:`.policy`); :data:`HIGHS_ONLY` never
runs it. :mod:`.diagnosis` says which limits make an infeasible program infeasible.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .base import INTERIOR_OPTIMAL, LpSolution, SolverOptions
from .highs import solve_highs, solve_once
from .interior_point import solve_interior
from .policy import HIGHS_ONLY, InteriorPointPolicy
from ..programs.program import LinearProgram
from ..stopping import StopCondition

__all__ = ['HIGHS_ONLY', 'INTERIOR_OPTIMAL', 'InteriorPointPolicy', 'LpSolution', 'solve',
           'SolverOptions']


def solve(lp: LinearProgram, options: SolverOptions = SolverOptions(),
          warm_start: Optional[LpSolution] = None,
          initial_point: Optional[np.ndarray] = None,
          seed_margin: Optional[float] = None,
          seed_rows: Optional[np.ndarray] = None,
          seed_basis: bool = False, interior: bool = False,
          stop: Optional[StopCondition] = None, vertex: bool = True,
          interior_rows: Optional[np.ndarray] = None) -> LpSolution:
    """
    Solve ``lp`` (a maximisation) with HiGHS, optionally after the interior-point method.

    The seeds (``warm_start``, ``initial_point``, ``seed_margin``, ``seed_rows``,
    ``seed_basis``) are those of :func:`.highs.solve_highs`: they change how fast the
    program is solved, never its optimum.

    With ``interior`` (a cold start with lazy rows), the banded interior-point method solves
    ``lp`` first, with the constants of ``options.interior``; HiGHS then starts from the
    rows nearly binding at its point and a basis guessed there with every binding row
    first, and usually finishes without an iteration. If the method does not converge,
    the program is solved as without it, from the other seeds. With ``vertex=False`` its
    converged point is the solution as it is (status :data:`INTERIOR_OPTIMAL`, no basis
    and no working set: nothing to warm start from), for a program whose optimum is only
    a linearisation point. ``interior_rows`` (a mask over the rows) starts the method on
    those rows only (:func:`.interior_point.solve_interior`'s ``rows``).

    ``stop`` (a deadline, a cancel request) bounds HiGHS's time by the deadline and is
    checked at every round and every interior iteration: PlanningStopped is raised when it
    says to stop.
    """
    if stop is not None:
        stop.check('a linear program')
    if interior and warm_start is None and options.lazy_rows:
        return _interior_first(lp, options, initial_point, seed_margin, seed_rows, seed_basis,
                               stop, vertex, interior_rows)
    return solve_highs(lp, options, warm_start, initial_point, seed_margin, seed_rows,
                       seed_basis, stop)


def _interior_first(lp: LinearProgram, options: SolverOptions,
                    initial_point: Optional[np.ndarray], seed_margin: Optional[float],
                    seed_rows: Optional[np.ndarray], seed_basis: bool,
                    stop: Optional[StopCondition], vertex: bool,
                    interior_rows: Optional[np.ndarray]) -> LpSolution:
    """Solve ``lp`` by the interior-point method, then HiGHS (see :func:`solve`)."""
    policy = options.interior
    inner = solve_interior(lp, policy, should_stop=None if stop is None else stop.reason,
                           rows=interior_rows)
    if not inner.converged and stop is not None:
        stop.check('the end of the interior-point method')
    note = f'interior point: {inner.iterations} iterations, {1e3 * inner.solve_time:.1f} ms'
    if interior_rows is not None:
        note += f' (started on {int(np.count_nonzero(interior_rows))} rows)'
    if inner.converged and not vertex:
        return LpSolution(status=INTERIOR_OPTIMAL, optimal=True, x=inner.x,
                          objective=float(lp.cost @ inner.x), iterations=0, basis=None,
                          solve_time=inner.solve_time, structure=lp.structure,
                          interior=note, interior_rows=inner.rows)
    if inner.converged:
        result = solve_once(lp, options, None, inner.x, policy.finish_margin, None, True,
                            binding=policy.finish_binding, stop=stop)
        result.solve_time += inner.solve_time
        if result.optimal:
            result.interior = note
            return result
        note += f', then HiGHS: {result.status}'
    else:
        note += f', not converged: {inner.reason}'
    result = solve(lp, options, None, initial_point, seed_margin, seed_rows, seed_basis,
                   stop=stop)
    result.solve_time += inner.solve_time
    result.interior = note
    return result
