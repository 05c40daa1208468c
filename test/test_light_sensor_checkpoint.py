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
