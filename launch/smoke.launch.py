"""Two-node smoke graph for ``ros2 launch lightplace_ros smoke.launch.py`` (full ROS install).

Same graph as launch/smoke.yaml, which ``lightplace smoke`` runs on pip installs: the
talker publishes a lightplace_msgs/Measurement and serves the ApplyConfiguration action; the
listener sends a goal, takes its result and exits, which shuts the launch down.
"""
from launch import LaunchDescription
from launch.actions import EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    talker = Node(package="lightplace_ros", executable="smoke_talker", name="talker",
                  output="screen", parameters=[{"rate_hz": 10.0}])
    listener = Node(package="lightplace_ros", executable="smoke_listener", name="listener",
                    output="screen", parameters=[{"n_lights": 2, "timeout_s": 30.0}])
    return LaunchDescription([
        talker,
        listener,
        RegisterEventHandler(OnProcessExit(target_action=listener,
                                           on_exit=[EmitEvent(event=Shutdown())])),
    ])
