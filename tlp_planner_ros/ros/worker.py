"""
The topic worker: ~/joint_path and ~/cartesian_path requests, planned from where the arm is.

Messages come in through the topic callbacks (:meth:`TopicWorker.submit`) and are planned
one at a time in a thread of its own, the newest first: a message still waiting is
superseded by a newer one, a plan in progress is stopped by it, and a stale plan is never
published. Each request is planned from where the arm is
(:func:`.online.replanning.arm_state`): while a trajectory the node published executes,
spliced onto it (:func:`.online.replanning.plan_while_moving`); idle, from the arm's
position (:func:`.online.replanning.idle_waypoints`). A plan goes out on ~/trajectory only
when it continues the motion in force (:func:`.online.replanning.continued`) without a step
(:func:`.online.replanning.jump`), and then becomes the motion in force. Every outcome is
one JSON line on ~/status, with the request's header; bad input is reported there, never
raised, and the motion in force goes on.

An idle path with more than ``chunk_waypoints`` waypoints or poses is published in chunks
(:mod:`.online.chunks`): planned window by window in a thread of its own
(:class:`.online.chunks.WindowFeed`), each window published before its splice instant and
spliced onto the chunk before it as a replan is, with one status line per chunk. A newer
request stops the chunks; the chunk in force ends at rest. A chunk late for its splice is
not published: the chunk in force ends at rest and the windows go on from there.
"""

from __future__ import annotations

from dataclasses import dataclass
import threading
import time
import traceback
from typing import Any, Callable, Optional, Sequence

import numpy as np
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from .conversions import parse_joint_path, parse_poses, status_json, to_seconds, trajectory_msg
from .parameters import NodeConfig
from .planning import (deadline, end_effector, plan_cartesian, request_settings, timed_out,
                       too_long)
from ..core.planner import TooManySamples
from ..core.problem import BoundaryState
from ..core.stopping import PlanningStopped, StopCondition
from ..core.windows import Chunk, plan_in_windows, WindowFailed
from ..online.chunks import (chunk_plan, ChunkQueue, long_path_problem, next_splice,
                             publish_at, WindowFeed)
from ..online.replanning import (arm_state, ArmState, continued, idle_waypoints, jump, MAX_JUMP,
                                 plan_while_moving, SPLICE_MARGIN_NS)
from ..online.requests import ik_waypoints, plan_waypoints, Planned, Settings
from ..online.splice import Motion

#: Error codes of the status topic beyond those of the service.
SUPERSEDED = 'SUPERSEDED'
LATE = 'LATE'

#: What a plan of a topic request is: the plan, the request's joint order, notes.
TopicPlan = tuple[Planned, Sequence[str], Sequence[int], list[str]]


@dataclass
class TopicRequest:
    """A message from ~/joint_path or ~/cartesian_path waiting to be planned."""

    source: str
    msg: Any
    received_ns: int
    generation: int = 0
    superseded: int = 0


class TopicWorker:
    """
    Plan topic requests in a thread of its own and publish them (see the module docstring).

    ``config()`` is the configuration in force, ``joint_state()`` the latest JointState
    (receipt time [ns], positions in model order) or None, ``now_ns()`` the node's clock;
    ``publish_trajectory`` and ``publish_status`` send the messages, ``logger`` is the node's.
    """

    def __init__(self, robot, config: Callable[[], NodeConfig],
                 joint_state: Callable[[], Optional[tuple[int, np.ndarray]]],
                 now_ns: Callable[[], int], logger: Any,
                 publish_trajectory: Callable[[JointTrajectory], None],
                 publish_status: Callable[[String], None]) -> None:
        """Start the worker thread, idle until a request comes."""
        self._robot = robot
        self._config = config
        self._joint_state = joint_state
        self._now_ns = now_ns
        self._logger = logger
        self._publish_trajectory = publish_trajectory
        self._publish_status = publish_status
        self._condition = threading.Condition()
        self._generation = 0
        self._pending: Optional[TopicRequest] = None
        self._stopping = False
        self._motion: Optional[Motion] = None
        self._busy: Optional[int] = None
        self._thread = threading.Thread(target=self._work, name='tlp_planner_topics',
                                        daemon=True)
        self._thread.start()

    @property
    def motion(self) -> Optional[Motion]:
        """Return the trajectory last published (None before any)."""
        return self._motion

    @property
    def busy(self) -> Optional[int]:
        """Return the request being planned now (None when idle)."""
        return self._busy

    def submit(self, source: str, msg: Any) -> None:
        """Queue a topic request; a newer one supersedes a waiting one."""
        request = TopicRequest(source=source, msg=msg, received_ns=self._now_ns())
        with self._condition:
            self._generation += 1
            request.generation = self._generation
            superseded, self._pending = self._pending, request
            if superseded is not None:
                request.superseded = superseded.superseded + 1
            self._condition.notify()
        if superseded is not None:
            self._status(superseded, False, SUPERSEDED,
                         f'superseded by request {request.generation} before it was planned')

    def stop(self) -> None:
        """Stop the thread after the plan in progress (waits unless called from it)."""
        with self._condition:
            self._stopping = True
            self._condition.notify_all()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=30.0)

    def _work(self) -> None:
        """Plan topic requests one at a time, the newest first."""
        while True:
            with self._condition:
                while self._pending is None and not self._stopping:
                    self._condition.wait()
                if self._stopping:
                    return
                request, self._pending = self._pending, None
            self._busy = request.generation
            try:
                self._process(request)
            except Exception as error:  # noqa: B902 - the worker must survive anything
                self._logger.error(f'{request.source}: internal error\n'
                                   + traceback.format_exc())
                self._status(request, False, 'INTERNAL_ERROR',
                             f'internal error: {type(error).__name__}: {error}')
            finally:
                self._busy = None

    def _process(self, request: TopicRequest) -> None:
        """Plan one request from where the arm is and publish it, or say why not."""
        config = self._config()
        started = time.perf_counter()
        now_ns = self._now_ns()
        arm = arm_state(self._motion, self._joint_state(), now_ns, config.joint_state_timeout)
        limit = deadline(config, started)
        if not arm.moving and config.chunks.applies(_request_points(request)):
            self._publish_in_chunks(request, config, arm, started)
            return
        try:
            planned, names, columns, notes = self._plan(request, config, arm, now_ns, limit)
        except TooManySamples as error:
            self._status(request, False, 'INVALID_REQUEST',
                         f'invalid request: {too_long(error, config, {})}', started=started,
                         arm=arm)
            return
        except ValueError as error:
            self._status(request, False, 'INVALID_REQUEST', f'invalid request: {error}',
                         started=started, arm=arm)
            return
        except PlanningStopped as stopped:
            self._stopped(request, stopped, config, started, limit, arm)
            return
        for note in notes:
            self._logger.warning(f'{request.source}: {note}')
        if not planned.result.feasible:
            self._status(request, False, 'INFEASIBLE', planned.result.message, planned=planned,
                         started=started, arm=arm)
            return
        self._publish(request, planned, names, columns, arm, started, notes)

    def _publish_in_chunks(self, request: TopicRequest, config: NodeConfig, arm: ArmState,
                           started: float) -> None:
        """
        Plan a long idle path window by window and publish each chunk in time.

        A Cartesian path's poses become joint waypoints by IK from the arm first (all of
        them: the IK of 3 000 poses takes about 1.4 s), then it is planned as a joint path.
        """
        try:
            if request.source == 'joint_path':
                waypoints, goal, names, columns, labels, notes = self._long_joint_path(
                    request.msg, config, arm)
            else:
                waypoints, goal, names, columns, labels, notes = self._long_cartesian_path(
                    request.msg, config, arm)
            settings = request_settings(config)
            problem, points, more = long_path_problem(self._robot, waypoints, goal, settings,
                                                      config.chunks, labels)
        except ValueError as error:
            self._status(request, False, 'INVALID_REQUEST', f'invalid request: {error}',
                         started=started, arm=arm)
            return
        notes = notes + more
        superseded = self._superseded(request)

        def feed(after: Optional[Chunk] = None) -> WindowFeed:
            # the windows from the start, or on from rest where the chunk ``after`` ends
            return WindowFeed(lambda stop: plan_in_windows(
                problem, settings.on_grid(), config.chunks.windows, stop, stopped_after=after),
                lambda: self._stopping or superseded(), config.chunks.ahead_windows,
                self._now_ns)

        count = int(problem.grid.size)  # long_path_problem sets the grid
        windows = feed()
        queue, previous = ChunkQueue(config.chunks, points_left=count - 1), None
        stops: list[str] = []
        late: Optional[int] = None  # a chunk late for its splice: go on from rest
        try:
            while True:
                if late is not None:
                    # the chunk in force runs to its end at rest; the windows go on from
                    # rest there, planned ahead again before the arm moves on
                    stops.append(f'chunk {late} was late for its splice: chunk '
                                 f'{previous.index} ends at rest, the path goes on from there')
                    self._logger.warning(f'{request.source}: {stops[-1]}')
                    windows.close()
                    windows = feed(previous)
                    queue = ChunkQueue(config.chunks, points_left=count - 1 - previous.last)
                    late = None
                try:
                    while queue.needs():
                        chunk = windows.take()
                        if chunk is None:
                            queue.finished = True
                        else:
                            queue.add(chunk)
                except PlanningStopped as stopped:
                    if stopped.cancelled or previous is None:
                        raise
                    late = previous.index + 1  # its plan ran into its splice instant
                    continue
                if not queue.pending:
                    return
                chunk = queue.pending.popleft()
                if chunk.stop:  # the chunk in force ends at rest: the next starts there
                    stops.append(f'chunk {chunk.index - 1} ends at rest: the window after it '
                                 'had no plan from the moving state, the path goes on from '
                                 'there')
                    self._logger.warning(f'{request.source}: {stops[-1]}')
                    previous = chunk
                    continue
                # where the chunk starts on the motion, and when it goes out
                splice = None if previous is None else next_splice(self._motion, previous)
                if splice is not None and not self._wait_until(
                        publish_at(splice, config.chunks), request):
                    self._status(request, False, SUPERSEDED,
                                 f'superseded by request {self._generation} after '
                                 f'{chunk.index} chunk(s); the last one ends at rest',
                                 started=started, arm=arm)
                    return
                queue.started = True
                planned = chunk_plan(chunk, points, splice)
                code = self._publish(request, planned, names, columns, arm, started,
                                     notes + stops, chunk=(chunk.index, chunk.final))
                if code == LATE:
                    late = chunk.index
                    continue
                if code != 'SUCCESS':
                    return
                previous, stops = chunk, []
                if not chunk.final:  # the next window is due where this chunk's part ends
                    windows.anchor(chunk.index, chunk.start_time + chunk.commit_time,
                                   next_splice(self._motion, chunk).t_ns)
        except WindowFailed as failure:
            self._status(request, False, 'INFEASIBLE',
                         f'{failure}; the chunk in force ends at rest', started=started,
                         arm=arm)
        except PlanningStopped as stopped:
            self._status(request, False, SUPERSEDED,
                         f'superseded by request {self._generation}: {stopped.reason}',
                         started=started, arm=arm)
        except ValueError as error:
            self._status(request, False, 'INVALID_REQUEST', f'invalid request: {error}',
                         started=started, arm=arm)
        finally:
            windows.close()

    def _long_joint_path(self, msg: JointTrajectory, config: NodeConfig, arm: ArmState):
        """Return (waypoints, goal, names, columns, labels, notes) of a long joint path."""
        model_names = self._robot.joint_names
        path = parse_joint_path(msg, model_names, config.max_waypoints)
        waypoints, notes = idle_waypoints(path.waypoints, arm, config.start_tolerance,
                                          config.start_from_arm, model_names)
        labels = [f'joint_path.points[{i}]' for i in range(path.waypoints.shape[0])]
        if waypoints.shape[0] > path.waypoints.shape[0]:
            labels = ['where the arm is'] + labels
        return (waypoints, path.goal, path.names, path.columns, labels,
                list(path.notes) + notes)

    def _long_cartesian_path(self, msg: Any, config: NodeConfig, arm: ArmState):
        """Return (waypoints, goal, names, columns, labels, notes) of a long Cartesian path."""
        frame = end_effector(config)
        poses = parse_poses(msg, config.base_frame, config.max_waypoints)
        if arm.q is None:
            raise ValueError(_no_start_position(config, arm))
        waypoints = ik_waypoints(self._robot, frame, poses, arm.q, config.ik,
                                 config.base_placement)
        names = tuple(self._robot.joint_names)
        labels = ['start_state'] + [f'cartesian_path.poses[{i}]' for i in range(len(poses))]
        return waypoints, BoundaryState(), names, tuple(range(len(names))), labels, []

    def _wait_until(self, t_ns: int, request: TopicRequest) -> bool:
        """Wait until the clock reaches ``t_ns``; False when a newer request comes first."""
        with self._condition:
            while not self._stopping and request.generation == self._generation:
                remaining = (t_ns - self._now_ns()) * 1e-9
                if remaining <= 0.0:
                    return True
                self._condition.wait(timeout=min(remaining, 0.1))
        return False

    def _stopped(self, request: TopicRequest, stopped: PlanningStopped, config: NodeConfig,
                 started: float, limit: Optional[float], arm: ArmState) -> None:
        """Report a plan stopped by a newer request, max_planning_time or its splice instant."""
        if stopped.cancelled:
            self._status(request, False, SUPERSEDED,
                         f'superseded by request {self._generation}: {stopped.reason}',
                         started=started, arm=arm)
        elif limit is not None and time.perf_counter() >= limit:
            self._status(request, False, 'TIMEOUT', timed_out(stopped, config, started),
                         started=started, arm=arm)
        else:
            self._status(request, False, LATE,
                         f'{stopped.reason} after {time.perf_counter() - started:.3f} s: no '
                         'plan ready before its splice instant (raise replan_lead_time or '
                         'lower replan_grid_points)', started=started, arm=arm)

    def _plan(self, request: TopicRequest, config: NodeConfig, arm: ArmState, now_ns: int,
              limit: Optional[float]) -> TopicPlan:
        """
        Plan a topic request from where the arm is; ValueError if it is bad.

        Planning stops (PlanningStopped) when a newer request arrives, at ``limit``
        (max_planning_time) or when no splice point is left in time.
        """
        settings = request_settings(config, moving=arm.moving)
        cancelled = self._superseded(request)
        if request.source == 'joint_path':
            return self._plan_joint_path(request.msg, config, settings, arm, now_ns, limit,
                                         cancelled)
        return self._plan_cartesian_path(request.msg, config, settings, arm, now_ns, limit,
                                         cancelled)

    def _plan_joint_path(self, msg: JointTrajectory, config: NodeConfig, settings: Settings,
                         arm: ArmState, now_ns: int, limit: Optional[float],
                         cancelled: Callable[[], bool]) -> TopicPlan:
        """Plan a JointTrajectory request: spliced onto the motion, or from the idle arm."""
        model_names = self._robot.joint_names
        path = parse_joint_path(msg, model_names, config.max_waypoints)
        notes = list(path.notes)
        if not path.start.at_rest:
            state = 'moving' if arm.moving else 'at rest'
            notes.append('velocities/accelerations of the first point are ignored: the plan '
                         f"starts from the arm's state ({state})")
        labels = [f'joint_path.points[{i}]' for i in range(path.waypoints.shape[0])]
        if arm.moving:
            planned = plan_while_moving(self._robot, arm.motion, now_ns, _lead_ns(config),
                                        lambda q: path.waypoints, path.goal, settings,
                                        self._now_ns, cancelled, limit, labels)
        else:
            waypoints, more = idle_waypoints(path.waypoints, arm, config.start_tolerance,
                                             config.start_from_arm, model_names)
            notes += more
            if waypoints.shape[0] > path.waypoints.shape[0]:
                labels = ['where the arm is'] + labels
            planned = plan_waypoints(self._robot, waypoints, BoundaryState(), path.goal,
                                     settings, labels,
                                     StopCondition(deadline=limit, cancelled=cancelled))
        return planned, path.names, path.columns, notes + planned.notes

    def _plan_cartesian_path(self, msg: Any, config: NodeConfig, settings: Settings,
                             arm: ArmState, now_ns: int, limit: Optional[float],
                             cancelled: Callable[[], bool]) -> TopicPlan:
        """Plan a nav_msgs/Path request through IK from the arm's state."""
        frame = end_effector(config)
        model_names = tuple(self._robot.joint_names)
        if arm.moving:
            poses = parse_poses(msg, config.base_frame, config.max_waypoints)

            def waypoints_for(q: np.ndarray) -> np.ndarray:
                return ik_waypoints(self._robot, frame, poses, q, config.ik,
                                    config.base_placement)[1:]

            labels = [f'cartesian_path.poses[{i}]' for i in range(len(poses))]
            planned = plan_while_moving(self._robot, arm.motion, now_ns, _lead_ns(config),
                                        waypoints_for, BoundaryState(), settings, self._now_ns,
                                        cancelled, limit, labels)
            return planned, arm.motion.joint_names, arm.motion.columns, list(planned.notes)
        if arm.q is None:
            raise ValueError(_no_start_position(config, arm))
        planned = plan_cartesian(self._robot, config, msg, settings, arm.q, BoundaryState(),
                                 BoundaryState(), StopCondition(deadline=limit,
                                                                cancelled=cancelled))
        return planned, model_names, tuple(range(len(model_names))), list(planned.notes)

    def _superseded(self, request: TopicRequest) -> Callable[[], bool]:
        """Return a callable telling whether a newer request arrived after ``request``."""
        return lambda: request.generation != self._generation

    def _publish(self, request: TopicRequest, planned: Planned, names: Sequence[str],
                 columns: Sequence[int], arm: ArmState, started: float,
                 notes: list[str], chunk: Optional[tuple[int, bool]] = None) -> str:
        """
        Publish a plan unless it is stale, late or would command a step; it becomes the motion.

        The message continues the motion in force, and before anything goes out the step
        between what the arm follows and the new message is checked: one larger than
        :data:`.online.replanning.MAX_JUMP` is refused. ``chunk`` (index, final) marks a
        chunk of a long path; a late chunk gets no status (its caller goes on from where the
        motion in force stops). Returns the status code: 'SUCCESS' when the plan went out.
        """
        splice = planned.splice
        published = msg = None
        late = step = None
        with self._condition:
            stale = request.generation != self._generation
            if not stale:
                publish_ns = self._now_ns()
                motion = self._motion if splice is not None else None
                waits = splice is not None and not (splice.t_ns >= motion.end_ns
                                                    and not np.any(splice.qd)
                                                    and not np.any(splice.qdd))
                if waits and publish_ns + SPLICE_MARGIN_NS > splice.t_ns:
                    late = (publish_ns + SPLICE_MARGIN_NS - splice.t_ns) * 1e-9
                else:
                    published = continued(motion, planned, names, columns, publish_ns,
                                          request.generation)
                    step = jump(motion, published, None if arm.moving else arm.q, publish_ns)
                    if step <= MAX_JUMP:
                        msg = trajectory_msg(published.point_ns - published.stamp_ns,
                                             published.q, published.qd, published.qdd, names,
                                             columns, stamp_ns=published.stamp_ns)
                        self._motion = published
                        self._publish_trajectory(msg)
        if stale:
            self._status(request, False, SUPERSEDED,
                         f'superseded by request {self._generation}: plan dropped',
                         planned=planned, started=started, arm=arm, chunk=chunk)
        elif late is not None and chunk is not None:
            return LATE
        elif late is not None:
            self._status(request, False, LATE,
                         f'planning took {time.perf_counter() - started:.3f} s and missed the '
                         f'splice instant by {late:.3f} s; not published (raise '
                         'replan_lead_time or lower replan_grid_points)',
                         planned=planned, started=started, arm=arm, chunk=chunk)
        elif msg is None:
            self._status(request, False, 'INTERNAL_ERROR',
                         f'the plan would command a step of {step:.3g} from where the arm is '
                         f'(more than {MAX_JUMP:g}); not published, the motion in force goes on',
                         planned=planned, started=started, arm=arm, chunk=chunk)
        else:
            message = planned.result.message
            if chunk is not None:
                message = (f'chunk {chunk[0]}{" (the last)" if chunk[1] else ""} of a long '
                           f'path: {message}')
            elif splice is not None:
                message += (f', spliced {(splice.t_ns - request.received_ns) * 1e-9:.3f} s '
                            f'after the request ({planned.dropped} waypoint(s) already passed '
                            'skipped)')
            message += ''.join(f'; note: {note}' for note in notes)
            self._status(request, True, 'SUCCESS', message, planned=planned, started=started,
                         motion=published, points=len(msg.points), arm=arm, step=step,
                         chunk=chunk)
            self._logger.info(f'{request.source}: {message}')
        if stale:
            return SUPERSEDED
        if late is not None:
            return LATE
        return 'INTERNAL_ERROR' if msg is None else 'SUCCESS'

    def _status(self, request: TopicRequest, success: bool, code: str, message: str,
                planned: Optional[Planned] = None, started: Optional[float] = None,
                motion: Optional[Motion] = None, points: int = 0,
                arm: Optional[ArmState] = None, step: Optional[float] = None,
                chunk: Optional[tuple[int, bool]] = None) -> None:
        """Publish one JSON status line (and log failures)."""
        result = planned.result if planned is not None else None
        splice = planned.splice if planned is not None else None
        header = getattr(request.msg, 'header', None)
        fields = {
            'request': request.generation,
            'source': request.source,
            'header_stamp': to_seconds(header.stamp) if header is not None else None,
            'frame_id': str(header.frame_id) if header is not None else None,
            'superseded_before_planning': request.superseded,
            'success': success,
            'code': code,
            'message': message,
            'start_from': arm.source if arm is not None else None,
            'motion_time': result.motion_time if result is not None and result.feasible
            else None,
            'planning_time': planned.total_time if planned is not None else None,
            'latency': time.perf_counter() - started if started is not None else None,
            'grid_points': result.grid_points if result is not None else None,
            'ilm_steps': result.ilm_steps if result is not None else None,
            'utilisation': result.verification.as_dict()
            if result is not None and result.verification is not None else None,
            'splice_time': splice.t_ns * 1e-9 if splice is not None else None,
            'splice_ns': splice.t_ns if splice is not None else None,
            'stamp': motion.stamp_ns * 1e-9 if motion is not None else None,
            'end_time': motion.end_ns * 1e-9 if motion is not None else None,
            'points': points,
            'step': step,
            'skipped_waypoints': planned.dropped if splice is not None else None,
            'chunk': chunk[0] if chunk is not None else None,
            'final_chunk': chunk[1] if chunk is not None else None,
        }
        if not success and code != SUPERSEDED:
            self._logger.warning(f'{request.source} (request {request.generation}): '
                                 f'{code}: {message}')
        self._publish_status(String(data=status_json(**fields)))


def _no_start_position(config: NodeConfig, arm: ArmState) -> str:
    """Say why an idle Cartesian request has no start position."""
    topic = config.topics['joint_states_topic']
    old = (f"the latest JointState on '{topic}' is {arm.age:.3g} s old "
           f'(joint_state_timeout is {config.joint_state_timeout:g} s)'
           if arm.age is not None else f"no JointState was received on '{topic}'")
    return f'cartesian_path: no start position: {old} and no trajectory was published'


def _request_points(request: TopicRequest) -> int:
    """Return the waypoints or poses of a topic request."""
    return len(request.msg.points if request.source == 'joint_path' else request.msg.poses)


def _lead_ns(config: NodeConfig) -> int:
    """Return ``replan_lead_time`` in nanoseconds."""
    return int(round(config.replan_lead_time * 1e9))
