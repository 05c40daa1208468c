"""Simulated environment node: stands in for the robot, its light sensor and the light sources.

Serves the same interfaces a real robot does:
- action ``go_to_cell`` (lightplace_msgs/GoToCell): the robot "drives" to a neighbouring cell
  instantly, then publishes its pose (``robot_pose``, latched) and one raw reading
  (``light_sensor/raw``, sensor_msgs/Illuminance) stamped like the pose; a cancel is accepted
  only for a goal that has not run yet (it is instant) and ends it canceled; a goal repeating
  a step already done (a restarted planner re-sends its last goal) succeeds without moving;
- action ``apply_configuration`` (lightplace_msgs/ApplyConfiguration): lights move instantly;
  a configuration with a light inside an obstacle (or otherwise invalid) is refused: the goal
  is aborted with a clear message in its result.
The physics is ``core.mission.SimulatedEnvironment``: the same code the in-process mission runs.
"""
from __future__ import annotations

from rclpy.action import ActionServer, CancelResponse
from rclpy.node import Node
from sensor_msgs.msg import Illuminance

from lightplace_msgs.action import ApplyConfiguration, GoToCell
from lightplace_msgs.msg import CellPose
from nav_msgs.msg import OccupancyGrid

from lightplace_ros import conversions
from lightplace_ros.nodes.qos import HISTORY, LATCHED
from lightplace_ros.core.mission import SimulatedEnvironment
from lightplace_ros.graph import STEP_DONE
from lightplace_ros.nodes._spin import run_node
from lightplace_ros.nodes.diagnostics import NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import declare_mission_parameters



class SimNode(Node):
    def __init__(self):
        super().__init__("lightplace_sim")
        settings, scenario = declare_mission_parameters(self)
        self.world = scenario.world
        self.env = SimulatedEnvironment(scenario, settings.sensor_noise_std, settings.rng("sensor"))
        self.cell = scenario.start_cell
        self.visited = {0: self.cell}   # step -> the cell its goal reached
        self.config_id = -1             # of the configuration applied last
        self.refused = {"goal": 0, "configuration": 0}   # requests aborted
        self.diagnostics = NodeDiagnostics(self, lambda: {
            "step": max(self.visited), "config_id": self.config_id}, self.refused)
        self.pose_pub = self.create_publisher(CellPose, "robot_pose", HISTORY)
        self.raw_pub = self.create_publisher(Illuminance, "light_sensor/raw", 10)
        self.true_map_pub = self.create_publisher(OccupancyGrid, "sim/true_map", LATCHED)
        self.desired_pub = self.create_publisher(OccupancyGrid, "desired_map", LATCHED)
        self._apply_action = ActionServer(self, ApplyConfiguration, "apply_configuration",
                                          self.on_apply)
        self._action = ActionServer(self, GoToCell, "go_to_cell", self.on_goal,
                                    cancel_callback=self.on_cancel)
        self._scale = float(scenario.desired.max()) * 1.5
        self.desired_pub.publish(conversions.grid_to_msg(self.world, scenario.desired, self._scale,
                                                         self.get_clock().now().to_msg()))
        self.pose_pub.publish(conversions.cell_pose_to_msg(self.world, self.cell, 0,
                                                           self.get_clock().now().to_msg()))
        self.get_logger().info(f"simulating level {scenario.level.name}, env {settings.env_seed}, "
                               f"seed {settings.seed}; robot at cell {self.cell}")

    def on_apply(self, goal_handle):
        requested = goal_handle.request.configuration
        result = ApplyConfiguration.Result()
        try:  # building the configuration validates it too (NaN, length mismatch)
            configuration = conversions.configuration_from_msg(requested)
            self.env.apply_configuration(configuration)
        except ValueError as exc:
            result.message = f"configuration {requested.config_id} refused: {exc}"
            self.get_logger().warning(result.message)
            self.refused["configuration"] += 1
            goal_handle.abort()
            return result
        result.accepted, result.message, result.applied = True, "applied", requested
        self.config_id = requested.config_id
        self.true_map_pub.publish(conversions.grid_to_msg(self.world, self.env.true_total, self._scale,
                                                          self.get_clock().now().to_msg()))
        goal_handle.succeed()
        return result

    @staticmethod
    def on_cancel(_goal_handle) -> CancelResponse:
        """rclpy offers only goals that have not finished; a goal runs in one callback, so an
        offered goal has not started yet: accept, and ``on_goal`` ends it canceled."""
        return CancelResponse.ACCEPT

    def on_goal(self, goal_handle):
        goal = goal_handle.request
        result = GoToCell.Result(cell=self.cell)
        if goal_handle.is_cancel_requested:
            result.message = "canceled before it ran"
            self.get_logger().info(f"goal for step {goal.step} {result.message}")
            goal_handle.canceled()
            return result
        if goal.step in self.visited and self.visited[goal.step] == goal.cell:
            # a restarted planner repeating a goal it sent before dying: no second move or reading
            result.success, result.cell = True, goal.cell
            result.message = f"step {goal.step} already done"
            goal_handle.succeed()
            return result
        if self.env.true_total is None:
            result.message = "no light configuration applied yet"
        elif goal.step in self.visited:
            result.message = f"step {goal.step} already went to cell {self.visited[goal.step]}"
        elif goal.cell not in self.world.move_graph[self.cell]:
            result.message = f"cell {goal.cell} is not one move from cell {self.cell}"
        else:
            self.cell = self.visited[goal.step] = int(goal.cell)
            stamp = self.get_clock().now().to_msg()
            self.pose_pub.publish(conversions.cell_pose_to_msg(self.world, self.cell, goal.step, stamp))
            reading = Illuminance(header=conversions.header(stamp),
                                  illuminance=self.env.measure(self.cell), variance=0.0)
            self.raw_pub.publish(reading)
            result.success, result.cell, result.message = True, self.cell, "arrived"
            # one line per step: ``lightplace graph`` draws its progress bar from these
            self.get_logger().info(f"{STEP_DONE} {goal.step} at cell {self.cell}")
            goal_handle.succeed()
            return result
        self.get_logger().warning(f"goal for step {goal.step} aborted: {result.message}")
        self.refused["goal"] += 1
        goal_handle.abort()
        return result


def main(args=None):
    return run_node(SimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
