"""Mission monitor node: watches a simulated mission through the graph and writes its result.

Listens to ``step_report``, ``robot_pose`` and ``light_configuration`` (all with history, so it
may join late), logs one line per step whose pose arrived (the graph's progress), and, once it
has every step's report, pose and configuration (in whatever order the topics deliver them),
evaluates each configuration's light with the simulated truth (noise-free, the same
``SimulatedEnvironment`` the in-process mission uses), writes the same JSON object
``lightplace mission --json`` prints to ``result_file`` (the result with its ``references`` and
``metrics``, built by the same ``core.evaluation.with_evaluation``) and exits 0.

The evaluation waits for the end: evaluating each configuration as it arrived (~5 ms of ray
marching at 13x13), even at nice 19, ran beside the mission nodes' busiest moments (one pair
of runs with a re-configuration every step: placement 46 -> 43 ms, planning 10 -> 9 ms per step
once it moved to the end; run-to-run noise on a shared 2-core machine is of the same order).
At the end it adds ~5 ms per configuration to the run, and the reference points (an oracle
placement, as ``lightplace mission --json`` computes them: 4 s at 13x13 on a shared 2-core
machine, up to ~19 s when it was loaded 7-fold).
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import asdict
from pathlib import Path

from rclpy.node import Node

from lightplace_msgs.msg import CellPose, LightConfiguration, StepReport

from lightplace_ros import conversions
from lightplace_ros.graph import STEP_DONE
from lightplace_ros.nodes.qos import HISTORY
from lightplace_ros.core.evaluation import with_evaluation
from lightplace_ros.core.mission import MissionResult, SimulatedEnvironment, configuration_dict
from lightplace_ros.nodes._spin import NodeFinished, ParameterError, declare, run_node
from lightplace_ros.nodes.diagnostics import NodeDiagnostics
from lightplace_ros.nodes.mission_parameters import declare_mission_parameters


#: added to this process's nice value: the monitor only watches, it should run in the gaps
MONITOR_NICENESS = 19


class MissionMonitorNode(Node):
    def __init__(self, **node_options):
        super().__init__("lightplace_mission_monitor", **node_options)
        self.settings, scenario = declare_mission_parameters(self)
        self.result_file = declare(self, "result_file", "", description="where the mission's "
                                   "result (the JSON `lightplace mission --json` prints) is "
                                   "written; required")
        if not self.result_file:
            raise ParameterError("parameter 'result_file' must name the file to write the result to")
        # a result left by an earlier run must not pass for this one's (launch_rules.run_rules
        # counts the monitor's exit as the mission's end only when the file exists); only a
        # regular file is removed and replaced: `result_file:=/dev/null` once deleted the
        # machine's /dev/null
        target = Path(self.result_file)
        if target.exists() and not target.is_file():
            raise ParameterError(f"parameter 'result_file' = {self.result_file!r} exists and is "
                                 f"not a regular file")
        target.unlink(missing_ok=True)
        self.written = False
        self.env = SimulatedEnvironment(scenario, 0.0, self.settings.rng("unused"))
        self.start_cell = scenario.start_cell
        self.reports: dict[int, StepReport] = {}
        self.configurations: dict[int, LightConfiguration] = {}
        self.cells: dict[int, int] = {}
        # what it does while the mission runs (decoding messages) must not take a core from
        # the mission nodes: on 2 cores every message arrives while they work
        os.nice(MONITOR_NICENESS)
        self.started = time.perf_counter()
        self.diagnostics = NodeDiagnostics(self, lambda: {
            "step": max(self.reports, default=-1),
            "config_id": max(self.configurations, default=-1)})
        self.create_subscription(StepReport, "step_report", self.on_report, HISTORY)
        self.create_subscription(CellPose, "robot_pose", self.on_pose, HISTORY)
        self.create_subscription(LightConfiguration, "light_configuration", self.on_configuration,
                                 HISTORY)

    def on_pose(self, msg: CellPose) -> None:
        if msg.step > 0 and msg.step not in self.cells:
            self.cells[msg.step] = msg.cell
            # one line per step: ``lightplace graph`` draws its progress bar from these. Here,
            # not in the sim: an rclpy log call costs ~1 ms (it inspects the caller's frame),
            # and the sim's would run beside the light sensor's handling of the reading
            self.get_logger().info(f"{STEP_DONE} {msg.step} at cell {msg.cell}")
            self._finish_if_complete()

    def on_configuration(self, msg: LightConfiguration) -> None:
        if msg.config_id in self.configurations:
            return
        self.configurations[msg.config_id] = msg
        self._finish_if_complete()   # the topics are not ordered: the last report may be here first

    def _evaluate(self, msg: LightConfiguration) -> float:
        """RMSE of a configuration's true light against the desired map."""
        self.env.apply_configuration(conversions.configuration_from_msg(msg))
        return self.env.rmse()

    def on_report(self, msg: StepReport) -> None:
        self.reports[msg.step] = msg
        self._finish_if_complete()

    def _finish_if_complete(self) -> None:
        steps = self.settings.steps
        if len(self.reports) < steps + 1 or len(self.cells) < steps:
            return
        if any(r.reconfigured and r.config_id not in self.configurations
               for r in self.reports.values()):
            return
        rmse = {config_id: self._evaluate(self.configurations[config_id])
                for config_id in sorted({r.config_id for r in self.reports.values()})}
        rmses, lls, placements, objectives = [], [], [], []
        for step in range(steps + 1):
            report = self.reports[step]
            if report.reconfigured:
                placements.append(step)
                objectives.append(report.placement_objective)
            if step > 0:
                rmses.append(rmse[report.config_id])
                lls.append(report.log_likelihood)
        final = conversions.configuration_from_msg(self.configurations[self.reports[steps].config_id])
        result = MissionResult(
            settings=asdict(self.settings), final_rmse=rmses[-1], rmse_per_step=rmses,
            placement_steps=placements, path=[self.start_cell] + [self.cells[s] for s in range(1, steps + 1)],
            log_likelihood_per_step=lls, placement_objectives=objectives,
            final_configuration=configuration_dict(final),
            wall_seconds=time.perf_counter() - self.started, component_seconds={})
        # whole or not at all: a reader never sees half a result
        partial = Path(f"{self.result_file}.partial")
        partial.write_text(json.dumps(with_evaluation(result.to_json_dict())), encoding="utf-8")
        partial.replace(self.result_file)
        self.written = True
        self.get_logger().info(f"mission result written to {self.result_file}")
        raise NodeFinished(0)

    @property
    def stopped_exit_code(self) -> int:
        """Stopped (SIGINT, SIGTERM) before the result was written: exit 1, not a success."""
        if not self.written:
            self.get_logger().error("stopped before the mission ended: no result written")
        return 0 if self.written else 1


def main(args=None):
    return run_node(MissionMonitorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
