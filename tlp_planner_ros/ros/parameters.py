"""
The node's parameters: one table (``parameters.yaml``), its checks, the configuration it gives.

ROS-free. :data:`TABLE` holds every parameter as a :class:`ParamSpec` read from
``parameters.yaml`` (shipped beside this module): type, default, description, range,
read-only and checks. The node declares its parameters from it; :func:`build_config` checks
a set of values against it and turns them into the :class:`NodeConfig` the node runs on, at
start-up and for every change at run time (a ValueError naming the parameter and what is
wrong rejects the change); :func:`markdown_table` writes the README's table::

    python -m tlp_planner_ros.ros.parameters --markdown            # print it
    python -m tlp_planner_ros.ros.parameters --readme README.md    # write it there

A default that an option of the planner owns is not restated: the table takes it from the
option (``{from: core.planner.PlannerOptions.ilm_steps}``), and :func:`build_config` hands
each value once to what uses it: :class:`~.core.planner.PlannerOptions`,
:class:`~.online.requests.Blend`, :class:`~.core.robot.ik.IKOptions`, the limits, the node.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, replace
import importlib
from pathlib import Path as FilePath
import sys
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from ..core.limits import LIMIT_KINDS, Limits
from ..core.planner import PlannerOptions
from ..core.robot.ik import IKOptions
from ..core.robot.model import PANDA_ARM_JOINTS, RobotModel
from ..core.validation import axis_vector, flag, JOINT, number, whole
from ..core.windows import WindowOptions
from ..offline.limits_file import limits_from_mapping
from ..offline.request import read_yaml
from ..online.chunks import ChunkOptions
from ..online.requests import Blend

#: The table, shipped with the package beside this module.
TABLE_FILE = FilePath(__file__).with_name('parameters.yaml')

#: The parameters the robot model comes from: declared first, since the model decides the
#: defaults of the others (:attr:`ParamSpec.other_robots`).
MODEL_PARAMETERS = ('urdf_path', 'joint_names')

#: The lines of README.md between which :func:`markdown_table` stands (they start with these).
README_BEGIN = '<!-- BEGIN parameters.yaml'
README_END = '<!-- END parameters.yaml -->'

#: The read-only names of the node's service and topics.
INTERFACES = ('service_name', 'joint_path_topic', 'cartesian_path_topic', 'trajectory_topic',
              'status_topic', 'command_topic', 'joint_states_topic')

#: What the rows of the table hold (see parameters.yaml).
TYPES = ('string', 'string_array', 'bool', 'int', 'double', 'limit')
ROW_KEYS = ('type', 'default_value', 'other_robots', 'description', 'read_only', 'validation')
CHECKS = ('bounds', 'gt', 'lt', 'one_of', 'not_empty', 'at_most', 'zero_or_at_least',
          'keywords')
_SAME = object()


@dataclass(frozen=True)
class ParamSpec:
    """
    One row of the table: a parameter, its default and its checks (see parameters.yaml).

    ``default`` is the default for the bundled Panda, ``other_robots`` for any other robot
    (the same unless the table says). ``kind`` is the table's type; a ``limit`` takes one
    number for every joint, one number per joint, or one of its ``keywords``.
    """

    name: str
    kind: str
    default: Any
    description: str
    read_only: bool = False
    other_robots: Any = _SAME
    bounds: Optional[tuple[float, float]] = None
    gt: Optional[float] = None
    lt: Optional[float] = None
    one_of: tuple = ()
    not_empty: bool = False
    at_most: str = ''
    zero_or_at_least: Optional[int] = None
    keywords: tuple[str, ...] = ()

    def default_for(self, panda: bool) -> Any:
        """Return the default for the bundled Panda (``panda``) or for another robot."""
        return self.default if panda or self.other_robots is _SAME else self.other_robots

    @property
    def span(self) -> Optional[tuple[float, float]]:
        """Return the inclusive range of a number (the descriptor's), or None."""
        if self.bounds is not None:
            return self.bounds
        if self.gt is not None and self.lt is not None:
            return self.gt, self.lt
        return None

    @property
    def constraints(self) -> str:
        """Say what the checks require beyond the type and the range."""
        said = []
        if self.keywords:
            said.append(f'one number, one per joint{_either(self.keywords, ", or ")}')
        if self.gt is not None and self.lt is not None:
            said.append(f'strictly between {self.gt:g} and {self.lt:g}')
        if self.one_of:
            said.append('one of ' + ', '.join(str(value) for value in self.one_of))
        if self.not_empty:
            said.append('not empty')
        if self.zero_or_at_least is not None:
            said.append(f'0 or >= {self.zero_or_at_least}')
        if self.at_most:
            said.append(f'<= {self.at_most}')
        return '; '.join(said)

    def check(self, value: Any, joints: Sequence[str]) -> Any:
        """
        Return ``value`` checked against this row alone; ValueError naming the parameter.

        A limit comes back as a keyword or as one positive number per joint of ``joints``.
        """
        name = self.name
        if self.kind == 'bool':
            return flag(name, value)
        if self.kind == 'int':
            low, high = self.span or (0, None)
            return whole(name, value, low, high)
        if self.kind == 'double':
            low, high = self.span or (-np.inf, np.inf)
            return number(name, value, low, high, open_low=self.gt is not None,
                          open_high=self.lt is not None)
        if self.kind == 'limit':
            return self._limit(value, joints)
        if self.kind == 'string_array':
            if isinstance(value, str) or not all(isinstance(item, str) for item in value):
                raise ValueError(f'{name}: expected a list of strings, got {value!r}')
            return [str(item) for item in value]
        if not isinstance(value, str):
            raise ValueError(f'{name}: expected a string, got {value!r}')
        if self.not_empty and not value:
            raise ValueError(f'{name}: must not be empty')
        if self.one_of and value not in self.one_of:
            raise ValueError(f'{name}: expected one of {", ".join(map(str, self.one_of))}, '
                             f'got {value!r}')
        return value

    def _limit(self, value: Any, joints: Sequence[str]) -> Any:
        """Check a limit: one of the keywords, or one positive number (per joint)."""
        if isinstance(value, str):
            word = value.strip().lower()
            if word in self.keywords:
                return word
            kind = self.name.rpartition('.')[2]
            why = {'model': f' (the URDF has no {kind} limits)',
                   'none': f' (a robot needs {kind} limits)'}.get(word, '')
            raise ValueError(f'{self.name}: expected a number, a list of {len(joints)} '
                             f'numbers{_either(self.keywords, " or ")}, got {value!r}{why}')
        return axis_vector(self.name, value, len(joints), scalar=True, unit=JOINT,
                           names=joints, positive=True)

    def check_relation(self, checked: Mapping[str, Any]) -> None:
        """Check a value against the others it names (``at_most``), all checked already."""
        value = checked[self.name]
        other = self.at_most
        if self.zero_or_at_least is not None and value:
            high = checked[other] if other else None
            if value < self.zero_or_at_least or (high is not None and value > high):
                upper = f' .. {other} ({high})' if other else ' or more'
                raise ValueError(f'{self.name}: expected 0 or {self.zero_or_at_least}{upper}, '
                                 f'got {value}')
        elif other and self.zero_or_at_least is None and value > checked[other]:
            raise ValueError(f'{self.name}: {value} is more than {other} ({checked[other]})')


def _either(words: Sequence[str], last: str) -> str:
    """
    List keywords as the end of a list of choices: ", 'model' or 'none'".

    One keyword follows ``last`` (", or 'model'"); more follow a comma, the last an 'or'.
    """
    quoted = [repr(word) for word in words]
    if len(quoted) == 1:
        return last + quoted[0]
    return ', ' + ', '.join(quoted[:-1]) + ' or ' + quoted[-1]


def plain(value: Any) -> Any:
    """Return a value as plain data: sequences and arrays as lists, numpy scalars as numbers."""
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return [plain(item) for item in value]
    return value


def _constant(reference: str) -> Any:
    """Return the constant ``MODULE.NAME`` of this package (MODULE relative to it)."""
    parts = str(reference).split('.')
    for split in range(len(parts) - 1, 0, -1):
        try:
            value = importlib.import_module('tlp_planner_ros.' + '.'.join(parts[:split]))
        except ModuleNotFoundError:
            continue
        try:
            for attribute in parts[split:]:
                value = getattr(value, attribute)
        except AttributeError:
            break
        return plain(value)
    raise ValueError(f'{TABLE_FILE.name}: {{from: {reference}}} names no constant of '
                     'tlp_planner_ros')


def _resolved(value: Any) -> Any:
    """Replace every ``{from: MODULE.NAME}`` in a table value by that constant."""
    if isinstance(value, Mapping):
        if set(value) == {'from'}:
            return _constant(value['from'])
        return {key: _resolved(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_resolved(item) for item in value]
    return value


def _spec(name: str, row: Mapping[str, Any]) -> ParamSpec:
    """Build one row of the table; ValueError naming the parameter when it is malformed."""
    checks = dict(row.get('validation') or {})
    unknown = sorted(set(row) - set(ROW_KEYS)) + sorted(set(checks) - set(CHECKS))
    if unknown:
        raise ValueError(f'{TABLE_FILE.name}: {name}: unknown keys {unknown}')
    kind = row['type']
    if kind not in TYPES:
        raise ValueError(f'{TABLE_FILE.name}: {name}: type {kind!r} is not one of '
                         f'{", ".join(TYPES)}')
    default = row['default_value']
    if kind == 'double':
        default = float(default)
    if 'bounds' in checks:
        checks['bounds'] = tuple(checks['bounds'])
    for key in ('one_of', 'keywords'):
        if key in checks:
            checks[key] = tuple(checks[key])
    extra = {'other_robots': row['other_robots']} if 'other_robots' in row else {}
    return ParamSpec(name=name, kind=kind, default=default,
                     description=' '.join(str(row['description']).split()),
                     read_only=bool(row.get('read_only', False)), **extra, **checks)


def load_table(path: FilePath = TABLE_FILE) -> dict[str, ParamSpec]:
    """Read the parameter table: name -> row, in the order of the file (groups dotted)."""
    data = read_yaml(path, 'parameters', shown=str(path))
    table: dict[str, ParamSpec] = {}

    def rows(group: Mapping[str, Any], prefix: str) -> None:
        for key, row in group.items():
            if isinstance(row, Mapping) and 'type' in row:
                table[prefix + key] = _spec(prefix + key, _resolved(row))
            elif isinstance(row, Mapping):
                rows(row, f'{prefix}{key}.')
            else:
                raise ValueError(f'{path.name}: {prefix}{key} is neither a parameter nor a '
                                 'group')

    rows(data, '')
    return table


#: Every parameter of the node, in the order of declaration.
TABLE: dict[str, ParamSpec] = load_table()


def defaults(panda: bool = True) -> dict[str, Any]:
    """Return the default of every parameter, for the bundled Panda or for another robot."""
    return {name: spec.default_for(panda) for name, spec in TABLE.items()}


def bundled_panda(urdf_path: str, robot: RobotModel) -> bool:
    """Return True when the robot is the Panda of example-robot-data with its arm joints."""
    return not urdf_path and tuple(robot.joint_names) == PANDA_ARM_JOINTS


@dataclass(frozen=True)
class NodeConfig:
    """
    The node's configuration, checked: every value once, in what uses it.

    ``planner`` plans the service's requests and the idle topic requests; ``replanner`` is
    the same with ``replan_grid_points`` (a topic request while a trajectory executes), and
    ``blend`` how such a replan leaves the old path. The rest is the node's own. ``notes``
    are warnings to log (limits capped, joints of a limits file ignored).
    """

    limits: Limits
    planner: PlannerOptions
    replanner: PlannerOptions
    blend: Blend
    replan_lead_time: float
    max_waypoints: int
    max_planning_time: float
    start_tolerance: float
    start_from_arm: bool
    joint_state_timeout: float
    stream_commands: bool
    chunks: ChunkOptions
    end_effector_frame: str
    end_effector_id: int
    base_frame: str
    base_placement: Any
    ik: IKOptions
    topics: Mapping[str, str]
    notes: tuple[str, ...] = field(default=())

    @property
    def max_grid_points(self) -> int:
        """Return the largest grid a request may ask for (``max_grid_points``)."""
        return self.planner.refine_max_points

    @property
    def max_trajectory_points(self) -> int:
        """Return the largest trajectory a request may produce (``max_trajectory_points``)."""
        return self.planner.max_samples

    @property
    def interpolation_rate(self) -> float:
        """Return the sample rate of trajectories and of the stream [Hz]."""
        return self.planner.sample_rate


def _moveit_block(path: str, joint_names: Sequence[str]) -> tuple[dict, list[str]]:
    """Read the ``joint_limits`` block of a MoveIt file, restricted to the planned joints."""
    file = FilePath(path)
    data = read_yaml(file, 'joint_limits_file', shown=path) or {}
    if not isinstance(data, Mapping) or not isinstance(data.get('joint_limits'), Mapping):
        raise ValueError(f'joint_limits_file: {file.name} has no joint_limits mapping '
                         '(MoveIt joint_limits.yaml format)')
    block = {}
    for name, entry in data['joint_limits'].items():
        if str(name) in joint_names:
            if not isinstance(entry, Mapping):
                raise ValueError(f'joint_limits_file: joint_limits.{name} must be a mapping')
            block[str(name)] = {key: entry[key] for key in entry
                                if str(key).startswith(('has_', 'max_'))}
    ignored = sorted(str(name) for name in data['joint_limits'] if str(name) not in joint_names)
    notes = [f'joint_limits_file: ignoring joints that are not planned: {ignored}'] \
        if ignored else []
    return block, notes


def _limits(checked: Mapping[str, Any], robot: RobotModel) -> tuple[Limits, list[str]]:
    """Build the limits from ``limits.*`` and ``joint_limits_file``, capped by the model's."""
    names = list(robot.joint_names)
    notes: list[str] = []
    data: dict[str, Any] = {}
    model_limits = {'velocity': robot.velocity_limit, 'torque': robot.effort_limit}
    for kind in LIMIT_KINDS:
        name = f'limits.{kind}'
        value = checked[name]
        if isinstance(value, str) and value == 'model':
            value = np.asarray(model_limits[kind], dtype=float)
            missing = np.flatnonzero(~(value > 0.0))
            if missing.size:
                raise ValueError(f"{name}: 'model', but the URDF gives joint "
                                 f'{names[int(missing[0])]} no {kind} limit; give numbers')
        elif isinstance(value, str):
            continue  # 'none'
        data[kind] = value
    if checked['joint_limits_file']:
        block, more = _moveit_block(checked['joint_limits_file'], names)
        notes += more
        if block:
            data['joint_limits'] = block
    if checked['limits.feedrate'] > 0.0:
        data['feedrate'] = checked['limits.feedrate']
    try:
        limits = limits_from_mapping(data, names)
    except ValueError as error:
        raise ValueError(str(error).replace('limits.joint_limits', 'joint_limits_file')) \
            from None
    caps = {}
    for kind, model in model_limits.items():
        bounds = limits.bounds(kind)
        if bounds is None:
            continue
        model = np.asarray(model, dtype=float)
        upper, lower = bounds
        cap = np.where(model > 0.0, model, np.inf)
        over = np.flatnonzero((upper > cap) | (-lower > cap))
        if over.size:
            notes.append(f'limits.{kind}: capped at the URDF limits for '
                         + ', '.join(f'{names[j]} ({max(upper[j], -lower[j]):g} -> {cap[j]:g})'
                                     for j in over))
            caps[f'{kind}_upper'] = np.minimum(upper, cap)
            caps[f'{kind}_lower'] = np.maximum(lower, -cap)
    if caps:
        limits = replace(limits, **caps)
    return limits, notes


def base_frame_placement(robot: RobotModel, name: str) -> tuple[str, Any]:
    """Return the Cartesian base frame (default: the root link) and its placement."""
    import pinocchio as pin
    model = robot.model
    if not name:
        for frame in model.frames:
            if frame.parentJoint == 0 and frame.type == pin.FrameType.BODY:
                return frame.name, pin.SE3(frame.placement)
        return 'universe', pin.SE3.Identity()
    if not model.existFrame(name):
        raise ValueError(f'base_frame: {name!r} is not a frame of the model')
    frame = model.frames[model.getFrameId(name)]
    if frame.parentJoint != 0:
        raise ValueError(f'base_frame: {name!r} moves with joint '
                         f'{model.names[frame.parentJoint]}; use a frame fixed to the world')
    return name, pin.SE3(frame.placement)


def check_values(values: Mapping[str, Any], robot: RobotModel) -> dict[str, Any]:
    """
    Return every parameter's value checked against the table; ValueError naming the first bad.

    A parameter missing from ``values`` takes its default (for the bundled Panda or not, as
    ``urdf_path`` and the robot say).
    """
    unknown = sorted(set(values) - set(TABLE))
    if unknown:
        raise ValueError(f'{unknown[0]}: not a parameter of the node')
    panda = bundled_panda(str(values.get('urdf_path', '')), robot)
    given = {**defaults(panda), **values}
    checked = {name: spec.check(given[name], robot.joint_names) for name, spec in TABLE.items()}
    for spec in TABLE.values():
        spec.check_relation(checked)
    return checked


def build_config(values: Mapping[str, Any], robot: RobotModel) -> NodeConfig:
    """Check the parameter values (see :func:`check_values`) and build the configuration."""
    checked = check_values(values, robot)
    limits, notes = _limits(checked, robot)
    frame = checked['end_effector_frame']
    frame_id = -1
    if frame:
        try:
            frame_id = robot.frame_id(frame)
        except ValueError:
            raise ValueError(f'end_effector_frame: {frame!r} is not a frame of the model') \
                from None
    base, placement = base_frame_placement(robot, checked['base_frame'])
    planner = PlannerOptions(
        method=checked['method'], grid_points=checked['grid_points'],
        ilm_steps=checked['ilm_steps'], sample_rate=checked['interpolation_rate'],
        oscillation_tolerance=checked['oscillation_tolerance'],
        between_grid_points=checked['between_grid_points'],
        refine_rounds=checked['refine_rounds'], reject_excess=checked['reject_excess'] or None,
        refine_max_points=checked['max_grid_points'],
        max_samples=checked['max_trajectory_points'])
    ik = IKOptions(**{name.removeprefix('ik.'): value for name, value in checked.items()
                      if name.startswith('ik.')})
    return NodeConfig(
        limits=limits, planner=planner,
        replanner=replace(planner, grid_points=checked['replan_grid_points']
                          or checked['grid_points']),
        blend=Blend(time=checked['replan_blend_time'],
                    attempts=checked['replan_blend_attempts']),
        replan_lead_time=checked['replan_lead_time'], max_waypoints=checked['max_waypoints'],
        max_planning_time=checked['max_planning_time'],
        start_tolerance=checked['start_tolerance'], start_from_arm=checked['start_from_arm'],
        joint_state_timeout=checked['joint_state_timeout'],
        stream_commands=checked['stream_commands'],
        chunks=ChunkOptions(min_waypoints=checked['chunk_waypoints'],
                            start_margin=checked['chunk_start_margin'],
                            windows=WindowOptions(window_points=checked['chunk_window_points']),
                            ahead_ns=2 * int(round(checked['replan_lead_time'] * 1e9))),
        end_effector_frame=frame,
        end_effector_id=frame_id, base_frame=base, base_placement=placement, ik=ik,
        topics={name: checked[name] for name in INTERFACES}, notes=tuple(notes))


def _shown(value: Any) -> str:
    """Format a default for the README: strings quoted, lists bracketed, flags lower case."""
    if isinstance(value, list):
        return '[' + ', '.join(str(item) for item in value) + ']'
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return str(value).lower()
    return str(value)


def markdown_table() -> str:
    """
    Format the README's parameter table (name, default, description) from the table.

    The names of the service and topics (:data:`INTERFACES`, read-only) share one row: their
    defaults are the names in the README's table of topics.
    """
    lines = ['| Parameter | Default | Description |', '|---|---|---|']
    for spec in TABLE.values():
        if spec.name in INTERFACES:
            continue
        extra = []
        if spec.read_only:
            extra.append('read-only')
        if spec.span is not None:
            low, high = spec.span
            extra.append(f'{low}..{high}' if spec.kind == 'int' else f'{low:g}..{high:g}')
        if spec.constraints:
            extra.append(spec.constraints)
        if spec.other_robots is not _SAME:
            extra.append(f'other robots: {_shown(spec.other_robots)}')
        note = f' ({"; ".join(extra)})' if extra else ''
        lines.append(f'| `{spec.name}` | `{_shown(spec.default)}` | {spec.description}{note} |')
    names = ', '.join(f'`{name}`' for name in INTERFACES)
    defaults = ', '.join(f'`{TABLE[name].default}`' for name in INTERFACES)
    lines.append(f'| {names} | {defaults} | the names of the service and topics (read-only; '
                 "'' turns joint_states off) |")
    return '\n'.join(lines)


def with_markdown_table(text: str) -> str:
    """Return a README's text with the table between its markers replaced by the generated one."""
    begin, end = text.find(README_BEGIN), text.find(README_END)
    if begin < 0 or end < begin:
        raise ValueError(f'README: no table between {README_BEGIN!r} and {README_END!r}')
    begin = text.index('\n', begin) + 1
    return text[:begin] + markdown_table() + '\n' + text[end:]


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Print the README's parameter table (``--markdown``) or write it (``--readme``)."""
    parser = argparse.ArgumentParser(
        prog='python -m tlp_planner_ros.ros.parameters',
        description="The tlp_planner node's parameter table (tlp_planner_ros/ros/"
        'parameters.yaml) in Markdown.')
    parser.add_argument('--markdown', action='store_true', help='print the table')
    parser.add_argument('--readme', metavar='README.md',
                        help='write the table into this file, between its markers')
    args = parser.parse_args(argv)
    if args.readme:
        readme = FilePath(args.readme)
        try:
            readme.write_text(with_markdown_table(readme.read_text()))
        except (OSError, ValueError) as error:
            print(f'{parser.prog}: {error}', file=sys.stderr)
            return 1
    if args.markdown:
        print(markdown_table())
    if not (args.readme or args.markdown):
        parser.print_help()
        return 2
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
