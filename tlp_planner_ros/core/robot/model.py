"""
Rigid-body dynamics through Pinocchio: robot model, batched inverse dynamics, torque rows.

Along a path q(s), with a = s-dot^2 and b = s-ddot, the joint torque is affine in (a, b):

    tau = (M q'' + C(q, q') q') a + M q' b + G(q) = tau_a a + tau_b b + tau_0,

and each coefficient vector is one inverse-dynamics (RNEA) call: tau_0 = rnea(q, 0, 0),
tau_b = rnea(q, 0, q') - tau_0, tau_a = rnea(q, q', q'') - tau_0.
"""

from __future__ import annotations

import glob
import os
from pathlib import Path as FilePath
import site
import sys
import threading
from typing import Optional, Sequence

import numpy as np
import pinocchio as pin

from ..limits import Limits
from ..paths.base import PathSamples

#: Joints of the Franka Emika Panda arm (the two finger joints are locked).
PANDA_ARM_JOINTS = tuple(f'panda_joint{i}' for i in range(1, 8))

#: Where panda.urdf sits inside an example-robot-data install prefix.
PANDA_URDF_RELATIVE = os.path.join('share', 'example-robot-data', 'robots', 'panda_description',
                                   'urdf', 'panda.urdf')

#: Torque bound of the paper's case study (N m); the model's effort limit applies if smaller.
PANDA_CASE_TORQUE = 25.0

#: Jerk bound of the paper's case study (rad/s^3).
PANDA_CASE_JERK = 40.0

#: Where Franka publishes the Panda's joint limits below (the same table is "Limits for
#: Franka Emika Robot (FER)" in "Control Interface Specification and Robot Limits",
#: https://frankarobotics.github.io/docs/robot_specifications.html). Its velocity and torque
#: limits are the URDF's (2.175 / 2.61 rad/s, 87 / 12 N m); its torque rate limit,
#: 1000 N m/s, is not a limit kind of the planner.
PANDA_LIMITS_SOURCE = ('Robot and interface specifications, Limits for Panda (Franka Control '
                       'Interface documentation), '
                       'https://frankaemika.github.io/docs/control_parameters.html')

#: Joint acceleration limits of the Panda (rad/s^2), from :data:`PANDA_LIMITS_SOURCE`
#: (libfranka ``kMaxJointAcceleration``).
PANDA_ACCELERATION = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)

#: Joint jerk limits of the Panda (rad/s^3), from :data:`PANDA_LIMITS_SOURCE` (libfranka
#: ``kMaxJointJerk``).
PANDA_JERK = (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0)


#: Batches smaller than this use the plain RNEA loop (thread start-up dominates below it).
PARALLEL_MIN_BATCH = 8


def _candidate_prefixes() -> list[str]:
    """Install prefixes that may hold example-robot-data, most specific first."""
    prefixes = []
    try:
        import cmeel
        prefixes.append(os.path.join(os.path.dirname(os.path.dirname(cmeel.__file__)),
                                     'cmeel.prefix'))
    except ImportError:
        pass
    roots = list(sys.path)
    try:
        roots += site.getsitepackages() + [site.getusersitepackages()]
    except AttributeError:
        pass
    prefixes += [os.path.join(root, 'cmeel.prefix') for root in roots if root]
    for variable in ('AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH'):
        prefixes += [p for p in os.environ.get(variable, '').split(os.pathsep) if p]
    prefixes += sorted(glob.glob('/opt/ros/*')) + [sys.prefix, '/usr/local', '/usr']
    unique = []
    for prefix in prefixes:
        if prefix not in unique:
            unique.append(prefix)
    return unique


def find_panda_urdf() -> str:
    """
    Return the path of example-robot-data's panda.urdf; FileNotFoundError if absent.

    Looked for under the cmeel prefix of the installed ``example-robot-data`` wheel (next to
    the ``cmeel`` package, or in any site-packages directory), then under the prefixes of
    AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH, /opt/ros/*, sys.prefix, /usr/local and /usr.
    """
    prefixes = _candidate_prefixes()
    for prefix in prefixes:
        candidate = os.path.join(prefix, PANDA_URDF_RELATIVE)
        if os.path.isfile(candidate):
            return candidate
    raise FileNotFoundError(
        'panda.urdf of example-robot-data not found; looked for '
        f'<prefix>/{PANDA_URDF_RELATIVE} under: {", ".join(prefixes)}. Install it with '
        '`pip install example-robot-data` (or the ROS package example-robot-data), or pass '
        'the URDF path explicitly.')


class RobotModel:
    """
    A Pinocchio model reduced to the controlled joints, with batched inverse dynamics.

    Joints not listed in ``joint_names`` are locked at the model's neutral configuration
    (for the Panda: the two finger joints). Every controlled joint must be a 1-DoF joint
    (revolute or prismatic, nq = nv = 1), so that joint positions are the path axes.
    Calls are serialised by a lock, so one instance may be shared between threads.
    """

    def __init__(self, model: pin.Model, joint_names: Optional[Sequence[str]] = None) -> None:
        """Reduce ``model`` to ``joint_names`` (all joints of the model when None)."""
        all_joints = [str(name) for name in list(model.names)[1:]]
        if joint_names is None:
            joint_names = all_joints
        joint_names = [str(name) for name in joint_names]
        if not joint_names:
            raise ValueError('joint_names: expected at least one controlled joint')
        unknown = [name for name in joint_names if name not in all_joints]
        if unknown:
            raise ValueError(f'joint_names: {unknown} not in the model (joints: {all_joints})')
        duplicate = sorted({name for name in joint_names if joint_names.count(name) > 1})
        if duplicate:
            raise ValueError(f'joint_names: {duplicate} listed more than once')
        lock = [model.getJointId(name) for name in all_joints if name not in joint_names]
        reduced = pin.buildReducedModel(model, lock, pin.neutral(model)) if lock else model
        for name in joint_names:
            joint = reduced.joints[reduced.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise ValueError(f'joint_names: joint {name} has nq={joint.nq}, nv={joint.nv}; '
                                 'only 1-DoF joints (revolute, prismatic) can be path axes')
        order = [reduced.joints[reduced.getJointId(name)].idx_q for name in joint_names]
        if order != sorted(order):
            raise ValueError(f'joint_names: list the joints in model order '
                             f'{list(reduced.names)[1:]}')
        self.model = reduced
        self.data = reduced.createData()
        self._joint_names = tuple(joint_names)
        self._lock = threading.Lock()
        self._pool = None
        self._threads = max(1, min(len(os.sched_getaffinity(0)) if hasattr(
            os, 'sched_getaffinity') else (os.cpu_count() or 1), 8))
        self.parallel = hasattr(pin, 'rneaInParallel') and hasattr(pin, 'ModelPool')

    @classmethod
    def from_urdf(cls, urdf_path: str, joint_names: Optional[Sequence[str]] = None
                  ) -> 'RobotModel':
        """Load a URDF (kinematics and inertias only, no meshes) and reduce it."""
        if not FilePath(urdf_path).is_file():
            raise FileNotFoundError(f'urdf_path: no such file {urdf_path}')
        return cls(pin.buildModelFromUrdf(str(urdf_path)), joint_names)

    @classmethod
    def load(cls, urdf_path: Optional[str] = None, joint_names: Optional[Sequence[str]] = None,
             fields: tuple[str, str] = ('urdf_path', 'joint_names')) -> 'RobotModel':
        """
        Load the robot of a configuration: a URDF, or the bundled Panda when none is given.

        ``joint_names`` None controls every joint of the URDF. Every failure is a
        ValueError naming the input it comes from: ``fields`` are the caller's names of the
        URDF and of the joint names (the node's parameters, a request file's keys).
        """
        urdf_field, names_field = fields
        try:
            urdf = str(urdf_path) if urdf_path else find_panda_urdf()
        except FileNotFoundError as error:
            raise ValueError(f'{urdf_field}: no URDF given, and the bundled Panda is '
                             f'missing: {error}') from None
        if not FilePath(urdf).is_file():
            raise ValueError(f'{urdf_field}: no such file {urdf}')
        try:
            model = pin.buildModelFromUrdf(urdf)
        except (RuntimeError, ValueError) as error:  # Pinocchio's URDF parser
            raise ValueError(f'{urdf_field}: cannot load {urdf}: {error}') from None
        names = None if joint_names is None else [str(name) for name in joint_names]
        try:
            return cls(model, names)
        except ValueError as error:
            reason = str(error).removeprefix('joint_names: ')
            raise ValueError(f'{names_field}: {reason}') from None

    @classmethod
    def franka_panda(cls, urdf_path: Optional[str] = None) -> 'RobotModel':
        """Load the Panda arm of example-robot-data: panda_joint1..7, fingers locked."""
        return cls.from_urdf(urdf_path or find_panda_urdf(), PANDA_ARM_JOINTS)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the controlled joints, in axis order."""
        return self._joint_names

    @property
    def dof(self) -> int:
        """Return the number of controlled joints n."""
        return int(self.model.nv)

    @property
    def position_lower(self) -> np.ndarray:
        """Lower joint position limits from the model."""
        return np.array(self.model.lowerPositionLimit, dtype=float)

    @property
    def position_upper(self) -> np.ndarray:
        """Upper joint position limits from the model."""
        return np.array(self.model.upperPositionLimit, dtype=float)

    @property
    def velocity_limit(self) -> np.ndarray:
        """Joint velocity limits (symmetric) from the model."""
        return np.array(self.model.velocityLimit, dtype=float)

    @property
    def effort_limit(self) -> np.ndarray:
        """Joint effort (torque or force) limits (symmetric) from the model."""
        return np.array(self.model.effortLimit, dtype=float)

    @property
    def effort_units(self) -> tuple[str, ...]:
        """Return the unit of each joint's effort: 'N' for a prismatic joint, else 'N m'."""
        units = []
        for name in self._joint_names:
            kind = self.model.joints[self.model.getJointId(name)].shortname()
            prismatic = 'Prismatic' in kind or kind in ('JointModelPX', 'JointModelPY',
                                                        'JointModelPZ')
            units.append('N' if prismatic else 'N m')
        return tuple(units)

    def frame_id(self, name: str) -> int:
        """Index of the frame ``name``; ValueError listing the frames if unknown."""
        if not self.model.existFrame(name):
            frames = [frame.name for frame in self.model.frames]
            raise ValueError(f'frame {name!r} not in the model (frames: {frames})')
        return int(self.model.getFrameId(name))

    def _batch(self, name: str, value: np.ndarray) -> np.ndarray:
        """Validate one (K, n) or (n,) argument of inverse_dynamics."""
        array = np.asarray(value, dtype=float)
        if array.ndim == 1:
            array = array[None, :]
        if array.ndim != 2 or array.shape[1] != self.dof:
            raise ValueError(f'{name}: expected shape (K, {self.dof}) or ({self.dof},), got '
                             f'{np.shape(value)}')
        return array

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """
        Joint torques tau = M(q) qdd + C(q, qd) qd + G(q) for K states, (K, n) -> (K, n).

        A single state of shape (n,) gives (n,). Large batches use Pinocchio's
        ``rneaInParallel`` (a pool of model data, one OpenMP thread per available core, up
        to 8), small ones a loop over ``pin.rnea``, which is also the fallback.
        """
        single = np.ndim(q) == 1
        q, qd, qdd = (self._batch(n, v) for n, v in (('q', q), ('qd', qd), ('qdd', qdd)))
        if not (q.shape[0] == qd.shape[0] == qdd.shape[0]):
            raise ValueError(f'q, qd, qdd: expected the same number of states, got '
                             f'{q.shape[0]}, {qd.shape[0]}, {qdd.shape[0]}')
        with self._lock:
            tau = None
            if self.parallel and q.shape[0] >= PARALLEL_MIN_BATCH:
                tau = self._rnea_parallel(q, qd, qdd)
            if tau is None:
                tau = self._rnea_loop(q, qd, qdd)
        return tau[0] if single else tau

    def _rnea_loop(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """One ``pin.rnea`` call per state."""
        tau = np.empty_like(q)
        model, data = self.model, self.data
        for k in range(q.shape[0]):
            tau[k] = pin.rnea(model, data, q[k], qd[k], qdd[k])
        return tau

    def _rnea_parallel(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
                       ) -> Optional[np.ndarray]:
        """``pin.rneaInParallel`` on column-major (n, K) matrices; None if unavailable."""
        try:
            if self._pool is None:
                self._pool = pin.ModelPool(self.model, self._threads)
            tau = np.zeros((self.dof, q.shape[0]), order='F')
            pin.rneaInParallel(self._threads, self._pool, np.asfortranarray(q.T),
                               np.asfortranarray(qd.T), np.asfortranarray(qdd.T), tau)
        except (RuntimeError, TypeError, ValueError, AttributeError):
            self.parallel = False
            return None
        return np.ascontiguousarray(tau.T)

    def holding_torque(self, q: np.ndarray) -> np.ndarray:
        """Torque that holds the arm still at ``q`` (gravity): (K, n) -> (K, n), (n,) -> (n,)."""
        zero = np.zeros(np.shape(q))
        return self.inverse_dynamics(q, zero, zero)

    def torque_coefficients(self, path: PathSamples
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Return (tau_a, tau_b, tau_0), each (N, n): tau = tau_a s-dot^2 + tau_b s-ddot + tau_0.

        tau_a = M q'' + C(q, q') q', tau_b = M q' and tau_0 = G(q), from three RNEA batches
        (done as one batch of 3 N states).
        """
        if path.dof != self.dof:
            raise ValueError(f'path: has {path.dof} axes, the robot {self.dof} joints')
        zero = np.zeros_like(path.q)
        tau = self.inverse_dynamics(np.vstack([path.q, path.q, path.q]),
                                    np.vstack([zero, zero, path.dq]),
                                    np.vstack([zero, path.dq, path.ddq]))
        size = path.size
        gravity = tau[:size]
        return tau[2 * size:] - gravity, tau[size:2 * size] - gravity, gravity


def panda_limits(robot: Optional[RobotModel] = None) -> Limits:
    """
    Limits of the paper's Franka case study, symmetric per joint.

    Velocity: the model's joint velocity limits. Torque: |tau| <= min(25 N m, the model's
    effort limit) (12 N m on joints 5-7). Jerk: 40 rad/s^3. Acceleration: Franka's
    documented joint acceleration limits (15, 7.5, 10, 12.5, 15, 20, 20) rad/s^2 (robot and
    interface specifications, libfranka ``kMaxJointAcceleration``); the paper does not
    state one.
    """
    robot = robot or RobotModel.franka_panda()
    if robot.dof != len(PANDA_ACCELERATION):
        raise ValueError(f'robot: expected the 7 Panda arm joints, got {robot.dof} joints')
    return Limits.symmetric(robot.dof, velocity=robot.velocity_limit,
                            acceleration=np.array(PANDA_ACCELERATION),
                            jerk=PANDA_CASE_JERK,
                            torque=np.minimum(PANDA_CASE_TORQUE, robot.effort_limit),
                            axis_names=robot.joint_names)


def panda_robot_limits(robot: Optional[RobotModel] = None) -> Limits:
    """
    Return the Panda's own limits (the node's defaults), symmetric per joint.

    Velocity and torque: the URDF's. Acceleration and jerk: :data:`PANDA_ACCELERATION` and
    :data:`PANDA_JERK` (:data:`PANDA_LIMITS_SOURCE`).
    """
    robot = robot or RobotModel.franka_panda()
    if robot.dof != len(PANDA_JERK):
        raise ValueError(f'robot: expected the 7 Panda arm joints, got {robot.dof} joints')
    return Limits.symmetric(robot.dof, velocity=robot.velocity_limit,
                            acceleration=np.array(PANDA_ACCELERATION),
                            jerk=np.array(PANDA_JERK), torque=robot.effort_limit,
                            axis_names=robot.joint_names)
