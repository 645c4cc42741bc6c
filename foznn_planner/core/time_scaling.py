# SPDX-License-Identifier: Apache-2.0
"""Online time scaling of the cyclic-motion TVQP: a path faster than the joint limits allow
slows down instead of leaving the curve (issue 12).

Eq. 21 asks J theta_dot = w_d_dot + k (w_d - w) with d^- <= theta_dot <= d^+.  When the path is
faster than the bounds allow, that equality has no solution, and the feedback k (w_d - w) keeps
the problem infeasible once the flange has fallen behind: the solver's recovery then does what
the bounds allow (:func:`.reference.relaxed_state`, least squares), so the flange lags and cuts
the curve (10 mm on a 4 s clover) until the path slows again.

Here the path advances by a phase s (path time [s]) whose rate s_dot is a decision variable of
the same TVQP (eq. 2), solved by the same FOZNN.  Neural variable y = [theta_dot; s_dot]
(n + 1 = 8 for the Rizon):

    min  theta_dot^T theta_dot / 2 + psi^T theta_dot + eps_s s_dot^2 / 2 - w_s s_dot
    s.t. J(theta) theta_dot - w_d'(s) s_dot = k (w_d(s) - w(theta))           (m = 3)
         d^-(theta) <= theta_dot <= d^+(theta),   0 <= s_dot <= 1            (l = 2 (n + 1))

with w_d' = dw_d/ds and w_d'' = d^2 w_d/ds^2 the path-time derivatives (for the package's paths,
parametrised by path time, these are the velocity and acceleration of the sample at s).  In the
form of eq. 2:

    Omega = diag(1, ..., 1, eps_s),   p = [mu (theta - theta0); -w_s],
    A = [J, -w_d'(s)],   b = k (w_d(s) - w),   C = [I; -I],   d = [d^+; 1; -d^-; 0],

so the "box" structure of eq. 21 is kept (Omega diagonal, C = [I; -I]) and the structured
solver of :mod:`._kernels` applies unchanged.  Why a linear pull -w_s s_dot and not a quadratic
(s_dot - 1)^2: the s_dot the QP picks balances the pull against the joint-velocity cost of going
faster; a quadratic pull leaves a deficit of (that cost) / (its weight) below 1 on every
feasible path, while with the linear pull w_s dominating that cost (w_s / eps_s >> 1,
:data:`DEFAULT_PHASE_PULL` over :data:`DEFAULT_PHASE_WEIGHT`) the bound s_dot <= 1 is active with
a positive multiplier whenever the path is feasible: s_dot = 1 up to the FB perturbation
(slack about eps_fb / (2 lambda) < 1e-7), and eq. 21 is recovered exactly.  When it is not,
the equality still holds (the flange stays on w_d(s), on the curve) with the largest s_dot the
bounds allow; s_dot = 0 is always feasible for the equality when the joint bounds admit the
feedback k (w_d - w) alone, which is small because the flange stays on the curve.

The phase is part of the predicted state, like theta: :meth:`TimeScaledTVQP.set_phase` stores
s_meas (at the time of the last measurement) and the applied s_dot_cmd, and

    theta(t) = theta_meas + (t - t_meas) theta_dot_cmd,   s(t) = s_meas + (t - t_meas) s_dot_cmd.

The planner integrates s from the s_dot it applies (:class:`~.planner.Planner`).  Rates along
y = [theta_dot; s_dot]:

    Omega_dot = 0,  p_dot = [mu theta_dot; 0],  A_dot = [J_dot(theta, theta_dot), -w_d''(s) s_dot],
    b_dot = k (w_d'(s) s_dot - J theta_dot),   C_dot = 0,
    d_dot = [(dd^+/dtheta) theta_dot; 0; -(dd^-/dtheta) theta_dot; 0].

Composition (as :mod:`.cyclic_motion` / :mod:`.tasks`): :class:`TimeScaledFlangeTask` returns
the equality rows, :class:`PhaseRateLimit` the inequality rows (a
:class:`~.tasks.JointVelocityLimit` extended by the s_dot bound), :class:`TimeScaledTVQP` owns
the phase and assembles the rows; the measurement, the caches and the data/rates template are
those of every arm problem (:class:`~.arm_problem.MeasuredArmTVQP`), and with numba the rows are
assembled by the compiled kernels of :mod:`._problem_kernels` (bit for bit the numpy rows).
:class:`~.cyclic_motion.CyclicMotionTVQP` (eq. 21) is unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from . import _problem_kernels as _pk
from .arm_problem import DEFAULT_MU, KinematicsModel, MeasuredArmTVQP, _Slot
from .paths import PathSample
from .problem import Array, readonly
from .tasks import FlangePositionTask, JointVelocityLimit

__all__ = [
    "DEFAULT_PHASE_PULL",
    "DEFAULT_PHASE_WEIGHT",
    "PhaseRateLimit",
    "TimeScaledFlangeTask",
    "TimeScaledTVQP",
]

#: eps_s, the (small) Omega entry of s_dot [s^2 units of the objective]: keeps Omega positive
#: definite, so the KKT matrix stays regular while s_dot is strictly inside (0, 1).
DEFAULT_PHASE_WEIGHT = 1e-3
#: w_s, the linear pull of s_dot towards its upper bound.  It must exceed the joint-velocity
#: cost of a faster path (|d(theta_dot^T theta_dot / 2 + psi^T theta_dot) / d s_dot|, at most
#: a few units for the Rizon at +-0.65 rad/s on the package's paths) for s_dot = 1 on every
#: feasible path; w_s / eps_s = 1e4.
DEFAULT_PHASE_PULL = 10.0


class TimeScaledFlangeTask(FlangePositionTask):
    """Track the curve w_d(s) [m] at the phase s [s] with the phase rate as a variable.

    Equality rows (m = 3) in y = [theta_dot; s_dot] (n + 1,):
    ``J theta_dot - w_d'(s) s_dot = k (w_d(s) - w)``.

    Args:
        path: the desired path, sampled at the phase s (its velocity and acceleration are
            dw_d/ds [m/s] and d^2 w_d/ds^2 [m/s^2]).
        gain: position feedback gain k >= 0 [1/s].
    """

    def equality(self, w: Array, J: Array, ref: PathSample) -> tuple[Array, Array]:
        """(A, b) = ([J, -w_d'(s)] (3, n + 1), k (w_d(s) - w) (3,)) at the flange position w [m]
        (3,), the Jacobian J (3, n) and the path sample ref at s."""
        n = J.shape[1]
        A = np.empty((3, n + 1))
        A[:, :n] = J
        A[:, n] = -ref.velocity
        return A, self._gain * (ref.position - w)

    def equality_rate(
        self, J: Array, J_dot: Array, ref: PathSample, y: Array
    ) -> tuple[Array, Array]:
        """(A_dot, b_dot) along y = [theta_dot; s_dot] (n + 1,):
        A_dot = [J_dot, -w_d''(s) s_dot] (3, n + 1), b_dot = k (w_d'(s) s_dot - J theta_dot)
        (3,) [m/s^2]; J_dot (3, n) is dJ/dt along theta_dot."""
        n = J.shape[1]
        s_dot = float(y[n])
        A_dot = np.empty((3, n + 1))
        A_dot[:, :n] = J_dot
        A_dot[:, n] = -s_dot * ref.acceleration
        return A_dot, self._gain * (s_dot * ref.velocity - J @ y[:n])


class PhaseRateLimit:
    """The joint box d^-(theta) <= theta_dot <= d^+(theta) extended by 0 <= s_dot <= 1.

    Rows C y <= d with C = [I; -I] ((2 (n + 1)), n + 1) and d = [d^+; 1; -d^-; 0].

    Args:
        limit: the joint rows (:class:`~.tasks.JointVelocityLimit`, n joints).

    Attributes:
        n: variables (joints + 1); l: rows 2 (n_joints + 1); joints: n_joints; limit.
    """

    def __init__(self, limit: JointVelocityLimit) -> None:
        self.limit = limit
        nj = self.joints = limit.n
        n = self.n = nj + 1
        self.l = 2 * n
        self.C = readonly(np.vstack((np.eye(n), -np.eye(n))))  # C = [I; -I]
        self.C_dot = readonly(np.zeros((2 * n, n)))
        self._zero = readonly(np.zeros(2 * n))
        bounds = limit.bounds
        flat = np.concatenate((bounds.velocity_upper, -bounds.velocity_lower))
        self._d_flat = readonly(self._extend(flat, np.zeros(2 * nj))[0])

    def _extend(self, d_joint: Array, slope_joint: Array) -> tuple[Array, Array]:
        nj, n = self.joints, self.n
        d = np.zeros(2 * n)
        d[:nj] = d_joint[:nj]  # d^+
        d[nj] = 1.0  # s_dot <= 1
        d[n : n + nj] = d_joint[nj:]  # -d^-
        # d[2n - 1] = 0: -s_dot <= 0
        slope = np.zeros(2 * n)
        slope[:nj] = slope_joint[:nj]
        slope[n : n + nj] = slope_joint[nj:]
        return readonly(d), readonly(slope)  # (read-only, as the joint limit's)

    def flat_rows(self) -> tuple[Array, Array]:
        """(d, dd/dtheta) (2 (n_joints + 1),) away from every limit buffer: the shared read-only
        constants :meth:`inequality` returns there."""
        return self._d_flat, self._zero

    def inequality(self, theta: Array) -> tuple[Array, Array]:
        """(d (2 (n_joints + 1),) [rad/s; 1/1], dd/dtheta diagonal (same shape) [1/s]) at joint
        angles theta [rad] (n_joints,); shared read-only constants away from every buffer."""
        if self.limit.bounds.is_flat(theta):
            return self.flat_rows()
        return self._extend(*self.limit.inequality(theta))

    def inequality_rate(self, slope: Array, y: Array) -> Array:
        """d_dot = (dd/dtheta) theta_dot (2 (n_joints + 1),) along y = [theta_dot; s_dot]."""
        if slope is self._zero:
            return self._zero
        return readonly(slope * np.concatenate((y, y)))

    def box(self, d: Array) -> tuple[Array, Array]:
        """The joint bounds (d^-, d^+) [rad/s], each (n_joints,), of a right-hand side d."""
        nj, n = self.joints, self.n
        return -d[n : n + nj], d[:nj].copy()


class TimeScaledTVQP(MeasuredArmTVQP):
    """The time-scaled cyclic-motion TVQP (module docstring) in the form of eq. 2.

    Args:
        kinematics: arm model (n joints); ``evaluate_pass`` is used when present.
        task: the equality rows (:class:`TimeScaledFlangeTask`).
        limit: the inequality rows (:class:`PhaseRateLimit`).
        theta0: start pose [rad] (n,) (psi = mu (theta - theta0), the first measurement).
        mu: psi weight [1/s]; phase_weight: eps_s > 0; phase_pull: w_s > 0.
        cache_size: theta's whose kinematics and bounds are kept (>= 2).
        compiled_step: offer the compiled step (``MeasuredArmTVQP.fused_box_step``).

    :meth:`from_path` builds the task and the limit from a path, bounds (``bounds``) and a
    gain (``task_gain``).

    Attributes:
        n, m, l: n_joints + 1, 3, 2 (n_joints + 1) (8, 3, 16 for the Rizon); joints: n_joints.
    """

    structure = "box"  # Omega diagonal, C = [I; -I] (see TVQP.structure)
    task_type = TimeScaledFlangeTask
    _jdot_with_slot = False  # a model without evaluate_pass: J_dot in a call of its own
    _rows_copy_kinematics = True  # A = [J, -w_d'(s)] is a new array

    def __init__(
        self,
        kinematics: KinematicsModel,
        task: TimeScaledFlangeTask,
        limit: PhaseRateLimit,
        theta0: ArrayLike,
        *,
        mu: float = DEFAULT_MU,
        phase_weight: float = DEFAULT_PHASE_WEIGHT,
        phase_pull: float = DEFAULT_PHASE_PULL,
        cache_size: int = 4,
        compiled_step: bool = True,
    ) -> None:
        for name, value in (("phase_weight", phase_weight), ("phase_pull", phase_pull)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        self.phase_weight, self.phase_pull = float(phase_weight), float(phase_pull)
        omega = np.r_[np.ones(limit.joints), self.phase_weight]  # diag(1, ..., 1, eps_s)
        self._step_phase_pull = self.phase_pull  # the compiled step's time-scaled rows
        super().__init__(
            kinematics,
            task,
            limit,
            limit.limit,
            theta0,
            omega,
            mu=mu,
            cache_size=cache_size,
            compiled_step=compiled_step,
        )
        self._s_meas = 0.0
        self._s_dot_cmd = 0.0

    @staticmethod
    def _rows_of(joint: JointVelocityLimit) -> PhaseRateLimit:
        """The joint box extended by 0 <= s_dot <= 1."""
        return PhaseRateLimit(joint)

    # ------------------------------------------------------------------ measurement, phase
    def set_measurement(
        self, t_meas: float, theta: ArrayLike, theta_dot_cmd: ArrayLike | None = None
    ) -> None:
        """Measured joint angles theta [rad] (n_joints,) at t_meas [s] and the joint command
        [rad/s] (n_joints,) applied from then on (None keeps it).  The phase is kept at its
        prediction s(t_meas); :meth:`set_phase` sets it.  ValueError for bad input."""
        # phase_at(t_meas): on the previous measurement's prediction (inline: once a tick)
        s_meas = self._s_meas + (float(t_meas) - self._t_meas) * self._s_dot_cmd
        super().set_measurement(t_meas, theta, theta_dot_cmd)
        self._s_meas = s_meas

    def finish_measured_step(
        self, t_meas: float, t1: float, t_path: float, phase: float, s_dot: float, ran: bool
    ) -> None:
        """:meth:`.arm_problem.MeasuredArmTVQP.finish_measured_step` with the phase set as
        :meth:`set_phase` sets it (phase [s] and s_dot in [0, 1]: the caller's)."""
        super().finish_measured_step(t_meas, t1, t_path, phase, s_dot, ran)
        self._s_meas, self._s_dot_cmd = phase, s_dot

    def set_phase(self, s: float, s_dot_cmd: float) -> None:
        """The phase s [s] at the last measurement's time and the applied rate s_dot_cmd in
        [0, 1] (ValueError otherwise)."""
        s, s_dot_cmd = float(s), float(s_dot_cmd)
        if not (math.isfinite(s) and 0.0 <= s_dot_cmd <= 1.0):
            if not math.isfinite(s):
                raise ValueError(f"s must be finite, got {s}")
            raise ValueError(f"s_dot_cmd must lie in [0, 1], got {s_dot_cmd}")
        self._s_meas, self._s_dot_cmd = s, s_dot_cmd

    @property
    def phase(self) -> tuple[float, float]:
        """(s_meas [s], s_dot_cmd) of the prediction."""
        return self._s_meas, self._s_dot_cmd

    def phase_at(self, t: float) -> float:
        """s(t) = s_meas + (t - t_meas) s_dot_cmd [s]."""
        return self._s_meas + (float(t) - self._t_meas) * self._s_dot_cmd

    def _path_time(self, t: float) -> float:
        """The path is sampled at the phase s(t)."""
        return self.phase_at(t)

    # ------------------------------------------------------------------ rows
    def _data_rows(
        self, theta: Array, slot: _Slot, ref: PathSample, t: float
    ) -> tuple[Array, Array, Array]:
        """p = [mu (theta - theta0); -w_s], A = [J, -w_d'(s)], b = k (w_d(s) - w)."""
        nj = self.joints
        if self._compiled:
            p, A, b = np.empty(self.n), np.empty((self.m, self.n)), np.empty(self.m)
            _pk.phase_data_rows(
                theta,
                self.theta0,
                self.mu,
                self.phase_pull,
                slot.w,
                slot.J,
                ref.position,
                ref.velocity,
                self.task.gain,
                p,
                A,
                b,
            )
            return p, A, b
        A, b = self.task.equality(slot.w, slot.J, ref)
        p = np.empty(self.n)
        np.subtract(theta, self.theta0, out=p[:nj])
        p[:nj] *= self.mu  # psi = mu (theta - theta0)
        p[nj] = -self.phase_pull  # -w_s
        return p, A, b

    def _rate_rows(
        self, theta: Array, slot: _Slot, ref: PathSample, y: Array, t: float
    ) -> tuple[Array, Array, Array]:
        """p_dot = [mu theta_dot; 0], A_dot = [J_dot, -w_d''(s) s_dot],
        b_dot = k (w_d'(s) s_dot - J theta_dot) along y = [theta_dot; s_dot]."""
        nj = self.joints
        theta_dot = y[:nj] if y.flags.c_contiguous else np.ascontiguousarray(y[:nj])
        jdot = self._jdot_at(theta, slot, theta_dot)
        if self._compiled:
            p_dot, A_dot, b_dot = np.empty(self.n), np.empty((self.m, self.n)), np.empty(self.m)
            _pk.phase_rate_rows(
                y,
                slot.J @ y[:nj],
                jdot,
                self.mu,
                ref.velocity,
                ref.acceleration,
                self.task.gain,
                p_dot,
                A_dot,
                b_dot,
            )
            return p_dot, A_dot, b_dot
        A_dot, b_dot = self.task.equality_rate(slot.J, jdot, ref, y)
        p_dot = np.zeros(self.n)
        np.multiply(theta_dot, self.mu, out=p_dot[:nj])  # [mu theta_dot; 0]
        return p_dot, A_dot, b_dot

    # ------------------------------------------------------------------ helpers
    def desired(self, s: float) -> PathSample:
        """The path sample at the phase s [s] (w_d, dw_d/ds, d^2 w_d/ds^2)."""
        return self._path(float(s))
