# SPDX-License-Identifier: Apache-2.0
"""What the launch files (``launch/sim.launch.py``, ``launch/planner.launch.py``) start, as plain
data (pure: PyYAML only, no ``launch`` / ``launch_ros`` import), so that it is testable where the
launch packages are not installed.

Each launch file resolves its arguments and turns every :class:`NodeConfig` of
:func:`sim_nodes` / :func:`planner_nodes` into ``launch_ros.actions.Node(**config.as_kwargs())``.

Two things the launch files do on top of starting the executables:

* **Parameters under a namespace.**  rcl matches a params-file section ``planner:`` only against
  the node ``/planner``: under ``namespace:=arm1`` the node is ``/arm1/planner`` and the section
  is silently ignored.  So the launch files read the node's section(s) of the YAML file here
  (:func:`node_parameters`) and hand them to launch_ros as a dictionary, which launch_ros writes
  for the node with a ``/**`` key: the file's values apply with or without a namespace.
* **The clock into the namespace.**  The nodes' topics are relative
  (:mod:`foznn_planner.interfaces`): the namespace moves them (``/arm1/joint_states``, ...)
  without remapping.  ``/clock`` is absolute (rclpy's time source subscribes ``/clock``): with
  a non-empty namespace both nodes remap it to ``/<namespace>/clock``
  (:func:`namespace_remappings`), so each simulated arm has its own simulation time and two
  planner/sim pairs in different namespaces do not see each other; ``/diagnostics`` stays
  global (the aggregator convention; the status names carry the node's namespace).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from foznn_planner import interfaces
from foznn_planner.params_file import section_matches

__all__ = [
    "PACINGS",
    "PACKAGE",
    "NodeConfig",
    "namespace_remappings",
    "node_parameters",
    "normalize_namespace",
    "parse_bool",
    "planner_nodes",
    "sim_nodes",
]

PACKAGE = "foznn_planner"
#: The wall-clock watchdogs of a planner on a lockstep simulation [s]: 2 s.
LOCKSTEP_WATCHDOG_S = 2.0
#: sim_bridge ``pacing`` values and the planner settings each needs.  ``lockstep``: the planner
#: ticks on each joint state (``trigger: joint_state``), and its two wall-clock watchdogs (no
#: joint state for ``state_timeout``, no command for ``command_watchdog_periods``) wait
#: :data:`LOCKSTEP_WATCHDOG_S` instead of 0.2 s / 50 ms: the simulated arm stands still while
#: the simulation waits, so a stall of a process on a loaded machine is no hazard there, but a
#: watchdog's zero command would step the simulation once more than the planner's ticks and
#: leave it a period behind for the rest of the run (seen: 4.2 mm instead of 0.5 mm).
PACINGS: dict[str, dict[str, Any]] = {
    "realtime": {"trigger": "timer"},
    "lockstep": {
        "trigger": "joint_state",
        "state_timeout": LOCKSTEP_WATCHDOG_S,
        "command_watchdog_periods": 1000.0 * LOCKSTEP_WATCHDOG_S,  # at the default 1 kHz
    },
}
#: absolute topics of the two nodes that are moved into a namespace by remapping (the
#: relative ones move by themselves; ``/diagnostics`` stays global).
NAMESPACED_TOPICS = (interfaces.CLOCK_TOPIC,)


@dataclass(frozen=True)
class NodeConfig:
    """One ``launch_ros.actions.Node``: executable of :data:`PACKAGE` (a console script of
    setup.py), node name, namespace (``""`` = none), parameter dictionaries (applied in order,
    later wins) and remappings ``(from, to)``."""

    executable: str
    name: str
    namespace: str = ""
    parameters: list[dict[str, Any]] = field(default_factory=list)
    remappings: list[tuple[str, str]] = field(default_factory=list)

    def as_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``launch_ros.actions.Node``."""
        return {
            "package": PACKAGE,
            "executable": self.executable,
            "name": self.name,
            "namespace": self.namespace,
            "parameters": list(self.parameters),
            "remappings": list(self.remappings),
            "output": "screen",
        }

    def merged_parameters(self) -> dict[str, Any]:
        """The parameters the node ends up with (later dictionaries win)."""
        out: dict[str, Any] = {}
        for layer in self.parameters:
            out.update(layer)
        return out


def parse_bool(text: str | bool) -> bool:
    """A launch argument as a boolean: ``true/false``, ``1/0``, ``yes/no``, ``on/off``."""
    if isinstance(text, bool):
        return text
    value = str(text).strip().lower()
    if value in ("true", "1", "yes", "on"):
        return True
    if value in ("false", "0", "no", "off"):
        return False
    raise ValueError(f"not a boolean: {text!r} (true or false)")


def normalize_namespace(namespace: str) -> str:
    """``"arm1"``, ``"/arm1/"`` -> ``"/arm1"``; ``""`` / ``"/"`` -> ``""`` (no namespace)."""
    parts = [p for p in str(namespace).strip().split("/") if p]
    return "/" + "/".join(parts) if parts else ""


def namespace_remappings(namespace: str) -> list[tuple[str, str]]:
    """``(/clock, /namespace/clock)`` (:data:`NAMESPACED_TOPICS`); ``[]`` without a namespace."""
    ns = normalize_namespace(namespace)
    if not ns:
        return []
    return [(topic, ns + topic) for topic in NAMESPACED_TOPICS]


def _section_matches(key: str, node_name: str, full_name: str) -> bool:
    """rcl's matching (:func:`foznn_planner.params_file.section_matches`), and on top the plain
    ``planner:`` section for the node under any namespace (the installed config files)."""
    text = str(key)
    return text.lstrip("/") == node_name or section_matches(text, full_name)


def node_parameters(params_file: str | Path, node_name: str, namespace: str = "") -> dict:
    """The ``ros__parameters`` of ``node_name`` in a ROS params file, merged in file order.

    A section applies when its key is the node name (``planner``, ``/planner``), names the
    namespaced node (``/arm1/planner``) or is a wildcard matching it (``/**``,
    ``/**/planner``).

    Raises:
        FileNotFoundError: no such file; ValueError: not a params file, or no section for the
        node (a typo in the file would otherwise start the node on its defaults).
    """
    import yaml

    path = Path(params_file)
    with open(path, encoding="utf-8") as stream:
        data = yaml.safe_load(stream)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a ROS params file (a mapping of node names)")
    full_name = normalize_namespace(namespace) + "/" + node_name
    keys = [key for key in data if _section_matches(str(key), node_name, full_name)]
    if not keys:
        raise ValueError(f"{path}: no section for node {full_name!r} (keys: {sorted(data)})")
    # not rclpy.parameter.parameter_dict_from_yaml_file: it re-parses str(value), and
    # str(1e-06) == "1e-06" is a string to YAML 1.1 (config/planner.yaml's eps_fb would arrive
    # as a string); launch_ros hands the dictionary on as loaded here
    merged: dict[str, Any] = {}
    for key in keys:
        section = data[key]
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise ValueError(f"{path}: section {key!r} has no ros__parameters mapping")
        merged.update(section["ros__parameters"])
    return merged


def sim_nodes(
    share_dir: str | Path,
    namespace: str = "",
    use_sim_time: bool = True,
    pacing: str = "realtime",
) -> list[NodeConfig]:
    """The sim_bridge and the planner with the installed ``config/{sim_bridge,planner}.yaml``.

    Args:
        share_dir: the package's share directory (``share/foznn_planner``).
        namespace: namespace of both nodes, their topics and their ``/clock`` (``""`` = none).
        use_sim_time: the planner follows ``/clock`` of the sim_bridge (the bridge is the clock
            source and runs on the wall clock itself).
        pacing: ``realtime`` (the planner ticks on its timer) or ``lockstep`` (one simulation
            period per command: the planner must tick on each joint state, ``trigger:
            joint_state``; its wall-clock watchdogs wait 2 s, :data:`PACINGS`).
    """
    if pacing not in PACINGS:
        raise ValueError(f"pacing: one of {sorted(PACINGS)}, got {pacing!r}")
    config = Path(share_dir) / "config"
    ns = normalize_namespace(namespace)
    extra = {
        "sim_bridge": {"pacing": pacing},
        "planner": {"use_sim_time": bool(use_sim_time), **PACINGS[pacing]},
    }
    return [_node(name, ns, config / f"{name}.yaml", extra[name]) for name in extra]


def _node(name: str, ns: str, params_file: str | Path, extra: dict[str, Any]) -> NodeConfig:
    """The console script ``name`` as node ``name`` in ``ns``: its section of ``params_file``,
    then ``extra``, its ``/clock`` remapped into the namespace."""
    return NodeConfig(
        executable=name,
        name=name,
        namespace=ns,
        parameters=[node_parameters(params_file, name, ns), extra],
        remappings=namespace_remappings(ns),
    )


def planner_nodes(
    params_file: str | Path, namespace: str = "", use_sim_time: bool = False
) -> list[NodeConfig]:
    """The planner alone (a real arm): its section of ``params_file`` and ``use_sim_time``."""
    ns = normalize_namespace(namespace)
    return [_node("planner", ns, params_file, {"use_sim_time": bool(use_sim_time)})]
