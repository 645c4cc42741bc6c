# SPDX-License-Identifier: Apache-2.0
"""The ROS graph contract between the planner and the sim_bridge (pure: no rclpy import).

Topic names, the command convention and the layout of the per-tick status vector.  Both nodes,
the MCAP logger, the replay tool and the tests import these names so they cannot drift apart.
All names are absolute; use ROS remapping (``--ros-args -r old:=new``) to change them.
"""

from __future__ import annotations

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
    "status_index",
]

#: Node names (also the top-level keys of ``config/<node>.yaml``).
PLANNER_NODE = "planner"
SIM_BRIDGE_NODE = "sim_bridge"

#: ``sensor_msgs/JointState`` from the arm (sim_bridge) [rad, rad/s, N m]; sensor-data QoS.
JOINT_STATES_TOPIC = "/joint_states"
#: ``trajectory_msgs/JointTrajectoryPoint`` from the planner, reliable QoS.  Convention:
#: ``velocities`` [rad/s] in the order of the planner's ``joint_names`` parameter (the URDF
#: order joint1..joint7 by default), ``positions`` the integrated reference [rad] in the same
#: order (may be empty), ``time_from_start`` the planner's time since the path started.
COMMAND_TOPIC = "/foznn_planner/joint_command"
#: ``std_msgs/Float64MultiArray``, one per planner tick, fields :data:`STATUS_FIELDS`.
STATUS_TOPIC = "/foznn_planner/status"
#: ``diagnostic_msgs/DiagnosticArray`` for people (about 2 Hz).
DIAGNOSTICS_TOPIC = "/diagnostics"
#: ``geometry_msgs/PointStamped`` desired / measured flange position [m], base frame.
FLANGE_DESIRED_TOPIC = "/foznn_planner/flange_desired"
FLANGE_ACTUAL_TOPIC = "/foznn_planner/flange_actual"
#: The live target of ``path_kind: target`` (to the planner; sensor-data QoS, the latest
#: wins): ``geometry_msgs/PointStamped`` flange position [m] or ``geometry_msgs/PoseStamped``
#: flange pose, ``header.frame_id`` ``base_link`` (other frames are rejected: no tf).
TARGET_POINT_TOPIC = "/foznn_planner/target_point"
TARGET_POSE_TOPIC = "/foznn_planner/target_pose"
#: ``rosgraph_msgs/Clock`` published by the sim_bridge (simulation time).
CLOCK_TOPIC = "/clock"
#: ``std_msgs/String`` with the URDF, transient-local QoS (as robot_state_publisher).
ROBOT_DESCRIPTION_TOPIC = "/robot_description"

#: Fields of the status vector (defined once, in :mod:`foznn_planner.core.status`).
STATUS_FIELDS = _STATUS_FIELDS
status_index = _status_index
