"""Field survey node: ends a field run by measuring how well the final lights match the desired
map, then ends the graph.

The mission has ended when the node has the ``step_report`` of the last step (``steps``), the
``belief`` of that step and its configuration, that ``light_configuration`` and the
``robot_pose`` of the last step, the survey's start (all with history, so the node may start
late). It then plans the survey (``core.field.survey.survey_route``: every free cell reachable
from there, each once, on a short tour), publishes it on ``survey/route`` (nav_msgs/Path,
latched; the field graph's ``desired_map`` too, from the start), logs its length and sends
one ``go_to_cell`` goal per stop, stop i with step
``steps + 1 + i`` (the belief node ignores steps past the mission). The light sensor measures
each new pose step once: the ``measurement`` of that step is the stop's. A goal that fails
for a passing reason (``core.field.survey.worth_retrying`` on the result's ``reason`` code: a
pose gap, a timeout, a jump) is tried once more, with the same step, after the last stop, in tour order; one that fails again,
or for good (an obstacle, a bump, a cliff), marks its stop unreached with the bridge's message,
and the survey goes on. The result says how many stops were tried again (``retried``).

When every stop is measured or unreached it writes ``result_file`` (JSON,
``core.field.field_result.field_result``: per cell desired, measured and its spread, the
belief's mean and std, the error; the summary statistics; the route, its timing and the
configuration surveyed; what the run was, for ``lightplace field-report``
(``core.field.field_report``): the system, the room with its grid, boxes, desired map and
target lights (a rehearsal's simulated unknown lights too), the re-placements, the operator's
time per placement and the run's time) and the figure beside it (same stem, ``.png``), logs the summary and
exits 0, which ends the launch. ``survey: false`` writes the result without cells as soon as
the mission has ended. ``simulated_truth: true`` (a rehearsal) adds the noise-free simulated
light of the surveyed configuration per cell and its RMSE, so the survey itself can be judged.

Restart: with ``checkpoint_file``, every stop's outcome is saved as it comes (its measurement,
why it was not reached, or why its first try failed), with the run (stamp of the step-0 ``robot_pose``). A restarted node
with the file of this run keeps them, takes any later measurement from the light sensor's
history and sends the next stop's goal again (the bridge answers a repeated step without
moving). A file of another run is ignored with a warning. Stopping the node cancels the goal
under way, so the robot stops with it.

Parameters: the mission's (``declare_mission_parameters``), ``result_file`` (required),
``survey`` (default true), ``survey_budget`` / ``survey_stride`` (a survey at scale: at most N
cells, or every k-th column and row; the cells left out are the result's ``skipped``; default
every cell), ``simulated_truth`` (default false), ``checkpoint_file``,
``goal_acceptance_timeout`` (s before an unaccepted goal is sent again, default 5).
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict
from pathlib import Path

from action_msgs.msg import GoalStatus
from nav_msgs.msg import OccupancyGrid
from nav_msgs.msg import Path as PathMsg
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.time import Time

from lightplace_msgs.action import GoToCell
from lightplace_msgs.msg import BeliefState, CellPose, LightConfiguration, Measurement, StepReport

from lightplace_ros import conversions
from lightplace_ros.core.checkpoint import save_checkpoint
from lightplace_ros.core.field.field_report import room_facts, run_timing
from lightplace_ros.core.field.field_result import field_result, summary_line
from lightplace_ros.core.field.survey import SurveyRoute, survey_route, worth_retrying
from lightplace_ros.core.light.simulated_environment import SimulatedEnvironment, configuration_dict
from lightplace_ros.core.settings import system_of
from lightplace_ros.nodes._goals import ResentGoal
from lightplace_ros.core.node_rules import rule
from lightplace_ros.nodes._spin import NodeFinished, declare, events_executor, run_node
from lightplace_ros.nodes.diagnostics import NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import (declare_checkpoint, declare_double,
                                                     declare_mission_parameters)
from lightplace_ros.nodes.qos import BELIEF, HISTORY, LATCHED

PROGRESS_EVERY = 10
NO_ROUTE = "no route over free cells from the survey's start"


class FieldSurveyNode(Node):
    def __init__(self, **node_options):
        super().__init__("field_survey", **node_options)
        self.settings, self.scenario = declare_mission_parameters(self)
        self.world, self.steps = self.scenario.world, self.settings.steps
        self.result_file = declare(self, "result_file", "", _writable_json,
                                   "a .json file path in an existing, writable folder",
                                   description="where the field result (JSON) is written, "
                                   "its figure beside it (.png); required")
        self.survey = declare(self, "survey", True, description="true: survey every reachable "
                              "free cell after the mission; false: write the result without "
                              "cells as soon as the mission has ended")
        self.simulated_truth = declare(self, "simulated_truth", False, description="true (a "
                                       "rehearsal): add the noise-free simulated light of each "
                                       "surveyed cell and its RMSE to the result")
        self.survey_budget = declare(self, "survey_budget", 0,
                                     rule=rule("field_survey", "survey_budget"),
                                     description="survey at most this many cells, spread over "
                                     "the free cells (core.field.survey.survey_cells); 0: every "
                                     "cell (the paper's survey)")
        self.survey_stride = declare(self, "survey_stride", 1,
                                     rule=rule("field_survey", "survey_stride"),
                                     description="survey every k-th column and row of cells "
                                     "(from cell 0); 1: every cell")
        self.acceptance_timeout = declare_double(
            self, "goal_acceptance_timeout", 5.0, "send a goal again when it is not accepted "
            "within this long (s)",
            rule=rule("field_survey", "goal_acceptance_timeout"))
        self.checkpoint_file, self.saved = declare_checkpoint(self)
        self.run: list[int] | None = None          # stamp of the step-0 pose: which run
        self.last_report: StepReport | None = None
        self.beliefs: dict[int, BeliefState] = {}  # config_id -> belief of the last step
        self.configurations: dict[int, LightConfiguration] = {}
        self.start_pose: CellPose | None = None
        self.measured: dict[int, Measurement] = {}    # step -> survey measurement
        self.unreached: dict[int, str] = {}           # step -> why its stop was not reached
        self.failed: dict[int, str] = {}      # step -> why its first try failed: tried again
        self.route: SurveyRoute | None = None
        self.answered: dict[int, float] = {}    # config_id -> when it was applied (report)
        self.goal: ResentGoal | None = None
        self.goal_step = 0
        self.stopping = False
        self.route_pub = self.create_publisher(PathMsg, "survey/route", LATCHED)
        # the field has no simulator to publish it: the map the run is judged against
        desired = self.scenario.desired
        self.create_publisher(OccupancyGrid, "desired_map", LATCHED).publish(
            conversions.grid_to_msg(self.world, desired, conversions.light_scale(desired),
                                    self.get_clock().now().to_msg()))
        self.goal_client = ActionClient(self, GoToCell, "go_to_cell")
        self.create_subscription(StepReport, "step_report", self.on_report, HISTORY)
        self.create_subscription(BeliefState, "belief", self.on_belief, BELIEF)
        self.create_subscription(LightConfiguration, "light_configuration",
                                 self.on_configuration, HISTORY)
        self.create_subscription(CellPose, "robot_pose", self.on_pose, HISTORY)
        self.create_subscription(Measurement, "measurement", self.on_measurement, HISTORY)
        self.diagnostics = NodeDiagnostics(self, lambda: {
            "step": max([self.steps, *self.measured, *self.unreached]) if self.route else -1,
            "config_id": -1 if self.last_report is None else self.last_report.config_id})

    # --- inputs -------------------------------------------------------------------------------
    def on_report(self, msg: StepReport) -> None:
        if msg.reconfigured:    # made once the configuration was applied: the operator's end
            self.answered[msg.config_id] = Time.from_msg(msg.header.stamp).nanoseconds * 1e-9
        if msg.step == self.steps:
            self.last_report = msg
            self._advance()

    def on_belief(self, msg: BeliefState) -> None:
        if msg.step == self.steps:
            conversions.check_belief_grid(self.world, msg)
            self.beliefs[msg.config_id] = msg
            self._advance()

    def on_configuration(self, msg: LightConfiguration) -> None:
        self.configurations[msg.config_id] = msg
        self._advance()

    def on_pose(self, msg: CellPose) -> None:
        if msg.step == 0:
            self.run = [msg.header.stamp.sec, msg.header.stamp.nanosec]
        elif msg.step == self.steps:
            self.start_pose = msg
        self._advance()

    def on_measurement(self, msg: Measurement) -> None:
        if msg.step > self.steps and msg.step not in self.measured:
            self.measured[msg.step] = msg
            self._save()
            self._advance()

    # --- the survey ---------------------------------------------------------------------------
    def _advance(self) -> None:
        if self.stopping or (self.route is None and not self._start()):
            return
        left = [s for s in self._stop_steps() if s not in self.measured and s not in self.unreached]
        # every stop once in tour order, then those whose first try failed, in tour order
        todo = [s for s in left if s not in self.failed] + [s for s in left if s in self.failed]
        if not todo:
            self._finish()
        if self.goal is None or self.goal_step != todo[0]:
            done = len(self.route.stops) - len(todo)
            if done and done % PROGRESS_EVERY == 0:
                self.get_logger().info(f"survey: {done} of {len(self.route.stops)} stops done")
            self._send_goal(todo[0])

    def _start(self) -> bool:
        """Once the mission has ended: finish at once without a survey, or plan it (and take
        back what a previous process of this run saved). True when the survey is under way."""
        report = self.last_report
        if (report is None or report.config_id not in self.beliefs
                or report.config_id not in self.configurations or self.start_pose is None
                or (self.checkpoint_file and self.run is None)):
            return False
        if not self.survey:
            self._finish()
        self.route = survey_route(self.world, self.start_pose.cell,
                                  budget=self.survey_budget, stride=self.survey_stride)
        self.route_pub.publish(conversions.path_to_msg(self.world, self.route.path,
                                                       self.get_clock().now().to_msg()))
        self.get_logger().info(
            f"survey of configuration {report.config_id} from cell {self.route.start_cell}: "
            f"{len(self.route.stops)} stops, {self.route.moves} moves, "
            f"{self.route.length_m:.1f} m ({len(self.route.unreachable)} free cells unreachable, "
            f"{len(self.route.skipped)} skipped)")
        saved, self.saved = self.saved, None
        if saved is not None and saved.get("run") != self.run:
            self.get_logger().warning(f"{self.checkpoint_file} is from another run; ignored")
        elif saved is not None:
            for text in saved["measured"]:
                msg = conversions.message_from_text(text, Measurement)
                self.measured.setdefault(msg.step, msg)
            self.unreached.update({int(step): why for step, why in saved["unreached"].items()})
            self.failed.update({int(step): why for step, why in saved.get("failed", {}).items()})
            self.get_logger().info(f"resuming the survey after {len(self.measured)} stops "
                                   f"measured, {len(self.unreached)} unreached, "
                                   f"{len(self.failed)} to try again, from "
                                   f"{self.checkpoint_file}")
        return True

    def _stop_steps(self) -> range:
        return range(self.steps + 1, self.steps + 1 + len(self.route.stops))

    def _send_goal(self, step: int) -> None:
        cell = self.route.stops[step - self.steps - 1]
        self.goal_step = step
        self.goal = ResentGoal(self, self.goal_client, GoToCell.Goal(step=step, cell=cell),
                               f"survey goal of step {step}",
                               lambda outcome: self._on_goal_done(step, outcome),
                               lambda: self._failed(step, "goal rejected",
                                                    GoToCell.Result.REJECTED),
                               self.acceptance_timeout)

    def _on_goal_done(self, step: int, outcome) -> None:
        # cancelled: by on_shutdown, the stop is still to be surveyed
        if not outcome.result.success and outcome.status != GoalStatus.STATUS_CANCELED:
            self._failed(step, outcome.result.message or "goal failed", outcome.result.reason)

    def _failed(self, step: int, why: str, reason: int) -> None:
        """A stop's goal failed (``why``: the result's message, ``reason``: its code): tried
        again at the end the first time it failed for a passing reason, else unreached."""
        if step in self.measured or step in self.unreached:
            return
        cell = self.route.stops[step - self.steps - 1]
        if step in self.failed or not worth_retrying(reason):
            self.get_logger().warning(f"survey stop of step {step} (cell {cell}) not reached: "
                                      f"{why}; going on with the next stop")
            self.unreached[step] = why
        else:
            self.get_logger().warning(f"survey stop of step {step} (cell {cell}) failed: {why}; "
                                      f"tried again after the last stop")
            self.failed[step] = why
        self._save()
        self._advance()

    def _save(self) -> None:
        if self.checkpoint_file and self.route is not None:
            save_checkpoint(self.checkpoint_file, {
                "run": self.run, "unreached": {str(s): why for s, why in self.unreached.items()},
                "failed": {str(s): why for s, why in self.failed.items()},
                "measured": [conversions.message_to_text(m) for m in self.measured.values()]})

    def on_shutdown(self) -> list:
        """Asked to stop (run_node): cancel a move under way (also one whose acceptance has
        not come yet: ``ResentGoal.cancel``), so the robot stops with us, and start nothing
        more."""
        self.stopping = True
        return [] if self.goal is None else self.goal.cancel()

    # --- the result ---------------------------------------------------------------------------
    def _finish(self) -> None:
        report = self.last_report
        belief, light = self.beliefs[report.config_id], self.configurations[report.config_id]
        configuration = conversions.configuration_from_msg(light)
        truth = None
        if self.simulated_truth:
            env = SimulatedEnvironment(self.scenario, 0.0, self.settings.rng("unused"))
            env.apply_configuration(configuration)
            truth = env.true_total
        steps = [] if self.route is None else self._stop_steps()
        measured = [self.measured[s] for s in steps if s in self.measured]
        unreached = [(self.route.stops[s - self.steps - 1], self.unreached[s])
                     for s in steps if s in self.unreached]
        unreached += [(cell, NO_ROUTE) for cell in (self.route.unreachable if self.route else ())]
        seconds = 0.0
        if measured:     # the last measured (a stop tried again comes after the others)
            last = max(Time.from_msg(m.header.stamp) for m in measured)
            seconds = (last - Time.from_msg(self.start_pose.header.stamp)).nanoseconds * 1e-9
        result = field_result(
            self.world, desired=self.scenario.desired, belief_mean=belief.mean,
            belief_std=belief.std, cells=[m.cell for m in measured],
            measured=[m.value for m in measured], measured_variance=[m.variance for m in measured],
            unreached=unreached, route=self.route, seconds=seconds,
            configuration=configuration_dict(configuration), config_id=report.config_id,
            settings=asdict(self.settings), truth=truth, retried=len(self.failed))
        facts = self._run_facts(measured)
        result["timing"].update(facts.pop("timing"))
        result.update(facts)
        with open(self.result_file, "w", encoding="utf-8") as f:
            json.dump(result, f, indent=1)
        from lightplace_ros.field_figure import field_result_figure   # matplotlib: only now
        field_result_figure(result, self.world, Path(self.result_file).with_suffix(".png"))
        self.get_logger().info(summary_line(result))
        self.get_logger().info(f"field result written to {self.result_file}")
        raise NodeFinished(0)


    def _run_facts(self, measured: list) -> dict:
        """What the result says about its run beside the survey (core.field.field_report):
        the system, the room, the operator's and the run's time."""
        seconds = lambda stamp: Time.from_msg(stamp).nanoseconds * 1e-9   # noqa: E731
        asked = {c: seconds(m.header.stamp) for c, m in self.configurations.items()}
        timing = run_timing(
            {c: (asked[c], t) for c, t in self.answered.items() if c in asked},
            None if self.run is None else self.run[0] + self.run[1] * 1e-9,
            seconds(self.start_pose.header.stamp),
            max((seconds(m.header.stamp) for m in measured), default=None))
        return {"system": system_of(self.settings) or "", "replacements": int(
            self.last_report.config_id), "timing": timing,
            **room_facts(self.scenario, bool(self.simulated_truth))}


def _writable_json(path: str) -> bool:
    """Checked at start, not found out after the survey."""
    folder = Path(path).resolve().parent
    return path.endswith(".json") and folder.is_dir() and os.access(folder, os.W_OK)


def main(args=None):
    return run_node(FieldSurveyNode, args, executor_factory=events_executor)


if __name__ == "__main__":
    raise SystemExit(main())
