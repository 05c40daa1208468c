"""Kinematic Kobuki stand-in for tests: a unicycle driven by ``commands/velocity``.

Subscribes ``commands/velocity`` (geometry_msgs/Twist, like the Kobuki ROS 2 driver) and
publishes ``odom`` (nav_msgs/Odometry, frame ``odom``, child ``base_footprint``) at ``rate_hz``.
Velocities are clipped to the Kobuki's limits and a command older than ``command_timeout`` stops
the robot, as the real base does. ``speed_scale`` < 1 makes the wheels slip (0 = stuck: every
command is ignored), for tests of slow and blocked goals.
"""
from __future__ import annotations

import math

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node

from lightplace_ros.core.field.go_to_cell import Command, integrate_unicycle
from lightplace_ros.nodes._spin import ParameterError, declare, run_node
from lightplace_ros.nodes.mission_parameters import declare_double

KOBUKI_MAX_LINEAR = 0.7    # m/s
KOBUKI_MAX_ANGULAR = 3.14  # rad/s


class KobukiStandinNode(Node):
    def __init__(self, **node_options):
        super().__init__("kobuki_standin", **node_options)
        self.x = float(declare(self, "x", 0.0))
        self.y = float(declare(self, "y", 0.0))
        self.yaw = float(declare(self, "yaw", 0.0))
        rate = declare_double(self, "rate_hz", 50.0, "odometry rate (Hz)", 0.0)
        self.speed_scale = declare_double(self, "speed_scale", 1.0,
                                          "fraction of the commanded speed achieved", 0.0, 1.0)
        self.command_timeout = declare_double(self, "command_timeout", 0.5,
                                              "stop when no command for this long (s)", 0.0)
        if rate <= 0:
            raise ParameterError(f"rate_hz must be > 0, got {rate}")
        self.dt = 1.0 / rate
        self.command = Command()
        self.command_time = None
        self.odom_pub = self.create_publisher(Odometry, "odom", 10)
        self.create_subscription(Twist, "commands/velocity", self.on_command, 10)
        self.create_timer(self.dt, self.on_tick)

    def on_command(self, msg: Twist) -> None:
        self.command = Command(max(-KOBUKI_MAX_LINEAR, min(KOBUKI_MAX_LINEAR, msg.linear.x)),
                               max(-KOBUKI_MAX_ANGULAR, min(KOBUKI_MAX_ANGULAR, msg.angular.z)))
        self.command_time = self.get_clock().now()

    def on_tick(self) -> None:
        now = self.get_clock().now()
        command = self.command
        if self.command_time is None or (now - self.command_time).nanoseconds * 1e-9 > self.command_timeout:
            command = Command()
        command = Command(command.linear * self.speed_scale, command.angular * self.speed_scale)
        self.x, self.y, self.yaw = integrate_unicycle(self.x, self.y, self.yaw, command, self.dt)
        msg = Odometry()
        msg.header.stamp = now.to_msg()
        msg.header.frame_id = "odom"
        msg.child_frame_id = "base_footprint"
        msg.pose.pose.position.x, msg.pose.pose.position.y = self.x, self.y
        msg.pose.pose.orientation.z = math.sin(self.yaw / 2.0)
        msg.pose.pose.orientation.w = math.cos(self.yaw / 2.0)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = command.linear, command.angular
        self.odom_pub.publish(msg)


def main(args=None):
    return run_node(KobukiStandinNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
