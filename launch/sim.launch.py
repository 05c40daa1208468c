"""Simulated mission graph for ``ros2 launch lightplace_ros sim.launch.py`` (full ROS install).

The same six processes ``lightplace graph`` starts on pip installs, all with one params file
(default: the package's params/sim.yaml; pass ``params_file:=my_mission.yaml`` for another
level, seeds or system). The mission monitor writes the result JSON to ``result_file``; its
exit ends the launch.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

NODES = (("sim", "lightplace_sim"), ("light_sensor", "lightplace_light_sensor"),
         ("belief", "lightplace_belief"), ("planner", "lightplace_planner"),
         ("placer", "lightplace_placer"))


def generate_launch_description() -> LaunchDescription:
    default_params = os.path.join(get_package_share_directory("lightplace_ros"), "params", "sim.yaml")
    params_file = LaunchConfiguration("params_file")
    nodes = [Node(package="lightplace_ros", executable=executable, name=name, output="screen",
                  parameters=[params_file])
             for name, executable in NODES]
    monitor = Node(package="lightplace_ros", executable="lightplace_mission_monitor",
                   name="mission_monitor", output="screen",
                   parameters=[params_file, {"result_file": LaunchConfiguration("result_file")}])
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS params file with the mission settings for all nodes"),
        DeclareLaunchArgument("result_file", default_value="/tmp/lightplace_result.json",
                              description="where the mission monitor writes the result JSON"),
        *nodes, monitor,
        RegisterEventHandler(OnProcessExit(target_action=monitor, on_exit=[EmitEvent(event=Shutdown())])),
    ])
