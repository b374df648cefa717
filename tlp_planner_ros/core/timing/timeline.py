"""
The motion in time: s(t) made of pieces, and sampling it at the interpolation rate.

A :class:`Timeline` is a sequence of pieces, each mapping its own local time to
(s, s-dot, s-ddot, s-dddot): stretches of the planned grid profile, and the constant-feedrate
plateaus that replace oscillating stretches (:mod:`.oscillation`). Sampling evaluates the
path once at the sampled s and applies the chain rule (2) of the paper (a plateau, whose
state needs the path's derivatives, evaluates it once for both).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Sequence

import numpy as np

from .profile import Profile, sample_times
from .trajectory import SampledTrajectory
from ..paths.base import Path

#: (s, s-dot, s-ddot, s-dddot) at some instants, each (K,)
State = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
#: (q, q-dot, q-ddot, q-dddot) at the same instants, each (K, n)
JointMotion = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class Piece(ABC):
    """A stretch of the motion with a known duration."""

    duration: float

    @abstractmethod
    def state(self, local_time: np.ndarray) -> State:
        """(s, s-dot, s-ddot, s-dddot) at times measured from the piece's start."""

    def parameter(self, local_time: np.ndarray) -> np.ndarray:
        """Return s alone at ``local_time`` (a piece that can skip the rest overrides this)."""
        return self.state(local_time)[0]

    def motion(self, local_time: np.ndarray, path: Path) -> tuple[State, JointMotion]:
        """
        Return the state and the joint motion along ``path`` at ``local_time``.

        The path is evaluated at the state's s (clipped to its domain) and the chain rule
        applied; a piece that evaluates the path for its state anyway overrides this to
        evaluate it once.
        """
        s, sd, sdd, sddd = self.state(local_time)
        s = np.clip(s, *path.domain)
        return (s, sd, sdd, sddd), path.motion(s, sd, sdd, sddd)


class ProfilePiece(Piece):
    """The grid profile between grid points ``first`` and ``last``."""

    def __init__(self, profile: Profile, node_times: np.ndarray, first: int, last: int) -> None:
        """Use the stretch [first, last] of ``profile`` timed by ``node_times``."""
        self.profile = profile
        self.node_times = node_times
        self.first = int(first)
        self.last = int(last)
        self.duration = float(node_times[self.last] - node_times[self.first])

    def state(self, local_time: np.ndarray) -> State:
        """Grid profile state at node_times[first] + local_time."""
        return self.profile.state(self.node_times[self.first] + local_time, self.node_times)


class Timeline:
    """The whole motion s(t) as consecutive pieces."""

    def __init__(self, pieces: Sequence[Piece]) -> None:
        """Chain ``pieces`` in order; each starts where the previous one ends."""
        self.pieces = list(pieces)
        self.starts = np.concatenate([[0.0], np.cumsum([p.duration for p in self.pieces])])

    @classmethod
    def from_profile(cls, profile: Profile) -> 'Timeline':
        """Return the plain grid profile as a single piece."""
        times = profile.node_times()
        return cls([ProfilePiece(profile, times, 0, profile.s.size - 1)])

    @property
    def duration(self) -> float:
        """Total time of the motion [s]."""
        return float(self.starts[-1])

    def _owned(self, t: np.ndarray):
        """
        Yield (index of ``t``, piece, its local times) for every piece owning some of t.

        The index is a slice when ``t`` increases (sampling: no copies through masks, 0.12 s
        of a 0.43 s plateau check), else a mask.
        """
        owner = np.clip(np.searchsorted(self.starts, t, side='right') - 1, 0,
                        len(self.pieces) - 1)
        increasing = bool(np.all(owner[1:] >= owner[:-1]))
        if increasing:
            bounds = np.searchsorted(owner, np.arange(len(self.pieces) + 1), side='left')
        for index, piece in enumerate(self.pieces):
            if increasing:
                if bounds[index] == bounds[index + 1]:
                    continue
                where = slice(int(bounds[index]), int(bounds[index + 1]))
            else:
                where = owner == index
                if not np.any(where):
                    continue
            yield where, piece, np.clip(t[where] - self.starts[index], 0.0, piece.duration)

    def state(self, t: np.ndarray) -> State:
        """(s, s-dot, s-ddot, s-dddot) at times ``t`` in [0, duration]."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        out = [np.empty_like(t) for _ in range(4)]
        for where, piece, local in self._owned(t):
            for target, value in zip(out, piece.state(local)):
                target[where] = value
        return out[0], out[1], out[2], out[3]

    def parameter(self, t: np.ndarray) -> np.ndarray:
        """Return s alone at times ``t`` in [0, duration]."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        out = np.empty_like(t)
        for where, piece, local in self._owned(t):
            out[where] = piece.parameter(local)
        return out

    def motion(self, t: np.ndarray, path: Path) -> tuple[State, JointMotion]:
        """Return the state and the joint motion along ``path`` at times ``t``."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        owned = list(self._owned(t))
        if len(owned) == 1:
            return owned[0][1].motion(owned[0][2], path)
        state = [np.empty_like(t) for _ in range(4)]
        joints = [np.empty((t.size, path.dof)) for _ in range(4)]
        for where, piece, local in owned:
            piece_state, piece_joints = piece.motion(local, path)
            for target, value in zip(state + joints, piece_state + piece_joints):
                target[where] = value
        return (state[0], state[1], state[2], state[3]), (joints[0], joints[1], joints[2],
                                                          joints[3])


def sample(timeline: Timeline, path: Path, rate: float = 1000.0,
           offset: float = 0.0) -> SampledTrajectory:
    """
    Sample the whole motion at ``rate`` Hz (plus the exact end) in joint space.

    The last sample is at the path's end exactly (:func:`sample_at` with ``at_end``);
    ``offset`` is that of :func:`.profile.sample_times`.
    """
    return sample_at(timeline, path, sample_times(timeline.duration, rate, offset),
                     at_end=True)


def sample_at(timeline: Timeline, path: Path, t: np.ndarray,
              at_end: bool = False) -> SampledTrajectory:
    """
    Sample the motion at the increasing times ``t`` (0 to its duration) in joint space.

    qd = q' s-dot, qdd = q'' s-dot^2 + q' s-ddot,
    qddd = q''' s-dot^3 + 3 q'' s-dot s-ddot + q' s-dddot.
    With ``at_end`` (a timeline of the whole path) the last sample's s is the path's end
    exactly, not the end as the time mapping computes it. A timeline of a stretch must not:
    a check of a stretch would evaluate its last sample at the path's end with the stretch's
    speed (1.2 x an acceleration limit, hiding a replacement 1.8 % over it).
    """
    t = np.asarray(t, dtype=float)
    (s, sd, sdd, sddd), (q, qd, qdd, qddd) = timeline.motion(t, path)
    end = path.domain[1]
    if at_end and s[-1] != end:
        s, q, qd, qdd, qddd = (np.array(values) for values in (s, q, qd, qdd, qddd))
        s[-1] = end
        last = path.motion(s[-1:], sd[-1:], sdd[-1:], sddd[-1:])
        for target, value in zip((q, qd, qdd, qddd), last):
            target[-1] = value[0]
    return SampledTrajectory(t=t, q=q, qd=qd, qdd=qdd, qddd=qddd, s=s, sd=sd, sdd=sdd,
                             sddd=sddd)
