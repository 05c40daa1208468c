"""Planner node: POMCPOW informative path planning (or a baseline planner) over the grid moves.

After the ``step_report`` of step t it takes the belief snapshot (``belief/snapshot``) of
(t, reported configuration), plans
again when the queue of planned cells is empty or the lights were re-configured (the
``core.mission.Navigator`` rule, shared with the in-process mission), and sends the next cell
as a ``go_to_cell`` action goal for step t+1. Publishes the plan (``plan``, and ``planned_path``
as nav_msgs/Path) and the route so far (``path``).

Planning ahead: the snapshot of step t comes before its report (the placer's trigger needs the
belief first), and most steps keep the lights. So when the snapshot of the configuration in
place arrives and the queue is empty, the node plans on it at once
(``Navigator.propose``, which leaves the navigator unchanged) while the trigger decides; a
report that keeps the lights adopts that plan (``Navigator.adopt``), one that re-places them
discards it and the node plans on the new configuration's snapshot. The decisions are the
same either way: the random stream moves only with an adopted plan.

Restart: with ``checkpoint_file`` set, each decision is saved there (step, goal cell,
``Navigator.state()`` and the stamp of step 0's report, which tells one run from another)
before its goal goes out. A restarted planner with the same file adopts the
saved decision once the replayed history shows the same run reached that step, and re-sends its
goal (the motion servers answer a repeated step without moving): the mission continues with the
same decisions, bit for bit. Earlier steps it can re-decide from the replayed history come out
the same too, as they start from the same seed. A file of another run is ignored.
A goal not accepted within ``goal_acceptance_timeout`` is sent again (``nodes/_goals.py``).
"""
from __future__ import annotations

from nav_msgs.msg import Path
from rclpy.action import ActionClient
from rclpy.node import Node

from lightplace_msgs.action import GoToCell
from lightplace_msgs.msg import BeliefSnapshot, CellPose, Plan, StepReport

from lightplace_ros import conversions
from lightplace_ros.nodes.qos import BELIEF, HISTORY, LATCHED
from lightplace_ros.core.checkpoint import save_checkpoint
from lightplace_ros.core.mission import Navigator, ProposedPlan
from lightplace_ros.nodes._goals import ResentGoal
from lightplace_ros.nodes._spin import events_executor, run_node
from lightplace_ros.nodes.diagnostics import NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import (declare_checkpoint, declare_double,
                                                     declare_mission_parameters)
from lightplace_ros.nodes.trace import StepTrace



class PlannerNode(Node):
    def __init__(self, **node_options):
        super().__init__("lightplace_planner", **node_options)
        settings, scenario = declare_mission_parameters(self)
        self.world = scenario.world
        self.steps = settings.steps
        self.navigator = Navigator(scenario, settings, settings.rng("planner"))
        self.cell = scenario.start_cell
        self.route = conversions.path_to_msg(self.world, [self.cell],   # poses of steps 0, 1, ...
                                             self.get_clock().now().to_msg())
        self.beliefs: dict[tuple[int, int], BeliefSnapshot] = {}
        self.reports: dict[int, StepReport] = {}
        self.next_step = 0          # the step whose report we wait for
        # a previous process's decision, if any (its run is checked in _advance)
        self.checkpoint_file, self.resume = declare_checkpoint(self)
        self.run_start: list[int] | None = None   # stamp of step 0's report: which run this is
        self.plan_pub = self.create_publisher(Plan, "plan", LATCHED)
        self.planned_path_pub = self.create_publisher(Path, "planned_path", LATCHED)
        self.route_pub = self.create_publisher(Path, "path", LATCHED)
        self.goal_client = ActionClient(self, GoToCell, "go_to_cell")
        self.acceptance_timeout = declare_double(
            self, "goal_acceptance_timeout", 5.0, "send a goal again when it is not accepted "
            "within this long (s)", 0.1)
        self.goal: ResentGoal | None = None     # the latest go_to_cell goal
        self.create_subscription(BeliefSnapshot, "belief/snapshot", self.on_belief, BELIEF)
        self.create_subscription(StepReport, "step_report", self.on_report, HISTORY)
        self.create_subscription(CellPose, "robot_pose", self.on_pose, HISTORY)
        self.config_id = -1         # of the last step report planned on
        # a plan made before its step's report: ((step, config_id) of its snapshot, the plan)
        self.ahead: tuple[tuple[int, int], ProposedPlan] | None = None
        self.trace = StepTrace(self)
        self.diagnostics = NodeDiagnostics(self, lambda: {
            "step": self.next_step - 1, "config_id": self.config_id})

    def on_belief(self, msg: BeliefSnapshot) -> None:
        self.trace("snapshot received", msg.step)
        conversions.check_belief_grid(self.world, msg)
        if msg.step >= self.next_step:
            self.beliefs[(msg.step, msg.config_id)] = msg
            self._advance()

    def on_report(self, msg: StepReport) -> None:
        self.trace("report received", msg.step)
        if msg.step == 0:
            self.run_start = [msg.header.stamp.sec, msg.header.stamp.nanosec]
        if msg.step >= self.next_step:
            self.reports[msg.step] = msg
            self._advance()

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
            self._plan_ahead()
            return
        belief = self.beliefs.get((report.step, report.config_id))
        if belief is None:
            return
        step = self.next_step
        self.config_id = report.config_id
        ahead, self.ahead = self.ahead, None
        self._pass(step)
        if step >= self.steps:
            self.get_logger().info(f"mission complete: route of {len(self.route.poses)} cells")
            return
        replanned = report.reconfigured or not self.navigator.queue
        # a plan made ahead is current only while the queue it was made for stayed empty
        if (not report.reconfigured and ahead is not None
                and ahead[0] == (step, report.config_id) and self.navigator.is_current(ahead[1])):
            self.navigator.adopt(ahead[1])
        else:
            self.navigator.update(self.cell, conversions.snapshot_from_msg(belief),
                                  report.reconfigured)
            self.trace("plan done", step)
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

    def _plan_ahead(self) -> None:
        """Plan on the next step's snapshot before its report, if the report may keep the
        lights (the snapshot is of the configuration in place) and the queue needs a plan."""
        step, key = self.next_step, (self.next_step, self.config_id)
        belief = self.beliefs.get(key)
        if (belief is None or self.navigator.queue or self.resume is not None
                or step >= self.steps
                or (self.ahead is not None and self.ahead[0] == key
                    and self.navigator.is_current(self.ahead[1]))):
            return
        self.ahead = (key, self.navigator.propose(self.cell, conversions.snapshot_from_msg(belief)))
        self.trace("plan done", step)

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
        self.trace("goal sent", step)
        self.goal = ResentGoal(self, self.goal_client, GoToCell.Goal(step=step, cell=int(cell)),
                               f"goal of step {step}", lambda outcome: self._on_goal_done(outcome, step),
                               lambda: self.get_logger().error(f"goal of step {step} rejected; "
                                                               f"mission paused"),
                               self.acceptance_timeout)

    def on_shutdown(self) -> list:
        """Asked to stop (run_node): cancel a move under way, so the robot stops with us."""
        return self.goal.cancel() if self.goal is not None else []

    def _on_goal_done(self, outcome, step: int) -> None:
        if not outcome.result.success:
            self.get_logger().error(f"goal of step {step} failed: {outcome.result.message}; "
                                    f"mission paused")


def main(args=None):
    return run_node(PlannerNode, args, executor_factory=events_executor)


if __name__ == "__main__":
    raise SystemExit(main())
