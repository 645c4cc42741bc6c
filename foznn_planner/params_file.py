# SPDX-License-Identifier: Apache-2.0
"""Checks of ROS ``--params-file`` arguments that rclpy does silently (pure: PyYAML only).

rclpy drops params-file sections whose key matches no node name, and declared-parameter checks
only see keys under the matching section.  Both nodes call :func:`unmatched_params_file_sections`
at start-up to warn about sections that match nothing.

The matching is rcl's (``rcl_yaml_param_parser`` keys, matched by rclpy against the node's
fully-qualified name): a key is a node name, a missing leading ``/`` is added (so ``planner``
means ``/planner``, the node in the *root* namespace only -- not ``/arm1/planner``); ``*``
stands for one name token (or part of one) and ``**`` for any number of namespace levels
(``/**`` matches every node, ``/**/planner`` every node called ``planner``).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

__all__ = ["node_fqn_from_args", "section_matches", "unmatched_params_file_sections"]


def _key_pattern(key: str) -> re.Pattern[str]:
    """The regular expression of a params-file key (see the module docstring)."""
    text = key if key.startswith("/") else "/" + key
    parts = [p for p in text.split("/") if p]
    regex = ""
    for part in parts:
        if part == "**":
            regex += "(?:/[^/]+)*"
        else:
            regex += "/" + "[^/]*".join(re.escape(chunk) for chunk in part.split("*"))
    return re.compile(regex or "/")


def section_matches(key: str, node_fqn: str) -> bool:
    """True if params-file section ``key`` applies to the node ``node_fqn`` (``/ns/name``)."""
    return _key_pattern(str(key)).fullmatch(node_fqn) is not None


def node_fqn_from_args(args: Sequence[str], node_name: str) -> str:
    """The fully-qualified name a node called ``node_name`` gets from the ``--ros-args`` of
    ``args``: ``-r __ns:=/ns`` / ``-r __node:=name`` (also with a ``name:`` prefix for this
    node), last one wins."""
    namespace, name = "/", node_name
    inside = False
    for i, arg in enumerate(args):
        if arg == "--ros-args":
            inside = True
        elif arg == "--":
            inside = False
        elif inside and arg in ("-r", "--remap") and i + 1 < len(args):
            rule = args[i + 1]
            target, sep, replacement = rule.rpartition(":=")
            if not sep:
                continue
            prefix, _, what = target.rpartition(":")
            if prefix and prefix != node_name:
                continue
            if what == "__ns":
                namespace = "/" + replacement.strip("/")
            elif what in ("__node", "__name"):
                name = replacement
    return namespace.rstrip("/") + "/" + name


def unmatched_params_file_sections(
    args: list[str], node_name: str, namespace: str | None = None
) -> list[tuple[str, str]]:
    """``(file, section)`` for each top-level key of a ``--params-file`` in ``args`` that
    matches no node called ``node_name`` in ``namespace`` (default: the namespace of the
    ``-r __ns:=`` argument, else the root) -- rcl's matching, see the module docstring.
    Unreadable files are left to rclpy, which reports them itself."""
    import yaml

    if namespace is None:
        full = node_fqn_from_args(args, node_name)
    else:
        full = namespace.rstrip("/") + "/" + node_name
    found = []
    for i, arg in enumerate(args[:-1]):
        if arg != "--params-file":
            continue
        try:
            with open(args[i + 1], encoding="utf-8") as stream:
                data = yaml.safe_load(stream)
        except (OSError, yaml.YAMLError):
            continue
        if not isinstance(data, dict):
            continue
        for key in data:
            if not section_matches(str(key), full):
                found.append((args[i + 1], str(key)))
    return found
