"""
A primal-dual interior-point method for the banded programs of :mod:`..programs`.

The Newton system of every program is a band matrix in path order (:mod:`.banded`), so
each iteration costs time linear in the grid size. The dual simplex instead pays for the
long jerk-limited stretches of the optimum: the columns of its basis inverse spread over
them, and its iterations near the optimum cost 15 times the early ones.

The method is Mehrotra's predictor-corrector on

    minimise -cost^T x  subject to  E x = e,  A x <= u,  lower <= x <= upper,

with the fixed columns moved to the right-hand sides and every other column boxed (the
programs bound every column), started from the middle of the box. It stops when the
relative primal and dual residuals and the relative duality gap are below the tolerance.
Its point is not a vertex: :func:`.solve` either takes it as it is (a linearisation
point) or guesses the optimal basis from it for HiGHS to finish (:func:`.basis.basis_at`),
which gives the exact vertex, a basis to warm start the next program, and HiGHS's own
verdict. When the method does not converge (an infeasible program, a numerical
difficulty) it says why, and the caller solves the program without it. Which programs go
to it, and every constant it runs with: :class:`.policy.InteriorPointPolicy`.

The iterations run compiled when the optional extension ``_ipm_native`` is built
(:func:`_run_native`, the same steps as :func:`_run`: about half the time of the method on
the reference programs, and the GIL is released), in numpy otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
import time
from typing import Callable, Optional

import numpy as np
import scipy.sparse as sp

from .banded import banded_form, BandedForm, BandSystem
from .policy import InteriorPointPolicy
from ..programs.program import LinearProgram

try:  # the compiled iterations (_ipm_native.c), built by setup.py when a C compiler is there
    from ._ipm_native import run as native_iterations
except ImportError:  # pragma: no cover - depends on the build
    native_iterations = None

#: Whether :func:`solve_interior` runs the compiled iterations by default: when they are
#: built and the environment variable TLP_IPM_NATIVE is not '0' (to compare the two).
NATIVE_DEFAULT = native_iterations is not None and os.environ.get('TLP_IPM_NATIVE', '1') != '0'

# what the compiled iterations return, by the code they return
_NATIVE_OUTCOMES = ('converged', 'restart', 'stopped', 'breakdown', 'stall', 'singular',
                    'iterations')


@dataclass
class InteriorSolution:
    """
    Outcome of :func:`solve_interior`.

    ``x`` is the last iterate (every column of the program), ``iterations`` the number of
    Newton steps; ``reason`` says why the method stopped when it did not converge.
    ``rows`` (converged only) marks the program's rows the method carried to the end: the
    equalities and the inequality rows it had not set aside (a start for a program of the
    same rows, :func:`solve_interior`'s ``rows``). ``restarted``: the method started again
    on every row (a row it had set aside, or left out, bound after all).
    """

    converged: bool
    x: np.ndarray
    iterations: int
    solve_time: float
    reason: str = ''
    rows: Optional[np.ndarray] = None
    restarted: bool = False


def _stall_window(iteration: int, residual: float, residuals: list[float],
                  policy: InteriorPointPolicy) -> int:
    """Return the window over which the primal residual stalled (0: it did not)."""
    if residual <= policy.stall_residual:
        return 0
    for start, window, below in ((policy.near_iterations, policy.near_window,
                                  policy.near_residual),
                                 (policy.stall_iterations, policy.stall_window, np.inf)):
        if (iteration >= start and len(residuals) > window and residual < below
                and residual > policy.stall_ratio * residuals[-1 - window]):
            return window
    return 0


def _step(value: np.ndarray, change: np.ndarray) -> float:
    """Return the largest step in [0, 1] that keeps ``value + step * change`` >= 0."""
    if value.size == 0:
        return 1.0
    ratio = float(np.min(change / value))
    return 1.0 if ratio >= -1.0 else -1.0 / ratio


def _dot(left: np.ndarray, right: np.ndarray) -> float:
    """
    Return the inner product of two row vectors, without BLAS.

    OpenBLAS splits a dot product of more than 10 000 entries over its threads, and its
    idle threads then spin for a while: over the interior method's rows (15 751 on the
    butterfly (7), 36 022 on the Franka one) that kept a second core busy for the whole
    plan (CPU time 1.9 x the wall time on the butterfly and Franka cases, no faster).
    """
    return float(np.einsum('i,i->', left, right))


def _max_abs(values: np.ndarray) -> float:
    return float(np.max(np.abs(values))) if values.size else 0.0


def solve_interior(lp: LinearProgram, policy: InteriorPointPolicy = InteriorPointPolicy(),
                   should_stop: Optional[Callable[[], Optional[str]]] = None,
                   native: Optional[bool] = None, rows: Optional[np.ndarray] = None
                   ) -> InteriorSolution:
    """
    Solve ``lp`` (maximised) by the banded interior method with the constants of ``policy``.

    Returns not converged, with the reason, for a program whose columns are not all boxed
    or whose Newton system is not banded in path order. ``should_stop`` is asked before
    every iteration; when it returns a reason the method stops there (not converged,
    reason 'stopped: ...'). ``native``: run the compiled iterations (the same steps, see
    _ipm_native.c) or the numpy ones; None: :data:`NATIVE_DEFAULT`.

    ``rows`` (a mask over the program's rows, such as the ``rows`` of the solution of a
    program with the same rows at a nearby point) starts the method on those inequality
    rows only, the others set aside from the start as the method sets far rows aside
    itself: checked at the converged point, and a row it violates (or a failure on the
    subset) means a start on every row (:func:`_iterate`).
    """
    started = time.perf_counter()
    lower, upper = lp.col_lower, lp.col_upper
    fixed = lower == upper
    free = np.flatnonzero(~fixed)
    x_fixed = np.where(fixed, lower, 0.0)

    def outcome(converged: bool, x_free: np.ndarray, iterations: int,
                reason: str = '', kept: Optional[np.ndarray] = None) -> InteriorSolution:
        x = x_fixed.copy()
        x[free] = x_free
        carried = None
        if converged and kept is not None:  # kept: the form's inequality rows, by index
            carried = lp.row_lower == lp.row_upper
            carried[form.rows[kept]] = True
        return InteriorSolution(converged=converged, x=x, iterations=iterations,
                                solve_time=time.perf_counter() - started, reason=reason,
                                rows=carried)

    lo, hi = lower[free], upper[free]
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
            and np.all(np.abs(lo) < 1e20) and np.all(np.abs(hi) < 1e20)):
        return outcome(False, np.where(np.isfinite(lo), lo, 0.0), 0, 'a column is unbounded')
    if native is None:
        native = NATIVE_DEFAULT
    elif native and native_iterations is None:
        raise RuntimeError('the compiled interior-point iterations (_ipm_native) are not '
                           'built: run scripts/setup.sh (it needs a C compiler)')
    form = banded_form(lp, free, x_fixed, by_length=not native)
    if form.bandwidth > policy.max_bandwidth:
        return outcome(False, 0.5 * (lo + hi), 0,
                       f'not banded (half bandwidth {form.bandwidth})')
    c = -lp.cost[free]
    initial = None
    if rows is not None:
        initial = np.flatnonzero(np.asarray(rows, dtype=bool)[form.rows]).astype(np.int32)
        if initial.size in (0, form.rows.size):  # nothing set aside (or nothing to start on)
            initial = None
    if native:
        def run(reduce: bool, subset: Optional[np.ndarray]
                ) -> tuple[Optional[InteriorSolution], int, Optional[np.ndarray]]:
            return _run_native(form, c, lo, hi, policy, outcome, reduce, should_stop, subset)
    else:
        system = BandSystem(form.position, free.size, form.bandwidth, form.inequality,
                            form.equality.tocoo(),
                            (policy.primal_regularisation, policy.dual_regularisation))

        def run(reduce: bool, subset: Optional[np.ndarray]
                ) -> tuple[Optional[InteriorSolution], int, Optional[np.ndarray]]:
            return _run(system, c, form.inequality, form.u, form.equality, form.e, lo, hi,
                        policy, outcome, reduce, should_stop, subset)
    return _iterate(run, initial)


def rows_to_start(lp: LinearProgram, x: np.ndarray, carried: np.ndarray,
                  policy: InteriorPointPolicy = InteriorPointPolicy()) -> np.ndarray:
    """
    Return the rows of ``lp`` to start the method on, from a nearby program's point ``x``.

    ``carried`` marks the rows the method carried to the end of that program (its
    solution's ``rows``; ``lp`` may have more rows appended, which are all taken). Taken
    too: every row of ``lp`` whose slack at ``x`` is at most the method's own threshold for
    setting a row aside (``policy.reduce_slack`` of the size of its terms). The carried rows
    alone were too few for the Franka (10) after its (7): rows it had set aside by their
    weight bound there once re-linearised (a start on every row again, 59 instead of 29
    iterations); the near rows alone missed two rows of the butterfly's.
    """
    start = np.ones(lp.matrix.shape[0], dtype=bool)
    start[:carried.size] = carried
    size = np.abs(lp.row_upper) + abs(lp.matrix) @ np.abs(x)
    start |= lp.row_upper - lp.matrix @ x <= policy.reduce_slack * size
    return start


#: Starts again on the rows kept and violated, each adding the rows the one before violated
AGAIN_ROUNDS = 4
#: run(reduce, rows) -> (solution or None, iterations, rows to start again on or None)
_Run = Callable[[bool, Optional[np.ndarray]],
                tuple[Optional[InteriorSolution], int, Optional[np.ndarray]]]


def _iterate(run: _Run, initial: Optional[np.ndarray] = None) -> InteriorSolution:
    """
    Mehrotra predictor-corrector iterations from the middle of the column box.

    ``run(reduce, rows)`` does the iterations, :func:`_run` (numpy) or :func:`_run_native`
    (compiled). Once the iterates are nearly feasible and the gap has closed to a tenth, the
    rows far from binding are set aside (at that point none of the rows that bind at the
    optimum is among them on the reference cases, and they are most of the rows: 3-18 %
    less time), and once it has closed to 0.02 the rows of negligible weight z / s that are
    not close to binding either (the jerk rows of a 7-axis program, whose relative slacks
    stay small: a quarter fewer rows carried on the Franka (7)). If the converged point
    violates a row set aside, the method starts again on every row (bringing the rows
    back into the nearly converged iterates stalled it), first on the rows it kept and
    the ones it violates only, adding those the next point violates (at most
    :data:`AGAIN_ROUNDS` times; the Franka seam's (7) and (10) at 3 000 grid points: 7 000
    of 108 000 rows kept, 15 and 56 violated, converged on the second or third start,
    where a start on every row took a third of the plan). Started on
    the ``initial`` rows only (indices), a point violating a row left out, or a failure,
    means a start on every row, as above.
    """
    spent = 0
    starts: list[Optional[np.ndarray]] = ([initial] if initial is not None else []) + [None]
    rounds = 0
    while starts:
        subset = starts.pop(0)
        result, iterations, again = run(rounds == 0, subset)
        if result is not None:
            result.iterations += spent
            result.restarted = spent > 0
            return result
        spent += iterations
        if again is not None and rounds < AGAIN_ROUNDS:
            rounds += 1
            if subset is not None:
                again = np.union1d(again, subset).astype(np.int32)
            starts.insert(0, again)
    result, _, _ = run(False, None)  # every row, none set aside: always a result
    result.iterations += spent
    result.restarted = True
    return result


def _run_native(form: BandedForm, c: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                policy: InteriorPointPolicy,
                outcome: Callable[..., InteriorSolution], reduce: bool,
                should_stop: Optional[Callable[[], Optional[str]]] = None,
                initial: Optional[np.ndarray] = None
                ) -> tuple[Optional[InteriorSolution], int, Optional[np.ndarray]]:
    """
    Run the iterations of :func:`_run` compiled (_ipm_native.c): the same steps.

    The compiled loop assembles the band itself (column-major) from the rows and the
    positions along the path, and releases the GIL except to ask ``should_stop``.
    """
    A, E = form.inequality, form.equality
    index = np.int32
    x = np.empty(A.shape[1])
    kept = np.empty(A.shape[0], dtype=index)
    start = np.zeros(0, dtype=index) if initial is None else np.ascontiguousarray(initial, index)
    code, iterations, window, residual, earlier, stop, count = native_iterations(
        A.shape[0], A.shape[1], E.shape[0], form.position.size, form.bandwidth,
        A.indptr.astype(index), A.indices.astype(index), np.ascontiguousarray(A.data, float),
        E.indptr.astype(index), E.indices.astype(index), np.ascontiguousarray(E.data, float),
        np.ascontiguousarray(form.u, float), np.ascontiguousarray(form.e, float),
        np.ascontiguousarray(c, float), np.ascontiguousarray(lo, float),
        np.ascontiguousarray(hi, float), form.position.astype(index),
        np.array(policy.method_constants(), dtype=np.float64), x, float(policy.tolerance),
        int(policy.max_iterations), int(bool(reduce)), should_stop, start, kept)
    kind = _NATIVE_OUTCOMES[code]
    if kind == 'converged':
        return outcome(True, x, iterations, kept=kept[:count]), iterations, None
    if kind == 'restart':
        # converged on the rows kept (count of them) but violating some set aside
        again = None
        if count:
            again = _kept_and_violated(A @ x - form.u, kept[:count],
                                       policy.tolerance * (1.0 + _max_abs(form.u)))
        return None, iterations, again
    reasons = {
        'stopped': f'stopped: {stop}',
        'breakdown': 'numerical breakdown (not finite)',
        'stall': (f'primal residual {residual:.1e} after {iterations} iterations, '
                  f'{earlier:.1e} {window} before (the program may be infeasible)'),
        'singular': 'singular Newton system',
        'iterations': f'no convergence in {policy.max_iterations} iterations'}
    return outcome(False, x, iterations, reasons[kind]), iterations, None


def _kept_and_violated(excess: np.ndarray, kept: np.ndarray, tolerance: float) -> np.ndarray:
    """Return the rows ``kept`` and those whose ``excess`` (A x - u) is over ``tolerance``."""
    violated = excess > tolerance
    violated[kept] = True
    return np.flatnonzero(violated).astype(np.int32)


def _run(system: BandSystem, c: np.ndarray, A: sp.csr_matrix, u: np.ndarray,
         E: sp.csr_matrix, e: np.ndarray, lo: np.ndarray, hi: np.ndarray,
         policy: InteriorPointPolicy, outcome: Callable[..., InteriorSolution], reduce: bool,
         should_stop: Optional[Callable[[], Optional[str]]] = None,
         initial: Optional[np.ndarray] = None
         ) -> tuple[Optional[InteriorSolution], int, Optional[np.ndarray]]:
    """
    Run the iterations (see :func:`_iterate`), on the ``initial`` inequality rows only.

    Returns the solution, the iterations run and None; None instead of the solution, for
    another start, if rows were set aside (or left out) and the method then failed or its
    point violates one of them; then also the rows kept and violated to start on, where it
    converged.
    """
    full_A, full_u = A, u
    rhs_scale = 1.0 + _max_abs(u)  # over every row, also those left out
    active = np.arange(A.shape[0])
    subset = initial is not None
    if subset:
        active = np.asarray(initial, dtype=np.int64)
        A, u, system = full_A[active], full_u[active], system.rows(active)
    reduced = not reduce
    weighed = not reduce

    def failed(iteration: int, reason: str
               ) -> tuple[Optional[InteriorSolution], int, Optional[np.ndarray]]:
        if (reduce and reduced) or subset:
            return None, iteration, None
        return outcome(False, x, iteration, reason), iteration, None

    At, Et = A.T.tocsr(), E.T.tocsr()
    rows, columns = A.shape
    width = hi - lo
    x = 0.5 * (lo + hi)
    tolerance, max_iterations = policy.tolerance, policy.max_iterations
    s = np.maximum(u - A @ x, policy.start_slack)
    z = np.full(rows, policy.start_dual)
    wl = np.maximum(x - lo, 1e-2 * width)  # x - lo and hi - x, kept as variables
    wu = np.maximum(hi - x, 1e-2 * width)
    vl = np.full(columns, policy.start_dual)
    vu = np.full(columns, policy.start_dual)
    y = np.zeros(E.shape[0])
    count = rows + 2 * columns
    cost_scale = 1.0 + _max_abs(c)
    equality_scale = 1.0 + _max_abs(e)
    residuals: list[float] = []
    for iteration in range(max_iterations):
        stop = should_stop() if should_stop is not None else None
        if stop is not None:
            return outcome(False, x, iteration, f'stopped: {stop}'), iteration, None
        rd = c + At @ z + Et @ y - vl + vu
        re = E @ x - e
        rp = A @ x
        rp += s
        rp -= u
        rl = x - lo - wl
        ru = hi - x - wu
        s_z = _dot(s, z)
        mu = (s_z + wl @ vl + wu @ vu) / count
        primal = c @ x
        dual = -_dot(u, z) - (e @ y) + lo @ vl - hi @ vu
        primal_residual = max(_max_abs(rp) / rhs_scale, _max_abs(re) / equality_scale,
                              _max_abs(rl), _max_abs(ru))
        dual_residual = _max_abs(rd) / cost_scale
        gap = abs(primal - dual) / max(abs(primal), abs(dual), 1e-300)
        if primal_residual < tolerance and dual_residual < tolerance and gap < tolerance:
            if active.size < full_A.shape[0]:
                excess = full_A @ x - full_u
                excess[active] = 0.0
                if np.any(excess > tolerance * rhs_scale):
                    return None, iteration, _kept_and_violated(excess, active,
                                                               tolerance * rhs_scale)
            return outcome(True, x, iteration, kept=active), iteration, None
        far = None
        if (not reduced and gap < policy.reduce_gap
                and primal_residual < policy.reduce_residual):
            size = np.abs(u) + abs(A) @ np.abs(x)
            far = s > policy.reduce_slack * size
        elif (reduced and not weighed and gap < policy.weigh_gap
              and primal_residual < policy.reduce_residual):
            weighed = True
            weight = z / s
            size = np.abs(u) + abs(A) @ np.abs(x)
            far = ((weight < policy.weigh_ratio * weight.max())
                   & (s > policy.weigh_slack * size))
        if far is not None:
            reduced = True
            keep = np.flatnonzero(~far)
            active, s, z = active[keep], s[keep], z[keep]
            A, u = full_A[active], full_u[active]
            At, system = A.T.tocsr(), system.rows(keep)
            rows = active.size
            count = rows + 2 * columns
            continue
        if not np.isfinite(mu):
            return failed(iteration, 'numerical breakdown (not finite)')
        residuals.append(primal_residual)
        window = _stall_window(iteration, primal_residual, residuals, policy)
        if window:
            return failed(iteration, f'primal residual {primal_residual:.1e} after '
                          f'{iteration} iterations, {residuals[-1 - window]:.1e} '
                          f'{window} before (the program may be infeasible)')
        weight = z / s
        weight_l, weight_u = vl / wl, vu / wu
        factors = system.factorise(weight, weight_l + weight_u)
        if factors is None:
            return failed(iteration, 'singular Newton system')
        weighted_rp = weight * rp
        fixed_part = -rd - weight_l * rl + weight_u * ru  # of r1, the same in both steps

        def direction(q, rlc, ruc):
            # the Newton step for the complementarity targets s z = s q (rows), wl vl = rlc
            # and wu vu = ruc (bounds): ds = -rp - A dx and dz = -q - (z / s) ds
            r1 = fixed_part - At @ (weighted_rp - q) - rlc / wl + ruc / wu
            dx, dy = system.solve(factors, r1, -re)
            ds = A @ dx
            ds += rp
            np.negative(ds, out=ds)
            dz = weight * ds
            dz += q
            np.negative(dz, out=dz)
            dwl = dx + rl
            dvl = -(rlc + vl * dwl) / wl
            dwu = ru - dx
            dvu = -(ruc + vu * dwu) / wu
            return dx, dy, ds, dz, dwl, dvl, dwu, dvu

        lv, uv = wl * vl, wu * vu
        dx, dy, ds, dz, dwl, dvl, dwu, dvu = direction(z, lv, uv)  # predictor (q = z)
        ap = min(_step(s, ds), _step(wl, dwl), _step(wu, dwu))
        ad = min(_step(z, dz), _step(vl, dvl), _step(vu, dvu))
        # (s + ap ds) . (z + ad dz), term by term, and the same for the bounds
        mu_affine = (s_z + ad * _dot(s, dz) + ap * _dot(ds, z) + ap * ad * _dot(ds, dz)
                     + (wl + ap * dwl) @ (vl + ad * dvl)
                     + (wu + ap * dwu) @ (vu + ad * dvu)) / count
        target = (mu_affine / mu) ** 3 * mu
        q = ds * dz
        q -= target
        q /= s
        q += z
        dx, dy, ds, dz, dwl, dvl, dwu, dvu = direction(  # corrector
            q, lv + dwl * dvl - target, uv + dwu * dvu - target)
        ap = policy.step_fraction * min(_step(s, ds), _step(wl, dwl), _step(wu, dwu))
        ad = policy.step_fraction * min(_step(z, dz), _step(vl, dvl), _step(vu, dvu))
        x = x + ap * dx
        ds *= ap
        s = s + ds
        wl = wl + ap * dwl
        wu = wu + ap * dwu
        y = y + ad * dy
        dz *= ad
        z = z + dz
        vl = vl + ad * dvl
        vu = vu + ad * dvu
    return failed(max_iterations, f'no convergence in {max_iterations} iterations')
