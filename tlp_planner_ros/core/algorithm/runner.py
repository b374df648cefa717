"""
Programs solved one after another: warm starts, interior-point starts, records, failures.

A :class:`Runner` solves the programs of one plan in sequence. A program of the shape of
the last vertex (or one that extends it) is warm started from its basis; a program of the
rows of the last interior point starts the method on the rows near binding there. Every
solve is recorded (:class:`.results.SolveRecord`), and a failure becomes a result with an
infeasibility report (:meth:`Runner.fail`).
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .results import InfeasibilityReport, ProfileResult, SolveRecord
from ..programs.grid import GridModel
from ..programs.program import continues, LinearProgram
from ..solvers import INTERIOR_OPTIMAL, LpSolution, solve, SolverOptions
from ..solvers.diagnosis import diagnose_infeasibility, Violation
from ..solvers.interior_point import rows_to_start
from ..stopping import StopCondition


class Runner:
    """Solves programs in sequence, keeping the last basis for warm starts."""

    def __init__(self, model: GridModel, options: SolverOptions,
                 stop: Optional[StopCondition] = None) -> None:
        self.model = model
        self.options = options
        self.stop = stop
        self.solves: list[SolveRecord] = []
        self._last: Optional[LpSolution] = None
        # the last point of the interior method alone, whose rows start the next program
        # of the same rows (see run)
        self._last_point: Optional[LpSolution] = None
        # every cold start by the interior method alone, its point the solution
        # (third-order mode 'point' of the policy, set by solve_tlp once (7) was solved so)
        self.points_only = False
        # (6) with its moving ends fixed, infeasible: the failure reported if the plan
        # fails later (see solve_tlp)
        self.first_failure: Optional[tuple[str, LinearProgram, LpSolution]] = None

    def run(self, name: str, lp: LinearProgram, guess: Optional[np.ndarray] = None,
            margin: Optional[float] = None, rows: Optional[np.ndarray] = None,
            interior: bool = False, vertex: bool = True) -> LpSolution:
        """
        Solve ``lp``, warm started when it has the shape of the previous program.

        ``guess`` (a point in the program's variables) seeds the working set otherwise,
        with ``margin`` as in :func:`.solvers.solve`; ``interior``: try the interior-point
        method first (cold starts only), and with ``vertex=False`` take its point as the
        solution (no basis to warm start from). ``rows`` joins the working set (warm
        started: rows known to be violated).

        A program of the rows of the last point of the interior method alone (the same
        rows, or more appended: (10) after (7), the rows between grid points after (10))
        starts the method on the rows near binding there
        (:func:`.interior_point.rows_to_start`): the rows far from binding at the previous
        point (three quarters of the butterfly's (10)) are left out from the start instead
        of after a dozen iterations.
        """
        warm = self._last is not None and continues(self._last.structure, lp.structure)
        if self.points_only and not warm:
            interior, vertex = True, False
        start = None
        point = self._last_point
        if (interior and not warm and not vertex and point is not None
                and point.interior_rows is not None
                and continues(point.structure, lp.structure)):
            start = rows_to_start(lp, point.x, point.interior_rows, self.options.interior)
        result = solve(lp, self.options, warm_start=self._last if warm else None,
                       initial_point=None if warm else guess,
                       seed_margin=None if warm else margin,
                       seed_rows=rows,
                       seed_basis=self.options.seed_basis and margin is not None,
                       interior=interior and not warm, stop=self.stop, vertex=vertex,
                       interior_rows=start)
        if result.status == INTERIOR_OPTIMAL:
            self._last_point = result
        elif result.optimal:  # a vertex: its basis warm starts the next program
            self._last = result
        self.solves.append(SolveRecord(
            name=name, status=result.status, objective=result.objective,
            iterations=result.iterations, solve_time=result.solve_time,
            rows=int(result.working.sum() if result.working is not None
                     else lp.matrix.shape[0]),
            warm=bool(warm), rounds=result.rounds, interior=result.interior))
        return result

    def fail(self, method: str, stage: str, lp: LinearProgram, result: LpSolution,
             ilm_step: Optional[int] = None, ilm_steps: int = 0) -> ProfileResult:
        """
        Build the failed result with a diagnosis of the infeasible program (or pending).

        After a (6) with fixed moving ends that was infeasible (:attr:`first_failure`),
        that program is the one reported: it names the second-order limit a too fast end
        cannot meet, where the later programs would only say that they failed too.
        """
        fixed_only = self.first_failure is not None
        if fixed_only:
            (stage, lp, result), ilm_step = self.first_failure, None
        model, working = self.model, result.working

        def diagnosis() -> list[Violation]:
            return diagnose_infeasibility(lp, model, rows=working)

        report = InfeasibilityReport(stage=stage, ilm_step=ilm_step, ilm_steps=ilm_steps,
                                     status=result.status, violations=(), pending=diagnosis,
                                     ends_fixed_only=fixed_only)
        if self.options.diagnose:
            report = report.diagnosed()
        return ProfileResult(method=method, profile=None, report=report,
                             ilm_steps=ilm_steps if ilm_step is not None else 0,
                             solves=self.solves)
