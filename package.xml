<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>lightplace_ros</name>
  <version>0.1.0</version>
  <description>Active signal emitter placement: a robot measures a light field, keeps a factor-graph belief, plans informative paths and re-places controllable lights to match a desired light map.</description>
  <maintainer email="lightplace@example.com">lightplace</maintainer>
  <license>MIT</license>

  <!-- Every run dependency with its rosdep key for Jazzy on Ubuntu noble, as checked in
       test/data/rosdep_keys_jazzy_noble.txt (test/test_rosdep_keys.py). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rmw_fastrtps_cpp</exec_depend>
  <exec_depend>lightplace_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>kobuki_ros_interfaces</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-aiohttp</exec_depend>
  <exec_depend>python3-segno</exec_depend>
  <!-- No rosdep key installs these on noble (see the data file above for what was looked for):
       the README's pip step installs them into a venv made by `python3 -m venv` with its
       system-site-packages option on the ROS Python (PEP 668 refuses pip on the system one).
       One imported module a line, "no-key: module (pip distribution): why":
       no-key: gtsam (gtsam): jazzy's ROS package gtsam is C++ only, no python3-gtsam key
       no-key: mcap (mcap): no key
       no-key: mcap_ros2 (mcap-ros2-support): its key resolves to pip only
       no-key: threadpoolctl (threadpoolctl): no key
       no-key: ray (ray): no key; optional, only the ray engine of lightplace experiment
       no-key: rosbags (rosbags): tests only; its key python3-rosbags-pip resolves to pip only
       no-key: foxglove (foxglove-sdk): no key; the live Foxglove view
  -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
