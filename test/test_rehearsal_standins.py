"""The rehearsal's stand-ins (issue 26): the simulated lux sensor behind a pty, read by the
unchanged serial driver, and the scripted operator. Pure parts first, then the nodes, each in
its own ROS domain, every wait on a condition."""
from __future__ import annotations

import os
import signal
import time
import zlib

import numpy as np
import pytest

from lightplace_ros.core.field.simulated_sensor import (Dwell, dwell_noise, reading_line,
                                                         sensor_value)
from lightplace_ros.core.field.sensor_buffer import StopBuffer
from lightplace_ros.core.light.lighting import LightConfiguration as Config
from lightplace_ros.core.light.scenario import make_scenario
from lightplace_ros.core.mission import SimulatedEnvironment

pytestmark = pytest.mark.timeout(120)
MISSION = {"level": "field", "env_seed": 1, "seed": 0, "steps": 4}
SCENARIO = make_scenario("field", 1, 0)
WORLD = SCENARIO.world
SENSOR_A = 3070.811


def _noise(cell: int, config_id: int, cycle: int, std: float) -> np.ndarray:
    """A dwell's noise, derived here from first principles: numpy's generator seeded with
    (env_seed, seed, cell, config_id + 1, crc32 of the component's name)."""
    sequence = np.random.SeedSequence([1, 0, cell, config_id + 1, zlib.crc32(b"simulated_lux")])
    return std * np.random.default_rng(sequence).standard_normal(cycle)


# --- pure --------------------------------------------------------------------------------------
def test_dwell_noise_is_the_dwells_own_stream():
    table = dwell_noise(1, 0, 7, 2, 15, 2.5)
    np.testing.assert_array_equal(table, _noise(7, 2, 15, 2.5))
    np.testing.assert_array_equal(dwell_noise(1, 0, 7, 2, 15, 2.5), table)     # any process
    assert not np.array_equal(dwell_noise(1, 0, 8, 2, 15, 2.5), table)         # another cell
    assert not np.array_equal(dwell_noise(1, 0, 7, 3, 15, 2.5), table)         # other lights
    assert not np.array_equal(dwell_noise(1, 1, 7, 2, 15, 2.5), table)         # another run
    np.testing.assert_array_equal(dwell_noise(1, 0, 7, 2, 5, 2.5), table[:5])  # a prefix
    assert np.all(dwell_noise(1, 0, 7, 2, 15, 0.0) == 0.0)
    for bad in ((0, 1.0), (2.5, 1.0), (15, -1.0)):
        with pytest.raises(ValueError):
            dwell_noise(1, 0, 7, 2, *bad)


def test_any_cycle_of_consecutive_readings_has_the_same_median_and_variance():
    """The light sensor's buffer of N = cycle readings, started at any line of the stop."""
    truth, cycle = 40.0, 15
    noise = dwell_noise(1, 0, 3, 0, cycle, 1.0)
    lines = [float(reading_line(truth + noise[j % cycle], SENSOR_A).split()[0])
             for j in range(4 * cycle)]
    outcomes = set()
    for start in range(2 * cycle):
        buffer = StopBuffer(cycle, 0.0, variance_floor=0.0)
        for value in lines[start:]:
            buffer.add(value, 1.0)
        outcomes.add((buffer.median(), round(buffer.variance(), 12)))
    assert len(outcomes) == 1


def test_reading_lines_as_a_sketch_prints_them():
    assert reading_line(13.43, SENSOR_A) == f"{13.43 * SENSOR_A / 100:.2f} lx\n"
    assert reading_line(13.43, SENSOR_A) == "412.41 lx\n"
    assert reading_line(-0.5, SENSOR_A) == "0.00 lx\n"         # a lux sensor reads >= 0
    assert sensor_value(100.0, 200.0) == 200.0


def test_dwell_changes_with_the_cell_and_the_lights_and_settles():
    dwell = Dwell(settle_time=0.1)
    assert not dwell.writing(0.0)                                   # no cell yet
    assert dwell.on_cell(4, 10.0) and not dwell.on_cell(4, 10.05)   # the same cell again
    assert not dwell.writing(10.05) and dwell.writing(10.11)
    dwell.j = 7
    assert dwell.on_configuration(0, 10.2) and dwell.j == 0         # the lights changed
    assert not dwell.writing(10.25) and dwell.writing(10.31)
    assert not dwell.on_configuration(0, 10.4) and dwell.writing(10.4)
    dwell.j = 3
    assert dwell.on_cell(5, 11.0) and dwell.j == 0 and (dwell.cell, dwell.config_id) == (5, 0)


# --- nodes -------------------------------------------------------------------------------------
rclpy = pytest.importorskip("rclpy")

from action_msgs.msg import GoalStatus  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from sensor_msgs.msg import Illuminance  # noqa: E402

from lightplace_msgs.action import ApplyConfiguration  # noqa: E402
from lightplace_msgs.msg import LightConfiguration  # noqa: E402

from lightplace_ros import conversions  # noqa: E402
from lightplace_ros.launcher import NodeSpec  # noqa: E402
from lightplace_ros.nodes.qos import DIAGNOSTICS, HISTORY  # noqa: E402

from field_helpers import (START_TIMEOUT, RosProbe, goal_outcome, launcher,  # noqa: E402
                           send_goal)

LIGHTS = np.array([[0.5, 0.5], [1.2, 3.0], [3.5, 3.5], [4.0, 0.6]])
CYCLE, STD = 5, 3.0


def _expected_cycle(config: Config | None, config_id: int, cell: int, cycle: int = CYCLE,
                    std: float = STD) -> list[float]:
    """The cycle of readings in ``cell`` under configuration ``config_id`` as the driver parses
    them, from the simulated truth."""
    env = SimulatedEnvironment(SCENARIO, 0.0, np.random.default_rng(0))
    if config is not None:
        env.apply_configuration(config)
    truth = (SCENARIO.unknown if config is None else env.true_total)[WORLD.free_index[cell]]
    return [float(f"{max(0.0, (truth + n) * SENSOR_A / 100.0):.2f}")
            for n in _noise(cell, config_id, cycle, std)]


def _in_cycle(values: list[float], cycle: list[float]) -> bool:
    """``values`` are consecutive lines of ``cycle`` (starting anywhere in it)."""
    if not values:
        return True
    if values[0] not in cycle:
        return False
    start = cycle.index(values[0])
    return values == [cycle[(start + i) % len(cycle)] for i in range(len(values))]


def _lux(link) -> NodeSpec:
    return NodeSpec(name="simulated_lux", module="lightplace_ros.nodes.simulated_lux_node",
                    parameters={**MISSION, "device_link": str(link), "cycle": CYCLE,
                                "noise_std": STD, "rate_hz": 100.0})


def test_simulated_lux_refuses_a_device_link_that_is_a_file(ros_isolation, tmp_path):
    taken = tmp_path / "ttyACM0"
    taken.write_text("not a link")
    with launcher(ros_isolation, [_lux(taken)], "refused") as run:
        run.wait_for(lambda: run.poll() is not None, START_TIMEOUT)
        assert run.result.returncodes["simulated_lux"] == 2
        assert f"device_link '{taken}' must be a symlink" in run.stderr("simulated_lux")
    assert taken.read_text() == "not a link"


@pytest.mark.quick       # the quick tier's field nodes: a stand-in and the serial driver
def test_simulated_lux_through_the_serial_driver(ros_isolation, tmp_path):
    """Cyclic readings of the true light in the robot's cell (from odometry), none from the
    banner (the driver's skipped lines, counted on /diagnostics), and the same cycle from a
    restarted process (kill -9)."""
    link = tmp_path / "lux"
    link.symlink_to(tmp_path / "gone")          # a stale link from an earlier run: replaced
    readings: list[float] = []
    driver_status: dict[str, str] = {}
    serial = NodeSpec(name="serial_lux", module="lightplace_ros.nodes.serial_lux_node",
                      parameters={"device": str(link), "reopen_period": 0.2,
                                  "silence_timeout": 0.5})
    config = Config(positions=LIGHTS, brightness=np.ones(4))
    cells = [int(WORLD.free_cells[3]), int(WORLD.free_cells[40])]
    with launcher(ros_isolation, [serial], "driver") as driver:
        lux = launcher(ros_isolation, [_lux(link)], "lux_1").start()
        p = RosProbe("probe_lux")
        try:
            watch = [driver, lux]
            p.node.create_subscription(Illuminance, "light_sensor/raw",
                                       lambda m: readings.append(m.illuminance), 1000)
            odom_pub = p.node.create_publisher(Odometry, "odom", 10)
            robot = {"cell": cells[0]}

            def publish_odom() -> None:
                """The robot at its cell's centre (the grid is the odometry frame here)."""
                msg = Odometry()
                (msg.pose.pose.position.x, msg.pose.pose.position.y) = \
                    WORLD.cell_centres[robot["cell"]]
                odom_pub.publish(msg)
            p.node.create_timer(0.02, publish_odom)
            config_pub = p.node.create_publisher(LightConfiguration, "light_configuration",
                                                 HISTORY)
            p.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: [
                driver_status.update({v.key: v.value for v in s.values})
                for s in m.status if s.name == "serial_lux"], DIAGNOSTICS)

            def skipped() -> int:
                return int(driver_status.get("dropped inputs", 0))
            p.spin_until(lambda: skipped() >= 2, START_TIMEOUT, "the banner skipped", watch)
            assert "'lux sensor ready'" in driver.stderr("serial_lux")
            assert readings == []                      # no lights, no step-0 pose: nothing
            config_pub.publish(conversions.configuration_to_msg(config, 0, 0))
            p.spin_until(lambda: "configuration 0 in place" in lux.stderr("simulated_lux"),
                         START_TIMEOUT, "the configuration at the sensor", watch)
            # the first cell: its cycle, over and over
            stop1 = _expected_cycle(config, 0, cells[0])
            p.spin_until(lambda: len(readings) >= 3 * CYCLE, 20.0, "stop 1's readings", watch)
            assert _in_cycle(readings, stop1), (readings, stop1)
            # another cell: its own cycle, once odometry shows the robot there
            before = len(readings)
            robot["cell"] = cells[1]
            stop2 = _expected_cycle(config, 0, cells[1])
            p.spin_until(lambda: len(readings) >= before + 3 * CYCLE, 20.0, "stop 2", watch)
            started = next(i for i in range(before, len(readings)) if _in_cycle(readings[i:], stop2))
            assert _in_cycle(readings[before:started], stop1)     # stop 1's until then
            assert _in_cycle(readings[started:], stop2), (readings[started:], stop2)
            assert not set(stop1) & set(stop2)
            # kill -9 and start again: same cell, same cycle
            os.kill(lux.pid("simulated_lux"), signal.SIGKILL)
            p.spin_until(lambda: "unplugged" in driver.stderr("serial_lux")
                         or "disappeared" in driver.stderr("serial_lux"), 10.0, "unplug",
                         [driver])
            lux.stop()
            killed = len(readings)
            lux = launcher(ros_isolation, [_lux(link)], "lux_2").start()
            watch = [driver, lux]
            p.spin_until(lambda: skipped() >= 4, START_TIMEOUT, "the banner again", watch)
            p.spin_until(lambda: len(readings) >= killed + 3 * CYCLE, 20.0, "after restart",
                         watch)
            after = readings[killed:]
            assert _in_cycle(after, stop2)
            assert "Traceback" not in lux.stderr("simulated_lux")
        finally:
            p.close()
            lux.stop()
    assert not link.exists() and not link.is_symlink()         # unplugged on a clean stop


def test_scripted_operator_confirms_aborts_once_refuses_and_cancels(ros_isolation):
    spec = NodeSpec(name="operator", module="lightplace_ros.nodes.scripted_operator_node",
                    parameters={**MISSION, "delay": 2.0, "time_scale": 2.0,
                                "feedback_period": 0.5, "abort_once": [1]})
    obstacle = WORLD.cell_centres[int(np.flatnonzero(~WORLD.free_mask)[0])]

    def goal(config_id: int, step: int, lights=LIGHTS) -> ApplyConfiguration.Goal:
        return ApplyConfiguration.Goal(configuration=conversions.configuration_to_msg(
            Config(positions=lights, brightness=np.ones(len(lights))), config_id, step))

    with launcher(ros_isolation, [spec], "operator") as run:
        p = RosProbe("probe_scripted_operator")
        try:
            client = ActionClient(p.node, ApplyConfiguration, "apply_configuration")
            feedback = []

            def ask(config_id, step, lights=LIGHTS, timeout=10.0):
                began = time.monotonic()
                handle = send_goal(p, client, goal(config_id, step, lights), [run],
                                   lambda m: feedback.append(m.feedback))
                status, result = goal_outcome(p, handle, timeout, f"answer to {config_id}", [run])
                return status, result, time.monotonic() - began
            # confirmed as requested after delay / time_scale = 1 s, feedback every 0.25 s
            status, result, took = ask(0, 0)
            assert status == GoalStatus.STATUS_SUCCEEDED and result.accepted
            assert result.message == "confirmed by the operator (scripted)"
            assert result.applied == goal(0, 0).configuration
            assert took >= 1.0
            assert {f.state for f in feedback} == {"waiting for the operator (scripted)"}
            assert len(feedback) >= 2 and [f.waited for f in feedback] == sorted(
                f.waited for f in feedback) and feedback[-1].waited <= 2.0
            # asked again (a restarted placer): the same answer at once
            feedback.clear()
            status, again, _ = ask(0, 0)
            assert status == GoalStatus.STATUS_SUCCEEDED and again == result and not feedback
            p.spin_until(lambda: "(answered again)" in run.stderr("operator"), 10.0, "log", [run])
            # abort_once: the first request of configuration 1 pauses the mission, the next is
            # confirmed
            status, result, took = ask(1, 5)
            assert status == GoalStatus.STATUS_ABORTED and not result.accepted
            assert result.message == "aborted by the operator (scripted)"
            assert not result.ask_again and took >= 1.0
            status, result, _ = ask(1, 5)
            assert status == GoalStatus.STATUS_SUCCEEDED and result.accepted
            # a light inside an obstacle or outside the workspace: refused at once
            status, result, _ = ask(2, 7, np.array([[0.5, 0.5], obstacle, [9.0, 0.5]]))
            assert status == GoalStatus.STATUS_ABORTED and not result.accepted
            assert result.message == ("configuration 2 refused: light 2 inside an obstacle; "
                                      "light 3 outside the workspace [0, 4.55] x [0, 4.55]")
            # one request at a time: another one meanwhile is refused; a cancelled goal ends
            # canceled
            handle = send_goal(p, client, goal(3, 9), [run])
            other = client.send_goal_async(goal(4, 9))
            p.spin_until(other.done, 10.0, "the other request accepted", [run])
            status, result = goal_outcome(p, other.result(), 10.0, "the other's answer", [run])
            assert status == GoalStatus.STATUS_ABORTED
            assert result.message == ("configuration 4 refused: the operator is still placing "
                                      "configuration 3")
            cancel = handle.cancel_goal_async()
            p.spin_until(cancel.done, 10.0, "cancel response", [run])
            status, result = goal_outcome(p, handle, 10.0, "canceled result", [run])
            assert status == GoalStatus.STATUS_CANCELED and not result.accepted
            assert result.message == "withdrawn: the placer cancelled this request"
            # one line per request and per answer
            p.spin_until(lambda: run.stderr("operator").count("answer: configuration") == 7,
                         10.0, "every answer logged", [run])
            assert run.stderr("operator").count("request for configuration") == 7
            assert "Traceback" not in run.stderr("operator")
        finally:
            p.close()


def test_light_sensor_measures_the_median_of_each_stops_cycle(ros_isolation, tmp_path):
    """With the real bridge driving the Kobuki stand-in and the field's buffered ingestion
    (15 readings a stop): each stop's measurement is the median of its cycle, so no reading
    of a past stop or of the drive got into a buffer."""
    from lightplace_msgs.action import GoToCell
    from lightplace_msgs.msg import Measurement

    from field_helpers import field_params
    link = tmp_path / "lux"
    params = field_params(tmp_path / "params", **{
        "/**": MISSION, "serial_lux": {"device": str(link)},
        "turtlebot_bridge": {"max_linear": 0.5, "max_angular": 2.0, "control_rate_hz": 50.0}})
    x, y = WORLD.cell_centres[SCENARIO.start_cell]
    specs = [NodeSpec(name="kobuki", module="lightplace_ros.nodes.kobuki_standin_node",
                      parameters={"x": float(x), "y": float(y), "time_scale": 3.0})]
    specs += [NodeSpec(name=name, module=f"lightplace_ros.nodes.{name}_node", params_file=params)
              for name in ("turtlebot_bridge", "serial_lux", "light_sensor")]
    specs.append(NodeSpec(name="simulated_lux", module="lightplace_ros.nodes.simulated_lux_node",
                          params_file=params, parameters={"device_link": str(link),
                                                          "noise_std": 1.0, "cycle": 15}))
    config = Config(positions=LIGHTS, brightness=np.ones(4))
    route = [SCENARIO.start_cell]
    for _ in range(3):
        route.append(next(c for c in WORLD.move_graph[route[-1]] if c not in route))
    measurements: dict[int, Measurement] = {}
    with launcher(ros_isolation, specs, "stops") as run:
        p = RosProbe("probe_stops")
        try:
            config_pub = p.node.create_publisher(LightConfiguration, "light_configuration",
                                                 HISTORY)
            config_pub.publish(conversions.configuration_to_msg(config, 0, 0))
            p.node.create_subscription(Measurement, "measurement",
                                       lambda m: measurements.setdefault(m.step, m), HISTORY)
            client = ActionClient(p.node, GoToCell, "go_to_cell")
            for step, cell in enumerate(route[1:], start=1):
                handle = send_goal(p, client, GoToCell.Goal(step=step, cell=cell), [run])
                status, result = goal_outcome(p, handle, 40.0, f"step {step}", [run])
                assert result.success, result.message
                p.spin_until(lambda: step in measurements, 20.0, f"measurement {step}", [run])
        finally:
            p.close()
    for step, cell in enumerate(route[1:], start=1):
        # the light sensor scales by INTENSITY_CONSTANT / sensor_intensity_constant, one factor
        cycle = np.array(_expected_cycle(config, 0, cell, 15, 1.0)) * (100.0 / SENSOR_A)
        assert measurements[step].cell == cell
        assert measurements[step].value == float(np.median(cycle)), step
        assert measurements[step].variance == pytest.approx(
            max(1.0, 0.5 * np.pi * np.var(cycle, ddof=1) / 15), rel=1e-12)
