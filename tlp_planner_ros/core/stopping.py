"""
Stopping a plan before it finishes: a deadline, a cancel request, or both.

The node replans while the arm moves: a plan that would be ready after its splice instant is
useless, and so is one superseded by a newer request. :class:`StopCondition` carries both
conditions into the core, which checks them before every linear program, bounds HiGHS's
time by the deadline, and checks them at every iteration of the interior-point method, so a
plan stops within one simplex solve of being told (rather than at the end of its attempt).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import time
from typing import Callable, Optional


class PlanningStopped(Exception):
    """Planning stopped before it finished: its deadline passed or it was cancelled."""

    def __init__(self, reason: str, cancelled: bool) -> None:
        super().__init__(reason)
        self.reason = reason
        #: True when cancelled (a newer request), False when the deadline passed
        self.cancelled = cancelled


@dataclass(frozen=True)
class StopCondition:
    """
    When to stop planning early.

    ``deadline`` is a ``time.perf_counter()`` value; ``cancelled`` returns True once the
    plan is no longer wanted (it is called from the planning thread and must be cheap).
    ``due`` returns a deadline that may move while the plan runs, or None (a window of a
    long path due at a splice instant that is known once the motion runs), asked at every
    check; the earlier of the two is the one in force (:meth:`end`).
    """

    deadline: Optional[float] = None
    cancelled: Optional[Callable[[], bool]] = None
    due: Optional[Callable[[], Optional[float]]] = None

    def end(self) -> Optional[float]:
        """Return the deadline in force (a ``time.perf_counter()`` value), or None."""
        due = self.due() if self.due is not None else None
        if due is None or (self.deadline is not None and self.deadline <= due):
            return self.deadline
        return due

    def reason(self) -> Optional[str]:
        """Return why planning should stop now, or None."""
        if self.cancelled is not None and self.cancelled():
            return 'cancelled'
        end = self.end()
        if end is not None and time.perf_counter() >= end:
            return 'deadline passed'
        return None

    def check(self, stage: str) -> None:
        """Raise PlanningStopped, naming ``stage``, if planning should stop now."""
        reason = self.reason()
        if reason is not None:
            raise PlanningStopped(f'planning stopped ({reason}) before {stage}',
                                  cancelled=reason == 'cancelled')

    def remaining(self) -> float:
        """Return the seconds left before the deadline in force (inf without one)."""
        end = self.end()
        if end is None:
            return math.inf
        return end - time.perf_counter()
