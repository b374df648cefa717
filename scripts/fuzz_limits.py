#!/usr/bin/env python3
"""
Plan random problems and count how often the samples exceed their limits (no ROS needed).

    . scripts/env.sh && python scripts/fuzz_limits.py [--problems 200] [--seed 0] [--panda]

Each problem is a spline through 3-12 random waypoints in 2 or 7 axes (steps of mixed
sizes, so that some waypoints nearly coincide and make short hooks), limits drawn
log-uniformly over several decades and a grid of 50-1000 points; some start or end
moving. With ``--panda`` the Panda arm instead, through 2-7 waypoints near the example's
(some nearly coinciding), with its velocity, acceleration and jerk limits scaled by random
factors in [0.1, 1], its torque limits as they are (gravity needs most of them). Every
problem is planned by TLP on its grid as given and never rejected for what its samples
exceed (``refine_rounds=0, reject_excess=None``) and with the
planner's defaults (refinement rounds, plans more than 5 % over a limit reported
infeasible), and the script prints one JSON document: per variant, how many plans exceed
a limit on the samples by more than 0.2 % and 1 %, are infeasible (and of those, rejected
for their samples) or raise, the total planning time, and the worst problems of the
default variant (to reproduce them).
"""

import argparse
import json
import time

import numpy as np

from tlp_planner_ros.core.limits import Limits
from tlp_planner_ros.core.paths.spline import SplinePath
from tlp_planner_ros.core.planner import plan, PlannerOptions
from tlp_planner_ros.core.problem import BoundaryState, PlanningProblem
from tlp_planner_ros.core.verify import excess

AS_GIVEN = PlannerOptions(refine_rounds=0, reject_excess=None, sample_rate=500.0)
VARIANTS = {'grid as given, never rejected': AS_GIVEN,
            'default': PlannerOptions(sample_rate=500.0)}
REJECTED = 'infeasible: the planned motion exceeds its limits on the samples'


def _problem(rng: np.random.Generator) -> tuple[PlanningProblem, dict]:
    """Draw one problem and the numbers that make it up."""
    dof = int(rng.choice([2, 7]))
    count = int(rng.integers(3, 13))
    sizes = rng.choice([1e-3, 1e-2, 1e-1, 1.0], size=(count, 1))
    steps = rng.normal(size=(count, dof)) * sizes
    waypoints = np.cumsum(steps, axis=0)
    velocity, acceleration, jerk = (10.0 ** rng.uniform(-1.5, 1.0),
                                    10.0 ** rng.uniform(-1.0, 3.0),
                                    10.0 ** rng.uniform(-0.5, 3.5))
    limits = Limits.symmetric(dof, velocity=velocity, acceleration=acceleration, jerk=jerk)
    points = int(rng.choice([50, 100, 250, 500, 1000]))
    path = SplinePath(waypoints)
    start = goal = BoundaryState()
    moving = bool(rng.random() < 0.3)
    if moving:  # at a fifth of the velocity limit along the path's own tangent
        ends = path.evaluate(np.array(path.domain))
        for index in (0, 1):
            tangent = ends.dq[index] / np.max(np.abs(ends.dq[index]))
            state = BoundaryState(velocity=0.2 * velocity * tangent,
                                  acceleration=np.zeros(dof))
            start, goal = (state, goal) if index == 0 else (start, state)
    numbers = {'dof': dof, 'waypoints': waypoints.round(6).tolist(), 'velocity': velocity,
               'acceleration': acceleration, 'jerk': jerk, 'grid_points': points,
               'moving': moving}
    return PlanningProblem(path=path, limits=limits, start=start, goal=goal,
                           grid_points=points), numbers


def _panda_problem(rng: np.random.Generator, robot) -> tuple[PlanningProblem, dict]:
    """Draw a Panda problem: waypoints around the example's, its limits scaled, torque on."""
    from tlp_planner_ros.core.cases import FRANKA_WAYPOINTS
    from tlp_planner_ros.core.robot.model import panda_limits
    count = int(rng.integers(2, 8))
    rows = rng.integers(0, len(FRANKA_WAYPOINTS), size=count)
    waypoints = FRANKA_WAYPOINTS[rows] + rng.normal(size=(count, 7)) * rng.choice(
        [1e-3, 1e-2, 0.05, 0.1], size=(count, 1))
    lower, upper = robot.position_lower + 0.05, robot.position_upper - 0.05
    waypoints = np.clip(waypoints, lower, upper)
    scale = {kind: float(10.0 ** rng.uniform(-1.0, 0.0))
             for kind in ('velocity', 'acceleration', 'jerk')}
    scale['torque'] = 1.0  # gravity alone needs up to all of joint 2's 25 N m
    limits = panda_limits(robot).scaled(**scale)
    points = int(rng.choice([100, 250, 500, 1000]))
    numbers = {'robot': 'franka_panda', 'waypoints': waypoints.round(6).tolist(),
               'scaling': scale, 'grid_points': points}
    return PlanningProblem(path=SplinePath(waypoints), limits=limits, robot=robot,
                           grid_points=points), numbers


def main() -> None:
    """Run the problems and print the JSON summary."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--problems', type=int, default=200)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--panda', action='store_true',
                        help='the Panda arm with torque limits (model and scaled limits)')
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    robot = None
    if args.panda:
        from tlp_planner_ros.core.robot.model import RobotModel
        robot = RobotModel.franka_panda()
    tally = {name: {'planned': 0, 'over 0.2 %': 0, 'over 1 %': 0, 'infeasible': 0,
                    'rejected for the samples': 0, 'errors': 0, 'planning time [s]': 0.0,
                    'refined': 0} for name in VARIANTS}
    worst: list[tuple[float, dict]] = []
    skipped = 0
    for _ in range(args.problems):
        problem, numbers = _panda_problem(rng, robot) if robot is not None else _problem(rng)
        outcome = {}
        for name, options in VARIANTS.items():
            counts = tally[name]
            try:
                started = time.perf_counter()
                result = plan(problem, options)
                elapsed = time.perf_counter() - started
            except ValueError as error:
                outcome[name] = f'error: {error}'
                continue
            counts['planning time [s]'] += elapsed
            if not result.feasible:
                counts['infeasible'] += 1
                rejected = result.message.startswith(REJECTED)
                counts['rejected for the samples'] += int(rejected)
                outcome[name] = 'rejected' if rejected else 'infeasible'
                continue
            over = excess(result.verification)
            counts['planned'] += 1
            counts['over 0.2 %'] += int(over > 2e-3)
            counts['over 1 %'] += int(over > 1e-2)
            counts['refined'] += int('grid refined' in result.message
                                     or 'held by rows' in result.message)
            outcome[name] = {'excess': over, 'motion_time': result.motion_time,
                             'grid_points': result.grid_points, 'planning_time': elapsed}
        if any(isinstance(value, str) and value.startswith('error: sample_rate')
               for value in outcome.values()):
            skipped += 1  # too long a motion to sample: not a limit check
            continue
        for name, value in outcome.items():
            if isinstance(value, str) and value.startswith('error'):
                tally[name]['errors'] += 1
        refined = outcome.get('default')
        if isinstance(refined, dict):
            worst.append((refined['excess'], {'problem': numbers, 'outcome': outcome}))
    worst.sort(key=lambda item: -item[0])
    print(json.dumps({'problems': args.problems, 'seed': args.seed,
                      'skipped (motion too long to sample)': skipped, 'variants': tally,
                      'worst (default)': [case for _, case in worst[:5]]}, indent=2))


if __name__ == '__main__':
    main()
