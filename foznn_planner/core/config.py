# SPDX-License-Identifier: Apache-2.0
"""The planner's frozen configuration: one object per job, validated once, when it is built.

:class:`PlannerConfig` nests

* :class:`ZNNSettings` -- the design formula and its parameters (eq. 12, Table 2), one type for
  the planner node and both experiments;
* :class:`TaskConfig` -- the TVQP of eq. 21 (mu, the task gain k, the feedback source);
* :class:`PathConfig` -- the desired path and the start pose;
* :class:`LimitsConfig` -- joint-angle and joint-velocity limits (the velocity limits capped at
  the hardware's), the smoothing, the command guard and the position guard's horizon;
* :class:`SafetyConfig` -- state timeout, tracking-fault threshold and the plausibility gate of
  the measured joint angles;
* :class:`~.targets.TargetConfig` -- the live target's reference filter (``path_kind: target``);

plus the loop settings (rate, joint names), the injected noise and the initial state.  Every
dataclass checks its own fields in ``__post_init__`` (ValueError naming the field), so a
config that exists is valid; reconfiguration compares the sub-objects
(``new.znn != old.znn``), not lists of field names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .cyclic_motion import DEFAULT_MU, FEEDBACK_STABILITY_LIMIT
from .joint_bounds import DEFAULT_KAPPA, JointVelocityBounds
from .noise import NoiseModel, parse_noise
from .paths import PATH_KINDS, DesiredPath, make_path
from .problem import Array
from .robot import RIZON4
from .schemes import SchemeParameters, scheme_names
from .solver import DISCRETISATIONS, SolverConfig
from .targets import TargetConfig

__all__ = [
    "COMMAND_GUARDS",
    "FEEDBACK_MODES",
    "INIT_MODES",
    "NODE_TASK_GAIN",
    "PLANNER_PATH_KINDS",
    "START_MODES",
    "TASK_KINDS",
    "ZETA_FACTOR",
    "LimitsConfig",
    "PathConfig",
    "PlannerConfig",
    "SafetyConfig",
    "TaskConfig",
    "ZNNSettings",
]

START_MODES: tuple[str, ...] = ("measured", "configured")
#: The path kinds of the planner: the closed-form paths and ``target`` (a live target through
#: the reference filter of :mod:`.targets`, built by the planner itself).
PLANNER_PATH_KINDS: tuple[str, ...] = (*PATH_KINDS, "target")
#: The equality rows: the flange position (m = 3, eq. 21) or the full pose (m = 6,
#: :mod:`.pose_task`).
TASK_KINDS: tuple[str, ...] = ("position", "pose")
FEEDBACK_MODES: tuple[str, ...] = ("reference", "measured")
#: The command guard, the last clamp of the solver's y before it is published:
#: ``flat`` -- the flat velocity limits velocity_lower <= v <= velocity_upper;
#: ``smoothed`` -- the smoothed bounds d^-(theta) <= v <= d^+(theta) of the TVQP itself (they
#: also fold in the joint-angle limits); ``none`` -- y unchanged (the paper's model).
COMMAND_GUARDS: tuple[str, ...] = ("flat", "smoothed", "none")
#: How the network's state z(0) is set: the QP reference z*(0) (DAQP) or zeros.
INIT_MODES: tuple[str, ...] = ("reference", "zero")
#: Default task gain k of the planner node [1/s].  Lower than the kinematic experiment's
#: DEFAULT_TASK_GAIN (200 1/s): with the measured state of a real-time loop (ms-scale jitter and
#: latency) 50 1/s stays robust -- MuJoCo Rizon, clover 10 cm / 10 s, realtime pacing on a
#: loaded 2-core machine: 5.3 mm max error at k = 50, a tracking fault at k = 200; in lockstep
#: 0.41 mm (k = 50) against 0.17 mm (k = 200).
NODE_TASK_GAIN = 50.0
#: zeta = ZETA_FACTOR x the bound on ||delta||_2 when ``ZNNSettings.zeta`` is None.
ZETA_FACTOR = 5.0


def _finite(name: str, value: float, low: float = -math.inf, strict: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(
            f"{name} has the wrong type: expected a number, got {type(value).__name__} {value!r}"
        )
    ok = math.isfinite(value) and (value > low if strict else value >= low)
    if not ok:
        raise ValueError(
            f"{name} must be finite and {'>' if strict else '>='} {low:g}, got {value}"
        )


def _choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}, got {value!r}")


def _vector(name: str, values: object, n: int) -> Array:
    ok = isinstance(values, (tuple, list, np.ndarray)) and all(
        isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)
        for v in values  # type: ignore[union-attr]
    )
    if not ok:
        raise ValueError(f"{name} has the wrong type: expected {n} numbers, got {values!r}")
    a = np.array(values, dtype=float)
    if a.shape != (n,) or not np.isfinite(a).all():
        raise ValueError(f"{name} must be {n} finite numbers, got {values!r}")
    return a


def _freeze(obj: object, name: str) -> None:
    """Store a list/array field as a tuple of floats (frozen dataclasses hash and compare)."""
    value = getattr(obj, name)
    if isinstance(value, (list, np.ndarray)):
        object.__setattr__(obj, name, tuple(float(v) for v in value))


@dataclass(frozen=True)
class ZNNSettings:
    """The design formula and its parameters, as people set them.

    scheme: ``ptc`` (PTC-NT-FOZNN, eq. 12) or a comparison scheme of Table 2; alpha in (0, 1]
    (ptc only); gamma > 0 [1/s] (cancels out of ptc by construction, eq. 12: the gain is
    (1 + t_c^alpha ...)/(alpha t_c^alpha ...) with no gamma; it scales the other schemes);
    t_c > 0 [s] predefined time; r, kappa in (0, 1); zeta >= 0 the noise-rejection gain, or
    ``None`` for the paper's rule 5 x the noise bound, read as the bound on ||delta||_2
    (:meth:`solver_config`); eps_fb > 0 the FB perturbation (eq. 4); noise_observer_gain in
    [0, 1] (0 = the paper's model); discretisation ``exact`` | ``euler``.
    """

    scheme: str = "ptc"
    alpha: float = 0.5
    gamma: float = 2.0
    t_c: float = 0.1
    r: float = 0.5
    kappa: float = 0.5
    zeta: float | None = 0.0
    eps_fb: float = 1e-6
    noise_observer_gain: float = 0.0
    discretisation: str = "exact"

    def __post_init__(self) -> None:
        _choice("scheme", self.scheme, tuple(scheme_names()))
        _choice("discretisation", self.discretisation, DISCRETISATIONS)
        for name in ("alpha", "gamma", "t_c", "r", "kappa", "eps_fb", "noise_observer_gain"):
            _finite(name, getattr(self, name))
        if self.zeta is not None:
            _finite("zeta", self.zeta, 0.0)
        self.solver_config(0.0)  # the scheme's and the solver's own range checks

    def solver_config(self, noise_norm_bound: float = 0.0) -> SolverConfig:
        """The :class:`SolverConfig`; zeta ``None`` -> ZETA_FACTOR (5) x ``noise_norm_bound``,
        a bound on ||delta||_2 (:meth:`~.noise.NoiseModel.norm_bound`: 5 sqrt(N) c for a
        per-component bound c in dimension N = n + m + l).

        Our reading of the paper's rule "zeta = 5 x the noise bound": PTC's noise term is
        norm-based (zeta epsilon / ||epsilon||, eq. 12), so it rejects delta only when
        zeta > ||delta||_2, which is up to sqrt(N) times the per-component bound.  Measured
        (section 4.1, N = 7, ``constant:0.5``): zeta = 1.0 fails (median residual 1.8e-2),
        1.5 works (threshold sqrt(7) x 0.5 = 1.32); for the Rizon (N = 24) 5 c = 17.07 leaves
        about 2 % over the paper's ||delta|| of about 16.7.  The comparison schemes' sign terms
        (zeta sign(epsilon)) act per component; the larger zeta bounds their noise as well.
        """
        zeta = ZETA_FACTOR * noise_norm_bound if self.zeta is None else self.zeta
        params = SchemeParameters(
            gamma=self.gamma, t_c=self.t_c, r=self.r, kappa=self.kappa, alpha=self.alpha, zeta=zeta
        ).validated()
        return SolverConfig(
            scheme=self.scheme,
            params=params,
            eps_fb=self.eps_fb,
            discretisation=self.discretisation,
            noise_observer_gain=self.noise_observer_gain,
        ).validated()


@dataclass(frozen=True)
class TaskConfig:
    """The TVQP of eq. 21.

    mu >= 0 [1/s]: weight of psi = mu (theta - theta0); task_gain k >= 0 [1/s]:
    w_dot = w_d_dot + k (w_d - w); feedback: ``measured`` (theta = the measured joint angles,
    latency-compensated: the task loop closes through the arm and corrects its servo lag) or
    ``reference`` (theta = the integrated command q_ref; the arm's own servo tracks it);
    latency_compensation: predict the measured q over its age with the commands published
    meanwhile (feedback ``measured``); time_scaling: solve the time-scaled problem
    (:class:`~.time_scaling.TimeScaledTVQP`: the path phase rate s_dot in [0, 1] is a decision
    variable, so a path faster than the joint limits allow slows down and the flange stays on
    the curve) instead of eq. 21 (:class:`~.cyclic_motion.CyclicMotionTVQP`, whose hard task
    equality has no solution on such a path); default on (a real arm should slow down, not run
    away; it applies to the position task on a built-in path: the pose task and a live target
    solve their own problem); the paper's experiment turns it off; kind: ``position``
    (eq. 21) or ``pose`` (:data:`TASK_KINDS`).
    """

    mu: float = DEFAULT_MU
    task_gain: float = NODE_TASK_GAIN
    feedback: str = "measured"
    latency_compensation: bool = True
    kind: str = "position"
    time_scaling: bool = True

    def __post_init__(self) -> None:
        _choice("task", self.kind, TASK_KINDS)
        _finite("mu", self.mu, 0.0)
        _finite("task_gain", self.task_gain, 0.0)
        _choice("feedback", self.feedback, FEEDBACK_MODES)
        for name in ("latency_compensation", "time_scaling"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class PathConfig:
    """The desired path and where it starts.

    kind: ``clover`` | ``circle`` | ``p2p``; size [m]: clover iota, circle radius or the p2p
    distance along +x; period [s]: cycle period or p2p move time; tilt_deg [deg]: plane tilt
    about x; cycles >= 0 (0 = repeat until stopped); goal: absolute p2p goal [m] (3,) or None;
    start_from: ``measured`` (theta0 = the measured joint angles: the arm does not jump) or
    ``configured`` (theta0 = start_pose [rad] (n,), pulled there by the task feedback and psi).
    """

    kind: str = "clover"
    size: float = 0.10
    period: float = 10.0
    tilt_deg: float = 30.0
    cycles: int = 1
    goal: tuple[float, float, float] | None = None
    start_from: str = "measured"
    start_pose: tuple[float, ...] = RIZON4.initial_pose

    def __post_init__(self) -> None:
        _choice("path_kind", self.kind, PLANNER_PATH_KINDS)
        _finite("path_size", self.size, 0.0, strict=True)
        _finite("path_period", self.period, 0.0, strict=True)
        _finite("path_tilt_deg", self.tilt_deg)
        if isinstance(self.cycles, bool) or not isinstance(self.cycles, int) or self.cycles < 0:
            raise ValueError(f"path_cycles must be an integer >= 0, got {self.cycles!r}")
        if self.goal is not None:
            if self.kind != "p2p":
                raise ValueError("path_goal is only meaningful with path_kind 'p2p'")
            _vector("path_goal", self.goal, 3)
            _freeze(self, "goal")
        _choice("start_from", self.start_from, START_MODES)
        _vector("start_pose", self.start_pose, len(self.start_pose))
        _freeze(self, "start_pose")

    @property
    def duration(self) -> float:
        """Total path time [s]: cycles x period (inf for cycles = 0); the move time for p2p."""
        if self.kind == "p2p":
            return self.period
        if self.kind == "target":
            return math.inf
        return math.inf if self.cycles == 0 else self.cycles * self.period

    def make(self, p0: Array) -> DesiredPath:
        """The path object starting at the flange position p0 [m] (3,)."""
        return make_path(
            self.kind, p0, self.size, self.period, math.radians(self.tilt_deg), self.goal
        )


@dataclass(frozen=True)
class LimitsConfig:
    """Joint limits [rad], velocity limits [rad/s] (each (n,)), smoothing and the guards.

    velocity_lower <= 0 < velocity_upper, and |velocity_lower|, velocity_upper at most
    hardware_velocity [rad/s] (n,) (the arm's own limits, default ``RIZON4.hardware_velocity``;
    not a parameter); bound_kappa in (0, 1): kappa1 = kappa2 of the smoothed buffer;
    command_guard: one of :data:`COMMAND_GUARDS`; position_guard_periods >= 1: the position
    guard's horizon in control periods (every command is clipped so that
    joint + v x horizon stays within joint_lower..joint_upper, whatever the command guard).
    """

    joint_lower: tuple[float, ...] = RIZON4.paper_lower
    joint_upper: tuple[float, ...] = RIZON4.paper_upper
    velocity_lower: tuple[float, ...] = tuple(-RIZON4.paper_velocity_bound for _ in range(7))
    velocity_upper: tuple[float, ...] = tuple(RIZON4.paper_velocity_bound for _ in range(7))
    bound_kappa: float = DEFAULT_KAPPA
    command_guard: str = "flat"
    position_guard_periods: float = 10.0
    hardware_velocity: tuple[float, ...] = RIZON4.hardware_velocity

    def __post_init__(self) -> None:
        n = len(self.joint_lower) if isinstance(self.joint_lower, (tuple, list)) else 7
        lower = _vector("joint_lower_limits", self.joint_lower, n)
        upper = _vector("joint_upper_limits", self.joint_upper, n)
        if not np.all(lower < upper):
            bad = [int(i) + 1 for i in np.flatnonzero(lower >= upper)]
            raise ValueError(f"joint_lower_limits must be < joint_upper_limits (joints {bad})")
        vlo = _vector("velocity_lower", self.velocity_lower, n)
        vhi = _vector("velocity_upper", self.velocity_upper, n)
        if not (np.all(vlo <= 0.0) and np.all(vhi > 0.0)):
            raise ValueError("velocity limits must satisfy velocity_lower <= 0 < velocity_upper")
        hardware = _vector("hardware_velocity", self.hardware_velocity, n)
        if not np.all(hardware > 0.0):
            raise ValueError(f"hardware_velocity must be > 0, got {self.hardware_velocity}")
        for name, values in (("velocity_lower", vlo), ("velocity_upper", vhi)):
            over = np.flatnonzero(np.abs(values) > hardware)
            if over.size:
                i = int(over[0])
                raise ValueError(
                    f"{name} joint {i + 1}: {values[i]:g} rad/s is beyond the hardware "
                    f"velocity limit +-{hardware[i]:g} rad/s (joints "
                    f"{[int(j) + 1 for j in over]} exceed it)"
                )
        _finite("bound_kappa", self.bound_kappa)
        if not 0.0 < self.bound_kappa < 1.0:
            raise ValueError(f"bound_kappa must lie in (0, 1), got {self.bound_kappa}")
        _choice("command_guard", self.command_guard, COMMAND_GUARDS)
        _finite("position_guard_periods", self.position_guard_periods, 1.0)
        for name in (
            "joint_lower",
            "joint_upper",
            "velocity_lower",
            "velocity_upper",
            "hardware_velocity",
        ):
            _freeze(self, name)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joint_lower)

    def velocity_bounds(self) -> JointVelocityBounds:
        """The smoothed joint-velocity bounds of these limits."""
        return JointVelocityBounds(
            self.joint_lower,
            self.joint_upper,
            self.velocity_lower,
            self.velocity_upper,
            self.bound_kappa,
            self.bound_kappa,
        )


@dataclass(frozen=True)
class SafetyConfig:
    """The tick's safety settings.

    state_timeout > 0 [s]: an older joint state gives a zero hold; max_tracking_error >= 0
    [m]: a larger flange error latches a zero-command fault (0 = off).

    The plausibility gate of the measured joint angles (a reading it rejects gives a zero
    command, reason ``implausible_state``): plausibility_margin >= 0 [rad]: a joint reading
    further than this outside its limits (the wider of the configured and the arm model's hard
    limits) is implausible; plausibility_time_tolerance >= 0 [s]: a joint may move from the
    last plausible reading by at most hardware_velocity x (|stamp difference| + this
    tolerance); implausible_latch_ticks >= 1: that many consecutive implausible ticks latch the
    fault until :meth:`~.planner.Planner.restart`.
    """

    state_timeout: float = 0.02
    max_tracking_error: float = 0.1
    plausibility_margin: float = 0.1
    plausibility_time_tolerance: float = 0.02
    implausible_latch_ticks: int = 10

    def __post_init__(self) -> None:
        _finite("state_timeout", self.state_timeout, 0.0, strict=True)
        _finite("max_tracking_error", self.max_tracking_error, 0.0)
        _finite("plausibility_margin", self.plausibility_margin, 0.0)
        _finite("plausibility_time_tolerance", self.plausibility_time_tolerance, 0.0)
        ticks = self.implausible_latch_ticks
        if isinstance(ticks, bool) or not isinstance(ticks, int) or ticks < 1:
            raise ValueError(f"implausible_latch_ticks must be an integer >= 1, got {ticks!r}")


@dataclass(frozen=True)
class PlannerConfig:
    """Every setting of the planner (frozen; validated when built).

    znn, task, path, limits, safety, target: the sub-configurations above; rate [Hz] (structural);
    joint_names: n distinct names (structural; joint i maps to URDF joint i); noise: spec of
    :func:`~.noise.parse_noise` injected into the ZNN dynamics (experiments; default ``none``);
    init: z(0) from the QP reference or zeros (:data:`INIT_MODES`).
    """

    znn: ZNNSettings = field(default_factory=ZNNSettings)
    task: TaskConfig = field(default_factory=TaskConfig)
    path: PathConfig = field(default_factory=PathConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    rate: float = 1000.0
    joint_names: tuple[str, ...] = RIZON4.joint_names
    noise: str = "none"
    init: str = "reference"

    def __post_init__(self) -> None:
        for name, kind in (
            ("znn", ZNNSettings),
            ("task", TaskConfig),
            ("path", PathConfig),
            ("limits", LimitsConfig),
            ("safety", SafetyConfig),
            ("target", TargetConfig),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(
                    f"{name} must be a {kind.__name__}, got {type(getattr(self, name)).__name__}"
                )
        _finite("rate", self.rate, 0.0, strict=True)
        if self.task.task_gain / self.rate >= FEEDBACK_STABILITY_LIMIT:
            raise ValueError(
                f"task_gain / rate = {self.task.task_gain / self.rate:g} must be < 2 "
                "(the sampled task feedback is unstable otherwise)"
            )
        names = self.joint_names
        n = self.limits.n
        if (
            not isinstance(names, (tuple, list))
            or len(names) != n
            or len(set(names)) != n
            or not all(isinstance(s, str) and s for s in names)
        ):
            raise ValueError(
                f"joint_names must be {n} distinct non-empty names, got "
                f"{list(names) if isinstance(names, (tuple, list)) else names!r}"
            )
        object.__setattr__(self, "joint_names", tuple(names))
        if len(self.path.start_pose) != n:
            raise ValueError(f"start_pose must be {n} finite numbers, got {self.path.start_pose}")
        pose = np.asarray(self.path.start_pose)
        lower, upper = np.asarray(self.limits.joint_lower), np.asarray(self.limits.joint_upper)
        if np.any(pose <= lower) or np.any(pose >= upper):
            bad = [int(i) + 1 for i in np.flatnonzero((pose <= lower) | (pose >= upper))]
            raise ValueError(
                f"start_pose joints {bad} lie outside the joint limits "
                "(joint_lower_limits, joint_upper_limits)"
            )
        if not isinstance(self.noise, str):
            raise ValueError(
                f"noise has the wrong type: expected a string, got "
                f"{type(self.noise).__name__} {self.noise!r}"
            )
        self.noise_model()
        _choice("init", self.init, INIT_MODES)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.limits.n

    @property
    def period(self) -> float:
        """Control period h = 1 / rate [s]."""
        return 1.0 / self.rate

    def noise_model(self) -> NoiseModel:
        """The injected noise model (ValueError on a bad spec)."""
        return parse_noise(self.noise)

    @property
    def network_dim(self) -> int:
        """N = n + m + l of the network: 3 n + 3 for eq. 21 (24 for the Rizon), 3 (n + 1) + 3
        with time scaling (27)."""
        n = self.limits.n + (1 if self.task.time_scaling else 0)
        return n + 3 + 2 * n

    def solver_config(self) -> SolverConfig:
        """The solver configuration (zeta ``None`` resolved against the bound on ||delta||_2
        in the network's dimension)."""
        return self.znn.solver_config(self.noise_model().norm_bound(self.network_dim))
