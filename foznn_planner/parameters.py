# SPDX-License-Identifier: Apache-2.0
"""The planner's parameters: ONE declarative table (pure: no rclpy import).

:data:`TABLE` (a :class:`~foznn_planner.paramspec.ParameterTable`) lists every solver, task,
path, limit, safety, loop and output setting of the ``planner`` node with its type, default,
unit, description, range, choices, whether it is read-only, and the field of
:class:`~foznn_planner.core.config.PlannerConfig` it sets (a dotted path such as
``znn.alpha``).  Everything else derives from it: the node declares the parameters
(:mod:`foznn_planner.ros_params`), :func:`build_config` turns a flat set of values into the
nested config (validated once, by its construction), and ``config/planner.yaml`` and the table
of ``docs/planner.md`` are its renderings (tests keep them equal).  The robot experiment uses
the same names (:func:`planner_config`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any

from .core import config as cfg
from .core.noise import NOISE_SPECS
from .core.robot import RIZON4
from .core.schemes import scheme_names
from .interfaces import PLANNER_NODE
from .paramspec import TYPES, ParameterError, ParameterTable, ParamSpec
from .realtime import realtime_parameters

__all__ = [
    "PARAMETERS",
    "TABLE",
    "TYPES",
    "ParamSpec",
    "build_config",
    "by_name",
    "check_rules",
    "config_values",
    "defaults",
    "planner_config",
    "render_markdown",
    "render_yaml",
    "updated",
    "validate",
    "validate_value",
]

_D = cfg.PlannerConfig()
_TWO_PI = 6.3  # joint-angle range bound [rad] (the Rizon's joint 6 reaches 265 deg = 4.6 rad)
#: The largest hardware joint velocity [rad/s]: the velocity parameters' range (the per-joint
#: caps RIZON4.hardware_velocity are LimitsConfig's rule, with the joint named).
_VMAX_HW = max(RIZON4.hardware_velocity)
#: Parameter name -> the PlannerConfig field it sets (sub-config, field).
_FIELDS: dict[str, tuple[str, str]] = {
    **{f.name: ("znn", f.name) for f in fields(cfg.ZNNSettings) if f.name != "discretisation"},
    **{f.name: ("task", f.name) for f in fields(cfg.TaskConfig) if f.name != "kind"},
    "task": ("task", "kind"),
    **{f"target_{f.name}": ("target", f.name) for f in fields(cfg.TargetConfig)},
    **{f"path_{n}": ("path", n) for n in ("kind", "size", "period", "tilt_deg", "cycles")},
    "start_from": ("path", "start_from"),
    "start_pose": ("path", "start_pose"),
    "joint_lower_limits": ("limits", "joint_lower"),
    "joint_upper_limits": ("limits", "joint_upper"),
    **{n: ("limits", n) for n in ("velocity_lower", "velocity_upper", "bound_kappa")},
    "command_guard": ("limits", "command_guard"),
    "position_guard_periods": ("limits", "position_guard_periods"),
    **{f.name: ("safety", f.name) for f in fields(cfg.SafetyConfig)},
    **{n: ("", n) for n in ("rate", "joint_names", "noise", "init")},
}
_SUBCONFIGS = {
    "znn": cfg.ZNNSettings,
    "task": cfg.TaskConfig,
    "path": cfg.PathConfig,
    "limits": cfg.LimitsConfig,
    "safety": cfg.SafetyConfig,
    "target": cfg.TargetConfig,
}


def _config_default(name: str) -> Any:
    sub, attr = _FIELDS[name]
    return getattr(getattr(_D, sub) if sub else _D, attr)


def _p(
    name: str,
    type_: str,
    description: str,
    *,
    unit: str = "",
    group: str,
    minimum: float | None = None,
    maximum: float | None = None,
    step: float = 0.0,
    read_only: bool = False,
    choices: tuple[str, ...] | None = None,
    length: int | None = None,
    default: Any = None,
    node_only: bool = False,
) -> ParamSpec:
    value = default if node_only else _config_default(name)
    if isinstance(value, tuple) and type_ == "double_array":
        value = tuple(float(v) for v in value)
    field = None if node_only else ".".join(x for x in _FIELDS[name] if x)
    return ParamSpec(
        name,
        type_,
        value,
        description,
        unit,
        group,
        minimum,
        maximum,
        step,
        read_only,
        choices,
        length,
        field,
    )


def _joint_angles(name: str, description: str, *, group: str) -> ParamSpec:
    """A joint-angle vector parameter [rad] (7,), each entry within +-_TWO_PI."""
    return _p(
        name,
        "double_array",
        description,
        unit="rad",
        group=group,
        minimum=-_TWO_PI,
        maximum=_TWO_PI,
        length=7,
    )


def _start_setting(
    name: str, type_: str, description: str, *, default: Any, **spec: Any
) -> ParamSpec:
    """A setting of the node alone (not a PlannerConfig field: its ``default`` given here),
    read once at start (read-only); ``spec``: the other :func:`_p` fields (unit, group, ...)."""
    return _p(name, type_, description, read_only=True, default=default, node_only=True, **spec)


#: The table: every setting of the planner node, in documentation order.
PARAMETERS: tuple[ParamSpec, ...] = (
    # solver (eq. 12 and Table 2)
    _p(
        "scheme",
        "string",
        "ZNN design formula: ptc (PTC-NT-FOZNN, eq. 12) or a comparison scheme of Table 2",
        group="solver",
        choices=tuple(scheme_names()),
    ),
    _p(
        "alpha",
        "double",
        "fractional order alpha of the PTC-NT-FOZNN (eq. 12)",
        group="solver",
        minimum=0.01,
        maximum=1.0,
    ),
    _p(
        "gamma",
        "double",
        "gain factor gamma of the comparison schemes; cancels out of ptc (eq. 12) and has no "
        "effect there",
        unit="1/s",
        group="solver",
        minimum=0.01,
        maximum=1000.0,
    ),
    _p(
        "t_c",
        "double",
        "predefined convergence time t_c",
        unit="s",
        group="solver",
        minimum=0.001,
        maximum=100.0,
    ),
    _p("r", "double", "activation power r, 0 < r < 1", group="solver", minimum=0.01, maximum=0.99),
    _p(
        "kappa",
        "double",
        "PTC stabiliser exponent kappa, 0 < kappa < 1",
        group="solver",
        minimum=0.01,
        maximum=0.99,
    ),
    _p(
        "zeta",
        "double",
        "noise-rejection gain zeta (paper: 5 x the noise bound)",
        group="solver",
        minimum=0.0,
        maximum=1000.0,
    ),
    _p(
        "eps_fb",
        "double",
        "perturbation epsilon of the Fischer-Burmeister function (eq. 4)",
        group="solver",
        minimum=1e-12,
        maximum=1e-2,
    ),
    _p(
        "noise_observer_gain",
        "double",
        "not in the paper: gain of the residual noise observer (0 = off)",
        group="solver",
        minimum=0.0,
        maximum=1.0,
    ),
    # task (eq. 21)
    _p(
        "mu",
        "double",
        "weight mu of the drift-free term psi = mu (theta - theta0)",
        unit="1/s",
        group="task",
        minimum=0.0,
        maximum=100.0,
    ),
    _p(
        "task_gain",
        "double",
        "position feedback gain k of w_dot = w_d_dot + k (w_d - w); k / rate < 2",
        unit="1/s",
        group="task",
        minimum=0.0,
        maximum=10000.0,
    ),
    # path
    _p(
        "path_kind",
        "string",
        "desired flange path (a new shape starts at the next cycle); target: follow the "
        "target topics through the reference filter (target_* parameters)",
        group="path",
        choices=cfg.PLANNER_PATH_KINDS,
    ),
    _p(
        "path_size",
        "double",
        "clover iota / circle radius / p2p distance along +x",
        unit="m",
        group="path",
        minimum=0.001,
        maximum=0.5,
    ),
    _p(
        "path_period",
        "double",
        "cycle period (p2p: move time); a change keeps the phase",
        unit="s",
        group="path",
        minimum=0.5,
        maximum=3600.0,
    ),
    _p(
        "path_tilt_deg",
        "double",
        "tilt of the path plane about the base x axis",
        unit="deg",
        group="path",
        minimum=-90.0,
        maximum=90.0,
    ),
    _p(
        "path_cycles",
        "integer",
        "cycles to run, then stop with zero velocity (0 = forever)",
        group="path",
        minimum=0,
        maximum=1_000_000,
        step=1,
    ),
    _p(
        "start_from",
        "string",
        "start pose theta0: the measured joint angles or start_pose",
        group="path",
        choices=cfg.START_MODES,
    ),
    _joint_angles(
        "start_pose",
        "configured start pose (start_from: configured), joint1..joint7",
        group="path",
    ),
    # limits
    _joint_angles("joint_lower_limits", "joint-angle lower limits theta^-", group="limits"),
    _joint_angles(
        "joint_upper_limits", "joint-angle upper limits theta^+ (> lower)", group="limits"
    ),
    _p(
        "velocity_lower",
        "double_array",
        "joint-velocity lower bounds (<= 0, at least -hardware limit per joint: 2.0944, "
        "2.0944, 2.4435, 2.4435, 4.8869 x 3); also the last-guard clamp",
        unit="rad/s",
        group="limits",
        minimum=-_VMAX_HW,
        maximum=0.0,
        length=7,
    ),
    _p(
        "velocity_upper",
        "double_array",
        "joint-velocity upper bounds (> 0, at most the hardware limit per joint: 2.0944, "
        "2.0944, 2.4435, 2.4435, 4.8869 x 3); also the last-guard clamp",
        unit="rad/s",
        group="limits",
        minimum=0.0,
        maximum=_VMAX_HW,
        length=7,
    ),
    _p(
        "bound_kappa",
        "double",
        "kappa1 = kappa2 of the smoothed joint-limit buffer",
        group="limits",
        minimum=0.01,
        maximum=0.99,
    ),
    # safety
    _p(
        "state_timeout",
        "double",
        "joint state older than this: zero velocity and hold",
        unit="s",
        group="safety",
        minimum=0.001,
        maximum=10.0,
    ),
    _p(
        "max_tracking_error",
        "double",
        "flange error that latches a zero-command fault (0 = off)",
        unit="m",
        group="safety",
        minimum=0.0,
        maximum=10.0,
    ),
    _p(
        "plausibility_margin",
        "double",
        "a joint reading further than this outside its limits (the wider of "
        "joint_*_limits and the URDF's hard limits) is implausible: zero command",
        unit="rad",
        group="safety",
        minimum=0.0,
        maximum=1.0,
    ),
    _p(
        "plausibility_time_tolerance",
        "double",
        "a joint may move from the last plausible reading by at most its hardware "
        "velocity x (stamp interval + this); more is implausible: zero command",
        unit="s",
        group="safety",
        minimum=0.0,
        maximum=1.0,
    ),
    _p(
        "implausible_latch_ticks",
        "integer",
        "this many implausible ticks in a row latch the zero command until ~/restart",
        group="safety",
        minimum=1,
        maximum=1_000_000,
        step=1,
    ),
    _p(
        "command_watchdog_periods",
        "double",
        "steady-clock watchdog: no command for this many control periods (ticks stopped, "
        "e.g. use_sim_time without /clock) while the last one moved: publish zero",
        group="safety",
        minimum=2.0,
        maximum=100_000.0,
        default=50.0,
        node_only=True,
    ),
    _p(
        "feedback",
        "string",
        "joint angles the TVQP uses: the integrated command (the arm's "
        "servo tracks it) or the measured state",
        group="task",
        choices=cfg.FEEDBACK_MODES,
    ),
    _p(
        "latency_compensation",
        "bool",
        "predict the measured joint angles over the state's "
        "age with the commands published meanwhile (feedback: measured)",
        group="task",
    ),
    _p(
        "time_scaling",
        "bool",
        "slow the path down when it is faster than the joint limits allow: the path rate "
        "s_dot in [0, 1] is a variable of the TVQP, the flange stays on the curve and the "
        "cycle takes longer (status path_rate, reason time_scaled); false: eq. 21, whose "
        "task equality has no solution on such a path (the tracking fault stops the arm)",
        group="task",
    ),
    # loop (structural)
    _p(
        "rate",
        "double",
        "control rate: one solver step per timer tick",
        unit="Hz",
        group="loop",
        minimum=1.0,
        maximum=10000.0,
        read_only=True,
    ),
    _p(
        "joint_names",
        "string_array",
        "joint names of /joint_states and the command, mapped to URDF joint1..joint7",
        group="loop",
        read_only=True,
        length=7,
    ),
    _start_setting(
        "use_events_executor",
        "bool",
        "spin with rclpy's EventsExecutor (lower latency)",
        group="loop",
        default=True,
    ),
    _start_setting(
        "trigger",
        "string",
        "what starts a tick: the timer at rate, or each joint state "
        "(event-driven, one tick per stamp; needed for a lockstep simulator)",
        group="loop",
        choices=("timer", "joint_state"),
        default="timer",
    ),
    _start_setting(
        "diagnostics_rate",
        "double",
        "rate of /diagnostics",
        unit="Hz",
        group="loop",
        minimum=0.1,
        maximum=50.0,
        default=2.0,
    ),
    _start_setting(
        "telemetry_rate",
        "double",
        "rate of the status vector and the flange points (0 = every tick, what the run "
        "report's loop-timing and tracking plots use; lower it to leave only the command "
        "on the hot path; the status still comes at the first tick that takes up a new "
        "live target)",
        unit="Hz",
        group="loop",
        minimum=0.0,
        maximum=10000.0,
        default=0.0,
    ),
    *realtime_parameters(cpu_default=-1, group="loop"),
    # output adapters
    _start_setting(
        "velocity_controller_topic",
        "string",
        "also publish std_msgs/Float64MultiArray "
        "velocities here (JointGroupVelocityController commands; empty = off)",
        group="output",
        default="",
    ),
    _start_setting(
        "position_controller_topic",
        "string",
        "also publish std_msgs/Float64MultiArray "
        "integrated reference positions here (JointGroupPositionController commands, e.g. "
        "flexiv_ros2's forward_position_controller/commands; empty = off)",
        group="output",
        default="",
    ),
    _start_setting(
        "trajectory_controller_topic",
        "string",
        "also publish trajectory_msgs/JointTrajectory "
        "here (joint_trajectory_controller, e.g. rizon_arm_controller/joint_trajectory; a zero "
        "stamp: start now; empty = off)",
        group="output",
        default="",
    ),
    _start_setting(
        "trajectory_horizon",
        "double",
        "time_from_start of the JointTrajectory's one point "
        "(positions extrapolated to it with the commanded velocity); longer than the largest "
        "gap between two planner ticks, so the controller never reaches the end between them",
        unit="s",
        group="output",
        minimum=0.0005,
        maximum=1.0,
        default=0.005,
    ),
    _start_setting(
        "joint_prefix",
        "string",
        "prefix of the joint names on joint_states and in the "
        "JointTrajectory's joint_names (flexiv_ros2's ${prefix}joint1..; empty = none)",
        group="output",
        default="",
    ),
    # experiments
    _p(
        "noise",
        "string",
        "noise injected into the ZNN dynamics (experiments; " + ", ".join(NOISE_SPECS) + ")",
        group="experiments",
    ),
)

_EXTRA = (
    _p(
        "command_guard",
        "string",
        "last clamp of the solver's command: the flat velocity "
        "limits, the smoothed bounds of the TVQP, or none",
        group="limits",
        choices=cfg.COMMAND_GUARDS,
    ),
    _p(
        "position_guard_periods",
        "double",
        "last guard on joint positions, whatever command_guard: every command is clipped "
        "so that joint + velocity x this many control periods stays within the joint limits",
        group="limits",
        minimum=1.0,
        maximum=10_000.0,
    ),
    _p(
        "init",
        "string",
        "initial network state z(0): the QP reference or zeros",
        group="experiments",
        choices=cfg.INIT_MODES,
        read_only=True,
    ),
)
#: The live target (``path_kind: target``, core/targets.py) and the pose task.
_TARGET = (
    _p(
        "task",
        "string",
        "equality rows: the flange position (eq. 21, m = 3) or the full pose (m = 6: "
        "orientation rows with the log-map error); structural (the network's size)",
        group="task",
        choices=cfg.TASK_KINDS,
        read_only=True,
    ),
    _p(
        "target_max_velocity",
        "double",
        "reference filter of the live target: bound on |w_d_dot|",
        unit="m/s",
        group="target",
        minimum=0.001,
        maximum=2.0,
    ),
    _p(
        "target_max_acceleration",
        "double",
        "reference filter: bound on |w_d_ddot| (a target jump gives no velocity step)",
        unit="m/s^2",
        group="target",
        minimum=0.001,
        maximum=20.0,
    ),
    _p(
        "target_max_angular_velocity",
        "double",
        "reference filter: bound on |omega_d| (pose targets)",
        unit="rad/s",
        group="target",
        minimum=0.001,
        maximum=5.0,
    ),
    _p(
        "target_max_angular_acceleration",
        "double",
        "reference filter: bound on |omega_d_dot| (pose targets)",
        unit="rad/s^2",
        group="target",
        minimum=0.001,
        maximum=50.0,
    ),
    _p(
        "target_bandwidth",
        "double",
        "reference filter: double pole lambda of its linear (critically damped) region",
        unit="1/s",
        group="target",
        minimum=0.1,
        maximum=200.0,
    ),
    _p(
        "target_extrapolation",
        "double",
        "a target is extrapolated with its velocity estimate over at most this age; older, "
        "its last value is held (a paused or ended stream is not run past)",
        unit="s",
        group="target",
        minimum=0.001,
        maximum=60.0,
    ),
    _p(
        "target_timeout",
        "double",
        "a target older than this is held (its last value, zero velocity)",
        unit="s",
        group="target",
        minimum=0.001,
        maximum=60.0,
    ),
    _p(
        "target_reach_min",
        "double",
        "workspace shell about the shoulder (joint 2): targets nearer are projected onto it",
        unit="m",
        group="target",
        minimum=0.001,
        maximum=2.0,
    ),
    _p(
        "target_reach_max",
        "double",
        "workspace shell about the shoulder: targets farther are projected onto it",
        unit="m",
        group="target",
        minimum=0.01,
        maximum=2.0,
    ),
    _p(
        "target_leash",
        "double",
        "how far the filter input may lead the measured flange when the arm cannot follow",
        unit="m",
        group="target",
        minimum=0.001,
        maximum=1.0,
    ),
    _p(
        "target_angular_leash",
        "double",
        "how far the filter's orientation input may lead the measured flange orientation",
        unit="rad",
        group="target",
        minimum=0.001,
        maximum=3.2,
    ),
)
PARAMETERS = PARAMETERS + _EXTRA + _TARGET
assert {n for n in _FIELDS} == {p.name for p in PARAMETERS if p.field}, "table != _FIELDS"
assert RIZON4.joint_names == _D.joint_names


def build_config(values: Mapping[str, Any]) -> cfg.PlannerConfig:
    """The PlannerConfig of {name: value} (missing names take the defaults; node-only names
    are ignored).  Raises ParameterError naming the parameter for a bad value or rule."""
    groups: dict[str, dict[str, Any]] = {k: {} for k in _SUBCONFIGS}
    top: dict[str, Any] = {}
    for name, value in values.items():
        if name not in _FIELDS:
            continue
        if isinstance(value, list):
            value = tuple(value)
        sub, attr = _FIELDS[name]
        (groups[sub] if sub else top)[attr] = value
    try:
        parts = {
            k: replace(getattr(_D, k), **v) if v else getattr(_D, k) for k, v in groups.items()
        }
        return cfg.PlannerConfig(**parts, **top)
    except (ValueError, TypeError) as err:
        text = str(err)
        names = [n for n in _FIELDS if n in text] or ["planner"]
        raise ParameterError(min(names, key=text.index), text) from None


def _rules(values: dict[str, Any]) -> None:
    build_config(values)


TABLE = ParameterTable(
    PLANNER_NODE,
    PARAMETERS,
    _rules,
    header=(
        "Defaults of the planner node (generated from foznn_planner/parameters.py:",
        "python -m foznn_planner.parameters --yaml; a test keeps them equal).",
        "Use: --ros-args --params-file planner.yaml",
    ),
)


def planner_config(**values: Any) -> cfg.PlannerConfig:
    """:func:`build_config` of keyword values, e.g. ``planner_config(alpha=1.0)``."""
    return build_config(values)


def config_values(config: cfg.PlannerConfig) -> dict[str, Any]:
    """The flat {parameter name: value} of a config (the inverse of :func:`build_config` for
    every parameter that sets a config field; arrays as lists)."""
    out: dict[str, Any] = {}
    for name, (sub, attr) in _FIELDS.items():
        value = getattr(getattr(config, sub) if sub else config, attr)
        out[name] = list(value) if isinstance(value, tuple) else value
    return out


def updated(config: cfg.PlannerConfig, **changes: Any) -> cfg.PlannerConfig:
    """A copy of ``config`` with some parameters changed by name, e.g.
    ``updated(cfg, alpha=1.0, path_period=7.0)`` (ParameterError naming a bad one)."""
    for name in changes:
        if name not in _FIELDS:
            raise ParameterError(name, "not a configuration parameter of the planner")
    return build_config(config_values(config) | changes)


def by_name(name: str) -> ParamSpec:
    """The spec of a parameter (KeyError for an unknown name)."""
    return TABLE.by_name(name)


def defaults() -> dict[str, Any]:
    """{name: default} for every parameter (arrays as lists)."""
    return TABLE.defaults()


def validate_value(name: str, value: Any) -> str | None:
    """Check one value against the table: None if valid, else the reason."""
    try:
        TABLE.check_value(name, value)
    except ParameterError as err:
        return str(err)
    return None


def check_rules(values: Mapping[str, Any]) -> str | None:
    """The cross-parameter rules (PlannerConfig's construction) on a complete or partial set:
    None or the reason (joint_lower_limits < joint_upper_limits, velocity_lower <= 0 <
    velocity_upper, task_gain / rate < 2, start_pose strictly inside the limits, the open
    ranges of r, kappa, bound_kappa, the noise spec)."""
    try:
        build_config(values)
    except ParameterError as err:
        return str(err)
    return None


def validate(values: Mapping[str, Any]) -> str | None:
    """Every value and then the rules, once: None or the reason."""
    return TABLE.reason(values)


def render_markdown() -> str:
    """The table as markdown for ``docs/planner.md``."""
    return TABLE.render_markdown()


def render_yaml() -> str:
    """``config/planner.yaml``: every default under ``planner: ros__parameters:``."""
    return TABLE.render_yaml()


if __name__ == "__main__":
    import sys

    raise SystemExit(TABLE.main(sys.argv[1:]))
