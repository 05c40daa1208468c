"""The node graph (real processes, headless) reproduces the in-process mission exactly."""
import pytest

from lightplace_ros.core.checkpoint import save_checkpoint
from lightplace_ros.core.mission import MissionSettings, run_mission
from lightplace_ros.graph import run_graph

pytestmark = pytest.mark.timeout(300)


def test_graph_equals_in_process_mission(ros_isolation):
    settings = MissionSettings(level="A", env_seed=1, seed=0, steps=15)
    oracle = run_mission(settings).to_json_dict(timings=False)
    # a planner checkpoint left by another run of the same mission must not be adopted
    stale = {"run_start": [1, 2], "step": 3, "cell": 0, "navigator": {"queue": [], "rng": None}}
    save_checkpoint(ros_isolation.run_dir / "planner_checkpoint.json", stale)
    measured = []
    graph = run_graph(settings, timeout=240, run_dir=ros_isolation.run_dir,
                      domain_id=ros_isolation.domain_id, progress=measured.append)
    assert measured == list(range(1, 16)), "progress: each step once, in order"
    assert len(oracle["placement_steps"]) >= 2, "the case must include a re-configuration"
    assert graph["path"] == oracle["path"]
    assert graph["placement_steps"] == oracle["placement_steps"]
    assert graph["final_rmse"] == pytest.approx(oracle["final_rmse"], abs=1e-9)
    assert graph["rmse_per_step"] == pytest.approx(oracle["rmse_per_step"], abs=1e-9)
    assert graph["log_likelihood_per_step"] == pytest.approx(oracle["log_likelihood_per_step"], abs=1e-9)
    assert graph["final_configuration"] == oracle["final_configuration"]
    assert "from another run; ignored" in (ros_isolation.run_dir / "planner.err").read_text()
