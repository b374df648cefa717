"""The types of the solver interface: the options of a solve and what a solve returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .policy import InteriorPointPolicy

#: Status of a program solved by the interior-point method alone (no vertex)
INTERIOR_OPTIMAL = 'Optimal (interior point)'


@dataclass
class SolverOptions:
    """
    HiGHS settings, the row strategy, the seeds and the interior-point policy.

    ``algorithm``: 'simplex', 'ipm' or 'choose'; ``presolve`` for cold solves;
    ``time_limit`` [s] per program. ``lazy_rows``: solve with a working set of inequality
    rows and add the violated ones until none is (:func:`.highs.solve_highs`);
    ``row_tolerance`` is the violation, in the rows' scaled units, above which a row is
    added. ``coarse_factor``: the first programs of a plan are seeded with the rows that
    bind on every ``coarse_factor``-th grid point (0 or 1: no coarse grid);
    ``coarse_margin`` is the relative margin of a seed (slack relative to the size of the
    row's terms). ``seed_basis``: also start the seeded programs from a basis guessed at
    the seed (:func:`.basis.basis_at`). Seeds change how fast a program is solved, never
    its optimum. ``scale_columns``: equilibrate the columns here (:func:`.highs.column_scale`)
    and switch HiGHS's own scaling off (5 % faster on the reference cases). ``diagnose``:
    say which limits make an infeasible program infeasible (:mod:`.diagnosis`, an elastic
    program that can cost more than the plan); off, the diagnosis is left pending in the
    report for a caller that may not need it. ``overlap_seeds``: solve the coarse programs
    on a worker thread beside the fine ones (the results are the same). ``interior``: when
    the interior-point method runs (:class:`.policy.InteriorPointPolicy`;
    :data:`.policy.HIGHS_ONLY`: never).
    """

    algorithm: str = 'simplex'
    presolve: bool = True
    time_limit: float = 60.0
    threads: int = 1
    lazy_rows: bool = True
    row_tolerance: float = 1e-9
    max_rounds: int = 100
    coarse_factor: int = 8
    coarse_margin: float = 1e-2
    seed_basis: bool = True
    scale_columns: bool = True
    diagnose: bool = True
    overlap_seeds: bool = True
    interior: InteriorPointPolicy = field(default_factory=InteriorPointPolicy)


@dataclass
class LpSolution:
    """
    Result of one program: status, solution, and what is needed to warm start the next.

    ``working`` is the mask of the rows of the program that the solver saw last (all rows
    when rows are not lazy) and ``basis`` the final basis of that sub-program, whose row
    statuses follow ``order`` (the working rows in the order the solver holds them: rows
    added in later rounds come last). A warm start loads the rows in that order, so that the
    basis applies as it is (reading HiGHS's row statuses back into Python to reorder them
    cost 1-2 ms a program). ``interior`` describes the interior-point attempt, if any
    (its time is included in ``solve_time``). ``interior_rows``, for a point of the interior
    method alone (status :data:`INTERIOR_OPTIMAL`): the rows the method carried to its end
    (:attr:`.interior_point.InteriorSolution.rows`), a start for the next program of these
    rows.
    """

    status: str
    optimal: bool
    x: Optional[np.ndarray]
    objective: float
    iterations: int
    basis: object
    solve_time: float
    working: Optional[np.ndarray] = None
    structure: Optional[tuple] = None
    rounds: int = 1
    order: Optional[np.ndarray] = None
    interior: str = ''
    interior_rows: Optional[np.ndarray] = None
