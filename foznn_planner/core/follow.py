# SPDX-License-Identifier: Apache-2.0
"""The planner's hooks for the live target and the pose task (pure).

:class:`LiveTarget` is the part of :class:`~.planner.Planner` that knows about
``path_kind: target`` and ``task: pose``, so that the tick itself stays one small call per hook:

* :meth:`LiveTarget.path` -- the desired path at a start: the configured closed-form path, or
  the :class:`~.targets.TargetReference` (the same object across a rebuild: the filter state
  is continuous);
* :meth:`LiveTarget.problem` -- eq. 21 (:class:`~.cyclic_motion.CyclicMotionTVQP`, m = 3) or the
  pose TVQP (:class:`~.pose_task.PoseMotionTVQP`, m = 6);
* :meth:`LiveTarget.measure` -- the orientation error (pose task) into the status;
* :meth:`LiveTarget.advance` -- before the solver step over [tau, tau + h]: read the slot,
  define the reference's piece, the target status fields.

The target slot (:attr:`LiveTarget.slot`) is the only object shared with another thread (the
ROS callback): see :class:`~.targets.TargetSlot`.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from . import _planner_kernels
from . import _problem_kernels as _pk
from .config import PlannerConfig
from .cyclic_motion import CyclicMotionTVQP
from .joint_bounds import JointVelocityBounds
from .kinematics import ArmKinematics
from .paths import CompiledForm, DesiredPath
from .pose_task import ConstantOrientation, PoseMotionTVQP
from .problem import Array
from .status import Status
from .targets import (
    OrientationSample,
    Target,
    TargetFlag,
    TargetReference,
    TargetSlot,
    describe_flags,
)

__all__ = ["LiveTarget", "shoulder_position"]

#: what the hooks write the status into: the output's status array, or the planner's
#: memoryview of it (the same memory, a cheaper scalar write)
StatusBuffer = Array | memoryview
# the status indices the hooks write every tick, as plain ints (no IntEnum __index__ per write)
_ORIENTATION_ERROR = int(Status.ORIENTATION_ERROR)
_TARGETS_REJECTED = int(Status.TARGETS_REJECTED)
_TARGET_FLAGS = int(Status.TARGET_FLAGS)
_TARGET_STAMP = int(Status.TARGET_STAMP)
_TARGET_AGE = int(Status.TARGET_AGE)
_TARGET_DISTANCE = int(Status.TARGET_DISTANCE)
_ATTENTION = TargetFlag.OUT_OF_REACH | TargetFlag.LIMITED | TargetFlag.STALE


class _Shifted:
    """The reference's orientation at path time t - shift (as RetimedPath samples it)."""

    def __init__(self, reference: TargetReference, shift: float) -> None:
        self.reference, self.shift = reference, shift

    def orientation(self, t: float) -> OrientationSample:
        return self.reference.orientation(t - self.shift)

    def compiled_orientation(self) -> CompiledForm | None:
        """The reference's compiled orientation form, shifted (None where it has none)."""
        form = self.reference.compiled_orientation()
        return None if form is None else form.retimed(self.shift)


_SHOULDER_JOINT = 2  # the workspace shell is centred on joint 2 (the shoulder)


def shoulder_position(kinematics: ArmKinematics) -> Array:
    """Origin of joint 2 in the base frame [m] (3,) (it does not move with the joints' q)."""
    model = kinematics.model
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    return np.array(data.oMi[_SHOULDER_JOINT].translation)


class LiveTarget:
    """Target slot, reference and pose-task glue of one planner (module docstring).

    Args:
        kinematics: the planner's arm model (one thread: the tick's).
        config: the planner's config (the slot's frame id and velocity bounds).

    Attributes:
        slot: the :class:`TargetSlot` the ROS callback fills; reference: the active
        :class:`TargetReference` or None; rotation: the measured flange orientation (3, 3) of
        the tick (pose task; NaN otherwise).
    """

    def __init__(self, kinematics: ArmKinematics, config: PlannerConfig) -> None:
        self.kinematics = kinematics
        self.slot = TargetSlot()
        self.slot.configure(config.target)
        self.reference: TargetReference | None = None
        self.rotation = np.full((3, 3), math.nan)
        self._rotation_measured = False  # rotation holds a measurement (else it is all NaN)
        self._measured_problem: tuple[object, bool] = (None, False)  # (problem, a pose task)
        self._error_product, self._error_log = np.zeros((3, 3)), np.zeros(3)  # (scratch)
        self._shoulder = shoulder_position(kinematics)
        self._last_flags = -1
        self._orientation_shift = 0.0  # the pose problem's orientation source's shift [s]
        # (problem, reference, (its TargetTickOperands record, pose, shift) or None): the
        # compiled tick's operands, made again for another problem (the record: for another
        # reference)
        self._tick_operands: tuple[object, object, tuple | None] = (None, None, None)
        self._orientation_scratch = (np.zeros((3, 3)), np.zeros(3), np.zeros(3))

    def configure(self, config: PlannerConfig) -> None:
        """A new config's target settings (the filter state stays)."""
        self.slot.configure(config.target)
        if self.reference is not None:
            self.reference.configure(config.target)

    def path(self, config: PlannerConfig, p0: Array, theta0: Array, keep: bool) -> DesiredPath:
        """The desired path from p0 [m] (3,) at the start pose theta0 [rad] (n,); ``keep``: a
        rebuild (the target reference, if any, continues)."""
        if config.path.kind != "target":
            self.reference = None
            return config.path.make(p0)
        if keep and self.reference is not None:
            self.reference.configure(config.target)
            return self.reference
        R0 = self.kinematics.flange_rotation(theta0)
        self.reference = TargetReference(p0, R0, config.target, self._shoulder)
        return self.reference

    def problem(
        self,
        config: PlannerConfig,
        path: DesiredPath,
        theta0: Array,
        bounds: JointVelocityBounds,
    ) -> CyclicMotionTVQP:
        """The TVQP of ``config.task.kind`` for ``path`` (the orientation: the reference's, or
        the start pose's held)."""
        task = config.task
        if task.kind == "position":
            return CyclicMotionTVQP.from_path(
                self.kinematics, path, theta0, bounds=bounds, mu=task.mu, task_gain=task.task_gain
            )
        inner = getattr(path, "inner", path)  # the planner's RetimedPath
        if isinstance(inner, TargetReference):
            self._orientation_shift = float(getattr(path, "shift", 0.0))
            orientation = _Shifted(inner, self._orientation_shift)
        else:
            orientation = ConstantOrientation(self.kinematics.flange_rotation(theta0))
        return PoseMotionTVQP.from_reference(
            self.kinematics,
            path,
            orientation,
            theta0,
            bounds=bounds,
            mu=task.mu,
            task_gain=task.task_gain,
        )

    def measure(
        self,
        problem: CyclicMotionTVQP,
        tau: float,
        q: Array,
        status: StatusBuffer,
        rotation: Array | None = None,
    ) -> None:
        """The measured orientation (pose task) and ||log3(R_d R^T)|| at tau into ``status``;
        ``rotation``: the flange orientation R(q) (3, 3) when the caller has it (else it is
        computed here)."""
        if problem is not self._measured_problem[0]:  # (the ABC's isinstance: once a problem)
            self._measured_problem = (problem, isinstance(problem, PoseMotionTVQP))
        if self._measured_problem[1]:
            self.rotation[:] = (
                rotation if rotation is not None else self.kinematics.flange_rotation(q)
            )
            self._rotation_measured = True
            R_d = problem.desired_rotation(tau)
            if _pk.AVAILABLE:  # the angle of log3(R_d R^T), compiled (as the pose rows')
                status[_ORIENTATION_ERROR] = _pk.log3_of_product(
                    R_d, self.rotation, self._error_product, self._error_log
                )
            else:
                status[_ORIENTATION_ERROR] = float(np.linalg.norm(pin.log3(R_d @ self.rotation.T)))
        else:
            if self._rotation_measured:  # already all NaN otherwise
                self.rotation[:] = math.nan
                self._rotation_measured = False
            status[_ORIENTATION_ERROR] = math.nan

    def advance(
        self, tau: float, h: float, now: float, w_meas: Array, status: StatusBuffer
    ) -> tuple[int, str]:
        """Define the reference's piece [tau, tau + h] (tau: the path time) from the newest
        target; fills the target status fields.  Returns (flags, detail: '' or a sentence
        when the flags changed to out_of_reach / limited / stale)."""
        status[_TARGETS_REJECTED] = float(self.slot.rejected)
        ref = self.reference
        if ref is None:
            status[_TARGET_FLAGS] = 0.0
            return 0, ""
        target = self.slot.latest()
        R_meas = self.rotation if self._rotation_measured else None  # (finite: measured)
        flags = ref.advance(tau, h, now, target, w_meas, R_meas)
        distance = ref.target_distance(w_meas) if target is not None else math.nan
        return flags, self._advanced(flags, target, now, distance, status)

    # ------------------------------------------------ the compiled tick (planner_target_tick)
    def tick_operands(self, problem: CyclicMotionTVQP) -> tuple[object, bool, float] | None:
        """For a tick that measures and advances in one compiled call
        (``_planner_kernels.planner_target_tick``): (the record of this live target's arrays,
        ``problem`` is the pose TVQP, the shift [s] of its orientation source: R_d is read at
        tau - shift), or None (no reference, or no numba)."""
        cached_problem, cached_ref, cached = self._tick_operands
        ref = self.reference
        if cached_problem is problem and cached_ref is ref:
            return cached
        operands = None
        if ref is not None and _planner_kernels.TargetTickOperands is not None:
            if cached_ref is ref and cached is not None:
                record = cached[0]
            else:
                record = _planner_kernels.make_target_tick_operands(
                    *ref.compiled_operands(),
                    self.rotation,
                    *self._orientation_scratch,
                    self._error_product,
                    self._error_log,
                )
            pose = isinstance(problem, PoseMotionTVQP)
            operands = (record, pose, self._orientation_shift if pose else 0.0)
        self._tick_operands = (problem, ref, operands)
        return operands

    def take_target(self, now: float) -> tuple[Target | None, float, bool]:
        """The compiled tick's inputs at clock time now [s]: (the newest target or None, its
        age [s], it has an orientation), its rows in the reference's (needs a reference)."""
        target = self.slot.latest()
        assert self.reference is not None
        age, has_rotation = self.reference.take(target, now)
        return target, age, has_rotation

    def took_target(
        self,
        target: Target | None,
        now: float,
        flags: int,
        distance: float,
        orientation_error: float,
        pose: bool,
        status: StatusBuffer,
    ) -> str:
        """After the compiled tick measured (``pose``: the orientation error [rad], R in
        :attr:`rotation`) and advanced the reference (flags; distance: |p_target - w| [m]):
        what :meth:`measure` and :meth:`advance` write besides; returns the detail."""
        if pose:
            self._rotation_measured = True
            status[_ORIENTATION_ERROR] = orientation_error
        else:
            status[_ORIENTATION_ERROR] = math.nan
        status[_TARGETS_REJECTED] = float(self.slot.rejected)
        assert self.reference is not None
        self.reference.took(flags)
        return self._advanced(flags, target, now, distance, status)

    def _advanced(
        self, flags: int, target: Target | None, now: float, distance: float, status: StatusBuffer
    ) -> str:
        """The target status fields and the detail after an advance (flags; distance [m])."""
        status[_TARGET_FLAGS] = flags
        if target is not None:
            status[_TARGET_STAMP] = target.stamp
            status[_TARGET_AGE] = now - target.received
            status[_TARGET_DISTANCE] = distance
        else:
            status[_TARGET_STAMP] = 0.0
            status[_TARGET_AGE] = math.inf
            status[_TARGET_DISTANCE] = math.nan
        detail = ""
        bad = flags & _ATTENTION
        if bad:
            detail = f"target: {describe_flags(bad)}"
            if flags & TargetFlag.OUT_OF_REACH:
                detail += " (projected onto the workspace shell)"
            if flags & TargetFlag.LIMITED:
                detail += " (the arm cannot follow: approached as far as the limits allow)"
        self._last_flags = flags
        return detail
