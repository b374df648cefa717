"""
Boundary states in physical terms, converted to the path parameter and checked.

A joint velocity qd on a path q(s) is only reachable if it lies along the tangent:
qd = q'(s) s-dot with s-dot >= 0. The joint acceleration must then satisfy
qdd = q''(s) s-dot^2 + q'(s) s-ddot. Both are solved in the least-squares sense and the
residual decides: a state off the tangent, or pointing backwards, is rejected with a
message saying by how much. Where the path's tangent vanishes (q' = 0: copp-py's
``Path.from_waypoints`` ends, rest-to-rest blends) only the state at rest is on the path:
its velocity q' s-dot and acceleration q'' s-dot^2 + q' s-ddot are zero for s-dot = 0
whatever s-ddot, which is then taken as 0, the end at rest.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .grid import GridModel, ParameterBoundary
from ..limits import Limits
from ..paths.base import PathSamples
from ..problem import BoundaryState
from ..validation import optional_axis_vector

# Boundary states taken from a plan (a replan from the state of a running trajectory) sit
# on their limits up to the solver's feasibility tolerance (1e-7), so limits are checked
# with a relative tolerance above it.
LIMIT_TOLERANCE = 1e-6
# Residuals below this (joint units per second or per second squared) are always accepted.
ABSOLUTE_TOLERANCE = 1e-9
# ... and below this times the path's size (its largest |q|) per s-dot / span (s-dot^2 /
# span^2 for accelerations): the rounding of q', q'' of a path whose positions are large
# numbers (a stage in nanometres: 3e-8 nm/s^2 in q'' s-dot^2 for waypoints of 1e6 nm)
ROUNDING_TOLERANCE = 1e-10
# ... and, for accelerations, below this times the path's largest |q''| times s-dot^2: the
# rounding of q'' of a spline fitted through unevenly spaced waypoints (a natural end, where
# q'' = 0, came out as 4e-8 on a path whose |q''| reaches 8: a goal moving with zero
# acceleration there was rejected, 3 of 200 fuzzed problems)
CURVATURE_ROUNDING = 1e-7


def _vector(name: str, value: Optional[np.ndarray], dof: int) -> np.ndarray:
    """Return an optional per-axis state vector, None (or empty) meaning zero."""
    array = optional_axis_vector(name, None if value is None else np.ravel(value), dof)
    return np.zeros(dof) if array is None else array


def path_rates(where: str, dq: np.ndarray, ddq: np.ndarray, velocity: Optional[np.ndarray],
               acceleration: Optional[np.ndarray], tolerance: float = 1e-6,
               size: float = 0.0, span: float = 1.0, curvature: float = 0.0
               ) -> tuple[float, float]:
    """
    Return (s-dot, s-ddot) for a joint state at a path point with tangent dq, curvature ddq.

    ``where`` ('start' or 'goal') is used in error messages. ``tolerance`` is the largest
    accepted residual relative to the size of the state; residuals below
    :data:`ABSOLUTE_TOLERANCE`, or :data:`ROUNDING_TOLERANCE` times the path's ``size``
    (its largest |q|) times s-dot / ``span`` (s-dot^2 / span^2 for the acceleration; span
    is the parameter range of the path), are accepted too, and for the acceleration also
    residuals below :data:`CURVATURE_ROUNDING` times the path's largest |q''|
    (``curvature``) times s-dot^2.
    """
    dof = dq.size
    qd = _vector(f'{where} velocity', velocity, dof)
    qdd = _vector(f'{where} acceleration', acceleration, dof)
    tangent2 = float(dq @ dq)
    if tangent2 <= 0.0:
        return _rest_on_no_tangent(where, qd, qdd)
    sd = float(qd @ dq) / tangent2
    residual = np.linalg.norm(qd - dq * sd)
    scale = max(np.linalg.norm(qd), 1e-12)
    floor = max(ABSOLUTE_TOLERANCE, ROUNDING_TOLERANCE * size * abs(sd) / span)
    if residual > tolerance * scale and residual > floor:
        angle = np.degrees(np.arccos(np.clip(abs(sd) * np.sqrt(tangent2) / scale, -1.0, 1.0)))
        raise ValueError(f'{where} velocity is not along the path tangent: it is {angle:.3g} '
                         f'degrees off (residual {residual:.3g})')
    if sd < 0.0:
        raise ValueError(f'{where} velocity points backwards along the path')
    sdd = float((qdd - ddq * sd * sd) @ dq) / tangent2
    residual = np.linalg.norm(qdd - ddq * sd * sd - dq * sdd)
    scale = max(np.linalg.norm(qdd), np.linalg.norm(ddq) * sd * sd,
                np.linalg.norm(dq) * abs(sdd), 1e-12)
    # a floor far below any servo resolution, for states that are almost at rest
    floor = max(ABSOLUTE_TOLERANCE, ROUNDING_TOLERANCE * size * sd * sd / span ** 2,
                CURVATURE_ROUNDING * curvature * sd * sd)
    if residual > tolerance * scale and residual > floor:
        raise ValueError(f'{where} acceleration is inconsistent with the path: the part '
                         f"normal to the path differs from q'' s-dot^2 by {residual:.3g}")
    return sd, sdd


def _rest_on_no_tangent(where: str, qd: np.ndarray, qdd: np.ndarray) -> tuple[float, float]:
    """
    Return (0, 0) for a state at rest where the path has no tangent; reject any other.

    With q' = 0 the joint velocity q' s-dot and acceleration q'' s-dot^2 + q' s-ddot vanish
    at s-dot = 0 for every s-ddot (and a velocity cannot lie along a zero tangent): only
    the state at rest is on the path there, up to :data:`ABSOLUTE_TOLERANCE`.
    """
    speed = float(np.linalg.norm(qd))
    if speed > ABSOLUTE_TOLERANCE:
        raise ValueError(f'{where} velocity is {speed:.3g} but the path has no tangent there '
                         "(q' = 0): a joint velocity can only lie along the path's tangent, "
                         f'so the path can only {"start" if where == "start" else "end"} '
                         'at rest there')
    acceleration = float(np.linalg.norm(qdd))
    if acceleration > ABSOLUTE_TOLERANCE:
        raise ValueError(f'{where} acceleration is {acceleration:.3g} but the path has no '
                         "tangent there (q' = 0): at rest its acceleration along the path is "
                         'zero, so the state must be at rest (zero acceleration too)')
    return 0.0, 0.0


def tangential_state(dq: np.ndarray, ddq: np.ndarray, feedrate: float,
                     tangential_acceleration: float) -> BoundaryState:
    """
    Joint-space state for a feedrate F = |q'| s-dot and tangential acceleration dF/dt.

    Where the tangent vanishes (q' = 0) only the state at rest (F = dF/dt = 0) exists.
    """
    if feedrate < 0.0 or not np.isfinite(feedrate):
        raise ValueError(f'feedrate: expected a finite value >= 0, got {feedrate}')
    speed = float(np.linalg.norm(dq))
    if speed <= 0.0:
        if feedrate == 0.0 and tangential_acceleration == 0.0:
            return BoundaryState(velocity=np.zeros(dq.size), acceleration=np.zeros(dq.size))
        raise ValueError("the path has no tangent at this point (q' = 0): a feedrate or "
                         'tangential acceleration is only possible along a tangent, the state '
                         'there must be at rest')
    sd = feedrate / speed
    # F' = d|q'|/ds = q'.q'' / |q'|; dF/dt = F' s-dot^2 + |q'| s-ddot
    dspeed = float(dq @ ddq) / speed
    sdd = (tangential_acceleration - dspeed * sd * sd) / speed
    return BoundaryState(velocity=dq * sd, acceleration=ddq * sd * sd + dq * sdd)


def parameter_boundary(path: PathSamples, start: BoundaryState, goal: BoundaryState,
                       tolerance: float = 1e-6) -> ParameterBoundary:
    """Convert start and goal joint states to (s-dot0^2, s-ddot0, s-dotf^2, s-ddotf)."""
    span = float(path.s[-1] - path.s[0])
    size = float(np.max(np.abs(path.q))) if span > 0.0 else 0.0
    span = span if span > 0.0 else 1.0
    curvature = float(np.max(np.abs(path.ddq))) if path.ddq.size else 0.0
    sd0, sdd0 = path_rates('start', path.dq[0], path.ddq[0], start.velocity,
                           start.acceleration, tolerance, size, span, curvature)
    sdf, sddf = path_rates('goal', path.dq[-1], path.ddq[-1], goal.velocity,
                           goal.acceleration, tolerance, size, span, curvature)
    if sd0 == 0.0 and sdd0 < 0.0:
        raise ValueError('start: at rest with an acceleration pointing backwards along the path')
    if sdf == 0.0 and sddf > 0.0:
        raise ValueError('goal: at rest with an acceleration pointing forwards along the path '
                         '(it could only be reached moving backwards)')
    return ParameterBoundary(a_start=sd0 * sd0, b_start=sdd0, a_goal=sdf * sdf, b_goal=sddf)


def check_within_limits(model: GridModel, boundary: ParameterBoundary,
                        relative_tolerance: float = LIMIT_TOLERANCE) -> None:
    """
    Raise ValueError when a boundary state itself exceeds a first- or second-order limit.

    Second-order rows (acceleration, torque) are checked first so that a speed limited by
    the path's curvature is reported as the acceleration limit it comes from.
    """
    for where, node, a, b in (('start', 0, boundary.a_start, boundary.b_start),
                              ('goal', model.points - 1, boundary.a_goal, boundary.b_goal)):
        if model.n.shape[1]:
            value = model.n[node] * a + model.m[node] * b
            limit = model.g[node]
            excess = value - limit
            scale = np.maximum(np.abs(limit), np.abs(value)) * relative_tolerance + 1e-12
            bad = np.flatnonzero(excess > scale)
            if bad.size:
                k = int(bad[np.argmax(excess[bad])])
                raise ValueError(f'{where} state exceeds the {model.second_labels[k]} '
                                 f'(by {excess[k]:.6g})')
        a_max = model.a_max[node]
        if a > a_max * (1.0 + relative_tolerance):
            raise ValueError(f'{where} velocity exceeds the velocity limits: path speed '
                             f'{np.sqrt(a):.6g} > {np.sqrt(max(a_max, 0.0)):.6g} allowed there')
        if a > 0.0 and model.r.shape[1]:
            _check_jerk_reachable(model, where, node, a, b)


def _check_jerk_reachable(model: GridModel, where: str, node: int, a: float, b: float) -> None:
    """
    Raise ValueError when no s-dddot meets every third-order row at a moving end.

    The rows r a + s b + t c <= f / sqrt(a) bound c = s-dddot / s-dot from above (t > 0)
    or below (t < 0); with a and b fixed by the boundary state, the bounds must overlap,
    whatever the method, or the state itself cannot be followed along the path.
    """
    active = model.third_active[node]
    r, s, t, f = (x[node][active] for x in (model.r, model.s3, model.t, model.f))
    labels = [label for label, keep in zip(model.third_labels, active) if keep]
    slack = f / np.sqrt(a) - r * a - s * b
    scale = np.abs(f / np.sqrt(a)) * 1e-9 + 1e-12
    fixed = (t == 0.0) & (slack < -scale)
    if np.any(fixed):
        k = int(np.flatnonzero(fixed)[0])
        raise ValueError(f'{where} state exceeds the {labels[k]} (the path allows no '
                         'compensation there)')
    with np.errstate(divide='ignore'):
        bound = slack / np.where(t != 0.0, t, 1.0)
    upper = np.where(t > 0.0, bound, np.inf)
    lower = np.where(t < 0.0, bound, -np.inf)
    hi, lo = int(np.argmin(upper)), int(np.argmax(lower))
    if lower[lo] > upper[hi] + 1e-9 * max(abs(upper[hi]), abs(lower[lo]), 1.0):
        raise ValueError(f'{where} state cannot be followed along the path: its velocity and '
                         f'acceleration there need more than the {labels[lo]} and the '
                         f'{labels[hi]} allow together')


def check_joint_states(limits: Limits, start: BoundaryState, goal: BoundaryState,
                       relative_tolerance: float = LIMIT_TOLERANCE) -> None:
    """
    Raise ValueError when a boundary joint velocity or acceleration exceeds a joint limit.

    Checked joint by joint before the path is involved, so that the message names the joint
    and its limit in the user's units (the path-parameter checks of
    :func:`check_within_limits` then cover the rest, such as torque).
    """
    for where, state in (('start', start), ('goal', goal)):
        for kind, value in (('velocity', state.velocity), ('acceleration', state.acceleration)):
            bounds = limits.bounds(kind)
            if bounds is None or value is None:
                continue
            vector = _vector(f'{where} {kind}', value, limits.dof)
            upper, lower = bounds
            over = vector > upper * (1.0 + relative_tolerance)
            under = vector < lower * (1.0 + relative_tolerance)
            if np.any(over | under):
                axis = int(np.flatnonzero(over | under)[0])
                limit = upper[axis] if over[axis] else lower[axis]
                raise ValueError(f'{where} {kind} of joint {limits.axis_label(axis)} is '
                                 f'{vector[axis]:.6g}, beyond its limit {limit:.6g}')
        if limits.feedrate is not None and state.velocity is not None:
            speed = float(np.linalg.norm(limits.feed(_vector(f'{where} velocity',
                                                             state.velocity, limits.dof))))
            if speed > limits.feedrate * (1.0 + relative_tolerance):
                raise ValueError(f'{where} feedrate {speed:.6g} exceeds the feedrate limit '
                                 f'{limits.feedrate:.6g}')
