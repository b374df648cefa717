"""
Per-axis kinematic and dynamic limits, validated once, in the units of the axes.

Limits may be asymmetric: each kind has an upper and a lower bound per axis, and both are
kept exactly (the lower one is not replaced by minus the upper one).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Optional, Sequence, Union

import numpy as np

from .paths.base import AxisSubset, Path
from .validation import axis_vector

ArrayLike = Union[float, Sequence[float], np.ndarray]

#: The kinds of per-axis limit, in the order every message and table lists them.
LIMIT_KINDS = ('velocity', 'acceleration', 'jerk', 'torque')


def _axis_array(name: str, value: Optional[ArrayLike], dof: int) -> Optional[np.ndarray]:
    """Broadcast a scalar or per-axis sequence to a float array of shape (dof,)."""
    return None if value is None else axis_vector(name, value, dof, scalar=True)


@dataclass(frozen=True)
class Limits:
    """
    Upper and lower bounds per axis for each kind of limit; ``None`` means unlimited.

    Upper bounds must be positive and lower bounds negative (the machine must be able to
    move arbitrarily slowly, the paper's f > 0 assumption). ``feedrate`` bounds the norm of
    the velocity vector of the axes ``feedrate_axes`` (a tangential feedrate for machine
    tools; empty: every axis, as for a 3-axis machine; the translational axes of a 5-axis
    one, whose rotary axes have limits of their own).
    """

    dof: int
    velocity_upper: Optional[np.ndarray] = None
    velocity_lower: Optional[np.ndarray] = None
    acceleration_upper: Optional[np.ndarray] = None
    acceleration_lower: Optional[np.ndarray] = None
    jerk_upper: Optional[np.ndarray] = None
    jerk_lower: Optional[np.ndarray] = None
    torque_upper: Optional[np.ndarray] = None
    torque_lower: Optional[np.ndarray] = None
    feedrate: Optional[float] = None
    axis_names: tuple[str, ...] = field(default=())
    feedrate_axes: tuple[int, ...] = field(default=())

    def __post_init__(self) -> None:
        """Validate shapes and signs; raise ValueError naming the offending field and axis."""
        if int(self.dof) < 1:
            raise ValueError(f'dof: expected at least one axis, got {self.dof}')
        for kind in LIMIT_KINDS:
            upper = _axis_array(f'{kind}_upper', getattr(self, f'{kind}_upper'), self.dof)
            lower = _axis_array(f'{kind}_lower', getattr(self, f'{kind}_lower'), self.dof)
            if (upper is None) != (lower is None):
                raise ValueError(f'{kind} limits: give both an upper and a lower bound, or none')
            if upper is not None:
                bad = np.flatnonzero(upper <= 0.0)
                if bad.size:
                    raise ValueError(f'{kind}_upper: axis {self.axis_label(int(bad[0]))} is '
                                     f'{upper[bad[0]]}, expected a positive limit')
                bad = np.flatnonzero(lower >= 0.0)
                if bad.size:
                    raise ValueError(f'{kind}_lower: axis {self.axis_label(int(bad[0]))} is '
                                     f'{lower[bad[0]]}, expected a negative limit')
            object.__setattr__(self, f'{kind}_upper', upper)
            object.__setattr__(self, f'{kind}_lower', lower)
        if self.feedrate is not None:
            try:
                feedrate = float(self.feedrate)
            except (TypeError, ValueError):
                feedrate = np.nan
            if not np.isfinite(feedrate) or feedrate <= 0.0:
                raise ValueError('feedrate: expected a positive finite limit, got '
                                 f'{self.feedrate!r}')
            object.__setattr__(self, 'feedrate', feedrate)
        axes = tuple(int(axis) for axis in self.feedrate_axes)
        if any(not 0 <= axis < self.dof for axis in axes) or len(set(axes)) != len(axes):
            raise ValueError(f'feedrate_axes: expected distinct axes in 0..{self.dof - 1}, '
                             f'got {list(self.feedrate_axes)}')
        object.__setattr__(self, 'feedrate_axes', axes)
        if self.axis_names and len(self.axis_names) != self.dof:
            raise ValueError(f'axis_names: expected {self.dof} names, got {len(self.axis_names)}')
        object.__setattr__(self, 'axis_names', tuple(self.axis_names))

    @classmethod
    def symmetric(cls, dof: int, velocity: Optional[ArrayLike] = None,
                  acceleration: Optional[ArrayLike] = None, jerk: Optional[ArrayLike] = None,
                  torque: Optional[ArrayLike] = None, feedrate: Optional[float] = None,
                  axis_names: Sequence[str] = (), feedrate_axes: Sequence[int] = ()
                  ) -> 'Limits':
        """Build limits with lower bound = -upper bound for every kind given."""
        values = {}
        for kind, value in (('velocity', velocity), ('acceleration', acceleration),
                            ('jerk', jerk), ('torque', torque)):
            upper = _axis_array(kind, value, dof)
            values[f'{kind}_upper'] = upper
            values[f'{kind}_lower'] = None if upper is None else -upper
        return cls(dof=dof, feedrate=feedrate, axis_names=tuple(axis_names),
                   feedrate_axes=tuple(feedrate_axes), **values)

    def bounds(self, kind: str) -> Optional[tuple[np.ndarray, np.ndarray]]:
        """Return (upper, lower) arrays for ``kind`` in LIMIT_KINDS, or None when unlimited."""
        upper = getattr(self, f'{kind}_upper')
        return None if upper is None else (upper, getattr(self, f'{kind}_lower'))

    def scaled(self, velocity: float = 1.0, acceleration: float = 1.0, jerk: float = 1.0,
               torque: float = 1.0) -> 'Limits':
        """Return a copy with each kind scaled by a factor in (0, 1]; feedrate follows velocity."""
        changes = {}
        for kind, factor in (('velocity', velocity), ('acceleration', acceleration),
                             ('jerk', jerk), ('torque', torque)):
            factor = float(factor)
            if not (0.0 < factor <= 1.0):
                raise ValueError(f'{kind} scaling: expected a factor in (0, 1], got {factor}')
            bounds = self.bounds(kind)
            if bounds is not None:
                changes[f'{kind}_upper'] = bounds[0] * factor
                changes[f'{kind}_lower'] = bounds[1] * factor
        if self.feedrate is not None:
            changes['feedrate'] = self.feedrate * float(velocity)
        return replace(self, **changes)

    def feed(self, values: np.ndarray) -> np.ndarray:
        """Return the columns of ``values`` (..., n) whose norm the feedrate bounds."""
        return values[..., list(self.feedrate_axes)] if self.feedrate_axes else values

    def feed_path(self, path: Path) -> Path:
        """Return ``path`` reduced to the axes whose norm the feedrate bounds."""
        return AxisSubset(path, self.feedrate_axes) if self.feedrate_axes else path

    def feed_limits(self, kind: str) -> Optional[tuple[np.ndarray, np.ndarray]]:
        """Return (upper, lower) of ``kind`` on the feedrate's axes, or None when unlimited."""
        bounds = self.bounds(kind)
        return None if bounds is None else (self.feed(bounds[0]), self.feed(bounds[1]))

    def axis_label(self, axis: int) -> str:
        """Human-readable axis name for messages: the joint name when known, else its index."""
        if self.axis_names:
            return f'{axis} ({self.axis_names[axis]})'
        return str(axis)
