# SPDX-License-Identifier: Apache-2.0
"""The shared part of the arm TVQPs whose data follow measured joint angles (pure core).

:class:`~.cyclic_motion.CyclicMotionTVQP` (eq. 21), :class:`~.time_scaling.TimeScaledTVQP`
(eq. 21 with the path phase rate as a variable) and :class:`~.pose_task.PoseMotionTVQP` (eq. 21
with m = 6) differ only in their rows; :class:`MeasuredArmTVQP` owns what they share:

* the measurement: theta_meas [rad] at t_meas [s] and the joint command theta_dot_cmd [rad/s]
  applied from then on, with the prediction

      theta(t) = theta_meas + (t - t_meas) theta_dot_cmd,

* the caches: kinematics (w (3,), J (3, n_joints), a one-pass model's
  :class:`~.kinematics.FlangePass`) and bounds (d, dd/dtheta) per theta, J_dot per
  (theta, theta_dot), the path sample per path time,
* the box structure of eq. 2 they all keep: Omega = diag(omega) constant, C = [I; -I], so
  Omega_dot = 0 and C_dot = 0, and the drift-free term psi = mu (theta - theta0) (p_dot =
  mu theta_dot),
* the template of ``data`` / ``rates``: predict theta, look the slot up, sample the path, then
  the subclass's rows (:meth:`MeasuredArmTVQP._data_rows`, :meth:`MeasuredArmTVQP._rate_rows`).

Real-time path: with numba (``_problem_kernels.AVAILABLE``) the prediction with the flat-bounds
test and the row assembly run in the compiled kernels of :mod:`._problem_kernels` (the same
operations in the same order as the numpy expressions, so the same bits); without it, or with
``FOZNN_PURE_NUMPY=1``, the rows come from the task objects in numpy.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Generic, Protocol, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from . import _problem_kernels as _pk
from ._kernels import bind_overload, plain_vector
from .joint_bounds import JointVelocityBounds
from .kinematics import FlangeKinematics
from .paths import CompiledForm, DesiredPath, PathSample, path_sample_of_rows
from .problem import TVQP, Array, QPData, readonly
from .tasks import FlangePositionTask, JointVelocityLimit

__all__ = [
    "DEFAULT_MU",
    "DEFAULT_TASK_GAIN",
    "KinematicsModel",
    "LastSample",
    "MeasuredArmTVQP",
]

#: Default position feedback gain k of w_dot = w_d_dot + k (w_d - w) [1/s] (not given in the
#: paper).  With the paper's noise at 1 kHz the flange error is dominated by the O(h) noise the
#: network realises in the equality rows (h |delta| ~ 3e-3 m/s), which the feedback divides by
#: k: measured max error 3.3e-5 m at k = 100, 1.8e-5 m at 200, 1.0e-5 m at 400.  200 1/s keeps
#: h k = 0.2 at 1 kHz, far inside the sampled-feedback stability limit h k < 2.
DEFAULT_TASK_GAIN = 200.0
#: Default weight mu of the drift-free term psi = mu (theta - theta0) (the paper: mu = 1) [1/s].
DEFAULT_MU = 1.0


class KinematicsModel(Protocol):
    """What the problem needs from the arm model (e.g. :class:`.kinematics.ArmKinematics`)."""

    n_joints: int

    def evaluate(self, q: ArrayLike, qd: ArrayLike | None = None) -> FlangeKinematics:
        """Flange position (3,), J (3, n) and, with qd, J_dot (3, n) at joint angles q (n,)."""

    # optional: evaluate_pass(q) -> an object with position (3,), jacobian (3, n) and
    # jacobian_dot(y) -> (3, n) (:class:`.kinematics.FlangePass`); used when present


def finite_vector(value: ArrayLike, size: int, name: str) -> Array:
    """``value`` as a float64 array; ValueError unless it is finite and of shape (size,)."""
    vector = np.asarray(value, dtype=float)
    if vector.shape != (size,) or not _pk.vector_all_finite(vector):
        raise ValueError(f"{name} must be a finite array of shape ({size},)")
    return vector


SampleT = TypeVar("SampleT")


class LastSample(Generic[SampleT]):
    """A one-entry cache of a reference sampled in time: ``at(t)`` returns ``sample(t)``,
    computed again only when t [s] differs from the last call's; :meth:`hold` gives it a
    sample computed elsewhere (``from_rows`` makes the sample of a copy of its rows)."""

    __slots__ = ("_from_rows", "_rows", "_sample", "_t", "_value")

    def __init__(
        self,
        sample: Callable[[float], SampleT],
        from_rows: Callable[[Array], SampleT] | None = None,
    ) -> None:
        self._sample, self._from_rows = sample, from_rows
        self._t = math.nan  # never equal: the first call computes
        self._value: SampleT | None = None
        self._rows: Array | None = None

    def at(self, t: float) -> SampleT:
        """sample(t), cached for the last t."""
        if t != self._t:
            self._value = self._sample(t)
            self._t = t
        elif self._value is None:  # held rows (hold): their copy, made on the first ask
            assert self._from_rows is not None and self._rows is not None
            self._value = self._from_rows(self._rows.copy())
        return self._value  # type: ignore[return-value]  # set by the first call

    def held(self, t: float) -> Array | None:
        """The rows :meth:`hold` gave for t [s] (read-only use: the owner refills them), or
        None (another t, or no rows held)."""
        return self._rows if t == self._t and self._value is None else None

    def hold(self, t: float, rows: Array) -> None:
        """The sample at t [s] is in ``rows``, a buffer its owner refills later (needs
        ``from_rows``): :meth:`at` copies it when first asked."""
        self._t, self._value, self._rows = t, None, rows


class _Slot:
    """Kinematics and bounds at one theta: w (3,), J (3, n_joints), d (l,), dd/dtheta (l,)
    and, from a one-pass model, the pass (J_dot for any theta_dot) or None."""

    __slots__ = ("J", "d", "key", "kin_pass", "slope", "w")

    def __init__(
        self, key: bytes, w: Array, J: Array, d: Array, slope: Array, kin_pass: object = None
    ) -> None:
        self.key, self.w, self.J, self.d, self.slope = key, w, J, d, slope
        self.kin_pass = kin_pass


class MeasuredArmTVQP(TVQP):
    """An arm TVQP of eq. 2 whose data follow the measured joint angles (module docstring).

    Args:
        kinematics: arm model with ``evaluate(q, qd)`` (``evaluate_pass`` used when present),
            n_joints joints.
        task: the equality rows (a :class:`~.tasks.FlangePositionTask` or a subclass).
        limit: the inequality rows: ``n`` variables, ``l`` = 2 n rows, ``C``, ``C_dot``,
            ``inequality(theta)``, ``inequality_rate(slope, y)``, ``flat_rows()``.
        joint_limit: the joint box of ``limit`` (:class:`~.tasks.JointVelocityLimit`).
        theta0: initial joint angles theta0 [rad], (n_joints,): the pose the motion returns to
            (psi = mu (theta - theta0)) and the first measurement (at t = 0, at rest).
        omega_diagonal: the constant diagonal of Omega, (n,).
        mu: weight mu >= 0 of psi [1/s] (paper: 1).
        cache_size: number of theta's whose kinematics and bounds are kept (>= 2).

    Attributes:
        n, m, l: variables, equality rows, inequality rows; joints: n_joints; theta0; mu;
        task; limit; joint_limit; kinematics; kinematics_calls: kinematics passes so far.
    """

    structure = "box"  # Omega diagonal, C = [I; -I] (see TVQP.structure)
    #: the equality rows :meth:`from_path` builds
    task_type: type[FlangePositionTask] = FlangePositionTask
    #: a model without ``evaluate_pass`` computes J_dot in the rates' kinematics call when the
    #: theta is new (True) or in a call of its own (False)
    _jdot_with_slot = True
    #: the numpy rows copy the kinematics (J, w) into their own arrays (True) or hand J out
    #: as A (False); the compiled rows always copy.  Only when nothing hands the pass's arrays
    #: out are the buffers of an evicted slot's pass refilled for the next theta.
    _rows_copy_kinematics = False

    def __init__(
        self,
        kinematics: KinematicsModel,
        task: FlangePositionTask,
        limit: JointVelocityLimit,
        joint_limit: JointVelocityLimit,
        theta0: ArrayLike,
        omega_diagonal: Array,
        *,
        mu: float,
        cache_size: int,
        compiled_step: bool = False,
    ) -> None:
        joints = int(kinematics.n_joints)
        theta0 = np.array(theta0, dtype=float)
        if theta0.shape != (joints,) or not np.isfinite(theta0).all():
            raise ValueError(f"theta0 must be a finite array of shape ({joints},)")
        if not (math.isfinite(mu) and mu >= 0.0):
            raise ValueError(f"mu must be finite and >= 0, got {mu}")
        if cache_size < 2:
            raise ValueError("cache_size must be >= 2")
        if joint_limit.n != joints:
            raise ValueError(f"bounds are for {joint_limit.n} joints, the arm has {joints}")
        self.kinematics = kinematics
        self._one_pass = callable(getattr(kinematics, "evaluate_pass", None))
        self.task, self.limit, self.joint_limit = task, limit, joint_limit
        self.joints = joints
        self.n, self.m, self.l = limit.n, task.m, limit.l
        self.theta0 = readonly(theta0)
        self.mu = float(mu)
        n = self.n
        # constant blocks (shared, read-only): Omega and Omega_dot = 0
        self._Omega = readonly(np.diag(np.asarray(omega_diagonal, dtype=float)))
        self._zero_nn = readonly(np.zeros((n, n)))
        # measurement state
        self._t_meas = 0.0
        self._theta_meas = theta0.copy()
        self._cmd = np.zeros(joints)
        # caches
        self._cache_size = int(cache_size)
        self._slots: list[_Slot] = []
        self._jdot_key: bytes = b""
        self._jdot: Array = np.zeros((3, joints))
        self._path_sample = LastSample(task.path.sample, path_sample_of_rows)
        self._desired_buf = np.zeros(3)  # (desired_position of a sample of another layout)
        # a path with a compiled form (the clover, the circle, a live target's piece) is
        # sampled inside the compiled step (fused_box_step)
        self._compiled_path = task.path.compiled_form() if _pk.AVAILABLE else None
        self.kinematics_calls = 0  # number of kinematics passes (for profiling)
        # the compiled paths: the prediction and slot look-up (a one-pass model), the rows
        # (the subclass's own task type; see _data_rows / _rate_rows)
        bounds = joint_limit.bounds
        self._flat_lower, self._flat_upper = bounds.eta1, bounds.eta2
        self._compiled_slot = _pk.AVAILABLE and self._one_pass
        self._compiled = _pk.AVAILABLE and type(task) is self.task_type
        self._recycle_passes = self._compiled_slot and (
            self._compiled or self._rows_copy_kinematics
        )
        self._theta_buf = np.zeros(joints)
        # the slot of the last compiled prediction and its t (data then rates at one t)
        self._last_t = math.nan
        self._last_slot: _Slot | None = None
        # the compiled step's pass at _last_t, made a slot only when asked (_fused_slot)
        self._fused_pending = False
        self._fused = self._fused_buffers() if compiled_step else None

    @classmethod
    def from_path(
        cls,
        kinematics: KinematicsModel,
        path: DesiredPath,
        theta0: ArrayLike,
        *,
        bounds: JointVelocityBounds | None = None,
        task_gain: float = DEFAULT_TASK_GAIN,
        **options: float,
    ) -> MeasuredArmTVQP:
        """The problem for ``path`` with the smoothed ``bounds`` (default: the paper's limits,
        +-0.65 rad/s) and feedback gain k = ``task_gain`` [1/s]; ``options`` are the
        constructor's keyword arguments (mu [1/s], cache_size, ...)."""
        return cls.with_task(kinematics, cls.task_type(path, task_gain), theta0, bounds, **options)

    @classmethod
    def with_task(
        cls,
        kinematics: KinematicsModel,
        task: FlangePositionTask,
        theta0: ArrayLike,
        bounds: JointVelocityBounds | None = None,
        **options: float,
    ) -> MeasuredArmTVQP:
        """The problem of the equality rows ``task`` with the inequality rows of the smoothed
        ``bounds`` (default: the paper's limits, +-0.65 rad/s); ``options`` as in from_path."""
        joint = JointVelocityLimit(bounds if bounds is not None else JointVelocityBounds())
        return cls(kinematics, task, cls._rows_of(joint), theta0, **options)

    @staticmethod
    def _rows_of(joint: JointVelocityLimit) -> JointVelocityLimit:
        """The inequality rows of this problem around the joint box (the box itself)."""
        return joint

    # ------------------------------------------------------------------ properties
    @property
    def path(self) -> DesiredPath:
        """The desired path of the task."""
        return self.task.path

    @property
    def bounds(self) -> JointVelocityBounds:
        """The smoothed joint-velocity bounds."""
        return self.joint_limit.bounds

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
        """Store the measured joint angles theta [rad] (n_joints,) at t_meas [s] and the command.

        theta_dot_cmd [rad/s] (n_joints,) is the joint velocity applied from t_meas on
        (normally the solver's current y); ``None`` keeps the previous command.  Raises
        ``ValueError`` for non-finite or mis-shaped input.
        """
        t_meas = float(t_meas)
        if not math.isfinite(t_meas):
            raise ValueError(f"t_meas must be finite, got {t_meas}")
        if _pk.AVAILABLE and theta_dot_cmd is not None:  # the tick's call: one compiled copy
            theta, cmd = np.asarray(theta, dtype=float), np.asarray(theta_dot_cmd, dtype=float)
            shape = (self.joints,)
            if theta.shape == cmd.shape == shape and _pk.store_measurement(
                theta, cmd, self._theta_meas, self._cmd
            ):
                self._t_meas = t_meas
                self._last_slot, self._fused_pending = None, False
                return
            # a bad input: the checks below name it
        theta = finite_vector(theta, self.joints, "theta")
        if theta_dot_cmd is not None:
            np.copyto(self._cmd, finite_vector(theta_dot_cmd, self.joints, "theta_dot_cmd"))
        np.copyto(self._theta_meas, theta)
        self._t_meas = t_meas
        self._last_slot, self._fused_pending = None, False

    @property
    def t_meas(self) -> float:
        """Time of the last measurement [s]."""
        return self._t_meas

    @property
    def theta_meas(self) -> Array:
        """The last measured joint angles [rad], (n_joints,) (a copy)."""
        return self._theta_meas.copy()

    @property
    def command(self) -> Array:
        """The joint velocity command used for the prediction [rad/s], (n_joints,) (a copy)."""
        return self._cmd.copy()

    def theta_at(self, t: float) -> Array:
        """Predicted joint angles theta(t) = theta_meas + (t - t_meas) theta_dot_cmd [rad],
        (n_joints,).  Returns a fresh array."""
        dt = float(t) - self._t_meas
        if dt == 0.0:
            return self._theta_meas.copy()
        return self._theta_meas + dt * self._cmd

    def _path_time(self, t: float) -> float:
        """The time at which the path is sampled for the data at t [s] (t itself here)."""
        return t

    # ------------------------------------------------------------------ cached evaluations
    def _predicted_slot(self, t: float) -> tuple[Array, _Slot]:
        """(theta(t), its slot) on the compiled path: theta in a reused buffer (valid until
        the next call), the flat-bounds test fused into the prediction; the same t as the
        last call (the rates after the data) reuses both."""
        theta = self._theta_buf
        if t == self._last_t:
            if self._last_slot is not None:
                return theta, self._last_slot
            if self._fused_pending:
                self._last_slot = slot = self._fused_slot()
                return theta, slot
        self._fused_pending = False
        flat = _pk.predict_theta(
            self._theta_meas,
            self._cmd,
            float(t) - self._t_meas,
            self._flat_lower,
            self._flat_upper,
            theta,
        )
        key = theta.tobytes()
        self._last_t = t
        for slot in self._slots:
            if slot.key == key:
                self._last_slot = slot
                return theta, slot
        self.kinematics_calls += 1
        d, slope = self.limit.flat_rows() if flat else self.limit.inequality(theta)
        full = len(self._slots) >= self._cache_size
        # the oldest slot's pass is refilled when no array of it was handed out
        buffers = self._slots[0].kin_pass if full and self._recycle_passes else None
        fp = self.kinematics.evaluate_pass(theta, buffers)
        slot = self._keep(_Slot(key, fp.position, fp.jacobian, d, slope, fp))
        self._last_slot = slot
        return theta, slot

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
            return self._keep(_Slot(key, fp.position, fp.jacobian, d, slope, fp))
        if y is not None:
            fk = self.kinematics.evaluate(theta, y)
            self._jdot_key = key + y.tobytes()
            self._jdot = fk.jacobian_dot
        else:
            fk = self.kinematics.evaluate(theta)
        return self._keep(_Slot(key, fk.position, fk.jacobian, d, slope))

    def _keep(self, slot: _Slot) -> _Slot:
        if len(self._slots) >= self._cache_size:
            self._slots.pop(0)
        self._slots.append(slot)
        return slot

    def _jdot_at(self, theta: Array, slot: _Slot, theta_dot: Array) -> Array:
        """J_dot (3, n_joints) at theta along theta_dot [rad/s] (n_joints,) (cached)."""
        jkey = slot.key + theta_dot.tobytes()
        if jkey != self._jdot_key:
            if slot.kin_pass is not None:  # a contraction, no kinematics pass
                self._jdot = slot.kin_pass.jacobian_dot(theta_dot)
            else:
                self.kinematics_calls += 1
                self._jdot = self.kinematics.evaluate(theta, theta_dot).jacobian_dot
            self._jdot_key = jkey
        return self._jdot

    def _path(self, t: float) -> PathSample:
        """The path sample at path time t [s] (cached for the last t)."""
        return self._path_sample.at(t)

    def desired_position(self, t: float) -> Array:
        """The desired flange position [m] of ``desired(t)`` (path time t [s]), (3,) float64
        and C-ordered, for reading only and valid until the next step: the compiled step's
        sample at t in place (no copy), else the sample's own array (copied into a buffer of
        the problem's when it is of another layout)."""
        fused = self._fused
        if fused is not None and self._path_sample.held(t) is not None:
            return fused.sample_rows.position
        position = self._path(float(t)).position
        if plain_vector(position):
            return position
        np.copyto(self._desired_buf, position)
        return self._desired_buf

    # ------------------------------------------------------------------ TVQP interface
    def data(self, t: float) -> QPData:
        """Omega, p, A, b, C, d of eq. 2 at t [s], on the predicted theta(t)."""
        if self._compiled_slot:
            theta, slot = self._predicted_slot(t)
        else:
            theta = self.theta_at(t)
            slot = self._slot(theta)
        p, A, b = self._data_rows(theta, slot, self._path(self._path_time(t)), t)
        return QPData(Omega=self._Omega, p=p, A=A, b=b, C=self.limit.C, d=slot.d)

    def rates(self, t: float, y: Array) -> QPData:
        """Time derivatives of the data at t [s] along the primal y (n,) (its first n_joints
        entries are theta_dot [rad/s])."""
        y = np.asarray(y, dtype=float)
        if not _pk.vector_all_finite(y):  # never raise inside the solver loop: NaN rates instead
            return self._nan_rates()
        theta_dot = y[: self.joints]
        if self._compiled_slot:
            theta, slot = self._predicted_slot(t)
        else:
            theta = self.theta_at(t)
            slot = self._slot(theta, theta_dot if self._jdot_with_slot else None)
        ref = self._path(self._path_time(t))
        p_dot, A_dot, b_dot = self._rate_rows(theta, slot, ref, y, t)
        d_dot = self.limit.inequality_rate(slot.slope, y)
        return QPData(Omega=self._zero_nn, p=p_dot, A=A_dot, b=b_dot, C=self.limit.C_dot, d=d_dot)

    def _nan_rates(self) -> QPData:
        """All-NaN rates (the answer to a non-finite y)."""
        nan = math.nan
        return QPData(
            self._zero_nn,
            np.full(self.n, nan),
            np.full((self.m, self.n), nan),
            np.full(self.m, nan),
            self.limit.C_dot,
            np.full(self.l, nan),
        )

    def _data_rows(
        self, theta: Array, slot: _Slot, ref: PathSample, t: float
    ) -> tuple[Array, Array, Array]:
        """(p (n,), A (m, n), b (m,)) at theta [rad] with its slot and the path sample ref."""
        raise NotImplementedError

    def _rate_rows(
        self, theta: Array, slot: _Slot, ref: PathSample, y: Array, t: float
    ) -> tuple[Array, Array, Array]:
        """(p_dot (n,), A_dot (m, n), b_dot (m,)) along the finite primal y (n,)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ the compiled step
    #: the phase weight w_s of the time-scaled rows in the compiled step; < 0: eq. 21's rows
    _step_phase_pull = -1.0

    def _fused_buffers(self) -> _FusedStep | None:
        """The constants and buffers of :meth:`fused_box_step`, or ``None`` where it does not
        apply (no numba, a kinematics model without a compiled pass, a task type the compiled
        rows do not know)."""
        operands = getattr(self.kinematics, "compiled_pass_operands", None)
        compiled = operands() if callable(operands) and self._compiled_slot else None
        if compiled is None or not self._compiled:
            return None
        return _FusedStep(self, *compiled)

    @property
    def compiled_step(self) -> bool:
        """True when :meth:`fused_box_step` runs the compiled step (else it returns False)."""
        return self._fused is not None

    def fused_box_step(self, t1: float, state: tuple, scratch: tuple, flow: tuple) -> bool:
        """Data at t1 [s], the structured step and, if it is healthy, the rates at t1, in one
        compiled call (:func:`._problem_kernels.arm_box_step`): ``state`` and ``scratch`` are
        the solver's arguments of ``_kernels.box_step`` before the data (z, correction, goal,
        qz_rho, om0, A0) and after them (prm, eps, lam1, lam2, vec, mats, piv, smat, spiv,
        stats); they come back as ``box_step`` leaves them, with qz_rho = Q z + rho at t1
        after a healthy step.  ``flow`` = (on, t0, t1, zeta, kappa, alpha, t_c): on = 1 runs
        the solver's step 1 first, the PTC flow (``_kernels.ptc_flow``) of eps into the goal;
        on = 0 takes the goal as given.  Returns False, having run nothing the solver keeps,
        where the compiled step (or its flow) does not apply (then :meth:`data`, ``box_step``
        and :meth:`rates` do the same in turn)."""
        return self._run_fused_step(t1, state[2], flow, state[:2] + state[3:], scratch, None)

    def bound_box_step(self, state: tuple, scratch: tuple) -> Callable[..., bool] | None:
        """:meth:`fused_box_step` with the solver's arrays bound once: ``state`` = (z,
        correction, qz_rho, om0, A0) (fused_box_step's state without the goal) and
        ``scratch`` as there, arrays the solver keeps until it rebinds (a reset).  Returns
        ``step(t1, goal, flow) -> bool``, the same step as ``fused_box_step(t1, (z,
        correction, goal, qz_rho, om0, A0), scratch, flow)``, whose call passes the fixed
        arrays to the compiled kernel as one record (:class:`._problem_kernels.StepOperands`)
        instead of fifty-odd arrays; ``None`` where the compiled step does not apply."""
        fused = self._fused
        if fused is None or _pk.StepOperands is None:
            return None
        operands = _BoundOperands(fused, self._theta_meas, self._cmd, state, scratch)
        form = self._compiled_path

        def step(t1: float, goal: Array, flow: tuple) -> bool:
            return self._run_fused_step(t1, goal, flow, state, scratch, operands)

        if form is None:
            return step
        return _FormStep(self, step, operands, form, fused)

    def finish_measured_step(
        self, t_meas: float, t1: float, t_path: float, phase: float, s_dot: float, ran: bool
    ) -> None:
        """The bookkeeping of :func:`._problem_kernels.measured_step` (the measurement at
        t_meas [s] stored and the bound step to t1 [s] at path time t_path [s] run in the
        caller's compiled call; ``ran``: its kernel answered True): what
        :meth:`set_measurement` and the bound step do besides the arrays (phase [s], s_dot:
        the time-scaled problem's :meth:`~.time_scaling.TimeScaledTVQP.set_phase`)."""
        self._t_meas = t_meas
        self._path_sample.hold(t_path, self._fused.sample)  # type: ignore[union-attr]
        if ran:
            self._fused_done(t1)
        else:
            self._last_slot, self._fused_pending = None, False

    def _run_fused_step(
        self,
        t1: float,
        goal: Array,
        flow: tuple,
        state: tuple,
        scratch: tuple,
        operands: _BoundOperands | None,
    ) -> bool:
        """The compiled step (:meth:`fused_box_step`; state without the goal), through the
        packed kernel where ``operands`` bind the arrays and the path sample is plain."""
        fused = self._fused
        if fused is None:
            return False
        t_path = self._path_time(t1)
        form = self._compiled_path
        in_call = form is not None and math.isfinite(t_path)
        if form is not None and in_call:  # a path with a compiled form: sampled in the call
            ref = fused.sample_rows  # (the rows of fused.sample)
            t_sample = t_path - form.shift
            path = (form.kind, t_sample, form.period, form.size, form.frame, fused.sample)
            plain = True
        else:
            ref = self._path(t_path)
            path = fused.no_path
            # the problem's own arrays keep their types; a path sample's arrays are checked
            # (a path of another make goes through numba's dispatch, which types them)
            plain = _plain_vectors(ref)
        if self._step_orients:
            self._step_orientation(t1, fused.orientation)
        dt, mu, gain = t1 - self._t_meas, float(self.mu), float(self.task.gain)
        if operands is not None and plain:  # the fixed arrays as one record
            packed = (
                dt,
                mu,
                gain,
                self._step_phase_pull,
                ref.position,
                ref.velocity,
                ref.acceleration,
                path,
                flow,
                goal,
                operands.native,
            )
            ok = (operands.call or operands.bind(packed))(*packed)
        else:
            args = (dt, mu, gain, self._step_phase_pull, self._theta_meas, self._cmd)
            args += (fused.constants, ref.position, ref.velocity, ref.acceleration, path, flow)
            args += (fused.orientation, fused.buffers)
            args += ((state[0], state[1], goal, state[2], state[3], state[4]), scratch)
            call = fused.call if plain else _pk.arm_box_step
            if call is None:
                call = fused.call = bind_overload(_pk.arm_box_step, *args)
            ok = call(*args)
        if in_call:  # fused.sample holds the sample at t_path now (also if not ok)
            self._path_sample.hold(t_path, fused.sample)
        return ok and self._fused_done(t1)

    def _fused_done(self, t1: float) -> bool:
        """The bookkeeping after a compiled step at t1 [s] that ran (True)."""
        self.kinematics_calls += 1
        # the data and rates at t1 of this measurement reuse the pass (no second one): its
        # slot is made when they are asked for (an unhealthy step's recovery), not every tick
        self._last_t = t1
        self._last_slot, self._fused_pending = None, True
        return True

    #: the compiled step calls :meth:`_step_orientation` (a problem with orientation rows)
    _step_orients = False

    def _step_orientation(self, t1: float, orientation: tuple) -> None:
        """Fill the compiled step's desired orientation (R_d (3, 3), omega_d (3,), alpha_d
        (3,): the first three of ``orientation``) at t1 [s]: the pose task's (which sets
        ``_step_orients``); nothing here."""

    def _fused_slot(self) -> _Slot:
        """The slot of the last compiled step's pass at theta(_last_t) (d copied: data()
        hands it out; the pass's arrays are valid until the next compiled step)."""
        fused = self._fused
        assert fused is not None
        kin_pass = fused.kin_pass
        return _Slot(
            self._theta_buf.tobytes(),
            kin_pass.position,
            kin_pass.jacobian,
            fused.rows[0].copy(),
            fused.rows[1],
            kin_pass,
        )

    # ------------------------------------------------------------------ helpers
    def flange_position(self, theta: ArrayLike) -> Array:
        """Flange position w(theta) [m], (3,) (uses the cache)."""
        return self._slot(np.asarray(theta, dtype=float)).w.copy()

    def velocity_bounds(self, theta: ArrayLike) -> tuple[Array, Array]:
        """The smoothed joint bounds (d^-, d^+) [rad/s], each (n_joints,), at theta [rad]
        (n_joints,) (the joint box's own evaluation: no kinematics pass)."""
        joint = self.joint_limit
        return joint.box(joint.inequality(np.asarray(theta, dtype=float))[0])

    def velocity_bounds_into(self, theta: Array, lower: Array, upper: Array) -> None:
        """:meth:`velocity_bounds` at theta [rad], float64 (n_joints,), written into ``lower``
        and ``upper`` [rad/s] (each (n_joints,)): one compiled call on the tick's path
        (``JointVelocityBounds.box_into``), the numpy evaluation without numba.  ValueError
        for a non-finite theta."""
        bounds = self.joint_limit.bounds
        if _pk.AVAILABLE and bounds.box_into(theta, lower, upper) != _pk.ROWS_NONFINITE:
            return
        lower[:], upper[:] = self.velocity_bounds(theta)


class _FormStep:
    """The bound step of a path with a compiled form (:meth:`MeasuredArmTVQP.bound_box_step`,
    the real-time tick's case): ``step(t1, goal, flow) -> bool``, its constants looked up
    once so that a step is the path time, one tuple and the call; ``measured_operands``: the
    record with which a caller's compiled call runs the measurement and this step itself
    (:func:`._problem_kernels.measured_step`)."""

    __slots__ = ("_at", "_fallback", "_form", "_fused", "_operands", "_problem", "_task")

    def __init__(
        self,
        problem: MeasuredArmTVQP,
        fallback: Callable[..., bool],
        operands: _BoundOperands,
        form: CompiledForm,
        fused: _FusedStep,
    ) -> None:
        self._problem, self._fallback, self._operands = problem, fallback, operands
        self._form, self._fused, self._task = form, fused, problem.task
        ref = fused.sample_rows
        # (the constants of a step, looked up here once)
        self._at = (
            problem._path_time,
            problem._path_sample.hold,
            ref.position,
            ref.velocity,
            ref.acceleration,
            form.kind,
            form.shift,
            form.period,
            form.size,
            form.frame,
            fused.sample,
        )

    def __call__(self, t1: float, goal: Array, flow: tuple) -> bool:
        problem = self._problem
        (
            path_time,
            hold,
            position,
            velocity,
            acceleration,
            kind,
            shift,
            period,
            size,
            frame,
            sample,
        ) = self._at
        t_path = path_time(t1)
        if problem._step_orients or not math.isfinite(t_path):
            return self._fallback(t1, goal, flow)
        operands = self._operands
        packed = (
            t1 - problem._t_meas,
            float(problem.mu),
            self._task.gain,
            problem._step_phase_pull,
            position,
            velocity,
            acceleration,
            (kind, t_path - shift, period, size, frame, sample),
            flow,
            goal,
            operands.native,
        )
        ok = (operands.call or operands.bind(packed))(*packed)
        hold(t_path, sample)  # the sample at t_path is in fused.sample now (also if not ok)
        return ok and problem._fused_done(t1)

    def measured_operands(self, goal: Array, flow: tuple[float, ...]) -> object | None:
        """A :class:`._problem_kernels.MeasuredStepOperands` record of this step with the
        solver's goal buffer (N,) and its compiled flow (zeta, kappa, alpha, t_c); None for
        the pose task (its orientation is filled in Python)."""
        problem, form, fused = self._problem, self._form, self._fused
        if problem._step_orients or _pk.MeasuredStepOperands is None:
            return None
        ref = fused.sample_rows
        consts = np.array(
            [float(problem.mu), problem._step_phase_pull, form.shift, form.period, form.size]
            + [float(x) for x in flow]
        )
        return _pk.make_measured_step_operands(
            self._operands.native,
            int(form.kind),
            form.frame,
            fused.sample,
            ref.position,
            ref.velocity,
            ref.acceleration,
            goal,
            consts,
        )


class _BoundOperands:
    """A :class:`._problem_kernels.StepOperands` record of one problem's compiled-step arrays
    and one solver's state and scratch (see :meth:`MeasuredArmTVQP.bound_box_step`), and the
    packed kernel bound to its types at the first step."""

    __slots__ = ("call", "native")

    def __init__(
        self, fused: _FusedStep, theta_meas: Array, command: Array, state: tuple, scratch: tuple
    ) -> None:
        self.native = _pk.make_step_operands(
            fused.constants,
            fused.orientation,
            fused.buffers,
            theta_meas,
            command,
            state,
            scratch,
        )
        self.call: Callable[..., bool] | None = None

    def bind(self, packed: tuple) -> Callable[..., bool]:
        """``arm_box_step_packed`` bound to the types of its arguments ``packed`` (the
        record's among them), kept in :attr:`call` for the next steps."""
        self.call = bind_overload(_pk.arm_box_step_packed, *packed)
        return self.call


def _plain_vectors(sample: PathSample) -> bool:
    """True when the sample's three arrays are plain vectors (:func:`._kernels.plain_vector`:
    the types the compiled step was bound to)."""
    p, v, a = sample
    return plain_vector(p) and plain_vector(v) and plain_vector(a)


class _FusedStep:
    """Constants and buffers of :meth:`MeasuredArmTVQP.fused_box_step`, allocated once.

    constants: theta0, the flat-part limits, the bounds' arrays, the flat rows, the
    kinematics pass's constants (``compiled_pass_operands``); buffers: the predicted theta,
    rows (5, 2n) [d, dd/dtheta, d_dot, joint d, joint slope], the pass (a
    :class:`~.kinematics.FlangePass` filled by the compiled call), (6, n_joints) scratch,
    J_dot (3, n_joints), A and A_dot (m, n; J and J_dot themselves for eq. 21), pb (4, n)
    [p, p_dot, b, b_dot (first m entries)], Omega and Omega_dot; orientation: the pose
    task's desired orientation and its scratch; sample (3, 3): the path sample of a path with
    a compiled form, which the call fills (``sample_rows`` views its rows), and ``no_path`` the
    call's path argument for any other path.
    """

    __slots__ = (
        "buffers",
        "call",
        "constants",
        "kin_pass",
        "no_path",
        "orientation",
        "rows",
        "sample",
        "sample_rows",
    )

    def __init__(self, problem: MeasuredArmTVQP, chain: tuple, pass_parent: Array) -> None:
        n, m, nj = problem.n, problem.m, problem.joints
        joint = problem.joint_limit
        self.constants = (
            problem.theta0,
            problem._flat_lower,
            problem._flat_upper,
            *joint.bounds.compiled_operands(),
            np.ascontiguousarray(problem.limit.flat_rows()[0]),
            *chain,
            pass_parent,
        )
        self.kin_pass = kp = problem.kinematics.new_pass()
        # the compiled call bound to its argument types (_kernels.bind_overload) at the first
        # step: the solver's arrays and these are float64 and C-ordered for good
        self.call: Callable[..., bool] | None = None
        self.rows = np.zeros((5, 2 * n))
        # the path sample of a path with a compiled form (filled by the call; rows ref_*)
        self.sample = np.zeros((3, 3))
        self.sample_rows = path_sample_of_rows(self.sample)
        # another path (sampled by Python): the call's path argument, its arrays unused
        self.no_path = (-1, 0.0, 1.0, 1.0, self.sample, self.sample)
        jacobian_dot = np.zeros((3, nj))
        # eq. 21's A and A_dot are J and J_dot; the time-scaled and pose rows have their own
        own_rows = problem._step_phase_pull >= 0.0 or m != 3
        A = np.zeros((m, n)) if own_rows else kp.jacobian
        A_dot = np.zeros((m, n)) if own_rows else jacobian_dot
        # the pose task's R_d, omega_d, alpha_d (filled per step) and its scratch: R_e, e =
        # [log3(R_e); angle], Jlog3, u (see _problem_kernels.pose_data_rows)
        self.orientation = (
            np.eye(3),
            np.zeros(3),
            np.zeros(3),
            np.zeros((3, 3)),
            np.zeros(4),
            np.zeros((3, 3)),
            np.zeros((2, 3)),
        )
        self.buffers = (
            problem._theta_buf,
            self.rows,
            kp.position,
            kp.rotation,
            kp.jacobian,
            kp.motion,
            np.zeros((6, nj)),
            jacobian_dot,
            A,
            A_dot,
            np.zeros((4, max(n, m))),
            problem._Omega,
            problem._zero_nn,
        )
