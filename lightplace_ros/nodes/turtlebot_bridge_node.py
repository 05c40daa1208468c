"""Turtlebot2 bridge: serves the simulator's motion interface on a real Kobuki base.

- action ``go_to_cell`` (lightplace_msgs/GoToCell), as the sim node: drive to the centre of a
  free grid cell with the rotate-then-drive controller of ``core.go_to_cell`` (tolerances, speed
  limits, per-goal timeout, stall detection), then publish ``robot_pose`` (CellPose, history)
  tagged with the goal's step, which is what the light-sensor ingestion waits for;
- in: ``odom`` (nav_msgs/Odometry); out: ``commands/velocity`` (geometry_msgs/Twist): the Kobuki
  ROS 2 driver's topics, remap them for another base;
- the grid in the odometry frame: world point p is at ``grid_origin + Rot(grid_yaw) p`` in
  ``odom_frame`` (put the robot at the grid origin, facing +x, when the driver starts and both
  are 0).
Failure outcomes (the goal is aborted, the robot stopped, the message says which): ``timeout``
(not there within ``goal_timeout``), ``blocked`` (no progress for ``stall_timeout``: a box, a
wall, stuck wheels), ``no odometry`` (none for ``odom_timeout``), a goal cell that is not free,
or a goal while another one runs. The planner then pauses the mission with that message.
A goal repeating a step already arrived at (a restarted planner re-sends its last goal)
succeeds at once. Cancel: a cancelled goal stops the robot (a zero Twist on the next control
tick) and ends canceled, its result naming the cell the robot stopped nearest to. Stopping the
node (SIGINT/SIGTERM) sends a zero Twist first.
"""
from __future__ import annotations

import math

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.action import ActionServer, CancelResponse
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future

from lightplace_msgs.action import GoToCell
from lightplace_msgs.msg import CellPose

from lightplace_ros import conversions
from lightplace_ros.core.field.go_to_cell import ControllerParams, GoToPointController, Outcome
from lightplace_ros.nodes._goals import RESULT_TIMEOUT_S
from lightplace_ros.nodes._spin import ParameterError, declare, run_node
from lightplace_ros.nodes.diagnostics import NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import declare_double, declare_mission_parameters
from lightplace_ros.nodes.qos import HISTORY


class TurtlebotBridgeNode(Node):
    def __init__(self, **node_options):
        super().__init__("lightplace_turtlebot_bridge", **node_options)
        settings, scenario = declare_mission_parameters(self)
        self.world = scenario.world
        self.start_cell = scenario.start_cell
        self.origin = (float(declare(self, "grid_origin_x", 0.0)),
                       float(declare(self, "grid_origin_y", 0.0)))
        self.grid_yaw = float(declare(self, "grid_yaw", 0.0))
        self.odom_frame = declare(self, "odom_frame", "odom")
        defaults = ControllerParams()
        values = {}
        for name, description in (
                ("position_tolerance", "arrived within this distance of the cell centre (m)"),
                ("heading_tolerance", "rotate in place above this heading error (rad)"),
                ("drive_heading_limit", "while driving, stop and rotate above this (rad)"),
                ("max_linear", "linear speed limit (m/s)"), ("max_angular", "turn rate limit (rad/s)"),
                ("min_angular", "slowest in-place turn rate (rad/s)"),
                ("k_linear", "distance gain (1/s)"), ("k_angular", "heading gain (1/s)"),
                ("stall_timeout", "no progress for this long -> blocked (s)"),
                ("stall_distance", "distance decrease that counts as progress (m)"),
                ("stall_angle", "heading-error decrease that counts as progress (rad)")):
            values[name] = declare_double(self, name, getattr(defaults, name), description)
        values["timeout"] = declare_double(self, "goal_timeout", defaults.timeout,
                                           "a goal not reached within this long fails (s)")
        try:
            self.params = ControllerParams(**values).validate()
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        rate = declare_double(self, "control_rate_hz", 20.0, "control loop rate (Hz)")
        self.odom_timeout = declare_double(self, "odom_timeout", 1.0,
                                           "odometry older than this is stale (s)")
        if rate <= 0 or self.odom_timeout <= 0:
            raise ParameterError("control_rate_hz and odom_timeout must be > 0")
        self.odom: Odometry | None = None
        self.odom_time = None
        self.cell: int | None = None
        self.arrived: dict[int, int] = {}     # step -> the cell its goal arrived at
        self.controller: GoToPointController | None = None
        self.goal_handle = None
        self.done: Future | None = None
        self.cmd_pub = self.create_publisher(Twist, "commands/velocity", 10)
        self.pose_pub = self.create_publisher(CellPose, "robot_pose", HISTORY)
        self.create_subscription(Odometry, "odom", self.on_odom, 10)
        self._action = ActionServer(self, GoToCell, "go_to_cell", self.on_goal,
                                    cancel_callback=self.on_cancel, result_timeout=RESULT_TIMEOUT_S)
        self.create_timer(1.0 / rate, self.on_control)
        self.refused = {"goal": 0}    # goals aborted before the robot moved
        self.diagnostics = NodeDiagnostics(self, lambda: {"step": max(self.arrived, default=0)},
                                           self.refused)
        self.get_logger().info(f"bridge for level {scenario.level.name}: grid origin {self.origin} "
                               f"yaw {self.grid_yaw} in '{self.odom_frame}'; mission starts at "
                               f"cell {self.start_cell}")

    # --- frames ---------------------------------------------------------------------------
    def to_odom(self, x: float, y: float) -> tuple[float, float]:
        c, s = math.cos(self.grid_yaw), math.sin(self.grid_yaw)
        return self.origin[0] + c * x - s * y, self.origin[1] + s * x + c * y

    def to_world(self, x: float, y: float) -> tuple[float, float]:
        c, s = math.cos(self.grid_yaw), math.sin(self.grid_yaw)
        dx, dy = x - self.origin[0], y - self.origin[1]
        return c * dx + s * dy, -s * dx + c * dy

    def _pose(self) -> tuple[float, float, float]:
        p = self.odom.pose.pose
        yaw = 2.0 * math.atan2(p.orientation.z, p.orientation.w)
        return p.position.x, p.position.y, yaw

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- odometry -------------------------------------------------------------------------
    def on_odom(self, msg: Odometry) -> None:
        if self.odom_frame and msg.header.frame_id and msg.header.frame_id != self.odom_frame:
            self.get_logger().warning(f"odometry in frame '{msg.header.frame_id}', expected "
                                      f"'{self.odom_frame}'", throttle_duration_sec=10.0)
        first = self.odom is None
        self.odom, self.odom_time = msg, self._now()
        if first:
            x, y, _ = self._pose()
            self.cell = self.world.nearest_cell(self.to_world(x, y))
            if self.cell != self.start_cell:
                sx, sy = self.to_odom(*self.world.cell_centres[self.start_cell])
                self.get_logger().warning(
                    f"robot is at cell {self.cell}, the mission starts at cell {self.start_cell} "
                    f"(x={sx:.2f}, y={sy:.2f} in '{self.odom_frame}'); it drives there with the "
                    f"first goal")
            self.pose_pub.publish(conversions.cell_pose_to_msg(
                self.world, self.cell, 0, self.get_clock().now().to_msg()))

    def _odom_stale(self) -> bool:
        return self.odom is None or self._now() - self.odom_time > self.odom_timeout

    # --- goals ----------------------------------------------------------------------------
    @staticmethod
    def on_cancel(_goal_handle) -> CancelResponse:
        return CancelResponse.ACCEPT     # on_control stops the robot and ends the goal

    async def on_goal(self, goal_handle):
        goal = goal_handle.request
        result = GoToCell.Result(cell=-1 if self.cell is None else self.cell)
        reason = None
        if self.arrived.get(goal.step) == goal.cell:
            # a restarted planner repeating a goal it sent before dying: already there
            result.success, result.cell = True, goal.cell
            result.message = f"step {goal.step} already done"
            goal_handle.succeed()
            return result
        if self._odom_stale():
            reason = f"no odometry on '{self.resolve_topic_name('odom')}'"
        elif not 0 <= goal.cell < self.world.n_cells or not self.world.free_mask[goal.cell]:
            reason = f"cell {goal.cell} is not a free cell of the grid"
        elif self.controller is not None:
            reason = "another goal is still running"
        if reason is not None:
            result.message = reason
            self.get_logger().error(f"goal of step {goal.step} aborted: {reason}")
            self.refused["goal"] += 1
            goal_handle.abort()
            return result
        gx, gy = self.to_odom(*self.world.cell_centres[goal.cell])
        self.controller = GoToPointController(gx, gy, self._now(), self.params)
        self.goal_handle, self.done = goal_handle, Future()
        message = await self.done
        controller, self.controller, self.goal_handle = self.controller, None, None
        x, y, _ = self._pose()
        if controller.outcome is Outcome.ARRIVED:
            self.cell = self.arrived[goal.step] = int(goal.cell)
            self.pose_pub.publish(conversions.cell_pose_to_msg(
                self.world, self.cell, goal.step, self.get_clock().now().to_msg()))
            result.success, result.cell, result.message = True, self.cell, message
            goal_handle.succeed()
            return result
        self.cell = self.world.nearest_cell(self.to_world(x, y))
        result.cell, result.message = self.cell, message
        if goal_handle.is_cancel_requested:
            self.get_logger().info(f"goal of step {goal.step} (cell {goal.cell}) {message}")
            goal_handle.canceled()
            return result
        self.get_logger().error(f"goal of step {goal.step} (cell {goal.cell}) failed: {message}")
        goal_handle.abort()
        return result

    def on_shutdown(self) -> list:
        """Asked to stop (run_node): a zero Twist, so the base does not keep the last command;
        it is waited for (up to 0.5 s) because the process ends right after."""
        self.cmd_pub.publish(Twist())
        self.cmd_pub.wait_for_all_acked(Duration(seconds=0.5))
        return []

    def on_control(self) -> None:
        controller = self.controller
        if controller is None or self.done is None or self.done.done():
            return
        if self.goal_handle.is_cancel_requested:
            self.cmd_pub.publish(Twist())
            self.done.set_result("canceled: robot stopped")
            return
        if self._odom_stale():
            self.cmd_pub.publish(Twist())
            controller.outcome = Outcome.BLOCKED
            self.done.set_result(f"no odometry for {self.odom_timeout:g} s: stopped")
            return
        x, y, yaw = self._pose()
        now = self._now()
        command, outcome = controller.update(x, y, yaw, now)
        twist = Twist()
        twist.linear.x, twist.angular.z = command.linear, command.angular
        self.cmd_pub.publish(twist)
        if outcome is Outcome.RUNNING:
            self.goal_handle.publish_feedback(GoToCell.Feedback(distance_remaining=controller.distance))
        else:
            self.done.set_result(controller.describe(now))


def main(args=None):
    return run_node(TurtlebotBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
