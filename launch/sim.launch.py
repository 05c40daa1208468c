"""Simulated mission graph for ``ros2 launch lightplace_ros sim.launch.py`` (full ROS install).

The same six processes ``lightplace graph`` starts on pip installs, all with one params file
(default: the package's params/sim.yaml; pass ``params_file:=my_mission.yaml`` for another
level, seeds or system; ``system:=baseline`` runs another system of ``core.settings.SYSTEMS``
with the file's other settings). The mission monitor writes the result JSON to
``result_file``; its exit ends the launch. The launch's exit status is the mission's: 0 once the monitor wrote the
result, 1 when a node exits before (``lightplace_ros.launch_rules``); Ctrl-C stops every node
within a second or two. ``part:=robot`` starts only the robot's nodes (sim, light_sensor),
``part:=workstation`` the others: the two halves of a robot + workstation split (docs/install-robot.md).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from lightplace_ros.core.settings import system_settings
from lightplace_ros.launch_rules import PART_ARGUMENT, on_part, run_rules
from lightplace_ros.ros_env import enclave

NODES = (("sim", "lightplace_sim"), ("light_sensor", "lightplace_light_sensor"),
         ("belief", "lightplace_belief"), ("planner", "lightplace_planner"),
         ("placer", "lightplace_placer"))
ROBOT = ("sim", "light_sensor")


def _graph(context):
    params_file = LaunchConfiguration("params_file")
    system = context.launch_configurations["system"]
    # system:= overrides the params file's belief, trigger and placer for every node
    own = [system_settings(system)] if system else []
    nodes = [Node(package="lightplace_ros", executable=executable, name=name, output="screen",
                  parameters=[params_file, *own], condition=on_part(name in ROBOT),
                  ros_arguments=["--enclave", enclave(name)])
             for name, executable in NODES]
    monitor = Node(package="lightplace_ros", executable="lightplace_mission_monitor",
                   name="mission_monitor", output="screen", condition=on_part(robot=False),
                   ros_arguments=["--enclave", enclave("mission_monitor")],
                   parameters=[params_file, *own,
                               {"result_file": LaunchConfiguration("result_file")}])
    return [*nodes, monitor, *run_rules([*nodes, monitor], finisher=monitor,
                                        result_file=LaunchConfiguration("result_file"))]


def generate_launch_description() -> LaunchDescription:
    default_params = os.path.join(get_package_share_directory("lightplace_ros"), "params", "sim.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS params file with the mission settings for all nodes"),
        DeclareLaunchArgument("result_file", default_value="/tmp/lightplace_result.json",
                              description="where the mission monitor writes the result JSON"),
        DeclareLaunchArgument("system", default_value="",
                              description="proposed, baseline or proposed-improved: its belief, "
                                          "trigger and placer override the params file's ('' = "
                                          "the params file's settings)"),
        PART_ARGUMENT,
        OpaqueFunction(function=_graph),
    ])
