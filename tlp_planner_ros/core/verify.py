"""
Verification of a sampled trajectory against the limits: the one checker used everywhere.

Tests, benchmarks, the ``tlp_plan`` command and the ROS service all call :func:`verify`. It
looks only at the samples (positions, velocities, accelerations, jerks) and, for torque, at
inverse dynamics evaluated on them, never at the planner's internal coefficient arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Sequence, TYPE_CHECKING, Union

import numpy as np

from .limits import LIMIT_KINDS, Limits
from .timing.trajectory import SampledTrajectory

if TYPE_CHECKING:  # pragma: no cover - imported for the annotation only (keeps pin optional)
    from .robot.model import RobotModel


@dataclass(frozen=True)
class Peak:
    """Where a kind of limit is most used: ratio value / limit, at sample time and axis."""

    ratio: float
    time: float
    axis: int
    value: float
    limit: float


@dataclass(frozen=True)
class Verification:
    """
    Largest utilisation per kind of limit, and the feedrate overshoot.

    ``velocity``, ``acceleration``, ``jerk``, ``torque`` are the largest sign-aware ratios of
    value to limit over all samples and axes (a positive value over the upper limit, a
    negative one over the lower limit, 0.0 for a zero value, inf for a non-finite value),
    or None when that kind is unlimited (torque also needs a robot model). ``peaks`` tells
    where each occurs. ``feedrate_max`` is the largest norm of the velocity vector (over
    ``Limits.feedrate_axes``);
    ``feedrate_overshoot`` is max(0, feedrate_max / V - 1) for a feedrate limit V, else None.
    """

    velocity: Optional[float] = None
    acceleration: Optional[float] = None
    jerk: Optional[float] = None
    torque: Optional[float] = None
    feedrate_max: float = 0.0
    feedrate_time: float = 0.0
    feedrate_overshoot: Optional[float] = None
    peaks: Mapping[str, Peak] = field(default_factory=dict, hash=False)

    def within(self, tolerance: Union[float, Mapping[str, float]] = 1e-6) -> bool:
        """
        Return True if every ratio is <= 1 + tolerance and the overshoot <= tolerance.

        ``tolerance`` is one number for all kinds or a mapping from kind ('velocity',
        'acceleration', 'jerk', 'torque', 'feedrate') to its tolerance (missing kinds: 0).
        """
        def allowed(kind: str) -> float:
            if isinstance(tolerance, Mapping):
                return float(tolerance.get(kind, 0.0))
            return float(tolerance)

        for kind in LIMIT_KINDS:
            ratio = getattr(self, kind)
            if ratio is not None and not ratio <= 1.0 + allowed(kind):
                return False
        overshoot = self.feedrate_overshoot
        return overshoot is None or overshoot <= allowed('feedrate')

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready utilisation: the four ratios and the feedrate overshoot (None if unset)."""
        return {kind: getattr(self, kind) for kind in LIMIT_KINDS + ('feedrate_overshoot',)}


def _ratios(values: np.ndarray, upper: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """
    Sign-aware ratios of ``values`` (K, n) to the bounds; NaN counts as infinite.

    Upper bounds are positive and lower bounds negative (``Limits`` checks), so the ratio to
    the bound on a value's side is the larger of the two ratios.
    """
    with np.errstate(invalid='ignore'):
        ratio = np.maximum(values * (1.0 / upper), values * (1.0 / lower))
    unknown = np.isnan(ratio)
    if unknown.any():
        ratio[unknown] = np.inf
    return ratio


def _peak(values: np.ndarray, upper: np.ndarray, lower: np.ndarray,
          times: np.ndarray) -> Peak:
    """
    Largest sign-aware ratio of ``values`` (K, n) to the bounds, and where it is.

    The peak of each axis comes from its largest and smallest value (a positive factor
    keeps the order of rounded products, so this is the largest ratio exactly), and only
    the axes that reach the peak are searched for its first sample. The samples are
    copied axis by axis first: numpy reduces a (39 500, 7) array along its samples 40 x
    slower than a row of 39 500, and the full ratios (:func:`_ratios`) make three fresh
    arrays of the samples' size (3.3 ms for a random 7-axis spline's kind against 0.5).
    Not-a-number values take the full ratios.
    """
    axes = np.ascontiguousarray(values.T)
    with np.errstate(invalid='ignore'):
        per_axis = np.maximum(axes.max(axis=1) * (1.0 / upper),
                              axes.min(axis=1) * (1.0 / lower))
    if np.isnan(per_axis).any():
        ratio = _ratios(values, upper, lower)
        k, axis = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        peak = float(ratio[k, axis])
    else:
        peak = float(per_axis.max())
        # the first sample, then the first axis, where the ratio is the peak (np.argmax's)
        k, axis = min((int(np.argmax(_ratios(axes[j], upper[j], lower[j]) == peak)), j)
                      for j in np.flatnonzero(per_axis == peak))
    value = float(values[k, axis])
    limit = float(upper[axis] if value >= 0.0 else lower[axis])
    return Peak(ratio=peak, time=float(times[k]), axis=int(axis),
                value=value, limit=limit)


def _samples(trajectory: SampledTrajectory, dof: int) -> dict[str, np.ndarray]:
    """Return the trajectory arrays as floats, shapes checked against ``dof``."""
    t = np.asarray(trajectory.t, dtype=float)
    if t.ndim != 1 or t.size < 1:
        raise ValueError(f'trajectory.t: expected a non-empty 1-D array, got shape {t.shape}')
    arrays = {'t': t}
    for name in ('q', 'qd', 'qdd', 'qddd'):
        array = np.asarray(getattr(trajectory, name), dtype=float)
        if array.shape != (t.size, dof):
            raise ValueError(f'trajectory.{name}: expected shape ({t.size}, {dof}) '
                             f'(samples x axes of the limits), got {array.shape}')
        arrays[name] = array
    return arrays


def _kind_values(arrays: dict[str, np.ndarray], limits: Limits,
                 robot: Optional['RobotModel']):
    """Yield (kind, values (K, n), upper, lower) for every limited kind that can be checked."""
    values = {'velocity': 'qd', 'acceleration': 'qdd', 'jerk': 'qddd'}
    for kind in LIMIT_KINDS:
        bounds = limits.bounds(kind)
        if bounds is None:
            continue
        if kind == 'torque':
            if robot is None:
                continue
            data = robot.inverse_dynamics(arrays['q'], arrays['qd'], arrays['qdd'])
        else:
            data = arrays[values[kind]]
        yield kind, data, bounds[0], bounds[1]


def _speed(qd: np.ndarray, limits: Limits) -> np.ndarray:
    """Return each sample's feedrate, the norm over the feedrate's axes (inf if not finite)."""
    speed = np.linalg.norm(limits.feed(qd), axis=1)
    return np.where(np.isfinite(speed), speed, np.inf)


def _checked(trajectory: SampledTrajectory, limits: Limits,
             robot: Optional['RobotModel']) -> dict[str, np.ndarray]:
    """Return the trajectory's arrays, checked against the limits and the robot."""
    arrays = _samples(trajectory, limits.dof)
    if robot is not None and robot.dof != limits.dof:
        raise ValueError(f'robot: has {robot.dof} joints, the limits {limits.dof} axes')
    return arrays


def verify(trajectory: SampledTrajectory, limits: Limits,
           robot: Optional['RobotModel'] = None) -> Verification:
    """
    Measure how much of each limit the sampled ``trajectory`` uses.

    Velocity, acceleration and jerk come from ``qd``, ``qdd``, ``qddd``; torque (when
    ``limits`` has torque bounds and ``robot``, a :class:`~.core.robot.model.RobotModel`, is given)
    from ``robot.inverse_dynamics(q, qd, qdd)`` at every sample.
    """
    arrays = _checked(trajectory, limits, robot)
    ratios: dict[str, Optional[float]] = dict.fromkeys(LIMIT_KINDS)
    peaks = {}
    for kind, data, upper, lower in _kind_values(arrays, limits, robot):
        peaks[kind] = _peak(data, upper, lower, arrays['t'])
        ratios[kind] = peaks[kind].ratio
    speed = _speed(arrays['qd'], limits)
    k = int(np.argmax(speed))
    overshoot = None
    if limits.feedrate is not None:
        overshoot = max(0.0, float(speed[k]) / limits.feedrate - 1.0)
    return Verification(feedrate_max=float(speed[k]), feedrate_time=float(arrays['t'][k]),
                        feedrate_overshoot=overshoot, peaks=peaks, **ratios)


def merged(checks: Sequence[Verification]) -> Verification:
    """
    Return the verification of consecutive pieces of one trajectory, from theirs.

    The figures of :func:`verify` on the whole trajectory: per kind the largest ratio and
    where it is (the first piece's on a tie, as the first sample there), the largest
    feedrate and overshoot. The pieces' sample times are the trajectory's own.
    """
    if not checks:
        raise ValueError('merged: expected at least one verification')
    ratios: dict[str, Optional[float]] = dict.fromkeys(LIMIT_KINDS)
    peaks: dict[str, Peak] = {}
    for check in checks:
        for kind, peak in check.peaks.items():
            if kind not in peaks or peak.ratio > peaks[kind].ratio:
                peaks[kind] = peak
                ratios[kind] = peak.ratio
    fastest = max(checks, key=lambda check: check.feedrate_max)
    overshoots = [check.feedrate_overshoot for check in checks
                  if check.feedrate_overshoot is not None]
    return Verification(feedrate_max=fastest.feedrate_max, feedrate_time=fastest.feedrate_time,
                        feedrate_overshoot=max(overshoots) if overshoots else None,
                        peaks=peaks, **ratios)


def excess(check: Verification) -> float:
    """
    Return by how much the samples exceed their most exceeded limit (0 when within all).

    The largest ratio minus 1 over the kinds, or the feedrate overshoot if larger.
    """
    worst = max([getattr(check, kind) - 1.0 for kind in LIMIT_KINDS
                 if getattr(check, kind) is not None] + [check.feedrate_overshoot or 0.0])
    return max(worst, 0.0)


def sample_excess(trajectory: SampledTrajectory, limits: Limits,
                  robot: Optional['RobotModel'] = None) -> np.ndarray:
    """
    Return, per sample, by how much it exceeds its most exceeded limit (0 when within all).

    The same ratios as :func:`verify` (whose :func:`excess` is the largest of these), per
    sample instead of their peak: where a plan goes over its limits.
    """
    arrays = _checked(trajectory, limits, robot)
    worst = np.zeros(arrays['t'].size)
    for _, data, upper, lower in _kind_values(arrays, limits, robot):
        np.maximum(worst, _ratios(data, upper, lower).max(axis=1) - 1.0, out=worst)
    if limits.feedrate is not None:
        np.maximum(worst, _speed(arrays['qd'], limits) / limits.feedrate - 1.0, out=worst)
    return worst
