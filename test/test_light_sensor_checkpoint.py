"""The light sensor's measurements survive its death (issue 26): killed with SIGKILL
mid-mission and restarted on its checkpoint, it publishes every measurement again, and a fresh
subscriber gets each step exactly once, with the values first published."""
from __future__ import annotations

import json
import os
import signal
from dataclasses import replace

import pytest

rclpy = pytest.importorskip("rclpy")

from lightplace_msgs.msg import Measurement  # noqa: E402

from field_helpers import RosProbe, launcher  # noqa: E402
from lightplace_ros.core.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from lightplace_ros.core.mission import MissionSettings, run_mission  # noqa: E402
from lightplace_ros.graph import checkpoint_file, sim_graph_specs  # noqa: E402
from lightplace_ros.nodes.qos import HISTORY  # noqa: E402

pytestmark = pytest.mark.timeout(300)
START_TIMEOUT = 90.0


def test_light_sensor_killed_publishes_every_measurement_again(ros_isolation):
    settings = MissionSettings(level="A", env_seed=1, seed=0, steps=14)
    oracle = run_mission(settings).to_json_dict(timings=False)
    result_file = ros_isolation.run_dir / "result.json"
    checkpoint = checkpoint_file(result_file, "light_sensor")
    # a file of another run: ignored
    save_checkpoint(checkpoint, {"run": [1, 2], "measurements": []})
    specs = sim_graph_specs(settings, result_file)
    sensor = next(replace(s, parameters={**s.parameters, "checkpoint_file": str(checkpoint)})
                  for s in specs if s.name == "light_sensor")
    rest = [s for s in specs if s.name != "light_sensor"]
    first_seen: dict[int, Measurement] = {}   # step -> the first copy the probe got
    p = RosProbe("probe_sensor_checkpoint")
    try:
        p.node.create_subscription(Measurement, "measurement",
                                   lambda m: first_seen.setdefault(m.step, m), HISTORY)
        graph = launcher(ros_isolation, rest, "graph")
        first = launcher(ros_isolation, [sensor], "sensor_1")
        with graph, first:
            p.spin_until(lambda: len(first_seen) >= 3, START_TIMEOUT, "three measurements",
                         [graph, first])
            os.kill(first.pid("light_sensor"), signal.SIGKILL)
            first.stop()
            killed_after = max(first_seen)
            assert killed_after < settings.steps, "the mission ended before the kill"
            assert "from another run; ignored" in first.stderr("light_sensor")
            with launcher(ros_isolation, [sensor], "sensor_2") as second:
                p.spin_until(lambda: graph.poll() is not None, 120.0,
                             "the mission to complete after the restart", [second])
                assert graph.result.ok, graph.result.message + "\n" + graph.result.stderr_tail
                fresh: list[Measurement] = []
                p.node.create_subscription(Measurement, "measurement", fresh.append, HISTORY)
                p.spin_until(lambda: {m.step for m in fresh} >= set(range(1, settings.steps + 1)),
                             30.0, "every measurement at a fresh subscriber", [second])
                stderr = second.stderr("light_sensor")
        assert "resuming after step" in stderr and "Traceback" not in stderr
    finally:
        p.close()
    # every step once, in order, with the value first published
    assert [m.step for m in fresh] == list(range(1, settings.steps + 1))
    for m in fresh:
        assert (m.value, m.cell, m.config_id) == (first_seen[m.step].value, first_seen[m.step].cell,
                                                  first_seen[m.step].config_id)
    saved = load_checkpoint(checkpoint)
    assert len(saved["measurements"]) == settings.steps
    result = json.loads(result_file.read_text(encoding="utf-8"))
    assert result["path"] == oracle["path"]
    assert result["rmse_per_step"] == pytest.approx(oracle["rmse_per_step"], abs=1e-9)


def test_buffered_light_sensor_restarted_goes_on_after_its_last_measurement(ros_isolation):
    """The field's mode (a median of ``buffer_size`` readings per stop): the restarted node
    publishes step 1 again, does not measure it a second time from the replayed poses, and
    measures step 2 when its pose comes."""
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from sensor_msgs.msg import Illuminance

    from lightplace_msgs.msg import CellPose, LightConfiguration
    from lightplace_ros import conversions
    from lightplace_ros.core.light.lighting import LightConfiguration as Config
    from lightplace_ros.core.light.scenario import make_scenario
    from lightplace_ros.launcher import NodeSpec

    world = make_scenario("A", 1, 0).world
    checkpoint = ros_isolation.run_dir / "light_sensor.json"
    spec = NodeSpec(name="light_sensor", module="lightplace_ros.nodes.light_sensor_node",
                    parameters={"buffer_size": 3, "checkpoint_file": str(checkpoint)})
    got: list[Measurement] = []
    p = RosProbe("probe_buffered_checkpoint")
    try:
        p.node.create_subscription(Measurement, "measurement", got.append, HISTORY)
        raw = p.node.create_publisher(Illuminance, "light_sensor/raw", 10)
        poses = p.node.create_publisher(CellPose, "robot_pose", HISTORY)
        configs = p.node.create_publisher(LightConfiguration, "light_configuration", QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        now = lambda: p.node.get_clock().now().to_msg()  # noqa: E731

        def measure(step: int, value: float, watch) -> None:
            poses.publish(conversions.cell_pose_to_msg(world, int(world.free_cells[step]), step,
                                                       now()))

            def measured() -> bool:
                raw.publish(Illuminance(header=conversions.header(now()), illuminance=value))
                return any(m.step == step for m in got)
            p.spin_until(measured, 30.0, f"the measurement of step {step}", watch)

        first = launcher(ros_isolation, [spec], "sensor_1")
        with first:
            p.spin_until(lambda: raw.get_subscription_count() and poses.get_subscription_count()
                         and configs.get_subscription_count(), START_TIMEOUT, "the light sensor",
                         [first])
            configs.publish(conversions.configuration_to_msg(Config(
                positions=world.cell_centres[world.free_cells[:1]], brightness=[0.5]), 0, 0, now()))
            poses.publish(conversions.cell_pose_to_msg(world, int(world.free_cells[0]), 0, now()))
            measure(1, 10.0, [first])
            os.kill(first.pid("light_sensor"), signal.SIGKILL)
        with launcher(ros_isolation, [spec], "sensor_2") as second:
            p.spin_until(lambda: [m.step for m in got] == [1, 1], START_TIMEOUT,
                         "step 1 published again", [second])
            measure(2, 20.0, [second])
            stderr = second.stderr("light_sensor")
    finally:
        p.close()
    assert [(m.step, m.value) for m in got] == [(1, 10.0), (1, 10.0), (2, 20.0)]
    assert "resuming after step 1: 1 measurements published again" in stderr
