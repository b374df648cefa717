"""
A path's q and its first three derivatives as one piecewise polynomial, evaluated fast.

Splines and sampled paths become a :class:`PowerForm`; its evaluation at many sorted points
(the samples of a long motion) and the chain rule of the time mapping run compiled
(``_path_native.c``, optional, built by setup.py) or in numpy.
"""

from __future__ import annotations

import math
import os
from types import ModuleType
from typing import Callable, Optional

import numpy as np
from scipy.interpolate import BSpline, PPoly

from .base import chain_rule, PathSamples

try:  # the compiled evaluation (_path_native.c), built by setup.py when a C compiler is there
    from . import _path_native
except ImportError:  # pragma: no cover - depends on the build
    _path_native = None


#: Whether :meth:`PowerForm.evaluate` uses the compiled evaluation by default: when it is
#: built and the environment variable TLP_PATH_NATIVE is not '0' (to compare the two).
NATIVE_PATHS = _path_native is not None and os.environ.get('TLP_PATH_NATIVE', '1') != '0'


def compiled_paths(native: Optional[bool]) -> Optional[ModuleType]:
    """
    Return the compiled path evaluation (_path_native) to use, or None for numpy.

    ``native`` None: the compiled one when it is built (:data:`NATIVE_PATHS`); True: it, or
    RuntimeError when it is not built; False: None. Every path type with a compiled pass
    asks here (:class:`PowerForm`, the raster, the blade).
    """
    if native is None:
        return _path_native if NATIVE_PATHS else None
    if native and _path_native is None:
        raise RuntimeError('the compiled path evaluation (_path_native) is not built: '
                           'run scripts/setup.sh (it needs a C compiler)')
    return _path_native if native else None


def power_form(spline: BSpline) -> PowerForm:
    """Return q and its first three derivatives of a B-spline as one :class:`PowerForm`."""
    breaks = np.unique(spline.t)
    degree = int(spline.k)
    taylor = np.stack([spline(breaks[:-1], nu=order) / math.factorial(order)
                       for order in range(degree, -1, -1)])
    return stacked_derivatives(PPoly(taylor, breaks))


def stacked_derivatives(value: PPoly) -> PowerForm:
    """Return the columns of ``value`` and of its first three derivatives as a PowerForm."""
    blocks = [value.c]
    for order in (1, 2, 3):
        c = value.derivative(order).c
        blocks.append(np.concatenate([np.zeros((order,) + c.shape[1:]), c]))
    return PowerForm(value.x, np.concatenate(blocks, axis=2))


class PowerForm:
    """
    A path's q, q', q'', q''' as one piecewise polynomial in power form, 4 n columns wide.

    Evaluated at many sorted points (the 1 kHz samples of a long motion, tens per interval)
    of a path with many axes, the points are cut into blocks of at most ``BLOCK``
    consecutive points of one interval, and each block is one small matrix product of its
    points' powers with its interval's coefficients (a batched ``numpy.matmul``). For the
    40 000 samples of a 40 s motion along a 7-axis path, with the chain rule that follows
    in :func:`.timeline.sample`: 23.2 -> 19.8 ms on a 1000-interval sampled path (degree 7),
    17.4 -> 13.2 ms on a 50-waypoint spline. ``PPoly`` (its coefficient array is
    interval-minor, so its per-point Horner loop strides through memory) is used otherwise:
    for fewer than ``WIDE`` axes (the butterfly's 2: its products are too small to pay for
    themselves), fewer than ``DENSE`` points, or few points per interval (a planning grid).
    """

    BLOCK = 32
    WIDE = 4
    DENSE = 8192

    def __init__(self, breaks: np.ndarray, coefficients: np.ndarray) -> None:
        """Take the breaks (m + 1,) and coefficients in PPoly layout (order, m, 4 n)."""
        self.breaks = np.ascontiguousarray(breaks, dtype=float)
        self._polynomial = PPoly(coefficients, self.breaks)
        # for the blocks (wide paths only) and the compiled evaluation: interval-major
        # (m, order, 4 n), highest power first, so that an interval's coefficients are
        # contiguous
        self._by_interval = None
        if coefficients.shape[2] >= 4 * self.WIDE or _path_native is not None:
            self._by_interval = np.ascontiguousarray(np.transpose(coefficients, (1, 0, 2)),
                                                     dtype=float)

    def evaluate(self, s: np.ndarray, native: Optional[bool] = None) -> PathSamples:
        """
        Return the PathSamples at ``s`` (1-D; outside the breaks the end pieces extend).

        ``native``: evaluate with the compiled module (_path_native.c, any number of axes
        and points: 40 000 samples of a 7-axis path 13 -> 2 ms) or with numpy; None: the
        compiled one when built and TLP_PATH_NATIVE is not '0'.
        """
        s = np.ascontiguousarray(s, dtype=float)
        values = self.stacked(s, native)
        return PathSamples(s=s, q=values[0], dq=values[1], ddq=values[2], dddq=values[3])

    def stacked(self, s: np.ndarray, native: Optional[bool] = None) -> np.ndarray:
        """Return q, q', q'', q''' at ``s`` as one contiguous array (4, K, n), as evaluate."""
        s = np.ascontiguousarray(s, dtype=float)
        compiled = compiled_paths(native)
        if compiled is not None and s.ndim == 1:
            return self._compiled(compiled.evaluate, s)
        values = None
        if (self._by_interval is not None and s.size >= self.DENSE
                and self._by_interval.shape[2] >= 4 * self.WIDE):
            values = self._by_blocks(s)
        if values is None:
            values = self._polynomial(s)
            # one copy into (4, K, n), so that the chain rule works on contiguous arrays
            axes = self._polynomial.c.shape[2] // 4
            values = np.ascontiguousarray(values.reshape(s.size, 4, axes).transpose(1, 0, 2))
        return values

    def motion(self, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray, sddd: np.ndarray,
               native: Optional[bool] = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """
        Return q, q-dot, q-ddot, q-dddot (K, n) along the motion s(t) (see ``Path.motion``).

        Compiled (_path_native.c, the path's values and the chain rule in one pass: the
        39 509 samples of a 7-axis motion 7 -> 1.5 ms) or :func:`.core.paths.base.chain_rule` on
        :meth:`evaluate`; ``native`` as there.
        """
        s = np.ascontiguousarray(s, dtype=float)
        compiled = compiled_paths(native)
        if compiled is None or s.ndim != 1:
            return chain_rule(self.evaluate(s, native=compiled is not None), sd, sdd, sddd)
        values = self._compiled(compiled.motion, s, *(
            np.ascontiguousarray(rate, dtype=float) for rate in (sd, sdd, sddd)))
        return values[0], values[1], values[2], values[3]

    def _compiled(self, function: Callable, s: np.ndarray, *rates: np.ndarray) -> np.ndarray:
        """Return (4, K, n) from ``function`` of _path_native at ``s`` (and the s rates)."""
        intervals, order, width = self._by_interval.shape
        values = np.empty((4, s.size, width // 4))
        function(self.breaks, self._by_interval, intervals, order, width, s, *rates, values)
        return values

    def _by_blocks(self, s: np.ndarray) -> Optional[np.ndarray]:
        """Return the values (4, K, n) by blocks, or None if the points are too scattered."""
        intervals, order, _ = self._by_interval.shape
        interval = np.clip(np.searchsorted(self.breaks, s, side='right') - 1, 0,
                           intervals - 1)
        count = s.size
        # a block starts where the interval changes, and every BLOCK points within a run
        new = np.ones(count, dtype=bool)
        new[1:] = interval[1:] != interval[:-1]
        index = np.arange(count)
        into_run = index - np.maximum.accumulate(np.where(new, index, 0))
        starts = new | (into_run % self.BLOCK == 0)
        blocks = int(np.count_nonzero(starts))
        if blocks * self.BLOCK > 4 * count:
            return None
        slot = (np.cumsum(starts) - 1) * self.BLOCK + into_run % self.BLOCK
        padded = np.zeros(blocks * self.BLOCK)
        padded[slot] = s - self.breaks[interval]
        # powers highest first, column by column (numpy.vander accumulates across rows: 6x
        # slower here)
        powers = np.empty((order, padded.size))
        powers[-1] = 1.0
        for power in range(order - 2, -1, -1):
            np.multiply(powers[power + 1], padded, out=powers[power])
        powers = powers.T.reshape(blocks, self.BLOCK, order)
        products = powers @ self._by_interval[interval[starts]]
        # one gather; q, q', q'', q''' are views of (K, 4, n), each row contiguous
        return products.reshape(blocks * self.BLOCK, 4, -1).transpose(1, 0, 2)[:, slot]
