"""A short field-configured mission end to end (issue 8, "Done means" 1 and the adjusted-position
part of 2): Kobuki stand-in + Turtlebot bridge, the serial lux driver reading a pty the test
writes (the light the stand-in's position would see, in sensor units), buffered ingestion,
belief, planner, placer and a scripted operator on a pty who moves light 1 of every
configuration 0.1 m along x. The mission completes; every belief is built on the positions the
operator reported, not the requested ones."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from lightplace_ros import conversions  # noqa: E402
from lightplace_ros.core.mission import (MissionSettings, Reconfigurer,  # noqa: E402
                                         SimulatedEnvironment, transport_basis)
from lightplace_ros.core.light.scenario import make_scenario, prediction_model  # noqa: E402
from lightplace_ros.core.light.lighting import LightConfiguration as Config  # noqa: E402

from field_helpers import run_field_mission  # noqa: E402

pytestmark = pytest.mark.timeout(150)
STEPS = 4


def test_field_mission_completes_with_standin_pty_sensor_and_scripted_operator(ros_isolation):
    settings = MissionSettings(level="field", env_seed=1, seed=0, steps=STEPS, planner_depth=7)
    scenario = make_scenario("field", 1, 0)
    world = scenario.world
    run = run_field_mission(ros_isolation, STEPS, move_first_light=True, timeout=120.0)
    for name in ("turtlebot_bridge", "light_sensor", "planner", "placer", "serial_lux"):
        assert "Traceback" not in run.stderr[name], run.stderr[name]
    reports, configs, beliefs, measurements = run.reports, run.configs, run.beliefs, run.measurements
    requested_all = run.requested
    requested = {cid: shown[0] for cid, shown in requested_all.items()}
    env = SimulatedEnvironment(scenario, 0.0, settings.rng("test"))
    assert sorted(reports) == list(range(STEPS + 1))
    assert [m.step for m in measurements] == list(range(1, STEPS + 1))
    assert run.readings_written > 0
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
