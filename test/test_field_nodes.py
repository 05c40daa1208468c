"""Field nodes against stand-ins (issue 8): bridge + Kobuki stand-in, serial driver on a pty,
buffered ingestion, operator prompt on a pty. Headless, one ROS domain per test, every wait on
a condition."""
from __future__ import annotations

import math
import os
import signal
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from action_msgs.msg import GoalStatus  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from sensor_msgs.msg import Illuminance  # noqa: E402

from lightplace_msgs.action import ApplyConfiguration, GoToCell  # noqa: E402
from lightplace_msgs.msg import CellPose, LightConfiguration, Measurement  # noqa: E402

from lightplace_ros import conversions  # noqa: E402
from lightplace_ros.core.light.lighting import LightConfiguration as Config  # noqa: E402
from lightplace_ros.core.light.scenario import make_scenario  # noqa: E402
from lightplace_ros.launcher import NodeSpec  # noqa: E402
from lightplace_ros.nodes.qos import DIAGNOSTICS, HISTORY  # noqa: E402

from field_helpers import (START_TIMEOUT, PtyOperator, PtySensor, RosProbe,  # noqa: E402
                           field_params, goal_outcome, launcher, send_goal)

pytestmark = pytest.mark.timeout(120)
MISSION = {"level": "field", "env_seed": 1, "seed": 0, "steps": 4}
SCENARIO = make_scenario("field", 1, 0)
WORLD = SCENARIO.world


def _standin(**params) -> NodeSpec:
    x, y = WORLD.cell_centres[SCENARIO.start_cell]
    return NodeSpec(name="kobuki", module="lightplace_ros.nodes.kobuki_standin_node",
                    parameters={"x": float(x) + 1.0, "y": float(y) - 0.5, **params})


def _bridge(iso, **params) -> NodeSpec:
    return NodeSpec(name="turtlebot_bridge", module="lightplace_ros.nodes.turtlebot_bridge_node",
                    params_file=field_params(iso.run_dir.parent, **{
                        "/**": MISSION, "turtlebot_bridge": {
                            "grid_origin_x": 1.0, "grid_origin_y": -0.5, "max_linear": 0.5,
                            "max_angular": 2.0, **params}}))


def _goal(p: RosProbe, client, step: int, cell: int, watch):
    handle = send_goal(p, client, GoToCell.Goal(step=step, cell=cell), watch)
    return goal_outcome(p, handle, 40.0, f"result of step {step}", watch)[1]


def test_bridge_drives_the_standin_to_cells_and_publishes_poses(ros_isolation):
    poses: list[CellPose] = []
    start = SCENARIO.start_cell
    route = [start, WORLD.move_graph[start][0]]
    route.append(next(c for c in WORLD.move_graph[route[1]] if c != start))
    with launcher(ros_isolation, [_standin(), _bridge(ros_isolation)], "bridge") as run:
        p = RosProbe("probe_bridge")
        try:
            p.node.create_subscription(CellPose, "robot_pose", poses.append, HISTORY)
            client = ActionClient(p.node, GoToCell, "go_to_cell")
            p.spin_until(lambda: any(m.step == 0 for m in poses), START_TIMEOUT, "step-0 pose", [run])
            assert poses[0].cell == start
            for step, cell in enumerate(route[1:], start=1):
                result = _goal(p, client, step, cell, [run])
                assert result.success, result.message
                assert result.cell == cell and result.message.startswith("arrived")
                p.spin_until(lambda: any(m.step == step for m in poses), 10.0, "pose", [run])
            assert [(m.step, m.cell) for m in poses] == list(enumerate(route))
            bad = _goal(p, client, 9, int(np.flatnonzero(~WORLD.free_mask)[0]), [run])
            assert not bad.success and "not a free cell" in bad.message
        finally:
            p.close()


def test_goal_timeout_is_a_clear_failure_and_the_mission_does_not_advance(ros_isolation):
    poses: list[CellPose] = []
    start = SCENARIO.start_cell
    specs = [_standin(speed_scale=0.05), _bridge(ros_isolation, goal_timeout=2.0, stall_timeout=20.0)]
    with launcher(ros_isolation, specs, "timeout") as run:
        p = RosProbe("probe_timeout")
        try:
            p.node.create_subscription(CellPose, "robot_pose", poses.append, HISTORY)
            client = ActionClient(p.node, GoToCell, "go_to_cell")
            p.spin_until(lambda: any(m.step == 0 for m in poses), START_TIMEOUT, "step-0 pose", [run])
            result = _goal(p, client, 1, WORLD.move_graph[start][0], [run])
            assert not result.success
            assert result.message.startswith("timeout: goal not reached within 2 s"), result.message
            assert all(m.step == 0 for m in poses)           # no arrival pose for step 1
            p.spin_until(lambda: "failed: timeout" in run.stderr("turtlebot_bridge"), 10.0,
                         "timeout logged", [run])
        finally:
            p.close()


def _moving(odom: Odometry) -> bool:
    return odom.twist.twist.linear.x != 0.0 or odom.twist.twist.angular.z != 0.0


def test_cancelling_a_bridge_goal_stops_the_robot_and_ends_canceled(ros_isolation):
    """The stand-in keeps its last command for a minute (command_timeout), so only the
    bridge's own zero Twist can stop it."""
    poses: list[CellPose] = []
    odoms: list[Odometry] = []
    commands: list[Twist] = []
    feedback = []
    start = SCENARIO.start_cell
    specs = [_standin(speed_scale=0.1, command_timeout=60.0),
             _bridge(ros_isolation, stall_timeout=20.0)]
    with launcher(ros_isolation, specs, "cancel") as run:
        p = RosProbe("probe_cancel")
        try:
            p.node.create_subscription(CellPose, "robot_pose", poses.append, HISTORY)
            p.node.create_subscription(Odometry, "odom", odoms.append, 10)
            p.node.create_subscription(Twist, "commands/velocity", commands.append, 10)
            client = ActionClient(p.node, GoToCell, "go_to_cell")
            p.spin_until(lambda: any(m.step == 0 for m in poses), START_TIMEOUT, "step-0 pose", [run])
            handle = send_goal(p, client, GoToCell.Goal(step=1, cell=WORLD.move_graph[start][0]),
                           [run], feedback.append)
            p.spin_until(lambda: feedback and odoms and _moving(odoms[-1]), 20.0,
                         "robot moving towards the goal", [run])
            cancel = handle.cancel_goal_async()
            p.spin_until(cancel.done, 10.0, "cancel response", [run])
            assert len(cancel.result().goals_canceling) == 1
            status, result = goal_outcome(p, handle, 10.0, "canceled result", [run])
            assert status == GoalStatus.STATUS_CANCELED
            assert not result.success and result.message == "canceled: robot stopped"
            p.spin_until(lambda: commands[-1] == Twist(), 5.0, "zero Twist from the bridge", [run])
            p.spin_until(lambda: not _moving(odoms[-1]), 5.0, "stand-in stopped", [run])
            seen = len(odoms)
            stopped_at = (odoms[-1].pose.pose.position.x, odoms[-1].pose.pose.position.y)
            p.spin_until(lambda: len(odoms) >= seen + 10, 10.0, "odometry after the stop", [run])
            assert not any(_moving(m) for m in odoms[seen:])
            assert (odoms[-1].pose.pose.position.x, odoms[-1].pose.pose.position.y) == stopped_at
            assert all(m.step == 0 for m in poses)            # no arrival pose for step 1
            assert "canceled: robot stopped" in run.stderr("turtlebot_bridge")
        finally:
            p.close()


def test_stopping_the_bridge_mid_goal_stops_the_robot(ros_isolation):
    """SIGINT to the bridge while the robot drives: its last word is a zero Twist (the
    stand-in would otherwise keep the last command for a minute) and it exits 0."""
    poses: list[CellPose] = []
    odoms: list[Odometry] = []
    commands: list[Twist] = []
    start = SCENARIO.start_cell
    with launcher(ros_isolation, [_standin(speed_scale=0.1, command_timeout=60.0)], "base") as base, \
            launcher(ros_isolation, [_bridge(ros_isolation, stall_timeout=20.0)], "bridge") as bridge:
        p = RosProbe("probe_stop")
        try:
            p.node.create_subscription(CellPose, "robot_pose", poses.append, HISTORY)
            p.node.create_subscription(Odometry, "odom", odoms.append, 10)
            p.node.create_subscription(Twist, "commands/velocity", commands.append, 10)
            client = ActionClient(p.node, GoToCell, "go_to_cell")
            # the bridge's step-0 pose: it has odometry (a goal before that is aborted at once)
            p.spin_until(lambda: any(m.step == 0 for m in poses), START_TIMEOUT, "step-0 pose",
                         [base, bridge])
            send_goal(p, client, GoToCell.Goal(step=1, cell=WORLD.move_graph[start][0]), [base, bridge])
            p.spin_until(lambda: odoms and _moving(odoms[-1]), 20.0, "robot moving", [base, bridge])
            os.kill(bridge.pid("turtlebot_bridge"), signal.SIGINT)
            p.spin_until(lambda: bridge.poll() is not None, 10.0, "the bridge to exit", [base])
            assert bridge.result.returncodes["turtlebot_bridge"] == 0
            p.spin_until(lambda: commands[-1] == Twist(), 5.0, "zero Twist from the bridge", [base])
            p.spin_until(lambda: not _moving(odoms[-1]), 5.0, "stand-in stopped", [base])
        finally:
            p.close()


def test_serial_driver_publishes_lines_and_reports_silent_and_unplugged(ros_isolation):
    readings: list[float] = []
    sensor = PtySensor()
    spec = NodeSpec(name="serial_lux", module="lightplace_ros.nodes.serial_lux_node",
                    parameters={"device": sensor.device, "silence_timeout": 1.0,
                                "reopen_period": 0.5})
    missing = NodeSpec(name="serial_lux_missing", module="lightplace_ros.nodes.serial_lux_node",
                       parameters={"device": "/dev/nonexistent_lux"}, remaps={
                           "light_sensor/raw": "missing/raw"})
    with launcher(ros_isolation, [spec, missing], "serial") as run:
        p = RosProbe("probe_serial")
        try:
            p.node.create_subscription(Illuminance, "light_sensor/raw",
                                       lambda m: readings.append(m.illuminance), 10)
            p.spin_until(lambda: "reading lux sensor on" in run.stderr("serial_lux"),
                         START_TIMEOUT, "driver opened the pty", [run])
            p.spin_until(lambda: p.node.count_publishers("light_sensor/raw") >= 1, START_TIMEOUT,
                         "driver discovered", [run])
            time.sleep(0.5)  # discovery of the subscription by the driver (not a result wait)
            # a line end first: else the first line after the open is dropped as maybe cut
            sensor.write("\n412.5\nlux: 7\nnot a number\n3e2 lx\n7 lux\n")
            p.spin_until(lambda: len(readings) >= 3, 10.0, "three readings", [run])
            assert readings == [412.5, 300.0, 7.0]
            # its log line comes through the node's stderr pipe, maybe after the readings' DDS
            skip = f"skipped a line from {sensor.device} (no match, 1 so far): 'lux: 7'"
            p.spin_until(lambda: skip in run.stderr("serial_lux"), 10.0, "skipped line logged",
                         [run])
            p.spin_until(lambda: "silent: no reading for" in run.stderr("serial_lux"), 10.0,
                         "silence reported", [run])
            sensor.unplug()
            p.spin_until(lambda: "unplugged" in run.stderr("serial_lux")
                         or "disappeared" in run.stderr("serial_lux"), 10.0, "unplug reported", [run])
            assert readings == [412.5, 300.0, 7.0]          # nothing invented
            assert ("cannot open light sensor device /dev/nonexistent_lux: No such file"
                    in run.stderr("serial_lux_missing"))
            assert run.running() == {"serial_lux": True, "serial_lux_missing": True}
            assert "Traceback" not in run.stderr("serial_lux")
        finally:
            p.close()


def test_buffered_ingestion_median_and_silent_sensor_pauses(ros_isolation):
    measurements: list[Measurement] = []
    errors: list[str] = []
    spec = NodeSpec(name="light_sensor", module="lightplace_ros.nodes.light_sensor_node",
                    parameters={"buffer_size": 5, "buffer_timeout": 1.0,
                                "sensor_intensity_constant": 200.0})   # scale 100/200
    with launcher(ros_isolation, [spec], "buffered") as run:
        p = RosProbe("probe_buffered")
        try:
            raw = p.node.create_publisher(Illuminance, "light_sensor/raw", 10)
            pose_pub = p.node.create_publisher(CellPose, "robot_pose", HISTORY)
            config_pub = p.node.create_publisher(LightConfiguration, "light_configuration", HISTORY)
            p.node.create_subscription(Measurement, "measurement", measurements.append, HISTORY)
            p.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: errors.extend(
                s.message for s in m.status if "silent" in s.name), DIAGNOSTICS)
            p.spin_until(lambda: raw.get_subscription_count() >= 1
                         and pose_pub.get_subscription_count() >= 1
                         and config_pub.get_subscription_count() >= 1
                         and p.node.count_publishers("measurement") >= 1,
                         START_TIMEOUT, "ingestion discovered", [run])
            config_pub.publish(conversions.configuration_to_msg(
                Config(positions=np.array([[1.0, 1.0]]), brightness=np.ones(1)), 0, 0))

            def reading(v, offset=0.0):
                stamp = p.node.get_clock().now().nanoseconds * 1e-9 + offset
                msg = Illuminance(header=conversions.header(), illuminance=float(v))
                msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp), int(stamp % 1 * 1e9)
                return msg

            cell = int(WORLD.free_cells[5])
            raw.publish(reading(5000.0))                         # while moving: not used
            pose_pub.publish(conversions.cell_pose_to_msg(WORLD, cell, 1,
                                                          p.node.get_clock().now().to_msg()))
            time.sleep(0.2)  # let the pose land first (ordering across topics), not a result wait
            # Volatile readings sent before the node has matched this publisher are lost (its
            # side of discovery can lag ours), all five at once: send the stop's five again
            # until its measurement comes.
            deadline = time.monotonic() + 10.0
            while not measurements and time.monotonic() < deadline:
                for v in (40.0, 44.0, 1000.0, 42.0, 38.0):
                    raw.publish(reading(v, 0.01))
                sent = time.monotonic()
                p.spin_until(lambda: measurements or time.monotonic() - sent > 2.0, 5.0,
                             "buffered measurement or a resend", [run])
            assert len(measurements) == 1, "buffered measurement not met within 10 s"
            m = measurements[0]
            assert (m.step, m.cell, m.config_id) == (1, cell, 0)
            assert m.value == pytest.approx(42.0 * 0.5)
            assert m.variance == pytest.approx(
                max(1.0, 0.5 * math.pi * np.var(np.array([40, 44, 1000, 42, 38]) * 0.5, ddof=1) / 5))
            # step 2: only two readings, then silence -> error, no measurement (a batch of step 1
            # lost in discovery may have been reported silent too: only step 2's report counts)
            pose_pub.publish(conversions.cell_pose_to_msg(WORLD, cell, 2,
                                                          p.node.get_clock().now().to_msg()))
            time.sleep(0.2)
            raw.publish(reading(10.0, 0.01))
            raw.publish(reading(12.0, 0.01))
            def silent_at_step_2() -> list[str]:
                return [e for e in errors if "at step 2" in e]
            p.spin_until(silent_at_step_2, 10.0, "silent sensor at step 2 on /diagnostics", [run])
            assert "2 of 5 readings" in silent_at_step_2()[0]
            assert "mission paused" in silent_at_step_2()[0]
            p.spin_until(lambda: "light sensor silent" in run.stderr("light_sensor"), 10.0,
                         "silence logged", [run])
            assert len(measurements) == 1
            for v in (11.0, 13.0, 9.0):                          # readings resume
                raw.publish(reading(v, 0.01))
            p.spin_until(lambda: len(measurements) == 2, 10.0, "measurement after resume", [run])
            assert measurements[1].step == 2 and measurements[1].value == pytest.approx(5.5)
        finally:
            p.close()


def test_operator_abort_pauses_placer_then_adjust_and_timeout(ros_isolation):
    """The real placer asks the pty operator; abort -> no configuration, mission paused. Then
    the probe asks again: an adjusted position comes back in ``applied``; then a timeout."""
    configs: list[LightConfiguration] = []
    params = field_params(ros_isolation.run_dir.parent, **{"/**": MISSION})
    placer = NodeSpec(name="placer", module="lightplace_ros.nodes.placer_node", params_file=params)
    op_spec = NodeSpec(name="operator", module="lightplace_ros.operator_prompt", params_file=params)
    op = PtyOperator(op_spec, ros_isolation.env, ros_isolation.run_dir)
    try:
        with launcher(ros_isolation, [placer], "operator") as run:
            p = RosProbe("probe_operator")
            try:
                p.node.create_subscription(LightConfiguration, "light_configuration",
                                           configs.append, HISTORY)
                p.spin_until(lambda: op.count("confirm configuration") >= 1, START_TIMEOUT,
                             "operator prompt for configuration 0", [run])
                assert "configuration 0 (step 0): place 4 lights" in op.output
                assert "brightness" not in op.output.split("configuration 0")[1]  # fixed lights
                assert "R robot, # obstacle" in op.output
                op.send("a")
                p.spin_until(lambda: "mission paused: aborted by the operator"
                             in run.stderr("placer"), 20.0, "placer paused", [run])
                assert configs == []
                # the probe asks directly: move light 2, confirm
                client = ActionClient(p.node, ApplyConfiguration, "apply_configuration")
                requested = np.array([[0.5, 0.5], [1.2, 3.0], [3.5, 3.5], [4.0, 0.6]])
                msg = conversions.configuration_to_msg(
                    Config(positions=requested, brightness=np.full(4, 0.4)), 7, 3)
                handle = send_goal(p, client, ApplyConfiguration.Goal(configuration=msg), [run])
                p.spin_until(lambda: op.count("confirm configuration") >= 2, 20.0, "second prompt", [run])
                op.send("m 2 0.9 9.0")                              # outside the workspace
                p.spin_until(lambda: op.count("not accepted") >= 1, 10.0, "refusal", [run])
                op.send("m 2 1.25 2.95")
                p.spin_until(lambda: op.count("confirm configuration") >= 4, 10.0, "redrawn", [run])
                op.send("y 7")
                status, response = goal_outcome(p, handle, 10.0, "result", [run])
                assert status == GoalStatus.STATUS_SUCCEEDED
                assert response.accepted and "light 2 moved to (1.25, 2.95)" in response.message
                applied = conversions.configuration_from_msg(response.applied)
                expected = requested.copy()
                expected[1] = (1.25, 2.95)
                np.testing.assert_array_equal(applied.positions, expected)
                np.testing.assert_array_equal(applied.brightness, np.ones(4))   # fixed brightness
                assert (response.applied.config_id, response.applied.step) == (7, 3)
            finally:
                p.close()
    finally:
        op.close()
    # a clear timeout, with its own prompt process and a short timeout
    op = PtyOperator(NodeSpec(name="operator", module="lightplace_ros.operator_prompt",
                              params_file=field_params(ros_isolation.run_dir.parent, **{
                                  "/**": MISSION, "operator": {"response_timeout": 1.5}})),
                     ros_isolation.env, ros_isolation.run_dir / "timeout")
    try:
        p = RosProbe("probe_operator_timeout")
        try:
            client = ActionClient(p.node, ApplyConfiguration, "apply_configuration")
            handle = send_goal(p, client, ApplyConfiguration.Goal(configuration=msg))
            status, result = goal_outcome(p, handle, 20.0, "timeout result")
            assert status == GoalStatus.STATUS_ABORTED and not result.accepted
            assert result.message == "operator did not confirm within 1.5 s"
            assert "timeout: no confirmation" in op.output
        finally:
            p.close()
    finally:
        op.close()


def test_operator_feedback_while_waiting_and_cancel_withdraws_the_prompt(ros_isolation):
    """Feedback arrives while the prompt waits; a cancelled goal withdraws the prompt (a clear
    line for the operator), ends canceled, and the next goal is prompted as usual."""
    params = field_params(ros_isolation.run_dir.parent, **{
        "/**": MISSION, "operator": {"feedback_period": 0.2}})
    op = PtyOperator(NodeSpec(name="operator", module="lightplace_ros.operator_prompt",
                              params_file=params), ros_isolation.env, ros_isolation.run_dir)
    feedback = []
    msg = conversions.configuration_to_msg(
        Config(positions=np.array([[0.5, 0.5], [1.2, 3.0], [3.5, 3.5], [4.0, 0.6]]),
               brightness=np.ones(4)), 5, 2)
    try:
        p = RosProbe("probe_operator_cancel")
        try:
            client = ActionClient(p.node, ApplyConfiguration, "apply_configuration")
            handle = send_goal(p, client, ApplyConfiguration.Goal(configuration=msg),
                           feedback=lambda m: feedback.append(m.feedback))
            p.spin_until(lambda: len(feedback) >= 3, 20.0, "feedback while waiting")
            assert op.count("confirm configuration") == 1                 # still waiting, unanswered
            assert {f.state for f in feedback} == {"waiting for the operator"}
            waited = [f.waited for f in feedback]
            assert waited == sorted(waited) and 0.0 < waited[0] < waited[-1]
            result_future = handle.get_result_async()
            assert not result_future.done()
            cancel = handle.cancel_goal_async()
            p.spin_until(cancel.done, 10.0, "cancel response")
            assert len(cancel.result().goals_canceling) == 1
            p.spin_until(result_future.done, 10.0, "canceled result")
            assert result_future.result().status == GoalStatus.STATUS_CANCELED
            result = result_future.result().result
            assert not result.accepted
            assert result.message == "withdrawn: the placer cancelled this request"
            p.spin_until(lambda: op.count("withdrawn:") >= 1, 10.0, "withdrawal shown")
            assert "do NOT place these lights" in op.output
            # the withdrawn prompt takes no answer; the next goal gets a fresh prompt
            handle = send_goal(p, client, ApplyConfiguration.Goal(configuration=msg))
            p.spin_until(lambda: op.count("confirm configuration") >= 2, 20.0, "next prompt")
            op.send("y 5")
            status, result = goal_outcome(p, handle, 10.0, "confirmed result")
            assert status == GoalStatus.STATUS_SUCCEEDED and result.accepted
            assert "Traceback" not in op.stderr()
        finally:
            p.close()
    finally:
        op.close()
