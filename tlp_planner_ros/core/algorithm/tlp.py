"""
Algorithm 1 of the paper: TLP, with the incremental linearisation method (ILM) as fallback.

High-level pipeline (the lines of Algorithm 1 in brackets):

1. (6) with the requested boundary state for a-bar [2]; where (6) with a moving end fixed
   is infeasible, (6) with that end only bounded gives the linearisation point, and (7)
   decides (:func:`_triple`).
2. (7) linearised at a-bar for a-tilde [3-4]; if it is feasible, (10) linearised at
   a-tilde for a* [5], then the safeguards of :mod:`.safeguards` (re-linearised, kept
   moving) and the rows between grid points of :mod:`.cuts` (:func:`_after_seven`).
3. Otherwise ILM [6-17] (:func:`_incremental`): (6), (7), (10) with the boundary at rest
   give a*_0 [7-9]; for p = 1..M, (11) with the boundary scaled by p / M, linearised at
   a*_{p-1} raised next to a moving end (:func:`boundary_linearisation`) [10-12], and
   a* = a*_M [17], then the rows between grid points.
4. An infeasible program ends the plan with an infeasibility report [14]
   (:meth:`.runner.Runner.fail`).

Where the policy sends (7) to the interior-point method and (6) was a point of it
(third-order mode 'point'), (7), (10) and what follows are the method's points, no vertex
needed; where their profile (nearly) stops, (7) is solved again for a vertex. Successive
programs of one shape are warm started from the previous basis (:class:`.runner.Runner`).
"""

from __future__ import annotations

from concurrent.futures import Future
from typing import Any, Callable, Optional

import numpy as np

from .cuts import between_grid_points, Tightening, with_cuts
from .profiles import nearly_stops, profile_of, split_third
from .results import ProfileResult
from .runner import Runner
from .safeguards import relinearised, without_stops
from .seeds import (Later, Seeds, solve_second, with_moving_ends_bounded, with_reference,
                    worker)
from ..constraints.between import BetweenGridPoints
from ..programs.grid import GridModel, ParameterBoundary
from ..programs.program import LinearProgram
from ..programs.second_order import second_order_lp
from ..programs.third_order import third_order_lp, third_order_template
from ..solvers import INTERIOR_OPTIMAL, LpSolution, SolverOptions
from ..stopping import StopCondition

# (10) gaining more than this factor over (7) in the objective: (7) was linearised far from
# its optimum, and (10) is re-linearised at its own (:func:`.safeguards.relinearised`)
_FAR_GAIN = 1.5


def solve_tlp(model: GridModel, boundary: ParameterBoundary, ilm_steps: int = 10,
              options: SolverOptions = SolverOptions(),
              reference: Optional[np.ndarray] = None,
              stop: Optional[StopCondition] = None,
              between: Optional[Callable[[Callable[[], bool]], Optional[BetweenGridPoints]]]
              = None, incremental: bool = False) -> ProfileResult:
    """
    Algorithm 1: TLP, falling back to ILM with ``ilm_steps`` steps when (7) is infeasible.

    ``reference`` (NaN where unknown) replaces the linearisation point of (7) and of the
    last ILM step (the ones with the full boundary) where it is known. ``stop`` is checked
    by every program (PlanningStopped). With ``between`` (a function that evaluates the
    constraints at points between the grid points, run on the worker thread while the
    first programs are solved when ``options.overlap_seeds``, given a function that says
    when the plan has ended so that it can stop) the last program gets rows wherever its
    profile exceeds a limit between grid points (:func:`.cuts.between_grid_points`; their
    number is ``objectives['rows_between_points']``).

    ``incremental``: ILM at once, without (6) and (7) of the full boundary: for a grid
    refined around a plan whose (7) was infeasible, where it is infeasible again (6 of 6
    such plans of the fuzz and the window population; the 3 000-waypoint wave at the
    paper's limits: 3.7-6.9 s to prove it per window of 2 000 points).
    """
    if int(ilm_steps) < 1:
        raise ValueError(f'ilm_steps: expected at least 1, got {ilm_steps}')
    runner = Runner(model, options, stop)
    # the constraints between grid points are evaluated on the worker thread while HiGHS,
    # which releases the GIL, solves (6) (started earlier, they competed with the assembly
    # of (6) for the GIL: 0.9 -> 7 ms)
    between_points = Later(between, options.overlap_seeds)
    if incremental:
        try:
            return _incremental(runner, boundary, int(ilm_steps), between_points, reference, {})
        finally:
            between_points.cancel()
    seeds = Seeds(model, boundary, options, 'tangent', stop)
    # the third-order template on the worker while (6) is solved (HiGHS and the compiled
    # interior iterations release the GIL): random 7-axis 5 ms off the main thread
    template = (worker().submit(third_order_template, model, boundary)
                if options.overlap_seeds else None)
    lp6 = second_order_lp(model, boundary, seeds.midpoint_rows)
    how = seeds.second_order_seeds(lp6)
    try:
        result, objectives = _triple(runner, seeds, boundary, lp6, how, template, between_points,
                                     reference)
        if result is None:  # (7) infeasible
            result = _incremental(runner, boundary, int(ilm_steps), between_points, reference,
                                  objectives)
        return result
    finally:  # a plan that ends early (infeasible, stopped) leaves no work behind
        between_points.cancel()
        seeds.cancel()
        if template is not None:
            template.cancel()


def _triple(runner: Runner, seeds: Seeds, boundary: ParameterBoundary, lp6: LinearProgram,
            how: dict[str, Any], template: Optional[Future], between: Later,
            reference: Optional[np.ndarray]
            ) -> tuple[Optional[ProfileResult], dict[str, float]]:
    """
    Solve (6) (``lp6``, as ``how`` says), (7) and what follows, and return the result.

    The result is None where (7) is infeasible (ILM follows); the objectives are those so
    far. A (6) that fails with moving ends is solved with them bounded
    (:func:`.seeds.with_moving_ends_bounded`), and (7) decides.
    """
    model = runner.model
    lp6, bar, fixed = with_moving_ends_bounded(runner, seeds, boundary, lp6,
                                               runner.run('(6)', lp6, **how))
    if fixed is not None:
        if not bar.optimal:  # no profile even slower at the ends: infeasible for sure
            return runner.fail('tlp', *fixed), {}
        runner.first_failure = fixed
    if not bar.optimal:
        return runner.fail('tlp', 'second-order program (6)', lp6, bar), {}
    objectives = {'J_bar': bar.objective}
    lam7 = with_reference(bar.x[:model.points], reference)
    if template is not None:
        template.result()
    lp7 = third_order_lp(model, boundary, lam7)
    by_interior = seeds.third_order_interior()
    # by the interior method alone under the conditions of (6) (no vertex: bounds on a
    # spread at most the policy's second_order_spread)
    points_only = (by_interior and runner.options.interior.third_order == 'point'
                   and seeds.second_order_point())
    tilde = runner.run('(7)', lp7, *seeds.for_third(bar, lp7), interior=by_interior,
                       vertex=not points_only)
    if tilde.optimal and tilde.status == INTERIOR_OPTIMAL:
        outcome = _after_seven(runner, boundary, lam7, tilde, between.value(), objectives,
                               points_only=True)
        if outcome is not None:
            return outcome, objectives
        # the points' profile (nearly) stops, or a program failed: again with vertices,
        # which the stops and floors of the programs after (7) were made for
        runner.points_only = False
        tilde = runner.run('(7) with a vertex', lp7, *seeds.for_third(bar, lp7),
                           interior=by_interior)
    if tilde.optimal:
        return _after_seven(runner, boundary, lam7, tilde, between.value(), objectives,
                            points_only=False), objectives
    return None, objectives


def _after_seven(runner: Runner, boundary: ParameterBoundary, lam7: np.ndarray,
                 tilde: LpSolution, between: Optional[BetweenGridPoints],
                 objectives: dict[str, float], points_only: bool) -> Optional[ProfileResult]:
    """
    Solve (10) and what follows it from (7)'s solution ``tilde``; return the result.

    With ``points_only`` ((7) by the interior method alone) every program is solved by the
    method too (``Runner.points_only``), and None is returned where its profile stops or
    nearly stops (:func:`.profiles.nearly_stops`) or a program fails: the caller then
    solves (7) again for a vertex and calls this without ``points_only``.
    """
    model = runner.model
    options = runner.options
    policy = options.interior
    runner.points_only = points_only
    objectives = dict(objectives, J_tilde=tilde.objective)
    a_tilde, b_tilde = split_third(model, tilde.x)
    lp10 = third_order_lp(model, boundary, a_tilde)
    # with rows where (7)'s profile exceeds a limit between grid points, linearised at it
    # like the rest of (10): they join (10)'s first round instead of a pass after it; solved
    # by the interior method, (10) also gets the rows where the profile comes near a limit
    cut, fresh = with_cuts(between, lp10, a_tilde, b_tilde,
                           policy.cuts_near_limit if points_only else 0.0,
                           policy.cuts_per_interval)
    seed = (tilde.x, options.coarse_margin) if points_only else ()
    star = runner.run('(10)', cut, *seed, rows=fresh)
    if star.optimal:
        lp10 = cut
    elif cut is not lp10:  # those rows and the boundary state conflict: without them
        star = runner.run('(10)', lp10)
    if not star.optimal:  # cannot happen in exact arithmetic: a-tilde is feasible in (10)
        return None if points_only else runner.fail('tlp', 'program (10)', lp10, star)
    first = star
    if star.objective > _FAR_GAIN * tilde.objective:
        lp10, star = relinearised(runner, boundary, lp10, star)
    # a stop is re-linearised from the point of (7), the program before the one that held
    # the profile at zero
    lp10, star = without_stops(runner, boundary, lam7, lp10, star)
    # a re-linearised program has none of the rows found at (7)'s profile: more passes
    lp10, star, objectives['rows_between_points'] = between_grid_points(
        runner, between, lp10, star, passes=1 if star is first else 3)
    if points_only and nearly_stops(model, star, lp10, policy.zero_fraction):
        return None
    objectives['J_star'] = star.objective
    return ProfileResult(method='tlp', profile=profile_of(model, star, lp10),
                         objectives=objectives, solves=runner.solves,
                         tightening=Tightening(runner, lp10, star))


def _incremental(runner: Runner, boundary: ParameterBoundary, ilm_steps: int,
                 between: Later, reference: Optional[np.ndarray],
                 objectives: dict[str, float]) -> ProfileResult:
    """ILM: a*_0 of the stationary problem, then the boundary moved out in M steps (11)."""
    model = runner.model
    rest = ParameterBoundary()
    seeds = Seeds(model, rest, runner.options, 'tangent', runner.stop)
    try:
        lp6, bar0 = solve_second(runner, seeds, rest, '(6) at rest')
        if not bar0.optimal:
            return runner.fail('tlp', 'second-order program (6) at rest', lp6, bar0, 0,
                               ilm_steps)
        lp7 = third_order_lp(model, rest, bar0.x[:model.points])
        tilde0 = runner.run('(7) at rest', lp7, *seeds.for_third(bar0, lp7),
                            interior=seeds.third_order_interior())
    finally:
        seeds.cancel()
    if not tilde0.optimal:
        return runner.fail('tlp', 'program (7) at rest', lp7, tilde0, 0, ilm_steps)
    lp10 = third_order_lp(model, rest, split_third(model, tilde0.x)[0])
    star = runner.run('(10) at rest', lp10)
    if not star.optimal:
        return runner.fail('tlp', 'program (10) at rest', lp10, star, 0, ilm_steps)
    previous = split_third(model, star.x)[0]
    for step in range(1, ilm_steps + 1):
        scaled = boundary.scaled(step / ilm_steps)
        lam = boundary_linearisation(model, previous, scaled)
        if step == ilm_steps:
            lam = with_reference(lam, reference)
        lp11 = third_order_lp(model, scaled, lam)
        # step 1 has another shape than the programs at rest (no rest-end models): seed its
        # working set with the rows binding at the profile at rest (36 rounds -> a few)
        star = runner.run(f'(11) step {step}', lp11, star.x, runner.options.coarse_margin)
        if not star.optimal:
            return runner.fail('tlp', 'incremental linearisation (11)', lp11, star, step,
                               ilm_steps)
        lp11, star = without_stops(runner, scaled, np.maximum(lam, bar0.x[:model.points]),
                                   lp11, star)
        previous = split_third(model, star.x)[0]
    lp11, star, objectives['rows_between_points'] = between_grid_points(
        runner, between.value(), lp11, star)
    objectives['J_star'] = star.objective
    return ProfileResult(method='tlp', profile=profile_of(model, star, lp11),
                         ilm_steps=ilm_steps, objectives=objectives, solves=runner.solves,
                         tightening=Tightening(runner, lp11, star))


def boundary_linearisation(model: GridModel, previous: np.ndarray,
                           boundary: ParameterBoundary) -> np.ndarray:
    """
    Return the linearisation point of ILM step p: a*_{p-1}, raised next to a moving end.

    The upper and lower jerk rows of an axis together need l(a; lambda) >= 0, that is
    a <= 3 lambda, at every grid point. Next to an end whose boundary value a_b grows from
    step to step, a*_{p-1} is far below a_b (at step 1 it is the profile at rest, which
    leaves s = 0 like s^(4/3)), so the new profile, which must start at a_b and cannot
    fall away from it faster than the jerk allows, would be cut off: (11) was infeasible
    at step 1 on 12 of 17 replans from the Franka case. Next to that end, lambda is raised
    to the profile's first-order prediction a_b + 2 b_b x (x the distance from the end),
    while that stays within a factor 2 of a_b and until a*_{p-1} reaches it (capped by the
    velocity bound). Any lambda > 0 keeps the linearised program inside the true one (the
    tangent of the convex a^(-1/2) lies below it), so this changes how conservative the
    step is, never the feasibility of its result.
    """
    lam = np.array(previous, dtype=float, copy=True)
    ends = ((boundary.a_start, boundary.b_start, slice(None)),
            (boundary.a_goal, -boundary.b_goal, slice(None, None, -1)))
    for value, slope, order in ends:
        if value <= 0.0:
            continue
        ahead = lam[order]
        distance = np.abs(model.s[order] - model.s[order][0])
        # the new profile leaves the end along a = a_b + 2 b_b x: predict it there, as long
        # as the prediction stays within a factor 2 of a_b
        predicted = value + 2.0 * slope * distance
        near = (predicted > 0.5 * value) & (predicted < 2.0 * value)
        reached = np.flatnonzero((ahead >= predicted) | ~near)
        stop = int(reached[0]) if reached.size else ahead.size
        cap = model.a_max[order][:stop]
        ahead[:stop] = np.maximum(ahead[:stop], np.minimum(predicted[:stop], cap))
        lam[order] = ahead
    return lam
