<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>foznn_planner</name>
  <version>0.1.0</version>
  <description>
    Real-time robot motion planning with a predefined-time convergent, noise-tolerant
    fractional-order zeroing neural network (PTC-NT-FOZNN) for time-variant quadratic programs,
    with a MuJoCo stand-in for the Flexiv Rizon 4 arm and MCAP run logs.
  </description>
  <maintainer email="foznn-planner@users.noreply.invalid">foznn_planner developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- sim_bridge.mcap_log walks message types with rosidl_parser's definitions -->
  <exec_depend>rosidl_parser</exec_depend>
  <!-- launch/*.launch.py (ros2 launch; the nodes themselves run without them) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- the run video's GIF fallback (sim_bridge/render.py) -->
  <exec_depend>python3-pil</exec_depend>
  <!-- mujoco (sim_bridge), mcap (run logs), daqp (QP reference) and imageio_ffmpeg (the run
       video's MP4 writer, pip package imageio-ffmpeg) have no rosdep keys: install them with
       pip from requirements.txt (pinned). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
