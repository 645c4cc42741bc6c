# SPDX-License-Identifier: Apache-2.0
"""The real-time planner runtime: one FOZNN step per control tick, with the safety layer.

Pure (numpy, Pinocchio through :mod:`.kinematics`): no rclpy.  The ROS node
(:mod:`foznn_planner.planner_node`) converts messages and calls :meth:`Planner.step` once per
timer tick; tests drive the same object on a kinematic plant.

Model/Data split: :class:`PlannerConfig` (frozen) is the model -- every solver, task, path and
safety setting; :class:`Planner` is the data -- the preallocated
:class:`~.cyclic_motion.CyclicMotionTVQP`, :class:`~.solver.ZNNSolver`, the integrated reference
and the output buffers, refilled in place every tick.

One active tick at clock time t [s] with the measured joint angles q (7,):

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
   the step h is the interval just elapsed (at least 1 / rate); on a late tick (h > 1 / k) the
   task gain is lowered to 1 / h for that step, so the sampled feedback stays stable.
3. v = clip(y, velocity_lower, velocity_upper) (last guard; the TVQP already bounds y by the
   smoothed bounds d^-(q) <= y <= d^+(q)); positions = the integrated reference
   q_ref <- q_ref + h v, started at the measured pose.

Start (:meth:`Planner.start`, or the first valid tick): the path starts at the flange position
of the start pose and the drift-free term psi = mu (theta - theta0) pulls towards that pose.
``start_from="measured"`` (default) uses the measured joint angles as the start pose (the arm
does not jump); ``start_from="configured"`` uses ``start_pose``: the task feedback k and psi then
pull the arm there from wherever it is (joint speed bounded by the velocity limits).  z(0) is the
QP reference at t = 0 (zeros if DAQP fails).

Safety: :meth:`Planner.step` never raises.  No start yet and no valid state -> zero, reason
``waiting``; state older than ``state_timeout`` -> zero velocity hold (``stale_state``); any
non-finite input -> zero (``nonfinite_state``); a solver exception -> zero (``solver_error``) and
a re-initialisation from the QP reference on the next active tick; a non-finite command -> zero
(``nonfinite_command``) and the same re-initialisation; a flange error above
``max_tracking_error`` (for example a path too fast for the velocity limits) -> zero, latched
until :meth:`Planner.restart` (``tracking_fault``); after ``path_cycles`` cycles (or the
point-to-point move) -> zero (``finished``).  A clamped command is still published
(``clamped``).  Every zero command also holds the integrated reference.

Reconfiguration (:meth:`Planner.reconfigure`) validates a new config at once (ValueError) and
applies it at the next tick: solver settings through ``ZNNSolver.configure`` (the state z is
kept); the task gain, mu, limits and the path period rebuild the problem (the path keeps its
phase: the path time is rescaled by T_new / T_old, so the desired position is continuous);
the path shape (kind, size, tilt) changes at the next cycle boundary, where the path is at its
start point at rest; ``start_from`` / ``start_pose`` at the next :meth:`start`.  ``joint_names``
and ``rate`` are structural (ValueError).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields, replace

import numpy as np
from numpy.typing import ArrayLike

from .cyclic_motion import DEFAULT_MU, FEEDBACK_STABILITY_LIMIT, CyclicMotionTVQP
from .joint_bounds import (
    DEFAULT_KAPPA,
    PAPER_LOWER_LIMITS,
    PAPER_UPPER_LIMITS,
    PAPER_VELOCITY_LOWER,
    PAPER_VELOCITY_UPPER,
    JointVelocityBounds,
)
from .kinematics import JOINT_NAMES, ROS_INITIAL_POSE, ArmKinematics
from .noise import NoiseModel, parse_noise
from .paths import PATH_KINDS, DesiredPath, PathSample, make_path
from .problem import Array
from .reference import solve_qp
from .schemes import SchemeParameters, scheme_names
from .solver import SolverConfig, ZNNSolver

__all__ = [
    "FEEDBACK_MODES",
    "NODE_TASK_GAIN",
    "PATH_KINDS",
    "REASONS",
    "ROS_INITIAL_POSE",
    "START_MODES",
    "STATUS_SIZE",
    "Planner",
    "PlannerConfig",
    "PlannerOutput",
]

START_MODES: tuple[str, ...] = ("measured", "configured")
FEEDBACK_MODES: tuple[str, ...] = ("reference", "measured")
#: Reason codes of :attr:`PlannerOutput.reason`.
REASONS: tuple[str, ...] = (
    "ok",
    "clamped",
    "waiting",
    "stale_state",
    "nonfinite_state",
    "solver_error",
    "nonfinite_command",
    "tracking_fault",
    "finished",
)
#: Length of the status vector (interfaces.STATUS_FIELDS).
STATUS_SIZE = 9
#: Default task gain k of the planner [1/s].  Lower than the kinematic experiment's
#: DEFAULT_TASK_GAIN (200 1/s): with the measured state of a real-time loop (ms-scale jitter and
#: latency) 50 1/s stays robust -- MuJoCo Rizon, clover 10 cm / 10 s, realtime pacing on a
#: loaded 2-core machine: 5.3 mm max error at k = 50, a tracking fault at k = 200; in lockstep
#: 0.41 mm (k = 50) against 0.17 mm (k = 200).
NODE_TASK_GAIN = 50.0
_MAX_STEP_PERIODS = 10.0  # a late tick advances the planner time by at most 10 periods
_LATE_FACTOR = 1.5  # a tick later than 1.5 periods counts as a deadline miss
_HISTORY = 512  # published commands kept for the latency compensation


#: Field kinds checked by :meth:`PlannerConfig.validated` (unlisted fields are floats).
_FIELD_KINDS: dict[str, str] = {
    "scheme": "str",
    "path_kind": "str",
    "feedback": "str",
    "start_from": "str",
    "noise": "str",
    "path_cycles": "int",
    "latency_compensation": "bool",
    "joint_names": "names",
    "joint_lower_limits": "vector",
    "joint_upper_limits": "vector",
    "velocity_lower": "vector",
    "velocity_upper": "vector",
    "start_pose": "vector",
}


def _vec(values: ArrayLike, name: str, n: int) -> Array:
    a = np.array(values, dtype=float)
    if a.shape != (n,) or not np.isfinite(a).all():
        raise ValueError(f"{name} must be {n} finite numbers, got {values!r}")
    return a


@dataclass(frozen=True)
class PlannerConfig:
    """Every solver, task, path and safety setting of the planner (frozen).

    Solver: scheme (``ptc`` or a comparison scheme), alpha (0, 1], gamma > 0 [1/s], t_c > 0 [s],
    r, kappa in (0, 1), zeta >= 0 (noise rejection; the paper uses 5 x the noise bound), eps_fb
    > 0 (FB perturbation), noise_observer_gain in [0, 1] (0 = the paper's model).
    Task: mu >= 0 [1/s] (psi weight), task_gain k >= 0 [1/s] (w_dot = w_d_dot + k (w_d - w)).
    Path: path_kind (``clover``, ``circle``, ``p2p``), path_size [m] (clover iota, circle radius
    or p2p distance along +x), path_period [s] (cycle period or p2p move time), path_tilt_deg
    [deg] (plane tilt about x), path_cycles (>= 1; 0 = repeat until stopped).
    Loop: rate [Hz] (structural), joint_names (7 names, structural; joint i maps to URDF joint i).
    Limits: joint_lower_limits / joint_upper_limits [rad] (7,), velocity_lower <= 0 <=
    velocity_upper [rad/s] (7,), bound_kappa in (0, 1) (smoothing buffer).
    Safety: state_timeout [s] (older joint state -> zero hold); max_tracking_error [m] (a
    larger flange error, e.g. an infeasible path, latches a zero-command fault; 0 = off);
    latency_compensation (predict the measured q forward over its age with the commands
    published meanwhile).
    Feedback: ``measured`` (default) -- theta is the measured joint angles (latency-
    compensated): the task loop closes through the arm and corrects its servo lag;
    ``reference`` -- theta is the integrated command q_ref (open loop through the arm: the
    arm's own servo tracks q_ref; the measured state still gives the start pose, the hold on
    stale state, the reported flange error and the tracking fault).  On the MuJoCo Rizon in
    lockstep (clover 5 cm / 4 s): measured 0.9 mm max error, reference 18 mm (servo lag).
    Start: start_from (``measured`` | ``configured``), start_pose [rad] (7,).
    Experiments: noise (spec of :func:`~.noise.parse_noise`, default ``none``).
    """

    scheme: str = "ptc"
    alpha: float = 0.5
    gamma: float = 2.0
    t_c: float = 0.1
    r: float = 0.5
    kappa: float = 0.5
    zeta: float = 0.0
    eps_fb: float = 1e-6
    noise_observer_gain: float = 0.0
    mu: float = DEFAULT_MU
    task_gain: float = NODE_TASK_GAIN
    path_kind: str = "clover"
    path_size: float = 0.10
    path_period: float = 10.0
    path_tilt_deg: float = 30.0
    path_cycles: int = 1
    rate: float = 1000.0
    joint_names: tuple[str, ...] = JOINT_NAMES
    joint_lower_limits: tuple[float, ...] = tuple(float(v) for v in PAPER_LOWER_LIMITS)
    joint_upper_limits: tuple[float, ...] = tuple(float(v) for v in PAPER_UPPER_LIMITS)
    velocity_lower: tuple[float, ...] = tuple(float(v) for v in PAPER_VELOCITY_LOWER)
    velocity_upper: tuple[float, ...] = tuple(float(v) for v in PAPER_VELOCITY_UPPER)
    bound_kappa: float = DEFAULT_KAPPA
    state_timeout: float = 0.02
    max_tracking_error: float = 0.1
    latency_compensation: bool = True
    feedback: str = "measured"
    start_from: str = "measured"
    start_pose: tuple[float, ...] = ROS_INITIAL_POSE
    noise: str = "none"

    # ------------------------------------------------------------------ derived
    @property
    def period(self) -> float:
        """Control period h = 1 / rate [s]."""
        return 1.0 / self.rate

    @property
    def path_duration(self) -> float:
        """Total path time [s]: cycles x period (inf for cycles = 0); the move time for p2p."""
        if self.path_kind == "p2p":
            return self.path_period
        return math.inf if self.path_cycles == 0 else self.path_cycles * self.path_period

    def solver_config(self) -> SolverConfig:
        """The validated :class:`SolverConfig` of these settings (ValueError on bad values)."""
        params = SchemeParameters(
            gamma=self.gamma,
            t_c=self.t_c,
            r=self.r,
            kappa=self.kappa,
            alpha=self.alpha,
            zeta=self.zeta,
        ).validated()
        return SolverConfig(
            scheme=self.scheme,
            params=params,
            eps_fb=self.eps_fb,
            noise_observer_gain=self.noise_observer_gain,
        ).validated()

    def noise_model(self) -> NoiseModel:
        """The injected noise model (ValueError on a bad spec)."""
        return parse_noise(self.noise)

    def velocity_bounds(self) -> JointVelocityBounds:
        """The smoothed joint-velocity bounds of these limits (ValueError on bad limits)."""
        return JointVelocityBounds(
            self.joint_lower_limits,
            self.joint_upper_limits,
            self.velocity_lower,
            self.velocity_upper,
            self.bound_kappa,
            self.bound_kappa,
        )

    def _check_types(self) -> None:
        """ValueError naming the first field whose value has the wrong type."""
        for f in fields(self):
            value = getattr(self, f.name)
            kind = _FIELD_KINDS.get(f.name, "float")
            if kind == "float":
                ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            elif kind == "int":
                ok = isinstance(value, int) and not isinstance(value, bool)
            elif kind == "bool":
                ok = isinstance(value, bool)
            elif kind == "str":
                ok = isinstance(value, str)
            elif kind == "names":
                ok = isinstance(value, (tuple, list)) and all(isinstance(v, str) for v in value)
            else:  # a vector of numbers
                ok = isinstance(value, (tuple, list, np.ndarray)) and all(
                    isinstance(v, (int, float, np.floating, np.integer))
                    and not isinstance(v, bool)
                    for v in value
                )
            if not ok:
                raise ValueError(
                    f"{f.name} has the wrong type: expected {kind}, got "
                    f"{type(value).__name__} {value!r}"
                )

    def validated(self) -> PlannerConfig:
        """Return self after checking every field and the cross-field rules.

        Raises ValueError with a message naming the offending setting(s).
        """

        def finite(name: str, value: float, low: float = -math.inf, strict: bool = False) -> None:
            ok = math.isfinite(value) and (value > low if strict else value >= low)
            if not ok:
                raise ValueError(
                    f"{name} must be finite and {'>' if strict else '>='} {low:g}, got {value}"
                )

        self._check_types()
        if self.scheme not in scheme_names():
            raise ValueError(
                f"scheme must be one of {', '.join(scheme_names())}, got {self.scheme!r}"
            )
        self.solver_config()
        self.noise_model()
        finite("rate", self.rate, 0.0, strict=True)
        finite("mu", self.mu, 0.0)
        finite("task_gain", self.task_gain, 0.0)
        if self.task_gain / self.rate >= FEEDBACK_STABILITY_LIMIT:
            raise ValueError(
                f"task_gain / rate = {self.task_gain / self.rate:g} must be < 2 "
                "(the sampled task feedback is unstable otherwise)"
            )
        if self.path_kind not in PATH_KINDS:
            raise ValueError(
                f"path_kind must be one of {', '.join(PATH_KINDS)}, got {self.path_kind!r}"
            )
        finite("path_size", self.path_size, 0.0, strict=True)
        finite("path_period", self.path_period, 0.0, strict=True)
        finite("path_tilt_deg", self.path_tilt_deg)
        if int(self.path_cycles) != self.path_cycles or self.path_cycles < 0:
            raise ValueError(f"path_cycles must be an integer >= 0, got {self.path_cycles}")
        if (
            len(self.joint_names) != 7
            or len(set(self.joint_names)) != 7
            or not all(isinstance(s, str) and s for s in self.joint_names)
        ):
            raise ValueError(
                f"joint_names must be 7 distinct non-empty names, got {list(self.joint_names)}"
            )
        lower = _vec(self.joint_lower_limits, "joint_lower_limits", 7)
        upper = _vec(self.joint_upper_limits, "joint_upper_limits", 7)
        if not np.all(lower < upper):
            bad = [int(i) + 1 for i in np.flatnonzero(lower >= upper)]
            raise ValueError(f"joint_lower_limits must be < joint_upper_limits (joints {bad})")
        vlo = _vec(self.velocity_lower, "velocity_lower", 7)
        vhi = _vec(self.velocity_upper, "velocity_upper", 7)
        if not (np.all(vlo <= 0.0) and np.all(vhi > 0.0)):
            raise ValueError("velocity limits must satisfy velocity_lower <= 0 < velocity_upper")
        if not 0.0 < self.bound_kappa < 1.0:
            raise ValueError(f"bound_kappa must lie in (0, 1), got {self.bound_kappa}")
        finite("state_timeout", self.state_timeout, 0.0, strict=True)
        finite("max_tracking_error", self.max_tracking_error, 0.0)
        if self.feedback not in FEEDBACK_MODES:
            raise ValueError(
                f"feedback must be one of {', '.join(FEEDBACK_MODES)}, got {self.feedback!r}"
            )
        if self.start_from not in START_MODES:
            raise ValueError(
                f"start_from must be one of {', '.join(START_MODES)}, got {self.start_from!r}"
            )
        pose = _vec(self.start_pose, "start_pose", 7)
        if np.any(pose <= lower) or np.any(pose >= upper):
            bad = [int(i) + 1 for i in np.flatnonzero((pose <= lower) | (pose >= upper))]
            raise ValueError(f"start_pose joints {bad} lie outside the joint limits")
        return self


@dataclass
class PlannerOutput:
    """What one tick produced (arrays refilled in place every tick: copy to keep them).

    velocities: joint-velocity command [rad/s] (7,) (zeros on hold/stop); positions: integrated
    reference [rad] (7,); status: (9,) in ``interfaces.STATUS_FIELDS`` order; flange_desired,
    flange_actual: w_d(tau) and w(q_meas) [m] (3,) (NaN before the start / for invalid input);
    time_from_start: tau [s]; commanded: a FOZNN command (not a zero hold) was produced;
    reason: one of :data:`REASONS`; detail: human-readable detail (e.g. the exception text).
    """

    velocities: Array = field(default_factory=lambda: np.zeros(7))
    positions: Array = field(default_factory=lambda: np.zeros(7))
    status: Array = field(default_factory=lambda: np.zeros(STATUS_SIZE))
    flange_desired: Array = field(default_factory=lambda: np.full(3, math.nan))
    flange_actual: Array = field(default_factory=lambda: np.full(3, math.nan))
    time_from_start: float = 0.0
    commanded: bool = False
    reason: str = "waiting"
    detail: str = ""


class _RetimedPath(DesiredPath):
    """``inner`` sampled at path time t - shift (the planner re-times the path on changes)."""

    def __init__(self, inner: DesiredPath, shift: float) -> None:
        self.inner, self.shift, self.p0 = inner, float(shift), inner.p0

    @property
    def duration(self) -> float:
        return self.inner.duration

    @property
    def is_cyclic(self) -> bool:
        return self.inner.is_cyclic

    def sample(self, t: float) -> PathSample:
        return self.inner.sample(t - self.shift)


def _make_path(config: PlannerConfig, p0: Array) -> DesiredPath:
    return make_path(
        config.path_kind,
        p0,
        config.path_size,
        config.path_period,
        math.radians(config.path_tilt_deg),
    )


_SOLVER_FIELDS = (
    "scheme",
    "alpha",
    "gamma",
    "t_c",
    "r",
    "kappa",
    "zeta",
    "eps_fb",
    "noise_observer_gain",
)
_PROBLEM_FIELDS = (
    "mu",
    "task_gain",
    "joint_lower_limits",
    "joint_upper_limits",
    "velocity_lower",
    "velocity_upper",
    "bound_kappa",
)
_SHAPE_FIELDS = ("path_kind", "path_size", "path_tilt_deg")
_STRUCTURAL_FIELDS = ("joint_names", "rate")


class Planner:
    """The real-time planner (see the module docstring for one tick).

    Args:
        config: the settings (validated here; ValueError on bad values).
        kinematics: arm model (default: a new :class:`~.kinematics.ArmKinematics` of the
            package's Rizon 4 URDF); not shared with other threads.
        clock: wall clock for the step compute time [s] (default ``time.perf_counter``).

    Attributes:
        config: the active config; started / finished flags; tau: planner time [s];
        deadline_misses: ticks whose compute time exceeded the period or that came more than
        1.5 periods late; solver, problem: the core objects (after :meth:`start`).
    """

    def __init__(
        self,
        config: PlannerConfig | None = None,
        kinematics: ArmKinematics | None = None,
        clock=time.perf_counter,
    ) -> None:
        self.config = (config or PlannerConfig()).validated()
        self.kinematics = kinematics if kinematics is not None else ArmKinematics()
        self._clock = clock
        self._pending: PlannerConfig | None = None
        self._pending_shape: PlannerConfig | None = None
        self._solver_config = self.config.solver_config()
        self._noise = self.config.noise_model()
        self._bounds = self.config.velocity_bounds()
        self._vlo = np.array(self.config.velocity_lower, dtype=float)
        self._vhi = np.array(self.config.velocity_upper, dtype=float)
        self.out = PlannerOutput()
        self._cmd = np.zeros(7)  # the command last published [rad/s]
        # the commands published at clock times _hist_t (ring buffer, for latency compensation)
        self._hist_t = np.full(_HISTORY, -math.inf)
        self._hist_v = np.zeros((_HISTORY, 7))
        self._hist_i = 0
        self._comp = np.zeros(7)
        self._q_ref = np.zeros(7)
        self._theta0 = np.zeros(7)
        self.problem: CyclicMotionTVQP | None = None
        self.solver: ZNNSolver | None = None
        self._path: _RetimedPath | None = None
        self.started = False
        self.finished = False
        self.tau = 0.0
        self.deadline_misses = 0
        self._t_last = math.nan
        self._needs_reset = False

    # ------------------------------------------------------------------ configuration
    def reconfigure(self, config: PlannerConfig) -> None:
        """Validate ``config`` now and apply it at the next tick (see the module docstring).

        Raises ValueError for invalid values or a change of a structural field (joint_names,
        rate); the active config is then unchanged.
        """
        config = config.validated()
        for name in _STRUCTURAL_FIELDS:
            if getattr(config, name) != getattr(self.config, name):
                raise ValueError(f"{name} is structural and cannot change while running")
        config.solver_config()
        config.velocity_bounds()
        self._pending = config

    def _apply_pending(self) -> None:
        new, old = self._pending, self.config
        if new is None:
            return
        self._pending = None
        if any(getattr(new, f) != getattr(old, f) for f in _SOLVER_FIELDS):
            self._solver_config = new.solver_config()
            if self.solver is not None:
                self.solver.configure(self._solver_config)
        if new.noise != old.noise:
            self._noise = new.noise_model()
            if self.solver is not None:
                self.solver.noise = self._noise
        self._vlo = np.array(new.velocity_lower, dtype=float)
        self._vhi = np.array(new.velocity_upper, dtype=float)
        rebuild = any(getattr(new, f) != getattr(old, f) for f in _PROBLEM_FIELDS)
        if rebuild:
            self._bounds = new.velocity_bounds()
        shape_changed = any(getattr(new, f) != getattr(old, f) for f in _SHAPE_FIELDS)
        # the shape waits for the next cycle boundary: keep the old shape in the active config
        applied = new
        if shape_changed and self.started:
            self._pending_shape = new
            applied = replace(new, **{f: getattr(old, f) for f in _SHAPE_FIELDS})
        elif not shape_changed:
            self._pending_shape = None
        self.config = applied
        if self.started and self._path is not None:
            if applied.path_period != old.path_period:
                p = self.tau - self._path.shift
                p_new = p * applied.path_period / old.path_period
                self._rebuild(applied, self.tau - p_new)
            elif rebuild:
                self._rebuild(applied, self._path.shift)

    def _rebuild(self, config: PlannerConfig, shift: float) -> None:
        """New path (same p0, new shift) and problem; keeps the measurement and the state z."""
        old_problem, solver = self.problem, self.solver
        assert old_problem is not None and solver is not None
        self._path = _RetimedPath(_make_path(config, self._path.p0), shift)
        problem = CyclicMotionTVQP.from_path(
            self.kinematics,
            self._path,
            self._theta0,
            bounds=self._bounds,
            mu=config.mu,
            task_gain=config.task_gain,
        )
        problem.set_measurement(old_problem.t_meas, old_problem.theta_meas, old_problem.command)
        self.problem = problem
        solver.problem = problem
        solver.reset(solver.t, solver.z)

    def _maybe_change_shape(self, p_old: float, p_new: float) -> None:
        """Apply a pending path-shape change when the path time crosses a cycle boundary."""
        new = self._pending_shape
        if new is None or self.config.path_kind == "p2p":
            return
        period = self.config.path_period
        if math.floor(p_new / period + 1e-9) > math.floor(p_old / period + 1e-9):
            self._pending_shape = None
            shape = {f: getattr(new, f) for f in _SHAPE_FIELDS}
            if new.path_kind == "p2p":  # a p2p move cannot continue a cycle count
                shape["path_kind"] = self.config.path_kind
            self.config = replace(self.config, **shape)
            assert self._path is not None
            self._rebuild(self.config, self._path.shift)

    # ------------------------------------------------------------------ start
    def restart(self) -> None:
        """Clear a latched fault and the finished flag: the next valid tick starts the path
        afresh from the measured joint angles (``start_from`` as configured)."""
        self.started = False
        self.finished = False
        self._fault = False

    def start(self, t: float, q: ArrayLike) -> None:
        """Start the path at clock time t [s] from the measured joint angles q [rad] (7,).

        The start pose theta0 is q (``start_from="measured"``) or ``start_pose``; the path
        starts at the flange position of theta0.  Raises ValueError for non-finite input.
        """
        self._apply_pending()
        self._pending_shape = None
        cfg = self.config
        q = _vec(q, "q", 7)
        if not math.isfinite(float(t)):
            raise ValueError(f"t must be finite, got {t}")
        theta0 = q.copy() if cfg.start_from == "measured" else np.array(cfg.start_pose)
        self._theta0 = theta0
        p0 = self.kinematics.evaluate(theta0).position
        self._path = _RetimedPath(_make_path(cfg, p0), 0.0)
        problem = CyclicMotionTVQP.from_path(
            self.kinematics,
            self._path,
            theta0,
            bounds=self._bounds,
            mu=cfg.mu,
            task_gain=cfg.task_gain,
        )
        problem.set_measurement(0.0, q, np.zeros(7))
        z0 = None
        try:
            z0 = solve_qp(problem.data(0.0)).state()
        except (RuntimeError, ValueError):
            z0 = None
        if self.solver is None:
            self.solver = ZNNSolver(problem, self._solver_config, self._noise)
        else:
            self.solver.problem = problem
            self.solver.configure(self._solver_config)
            self.solver.noise = self._noise
        self.problem = problem
        self.solver.reset(0.0, z0)
        self._cmd[:] = 0.0
        self._q_ref[:] = q
        self.tau = 0.0
        self._t_last = float(t)
        self.started, self.finished, self._needs_reset = True, False, False
        self._fault = False

    @property
    def path_time(self) -> float:
        """Time along the path [s] (differs from tau after a period change)."""
        return self.tau - self._path.shift if self._path is not None else 0.0

    @property
    def theta0(self) -> Array:
        """The start pose [rad] (7,) (a copy)."""
        return self._theta0.copy()

    def desired(self, tau: float | None = None) -> PathSample:
        """Desired flange motion at planner time tau [s] (default: now); needs a start."""
        if self._path is None:
            raise RuntimeError("the planner has not started")
        return self._path.sample(self.tau if tau is None else float(tau))

    # ------------------------------------------------------------------ tick
    def step(
        self, t: float, q_meas: ArrayLike, qd_meas: ArrayLike | None = None, state_age: float = 0.0
    ) -> PlannerOutput:
        """One control tick at clock time t [s] with the measured joint angles q_meas [rad]
        (7,) (``None``: no state received yet), velocities qd_meas [rad/s] (7,) (optional, only
        checked for finiteness) and the age of that state [s].  Never raises; returns
        :attr:`out` (refilled in place).  When the clock did not advance since the last tick
        (the start tick, paused simulation time) the previous command is repeated."""
        tic = self._clock()
        out = self.out
        out.detail = ""
        try:
            self._tick(float(t), q_meas, qd_meas, float(state_age))
        except Exception as err:
            self._zero("solver_error", f"{type(err).__name__}: {err}")
            self._needs_reset = True
        self._record(float(t))
        elapsed = self._clock() - tic
        if elapsed > self.config.period:
            self.deadline_misses += 1
        s = out.status
        s[0] = self.tau
        s[3] = elapsed
        s[4] = self.deadline_misses
        s[7] = state_age if math.isfinite(state_age) else math.inf
        s[8] = 1.0 if out.commanded else 0.0
        out.time_from_start = self.tau
        return out

    def _zero(self, reason: str, detail: str = "") -> None:
        out = self.out
        out.velocities[:] = 0.0
        out.positions[:] = self._q_ref
        out.commanded = False
        out.reason, out.detail = reason, detail
        out.status[1] = self.solver.report.residual if self.solver is not None else math.nan
        out.status[5:7] = 0.0
        self._cmd[:] = 0.0

    def _tick(
        self, t: float, q_meas: ArrayLike, qd_meas: ArrayLike | None, state_age: float
    ) -> None:
        out = self.out
        self._apply_pending()
        if q_meas is None:  # no joint state received yet
            self._zero("stale_state" if self.started else "waiting", "no joint state")
            return
        q = np.asarray(q_meas, dtype=float)
        valid = (
            q.shape == (7,)
            and bool(np.isfinite(q).all())
            and math.isfinite(t)
            and math.isfinite(state_age)
        )
        if valid and qd_meas is not None:
            qd = np.asarray(qd_meas, dtype=float)
            valid = qd.shape == (7,) and bool(np.isfinite(qd).all())
        if not valid:
            out.flange_actual[:] = math.nan
            out.status[2] = math.nan
            self._zero("nonfinite_state", "non-finite or mis-shaped joint state or time")
            return
        fresh = state_age <= self.config.state_timeout
        if not self.started:
            if not fresh:
                self._zero("waiting", f"joint state {state_age:.3g} s old")
                return
            self.start(t, q)
        late = t - self._t_last > _LATE_FACTOR * self.config.period
        dt = min(max(t - self._t_last, 0.0), _MAX_STEP_PERIODS * self.config.period)
        self._t_last = t
        # the arm applied the command published at the previous tick over the elapsed dt
        self._q_ref += dt * self._cmd
        self._measure(q)
        if self.config.feedback == "reference":
            q = self._q_ref.copy()  # the integrated command: the arm's servo tracks it
        elif self.config.latency_compensation and state_age > 0.0:
            q = q + self._commanded_motion(t - state_age, t)
        if not fresh:
            self._zero("stale_state", f"joint state {state_age:.3g} s old")
            return
        limit = self.config.max_tracking_error
        if self._fault or (limit > 0.0 and out.status[2] > limit):
            self._fault = True
            self._zero("tracking_fault", f"flange error {out.status[2]:.3g} m > {limit:g} m")
            return
        if self.finished or self.path_time >= self.config.path_duration - 1e-9:
            self.finished = True
            self._zero("finished")
            return
        if late:
            self.deadline_misses += 1
        if dt <= 1e-9 and out.commanded:  # the clock did not advance (paused sim time): repeat
            return
        problem, solver = self.problem, self.solver
        assert problem is not None and solver is not None
        if self._needs_reset:
            self._needs_reset = False
            problem.set_measurement(solver.t, q, np.zeros(7))
            try:
                z0 = solve_qp(problem.data(solver.t)).state()
            except (RuntimeError, ValueError):
                z0 = None
            solver.reset(solver.t, z0)
        y = solver.y  # the command for [tau, tau + h], computed at the previous tick
        if not np.isfinite(y).all():
            self._zero("nonfinite_command", "the solver produced a non-finite y")
            self._needs_reset = True
            return
        v = out.velocities
        np.clip(y, self._vlo, self._vhi, out=v)
        clamped = bool(np.any(v != y))
        self._cmd[:] = v
        # one step ahead (as experiments/rizon.py): the data at tau + h use the prediction
        # theta + h v, exact when the arm applies v until the next tick.  h = the interval
        # just elapsed (the best guess of the next one), at least 1 / rate; on late ticks the
        # task gain drops to 1 / h so the sampled feedback stays stable (h k <= 1 < 2)
        h = max(dt, self.config.period)
        problem.set_task_gain(min(self.config.task_gain, 1.0 / h))
        p_old = self.path_time
        problem.set_measurement(solver.t, q, v)
        report = solver.step(h)
        self.tau = solver.t
        self._maybe_change_shape(p_old, self.path_time)
        out.positions[:] = self._q_ref + h * v  # where the reference is at the next tick
        out.commanded = True
        out.reason = "clamped" if clamped else "ok"
        s = out.status
        s[1] = report.residual
        s[5] = float(np.count_nonzero(solver.ws.lambda1 < 0.5))
        s[6] = 1.0 if report.recovered else 0.0

    def _record(self, t: float) -> None:
        """Remember the command published at clock time t [s]."""
        if not math.isfinite(t):
            return
        i = self._hist_i = (self._hist_i + 1) % _HISTORY
        self._hist_t[i] = t
        self._hist_v[i] = self.out.velocities

    def _commanded_motion(self, t0: float, t1: float) -> Array:
        """Integral of the published command over [t0, t1] [rad] (7,): how far the arm moved
        while the joint state travelled (each command holds until the next one)."""
        comp = self._comp
        comp[:] = 0.0
        end = t1
        i = self._hist_i
        for _ in range(_HISTORY):
            ti = self._hist_t[i]
            if not math.isfinite(ti):
                break
            start = max(ti, t0)
            if end > start:
                comp += (end - start) * self._hist_v[i]
            if ti <= t0:
                break
            end = min(end, ti)
            i = (i - 1) % _HISTORY
        return comp

    def _measure(self, q: Array) -> None:
        """Flange desired (at tau) and actual (at q) into the output."""
        out = self.out
        assert self.problem is not None
        # position-only forward kinematics (no Jacobian, no bounds, no cache pollution); the
        # desired sample at tau is the one the previous tick's data(tau) cached
        out.flange_actual[:] = self.kinematics.flange_position(q)
        out.flange_desired[:] = self.problem.desired(self.tau).position
        out.status[2] = float(np.linalg.norm(out.flange_actual - out.flange_desired))
