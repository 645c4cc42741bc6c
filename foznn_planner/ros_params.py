# SPDX-License-Identifier: Apache-2.0
"""The ROS side of the one parameter layer: descriptors and declaration for both nodes.

:func:`descriptor_for` builds a ``rcl_interfaces/ParameterDescriptor`` (type, description with
the unit, range, choices, read-only) from a :class:`~foznn_planner.paramspec.ParamSpec`;
:func:`declare_table` declares every parameter of a table on a node, warns about overrides that
match no parameter, reads the values back and normalises them (one
:class:`~foznn_planner.paramspec.ParameterError` naming the parameter otherwise).
:func:`plain` turns rclpy values (arrays) into plain Python.

Integers for doubles (``alpha: 1`` in a params file, ``-p alpha:=1``, ``ros2 param set
/planner alpha 1``) are accepted alike at start-up and at runtime by one conversion,
:func:`coerce_parameter` (INTEGER -> DOUBLE, INTEGER_ARRAY -> DOUBLE_ARRAY for a double or
double-array row; every other mismatch stays rclpy's type error): at start-up it converts the
override before the declaration (declared with ``ignore_override`` and the converted value),
at runtime it runs as rclpy's *pre-set* callback, which rclpy calls before its own type and
range checks.  The descriptors stay statically typed, so ``ros2 param describe`` reports
``double`` and the range, and rclpy's range check applies to the converted value.
"""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from .paramspec import ParameterError, ParameterTable, ParamSpec

__all__ = ["coerce_parameter", "declare_table", "descriptor_for", "plain"]

_ROS_TYPES = {
    "bool": ParameterType.PARAMETER_BOOL,
    "integer": ParameterType.PARAMETER_INTEGER,
    "double": ParameterType.PARAMETER_DOUBLE,
    "string": ParameterType.PARAMETER_STRING,
    "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "string_array": ParameterType.PARAMETER_STRING_ARRAY,
}
#: Parameters every rclpy node declares itself.
_BUILT_IN = {"use_sim_time", "start_type_description_service"}


def descriptor_for(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS ParameterDescriptor of a table row (type, description, range, read-only)."""
    text = spec.description + (f" [{spec.unit}]" if spec.unit else "")
    extra = ""
    if spec.choices is not None:
        extra = "one of: " + ", ".join(spec.choices)
    elif spec.length is not None:
        extra = f"{spec.length} values" + (
            f" in [{spec.minimum:g}, {spec.maximum:g}]"
            if spec.minimum is not None and spec.maximum is not None
            else ""
        )
    d = ParameterDescriptor(
        name=spec.name,
        type=_ROS_TYPES[spec.type],
        description=text,
        additional_constraints=extra,
        read_only=spec.read_only,
    )
    if spec.type == "double" and spec.minimum is not None and spec.maximum is not None:
        d.floating_point_range = [
            FloatingPointRange(
                from_value=float(spec.minimum), to_value=float(spec.maximum), step=0.0
            )
        ]
    elif spec.type == "integer" and spec.minimum is not None and spec.maximum is not None:
        d.integer_range = [
            IntegerRange(
                from_value=int(spec.minimum), to_value=int(spec.maximum), step=int(spec.step or 1)
            )
        ]
    return d


def plain(value: Any) -> Any:
    """A parameter value as plain Python (arrays as lists)."""
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        return list(value)
    return value


def coerce_parameter(spec: ParamSpec | None, parameter: Parameter) -> Parameter:
    """``parameter`` with an integer value turned into the double (array) ``spec`` declares;
    anything else (and ``spec`` None: not a row of the table) unchanged."""
    if spec is None:
        return parameter
    if spec.type == "double" and parameter.type_ == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    if spec.type == "double_array" and parameter.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(
            parameter.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in parameter.value]
        )
    return parameter


def _overrides(node: Node) -> dict[str, Parameter]:
    """The node's start-up parameter overrides (params files, ``-p``; read only).  rclpy keeps
    them in ``Node._parameter_overrides`` and offers no public accessor."""
    overrides = getattr(node, "_parameter_overrides", None)
    return overrides if isinstance(overrides, dict) else {}


def declare_table(node: Node, table: ParameterTable, *, rules: bool = True) -> dict[str, Any]:
    """Declare every parameter of ``table`` on ``node`` and return the normalised values.

    Overrides that match no parameter are logged as warnings (ignored, as rclpy does).  A value
    rclpy refuses (wrong type) or the table rejects raises ParameterError naming it.  With
    ``rules=False`` the node's cross-parameter rules are left to the caller (which checks them
    once, by building its configuration).
    """
    overrides = _overrides(node)
    for spec in table:
        default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        given = overrides.get(spec.name)
        value = coerce_parameter(spec, given).value if given is not None else default
        try:
            node.declare_parameter(spec.name, value, descriptor_for(spec), ignore_override=True)
        except Exception as exc:  # rclpy's type / range exceptions
            given = overrides.get(spec.name)
            shown = f" (given {given.value!r})" if given is not None else ""
            raise ParameterError(
                spec.name, f"{type(exc).__name__}: {exc}{shown}; expected {spec.type}"
            ) from None
    for name in sorted(set(overrides) - {s.name for s in table} - _BUILT_IN):
        node.get_logger().warning(
            f"parameter '{name}' matches no declared parameter of {table.node} (ignored)"
        )
    values = {s.name: plain(node.get_parameter(s.name).value) for s in table}
    normalised = table.normalise(values, rules=rules)

    def _pre_set(parameters: list[Parameter]) -> list[Parameter]:
        return [
            coerce_parameter(table.by_name(p.name) if p.name in table else None, p)
            for p in parameters
        ]

    node.add_pre_set_parameters_callback(_pre_set)
    return normalised
