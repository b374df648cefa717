"""Plots of a planned trajectory (matplotlib, imported only when a plot is asked for)."""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from ..core.limits import Limits
from ..core.timing.trajectory import SampledTrajectory


def plot_trajectory(trajectory: SampledTrajectory, limits: Limits, path: str,
                    title: str = '', joint_names: Optional[Sequence[str]] = None,
                    robot=None) -> None:
    """
    Write a PNG with the feedrate, velocities, accelerations, jerks (and torques) over time.

    Each axis is drawn as its ratio to the limit of its sign, so that every kind of limit is
    the line at 1 whatever the joint. Torques (from ``robot.inverse_dynamics`` on the
    samples, a :class:`~.core.robot.model.RobotModel`) are drawn when a robot is given, the
    limits bound torque and the joints are in the model's order.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    names = list(joint_names or limits.axis_names or
                 [f'axis {i}' for i in range(trajectory.dof)])
    t = trajectory.t
    rows = [('velocity', trajectory.qd), ('acceleration', trajectory.qdd),
            ('jerk', trajectory.qddd)]
    in_model_order = joint_names is None or list(joint_names) == list(getattr(
        robot, 'joint_names', ()))
    if robot is not None and limits.bounds('torque') is not None and in_model_order:
        rows.append(('torque', robot.inverse_dynamics(trajectory.q, trajectory.qd,
                                                      trajectory.qdd)))
    figure, axes = plt.subplots(1 + len(rows), 1, figsize=(10, 2.5 * (1 + len(rows))),
                                sharex=True)
    feedrate = np.linalg.norm(limits.feed(trajectory.qd), axis=1)
    axes[0].plot(t, feedrate, color='tab:blue', label='|qd| (feedrate)')
    if limits.feedrate is not None:
        axes[0].axhline(limits.feedrate, color='k', linestyle='--', label='feedrate limit')
    axes[0].set_ylabel('feedrate')
    axes[0].legend(loc='upper right', fontsize=8)
    for row, (kind, values) in enumerate(rows, start=1):
        bounds = limits.bounds(kind)
        axis = axes[row]
        if bounds is None:
            for j in range(trajectory.dof):
                axis.plot(t, values[:, j], linewidth=0.8, label=names[j])
            axis.set_ylabel(kind)
        else:
            upper, lower = bounds
            ratio = np.where(values >= 0.0, values / upper, -values / lower)
            for j in range(trajectory.dof):
                axis.plot(t, ratio[:, j], linewidth=0.8, label=names[j])
            for level in (1.0, -1.0):
                axis.axhline(level, color='k', linestyle='--', linewidth=0.8)
            axis.set_ylabel(f'{kind} / limit')
        axis.legend(loc='upper right', fontsize=7, ncol=4)
    axes[-1].set_xlabel('time [s]')
    figure.suptitle(title or f'motion time {trajectory.duration:.4f} s')
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


class Thinned:
    """
    Every k-th sample of a long motion, k doubling as needed: at most ``limit`` kept.

    A plot of a motion planned window by window needs all of it at once; this keeps a
    bounded subset of the chunks' samples (:meth:`add`) and gives it back as one
    trajectory (:meth:`trajectory`).
    """

    def __init__(self, limit: int = 200_000) -> None:
        """Keep at most ``limit`` samples."""
        self.limit = int(limit)
        self.stride = 1
        self._seen = 0
        self._parts: list[SampledTrajectory] = []
        self._kept = 0

    def add(self, trajectory: SampledTrajectory) -> None:
        """Keep every ``stride``-th sample of the motion from ``trajectory`` (a next chunk)."""
        first = (-self._seen) % self.stride
        self._seen += len(trajectory)
        part = _every(trajectory, first, self.stride)
        self._parts.append(part)
        self._kept += len(part)
        while self._kept > self.limit:
            self.stride *= 2
            whole = self.trajectory()
            self._parts = [_every(whole, 0, 2)]
            self._kept = len(self._parts[0])

    def trajectory(self) -> SampledTrajectory:
        """Return the samples kept, as one trajectory."""
        names = ('t', 'q', 'qd', 'qdd', 'qddd', 's', 'sd', 'sdd', 'sddd')
        return SampledTrajectory(**{name: np.concatenate([getattr(part, name)
                                                          for part in self._parts])
                                    for name in names})


def _every(trajectory: SampledTrajectory, first: int, stride: int) -> SampledTrajectory:
    """Return the samples first, first + stride, ... of ``trajectory``."""
    names = ('t', 'q', 'qd', 'qdd', 'qddd', 's', 'sd', 'sdd', 'sddd')
    return SampledTrajectory(**{name: getattr(trajectory, name)[first::stride]
                                for name in names})
