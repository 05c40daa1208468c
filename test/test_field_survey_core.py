"""The final survey without ROS: its route over the free grid (core/field/survey.py, on
core/field/grid_route.py) and the result's statistics (core/field/field_result.py)."""
from __future__ import annotations

import json
import time

import numpy as np
import pytest

from lightplace_ros.core.field.field_result import field_result, summary_line, survey_summary
from lightplace_ros.core.field.grid_route import NoRoute, grid_path, move_distances
from lightplace_ros.core.field.survey import survey_cells, survey_route, worth_retrying
from lightplace_ros.core.light.scenario import make_scenario
from lightplace_ros.core.light.world import Box, World, WorldError

FIELD = make_scenario("field", 1, 0)


def _walled_corner() -> World:
    """5x4 cells; boxes on cells 1 and 5 (the neighbours of corner cell 0) wall cell 0 off."""
    s = 0.35
    return World(nx=5, ny=4, spacing=s, obstacles=(Box(1.5 * s, 0.5 * s, 0.1, 0.1),
                                                   Box(0.5 * s, 1.5 * s, 0.1, 0.1)))


def _check_route(world: World, route, start: int, blocked=()) -> None:
    reach = move_distances(world, start, blocked)
    expected = {int(c) for c in world.free_cells if reach[c] >= 0}
    assert route.stops[0] == start and route.path[0] == start
    assert sorted(route.stops) == sorted(expected)              # each reachable cell once
    assert set(route.unreachable) == set(int(c) for c in world.free_cells) - expected
    for a, b in zip(route.path, route.path[1:]):
        assert b in world.move_graph[a]                         # one free move apart
        assert not world.segment_blocked(world.cell_centres[a], world.cell_centres[b])
    assert world.free_mask[list(route.path)].all()
    assert not set(route.path) & set(blocked)
    # the stops come in path order
    positions = iter(range(len(route.path)))
    assert all(any(route.path[i] == stop for i in positions) for stop in route.stops)
    assert route.moves == len(route.path) - 1
    assert route.length_m == pytest.approx(route.moves * world.spacing)
    assert route.moves <= 1.3 * (len(route.stops) - 1)          # lower bound: one move a stop


def test_field_survey_visits_every_free_cell_once_on_a_short_route():
    world = FIELD.world
    route = survey_route(world, FIELD.start_cell)
    assert (world.free_cells.size, FIELD.start_cell) == (158, 59)
    _check_route(world, route, FIELD.start_cell)
    assert route.unreachable == () and route.moves == 161       # the docstring's numbers
    assert survey_route(world, FIELD.start_cell) == route       # deterministic


@pytest.mark.parametrize("level, env_seed", [("C", 0), ("B", 0), ("A", 1)])
def test_simulated_levels_stay_within_the_bound(level, env_seed):
    scenario = make_scenario(level, env_seed, 0)
    _check_route(scenario.world, survey_route(scenario.world, scenario.start_cell),
                 scenario.start_cell)


def test_blocked_cells_are_avoided_and_reported():
    world = FIELD.world
    start = FIELD.start_cell
    near = [c for c in world.move_graph[start]][:2]
    route = survey_route(world, start, blocked=near)
    _check_route(world, route, start, near)
    assert set(near) <= set(route.unreachable)
    with pytest.raises(NoRoute, match="blocked"):
        survey_route(world, start, blocked=[start])


def test_a_walled_off_cell_is_unreachable():
    world = _walled_corner()
    assert world.free_mask[0] and not world.free_mask[1] and not world.free_mask[5]
    route = survey_route(world, 19)
    _check_route(world, route, 19)
    assert route.unreachable == (0,)
    assert sorted(route.stops) == [c for c in range(20) if c not in (0, 1, 5)]
    with pytest.raises(NoRoute, match="no route"):
        grid_path(world, 19, 0)
    with pytest.raises(WorldError, match="inside an obstacle"):
        survey_route(world, 1)
    only = survey_route(world, 0)                               # from inside the pocket
    assert only.stops == only.path == (0,) and only.moves == 0 and only.length_m == 0.0


def test_grid_path_is_a_shortest_route():
    world = FIELD.world
    for goal in world.free_cells[::17]:
        path = grid_path(world, FIELD.start_cell, int(goal))
        assert len(path) - 1 == move_distances(world, FIELD.start_cell)[goal]
        assert path[0] == FIELD.start_cell and path[-1] == goal



def test_on_a_57x57_warehouse_the_fast_distances_and_early_stopping_paths_are_the_full_searches():
    """The survey's distances (scipy's BFS, chunked) and grid_path's search that stops at the
    start give what a full move_distances search gives, blocked cells included, on the issue-34
    hall where the Python searches took 19 s of a 2,800-stop survey's planning."""
    from lightplace_ros.core.field.grid_route import distance_matrix
    hall = make_scenario("warehouse57", 1, 0)
    world, start = hall.world, hall.start_cell
    blocked = [int(c) for c in world.free_cells[300::700] if c != start]
    cells = np.concatenate([[start], world.free_cells[::149], blocked[:1]])
    full = np.array([move_distances(world, int(c), blocked)[cells] for c in cells])
    assert np.array_equal(distance_matrix(world, cells, blocked, chunk=7), full)
    for a, b in zip(cells[:-1], cells[1:-1]):
        path = grid_path(world, int(a), int(b), blocked)
        assert len(path) - 1 == full[list(cells).index(a), list(cells).index(b)]
    route = survey_route(world, start, blocked, budget=40, stride=2)
    assert len(route.stops) == 40 and not set(route.path) & set(blocked)
    for a, b in zip(route.path, route.path[1:]):
        assert b in world.move_graph[a]
    assert survey_route(world, start, blocked, budget=40, stride=2) == route     # deterministic

# --- the result --------------------------------------------------------------------------------
RNG = np.random.default_rng(4)
N = 9
MEASURED, DESIRED = RNG.normal(10, 3, N), RNG.normal(10, 3, N)
MEAN, STD, TRUTH = RNG.normal(10, 3, N), RNG.uniform(0.5, 2, N), RNG.normal(10, 3, N)


def test_summary_statistics_match_numpy():
    s = survey_summary(MEASURED, DESIRED, MEAN, STD, TRUTH)
    error = MEASURED - DESIRED
    assert s["n_cells"] == N
    assert s["rmse"] == pytest.approx(np.sqrt(np.sum(error ** 2) / N))
    assert s["median_abs_error"] == pytest.approx(np.sort(np.abs(error))[N // 2])
    assert s["upper_quartile_abs_error"] == pytest.approx(np.quantile(np.abs(error), 0.75))
    assert s["max_abs_error"] == pytest.approx(np.abs(error).max())
    assert s["predicted_rmse"] == pytest.approx(np.sqrt(np.mean((MEAN - DESIRED) ** 2
                                                                + STD ** 2)))
    assert s["simulated_true_rmse"] == pytest.approx(np.linalg.norm(TRUTH - DESIRED) / np.sqrt(N))
    assert "simulated_true_rmse" not in survey_summary(MEASURED, DESIRED, MEAN, STD)
    empty = survey_summary([], [], [], [])
    assert empty["n_cells"] == 0 and empty["rmse"] is None and empty["max_abs_error"] is None


def test_field_result_rows_summary_route_and_json():
    world = _walled_corner()
    route = survey_route(world, 19)
    n_free = world.free_cells.size
    maps = {name: RNG.normal(10, 3, n_free) for name in ("desired", "belief_mean", "truth")}
    belief_std = RNG.uniform(0.5, 2, n_free)
    cells = list(route.stops[:-1])                              # the last stop failed
    measured, variance = RNG.normal(10, 3, len(cells)), RNG.uniform(1, 4, len(cells))
    result = field_result(world, desired=maps["desired"], belief_mean=maps["belief_mean"],
                          belief_std=belief_std, cells=cells, measured=measured,
                          measured_variance=variance,
                          unreached=[(route.stops[-1], "blocked by a bump")], route=route,
                          seconds=34.0, configuration={"positions": [[1.0, 1.0]],
                                                       "brightness": [1.0]},
                          config_id=3, settings={"steps": 70}, truth=maps["truth"], retried=2)
    assert json.loads(json.dumps(result)) == result
    index = world.free_index[cells]
    rows = result["cells"]
    assert [r["cell"] for r in rows] == cells
    for k, row in enumerate(rows):
        assert (row["x"], row["y"]) == tuple(world.cell_centres[cells[k]])
        assert row["desired"] == maps["desired"][index[k]]
        assert row["measured"] == measured[k] and row["measured_std"] == np.sqrt(variance[k])
        assert row["belief_mean"] == maps["belief_mean"][index[k]]
        assert row["belief_std"] == belief_std[index[k]]
        assert row["true"] == maps["truth"][index[k]]
        assert row["error"] == pytest.approx(measured[k] - maps["desired"][index[k]])
    assert result["summary"] == survey_summary(measured, maps["desired"][index],
                                               maps["belief_mean"][index], belief_std[index],
                                               maps["truth"][index])
    assert result["unreached"] == [{"cell": route.stops[-1], "reason": "blocked by a bump"}]
    assert result["route"] == {"start_cell": 19, "stops": len(route.stops),
                               "moves": route.moves, "length_m": route.length_m,
                               "cells": list(route.stops), "budget": 0, "stride": 1}
    assert result["timing"] == {"seconds": 34.0, "seconds_per_stop": 34.0 / len(route.stops)}
    assert (result["survey"], result["config_id"], result["settings"]) == (True, 3,
                                                                          {"steps": 70})
    line = summary_line(result)
    assert result["retried"] == 2
    assert (f"{len(cells)} of {len(route.stops)} cells measured (1 unreached, 2 tried again)"
            in line)
    assert f"RMSE {result['summary']['rmse']:.3g}" in line and "simulated true RMSE" in line


def test_a_run_without_survey_says_so():
    world = _walled_corner()
    n_free = world.free_cells.size
    result = field_result(world, desired=np.ones(n_free), belief_mean=np.ones(n_free),
                          belief_std=np.ones(n_free), cells=[], measured=[],
                          measured_variance=[], unreached=[], route=None, seconds=0.0,
                          configuration={}, config_id=2, settings={})
    assert result["survey"] is False and result["cells"] == [] and result["route"] is None
    assert result["summary"]["n_cells"] == 0 and result["timing"]["seconds_per_stop"] is None
    assert summary_line(result).startswith("no survey (survey: false): configuration 2")


@pytest.mark.parametrize("reason, again", [
    ("POSE_GAP", True), ("TIMEOUT", True), ("POSE_JUMP", True), ("REJECTED", True),
    ("CANCELED", True), ("UNKNOWN", True), ("BLOCKED", False), ("BUMPER", False),
    ("CLIFF", False), ("WHEEL_DROP", False), ("NOT_FREE", False), ("NO_ROUTE", False),
])
def test_a_stop_is_tried_again_only_after_a_passing_failure(reason, again):
    """Decided on the result's reason code (the bridge's failures: turtlebot_bridge_node),
    not on its message: a message starting like a blocking one does not count."""
    from lightplace_ros.core.field.goal_reasons import GoalReason
    assert worth_retrying(GoalReason[reason]) is again
    assert worth_retrying(int(GoalReason[reason])) is again
    assert worth_retrying(99) is True   # a code from a newer server: one more try


# --- a survey at scale (survey_budget, survey_stride) -------------------------------------------

def test_a_stride_keeps_every_kth_column_and_row_whatever_the_start():
    world = FIELD.world
    route = survey_route(world, FIELD.start_cell, stride=3)
    cols, rows = np.array(route.stops) % world.nx, np.array(route.stops) // world.nx
    assert (cols % 3 == 0).all() and (rows % 3 == 0).all()
    on_lattice = {int(c) for c in world.free_cells if c % world.nx % 3 == 0 and c // world.nx % 3 == 0}
    assert set(route.stops) == on_lattice and len(set(route.stops)) == len(route.stops)
    assert set(route.skipped) == {int(c) for c in world.free_cells} - on_lattice
    assert FIELD.start_cell not in on_lattice and route.path[0] == FIELD.start_cell
    other_start = int(sorted(on_lattice)[0])
    assert set(survey_route(world, other_start, stride=3).stops) == on_lattice
    for a, b in zip(route.path, route.path[1:]):
        assert b in world.move_graph[a]


def test_a_budget_spreads_that_many_cells_over_the_room_the_same_way_each_time():
    world = FIELD.world
    route = survey_route(world, FIELD.start_cell, budget=12)
    assert len(route.stops) == 12 and len(route.skipped) == 158 - 12
    assert survey_route(world, FIELD.start_cell, budget=12) == route          # deterministic
    assert set(survey_cells(world, world.free_cells, 12)) == set(route.stops)  # start-free
    centres = world.cell_centres[list(route.stops)]
    gaps = np.linalg.norm(centres[:, None] - centres[None], axis=2) + np.eye(12) * 1e9
    assert gaps.min() >= 2.5 * world.spacing                # spread: no two stops close
    assert {(x > world.width / 2, y > world.height / 2) for x, y in centres} == \
        {(a, b) for a in (False, True) for b in (False, True)}
    assert survey_route(world, FIELD.start_cell, budget=500).skipped == ()    # over: every cell
    both = survey_route(world, FIELD.start_cell, budget=4, stride=2)
    assert len(both.stops) == 4 and all(c % world.nx % 2 == 0 and c // world.nx % 2 == 0
                                        for c in both.stops)
    with pytest.raises(ValueError):
        survey_route(world, FIELD.start_cell, stride=0)


def test_the_result_says_which_cells_were_skipped_and_judges_only_the_measured():
    world = FIELD.world
    route = survey_route(world, FIELD.start_cell, budget=5)
    free = world.free_cells.size
    desired = np.linspace(1.0, 2.0, free)
    cells = list(route.stops)
    measured = desired[world.free_index[cells]] + 0.5
    result = field_result(world, desired=desired, belief_mean=desired, belief_std=np.zeros(free),
                          cells=cells, measured=measured, measured_variance=[1.0] * 5,
                          unreached=[], route=route, seconds=10.0, configuration={},
                          config_id=0, settings={})
    assert result["skipped"] == list(route.skipped) and len(result["skipped"]) == free - 5
    assert (result["route"]["budget"], result["route"]["stride"]) == (5, 1)
    assert result["summary"]["n_cells"] == 5 and result["summary"]["rmse"] == pytest.approx(0.5)
    assert f"{free - 5} skipped" in summary_line(result)
    json.dumps(result)
