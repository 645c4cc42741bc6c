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
rows from a :class:`~.tasks.JointVelocityLimit`; this class owns the measurement, the caches and
the drift-free term, and assembles the six arrays.

Real-time notes: Omega, C and the zero rates are shared read-only arrays; the flange position,
J and the bounds are cached per theta (the solver asks for the data and then the rates at the
same instant), J_dot per (theta, y), and the path sample per t.  With a kinematics model that
offers ``evaluate_pass`` (:class:`.kinematics.ArmKinematics` does) each tick costs one
kinematics pass per evaluated theta: the pass for the data also gives J_dot(theta, y) for the
rates' y by a small contraction (:meth:`.kinematics.FlangePass.jacobian_dot`).  A model with
``evaluate`` only costs one pass for the data and one (with J_dot) for the rates.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from .joint_bounds import JointVelocityBounds
from .kinematics import FlangeKinematics
from .paths import DesiredPath, PathSample
from .problem import TVQP, Array, QPData
from .tasks import FlangePositionTask, JointVelocityLimit

__all__ = [
    "DEFAULT_MU",
    "DEFAULT_TASK_GAIN",
    "FEEDBACK_STABILITY_LIMIT",
    "CyclicMotionTVQP",
    "KinematicsModel",
]

#: Default position feedback gain k of w_dot = w_d_dot + k (w_d - w) [1/s] (not given in the
#: paper).  With the paper's noise at 1 kHz the flange error is dominated by the O(h) noise the
#: network realises in the equality rows (h |delta| ~ 3e-3 m/s), which the feedback divides by
#: k: measured max error 3.3e-5 m at k = 100, 1.8e-5 m at 200, 1.0e-5 m at 400.  200 1/s keeps
#: h k = 0.2 at 1 kHz, far inside the sampled-feedback stability limit h k < 2.
DEFAULT_TASK_GAIN = 200.0
#: The sampled task feedback e_k+1 = (1 - h k) e_k is stable for h k below this.
FEEDBACK_STABILITY_LIMIT = 2.0
#: Default weight mu of the drift-free term psi = mu (theta - theta0) (the paper: mu = 1) [1/s].
DEFAULT_MU = 1.0


class KinematicsModel(Protocol):
    """What the problem needs from the arm model (e.g. :class:`.kinematics.ArmKinematics`)."""

    n_joints: int

    def evaluate(self, q: ArrayLike, qd: ArrayLike | None = None) -> FlangeKinematics:
        """Flange position (3,), J (3, n) and, with qd, J_dot (3, n) at joint angles q (n,)."""

    # optional: evaluate_pass(q) -> an object with position (3,), jacobian (3, n) and
    # jacobian_dot(y) -> (3, n) (:class:`.kinematics.FlangePass`); used when present


def _readonly(a: Array) -> Array:
    a.flags.writeable = False
    return a


class _Slot:
    """Kinematics and bounds at one theta: w (3,), J (3, n), d (2n,), dd/dtheta (2n,) and, from
    a one-pass model, the pass (J_dot for any y) or None."""

    __slots__ = ("J", "d", "key", "kin_pass", "slope", "w")

    def __init__(
        self, key: bytes, w: Array, J: Array, d: Array, slope: Array, kin_pass: object = None
    ) -> None:
        self.key, self.w, self.J, self.d, self.slope = key, w, J, d, slope
        self.kin_pass = kin_pass


class CyclicMotionTVQP(TVQP):
    """Eq. 21 as a TVQP of eq. 2 whose data follow the measured joint angles.

    Args:
        kinematics: arm model with ``evaluate(q, qd)`` (e.g. ``ArmKinematics()``), n joints.
        task: the equality rows (:class:`~.tasks.FlangePositionTask`: path and gain k).
        limit: the inequality rows (:class:`~.tasks.JointVelocityLimit` of n joints).
        theta0: initial joint angles theta0 [rad], shape (n,): the pose the motion returns to
            (psi = mu (theta - theta0)) and the first measurement (at t = 0, at rest).
        mu: weight mu >= 0 of psi [1/s] (paper: 1).
        cache_size: number of theta's whose kinematics and bounds are kept (>= 2).

    :meth:`from_path` builds the task and the limit from a path, bounds and a gain.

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
    ) -> None:
        n = int(kinematics.n_joints)
        theta0 = np.array(theta0, dtype=float)
        if theta0.shape != (n,) or not np.isfinite(theta0).all():
            raise ValueError(f"theta0 must be a finite array of shape ({n},)")
        if not (math.isfinite(mu) and mu >= 0.0):
            raise ValueError(f"mu must be finite and >= 0, got {mu}")
        if cache_size < 2:
            raise ValueError("cache_size must be >= 2")
        if limit.n != n:
            raise ValueError(f"bounds are for {limit.n} joints, the arm has {n}")
        self.kinematics = kinematics
        self._one_pass = callable(getattr(kinematics, "evaluate_pass", None))
        self.task = task
        self.limit = limit
        self.n, self.m, self.l = n, task.m, limit.l
        self.theta0 = _readonly(theta0)
        self.mu = float(mu)
        # constant blocks (shared, read-only)
        self._Omega = _readonly(np.eye(n))  # Omega = I
        self._zero_nn = _readonly(np.zeros((n, n)))  # Omega_dot
        # measurement state
        self._t_meas = 0.0
        self._theta_meas = theta0.copy()
        self._cmd = np.zeros(n)
        # caches
        self._cache_size = int(cache_size)
        self._slots: list[_Slot] = []
        self._jdot_key: bytes = b""
        self._jdot: Array = np.zeros((task.m, n))
        self._sample_t = math.nan
        self._sample: PathSample | None = None
        self.kinematics_calls = 0  # number of kinematics passes (for profiling)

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
        cache_size: int = 4,
    ) -> CyclicMotionTVQP:
        """Eq. 21 for ``path`` with the smoothed ``bounds`` (default: the paper's limits,
        +-0.65 rad/s), feedback gain k = ``task_gain`` [1/s] and psi weight ``mu`` [1/s]."""
        task = FlangePositionTask(path, task_gain)
        limit = JointVelocityLimit(bounds if bounds is not None else JointVelocityBounds())
        return cls(kinematics, task, limit, theta0, mu=mu, cache_size=cache_size)

    @property
    def path(self) -> DesiredPath:
        """The desired path of the task."""
        return self.task.path

    @property
    def bounds(self) -> JointVelocityBounds:
        """The smoothed velocity bounds of the limit."""
        return self.limit.bounds

    @property
    def task_gain(self) -> float:
        """The task's feedback gain k [1/s]."""
        return self.task.gain

    def set_task_gain(self, gain: float) -> None:
        """Feedback gain k [1/s] for the next evaluations (the planner lowers it on late
        ticks); ValueError unless finite and >= 0."""
        self.task.set_gain(gain)

    # ------------------------------------------------------------------ measurement
    def set_measurement(
        self, t_meas: float, theta: ArrayLike, theta_dot_cmd: ArrayLike | None = None
    ) -> None:
        """Store the measured joint angles theta [rad] (n,) at t_meas [s] and the command.

        theta_dot_cmd [rad/s] (n,) is the joint velocity applied from t_meas on (normally the
        solver's current y); ``None`` keeps the previous command.  Raises ``ValueError`` for
        non-finite or mis-shaped input.
        """
        t_meas = float(t_meas)
        if not math.isfinite(t_meas):
            raise ValueError(f"t_meas must be finite, got {t_meas}")
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.n,) or not np.isfinite(theta).all():
            raise ValueError(f"theta must be a finite array of shape ({self.n},)")
        if theta_dot_cmd is not None:
            cmd = np.asarray(theta_dot_cmd, dtype=float)
            if cmd.shape != (self.n,) or not np.isfinite(cmd).all():
                raise ValueError(f"theta_dot_cmd must be a finite array of shape ({self.n},)")
            np.copyto(self._cmd, cmd)
        np.copyto(self._theta_meas, theta)
        self._t_meas = t_meas

    @property
    def t_meas(self) -> float:
        """Time of the last measurement [s]."""
        return self._t_meas

    @property
    def theta_meas(self) -> Array:
        """The last measured joint angles [rad], (n,) (a copy)."""
        return self._theta_meas.copy()

    @property
    def command(self) -> Array:
        """The joint velocity command used for the prediction [rad/s], (n,) (a copy)."""
        return self._cmd.copy()

    def theta_at(self, t: float) -> Array:
        """Predicted joint angles theta(t) = theta_meas + (t - t_meas) theta_dot_cmd [rad], (n,).

        Returns a fresh array.
        """
        dt = float(t) - self._t_meas
        if dt == 0.0:
            return self._theta_meas.copy()
        return self._theta_meas + dt * self._cmd

    # ------------------------------------------------------------------ cached evaluations
    def _slot(self, theta: Array, y: Array | None = None) -> _Slot:
        """Kinematics and bounds at theta (cached); with y, also fills the J_dot cache."""
        key = theta.tobytes()
        for slot in self._slots:
            if slot.key == key:
                return slot
        self.kinematics_calls += 1
        d, slope = self.limit.inequality(theta)
        if self._one_pass:  # one pass: J_dot for any y comes from it
            fp = self.kinematics.evaluate_pass(theta)  # fresh buffers: handed-out arrays stay
            slot = _Slot(key, fp.position, fp.jacobian, d, slope, fp)
        else:
            if y is not None:
                fk = self.kinematics.evaluate(theta, y)
                self._jdot_key = key + y.tobytes()
                self._jdot = fk.jacobian_dot
            else:
                fk = self.kinematics.evaluate(theta)
            slot = _Slot(key, fk.position, fk.jacobian, d, slope)
        if len(self._slots) >= self._cache_size:
            self._slots.pop(0)
        self._slots.append(slot)
        return slot

    def _jdot_at(self, theta: Array, slot: _Slot, y: Array) -> Array:
        jkey = slot.key + y.tobytes()
        if jkey != self._jdot_key:
            if slot.kin_pass is not None:  # a contraction, no kinematics pass
                self._jdot = slot.kin_pass.jacobian_dot(y)
            else:
                self.kinematics_calls += 1
                self._jdot = self.kinematics.evaluate(theta, y).jacobian_dot
            self._jdot_key = jkey
        return self._jdot

    def _path(self, t: float) -> PathSample:
        if t != self._sample_t or self._sample is None:
            self._sample = self.task.path.sample(t)
            self._sample_t = t
        return self._sample

    # ------------------------------------------------------------------ TVQP interface
    def data(self, t: float) -> QPData:
        """Omega, p, A, b, C, d of eq. 2/21 at t [s], on the predicted theta(t)."""
        theta = self.theta_at(t)
        slot = self._slot(theta)
        A, b = self.task.equality(slot.w, slot.J, self._path(t))  # w_dot = w_d_dot + k e
        p = self.mu * (theta - self.theta0)  # psi = mu (theta - theta0)
        return QPData(Omega=self._Omega, p=p, A=A, b=b, C=self.limit.C, d=slot.d)

    def rates(self, t: float, y: Array) -> QPData:
        """Time derivatives of the data at t [s] along theta_dot = y [rad/s] (n,)."""
        y = np.asarray(y, dtype=float)
        if not np.isfinite(y).all():  # never raise inside the solver loop: NaN rates instead
            nan_n, nan_l = np.full(self.n, math.nan), np.full(self.l, math.nan)
            return QPData(
                self._zero_nn,
                nan_n,
                np.full((self.m, self.n), math.nan),
                np.full(self.m, math.nan),
                self.limit.C_dot,
                nan_l,
            )
        theta = self.theta_at(t)
        slot = self._slot(theta, y)
        jdot = self._jdot_at(theta, slot, y)
        A_dot, b_dot = self.task.equality_rate(slot.J, jdot, self._path(t), y)
        d_dot = self.limit.inequality_rate(slot.slope, y)
        return QPData(
            Omega=self._zero_nn, p=self.mu * y, A=A_dot, b=b_dot, C=self.limit.C_dot, d=d_dot
        )

    # ------------------------------------------------------------------ helpers
    def flange_position(self, theta: ArrayLike) -> Array:
        """Flange position w(theta) [m], (3,) (uses the cache)."""
        theta = np.asarray(theta, dtype=float)
        return self._slot(theta).w.copy()

    def desired(self, t: float) -> PathSample:
        """The desired flange position, velocity and acceleration at t [s]."""
        return self._path(float(t))

    def velocity_bounds(self, theta: ArrayLike) -> tuple[Array, Array]:
        """The smoothed bounds (d^-, d^+) [rad/s], each (n,), at theta [rad] (n,) (the limit's
        own evaluation: no kinematics pass)."""
        return self.limit.box(self.limit.inequality(np.asarray(theta, dtype=float))[0])
