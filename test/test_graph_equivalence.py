"""The node graph (real processes, headless) reproduces the in-process mission exactly."""
import pytest

from lightplace_ros.bag.rebuild import rebuild
from lightplace_ros.bench.graph import PLAIN_STEP, RECONFIGURATION_STEP, read_trace, step_hops
from lightplace_ros.core.checkpoint import save_checkpoint
from lightplace_ros.core.mission import MissionSettings, run_mission
from lightplace_ros.graph import CHECKPOINTED, checkpoint_file, run_graph

pytestmark = pytest.mark.timeout(300)


def test_graph_equals_in_process_mission(ros_isolation):
    settings = MissionSettings(level="A", env_seed=1, seed=0, steps=15)
    oracle = run_mission(settings).to_json_dict(timings=False)
    # checkpoints an earlier mission left in the folder: a new run starts afresh (with the sim's
    # and the placer's both there, each waited for the other to say which run this is)
    for node in CHECKPOINTED:
        save_checkpoint(checkpoint_file(ros_isolation.run_dir / "result.json", node),
                        {"run": [1, 2], "run_start": [1, 2]})
    measured = []
    trace = ros_isolation.run_dir / "trace.txt"
    bag = ros_isolation.run_dir / "mission.mcap"
    graph = run_graph(settings, timeout=240, run_dir=ros_isolation.run_dir,
                      domain_id=ros_isolation.domain_id, progress=measured.append, trace_file=trace,
                      record=bag)
    assert measured == list(range(1, 16)), "progress: each step once, in order"
    assert len(oracle["placement_steps"]) >= 2, "the case must include a re-configuration"
    assert graph["path"] == oracle["path"]
    assert graph["placement_steps"] == oracle["placement_steps"]
    assert graph["final_rmse"] == pytest.approx(oracle["final_rmse"], abs=1e-9)
    assert graph["rmse_per_step"] == pytest.approx(oracle["rmse_per_step"], abs=1e-9)
    assert graph["log_likelihood_per_step"] == pytest.approx(oracle["log_likelihood_per_step"], abs=1e-9)
    assert graph["final_configuration"] == oracle["final_configuration"]
    # the step trace (tracing on changes nothing above): every hop of every step, in order
    events = read_trace(trace)
    for step in range(1, settings.steps):
        chain = RECONFIGURATION_STEP if step in graph["placement_steps"] else PLAIN_STEP
        hops = step_hops(events, step, chain)
        assert hops is not None, f"step {step} lacks a traced event"
        assert sum(hops.values()) == pytest.approx(
            events[("planner", "goal sent", step + 1)][0] - events[("planner", "goal sent", step)][0])
        if step in graph["placement_steps"]:
            # the placer announced the request and the belief prepared it while it was applied
            assert ("belief", "configuration prepared", step) in events, step
    # the planner planned ahead of the step report on the snapshot (topics are not ordered, so
    # a report may now and then come first: most steps, not all)
    plain = [step for step in range(1, settings.steps) if step not in graph["placement_steps"]]
    ahead = [step for step in plain if events[("planner", "plan done", step)][0]
             < events[("planner", "report received", step)][0]]
    assert len(ahead) >= len(plain) // 2, (ahead, plain)
    # recorded and rebuilt on one machine, the beliefs are the recorded ones bit for bit
    rebuilt = rebuild(bag)
    assert rebuilt["compared"] == rebuilt["recorded"] >= settings.steps
    assert rebuilt["max_mean_diff"] == 0.0 and rebuilt["max_std_diff"] == 0.0


#: a hall just past the dense belief's limit (2086 free cells > dense_limit / 2 = 2000): the
#: sparse belief, the planner's covariance block and the cut-off light model, with few lights
SPARSE_LEVEL = """name: sparse46
grid: [46, 46]
spacing: 0.35
n_unknown_lights: 1
n_configured_lights: 2
unknown_brightness: 0.5
reflectivity: 0.35
light_cutoff: 5.0
obstacles:
- box: [8.0, 8.0, 1.05, 3.5]
target_lights:
- [4.0, 8.0]
- [12.0, 8.0]
"""


def test_graph_equals_in_process_mission_on_the_sparse_belief_path(ros_isolation, tmp_path):
    """Past ``dense_limit`` the belief node's snapshot is the block of the reachable cells
    (``core.mission.BLOCK_SNAPSHOT_ABOVE``) and the belief the sparse posterior: the graph's
    result is still the mission's bit for bit, through a re-configuration (step 2) and a step
    planned on it (step 3). Cost: 24 s wall, 11.8 s CPU (own and children) at a load of 18 on
    2 cores (89 s wall, 13.5 s CPU at a load of 43)."""
    from lightplace_ros.core.belief.params import load_belief_params
    from lightplace_ros.core.light.scenario import make_scenario
    from lightplace_ros.core.mission import BLOCK_SNAPSHOT_ABOVE
    from lightplace_ros.core.params import params_file
    level = tmp_path / "sparse46.yaml"
    level.write_text(SPARSE_LEVEL)
    settings = MissionSettings(level=str(level), steps=3, trigger="every", trigger_param=2)
    oracle = run_mission(settings).to_json_dict(timings=False)
    free = make_scenario(str(level), settings.env_seed, settings.seed).world.free_cells.size
    dense_limit = load_belief_params(params_file("belief.yaml"))[0].dense_limit
    assert 2 * free > dense_limit and free > BLOCK_SNAPSHOT_ABOVE
    assert oracle["placement_steps"] == [0, 2]
    graph = run_graph(settings, timeout=240, run_dir=ros_isolation.run_dir,
                      domain_id=ros_isolation.domain_id)
    assert {k: v for k, v in graph.items() if k in oracle} == oracle
