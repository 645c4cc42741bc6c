# SPDX-License-Identifier: Apache-2.0
"""The kinematic cyclic-motion planning problem of the paper (section 4.2, eq. 21) as a TVQP.

Eq. 21 in the form of eq. 2 with the neural variable y = theta_dot (n = 7):

    min  y^T y / 2 + psi^T y                        Omega = I,  p = psi = mu (theta - theta0)
    s.t. J(theta) y = w_dot                          A = J (3 x 7),  b = w_dot   (m = 3)
         d^- <= y <= d^+                             C = [I; -I],  d = [d^+; -d^-]  (l = 14)

where the joint-angle limits are folded into the velocity bounds d^-(theta), d^+(theta) by the
paper's smoothing (see :mod:`.joint_bounds`), and the velocity-level task is the usual

    w_dot = w_d_dot + k (w_d - w)                                            (b of eq. 21)

with w = w(theta) the flange position of the *measured* joint angles and k [1/s] the position
feedback gain (default 200 1/s, see :data:`DEFAULT_TASK_GAIN`).

The data depend on the measured joint angles.  :meth:`CyclicMotionTVQP.set_measurement` stores
theta_meas at t_meas and the joint velocity command theta_dot_cmd applied from t_meas on; the
data at any t use the prediction

    theta(t) = theta_meas + (t - t_meas) theta_dot_cmd,

so ``data(t_k)`` is the measurement itself and ``data(t_k + h)`` is the one-step prediction that
the corrector of :class:`~.solver.ZNNSolver` needs (exact for a kinematic plant that integrates
the command).  The rates are the time derivatives along theta_dot = y (the y passed in):

    Omega_dot = 0,  p_dot = mu y,  A_dot = J_dot(theta, y),
    b_dot = w_d_ddot + k (w_d_dot - J y),  C_dot = 0,  d_dot = (dd/dtheta) y,

consistent with the P, Q, rho of :mod:`.kkt` (eq. 7).

Composition: the equality rows come from a :class:`~.tasks.FlangePositionTask`, the inequality
rows from a :class:`~.tasks.JointVelocityLimit`; the measurement, the caches, the drift-free
term and the data/rates template are shared with the other arm problems
(:class:`~.arm_problem.MeasuredArmTVQP`); this class assembles the rows of eq. 21.

Real-time notes: Omega, C and the zero rates are shared read-only arrays; the flange position,
J and the bounds are cached per theta (the solver asks for the data and then the rates at the
same instant), J_dot per (theta, y), and the path sample per t.  With a kinematics model that
offers ``evaluate_pass`` (:class:`.kinematics.ArmKinematics` does) each tick costs one
kinematics pass per evaluated theta: the pass for the data also gives J_dot(theta, y) for the
rates' y by a small contraction (:meth:`.kinematics.FlangePass.jacobian_dot`).  A model with
``evaluate`` only costs one pass for the data and one (with J_dot) for the rates.  With numba
the per-tick rows are assembled by the compiled kernels of :mod:`._problem_kernels` (the same
operations as the numpy expressions of :class:`~.tasks.FlangePositionTask`, bit for bit).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from . import _problem_kernels as _pk
from .arm_problem import (
    DEFAULT_MU,
    DEFAULT_TASK_GAIN,
    KinematicsModel,
    MeasuredArmTVQP,
    _Slot,
)
from .paths import PathSample
from .problem import Array
from .tasks import FlangePositionTask, JointVelocityLimit

__all__ = [
    "DEFAULT_MU",
    "DEFAULT_TASK_GAIN",
    "FEEDBACK_STABILITY_LIMIT",
    "CyclicMotionTVQP",
    "KinematicsModel",
]

#: The sampled task feedback e_k+1 = (1 - h k) e_k is stable for h k below this.
FEEDBACK_STABILITY_LIMIT = 2.0


class CyclicMotionTVQP(MeasuredArmTVQP):
    """Eq. 21 as a TVQP of eq. 2 whose data follow the measured joint angles.

    Args:
        kinematics: arm model with ``evaluate(q, qd)`` (e.g. ``ArmKinematics()``), n joints.
        task: the equality rows (:class:`~.tasks.FlangePositionTask`: path and gain k).
        limit: the inequality rows (:class:`~.tasks.JointVelocityLimit` of n joints).
        theta0: initial joint angles theta0 [rad], shape (n,): the pose the motion returns to
            (psi = mu (theta - theta0)) and the first measurement (at t = 0, at rest).
        mu: weight mu >= 0 of psi [1/s] (paper: 1).
        cache_size: number of theta's whose kinematics and bounds are kept (>= 2).
        compiled_step: offer :meth:`fused_box_step` (data, structured step and rates in one
            compiled call) where numba and a compiled kinematics pass are there; False: the
            solver calls :meth:`data`, the step kernel and :meth:`rates` in turn (same maths).

    :meth:`from_path` builds the task and the limit from a path, bounds (``bounds``) and a
    gain (``task_gain``).

    Attributes:
        n, m, l: 7, 3, 14 for the Rizon; theta0 (n,); mu; task; limit.
    """

    structure = "box"  # Omega = I, C = [I; -I] (see TVQP.structure)

    def __init__(
        self,
        kinematics: KinematicsModel,
        task: FlangePositionTask,
        limit: JointVelocityLimit,
        theta0: ArrayLike,
        *,
        mu: float = DEFAULT_MU,
        cache_size: int = 4,
        compiled_step: bool = True,
    ) -> None:
        joints = int(kinematics.n_joints)
        super().__init__(
            kinematics,
            task,
            limit,
            limit,
            theta0,
            np.ones(joints),
            mu=mu,
            cache_size=cache_size,
            compiled_step=compiled_step,
        )

    def _data_rows(
        self, theta: Array, slot: _Slot, ref: PathSample, t: float
    ) -> tuple[Array, Array, Array]:
        """p = psi = mu (theta - theta0), (A, b) = (J, w_d_dot + k (w_d - w)) (eq. 21)."""
        if self._compiled:
            p, b = np.empty(self.n), np.empty(self.m)
            _pk.position_data_rows(
                theta,
                self.theta0,
                self.mu,
                slot.w,
                ref.position,
                ref.velocity,
                self.task.gain,
                p,
                b,
            )
            return p, slot.J.copy(), b  # a copy: the pass's buffers are refilled later
        A, b = self.task.equality(slot.w, slot.J, ref)  # w_dot = w_d_dot + k e
        return self.mu * (theta - self.theta0), A, b

    def _rate_rows(
        self, theta: Array, slot: _Slot, ref: PathSample, y: Array, t: float
    ) -> tuple[Array, Array, Array]:
        """p_dot = mu y, A_dot = J_dot(theta, y), b_dot = w_d_ddot + k (w_d_dot - J y)."""
        jdot = self._jdot_at(theta, slot, y)
        if self._compiled:
            p_dot, b_dot = np.empty(self.n), np.empty(self.m)
            _pk.position_rate_rows(
                y,
                slot.J @ y,
                self.mu,
                ref.velocity,
                ref.acceleration,
                self.task.gain,
                p_dot,
                b_dot,
            )
            return p_dot, jdot, b_dot
        A_dot, b_dot = self.task.equality_rate(slot.J, jdot, ref, y)
        return self.mu * y, A_dot, b_dot

    # ------------------------------------------------------------------ helpers
    def desired(self, t: float) -> PathSample:
        """The desired flange position, velocity and acceleration at t [s]."""
        return self._path(float(t))
