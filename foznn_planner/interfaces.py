# SPDX-License-Identifier: Apache-2.0
"""The ROS graph contract between the planner and the sim_bridge (pure: no rclpy import).

Topic names, the command convention and the layout of the per-tick status vector.  Both nodes,
the MCAP logger, the replay tool and the tests import these names so they cannot drift apart.
Names and namespaces (see docs/planner.md, "Topics"):

* the nodes' own topics are **relative** (``joint_states``, ``foznn_planner/joint_command``,
  ``foznn_planner/status``, ``foznn_planner/flange_desired|actual``, ``robot_description``):
  ``--ros-args -r __ns:=/arm1`` moves the nodes *and* their topics (``/arm1/joint_states``,
  ...), so several arms share one graph; without a namespace they resolve to ``/joint_states``,
  ``/foznn_planner/...``, ``/robot_description`` (robot_state_publisher's convention);
* ``/clock`` stays **absolute**: rclpy's time source subscribes ``/clock`` whatever the
  namespace.  A simulated arm in a namespace remaps it for both of its nodes
  (``-r /clock:=/arm1/clock``): each simulation has its own time;
* ``/diagnostics`` stays **absolute** (the diagnostic_aggregator convention); the status name
  carries the node's fully-qualified name (``arm1/planner: FOZNN planner``).

:func:`resolve` and :func:`logical_topic` convert between these names and the fully-qualified
ones a log records (pure string functions; the nodes themselves ask rcl, which also applies
remappings).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from .core.status import STATUS_FIELDS as _STATUS_FIELDS
from .core.status import status_index as _status_index

__all__ = [
    "CLOCK_TOPIC",
    "COMMAND_TOPIC",
    "DIAGNOSTICS_TOPIC",
    "FLANGE_ACTUAL_TOPIC",
    "FLANGE_DESIRED_TOPIC",
    "JOINT_STATES_TOPIC",
    "PLANNER_NODE",
    "ROBOT_DESCRIPTION_TOPIC",
    "SIM_BRIDGE_NODE",
    "STATUS_FIELDS",
    "STATUS_TOPIC",
    "TARGET_POINT_TOPIC",
    "TARGET_POSE_TOPIC",
    "TOPICS",
    "TopicNames",
    "logical_topic",
    "resolve",
    "status_index",
]

#: Node names (also the top-level keys of ``config/<node>.yaml``).
PLANNER_NODE = "planner"
SIM_BRIDGE_NODE = "sim_bridge"

#: ``sensor_msgs/JointState`` from the arm (sim_bridge) [rad, rad/s, N m]; the sim_bridge
#: publishes it reliable (as joint_state_broadcaster), the planner subscribes best-effort (matches
#: reliable and best-effort publishers).
JOINT_STATES_TOPIC = "joint_states"
#: ``trajectory_msgs/JointTrajectoryPoint`` from the planner, reliable QoS.  Convention:
#: ``velocities`` [rad/s] in the order of the planner's ``joint_names`` parameter (the URDF
#: order joint1..joint7 by default), ``positions`` the integrated reference [rad] in the same
#: order (may be empty), ``time_from_start`` the planner's time since the path started.
COMMAND_TOPIC = "foznn_planner/joint_command"
#: ``std_msgs/Float64MultiArray``, one per planner tick, fields :data:`STATUS_FIELDS`.
STATUS_TOPIC = "foznn_planner/status"
#: ``diagnostic_msgs/DiagnosticArray`` for people (about 2 Hz); absolute (aggregator convention).
DIAGNOSTICS_TOPIC = "/diagnostics"
#: ``geometry_msgs/PointStamped`` desired / measured flange position [m], base frame.
FLANGE_DESIRED_TOPIC = "foznn_planner/flange_desired"
FLANGE_ACTUAL_TOPIC = "foznn_planner/flange_actual"
#: The live target of ``path_kind: target`` (to the planner; sensor-data QoS, the latest
#: wins): ``geometry_msgs/PointStamped`` flange position [m] or ``geometry_msgs/PoseStamped``
#: flange pose, ``header.frame_id`` ``base_link`` (other frames are rejected: no tf).
TARGET_POINT_TOPIC = "foznn_planner/target_point"
TARGET_POSE_TOPIC = "foznn_planner/target_pose"
#: ``rosgraph_msgs/Clock`` published by the sim_bridge (simulation time); absolute, as rclpy's
#: time source subscribes it (remap it per simulated arm: ``-r /clock:=/arm1/clock``).
CLOCK_TOPIC = "/clock"
#: ``std_msgs/String`` with the URDF, transient-local QoS (as robot_state_publisher).
ROBOT_DESCRIPTION_TOPIC = "robot_description"

#: Every topic of the two nodes (relative and absolute names as above).
TOPICS: tuple[str, ...] = (
    JOINT_STATES_TOPIC,
    COMMAND_TOPIC,
    STATUS_TOPIC,
    DIAGNOSTICS_TOPIC,
    FLANGE_DESIRED_TOPIC,
    FLANGE_ACTUAL_TOPIC,
    CLOCK_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
)


def _normalise_namespace(namespace: str) -> str:
    parts = [p for p in str(namespace).split("/") if p]
    return "/" + "/".join(parts)


def resolve(topic: str, namespace: str = "/") -> str:
    """The fully-qualified name of ``topic`` in ``namespace`` without remapping: a relative
    name is prefixed with the namespace (``joint_states`` in ``/arm1`` ->
    ``/arm1/joint_states``), an absolute one is kept."""
    if topic.startswith("/"):
        return topic
    ns = _normalise_namespace(namespace)
    return (ns.rstrip("/") + "/" + topic) if ns != "/" else "/" + topic


def logical_topic(full_name: str, namespace: str = "/") -> str | None:
    """Which of :data:`TOPICS` a fully-qualified name is in ``namespace`` (the inverse of
    :func:`resolve`; a namespaced ``/clock`` such as ``/arm1/clock`` counts as
    :data:`CLOCK_TOPIC`), or None."""
    for topic in TOPICS:
        if full_name == resolve(topic, namespace):
            return topic
    if full_name == resolve(CLOCK_TOPIC.lstrip("/"), namespace):
        return CLOCK_TOPIC
    return None


@dataclass(frozen=True)
class TopicNames:
    """The name of each topic of the two nodes, one field a topic.

    ``TopicNames()`` holds the names the nodes use (:data:`JOINT_STATES_TOPIC`, ...);
    :meth:`in_namespace` the fully-qualified names of an arm whose nodes run in a namespace,
    without remapping: what its run log records, and what a node outside the namespace
    addresses.
    """

    joint_states: str = JOINT_STATES_TOPIC
    command: str = COMMAND_TOPIC
    status: str = STATUS_TOPIC
    diagnostics: str = DIAGNOSTICS_TOPIC
    flange_desired: str = FLANGE_DESIRED_TOPIC
    flange_actual: str = FLANGE_ACTUAL_TOPIC
    target_point: str = TARGET_POINT_TOPIC
    target_pose: str = TARGET_POSE_TOPIC
    clock: str = CLOCK_TOPIC
    robot_description: str = ROBOT_DESCRIPTION_TOPIC

    @classmethod
    def in_namespace(cls, namespace: str = "/") -> TopicNames:
        """Every name as :func:`resolve` qualifies it in ``namespace`` (``"/"``: the root)."""
        return cls(**{f.name: resolve(f.default, namespace) for f in fields(cls)})


#: Fields of the status vector (defined once, in :mod:`foznn_planner.core.status`).
STATUS_FIELDS = _STATUS_FIELDS
status_index = _status_index
