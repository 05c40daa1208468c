"""The scalable factor-graph posterior (core.belief.sparse_posterior, used beyond dense_limit)
against the dense path on grids where both run, and against a Gaussian conditioned here by
hand on a tiny grid; and the residual GP's large-map path against its full-covariance one."""
from dataclasses import replace

import numpy as np
import pytest

from lightplace_ros.core.belief import residual_gp
from lightplace_ros.core.belief.factor_graph import FactorGraphBelief, link_edges
from lightplace_ros.core.belief.params import FactorGraphParams, GPParams
from lightplace_ros.core.belief.residual_gp import ResidualGPBelief
from lightplace_ros.core.belief.sparse_posterior import BlockTridiagonal, band_order
from lightplace_ros.core.light.world import Box, World

RTOL = 1e-9


def _world(nx: int, ny: int) -> World:
    w, h = nx * 0.35, ny * 0.35
    return World(nx=nx, ny=ny, spacing=0.35,
                 obstacles=(Box(0.4 * w, 0.5 * h, 0.3, 0.3 * h), Box(0.75 * w, 0.3 * h, 0.1 * w, 0.2)))


def _close(a, b, what):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(float(np.max(np.abs(b))), 1e-300)
    err = float(np.max(np.abs(a - b))) / scale
    assert err <= RTOL, f"{what}: relative difference {err:.2e}"


def _events(world: World, configs: int, per_config: int, seed: int):
    rng = np.random.default_rng(seed)
    n = world.free_cells.size
    events = []
    for c in range(configs):
        events.append(("configuration", c, rng.uniform(0.0, 400.0, n)))
        for _ in range(per_config):
            events.append(("measurement", int(rng.choice(world.free_cells)), float(rng.uniform(0, 300))))
    return events


def _compare(world, mode, configs, per_config, seed=0):
    params = FactorGraphParams(mode=mode)
    dense = FactorGraphBelief(world, params)
    scalable = FactorGraphBelief(world, replace(params, dense_limit=0))
    assert dense._sparse is None and scalable._sparse is not None
    rng = np.random.default_rng(seed + 100)
    n = dense.n
    checks = 0
    for kind, a, b in _events(world, configs, per_config, seed):
        for belief in (dense, scalable):
            (belief.set_configuration if kind == "configuration" else belief.add_measurement)(a, b)
        if kind == "measurement" and rng.random() < 0.5:
            continue       # compare after about every other event and after each configuration
        rows = np.sort(rng.choice(n, 9, replace=False))
        desired = rng.uniform(0.0, 300.0, n)
        _close(scalable.mean(), dense.mean(), "mean of L")
        _close(scalable.mean_unknown(), dense.mean_unknown(), "mean of L^u")
        _close(scalable.mean_configured(), dense.mean_configured(), "mean of L^s")
        _close(scalable.std(), dense.std(), "std of L")
        _close(scalable.std_unknown(), dense.std_unknown(), "std of L^u")
        _close(scalable.std_configured(), dense.std_configured(), "std of L^s")
        _close(scalable.covariance_diagonal(), dense.covariance_diagonal(), "covariance diagonal")
        _close(scalable.covariance_rows(rows), dense.covariance_rows(rows), "covariance rows")
        _close(scalable.covariance(rows), dense.covariance(rows), "covariance columns")
        _close(scalable.log_likelihood(desired), dense.log_likelihood(desired), "log-likelihood")
        checks += 1
    assert checks >= configs


@pytest.mark.parametrize("mode", ["paper", "exact"])
@pytest.mark.parametrize("grid", [(13, 13), (25, 25)])
def test_scalable_posterior_equals_the_dense_one(grid, mode):
    _compare(_world(*grid), mode, configs=3, per_config=6)


def test_scalable_posterior_equals_the_dense_one_at_40x40():
    """A grid near the dense path's limit, with its Kalman means (above kalman_mean_above); one
    case (exact mode, the Woodbury past), as each dense re-configuration costs seconds here."""
    _compare(_world(40, 40), "exact", configs=2, per_config=3, seed=3)


def test_scalable_rows_do_not_depend_on_what_was_asked_before():
    """Covariance columns are kept between calls (in fixed tiles): the rows after a history
    are bit for bit the same whether or not, and which, rows were asked for along the way."""
    world = _world(20, 18)
    params = FactorGraphParams(dense_limit=0)
    asked, fresh = FactorGraphBelief(world, params), FactorGraphBelief(world, params)
    rng = np.random.default_rng(9)
    events = _events(world, configs=2, per_config=5, seed=9)
    for kind, a, b in events:
        for belief in (asked, fresh):
            (belief.set_configuration if kind == "configuration" else belief.add_measurement)(a, b)
        asked.covariance_rows(rng.choice(asked.n, 40, replace=False))
    rows = np.sort(rng.choice(asked.n, 30, replace=False))
    np.testing.assert_array_equal(asked.covariance_rows(rows), fresh.covariance_rows(rows))
    replayed = FactorGraphBelief.replay(world, params, fresh.history())
    np.testing.assert_array_equal(replayed.covariance_rows(rows), fresh.covariance_rows(rows))
    np.testing.assert_array_equal(replayed.std(), asked.std())


@pytest.mark.parametrize("mode", ["paper", "exact"])
def test_scalable_covariance_block_is_that_of_the_rows(mode):
    """A large map's planner snapshot: the covariance among some positions equals those rows
    at those columns (to rounding: the low-rank term's product runs over fewer columns), and
    its tiles, computed over the blocks of the positions only and widened when asked for
    more, give the same block bit for bit however they were widened before."""
    from lightplace_ros.core.decision.planner import reachable_positions
    world = _world(24, 20)
    params = FactorGraphParams(mode=mode, dense_limit=0)
    asked, fresh = FactorGraphBelief(world, params), FactorGraphBelief(world, params)
    rng = np.random.default_rng(4)
    for kind, a, b in _events(world, configs=2, per_config=4, seed=4):
        for belief in (asked, fresh):
            (belief.set_configuration if kind == "configuration" else belief.add_measurement)(a, b)
        asked.covariance_block(reachable_positions(world, int(rng.choice(world.free_cells)), 2))
    positions = reachable_positions(world, int(world.free_cells[200]), 6)
    block = asked.covariance_block(positions)
    _close(block, fresh.covariance_rows(positions)[:, positions], "covariance block")
    np.testing.assert_array_equal(block, FactorGraphBelief.replay(
        world, params, fresh.history()).covariance_block(positions))


def _hand_posterior(world: World, params: FactorGraphParams, events):
    """Mean and covariance of [v_s; v_u] from the factors, dense numpy, no gtsam: information
    matrix and vector of each configuration; a re-configuration carries over, in paper mode, the
    posterior mean and variance of v_u at every cell measured so far (unary factors), in exact
    mode the information on v_u of the old analytical factors, v_s links and measurements with
    the old v_s integrated out (the Schur complement)."""
    n = world.free_cells.size
    edges, distance = link_edges(world)
    sig_s, sig_u = params.link_sigma(distance), params.link_sigma(distance, unknown=True)
    s, u = np.arange(n), n + np.arange(n)

    def links(info, vec, keys, sigma, values):
        for (i, j), sg, v in zip(edges, sigma, values):
            a, b = keys[i], keys[j]
            w = 1.0 / sg ** 2
            info[a, a] += w; info[b, b] += w; info[a, b] -= w; info[b, a] -= w
            vec[a] += w * v; vec[b] -= w * v

    static_info, static_vec = np.zeros((2 * n, 2 * n)), np.zeros(2 * n)
    static_info[u, u] = 1.0 / params.unknown_prior_sigma ** 2
    static_vec[u] = params.unknown_prior_mean / params.unknown_prior_sigma ** 2
    links(static_info, static_vec, u, sig_u, np.zeros(len(edges)))
    past_info, past_vec = np.zeros((2 * n, 2 * n)), np.zeros(2 * n)
    config_info = config_vec = None
    meas = []
    measured = set()
    for kind, a, b in events:
        if kind == "configuration":
            if meas:
                info, vec = config_info.copy(), config_vec.copy()
                for pos, y in meas:
                    h = np.zeros(2 * n); h[pos] = h[n + pos] = 1.0
                    info += np.outer(h, h) / params.measurement_sigma ** 2
                    vec += h * y / params.measurement_sigma ** 2
                if params.mode == "paper":
                    full_info = info + past_info + static_info
                    cov = np.linalg.inv(full_info)
                    mean = cov @ (vec + past_vec + static_vec)
                    past_info, past_vec = np.zeros((2 * n, 2 * n)), np.zeros(2 * n)
                    for pos in sorted(measured):
                        var = cov[n + pos, n + pos]
                        past_info[n + pos, n + pos] = 1.0 / var
                        past_vec[n + pos] = mean[n + pos] / var
                else:
                    ss, su, uu = info[:n, :n], info[:n, n:], info[n:, n:]
                    schur = uu - su.T @ np.linalg.solve(ss, su)
                    past_info[n:, n:] += schur
                    past_vec[n:] += vec[n:] - su.T @ np.linalg.solve(ss, vec[:n])
            pred = b
            sigma = params.analytical_sigma(pred)
            config_info, config_vec = np.zeros((2 * n, 2 * n)), np.zeros(2 * n)
            config_info[s, s] = 1.0 / sigma ** 2
            config_vec[s] = pred / sigma ** 2
            links(config_info, config_vec, s, sig_s, pred[edges[:, 0]] - pred[edges[:, 1]])
            meas = []
        else:
            pos = int(world.free_index[a])
            meas.append((pos, b))
            measured.add(pos)
    info = config_info + past_info + static_info
    vec = config_vec + past_vec + static_vec
    for pos, y in meas:
        h = np.zeros(2 * n); h[pos] = h[n + pos] = 1.0
        info += np.outer(h, h) / params.measurement_sigma ** 2
        vec += h * y / params.measurement_sigma ** 2
    cov = np.linalg.inv(info)
    return cov @ vec, cov


@pytest.mark.parametrize("mode", ["paper", "exact"])
def test_scalable_posterior_equals_gaussian_conditioning_by_hand(mode):
    world = World(nx=5, ny=4, spacing=0.35, obstacles=(Box(0.9, 0.7, 0.1, 0.1),))
    params = FactorGraphParams(mode=mode, dense_limit=0)
    events = _events(world, configs=3, per_config=4, seed=7)
    belief = FactorGraphBelief(world, params)
    for kind, a, b in events:
        (belief.set_configuration if kind == "configuration" else belief.add_measurement)(a, b)
    mean, cov = _hand_posterior(world, params, events)
    n = belief.n
    t = np.hstack([np.eye(n), np.eye(n)])
    cov_l = t @ cov @ t.T
    _close(belief.mean_configured(), mean[:n], "mean of L^s")
    _close(belief.mean_unknown(), mean[n:], "mean of L^u")
    _close(belief.std_configured(), np.sqrt(np.diag(cov)[:n]), "std of L^s")
    _close(belief.std_unknown(), np.sqrt(np.diag(cov)[n:]), "std of L^u")
    _close(belief.std(), np.sqrt(np.diag(cov_l)), "std of L")
    _close(belief.covariance_rows(np.arange(n)), cov_l, "covariance of L")


def test_block_factor_solves_and_inverts_a_banded_matrix():
    """A random SPD matrix with a 5x7 grid's pattern, in both orders, against numpy."""
    world = World(nx=7, ny=5, spacing=0.35)
    edges, _ = link_edges(world)
    n = world.free_cells.size
    rng = np.random.default_rng(2)
    w = rng.uniform(0.1, 2.0, len(edges))
    a = np.zeros((n, n))
    for (i, j), v in zip(edges, w):
        a[i, j] = a[j, i] = -v
    diag = -a.sum(axis=1) + rng.uniform(0.01, 1.0, n)
    a[np.arange(n), np.arange(n)] = diag
    coords = (world.free_cells % world.nx, world.free_cells // world.nx)
    order, b = band_order(n, edges, coords)
    assert b == 5                                   # column-major: the shorter side
    factor = BlockTridiagonal(diag, (edges[:, 0], edges[:, 1], -w), order, b)
    inv = np.linalg.inv(a)
    _close(factor.inverse_diagonal(), np.diag(inv), "diagonal of the inverse")
    rhs = rng.normal(size=(n, 3))
    _close(factor.solve(rhs), inv @ rhs, "solve")
    _close(factor.column(4), inv[:, 4], "column")
    _close(factor.columns(np.array([0, 9, 5, 30])), inv[:, [0, 9, 5, 30]], "columns")


def test_gp_large_map_path_equals_the_full_covariance_path(monkeypatch):
    world = _world(9, 8)
    rng = np.random.default_rng(4)
    full = ResidualGPBelief(world, GPParams())
    monkeypatch.setattr(residual_gp, "FULL_COVARIANCE_CELLS", 0)
    rowwise = ResidualGPBelief(world, GPParams())
    for c in range(2):
        pred = rng.uniform(0, 300, full.n)
        for b in (full, rowwise):
            b.set_configuration(c, pred)
        for _ in range(5):
            cell, y = int(rng.choice(world.free_cells)), float(rng.uniform(0, 300))
            for b in (full, rowwise):
                b.add_measurement(cell, y)
    rows = np.array([0, 3, 17])
    _close(rowwise.mean(), full.mean(), "GP mean")
    _close(rowwise.std(), full.std(), "GP std")
    _close(rowwise.covariance_rows(rows), full.covariance()[rows], "GP covariance rows")
    _close(rowwise.covariance_diagonal(), np.diag(full.covariance()), "GP covariance diagonal")
    desired = rng.uniform(0, 300, full.n)
    _close(rowwise.log_likelihood(desired), full.log_likelihood(desired), "GP log-likelihood")


def test_gp_large_map_rows_reuse_the_last_prior_rows_bit_for_bit(monkeypatch):
    """The row-wise GP keeps the prior kernel rows of its last covariance_rows call (the
    planner's diamond moves a cell a step): overlapping, new and repeated positions give the
    same rows, bit for bit, as a belief asked nothing before, also after new hyperparameters."""
    monkeypatch.setattr(residual_gp, "FULL_COVARIANCE_CELLS", 0)
    world = _world(9, 8)
    rng = np.random.default_rng(7)
    pred = rng.uniform(0, 300, world.free_cells.size)
    warm, fresh = ResidualGPBelief(world, GPParams()), ResidualGPBelief(world, GPParams())
    for b in (warm, fresh):
        b.set_configuration(0, pred)
        b.add_measurement(int(world.free_cells[3]), 120.0)
    warm.covariance_rows(np.array([0, 1, 2, 5]))
    rows = np.array([2, 5, 9, 2, 30])
    np.testing.assert_array_equal(warm.covariance_rows(rows), fresh.covariance_rows(rows))
    for b in (warm, fresh):
        b.hyper = (b.hyper[0] * 1.5, *b.hyper[1:])
    other = ResidualGPBelief(world, GPParams())
    other.set_configuration(0, pred)
    other.add_measurement(int(world.free_cells[3]), 120.0)
    other.hyper = warm.hyper
    np.testing.assert_array_equal(warm.covariance_rows(rows), other.covariance_rows(rows))
