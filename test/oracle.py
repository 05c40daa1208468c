"""The check every node-graph test ends with: the graph's result equals the in-process mission."""
from __future__ import annotations

import pytest

from lightplace_ros.core.mission import MissionSettings, run_mission


def assert_equals_mission(graph: dict, settings: MissionSettings) -> None:
    """``graph`` (the result JSON of a graph run) is ``lightplace mission``'s for ``settings``."""
    oracle = run_mission(settings).to_json_dict(timings=False)
    assert graph["settings"] == oracle["settings"]
    assert graph["path"] == oracle["path"]
    assert graph["placement_steps"] == oracle["placement_steps"]
    assert graph["rmse_per_step"] == pytest.approx(oracle["rmse_per_step"], abs=1e-9)
    assert graph["log_likelihood_per_step"] == pytest.approx(oracle["log_likelihood_per_step"],
                                                             abs=1e-9)
    assert graph["final_configuration"] == oracle["final_configuration"]
