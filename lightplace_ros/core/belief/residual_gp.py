"""Residual-GP baseline belief: analytical prediction + a GP on the measurement residuals.

Each measurement's residual is ``y - prediction[cell]`` with the prediction of the configuration
active when it was taken, so residuals stay valid across re-configurations. The GP has a
squared-exponential kernel on cell centres (Euclidean: it ignores obstacles, the baseline's known
weakness) and a Gaussian noise term. Outputs, in the Belief protocol's terms:

* ``mean_unknown`` / ``std_unknown``: the GP posterior of the residual (latent, no noise);
* ``mean_configured`` / ``std_configured``: the current analytical prediction, std 0 (the GP has
  no separate model of the configured light; all uncertainty sits in the residual);
* ``mean`` = prediction + residual mean, ``std`` = residual std (a std, never a variance),
  ``covariance`` = GP posterior covariance of the residual at the free cells.

Hyperparameters come from ``GPParams``; with ``fit_hyperparameters`` they are re-fitted by
maximum marginal likelihood after every measurement (deterministic, so ``replay`` reproduces it).

Large maps: up to ``FULL_COVARIANCE_CELLS`` free cells the posterior covariance over all cells is
formed (n^2, the 13x13 to 40x40 results depend on its exact rounding). Beyond, nothing n^2 is
kept and the posterior is still exact: with m measurements, ``V = chol(K_mm + noise)^-1 K_mn``
(m x n) gives the variances ``s^2 - sum_i V_ix^2`` and any covariance rows
``K(P, .) - V[:, P]^T V`` on demand; the factor, V and ``chol^-1 r`` grow by one row per
measurement (O(m n) per step, O(|P| (m + 1) n) per row set).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import cho_factor, cho_solve, solve_triangular

from lightplace_ros.core.belief.factor_graph import HistoryBelief, single_threaded_blas
from lightplace_ros.core.belief.params import GP_FULL_COVARIANCE_CELLS, GPParams
from lightplace_ros.core.light.world import World

FULL_COVARIANCE_CELLS = GP_FULL_COVARIANCE_CELLS
_LOG_BOUNDS = np.log([(0.1, 10.0), (0.1, 1.0e3), (0.1, 100.0)])   # lengthscale, signal, noise


def se_kernel(a: np.ndarray, b: np.ndarray, lengthscale: float, signal_sigma: float) -> np.ndarray:
    """Squared-exponential kernel ``s^2 exp(-|a - b|^2 / (2 l^2))`` between point sets."""
    d2 = np.sum((a[:, None, :] - b[None, :, :]) ** 2, axis=-1)
    return signal_sigma ** 2 * np.exp(-0.5 * d2 / lengthscale ** 2)


def kernel_rows(a: np.ndarray, b: np.ndarray, lengthscale: float, signal_sigma: float) -> np.ndarray:
    """``se_kernel`` of 2-D points without the (len(a), len(b), 2) difference array (large maps)."""
    d2 = (a[:, 0, None] - b[None, :, 0]) ** 2 + (a[:, 1, None] - b[None, :, 1]) ** 2
    return signal_sigma ** 2 * np.exp(-0.5 * d2 / lengthscale ** 2)


def log_marginal_likelihood(x: np.ndarray, r: np.ndarray, lengthscale, signal_sigma, noise_sigma) -> float:
    """log N(r | 0, K(x, x) + noise^2 I)."""
    k = se_kernel(x, x, lengthscale, signal_sigma) + noise_sigma ** 2 * np.eye(len(r))
    c = cho_factor(k, lower=True)
    return float(-0.5 * r @ cho_solve(c, r) - np.sum(np.log(np.diag(c[0])))
                 - 0.5 * len(r) * np.log(2 * np.pi))


class ResidualGPBelief(HistoryBelief):
    """GP on residual = measurement - analytical prediction (see module docstring)."""

    def __init__(self, world: World, params: GPParams = GPParams()) -> None:
        super().__init__(world, params)
        self.hyper = (params.lengthscale, params.signal_sigma, params.noise_sigma)
        self.measurement_variance = params.noise_sigma ** 2
        self._centres = world.cell_centres[world.free_cells]
        self._positions: list[int] = []
        self._residuals: list[float] = []
        self._cache: tuple | None = None
        self._rowwise = self.n > FULL_COVARIANCE_CELLS     # large map (module docstring)
        # large maps: chol(K_mm + noise) (m, m), V (m, n) and z = chol^-1 r (m,), grown by one
        # row per measurement (rebuilt whole when the hyperparameters change)
        self._grown: tuple | None = None

    def _configured_state(self, pred: np.ndarray) -> None:
        return None  # residuals keep the prediction of their own configuration

    def _adopt_configuration(self, state: None) -> None:
        pass

    def _apply_measurement(self, pos: int, value: float) -> None:
        self._positions.append(pos)
        self._residuals.append(value - float(self._prediction[pos]))
        if self.params.fit_hyperparameters and len(self._residuals) >= 2:
            self.fit_hyperparameters()
        elif self._large():
            with single_threaded_blas():
                self._grow()
        self._cache = None

    def _grow(self) -> None:
        """Large maps: the Cholesky factor, V and z with the newest measurement, O(m n)."""
        lengthscale, signal, noise = self.hyper
        new = self._centres[self._positions[-1]]
        k_new = kernel_rows(new[None], self._centres, lengthscale, signal)[0]     # (n,)
        r = self._residuals[-1]
        if self._grown is None:
            d = math.sqrt(signal ** 2 + noise ** 2)
            self._grown = (np.array([[d]]), (k_new / d)[None], np.array([r / d]))
            return
        chol, v, z = self._grown
        l = solve_triangular(chol, k_new[self._positions[:-1]], lower=True)
        d = math.sqrt(signal ** 2 + noise ** 2 - float(l @ l))
        m = chol.shape[0]
        grown = np.zeros((m + 1, m + 1))
        grown[:m, :m], grown[m, :m], grown[m, m] = chol, l, d
        self._grown = (grown, np.vstack([v, (k_new - l @ v) / d]), np.append(z, (r - l @ z) / d))

    def fit_hyperparameters(self) -> tuple[float, float, float]:
        """Maximise the log marginal likelihood over (lengthscale, signal, noise) from the current
        values (L-BFGS-B in log space, bounded); sets and returns the new hyperparameters."""
        from scipy.optimize import minimize     # here: 0.3 s of every importer's start
        x = self._centres[self._positions]
        r = np.asarray(self._residuals)
        res = minimize(lambda t: -log_marginal_likelihood(x, r, *np.exp(t)), np.log(self.hyper),
                       method="L-BFGS-B", bounds=_LOG_BOUNDS)
        self.hyper = tuple(float(v) for v in np.exp(res.x))
        self.measurement_variance = self.hyper[2] ** 2
        self._cache = None
        self._grown = None
        return self.hyper

    def _large(self) -> bool:
        return self._rowwise

    def _factor(self) -> tuple[np.ndarray, np.ndarray]:
        """Large maps: the posterior mean of the residual and V (m x n, module docstring)."""
        self._require_configuration()
        if self._cache is None:
            lengthscale, signal, noise = self.hyper
            if not self._positions:
                self._cache = (np.zeros(self.n), np.zeros((0, self.n)))
            elif self._grown is not None and not self.params.fit_hyperparameters:
                _, v, z = self._grown
                self._cache = (v.T @ z, v)
            else:
                x = self._centres[self._positions]
                k = se_kernel(x, x, lengthscale, signal) + noise ** 2 * np.eye(len(x))
                chol = np.linalg.cholesky(k)
                cross = se_kernel(x, self._centres, lengthscale, signal)       # (m, n)
                alpha = cho_solve((chol, True), np.asarray(self._residuals))
                self._cache = (cross.T @ alpha, solve_triangular(chol, cross, lower=True))
        return self._cache

    def _posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """GP posterior (mean, covariance) of the residual at all free cells."""
        self._require_configuration()
        if self._large():
            mean, v = self._factor()
            prior = se_kernel(self._centres, self._centres, *self.hyper[:2])
            return mean, prior - v.T @ v
        if self._cache is None:
            lengthscale, signal, noise = self.hyper
            prior = se_kernel(self._centres, self._centres, lengthscale, signal)
            if not self._positions:
                self._cache = (np.zeros(self.n), prior)
            else:
                x = self._centres[self._positions]
                k = se_kernel(x, x, lengthscale, signal) + noise ** 2 * np.eye(len(x))
                chol = np.linalg.cholesky(k)
                cross = se_kernel(x, self._centres, lengthscale, signal)       # (m, n)
                v = solve_triangular(chol, cross, lower=True)
                alpha = cho_solve((chol, True), np.asarray(self._residuals))
                self._cache = (cross.T @ alpha, prior - v.T @ v)
        return self._cache

    def mean_unknown(self) -> np.ndarray:
        if self._large():
            return self._factor()[0].copy()
        return self._posterior()[0].copy()

    def mean_configured(self) -> np.ndarray:
        self._require_configuration()
        return self._prediction.copy()

    def _variances(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # Rounding can leave a tiny negative variance at well-measured cells; floor it.
        if self._large():
            v = self._factor()[1]
            var_u = np.maximum(self.hyper[1] ** 2 - np.einsum("ij,ij->j", v, v), 1e-12)
            return np.zeros(self.n), var_u, var_u
        var_u = np.maximum(np.diag(self._posterior()[1]), 1e-12)
        return np.zeros(self.n), var_u, var_u

    def covariance(self) -> np.ndarray:
        """Posterior covariance of L = prediction + residual (the prediction is fixed)."""
        return self._posterior()[1].copy()

    def covariance_rows(self, positions: np.ndarray) -> np.ndarray:
        """Rows ``positions`` of the covariance of L; on large maps without the n x n matrix."""
        positions = np.asarray(positions, dtype=int)
        if not self._large():
            return super().covariance_rows(positions)
        v = self._factor()[1]
        prior = self._prior_rows(positions)
        with single_threaded_blas():
            return prior - v[:, positions].T @ v

    def _prior_rows(self, positions: np.ndarray) -> np.ndarray:
        """The prior kernel rows of ``positions``, those of the last call reused (the
        planner's diamond moves one cell a step, so most rows repeat; a row is the same
        elementwise arithmetic either way). Memory: one set of rows, kept until the next
        call (or new hyperparameters)."""
        last_hyper, last = self.__dict__.get("_prior", (None, {}))
        if last_hyper != self.hyper:
            last = {}
        rows = np.empty((len(positions), self.n))
        missing = [i for i, p in enumerate(positions.tolist()) if p not in last]
        if missing:
            rows[missing] = kernel_rows(self._centres[positions[missing]], self._centres,
                                        *self.hyper[:2])
        for i, p in enumerate(positions.tolist()):
            if p in last:
                rows[i] = last[p]
        self._prior = (self.hyper, {p: rows[i] for i, p in enumerate(positions.tolist())})
        return rows

    def covariance_diagonal(self) -> np.ndarray:
        """The diagonal of the covariance of L (on large maps: the variances, unfloored)."""
        if not self._large():
            return super().covariance_diagonal()
        v = self._factor()[1]
        return self.hyper[1] ** 2 - np.einsum("ij,ij->j", v, v)
