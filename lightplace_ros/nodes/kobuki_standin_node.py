"""Kinematic Kobuki stand-in for tests and rehearsals: a unicycle driven by ``commands/velocity``.

Speaks the Kobuki ROS 2 driver's topics: subscribes ``commands/velocity`` (geometry_msgs/Twist),
publishes ``odom`` (nav_msgs/Odometry, frame ``odom``, child ``base_footprint``) at ``rate_hz``,
``sensors/core`` (kobuki_ros_interfaces/SensorState: bumper, cliff and wheel-drop bits, battery
in 0.1 V) at a fifth of it, and ``events/bumper``, ``events/cliff``, ``events/wheel_drop`` when a
sensor changes. Velocities are clipped to the Kobuki's limits and a command older than
``command_timeout`` stops the robot, as the real base does. ``speed_scale`` < 1 makes the wheels
slip (0 = stuck: every command is ignored), for tests of slow and blocked goals.
``time_scale`` (> 0) runs the robot that many times faster: each tick integrates
``dt * time_scale`` (the reported twist is the speed per second of the clock), so a rehearsal
of a whole field run fits in minutes. ``command_timeout`` is the robot's time too (the clock's
divided by ``time_scale``): a driver that falls behind (a loaded machine) stops the robot after
as much robot motion as it would at time scale 1, instead of letting it drive on blind for
``time_scale`` times as far (at 10, under a load of 35, that turned goals into stalls).

The robot's true pose is in the frame ``map``; odometry starts there (frame ``odom`` = ``map``)
until a driver restart is simulated. ``publish_map_pose`` adds the true pose as AMCL's
``amcl_pose`` (geometry_msgs/PoseWithCovarianceStamped, every ``amcl_period`` s as AMCL
updates seldom) and a motion capture's ``pose``
(geometry_msgs/PoseStamped), both in ``map``. ``boxes`` ([x_min, y_min, x_max, y_max, ...] in
``map``) are obstacles the round base cannot enter: touching one presses a bumper (and stops
that motion) until the robot backs away. Commands on ``standin/trigger`` (std_msgs/String)
simulate the rest: ``cliff <left|centre|right>`` / ``floor <sensor>``, ``drop <left|right>`` /
``raise <wheel>`` (a dropped wheel: the robot does not move), ``battery <volts>`` (start:
``battery_v``), ``odom_reset`` (a driver restart: odometry restarts at 0 where the robot
stands) and ``jump <dx> <dy>`` (the map poses jump by dx, dy: a relocalisation).

Restart: with ``checkpoint_file`` the pose (and the odometry origin) is saved every
``SAVE_PERIOD_S`` while the robot moves and when it stops; a restarted stand-in continues from
there, as a real robot stays where it was when the software died.
"""
from __future__ import annotations

import math
import time

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist
from kobuki_ros_interfaces.msg import BumperEvent, CliffEvent, SensorState, WheelDropEvent
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from lightplace_ros.core.checkpoint import save_checkpoint
from lightplace_ros.core.field import kobuki_model
from lightplace_ros.core.field.go_to_cell import Command, integrate_unicycle, wrap_angle
from lightplace_ros.core.field.pose_source import GridFrame
from lightplace_ros.core.node_rules import rule
from lightplace_ros.nodes._spin import ParameterError, declare, run_node
from lightplace_ros.nodes.mission_parameters import declare_checkpoint, declare_double

KOBUKI_MAX_LINEAR = 0.7    # m/s
KOBUKI_MAX_ANGULAR = 3.14  # rad/s
SAVE_PERIOD_S = 0.25
SENSOR_EVERY = 5           # ticks per sensors/core message
CLIFFS = {"left": CliffEvent.LEFT, "centre": CliffEvent.CENTER, "right": CliffEvent.RIGHT}
CLIFF_BITS = {CliffEvent.LEFT: SensorState.CLIFF_LEFT, CliffEvent.CENTER: SensorState.CLIFF_CENTRE,
              CliffEvent.RIGHT: SensorState.CLIFF_RIGHT}
WHEELS = {"left": WheelDropEvent.LEFT, "right": WheelDropEvent.RIGHT}
WHEEL_BITS = {WheelDropEvent.LEFT: SensorState.WHEEL_DROP_LEFT,
              WheelDropEvent.RIGHT: SensorState.WHEEL_DROP_RIGHT}
BUMPER_BITS = {BumperEvent.LEFT: SensorState.BUMPER_LEFT,
               BumperEvent.CENTER: SensorState.BUMPER_CENTRE,
               BumperEvent.RIGHT: SensorState.BUMPER_RIGHT}
BOXES = ("obstacles in map the base cannot enter, 4 numbers a box (x_min, y_min, x_max, "
         "y_max, ..., m); touching one presses a bumper")


class KobukiStandinNode(Node):
    def __init__(self, **node_options):
        super().__init__("kobuki_standin", **node_options)
        self.x = float(declare(self, "x", 0.0, description="start x of the robot in map (m)"))
        self.y = float(declare(self, "y", 0.0, description="start y of the robot in map (m)"))
        self.yaw = float(declare(self, "yaw", 0.0,
                                 description="start heading of the robot in map (rad)"))
        rate = declare_double(self, "rate_hz", 50.0, "odometry rate (Hz)", 0.0)
        self.speed_scale = declare_double(self, "speed_scale", 1.0,
                                          "fraction of the commanded speed achieved", 0.0, 1.0)
        self.command_timeout = declare_double(self, "command_timeout", 0.5,
                                              "stop when no command for this long (s of the robot's time: the "
                                              "clock's times time_scale)", 0.0)
        self.time_scale = declare_double(self, "time_scale", 1.0,
                                         "the robot moves this many times faster",
                                         rule=rule("kobuki", "time_scale"))
        self.battery = declare_double(self, "battery_v", 16.0, "battery voltage (V)", 0.0, 25.5)
        self.map_pose = bool(declare(self, "publish_map_pose", False, description="true: also "
                                     "publish the true pose as AMCL's amcl_pose and a motion "
                                     "capture's pose, both in map"))
        self.amcl_period = declare_double(
            self, "amcl_period", 2.0, "seconds between amcl_pose messages: AMCL updates its "
            "pose seldom (after some travel), unlike odometry and motion capture", 0.0)
        self.amcl_sent = float("-inf")
        try:
            boxes = self.declare_parameter("boxes", Parameter.Type.DOUBLE_ARRAY,
                                           ParameterDescriptor(description=BOXES)).value
            self.boxes = kobuki_model.boxes_from_flat(boxes or [])
        except (ValueError, InvalidParameterTypeException) as exc:
            raise ParameterError(str(exc)) from None
        if rate <= 0 or self.time_scale <= 0:
            raise ParameterError(f"rate_hz and time_scale must be > 0, got {rate} and "
                                 f"{self.time_scale}")
        self.checkpoint_file, saved = declare_checkpoint(self)
        self.odom_origin = GridFrame()      # the odom frame in map
        self.shift = (0.0, 0.0)             # of the map poses (a relocalisation)
        if saved:
            self.x, self.y, self.yaw = saved["pose"]
            self.odom_origin = GridFrame(*saved["odom_origin"])
            self.get_logger().info(f"resumed at ({self.x:.3f}, {self.y:.3f}) from "
                                   f"{self.checkpoint_file}")
        self.dt = 1.0 / rate
        self.ticks = 0
        self.saved_at = 0.0
        self._moved_since_save = False
        self.command = Command()
        self.command_time = None
        self.bumper: int | None = None
        self.cliffs: set[int] = set()
        self.dropped: set[int] = set()
        self.odom_pub = self.create_publisher(Odometry, "odom", 10)
        self.amcl_pub = self.create_publisher(PoseWithCovarianceStamped, "amcl_pose", 10)
        self.mocap_pub = self.create_publisher(PoseStamped, "pose", 10)
        self.sensor_pub = self.create_publisher(SensorState, "sensors/core", 10)
        self.bumper_pub = self.create_publisher(BumperEvent, "events/bumper", 100)
        self.cliff_pub = self.create_publisher(CliffEvent, "events/cliff", 100)
        self.wheel_pub = self.create_publisher(WheelDropEvent, "events/wheel_drop", 100)
        self.create_subscription(Twist, "commands/velocity", self.on_command, 10)
        self.create_subscription(String, "standin/trigger", self.on_trigger, 10)
        self.create_timer(self.dt, self.on_tick)

    def on_command(self, msg: Twist) -> None:
        self.command = Command(max(-KOBUKI_MAX_LINEAR, min(KOBUKI_MAX_LINEAR, msg.linear.x)),
                               max(-KOBUKI_MAX_ANGULAR, min(KOBUKI_MAX_ANGULAR, msg.angular.z)))
        self.command_time = self.get_clock().now()

    def on_trigger(self, msg: String) -> None:
        words = msg.data.split()
        try:
            self._trigger(words[0], words[1:])
        except (IndexError, KeyError, ValueError):
            self.get_logger().warning(f"unknown trigger {msg.data!r}")

    def _trigger(self, what: str, args: list[str]) -> None:
        if what in ("cliff", "floor"):
            sensor = CLIFFS[args[0]]
            (self.cliffs.add if what == "cliff" else self.cliffs.discard)(sensor)
            self.cliff_pub.publish(CliffEvent(sensor=sensor, state=int(what == "cliff")))
        elif what in ("drop", "raise"):
            wheel = WHEELS[args[0]]
            (self.dropped.add if what == "drop" else self.dropped.discard)(wheel)
            self.wheel_pub.publish(WheelDropEvent(wheel=wheel, state=int(what == "drop")))
        elif what == "battery":
            self.battery = float(args[0])
        elif what == "odom_reset":
            self.odom_origin = GridFrame(self.x, self.y, self.yaw)
            self._save()
        elif what == "jump":
            self.shift = (self.shift[0] + float(args[0]), self.shift[1] + float(args[1]))
        else:
            raise KeyError(what)
        self.get_logger().info(f"trigger: {' '.join([what, *args])}")

    def on_tick(self) -> None:
        now = self.get_clock().now()
        command = self.command
        age = (math.inf if self.command_time is None
               else (now - self.command_time).nanoseconds * 1e-9)
        if age * self.time_scale > self.command_timeout:
            command = Command()
        scale = 0.0 if self.dropped else self.speed_scale * self.time_scale
        command = Command(command.linear * scale, command.angular * scale)
        x, y, yaw = integrate_unicycle(self.x, self.y, self.yaw, command, self.dt)
        self._move(x, y, yaw)
        self.ticks += 1
        stamp = now.to_msg()
        self._publish_poses(stamp, command)
        if self.ticks % SENSOR_EVERY == 0:
            self.sensor_pub.publish(SensorState(
                header=self._header(stamp, "base_footprint"), battery=round(self.battery * 10),
                bumper=BUMPER_BITS.get(self.bumper, 0),
                cliff=sum(CLIFF_BITS[c] for c in self.cliffs),
                wheel_drop=sum(WHEEL_BITS[w] for w in self.dropped)))
        moving = command != Command()
        if self.checkpoint_file and (moving or self._moved_since_save) and \
                time.monotonic() - self.saved_at >= (SAVE_PERIOD_S if moving else 0.0):
            self._save()

    def _move(self, x: float, y: float, yaw: float) -> None:
        """Move to (x, y, yaw) unless that pushes into a box (the box does not give way: only
        the turn happens); bumper events as the contact starts and ends."""
        here, _, _ = kobuki_model.nearest_contact(self.x, self.y, self.boxes)
        there, _, _ = kobuki_model.nearest_contact(x, y, self.boxes)
        pressed = kobuki_model.pressed_bumper(x, y, yaw, self.boxes)
        if there < kobuki_model.RADIUS and there < here:
            x, y, there = self.x, self.y, here
        self._moved_since_save |= (x, y, yaw) != (self.x, self.y, self.yaw)
        self.x, self.y, self.yaw = x, y, yaw
        if pressed is not None and self.bumper is None:
            self.bumper = pressed
            self.bumper_pub.publish(BumperEvent(bumper=pressed, state=BumperEvent.PRESSED))
        elif pressed is None and self.bumper is not None and there > kobuki_model.RADIUS + 0.005:
            self.bumper_pub.publish(BumperEvent(bumper=self.bumper, state=BumperEvent.RELEASED))
            self.bumper = None

    @staticmethod
    def _header(stamp, frame: str):
        msg = Odometry().header
        msg.stamp, msg.frame_id = stamp, frame
        return msg

    def _publish_poses(self, stamp, command: Command) -> None:
        ox, oy, oyaw = self.odom_origin.to_grid(self.x, self.y, self.yaw)
        msg = Odometry(header=self._header(stamp, "odom"), child_frame_id="base_footprint")
        _set_pose(msg.pose.pose, ox, oy, oyaw)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = command.linear, command.angular
        self.odom_pub.publish(msg)
        if not self.map_pose:
            return
        mx, my = self.x + self.shift[0], self.y + self.shift[1]
        now = self.get_clock().now().nanoseconds * 1e-9
        if now - self.amcl_sent >= self.amcl_period:
            self.amcl_sent = now
            amcl = PoseWithCovarianceStamped(header=self._header(stamp, "map"))
            _set_pose(amcl.pose.pose, mx, my, self.yaw)
            self.amcl_pub.publish(amcl)
        mocap = PoseStamped(header=self._header(stamp, "map"))
        _set_pose(mocap.pose, mx, my, self.yaw)
        self.mocap_pub.publish(mocap)

    def _save(self) -> None:
        if self.checkpoint_file:
            o = self.odom_origin
            save_checkpoint(self.checkpoint_file, {"pose": [self.x, self.y, wrap_angle(self.yaw)],
                                                   "odom_origin": [o.x, o.y, o.yaw]})
        self.saved_at, self._moved_since_save = time.monotonic(), False


def _set_pose(pose, x: float, y: float, yaw: float) -> None:
    pose.position.x, pose.position.y = x, y
    pose.orientation.z, pose.orientation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def main(args=None):
    return run_node(KobukiStandinNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
