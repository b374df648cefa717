"""
Limits between grid points: rows where the planned profile exceeds a limit inside an interval.

The programs impose their rows at the grid points (and the velocity and second-order rows
at the interval midpoints too), but between them a, b and the path's derivatives keep
changing, and a limit can bulge over: on the butterfly the 1 kHz samples of the plan
reached 1.039 of the jerk limit in the middle of 17 intervals, on random 7-axis splines
1.006 of an acceleration limit at the quarter points. :class:`BetweenGridPoints` evaluates every
constraint at fixed fractions of every interval once per plan; :meth:`BetweenGridPoints.cuts`
checks a third-order solution there and returns, for every limit and interval it exceeds, a
row at the worst fraction (a cutting plane, linear in a_i, b_i, b_{i+1}), which the planner
adds to its last program and solves again (warm started) until nothing is exceeded.
:meth:`BetweenGridPoints.at` evaluates them at given path parameters instead: the samples
of a plan that still exceed a limit (the planner's cut rounds, :mod:`..refinement`).

On a regular interval of length h, at x = theta h (b affine in x, c = (b_{i+1} - b_i) / h):

    a(theta) = a_i + h theta ((2 - theta) b_i + theta b_{i+1}),
    b(theta) = (1 - theta) b_i + theta b_{i+1},

so first- and second-order rows at theta are linear in the variables; a third-order row
r a + s b + t c <= f a^(-1/2) is linearised with the tangent of a^(-1/2) at the profile's own
a(theta), like the programs' rows (8): a point meeting it meets the true limit, and the
profile the cut is made at violates it. The end intervals follow their own model
(:func:`.ends.end_models`, :class:`.profile.EndClock`): at the clock tau of the fraction,
a = a_0 + 2 h (b_0 (u - W) + b_1 W), b = b_0 + (b_1 - b_0) tau and
c = (b_1 - b_0) / (h u'(tau)) (mirrored at the goal, through a_(N-1)), linear in the far
end's values with the end's fixed ones on the bounds, so their rows are checked too (at an
end at rest a = a_far theta^(4/3), b = b_far theta^(1/3); unchecked, a butterfly stretch
at 1.09 mm/s went 3.5 % over its feedrate in its last interval).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np
import scipy.sparse as sp

from .base import Constraint
from ..paths.base import Path, PathSamples
from ..programs.grid import stack_rows
from ..programs.program import LinearProgram
from ..timing.profile import EndClock, REGULAR_CLOCK, REST_CLOCK

#: Fractions of every interval checked for the kinematic limits (the midpoint included: the
#: programs have no third-order rows there).
FRACTIONS = tuple(k / 8.0 for k in range(1, 8))
#: Fractions checked for constraints whose coefficients cost a robot model evaluation each
#: (``Constraint.costly``): the quarter points (their second-order rows hold at the midpoint).
COSTLY_FRACTIONS = (0.25, 0.75)
#: A limit counts as exceeded above 1 + this (relative to the limit, or to a thousandth of the
#: size of a second-order row's terms if that is larger).
TOLERANCE = 1e-4
#: A cut row is added only when the profile violates it by more than this, the row scaled
#: to a largest coefficient of 1 (HiGHS's primal feasibility tolerance): a row violated by
#: less is met as well as the solver meets any of its rows, and adding it changes nothing.
SOLVER_MARGIN = 1e-7
# profiles slower than this (a = s-dot^2 relative to its largest value) are not cut for
# their third-order rows: a^(-1/2) is not a useful linearisation there
_SLOW = 1e-9


class _PointSet:
    """
    Interior points of one evaluation: interval, fraction and the rows there.

    Besides the rows (the model's order of labels; ``second`` and ``third`` give the model's
    row index of each column), each set keeps them divided by their scale (a second-order
    row by its bound, a thousandth of the column's largest bound at least; a third-order row
    by f) with the tolerance folded into the bounds, and work buffers of their shape, so
    that a check is a few passes over preallocated arrays (fresh arrays of this size cost
    a page fault every 4 kB).
    """

    def __init__(self, grid: np.ndarray, interval: np.ndarray, theta: np.ndarray,
                 a_max: Optional[np.ndarray],
                 second: tuple[np.ndarray, np.ndarray, np.ndarray], second_rows: np.ndarray,
                 third: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                 third_rows: np.ndarray, tolerance: float) -> None:
        self.interval = interval
        self.theta = theta
        # a(theta), b(theta) and c as weights on (a_i, b_i, b_{i+1}), per point
        length = np.diff(grid)[interval]
        ones, zeros = np.ones_like(theta), np.zeros_like(theta)
        self.wa = np.stack([ones, length * theta * (2.0 - theta), length * theta ** 2], 1)
        self.wb = np.stack([zeros, 1.0 - theta, theta], 1)
        self.wc = np.stack([zeros, -1.0 / length, 1.0 / length], 1)
        # the points of the end intervals, which follow the end models (end_weights)
        self.first = np.flatnonzero(interval == 0)
        self.last = np.flatnonzero(interval == grid.size - 2)
        self.length = length
        self.a_max = a_max
        self.a_limit = None if a_max is None else a_max * (1.0 + tolerance)
        self.n, self.m, self.g = second
        self.second = second_rows
        scale = np.abs(self.g)
        if scale.size:
            scale = np.maximum(scale, 1e-3 * scale.max(axis=0, keepdims=True))
            scale = np.where(scale > 0.0, scale, 1.0)
        self.n_scaled, self.m_scaled = self.n / scale, self.m / scale
        self.g_limit = self.g / scale + tolerance
        self.work2, self.spare2 = np.empty_like(self.g), np.empty_like(self.g)
        self.flag2 = np.empty(self.g.shape, dtype=bool)
        self.r, self.s3, self.t, self.f = third
        self.third = third_rows
        self.r_scaled = self.r / self.f
        self.s_scaled = self.s3 / self.f
        self.t_scaled = self.t / self.f
        self.work3, self.spare3 = np.empty_like(self.f), np.empty_like(self.f)
        self.flag3 = np.empty(self.f.shape, dtype=bool)

    def end_weights(self, clocks: tuple[EndClock, EndClock], a: np.ndarray, b: np.ndarray
                    ) -> tuple[np.ndarray, ...]:
        """
        Return wa, wb, wc and the constant parts ka, kb, kc of every point's a, b, c.

        a(point) = wa . (a_i, b_i, b_(i+1)) + ka, and so on: on the regular intervals as
        in the module's docstring (no constant part), on the end intervals the end models
        with the end values (fixed: weight 0) in the constants. From the start, at clock
        tau of the fraction u = theta: a = a_0 + 2 h b_0 (u - W) + 2 h W b_1; at the goal,
        mirrored (u = 1 - theta), a = a_N (1 - W / W(1)) - 2 h b_N (u - W / W(1)) +
        a_(N-1) W / W(1) (the kinematics of the interval eliminate b_(N-1)).
        """
        wa, wb, wc = self.wa.copy(), self.wb.copy(), self.wc.copy()
        ka, kb, kc = (np.zeros(self.theta.size) for _ in range(3))
        for side, points_at in enumerate((self.first, self.last)):
            clock = clocks[side]
            h = self.length[points_at]
            fraction = self.theta[points_at] if side == 0 else 1.0 - self.theta[points_at]
            tau = clock.clock(fraction)
            work, rate = clock.work(tau), clock.rate(tau)
            zero = np.zeros(points_at.size)
            if side == 0:
                a_end, b_end = a[0], b[0]
                wa[points_at] = np.stack([zero, zero, 2.0 * h * work], 1)
                ka[points_at] = a_end + 2.0 * h * b_end * (fraction - work)
                wb[points_at] = np.stack([zero, zero, tau], 1)
                kb[points_at] = b_end * (1.0 - tau)
                wc[points_at] = np.stack([zero, zero, 1.0 / (h * rate)], 1)
                kc[points_at] = -b_end / (h * rate)
            else:
                a_end, b_end = a[-1], b[-1]
                share = work / clock.weight
                wa[points_at] = np.stack([share, zero, zero], 1)
                ka[points_at] = a_end * (1.0 - share) - 2.0 * h * b_end * (fraction - share)
                wb[points_at] = np.stack([zero, tau, zero], 1)
                kb[points_at] = b_end * (1.0 - tau)
                wc[points_at] = np.stack([zero, -1.0 / (h * rate), zero], 1)
                kc[points_at] = b_end / (h * rate)
        return wa, wb, wc, ka, kb, kc


@dataclass
class BetweenGridPoints:
    """
    Every constraint evaluated at fractions of every interval of one grid.

    ``sets`` holds one :class:`_PointSet` per group of constraints evaluated at the same
    fractions (kinematic ones at :data:`FRACTIONS`, costly ones at
    :data:`COSTLY_FRACTIONS`). ``second_labels`` and ``third_labels`` are the model's
    (:class:`.grid.GridModel`), whose row order the sets index.
    """

    s: np.ndarray
    sets: list[_PointSet]
    second_labels: list[str]
    third_labels: list[str]
    tolerance: float = TOLERANCE

    @classmethod
    def build(cls, path: Path, constraints: Sequence[Constraint], grid: np.ndarray,
              fractions: Sequence[float] = FRACTIONS,
              costly_fractions: Sequence[float] = COSTLY_FRACTIONS,
              tolerance: float = TOLERANCE, time_scale: float = 1.0,
              cancelled: Optional[Callable[[], bool]] = None) -> Optional['BetweenGridPoints']:
        """
        Evaluate ``constraints`` (as given to :meth:`.GridModel.build`) inside intervals.

        The path is evaluated once, at ``fractions`` and ``costly_fractions`` together; each
        constraint once, at its own fractions. Rows keep the model's order (every
        constraint's rows in the order of the list), whose indices the sets record. The
        bounds are those of the model scaled by ``time_scale``
        (:meth:`.GridModel.time_scaled`), whose programs' a and b :meth:`cuts` takes.

        The intervals are evaluated :data:`BLOCK_INTERVALS` at a time, and ``cancelled`` is
        asked before every block: when it returns True (the plan this is for has ended)
        the evaluation stops and returns None. On the worker thread an
        evaluation left running by a stopped plan held up the next one: a 250-point Franka
        plan took 0.91 s instead of 0.06 s after a 20 000-point one stopped at 0.5 s, whose
        evaluation (1.3 s) went on.
        """
        grid = np.asarray(grid, dtype=float)
        h = np.diff(grid)
        every = np.union1d(np.asarray(fractions, dtype=float),
                           np.asarray(costly_fractions, dtype=float))

        def block_of(intervals: np.ndarray) -> _Block:
            interval = np.repeat(intervals, every.size)
            theta = np.tile(every, intervals.size)
            return _evaluate_block(path, constraints, grid, interval, theta,
                                   (np.isin(theta, fractions), np.isin(theta, costly_fractions)))

        blocks = []
        for first in range(0, h.size, BLOCK_INTERVALS):
            if cancelled is not None and cancelled():
                return None
            blocks.append(block_of(np.arange(first, min(first + BLOCK_INTERVALS, h.size))))
        if not all(_same_layout(block, blocks[0]) for block in blocks[1:]):
            # a constraint whose rows depend on where it is evaluated: all at once
            blocks = [block_of(np.arange(h.size))]
        return cls._of_blocks(grid, blocks, tolerance, time_scale)

    @classmethod
    def at(cls, path: Path, constraints: Sequence[Constraint], grid: np.ndarray,
           s: np.ndarray, tolerance: float = TOLERANCE, time_scale: float = 1.0
           ) -> Optional['BetweenGridPoints']:
        """
        Evaluate every constraint (the costly ones too) at the path parameters ``s``.

        :meth:`cuts` then checks a profile exactly there: at the samples of a plan that
        exceed a limit between the fractions :meth:`build` checks (the 3 000-waypoint wave:
        0.23 % over an acceleration limit at 0.92 of an interval). Parameters on a grid
        point or outside the grid are left out (the programs' own rows hold there); None if
        no parameter is left.
        """
        grid = np.asarray(grid, dtype=float)
        s = np.asarray(s, dtype=float)
        interval = np.clip(np.searchsorted(grid, s, side='right') - 1, 0, grid.size - 2)
        theta = (s - grid[interval]) / np.diff(grid)[interval]
        inside = (theta > 0.0) & (theta < 1.0)
        if not inside.any():
            return None
        interval, theta = interval[inside], theta[inside]
        every = np.ones(theta.size, dtype=bool)
        block = _evaluate_block(path, constraints, grid, interval, theta, (every, every))
        return cls._of_blocks(grid, [block], tolerance, time_scale)

    @classmethod
    def _of_blocks(cls, grid: np.ndarray, blocks: list['_Block'], tolerance: float,
                   time_scale: float) -> 'BetweenGridPoints':
        """Join evaluated blocks (of one layout) into point sets, bounds time-scaled."""
        second_labels, third_labels = blocks[0].second_labels, blocks[0].third_labels
        sets = []
        for group in range(2):
            parts = [block.groups[group] for block in blocks]
            if parts[0] is None:
                continue
            interval, theta = (np.concatenate([part[name] for part in parts])
                               for name in ('interval', 'theta'))
            a_max = None
            if parts[0]['a_max'] is not None:
                a_max = np.concatenate([part['a_max'] for part in parts])
            n, m, g, r, s3, t, f = (np.concatenate([part[name] for part in parts])
                                    for name in ('n', 'm', 'g', 'r', 's3', 't', 'f'))
            bounded = a_max is not None and bool(np.any(np.isfinite(a_max)))
            sets.append(_PointSet(grid, interval, theta,
                                  a_max * time_scale if bounded else None,
                                  (n, m, g * time_scale), parts[0]['rows2'],
                                  (r, s3, t, f * time_scale ** 1.5), parts[0]['rows3'],
                                  tolerance))
        return cls(s=grid, sets=sets, second_labels=second_labels, third_labels=third_labels,
                   tolerance=tolerance)

    def cuts(self, a: np.ndarray, b: np.ndarray, lp: LinearProgram
             ) -> Optional[tuple[sp.csr_matrix, np.ndarray, np.ndarray, np.ndarray]]:
        """
        Return the rows that cut off the profile (a, b at the grid points) where it exceeds.

        One row per limit and point where it is exceeded, as (matrix, upper, label, node)
        for :meth:`.LinearProgram.with_rows`, in the columns of the third-order program
        ``lp`` (a_i, then b_i); None when nothing is
        exceeded by more than the tolerance of :meth:`build`, or only within what the solver
        tolerates
        (:data:`SOLVER_MARGIN` on the row scaled to a largest coefficient of 1).
        """
        found = self.rows_near(a, b, lp, 0.0)
        return None if found is None else found[0]

    def rows_near(self, a: np.ndarray, b: np.ndarray, lp: LinearProgram, near: float
                  ) -> Optional[tuple[tuple[sp.csr_matrix, np.ndarray, np.ndarray, np.ndarray],
                                      np.ndarray]]:
        """
        Return the rows of :meth:`cuts` for every limit the profile comes within ``near`` of.

        ``near`` is a fraction of the limit (0: only the limits exceeded, as :meth:`cuts`);
        the rows are linearised at the profile as those of :meth:`cuts`. Returns (rows, mask
        of the rows the profile violates), or None when no limit is that close.
        """
        points = self.s.size
        tolerance = self.tolerance
        if lp.ends is not None:
            clocks = (lp.ends[0].clock, lp.ends[1].clock)
        else:  # the ends as Profile.third_order takes them without their models
            clocks = tuple(REST_CLOCK if a[node] == 0.0 and b[node] == 0.0 else REGULAR_CLOCK
                           for node in (0, -1))
        slow = _SLOW * max(float(np.max(a)), 1e-300)
        middle_label = len(self.second_labels)
        parts = []
        for group in self.sets:
            i = group.interval
            # the end intervals on their own models, the end values in the constants
            wa, wb, wc, ka, kb, kc = group.end_weights(clocks, a, b)
            a_i, b_i, b_next = a[i], b[i], b[i + 1]
            a_p = wa[:, 0] * a_i + wa[:, 1] * b_i + wa[:, 2] * b_next + ka
            b_p = wb[:, 1] * b_i + wb[:, 2] * b_next + kb
            c_p = wc[:, 1] * b_i + wc[:, 2] * b_next + kc
            if group.a_max is not None:
                p = np.flatnonzero(a_p > group.a_limit - near * group.a_max)
                parts.append((wa[p], group.a_max[p] - ka[p], np.full(p.size, middle_label),
                              i[p]))
            if group.n.shape[1]:
                # n' a + m' b > g' with the rows divided by their scale, tolerance added
                work = np.multiply(group.n_scaled, a_p[:, None], out=group.work2)
                work += np.multiply(group.m_scaled, b_p[:, None], out=group.spare2)
                flag = np.greater(work, group.g_limit - near, out=group.flag2)
                p, k = np.nonzero(flag) if flag.any() else (i[:0], i[:0])
                weights = group.n[p, k, None] * wa[p] + group.m[p, k, None] * wb[p]
                constant = group.n[p, k] * ka[p] + group.m[p, k] * kb[p]
                parts.append((weights, group.g[p, k] - constant, group.second[k], i[p]))
            if group.r.shape[1]:
                moving = a_p > slow
                root = np.sqrt(np.where(moving, a_p, 1.0))
                # sqrt(a) (r a + s b + t c) / f > 1 + tolerance
                work = np.multiply(group.r_scaled, a_p[:, None], out=group.work3)
                work += np.multiply(group.s_scaled, b_p[:, None], out=group.spare3)
                work += np.multiply(group.t_scaled, c_p[:, None], out=group.spare3)
                work *= root[:, None]
                flag = np.greater(work, 1.0 + tolerance - near, out=group.flag3)
                p, k = np.nonzero(flag) if flag.any() else (i[:0], i[:0])
                keep = moving[p]
                p, k = p[keep], k[keep]
                # r a + s b + t c + 0.5 f lam^-1.5 a <= 1.5 f lam^-0.5, lam = a(theta) (8)
                r, f = group.r[p, k], group.f[p, k]
                lam_root = root[p]
                slope = r + 0.5 * f / (lam_root ** 3)
                weights = (slope[:, None] * wa[p] + group.s3[p, k, None] * wb[p]
                           + group.t[p, k, None] * wc[p])
                constant = slope * ka[p] + group.s3[p, k] * kb[p] + group.t[p, k] * kc[p]
                parts.append((weights, 1.5 * f / lam_root - constant,
                              middle_label + 1 + group.third[k], i[p]))
        weights, upper, label, node = (np.concatenate(part) for part in zip(*parts))
        if upper.size == 0:
            return None
        # the point's columns a_i, b_i, b_{i+1}; keep the rows the solver would see violated
        columns = np.stack([node, points + node, points + node + 1], 1)
        x = np.concatenate([a, b])
        largest = np.maximum(np.abs(weights).max(axis=1), 1e-300)
        excess = (np.einsum('pk,pk->p', weights, x[columns]) - upper) / largest
        violated = excess > SOLVER_MARGIN
        keep = violated if near <= 0.0 else np.ones(violated.size, dtype=bool)
        if not np.any(keep):
            return None
        weights, upper, label, node, columns, violated = (
            array[keep] for array in (weights, upper, label, node, columns, violated))
        count = upper.size
        matrix = sp.csr_matrix((weights.ravel(), columns.ravel(),
                                np.arange(0, 3 * count + 1, 3)), shape=(count, lp.cost.size))
        return (matrix, upper, label, node), violated


#: Intervals evaluated at a time by :meth:`BetweenGridPoints.build` (a cancel is seen between
#: blocks; on the Franka case a block of 1 024 intervals takes about 20 ms).
BLOCK_INTERVALS = 1024


@dataclass
class _Block:
    """The constraints evaluated at the interior points of a block of intervals."""

    groups: list  # per group (kinematic, costly): dict of arrays, or None if empty
    second_labels: list[str]
    third_labels: list[str]


def _evaluate_block(path: Path, constraints: Sequence[Constraint], grid: np.ndarray,
                    interval: np.ndarray, theta: np.ndarray,
                    picks: tuple[np.ndarray, np.ndarray]) -> _Block:
    """
    Evaluate the constraints at the points (``interval``, ``theta``) of ``grid``.

    ``picks`` are the masks of the points where the kinematic and the costly constraints
    are evaluated.
    """
    samples = path.evaluate(grid[interval] + theta * np.diff(grid)[interval])
    subsets = [PathSamples(*(getattr(samples, name)[pick] for name in
                             ('s', 'q', 'dq', 'ddq', 'dddq'))) for pick in picks]
    found = [{'a_max': None, 'second': [], 'third': [], 'rows2': [], 'rows3': []}
             for _ in picks]
    second_labels: list[str] = []
    third_labels: list[str] = []
    for constraint in constraints:
        part = found[1 if constraint.costly else 0]
        subset = subsets[1 if constraint.costly else 0]
        bound = constraint.velocity_bound(subset)
        if bound is not None:
            part['a_max'] = bound if part['a_max'] is None else np.minimum(part['a_max'],
                                                                           bound)
        rows2 = constraint.second_order(subset)
        if rows2 is not None:
            part['second'].append(rows2)
            part['rows2'] += range(len(second_labels), len(second_labels) + rows2.n.shape[1])
            second_labels += list(rows2.labels)
        rows3 = constraint.third_order(subset)
        if rows3 is not None:
            part['third'].append(rows3)
            part['rows3'] += range(len(third_labels), len(third_labels) + rows3.r.shape[1])
            third_labels += list(rows3.labels)
    groups = []
    for pick, subset, part in zip(picks, subsets, found):
        if not (part['second'] or part['third'] or part['a_max'] is not None):
            groups.append(None)
            continue
        empty = np.zeros((subset.size, 0))
        n = m = g = r = s3 = t = f = empty
        if part['second']:
            (n, m, g), _, _ = stack_rows(part['second'], ('n', 'm', 'g'))
        if part['third']:
            (r, s3, t, f), _, _ = stack_rows(part['third'], ('r', 's', 't', 'f'))
        groups.append({'interval': interval[pick], 'theta': theta[pick], 'a_max': part['a_max'],
                       'n': n, 'm': m, 'g': g, 'r': r, 's3': s3, 't': t, 'f': f,
                       'rows2': np.array(part['rows2'], dtype=int),
                       'rows3': np.array(part['rows3'], dtype=int)})
    return _Block(groups=groups, second_labels=second_labels, third_labels=third_labels)


def _same_layout(block: _Block, other: _Block) -> bool:
    """Return True if two blocks have the same groups, rows and labels."""
    if block.second_labels != other.second_labels or block.third_labels != other.third_labels:
        return False
    for mine, theirs in zip(block.groups, other.groups):
        if (mine is None) != (theirs is None):
            return False
        if mine is not None and ((mine['a_max'] is None) != (theirs['a_max'] is None)
                                 or not np.array_equal(mine['rows2'], theirs['rows2'])
                                 or not np.array_equal(mine['rows3'], theirs['rows3'])):
            return False
    return True
