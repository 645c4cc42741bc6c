# SPDX-License-Identifier: Apache-2.0
"""The full-pose task (``task: pose``): eq. 21 with m = 6 equality rows (pure).

The position rows of :class:`~.tasks.FlangePositionTask` plus three orientation rows, one TVQP
for the FOZNN (Omega = I and C = [I; -I] unchanged: the box structure holds):

    [J_v]        [ w_d_dot + k (w_d - w)       ]
    [J_w] y  =   [ omega_d + k e_R             ]       e_R = log3(R_d R^T)   (world frame)

J_v (3, n) the position Jacobian, J_w (3, n) the angular rows of Pinocchio's LOCAL_WORLD_ALIGNED
frame Jacobian (omega = J_w y), R the flange orientation, R_d / omega_d / omega_d_dot the
desired orientation and its rates (:class:`~.targets.OrientationSample`).  Under an exact
solution the orientation error obeys e_R_dot = -k e_R to first order in e_R.

Rates along theta_dot = y (for the corrector of :class:`~.solver.ZNNSolver`):

    A_dot = [J_v_dot; J_w_dot],   J_w_dot = d/dt J_w = the angular rows of V_j x S_j
    b_dot = [w_d_ddot + k (w_d_dot - J_v y);  omega_d_dot + k e_R_dot]
    e_R_dot = Jlog3(R_e) R_e^T (omega_d - R_e J_w y),   R_e = R_d R^T

(R_e_dot = [omega_d - R_e omega] R_e; Jlog3 is Pinocchio's right Jacobian of log3), the exact
derivative, checked against finite differences by the tests.  J and both J_dot come from one
kinematics pass (:meth:`.kinematics.ArmKinematics.evaluate_pass`, :class:`.kinematics.FlangePass`).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ._path_kernels import PIECE, PIECE_POSE
from .arm_problem import LastSample, _Slot
from .cyclic_motion import DEFAULT_MU, CyclicMotionTVQP, KinematicsModel
from .kinematics import FlangePass
from .paths import DesiredPath, PathSample
from .problem import Array
from .targets import OrientationSample
from .tasks import FlangePositionTask, JointVelocityLimit

__all__ = [
    "ConstantOrientation",
    "FlangePoseTask",
    "OrientationReference",
    "PoseMotionTVQP",
    "orientation_error",
]


class OrientationReference(Protocol):
    """What the pose task needs of the desired orientation (a reference may also offer
    ``compiled_orientation() -> CompiledForm | None``, :class:`.targets.TargetReference`: when
    it is its path's own piece, the compiled step samples both)."""

    def orientation(self, t: float) -> OrientationSample:
        """R_d (3, 3), omega_d (3,) [rad/s], omega_d_dot (3,) [rad/s^2] at t [s]."""


class ConstantOrientation:
    """Hold one orientation R0 (3, 3) (the pose task on a position-only path)."""

    def __init__(self, R0: ArrayLike) -> None:
        z = np.zeros(3)
        z.flags.writeable = False
        R = np.array(R0, dtype=float)
        R.flags.writeable = False
        self._sample = OrientationSample(R, z, z)

    def orientation(self, t: float) -> OrientationSample:
        """The constant sample (t ignored)."""
        return self._sample


def orientation_error(R_d: Array, R: Array) -> float:
    """||log3(R_d R^T)|| [rad]: the angle between two orientations (3, 3) each."""
    return float(np.linalg.norm(pin.log3(R_d @ R.T)))


class FlangePoseTask(FlangePositionTask):
    """Track w_d(t) and R_d(t) at the velocity level (m = 6 rows; module docstring).

    Args:
        path: w_d(t) with two derivatives; orientation: R_d(t) with two derivatives;
        gain: the feedback gain k [1/s] of both the position and the orientation rows.
    """

    m = 6

    def __init__(self, path: DesiredPath, orientation: OrientationReference, gain: float) -> None:
        super().__init__(path, gain)
        self.orientation = orientation

    def pose_equality(
        self, fp: FlangePass, ref: PathSample, rot: OrientationSample, A: Array, b: Array
    ) -> None:
        """Fill A (6, n) and b (6,) at the pass ``fp``."""
        k = self._gain
        A[:3] = fp.jacobian
        A[3:] = fp.motion[3:]
        b[:3] = ref.velocity + k * (ref.position - fp.position)
        b[3:] = rot.angular_velocity + k * pin.log3(rot.rotation @ fp.rotation.T)

    def pose_equality_rate(
        self,
        fp: FlangePass,
        ref: PathSample,
        rot: OrientationSample,
        y: Array,
        A_dot: Array,
        b_dot: Array,
    ) -> None:
        """Fill A_dot (6, n) and b_dot (6,) along y [rad/s] (n,) at the pass ``fp``."""
        k = self._gain
        fp.jacobian_dot(y, A_dot[:3])
        fp.angular_jacobian_dot(y, A_dot[3:])
        b_dot[:3] = ref.acceleration + k * (ref.velocity - fp.jacobian @ y)
        R_e = rot.rotation @ fp.rotation.T
        omega = fp.motion[3:] @ y
        e_dot = pin.Jlog3(R_e) @ (R_e.T @ rot.angular_velocity - omega)
        b_dot[3:] = rot.angular_acceleration + k * e_dot


class PoseMotionTVQP(CyclicMotionTVQP):
    """Eq. 21 with the full pose task (m = 6) on a one-pass kinematics model.

    Args: as :class:`~.cyclic_motion.CyclicMotionTVQP` (``options``: its keyword arguments
    mu [1/s] and cache_size), with ``task`` a :class:`FlangePoseTask`; the kinematics must
    offer ``evaluate_pass`` (ArmKinematics).
    """

    structure = "box"
    _rows_copy_kinematics = True  # A and b are filled into new arrays
    #: the task the compiled step's pose rows know (_problem_kernels.pose_data_rows)
    task_type = FlangePoseTask

    def __init__(
        self,
        kinematics: KinematicsModel,
        task: FlangePoseTask,
        limit: JointVelocityLimit,
        theta0: ArrayLike,
        **options: float,
    ) -> None:
        if not callable(getattr(kinematics, "evaluate_pass", None)):
            raise TypeError("the pose task needs a kinematics model with evaluate_pass")
        super().__init__(kinematics, task, limit, theta0, **options)
        self.task: FlangePoseTask = task
        self._orientation_sample = LastSample(task.orientation.orientation)
        # a live target's piece as both the path and the orientation: the compiled step
        # samples both inside its call (kind PIECE_POSE), none of it in Python per tick
        form = self._compiled_path
        compiled = getattr(task.orientation, "compiled_orientation", None)
        orientation = compiled() if form is not None and callable(compiled) else None
        if (
            orientation is not None
            and form.kind == orientation.kind == PIECE
            and orientation.frame is form.frame
            and orientation.shift == form.shift
        ):
            self._compiled_path = form._replace(kind=PIECE_POSE)
            self._step_orients = False

    @classmethod
    def from_reference(
        cls,
        kinematics: KinematicsModel,
        path: DesiredPath,
        orientation: OrientationReference,
        theta0: ArrayLike,
        *,
        bounds=None,
        mu: float = DEFAULT_MU,
        task_gain: float,
    ) -> PoseMotionTVQP:
        """The pose TVQP of a path and an orientation reference (bounds as in from_path)."""
        task = FlangePoseTask(path, orientation, task_gain)
        return cls.with_task(kinematics, task, theta0, bounds, mu=mu)

    @classmethod
    def from_path(
        cls, kinematics: KinematicsModel, path: DesiredPath, theta0: ArrayLike, **options: float
    ) -> PoseMotionTVQP:
        """The pose task on a position-only path, the start pose's orientation held
        (``options`` as in :meth:`from_reference`)."""
        R0 = kinematics.evaluate_pass(np.asarray(theta0, dtype=float)).rotation
        return cls.from_reference(kinematics, path, ConstantOrientation(R0), theta0, **options)

    def desired_orientation(self, t: float) -> OrientationSample:
        """R_d, omega_d, omega_d_dot at t [s] (cached per t)."""
        return self._orientation_sample.at(t)

    def desired_rotation(self, t: float) -> Array:
        """R_d (3, 3) at path time t [s], for reading only and valid until the next step: the
        compiled step's own sample at t in place where it sampled the orientation in its
        call at t (kind PIECE_POSE), else :meth:`desired_orientation`'s."""
        fused = self._fused
        if fused is not None and not self._step_orients and self._path_sample.held(t) is not None:
            return fused.orientation[0]
        return self.desired_orientation(t).rotation

    _step_orients = True

    def _step_orientation(self, t1: float, orientation: tuple) -> None:
        """R_d, omega_d, omega_d_dot at t1 [s] into the compiled step's orientation buffers."""
        sample = self.desired_orientation(t1)
        np.copyto(orientation[0], sample.rotation)
        np.copyto(orientation[1], sample.angular_velocity)
        np.copyto(orientation[2], sample.angular_acceleration)

    def _data_rows(
        self, theta: Array, slot: _Slot, ref: PathSample, t: float
    ) -> tuple[Array, Array, Array]:
        """p = mu (theta - theta0), A (6, n) and b (6,) of the pose rows at t [s]."""
        A, b = np.empty((6, self.n)), np.empty(6)
        self.task.pose_equality(slot.kin_pass, ref, self.desired_orientation(t), A, b)
        return self.mu * (theta - self.theta0), A, b

    def _rate_rows(
        self, theta: Array, slot: _Slot, ref: PathSample, y: Array, t: float
    ) -> tuple[Array, Array, Array]:
        """p_dot = mu y, A_dot (6, n) and b_dot (6,) along theta_dot = y [rad/s] (n,)."""
        A_dot, b_dot = np.empty((6, self.n)), np.empty(6)
        self.task.pose_equality_rate(
            slot.kin_pass, ref, self.desired_orientation(t), y, A_dot, b_dot
        )
        return self.mu * y, A_dot, b_dot

    def flange_rotation(self, theta: ArrayLike) -> Array:
        """Flange orientation R(theta) (3, 3) (uses the cache)."""
        theta = np.asarray(theta, dtype=float)
        return self._slot(theta).kin_pass.rotation.copy()
