"""
The banded interior-point method: HiGHS's optimum, numpy and compiled iterations alike.

Programs are the reference programs at 250 grid points (conftest.py); the compiled
iterations are tested where they are built (scripts/test.sh requires them:
test_the_compiled_interior_iterations_are_built).
"""

from dataclasses import replace
import os
import re

import numpy as np
import pytest
import scipy.sparse as sp

from tlp_planner_ros.core.programs.program import INF
from tlp_planner_ros.core.solvers import HIGHS_ONLY, InteriorPointPolicy, solve, SolverOptions
from tlp_planner_ros.core.solvers import interior_point as ipm_module
from tlp_planner_ros.core.solvers.banded import banded_form, BandSystem
from tlp_planner_ros.core.solvers.interior_point import solve_interior
from tlp_planner_ros.core.solvers.policy import NATIVE_CONSTANTS

LAZY = SolverOptions()
FULL = SolverOptions(lazy_rows=False)
SOLVER_RTOL = 1e-6
CASES = ('butterfly', 'franka', 'random')
PROGRAMS = ('(6)', '(7)', '(10)', '(12)')
NATIVE = (False, True) if ipm_module.native_iterations is not None else (False,)


@pytest.mark.parametrize('program', PROGRAMS)
@pytest.mark.parametrize('case', CASES)
def test_interior_method_reaches_the_simplex_optimum(programs, max_violation, case, program):
    """The banded interior-point method: HiGHS's optimum, every row met to 1e-8."""
    lp = programs[case][program]
    inner = solve_interior(lp)
    assert inner.converged, inner.reason
    assert 10 <= inner.iterations <= 40
    assert lp.cost @ inner.x == pytest.approx(solve(lp, FULL).objective, rel=SOLVER_RTOL)
    assert max_violation(lp, inner.x) <= 1e-8


def test_the_compiled_interior_iterations_are_built():
    """scripts/setup.sh builds _ipm_native here (gcc); scripts/test.sh requires it."""
    if os.environ.get('TLP_REQUIRE_NATIVE') != '1' and ipm_module.native_iterations is None:
        pytest.skip('not built (no C compiler?) and TLP_REQUIRE_NATIVE is not set')
    assert ipm_module.native_iterations is not None, (
        'tlp_planner_ros.core.solvers._ipm_native is not built')
    assert ipm_module.NATIVE_DEFAULT or os.environ.get('TLP_IPM_NATIVE') == '0'


@pytest.mark.skipif(ipm_module.native_iterations is None, reason='_ipm_native is not built')
@pytest.mark.parametrize('program', PROGRAMS)
@pytest.mark.parametrize('case', CASES)
def test_compiled_and_numpy_interior_iterations_take_the_same_steps(programs, max_violation, case,
                                                                    program):
    """
    The compiled iterations are the numpy ones: same count, same optimum, same point.

    Rounding differs (sums in another order), and where the optimum is not a single point
    (the random spline's third-order programs) the two stop at different points of the
    optimal face, as close to it and as feasible; elsewhere at the same point to 1e-9.
    """
    lp = programs[case][program]
    numpy_run = solve_interior(lp, native=False)
    compiled = solve_interior(lp, native=True)
    assert numpy_run.converged and compiled.converged, (numpy_run.reason, compiled.reason)
    assert compiled.iterations == numpy_run.iterations
    assert lp.cost @ compiled.x == pytest.approx(lp.cost @ numpy_run.x, rel=1e-10)
    assert max_violation(lp, compiled.x) <= 1e-8
    if case != 'random' or program == '(6)':
        scale = np.maximum(np.abs(lp.col_lower), np.abs(lp.col_upper))
        np.testing.assert_array_less(np.abs(compiled.x - numpy_run.x), 1e-9 * scale + 1e-300)


@pytest.mark.skipif(ipm_module.native_iterations is None, reason='_ipm_native is not built')
def test_compiled_interior_iterations_check_their_input_and_pass_errors_on(programs):
    """Arrays of the wrong length, rows off the band: ValueError; should_stop's error: raised."""
    lp = programs['butterfly']['(7)']

    def broken():
        raise RuntimeError('from should_stop')

    with pytest.raises(RuntimeError, match='from should_stop'):
        solve_interior(lp, native=True, should_stop=broken)
    captured = {}
    original = ipm_module.native_iterations

    def spy(*arguments):
        captured['arguments'] = list(arguments)
        return original(*arguments)

    ipm_module.native_iterations = spy
    try:
        solve_interior(lp, native=True)
    finally:
        ipm_module.native_iterations = original
    arguments = captured['arguments']
    short = list(arguments)
    short[15] = short[15][:-1]  # hi, one column short
    with pytest.raises(ValueError, match='hi: expected'):
        original(*short)
    far = list(arguments)
    far[16] = far[16][::-1].copy()  # positions reversed: every row spans the whole band
    with pytest.raises(ValueError, match='spans more than the band'):
        original(*far)


@pytest.mark.parametrize('native', NATIVE)
def test_interior_method_gives_up_on_an_infeasible_program(programs, native):
    """An infeasible program: no convergence, a reason, and HiGHS's verdict in the end."""
    lp = programs['butterfly']['(7)']
    row_lower, row_upper = lp.row_lower.copy(), lp.row_upper.copy()
    row_lower[10] = row_upper[10] = 1e3  # a_11 - a_10 - h (b_10 + b_11) = 1000: impossible
    infeasible = replace(lp, row_lower=row_lower, row_upper=row_upper)
    inner = solve_interior(infeasible, native=native)
    assert not inner.converged and 'infeasible' in inner.reason
    assert inner.iterations <= 12  # a residual stuck at 1: given up at iteration 10
    result = solve(infeasible, LAZY, interior=True)
    assert result.status == 'Infeasible' and 'not converged' in result.interior


def test_interior_stall_rule_on_recorded_residuals():
    """
    The stall rule on residuals like those recorded on replans.

    An infeasible program's plateau is given up three iterations into it (13; the
    five-iteration rule alone: 15), a feasible fast start (flat near 60, then falling) never.
    """
    policy = InteriorPointPolicy()

    def first_stall(trajectory):
        for iteration in range(len(trajectory)):
            if ipm_module._stall_window(iteration, trajectory[iteration],
                                        trajectory[:iteration + 1], policy):
                return iteration
        return None

    infeasible = [0.3, 0.1, 0.02, 0.01, 6e-3, 3e-3, 1e-3, 7e-4, 5e-4, 3e-4, 2e-4] + [2e-4] * 20
    fast_start = ([60.0] * 7 + [50.0] * 5 + [40.0, 40.0, 30.0, 20.0, 10.0, 8.0, 6.0, 4.0, 3.0,
                                             2.0, 1.0, 0.8, 0.4, 0.3, 0.09, 0.03, 0.02, 9e-3,
                                             7e-3, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7])
    assert first_stall(infeasible) == 13
    assert first_stall(fast_start) is None
    assert first_stall([1.0] * 20) == 10  # a residual stuck high: the rule of 5 iterations


def test_interior_method_declines_programs_it_cannot_take(programs):
    """A row coupling far grid points (no band) or an unbounded column: declined, said why."""
    lp = programs['butterfly']['(6)']
    far = sp.csr_matrix(([1.0, 1.0], ([0, 0], [1, lp.structure[1] - 2])),
                        shape=(1, lp.cost.size))
    coupled = replace(
        lp, matrix=sp.vstack([lp.matrix, far]).tocsr(),
        row_lower=np.r_[lp.row_lower, -INF], row_upper=np.r_[lp.row_upper, 10.0],
        row_label=np.r_[lp.row_label, 0], row_node=np.r_[lp.row_node, 1],
        row_group=np.r_[lp.row_group, lp.row_group.max() + 1])
    declined = solve_interior(coupled)
    assert not declined.converged and 'not banded' in declined.reason
    col_upper = lp.col_upper.copy()
    col_upper[5] = INF
    unbounded = solve_interior(replace(lp, col_upper=col_upper))
    assert not unbounded.converged and 'unbounded' in unbounded.reason


def test_interior_newton_band_is_the_weighted_normal_matrix(programs):
    """The band assembled by one product equals A^T D A for random row weights D."""
    lp = programs['franka']['(7)']
    fixed = lp.col_lower == lp.col_upper
    free = np.flatnonzero(~fixed)
    form = banded_form(lp, free, np.where(fixed, lp.col_lower, 0.0))
    assert form.bandwidth <= 5
    inequality, position = form.inequality, form.position
    system = BandSystem(position, free.size, form.bandwidth, inequality,
                        form.equality.tocoo(), (1e-12, 1e-12))
    weights = np.random.default_rng(1).uniform(0.1, 10.0, inequality.shape[0])
    band = system.gather @ weights
    normal = (inequality.T @ sp.diags(weights) @ inequality).tocoo()
    places = system._flat(position[normal.row], position[normal.col])
    np.testing.assert_allclose(band[places], normal.data, rtol=1e-12, atol=0.0)
    assert np.abs(band).sum() == pytest.approx(np.abs(normal.data).sum(), rel=1e-12)


def test_interior_rows_of_negligible_weight_are_set_aside(programs, monkeypatch, max_violation):
    """The second reduction (weights z / s) carries fewer rows to the same optimum, no restart."""
    lp = programs['franka']['(7)']
    carried = []
    factorise = BandSystem.factorise

    def counted(system, weights, diagonal):
        carried.append(weights.size)
        return factorise(system, weights, diagonal)

    monkeypatch.setattr(BandSystem, 'factorise', counted)
    weighed = solve_interior(lp, native=False)  # the numpy iterations: factorise is counted
    with_weights = list(carried)
    carried.clear()
    unweighed = solve_interior(lp, InteriorPointPolicy(weigh_gap=0.0), native=False)  # never
    assert weighed.converged and unweighed.converged
    assert sum(with_weights) < 0.9 * sum(carried), (sum(with_weights), sum(carried))
    assert min(with_weights) < 0.5 * min(carried)
    assert abs(weighed.iterations - unweighed.iterations) <= 2  # no restart
    assert lp.cost @ weighed.x == pytest.approx(lp.cost @ unweighed.x, rel=1e-9)
    assert max_violation(lp, weighed.x) <= 1e-8


@pytest.mark.parametrize('native', NATIVE)
@pytest.mark.parametrize('case', CASES)
def test_interior_method_starts_on_the_rows_near_a_nearby_point(programs, max_violation, case,
                                                                native):
    """
    (10) started on the rows near (7)'s point: (10)'s optimum, on fewer rows, no restart.

    The rows (7)'s method carried to its end and those of (10) nearly binding at (7)'s
    point (:func:`.interior_point.rows_to_start`) are a fraction of (10)'s; the point is the
    one of a start on every row.
    """
    lp7, lp10 = programs[case]['(7)'], programs[case]['(10)']
    seven = solve_interior(lp7, native=native)
    assert seven.converged and seven.rows is not None
    assert seven.rows.shape == (lp7.matrix.shape[0],)
    assert np.all(seven.rows[lp7.row_lower == lp7.row_upper])  # the equalities are carried
    assert seven.rows.sum() < 0.5 * seven.rows.size  # far rows were set aside
    start = ipm_module.rows_to_start(lp10, seven.x, seven.rows)
    assert start.sum() < 0.8 * start.size
    whole = solve_interior(lp10, native=native)
    started = solve_interior(lp10, native=native, rows=start)
    assert started.converged, started.reason
    assert started.iterations <= whole.iterations + 3  # no start on every row again
    assert not started.restarted and not whole.restarted
    assert lp10.cost @ started.x == pytest.approx(lp10.cost @ whole.x, rel=1e-9)
    assert max_violation(lp10, started.x) <= 1e-8
    assert np.all(started.rows <= start | (lp10.row_lower == lp10.row_upper))


@pytest.mark.parametrize('native', NATIVE)
def test_interior_method_started_without_binding_rows_starts_again(programs, max_violation,
                                                                   native):
    """A start on too few rows (the equalities and the first 100): the optimum, restarted."""
    lp = programs['butterfly']['(10)']
    whole = solve_interior(lp, native=native)
    start = lp.row_lower == lp.row_upper
    start[np.flatnonzero(~start)[:100]] = True
    again = solve_interior(lp, native=native, rows=start)
    assert again.converged, again.reason
    assert again.restarted
    assert again.iterations > whole.iterations  # the first start's iterations are counted
    assert lp.cost @ again.x == pytest.approx(lp.cost @ whole.x, rel=1e-9)
    assert max_violation(lp, again.x) <= 1e-8


@pytest.mark.skipif(ipm_module.native_iterations is None, reason='_ipm_native is not built')
@pytest.mark.parametrize('case', ('butterfly', 'franka'))
def test_compiled_and_numpy_interior_iterations_start_on_the_same_rows(programs, case):
    """Started on a subset of the rows, the compiled iterations are still the numpy ones."""
    lp7, lp10 = programs[case]['(7)'], programs[case]['(10)']
    seven = solve_interior(lp7, native=False)
    start = ipm_module.rows_to_start(lp10, seven.x, seven.rows)
    numpy_run = solve_interior(lp10, native=False, rows=start)
    compiled = solve_interior(lp10, native=True, rows=start)
    assert numpy_run.converged and compiled.converged
    assert compiled.iterations == numpy_run.iterations
    np.testing.assert_array_equal(compiled.rows, numpy_run.rows)
    scale = np.maximum(np.abs(lp10.col_lower), np.abs(lp10.col_upper))
    np.testing.assert_array_less(np.abs(compiled.x - numpy_run.x), 1e-9 * scale + 1e-300)


@pytest.mark.parametrize('native', NATIVE)
def test_interior_rows_set_aside_too_early_restart_the_method(programs, max_violation, native):
    """Setting aside nearly every row, binding ones too: a restart on all rows, same optimum."""
    lp = programs['butterfly']['(7)']
    expected = solve_interior(lp, native=native)
    again = solve_interior(lp, InteriorPointPolicy(reduce_slack=1e-6), native=native)
    assert again.converged, again.reason
    assert again.restarted and not expected.restarted
    assert again.iterations > expected.iterations
    assert lp.cost @ again.x == pytest.approx(lp.cost @ expected.x, rel=1e-8)
    assert max_violation(lp, again.x) <= 1e-8


def test_the_compiled_iterations_take_the_constants_of_the_policy():
    """The C code's constants come in the order of NATIVE_CONSTANTS, each a field."""
    source = os.path.join(os.path.dirname(ipm_module.__file__), '_ipm_native.c')
    with open(source, encoding='utf-8') as handle:
        enum = re.search(r'enum \{\s*(K_STEP_FRACTION[^}]*)\}', handle.read()).group(1)
    names = [name.strip() for name in enum.split(',') if name.strip()]
    assert names[-1] == 'K_COUNT' and len(names) - 1 == len(NATIVE_CONSTANTS)
    short = {'primal_regularisation': 'PRIMAL_REG', 'dual_regularisation': 'DUAL_REG'}
    assert names[:-1] == ['K_' + short.get(field, field.upper()) for field in NATIVE_CONSTANTS]
    policy = InteriorPointPolicy()
    assert policy.method_constants() == tuple(float(getattr(policy, field))
                                              for field in NATIVE_CONSTANTS)


def test_the_policy_checks_its_modes():
    """A mode outside the listed ones is refused, naming the program."""
    with pytest.raises(ValueError, match='second_order'):
        InteriorPointPolicy(second_order='vertex')
    with pytest.raises(ValueError, match='third_order'):
        InteriorPointPolicy(third_order='auto')
    assert HIGHS_ONLY == InteriorPointPolicy(second_order='off', third_order='off')


@pytest.mark.parametrize('native', NATIVE)
def test_a_restart_starts_on_the_rows_kept_and_violated_first(native, monkeypatch):
    """The Franka seam's (7): its point violates rows set aside; again on the rows it kept."""
    from tlp_planner_ros.core.cases import franka_seam_case
    from tlp_planner_ros.core.planner import plan, PlannerOptions
    monkeypatch.setattr(ipm_module, 'NATIVE_DEFAULT', native)
    name = '_run_native' if native else '_run'
    original, runs = getattr(ipm_module, name), []

    def spy(*args):
        result, iterations, again = original(*args)
        runs.append((args[-1] is not None, result is not None, again is not None))
        return result, iterations, again

    monkeypatch.setattr(ipm_module, name, spy)
    problem = franka_seam_case(800)
    result = plan(problem)
    assert result.feasible, result.message
    # a start that converged but violates rows set aside, then a start on the rows it kept
    # and violated that converges: no start on every row after it
    again = [k for k, (_, _, hint) in enumerate(runs) if hint]
    assert again and all(runs[k + 1][0] for k in again), runs
    assert any(runs[k + 1][1] for k in again), runs
    simplex = plan(problem, PlannerOptions(solver=SolverOptions(interior=HIGHS_ONLY)))
    assert result.motion_time == pytest.approx(simplex.motion_time, rel=1e-6)
