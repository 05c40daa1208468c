"""ResidualGPBelief against the closed-form GP formulas written out independently."""
import json

import numpy as np
import pytest

from lightplace_ros.core.belief.factor_graph import BeliefError, condition_on_measurement
from lightplace_ros.core.belief.params import GPParams
from lightplace_ros.core.belief.residual_gp import ResidualGPBelief, log_marginal_likelihood
from lightplace_ros.core.light.world import Box, World

WORLD = World(nx=5, ny=4, spacing=0.35, obstacles=(Box(0.875, 0.525, 0.1, 0.1),))
PARAMS = GPParams(lengthscale=0.6, signal_sigma=15.0, noise_sigma=1.3)


def kernel(a, b, p):
    k = np.empty((len(a), len(b)))
    for i in range(len(a)):
        for j in range(len(b)):
            k[i, j] = p.signal_sigma ** 2 * np.exp(-np.sum((a[i] - b[j]) ** 2) / (2 * p.lengthscale ** 2))
    return k


def closed_form(xs, r, p):
    f = WORLD.cell_centres[WORLD.free_cells]
    k = kernel(xs, xs, p) + p.noise_sigma ** 2 * np.eye(len(xs))
    ks = kernel(f, xs, p)
    mean = ks @ np.linalg.solve(k, r)
    cov = kernel(f, f, p) - ks @ np.linalg.solve(k, ks.T)
    return mean, cov


def make(params=PARAMS):
    rng = np.random.default_rng(5)
    b = ResidualGPBelief(WORLD, params)
    n = b.n
    preds = [rng.uniform(10, 200, n), rng.uniform(10, 200, n)]
    cells, residuals = [], []
    for cid, pred in enumerate(preds):
        b.set_configuration(cid, pred)
        for pos in rng.integers(0, n, 4):
            y = float(pred[pos] + rng.normal(5, 10))
            b.add_measurement(int(WORLD.free_cells[pos]), y)
            cells.append(pos)
            residuals.append(y - pred[pos])   # prediction active when measured
    return b, preds, np.array(cells), np.array(residuals)


def test_equals_closed_form_gp():
    b, preds, cells, r = make()
    mean, cov = closed_form(WORLD.cell_centres[WORLD.free_cells][cells], r, PARAMS)
    np.testing.assert_allclose(b.mean_unknown(), mean, atol=1e-8)
    np.testing.assert_allclose(b.mean(), preds[-1] + mean, atol=1e-8)
    np.testing.assert_allclose(b.covariance(), cov, atol=1e-8)
    np.testing.assert_allclose(b.std(), np.sqrt(np.diag(cov)), atol=1e-8)   # a std, not a variance
    np.testing.assert_allclose(b.std_unknown(), b.std())
    assert np.all(b.std_configured() == 0) and np.array_equal(b.mean_configured(), preds[-1])


def test_rank1_hypotheticals_equal_conditioning_on_real_plus_hypothetical():
    b, _, cells, r = make()
    cov = b.covariance()
    hypothetical = [3, 3, 11]
    for pos in hypothetical:
        cov = condition_on_measurement(cov, pos, b.measurement_variance)
    xs = WORLD.cell_centres[WORLD.free_cells][np.r_[cells, hypothetical]]
    _, expected = closed_form(xs, np.zeros(len(xs)), PARAMS)   # covariance ignores values
    np.testing.assert_allclose(cov, expected, atol=1e-8)
    np.testing.assert_allclose(b.covariance(), closed_form(xs[:len(cells)], r, PARAMS)[1], atol=1e-8)


def test_prior_before_measurements_and_log_likelihood():
    b = ResidualGPBelief(WORLD, PARAMS)
    b.set_configuration(0, np.full(b.n, 50.0))
    np.testing.assert_allclose(b.std(), PARAMS.signal_sigma)
    desired = np.full(b.n, 60.0)
    expected = b.n * (-0.5 * (10 / 15) ** 2 - np.log(15) - 0.5 * np.log(2 * np.pi))
    assert b.log_likelihood(desired) == pytest.approx(expected, rel=1e-12)


def test_fit_increases_marginal_likelihood_and_replays():
    b, _, cells, r = make(GPParams(fit_hyperparameters=True))
    x = WORLD.cell_centres[WORLD.free_cells][cells]
    fitted = log_marginal_likelihood(x, r, *b.hyper)
    assert fitted >= log_marginal_likelihood(x, r, 0.7, 20.0, 1.0)
    assert b.measurement_variance == b.hyper[2] ** 2
    restored = ResidualGPBelief.replay(WORLD, b.params, json.loads(json.dumps(b.history())))
    assert restored.hyper == b.hyper
    assert np.array_equal(restored.covariance(), b.covariance())
    assert np.array_equal(restored.mean(), b.mean())


def test_bad_inputs():
    b = ResidualGPBelief(WORLD, PARAMS)
    with pytest.raises(BeliefError):
        b.add_measurement(0, 1.0)
    b.set_configuration(0, np.ones(b.n))
    for cell, value in [(0, float("nan")), (0, -1.0), (WORLD.cell_of(2, 1), 1.0), (99, 1.0)]:
        with pytest.raises(BeliefError):
            b.add_measurement(cell, value)
    with pytest.raises(BeliefError):
        b.set_configuration(1, np.ones(3))
