"""params/sim.yaml (used by launch/sim.launch.py) states the same defaults as MissionSettings."""
from dataclasses import asdict

import yaml

from lightplace_ros.core.mission import MissionSettings
from lightplace_ros.core.params import params_file


def test_sim_yaml_matches_mission_defaults():
    params = yaml.safe_load(params_file("sim.yaml").read_text())["/**"]["ros__parameters"]
    grid = {params.pop("grid_nx"), params.pop("grid_ny")}
    assert grid == {13}
    assert params == asdict(MissionSettings())
