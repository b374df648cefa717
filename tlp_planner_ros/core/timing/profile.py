"""
The planned profile a(s) = s-dot^2 and its exact time mapping s(t).

On each grid interval the programs leave s-ddot = b(s) affine in s, b = b_i + c_i x with
x = s - s_i. Then x(t) obeys the linear ODE x'' = b_i + c_i x with x(0) = 0 and
x'(0) = sqrt(a_i), whose solution is closed form:

    x(t) = b_i t^2 C(c_i t^2) + sqrt(a_i) t S(c_i t^2)

with the entire functions S(z) = sinh(sqrt z) / sqrt z and C(z) = (cosh(sqrt z) - 1) / z
(their trigonometric forms for z < 0, series near 0). Time on each interval is the root of
x(tau) = h_i (Newton's method, safeguarded by bisection); positions, velocities,
accelerations and jerks at any time follow in closed form, so sampling at the interpolation
rate is exact up to floating point and no numerical integration of 1 / sqrt(a) is needed.

The first and last intervals follow the end-interval model of :mod:`.lp` instead
(:class:`EndClock`): s-ddot is affine in a clock tau in [0, 1] along which
x = h (mu tau + beta tau^2 + gamma tau^3), the shape of the fastest constant-jerk motion
from the end's state. At rest (mu = beta = 0) this is x = j t^3 / 6; for a fast end
(mu -> 1) the affine b(x) of the regular intervals. Its time, the integral of
h u'(tau) / sqrt(a(tau)) over the clock, is found by Gauss-Legendre quadrature on panels
graded towards the end point, where a slow end's a(tau) changes fastest.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

REGULAR = 0
#: the first interval, on the end-interval model of the start (:class:`EndClock`)
START = 1
#: the last interval, on the end-interval model of the goal (mirrored)
GOAL = 2
REST_START = START
REST_GOAL = GOAL


# an interval whose quadratic a(x) ends below -this (relative to the largest a) crosses zero
# inside; closer to zero it ends at rest (a goal reached at zero speed while braking)
_CROSSING = 1e-9


# quadrature of an end interval's time: panels [2^-(k+1), 2^-k] down to 2^-_PANELS, then
# [0, 2^-_PANELS], each with _GAUSS_POINTS Gauss-Legendre nodes (a start at 1e-12 of its
# speed changes a(tau) over a clock span of about 1e-6)
_PANELS = 48
_GAUSS_POINTS = 8
_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(_GAUSS_POINTS)


class ProfileStops(ValueError):
    """The profile comes to rest inside the path: it cannot be timed (infeasible, not input)."""


@dataclass(frozen=True)
class EndClock:
    """
    The shape of an end interval: x = h u(tau), s-ddot affine in tau, tau in [0, 1].

    u(tau) = mu tau + beta tau^2 + gamma tau^3 with mu + beta + gamma = 1 is the distance
    covered, as a fraction of the interval, by the constant-jerk motion from an end with
    speed v and acceleration b_e at its largest s-dddot J, x = v t + b_e t^2 / 2 +
    J t^3 / 6, at t = tau T (T its time over the interval): mu = v T / h,
    beta = b_e T^2 / (2 h), gamma = J T^3 / (6 h) (:meth:`fastest`). The programs keep
    the shape and choose the acceleration at the far end b_f: s-ddot = b_e + (b_f - b_e) tau,
    which makes a = s-dot^2 linear in the variables (a' = 2 b: a(tau) = a_e +
    2 h (b_e u + (b_f - b_e) W(tau)), W = integral of sigma u'(sigma)) and gives
    c = db/ds = (b_f - b_e) / (h u'(tau)). At rest (v = b_e = 0) it is the constant-jerk
    model from rest, x = j t^3 / 6 for every j (:data:`REST_CLOCK`); for a fast end
    (mu -> 1) the affine b(x) of the regular intervals (:data:`REGULAR_CLOCK`). Between
    the two it moves continuously with the end's state, so the plan does too (the regular
    model from a slow end takes log(v_far / v) / sqrt(c) to leave it: unbounded as v -> 0).
    At the goal the same holds mirrored (time and the path parameter reversed).
    """

    mu: float
    beta: float
    gamma: float

    @classmethod
    def fastest(cls, speed: float, acceleration: float, jerk: float, h: float
                ) -> tuple['EndClock', Optional[float]]:
        """
        Return the shape of the fastest motion over ``h`` from an end, and its time.

        ``speed`` (s-dot >= 0) and ``acceleration`` (s-ddot, mirrored at the goal) are the
        end's, ``jerk`` the largest s-dddot its limits allow there (inf where none bounds
        it). The time is None where it is not known: a moving end without an upper jerk
        bound, or one that cannot cover ``h`` at that jerk (it stops first); those keep the
        regular interval's shape (time h / v at a speed v > 0, for the jerk bounds).
        """
        if speed == 0.0 and acceleration == 0.0:
            duration = (6.0 * h / jerk) ** (1.0 / 3.0) if 0.0 < jerk < np.inf else None
            return REST_CLOCK, duration
        duration = _reach_time(speed, acceleration, jerk, h) if np.isfinite(jerk) else None
        if duration is None:
            return REGULAR_CLOCK, (h / speed if speed > 0.0 else None)
        mu = speed * duration / h
        beta = acceleration * duration * duration / (2.0 * h)
        gamma = jerk * duration ** 3 / (6.0 * h)
        total = mu + beta + gamma  # 1 up to rounding
        return cls(mu / total, beta / total, gamma / total), duration

    @property
    def regular(self) -> bool:
        """Return True for the regular interval's shape (b affine in x)."""
        return self.mu == 1.0 and self.beta == 0.0 and self.gamma == 0.0

    @property
    def rest(self) -> bool:
        """Say whether this is the shape of an end at rest, x = j t^3 / 6."""
        return self.mu == 0.0 and self.beta == 0.0

    @property
    def weight(self) -> float:
        """W(1): a_f = a_e + 2 h (b_e (1 - W(1)) + b_f W(1)) (1/2 regular, 3/4 at rest)."""
        return float(self.work(np.array(1.0)))

    @property
    def far_rate(self) -> float:
        """u'(1): c = (b_f - b_e) / (h u'(1)) at the far end (1 regular, 3 at rest)."""
        return float(self.rate(np.array(1.0)))

    def position(self, tau: np.ndarray) -> np.ndarray:
        """u(tau), the fraction of the interval covered."""
        return tau * (self.mu + tau * (self.beta + tau * self.gamma))

    def rate(self, tau: np.ndarray) -> np.ndarray:
        """u'(tau)."""
        return self.mu + tau * (2.0 * self.beta + tau * 3.0 * self.gamma)

    def work(self, tau: np.ndarray) -> np.ndarray:
        """W(tau) = integral of sigma u'(sigma) over [0, tau]."""
        return tau * tau * (0.5 * self.mu
                            + tau * (2.0 * self.beta / 3.0 + tau * 0.75 * self.gamma))

    def clock(self, fraction: np.ndarray) -> np.ndarray:
        """Return tau where u(tau) = ``fraction`` of the interval (u increases on [0, 1])."""
        fraction = np.clip(np.asarray(fraction, dtype=float), 0.0, 1.0)
        if self.regular:
            return fraction.copy()
        if self.mu == 0.0 and self.beta == 0.0:
            return fraction ** (1.0 / 3.0)
        low, high = np.zeros_like(fraction), np.ones_like(fraction)
        # from above (u >= each of its terms): Newton then converges monotonically where u
        # is convex (beta, gamma >= 0)
        tau = np.ones_like(fraction)
        with np.errstate(divide='ignore', invalid='ignore'):
            for term, power in ((self.mu, 1.0), (self.beta, 0.5), (self.gamma, 1.0 / 3.0)):
                if term > 0.0:
                    tau = np.minimum(tau, (fraction / term) ** power)
        for _ in range(200):
            error = self.position(tau) - fraction
            done = np.abs(error) <= 4e-16 * fraction  # u's own rounding
            if np.all(done):
                return tau
            low = np.where(error < 0.0, tau, low)
            high = np.where(error > 0.0, tau, high)
            with np.errstate(divide='ignore', invalid='ignore'):
                step = tau - error / self.rate(tau)
            bisect = ~np.isfinite(step) | (step <= low) | (step >= high)
            tau = np.where(done, tau, np.where(bisect, 0.5 * (low + high), step))
        return tau


#: the shape of an end at rest: x = j t^3 / 6 (a = a_f tau^4, b = b_f tau)
REST_CLOCK = EndClock(0.0, 0.0, 1.0)
#: the shape of the regular intervals: b affine in x = h tau
REGULAR_CLOCK = EndClock(1.0, 0.0, 0.0)


def _reach_time(speed: float, acceleration: float, jerk: float, h: float) -> Optional[float]:
    """
    Return T with v T + b T^2 / 2 + J T^3 / 6 = h, s-dot positive until then, or None.

    None when the motion at constant jerk J stops (s-dot reaches zero) before covering h.
    """
    v, b, j = float(speed), float(acceleration), float(jerk)

    def distance(t: float) -> float:
        return t * (v + t * (0.5 * b + t * j / 6.0))

    def velocity(t: float) -> float:
        return v + t * (b + 0.5 * t * j)

    # the first time s-dot reaches zero (inf when it never does)
    roots = np.roots([0.5 * j, b, v]) if j != 0.0 else (np.array([-v / b]) if b else [])
    roots = [float(r.real) for r in np.atleast_1d(roots)
             if abs(r.imag) <= 1e-12 * max(abs(r), 1e-300) and r.real > 0.0]
    stop = min(roots) if roots else np.inf
    if np.isfinite(stop):
        if distance(stop) < h:
            return None
        high = stop
    else:
        high = h / max(v, 1e-300) if v > 0.0 else 1.0
        high = min(high, (6.0 * h / j) ** (1.0 / 3.0) if j > 0.0 else high)
        high = min(high, np.sqrt(2.0 * h / b) if b > 0.0 else high)
        while distance(high) < h:
            high *= 2.0
    low = 0.0
    t = high
    for _ in range(200):
        error = distance(t) - h
        if error > 0.0:
            high = t
        else:
            low = t
        rate = velocity(t)
        step = t - error / rate if rate > 0.0 else 0.5 * (low + high)
        if not low < step < high:
            step = 0.5 * (low + high)
        if abs(step - t) <= 1e-15 * t:
            return step
        t = step
    return t


@dataclass(frozen=True)
class _EndMotion:
    """
    An end interval's motion along its clock, in the end's own direction (mirrored at goal).

    ``a_end``, ``b_end``: a and s-ddot at the end; ``b_far``: s-ddot at the far end, from
    the interval's own a at both ends (so that s-dot is continuous at the far grid point).
    """

    clock: EndClock
    h: float
    a_end: float
    b_end: float
    b_far: float

    @classmethod
    def between(cls, clock: EndClock, h: float, a_end: float, b_end: float,
                a_far: float) -> '_EndMotion':
        """Return the motion from the end's (a, b) to the far end's a."""
        weight = clock.weight
        b_far = (a_far - a_end - 2.0 * h * (1.0 - weight) * b_end) / (2.0 * h * weight)
        return cls(clock, h, a_end, b_end, b_far)

    def _coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """
        a(tau) / tau^(2p) and u'(tau) / tau^p as polynomials (highest power first).

        p is the order of u' at tau = 0 (0 moving, 1 at zero speed with s-ddot > 0, 2 at
        rest), where a has the order 2 p: their ratio h u' / sqrt(a) stays finite there.
        """
        clock, h, b, rise = self.clock, self.h, self.b_end, self.b_far - self.b_end
        a = np.array([2.0 * h * rise * 0.75 * clock.gamma,
                      2.0 * h * (b * clock.gamma + rise * 2.0 * clock.beta / 3.0),
                      2.0 * h * (b * clock.beta + rise * 0.5 * clock.mu),
                      2.0 * h * b * clock.mu, self.a_end])
        rate = np.array([3.0 * clock.gamma, 2.0 * clock.beta, clock.mu])
        order = 0 if clock.mu > 0.0 else (1 if clock.beta > 0.0 else 2)
        return a[:a.size - 2 * order], rate[:rate.size - order]

    def speed_squared(self, tau: np.ndarray) -> np.ndarray:
        """a(tau) = s-dot^2 at clock ``tau``."""
        clock = self.clock
        return (self.a_end + 2.0 * self.h * (self.b_end * clock.position(tau)
                                             + (self.b_far - self.b_end) * clock.work(tau)))

    def time_rate(self, tau: np.ndarray) -> np.ndarray:
        """Return dt / dtau = h u'(tau) / sqrt(a(tau)), finite at tau = 0 (_coefficients)."""
        a, rate = self._coefficients()
        with np.errstate(divide='ignore', invalid='ignore'):
            return self.h * np.polyval(rate, tau) / np.sqrt(np.maximum(np.polyval(a, tau),
                                                                       0.0))

    def _panels(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the panel breakpoints in tau and the time at each."""
        edges = np.concatenate([[0.0], 2.0 ** -np.arange(_PANELS, -1, -1.0)])
        half = 0.5 * np.diff(edges)
        nodes = (0.5 * (edges[:-1] + edges[1:]))[:, None] + half[:, None] * _GAUSS_NODES
        times = half * (self.time_rate(nodes) @ _GAUSS_WEIGHTS)
        return edges, np.concatenate([[0.0], np.cumsum(times)])

    def duration(self) -> float:
        """Time to cross the interval [s]."""
        return float(self._panels()[1][-1])

    def clock_at(self, t: np.ndarray) -> np.ndarray:
        """Return tau reached at times ``t`` from the end (Newton, safeguarded by bisection)."""
        edges, times = self._panels()
        t = np.clip(np.asarray(t, dtype=float), 0.0, times[-1])
        panel = np.clip(np.searchsorted(times, t, side='right') - 1, 0, edges.size - 2)
        low, high = edges[panel], edges[panel + 1]
        start, offset = low.copy(), times[panel]

        def elapsed(tau: np.ndarray) -> np.ndarray:
            half = 0.5 * (tau - start)
            nodes = (start + half)[:, None] + half[:, None] * _GAUSS_NODES
            return offset + half * (self.time_rate(nodes) @ _GAUSS_WEIGHTS)

        rate0 = self.time_rate(low)
        tau = np.clip(low + (t - offset) / np.where(rate0 > 0.0, rate0, np.inf), low, high)
        for _ in range(100):
            error = elapsed(tau) - t
            low = np.where(error < 0.0, tau, low)
            high = np.where(error > 0.0, tau, high)
            with np.errstate(divide='ignore', invalid='ignore'):
                step = tau - error / self.time_rate(tau)
            bisect = ~np.isfinite(step) | (step < low) | (step > high)
            step = np.where(bisect, 0.5 * (low + high), step)
            done = np.abs(step - tau) <= 1e-15 * np.maximum(tau, 1e-300)
            tau = step
            if np.all(done):
                break
        return tau

    def state(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Distance from the end, s-dot, s-ddot and s-dddot at times ``t`` from the end."""
        tau = self.clock_at(t)
        rise = self.b_far - self.b_end
        return (self.h * self.clock.position(tau),
                np.sqrt(np.maximum(self.speed_squared(tau), 0.0)),
                self.b_end + rise * tau, rise / self.time_rate(tau))

    def dips(self) -> bool:
        """
        Return True if s-dot reaches zero inside the interval.

        a' = 2 h b u' and u' > 0 inside, so a has an inner minimum only where s-ddot turns
        from negative to positive.
        """
        if not self.b_end < 0.0 < self.b_far:
            return False
        turn = -self.b_end / (self.b_far - self.b_end)
        return float(self.speed_squared(np.array(turn))) <= 0.0


def _stumpff(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return S(z), C(z) and cosh(sqrt z) (cos for z < 0), accurate near z = 0.

    The series where |z| < 1e-3, sinh and cosh only where z is larger, sin and cos only
    where it is below -1e-3 (each sample needs one of the three). The closed forms go
    through the half angle, C = 2 sinh^2(r / 2) / r^2 (2 sin^2(r / 2) / r^2), which does not
    cancel as (cosh r - 1) / r^2 does just above the switch (3e-13 relative there).
    """
    z = np.asarray(z, dtype=float)
    big_s = 1.0 + z / 6.0 * (1.0 + z / 20.0 * (1.0 + z / 42.0))
    big_c = 0.5 + z / 24.0 * (1.0 + z / 30.0 * (1.0 + z / 56.0))
    cosh = 1.0 + z / 2.0 * (1.0 + z / 12.0 * (1.0 + z / 30.0))
    for index, hyperbolic in ((np.flatnonzero(z >= 1e-3), True),
                              (np.flatnonzero(z <= -1e-3), False)):
        if index.size == 0:
            continue
        magnitude = np.abs(z[index])
        root = np.sqrt(magnitude)
        with np.errstate(over='ignore', invalid='ignore'):
            if hyperbolic:
                half_odd, half_even = np.sinh(0.5 * root), np.cosh(0.5 * root)
            else:
                half_odd, half_even = np.sin(0.5 * root), np.cos(0.5 * root)
            square = 2.0 * half_odd * half_odd  # cosh r - 1 (1 - cos r)
            big_c[index] = square / magnitude
            big_s[index] = 2.0 * half_odd * half_even / root
            cosh[index] = 1.0 + square if hyperbolic else 1.0 - square
    return big_s, big_c, cosh


def _regular_state(t: np.ndarray, v0: np.ndarray, b: np.ndarray, c: np.ndarray):
    """x, x', x'', x''' at local time t for x'' = b + c x, x(0) = 0, x'(0) = v0."""
    big_s, big_c, ch = _stumpff(c * t * t)
    x = b * t * t * big_c + v0 * t * big_s
    xd = b * t * big_s + v0 * ch
    xdd = b * ch + v0 * c * t * big_s
    return x, xd, xdd, c * xd


@dataclass
class Profile:
    """
    Piecewise profile on a grid, with kind REGULAR, START or GOAL per interval.

    ``a`` (N+1,) is s-dot^2 at the grid points; on interval i, ``b`` (N,) is s-ddot at its
    start and ``c`` (N,) its constant slope db/ds (on an end interval the mean slope,
    (b_(i+1) - b_i) / h_i). ``order`` is 2 (b piecewise constant, c = 0) or 3. ``ends``
    holds the :class:`EndClock` of the first and last intervals, whose kind is START and
    GOAL unless their clock is the regular one.
    """

    s: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    kind: np.ndarray
    order: int
    ends: tuple[EndClock, EndClock] = (REGULAR_CLOCK, REGULAR_CLOCK)

    @classmethod
    def third_order(cls, s: np.ndarray, a: np.ndarray, b: np.ndarray,
                    ends: Optional[tuple[EndClock, EndClock]] = None) -> 'Profile':
        """
        Profile from node values a_i, b_i of a third-order program.

        ``ends`` are the clocks of the programs' end intervals (:func:`.lp.end_models`);
        None: the rest model at an end at rest (a = b = 0), the regular one elsewhere. An
        end at rest always takes the rest model (the only one that leaves it).
        """
        a = np.maximum(np.asarray(a, dtype=float), 0.0)
        b = np.asarray(b, dtype=float)
        h = np.diff(s)
        clocks = list(ends) if ends is not None else [REGULAR_CLOCK, REGULAR_CLOCK]
        for index, node in ((0, 0), (1, -1)):
            if a[node] == 0.0 and b[node] == 0.0:
                clocks[index] = REST_CLOCK
        kind = np.full(h.size, REGULAR, dtype=np.int8)
        if not clocks[0].regular:
            kind[0] = START
        if not clocks[1].regular:
            kind[-1] = GOAL
        return cls(s=np.asarray(s, dtype=float), a=a, b=b[:-1].copy(), c=np.diff(b) / h,
                   kind=kind, order=3, ends=(clocks[0], clocks[1]))

    @classmethod
    def second_order(cls, s: np.ndarray, a: np.ndarray, b: np.ndarray) -> 'Profile':
        """Profile from node values a_i and interval values b_i of a second-order program."""
        a = np.maximum(np.asarray(a, dtype=float), 0.0)
        b = np.asarray(b, dtype=float)
        # make the interval accelerations consistent with the clipped a
        b = np.diff(a) / (2.0 * np.diff(s))
        return cls(s=np.asarray(s, dtype=float), a=a, b=b, c=np.zeros_like(b),
                   kind=np.full(b.size, REGULAR, dtype=np.int8), order=2)

    def time_scaled(self, factor: float) -> 'Profile':
        """Return the profile of the same path ``sqrt(factor)`` times faster (a, b, c times it)."""
        return Profile(s=self.s, a=self.a * factor, b=self.b * factor, c=self.c * factor,
                       kind=self.kind.copy(), order=self.order, ends=self.ends)

    @property
    def h(self) -> np.ndarray:
        """Interval lengths."""
        return np.diff(self.s)

    def _end_motion(self, side: int) -> _EndMotion:
        """Return the motion of the first (``side`` 0) or last (1) interval from its end."""
        h = self.h
        if side == 0:
            b_end = self.b[0]
            return _EndMotion.between(self.ends[0], float(h[0]), float(self.a[0]),
                                      float(b_end), float(self.a[1]))
        last = h.size - 1
        # the rest model is that of an end at rest: s-ddot = 0 there, exactly
        b_goal = 0.0 if self.ends[1] == REST_CLOCK else self.b[last] + self.c[last] * h[last]
        return _EndMotion.between(self.ends[1], float(h[last]), float(self.a[-1]),
                                  float(-b_goal), float(self.a[-2]))

    def b_end(self) -> np.ndarray:
        """s-ddot at the end of each interval."""
        b_end = self.b + self.c * self.h
        if self.kind[0] == START:
            b_end[0] = self._end_motion(0).b_far
        return b_end

    def rest_interval(self) -> Optional[tuple[int, str]]:
        """
        Return (interval, reason) for the first interval the profile cannot traverse, or None.

        The profile stops there: s-dot is zero at both ends, dips to zero between grid
        points, or an end interval has zero speed at its far end. The motion would take
        forever; the planner reports it as infeasible.
        """
        a0 = self.a[:-1]
        regular = self.kind == REGULAR
        stopped = regular & (np.sqrt(a0) + np.sqrt(self.a[1:]) <= 0.0)
        with np.errstate(divide='ignore', invalid='ignore'):
            vertex = np.where(self.c > 0.0, -self.b / self.c, -1.0)
            lowest = a0 - self.b ** 2 / np.where(self.c > 0.0, self.c, 1.0)
        dips = regular & ~stopped & (vertex > 0.0) & (vertex < self.h) & (lowest <= 0.0)
        # a(x) = a_i + 2 b x + c x^2 below zero at the interval's end: it crossed zero inside
        # (a negative end value clipped to 0 by third_order, b and c left as they were)
        end = a0 + self.h * (2.0 * self.b + self.c * self.h)
        dips |= regular & ~stopped & (end < -_CROSSING * max(float(np.max(self.a)), 1e-300))
        far = np.where(self.kind == START, self.a[1:], a0)
        rest = ~regular & (far <= 0.0)
        for side, index in ((0, 0), (1, self.h.size - 1)):
            if self.kind[index] != REGULAR and not rest[index]:
                motion = self._end_motion(side)
                dips[index] = motion.dips()
        for mask, reason in ((stopped, 'is at rest at both ends'),
                             (dips, 's-dot reaches zero between its grid points'),
                             (rest, 'has zero speed at its far end')):
            if np.any(mask):
                return int(np.flatnonzero(mask)[0]), reason
        return None

    def interval_durations(self) -> np.ndarray:
        """
        Time to traverse each interval [s].

        Raises ProfileStops when the profile stops (see :meth:`rest_interval`).
        """
        stop = self.rest_interval()
        if stop is not None:
            bad, reason = stop
            raise ProfileStops(f'profile stops on interval {bad} (s = {self.s[bad]:.6g} .. '
                               f'{self.s[bad + 1]:.6g}): it {reason}')
        h = self.h
        a0 = self.a[:-1]
        v0 = np.sqrt(a0)
        tau = np.empty(h.size)
        regular = self.kind == REGULAR
        denominator = v0 + np.sqrt(self.a[1:])
        guess = np.where(regular, 2.0 * h / np.where(denominator > 0, denominator, 1.0), 0.0)
        tau[regular] = _solve_interval_time(h[regular], v0[regular], self.b[regular],
                                            self.c[regular], guess[regular],
                                            np.flatnonzero(regular), self.s,
                                            self.a[1:][regular] == 0.0)
        if self.kind[0] == START:
            tau[0] = self._end_motion(0).duration()
        if self.kind[-1] == GOAL:
            tau[-1] = self._end_motion(1).duration()
        return tau

    def node_times(self) -> np.ndarray:
        """Time at each grid point, starting at 0."""
        return np.concatenate([[0.0], np.cumsum(self.interval_durations())])

    def duration(self) -> float:
        """Time to traverse the whole profile [s]."""
        return float(np.sum(self.interval_durations()))

    def state(self, t: np.ndarray, node_times: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """s, s-dot, s-ddot, s-dddot at times ``t`` (clipped to [0, duration])."""
        times = self.node_times() if node_times is None else node_times
        t = np.clip(np.asarray(t, dtype=float), 0.0, times[-1])
        index = np.clip(np.searchsorted(times, t, side='right') - 1, 0, self.h.size - 1)
        local = t - times[index]
        kind = self.kind[index]
        x, xd, xdd, xddd = _regular_state(local, np.sqrt(self.a[index]), self.b[index],
                                          self.c[index])
        if np.any(kind == START):
            mask = kind == START
            x[mask], xd[mask], xdd[mask], xddd[mask] = self._end_motion(0).state(local[mask])
        if np.any(kind == GOAL):
            mask = kind == GOAL
            last = self.h.size - 1
            remaining = np.maximum(times[last + 1] - t[mask], 0.0)
            distance, speed, acceleration, jerk = self._end_motion(1).state(remaining)
            x[mask] = self.h[last] - distance
            xd[mask], xdd[mask], xddd[mask] = speed, -acceleration, jerk
        s = np.minimum(self.s[index] + np.clip(x, 0.0, None), self.s[index + 1])
        return s, np.maximum(xd, 0.0), xdd, xddd


def _solve_interval_time(h: np.ndarray, v0: np.ndarray, b: np.ndarray, c: np.ndarray,
                         guess: np.ndarray, indices: np.ndarray, grid: np.ndarray,
                         touching: Optional[np.ndarray] = None) -> np.ndarray:
    """
    Solve x(tau) = h on every interval at once: bracket, then safeguarded Newton.

    ``touching`` marks intervals that end at zero speed while braking (a goal at s-dot = 0
    with s-ddot < 0): x only touches h there, at its turning point, a double root that
    x(tau) = h resolves to sqrt(machine epsilon) only (2e-7 relative on a test interval), so
    their time is that of x' = 0, a simple root.
    """
    if h.size == 0:
        return h.copy()
    tau = np.empty_like(h)
    flat = c == 0.0  # b constant: x = v0 t + b t^2 / 2, the guess is the exact time
    tau[flat] = guess[flat]
    if np.all(flat):
        return tau
    turning = ~flat & touching if touching is not None else np.zeros_like(flat)
    if np.any(turning):
        tau[turning] = _turning_time(np.zeros(int(turning.sum())), guess[turning],
                                     v0[turning], b[turning], c[turning])
    curved = ~flat & ~turning
    if not np.any(curved):
        return tau
    tau[curved] = _newton_interval_time(h[curved], v0[curved], b[curved], c[curved],
                                        guess[curved], indices[curved], grid)
    return tau


def _newton_interval_time(h: np.ndarray, v0: np.ndarray, b: np.ndarray, c: np.ndarray,
                          guess: np.ndarray, indices: np.ndarray, grid: np.ndarray
                          ) -> np.ndarray:
    """
    First root of x(tau) = h by bracketing and Newton steps, bisection where Newton leaves.

    The bracket grows by doubling while x is below h and still rising. A time past the
    turning point of x (x' <= 0: with c < 0 the closed form oscillates, and the guess
    2 h / (v0 + v1) can lie beyond it) brackets the turning point instead, found by
    bisection on the sign of x'; x reaches h before it, or exactly at it where the interval
    ends at zero speed with s-ddot < 0 (x only touches h), or the profile stops.
    """
    lo = np.zeros_like(h)
    hi = np.maximum(guess, 1e-300)
    reach = h * (1.0 - 1e-11)
    for _ in range(80):
        with np.errstate(over='ignore', invalid='ignore'):
            x, xd, _, _ = _regular_state(hi, v0, b, c)
        below = ~(x >= reach)
        short = below & (xd > 0.0)
        past = below & ~short
        if np.any(past):
            hi = np.where(past, _turning_time(lo, hi, v0, b, c, past), hi)
            with np.errstate(over='ignore', invalid='ignore'):
                x, _, _, _ = _regular_state(hi, v0, b, c)
            stops = past & ~(x >= reach)
            if np.any(stops):
                raise _stops_inside(indices, grid, stops)
        if not np.any(short):
            break
        lo = np.where(short, hi, lo)
        hi = np.where(short, 2.0 * hi, hi)
    else:
        raise _stops_inside(indices, grid, short)
    tau = np.clip(guess, lo, hi)
    for _ in range(100):
        x, xd, _, _ = _regular_state(tau, v0, b, c)
        error = x - h
        # x within 1e-13 h of h, and tau within 1e-12 of the root: near a double root (an
        # interval ending at zero speed while braking) the first holds far from it
        converged = ((np.abs(error) <= 1e-13 * h) & (np.abs(error) <= 1e-12 * tau * xd)
                     | (hi - lo <= 1e-15 * tau))
        if np.all(converged):
            break
        lo = np.where(error < 0.0, tau, lo)
        hi = np.where(error > 0.0, tau, hi)
        with np.errstate(divide='ignore', invalid='ignore'):
            step = tau - error / xd
        bisect = ~np.isfinite(step) | (step < lo) | (step > hi)
        tau = np.where(converged, tau, np.where(bisect, 0.5 * (lo + hi), step))
    return tau


def _stops_inside(indices: np.ndarray, grid: np.ndarray, mask: np.ndarray) -> ProfileStops:
    """Return the error for the first interval in ``mask`` that x never leaves."""
    bad = int(indices[np.flatnonzero(mask)[0]])
    return ProfileStops(f'profile stops inside interval {bad} '
                        f'(s = {grid[bad]:.6g} .. {grid[bad + 1]:.6g}): s-dot reaches zero')


def _turning_time(lo: np.ndarray, hi: np.ndarray, v0: np.ndarray, b: np.ndarray,
                  c: np.ndarray, where: Optional[np.ndarray] = None) -> np.ndarray:
    """
    First time after ``lo`` where x' changes sign (x' > 0 at lo), by bisection.

    ``hi`` is doubled first where x' is still positive there. Only the entries ``where``
    (default all) are solved; the others keep ``hi``.
    """
    if where is None:
        where = np.ones(lo.size, dtype=bool)
    left, right = lo[where], hi[where]
    v0, b, c = v0[where], b[where], c[where]
    for _ in range(80):
        with np.errstate(over='ignore', invalid='ignore'):
            _, xd, _, _ = _regular_state(right, v0, b, c)
        rising = xd > 0.0
        if not np.any(rising):
            break
        left = np.where(rising, right, left)
        right = np.where(rising, 2.0 * right, right)
    for _ in range(64):
        middle = 0.5 * (left + right)
        with np.errstate(over='ignore', invalid='ignore'):
            _, xd, _, _ = _regular_state(middle, v0, b, c)
        rising = xd > 0.0
        left = np.where(rising, middle, left)
        right = np.where(rising, right, middle)
    out = hi.copy()
    out[where] = right
    return out


def sample_times(duration: float, rate: float, offset: float = 0.0) -> np.ndarray:
    """
    Uniform times at ``rate`` [Hz] from ``offset``, plus the start 0 and the end ``duration``.

    ``offset`` in [0, 1 / rate) places the uniform times on a grid that started before
    this motion (a window of a long path on the path's sample grid); 0: from the start.
    A uniform time within 1e-9 s of the start is the start, one within 1e-9 s of the end is
    dropped, so the time stamps always increase strictly (by more than 1e-9 s).
    """
    if not (np.isfinite(rate) and rate > 0.0):
        raise ValueError(f'sample rate: expected a positive frequency in Hz, got {rate}')
    period = 1.0 / rate
    count = int(np.floor((duration - offset) / period + 1e-12)) + 1
    times = offset + np.arange(max(count, 0)) * period
    times = np.clip(times[(times >= -1e-12) & (times < duration - 1e-9)], 0.0, None)
    if times.size and times[0] <= 1e-9:  # the start itself, up to rounding
        times[0] = 0.0
    elif duration > 1e-9:  # the start, off the grid, is a sample too
        times = np.concatenate([[0.0], times])
    return np.concatenate([times, [duration]])
