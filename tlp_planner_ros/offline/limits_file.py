"""
Limits and requests from plain data (YAML files, ROS parameters), validated with clear errors.

Two formats for limits are accepted:

* this package's own, per kind a scalar, a list (one per joint) or ``{upper, lower}``::

      limits: {velocity: [2.0, ...], acceleration: 10.0, jerk: {upper: 40, lower: -30},
               torque: 25.0, feedrate: 100.0}

  ``feedrate_axes`` (axis names or indices) limits the feedrate to some axes, the
  translational ones of a 5-axis machine: ``feedrate_axes: [x, y, z]``.

* MoveIt's ``joint_limits.yaml``, so an existing file can be reused::

      joint_limits:
        panda_joint1: {has_velocity_limits: true, max_velocity: 2.175,
                       has_acceleration_limits: true, max_acceleration: 15.0,
                       has_jerk_limits: true, max_jerk: 7500.0}

  MoveIt limits are symmetric; a joint whose ``has_*_limits`` is false (or missing) takes
  the fallback for that kind (the model's limit, or this package's format), and a kind with
  no limit on any joint stays unlimited.
"""

from __future__ import annotations

from typing import Any, Mapping, Optional, Sequence

import numpy as np

from ..core.limits import LIMIT_KINDS, Limits
from ..core.validation import axis_vector, JOINT

MOVEIT_KEYS = {
    'velocity': ('has_velocity_limits', 'max_velocity'),
    'acceleration': ('has_acceleration_limits', 'max_acceleration'),
    'jerk': ('has_jerk_limits', 'max_jerk'),
}


def _per_joint(field: str, value: Any, dof: int) -> np.ndarray:
    """Convert a scalar or a list of ``dof`` numbers to a float array."""
    return axis_vector(field, value, dof, scalar=True, unit=JOINT)


def _kind_bounds(field: str, value: Any, dof: int) -> tuple[np.ndarray, np.ndarray]:
    """(upper, lower) from a scalar, a list, or a mapping with 'upper' and 'lower'."""
    if isinstance(value, Mapping):
        unknown = set(value) - {'upper', 'lower'}
        if unknown:
            raise ValueError(f'{field}: unknown keys {sorted(unknown)}, expected upper, lower')
        if 'upper' not in value:
            raise ValueError(f'{field}: missing upper')
        upper = _per_joint(f'{field}.upper', value['upper'], dof)
        lower = (_per_joint(f'{field}.lower', value['lower'], dof) if 'lower' in value
                 else -upper)
        return upper, lower
    upper = _per_joint(field, value, dof)
    return upper, -upper


def limits_from_mapping(data: Optional[Mapping[str, Any]], joint_names: Sequence[str],
                        defaults: Optional[Limits] = None, field: str = 'limits') -> Limits:
    """
    Build :class:`Limits` from this package's format, MoveIt's, or both.

    ``defaults`` (for example the robot model's limits) fills what ``data`` leaves unset.
    """
    if data is not None and not isinstance(data, Mapping):
        raise ValueError(f'{field}: expected a mapping of limit kinds, got {data!r}')
    data = dict(data or {})
    dof = len(joint_names)
    known = set(LIMIT_KINDS) | {'feedrate', 'feedrate_axes', 'joint_limits'}
    unknown = set(data) - known
    if unknown:
        raise ValueError(f'{field}: unknown keys {sorted(unknown)}; expected any of '
                         f'{sorted(known)}')
    values: dict[str, Any] = {}
    for kind in LIMIT_KINDS:
        bounds = defaults.bounds(kind) if defaults is not None else None
        if kind in data and data[kind] is not None:
            bounds = _kind_bounds(f'{field}.{kind}', data[kind], dof)
        if bounds is not None:
            values[f'{kind}_upper'] = np.array(bounds[0])
            values[f'{kind}_lower'] = np.array(bounds[1])
    moveit = data.get('joint_limits')
    if moveit is not None:
        _apply_moveit(moveit, joint_names, values, f'{field}.joint_limits')
    feedrate = data.get('feedrate', defaults.feedrate if defaults is not None else None)
    axes = defaults.feedrate_axes if defaults is not None else ()
    if data.get('feedrate_axes') is not None:
        axes = feed_axes(f'{field}.feedrate_axes', data['feedrate_axes'], joint_names)
    return Limits(dof=dof, feedrate=feedrate, axis_names=tuple(joint_names),
                  feedrate_axes=axes, **values)


def feed_axes(field: str, value: Any, names: Sequence[str]) -> tuple[int, ...]:
    """Return the axis indices of a list of axis names or indices (ValueError naming one)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ValueError(f'{field}: expected a list of axis names or indices, got {value!r}')
    axes = []
    for entry in value:
        if isinstance(entry, str) and entry in names:
            axes.append(list(names).index(entry))
        elif isinstance(entry, int) and not isinstance(entry, bool) and 0 <= entry < len(names):
            axes.append(entry)
        else:
            raise ValueError(f'{field}: {entry!r} is not an axis (expected one of '
                             f'{list(names)} or an index below {len(names)})')
    return tuple(axes)


def _apply_moveit(moveit: Any, joint_names: Sequence[str], values: dict,
                  field: str) -> None:
    """Overwrite ``values`` with the limits given in MoveIt's joint_limits format."""
    if not isinstance(moveit, Mapping):
        raise ValueError(f'{field}: expected a mapping from joint name to its limits')
    extra = set(moveit) - set(joint_names)
    if extra:
        raise ValueError(f'{field}: joints {sorted(extra)} are not planned joints '
                         f'({", ".join(joint_names)})')
    for kind, (has_key, max_key) in MOVEIT_KEYS.items():
        upper = values.get(f'{kind}_upper')
        upper = np.full(len(joint_names), np.nan) if upper is None else upper.copy()
        lower = values.get(f'{kind}_lower')
        lower = -upper if lower is None else lower.copy()
        for index, name in enumerate(joint_names):
            entry = moveit.get(name) or {}
            if not isinstance(entry, Mapping):
                raise ValueError(f'{field}.{name}: expected a mapping of limits')
            if entry.get(has_key, False):
                if max_key not in entry:
                    raise ValueError(f'{field}.{name}: {has_key} is true but {max_key} is '
                                     'missing')
                try:
                    value = float(entry[max_key])
                except (TypeError, ValueError):
                    value = np.nan
                if not np.isfinite(value):
                    raise ValueError(f'{field}.{name}.{max_key}: expected a finite number, got '
                                     f'{entry[max_key]!r}')
                upper[index], lower[index] = value, -value
        if np.all(np.isnan(upper)):
            continue
        missing = np.flatnonzero(np.isnan(upper))
        if missing.size:
            raise ValueError(f'{field}: joint {joint_names[int(missing[0])]} has no {kind} '
                             'limit while others have one; give it one (or a default)')
        values[f'{kind}_upper'], values[f'{kind}_lower'] = upper, lower
