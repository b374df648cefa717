"""
Planning requests from files: a YAML request, or a pre-sampled path in an NPZ file.

YAML request (every key optional except a path: ``waypoints`` or ``case``)::

    case: franka            # a reference case (its path and limits; robot, waypoints, start,
                            # goal, limits, config are then refused): butterfly, franka, or a
                            # long pass of core.cases, mold (1 h), mold-3h, blade, seam;
                            # {name: mold, lines: N} (blade: turns, seam: poses) sizes one
    robot: franka_panda     # or {urdf: PATH, joint_names: [...]}; needed for torque limits
    joint_names: [...]      # names of the axes (default: the robot's, else axis0, axis1, ..)
    waypoints: [[...], ...] # joint positions; the first is where the motion starts
    start: {velocity: [...], acceleration: [...]}   # joint space; omitted means at rest
    goal: {velocity: [...], acceleration: [...]}
    limits: {...}           # see :mod:`.limits_file`; a MoveIt ``joint_limits`` block works too
    config: config/franka.yaml   # take limits from a node parameter file (relative to here)
    grid_points: 1000
    method: tlp             # tlp, lp, second-order
    ilm_steps: 10
    sample_rate: 1000.0
    oscillation_tolerance: 0.01
    refine_rounds: 3        # grid refinement where the samples exceed a limit (0: none)

NPZ path: ``s`` (grid, increasing), ``q``, ``dq``, ``ddq``, ``dddq`` (grid x axes,
derivatives with respect to s), per-axis ``vmax``, ``vmin``, ``amax``, ``amin``, ``jmax``,
``jmin``, optional ``feedrate_max`` (with ``feedrate_axes``, the indices of the axes it
bounds), and joint-space ``start_velocity``,
``start_acceleration``, ``goal_velocity``, ``goal_acceleration``. The plan uses exactly the
given grid.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path as FilePath
from typing import Any, Mapping, Optional

import numpy as np

from .limits_file import limits_from_mapping
from .writers import open_writer
from ..core.limits import Limits
from ..core.planner import PlannerOptions
from ..core.problem import BoundaryState, PlanningProblem
from ..core.validation import number, numbers, whole

REQUEST_KEYS = {'case', 'robot', 'joint_names', 'waypoints', 'start', 'goal', 'limits',
                'config', 'grid_points', 'method', 'ilm_steps', 'sample_rate',
                'oscillation_tolerance', 'refine_rounds', 'name'}
OPTION_KEYS = ('method', 'grid_points', 'ilm_steps', 'sample_rate', 'oscillation_tolerance',
               'refine_rounds')
# A reference case brings its own path, robot, limits and boundary states.
CASE_EXCLUSIVE = ('robot', 'joint_names', 'waypoints', 'start', 'goal', 'limits', 'config')
NPZ_REQUIRED = ('s', 'q', 'dq', 'ddq', 'dddq', 'vmax', 'vmin', 'amax', 'amin', 'jmax', 'jmin')
# NPZ limit arrays: (key, Limits field, sign the values must have).
NPZ_LIMITS = (('vmax', 'velocity_upper', 1.0), ('vmin', 'velocity_lower', -1.0),
              ('amax', 'acceleration_upper', 1.0), ('amin', 'acceleration_lower', -1.0),
              ('jmax', 'jerk_upper', 1.0), ('jmin', 'jerk_lower', -1.0))


def load_request(path: str) -> tuple[PlanningProblem, PlannerOptions]:
    """Read a ``.yaml``/``.yml`` request or a ``.npz`` sampled path."""
    file = FilePath(path)
    if not file.is_file():
        raise ValueError(f'request: no such file {path}')
    if file.suffix == '.npz':
        return problem_from_npz(file), PlannerOptions()
    if file.suffix not in ('.yaml', '.yml'):
        raise ValueError(f'request: expected a .yaml, .yml or .npz file, got {file.name}')
    return problem_from_mapping(read_mapping(file), file.parent)


def read_yaml(file: FilePath, field: str, shown: Optional[str] = None) -> Any:
    """
    Return the document of a YAML file; ValueError naming ``field`` if it is missing or bad.

    ``shown`` is how the missing file is named (default: ``file``).
    """
    import yaml
    if not file.is_file():
        raise ValueError(f'{field}: no such file {shown or file}')
    try:
        return yaml.safe_load(file.read_text())
    except yaml.YAMLError as error:
        raise ValueError(f'{field}: {file.name} is not valid YAML: {error}') from error


def read_mapping(file: FilePath) -> Mapping[str, Any]:
    """Return the mapping of request keys in a YAML file; ValueError saying what is wrong."""
    data = read_yaml(file, 'request')
    if not isinstance(data, Mapping):
        raise ValueError(f'request: {file.name} must hold a mapping of request keys')
    return data


def _options(data: Mapping[str, Any]) -> PlannerOptions:
    """Planner options from the request keys that set them."""
    values = {}
    for key in OPTION_KEYS:
        if data.get(key) is not None:
            values[key] = data[key]
    options = PlannerOptions(**values)
    options.validate()
    return options


def _state(field: str, data: Any) -> BoundaryState:
    """Return a boundary state from {velocity, acceleration}; missing means zero."""
    if data is None:
        return BoundaryState()
    if not isinstance(data, Mapping):
        raise ValueError(f'{field}: expected a mapping with velocity and/or acceleration')
    unknown = set(data) - {'velocity', 'acceleration'}
    if unknown:
        raise ValueError(f'{field}: unknown keys {sorted(unknown)}')
    values = {}
    for key in ('velocity', 'acceleration'):
        if data.get(key) is not None:
            array = numbers(f'{field}.{key}', data[key])
            if array.ndim != 1:
                raise ValueError(f'{field}.{key}: expected a list of finite numbers')
            bad = np.flatnonzero(~np.isfinite(array))
            if bad.size:
                raise ValueError(f'{field}.{key}: axis {int(bad[0])} is {array[bad[0]]}, '
                                 'expected a finite number')
            values[key] = array
    return BoundaryState(**values)


def load_robot(spec: Any, base: FilePath):
    """Load the robot of ``robot:``: 'franka_panda', or {urdf: PATH, joint_names: [...]}."""
    from ..core.robot.model import PANDA_ARM_JOINTS, RobotModel
    if spec in ('franka_panda', 'panda', 'franka'):
        return RobotModel.load(None, PANDA_ARM_JOINTS, fields=('robot', 'robot'))
    if isinstance(spec, Mapping) and 'urdf' in spec:
        urdf = FilePath(str(spec['urdf']))
        urdf = urdf if urdf.is_absolute() else base / urdf
        return RobotModel.load(str(urdf), spec.get('joint_names'),
                               fields=('robot.urdf', 'robot.joint_names'))
    raise ValueError(f"robot: expected 'franka_panda' or {{urdf: PATH, joint_names: [..]}}, "
                     f'got {spec!r}')


def node_config_limits(path: FilePath, robot=None) -> Mapping[str, Any]:
    """
    Return the ``limits`` parameters of the first node in a ROS 2 parameter file.

    They mean what they mean to the node: 'model' is the robot's URDF limit (velocity,
    torque), 'none' and a feedrate of 0 are no limit.
    """
    data = read_yaml(path, 'config') or {}
    for node in data.values() if isinstance(data, Mapping) else ():
        if isinstance(node, Mapping) and isinstance(node.get('ros__parameters'), Mapping):
            limits = node['ros__parameters'].get('limits') or {}
            break
    else:
        raise ValueError(f'config: {path.name} holds no ros__parameters')
    if not isinstance(limits, Mapping):
        raise ValueError(f'config: limits in {path.name} must be a mapping of limit kinds')
    values = {}
    for kind, value in limits.items():
        word = value.strip().lower() if isinstance(value, str) else None
        if word == 'none' or (kind == 'feedrate' and not isinstance(value, (str, bool))
                              and value == 0):
            continue
        if word == 'model' and kind in ('velocity', 'torque'):
            if robot is None:
                raise ValueError(f"config: limits.{kind} in {path.name} is 'model' (the "
                                 "URDF's), which needs a robot; give robot")
            value = robot.velocity_limit if kind == 'velocity' else robot.effort_limit
        values[kind] = value
    return values


def problem_from_mapping(data: Mapping[str, Any], base: FilePath = FilePath('.'),
                         holding: bool = True) -> tuple[PlanningProblem, PlannerOptions]:
    """
    Build the problem and options of a YAML request (already parsed).

    ``holding``: refuse (ValueError) a waypoint where the robot cannot hold still within
    the torque limits of the request (:func:`.core.robot.model.check_holding_torque`); False when
    other limits apply (a node's, which checks with its own).
    """
    unknown = set(data) - REQUEST_KEYS
    if unknown:
        raise ValueError(f'request: unknown keys {sorted(unknown)}; expected any of '
                         f'{sorted(REQUEST_KEYS)}')
    options = _options(data)
    if data.get('case') is not None:
        ignored = [key for key in CASE_EXCLUSIVE if data.get(key) is not None]
        if ignored:
            raise ValueError(f'request: keys {ignored} do not apply to a reference case '
                             f'(case: {data["case"]} has its own path, robot and limits)')
        problem = _case(data['case'], options)
    else:
        problem = _joint_request(data, base, holding)
    if data.get('name'):
        problem = replace(problem, name=str(data['name']))
    return problem, options


def _case(case: Any, options: PlannerOptions) -> PlanningProblem:
    """Build a reference case: a name, or {name: NAME, SIZE: value} for a long pass's size."""
    from ..core import cases
    points = options.grid_points or 1000
    builders = {'butterfly': lambda: cases.butterfly_case(points),
                'franka': lambda: cases.franka_case(points),
                'mold': cases.mold_case, 'mold-3h': lambda: cases.mold_case(lines=2000),
                'blade': cases.blade_case, 'seam': cases.franka_seam_case}
    sizes = {'mold': ('lines', cases.mold_case), 'blade': ('turns', cases.blade_case),
             'seam': ('poses', cases.franka_seam_case)}
    if isinstance(case, Mapping):
        name = case.get('name')
        if name not in sizes:
            raise ValueError(f'case.name: expected one of {sorted(sizes)} with a size, got '
                             f'{name!r}')
        key, builder = sizes[name]
        unknown = set(case) - {'name', key}
        if unknown or key not in case:
            raise ValueError(f'case: {name} takes {{name: {name}, {key}: N}}, got '
                             f'{dict(case)}')
        if name == 'blade':
            return builder(number(f'case.{key}', case[key], 0.1))
        return builder(whole(f'case.{key}', case[key], 2 if name == 'seam' else 1))
    if case not in builders:
        raise ValueError(f'case: expected one of {sorted(builders)}, got {case!r}')
    return builders[case]()


def _joint_request(data: Mapping[str, Any], base: FilePath, holding: bool = True
                   ) -> PlanningProblem:
    """Build the problem of a joint-waypoint request (``holding``: see problem_from_mapping)."""
    from ..core.paths.spline import SplinePath
    if data.get('waypoints') is None:
        raise ValueError('request: give waypoints (or a reference case)')
    robot = load_robot(data['robot'], base) if data.get('robot') is not None else None
    waypoints = numbers('waypoints', data['waypoints'])
    if waypoints.ndim != 2:
        raise ValueError('waypoints: expected a list of joint positions (a list of lists)')
    dof = waypoints.shape[1]
    names = data.get('joint_names') or (robot.joint_names if robot is not None
                                        else [f'axis{i}' for i in range(dof)])
    names = [str(name) for name in names]
    if len(names) != dof:
        raise ValueError(f'joint_names: {len(names)} names for {dof} joints per waypoint')
    if robot is not None and tuple(names) != tuple(robot.joint_names):
        raise ValueError(f'joint_names: must be the robot joints in order '
                         f'{list(robot.joint_names)}')
    limit_data: dict[str, Any] = {}
    if data.get('config') is not None:
        config = FilePath(str(data['config']))
        limit_data.update(node_config_limits(config if config.is_absolute() else base / config,
                                             robot))
    if data.get('limits') is not None and not isinstance(data['limits'], Mapping):
        raise ValueError(f'limits: expected a mapping of limit kinds, got {data["limits"]!r}')
    limit_data.update(data.get('limits') or {})
    defaults = None
    if robot is not None:
        defaults = Limits.symmetric(dof, velocity=robot.velocity_limit, axis_names=names)
    limits = limits_from_mapping(limit_data, names, defaults)
    start = _state('start', data.get('start'))
    goal = _state('goal', data.get('goal'))
    path = SplinePath.through_states(waypoints, start.velocity, start.acceleration,
                                     goal.velocity, goal.acceleration)
    if holding and robot is not None:
        from ..core.constraints.torque import check_holding_torque
        check_holding_torque(robot, limits, waypoints,
                             [f'waypoints[{i}]' for i in range(waypoints.shape[0])])
    return PlanningProblem(path=path, limits=limits, robot=robot, start=start, goal=goal,
                           grid_points=int(data.get('grid_points') or 1000),
                           name=str(data.get('name') or 'request'))


def problem_from_npz(path: FilePath) -> PlanningProblem:
    """Build the problem of a pre-sampled path, planned on exactly its grid."""
    from ..core.paths.sampled import SampledPath
    try:
        archive = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise ValueError(f'request: cannot read {path.name} as an NPZ archive: {error}') from error
    with archive:
        missing = [key for key in NPZ_REQUIRED if key not in archive]
        if missing:
            raise ValueError(f'{path.name}: missing arrays {missing} (expected '
                             f'{", ".join(NPZ_REQUIRED)})')
        arrays = {}
        for key in archive.files:
            try:
                arrays[key] = np.asarray(archive[key], dtype=float)
            except (TypeError, ValueError) as error:
                raise ValueError(f'{path.name}: array {key} is not numeric ({error})') from None
    sampled = SampledPath(arrays['s'], arrays['q'], arrays['dq'], arrays['ddq'], arrays['dddq'])
    bounds = {field: _npz_limit(key, arrays[key], sampled.dof, sign)
              for key, field, sign in NPZ_LIMITS}
    feedrate = arrays.get('feedrate_max')
    if feedrate is not None:
        if feedrate.size != 1 or not np.isfinite(feedrate).all() or feedrate.item() <= 0.0:
            raise ValueError(f'feedrate_max: expected one positive finite number, got '
                             f'{feedrate.tolist()}')
        feedrate = float(feedrate.item())
    axes = arrays.get('feedrate_axes', np.zeros(0))
    if axes.ndim != 1 or not np.all(axes == np.round(axes)):
        raise ValueError(f'feedrate_axes: expected a list of axis indices, got {axes.tolist()}')
    limits = Limits(dof=sampled.dof, feedrate=feedrate,
                    feedrate_axes=tuple(int(axis) for axis in axes), **bounds)
    start = BoundaryState(arrays.get('start_velocity'), arrays.get('start_acceleration'))
    goal = BoundaryState(arrays.get('goal_velocity'), arrays.get('goal_acceleration'))
    return PlanningProblem(path=sampled, limits=limits, start=start, goal=goal,
                           grid=sampled.grid, grid_points=sampled.grid.size, name=path.stem)


def _npz_limit(key: str, value: np.ndarray, dof: int, sign: float) -> np.ndarray:
    """Validate one per-axis NPZ limit array (a scalar is used for every axis)."""
    if value.ndim == 0:
        value = np.full(dof, float(value))
    if value.shape != (dof,):
        raise ValueError(f'{key}: expected {dof} values (one per axis of q), got shape '
                         f'{value.shape}')
    bad = np.flatnonzero(~np.isfinite(value) | (sign * value <= 0.0))
    if bad.size:
        expected = 'positive' if sign > 0.0 else 'negative'
        raise ValueError(f'{key}: axis {int(bad[0])} is {value[bad[0]]}, expected a finite '
                         f'{expected} limit')
    return value


def write_trajectory(path: str, trajectory, joint_names: Optional[list] = None) -> None:
    """Save a sampled trajectory as NPZ (t, q, qd, qdd, qddd, s) or CSV (t, q, qd, qdd)."""
    names = list(joint_names or [f'axis{i}' for i in range(trajectory.dof)])
    with open_writer(path, names) as writer:
        writer.write(trajectory)
