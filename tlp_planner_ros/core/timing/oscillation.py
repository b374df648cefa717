"""
Removal of feedrate oscillations on maximal-feedrate plateaus, section III-D of the paper.

The programs meet the feedrate limit V only at grid points; between them the interpolated
feedrate oscillates around V. A stretch [s_i1, s_i2] where the grid feedrate
F_i = |q'(s_i)| sqrt(a_i) stays at or above V - epsilon (15a) and whose length is at least
L_min (15b) is replaced by: a two-phase jerk profile (jerk +-J, then -+J) from the state
(F_i1, A_i1) at its start to (V, 0) as fast as possible (16), a cruise at exactly V, and the
mirror image into (F_i2, A_i2) at its end. The replacement is driven in arc length sigma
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
from typing import Optional, TYPE_CHECKING

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .profile import Profile
from .profile import sample_times
from .timeline import Piece, ProfilePiece, sample_at, State, Timeline
from ..limits import LIMIT_KINDS, Limits
from ..paths.base import Path
from ..verify import verify

if TYPE_CHECKING:  # pragma: no cover - for the annotation only (keeps pin optional)
    from ..robot.model import RobotModel

_SUBDIVISIONS = 8
#: A plateau replacement and the profile it replaces are checked at ``check_rate``, with at
#: most this many samples per grid interval (per transition segment) when that is fewer
CHECKS_PER_INTERVAL = 256
#: ... and at least this many in every segment (jerk phase of a transition, grid interval)
SEGMENT_CHECKS = 8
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


def reach_cruise(feedrate: float, acceleration: float, target: float, jerk: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """
    Fastest two-phase jerk profile from (feedrate, acceleration) to (target, 0), (16).

    Returns the phase durations (t1, t2) and jerks (sigma J, -sigma J). The sign sigma is
    +1 when stopping the acceleration at once would stay below the target, -1 otherwise.
    """
    coast = feedrate + acceleration * abs(acceleration) / (2.0 * jerk)
    sign = 1.0 if coast <= target else -1.0
    peak2 = (2.0 * sign * jerk * (target - feedrate) + acceleration ** 2) / 2.0
    peak = sign * np.sqrt(max(peak2, 0.0))
    t1 = max((peak - acceleration) / (sign * jerk), 0.0)
    t2 = max(peak / (sign * jerk), 0.0)
    return np.array([t1, t2]), np.array([sign * jerk, -sign * jerk])


def minimum_plateau_length(feedrate: float, acceleration: float, jerk: float) -> float:
    """Return L_min of (15b), (17) read dimensionally (see the module docstring)."""
    return ((9.0 * np.sqrt(2.0) + 4.0) * acceleration ** 3 / (6.0 * jerk ** 2)
            + (2.0 * np.sqrt(2.0) + 2.0) * feedrate * acceleration / jerk)


class ArcLength:
    """Arc length sigma(s) = integral of |q'| on [s_start, s_end], and its inverse."""

    def __init__(self, path: Path, grid: np.ndarray) -> None:
        """Tabulate on ``grid`` subdivided, with 3-point Gauss-Legendre per subinterval."""
        fine = _subdivide(grid)
        half = np.diff(fine) / 2.0
        mid = (fine[:-1] + fine[1:]) / 2.0
        points = (mid[:, None] + half[:, None] * _GAUSS_NODES[None, :]).ravel()
        speed = np.linalg.norm(path.evaluate(points).dq, axis=1).reshape(-1, 3)
        pieces = half * (speed @ _GAUSS_WEIGHTS)
        sigma = np.concatenate([[0.0], np.cumsum(pieces)])
        rho = np.linalg.norm(path.evaluate(fine).dq, axis=1)
        self.length = float(sigma[-1])
        self._inverse = CubicHermiteSpline(sigma, fine, 1.0 / rho)

    def parameter(self, sigma: np.ndarray) -> np.ndarray:
        """Return s at arc length ``sigma`` from the start of the table."""
        return self._inverse(np.clip(sigma, 0.0, self.length))


def _subdivide(grid: np.ndarray) -> np.ndarray:
    """Grid with every interval split into equal parts."""
    fractions = np.arange(_SUBDIVISIONS) / _SUBDIVISIONS
    inner = (grid[:-1, None] + np.diff(grid)[:, None] * fractions[None, :]).ravel()
    return np.concatenate([inner, grid[-1:]])


class PlateauPiece(Piece):
    """Transition into V, cruise at V, transition out, as a path-parameter motion."""

    def __init__(self, path: Path, arc: ArcLength, motion: JerkSegments) -> None:
        """``motion`` runs in arc length over the table ``arc``."""
        self.path = path
        self.arc = arc
        self.motion = motion
        self.duration = motion.duration

    def state(self, local_time: np.ndarray) -> State:
        """Map (sigma, F, A, J) to (s, s-dot, s-ddot, s-dddot) with the path's derivatives."""
        sigma, vel, acc, jerk = self.motion.state(local_time)
        s = self.arc.parameter(sigma)
        geometry = self.path.evaluate(s)
        dq, ddq, dddq = geometry.dq, geometry.ddq, geometry.dddq
        rho = np.linalg.norm(dq, axis=1)
        dot12 = np.einsum('ij,ij->i', dq, ddq)
        rho1 = dot12 / rho
        rho2 = (np.einsum('ij,ij->i', ddq, ddq) + np.einsum('ij,ij->i', dq, dddq)) / rho \
            - dot12 ** 2 / rho ** 3
        sd = vel / rho
        sdd = (acc - rho1 * sd ** 2) / rho
        sddd = (jerk - rho2 * sd ** 3 - 3.0 * rho1 * sd * sdd) / rho
        return s, sd, sdd, sddd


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
                        robot: Optional['RobotModel'] = None
                        ) -> tuple[Timeline, list[Plateau]]:
    """
    Replace every maximal-feedrate plateau of ``profile`` by a constant-feedrate cruise.

    ``tolerance`` is epsilon of (15a) relative to the feedrate limit; ``min_length`` is
    L_min of (15b) (None: :func:`minimum_plateau_length` with the smallest axis
    acceleration and jerk limits, which also drive the transitions).

    Two refinements over the paper, both needed to keep every limit on the samples:

    * the transition into the cruise starts at the last grid point before the plateau from
      which V is reached from below (the paper's "as fast as possible" profile from a point
      already near V with positive acceleration must overshoot V); the exit mirrors this;
    * every replacement is sampled at ``check_rate`` and checked with :func:`.verify.verify`
      (torque too, with ``robot``): when it uses more of any limit than the grid profile it
      replaces (the tangential jerk adds to the curvature terms; a cruise at the feedrate
      limit breaks an axis velocity limit that held the grid profile just below it), the
      transitions are retried at 80 % and 60 % of the jerk; failing that the plateau is
      left as planned, with the reason recorded.

    Returns the timeline and the plateaus found, replaced or not.
    """
    feedrate = limits.feedrate
    acceleration, jerk = tangential_limits(limits)
    grid = profile.s
    feed = limits.feed_path(path)  # the feedrate, arc length and transitions are on these axes
    geometry = feed.evaluate(grid)
    rho = np.linalg.norm(geometry.dq, axis=1)
    # d|q'|/ds = q'.q'' / |q'|; where the tangent vanishes (an end at rest of a path with
    # q' = 0 there, a reversal) the feedrate's rate rho1 s-dot^2 + rho s-ddot is taken as 0
    dot = np.einsum('ij,ij->i', geometry.dq, geometry.ddq)
    rho1 = np.divide(dot, rho, out=np.zeros_like(dot), where=rho > 0.0)
    grid_feedrate = rho * np.sqrt(profile.a)
    b_nodes = np.concatenate([profile.b, [profile.b_end()[-1]]])
    tangential = rho1 * profile.a + rho * b_nodes
    on_limit = grid_feedrate >= feedrate * (1.0 - tolerance)
    chord = np.linalg.norm(np.diff(geometry.q, axis=0), axis=1)
    if min_length is None:
        min_length = minimum_plateau_length(feedrate, acceleration, jerk)
    times = profile.node_times()
    pieces: list[Piece] = []
    plateaus: list[Plateau] = []
    cursor = 0
    runs = _runs(on_limit)
    for index, (first, last) in enumerate(runs):
        length = float(chord[first:last].sum())

        def skip(reason: str) -> None:
            plateaus.append(Plateau(first, last, grid[first], grid[last], length, False,
                                    reason))

        if last - first < 2 or length < min_length:
            skip('shorter than L_min')
            continue
        following = runs[index + 1][0] if index + 1 < len(runs) else grid.size - 1
        replacement = None
        for factor in (1.0, 0.8, 0.6):
            replacement = _plateau(path, feed, profile, times, grid_feedrate, tangential, feedrate,
                                   jerk * factor, first, last, cursor, following, limits,
                                   check_rate, robot)
            if isinstance(replacement, tuple):
                break
        if not isinstance(replacement, tuple):
            skip(replacement)
            continue
        entry, exit_, piece = replacement
        if entry > cursor:
            pieces.append(ProfilePiece(profile, times, cursor, entry))
        pieces.append(piece)
        plateaus.append(Plateau(first, last, grid[first], grid[last], length, True))
        cursor = exit_
    if cursor < grid.size - 1 or not pieces:
        pieces.append(ProfilePiece(profile, times, cursor, grid.size - 1))
    return Timeline(pieces), plateaus


def _coasts_below(feedrate: float, acceleration: float, limit: float, jerk: float) -> bool:
    """Return True when stopping the acceleration at the jerk limit does not exceed ``limit``."""
    return feedrate + acceleration * abs(acceleration) / (2.0 * jerk) <= limit


def _plateau(path: Path, feed: Path, profile: Profile, times: np.ndarray,
             grid_feedrate: np.ndarray,
             tangential: np.ndarray, feedrate: float, jerk: float, first: int, last: int,
             lowest: int, highest: int, limits: Limits, check_rate: float,
             robot: Optional['RobotModel'] = None):
    """
    Build and check one replacement; return (entry, exit, piece) or the reason it fails.

    ``feed`` is ``path`` on the feedrate's axes (the cruise's arc length); the checks run on
    the whole ``path``.
    """
    entry = first
    while entry > lowest and not _coasts_below(grid_feedrate[entry], tangential[entry],
                                               feedrate, jerk):
        entry -= 1
    exit_ = last
    while exit_ < highest and not _coasts_below(grid_feedrate[exit_], -tangential[exit_],
                                                feedrate, jerk):
        exit_ += 1
    if not (_coasts_below(grid_feedrate[entry], tangential[entry], feedrate, jerk)
            and _coasts_below(grid_feedrate[exit_], -tangential[exit_], feedrate, jerk)):
        return 'no grid point to start the transitions from below the feedrate limit'
    if not np.all(np.linalg.norm(feed.evaluate(profile.s[[entry, exit_]]).dq, axis=1) > 0.0):
        # arc length does not give s there (ds / dsigma = 1 / |q'|)
        return "the path has no tangent (q' = 0) where the transitions would start"
    arc = ArcLength(feed, profile.s[entry:exit_ + 1])
    f1, a1 = grid_feedrate[entry], tangential[entry]
    f2, a2 = grid_feedrate[exit_], tangential[exit_]
    d_in, j_in = reach_cruise(f1, a1, feedrate, jerk)
    d_out, j_out = reach_cruise(f2, -a2, feedrate, jerk)
    cruise = (arc.length - JerkSegments(d_in, j_in, 0.0, f1, a1).end()[0]
              - JerkSegments(d_out, j_out, 0.0, f2, -a2).end()[0])
    if cruise < 0.0:
        return 'transitions longer than the plateau'
    motion = JerkSegments(durations=np.concatenate([d_in, [cruise / feedrate], d_out[::-1]]),
                          jerks=np.concatenate([j_in, [0.0], j_out[::-1]]),
                          position=0.0, feedrate=f1, acceleration=a1)
    piece = PlateauPiece(feed, arc, motion)
    intervals = exit_ - entry
    knots = np.concatenate([[0.0], np.cumsum(motion.durations)])
    caps = np.full(motion.durations.size, CHECKS_PER_INTERVAL)
    caps[d_in.size] *= intervals  # the cruise
    new = verify(sample_at(Timeline([piece]), path, check_times(knots, check_rate, caps)),
                 limits, robot)
    old_piece = ProfilePiece(profile, times, entry, exit_)
    old = verify(sample_at(Timeline([old_piece]), path,
                           check_times(times[entry:exit_ + 1] - times[entry], check_rate,
                                       np.full(intervals, CHECKS_PER_INTERVAL))),
                 limits, robot)
    for kind in LIMIT_KINDS:
        after, before = getattr(new, kind), getattr(old, kind)
        if after is not None and after > max(1.0, before) + 1e-3:
            return f'the replacement would use {after:.3f} of the {kind} limit'
    if (new.feedrate_overshoot is not None
            and new.feedrate_overshoot > old.feedrate_overshoot + 1e-4):
        return f'the replacement would exceed the feedrate by {new.feedrate_overshoot:.2%}'
    return entry, exit_, piece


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
