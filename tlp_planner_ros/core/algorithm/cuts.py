"""
Rows between grid points: the limits held inside the intervals of the last program's profile.

The programs impose their rows at the grid points; between them a limit can bulge over
(:mod:`..constraints.between`). :func:`with_cuts` adds a row wherever a profile exceeds a
limit between grid points (or comes near one), and :func:`between_grid_points` solves the
last program again with those rows, warm started, until its profile exceeds none.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .profiles import profile_of, split_third, stops
from .runner import Runner
from .safeguards import floored
from ..constraints.between import BetweenGridPoints
from ..programs.floors import FLOOR_LABEL
from ..programs.program import LinearProgram
from ..solvers import LpSolution
from ..stopping import StopCondition
from ..timing.profile import Profile


def between_grid_points(runner: Runner, between: Optional[BetweenGridPoints],
                        lp: LinearProgram, result: LpSolution, passes: int = 1
                        ) -> tuple[LinearProgram, LpSolution, int]:
    """
    Return the program with the rows added, ``result`` with them held, and their count.

    Each pass adds the rows :meth:`.constraints.between.BetweenGridPoints.cuts` finds the
    profile violates and solves the program again, warm started from the last basis with
    those rows added to it (a few dual simplex pivots); after a point of the interior
    method, by the method, and should it not converge, by HiGHS from a basis guessed at
    the last point (a cold start took 14 508 iterations, 4.8 s, on a 2 000-point window of
    the Panda at the paper's limits; so 154). Up to ``passes`` passes (one: the
    rows found at (7)'s profile are in (10) already, and on the benchmark cases a second
    pass found 0-13 rows whose removal changed the 1 kHz utilisation by at most 2e-5); a
    pass whose program fails (which cannot happen in exact arithmetic unless the boundary
    state itself breaks a limit inside its interval) keeps the last solution, and the
    verification of the samples reports what is left. A pass whose profile stops where the
    last one moved (the new rows pushed it to a = 0 inside an interval: a butterfly stretch
    with a moving goal) is solved again with a floor on a (:func:`.safeguards.floored`, in
    the shape of the last profile); failing that the last solution is kept. The count
    excludes floor rows.
    """
    if between is None:
        return lp, result, _cut_rows(lp)
    model = runner.model
    for attempt in range(1, passes + 1):
        extended, fresh = with_cuts(between, lp, *split_third(model, result.x))
        if fresh is None:
            break
        tighter = runner.run(f'rows between grid points {attempt} ({fresh.sum()})', extended,
                             guess=result.x, margin=runner.options.interior.finish_margin,
                             rows=fresh)
        if not tighter.optimal:
            break
        if stops(model, tighter, extended) and not stops(model, result, lp):
            found = floored(runner, extended, split_third(model, result.x)[0],
                            f'rows between grid points {attempt}')
            if found is None or stops(model, found[1], found[0]):
                break
            extended, tighter, _ = found
        lp, result = extended, tighter
    return lp, result, _cut_rows(lp)


class Tightening:
    """
    A plan's last program and its solution, to hold its limits at more points afterwards.

    The planner checks the samples of the plan, which fall between the fractions of the
    intervals the rows between grid points hold (:mod:`..constraints.between`); where a
    sample exceeds a limit, :meth:`at` adds the rows at those samples' points and solves
    the program again as a pass of :func:`between_grid_points` does, warm started, instead
    of planning again on a refined grid.
    """

    def __init__(self, runner: Runner, lp: LinearProgram, solution: LpSolution) -> None:
        """Keep the runner (its warm start), the last program and its solution."""
        self.runner, self.lp, self.solution = runner, lp, solution

    def at(self, points: Optional[BetweenGridPoints], stop: Optional[StopCondition]
           ) -> Optional[Profile]:
        """
        Return the profile with the limits held at ``points`` too, None if nothing changed.

        ``points`` (None: none) are on the program's time scale; ``stop`` bounds the solve
        (PlanningStopped). A solve that fails keeps the last solution (None).
        """
        self.runner.stop = stop
        lp, result, _ = between_grid_points(self.runner, points, self.lp, self.solution)
        if result is self.solution:
            return None
        self.lp, self.solution = lp, result
        return profile_of(self.runner.model, result, lp)


def _cut_rows(lp: LinearProgram) -> int:
    """Return the number of rows appended to ``lp`` for limits between grid points."""
    floors = [index for index, label in enumerate(lp.labels) if label == FLOOR_LABEL]
    if not floors:
        return lp.appended
    return lp.appended - int(np.isin(lp.row_label[lp.row_label.size - lp.appended:],
                                     floors).sum())


def with_cuts(between: Optional[BetweenGridPoints], lp: LinearProgram, a: np.ndarray,
              b: np.ndarray, near: float = 0.0, per_interval: float = np.inf
              ) -> tuple[LinearProgram, Optional[np.ndarray]]:
    """
    Return ``lp`` with rows cutting off the profile (a, b) between grid points, and a mask.

    The mask marks the new rows the profile violates (None if there is none); without any
    new row, ``lp`` itself. With ``near`` (a fraction of the limit) rows are added wherever
    the profile comes that close to a limit between grid points, violated or not
    (:meth:`.constraints.between.BetweenGridPoints.rows_near`), unless that gives more than
    ``per_interval`` rows per grid interval: a profile along a limit over most of the path
    (the Franka case's jerk: 5 321 rows within a tenth of a limit) has its own rows at the
    grid points there, and then gets only the rows it violates.
    """
    found = None if between is None else between.rows_near(a, b, lp, near)
    if (found is not None and near > 0.0
            and found[1].size > per_interval * (lp.structure[1] - 1)):
        found = between.rows_near(a, b, lp, 0.0)
    if found is None:
        return lp, None
    rows, violated = found
    extended = lp.with_rows(*rows)
    fresh = np.zeros(extended.matrix.shape[0], dtype=bool)
    fresh[lp.matrix.shape[0]:] = violated
    return extended, fresh if fresh.any() else None
