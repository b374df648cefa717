"""
A 3-axis raster pass over a free-form surface: lines along x, smooth U-turns, z = f(x, y).

The tool path of a finishing pass on a mould: parallel lines ``step`` apart, swept in
alternate directions (boustrophedon) and joined by U-turns, while z follows a height field.
In the x-y plane the path is a piecewise polynomial in the parameter s: a line is linear
with unit speed (|(x', y')| = 1, so s is arc length in x-y there), a U-turn is the degree-7
Hermite curve that leaves one line and joins the next with the same tangent and zero
q'' and q''' at both ends, so the path is C3 and its jerk is finite everywhere. The turn's
parameter length ``turn`` (in s) sets how round it is. z and its derivatives follow from
the height field's partial derivatives by the chain rule. The whole pass is a few numbers
per line: memory does not grow with the grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
from scipy.interpolate import PPoly

from .base import evaluation_points, Path, PathSamples
from .power import compiled_paths, stacked_derivatives
from .sampled import _hermite_matrix


@dataclass(frozen=True)
class Wave:
    """One term of a height field: amplitude sin(kx x + px) sin(ky y + py)."""

    amplitude: float
    kx: float
    ky: float
    px: float = 0.0
    py: float = 0.0


class HeightField:
    """
    z = sum of separable waves (:class:`Wave`): a smooth free-form surface.

    :meth:`partials` returns z and its partial derivatives up to third order, exactly: the
    n-th derivative of sin(k x + p) is k^n sin(k x + p + n pi / 2).
    """

    def __init__(self, waves: Sequence[Wave]) -> None:
        """Take the terms of the surface."""
        self.waves = tuple(waves)
        # one row per wave, as the compiled evaluation takes them (_path_native.surface)
        self.table = np.array([[w.amplitude, w.kx, w.ky, w.px, w.py] for w in self.waves],
                              dtype=float).reshape(-1, 5)

    def partials(self, x: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
        """Return z and its partials 'x', 'y', 'xx', 'xy', 'yy', 'xxx', 'xxy', 'xyy', 'yyy'."""
        keys = ('', 'x', 'y', 'xx', 'xy', 'yy', 'xxx', 'xxy', 'xyy', 'yyy')
        out = {key: np.zeros_like(x) for key in keys}
        for wave in self.waves:
            ax, cx = np.sin(wave.kx * x + wave.px), np.cos(wave.kx * x + wave.px)
            ay, cy = np.sin(wave.ky * y + wave.py), np.cos(wave.ky * y + wave.py)
            # sin, cos, -sin, -cos times k^n
            fx = (ax, wave.kx * cx, -wave.kx ** 2 * ax, -wave.kx ** 3 * cx)
            fy = (wave.amplitude * ay, wave.amplitude * wave.ky * cy,
                  -wave.amplitude * wave.ky ** 2 * ay, -wave.amplitude * wave.ky ** 3 * cy)
            for key in keys:
                out[key] += fx[key.count('x')] * fy[key.count('y')]
        return out


class RasterPath(Path):
    """
    A raster of ``lines`` lines of ``length`` along x, ``step`` apart in y, over ``surface``.

    The first line starts at (0, 0) going +x; line k lies at y = k ``step``. s spans
    [0, lines * length + (lines - 1) * turn]. :meth:`default_grid` puts ``turn_points``
    grid points on every turn and spreads the rest over the lines.
    """

    def __init__(self, lines: int, length: float, step: float, surface: HeightField,
                 turn: float = 0.0, turn_points: int = 12) -> None:
        """Build the x-y polynomial pieces; ``turn`` 0 means three times the step."""
        if int(lines) < 1 or not (length > 0.0 and step > 0.0):
            raise ValueError('raster: expected lines >= 1, length > 0 and step > 0')
        self.lines = int(lines)
        self.length = float(length)
        self.step = float(step)
        self.turn = float(turn) if turn > 0.0 else 3.0 * self.step
        self.turn_points = int(turn_points)
        self.surface = surface
        self._xy = self._pieces()

    def _pieces(self):
        """Return the x-y curve as a power form (lines linear, turns Hermite of degree 7)."""
        inverse = _hermite_matrix(7)
        breaks, coefficients = [0.0], []
        for k in range(self.lines):
            direction = 1.0 if k % 2 == 0 else -1.0
            x0 = 0.0 if direction > 0.0 else self.length
            y0 = k * self.step
            line = np.zeros((8, 2))  # monomials lowest first, on the piece's own t = s - s0
            line[0] = (x0, y0)
            line[1] = (direction, 0.0)
            coefficients.append(line)
            breaks.append(breaks[-1] + self.length)
            if k == self.lines - 1:
                break
            h = self.turn
            end = (x0 + direction * self.length, y0)
            # Hermite data on x = t / h in [0, 1]: q, h q', h^2 q'', h^3 q''' at both ends
            data = np.zeros((8, 2))
            data[0] = end
            data[1] = (direction * h, 0.0)
            data[4] = (end[0], y0 + self.step)
            data[5] = (-direction * h, 0.0)
            local = inverse @ data  # coefficients in x = t / h
            coefficients.append(local / (h ** np.arange(8))[:, None])
            breaks.append(breaks[-1] + h)
        c = np.stack(coefficients, axis=1)[::-1]  # PPoly: highest power first
        return stacked_derivatives(PPoly(c, np.asarray(breaks)))

    @property
    def dof(self) -> int:
        """Three axes: x, y, z."""
        return 3

    @property
    def domain(self) -> tuple[float, float]:
        """Return [0, total parameter length]."""
        return 0.0, float(self._xy.breaks[-1])

    def default_grid(self, points: int) -> np.ndarray:
        """
        Return about ``points`` grid points: ``turn_points`` on each turn, the rest on lines.

        On a line the spacing is 0.4 of the mean at its ends and 1.6 in its middle
        (s = L (x - 0.6 sin(2 pi x) / (2 pi))), where the tool brakes for a turn and where
        it cruises.
        """
        points = int(points)
        turns = self.lines - 1
        on_turns = min(self.turn_points, max(2, (points // 4) // max(turns, 1)))
        per_line = max(2, (points - turns * (on_turns - 1)) // self.lines)
        fraction = np.linspace(0.0, 1.0, per_line + 1)[:-1]
        graded = fraction - 0.6 * np.sin(2.0 * np.pi * fraction) / (2.0 * np.pi)
        pieces = []
        for index, (a, b) in enumerate(zip(self._xy.breaks[:-1], self._xy.breaks[1:])):
            if index % 2 == 0:
                pieces.append(a + (b - a) * graded)
            else:
                pieces.append(np.linspace(a, b, on_turns + 1)[:-1])
        return np.concatenate(pieces + [[self._xy.breaks[-1]]])

    def evaluate(self, s: np.ndarray, native: Optional[bool] = None) -> PathSamples:
        """
        Return q, q', q'', q''' at ``s``: x-y from the pieces, z by the chain rule.

        ``native``: z by the compiled pass (``_path_native.surface``: the same partials and
        chain rule, one pass per point) or in numpy; None: the compiled one when it is
        built, as :class:`.power.PowerForm` decides.
        """
        s = evaluation_points(s, self.domain)
        compiled = compiled_paths(native) if s.ndim == 1 else None
        xy = self._xy.stacked(s, native=compiled is not None)
        values = np.empty((4, s.size, 3))
        if compiled is not None:
            compiled.surface(self.surface.table, xy, values)
        else:
            values[:, :, :2] = xy
            values[:, :, 2] = self._height(xy)
        return PathSamples(s=s, q=values[0], dq=values[1], ddq=values[2], dddq=values[3])

    def _height(self, xy: np.ndarray) -> np.ndarray:
        """Return z and its first three derivatives (4, K) from x-y's (4, K, 2), in numpy."""
        (x, y), (x1, y1), (x2, y2), (x3, y3) = (part.T for part in xy)
        f = self.surface.partials(x, y)
        z = f['']
        z1 = f['x'] * x1 + f['y'] * y1
        z2 = (f['xx'] * x1 * x1 + 2.0 * f['xy'] * x1 * y1 + f['yy'] * y1 * y1
              + f['x'] * x2 + f['y'] * y2)
        z3 = (f['xxx'] * x1 ** 3 + 3.0 * f['xxy'] * x1 * x1 * y1
              + 3.0 * f['xyy'] * x1 * y1 * y1 + f['yyy'] * y1 ** 3
              + 3.0 * (f['xx'] * x1 * x2 + f['xy'] * (x2 * y1 + x1 * y2) + f['yy'] * y1 * y2)
              + f['x'] * x3 + f['y'] * y3)
        return np.stack([z, z1, z2, z3])
