"""Simulated environment node: stands in for the robot, its light sensor and the light sources.

Serves the same interfaces a real robot does:
- action ``go_to_cell`` (lightplace_msgs/GoToCell): the robot "drives" to a neighbouring cell
  instantly, then publishes its pose (``robot_pose``, latched; ``robot/pose``, a
  geometry_msgs/PoseStamped in the grid frame, for viewers) and one raw reading
  (``light_sensor/raw``, sensor_msgs/Illuminance) stamped like the pose; a cancel is accepted
  only for a goal that has not run yet (it is instant) and ends it canceled; a goal repeating
  a step already done (a restarted planner re-sends its last goal) succeeds without moving;
- action ``apply_configuration`` (lightplace_msgs/ApplyConfiguration): lights move instantly;
  a configuration with a light inside an obstacle (or otherwise invalid) is refused: the goal
  is aborted with a clear message in its result.
The physics is ``core.mission.SimulatedEnvironment``: the same code the in-process mission runs.

Like a streaming sensor, the reading of the current stop is published again every
``reading_resend_period`` seconds until its measurement appears on ``measurement``: a light
sensor node restarted while the reading was on its way still gets it (the period is longer than
the light sensor's ``pose_timeout``, so a repeat never pairs with the next step's pose).

Restart: with ``checkpoint_file`` set, the node saves its state before each pose and reading
goes out and after each configuration (``SimulatedEnvironment.state()``, the cells of every
step with their pose stamps, the current reading) together with the run's identity, the stamp
of step 0's report. A restarted sim with a file holds every goal until the replayed
``step_report`` history names the run: the same run -> it publishes its pose history again
(transient-local history dies with a process) and continues, bit for bit; another run, or a
request for configuration 0 at step 0 (a new mission) -> the file is ignored.
"""
from __future__ import annotations

import time

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import Illuminance

from lightplace_msgs.action import ApplyConfiguration, GoToCell
from lightplace_msgs.msg import CellPose, LightConfiguration, Measurement, StepReport
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid

from lightplace_ros import conversions
from lightplace_ros.core.checkpoint import save_checkpoint
from lightplace_ros.core.light.simulated_environment import SimulatedEnvironment
from lightplace_ros.nodes._spin import events_executor, run_node
from lightplace_ros.nodes.diagnostics import NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import (declare_checkpoint, declare_double,
                                                     declare_mission_parameters)
from lightplace_ros.nodes._goals import RESULT_TIMEOUT_S
from lightplace_ros.nodes.qos import HISTORY, LATCHED, READINGS
from lightplace_ros.nodes.trace import StepTrace


#: seconds a sim with a checkpoint file waits to learn its run before saying so in the log
WAIT_WARNING_S = 10.0


class SimNode(Node):
    def __init__(self, **node_options):
        super().__init__("lightplace_sim", **node_options)
        settings, scenario = declare_mission_parameters(self)
        self.trace = StepTrace(self)
        self.world = scenario.world
        self.env = SimulatedEnvironment(scenario, settings.sensor_noise_std, settings.rng("sensor"))
        self.cell = scenario.start_cell
        self.poses = [self._pose_msg(self.cell, 0)]   # the pose of step 0, 1, ... so far
        # the same as checkpoint text, kept as they come: serialising every pose again at each
        # save made a step's checkpoint grow with the mission (~2 ms at step 100)
        self.pose_texts = [conversions.message_to_text(self.poses[0])]
        self.reading: Illuminance | None = None      # of the current stop
        self.reading_sent = 0.0                      # when it was last published (monotonic)
        self.measured_step = 0
        self.resend_period = declare_double(
            self, "reading_resend_period", 2.0, "publish the current stop's reading again this "
            "often until it is measured (s); longer than the light sensor's pose_timeout", 0.1)
        self.checkpoint_file, saved = declare_checkpoint(self)
        self.run_start: list[int] | None = None     # stamp of step 0's report: which run this is
        self.ready = Future()     # done once the sim knows its state (at once without a file)
        self.config_id = -1             # of the configuration applied last
        self.refused = {"goal": 0, "configuration": 0}   # requests aborted
        self.diagnostics = NodeDiagnostics(self, lambda: {
            "step": len(self.poses) - 1, "config_id": self.config_id}, self.refused)
        self.pose_pub = self.create_publisher(CellPose, "robot_pose", HISTORY)
        self.raw_pub = self.create_publisher(Illuminance, "light_sensor/raw", READINGS)
        self.true_map_pub = self.create_publisher(OccupancyGrid, "sim/true_map", LATCHED)
        self.desired_pub = self.create_publisher(OccupancyGrid, "desired_map", LATCHED)
        self.live_pose_pub = self.create_publisher(PoseStamped, "robot/pose", LATCHED)
        self._apply_action = ActionServer(self, ApplyConfiguration, "apply_configuration",
                                          self.on_apply, goal_callback=self.on_apply_request,
                                          result_timeout=RESULT_TIMEOUT_S)
        self._action = ActionServer(self, GoToCell, "go_to_cell", self.on_goal,
                                    goal_callback=self.on_goal_request,
                                    cancel_callback=self.on_cancel, result_timeout=RESULT_TIMEOUT_S)
        self._scale = conversions.light_scale(scenario.desired)
        self.desired_pub.publish(conversions.grid_to_msg(self.world, scenario.desired, self._scale,
                                                         self.get_clock().now().to_msg()))
        self.create_subscription(StepReport, "step_report", lambda m: self.on_report(m, saved),
                                 HISTORY)
        self.create_subscription(Measurement, "measurement", self.on_measurement, HISTORY)
        self.create_timer(0.1, self._resend_reading)
        self.create_subscription(LightConfiguration, "light_configuration", self.on_configuration,
                                 HISTORY)
        if saved is None:
            self._begin()
        else:
            self._waiting = self.create_timer(WAIT_WARNING_S, self._warn_still_waiting)
        self.get_logger().info(f"simulating level {scenario.level.name}, env {settings.env_seed}, "
                               f"seed {settings.seed}; robot at cell {self.cell}")

    # --- start and restart ------------------------------------------------------------------
    def _pose_msg(self, cell: int, step: int) -> CellPose:
        return conversions.cell_pose_to_msg(self.world, cell, step, self.get_clock().now().to_msg())

    def _begin(self, saved: dict | None = None) -> None:
        """Publish the pose history (a new mission's step-0 pose, or the saved run's poses)
        and start answering goals."""
        if saved is not None:
            self.env.restore(saved["environment"])
            self.run_start = saved["run"]
            self.pose_texts = list(saved["poses"])
            self.poses = [conversions.message_from_text(t, CellPose) for t in self.pose_texts]
            self.cell = self.poses[-1].cell
            self.reading = (None if saved["reading"] is None
                            else conversions.message_from_text(saved["reading"], Illuminance))
            self.get_logger().info(f"resuming at step {self.poses[-1].step} (cell {self.cell}) "
                                   f"from {self.checkpoint_file}")
        for pose in self.poses:
            self.pose_pub.publish(pose)
        self._publish_live_pose(self.poses[-1])
        self.ready.set_result(True)

    def _warn_still_waiting(self) -> None:
        self.destroy_timer(self._waiting)
        if not self.ready.done():
            self.get_logger().warning(
                f"{self.checkpoint_file}: waiting for the placer's step-0 report or a new "
                "mission's first configuration to tell whether it is this run's; a placer with a "
                "checkpoint file waits for this node's step-0 pose, so if both checkpoints are "
                "from an earlier mission, delete their .a and .b files to start a new one")

    def on_report(self, msg: StepReport, saved: dict | None) -> None:
        if msg.step != 0 or self.run_start is not None:
            return
        stamp = [msg.header.stamp.sec, msg.header.stamp.nanosec]
        if self.ready.done():
            self.run_start = stamp    # this run's name, for the checkpoint
            self._save()
        elif saved.get("run") == stamp:
            self._begin(saved)
        else:
            self.get_logger().warning(f"{self.checkpoint_file} is from another run; ignored")
            self._begin()

    async def on_apply_request(self, goal) -> GoalResponse:
        """Hold requests until the sim knows its state; configuration 0 of step 0 means a new
        mission (a saved file is then from another run)."""
        requested = goal.configuration
        if not self.ready.done() and (requested.config_id, requested.step) == (0, 0):
            self.get_logger().warning(f"a new mission: {self.checkpoint_file} ignored")
            self._begin()
        await self.ready
        return GoalResponse.ACCEPT

    async def on_goal_request(self, _goal) -> GoalResponse:
        await self.ready
        return GoalResponse.ACCEPT

    def _save(self) -> None:
        if not self.checkpoint_file:
            return
        save_checkpoint(self.checkpoint_file, {
            "run": self.run_start, "environment": self.env.state(),
            "poses": self.pose_texts,
            "reading": None if self.reading is None else conversions.message_to_text(self.reading)})

    def _publish_live_pose(self, pose: CellPose) -> None:
        x, y = self.world.cell_centres[pose.cell]
        self.live_pose_pub.publish(conversions.pose_stamped_to_msg(x, y, 0.0, pose.header.stamp))

    # --- the current stop's reading -----------------------------------------------------------
    def on_measurement(self, msg: Measurement) -> None:
        self.measured_step = max(self.measured_step, msg.step)

    def _resend_reading(self) -> None:
        if self.reading is None or len(self.poses) - 1 <= self.measured_step:
            return
        if time.monotonic() - self.reading_sent >= self.resend_period:
            self._publish_reading()

    def _publish_reading(self) -> None:
        self.reading_sent = time.monotonic()
        self.raw_pub.publish(self.reading)

    # --- goals --------------------------------------------------------------------------------
    def on_apply(self, goal_handle):
        requested = goal_handle.request.configuration
        self.trace("apply received", requested.step)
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
        self._save()
        self.trace("applied", requested.step)
        goal_handle.succeed()
        return result

    def on_configuration(self, msg: LightConfiguration) -> None:
        """The placer announces the applied configuration: compute its true light (~8 ms at
        13x13) and publish the map now, while the belief re-configures and the planner plans,
        not before the answer to the request (the next goal needs the light only after them;
        without this message the goal computes it)."""
        if msg.config_id == self.config_id and self.env.configuration is not None:
            self.true_map_pub.publish(conversions.grid_to_msg(
                self.world, self.env.true_total, self._scale, self.get_clock().now().to_msg()))

    @staticmethod
    def on_cancel(_goal_handle) -> CancelResponse:
        """rclpy offers only goals that have not finished; a goal runs in one callback, so an
        offered goal has not started yet: accept, and ``on_goal`` ends it canceled."""
        return CancelResponse.ACCEPT

    def on_goal(self, goal_handle):
        goal = goal_handle.request
        self.trace("goal received", goal.step)
        result = GoToCell.Result(cell=self.cell)
        if goal_handle.is_cancel_requested:
            result.message, result.reason = "canceled before it ran", result.CANCELED
            self.get_logger().info(f"goal for step {goal.step} {result.message}")
            goal_handle.canceled()
            return result
        visited = self.poses[goal.step].cell if goal.step < len(self.poses) else None
        if visited == goal.cell:
            # a restarted planner repeating a goal it sent before dying: no second move or reading
            result.success, result.cell = True, goal.cell
            result.message, result.reason = f"step {goal.step} already done", result.REACHED
            goal_handle.succeed()
            return result
        if self.env.true_total is None:
            result.message = "no light configuration applied yet"
        elif visited is not None:
            result.message = f"step {goal.step} already went to cell {visited}"
        elif goal.step != len(self.poses):
            result.message = f"step {goal.step} is not the next step ({len(self.poses)})"
        elif goal.cell not in self.world.move_graph[self.cell]:
            result.message = f"cell {goal.cell} is not one move from cell {self.cell}"
        else:
            self.cell = int(goal.cell)
            pose = self._pose_msg(self.cell, goal.step)
            self.poses.append(pose)
            self.pose_texts.append(conversions.message_to_text(pose))
            self.reading = Illuminance(header=conversions.header(pose.header.stamp),
                                       illuminance=self.env.measure(self.cell), variance=0.0)
            self._save()   # before anything goes out: a restart publishes it again
            self.pose_pub.publish(pose)
            self._publish_reading()
            self.trace("reading published", goal.step)
            self._publish_live_pose(pose)
            result.success, result.cell, result.message = True, self.cell, "arrived"
            result.reason = result.REACHED
            goal_handle.succeed()
            return result
        result.reason = result.REJECTED   # not a goal the simulator can take now
        self.get_logger().warning(f"goal for step {goal.step} aborted: {result.message}")
        self.refused["goal"] += 1
        goal_handle.abort()
        return result


def main(args=None):
    return run_node(SimNode, args, executor_factory=events_executor)


if __name__ == "__main__":
    raise SystemExit(main())
