"""Planner node: POMCPOW informative path planning (or a baseline planner) over the grid moves.

After the ``step_report`` of step t it takes the belief of (t, reported configuration), plans
again when the queue of planned cells is empty or the lights were re-configured (the
``core.mission.Navigator`` rule, shared with the in-process mission), and sends the next cell
as a ``go_to_cell`` action goal for step t+1. Publishes the plan (``plan``, and ``planned_path``
as nav_msgs/Path) and the route so far (``path``).
"""
from __future__ import annotations

from nav_msgs.msg import Path
from rclpy.action import ActionClient
from rclpy.node import Node

from lightplace_msgs.action import GoToCell
from lightplace_msgs.msg import BeliefState, CellPose, Plan, StepReport

from lightplace_ros import conversions
from lightplace_ros.nodes.qos import BELIEF, HISTORY, LATCHED
from lightplace_ros.core.mission import Navigator
from lightplace_ros.nodes._spin import run_node
from lightplace_ros.nodes.mission_parameters import declare_mission_parameters



class PlannerNode(Node):
    def __init__(self):
        super().__init__("lightplace_planner")
        settings, scenario = declare_mission_parameters(self)
        self.world = scenario.world
        self.steps = settings.steps
        self.navigator = Navigator(scenario, settings, settings.rng("planner"))
        self.cell = scenario.start_cell
        self.route = conversions.path_to_msg(self.world, [self.cell])   # poses of steps 0, 1, ...
        self.beliefs: dict[tuple[int, int], BeliefState] = {}
        self.reports: dict[int, StepReport] = {}
        self.next_step = 0          # the step whose report we wait for
        self.plan_pub = self.create_publisher(Plan, "plan", LATCHED)
        self.planned_path_pub = self.create_publisher(Path, "planned_path", LATCHED)
        self.route_pub = self.create_publisher(Path, "path", LATCHED)
        self.goal_client = ActionClient(self, GoToCell, "go_to_cell")
        self.create_subscription(BeliefState, "belief", self.on_belief, BELIEF)
        self.create_subscription(StepReport, "step_report", self.on_report, HISTORY)
        self.create_subscription(CellPose, "robot_pose", self.on_pose, LATCHED)

    def on_belief(self, msg: BeliefState) -> None:
        conversions.check_belief_grid(self.world, msg)
        if msg.step >= self.next_step:
            self.beliefs[(msg.step, msg.config_id)] = msg
            self._advance()

    def on_report(self, msg: StepReport) -> None:
        if msg.step >= self.next_step:
            self.reports[msg.step] = msg
            self._advance()

    def on_pose(self, msg: CellPose) -> None:
        if msg.step == len(self.route.poses):
            self.route_pub.publish(conversions.extend_path(self.world, self.route, [msg.cell]))

    def _advance(self) -> None:
        report = self.reports.get(self.next_step)
        if report is None:
            return
        belief = self.beliefs.get((report.step, report.config_id))
        if belief is None:
            return
        step = self.next_step
        self.next_step += 1
        self.beliefs = {k: v for k, v in self.beliefs.items() if k[0] >= self.next_step}
        self.reports.pop(step)
        if step >= self.steps:
            self.get_logger().info(f"mission complete: route of {len(self.route.poses)} cells")
            return
        replanned = report.reconfigured or not self.navigator.queue
        self.navigator.update(self.cell, conversions.snapshot_from_msg(belief), report.reconfigured)
        start, plan = self.cell, list(self.navigator.queue)
        self.cell = self.navigator.next_cell()
        self._send_goal(step + 1, self.cell)   # first: the plan messages are for viewers only
        if replanned:
            stamp = self.get_clock().now().to_msg()
            self.plan_pub.publish(conversions.plan_to_msg(step, plan, stamp))
            self.planned_path_pub.publish(conversions.path_to_msg(self.world, [start, *plan], stamp))

    def _send_goal(self, step: int, cell: int) -> None:
        if not self.goal_client.wait_for_server(timeout_sec=10.0):
            self.get_logger().error("go_to_cell action server not available; mission paused")
            return
        future = self.goal_client.send_goal_async(GoToCell.Goal(step=step, cell=int(cell)))
        future.add_done_callback(lambda f: self._on_goal_accepted(f, step))

    def _on_goal_accepted(self, future, step: int) -> None:
        handle = future.result()
        if not handle.accepted:
            self.get_logger().error(f"goal of step {step} rejected; mission paused")
            return
        handle.get_result_async().add_done_callback(lambda f: self._on_goal_done(f, step))

    def _on_goal_done(self, future, step: int) -> None:
        result = future.result().result
        if not result.success:
            self.get_logger().error(f"goal of step {step} failed: {result.message}; mission paused")


def main(args=None):
    return run_node(PlannerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
