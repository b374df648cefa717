"""
Reference planning problems: the paper's cases, random splines and long machining passes.

The paper's butterfly and Franka cases, random splines, and long passes: a mould raster, a
5-axis blade and a Franka Cartesian seam.

Each function returns a :class:`~.problem.PlanningProblem`, ready for the planner (the long
ones for :func:`.windows.plan_in_windows`), used by the tests and the benchmarks. The
paper's own mould and blade toolpaths are not public: the passes here are of this
package's design, at the paper's limits.
"""

from __future__ import annotations

from typing import Optional, Union

import numpy as np

from .limits import Limits
from .paths.blade import BladePath
from .paths.butterfly import ButterflyPath
from .paths.raster import HeightField, RasterPath, Wave
from .paths.spline import random_spline_path, SplinePath
from .problem import BoundaryState, PlanningProblem

#: Butterfly case (the paper's parametric study): feedrate mm/s, acceleration mm/s^2, jerk
#: mm/s^3.
BUTTERFLY_FEEDRATE = 100.0
BUTTERFLY_ACCELERATION = 800.0
BUTTERFLY_JERK = 3000.0

#: Franka case waypoints (rad), panda_joint1..7: a 2.1 rad sweep of joint 1 with joints 3, 5
#: and 7 turning by 0.9-1.4 rad and the elbow (joint 4) by 0.7 rad. Shoulder and elbow stay
#: where gravity alone takes up to 22 N m (joints 2 and 4) of the 25 N m limit, so the
#: torque limit is active in the plan (as in the paper's case study) yet the arm can always
#: hold itself. The spline stays at least 0.8 rad from every joint limit.
FRANKA_WAYPOINTS = np.array([
    [-1.0, -0.1, 0.4, -1.3, -0.3, 1.2, 0.3],
    [-0.4, 0.0, 0.1, -0.9, 0.3, 1.5, 0.8],
    [0.3, -0.2, -0.3, -1.5, 0.6, 1.9, 1.2],
    [0.8, 0.0, -0.5, -1.0, 0.2, 1.6, 0.6],
    [1.1, -0.2, -0.2, -1.6, -0.4, 1.3, -0.2],
])

#: Random spline case: nominal velocity, acceleration and jerk limits of every axis.
RANDOM_NOMINAL = {'velocity': 1.0, 'acceleration': 5.0, 'jerk': 50.0}

#: Mould case (the paper's 3-axis mold): feedrate mm/s, axis acceleration mm/s^2, jerk mm/s^3.
MOLD_FEEDRATE = 50.0
MOLD_ACCELERATION = 500.0
MOLD_JERK = 10000.0
#: Mould raster: line length and step over [mm], U-turn parameter length [mm], grid points
#: per mm of line and per turn. 720 lines are about an hour of motion, 2 000 about three.
MOLD_LINE = 250.0
MOLD_STEP = 0.5
MOLD_TURN = 3.0
MOLD_POINTS_PER_MM = 2.0
MOLD_TURN_POINTS = 24

#: Blade case (the paper's 5-axis blade): 1 000 mm/min on the tool tip (x, y, z), rotary
#: axes (A, C) acceleration 5 rad/s^2 and jerk 120 rad/s^3. Not in the paper, chosen here:
#: the mould's acceleration and jerk on x, y, z, and 2 rad/s on A and C.
BLADE_FEEDRATE = 1000.0 / 60.0
BLADE_ROTARY = {'velocity': 2.0, 'acceleration': 5.0, 'jerk': 120.0}
#: Blade pass: grid points per turn around the section.
BLADE_POINTS_PER_TURN = 600

#: Franka seam: the ready pose the seam starts from (rad), pose spacing along the seam [m],
#: grid points per pose.
SEAM_READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
SEAM_SPACING = 5e-4
SEAM_POINTS_PER_POSE = 2


def butterfly_limits() -> Limits:
    """Feedrate 100 mm/s, axial acceleration 800 mm/s^2 and jerk 3000 mm/s^3 (both signs)."""
    return Limits.symmetric(2, acceleration=BUTTERFLY_ACCELERATION, jerk=BUTTERFLY_JERK,
                            feedrate=BUTTERFLY_FEEDRATE, axis_names=('x', 'y'))


def butterfly_case(grid_points: int = 1000, start: Optional[BoundaryState] = None,
                   goal: Optional[BoundaryState] = None) -> PlanningProblem:
    """
    Return the 2-axis Fay butterfly (5 mm) case with the paper's limits, at rest.

    ``start`` / ``goal`` are axis velocities (mm/s) and accelerations (mm/s^2) at the ends;
    no axis velocity limit is set beyond the tangential feedrate.
    """
    return PlanningProblem(path=ButterflyPath(), limits=butterfly_limits(),
                           start=start or BoundaryState(), goal=goal or BoundaryState(),
                           grid_points=int(grid_points), name='butterfly')


def franka_case(grid_points: int = 1000) -> PlanningProblem:
    """
    Return the Panda arm along a quintic spline through :data:`FRANKA_WAYPOINTS`.

    Limits from :func:`~.model.panda_limits`: model velocity limits, |tau| <= min(25 N m,
    effort limit), jerk 40 rad/s^3, Franka's documented acceleration limits.
    """
    from .robot.model import panda_limits, RobotModel

    robot = RobotModel.franka_panda()
    return PlanningProblem(path=SplinePath(FRANKA_WAYPOINTS), limits=panda_limits(robot),
                           robot=robot, grid_points=int(grid_points), name='franka')


def wave_waypoints(count: int = 3000) -> np.ndarray:
    """
    Return ``count`` Panda joint waypoints (rad) with six waves on joints 1, 3 and 5.

    A long joint path for the node's chunks: 10.7 rad of chord length in joint space from
    the first waypoint of :data:`FRANKA_WAYPOINTS` to a second pose, with waves of 0.2-0.3
    rad on top, at least 1 rad from every joint limit.
    """
    q0 = FRANKA_WAYPOINTS[0]
    q1 = np.array([0.6, -0.2, -0.2, -1.6, 0.3, 1.6, 0.6])
    u = np.linspace(0.0, 1.0, int(count))[:, None]
    shape = np.zeros(7)
    shape[[0, 2, 4]] = (0.25, -0.2, 0.3)
    return q0 + (q1 - q0) * u + shape * np.sin(12.0 * np.pi * u)


def random_spline_case(seed: Union[int, np.random.Generator],
                       grid_points: int = 1001) -> PlanningProblem:
    """
    Return a 7-axis natural quintic spline through 50 random waypoints, at rest.

    The limits are the nominal 1 / 5 / 50 (velocity / acceleration / jerk) of every axis,
    each multiplied by its own factor uniform in [0.9, 1.1] per axis and per sign. All of it
    comes from one generator seeded with ``seed``, drawn in this order: the waypoints
    (as :func:`~.spline.random_spline_path`), then for velocity, acceleration and jerk the
    upper then the lower factors (7 values each).
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    dof = 7
    path = random_spline_path(rng, waypoints=50, dof=dof)
    bounds = {}
    for kind, nominal in RANDOM_NOMINAL.items():
        bounds[f'{kind}_upper'] = nominal * rng.uniform(0.9, 1.1, dof)
        bounds[f'{kind}_lower'] = -nominal * rng.uniform(0.9, 1.1, dof)
    name = f'random_spline_{seed}' if not isinstance(seed, np.random.Generator) else (
        'random_spline')
    return PlanningProblem(path=path, limits=Limits(dof=dof, **bounds),
                           grid_points=int(grid_points), name=name)


def mold_surface() -> HeightField:
    """Return a free-form mould surface: a 16 mm swell, 3 mm ripples, 0.8 mm detail."""
    k = 2.0 * np.pi
    return HeightField([Wave(8.0, k / 500.0, k / 1200.0),
                        Wave(1.5, k / 90.0, k / 70.0, 0.3, 1.1),
                        Wave(0.4, k / 23.0, k / 31.0, 1.7, 0.2)])


def mold_limits() -> Limits:
    """Feedrate 50 mm/s, axis acceleration 500 mm/s^2 and jerk 10 000 mm/s^3 (the paper's)."""
    return Limits.symmetric(3, acceleration=MOLD_ACCELERATION, jerk=MOLD_JERK,
                            feedrate=MOLD_FEEDRATE, axis_names=('x', 'y', 'z'))


def mold_case(lines: int = 720, line_length: float = MOLD_LINE) -> PlanningProblem:
    """
    Return a raster finishing pass over :func:`mold_surface` at the paper's mould limits.

    ``lines`` lines of ``line_length`` mm, :data:`MOLD_STEP` apart, joined by U-turns;
    :data:`MOLD_POINTS_PER_MM` grid points per mm of line and :data:`MOLD_TURN_POINTS` per
    turn. 720 lines: 180 m, about an hour of motion; 2 000: over 10 000 s and 1e6 points.
    """
    path = RasterPath(lines, line_length, MOLD_STEP, mold_surface(), turn=MOLD_TURN,
                      turn_points=MOLD_TURN_POINTS)
    points = int(lines * (MOLD_POINTS_PER_MM * line_length + MOLD_TURN_POINTS))
    return PlanningProblem(path=path, limits=mold_limits(), grid_points=points,
                           name=f'mold_{lines}_lines')


def blade_limits() -> Limits:
    """Return the paper's blade limits on x, y, z [mm] and A, C [rad] (:data:`BLADE_ROTARY`)."""
    rotary = np.array([BLADE_ROTARY['velocity'], BLADE_ROTARY['acceleration'],
                       BLADE_ROTARY['jerk']])
    # an axis of the tool tip never exceeds the feedrate: that is its velocity limit
    velocity = [BLADE_FEEDRATE] * 3 + [rotary[0]] * 2
    return Limits.symmetric(5, velocity=velocity,
                            acceleration=[MOLD_ACCELERATION] * 3 + [rotary[1]] * 2,
                            jerk=[MOLD_JERK] * 3 + [rotary[2]] * 2, feedrate=BLADE_FEEDRATE,
                            axis_names=('x', 'y', 'z', 'A', 'C'), feedrate_axes=(0, 1, 2))


def blade_case(turns: float = 120.0) -> PlanningProblem:
    """
    Return a 5-axis pass of ``turns`` turns around :class:`~.paths.blade.BladePath`.

    The feedrate bounds the tool tip (x, y, z); A and C have their own limits, which bind at
    the leading and trailing edges, where C turns fast.
    """
    path = BladePath(turns)
    return PlanningProblem(path=path, limits=blade_limits(),
                           grid_points=int(turns * BLADE_POINTS_PER_TURN) + 1,
                           name=f'blade_{turns:g}_turns')


def seam_poses(count: int = 3000) -> list:
    """
    Return ``count`` end-effector poses (pinocchio.SE3, base frame) along a gluing seam.

    The seam starts at the tool point of :data:`SEAM_READY` and meanders over a table 0.2 m
    below the shoulder: y sweeps +-0.25 m in two S bends while x swings by 0.08 m and z
    follows a 2 cm wave; the tool points down and tilts by up to 0.15 rad with the sweep.
    Poses are :data:`SEAM_SPACING` apart (1.5 m of seam for 3 000).
    """
    import pinocchio as pin

    from .robot.ik import forward_kinematics
    from .robot.model import RobotModel

    robot = RobotModel.franka_panda()
    start = forward_kinematics(robot, robot.frame_id('panda_hand_tcp'), SEAM_READY)
    # a dense polyline, then poses at equal arc length along it
    u = np.linspace(0.0, 1.0, 20 * int(count))
    offset = np.column_stack([0.08 * np.sin(3.0 * np.pi * u),
                              0.25 * np.sin(2.0 * np.pi * u) + 0.1 * np.sin(6.0 * np.pi * u),
                              0.02 * (1.0 - np.cos(4.0 * np.pi * u))])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(offset, axis=0), axis=1))])
    wanted = np.linspace(0.0, min(arc[-1], SEAM_SPACING * (count - 1)), int(count))
    points = np.column_stack([np.interp(wanted, arc, offset[:, k]) for k in range(3)])
    tilt = 0.15 * np.interp(wanted, arc, np.sin(2.0 * np.pi * u))
    poses = []
    for point, angle in zip(points, tilt):
        rotation = start.rotation @ pin.utils.rotate('x', float(angle))
        poses.append(pin.SE3(rotation, start.translation + point))
    return poses


def franka_seam_case(count: int = 3000) -> PlanningProblem:
    """
    Return the Panda along a seam of ``count`` poses (:func:`seam_poses`), from rest to rest.

    The poses become joint waypoints by the inverse kinematics that Cartesian requests use
    (one IK branch from :data:`SEAM_READY`), then a quintic spline through them, at the
    robot's own limits (:func:`~.robot.model.panda_robot_limits`).
    """
    from .robot.ik import solve_path
    from .robot.model import panda_robot_limits, RobotModel

    robot = RobotModel.franka_panda()
    joints = solve_path(robot, robot.frame_id('panda_hand_tcp'), seam_poses(count), SEAM_READY)
    waypoints = np.vstack([SEAM_READY, joints[1:]])
    return PlanningProblem(path=SplinePath(waypoints), limits=panda_robot_limits(robot),
                           robot=robot, grid_points=SEAM_POINTS_PER_POSE * int(count),
                           name=f'franka_seam_{count}_poses')
