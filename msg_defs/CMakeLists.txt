cmake_minimum_required(VERSION 3.20)
project(lightplace_msgs)

# Building against the ros-jazzy-* PyPI wheels in a venv needs two path fixes (see the file);
# on a regular /opt/ros install the file finds nothing to fix and changes nothing.
include("${CMAKE_CURRENT_SOURCE_DIR}/cmake/ros_wheels_fix.cmake")

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/LightConfiguration.msg"
  "msg/Measurement.msg"
  "msg/BeliefState.msg"
  "msg/BeliefSnapshot.msg"
  "msg/CellPose.msg"
  "msg/StepReport.msg"
  "msg/Plan.msg"
  "action/ApplyConfiguration.action"
  "action/GoToCell.action"
  DEPENDENCIES std_msgs geometry_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
