"""A short field-configured mission end to end (issue 8, "Done means" 1 and the adjusted-position
part of 2): Kobuki stand-in + Turtlebot bridge, the serial lux driver reading a pty the test
writes (the light the stand-in's position would see, in sensor units), buffered ingestion,
belief, planner, placer and a scripted operator on a pty who moves light 1 of every
configuration 0.1 m along x. The mission completes; every belief is built on the positions the
operator reported, not the requested ones."""
from __future__ import annotations

import threading
from dataclasses import asdict, replace

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry  # noqa: E402

from lightplace_msgs.msg import BeliefState, LightConfiguration, Measurement, StepReport  # noqa: E402

from lightplace_ros import conversions  # noqa: E402
from lightplace_ros.core.mission import (MissionSettings, Reconfigurer,  # noqa: E402
                                         SimulatedEnvironment, transport_basis)
from lightplace_ros.core.light.scenario import INTENSITY_CONSTANT, make_scenario, prediction_model  # noqa: E402
from lightplace_ros.core.light.lighting import LightConfiguration as Config  # noqa: E402
from lightplace_ros.launcher import NodeSpec  # noqa: E402
from lightplace_ros.nodes.qos import BELIEF, HISTORY  # noqa: E402

from field_helpers import (START_TIMEOUT, PtyOperator, PtySensor, RosProbe, field_params,  # noqa: E402
                           launcher)

pytestmark = pytest.mark.timeout(150)
STEPS = 4
SENSOR_A = 3070.811  # params/field.yaml's sensor_intensity_constant


def test_field_mission_completes_with_standin_pty_sensor_and_scripted_operator(ros_isolation):
    mission = {"steps": STEPS}
    settings = MissionSettings(level="field", env_seed=1, seed=0, steps=STEPS, planner_depth=7)
    scenario = make_scenario("field", 1, 0)
    world = scenario.world
    sensor = PtySensor()
    params = field_params(ros_isolation.run_dir.parent, **{
        "/**": mission,
        "serial_lux": {"device": sensor.device},
        "light_sensor": {"buffer_size": 5},
        "turtlebot_bridge": {"max_linear": 0.5, "max_angular": 2.0},
        "operator": {"response_timeout": 60.0}})
    x0, y0 = world.cell_centres[scenario.start_cell]
    specs = [NodeSpec(name="kobuki", module="lightplace_ros.nodes.kobuki_standin_node",
                      parameters={"x": float(x0), "y": float(y0)})]
    specs += [NodeSpec(name=name, module=f"lightplace_ros.nodes.{module}", params_file=params)
              for name, module in (("turtlebot_bridge", "turtlebot_bridge_node"),
                                   ("serial_lux", "serial_lux_node"),
                                   ("light_sensor", "light_sensor_node"),
                                   ("belief", "belief_node"), ("planner", "planner_node"),
                                   ("placer", "placer_node"))]
    operator = PtyOperator(NodeSpec(name="operator", module="lightplace_ros.operator_prompt",
                                    params_file=params), ros_isolation.env, ros_isolation.run_dir)
    requested: dict[int, np.ndarray] = {}       # light 1 as the prompt showed it
    requested_all: dict[int, np.ndarray] = {}   # every light as the prompt showed it
    stop = threading.Event()

    def script() -> None:
        """Move light 1 by +0.1 m in x on every prompt, then confirm."""
        answered = 0
        while not stop.wait(0.05):
            if operator.count("confirm configuration") > 2 * answered:
                text = operator.output.split("=== configuration ")[-1]
                config_id = int(text.split()[0])
                lines = [l for l in text.splitlines() if l.strip().startswith("light ")]
                shown = np.array([[float(l.split(f"{axis} = ")[1].split()[0]) for axis in "xy"]
                                  for l in lines])
                requested_all[config_id] = shown
                x, y = requested[config_id] = shown[0]
                operator.send(f"m 1 {x + 0.1:.2f} {y:.2f}")
                while operator.count("confirm configuration") < 2 * answered + 2 and not stop.wait(0.05):
                    pass
                operator.send(f"y {config_id}")
                answered += 1

    reports: dict[int, StepReport] = {}
    configs: dict[int, LightConfiguration] = {}
    beliefs: list[BeliefState] = []
    measurements: list[Measurement] = []
    env = SimulatedEnvironment(scenario, 0.0, settings.rng("test"))
    odom: list[Odometry] = []
    written = [0]
    thread = threading.Thread(target=script, daemon=True)
    thread.start()
    try:
        with launcher(ros_isolation, specs, "mission") as run:
            p = RosProbe("probe_field")
            try:
                def on_config(msg):
                    configs[msg.config_id] = msg
                    env.apply_configuration(conversions.configuration_from_msg(msg))

                def write_reading():
                    """The 'sensor': light at the stand-in's cell, in sensor units, 50 Hz."""
                    if not odom or env.true_total is None:
                        return
                    pos = odom[-1].pose.pose.position
                    cell = world.nearest_cell((pos.x, pos.y))
                    if world.free_index[cell] < 0:
                        return
                    value = env.true_total[world.free_index[cell]] * SENSOR_A / INTENSITY_CONSTANT
                    sensor.write(f"{value:.3f}\n")
                    written[0] += 1

                p.node.create_subscription(StepReport, "step_report",
                                           lambda m: reports.__setitem__(m.step, m), HISTORY)
                p.node.create_subscription(LightConfiguration, "light_configuration", on_config,
                                           HISTORY)
                p.node.create_subscription(BeliefState, "belief", beliefs.append, BELIEF)
                p.node.create_subscription(Measurement, "measurement", measurements.append, HISTORY)
                p.node.create_subscription(Odometry, "odom", odom.append, 10)
                p.node.create_timer(0.02, write_reading)
                p.spin_until(lambda: STEPS in reports, 120.0, f"step report {STEPS}", [run])
            finally:
                p.close()
            for name in ("turtlebot_bridge", "light_sensor", "planner", "placer", "serial_lux"):
                assert "Traceback" not in run.stderr(name), run.stderr(name)
            assert "mission complete" in run.stderr("placer") or STEPS in reports
    finally:
        stop.set()
        operator.close()
    assert sorted(reports) == list(range(STEPS + 1))
    assert [m.step for m in measurements] == list(range(1, STEPS + 1))
    assert written[0] > 0
    # every measurement is the median of real readings at the measured cell (sensor -> model units)
    for m in measurements:
        truth = None
        for cid in sorted(configs):
            if cid <= m.config_id:
                env.apply_configuration(conversions.configuration_from_msg(configs[cid]))
                truth = env.true_total[world.free_index[m.cell]]
        assert m.value == pytest.approx(truth, rel=1e-3, abs=1e-3)
    # the operator's adjusted positions are what the graph and the belief use
    prediction = prediction_model(world)
    points = world.cell_centres[world.free_cells]
    assert requested and set(requested) == set(configs)
    for cid, msg in configs.items():
        applied = conversions.configuration_from_msg(msg)
        assert applied.positions[0] == pytest.approx(requested[cid] + [0.1, 0.0], abs=0.006)
        np.testing.assert_array_equal(applied.brightness, 1.0)      # fixed-brightness lights
    # params/field.yaml's fixed_brightness reaches the placer: it plans for undimmable lights
    initial = {}
    for fixed in (1.0, 0.0):
        planner = Reconfigurer(scenario, replace(settings, fixed_brightness=fixed),
                               transport_basis(scenario), settings.rng("placer"))
        initial[fixed] = planner.place(np.zeros(world.free_cells.size)).positions
    np.testing.assert_allclose(requested_all[0], initial[1.0], atol=0.006)
    assert np.abs(initial[0.0] - initial[1.0]).max() > 0.02
    first = next(b for b in beliefs if (b.step, b.config_id) == (0, 0))
    applied0 = conversions.configuration_from_msg(configs[0])
    asked_positions = applied0.positions.copy()
    asked_positions[0] = requested[0]
    asked0 = Config(positions=asked_positions, brightness=applied0.brightness)
    np.testing.assert_allclose(first.mean_configured, prediction.intensity(applied0, points),
                               rtol=1e-9, atol=1e-9)
    assert np.abs(np.array(first.mean_configured) - prediction.intensity(asked0, points)).max() > 1e-3
