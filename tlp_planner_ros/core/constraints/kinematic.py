"""
Kinematic limits as rows (:mod:`.base`): axis velocity, feedrate, acceleration and jerk.

q-dot = q' s-dot, q-ddot = q'' a + q' b and q-dddot = s-dot (q''' a + 3 q'' b + q' c) (the
paper's (2)) make a velocity limit a bound on a (1b), an acceleration limit a second-order
row (1c) and a jerk limit a third-order row (1d), per axis and side.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .base import axis_names, Constraint, SecondOrderRows, side_labels, ThirdOrderRows
from ..limits import Limits
from ..paths.base import PathSamples


class AxisVelocityConstraint(Constraint):
    """Axial velocity lower_k <= q'_k s-dot <= upper_k, as a bound on a (1b)."""

    kind = 'velocity'

    def __init__(self, upper: np.ndarray, lower: np.ndarray) -> None:
        """Per-axis bounds, upper > 0 > lower."""
        self.upper = np.asarray(upper, dtype=float)
        self.lower = np.asarray(lower, dtype=float)

    def velocity_bound(self, path: PathSamples) -> np.ndarray:
        """Bound a by min_k (limit_k / q'_k)^2, with the limit of the sign of q'_k."""
        dq = path.dq
        limit = np.where(dq >= 0.0, self.upper, self.lower)
        with np.errstate(divide='ignore'):
            bound = np.where(dq != 0.0, (limit / np.where(dq != 0.0, dq, 1.0)) ** 2, np.inf)
        return bound.min(axis=1)


class FeedrateConstraint(Constraint):
    """Tangential feedrate |q'| s-dot <= V, as a bound on a (1b), over some or all axes."""

    kind = 'feedrate'

    def __init__(self, feedrate: float, axes: Sequence[int] = ()) -> None:
        """Maximum norm of the velocity vector of ``axes`` (empty: every axis)."""
        self.feedrate = float(feedrate)
        self.axes = list(axes)

    def velocity_bound(self, path: PathSamples) -> np.ndarray:
        """Bound a by V^2 / |q'|^2."""
        dq = path.dq[:, self.axes] if self.axes else path.dq
        speed2 = np.einsum('ij,ij->i', dq, dq)
        with np.errstate(divide='ignore'):
            return np.where(speed2 > 0.0, self.feedrate ** 2 / np.where(speed2 > 0, speed2, 1),
                            np.inf)


class AxisAccelerationConstraint(Constraint):
    """Axial acceleration lower <= q'' a + q' b <= upper (1c)."""

    kind = 'acceleration'

    def __init__(self, upper: np.ndarray, lower: np.ndarray,
                 names: Sequence[str] = ()) -> None:
        """Per-axis bounds, upper > 0 > lower."""
        self.upper = np.asarray(upper, dtype=float)
        self.lower = np.asarray(lower, dtype=float)
        self.names = list(names) or [str(i) for i in range(self.upper.size)]

    def second_order(self, path: PathSamples) -> SecondOrderRows:
        """Rows (q'', q', upper) and (-q'', -q', -lower)."""
        ones = np.ones((path.size, 1))
        return SecondOrderRows(
            n=np.hstack([path.ddq, -path.ddq]), m=np.hstack([path.dq, -path.dq]),
            g=ones * np.concatenate([self.upper, -self.lower]),
            labels=side_labels(self.kind, self.names), kind=self.kind)


class AxisJerkConstraint(Constraint):
    """Axial jerk lower <= s-dot (q''' a + 3 q'' b + q' c) <= upper (1d)."""

    kind = 'jerk'

    def __init__(self, upper: np.ndarray, lower: np.ndarray,
                 names: Sequence[str] = ()) -> None:
        """Per-axis bounds, upper > 0 > lower."""
        self.upper = np.asarray(upper, dtype=float)
        self.lower = np.asarray(lower, dtype=float)
        self.names = list(names) or [str(i) for i in range(self.upper.size)]

    def third_order(self, path: PathSamples) -> ThirdOrderRows:
        """Rows (q''', 3 q'', q', upper) and their negatives with -lower."""
        ones = np.ones((path.size, 1))
        return ThirdOrderRows(
            r=np.hstack([path.dddq, -path.dddq]), s=np.hstack([3.0 * path.ddq, -3.0 * path.ddq]),
            t=np.hstack([path.dq, -path.dq]),
            f=ones * np.concatenate([self.upper, -self.lower]),
            labels=side_labels(self.kind, self.names), kind=self.kind)


def kinematic_constraints(limits: Limits) -> list[Constraint]:
    """Return the constraints for every kinematic limit set in ``limits`` (torque is separate)."""
    names = axis_names(limits)
    constraints: list[Constraint] = []
    if limits.bounds('velocity') is not None:
        constraints.append(AxisVelocityConstraint(*limits.bounds('velocity')))
    if limits.feedrate is not None:
        constraints.append(FeedrateConstraint(limits.feedrate, limits.feedrate_axes))
    if limits.bounds('acceleration') is not None:
        constraints.append(AxisAccelerationConstraint(*limits.bounds('acceleration'), names))
    if limits.bounds('jerk') is not None:
        constraints.append(AxisJerkConstraint(*limits.bounds('jerk'), names))
    return constraints
