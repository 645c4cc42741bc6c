# SPDX-License-Identifier: Apache-2.0
"""Checks of ROS ``--params-file`` arguments that rclpy does silently (pure: PyYAML only).

rclpy drops params-file sections whose key matches no node name, and declared-parameter checks
only see keys under the matching section.  Both nodes call :func:`unmatched_params_file_sections`
at start-up to warn about sections that match nothing.
"""

from __future__ import annotations

import fnmatch

__all__ = ["unmatched_params_file_sections"]


def unmatched_params_file_sections(
    args: list[str], node_name: str, namespace: str = "/"
) -> list[tuple[str, str]]:
    """``(file, section)`` for each top-level key of a ``--params-file`` in ``args`` that
    matches no node called ``node_name``.

    A key matches when it names the node (``planner``, ``/planner``, ``/ns/planner``) or is a
    wildcard pattern (``/**``, ``/**/planner``) that matches its full name.  Unreadable files
    are left to rclpy, which reports them itself.
    """
    import yaml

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
            text = str(key)
            pattern = ("/" + text.lstrip("/")).replace("**", "*")
            patterns = (pattern, pattern.replace("/*/", "/"))  # /** also matches no namespace
            if text.lstrip("/") != node_name and not any(
                fnmatch.fnmatchcase(full, p) for p in patterns
            ):
                found.append((args[i + 1], text))
    return found
