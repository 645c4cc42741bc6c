# SPDX-License-Identifier: Apache-2.0
"""Flange kinematics of the Flexiv Rizon 4 with Pinocchio.

Quantities of the cyclic-motion problem (paper eq. 21): the flange position ``w(theta)`` in the
base (world) frame, its position Jacobian ``J(theta) = dw/dtheta`` (the linear rows of the
LOCAL_WORLD_ALIGNED frame Jacobian, so ``w_dot = J theta_dot``) and ``J_dot``, the time
derivative of ``J`` along the joint velocity ``theta_dot`` (needed by the rates of the TVQP,
``A_dot = J_dot``).

:class:`ArmKinematics` keeps one Pinocchio ``Model`` and one preallocated ``Data``; every call
runs a single forward pass on that ``Data``.  An instance is therefore *not* thread-safe: use one
per thread.  :meth:`ArmKinematics.evaluate` is the combined call for the real-time loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from foznn_planner.description import urdf_path

from .robot import RIZON4

Array = NDArray[np.float64]

__all__ = [
    "EFFORT_LIMITS",
    "FLANGE_FRAME",
    "HARD_LOWER_LIMITS",
    "HARD_UPPER_LIMITS",
    "JOINT_NAMES",
    "ROS_INITIAL_POSE",
    "ROS_INITIAL_POSE_DEG",
    "VELOCITY_LIMITS",
    "ArmKinematics",
    "FlangeKinematics",
]

#: Aliases of the one robot-facts table (:mod:`.robot`); arrays where the maths wants them.
JOINT_NAMES: tuple[str, ...] = RIZON4.joint_names
ROS_INITIAL_POSE_DEG: tuple[float, ...] = RIZON4.initial_pose_deg
ROS_INITIAL_POSE: tuple[float, ...] = RIZON4.initial_pose
FLANGE_FRAME = RIZON4.flange_frame
HARD_LOWER_LIMITS: Array = np.array(RIZON4.hard_lower)
HARD_UPPER_LIMITS: Array = np.array(RIZON4.hard_upper)
VELOCITY_LIMITS: Array = np.array(RIZON4.hardware_velocity)
EFFORT_LIMITS: Array = np.array(RIZON4.effort)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class FlangeKinematics:
    """Result of one forward pass at a configuration q.

    Attributes:
        position: flange origin w in the base frame [m], shape (3,).
        jacobian: position Jacobian J = dw/dq [m/rad], shape (3, 7).
        jacobian_dot: dJ/dt along the given joint velocity [m/(rad s)], shape (3, 7), or ``None``
            when no joint velocity was given.
    """

    position: Array
    jacobian: Array
    jacobian_dot: Array | None


class ArmKinematics:
    """Pinocchio kinematics of the 7-DoF arm, from a URDF (default: the package's Rizon 4).

    Args:
        urdf: path of the URDF file; ``None`` uses :func:`foznn_planner.description.urdf_path`.
        flange_frame: name of the end-effector frame (a link or fixed-joint frame of the URDF).
        joint_names: expected joint names, in the order of q; the URDF must contain exactly these
            single-DoF joints, in this tree order.

    Attributes:
        joint_names: the 7 joint names in the order of q.
        lower_limits, upper_limits: joint position limits of the URDF (the hard limits) [rad],
            shape (7,).
        velocity_limits: [rad/s], effort_limits: [N m], shape (7,).
    """

    def __init__(
        self,
        urdf: str | Path | None = None,
        *,
        flange_frame: str = FLANGE_FRAME,
        joint_names: tuple[str, ...] = JOINT_NAMES,
    ) -> None:
        path = Path(urdf) if urdf is not None else urdf_path()
        if not path.is_file():
            raise FileNotFoundError(f"URDF not found: {path}")
        self._model: pin.Model = pin.buildModelFromUrdf(str(path))
        self._data: pin.Data = self._model.createData()
        self.urdf_file = path
        self.joint_names = tuple(joint_names)
        self.n_joints = len(self.joint_names)

        model = self._model
        if model.nq != self.n_joints or model.nv != self.n_joints:
            raise ValueError(
                f"{path}: expected {self.n_joints} single-DoF joints, got nq={model.nq}, "
                f"nv={model.nv}"
            )
        for index, name in enumerate(self.joint_names):
            if not model.existJointName(name):
                raise ValueError(f"{path}: joint {name!r} not found")
            joint = model.joints[model.getJointId(name)]
            if joint.idx_q != index or joint.nq != 1:
                raise ValueError(
                    f"{path}: joint {name!r} sits at q index {joint.idx_q}, expected {index}"
                )
        if not model.existFrame(flange_frame):
            raise ValueError(f"{path}: frame {flange_frame!r} not found")
        self.flange_frame = flange_frame
        self._flange_id: int = model.getFrameId(flange_frame)

        self.lower_limits: Array = np.array(model.lowerPositionLimit, dtype=float)
        self.upper_limits: Array = np.array(model.upperPositionLimit, dtype=float)
        self.velocity_limits: Array = np.array(model.velocityLimit, dtype=float)
        self.effort_limits: Array = np.array(model.effortLimit, dtype=float)

    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (do not modify)."""
        return self._model

    @property
    def total_mass(self) -> float:
        """Sum of all link masses of the URDF, including the fixed base (on the universe) [kg]."""
        return math.fsum(inertia.mass for inertia in self._model.inertias)

    def _joint_vector(self, values: ArrayLike, name: str) -> Array:
        """``values`` as a float64 (7,) array; ValueError if the shape is wrong or non-finite."""
        vector = np.asarray(values, dtype=np.float64)
        if vector.shape != (self.n_joints,):
            raise ValueError(f"{name} must have shape ({self.n_joints},), got {vector.shape}")
        if not np.isfinite(vector).all():
            raise ValueError(f"{name} must be finite, got {vector}")
        return vector

    def within_limits(self, q: ArrayLike, margin: float = 0.0) -> bool:
        """True if ``lower + margin <= q <= upper - margin`` for every joint (q, margin in rad)."""
        q = self._joint_vector(q, "q")
        return bool(
            np.all(q >= self.lower_limits + margin) and np.all(q <= self.upper_limits - margin)
        )

    def flange_position(self, q: ArrayLike) -> Array:
        """Flange origin w(q) in the base frame [m], shape (3,), for joint angles q [rad] (7,)."""
        q = self._joint_vector(q, "q")
        pin.forwardKinematics(self._model, self._data, q)
        placement = pin.updateFramePlacement(self._model, self._data, self._flange_id)
        return np.array(placement.translation)

    def flange_rotation(self, q: ArrayLike) -> Array:
        """Flange orientation in the base frame, rotation matrix (3, 3), at q [rad] (7,)."""
        q = self._joint_vector(q, "q")
        pin.forwardKinematics(self._model, self._data, q)
        placement = pin.updateFramePlacement(self._model, self._data, self._flange_id)
        return np.array(placement.rotation)

    def position_jacobian(self, q: ArrayLike) -> Array:
        """Position Jacobian J(q) = dw/dq in the base frame [m/rad], shape (3, 7).

        The linear rows of Pinocchio's LOCAL_WORLD_ALIGNED frame Jacobian of the flange, so that
        the flange velocity is w_dot = J(q) q_dot.
        """
        return self.evaluate(q).jacobian

    def position_jacobian_dot(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """Time derivative of J along the joint velocity, dJ(q + s qd)/ds at s = 0, shape (3, 7).

        Args:
            q: joint angles [rad], shape (7,).
            qd: joint velocities [rad/s], shape (7,).

        Returns:
            J_dot [m/(rad s)], shape (3, 7); the flange acceleration is J q_dd + J_dot qd.
        """
        jacobian_dot = self.evaluate(q, qd).jacobian_dot
        assert jacobian_dot is not None
        return jacobian_dot

    def evaluate(self, q: ArrayLike, qd: ArrayLike | None = None) -> FlangeKinematics:
        """Flange position, J and (if ``qd`` is given) J_dot from one forward pass.

        This is the call for the real-time loop: with ``qd`` it runs
        ``computeJointJacobiansTimeVariation`` (kinematics, joint Jacobians and their time
        variation at once), without it ``computeJointJacobians``, both on the preallocated Data.

        Args:
            q: joint angles [rad], shape (7,).
            qd: joint velocities [rad/s], shape (7,), or ``None`` to skip J_dot.

        Returns:
            :class:`FlangeKinematics` with fresh arrays (not aliased to internal buffers).
        """
        q = self._joint_vector(q, "q")
        model, data, frame_id = self._model, self._data, self._flange_id
        if qd is None:
            pin.computeJointJacobians(model, data, q)
            jacobian_dot = None
        else:
            qd = self._joint_vector(qd, "qd")
            pin.computeJointJacobiansTimeVariation(model, data, q, qd)
            jacobian_dot = pin.getFrameJacobianTimeVariation(model, data, frame_id, _LWA)[:3]
        placement = pin.updateFramePlacement(model, data, frame_id)
        jacobian = pin.getFrameJacobian(model, data, frame_id, _LWA)[:3]
        return FlangeKinematics(np.array(placement.translation), jacobian, jacobian_dot)
