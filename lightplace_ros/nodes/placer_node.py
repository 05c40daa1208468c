"""Trigger / placer node: decides when to re-configure the lights and where they go.

Protocol, one step at a time (the lockstep that makes a graph run equal the in-process one):
1. at start: place with the analytical model alone, send it as an ``apply_configuration``
   action goal (served by the simulator, or by the operator prompt in the field, whose feedback
   is logged while the operator works), publish the applied configuration (the goal's result) on
   ``light_configuration`` (history kept, transient local) as configuration 0 of step 0;
2. for every belief of (step t, active configuration): ask the trigger; if it fires, place with
   the belief's unknown-light mean, apply, publish configuration c+1 decided at step t, and wait
   for the belief of (t, c+1) before deciding again (it restarts the trigger's history);
3. publish ``step_report`` (step, configuration, reconfigured, log-likelihood, objective): the
   planner moves on only when it has the report of the step and the belief it names. A
   re-configuration at step t > 0 is reported as soon as it is applied (everything in the report
   is known then), so the planner gets the belief of (t, c+1) straight from the belief node
   instead of one hop later through this node; step 0 reports the first belief's log-likelihood.
The decisions are ``core.mission.Reconfigurer``'s, the same object the in-process mission uses.
"""
from __future__ import annotations

import numpy as np
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from lightplace_msgs.action import ApplyConfiguration
from lightplace_msgs.msg import BeliefState, LightConfiguration, StepReport

from lightplace_ros import conversions
from lightplace_ros.nodes.qos import BELIEF, HISTORY, LATCHED
from lightplace_ros.core.mission import Reconfigurer, transport_basis
from lightplace_ros.nodes._spin import run_node
from lightplace_ros.nodes.diagnostics import NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import declare_mission_parameters



class PlacerNode(Node):
    def __init__(self):
        super().__init__("lightplace_placer")
        settings, scenario = declare_mission_parameters(self)
        self.world = scenario.world
        self.steps = settings.steps
        self.reconfigurer = Reconfigurer(scenario, settings, transport_basis(scenario),
                                         settings.rng("placer"))
        self.config_pub = self.create_publisher(LightConfiguration, "light_configuration", HISTORY)
        self.report_pub = self.create_publisher(StepReport, "step_report", HISTORY)
        self.marker_pub = self.create_publisher(MarkerArray, "lights", LATCHED)
        self.apply_client = ActionClient(self, ApplyConfiguration, "apply_configuration")
        self.open_goal = None       # handle of the accepted request not finished yet
        self.create_subscription(BeliefState, "belief", self.on_belief, BELIEF)
        self.decided_step = -1      # the last step whose report went out
        self.awaiting: tuple[int, int] | None = None   # belief (step, config) to report on
        self.pending_log_likelihood = float("nan")
        self._start_timer = self.create_timer(0.1, self._start)
        self.diagnostics = NodeDiagnostics(self, lambda: {
            "step": self.decided_step, "config_id": self.reconfigurer.config_id})

    def _start(self) -> None:
        """Initial placement, once the configuration action server is there."""
        if not self.apply_client.server_is_ready():
            return
        self._start_timer.cancel()
        self._configure(0, np.zeros(self.world.free_cells.size))

    def _configure(self, step: int, unknown_mean: np.ndarray) -> None:
        configuration = self.reconfigurer.place(unknown_mean)
        msg = conversions.configuration_to_msg(configuration, self.reconfigurer.config_id, step,
                                               self.get_clock().now().to_msg())
        future = self.apply_client.send_goal_async(ApplyConfiguration.Goal(configuration=msg),
                                                   feedback_callback=self._on_feedback)
        future.add_done_callback(lambda f: self._on_goal_response(f, step))

    def _on_feedback(self, message) -> None:
        feedback = message.feedback
        self.get_logger().info(f"configuration {self.reconfigurer.config_id}: {feedback.state} "
                               f"({feedback.waited:.0f} s)", throttle_duration_sec=30.0)

    def _on_goal_response(self, future, step: int) -> None:
        handle = future.result()
        if not handle.accepted:
            self.get_logger().error(f"configuration {self.reconfigurer.config_id} rejected by "
                                    f"the apply_configuration server, mission paused")
            return
        self.open_goal = handle
        handle.get_result_async().add_done_callback(lambda f: self._on_applied(f, step))

    def on_shutdown(self) -> list:
        """Asked to stop (run_node): withdraw an open request, e.g. an operator's prompt."""
        return [self.open_goal.cancel_goal_async()] if self.open_goal is not None else []

    def _on_applied(self, future, step: int) -> None:
        self.open_goal = None
        outcome = future.result()
        result = outcome.result
        if outcome.status != GoalStatus.STATUS_SUCCEEDED or not result.accepted:
            self.get_logger().error(f"configuration not applied, mission paused: "
                                    f"{result.message or 'goal ended without a result'}")
            return
        applied = result.applied
        self.reconfigurer.configuration = conversions.configuration_from_msg(applied)
        self.config_pub.publish(applied)
        self.marker_pub.publish(conversions.lights_to_markers(self.reconfigurer.configuration,
                                                              self.get_clock().now().to_msg()))
        self.awaiting = (step, self.reconfigurer.config_id)
        if step:
            self._report(step, True, self.pending_log_likelihood)

    def on_belief(self, msg: BeliefState) -> None:
        conversions.check_belief_grid(self.world, msg)
        key = (msg.step, msg.config_id)
        if self.awaiting is not None:
            if key == self.awaiting:
                self.awaiting = None
                statistic = self.reconfigurer.placed(msg.step, conversions.belief_maps_from_msg(msg))
                if not msg.step:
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
        self.decided_step = step
        self.report_pub.publish(conversions.step_report_to_msg(
            step, self.reconfigurer.config_id, reconfigured, log_likelihood,
            self.reconfigurer.last_objective, self.reconfigurer.last_evaluations,
            self.get_clock().now().to_msg()))
        if step >= self.steps:
            self.get_logger().info(f"mission complete after {step} steps")


def main(args=None):
    return run_node(PlacerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
