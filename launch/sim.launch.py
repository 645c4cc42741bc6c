# SPDX-License-Identifier: Apache-2.0
"""The MuJoCo sim_bridge and the FOZNN planner, with the installed parameter files.

::

    ros2 launch foznn_planner sim.launch.py [namespace:=arm1] [use_sim_time:=true|false]
        [pacing:=realtime|lockstep]

* ``share/foznn_planner/config/sim_bridge.yaml`` and ``config/planner.yaml`` give the
  parameters (read here and passed as dictionaries, so that they also apply under a
  namespace; see :mod:`foznn_planner.launch_support`);
* ``namespace`` (default empty): namespace of both nodes, and of their topics (relative names:
  ``joint_states`` becomes ``/arm1/joint_states``, ...; the absolute ``/clock`` is remapped to
  ``/arm1/clock`` for both nodes);
* ``use_sim_time`` (default true): the planner runs on the bridge's ``/clock``;
* ``pacing`` (default realtime): the bridge's ``pacing``; ``lockstep`` (deterministic, one
  simulation period per command) also sets the planner's ``trigger: joint_state`` and its
  wall-clock watchdogs to 2 s (``launch_support.PACINGS``).
"""

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from foznn_planner.launch_support import PACINGS, parse_bool, sim_nodes

ARGUMENTS = {
    "namespace": ("", "namespace of both nodes and their topics (empty: none)"),
    "use_sim_time": ("true", "the planner follows the sim_bridge's /clock"),
    "pacing": (
        "realtime",
        "sim_bridge pacing: realtime, or lockstep (planner trigger joint_state)",
    ),
}


def _nodes(context, *args, **kwargs):
    """Resolve the arguments and build the two ``Node`` actions."""
    value = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    configs = sim_nodes(
        get_package_share_directory("foznn_planner"),
        namespace=value["namespace"],
        use_sim_time=parse_bool(value["use_sim_time"]),
        pacing=value["pacing"],
    )
    return [Node(**config.as_kwargs()) for config in configs]


def generate_launch_description() -> LaunchDescription:
    """Declared arguments ``namespace``, ``use_sim_time``, ``pacing``; the sim_bridge and the
    planner."""
    declared = [
        DeclareLaunchArgument(
            name,
            default_value=default,
            description=description,
            **({"choices": sorted(PACINGS)} if name == "pacing" else {}),
        )
        for name, (default, description) in ARGUMENTS.items()
    ]
    return LaunchDescription([*declared, OpaqueFunction(function=_nodes)])
