# SPDX-License-Identifier: Apache-2.0
"""The sim_bridge node's parameters: one declarative table (pure, no rclpy).

:data:`TABLE` is a :class:`~foznn_planner.paramspec.ParameterTable`, the same parameter layer
as the planner's: the node declares its ROS parameters from it (:mod:`foznn_planner.ros_params`),
:func:`validate` checks a set of values and raises :class:`ParameterError` naming the
parameter, ``TABLE.render_yaml()`` writes ``config/sim_bridge.yaml`` and
``TABLE.render_markdown()`` the table of ``docs/sim_bridge.md``.  Every bridge parameter is
read-only: it is fixed at start-up.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from foznn_planner.core.robot import RIZON4
from foznn_planner.interfaces import SIM_BRIDGE_NODE
from foznn_planner.paramspec import ParameterError, ParameterTable, ParamSpec
from foznn_planner.realtime import realtime_parameters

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
    "TABLE",
    "ParamSpec",
    "ParameterError",
    "defaults",
    "publish_divider",
    "sim_config",
    "validate",
]

PACING_MODES: tuple[str, ...] = ("realtime", "lockstep")


_R7 = tuple(round(x, 12) for x in INITIAL_POSE)


def _Spec(
    name: str,
    type_: str,
    default: Any,
    description: str,
    range_: tuple[float, float] | None = None,
    *,
    choices: tuple[str, ...] | None = None,
    length: int | None = None,
) -> ParamSpec:
    """A read-only bridge parameter (range: inclusive (min, max), per element for arrays)."""
    low, high = range_ if range_ is not None else (None, None)
    return ParamSpec(
        name,
        type_,
        default,
        description,
        minimum=low,
        maximum=high,
        read_only=True,
        choices=choices,
        length=length,
    )


PARAMETERS: tuple[ParamSpec, ...] = (
    _Spec("timestep", "double", 0.0005, "MuJoCo physics step = servo period [s]", (1e-5, 0.01)),
    _Spec(
        "control_period",
        "double",
        0.001,
        "command/state period [s]; a whole multiple of timestep",
        (1e-4, 0.1),
    ),
    _Spec(
        "publish_rate",
        "double",
        1000.0,
        "joint_states and /clock rate [Hz]; 1/(publish_rate*control_period) must be a "
        "whole number of control periods",
        (1.0, 10000.0),
    ),
    _Spec(
        "pacing",
        "string",
        "realtime",
        "'realtime': wall-clock paced; 'lockstep': one control period per received command",
        choices=PACING_MODES,
    ),
    _Spec(
        "executor",
        "string",
        "events",
        "'events': rclpy.experimental.EventsExecutor (falls back to 'single' if "
        "unavailable); 'single': SingleThreadedExecutor",
        choices=("events", "single"),
    ),
    *realtime_parameters(cpu_default=0),
    _Spec(
        "duration",
        "double",
        0.0,
        "stop cleanly after this much simulation time [s]; 0 runs until shut down",
        (0.0, 1e7),
    ),
    _Spec(
        "joint_names",
        "string_array",
        RIZON4.joint_names,
        "joint names of joint_states and of the command order (URDF order)",
        length=NUM_JOINTS,
    ),
    _Spec(
        "initial_pose",
        "double_array",
        _R7,
        "joint angles at start [rad] (default Flexiv's ROS initial pose [0,-40,0,90,0,40,0] deg)",
        (-2 * math.pi, 2 * math.pi),
        length=NUM_JOINTS,
    ),
    _Spec(
        "kp",
        "double_array",
        MENAGERIE_KP,
        "servo position gains [N m/rad] (Menagerie)",
        (1e-6, 1e5),
        length=NUM_JOINTS,
    ),
    _Spec(
        "kv",
        "double_array",
        MENAGERIE_KV,
        "servo velocity gains [N m s/rad] (Menagerie)",
        (0.0, 1e4),
        length=NUM_JOINTS,
    ),
    _Spec(
        "armature",
        "double_array",
        ARMATURE,
        "rotor armature [kg m^2] (Menagerie)",
        (0.0, 100.0),
        length=NUM_JOINTS,
    ),
    _Spec(
        "effort_limits",
        "double_array",
        EFFORT_LIMITS,
        "total actuator torque limits [N m] (fact sheet)",
        (1e-3, 1e4),
        length=NUM_JOINTS,
    ),
    _Spec(
        "velocity_limits",
        "double_array",
        VELOCITY_LIMITS,
        "commanded velocities are clipped to +-these [rad/s] (fact sheet)",
        (1e-3, 100.0),
        length=NUM_JOINTS,
    ),
    _Spec("gravity_compensation", "bool", True, "servo adds gravity compensation"),
    _Spec(
        "sensor_noise_std",
        "double",
        0.0,
        "Gaussian noise std on reported positions [rad] and velocities [rad/s]",
        (0.0, 0.1),
    ),
    _Spec("noise_seed", "integer", 0, "seed of the measurement noise", (0, 2**31 - 1)),
    _Spec(
        "command_latency_steps",
        "integer",
        0,
        "a command becomes active this many control periods after it is received",
        (0, 1000),
    ),
    _Spec(
        "command_timeout",
        "double",
        0.1,
        "hold (zero velocity, reference frozen) after this long without a command [s]",
        (1e-3, 3600.0),
    ),
    _Spec(
        "lockstep_resend",
        "double",
        0.2,
        "lockstep: re-publish the latest state when no command came for this long "
        "[s, wall] (covers a lost best-effort state)",
        (0.01, 60.0),
    ),
    _Spec("log_enabled", "bool", True, "write an MCAP run log"),
    _Spec(
        "log_dir",
        "string",
        "runs",
        "directory of the MCAP run logs (created; relative to the working directory)",
    ),
    _Spec(
        "log_compression",
        "string",
        "zstd",
        "MCAP chunk compression",
        choices=("zstd", "lz4", "none"),
    ),
    _Spec(
        "log_flush_period",
        "double",
        0.5,
        "close the MCAP chunk and flush at least this often [s, wall]",
        (0.01, 1.0),
    ),
)


def _rules(out: dict[str, Any]) -> None:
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
            f"{out['publish_rate']} Hz is not the control rate "
            f"{1.0 / out['control_period']:g} Hz divided by a whole number",
        )


TABLE = ParameterTable(
    SIM_BRIDGE_NODE,
    PARAMETERS,
    _rules,
    header=(
        "sim_bridge parameters (generated from sim_bridge/params.py:",
        "python -m sim_bridge.params --yaml; a test keeps them equal).",
    ),
)


def defaults() -> dict[str, Any]:
    """Default value of every parameter (lists for arrays)."""
    return TABLE.defaults()


def validate(values: Mapping[str, Any]) -> dict[str, Any]:
    """Check a full or partial set of values (missing ones take the default).

    Returns the complete, normalised set (floats for doubles, lists for arrays).  Raises
    :class:`ParameterError` naming the first bad parameter, also for an unknown name and for
    the cross-parameter rules (control_period a multiple of timestep; whole publish divider;
    the initial pose inside the joint limits is checked by the simulator).
    """
    return TABLE.normalise(values)


def publish_divider(values: Mapping[str, Any]) -> int:
    """Control periods between two published states, from validated values."""
    return int(round(1.0 / (values["publish_rate"] * values["control_period"])))


def sim_config(values: Mapping[str, Any]) -> SimConfig:
    """The :class:`SimConfig` of validated parameter values (ParameterError on failure)."""
    # every SimConfig field is the parameter of the same name, but for the noise seed
    names = {
        f.name: "noise_seed" if f.name == "seed" else f.name for f in fields(SimConfig) if f.init
    }
    try:
        return SimConfig(**{field: values[name] for field, name in names.items()})
    except ValueError as exc:
        name = str(exc).split(":", 1)[0]
        raise ParameterError(name if name in TABLE else "sim", str(exc)) from None


if __name__ == "__main__":
    import sys

    raise SystemExit(TABLE.main(sys.argv[1:]))
