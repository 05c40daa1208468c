cmake_minimum_required(VERSION 3.20)
project(kobuki_ros_interfaces)

# the path fixes for building against the ros-jazzy-* wheels (see the file)
include("${CMAKE_CURRENT_SOURCE_DIR}/../../msg_defs/cmake/ros_wheels_fix.cmake")

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/BumperEvent.msg"
  "msg/CliffEvent.msg"
  "msg/WheelDropEvent.msg"
  "msg/SensorState.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
