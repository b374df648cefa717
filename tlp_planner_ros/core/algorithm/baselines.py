"""
The baselines as methods: the second-order optimum (6) and the LP of reference [2], (12).

* :func:`solve_second_order`: (6) alone, the second-order optimum (no jerk limit), a lower
  bound on motion time.
* :func:`solve_lp_baseline`: a-bar from (6), then one third-order program with
  f a^(-1/2) replaced by the constant f a-bar^(-1/2) (12).
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .profiles import profile_of
from .results import ProfileResult
from .runner import Runner
from .safeguards import second_kept_moving
from .seeds import Seeds, solve_second, with_moving_ends_bounded, with_reference
from ..programs.grid import GridModel, ParameterBoundary
from ..programs.third_order import third_order_lp
from ..solvers import SolverOptions
from ..stopping import StopCondition
from ..timing.profile import Profile


def solve_second_order(model: GridModel, boundary: ParameterBoundary,
                       options: SolverOptions = SolverOptions(),
                       stop: Optional[StopCondition] = None) -> ProfileResult:
    """Solve for the second-order optimum (6): no jerk limit, no boundary accelerations."""
    runner = Runner(model, options, stop)
    seeds = Seeds(model, boundary, options, None, stop)
    lp, result = solve_second(runner, seeds, boundary, '(6)')
    if not result.optimal:
        return runner.fail('second-order', 'second-order program (6)', lp, result)
    points = model.points
    profile = Profile.second_order(model.s, result.x[:points], result.x[points:])
    if profile.rest_interval() is not None:
        # a degenerate optimum with a = 0 at a grid point (a midpoint row lets the neighbour
        # take the whole bound): an optimum as good or nearly, kept moving
        lp, result = second_kept_moving(runner, lp, result)
        profile = Profile.second_order(model.s, result.x[:points], result.x[points:])
    return ProfileResult(method='second-order', profile=profile,
                         objectives={'J_bar': result.objective}, solves=runner.solves)


def solve_lp_baseline(model: GridModel, boundary: ParameterBoundary,
                      options: SolverOptions = SolverOptions(),
                      stop: Optional[StopCondition] = None,
                      reference: Optional[np.ndarray] = None) -> ProfileResult:
    """
    Solve the LP of reference [2], program (12): f a^(-1/2) replaced by f a-bar^(-1/2).

    ``reference`` (NaN where unknown) replaces a-bar where it is known, as it replaces
    TLP's linearisation point (a window's start, met only at its own profile).
    """
    runner = Runner(model, options, stop)
    seeds = Seeds(model, boundary, options, 'substitution', stop)
    lp, result, fixed = with_moving_ends_bounded(runner, seeds, boundary,
                                                 *solve_second(runner, seeds, boundary, '(6)'))
    if fixed is not None:
        if not result.optimal:
            return runner.fail('lp', *fixed)
        runner.first_failure = fixed
    if not result.optimal:
        return runner.fail('lp', 'second-order program (6)', lp, result)
    a_bar = with_reference(result.x[:model.points], reference)
    lp = third_order_lp(model, boundary, a_bar, mode='substitution')
    result12 = runner.run('(12)', lp, *seeds.for_third(result, lp),
                          interior=seeds.third_order_interior())
    if not result12.optimal:
        return runner.fail('lp', 'baseline program (12)', lp, result12)
    return ProfileResult(method='lp', profile=profile_of(model, result12, lp),
                         objectives={'J_bar': result.objective, 'J_hat': result12.objective},
                         solves=runner.solves)
