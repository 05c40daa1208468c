"""Trigger / placer node: decides when to re-configure the lights and where they go.

Protocol, one step at a time (the lockstep that makes a graph run equal the in-process one):
1. at start: place with the analytical model alone, send it as an ``apply_configuration``
   action goal (served by the simulator, or by the operator prompt in the field, whose feedback
   is logged while the operator works; the request is announced on
   ``light_configuration/requested`` first, so the belief computes it meanwhile), publish the
   applied configuration (the goal's result) on
   ``light_configuration`` (history kept, transient local) as configuration 0 of step 0;
2. for every belief of (step t, active configuration): ask the trigger (held to the re-placement
   budget, ``max_reconfigurations`` / ``min_steps_between_reconfigurations``); if it fires,
   place with the belief's unknown-light mean, apply, publish configuration c+1 decided at step
   t, and wait for the belief of (t, c+1) before deciding again (it restarts the trigger's
   history);
3. publish ``step_report`` (step, configuration, reconfigured, log-likelihood, objective, the
   re-placements the budget still allows): the planner moves on only when it has the report of
   the step and the belief it names. A re-configuration at step t > 0 is reported as soon as it
   is applied (everything in the report is known then), so the planner gets the belief of
   (t, c+1) straight from the belief node instead of one hop later through this node; step 0
   reports the first belief's log-likelihood.
The decisions are ``core.mission.Reconfigurer``'s, the same object the in-process mission uses.

A request not accepted within ``goal_acceptance_timeout`` is sent again (``nodes/_goals.py``).
A request the server could not answer because it was stopped (the operator's Ctrl-C; result
``ask_again``) is asked again as soon as a server is back. Any other refusal, an operator abort
or a prompt timeout pauses the mission (logged as an error; ``nodes/_pause.py``: the reason on
``~/paused``), until ``~/resume`` (std_srvs/Trigger) asks the same request again.

Restart: with ``checkpoint_file`` set, the node saves its whole state after every change
(``Reconfigurer.state()``: the trigger's history, the random stream, the active configuration;
the request under way; every configuration and step report it published). The run is named
by the stamp of the robot's step-0 pose (``robot_pose`` history; the sim or the Turtlebot
bridge publish it before anything else). A restarted placer with the file of this run publishes
its configurations and reports again (transient-local history dies with a process), sends an
open request again (servers answer a repeated configuration without acting twice) and goes on
deciding: the mission continues bit for bit. A file of another run is ignored.
"""
from __future__ import annotations

import numpy as np
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from lightplace_msgs.action import ApplyConfiguration
from lightplace_msgs.msg import BeliefState, CellPose, LightConfiguration, StepReport

from lightplace_ros import conversions
from lightplace_ros.core.checkpoint import save_checkpoint
from lightplace_ros.core.mission import Reconfigurer, transport_basis
from lightplace_ros.core.node_rules import rule
from lightplace_ros.nodes._goals import ResentGoal
from lightplace_ros.nodes._pause import Pause
from lightplace_ros.nodes._spin import events_executor, run_node
from lightplace_ros.nodes.diagnostics import NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import (declare_checkpoint, declare_double,
                                                     declare_mission_parameters)
from lightplace_ros.nodes.qos import ANNOUNCEMENT, BELIEF, HISTORY, LATCHED
from lightplace_ros.nodes.trace import StepTrace



class PlacerNode(Node):
    def __init__(self, **node_options):
        super().__init__("lightplace_placer", **node_options)
        settings, scenario = declare_mission_parameters(self)
        self.trace = StepTrace(self)
        self.world = scenario.world
        self.steps = settings.steps
        self.reconfigurer = Reconfigurer(scenario, settings, transport_basis(scenario),
                                         settings.rng("placer"))
        self.acceptance_timeout = declare_double(
            self, "goal_acceptance_timeout", 5.0, "send a request again when it is not accepted "
            "within this long (s)", rule=rule("placer", "goal_acceptance_timeout"))
        self.checkpoint_file, self.saved = declare_checkpoint(self)
        self.run_pose: list[int] | None = None   # stamp of the robot's step-0 pose: the run
        self.config_pub = self.create_publisher(LightConfiguration, "light_configuration", HISTORY)
        self.requested_pub = self.create_publisher(LightConfiguration,
                                                   "light_configuration/requested", ANNOUNCEMENT)
        self.report_pub = self.create_publisher(StepReport, "step_report", HISTORY)
        self.marker_pub = self.create_publisher(MarkerArray, "lights", LATCHED)
        self.apply_client = ActionClient(self, ApplyConfiguration, "apply_configuration")
        self.request: ResentGoal | None = None     # the latest apply_configuration request
        self.asked: tuple[int, str] | None = None  # (step, configuration) of an open request
        self.published: dict[str, list[str]] = {"configurations": [], "reports": []}
        self.decided_step = -1      # the last step whose report went out
        self.awaiting: tuple[int, int] | None = None   # belief (step, config) to report on
        self.pending_log_likelihood = float("nan")
        self.held: list[BeliefState] | None = []   # beliefs that came before the start
        self.create_subscription(CellPose, "robot_pose", self.on_pose, HISTORY)
        self.create_subscription(BeliefState, "belief", self.on_belief, BELIEF)
        self._start_timer = self.create_timer(0.1, self._start)
        self.diagnostics = NodeDiagnostics(self, lambda: {
            "step": self.decided_step, "config_id": self.reconfigurer.config_id})
        self.pause = Pause(self, self.diagnostics)

    # --- start and restart ------------------------------------------------------------------
    def on_pose(self, msg: CellPose) -> None:
        if msg.step == 0 and self.run_pose is None:
            self.run_pose = [msg.header.stamp.sec, msg.header.stamp.nanosec]

    def _start(self) -> None:
        """Initial placement, or the saved state of this run; with a checkpoint file only once
        the run is known (its step-0 pose)."""
        if self.checkpoint_file and self.run_pose is None:
            return
        self._start_timer.cancel()
        saved, self.saved = self.saved, None
        if saved is not None and saved.get("run") == self.run_pose:
            self._resume(saved)
        else:
            if saved is not None:
                self.get_logger().warning(f"{self.checkpoint_file} is from another run; ignored")
            self._configure(0, np.zeros(self.world.free_cells.size))
        held, self.held = self.held, None
        for msg in held:
            self.on_belief(msg)

    def _resume(self, saved: dict) -> None:
        self.reconfigurer.restore(saved["reconfigurer"])
        self.decided_step = int(saved["decided_step"])
        self.awaiting = None if saved["awaiting"] is None else tuple(saved["awaiting"])
        self.pending_log_likelihood = float(saved["pending_log_likelihood"])
        self.published = saved["published"]
        self.get_logger().info(f"resuming after step {self.decided_step} (configuration "
                               f"{self.reconfigurer.config_id}) from {self.checkpoint_file}")
        for text in self.published["configurations"]:
            self.config_pub.publish(conversions.message_from_text(text, LightConfiguration))
        for text in self.published["reports"]:
            self.report_pub.publish(conversions.message_from_text(text, StepReport))
        if self.reconfigurer.configuration is not None:
            self.marker_pub.publish(conversions.lights_to_markers(
                self.reconfigurer.configuration, self.get_clock().now().to_msg()))
        if saved["asked"] is not None:
            step, text = saved["asked"]
            self._ask(step, conversions.message_from_text(text, LightConfiguration))

    def _save(self) -> None:
        if not self.checkpoint_file:
            return
        save_checkpoint(self.checkpoint_file, {
            "run": self.run_pose, "reconfigurer": self.reconfigurer.state(),
            "decided_step": self.decided_step,
            "awaiting": None if self.awaiting is None else list(self.awaiting),
            "pending_log_likelihood": self.pending_log_likelihood,
            "asked": None if self.asked is None else list(self.asked),
            "published": self.published})

    # --- asking for a configuration ---------------------------------------------------------
    def _configure(self, step: int, unknown_mean: np.ndarray) -> None:
        configuration = self.reconfigurer.place(unknown_mean)
        self.trace("placement done", step)
        self._ask(step, conversions.configuration_to_msg(
            configuration, self.reconfigurer.config_id, step, self.get_clock().now().to_msg()))

    def _ask(self, step: int, msg: LightConfiguration) -> str:
        self.requested_pub.publish(msg)   # first: the belief prepares it while it is applied
        self.asked = (step, conversions.message_to_text(msg))
        self._save()
        self.request = ResentGoal(
            self, self.apply_client, ApplyConfiguration.Goal(configuration=msg),
            f"configuration {msg.config_id}", lambda outcome: self._on_applied(outcome, step, msg),
            lambda: self.pause(f"configuration {msg.config_id} rejected by the "
                               f"apply_configuration server, mission paused",
                               lambda: self._ask(step, msg)),
            self.acceptance_timeout, feedback_callback=self._on_feedback)
        return f"asked for configuration {msg.config_id} (step {step})"

    def _on_feedback(self, message) -> None:
        feedback = message.feedback
        self.get_logger().info(f"configuration {self.reconfigurer.config_id}: {feedback.state} "
                               f"({feedback.waited:.0f} s)", throttle_duration_sec=30.0)

    def on_shutdown(self) -> list:
        """Asked to stop (run_node): withdraw an open request, e.g. an operator's prompt."""
        return self.request.cancel() if self.request is not None else []

    def _on_applied(self, outcome, step: int, asked: LightConfiguration) -> None:
        result = outcome.result
        if outcome.status != GoalStatus.STATUS_SUCCEEDED or not result.accepted:
            if result.ask_again:
                self.get_logger().warning(f"configuration {asked.config_id} aborted unanswered "
                                          f"({result.message}); asking again")
                self._ask(step, asked)
                return
            self.pause(f"configuration not applied, mission paused: "
                       f"{result.message or 'goal ended without a result'}",
                       lambda: self._ask(step, asked))
            return
        applied = result.applied
        self.asked = None
        self.reconfigurer.configuration = conversions.configuration_from_msg(applied)
        self.awaiting = (step, self.reconfigurer.config_id)
        self.published["configurations"].append(conversions.message_to_text(applied))
        report = self._record_report(step, True, self.pending_log_likelihood) if step else None
        self._save()   # one save for both: a restart publishes them again
        self.config_pub.publish(applied)
        self.trace("configuration published", step)
        if report is not None:
            self._publish_report(report)
        self.marker_pub.publish(conversions.lights_to_markers(self.reconfigurer.configuration,
                                                              self.get_clock().now().to_msg()))

    # --- deciding ---------------------------------------------------------------------------
    def on_belief(self, msg: BeliefState) -> None:
        self.trace("belief received", msg.step)
        conversions.check_belief_grid(self.world, msg)
        if self.held is not None:
            self.held.append(msg)   # the history of a restarted graph: decided on after the start
            return
        key = (msg.step, msg.config_id)
        if self.awaiting is not None:
            if key == self.awaiting:
                self.awaiting = None
                statistic = self.reconfigurer.placed(msg.step, conversions.belief_maps_from_msg(msg))
                if msg.step:
                    self._save()
                else:
                    self._report(0, True, statistic)
            return
        if msg.step != self.decided_step + 1 or msg.config_id != self.reconfigurer.config_id:
            return  # a repeat, or a belief of a step already decided
        statistic = self.reconfigurer.statistic(conversions.belief_maps_from_msg(msg))
        if self.reconfigurer.decide(msg.step, statistic):
            self.pending_log_likelihood = statistic
            self.reconfigurer.config_id += 1
            self._configure(msg.step, np.array(msg.mean_unknown, dtype=float))
        else:
            self._report(msg.step, False, statistic)

    def _report(self, step: int, reconfigured: bool, log_likelihood: float) -> None:
        report = self._record_report(step, reconfigured, log_likelihood)
        self._save()
        self._publish_report(report)

    def _record_report(self, step: int, reconfigured: bool, log_likelihood: float) -> StepReport:
        """Step ``step`` decided: its report, kept for the checkpoint (not saved yet)."""
        self.decided_step = step
        report = conversions.step_report_to_msg(
            step, self.reconfigurer.config_id, reconfigured, log_likelihood,
            self.reconfigurer.last_objective, self.reconfigurer.last_evaluations,
            self.reconfigurer.reconfigurations_left(), self.get_clock().now().to_msg())
        self.published["reports"].append(conversions.message_to_text(report))
        return report

    def _publish_report(self, report: StepReport) -> None:
        step = report.step
        self.report_pub.publish(report)
        self.trace("report published", step)
        if step >= self.steps:
            reports = [conversions.message_from_text(text, StepReport)
                       for text in self.published["reports"]]
            placed = [r.step for r in reports if r.reconfigured]
            self.get_logger().info(f"mission complete after {step} steps; lights placed "
                                   f"{len(placed)} times, at steps {placed}")


def main(args=None):
    return run_node(PlacerNode, args, executor_factory=events_executor)


if __name__ == "__main__":
    raise SystemExit(main())
