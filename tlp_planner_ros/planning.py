"""
Requests as plain data -> planning problems -> plans, shared by the service and the topics.

ROS-free. Everything goes through :func:`tlp_planner_ros.core.planner.plan`; invalid input
raises ValueError (naming what and where), an infeasible problem comes back as a
:class:`Planned` whose ``result.feasible`` is False.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import threading
import time
from typing import Optional, Sequence
import warnings

import numpy as np

from .core.ik import IKOptions, solve_path
from .core.limits import Limits
from .core.paths import SplinePath
from .core.planner import plan, PlannerOptions, PlanResult
from .core.problem import BoundaryState, PlanningProblem
from .splice import drop_repeats, splice_path, SplicePoint

# warnings.catch_warnings changes process-wide state: one planning thread at a time in it.
_WARNINGS = threading.Lock()


@dataclass(frozen=True)
class Settings:
    """How to plan one request: limits (already scaled) and the planner's options."""

    limits: Limits
    method: str = 'tlp'
    grid_points: int = 1000
    ilm_steps: int = 10
    oscillation_tolerance: float = 0.01
    sample_rate: float = 1000.0
    blend_time: float = 0.2

    def options(self) -> PlannerOptions:
        """Return the planner options; the grid is always given by the problem."""
        return PlannerOptions(method=self.method, grid_points=None, ilm_steps=self.ilm_steps,
                              sample_rate=self.sample_rate,
                              oscillation_tolerance=self.oscillation_tolerance)


@dataclass
class Planned:
    """A plan with what it was made from: grid, waypoints, notes (warnings), timings."""

    result: PlanResult
    grid: np.ndarray
    waypoints: np.ndarray
    notes: list[str] = field(default_factory=list)
    splice: Optional[SplicePoint] = None
    dropped: int = 0
    ik_time: float = 0.0
    total_time: float = 0.0


def scale_factor(name: str, value: float) -> float:
    """Check a limit scaling factor of a request: 0 means 1, else in (0, 1]."""
    value = float(value)
    if value == 0.0:
        return 1.0
    if not (np.isfinite(value) and 0.0 < value <= 1.0):
        raise ValueError(f'{name}: expected a factor in (0, 1] (0 for 1), got {value}')
    return value


def through_states(waypoints: np.ndarray, start: BoundaryState, goal: BoundaryState,
                   notes: list[str]) -> SplinePath:
    """:meth:`SplinePath.through_states`, with its warnings added to ``notes``."""
    with _WARNINGS, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        path, _ = SplinePath.through_states(waypoints, start.velocity, start.acceleration,
                                            goal.velocity, goal.acceleration)
    notes.extend(str(item.message) for item in caught)
    return path


def plan_waypoints(robot, waypoints: np.ndarray, start: BoundaryState, goal: BoundaryState,
                   settings: Settings, labels: Optional[Sequence[str]] = None) -> Planned:
    """
    Plan along a quintic spline through ``waypoints`` (model order), tangent to the states.

    ``labels`` name the waypoints in notes (default ``waypoint i``).
    """
    started = time.perf_counter()
    notes: list[str] = []
    points, repeated = drop_repeats(waypoints)
    if repeated:
        names = [labels[i] if labels else f'waypoint {i}' for i in repeated]
        notes.append(f'removed {len(repeated)} repeated waypoint(s), each equal to the one '
                     f'before it: {", ".join(names[:10])}{" ..." if len(names) > 10 else ""}')
    path = through_states(points, start, goal, notes)
    grid = path.default_grid(settings.grid_points)
    problem = PlanningProblem(path=path, limits=settings.limits, robot=robot, start=start,
                              goal=goal, grid=grid, grid_points=int(grid.size))
    result = plan(problem, settings.options())
    return Planned(result=result, grid=grid, waypoints=points, notes=notes,
                   total_time=time.perf_counter() - started)


def plan_from_splice(robot, splice: SplicePoint, waypoints: np.ndarray, goal: BoundaryState,
                     settings: Settings) -> Planned:
    """Plan from a splice point of the motion in execution through ``waypoints``."""
    started = time.perf_counter()
    spliced = splice_path(splice, waypoints, goal, settings.blend_time, settings.grid_points)
    problem = PlanningProblem(path=spliced.path, limits=settings.limits, robot=robot,
                              start=splice.start, goal=goal, grid=spliced.grid,
                              grid_points=int(spliced.grid.size), reference=spliced.reference)
    result = plan(problem, settings.options())
    return Planned(result=result, grid=spliced.grid, waypoints=spliced.waypoints, notes=[],
                   splice=splice, dropped=spliced.dropped,
                   total_time=time.perf_counter() - started)


def ik_waypoints(robot, frame: int, poses: Sequence, seed: np.ndarray, options: IKOptions,
                 base_placement=None) -> np.ndarray:
    """
    Joint waypoints for Cartesian poses: the seed, then one IK solution per pose.

    ``poses`` are :class:`pinocchio.SE3` in the base frame; ``base_placement`` (the base
    frame in the model's world frame) maps them to the model's world frame first.
    """
    targets = list(poses)
    if base_placement is not None and not base_placement.isIdentity():
        targets = [base_placement * target for target in targets]
    solutions = solve_path(robot, frame, targets, seed, options)
    return np.vstack([np.asarray(seed, dtype=float)[None, :], solutions])
