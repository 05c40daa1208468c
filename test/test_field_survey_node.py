"""The field survey node against a fake graph in the test's probe: the mission's last report,
belief, configurations and poses (latched), and a ``go_to_cell`` server that "arrives" (a pose
of the goal's step, then a measurement of it whose value the test chooses) or fails one stop.
The node is killed with SIGKILL mid-survey and resumed from its checkpoint; the result must
hold every stop once with the values sent, and statistics that match numpy."""
from __future__ import annotations

import json
import signal
import subprocess

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from nav_msgs.msg import Path as PathMsg  # noqa: E402
from rclpy.action import ActionServer, CancelResponse  # noqa: E402
from rclpy.task import Future  # noqa: E402

from lightplace_msgs.action import GoToCell  # noqa: E402
from lightplace_msgs.msg import (BeliefState, CellPose, LightConfiguration,  # noqa: E402
                                 Measurement, StepReport)

from lightplace_ros import conversions, ros_env  # noqa: E402
from lightplace_ros.core.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from lightplace_ros.core.field.survey import survey_route  # noqa: E402
from lightplace_ros.core.light.lighting import LightConfiguration as Config  # noqa: E402
from lightplace_ros.core.light.scenario import make_scenario  # noqa: E402
from lightplace_ros.core.mission import SimulatedEnvironment, configuration_dict  # noqa: E402
from lightplace_ros.launcher import NodeSpec  # noqa: E402
from lightplace_ros.nodes.qos import BELIEF, HISTORY, LATCHED  # noqa: E402

from field_helpers import START_TIMEOUT, RosProbe, field_params, launcher  # noqa: E402

pytestmark = pytest.mark.timeout(240)
STEPS = 2
SCENARIO = make_scenario("field", 1, 0)
WORLD = SCENARIO.world
N_FREE = WORLD.free_cells.size
POSES = [SCENARIO.start_cell, *WORLD.move_graph[SCENARIO.start_cell][:1]]
POSES.append(WORLD.move_graph[POSES[1]][-1])
ROUTE = survey_route(WORLD, POSES[STEPS])
FAILED_STOP = 5                      # its goal fails
FAILURE = "the fake base's failure"  # reason BLOCKED: the message is not looked at
RETRIED_STOP = 8                     # its goal fails every other time, for a passing reason
PASSING = "blocked, it seems"   # reason POSE_GAP: a message like a blocking one
RNG = np.random.default_rng(11)
VALUES = {STEPS + 1 + i: (float(RNG.uniform(0, 400)), float(RNG.uniform(1, 9)))
          for i in range(len(ROUTE.stops))}          # step -> (value, variance) measured
BELIEF_MEAN = SCENARIO.desired + RNG.normal(0, 20, N_FREE)
BELIEF_STD = RNG.uniform(1, 30, N_FREE)
LIGHTS = {k: Config(positions=WORLD.cell_centres[WORLD.free_cells[cells]],
                    brightness=np.ones(4)) for k, cells in ((0, [3, 40, 90, 150]),
                                                            (1, [10, 50, 100, 140]))}


class FakeGraph:
    """The mission's end, latched, and a base with a light sensor behind ``go_to_cell``."""

    def __init__(self, p: RosProbe, hold: bool = False):
        node, now = p.node, p.node.get_clock().now().to_msg()
        self.node = node
        self.cancelled: list[int] = []        # with ``hold``: goals never end, unless cancelled
        self.served: dict[int, int] = {}      # step -> cell measured
        self.goals: list[int] = []            # steps of every goal received
        self.routes: list[PathMsg] = []
        publishers = {name: node.create_publisher(kind, name, qos) for name, kind, qos in (
            ("step_report", StepReport, HISTORY), ("belief", BeliefState, BELIEF),
            ("light_configuration", LightConfiguration, HISTORY),
            ("robot_pose", CellPose, HISTORY), ("measurement", Measurement, HISTORY))}
        self.pose_pub, self.measurement_pub = publishers["robot_pose"], publishers["measurement"]
        for config_id, config in LIGHTS.items():
            publishers["light_configuration"].publish(conversions.configuration_to_msg(
                config, config_id, 2 * config_id, now))
        for step, cell in enumerate(POSES):
            self.pose_pub.publish(conversions.cell_pose_to_msg(WORLD, cell, step, now))
            publishers["step_report"].publish(conversions.step_report_to_msg(
                step, int(step == STEPS), step == STEPS, -1.0, 0.0, 0, None, now))
        for config_id in (0, 1):            # the survey must take the reported one's (1)
            shift = 0.0 if config_id == 1 else 1000.0
            publishers["belief"].publish(BeliefState(
                header=conversions.header(now), step=STEPS, config_id=config_id,
                free_cells=[int(c) for c in WORLD.free_cells],
                mean=conversions.float64_field(BELIEF_MEAN + shift),
                std=conversions.float64_field(BELIEF_STD)))
        node.create_subscription(PathMsg, "survey/route", self.routes.append, LATCHED)
        self.server = ActionServer(node, GoToCell, "go_to_cell",
                                   self.hold_goal if hold else self.on_goal,
                                   cancel_callback=self.on_cancel)

    def on_cancel(self, handle) -> CancelResponse:
        self.cancelled.append(handle.request.step)
        return CancelResponse.ACCEPT

    async def hold_goal(self, handle):
        self.goals.append(handle.request.step)
        while not handle.is_cancel_requested:
            await _later(self.node, 0.05)
        handle.canceled()
        return GoToCell.Result(success=False, cell=-1, message="cancelled")

    def on_goal(self, handle):
        goal = handle.request
        self.goals.append(goal.step)
        if goal.step == STEPS + 1 + FAILED_STOP:
            handle.abort()
            return GoToCell.Result(success=False, cell=-1, message=FAILURE,
                                   reason=GoToCell.Result.BLOCKED)
        if goal.step == STEPS + 1 + RETRIED_STOP and self.goals.count(goal.step) % 2:
            handle.abort()
            return GoToCell.Result(success=False, cell=-1, message=PASSING,
                                   reason=GoToCell.Result.POSE_GAP)
        if goal.step not in self.served:    # a repeated step: already there, measured once
            self.served[goal.step] = goal.cell
            now = self.node.get_clock().now().to_msg()
            self.pose_pub.publish(conversions.cell_pose_to_msg(WORLD, goal.cell, goal.step, now))
            value, variance = VALUES[goal.step]
            self.measurement_pub.publish(conversions.measurement_to_msg(
                goal.step, 1, goal.cell, value, variance, now))
        handle.succeed()
        return GoToCell.Result(success=True, cell=goal.cell, message="")


async def _later(node, seconds: float) -> None:
    """Wait ``seconds`` inside a coroutine the probe's executor runs."""
    future = Future()
    timer = node.create_timer(seconds, lambda: future.done() or future.set_result(None))
    await future
    node.destroy_timer(timer)


def _survey(iso, name: str, result_file, **parameters) -> NodeSpec:
    return NodeSpec(name=name, module="lightplace_ros.nodes.field_survey_node",
                    params_file=field_params(iso.run_dir.parent, **{"/**": {"steps": STEPS}}),
                    parameters={"result_file": str(result_file), "goal_acceptance_timeout": 2.0,
                                **parameters}, on_exit="shutdown")


def _wait_end(p: RosProbe, run, timeout: float):
    p.spin_until(lambda: run.poll() is not None, timeout, "the survey node's exit")
    return run.result


def test_survey_killed_mid_way_resumes_and_writes_the_result(ros_isolation, tmp_path):
    result_file = tmp_path / "field_result.json"
    checkpoint = tmp_path / "checkpoints" / "field_survey.json"
    checkpoint.parent.mkdir()
    spec = _survey(ros_isolation, "field_survey", result_file, checkpoint_file=str(checkpoint))
    p = RosProbe("probe_survey")
    try:
        graph = FakeGraph(p)
        with launcher(ros_isolation, [spec], "first") as run:
            p.spin_until(lambda: len(graph.served) >= len(ROUTE.stops) // 2, START_TIMEOUT,
                         "half the survey", [run])
            run.signal("field_survey", signal.SIGKILL)
            p.spin_until(lambda: not run.running()["field_survey"], 10.0, "the kill")
            first_log = run.stderr("field_survey")
        assert (f"{len(ROUTE.stops)} stops, {ROUTE.moves} moves, {ROUTE.length_m:.1f} m"
                in first_log)
        assert "survey: 10 of 158 stops done" in first_log
        assert f"not reached: {FAILURE}" in first_log
        assert f"failed: {PASSING}; tried again after the last stop" in first_log
        assert len(graph.routes) == 1 and len(graph.routes[0].poses) == len(ROUTE.path)
        assert not result_file.exists()
        with launcher(ros_isolation, [spec], "resumed") as run:
            ended = _wait_end(p, run, START_TIMEOUT)
            log = run.stderr("field_survey")
        assert ended.ok and ended.returncodes == {"field_survey": 0}, log
        assert "resuming the survey after" in log and "field result written to" in log
        assert graph.goals.count(STEPS + 1 + FAILED_STOP) == 1   # kept unreached, not retried
        # the stop that failed for a passing reason: tried again once, after the last stop
        assert graph.goals.count(STEPS + 1 + RETRIED_STOP) == 2
        assert graph.goals[-1] == STEPS + 1 + RETRIED_STOP
        assert set(graph.served) == set(VALUES) - {STEPS + 1 + FAILED_STOP}
        result = json.loads(result_file.read_text())
        assert result_file.with_suffix(".png").stat().st_size > 10_000
        _check_result(result, truth=None)

        # another run's checkpoint is ignored; the rehearsal adds the simulated truth; and a
        # run without survey writes a result without cells
        other = tmp_path / "other.json"
        save_checkpoint(other, {"run": [1, 2], "unreached": {}, "measured": []})
        rehearsal = _survey(ros_isolation, "survey_rehearsal", tmp_path / "rehearsal.json",
                            checkpoint_file=str(other), simulated_truth=True)
        skipped = _survey(ros_isolation, "survey_skipped", tmp_path / "skipped.json",
                          survey=False)
        with launcher(ros_isolation, [rehearsal], "rehearsal") as run, \
                launcher(ros_isolation, [skipped], "skipped") as run_skipped:
            assert _wait_end(p, run, START_TIMEOUT).ok
            assert _wait_end(p, run_skipped, START_TIMEOUT).ok
            assert "is from another run; ignored" in run.stderr("survey_rehearsal")
        with_truth = json.loads((tmp_path / "rehearsal.json").read_text())
        env = SimulatedEnvironment(SCENARIO, 0.0, np.random.default_rng(0))
        env.apply_configuration(LIGHTS[1])
        # (retried: the fake base fails the retried stop on every other goal of the whole
        # test and the first runs' measurements are already in the history, so whether this
        # run needs its retry depends on their order; the first part checks the retry)
        _check_result(with_truth, truth=env.true_total, retried=None)
        skipped_result = json.loads((tmp_path / "skipped.json").read_text())
        assert skipped_result["survey"] is False and skipped_result["cells"] == []
        assert skipped_result["route"] is None and skipped_result["config_id"] == 1
    finally:
        p.close()


def _check_result(result: dict, truth, retried: int | None = 1) -> None:
    stops = list(ROUTE.stops)
    measured_stops = [c for i, c in enumerate(stops) if i != FAILED_STOP]
    rows = result["cells"]
    assert [r["cell"] for r in rows] == measured_stops        # every stop once, in tour order
    steps = [STEPS + 1 + i for i in range(len(stops)) if i != FAILED_STOP]
    index = WORLD.free_index[measured_stops]
    measured = np.array([VALUES[s][0] for s in steps])
    variance = np.array([VALUES[s][1] for s in steps])
    desired, mean, std = SCENARIO.desired[index], BELIEF_MEAN[index], BELIEF_STD[index]
    assert [r["measured"] for r in rows] == measured.tolist()
    np.testing.assert_allclose([r["measured_std"] for r in rows], np.sqrt(variance))
    np.testing.assert_allclose([r["belief_mean"] for r in rows], mean)
    np.testing.assert_allclose([r["belief_std"] for r in rows], std)
    np.testing.assert_allclose([r["error"] for r in rows], measured - desired)
    error = np.abs(measured - desired)
    s = result["summary"]
    assert s["n_cells"] == len(steps)
    np.testing.assert_allclose(
        [s["rmse"], s["median_abs_error"], s["upper_quartile_abs_error"], s["max_abs_error"],
         s["predicted_rmse"]],
        [np.sqrt(np.mean(error ** 2)), np.median(error), np.percentile(error, 75), error.max(),
         np.sqrt(np.mean((mean - desired) ** 2 + std ** 2))])
    assert result["unreached"] == [{"cell": stops[FAILED_STOP], "reason": FAILURE}]
    if retried is not None:
        assert result["retried"] == retried
    assert result["route"] == {"start_cell": POSES[STEPS], "stops": len(stops),
                               "moves": ROUTE.moves, "length_m": ROUTE.length_m, "cells": stops,
                               "budget": 0, "stride": 1}     # every cell: no budget, stride 1
    assert result["skipped"] == []
    assert result["timing"]["seconds"] > 0
    assert result["config_id"] == 1 and result["configuration"] == configuration_dict(LIGHTS[1])
    assert result["settings"]["steps"] == STEPS and result["settings"]["level"] == "field"
    if truth is None:
        assert "simulated_true_rmse" not in s and "true" not in rows[0]
    else:
        np.testing.assert_allclose([r["true"] for r in rows], truth[index])
        assert s["simulated_true_rmse"] == pytest.approx(
            np.sqrt(np.mean((truth[index] - desired) ** 2)))


def test_stopping_the_node_cancels_the_goal_under_way(ros_isolation, tmp_path):
    p = RosProbe("probe_survey_stop")
    try:
        graph = FakeGraph(p, hold=True)
        checkpoint = tmp_path / "survey.json"
        spec = _survey(ros_isolation, "field_survey", tmp_path / "r.json",
                       checkpoint_file=str(checkpoint))
        with launcher(ros_isolation, [spec], "stop") as run:
            p.spin_until(lambda: graph.goals, START_TIMEOUT, "the first survey goal", [run])
            run.signal("field_survey", signal.SIGINT)
            p.spin_until(lambda: graph.cancelled, 10.0, "the goal's cancel request")
            p.spin_until(lambda: not run.running()["field_survey"], 10.0, "the node's exit")
            assert run.poll().returncodes == {"field_survey": 0}
        assert graph.cancelled == [STEPS + 1] and not (tmp_path / "r.json").exists()
        assert graph.goals == [STEPS + 1]          # nothing started after the stop
        saved = load_checkpoint(checkpoint)        # the cancelled stop is still to survey
        assert saved is None or saved["unreached"] == {}
    finally:
        p.close()


@pytest.mark.parametrize("parameters, message", [
    ({}, "result_file must be a .json file path in an existing, writable folder"),
    ({"result_file": "/no/such/dir/r.json"}, "result_file must be a .json file path"),
])
def test_bad_parameters_end_with_one_line(ros_isolation, parameters, message):
    spec = NodeSpec(name="field_survey", module="lightplace_ros.nodes.field_survey_node",
                    parameters={"level": "field", **parameters})
    done = subprocess.run(spec.argv(), env=ros_env.same_interpreter_env(ros_isolation.env),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert message in done.stderr and "Traceback" not in done.stderr
