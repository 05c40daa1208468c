"""The factor-graph posterior of large maps, exactly, without the (2n)^2 joint covariance.

``FactorGraphBelief`` uses this beyond ``dense_limit`` variables. It is the same Gaussian as the
dense path (the same factors, see ``factor_graph``'s module docstring), computed another way:

* Right after a configuration the information matrix is block diagonal in ``[v_s; v_u]``: the
  analytical factors and v_s links act on v_s only, the static v_u links and prior and the
  previous-configuration factors on v_u only (the configuration's measurements are not there
  yet). ``A_s`` (v_s) and ``A_u`` (v_u) are sparse n x n matrices with the move graph's pattern.
* Ordered row by row (or column by column, whichever is narrower), their nonzeros lie within a
  band of width b <= the grid's shorter side, so in blocks of b they are block tridiagonal:
  ``BlockTridiagonal`` factors one exactly (a block LDL^T, dense b x b Cholesky per block,
  O(b^2 n)) and from that factor gives every marginal variance (the diagonal blocks of the
  inverse, the block form of the Takahashi recursion, O(b^2 n)) and solves (O(b n) per column).
* Paper mode's previous-configuration factors are unary: they join ``A_u``'s diagonal. Exact
  mode's are one joint information matrix J on the cells measured so far (the old v_s
  eliminated, ``H^T Q^-1 H`` per configuration, as gtsam's partial elimination gives): the
  static ``A_u`` is factored once per belief, and J enters by the Woodbury identity,
  ``Sigma_uu = A_u^-1 - F F^T`` with F of one column per measured cell.
* Each measurement ``y = v_s[p] + v_u[p] + noise`` is an exact rank-1 Kalman step: ``c = Sigma h``
  costs one solve with each factor plus the earlier steps' columns (O(b n + k n) for the k-th
  measurement of a configuration); the means, the variances of v_s, v_u and L and the
  cross terms cov(v_s, v_u) of every cell then change in O(n).
* ``covariance_rows(P)``: the configuration's covariance columns by solves with each factor, in
  fixed tiles of ``TILE`` positions kept for the next call (a robot's next rows are mostly the
  same), less the low-rank terms. ``covariance_block(P)``, the planner's (P x P), computes a
  tile only over the blocks that hold P (``_Tile``: widened when a later P needs more), and
  the low-rank terms only at P: O(b^2 |P| (blocks of P) + m |P|^2), nothing n-long per row.

Nothing here depends on which outputs were asked for when: the state after each event is a
function of the event history only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from lightplace_ros.core.belief.params import BeliefError, FactorGraphParams

#: covariance columns are computed, and kept, in tiles of this many positions consecutive in
#: the band order
TILE = 32

__all__ = ["BlockTridiagonal", "SparseFactorGraph", "SparseConfiguration", "band_order",
           "sparse_belief_bytes"]


def band_order(n: int, edges: np.ndarray,
               coords: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, int]:
    """The ordering of the free positions (``order[k]`` = position at rank k) that keeps every
    link closest to the diagonal, of the free order (row-major) and the column-major order
    (from ``coords`` = (columns, rows) of the positions, if given); and that band's width."""
    identity = np.arange(n)
    if len(edges) == 0:
        return identity, 1
    width = int(np.max(np.abs(edges[:, 0] - edges[:, 1])))
    if coords is None:
        return identity, max(width, 1)
    column = np.lexsort((coords[1], coords[0]))
    rank = np.empty(n, dtype=int)
    rank[column] = identity
    other = int(np.max(np.abs(rank[edges[:, 0]] - rank[edges[:, 1]])))
    return (column, max(other, 1)) if other < width else (identity, max(width, 1))


class BlockTridiagonal:
    """Exact factor of an SPD matrix that is block tridiagonal in blocks of ``b`` (after a
    permutation): ``S_k = D_k - B_k S_{k-1}^-1 B_k^T`` (dense Cholesky, LAPACK potrf/potri),
    ``G_k = S_k^-1 B_{k+1}^T``, and the same from the last block up, ``T_k = D_k - B_{k+1}^T
    T_{k+1}^-1 B_{k+1}``, ``H_k = T_k^-1 B_k``. Solves, the diagonal blocks of the inverse
    (``Sigma_k = S_k^-1 + G_k Sigma_{k+1} G_k^T``) and its columns (from ``Sigma_k`` up by
    ``Sigma_jk = -G_j Sigma_{j+1,k}``, down by ``Sigma_jk = -H_j Sigma_{j-1,k}``) follow."""

    def __init__(self, diagonal: np.ndarray, lower: np.ndarray, order: np.ndarray, b: int) -> None:
        """``diagonal`` (n,) and ``lower`` ((i, j, value) arrays of the strictly-lower couplings,
        in position indices) of the matrix; ``order`` as from ``band_order``, width ``b``."""
        n = diagonal.size
        self.n, self.b = n, b
        self.order = order
        self.rank = np.empty(n, dtype=int)
        self.rank[order] = np.arange(n)
        nb = -(-n // b)
        self.nb = nb
        size = nb * b
        d = np.zeros((nb, b, b))
        off = np.zeros((nb, b, b))                   # off[k] = A[block k, block k-1]
        local = np.arange(size)
        pad = np.ones(size)
        pad[self.rank] = diagonal
        d[local // b, local % b, local % b] = pad    # padding: decoupled unit variables
        i, j, value = lower
        ri, rj = self.rank[i], self.rank[j]
        hi, lo = np.maximum(ri, rj), np.minimum(ri, rj)
        bh, bl = hi // b, lo // b
        same = bh == bl
        if np.any(bh - bl > 1):
            raise BeliefError("a link lies outside the band of the block factor")
        np.add.at(d, (bh[same], hi[same] % b, lo[same] % b), value[same])
        np.add.at(d, (bh[same], lo[same] % b, hi[same] % b), value[same])
        np.add.at(off, (bh[~same], hi[~same] % b, lo[~same] % b), value[~same])
        self.sinv = np.empty((nb, b, b))
        self.g = np.zeros((nb, b, b))
        s = d[0]
        for k in range(nb):
            if k:
                s = d[k] - off[k] @ self.g[k - 1]
                s = 0.5 * (s + s.T)
            chol, status = lapack.dpotrf(s, lower=1)
            if status != 0:
                raise BeliefError("information matrix is not positive definite")
            inv, _ = lapack.dpotri(chol, lower=1)
            self.sinv[k] = np.tril(inv) + np.tril(inv, -1).T
            if k + 1 < nb:
                self.g[k] = self.sinv[k] @ off[k + 1].T
        self.h = np.zeros((nb, b, b))
        for k in range(nb - 1, 0, -1):
            t = d[k] if k == nb - 1 else d[k] - off[k + 1].T @ self.h[k + 1]
            chol, status = lapack.dpotrf(0.5 * (t + t.T), lower=1)
            if status != 0:
                raise BeliefError("information matrix is not positive definite")
            self.h[k] = lapack.dpotrs(chol, off[k], lower=1)[0]
        self.sigma = np.empty((nb, b, b))             # diagonal blocks of the inverse
        self.sigma[-1] = self.sinv[-1]
        for k in range(nb - 2, -1, -1):
            block = self.sinv[k] + self.g[k] @ self.sigma[k + 1] @ self.g[k].T
            self.sigma[k] = 0.5 * (block + block.T)

    def inverse_diagonal(self) -> np.ndarray:
        """diag(A^-1) in position order."""
        return np.diagonal(self.sigma, axis1=1, axis2=2).reshape(-1)[self.rank].copy()

    def columns(self, positions: np.ndarray) -> np.ndarray:
        """A^-1[:, positions] (n, len(positions)), 2 b n flops per column."""
        ranks = self.rank[np.asarray(positions, dtype=int)]
        out = np.empty((self.nb, self.b, ranks.size))
        blocks = ranks // self.b
        for k in np.unique(blocks):
            at = np.flatnonzero(blocks == k)
            first = self.sigma[k][:, ranks[at] - k * self.b]
            out[k][:, at] = first
            x = first
            for j in range(k - 1, -1, -1):
                x = -(self.g[j] @ x)
                out[j][:, at] = x
            x = first
            for j in range(k + 1, self.nb):
                x = -(self.h[j] @ x)
                out[j][:, at] = x
        return out.reshape(self.nb * self.b, ranks.size)[self.rank]

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """A^-1 rhs, ``rhs`` (n,) or (n, m) in position order."""
        vector = rhs.ndim == 1
        r = rhs.reshape(self.n, -1)
        m = r.shape[1]
        z = np.zeros((self.nb * self.b, m))
        z[self.rank] = r
        z = z.reshape(self.nb, self.b, m)
        nonzero = np.flatnonzero(np.any(z != 0.0, axis=(1, 2)))
        first = int(nonzero[0]) if nonzero.size else self.nb
        for k in range(max(first, 1), self.nb):
            z[k] -= self.g[k - 1].T @ z[k - 1]
        x = np.empty_like(z)
        x[-1] = self.sinv[-1] @ z[-1]
        for k in range(self.nb - 2, -1, -1):
            x[k] = self.sinv[k] @ z[k] - self.g[k] @ x[k + 1]
        out = x.reshape(self.nb * self.b, m)[self.rank]
        return out[:, 0] if vector else out

    def column(self, pos: int) -> np.ndarray:
        """A^-1 e_pos."""
        return self.columns(np.array([pos]))[:, 0]

    @property
    def nbytes(self) -> int:
        return self.sinv.nbytes + self.g.nbytes + self.h.nbytes + self.sigma.nbytes


class _Tile:
    """One tile's columns of ``A_s^-1 + A_u^-1`` (rows in band-rank order, ``values``), computed
    only over the blocks ``lo..hi`` and widened on demand: outward from each column's own block
    by ``BlockTridiagonal.columns``' recursion (the same products in the same order), from the
    outermost blocks it keeps, so every block holds the values the whole columns have, however
    far the tile was widened before."""

    def __init__(self, factors: tuple[BlockTridiagonal, BlockTridiagonal], cols: np.ndarray) -> None:
        self.factors = factors
        first = factors[0]
        b = first.b
        self.size = cols.size
        ranks = first.rank[cols]
        blocks = ranks // b
        homes = np.unique(blocks)
        self.values = np.empty((first.nb, b, cols.size))
        self.lo, self.hi = int(homes[0]), int(homes[-1])
        # per group of columns in one block: its columns, and each factor's outermost blocks
        self._groups: list[tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]] = []
        for k in homes:
            at = np.flatnonzero(blocks == k)
            x = [f.sigma[k][:, ranks[at] - k * b] for f in factors]
            self._write(int(k), at, x)
            down, up = x, x
            for j in range(int(k) - 1, self.lo - 1, -1):
                down = [-(f.g[j] @ v) for f, v in zip(factors, down)]
                self._write(j, at, down)
            for j in range(int(k) + 1, self.hi + 1):
                up = [-(f.h[j] @ v) for f, v in zip(factors, up)]
                self._write(j, at, up)
            self._groups.append((at, list(down), list(up)))

    def _write(self, j: int, at: np.ndarray, x: list[np.ndarray]) -> None:
        self.values[j][:, at] = x[0] + x[1]

    def widen(self, lo: int, hi: int) -> None:
        """Compute the blocks ``lo..hi`` too."""
        factors = self.factors
        for at, down, up in self._groups:
            for j in range(self.lo - 1, lo - 1, -1):
                down[:] = [-(f.g[j] @ v) for f, v in zip(factors, down)]
                self._write(j, at, down)
            for j in range(self.hi + 1, hi + 1):
                up[:] = [-(f.h[j] @ v) for f, v in zip(factors, up)]
                self._write(j, at, up)
        self.lo, self.hi = min(self.lo, lo), max(self.hi, hi)

    def at_ranks(self, ranks: np.ndarray) -> np.ndarray:
        """The tile's rows at band ``ranks`` (all within its blocks), (len(ranks), size)."""
        return self.values.reshape(-1, self.size)[ranks]

    @property
    def nbytes(self) -> int:
        return (self.hi - self.lo + 1) * self.values.shape[1] * self.size * 8


@dataclass(frozen=True)
class SparseConfiguration:
    """What a configuration makes of the sparse state (before its first measurement)."""

    factor_s: BlockTridiagonal
    factor_u: BlockTridiagonal
    correction: np.ndarray          # F, (n, r): Sigma_uu = A_u^-1 - F F^T (exact mode; r = 0 in paper)
    past_cells: np.ndarray          # exact mode: the cells of J; paper: the unary cells
    past_info: np.ndarray           # exact: J (m, m); paper: diagonal of the unary factors (m,)
    past_vector: np.ndarray         # information vector on past_cells
    mean: np.ndarray                # [v_s; v_u] (2n,)
    var_s: np.ndarray
    var_u: np.ndarray


class SparseFactorGraph:
    """The posterior of ``FactorGraphBelief`` for large maps (module docstring)."""

    def __init__(self, n: int, edges: np.ndarray, edge_sigma: np.ndarray,
                 unknown_sigma: np.ndarray, params: FactorGraphParams,
                 coords: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.n, self.params = n, params
        self.edges = edges
        self.noise = params.measurement_sigma ** 2
        self.order, self.b = band_order(n, edges, coords)
        self._rank = np.empty(n, dtype=int)
        self._rank[self.order] = np.arange(n)
        self._link_s = 1.0 / edge_sigma ** 2
        self._link_u = 1.0 / unknown_sigma ** 2
        prior = 1.0 / params.unknown_prior_sigma ** 2
        self._diag_u = np.full(n, prior)
        np.add.at(self._diag_u, edges[:, 0], self._link_u)
        np.add.at(self._diag_u, edges[:, 1], self._link_u)
        self._eta_u = np.full(n, params.unknown_prior_mean * prior)
        self._static_u: BlockTridiagonal | None = None       # exact mode: A_u, factored once
        self._static_u_diag: np.ndarray | None = None
        self.state: SparseConfiguration | None = None
        self._reset_measurements()
        self._measured: list[int] = []       # free positions measured under any configuration
        self._tiles: dict[int, np.ndarray] = {}   # covariance columns of the configuration

    # --- the configuration ----------------------------------------------------------------
    def _factor(self, diagonal: np.ndarray, link: np.ndarray) -> BlockTridiagonal:
        return BlockTridiagonal(diagonal, (self.edges[:, 0], self.edges[:, 1], -link),
                                self.order, self.b)

    def configured(self, pred: np.ndarray) -> SparseConfiguration:
        """The state a configuration with prediction ``pred`` gives, without changing this one."""
        p, n = self.params, self.n
        sig = p.analytical_sigma(pred)
        diag_s = 1.0 / sig ** 2
        eta_s = pred / sig ** 2
        np.add.at(diag_s, self.edges[:, 0], self._link_s)
        np.add.at(diag_s, self.edges[:, 1], self._link_s)
        if p.link_to_prediction:
            link_value = (pred[self.edges[:, 0]] - pred[self.edges[:, 1]]) * self._link_s
            np.add.at(eta_s, self.edges[:, 0], link_value)
            np.subtract.at(eta_s, self.edges[:, 1], link_value)
        factor_s = self._factor(diag_s, self._link_s)
        mean_s = factor_s.solve(eta_s)
        var_s = factor_s.inverse_diagonal()
        cells, info, vector = self._carry_over() if self._positions else self._past()
        eta_u = self._eta_u.copy()
        np.add.at(eta_u, cells, vector)
        if p.mode == "paper":
            diag_u = self._diag_u.copy()
            np.add.at(diag_u, cells, info)
            factor_u = self._factor(diag_u, self._link_u)
            correction = np.zeros((n, 0))
            mean_u = factor_u.solve(eta_u)
            var_u = factor_u.inverse_diagonal()
        else:
            factor_u = self._static()
            correction = self._woodbury(factor_u, cells, info)
            mean_u = factor_u.solve(eta_u) - correction @ (correction.T @ eta_u)
            var_u = self._static_u_diag - np.einsum("ij,ij->i", correction, correction)
        return SparseConfiguration(factor_s, factor_u, correction, cells, info, vector,
                                   np.concatenate([mean_s, mean_u]), var_s, var_u)

    def adopt(self, state: SparseConfiguration) -> None:
        self.state = state
        self._tiles = {}
        self._reset_measurements()
        self.mean = state.mean.copy()
        self.var_s, self.var_u = state.var_s.copy(), state.var_u.copy()
        self.cross = np.zeros(self.n)

    def _past(self):
        if self.state is None:
            return np.zeros(0, dtype=int), (np.zeros(0) if self.params.mode == "paper"
                                            else np.zeros((0, 0))), np.zeros(0)
        return self.state.past_cells, self.state.past_info, self.state.past_vector

    def _static(self) -> BlockTridiagonal:
        if self._static_u is None:
            self._static_u = self._factor(self._diag_u, self._link_u)
            self._static_u_diag = self._static_u.inverse_diagonal()
        return self._static_u

    def _woodbury(self, factor_u: BlockTridiagonal, cells: np.ndarray, info: np.ndarray) -> np.ndarray:
        """F with (A_u + E J E^T)^-1 = A_u^-1 - F F^T: J = R^T R, V = A_u^-1 E, U = V R^T,
        M = I + R E^T V R^T = K K^T, F = U K^-T."""
        if cells.size == 0:
            return np.zeros((self.n, 0))
        r, status = lapack.dpotrf(info, lower=0)
        if status != 0:
            raise BeliefError("previous-configuration information is not positive definite")
        r = np.triu(r)
        e = np.zeros((self.n, cells.size))
        e[cells, np.arange(cells.size)] = 1.0
        v = factor_u.solve(e)
        u = v @ r.T
        m = np.eye(cells.size) + r @ v[cells] @ r.T
        k, status = lapack.dpotrf(0.5 * (m + m.T), lower=1)
        if status != 0:
            raise BeliefError("Woodbury matrix is not positive definite")
        f, _ = lapack.dtrtrs(np.tril(k), u.T, lower=1)      # K^-1 U^T
        return np.ascontiguousarray(f.T)

    def _carry_over(self):
        """The previous-configuration factors after this configuration's measurements."""
        n = self.n
        if self.params.mode == "paper":
            cells = np.array(sorted(set(self._measured)), dtype=int)
            var_u = self.var_u[cells]
            return cells, 1.0 / var_u, self.mean[n + cells] / var_u
        # exact: y - H v_u ~ N(H mean_s0, H Sigma_s0 H^T + noise I) after integrating out v_s
        st = self.state
        pos = np.array(self._positions, dtype=int)
        g = np.array(self._g)                                  # (k, n): A_s^-1 e_p
        q = g[:, pos]
        q = 0.5 * (q + q.T) + self.noise * np.eye(pos.size)
        chol, status = lapack.dpotrf(q, lower=1)
        if status != 0:
            raise BeliefError("measurement covariance is not positive definite")
        qinv, _ = lapack.dpotri(chol, lower=1)
        qinv = np.tril(qinv) + np.tril(qinv, -1).T
        residual = np.array(self._values) - st.mean[pos]
        cells = np.union1d(st.past_cells, pos)
        where = np.searchsorted(cells, pos)
        info = np.zeros((cells.size, cells.size))
        old = np.searchsorted(cells, st.past_cells)
        info[np.ix_(old, old)] = st.past_info
        np.add.at(info, (where[:, None], where[None, :]), qinv)
        vector = np.zeros(cells.size)
        vector[old] = st.past_vector
        np.add.at(vector, where, qinv @ residual)
        return cells, 0.5 * (info + info.T), vector

    # --- measurements ---------------------------------------------------------------------
    def _reset_measurements(self) -> None:
        self._positions: list[int] = []
        self._values: list[float] = []
        self._g: list[np.ndarray] = []          # A_s^-1 e_p of each measurement (exact mode)
        self._w_rows = np.zeros((0, 2 * self.n))   # c_k / sqrt(s_k) of each measurement, and
        self._w = self._w_rows[:0]                   # spare rows (doubled when full)

    def _prior_column(self, pos: int) -> np.ndarray:
        """Sigma_0 h, h = e_s[pos] + e_u[pos], of the configuration (before its measurements)."""
        st = self.state
        gs = st.factor_s.column(pos)
        gu = st.factor_u.column(pos)
        if st.correction.shape[1]:
            gu -= st.correction @ st.correction[pos]
        return gs, gu

    def measure(self, pos: int, value: float) -> None:
        n = self.n
        gs, gu = self._prior_column(pos)
        c = np.concatenate([gs, gu])
        if len(self._w):
            c -= self._w.T @ (self._w[:, pos] + self._w[:, n + pos])
        innovation = c[pos] + c[n + pos] + self.noise
        predicted = self.mean[pos] + self.mean[n + pos]
        # new arrays, not in place: outputs handed out earlier keep their values
        self.mean = self.mean + c * ((value - predicted) / innovation)
        cs, cu = c[:n], c[n:]
        self.var_s = self.var_s - cs * cs / innovation
        self.var_u = self.var_u - cu * cu / innovation
        self.cross = self.cross - cs * cu / innovation
        k = len(self._w)
        if k == len(self._w_rows):
            grown = np.empty((max(8, 2 * k), 2 * n))
            grown[:k] = self._w
            self._w_rows = grown
        self._w_rows[k] = c / math.sqrt(innovation)
        self._w = self._w_rows[:k + 1]
        self._positions.append(pos)
        self._values.append(value)
        if self.params.mode == "exact":
            self._g.append(gs)
        self._measured.append(pos)

    # --- outputs --------------------------------------------------------------------------
    def variances(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.var_s, self.var_u, self.var_s + self.var_u + 2.0 * self.cross

    def _tile(self, tile: int, lo: int, hi: int) -> _Tile:
        """The columns of ``A_s^-1 + A_u^-1`` at the positions of band ranks ``tile * TILE
        ...``, over the blocks ``lo..hi`` at least: always computed as one batch of the same
        columns, so a tile's values do not depend on which rows were asked for before; kept
        while the configuration lasts and the last call used it."""
        if tile not in self._tiles:
            st = self.state
            cols = self.order[tile * TILE:(tile + 1) * TILE]
            self._tiles[tile] = _Tile((st.factor_s, st.factor_u), cols)
        found = self._tiles[tile]
        found.widen(lo, hi)
        return found

    def _low_rank(self, positions: np.ndarray) -> np.ndarray | None:
        """G at ``positions`` (len(positions), r) with the covariance of L = the
        configuration's tiles - G G^T: the Woodbury term and this configuration's measurements."""
        n, st = self.n, self.state
        low_rank = [st.correction[positions]] if st.correction.shape[1] else []
        if len(self._w):
            low_rank.append((self._w[:, positions] + self._w[:, n + positions]).T)
        if not low_rank:
            return None
        return low_rank[0] if len(low_rank) == 1 else np.hstack(low_rank)

    def covariance_rows(self, positions: np.ndarray) -> np.ndarray:
        """Rows ``positions`` of the covariance of L, (len(positions), n): the configuration's
        (``_tile``, less the Woodbury term) less this configuration's measurements' terms."""
        n, nb = self.n, self.state.factor_s.nb
        positions = np.asarray(positions, dtype=int)
        rows = np.empty((positions.size, n))
        ranks = self._rank[positions]
        tiles = ranks // TILE
        used = {}
        for tile in np.unique(tiles):
            at = np.flatnonzero(tiles == tile)
            used[int(tile)] = self._tile(int(tile), 0, nb - 1)
            rows[at] = used[int(tile)].at_ranks(self._rank)[:, ranks[at] - tile * TILE].T
        self._tiles = used
        g = self._low_rank(np.arange(n))
        if g is not None:
            rows -= g[positions] @ g.T
        return rows

    def covariance_block(self, positions: np.ndarray) -> np.ndarray:
        """The covariance of L among ``positions``, (len(positions), len(positions)): the
        entries of ``covariance_rows(positions)[:, positions]`` (the tiles' part bit for bit,
        each tile computed only over the blocks of ``positions``; the low-rank product over
        fewer columns, so to rounding)."""
        b = self.state.factor_s.b
        positions = np.asarray(positions, dtype=int)
        out = np.empty((positions.size, positions.size))
        ranks = self._rank[positions]
        lo, hi = (int(ranks.min()) // b, int(ranks.max()) // b) if ranks.size else (0, -1)
        tiles = ranks // TILE
        used = {}
        for tile in np.unique(tiles):
            at = np.flatnonzero(tiles == tile)
            used[int(tile)] = self._tile(int(tile), lo, hi)
            out[at] = used[int(tile)].at_ranks(ranks)[:, ranks[at] - tile * TILE].T
        self._tiles = used
        g = self._low_rank(positions)
        if g is not None:
            out -= g @ g.T
        return out

    def nbytes(self) -> int:
        st = self.state
        total = self._w_rows.nbytes + sum(g.nbytes for g in self._g)
        total += sum(t.nbytes for t in self._tiles.values())
        if st is not None:
            total += st.factor_s.nbytes + st.factor_u.nbytes + st.correction.nbytes
        if self._static_u is not None:
            total += self._static_u.nbytes
        return total


def sparse_belief_bytes(nx: int, ny: int, measurements: int, rows: int) -> int:
    """Estimated peak bytes of a ``SparseFactorGraph`` on an nx x ny grid (every cell free):
    block factors of b^2 per block (b the shorter side; S^-1 and G each): those of the
    configuration in use, of one being prepared, exact mode's static one and the blocks they are
    formed from (12 block arrays); per measurement of a configuration its scaled column (2n, and
    a copy while the columns grow), exact mode's A_s^-1 e_p and Woodbury column (n each); and
    ``rows`` covariance rows of a planner's diamond (the result, the tiles it touches: up to
    two per grid row of the diamond, about 4 x rows columns, and a tile's solves: 8 x rows x n)."""
    n, b = nx * ny, max(1, min(nx, ny))
    blocks = -(-n // b) * b * b
    return 8 * (12 * blocks + 6 * n * measurements + 8 * rows * n)
