"""
What an algorithm returns: a profile, or a report saying why there is none, and its solves.

None of the algorithms raises on an infeasible program: they return a
:class:`ProfileResult` whose ``report`` (:class:`InfeasibilityReport`) says which limit
could not be met, where along the path, and at which step.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Callable, Optional

import numpy as np

from ..solvers.diagnosis import Violation
from ..timing.profile import Profile


@dataclass(frozen=True)
class InfeasibilityReport:
    """Why planning failed: the program that was infeasible and the limits to blame."""

    stage: str
    ilm_step: Optional[int]
    ilm_steps: int
    status: str
    violations: tuple[Violation, ...]
    # (6) failed with its moving ends fixed but planned with them bounded (see solve_tlp):
    # the later programs failed, and the reported (6) proves nothing on its own
    ends_fixed_only: bool = False
    # the diagnosis not run yet (SolverOptions.diagnose off), for diagnosed()
    pending: Optional[Callable[[], list[Violation]]] = field(
        default=None, repr=False, compare=False)

    def diagnosed(self) -> 'InfeasibilityReport':
        """Return the report with its diagnosis run, if it was left pending."""
        if self.pending is None:
            return self
        return replace(self, violations=tuple(self.pending()), pending=None)

    @property
    def second_order(self) -> bool:
        """Return True if the second-order program (6) failed: no profile, jerk or not."""
        return self.stage.startswith('second-order program') and not self.ends_fixed_only

    def message(self) -> str:
        """
        Return one readable sentence for users: stage, step, limits, where along the path.

        After an ILM step p > 1 it also says how much of the requested boundary state was
        still feasible: (p - 1) / M of s-dot^2 and s-ddot, that is sqrt((p - 1) / M) of the
        requested speed, which tells how far the request is from what the machine can do.
        """
        step = ''
        if self.ilm_step is not None:
            step = f' at ILM step {self.ilm_step} of {self.ilm_steps}'
        if self.violations:
            where = '; '.join(f'{v.label} at s = {v.s:.6g} (grid point {v.node})'
                              for v in self.violations)
            blame = f': cannot meet {where}'
        else:
            blame = f' (solver status: {self.status})'
        reach = ''
        if self.ilm_step is not None and self.ilm_step > 1:
            fraction = (self.ilm_step - 1) / self.ilm_steps
            reach = (f'; the boundary state scaled to {np.sqrt(fraction):.0%} of its speed '
                     f'({fraction:.0%} of s-dot^2 and s-ddot) was still feasible')
        return f'infeasible: {self.stage}{step}{blame}{reach}'


@dataclass
class SolveRecord:
    """One linear program solved along the way (for diagnostics and benchmarks)."""

    name: str
    status: str
    objective: float
    iterations: int
    solve_time: float
    rows: int
    warm: bool
    rounds: int = 1
    interior: str = ''


@dataclass
class ProfileResult:
    """Outcome of one algorithm: a profile, or a report saying why there is none."""

    method: str
    profile: Optional[Profile]
    report: Optional[InfeasibilityReport] = None
    ilm_steps: int = 0
    objectives: dict[str, float] = field(default_factory=dict)
    solves: list[SolveRecord] = field(default_factory=list)
    #: the last program, to hold the limits at more points (:class:`.cuts.Tightening`)
    tightening: Optional[Any] = field(default=None, repr=False, compare=False)

    @property
    def feasible(self) -> bool:
        """Return True when a profile was found."""
        return self.profile is not None

    def time_scaled(self, factor: float) -> 'ProfileResult':
        """Return the result for the model scaled by ``factor`` (``GridModel.time_scaled``)."""
        if factor == 1.0:
            return self
        objectives = {name: value * factor if name.startswith('J_') else value
                      for name, value in self.objectives.items()}
        profile = None if self.profile is None else self.profile.time_scaled(factor)
        return replace(self, profile=profile, objectives=objectives)
