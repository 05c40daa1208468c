"""Blocked cells (issue 26): a cell the robot could not reach is never planned into again, and
no blocked cell at all changes no plan."""
import json

import numpy as np
import pytest

from lightplace_ros.core.decision.planner import make_planner
from lightplace_ros.core.decision.planner_base import BeliefSnapshot, PlannerParams, free_neighbours
from lightplace_ros.core.light.scenario import make_scenario
from lightplace_ros.core.light.world import Box, World
from lightplace_ros.core.mission import MissionSettings, Navigator, make_belief, snapshot_of

WORLD = World(nx=7, ny=6, spacing=0.35, obstacles=(Box(0.9, 0.9, 0.2, 0.2),))
PARAMS = PlannerParams(rollouts=40, depth=5)


def _covariance(world):
    x = world.cell_centres[world.free_cells]
    d2 = ((x[:, None] - x[None]) ** 2).sum(-1)
    return 2.0 * np.exp(-d2 / (2 * 0.5 ** 2)) + 1e-9 * np.eye(len(x))


def test_free_neighbours_leave_out_only_the_moves_into_blocked_cells():
    blocked = {int(WORLD.free_cells[4]), int(WORLD.free_cells[17])}
    position = {int(c): i for i, c in enumerate(WORLD.free_cells)}
    moves = free_neighbours(WORLD, blocked)
    for cell in WORLD.free_cells:   # independently: the move graph, minus moves into blocked
        expected = [position[int(c)] for c in WORLD.move_graph[cell] if int(c) not in blocked]
        assert list(moves[position[int(cell)]]) == expected
    assert free_neighbours(WORLD, ()) == free_neighbours(WORLD)


@pytest.mark.parametrize("name", ["pomcpow", "greedy", "random"])
def test_plans_never_enter_a_blocked_cell(name):
    """The blocked cells are the start's neighbours of highest variance (where an unblocked
    planner goes); for POMCPOW the snapshot even lacks their covariance rows, so a search that
    only simulated a measurement there would fail."""
    cov = _covariance(WORLD)
    rng = np.random.default_rng(5)
    for start in WORLD.free_cells[::3]:
        start = int(start)
        neighbours = [int(c) for c in WORLD.move_graph[start]]
        if len(neighbours) < 2:
            continue
        blocked = set(neighbours[:-1])
        variance = np.diag(cov).copy()
        variance[WORLD.free_index[sorted(blocked)]] = 50.0
        rows = np.array([i for i, c in enumerate(WORLD.free_cells) if int(c) not in blocked])
        snap = BeliefSnapshot(np.zeros(len(cov)), cov[rows], 0.05, rows=rows, variance=variance)
        free = make_planner(name, WORLD, PARAMS).plan(start, BeliefSnapshot(
            np.zeros(len(cov)), cov, 0.05, variance=variance), np.random.default_rng(0))
        if name == "greedy":
            assert free.cells[0] in blocked   # the test would show nothing otherwise
        plan = make_planner(name, WORLD, PARAMS, blocked).plan(start, snap, rng)
        assert not blocked & set(plan.cells) and not blocked & set(plan.root_cells)
        route = [start, *plan.cells]
        assert all(b in WORLD.move_graph[a] for a, b in zip(route, route[1:]))


def _navigate(navigator, scenario, steps, block_at=None):
    """A short mission's planning: the cells visited (``block_at``: (step, cell) to block)."""
    belief = make_belief("factor-graph", scenario.world)
    belief.set_configuration(0, np.zeros(scenario.world.free_cells.size))
    cell, visited = scenario.start_cell, []
    for step in range(steps):
        if block_at is not None and block_at[0] == step:
            navigator.block(block_at[1])
        navigator.update(cell, snapshot_of(belief, cell, navigator.depth), replan=step % 3 == 0)
        cell = navigator.next_cell()
        visited.append(cell)
        belief.add_measurement(cell, 40.0 + 3.0 * step)
    return visited, navigator.last_plan


def test_an_empty_blocked_set_changes_no_plan():
    """A navigator restored with no blocked cells (a checkpoint's empty list) plans bit for bit
    as one that never heard of them, plan diagnostics included."""
    settings = MissionSettings(level="A", env_seed=1, seed=0, planner_depth=4)
    scenario = make_scenario("A", 1, 0)
    plain = Navigator(scenario, settings, settings.rng("planner"))
    restored = Navigator(scenario, settings, settings.rng("planner"))
    state = json.loads(json.dumps(restored.state()))
    assert state["blocked"] == []
    restored.restore(state)
    a = _navigate(plain, scenario, 8)
    b = _navigate(restored, scenario, 8)
    assert a[0] == b[0]
    assert repr(a[1]) == repr(b[1])


def test_navigator_never_returns_to_a_blocked_cell_and_keeps_it_across_a_restore():
    settings = MissionSettings(level="A", env_seed=1, seed=0, planner_depth=4)
    scenario = make_scenario("A", 1, 0)
    unblocked, _ = _navigate(Navigator(scenario, settings, settings.rng("planner")), scenario, 10)
    target = unblocked[3]   # where the mission would go at step 4
    navigator = Navigator(scenario, settings, settings.rng("planner"))
    navigator.queue = [1, 2]
    navigator.block(target)
    assert navigator.queue == [] and navigator.blocked == {target}
    visited, _ = _navigate(navigator, scenario, 10, block_at=(0, target))
    assert target not in visited
    copy = Navigator(scenario, settings, np.random.default_rng(9))
    copy.restore(json.loads(json.dumps(navigator.state())))
    assert copy.blocked == {target}
    belief = make_belief("factor-graph", scenario.world)
    belief.set_configuration(0, np.zeros(scenario.world.free_cells.size))
    for cell in scenario.world.move_graph[target]:   # next to it, for many seeds
        for seed in range(3):
            copy._rng = np.random.default_rng(seed)
            copy.update(int(cell), snapshot_of(belief, int(cell), copy.depth), replan=True)
            assert target not in copy.queue


@pytest.mark.timeout(300)
def test_planner_avoids_the_cell_of_a_failed_goal(ros_isolation):
    """A go_to_cell server in the probe fails every goal into one cell (the planner's choice at
    step 2): with ``on_blocked`` "avoid" the planner sends step 2 elsewhere from where the robot
    stopped, never names that cell again, keeps it in its checkpoint, and the mission ends."""
    from dataclasses import replace

    pytest.importorskip("rclpy")
    from lightplace_msgs.action import GoToCell
    from lightplace_msgs.msg import CellPose

    from field_helpers import RosProbe, launcher
    from goal_relay import GoalRelay, moved
    from lightplace_ros.core.checkpoint import load_checkpoint
    from lightplace_ros.core.mission import run_mission
    from lightplace_ros.graph import checkpoint_file, sim_graph_specs
    from lightplace_ros.nodes.qos import HISTORY

    settings = MissionSettings(level="A", env_seed=1, seed=0, steps=8)
    path = run_mission(settings).path
    step = next(s for s in range(2, settings.steps) if path[s] not in path[:s])
    target = path[step]   # a cell the mission would enter for the first time
    result_file = ros_isolation.run_dir / "result.json"
    specs = [replace(s, remaps={**s.remaps, **moved("go_to_cell")},
                     parameters={**s.parameters, "on_blocked": "avoid"})
             if s.name == "planner" else s for s in sim_graph_specs(settings, result_file)]
    p = RosProbe("probe_blocked")
    poses: list[CellPose] = []
    try:
        p.node.create_subscription(CellPose, "robot_pose", poses.append, HISTORY)
        relay = GoalRelay(p.node, GoToCell, "go_to_cell", fail=lambda g: GoToCell.Result(
            success=False, cell=poses[-1].cell, message="a box", reason=GoToCell.Result.BLOCKED)
            if g.cell == target
            else None)
        with launcher(ros_isolation, specs, "graph") as graph:
            p.spin_until(lambda: graph.poll() is not None, 180.0, "the mission to end")
        assert graph.result.ok, graph.result.message + "\n" + graph.result.stderr_tail
    finally:
        p.close()
    goals = [(g.step, g.cell) for g in relay.received]
    assert goals[:step - 1] == [(s, path[s]) for s in range(1, step)]   # as in-process so far
    assert goals[step - 1] == (step, target) and goals[step][0] == step
    assert target not in [cell for _, cell in goals[step:]]
    assert [s for s, _ in goals[step:]] == list(range(step, settings.steps + 1))
    route = json.loads(result_file.read_text(encoding="utf-8"))["path"]
    assert target not in route and len(route) == settings.steps + 1
    assert all(b in make_scenario("A", 1, 0).world.move_graph[a] for a, b in zip(route, route[1:]))
    stderr = graph.stderr("planner")
    assert f"cell {target} blocked for the rest of the run, planning again from cell " \
           f"{path[step - 1]}" in stderr and "Traceback" not in stderr
    assert load_checkpoint(checkpoint_file(result_file, "planner"))["navigator"]["blocked"] == [target]
