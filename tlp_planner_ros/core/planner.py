"""
The planning pipeline: path -> constraints -> linear programs -> profile -> samples -> check.

:func:`plan` is the one entry point used by the CLI, the ROS node and the benchmarks. Bad
input raises ValueError naming the field before anything is solved; an infeasible problem
is not an exception but a :class:`PlanResult` with ``feasible = False`` and a report.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import time
from typing import Any, Callable, Optional

import numpy as np

from .algorithm import ALGORITHMS
from .algorithm.results import InfeasibilityReport, SolveRecord
from .constraints.base import Constraint
from .constraints.between import BetweenGridPoints
from .constraints.kinematic import kinematic_constraints
from .limits import LIMIT_KINDS
from .problem import PlanningProblem
from .programs.boundary import check_joint_states, check_within_limits, parameter_boundary
from .programs.grid import GridModel, ParameterBoundary
from .refinement import (grid_may_grow, grid_round_fits, REFINE_ROUNDS, refined_grid,
                         round_stop)
from .solvers import SolverOptions
from .stopping import PlanningStopped, StopCondition
from .timing.oscillation import Plateau, remove_oscillations, tangential_limits
from .timing.profile import Profile, ProfileStops
from .timing.timeline import sample, Timeline
from .timing.trajectory import SampledTrajectory
from .validation import flag, number, whole
from .verify import excess, sample_excess, Verification, verify

METHODS = tuple(ALGORITHMS)

# Grid points above this would need more than about a gigabyte for the programs and
# are refused before anything is allocated.
MAX_GRID_POINTS = 200_000
MIN_GRID_POINTS = 4
# A sampled trajectory longer than this (83 min at 1 kHz, about 1.5 GB for 7 axes) is
# refused rather than allocated.
MAX_SAMPLES = 5_000_000
# A limit exceeded on the samples by more than this fraction is named in the message.
LIMIT_WARNING = 1e-2


class TooManySamples(ValueError):
    """A planned motion too long to sample: ``samples`` at ``rate`` would exceed ``limit``."""

    def __init__(self, message: str, duration: float, rate: float, samples: int,
                 limit: int) -> None:
        """Keep the figures beside the message."""
        super().__init__(message)
        self.duration = duration
        self.rate = rate
        self.samples = samples
        self.limit = limit


@dataclass(frozen=True)
class PlannerOptions:
    """
    How to plan.

    ``method``: 'tlp' (TLP-ILM, default), 'lp' (baseline [2]) or 'second-order' (no jerk
    limit, a lower bound on motion time). ``grid_points`` overrides the problem's grid size.
    ``ilm_steps`` is M of Algorithm 1. ``oscillation_tolerance`` is epsilon of (15a)
    relative to the feedrate limit; plateaus are replaced only when a feedrate limit is set
    and ``remove_oscillations`` is true (TLP only by default, so baselines show their raw
    profile). ``plateau_min_length`` overrides L_min of (15b). ``velocity_midpoints`` also
    bounds the velocity at interval midpoints (see :meth:`GridModel.build`).
    ``between_grid_points`` (TLP only) also holds every limit between the grid points: the
    last program is solved again with rows wherever its profile exceeds a limit inside an
    interval (:mod:`.between`). ``sample_rate`` is the interpolation rate in Hz;
    ``sample_offset`` in [0, 1 / rate) puts the samples after the start on a grid that began
    before it (:func:`.profile.sample_times`: a window of a long path on the path's grid,
    so that its checks and refinement see the very samples its chunk keeps).
    ``refine_rounds``: where the samples still exceed a limit by more than
    ``refine_tolerance`` (a path feature narrower than the checks between grid points, a
    bulge between them at slow feeds), plan again on a grid with those intervals split, up
    to this many times, then add rows at those samples to the last program, up to this
    many times (:mod:`.refinement`); only when the limits are held between grid points
    (TLP with ``between_grid_points``), so that the baselines show their raw profile.
    ``refine_max_points`` caps the refined grid (None: :data:`MAX_GRID_POINTS`; the node
    passes its ``max_grid_points``). ``reject_excess``: with the limits held
    between grid points, a plan whose samples still exceed a limit by more than this
    fraction is reported infeasible (its trajectory kept for inspection); None: returned
    with a warning. ``max_samples``: a motion whose samples at ``sample_rate`` would be
    more is refused before sampling (:class:`TooManySamples`).
    """

    method: str = 'tlp'
    grid_points: Optional[int] = None
    ilm_steps: int = 10
    sample_rate: float = 1000.0
    sample_offset: float = 0.0
    remove_oscillations: Optional[bool] = None
    oscillation_tolerance: float = 0.01
    plateau_min_length: Optional[float] = None
    velocity_midpoints: bool = True
    between_grid_points: bool = True
    boundary_tolerance: float = 1e-6
    refine_rounds: int = REFINE_ROUNDS
    refine_tolerance: float = 2e-3
    refine_max_points: Optional[int] = None
    reject_excess: Optional[float] = 0.05
    max_samples: int = MAX_SAMPLES
    solver: SolverOptions = field(default_factory=SolverOptions)

    def validate(self) -> None:
        """Raise ValueError naming the first invalid option."""
        if self.method not in METHODS:
            raise ValueError(f'method: expected one of {", ".join(METHODS)}, got '
                             f'{self.method!r}')
        if self.grid_points is not None:
            _check_grid_points(self.grid_points)
        whole('ilm_steps', self.ilm_steps, 1)
        number('sample_rate', self.sample_rate, 0.0, open_low=True,
               expected='a positive rate in Hz')
        number('sample_offset', self.sample_offset, 0.0, 1.0 / self.sample_rate,
               open_high=True, expected='a time in [0, 1 / sample_rate) [s]')
        number('oscillation_tolerance', self.oscillation_tolerance, 0.0, 1.0, open_low=True,
               open_high=True, expected='a fraction of the feedrate in (0, 1)')
        number('boundary_tolerance', self.boundary_tolerance, 0.0, open_low=True,
               expected='a positive relative tolerance')
        whole('refine_rounds', self.refine_rounds, 0)
        number('refine_tolerance', self.refine_tolerance, 0.0, open_low=True,
               expected='a positive fraction of the limits')
        if self.refine_max_points is not None:
            whole('refine_max_points', self.refine_max_points, MIN_GRID_POINTS)
        whole('max_samples', self.max_samples, 2)
        if self.reject_excess is not None:
            number('reject_excess', self.reject_excess, 0.0, open_low=True,
                   expected='a positive fraction of the limits (or None)')
        if self.plateau_min_length is not None:
            number('plateau_min_length', self.plateau_min_length, 0.0,
                   expected="a length >= 0 (or None for the paper's L_min)")
        for name in ('velocity_midpoints', 'between_grid_points'):
            flag(name, getattr(self, name))
        if not isinstance(self.solver, SolverOptions):
            raise ValueError(f'solver: expected SolverOptions, got {self.solver!r}')

    @property
    def held_between_grid_points(self) -> bool:
        """
        Return True when the plan holds every limit between grid points too.

        Only then are its samples refined (``refine_rounds``) and checked
        (``reject_excess``): TLP with ``between_grid_points``.
        """
        return self.method == 'tlp' and self.between_grid_points


def _check_grid_points(points: Any, most: int = MAX_GRID_POINTS) -> int:
    """Validate a grid size (at most ``most``: one plan's, or a path's planned in windows)."""
    points = whole('grid_points', points, 0)
    if points < MIN_GRID_POINTS:
        raise ValueError(f'grid_points: expected at least {MIN_GRID_POINTS}, got {points}')
    if points > most:
        needs = (f'the programs would need about {points * 6e-6:.1f} GB; plan it in windows'
                 if most == MAX_GRID_POINTS else 'the grid alone would be too large')
        raise ValueError(f'grid_points: {points} is too large (at most {most}; {needs})')
    return points


@dataclass
class PlanResult:
    """
    Everything a caller may want from one planning request.

    ``motion_time`` is the duration of ``trajectory`` (the single definition used
    everywhere); ``planning_time`` is the wall time of the whole pipeline, from the path to
    the sampled trajectory (verification is timed separately in ``stage_times``).
    """

    feasible: bool
    message: str
    method: str
    grid_points: int
    ilm_steps: int = 0
    planning_time: float = 0.0
    trajectory: Optional[SampledTrajectory] = None
    verification: Optional[Verification] = None
    boundary: Optional[ParameterBoundary] = None
    objectives: dict[str, float] = field(default_factory=dict)
    stage_times: dict[str, float] = field(default_factory=dict)
    report: Optional[InfeasibilityReport] = None
    plateaus: list[Plateau] = field(default_factory=list)
    solves: list[SolveRecord] = field(default_factory=list)
    timeline: Optional[Timeline] = None
    path: Optional[Any] = None
    grid: Optional[np.ndarray] = None
    profile: Optional[Any] = None

    @property
    def motion_time(self) -> float:
        """Duration of the sampled trajectory [s], NaN when infeasible."""
        return self.trajectory.duration if self.trajectory is not None else float('nan')

    def state_at(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Exact joint positions, velocities, accelerations at times ``t`` [s] of the plan.

        Evaluated from the time mapping and the path, not interpolated between samples, so
        a replan can start from the state at any instant. Times are clipped to the motion.
        """
        if self.timeline is None or self.path is None:
            raise ValueError('state_at: the plan is infeasible, it has no motion')
        times = np.atleast_1d(np.asarray(t, dtype=float))
        s, sd, sdd, _ = self.timeline.state(times)
        start, end = self.path.domain
        geometry = self.path.evaluate(np.clip(s, start, end))
        qd = geometry.dq * sd[:, None]
        qdd = geometry.ddq * (sd ** 2)[:, None] + geometry.dq * sdd[:, None]
        if np.ndim(t) == 0:
            return geometry.q[0], qd[0], qdd[0]
        return geometry.q, qd, qdd

    def summary(self) -> dict[str, Any]:
        """Return the result as JSON-ready data (the keys of the ``tlp_plan`` output)."""
        return {
            'feasible': self.feasible,
            'message': self.message,
            'method': self.method,
            'motion_time': self.motion_time if self.feasible else None,
            'planning_time': self.planning_time,
            'grid_points': self.grid_points,
            'ilm_steps': self.ilm_steps,
            'samples': len(self.trajectory) if self.trajectory is not None else 0,
            'utilisation': self.verification.as_dict() if self.verification else {},
            'objectives': dict(self.objectives),
            'stage_times': dict(self.stage_times),
            'plateaus': sum(1 for p in self.plateaus if p.replaced),
            'lp_solves': [{'name': s.name, 'status': s.status, 'iterations': s.iterations,
                           'time': s.solve_time, 'rows': s.rows, 'warm_start': s.warm}
                          for s in self.solves],
        }


def build_constraints(problem: PlanningProblem) -> list[Constraint]:
    """Every constraint implied by the problem's limits (and robot model, for torque)."""
    constraints = kinematic_constraints(problem.limits)
    if problem.limits.bounds('torque') is not None:
        if problem.robot is None:
            raise ValueError('torque limits: a robot model is needed to plan with torque limits')
        from .constraints.torque import TorqueConstraint
        constraints.append(TorqueConstraint.from_limits(problem.robot, problem.limits))
    return constraints


def problem_grid(problem: PlanningProblem, options: PlannerOptions,
                 most: int = MAX_GRID_POINTS) -> np.ndarray:
    """
    Return the grid to plan on: the problem's own, or ``grid_points`` of the path's default.

    ``most`` bounds its size: :data:`MAX_GRID_POINTS` for one plan, more for a path planned
    in windows (:data:`.windows.MAX_PATH_POINTS`), each of which is one plan.
    """
    if problem.grid is not None and options.grid_points is None:
        grid = np.asarray(problem.grid, dtype=float)
        _check_grid_points(grid.size, most)
        if grid.ndim != 1 or not np.all(np.isfinite(grid)):
            raise ValueError('grid: expected a 1-D array of finite parameter values')
        if np.any(np.diff(grid) <= 0.0):
            bad = int(np.flatnonzero(np.diff(grid) <= 0.0)[0])
            raise ValueError(f'grid: must be strictly increasing; point {bad + 1} '
                             f'({grid[bad + 1]}) does not exceed point {bad} ({grid[bad]})')
        start, end = problem.path.domain
        if not (np.isclose(grid[0], start) and np.isclose(grid[-1], end)):
            raise ValueError(f'grid: must span the path domain [{start}, {end}], got '
                             f'[{grid[0]}, {grid[-1]}]')
        return grid
    points = _check_grid_points(options.grid_points or problem.grid_points, most)
    return problem.path.default_grid(points)


def check_position_limits(problem: PlanningProblem, geometry) -> None:
    """Raise ValueError when the path leaves the robot's joint position limits."""
    robot = problem.robot
    lower = np.asarray(robot.position_lower, dtype=float)
    upper = np.asarray(robot.position_upper, dtype=float)
    below = geometry.q < lower
    above = geometry.q > upper
    if np.any(below | above):
        node, joint = np.argwhere(below | above)[0]
        name = robot.joint_names[joint]
        knots = getattr(problem.path, 'knots', None)
        where = ''
        if knots is not None:
            segment = int(np.clip(np.searchsorted(knots, geometry.s[node]) - 1, 0,
                                  len(knots) - 2))
            where = f' (between waypoints {segment} and {segment + 1})'
        raise ValueError(f'path: joint {name} reaches {geometry.q[node, joint]:.6g} at '
                         f's = {geometry.s[node]:.6g}{where}, outside its position limits '
                         f'[{lower[joint]:.6g}, {upper[joint]:.6g}]')


def _reference(problem: PlanningProblem, grid: np.ndarray) -> Optional[np.ndarray]:
    """Validate the problem's reference profile against the grid (None when not given)."""
    if problem.reference is None:
        return None
    reference = np.asarray(problem.reference, dtype=float)
    if reference.shape != grid.shape:
        raise ValueError(f'reference: expected one value per grid point ({grid.size}), got '
                         f'shape {reference.shape}')
    known = np.isfinite(reference)
    if np.any(np.isinf(reference)) or np.any(reference[known] < 0.0):
        raise ValueError('reference: values must be s-dot^2 >= 0 (NaN where unknown)')
    return reference


def _slowest_stretch(profile: Profile, grid: np.ndarray) -> str:
    """
    Say where a very long motion spends its time, when one interval takes most of it.

    A motion too long to sample is either long all along (a long path, low limits) or
    crawls through one interval (s-dot near zero there: a profile that nearly stops, a
    joint that must cover a long way there); the second is worth pointing at.
    """
    durations = profile.interval_durations()
    slowest = int(np.argmax(durations))
    share = float(durations[slowest] / np.sum(durations))
    if share < 0.5:
        return ''
    speed = float(np.sqrt(max(min(profile.a[slowest], profile.a[slowest + 1]), 0.0)))
    return (f', {share:.0%} of it on interval {slowest} (s = {grid[slowest]:.6g} .. '
            f'{grid[slowest + 1]:.6g}, grid points {slowest} and {slowest + 1}), where s-dot '
            f'falls to {speed:.3g}')


def plan(problem: PlanningProblem, options: PlannerOptions = PlannerOptions(),
         stop: Optional[StopCondition] = None) -> PlanResult:
    """
    Plan a time-optimal, jerk-limited motion along ``problem.path``.

    Raises ValueError for invalid input (naming the field); returns an infeasible
    PlanResult with a report when the limits cannot be met. With ``stop`` (a deadline, a
    cancel request) it raises PlanningStopped as soon as a check finds it should stop:
    before every linear program (HiGHS's own time is bounded by the deadline), at every
    interior-point iteration, and before sampling.
    """
    started = time.perf_counter()
    options.validate()
    if problem.limits.dof != problem.path.dof:
        raise ValueError(f'limits: given for {problem.limits.dof} axes, the path has '
                         f'{problem.path.dof}')
    check_joint_states(problem.limits, problem.start, problem.goal)
    grid = problem_grid(problem, options)
    reference = _reference(problem, grid)
    result, tighten = _plan_on(problem, options, stop, grid, reference, started)
    if options.held_between_grid_points:
        if options.refine_rounds:
            result = _refined(problem, options, stop, result, tighten, reference,
                              options.refine_rounds, started)
        if options.reject_excess is not None:
            _reject_excess(result, options.reject_excess)
    return result


def _reject_excess(result: PlanResult, allowed: float) -> None:
    """
    Report a plan infeasible whose samples exceed a limit by more than ``allowed``.

    The programs hold every limit at and between the grid points; a plan still far over
    one on its samples after refinement is not a motion to trust (a fuzzed 2-axis spline
    with moving ends on 100 points: 24 x its jerk limit next to the goal,
    where the cuts between grid points conflicted with the goal state; on 200 points the
    programs prove it infeasible). The trajectory stays in the result for inspection.
    """
    if not result.feasible or result.verification is None:
        return
    if not excess(result.verification) > allowed:
        return
    notes = _exceeded(result.verification, allowed)
    result.feasible = False
    result.message = (
        f'infeasible: the planned motion exceeds its limits on the samples by more than '
        f'{allowed:.3g} ({", ".join(notes)}), on {result.grid_points} grid points: the '
        'limits could not be held between the grid points (typically a moving start or goal '
        'that the path cannot be followed from within the limits, or a path feature too '
        'narrow for the grid); try more grid points, a slower start or goal, or looser '
        'limits')


#: Holds a plan's limits at path parameters too: (s, stop) -> (profile, J*), or None when
#: nothing changed (a cut round of :func:`_refined`)
Tighten = Callable[[np.ndarray, Optional[StopCondition]], Optional[tuple[Profile, float]]]


def _plan_on(problem: PlanningProblem, options: PlannerOptions,
             stop: Optional[StopCondition], grid: np.ndarray,
             reference: Optional[np.ndarray], started: float, incremental: bool = False
             ) -> tuple[PlanResult, Optional[Tighten]]:
    """
    Plan on ``grid`` (validated), timed from ``started``: the pipeline of :func:`plan`.

    Also returns how to hold the plan's limits at more points (TLP with the rows between
    grid points; else None). ``incremental``: TLP by ILM at once
    (:func:`.algorithm.tlp.solve_tlp`).
    """
    stages: dict[str, float] = {}
    geometry = problem.path.evaluate(grid)
    for name in ('q', 'dq', 'ddq', 'dddq'):
        values = getattr(geometry, name)
        if not np.all(np.isfinite(values)):
            node = int(np.flatnonzero(~np.all(np.isfinite(values), axis=1))[0])
            raise ValueError(f'path: {name} is not finite at grid point {node} '
                             f'(s = {grid[node]:.6g})')
    if problem.robot is not None:
        check_position_limits(problem, geometry)
    boundary = parameter_boundary(geometry, problem.start, problem.goal,
                                  options.boundary_tolerance)
    midpoints = None
    if options.velocity_midpoints:
        midpoints = problem.path.evaluate(0.5 * (grid[:-1] + grid[1:]))
    constraints = build_constraints(problem)
    model = GridModel.build(geometry, constraints, midpoints)
    check_within_limits(model, boundary)
    # the programs see the motion on a time scale where a = s-dot^2 is near 1 (absolute
    # solver tolerances), the profile is scaled back
    scale = model.time_scale()
    between = None
    if options.held_between_grid_points:
        def evaluate_between(cancelled: Callable[[], bool]) -> Optional[BetweenGridPoints]:
            return BetweenGridPoints.build(problem.path, constraints, grid, time_scale=scale,
                                           cancelled=cancelled)
        between = evaluate_between
    stages['constraints'] = time.perf_counter() - started

    mark = time.perf_counter()
    scaled_model, scaled_boundary = model.time_scaled(scale), boundary.scaled(scale)
    if options.method == 'tlp':
        outcome = ALGORITHMS['tlp'](scaled_model, scaled_boundary, ilm_steps=options.ilm_steps,
                                    options=options.solver,
                                    reference=None if reference is None else reference * scale,
                                    stop=stop, between=between, incremental=incremental)
    elif options.method == 'lp':
        outcome = ALGORITHMS['lp'](scaled_model, scaled_boundary, options=options.solver,
                                   stop=stop,
                                   reference=None if reference is None else reference * scale)
    else:
        outcome = ALGORITHMS[options.method](scaled_model, scaled_boundary,
                                             options=options.solver, stop=stop)
    outcome = outcome.time_scaled(1.0 / scale)
    stages['programs'] = time.perf_counter() - mark
    result = PlanResult(feasible=outcome.feasible, message='', method=options.method,
                        grid_points=int(grid.size), ilm_steps=outcome.ilm_steps,
                        boundary=boundary, objectives=outcome.objectives, grid=grid,
                        stage_times=stages, report=outcome.report, solves=outcome.solves)
    if not outcome.feasible:
        result.message = outcome.report.message()
        result.planning_time = time.perf_counter() - started
        return result, None
    tightening = outcome.tightening

    def tighten(s: np.ndarray, round_stop: Optional[StopCondition]
                ) -> Optional[tuple[Profile, float]]:
        points = BetweenGridPoints.at(problem.path, constraints, grid, s, time_scale=scale)
        profile = tightening.at(points, round_stop)
        if profile is None:
            return None
        return profile.time_scaled(1.0 / scale), tightening.solution.objective / scale
    held = between is not None and tightening is not None
    return (_finish(problem, options, stop, result, outcome.profile, started),
            tighten if held else None)


def _finish(problem: PlanningProblem, options: PlannerOptions,
            stop: Optional[StopCondition], result: PlanResult, profile: Profile,
            started: float) -> PlanResult:
    """Time, sample and verify the programs' ``profile`` into ``result`` (from ``started``)."""
    grid, stages = result.grid, result.stage_times
    rest = profile.rest_interval()
    if rest is not None:
        # an optimum of the linearised programs that comes to rest inside the path: the
        # linearisation at a near-zero point (a <= 3 lambda) holds it there
        interval, reason = rest
        result.feasible = False
        result.message = (
            f'infeasible: the planned profile stops on interval {interval} (s = '
            f'{grid[interval]:.6g} .. {grid[interval + 1]:.6g}, grid points {interval} and '
            f'{interval + 1}): it {reason}, so the goal is never reached; the programs '
            'found no way through this stretch at positive speed (typically a very tight bend '
            'of the path between close waypoints, or a slow feed through a near-cusp)')
        result.planning_time = time.perf_counter() - started
        return result

    if stop is not None:
        stop.check('sampling')
    mark = time.perf_counter()
    limits = problem.limits
    remove = options.remove_oscillations
    if remove is None:
        remove = options.method == 'tlp'
    acceleration, jerk = tangential_limits(limits)
    try:
        if (remove and limits.feedrate is not None and np.isfinite(jerk)
                and np.isfinite(acceleration)):
            timeline, result.plateaus = remove_oscillations(
                profile, problem.path, limits, options.oscillation_tolerance,
                options.plateau_min_length, cruise_rate=options.sample_rate, robot=problem.robot)
        else:
            timeline = Timeline.from_profile(profile)
    except ProfileStops as error:  # a stop rest_interval did not see: no input error
        result.feasible = False
        result.message = (f'infeasible: the planned {error}, so the goal is never reached '
                          '(the programs found no way through this stretch at positive speed)')
        result.planning_time = time.perf_counter() - started
        return result
    result.timeline = timeline
    result.path = problem.path
    result.profile = profile
    samples = int(np.floor(timeline.duration * options.sample_rate)) + 2
    if samples > options.max_samples:
        raise TooManySamples(
            f'sample_rate: {timeline.duration:.1f} s of motion at {options.sample_rate:g} Hz '
            f'would be {samples:.3g} samples (at most {options.max_samples})'
            f'{_slowest_stretch(profile, grid)}; lower the rate or split the path',
            timeline.duration, options.sample_rate, samples, options.max_samples)
    result.trajectory = sample(timeline, problem.path, options.sample_rate,
                               options.sample_offset)
    stages['sampling'] = time.perf_counter() - mark
    result.planning_time = time.perf_counter() - started

    mark = time.perf_counter()
    result.verification = verify(result.trajectory, limits, problem.robot)
    stages['verification'] = time.perf_counter() - mark
    result.message = _planned_message(result)
    return result


def _planned_message(result: PlanResult, refinement: str = '') -> str:
    """Say what a feasible plan is: motion time, grid, planning time, what was done."""
    plateau_note = ''
    replaced = sum(1 for p in result.plateaus if p.replaced)
    if replaced:
        plateau_note = f', {replaced} feedrate plateau(s) smoothed'
    ilm_note = f' using {result.ilm_steps} ILM steps' if result.ilm_steps else ''
    return (f'planned {result.motion_time:.4f} s of motion on {result.grid_points} grid '
            f'points in {result.planning_time * 1e3:.1f} ms{ilm_note}{plateau_note}'
            f'{refinement}{_excess_note(result.verification)}')


def _refined(problem: PlanningProblem, options: PlannerOptions,
             stop: Optional[StopCondition], result: PlanResult, tighten: Optional[Tighten],
             reference: Optional[np.ndarray], rounds: int, started: float) -> PlanResult:
    """
    Hold the limits at the samples that exceed them: grid rounds, then cut rounds.

    ``result`` is the plan on the first grid, ``tighten`` how to hold its limits at more
    points (None: no cut rounds), and ``reference`` the problem's reference profile on its
    grid (validated), carried to every refined grid. While the samples exceed a limit by
    more than ``options.refine_tolerance``, up to ``rounds`` grid rounds run as long as the
    grid may grow and each fits the deadline (:mod:`.refinement`; a round can be worse
    than the one before and the next better: new features of the profile show at first);
    then up to ``rounds`` cut rounds on the plan that exceeds its limits least, while they
    lower its excess. That plan is returned. A grid round whose plan fails or whose new
    grid points are refused (a joint outside its position limits between the old points)
    ends the grid rounds; a deadline ends all of them (the best plan so far is returned,
    with time left to use it; a cancel request still raises).
    """
    first_points = result.grid_points
    most = min(options.refine_max_points or MAX_GRID_POINTS, MAX_GRID_POINTS)
    best, best_tighten = result, tighten
    current = result
    grid_rounds = cut_rounds = cut_points = split = 0
    stopped = ''
    try:
        while grid_rounds < rounds and _over(current, options):
            grid, marked = refined_grid(current.grid, _exceeding(problem, options, current))
            if not grid_may_grow(grid.size, first_points, most):
                break
            if not grid_round_fits(stop, current.planning_time, current.grid_points,
                                   grid.size):
                stopped = ' (grid refinement skipped: it would not end before the deadline)'
                break
            carried = None
            if reference is not None:  # on the first grid's points, NaN on the new ones
                carried = np.full(grid.size, np.nan)
                carried[np.searchsorted(grid, result.grid)] = reference
            try:  # a plan by ILM ((7) infeasible) is planned by ILM again
                current, tighten = _plan_on(problem, options, round_stop(stop), grid,
                                            carried, time.perf_counter(),
                                            incremental=current.ilm_steps > 0)
            except ValueError as error:  # the first plan stands; say why there is no better
                stopped = f' (grid refinement stopped: {error})'
                break
            grid_rounds, split = grid_rounds + 1, split + marked
            if current.feasible and excess(current.verification) < excess(best.verification):
                best, best_tighten = current, tighten
        while cut_rounds < rounds and best_tighten is not None and _over(best, options):
            exceeding = _exceeding(problem, options, best)
            held = _held_at(problem, options, stop, best, best_tighten, exceeding)
            cut_rounds += 1
            if (held is None or not held.feasible
                    or not excess(held.verification) < excess(best.verification)):
                break  # the rows at the samples lower nothing
            best, cut_points = held, cut_points + exceeding.size
    except PlanningStopped as error:
        if error.cancelled:
            raise
        stopped = ' (refinement stopped before the deadline)'
    if not (grid_rounds or cut_rounds or stopped):
        return result
    # the whole wait, every round included, but the returned plan's own verification
    elapsed = time.perf_counter() - started
    best.stage_times['refinement'] = elapsed - result.planning_time
    best.planning_time = elapsed - best.stage_times.get('verification', 0.0)
    tolerance = f'{options.refine_tolerance:g}'
    note = ''
    if best.grid_points != first_points:
        note += (f', grid refined where the samples exceeded a limit by more than {tolerance} '
                 f'({grid_rounds} round(s), {split} intervals split, {first_points} -> '
                 f'{best.grid_points} points)')
    if cut_points:
        note += (f', limits held by rows at {cut_points} sample(s) that exceeded them by more '
                 f'than {tolerance} ({cut_rounds} round(s))')
    if best is result and (grid_rounds or cut_rounds):
        note = (f', no plan held the limits better at the samples that exceed them '
                f'({grid_rounds} round(s) on a refined grid, {split} intervals split; '
                f'{cut_rounds} with rows at the samples)')
    best.message = _planned_message(best, note + stopped) if best.feasible else best.message
    return best


def _exceeding(problem: PlanningProblem, options: PlannerOptions, result: PlanResult
               ) -> np.ndarray:
    """Return the path parameters of the samples over a limit by more than the tolerance."""
    over = sample_excess(result.trajectory, problem.limits, problem.robot)
    return result.trajectory.s[over > options.refine_tolerance]


def _over(result: PlanResult, options: PlannerOptions) -> bool:
    """Return True for a plan whose samples exceed a limit by more than the tolerance."""
    return (result.feasible and result.trajectory is not None
            and excess(result.verification) > options.refine_tolerance)


def _held_at(problem: PlanningProblem, options: PlannerOptions,
             stop: Optional[StopCondition], current: PlanResult, tighten: Tighten,
             s: np.ndarray) -> Optional[PlanResult]:
    """Return ``current`` with its limits held at the path parameters ``s`` (a cut round)."""
    mark = time.perf_counter()
    within = round_stop(stop)
    held = tighten(s, within)
    if held is None:
        return None
    profile, objective = held
    again = replace(current, stage_times=dict(current.stage_times), plateaus=[], message='',
                    objectives=dict(current.objectives, J_star=objective))
    return _finish(problem, options, within, again, profile, mark)


def _excess_note(check: Verification) -> str:
    """
    Say which limits the samples exceed by more than LIMIT_WARNING, and where ('' if none).

    The programs hold the limits at the grid points and, with rows, between them, within
    the solver's tolerances; what is left shows on the samples (0.1 % on the benchmark
    cases). More than that is worth a line in the message, not only in the utilisation
    (a path whose bounds on s-dot^2 span ten orders of magnitude: 17 %).
    """
    notes = _exceeded(check, LIMIT_WARNING)
    if not notes:
        return ''
    return '; warning: the samples exceed ' + ', '.join(notes)


def _exceeded(check: Verification, allowed: float) -> list[str]:
    """Name every limit the samples exceed by more than ``allowed``: how much and where."""
    notes = []
    for kind in LIMIT_KINDS:
        peak = check.peaks.get(kind)
        ratio = getattr(check, kind)
        if ratio is not None and peak is not None and ratio > 1.0 + allowed:
            notes.append(f'{kind} {ratio:.3g} x its limit (axis {peak.axis} at '
                         f't = {peak.time:.4g} s)')
    if check.feedrate_overshoot is not None and check.feedrate_overshoot > allowed:
        notes.append(f'feedrate {1.0 + check.feedrate_overshoot:.3g} x its limit (at '
                     f't = {check.feedrate_time:.4g} s)')
    return notes
