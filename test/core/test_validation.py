"""
Input validation of the core (issue 3, acceptance: bad input).

Every bad input raises a ValueError that names the field (and the axis, joint, waypoint or
grid point where it applies) before any linear program is solved: the ``no_solve`` fixture
makes every solve fail the test, so a check that comes too late, after a solve, is caught.
Consecutive repeated waypoints are the one exception: they are removed with a warning.
"""

from dataclasses import replace
import warnings

import highspy
import numpy as np
import pytest

from tlp_planner_ros.core import planner as planner_module
from tlp_planner_ros.core import solvers as solvers_module
from tlp_planner_ros.core.algorithm import runner as runner_module
from tlp_planner_ros.core.cases import butterfly_case, franka_case, FRANKA_WAYPOINTS
from tlp_planner_ros.core.limits import Limits
from tlp_planner_ros.core.paths.butterfly import ButterflyPath
from tlp_planner_ros.core.paths.spline import SplinePath
from tlp_planner_ros.core.planner import MAX_GRID_POINTS, plan, PlannerOptions
from tlp_planner_ros.core.problem import BoundaryState, PlanningProblem
from tlp_planner_ros.core.programs.boundary import tangential_state
from tlp_planner_ros.core.timing.profile import Profile
from tlp_planner_ros.offline.request import load_request, problem_from_mapping

NAN = float('nan')
INF = float('inf')


class SolveCalled(AssertionError):
    """A linear program was solved: the input was not rejected before the programs."""


@pytest.fixture
def no_solve(monkeypatch):
    """Fail on any linear program solve (the module functions and HiGHS itself)."""
    calls = []

    def refuse(*args, **kwargs):
        calls.append(args)
        raise SolveCalled('a linear program was solved before the input was rejected')

    monkeypatch.setattr(highspy.Highs, 'run', refuse)
    monkeypatch.setattr(solvers_module, 'solve', refuse)
    monkeypatch.setattr(runner_module, 'solve', refuse)
    return calls


def test_guard_catches_a_solve(no_solve):
    """Check that the guard itself works: a valid problem reaches the solver and is stopped."""
    with pytest.raises(SolveCalled):
        plan(butterfly_case(50))
    assert no_solve


# ----------------------------------------------------------------------------- YAML requests

JOINT_REQUEST = {
    'waypoints': [[0.0, 0.0], [0.5, 0.3], [1.0, 0.0]],
    'limits': {'velocity': 1.0, 'acceleration': 4.0, 'jerk': 40.0},
    'grid_points': 60,
}


def _plan_mapping(data):
    """Load a YAML request (already parsed) and plan it."""
    problem, options = problem_from_mapping(data)
    return plan(problem, options)


def _request(**changes):
    """Return the base joint request with some keys replaced (None removes a key)."""
    data = dict(JOINT_REQUEST)
    data['limits'] = dict(JOINT_REQUEST['limits'])
    for key, value in changes.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    return data


def _limits(**changes):
    """Return the base request limits with some kinds replaced."""
    limits = dict(JOINT_REQUEST['limits'])
    limits.update(changes)
    return limits


YAML_CASES = {
    # NaN or inf anywhere
    'waypoint-nan': (_request(waypoints=[[0.0, 0.0], [0.5, NAN], [1.0, 0.0]]),
                     r'^waypoints: waypoint 1, axis 1 is nan'),
    'waypoint-inf': (_request(waypoints=[[0.0, 0.0], [0.5, 0.3], [INF, 0.0]]),
                     r'^waypoints: waypoint 2, axis 0 is inf'),
    'velocity-limit-nan': (_request(limits=_limits(velocity=[1.0, NAN])),
                           r'^limits\.velocity: joint 1 is nan'),
    'acceleration-lower-inf': (_request(limits=_limits(acceleration={'upper': 4.0,
                                                                     'lower': -INF})),
                               r'^limits\.acceleration\.lower: joint 0 is -inf'),
    'jerk-limit-inf': (_request(limits=_limits(jerk=INF)),
                       r'^limits\.jerk: joint 0 is inf'),
    'feedrate-nan': (_request(limits=_limits(feedrate=NAN)),
                     r'^feedrate: expected a positive finite limit, got nan'),
    'start-velocity-nan': (_request(start={'velocity': [0.1, NAN]}),
                           r'^start\.velocity: axis 1 is nan'),
    'goal-acceleration-inf': (_request(goal={'acceleration': [INF, 0.0]}),
                              r'^goal\.acceleration: axis 0 is inf'),
    'sample-rate-inf': (_request(sample_rate=INF), r'^sample_rate: '),
    'oscillation-tolerance-nan': (_request(oscillation_tolerance=NAN),
                                  r'^oscillation_tolerance: '),
    # a single waypoint, a zero-length path
    'single-waypoint': (_request(waypoints=[[0.0, 0.0]]),
                        r'^waypoints: expected at least 2 waypoints, got 1'),
    'zero-length-two': (_request(waypoints=[[0.3, 0.2], [0.3, 0.2]]),
                        r'^waypoints: zero-length path'),
    'zero-length-three': (_request(waypoints=[[0.3, 0.2]] * 3), r'^waypoints: zero-length path'),
    # non-positive limits: upper <= 0, lower >= 0
    'velocity-zero': (_request(limits=_limits(velocity=0.0)),
                      r'^velocity_upper: axis 0 \(axis0\) is 0\.0, expected a positive limit'),
    'acceleration-negative': (_request(limits=_limits(acceleration=[4.0, -1.0])),
                              r'^acceleration_upper: axis 1 \(axis1\) is -1\.0, expected a '
                              r'positive limit'),
    'jerk-lower-zero': (_request(limits=_limits(jerk={'upper': 40.0, 'lower': 0.0})),
                        r'^jerk_lower: axis 0 \(axis0\) is 0\.0, expected a negative limit'),
    'jerk-lower-positive': (_request(limits=_limits(jerk={'upper': 40.0, 'lower': [-40.0, 5.0]})),
                            r'^jerk_lower: axis 1 \(axis1\) is 5\.0, expected a negative limit'),
    'feedrate-negative': (_request(limits=_limits(feedrate=-1.0)),
                          r'^feedrate: expected a positive finite limit, got -1\.0'),
    'feedrate-text': (_request(limits=_limits(feedrate='fast')),
                      r"^feedrate: expected a positive finite limit, got 'fast'"),
    # arrays of mismatched sizes
    'limits-length': (_request(limits=_limits(velocity=[1.0, 1.0, 1.0])),
                      r'^limits\.velocity: expected one number or 2 \(one per joint\), got 3'),
    'start-velocity-length': (_request(start={'velocity': [0.1, 0.1, 0.1]}),
                              r'^start_velocity: expected 2 values \(one per axis\)'),
    'goal-acceleration-length': (_request(goal={'acceleration': [0.1]}),
                                 r'^goal_acceleration: expected 2 values \(one per axis\)'),
    'joint-names-length': (_request(joint_names=['x', 'y', 'z']),
                           r'^joint_names: 3 names for 2 joints per waypoint'),
    'waypoints-ragged': (_request(waypoints=[[0.0, 0.0], [0.5], [1.0, 0.0]]),
                         r'^waypoints: expected numbers'),
    'waypoints-text': (_request(waypoints=[[0.0, 0.0], ['a', 0.3], [1.0, 0.0]]),
                       r'^waypoints: expected numbers'),
    'waypoints-flat': (_request(waypoints=[0.0, 0.5, 1.0]),
                       r'^waypoints: expected a list of joint positions'),
    'start-velocity-text': (_request(start={'velocity': 'fast'}),
                            r'^start\.velocity: expected numbers'),
    # grids too large (or too small) for the programs
    'grid-too-large': (_request(grid_points=MAX_GRID_POINTS + 1),
                       rf'^grid_points: {MAX_GRID_POINTS + 1} is too large \(at most '
                       rf'{MAX_GRID_POINTS}'),
    'grid-too-small': (_request(grid_points=3), r'^grid_points: expected at least 4, got 3'),
    'grid-fraction': (_request(grid_points=100.5), r'^grid_points: expected a whole number'),
    # the structure of the request
    'unknown-key': (_request(speed=1.0), r"^request: unknown keys \['speed'\]"),
    'unknown-limit': (_request(limits=_limits(speed=1.0)), r"^limits: unknown keys \['speed'\]"),
    'limits-not-mapping': (_request(limits=[1.0, 2.0]), r'^limits: expected a mapping'),
    'start-not-mapping': (_request(start=[0.1, 0.1]), r'^start: expected a mapping'),
    'start-unknown-key': (_request(start={'speed': [0.1, 0.1]}),
                          r"^start: unknown keys \['speed'\]"),
    'case-and-waypoints': ({'case': 'butterfly', 'waypoints': [[0.0, 0.0], [1.0, 1.0]]},
                           r"^request: keys \['waypoints'\] do not apply to a reference case"),
    'case-and-limits': ({'case': 'franka', 'limits': {'jerk': 10.0}},
                        r"^request: keys \['limits'\] do not apply to a reference case"),
    'case-unknown': ({'case': 'pendulum'}, r"^case: expected one of .*got 'pendulum'"),
    'no-path': (_request(waypoints=None), r'^request: give waypoints'),
    'method-unknown': (_request(method='fastest'), r"^method: expected one of .*'fastest'"),
    'torque-without-robot': (_request(limits=_limits(torque=10.0)),
                             r'^torque limits: a robot model is needed'),
}


@pytest.mark.parametrize('data, match', list(YAML_CASES.values()), ids=list(YAML_CASES))
def test_yaml_request_rejected_before_any_solve(no_solve, data, match):
    """Reject a bad YAML request with a ValueError naming the field, before any solve."""
    with pytest.raises(ValueError, match=match):
        _plan_mapping(data)
    assert not no_solve


def test_yaml_base_request_is_valid(no_solve):
    """Check that the base request of the cases above only fails at the (guarded) solver."""
    with pytest.raises(SolveCalled):
        _plan_mapping(_request())


# --------------------------------------------------------------------------- the Panda arm

PANDA_REQUEST = {
    'robot': 'franka_panda',
    'waypoints': FRANKA_WAYPOINTS.tolist(),
    'limits': {'acceleration': [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0], 'jerk': 40.0},
    'grid_points': 80,
}


def _panda(**changes):
    """Return the Panda request with some keys replaced."""
    data = dict(PANDA_REQUEST)
    data.update(changes)
    return data


def _moved(waypoint: int, joint: int, value: float) -> list:
    """Return the Franka waypoints with one joint of one waypoint moved to ``value``."""
    waypoints = FRANKA_WAYPOINTS.copy()
    waypoints[waypoint, joint] = value
    return waypoints.tolist()


def _panda_state(joint: int, value: float) -> list:
    """Return a 7-vector with ``value`` at ``joint``."""
    state = [0.0] * 7
    state[joint] = value
    return state


PANDA_CASES = {
    'waypoint-below-joint4-limit': (
        _panda(waypoints=_moved(2, 3, -3.3)),
        r'^path: joint panda_joint4 reaches -3\.\d+ at s = .* \(between waypoints '
        r'(1 and 2|2 and 3)\), outside its position limits \[-3\.0718, -0\.0698\]'),
    'waypoint-above-joint1-limit': (
        _panda(waypoints=_moved(3, 0, 3.0)),
        r'^path: joint panda_joint1 reaches 2\.9\d* at s = .* \(between waypoints '
        r'(2 and 3|3 and 4)\), outside its position limits \[-2\.8973, 2\.8973\]'),
    'first-waypoint-outside': (
        _panda(waypoints=_moved(0, 5, -0.1)),
        r'^path: joint panda_joint6 reaches -0\.1 at s = 0 \(between waypoints 0 and 1\)'),
    'joint-names-not-the-robot': (
        _panda(joint_names=[f'joint{i}' for i in range(7)]),
        r'^joint_names: must be the robot joints in order'),
    'unknown-robot': (_panda(robot='ur5'), r"^robot: expected 'franka_panda'"),
    'start-velocity-over-limit': (
        _panda(start={'velocity': _panda_state(0, 3.0)}),
        r'^start velocity of joint 0 \(panda_joint1\) is 3, beyond its limit 2\.175'),
    'goal-velocity-over-limit': (
        _panda(goal={'velocity': _panda_state(6, -2.8)}),
        r'^goal velocity of joint 6 \(panda_joint7\) is -2\.8, beyond its limit -2\.61'),
    'start-acceleration-over-limit': (
        _panda(start={'velocity': _panda_state(0, 0.2), 'acceleration': _panda_state(0, 20.0)}),
        r'^start acceleration of joint 0 \(panda_joint1\) is 20, beyond its limit 15'),
    'moveit-limit-missing': (
        _panda(limits={'joint_limits': {'panda_joint3': {'has_velocity_limits': True}}}),
        r'^limits\.joint_limits\.panda_joint3: has_velocity_limits is true but max_velocity '
        r'is missing'),
    'moveit-limit-zero': (
        _panda(limits={'joint_limits': {'panda_joint2': {'has_velocity_limits': True,
                                                         'max_velocity': 0.0}}}),
        r'^velocity_upper: axis 1 \(panda_joint2\) is 0\.0, expected a positive limit'),
}


@pytest.mark.parametrize('data, match', list(PANDA_CASES.values()), ids=list(PANDA_CASES))
def test_panda_request_rejected_before_any_solve(no_solve, data, match):
    """Reject a bad Panda request naming the joint (and waypoints), before any solve."""
    with pytest.raises(ValueError, match=match):
        _plan_mapping(data)
    assert not no_solve


def test_panda_base_request_is_valid(no_solve):
    """Check that the base Panda request only fails at the (guarded) solver."""
    with pytest.raises(SolveCalled):
        _plan_mapping(PANDA_REQUEST)


# ------------------------------------------------------------------------- NPZ sampled paths

NPZ_POINTS = 40


def _npz_arrays():
    """Return the arrays of a valid NPZ request: the butterfly on 40 points, with limits."""
    samples = ButterflyPath().evaluate(np.linspace(0.0, 1.0, NPZ_POINTS))
    return {'s': samples.s, 'q': samples.q, 'dq': samples.dq, 'ddq': samples.ddq,
            'dddq': samples.dddq, 'vmax': np.array([80.0, 90.0]),
            'vmin': np.array([-70.0, -90.0]), 'amax': np.array([800.0, 800.0]),
            'amin': np.array([-800.0, -700.0]), 'jmax': np.array([3000.0, 3000.0]),
            'jmin': np.array([-3000.0, -3000.0]), 'feedrate_max': np.array(100.0)}


def _with_entry(name: str, index: tuple, value: float):
    """Return a function that sets one entry of one NPZ array."""
    def change(arrays):
        array = np.array(arrays[name], dtype=float)
        array[index] = value
        arrays[name] = array
    return change


def _set(**values):
    """Return a function that replaces (or, with None, removes) NPZ arrays."""
    def change(arrays):
        for key, value in values.items():
            if value is None:
                arrays.pop(key)
            else:
                arrays[key] = value
    return change


def _start_velocity(factor: float, degrees: float = 0.0, consistent: bool = True):
    """
    Return a change setting start_velocity = factor R(degrees) q'(0).

    With ``consistent`` the start acceleration is q''(0) factor^2 (no acceleration along the
    path, the curvature term of a moving start), else it is left at zero.
    """
    def change(arrays):
        rotation = _rotation(degrees)
        arrays['start_velocity'] = factor * rotation @ arrays['dq'][0]
        if consistent:
            arrays['start_acceleration'] = factor ** 2 * rotation @ arrays['ddq'][0]
    return change


def _rotation(degrees: float) -> np.ndarray:
    """Return the 2-D rotation matrix by ``degrees``."""
    angle = np.radians(degrees)
    return np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])


def _shorten(name: str):
    """Return a change that drops the last row of an array."""
    def change(arrays):
        arrays[name] = arrays[name][:-1]
    return change


def _reverse_pair(index: int):
    """Return a change that swaps grid points ``index`` and ``index + 1`` of s."""
    def change(arrays):
        s = arrays['s'].copy()
        s[index], s[index + 1] = s[index + 1], s[index]
        arrays['s'] = s
    return change


def _repeat_point(index: int):
    """Return a change that makes grid point ``index`` equal to the one before it."""
    def change(arrays):
        s = arrays['s'].copy()
        s[index] = s[index - 1]
        arrays['s'] = s
    return change


def _constant_path(arrays):
    """Make the sampled path a single point."""
    for key in ('dq', 'ddq', 'dddq'):
        arrays[key] = np.zeros_like(arrays['q'])
    arrays['q'] = np.ones_like(arrays['q'])


def _few_points(arrays):
    """Keep 3 grid points (below the minimum grid)."""
    for key in ('s', 'q', 'dq', 'ddq', 'dddq'):
        arrays[key] = arrays[key][[0, NPZ_POINTS // 2, -1]]


NPZ_CASES = {
    's-nan': (_with_entry('s', (5,), NAN), r'^s: point 5 is nan'),
    'q-inf': (_with_entry('q', (3, 1), INF), r'^q: grid point 3, axis 1 is inf'),
    'dq-nan': (_with_entry('dq', (0, 0), NAN), r'^dq: grid point 0, axis 0 is nan'),
    'ddq-nan': (_with_entry('ddq', (17, 1), NAN), r'^ddq: grid point 17, axis 1 is nan'),
    'dddq-inf': (_with_entry('dddq', (39, 0), -INF), r'^dddq: grid point 39, axis 0 is -inf'),
    'vmax-nan': (_with_entry('vmax', (1,), NAN), r'^vmax: axis 1 is nan'),
    'amin-inf': (_with_entry('amin', (0,), -INF), r'^amin: axis 0 is -inf'),
    'jmax-inf': (_with_entry('jmax', (1,), INF), r'^jmax: axis 1 is inf'),
    'feedrate-nan': (_set(feedrate_max=np.array(NAN)), r'^feedrate_max: expected one positive'),
    'start-velocity-nan': (_set(start_velocity=np.array([NAN, 0.0])),
                           r'^start velocity: axis 0 is nan'),
    'goal-acceleration-inf': (_set(goal_acceleration=np.array([0.0, INF])),
                              r'^goal acceleration: axis 1 is inf'),
    's-decreasing': (_reverse_pair(9), r'^s: grid is not strictly increasing at point 10'),
    's-repeated': (_repeat_point(20), r'^s: grid is not strictly increasing at point 20'),
    's-2d': (_set(s=np.linspace(0.0, 1.0, NPZ_POINTS)[None, :]), r'^s: expected a 1-D grid'),
    'zero-length': (_constant_path, r'^q, dq: zero-length path'),
    'too-few-points': (_few_points, r'^grid_points: expected at least 4, got 3'),
    'vmax-zero': (_with_entry('vmax', (0,), 0.0),
                  r'^vmax: axis 0 is 0\.0, expected a finite positive limit'),
    'vmin-positive': (_with_entry('vmin', (1,), 1.0),
                      r'^vmin: axis 1 is 1\.0, expected a finite negative limit'),
    'amax-negative': (_with_entry('amax', (1,), -5.0), r'^amax: axis 1 is -5\.0'),
    'jmin-zero': (_with_entry('jmin', (0,), 0.0), r'^jmin: axis 0 is 0\.0'),
    'feedrate-zero': (_set(feedrate_max=np.array(0.0)), r'^feedrate_max: expected one positive'),
    'q-short': (_shorten('q'), rf'^q: expected {NPZ_POINTS} rows \(one per grid point in s\), '
                rf'got {NPZ_POINTS - 1}'),
    'ddq-short': (_shorten('ddq'), rf'^ddq: expected {NPZ_POINTS} rows'),
    'dddq-axes': (_set(dddq=np.zeros((NPZ_POINTS, 3))), r'^dddq: expected 2 axes \(as q\)'),
    'vmax-length': (_set(vmax=np.array([80.0, 80.0, 80.0])),
                    r'^vmax: expected 2 values \(one per axis of q\)'),
    'jmin-length': (_set(jmin=np.array([-3000.0])), r'^jmin: expected 2 values'),
    'feedrate-array': (_set(feedrate_max=np.array([100.0, 100.0])),
                       r'^feedrate_max: expected one positive finite number'),
    'start-velocity-length': (_set(start_velocity=np.array([1.0, 0.0, 0.0])),
                              r'^start velocity: expected 2 values \(one per axis\), got 3'),
    'goal-acceleration-length': (_set(goal_acceleration=np.array([1.0])),
                                 r'^goal acceleration: expected 2 values \(one per axis\)'),
    'missing-array': (_set(jmin=None), r"missing arrays \['jmin'\]"),
    'text-array': (_set(vmax=np.array(['fast', 'faster'])), r'array vmax is not numeric'),
    'start-off-tangent': (_start_velocity(0.01, degrees=10.0),
                          r'^start velocity is not along the path tangent: it is 10 degrees off'),
    'start-backwards': (_start_velocity(-0.01), r'^start velocity points backwards'),
    'start-acceleration-inconsistent': (
        _start_velocity(0.01, consistent=False),
        r'^start acceleration is inconsistent with the path: the part normal to the path '
        r"differs from q'' s-dot\^2 by"),
    # the curve is so tight at u = 0 that the acceleration limit is what a fast start breaks
    'start-over-limit': (_start_velocity(2.0),
                         r'^start velocity of joint [01] is -?[0-9.]+, beyond its limit -?80'),
}


@pytest.mark.parametrize('change, match', list(NPZ_CASES.values()), ids=list(NPZ_CASES))
def test_npz_request_rejected_before_any_solve(no_solve, tmp_path, change, match):
    """Reject a bad NPZ sampled path with a ValueError naming the array, before any solve."""
    arrays = _npz_arrays()
    change(arrays)
    file = tmp_path / 'path.npz'
    np.savez(file, **arrays)
    with pytest.raises(ValueError, match=match):
        problem, options = load_request(str(file))
        plan(problem, options)
    assert not no_solve


def test_npz_base_request_is_valid(no_solve, tmp_path):
    """Check that the base NPZ arrays only fail at the (guarded) solver."""
    file = tmp_path / 'path.npz'
    np.savez(file, **_npz_arrays())
    problem, options = load_request(str(file))
    with pytest.raises(SolveCalled):
        plan(problem, options)


def test_npz_grid_too_large_rejected_before_any_solve(no_solve, tmp_path):
    """Reject an NPZ path with more grid points than the maximum, naming grid_points."""
    points = MAX_GRID_POINTS + 1
    s = np.linspace(0.0, 1.0, points)
    line = np.column_stack([s, 2.0 * s])
    arrays = _npz_arrays()
    arrays.update(s=s, q=line, dq=np.tile([1.0, 2.0], (points, 1)),
                  ddq=np.zeros((points, 2)), dddq=np.zeros((points, 2)))
    file = tmp_path / 'large.npz'
    np.savez(file, **arrays)
    with pytest.raises(ValueError, match=rf'^grid_points: {points} is too large'):
        problem, options = load_request(str(file))
        plan(problem, options)
    assert not no_solve


# ------------------------------------------------------------------ the planner's own API

def _window():
    """Return the butterfly stretch u in [0.22, 0.74] (enterable moving) and its ends."""
    path = ButterflyPath(start=0.22, end=0.74)
    limits = Limits.symmetric(2, acceleration=800.0, jerk=3000.0, feedrate=100.0,
                              axis_names=('x', 'y'))
    problem = PlanningProblem(path=path, limits=limits, grid_points=60)
    return problem, path.evaluate(np.array([0.22, 0.74]))


@pytest.mark.parametrize('grid, match', [
    (np.array([0.0, 0.3, 0.2, 0.6, 1.0]), r'^grid: must be strictly increasing; point 2 \(0\.2\) '
     r'does not exceed point 1 \(0\.3\)'),
    (np.array([0.0, 0.3, 0.3, 0.6, 1.0]), r'^grid: must be strictly increasing; point 2'),
    (np.array([0.0, 0.3, NAN, 0.6, 1.0]), r'^grid: expected a 1-D array of finite'),
    (np.array([0.0, 0.3, 0.5, 0.6, INF]), r'^grid: expected a 1-D array of finite'),
    (np.array([0.0, 0.3, 0.5, 0.6, 0.9]), r'^grid: must span the path domain \[0\.0, 1\.0\]'),
    (np.linspace(0.0, 1.0, 8).reshape(2, 4), r'^grid: expected a 1-D array'),
    (np.linspace(0.0, 1.0, 3), r'^grid_points: expected at least 4, got 3'),
    (np.linspace(0.0, 1.0, MAX_GRID_POINTS + 1), rf'^grid_points: {MAX_GRID_POINTS + 1} is too '
     'large'),
], ids=['decreasing', 'repeated', 'nan', 'inf', 'short-span', '2-d', 'too-small', 'too-large'])
def test_bad_grid_rejected_before_any_solve(no_solve, grid, match):
    """Reject a non-increasing, non-finite, partial or oversized grid, naming it."""
    with pytest.raises(ValueError, match=match):
        plan(replace(butterfly_case(), grid=grid))
    assert not no_solve


@pytest.mark.parametrize('problem_points, option_points', [
    (MAX_GRID_POINTS + 1, None), (1000, MAX_GRID_POINTS + 1), (10 ** 9, None)])
def test_grid_too_large_for_memory_rejected(no_solve, problem_points, option_points):
    """Refuse grid_points above the maximum (from the problem or the options) up front."""
    problem = replace(butterfly_case(), grid_points=problem_points)
    with pytest.raises(ValueError, match=r'^grid_points: \d+ is too large \(at most '
                       rf'{MAX_GRID_POINTS}; the programs would need about [\d.]+ GB; '
                       r'plan it in windows\)'):
        plan(problem, PlannerOptions(grid_points=option_points))
    assert not no_solve


def test_limits_for_the_wrong_number_of_axes_rejected(no_solve):
    """Reject limits given for 3 axes on a 2-axis path, naming limits and both sizes."""
    problem = replace(butterfly_case(60), limits=Limits.symmetric(3, acceleration=800.0))
    with pytest.raises(ValueError, match=r'^limits: given for 3 axes, the path has 2$'):
        plan(problem)
    assert not no_solve


@pytest.mark.parametrize('field, value', [
    ('velocity_upper', [1.0, NAN]), ('acceleration_lower', [-INF, -1.0]),
    ('jerk_upper', INF), ('torque_lower', [NAN, -1.0])])
def test_non_finite_limits_rejected(field, value):
    """Reject NaN or inf in any Limits field, naming the field and the axis."""
    kind = field.split('_')[0]
    other = 'lower' if field.endswith('upper') else 'upper'
    values = {field: value, f'{kind}_{other}': 1.0 if other == 'upper' else -1.0}
    axis = 0 if np.ndim(value) == 0 or not np.isfinite(value[0]) else 1
    with pytest.raises(ValueError, match=rf'^{field}: axis {axis} is -?(nan|inf)'):
        Limits(dof=2, **values)


@pytest.mark.parametrize('where, state, match', [
    ('start', BoundaryState(velocity=np.array([NAN, 0.0])), r'^start velocity: axis 0 is nan'),
    ('start', BoundaryState(acceleration=np.array([0.0, -INF])),
     r'^start acceleration: axis 1 is -inf'),
    ('goal', BoundaryState(velocity=np.zeros(3)),
     r'^goal velocity: expected 2 values \(one per axis\), got 3'),
    ('goal', BoundaryState(acceleration=np.zeros(1)),
     r'^goal acceleration: expected 2 values \(one per axis\), got 1'),
])
def test_bad_boundary_vectors_rejected_before_any_solve(no_solve, where, state, match):
    """Reject NaN, inf or wrong-length boundary vectors, naming the end and the axis."""
    problem, _ = _window()
    with pytest.raises(ValueError, match=match):
        plan(replace(problem, **{where: state}))
    assert not no_solve


@pytest.mark.parametrize('where, degrees', [('start', 10.0), ('goal', 30.0), ('start', 90.0)])
def test_boundary_velocity_off_the_tangent_rejected(no_solve, where, degrees):
    """Reject a velocity off the tangent, saying which end and by how many degrees."""
    problem, ends = _window()
    node = 0 if where == 'start' else 1
    state = tangential_state(ends.dq[node], ends.ddq[node], 20.0, 0.0)
    state = replace(state, velocity=_rotation(degrees) @ state.velocity)
    with pytest.raises(ValueError, match=rf'^{where} velocity is not along the path tangent: '
                       rf'it is {degrees:.3g} degrees off'):
        plan(replace(problem, **{where: state}))
    assert not no_solve


@pytest.mark.parametrize('where', ['start', 'goal'])
def test_boundary_velocity_backwards_rejected(no_solve, where):
    """Reject a velocity along the tangent but pointing back along the path."""
    problem, ends = _window()
    node = 0 if where == 'start' else 1
    state = tangential_state(ends.dq[node], ends.ddq[node], 20.0, 0.0)
    state = replace(state, velocity=-state.velocity)
    with pytest.raises(ValueError, match=rf'^{where} velocity points backwards along the path'):
        plan(replace(problem, **{where: state}))
    assert not no_solve


@pytest.mark.parametrize('where', ['start', 'goal'])
def test_boundary_velocity_over_the_feedrate_rejected(no_solve, where):
    """Reject a boundary feedrate of 120 mm/s with a 100 mm/s limit, naming both."""
    problem, ends = _window()
    node = 0 if where == 'start' else 1
    # at 120 mm/s the curvature alone takes at most 700 of the 800 mm/s^2
    state = tangential_state(ends.dq[node], ends.ddq[node], 120.0, 0.0)
    assert np.abs(state.acceleration).max() < 800.0
    speed = np.linalg.norm(ends.dq[node])
    assert speed > 0.0
    with pytest.raises(ValueError, match=rf'^{where} feedrate 120 exceeds the feedrate limit '
                       r'100$'):
        plan(replace(problem, **{where: state}))
    assert not no_solve


def test_boundary_acceleration_over_a_limit_names_the_axis(no_solve):
    """Reject a start acceleration over an axis limit, naming the axis and its limit."""
    problem, ends = _window()
    state = tangential_state(ends.dq[0], ends.ddq[0], 20.0, 2000.0)
    qdd = state.acceleration
    axis = int(np.flatnonzero(np.abs(qdd) > 800.0)[0])
    limit = 800.0 if qdd[axis] > 0 else -800.0
    with pytest.raises(ValueError, match=rf'^start acceleration of joint {axis} '
                       rf'\({("x", "y")[axis]}\) is {qdd[axis]:.6g}, beyond its limit '
                       rf'{limit:.6g}$'):
        plan(replace(problem, start=state))
    assert not no_solve


def test_boundary_state_the_jerk_limits_cannot_follow_rejected(no_solve):
    """Reject a start at 40 mm/s in a tight curve (u = 0.04): no jerk meets both axes."""
    path = ButterflyPath(start=0.04, end=0.2)
    ends = path.evaluate(np.array([0.04]))
    limits = Limits.symmetric(2, acceleration=800.0, jerk=3000.0, feedrate=100.0)
    problem = PlanningProblem(path=path, limits=limits, grid_points=50,
                              start=tangential_state(ends.dq[0], ends.ddq[0], 40.0, 0.0))
    with pytest.raises(ValueError, match=r'^start state cannot be followed along the path: .*'
                       r'jerk (upper|lower) limit, axis [01] and the jerk (upper|lower) limit, '
                       r'axis [01] allow together'):
        plan(problem)
    assert not no_solve


@pytest.mark.parametrize('where, sign, match', [
    ('start', -1.0, r'^start: at rest with an acceleration pointing backwards'),
    ('goal', 1.0, r'^goal: at rest with an acceleration pointing forwards')])
def test_rest_with_acceleration_the_wrong_way_rejected(no_solve, where, sign, match):
    """Reject an end at rest whose acceleration along the tangent could only move backwards."""
    problem, ends = _window()
    node = 0 if where == 'start' else 1
    acceleration = sign * 100.0 * ends.dq[node] / np.linalg.norm(ends.dq[node])
    state = BoundaryState(velocity=np.zeros(2), acceleration=acceleration)
    with pytest.raises(ValueError, match=match):
        plan(replace(problem, **{where: state}))
    assert not no_solve


@pytest.mark.parametrize('options, match', [
    (PlannerOptions(method='fast'), r"^method: expected one of tlp, lp, second-order, got 'fast'"),
    (PlannerOptions(ilm_steps=0), r'^ilm_steps: expected a whole number >= 1, got 0'),
    (PlannerOptions(ilm_steps=2.5), r'^ilm_steps: expected a whole number >= 1'),
    (PlannerOptions(sample_rate=0.0), r'^sample_rate: expected a positive rate in Hz'),
    (PlannerOptions(sample_rate=NAN), r'^sample_rate: expected a positive rate in Hz'),
    (PlannerOptions(sample_rate=-INF), r'^sample_rate: expected a positive rate in Hz'),
    (PlannerOptions(oscillation_tolerance=0.0), r'^oscillation_tolerance: '),
    (PlannerOptions(oscillation_tolerance=NAN), r'^oscillation_tolerance: '),
    (PlannerOptions(grid_points=True), r'^grid_points: expected a whole number'),
])
def test_bad_options_rejected_before_any_solve(no_solve, options, match):
    """Reject invalid planner options, naming the option."""
    with pytest.raises(ValueError, match=match):
        plan(butterfly_case(60), options)
    assert not no_solve


@pytest.mark.parametrize('field, value', [
    ('grid_points', INF), ('grid_points', NAN), ('grid_points', 'many'),
    ('ilm_steps', INF), ('ilm_steps', NAN), ('sample_rate', 'fast'),
    ('oscillation_tolerance', 'small'), ('boundary_tolerance', NAN),
    ('plateau_min_length', NAN)])
def test_non_finite_or_text_options_rejected_naming_the_option(no_solve, field, value):
    """Reject an option of inf, NaN or text with a ValueError naming it, before any solve."""
    problem, ends = _window()
    # a start 10 degrees off the tangent: only a working boundary_tolerance rejects it
    state = tangential_state(ends.dq[0], ends.ddq[0], 20.0, 0.0)
    state = replace(state, velocity=_rotation(10.0) @ state.velocity)
    with pytest.raises(ValueError, match=rf'^{field}: '):
        plan(replace(problem, start=state), PlannerOptions(**{field: value}))


# ------------------------------------------------------------------------ repeated waypoints

def test_repeated_waypoints_removed_with_a_warning_and_planned():
    """Remove consecutive repeated waypoints with a warning; the plan equals the clean one."""
    clean = _request(grid_points=80)
    waypoints = clean['waypoints']
    repeated = _request(grid_points=80,
                        waypoints=[waypoints[0], waypoints[1], waypoints[1], waypoints[1],
                                   waypoints[2]])
    with pytest.warns(UserWarning, match=r'^waypoints: removed 2 repeated waypoint\(s\) '
                      r'\(indices \[2, 3\]\)'):
        problem, options = problem_from_mapping(repeated)
    np.testing.assert_array_equal(problem.path.waypoints, waypoints)
    with warnings.catch_warnings():
        warnings.simplefilter('error', UserWarning)
        result = plan(problem, options)
        reference = _plan_mapping(clean)
    assert result.feasible, result.message
    assert result.motion_time == reference.motion_time
    np.testing.assert_allclose(result.trajectory.q[[0, -1]], np.array(waypoints)[[0, -1]],
                               atol=1e-12)
    assert result.verification.within(0.05)


def test_repeated_panda_waypoints_removed_with_a_warning_and_planned():
    """Plan the Panda case with its third waypoint repeated: same motion, with a warning."""
    reference = franka_case(120)
    waypoints = np.insert(FRANKA_WAYPOINTS, 2, FRANKA_WAYPOINTS[2], axis=0)
    with pytest.warns(UserWarning, match=r'removed 1 repeated waypoint\(s\) \(indices \[3\]\)'):
        path = SplinePath(waypoints)
    result = plan(replace(reference, path=path))
    expected = plan(reference)
    assert result.feasible and expected.feasible, result.message
    assert result.motion_time == pytest.approx(expected.motion_time, rel=1e-12)
    assert result.verification.torque <= 1.02


def test_a_path_through_a_moving_state_plans_from_it_in_any_unit():
    """
    Plan a path built through a cruising state from that state, in nanometres too.

    The consistency check of the state had an absolute floor of 1e-9: the rounding of q''
    of a path whose positions are 1e6 (3e-8 nm/s^2 here) failed it (a fuzzed problem).
    """
    waypoints = 1e6 * np.array([[0.274, -0.46, -0.918], [-0.967, 0.627, 0.826],
                                [0.213, 0.459, 0.087], [0.87, 0.632, -0.995],
                                [0.715, -0.933, 0.459], [-0.649, 0.726, 0.083]])
    chord = waypoints[1] - waypoints[0]
    velocity = 9.4e6 * chord / np.linalg.norm(chord)  # 9.4 mm/s in nm/s
    acceleration = np.zeros(3)
    path = SplinePath.through_states(waypoints, velocity, acceleration)
    limits = Limits.symmetric(3, velocity=2e7, acceleration=2e8, jerk=5e9)
    problem = PlanningProblem(path=path, start=BoundaryState(velocity, acceleration),
                              limits=limits, grid_points=500)
    result = plan(problem, PlannerOptions(sample_rate=100.0))
    assert result.feasible, result.message


def test_a_goal_moving_without_acceleration_at_a_natural_end_is_accepted():
    """
    Accept zero acceleration at a natural spline end, whose q'' is 0 up to its rounding.

    Through waypoints 1e-3 and 1 apart the fitted end has |q''| = 2e-8 (the path's largest
    is about 8): the normal part of the goal acceleration then differs from q'' s-dot^2 by
    more than the floors on the size of q (3 of 200 fuzzed problems); the acceleration's
    floor includes a part of the path's largest |q''|.
    """
    waypoints = np.array([[-0.137117, -0.030035], [-0.136825, -0.031717],
                          [0.173563, 0.918294], [0.173318, 0.918533]])
    path = SplinePath(waypoints)
    end = path.evaluate(np.array([1.0]))
    assert 1e-9 < np.max(np.abs(end.ddq)) < 1e-7  # the rounding this is about
    tangent = end.dq[0] / np.max(np.abs(end.dq[0]))
    goal = BoundaryState(velocity=0.26 * tangent, acceleration=np.zeros(2))
    limits = Limits.symmetric(2, velocity=1.3, acceleration=56.5, jerk=160.0)
    result = plan(PlanningProblem(path=path, limits=limits, goal=goal, grid_points=50))
    assert result.feasible, result.message
    assert np.allclose(result.trajectory.qd[-1], goal.velocity, rtol=1e-6, atol=1e-9)
    # a goal acceleration that is really off the path is still refused
    wrong = BoundaryState(velocity=goal.velocity, acceleration=np.array([0.0, 1e-3]))
    with pytest.raises(ValueError, match=r'^goal acceleration is inconsistent with the path'):
        plan(PlanningProblem(path=path, limits=limits, goal=wrong, grid_points=50))


def test_a_motion_too_long_to_sample_is_refused_naming_the_rate():
    """More samples than MAX_SAMPLES: a ValueError on sample_rate, before any is made."""
    with pytest.raises(ValueError, match=r'^sample_rate: 2\d\.\d s of motion at 1e\+06 Hz would '
                       r'be 2\.\d+e\+07 samples \(at most 5000000\); lower the rate') as error:
        plan(butterfly_case(250), PlannerOptions(sample_rate=1e6))
    assert 'of it on interval' not in str(error.value)


def test_the_slowest_stretch_of_a_crawling_motion_is_named():
    """When one interval takes most of a motion's time, the refusal says which one."""
    s = np.linspace(0.0, 4.0, 5)
    profile = Profile.second_order(s, np.array([1.0, 1e-10, 1e-10, 1.0, 1.0]), np.zeros(4))
    message = planner_module._slowest_stretch(profile, s)
    assert message == (', 100% of it on interval 1 (s = 1 .. 2, grid points 1 and 2), where '
                       's-dot falls to 1e-05')
    even = Profile.second_order(s, np.ones(5), np.zeros(4))
    assert planner_module._slowest_stretch(even, s) == ''
