"""
What the service and the topic worker share: a request's settings, Cartesian plans, messages.

ROS-light (message fields, no rclpy). :func:`request_settings` applies a request's method,
grid and scaled limits to the node's configuration (:class:`.parameters.NodeConfig`);
:func:`plan_cartesian` plans a ``nav_msgs/Path`` through inverse kinematics from a seed;
the rest words the answers to plans that stop at ``max_planning_time`` or would be too long.
"""

from __future__ import annotations

from dataclasses import replace
import time
from typing import Any, Mapping, Optional

import numpy as np

from .conversions import parse_poses
from .parameters import NodeConfig
from ..core.limits import LIMIT_KINDS, Limits
from ..core.planner import METHODS, TooManySamples
from ..core.problem import BoundaryState
from ..core.stopping import PlanningStopped, StopCondition
from ..online.requests import ik_waypoints, plan_waypoints, Planned, scale_factor, Settings


def request_settings(config: NodeConfig, limits: Optional[Limits] = None, method: str = '',
                     grid_points: int = 0, torque_scaling: float = 1.0,
                     moving: bool = False) -> Settings:
    """
    Return how to plan one request: the configuration with the request's overrides.

    ``limits`` (already scaled; default the configuration's), ``method`` and ``grid_points``
    (empty or 0: the configuration's) come from the request; ``moving`` plans a replan
    from a motion in execution (``replan_grid_points``, the blend). ValueError for a
    method or a grid the node does not take.
    """
    options = config.replanner if moving else config.planner
    if method and method not in METHODS:
        raise ValueError(f'method: expected one of {", ".join(METHODS)} (or an empty string '
                         f'for {options.method!r}), got {method!r}')
    grid = int(grid_points) or options.grid_points
    if grid > config.max_grid_points:
        raise ValueError(f'grid_points: {grid} is more than max_grid_points '
                         f'({config.max_grid_points})')
    if method or grid != options.grid_points:
        options = replace(options, method=method or options.method, grid_points=grid)
    source = 'limits.torque' if torque_scaling == 1.0 else \
        f"limits.torque times the request's torque_scaling {torque_scaling:g}"
    return Settings(limits=config.limits if limits is None else limits, options=options,
                    blend=config.blend, torque_source=source)


def scalings(request: Any) -> dict[str, float]:
    """Return the limit scaling factors of a service request (ValueError if out of range)."""
    return {kind: scale_factor(f'{kind}_scaling', getattr(request, f'{kind}_scaling'))
            for kind in LIMIT_KINDS}


def end_effector(config: NodeConfig) -> int:
    """Return the frame that Cartesian poses place; ValueError when none is set."""
    if config.end_effector_id < 0:
        raise ValueError('end_effector_frame is not set: Cartesian requests need it')
    return config.end_effector_id


def plan_cartesian(robot, config: NodeConfig, msg: Any, settings: Settings,
                   seed: np.ndarray, start: BoundaryState, goal: BoundaryState,
                   stop: Optional[StopCondition] = None) -> Planned:
    """IK from ``seed`` along the poses of ``msg`` (nav_msgs/Path), then a plan through them."""
    frame = end_effector(config)
    poses = parse_poses(msg, config.base_frame, config.max_waypoints)
    started = time.perf_counter()
    waypoints = ik_waypoints(robot, frame, poses, seed, config.ik, config.base_placement)
    ik_time = time.perf_counter() - started
    labels = ['start_state'] + [f'cartesian_path.poses[{i}]' for i in range(len(poses))]
    planned = plan_waypoints(robot, waypoints, start, goal, settings, labels, stop)
    planned.ik_time = ik_time
    planned.total_time += ik_time
    return planned


def deadline(config: NodeConfig, started: float) -> Optional[float]:
    """Return the ``time.perf_counter()`` at which ``max_planning_time`` stops a plan."""
    return started + config.max_planning_time if config.max_planning_time > 0.0 else None


def too_long(error: TooManySamples, config: NodeConfig,
             factors: Mapping[str, float]) -> str:
    """Say that a plan's trajectory would exceed max_trajectory_points, and what made it long."""
    slow = [f'{kind}_scaling {value:g}' for kind, value in factors.items() if value < 1.0]
    verb = 'makes' if len(slow) == 1 else 'make'
    cause = (f'{" and ".join(slow)} {verb} the motion that slow; raise the scaling, or split '
             'the path' if slow else 'the limits make the motion that slow; split the path, '
             'send it on the joint_path topic (long paths are published in chunks), or raise '
             'max_trajectory_points if the controller takes it')
    return (f'the trajectory would last {error.duration:.4g} s: {error.samples} points at '
            f'{error.rate:g} Hz, more than max_trajectory_points '
            f'({config.max_trajectory_points}); {cause}')


def timed_out(stopped: PlanningStopped, config: NodeConfig, started: float) -> str:
    """Say that a plan stopped at ``max_planning_time``."""
    return (f'{stopped.reason} after {time.perf_counter() - started:.3f} s: max_planning_time '
            f'is {config.max_planning_time:g} s (raise it, or lower grid_points)')
