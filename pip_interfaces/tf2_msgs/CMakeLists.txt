cmake_minimum_required(VERSION 3.20)
project(tf2_msgs)

# the path fixes for building against the ros-jazzy-* wheels (see the file)
include("${CMAKE_CURRENT_SOURCE_DIR}/../../msg_defs/cmake/ros_wheels_fix.cmake")

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
