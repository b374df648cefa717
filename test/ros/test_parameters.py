"""The parameter table: what it declares, what it checks, and the files that follow it."""

from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from tlp_planner_ros.core.planner import PlannerOptions
from tlp_planner_ros.core.problem import PlanningProblem
from tlp_planner_ros.core.robot.ik import IKOptions
from tlp_planner_ros.core.robot.model import find_panda_urdf, PANDA_ARM_JOINTS, RobotModel
from tlp_planner_ros.online.requests import Blend
from tlp_planner_ros.ros.parameters import (build_config, check_values, defaults, INTERFACES,
                                            load_table, main, markdown_table, README_BEGIN,
                                            README_END, TABLE, with_markdown_table)
import yaml

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / 'README.md'
NODE_FILE = ROOT / 'config' / 'franka.yaml'
PAPER_FILE = ROOT / 'config' / 'examples' / 'paper_franka.yaml'


@pytest.fixture(scope='module')
def robot():
    return RobotModel.franka_panda()


def _flat(group: dict, prefix: str = '') -> dict:
    """Return the parameters of a ros__parameters block with dotted names."""
    flat = {}
    for key, value in group.items():
        if isinstance(value, dict):
            flat.update(_flat(value, f'{prefix}{key}.'))
        else:
            flat[prefix + key] = value
    return flat


def _file_parameters(path: Path) -> dict:
    """Return the parameters of the tlp_planner node in a parameter file."""
    return _flat(yaml.safe_load(path.read_text())['tlp_planner']['ros__parameters'])


def test_the_planner_defaults_are_the_planner_options_own(robot):
    """Planning parameters take their defaults from PlannerOptions, Blend and IKOptions."""
    config = build_config({}, robot)
    node_own = {'grid_points': PlanningProblem.grid_points, 'refine_max_points': 20000,
                'max_samples': 600000}
    for option in fields(PlannerOptions):
        expected = node_own.get(option.name, getattr(PlannerOptions(), option.name))
        assert getattr(config.planner, option.name) == expected, option.name
    assert config.replanner.grid_points == 250
    assert config.blend == Blend()
    assert config.ik == IKOptions()
    # the table takes those defaults from where they are owned, it does not restate them
    rows = yaml.safe_load((ROOT / 'tlp_planner_ros' / 'ros' / 'parameters.yaml').read_text())
    owned = ['method', 'grid_points', 'ilm_steps', 'between_grid_points', 'refine_rounds',
             'reject_excess', 'oscillation_tolerance', 'interpolation_rate',
             'replan_blend_time', 'replan_blend_attempts']
    for name in owned:
        assert set(rows[name]['default_value']) == {'from'}, name
    for name, row in rows['ik'].items():
        assert row['default_value'] == {'from': f'core.robot.ik.IKOptions.{name}'}, name


def test_every_default_passes_the_checks_for_the_panda_and_for_another_robot(robot):
    """The defaults of the table are a valid configuration; another robot has no frame."""
    panda = check_values({}, robot)
    assert panda['end_effector_frame'] == 'panda_hand_tcp'
    np.testing.assert_array_equal(panda['limits.acceleration'],
                                  [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
    other = check_values({'urdf_path': find_panda_urdf()}, robot)
    assert other['end_effector_frame'] == '' and other['limits.jerk'] == 'none'
    assert defaults(False)['limits.acceleration'] == 'none'
    config = build_config({'urdf_path': find_panda_urdf()}, robot)
    assert config.end_effector_id == -1 and config.limits.bounds('jerk') is None


@pytest.mark.parametrize('values, message', [
    ({'oscillation_tolerance': 1.0}, r'^oscillation_tolerance: expected a number in \(0, 1\)'),
    ({'ilm_steps': 0}, r'^ilm_steps: expected a whole number in \[1, 1000\], got 0'),
    ({'ilm_steps': 2.5}, r'^ilm_steps: expected a whole number in \[1, 1000\], got 2\.5'),
    ({'method': 'fast'}, r"^method: expected one of tlp, lp, second-order, got 'fast'"),
    ({'grid_points': 30000}, r'^grid_points: 30000 is more than max_grid_points \(20000\)'),
    ({'replan_grid_points': 2},
     r'^replan_grid_points: expected 0 or 4 \.\. max_grid_points \(20000\), got 2'),
    ({'service_name': ''}, r'^service_name: must not be empty'),
    ({'stream_commands': 1}, r'^stream_commands: expected true or false, got 1'),
    ({'joint_names': 'panda_joint1'}, r'^joint_names: expected a list of strings'),
    ({'base_frame': 3}, r'^base_frame: expected a string, got 3'),
    ({'limits.jerk': 'model'}, r'^limits\.jerk: expected a number, a list of 7 numbers or '
     r"'none', got 'model' \(the URDF has no jerk limits\)"),
    ({'limits.velocity': 'none'}, r'^limits\.velocity: expected a number, a list of 7 numbers '
     r"or 'model', got 'none' \(a robot needs velocity limits\)"),
    ({'limits.torque': [1.0, -2.0] + [3.0] * 5},
     r'^limits\.torque: joint 1 \(panda_joint2\) is -2\.0, expected a positive finite'),
    ({'limits.acceleration': [1.0, 2.0]},
     r'^limits\.acceleration: expected one number or 7 \(one per joint\), got 2'),
    ({'limits.feedrate': -1.0}, r'^limits\.feedrate: expected a number in \[0, 1e\+06\]'),
    ({'grid_point': 100}, r'^grid_point: not a parameter of the node'),
])
def test_values_are_checked_against_the_table(robot, values, message):
    """Each check of the table, with the parameter, the joint and what was expected."""
    with pytest.raises(ValueError, match=message):
        build_config(values, robot)


def test_config_franka_holds_exactly_the_defaults():
    """config/franka.yaml is the table's defaults for the bundled Panda, every parameter."""
    given = _file_parameters(NODE_FILE)
    assert list(given) == list(TABLE)
    expected = defaults(True)
    for name, value in given.items():
        assert value == expected[name], name
        assert type(value) is type(expected[name]), name


def test_the_example_parameter_files_name_parameters_of_the_table(robot):
    """config/examples/paper_franka.yaml sets parameters of the table only, valid ones."""
    given = _file_parameters(PAPER_FILE)
    assert set(given) <= set(TABLE), sorted(set(given) - set(TABLE))
    build_config(given, robot)


def test_the_node_declares_every_parameter_from_the_table(harness_factory):
    """Descriptors carry the table's description, range, read-only and checks."""
    from rcl_interfaces.msg import ParameterType
    node = harness_factory().node
    names = list(TABLE)
    described = dict(zip(names, node.describe_parameters(names)))
    for name, spec in TABLE.items():
        descriptor = described[name]
        assert descriptor.description == spec.description, name
        assert descriptor.read_only == spec.read_only, name
        assert descriptor.additional_constraints == spec.constraints, name
        assert descriptor.dynamic_typing == (spec.kind == 'limit'), name
        ranges = list(descriptor.integer_range) + list(descriptor.floating_point_range)
        if spec.span is None:
            assert not ranges, name
        else:
            assert (ranges[0].from_value, ranges[0].to_value) == pytest.approx(spec.span), name
    assert described['grid_points'].type == ParameterType.PARAMETER_INTEGER
    assert node.get_parameter('ilm_steps').value == PlannerOptions().ilm_steps
    assert list(node.get_parameter('joint_names').value) == list(PANDA_ARM_JOINTS)


def test_a_robot_that_cannot_be_loaded_stops_the_node_naming_the_parameter(harness_factory,
                                                                           tmp_path):
    """urdf_path and joint_names go through the one robot loader."""
    with pytest.raises(ValueError, match=r'^urdf_path: no such file .*absent\.urdf'):
        harness_factory({'urdf_path': str(tmp_path / 'absent.urdf')})
    with pytest.raises(ValueError, match=r"^joint_names: \['panda_joint9'\] not in the model"):
        harness_factory({'joint_names': ['panda_joint1', 'panda_joint9']})


def test_the_table_refuses_what_it_does_not_know(tmp_path):
    """A row with an unknown key, type or constant is refused, naming the parameter."""
    for row, message in (
            ('{type: int, default_value: 1, description: d, range: [0, 1]}', 'unknown keys'),
            ('{type: float, default_value: 1, description: d}', "type 'float'"),
            ('{type: int, default_value: {from: core.planner.NO_SUCH}, description: d}',
             'names no constant')):
        table = tmp_path / 'table.yaml'
        table.write_text(f'group:\n  name: {row}\n')
        with pytest.raises(ValueError, match=rf'group\.name.*{message}|{message}'):
            load_table(table)


def test_the_markdown_command_prints_the_table(capsys):
    """The command ``python -m tlp_planner_ros.ros.parameters --markdown`` prints it."""
    assert main(['--markdown']) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == '| Parameter | Default | Description |'
    names = [line.split('`')[1] for line in lines[2:-1]]
    assert names == [name for name in TABLE if name not in INTERFACES]
    # the names of the service and topics share the last row
    assert all(f'`{name}`' in lines[-1] for name in INTERFACES)
    assert '| `ilm_steps` | `10` | ILM steps M of Algorithm 1 (1..1000) |' in lines


def test_the_readme_table_is_the_generated_one():
    """README.md's parameter table, between its markers, is what the table generates."""
    text = README.read_text()
    assert text.count(README_BEGIN) == 1 and text.count(README_END) == 1
    assert with_markdown_table(text) == text, (
        "README.md's parameter table is not the one tlp_planner_ros/ros/parameters.yaml "
        'generates; regenerate it with\n\n'
        '    python -m tlp_planner_ros.ros.parameters --readme README.md\n')


def test_the_readme_command_writes_the_table_between_the_markers(tmp_path, capsys):
    """--readme replaces what stands between the markers, and nothing else."""
    readme = tmp_path / 'README.md'
    readme.write_text(f'# Title\n\n{README_BEGIN} -->\n| old |\n{README_END}\n\nAfter.\n')
    assert main(['--readme', str(readme)]) == 0
    assert readme.read_text() == (f'# Title\n\n{README_BEGIN} -->\n{markdown_table()}\n'
                                  f'{README_END}\n\nAfter.\n')
    readme.write_text('# no markers\n')
    assert main(['--readme', str(readme)]) == 1
    assert 'no table between' in capsys.readouterr().err
    assert readme.read_text() == '# no markers\n'
