"""
Path geometry on a grid: the one structure every constraint and algorithm reads.

A path is a map q(s) from a scalar path parameter s in [s_start, s_end] to the n axes of the
machine. Everything downstream (constraints, linear programs, time mapping, verification)
only ever needs q and its first three derivatives with respect to s on some grid, so a path
is anything that can produce a :class:`PathSamples` for a given grid.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

#: What a path takes as an array: a sequence of numbers, of rows, or an array.
ArrayLike = Union[Sequence[float], Sequence[Sequence[float]], np.ndarray]


@dataclass(frozen=True)
class PathSamples:
    """
    q(s) and its derivatives q', q'', q''' (with respect to s) at the grid points ``s``.

    Shapes: ``s`` is (N,), the others (N, n) for n axes. ``s`` is strictly increasing.
    """

    s: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    dddq: np.ndarray

    @property
    def dof(self) -> int:
        """Return the number of axes n."""
        return int(self.q.shape[1])

    @property
    def size(self) -> int:
        """Return the number of grid points N."""
        return int(self.s.shape[0])


def chain_rule(geometry: PathSamples, sd: np.ndarray, sdd: np.ndarray, sddd: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """
    Return q, q-dot, q-ddot, q-dddot from q(s) and its derivatives and s's time derivatives.

    qd = q' s-dot, qdd = q'' s-dot^2 + q' s-ddot,
    qddd = q''' s-dot^3 + 3 q'' s-dot s-ddot + q' s-dddot (the time factors formed per
    sample first, then one pass per term).
    """
    qd = geometry.dq * sd[:, None]
    qdd = geometry.ddq * (sd * sd)[:, None]
    qdd += geometry.dq * sdd[:, None]
    qddd = geometry.dddq * (sd * sd * sd)[:, None]
    qddd += geometry.ddq * (3.0 * sd * sdd)[:, None]
    qddd += geometry.dq * sddd[:, None]
    return geometry.q, qd, qdd, qddd


class Path(ABC):
    """A C3 path q(s), s in [s_start, s_end], that can be evaluated on any grid."""

    @property
    @abstractmethod
    def dof(self) -> int:
        """Return the number of axes n."""

    @property
    @abstractmethod
    def domain(self) -> tuple[float, float]:
        """Return the parameter interval (s_start, s_end), s_start < s_end."""

    @abstractmethod
    def evaluate(self, s: np.ndarray) -> PathSamples:
        """Return q, q', q'', q''' at the parameter values ``s`` (1-D, inside the domain)."""

    def motion(self, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray, sddd: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """
        Return q and its first three time derivatives (K, n) along a motion s(t).

        ``s`` (K,) inside the domain and its time derivatives ``sd``, ``sdd``, ``sddd`` (K,)
        at the same instants; the chain rule of :func:`chain_rule`. Paths with a faster way
        (compiled power forms) override it, to the same values.
        """
        return chain_rule(self.evaluate(s), sd, sdd, sddd)

    def default_grid(self, points: int) -> np.ndarray:
        """
        Return ``points`` grid points spread over the domain.

        The default is uniform in s; paths whose speed |q'| varies strongly may override it.
        """
        start, end = self.domain
        return np.linspace(start, end, int(points))


#: Relative slack accepted on the domain ends when evaluating (rounding of grids).
DOMAIN_SLACK = 1e-12


def evaluation_points(s: np.ndarray, domain: tuple[float, float]) -> np.ndarray:
    """Return points to evaluate a path at: 1-D, finite, in ``domain`` (overshoot clipped)."""
    s = np.asarray(s, dtype=float)
    if s.ndim != 1:
        raise ValueError(f's: expected a 1-D array of path parameters, got shape {s.shape}')
    bad = np.flatnonzero(~np.isfinite(s))
    if bad.size:
        raise ValueError(f's: point {int(bad[0])} is {s[bad[0]]}, expected a finite number')
    start, end = domain
    slack = DOMAIN_SLACK * max(1.0, abs(start), abs(end))
    outside = np.flatnonzero((s < start - slack) | (s > end + slack))
    if outside.size:
        raise ValueError(f's: point {int(outside[0])} is {s[outside[0]]}, outside the path '
                         f'domain [{start}, {end}]')
    return np.clip(s, start, end)


class Stretch(Path):
    """The stretch [start, end] of another path, in that path's own parameter s."""

    def __init__(self, path: Path, start: float, end: float) -> None:
        """View ``path`` on [start, end], a part of its domain."""
        low, high = path.domain
        if not (low <= start < end <= high):
            raise ValueError(f'stretch: expected {low} <= start < end <= {high}, got '
                             f'{start}, {end}')
        self.path = path
        self.start = float(start)
        self.end = float(end)

    @property
    def dof(self) -> int:
        """Return the number of axes n of the path."""
        return self.path.dof

    @property
    def domain(self) -> tuple[float, float]:
        """Return (start, end)."""
        return self.start, self.end

    def evaluate(self, s: np.ndarray) -> PathSamples:
        """Return the path's samples at ``s`` inside the stretch."""
        return self.path.evaluate(evaluation_points(s, self.domain))

    def motion(self, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray, sddd: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return q and its time derivatives along s(t), by the path's own way."""
        return self.path.motion(evaluation_points(s, self.domain), sd, sdd, sddd)


class AxisSubset(Path):
    """Some axes of another path (the translational axes of a 5-axis tool path, say)."""

    def __init__(self, path: Path, axes: Sequence[int]) -> None:
        """View the columns ``axes`` of ``path``."""
        self.path = path
        self.axes = np.asarray(axes, dtype=int)

    @property
    def dof(self) -> int:
        """Return the number of axes kept."""
        return int(self.axes.size)

    @property
    def domain(self) -> tuple[float, float]:
        """Return the path's domain."""
        return self.path.domain

    def evaluate(self, s: np.ndarray) -> PathSamples:
        """Return the kept columns of the path's samples at ``s``."""
        whole = self.path.evaluate(s)
        return PathSamples(whole.s, whole.q[:, self.axes], whole.dq[:, self.axes],
                           whole.ddq[:, self.axes], whole.dddq[:, self.axes])
