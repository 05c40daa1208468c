"""Planner node: POMCPOW informative path planning (or a baseline planner) over the grid moves.

After the ``step_report`` of step t it takes the belief of (t, reported configuration), plans
again when the queue of planned cells is empty or the lights were re-configured (the
``core.mission.Navigator`` rule, shared with the in-process mission), and sends the next cell
as a ``go_to_cell`` action goal for step t+1. Publishes the plan (``plan``, and ``planned_path``
as nav_msgs/Path) and the route so far (``path``).

Restart: with ``checkpoint_file`` set, each decision is saved there (step, goal cell,
``Navigator.state()`` and the stamp of step 0's report, which tells one run from another)
before its goal goes out. A restarted planner with the same file adopts the
saved decision once the replayed history shows the same run reached that step, and re-sends its
goal (the motion servers answer a repeated step without moving): the mission continues with the
same decisions, bit for bit. Earlier steps it can re-decide from the replayed history come out
the same too, as they start from the same seed. A file of another run is ignored.
"""
from __future__ import annotations

from nav_msgs.msg import Path
from rclpy.action import ActionClient
from rclpy.node import Node

from lightplace_msgs.action import GoToCell
from lightplace_msgs.msg import BeliefState, CellPose, Plan, StepReport

from lightplace_ros import conversions
from lightplace_ros.nodes.qos import BELIEF, HISTORY, LATCHED
from lightplace_ros.core.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from lightplace_ros.core.mission import Navigator
from lightplace_ros.nodes._spin import ParameterError, declare, run_node
from lightplace_ros.nodes.diagnostics import NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import declare_mission_parameters



class PlannerNode(Node):
    def __init__(self):
        super().__init__("lightplace_planner")
        settings, scenario = declare_mission_parameters(self)
        self.world = scenario.world
        self.steps = settings.steps
        self.navigator = Navigator(scenario, settings, settings.rng("planner"))
        self.cell = scenario.start_cell
        self.route = conversions.path_to_msg(self.world, [self.cell],   # poses of steps 0, 1, ...
                                             self.get_clock().now().to_msg())
        self.beliefs: dict[tuple[int, int], BeliefState] = {}
        self.reports: dict[int, StepReport] = {}
        self.next_step = 0          # the step whose report we wait for
        self.checkpoint_file = declare(self, "checkpoint_file", "")
        self.resume = self._saved_decision()
        self.run_start: list[int] | None = None   # stamp of step 0's report: which run this is
        self.plan_pub = self.create_publisher(Plan, "plan", LATCHED)
        self.planned_path_pub = self.create_publisher(Path, "planned_path", LATCHED)
        self.route_pub = self.create_publisher(Path, "path", LATCHED)
        self.goal_client = ActionClient(self, GoToCell, "go_to_cell")
        self.open_goal = None       # handle of the accepted goal not finished yet
        self.create_subscription(BeliefState, "belief", self.on_belief, BELIEF)
        self.create_subscription(StepReport, "step_report", self.on_report, HISTORY)
        self.create_subscription(CellPose, "robot_pose", self.on_pose, HISTORY)
        self.config_id = -1         # of the last step report planned on
        self.diagnostics = NodeDiagnostics(self, lambda: {
            "step": self.next_step - 1, "config_id": self.config_id})

    def on_belief(self, msg: BeliefState) -> None:
        conversions.check_belief_grid(self.world, msg)
        if msg.step >= self.next_step:
            self.beliefs[(msg.step, msg.config_id)] = msg
            self._advance()

    def on_report(self, msg: StepReport) -> None:
        if msg.step == 0:
            self.run_start = [msg.header.stamp.sec, msg.header.stamp.nanosec]
        if msg.step >= self.next_step:
            self.reports[msg.step] = msg
            self._advance()

    def _saved_decision(self) -> dict | None:
        """The decision a previous process saved, if any (its run is checked in _advance)."""
        if not self.checkpoint_file:
            return None
        try:
            return load_checkpoint(self.checkpoint_file)
        except CheckpointError as exc:
            raise ParameterError(f"parameter 'checkpoint_file': {exc}") from None

    def on_pose(self, msg: CellPose) -> None:
        if msg.step == len(self.route.poses):
            self.route_pub.publish(conversions.extend_path(self.world, self.route, [msg.cell],
                                                           msg.header.stamp))

    def _advance(self) -> None:
        if self.resume is not None and self.run_start is not None:
            if self.resume.get("run_start") != self.run_start:
                self.get_logger().warning(f"{self.checkpoint_file} is from another run; ignored")
                self.resume = None
            elif self.resume["step"] in self.reports:
                self._resume()
        report = self.reports.get(self.next_step)
        if report is None:
            return
        belief = self.beliefs.get((report.step, report.config_id))
        if belief is None:
            return
        step = self.next_step
        self.config_id = report.config_id
        self._pass(step)
        if step >= self.steps:
            self.get_logger().info(f"mission complete: route of {len(self.route.poses)} cells")
            return
        replanned = report.reconfigured or not self.navigator.queue
        self.navigator.update(self.cell, conversions.snapshot_from_msg(belief), report.reconfigured)
        start, plan = self.cell, list(self.navigator.queue)
        self.cell = self.navigator.next_cell()
        if self.checkpoint_file:
            save_checkpoint(self.checkpoint_file, {
                "run_start": self.run_start, "step": step, "cell": int(self.cell),
                "navigator": self.navigator.state()})
        self._send_goal(step + 1, self.cell)   # first: the plan messages are for viewers only
        if replanned:
            stamp = self.get_clock().now().to_msg()
            self.plan_pub.publish(conversions.plan_to_msg(step, plan, stamp))
            self.planned_path_pub.publish(conversions.path_to_msg(self.world, [start, *plan], stamp))

    def _pass(self, step: int) -> None:
        """Done with ``step``: forget what was kept for it."""
        self.next_step = step + 1
        self.beliefs = {k: v for k, v in self.beliefs.items() if k[0] >= self.next_step}
        self.reports = {k: v for k, v in self.reports.items() if k >= self.next_step}

    def _resume(self) -> None:
        """Adopt the saved decision (its step's report proves this mission reached it)."""
        saved, self.resume = self.resume, None
        step = int(saved["step"])
        if step < self.next_step:
            return   # already decided here: the same decision
        self.get_logger().info(f"resuming after the decision of step {step}")
        self.navigator.restore(saved["navigator"])
        self.cell = int(saved["cell"])
        self._pass(step)
        self._send_goal(step + 1, self.cell)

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
        self.open_goal = handle
        handle.get_result_async().add_done_callback(lambda f: self._on_goal_done(f, step))

    def on_shutdown(self) -> list:
        """Asked to stop (run_node): cancel a move under way, so the robot stops with us."""
        return [self.open_goal.cancel_goal_async()] if self.open_goal is not None else []

    def _on_goal_done(self, future, step: int) -> None:
        self.open_goal = None
        result = future.result().result
        if not result.success:
            self.get_logger().error(f"goal of step {step} failed: {result.message}; mission paused")


def main(args=None):
    return run_node(PlannerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
