# SPDX-License-Identifier: Apache-2.0
"""The one parameter layer of both nodes (pure: no rclpy import).

A node's settings are a :class:`ParameterTable` of :class:`ParamSpec` rows.  From the table come
the declared ROS parameters and their descriptors (:mod:`foznn_planner.ros_params`), the
validation of a value and of a whole set (types, finiteness, lengths, ranges, choices, then the
node's own cross-parameter rules), the shipped params YAML (``node: ros__parameters:``) and the
markdown table of the docs.  ``foznn_planner.parameters`` holds the planner's table,
``sim_bridge.params`` the bridge's.

Integers are accepted for doubles (``1`` for ``1.0``, also in arrays), as a params file
writes them; every other type mismatch is an error.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["TYPES", "ParamSpec", "ParameterError", "ParameterTable"]

#: Parameter types (the ROS ParameterType names in lower case).
TYPES = ("bool", "integer", "double", "string", "double_array", "string_array")


class ParameterError(ValueError):
    """A parameter value is unusable; ``name`` is the parameter (or the rule's first name)."""

    def __init__(self, name: str, message: str) -> None:
        super().__init__(f"parameter '{name}': {message}")
        self.name = name
        self.reason = message


@dataclass(frozen=True)
class ParamSpec:
    """One parameter.

    name: ROS parameter name; type: one of :data:`TYPES`; default (tuples for arrays);
    description: one line for people; unit: SI unit ('' if none); group: heading of the YAML
    and docs; minimum / maximum: closed range (per element for arrays; ``None`` = unbounded);
    step: 0 (continuous) or the integer step; read_only: structural (fixed at start-up, set
    only by ``--params-file`` or ``-p``); choices: allowed strings; length: required array
    length; field: the configuration field it sets (``None`` for node-only settings).
    """

    name: str
    type: str
    default: Any
    description: str
    unit: str = ""
    group: str = ""
    minimum: float | None = None
    maximum: float | None = None
    step: float = 0.0
    read_only: bool = False
    choices: tuple[str, ...] | None = None
    length: int | None = None
    field: str | None = None


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _fmt(v: float) -> str:
    return f"{v:g}"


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


def yaml_value(value: Any) -> str:
    """A value in YAML flow syntax; floats always carry a '.' so YAML 1.1 readers see floats."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        mantissa, e, exponent = repr(value).partition("e")
        if "." not in mantissa and "n" not in mantissa:
            mantissa += ".0"
        return mantissa + e + exponent
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(yaml_value(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)


#: Cross-parameter rules of a node: raise ParameterError for a complete, normalised set.
Rules = Callable[[dict[str, Any]], None]


class ParameterTable:
    """The parameters of one node.

    Args:
        node: the node name (the YAML's top-level key); specs: the rows, in documentation
        order; rules: the node's cross-parameter rules (optional); header: comment lines of
        the rendered YAML.
    """

    def __init__(
        self,
        node: str,
        specs: Sequence[ParamSpec],
        rules: Rules | None = None,
        header: Sequence[str] = (),
    ):
        self.node = node
        self.header = tuple(header)
        self.specs: tuple[ParamSpec, ...] = tuple(specs)
        self._by_name = {s.name: s for s in self.specs}
        if len(self._by_name) != len(self.specs):
            raise ValueError(f"{node}: duplicate parameter names")
        for s in self.specs:
            if s.type not in TYPES:
                raise ValueError(f"{node}: {s.name} has unknown type {s.type!r}")
        self._rules = rules

    def __iter__(self):
        return iter(self.specs)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def by_name(self, name: str) -> ParamSpec:
        """The spec of a parameter (KeyError for an unknown name)."""
        return self._by_name[name]

    def defaults(self) -> dict[str, Any]:
        """{name: default} for every parameter (arrays as lists)."""
        return {
            s.name: list(s.default) if isinstance(s.default, tuple) else s.default
            for s in self.specs
        }

    # ------------------------------------------------------------------ validation
    def check_value(self, name: str, value: Any) -> Any:
        """The normalised value (floats for doubles, lists for arrays); ParameterError with the
        reason for an unknown name, a wrong type, a non-finite number, a wrong length, a value
        out of range or not among the choices."""
        spec = self._by_name.get(name)
        if spec is None:
            raise ParameterError(name, f"unknown parameter of {self.node}")
        kind = spec.type
        if kind.endswith("_array"):
            if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
                raise ParameterError(name, f"must be of type {kind}, got {value!r}")
            items = list(value)
            element = "double" if kind == "double_array" else "string"
        else:
            items, element = [value], kind
        for v in items:
            ok = {
                "bool": isinstance(v, bool),
                "integer": isinstance(v, int) and not isinstance(v, bool),
                "double": _is_number(v),
                "string": isinstance(v, str),
            }[element]
            if not ok:
                raise ParameterError(name, f"must be of type {kind}, got {type(v).__name__} {v!r}")
        if element == "double":
            items = [float(v) for v in items]
        if spec.length is not None and len(items) != spec.length:
            raise ParameterError(name, f"must have {spec.length} elements, got {len(items)}")
        if element in ("double", "integer"):
            for v in items:
                if not math.isfinite(v):
                    raise ParameterError(name, f"must be finite, got {v}")
                if spec.minimum is not None and v < spec.minimum:
                    raise ParameterError(
                        name, f"{_fmt(v)} is below the minimum {_fmt(spec.minimum)}"
                    )
                if spec.maximum is not None and v > spec.maximum:
                    raise ParameterError(
                        name, f"{_fmt(v)} is above the maximum {_fmt(spec.maximum)}"
                    )
        if (
            spec.choices is not None
            and items[0] not in spec.choices
            and not kind.endswith("_array")
        ):
            raise ParameterError(name, f"must be one of {', '.join(spec.choices)}, got {value!r}")
        if kind == "string_array" and (len(set(items)) != len(items) or not all(items)):
            raise ParameterError(name, f"must be distinct non-empty names, got {items!r}")
        return items if kind.endswith("_array") else items[0]

    def normalise(self, values: Mapping[str, Any], rules: bool = True) -> dict[str, Any]:
        """The complete, normalised set: every value checked (:meth:`check_value`), the
        missing ones at their defaults, then (``rules``) the node's rules.  Raises
        ParameterError.  A caller that builds its configuration from the result anyway passes
        ``rules=False`` and lets that construction check the rules: once per set."""
        for name in values:
            if name not in self._by_name:
                raise ParameterError(name, f"unknown parameter of {self.node}")
        out = {s.name: self.check_value(s.name, values.get(s.name, s.default)) for s in self.specs}
        if rules and self._rules is not None:
            self._rules(out)
        return out

    def reason(self, values: Mapping[str, Any]) -> str | None:
        """None when :meth:`normalise` accepts ``values``, else its reason (one line)."""
        try:
            self.normalise(values)
        except ParameterError as err:
            return str(err)
        return None

    # ------------------------------------------------------------------ rendering
    def render_yaml(self, header: Sequence[str] = ()) -> str:
        """The defaults as a ROS params file: ``node: ros__parameters:``, one commented line
        per parameter, grouped."""
        lines = [
            "# SPDX-License-Identifier: Apache-2.0",
            *(f"# {h}" for h in header),
            f"{self.node}:",
            "  ros__parameters:",
        ]
        group = None
        for s in self.specs:
            if s.group and s.group != group:
                group = s.group
                lines.append(f"    # {group}")
            unit = f" [{s.unit}]" if s.unit else ""
            lines.append(
                f"    {s.name}: {yaml_value(s.default)}  #{unit} {s.description}".rstrip()
            )
        return "\n".join(lines) + "\n"

    def render_markdown(self) -> str:
        """The table as markdown (name, type, default, unit, range/choices, read-only,
        meaning)."""
        rows = [
            "| parameter | type | default | unit | range / choices | read-only | meaning |",
            "|---|---|---|---|---|---|---|",
        ]
        for s in self.specs:
            rows.append(
                f"| `{s.name}` | {s.type} | `{_show(s.default)}` | {s.unit} | "
                f"{_range(s)} | {'yes' if s.read_only else ''} | {s.description} |"
            )
        return "\n".join(rows) + "\n"

    def main(self, argv: Sequence[str]) -> int:
        """``python -m <table module> --yaml | --markdown``: print a rendering."""
        import sys

        if list(argv) == ["--yaml"]:
            print(self.render_yaml(), end="")
        elif list(argv) == ["--markdown"]:
            print(self.render_markdown(), end="")
        else:
            print("usage: --yaml | --markdown", file=sys.stderr)
            return 2
        return 0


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
