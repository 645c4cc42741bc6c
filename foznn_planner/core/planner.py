# SPDX-License-Identifier: Apache-2.0
"""The real-time planner runtime: one FOZNN step per control tick, with the safety layer.

Pure (numpy, Pinocchio through :mod:`.kinematics`): no rclpy.  The ROS node
(:mod:`foznn_planner.planner_node`) converts messages and calls :meth:`Planner.step` once per
timer tick; tests drive the same object on a kinematic plant.

Model/Data split: :class:`~.config.PlannerConfig` (frozen, nested by job) is the model -- every
solver, task, path, limit and safety setting; :class:`Planner` is the data -- the preallocated
:class:`~.cyclic_motion.CyclicMotionTVQP`, :class:`~.solver.ZNNSolver`, the integrated reference
and the output buffers, refilled in place every tick.

This is the only robot tick of the package: the planner node, the robot experiment
(:mod:`foznn_planner.experiments.rizon`, on :class:`~.plant.KinematicPlant`) and the benchmark's
FOZNN entry all call :meth:`Planner.step`.

One active tick at clock time t [s] with the measured joint angles q (n,):

1. h = t - t_last (clamped to [0, 10 / rate]); the planner time tau (the solver's t, the time
   since the path started) advances by h.  Hold ticks do not advance tau: the path pauses.
2. theta for the TVQP: ``feedback="reference"``: the integrated reference q_ref;
   ``feedback="measured"`` (default): the measured q with the latency compensation
   (``latency_compensation``, default on): q <- q + the integral of the
   commands published over [t - age, t] (a Smith predictor: where the arm went while its
   state travelled, for an arm that applies each command until the next);
   ``problem.set_measurement(tau, q, v_last)`` with v_last the command last published, then
   ``solver.step(h)``: the new y is the joint-velocity command for the interval that starts now.
   The command published at a tick is the solver's y computed one step earlier for this
   instant (the order of experiments/rizon.py), so the prediction matches what the arm applies;
   the step h is the interval just elapsed (at least 1 / rate; within 1e-9 relative of the
   period it is the period); on a late tick (h > 1 / k) the task gain is lowered to 1 / h for
   that step, so the sampled feedback stays stable.
3. v = the command guard of ``limits.command_guard`` applied to y: ``flat`` clips to the
   velocity limits, ``smoothed`` to the TVQP's own bounds d^-(q) <= y <= d^+(q), ``none``
   leaves y (the TVQP already bounds y by the smoothed bounds); then, whatever the command
   guard, v is clipped to the hardware velocity limits (``limits.hardware_velocity``) and the
   position guard clips v so that theta + v H stays within the joint limits
   (H = ``position_guard_periods`` control periods; a joint already outside may only move
   back): the last guard, independent of the tracking fault; positions = the integrated
   reference q_ref <- q_ref + h v, started at the measured pose.

Time scaling (``task.time_scaling``, default on): the problem is
:class:`~.time_scaling.TimeScaledTVQP` instead of eq. 21: the solver's y is
[theta_dot; s_dot], the path is sampled at the phase s (path time), which the planner
integrates from the applied s_dot (clipped to [0, 1]): s <- s + h s_dot at every step, while
tau advances by h.  On a path faster than the joint limits allow s_dot drops below 1 (reason
``time_scaled``, status ``path_rate``), the flange stays on the curve and the cycle takes
longer; the tracking error (and so the tracking fault) is then the distance to the point
w_d(s) of the curve, an upper bound of the distance to the curve.  Without it s = tau.

Start (:meth:`Planner.start`, or the first valid tick): the path starts at the flange position
of the start pose and the drift-free term psi = mu (theta - theta0) pulls towards that pose.
``start_from="measured"`` (default) uses the measured joint angles as the start pose (the arm
does not jump); ``start_from="configured"`` uses ``start_pose``: the task feedback k and psi then
pull the arm there from wherever it is (joint speed bounded by the velocity limits).  z(0) is the
QP reference at t = 0 (zeros if DAQP fails) or zeros (``init="zero"``).

Safety: :meth:`Planner.step` never raises.  No start yet and no valid state -> zero, reason
``waiting``; state older than ``state_timeout`` -> zero velocity hold (``stale_state``); any
non-finite input -> zero (``nonfinite_state``); a finite reading the plausibility gate rejects
-> zero (``implausible_state``): a joint more than ``plausibility_margin`` outside its limits
(the wider of the configured and the model's hard limits), or a move from the last plausible
reading faster than ``limits.hardware_velocity`` over the stamp interval plus
``plausibility_time_tolerance``; ``implausible_latch_ticks`` implausible ticks in a row latch
it until :meth:`Planner.restart`; a solver exception -> zero (``solver_error``) and
a re-initialisation from the QP reference on the next active tick; a non-finite command -> zero
(``nonfinite_command``) and the same re-initialisation; a flange error above
``max_tracking_error`` (for example a path too fast for the velocity limits) -> zero, latched
until :meth:`Planner.restart` (``tracking_fault``); after ``path_cycles`` cycles (or the
point-to-point move) -> zero (``finished``).  A latched fault's reason wins over every other
(a stale or missing state included) until the restart.  A clamped command is still published
(``clamped``; the detail names a joint the position guard held).  Every zero command also
holds the integrated reference.

Reconfiguration (:meth:`Planner.reconfigure`) validates a new config at once (ValueError) and
applies it at the next tick: the sub-configurations are compared as objects.  Solver settings
(``znn``) through ``ZNNSolver.configure`` (the state z is kept); the task, the limits and the
path period rebuild the problem (the path keeps its
phase: the path time is rescaled by T_new / T_old, so the desired position is continuous);
the path shape (kind, size, tilt) changes at the next cycle boundary, where the path is at its
start point at rest; ``start_from`` / ``start_pose`` at the next :meth:`start`.  ``joint_names``,
``rate`` and ``task`` (the kind: m = 3 or 6) are structural (ValueError).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from . import _planner_kernels as _pk
from . import _problem_kernels
from ._kernels import bind_overload, plain_vector
from .command_history import CommandHistory
from .config import PlannerConfig
from .cyclic_motion import CyclicMotionTVQP
from .follow import LiveTarget
from .kinematics import ArmKinematics
from .paths import PathSample, RetimedPath
from .problem import Array
from .reference import misses_equality, recovery_state
from .solver import StepReport, ZNNSolver
from .status import STATUS_FIELDS, Status
from .targets import TargetSlot
from .time_scaling import TimeScaledTVQP

__all__ = ["REASONS", "TIME_SCALED_BELOW", "Planner", "PlannerOutput", "warm_up"]

#: Reason codes of :attr:`PlannerOutput.reason`.
REASONS: tuple[str, ...] = (
    "ok",
    "clamped",
    "waiting",
    "stale_state",
    "nonfinite_state",
    "implausible_state",
    "solver_error",
    "nonfinite_command",
    "tracking_fault",
    "finished",
    "time_scaled",
)
#: With ``task.time_scaling``, a path rate s_dot below this is a slowed path (reason
#: ``time_scaled``); at or above it the planner applies exactly 1 (a feasible path keeps the
#: network's s_dot within about 1e-7 of 1, the FB perturbation's slack).
TIME_SCALED_BELOW = 1.0 - 1e-6
#: A late tick advances the planner time by at most 10 periods or 50 ms, whichever is more:
#: through a stall up to that long the arm ran on with the last command, and the path goes on
#: from where the arm is (a longer pause, a paused clock: the path resumes, it does not jump).
_MAX_STEP_PERIODS = 10.0
_MAX_STEP_SECONDS = 0.05
_LATE_FACTOR = 1.5  # a tick later than 1.5 periods counts as a deadline miss
_PERIOD_SNAP = 1e-9  # an interval within this relative distance of the period is the period
# Planner._tick_in_one_call's answers: not run (the step-by-step tick runs), done, done with
# the command recorded in the history by the call
_TICK_NOT_RUN, _TICK_DONE, _TICK_RECORDED = 0, 1, 2
# the status indices as plain ints (an IntEnum index costs an __index__ call per write)
_T = int(Status.T)
_RESIDUAL_NORM = int(Status.RESIDUAL_NORM)
_TRACKING_ERROR = int(Status.TRACKING_ERROR)
_STEP_TIME = int(Status.STEP_TIME)
_DEADLINE_MISSES = int(Status.DEADLINE_MISSES)
_ACTIVE_CONSTRAINTS = int(Status.ACTIVE_CONSTRAINTS)
_RECOVERED = int(Status.RECOVERED)
_STATE_AGE = int(Status.STATE_AGE)
_COMMANDED = int(Status.COMMANDED)
_PATH_RATE = int(Status.PATH_RATE)


@dataclass
class PlannerOutput:
    """What one tick produced (arrays refilled in place every tick: copy to keep them).

    velocities: joint-velocity command [rad/s] (n,) (zeros on hold/stop); positions: integrated
    reference [rad] (n,); status: :data:`~.status.STATUS_FIELDS` (indexed by
    :class:`~.status.Status`); flange_desired, flange_actual: w_d(tau) and w(q_meas) [m] (3,)
    (NaN before the start / for invalid input); time_from_start: tau [s]; commanded: a FOZNN
    command (not a zero hold) was produced; reason: one of :data:`REASONS`; detail: human-
    readable detail (e.g. the exception text); guard_correction: max |v - y| the command guard
    removed this tick [rad/s].
    """

    n: int = 7
    velocities: Array = field(init=False)
    positions: Array = field(init=False)
    status: Array = field(init=False)
    flange_desired: Array = field(default_factory=lambda: np.full(3, math.nan))
    flange_actual: Array = field(default_factory=lambda: np.full(3, math.nan))
    time_from_start: float = 0.0
    commanded: bool = False
    reason: str = "waiting"
    detail: str = ""
    guard_correction: float = 0.0

    def __post_init__(self) -> None:
        self.velocities = np.zeros(self.n)
        self.positions = np.zeros(self.n)
        self.status = np.zeros(len(STATUS_FIELDS))


class Planner:
    """The real-time planner (see the module docstring for one tick).

    Args:
        config: the settings (a :class:`PlannerConfig` is valid by construction).
        kinematics: arm model (default: a new :class:`~.kinematics.ArmKinematics` of the
            package's Rizon 4 URDF); not shared with other threads.
        clock: wall clock for the step compute time [s] (default ``time.perf_counter``).

    Attributes:
        config: the active config; started / finished flags; tau: planner time [s];
        deadline_misses: ticks whose compute time exceeded the period or that came more than
        1.5 periods late; init_used: how z(0) was set at the last start; out: the last output.
    """

    def __init__(
        self,
        config: PlannerConfig | None = None,
        kinematics: ArmKinematics | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.config = config if config is not None else PlannerConfig()
        self.kinematics = kinematics if kinematics is not None else ArmKinematics()
        n = self.n = int(self.kinematics.n_joints)
        if self.config.n != n:
            raise ValueError(f"the config has {self.config.n} joints, the arm {n}")
        self._clock = clock
        self._period = self.config.period  # [s]: the rate is structural
        self._max_step = max(_MAX_STEP_PERIODS * self._period, _MAX_STEP_SECONDS)  # [s]
        self._pending: PlannerConfig | None = None
        self._pending_path: PlannerConfig | None = None
        self._model_lower = np.array(self.kinematics.lower_limits, dtype=float)
        self._model_upper = np.array(self.kinematics.upper_limits, dtype=float)
        self._apply_limits(self.config)
        self._live = LiveTarget(self.kinematics, self.config)  # path_kind target, task pose
        self._solver_config = self.config.solver_config()
        self._noise = self.config.noise_model()
        self.out = PlannerOutput(n)
        # out.status written through a memoryview on the tick's path: the same memory, each
        # write about half the cost of numpy's scalar assignment
        self._status = memoryview(self.out.status)
        self._cmd = np.zeros(n)  # the command last published [rad/s]
        self._history = CommandHistory(n)
        self._q = np.zeros(n)  # theta of the current tick
        self._flange_error = np.zeros(3)  # w(q) - w_d [m]
        # the one-call tick's [error, at_limit, correction, s_dot, step code, path time] and
        # a live target's [flags, orientation error, target distance] (planner_target_tick)
        self._tick_result = np.zeros(9)
        # the solver's step record the one-call tick was bound with, and that bound call
        self._step_record: object | None = None
        self._step_tick: Callable[..., int] | None = None
        # planner_target_tick bound to ((step record, target record), the call)
        self._target_tick: tuple[tuple[object, object], Callable[..., int]] | None = None
        self._tick_constants: tuple = (None,)  # (config, what the one-call tick reads of it)
        # the task gain last set on a problem (set again only when the value or the problem
        # changes) and the path duration of a config (a property computed per call)
        self._gain_set: tuple[object, float] = (None, math.nan)
        self._duration_of: tuple[object, float] = (None, math.nan)
        self._q_ref = np.zeros(n)
        self._theta0 = np.zeros(n)
        self._problem: CyclicMotionTVQP | TimeScaledTVQP | None = None
        self._scaled = False  # the problem is a TimeScaledTVQP
        self._phase = 0.0  # the path phase at tau [s] (= tau without time scaling)
        self._s_dot = 0.0  # the path rate s_dot applied since the last tick
        self._solver: ZNNSolver | None = None
        self._path: RetimedPath | None = None
        self.started = False
        self.finished = False
        self.tau = 0.0
        self.deadline_misses = 0
        self.init_used = ""
        self._t_last = math.nan
        self._needs_reset = False
        # a latched fault: (reason, detail) until restart() / start()
        self._latch: tuple[str, str] | None = None
        # the plausibility gate: the last plausible reading [rad] (n,), its state time [s]
        # (t - age; NaN: none yet) and the count of consecutive implausible ticks
        self._ref_q = np.zeros(n)
        self._ref_s = math.nan
        self._implausible = 0
        self._bind_tick_kernels()
        self._bind_tick_call()

    def _apply_limits(self, config: PlannerConfig) -> None:
        lim = config.limits
        self._bounds = lim.velocity_bounds()
        self._vlo = np.array(lim.velocity_lower, dtype=float)
        self._vhi = np.array(lim.velocity_upper, dtype=float)
        self._jlo = np.array(lim.joint_lower, dtype=float)
        self._jhi = np.array(lim.joint_upper, dtype=float)
        self._vhw_lo = np.array([-v for v in lim.hardware_velocity], dtype=float)
        self._vhw_hi = np.array(lim.hardware_velocity, dtype=float)
        # the rows of _planner_kernels.guard_command per command guard: [its low; high; the
        # hardware low; high; the joint lower; upper] (smoothed: rows 0, 1 filled per tick)
        hardware_and_joints = (self._vhw_lo, self._vhw_hi, self._jlo, self._jhi)
        self._guard_bounds = {
            "flat": np.vstack((self._vlo, self._vhi, *hardware_and_joints)),
            "smoothed": np.vstack((self._vlo, self._vhi, *hardware_and_joints)),
            "none": np.vstack((self._vhw_lo, self._vhw_hi, *hardware_and_joints)),
        }
        self._apply_gate(config)
        # the smoothed command guard's bounds in the tick's compiled guard (bound_and_guard)
        self._bounds_operands = self._bounds.compiled_operands()

    def _bind_tick_kernels(self) -> None:
        """The tick's compiled calls bound to their argument types once
        (:func:`._kernels.bind_overload`): the reference and tracking measurement (with the
        model's compiled kinematics pass; None: Pinocchio's, in :meth:`_measure`) and the
        command guards (None without numba: the problem's bounds and :func:`guard_command`),
        and the plausibility gate."""
        n = self.n
        # the plausibility gate: the reading and its velocities checked per call (plain
        # float64 vectors take this binding; without velocities an empty vector)
        self._no_velocities = np.zeros(0)
        q = self._q
        self._gate_call = bind_overload(
            _pk.read_and_gate, q, self._no_velocities, q, q, q, q, q, True, 1e-3
        )
        operands = getattr(self.kinematics, "compiled_pass_operands", None)
        chain = operands() if _pk.AVAILABLE and callable(operands) else None
        self._measure_call: Callable[..., float] | None = None
        if chain is not None:
            self._measure_scratch = (np.zeros((3, 3)), np.zeros((0, 0)))
            self._measure_call = bind_overload(
                _pk.advance_and_measure,
                self._q_ref,
                0.0,
                self._cmd,
                self._q,
                chain[0],
                self.out.flange_actual,
                *self._measure_scratch,
                self.out.flange_desired,  # (the problem's desired position: of this type)
                self.out.flange_desired,
                self._flange_error,
            )
            self._chain = chain[0]
        self._guard_call: Callable[..., tuple[int, float]] | None = None
        if _pk.AVAILABLE:
            y = np.zeros(n + 1)  # the solver's y: a float64 vector (n or n + 1 entries)
            self._guard_call = bind_overload(
                _pk.bound_and_guard,
                y,
                True,
                *self._bounds_operands,
                self._guard_bounds["smoothed"],
                self._q,
                1.0,
                self.out.velocities,
                self._cmd,
                self._q_ref,
                1e-3,
                self.out.positions,
            )

    def _apply_gate(self, config: PlannerConfig) -> None:
        """The plausibility envelope [rad] (n,): the wider of the configured and the model's
        hard limits, widened by plausibility_margin."""
        margin = config.safety.plausibility_margin
        self._plaus_lo = np.minimum(self._jlo, self._model_lower) - margin
        self._plaus_hi = np.maximum(self._jhi, self._model_upper) + margin
        self._tick_call: Callable[..., int] | None = None  # the one-call tick: made again

    def _bind_tick_call(self) -> bool:
        """The one-call planner part of a tick (:func:`._planner_kernels.gate_measure_guard`)
        on a :class:`._planner_kernels.TickOperands` record of this planner's current arrays
        (made at the construction and again where a limit or gate change replaced some of
        them); False where it cannot run (no numba, kinematics through Pinocchio)."""
        if self._measure_call is None or self._guard_call is None or _pk.TickOperands is None:
            return False
        times, velocities, integral, newest = self._history.compiled_operands()
        out = self.out
        start, width, velocity = self._bounds_operands
        self._tick_record = _pk.make_tick_operands(
            self._q,
            self._ref_q,
            self._plaus_lo,
            self._plaus_hi,
            self._vhw_hi,
            self._q_ref,
            self._cmd,
            self._chain,
            out.flange_actual,
            *self._measure_scratch,
            out.flange_desired,
            self._flange_error,
            times,
            velocities,
            integral,
            newest,
            start,
            width,
            velocity,
            self._guard_bounds[self.config.limits.command_guard],
            out.velocities,
            out.positions,
            self._tick_result,
        )
        q = self._q
        self._tick_call = bind_overload(
            _pk.gate_measure_guard,
            self._tick_record,
            q,
            self._no_velocities,
            True,
            True,
            1e-3,
            1e-3,
            out.flange_desired,  # (the problem's desired position: of this type)
            0,
            0.0,
            0.0,
            0.0,
            np.zeros(self.n + 1),  # the solver's y (n or n + 1 entries)
            1.0,
            1e-3,
        )
        return True

    # ------------------------------------------------------------------ configuration
    def reconfigure(self, config: PlannerConfig) -> None:
        """Apply ``config`` (valid by construction) at the next tick (module docstring).

        Raises ValueError for a change of a structural field (joint_names, rate, task); the active
        config is then unchanged.
        """
        for name in ("joint_names", "rate"):
            if getattr(config, name) != getattr(self.config, name):
                raise ValueError(f"{name} is structural and cannot change while running")
        if config.task.kind != self.config.task.kind:  # m = 3 or 6: the network's size
            raise ValueError("task is structural and cannot change while running")
        self._pending = config

    def _apply_pending(self) -> None:
        new, old = self._pending, self.config
        if new is None:
            return
        self._pending = None
        if new.znn != old.znn or new.noise != old.noise:
            self._solver_config = new.solver_config()
            self._noise = new.noise_model()
            if self._solver is not None:
                self._solver.configure(self._solver_config)
                self._solver.noise = self._noise
        if new.limits != old.limits:
            self._apply_limits(new)
        elif new.safety != old.safety:
            self._apply_gate(new)
        if self._tick_call is None:  # (the limits' or the gate's arrays are new)
            self._bind_tick_call()
        if new.target != old.target:
            self._live.configure(new)
        rebuild = new.task != old.task or new.limits != old.limits
        # a new path shape waits for the next cycle boundary (the path is at its start, at
        # rest): keep the old shape in the active config until then
        shape_changed = _shape(new) != _shape(old)
        applied = new
        if shape_changed and self.started:
            self._pending_path = new
            applied = replace(new, path=replace(new.path, **_shape(old)))
        elif not shape_changed:
            self._pending_path = None
        self.config = applied
        if self.started and self._path is not None:
            if applied.path.period != old.path.period:
                p = self._phase - self._path.shift
                p_new = p * applied.path.period / old.path.period
                self._rebuild(applied, self._phase - p_new)
            elif rebuild:
                self._rebuild(applied, self._path.shift)

    def _new_problem(
        self, config: PlannerConfig, path: RetimedPath
    ) -> CyclicMotionTVQP | TimeScaledTVQP:
        if _time_scaled(config):
            return TimeScaledTVQP.from_path(
                self.kinematics,
                path,
                self._theta0,
                bounds=self._bounds,
                mu=config.task.mu,
                task_gain=config.task.task_gain,
            )
        return self._live.problem(config, path, self._theta0, self._bounds)

    def _rebuild(self, config: PlannerConfig, shift: float) -> None:
        """New path (same p0, new shift) and problem; keeps the measurement and the state z."""
        old, solver = self._problem, self._solver
        assert old is not None and solver is not None and self._path is not None
        if not _time_scaled(config) and self._phase != self.tau:
            # eq. 21 samples the path at tau: move the shift so the path time stays (after a
            # time-scaled stretch the phase lags tau)
            shift += self.tau - self._phase
            self._phase = self.tau
        inner = self._live.path(config, self._path.p0, self._theta0, keep=True)
        self._path = RetimedPath(inner, shift)
        problem = self._new_problem(config, self._path)
        problem.set_measurement(old.t_meas, old.theta_meas, old.command)
        if isinstance(problem, TimeScaledTVQP):
            s_meas = old.phase[0] if isinstance(old, TimeScaledTVQP) else self._phase
            problem.set_phase(s_meas, self._s_dot)
        self._problem = problem
        self._scaled = isinstance(problem, TimeScaledTVQP)  # (looked up once, not per tick)
        if problem.n == old.n:
            solver.problem = problem
            solver.reset(solver.t, solver.z)
        else:  # time scaling switched: a network of the new size, from the QP reference
            self._solver = ZNNSolver(problem, self._solver_config, self._noise)
            try:  # (the relaxed state where that QP has no solution)
                z0 = recovery_state(problem.data(solver.t))
            except (RuntimeError, ValueError):
                z0 = None
            self._solver.reset(solver.t, z0)

    def _maybe_change_shape(self, p_old: float, p_new: float) -> None:
        """Apply a pending path-shape change when the path time crosses a cycle boundary."""
        new = self._pending_path
        if new is None or self.config.path.kind in ("p2p", "target"):
            return  # a target path has no rest point at a cycle boundary: at the next start
        period = self.config.path.period
        if math.floor(p_new / period + 1e-9) > math.floor(p_old / period + 1e-9):
            self._pending_path = None
            shape = _shape(new)
            if new.path.kind == "p2p":  # a p2p move cannot continue a cycle count
                shape["kind"] = self.config.path.kind
            self.config = replace(self.config, path=replace(self.config.path, **shape))
            assert self._path is not None
            self._rebuild(self.config, self._path.shift)

    # ------------------------------------------------------------------ start
    def restart(self) -> None:
        """Clear a latched fault and the finished flag: the next valid tick starts the path
        afresh from the measured joint angles (``start_from`` as configured)."""
        self.started = False
        self.finished = False
        self._clear_latch()

    def _clear_latch(self) -> None:
        self._latch = None
        self._implausible = 0
        self._ref_s = math.nan  # the next reading is the new reference

    @property
    def latched(self) -> str:
        """The reason of a latched fault (``tracking_fault``, ``implausible_state``) or ''."""
        return self._latch[0] if self._latch is not None else ""

    def start(self, t: float, q: ArrayLike) -> None:
        """Start the path at clock time t [s] from the measured joint angles q [rad] (n,).

        The start pose theta0 is q (``start_from="measured"``) or ``start_pose``; the path
        starts at the flange position of theta0.  Raises ValueError for non-finite input.
        """
        self._apply_pending()
        self._pending_path = None
        cfg = self.config
        q = np.array(q, dtype=float)
        if q.shape != (self.n,) or not np.isfinite(q).all():
            raise ValueError(f"q must be {self.n} finite joint angles, got {q}")
        if not math.isfinite(float(t)):
            raise ValueError(f"t must be finite, got {t}")
        measured = cfg.path.start_from == "measured"
        self._theta0 = q.copy() if measured else np.array(cfg.path.start_pose)
        p0 = self.kinematics.evaluate(self._theta0).position
        self._path = RetimedPath(self._live.path(cfg, p0, self._theta0, keep=False), 0.0)
        problem = self._new_problem(cfg, self._path)
        problem.set_measurement(0.0, q, np.zeros(self.n))
        z0, self.init_used = None, cfg.init
        if cfg.init == "reference":
            try:  # the QP reference, or the relaxed state where that QP has no solution
                data = problem.data(0.0)
                z0 = recovery_state(data)
                if misses_equality(data, z0):
                    self.init_used = "relaxed (the reference QP has no solution)"
            except (RuntimeError, ValueError):
                self.init_used = "zero (reference QP failed)"
        if isinstance(problem, TimeScaledTVQP):
            problem.set_phase(0.0, 0.0)
        if self._solver is None or self._solver.problem.n != problem.n:
            self._solver = ZNNSolver(problem, self._solver_config, self._noise)
        else:
            self._solver.problem = problem
            self._solver.configure(self._solver_config)
            self._solver.noise = self._noise
        self._problem = problem
        self._scaled = isinstance(problem, TimeScaledTVQP)  # (looked up once, not per tick)
        self._solver.reset(0.0, z0)
        self._cmd[:] = 0.0
        self._history.clear()
        self._q_ref[:] = q
        self.tau = 0.0
        self._phase, self._s_dot = 0.0, 0.0
        self._t_last = float(t)
        self.started, self.finished, self._needs_reset = True, False, False
        self._clear_latch()
        np.copyto(self._ref_q, q)
        self._ref_s = float(t)

    # ------------------------------------------------------------------ read-only views
    @property
    def path_time(self) -> float:
        """Time along the path [s]: the phase s minus the shift of a period change (without
        time scaling s = tau)."""
        return self._phase - self._path.shift if self._path is not None else 0.0

    @property
    def path_rate(self) -> float:
        """The path rate s_dot applied over the current interval (1 without time scaling while
        commanding, 0 on a hold)."""
        return self._s_dot

    @property
    def theta0(self) -> Array:
        """The start pose [rad] (n,) (a copy)."""
        return self._theta0.copy()

    @property
    def residual(self) -> float:
        """||epsilon||_2 of the network's current state (NaN before the start)."""
        return self._solver.report.residual if self._solver is not None else math.nan

    @property
    def solver_report(self) -> StepReport | None:
        """The solver's report of its last step (None before the start)."""
        return self._solver.report if self._solver is not None else None

    @property
    def targets(self) -> TargetSlot:
        """The live-target slot (``path_kind: target``): thread-safe, filled by the caller
        (the node's callback) with :meth:`TargetSlot.offer`, read at each tick."""
        return self._live.slot

    @property
    def solver(self) -> ZNNSolver | None:
        """The ZNN solver in use (None before the start); read it, do not modify it."""
        return self._solver

    @property
    def problem(self) -> CyclicMotionTVQP | TimeScaledTVQP | None:
        """The TVQP in use (None before the start); read it, do not modify it."""
        return self._problem

    def desired(self, tau: float | None = None) -> PathSample:
        """Desired flange motion at planner time tau [s] (default: now, at the phase s; with
        time scaling an explicit tau is read as a phase); needs a start."""
        if self._path is None:
            raise RuntimeError("the planner has not started")
        return self._path.sample(self._phase if tau is None else float(tau))

    # ------------------------------------------------------------------ tick
    def step(
        self,
        t: float,
        q_meas: ArrayLike | None,
        qd_meas: ArrayLike | None = None,
        state_age: float = 0.0,
    ) -> PlannerOutput:
        """One control tick at clock time t [s] with the measured joint angles q_meas [rad]
        (n,) (``None``: no state received yet), velocities qd_meas [rad/s] (n,) (optional, only
        checked for finiteness) and the age of that state [s].  Never raises; returns
        :attr:`out` (refilled in place).  When the clock did not advance since the last tick
        (the start tick, paused simulation time) the previous command is repeated."""
        clock = self._clock
        tic = clock()
        out = self.out
        out.detail = ""
        t, state_age = float(t), float(state_age)
        recorded = False
        try:
            done = self._tick_in_one_call(t, q_meas, qd_meas, state_age)
            if not done:
                self._tick(t, q_meas, qd_meas, state_age)
            recorded = done == _TICK_RECORDED
        except Exception as err:
            self._zero("solver_error", f"{type(err).__name__}: {err}")
            self._needs_reset = True
        # the command in the history (the one-call tick's kernel recorded it; after an error
        # in its bookkeeping the zero command is recorded again at the same t, which holds
        # from t: the first entry then holds for no time)
        if not recorded:
            self._history.record(t, out.velocities)
        elapsed = clock() - tic
        if elapsed > self._period:
            self.deadline_misses += 1
        s = self._status
        tau = self.tau
        s[_T] = tau
        s[_STEP_TIME] = elapsed
        s[_DEADLINE_MISSES] = self.deadline_misses
        s[_STATE_AGE] = state_age if math.isfinite(state_age) else math.inf
        s[_COMMANDED] = 1.0 if out.commanded else 0.0
        s[_PATH_RATE] = self._s_dot
        out.time_from_start = tau
        return out

    def _zero(self, reason: str, detail: str = "") -> None:
        out = self.out
        out.velocities[:] = 0.0
        out.positions[:] = self._q_ref
        out.commanded = False
        out.reason, out.detail = reason, detail
        out.guard_correction = 0.0
        self._status[_RESIDUAL_NORM] = self.residual
        self._status[_ACTIVE_CONSTRAINTS] = 0.0
        self._status[_RECOVERED] = 0.0
        self._cmd[:] = 0.0
        self._s_dot = 0.0  # a hold pauses the path

    def _hold(self, reason: str, detail: str = "") -> None:
        """A zero command: a latched fault's reason wins over ``reason``."""
        if self._latch is not None:
            reason, detail = self._latch
        self._zero(reason, detail)

    def _hold_nonfinite(self) -> None:
        """The zero command for a non-finite or mis-shaped state or time."""
        out = self.out
        out.flange_actual[:] = math.nan
        self._status[_TRACKING_ERROR] = math.nan
        self._hold("nonfinite_state", "non-finite or mis-shaped joint state or time")

    def _read_state(
        self, q_meas: ArrayLike, qd_meas: ArrayLike | None, t: float, state_age: float
    ) -> bool:
        """Copy the reading q_meas [rad] (n,) into the tick's buffer and pass it through the
        plausibility gate (state time t - state_age [s]); False (after the zero command) for a
        mis-shaped or non-finite state (``nonfinite_state``) or an implausible reading (see
        :meth:`_gate`)."""
        q = np.asarray(q_meas, dtype=float)
        qd = self._no_velocities if qd_meas is None else np.asarray(qd_meas, dtype=float)
        if q.shape != (self.n,) or (qd_meas is not None and qd.shape != q.shape):
            self._hold_nonfinite()  # (a velocity reading has n entries too)
            return False
        s = t - state_age
        check_jump = math.isfinite(self._ref_s)
        ds = abs(s - self._ref_s) if check_jump else 0.0
        tolerance = self.config.safety.plausibility_time_tolerance
        # bound to plain vectors (a reading of another layout: numba's dispatch types it)
        plain = plain_vector(q) and plain_vector(qd)
        code = (self._gate_call if plain else _pk.read_and_gate)(
            q,
            qd,
            self._q,
            self._ref_q,
            self._plaus_lo,
            self._plaus_hi,
            self._vhw_hi,
            check_jump,
            ds + tolerance,
        )
        if code == _pk.GATE_NONFINITE:  # (q, or the velocities: non-finite or mis-shaped)
            self._hold_nonfinite()
            return False
        if code == _pk.GATE_OK:  # plausible: the reading is the gate's reference now (copied)
            self._implausible = 0
            self._ref_s = s
            return True
        self._gate(self._implausible_reading(code, ds, tolerance))
        return False

    def _implausible_reading(self, code: int, ds: float, tolerance: float) -> str:
        """Why the tick's reading (self._q [rad] (n,)) is implausible, from the gate's code
        (:func:`._planner_kernels.read_and_gate`): a joint outside the plausibility envelope,
        or a move from the last plausible reading the hardware velocity limits cannot explain
        within ds = |s - s_ref| [s] + the time tolerance [s]."""
        i = code // 2
        x = float(self._q[i])
        if code % 2 == 0:
            lo, hi = float(self._plaus_lo[i]), float(self._plaus_hi[i])
            return (
                f"joint {i + 1} reads {x:.6g} rad, outside the plausible "
                f"[{lo:.4g}, {hi:.4g}] rad (limits +- plausibility_margin)"
            )
        ref, vmax = float(self._ref_q[i]), float(self._vhw_hi[i])
        return (
            f"joint {i + 1} moved {abs(x - ref):.4g} rad in {ds * 1e3:.4g} ms: more "
            f"than its hardware velocity {vmax:g} rad/s explains (with "
            f"{tolerance * 1e3:g} ms tolerance)"
        )

    def _gate(self, problem: str) -> None:
        """The plausibility gate's answer to an implausible reading (``problem``: why): a zero
        command (``implausible_state``), latched after ``implausible_latch_ticks``
        consecutive implausible ticks."""
        self._implausible += 1
        out = self.out
        out.flange_actual[:] = math.nan
        self._status[_TRACKING_ERROR] = math.nan
        limit = self.config.safety.implausible_latch_ticks
        if self._latch is None and self._implausible >= limit:
            self._latch = (
                "implausible_state",
                f"{problem}; {self._implausible} implausible ticks in a row: latched until "
                "restart",
            )
        self._hold("implausible_state", problem)

    def _tick_in_one_call(
        self, t: float, q_meas: ArrayLike | None, qd_meas: ArrayLike | None, state_age: float
    ) -> int:
        """:meth:`_tick` for the common commanding tick, with the planner's part (the gate,
        the reference and tracking measurement, theta for the TVQP, the tracking limit and
        the command guards, the command's record in the history) as one compiled call
        (:meth:`_bind_tick_call`); the same results to the last bit.  Returns
        ``_TICK_RECORDED`` for a commanding tick (the call recorded the command),
        ``_TICK_DONE`` for a hold it decided, or ``_TICK_NOT_RUN`` (0), having changed
        nothing, where :meth:`_tick` must run: a pending reconfiguration, no start yet, a
        latched fault, a stale, mis-shaped or non-finite input, the path's end, a paused
        clock, a re-initialisation, no numba or kinematics through Pinocchio."""
        if (
            self._pending is not None
            or self._latch is not None
            or self._needs_reset
            or self.finished
            or not self.started
            or q_meas.__class__ is not np.ndarray
            or not (plain_vector(q_meas) and q_meas.shape[0] == self.n)
        ):
            return _TICK_NOT_RUN
        if qd_meas is None:
            qd = self._no_velocities
        elif qd_meas.__class__ is np.ndarray and plain_vector(qd_meas):
            qd = qd_meas
        else:
            return _TICK_NOT_RUN
        cfg = self.config
        constants = self._tick_constants
        if constants[0] is not cfg:
            constants = self._tick_constants = _tick_constants(cfg)
        _, timeout, duration, smoothed, feedback, compensate, tolerance, limit, rate, task_gain = (
            constants
        )
        if (
            not (math.isfinite(t) and math.isfinite(state_age))
            or state_age > timeout  # (stale)
            or self._phase - self._path.shift >= duration  # (the path's end)
        ):
            return _TICK_NOT_RUN
        period = self._period
        elapsed = t - self._t_last
        dt = min(max(elapsed, 0.0), self._max_step)
        if abs(dt - period) <= _PERIOD_SNAP * period:
            dt = period
        if dt <= 1e-9:
            return _TICK_NOT_RUN
        call = self._tick_call
        if call is None:  # (no numba, or kinematics through Pinocchio)
            return _TICK_NOT_RUN
        problem, solver = self._problem, self._solver
        assert problem is not None and solver is not None and call is not None
        if compensate and state_age > 0.0:
            feedback = _pk.FEEDBACK_COMPENSATED
        s = t - state_age
        ref_s = self._ref_s
        check_jump = math.isfinite(ref_s)
        ds = abs(s - ref_s) if check_jump else 0.0
        h = max(dt, period)
        y_all = solver.y
        args = (
            self._tick_record,
            q_meas,
            qd,
            smoothed,
            check_jump,
            ds + tolerance,
            dt,
            problem.desired_position(self._phase) if dt == period else self._late_desired(dt),
            feedback,
            s,
            t,
            limit,
            y_all,
            rate,
            h,
        )
        # the solver's step in the same call where it is one compiled call (a live target's
        # reference, which takes the measured flange position before the step, in it too)
        step = solver.measured_step_operands()
        live = self._live.reference is not None
        gain = min(task_gain, 1.0 / h)
        targets = None  # (a live target in the call: its record, the pose task, the shift)
        if live and step is not None and not self._scaled:
            targets = self._live.tick_operands(problem)
        if targets is not None:
            record, pose, shift = targets
            bound = self._target_tick
            if bound is None or bound[0][0] is not step or bound[0][1] is not record:
                bound = self._target_tick = (
                    (step, record),
                    self._bind_target_call(args, step, record),
                )
            target, age, has_rotation = self._live.take_target(t)
            t0, phase = solver.t, self._phase
            p_old = phase - self._path.shift
            code = bound[1](
                args, step, t0, phase, gain, record, p_old, self.tau - shift, age,
                target is not None, has_rotation, pose,
            )  # fmt: skip
        elif step is None or live:
            code = call(*args)
        else:
            if self._step_record is not step:
                self._step_tick = self._bind_step_call(args, step)
                self._step_record = step
            t0, phase = solver.t, self._phase
            code = self._step_tick(args, step, t0, self._scaled, phase, gain, TIME_SCALED_BELOW)
        if code >= 0:  # an implausible reading (the gate's code)
            self._gate(self._implausible_reading(code, ds, tolerance))
            return _TICK_DONE
        if code == _pk.GATE_NONFINITE:
            self._hold_nonfinite()
            return _TICK_DONE
        self._implausible = 0  # a plausible reading: the gate's reference now
        self._ref_s = s
        self._t_last = t
        result = self._tick_result.tolist()
        error, at_limit, correction, s_dot, stepped, t_path = result[:6]
        out = self.out
        self._status[_TRACKING_ERROR] = error
        if targets is None or code != _pk.GATE_OK:  # (the call measured it otherwise)
            self._live.measure(problem, self.tau, self._q, self._status, self._measure_scratch[0])
        if code == _pk.TICK_TRACKING:
            self._latch = ("tracking_fault", f"flange error {error:.3g} m > {limit:g} m")
            self._hold("tracking_fault")
            return _TICK_DONE
        if elapsed > _LATE_FACTOR * period:
            self.deadline_misses += 1
        if code == _pk.TICK_NONFINITE_COMMAND:
            self._nonfinite_command()
            return _TICK_DONE
        target_detail = None  # (a live target advanced in the call: its detail)
        if targets is not None:
            _, _, _, _, _, _, flags, orientation_error, distance = result
            target_detail = self._live.took_target(
                target, t, int(flags), distance, orientation_error, pose, self._status
            )
        elif step is None or live:
            self._command(t, h, y_all, int(at_limit), correction, one_call=True)
            return _TICK_RECORDED
        if stepped == _problem_kernels.MEASURED_STEP_NOT_RUN:  # the Python calls name it
            self._command(t, h, y_all, int(at_limit), correction, target_detail=target_detail)
            return _TICK_RECORDED
        # the measurement and the step ran in the call: their bookkeeping, in _command's order
        out.guard_correction = correction
        self._s_dot = s_dot
        if self._gain_set[0] is not problem or self._gain_set[1] != gain:
            problem.set_task_gain(gain)
            self._gain_set = (problem, gain)
        p_old = self._phase - self._path.shift
        if target_detail is None:
            _, target_detail = self._live.advance(p_old, h, t, out.flange_actual, self._status)
        ran = stepped == _problem_kernels.MEASURED_STEP_RAN
        report = solver.finish_compiled_step(h, t0, t_path, phase, s_dot, ran)
        self._commanded(report, h, s_dot, int(at_limit), correction, p_old, target_detail)
        return _TICK_RECORDED

    def _bind_step_call(self, args: tuple, step: object) -> Callable[..., int]:
        """:func:`._planner_kernels.planner_tick` bound to the types of a tick's arguments
        (``args``: :func:`gate_measure_guard`'s) and of the solver's step record."""
        return bind_overload(_pk.planner_tick, args, step, 0.0, True, 0.0, 1.0, TIME_SCALED_BELOW)

    def _bind_target_call(self, args: tuple, step: object, record: object) -> Callable[..., int]:
        """:func:`._planner_kernels.planner_target_tick` bound to the types of a tick's
        arguments (``args``: :func:`gate_measure_guard`'s), of the solver's step record and
        of the live target's record."""
        return bind_overload(
            _pk.planner_target_tick, args, step, 0.0, 0.0, 1.0, record, 0.0, 0.0, 0.0,
            True, True, True,
        )  # fmt: skip

    def _tick(
        self, t: float, q_meas: ArrayLike | None, qd_meas: ArrayLike | None, state_age: float
    ) -> None:
        """The tick step by step (where :meth:`_tick_in_one_call` does not run it)."""
        out, cfg = self.out, self.config
        if self._pending is not None:
            self._apply_pending()
        if q_meas is None:  # no joint state received yet
            self._hold("stale_state" if self.started else "waiting", "no joint state")
            return
        if not (math.isfinite(t) and math.isfinite(state_age)):
            self._hold_nonfinite()
            return
        if not self._read_state(q_meas, qd_meas, t, state_age):
            return
        q = self._q
        safety = cfg.safety
        fresh = state_age <= safety.state_timeout
        if not self.started:
            if self._latch is not None:
                self._hold("waiting")
                return
            if not fresh:
                self._zero("waiting", f"joint state {state_age:.3g} s old")
                return
            self.start(t, q)
            self._ref_s = t - state_age  # the reading's own time (start() takes t)
            cfg = self.config
            safety = cfg.safety
        period = self._period  # the rate is structural: every config's period
        elapsed = t - self._t_last
        late = elapsed > _LATE_FACTOR * period
        dt = min(max(elapsed, 0.0), self._max_step)
        if abs(dt - period) <= _PERIOD_SNAP * period:
            dt = period  # timer jitter below a nanosecond is rounding, not time
        self._t_last = t
        # the arm applied the command published at the previous tick over the elapsed dt:
        # the reference advances, and the flange error is measured at q
        error = self._measure(q, dt)
        task = cfg.task
        if task.feedback == "reference":
            q[:] = self._q_ref  # the integrated command: the arm's servo tracks it
        elif task.latency_compensation and state_age > 0.0:
            q += self._history.integral(t - state_age, t)
        if self._latch is not None:  # a latched fault wins over every other reason
            self._hold("tracking_fault")
            return
        if not fresh:
            # contact with the arm is lost: the next fresh reading starts the plausibility
            # gate's reference, as at start-up (a restarted simulator or driver, whose clock
            # may have run past the old one, has the arm elsewhere: no glitch to judge)
            self._ref_s = math.nan
            self._zero("stale_state", f"joint state {state_age:.3g} s old")
            return
        limit = safety.max_tracking_error
        if limit > 0.0 and error > limit:
            self._latch = ("tracking_fault", f"flange error {error:.3g} m > {limit:g} m")
            self._hold("tracking_fault")
            return
        if self._duration_of[0] is not cfg.path:
            self._duration_of = (cfg.path, cfg.path.duration)
        if self.finished or self.path_time >= self._duration_of[1] - 1e-9:
            self.finished = True
            self._zero("finished")
            return
        if late:
            self.deadline_misses += 1
        if dt <= 1e-9 and out.commanded:  # the clock did not advance (paused sim time): repeat
            return
        problem, solver = self._problem, self._solver
        assert problem is not None and solver is not None
        scaled = self._scaled
        if self._needs_reset:
            self._needs_reset = False
            problem.set_measurement(solver.t, q, np.zeros(self.n))
            if scaled:
                problem.set_phase(self._phase, 0.0)
            try:  # (the relaxed state where that QP has no solution)
                z0 = recovery_state(problem.data(solver.t))
            except (RuntimeError, ValueError):
                z0 = None
            solver.reset(solver.t, z0)
        # the command for [tau, tau + h], computed at the previous tick: the joint part (and,
        # with time scaling, the path rate s_dot as its last entry)
        y_all = solver.y
        v = out.velocities
        limits = cfg.limits
        guard = limits.command_guard
        bounds = self._guard_bounds[guard]  # none: the hardware clip is the only one
        smoothed = guard == "smoothed"
        guard_call = self._guard_call
        if smoothed and guard_call is None:  # (the compiled guard evaluates them itself)
            if not _problem_kernels.vector_all_finite(y_all):  # before the bounds are evaluated
                self._nonfinite_command()
                return
            problem.velocity_bounds_into(q, bounds[0], bounds[1])
        # one step ahead (as the experiment always did): the data at tau + h use the prediction
        # theta + h v, exact when the arm applies v until the next tick.  h = the interval just
        # elapsed (the best guess of the next one), at least 1 / rate; on late ticks the task
        # gain drops to 1 / h so the sampled feedback stays stable (h k <= 1 < 2)
        h = max(dt, period)
        # the command guard, the hardware clip (never beyond the hardware limits), the
        # position guard (H = position_guard_periods periods), the command kept for the next
        # tick and the reference where it is at the next tick: positions = q_ref + h v
        rate = 1.0 / (limits.position_guard_periods * period)  # 1 / H [1/s]
        if guard_call is not None:  # the smoothed guard's bounds at q first, in the same call
            at_limit, correction = guard_call(
                y_all,
                smoothed,
                *self._bounds_operands,
                bounds,
                q,
                rate,
                v,
                self._cmd,
                self._q_ref,
                h,
                out.positions,
            )
        else:
            at_limit, correction = _pk.guard_command(
                y_all, bounds, q, rate, v, self._cmd, self._q_ref, h, out.positions
            )
        if at_limit == _pk.GUARD_NONFINITE:
            self._nonfinite_command()
            return
        self._command(t, h, y_all, at_limit, correction)

    def _command(
        self,
        t: float,
        h: float,
        y_all: Array,
        at_limit: int,
        correction: float,
        one_call: bool = False,
        target_detail: str | None = None,
    ) -> None:
        """The commanding tick after its guards (at clock time t [s], step h [s]): the path
        rate from the solver's y_all (n,) or (n + 1,), the task gain, the live target, the
        measurement, the solver step and the output's reason and status (at_limit: the joint
        the position guard held or -1; correction: max |v - y| [rad/s]; one_call: the
        measurement and the step by :meth:`.solver.ZNNSolver.measure_and_step`;
        target_detail: the live target was advanced already, with this detail)."""
        out, task = self.out, self.config.task
        problem, solver = self._problem, self._solver
        assert problem is not None and solver is not None
        scaled = self._scaled
        v = out.velocities
        out.guard_correction = correction
        # the path rate: clipped to its bounds [0, 1] (without time scaling the path runs at
        # 1); within 1e-6 of 1 it is 1: the FB perturbation eps_fb of eq. 4 leaves the active
        # bound s_dot <= 1 a slack of about eps_fb / (2 lambda) ~ 1e-7, which is not slowing
        s_dot = min(max(float(y_all[self.n]), 0.0), 1.0) if scaled else 1.0
        if s_dot >= TIME_SCALED_BELOW:
            s_dot = 1.0
        self._s_dot = s_dot
        gain = min(task.task_gain, 1.0 / h)
        if self._gain_set[0] is not problem or self._gain_set[1] != gain:
            problem.set_task_gain(gain)
            self._gain_set = (problem, gain)
        p_old = self.path_time
        if target_detail is None:
            _, target_detail = self._live.advance(p_old, h, t, out.flange_actual, self._status)
        if one_call:  # the measurement and the step in one compiled call where it can be
            report = solver.measure_and_step(h, self._q, v, self._phase, s_dot)
        else:
            problem.set_measurement(solver.t, self._q, v)
            if scaled:
                problem.set_phase(self._phase, s_dot)
            report = solver.step(h)
        self._commanded(report, h, s_dot, at_limit, correction, p_old, target_detail)

    def _commanded(
        self,
        report: StepReport,
        h: float,
        s_dot: float,
        at_limit: int,
        correction: float,
        p_old: float,
        target_detail: str,
    ) -> None:
        """After the solver's step of h [s] (its report) at path rate s_dot: the planner
        time, the phase, a pending path shape (p_old: the path time before [s]), the
        output's reason, detail and status."""
        out, solver = self.out, self._solver
        assert solver is not None
        self.tau = solver.t
        self._phase = self._phase + h * s_dot if self._scaled else self.tau
        if self._pending_path is not None:
            self._maybe_change_shape(p_old, self.path_time)
        out.commanded = True
        if correction > 0.0:
            out.reason = "clamped"
        else:
            out.reason = "time_scaled" if s_dot < TIME_SCALED_BELOW else "ok"
        out.detail = target_detail
        if at_limit >= 0:
            out.detail = f"position guard: joint {at_limit + 1} at its limit" + (
                f"; {target_detail}" if target_detail else ""
            )
        s = self._status
        s[_RESIDUAL_NORM] = report.residual
        s[_ACTIVE_CONSTRAINTS] = solver.active_constraints()
        s[_RECOVERED] = 1.0 if report.recovered else 0.0

    def _nonfinite_command(self) -> None:
        """The zero command for a non-finite solver output, and a re-initialisation."""
        self._zero("nonfinite_command", "the solver produced a non-finite y")
        self._needs_reset = True

    def _position_guard(self, q: Array, v: Array) -> int:
        """Clip v [rad/s] (n,) in place so that q [rad] (n,) + v H stays within the joint
        limits, H = position_guard_periods / rate (a joint already outside may only move
        back); returns the first joint it clipped, or -1 (the tick's guard does the same in
        :func:`._planner_kernels.guard_command`)."""
        rate = 1.0 / (self.config.limits.position_guard_periods * self._period)  # 1 / H [1/s]
        return int(_pk.position_guard(q, v, self._jlo, self._jhi, rate))

    def _late_desired(self, dt: float) -> Array:
        """The desired flange position [m] (3,) a reading dt [s] after the last tick is
        measured against.  On time (dt = one period) that is the point at the phase, where
        the last step went.  A late tick (dt longer) comes after the arm ran on with the
        last command for dt: its reading is measured against the point at the path time of
        the tick, phase + s_dot (dt - period) (up to the path's end), not against the one
        of the previous planner time, which would count the stall as a tracking error (a
        12 ms stall on the clover: 2 mm).  A live target's reference is defined up to the
        phase only: it keeps the point at the phase."""
        problem = self._problem
        assert problem is not None
        phase = self._phase
        if dt <= self._period or self._live.reference is not None or self._s_dot <= 0.0:
            return problem.desired_position(phase)
        ahead = phase + self._s_dot * (dt - self._period)
        end = self._path.shift + self.config.path.duration
        position = problem.path.sample(min(ahead, end)).position
        if plain_vector(position):
            return position
        return np.ascontiguousarray(position, dtype=np.float64)

    def _measure(self, q: Array, dt: float) -> float:
        """Advance the reference by dt [s] of the last command, then the flange desired (at
        tau) and actual (at q [rad] (n,)) into the output; returns the tracking error
        |w(q) - w_d| [m]."""
        out = self.out
        assert self._problem is not None
        # the desired sample at tau is the one the previous tick's data(tau) cached (read in
        # place: float64, C-ordered, (3,))
        source = (
            self._problem.desired_position(self._phase)
            if dt == self._period
            else self._late_desired(dt)
        )
        desired = out.flange_desired
        measure = self._measure_call
        rotation = None
        if measure is not None:  # one compiled call (position-only kinematics pass)
            rotation = self._measure_scratch[0]  # R(q), which the pass forms on the way
            error = measure(
                self._q_ref,
                dt,
                self._cmd,
                q,
                self._chain,
                out.flange_actual,
                *self._measure_scratch,
                source,
                desired,
                self._flange_error,
            )
        else:  # Pinocchio's forward kinematics (q validated by the gate)
            np.copyto(desired, source)
            _pk.advance_reference(self._q_ref, dt, self._cmd)
            actual = self.kinematics.flange_position_into(q, out.flange_actual)
            difference = np.subtract(actual, desired, out=self._flange_error)
            error = math.sqrt(float(difference.dot(difference)))  # as np.linalg.norm forms it
        self._status[_TRACKING_ERROR] = error
        self._live.measure(self._problem, self.tau, q, self._status, rotation)
        return error


def warm_up(config: PlannerConfig, kinematics: ArmKinematics) -> None:
    """Three throwaway ticks of a second planner on ``config`` (the start and two commanding
    ticks, on a float64 reading as a node's): the tick's compiled kernels (numba), their
    records' constructors and the QP reference load here (or compile, on the first start
    after an install), not in the first real ticks.  Raises only what a planner's
    construction raises (``Planner.step`` never raises)."""
    warm = Planner(config, kinematics)
    pose = np.array(config.path.start_pose, dtype=float)
    for k in range(3):
        warm.step(k * config.period, pose, None, 0.0)


def _tick_constants(config: PlannerConfig) -> tuple:
    """What :meth:`Planner._tick_in_one_call` reads of a config, looked up once per config:
    (config, state timeout [s], path duration - 1e-9 [s], smoothed command guard, the
    feedback (:data:`._planner_kernels.FEEDBACK_REFERENCE` or ``FEEDBACK_MEASURED``), the
    latency compensation on, the plausibility time tolerance [s], the tracking limit [m],
    1 / H [1/s] of the position guard, the task gain [1/s])."""
    safety, limits, task = config.safety, config.limits, config.task
    reference = task.feedback == "reference"
    return (
        config,
        safety.state_timeout,
        config.path.duration - 1e-9,
        limits.command_guard == "smoothed",
        _pk.FEEDBACK_REFERENCE if reference else _pk.FEEDBACK_MEASURED,
        task.latency_compensation and not reference,
        safety.plausibility_time_tolerance,
        safety.max_tracking_error,
        1.0 / (limits.position_guard_periods * config.period),
        task.task_gain,
    )


def _shape(config: PlannerConfig) -> dict[str, object]:
    """The path-shape fields (changed only at a cycle boundary)."""
    p = config.path
    return {"kind": p.kind, "size": p.size, "tilt_deg": p.tilt_deg, "goal": p.goal}


def _time_scaled(config: PlannerConfig) -> bool:
    """The time-scaled problem is in use: ``task.time_scaling`` on the position task of a
    built-in path (the pose task and a live target solve their own problems)."""
    task = config.task
    return task.time_scaling and task.kind == "position" and config.path.kind != "target"
