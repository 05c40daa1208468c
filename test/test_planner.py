"""Planner tests: tiny worlds whose right answer is known by construction or by brute force."""
import itertools
import math

import numpy as np
import pytest

from lightplace_ros.core.decision.planner import _Search, make_planner
from lightplace_ros.core.decision.planner_base import (BeliefSnapshot, PlannerError, PlannerParams,
                                                       entropy, free_neighbours)
from lightplace_ros.core.light.world import Box, World, WorldError

CORRIDOR = World(nx=5, ny=1, spacing=1.0)


def snapshot(variances, noise=0.01, cov=None):
    cov = np.diag(variances) if cov is None else cov
    return BeliefSnapshot(np.zeros(len(cov)), cov, noise)


def se_covariance(world, scale=1.0, length=1.0):
    x = world.cell_centres[world.free_cells]
    d2 = ((x[:, None] - x[None]) ** 2).sum(-1)
    return scale * np.exp(-d2 / (2 * length ** 2)) + 1e-9 * np.eye(len(x))


def exact_return(cov, noise, path, discount):
    """Discounted entropy sum along ``path`` (free positions), dense rank-1 updates."""
    cov = cov.copy()
    total = 0.0
    for i, c in enumerate(path):
        total += discount ** i * entropy(cov[c, c])
        cov = cov - np.outer(cov[:, c], cov[c, :]) / (cov[c, c] + noise)
    return total


def test_low_rank_variance_matches_dense_rank1_updates():
    world = World(nx=4, ny=4, spacing=0.5)
    cov = se_covariance(world, 3.0, 0.8)
    snap = snapshot(None, 0.2, cov)
    search = _Search(PlannerParams(depth=6), free_neighbours(world), snap, np.random.default_rng(0))
    dense = cov.copy()
    for c in [5, 6, 6, 10, 2, 5]:
        assert search.measure(c) == pytest.approx(dense[c, c], rel=1e-9)
        dense = dense - np.outer(dense[:, c], dense[c]) / (dense[c, c] + 0.2)


def test_pomcpow_moves_toward_the_uncertain_side_of_a_corridor():
    snap = snapshot([0.01, 0.01, 0.01, 5.0, 5.0])
    planner = make_planner("pomcpow", CORRIDOR)
    for seed in range(5):
        assert planner.plan(2, snap, np.random.default_rng(seed)).cells[0] == 3


def test_pomcpow_moves_toward_the_uncertain_half_of_a_room():
    world = World(nx=7, ny=7, spacing=0.35)
    x = world.cell_centres[world.free_cells]
    std = np.where(x[:, 0] > 1.3, 2.0, 0.05)          # columns 4..6 uncertain
    cov = std[:, None] * se_covariance(world, 1.0, 0.5) * std[None]
    planner = make_planner("pomcpow", world)
    start = world.cell_of(3, 3)
    for seed in range(5):
        assert planner.plan(start, snapshot(None, 0.01, cov), np.random.default_rng(seed)).cells[0] \
            == world.cell_of(4, 3)


def test_pomcpow_first_action_matches_brute_force():
    """3x3 room, depth 3, random correlated beliefs: POMCPOW's first move is the exact optimum."""
    world = World(nx=3, ny=3, spacing=0.5)
    depth, discount, noise, start = 3, 0.95, 0.05, 4   # start in the centre: 4 first moves
    neighbours = free_neighbours(world)
    params = PlannerParams(rollouts=3000, depth=depth, discount=discount)
    planner = make_planner("pomcpow", world, params)
    tested = 0
    for seed in range(100, 112):
        std = np.random.default_rng(seed).uniform(0.2, 2.0, world.free_cells.size)
        cov = std[:, None] * se_covariance(world, 1.0, 0.6) * std[None]
        best = {}
        for path in itertools.product(range(9), repeat=depth):
            steps = (start,) + path
            if all(b in neighbours[a] for a, b in zip(steps, steps[1:])):
                value = exact_return(cov, noise, path, discount)
                best[path[0]] = max(best.get(path[0], -math.inf), value)
        ranked = sorted(best, key=best.get, reverse=True)
        if best[ranked[0]] - best[ranked[1]] < 0.01:    # no clear optimum: nothing to check
            continue
        tested += 1
        plan = planner.plan(start, snapshot(None, noise, cov), np.random.default_rng(seed))
        assert plan.cells[0] == ranked[0], seed
    assert tested >= 8


def test_ttest_executes_several_actions_when_one_branch_dominates():
    # from 2: left to 1 (var 5); then 0 (var 10) clearly beats going back to 2 (var 0.01)
    params = PlannerParams(rollouts=500, depth=2)
    plan = make_planner("pomcpow", CORRIDOR, params).plan(
        2, snapshot([10.0, 5.0, 0.01, 0.02, 0.02]), np.random.default_rng(0))
    assert plan.cells == (1, 0)
    assert plan.p_values[0] < 0.3


def test_ttest_executes_one_action_when_branches_tie():
    # after moving to 1, going on to 0 or back to 2 gives exactly the same return
    params = PlannerParams(rollouts=500, depth=2)
    plan = make_planner("pomcpow", CORRIDOR, params).plan(
        2, snapshot([1.0, 5.0, 1.0, 0.01, 0.01]), np.random.default_rng(0))
    assert plan.cells == (1,)
    assert plan.p_values == (1.0,)


def test_ttest_follows_a_dominant_corridor_at_full_depth():
    world = World(nx=8, ny=1, spacing=1.0)
    snap = snapshot([0.01 * 3.0 ** i for i in range(8)])
    planner = make_planner("pomcpow", world, PlannerParams(rollouts=1000))
    for seed in range(5):
        plan = planner.plan(0, snap, np.random.default_rng(seed))
        assert len(plan.cells) >= 2
        assert plan.cells == tuple(range(1, len(plan.cells) + 1))


def test_same_seed_same_plan_and_defaults_give_one_valid_move():
    world = World(nx=6, ny=6, spacing=0.35)
    snap = snapshot(None, 0.05, se_covariance(world, 2.0, 0.5))
    planner = make_planner("pomcpow", world)
    a = planner.plan(7, snap, np.random.default_rng(42))
    b = planner.plan(7, snap, np.random.default_rng(42))
    assert repr(a) == repr(b)
    assert sum(a.root_visits) == 50 and a.cells[0] in world.move_graph[7]


@pytest.mark.parametrize("name", ["pomcpow", "greedy", "random"])
def test_plans_only_use_legal_moves(name):
    world = World(nx=6, ny=5, spacing=0.35,
                  obstacles=(Box(0.7, 0.7, 0.2, 0.2), Box(1.6, 1.2, 0.1, 0.5)))
    snap = snapshot(None, 0.05, se_covariance(world, 2.0, 0.4))
    planner = make_planner(name, world, PlannerParams(rollouts=30, depth=6))
    rng = np.random.default_rng(3)
    for start in world.free_cells:
        if not world.move_graph[start]:
            continue
        plan = planner.plan(int(start), snap, rng)
        steps = (int(start),) + plan.cells
        assert all(b in world.move_graph[a] for a, b in zip(steps, steps[1:]))


def test_greedy_picks_the_max_variance_neighbour_and_breaks_ties_randomly():
    greedy = make_planner("greedy", CORRIDOR)
    snap = snapshot([9.0, 3.0, 0.1, 2.0, 9.0])
    assert {greedy.plan(2, snap, np.random.default_rng(s)).cells for s in range(10)} == {(1,)}
    tied = snapshot([0.0, 3.0, 0.1, 3.0, 0.0])
    assert {greedy.plan(2, tied, np.random.default_rng(s)).cells for s in range(20)} == {(1,), (3,)}


def test_random_walk_is_seeded():
    walk = make_planner("random", CORRIDOR)
    snap = snapshot([1.0] * 5)
    moves = [walk.plan(2, snap, np.random.default_rng(s)).cells for s in range(20)]
    assert set(moves) == {(1,), (3,)}
    assert moves == [walk.plan(2, snap, np.random.default_rng(s)).cells for s in range(20)]


def test_bad_input_is_rejected_with_a_clear_error():
    planner = make_planner("pomcpow", CORRIDOR)
    with pytest.raises(PlannerError, match="free cells"):
        planner.plan(2, snapshot([1.0] * 4), np.random.default_rng(0))
    with pytest.raises(WorldError):
        planner.plan(7, snapshot([1.0] * 5), np.random.default_rng(0))
    with pytest.raises(PlannerError, match="no free neighbour"):
        make_planner("greedy", World(nx=1, ny=1)).plan(0, snapshot([1.0]), np.random.default_rng(0))
    with pytest.raises(PlannerError, match="measurement_variance"):
        BeliefSnapshot(np.zeros(2), np.eye(2), 0.0)
    with pytest.raises(PlannerError, match="unknown planner"):
        make_planner("astar", CORRIDOR)


def test_params_yaml_holds_the_defaults(tmp_path):
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / "params" / "planner.yaml"
    assert PlannerParams.from_yaml(path) == PlannerParams()
    bad = tmp_path / "bad.yaml"
    bad.write_text("rollouts: 50\nrolouts: 10\n")
    with pytest.raises(PlannerError, match="rolouts"):
        PlannerParams.from_yaml(bad)


def test_reachable_positions_are_those_within_depth_moves():
    """Brute force: a free cell is within depth d of the start iff the shortest path over the
    move graph (scipy's BFS distances) is at most d."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    from lightplace_ros.core.decision.planner import reachable_positions

    world = World(nx=7, ny=6, spacing=0.35, obstacles=(Box(0.9, 1.0, 0.3, 0.5), Box(1.9, 0.5, 0.1, 0.4)))
    edges = [(a, b) for a in range(world.n_cells) for b in world.move_graph[a]]
    graph = csr_matrix((np.ones(len(edges)), np.array(edges).T), shape=(world.n_cells,) * 2)
    start = int(world.free_cells[3])
    hops = shortest_path(graph, unweighted=True, indices=start)
    for depth in (0, 1, 2, 5, 40):
        expected = np.sort(world.free_index[np.flatnonzero(hops <= depth)])
        assert np.array_equal(reachable_positions(world, start, depth), expected)


@pytest.mark.parametrize("depth", [1, 3, 6])
def test_a_snapshot_of_the_reachable_rows_gives_the_same_plan_bit_for_bit(depth):
    """The planner reads only the covariance rows within its depth: the rows alone (plus the
    whole diagonal) give the same plan, values and p-values as the whole matrix; so does the
    block of those rows at their own columns (a large map's snapshot), to rounding (its sums
    run over fewer columns)."""
    from lightplace_ros.core.decision.planner import reachable_positions

    world = World(nx=9, ny=9, spacing=0.35, obstacles=(Box(1.2, 1.4, 0.2, 0.4),))
    cov = se_covariance(world, 4.0, 0.6)
    mean = np.random.default_rng(1).normal(0, 1, len(cov))
    start = int(world.free_cells[10])
    rows = reachable_positions(world, start, depth)
    assert rows.size < len(cov)
    full = BeliefSnapshot(mean, cov, 0.1)
    part = BeliefSnapshot(mean, cov[rows], 0.1, rows=rows, variance=np.diag(cov))
    block = BeliefSnapshot(mean, cov[np.ix_(rows, rows)], 0.1, rows=rows, variance=np.diag(cov))
    for name in ("pomcpow", "greedy"):
        planner = make_planner(name, world, PlannerParams(depth=depth, rollouts=40))
        a = planner.plan(start, full, np.random.default_rng(2))
        b = planner.plan(start, part, np.random.default_rng(2))
        assert a == b or (a.cells == b.cells and a.root_visits == b.root_visits)
        assert np.array_equal(np.array(a.root_values), np.array(b.root_values), equal_nan=True)
        c = planner.plan(start, block, np.random.default_rng(2))
        assert (c.cells, c.root_cells, c.root_visits) == (a.cells, a.root_cells, a.root_visits)
        np.testing.assert_allclose(c.root_values, a.root_values, rtol=1e-12)


def test_snapshot_rows_are_checked():
    cov = np.eye(4)
    with pytest.raises(PlannerError, match="variance of every cell"):
        BeliefSnapshot(np.zeros(4), cov[[0, 2]], 0.1, rows=[0, 2])
    with pytest.raises(PlannerError, match="ascending"):
        BeliefSnapshot(np.zeros(4), cov[[2, 0]], 0.1, rows=[2, 0], variance=np.ones(4))
    snap = BeliefSnapshot(np.zeros(4), cov[[0, 2]], 0.1, rows=[0, 2], variance=np.ones(4))
    with pytest.raises(PlannerError, match="no covariance row for free position 1"):
        snap.row(1)
    with pytest.raises(PlannerError, match=r"\(rows, n\) or \(rows, rows\)"):
        BeliefSnapshot(np.zeros(4), cov[[0, 2]][:, :3], 0.1, rows=[0, 2], variance=np.ones(4))
    block = BeliefSnapshot(np.zeros(4), cov[np.ix_([0, 2], [0, 2])], 0.1, rows=[0, 2],
                           variance=np.ones(4))
    assert list(block.column_of) == [0, -1, 1, -1] and list(snap.column_of) == [0, 1, 2, 3]


def test_a_block_snapshot_travels_as_itself():
    """belief/snapshot carries either form (whole rows, or the rows at their own columns: a
    large map's); the planner node reads back the one sent, bit for bit."""
    pytest.importorskip("rclpy")
    from lightplace_ros import conversions
    from lightplace_ros.core.decision.planner import reachable_positions

    world = World(nx=9, ny=9, spacing=0.35, obstacles=(Box(1.2, 1.4, 0.2, 0.4),))
    cov = se_covariance(world, 4.0, 0.6)
    rows = reachable_positions(world, int(world.free_cells[10]), 3)
    mean = np.random.default_rng(1).normal(0, 1, len(cov))
    for sent in (BeliefSnapshot(mean, cov[rows], 0.1, rows=rows, variance=np.diag(cov)),
                 BeliefSnapshot(mean, cov[np.ix_(rows, rows)], 0.1, rows=rows,
                                variance=np.diag(cov))):
        got = conversions.snapshot_from_msg(conversions.snapshot_to_msg(world, sent, 3, 1, None))
        assert got.covariance.shape == sent.covariance.shape
        for field in ("mean", "covariance", "rows", "variance", "column_of"):
            assert np.array_equal(getattr(got, field), getattr(sent, field)), field
