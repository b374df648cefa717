"""
Removal of feedrate oscillations on maximal-feedrate plateaus, section III-D of the paper.

The programs meet the feedrate limit V only at grid points; between them the interpolated
feedrate oscillates around V. A stretch [s_i1, s_i2] where the grid feedrate
F_i = |q'(s_i)| sqrt(a_i) stays at or above V - epsilon (15a) and whose length is at least
L_min (15b) is replaced by: a two-phase jerk profile (jerk +-J, then -+J) from the state
(F_i1, A_i1) at its start to (V, 0) as fast as possible (16), with a phase at the
acceleration limit between them where the two would pass it, a cruise at exactly V, and
the mirror image into (F_i2, A_i2) at its end. The replacement is driven in arc length sigma
and mapped back to the path parameter through the path's own derivatives.

About L_min (17). As printed, (17) is not a length: A^2 / J^2 and V / J are in s^2. Read
with the powers of A that make it one, L_min = (9 sqrt 2 + 4) A^3 / (6 J^2) +
(2 sqrt 2 + 2) V A / J, which is what :func:`minimum_plateau_length` returns. It exceeds the
length of the two transitions in the worst case of Fig. 3 (entering at V with acceleration
A_max, leaving mirrored: 2 (1 + sqrt 2) V A / J + 1.37 A^3 / J^2, see the tests), so it is
a sufficient condition; the actual transitions are computed from the actual states anyway
and a plateau is kept as planned if they do not fit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence, TYPE_CHECKING

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .profile import Profile
from .profile import sample_times
from .timeline import JointMotion, Piece, ProfilePiece, sample_at, State, Timeline
from ..limits import LIMIT_KINDS, Limits
from ..paths.base import chain_rule, Path, PathSamples
from ..verify import Verification, verify

if TYPE_CHECKING:  # pragma: no cover - for the annotation only (keeps pin optional)
    from ..robot.model import RobotModel

#: Parts of each grid interval in the arc-length table. Fewer make the table's slope ds/dsigma
#: (the cruise's feedrate) coarser: on the mould 1.4e-4 relative with 2 parts (over
#: OVERSHOOT_SLACK), 1e-3 with 1, 5e-7 with 8 (against 32); 2 parts planned the 24-line mould
#: in 3.76 s instead of 4.23 s (medians of 3), the same plateaus on the plateau population.
_SUBDIVISIONS = 8
#: A plateau replacement and the profile it replaces are checked at ``check_rate``, with at
#: most this many samples per grid interval (per transition segment) when that is fewer
CHECKS_PER_INTERVAL = 256
#: ... and at least this many in every segment (jerk phase of a transition, grid interval)
SEGMENT_CHECKS = 8
#: The transitions' acceleration and jerk, as fractions of the tangential limits, tried in
#: turn: at the full limits the curvature terms put the axis acceleration and jerk 0.1-0.3 %
#: over them on the mould raster
TRANSITION_FACTORS = (0.95, 0.8, 0.6)
#: A replacement may use this much more of a limit than max(1, what the grid profile used),
#: and exceed the feedrate by this much more than the grid profile did
RATIO_SLACK = 1e-3
OVERSHOOT_SLACK = 1e-4
_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(3)


@dataclass(frozen=True)
class JerkSegments:
    """Piecewise-constant jerk motion in arc length from an initial (sigma, F, A)."""

    durations: np.ndarray
    jerks: np.ndarray
    position: float
    feedrate: float
    acceleration: float

    @property
    def duration(self) -> float:
        """Total time [s]."""
        return float(np.sum(self.durations))

    def _knots(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Start times and states of every segment."""
        count = self.durations.size
        starts = np.concatenate([[0.0], np.cumsum(self.durations)])
        pos, vel, acc = (np.empty(count + 1) for _ in range(3))
        pos[0], vel[0], acc[0] = self.position, self.feedrate, self.acceleration
        for k in range(count):
            d, j = self.durations[k], self.jerks[k]
            pos[k + 1] = pos[k] + vel[k] * d + acc[k] * d * d / 2.0 + j * d ** 3 / 6.0
            vel[k + 1] = vel[k] + acc[k] * d + j * d * d / 2.0
            acc[k + 1] = acc[k] + j * d
        return starts, pos, vel, acc

    def end(self) -> tuple[float, float, float]:
        """(sigma, F, A) at the end."""
        _, pos, vel, acc = self._knots()
        return float(pos[-1]), float(vel[-1]), float(acc[-1])

    def state(self, t: np.ndarray) -> State:
        """(sigma, F, A, jerk) at times ``t`` from the start."""
        starts, pos, vel, acc = self._knots()
        k = np.clip(np.searchsorted(starts, t, side='right') - 1, 0, self.durations.size - 1)
        d = t - starts[k]
        j = self.jerks[k]
        return (pos[k] + vel[k] * d + acc[k] * d * d / 2.0 + j * d ** 3 / 6.0,
                vel[k] + acc[k] * d + j * d * d / 2.0, acc[k] + j * d, j + 0.0 * d)


def reach_cruise(feedrate: float, acceleration: float, target: float, jerk: float,
                 max_acceleration: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """
    Fastest jerk profile from (feedrate, acceleration) to (target, 0), (16).

    Returns the phase durations (t1, t0, t2) and jerks (sigma J, 0, -sigma J). The sign sigma
    is +1 when stopping the acceleration at once would stay below the target, -1 otherwise.
    The middle phase holds the acceleration at ``max_acceleration`` (the larger of it and
    the start's |acceleration|) when (16)'s two phases would pass it, and is empty otherwise:
    the paper's two phases from a state well below the target reached 1.02 x the
    acceleration limit, which left most plateaus of the mould raster unreplaced.
    """
    coast = feedrate + acceleration * abs(acceleration) / (2.0 * jerk)
    sign = 1.0 if coast <= target else -1.0
    peak2 = (2.0 * sign * jerk * (target - feedrate) + acceleration ** 2) / 2.0
    peak = np.sqrt(max(peak2, 0.0))
    held = 0.0
    cap = max(float(max_acceleration), abs(acceleration))
    if peak > cap:
        # (A^2 - a^2) / 2J + A t0 + A^2 / 2J covers the change sigma (target - feedrate)
        held = (peak2 - cap ** 2) / (cap * jerk)
        peak = cap
    t1 = max((peak - sign * acceleration) / jerk, 0.0)
    t2 = max(peak / jerk, 0.0)
    return np.array([t1, held, t2]), np.array([sign * jerk, 0.0, -sign * jerk])


def minimum_plateau_length(feedrate: float, acceleration: float, jerk: float) -> float:
    """Return L_min of (15b), (17) read dimensionally (see the module docstring)."""
    return ((9.0 * np.sqrt(2.0) + 4.0) * acceleration ** 3 / (6.0 * jerk ** 2)
            + (2.0 * np.sqrt(2.0) + 2.0) * feedrate * acceleration / jerk)


class ArcLength:
    """
    Arc length sigma(s) = integral of |q'| from a grid point, and its inverse s(sigma).

    Tabulated once over a whole grid (:meth:`over`); :meth:`between` views the stretch
    between two grid points without tabulating again (the retries of a plateau and its
    neighbours share one table: 13 % of a mould window's plan before).
    """

    def __init__(self, inverse: CubicHermiteSpline, nodes: np.ndarray, first: int,
                 last: int) -> None:
        """Use the table ``inverse`` (s of sigma) between grid points ``first``, ``last``."""
        self._inverse = inverse
        self._nodes = nodes
        self.start = float(nodes[first])
        self.length = float(nodes[last] - nodes[first])

    @classmethod
    def over(cls, path: Path, grid: np.ndarray) -> 'ArcLength':
        """Tabulate on ``grid`` subdivided, with 3-point Gauss-Legendre per subinterval."""
        fine = _subdivide(grid)
        half = np.diff(fine) / 2.0
        mid = (fine[:-1] + fine[1:]) / 2.0
        points = (mid[:, None] + half[:, None] * _GAUSS_NODES[None, :]).ravel()
        speed = np.linalg.norm(path.evaluate(points).dq, axis=1).reshape(-1, 3)
        pieces = half * (speed @ _GAUSS_WEIGHTS)
        sigma = np.concatenate([[0.0], np.cumsum(pieces)])
        if np.any(np.diff(sigma) <= 0.0):  # the path stands still on a stretch (length 0)
            sigma = sigma + np.arange(sigma.size) * np.spacing(max(sigma[-1], 1.0))
        rho = np.linalg.norm(path.evaluate(fine).dq, axis=1)
        # where the tangent vanishes s(sigma) has no slope; no transition starts there
        slope = np.divide(1.0, rho, out=np.zeros_like(rho), where=rho > 0.0)
        return cls(CubicHermiteSpline(sigma, fine, slope), sigma[::_SUBDIVISIONS], 0,
                   grid.size - 1)

    def between(self, first: int, last: int) -> 'ArcLength':
        """Return the stretch from grid point ``first`` to ``last`` of the same table."""
        return ArcLength(self._inverse, self._nodes, first, last)

    def parameter(self, sigma: np.ndarray) -> np.ndarray:
        """Return s at arc length ``sigma`` from the start of the stretch."""
        return self._inverse(self.start + np.clip(sigma, 0.0, self.length))


def _subdivide(grid: np.ndarray) -> np.ndarray:
    """Grid with every interval split into equal parts."""
    fractions = np.arange(_SUBDIVISIONS) / _SUBDIVISIONS
    inner = (grid[:-1, None] + np.diff(grid)[:, None] * fractions[None, :]).ravel()
    return np.concatenate([inner, grid[-1:]])


class PlateauPiece(Piece):
    """Transition into V, cruise at V, transition out, as a path-parameter motion."""

    def __init__(self, path: Path, arc: ArcLength, segments: JerkSegments,
                 feed_axes: Sequence[int] = ()) -> None:
        """``segments`` run in arc length over the table ``arc`` of ``path``'s ``feed_axes``."""
        self.path = path
        self.arc = arc
        self.segments = segments
        self.feed_axes = list(feed_axes)
        self.duration = segments.duration

    def parameter(self, local_time: np.ndarray) -> np.ndarray:
        """Return s at ``local_time``: the arc length's inverse, no path derivatives."""
        return self.arc.parameter(self.segments.state(local_time)[0])

    def state(self, local_time: np.ndarray) -> State:
        """Map (sigma, F, A, J) to (s, s-dot, s-ddot, s-dddot) with the path's derivatives."""
        return self._state(local_time)[0]

    def motion(self, local_time: np.ndarray, path: Path) -> tuple[State, JointMotion]:
        """Return the state and the joint motion, evaluating the path once when it is ours."""
        if path is not self.path:
            return super().motion(local_time, path)
        state, geometry = self._state(local_time)
        return state, chain_rule(geometry, state[1], state[2], state[3])

    def _state(self, local_time: np.ndarray) -> tuple[State, PathSamples]:
        """Return the state and the path's samples at its s."""
        sigma, vel, acc, jerk = self.segments.state(local_time)
        s = self.arc.parameter(sigma)
        geometry = self.path.evaluate(s)
        feed = (slice(None), self.feed_axes) if self.feed_axes else slice(None)
        dq, ddq, dddq = geometry.dq[feed], geometry.ddq[feed], geometry.dddq[feed]
        rho = np.linalg.norm(dq, axis=1)
        dot12 = np.einsum('ij,ij->i', dq, ddq)
        rho1 = dot12 / rho
        rho2 = (np.einsum('ij,ij->i', ddq, ddq) + np.einsum('ij,ij->i', dq, dddq)) / rho \
            - dot12 ** 2 / rho ** 3
        sd = vel / rho
        sdd = (acc - rho1 * sd ** 2) / rho
        sddd = (jerk - rho2 * sd ** 3 - 3.0 * rho1 * sd * sdd) / rho
        return (geometry.s, sd, sdd, sddd), geometry


@dataclass(frozen=True)
class Plateau:
    """A stretch of the path run at exactly the feedrate limit (for diagnostics and plots)."""

    first: int
    last: int
    s_start: float
    s_end: float
    length: float
    replaced: bool
    reason: str = ''


def tangential_limits(limits: Limits) -> tuple[float, float]:
    """Tangential acceleration and jerk for the transitions: the feed axes' smallest limits."""
    values = []
    for kind in ('acceleration', 'jerk'):
        bounds = limits.feed_limits(kind)
        values.append(np.inf if bounds is None else float(min(np.min(bounds[0]),
                                                              np.min(-bounds[1]))))
    return values[0], values[1]


def remove_oscillations(profile: Profile, path: Path, limits: Limits, tolerance: float = 0.01,
                        min_length: Optional[float] = None, check_rate: float = 4000.0,
                        cruise_rate: float = 1000.0, robot: Optional['RobotModel'] = None
                        ) -> tuple[Timeline, list[Plateau]]:
    """
    Replace every maximal-feedrate plateau of ``profile`` by a constant-feedrate cruise.

    ``tolerance`` is epsilon of (15a) relative to the feedrate limit; ``min_length`` is
    L_min of (15b) (None: :func:`minimum_plateau_length` with the smallest axis
    acceleration and jerk limits, which also drive the transitions).

    Refinements over the paper, each needed to keep every limit on the samples:

    * the transition into the cruise starts at the last grid point before the plateau from
      which V is reached from below (the paper's "as fast as possible" profile from a point
      already near V with positive acceleration must overshoot V); the exit mirrors this;
    * the transitions hold the acceleration at its limit where (16)'s two phases would
      pass it (:func:`reach_cruise`), and use :data:`TRANSITION_FACTORS` of the tangential
      acceleration and jerk limits in turn (the path's curvature adds to both);
    * every replacement is sampled, its transitions at ``check_rate`` and its cruise at
      ``cruise_rate`` (the interpolation rate: a cruise's samples follow the path's shape,
      not a jerk switch; the same plateaus are replaced on the oscillation population as at
      ``check_rate``, in half the time), and checked with :func:`.verify.verify` (torque
      too, with ``robot``). It is kept when it is within every limit, or uses no more of
      any than the grid profile it replaces (a cruise at the feedrate limit can break an
      axis velocity limit that held the grid profile just below it); else the next factor
      is tried, and after the last the plateau is left as planned, with the reason.

    Returns the timeline and the plateaus found, replaced or not.
    """
    grid = PlateauGrid(profile, path, limits, check_rate, cruise_rate, robot)
    acceleration, jerk = grid.acceleration, grid.jerk
    if min_length is None:
        min_length = minimum_plateau_length(limits.feedrate, acceleration, jerk)
    on_limit = grid.feedrate >= limits.feedrate * (1.0 - tolerance)
    pieces: list[Piece] = []
    plateaus: list[Plateau] = []
    cursor = 0
    runs = _runs(on_limit)
    for index, (first, last) in enumerate(runs):
        length = float(grid.chord[first:last].sum())
        s_first, s_last = float(profile.s[first]), float(profile.s[last])
        if last - first < 2 or length < min_length:
            plateaus.append(Plateau(first, last, s_first, s_last, length, False,
                                    'shorter than L_min'))
            continue
        following = runs[index + 1][0] if index + 1 < len(runs) else profile.s.size - 1
        replacement = None
        for factor in TRANSITION_FACTORS:
            replacement = grid.replacement(factor, first, last, cursor, following)
            if isinstance(replacement, tuple):
                break
        if not isinstance(replacement, tuple):
            plateaus.append(Plateau(first, last, s_first, s_last, length, False, replacement))
            continue
        entry, exit_, piece = replacement
        if entry > cursor:
            pieces.append(ProfilePiece(profile, grid.times, cursor, entry))
        pieces.append(piece)
        plateaus.append(Plateau(first, last, s_first, s_last, length, True))
        cursor = exit_
    if cursor < profile.s.size - 1 or not pieces:
        pieces.append(ProfilePiece(profile, grid.times, cursor, profile.s.size - 1))
    return Timeline(pieces), plateaus


def _coasts_below(feedrate: float, acceleration: float, limit: float, jerk: float) -> bool:
    """Return True when stopping the acceleration at the jerk limit does not exceed ``limit``."""
    return feedrate + acceleration * abs(acceleration) / (2.0 * jerk) <= limit


class PlateauGrid:
    """
    A grid profile's feedrate and tangential acceleration at its grid points, and its checks.

    The feedrate, the arc length and the transitions are on the feedrate's axes
    (``limits.feed_path``); the checks run on the whole ``path``. The arc-length table is
    built on the first replacement tried and shared by all of them.
    """

    def __init__(self, profile: Profile, path: Path, limits: Limits, check_rate: float,
                 cruise_rate: float, robot: Optional['RobotModel'] = None) -> None:
        """Evaluate the feedrate's axes on the grid of ``profile``."""
        self.profile = profile
        self.path = path
        self.limits = limits
        self.check_rate = check_rate
        self.cruise_rate = cruise_rate
        self.robot = robot
        self.acceleration, self.jerk = tangential_limits(limits)
        self.feed = limits.feed_path(path)
        geometry = self.feed.evaluate(profile.s)
        self.rho = np.linalg.norm(geometry.dq, axis=1)
        # d|q'|/ds = q'.q'' / |q'|; where the tangent vanishes (an end at rest of a path with
        # q' = 0 there, a reversal) the feedrate's rate rho1 s-dot^2 + rho s-ddot is taken as 0
        dot = np.einsum('ij,ij->i', geometry.dq, geometry.ddq)
        rho1 = np.divide(dot, self.rho, out=np.zeros_like(dot), where=self.rho > 0.0)
        self.feedrate = self.rho * np.sqrt(profile.a)
        b_nodes = np.concatenate([profile.b, [profile.b_end()[-1]]])
        self.tangential = rho1 * profile.a + self.rho * b_nodes
        self.chord = np.linalg.norm(np.diff(geometry.q, axis=0), axis=1)
        self.times = profile.node_times()
        self._arc: Optional[ArcLength] = None

    def arc(self, first: int, last: int) -> ArcLength:
        """Return the arc length from grid point ``first`` to ``last``."""
        if self._arc is None:
            self._arc = ArcLength.over(self.feed, self.profile.s)
        return self._arc.between(first, last)

    def replacement(self, factor: float, first: int, last: int, lowest: int, highest: int):
        """
        Build and check the replacement of the run [first, last].

        The transitions use ``factor`` times the tangential acceleration and jerk limits and
        start from grid points in [``lowest``, ``highest``]. Returns (entry, exit, piece) or
        the reason it fails.
        """
        limit, feedrate, tangential = self.limits.feedrate, self.feedrate, self.tangential
        acceleration, jerk = factor * self.acceleration, factor * self.jerk
        entry = first
        while entry > lowest and not _coasts_below(feedrate[entry], tangential[entry], limit,
                                                   jerk):
            entry -= 1
        exit_ = last
        while exit_ < highest and not _coasts_below(feedrate[exit_], -tangential[exit_], limit,
                                                    jerk):
            exit_ += 1
        if not (_coasts_below(feedrate[entry], tangential[entry], limit, jerk)
                and _coasts_below(feedrate[exit_], -tangential[exit_], limit, jerk)):
            return 'no grid point to start the transitions from below the feedrate limit'
        if not (self.rho[entry] > 0.0 and self.rho[exit_] > 0.0):
            # arc length does not give s there (ds / dsigma = 1 / |q'|)
            return "the path has no tangent (q' = 0) where the transitions would start"
        arc = self.arc(entry, exit_)
        f1, a1 = feedrate[entry], tangential[entry]
        f2, a2 = feedrate[exit_], tangential[exit_]
        d_in, j_in = reach_cruise(f1, a1, limit, jerk, acceleration)
        d_out, j_out = reach_cruise(f2, -a2, limit, jerk, acceleration)
        cruise = (arc.length - JerkSegments(d_in, j_in, 0.0, f1, a1).end()[0]
                  - JerkSegments(d_out, j_out, 0.0, f2, -a2).end()[0])
        if cruise < 0.0:
            return 'transitions longer than the plateau'
        segments = JerkSegments(
            durations=np.concatenate([d_in, [cruise / limit], d_out[::-1]]),
            jerks=np.concatenate([j_in, [0.0], j_out[::-1]]), position=0.0, feedrate=f1,
            acceleration=a1)
        piece = PlateauPiece(self.path, arc, segments, self.limits.feedrate_axes)
        intervals = exit_ - entry
        knots = np.concatenate([[0.0], np.cumsum(segments.durations)])
        caps = np.full(d_in.size, CHECKS_PER_INTERVAL)
        cruise_at = d_in.size
        times = np.unique(np.concatenate([
            check_times(knots[:cruise_at + 1], self.check_rate, caps),
            check_times(knots[cruise_at:cruise_at + 2], self.cruise_rate,
                        np.array([CHECKS_PER_INTERVAL * intervals])),
            check_times(knots[cruise_at + 1:], self.check_rate, caps)]))
        new = self._check(piece, times)
        if within(new):
            return entry, exit_, piece  # within every limit: no need to compare with the old
        old = self._check(ProfilePiece(self.profile, self.times, entry, exit_),
                          check_times(self.times[entry:exit_ + 1] - self.times[entry],
                                      self.check_rate, np.full(intervals, CHECKS_PER_INTERVAL)))
        for kind in LIMIT_KINDS:
            after, before = getattr(new, kind), getattr(old, kind)
            if after is not None and after > max(1.0, before) + RATIO_SLACK:
                return f'the replacement would use {after:.3f} of the {kind} limit'
        if (new.feedrate_overshoot is not None
                and new.feedrate_overshoot > old.feedrate_overshoot + OVERSHOOT_SLACK):
            return (f'the replacement would exceed the feedrate by '
                    f'{new.feedrate_overshoot:.2%}')
        return entry, exit_, piece

    def _check(self, piece: Piece, times: np.ndarray) -> Verification:
        """Return the verification of ``piece`` sampled at ``times``."""
        return verify(sample_at(Timeline([piece]), self.path, times), self.limits, self.robot)


def within(check: Verification) -> bool:
    """
    Return True when a replacement's samples are within every limit up to the slacks.

    Such a replacement passes whatever the grid profile it replaces used, so that profile
    is only sampled and checked when this is False (half the checks of a feedrate-bound
    pass).
    """
    ratios = [getattr(check, kind) for kind in LIMIT_KINDS]
    return (all(ratio is None or ratio <= 1.0 + RATIO_SLACK for ratio in ratios)
            and (check.feedrate_overshoot is None
                 or check.feedrate_overshoot <= OVERSHOOT_SLACK))


def check_times(knots: np.ndarray, rate: float, caps: np.ndarray) -> np.ndarray:
    """
    Return check times over [knots[0], knots[-1]]: at ``rate``, unless that is too many.

    A stretch is checked at ``rate`` (uniform from its start, :func:`.profile.sample_times`)
    when that takes at most sum(``caps``) samples; otherwise each segment between ``knots``
    gets its own uniform samples at ``rate``, at most ``caps`` of them (a plateau of a slow
    feed, 1 266 s long, was checked with 5e6 samples at 4 kHz, three times: 7.6 s of a
    plan). A segment shorter than :data:`SEGMENT_CHECKS` samples at ``rate`` gets that many
    besides, knots included: a transition of two jerk segments of 80 and 90 us fell between
    4 kHz samples and reached 4.5 x an acceleration limit (a fuzzed problem).
    """
    knots = np.asarray(knots, dtype=float)
    length = float(knots[-1] - knots[0])
    spans = np.diff(knots)
    if length * rate <= float(np.sum(caps)):
        times = knots[0] + sample_times(length, rate)
    else:
        count = np.clip(np.ceil(spans * rate), 1, caps).astype(int)
        first = np.repeat(np.cumsum(count) - count, count)
        within = np.arange(int(count.sum())) - first
        times = np.append(np.repeat(knots[:-1], count)
                          + within * np.repeat(spans / count, count), knots[-1])
    short = np.flatnonzero((spans > 0.0) & (spans * rate < SEGMENT_CHECKS))
    if short.size:
        steps = np.arange(SEGMENT_CHECKS + 1) / SEGMENT_CHECKS
        extra = (knots[short][:, None] + spans[short][:, None] * steps).ravel()
        times = np.unique(np.concatenate([times, extra]))
    return times


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive index ranges [first, last] of the maximal runs of True in ``mask``."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.diff(padded)
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), stops.tolist()))
