"""
Refinement rounds: where a plan's samples exceed a limit, by how much to plan again.

The programs hold the limits at the grid points and at fractions of every interval
(:mod:`.constraints.between`); a bulge between those fractions, or a path feature narrower
than them, shows only on the samples. The planner (:func:`.planner.plan`) then runs rounds
of two kinds on the samples over the tolerance:

- a **grid round** splits the intervals around those samples (:func:`refined_grid`) and
  plans again on that grid: the programs see the feature, and the plan is often faster
  too (the 3 000-waypoint wave at the paper's limits: 7-11 % less motion per window);
- a **cut round** adds the rows at those samples' points to the plan's last program and
  solves it again, warm started (:class:`.algorithm.cuts.Tightening`): one program, not
  a plan (the same wave at the Panda's limits: 0.10-0.26 s against 0.55-0.84 s), but on
  the plan's own grid, so the motion is what the first plan gave.

A grid round runs while the grid stays within :data:`REFINE_GROWTH` times its first size
(and :data:`REFINE_EXTRA` more points) and, under a deadline, when it should end well
before it (:func:`grid_round_fits`); otherwise a cut round holds the limits instead, so
that a plan published in time is not one over its limits.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .stopping import StopCondition

#: Rounds by default (``PlannerOptions.refine_rounds``).
REFINE_ROUNDS = 3
#: A grid round splits the intervals around the samples over the tolerance (and their
#: neighbours) into this many.
REFINE_SPLIT = 4
#: A grid round keeps the grid within this many times its first size, or
#: :data:`REFINE_EXTRA` points more (small grids).
REFINE_GROWTH = 2.0
REFINE_EXTRA = 250
#: With a deadline, a grid round starts only if this many times its estimated time (the
#: last plan's, per grid point) fits in all but :data:`REFINE_RESERVE` of the time left,
#: and every round stops when only that reserve is left.
REFINE_MARGIN = 1.5
REFINE_RESERVE = 0.2


def refined_grid(grid: np.ndarray, s: np.ndarray, split: int = REFINE_SPLIT
                 ) -> tuple[np.ndarray, int]:
    """
    Return ``grid`` with the intervals around the parameters ``s`` split into ``split``.

    The interval of each s and its two neighbours are split (a feature at an interval's
    end shows on both sides); every point of ``grid`` stays, exactly. Also returns how
    many intervals were split.
    """
    last = grid.size - 2
    interval = np.clip(np.searchsorted(grid, s, side='right') - 1, 0, last)
    marked = np.zeros(grid.size - 1, dtype=bool)
    for shift in (-1, 0, 1):
        marked[np.clip(interval + shift, 0, last)] = True
    start, length = grid[:-1][marked], np.diff(grid)[marked]
    inserted = start[:, None] + length[:, None] * (np.arange(1, split) / split)
    return np.sort(np.concatenate([grid, inserted.ravel()])), int(marked.sum())


def grid_may_grow(points: int, first_points: int, most: int) -> bool:
    """Return True if a refined grid of ``points`` stays within the growth bound and ``most``."""
    return points <= min(max(REFINE_GROWTH * first_points, first_points + REFINE_EXTRA), most)


def grid_round_fits(stop: Optional[StopCondition], planning_time: float, points: int,
                    refined_points: int) -> bool:
    """
    Return True if a grid round on ``refined_points`` should end well before the deadline.

    Its time is estimated from the last plan's (``planning_time`` on ``points``), per grid
    point: a replan published after its splice instant is lost, so a round must not eat
    the time the caller needs for the plan it has.
    """
    end = stop.end() if stop is not None else None
    if end is None:
        return True
    needed = REFINE_MARGIN * planning_time * refined_points / points
    return needed <= (1.0 - REFINE_RESERVE) * stop.remaining()


def round_stop(stop: Optional[StopCondition]) -> Optional[StopCondition]:
    """Return a round's stop condition: the deadline less a fifth of the time left."""
    end = stop.end() if stop is not None else None
    if end is None:
        return stop
    return StopCondition(deadline=end - REFINE_RESERVE * stop.remaining(),
                         cancelled=stop.cancelled)
