"""The result file the mission monitor writes (``lightplace graph``, ``sim.launch.py``) is the
document ``lightplace mission --json`` prints for the same settings: the same keys, the same
mission, and its ``references`` and ``metrics`` (issue 29)."""
from __future__ import annotations

import json

import pytest

from lightplace_ros.cli import main
from lightplace_ros.core.mission import MissionSettings
from lightplace_ros.graph import run_graph

pytestmark = pytest.mark.timeout(300)
#: what says when and how long, not what the mission did
TIMINGS = ("wall_seconds", "component_seconds", "step_seconds")


def _same(graph, mission, where: str = "") -> None:
    """Equal keys at every level; numbers equal to rounding (the graph's nodes compute on other
    processes), everything else exactly."""
    if isinstance(mission, dict):
        assert isinstance(graph, dict) and graph.keys() == mission.keys(), where
        for key in mission:
            _same(graph[key], mission[key], f"{where}.{key}")
    elif isinstance(mission, list):
        assert isinstance(graph, list) and len(graph) == len(mission), where
        for i, (g, m) in enumerate(zip(graph, mission)):
            _same(g, m, f"{where}[{i}]")
    elif isinstance(mission, float) and not isinstance(graph, bool):
        assert graph == pytest.approx(mission, abs=1e-9), where
    else:
        assert graph == mission, where


@pytest.mark.quick       # the quick tier's mission through the whole sim graph (3 steps)
def test_the_monitors_result_is_the_mission_json_document(ros_isolation, capsys):
    settings = MissionSettings(level="A", env_seed=1, seed=0, steps=3)
    graph = run_graph(settings, timeout=240, run_dir=ros_isolation.run_dir,
                      domain_id=ros_isolation.domain_id)
    assert main(["mission", "--level", "A", "--env-seed", "1", "--seed", "0", "--steps", "3",
                 "--json"]) == 0
    mission = json.loads(capsys.readouterr().out)
    assert {"references", "metrics"} <= graph.keys()
    assert graph.keys() == mission.keys()
    _same({k: v for k, v in graph.items() if k not in TIMINGS},
          {k: v for k, v in mission.items() if k not in TIMINGS})
