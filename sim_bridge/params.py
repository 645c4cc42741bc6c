# SPDX-License-Identifier: Apache-2.0
"""The sim_bridge node's parameters: one declarative table (pure, no rclpy).

:data:`PARAMETERS` is the single source of truth: the node declares its ROS parameters from it
(with descriptors: description, range, read-only), :func:`validate` checks a set of values and
raises :class:`ParameterError` naming the parameter, :func:`render_yaml` writes
``config/sim_bridge.yaml`` and :func:`render_markdown_table` the table of ``docs/sim_bridge.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from foznn_planner.core.robot import RIZON4
from foznn_planner.interfaces import SIM_BRIDGE_NODE

from .simulator import (
    ARMATURE,
    EFFORT_LIMITS,
    INITIAL_POSE,
    MENAGERIE_KP,
    MENAGERIE_KV,
    NUM_JOINTS,
    VELOCITY_LIMITS,
    SimConfig,
)

__all__ = [
    "PACING_MODES",
    "PARAMETERS",
    "ParamSpec",
    "ParameterError",
    "defaults",
    "render_markdown_table",
    "render_yaml",
    "sim_config",
    "validate",
]

PACING_MODES: tuple[str, ...] = ("realtime", "lockstep")
#: ROS parameter types used in the table.
TYPES = ("double", "integer", "bool", "string", "double_array", "string_array")


class ParameterError(ValueError):
    """A parameter value is unusable; ``name`` is the parameter."""

    def __init__(self, name: str, message: str) -> None:
        super().__init__(f"parameter '{name}': {message}")
        self.name = name


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter.

    Attributes:
        name: ROS parameter name.
        type: one of :data:`TYPES`.
        default: default value (a tuple for arrays).
        description: what it is, with units.
        range: inclusive (min, max) for numbers, per element for double arrays, or ``None``.
        read_only: fixed after start-up.
        choices: allowed strings (string parameters), or ``None``.
        length: required array length, or ``None``.
    """

    name: str
    type: str
    default: Any
    description: str
    range: tuple[float, float] | None = None
    read_only: bool = True
    choices: tuple[str, ...] | None = None
    length: int | None = None


_R7 = tuple(round(x, 12) for x in INITIAL_POSE)

PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "timestep", "double", 0.0005, "MuJoCo physics step = servo period [s]", (1e-5, 0.01)
    ),
    ParamSpec(
        "control_period",
        "double",
        0.001,
        "command/state period [s]; a whole multiple of timestep",
        (1e-4, 0.1),
    ),
    ParamSpec(
        "publish_rate",
        "double",
        1000.0,
        "joint_states and /clock rate [Hz]; 1/(publish_rate*control_period) must be a "
        "whole number of control periods",
        (1.0, 10000.0),
    ),
    ParamSpec(
        "pacing",
        "string",
        "realtime",
        "'realtime': wall-clock paced; 'lockstep': one control period per received command",
        choices=PACING_MODES,
    ),
    ParamSpec(
        "executor",
        "string",
        "events",
        "'events': rclpy.experimental.EventsExecutor (falls back to 'single' if "
        "unavailable); 'single': SingleThreadedExecutor",
        choices=("events", "single"),
    ),
    ParamSpec(
        "duration",
        "double",
        0.0,
        "stop cleanly after this much simulation time [s]; 0 runs until shut down",
        (0.0, 1e7),
    ),
    ParamSpec(
        "joint_names",
        "string_array",
        RIZON4.joint_names,
        "joint names of joint_states and of the command order (URDF order)",
        length=NUM_JOINTS,
    ),
    ParamSpec(
        "initial_pose",
        "double_array",
        _R7,
        "joint angles at start [rad] (default Flexiv's ROS initial pose [0,-40,0,90,0,40,0] deg)",
        (-2 * math.pi, 2 * math.pi),
        length=NUM_JOINTS,
    ),
    ParamSpec(
        "kp",
        "double_array",
        MENAGERIE_KP,
        "servo position gains [N m/rad] (Menagerie)",
        (1e-6, 1e5),
        length=NUM_JOINTS,
    ),
    ParamSpec(
        "kv",
        "double_array",
        MENAGERIE_KV,
        "servo velocity gains [N m s/rad] (Menagerie)",
        (0.0, 1e4),
        length=NUM_JOINTS,
    ),
    ParamSpec(
        "armature",
        "double_array",
        ARMATURE,
        "rotor armature [kg m^2] (Menagerie)",
        (0.0, 100.0),
        length=NUM_JOINTS,
    ),
    ParamSpec(
        "effort_limits",
        "double_array",
        EFFORT_LIMITS,
        "total actuator torque limits [N m] (fact sheet)",
        (1e-3, 1e4),
        length=NUM_JOINTS,
    ),
    ParamSpec(
        "velocity_limits",
        "double_array",
        VELOCITY_LIMITS,
        "commanded velocities are clipped to +-these [rad/s] (fact sheet)",
        (1e-3, 100.0),
        length=NUM_JOINTS,
    ),
    ParamSpec("gravity_compensation", "bool", True, "servo adds gravity compensation"),
    ParamSpec(
        "sensor_noise_std",
        "double",
        0.0,
        "Gaussian noise std on reported positions [rad] and velocities [rad/s]",
        (0.0, 0.1),
    ),
    ParamSpec("noise_seed", "integer", 0, "seed of the measurement noise", (0, 2**31 - 1)),
    ParamSpec(
        "command_latency_steps",
        "integer",
        0,
        "a command becomes active this many control periods after it is received",
        (0, 1000),
    ),
    ParamSpec(
        "command_timeout",
        "double",
        0.1,
        "hold (zero velocity, reference frozen) after this long without a command [s]",
        (1e-3, 3600.0),
    ),
    ParamSpec(
        "lockstep_resend",
        "double",
        0.2,
        "lockstep: re-publish the latest state when no command came for this long "
        "[s, wall] (covers a lost best-effort state)",
        (0.01, 60.0),
    ),
    ParamSpec("log_enabled", "bool", True, "write an MCAP run log"),
    ParamSpec(
        "log_dir",
        "string",
        "runs",
        "directory of the MCAP run logs (created; relative to the working directory)",
    ),
    ParamSpec(
        "log_compression",
        "string",
        "zstd",
        "MCAP chunk compression",
        choices=("zstd", "lz4", "none"),
    ),
    ParamSpec(
        "log_flush_period",
        "double",
        0.5,
        "close the MCAP chunk and flush at least this often [s, wall]",
        (0.01, 1.0),
    ),
)

_BY_NAME = {spec.name: spec for spec in PARAMETERS}


def defaults() -> dict[str, Any]:
    """Default value of every parameter (tuples for arrays)."""
    return {spec.name: spec.default for spec in PARAMETERS}


def _check(spec: ParamSpec, value: Any) -> Any:
    name = spec.name
    if spec.type == "double":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(name, f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(name, f"must be finite, got {value}")
    elif spec.type == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(name, f"must be an integer, got {value!r}")
    elif spec.type == "bool":
        if not isinstance(value, bool):
            raise ParameterError(name, f"must be true or false, got {value!r}")
    elif spec.type == "string":
        if not isinstance(value, str):
            raise ParameterError(name, f"must be a string, got {value!r}")
        if spec.choices is not None and value not in spec.choices:
            raise ParameterError(name, f"must be one of {list(spec.choices)}, got {value!r}")
    elif spec.type in ("double_array", "string_array"):
        if isinstance(value, str | bytes) or not hasattr(value, "__len__"):
            raise ParameterError(name, f"must be a list, got {value!r}")
        items = list(value)
        if spec.length is not None and len(items) != spec.length:
            raise ParameterError(name, f"must have {spec.length} elements, got {len(items)}")
        if spec.type == "string_array":
            if not all(isinstance(x, str) and x for x in items):
                raise ParameterError(name, f"must be non-empty strings, got {items!r}")
            if len(set(items)) != len(items):
                raise ParameterError(name, f"must be distinct, got {items!r}")
            return tuple(items)
        if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in items):
            raise ParameterError(name, f"must be numbers, got {items!r}")
        items = [float(x) for x in items]
        if not all(math.isfinite(x) for x in items):
            raise ParameterError(name, f"must be finite, got {items!r}")
        if spec.range is not None:
            low, high = spec.range
            bad = [x for x in items if not low <= x <= high]
            if bad:
                raise ParameterError(name, f"elements must lie in [{low}, {high}], got {bad}")
        return tuple(items)
    if spec.range is not None and spec.type in ("double", "integer"):
        low, high = spec.range
        if not low <= value <= high:
            raise ParameterError(name, f"must lie in [{low}, {high}], got {value}")
    return value


def validate(values: Mapping[str, Any]) -> dict[str, Any]:
    """Check a full or partial set of values (missing ones take the default).

    Returns the complete, normalised set (floats for doubles, tuples for arrays).  Raises
    :class:`ParameterError` naming the first bad parameter, also for an unknown name and for
    the cross-parameter rules (control_period a multiple of timestep; whole publish divider;
    the initial pose inside the joint limits is checked by the simulator).
    """
    for name in values:
        if name not in _BY_NAME:
            raise ParameterError(name, f"unknown parameter (known: {', '.join(_BY_NAME)})")
    out = {spec.name: _check(spec, values.get(spec.name, spec.default)) for spec in PARAMETERS}
    ratio = out["control_period"] / out["timestep"]
    if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
        raise ParameterError(
            "control_period",
            f"{out['control_period']} s is not a whole multiple of timestep {out['timestep']} s",
        )
    divider = 1.0 / (out["publish_rate"] * out["control_period"])
    if abs(divider - round(divider)) > 1e-6 or round(divider) < 1:
        raise ParameterError(
            "publish_rate",
            f"{out['publish_rate']} Hz is not the control rate"
            f" {1.0 / out['control_period']:g} Hz divided by a whole number",
        )
    return out


def publish_divider(values: Mapping[str, Any]) -> int:
    """Control periods between two published states, from validated values."""
    return int(round(1.0 / (values["publish_rate"] * values["control_period"])))


def sim_config(values: Mapping[str, Any]) -> SimConfig:
    """The :class:`SimConfig` of validated parameter values (ParameterError on failure)."""
    try:
        return SimConfig(
            timestep=values["timestep"],
            control_period=values["control_period"],
            initial_pose=values["initial_pose"],
            kp=values["kp"],
            kv=values["kv"],
            armature=values["armature"],
            effort_limits=values["effort_limits"],
            velocity_limits=values["velocity_limits"],
            sensor_noise_std=values["sensor_noise_std"],
            seed=values["noise_seed"],
            command_latency_steps=values["command_latency_steps"],
            command_timeout=values["command_timeout"],
            gravity_compensation=values["gravity_compensation"],
        )
    except ValueError as exc:
        name = str(exc).split(":", 1)[0]
        raise ParameterError(name if name in _BY_NAME else "sim", str(exc)) from None


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return f'"{value}"'
    return "[" + ", ".join(_yaml_value(x) for x in value) + "]"


def render_yaml(values: Mapping[str, Any] | None = None) -> str:
    """``config/sim_bridge.yaml`` text in the ROS params-file format (defaults if ``None``)."""
    values = defaults() if values is None else values
    lines = [
        "# SPDX-License-Identifier: Apache-2.0",
        "# sim_bridge parameters (generated from sim_bridge/params.py: python -m "
        "sim_bridge.params --yaml)",
        f"{SIM_BRIDGE_NODE}:",
        "  ros__parameters:",
    ]
    for spec in PARAMETERS:
        lines.append(f"    # {spec.description}")
        lines.append(f"    {spec.name}: {_yaml_value(values[spec.name])}")
    return "\n".join(lines) + "\n"


def _md_value(spec: ParamSpec) -> str:
    value = spec.default
    if spec.type == "double_array":
        return "[" + ", ".join(f"{x:.6g}" for x in value) + "]"
    if spec.type == "string_array":
        return "[" + ", ".join(value) + "]"
    return _yaml_value(value).strip('"') if spec.type == "string" else _yaml_value(value)


def render_markdown_table() -> str:
    """The parameters as a markdown table (name, type, default, range, description)."""
    rows = [
        "| parameter | type | default | range / choices | description |",
        "|---|---|---|---|---|",
    ]
    for spec in PARAMETERS:
        if spec.choices:
            allowed = ", ".join(f"`{c}`" for c in spec.choices)
        elif spec.range:
            allowed = f"[{spec.range[0]:g}, {spec.range[1]:g}]"
        else:
            allowed = ""
        rows.append(
            f"| `{spec.name}` | {spec.type} | `{_md_value(spec)}` | {allowed} | "
            f"{spec.description} |"
        )
    return "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``python -m sim_bridge.params --yaml|--markdown``: print the generated text."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    if args == ["--yaml"]:
        print(render_yaml(), end="")
        return 0
    if args == ["--markdown"]:
        print(render_markdown_table(), end="")
        return 0
    print("usage: python -m sim_bridge.params --yaml|--markdown", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
