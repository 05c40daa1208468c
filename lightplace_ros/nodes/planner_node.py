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

The route starts where the robot stands: the cell of the step-0 ``robot_pose`` (the sim's start
cell, or the real cell the Turtlebot bridge found), and nothing is planned before it is known.

Pauses (``nodes/_pause.py``: ``~/paused``, ``~/resume``): a goal the server rejects pauses the
mission, and so does a failed goal (the robot could not reach the cell) with ``on_blocked``
"pause" (default); ``~/resume`` sends the same goal again. With ``on_blocked`` "avoid" the
cell of a goal that failed because it is in the way (the result's ``reason`` code:
``BLOCKED``, ``BUMPER``, ``CLIFF``, ``WHEEL_DROP``, ``core.field.goal_reasons.cell_in_the_way``;
or not said, from a server without codes) is blocked for the rest of the run (``Navigator.block``: no plan moves into
it again, and the checkpoint keeps it), the robot's cell becomes the one it stopped at (the
result's ``cell``) and the same step's goal goes out to a cell planned from there, on the
snapshot of the last decision; a robot that stopped in the goal's cell itself, a failure that
passes (a timeout, a pose gap or jump), or a re-plan that finds no move, pauses instead
(``~/resume`` then tries again).
"""
from __future__ import annotations

import scipy.stats  # noqa: F401 - the planner's t-test (imported lazily by core): at start, not in plan 1
from action_msgs.msg import GoalStatus
from nav_msgs.msg import Path
from rclpy.action import ActionClient
from rclpy.node import Node

from lightplace_msgs.action import GoToCell
from lightplace_msgs.msg import BeliefSnapshot, CellPose, Plan, StepReport

from lightplace_ros import conversions
from lightplace_ros.nodes.qos import BELIEF, HISTORY, LATCHED
from lightplace_ros.core.checkpoint import save_checkpoint
from lightplace_ros.core.decision.planner_base import PlannerError
from lightplace_ros.core.field.goal_reasons import GoalReason, cell_in_the_way
from lightplace_ros.core.mission import Navigator, ProposedPlan
from lightplace_ros.nodes._goals import ResentGoal
from lightplace_ros.nodes._pause import Pause
from lightplace_ros.core.node_rules import rule
from lightplace_ros.nodes._spin import declare, events_executor, run_node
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
        self.on_blocked = declare(self, "on_blocked", "pause", rule=rule("planner", "on_blocked"),
                                  description="what a failed go_to_cell goal (the robot could "
                                  "not reach the cell) does: pause the mission or avoid the cell")
        self.cell: int | None = None   # the robot's, then the latest goal's: from step 0's pose
        self.route: Path | None = None   # poses of steps 0, 1, ..., from step 0's pose on
        self.snapshot: BeliefSnapshot | None = None   # of the latest decision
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
            "within this long (s)", rule=rule("planner", "goal_acceptance_timeout"))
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
        self.pause = Pause(self, self.diagnostics)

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
        if msg.step == 0 and self.route is None:   # the mission starts where the robot stands
            self.cell = int(msg.cell)
            self.route = conversions.path_to_msg(self.world, [], msg.header.stamp)
        if self.route is not None and msg.step == len(self.route.poses):
            self.route_pub.publish(conversions.extend_path(self.world, self.route, [msg.cell],
                                                           msg.header.stamp))
        if msg.step == 0:
            self._advance()

    def _advance(self) -> None:
        if self.cell is None:
            return   # the robot's start cell comes with step 0's pose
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
        self.snapshot = belief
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
        self._go(step, replanned)

    def _go(self, step: int, replanned: bool) -> None:
        """Decided at ``step``: the next planned cell is the goal of step + 1. Save the
        decision, send the goal, publish a new plan."""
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
        self.snapshot = self.beliefs.get((step, self.reports[step].config_id))
        self._pass(step)
        self._send_goal(step + 1, self.cell)

    def _send_goal(self, step: int, cell: int) -> str:
        self.trace("goal sent", step)
        self.goal = ResentGoal(
            self, self.goal_client, GoToCell.Goal(step=step, cell=int(cell)), f"goal of step {step}",
            lambda outcome: self._on_goal_done(outcome, step, cell),
            lambda: self.pause(f"goal of step {step} rejected; mission paused",
                               lambda: self._send_goal(step, cell)),
            self.acceptance_timeout)
        return f"sent the goal of step {step} (cell {cell})"

    def on_shutdown(self) -> list:
        """Asked to stop (run_node): cancel a move under way, so the robot stops with us."""
        return self.goal.cancel() if self.goal is not None else []

    def _on_goal_done(self, outcome, step: int, cell: int) -> None:
        result = outcome.result
        if result.success or outcome.status == GoalStatus.STATUS_CANCELED:
            return   # arrived, or canceled by on_shutdown: the node is stopping
        failed = f"goal of step {step} failed: {result.message}"
        stopped = int(result.cell)
        in_the_way = cell_in_the_way(result.reason) or result.reason == GoalReason.UNKNOWN
        if (self.on_blocked == "avoid" and in_the_way and stopped != cell
                and 0 <= stopped < self.world.n_cells
                and self.world.free_mask[stopped]):
            self.navigator.block(cell)
            self.cell = stopped
            self.get_logger().warning(f"{failed}; cell {cell} blocked for the rest of the run, "
                                      f"planning again from cell {stopped}")
            self._replan(step)
        else:
            self.pause(f"{failed}; mission paused", lambda: self._send_goal(step, cell))

    def _replan(self, step: int) -> str:
        """Plan again from the robot's cell on the snapshot of the latest decision and send
        the goal of ``step`` to the new plan's first cell (or pause: no plan)."""
        start = self.cell
        try:
            if self.snapshot is None:
                raise PlannerError(f"no belief snapshot of step {step - 1} to plan on")
            self.navigator.update(start, conversions.snapshot_from_msg(self.snapshot), True)
        except PlannerError as exc:
            self.pause(f"goal of step {step}: no plan from cell {start} ({exc}); mission paused",
                       lambda: self._replan(step))
            return f"planning again from cell {start} failed"
        self._go(step - 1, True)
        return f"planned again from cell {start}; sent the goal of step {step} (cell {self.cell})"


def main(args=None):
    return run_node(PlannerNode, args, executor_factory=events_executor)


if __name__ == "__main__":
    raise SystemExit(main())
