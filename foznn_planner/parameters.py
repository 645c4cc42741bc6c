# SPDX-License-Identifier: Apache-2.0
"""The planner's parameters: ONE declarative table (pure: no rclpy import).

:data:`PARAMETERS` lists every solver, task, path, safety, loop and output setting of the
``planner`` node with its type, default, unit, description, range (min/max/step), choices and
whether it is read-only (structural: fixed at start-up, settable only by ``--params-file`` or
``-p``).  Everything else derives from it:

* :mod:`foznn_planner.planner_node` declares each entry as a ROS parameter with a
  ``ParameterDescriptor`` (description, ``FloatingPointRange`` / ``IntegerRange``, read_only);
* :func:`validate_value` checks one value (type, finiteness, array length, range, choices) and
  :func:`check_rules` the cross-parameter rules (lower < upper limits, k / rate < 2, the start
  pose inside the limits, ...), each returning a reason string or ``None``;
* :func:`build_config` turns a dict of values into a :class:`~.core.planner.PlannerConfig`;
* :func:`render_markdown` renders the table for ``docs/planner.md`` and :func:`render_yaml` the
  defaults file ``config/planner.yaml`` (``planner: ros__parameters:``); tests keep both equal to
  the table.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from .core.kinematics import JOINT_NAMES
from .core.noise import NOISE_SPECS, parse_noise
from .core.planner import FEEDBACK_MODES, PATH_KINDS, START_MODES, PlannerConfig
from .core.schemes import scheme_names
from .interfaces import PLANNER_NODE

__all__ = [
    "PARAMETERS",
    "TYPES",
    "ParamSpec",
    "build_config",
    "by_name",
    "check_rules",
    "defaults",
    "render_markdown",
    "render_yaml",
    "validate",
    "validate_value",
]

#: Parameter types (the ROS ParameterType names in lower case).
TYPES = ("bool", "integer", "double", "string", "double_array", "string_array")


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of the table.

    name: ROS parameter name; type: one of :data:`TYPES`; default: the default value (tuples
    for arrays); description: one line for people; unit: SI unit ('' if none); group: heading
    (solver, task, path, limits, safety, loop, output, experiments); minimum / maximum: closed
    range (per element for arrays; ``None`` = unbounded); step: 0 (continuous) or the integer
    step; read_only: structural (fixed at start-up); choices: allowed strings (``None`` = any);
    length: required array length (``None`` = any); field: the PlannerConfig field it sets
    (``None`` for node-only settings).
    """

    name: str
    type: str
    default: Any
    description: str
    unit: str = ""
    group: str = "solver"
    minimum: float | None = None
    maximum: float | None = None
    step: float = 0.0
    read_only: bool = False
    choices: tuple[str, ...] | None = None
    length: int | None = None
    field: str | None = None


_D = PlannerConfig()
_TWO_PI = 6.3  # joint-angle range bound [rad] (the Rizon's joint 6 reaches 265 deg = 4.6 rad)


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
    value = default if node_only else getattr(_D, name)
    if isinstance(value, tuple) and type_ == "double_array":
        value = tuple(float(v) for v in value)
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
        None if node_only else name,
    )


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
        "fractional order alpha of the PTC gain gamma t^(alpha-1)",
        group="solver",
        minimum=0.01,
        maximum=1.0,
    ),
    _p(
        "gamma",
        "double",
        "gain factor gamma",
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
        "desired flange path (a new shape starts at the next cycle)",
        group="path",
        choices=PATH_KINDS,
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
        choices=START_MODES,
    ),
    _p(
        "start_pose",
        "double_array",
        "configured start pose (start_from: configured), joint1..joint7",
        unit="rad",
        group="path",
        minimum=-_TWO_PI,
        maximum=_TWO_PI,
        length=7,
    ),
    # limits
    _p(
        "joint_lower_limits",
        "double_array",
        "joint-angle lower limits theta^-",
        unit="rad",
        group="limits",
        minimum=-_TWO_PI,
        maximum=_TWO_PI,
        length=7,
    ),
    _p(
        "joint_upper_limits",
        "double_array",
        "joint-angle upper limits theta^+ (> lower)",
        unit="rad",
        group="limits",
        minimum=-_TWO_PI,
        maximum=_TWO_PI,
        length=7,
    ),
    _p(
        "velocity_lower",
        "double_array",
        "joint-velocity lower bounds (<= 0); also the last-guard clamp",
        unit="rad/s",
        group="limits",
        minimum=-10.0,
        maximum=0.0,
        length=7,
    ),
    _p(
        "velocity_upper",
        "double_array",
        "joint-velocity upper bounds (> 0); also the last-guard clamp",
        unit="rad/s",
        group="limits",
        minimum=0.0,
        maximum=10.0,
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
        "feedback",
        "string",
        "joint angles the TVQP uses: the integrated command (the arm's "
        "servo tracks it) or the measured state",
        group="task",
        choices=FEEDBACK_MODES,
    ),
    _p(
        "latency_compensation",
        "bool",
        "predict the measured joint angles over the state's "
        "age with the commands published meanwhile (feedback: measured)",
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
    _p(
        "use_events_executor",
        "bool",
        "spin with rclpy's EventsExecutor (lower latency)",
        group="loop",
        read_only=True,
        default=True,
        node_only=True,
    ),
    _p(
        "trigger",
        "string",
        "what starts a tick: the timer at rate, or each joint state "
        "(event-driven; needed for a lockstep simulator)",
        group="loop",
        read_only=True,
        choices=("timer", "joint_state"),
        default="timer",
        node_only=True,
    ),
    _p(
        "diagnostics_rate",
        "double",
        "rate of /diagnostics",
        unit="Hz",
        group="loop",
        minimum=0.1,
        maximum=50.0,
        read_only=True,
        default=2.0,
        node_only=True,
    ),
    # output adapters
    _p(
        "velocity_controller_topic",
        "string",
        "also publish std_msgs/Float64MultiArray "
        "velocities here (JointGroupVelocityController commands; empty = off)",
        group="output",
        read_only=True,
        default="",
        node_only=True,
    ),
    _p(
        "trajectory_controller_topic",
        "string",
        "also publish trajectory_msgs/JointTrajectory "
        "here (joint_trajectory_controller; empty = off)",
        group="output",
        read_only=True,
        default="",
        node_only=True,
    ),
    # experiments
    _p(
        "noise",
        "string",
        "noise injected into the ZNN dynamics (experiments; " + ", ".join(NOISE_SPECS) + ")",
        group="experiments",
    ),
)

_BY_NAME = {p.name: p for p in PARAMETERS}
_CONFIG_FIELDS = {f.name for f in fields(PlannerConfig)}
assert {p.field for p in PARAMETERS if p.field} == _CONFIG_FIELDS, "table != PlannerConfig"
assert _D.joint_names == JOINT_NAMES


def by_name(name: str) -> ParamSpec:
    """The spec of a parameter (KeyError for an unknown name)."""
    return _BY_NAME[name]


def defaults() -> dict[str, Any]:
    """{name: default} for every parameter (arrays as lists)."""
    return {
        p.name: list(p.default) if isinstance(p.default, tuple) else p.default for p in PARAMETERS
    }


def _type_ok(spec: ParamSpec, value: Any) -> bool:
    if spec.type == "bool":
        return isinstance(value, bool)
    if spec.type == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if spec.type == "double":
        return isinstance(value, float)
    if spec.type == "string":
        return isinstance(value, str)
    if spec.type == "double_array":
        return isinstance(value, (list, tuple)) and all(isinstance(v, float) for v in value)
    if spec.type == "string_array":
        return isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
    return False


def _fmt(v: float) -> str:
    return f"{v:g}"


def validate_value(name: str, value: Any) -> str | None:
    """Check one value against the table: None if valid, else the reason.

    Type (a double parameter takes a float, not an int; integer takes an int, not a bool),
    finiteness, array length, range (per element for arrays) and choices.  Noise specs are
    parsed.  Read-only-ness is the node's business (a start-up value may set them).
    """
    spec = _BY_NAME.get(name)
    if spec is None:
        return f"unknown parameter {name!r}"
    if not _type_ok(spec, value):
        return f"{name} must be of type {spec.type}, got {type(value).__name__} {value!r}"
    items = list(value) if spec.type.endswith("_array") else [value]
    if spec.length is not None and len(items) != spec.length:
        return f"{name} must have {spec.length} elements, got {len(items)}"
    if spec.type in ("double", "double_array", "integer"):
        for v in items:
            if not math.isfinite(v):
                return f"{name} must be finite, got {v}"
            if spec.minimum is not None and v < spec.minimum:
                return f"{name} = {_fmt(v)} is below the minimum {_fmt(spec.minimum)}"
            if spec.maximum is not None and v > spec.maximum:
                return f"{name} = {_fmt(v)} is above the maximum {_fmt(spec.maximum)}"
    if spec.choices is not None and value not in spec.choices:
        return f"{name} must be one of {', '.join(spec.choices)}, got {value!r}"
    if name == "noise":
        try:
            parse_noise(value)
        except ValueError as err:
            return str(err)
    if spec.type == "string_array" and (len(set(items)) != len(items) or not all(items)):
        return f"{name} must be distinct non-empty names"
    return None


def build_config(values: Mapping[str, Any]) -> PlannerConfig:
    """A validated PlannerConfig from {name: value} (missing names take the defaults).

    Raises ValueError (the reason) for an invalid value or a broken cross-parameter rule.
    """
    kwargs: dict[str, Any] = {}
    for spec in PARAMETERS:
        if spec.field is None or spec.name not in values:
            continue
        value = values[spec.name]
        if isinstance(value, list):
            value = tuple(value)
        kwargs[spec.field] = value
    return PlannerConfig(**kwargs).validated()


def check_rules(values: Mapping[str, Any]) -> str | None:
    """Cross-parameter rules on a complete or partial set of values: None or the reason.

    The rules are PlannerConfig.validated's: joint_lower_limits < joint_upper_limits,
    velocity_lower <= 0 < velocity_upper, task_gain / rate < 2, start_pose strictly inside the
    limits, the open ranges of r, kappa, bound_kappa, and every single value.
    """
    try:
        build_config(values)
    except (ValueError, TypeError) as err:
        return str(err)
    return None


def validate(values: Mapping[str, Any]) -> str | None:
    """Every value (:func:`validate_value`) and then the cross rules: None or the reason."""
    for name, value in values.items():
        reason = validate_value(name, value)
        if reason is not None:
            return reason
    return check_rules(values)


# ---------------------------------------------------------------------------- rendering
def _show(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)


def _range(spec: ParamSpec) -> str:
    if spec.choices is not None:
        return " \\| ".join(spec.choices)
    if spec.minimum is None and spec.maximum is None:
        return ""
    lo = "-inf" if spec.minimum is None else f"{spec.minimum:g}"
    hi = "inf" if spec.maximum is None else f"{spec.maximum:g}"
    text = f"[{lo}, {hi}]"
    if spec.length:
        text += f" x {spec.length}"
    return text


def render_markdown() -> str:
    """The table as markdown (name, type, default, unit, range/choices, read-only, meaning)."""
    lines = [
        "| parameter | type | default | unit | range / choices | read-only | meaning |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in PARAMETERS:
        lines.append(
            f"| `{s.name}` | {s.type} | `{_show(s.default)}` | {s.unit} | "
            f"{_range(s)} | {'yes' if s.read_only else ''} | {s.description} |"
        )
    return "\n".join(lines) + "\n"


def _yaml_value(value: Any) -> str:
    if isinstance(value, float):  # always with a '.', so YAML 1.1 readers see a float
        mantissa, e, exponent = repr(value).partition("e")
        if "." not in mantissa:
            mantissa += ".0"
        return mantissa + e + exponent
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_yaml_value(v) for v in value) + "]"
    return _show(value)


def render_yaml() -> str:
    """``config/planner.yaml``: every default under ``planner: ros__parameters:``."""
    lines = [
        "# SPDX-License-Identifier: Apache-2.0",
        "# Defaults of the planner node (generated from foznn_planner/parameters.py;",
        "# a test keeps them equal).  Use: --ros-args --params-file planner.yaml",
        f"{PLANNER_NODE}:",
        "  ros__parameters:",
    ]
    group = None
    for s in PARAMETERS:
        if s.group != group:
            group = s.group
            lines.append(f"    # {group}")
        unit = f" [{s.unit}]" if s.unit else ""
        lines.append(f"    {s.name}: {_yaml_value(s.default)}  #{unit} {s.description}".rstrip())
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``python -m foznn_planner.parameters --yaml | --markdown``: print a rendering."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    if args == ["--yaml"]:
        print(render_yaml(), end="")
    elif args == ["--markdown"]:
        print(render_markdown(), end="")
    else:
        print("usage: python -m foznn_planner.parameters --yaml | --markdown", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
