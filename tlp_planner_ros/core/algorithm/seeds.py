"""
Seeds of the fine programs from coarse ones, on a worker thread, and the interior-point gates.

The first programs of a plan are solved on every ``coarse_factor``-th grid point first
(:class:`Seeds`): their solutions and binding rows seed the working sets of the fine
programs, and how hard the coarse programs were for the simplex decides whether the fine
ones go to the interior-point method (the gates of :class:`.policy.InteriorPointPolicy`).
One worker thread (:func:`worker`) solves the coarse programs, builds templates and
evaluates the limits between grid points (:class:`Later`) beside the fine programs.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
import threading
from typing import Any, Callable, Optional

import numpy as np

from .runner import Runner
from ..programs.grid import GridModel, ParameterBoundary
from ..programs.program import LinearProgram
from ..programs.second_order import second_order_lp
from ..programs.third_order import third_order_lp
from ..solvers import LpSolution, SolverOptions
from ..stopping import StopCondition

# a row of a coarse program binds when its slack is below this (relative to its bound)
_BINDING = 1e-7


class Seeds:
    """
    Guesses of the solutions, to seed the working sets of the fine programs.

    The same programs are first solved on every ``coarse_factor``-th grid point (cheap:
    an eighth of the rows). The coarse (6) gives two guesses: its values, interpolated to
    the fine grid, seed the fine rows that are nearly binding there; and the rows that bind
    on the coarse grid seed the fine rows of the same limit (label) within ``coarse_factor``
    fine grid points, since the fine optimum binds the same limit over about the same
    stretch of path. A working set close to the binding rows pays: the binding rows alone
    solved the Franka program (7) in a fifth of the time of a working set twice as large.
    The coarse third-order program decides whether the fine one goes to the interior method
    (:meth:`third_order_interior`) and gives its binding rows; the fine third-order
    program's values are guessed from the fine second-order solution, which is closer than
    the coarse third-order one's (random 7-axis (7) 36.9 -> 30.9 ms, (12) 48.9 -> 41.3 ms,
    a round fewer). Without a coarse grid (small grids, or a coarse (6) infeasible) the
    second-order program is seeded from the velocity bounds and the first third-order
    program from the second-order solution alone. Seeds change how fast a program is
    solved, never its optimum.
    """

    def __init__(self, model: GridModel, boundary: ParameterBoundary,
                 options: SolverOptions, mode: Optional[str],
                 stop: Optional[StopCondition] = None) -> None:
        """
        Solve the coarse (6) and, unless ``mode`` is None, (7) or (12) (``mode``).

        Without a third-order ``mode`` (the second-order optimum as a method) the programs
        (6) impose the limits at the interval midpoints too (``midpoint_rows``).

        The coarse third-order program is not solved when the coarse (6) already sends the
        fine one to the interior method (:meth:`third_order_interior`).

        With ``options.overlap_seeds`` the coarse third-order program is solved on a worker
        thread while the caller goes on with the fine (6), which does not need it (HiGHS
        releases the GIL while it solves); :meth:`for_third` waits for it. When the fine (6)
        goes to the interior method alone (:meth:`second_order_point`), which takes no seeds,
        the coarse (6) goes to the worker too.
        """
        self.model = model
        self.midpoint_rows = mode is None
        self.margin = options.coarse_margin
        self.second: Optional[np.ndarray] = None
        self._third_feasible = False  # the coarse third-order program
        self._third_density = 0.0
        self._coarse = False  # whether a coarse third-order program was solved
        self._policy = policy = options.interior
        self._second_point = policy.second_order == 'point' and (
            bounds_spread(model) <= policy.second_order_spread)
        self._direct_interior = False  # decided from the coarse (6) alone
        self._coarse_grid = False
        self._pending: Optional[Future] = None
        self._binding: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        factor = int(options.coarse_factor)
        self.window = factor  # fine grid points around a coarse binding row
        if factor < 2 or model.points < 40 * factor:
            return
        self._coarse_grid = True
        if options.overlap_seeds and self.second_order_point():
            # the fine (6) takes no seeds from the coarse grid: all of the coarse programs
            # on the worker, beside it (they are needed from (7) on)
            self._pending = worker().submit(self._solve_coarse, boundary, options, mode,
                                            stop, False)
        else:
            self._solve_coarse(boundary, options, mode, stop, options.overlap_seeds)

    def _solve_coarse(self, boundary: ParameterBoundary, options: SolverOptions,
                      mode: Optional[str], stop: Optional[StopCondition],
                      overlap: bool) -> None:
        """
        Solve the coarse (6), then the coarse third-order program (see :meth:`__init__`).

        With ``overlap`` the third-order program goes to the worker thread (left in
        ``_pending``); without it, it is solved here and its outcome stored.
        """
        model = self.model
        factor = self.window
        coarse = model.coarsened(factor)
        fine_node = model.coarse_nodes(factor)
        runner = Runner(coarse, options, stop)
        lp = second_order_lp(coarse, boundary, self.midpoint_rows)
        lp, bar, _ = with_moving_ends_bounded(runner, self, boundary, lp,
                                              runner.run('coarse (6)', lp,
                                                         _velocity_guess(coarse)))
        if not bar.optimal:
            return
        points = coarse.points
        middle = 0.5 * (model.s[:-1] + model.s[1:])
        coarse_middle = 0.5 * (coarse.s[:-1] + coarse.s[1:])
        self.second = np.concatenate([np.interp(model.s, coarse.s, bar.x[:points]),
                                      np.interp(middle, coarse_middle, bar.x[points:])])
        self._binding[2] = _binding_rows(lp, bar.x, fine_node)
        if mode is None:
            return
        if (self._policy.third_order != 'off'
                and bar.iterations / points >= self._policy.second_order_density):
            # the interior method for the fine third-order program, decided already: the
            # coarse one would only confirm it (and slow the fine (6) down beside it)
            self._direct_interior = True
            return

        def coarse_third() -> Optional[tuple[tuple[np.ndarray, np.ndarray], float]]:
            lp = third_order_lp(coarse, boundary, bar.x[:points], mode=mode)
            tilde = runner.run('coarse third-order', lp, third_guess(coarse, bar))
            if not tilde.optimal:
                return None
            return _binding_rows(lp, tilde.x, fine_node), tilde.iterations / points

        self._coarse = True
        if overlap:
            self._pending = worker().submit(coarse_third)
        else:
            self._store(coarse_third())

    def _store(self, outcome: Optional[tuple[tuple[np.ndarray, np.ndarray], float]]) -> None:
        if outcome is not None:
            self._third_feasible = True
            self._binding[3], self._third_density = outcome

    def third_order_interior(self) -> bool:
        """
        Return True if the first fine third-order program should try the interior method.

        With the policy's third-order mode on, that is when the coarse third-order program
        needed at least ``third_order_density`` simplex iterations per coarse grid point, or
        was infeasible (on replans from a moving state the coarse grid often cannot meet the
        boundary state where the fine one can, and the fine simplex then lacks the coarse
        binding rows), or when the coarse (6) already took ``second_order_density`` (then
        no coarse third-order program is solved). On an infeasible fine program the method
        gives up once its residual stops falling. Small grids (no coarse grid) keep the
        simplex (on Franka replans at 250 points the method made them 6-7 % slower in
        total; at 1000 points 5-10 % faster).
        """
        self._wait()
        if self._direct_interior:
            return True
        if self._policy.third_order == 'off' or not self._coarse:
            return False
        return (not self._third_feasible
                or self._third_density >= self._policy.third_order_density)

    def second_order_point(self) -> bool:
        """
        Return True if the fine (6) is to be solved by the interior method alone.

        Only its optimum is needed (a linearisation point; the third-order program after it
        is seeded from the point, not from a basis), which the method gives in 18-19
        iterations; the dual simplex took 260-564 iterations from the coarse seeds. With
        the policy's second-order mode 'point': not on grids without a coarse grid, and
        not on models whose cruise bounds on a span more than ``second_order_spread``
        (:func:`bounds_spread`).
        """
        return self._coarse_grid and self._second_point and not self.midpoint_rows

    def second_order_seeds(self, lp: LinearProgram) -> dict[str, Any]:
        """Return how the fine (6) ``lp`` is solved: the keywords of :meth:`.Runner.run`."""
        if self.second_order_point():  # the interior method takes no seeds
            return {'interior': True, 'vertex': False}
        guess, margin, rows = self.for_second(lp)
        return {'guess': guess, 'margin': margin, 'rows': rows}

    def cancel(self) -> None:
        """Drop the coarse third-order program if the worker has not started it."""
        if self._pending is not None:
            self._pending.cancel()

    def _wait(self) -> None:
        """Take the coarse third-order outcome from the worker, once it is there."""
        if self._pending is not None:
            pending, self._pending = self._pending, None
            self._store(pending.result())

    def rows(self, lp: LinearProgram) -> Optional[np.ndarray]:
        """Return the mask of the rows of ``lp`` whose limit binds nearby on the coarse grid."""
        self._wait()  # the binding rows of the coarse programs
        binding = self._binding.get(lp.order)
        if binding is None:
            return None
        labels, nodes = binding
        points = self.model.points
        # mark[label, node] counts the coarse binding rows of that label within the window
        mark = np.zeros((len(lp.labels), points + 1), dtype=np.int32)
        np.add.at(mark, (labels, np.clip(nodes - self.window, 0, points)), 1)
        np.add.at(mark, (labels, np.clip(nodes + self.window + 1, 0, points)), -1)
        near = np.cumsum(mark, axis=1) > 0
        inequality = lp.row_label >= 0
        return inequality & near[np.maximum(lp.row_label, 0), lp.row_node]

    def for_second(self, lp: LinearProgram
                   ) -> tuple[np.ndarray, Optional[float], Optional[np.ndarray]]:
        """Return the seed point, margin and rows for program (6)."""
        if self.second is not None:
            return self.second, self.margin, self.rows(lp)
        return _velocity_guess(self.model), None, None

    def for_third(self, second: LpSolution, lp: LinearProgram
                  ) -> tuple[np.ndarray, Optional[float], Optional[np.ndarray]]:
        """Return the seed point, margin and rows for the first third-order program."""
        guess = third_guess(self.model, second)
        self._wait()  # the coarse programs, when they are on the worker
        if self.second is not None:  # a coarse (6)
            return guess, self.margin, self.rows(lp)
        return guess, None, None


class Later:
    """
    A value computed on the worker thread, or on first use without ``overlap``.

    ``compute`` takes a function that says whether the value is still wanted: after
    :meth:`cancel` (the plan it is for has ended) it is not, and a computation that asks
    stops early (one worker thread serves every plan: what a stopped plan leaves running
    holds up the next plan's jobs).
    """

    def __init__(self, compute: Optional[Callable[[Callable[[], bool]], object]],
                 overlap: bool) -> None:
        self._compute = compute
        self._cancelled = threading.Event()
        self._future: Optional[Future] = None
        if compute is not None and overlap:
            self._future = worker().submit(compute, self._cancelled.is_set)
        self._done = compute is None
        self._value: object = None

    def value(self):
        """Return the computed value, or None without a function; waits for the worker."""
        if not self._done:
            self._value = (self._future.result() if self._future is not None
                           else self._compute(self._cancelled.is_set))
            self._done = True
        return self._value

    def cancel(self) -> None:
        """Say the value is no longer wanted: not started, it never runs; running, it may stop."""
        self._cancelled.set()
        if self._future is not None:
            self._future.cancel()


_WORKER: Optional[ThreadPoolExecutor] = None
_WORKER_LOCK = threading.Lock()


def worker() -> ThreadPoolExecutor:
    """Return the one worker thread that solves coarse programs alongside the caller."""
    global _WORKER
    with _WORKER_LOCK:
        if _WORKER is None:
            _WORKER = ThreadPoolExecutor(max_workers=1, thread_name_prefix='tlp-coarse')
        return _WORKER


def _binding_rows(lp: LinearProgram, x: np.ndarray, fine_node: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Return the labels and fine grid points of the inequality rows of ``lp`` binding at x."""
    slack = lp.row_upper - lp.matrix @ x
    binding = (lp.row_label >= 0) & (slack <= _BINDING * np.maximum(1.0, np.abs(lp.row_upper)))
    return lp.row_label[binding], fine_node[lp.row_node[binding]]


def _velocity_guess(model: GridModel) -> np.ndarray:
    """Return a on its upper bound and b = 0, the guess for (6) without a coarse grid."""
    a_guess = np.where(np.isfinite(model.a_max), model.a_max, 0.0)
    return np.concatenate([a_guess, np.zeros(model.points - 1)])


def solve_second(runner: Runner, seeds: Seeds, boundary: ParameterBoundary, name: str
                 ) -> tuple[LinearProgram, LpSolution]:
    """Solve the fine (6) for ``boundary`` (that of ``seeds``); return (lp, solution)."""
    lp = second_order_lp(runner.model, boundary, seeds.midpoint_rows)
    return lp, runner.run(name, lp, **seeds.second_order_seeds(lp))


def with_moving_ends_bounded(runner: Runner, seeds: Seeds, boundary: ParameterBoundary,
                             lp6: LinearProgram, bar: LpSolution
                             ) -> tuple[LinearProgram, LpSolution, Optional[tuple]]:
    """
    Return (6) solved with its moving ends bounded where it failed with them fixed.

    (6) holds b constant on an interval and its rows at both ends, the third-order programs
    b linear and their rows at the nodes: a moving end on a limit (a replan from a jerk- and
    torque-saturated state, a window's start) can meet every third-order row and miss those
    of (6). (6) only gives the linearisation point, so it is then solved with the moving
    ends bounded, and the third-order program decides. Returns (lp, solution, fixed): fixed
    is the failed (name, lp, solution) of the fixed ends, the failure to report if the plan
    fails later, or None when (6) planned as it was or had no moving end.
    """
    if bar.optimal or not (boundary.a_start > 0.0 or boundary.a_goal > 0.0):
        return lp6, bar, None
    fixed = ('second-order program (6)', lp6, bar)
    lp6 = second_order_lp(runner.model, boundary, seeds.midpoint_rows, moving_ends_fixed=False)
    how = seeds.second_order_seeds(lp6) if runner.model is seeds.model else {}
    return lp6, runner.run('(6) with its moving ends bounded', lp6, **how), fixed


def with_reference(lam: np.ndarray, reference: Optional[np.ndarray]) -> np.ndarray:
    """Return ``lam`` with the known values of ``reference`` (positive ones) in its place."""
    if reference is None:
        return lam
    known = np.isfinite(reference) & (reference > 0.0)
    return np.where(known, reference, lam)


def third_guess(model: GridModel, second: LpSolution) -> np.ndarray:
    """Return a point (a, b at grid points) from a second-order solution, to seed working sets."""
    points = model.points
    a = second.x[:points]
    b_interval = second.x[points:]
    b = np.concatenate([b_interval[:1], 0.5 * (b_interval[:-1] + b_interval[1:]),
                        b_interval[-1:]])
    return np.concatenate([a, b])


def bounds_spread(model: GridModel) -> float:
    """Return the ratio of the largest to the smallest finite positive cruise bound on a."""
    bound = model.cruise_bound()
    bound = bound[np.isfinite(bound) & (bound > 0.0)]
    return float(bound.max() / bound.min()) if bound.size else 1.0
