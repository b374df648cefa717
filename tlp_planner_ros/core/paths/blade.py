"""
A 5-axis pass around a blade: the tool tip spirals along a twisted airfoil, two rotary axes.

Axes (x, y, z) are the tool tip in the workpiece frame [mm], (A, C) the tool's orientation
[rad], as in the paper's blade case (its orientation limits are on A and C). The section
is an ellipse of half-chord ``chord / 2`` and half-thickness ``thickness / 2``; one turn of
the parameter s goes once around it while z advances by ``pitch`` and the section twists
by ``twist`` per turn. C follows the section's normal (it turns fast at the leading and
trailing edges, where the section's radius of curvature is thickness^2 / (2 chord)), A leans
the tool with the span. Everything is a sum of complex exponentials in s, so every
derivative is exact.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .base import evaluation_points, Path, PathSamples
from .power import compiled_paths

TAU = 2.0 * np.pi


class BladePath(Path):
    """``turns`` turns around a twisted elliptic section; s in [0, turns]."""

    def __init__(self, turns: float, chord: float = 60.0, thickness: float = 8.0,
                 pitch: float = 0.5, twist: float = 0.002, lean: float = 0.3,
                 tilt: float = 0.15) -> None:
        """Blade section [mm], advance per turn [mm], twist per turn [rad], tool angles [rad]."""
        if not (turns > 0.0 and chord > thickness > 0.0 and pitch > 0.0):
            raise ValueError('blade: expected turns > 0, chord > thickness > 0, pitch > 0')
        self.turns = float(turns)
        self.a = 0.5 * float(chord)
        self.b = 0.5 * float(thickness)
        self.pitch = float(pitch)
        self.twist = float(twist)
        self.lean = float(lean)
        self.tilt = float(tilt)

    @property
    def dof(self) -> int:
        """Five axes: x, y, z, A, C."""
        return 5

    @property
    def domain(self) -> tuple[float, float]:
        """Return [0, turns]."""
        return 0.0, self.turns

    def evaluate(self, s: np.ndarray, native: Optional[bool] = None) -> PathSamples:
        """
        Return q, q', q'', q''' at ``s``.

        ``native``: by the compiled pass (``_path_native.blade``, the same terms) or in
        numpy; None: the compiled one when it is built, as :class:`.power.PowerForm`.
        """
        u = evaluation_points(s, self.domain)
        compiled = compiled_paths(native)
        if compiled is not None and u.ndim == 1:
            values = np.empty((4, u.size, 5))
            numbers = np.array([self.a, self.b, self.twist, self.pitch, self.lean, self.tilt,
                                self.turns])
            compiled.blade(numbers, np.ascontiguousarray(u, dtype=float), values)
            return PathSamples(s=u, q=values[0], dq=values[1], ddq=values[2], dddq=values[3])
        a, b, kappa = self.a, self.b, self.twist
        # x + i y = e^(i kappa u) (a cos 2 pi u + i b sin 2 pi u), two rotating phasors
        terms = ((0.5 * (a + b), kappa + TAU), (0.5 * (a - b), kappa - TAU))
        xy = [np.zeros(u.size, dtype=complex) for _ in range(4)]
        for amplitude, omega in terms:
            phasor = amplitude * np.exp(1j * omega * u)
            for order in range(4):
                xy[order] += phasor * (1j * omega) ** order
        phi = TAU * u
        normal = self._normal_angle(phi)
        columns = []
        for order in range(4):
            z = self.pitch * u if order == 0 else (
                np.full(u.size, self.pitch) if order == 1 else np.zeros(u.size))
            c = normal[order] * TAU ** order + (kappa * u if order == 0 else (
                np.full(u.size, kappa) if order == 1 else 0.0))
            tilt = self.tilt * TAU ** order * np.sin(phi + order * np.pi / 2.0)
            span = self.lean * u / self.turns if order == 0 else (
                np.full(u.size, self.lean / self.turns) if order == 1 else 0.0)
            columns.append(np.column_stack([xy[order].real, xy[order].imag, z,
                                            tilt + span, c]))
        return PathSamples(s=u, q=columns[0], dq=columns[1], ddq=columns[2], dddq=columns[3])

    def _normal_angle(self, phi: np.ndarray) -> tuple[np.ndarray, ...]:
        """Return the section normal's angle nu(phi) and its first three phi-derivatives."""
        a, b = self.a, self.b
        # nu = atan2(a sin phi, b cos phi), unwrapped: nu = phi + atan of a periodic part
        nu = np.arctan2(a * np.sin(phi), b * np.cos(phi))
        nu = nu + TAU * np.round((phi - nu) / TAU)
        d = b * b * np.cos(phi) ** 2 + a * a * np.sin(phi) ** 2
        d1 = (a * a - b * b) * np.sin(2.0 * phi)
        d2 = 2.0 * (a * a - b * b) * np.cos(2.0 * phi)
        n1 = a * b / d
        n2 = -a * b * d1 / (d * d)
        n3 = -a * b * (d2 / (d * d) - 2.0 * d1 * d1 / d ** 3)
        return nu, n1, n2, n3
