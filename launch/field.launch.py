"""Field mission on a Turtlebot2: ``ros2 launch lightplace_ros field.launch.py`` (robot laptop).

Starts the mission nodes against the real robot: the Turtlebot bridge (``odom`` in,
``commands/velocity`` out, the Kobuki driver's topics), the serial lux-sensor driver, ingestion,
belief, planner and placer, all with one params file (default: the package's params/field.yaml).
Not started here: the Kobuki driver itself (``ros2 launch kobuki_node kobuki_node-launch.py``)
and the operator prompt, which needs a terminal: run ``ros2 run lightplace_ros lightplace
operator --params-file params/field.yaml`` in a second terminal. ``device:=/dev/ttyUSB0`` picks the sensor's port.
A node that exits while the mission runs ends the launch with exit status 1; Ctrl-C stops every
node within a second or two (``lightplace_ros.launch_rules``). ``part:=robot`` starts only the
robot laptop's nodes (bridge, serial_lux, light_sensor), ``part:=workstation`` the others.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from lightplace_ros.launch_rules import PART_ARGUMENT, on_part, run_rules

NODES = (("turtlebot_bridge", "lightplace_turtlebot_bridge"),
         ("light_sensor", "lightplace_light_sensor"),
         ("belief", "lightplace_belief"), ("planner", "lightplace_planner"),
         ("placer", "lightplace_placer"))
ROBOT = ("turtlebot_bridge", "light_sensor")


def generate_launch_description() -> LaunchDescription:
    default_params = os.path.join(get_package_share_directory("lightplace_ros"), "params",
                                  "field.yaml")
    params_file = LaunchConfiguration("params_file")
    nodes = [Node(package="lightplace_ros", executable=executable, name=name, output="screen",
                  parameters=[params_file], condition=on_part(name in ROBOT))
             for name, executable in NODES]
    lux = Node(package="lightplace_ros", executable="lightplace_serial_lux", name="serial_lux",
               output="screen", condition=on_part(robot=True),
               parameters=[params_file, {"device": LaunchConfiguration("device")}])
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS params file with the field mission settings"),
        DeclareLaunchArgument("device", default_value="/dev/ttyACM0",
                              description="serial device of the lux sensor"),
        PART_ARGUMENT,
        lux, *nodes, *run_rules([lux, *nodes]),
    ])
