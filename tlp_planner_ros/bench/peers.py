"""
Adapters of the public peers: copp-py (TOPP-THU) and toppra, on the core's sampled path.

Each adapter takes the path samples the core plans on (the same q, q', q'', q''' arrays on
the same grid) and the same limits, calls the peer through its own API, and returns the
peer's profile as a :class:`~tlp_planner_ros.core.timing.profile.Profile`, so that the benchmark
maps every method to time with the core's exact time mapping and samples it at 1 kHz.

* **copp-py**: a ``copp.Robot`` holding the samples (``append_s``, ``set_q`` with q'''),
  ``add_velocity_limits`` / ``add_acceleration_limits`` / ``add_jerk_limits`` with the
  asymmetric bounds, a tangential feedrate as raw first-order bounds
  (``constraints.add_constraint_1st``) and joint torque as raw second-order rows
  (``constraints.add_constraint_2nd``, from the core's inverse-dynamics coefficients, the
  same rows the core uses). Then the chain of its benchmark: ``topp2_ra`` (TOPP2 by
  reachability analysis), ``topp3_lp`` linearised at that profile, and ``topp3_lp`` again,
  linearised at its own result (with ``b_linearization``, which copp recommends when a
  comes near zero). Its profile has a, b at the grid points and a constant-jerk first and
  last interval when an end is at rest, the same model as the core's, so
  ``Profile.third_order(s, a, b)`` reproduces it.
* **toppra**: ``TOPPRA`` on a geometric-path object that returns the sampled arrays at the
  grid points, ``JointVelocityConstraint`` and ``JointAccelerationConstraint`` (interpolation
  discretisation, i.e. rows at both ends of each interval), a feedrate limit and torque rows
  as canonical linear constraints, the ``seidel`` solver wrapper. It returns s-dot at the
  grid points and a constant s-ddot per interval; the profile is
  ``Profile.second_order(s, a, diff(a) / (2 h))`` (a piecewise linear in s). A start
  acceleration cannot be imposed (second order), only the start velocity.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import importlib.metadata
import time
from typing import Any, Optional

import numpy as np

from ..core.constraints.kinematic import FeedrateConstraint
from ..core.paths.base import PathSamples
from ..core.problem import PlanningProblem
from ..core.programs.grid import ParameterBoundary
from ..core.timing.profile import Profile


@dataclass
class PeerProfile:
    """A peer's profile (None when it failed), why, and the wall time of each stage [s]."""

    feasible: bool
    message: str
    profile: Optional[Profile] = None
    stage_times: dict[str, float] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)


def package_version(distribution: str) -> Optional[str]:
    """Return the installed version of ``distribution``, or None when it is not installed."""
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


def missing_module(module: str) -> Optional[str]:
    """Return why ``module`` cannot be imported, or None when it can."""
    try:
        __import__(module)
    except ImportError as error:  # pragma: no cover - depends on the environment
        return f'{module} not importable ({error})'
    return None


def _torque_rows(problem: PlanningProblem, geometry: PathSamples):
    """Return the core's torque rows n a + m b <= g on the samples, or None."""
    if problem.limits.bounds('torque') is None or problem.robot is None:
        return None
    from ..core.constraints.torque import TorqueConstraint

    return TorqueConstraint.from_limits(problem.robot, problem.limits).second_order(geometry)


def _feedrate_bound(problem: PlanningProblem, geometry: PathSamples) -> Optional[np.ndarray]:
    """Return the bound V^2 / |q'|^2 on a of a tangential feedrate limit, or None."""
    if problem.limits.feedrate is None:
        return None
    return FeedrateConstraint(problem.limits.feedrate,
                              problem.limits.feedrate_axes).velocity_bound(geometry)


def copp_chain(problem: PlanningProblem, geometry: PathSamples,
               boundary: ParameterBoundary) -> PeerProfile:
    """Run copp-py's TOPP2-RA, TOPP3-LP, TOPP3-LP (re-linearised) chain on the samples."""
    import copp_py as copp

    stages: dict[str, float] = {}
    mark = time.perf_counter()
    limits = problem.limits
    points = geometry.size
    robot = copp.Robot(geometry.dof, capacity=points)
    robot.append_s(geometry.s)
    robot.set_q(geometry.q, geometry.dq, geometry.ddq, 0, dddq=geometry.dddq)
    if limits.bounds('velocity') is not None:
        robot.add_velocity_limits(*limits.bounds('velocity'), start_idx_s=0)
    if limits.bounds('acceleration') is not None:
        robot.add_acceleration_limits(*limits.bounds('acceleration'), start_idx_s=0)
    if limits.bounds('jerk') is not None:
        robot.add_jerk_limits(*limits.bounds('jerk'), start_idx_s=0)
    constraints = robot.constraints
    feedrate = _feedrate_bound(problem, geometry)
    if feedrate is not None:
        constraints.add_constraint_1st(
            np.where(np.isfinite(feedrate), feedrate, 1e300)[:, None], 0)
    torque = _torque_rows(problem, geometry)
    if torque is not None:
        dof = geometry.dof
        for first in range(0, torque.n.shape[1], dof):
            block = slice(first, first + dof)
            constraints.add_constraint_2nd(np.ascontiguousarray(torque.n[:, block]),
                                           np.ascontiguousarray(torque.m[:, block]),
                                           np.ascontiguousarray(torque.g[:, block]), 0)
    stages['setup'] = time.perf_counter() - mark
    a_bounds = (boundary.a_start, boundary.a_goal)
    b_bounds = (boundary.b_start, boundary.b_goal)
    details: dict[str, Any] = {}
    try:
        mark = time.perf_counter()
        second = copp.solver.topp2_ra.Problem(constraints, idx_s_interval=(0, points - 1),
                                              a_boundary=a_bounds)
        a_second = copp.solver.topp2_ra.solve(second)
        stages['topp2_ra'] = time.perf_counter() - mark
        mark = time.perf_counter()
        first = copp.solver.topp3_lp.Problem(constraints, a_second, idx_s_start=0,
                                             a_boundary=a_bounds, b_boundary=b_bounds,
                                             num_stationary_max=1)
        first_profile = copp.solver.topp3_lp.solve(first)
        stages['topp3_lp_1'] = time.perf_counter() - mark
        details['first_lp_profile'] = Profile.third_order(geometry.s, first_profile.a,
                                                          first_profile.b)
        mark = time.perf_counter()
        again = copp.solver.topp3_lp.Problem(constraints, first_profile.a, idx_s_start=0,
                                             a_boundary=a_bounds, b_boundary=b_bounds,
                                             num_stationary_max=1,
                                             b_linearization=first_profile.b)
        final = copp.solver.topp3_lp.solve(again)
        stages['topp3_lp_2'] = time.perf_counter() - mark
    except copp.CoppError as error:
        stages.setdefault('failed', 0.0)
        return PeerProfile(False, f'copp: {type(error).__name__}: {error}', stage_times=stages,
                           details=details)
    details['num_stationary'] = list(final.num_stationary)
    details['exceed_topp3'] = [float(v) for v in constraints.exceed_topp3(final)]
    profile = Profile.third_order(geometry.s, final.a, final.b)
    return PeerProfile(True, 'copp: TOPP2-RA, TOPP3-LP, TOPP3-LP solved', profile=profile,
                       stage_times=stages, details=details)


def _toppra_classes() -> tuple[type, type, type]:
    """Define the toppra adapter classes (toppra imported only when needed)."""
    import toppra
    from toppra.constraint import DiscretizationType
    from toppra.constraint.linear_constraint import (canlinear_colloc_to_interpolate,
                                                     LinearConstraint)

    class SampledGeometricPath(toppra.interpolator.AbstractGeometricPath):
        """The core's path samples, returned exactly at the grid points."""

        def __init__(self, geometry: PathSamples) -> None:
            """Keep the samples."""
            self.geometry = geometry
            self.orders = (geometry.q, geometry.dq, geometry.ddq, geometry.dddq)

        def __call__(self, path_positions: Any, order: int = 0) -> np.ndarray:
            """Return the stored derivative of ``order`` at grid points."""
            positions = np.atleast_1d(np.asarray(path_positions, dtype=float))
            index = np.searchsorted(self.geometry.s, positions)
            index = np.clip(index, 0, self.geometry.size - 1)
            if not np.allclose(self.geometry.s[index], positions, rtol=0.0, atol=1e-12):
                raise ValueError('the sampled path is only known at its grid points')
            values = self.orders[order][index]
            return values[0] if np.ndim(path_positions) == 0 else values

        @property
        def dof(self) -> int:
            """Return the number of axes."""
            return self.geometry.dof

        @property
        def path_interval(self) -> np.ndarray:
            """Return the first and last grid points."""
            return np.array([self.geometry.s[0], self.geometry.s[-1]])

    class FirstOrderBound(LinearConstraint):
        """A bound a <= v2 at every grid point (a tangential feedrate limit)."""

        def __init__(self, bound: np.ndarray, dof: int) -> None:
            """Keep the bound on a = s-dot^2 per grid point."""
            super().__init__()
            self.bound = np.where(np.isfinite(bound), bound, 1e300)
            self.dof = dof
            self._format_string = '    first-order bound on s-dot^2\n'

        def compute_constraint_params(self, path: Any, gridpoints: np.ndarray,
                                      *args: Any, **kwargs: Any) -> tuple:
            """Return only ``xbound``: 0 <= x <= v2."""
            xbound = np.column_stack([np.zeros(gridpoints.size), self.bound])
            return None, None, None, None, None, None, xbound

    class SecondOrderRows(LinearConstraint):
        """Rows n x + m u <= g per grid point, with rows at both ends of each interval."""

        def __init__(self, n: np.ndarray, m: np.ndarray, g: np.ndarray, dof: int) -> None:
            """Keep the (N, K) coefficient arrays."""
            super().__init__()
            self.n, self.m, self.g = n, m, g
            self.dof = dof
            self.identical = True
            self.set_discretization_type(DiscretizationType.Interpolation)
            self._format_string = f'    {n.shape[1]} second-order rows\n'

        def compute_constraint_params(self, path: Any, gridpoints: np.ndarray,
                                      *args: Any, **kwargs: Any) -> tuple:
            """Return a = m, b = n, c = -g with F = I and an upper bound of 0."""
            rows = self.n.shape[1]
            return canlinear_colloc_to_interpolate(
                self.m, self.n, -self.g, np.eye(rows), np.zeros(rows), None, None,
                gridpoints, identical=True)

    return SampledGeometricPath, FirstOrderBound, SecondOrderRows


def toppra_profile(problem: PlanningProblem, geometry: PathSamples,
                   boundary: ParameterBoundary) -> PeerProfile:
    """Run toppra's TOPP-RA (second order: velocity, acceleration, torque) on the samples."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    stages: dict[str, float] = {}
    mark = time.perf_counter()
    sampled, first_order, second_order = _toppra_classes()
    path = sampled(geometry)
    limits = problem.limits
    constraints = []
    if limits.bounds('velocity') is not None:
        upper, lower = limits.bounds('velocity')
        constraints.append(toppra.constraint.JointVelocityConstraint(
            np.column_stack([lower, upper])))
    if limits.bounds('acceleration') is not None:
        upper, lower = limits.bounds('acceleration')
        constraints.append(toppra.constraint.JointAccelerationConstraint(
            np.column_stack([lower, upper])))
    feedrate = _feedrate_bound(problem, geometry)
    if feedrate is not None:
        constraints.append(first_order(feedrate, geometry.dof))
    torque = _torque_rows(problem, geometry)
    if torque is not None:
        constraints.append(second_order(torque.n, torque.m, torque.g, geometry.dof))
    algorithm = toppra.algorithm.TOPPRA(constraints, path, gridpoints=geometry.s,
                                        solver_wrapper='seidel')
    stages['setup'] = time.perf_counter() - mark
    mark = time.perf_counter()
    sdd, sd, _ = algorithm.compute_parameterization(np.sqrt(boundary.a_start),
                                                    np.sqrt(boundary.a_goal))
    stages['toppra'] = time.perf_counter() - mark
    if sd is None or np.any(~np.isfinite(sd)):
        return PeerProfile(False, f'toppra: {algorithm.problem_data.return_code}',
                           stage_times=stages)
    a = sd ** 2
    profile = Profile.second_order(geometry.s, a, np.diff(a) / (2.0 * np.diff(geometry.s)))
    details = {'start_acceleration_imposed': False}
    return PeerProfile(True, 'toppra: TOPP-RA solved', profile=profile, stage_times=stages,
                       details=details)
