# SPDX-License-Identifier: Apache-2.0
"""The FOZNN planner alone, for a real arm (see docs/real_robot.md).

::

    ros2 launch foznn_planner planner.launch.py params_file:=/path/to/rizon4.yaml
        [namespace:=arm1] [use_sim_time:=false]

* ``params_file`` (default the installed ``share/foznn_planner/config/planner.yaml``): the
  planner's parameters (its ``planner:`` section, read here and passed as a dictionary so that
  it also applies under a namespace; see :mod:`foznn_planner.launch_support`);
* ``namespace`` (default empty): namespace of the node and of its topics;
* ``use_sim_time`` (default false): a real arm has no ``/clock``.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from foznn_planner.launch_support import parse_bool, planner_nodes


def _nodes(context, *args, **kwargs):
    """Resolve the arguments and build the planner's ``Node`` action."""
    configs = planner_nodes(
        LaunchConfiguration("params_file").perform(context),
        namespace=LaunchConfiguration("namespace").perform(context),
        use_sim_time=parse_bool(LaunchConfiguration("use_sim_time").perform(context)),
    )
    return [Node(**config.as_kwargs()) for config in configs]


def generate_launch_description() -> LaunchDescription:
    """Declared arguments ``namespace``, ``params_file``, ``use_sim_time``; the planner."""
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "namespace", default_value="", description="namespace of the node and its topics"
            ),
            DeclareLaunchArgument(
                "params_file",
                default_value=PathJoinSubstitution(
                    [FindPackageShare("foznn_planner"), "config", "planner.yaml"]
                ),
                description="ROS params file with a planner: section",
            ),
            DeclareLaunchArgument(
                "use_sim_time",
                default_value="false",
                description="follow /clock (false on a real arm)",
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
