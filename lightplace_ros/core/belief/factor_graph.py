"""Belief over the light intensity of every free cell: the factor graph of paper section IV-B.

Two variables per free cell: ``v_s`` (light of the configured sources, key ``i``) and ``v_u``
(unknown light, key ``n + i``), ``i`` = position in ``World.free_cells``. Factors, all linear and
pre-whitened (unit noise, rows divided by sigma):

* analytical: ``v_s[i] = prediction[i]``, sigma = relative * |prediction| + floor;
* links between move-graph neighbours (free cells, obstacle-free segment), sigma growing with
  distance: ``v_u[i] - v_u[j] = 0`` and ``v_s[i] - v_s[j] = pred[i] - pred[j]`` (the analytical
  *error* is smooth, the inverse-square field is not; ``link_to_prediction=False`` gives 0);
* weak prior on every ``v_u`` (else the information matrix is singular where nothing is measured);
* additive measurement ``v_s[i] + v_u[i] = y`` (one JacobianFactor on two keys);
* on re-configuration, measurements under the old configuration no longer constrain ``v_s``.
  Paper mode: a unary previous-configuration factor on ``v_u`` at every cell measured so far,
  with the current posterior mean and variance (replacing earlier ones, which that posterior
  already contains). Exact mode: the old ``v_s`` are eliminated with gtsam and the resulting
  joint factor on the measured ``v_u`` is kept, so no information is double counted or lost.

Means come from gtsam's sparse elimination (``GaussianFactorGraph.optimize``); above
``kalman_mean_above`` variables (large maps) the dense path instead keeps them by the exact
Kalman step of each measurement from the kept joint covariance (O(n) instead of an elimination).
Covariances come from gtsam's information matrix (``hessian``) inverted by dense Cholesky once
per configuration and then conditioned by exact rank-1 updates per measurement. Above
``dense_limit`` variables the same posterior (means, variances, cross terms, covariance rows)
comes from ``sparse_posterior.SparseFactorGraph`` instead, without the (2n)^2 joint and without
gtsam: block factors of the n x n information of v_s and of v_u and exact rank-1 Kalman steps.
The belief is a pure function of its event history (``history()`` / ``replay``).
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any

import gtsam
import numpy as np
from scipy.linalg import lapack
from threadpoolctl import ThreadpoolController

from lightplace_ros.core.belief.gaussian import gaussian_log_likelihood
from lightplace_ros.core.belief.params import BeliefError, FactorGraphParams
from lightplace_ros.core.belief.sparse_posterior import SparseFactorGraph
from lightplace_ros.core.light.world import World

__all__ = ["BeliefError", "HistoryBelief", "FactorGraphBelief", "PreparedConfiguration",
           "condition_on_measurement", "link_edges"]

_UNIT = gtsam.noiseModel.Unit.Create(1)
_BLAS: ThreadpoolController | None = None


def single_threaded_blas():
    """Context manager: numpy's and scipy's OpenBLAS on one thread while inside.

    On this 2-core machine a multi-threaded potrf/potri of the ~300x300 information matrix took
    ~160-700 ms under load (its spinning threads fight the other processes and each other) and
    ~10 ms on one thread. The controller is built once; entering the limit costs ~50 us.
    """
    global _BLAS
    if _BLAS is None:
        _BLAS = ThreadpoolController()
    return _BLAS.limit(limits=1, user_api="blas")


def condition_on_measurement(cov: np.ndarray, pos: int, measurement_variance: float) -> np.ndarray:
    """Covariance of L after a (hypothetical) measurement at free position ``pos``.

    ``C' = C - C[:, pos] C[pos, :] / (C[pos, pos] + measurement_variance)``; exact Gaussian
    conditioning, independent of the measured value, so planners need no graph re-solve.
    """
    col = cov[:, pos]
    return cov - np.outer(col, col / (col[pos] + measurement_variance))


def link_edges(world: World) -> tuple[np.ndarray, np.ndarray]:
    """Free-position pairs (i < j) joined by a link, and their centre distances.

    Links follow ``World.move_graph``: 4-neighbours, both free, segment free of obstacles.
    """
    pairs = [(world.free_index[a], world.free_index[b])
             for a in world.free_cells for b in world.move_graph[a] if a < b]
    pairs = np.array(pairs, dtype=int).reshape(-1, 2)
    centres = world.cell_centres[world.free_cells]
    return pairs, np.linalg.norm(centres[pairs[:, 0]] - centres[pairs[:, 1]], axis=1)


@dataclass(frozen=True)
class PreparedConfiguration:
    """A configuration's effect on one belief, computed ahead of the event itself
    (``HistoryBelief.prepare_configuration``) and applied by ``adopt_configuration``: the node
    computes it while the lights are being placed, so their arrival only swaps it in. Valid
    only for the belief and the event history it was computed from."""

    config_id: int
    prediction: np.ndarray
    events: int                                  # the history's length when computed
    state: Any = field(repr=False)               # the subclass's new internal state
    owner: HistoryBelief = field(repr=False, compare=False)


class HistoryBelief:
    """Input validation, event history and the derived outputs shared by both beliefs.

    Subclasses implement ``_configured_state(pred)`` (what a new configuration makes of the
    current state, without changing it) and ``_adopt_configuration(state)``,
    ``_apply_measurement(pos, value)``, ``mean_unknown``, ``mean_configured``,
    ``_variances() -> (var_s, var_u, var_L)`` and ``covariance`` (and may give cheaper
    ``covariance_rows`` / ``covariance_diagonal``).
    """

    measurement_variance: float

    def __init__(self, world: World, params) -> None:
        self.world = world
        self.params = params
        self.n = int(world.free_cells.size)
        self._history: list[dict] = []
        self.config_id: int | None = None
        self._prediction: np.ndarray | None = None

    # --- events ---------------------------------------------------------------------------
    def set_configuration(self, config_id: int, predicted_configured: np.ndarray) -> None:
        """Switch to a new light configuration with its predicted L^s (free-cell order)."""
        self.adopt_configuration(self.prepare_configuration(config_id, predicted_configured))

    def prepare_configuration(self, config_id: int,
                              predicted_configured: np.ndarray) -> PreparedConfiguration:
        """Everything ``set_configuration`` computes, without changing the belief."""
        try:
            pred = np.array(predicted_configured, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise BeliefError(f"predicted map is not numeric: {exc}") from None
        if pred.size != self.n:
            raise BeliefError(f"predicted map has {pred.size} values, the world has {self.n} free cells")
        bad = np.flatnonzero(~np.isfinite(pred))
        if bad.size:
            raise BeliefError(f"predicted map is not finite at free positions {bad[:10].tolist()}")
        return PreparedConfiguration(int(config_id), pred, len(self._history),
                                     self._configured_state(pred), self)

    def is_current(self, prepared: PreparedConfiguration) -> bool:
        """Whether ``prepared`` was computed from this belief as it is now (no event since)."""
        return prepared.owner is self and prepared.events == len(self._history)

    def adopt_configuration(self, prepared: PreparedConfiguration) -> None:
        """Apply a prepared configuration: the same belief as ``set_configuration`` gives."""
        if not self.is_current(prepared):
            raise BeliefError(f"configuration {prepared.config_id} was prepared from another "
                              "belief state; prepare it again")
        self._history.append({"event": "configuration", "config_id": prepared.config_id,
                              "predicted": prepared.prediction.tolist()})
        self._adopt_configuration(prepared.state)
        self.config_id = prepared.config_id
        self._prediction = prepared.prediction

    def add_measurement(self, cell: int, value: float) -> None:
        """Add a sensor reading ``value`` (>= 0, finite) taken at World cell index ``cell``."""
        pos = self._check_cell(cell)
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise BeliefError(f"measurement value {value!r} is not a number") from None
        if not math.isfinite(value) or value < 0.0:
            raise BeliefError(f"measurement value {value!r} at cell {cell} must be finite and >= 0")
        if self._prediction is None:
            raise BeliefError("no light configuration yet: call set_configuration before add_measurement")
        self._history.append({"event": "measurement", "cell": int(cell), "value": value})
        self._apply_measurement(pos, value)

    def _check_cell(self, cell) -> int:
        if isinstance(cell, (bool, np.bool_)) or not isinstance(cell, (int, np.integer, float)):
            raise BeliefError(f"cell must be an integer cell index, got {cell!r}")
        if cell != int(cell):
            raise BeliefError(f"cell must be an integer cell index, got {cell!r}")
        if not 0 <= int(cell) < self.world.n_cells:
            raise BeliefError(f"cell {cell!r} is outside the {self.world.nx}x{self.world.ny} grid")
        pos = int(self.world.free_index[int(cell)])
        if pos < 0:
            raise BeliefError(f"cell {int(cell)} (col, row = {self.world.col_row(int(cell))}) is "
                              "inside an obstacle: no measurement can be taken there")
        return pos

    # --- persistence ----------------------------------------------------------------------
    def history(self) -> list[dict]:
        """The events so far, as JSON-serialisable dicts (floats round-trip exactly)."""
        return copy.deepcopy(self._history)

    @classmethod
    def replay(cls, world: World, params, history: list[dict]):
        """Rebuild a belief from ``history()``: the same events give bit-identical outputs."""
        belief = cls(world, params)
        for event in history:
            if event["event"] == "configuration":
                belief.set_configuration(event["config_id"], event["predicted"])
            elif event["event"] == "measurement":
                belief.add_measurement(event["cell"], event["value"])
            else:
                raise BeliefError(f"unknown history event {event.get('event')!r}")
        return belief

    # --- outputs --------------------------------------------------------------------------
    def _require_configuration(self) -> None:
        if self._prediction is None:
            raise BeliefError("the belief has no light configuration yet")

    def mean(self) -> np.ndarray:
        """Posterior mean of L = L^s + L^u per free cell."""
        return self.mean_configured() + self.mean_unknown()

    def std(self) -> np.ndarray:
        """Posterior std of L: sqrt(var_s + var_u + 2 cov_su), never sigma_s + sigma_u."""
        return np.sqrt(self._variances()[2])

    def std_unknown(self) -> np.ndarray:
        return np.sqrt(self._variances()[1])

    def std_configured(self) -> np.ndarray:
        return np.sqrt(self._variances()[0])

    def covariance_rows(self, positions: np.ndarray) -> np.ndarray:
        """Rows ``positions`` of the covariance of L (what a planner snapshot carries)."""
        return self.covariance()[np.asarray(positions, dtype=int)]

    def covariance_block(self, positions: np.ndarray) -> np.ndarray:
        """The covariance of L among ``positions``, (len(positions), len(positions)): what a
        large map's planner snapshot carries (``core.mission.snapshot_of``)."""
        positions = np.asarray(positions, dtype=int)
        return self.covariance_rows(positions)[:, positions]

    def covariance_diagonal(self) -> np.ndarray:
        """The diagonal of the covariance of L."""
        return np.diag(self.covariance()).copy()

    def log_likelihood(self, desired: np.ndarray) -> float:
        """sum_x log N(desired(x) | mean(x), std(x)) (paper's trigger), cells independent."""
        desired = np.asarray(desired, dtype=float).reshape(-1)
        if desired.size != self.n or not np.all(np.isfinite(desired)):
            raise BeliefError(f"desired map must be {self.n} finite values, got {desired.size}")
        return gaussian_log_likelihood(desired, self.mean(), self.std())


@dataclass(frozen=True)
class _Configured:
    """A factor graph's state right after a configuration (``FactorGraphBelief``'s fields)."""

    past: list
    configured: list
    graph: gtsam.GaussianFactorGraph
    joint: np.ndarray | None
    kalman_mean: np.ndarray | None      # above kalman_mean_above: the mean, kept up to date
    solution: np.ndarray | None         # otherwise: the mean of this graph, until a measurement


class FactorGraphBelief(HistoryBelief):
    """The paper's factor graph, solved with gtsam's linear machinery (see module docstring)."""

    def __init__(self, world: World, params: FactorGraphParams = FactorGraphParams()) -> None:
        super().__init__(world, params)
        n = self.n
        self.measurement_variance = params.measurement_sigma ** 2
        self._ordering = gtsam.Ordering(list(range(2 * n)))
        self._edges, distance = link_edges(world)
        self._edge_sigma = params.link_sigma(distance)
        # the whitened coefficients of the v_s links do not change with the configuration
        self._link_coefficients = [(int(i), int(j), np.array([[1.0 / s]]), np.array([[-1.0 / s]]))
                                   for (i, j), s in zip(self._edges, self._edge_sigma)]
        unknown_sigma = params.link_sigma(distance, unknown=True)
        self._sparse: SparseFactorGraph | None = None   # beyond dense_limit: the whole posterior
        self._static: list = []
        if not self._dense():
            cols, rows = world.free_cells % world.nx, world.free_cells // world.nx
            self._sparse = SparseFactorGraph(n, self._edges, self._edge_sigma, unknown_sigma,
                                             params, coords=(cols, rows))
        else:
            self._static = [_diff(n + i, n + j, 0.0, s)
                            for (i, j), s in zip(self._edges, unknown_sigma)]
            self._static += [_unary(n + i, params.unknown_prior_mean, params.unknown_prior_sigma)
                             for i in range(n)]
        self._configured: list = []     # analytical + v_s links of the current configuration
        self._measurements: list = []   # measurement factors of the current configuration
        self._measured: set[int] = set()  # free positions measured under any configuration
        self._past: list = []           # previous-configuration factors (paper) / v_u marginals (exact)
        self._graph = gtsam.GaussianFactorGraph()
        self._cache: dict = {}
        self._joint: np.ndarray | None = None  # dense path: joint covariance, kept up to date
        self._kalman_mean: np.ndarray | None = None  # above kalman_mean_above: [v_s; v_u], kept up to date

    # --- events ---------------------------------------------------------------------------
    def _configured_state(self, pred: np.ndarray):
        if self._sparse is not None:
            with single_threaded_blas():
                return self._sparse.configured(pred)
        past = self._carry_over() if self._measurements else self._past
        p = self.params
        sig = p.analytical_sigma(pred)
        # as _unary's 1 / sigma and mean / sigma, element by element
        configured = [gtsam.JacobianFactor(i, np.array([[a]]), np.array([b]), _UNIT)
                      for i, a, b in zip(range(self.n), 1.0 / sig, pred / sig)]
        values = (pred[self._edges[:, 0]] - pred[self._edges[:, 1]] if p.link_to_prediction
                  else np.zeros(len(self._edges)))
        whitened = values / self._edge_sigma        # as _diff's value / sigma, element by element
        for (i, j, a, minus_a), b in zip(self._link_coefficients, whitened):
            configured.append(gtsam.JacobianFactor(i, a, j, minus_a, np.array([b]), _UNIT))
        graph = gtsam.GaussianFactorGraph()
        for factor in self._static + configured + past:
            graph.push_back(factor)
        joint = self._batch_joint(graph) if self._dense() else None
        mean = np.array(graph.optimize().vector())   # every reader's first need: computed ahead too
        kalman = joint is not None and 2 * self.n > p.kalman_mean_above
        return _Configured(past, configured, graph, joint, mean if kalman else None,
                           None if kalman else mean)

    def _adopt_configuration(self, state) -> None:
        if self._sparse is not None:
            self._sparse.adopt(state)
            return
        self._past, self._configured, self._graph = state.past, state.configured, state.graph
        self._joint, self._kalman_mean = state.joint, state.kalman_mean
        self._measurements = []
        self._cache = {} if state.solution is None else {"x": state.solution}

    def _apply_measurement(self, pos: int, value: float) -> None:
        if self._sparse is not None:
            self._measured.add(pos)
            with single_threaded_blas():
                self._sparse.measure(pos, value)
            return
        sigma = self.params.measurement_sigma
        a = np.array([[1.0 / sigma]])
        factor = gtsam.JacobianFactor(pos, a, self.n + pos, a, np.array([value / sigma]), _UNIT)
        self._measurements.append(factor)
        self._measured.add(pos)
        self._graph.push_back(factor)
        self._cache = {}
        if self._joint is not None:
            # Exact rank-1 conditioning on h = e_s + e_u (O(n^2), vs O(n^3) for a re-inversion);
            # the tests check it against the dense batch solution. Done eagerly so the state
            # depends only on the history, not on which outputs were queried when.
            j = self._joint
            col = j[:, pos] + j[:, self.n + pos]
            innovation_variance = col[pos] + col[self.n + pos] + self.measurement_variance
            if self._kalman_mean is not None:
                predicted = self._kalman_mean[pos] + self._kalman_mean[self.n + pos]
                self._kalman_mean += col * ((value - predicted) / innovation_variance)
            _subtract_outer(j, col, col / innovation_variance)

    def _carry_over(self) -> list:
        """Factors that keep what the old configuration's measurements said about v_u."""
        if self.params.mode == "paper":
            measured = np.array(sorted(self._measured))
            mean_u = self.mean_unknown()[measured]
            var_u = self._variances()[1][measured]
            return [_unary(self.n + i, m, math.sqrt(v)) for i, m, v in zip(measured, mean_u, var_u)]
        old = gtsam.GaussianFactorGraph()
        for factor in self._configured + self._measurements:
            old.push_back(factor)
        _, marginal = old.eliminatePartialSequential(gtsam.Ordering(list(range(self.n))))
        kept = [marginal.at(k) for k in range(marginal.size()) if len(marginal.at(k).keys())]
        return self._past + kept

    # --- solution -------------------------------------------------------------------------
    def _solution(self) -> np.ndarray:
        """Stacked means [v_s; v_u] from gtsam's elimination (keys 0..2n-1 in order)."""
        self._require_configuration()
        if self._sparse is not None:
            return self._sparse.mean
        if self._kalman_mean is not None:
            return self._kalman_mean
        if "x" not in self._cache:
            self._cache["x"] = self._graph.optimize().vector()
        return self._cache["x"]

    def mean_configured(self) -> np.ndarray:
        return self._solution()[: self.n].copy()

    def mean_unknown(self) -> np.ndarray:
        return self._solution()[self.n:].copy()

    def _dense(self) -> bool:
        return 2 * self.n <= self.params.dense_limit

    def joint_covariance(self) -> np.ndarray:
        """(2n, 2n) covariance of [v_s; v_u] (dense path only; read-only view)."""
        self._require_configuration()
        if self._joint is None:
            raise BeliefError(f"{2 * self.n} variables exceed dense_limit; use covariance(positions)")
        return self._joint

    def _batch_joint(self, graph: gtsam.GaussianFactorGraph) -> np.ndarray:
        """Dense inverse of ``graph``'s information matrix (Cholesky, LAPACK potrf/potri)."""
        info, _ = graph.hessian(self._ordering)
        with single_threaded_blas():
            chol, status = lapack.dpotrf(info, lower=1)
            if status != 0:
                raise BeliefError("information matrix is not positive definite")
            inv, _ = lapack.dpotri(chol, lower=1)
        return np.tril(inv) + np.tril(inv, -1).T

    def _variances(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Marginal variances (v_s, v_u, L) per free cell; L includes 2 cov(v_s, v_u)."""
        self._require_configuration()
        if "var" not in self._cache:
            n = self.n
            if self._dense():
                d = np.diag(self.joint_covariance())
                cross = np.diag(self.joint_covariance()[:n, n:])
                var_s, var_u = d[:n], d[n:]
            else:
                return self._sparse.variances()
            self._cache["var"] = (var_s, var_u, var_s + var_u + 2.0 * cross)
        return self._cache["var"]

    def covariance_rows(self, positions: np.ndarray) -> np.ndarray:
        """Rows ``positions`` of the covariance of L, (len(positions), n_free): on the dense path
        bit-identical to ``covariance()[positions]`` at a fraction of its cost."""
        return self._covariance_at(positions, block=False)

    def covariance_block(self, positions: np.ndarray) -> np.ndarray:
        """The covariance of L among ``positions``: ``covariance_rows(positions)[:, positions]``
        without the rows' other columns (on the dense path bit for bit, on the sparse one to
        rounding: ``SparseFactorGraph.covariance_block``)."""
        return self._covariance_at(positions, block=True)

    def _covariance_at(self, positions: np.ndarray, block: bool) -> np.ndarray:
        self._require_configuration()
        positions = np.asarray(positions, dtype=int)
        if not self._dense():
            with single_threaded_blas():
                sparse = self._sparse
                return (sparse.covariance_block if block else sparse.covariance_rows)(positions)
        n, j = self.n, self.joint_covariance()
        if block:      # the columns of v_s and v_u at positions
            columns = np.concatenate([positions, n + positions])
            t = j[np.ix_(positions, columns)] + j[np.ix_(n + positions, columns)]
        else:
            t = j[positions] + j[n + positions]            # rows of T J, T = [I I]
        half = t.shape[1] // 2
        return t[:, :half] + t[:, half:]

    def covariance_diagonal(self) -> np.ndarray:
        """The diagonal of the covariance of L; on the dense path bit-identical to
        ``np.diag(covariance())``."""
        self._require_configuration()
        if not self._dense():
            return self._variances()[2]
        n, j = self.n, self.joint_covariance()
        i = np.arange(n)
        return (j[i, i] + j[n + i, i]) + (j[i, n + i] + j[n + i, n + i])

    def covariance(self, positions: np.ndarray | None = None) -> np.ndarray:
        """Posterior covariance of L (n_free x n_free), or its columns at free ``positions``."""
        self._require_configuration()
        n = self.n
        positions = np.arange(n) if positions is None else np.asarray(positions, dtype=int)
        if self._dense():
            j = self.joint_covariance()
            t = j[:n] + j[n:]                         # T J with T = [I I]
            return t[:, positions] + t[:, n + positions]
        with single_threaded_blas():
            return self._sparse.covariance_rows(positions).T


def _subtract_outer(a: np.ndarray, x: np.ndarray, y: np.ndarray, rows: int = 256) -> None:
    """``a -= outer(x, y)`` in place, a block of rows at a time: the same products and
    differences as ``a - np.outer(x, y)`` (bit for bit) without its two n^2 temporaries."""
    for start in range(0, a.shape[0], rows):
        block = a[start:start + rows]
        np.subtract(block, np.outer(x[start:start + rows], y), out=block)


def _unary(key: int, mean: float, sigma: float):
    return gtsam.JacobianFactor(key, np.array([[1.0 / sigma]]), np.array([mean / sigma]), _UNIT)


def _diff(key_a: int, key_b: int, value: float, sigma: float):
    """Factor ``x_a - x_b = value`` with std ``sigma``."""
    return gtsam.JacobianFactor(key_a, np.array([[1.0 / sigma]]), key_b, np.array([[-1.0 / sigma]]),
                                np.array([value / sigma]), _UNIT)
