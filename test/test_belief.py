"""FactorGraphBelief against an independent dense Gaussian computation (numpy only).

The reference builds its own factor list from the world geometry (4-neighbours whose centre
segment ``World.segment_blocked`` says is clear) and solves the normal equations densely. The
exact mode is checked against the full joint model that keeps one v_s block per configuration.
"""
import json

import numpy as np
import pytest

from lightplace_ros.core.belief.factor_graph import BeliefError, FactorGraphBelief, condition_on_measurement
from lightplace_ros.core.belief.params import FactorGraphParams, GPParams
from lightplace_ros.core.belief.residual_gp import ResidualGPBelief
from lightplace_ros.core.light.world import Box, World

P = FactorGraphParams()


def small_world():
    # 4x4, cell (1, 1) blocked by a small box.
    return World(nx=4, ny=4, spacing=0.35, obstacles=(Box(0.525, 0.525, 0.1, 0.1),))


def neighbours(world):
    free = list(world.free_cells)
    pos = {c: k for k, c in enumerate(free)}
    pairs = []
    for a in free:
        ca, ra = world.col_row(a)
        for b in free:
            cb, rb = world.col_row(b)
            if a < b and abs(ca - cb) + abs(ra - rb) == 1 and not world.segment_blocked(
                    world.cell_centres[a], world.cell_centres[b]):
                pairs.append((pos[a], pos[b], np.linalg.norm(world.cell_centres[a] - world.cell_centres[b])))
    return pairs


class Dense:
    """Information form over m variables, filled row by row: (a . x - b) / sigma."""

    def __init__(self, m):
        self.h = np.zeros((m, m))
        self.eta = np.zeros(m)

    def row(self, coeffs, b, sigma):
        a = np.zeros(self.h.shape[0])
        for k, c in coeffs:
            a[k] += c
        self.h += np.outer(a, a) / sigma ** 2
        self.eta += a * b / sigma ** 2

    def solve(self):
        cov = np.linalg.inv(self.h)
        return cov @ self.eta, cov


def add_config(d, world, s0, u0, pred, meas):
    for i in range(len(pred)):
        d.row([(s0 + i, 1.0)], pred[i], P.analytical_relative * abs(pred[i]) + P.analytical_floor)
    for i, j, dist in neighbours(world):
        d.row([(s0 + i, 1.0), (s0 + j, -1.0)], pred[i] - pred[j], P.link_floor + P.link_rate * dist)
    for i, y in meas:
        d.row([(s0 + i, 1.0), (u0 + i, 1.0)], y, P.measurement_sigma)


def add_unknown(d, world, u0, n):
    for i, j, dist in neighbours(world):
        d.row([(u0 + i, 1.0), (u0 + j, -1.0)], 0.0, P.link_floor + P.unknown_link_rate * dist)
    for i in range(n):
        d.row([(u0 + i, 1.0)], P.unknown_prior_mean, P.unknown_prior_sigma)


def paper_reference(world, configs):
    """Sequential paper model: previous-configuration unary factors from the last posterior."""
    n = world.free_cells.size
    prev, measured = [], set()
    for pred, meas in configs:
        d = Dense(2 * n)
        add_config(d, world, 0, n, pred, meas)
        add_unknown(d, world, n, n)
        for i, m, v in prev:
            d.row([(n + i, 1.0)], m, np.sqrt(v))
        mean, cov = d.solve()
        measured |= {i for i, _ in meas}
        prev = [(i, mean[n + i], cov[n + i, n + i]) for i in sorted(measured)]
    return mean, cov


def exact_reference(world, configs):
    """Joint model: v_u shared, one v_s block per configuration; marginal of the last."""
    n = world.free_cells.size
    k = len(configs)
    d = Dense((k + 1) * n)
    u0 = k * n
    for c, (pred, meas) in enumerate(configs):
        add_config(d, world, c * n, u0, pred, meas)
    add_unknown(d, world, u0, n)
    mean, cov = d.solve()
    keep = np.r_[np.arange((k - 1) * n, k * n), np.arange(u0, u0 + n)]
    return mean[keep], cov[np.ix_(keep, keep)]


def scenario(world, rng, n_configs=3, per_config=5):
    n = world.free_cells.size
    configs = []
    for _ in range(n_configs):
        pred = rng.uniform(10, 300, n)
        meas = [(int(i), float(rng.uniform(20, 400))) for i in rng.integers(0, n, per_config)]
        configs.append((pred, meas))
    return configs


def run(world, params, configs):
    b = FactorGraphBelief(world, params)
    for cid, (pred, meas) in enumerate(configs):
        b.set_configuration(cid, pred)
        for i, y in meas:
            b.add_measurement(int(world.free_cells[i]), y)
    return b


def check(b, mean, cov):
    n = b.n
    np.testing.assert_allclose(b.mean_configured(), mean[:n], atol=1e-8, rtol=0)
    np.testing.assert_allclose(b.mean_unknown(), mean[n:], atol=1e-8, rtol=0)
    np.testing.assert_allclose(b.joint_covariance(), cov, atol=1e-8, rtol=0)
    cov_l = cov[:n, :n] + cov[n:, n:] + cov[:n, n:] + cov[n:, :n]
    np.testing.assert_allclose(b.covariance(), cov_l, atol=1e-8, rtol=0)
    np.testing.assert_allclose(b.std(), np.sqrt(np.diag(cov_l)), atol=1e-8, rtol=0)
    np.testing.assert_allclose(b.std_unknown(), np.sqrt(np.diag(cov)[n:]), atol=1e-8, rtol=0)


@pytest.mark.parametrize("kalman_mean_above", [P.kalman_mean_above, 0])
@pytest.mark.parametrize("n_configs", [1, 2, 3])
@pytest.mark.parametrize("mode", ["paper", "exact"])
def test_matches_dense_reference(mode, n_configs, kalman_mean_above):
    """Means from gtsam's elimination and (kalman_mean_above=0) from the Kalman steps of the
    kept joint covariance both equal the dense normal-equation solution."""
    world = small_world()
    configs = scenario(world, np.random.default_rng(n_configs), n_configs)
    ref = paper_reference if mode == "paper" else exact_reference
    params = FactorGraphParams(mode=mode, kalman_mean_above=kalman_mean_above)
    check(run(world, params, configs), *ref(world, configs))


@pytest.mark.parametrize("dense_limit", [P.dense_limit, 0])
def test_covariance_rows_and_diagonal_are_those_of_the_whole_covariance(dense_limit):
    """What a planner snapshot carries: on the dense path bit for bit the rows and diagonal of
    ``covariance()``; on the sparse path equal to it."""
    world = small_world()
    b = run(world, FactorGraphParams(dense_limit=dense_limit), scenario(world, np.random.default_rng(5), 2))
    rows = np.array([0, 3, 7, b.n - 1])
    full = run(world, FactorGraphParams(), scenario(world, np.random.default_rng(5), 2)).covariance()
    if dense_limit:
        assert np.array_equal(b.covariance_rows(rows), full[rows])
        assert np.array_equal(b.covariance_diagonal(), np.diag(full))
    np.testing.assert_allclose(b.covariance_rows(rows), full[rows], atol=1e-8, rtol=0)
    np.testing.assert_allclose(b.covariance_diagonal(), np.diag(full), atol=1e-8, rtol=0)


def test_modes_agree_before_reconfiguration_and_differ_after():
    world = small_world()
    configs = scenario(world, np.random.default_rng(7), 2)
    paper = run(world, FactorGraphParams(mode="paper"), configs[:1])
    exact = run(world, FactorGraphParams(mode="exact"), configs[:1])
    np.testing.assert_allclose(paper.covariance(), exact.covariance(), atol=1e-10)
    paper = run(world, FactorGraphParams(mode="paper"), configs)
    exact = run(world, FactorGraphParams(mode="exact"), configs)
    assert not np.allclose(paper.std_unknown(), exact.std_unknown(), atol=1e-3)


def test_sparse_path_equals_dense_path():
    world = small_world()
    configs = scenario(world, np.random.default_rng(3), 2)
    for mode in ("paper", "exact"):
        dense = run(world, FactorGraphParams(mode=mode), configs)
        sparse = run(world, FactorGraphParams(mode=mode, dense_limit=0), configs)
        np.testing.assert_allclose(sparse.covariance(), dense.covariance(), atol=1e-8, rtol=0)
        np.testing.assert_allclose(sparse.std(), dense.std(), atol=1e-8, rtol=0)
        np.testing.assert_allclose(sparse.std_configured(), dense.std_configured(), atol=1e-8)
        cols = np.array([4, 0])
        np.testing.assert_allclose(sparse.covariance(cols), dense.covariance()[:, cols], atol=1e-8)


def test_wall_keeps_regions_independent():
    # 5x3 grid, column 2 is a wall: left = cols 0-1, right = cols 3-4.
    world = World(nx=5, ny=3, spacing=0.35, obstacles=(Box(0.875, 0.525, 0.1, 0.6),))
    cols = np.array([world.col_row(c)[0] for c in world.free_cells])
    assert 2 not in cols
    left, right = np.flatnonzero(cols < 2), np.flatnonzero(cols > 2)
    b = FactorGraphBelief(world)
    b.set_configuration(0, np.full(b.n, 50.0))
    before = b.mean()[right].copy()
    b.add_measurement(world.cell_of(0, 1), 90.0)
    b.add_measurement(world.cell_of(1, 1), 95.0)
    cov = b.joint_covariance()
    n = b.n
    for a in (left, n + left):
        for c in (right, n + right):
            assert np.all(cov[np.ix_(a, c)] == 0.0)
    assert np.all(b.covariance()[np.ix_(left, right)] == 0.0)
    np.testing.assert_allclose(b.mean()[right], before, atol=1e-10)
    # A link exists inside a region: measuring there does move its neighbours.
    assert abs(b.mean_unknown()[left].min()) > 1.0


def test_std_of_sum_uses_covariance():
    world = small_world()
    b = FactorGraphBelief(world)
    b.set_configuration(0, np.full(b.n, 100.0))
    b.add_measurement(int(world.free_cells[0]), 130.0)
    j = b.joint_covariance()
    n = b.n
    cross = np.diag(j[:n, n:])
    assert cross[0] < -1.0   # the measurement makes v_s and v_u anti-correlated
    var_s, var_u = np.diag(j)[:n], np.diag(j)[n:]
    np.testing.assert_allclose(b.std(), np.sqrt(var_s + var_u + 2 * cross), atol=1e-10)
    assert b.std()[0] < np.sqrt(var_s[0] + var_u[0]) < np.sqrt(var_s[0]) + np.sqrt(var_u[0])


def test_rank1_hypothetical_equals_reconditioning():
    world = small_world()
    b = FactorGraphBelief(world)
    b.set_configuration(0, np.linspace(10, 200, b.n))
    b.add_measurement(int(world.free_cells[2]), 80.0)
    cov = b.covariance()
    for pos in (5, 5, 9):
        cov = condition_on_measurement(cov, pos, b.measurement_variance)
        b.add_measurement(int(world.free_cells[pos]), 123.0)
        np.testing.assert_allclose(cov, b.covariance(), atol=1e-8, rtol=0)


def test_log_likelihood_is_gaussian_sum():
    world = small_world()
    b = FactorGraphBelief(world)
    b.set_configuration(0, np.full(b.n, 100.0))
    b.add_measurement(int(world.free_cells[0]), 130.0)
    desired = np.linspace(0, 300, b.n)
    m, s = b.mean(), b.std()
    expected = np.sum(-0.5 * ((desired - m) / s) ** 2 - np.log(s) - 0.5 * np.log(2 * np.pi))
    assert b.log_likelihood(desired) == pytest.approx(expected, rel=1e-12)
    assert b.log_likelihood(m) > b.log_likelihood(desired)


@pytest.mark.parametrize("mode", ["paper", "exact"])
def test_replay_is_bit_identical(mode):
    world = small_world()
    configs = scenario(world, np.random.default_rng(11), 3)
    b = run(world, FactorGraphParams(mode=mode), configs)
    restored = FactorGraphBelief.replay(world, b.params, json.loads(json.dumps(b.history())))
    for name in ("mean", "std", "mean_unknown", "std_unknown", "covariance"):
        assert np.array_equal(getattr(b, name)(), getattr(restored, name)())


def test_state_independent_of_queries_and_equal_to_batch():
    world = small_world()
    configs = scenario(world, np.random.default_rng(4), 2)
    quiet = run(world, FactorGraphParams(), configs)
    busy = FactorGraphBelief(world)
    for cid, (pred, meas) in enumerate(configs):
        busy.set_configuration(cid, pred)
        for i, y in meas:
            busy.add_measurement(int(world.free_cells[i]), y)
            busy.covariance(), busy.std(), busy.mean()
    assert np.array_equal(quiet.covariance(), busy.covariance())
    np.testing.assert_allclose(quiet.joint_covariance(), quiet._batch_joint(quiet._graph), atol=1e-10)


def outputs(belief):
    return belief.mean(), belief.std(), belief.covariance(), belief.mean_unknown()


@pytest.mark.parametrize("make", [lambda w: FactorGraphBelief(w, FactorGraphParams(mode="paper")),
                                  lambda w: FactorGraphBelief(w, FactorGraphParams(mode="exact")),
                                  lambda w: ResidualGPBelief(w, GPParams())],
                         ids=["paper", "exact", "gp"])
def test_configuration_prepared_ahead_leaves_the_belief_and_then_equals_setting_it(make):
    """What the belief node does while the lights are placed: prepare the next configuration,
    answer queries meanwhile, adopt it on arrival; a prepared one made stale is refused."""
    world = small_world()
    (pred0, meas0), (pred1, meas1) = scenario(world, np.random.default_rng(6), 2)
    direct, ahead = make(world), make(world)
    for belief in direct, ahead:
        belief.set_configuration(0, pred0)
        for i, y in meas0:
            belief.add_measurement(int(world.free_cells[i]), y)
    before = outputs(ahead)
    prepared = ahead.prepare_configuration(1, pred1)
    for was, now in zip(before, outputs(ahead)):
        assert np.array_equal(was, now)
    direct.set_configuration(1, pred1)
    ahead.adopt_configuration(prepared)
    for i, y in meas1:
        for belief in direct, ahead:
            belief.add_measurement(int(world.free_cells[i]), y)
    for want, got in zip(outputs(direct), outputs(ahead)):
        assert np.array_equal(want, got)
    assert direct.history() == ahead.history()

    stale = ahead.prepare_configuration(2, pred0)
    ahead.add_measurement(int(world.free_cells[0]), 50.0)
    assert not ahead.is_current(stale)
    assert direct.is_current(direct.prepare_configuration(2, pred0))
    with pytest.raises(BeliefError, match="prepared from another belief state"):
        ahead.adopt_configuration(stale)
    with pytest.raises(BeliefError, match="another belief state"):
        direct.adopt_configuration(ahead.prepare_configuration(2, pred0))


def test_bad_inputs_raise_belief_error():
    world = small_world()
    b = FactorGraphBelief(world)
    free = int(world.free_cells[0])
    with pytest.raises(BeliefError, match="set_configuration"):
        b.add_measurement(free, 1.0)
    with pytest.raises(BeliefError, match="free cells"):
        b.set_configuration(0, np.ones(b.n + 1))
    with pytest.raises(BeliefError, match="not finite"):
        b.set_configuration(0, np.r_[np.nan, np.ones(b.n - 1)])
    b.set_configuration(0, np.ones(b.n))
    blocked = world.cell_of(1, 1)
    for cell, value, match in [(free, float("nan"), "finite"), (free, float("inf"), "finite"),
                               (free, -0.5, ">= 0"), (free, "x", "not a number"),
                               (blocked, 1.0, "obstacle"), (-1, 1.0, "outside"),
                               (world.n_cells, 1.0, "outside"), (1.5, 1.0, "integer"),
                               (None, 1.0, "integer")]:
        with pytest.raises(BeliefError, match=match):
            b.add_measurement(cell, value)
    assert isinstance(BeliefError("x"), ValueError)
    assert len(b.history()) == 1   # rejected inputs leave no trace
