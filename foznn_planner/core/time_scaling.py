# SPDX-License-Identifier: Apache-2.0
"""Online time scaling of the cyclic-motion TVQP: a path faster than the joint limits allow
slows down instead of leaving the curve (issue 12).

Eq. 21 asks J theta_dot = w_d_dot + k (w_d - w) with d^- <= theta_dot <= d^+.  When the path is
faster than the bounds allow, that equality has no solution: every QP re-initialisation fails,
and the feedback k (w_d - w) keeps the problem infeasible once the flange has fallen behind.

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
the measurement, the phase and the caches and assembles the six arrays.
:class:`~.cyclic_motion.CyclicMotionTVQP` (eq. 21) is unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .cyclic_motion import DEFAULT_MU, DEFAULT_TASK_GAIN, KinematicsModel
from .joint_bounds import JointVelocityBounds
from .paths import DesiredPath, PathSample
from .problem import TVQP, Array, QPData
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


def _readonly(a: Array) -> Array:
    a.flags.writeable = False
    return a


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
        self.C = _readonly(np.vstack((np.eye(n), -np.eye(n))))  # C = [I; -I]
        self.C_dot = _readonly(np.zeros((2 * n, n)))
        self._zero = _readonly(np.zeros(2 * n))
        bounds = limit.bounds
        flat = np.concatenate((bounds.velocity_upper, -bounds.velocity_lower))
        self._d_flat = _readonly(self._extend(flat, np.zeros(2 * nj))[0])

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
        return d, slope

    def inequality(self, theta: Array) -> tuple[Array, Array]:
        """(d (2 (n_joints + 1),) [rad/s; 1/1], dd/dtheta diagonal (same shape) [1/s]) at joint
        angles theta [rad] (n_joints,); shared read-only constants away from every buffer."""
        if self.limit.bounds.is_flat(theta):
            return self._d_flat, self._zero
        return self._extend(*self.limit.inequality(theta))

    def inequality_rate(self, slope: Array, y: Array) -> Array:
        """d_dot = (dd/dtheta) theta_dot (2 (n_joints + 1),) along y = [theta_dot; s_dot]."""
        if slope is self._zero:
            return self._zero
        return slope * np.concatenate((y, y))

    def box(self, d: Array) -> tuple[Array, Array]:
        """The joint bounds (d^-, d^+) [rad/s], each (n_joints,), of a right-hand side d."""
        nj, n = self.joints, self.n
        return -d[n : n + nj], d[:nj].copy()


class _Slot:
    __slots__ = ("J", "d", "key", "kin_pass", "slope", "w")

    def __init__(self, key: bytes, w: Array, J: Array, d: Array, slope: Array, kp: object) -> None:
        self.key, self.w, self.J, self.d, self.slope, self.kin_pass = key, w, J, d, slope, kp


class TimeScaledTVQP(TVQP):
    """The time-scaled cyclic-motion TVQP (module docstring) in the form of eq. 2.

    Args:
        kinematics: arm model (n joints); ``evaluate_pass`` is used when present.
        task: the equality rows (:class:`TimeScaledFlangeTask`).
        limit: the inequality rows (:class:`PhaseRateLimit`).
        theta0: start pose [rad] (n,) (psi = mu (theta - theta0), the first measurement).
        mu: psi weight [1/s]; phase_weight: eps_s > 0; phase_pull: w_s > 0.
        cache_size: theta's whose kinematics and bounds are kept (>= 2).

    Attributes:
        n, m, l: n_joints + 1, 3, 2 (n_joints + 1) (8, 3, 16 for the Rizon); joints: n_joints.
    """

    structure = "box"  # Omega diagonal, C = [I; -I] (see TVQP.structure)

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
    ) -> None:
        nj = int(kinematics.n_joints)
        theta0 = np.array(theta0, dtype=float)
        if theta0.shape != (nj,) or not np.isfinite(theta0).all():
            raise ValueError(f"theta0 must be a finite array of shape ({nj},)")
        for name, value in (("phase_weight", phase_weight), ("phase_pull", phase_pull)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not (math.isfinite(mu) and mu >= 0.0):
            raise ValueError(f"mu must be finite and >= 0, got {mu}")
        if limit.joints != nj:
            raise ValueError(f"bounds are for {limit.joints} joints, the arm has {nj}")
        if cache_size < 2:
            raise ValueError("cache_size must be >= 2")
        self.kinematics = kinematics
        self._one_pass = callable(getattr(kinematics, "evaluate_pass", None))
        self.task, self.limit = task, limit
        self.joints = nj
        self.n, self.m, self.l = nj + 1, task.m, limit.l
        self.theta0 = _readonly(theta0)
        self.mu = float(mu)
        self.phase_weight, self.phase_pull = float(phase_weight), float(phase_pull)
        n = self.n
        self._Omega = _readonly(np.diag(np.r_[np.ones(nj), self.phase_weight]))
        self._zero_nn = _readonly(np.zeros((n, n)))
        self._t_meas = 0.0
        self._theta_meas = theta0.copy()
        self._cmd = np.zeros(nj)
        self._s_meas = 0.0
        self._s_dot_cmd = 0.0
        self._cache_size = int(cache_size)
        self._slots: list[_Slot] = []
        self._jdot_key = b""
        self._jdot = np.zeros((3, nj))
        self._sample_s = math.nan
        self._sample: PathSample | None = None
        self.kinematics_calls = 0

    @classmethod
    def from_path(
        cls,
        kinematics: KinematicsModel,
        path: DesiredPath,
        theta0: ArrayLike,
        *,
        bounds: JointVelocityBounds | None = None,
        mu: float = DEFAULT_MU,
        task_gain: float = DEFAULT_TASK_GAIN,
        phase_weight: float = DEFAULT_PHASE_WEIGHT,
        phase_pull: float = DEFAULT_PHASE_PULL,
        cache_size: int = 4,
    ) -> TimeScaledTVQP:
        """The time-scaled problem for ``path`` with the smoothed ``bounds`` (default: the
        paper's limits, +-0.65 rad/s), gain k [1/s], psi weight mu [1/s]."""
        task = TimeScaledFlangeTask(path, task_gain)
        joint = JointVelocityLimit(bounds if bounds is not None else JointVelocityBounds())
        return cls(
            kinematics,
            task,
            PhaseRateLimit(joint),
            theta0,
            mu=mu,
            phase_weight=phase_weight,
            phase_pull=phase_pull,
            cache_size=cache_size,
        )

    # ------------------------------------------------------------------ properties
    @property
    def path(self) -> DesiredPath:
        """The desired path (sampled at the phase s)."""
        return self.task.path

    @property
    def bounds(self) -> JointVelocityBounds:
        """The smoothed joint-velocity bounds."""
        return self.limit.limit.bounds

    @property
    def task_gain(self) -> float:
        """The feedback gain k [1/s]."""
        return self.task.gain

    def set_task_gain(self, gain: float) -> None:
        """Feedback gain k [1/s] for the next evaluations (ValueError unless finite >= 0)."""
        self.task.set_gain(gain)

    # ------------------------------------------------------------------ measurement, phase
    def set_measurement(
        self, t_meas: float, theta: ArrayLike, theta_dot_cmd: ArrayLike | None = None
    ) -> None:
        """Measured joint angles theta [rad] (n_joints,) at t_meas [s] and the joint command
        [rad/s] (n_joints,) applied from then on (None keeps it).  The phase is kept at its
        prediction s(t_meas); :meth:`set_phase` sets it.  ValueError for bad input."""
        t_meas = float(t_meas)
        if not math.isfinite(t_meas):
            raise ValueError(f"t_meas must be finite, got {t_meas}")
        theta = np.asarray(theta, dtype=float)
        nj = self.joints
        if theta.shape != (nj,) or not np.isfinite(theta).all():
            raise ValueError(f"theta must be a finite array of shape ({nj},)")
        if theta_dot_cmd is not None:
            cmd = np.asarray(theta_dot_cmd, dtype=float)
            if cmd.shape != (nj,) or not np.isfinite(cmd).all():
                raise ValueError(f"theta_dot_cmd must be a finite array of shape ({nj},)")
            np.copyto(self._cmd, cmd)
        self._s_meas = self.phase_at(t_meas)
        np.copyto(self._theta_meas, theta)
        self._t_meas = t_meas

    def set_phase(self, s: float, s_dot_cmd: float) -> None:
        """The phase s [s] at the last measurement's time and the applied rate s_dot_cmd in
        [0, 1] (ValueError otherwise)."""
        s, s_dot_cmd = float(s), float(s_dot_cmd)
        if not math.isfinite(s):
            raise ValueError(f"s must be finite, got {s}")
        if not 0.0 <= s_dot_cmd <= 1.0:
            raise ValueError(f"s_dot_cmd must lie in [0, 1], got {s_dot_cmd}")
        self._s_meas, self._s_dot_cmd = s, s_dot_cmd

    @property
    def t_meas(self) -> float:
        """Time of the last measurement [s]."""
        return self._t_meas

    @property
    def theta_meas(self) -> Array:
        """The last measured joint angles [rad] (n_joints,) (a copy)."""
        return self._theta_meas.copy()

    @property
    def command(self) -> Array:
        """The joint command of the prediction [rad/s] (n_joints,) (a copy)."""
        return self._cmd.copy()

    @property
    def phase(self) -> tuple[float, float]:
        """(s_meas [s], s_dot_cmd) of the prediction."""
        return self._s_meas, self._s_dot_cmd

    def theta_at(self, t: float) -> Array:
        """theta(t) = theta_meas + (t - t_meas) theta_dot_cmd [rad] (n_joints,), fresh."""
        dt = float(t) - self._t_meas
        if dt == 0.0:
            return self._theta_meas.copy()
        return self._theta_meas + dt * self._cmd

    def phase_at(self, t: float) -> float:
        """s(t) = s_meas + (t - t_meas) s_dot_cmd [s]."""
        return self._s_meas + (float(t) - self._t_meas) * self._s_dot_cmd

    # ------------------------------------------------------------------ caches
    def _slot(self, theta: Array) -> _Slot:
        key = theta.tobytes()
        for slot in self._slots:
            if slot.key == key:
                return slot
        self.kinematics_calls += 1
        d, slope = self.limit.inequality(theta)
        if self._one_pass:
            fp = self.kinematics.evaluate_pass(theta)  # type: ignore[attr-defined]
            slot = _Slot(key, fp.position, fp.jacobian, d, slope, fp)
        else:
            fk = self.kinematics.evaluate(theta)
            slot = _Slot(key, fk.position, fk.jacobian, d, slope, None)
        if len(self._slots) >= self._cache_size:
            self._slots.pop(0)
        self._slots.append(slot)
        return slot

    def _jdot_at(self, theta: Array, slot: _Slot, theta_dot: Array) -> Array:
        jkey = slot.key + theta_dot.tobytes()
        if jkey != self._jdot_key:
            if slot.kin_pass is not None:
                self._jdot = slot.kin_pass.jacobian_dot(theta_dot)  # type: ignore[attr-defined]
            else:
                self.kinematics_calls += 1
                self._jdot = self.kinematics.evaluate(theta, theta_dot).jacobian_dot
            self._jdot_key = jkey
        return self._jdot

    def _path(self, s: float) -> PathSample:
        if s != self._sample_s or self._sample is None:
            self._sample = self.task.path.sample(s)
            self._sample_s = s
        return self._sample

    # ------------------------------------------------------------------ TVQP interface
    def data(self, t: float) -> QPData:
        """Omega, p, A, b, C, d at t [s] on the predicted theta(t) and s(t)."""
        theta = self.theta_at(t)
        slot = self._slot(theta)
        A, b = self.task.equality(slot.w, slot.J, self._path(self.phase_at(t)))
        p = np.empty(self.n)
        np.subtract(theta, self.theta0, out=p[: self.joints])
        p[: self.joints] *= self.mu  # psi = mu (theta - theta0)
        p[self.joints] = -self.phase_pull  # -w_s
        return QPData(Omega=self._Omega, p=p, A=A, b=b, C=self.limit.C, d=slot.d)

    def rates(self, t: float, y: Array) -> QPData:
        """Time derivatives of the data at t [s] along y = [theta_dot; s_dot] (n_joints + 1,)."""
        y = np.asarray(y, dtype=float)
        nj = self.joints
        if not np.isfinite(y).all():  # never raise inside the solver loop: NaN rates
            nan = math.nan
            return QPData(
                self._zero_nn,
                np.full(self.n, nan),
                np.full((self.m, self.n), nan),
                np.full(self.m, nan),
                self.limit.C_dot,
                np.full(self.l, nan),
            )
        theta = self.theta_at(t)
        slot = self._slot(theta)
        theta_dot = y[:nj] if y.flags.c_contiguous else np.ascontiguousarray(y[:nj])
        jdot = self._jdot_at(theta, slot, theta_dot)
        A_dot, b_dot = self.task.equality_rate(slot.J, jdot, self._path(self.phase_at(t)), y)
        p_dot = np.zeros(self.n)
        np.multiply(theta_dot, self.mu, out=p_dot[:nj])  # [mu theta_dot; 0]
        d_dot = self.limit.inequality_rate(slot.slope, y)
        return QPData(Omega=self._zero_nn, p=p_dot, A=A_dot, b=b_dot, C=self.limit.C_dot, d=d_dot)

    # ------------------------------------------------------------------ helpers
    def flange_position(self, theta: ArrayLike) -> Array:
        """Flange position w(theta) [m] (3,) (cached)."""
        return self._slot(np.asarray(theta, dtype=float)).w.copy()

    def desired(self, s: float) -> PathSample:
        """The path sample at the phase s [s] (w_d, dw_d/ds, d^2 w_d/ds^2)."""
        return self._path(float(s))

    def velocity_bounds(self, theta: ArrayLike) -> tuple[Array, Array]:
        """The smoothed joint bounds (d^-, d^+) [rad/s], each (n_joints,), at theta [rad]."""
        joint = self.limit.limit
        return joint.box(joint.inequality(np.asarray(theta, dtype=float))[0])
