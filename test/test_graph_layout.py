"""Which CPU each node process of the simulated graph runs on (pure: no process started)."""
from pathlib import Path

from lightplace_ros.core.settings import MissionSettings
from lightplace_ros.graph import PAIRED_ON_ONE_CPU, cpu_layout, sim_graph_specs
from lightplace_ros.ros_env import CPUS_ENV

NODES = ["recorder", "sim", "light_sensor", "belief", "planner", "placer", "mission_monitor"]


def test_two_cpus_put_belief_and_planner_on_one_and_the_rest_on_the_other():
    layout = cpu_layout(NODES, {5, 2})
    assert set(layout) == set(NODES)
    assert {name for name, cpus in layout.items() if cpus == {2}} == set(PAIRED_ON_ONE_CPU)
    assert {name for name, cpus in layout.items() if cpus == {5}} == set(NODES) - set(PAIRED_ON_ONE_CPU)


def test_one_or_more_than_two_cpus_pin_nothing():
    assert cpu_layout(NODES, {0}) == {}
    assert cpu_layout(NODES, {0, 1, 2}) == {}
    assert cpu_layout(NODES, set()) == {}


def test_graph_specs_carry_the_layout_in_each_process_environment():
    settings = MissionSettings(level="A", steps=3)
    pinned = sim_graph_specs(settings, Path("/tmp/result.json"), record="/tmp/run.mcap", cpus={0, 1})
    assert {spec.name: spec.env.get(CPUS_ENV) for spec in pinned} == {
        name: "0" if name in PAIRED_ON_ONE_CPU else "1" for name in NODES}
    free = sim_graph_specs(settings, Path("/tmp/result.json"), cpus={0, 1, 2, 3})
    assert all(CPUS_ENV not in spec.env for spec in free)
    assert all(CPUS_ENV not in spec.env for spec in sim_graph_specs(settings, Path("/tmp/r.json")))
